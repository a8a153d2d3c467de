"""Checkpoint housekeeping that Lightning's ``ModelCheckpoint`` leaves undone; added to every foldlab run.

* **No orphan best checkpoint on resume.** ``last.ckpt`` at step 100 is written before that step's
  validation saves ``best-step=100.ckpt``, so a run killed later and resumed with ``--ckpt_path last``
  restores a best-checkpoint state that does not know that file, and ``save_top_k: 1`` ends with two.
  On resume, each monitoring ``ModelCheckpoint`` takes back the files in its folder that it wrote itself
  (each checkpoint records its own score in that callback's state) and keeps its top k.
* **``last.ckpt`` at the end of training.** With ``every_n_train_steps: 100`` and ``save_last: true`` a run
  ending at step 250 kept ``last.ckpt`` at step 200; it is written again at the end.

And :class:`RunProgressBar`, the training bar of ``foldlab fit``, and :class:`EmbeddingWriter`, which
``foldlab predict`` adds: per-frame embeddings, one array per demo and camera.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import lightning as L
import numpy as np
import torch
from lightning.pytorch.callbacks import BasePredictionWriter, ModelCheckpoint, TQDMProgressBar

from foldlab.atomic import atomic_save_npy

__all__ = ["CheckpointHousekeeping", "EmbeddingWriter", "RunProgressBar"]


class RunProgressBar(TQDMProgressBar):
    """Lightning's bar, but the training bar counts the run's steps up to ``max_steps``, across epochs, so
    that its rate and time left are the whole run's. Lightning's own restarts every epoch: the quickstart's
    1200 steps read as 1000 then 200, and the time left it showed was never the run's. A resumed run counts
    on from its step (the rate from the steps since the resume). Without ``max_steps`` it is Lightning's."""

    def _run_total(self, trainer: L.Trainer) -> int | None:
        return trainer.max_steps if trainer.max_steps and trainer.max_steps > 0 else None

    def on_train_epoch_start(self, trainer: L.Trainer, *_: Any) -> None:
        total = self._run_total(trainer)
        if total is None:
            return super().on_train_epoch_start(trainer)
        bar = self.train_progress_bar
        if bar.total != total:  # the run's first epoch (or its first after a resume)
            bar.reset(total=total)
            bar.initial = bar.n = trainer.global_step
        bar.set_description(f"Training (epoch {trainer.current_epoch})")

    def on_train_batch_end(
        self, trainer: L.Trainer, pl_module: L.LightningModule, outputs: Any, batch: Any, batch_idx: int
    ) -> None:
        total = self._run_total(trainer)
        if total is None:
            return super().on_train_batch_end(trainer, pl_module, outputs, batch, batch_idx)
        bar, step = self.train_progress_bar, trainer.global_step
        if bar is not None and self._should_update(step, total):
            bar.n = step
            bar.set_postfix(self.get_metrics(trainer, pl_module))  # refreshes the bar


class EmbeddingWriter(BasePredictionWriter):
    """Writes ``<out_dir>/<demo>/<camera>.npy``, (T, d) float32, from the chunks of
    :class:`foldlab.data.datamodule.RecordingChunks` (each file atomically, once its last chunk is in)."""

    def __init__(self, out_dir: str | Path) -> None:
        super().__init__(write_interval="batch")
        self.out_dir = Path(out_dir)
        self.written: list[Path] = []
        self._parts: dict[tuple[str, str], list[tuple[int, np.ndarray]]] = {}

    def write_on_batch_end(self, trainer: L.Trainer, pl_module: L.LightningModule, prediction: Any,
                           batch_indices: Any, batch: Any, batch_idx: int, dataloader_idx: int = 0) -> None:
        key = (str(prediction["demo"]), str(prediction["camera"]))
        parts = self._parts.setdefault(key, [])
        parts.append((int(prediction["start"]), prediction["embeddings"].detach().float().cpu().numpy()))
        if sum(len(p) for _, p in parts) < int(prediction["num_frames"]):
            return
        array = np.concatenate([p for _, p in sorted(parts, key=lambda item: item[0])])
        path = self.out_dir / key[0] / f"{key[1]}.npy"
        path.parent.mkdir(parents=True, exist_ok=True)
        atomic_save_npy(path, array.astype(np.float32))
        self.written.append(path)
        del self._parts[key]


class CheckpointHousekeeping(L.Callback):
    """See the module docstring; rank 0 alone touches files."""

    def on_train_start(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        if trainer.ckpt_path is None or not trainer.is_global_zero:
            return
        for cb in trainer.checkpoint_callbacks:
            if isinstance(cb, ModelCheckpoint) and cb.monitor and cb.save_top_k != 0 and cb.dirpath:
                _adopt_own_files(trainer, cb)

    def on_train_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        for cb in trainer.checkpoint_callbacks:
            if not (isinstance(cb, ModelCheckpoint) and cb.save_last):
                continue
            if cb._last_global_step_saved != trainer.global_step:
                cb._save_last_checkpoint(trainer, cb._monitor_candidates(trainer))


def _adopt_own_files(trainer: L.Trainer, cb: ModelCheckpoint) -> None:
    """Add to ``cb.best_k_models`` the checkpoints in its folder that it saved but does not remember."""
    known = {str(Path(p).resolve()) for p in cb.best_k_models}
    lasts = {str(Path(c.last_model_path).resolve()) for c in trainer.checkpoint_callbacks
             if isinstance(c, ModelCheckpoint) and c.last_model_path}
    for file in sorted(Path(cb.dirpath).glob(f"*{cb.FILE_EXTENSION}")):
        path = str(file.resolve())
        if path in known or path in lasts or file.name.startswith(cb.CHECKPOINT_NAME_LAST):
            continue
        score = _own_score(file, cb)
        if score is not None:
            cb.best_k_models[str(file)] = score
    if not cb.best_k_models:
        return
    worst, best = (max, min) if cb.mode == "min" else (min, max)
    k = cb.save_top_k if cb.save_top_k > 0 else len(cb.best_k_models)
    while len(cb.best_k_models) > k:  # keep the top k now, as if the run had not been interrupted
        drop = worst(cb.best_k_models, key=cb.best_k_models.get)
        cb.best_k_models.pop(drop)
        if drop != cb.best_model_path:
            cb._remove_checkpoint(trainer, drop)
    if len(cb.best_k_models) == k:
        cb.kth_best_model_path = worst(cb.best_k_models, key=cb.best_k_models.get)
        cb.kth_value = cb.best_k_models[cb.kth_best_model_path]
    cb.best_model_path = best(cb.best_k_models, key=cb.best_k_models.get)
    cb.best_model_score = cb.best_k_models[cb.best_model_path]


def _own_score(file: Path, cb: ModelCheckpoint) -> Any:
    """The score ``cb`` recorded for ``file`` inside ``file`` itself, or None if another callback wrote it."""
    try:
        ckpt = torch.load(file, map_location="cpu", weights_only=True, mmap=True)
    except Exception:  # not a checkpoint this callback can read: leave it alone
        return None
    state = (ckpt.get("callbacks") or {}).get(cb.state_key) or {}
    for path, score in (state.get("best_k_models") or {}).items():
        if Path(path).resolve() == file.resolve():
            return score
    return None

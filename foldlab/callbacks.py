"""Checkpoint housekeeping that Lightning's ``ModelCheckpoint`` leaves undone; added to every foldlab run.

* **No orphan best checkpoint on resume.** ``last.ckpt`` at step 100 is written before that step's
  validation saves ``best-step=100.ckpt``, so a run killed later and resumed with ``--ckpt_path last``
  restores a best-checkpoint state that does not know that file, and ``save_top_k: 1`` ends with two.
  On resume, each monitoring ``ModelCheckpoint`` takes back the files in its folder that it wrote itself
  (each checkpoint records its own score in that callback's state) and keeps its top k.
* **``last.ckpt`` at the end of training.** With ``every_n_train_steps: 100`` and ``save_last: true`` a run
  ending at step 250 kept ``last.ckpt`` at step 200; it is written again at the end.

And :class:`RunProgressBar`, the training bar of ``foldlab fit``; :class:`EmbeddingWriter`, which
``foldlab predict`` adds: per-frame embeddings, one array per demo and camera; and :class:`ValAlignment`,
which logs how well the val demos align with the experts at every validation.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import lightning as L
import numpy as np
import torch
from lightning.pytorch.callbacks import BasePredictionWriter, ModelCheckpoint, TQDMProgressBar

from foldlab.atomic import atomic_save_npy

__all__ = ["CheckpointHousekeeping", "EmbeddingWriter", "RunProgressBar", "ValAlignment"]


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


class ValAlignment(L.Callback):
    """Logs ``val/align_kendall`` at every validation: each val demo aligned to each expert by TCC's nearest
    neighbours, each camera to the same camera (:func:`foldlab.evaluate.metrics.align_kendall`), averaged:
    the evaluation's ``align_kendall`` figure, on the val split, during training.

    It reads only embeddings and frame order, no labels, so a run may also select checkpoints by it. It sees
    what validation's ``frac_pos_closer`` does not: that compares frames of one demo a few tenths of a second
    apart, which a camera's blur, shake and compression leave orderable while the same stage of the task
    lands elsewhere in every demo (README "Training", nineteenth round: 0.92 against an alignment of 0.34).

    Args:
        max_demos: val demos embedded (the first ones; all experts are), to bound its cost: about
            ``(max_demos + experts) x frames x cameras`` images at every validation.
        batch_size: images per forward pass.
    """

    def __init__(self, max_demos: int = 10, batch_size: int = 256) -> None:
        if isinstance(max_demos, bool) or not isinstance(max_demos, int) or max_demos < 1:
            raise ValueError(f"ValAlignment: max_demos must be a whole number >= 1; got {max_demos!r}")
        if isinstance(batch_size, bool) or not isinstance(batch_size, int) or batch_size < 1:
            raise ValueError(f"ValAlignment: batch_size must be a whole number >= 1; got {batch_size!r}")
        self.max_demos, self.batch_size = max_demos, batch_size

    def on_validation_epoch_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        if trainer.sanity_checking:
            return
        value = self.measure(trainer.datamodule, pl_module)
        if value is not None:
            pl_module.log("val/align_kendall", value, batch_size=1)

    def measure(self, datamodule: Any, module: L.LightningModule) -> float | None:
        """The mean ``align_kendall`` of the val demos (``datamodule.val_ids``) against the experts, with
        ``module``'s embedding (None without experts or val demos other than them)."""
        from foldlab.evaluate.metrics import align_kendall

        index, cache = datamodule.index, datamodule.cache
        experts = [i for i in index.experts if i in index.demos]
        demos = [i for i in datamodule.val_ids if i not in experts][: self.max_demos]
        if not experts or not demos:
            return None
        was_training = module.training
        module.eval()
        try:
            emb = {i: self._embed(module, cache.frames(i)) for i in experts + demos}
        finally:
            module.train(was_training)
        cameras = range(len(emb[demos[0]]))
        taus = [align_kendall(emb[d][v], emb[e][v]) for d in demos for e in experts for v in cameras]
        finite = [t for t in taus if np.isfinite(t)]
        return float(np.mean(finite)) if finite else None

    def _embed(self, module: L.LightningModule, frames: np.ndarray) -> np.ndarray:
        """(V, T, S, S, 3) uint8 frames -> (V, T, d) float32 embeddings, in batches."""
        out = []
        with torch.no_grad():
            for camera in frames:
                parts = []
                for start in range(0, len(camera), self.batch_size):
                    chw = np.ascontiguousarray(camera[start : start + self.batch_size].transpose(0, 3, 1, 2))
                    images = torch.from_numpy(chw).to(module.device, torch.float32) / 255.0
                    parts.append(module.embed(images).float().cpu().numpy())
                out.append(np.concatenate(parts))
        return np.stack(out)

"""FoldDataModule: a DATA.md dataset as time-contrastive batches (fit, validate, test) and as whole
recordings to embed (predict)."""

from __future__ import annotations

import inspect
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import lightning as L
import numpy as np
import torch
from torch.utils.data import DataLoader, Dataset

from foldlab.data.augment import Augment
from foldlab.data.cache import FrameCache
from foldlab.data.dataset import load_dataset
from foldlab.data.demo import DatasetError, DatasetWarning, DemoIndex
from foldlab.data.sampler import MultiViewBatchSampler, TimeContrastiveDataset, make_loader
from foldlab.data.splits import write_experts, write_splits
from foldlab.errors import FoldlabError

__all__ = ["PREDICT_SPLITS", "FoldDataModule", "RecordingChunks"]

PREDICT_SPLITS = ("all", "train", "val", "test")


class RecordingChunks(Dataset):
    """Every frame of the given demos, one item per (demo, camera, chunk of ``chunk`` frames), in order.

    An item is ``{"images": (n, 3, S, S) float32 in [0, 1], "demo": id, "camera": name, "start": int,
    "num_frames": int}``; ``foldlab.callbacks.EmbeddingWriter`` joins a recording's chunks into one array.
    """

    def __init__(self, index: DemoIndex, cache: FrameCache, ids: list[str], chunk: int = 256) -> None:
        self.index, self.cache = index, cache
        self.items = [(d, v, start) for d in ids for v in range(len(index.cameras))
                      for start in range(0, index.demos[d].num_frames, chunk)]
        self.chunk = chunk

    def __len__(self) -> int:
        return len(self.items)

    def __getitem__(self, i: int) -> dict[str, Any]:
        demo, camera, start = self.items[i]
        pixels = self.cache.frames(demo)[camera, start:start + self.chunk]  # (n, S, S, 3) uint8
        chw = np.ascontiguousarray(pixels.transpose(0, 3, 1, 2), dtype=np.float32)
        images = torch.from_numpy(chw / np.float32(255.0))
        return {"images": images, "demo": demo, "camera": self.index.cameras[camera], "start": start,
                "num_frames": self.index.demos[demo].num_frames}


def _augmentation(spec: bool | Mapping[str, Any] | None, size: int) -> Augment | None:
    """The ``augment`` option as an :class:`Augment` (or None): a bool, or a mapping of its options."""
    if spec is None or spec is False:
        return None
    if spec is True:
        return Augment(size)
    if isinstance(spec, Mapping):
        accepted = [p for p in inspect.signature(Augment).parameters if p != "size"]
        unknown = sorted(set(spec) - set(accepted))
        if unknown:
            raise FoldlabError(f"augment: unknown option(s) {unknown}; accepted: {accepted}")
        return Augment(size, **spec)
    raise FoldlabError(f"augment={spec!r}: expected true, false or a mapping of Augment options")


class FoldDataModule(L.LightningDataModule):
    """Time-contrastive batches from a dataset folder (DATA.md layout or the paper's folding layout).

    Each batch holds ``demos_per_batch * steps_per_demo * V`` images (V cameras; this product is the paper's
    "batch size", see :mod:`foldlab.data.sampler`). Frames are decoded once into a :class:`FrameCache` at
    ``image_size`` during ``setup``. Validation uses the ``val`` split with a fixed seed and no augmentation,
    so its metrics are comparable from epoch to epoch.

    Args:
        root: dataset folder.
        image_size: side of the square training frames, in pixels.
        demos_per_batch, steps_per_demo: batch composition (see above).
        batches_per_epoch: training batches per epoch (per rank under DDP).
        val_batches: validation batches.
        num_workers: DataLoader workers (the cache makes 0 fast enough on small images).
        seed: seeds the split/expert draw (when not given by files), the sampler and the synthetic dataset.
        cache_dir: frame cache location (default ``$FOLDLAB_CACHE`` or ``~/.cache/foldlab``).
        augment: colour jitter + small crop/affine on training batches, one draw per (demo, camera):
            ``true`` (the defaults of :class:`~foldlab.data.augment.Augment`), ``false``, or a mapping of
            ``Augment`` options (``{brightness: 0.1, crop_scale: [0.9, 1.0]}``), the others keeping their
            defaults.
        fps: frame rate where neither meta.json nor the video container gives one.
        synthesize: a ``foldlab synth`` preset (``"quick"``, ``"default"``, ``"shifted"``): generate the
        synthetic dataset at ``root`` when it is missing.
        split_fractions: (train, val, test) fractions when the dataset has no splits.json.
        expert_fraction: fraction of the training demos drawn as experts when there is no experts.txt.
        layout: ``"auto"``, ``"foldlab"`` or ``"folding"``.
        predict_split: what ``foldlab predict`` embeds: ``"all"`` demos of ``root`` (a folder of recordings),
            or one split (``"test"``, ...).

    ``foldlab test`` scores the test split with the training metrics (``test/loss``, ``test/frac_pos_closer``,
    ...) on ``val_batches`` fixed, unaugmented batches; ``foldlab predict`` writes one ``(T, d)`` array per
    demo and camera (see :class:`foldlab.callbacks.EmbeddingWriter`).

    After ``setup``, ``.index`` is the :class:`DemoIndex` and ``.cache`` the :class:`FrameCache`. When the
    experts (or splits) were drawn, they are written to ``trainer.log_dir/experts.txt`` (``splits.json``).

    Checkpoints carry the training sampler's position (epoch, batches done in it); resuming from one
    (``--ckpt_path``) continues with the batches an uninterrupted run would have drawn.
    """

    def __init__(
        self,
        root: str = "data/synth-default",
        image_size: int = 64,
        demos_per_batch: int = 4,
        steps_per_demo: int = 8,
        batches_per_epoch: int = 50,
        val_batches: int = 10,
        num_workers: int = 0,
        seed: int = 0,
        cache_dir: str | None = None,
        augment: bool | dict[str, Any] = True,
        fps: float | None = None,
        synthesize: str | None = None,
        split_fractions: tuple[float, float, float] = (0.8, 0.1, 0.1),
        expert_fraction: float = 0.05,
        layout: str = "auto",
        predict_split: str = "all",
    ) -> None:
        super().__init__()
        _augmentation(augment, image_size)  # a bad option fails here, not at the first batch
        if synthesize is not None:
            from foldlab.data.synth.presets import PRESETS  # only when asked: real data never needs it

            if synthesize not in PRESETS:
                accepted = ", ".join(map(repr, PRESETS))
                raise FoldlabError(f"synthesize={synthesize!r}; accepted: {accepted} or None")
        if predict_split not in PREDICT_SPLITS:
            raise FoldlabError(
                f"predict_split={predict_split!r}; accepted: "
                f"{', '.join(map(repr, PREDICT_SPLITS))}"
            )
        self.save_hyperparameters()
        self.index: DemoIndex | None = None
        self.cache: FrameCache | None = None
        self._resume_at: tuple[int, int] | None = None  # (epoch, batches done) from a checkpoint

    @property
    def batch_size(self) -> int:
        """Images per batch, B = demos_per_batch * steps_per_demo * V (known after ``setup``)."""
        if self.index is None:
            raise RuntimeError("batch_size is known after setup() (it depends on the number of cameras)")
        hp = self.hparams
        return hp.demos_per_batch * hp.steps_per_demo * len(self.index.cameras)

    def prepare_data(self) -> None:
        """Generate the synthetic dataset if ``root`` is missing (with ``synthesize``) and build the frame
        cache.

        Lightning runs this on one process per node, so DDP ranks do not decode the same videos side by side.
        """
        root = Path(self.hparams.root).expanduser()
        if not root.exists():
            if self.hparams.synthesize is None:
                raise DatasetError(
                    f"{root}: dataset folder does not exist; pass synthesize='quick', 'default' or "
                    "'shifted' to generate the synthetic dataset there, or point root at a dataset (DATA.md)"
                )
            from foldlab.data.synth import generate  # lazy: training on real data never imports the generator

            generate(root, preset=self.hparams.synthesize, seed=self.hparams.seed)
        index = self._load()
        FrameCache(index, self.hparams.image_size, self.hparams.cache_dir).prepare(self._stage_ids(index))
        self._prepared = index

    def _load(self) -> DemoIndex:
        hp = self.hparams
        return load_dataset(
            hp.root,
            fps=hp.fps,
            split_fractions=hp.split_fractions,
            seed=hp.seed,
            expert_fraction=hp.expert_fraction,
            layout=hp.layout,
        )

    def setup(self, stage: str | None = None) -> None:
        """Read the dataset, open its frame cache (building what is missing), record drawn experts/splits."""
        if self.index is not None:
            return
        index = getattr(self, "_prepared", None)
        if index is None:
            if not Path(self.hparams.root).expanduser().exists():
                self.prepare_data()  # used without a Trainer
                index = self._prepared
            else:
                index = self._load()
        self.index = index
        self.cache = FrameCache(index, self.hparams.image_size, self.hparams.cache_dir)
        self.cache.prepare(self._stage_ids(index))
        self._record_choices()

    def _stage(self) -> str:
        fn = getattr(getattr(self.trainer, "state", None), "fn", None)  # fit, validate, test or predict
        return str(getattr(fn, "value", fn) or "fit")

    def _stage_ids(self, index: DemoIndex) -> list[str]:
        """The demos the running stage reads (fit: train + val; validate: val; test; predict)."""
        stage = self._stage()
        if stage == "test":
            return self._test_ids(index)
        if stage == "predict":
            return self._predict_ids(index)
        if stage == "validate":
            return self._val_ids(index)
        return index.splits["train"] + self._val_ids(index)

    def _test_ids(self, index: DemoIndex) -> list[str]:
        ids = index.splits["test"]
        if not ids:
            raise DatasetError(f"{index.root}: the test split is empty; nothing for `foldlab test` to score")
        return ids

    def _predict_ids(self, index: DemoIndex) -> list[str]:
        split = self.hparams.predict_split
        ids = sorted(index.demos) if split == "all" else index.splits[split]
        if not ids:
            raise DatasetError(
                f"{index.root}: the {split} split is empty; nothing for `foldlab predict` to "
                "embed"
            )
        return ids

    @property
    def val_ids(self) -> list[str]:
        """The demos validation reads: the val split, or the training demos where it is empty (warned
        once)."""
        if getattr(self, "_val_ids_cache", None) is None:
            self._val_ids_cache = self._val_ids()
        return self._val_ids_cache

    def _val_ids(self, index: DemoIndex | None = None) -> list[str]:
        index = index or self.index
        assert index is not None
        ids = index.splits["val"]
        if not ids:
            warnings.warn(
                f"{index.root}: the val split is empty; validating on training demos (fixed batches)",
                DatasetWarning,
                stacklevel=2,
            )
            ids = index.splits["train"]
        return ids

    def _record_choices(self) -> None:
        trainer = getattr(self, "trainer", None)
        if trainer is None or not trainer.is_global_zero or self.index is None:
            return
        log_dir = trainer.log_dir
        if not log_dir:
            return
        if self.index.experts_drawn:
            write_experts(self.index, Path(log_dir) / "experts.txt")
        if self.index.splits_drawn:
            write_splits(self.index, Path(log_dir) / "splits.json")

    def _loader(self, ids: list[str], batches: int, seed: int, fixed: bool,
                augment: bool | Mapping[str, Any]) -> DataLoader:
        if self.index is None or self.cache is None:
            raise RuntimeError("call setup() before asking for a dataloader")
        hp = self.hparams
        sampler = MultiViewBatchSampler(
            {d: self.index.demos[d].num_frames for d in ids},
            num_cameras=len(self.index.cameras),
            demos_per_batch=hp.demos_per_batch,
            steps_per_demo=hp.steps_per_demo,
            batches_per_epoch=batches,
            seed=seed,
            fixed=fixed,
        )
        dataset = TimeContrastiveDataset(self.index, self.cache, _augmentation(augment, hp.image_size))
        return make_loader(dataset, sampler, num_workers=hp.num_workers)

    def train_dataloader(self) -> DataLoader:
        """``batches_per_epoch`` augmented batches of the train split, new ones every epoch."""
        hp = self.hparams
        loader = self._loader(self.index.splits["train"] if self.index else [], hp.batches_per_epoch, hp.seed,
                              fixed=False, augment=hp.augment)
        if self._resume_at is not None:
            loader.sampler.resume(*self._resume_at)
            self._resume_at = None
        return loader

    def state_dict(self) -> dict[str, int]:
        """The training sampler's position, saved in every checkpoint: epoch and batches trained in it."""
        trainer = self.trainer
        if trainer is None:
            return {}
        loop = trainer.fit_loop
        # ``processed`` counts the batches whose step ran, also when the checkpoint is written inside
        # on_train_batch_end (where ``completed`` does not count the current batch yet).
        done = loop.epoch_loop.batch_progress.current.processed
        return {"epoch": int(trainer.current_epoch), "batches_done": int(done)}

    def load_state_dict(self, state_dict: dict[str, int]) -> None:
        """Restore the sampler's position (Lightning calls this before building the training loader)."""
        if not state_dict:
            return
        epoch, done = state_dict.get("epoch"), state_dict.get("batches_done")
        if not (isinstance(epoch, int) and isinstance(done, int)):
            raise FoldlabError(
                f"checkpoint: FoldDataModule state {state_dict!r}: expected integers 'epoch' and "
                "'batches_done'"
            )
        if done >= self.hparams.batches_per_epoch:  # saved at an epoch's end: the next epoch starts whole
            epoch, done = epoch + 1, 0
        self._resume_at = (epoch, done)
        # Lightning warns that a mid-epoch resume is unreliable unless the loader itself is stateful; this
        # datamodule restores the sampler instead, so the warning would be wrong here.
        warnings.filterwarnings("ignore",
                                message="You're resuming from a checkpoint that ended before the epoch")

    def test_dataloader(self) -> DataLoader:
        """``val_batches`` fixed, unaugmented batches of the test split (as validation; its own seed)."""
        hp = self.hparams
        assert self.index is not None, "call setup() before asking for a dataloader"
        return self._loader(self._test_ids(self.index), hp.val_batches, hp.seed + 2_000_003, fixed=True,
                            augment=False)

    def predict_dataloader(self) -> DataLoader:
        """Every frame of ``predict_split``'s demos, per camera, in order (see :class:`RecordingChunks`)."""
        if self.index is None or self.cache is None:
            raise RuntimeError("call setup() before asking for a dataloader")
        dataset = RecordingChunks(self.index, self.cache, self._predict_ids(self.index))
        return DataLoader(dataset, batch_size=None, shuffle=False, num_workers=self.hparams.num_workers)

    def val_dataloader(self) -> DataLoader:
        """``val_batches`` batches of the val split, the same every epoch, not augmented."""
        hp = self.hparams
        # A seed of its own so validation batches are not the first training batches' twins.
        return self._loader(self.val_ids if self.index else [], hp.val_batches, hp.seed + 1_000_003,
                            fixed=True, augment=False)

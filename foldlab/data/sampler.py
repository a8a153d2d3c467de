"""Time-contrastive batches (DESIGN.md §3): several demos x several time steps x all cameras.

**What the batch size counts.** One batch holds ``B = demos_per_batch * steps_per_demo * V`` images
(V = number of cameras): ``demos_per_batch`` demos, ``steps_per_demo`` time steps of each, and every camera at
each time step. The paper's "batch size" (Table 2: 16/32/64) counts anchor *time steps*,
``demos_per_batch * steps_per_demo`` (Algorithm 1 samples k anchors, each seen from all cameras), so a
batch of 32 is e.g. 4 demos x 8 steps = 96 images with 3 cameras. Images are ordered demo-major, then
time step, then camera: image ``i = (d * steps_per_demo + s) * V + v``.

**Positives and negatives.** With V >= 2 the other cameras at the same time step are positives of every anchor
(|dt| = 0 <= eps) whatever eps is. With a single camera the steps are drawn in pairs one frame apart, so each
anchor has a positive for any eps of at least one frame. Time steps are stratified over the demo (one per
equal slice of its length), so that steps beyond eps, the negatives, are in the batch too.

**Randomness.** The generator is seeded by ``(seed, rank, epoch)``: an epoch is reproducible, epochs differ,
and under DDP each rank draws different batches (each rank yields ``batches_per_epoch`` batches of its own).
The sampler subclasses ``DistributedSampler`` so that Lightning keeps it instead of wrapping it in its own
distributed sampler; the rank is read from ``torch.distributed`` when it is initialised. ``fixed=True``
(validation) ignores the epoch: the same batches every time.

**Resuming mid-epoch.** Batch ``i`` of an epoch is a function of ``(seed, rank, epoch, i)`` alone, so a run
restarted from a checkpoint taken after ``n`` batches of epoch ``e`` gets the rest of that epoch exactly:
``resume(e, n)`` makes the next iteration draw and drop the first ``n`` specs (cheap: no image is read) and
yield the others. :class:`~foldlab.data.datamodule.FoldDataModule` saves ``(e, n)`` in every checkpoint and
calls ``resume`` when Lightning restores one, so ``--ckpt_path`` continues with the same batches an
uninterrupted run would have seen.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import torch
import torch.distributed as dist
from torch.utils.data import DataLoader, Dataset
from torch.utils.data.distributed import DistributedSampler

from foldlab.data.augment import Augment
from foldlab.data.cache import FrameCache
from foldlab.data.demo import DemoIndex
from foldlab.errors import FoldlabError

__all__ = ["BatchSpec", "MultiViewBatchSampler", "TimeContrastiveDataset", "make_loader"]


@dataclass(frozen=True)
class BatchSpec:
    """One batch to build: the demos, the frame of each of their time steps, the augmentation seed, and the
    batch's place in training (an augmentation curriculum reads it; validation batches have step 0)."""

    demos: tuple[str, ...]
    frames: np.ndarray  # (demos_per_batch, steps_per_demo) int64
    seed: int
    step: int = 0  # epoch * batches_per_epoch + i: this rank's training batches so far


class MultiViewBatchSampler(DistributedSampler):
    """Yields :class:`BatchSpec` s; use with :class:`TimeContrastiveDataset` and
    ``DataLoader(batch_size=None)``.

    Args:
        num_frames: demo id -> frame count, for the demos to sample from (e.g. one split).
        num_cameras: V; with one camera, time steps come in pairs one frame apart (see module docs).
        demos_per_batch: demos per batch (drawn without replacement when there are enough demos).
        steps_per_demo: time steps per demo.
        batches_per_epoch: batches one iteration yields (per rank).
        seed: base seed; the generator is seeded by (seed, rank, epoch).
        fixed: ignore the epoch (validation: the same batches every time).
        rank: this process's rank; ``None`` reads it from ``torch.distributed`` (0 when not distributed).
    """

    def __init__(
        self,
        num_frames: Mapping[str, int],
        num_cameras: int,
        demos_per_batch: int = 4,
        steps_per_demo: int = 8,
        batches_per_epoch: int = 50,
        seed: int = 0,
        fixed: bool = False,
        rank: int | None = None,
    ) -> None:
        # DistributedSampler.__init__ needs an initialised process group; this sampler does not.
        if not num_frames:
            raise FoldlabError("num_frames is empty: no demos to sample batches from")
        for name, value in (("demos_per_batch", demos_per_batch), ("steps_per_demo", steps_per_demo),
                            ("batches_per_epoch", batches_per_epoch), ("num_cameras", num_cameras)):
            if not isinstance(value, int) or value < 1:
                raise FoldlabError(f"{name}={value!r}: expected a positive integer")
        if num_cameras == 1 and steps_per_demo % 2:
            raise FoldlabError(
                f"steps_per_demo={steps_per_demo}: with a single camera time steps come in (anchor, "
                "positive) "
                "pairs, so it must be even"
            )
        short = {d: n for d, n in num_frames.items() if n < 2}
        if short:
            raise FoldlabError(f"demo(s) {sorted(short)} have fewer than 2 frames; nothing to contrast")
        self.num_frames = dict(num_frames)
        self.demo_ids = list(self.num_frames)
        self.num_cameras = num_cameras
        self.demos_per_batch = demos_per_batch
        self.steps_per_demo = steps_per_demo
        self.batches_per_epoch = batches_per_epoch
        self.seed = seed
        self.fixed = fixed
        self._rank = rank
        self.epoch = 0
        self._skip = 0  # batches of the current epoch to drop once (resume)
        self.shuffle = not fixed
        self.drop_last = False

    @property
    def rank(self) -> int:  # type: ignore[override]
        if self._rank is not None:
            return self._rank
        return dist.get_rank() if dist.is_available() and dist.is_initialized() else 0

    @rank.setter
    def rank(self, value: int) -> None:
        self._rank = value

    @property
    def num_replicas(self) -> int:  # type: ignore[override]
        return dist.get_world_size() if dist.is_available() and dist.is_initialized() else 1

    @num_replicas.setter
    def num_replicas(self, value: int) -> None:  # DistributedSampler API; the world size is read live
        pass

    @property
    def batch_size(self) -> int:
        """Images per batch: demos_per_batch * steps_per_demo * num_cameras."""
        return self.demos_per_batch * self.steps_per_demo * self.num_cameras

    def set_epoch(self, epoch: int) -> None:
        """Called by Lightning at each epoch start; changes the batches unless ``fixed``."""
        if int(epoch) != self.epoch:
            self._skip = 0  # a resume point belongs to its own epoch
        self.epoch = int(epoch)

    def resume(self, epoch: int, batches_done: int) -> None:
        """Continue epoch ``epoch`` after its first ``batches_done`` batches (see "Resuming mid-epoch").

        The next iteration yields ``batches_per_epoch - batches_done`` batches, identical to the tail of
        the uninterrupted epoch; later iterations are whole epochs again.
        """
        if not (isinstance(epoch, int) and epoch >= 0):
            raise FoldlabError(f"resume: epoch={epoch!r}: expected an integer >= 0")
        if not (isinstance(batches_done, int) and 0 <= batches_done <= self.batches_per_epoch):
            raise FoldlabError(
                f"resume: batches_done={batches_done!r}: expected an integer in [0, "
                f"{self.batches_per_epoch}] "
                "(batches_per_epoch); was the checkpoint written with another batches_per_epoch?"
            )
        self.epoch = epoch  # set here too: with workers, the first batches are drawn before set_epoch
        self._skip = batches_done

    def __len__(self) -> int:
        return self.batches_per_epoch

    def __iter__(self):
        rng = np.random.default_rng([self.seed, self.rank, 0 if self.fixed else self.epoch])
        skip, self._skip = self._skip, 0
        first = 0 if self.fixed else self.epoch * self.batches_per_epoch
        for i in range(self.batches_per_epoch):
            spec = self._draw(rng, first + i)
            if i >= skip:
                yield spec

    def _draw(self, rng: np.random.Generator, step: int = 0) -> BatchSpec:
        n = len(self.demo_ids)
        if n >= self.demos_per_batch:
            picks = rng.choice(n, size=self.demos_per_batch, replace=False)
        else:  # too few demos: all of them, then repeats
            picks = np.concatenate([rng.permutation(n), rng.integers(0, n, self.demos_per_batch - n)])
        demos = tuple(self.demo_ids[i] for i in picks)
        frames = np.stack([self._steps(rng, self.num_frames[d]) for d in demos])
        return BatchSpec(demos=demos, frames=frames, seed=int(rng.integers(0, 2**31 - 1)), step=step)

    def _steps(self, rng: np.random.Generator, num_frames: int) -> np.ndarray:
        if self.num_cameras > 1:
            return _stratified(rng, num_frames, self.steps_per_demo)
        # One camera: anchors stratified, each with a partner one frame away (inside the demo).
        anchors = _stratified(rng, num_frames, self.steps_per_demo // 2)
        step = rng.choice(np.array([-1, 1]), size=anchors.shape)
        partner = anchors + step
        partner = np.where((partner < 0) | (partner >= num_frames), anchors - step, partner)
        return np.stack([anchors, partner], axis=1).reshape(-1).astype(np.int64)


def _stratified(rng: np.random.Generator, num_frames: int, k: int) -> np.ndarray:
    """One frame drawn uniformly in each of k equal slices of [0, num_frames)."""
    edges = np.linspace(0.0, num_frames, k + 1)
    t = np.floor(edges[:-1] + rng.random(k) * (edges[1:] - edges[:-1])).astype(np.int64)
    return np.clip(t, 0, num_frames - 1)


class TimeContrastiveDataset(Dataset):
    """Builds a training batch (dict of tensors, see architecture.md) from a :class:`BatchSpec`.

    ``images`` (B, 3, S, S) float32 in [0, 1], ``demo`` (B,) int64 (``index.demo_number``), ``time`` (B,)
    float32 seconds, ``frame`` (B,) int64, ``position`` (B,) float32 (the frame's place in its demo, 0 first,
    1 last), ``camera`` (B,) int64 (position in ``index.cameras``).
    With ``augment``, one draw of its parameters per (demo, camera) of the batch.
    """

    def __init__(self, index: DemoIndex, cache: FrameCache, augment: Augment | None = None) -> None:
        self.index = index
        self.cache = cache
        self.augment = augment

    def _images(self, spec: BatchSpec, frames: np.ndarray) -> torch.Tensor:
        """The (demo, step, camera) images of ``frames`` (n_demos, n_steps) as (B, 3, S, S) floats."""
        n_demos, n_steps = frames.shape
        n_cams = len(self.index.cameras)
        size = self.cache.size
        # Gathered in the cache's own order (demo, camera, step), reordered once during the float conversion.
        pixels = np.empty((n_demos, n_cams, n_steps, size, size, 3), np.uint8)
        for d, demo_id in enumerate(spec.demos):
            np.take(self.cache.frames(demo_id), frames[d], axis=1, out=pixels[d])
        # (demo, step, camera, channel, y, x) in one numpy pass: numpy runs single-threaded, so no thread-pool
        # stalls when the loader shares cores with the training step.
        flat = np.empty((n_demos, n_steps, n_cams, 3, size, size), np.float32)
        np.multiply(pixels.transpose(0, 2, 1, 5, 3, 4), np.float32(1.0 / 255.0), out=flat, casting="unsafe")
        return torch.from_numpy(flat.reshape(-1, 3, size, size))

    def __getitem__(self, spec: BatchSpec) -> dict[str, torch.Tensor]:
        frames = np.asarray(spec.frames, dtype=np.int64)
        n_demos, n_steps = frames.shape
        n_cams = len(self.index.cameras)
        images = self._images(spec, frames)
        shape = (n_demos, n_steps, n_cams)
        demo = np.array([self.index.demo_number(d) for d in spec.demos], dtype=np.int64)
        fps = np.array([self.index.demos[d].fps for d in spec.demos], dtype=np.float64)
        time = (frames / fps[:, None]).astype(np.float32)
        length = np.array([max(self.index.demos[d].num_frames - 1, 1) for d in spec.demos], dtype=np.float64)
        position = (frames / length[:, None]).astype(np.float32)  # 0 at a demo's first frame, 1 at its last
        batch = {
            "images": images,
            "demo": torch.from_numpy(np.broadcast_to(demo[:, None, None], shape).reshape(-1).copy()),
            "time": torch.from_numpy(np.broadcast_to(time[:, :, None], shape).reshape(-1).copy()),
            "frame": torch.from_numpy(np.broadcast_to(frames[:, :, None], shape).reshape(-1).copy()),
            "position": torch.from_numpy(np.broadcast_to(position[:, :, None], shape).reshape(-1).copy()),
            "camera": torch.from_numpy(
                np.broadcast_to(np.arange(n_cams, dtype=np.int64), shape).reshape(-1).copy()
            ),
        }
        if self.augment is not None:
            # Group = batch slot of the demo x camera, so each sequence keeps one set of parameters.
            slot = torch.arange(n_demos)[:, None, None].expand(shape).reshape(-1)
            # The frame before each one (the first repeats itself), only when motion blur needs it.
            previous = self._images(spec, np.maximum(frames - 1, 0)) if self.augment.ghost else None
            batch["images"] = self.augment.apply_groups(
                images, slot * n_cams + batch["camera"], spec.seed, scenes=slot, step=spec.step,
                previous=previous,
            )
        return batch


def make_loader(
    dataset: TimeContrastiveDataset,
    sampler: MultiViewBatchSampler,
    num_workers: int = 0,
    pin_memory: bool = False,
) -> DataLoader:
    """A DataLoader that yields one ready batch per :class:`BatchSpec` (the dataset builds whole batches)."""
    return DataLoader(
        dataset,
        sampler=sampler,
        batch_size=None,
        num_workers=num_workers,
        persistent_workers=num_workers > 0,
        pin_memory=pin_memory,
    )


"""Trivial progress predictors that every evaluation row carries beside the method (EVALUATION.md).

A curve that merely counts frames scores well on clean, steady demos; these baselines show on which rows
the learned metric earns its keep. Each baseline maps a demo length ``T`` to a (T,) float64 curve in [0, 1].
"""

from __future__ import annotations

import zlib
from collections.abc import Callable, Sequence

import numpy as np

from foldlab.errors import FoldlabError

__all__ = ["BASELINES", "constant", "make_baselines", "mean_curve", "random", "resample", "time"]


def time(num_frames: int) -> np.ndarray:
    """Progress = elapsed fraction of the demo, ``t / (T - 1)`` (0 for a one-frame demo)."""
    if num_frames < 1:
        raise FoldlabError(f"num_frames must be >= 1, got {num_frames}")
    if num_frames == 1:
        return np.zeros(1)
    return np.arange(num_frames, dtype=np.float64) / (num_frames - 1)


def constant(num_frames: int, value: float = 0.5) -> np.ndarray:
    """Progress = ``value`` (0.5) on every frame."""
    return np.full(num_frames, float(value))


def random(num_frames: int, seed: int | str = 0) -> np.ndarray:
    """I.i.d. uniform progress in [0, 1], seeded (a string seed, e.g. the demo id, is hashed stably)."""
    if isinstance(seed, str):
        seed = zlib.crc32(seed.encode())
    return np.random.default_rng(seed).uniform(0.0, 1.0, size=num_frames)


def resample(curve: np.ndarray, num_frames: int) -> np.ndarray:
    """Linear resampling of a curve to ``num_frames`` points on the same normalised time axis [0, 1]."""
    curve = np.asarray(curve, dtype=np.float64).ravel()
    if curve.size == 0:
        raise FoldlabError("cannot resample an empty curve")
    if curve.size == 1:
        return np.full(num_frames, curve[0])
    src = np.linspace(0.0, 1.0, curve.size)
    return np.interp(np.linspace(0.0, 1.0, num_frames), src, curve)


def mean_curve(train_progress: Sequence[np.ndarray], num_frames: int, grid: int = 200) -> np.ndarray:
    """Per-index mean of the training demos' true progress: each curve resampled to ``grid`` points,
    averaged, then resampled to ``num_frames``."""
    curves = [np.asarray(c, dtype=np.float64) for c in train_progress if c is not None and len(c)]
    if not curves:
        raise FoldlabError("mean_curve needs at least one training demo with progress labels")
    mean = np.mean([resample(c, grid) for c in curves], axis=0)
    return resample(mean, num_frames)


def make_baselines(
    train_progress: Sequence[np.ndarray] | None = None,
) -> dict[str, Callable[[int, str], np.ndarray]]:
    """The baselines as ``name -> f(num_frames, demo_id)``; ``mean_curve`` only when training labels exist."""
    out: dict[str, Callable[[int, str], np.ndarray]] = {
        "time": lambda n, _id: time(n),
        "constant": lambda n, _id: constant(n),
        "random": lambda n, demo_id: random(n, seed=demo_id),
    }
    curves = [c for c in (train_progress or []) if c is not None and len(c)]
    if curves:
        # Averaged once here: every test demo only resamples it.
        mean = np.mean([resample(c, 200) for c in curves], axis=0)
        out["mean_curve"] = lambda n, _id: resample(mean, n)
    return {name: out[name] for name in BASELINES if name in out}


BASELINES = ("time", "mean_curve", "constant", "random")

"""foldlab from Python: a trained progress metric in three lines.

>>> import foldlab
>>> metric = foldlab.load("runs/quickstart/checkpoints/last.ckpt")      # a checkpoint or an exported bundle
>>> progress = metric.progress("data/synth-default/demo_0083")           # (T,) per frame, in [0, 1]

A recording is a demo folder (DATA.md), a list of camera files (one video or frame folder per camera, in
training-camera order), a :class:`foldlab.data.Demo`, or the frames themselves ((V, T, H, W, 3) uint8 RGB).
:meth:`Metric.details` adds the confidence band, :meth:`Metric.stream` scores frames one at a time (a live
camera, a robot), :meth:`Metric.embed` gives any recording's per-frame embeddings and :meth:`Metric.reward`
the RL reward (:class:`foldlab.tools.reward.ProgressReward`). Everything goes through one
:class:`foldlab.session.Session`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from foldlab.data import Demo
from foldlab.errors import FoldlabError
from foldlab.progress import ProgressDetails, ProgressStream
from foldlab.session import Session, open_session
from foldlab.tools.progress_job import resolve_inputs
from foldlab.tools.reward import ProgressReward

__all__ = ["FrameProgress", "Metric", "MetricStream", "load"]

Recording = str | Path | Sequence[str | Path] | Demo | np.ndarray


def load(
    path: str | Path,
    *,
    data: str | Path | None = None,
    cameras: Sequence[str] | None = None,
    device: str = "cpu",
    cache_dir: str | Path | None = None,
    trust: bool | None = None,
    **options: Any,
) -> Metric:
    """A trained metric from a checkpoint (experts from ``data``, by default its training dataset) or from an
    exported bundle folder. ``cameras``: the training cameras your recordings have, in order (default: all);
    ``options``: :class:`foldlab.session.ScoringOptions` fields (``aligner``, ``fusion``, ``max_step``, ...);
    those not given are the ones the checkpoint's run was scored with (``foldlab fit``'s ``evaluate_args``),
    else the defaults;
    ``trust``: see :meth:`foldlab.embed.Embedder.from_checkpoint` (checkpoints that could run code)."""
    session = open_session(
        path,
        data=data,
        camera_names=cameras,
        streams=len(cameras) if cameras else None,
        device=device,
        cache_dir=cache_dir,
        options=options,  # the fields given; the others as the checkpoint's run was scored
        progress_bar=False,
        trust=trust,
    )
    return Metric(session)


@dataclass(frozen=True)
class FrameProgress:
    """One frame's progress and its confidence band (``lower`` <= ``progress`` <= ``upper``)."""

    progress: float
    lower: float
    upper: float


class MetricStream:
    """Progress frame by frame: ``update(images)`` with one image per camera, (V, H, W, 3) uint8 RGB, a list,
    or a dict keyed by camera name; returns the frame's progress (``last`` holds its band)."""

    def __init__(self, session: Session) -> None:
        self.session = session
        self._stream: ProgressStream = session.stream()
        self.last: FrameProgress | None = None

    def reset(self) -> None:
        """Start a new recording."""
        self._stream.reset()
        self.last = None

    def update(self, images: np.ndarray | Sequence[np.ndarray] | Mapping[str, np.ndarray]) -> float:
        if isinstance(images, Mapping):
            missing = [c for c in self.session.cameras if c not in images]
            if missing:
                raise FoldlabError(
                    f"frame: no image for camera(s) {', '.join(missing)}; keys are "
                    f"{', '.join(map(str, images))}"
                )
            images = [images[c] for c in self.session.cameras]
        views = np.stack([np.asarray(v) for v in images])
        p = self._stream.update(self.session.embed_images(views))
        d = self._stream.last
        self.last = (
            FrameProgress(p, float(d.lower[0]), float(d.upper[0]))
            if d is not None
            else FrameProgress(p, math.nan, math.nan)
        )
        return p


class Metric:
    """A trained progress metric: the scorers of one :class:`foldlab.session.Session`."""

    def __init__(self, session: Session) -> None:
        self.session = session

    @property
    def cameras(self) -> list[str]:
        """The training cameras a recording must have, in order."""
        return list(self.session.cameras)

    def embed(self, recording: Recording, *, fps: float | None = None) -> np.ndarray:
        """The (V, T, d) float32 embeddings of ``recording`` (a demo folder, camera files, a Demo or (V, T, H,
        W, 3) uint8 RGB frames), one row per training camera: what :meth:`details` aligns to the experts.
        A guided model's rows are ``[main | guide]`` halves."""
        if isinstance(recording, np.ndarray):
            return self.session.embed(recording)
        demo = (
            recording
            if isinstance(recording, Demo)
            else resolve_inputs(
                [recording] if isinstance(recording, str | Path) else list(recording), fps=fps
            )
        )
        return self.session.embed_demo(demo, cache=False)  # a user's recording: read, never cached

    def details(self, recording: Recording, *, fps: float | None = None) -> ProgressDetails:
        """Progress with everything behind it: the band (``lower``, ``upper``, ``spread``), each expert's
        progress and fit cost, the candidates the fusion kept."""
        return self.session.estimator.score_details(self.embed(recording, fps=fps))

    def progress(self, recording: Recording, *, fps: float | None = None) -> np.ndarray:
        """Progress (T,) of every frame of ``recording`` (a demo folder, camera files, a Demo or frames)."""
        return self.details(recording, fps=fps).progress

    def stream(self) -> MetricStream:
        """A fresh stream: ``update(images)`` per frame (causal: it sees only the frames so far)."""
        return MetricStream(self.session)

    def reward(self, mode: str = "delta", scale: float = 1.0) -> ProgressReward:
        """The metric as an RL reward (``delta``: progress gained per step; ``absolute``: progress now)."""
        return ProgressReward(
            embedder=self.session.embedder,
            estimator=self.session.estimator,
            mode=mode,
            scale=scale,
            camera_names=self.session.cameras,
        )

    def __repr__(self) -> str:
        info = self.session.embedder.info
        return (
            f"Metric({getattr(info, 'checkpoint', None)!r}, cameras={self.cameras}, "
            f"{len(self.session.expert_embeddings)} experts)"
        )

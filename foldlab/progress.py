"""Progress from embeddings: align a demo to expert demos, read the experts' progress, fuse it.

``ProgressEstimator(experts, aligner, fusion, cameras, coordinate)`` (paper §4.3, DESIGN.md §5):

1. **cameras** turn a demo's embeddings (V, T, d) into channels to align (``foldlab.fusion.cameras``:
   ``mean`` of the cameras by default, ``concat``, or ``per_camera``);
2. the **aligner** (any ``ALIGNERS`` entry; the paper's ``progress_dtw`` by default) matches every demo
   frame t to a frame j_e(t) of each expert e, with a fit cost;
3. the expert's **coordinate** turns j into progress: ``time`` (the paper: ``j / (M_e - 1)``),
   ``arc_length`` (the normalised arc length of the expert's own embedding trajectory, flat while the
   expert pauses), ``consensus`` (the mean time fraction of the frames that the *other* experts align
   to frame j — label-free, and it averages out any one expert's pauses), or explicit per-expert
   labels (a list of (M_e,) arrays, e.g. annotated progress);
4. the **fusion** (any ``FUSIONS`` entry; the paper's ``paper`` by default) combines the candidates;
5. the **band** (``mad`` or ``calibrated``, :mod:`foldlab.fusion.band`) says how sure each frame's value is.

With ``smooth`` = w > 1, every embedding sequence (the experts' and each demo's) is first replaced by its
trailing mean over the last w frames (fewer at the start): causal, so a stream answers as the whole demo
does, and the experts and the demo lag alike, so the match does not shift.

Two readouts of a whole demo (``mode``):

* ``path`` (default for ``score``): one offline alignment of the whole demo; frame t's progress comes
  from the warping path (the mean matched expert frame where a symmetric pattern matches a run), and
  each expert's fit cost is its whole alignment's cost per path cell, the same for every frame.
* ``causal``: what a stream would have said at every frame — frame t's progress uses only frames
  ``0..t`` (an open-end alignment of the prefix), with that prefix's cost. ``stream()`` always works
  this way, and ``score(demo, mode="causal")`` equals feeding the demo to ``stream()`` frame by frame.

Inputs are checked: NaN/inf embeddings, empty sequences, experts shorter than 2 frames and dimension
or camera-count mismatches raise ``ValueError`` naming the input and its shape. A (T, d) array is
accepted as a single-camera demo (and an (M, d) array as a single-camera expert).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from foldlab.aligners.base import Aligner, OnlineAligner, PrefixOnlineAligner
from foldlab.coordinates import COORDINATES, expert_coordinates
from foldlab.errors import FoldlabError
from foldlab.fusion.band import BAND_LEVEL, BANDS, BandScale, band_z, calibrate_band, candidate_band
from foldlab.fusion.cameras import CameraFusion, build_camera_fusion
from foldlab.fusion.experts import ExpertFusion, Fused
from foldlab.registry import ALIGNERS, FUSIONS

__all__ = ["COORDINATES", "ProgressDetails", "ProgressEstimator", "ProgressStream", "trailing_mean"]

Mode = Literal["path", "causal"]


@dataclass(frozen=True)
class ProgressDetails:
    """Everything behind a progress curve; C candidates = (expert, channel) pairs in ``candidates``.

    ``progress`` (T,); ``expert_progress``, ``expert_index``, ``cost``, ``weights`` (C, T) float64;
    ``kept`` (C, T) bool (the candidates the fusion used); ``candidates``: list of (expert, channel);
    ``spread``, ``lower``, ``upper`` (T,): the confidence band (:mod:`foldlab.fusion.band`): the kept
    candidates' scaled MAD and the band around ``progress`` at the estimator's ``band_level``
    (``z * spread`` each side, or the calibrated ``q * (spread + floor)``).
    """

    progress: np.ndarray
    expert_progress: np.ndarray
    expert_index: np.ndarray
    cost: np.ndarray
    kept: np.ndarray
    weights: np.ndarray
    candidates: list[tuple[int, int]]
    spread: np.ndarray
    lower: np.ndarray
    upper: np.ndarray


def _check_array(arr: Any, name: str) -> np.ndarray:
    a = np.asarray(arr)
    if a.dtype.kind not in "fiu":
        raise FoldlabError(f"{name}: expected a float array; got dtype {a.dtype} (shape {a.shape})")
    return a


def _check_finite(a: np.ndarray, name: str) -> None:
    if not np.all(np.isfinite(a)):
        bad = tuple(int(i) for i in np.argwhere(~np.isfinite(a))[0])
        raise FoldlabError(
            f"{name}: non-finite value {a[bad]} at index {bad} (shape {a.shape}); embeddings must be finite"
        )


def trailing_mean(x: np.ndarray, window: int) -> np.ndarray:
    """(V, T, d) -> (V, T, d): frame t replaced by the mean of frames max(0, t - window + 1) .. t."""
    if window == 1:
        return x
    c = np.cumsum(x, axis=1)
    c[:, window:] = c[:, window:] - c[:, :-window].copy()
    counts = np.minimum(np.arange(1, x.shape[1] + 1), window)
    return c / counts[None, :, None]


def _check_window(smooth: Any) -> int:
    if isinstance(smooth, bool) or not isinstance(smooth, (int, np.integer)) or smooth < 1:
        raise FoldlabError(
            f"smooth: {smooth!r} is not a window; give a whole number of frames >= 1 (1 = none)"
        )
    return int(smooth)


class ProgressEstimator:
    """Per-frame task progress of a demo, from its embeddings and a few experts' embeddings.

    Args:
        experts: one (V, M_e, d) array per expert (an (M_e, d) array is a single-camera expert);
            every expert needs at least 2 frames and the same V and d.
        aligner: an ``ALIGNERS`` name, a spec dict (``{"name": "progress_dtw", "max_step": 3}``) or an
            aligner instance.
        fusion: a ``FUSIONS`` name, spec dict or instance (``ExpertFusion``).
        cameras: ``mean``, ``concat``, ``per_camera`` or a ``CameraFusion`` instance (``mean`` here; the
            sessions of every command and of ``foldlab.load`` default to ``per_camera``, README "Training").
        coordinate: ``time``, ``arc_length``, ``consensus``, or a list of (M_e,) arrays.
        mode: default readout of ``score`` (``path`` or ``causal``; see the module docstring).
        band_level: nominal level of the per-frame confidence band of ``score_details`` (default 0.9).
        band: ``calibrated`` (the kept candidates' spread scaled so that, scoring each expert against the
            others, the band covers its own coordinate on a ``band_level`` share of its frames; label-free,
            needs 2 experts) or ``mad`` (``z`` times that spread); ``None`` (default): calibrated with 2
            experts or more, else mad.
        smooth: frames of the trailing mean over every embedding sequence before it is aligned (1, the
            default: none; see the module docstring).
    """

    def __init__(
        self,
        experts: Sequence[np.ndarray],
        aligner: str | dict[str, Any] | Aligner = "progress_dtw",
        fusion: str | dict[str, Any] | ExpertFusion = "paper",
        cameras: str | CameraFusion = "mean",
        coordinate: str | Sequence[np.ndarray] = "time",
        mode: Mode = "path",
        band_level: float = BAND_LEVEL,
        band: str | None = None,
        smooth: int = 1,
    ) -> None:
        self.smooth = _check_window(smooth)
        band_z(band_level)  # a bad level fails here, not at the first frame
        self.band_level = float(band_level)
        if band is not None and band not in BANDS:
            raise FoldlabError(f"band: {band!r} is not known; choose one of {', '.join(BANDS)}")
        self._band_scales: dict[str, BandScale] = {}
        self.aligner = ALIGNERS.build(aligner)
        if not callable(getattr(self.aligner, "align", None)):
            raise FoldlabError(f"aligner: {self.aligner!r} has no align(query, expert) method")
        self.fusion = FUSIONS.build(fusion)
        if not callable(getattr(self.fusion, "fuse", None)):
            raise FoldlabError(f"fusion: {self.fusion!r} has no fuse(progress, cost) method")
        self.cameras = build_camera_fusion(cameras)
        if mode not in ("path", "causal"):
            raise FoldlabError(f"mode: {mode!r} is not supported; choose 'path' or 'causal'")
        self.mode = mode
        self.experts = self._check_experts(experts)
        self.n_cameras, _, self.dim = self.experts[0].shape
        # channels[k][e]: expert e's k-th channel, (M_e, d'), of the smoothed embeddings
        per_expert = [self.cameras.channels(trailing_mean(e, self.smooth)) for e in self.experts]
        self.n_channels = per_expert[0].shape[0]
        self.channels = [[np.ascontiguousarray(pe[k]) for pe in per_expert] for k in range(self.n_channels)]
        self.candidates = [(e, k) for k in range(self.n_channels) for e in range(len(self.experts))]
        self.coordinate = coordinate if isinstance(coordinate, str) else "labels"
        self.coordinates = self._coordinates(coordinate)  # coordinates[k][e]: (M_e,)
        if band == "calibrated" and len(self.experts) < 2:
            raise FoldlabError(
                "band calibrated: needs at least 2 experts (each is scored against the others); got 1. "
                "Add experts or use band mad"
            )
        self.band = band or ("calibrated" if len(self.experts) >= 2 else "mad")

    # -- inputs ---------------------------------------------------------------------------------
    @staticmethod
    def _check_experts(experts: Sequence[np.ndarray]) -> list[np.ndarray]:
        if isinstance(experts, np.ndarray) and experts.ndim in (2, 3):
            raise FoldlabError(
                f"experts: expected a list of (V, M, d) arrays; got one array of shape {experts.shape} "
                f"(wrap a single expert in a list)"
            )
        out = []
        for i, e in enumerate(experts):
            a = _check_array(e, f"experts[{i}]")
            if a.ndim == 2:
                a = a[None]
            if a.ndim != 3:
                raise FoldlabError(
                    f"experts[{i}]: expected shape (cameras, frames, dim) or (frames, dim); got {a.shape}"
                )
            if a.shape[1] < 2:
                raise FoldlabError(
                    f"experts[{i}]: {a.shape[1]} frame(s) (shape {a.shape}); an expert needs at least 2 "
                    f"frames "
                    f"(its progress runs from frame 0 to frame M-1)"
                )
            if a.shape[0] == 0 or a.shape[2] == 0:
                raise FoldlabError(f"experts[{i}]: empty camera or embedding axis (shape {a.shape})")
            _check_finite(a, f"experts[{i}]")
            if out and (a.shape[0], a.shape[2]) != (out[0].shape[0], out[0].shape[2]):
                raise FoldlabError(
                    f"experts[{i}]: shape {a.shape} has {a.shape[0]} camera(s) and dimension {a.shape[2]}, "
                    f"but "
                    f"experts[0] has shape {out[0].shape}; all experts need the same cameras and dimension"
                )
            out.append(np.ascontiguousarray(a, dtype=np.float64))
        if not out:
            raise FoldlabError("experts: an empty list; at least one expert is needed")
        return out

    def _check_demo(self, demo: np.ndarray) -> np.ndarray:
        a = _check_array(demo, "demo")
        if a.ndim == 2 and self.n_cameras == 1:
            a = a[None]
        expected = f"({self.n_cameras}, T, {self.dim})" + (
            f" or (T, {self.dim})" if self.n_cameras == 1 else ""
        )
        if a.ndim != 3 or a.shape[0] != self.n_cameras or a.shape[2] != self.dim:
            raise FoldlabError(f"demo: shape {a.shape} does not match the experts; expected {expected}")
        if a.shape[1] == 0:
            raise FoldlabError(f"demo: an empty sequence (shape {a.shape}); at least 1 frame is needed")
        _check_finite(a, "demo")
        return np.ascontiguousarray(a, dtype=np.float64)

    # -- coordinates ----------------------------------------------------------------------------
    def _coordinates(self, coordinate: str | Sequence[np.ndarray]) -> list[list[np.ndarray]]:
        """coordinates[k][e]: (M_e,). Given arrays are (M_e,) per expert, shared by the channels, or
        (channels, M_e): each channel's own (a bundle of a per-camera coordinate stores them so)."""
        lengths = [e.shape[1] for e in self.experts]
        if not isinstance(coordinate, str):
            labels = list(coordinate)
            if len(labels) != len(self.experts):
                raise FoldlabError(f"coordinate: {len(labels)} label arrays for {len(self.experts)} experts")
            out: list[list[np.ndarray]] = [[] for _ in range(self.n_channels)]
            for i, (lab, m) in enumerate(zip(labels, lengths, strict=True)):
                lab = np.asarray(lab, dtype=np.float64)
                per_channel = lab.reshape(1, -1).repeat(self.n_channels, 0) if lab.ndim == 1 else lab
                if per_channel.shape != (self.n_channels, m) or not np.all(np.isfinite(lab)):
                    raise FoldlabError(
                        f"coordinate[{i}]: expected {m} finite values (expert {i}'s frames), or "
                        f"({self.n_channels}, {m}) for one row per channel; got shape {lab.shape}"
                    )
                for k in range(self.n_channels):
                    out[k].append(per_channel[k])
            return out
        return [expert_coordinates(coordinate, chan) for chan in self.channels]

    def _lookup(self, index: np.ndarray) -> np.ndarray:
        """Candidates' coordinates at (fractional) expert indices (C, T), linearly interpolated."""
        if not hasattr(self, "_flat"):
            coords = [self.coordinates[k][e] for e, k in self.candidates]
            self._flat = np.concatenate(coords)
            self._off = np.cumsum([0] + [len(c) for c in coords[:-1]])[:, None]
            self._last = np.array([len(c) - 1 for c in coords])[:, None]
        lo = np.floor(index).astype(np.int64)
        frac = index - lo
        hi = np.minimum(lo + 1, self._last)
        # (1 - frac) * a + frac * b is exactly a at integer indices, the common case
        return (1.0 - frac) * self._flat[self._off + lo] + frac * self._flat[self._off + hi]

    # -- offline --------------------------------------------------------------------------------
    def score(self, demo: np.ndarray, mode: Mode | None = None) -> np.ndarray:
        """Progress (T,) of every frame of ``demo`` (V, T, d), or (T, d) with one camera."""
        return self.score_details(demo, mode).progress

    def score_details(self, demo: np.ndarray, mode: Mode | None = None) -> ProgressDetails:
        """``score`` with the per-candidate progress, matched indices, costs and the fusion's choice."""
        mode = self.mode if mode is None else mode
        if mode not in ("path", "causal"):
            raise FoldlabError(f"mode: {mode!r} is not supported; choose 'path' or 'causal'")
        x = self._check_demo(demo)
        t = x.shape[1]
        c = len(self.candidates)
        index = np.empty((c, t))
        cost = np.empty((c, t))
        if mode == "causal":
            stream = self.stream()
            for i in range(t):
                index[:, i], cost[:, i] = stream._step_frame(x[:, i, :])
        else:
            chans = self.cameras.channels(trailing_mean(x, self.smooth))
            ne = len(self.experts)
            for k in range(self.n_channels):
                rows = _align_many(self.aligner, [chans[k]], self.channels[k])[0]
                for e, a in enumerate(rows):
                    index[k * ne + e] = a.expert_index(t)
                    cost[k * ne + e] = a.cost / len(a.path)
        return self._fuse(index, cost, mode)

    def _fuse(self, index: np.ndarray, cost: np.ndarray, mode: Mode) -> ProgressDetails:
        prog = self._lookup(index)
        fused: Fused = self.fusion.fuse(prog, cost)
        progress = np.asarray(fused.progress, dtype=np.float64).reshape(-1)
        kept = np.asarray(fused.kept, dtype=bool).reshape(prog.shape)
        scale = self.band_scale(mode) if self.band == "calibrated" else None
        band = candidate_band(prog, kept, progress, self.band_level, scale)
        return ProgressDetails(
            progress=progress,
            expert_progress=prog,
            expert_index=index,
            cost=cost,
            kept=kept,
            weights=np.asarray(fused.weights, dtype=np.float64).reshape(prog.shape),
            candidates=list(self.candidates),
            spread=band.spread,
            lower=band.lower,
            upper=band.upper,
        )

    # -- confidence band ------------------------------------------------------------------------
    def band_scale(self, mode: Mode | None = None) -> BandScale:
        """The calibrated band's scale for ``mode``'s readout, fitted once: every expert scored against the
        others (same aligner, fusion, cameras and coordinates), its fused progress against its own
        coordinate (the mean over channels)."""
        mode = self.mode if mode is None else mode
        if mode not in self._band_scales:
            errors, spreads = [], []
            for e in range(len(self.experts)):
                others = [i for i in range(len(self.experts)) if i != e]
                sub = ProgressEstimator(
                    [self.experts[i] for i in others],
                    aligner=self.aligner,
                    fusion=self.fusion,
                    cameras=self.cameras,
                    coordinate=[self.coordinates[0][i] for i in others],
                    mode=mode,
                    band_level=self.band_level,
                    band="mad",
                    smooth=self.smooth,
                )
                # each channel's own coordinates, not channel 0's
                sub.coordinates = [[chan[i] for i in others] for chan in self.coordinates]
                d = sub.score_details(self.experts[e])
                own = np.mean([chan[e] for chan in self.coordinates], axis=0)
                errors.append(d.progress - own)
                spreads.append(d.spread)
            self._band_scales[mode] = calibrate_band(
                np.concatenate(errors), np.concatenate(spreads), self.band_level
            )
        return self._band_scales[mode]

    # -- streaming ------------------------------------------------------------------------------
    def stream(self) -> ProgressStream:
        """A fresh stream: ``.update(embedding (V, d)) -> progress`` one frame at a time."""
        return ProgressStream(self)

    def __repr__(self) -> str:
        return (
            f"ProgressEstimator({len(self.experts)} experts, aligner={self.aligner!r}, "
            f"fusion={self.fusion!r}, "
            f"cameras={self.cameras.name!r}, coordinate={self.coordinate!r}, mode={self.mode!r}, "
            f"band={self.band!r}, smooth={self.smooth})"
        )


class ProgressStream:
    """Streaming progress: feed one frame's embeddings at a time (causal, as in monitoring or RL)."""

    def __init__(self, estimator: ProgressEstimator) -> None:
        self.estimator = estimator
        self._online: list[OnlineAligner] = [_online(estimator.aligner, chan) for chan in estimator.channels]
        self.t = 0
        #: the details of the last update (C candidates x 1 frame)
        self.last: ProgressDetails | None = None
        self._cut_before = 0  # cut frames of the demos before the last reset
        self._recent: deque[np.ndarray] = deque(maxlen=estimator.smooth)  # the trailing mean's frames

    @property
    def cut_frames(self) -> int:
        """Frames, since this stream was made, where a bounded streaming aligner (``guided_dtw``'s
        ``stream_window``) forgot a match that the whole prefix's alignment would still have moved: 0 means
        every answer was the exact one. Summed over channels (a frame cut in two cameras counts twice);
        aligners that forget nothing count 0."""
        return self._cut_before + sum(int(getattr(o, "cut_frames", 0)) for o in self._online)

    def reset(self) -> None:
        """Start a new demo."""
        self._cut_before = self.cut_frames
        for o in self._online:
            o.reset()
        self._recent.clear()
        self.t = 0
        self.last = None

    def _step_frame(self, frame: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One checked (V, d) frame: its trailing mean's channels, one step of every channel's aligner."""
        self._recent.append(frame)
        if len(self._recent) > 1:
            frame = np.mean(self._recent, axis=0)
        chans = self.estimator.cameras.channels(frame[:, None, :])[:, 0, :]
        idx, cost = zip(*(o.step(chans[k]) for k, o in enumerate(self._online)), strict=True)
        self.t += 1
        return np.concatenate(idx).astype(np.float64), np.concatenate(cost)

    def update(self, embedding: np.ndarray) -> float:
        """Consume frame ``t``'s embeddings (V, d) — or (d,) with one camera — and return its progress."""
        est = self.estimator
        a = _check_array(embedding, f"frame {self.t}")
        if a.ndim == 1 and est.n_cameras == 1:
            a = a[None]
        if a.shape != (est.n_cameras, est.dim):
            raise FoldlabError(
                f"frame {self.t}: embedding of shape {a.shape}; expected ({est.n_cameras}, {est.dim})"
            )
        _check_finite(a, f"frame {self.t}")
        idx, cost = self._step_frame(a.astype(np.float64))
        self.last = est._fuse(idx[:, None], cost[:, None], "causal")
        return float(self.last.progress[0])


def _align_many(aligner: Any, queries: list[np.ndarray], experts: list[np.ndarray]) -> list[list[Any]]:
    if callable(getattr(aligner, "align_many", None)):
        return aligner.align_many(queries, experts)
    return [[aligner.align(q, e) for e in experts] for q in queries]


def _online(aligner: Any, experts: list[np.ndarray]) -> OnlineAligner:
    if callable(getattr(aligner, "online", None)):
        return aligner.online(experts)
    return PrefixOnlineAligner(aligner, experts)

"""Expert progress coordinates: the progress value of every frame of every expert, without labels.

An aligner matches a demo frame to expert frame j; the expert's *coordinate* turns j into progress
(DESIGN.md §5). Each coordinate is one function ``f(experts) -> coordinates``: ``experts`` are the
experts' embedding trajectories of one channel, a list of (M_e, d) float64 arrays, and the result is one
(M_e,) array per expert, from 0 at its first frame to 1 at its last (non-decreasing). A coordinate may
look at every expert (``consensus`` aligns them to each other), never at labels.

``COORDINATES`` maps a name to its function; :func:`expert_coordinates` builds by name:

* ``time``: the paper's ``j / (M_e - 1)``; rises through an expert's pauses.
* ``arc_length``: the normalised arc length of the expert's own embedding trajectory (flat while the
  embedding does not move).
* ``consensus``: the mean time fraction of the frames that every expert (itself included) aligns to
  frame j with canonical DTW, made non-decreasing: one expert's pause is averaged out by the others.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence

import numpy as np

from foldlab.errors import FoldlabError

__all__ = ["COORDINATES", "arc_length", "consensus", "expert_coordinates", "time_fraction"]

Coordinate = Callable[[Sequence[np.ndarray]], list[np.ndarray]]


def _time(m: int) -> np.ndarray:
    return np.arange(m, dtype=np.float64) / (m - 1)


def time_fraction(experts: Sequence[np.ndarray]) -> list[np.ndarray]:
    """The paper's coordinate: expert frame j is at ``j / (M_e - 1)``."""
    return [_time(len(y)) for y in experts]


def _normalised_cumsum(steps: np.ndarray, i: int, name: str) -> np.ndarray:
    total = steps.sum()
    if not total > 0:
        warnings.warn(
            f"coordinate={name!r}: expert {i}'s embedding never moves; its time fraction is used instead",
            RuntimeWarning,
            stacklevel=4,
        )
        return _time(len(steps) + 1)
    return np.concatenate([[0.0], np.cumsum(steps)]) / total


def arc_length(experts: Sequence[np.ndarray]) -> list[np.ndarray]:
    """Each expert's normalised arc length: flat while its embedding stays put."""
    return [
        _normalised_cumsum(np.linalg.norm(np.diff(y, axis=0), axis=1), i, "arc_length")
        for i, y in enumerate(experts)
    ]


def consensus(experts: Sequence[np.ndarray]) -> list[np.ndarray]:
    """Each expert frame's mean time fraction over the experts (itself included), via canonical DTW."""
    return _cross_average(experts, time_fraction(experts))


def _smoothed(y: np.ndarray, window: int) -> np.ndarray:
    """A centred moving average over ``window`` frames (edges padded with the end frames)."""
    if window <= 1 or len(y) < 3:
        return y
    half = window // 2
    padded = np.concatenate([np.repeat(y[:1], half, 0), y, np.repeat(y[-1:], half, 0)])
    kernel = np.ones(2 * half + 1) / (2 * half + 1)
    return np.stack([np.convolve(padded[:, k], kernel, mode="valid") for k in range(y.shape[1])], axis=1)


def floored_steps(experts: Sequence[np.ndarray], quantile: float = 0.3, smooth: int = 3) -> list[np.ndarray]:
    """Per-frame embedding motion above a noise floor, one (M_e - 1,) array per expert.

    The trajectory is smoothed over ``smooth`` frames (jitter of a still scene averages out), then each step's
    length has the floor subtracted (clamped at 0). The floor is the ``quantile`` of every expert's step
    lengths pooled: the typical motion of the stillest frames, which the experts' pauses and idle moments set.
    """
    steps = [np.linalg.norm(np.diff(_smoothed(y, smooth), axis=0), axis=1) for y in experts]
    floor = float(np.quantile(np.concatenate(steps), quantile)) if quantile > 0 else 0.0
    return [np.maximum(s - floor, 0.0) for s in steps]


def arc_length_floor(
    experts: Sequence[np.ndarray], quantile: float = 0.3, smooth: int = 3
) -> list[np.ndarray]:
    """Arc length of the smoothed trajectory counting only motion above the noise floor
    (:func:`floored_steps`)."""
    return [
        _normalised_cumsum(s, i, "arc_length_floor")
        for i, s in enumerate(floored_steps(experts, quantile, smooth))
    ]


def _cross_average(experts: Sequence[np.ndarray], own: list[np.ndarray]) -> list[np.ndarray]:
    """Each expert frame's mean of ``own`` coordinates at the frames every expert aligns to it (DTW)."""
    from foldlab.aligners.dtw import DTW

    if len(experts) == 1:
        return own
    grid = DTW(step_pattern="symmetric2").align_many(list(experts), list(experts))
    out = []
    for e, y in enumerate(experts):
        acc = np.zeros(len(y))
        for f in range(len(experts)):
            idx = grid[e][f].expert_index(len(y))
            acc += np.interp(idx, np.arange(len(own[f])), own[f])
        c = np.maximum.accumulate(acc / len(experts))
        out.append((c - c[0]) / (c[-1] - c[0]) if c[-1] > c[0] else own[e])
    return out


def consensus_arc(experts: Sequence[np.ndarray], quantile: float = 0.3, smooth: int = 3) -> list[np.ndarray]:
    """:func:`consensus` over the experts' floored arc lengths instead of their time fractions.

    Frame j of expert e gets the mean, over the experts (e included), of the floored arc-length coordinate of
    the frame each aligns to j: a pause of one expert does not advance it (its embedding does not move, and
    the others did not pause there), and one expert's embedding noise is averaged over the others.
    """
    return _cross_average(experts, arc_length_floor(experts, quantile, smooth))


COORDINATES: dict[str, Coordinate] = {
    "time": time_fraction,
    "arc_length": arc_length,
    "consensus": consensus,
    "arc_length_floor": arc_length_floor,
    "consensus_arc": consensus_arc,
}


def expert_coordinates(name: str, experts: Sequence[np.ndarray]) -> list[np.ndarray]:
    """The coordinate ``name`` (a ``COORDINATES`` key) of each expert trajectory in ``experts`` ((M_e, d))."""
    if name not in COORDINATES:
        raise FoldlabError(
            f"coordinate: {name!r} is not supported; choose one of {', '.join(COORDINATES)} "
            f"or pass one (M_e,) array of labels per expert"
        )
    return COORDINATES[name](experts)

"""Canonical dynamic time warping (``dtw``) and its open-end form (``open_end_dtw``), numba-compiled.

Conventions (the same as dtw-python's ``dtw(x, y, dist_method="euclidean", step_pattern=...,
open_end=...)``, and tested against it):

* local cost: Euclidean distance between frames; the cost is the plain accumulated sum along the
  path with the step pattern's weights, **unnormalised**. (dtaidistance and tslearn return instead
  the square root of a sum of squared distances; compare with care.)
* ``step_pattern``: ``symmetric1`` (every step weight 1), ``symmetric2`` (diagonal steps weight 2,
  the first cell counted once; dtw-python's default), ``asymmetric`` (the query index advances by one
  every step, the expert index by 0, 1 or 2). Formulas in ``foldlab.aligners.kernels``.
* start (0, 0); end (N-1, M-1), or with ``open_end`` the last-row cell with the lowest cost
  *normalised* by the pattern's normalisation (symmetric2: N + j + 1; asymmetric: N; symmetric1 has
  none, so its raw cost). The normalised choice keeps symmetric2 from preferring short ends merely
  because fewer cells are summed; the reported ``cost`` is still the raw accumulated cost there.
* ``window``: Sakoe-Chiba band ``|i - j| <= window`` (no slope correction, as dtw-python's
  ``sakoechiba``). A closed end needs ``window >= |N - M|``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

import numpy as np

from foldlab.aligners import kernels as K
from foldlab.aligners.base import (
    Aligner,
    Alignment,
    PackedOnlineAligner,
    PairBatch,
    as_sequence,
    pack_sequences,
)
from foldlab.errors import FoldlabError
from foldlab.registry import ALIGNERS

__all__ = ["DTW", "DTWOnline", "OpenEndDTW"]

StepPattern = Literal["symmetric1", "symmetric2", "asymmetric"]
_DTYPES = {"float64": np.float64, "float32": np.float32}


def _dtype(name: str) -> type:
    if name not in _DTYPES:
        raise FoldlabError(f"dtype: {name!r} is not supported; choose one of {sorted(_DTYPES)}")
    return _DTYPES[name]


@ALIGNERS.register(name="dtw")
class DTW(Aligner):
    """Canonical DTW.

    Args:
        step_pattern: ``symmetric1``, ``symmetric2`` or ``asymmetric`` (dtw-python's definitions).
        open_end: let the path end at any expert frame (chosen by normalised cost, see module doc).
        window: Sakoe-Chiba band half-width in frames, or ``None`` for no band.
        dtype: precision of the local costs (``float64``; ``float32`` is about twice as fast).
            Accumulated costs are float64 either way.
    """

    def __init__(
        self,
        step_pattern: StepPattern = "symmetric2",
        open_end: bool = False,
        window: int | None = None,
        dtype: Literal["float64", "float32"] = "float64",
    ) -> None:
        if step_pattern not in K.STEP_PATTERNS:
            raise FoldlabError(
                f"step_pattern: {step_pattern!r} is not supported; choose one of {sorted(K.STEP_PATTERNS)}"
            )
        if window is not None and (int(window) != window or window < 0):
            raise FoldlabError(f"window: expected None or an integer >= 0 (frames); got {window!r}")
        self.step_pattern = step_pattern
        self.open_end = bool(open_end)
        self.window = None if window is None else int(window)
        self.dtype = dtype
        self._np_dtype = _dtype(dtype)

    @property
    def _pattern(self) -> int:
        return K.STEP_PATTERNS[self.step_pattern]

    @property
    def _window(self) -> int:
        return -1 if self.window is None else self.window

    def _no_path(self, n: int, m: int, where: str) -> ValueError:
        hints = []
        if self.window is not None:
            hints.append("window >= N - M" if self.open_end else "window >= |N - M|")
        if self.step_pattern == "asymmetric" and not self.open_end:
            hints.append(
                "M - 1 <= 2 (N - 1), as asymmetric moves the expert index by at most 2 per query frame"
            )
        return ValueError(
            f"{where}: no warping path of query length N={n} and expert length M={m} satisfies "
            f"step_pattern={self.step_pattern!r}, window={self.window}, open_end={self.open_end}"
            + (f" (needs {'; '.join(hints)})" if hints else "")
        )

    def align(self, query: np.ndarray, expert: np.ndarray) -> Alignment:
        """Align ``query`` (N, d) to ``expert`` (M, d); see the module docstring for the conventions."""
        x = as_sequence(query, "query").astype(self._np_dtype, copy=False)
        y = as_sequence(expert, "expert", dim=x.shape[1])
        yt, _ = pack_sequences([y], self._np_dtype)
        n, m = len(x), len(y)
        buf = np.empty((n + m, 2), dtype=np.int64)
        cost, first = K.dtw_pair(x, yt, 0, m, self._pattern, self._window, self.open_end, buf)
        if not np.isfinite(cost):
            raise self._no_path(n, m, "align")
        return Alignment(float(cost), buf[first:].copy())

    def align_many(
        self, queries: Sequence[np.ndarray], experts: Sequence[np.ndarray]
    ) -> list[list[Alignment]]:
        """Every query against every expert (``result[q][e]``), pairs in parallel (numba ``prange``)."""
        return self._run(PairBatch.every_pair(queries, experts, self._np_dtype), "align_many")

    def align_grouped(
        self, queries: Sequence[np.ndarray], expert_groups: Sequence[Sequence[np.ndarray]]
    ) -> list[list[Alignment]]:
        """``queries[g]`` against every expert of ``expert_groups[g]`` (``result[g][e]``), all pairs of all
        groups in one parallel batch (e.g. every camera against its own view of every expert)."""
        return self._run(PairBatch.grouped(queries, expert_groups, self._np_dtype), "align_grouped")

    def _run(self, b: PairBatch, where: str) -> list[list[Alignment]]:
        sizes = np.array(
            [len(b.qs[q]) + len(b.es[e]) for q, e in zip(b.pq, b.pe, strict=True)], dtype=np.int64
        )
        poff = np.zeros(len(sizes) + 1, dtype=np.int64)
        poff[1:] = np.cumsum(sizes)
        paths = np.empty((int(poff[-1]), 2), dtype=np.int64)
        costs = np.empty(len(sizes), dtype=np.float64)
        first = np.empty(len(sizes), dtype=np.int64)
        K.dtw_many(
            b.xs,
            b.qoff,
            b.yt,
            b.eoff,
            b.pq,
            b.pe,
            self._pattern,
            self._window,
            self.open_end,
            costs,
            paths,
            poff,
            first,
        )
        flat = []
        for p in range(len(sizes)):
            if not np.isfinite(costs[p]):
                raise self._no_path(len(b.qs[b.pq[p]]), len(b.es[b.pe[p]]), f"{where}: {b.names[p]}")
            flat.append(Alignment(float(costs[p]), paths[poff[p] + first[p] : poff[p + 1]].copy()))
        return b.nest(flat)

    def online(self, experts: Sequence[np.ndarray]) -> DTWOnline:
        """Streaming open-end DTW against ``experts`` (a closed-end aligner streams as its open-end twin)."""
        return DTWOnline(experts, self)


@ALIGNERS.register(name="open_end_dtw")
class OpenEndDTW(DTW):
    """Open-end DTW: canonical DTW whose path may end at any expert frame (``DTW(open_end=True)``)."""

    def __init__(
        self,
        step_pattern: StepPattern = "symmetric2",
        window: int | None = None,
        dtype: Literal["float64", "float32"] = "float64",
    ) -> None:
        super().__init__(step_pattern=step_pattern, open_end=True, window=window, dtype=dtype)


class DTWOnline(PackedOnlineAligner):
    """Row-by-row open-end DTW against many experts: O(sum M * d) work and memory per frame.

    ``step`` after frames ``x[0..t]`` equals ``DTW(..., open_end=True).align(x[:t+1], expert)``: its end
    index and cost. An expert that the window makes unreachable reports cost ``inf``.
    """

    def __init__(self, experts: Sequence[np.ndarray], aligner: DTW) -> None:
        super().__init__(experts, aligner._np_dtype)
        self.aligner = aligner
        total = self._yt.shape[1]
        self._prev = np.empty(total, dtype=np.float64)
        self._cur = np.empty(total, dtype=np.float64)
        self._lc = np.empty(total, dtype=aligner._np_dtype)
        self._dirs = np.empty(total, dtype=np.int8)

    def step(self, frame: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x = np.ascontiguousarray(self._check_frame(frame), dtype=self.aligner._np_dtype)
        K.dtw_online_step(
            x,
            self._yt,
            self._eoff,
            self._t,
            self._prev,
            self._cur,
            self._lc,
            self._dirs,
            self.aligner._pattern,
            self.aligner._window,
            self._idx,
            self._cost,
        )
        self._prev, self._cur = self._cur, self._prev
        self._t += 1
        return self._idx.copy(), self._cost.copy()

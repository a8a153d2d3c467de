"""The paper's aligner (``progress_dtw``): open end, expert index free to move back, bounded steps.

Paper §4.2 / DESIGN.md §4: canonical DTW with the endpoint constraint removed (open end) and the
monotonicity constraint relaxed on the expert axis, so that a demonstrator who undoes a fold is
aligned back to an earlier expert frame; the expert index moves at most ``max_step`` frames per query
frame (the paper: 10 frames, about 1 s at 10 fps).

Recursion (``c`` = Euclidean local cost, ``s`` = ``max_step``, ``f`` = ``free_step``, ``l`` =
``step_penalty``)::

    D[0, 0] = c[0, 0]      D[0, j > 0] = inf  (start at the expert's first frame; all j if open_begin)
    D[i, j] = c[i, j] + min(D[i-1, k] + pen(|k - j|) for |k - j| <= s)
    pen(d)  = 0 for d <= f, l * (d - f) beyond  (the paper: f = s, a hard bound and nothing else)
    cost    = min_j D[N-1, j]                  (open end), path backtracked from that j

A small free step keeps the matched frame from jumping on one misleading frame (an arm moving, a
cloth seen badly); the penalised steps beyond it still let a demo that is several times faster than
the expert be followed, at a price per frame (README "Training", ninth round).

Each query frame is matched to exactly one expert frame and pays its local cost once, so every path
has N cells and costs of different experts against one query are directly comparable. (dtw-python's
slope weights count the cells that a step skips, which has no meaning once the expert axis may run
backwards, so no weights are used.) Ties go to the lowest expert index.

Speed: experts are stored once, transposed and concatenated, in ``float32`` by default (accumulated
costs stay float64); a streaming step is one compiled call for all experts.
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
from foldlab.aligners.dtw import _dtype
from foldlab.errors import FoldlabError
from foldlab.registry import ALIGNERS

__all__ = ["ProgressDTW", "ProgressDTWOnline"]


@ALIGNERS.register(name="progress_dtw")
class ProgressDTW(Aligner):
    """The paper's aligner: open end, non-monotone on the expert axis, at most ``max_step`` per frame.

    Args:
        max_step: how far (in expert frames) the matched expert frame may move, back or forward,
            from one query frame to the next. The paper uses 10; 3 can be more robust.
        free_step: the steps (in expert frames) that cost nothing; longer ones, up to ``max_step``,
            pay ``step_penalty`` per frame beyond it. ``None`` (default): ``max_step``, the paper's.
        step_penalty: the cost of each expert frame a step moves beyond ``free_step``, in local-cost
            units (the Euclidean distance between embeddings; foldlab's are unit-norm, so at most 2).
            0 (default) makes every step up to ``max_step`` free.
        open_begin: let the first query frame match any expert frame (for a stream that starts in
            the middle of a task); the paper's default starts at the expert's first frame.
        dtype: precision of the local costs, ``float32`` (default, fast) or ``float64``.
    """

    def __init__(
        self,
        max_step: int = 10,
        free_step: int | None = None,
        step_penalty: float = 0.0,
        open_begin: bool = False,
        dtype: Literal["float32", "float64"] = "float32",
    ) -> None:
        if isinstance(max_step, bool) or int(max_step) != max_step or max_step < 0:
            raise FoldlabError(
                f"max_step: expected an integer >= 0 (expert frames per query frame); got {max_step!r}"
            )
        self.max_step = int(max_step)
        if free_step is None:
            free_step = self.max_step
        try:
            whole = not isinstance(free_step, bool) and int(free_step) == free_step
        except (TypeError, ValueError):
            whole = False
        if not whole or not 0 <= free_step <= self.max_step:
            raise FoldlabError(
                f"free_step: expected an integer from 0 to max_step ({self.max_step}) or null; "
                f"got {free_step!r}"
            )
        self.free_step = int(free_step)
        try:
            penalty = float(step_penalty)
        except (TypeError, ValueError):
            penalty = float("nan")
        if isinstance(step_penalty, bool) or not 0.0 <= penalty < float("inf"):
            raise FoldlabError(
                f"step_penalty: expected a finite number >= 0 (cost per expert frame beyond free_step); "
                f"got {step_penalty!r}"
            )
        self.step_penalty = penalty
        # Free steps with no penalty beyond them are free up to max_step: the paper's kernel, its speed.
        self._free = self.free_step if penalty > 0 else self.max_step
        self.open_begin = bool(open_begin)
        self.dtype = dtype
        self._np_dtype = _dtype(dtype)

    @property
    def np_dtype(self) -> type:
        """The numpy float type embeddings are aligned in (``dtype``)."""
        return self._np_dtype

    @property
    def kernel_steps(self) -> tuple[int, int, float, bool]:
        """``(max_step, free, step_penalty, open_begin)``: the step arguments every progress kernel takes,
        ``free`` being the free steps the kernel applies (all of ``max_step`` when nothing is penalised)."""
        return self.max_step, self._free, self.step_penalty, self.open_begin

    def align(self, query: np.ndarray, expert: np.ndarray) -> Alignment:
        """Align ``query`` (N, d) to ``expert`` (M, d): cost ``min_j D[N-1, j]`` and the (N, 2) path."""
        x = as_sequence(query, "query").astype(self._np_dtype, copy=False)
        y = as_sequence(expert, "expert", dim=x.shape[1])
        yt, _ = pack_sequences([y], self._np_dtype)
        n = len(x)
        j = np.empty(n, dtype=np.int64)
        cost = K.progress_pair(x, yt, 0, len(y), *self.kernel_steps, j)
        return Alignment(float(cost), np.stack([np.arange(n, dtype=np.int64), j], axis=1))

    def align_many(
        self, queries: Sequence[np.ndarray], experts: Sequence[np.ndarray]
    ) -> list[list[Alignment]]:
        """Every query against every expert (``result[q][e]``), pairs in parallel (numba ``prange``)."""
        return self._run(PairBatch.every_pair(queries, experts, self._np_dtype))

    def align_grouped(
        self, queries: Sequence[np.ndarray], expert_groups: Sequence[Sequence[np.ndarray]]
    ) -> list[list[Alignment]]:
        """``queries[g]`` against every expert of ``expert_groups[g]`` (``result[g][e]``), all pairs of all
        groups in one parallel batch (e.g. every camera against its own view of every expert)."""
        return self._run(PairBatch.grouped(queries, expert_groups, self._np_dtype))

    def _run(self, b: PairBatch) -> list[list[Alignment]]:
        lengths = np.array([len(b.qs[q]) for q in b.pq], dtype=np.int64)
        joff = np.zeros(len(lengths) + 1, dtype=np.int64)
        joff[1:] = np.cumsum(lengths)
        costs = np.empty(len(lengths), dtype=np.float64)
        path_j = np.empty(int(joff[-1]), dtype=np.int64)
        K.progress_many(
            b.xs,
            b.qoff,
            b.yt,
            b.eoff,
            b.pq,
            b.pe,
            *self.kernel_steps,
            costs,
            path_j,
            joff,
        )
        # All paths in one (sum N, 2) array, each alignment a view of its rows: one np.stack per pair cost
        # as much as a tenth of the kernel.
        paths = np.empty((len(path_j), 2), dtype=np.int64)
        paths[:, 0] = np.arange(len(path_j), dtype=np.int64) - np.repeat(joff[:-1], lengths)
        paths[:, 1] = path_j
        flat = [Alignment(float(costs[p]), paths[joff[p] : joff[p + 1]]) for p in range(len(lengths))]
        return b.nest(flat)

    def online(self, experts: Sequence[np.ndarray]) -> ProgressDTWOnline:
        """Streaming alignment against ``experts``: one compiled call per query frame for all experts."""
        return ProgressDTWOnline(experts, self)


class ProgressDTWOnline(PackedOnlineAligner):
    """The paper's aligner, streaming: keeps each expert's last row ``D[t, :]`` (O(sum M) memory).

    ``step`` after frames ``x[0..t]`` equals ``ProgressDTW(...).align(x[:t+1], expert)``: the same end
    index and the same cost, bit for bit (the same kernels compute both).
    """

    def __init__(self, experts: Sequence[np.ndarray], aligner: ProgressDTW) -> None:
        super().__init__(experts, aligner._np_dtype)
        self.aligner = aligner
        s = aligner.max_step
        self._poff = K.padded_offsets(self._eoff, s)
        padded = self._yt.shape[1] + (self.n_experts + 1) * s
        self._state = np.full(padded, np.inf)  # the gaps between experts stay +inf for good
        self._lc = np.empty(self._yt.shape[1], dtype=aligner._np_dtype)
        self._prev = np.empty(padded if aligner._free < s else 0, dtype=np.float64)
        self._buf_a = np.empty(padded, dtype=np.float64)
        self._buf_b = np.empty(padded, dtype=np.float64)

    def step(self, frame: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x = np.ascontiguousarray(self._check_frame(frame), dtype=self.aligner._np_dtype)
        K.progress_online_step(
            x,
            self._yt,
            self._eoff,
            self._poff,
            self.aligner.max_step,
            self.aligner._free,
            self.aligner.step_penalty,
            self._state,
            self._t == 0,
            self.aligner.open_begin,
            self._lc,
            self._prev,
            self._buf_a,
            self._buf_b,
            self._idx,
            self._cost,
        )
        self._t += 1
        return self._idx.copy(), self._cost.copy()

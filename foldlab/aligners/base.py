"""The aligner interface: ``Aligner`` (offline and batch), ``OnlineAligner`` (streaming), ``Alignment``.

A plugin aligner subclasses ``Aligner`` and implements ``align`` only; ``align_many`` (a loop) and
``online`` (re-aligning the prefix seen so far at every frame: ``PrefixOnlineAligner``, whose cost per
frame grows with the frames seen) then work unchanged, just slower than the built-ins, which override
both with numba kernels (see ``plugins/band_dtw.py``).

Conventions: a query is an (N, d) float array (the demo being monitored), an expert an (M, d) float
array (a reference demo). The local cost is the Euclidean distance between frames. ``Alignment.cost``
is the unnormalised accumulated cost; ``Alignment.path`` is (K, 2) int64 of (query index, expert index)
pairs from the first to the last matched cell.

**Online == offline.** ``online(experts).step(frame)`` after frames ``x[0..t]`` returns, for every
expert, where an offline open-end alignment of the prefix ``x[: t + 1]`` ends (``path[-1, 1]``) and
that alignment's cost. A closed-end aligner is streamed as its open-end twin: at frame ``t`` nobody
knows where the demo will end.
"""

from __future__ import annotations

import abc
import itertools
import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from foldlab.aligners.kernels import all_finite, transpose_into
from foldlab.errors import FoldlabError

__all__ = [
    "Aligner",
    "Alignment",
    "OnlineAligner",
    "PackedOnlineAligner",
    "PairBatch",
    "PrefixOnlineAligner",
    "SlowStreamingWarning",
    "as_sequence",
    "as_sequences",
    "pack_pairs",
    "pack_queries",
    "pack_sequences",
]


@dataclass(frozen=True)
class Alignment:
    """The result of aligning a query (N frames) to an expert (M frames).

    ``cost``: unnormalised accumulated cost of the path (``inf`` if no path fits the constraints);
    ``path``: (K, 2) int64 of (query index, expert index) pairs, in order.
    """

    cost: float
    path: np.ndarray

    @property
    def end(self) -> int:
        """The expert frame matched to the last query frame (where an open end stopped)."""
        return int(self.path[-1, 1])

    def expert_index(self, n: int | None = None) -> np.ndarray:
        """(N,) float64: the mean expert index matched to each query frame.

        The paper's aligner and ``asymmetric`` DTW match one expert frame per query frame; symmetric DTW
        can match a run of them, of which the mean is taken.
        """
        n = int(self.path[-1, 0]) + 1 if n is None else n
        q = self.path[:, 0]
        if len(q) == n and q[0] == 0 and q[-1] == n - 1 and np.all(np.diff(q) == 1):
            return self.path[:, 1].astype(np.float64)  # one expert frame per query frame
        sums = np.bincount(q, weights=self.path[:, 1].astype(np.float64), minlength=n)
        counts = np.bincount(q, minlength=n)
        if np.any(counts[:n] == 0):
            raise FoldlabError(
                f"the path leaves query frames unmatched; it covers {np.count_nonzero(counts)} of {n}"
            )
        return sums[:n] / counts[:n]


def _finite(arr: np.ndarray) -> bool:
    """``np.isfinite(arr).all()``, by a compiled pass where ``arr`` is contiguous float32/float64."""
    if arr.dtype.kind != "f":
        return True
    if arr.dtype in (np.float32, np.float64) and arr.flags.c_contiguous:
        return bool(all_finite(arr.reshape(-1)))
    return bool(np.all(np.isfinite(arr)))


def as_sequence(array: object, name: str, *, min_len: int = 1, dim: int | None = None) -> np.ndarray:
    """Check and convert one (T, d) sequence of embeddings to a C-contiguous float array.

    Raises ``ValueError`` naming ``name`` and its shape when it is not 2-D, shorter than ``min_len``,
    has the wrong dimension, or holds NaN/inf.
    """
    arr = np.asarray(array)
    if arr.dtype.kind not in "fiu":
        raise FoldlabError(f"{name}: expected a float array (frames, dim); got dtype {arr.dtype}")
    if arr.ndim != 2:
        raise FoldlabError(f"{name}: expected a 2-D array (frames, dim); got shape {arr.shape}")
    if arr.shape[0] < min_len:
        what = "an empty sequence" if arr.shape[0] == 0 else f"{arr.shape[0]} frame(s)"
        raise FoldlabError(f"{name}: {what} (shape {arr.shape}); at least {min_len} frame(s) are needed")
    if arr.shape[1] == 0:
        raise FoldlabError(f"{name}: embeddings of dimension 0 (shape {arr.shape})")
    if dim is not None and arr.shape[1] != dim:
        raise FoldlabError(
            f"{name}: embedding dimension {arr.shape[1]} (shape {arr.shape}) but expected {dim}"
        )
    if not _finite(arr):
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise FoldlabError(
            f"{name}: non-finite value {arr[tuple(bad)]} at frame {bad[0]}, coordinate {bad[1]} "
            f"(shape {arr.shape}); embeddings must be finite"
        )
    return np.ascontiguousarray(arr, dtype=np.float64 if arr.dtype.kind != "f" else arr.dtype)


def as_sequences(arrays: object, name: str, *, min_len: int = 1, dim: int | None = None) -> list[np.ndarray]:
    """``as_sequence`` over a non-empty list; also checks that all share one dimension."""
    if isinstance(arrays, np.ndarray) and arrays.ndim == 2:
        raise FoldlabError(
            f"{name}: expected a list of (frames, dim) arrays; got one array of shape {arrays.shape}"
        )
    seqs = list(arrays)  # type: ignore[call-overload]
    if not seqs:
        raise FoldlabError(f"{name}: an empty list; at least one sequence is needed")
    out = [as_sequence(a, f"{name}[{i}]", min_len=min_len, dim=dim) for i, a in enumerate(seqs)]
    dim = dim if dim is not None else out[0].shape[1]
    for i, a in enumerate(out):
        if a.shape[1] != dim:
            raise FoldlabError(
                f"{name}[{i}]: embedding dimension {a.shape[1]} (shape {a.shape}) but {name}[0] has {dim}"
            )
    return out


def pack_pairs(
    queries: Sequence[np.ndarray], experts: Sequence[np.ndarray], dtype: type
) -> tuple[list[np.ndarray], list[np.ndarray], np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Checked ``queries`` and ``experts`` and their packed forms for a batch kernel:
    ``(qs, es, xs, qoff, yt, eoff)`` (see :func:`pack_queries` and :func:`pack_sequences`)."""
    qs = as_sequences(queries, "queries")
    es = as_sequences(experts, "experts", dim=qs[0].shape[1])
    xs, qoff = pack_queries(qs, dtype)
    yt, eoff = pack_sequences(es, dtype)
    return qs, es, xs, qoff, yt, eoff


@dataclass(frozen=True)
class PairBatch:
    """(query, expert) pairs packed for one batch-kernel call: pair ``p`` is ``(qs[pq[p]], es[pe[p]])``;
    ``rows[g]`` lists the pairs of result row ``g`` (``align_many``: one row per query; ``align_grouped``:
    one per group). ``names[p]`` says where pair ``p`` came from, for error messages."""

    qs: list[np.ndarray]
    es: list[np.ndarray]
    xs: np.ndarray
    qoff: np.ndarray
    yt: np.ndarray
    eoff: np.ndarray
    pq: np.ndarray
    pe: np.ndarray
    rows: list[range]
    names: list[str]

    @classmethod
    def every_pair(
        cls, queries: Sequence[np.ndarray], experts: Sequence[np.ndarray], dtype: type
    ) -> PairBatch:
        """Every query against every expert (``align_many``)."""
        qs, es, xs, qoff, yt, eoff = pack_pairs(queries, experts, dtype)
        nq, ne = len(qs), len(es)
        pq = np.repeat(np.arange(nq, dtype=np.int64), ne)
        pe = np.tile(np.arange(ne, dtype=np.int64), nq)
        rows = [range(q * ne, (q + 1) * ne) for q in range(nq)]
        names = [f"queries[{q}] x experts[{e}]" for q in range(nq) for e in range(ne)]
        return cls(qs, es, xs, qoff, yt, eoff, pq, pe, rows, names)

    @classmethod
    def grouped(
        cls, queries: Sequence[np.ndarray], expert_groups: Sequence[Sequence[np.ndarray]], dtype: type
    ) -> PairBatch:
        """``queries[g]`` against every expert of ``expert_groups[g]`` (``align_grouped``)."""
        qs = as_sequences(queries, "queries")
        groups = list(expert_groups)
        if len(groups) != len(qs):
            raise FoldlabError(
                f"expert_groups: {len(groups)} group(s) for {len(qs)} queries; expected one group per query"
            )
        dim = qs[0].shape[1]
        es: list[np.ndarray] = []
        pq: list[int] = []
        rows: list[range] = []
        names: list[str] = []
        for g, group in enumerate(groups):
            members = as_sequences(group, f"expert_groups[{g}]", dim=dim)
            rows.append(range(len(pq), len(pq) + len(members)))
            names += [f"queries[{g}] x expert_groups[{g}][{e}]" for e in range(len(members))]
            pq += [g] * len(members)
            es += members
        xs, qoff = pack_queries(qs, dtype)
        yt, eoff = pack_sequences(es, dtype)
        pe = np.arange(len(es), dtype=np.int64)
        return cls(qs, es, xs, qoff, yt, eoff, np.array(pq, dtype=np.int64), pe, rows, names)

    def nest(self, flat: list[Alignment]) -> list[list[Alignment]]:
        """The per-pair results, one list per row."""
        return [[flat[p] for p in row] for row in self.rows]


class OnlineAligner(abc.ABC):
    """Streaming alignment against a fixed set of experts: feed query frames one at a time."""

    #: number of experts
    n_experts: int
    #: embedding dimension
    dim: int

    @abc.abstractmethod
    def step(self, frame: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Consume the next query frame (d,); return ``(index (E,) int64, cost (E,) float64)``.

        ``index[e]``: the expert-``e`` frame that the query's current frame matches best now;
        ``cost[e]``: the accumulated cost of that best fit of the whole prefix.
        """

    @abc.abstractmethod
    def reset(self) -> None:
        """Forget the frames seen so far (start a new query)."""

    @property
    @abc.abstractmethod
    def t(self) -> int:
        """The number of query frames consumed since the last reset."""

    def _check_frame(self, frame: object) -> np.ndarray:
        x = np.asarray(frame)
        if x.ndim != 1 or x.shape[0] != self.dim:
            raise FoldlabError(f"frame {self.t}: expected shape ({self.dim},); got {x.shape}")
        if not _finite(x):
            raise FoldlabError(
                f"frame {self.t}: non-finite embedding value(s) at {np.flatnonzero(~np.isfinite(x))[:5]}"
            )
        return x


class PackedOnlineAligner(OnlineAligner):
    """The state every numba-backed streaming aligner keeps: the experts packed side by side as one
    transposed (d, sum M) array (one compiled call per frame covers all of them), the outputs, and ``t``.

    Subclasses allocate their own per-frame buffers in ``__init__`` after calling this one, and advance
    ``self._t`` in ``step``.
    """

    def __init__(self, experts: Sequence[np.ndarray], dtype: type) -> None:
        es = as_sequences(experts, "experts")
        self.n_experts = len(es)
        self.dim = es[0].shape[1]
        self.lengths = np.array([len(e) for e in es], dtype=np.int64)
        self._yt, self._eoff = pack_sequences(es, dtype)
        self._idx = np.empty(self.n_experts, dtype=np.int64)
        self._cost = np.empty(self.n_experts, dtype=np.float64)
        self._t = 0

    @property
    def t(self) -> int:
        return self._t

    def reset(self) -> None:
        self._t = 0


class Aligner(abc.ABC):
    """Aligns a query sequence to expert sequences.

    Subclasses implement ``align``. ``align_many`` and ``online`` have generic (slow) defaults, which
    numba-backed aligners override. Options go in ``__init__`` with type hints, so that the registry
    and LightningCLI can read them.
    """

    @abc.abstractmethod
    def align(self, query: np.ndarray, expert: np.ndarray) -> Alignment:
        """Align ``query`` (N, d) to ``expert`` (M, d): the accumulated cost and the warping path."""

    def align_many(
        self, queries: Sequence[np.ndarray], experts: Sequence[np.ndarray]
    ) -> list[list[Alignment]]:
        """Every query against every expert: ``result[q][e]``. The default loops over ``align``."""
        qs = as_sequences(queries, "queries")
        es = as_sequences(experts, "experts", dim=qs[0].shape[1])
        return [[self.align(q, e) for e in es] for q in qs]

    def align_grouped(
        self, queries: Sequence[np.ndarray], expert_groups: Sequence[Sequence[np.ndarray]]
    ) -> list[list[Alignment]]:
        """``queries[g]`` against every expert of ``expert_groups[g]``: ``result[g][e]``. For several cameras
        in one call: camera ``g``'s view of the demo against camera ``g``'s view of every expert (no
        cross-camera pairs). The built-in aligners run all pairs in one parallel batch; the default
        calls ``align_many`` group by group."""
        batch = PairBatch.grouped(queries, expert_groups, np.float64)  # checks shapes and counts
        return [
            self.align_many([batch.qs[g]], [batch.es[p] for p in batch.rows[g]])[0]
            for g in range(len(batch.rows))
        ]

    def online(self, experts: Sequence[np.ndarray]) -> OnlineAligner:
        """A streaming aligner against ``experts``. The default, :class:`PrefixOnlineAligner`, re-aligns
        the whole prefix at each frame: exact for any ``align`` that has an open end, but frame ``t``
        costs ``O(t)`` (a stream of ``T`` frames ``O(T^2)``). Override this to stream in constant time
        per frame (as ``ProgressDTW.online`` does), or to return ``PrefixOnlineAligner(self, experts,
        window=..., every=...)`` with a bounded cost."""
        return PrefixOnlineAligner(self, experts)

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in vars(self).items() if not k.startswith("_"))
        return f"{type(self).__name__}({args})"


class SlowStreamingWarning(UserWarning):
    """An aligner without an online aligner of its own is being streamed by re-aligning its prefix at
    every frame (:class:`PrefixOnlineAligner`), so each frame costs more than the last."""


#: aligner classes (module.qualname) already warned about in this process: the warning is once per class
_WARNED_SLOW: set[str] = set()


class PrefixOnlineAligner(OnlineAligner):
    """The generic streaming fallback for an aligner that implements ``align`` only: at every step it
    aligns the frames seen so far to every expert and reports where each alignment ends and its cost.

    By default this is exact (``step`` after frames ``x[0..t]`` returns what ``align(x[: t + 1], e)``
    returns, for any aligner with an open end), but frame ``t`` re-aligns ``t + 1`` frames, so the cost
    per frame grows linearly with the stream (measured with a numba ``align``, 5 experts of 300 frames of
    32-d: 0.7 ms per frame at 100 frames, 4.8 ms at 1000, 16.6 ms at 3000). Once an exact stream reaches
    ``warn_at`` frames, a :class:`SlowStreamingWarning` names the aligner, the time that frame took and
    how to give the aligner its own online aligner (once per aligner class and process).

    Two opt-in bounds, for aligners that cannot (yet) stream incrementally; they compose:

    Args:
        aligner: any object with ``align(query, expert) -> Alignment`` (open end, for exactness).
        experts: the (M_e, d) expert sequences.
        window: align only the last ``window`` frames (``None``: all of them, exact). The cost per frame
            is then bounded (constant once ``t >= window``). **An approximation**: the window's first
            frame is aligned as if it were the stream's first, and the reported cost is the window's. It
            equals the exact result while ``t <= window``, and suits aligners with an open beginning
            (``progress_dtw(open_begin=True)``, subsequence DTW); an aligner that must start at the
            expert's first frame is pulled back to it once the stream outgrows the window.
        every: re-align only every ``every``-th frame (frames 0, k, 2k, ... since the last reset) and
            report that alignment unchanged on the frames in between: ``every`` times less work, each
            reported alignment exact for the prefix it covers but up to ``every - 1`` frames stale.
            The cost of a re-aligned frame still grows with ``t`` unless ``window`` is set too.
        warn_at: the frame count at which an exact stream (no ``window``, ``every == 1``) warns; ``None``:
            never.
    """

    def __init__(
        self,
        aligner: Aligner,
        experts: Sequence[np.ndarray],
        *,
        window: int | None = None,
        every: int = 1,
        warn_at: int | None = 500,
    ) -> None:
        if window is not None and (int(window) != window or window < 1):
            raise FoldlabError(f"window: expected an integer >= 1 (query frames) or None; got {window!r}")
        if int(every) != every or every < 1:
            raise FoldlabError(f"every: expected an integer >= 1 (re-align every k-th frame); got {every!r}")
        if warn_at is not None and (int(warn_at) != warn_at or warn_at < 1):
            raise FoldlabError(f"warn_at: expected an integer >= 1 (frames) or None; got {warn_at!r}")
        self.aligner = aligner
        self.experts = as_sequences(experts, "experts")
        self.n_experts = len(self.experts)
        self.dim = self.experts[0].shape[1]
        self.window = None if window is None else int(window)
        self.every = int(every)
        self.warn_at = None if warn_at is None else int(warn_at)
        self.reset()

    @property
    def t(self) -> int:
        return self._t

    def reset(self) -> None:
        # The frames kept are self._buf[self._lo:self._hi]. A full buffer is replaced, never overwritten,
        # so a query handed to ``align`` keeps its values even if the aligner holds on to it.
        self._buf = np.empty((0, self.dim), dtype=np.float64)
        self._lo = self._hi = 0
        self._t = 0
        self._last: tuple[np.ndarray, np.ndarray] | None = None

    def _append(self, x: np.ndarray) -> None:
        if self._hi == self._buf.shape[0]:
            lo = self._lo if self.window is None else max(self._lo, self._hi - self.window + 1)
            keep = self._buf[lo : self._hi]
            buf = np.empty((max(64, 2 * (len(keep) + 1)), self.dim), dtype=np.float64)
            buf[: len(keep)] = keep
            self._buf, self._lo, self._hi = buf, 0, len(keep)
        self._buf[self._hi] = x
        self._hi += 1
        if self.window is not None and self._hi - self._lo > self.window:
            self._lo += 1

    def step(self, frame: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x = self._check_frame(frame)
        self._append(x)
        self._t += 1
        if self._last is not None and (self._t - 1) % self.every != 0:
            return self._last[0].copy(), self._last[1].copy()
        t0 = time.perf_counter()
        prefix = self._buf[self._lo : self._hi]
        alignments = [self.aligner.align(prefix, e) for e in self.experts]
        self._last = (
            np.array([a.end for a in alignments], dtype=np.int64),
            np.array([a.cost for a in alignments], dtype=np.float64),
        )
        if self._t == self.warn_at and self.window is None and self.every == 1:
            self._warn_slow(time.perf_counter() - t0)
        return self._last[0].copy(), self._last[1].copy()

    def _warn_slow(self, seconds: float) -> None:
        cls = type(self.aligner)
        key = f"{cls.__module__}.{cls.__qualname__}"
        if key in _WARNED_SLOW:
            return
        _WARNED_SLOW.add(key)
        warnings.warn(
            f"aligner {cls.__qualname__} ({cls.__module__}) has no online aligner of its own, so it is "
            f"streamed by re-aligning the whole prefix at every frame: frame {self._t} took "
            f"{seconds * 1e3:.1f} ms against {self.n_experts} expert(s), and each frame costs in "
            f"proportion to the frames seen (about {3 * seconds * 1e3:.0f} ms at {3 * self._t} frames). "
            f"To stream in constant time per frame, override {cls.__qualname__}.online(experts) to return "
            "an OnlineAligner that keeps the recursion's last row between frames (as "
            "foldlab.aligners.progress_dtw.ProgressDTWOnline does); or bound the cost with "
            "PrefixOnlineAligner(aligner, experts, window=W) (an approximation) or every=k. "
            "See README 'Plugins'.",
            SlowStreamingWarning,
            stacklevel=3,
        )


def pack_sequences(seqs: Sequence[np.ndarray], dtype: np.dtype | type) -> tuple[np.ndarray, np.ndarray]:
    """Transpose and concatenate (M_e, d) experts into the kernels' layout.

    Returns ``yt`` (d, sum M) C-contiguous in ``dtype`` and ``offsets`` (E + 1,) int64: expert ``e`` is
    ``yt[:, offsets[e]:offsets[e + 1]]``.
    """
    starts = _offsets(seqs)
    yt = np.empty((seqs[0].shape[1], starts[-1]), dtype=dtype)  # always a copy: online aligners keep it
    for s, a in zip(seqs, starts, strict=False):
        transpose_into(s, yt, a)
    return yt, np.array(starts, dtype=np.int64)


def pack_queries(seqs: Sequence[np.ndarray], dtype: np.dtype | type) -> tuple[np.ndarray, np.ndarray]:
    """Concatenate (N_q, d) queries along frames: ``(xs (sum N, d), offsets (Q + 1,))``."""
    xs = seqs[0] if len(seqs) == 1 else np.concatenate(seqs, axis=0)
    return np.ascontiguousarray(xs, dtype=dtype), np.array(_offsets(seqs), dtype=np.int64)


def _offsets(seqs: Sequence[np.ndarray]) -> list[int]:
    # [0, len(seqs[0]), ...] in plain Python: np.cumsum of a short list costs 5 us, as much as a transpose.
    return [0, *itertools.accumulate(len(s) for s in seqs)]

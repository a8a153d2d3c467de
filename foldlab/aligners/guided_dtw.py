"""The guided aligner (``guided_dtw``): the paper's aligner on one embedding, kept near another's path.

Two embeddings of a frame see different things. One trained with the paper's negatives (every frame more
than eps away) orders moments a fraction of a second apart, so it times a step well, but much of what it
orders by is the arms: a fake fold, arms folding over a cloth that stays put, moves it on. One trained with
negatives only beyond a few seconds (``TCNModule(guide_negative_seconds=W)``) knows which step the task is at
from the cloth and little of the arms, but times a step poorly (README "Training", eleventh round).
Concatenated into one distance, the first one's arms come back (the same README, a prototype at every
weight). Here each does what it is good at:

1. the **guide** pass aligns the query's guide half to the expert's with the paper's aligner
   (:class:`~foldlab.aligners.progress_dtw.ProgressDTW`, the same steps) and backtracks its path ``g``;
2. the **main** pass aligns the main halves with the same recursion, where query frame ``i`` matched to expert
   frame ``j`` also pays ``weight * max(0, |j - g[i]| - band)``: within ``band`` expert frames of the guide's
   match the main embedding decides alone, beyond it every frame costs more.

The embeddings are ``[main | guide]``, two halves of equal size (what a model with a guide head gives, and
what two models' embeddings concatenated give). The cost reported is the main pass's local costs and steps,
without the prior, so experts compare as with the paper's aligner. ``weight: 0`` is the paper's aligner on the
main half exactly.

Streaming (:class:`GuidedDTWOnline`) is exact: after frames ``x[0..t]`` it reports what ``align`` of that
prefix reports. The guide's path over a prefix changes as frames arrive, so there is no single row to carry;
instead both passes keep their rows, and a frame redoes only the rows whose guide match moved (a few, once
the paths have settled), not the whole prefix.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Literal

import numpy as np

from foldlab.aligners import kernels as K
from foldlab.aligners.base import Aligner, Alignment, PackedOnlineAligner, as_sequence, pack_sequences
from foldlab.aligners.progress_dtw import ProgressDTW
from foldlab.errors import FoldlabError
from foldlab.registry import ALIGNERS

__all__ = ["STREAM_WINDOW", "GuidedDTW", "GuidedDTWOnline", "split_halves"]

STREAM_WINDOW = 600  # frames: a minute at 10 fps; on the test split paths never changed 100 frames back


def split_halves(x: np.ndarray, name: str) -> tuple[np.ndarray, np.ndarray]:
    """``(main, guide)`` halves of (N, 2 d) embeddings; an odd width is an error naming ``name``."""
    width = x.shape[1]
    if width % 2:
        raise FoldlabError(
            f"guided_dtw: the {name} embeddings have {width} values per frame; guided_dtw needs "
            f"[main | guide] halves of equal size (a model trained with model.guide_negative_seconds)"
        )
    h = width // 2
    return np.ascontiguousarray(x[:, :h]), np.ascontiguousarray(x[:, h:])


@ALIGNERS.register(name="guided_dtw")
class GuidedDTW(Aligner):
    """The paper's aligner on the main half of ``[main | guide]`` embeddings, near the guide half's path.

    Args:
        max_step, free_step, step_penalty, open_begin, dtype: as :class:`ProgressDTW`'s, for both passes.
        band: expert frames either side of the guide's match where the main embedding decides alone.
        weight: the cost of each expert frame a match lies beyond the band, in local-cost units (the
            distance between main halves); 0 switches the guide off.
        stream_window: frames of the past a stream (:meth:`online`) keeps rows for, so its memory stays
            bounded on an hours-long stream; matches older than that are final. ``None`` keeps every frame
            (exact, memory growing with the stream). ``align`` always aligns the whole query.
    """

    def __init__(
        self,
        max_step: int = 10,
        free_step: int | None = None,
        step_penalty: float = 0.0,
        band: int = 5,
        weight: float = 0.2,
        open_begin: bool = False,
        dtype: Literal["float32", "float64"] = "float32",
        stream_window: int | None = STREAM_WINDOW,
    ) -> None:
        self.steps = ProgressDTW(max_step, free_step, step_penalty, open_begin, dtype)  # checks the steps
        if isinstance(band, bool) or not isinstance(band, (int, np.integer)) or band < 0:
            raise FoldlabError(f"guided_dtw: band must be a whole number of expert frames >= 0; got {band!r}")
        try:
            w = float(weight)
        except (TypeError, ValueError):
            w = math.nan
        if isinstance(weight, bool) or not (math.isfinite(w) and w >= 0):
            raise FoldlabError(
                f"guided_dtw: weight must be a finite number >= 0 (cost per expert frame beyond the band); "
                f"got {weight!r}"
            )
        bad_window = isinstance(stream_window, bool) or not isinstance(stream_window, (int, np.integer))
        if stream_window is not None and (bad_window or stream_window < 1):
            raise FoldlabError(
                f"guided_dtw: stream_window must be a whole number of frames >= 1, or null to keep every "
                f"frame; got {stream_window!r}"
            )
        self.band = int(band)
        self.weight = w
        self.stream_window = None if stream_window is None else int(stream_window)

    def guide_path(self, query: np.ndarray, expert: np.ndarray) -> np.ndarray:
        """The guide pass: the matched expert frame of every query frame (N,) on the guide halves."""
        x, y = self._pair(query, expert)
        return self._guide(x[1], y[1])

    def align(self, query: np.ndarray, expert: np.ndarray) -> Alignment:
        """Align ``query`` (N, 2 d) to ``expert`` (M, 2 d): the main pass's cost and (N, 2) path."""
        (xm, xg), (ym, yg) = self._pair(query, expert)
        st = self.steps
        n = len(xm)
        center = self._guide(xg, yg) if self.weight > 0 else np.zeros(0, dtype=np.int64)
        yt, _ = pack_sequences([ym], st.np_dtype)
        j = np.empty(n, dtype=np.int64)
        cost = K.progress_prior_pair(
            xm, yt, 0, len(ym), *st.kernel_steps, center, float(self.band), self.weight, j
        )
        return Alignment(float(cost), np.stack([np.arange(n, dtype=np.int64), j], axis=1))

    def _pair(self, query: np.ndarray, expert: np.ndarray) -> tuple[tuple[np.ndarray, ...], ...]:
        x = as_sequence(query, "query").astype(self.steps.np_dtype, copy=False)
        y = as_sequence(expert, "expert", dim=x.shape[1])
        return split_halves(x, "query"), split_halves(y, "expert")

    def _guide(self, xg: np.ndarray, yg: np.ndarray) -> np.ndarray:
        st = self.steps
        yt, _ = pack_sequences([yg], st.np_dtype)
        g = np.empty(len(xg), dtype=np.int64)
        K.progress_pair(xg, yt, 0, len(yg), *st.kernel_steps, g)
        return g

    def online(self, experts: Sequence[np.ndarray]) -> GuidedDTWOnline:
        """Streaming alignment against ``experts``, exact (:class:`GuidedDTWOnline`)."""
        return GuidedDTWOnline(experts, self)

    def __repr__(self) -> str:
        st = self.steps
        return (
            f"GuidedDTW(max_step={st.max_step}, free_step={st.free_step}, step_penalty={st.step_penalty}, "
            f"band={self.band}, weight={self.weight}, open_begin={st.open_begin}, "
            f"stream_window={self.stream_window})"
        )


class GuidedDTWOnline(PackedOnlineAligner):
    """``guided_dtw``, streaming: ``step`` after frames ``x[0..t]`` returns, for every expert, the end and
    cost of ``GuidedDTW(...).align(x[:t + 1], expert)``.

    Both passes keep the rows they computed (:func:`foldlab.aligners.kernels.guided_online_step`), so a
    frame redoes only the rows whose guide match moved when the guide's path was backtracked from the new
    frame, not the prefix. They keep them for the last ``stream_window`` frames (the aligner's; up to a
    quarter more, the slack that makes forgetting cheap): about ``16 (M + 2 max_step) + 4 M`` bytes per frame
    and expert of M frames (float32 experts; at ``weight`` 0 the guide's rows are not kept: half the first
    term), e.g. 70 MB for 15 experts of 300 frames at the default window of 600, however long the stream
    (:meth:`nbytes`). Older matches are final. The answers are ``align``'s exactly until a backtrack reaches
    a final frame still changing the path; ``cut_frames`` counts the frames where one did (on the
    quickstart's test split with a guided checkpoint: none at a window of 100 frames, 3 of 10,653 at 30,
    and no reported match differed; README "Training", thirteenth round).
    """

    def __init__(self, experts: Sequence[np.ndarray], aligner: GuidedDTW) -> None:
        super().__init__(experts, aligner.steps.np_dtype)
        if self.dim % 2:
            split_halves(np.zeros((1, self.dim)), "expert")  # the named error
        h = self.dim // 2
        self.aligner = aligner
        self._ytm = np.ascontiguousarray(self._yt[:h])
        self._ytg = np.ascontiguousarray(self._yt[h:])
        s = aligner.steps.max_step
        dtype = self._yt.dtype
        self._scratch = [  # per expert: local costs, and the row passes' two buffers
            (np.empty(m, dtype=dtype), np.empty(m + 2 * s), np.empty(m + 2 * s))
            for m in self.lengths.tolist()
        ]
        self._capacity = 0
        self._base = 0  # the first frame whose rows are held
        self.cut_frames = 0
        window = aligner.stream_window  # rows held: at most the window and a quarter more (the slack to move)
        self._limit = None if window is None else window + max(16, window // 4)
        self._grow(self._capped(64))

    def reset(self) -> None:
        super().reset()
        self._base = 0
        self.cut_frames = 0

    def _capped(self, capacity: int) -> int:
        return capacity if self._limit is None else min(capacity, self._limit)

    def nbytes(self) -> int:
        """Bytes of the rows and per-frame values this stream holds (bounded by ``stream_window``)."""
        return self._xm.nbytes + sum(rows.nbytes for state in self._states for rows in state.values())

    def _grow(self, capacity: int) -> None:
        """Room for ``capacity`` frames' rows, keeping those held (doubling: amortised O(1) per frame)."""
        s, held, dtype = self.aligner.steps.max_step, self._t - self._base, self._yt.dtype
        guided = capacity if self.aligner.weight > 0 else 0  # at weight 0 the guide's pass never runs
        states = []
        for e, m in enumerate(self.lengths.tolist()):
            # per frame: the guide's and main pass's rows, the main local costs, both paths, the path's cost
            new = {
                "Dg": np.empty((guided, m + 2 * s)), "Dm": np.empty((capacity, m + 2 * s)),
                "LCm": np.empty((capacity, m), dtype=dtype), "gpath": np.empty(capacity, dtype=np.int64),
                "mpath": np.empty(capacity, dtype=np.int64), "cum": np.empty(capacity),
            }
            if self._capacity:
                for key, rows in new.items():
                    rows[:held] = self._states[e][key][:held]
            states.append(new)
        xm = np.empty((capacity, self.dim // 2), dtype=dtype)
        if self._capacity:
            xm[:held] = self._xm[:held]
        self._states, self._xm, self._capacity = states, xm, capacity

    def _make_room(self) -> None:
        """Room for one more frame's rows: grow, or, with a window, forget the oldest frames beyond it."""
        if self._limit is None or self._capacity < self._limit:
            self._grow(self._capped(2 * self._capacity))
            return
        window = self.aligner.stream_window
        drop = self._capacity - window  # keep the last ``window`` frames' rows, moved to the front
        for state in self._states:
            for rows in state.values():
                if len(rows):
                    rows[:window] = rows[drop:].copy()
        self._xm[:window] = self._xm[drop:].copy()
        self._base += drop

    def step(self, frame: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x = np.ascontiguousarray(self._check_frame(frame), dtype=self._yt.dtype)
        if self._t - self._base == self._capacity:
            self._make_room()
        h, t, a = self.dim // 2, self._t, self.aligner
        xm, xg = x[:h], x[h:]
        cut = False
        for e, (state, (lc, buf_a, buf_b)) in enumerate(zip(self._states, self._scratch, strict=True)):
            self._idx[e], cut_e = K.guided_online_step(
                t, self._base, xm, xg, self._ytm, self._ytg, int(self._eoff[e]), int(self._eoff[e + 1]),
                *a.steps.kernel_steps, float(a.band), a.weight, state["Dg"], state["Dm"], state["LCm"],
                self._xm, state["gpath"], state["mpath"], state["cum"], lc, buf_a, buf_b,
            )
            self._cost[e] = state["cum"][t - self._base]
            cut = cut or cut_e
        self.cut_frames += cut
        self._t += 1
        return self._idx.copy(), self._cost.copy()

"""Example plugin: a custom aligner, ``band_dtw`` — open-end DTW inside a Sakoe-Chiba band.

How to write an aligner plugin (this file is a complete one):

1. Subclass ``foldlab.aligners.Aligner`` and implement ``align(query (N, d), expert (M, d)) ->
   Alignment(cost, path)``. ``cost`` is the unnormalised accumulated cost, ``path`` a (K, 2) int64
   array of (query index, expert index) pairs in order. Every query frame should appear in the path,
   so that ``ProgressEstimator`` can read a progress for each frame.
2. Put the options in ``__init__`` with type hints and defaults: the registry and LightningCLI read
   the signature, so a config can say ``aligner: {name: band_dtw, band: 15}``.
3. Register the class: ``@ALIGNERS.register(name="band_dtw")``.
4. Load the file: list it under ``plugins:`` in a config, set ``FOLDLAB_PLUGINS=plugins/band_dtw.py``,
   leave it in ``./plugins/``, or call ``foldlab.plugins.load_plugins(["plugins/band_dtw.py"])``. Then
   ``ProgressEstimator(experts, aligner="band_dtw")`` uses it with no other change.

What you get for free: ``Aligner.align_many`` loops over ``align``, and ``Aligner.online`` streams by
re-aligning the prefix seen so far at each frame (``PrefixOnlineAligner``) — exact for an open-end aligner
such as this one, but each frame costs more than the last (a ``SlowStreamingWarning`` says so once, at frame
500). Override ``online`` to return ``PrefixOnlineAligner(self, experts, window=W)`` (the last W frames only)
or ``every=k`` (re-align every k-th frame) to bound it, or your own ``OnlineAligner`` (see
``foldlab.aligners.progress_dtw``) when a plugin must stream fast; override ``align_many`` to run pairs in
parallel.

Writing the kernel: reuse ``foldlab.aligners.kernels`` (here: the Euclidean local-cost matrix, which
wants the expert transposed to (d, M)), and write the dynamic programme as a plain ``@njit(cache=True)``
function — ``cache=True`` so that only the first run pays the compile, and *no* ``fastmath``: it lets
LLVM assume that the ``+inf`` marking cells outside the band never occurs.

The recursion (symmetric2, as dtw-python defines it): ``g[0,0] = c[0,0]``, then
``g[i,j] = min(g[i-1,j-1] + 2 c[i,j], g[i,j-1] + c[i,j], g[i-1,j] + c[i,j])`` for ``|i - j| <= band``;
the path ends at the last-row cell with the lowest ``g / (N + j + 1)``. This equals foldlab's built-in
``dtw`` with ``step_pattern="symmetric2", open_end=True, window=band`` — which the tests check.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from foldlab.aligners import Aligner, Alignment
from foldlab.aligners.base import as_sequence
from foldlab.aligners.kernels import local_cost_matrix
from foldlab.registry import ALIGNERS


@njit(cache=True)
def _band_dtw(lc, band):
    """Accumulated cost matrix (N, M) of symmetric2 DTW restricted to ``|i - j| <= band``."""
    n, m = lc.shape
    g = np.full((n, m), np.inf)
    for i in range(n):
        for j in range(max(0, i - band), min(m, i + band + 1)):
            c = lc[i, j]
            if i == 0 and j == 0:
                g[i, j] = c
                continue
            best = np.inf
            if i > 0 and j > 0:
                best = g[i - 1, j - 1] + 2.0 * c
            if j > 0:
                best = min(best, g[i, j - 1] + c)
            if i > 0:
                best = min(best, g[i - 1, j] + c)
            g[i, j] = best
    return g


@njit(cache=True)
def _backtrack(g, lc, j):
    """Walk back from (N-1, j) along the step that produced each cell; returns the (K, 2) path.

    Returns an array, not a list: numba caches functions on arrays reliably, and a list of tuples
    would be boxed into Python objects on the way out.
    """
    n, m = g.shape
    out = np.empty((n + m, 2), dtype=np.int64)
    i = n - 1
    k = n + m - 1
    out[k, 0], out[k, 1] = i, j
    while i > 0 or j > 0:
        c = lc[i, j]
        if i > 0 and j > 0 and g[i, j] == g[i - 1, j - 1] + 2.0 * c:
            i, j = i - 1, j - 1
        elif j > 0 and g[i, j] == g[i, j - 1] + c:
            j -= 1
        else:
            i -= 1
        k -= 1
        out[k, 0], out[k, 1] = i, j
    return out[k:]


@ALIGNERS.register(name="band_dtw")
class BandDTW(Aligner):
    """Open-end symmetric2 DTW inside a Sakoe-Chiba band of half-width ``band`` frames.

    Args:
        band: how far (in frames) the path may stray from the diagonal ``i == j``.
    """

    def __init__(self, band: int = 20) -> None:
        if int(band) != band or band < 0:
            raise ValueError(f"band: expected an integer >= 0 (frames); got {band!r}")
        self.band = int(band)

    def align(self, query: np.ndarray, expert: np.ndarray) -> Alignment:
        x = as_sequence(query, "query").astype(np.float64)
        y = as_sequence(expert, "expert", dim=x.shape[1]).astype(np.float64)
        n, m = len(x), len(y)
        if n - m > self.band:
            raise ValueError(
                f"band_dtw: a query of {n} frames cannot reach an expert of {m} within band={self.band}"
            )
        lc = np.empty((n, m))
        local_cost_matrix(x, np.ascontiguousarray(y.T), lc)
        g = _band_dtw(lc, self.band)
        j = int(np.argmin(g[-1] / (n + np.arange(m) + 1)))
        return Alignment(float(g[-1, j]), _backtrack(g, lc, j))

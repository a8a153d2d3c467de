"""numba kernels for foldlab's aligners: plain functions, no classes, no Python objects.

Every kernel is ``@njit(cache=True)``, so a process loads the compiled code from ``__pycache__`` instead
of paying the compile (seconds) again; the first run after installing foldlab pays it once.

Conventions shared by all kernels
---------------------------------
* **Local cost** is the Euclidean distance ``||x_i - y_j||`` (not squared; not the square root of a
  sum of squared distances, which is what dtaidistance and tslearn return).
* **Experts are stored transposed** (``yt``: (d, M), C-contiguous), many experts concatenated along the
  second axis with offsets ``eoff`` (expert ``e`` is ``yt[:, eoff[e]:eoff[e + 1]]``). The innermost loop
  then runs over expert frames, which LLVM vectorises without reassociating any sum. That is why no
  kernel needs ``fastmath``: it is off everywhere on purpose, since its ``nnan``/``ninf`` flags let LLVM
  assume that the ``+inf`` used for unreachable cells never occurs, which silently breaks the boundaries.
* Local costs are computed in the experts' dtype (float32 or float64); accumulated costs are always
  float64. Streaming computes every local cost directly (``local_cost_row``). Offline pairs with
  ``d >= 4`` take their local costs from BLAS tiles (``blas_cost_rows``: ``|x|^2 + |y|^2 - 2 x.y``, the
  cells where that cancels computed directly), which only *choose* the path: the cost returned is the
  path's, re-added with direct distances in the recursion's order (``dtw_path_cost``,
  ``progress_path_cost``), i.e. bit for bit what streaming reports for that path. Offline and online
  therefore agree exactly unless two paths tie to within the GEMM form's rounding (about 1e-13
  relatively in float64, 1e-6 in float32), where they may pick different, equally good paths.
* BLAS products are kept small (``_BLAS_WORK``) so that OpenBLAS runs them on the calling thread: a
  ``*_many`` batch then runs one product per numba thread and nothing spawns threads of its own. Long
  experts are cut into column blocks rather than into thin row tiles (``blas_tiling``).
* **Symmetric DTW without a window** (the default) runs by anti-diagonals, block by block
  (``dtw_wave_block``): along an anti-diagonal no cell depends on another, so one vectorised loop takes
  them all, where a row is one long chain (each cell waits for its left neighbour). The block's local
  costs are stored skewed (each anti-diagonal contiguous) as their distances are taken from the BLAS
  tile; the operations, tie order and therefore the results are those of the row-by-row ``dtw_row``,
  which the other patterns and windows use.
* Hot loops index 1-D views from 0 (``row = a[lo:hi]; row[j]``; a 1-D slice of a C array stays
  C-contiguous in numba): LLVM can then prove every index non-negative, drop numba's negative-index
  wraparound and vectorise. An offset index (``a[off + j]``) kept the loops scalar, about 4x slower.
* Per-frame (streaming) kernels are serial: on a small machine, numba worker threads and BLAS or torch
  threads fight over the cores, and one frame is too little work to share. Only the batch kernels
  (``*_many``) use ``prange``, over (query, expert) pairs.

Canonical DTW step patterns (codes of ``STEP_PATTERNS``), as dtw-python defines them; ``g`` is the
accumulated cost, ``c`` the local cost, and ``g[0, 0] = c[0, 0]`` (the first cell counted once):

* ``symmetric1``: ``g[i,j] = c[i,j] + min(g[i-1,j-1], g[i,j-1], g[i-1,j])``
* ``symmetric2``: ``g[i,j] = min(g[i-1,j-1] + 2 c[i,j], g[i,j-1] + c[i,j], g[i-1,j] + c[i,j])``
  (normalisable by ``N + M``)
* ``asymmetric``: ``g[i,j] = c[i,j] + min(g[i-1,j], g[i-1,j-1], g[i-1,j-2])`` (the query index always
  advances by one; normalisable by ``N``)

An optional Sakoe-Chiba window keeps the cells with ``|i - j| <= window`` (dtw-python's
``sakoechiba`` window: no slope correction for unequal lengths). The open end picks the last-row cell
with the lowest *normalised* cost where the pattern has a normalisation (symmetric2: ``g / (N + j + 1)``;
asymmetric: ``g / N``, the same as the raw minimum), the raw minimum for symmetric1 — exactly what
dtw-python does for the patterns it can normalise.

The paper's aligner (``progress_*``): ``D[0, j] = c[0, j]`` for ``j = 0`` only (or for every ``j`` with
an open beginning), then ``D[i, j] = c[i, j] + min(D[i-1, k] for |k - j| <= s)``: each query frame is
matched to exactly one expert frame, the expert index moves at most ``s`` (``max_step``) frames back or
forward per query frame, and the path may end anywhere (open end). The window minimum is a sparse table
of vectorised passes (``sparse_table``); streaming keeps all experts' rows side by side with ``s``
infinities between them, so one table per frame serves every expert. Ties go to the lowest expert index.
"""

from __future__ import annotations

import functools
import sys
from collections.abc import Callable
from typing import Any

import numpy as np
from numba import njit, prange

__all__ = [
    "ASYMMETRIC",
    "all_finite",
    "STEP_PATTERNS",
    "column_medians",
    "column_sums",
    "SYMMETRIC1",
    "SYMMETRIC2",
    "dtw_many",
    "dtw_online_step",
    "blas_cost_rows",
    "blas_tiling",
    "blas_cost_rows_blocked",
    "pack_column_blocks",
    "direct_cost",
    "dtw_pair",
    "dtw_path_cost",
    "dtw_wave_block",
    "dtw_wave_pair",
    "lane_stride",
    "wave_tiling",
    "dtw_row",
    "dtw_select_end",
    "local_cost_matrix",
    "local_cost_row",
    "progress_many",
    "progress_online_step",
    "sparse_table",
    "transpose_into",
    "padded_offsets",
    "progress_pair",
    "progress_path_cost",
    "window_min",
]

SYMMETRIC1, SYMMETRIC2, ASYMMETRIC = 0, 1, 2
STEP_PATTERNS = {"symmetric1": SYMMETRIC1, "symmetric2": SYMMETRIC2, "asymmetric": ASYMMETRIC}

# Backtracking directions of canonical DTW: where cell (i, j) was reached from.
NONE, DIAG, HORIZ, VERT, SKIP = -1, 1, 2, 3, 4  # HORIZ: (i, j-1); VERT: (i-1, j); SKIP: (i-1, j-2)
START = 0

_BLOCK = 2048  # expert frames per block of the local-cost loop: the partial sums stay in L1


@njit(cache=True, nogil=True)
def local_cost_row(x, yt, start, stop, out):
    """``out[j] = ||x - yt[:, start + j]||`` for ``j < stop - start``, in the dtype of ``out``.

    ``x``: (d,), ``yt``: (d, M_total) transposed experts, ``out``: (stop - start,). The sum over the d
    coordinates runs in index order (four coordinates per pass over ``out``), as a plain loop would.
    """
    d = x.shape[0]
    m = stop - start
    for b0 in range(0, m, _BLOCK):
        b1 = min(b0 + _BLOCK, m)
        o = out[b0:b1]
        nb = b1 - b0
        for j in range(nb):
            o[j] = 0.0
        k = 0
        while k + 4 <= d:
            xa = x[k]
            xb = x[k + 1]
            xc = x[k + 2]
            xd = x[k + 3]
            ra = yt[k][start + b0 : start + b1]
            rb = yt[k + 1][start + b0 : start + b1]
            rc = yt[k + 2][start + b0 : start + b1]
            rd = yt[k + 3][start + b0 : start + b1]
            for j in range(nb):
                ea = xa - ra[j]
                eb = xb - rb[j]
                ec = xc - rc[j]
                ed = xd - rd[j]
                o[j] = (((o[j] + ea * ea) + eb * eb) + ec * ec) + ed * ed
            k += 4
        while k < d:
            xa = x[k]
            ra = yt[k][start + b0 : start + b1]
            for j in range(nb):
                ea = xa - ra[j]
                o[j] += ea * ea
            k += 1
        for j in range(nb):
            o[j] = np.sqrt(o[j])


@njit(cache=True, nogil=True)
def local_cost_matrix(x, yt, out):
    """The (N, M) Euclidean local-cost matrix of query ``x`` (N, d) against a transposed expert (d, M)."""
    m = yt.shape[1]
    for i in range(x.shape[0]):
        local_cost_row(x[i], yt, 0, m, out[i])


# ---------------------------------------------------------------------------------------------------
# Offline local costs by BLAS: |x|^2 + |y|^2 - 2 x.y, tile by tile
# ---------------------------------------------------------------------------------------------------
# Multiply-adds per BLAS call: OpenBLAS runs a product this small on the calling thread (measured: up to
# 1.5 M single-threaded, 3 M already on all threads, whose spinning wrecked a shared machine), so that
# ``*_many``'s numba threads each run their own products and nothing else spawns threads.
_BLAS_WORK = 1_000_000
_BLAS_ROWS = 64  # query rows per tile, or more while the tile stays within _BLAS_TILE_BYTES (kept in L2)
_BLAS_TILE_BYTES = 160_000  # 64 x 300 float64, 128 x 300 float32
# A cell is recomputed directly when |x - y|^2 < CANCEL (|x|^2 + |y|^2), where the subtraction would cancel
# more than one bit (float64) or four bits (float32); elsewhere the GEMM form is within about 4 d eps of
# the direct distance. It only chooses the path (see dtw_pair): near a good path |x - y| is small, so
# the cells that decide are mostly the direct ones.
CANCEL64 = 0.5
CANCEL32 = 2.0**-4
# Below this dimension the data are nearly collinear often enough that paths tie exactly in real
# arithmetic (1-D: |x - a| - |x - b| = b - a), and only the direct distances break those ties the way
# dtw-python does; small d is cheap anyway.
_BLAS_MIN_DIM = 4


@njit(cache=True, nogil=True)
def direct_cost(x, yt, j):
    """``||x - yt[:, j]||`` with the very operations of :func:`local_cost_row` (coordinates in order, in
    the dtype of ``yt``), so the same bits."""
    e = x[0] - yt[0, j]
    o = e * e
    for k in range(1, x.shape[0]):
        e = x[k] - yt[k, j]
        o = o + e * e
    return np.sqrt(o)


@njit(cache=True, nogil=True)
def _costs_from_dots(xs, xt, ysq, ythr, row):
    # row[j] <- sqrt(xs + ysq[j] - 2 row[j]) (a dot product in, a distance out) in one vectorised pass,
    # all in the dtype of ``row``; returns whether any cell cancels (d^2 < xt + ythr[j], the norms times
    # CANCEL). A boolean "or" vectorises where a floating-point minimum would not (no fast-math), and
    # unlike an integer count needs no widening of the float32 comparisons (float32: 40 -> 25 us / 300^2).
    z = xs - xs
    cancels = False
    for j in range(row.shape[0]):
        v = (xs + ysq[j]) - (row[j] + row[j])
        cancels |= v < xt + ythr[j]
        row[j] = np.sqrt(v if v > z else z)
    return cancels


@njit(cache=True, nogil=True)
def _dots_to_costs(x, xsq, yb, ysq, tau, tile):
    # tile (k, nc): the dot products of the rows x (k, d) with yb (d, nc) in, their distances out (from the
    # squared norms xsq (k,), ysq (nc,); the cells where that cancels computed directly).
    # The thresholds are stored in the tile's dtype: a float64 one would widen the float32 loop.
    nc = yb.shape[1]
    ythr = np.empty_like(ysq)
    for j in range(nc):
        ythr[j] = tau * ysq[j]
    xthr = np.empty_like(xsq)
    for r in range(x.shape[0]):
        xthr[r] = tau * xsq[r]
    for r in range(x.shape[0]):
        row = tile[r]
        xt = xthr[r]
        if _costs_from_dots(xsq[r], xt, ysq, ythr, row):
            for j in range(nc):
                c = row[j]
                if c * c < xt + ythr[j]:
                    row[j] = direct_cost(x[r], yb, j)


@njit(cache=True, nogil=True)
def blas_cost_rows(x, xsq, ye, ysq, i0, i1, tau, out):
    """``out[r, j] = ||x[i0 + r] - ye[:, j]||`` for ``i0 + r < i1``: one BLAS product, then the distances
    from the squared norms ``xsq`` (N,) and ``ysq`` (M,); cells where that cancels (``tau``, see
    ``CANCEL64``) are computed directly. ``ye``: (d, M) C-contiguous; ``out``: (>= i1 - i0, M)."""
    tile = out[: i1 - i0]
    np.dot(x[i0:i1], ye, tile)
    _dots_to_costs(x[i0:i1], xsq[i0:i1], ye, ysq, tau, tile)


@njit(cache=True, nogil=True)
def blas_tiling(n, m, d, itemsize):
    """``(rows, cols)`` of the BLAS tiles of an (n, m) local-cost matrix of ``d``-dim frames: ``rows`` a
    multiple of 4 (0: no BLAS, ``d`` too small), ``cols == m`` unless a long expert needs column blocks
    to keep each product within ``_BLAS_WORK`` at ``_BLAS_ROWS`` rows (an 8-row product against 3000
    frames spent as long packing the expert as multiplying)."""
    if d < _BLAS_MIN_DIM:
        return 0, m
    top = (n + 3) // 4 * 4
    fit = _BLAS_WORK // (m * d)
    if fit >= _BLAS_ROWS:
        rows = min(max(_BLAS_ROWS, _BLAS_TILE_BYTES // (m * itemsize)), fit, top) // 4 * 4
        return max(4, rows), m
    rows = min(_BLAS_ROWS, top)
    return rows, max(1, min(m, _BLAS_WORK // (rows * d)))


@njit(cache=True, nogil=True)
def pack_column_blocks(yt, start, stop, cols):
    """``yt[:, start:stop]`` (d, M) as blocks of ``cols`` frames, each (d, width) C-contiguous, one after
    the other in a flat array: block ``b`` is ``out[d * b * cols : d * (b * cols + width)]``."""
    d = yt.shape[0]
    m = stop - start
    out = np.empty(d * m, dtype=yt.dtype)
    for c0 in range(0, m, cols):
        c1 = min(m, c0 + cols)
        dst = out[d * c0 : d * c1].reshape((d, c1 - c0))
        for f in range(d):
            src = yt[f, start + c0 : start + c1]
            row = dst[f]
            for j in range(c1 - c0):
                row[j] = src[j]
    return out


@njit(cache=True, nogil=True)
def blas_cost_rows_blocked(x, xsq, yblocks, cols, ysq, i0, i1, tau, scratch, out):
    """:func:`blas_cost_rows` against an expert packed in column blocks (:func:`pack_column_blocks`), one
    BLAS product per block into ``scratch`` (>= (i1 - i0) * cols), copied into ``out``."""
    k = i1 - i0
    d = x.shape[1]
    m = ysq.shape[0]
    for c0 in range(0, m, cols):
        c1 = min(m, c0 + cols)
        nc = c1 - c0
        yb = yblocks[d * c0 : d * c1].reshape((d, nc))
        tile = scratch[: k * nc].reshape((k, nc))
        np.dot(x[i0:i1], yb, tile)
        _dots_to_costs(x[i0:i1], xsq[i0:i1], yb, ysq[c0:c1], tau, tile)
        for r in range(k):
            src = tile[r]
            dst = out[r, c0:c1]
            for j in range(nc):
                dst[j] = src[j]


@njit(cache=True, nogil=True)
def _local_cost_tiles(x, yt, start, stop, rows, cols):
    # What the row-by-row kernels need to take BLAS tiles of rows x cols: the expert (whole, or in
    # column blocks), the squared norms, the threshold and the scratch.
    ye = yt if start == 0 and stop == yt.shape[1] else np.ascontiguousarray(yt[:, start:stop])
    yblocks = pack_column_blocks(yt, start, stop, cols) if cols < stop - start else ye.reshape(-1)
    tau = CANCEL32 if yt.itemsize == 4 else CANCEL64
    scratch = np.empty(rows * cols if cols < stop - start else 0, dtype=yt.dtype)
    return ye, yblocks, squared_norms(x), squared_norms_t(ye), tau, scratch


@njit(cache=True, nogil=True)
def _tile_costs(x, xsq, ye, yblocks, cols, ysq, i0, i1, tau, scratch, out):
    if cols < ye.shape[1]:
        blas_cost_rows_blocked(x, xsq, yblocks, cols, ysq, i0, i1, tau, scratch, out)
    else:
        blas_cost_rows(x, xsq, ye, ysq, i0, i1, tau, out)


@njit(cache=True, nogil=True)
def squared_norms(a):
    """Row sums of squares of a (N, d) array, in its dtype."""
    out = np.empty(a.shape[0], dtype=a.dtype)
    for i in range(a.shape[0]):
        v = a[i, 0] * a[i, 0]
        for k in range(1, a.shape[1]):
            v = v + a[i, k] * a[i, k]
        out[i] = v
    return out


@njit(cache=True, nogil=True)
def squared_norms_t(yt):
    """Column sums of squares of a transposed (d, M) array, in its dtype."""
    out = yt[0] * yt[0]
    for k in range(1, yt.shape[0]):
        r = yt[k]
        for j in range(out.shape[0]):
            out[j] = out[j] + r[j] * r[j]
    return out


# ---------------------------------------------------------------------------------------------------
# Canonical DTW
# ---------------------------------------------------------------------------------------------------
@njit(cache=True, nogil=True)
def dtw_row(i, lc, prev, cur, dirs, pattern, window):
    """Row ``i`` of the accumulated cost: ``cur`` (M,) from ``prev`` (M,), row ``i - 1``.

    ``lc`` (M,) holds the row's local costs; ``dirs`` (M,) int8 receives where each cell was reached
    from. ``window < 0`` means no window. Cells outside the window are ``+inf``.
    """
    inf = np.inf
    m = lc.shape[0]
    lo = 0
    hi = m - 1
    if window >= 0:
        lo = min(max(0, i - window), m)
        hi = min(m - 1, i + window)
    for j in range(lo):
        cur[j] = inf
        dirs[j] = NONE
    for j in range(hi + 1, m):
        cur[j] = inf
        dirs[j] = NONE
    if i == 0:
        left = inf
        for j in range(lo, hi + 1):
            if j == 0:
                left = lc[0]
                code = START
            elif pattern != ASYMMETRIC and left < inf:
                left = left + lc[j]
                code = HORIZ
            else:
                left = inf
                code = NONE
            cur[j] = left
            dirs[j] = code
        return
    # The predecessors are carried in scalars, so that each cell reads prev[j] and lc[j] only.
    diag = prev[lo - 1] if lo >= 1 else inf
    if pattern == ASYMMETRIC:
        skip = prev[lo - 2] if lo >= 2 else inf
        for j in range(lo, hi + 1):
            up = prev[j]
            best = up
            code = VERT
            if diag < best:
                best = diag
                code = DIAG
            if skip < best:
                best = skip
                code = SKIP
            if best == inf:
                code = NONE
            cur[j] = best + lc[j]
            dirs[j] = code
            skip = diag
            diag = up
    else:
        w = 2.0 if pattern == SYMMETRIC2 else 1.0
        left = inf
        for j in range(lo, hi + 1):
            c = lc[j]
            up = prev[j]
            best = diag + w * c
            code = DIAG
            v = left + c
            if v < best:
                best = v
                code = HORIZ
            v = up + c
            if v < best:
                best = v
                code = VERT
            if best == inf:
                code = NONE
            cur[j] = best
            dirs[j] = code
            left = best
            diag = up


@njit(cache=True, nogil=True)
def dtw_select_end(g, n, pattern, open_end):
    """The expert index where the path ends, given the last row ``g`` (M,) after ``n`` query frames."""
    m = g.shape[0]
    if not open_end:
        return m - 1
    best = np.inf
    arg = m - 1
    for j in range(m):
        v = g[j]
        if pattern == SYMMETRIC2:
            v = v / (n + j + 1)
        if v < best:
            best = v
            arg = j
    return arg


@njit(cache=True, nogil=True, inline="always")
def _step_back(code, i, j):
    """One backtracking step, the direction decode shared by every canonical-DTW backtrack: the cell
    before (i, j) on the path, given the direction ``code`` that reached (i, j); ``(i', j', True)``, or
    ``(i, j, False)`` where the path starts (``START``) or the cell was unreachable (``NONE``). Inlined
    into each backtrack's loop (numba IR inlining), so it costs no call."""
    if code == DIAG:
        return i - 1, j - 1, True
    if code == HORIZ:
        return i, j - 1, True
    if code == VERT:
        return i - 1, j, True
    if code == SKIP:
        return i - 1, j - 2, True
    return i, j, False


@njit(cache=True, nogil=True)
def _dtw_backtrack(dirs, i, j, path):
    """Fill ``path`` (K_max, 2) from its end with the cells leading to (i, j); return the first used row."""
    k = path.shape[0] - 1
    path[k, 0] = i
    path[k, 1] = j
    while True:
        i, j, moved = _step_back(dirs[i, j], i, j)
        if not moved:
            break
        k -= 1
        path[k, 0] = i
        path[k, 1] = j
    return k


# Symmetric patterns without a window (the default) are swept by anti-diagonals, block by block. Along an
# anti-diagonal no cell depends on another, so one vectorised loop computes all of them; row by row, every
# cell waited for its left neighbour (an add and a compare: the row was one long dependency chain).
# Blocks of 104 x 300 cells: the skewed costs (250 kB float64) and the BLAS tile stay in L2, and at d = 32
# one BLAS product per block. Measured on 300^2, 1000^2 and 3000^2 against 60-300 rows x 256-512 columns:
# the best or within 3% everywhere (512 columns: 1.3x slower at 3000^2).
_WAVE_COLS = 300
_WAVE_ROWS = 104
_DIAG_F, _HORIZ_F, _VERT_F = float(DIAG), float(HORIZ), float(VERT)


@njit(cache=True, nogil=True)
def lane_stride(nr):
    """The distance between anti-diagonals in a block's skewed arrays: ``nr`` rounded up to an odd number
    (a power-of-two stride, 128 rows = 1 kB, sent every write of the skew to the same few cache sets:
    1.5x slower)."""
    return nr | 1


@njit(cache=True, nogil=True, inline="never")
def _wave_diagonal(c, dg, upl, cur, ds, w):
    # The cells of one anti-diagonal: cell t has local cost c[t], diagonal neighbour dg[t], upper neighbour
    # upl[t] and left neighbour upl[t + 1]. Its own function, so that LLVM sees plain 1-D arrays and
    # vectorises. The operations and tie order of dtw_row (diagonal, horizontal, vertical), as selects:
    # which neighbour wins is a coin toss on real data. The direction is chosen as a float and converted
    # once (a third fewer instructions than narrowing two comparison masks to int8 and blending).
    for t in range(c.shape[0]):
        cc = c[t]
        dv = dg[t] + w * cc
        uv = upl[t] + cc
        lv = upl[t + 1] + cc
        m1 = uv if uv < dv else dv
        h = lv < dv
        b = lv if h else dv
        cur[t] = lv if lv < m1 else m1
        code = _VERT_F if uv < b else (_HORIZ_F if h else _DIAG_F)
        ds[t] = np.int8(code)


@njit(cache=True, nogil=True)
def dtw_wave_block(cs, nr, nc, above, corner, left, last, right, ds, lanes, w, origin):
    """One block of ``nr`` x ``nc`` cells of symmetric1/2 DTW (no window), anti-diagonal by anti-diagonal.

    ``cs``: the block's local costs, skewed: cell (r, j) at ``cs[(r + j) * L + r]`` (``L =
    lane_stride(nr)``), so that each
    anti-diagonal is contiguous; ``ds`` receives the directions in the same layout. ``above`` (nc,) and
    ``corner``: the accumulated costs of the row above the block and of the cell above-left of it;
    ``left`` (nr,): of the column left of it (``+inf`` outside the matrix). ``last`` (nc,) and ``right``
    (nr,) receive the block's last row and last column. ``lanes``: (3, >= nr + 2) float64 scratch, the
    last three anti-diagonals, lane ``r + 1`` for row ``r`` and lane 0 for the row above. ``origin``: the
    block holds cell (0, 0), which is the local cost itself.
    """
    inf = np.inf
    ls = lane_stride(nr)
    for p in range(3):
        for q in range(nr + 2):
            lanes[p, q] = inf
    lanes[2, 0] = above[0]  # anti-diagonal -1: the row above at column 0 and the left column at row 0
    lanes[2, 1] = left[0]
    lanes[1, 0] = corner  # anti-diagonal -2: the corner
    for k in range(nr + nc - 1):
        p0 = k % 3
        p1 = (k + 2) % 3
        p2 = (k + 1) % 3
        lo = max(0, k - nc + 1)
        hi = min(nr - 1, k)
        base = k * ls
        _wave_diagonal(
            cs[base + lo : base + hi + 1],
            lanes[p2, lo : hi + 1],
            lanes[p1, lo : hi + 2],
            lanes[p0, lo + 1 : hi + 2],
            ds[base + lo : base + hi + 1],
            w,
        )
        if origin and k == 0:
            lanes[p0, 1] = cs[0]
            ds[0] = START
        lanes[p0, 0] = above[k + 1] if k + 1 < nc else inf
        if hi + 1 < nr:  # row hi + 1 enters at the next anti-diagonal: its left neighbour
            lanes[p0, hi + 2] = left[hi + 1]
        if k >= nr - 1:
            last[k - nr + 1] = lanes[p0, nr]
        if k >= nc - 1:
            right[k - nc + 1] = lanes[p0, k - nc + 2]


@njit(cache=True, nogil=True)
def _skew_row(row, cs, r, nr):
    # cs[(r + j) * L + r] = row[j]: one row of a block into the anti-diagonal layout.
    ls = lane_stride(nr)
    out = cs[r * (ls + 1) :: ls]
    for j in range(row.shape[0]):
        out[j] = row[j]


@njit(cache=True, nogil=True)
def _blas_cost_block(x, xsq, yb, ysq, tau, tile, cs):
    """The local costs of the block ``x`` (nr, d) x ``yb`` (d, nc) into the skewed ``cs`` (see
    :func:`dtw_wave_block`): one BLAS product into ``tile`` (nr, nc), the distances from the squared
    norms (the cells where that cancels computed directly, as :func:`blas_cost_rows`)."""
    nr = x.shape[0]
    nc = yb.shape[1]
    step = max(4, _BLAS_WORK // (nc * x.shape[1]))  # rows per product
    for r0 in range(0, nr, step):
        r1 = min(nr, r0 + step)
        np.dot(x[r0:r1], yb, tile[r0:r1])
    _dots_to_costs(x, xsq, yb, ysq, tau, tile)
    for r in range(nr):
        _skew_row(tile[r], cs, r, nr)


@njit(cache=True, nogil=True)
def _wave_backtrack(ds, rb, cb, n, i, j, path):
    """``_dtw_backtrack`` from cell (i, j) over the blocks' skewed directions ``ds`` (row block, column
    block, flat), blocks of ``rb`` x ``cb`` cells, ``n`` query frames: only the lookup of a cell's
    direction differs; the step is the same :func:`_step_back`."""
    k = path.shape[0] - 1
    path[k, 0] = i
    path[k, 1] = j
    while True:
        br = i // rb
        bc = j // cb
        nr = min(rb, n - br * rb)
        r = i - br * rb
        i, j, moved = _step_back(ds[br, bc, (r + j - bc * cb) * lane_stride(nr) + r], i, j)
        if not moved:
            break
        k -= 1
        path[k, 0] = i
        path[k, 1] = j
    return k


@njit(cache=True, nogil=True)
def wave_tiling(n, m, d):
    """``(rows, cols, blas)``: the blocks of :func:`dtw_wave_block` for an (n, m) matrix of ``d``-dim
    frames, and whether their local costs come from BLAS (``d >= 4``; narrower blocks where ``d`` is so
    large that 4 rows of 300 columns would pass ``_BLAS_WORK``)."""
    cols = min(m, _WAVE_COLS)
    blas = d >= _BLAS_MIN_DIM
    if blas:
        cols = max(1, min(cols, _BLAS_WORK // (4 * d)))
    return min(n, _WAVE_ROWS), cols, blas


@njit(cache=True, nogil=True)
def _dtw_wave_pair(x, yt, start, stop, pattern, open_end, path):
    """Symmetric1/2 DTW without a window (``dtw_pair``'s default case), block by block: the local costs
    of a block (BLAS products, or direct where ``d`` is small), then its anti-diagonal sweep."""
    rb, cb, blas = wave_tiling(x.shape[0], stop - start, x.shape[1])
    return dtw_wave_pair(x, yt, start, stop, pattern, open_end, path, rb, cb, blas)


@njit(cache=True, nogil=True)
def dtw_wave_pair(x, yt, start, stop, pattern, open_end, path, rb, cb, blas):
    """:func:`_dtw_wave_pair` with the blocks (``rb`` x ``cb`` cells) and the local costs' source given."""
    n = x.shape[0]
    d = x.shape[1]
    m = stop - start
    w = 2.0 if pattern == SYMMETRIC2 else 1.0
    nbr = (n + rb - 1) // rb
    nbc = (m + cb - 1) // cb
    ds = np.empty((nbr, nbc, (rb + cb - 1) * lane_stride(rb)), dtype=np.int8)
    cs = np.empty((rb + cb - 1) * lane_stride(rb), dtype=yt.dtype)
    tile = np.empty(rb * cb, dtype=yt.dtype)
    lanes = np.empty((3, rb + 2), dtype=np.float64)
    above = np.full(m, np.inf)
    below = np.empty(m, dtype=np.float64)
    left = np.empty(rb, dtype=np.float64)
    right = np.empty(rb, dtype=np.float64)
    if blas:
        xsq = squared_norms(x)
        tau = CANCEL32 if yt.itemsize == 4 else CANCEL64
        yblocks = pack_column_blocks(yt, start, stop, cb)
        ysq = squared_norms_t(yt[:, start:stop])
    for br in range(nbr):
        i0 = br * rb
        i1 = min(n, i0 + rb)
        nr = i1 - i0
        for t in range(nr):
            left[t] = np.inf
        for bc in range(nbc):
            c0 = bc * cb
            c1 = min(m, c0 + cb)
            nc = c1 - c0
            t = tile[: nr * nc].reshape((nr, nc))
            if blas:
                yb = yblocks[d * c0 : d * c1].reshape((d, nc))
                _blas_cost_block(x[i0:i1], xsq[i0:i1], yb, ysq[c0:c1], tau, t, cs)
            else:
                for r in range(nr):
                    local_cost_row(x[i0 + r], yt, start + c0, start + c1, t[r])
                    _skew_row(t[r], cs, r, nr)
            corner = above[c0 - 1] if c0 > 0 else np.inf
            top = above[c0:c1]
            origin = i0 + c0 == 0
            dtw_wave_block(cs, nr, nc, top, corner, left, below[c0:c1], right, ds[br, bc], lanes, w, origin)
            left, right = right, left
        above, below = below, above
    jend = dtw_select_end(above, n, pattern, open_end)
    first = _wave_backtrack(ds, rb, cb, n, n - 1, jend, path)
    return dtw_path_cost(x, yt, start, path, first, pattern), first


@njit(cache=True, nogil=True)
def dtw_path_cost(x, yt, start, path, first, pattern):
    """The accumulated cost of the path ``path[first:]`` with direct local costs, added in the order and
    with the weights of the recursion: bit for bit what ``dtw_row`` accumulates along that path."""
    i0 = path[first, 0]
    j0 = path[first, 1]
    acc = np.float64(direct_cost(x[i0], yt, start + j0))
    for k in range(first + 1, path.shape[0]):
        i = path[k, 0]
        j = path[k, 1]
        c = direct_cost(x[i], yt, start + j)
        if pattern == SYMMETRIC2 and i != i0 and j != j0:
            acc = acc + 2.0 * c
        else:
            acc = acc + c
        i0 = i
        j0 = j
    return acc


@njit(cache=True, nogil=True)
def dtw_pair(x, yt, start, stop, pattern, window, open_end, path):
    """Canonical DTW of query ``x`` (N, d) against expert ``yt[:, start:stop]``.

    ``path``: (N + M, 2) int64 buffer, filled from its end. Returns ``(cost, first)``: the path is
    ``path[first:]``; ``cost`` is ``inf`` (and the path empty) when no path fits the window.

    Two stages, block by block: the local costs of a block by one BLAS product (``|x|^2 + |y|^2 -
    2 x.y``, the cancelling cells direct; direct distances throughout where ``d < 4``), then the
    recursion over the block (symmetric patterns without a window by anti-diagonals,
    :func:`dtw_wave_block`; the others row by row, :func:`dtw_row`). The GEMM form can differ from the
    direct distance in its last bits, so it only chooses the path: the cost returned is the path's,
    recomputed with direct distances in the recursion's order (:func:`dtw_path_cost`) -- the number
    that streaming (``dtw_online_step``, direct distances throughout) reports for the same path.
    """
    if window < 0 and pattern != ASYMMETRIC:
        return _dtw_wave_pair(x, yt, start, stop, pattern, open_end, path)
    n = x.shape[0]
    d = x.shape[1]
    m = stop - start
    rows, cols = blas_tiling(n, m, d, yt.itemsize)
    prev = np.empty(m, dtype=np.float64)
    cur = np.empty(m, dtype=np.float64)
    dirs = np.empty((n, m), dtype=np.int8)
    if rows > 0:
        ye, yblocks, xsq, ysq, tau, scratch = _local_cost_tiles(x, yt, start, stop, rows, cols)
        lc = np.empty((rows, m), dtype=yt.dtype)
        for i0 in range(0, n, rows):
            i1 = min(n, i0 + rows)
            _tile_costs(x, xsq, ye, yblocks, cols, ysq, i0, i1, tau, scratch, lc)
            for i in range(i0, i1):
                dtw_row(i, lc[i - i0], prev, cur, dirs[i], pattern, window)
                prev, cur = cur, prev
    else:
        lc1 = np.empty(m, dtype=yt.dtype)
        for i in range(n):
            local_cost_row(x[i], yt, start, stop, lc1)
            dtw_row(i, lc1, prev, cur, dirs[i], pattern, window)
            prev, cur = cur, prev
    jend = dtw_select_end(prev, n, pattern, open_end)
    if prev[jend] == np.inf:
        return np.inf, path.shape[0]
    first = _dtw_backtrack(dirs, n - 1, jend, path)
    return dtw_path_cost(x, yt, start, path, first, pattern), first


@njit(cache=True, parallel=True)
def _dtw_many(xs, qoff, yt, eoff, pq, pe, pattern, window, open_end, costs, paths, poff, pfirst):
    """The pairs ``p`` = (query ``pq[p]``, expert ``pe[p]``) in parallel, any pairs (every query against
    every expert, or each camera's query against its own experts) in one call.

    ``xs``: queries concatenated (sum N, d) with offsets ``qoff``; ``yt``: experts transposed and
    concatenated (d, sum M) with offsets ``eoff``. Pair ``p``'s path buffer is ``paths[poff[p]:poff[p+1]]``
    and its path starts at row ``pfirst[p]`` of that buffer.
    """
    for p in prange(pq.shape[0]):
        q = pq[p]
        e = pe[p]
        cost, first = dtw_pair(
            xs[qoff[q] : qoff[q + 1]],
            yt,
            eoff[e],
            eoff[e + 1],
            pattern,
            window,
            open_end,
            paths[poff[p] : poff[p + 1]],
        )
        costs[p] = cost
        pfirst[p] = first


@njit(cache=True, nogil=True)
def dtw_online_step(x, yt, eoff, i, prev, cur, lc, dirs, pattern, window, out_idx, out_cost):
    """Row ``i`` of every expert's open-end DTW against one new query frame ``x`` (d,).

    ``prev``/``cur``/``lc``/``dirs``: (sum M,) state and scratch; the caller swaps ``prev`` and ``cur``
    afterwards. Writes each expert's open-end choice (index, raw accumulated cost) for the prefix.
    """
    for e in range(eoff.shape[0] - 1):
        a = eoff[e]
        b = eoff[e + 1]
        local_cost_row(x, yt, a, b, lc[a:b])
        dtw_row(i, lc[a:b], prev[a:b], cur[a:b], dirs[a:b], pattern, window)
        j = dtw_select_end(cur[a:b], i + 1, pattern, True)
        out_idx[e] = j
        out_cost[e] = cur[a + j]


# ---------------------------------------------------------------------------------------------------
# The paper's aligner: open end, expert index may move back, at most s expert frames per query frame
# ---------------------------------------------------------------------------------------------------
@njit(cache=True, nogil=True, inline="never")
def _pair_min(src, ahead, dst, count):
    # Its own function, so that LLVM sees two plain arrays and vectorises (in-line, the ping-pong
    # between two buffers hid which one is read and which written, and the loop ran scalar).
    for t in range(count):
        u = src[t]
        v = ahead[t]
        dst[t] = u if u <= v else v


@njit(cache=True, nogil=True)
def sparse_table(src, w, buf_a, buf_b):
    """Minima over runs of ``P`` cells of ``src`` (L,), ``P`` the largest power of two <= ``w``.

    Returns ``(table, P)`` with ``table[q] = min(src[q : q + P])`` for ``q <= L - P``; ``table`` is
    ``src`` itself when ``P == 1``, else one of the scratch buffers (each at least L long). A window
    of ``w`` cells starting at ``q`` is then ``min(table[q], table[q + w - P])``. ``log2(P)`` passes,
    each one vectorised loop, none sequential: for the windows used here this beats the
    three-comparison algorithms (van Herk / Gil-Werman), whose prefix and suffix passes are chains.
    """
    n = src.shape[0]
    k = 1
    table = src
    flip = False
    while 2 * k <= w:
        dst = buf_b if flip else buf_a
        _pair_min(table, table[k:], dst, n - 2 * k + 1)
        table = dst
        flip = not flip
        k *= 2
    return table, k


@njit(cache=True, nogil=True)
def window_min(prev, s, out, buf_a, buf_b):
    """``out[j] = min(prev[k] for |k - j| <= s, 0 <= k < M)``: the sliding minimum over ``2 s + 1`` cells.

    ``prev`` is copied between ``s`` infinities and reduced by :func:`sparse_table`; a window is the
    minimum of two overlapping runs. Scratch ``buf_a, buf_b``: at least ``M + 2 s`` long.
    """
    inf = np.inf
    m = prev.shape[0]
    for t in range(s):
        buf_a[t] = inf
        buf_a[s + m + t] = inf
    body = buf_a[s : s + m]
    for j in range(m):
        body[j] = prev[j]
    w = 2 * s + 1
    if w == 1:
        for j in range(m):
            out[j] = prev[j]
        return
    table, k = sparse_table(buf_a[: m + 2 * s], w, buf_b, buf_a)
    _pair_min(table, table[w - k :], out, m)


@njit(cache=True, nogil=True)
def _step_argmin(row, j, s, f, lam):
    """The lowest index ``k`` with ``|k - j| <= s`` where ``row[k]`` plus the step's penalty (``lam`` per
    expert frame beyond the free ``f``) is smallest: the predecessor of cell ``j``, for backtracking. The
    penalty is added as the forward pass adds it, so the minimum found is the one the row holds."""
    lo = max(0, j - s)
    hi = min(row.shape[0] - 1, j + s)
    best = np.inf
    arg = -1
    for k in range(lo, hi + 1):
        d = abs(k - j)
        v = row[k] if d <= f else row[k] + lam * (d - f)
        if arg < 0 or v < best:
            best = v
            arg = k
    return arg


@njit(cache=True, nogil=True)
def _argmin(row):
    best = row[0]
    arg = 0
    for j in range(1, row.shape[0]):
        if row[j] < best:
            best = row[j]
            arg = j
    return arg


@njit(cache=True, nogil=True)
def _progress_first_row(lc, row, open_begin):
    inf = np.inf
    row[0] = lc[0]
    for j in range(1, lc.shape[0]):
        row[j] = lc[j] if open_begin else inf


@njit(cache=True, nogil=True, inline="never")
def _progress_padded_row(lc, table, k, prev, p, s, f, lam, out):
    """``out = lc + min(free window minimum, penalised steps)`` for the cells at padded positions
    ``p .. p + M - 1`` of the previous row ``prev`` (``s`` infinities around each expert), whose sparse
    ``table`` (runs of ``k``, over windows of ``2 f + 1``) was built over ``prev``. Its own function, so that
    LLVM sees plain arrays and vectorises (in-line, the buffer returned by sparse_table hid which is read)."""
    _finish_row_in(lc, table, k, 2 * f + 1, prev, p, s, f, lam, out)


@njit(cache=True, nogil=True)
def progress_path_cost(x, yt, start, path_j, f, lam):
    """The cost of the matched expert frames ``path_j`` (N,) with direct local costs and the steps'
    penalties, added in the recursion's order: bit for bit what streaming (``progress_online_step``)
    accumulates along them."""
    acc = np.float64(direct_cost(x[0], yt, start + path_j[0]))
    for i in range(1, x.shape[0]):
        d = abs(path_j[i] - path_j[i - 1])
        acc = direct_cost(x[i], yt, start + path_j[i]) + (acc if d <= f else acc + lam * (d - f))
    return acc


@njit(cache=True, nogil=True, inline="always")
def _pair_min_in(src, ahead, dst, count):
    for t in range(count):
        u = src[t]
        v = ahead[t]
        dst[t] = u if u <= v else v


@njit(cache=True, nogil=True, inline="always")
def _add_window_in(lc, lo, hi, out):
    for j in range(lc.shape[0]):
        u = lo[j]
        v = hi[j]
        out[j] = lc[j] + (u if u <= v else v)


@njit(cache=True, nogil=True, inline="always")
def _min_penalised_in(lo, hi, pen, out):
    for j in range(out.shape[0]):
        u = lo[j]
        v = hi[j]
        c = (u if u <= v else v) + pen
        o = out[j]
        out[j] = o if o <= c else c


@njit(cache=True, nogil=True, inline="always")
def _finish_row_in(lc, tab, k, w, src, p, s, f, lam, out):
    # The row of the cells at padded positions p .. p + M - 1 of the previous row ``src`` (``s`` infinities
    # around each expert), from the free window's sparse table ``tab`` (runs of ``k``) and, beyond the free
    # steps, the penalised ones read from ``src``.
    m = lc.shape[0]
    b = p - f
    lo = tab[b : b + m]
    hi = tab[b + w - k : b + w - k + m]
    if s == f:
        _add_window_in(lc, lo, hi, out)
        return
    _pair_min_in(lo, hi, out, m)
    for d in range(f + 1, s + 1):
        _min_penalised_in(src[p - d : p - d + m], src[p + d : p + d + m], lam * (d - f), out)
    for j in range(m):
        out[j] = lc[j] + out[j]


@njit(cache=True, nogil=True, inline="always")
def _pad_row(D, i, s, m):
    # the ``s`` infinities each side of row ``i``'s ``m`` cells, which the next row's window reads in place
    D[i, :s] = np.inf
    D[i, s + m :] = np.inf


@njit(cache=True, nogil=True)
def _progress_row(i, lc, D, s, f, lam, open_begin, buf_a, buf_b):
    """Row ``i`` of ``D`` (padded by ``s`` infinities each side) from row ``i - 1`` and the local costs
    ``lc``: :func:`sparse_table`'s passes over the free window (``2 f + 1`` cells), the penalised steps
    beyond it, written out in one function (called per row, sparse_table's returned views and calls
    cost as much as its passes)."""
    m = lc.shape[0]
    if i == 0:
        _progress_first_row(lc, D[0, s : s + m], open_begin)
        return
    src = D[i - 1]
    out = D[i, s : s + m]
    w = 2 * f + 1
    if w == 1:
        _finish_row_in(lc, src, 1, w, src, s, s, f, lam, out)  # no table: the window is the cell
        return
    n = src.shape[0]
    _pair_min_in(src, src[1:], buf_a, n - 1)
    k = 2
    in_b = False
    while 2 * k <= w:
        if in_b:
            _pair_min_in(buf_b, buf_b[k:], buf_a, n - 2 * k + 1)
        else:
            _pair_min_in(buf_a, buf_a[k:], buf_b, n - 2 * k + 1)
        in_b = not in_b
        k *= 2
    if in_b:
        _finish_row_in(lc, buf_b, k, w, src, s, s, f, lam, out)
    else:
        _finish_row_in(lc, buf_a, k, w, src, s, s, f, lam, out)


@njit(cache=True, nogil=True)
def progress_pair(x, yt, start, stop, s, f, lam, open_begin, path_j):
    """The paper's aligner, offline, for query ``x`` (N, d) against expert ``yt[:, start:stop]``.

    Steps of up to ``f`` expert frames are free, longer ones up to ``s`` cost ``lam`` per frame beyond
    ``f`` (``f == s``: the paper's hard bound alone). Writes the matched expert frame of every query frame
    into ``path_j`` (N,) and returns the cost ``min_j D[N-1, j]`` (the path ends at the lowest such ``j``).
    Keeps ``D`` (N, M) float64 to backtrack, each row between ``s`` infinities so that the next row's
    window minimum reads it in place: the predecessor of ``(i, j)`` is recomputed as the window's argmin,
    which is cheaper than carrying argmins through the sliding minimum. Local costs as in ``dtw_pair``:
    BLAS tiles choose the path, and the cost returned is the path's with direct distances
    (:func:`progress_path_cost`).
    """
    return progress_prior_pair(x, yt, start, stop, s, f, lam, open_begin, path_j[:0], 0.0, 0.0, path_j)


@njit(cache=True, nogil=True, inline="always")
def _add_prior(lc, c, band, weight):
    # lc[j] += weight * (frames beyond ``band`` from the guide's frame ``c``)
    for j in range(lc.shape[0]):
        gap = abs(j - c) - band
        if gap > 0:
            lc[j] += weight * gap


@njit(cache=True, nogil=True)
def progress_prior_pair(x, yt, start, stop, s, f, lam, open_begin, center, band, weight, path_j):
    """:func:`progress_pair` with a prior on where the path runs: query frame ``i`` pays ``weight`` per
    expert frame its match lies beyond ``band`` frames from ``center[i]`` (the guided aligner's guide path),
    on top of its local cost; ``weight == 0`` is :func:`progress_pair` exactly. The cost returned is the
    path's local costs and steps without the prior, comparable across experts as the plain one is."""
    n = x.shape[0]
    d = x.shape[1]
    m = stop - start
    prior = weight > 0
    buf_a = np.empty(m + 2 * s, dtype=np.float64)
    buf_b = np.empty(m + 2 * s, dtype=np.float64)
    D = np.empty((n, m + 2 * s), dtype=np.float64)
    for i in range(n):
        _pad_row(D, i, s, m)
    rows, cols = blas_tiling(n, m, d, yt.itemsize)
    if rows > 0:
        ye, yblocks, xsq, ysq, tau, scratch = _local_cost_tiles(x, yt, start, stop, rows, cols)
        lc = np.empty((rows, m), dtype=yt.dtype)
        for i0 in range(0, n, rows):
            i1 = min(n, i0 + rows)
            _tile_costs(x, xsq, ye, yblocks, cols, ysq, i0, i1, tau, scratch, lc)
            for i in range(i0, i1):
                if prior:
                    _add_prior(lc[i - i0], center[i], band, weight)
                _progress_row(i, lc[i - i0], D, s, f, lam, open_begin, buf_a, buf_b)
    else:
        lc1 = np.empty(m, dtype=yt.dtype)
        for i in range(n):
            local_cost_row(x[i], yt, start, stop, lc1)
            if prior:
                _add_prior(lc1, center[i], band, weight)
            _progress_row(i, lc1, D, s, f, lam, open_begin, buf_a, buf_b)
    j = _argmin(D[n - 1, s : s + m])
    path_j[n - 1] = j
    for i in range(n - 1, 0, -1):
        j = _step_argmin(D[i - 1, s : s + m], j, s, f, lam)
        path_j[i - 1] = j
    if rows > 0 or prior:
        return progress_path_cost(x, yt, start, path_j, f, lam)
    return D[n - 1, s + path_j[n - 1]]


@njit(cache=True, nogil=True)
def guided_online_step(
    t, base, xm, xg, ytm, ytg, start, stop, s, f, lam, open_begin, band, weight,
    Dg, Dm, LCm, Xm, gpath, mpath, cum, lc, buf_a, buf_b,
):
    """Query frame ``t`` of a guided stream against one expert (``ytm``/``ytg[:, start:stop]``, its main and
    guide halves): afterwards ``mpath[t]`` and ``cum[t]`` are :func:`progress_prior_pair`'s path end and
    cost for the prefix ``x[:t + 1]``, with the guide's prefix path as the prior. Returns ``(mpath[t],
    cut)``.

    Both passes keep their rows (``Dg``, ``Dm``: padded, M + 2 s wide), as do the per-frame arrays (``LCm``,
    ``Xm``, ``gpath``, ``mpath``, ``cum``); row ``r`` of each holds frame ``base + r`` (``base`` 0: every
    frame since the start). The guide's rows only grow, since its recursion is causal; its path over the
    prefix is backtracked from the new end until it meets the previous frame's path, below which nothing
    changes. Main rows are recomputed from the lowest guide frame that moved (the prior of those rows
    changed), from the stored local costs ``LCm``; the main path is backtracked until it meets the previous
    one below that frame, and its cost ``cum`` (the path's direct local costs and steps, summed as
    :func:`progress_path_cost` sums them) is redone from where the path changed. A frame costs O(rows that
    changed x M), not O(t x M).

    With ``base`` > 0 the frames before ``base`` are gone and frame ``base`` is final: a backtrack stops
    above it. ``cut`` is True when one reached it still changing the path, the one case where the answer
    may differ from the whole prefix's alignment."""
    m = stop - start
    prior = weight > 0
    cut = False
    r = t - base
    low = t  # the lowest frame whose guide match (so prior) changed
    if prior:
        _pad_row(Dg, r, s, m)
        local_cost_row(xg, ytg, start, stop, lc)
        _progress_row(r, lc, Dg, s, f, lam, open_begin, buf_a, buf_b)
        j = _argmin(Dg[r, s : s + m])
        gpath[r] = j
        for i in range(t, base, -1):
            k = _step_argmin(Dg[i - 1 - base, s : s + m], j, s, f, lam)
            if k == gpath[i - 1 - base]:
                break
            if i - 1 == base and base > 0:  # frame ``base`` is final
                cut = True
                break
            gpath[i - 1 - base] = k
            low = i - 1
            j = k
    Xm[r] = xm
    local_cost_row(xm, ytm, start, stop, LCm[r])
    for i in range(low, t + 1):
        lc[:] = LCm[i - base]
        if prior:
            _add_prior(lc, gpath[i - base], band, weight)
        _pad_row(Dm, i - base, s, m)
        _progress_row(i - base, lc, Dm, s, f, lam, open_begin, buf_a, buf_b)
    j = _argmin(Dm[r, s : s + m])
    mpath[r] = j
    changed = t
    for i in range(t, base, -1):
        k = _step_argmin(Dm[i - 1 - base, s : s + m], j, s, f, lam)
        if i - 1 < low and k == mpath[i - 1 - base]:  # rows below ``low`` are as before: so is the path
            break
        if i - 1 == base and base > 0:  # below ``low`` (which is above ``base``) and the path moved
            cut = True
            break
        mpath[i - 1 - base] = k
        changed = i - 1
        j = k
    for i in range(changed, t + 1):
        c = direct_cost(Xm[i - base], ytm, start + mpath[i - base])
        if i == 0:
            cum[0] = np.float64(c)
        else:
            d = abs(mpath[i - base] - mpath[i - 1 - base])
            cum[i - base] = c + (cum[i - 1 - base] if d <= f else cum[i - 1 - base] + lam * (d - f))
    return mpath[r], cut


@njit(cache=True, parallel=True)
def _progress_many(xs, qoff, yt, eoff, pq, pe, s, f, lam, open_begin, costs, path_j, joff):
    """The pairs ``p`` = (query ``pq[p]``, expert ``pe[p]``) of the paper's aligner in parallel.

    ``path_j``: int64; pair ``p``'s matched expert frames are ``path_j[joff[p]:joff[p + 1]]`` (one per
    query frame).
    """
    for p in prange(pq.shape[0]):
        q = pq[p]
        e = pe[p]
        costs[p] = progress_pair(
            xs[qoff[q] : qoff[q + 1]],
            yt,
            eoff[e],
            eoff[e + 1],
            s,
            f,
            lam,
            open_begin,
            path_j[joff[p] : joff[p + 1]],
        )


def padded_offsets(eoff: np.ndarray, s: int) -> np.ndarray:
    """Where each expert's row starts in the streaming state: experts side by side, ``s`` infinities
    before, between and after them (``(E,)`` int64; the state is ``eoff[-1] + (E + 1) s`` long)."""
    return (eoff[:-1] + s * np.arange(1, eoff.shape[0], dtype=np.int64)).astype(np.int64)


@njit(cache=True, nogil=True)
def progress_online_step(
    x, yt, eoff, poff, s, f, lam, state, first, open_begin, lc, prev, buf_a, buf_b, out_idx, out_cost
):
    """One query frame ``x`` (d,) against every expert: one compiled call per frame for all experts.

    ``state`` holds every expert's last row ``D[i-1, :]``, expert ``e`` at ``state[poff[e]:][:M_e]``
    between runs of ``s`` infinities (:func:`padded_offsets`), and is updated in place; ``first`` says
    that ``x`` is query frame 0. The free window's minimum (``2 f + 1`` cells) of all experts is one
    sparse table over the whole padded state (the infinities keep experts apart), so each frame makes a
    few long vectorised passes and allocates nothing. Steps beyond ``f`` (up to ``s``, ``lam`` per frame
    beyond ``f``) read a copy of the state in ``prev``. Scratch: ``lc`` (sum M,) in the experts' dtype,
    ``prev, buf_a, buf_b`` (as long as ``state``). Writes each expert's best-matching frame now and the
    accumulated cost of that fit.
    """
    total = yt.shape[1]
    local_cost_row(x, yt, 0, total, lc)  # all experts in one pass over the concatenated storage
    ne = eoff.shape[0] - 1
    if first:
        for e in range(ne):
            a = eoff[e]
            b = eoff[e + 1]
            row = state[poff[e] : poff[e] + b - a]
            _progress_first_row(lc[a:b], row, open_begin)
            j = _argmin(row)
            out_idx[e] = j
            out_cost[e] = row[j]
        return
    src = state
    if s > f:  # the penalised steps read the previous row while the new one is written over it
        for t in range(state.shape[0]):
            prev[t] = state[t]
        src = prev
    table, k = sparse_table(src, 2 * f + 1, buf_a, buf_b)
    for e in range(ne):
        a = eoff[e]
        b = eoff[e + 1]
        p = poff[e]
        row = state[p : p + b - a]
        _progress_padded_row(lc[a:b], table, k, src, p, s, f, lam, row)
        j = _argmin(row)
        out_idx[e] = j
        out_cost[e] = row[j]


@njit(cache=True, nogil=True)
def transpose_into(src, dst, start):
    """``dst[:, start:start + N] = src.T`` for a (N, d) ``src``, converting to the dtype of ``dst`` (a
    plain loop: numpy's strided, converting transpose was 10x slower)."""
    for j in range(src.shape[0]):
        row = src[j]
        for k in range(row.shape[0]):
            dst[k, start + j] = row[k]


@njit(cache=True, nogil=True)
def all_finite(a):
    """Whether every value of a 1-D float array is finite: one vectorised pass (``x - x`` is NaN for
    NaN and inf), several times faster than ``np.isfinite(a).all()`` on a frame or a short sequence."""
    ok = True
    for j in range(a.shape[0]):
        v = a[j]
        ok &= v - v == 0
    return ok


@njit(cache=True, nogil=True)
def column_sums(a):
    """Sums over axis 0 of a (C, T) array, row after row: the result of a column does not depend on T
    (numpy sums a single column pairwise but many columns row by row, which differ in the last bit)."""
    c, t = a.shape
    out = np.zeros(t, dtype=np.float64)
    for i in range(c):
        for j in range(t):
            out[j] += a[i, j]
    return out


@njit(cache=True, nogil=True)
def column_medians(a, valid):
    """Median over axis 0 of a (C, T) array, counting only the entries where ``valid``; NaN if none."""
    c, t = a.shape
    out = np.empty(t, dtype=np.float64)
    buf = np.empty(c, dtype=np.float64)
    for j in range(t):
        k = 0
        for i in range(c):
            if valid[i, j]:
                buf[k] = a[i, j]
                k += 1
        out[j] = np.median(buf[:k]) if k > 0 else np.nan
    return out


def _keeps_torch_threads(kernel: Callable[..., Any]) -> Callable[..., Any]:
    """``kernel`` (a ``parallel=True`` one), leaving torch's thread count as it was.

    Numba's OpenMP threading layer shares the OpenMP runtime with torch, and starting its thread pool sets
    that runtime's thread count to numba's (all cores): torch then runs on every core, whatever
    ``OMP_NUM_THREADS`` or ``torch.set_num_threads`` said. A sweep worker started with one thread trained
    every trial after its first evaluation on two, and two such workers on two cores ran 3x slower. torch is
    only read when something imported it (the exported runtime has none).
    """

    @functools.wraps(kernel)
    def run(*args: Any) -> Any:
        torch = sys.modules.get("torch")
        before = torch.get_num_threads() if torch is not None else None
        try:
            return kernel(*args)
        finally:
            if before is not None and torch.get_num_threads() != before:
                torch.set_num_threads(before)

    return run


dtw_many = _keeps_torch_threads(_dtw_many)
progress_many = _keeps_torch_threads(_progress_many)

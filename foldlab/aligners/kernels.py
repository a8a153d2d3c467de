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
  float64. Offline and online kernels share the very same row functions, so their answers are
  bit-identical, not merely close.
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
of vectorised passes (``window_min``). Ties go to the lowest expert index.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

__all__ = [
    "ASYMMETRIC",
    "STEP_PATTERNS",
    "column_medians",
    "column_sums",
    "SYMMETRIC1",
    "SYMMETRIC2",
    "dtw_many",
    "dtw_online_step",
    "dtw_pair",
    "dtw_row",
    "dtw_select_end",
    "local_cost_matrix",
    "local_cost_row",
    "progress_many",
    "progress_online_step",
    "progress_pair",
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


@njit(cache=True, nogil=True)
def _dtw_backtrack(dirs, i, j, path):
    """Fill ``path`` (K_max, 2) from its end with the cells leading to (i, j); return the first used row."""
    k = path.shape[0] - 1
    path[k, 0] = i
    path[k, 1] = j
    while True:
        code = dirs[i, j]
        if code == DIAG:
            i -= 1
            j -= 1
        elif code == HORIZ:
            j -= 1
        elif code == VERT:
            i -= 1
        elif code == SKIP:
            i -= 1
            j -= 2
        else:
            break
        k -= 1
        path[k, 0] = i
        path[k, 1] = j
    return k


@njit(cache=True, nogil=True)
def dtw_pair(x, yt, start, stop, pattern, window, open_end, path):
    """Canonical DTW of query ``x`` (N, d) against expert ``yt[:, start:stop]``.

    ``path``: (N + M, 2) int64 buffer, filled from its end. Returns ``(cost, first)``: the path is
    ``path[first:]``; ``cost`` is ``inf`` (and the path empty) when no path fits the window.
    """
    n = x.shape[0]
    m = stop - start
    lc = np.empty(m, dtype=yt.dtype)
    prev = np.empty(m, dtype=np.float64)
    cur = np.empty(m, dtype=np.float64)
    dirs = np.empty((n, m), dtype=np.int8)
    for i in range(n):
        local_cost_row(x[i], yt, start, stop, lc)  # fused: each local cost computed once, used at once
        dtw_row(i, lc, prev, cur, dirs[i], pattern, window)
        prev, cur = cur, prev
    jend = dtw_select_end(prev, n, pattern, open_end)
    cost = prev[jend]
    if cost == np.inf:
        return cost, path.shape[0]
    return cost, _dtw_backtrack(dirs, n - 1, jend, path)


@njit(cache=True, parallel=True)
def dtw_many(xs, qoff, yt, eoff, pattern, window, open_end, costs, paths, poff, pfirst):
    """All (query, expert) pairs in parallel; pair ``p = q * E + e``.

    ``xs``: queries concatenated (sum N, d) with offsets ``qoff``; ``yt``: experts transposed and
    concatenated (d, sum M) with offsets ``eoff``. Pair ``p``'s path buffer is ``paths[poff[p]:poff[p+1]]``
    and its path starts at row ``pfirst[p]`` of that buffer.
    """
    nq = qoff.shape[0] - 1
    ne = eoff.shape[0] - 1
    for p in prange(nq * ne):
        q = p // ne
        e = p - q * ne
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
def window_min(prev, s, out, buf_a, buf_b):
    """``out[j] = min(prev[k] for |k - j| <= s, 0 <= k < M)``: the sliding minimum over ``2 s + 1`` cells.

    A sparse table: pad ``prev`` with ``s`` infinities each side, take minima over runs of 2, 4, ...,
    ``P`` cells (``P`` the largest power of two <= ``2 s + 1``), each pass one vectorised loop, and read a
    window as the minimum of two overlapping runs of ``P``. ``log2(2 s + 1) + 2`` passes, none of them
    sequential, which beats the sequential three-comparison algorithms (van Herk / Gil-Werman) for
    the window sizes used here. Scratch ``buf_a, buf_b``: at least ``M + 2 s`` long.
    """
    inf = np.inf
    m = prev.shape[0]
    w = 2 * s + 1
    n = m + 2 * s
    for t in range(s):
        buf_a[t] = inf
        buf_a[s + m + t] = inf
    body = buf_a[s : s + m]
    for j in range(m):
        body[j] = prev[j]
    k = 1
    flip = False
    while 2 * k <= w:
        if flip:
            _pair_min(buf_b, buf_b[k:], buf_a, n - 2 * k + 1)
        else:
            _pair_min(buf_a, buf_a[k:], buf_b, n - 2 * k + 1)
        flip = not flip
        k *= 2
    src = buf_b if flip else buf_a
    _pair_min(src, src[w - k :], out, m)


@njit(cache=True, nogil=True)
def _window_argmin(row, j, s):
    """The lowest index ``k`` with ``|k - j| <= s`` where ``row[k]`` is smallest (for backtracking)."""
    lo = max(0, j - s)
    hi = min(row.shape[0] - 1, j + s)
    best = row[lo]
    arg = lo
    for k in range(lo + 1, hi + 1):
        if row[k] < best:
            best = row[k]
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


@njit(cache=True, nogil=True)
def _progress_next_row(lc, prev, s, cur, wmin, buf_a, buf_b):
    window_min(prev, s, wmin, buf_a, buf_b)
    for j in range(lc.shape[0]):
        cur[j] = lc[j] + wmin[j]


@njit(cache=True, nogil=True)
def progress_pair(x, yt, start, stop, s, open_begin, path_j):
    """The paper's aligner, offline, for query ``x`` (N, d) against expert ``yt[:, start:stop]``.

    Writes the matched expert frame of every query frame into ``path_j`` (N,) and returns the cost
    ``min_j D[N-1, j]`` (the path ends at the lowest such ``j``). Keeps ``D`` (N, M) float64 to backtrack:
    the predecessor of ``(i, j)`` is recomputed as the window's argmin, which is cheaper than carrying
    argmins through the sliding minimum.
    """
    n = x.shape[0]
    m = stop - start
    lc = np.empty(m, dtype=yt.dtype)
    wmin = np.empty(m, dtype=np.float64)
    buf_a = np.empty(m + 2 * s, dtype=np.float64)
    buf_b = np.empty(m + 2 * s, dtype=np.float64)
    D = np.empty((n, m), dtype=np.float64)
    local_cost_row(x[0], yt, start, stop, lc)
    _progress_first_row(lc, D[0], open_begin)
    for i in range(1, n):
        local_cost_row(x[i], yt, start, stop, lc)
        _progress_next_row(lc, D[i - 1], s, D[i], wmin, buf_a, buf_b)
    j = _argmin(D[n - 1])
    cost = D[n - 1, j]
    path_j[n - 1] = j
    for i in range(n - 1, 0, -1):
        j = _window_argmin(D[i - 1], j, s)
        path_j[i - 1] = j
    return cost


@njit(cache=True, parallel=True)
def progress_many(xs, qoff, yt, eoff, s, open_begin, costs, path_j):
    """All (query, expert) pairs of the paper's aligner in parallel; pair ``p = q * E + e``.

    ``path_j``: (E * sum N,) int64; pair ``p``'s matched indices are ``path_j[E * qoff[q] + e * N_q:][:N_q]``.
    """
    nq = qoff.shape[0] - 1
    ne = eoff.shape[0] - 1
    for p in prange(nq * ne):
        q = p // ne
        e = p - q * ne
        nqf = qoff[q + 1] - qoff[q]
        base = ne * qoff[q] + e * nqf
        costs[p] = progress_pair(
            xs[qoff[q] : qoff[q + 1]], yt, eoff[e], eoff[e + 1], s, open_begin, path_j[base : base + nqf]
        )


@njit(cache=True, nogil=True)
def progress_online_step(x, yt, eoff, s, state, first, open_begin, lc, wmin, buf_a, buf_b, out_idx, out_cost):
    """One query frame ``x`` (d,) against every expert: one compiled call per frame for all experts.

    ``state`` (sum M,) float64 holds every expert's last row ``D[i-1, :]`` and is updated in place;
    ``first`` says that ``x`` is query frame 0. Scratch: ``lc`` (sum M,) in the experts' dtype, ``wmin``
    (max M,), ``buf_a, buf_b`` (max M + 2 s,). Writes each expert's best-matching frame now and the
    accumulated cost of that fit.
    """
    total = yt.shape[1]
    local_cost_row(x, yt, 0, total, lc)  # all experts in one pass over the concatenated storage
    for e in range(eoff.shape[0] - 1):
        a = eoff[e]
        b = eoff[e + 1]
        row = state[a:b]
        lce = lc[a:b]
        if first:
            _progress_first_row(lce, row, open_begin)
        else:
            _progress_next_row(lce, row, s, row, wmin[: b - a], buf_a, buf_b)
        j = _argmin(row)
        out_idx[e] = j
        out_cost[e] = row[j]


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

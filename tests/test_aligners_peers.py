"""Canonical and open-end DTW equal dtw-python's (the ``bench`` extra) on hundreds of random cases.

dtw-python conventions matched here (and documented in ``foldlab.aligners.dtw``): Euclidean local
cost summed plainly (``dist_method="euclidean"``), symmetric2 counting the first cell once, the open
end chosen by normalised distance. dtw-python refuses an open end for symmetric1 (it has no
normalisation); there foldlab takes the raw minimum of the last row, checked against dtw-python's own
accumulated-cost matrix.
"""

from __future__ import annotations

import numpy as np
import pytest

from foldlab.aligners import DTW

dtw_python = pytest.importorskip("dtw")

PATTERNS = ["symmetric1", "symmetric2", "asymmetric"]
CASES = 120  # per (pattern, open end): 720 random cases in all, plus the windowed ones


def _case(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    d = int(rng.integers(1, 9))
    n = int(rng.integers(2, 40))
    m = int(rng.integers(2, 40))
    while m == n:  # unequal lengths, always
        m = int(rng.integers(2, 40))
    return rng.normal(size=(n, d)) * rng.uniform(0.1, 10), rng.normal(size=(m, d))


def _feasible(pattern: str, n: int, m: int, open_end: bool) -> bool:
    # asymmetric moves the expert index by at most 2 per query frame
    return pattern != "asymmetric" or open_end or m - 1 <= 2 * (n - 1)


@pytest.mark.parametrize("open_end", [False, True], ids=["closed", "open_end"])
@pytest.mark.parametrize("pattern", PATTERNS)
def test_costs_and_paths_equal_dtw_python(pattern, open_end):
    rng = np.random.default_rng(10 * PATTERNS.index(pattern) + int(open_end))  # deterministic per case
    ours = DTW(step_pattern=pattern, open_end=open_end)
    checked = 0
    while checked < CASES:
        x, y = _case(rng)
        if not _feasible(pattern, len(x), len(y), open_end):
            continue
        got = ours.align(x, y)
        if pattern == "symmetric1" and open_end:
            ref = dtw_python.dtw(x, y, dist_method="euclidean", step_pattern=pattern, keep_internals=True)
            last = ref.costMatrix[-1]
            assert got.cost == pytest.approx(np.nanmin(last), rel=1e-9, abs=0)
            assert got.end == int(np.nanargmin(last))
        else:
            ref = dtw_python.dtw(x, y, dist_method="euclidean", step_pattern=pattern, open_end=open_end)
            assert got.cost == pytest.approx(ref.distance, rel=1e-9, abs=0)
            np.testing.assert_array_equal(got.path[:, 0], ref.index1)
            np.testing.assert_array_equal(got.path[:, 1], ref.index2)
        checked += 1


@pytest.mark.parametrize("pattern", ["symmetric1", "symmetric2", "asymmetric"])
def test_sakoe_chiba_window_equals_dtw_python(pattern):
    rng = np.random.default_rng(7)
    checked = 0
    while checked < 60:
        x, y = _case(rng)
        window = int(rng.integers(abs(len(x) - len(y)), 40))
        open_end = bool(rng.integers(2)) and pattern != "symmetric1"
        if not _feasible(pattern, len(x), len(y), open_end):
            continue
        got = DTW(step_pattern=pattern, open_end=open_end, window=window).align(x, y)
        ref = dtw_python.dtw(
            x,
            y,
            dist_method="euclidean",
            step_pattern=pattern,
            open_end=open_end,
            window_type="sakoechiba",
            window_args={"window_size": window},
        )
        assert got.cost == pytest.approx(ref.distance, rel=1e-9, abs=0)
        np.testing.assert_array_equal(got.path[:, 1], ref.index2)
        checked += 1


@pytest.mark.parametrize("pattern", ["symmetric1", "symmetric2"])
def test_long_sequences_equal_dtw_python(pattern):
    # Several blocks of the anti-diagonal sweep each way (up to 104 query x 300 expert frames per block),
    # with direct (d = 3) and BLAS (d = 12) local costs.
    rng = np.random.default_rng(11)
    for n, m, d in ((300, 1100, 3), (257, 530, 12)):
        x, y = rng.normal(size=(n, d)), rng.normal(size=(m, d))
        got = DTW(step_pattern=pattern).align(x, y)
        ref = dtw_python.dtw(x, y, dist_method="euclidean", step_pattern=pattern)
        assert got.cost == pytest.approx(ref.distance, rel=1e-9, abs=0)
        np.testing.assert_array_equal(got.path[:, 0], ref.index1)
        np.testing.assert_array_equal(got.path[:, 1], ref.index2)


def test_batch_equals_dtw_python():
    rng = np.random.default_rng(3)
    queries = [rng.normal(size=(n, 4)) for n in (15, 33)]
    experts = [rng.normal(size=(m, 4)) for m in (20, 28, 17)]
    many = DTW(step_pattern="symmetric2", open_end=True).align_many(queries, experts)
    for q, row in zip(queries, many, strict=True):
        for e, a in zip(experts, row, strict=True):
            ref = dtw_python.dtw(q, e, dist_method="euclidean", step_pattern="symmetric2", open_end=True)
            assert a.cost == pytest.approx(ref.distance, rel=1e-9, abs=0)

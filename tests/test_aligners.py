"""foldlab's aligners: the paper's aligner against brute force, online == offline, batch == single, errors."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from foldlab.aligners import DTW, Aligner, Alignment, GuidedDTW, OpenEndDTW, ProgressDTW
from foldlab.aligners import kernels as K
from foldlab.aligners.base import PrefixOnlineAligner
from foldlab.registry import ALIGNERS

PATTERNS = ["symmetric1", "symmetric2", "asymmetric"]


def _local(x: np.ndarray, y: np.ndarray) -> list[list[float]]:
    return [[math.dist(a, b) for b in y] for a in x]


def _penalty(d: int, free: int | None, lam: float) -> float:
    return 0.0 if free is None or d <= free else lam * (d - free)


def progress_reference(
    x: np.ndarray, y: np.ndarray, s: int, open_begin: bool, free: int | None = None, lam: float = 0.0,
    prior=None,
) -> tuple[float, list[int]]:
    """The paper's aligner as a plain-Python dynamic programme (the spec, written the slow way); steps
    beyond ``free`` cost ``lam`` per expert frame; ``prior(i, j)``, if given, is added to each local cost."""
    c = _local(x, y)
    if prior is not None:
        c = [[v + prior(i, j) for j, v in enumerate(row)] for i, row in enumerate(c)]
    n, m = len(x), len(y)
    D = [[math.inf] * m for _ in range(n)]
    B = [[-1] * m for _ in range(n)]
    for j in range(m):
        D[0][j] = c[0][j] if (open_begin or j == 0) else math.inf
    for i in range(1, n):
        for j in range(m):
            best, arg = math.inf, -1
            for k in range(max(0, j - s), min(m, j + s + 1)):
                v = D[i - 1][k] + _penalty(abs(k - j), free, lam)
                if v < best:
                    best, arg = v, k
            D[i][j] = c[i][j] + best
            B[i][j] = arg
    end = min(range(m), key=lambda j: (D[n - 1][j], j))
    path = [end]
    for i in range(n - 1, 0, -1):
        path.append(B[i][path[-1]])
    return D[n - 1][end], path[::-1]


def progress_exhaustive(
    x: np.ndarray, y: np.ndarray, s: int, open_begin: bool, free: int | None = None, lam: float = 0.0
) -> float:
    """The minimum over every admissible index sequence, enumerated (tiny cases only)."""
    c = _local(x, y)
    n, m = len(x), len(y)
    best = math.inf
    for seq in itertools.product(range(m), repeat=n):
        if not open_begin and seq[0] != 0:
            continue
        if any(abs(a - b) > s for a, b in zip(seq, seq[1:], strict=False)):
            continue
        steps = sum(_penalty(abs(a - b), free, lam) for a, b in zip(seq, seq[1:], strict=False))
        best = min(best, sum(c[i][j] for i, j in enumerate(seq)) + steps)
    return best


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(1234)


# -- the paper's aligner -------------------------------------------------------------------------
@pytest.mark.parametrize("open_begin", [False, True])
def test_progress_dtw_equals_exhaustive_enumeration(rng, open_begin):
    for _ in range(25):
        n, m, d = rng.integers(1, 5), rng.integers(2, 6), rng.integers(1, 4)
        s = int(rng.integers(0, 3))
        x, y = rng.normal(size=(n, d)), rng.normal(size=(m, d))
        got = ProgressDTW(max_step=s, open_begin=open_begin, dtype="float64").align(x, y)
        assert got.cost == pytest.approx(progress_exhaustive(x, y, s, open_begin), rel=1e-12)


@pytest.mark.parametrize("open_begin", [False, True])
def test_progress_dtw_equals_python_reference(rng, open_begin):
    for _ in range(40):
        n, m, d = rng.integers(1, 30), rng.integers(2, 30), rng.integers(1, 6)
        s = int(rng.integers(0, 12))
        x, y = rng.normal(size=(n, d)), rng.normal(size=(m, d))
        got = ProgressDTW(max_step=s, open_begin=open_begin, dtype="float64").align(x, y)
        cost, path = progress_reference(x, y, s, open_begin)
        assert got.cost == pytest.approx(cost, rel=1e-12)
        assert got.path[:, 1].tolist() == path
        assert got.path[:, 0].tolist() == list(range(n))


@pytest.mark.parametrize("open_begin", [False, True])
def test_penalised_steps_equal_exhaustive_enumeration(rng, open_begin):
    for _ in range(25):
        n, m, d = rng.integers(1, 5), rng.integers(2, 7), rng.integers(1, 4)
        s = int(rng.integers(1, 4))
        free, lam = int(rng.integers(0, s)), float(rng.uniform(0.05, 1.0))
        x, y = rng.normal(size=(n, d)), rng.normal(size=(m, d))
        aligner = ProgressDTW(
            max_step=s, free_step=free, step_penalty=lam, open_begin=open_begin, dtype="float64"
        )
        want = progress_exhaustive(x, y, s, open_begin, free, lam)
        assert aligner.align(x, y).cost == pytest.approx(want, rel=1e-12)


@pytest.mark.parametrize("open_begin", [False, True])
@pytest.mark.parametrize("d", [2, 8])  # direct local costs, and BLAS tiles
def test_penalised_steps_equal_python_reference(rng, open_begin, d):
    for _ in range(30):
        n, m = rng.integers(1, 30), rng.integers(2, 30)
        s = int(rng.integers(1, 9))
        free, lam = int(rng.integers(0, s)), float(rng.choice([0.01, 0.2, 1.5]))
        x, y = rng.normal(size=(n, d)), rng.normal(size=(m, d))
        aligner = ProgressDTW(
            max_step=s, free_step=free, step_penalty=lam, open_begin=open_begin, dtype="float64"
        )
        got = aligner.align(x, y)
        cost, path = progress_reference(x, y, s, open_begin, free, lam)
        assert got.cost == pytest.approx(cost, rel=1e-12)
        assert got.path[:, 1].tolist() == path


def test_free_step_defaults_to_the_papers_hard_bound(rng):
    x, y = rng.normal(size=(40, 8)), rng.normal(size=(50, 8))
    paper = ProgressDTW(max_step=5).align(x, y)
    for same in (
        ProgressDTW(max_step=5, free_step=5, step_penalty=0.3),
        ProgressDTW(max_step=5, free_step=2),
    ):
        a = same.align(x, y)  # every step up to 5 free: the same aligner, bit for bit
        assert a.cost == paper.cost
        np.testing.assert_array_equal(a.path, paper.path)


def test_progress_dtw_path_is_admissible_and_sums_to_cost(rng):
    x, y = rng.normal(size=(50, 8)), rng.normal(size=(40, 8))
    for s in (0, 1, 3, 10):
        a = ProgressDTW(max_step=s, dtype="float64").align(x, y)
        j = a.path[:, 1]
        assert j[0] == 0 and np.all(np.abs(np.diff(j)) <= s) and j.min() >= 0 and j.max() < 40
        assert a.cost == pytest.approx(np.linalg.norm(x - y[j], axis=1).sum(), rel=1e-12)


def test_progress_dtw_follows_a_demo_that_goes_back():
    # Expert: a ramp in 1-D. Query: up to the middle, then back down, then up again.
    expert = np.linspace(0, 1, 41)[:, None]
    query = np.concatenate(
        [np.linspace(0, 0.5, 21), np.linspace(0.5, 0.25, 11)[1:], np.linspace(0.25, 1, 31)[1:]]
    )[:, None]
    j = ProgressDTW(max_step=3).align(query, expert).path[:, 1]
    np.testing.assert_array_equal(j, np.rint(query[:, 0] * 40).astype(int))  # exact match frame by frame
    assert np.any(np.diff(j) < 0)  # canonical DTW could not go back


@pytest.mark.parametrize("speed", [1, 2, 3])
def test_progress_dtw_bounded_step_limits_how_fast_a_demo_can_be_followed(speed):
    # The README's fast-demo table: a demo `speed` times faster than the expert (every speed-th expert frame)
    # is followed exactly while max_step >= speed, and falls behind for good below that.
    expert = np.linspace(0, 1, 61)[:, None]
    query = expert[::speed]
    truth = np.arange(0, 61, speed)
    for max_step in (1, 2, 3):
        j = ProgressDTW(max_step=max_step).align(query, expert).path[:, 1]
        if max_step >= speed:
            np.testing.assert_array_equal(j, truth)
        else:
            np.testing.assert_array_equal(j, np.arange(len(query)) * max_step)  # at its fastest pace, behind
            assert j[-1] < truth[-1]  # the demo ends, its progress does not


@pytest.mark.parametrize("speed", [1, 2, 3, 5])
def test_penalised_steps_follow_a_fast_demo_that_a_small_free_step_cannot(speed):
    # free_step 2 alone falls behind a demo 3x faster than the expert (the test above); with steps up to 6
    # at a price it follows it exactly, and a one-frame jump towards a look-alike frame is not worth it.
    expert = np.linspace(0, 1, 61)[:, None]
    query = expert[::speed]
    j = ProgressDTW(max_step=6, free_step=2, step_penalty=0.005).align(query, expert).path[:, 1]
    np.testing.assert_array_equal(j, np.arange(0, 61, speed))


def test_penalty_keeps_the_match_from_jumping_to_a_single_look_alike_frame():
    # A steady demo with one frame that looks like the expert's end: free steps up to 10 jump there and
    # back; free steps of 2 with a price beyond them stay on course (the README's tiny_shirt finding).
    expert = np.linspace(0, 1, 41)[:, None]
    query = np.linspace(0, 1, 41)[:, None].copy()
    query[10] = 1.0
    jumpy = ProgressDTW(max_step=10).align(query, expert).path[:, 1]
    steady = ProgressDTW(max_step=10, free_step=2, step_penalty=0.05).align(query, expert).path[:, 1]
    assert jumpy[10] > 15
    assert abs(int(steady[10]) - 10) <= 2 and np.all(np.abs(np.diff(steady)) <= 2)


def test_progress_dtw_float32_close_to_float64(rng):
    x, y = rng.normal(size=(60, 32)), rng.normal(size=(70, 32))
    a32 = ProgressDTW(dtype="float32").align(x, y)
    a64 = ProgressDTW(dtype="float64").align(x, y)
    assert a32.cost == pytest.approx(a64.cost, rel=1e-5)


@pytest.mark.parametrize("dtype", ["float32", "float64"])
@pytest.mark.parametrize("open_begin", [False, True])
@pytest.mark.parametrize("free, lam", [(None, 0.0), (1, 0.3), (0, 0.05)])
def test_progress_online_equals_offline_bit_for_bit(rng, dtype, open_begin, free, lam):
    experts = [rng.normal(size=(m, 6)) for m in (25, 40, 2, 31)]
    query = rng.normal(size=(30, 6))
    aligner = ProgressDTW(max_step=4, free_step=free, step_penalty=lam, open_begin=open_begin, dtype=dtype)
    online = aligner.online(experts)
    for t in range(len(query)):
        idx, cost = online.step(query[t])
        offline = [aligner.align(query[: t + 1], e) for e in experts]
        assert idx.tolist() == [a.end for a in offline]
        assert cost.tolist() == [a.cost for a in offline]  # the same kernels: identical, not just close
    assert online.t == len(query)
    online.reset()
    idx, _ = online.step(query[0])
    assert online.t == 1 and (open_begin or idx.tolist() == [0, 0, 0, 0])


def assert_align_many_equals_align(aligner, queries, experts):
    """The batch API gives, pair by pair, exactly the cost and path of ``align``."""
    many = aligner.align_many(queries, experts)
    for q, row in zip(queries, many, strict=True):
        for e, a in zip(experts, row, strict=True):
            b = aligner.align(q, e)
            assert a.cost == b.cost
            np.testing.assert_array_equal(a.path, b.path)


def test_progress_align_many_equals_align(rng):
    queries = [rng.normal(size=(n, 5)) for n in (12, 30, 1)]
    experts = [rng.normal(size=(m, 5)) for m in (20, 9)]
    assert_align_many_equals_align(ProgressDTW(max_step=2), queries, experts)
    assert_align_many_equals_align(ProgressDTW(max_step=6, free_step=2, step_penalty=0.4), queries, experts)


def test_window_min_equals_naive(rng):
    for s in (0, 1, 2, 3, 7, 10, 50):
        for m in (1, 2, 5, 33):
            prev = rng.normal(size=m)
            prev[rng.random(m) < 0.3] = np.inf
            out = np.empty(m)
            K.window_min(prev, s, out, np.empty(m + 2 * s), np.empty(m + 2 * s))
            np.testing.assert_array_equal(out, [prev[max(0, j - s) : j + s + 1].min() for j in range(m)])


# -- canonical DTW (the peer comparison is in test_aligners_peers.py) ------------------------------
@pytest.mark.parametrize("pattern", PATTERNS)
@pytest.mark.parametrize("window", [None, 6])
def test_dtw_online_equals_offline_open_end(rng, pattern, window):
    experts = [rng.normal(size=(m, 4)) for m in (15, 22)]
    query = rng.normal(size=(18, 4))
    closed = DTW(step_pattern=pattern, window=window)  # streams as its open-end twin
    twin = OpenEndDTW(step_pattern=pattern, window=window)
    online = closed.online(experts)
    for t in range(len(query)):
        idx, cost = online.step(query[t])
        for e, expert in enumerate(experts):
            try:
                a = twin.align(query[: t + 1], expert)
            except ValueError:  # the band leaves this prefix no admissible end
                assert cost[e] == np.inf
                continue
            assert (idx[e], cost[e]) == (a.end, a.cost)


@pytest.mark.parametrize("pattern", PATTERNS)
def test_dtw_path_is_admissible_and_weighs_to_cost(rng, pattern):
    x, y = rng.normal(size=(23, 3)), rng.normal(size=(31, 3))
    a = DTW(step_pattern=pattern).align(x, y)
    p = a.path
    assert p[0].tolist() == [0, 0] and p[-1].tolist() == [22, 30]
    steps = np.diff(p, axis=0)
    allowed = {(1, 0), (1, 1), (1, 2)} if pattern == "asymmetric" else {(0, 1), (1, 0), (1, 1)}
    assert {tuple(s) for s in steps} <= allowed
    lc = np.linalg.norm(x[p[:, 0]] - y[p[:, 1]], axis=1)
    weights = np.ones(len(p))
    if pattern == "symmetric2":
        weights[1:][(steps == 1).all(axis=1)] = 2.0
    assert a.cost == pytest.approx((weights * lc).sum(), rel=1e-12)


@pytest.mark.parametrize("pattern", PATTERNS)
def test_dtw_align_many_equals_align(rng, pattern):
    queries = [rng.normal(size=(n, 3)) for n in (7, 19)]
    experts = [rng.normal(size=(m, 3)) for m in (11, 13, 4)]
    for aligner in (DTW(step_pattern=pattern), DTW(step_pattern=pattern, open_end=True, window=15)):
        assert_align_many_equals_align(aligner, queries, experts)


@pytest.mark.parametrize("pattern", ["symmetric1", "symmetric2"])
@pytest.mark.parametrize("open_end", [False, True])
def test_dtw_anti_diagonal_blocks_equal_the_row_by_row_recursion(rng, pattern, open_end):
    # Without a window, symmetric patterns sweep blocks of up to 104 x 300 cells by anti-diagonals; a
    # window wide enough to constrain nothing takes the row-by-row kernel. Sizes that cut the matrix
    # into several blocks each way, and the edge cases of one row or one column. Direct distances
    # (d < 4): the same local costs on both sides, so the same bits.
    for n, m in ((300, 1100), (129, 513), (1, 700), (700, 1), (2, 2), (140, 9)):
        x, y = rng.normal(size=(n, 3)), rng.normal(size=(m, 3))
        wave = DTW(step_pattern=pattern, open_end=open_end).align(x, y)
        rows = DTW(step_pattern=pattern, open_end=open_end, window=max(n, m)).align(x, y)
        assert wave.cost == rows.cost
        np.testing.assert_array_equal(wave.path, rows.path)
    x, y = rng.normal(size=(260, 16)), rng.normal(size=(600, 16))  # BLAS local costs, several blocks
    wave = DTW(step_pattern=pattern, open_end=open_end).align(x, y)
    rows = DTW(step_pattern=pattern, open_end=open_end, window=600).align(x, y)
    assert wave.cost == pytest.approx(rows.cost, rel=1e-12)
    assert wave.end == rows.end


def test_dtw_of_identical_sequences_is_zero_on_the_diagonal(rng):
    x = rng.normal(size=(20, 5))
    a = DTW().align(x, x)
    assert a.cost == 0.0
    np.testing.assert_array_equal(a.path, np.stack([np.arange(20)] * 2, axis=1))


# -- the generic defaults a plugin inherits --------------------------------------------------------
class _OnlyAlign(Aligner):
    """An aligner that implements align() only (as a minimal plugin would)."""

    def __init__(self) -> None:
        self.inner = ProgressDTW(max_step=3, dtype="float64")

    def align(self, query: np.ndarray, expert: np.ndarray) -> Alignment:
        return self.inner.align(query, expert)


def test_generic_online_and_batch_defaults_match_the_builtin(rng):
    experts = [rng.normal(size=(m, 4)) for m in (12, 17)]
    query = rng.normal(size=(10, 4))
    plugin = _OnlyAlign()
    online = plugin.online(experts)
    assert isinstance(online, PrefixOnlineAligner)
    builtin = plugin.inner.online(experts)
    for t in range(len(query)):
        a, b = online.step(query[t]), builtin.step(query[t])
        np.testing.assert_array_equal(a[0], b[0])
        np.testing.assert_array_equal(a[1], b[1])
    many = plugin.align_many([query], experts)
    assert [a.cost for a in many[0]] == [plugin.inner.align(query, e).cost for e in experts]


# -- registry and errors -------------------------------------------------------------------------
def test_registry_builds_the_documented_faces():
    a = ALIGNERS.build("dtw", step_pattern="symmetric2", open_end=False, window=None)
    assert isinstance(a, DTW) and a.window is None and not a.open_end
    assert ALIGNERS.build("progress_dtw", max_step=10).max_step == 10
    assert ALIGNERS.build({"name": "open_end_dtw", "window": 5}).open_end
    assert {"dtw", "open_end_dtw", "progress_dtw"} <= set(ALIGNERS.list())


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda x, y: ProgressDTW().align(x[:0], y), "query: an empty sequence"),
        (lambda x, y: ProgressDTW().align(x, y[:, :2]), "expert: embedding dimension 2"),
        (lambda x, y: DTW().align(np.where(x > 1, np.nan, x), y), "query: non-finite value nan"),
        (lambda x, y: DTW().align(x[0], y), "query: expected a 2-D array"),
        (
            lambda x, y: DTW(window=2).align(x, y[:5]),
            r"N=10 and expert length M=5 .* \(needs window >= \|N - M\|\)",
        ),
        (lambda x, y: DTW(step_pattern="asymmetric").align(x[:3], y), r"needs M - 1 <= 2 \(N - 1\)"),
        (lambda x, y: DTW().align_many([x], [y, y[:, :1]]), r"experts\[1\]: embedding dimension 1"),
        (lambda x, y: ProgressDTW().online([y]).step(x[0, :2]), r"frame 0: expected shape \(3,\)"),
        (lambda x, y: ProgressDTW().online([y]).step(np.full(3, np.inf)), "frame 0: non-finite"),
    ],
)
def test_bad_input_is_named(rng, call, message):
    x, y = rng.normal(size=(10, 3)) * 2, rng.normal(size=(12, 3))
    with pytest.raises(ValueError, match=message):
        call(x, y)


@pytest.mark.parametrize(
    ("build", "message"),
    [
        (lambda: DTW(step_pattern="rabiner"), "step_pattern: 'rabiner' is not supported"),
        (lambda: DTW(window=-1), "window: expected None or an integer >= 0"),
        (lambda: ProgressDTW(max_step=-2), "max_step: expected an integer >= 0"),
        (
            lambda: ProgressDTW(max_step=3, free_step=4),
            r"free_step: expected an integer from 0 to max_step \(3\)",
        ),
        (lambda: ProgressDTW(free_step=1.5), "free_step: expected an integer"),
        (lambda: ProgressDTW(free_step="two"), r"free_step: .* got 'two'"),
        (lambda: ProgressDTW(step_penalty=-0.1), "step_penalty: expected a finite number >= 0"),
        (lambda: ProgressDTW(step_penalty="high"), r"step_penalty: .* got 'high'"),
        (lambda: ProgressDTW(step_penalty=float("inf")), "step_penalty: expected a finite number"),
        (lambda: ProgressDTW(dtype="float16"), "dtype: 'float16' is not supported"),
    ],
)
def test_bad_options_are_named(build, message):
    with pytest.raises(ValueError, match=message):
        build()


def test_alignment_expert_index_averages_runs():
    a = Alignment(1.0, np.array([[0, 0], [0, 1], [0, 2], [1, 3], [2, 3]], dtype=np.int64))
    np.testing.assert_array_equal(a.expert_index(), [1.0, 3.0, 3.0])
    assert a.end == 3
    with pytest.raises(ValueError, match="unmatched"):
        a.expert_index(4)


@pytest.mark.parametrize(
    "aligner",
    [ProgressDTW(max_step=3), DTW(step_pattern="symmetric2"), DTW(step_pattern="asymmetric", open_end=True)],
    ids=["progress_dtw", "dtw", "asymmetric_open_end"],
)
def test_align_grouped_equals_align_group_by_group(rng, aligner):
    # e.g. three cameras: each camera's demo against that camera's view of the experts, in one batch
    queries = [rng.normal(size=(n, 5)) for n in (14, 9, 20)]
    groups = [[rng.normal(size=(m, 5)) for m in ms] for ms in ((11, 6), (13,), (8, 16, 10))]
    got = aligner.align_grouped(queries, groups)
    assert [len(row) for row in got] == [2, 1, 3]
    for q, group, row in zip(queries, groups, got, strict=True):
        for e, a in zip(group, row, strict=True):
            b = aligner.align(q, e)
            assert a.cost == b.cost
            np.testing.assert_array_equal(a.path, b.path)
    generic = _OnlyAlign().align_grouped(queries, groups)  # the default, group by group
    assert [[a.cost for a in row] for row in generic] == [
        [_OnlyAlign().align(q, e).cost for e in g] for q, g in zip(queries, groups, strict=True)
    ]


def test_align_grouped_needs_one_group_per_query(rng):
    x = rng.normal(size=(5, 3))
    with pytest.raises(ValueError, match=r"expert_groups: 1 group\(s\) for 2 queries"):
        ProgressDTW().align_grouped([x, x], [[x]])
    with pytest.raises(ValueError, match=r"expert_groups\[1\]: an empty list"):
        DTW().align_grouped([x, x], [[x], []])


def test_blas_local_costs_equal_direct_ones_where_it_matters(rng):
    # The GEMM form |x|^2 + |y|^2 - 2 x.y, with the cancelling cells (near-identical frames) direct.
    x = rng.normal(size=(37, 16)) * 3 + 5  # far from the origin: the GEMM form cancels the most
    y = np.concatenate([x[::2] + 1e-9, rng.normal(size=(20, 16)) * 3 + 5])
    yt = np.ascontiguousarray(y.T)
    direct = np.empty((37, len(y)))
    K.local_cost_matrix(x, yt, direct)
    got = np.empty((37, len(y)))
    K.blas_cost_rows(x, K.squared_norms(x), yt, K.squared_norms_t(yt), 0, 37, K.CANCEL64, got)
    np.testing.assert_allclose(got, direct, rtol=1e-13, atol=0)
    near = direct < 1e-6
    assert near.sum() == 19 and np.array_equal(got[near], direct[near])  # bit for bit where tiny
    # The same against the expert in column blocks (what long experts get), 7 + 7 + 7 + 5 frames
    blocks = K.pack_column_blocks(yt, 13, 39, 7)
    part = np.empty((37, 26))
    xsq, ysq = K.squared_norms(x), K.squared_norms_t(np.ascontiguousarray(yt[:, 13:39]))
    K.blas_cost_rows_blocked(x, xsq, blocks, 7, ysq, 0, 37, K.CANCEL64, np.empty(37 * 7), part)
    np.testing.assert_allclose(part, direct[:, 13:39], rtol=1e-13, atol=0)
    near = direct[:, 13:39] < 1e-6
    assert near.sum() == 6 and np.array_equal(part[near], direct[:, 13:39][near])


def test_blas_tiling_bounds_each_product():
    for n, m, d in ((300, 300, 32), (3000, 3000, 32), (5, 100_000, 8), (300, 300, 2000), (1, 1, 4)):
        rows, cols = K.blas_tiling(n, m, d, 8)
        assert rows % 4 == 0 and 4 <= rows <= max(4, n + 3) and 1 <= cols <= m
        assert rows * cols * d <= K._BLAS_WORK or cols == 1
    assert K.blas_tiling(300, 300, 3, 8)[0] == 0  # direct distances below d = 4
    for n, m, d in ((300, 300, 32), (3000, 3000, 32), (300, 300, 2000), (1, 1, 4), (300, 300, 3)):
        rows, cols, blas = K.wave_tiling(n, m, d)
        assert 1 <= rows <= n and 1 <= cols <= m and blas == (d >= 4)
        assert not blas or 4 * cols * d <= K._BLAS_WORK


# -- guided_dtw ----------------------------------------------------------------------------------------


@pytest.mark.parametrize("d", [2, 8])  # direct local costs, and BLAS tiles
def test_guided_dtw_equals_the_reference_of_its_two_passes(rng, d):
    """The guide pass is the paper's aligner on the guide halves; the main pass the same recursion on the main
    halves with ``weight`` per expert frame beyond ``band`` of the guide's match; the cost is the main path's
    local costs and steps, without the prior."""
    for _ in range(25):
        n, m = int(rng.integers(1, 30)), int(rng.integers(2, 30))
        s = int(rng.integers(1, 7))
        free, lam = int(rng.integers(0, s + 1)), float(rng.choice([0.0, 0.2, 1.5]))
        band, weight = int(rng.integers(0, 5)), float(rng.choice([0.05, 0.5, 3.0]))
        x, y = rng.normal(size=(n, 2 * d)), rng.normal(size=(m, 2 * d))
        aligner = GuidedDTW(max_step=s, free_step=free, step_penalty=lam, band=band, weight=weight,
                            dtype="float64")
        _, guide = progress_reference(x[:, d:], y[:, d:], s, False, free, lam)
        assert aligner.guide_path(x, y).tolist() == guide
        def prior(i, j, g=guide, b=band, w=weight):
            return w * max(0, abs(j - g[i]) - b)

        _, path = progress_reference(x[:, :d], y[:, :d], s, False, free, lam, prior=prior)
        got = aligner.align(x, y)
        assert got.path[:, 1].tolist() == path
        c = _local(x[:, :d], y[:, :d])
        steps = sum(_penalty(abs(a - b), free, lam) for a, b in zip(path, path[1:], strict=False))
        assert got.cost == pytest.approx(sum(c[i][j] for i, j in enumerate(path)) + steps, rel=1e-9)


def test_guided_dtw_without_weight_is_the_papers_aligner_on_the_main_half(rng):
    for n, m, d in ((40, 25, 4), (300, 120, 32)):  # the second one runs on BLAS tiles
        x, y = rng.normal(size=(n, 2 * d)), rng.normal(size=(m, 2 * d))
        got = GuidedDTW(max_step=6, free_step=2, step_penalty=0.4, weight=0.0).align(x, y)
        want = ProgressDTW(max_step=6, free_step=2, step_penalty=0.4).align(x[:, :d], y[:, :d])
        assert got.cost == want.cost and np.array_equal(got.path, want.path)


def test_guided_dtw_keeps_the_match_near_the_guide_where_the_main_half_is_fooled(rng):
    """The main half sees a look-alike of the expert's end early in the demo (arms that mimic a fold); the
    guide half sees the task stay at its start. The paper's aligner on the main half jumps to the end; the
    guided one stays within the band of the guide's match, and a heavy weight holds it there."""
    m, d = 40, 4
    ramp = np.linspace(0, 1, m)[:, None] * np.ones(d)
    y = np.concatenate([ramp, ramp], 1)  # expert: main and guide both move with the task
    n = 30
    x = np.zeros((n, 2 * d))
    x[:, :d] = np.linspace(0, 1, n)[:, None]  # main half: "progress" all the way (the arms)
    x[:, d:] = 0.0  # guide half: the cloth never moved
    plain = ProgressDTW(max_step=6, free_step=2, step_penalty=0.4).align(x[:, :d], y[:, :d])
    assert plain.path[-1, 1] > 0.8 * (m - 1)
    for band in (0, 3):
        got = GuidedDTW(max_step=6, free_step=2, step_penalty=0.4, band=band, weight=100.0).align(x, y)
        guide = GuidedDTW(max_step=6, free_step=2, step_penalty=0.4).guide_path(x, y)
        assert np.abs(got.path[:, 1] - guide).max() <= band
        assert got.path[-1, 1] <= band


@pytest.mark.parametrize("d", [2, 8])
def test_guided_dtw_streams_as_the_offline_alignment_of_each_prefix_bit_for_bit(rng, d):
    """``GuidedDTWOnline`` redoes only the rows whose guide match moved, yet after frames ``x[0..t]`` it
    reports exactly ``align(x[:t + 1], e)``'s end and cost for every expert: random steps, bands, weights
    (0 included), both dtypes and beginnings, streams longer than its first allocation, and a reset."""
    for _ in range(40):
        s = int(rng.integers(1, 7))
        aligner = GuidedDTW(
            max_step=s, free_step=int(rng.integers(0, s + 1)),
            step_penalty=float(rng.choice([0.0, 0.2, 1.5])), band=int(rng.integers(0, 5)),
            weight=float(rng.choice([0.0, 0.05, 0.5, 3.0])),
            open_begin=bool(rng.integers(2)), dtype=str(rng.choice(["float32", "float64"])),
        )
        walk = lambda n: 0.3 * np.cumsum(rng.normal(size=(n, 2 * d)), 0)  # noqa: E731 (paths that move)
        experts = [walk(int(m)) for m in rng.integers(2, 30, size=3)]
        x = walk(int(rng.integers(1, 80)))
        stream = aligner.online(experts)
        for t in range(len(x)):
            index, cost = stream.step(x[t])
            want = [aligner.align(x[: t + 1], e) for e in experts]
            assert index.tolist() == [int(a.path[-1, 1]) for a in want]
            assert cost.tolist() == [a.cost for a in want]  # identical, not just close
        stream.reset()
        index, cost = stream.step(x[0])
        assert stream.t == 1 and cost.tolist() == [aligner.align(x[:1], e).cost for e in experts]


def test_guided_dtw_streaming_names_a_bad_frame(rng):
    stream = GuidedDTW().online([rng.normal(size=(5, 4))])
    with pytest.raises(ValueError, match=r"frame 0: expected shape \(4,\)"):
        stream.step(np.zeros(3))
    with pytest.raises(ValueError, match="guided_dtw needs"):
        GuidedDTW().online([rng.normal(size=(5, 3))])


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"band": -1}, "band must be a whole number of expert frames >= 0; got -1"),
        ({"band": 1.5}, "band must be a whole number"),
        ({"weight": -0.1}, r"weight must be a finite number >= 0 .*got -0.1"),
        ({"weight": float("nan")}, "weight must be a finite number"),
        ({"max_step": -1}, "max_step"),
    ],
)
def test_guided_dtw_bad_options_are_named(kwargs, message):
    with pytest.raises(ValueError, match=message):
        GuidedDTW(**kwargs)


def test_guided_dtw_needs_two_halves(rng):
    with pytest.raises(ValueError, match=r"the query embeddings have 5 values per frame; guided_dtw needs"):
        ALIGNERS.build("guided_dtw").align(rng.normal(size=(4, 5)), rng.normal(size=(6, 5)))


def test_a_windowed_guided_stream_holds_bounded_rows_and_is_exact_until_a_cut(rng):
    """``stream_window`` bounds what a guided stream holds however long it runs; its answers are the whole
    prefix's alignment exactly until ``cut_frames`` reports a backtrack that reached a final frame."""
    kw = dict(max_step=4, free_step=1, step_penalty=0.2, band=2, weight=0.5)
    walk = lambda n: 0.3 * np.cumsum(rng.normal(size=(n, 16)), 0)  # noqa: E731
    experts = [walk(int(m)) for m in (25, 40, 33)]
    # A slow, noisy run through the first expert: its paths settle, so forgetting changes nothing.
    settled = np.repeat(experts[0], 8, axis=0) + 0.05 * rng.normal(size=(200, 16))
    wandering = walk(300)  # no expert's order: paths re-route far back, so small windows cut
    for x, window in ((settled, 20), (wandering, 1), (wandering, 3), (wandering, 20)):
        exact = GuidedDTW(**kw, stream_window=None).online(experts)
        stream = GuidedDTW(**kw, stream_window=window).online(experts)
        sizes, first_cut = set(), None
        for t in range(len(x)):
            want, got = exact.step(x[t]), stream.step(x[t])
            first_cut = t if first_cut is None and stream.cut_frames else first_cut
            if first_cut is None:
                assert got[0].tolist() == want[0].tolist() and got[1].tolist() == want[1].tolist()
            sizes.add(stream.nbytes())
        assert len(sizes) <= 4 and max(sizes) < exact.nbytes() / 4  # it stopped growing, far below exact's
        if x is settled:
            assert stream.cut_frames == 0  # many frames forgotten, every answer exact
        elif window == 1:
            assert stream.cut_frames > 0
    stream.reset()
    assert stream.cut_frames == 0 and stream.t == 0
    assert stream.step(x[0])[1].tolist() == [GuidedDTW(**kw).align(x[:1], e).cost for e in experts]
    for bad in (0, True, 2.5, "600"):
        with pytest.raises(ValueError, match=r"stream_window must be a whole number of frames >= 1, or null"):
            GuidedDTW(stream_window=bad)


def test_parallel_batches_leave_torch_on_the_threads_it_was_given() -> None:
    """Numba's OpenMP pool shares the OpenMP runtime with torch; starting it used to set torch's thread count
    to every core (a one-thread sweep worker trained its later trials on two). In a fresh interpreter with
    ``OMP_NUM_THREADS=1``: torch stays on one thread after both parallel batch kernels, and after
    ``torch.set_num_threads(2)`` stays on two."""
    import os
    import subprocess
    import sys

    script = (
        "import torch, numpy as np\n"
        "from foldlab.aligners import DTW, ProgressDTW\n"
        "q = [np.random.default_rng(i).random((20, 4)).astype(np.float32) for i in range(3)]\n"
        "seen = [torch.get_num_threads()]\n"
        "ProgressDTW(max_step=3).align_many(q, q); seen.append(torch.get_num_threads())\n"
        "DTW().align_many(q, q); seen.append(torch.get_num_threads())\n"
        "torch.set_num_threads(2)\n"
        "ProgressDTW(max_step=3).align_many(q, q); seen.append(torch.get_num_threads())\n"
        "print(seen)\n"
    )
    env = {**os.environ, "OMP_NUM_THREADS": "1", "NUMBA_NUM_THREADS": "2"}
    env.pop("NUMBA_THREADING_LAYER", None)
    out = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().splitlines()[-1] == "[1, 1, 1, 2]"

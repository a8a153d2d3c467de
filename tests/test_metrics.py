"""Metrics, baselines and verdicts against hand computations."""

from __future__ import annotations

import math

import numpy as np
import pytest

from foldlab.evaluate import baselines, metrics, verdicts


# -- progress metrics ------------------------------------------------------------------------------
def test_perfect_prediction() -> None:
    true = np.array([0.0, 0.1, 0.1, 0.4, 0.8, 1.0])
    assert metrics.spearman(true, true) == pytest.approx(1.0)
    assert metrics.kendall(true, true) == pytest.approx(1.0)
    assert metrics.mae(true, true) == 0.0
    assert metrics.final_err(true, true) == 0.0


def test_reversed_curve() -> None:
    true = np.linspace(0, 1, 11)
    assert metrics.spearman(true[::-1], true) == pytest.approx(-1.0)
    assert metrics.kendall(true[::-1], true) == pytest.approx(-1.0)
    # |1 - 2t| averaged over t = 0, 0.1, ..., 1: (1 + .8 + .6 + .4 + .2 + 0) * 2 / 11
    assert metrics.mae(true[::-1], true) == pytest.approx(6.0 / 11)


def test_kendall_tau_b_with_ties_by_hand() -> None:
    x = np.array([1.0, 2.0, 2.0, 3.0])
    y = np.array([1.0, 3.0, 2.0, 2.0])
    # pairs (i<j): (0,1) C, (0,2) C, (0,3) C, (1,2) tie in x, (1,3) D, (2,3) tie in y
    # nc=3, nd=1, n0=6, n1 (ties in x)=1, n2 (ties in y)=1 -> tau_b = 2 / sqrt(5*5) = 0.4
    assert metrics.kendall(x, y) == pytest.approx(0.4)


def test_spearman_with_ties_by_hand() -> None:
    pred = np.array([0.0, 0.0, 1.0, 2.0])  # ranks 1.5, 1.5, 3, 4
    true = np.array([0.0, 1.0, 2.0, 3.0])  # ranks 1, 2, 3, 4
    rp, rt = np.array([1.5, 1.5, 3, 4]), np.array([1, 2, 3, 4.0])
    expected = np.corrcoef(rp, rt)[0, 1]
    assert metrics.spearman(pred, true) == pytest.approx(expected)


def test_constant_series_is_nan_not_an_exception() -> None:
    assert math.isnan(metrics.spearman(np.full(5, 0.5), np.linspace(0, 1, 5)))
    assert math.isnan(metrics.kendall(np.linspace(0, 1, 5), np.zeros(5)))


def test_length_mismatch_is_an_error() -> None:
    with pytest.raises(ValueError, match="differ in length: 3 vs 4"):
        metrics.mae(np.zeros(3), np.zeros(4))


def test_final_err_uses_last_five_percent() -> None:
    true = np.ones(40)
    pred = np.ones(40)
    pred[-2:] = [0.8, 0.6]  # last 5% of 40 frames = 2 frames: errors 0.2, 0.4
    assert metrics.final_err(pred, true) == pytest.approx(0.3)
    pred[-3] = 0.0  # outside the window
    assert metrics.final_err(pred, true) == pytest.approx(0.3)


def test_voc_is_rank_correlation_with_frame_index() -> None:
    assert metrics.voc(np.array([0.0, 0.2, 0.1, 0.9])) == pytest.approx(0.8)  # ranks 1,3,2,4
    assert metrics.voc(np.linspace(1, 0, 7)) == pytest.approx(-1.0)


def test_rise_after_progress_and_drop_from_peak() -> None:
    true = np.array([0.0, 0.5, 1.0, 1.0, 1.0, 1.0])  # last real progress at frame 2
    pred = np.array([0.0, 0.4, 0.7, 0.6, 0.9, 0.8])  # after frame 2: min 0.6 then 0.9 -> rise 0.3
    assert metrics.rise_after_progress(pred, true) == pytest.approx(0.3)
    # a rise before the last real progress does not count
    assert metrics.rise_after_progress(np.array([0, 0.9, 1, 1, 1, 1.0]), true) == pytest.approx(0.0)
    # no real progress at all: the whole demo is searched
    assert metrics.rise_after_progress(np.array([0.2, 0.1, 0.5]), np.zeros(3)) == pytest.approx(0.4)
    assert metrics.drop_from_peak(np.array([0.0, 0.5, 1.0, 0.6, 0.2])) == pytest.approx(0.8)


def test_progress_metrics_without_labels_has_only_label_free_ones() -> None:
    out = metrics.progress_metrics(np.linspace(0, 1, 10), None)
    assert set(out) == {"voc", "drop_from_peak", "final_progress"}
    assert out["final_progress"] == 1.0  # the last 5% of 10 frames: the last frame
    assert metrics.final_progress(np.r_[np.zeros(20), np.full(20, 0.5)]) == 0.5
    out = metrics.progress_metrics(np.linspace(0, 1, 10), np.linspace(0, 1, 10))
    assert {"spearman", "kendall", "mae", "final_err", "rise_after_progress"} <= set(out)


# -- embedding metrics ------------------------------------------------------------------------------
def _trajectory(n: int, noise: float = 0.0, seed: int = 0) -> np.ndarray:
    t = np.linspace(0, 1, n)
    rng = np.random.default_rng(seed)
    return np.stack([t, t**2, np.sin(3 * t)], axis=1) + noise * rng.standard_normal((n, 3))


def test_align_kendall_and_cycle_consistency_on_aligned_trajectories() -> None:
    a, b = _trajectory(30), _trajectory(45)
    assert metrics.align_kendall(a, b) == pytest.approx(1.0)
    assert metrics.cycle_consistency(a, b) == pytest.approx(1.0)
    # reversing one demo in time reverses the nearest-neighbour order
    assert metrics.align_kendall(a, b[::-1]) == pytest.approx(-1.0)


def test_cycle_consistency_by_hand() -> None:
    a = np.array([[0.0], [1.0], [2.0], [3.0]])
    b = np.array([[0.0], [3.0]])
    # fwd: 0->0, 1->0, 2->1, 3->1 ; back: 0->0, 1->3 ; cycle: 0,0,3,3 -> |.-t| = 0,1,1,0 -> all <= 1
    assert metrics.cycle_consistency(a, b) == 1.0
    assert metrics.cycle_consistency(a, b, tolerance=0) == 0.5
    assert metrics.cycle_consistency_pairs([a, b]) == pytest.approx((1.0 + 1.0) / 2)


def test_align_kendall_pairs_averages_ordered_pairs() -> None:
    embs = [_trajectory(20), _trajectory(25), _trajectory(30)[::-1]]
    # pairs among the two forward ones: +1 (2 ordered pairs); with the reversed one: -1 (4 ordered pairs);
    # tau-b is a little below 1 in size where several frames share a nearest neighbour (ties)
    assert metrics.align_kendall_pairs(embs) == pytest.approx((2 * 1 + 4 * -1) / 6, abs=0.01)
    assert metrics.align_kendall_pairs(embs[:2]) == pytest.approx(1.0, abs=0.01)


def test_probe_r2_and_phase_acc() -> None:
    rng = np.random.default_rng(0)
    w = rng.standard_normal(8)
    x_train, x_test = rng.standard_normal((200, 8)), rng.standard_normal((50, 8))
    y_train, y_test = x_train @ w, x_test @ w
    assert metrics.probe_r2(x_train, y_train, x_test, y_test, alpha=1e-6) == pytest.approx(1.0, abs=1e-6)
    # an embedding unrelated to progress explains nothing
    assert metrics.probe_r2(x_train, rng.standard_normal(200), x_test, y_test) < 0.1
    labels_train = np.where(x_train[:, 0] > 0, "fold", "flatten")
    labels_test = np.where(x_test[:, 0] > 0, "fold", "flatten")
    assert metrics.phase_acc(x_train, labels_train, x_test, labels_test) > 0.95
    assert math.isnan(metrics.phase_acc(x_train, ["a"] * 200, x_test, labels_test))


def test_summarize_skips_nan_and_reports_the_bad_tail() -> None:
    s = metrics.summarize([1.0, 0.0, math.nan, 0.5, 0.25, 0.75], higher_is_better=True)
    assert s["n"] == 5 and s["mean"] == pytest.approx(0.5)
    assert s["p10"] == pytest.approx(0.1) and s["worst"] == s["p10"]
    assert metrics.summarize([0.0, 1.0], higher_is_better=False)["worst"] == pytest.approx(0.9)
    assert metrics.summarize([math.nan])["n"] == 0


# -- baselines --------------------------------------------------------------------------------------
def test_baselines() -> None:
    assert baselines.time(5).tolist() == [0, 0.25, 0.5, 0.75, 1.0]
    assert baselines.constant(3).tolist() == [0.5] * 3
    r = baselines.random(100, seed="demo_7")
    assert np.array_equal(r, baselines.random(100, seed="demo_7")) and 0 <= r.min() and r.max() <= 1
    # two training curves of different lengths: step at 50% and linear
    step = np.r_[np.zeros(50), np.ones(50)]
    lin = np.linspace(0, 1, 30)
    mc = baselines.mean_curve([step, lin], 3)
    assert mc[0] == pytest.approx(0.0) and mc[-1] == pytest.approx(1.0)
    assert mc[1] == pytest.approx((0.5 + 0.5) / 2, abs=0.01)
    made = baselines.make_baselines([lin])
    assert list(made) == ["time", "mean_curve", "constant", "random"]
    assert "mean_curve" not in baselines.make_baselines(None)
    with pytest.raises(ValueError, match="at least one training demo"):
        baselines.mean_curve([], 10)


# -- verdicts ---------------------------------------------------------------------------------------
def test_verdict_steady_rule() -> None:
    tb = {"mae": 0.10}
    assert verdicts.verdict("nominal", {"spearman": 0.95, "mae": 0.05}, tb).status == "pass"
    v = verdicts.verdict("nominal", {"spearman": 0.85, "mae": 0.05}, tb)
    assert v.status == "fail" and "spearman 0.850" in v.reasons[0]
    v = verdicts.verdict("Two People", {"spearman": 0.95, "mae": 0.12}, tb)  # name normalised
    assert v.status == "fail" and "time's 0.100" in v.reasons[0]


def test_verdict_other_rules() -> None:
    tb = {"mae": 0.3}
    assert verdicts.verdict("fake_fold", {"rise_after_progress": 0.05, "mae": 0.1}, tb).status == "pass"
    assert verdicts.verdict("random_motion", {"rise_after_progress": 0.2, "mae": 0.1}, tb).status == "fail"
    assert verdicts.verdict("fold_unfold", {"drop_from_peak": 0.6, "spearman": 0.85}).status == "pass"
    assert verdicts.verdict("fold_unfold", {"drop_from_peak": 0.4, "spearman": 0.85}).status == "fail"
    assert verdicts.verdict("partial_fold", {"final_err": 0.1}).status == "pass"
    assert verdicts.verdict("fewer_folds", {"final_err": 0.2}).status == "fail"
    assert verdicts.verdict("tiny_shirt", {"spearman": 0.1}).status == "reported"
    assert verdicts.verdict("my_own_task", {"spearman": 0.1}).status == "reported"
    na = verdicts.verdict("nominal", {"voc": 0.9}, {})
    assert na.status == "n/a" and "progress.csv" in na.reasons[0]

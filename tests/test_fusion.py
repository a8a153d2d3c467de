"""Expert fusion strategies (paper, weighted, median, best, mean) and camera fusion."""

from __future__ import annotations

import numpy as np
import pytest

from foldlab.fusion import (
    BestFusion,
    ConcatCameras,
    MeanCameras,
    MeanFusion,
    MedianFusion,
    PaperFusion,
    PerCamera,
    WeightedFusion,
    build_camera_fusion,
)
from foldlab.registry import FUSIONS

# Five experts on one frame: four agree near 0.5, one (the best fit!) says 0.95.
P = np.array([0.50, 0.52, 0.48, 0.51, 0.95])
C = np.array([1.0, 2.0, 1.0, 4.0, 0.1])


def test_paper_fusion_rejects_the_outlier_and_weighs_by_reciprocal_cost():
    out = PaperFusion().fuse(P, C)
    # median 0.51, MAD = median(|P - 0.51|) = 0.01; 0.95 lies 44 MADs out; the others within 2.5 * 1.4826.
    assert out.kept[:, 0].tolist() == [True, True, True, True, False]
    s = 1 / C[:4]
    assert out.progress[0] == pytest.approx((s * P[:4]).sum() / s.sum(), rel=1e-12)
    np.testing.assert_allclose(out.weights[:, 0], np.append(s / s.sum(), 0.0), rtol=1e-12)


def test_paper_fusion_threshold_is_configurable():
    p = np.array([0.50, 0.52, 0.48, 0.51, 0.545])  # 0.035 from the median: 2.36 scaled MADs
    c = np.ones(5)
    assert PaperFusion(threshold=2.5).fuse(p, c).kept[:, 0].all()
    assert PaperFusion(threshold=2.2).fuse(p, c).kept[:, 0].tolist() == [
        True,
        True,
        True,
        True,
        False,
    ]  # 0.48: 2.02
    assert FUSIONS.build({"name": "paper", "threshold": 3.0}).threshold == 3.0


def test_paper_fusion_with_zero_mad_keeps_the_agreeing_experts():
    out = PaperFusion().fuse(np.array([0.0, 0.0, 0.0, 0.4]), np.array([1.0, 1.0, 1.0, 0.01]))
    assert out.kept[:, 0].tolist() == [True, True, True, False]
    assert out.progress[0] == 0.0


def test_paper_fusion_is_per_frame():
    p = np.stack([P, P[::-1]], axis=1)  # (5, 2): frame 1 has the outlier first
    c = np.stack([C, C[::-1]], axis=1)
    out = PaperFusion().fuse(p, c)
    assert out.progress[0] == pytest.approx(out.progress[1], rel=1e-12)
    assert out.kept[:, 1].tolist() == [False, True, True, True, True]


def test_other_strategies():
    np.testing.assert_allclose(
        WeightedFusion().fuse(P, C).progress, [(P / C).sum() / (1 / C).sum()], rtol=1e-12
    )
    assert MedianFusion().fuse(P, C).progress[0] == 0.51
    assert BestFusion().fuse(P, C).progress[0] == 0.95
    assert BestFusion().fuse(P, C).kept[:, 0].tolist() == [False, False, False, False, True]
    assert MeanFusion().fuse(P, C).progress[0] == pytest.approx(P.mean(), rel=1e-12)


@pytest.mark.parametrize("name", ["paper", "weighted", "median", "best", "mean"])
def test_infinite_costs_are_ignored(name):
    fusion = FUSIONS.build(name)
    p = np.array([[0.2, 0.9], [0.2, 0.9], [0.7, 0.1]])
    c = np.array([[1.0, np.inf], [1.0, np.inf], [np.inf, np.inf]])
    out = fusion.fuse(p, c)
    assert out.progress[0] == pytest.approx(0.2)
    assert np.isnan(out.progress[1])  # no admissible candidate at all
    assert not out.kept[2, 0] and not out.kept[:, 1].any()


def test_a_perfect_fit_gets_all_the_weight_not_nan():
    out = PaperFusion().fuse(np.array([0.3, 0.31, 0.32]), np.array([0.0, 1.0, 1.0]))
    assert out.progress[0] == pytest.approx(0.3, abs=1e-9)


def test_fusion_inputs_are_checked():
    with pytest.raises(ValueError, match="same shape|one shape"):
        PaperFusion().fuse(np.zeros((3, 2)), np.zeros((3, 3)))
    with pytest.raises(ValueError, match="costs must be >= 0"):
        MeanFusion().fuse(np.zeros(3), -np.ones(3))
    with pytest.raises(ValueError, match="threshold"):
        PaperFusion(threshold=0)


def test_registry_lists_the_strategies():
    assert {"paper", "weighted", "median", "best", "mean"} <= set(FUSIONS.list())


# -- cameras ---------------------------------------------------------------------------------------
def test_camera_fusions():
    emb = np.arange(2 * 3 * 4, dtype=float).reshape(2, 3, 4)  # (V=2, T=3, d=4)
    np.testing.assert_array_equal(MeanCameras().channels(emb), emb.mean(axis=0, keepdims=True))
    concat = ConcatCameras().channels(emb)
    assert concat.shape == (1, 3, 8)
    np.testing.assert_array_equal(concat[0, 1], np.concatenate([emb[0, 1], emb[1, 1]]))
    np.testing.assert_array_equal(PerCamera().channels(emb), emb)
    assert isinstance(build_camera_fusion("concat"), ConcatCameras)
    with pytest.raises(
        ValueError, match="cameras: 'sum' is not a camera fusion; choose one of mean, concat, per_camera"
    ):
        build_camera_fusion("sum")

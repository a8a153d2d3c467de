"""ProgressEstimator: progress from synthetic embeddings with known progress, streaming, options, errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from foldlab.aligners import DTW, ProgressDTW
from foldlab.errors import FoldlabError
from foldlab.plugins import load_plugins
from foldlab.progress import ProgressEstimator
from foldlab.registry import ALIGNERS

D = 8
ROOT = Path(__file__).resolve().parents[1]


def embed(
    progress: np.ndarray, rng: np.random.Generator, cameras: int = 3, noise: float = 0.03
) -> np.ndarray:
    """A smooth curve through embedding space indexed by task progress, seen by noisy cameras."""
    base = np.stack([np.sin(np.pi * (k + 1) * progress / 2) for k in range(D)], axis=1)
    return np.stack([base + noise * rng.normal(size=base.shape) for _ in range(cameras)])


def ramp(t: int, rng: np.random.Generator) -> np.ndarray:
    """Progress of a demo at an uneven speed: from 0 to 1 over t frames."""
    s = np.cumsum(rng.uniform(0.2, 1.8, size=t))
    return (s - s[0]) / (s[-1] - s[0])


@pytest.fixture(scope="module")
def setup() -> tuple[list[np.ndarray], np.ndarray, np.ndarray]:
    rng = np.random.default_rng(5)
    experts = [embed(ramp(int(rng.integers(50, 80)), rng), rng) for _ in range(6)]
    truth = ramp(70, rng)
    return experts, embed(truth, rng), truth


@pytest.mark.parametrize("cameras", ["mean", "concat", "per_camera"])
@pytest.mark.parametrize("mode", ["path", "causal"])
def test_progress_tracks_the_true_progress(setup, cameras, mode):
    experts, demo, truth = setup
    est = ProgressEstimator(experts, cameras=cameras)
    p = est.score(demo, mode=mode)
    assert p.shape == truth.shape
    assert np.abs(p - truth).mean() < 0.05
    assert np.corrcoef(p, truth)[0, 1] > 0.99
    details = est.score_details(demo, mode=mode)
    n_candidates = len(experts) * (3 if cameras == "per_camera" else 1)
    assert details.expert_progress.shape == details.kept.shape == (n_candidates, len(truth))
    np.testing.assert_array_equal(details.progress, p)


@pytest.mark.parametrize("smooth", [1, 4])
@pytest.mark.parametrize("cameras", ["mean", "per_camera"])
def test_stream_equals_the_causal_score(setup, cameras, smooth):
    experts, demo, _ = setup
    est = ProgressEstimator(
        experts, aligner={"name": "progress_dtw", "max_step": 3}, cameras=cameras, smooth=smooth
    )
    stream = est.stream()
    streamed = [stream.update(demo[:, t]) for t in range(demo.shape[1])]
    np.testing.assert_array_equal(streamed, est.score(demo, mode="causal"))
    assert stream.t == demo.shape[1] and stream.last is not None
    stream.reset()
    assert stream.update(demo[:, 0]) == streamed[0]


def test_smooth_aligns_the_trailing_means_of_the_experts_and_the_demo(setup):
    experts, demo, truth = setup
    w = 5
    smoothed = ProgressEstimator(experts, coordinate="arc_length", smooth=w)
    # by hand: every sequence's frame t replaced by the mean of its frames t-4 .. t (fewer at the start)
    def trail(x):
        return np.stack([x[:, max(0, t - w + 1): t + 1].mean(axis=1) for t in range(x.shape[1])], axis=1)
    by_hand = ProgressEstimator([trail(e) for e in experts], coordinate="arc_length")
    np.testing.assert_allclose(smoothed.score(demo), by_hand.score(trail(demo)), atol=1e-9)
    plain = ProgressEstimator(experts, coordinate="arc_length")
    assert not np.allclose(smoothed.score(demo), plain.score(demo))
    # the experts and the demo lag alike: the progress read does not lag the truth
    assert np.abs(smoothed.score(demo) - truth).mean() < 0.05


@pytest.mark.parametrize("bad", [0, -2, 2.5, True, "3"])
def test_a_bad_smoothing_window_is_named(setup, bad):
    with pytest.raises(FoldlabError, match="smooth: .* whole number of frames >= 1"):
        ProgressEstimator(setup[0], smooth=bad)


def test_fold_then_unfold_falls_with_the_papers_aligner_only(setup):
    experts, _, _ = setup
    rng = np.random.default_rng(9)
    truth = np.concatenate([np.linspace(0, 1, 50), np.linspace(1, 0.3, 30)[1:]])
    demo = embed(truth, rng)
    p = ProgressEstimator(experts).score(demo)
    assert p.max() - p[-1] > 0.5 and abs(p[-1] - 0.3) < 0.1
    monotone = ProgressEstimator(experts, aligner={"name": "dtw", "open_end": True}).score(demo)
    assert np.all(np.diff(monotone) >= 0)  # canonical DTW cannot go back


def test_arc_length_coordinate_is_flat_while_the_expert_pauses():
    rng = np.random.default_rng(2)
    s = np.concatenate([np.linspace(0, 0.5, 30), np.full(30, 0.5), np.linspace(0.5, 1, 30)])
    expert = embed(s, rng, cameras=1, noise=0.0)
    est = ProgressEstimator([expert], coordinate="arc_length")
    coord = est.coordinates[0][0]
    assert np.ptp(coord[30:60]) == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(coord[[0, 29, -1]], [0.0, 0.5, 1.0], atol=0.02)
    # A demo that does not pause: the time coordinate is biased by the expert's pause, arc length is not.
    truth = np.linspace(0, 1, 60)
    demo = embed(truth, rng, cameras=1)
    err_arc = np.abs(est.score(demo) - truth).mean()
    err_time = np.abs(ProgressEstimator([expert], coordinate="time").score(demo) - truth).mean()
    assert err_arc < 0.03 < err_time


def test_consensus_coordinate_averages_out_one_experts_pause():
    rng = np.random.default_rng(3)
    paused = np.concatenate([np.linspace(0, 0.5, 30), np.full(30, 0.5), np.linspace(0.5, 1, 30)])
    experts = [embed(paused, rng, cameras=1)] + [embed(ramp(60, rng), rng, cameras=1) for _ in range(4)]
    coord = ProgressEstimator(experts, coordinate="consensus").coordinates[0][0]
    time = np.arange(90) / 89
    assert coord[0] == 0.0 and coord[-1] == 1.0 and np.all(np.diff(coord) >= 0)
    assert coord[59] - coord[30] < 0.5 * (time[59] - time[30])  # the pause barely advances the consensus


def test_label_coordinate_is_read_at_the_matched_frame(setup):
    experts, demo, _ = setup
    labels = [np.linspace(0, 100, e.shape[1]) ** 0.5 for e in experts]
    est = ProgressEstimator(experts, coordinate=labels, fusion="mean")
    d = est.score_details(demo)
    for c, (e, _) in enumerate(d.candidates):
        np.testing.assert_allclose(
            d.expert_progress[c], np.interp(d.expert_index[c], np.arange(len(labels[e])), labels[e])
        )


def test_fusion_and_aligner_options_change_the_result(setup):
    experts, demo, _ = setup
    base = ProgressEstimator(experts).score(demo)
    assert not np.array_equal(base, ProgressEstimator(experts, fusion="best").score(demo))
    assert not np.array_equal(base, ProgressEstimator(experts, aligner=ProgressDTW(max_step=1)).score(demo))
    same = ProgressEstimator(
        experts, fusion={"name": "paper", "threshold": 2.5}, aligner=ProgressDTW()
    ).score(demo)
    np.testing.assert_array_equal(base, same)


def test_single_camera_arrays_are_accepted():
    rng = np.random.default_rng(4)
    experts = [embed(ramp(40, rng), rng, cameras=1)[0] for _ in range(3)]  # (M, d)
    truth = ramp(30, rng)
    demo = embed(truth, rng, cameras=1)[0]  # (T, d)
    est = ProgressEstimator(experts)
    assert est.n_cameras == 1
    np.testing.assert_array_equal(est.score(demo), est.score(demo[None]))
    assert est.stream().update(demo[0]) == est.score(demo[:1], mode="causal")[0]


def test_a_registered_plugin_aligner_is_used_with_no_other_change(setup):
    experts, demo, truth = setup
    load_plugins([str(ROOT / "plugins" / "band_dtw.py")], autoload=False)
    assert "band_dtw" in ALIGNERS
    est = ProgressEstimator(experts, aligner={"name": "band_dtw", "band": 30})
    assert type(est.aligner).__name__ == "BandDTW"
    p = est.score(demo)
    # The plugin is symmetric2 open-end DTW in a band: the built-in with the same options agrees.
    np.testing.assert_allclose(
        p, ProgressEstimator(experts, aligner=DTW(open_end=True, window=30)).score(demo), rtol=1e-12
    )
    assert np.abs(p - truth).mean() < 0.1
    stream = est.stream()  # the plugin only implements align(): streaming uses the generic fallback
    streamed = [stream.update(demo[:, t]) for t in range(10)]
    np.testing.assert_array_equal(streamed, est.score(demo[:, :10], mode="causal"))


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (
            lambda ex, d: ProgressEstimator(ex).score(np.where(d > 0.9, np.nan, d)),
            r"demo: non-finite value nan at index",
        ),
        (
            lambda ex, d: ProgressEstimator(ex).score(d[:, :0]),
            r"demo: an empty sequence \(shape \(3, 0, 8\)\)",
        ),
        (
            lambda ex, d: ProgressEstimator(ex).score(d[:, :, :5]),
            r"demo: shape \(3, 70, 5\) does not match the experts; expected \(3, T, 8\)",
        ),
        (lambda ex, d: ProgressEstimator(ex).score(d[:2]), r"demo: shape \(2, 70, 8\)"),
        (lambda ex, d: ProgressEstimator(ex).score(d[0]), r"expected \(3, T, 8\)"),
        (
            lambda ex, d: ProgressEstimator([ex[0], ex[1][:, :1]]),
            r"experts\[1\]: 1 frame\(s\) \(shape \(3, 1, 8\)\); an expert needs at least 2",
        ),
        (
            lambda ex, d: ProgressEstimator([ex[0], ex[1][:, :, :4]]),
            r"experts\[1\]: shape \(3, \d+, 4\) has 3 camera\(s\) and dimension 4",
        ),
        (
            lambda ex, d: ProgressEstimator([ex[0], np.full_like(ex[1], np.inf)]),
            r"experts\[1\]: non-finite value inf",
        ),
        (lambda ex, d: ProgressEstimator([]), "experts: an empty list"),
        (lambda ex, d: ProgressEstimator(ex[0]), "experts: expected a list of"),
        (lambda ex, d: ProgressEstimator(ex, coordinate="speed"), "coordinate: 'speed' is not supported"),
        (
            lambda ex, d: ProgressEstimator(ex, coordinate=[np.zeros(3)]),
            "coordinate: 1 label arrays for 6 experts",
        ),
        (lambda ex, d: ProgressEstimator(ex, mode="future"), "mode: 'future' is not supported"),
        (
            lambda ex, d: ProgressEstimator(ex).stream().update(d[:, 0, :4]),
            r"frame 0: embedding of shape \(3, 4\)",
        ),
        (lambda ex, d: ProgressEstimator(ex).stream().update(np.full((3, 8), np.nan)), "frame 0: non-finite"),
    ],
)
def test_bad_input_is_named(setup, make, message):
    experts, demo, _ = setup
    with pytest.raises(ValueError, match=message):
        make(experts, demo)


def test_unknown_aligner_and_fusion_names_say_what_is_registered(setup):
    experts, _, _ = setup
    with pytest.raises(KeyError, match="progress_dtw"):
        ProgressEstimator(experts, aligner="progres_dtw")
    with pytest.raises(KeyError, match="paper"):
        ProgressEstimator(experts, fusion="papr")


def test_per_camera_coordinates_given_as_arrays_reproduce_the_computed_ones() -> None:
    """A bundle of a ``per_camera`` estimator stores each camera's own coordinate, (V, M) per expert: given
    back as arrays, they score a demo exactly as the computed ones; a wrong shape names the accepted ones."""
    rng = np.random.default_rng(3)
    experts = [rng.normal(size=(2, m, 4)).cumsum(1) for m in (40, 55)]
    computed = ProgressEstimator(experts, cameras="per_camera", coordinate="arc_length")
    rows = [np.stack([chan[k] for chan in computed.coordinates]) for k in range(2)]
    assert rows[0].shape == (2, 40) and not np.array_equal(rows[0][0], rows[0][1])  # the cameras differ
    given = ProgressEstimator(experts, cameras="per_camera", coordinate=rows)
    demo = rng.normal(size=(2, 30, 4)).cumsum(1)
    np.testing.assert_array_equal(given.score(demo), computed.score(demo))
    with pytest.raises(FoldlabError, match=r"\(2, 40\) for one row per channel"):
        ProgressEstimator(experts, cameras="per_camera", coordinate=[rows[0][:, :10], rows[1]])


def test_a_stream_counts_the_frames_a_bounded_guided_stream_may_have_answered_inexactly() -> None:
    rng = np.random.default_rng(3)
    walk = lambda n: 0.3 * np.cumsum(rng.normal(size=(2, n, 8)), 1)  # noqa: E731 (2 cameras, [main | guide])
    experts = [walk(30), walk(40)]
    x = walk(200)  # no expert's order: paths re-route far back
    counts = {}
    for window in (None, 1):
        aligner = {"name": "guided_dtw", "max_step": 4, "stream_window": window}
        est = ProgressEstimator(experts, aligner=aligner, cameras="per_camera")
        stream = est.stream()
        for t in range(x.shape[1]):
            stream.update(x[:, t])
        counts[window] = stream.cut_frames
        stream.reset()  # a new demo: the count goes on from the last one
        assert stream.cut_frames == counts[window]
    assert counts[None] == 0 and counts[1] > 0
    # Aligners that forget nothing count none.
    plain = ProgressEstimator(experts, aligner="progress_dtw").stream()
    plain.update(x[:, 0])
    assert plain.cut_frames == 0

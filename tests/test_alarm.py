"""The off-track alarm: frames unlike any expert's at the matched point score high, normal demos do not,
the calibrated threshold gives the false-alarm rate asked, and the stream says what the offline score says."""

from __future__ import annotations

import numpy as np
import pytest

from foldlab.alarm import OffTrackAlarm, alarm_roc, alarm_table
from foldlab.errors import FoldlabError
from foldlab.progress import ProgressEstimator

D = 8


def _path(n: int, rng: np.random.Generator, noise: float = 0.05) -> np.ndarray:
    """One camera of a demo walking a fixed curve in embedding space, at its own speed, with noise."""
    s = np.sort(rng.uniform(0, 1, n))
    s = (s - s[0]) / (s[-1] - s[0])
    base = np.stack([np.cos(3 * s + k) * (1 + k / D) for k in range(D)], axis=1)
    return (base + rng.normal(0, noise, base.shape))[None]


class _Demo:
    def __init__(self, scenario: str, n: int, off: tuple[int, int] | None = None) -> None:
        self.meta = {"scenario": scenario}
        if off is not None:
            self.meta["off_track"] = [{"start": off[0], "end": off[1]}]
        self.num_frames = n


def _normal(k: int, rng: np.random.Generator, n: int = 70) -> list[np.ndarray]:
    return [_path(n + int(rng.integers(-8, 9)), rng) for _ in range(k)]


@pytest.fixture(scope="module")
def bank() -> list[np.ndarray]:
    """Normal demos besides the experts (the train split's part in a session)."""
    return _normal(12, np.random.default_rng(10))


@pytest.fixture(scope="module")
def alarm(bank: list[np.ndarray]) -> OffTrackAlarm:
    rng = np.random.default_rng(0)
    experts = [_path(60 + 5 * k, rng) for k in range(3)]
    est = ProgressEstimator(experts, aligner={"name": "progress_dtw", "max_step": 3})
    a = OffTrackAlarm(est, normal=bank)
    a.calibrate(_normal(6, rng), rate=0.05)
    return a


def test_off_track_frames_score_high_and_normal_ones_do_not(alarm: OffTrackAlarm) -> None:
    rng = np.random.default_rng(1)
    normal = _path(80, rng)
    off = _path(80, rng)
    off[0, 40:] = rng.normal(0, 1.5, (40, D))  # from frame 40 the demo leaves the experts' curve
    s_normal, s_off = alarm.scores(normal), alarm.scores(off)
    assert s_off[45:].mean() > 3 * s_normal.mean()
    assert alarm.off_track(s_off[45:]).mean() > 0.9
    assert alarm.off_track(s_normal).mean() < 0.2
    report = alarm_roc(
        alarm, [(_Demo("nominal", 80), s_normal), (_Demo("random_motion", 80, (40, 79)), s_off)]
    )
    assert report["roc_auc"] > 0.95 and report["on_track_frames"] == 80 and report["off_track_frames"] == 40
    assert 0.0 <= report["false_alarm_rate"] < 0.2
    assert report["method"] == "history" and report["bank_demos"] == 3 + 12


def test_every_scenario_says_how_many_of_its_frames_are_flagged(alarm: OffTrackAlarm) -> None:
    """``flagged_by_scenario``: the share of each scenario's on-track frames flagged (false alarms, e.g. a
    steady demo seen in a new look, here the normal curve shifted) and of its off-track ones (detections)."""
    rng = np.random.default_rng(1)
    normal, off = _path(80, rng), _path(80, rng)
    off[0, 40:] = rng.normal(0, 1.5, (40, D))
    new_look = _path(80, rng) + 0.8  # the task, seen otherwise: every frame moved alike
    s = {k: alarm.scores(v) for k, v in (("normal", normal), ("off", off), ("new_look", new_look))}
    demos = [_Demo("nominal", 80), _Demo("random_motion", 80, (40, 79)), _Demo("unseen_location", 80)]
    report = alarm_roc(alarm, list(zip(demos, (s["normal"], s["off"], s["new_look"]), strict=True)))
    flagged, thr = report["flagged_by_scenario"], alarm.threshold
    assert flagged["random_motion"] == {
        "on_track": pytest.approx(np.mean(s["off"][:40] > thr)),
        "off_track": pytest.approx(np.mean(s["off"][40:] > thr)),
        "frames": 80,
    }
    assert flagged["nominal"]["off_track"] is None and flagged["nominal"]["on_track"] < 0.2
    assert flagged["unseen_location"]["on_track"] > 0.9  # the new look is taken for no task
    assert "unseen_location" not in report["roc_auc_by_scenario"]  # not an off-track case: no AUC
    table = "\n".join(alarm_table(report))
    assert "| scenario | on-track frames flagged | off-track frames flagged | frames |" in table
    assert f"| random_motion | {flagged['random_motion']['on_track']:.1%} |" in table


def test_the_history_sees_what_one_frame_cannot(alarm: OffTrackAlarm, bank: list[np.ndarray]) -> None:
    """Frames that each lie on the normal curve, visited in an order no normal demo goes (back and forth):
    one frame's nearest normal frame is close, the history's is not."""
    rng = np.random.default_rng(5)
    n = 80
    s = np.r_[np.linspace(0, 0.4, 30), 0.4 + 0.15 * np.abs(np.sin(np.linspace(0, 6 * np.pi, n - 30)))]
    wrong = np.stack([np.cos(3 * s + k) * (1 + k / D) for k in range(D)], axis=1)[None]
    wrong = wrong + rng.normal(0, 0.05, wrong.shape)
    normals = _normal(4, rng, n)
    one_frame = OffTrackAlarm(alarm.estimator, normal=bank, history=(0,))

    def auc(a: OffTrackAlarm) -> float:
        scored = [(_Demo("nominal", d.shape[1]), a.scores(d)) for d in normals]
        scored.append((_Demo("fake_fold", n, (30, n - 1)), a.scores(wrong)))
        return alarm_roc(a, scored)["roc_auc"]

    assert auc(alarm) > 0.9
    assert auc(one_frame) < 0.75


def test_scores_of_normal_demos_sit_near_one(alarm: OffTrackAlarm) -> None:
    """The reference is the bank's own leave-one-out distance: a fresh normal demo scores about 1."""
    s = np.concatenate([alarm.scores(d) for d in _normal(6, np.random.default_rng(6))])
    assert 0.6 < np.median(s) < 1.6
    assert np.median(np.concatenate(alarm.bank_raw)) == pytest.approx(alarm.reference)
    # a long recording is scored in blocks of rows: the same distances
    q = alarm._histories(alarm._features(_path(90, np.random.default_rng(7))))
    np.testing.assert_allclose(alarm._knn(q, alarm._bank, alarm._bank_sq, rows=7),
                               alarm._knn(q, alarm._bank, alarm._bank_sq), rtol=1e-12)


def test_calibration_gives_the_rate_asked_on_the_calibration_demos(
    alarm: OffTrackAlarm, bank: list[np.ndarray]
) -> None:
    rng = np.random.default_rng(2)
    normal = _normal(6, rng)
    a = OffTrackAlarm(alarm.estimator, normal=bank, reference=alarm.reference)
    assert not a.bank_raw  # a given reference: no leave-one-out pass
    for rate in (0.02, 0.1, 0.3):
        a.calibrate(normal, rate)
        observed = np.mean(np.concatenate([a.off_track(a.scores(d)) for d in normal]))
        assert abs(observed - rate) < 0.01


def test_session_alarm_banks_the_train_demos_and_calibrates_on_val(alarm: OffTrackAlarm) -> None:
    """session_alarm: the bank is the experts and the train split's other demos (never the val demos it is
    calibrated on); no val demos, no alarm."""
    from types import SimpleNamespace

    from foldlab.alarm import session_alarm

    rng = np.random.default_rng(8)
    arrays = {f"train_{k}": d for k, d in enumerate(_normal(5, rng))}
    arrays.update({f"val_{k}": d for k, d in enumerate(_normal(4, rng))})
    demos = {i: SimpleNamespace(id=i, cameras=["cam0"], fps=10.0) for i in arrays}
    splits = {"train": [demos[i] for i in demos if i.startswith("train")],
              "val": [demos[i] for i in demos if i.startswith("val")], "empty": []}
    session = SimpleNamespace(
        estimator=alarm.estimator,
        experts=[demos["train_0"]],  # an expert listed in the train split is not banked twice
        cameras=["cam0"],
        index=SimpleNamespace(split=lambda name: splits[name]),
        embed_demo=lambda d: arrays[d.id],  # Session.embed_demo: the demo's embeddings, its cameras by name
    )
    a = session_alarm(session, 0.1)
    assert a is not None and a.rate == 0.1
    assert a.record()["bank_demos"] == 3 + 4  # the estimator's 3 experts + train_1..train_4
    val = np.concatenate([a.scores(arrays[f"val_{k}"]) for k in range(4)])
    assert abs(np.mean(a.off_track(val)) - 0.1) < 0.01
    assert session_alarm(session, 0.1, bank_split=None).record()["bank_demos"] == 3
    assert session_alarm(session, 0.1, split="empty") is None
    assert a.record()["lags"] == [0, 3, 6, 9, 12, 15, 18, 21, 24]  # 2.4 s at the demos' 10 fps
    for d in demos.values():  # the same recordings from 30 fps cameras: the same 2.4 s, in 30 fps frames
        d.fps = 30.0
    assert session_alarm(session, 0.1).record()["lags"] == [0, 9, 18, 27, 36, 45, 54, 63, 72]


def test_the_history_spans_the_same_seconds_at_any_frame_rate(alarm: OffTrackAlarm) -> None:
    """A camera at 3x the rate (here: each frame three times) is scored at its own rate over the same 2.4 s:
    at the frames both cameras saw, the scores are the 10 fps scores. Read as 10 fps frames, its history
    would span 0.8 s, and the scores would differ."""
    demo = _path(60, np.random.default_rng(11))
    fast = np.repeat(demo, 3, axis=1)
    assert alarm.lags(30) == tuple(3 * k for k in alarm.lags())
    np.testing.assert_allclose(alarm.scores(fast, fps=30)[::3], alarm.scores(demo), rtol=1e-12)
    assert not np.allclose(alarm.scores(fast)[::3], alarm.scores(demo), rtol=1e-3)
    stream = alarm.stream(fps=30)  # a stream at 30 fps says what the offline score at 30 fps says
    streamed = [stream.update(fast[:, t]) for t in range(fast.shape[1])]
    np.testing.assert_allclose(streamed, alarm.scores(fast, fps=30), rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("method", ["history", "matched"])
def test_stream_equals_offline_scores(alarm: OffTrackAlarm, method: str) -> None:
    a = alarm if method == "history" else OffTrackAlarm(alarm.estimator, method="matched", window=3)
    demo = _path(50, np.random.default_rng(3))
    progress, scores = a.estimator.stream(), a.stream()
    for _ in range(2):  # a reset stream starts over
        streamed = []
        for t in range(demo.shape[1]):
            progress.update(demo[:, t])
            streamed.append(scores.update(demo[:, t], progress.last))
        np.testing.assert_allclose(streamed, a.scores(demo), rtol=1e-9, atol=1e-12)
        progress.reset()
        scores.reset()


def test_bad_options_are_clear_errors(alarm: OffTrackAlarm) -> None:
    est = alarm.estimator
    with pytest.raises(FoldlabError, match="false-alarm rate"):
        alarm.calibrate([_path(30, np.random.default_rng(4))], rate=1.5)
    with pytest.raises(FoldlabError, match="window"):
        OffTrackAlarm(est, window=0)
    with pytest.raises(FoldlabError, match="threshold"):
        OffTrackAlarm(est, reference=1.0).off_track(np.zeros(3))
    with pytest.raises(FoldlabError, match="method"):
        OffTrackAlarm(est, method="nearest")
    with pytest.raises(FoldlabError, match="history"):
        OffTrackAlarm(est, history=(0.3, 0.6))
    with pytest.raises(FoldlabError, match="alarm fps"):
        OffTrackAlarm(est, fps=0)
    with pytest.raises(FoldlabError, match="alarm fps"):
        alarm.scores(_path(30, np.random.default_rng(4)), fps=-10)
    with pytest.raises(FoldlabError, match="normal_fps: 2 rates for 1 demos"):
        OffTrackAlarm(est, normal=[_path(30, np.random.default_rng(4))], normal_fps=[10, 10])
    with pytest.raises(FoldlabError, match="neighbours"):
        OffTrackAlarm(est, neighbours=0)
    with pytest.raises(FoldlabError, match="present"):
        OffTrackAlarm(est, present=0.0)
    with pytest.raises(FoldlabError, match="does not match the experts"):
        OffTrackAlarm(est, normal=[np.zeros((1, 20, D + 1))])


@pytest.fixture(scope="module")
def bar_data(tmp_path_factory: pytest.TempPathFactory):
    """test_evaluate's bar dataset, with the fake-fold demo's frames after its last real progress marked
    off track in meta.json (the ground truth the generator writes)."""
    import json

    from test_evaluate import write_bar_dataset

    root = write_bar_dataset(tmp_path_factory.mktemp("bar-alarm") / "data")
    meta = root / "t_fake" / "meta.json"
    info = json.loads(meta.read_text())
    info["off_track"] = [{"start": 15, "end": 29}]
    meta.write_text(json.dumps(info))
    return root


@pytest.fixture(scope="module")
def ckpt(bar_data, tmp_path_factory: pytest.TempPathFactory):
    from test_evaluate import train_tiny_checkpoint

    # One checkpoint for the session: train_tiny_checkpoint returns the trained one when it exists.
    return train_tiny_checkpoint(bar_data, tmp_path_factory.getbasetemp() / "tiny-ckpt")


def test_evaluation_monitor_and_progress_carry_the_alarm(ckpt, bar_data, tmp_path) -> None:
    import csv
    import json

    from foldlab.cli import main

    out = tmp_path / "eval"
    assert main(["evaluate", "--ckpt", str(ckpt), "--data", str(bar_data), "--out", str(out), "--no-plots",
                 "--probe-demos", "0", "--alarm-rate", "0.1"]) == 0
    result = json.loads((out / "metrics.json").read_text())
    alarm = result["alarm"]
    assert alarm["rate"] == 0.1 and alarm["threshold"] is not None
    assert alarm["off_track_frames"] == 15 and alarm["on_track_frames"] == 30 + 36  # the two nominal demos
    assert 0.0 <= alarm["roc_auc"] <= 1.0 and 0.0 <= alarm["false_alarm_rate"] <= 1.0
    assert "Off-track alarm" in (out / "report.md").read_text()
    assert "final_progress" in result["rows"]["nominal"]["method"]

    demo = bar_data / "t_fake"
    videos = sorted(str(p) for p in demo.glob("*.mp4"))
    table = tmp_path / "monitor.csv"
    assert main(["monitor", "--ckpt", str(ckpt), "--data", str(bar_data), "--source", *videos, "--quiet",
                 "--csv", str(table), "--alarm-rate", "0.1"]) == 0
    rows = list(csv.DictReader(open(table)))
    assert len(rows) == 30 and {"alarm_score", "off_track"} <= set(rows[0])
    assert all(r["off_track"] in ("0", "1") for r in rows)

    assert main(["progress", "--ckpt", str(ckpt), "--data", str(bar_data), str(demo), "--out",
                 str(tmp_path / "progress"), "--alarm-rate", "0.1"]) == 0
    header = (tmp_path / "progress" / "t_fake_progress.csv").read_text().splitlines()[0]
    assert header.endswith("alarm_score,off_track")

"""``foldlab monitor`` for day-long live use: a summary in bounded memory, and execution boundaries on a
stream that shows one execution after another.

The stream tests run the real monitor loop (video files read with OpenCV, a real embedder, the session's
online aligner) on the "bar" dataset of ``test_evaluate``, embedded by its *ruler* (the bar's column profile):
progress there is known, so a second execution's progress restarting at 0 can be checked.
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

import numpy as np
import pytest
from test_evaluate import SIZE, Ruler, _curve, bar_frame, needs_progress, write_bar_dataset, write_video

from foldlab.errors import FoldlabError
from foldlab.evaluate.cost import latency_summary
from foldlab.tools.executions import ExecutionBoundary
from foldlab.tools.monitor import EXACT_FRAMES, STAGES, FrameSeries, LatencyStats, MonitorSummary, monitor

EXECUTION = 30  # frames of one execution in the test stream (a linear fold, as t_nominal_0)


@pytest.fixture(scope="module")
def bar_data(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_bar_dataset(tmp_path_factory.mktemp("bar-monitor") / "data")


@pytest.fixture(scope="module")
def session(bar_data: Path, tmp_path_factory: pytest.TempPathFactory):
    from foldlab.data import load_dataset
    from foldlab.embed import Embedder
    from foldlab.session import ScoringOptions, session_for

    embedder = Embedder(Ruler(), SIZE, cache_dir=tmp_path_factory.mktemp("ruler-cache"))
    options = ScoringOptions(max_step=3)  # the quickstart's aligner
    return session_for(embedder, load_dataset(bar_data), options, progress_bar_enabled=False)


@pytest.fixture(scope="module")
def two_executions(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    """One video per camera: two executions back to back (each a fold from an empty bar to a full one)."""
    out = tmp_path_factory.mktemp("two-executions")
    p = _curve("linear", EXECUTION)
    frames = [[bar_frame(p[t], v, t, False) for t in range(EXECUTION)] * 2 for v in range(2)]
    paths = [out / f"cam{v}.mp4" for v in range(2)]
    for path, cam in zip(paths, frames, strict=True):
        write_video(path, cam)
    return paths


# ----------------------------------------------------------------------------------- bounded summary


def _feed(summary: MonitorSummary, n: int, seed: int = 0) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    # Long-tailed like real latencies, with a 5% cluster of slow frames (p95 sits at the cluster's edge).
    medians = (0.4, 5.0, 0.3, 0.05, 6.0)
    lat = {k: rng.lognormal(np.log(m), 0.4, n) for k, m in zip(STAGES, medians, strict=True)}
    slow = rng.random(n) < 0.05
    lat["total"][slow] *= 4
    progress = np.linspace(0.0, 1.0, n)
    flags = rng.random(n) < 0.01
    for i in range(n):
        ms = {k: float(v[i]) for k, v in lat.items()}
        summary.add(float(progress[i]), float(progress[i]) - 0.05, float(progress[i]) + 0.05, ms, 0.5,
                    bool(flags[i]))
    return {**lat, "progress": progress, "flags": flags}


def test_a_short_run_keeps_every_frame_and_the_exact_statistics() -> None:
    summary = MonitorSummary(latency_ms={k: LatencyStats() for k in STAGES})
    fed = _feed(summary, 500)
    assert summary.frames == len(summary.progress) == 500 and summary.series_every == 1
    assert summary.progress == fed["progress"].tolist()  # every frame, the very values
    assert summary.sampled_frames == list(range(500))
    assert summary.off_track == fed["flags"].tolist() and summary.off_track_frames == int(fed["flags"].sum())
    for stage in STAGES:  # bit for bit what latency_summary gives on the full lists
        assert summary.stats()[stage] == latency_summary(fed[stage].tolist())
        assert np.array_equal(summary.latency_ms[stage].values(), fed[stage])
    assert summary.processing_fps() == 1000.0 / float(np.mean(fed["total"].tolist()))
    assert summary.keeps_up() == (float(np.percentile(fed["total"].tolist(), 95)) <= 100.0)
    info = summary.to_dict()
    assert info["latency_exact"] and info["series_every"] == 1 and info["final_progress"] == 1.0
    assert info["executions"] == [{"execution": 1, "start_frame": 0, "end_frame": 499, "frames": 500,
                                   "final_progress": 1.0, "peak_progress": 1.0, "completed": True}]
    assert info["stream_cut_frames"] == 0 and "stream_window" not in summary.report()
    summary.stream_cut_frames = 3  # a bounded guided stream forgot too soon: the report says what to do
    assert "3 frame(s) streamed with a match older than the aligner's stream_window" in summary.report()


def test_memory_stays_bounded_and_percentiles_stay_within_1_percent_on_a_long_run() -> None:
    n = 25 * EXACT_FRAMES + 123  # 250,123 frames: 2.3 hours at 30 fps
    summary = MonitorSummary(latency_ms={k: LatencyStats() for k in STAGES})
    fed = _feed(summary, n, seed=1)
    assert summary.frames == n and summary.off_track_frames == int(fed["flags"].sum())
    kept = summary.sampled_frames
    k = summary.series_every
    assert EXACT_FRAMES // 2 <= len(kept) <= EXACT_FRAMES and len(summary.progress) == len(kept)
    assert k == 32 and kept == list(range(0, n, k))  # evenly spaced over the whole run
    assert summary.progress == fed["progress"][::k].tolist()
    assert summary.nbytes() < 2**20  # against ~75 MiB of Python lists before
    for stage in STAGES:
        s, exact = summary.stats()[stage], fed[stage]
        assert s["n"] == n and not summary.latency_ms[stage].exact
        assert s["median"] == pytest.approx(np.median(exact), rel=0.01)
        assert s["p95"] == pytest.approx(np.percentile(exact, 95), rel=0.01)
        assert s["mean"] == pytest.approx(exact.mean(), rel=1e-9) and s["max"] == exact.max()
    assert "1% log bins" in summary.report()
    with pytest.raises(FoldlabError, match="longer than 10000 frames are not kept.*CSV"):
        summary.latency_ms["total"].values()


def test_frame_series_halves_when_full_and_keeps_even_spacing() -> None:
    series = FrameSeries(cap=8)
    for t in range(40):
        series.add(t, progress=t / 39)
        assert len(series) <= 8
    assert series.every == 8 and series.column("frame").tolist() == [0, 8, 16, 24, 32]
    with pytest.raises(FoldlabError, match="cap: 7; expected an even number"):
        FrameSeries(cap=7)


# ----------------------------------------------------------------------------------- execution boundary


@needs_progress
def test_a_boundary_splits_two_executions_and_the_second_restarts_near_zero(
    session, two_executions: list[Path], tmp_path: Path
) -> None:
    lines: list[str] = []
    log = tmp_path / "monitor.csv"
    summary = monitor(session, two_executions, echo=lines.append, csv_out=log,
                      executions=ExecutionBoundary(dwell=0.3))
    assert summary.frames == 2 * EXECUTION
    first, second = summary.executions
    # The second execution starts once 3 frames in a row look like the start again (frames 30, 31, 32).
    assert first.start_frame == 0 and first.completed and first.peak_progress > 0.9
    assert EXECUTION + 2 <= second.start_frame <= EXECUTION + 5 and first.end_frame == second.start_frame - 1
    p = np.asarray(summary.progress)
    assert p[second.start_frame] < 0.15  # restarted near 0 ...
    after = p[second.start_frame:]
    assert np.all(np.diff(after) >= -0.05) and after[-1] > 0.9 and second.completed  # ... and rises again
    assert np.corrcoef(after, np.arange(len(after)))[0, 1] > 0.95
    rows = list(csv.DictReader(log.open()))
    assert len(rows) == 2 * EXECUTION
    assert [int(r["execution"]) for r in rows] == [1] * second.start_frame + [2] * (60 - second.start_frame)
    assert float(rows[0]["start_distance"]) < float(rows[EXECUTION - 1]["start_distance"])
    assert any("execution 2 starts" in line for line in lines)
    assert any(line.startswith("execution boundary: a new execution after progress >= 0.9") for line in lines)
    report = summary.report()
    assert "2 execution(s), 2 completed" in report and f"frames 0-{first.end_frame}" in report
    assert [e["execution"] for e in summary.to_dict()["executions"]] == [1, 2]


@needs_progress
def test_the_start_dwell_is_seconds_at_the_sources_frame_rate(
    session, two_executions: list[Path], tmp_path: Path
) -> None:
    """The same frames stamped 30 fps instead of 10: a 0.1 s dwell is 3 start-like frames in a row, not 1, so
    the second execution starts 2 frames later (the frames are the same, so is what looks like a start)."""
    p = _curve("linear", EXECUTION)
    fast = [tmp_path / f"cam{v}.mp4" for v in range(2)]
    for v, path in enumerate(fast):  # as the two_executions fixture, stamped 30 fps
        write_video(path, [bar_frame(p[t], v, t, False) for t in range(EXECUTION)] * 2, fps=30.0)
    assert [ExecutionBoundary(dwell=0.3).dwell_frames(r) for r in (10.0, 30.0, 1.0)] == [3, 9, 1]
    boundary = ExecutionBoundary(dwell=0.1)
    at_10 = monitor(session, two_executions, executions=boundary)
    lines: list[str] = []
    at_30 = monitor(session, fast, executions=boundary, echo=lines.append)
    assert len(at_10.executions) == len(at_30.executions) == 2
    assert at_30.executions[1].start_frame == at_10.executions[1].start_frame + 2
    assert "when 3 frames in a row (0.1 s at 30 fps)" in lines[0]
    assert at_30.to_dict()["execution_boundary"] == lines[0] and lines[0] in at_30.report()
    with pytest.raises(FoldlabError, match="frame rate 0; expected frames per second > 0"):
        boundary.dwell_frames(0)


@needs_progress
def test_a_new_execution_starts_the_alarm_history_again(session, two_executions: list[Path]) -> None:
    from foldlab.alarm import session_alarm
    from foldlab.tools.sources import open_source

    alarm = session_alarm(session, 0.1)
    summary = monitor(session, two_executions, alarm=alarm, executions=ExecutionBoundary(dwell=0.3))
    start = summary.executions[1].start_frame
    # The same frames' embeddings fed to a fresh alarm stream from the second execution's first frame on.
    sources = [open_source(p) for p in two_executions]
    frames = [[s.read() for _ in range(2 * EXECUTION)] for s in sources]
    for s in sources:
        s.close()
    fresh = alarm.stream()
    expected = [fresh.update(session.embedder.embed_images(np.stack([f[t] for f in frames])))
                for t in range(start, 2 * EXECUTION)]
    np.testing.assert_allclose(summary.alarm_score[start:], expected, rtol=1e-6)
    assert summary.alarm_score[start] != pytest.approx(summary.alarm_score[start - 1], rel=1e-3)


@needs_progress
def test_without_a_boundary_the_stream_is_one_execution_and_the_second_starts_at_done(
    session, two_executions: list[Path], tmp_path: Path
) -> None:
    log = tmp_path / "monitor.csv"
    summary = monitor(session, two_executions, csv_out=log)
    (only,) = summary.executions
    assert only.start_frame == 0 and only.end_frame == 2 * EXECUTION - 1
    # The second execution's first frames read "done": the matched expert frames walk back from the end
    # (max_step 3 a frame) instead of starting again.
    assert summary.progress[EXECUTION] > 0.8 and summary.progress[EXECUTION + 1] > 0.7
    rows = list(csv.DictReader(log.open()))
    assert {r["execution"] for r in rows} == {"1"} and "start_distance" not in rows[0]
    assert "execution(s)" not in summary.report()  # the report of a plain run is as before


@needs_progress
def test_a_boundary_needs_the_first_execution_done_before_it_resets(session, tmp_path: Path) -> None:
    # An execution abandoned at 0.6, then a full one: the documented limit of the rule (no split before done).
    p = _curve("linear", EXECUTION)
    paths = [tmp_path / f"cam{v}.mp4" for v in range(2)]
    for v, path in enumerate(paths):
        write_video(path, [bar_frame(p[t], v, t, False) for t in [*range(18), *range(EXECUTION)]])
    summary = monitor(session, paths, executions=ExecutionBoundary(dwell=0.3))
    assert max(summary.progress[:18]) < 0.9 and summary.frames == 18 + EXECUTION
    assert len(summary.executions) == 1


@needs_progress
def test_the_calibration_refuses_an_embedding_that_cannot_tell_start_from_end(session) -> None:
    from foldlab.progress import ProgressEstimator

    # Experts that go out and come back: their end lies where their start does.
    t = np.linspace(0, np.pi, 20)
    expert = np.stack([np.sin(t), 0.0 * t], axis=1)[None]
    estimator = ProgressEstimator([expert, expert * 1.01])
    with pytest.raises(FoldlabError, match="not set the experts' start apart from their end.*threshold"):
        ExecutionBoundary().watch(estimator, 10.0)
    assert ExecutionBoundary(threshold=0.1).watch(estimator, 10.0).threshold == 0.1
    watch = ExecutionBoundary().watch(session.estimator, 10.0)  # the ruler's: start and end far apart
    assert np.quantile(watch.openings, 0.95) < watch.threshold < np.quantile(watch.endings, 0.05)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"done_at": 1.5}, r"done_at \(--done-at\): 1.5 is out of range; expected a progress in \(0, 1\]"),
        ({"done_at": 0}, r"done_at \(--done-at\): 0 is out of range"),
        ({"dwell": 0}, r"dwell \(--start-dwell\): 0; expected seconds > 0, e.g. 0.5"),
        ({"dwell": True}, r"dwell \(--start-dwell\): True; expected seconds > 0"),
        ({"threshold": -1.0}, r"threshold \(--start-threshold\): -1.0; expected an embedding distance > 0"),
        ({"opening": 0.9}, r"opening: 0.9 is out of range"),
    ],
)
def test_bad_boundary_options_are_clear_errors(kwargs: dict, message: str) -> None:
    with pytest.raises(FoldlabError, match=message):
        ExecutionBoundary(**kwargs)


def _cli(argv: list[str]) -> int:
    from foldlab.commands import monitor as cmd

    parser = argparse.ArgumentParser()
    cmd.configure(parser)
    return cmd.run(parser.parse_args(argv))


def test_cli_help_states_the_boundary_and_its_defaults(capsys) -> None:
    from foldlab.commands import monitor as cmd

    parser = argparse.ArgumentParser()
    cmd.configure(parser)
    text = " ".join(parser.format_help().split())
    defaults = ExecutionBoundary()
    assert "--executions" in text and "Off by default" in text
    assert f"(default: {defaults.done_at})" in text and f"(default: {defaults.dwell};" in text
    assert "every frame, however long the run" in text


def test_cli_bad_boundary_options_fail_before_the_model_loads(tmp_path: Path, capsys) -> None:
    base = ["--ckpt", str(tmp_path / "none.ckpt"), "--source", str(tmp_path / "none.mp4")]
    assert _cli([*base, "--executions", "--done-at", "2"]) == 2
    assert "--done-at): 2.0 is out of range; expected a progress in (0, 1]" in capsys.readouterr().err
    assert _cli([*base, "--executions", "--start-dwell", "0"]) == 2
    assert "--start-dwell): 0.0; expected seconds > 0" in capsys.readouterr().err
    assert _cli([*base, "--done-at", "0.8"]) == 2
    assert "--done-at applies to the execution boundary: add --executions" in capsys.readouterr().err


@needs_progress
def test_cli_executions_flag_reports_executions_in_json_and_csv(
    session, bar_data: Path, two_executions: list[Path], tmp_path: Path, capsys
) -> None:
    """The command on a real checkpoint (a tiny trained TCN): the flag reaches the monitor, whose report,
    JSON and CSV carry the executions (how many depends on that untrained embedding; a given threshold
    keeps the calibration out of it)."""
    from test_evaluate import train_tiny_checkpoint

    ckpt = train_tiny_checkpoint(bar_data, tmp_path / "tiny-ckpt")
    out = tmp_path / "out"
    argv = ["--ckpt", str(ckpt), "--source", *map(str, two_executions), "--quiet", "--out", str(out),
            "--executions", "--start-dwell", "0.3", "--start-threshold", "1e9", "--done-at", "0.05"]
    assert _cli(argv) == 0
    printed = capsys.readouterr().out
    rule = "a new execution after progress >= 0.05 when 3 frames in a row (0.3 s at 10 fps)"
    assert rule in printed
    info = json.loads((out / "monitor.json").read_text())
    rows = list(csv.DictReader((out / "monitor.csv").open()))
    assert len(rows) == info["frames"] == 2 * EXECUTION
    assert [e["execution"] for e in info["executions"]] == list(range(1, len(info["executions"]) + 1))
    assert {int(r["execution"]) for r in rows} == set(range(1, len(info["executions"]) + 1))
    assert "execution(s)" in printed

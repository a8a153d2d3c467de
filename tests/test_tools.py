"""The user tools: progress, monitor, interpret, the RL reward; each command's bad inputs."""

from __future__ import annotations

import argparse
import csv
import json
import math
from pathlib import Path

import cv2
import numpy as np
import pytest
from test_evaluate import (
    CAMERAS,
    SIZE,
    Ruler,
    _curve,
    bar_frame,
    needs_progress,
    train_tiny_checkpoint,
    write_bar_dataset,
)

from foldlab.tools.interpret import cluster_steps, project, temporal_connectivity
from foldlab.tools.progress_job import draw_progress_bar


@pytest.fixture(scope="session")
def bar_data(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_bar_dataset(tmp_path_factory.mktemp("bar-tools") / "data")


@pytest.fixture(scope="session")
def ckpt(bar_data: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    # One checkpoint for the session: train_tiny_checkpoint returns the trained one when it exists.
    return train_tiny_checkpoint(bar_data, tmp_path_factory.getbasetemp() / "tiny-ckpt")


def _run(module, argv: list[str]) -> int:
    parser = argparse.ArgumentParser()
    module.configure(parser)
    return module.run(parser.parse_args(argv))


# ----------------------------------------------------------------------------------- interpret


def test_ward_with_temporal_connectivity_recovers_the_segments() -> None:
    rng = np.random.default_rng(0)
    lengths = [8, 12, 6, 10, 9]
    centres = rng.standard_normal((5, 16)) * 3
    # Segment 4 returns to segment 0's place: without the temporal connectivity they would merge.
    centres[4] = centres[0]
    x = np.concatenate(
        [c + 0.05 * rng.standard_normal((n, 16)) for c, n in zip(centres, lengths, strict=True)]
    )
    labels = cluster_steps(x, 5)
    expected = np.repeat(np.arange(5), lengths)
    np.testing.assert_array_equal(labels, expected)  # contiguous, numbered in time order
    conn = temporal_connectivity(4).toarray()
    np.testing.assert_array_equal(conn, [[0, 1, 0, 0], [1, 0, 1, 0], [0, 1, 0, 1], [0, 0, 1, 0]])
    with pytest.raises(ValueError, match="cannot be split into 5 clusters"):
        cluster_steps(x[:3], 5)


def test_projection_shapes() -> None:
    x = np.random.default_rng(1).standard_normal((30, 8))
    assert project(x, "pca").shape == (30, 2)
    with pytest.raises(ValueError, match="accepted: 'umap', 'pca'"):
        project(x, "tsne")


@pytest.mark.slow
def test_umap_projection_is_seeded_and_keeps_neighbours_close() -> None:
    # umap-learn compiles its numba kernels on first use (~15 s of CPU): one test pays it.
    t = np.linspace(0, 1, 60)
    x = np.stack([np.cos(3 * t), np.sin(3 * t), t, t**2], axis=1)
    a, b = project(x, "umap", seed=0), project(x, "umap", seed=0)
    np.testing.assert_allclose(a, b)
    step = np.linalg.norm(np.diff(a, axis=0), axis=1).mean()
    spread = np.linalg.norm(a[:, None] - a[None], axis=-1).mean()
    assert step < spread / 3  # consecutive frames stay neighbours in the projection


@needs_progress
def test_interpret_command_writes_projection_and_cluster_figures(
    ckpt: Path, bar_data: Path, tmp_path: Path, capsys
) -> None:
    from foldlab.commands import interpret as cmd

    out = tmp_path / "interp"
    # On a demo folder (PCA here: the UMAP path is tested above, and costs a numba compilation).
    assert (
        _run(cmd, [str(bar_data / "t_unfold"), "--ckpt", str(ckpt), "--out", str(out), "--projection", "pca"])
        == 0
    )
    for name in ("t_unfold_projection.png", "t_unfold_clusters.png"):
        assert cv2.imread(str(out / name)) is not None
    info = json.loads((out / "t_unfold_clusters.json").read_text())
    assert info["method"] == "pca" and len(info["segments"]) == 5
    assert info["segments"][0]["first_frame"] == 0 and info["segments"][-1]["last_frame"] == 33
    assert "cluster 4" in capsys.readouterr().out
    # A demo id of the training dataset works too; a bad one is a clear error.
    assert _run(cmd, ["t_fake", "--ckpt", str(ckpt), "--out", str(out), "--projection", "pca"]) == 0
    assert (out / "t_fake_clusters.png").is_file()
    assert _run(cmd, ["no_such_demo", "--ckpt", str(ckpt), "--out", str(out)]) == 2
    assert "neither a file/folder nor a demo id" in capsys.readouterr().err
    assert _run(cmd, [str(bar_data / "t_fake" / "cam0.mp4"), "--ckpt", str(ckpt), "--out", str(out)]) == 2
    assert "1 camera(s)" in capsys.readouterr().err


# ----------------------------------------------------------------------------------- progress


def test_draw_progress_bar() -> None:
    frame = np.zeros((56, 100, 3), np.uint8)
    img = draw_progress_bar(frame, 0.5)
    assert img is not frame and frame.max() == 0
    row = img[56 - 2 - 4]  # inside the bar
    green = np.flatnonzero((row[:, 1] > 150) & (row[:, 0] < 100))
    assert 40 <= green.size <= 52  # half of the ~96 px wide bar


@needs_progress
def test_progress_command_on_a_demo_folder_and_on_videos(
    ckpt: Path, bar_data: Path, tmp_path: Path, capsys
) -> None:
    from foldlab.commands import progress as cmd

    out = tmp_path / "p"
    video = tmp_path / "annotated.mp4"
    assert (
        _run(
            cmd,
            [
                str(bar_data / "t_nominal_0"),
                "--ckpt",
                str(ckpt),
                "--out",
                str(out),
                "--video-out",
                str(video),
                "--max-step",
                "3",
            ],
        )
        == 0
    )
    with open(out / "t_nominal_0_progress.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 30 and set(rows[0]) == {"frame", "time_s", "progress", "true_progress"}
    assert float(rows[-1]["time_s"]) == pytest.approx(2.9)
    assert all(0.0 <= float(r["progress"]) <= 1.0 for r in rows)
    assert cv2.imread(str(out / "t_nominal_0_progress.png")) is not None
    cap = cv2.VideoCapture(str(video))
    n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
    ok, first = cap.read()
    cap.release()
    assert ok and n == 30 and first.shape[1] == 2 * SIZE  # both cameras side by side
    capsys.readouterr()
    # One video per camera, in training order, is the same recording.
    demo = bar_data / "t_nominal_0"
    assert (
        _run(
            cmd,
            [
                str(demo / "cam0.mp4"),
                str(demo / "cam1.mp4"),
                "--ckpt",
                str(ckpt),
                "--out",
                str(out),
                "--max-step",
                "3",
            ],
        )
        == 0
    )
    with open(out / "cam0_cam1_progress.csv") as f:
        again = [float(r["progress"]) for r in csv.DictReader(f)]
    np.testing.assert_allclose(again, [float(r["progress"]) for r in rows], atol=1e-6)


@needs_progress
def test_progress_command_bad_inputs(ckpt: Path, bar_data: Path, tmp_path: Path, capsys) -> None:
    from foldlab.commands import progress as cmd

    demo = bar_data / "t_nominal_0"
    base = ["--ckpt", str(ckpt), "--out", str(tmp_path)]
    # camera count differing from training: one video, two training cameras
    assert _run(cmd, [str(demo / "cam0.mp4"), *base]) == 2
    err = capsys.readouterr().err
    assert "1 video stream(s) given" in err and "cam0, cam1" in err and "--camera-names" in err
    # ... fine once the video's camera is named
    assert _run(cmd, [str(demo / "cam1.mp4"), "--camera-names", "cam1", *base]) == 0
    assert _run(cmd, [str(demo / "cam1.mp4"), "--camera-names", "top", *base]) == 2
    assert "camera(s) top not among the training cameras (cam0, cam1)" in capsys.readouterr().err
    junk = tmp_path / "broken.mp4"
    junk.write_bytes(b"\x00not a video" * 50)
    assert _run(cmd, [str(junk), str(demo / "cam1.mp4"), *base]) == 2
    assert "broken.mp4" in capsys.readouterr().err
    assert _run(cmd, [str(tmp_path / "missing.mp4"), *base]) == 2
    assert "missing.mp4: no such video" in capsys.readouterr().err
    assert _run(cmd, [str(demo), "--ckpt", str(tmp_path / "none.ckpt")]) == 2
    assert "none.ckpt: checkpoint not found" in capsys.readouterr().err


# ----------------------------------------------------------------------------------- monitor


@needs_progress
def test_monitor_streams_a_10fps_video_with_a_latency_breakdown(
    ckpt: Path, bar_data: Path, tmp_path: Path, capsys
) -> None:
    from foldlab.commands import monitor as cmd

    demo = bar_data / "t_unfold"
    summary = tmp_path / "summary.json"
    per_frame = tmp_path / "frames.csv"
    assert (
        _run(
            cmd,
            [
                "--ckpt",
                str(ckpt),
                "--source",
                str(demo / "cam0.mp4"),
                str(demo / "cam1.mp4"),
                "--csv",
                str(per_frame),
                "--json",
                str(summary),
                "--plot",
                str(tmp_path / "live.png"),
            ],
        )
        == 0
    )
    printed = capsys.readouterr().out
    assert "frame    33" in printed and "embed" in printed and "align" in printed and "fuse" in printed
    info = json.loads(summary.read_text())
    assert info["frames"] == 34 and info["source_fps"] == pytest.approx(10.0)
    for stage in ("read", "embed", "align", "fuse", "total"):
        assert info["stats_ms"][stage]["n"] == 34 and info["stats_ms"][stage]["median"] >= 0
    assert info["processing_fps"] > 0 and isinstance(info["keeps_up"], bool)
    with open(per_frame) as f:
        assert len(list(csv.DictReader(f))) == 34
    assert cv2.imread(str(tmp_path / "live.png")) is not None


@needs_progress
def test_monitor_realtime_paces_a_file_at_its_frame_rate(ckpt: Path, bar_data: Path, tmp_path: Path) -> None:
    from foldlab.session import open_session
    from foldlab.tools.monitor import monitor

    demo = bar_data / "t_fake"
    session = open_session(ckpt, streams=2, progress_bar=False)
    summary = monitor(session, [demo / "cam0.mp4", demo / "cam1.mp4"], realtime=True, max_frames=6)
    assert summary.frames == 6
    assert summary.wall_s >= 0.45  # frame 5 is due at 0.5 s at 10 fps


@needs_progress
def test_monitor_bad_inputs(ckpt: Path, bar_data: Path, tmp_path: Path, capsys) -> None:
    from foldlab.commands import monitor as cmd

    demo = bar_data / "t_fake"
    junk = tmp_path / "junk.avi"
    junk.write_bytes(b"garbage" * 100)
    assert _run(cmd, ["--ckpt", str(ckpt), "--source", str(junk)]) == 2
    assert "junk.avi: cannot read a frame" in capsys.readouterr().err
    assert _run(cmd, ["--ckpt", str(ckpt), "--source", str(demo / "cam0.mp4")]) == 2
    assert "1 video stream(s) given" in capsys.readouterr().err
    assert _run(cmd, ["--ckpt", str(ckpt), "--source", "97"]) == 2
    assert "camera 97: cannot be opened" in capsys.readouterr().err
    assert (
        _run(
            cmd,
            [
                "--ckpt",
                str(tmp_path / "gone.ckpt"),
                "--source",
                str(demo / "cam0.mp4"),
                str(demo / "cam1.mp4"),
            ],
        )
        == 2
    )
    assert "gone.ckpt: checkpoint not found" in capsys.readouterr().err


# ----------------------------------------------------------------------------------- RL reward


def _ruler_reward(bar_data: Path, tmp_path: Path, **kwargs):
    from foldlab.data import load_dataset
    from foldlab.embed import Embedder
    from foldlab.evaluate.harness import EvalOptions
    from foldlab.session import build_estimator
    from foldlab.tools.reward import ProgressReward

    index = load_dataset(bar_data)
    embedder = Embedder(Ruler(), SIZE, cache_dir=tmp_path / "cache")
    estimator = build_estimator(
        [embedder.embed_demo(d) for d in index.expert_demos()], EvalOptions(max_step=3)
    )
    return ProgressReward(embedder=embedder, estimator=estimator, camera_names=list(CAMERAS), **kwargs)


@needs_progress
def test_progress_reward_delta_and_absolute(bar_data: Path, tmp_path: Path) -> None:
    p = _curve("fold_unfold", 34)
    obs = [np.stack([bar_frame(p[t], v, t, False) for v in range(2)]) for t in range(34)]
    reward = _ruler_reward(bar_data, tmp_path)
    rewards = [reward.step(o) for o in obs]
    assert rewards[0] == 0.0  # no previous progress in a new episode
    progress_end = reward.progress
    reward.reset()
    absolute = _ruler_reward(bar_data, tmp_path, mode="absolute", scale=2.0)
    levels = [absolute.step(o) for o in obs]
    assert levels[-1] == pytest.approx(2.0 * progress_end)
    # delta rewards telescope: their sum is the progress gained over the episode
    assert sum(rewards) == pytest.approx(progress_end - levels[0] / 2.0, abs=1e-9)
    assert max(levels) / 2.0 > 0.7 and levels[-1] / 2.0 < 0.4  # it rises, then falls when unfolded
    # a dict keyed by camera name, a list, and clear errors
    reward.reset()
    assert reward.step({"cam1": obs[0][1], "cam0": obs[0][0]}) == 0.0
    assert math.isfinite(reward.step(list(obs[1])))
    from foldlab.errors import FoldlabError

    with pytest.raises(FoldlabError, match=r"2 camera image\(s\)|expects 2"):
        reward.step(obs[2][:1])
    with pytest.raises(FoldlabError, match="no image for camera"):
        reward.step({"cam0": obs[2][0]})
    with pytest.raises(FoldlabError, match="uint8 RGB"):
        reward.step(obs[2].astype(np.float32))
    with pytest.raises(FoldlabError, match="mode="):
        _ruler_reward(bar_data, tmp_path, mode="sparse")


@needs_progress
def test_gymnasium_wrapper(bar_data: Path, tmp_path: Path) -> None:
    gym = pytest.importorskip("gymnasium")
    from foldlab.tools.reward import ProgressRewardWrapper

    class BarEnv(gym.Env):
        """Action 1 widens the bar (progress), 0 waits; observations are the two cameras' frames."""

        observation_space = gym.spaces.Box(0, 255, (2, SIZE, SIZE, 3), np.uint8)
        action_space = gym.spaces.Discrete(2)

        def _obs(self):
            return np.stack([bar_frame(self.level, v, self.t, False) for v in range(2)])

        def reset(self, *, seed=None, options=None):
            super().reset(seed=seed)
            self.level, self.t = 0.0, 0
            return self._obs(), {}

        def step(self, action):
            self.level = min(1.0, round(self.level + 0.1 * int(action), 6))
            self.t += 1
            return self._obs(), -1.0, self.level >= 1.0, False, {}

    env = ProgressRewardWrapper(BarEnv(), _ruler_reward(bar_data, tmp_path))
    obs, info = env.reset()
    assert info["progress"] == pytest.approx(0.0, abs=0.1)
    total = 0.0
    for _ in range(10):
        obs, r, terminated, truncated, info = env.step(1)
        total += r
        assert info["env_reward"] == -1.0 and info["progress_reward"] == r
    assert terminated and info["progress"] > 0.8 and total == pytest.approx(info["progress"] - 0.0, abs=0.1)
    added = ProgressRewardWrapper(BarEnv(), _ruler_reward(bar_data, tmp_path), combine="add", weight=10.0)
    added.reset()
    _, r, *_, info = added.step(1)
    assert r == pytest.approx(-1.0 + 10.0 * info["progress_reward"])
    from foldlab.errors import FoldlabError

    with pytest.raises(FoldlabError, match="combine="):
        ProgressRewardWrapper(BarEnv(), _ruler_reward(bar_data, tmp_path), combine="max")


def test_reward_needs_a_model() -> None:
    from foldlab.errors import FoldlabError
    from foldlab.tools.reward import ProgressReward

    with pytest.raises(FoldlabError, match="needs ckpt=PATH"):
        ProgressReward()

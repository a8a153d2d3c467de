"""The synthetic folding-demo generator: ground truth agrees with what is drawn, layout, determinism, safety."""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from scipy.stats import spearmanr

from foldlab.data.synth import PRESETS, SCENARIOS, STEP_WEIGHTS, Preset, SynthError, generate
from foldlab.data.synth import writer as synth_writer
from foldlab.data.synth.render import CAMERAS, make_scene, render_cameras, render_world
from foldlab.data.synth.writer import Job, build_demo

# Small enough that a whole dataset (every scenario) renders in about a second.
TINY = Preset(train=3, val=1, test_nominal=1, test_per_scenario=1, size=32, frame_scale=0.25)


def _demo(scenario: str, variant: int = 0, index: int = 0, size: int = 64, frame_scale: float = 0.6):
    job = Job(index=index, demo_id="x", scenario=scenario, split="test", variant=variant, expert=False)
    return build_demo(job, seed=7, size=size, frame_scale=frame_scale)


def _masks(scene, script) -> np.ndarray:
    return np.stack(
        [render_world(scene, st, script.shoulders, with_mask=True)[1] > 0 for st in script.frames]
    )


def _phase_ends(script) -> dict[str, int]:
    """Last frame of each phase (the first run of it)."""
    ends: dict[str, int] = {}
    for t, st in enumerate(script.frames):
        ends[st.phase] = t
    return ends


def _read_video(path: Path) -> np.ndarray:
    cap = cv2.VideoCapture(str(path))
    frames = []
    while True:
        ok, frame = cap.read()
        if not ok:
            break
        frames.append(frame)
    cap.release()
    return np.stack(frames)


# -- ground truth against rendering -------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("scenario", "variant"), [("nominal", 0), ("other_order", 0), ("other_order", 1), ("two_people", 0)]
)
def test_cloth_area_falls_as_folds_progress(scenario: str, variant: int) -> None:
    scene, script, _ = _demo(scenario, variant)
    area = _masks(scene, script).sum(axis=(1, 2)).astype(float)
    prog = np.array([st.progress for st in script.frames])
    folding = [t for t, st in enumerate(script.frames) if st.phase.startswith("fold_")]
    # while a fold advances, the footprint never grows (1% slack for rasterising moved edges)
    for t in folding:
        if t > 0 and prog[t] > prog[t - 1]:
            assert area[t] <= 1.01 * area[t - 1], (scenario, t, area[t - 1], area[t])
    # every fold takes away a real share of the footprint
    ends = _phase_ends(script)
    flat = area[ends["pick_flatten"]]
    prev = flat
    for name in [p for p in dict.fromkeys(st.phase for st in script.frames) if p.startswith("fold_")]:
        assert area[ends[name]] < 0.85 * prev, (scenario, name, prev, area[ends[name]])
        prev = area[ends[name]]
    assert prev < 0.35 * flat
    after = prog >= STEP_WEIGHTS["pick_flatten"]
    assert spearmanr(prog[after], area[after])[0] < -0.8
    assert prog[-1] == pytest.approx(1.0)


def test_camera_frames_show_the_cloth_shrinking() -> None:
    """Colour-segment a plain blue shirt in every camera: its pixel count drops fold after fold."""
    scene, script, noise = _demo("nominal", size=96)
    scene.tex_front[:] = (255, 40, 40)  # BGR blue, on a grey table, with orange hands and grey sleeves
    scene.tex_back[:] = (190, 30, 30)
    scene.table[:] = 128
    scene.skin[:] = [(60, 140, 220)] * len(scene.skin)
    scene.sleeve[:] = [(90, 90, 90)] * len(scene.sleeve)
    ends = _phase_ends(script)
    counts = []
    for name in ("pick_flatten", "fold_left", "fold_right", "fold_middle"):
        img, _ = render_world(scene, script.frames[ends[name]], script.shoulders)
        frames = render_cameras(scene, img, noise)
        blue = [int(((f[..., 0].astype(int) - f[..., 1:].max(axis=2)) > 60).sum()) for f in frames]
        counts.append(blue)
    counts = np.array(counts)  # (step, camera)
    assert (counts[0] > 100).all()
    assert (counts[1:] < 0.9 * counts[:-1]).all(), counts


def test_fake_fold_moves_hands_but_not_cloth() -> None:
    for variant in (0, 1):
        scene, script, _ = _demo("fake_fold", variant)
        masks = _masks(scene, script)
        fake = [t for t, st in enumerate(script.frames) if st.phase.startswith("fake_")]
        assert fake
        assert all(np.array_equal(masks[t], masks[fake[0]]) for t in fake)
        prog = {script.frames[t].progress for t in fake}
        assert prog == {0.15 if variant == 0 else 0.40}
        hands = np.stack([script.frames[t].hands[:, :2] for t in fake])
        travel = np.linalg.norm(np.diff(hands, axis=0), axis=2).sum(axis=0)
        assert (travel > 0.5 * scene.world).all(), travel


def test_random_motion_leaves_cloth_and_progress_alone() -> None:
    scene, script, _ = _demo("random_motion", 0)
    masks = _masks(scene, script)
    assert all(np.array_equal(m, masks[0]) for m in masks)
    assert {st.progress for st in script.frames} == {0.0}
    hands = np.stack([st.hands[:, :2] for st in script.frames])
    assert (np.linalg.norm(np.diff(hands, axis=0), axis=2).sum(axis=0) > scene.world).all()
    scene, script, _ = _demo("random_motion", 1)
    start = _phase_ends(script)["pick_flatten"] + 1
    assert {st.progress for st in script.frames[start:]} == {0.15}


def test_fold_unfold_area_shrinks_then_grows() -> None:
    scene, script, _ = _demo("fold_unfold")
    area = _masks(scene, script).sum(axis=(1, 2))
    prog = np.array([st.progress for st in script.frames])
    peak = int(prog.argmax())
    assert prog[peak] - prog[-1] >= 0.5
    assert area[peak] < 0.35 * area[-1]
    # past the peak, undoing folds only ever grows the footprint
    tail = area[peak:].astype(float)
    assert (tail[1:] >= 0.99 * tail[:-1]).all(), tail
    assert spearmanr(prog[peak:], area[peak:])[0] < -0.8


def test_scenario_ground_truth() -> None:
    finals = {}
    for scenario in SCENARIOS:
        scene, script, _ = _demo(scenario, frame_scale=0.5)
        prog = np.array([st.progress for st in script.frames])
        assert ((prog >= 0) & (prog <= 1)).all(), scenario
        finals[scenario] = prog[-1]
        if scenario in (
            "nominal",
            "distractors",
            "speed",
            "two_people",
            "other_order",
            "other_shirt",
            "tiny_shirt",
        ):
            assert prog[-1] == pytest.approx(1.0), scenario
            assert (np.diff(prog) >= -1e-9).all(), scenario
        hands = script.frames[0].hands
        assert hands.shape == ((4, 3) if scenario == "two_people" else (2, 3))
    assert finals["fewer_folds"] < 0.7
    assert finals["random_motion"] == 0.0


def test_speed_scenario_has_very_fast_and_very_slow_steps() -> None:
    _, script, _ = _demo("speed", frame_scale=1.0)
    rates = {}
    for name in STEP_WEIGHTS:
        ts = [t for t, st in enumerate(script.frames) if st.phase == name]
        prog = np.array([script.frames[t].progress for t in ts])
        rising = np.diff(prog) > 1e-9
        rates[name] = STEP_WEIGHTS[name] / max(1, int(rising.sum()))
    assert max(rates.values()) / min(rates.values()) > 4, rates


def test_two_people_both_work() -> None:
    _, script, _ = _demo("two_people")
    hands = np.stack([st.hands[:, :2] for st in script.frames])
    travel = np.linalg.norm(np.diff(hands, axis=0), axis=2).sum(axis=0)
    assert (travel > 20).all(), travel
    assert any(st.grasp[2] or st.grasp[3] for st in script.frames)


def test_tiny_and_other_shirts_differ_from_training_shirts() -> None:
    flat = {}
    for scenario in ("nominal", "tiny_shirt"):
        scene, script, _ = _demo(scenario)
        masks = _masks(scene, script)
        flat[scenario] = masks[_phase_ends(script)["pick_flatten"]].sum()
    assert flat["tiny_shirt"] < 0.35 * flat["nominal"]
    seen = {
        make_scene(np.random.default_rng(i), "nominal", 48, 32).info["shirt"]["pattern"] for i in range(30)
    }
    assert seen == {"plain", "stripes", "checks"}
    other = make_scene(np.random.default_rng(0), "other_shirt", 48, 32)
    assert other.info["shirt"]["pattern"] not in seen and other.info["shirt"]["shiny"]
    busy = make_scene(np.random.default_rng(0), "distractors", 48, 32)
    assert len(busy.info["distractors"]) >= 3


# -- the dataset on disk -----------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def tiny_root(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return generate(tmp_path_factory.mktemp("synth") / "tiny", preset=TINY, seed=3, workers=2, progress=False)


def test_layout_files_are_valid(tiny_root: Path) -> None:
    splits = json.loads((tiny_root / "splits.json").read_text())
    ids = {d.name for d in tiny_root.iterdir() if d.is_dir()}
    assert sorted(splits) == ["test", "train", "val"]
    assert sum(len(v) for v in splits.values()) == len(ids) == len(set().union(*map(set, splits.values())))
    assert set().union(*map(set, splits.values())) == ids
    experts = [
        ln for ln in (tiny_root / "experts.txt").read_text().splitlines() if ln and not ln.startswith("#")
    ]
    assert len(experts) >= 3 and set(experts) <= set(splits["train"])
    scenarios = set()
    for demo in sorted(ids):
        d = tiny_root / demo
        meta = json.loads((d / "meta.json").read_text())
        assert meta["fps"] == 10 and meta["scenario"] in SCENARIOS and meta["seed"] == 3
        scenarios.add(meta["scenario"])
        if demo in splits["train"] or demo in splits["val"]:
            assert meta["scenario"] == "nominal"
        with (d / "progress.csv").open() as fh:
            rows = list(csv.reader(fh))
        assert rows[0] == ["frame", "progress", "phase"]
        assert [int(r[0]) for r in rows[1:]] == list(range(len(rows) - 1))
        prog = np.array([float(r[1]) for r in rows[1:]])
        assert ((prog >= 0) & (prog <= 1)).all()
        assert all(r[2] for r in rows[1:])
        if demo in experts:
            assert meta["clean"] and "idle" not in {r[2] for r in rows[1:]}
        for cam in CAMERAS:
            video = _read_video(d / f"{cam}.mp4")
            assert video.shape == (len(prog), 32, 32, 3), (demo, cam, video.shape)
    assert scenarios == set(SCENARIOS)


def test_dataset_reader_accepts_it(tiny_root: Path) -> None:
    from foldlab.data import load_dataset

    index = load_dataset(tiny_root)
    assert index.cameras == list(CAMERAS)
    assert len(index.split("test")) == len(SCENARIOS)
    demo = index.demos["test_fold_unfold_00"]
    assert demo.fps == 10 and demo.progress is not None and len(demo.progress) == demo.num_frames


def test_video_is_the_rendered_scene(tiny_root: Path) -> None:
    job = next(j for j in synth_writer.plan(TINY) if j.demo_id == "train_001")
    scene, script, noise = build_demo(job, 3, TINY.size, TINY.frame_scale)
    expected = []
    for st in script.frames:
        img, _ = render_world(scene, st, script.shoulders)
        expected.append(render_cameras(scene, img, noise)[1])
    video = _read_video(tiny_root / "train_001" / "cam1.mp4").astype(float)
    err = np.abs(video - np.stack(expected)).mean(axis=(1, 2, 3))
    change = np.abs(video[-1] - video[0]).mean()
    assert err.max() < 10 and change > 2 * err.max(), (err.max(), change)


def test_same_seed_same_dataset(tiny_root: Path, tmp_path: Path) -> None:
    again = generate(tmp_path / "again", preset=TINY, seed=3, workers=1, progress=False)
    other = generate(tmp_path / "other", preset=TINY, seed=4, workers=1, progress=False)
    for name in ("splits.json", "experts.txt", "synth.json"):
        assert (again / name).read_bytes() == (tiny_root / name).read_bytes()
    differs = False
    for demo in sorted(d.name for d in tiny_root.iterdir() if d.is_dir()):
        for name in ("progress.csv", "meta.json"):
            assert (again / demo / name).read_bytes() == (tiny_root / demo / name).read_bytes(), (demo, name)
        a, b = _read_video(again / demo / "cam0.mp4"), _read_video(tiny_root / demo / "cam0.mp4")
        assert np.array_equal(a, b), demo
        c = _read_video(other / demo / "cam0.mp4")
        differs |= a.shape != c.shape or not np.array_equal(a, c)
    assert differs


# -- safety and options ------------------------------------------------------------------------------------


def test_refuses_to_overwrite(tmp_path: Path) -> None:
    small = Preset(train=3, val=0, test_nominal=0, test_per_scenario=0, size=32, frame_scale=0.2)
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep me")
    with pytest.raises(SynthError, match="not empty.*--force"):
        generate(mine, preset=small, workers=1, progress=False)
    with pytest.raises(SynthError, match="no synth.json"):
        generate(mine, preset=small, workers=1, progress=False, force=True)
    assert (mine / "notes.txt").read_text() == "keep me" and len(list(mine.iterdir())) == 1

    empty = tmp_path / "data"
    empty.mkdir()  # an empty folder is fine without --force
    root = generate(empty, preset=small, seed=1, workers=1, progress=False)
    assert (root / "synth.json").is_file()
    with pytest.raises(SynthError, match="not empty"):
        generate(root, preset=small, seed=2, workers=1, progress=False)
    generate(root, preset=small, seed=2, workers=1, progress=False, force=True)
    assert json.loads((root / "synth.json").read_text())["seed"] == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == ["data", "mine"]  # no .partial / .old left


def test_failed_run_leaves_nothing(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    def broken(*args, **kwargs):
        raise RuntimeError("renderer crashed")

    monkeypatch.setattr(synth_writer, "render_demo", broken)
    with pytest.raises(RuntimeError, match="renderer crashed"):
        generate(tmp_path / "data", preset="quick", workers=1, progress=False)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"preset": "huge"}, "unknown synth preset 'huge'; accepted: quick, default"),
        ({"size": 8}, "--size must be an even integer from 32"),
        ({"size": 65}, "--size must be an even integer from 32 to 1024 pixels, got 65"),
        ({"workers": 0}, "--workers must be a positive integer"),
        ({"seed": -1}, "--seed must be a non-negative integer"),
    ],
)
def test_bad_options_are_named(tmp_path: Path, kwargs: dict, message: str) -> None:
    with pytest.raises(SynthError, match=message.replace("(", r"\(")):
        generate(tmp_path / "x", progress=False, **kwargs)
    assert not (tmp_path / "x").exists()


def test_cli_module(tmp_path: Path) -> None:
    from foldlab.commands import synth as cmd

    parser = argparse.ArgumentParser()
    cmd.configure(parser)
    args = parser.parse_args(
        [str(tmp_path / "q"), "--preset", "quick", "--size", "32", "--workers", "2", "--seed", "5"]
    )
    assert cmd.run(args) == 0
    info = json.loads((tmp_path / "q" / "synth.json").read_text())
    assert info["preset"] == "quick" and info["seed"] == 5 and info["config"]["size"] == 32
    assert info["num_demos"] == PRESETS["quick"].train + PRESETS["quick"].val + len(SCENARIOS)
    assert isinstance(cmd.HELP, str) and "\n" not in cmd.HELP
    preset_action = next(a for a in parser._actions if a.dest == "preset")
    assert list(preset_action.choices) == list(PRESETS)
    with pytest.raises(SynthError, match="not empty"):
        cmd.run(args)

"""The synthetic folding-demo generator: ground truth agrees with what is drawn, layout, determinism, safety;
the verdict rule of every case, on hand-made curves."""

from __future__ import annotations

import argparse
import csv
import json
from dataclasses import fields
from pathlib import Path

import cv2
import numpy as np
import pytest
from scipy.stats import spearmanr

from foldlab.data.synth import PRESETS, SCENARIOS, STEP_WEIGHTS, Preset, SynthError, generate
from foldlab.data.synth import writer as synth_writer
from foldlab.data.synth.looks import CAMERA, LENS_FIELDS, LOOKS, SHIFTED, TRAIN, Look
from foldlab.data.synth.render import CAMERA_SETS, CAMERAS, Scene, make_scene, render_cameras, render_world
from foldlab.data.synth.scenarios import TWO_STEP_WEIGHTS, is_off_track, off_track_mask, spans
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
    assert finals["unfinished"] < 0.7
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


def _prog(script) -> np.ndarray:
    return np.array([st.progress for st in script.frames])


def _off(script) -> np.ndarray:
    return off_track_mask(script.info, len(script.frames))


def test_empty_table_has_hands_and_nothing_else() -> None:
    for variant in (0, 1):
        scene, script, _ = _demo("empty_table", variant)
        assert not _masks(scene, script).any()  # no cloth pixel in any frame
        assert scene.info["shirt"] is None
        assert set(_prog(script)) == {0.0}
        assert _off(script).all()
        hands = np.stack([st.hands[:, :2] for st in script.frames])
        assert (np.linalg.norm(np.diff(hands, axis=0), axis=2).sum(axis=0) > 0.5 * scene.world).all()
        # the drawn frames show the hands moving over the table
        imgs = [render_world(scene, st, script.shoulders)[0] for st in script.frames[::5]]
        assert max(np.abs(a.astype(int) - imgs[0]).mean() for a in imgs) > 1


def test_diagonal_shirt_is_flattened_at_45_degrees() -> None:
    for variant, sign in ((0, 1), (1, -1)):
        scene, script, _ = _demo("diagonal", variant)
        end = _phase_ends(script)["pick_flatten"]
        angle = script.frames[end].pose[0]
        assert abs(angle - sign * np.pi / 4) < 0.2, angle
        prog = _prog(script)
        assert prog[-1] == pytest.approx(1.0) and (np.diff(prog) >= -1e-9).all()
        area = _masks(scene, script).sum(axis=(1, 2))
        assert area[_phase_ends(script)["fold_middle"]] < 0.35 * area[end]


def test_fold_redo_dips_and_recovers() -> None:
    for variant, name in ((0, "fold_right"), (1, "fold_middle")):
        scene, script, _ = _demo("fold_redo", variant)
        prog = _prog(script)
        undo = [t for t, st in enumerate(script.frames) if st.phase == f"unfold_{name}"]
        assert undo
        before, low = prog[undo[0] - 1], prog[undo[-1]]
        assert before - low == pytest.approx(STEP_WEIGHTS[name])
        assert prog[-1] == pytest.approx(1.0) and prog[undo[-1] :].max() == pytest.approx(1.0)
        area = _masks(scene, script).sum(axis=(1, 2))
        assert area[undo[-1]] > 1.15 * area[undo[0] - 1]  # undoing the fold spreads the cloth out again
        off = _off(script)
        assert off[undo].all() and off.sum() == len(undo)


def test_flatten_long_strokes_change_nothing() -> None:
    for variant in (0, 1):
        scene, script, _ = _demo("flatten_long", variant)
        flat = [t for t, st in enumerate(script.frames) if st.phase == "flatten"]
        assert len(flat) >= 0.25 * len(script.frames)
        masks = _masks(scene, script)
        prog = _prog(script)
        runs = spans([st.phase == "flatten" for st in script.frames])
        assert len(runs) == 1 + variant
        for run in runs:
            ts = range(run["start"], run["end"] + 1)
            assert len({prog[t] for t in ts}) == 1
            assert all(np.array_equal(masks[t], masks[run["start"]]) for t in ts)
        hands = np.stack([script.frames[t].hands[:, :2] for t in flat])
        assert (np.linalg.norm(np.diff(hands, axis=0), axis=2).sum(axis=0) > 0.5 * scene.world).all()
        assert prog[-1] == pytest.approx(1.0) and not _off(script).any()


def test_other_method_folds_in_the_air() -> None:
    for variant, air in ((0, ("fold_left", "fold_right")), (1, ("fold_left", "fold_right"))):
        _, script, _ = _demo("other_method", variant)
        phases = [st.phase for st in script.frames]
        for name in air:
            ts = [t for t, ph in enumerate(phases) if ph == f"air_{name}"]
            assert max(script.frames[t].pose[3] for t in ts) > 1.12  # held up, nearer the cameras
        assert "fold_middle" in phases
        prog = _prog(script)
        assert prog[-1] == pytest.approx(1.0) and (np.diff(prog) >= -1e-9).all()
        off = _off(script)
        assert off.any() and all(phases[t].startswith("air_") for t in np.flatnonzero(off))
        order = [ph for ph in dict.fromkeys(phases) if "fold" in ph]
        assert order[0] == ("air_fold_left" if variant == 0 else "fold_middle")


def test_two_steps_ends_fully_folded() -> None:
    for variant in (0, 1):
        scene, script, _ = _demo("two_steps", variant)
        assert script.weights == TWO_STEP_WEIGHTS and sum(script.weights.values()) == pytest.approx(1.0)
        prog = _prog(script)
        ends = _phase_ends(script)
        assert prog[ends["fold_half"]] == pytest.approx(0.15 + 0.375)
        assert prog[-1] == pytest.approx(1.0) and (np.diff(prog) >= -1e-9).all()
        area = _masks(scene, script).sum(axis=(1, 2))
        assert area[ends["fold_half"]] < 0.65 * area[ends["pick_flatten"]]
        assert area[ends["fold_middle"]] < 0.65 * area[ends["fold_half"]]
        assert not any(st.phase.startswith(("fold_left", "fold_right")) for st in script.frames)


def test_quality_cases_disrupt_the_result() -> None:
    final_area = {}
    for scenario in ("nominal", "quality_small", "quality_large"):
        for variant in (0, 1):
            scene, script, _ = _demo(scenario, variant, index=3)
            prog = _prog(script)
            quality = script.info["quality"]
            assert prog[-1] == pytest.approx(quality)
            assert quality == {"nominal": 1.0, "quality_small": 0.95, "quality_large": 0.825}[scenario]
            if scenario != "nominal":
                step = script.info["disrupted"]["step"]
                assert (
                    step
                    == {
                        ("quality_small", 0): "fold_middle",
                        ("quality_small", 1): "fold_left",
                        ("quality_large", 0): "fold_left",
                        ("quality_large", 1): "fold_middle",
                    }[(scenario, variant)]
                )
            ends = _phase_ends(script)
            last_fold = max(t for ph, t in ends.items() if ph.endswith("fold_middle"))
            final_area[scenario, variant] = _masks(scene, script)[last_fold]
            off = _off(script)
            assert off.any() == (scenario == "quality_large")
    for variant in (0, 1):
        nominal = final_area["nominal", variant]
        for scenario in ("quality_small", "quality_large"):
            mask = final_area[scenario, variant]
            iou = (mask & nominal).sum() / (mask | nominal).sum()
            assert iou < (0.95 if scenario == "quality_small" else 0.8), (scenario, variant, iou)
        assert final_area["quality_large", variant].sum() > 1.15 * nominal.sum()


def test_unseen_location_is_never_drawn_in_training() -> None:
    train = [make_scene(np.random.default_rng(i), "nominal", 48, 32) for i in range(30)]
    unseen = [make_scene(np.random.default_rng(i), "unseen_location", 48, 32) for i in range(5)]
    assert {s.info["table"] for s in train} == set(TRAIN.tables)
    assert {s.info["table"] for s in unseen} == {"tiles"} and "tiles" not in TRAIN.tables
    for s in train:
        assert "cast_bgr" not in s.info["lighting"] and "lamp_strength" not in s.info["lighting"]
        assert TRAIN.light[0] <= s.info["lighting"]["level"] <= TRAIN.light[1]
    for s in unseen:
        assert max(abs(c - 1.0) for c in s.info["lighting"]["cast_bgr"]) >= SHIFTED.cast[0]
        assert s.info["lighting"]["level"] < TRAIN.light[0] and s.info["shirt"]["outline"] == "tee"
        assert max(g[16, 16].max() for g in s.gains) < min(t.gains[0][16, 16].min() for t in train)


def test_shifted_look_lies_outside_every_training_range() -> None:
    for f in fields(Look):
        a, b = getattr(TRAIN, f.name), getattr(SHIFTED, f.name)
        if f.name == "name" or f.name in LENS_FIELDS:  # the camera look's effects: off in both
            continue
        if isinstance(a, tuple) and a and isinstance(a[0], float) and a != (0.0, 0.0):
            assert b[0] > a[1] or b[1] < a[0], (f.name, a, b)  # disjoint ranges
        else:
            assert a != b and not set(np.atleast_1d(a)) & set(np.atleast_1d(b)), (f.name, a, b)
    train = [make_scene(np.random.default_rng(i), "nominal", 96, 64) for i in range(3)]
    shifted = [make_scene(np.random.default_rng(i), "nominal", 96, 64, SHIFTED) for i in range(3)]
    for s in shifted:
        assert s.info["look"] == "shifted" and s.info["table"] == "tiles" and s.soft
        assert SHIFTED.shirt_scale[0] <= s.info["shirt"]["scale"] <= SHIFTED.shirt_scale[1]
        hsv = cv2.cvtColor(np.uint8([[s.info["shirt"]["color_bgr"]]]), cv2.COLOR_BGR2HSV)[0, 0]
        assert hsv[2] <= SHIFTED.shirt_value[1] + 2 and hsv[2] < TRAIN.shirt_value[0]
        assert s.shape.style == "long" and len(s.shape.polygon()) > len(train[0].shape.polygon())
    # every shifted camera maps the table somewhere no training camera does
    for k in range(len(CAMERAS)):
        for t in train:
            assert (
                np.abs(
                    shifted[0].homographies[k] / shifted[0].homographies[k][2, 2]
                    - t.homographies[k] / t.homographies[k][2, 2]
                ).max()
                > 0.2
            )


def test_shifted_preset_is_a_full_dataset(tmp_path: Path) -> None:
    from foldlab.data import load_dataset

    shifted = PRESETS["shifted"]
    assert shifted.look == "shifted"
    assert shifted.size > max(p.size for k, p in PRESETS.items() if k != "shifted")
    small = Preset(3, 1, test_nominal=1, test_per_scenario=0, size=48, frame_scale=0.2, look="shifted")
    root = generate(tmp_path / "s", preset=small, seed=1, workers=1, progress=False)
    index = load_dataset(root)
    assert len(index.split("test")) == 1 and index.experts
    for demo in index.demos.values():
        assert demo.meta["look"] == "shifted" and demo.meta["shirt"]["soft"] and demo.progress is not None
    with pytest.raises(SynthError, match="look must be one of train, shifted"):
        generate(tmp_path / "bad", preset=Preset(1, 0, 0, 0, 32, 0.2, look="moon"), progress=False)


def test_camera_look_is_the_training_scene_through_other_cameras() -> None:
    for f in fields(Look):
        if f.name in LENS_FIELDS:
            assert getattr(CAMERA, f.name)[1] > 0, f.name  # every lens effect is on
        elif f.name not in ("name", "cameras"):
            assert getattr(CAMERA, f.name) == getattr(TRAIN, f.name), f.name
    assert CAMERA.lens and not TRAIN.lens and not SHIFTED.lens
    assert CAMERA.cameras not in (TRAIN.cameras, SHIFTED.cameras) and CAMERA.cameras in CAMERA_SETS
    for i in range(3):
        train = make_scene(np.random.default_rng(i), "nominal", 96, 64)
        cam = make_scene(np.random.default_rng(i), "nominal", 96, 64, CAMERA)
        assert train.lens is None and cam.lens is not None and cam.info["look"] == "camera"
        # the same draws give the same shirt and table: only the cameras differ
        assert cam.info["shirt"] == train.info["shirt"] and cam.info["table"] == train.info["table"]
        lens = cam.info["lens"]
        drawn = (
            ("defocus_px", CAMERA.defocus, 64),
            ("shake_px", CAMERA.shake, 64),
            ("motion_blur", CAMERA.motion_blur, 1),
            ("jpeg_quality", CAMERA.jpeg, 1),
        )
        for key, (lo, hi), scale in drawn:
            assert all(lo * scale - 1e-3 <= v <= hi * scale + 1e-3 for v in lens[key]), (key, lens[key])
        for k in range(len(CAMERAS)):  # every camera maps the table somewhere no training camera does
            h, t = cam.homographies[k], train.homographies[k]
            assert np.abs(h / h[2, 2] - t / t[2, 2]).max() > 0.2
    unseen = make_scene(np.random.default_rng(0), "unseen_location", 96, 64, CAMERA)
    assert unseen.info["look"] == "camera+unseen_location" and unseen.info["table"] == "tiles"
    assert unseen.lens is not None and unseen.info["camera_set"] == CAMERA.cameras


def _lens_scene(**effects: float) -> Scene:
    """A camera-look scene with only ``effects`` on (defocus, keep, shake, drift in px or shares; jpeg), and
    no sensor noise or flicker, so that what a frame shows is the effect alone."""
    scene = make_scene(np.random.default_rng(0), "nominal", 96, 64, CAMERA)
    assert scene.lens is not None
    n = len(CAMERAS)
    for name in ("defocus", "keep", "shake", "drift"):
        setattr(scene.lens, name, [float(effects.get(name, 0.0))] * n)
    scene.lens.jpeg = [int(effects.get("jpeg", 0))] * n
    scene._noise = np.zeros((128, 128, 3), np.float32)
    scene.flicker = 0.0
    return scene


def _frames(scene: Scene, worlds: list[np.ndarray]) -> list[np.ndarray]:
    rng = np.random.default_rng(1)
    return [render_cameras(scene, w, rng)[0].astype(np.float32) for w in worlds]


def test_camera_look_blurs_smears_shakes_drifts_and_compresses() -> None:
    scene = _lens_scene()
    state = build_demo(Job(0, "d", "nominal", "train", 0, True), 0, 64, 0.5, 1.5, "camera")[1]
    world, _ = render_world(scene, state.frames[0], state.shoulders)
    sharp = _frames(scene, [world, world])
    assert np.array_equal(sharp[0], sharp[1])  # with every effect off, a still scene gives still frames

    def detail(img: np.ndarray) -> float:
        return float(cv2.Laplacian(img, cv2.CV_32F).var())

    assert detail(_frames(_lens_scene(defocus=1.5), [world])[0]) < 0.5 * detail(sharp[0])
    # motion blur: a white square appearing is half there in the frame that keeps half the last exposure
    lit = world.copy()
    lit[40:60, 40:60] = 255
    now = _frames(_lens_scene(), [lit])[0]
    smeared = _frames(_lens_scene(keep=0.5), [world, lit])[1]
    assert np.abs(smeared - (0.5 * sharp[0] + 0.5 * now)).max() <= 2.0
    assert np.abs(now - sharp[0]).max() > 100  # (the square does show)
    shaken = _frames(_lens_scene(shake=2.0), [world] * 4)
    assert min(np.abs(a - b).mean() for a, b in zip(shaken, shaken[1:], strict=False)) > 1.0
    jpeg = _frames(_lens_scene(jpeg=20), [world])[0]
    assert 0.5 < np.abs(jpeg - sharp[0]).mean() < 10
    level = np.array([f.mean() for f in _frames(_lens_scene(drift=0.1), [world] * 80)])
    rel = level / level.mean() - 1
    assert rel.std() > 0.01 and np.corrcoef(rel[:-1], rel[1:])[0, 1] > 0.7  # a slow wander, not a flicker


def test_camera_preset_is_a_full_dataset(tmp_path: Path) -> None:
    from foldlab.data import load_dataset

    assert PRESETS["camera"].look == "camera"
    small = Preset(3, 1, test_nominal=1, test_per_scenario=0, size=48, frame_scale=0.2, look="camera")
    index = load_dataset(generate(tmp_path / "c", preset=small, seed=1, workers=1, progress=False))
    for demo in index.demos.values():
        assert demo.meta["look"] == "camera" and demo.meta["camera_set"] == "low"
        lens = {"defocus_px", "motion_blur", "shake_px", "exposure_drift", "jpeg_quality"}
        assert set(demo.meta["lens"]) == lens


def test_off_track_follows_the_phases() -> None:
    assert is_off_track("empty_table", "idle") and not is_off_track("nominal", "idle")
    off = ("wander", "fake_fold_left", "unfold_fold_middle", "miss_fold_left", "air_fold_right", "fold_half")
    for phase in off:
        assert is_off_track("nominal", phase), phase
    for phase in ("pick_flatten", "fold_left", "flatten", "put_down", "idle"):
        assert not is_off_track("fold_redo", phase), phase
    assert spans([False, True, True, False, True]) == [{"start": 1, "end": 2}, {"start": 4, "end": 4}]
    assert off_track_mask({"off_track": [{"start": 1, "end": 2}]}, 4).tolist() == [False, True, True, False]
    assert off_track_mask({}, 4) is None
    for scenario in ("random_motion", "fake_fold", "nominal"):
        _, script, _ = _demo(scenario)
        want = [is_off_track(scenario, st.phase) for st in script.frames]
        assert _off(script).tolist() == want
        assert any(want) == (scenario != "nominal")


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
        # meta.json carries the result's quality and the off-track frames, which agree with the phases
        assert 0 < meta["quality"] <= 1 and meta["final_progress"] == pytest.approx(prog[-1], abs=1e-6)
        off = off_track_mask(meta, len(prog))
        assert off.tolist() == [is_off_track(meta["scenario"], r[2]) for r in rows[1:]]
        assert meta["look"] == ("unseen_location" if meta["scenario"] == "unseen_location" else "train")
        assert sum(meta["step_weights"].values()) == pytest.approx(1.0)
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
        ({"train": 0}, "--train must be an integer from 1 to 10000 demos, got 0"),
        ({"val": 2.5}, "--val must be an integer from 0 to 10000 demos, got 2.5"),
    ],
)
def test_bad_options_are_named(tmp_path: Path, kwargs: dict, message: str) -> None:
    with pytest.raises(SynthError, match=message.replace("(", r"\(")):
        generate(tmp_path / "x", progress=False, **kwargs)
    assert not (tmp_path / "x").exists()


def _synth_cli(*argv: str) -> tuple[argparse.ArgumentParser, argparse.Namespace, int]:
    """``foldlab synth ARGV`` through the command module: its parser, the parsed args and the return code."""
    from foldlab.commands import synth as cmd

    parser = argparse.ArgumentParser()
    cmd.configure(parser)
    args = parser.parse_args(list(argv))
    return parser, args, cmd.run(args)


def test_cli_module(tmp_path: Path) -> None:
    from foldlab.commands import synth as cmd

    parser, args, rc = _synth_cli(
        str(tmp_path / "q"), "--preset", "quick", "--size", "32", "--workers", "2", "--seed", "5"
    )
    assert rc == 0
    info = json.loads((tmp_path / "q" / "synth.json").read_text())
    assert info["preset"] == "quick" and info["seed"] == 5 and info["config"]["size"] == 32
    assert info["num_demos"] == PRESETS["quick"].train + PRESETS["quick"].val + len(SCENARIOS)
    assert isinstance(cmd.HELP, str) and "\n" not in cmd.HELP
    preset_action = next(a for a in parser._actions if a.dest == "preset")
    assert list(preset_action.choices) == list(PRESETS)
    look_action = next(a for a in parser._actions if a.dest == "look")
    assert list(look_action.choices) == list(LOOKS)
    with pytest.raises(SynthError, match="not empty"):
        cmd.run(args)


def test_demo_counts_override_the_preset(tmp_path: Path) -> None:
    """``--train``/``--val`` make a set of any look to train on; the test split stays the preset's."""
    from foldlab.data import load_dataset

    _, _, rc = _synth_cli(
        str(tmp_path / "q"), "--preset", "quick", "--size", "32", "--train", "5", "--val", "0"
    )
    assert rc == 0
    index = load_dataset(tmp_path / "q")
    assert len(index.split("train")) == 5 and index.split("val") == []
    assert len(index.split("test")) == len(SCENARIOS)  # quick: one per scenario, as without the options
    assert len(index.experts) == 3  # at least 3 experts, the first training demos
    info = json.loads((tmp_path / "q" / "synth.json").read_text())
    assert info["config"]["train"] == 5 and info["config"]["val"] == 0


def test_look_overrides_the_preset(tmp_path: Path) -> None:
    """``--look`` draws a preset's demos from another look: here the camera look's two halves."""
    from foldlab.data import load_dataset

    for look, camera_set, lens in (("camera_views", "low", False), ("camera_lens", "train", True)):
        _, _, rc = _synth_cli(
            str(tmp_path / look), "--preset", "quick", "--size", "32", "--train", "3", "--val", "0",
            "--workers", "1", "--look", look,
        )
        assert rc == 0
        assert json.loads((tmp_path / look / "synth.json").read_text())["config"]["look"] == look
        for demo in load_dataset(tmp_path / look).demos.values():
            assert demo.meta["look"].startswith(look) and demo.meta["camera_set"] == camera_set
            assert ("lens" in demo.meta) == lens
    with pytest.raises(SynthError, match="--look must be one of train, shifted, camera"):
        generate(tmp_path / "bad", preset="quick", look="moon", progress=False)


# -- the verdict rule of every case, on hand-made curves ----------------------------------------------------


def _judge(scenario: str, pred: np.ndarray, true: np.ndarray) -> str:
    from foldlab.evaluate import metrics, verdicts

    time = np.linspace(0.0, 1.0, len(true))
    return verdicts.verdict(
        scenario, metrics.progress_metrics(pred, true), metrics.progress_metrics(time, true)
    ).status


def test_every_case_has_a_rule_and_the_papers_sentence() -> None:
    from foldlab.data.synth.cases import CASES
    from foldlab.evaluate import verdicts

    assert SCENARIOS == tuple(c.name for c in CASES)
    for scenario in SCENARIOS:
        rule = verdicts.rule_for(scenario)
        assert rule in verdicts.RULE_TEXT and rule != "none", scenario
        assert verdicts.CASE_PAPER[scenario], scenario
    assert verdicts.rule_for("fewer_folds") == verdicts.rule_for("unfinished") == "partial"
    assert verdicts.rule_for("other_order") == verdicts.rule_for("other_method") == "method"
    assert verdicts.rule_for("two_steps") == "late" and verdicts.rule_for("empty_table") == "empty"


def test_empty_table_rule_allows_a_passing_rise() -> None:
    n = 60
    true = np.zeros(n)
    bump = 0.3 * np.sin(np.linspace(0, np.pi, n)) ** 2  # the hands' trajectory recognised, then dropped
    assert _judge("empty_table", bump, true) == "pass"
    assert _judge("empty_table", np.r_[bump[: n // 2], np.full(n - n // 2, 0.3)], true) == "fail"


def test_variation_rules_follow_the_truth() -> None:
    n = 80
    t = np.linspace(0, 1, n)
    dip = np.minimum(1.0, 1.25 * t) - 0.25 * np.exp(-(((t - 0.6) / 0.06) ** 2))  # undo and redo
    for scenario in ("fold_redo", "diagonal", "flatten_long"):
        assert _judge(scenario, dip + 0.01, dip) == "pass"
        assert _judge(scenario, t, dip) == "fail"  # counting frames is not enough


def test_other_method_rule_allows_a_sudden_drop() -> None:
    n = 80
    true = np.linspace(0, 1, n)
    pred = true.copy()
    pred[40:48] -= 0.4  # the "unfolded square" drop of Fig. 11a
    for scenario in ("other_method", "other_order"):
        assert _judge(scenario, pred, true) == "pass"
        assert _judge(scenario, np.minimum(true, 0.7), true) == "fail"  # never reaches the maximum


def test_two_steps_rule_accepts_late_detection() -> None:
    n = 60
    true = np.minimum(1.0, np.linspace(0, 1.2, n))
    late = np.r_[np.full(n - 6, 0.2), np.ones(6)]
    assert _judge("two_steps", late, true) == "pass"
    assert _judge("two_steps", np.full(n, 0.2), true) == "fail"


def test_quality_rules_rank_final_progress() -> None:
    from foldlab.evaluate import metrics, verdicts

    n = 50
    rows = {}
    cases = (("nominal", 1.0, 0.98), ("quality_small", 0.95, 0.93), ("quality_large", 0.825, 0.8))
    for scenario, q, pred_end in cases:
        true = np.minimum(q, np.linspace(0, 1.1, n))
        pred = np.minimum(pred_end, np.linspace(0, 1.1, n))
        m = metrics.progress_metrics(pred, true)
        if scenario != "nominal":
            assert verdicts.verdict(scenario, m).status == "pass"
        rows[scenario] = {**m, "final_progress": float(pred[-3:].mean())}
    assert verdicts.cross_verdicts(rows)["quality_rank"].status == "pass"
    rows["quality_small"]["final_progress"] = 0.99  # the small disruption not picked up, as in the paper
    v = verdicts.cross_verdicts(rows)["quality_rank"]
    assert v.status == "fail" and "large < small < nominal" in v.reasons[0]
    assert verdicts.cross_verdicts({"nominal": rows["nominal"]}) == {}
    del rows["nominal"]["final_progress"]
    assert verdicts.cross_verdicts(rows)["quality_rank"].status == "n/a"
    true = np.minimum(0.825, np.linspace(0, 1.1, n))
    assert _judge("quality_large", np.minimum(1.0, np.linspace(0, 1.1, n)), true) == "fail"

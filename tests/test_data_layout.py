"""The DATA.md reader and the folding-dataset layout: what loads, and the error every bad input gets."""

from __future__ import annotations

import json
import shutil
import warnings
from pathlib import Path

import cv2
import numpy as np
import pytest
from conftest import CAMERA_COLOURS, frame_level, tiny_frame, write_tiny_dataset, write_video

from foldlab.data import (
    DatasetError,
    DatasetWarning,
    count_frames,
    load_dataset,
    read_demo_folder,
    read_frames,
    read_recording,
    write_experts,
)
from foldlab.data.folding import NO_PHASE, phases_from_changes


@pytest.fixture
def data(tiny_dataset: Path, tmp_path: Path) -> Path:
    """A writable copy of the tiny dataset."""
    return Path(shutil.copytree(tiny_dataset, tmp_path / "data"))


def snapshot(root: Path) -> dict[str, tuple[int, int]]:
    return {str(p): (p.stat().st_size, p.stat().st_mtime_ns) for p in sorted(root.rglob("*"))}


# ------------------------------------------------------------------------------------------ what loads


def test_tiny_dataset_loads(tiny_dataset: Path) -> None:
    index = load_dataset(tiny_dataset)
    assert list(index.demos) == [f"demo_{k:03d}" for k in range(6)]
    assert index.cameras == ["cam0", "cam1", "cam2"]
    demo = index.demos["demo_002"]
    assert list(demo.cameras) == index.cameras and demo.cameras["cam1"].name == "cam1.mp4"
    assert demo.num_frames == 20 and demo.fps == 10.0
    assert demo.meta["operator"] == "op0" and demo.meta["scenario"] == "nominal"  # unknown keys kept
    assert demo.progress is not None and demo.progress.dtype == np.float64 and demo.progress.shape == (20,)
    assert demo.progress[0] == 0.0 and demo.progress[-1] == 1.0
    assert demo.phase[:10] == ["grasp"] * 10 and demo.phase[10:] == ["fold"] * 10
    # Drawn splits: a partition of the demos; drawn experts: 5% of train, at least one, inside train.
    all_ids = sum(index.splits.values(), [])
    assert sorted(all_ids) == sorted(index.demos) and len(set(all_ids)) == 6
    assert all(index.splits[s] for s in ("train", "val", "test"))
    assert len(index.experts) == 1 and index.experts[0] in index.splits["train"]
    assert index.experts_drawn and index.splits_drawn
    assert [d.id for d in index.split("val")] == index.splits["val"]


def test_frame_folders_without_splits_experts_or_meta(tmp_path: Path) -> None:
    root = write_tiny_dataset(tmp_path / "d", n_demos=4, cameras=("left", "right"), num_frames=7, size=24,
                              ext="png", meta=False, progress=False)
    with pytest.raises(DatasetError, match="fps"):  # no meta.json, no container: the config must say
        load_dataset(root)
    index = load_dataset(root, fps=5)
    assert index.cameras == ["left", "right"]
    demo = index.demos["demo_001"]
    assert demo.num_frames == 7 and demo.fps == 5.0 and demo.progress is None and demo.meta == {}
    frames = read_frames(demo.cameras["right"])
    assert frames.dtype == np.uint8 and frames.shape == (7, 24, 24, 3)
    # PNG is lossless: exactly the written frames, in RGB order (camera 1's colour is green).
    np.testing.assert_array_equal(frames, np.stack([tiny_frame(t, 1, 24, 1) for t in range(7)]))
    assert tuple(frames[0, -1, 0]) == CAMERA_COLOURS[1]
    assert index.experts and index.experts[0] in index.splits["train"]


def test_read_frames_video_rgb_resize_and_indices(tiny_dataset: Path) -> None:
    src = tiny_dataset / "demo_000" / "cam0.mp4"
    frames = read_frames(src)
    assert frames.shape == (20, 32, 32, 3) and frames.dtype == np.uint8
    top = frames[:, :12].reshape(20, -1).mean(axis=1)
    np.testing.assert_allclose(top, [frame_level(t) for t in range(20)], atol=6)
    bottom = frames[:, 20:, 20:].reshape(20, -1, 3).mean(axis=1)
    assert np.all(np.abs(bottom - np.array(CAMERA_COLOURS[0])) < 12)  # red: RGB, not BGR
    small = read_frames(src, size=8)
    assert small.shape == (20, 8, 8, 3)
    picked = read_frames(src, indices=[17, 2, 3, 12])
    np.testing.assert_array_equal(picked, frames[[17, 2, 3, 12]])


def test_count_frames_does_not_trust_a_lying_header(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    noise = [rng.integers(0, 255, (32, 32, 3), np.uint8) for _ in range(20)]
    full = write_video(tmp_path / "full.avi", noise)
    data = full.read_bytes()
    cut = tmp_path / "cut.avi"
    cut.write_bytes(data[: int(len(data) * 0.6)])  # the header still claims 20 frames
    cap = cv2.VideoCapture(str(cut))
    claimed = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
    cap.release()
    decoded = len(read_frames(cut))
    assert claimed == 20 and 0 < decoded < 20
    assert count_frames(cut) == decoded
    assert count_frames(full) == 20


def test_fps_from_container_when_no_meta(tmp_path: Path) -> None:
    root = write_tiny_dataset(tmp_path / "d", n_demos=3, num_frames=6, fps=15, meta=False, progress=False)
    assert load_dataset(root, fps=99).demos["demo_000"].fps == 15.0  # container before config
    (root / "demo_000" / "meta.json").write_text('{"fps": 7.5}')
    assert load_dataset(root, fps=99).demos["demo_000"].fps == 7.5  # meta.json first


def test_one_or_two_frames_difference_is_trimmed_with_a_warning(data: Path) -> None:
    cam = data / "demo_001" / "cam2.mp4"
    write_video(cam, [tiny_frame(t, 2, 32, 1) for t in range(22)])
    with pytest.warns(DatasetWarning, match="trimmed to 20"):
        index = load_dataset(data)
    demo = index.demos["demo_001"]
    assert demo.num_frames == 20 and demo.progress.shape == (20,)
    assert read_frames(demo.cameras["cam2"], num_frames=demo.num_frames).shape[0] == 20


def test_larger_frame_difference_is_an_error_naming_demo_and_counts(data: Path) -> None:
    write_video(data / "demo_001" / "cam2.mp4", [tiny_frame(t, 2) for t in range(26)])
    with pytest.raises(DatasetError, match="demo_001") as e:
        load_dataset(data)
    assert "cam2=26" in str(e.value) and "cam0=20" in str(e.value)


def test_splits_and_experts_files_are_used(data: Path) -> None:
    splits = {"train": ["demo_000", "demo_001", "demo_002"], "val": ["demo_003"],
              "test": ["demo_004", "demo_005"]}
    (data / "splits.json").write_text(json.dumps(splits))
    (data / "experts.txt").write_text("# chosen by hand\ndemo_002  # clean run\n\ndemo_000\n")
    index = load_dataset(data)
    assert index.splits == splits
    assert index.experts == ["demo_002", "demo_000"] and not index.experts_drawn and not index.splits_drawn


def test_drawn_split_is_seeded_and_keeps_listed_experts_in_train(tmp_path: Path) -> None:
    root = write_tiny_dataset(tmp_path / "d", n_demos=12, cameras=("a", "b"), num_frames=4, size=16,
                              ext="png", meta=False, progress=False)
    draws = [load_dataset(root, fps=10, seed=s).splits for s in range(4)]
    assert load_dataset(root, fps=10, seed=1).splits == draws[1]
    assert len({json.dumps(d) for d in draws}) > 1
    assert [len(draws[0][k]) for k in ("train", "val", "test")] == [10, 1, 1]
    (root / "experts.txt").write_text("demo_005\ndemo_007\n")
    for s in range(4):
        index = load_dataset(root, fps=10, seed=s, split_fractions=(0.5, 0.25, 0.25))
        assert {"demo_005", "demo_007"} <= set(index.splits["train"])


def test_write_experts_roundtrip_and_never_into_the_dataset(data: Path, tmp_path: Path) -> None:
    index = load_dataset(data, seed=3)
    out = write_experts(index, tmp_path / "run" / "experts.txt")
    assert "seed 3" in out.read_text()
    shutil.copy(out, data / "experts.txt")
    assert load_dataset(data, seed=0).experts == index.experts
    with pytest.raises(DatasetError, match="dataset folder"):
        write_experts(index, data / "experts2.txt")


def test_loading_never_writes_into_the_dataset(tiny_dataset: Path) -> None:
    from foldlab.data import FrameCache

    before = snapshot(tiny_dataset)
    index = load_dataset(tiny_dataset)
    FrameCache(index, 16).prepare(progress=False)
    assert snapshot(tiny_dataset) == before


def test_read_demo_folder_reads_one_demo_as_load_dataset_does(tiny_dataset: Path) -> None:
    demo = read_demo_folder(tiny_dataset / "demo_002")
    ref = load_dataset(tiny_dataset).demos["demo_002"]
    assert demo.id == "demo_002" and demo.cameras == ref.cameras and demo.num_frames == ref.num_frames
    assert demo.fps == 10.0 and demo.meta == ref.meta and demo.phase == ref.phase
    np.testing.assert_array_equal(demo.progress, ref.progress)


def test_read_demo_folder_trims_small_gaps_and_refuses_large_ones(data: Path) -> None:
    write_video(data / "demo_001" / "cam2.mp4", [tiny_frame(t, 2, 32, 1) for t in range(21)])
    with pytest.warns(DatasetWarning, match="trimmed to 20"):
        assert read_demo_folder(data / "demo_001").num_frames == 20
    write_video(data / "demo_001" / "cam2.mp4", [tiny_frame(t, 2, 32, 1) for t in range(25)])
    with pytest.raises(DatasetError, match="demo_001") as e:
        read_demo_folder(data / "demo_001")
    assert "cam2=25" in str(e.value) and "cam0=20" in str(e.value)


def test_read_demo_folder_fps_order_and_missing_rate(tmp_path: Path) -> None:
    root = write_tiny_dataset(tmp_path / "v", n_demos=1, num_frames=5, fps=15, meta=False, progress=False)
    assert read_demo_folder(root / "demo_000", fps=99).fps == 15.0  # container before the argument
    root = write_tiny_dataset(tmp_path / "f", n_demos=1, num_frames=5, ext="png", meta=False, progress=False)
    assert read_demo_folder(root / "demo_000", fps=4).fps == 4.0
    with pytest.raises(DatasetError, match=r"demo_000.*frame rate unknown"):
        read_demo_folder(root / "demo_000")
    (root / "demo_000" / "meta.json").write_text('{"fps": 12}')
    assert read_demo_folder(root / "demo_000", fps=4).fps == 12.0  # meta.json first
    with pytest.raises(DatasetError, match="does not exist"):
        read_demo_folder(tmp_path / "nowhere")
    (tmp_path / "bare").mkdir()
    with pytest.raises(DatasetError, match=r"bare.*without cameras"):
        read_demo_folder(tmp_path / "bare")


def test_read_recording_one_file_per_camera_applies_the_same_rules(data: Path, tmp_path: Path) -> None:
    d = data / "demo_003"
    write_video(d / "cam2.mp4", [tiny_frame(t, 2, 32, 3) for t in range(22)], fps=15)
    with pytest.warns(DatasetWarning) as caught:
        demo = read_recording({"top": d / "cam2.mp4", "side": d / "cam0.mp4"}, fps=99)
    messages = " | ".join(str(w.message) for w in caught)
    assert "trimmed to 20" in messages and "different frame rates" in messages
    assert list(demo.cameras) == ["top", "side"] and demo.num_frames == 20 and demo.id == "cam2"
    assert demo.fps == 10.0 and demo.progress is None  # the lowest container rate, before the argument
    root = write_tiny_dataset(tmp_path / "f", n_demos=1, num_frames=5, ext="png", meta=False, progress=False)
    with pytest.raises(DatasetError, match=r"cam0.*frame rate unknown"):
        read_recording({"a": root / "demo_000" / "cam0"})
    assert read_recording({"a": root / "demo_000" / "cam0"}, name="x", fps=4).fps == 4.0
    write_video(d / "cam1.mp4", [tiny_frame(t, 1) for t in range(9)])
    with pytest.raises(DatasetError, match=r"cam1=9"):
        read_recording({"cam0": d / "cam0.mp4", "cam1": d / "cam1.mp4"})


# ------------------------------------------------------------------------------------------ bad inputs


def test_unreadable_video(data: Path) -> None:
    (data / "demo_003" / "cam1.mp4").write_bytes(b"this is not a video" * 10)
    with pytest.raises(DatasetError, match=r"demo_003[/\\]cam1\.mp4"):
        load_dataset(data)


def test_empty_video(data: Path) -> None:
    path = data / "demo_002" / "cam0.mp4"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 10, (32, 32))
    writer.release()  # a container with no frames
    with pytest.raises(DatasetError, match=r"demo_002[/\\]cam0\.mp4"):
        load_dataset(data)


def test_empty_frame_folder(data: Path) -> None:
    (data / "demo_002" / "cam1.mp4").unlink()
    (data / "demo_002" / "cam1").mkdir()
    with pytest.raises(DatasetError, match=r"demo_002[/\\]cam1.*empty"):
        load_dataset(data)


def test_camera_missing_in_one_demo(data: Path) -> None:
    (data / "demo_004" / "cam2.mp4").unlink()
    with pytest.raises(DatasetError, match=r"demo_004.*'cam2'"):
        load_dataset(data)


def test_demo_folder_without_cameras(data: Path) -> None:
    for cam in (data / "demo_003").glob("*.mp4"):
        cam.unlink()
    with pytest.raises(DatasetError, match=r"demo_003.*without cameras"):
        load_dataset(data)


def test_progress_with_wrong_length(data: Path) -> None:
    path = data / "demo_001" / "progress.csv"
    path.write_text("\n".join(path.read_text().splitlines()[:-4]) + "\n")
    with pytest.raises(DatasetError, match=r"demo_001[/\\]progress\.csv.*16 rows"):
        load_dataset(data)


def test_progress_outside_unit_interval(data: Path) -> None:
    path = data / "demo_005" / "progress.csv"
    lines = path.read_text().splitlines()
    lines[6] = "5,1.3,grasp"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(DatasetError, match=r"demo_005[/\\]progress\.csv, line 7.*outside \[0, 1\]"):
        load_dataset(data)


def test_progress_with_bad_header(data: Path) -> None:
    path = data / "demo_000" / "progress.csv"
    path.write_text(path.read_text().replace("frame,progress", "t,p", 1))
    with pytest.raises(DatasetError, match=r"progress\.csv.*header"):
        load_dataset(data)


def test_unknown_expert_id(data: Path) -> None:
    (data / "experts.txt").write_text("demo_001\ndemo_01\n")
    with pytest.raises(DatasetError, match=r"experts\.txt.*'demo_01'.*did you mean"):
        load_dataset(data)


def test_split_naming_an_unknown_demo(data: Path) -> None:
    (data / "splits.json").write_text(json.dumps({"train": ["demo_000", "demo_999"], "val": [], "test": []}))
    with pytest.raises(DatasetError, match=r"splits\.json.*'demo_999'"):
        load_dataset(data)


def test_demo_in_two_splits(data: Path) -> None:
    (data / "splits.json").write_text(json.dumps({"train": ["demo_000", "demo_001"], "val": ["demo_001"]}))
    with pytest.raises(DatasetError, match=r"splits\.json.*'demo_001'.*'train' and 'val'"):
        load_dataset(data)


def test_meta_that_is_not_json(data: Path) -> None:
    (data / "demo_003" / "meta.json").write_text("{fps: 10")
    with pytest.raises(DatasetError, match=r"demo_003[/\\]meta\.json"):
        load_dataset(data)


def test_missing_root_and_empty_root(tmp_path: Path) -> None:
    with pytest.raises(DatasetError, match="does not exist"):
        load_dataset(tmp_path / "nowhere")
    (tmp_path / "empty" / "not_a_demo").mkdir(parents=True)
    with pytest.raises(DatasetError, match="no demos found"):
        load_dataset(tmp_path / "empty")


def test_bad_split_fractions(tiny_dataset: Path) -> None:
    with pytest.raises(DatasetError, match="split_fractions"):
        load_dataset(tiny_dataset, split_fractions=(0.8, 0.3, 0.1))


def _break_progress_rows(d: Path) -> None:
    path = d / "demo_001" / "progress.csv"
    path.write_text("\n".join(path.read_text().splitlines()[:-4]) + "\n")


def _break_progress_value(d: Path) -> None:
    path = d / "demo_005" / "progress.csv"
    lines = path.read_text().splitlines()
    lines[6] = "5,-0.2,grasp"
    path.write_text("\n".join(lines) + "\n")


def _empty_video(d: Path) -> None:
    cv2.VideoWriter(str(d / "demo_002" / "cam0.mp4"), cv2.VideoWriter_fourcc(*"mp4v"), 10, (32, 32)).release()


BAD_INPUTS = {  # DATA.md's list: what breaks, and the file the one-line error must name
    "unreadable video": (
        lambda d: (d / "demo_003" / "cam1.mp4").write_bytes(b"junk" * 40), "demo_003/cam1.mp4"),
    "empty video": (_empty_video, "demo_002/cam0.mp4"),
    "missing camera": (lambda d: (d / "demo_004" / "cam2.mp4").unlink(), "demo_004"),
    "progress length": (_break_progress_rows, "demo_001/progress.csv"),
    "progress outside [0, 1]": (_break_progress_value, "demo_005/progress.csv"),
    "unknown expert": (lambda d: (d / "experts.txt").write_text("demo_009\n"), "experts.txt"),
    "split names unknown demo": (
        lambda d: (d / "splits.json").write_text('{"train": ["demo_000", "nope"]}'), "splits.json"),
    "demo in two splits": (
        lambda d: (d / "splits.json").write_text('{"train": ["demo_000"], "test": ["demo_000"]}'),
        "splits.json"),
}


@pytest.mark.parametrize("case", list(BAD_INPUTS))
def test_bad_input_is_one_line_naming_the_file_and_the_dataset_is_untouched(data: Path, case: str) -> None:
    breaks, names = BAD_INPUTS[case]
    breaks(data)
    before = snapshot(data)
    with pytest.raises(DatasetError) as e:
        load_dataset(data)
    message = str(e.value)
    assert "\n" not in message and names in message.replace("\\", "/"), message
    if case == "progress outside [0, 1]":
        assert "outside [0, 1]" in message
    assert snapshot(data) == before


def test_read_demo_folder_never_writes_into_the_folder(tiny_dataset: Path) -> None:
    before = snapshot(tiny_dataset)
    read_demo_folder(tiny_dataset / "demo_000")
    assert snapshot(tiny_dataset) == before


def test_format_round_trips(tmp_path: Path) -> None:
    from foldlab.data.format import format_id_list, format_progress_csv, read_id_list, read_progress

    (tmp_path / "progress.csv").write_text(format_progress_csv([0.0, 0.25, 1.0], ["a", "a", "b"]))
    progress, phase = read_progress(tmp_path / "progress.csv", 3)
    assert progress.tolist() == [0.0, 0.25, 1.0] and phase == ["a", "a", "b"]
    (tmp_path / "p2.csv").write_text(format_progress_csv([0.5]))
    assert read_progress(tmp_path / "p2.csv", 1)[1] is None
    (tmp_path / "experts.txt").write_text(format_id_list(["x", "y"], comment="chosen"))
    assert read_id_list(tmp_path / "experts.txt") == ["x", "y"]


def test_layouts_table_dispatches_and_unknown_layout_lists_them(data: Path, monkeypatch) -> None:
    from foldlab.data import LAYOUTS
    from foldlab.data.dataset import Layout

    with pytest.raises(DatasetError, match="accepted: 'auto', 'foldlab', 'folding'"):
        load_dataset(data, layout="bogus")
    read = LAYOUTS["foldlab"].read
    mine = Layout(lambda root, fps=None: read(root, fps=fps), lambda root: (root / "demo_000").is_dir(), "t")
    monkeypatch.setitem(LAYOUTS, "mine", mine)
    assert load_dataset(data).layout == "mine"  # "auto": the first layout that detects the root


# ------------------------------------------------------------------------------------------ folding layout


def write_folding(root: Path, n_demos: int = 3, num_frames: int = 16) -> Path:
    """A small hand-made copy of the public folding dataset's layout."""
    # unsorted, and "12" < "3" as text
    changes = {"0": "grasp", "3": "flatten", "12": "fold_middle", "7": "fold_left"}
    for k in range(n_demos):
        d = root / f"{k:05d}"
        for v, view in enumerate(("left", "middle", "right")):
            (d / view / "rgb").mkdir(parents=True)
            (d / view / "depth").mkdir()
            (d / view / "pose.json").write_text("{}")
            for t in range(num_frames):
                img = cv2.cvtColor(tiny_frame(t, v, 20, k), cv2.COLOR_RGB2BGR)
                cv2.imwrite(str(d / view / "rgb" / f"{t:04d}.png"), img)
                cv2.imwrite(str(d / view / "depth" / f"{t:04d}.png"), img[..., 0])
        ann = {"nb_frames": num_frames, "nb_folds": {"7": 1, "12": 2}, "subtask_changes": changes,
               "textile": "shirt_red", "method": "standard"}
        (d / "annotations.json").write_text(json.dumps(ann))
    return root


def test_folding_layout_is_detected_and_read(tmp_path: Path) -> None:
    root = write_folding(tmp_path / "folding")
    with pytest.raises(DatasetError, match="frame rate"):
        load_dataset(root)
    index = load_dataset(root, fps=10)
    assert index.layout == "folding" and index.cameras == ["left", "middle", "right"]
    demo = index.demos["00001"]
    assert demo.num_frames == 16 and demo.fps == 10.0 and demo.meta["textile"] == "shirt_red"
    assert demo.cameras["middle"] == root / "00001" / "middle" / "rgb"
    expected = ["grasp"] * 3 + ["flatten"] * 4 + ["fold_left"] * 5 + ["fold_middle"] * 4
    assert demo.phase == expected
    frames = read_frames(demo.cameras["right"])
    np.testing.assert_array_equal(frames[5], tiny_frame(5, 2, 20, 1))


def test_folding_phase_before_first_change_and_bad_keys() -> None:
    assert phases_from_changes({"2": "a", "10": "b"}, 4) == [NO_PHASE, NO_PHASE, "a", "a"]
    with pytest.raises(DatasetError, match="annotations.json"):
        phases_from_changes({"two": "a"}, 4)


def test_folding_nb_frames_far_from_disk_is_an_error(tmp_path: Path) -> None:
    root = write_folding(tmp_path / "folding", n_demos=2)
    path = root / "00000" / "annotations.json"
    ann = json.loads(path.read_text())
    ann["nb_frames"] = 40
    path.write_text(json.dumps(ann))
    with pytest.raises(DatasetError, match=r"00000[/\\]annotations\.json.*nb_frames=40"):
        load_dataset(root, fps=10, layout="folding")


def test_warnings_are_not_raised_on_a_clean_dataset(tiny_dataset: Path) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error", DatasetWarning)
        load_dataset(tiny_dataset)

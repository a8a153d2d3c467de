"""The monitor's frame sources: real video files and frame folders with a corrupt frame, a camera that
stalls (a generator that blocks), and the monitor loop surviving both (reported, counted, never silent)."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from conftest import tiny_frame, write_video

from foldlab.progress import ProgressEstimator
from foldlab.tools.sources import (
    STALLED_STATUS,
    CameraSet,
    CorruptFrame,
    FrameSource,
    IterSource,
    LoopSource,
    SourceStalled,
    frame_problem,
    open_source,
)

N = 12  # frames per test video


def _frames(camera: int, n: int = N) -> list[np.ndarray]:
    return [tiny_frame(t, camera) for t in range(n)]


def _corrupt_avi(path: Path, bad: int, n: int = N) -> Path:
    """An MJPG .avi whose frame ``bad`` has its JPEG data wiped (OpenCV fails to decode it, then goes on)."""
    write_video(path, _frames(1, n))
    data = bytearray(path.read_bytes())
    starts = [i for i in range(len(data) - 2) if data[i : i + 3] == b"\xff\xd8\xff"]
    assert len(starts) == n, f"expected one JPEG per frame in {path}, found {len(starts)}"
    data[starts[bad] + 2 : starts[bad + 1] - 8] = bytes(starts[bad + 1] - 8 - starts[bad] - 2)
    path.write_bytes(bytes(data))
    return path


def _level(frame: np.ndarray) -> float:
    return float(frame[:8].mean())  # the top half's grey level identifies the frame (tiny_frame)


class _Stall:
    """A generator source that delivers ``good`` frames, then blocks until ``release`` (or ``hold`` s)."""

    def __init__(self, good: int, hold: float = 30.0, then: int = 0) -> None:
        self.release = threading.Event()
        self.good, self.hold, self.then = good, hold, then

    def frames(self) -> Iterator[np.ndarray]:
        for t in range(self.good):
            yield tiny_frame(t, 2)
        self.release.wait(self.hold)
        for t in range(self.good, self.good + self.then):
            yield tiny_frame(t, 2)


# -------------------------------------------------------------------------------------- sources


def test_frame_source_reads_a_video_to_its_end(tmp_path: Path) -> None:
    src = FrameSource(write_video(tmp_path / "cam0.mp4", _frames(0)))
    assert src.fps == pytest.approx(10.0) and src.name == "cam0" and not src.live
    first = src.peek()
    frames = [src.read() for _ in range(N)]
    assert frames[0] is first and all(f.shape == (32, 32, 3) and f.dtype == np.uint8 for f in frames)
    assert src.read() is None and src.index == N
    src.close()
    from foldlab.tools.monitor import FrameSource as FromMonitor  # the old import path

    assert FromMonitor is FrameSource


def test_a_corrupt_video_frame_is_reported_and_the_file_goes_on(tmp_path: Path) -> None:
    src = FrameSource(_corrupt_avi(tmp_path / "cam1.avi", bad=5))
    got = []
    for i in range(N):
        try:
            got.append(_level(src.read()))
        except CorruptFrame as exc:
            assert (exc.index, exc.reason) == (i, "cannot be decoded") and i == 5
            got.append(None)
    assert src.read() is None and got.count(None) == 1 and got[6] > got[4]
    src.close()


def test_a_frame_folder_with_a_truncated_image(tmp_path: Path) -> None:
    import cv2

    folder = tmp_path / "cam0"
    folder.mkdir()
    for t, f in enumerate(_frames(0, 4)):
        cv2.imwrite(str(folder / f"{t:04d}.png"), f[..., ::-1])
    (folder / "0002.png").write_bytes((folder / "0002.png").read_bytes()[:40])
    src = FrameSource(folder)
    assert src.read() is not None and src.read() is not None
    with pytest.raises(CorruptFrame, match="0002.png cannot be read") as info:
        src.read()
    assert info.value.index == 2 and src.read() is not None and src.read() is None


def test_frame_problems() -> None:
    ok = np.zeros((4, 4, 3), np.uint8)
    assert frame_problem(ok) is None
    assert frame_problem(np.full((4, 4, 3), np.nan, np.float32)) == "all NaN"
    assert "shape (4, 4)" in frame_problem(np.zeros((4, 4), np.uint8))
    assert "dtype float64" in frame_problem(np.zeros((4, 4, 3)))
    assert "not an image array" in frame_problem(b"jpeg")


def test_open_source_passes_a_source_object_through_and_loops_a_recording(tmp_path: Path) -> None:
    it = IterSource(iter(_frames(0, 2)), name="sim")
    assert open_source(it) is it
    loop = LoopSource(write_video(tmp_path / "cam0.mp4", _frames(0, 5)), frames=13)
    levels = [_level(loop.read()) for _ in range(13)]
    assert loop.read() is None and loop.passes == 3
    assert levels[0] == pytest.approx(levels[5], abs=6) == pytest.approx(levels[10], abs=6)
    loop.close()


# -------------------------------------------------------------------------------------- CameraSet


def test_corrupt_frames_are_replaced_by_the_previous_frame_and_counted(tmp_path: Path) -> None:
    warnings: list[str] = []
    good = FrameSource(write_video(tmp_path / "cam0.mp4", _frames(0)))
    bad = FrameSource(_corrupt_avi(tmp_path / "cam1.avi", bad=5))
    nan = np.full((32, 32, 3), np.nan, np.float32)
    sim = IterSource([*_frames(2, 3), nan, np.zeros((32, 32), np.uint8), *_frames(2, N)[5:]], name="sim")
    cams = CameraSet([good, bad, sim], ["cam0", "cam1", "cam2"], timeout=2.0, warn=warnings.append)
    sets = []
    while (views := cams.read()) is not None:
        sets.append(views)
    cams.close()
    assert len(sets) == N and cams.stopped is None and cams.skipped == 0
    assert cams.corrupt == {"cam2": 2, "cam1": 1} and cams.replaced == 3
    assert _level(sets[5][1]) == pytest.approx(_level(sets[4][1]))  # cam1's frame 5: its frame 4 again
    assert sets[3][2] is sets[2][2] and sets[4][2] is sets[2][2]  # cam2's frames 3, 4: its frame 2
    assert "camera cam1: frame 5 corrupt (cannot be decoded), replaced by its frame 4" in warnings
    assert "camera cam2: frame 3 corrupt (all NaN), replaced by its frame 2" in warnings
    assert any(w.startswith("camera cam2: frame 4 corrupt (shape (32, 32)") for w in warnings)


def test_a_corrupt_first_frame_skips_that_frame_of_every_camera() -> None:
    warnings: list[str] = []
    a = IterSource([CorruptFrame("cannot be decoded"), *_frames(0, 3)], name="a")
    b = IterSource(_frames(1, 4), name="b")
    cams = CameraSet([a, b], timeout=None, warn=warnings.append)
    sets = []
    while (views := cams.read()) is not None:
        sets.append(views)
    assert len(sets) == 3 and cams.skipped == 1 and cams.corrupt == {"a": 1}
    assert _level(sets[0][1]) == _level(tiny_frame(1, 1))  # b's frame 0 was skipped with a's
    assert warnings == [
        "camera a: frame 0 corrupt (cannot be decoded), skipped with the other cameras' frame"]


def test_a_camera_sending_only_corrupt_frames_is_given_up_on() -> None:
    warnings: list[str] = []
    junk = IterSource([tiny_frame(0, 0)] + [np.zeros((2, 2), np.uint8)] * 50, name="junk")
    cams = CameraSet([junk], timeout=1.0, corrupt_limit=20, report_every=10, warn=warnings.append)
    n = 0
    while cams.read() is not None:
        n += 1
    assert n == 20 and cams.corrupt == {"junk": 20}
    assert "20 corrupt frames in a row" in cams.stopped and warnings[-1] == cams.stopped
    assert len(warnings) == 5 + 1 + 1  # the first five, the 10th, then the give-up line


def test_a_stalled_camera_is_reported_waited_for_and_given_up_on() -> None:
    warnings: list[str] = []
    stall = _Stall(good=3)
    fine = IterSource(_frames(0, 100), name="fine")
    cams = CameraSet([fine, IterSource(stall.frames(), name="slow")], ["cam0", "cam1"], timeout=0.2,
                     retries=2, warn=warnings.append)
    try:
        start = time.perf_counter()
        sets = []
        while (views := cams.read()) is not None:
            sets.append(views)
        waited = time.perf_counter() - start
    finally:
        stall.release.set()
        cams.close()
    assert len(sets) == 3 and 0.55 < waited < 5.0
    assert warnings[0].startswith("camera cam1: no frame for 0.2 s (frame 3), waiting (1 of 2)")
    assert warnings[1].startswith("camera cam1: no frame for 0.4 s (frame 3), waiting (2 of 2)")
    assert cams.stopped.startswith("camera cam1 (slow): no frame for 0.6 s at frame 3 (3 waits of 0.2 s)")
    assert cams.read() is None  # given up on for good


def test_a_camera_that_comes_back_in_time_goes_on() -> None:
    warnings: list[str] = []
    stall = _Stall(good=2, hold=0.5, then=3)
    cams = CameraSet([IterSource(stall.frames(), name="cam")], timeout=0.2, retries=5, warn=warnings.append)
    sets = []
    while (views := cams.read()) is not None:
        sets.append(views)
    cams.close()
    assert len(sets) == 5 and cams.stopped is None
    assert 2 <= sum("waiting" in w for w in warnings) <= 5  # 2 on an idle machine (at 0.2 and 0.4 s)
    last = warnings[-1]
    assert last.startswith("camera cam: frame 2 came after ") and last.endswith(" s; going on")
    assert CameraSet([], timeout=1.0).timeout == 1.0
    with pytest.raises(Exception, match="frame timeout: 0 s"):
        CameraSet([], timeout=0)


# -------------------------------------------------------------------------------------- the monitor loop


class _ColourEmbedder:
    """Mean colour of a frame as its embedding: the real monitor loop without a checkpoint."""

    def embed_images(self, images: np.ndarray) -> np.ndarray:
        assert images.dtype == np.uint8 and images.ndim == 4
        return images.reshape(len(images), -1, 3).mean(axis=1).astype(np.float32) / 255.0


class _Session:
    def __init__(self, cameras: list[str]) -> None:
        v = len(cameras)
        expert = np.stack([[tiny_frame(t, c).reshape(-1, 3).mean(0) / 255.0 for t in range(N)]
                           for c in range(v)])
        self.estimator = ProgressEstimator([expert])
        self.embedder = _ColourEmbedder()
        self.cameras = cameras

    def stream(self):
        return self.estimator.stream()


def test_monitor_survives_a_corrupt_frame_and_ends_cleanly_when_a_camera_stalls(tmp_path: Path,
                                                                                capsys) -> None:
    from foldlab.tools.monitor import monitor

    stall = _Stall(good=8)
    sources = [write_video(tmp_path / "cam0.mp4", _frames(0)), _corrupt_avi(tmp_path / "cam1.avi", bad=4),
               IterSource(stall.frames(), name="live")]
    try:
        summary = monitor(_Session(["cam0", "cam1", "cam2"]), sources, frame_timeout=0.2, frame_retries=1,
                          csv_out=tmp_path / "m.csv")
    finally:
        stall.release.set()
    err = capsys.readouterr().err
    assert summary.frames == 8 and summary.corrupt_frames == {"cam1": 1} and summary.status == STALLED_STATUS
    assert "camera cam1: frame 4 corrupt (cannot be decoded), replaced by its frame 3" in err
    assert "camera cam2: no frame for 0.2 s (frame 8), waiting (1 of 1)" in err
    assert summary.stopped.startswith("camera cam2 (live): no frame for 0.4 s at frame 8")
    report = summary.report()
    assert "corrupt frames: cam1 1" in report and "STOPPED EARLY: camera cam2" in report
    assert summary.to_dict()["stopped"] == summary.stopped
    assert len((tmp_path / "m.csv").read_text().splitlines()) == 1 + 8
    assert np.all(np.diff(summary.progress) >= -1e-9)  # a repeated frame holds the progress, never jumps back


def test_monitor_stalled_before_the_first_frame_is_one_error() -> None:
    from foldlab.tools.monitor import monitor

    stall = _Stall(good=0)
    try:
        with pytest.raises(SourceStalled, match="camera cam0 .* no frame for 0.2 s at frame 0"):
            monitor(_Session(["cam0"]), [IterSource(stall.frames(), name="dead")], frame_timeout=0.1,
                    frame_retries=1)
    finally:
        stall.release.set()

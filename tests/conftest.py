"""Shared fixtures.

- ``tiny_dataset``: a DATA.md dataset of real mp4 videos (6 demos, 3 cameras, 20 frames of 32x32 at 10 fps,
  meta.json and progress.csv with phases; no splits.json or experts.txt, so both are drawn). Made once per
  session: treat it as read-only, copy it (``shutil.copytree``) to break it.
- ``make_dataset``: the writer behind it, ``make_dataset(root, **options) -> root`` (see
  :func:`write_tiny_dataset`), for a dataset of your own shape.
- Every test gets its own ``$FOLDLAB_CACHE`` (a temporary folder) so that no test writes to ~/.cache.

Frame content: the top half of frame t of every camera is grey level :func:`frame_level` (t), the bottom
half a colour per camera, so a decoded frame can be identified (mp4 is lossy: compare with a tolerance of ~6).
"""

from __future__ import annotations

import csv
import json
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

import cv2
import lightning.pytorch  # noqa: F401  (see below)
import numpy as np
import pytest

# lightning is imported here so that its log handlers write to the real stderr: imported first inside a test,
# they would keep that test's captured stream and fail once it is closed (test_monitor, then cli_errors).

CAMERA_COLOURS = [(200, 40, 40), (40, 200, 40), (40, 40, 200), (200, 200, 40)]  # RGB


def frame_level(t: int) -> int:
    """Grey level of the top half of frame ``t`` in datasets written by :func:`write_tiny_dataset`."""
    return 10 + (11 * t) % 240


def tiny_frame(t: int, camera: int, size: int = 32, demo: int = 0) -> np.ndarray:
    """Frame ``t`` of camera number ``camera`` (RGB uint8 (size, size, 3))."""
    img = np.empty((size, size, 3), np.uint8)
    img[: size // 2] = frame_level(t)
    img[size // 2 :] = CAMERA_COLOURS[camera % len(CAMERA_COLOURS)]
    # A small square that moves with time and whose column depends on the demo: content, not just colour.
    x = (2 * t + 5 * demo) % (size - 4)
    img[size // 2 + 2 : size // 2 + 6, x : x + 4] = 255
    return img


def write_video(path: Path, frames: Sequence[np.ndarray], fps: float = 10.0) -> Path:
    """Write RGB frames to ``path`` with OpenCV (mp4v in .mp4/.mov/.mkv, MJPG in .avi)."""
    fourcc = cv2.VideoWriter_fourcc(*("MJPG" if path.suffix == ".avi" else "mp4v"))
    h, w = frames[0].shape[:2]
    writer = cv2.VideoWriter(str(path), fourcc, fps, (w, h))
    assert writer.isOpened(), f"OpenCV cannot write {path}"
    for f in frames:
        writer.write(cv2.cvtColor(f, cv2.COLOR_RGB2BGR))
    writer.release()
    return path


def write_tiny_dataset(
    root: Path,
    n_demos: int = 6,
    cameras: Sequence[str] = ("cam0", "cam1", "cam2"),
    num_frames: int | Sequence[int] = 20,
    size: int = 32,
    fps: float = 10.0,
    ext: str = ".mp4",
    meta: bool = True,
    progress: bool = True,
) -> Path:
    """Write a DATA.md dataset at ``root``: demos ``demo_000``..., one video (``ext``) or, with ``ext="png"``,
    one frame folder per camera. ``num_frames`` may differ per demo. Returns ``root``."""
    root = Path(root)
    counts = [num_frames] * n_demos if isinstance(num_frames, int) else list(num_frames)
    for k in range(n_demos):
        d = root / f"demo_{k:03d}"
        d.mkdir(parents=True, exist_ok=True)
        n = counts[k]
        for v, cam in enumerate(cameras):
            frames = [tiny_frame(t, v, size, k) for t in range(n)]
            if ext in ("png", "jpg"):
                (d / cam).mkdir(exist_ok=True)
                for t, f in enumerate(frames):
                    cv2.imwrite(str(d / cam / f"{t:06d}.{ext}"), cv2.cvtColor(f, cv2.COLOR_RGB2BGR))
            else:
                write_video(d / f"{cam}{ext}", frames, fps)
        if meta:
            info = {"fps": fps, "scenario": "nominal", "operator": f"op{k % 2}"}
            (d / "meta.json").write_text(json.dumps(info))
        if progress:
            with open(d / "progress.csv", "w", newline="") as f:
                w = csv.writer(f)
                w.writerow(["frame", "progress", "phase"])
                for t in range(n):
                    w.writerow([t, f"{t / (n - 1):.6f}", "grasp" if t < n // 2 else "fold"])
    return root


@pytest.fixture(autouse=True)
def _isolated_frame_cache(tmp_path_factory: pytest.TempPathFactory, monkeypatch: pytest.MonkeyPatch) -> Path:
    """Each test caches frames in a fresh folder, never in the user's ~/.cache/foldlab."""
    cache = tmp_path_factory.mktemp("foldlab-cache")
    monkeypatch.setenv("FOLDLAB_CACHE", str(cache))
    return cache


@pytest.fixture(autouse=True, scope="module")
def _one_torch_thread() -> Iterator[None]:
    """Torch on one thread in tests: with two cores shared by pytest and its subprocesses, torch's
    intra-op threads thrash (training steps ran 7x slower here)."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture(scope="session")
def tiny_dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Root of a tiny read-only DATA.md dataset of real mp4 videos (see the module docstring)."""
    return write_tiny_dataset(tmp_path_factory.mktemp("tiny") / "data")


@pytest.fixture
def make_dataset() -> Callable[..., Path]:
    """The dataset writer, ``make_dataset(root, **options) -> root`` (see :func:`write_tiny_dataset`)."""
    return write_tiny_dataset

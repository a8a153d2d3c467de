"""``foldlab progress``: the progress of one recording, frame by frame.

Input: one video (or frame folder) per camera, or a demo folder in the DATA.md layout. Output: a CSV
(``frame,time_s,progress`` and ``true_progress`` when the demo has ``progress.csv``), a plot of progress
over time with the frames at the biggest changes shown (paper Fig. 7) and, on request, the video with a
progress bar drawn on it.
"""

from __future__ import annotations

import csv
import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from foldlab.errors import FoldlabError

__all__ = ["ProgressResult", "draw_progress_bar", "progress_of", "resolve_inputs", "write_progress_video"]


@dataclass
class Recording:
    """The input streams of one recording: camera name -> video file or frame folder."""

    name: str
    sources: dict[str, Path]
    num_frames: int
    fps: float
    progress: np.ndarray | None = None


@dataclass
class ProgressResult:
    """What ``progress_of`` computed and wrote."""

    progress: np.ndarray  # (T,)
    fps: float
    files: dict[str, Path] = field(default_factory=dict)
    cameras: list[str] = field(default_factory=list)


def resolve_inputs(inputs: Sequence[str | Path], fps: float | None = None) -> Recording:
    """Turn the command line's inputs into a :class:`Recording`.

    One folder holding videos or frame folders is a demo folder (DATA.md); otherwise each input is one
    camera (a video file or a folder of frames). Cameras whose lengths differ are trimmed to the shortest.
    """
    from foldlab.data.layout import (
        FRAME_EXTENSIONS,
        VIDEO_EXTENSIONS,
        DatasetError,
        count_frames,
        frame_files,
    )

    paths = [Path(p).expanduser() for p in inputs]
    if not paths:
        raise FoldlabError("no input: give one video per camera, or a demo folder")
    for p in paths:
        if not p.exists():
            raise FileNotFoundError(f"{p}: no such video, frame folder or demo folder")
    progress = None
    demo_dir: Path | None = None
    if len(paths) == 1 and paths[0].is_dir() and not frame_files(paths[0]):
        demo_dir = paths[0]
        sources = {}
        for child in sorted(demo_dir.iterdir()):
            if child.is_file() and child.suffix.lower() in VIDEO_EXTENSIONS:
                sources[child.stem] = child
            elif child.is_dir() and frame_files(child):
                sources[child.name] = child
        if not sources:
            raise DatasetError(
                f"{demo_dir}: a demo folder needs one video ({', '.join(VIDEO_EXTENSIONS)}) or frame folder "
                f"({', '.join(FRAME_EXTENSIONS)} files) per camera; found none"
            )
        name = demo_dir.name
    else:
        sources = {}
        for p in paths:
            key = p.stem if p.is_file() else p.name
            if key in sources:
                key = f"{key}_{len(sources)}"
            sources[key] = p
        name = paths[0].stem if len(paths) == 1 else "_".join(p.stem for p in paths[:3])
    counts = {cam: count_frames(src) for cam, src in sources.items()}
    for cam, n in counts.items():
        if n == 0:
            raise DatasetError(f"{sources[cam]}: no frames could be decoded (empty or unreadable video)")
    n = min(counts.values())
    if max(counts.values()) != n:
        warnings.warn(f"cameras differ in length ({counts}); trimmed to {n} frames", stacklevel=2)
    rate = fps or _fps_of(demo_dir, sources) or 10.0
    if demo_dir is not None and (demo_dir / "progress.csv").is_file():
        from foldlab.data.layout import read_progress

        try:
            progress, _ = read_progress(demo_dir / "progress.csv", n, max(counts.values()))
        except DatasetError as exc:
            warnings.warn(f"progress.csv ignored: {exc}", stacklevel=2)
    return Recording(name, sources, n, rate, progress)


def _fps_of(demo_dir: Path | None, sources: dict[str, Path]) -> float | None:
    import json

    import cv2

    if demo_dir is not None and (demo_dir / "meta.json").is_file():
        try:
            fps = json.loads((demo_dir / "meta.json").read_text()).get("fps")
            if fps:
                return float(fps)
        except (ValueError, AttributeError):
            pass
    for src in sources.values():
        if src.is_file():
            cap = cv2.VideoCapture(str(src))
            fps = cap.get(cv2.CAP_PROP_FPS)
            cap.release()
            if math.isfinite(fps) and 0 < fps <= 1000:
                return float(fps)
    return None


def progress_of(
    session: Any,
    recording: Recording,
    out: str | Path,
    *,
    n_points: int = 5,
    video_out: str | Path | None = None,
) -> ProgressResult:
    """Score ``recording`` with ``session`` (:func:`foldlab.tools.open_session`); write
    ``<name>_progress.csv``, ``<name>_progress.png`` and, with ``video_out``, the annotated video."""
    from foldlab.data import read_frames
    from foldlab.evaluate.plots import choose_points, plot_progress

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    size = session.embedder.image_size
    frames = np.stack([read_frames(src, size, num_frames=recording.num_frames) for src in recording.sources.values()])
    emb = session.embedder.embed_frames(frames)
    pred = np.asarray(session.estimator.score(emb), dtype=np.float64)
    T, fps = recording.num_frames, recording.fps
    files: dict[str, Path] = {}

    csv_path = out / f"{recording.name}_progress.csv"
    with open(csv_path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["frame", "time_s", "progress"] + (["true_progress"] if recording.progress is not None else []))
        for t in range(T):
            row = [t, f"{t / fps:.4f}", f"{pred[t]:.6f}"]
            if recording.progress is not None:
                row.append(f"{recording.progress[t]:.6f}")
            w.writerow(row)
    files["csv"] = csv_path

    points = choose_points(pred, n_points, mode="changes")
    first = next(iter(recording.sources.values()))
    thumbs = read_frames(first, indices=points)
    shown = np.zeros((T, *thumbs.shape[1:]), np.uint8)
    shown[points] = thumbs
    files["plot"] = plot_progress(
        out / f"{recording.name}_progress.png", pred, recording.progress, frames=shown, points=points, fps=fps,
        title=f"{recording.name}: progress (frames at the biggest changes)",
    )
    if video_out is not None:
        files["video"] = write_progress_video(video_out, list(recording.sources.values()), pred, fps, T)
    return ProgressResult(pred, fps, files, list(recording.sources))


def draw_progress_bar(frame: np.ndarray, progress: float, label: str | None = None) -> np.ndarray:
    """Draw a horizontal progress bar with its percentage along the bottom of an RGB frame (a copy)."""
    import cv2

    img = np.ascontiguousarray(frame).copy()
    h, w = img.shape[:2]
    bar_h = max(8, h // 14)
    margin = max(2, w // 60)
    y0, y1 = h - bar_h - margin, h - margin
    x0, x1 = margin, w - margin
    p = float(np.clip(progress, 0.0, 1.0)) if math.isfinite(progress) else 0.0
    cv2.rectangle(img, (x0, y0), (x1, y1), (40, 40, 40), thickness=-1)
    cv2.rectangle(img, (x0, y0), (x0 + int(round(p * (x1 - x0))), y1), (60, 200, 60), thickness=-1)
    cv2.rectangle(img, (x0, y0), (x1, y1), (255, 255, 255), thickness=1)
    text = label if label is not None else f"progress {100 * p:.0f}%"
    scale = max(0.3, bar_h / 22)
    cv2.putText(img, text, (x0 + 3, y0 - 4), cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 255), 1, cv2.LINE_AA)
    return img


def write_progress_video(
    path: str | Path, sources: Sequence[Path], progress: np.ndarray, fps: float, num_frames: int
) -> Path:
    """The cameras side by side with the progress bar drawn on every frame, as an mp4 (mp4v codec)."""
    import cv2

    from foldlab.data import iter_frames

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    iters = [iter_frames(src, num_frames=num_frames) for src in sources]
    writer = None
    try:
        for t, views in enumerate(zip(*iters, strict=False)):
            height = min(v.shape[0] for v in views)
            views = [v if v.shape[0] == height else cv2.resize(v, (v.shape[1] * height // v.shape[0], height))
                     for v in views]
            tile = draw_progress_bar(np.concatenate(views, axis=1), float(progress[t]))
            if writer is None:
                writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), float(fps),
                                         (tile.shape[1], tile.shape[0]))
                if not writer.isOpened():
                    raise FoldlabError(f"{path}: cannot open a video writer (mp4v) there")
            writer.write(cv2.cvtColor(tile, cv2.COLOR_RGB2BGR))
    finally:
        if writer is not None:
            writer.release()
    return path

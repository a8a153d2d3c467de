"""``foldlab progress``: the progress of one recording, frame by frame.

Input: one video (or frame folder) per camera, or a demo folder in the DATA.md layout. Output: a CSV
(``frame,time_s,progress`` and ``true_progress`` when the demo has ``progress.csv``), a plot of progress
over time with the frames at the biggest changes shown (paper Fig. 7) and, on request, the video with a
progress bar drawn on it.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from foldlab.alarm import OffTrackAlarm
from foldlab.atomic import atomic_open
from foldlab.data import Demo, frame_files, read_demo_folder, read_demo_frames, read_frames, read_recording
from foldlab.errors import FoldlabError
from foldlab.session import Session

__all__ = ["ProgressResult", "draw_progress_bar", "progress_of", "resolve_inputs", "write_progress_video"]


@dataclass
class ProgressResult:
    """What ``progress_of`` computed and wrote."""

    progress: np.ndarray  # (T,)
    fps: float
    files: dict[str, Path] = field(default_factory=dict)
    cameras: list[str] = field(default_factory=list)
    off_track: np.ndarray | None = None  # (T,) bool: the off-track alarm's flags, when it ran


def resolve_inputs(inputs: Sequence[str | Path], fps: float | None = None) -> Demo:
    """Turn the command line's inputs into a :class:`foldlab.data.Demo`, by the rules of DATA.md.

    One folder holding videos or frame folders is a demo folder, read by :func:`foldlab.data.read_demo_folder`
    (its ``progress.csv`` and ``meta.json`` included); otherwise each input is one camera (a video file or a
    folder of frames). Either way, cameras that differ by a frame or two are trimmed with a warning, a larger
    gap is an error, and the frame rate comes from ``meta.json``, the video container or ``fps``, else an
    error.
    """
    paths = [Path(p).expanduser() for p in inputs]
    if not paths:
        raise FoldlabError("no input: give one video per camera, or a demo folder")
    for p in paths:
        if not p.exists():
            raise FileNotFoundError(f"{p}: no such video, frame folder or demo folder")
    if len(paths) == 1 and paths[0].is_dir() and not frame_files(paths[0]):
        return read_demo_folder(paths[0], fps=fps)
    sources: dict[str, Path] = {}
    for p in paths:
        key = p.stem if p.is_file() else p.name
        if key in sources:
            key = f"{key}_{len(sources)}"
        sources[key] = p
    name = paths[0].stem if len(paths) == 1 else "_".join(p.stem for p in paths[:3])
    return read_recording(sources, name=name, fps=fps)


def progress_of(
    session: Session,
    recording: Demo,
    out: str | Path,
    *,
    n_points: int = 5,
    video_out: str | Path | None = None,
    alarm: OffTrackAlarm | None = None,
) -> ProgressResult:
    """Score ``recording`` with ``session`` (:func:`foldlab.session.open_session`); write
    ``<name>_progress.csv``, ``<name>_progress.png`` and, with ``video_out``, the annotated video.
    With a calibrated ``alarm`` the CSV gains ``alarm_score``/``off_track`` and the plot shades the spans."""
    from foldlab.evaluate.plots import choose_points, plot_progress

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    frames = read_demo_frames(recording, size=session.embedder.image_size)
    emb = session.embed(frames)
    pred = session.score_embeddings(emb)
    scores = alarm.scores(emb, recording.fps) if alarm is not None else None
    flags = alarm.off_track(scores) if alarm is not None else None
    T, fps = recording.num_frames, recording.fps
    csv_path = out / f"{recording.id}_progress.csv"
    files: dict[str, Path] = {"csv": _write_csv(csv_path, pred, recording, scores, flags)}
    points = choose_points(pred, n_points, mode="changes")
    first = next(iter(recording.cameras.values()))
    thumbs = read_frames(first, indices=points)
    shown = np.zeros((T, *thumbs.shape[1:]), np.uint8)
    shown[points] = thumbs
    files["plot"] = plot_progress(
        out / f"{recording.id}_progress.png",
        pred,
        recording.progress,
        frames=shown,
        points=points,
        fps=fps,
        off_track=flags,
        title=f"{recording.id}: progress (frames at the biggest changes)",
    )
    if video_out is not None:
        files["video"] = write_progress_video(video_out, list(recording.cameras.values()), pred, fps, T)
    return ProgressResult(pred, fps, files, list(recording.cameras), flags)


def _write_csv(path: Path, pred: np.ndarray, recording: Demo, scores: np.ndarray | None = None,
               flags: np.ndarray | None = None) -> Path:
    truth = recording.progress
    with atomic_open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["frame", "time_s", "progress"] + (["true_progress"] if truth is not None else [])
                   + (["alarm_score", "off_track"] if scores is not None else []))
        for t in range(recording.num_frames):
            row = [t, f"{t / recording.fps:.4f}", f"{pred[t]:.6f}"]
            if truth is not None:
                row.append(f"{truth[t]:.6f}")
            if scores is not None and flags is not None:
                row += [f"{scores[t]:.4f}", int(flags[t])]
            w.writerow(row)
    return path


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
            views = [
                v if v.shape[0] == height else cv2.resize(v, (v.shape[1] * height // v.shape[0], height))
                for v in views
            ]
            tile = draw_progress_bar(np.concatenate(views, axis=1), float(progress[t]))
            if writer is None:
                writer = cv2.VideoWriter(
                    str(path), cv2.VideoWriter_fourcc(*"mp4v"), float(fps), (tile.shape[1], tile.shape[0])
                )
                if not writer.isOpened():
                    raise FoldlabError(f"{path}: cannot open a video writer (mp4v) there")
            writer.write(cv2.cvtColor(tile, cv2.COLOR_RGB2BGR))
    finally:
        if writer is not None:
            writer.release()
    return path

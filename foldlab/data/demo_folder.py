"""The DATA.md layout: one demo folder -> :class:`Demo` (:func:`read_demo_folder`), a dataset root of them
-> demos by id (:func:`read_demo_folders`).

A demo folder holds one ``<camera>.mp4`` (or .avi/.mov/.mkv) or ``<camera>/`` frame folder per camera, and
optionally ``progress.csv`` and ``meta.json``. fps comes from ``meta.json``, else from the video container,
else from the caller (the config).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from foldlab.data.cameras import common_cameras, common_length
from foldlab.data.demo import DatasetError, DatasetWarning, Demo
from foldlab.data.format import META_FILE, PROGRESS_FILE, VIDEO_EXTENSIONS, read_json_object, read_progress
from foldlab.data.frames import frame_files, probe_video

__all__ = ["find_cameras", "read_demo_folder", "read_demo_folders", "read_recording"]


def find_cameras(demo_dir: Path) -> dict[str, Path]:
    """The cameras of a demo folder: name (file or folder name without extension) -> video or frame folder.

    Names starting with ``.`` or ``_`` are skipped; one camera given twice (a video and a folder) is an error.
    """
    cams: dict[str, Path] = {}
    for p in sorted(demo_dir.iterdir()):
        if p.name.startswith((".", "_")):
            continue
        if p.is_dir() or p.suffix.lower() in VIDEO_EXTENSIONS:
            name = p.stem if p.is_file() else p.name
            if name in cams:
                raise DatasetError(
                    f"{demo_dir}: camera {name!r} appears twice ({cams[name].name} and {p.name}); "
                    "keep one video or one frame folder per camera"
                )
            cams[name] = p
    return cams


def _probe_camera(path: Path) -> tuple[int, float | None]:
    n, rate = (len(frame_files(path)), None) if path.is_dir() else probe_video(path)
    if n == 0:
        what = "frame folder has no 000000.png/.jpg frames" if path.is_dir() else "video has no frames"
        raise DatasetError(f"{path}: empty camera ({what})")
    return n, rate


def _read_meta(demo_dir: Path) -> dict[str, Any]:
    path = demo_dir / META_FILE
    if not path.exists():
        return {}
    meta = read_json_object(path, 'such as {"fps": 10}')
    if "fps" in meta:
        fps = meta["fps"]
        if isinstance(fps, bool) or not isinstance(fps, (int, float)) or not math.isfinite(fps) or fps <= 0:
            raise DatasetError(f"{path}: 'fps' must be a positive number, got {fps!r}")
    return meta


_UNKNOWN_FPS = (
    "frame rate unknown (no 'fps' in meta.json, no rate in a video container); "
    "set fps in the config (e.g. --data.fps 10) or add {\"fps\": ...} to meta.json"
)


def _resolve_fps(
    demo_dir: Path | str,
    meta: dict,
    rates: dict[str, float | None],
    fps: float | None,
    unknown: str = _UNKNOWN_FPS,
) -> float:
    if "fps" in meta:
        return float(meta["fps"])
    known = {c: r for c, r in rates.items() if r is not None}
    if known:
        values = sorted(set(known.values()))
        if values[-1] - values[0] > 1e-3 * values[-1]:
            warnings.warn(
                f"{demo_dir}: cameras have different frame rates {known}; using {values[0]}",
                DatasetWarning,
                stacklevel=3,
            )
        return float(values[0])
    if fps is not None:
        if not (isinstance(fps, (int, float)) and math.isfinite(fps) and fps > 0):
            raise DatasetError(f"fps={fps!r} from the config must be a positive number")
        return float(fps)
    raise DatasetError(f"{demo_dir}: {unknown}")


def _read_demo(demo_dir: Path, cams: dict[str, Path], cameras: list[str], fps: float | None) -> Demo:
    ordered = {c: cams[c] for c in cameras}
    probes = {c: _probe_camera(p) for c, p in ordered.items()}
    counts = {c: n for c, (n, _) in probes.items()}
    num_frames = common_length(demo_dir, counts)
    meta = _read_meta(demo_dir)
    demo_fps = _resolve_fps(demo_dir, meta, {c: r for c, (_, r) in probes.items()}, fps)
    progress = phase = None
    if (demo_dir / PROGRESS_FILE).exists():
        progress, phase = read_progress(demo_dir / PROGRESS_FILE, num_frames, max(counts.values()))
    return Demo(
        id=demo_dir.name,
        path=demo_dir,
        cameras=ordered,
        num_frames=num_frames,
        fps=demo_fps,
        meta=meta,
        progress=progress,
        phase=phase,
    )


def read_demo_folder(path: str | Path, *, fps: float | None = None) -> Demo:
    """Read one demo folder in the DATA.md layout (``<camera>.mp4`` or ``<camera>/`` frames, optional
    ``progress.csv`` and ``meta.json``) into a :class:`Demo`, cameras sorted by name.

    Cameras that differ by up to ``MAX_TRIM`` frames are trimmed to the shortest with a
    :class:`DatasetWarning`; a larger difference is a :class:`DatasetError` naming the demo and the counts.
    fps comes from ``meta.json``, else the video container, else ``fps``, else a :class:`DatasetError`.
    """
    demo_dir = Path(path).expanduser()
    if not demo_dir.is_dir():
        raise DatasetError(f"{demo_dir}: demo folder does not exist")
    cams = find_cameras(demo_dir)
    if not cams:
        raise DatasetError(
            f"{demo_dir}: a demo folder without cameras; expected <camera>.mp4 (or .avi/.mov/.mkv) or "
            "<camera>/000000.png frames, see DATA.md"
        )
    return _read_demo(demo_dir, cams, sorted(cams), fps)


def read_recording(
    sources: Mapping[str, str | Path], *, name: str | None = None, fps: float | None = None
) -> Demo:
    """A recording given as one video file or frame folder per camera (``{camera: path}``, kept in that
    order) rather than as a demo folder, so without ``meta.json`` or ``progress.csv``.

    The DATA.md rules hold: cameras that differ by up to ``MAX_TRIM`` frames are trimmed with a
    :class:`DatasetWarning`, a larger gap is a :class:`DatasetError` naming the counts; fps comes from the
    video container, else ``fps``, else a :class:`DatasetError`. ``name`` (the demo id) defaults to the first
    file's name without extension.
    """
    cams = {str(c): Path(p).expanduser() for c, p in sources.items()}
    if not cams:
        raise DatasetError("no cameras given: one video file or frame folder per camera is needed")
    for p in cams.values():
        if not p.exists():
            raise DatasetError(f"{p}: no such video or frame folder")
    probes = {c: _probe_camera(p) for c, p in cams.items()}
    first = next(iter(cams.values()))
    num_frames = common_length(first.parent, {c: n for c, (n, _) in probes.items()})
    where = ", ".join(str(p) for p in cams.values())
    unknown = "frame rate unknown (no rate in a video container); give fps (e.g. --fps 10)"
    rate = _resolve_fps(where, {}, {c: r for c, (_, r) in probes.items()}, fps, unknown)
    return Demo(id=name or first.stem, path=first.parent, cameras=cams, num_frames=num_frames, fps=rate)


def read_demo_folders(root: Path, *, fps: float | None = None) -> dict[str, Demo]:
    """The demos of a DATA.md dataset root, by id; every demo must have the same cameras."""
    found: dict[str, dict[str, Path]] = {}
    for d in sorted(root.iterdir()):
        if d.is_dir() and not d.name.startswith((".", "_")):
            cams = find_cameras(d)
            if cams:
                found[d.name] = cams
            elif (d / PROGRESS_FILE).exists() or (d / META_FILE).exists():
                raise DatasetError(
                    f"{d}: a demo folder without cameras (no <camera>.mp4 or <camera>/ frames)"
                )
    if not found:
        raise DatasetError(
            f"{root}: no demos found; expected <root>/<demo_id>/<camera>.mp4 (or .avi/.mov/.mkv) or "
            "<root>/<demo_id>/<camera>/000000.png, see DATA.md"
        )
    cameras = common_cameras(root, found)
    return {i: _read_demo(root / i, cams, cameras, fps) for i, cams in found.items()}

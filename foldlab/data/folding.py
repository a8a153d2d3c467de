"""The layout of the paper's public clothes-folding dataset (CC BY 4.0, 1000 demos, views left/middle/right).

::

    <root>/<id>/annotations.json          nb_frames, nb_folds {frame: count}, subtask_changes {frame: label}
    <root>/<id>/<view>/rgb/0000.png ...   the frames foldlab reads (camera = view)
    <root>/<id>/<view>/depth/, pose.json  ignored

The dataset states no frame rate: it comes from the config (``fps=``). ``subtask_changes`` becomes a per-frame
sub-step label, the label of the last change at or before the frame (bisect on the integer frame keys;
frames before the first change get :data:`NO_PHASE`). ``splits.json`` / ``experts.txt`` at the root are
honoured as in DATA.md.
"""

from __future__ import annotations

import bisect
import warnings
from pathlib import Path

from foldlab.data.cameras import MAX_TRIM, common_cameras, common_length
from foldlab.data.demo import DatasetError, DatasetWarning, Demo
from foldlab.data.format import read_json_object
from foldlab.data.frames import count_frames

__all__ = ["NO_PHASE", "is_folding_layout", "phases_from_changes", "read_folding_demos"]

NO_PHASE = "none"
ANNOTATIONS = "annotations.json"


def is_folding_layout(root: Path) -> bool:
    """True when the first demo folders of ``root`` look like the folding dataset (annotations.json and
    <view>/rgb/)."""
    checked = 0
    for d in sorted(Path(root).iterdir()):
        if not d.is_dir() or d.name.startswith((".", "_")):
            continue
        if (d / ANNOTATIONS).is_file() and any((v / "rgb").is_dir() for v in d.iterdir() if v.is_dir()):
            return True
        checked += 1
        if checked >= 5:
            break
    return False


def phases_from_changes(changes: dict, num_frames: int, source: Path | str = ANNOTATIONS) -> list[str]:
    """Per-frame labels from ``{frame: label}`` change points: the last change at or before each frame."""
    try:
        points = sorted((int(k), str(v)) for k, v in changes.items())
    except (TypeError, ValueError, AttributeError) as e:
        raise DatasetError(f"{source}: 'subtask_changes' must map integer frames to labels ({e})") from e
    keys = [k for k, _ in points]
    labels = [v for _, v in points]
    out = []
    for t in range(num_frames):
        i = bisect.bisect_right(keys, t) - 1
        out.append(labels[i] if i >= 0 else NO_PHASE)
    return out


def _read_annotations(path: Path) -> dict:
    ann = read_json_object(path, "with 'nb_frames' and 'subtask_changes'")
    nb = ann.get("nb_frames")
    if nb is not None and (isinstance(nb, bool) or not isinstance(nb, int) or nb <= 0):
        raise DatasetError(f"{path}: 'nb_frames' must be a positive integer, got {nb!r}")
    if "subtask_changes" in ann and not isinstance(ann["subtask_changes"], dict):
        raise DatasetError(f"{path}: 'subtask_changes' must be an object {{frame: label}}")
    return ann


def read_folding_demos(root: Path, *, fps: float | None) -> dict[str, Demo]:
    """The demos of a folding-layout dataset (cameras = views' ``rgb`` folders, sorted by name)."""
    root = Path(root)
    if fps is None:
        raise DatasetError(
            f"{root}: the folding dataset states no frame rate; set fps in the config "
            "(the paper's is about 10)"
        )
    if not fps > 0:
        raise DatasetError(f"fps={fps!r}: must be a positive number")
    found: dict[str, dict[str, Path]] = {}
    for d in sorted(root.iterdir()):
        if not d.is_dir() or d.name.startswith((".", "_")):
            continue
        if not (d / ANNOTATIONS).is_file():
            raise DatasetError(f"{d / ANNOTATIONS}: missing; every demo of the folding layout has one")
        found[d.name] = {v.name: v / "rgb" for v in sorted(d.iterdir()) if (v / "rgb").is_dir()}
    if not found:
        raise DatasetError(f"{root}: no demos found (expected <id>/annotations.json and <id>/<view>/rgb/)")
    cameras = common_cameras(root, found)
    return {demo_id: _read_demo(root / demo_id, cams, cameras, float(fps)) for demo_id, cams in found.items()}


def _read_demo(d: Path, cams: dict[str, Path], cameras: list[str], fps: float) -> Demo:
    ann = _read_annotations(d / ANNOTATIONS)
    counts = {}
    for c in cameras:
        n = count_frames(cams[c])
        if n == 0:
            raise DatasetError(f"{cams[c]}: empty camera (no frames such as 0000.png)")
        counts[c] = n
    num_frames = common_length(d, counts)
    nb = ann.get("nb_frames")
    if nb is not None and nb != num_frames:
        if abs(nb - num_frames) > MAX_TRIM or nb > max(counts.values()):
            raise DatasetError(
                f"{d / ANNOTATIONS}: nb_frames={nb} but the rgb folders hold "
                + ", ".join(f"{c}={n}" for c, n in counts.items())
            )
        warnings.warn(
            f"{d / ANNOTATIONS}: nb_frames={nb}, frames on disk {num_frames}; using the smaller",
            DatasetWarning,
            stacklevel=3,
        )
        num_frames = min(nb, num_frames)
    phase = None
    if "subtask_changes" in ann:
        phase = phases_from_changes(ann["subtask_changes"], num_frames, d / ANNOTATIONS)
    return Demo(
        id=d.name,
        path=d,
        cameras={c: cams[c] for c in cameras},
        num_frames=num_frames,
        fps=fps,
        meta=ann,
        progress=None,
        phase=phase,
    )

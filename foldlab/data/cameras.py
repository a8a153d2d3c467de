"""The camera rules every dataset layout shares (DATA.md, "Rules").

- Every demo of a dataset has the same set of cameras (:func:`common_cameras`).
- All cameras of one demo have the same frame count; a difference of up to :data:`MAX_TRIM` frames (common
  with real recordings) is trimmed to the shortest with a warning, a larger one is an error
  (:func:`common_length`).
"""

from __future__ import annotations

import warnings
from collections import Counter
from pathlib import Path

from foldlab.data.demo import DatasetError, DatasetWarning

__all__ = ["MAX_TRIM", "common_cameras", "common_length"]

# Cameras of one demo may differ by this many frames (real recordings); more is an error.
MAX_TRIM = 2


def common_length(demo_dir: Path, counts: dict[str, int]) -> int:
    """The demo's frame count from its cameras' ``counts``: the shortest, when they differ by ``MAX_TRIM``
    at most (with a :class:`DatasetWarning`); a larger difference is a :class:`DatasetError` naming them."""
    lo, hi = min(counts.values()), max(counts.values())
    listing = ", ".join(f"{c}={n}" for c, n in counts.items())
    if hi - lo > MAX_TRIM:
        raise DatasetError(
            f"{demo_dir}: cameras have different frame counts ({listing}); at most {MAX_TRIM} frames of "
            "difference are trimmed, re-export the videos in sync"
        )
    if hi != lo:
        warnings.warn(
            f"{demo_dir}: cameras differ by {hi - lo} frame(s) ({listing}); trimmed to {lo}",
            DatasetWarning,
            stacklevel=3,
        )
    return lo


def common_cameras(root: Path, found: dict[str, dict[str, Path]]) -> list[str]:
    """The camera set most demos have (sorted); a demo with another set is an error naming what it lacks.

    ``found`` maps demo id -> its cameras (name -> path), as a layout reader found them under ``root``.
    """
    sets = Counter(frozenset(c) for c in found.values())
    expected = max(sets.items(), key=lambda kv: (kv[1], len(kv[0])))[0]
    for demo_id, cams in found.items():
        missing, extra = sorted(expected - set(cams)), sorted(set(cams) - expected)
        if missing or extra:
            parts = []
            if missing:
                parts.append("missing camera(s) " + ", ".join(f"{m!r} (no {m}.mp4 or {m}/)" for m in missing))
            if extra:
                parts.append("camera(s) other demos lack: " + ", ".join(repr(e) for e in extra))
            raise DatasetError(
                f"{root / demo_id}: {'; '.join(parts)}; every demo must have the cameras "
                f"{', '.join(sorted(expected))}"
            )
    return sorted(expected)

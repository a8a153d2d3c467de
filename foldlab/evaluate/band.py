"""The confidence band's figures (EVALUATION.md "Band coverage"): the share of labelled frames whose true
progress lies inside the band, reported with the band's mean width so that a wide band cannot buy coverage.

Per demo (:func:`band_coverage`), then pooled over the frames of a scenario's demos (:func:`pooled_band`) and
over the whole split (:func:`band_summary`, with the band's nominal level beside).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from foldlab.fusion.band import band_z

__all__ = ["band_coverage", "band_summary", "pooled_band"]


def band_coverage(
    true: np.ndarray | None, lower: np.ndarray, upper: np.ndarray
) -> dict[str, float | int | None]:
    """``coverage`` (None without labels), mean ``width`` and the ``frames`` both count over."""
    lo, hi = np.asarray(lower, dtype=np.float64), np.asarray(upper, dtype=np.float64)
    finite = np.isfinite(lo) & np.isfinite(hi)
    width = float(np.mean((hi - lo)[finite])) if finite.any() else None
    coverage = None
    if true is not None:
        t = np.asarray(true, dtype=np.float64)
        inside = finite & (lo - 1e-9 <= t) & (t <= hi + 1e-9)
        coverage = float(inside.mean())
    return {"coverage": coverage, "width": width, "frames": int(lo.size)}


def pooled_band(records: Sequence[Mapping[str, Any]]) -> dict[str, float | None]:
    """Coverage and mean width over the frames of ``records`` (per-demo :func:`band_coverage` results)."""
    bands = [r for r in records if r and r.get("frames")]
    labelled = [b for b in bands if b.get("coverage") is not None]
    widths = [b for b in bands if b.get("width") is not None]
    frames_l = sum(b["frames"] for b in labelled)
    frames_w = sum(b["frames"] for b in widths)
    return {
        "coverage": sum(b["coverage"] * b["frames"] for b in labelled) / frames_l if frames_l else None,
        "width": sum(b["width"] * b["frames"] for b in widths) / frames_w if frames_w else None,
    }


def band_summary(rows: Mapping[str, Mapping[str, Any]], estimator: Any) -> dict[str, Any]:
    """``metrics.json``'s ``band``: its kind, the nominal ``level`` and its ``z`` (a calibrated band: its
    ``q`` and ``floor``, fitted on the experts), each row's pooled coverage and width."""
    level = estimator.band_level
    out: dict[str, Any] = {"kind": estimator.band, "level": level, "z": band_z(level)}
    if estimator.band == "calibrated":
        scale = estimator.band_scale()
        out.update(q=scale.q, floor=scale.floor, calibration_frames=scale.frames)
    out["rows"] = {name: dict(row["band"]) for name, row in rows.items()}
    return out

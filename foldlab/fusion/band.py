"""A confidence band per frame from the experts' spread (issue 11 item 3, EVALUATION.md "Band coverage").

The fused progress is one number per frame; how far the candidates that the fusion kept disagree says how
sure it is. The band is ``progress +- z * 1.4826 * MAD``, the MAD (median absolute deviation from the
median) of the *kept* candidates' progress: 1.4826 makes the MAD a consistent estimate of a normal's
standard deviation (as in the paper fusion's rejection rule), and ``z = Phi^-1((1 + level) / 2)`` gives the
band a nominal ``level`` (0.9: z = 1.645). The band is clipped to [0, 1], where progress lives. Whether
it is calibrated, i.e. whether its coverage of the true progress is near ``level``, is what the evaluation
measures; with few experts or experts that agree exactly (MAD 0) it is narrow and covers less.

``calibrated`` (:func:`calibrate_band`) widens it without a label: each expert in turn is scored against the
others (leave-one-out) and its fused progress compared with its *own* coordinate, the value the others should
have given it. The band becomes ``progress +- q * (spread + floor)``, a normalised split-conformal interval:
``floor`` (the median leave-one-out spread) keeps frames on which the experts agree from getting no width,
and ``q`` is the ``level`` quantile of ``|error| / (spread + floor)`` over the experts' frames.
"""

from __future__ import annotations

from dataclasses import dataclass
from statistics import NormalDist

import numpy as np

from foldlab.aligners.kernels import column_medians
from foldlab.errors import FoldlabError
from foldlab.fusion.experts import MAD_SCALE

__all__ = ["BANDS", "BAND_LEVEL", "Band", "BandScale", "band_z", "calibrate_band", "candidate_band"]

BAND_LEVEL = 0.9  # the band's nominal level, by default
BANDS = ("mad", "calibrated")  # the raw scaled MAD, or that spread scaled on the experts (leave-one-out)
_MIN_FLOOR = 1e-3  # a floor for experts that agree exactly everywhere (progress units)


@dataclass(frozen=True)
class Band:
    """``spread`` (T,): the kept candidates' scaled MAD (a robust standard deviation of their progress);
    ``lower`` / ``upper`` (T,): the band ``progress -+ z * spread``, clipped to [0, 1]."""

    spread: np.ndarray
    lower: np.ndarray
    upper: np.ndarray


def band_z(level: float) -> float:
    """The half-width in standard deviations of a two-sided normal interval of ``level`` (0.9 -> 1.645)."""
    if not 0.0 < level < 1.0:
        raise FoldlabError(f"band level: expected a number in (0, 1), e.g. 0.9; got {level!r}")
    return NormalDist().inv_cdf((1.0 + level) / 2.0)


@dataclass(frozen=True)
class BandScale:
    """A calibrated band's half-width ``q * (spread + floor)``, fitted by :func:`calibrate_band` on
    ``frames`` expert frames."""

    q: float
    floor: float
    frames: int

    def half_width(self, spread: np.ndarray) -> np.ndarray:
        return self.q * (spread + self.floor)


def calibrate_band(errors: np.ndarray, spreads: np.ndarray, level: float = BAND_LEVEL) -> BandScale:
    """The scale that makes ``|errors| <= q * (spreads + floor)`` on a ``level`` share of the frames.

    ``errors`` and ``spreads`` (N,) are the experts' leave-one-out errors against their own coordinate and
    the spreads the band had there. ``q`` is the split-conformal quantile (rank ``ceil((N + 1) level)``),
    so the band covers at least ``level`` of frames exchangeable with these."""
    band_z(level)
    e = np.abs(np.asarray(errors, dtype=np.float64).reshape(-1))
    s = np.asarray(spreads, dtype=np.float64).reshape(-1)
    ok = np.isfinite(e) & np.isfinite(s)
    e, s = e[ok], s[ok]
    if e.size == 0:
        raise FoldlabError("band calibration: no expert frame with a finite error to calibrate on")
    floor = max(float(np.median(s)), _MIN_FLOOR)
    scores = np.sort(e / (s + floor))
    rank = min(int(np.ceil((e.size + 1) * level)), e.size) - 1
    return BandScale(q=float(scores[rank]), floor=floor, frames=int(e.size))


def candidate_band(
    progress: np.ndarray,
    kept: np.ndarray,
    fused: np.ndarray,
    level: float = BAND_LEVEL,
    scale: BandScale | None = None,
) -> Band:
    """The band around ``fused`` (T,) from the candidates' ``progress`` (C, T) where ``kept`` (C, T):
    ``z(level) * spread`` each side, or ``scale``'s calibrated half-width.

    A frame with no kept candidate gets a NaN band, as its fused progress is NaN."""
    p = np.ascontiguousarray(progress, dtype=np.float64)
    k = np.ascontiguousarray(kept, dtype=np.bool_)
    med = column_medians(p, k)
    spread = MAD_SCALE * column_medians(np.ascontiguousarray(np.abs(p - med)), k)
    half = band_z(level) * spread if scale is None else scale.half_width(spread)
    centre = np.asarray(fused, dtype=np.float64).reshape(-1)
    return Band(spread, np.clip(centre - half, 0.0, 1.0), np.clip(centre + half, 0.0, 1.0))

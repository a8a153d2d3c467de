"""A confidence band per frame from the experts' spread (issue 11 item 3, EVALUATION.md "Band coverage").

The fused progress is one number per frame; how far the candidates that the fusion kept disagree says how
sure it is. The band is ``progress +- z * 1.4826 * MAD``, the MAD (median absolute deviation from the
median) of the *kept* candidates' progress: 1.4826 makes the MAD a consistent estimate of a normal's
standard deviation (as in the paper fusion's rejection rule), and ``z = Phi^-1((1 + level) / 2)`` gives the
band a nominal ``level`` (0.9: z = 1.645). The band is clipped to [0, 1], where progress lives. Whether
it is calibrated, i.e. whether its coverage of the true progress is near ``level``, is what the evaluation
measures; with few experts or experts that agree exactly (MAD 0) it is narrow and covers less.
"""

from __future__ import annotations

from dataclasses import dataclass
from statistics import NormalDist

import numpy as np

from foldlab.aligners.kernels import column_medians
from foldlab.errors import FoldlabError
from foldlab.fusion.experts import MAD_SCALE

__all__ = ["BAND_LEVEL", "Band", "band_z", "candidate_band"]

BAND_LEVEL = 0.9  # the band's nominal level, by default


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


def candidate_band(
    progress: np.ndarray, kept: np.ndarray, fused: np.ndarray, level: float = BAND_LEVEL
) -> Band:
    """The band around ``fused`` (T,) from the candidates' ``progress`` (C, T) where ``kept`` (C, T).

    A frame with no kept candidate gets a NaN band, as its fused progress is NaN."""
    p = np.ascontiguousarray(progress, dtype=np.float64)
    k = np.ascontiguousarray(kept, dtype=np.bool_)
    med = column_medians(p, k)
    spread = MAD_SCALE * column_medians(np.ascontiguousarray(np.abs(p - med)), k)
    half = band_z(level) * spread
    centre = np.asarray(fused, dtype=np.float64).reshape(-1)
    return Band(spread, np.clip(centre - half, 0.0, 1.0), np.clip(centre + half, 0.0, 1.0))

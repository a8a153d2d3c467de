"""Fusion: expert fusion strategies (registered in ``FUSIONS``) and camera fusion (an estimator option).

``FUSIONS``: ``paper`` (reciprocal-cost weights + MAD rejection), ``weighted``, ``median``, ``best``,
``mean`` — see ``foldlab.fusion.experts``. Camera fusion (``mean``, ``concat``, ``per_camera``) acts
before alignment and is chosen with ``ProgressEstimator(cameras=...)`` — see ``foldlab.fusion.cameras``.

The names below are imported on first use, so that listing the camera fusions (``foldlab --help``) does not
compile the expert fusions' numba kernels.
"""

from __future__ import annotations

import importlib
from typing import Any

_HOMES = {
    "CAMERA_FUSIONS": "cameras",
    "CameraFusion": "cameras",
    "ConcatCameras": "cameras",
    "MeanCameras": "cameras",
    "PerCamera": "cameras",
    "build_camera_fusion": "cameras",
    "BestFusion": "experts",
    "ExpertFusion": "experts",
    "Fused": "experts",
    "MeanFusion": "experts",
    "MedianFusion": "experts",
    "PaperFusion": "experts",
    "WeightedFusion": "experts",
}

__all__ = sorted(_HOMES)


def __getattr__(name: str) -> Any:
    if name in _HOMES:
        return getattr(importlib.import_module(f"foldlab.fusion.{_HOMES[name]}"), name)
    raise AttributeError(f"module 'foldlab.fusion' has no attribute {name!r}")

"""Fusion: expert fusion strategies (registered in ``FUSIONS``) and camera fusion (an estimator option).

``FUSIONS``: ``paper`` (reciprocal-cost weights + MAD rejection), ``weighted``, ``median``, ``best``,
``mean`` — see ``foldlab.fusion.experts``. Camera fusion (``mean``, ``concat``, ``per_camera``) acts
before alignment and is chosen with ``ProgressEstimator(cameras=...)`` — see ``foldlab.fusion.cameras``.
"""

from foldlab.fusion.cameras import (
    CAMERA_FUSIONS,
    CameraFusion,
    ConcatCameras,
    MeanCameras,
    PerCamera,
    build_camera_fusion,
)
from foldlab.fusion.experts import (
    BestFusion,
    ExpertFusion,
    Fused,
    MeanFusion,
    MedianFusion,
    PaperFusion,
    WeightedFusion,
)

__all__ = [
    "CAMERA_FUSIONS",
    "BestFusion",
    "CameraFusion",
    "ConcatCameras",
    "ExpertFusion",
    "Fused",
    "MeanCameras",
    "MeanFusion",
    "MedianFusion",
    "PaperFusion",
    "PerCamera",
    "WeightedFusion",
    "build_camera_fusion",
]

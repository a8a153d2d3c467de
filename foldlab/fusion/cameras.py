"""Camera fusion: how V synchronised cameras' embeddings (V, T, d) become the sequences that are aligned.

A camera fusion maps a demo's embeddings (V, T, d) to K *channels* (K, T, d'), each aligned separately
to the same channel of every expert; every (expert, channel) pair is then one candidate of the expert
fusion (``foldlab.fusion.experts``):

* ``mean`` (default): the cameras' embeddings averaged per frame -> 1 channel of dimension d.
* ``concat``: the cameras' embeddings concatenated per frame -> 1 channel of dimension V * d.
* ``per_camera``: each camera aligned on its own -> V channels; the E * V candidates are fused
  together, so that the paper's MAD rejection can also drop a camera that disagrees.

Design choice: camera fusion is an option of ``ProgressEstimator`` (``cameras="mean"``), not an entry of
the ``FUSIONS`` registry: it acts on embeddings *before* alignment, while ``FUSIONS`` combine progress
*after* it, and a single registry would make a name such as ``mean`` ambiguous. To add one, subclass
``CameraFusion`` and pass an instance (``ProgressEstimator(..., cameras=MyFusion())``).
"""

from __future__ import annotations

import abc

import numpy as np

from foldlab.errors import FoldlabError

__all__ = [
    "CAMERA_FUSIONS",
    "CameraFusion",
    "ConcatCameras",
    "MeanCameras",
    "PerCamera",
    "build_camera_fusion",
]


class CameraFusion(abc.ABC):
    """Maps embeddings (V, T, d) to the channels (K, T, d') that are aligned."""

    name: str = "camera_fusion"

    @abc.abstractmethod
    def channels(self, embeddings: np.ndarray) -> np.ndarray:
        """(V, T, d) -> (K, T, d'). Must work frame by frame too (T = 1), as streaming calls it so."""

    def __repr__(self) -> str:
        return f"{type(self).__name__}()"


class MeanCameras(CameraFusion):
    """One channel: the per-frame mean of the cameras' embeddings."""

    name = "mean"

    def channels(self, embeddings: np.ndarray) -> np.ndarray:
        return embeddings.mean(axis=0, keepdims=True)


class ConcatCameras(CameraFusion):
    """One channel: the cameras' embeddings concatenated per frame (camera-major: cam 0's d, cam 1's d...)."""

    name = "concat"

    def channels(self, embeddings: np.ndarray) -> np.ndarray:
        v, t, d = embeddings.shape
        return np.ascontiguousarray(embeddings.transpose(1, 0, 2)).reshape(1, t, v * d)


class PerCamera(CameraFusion):
    """V channels: each camera aligned to the same camera of every expert."""

    name = "per_camera"

    def channels(self, embeddings: np.ndarray) -> np.ndarray:
        return embeddings


CAMERA_FUSIONS: dict[str, type[CameraFusion]] = {c.name: c for c in (MeanCameras, ConcatCameras, PerCamera)}


def build_camera_fusion(spec: str | CameraFusion) -> CameraFusion:
    """A camera fusion from its name (``mean``, ``concat``, ``per_camera``) or an instance."""
    if isinstance(spec, CameraFusion):
        return spec
    if isinstance(spec, str) and spec in CAMERA_FUSIONS:
        return CAMERA_FUSIONS[spec]()
    raise FoldlabError(
        f"cameras: {spec!r} is not a camera fusion; choose one of {', '.join(CAMERA_FUSIONS)} "
        f"or pass a foldlab.fusion.cameras.CameraFusion instance"
    )

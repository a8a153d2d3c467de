"""The embedding network (:class:`EmbeddingHead`, :class:`TCN`) and its Lightning training
(:class:`TCNModule`)."""

from foldlab.models.head import EmbeddingHead, SpatialSoftArgmax, glorot_init
from foldlab.models.tcn import TCN, TCNModule, triplet_margin_loss

__all__ = ["TCN", "EmbeddingHead", "SpatialSoftArgmax", "TCNModule", "glorot_init", "triplet_margin_loss"]

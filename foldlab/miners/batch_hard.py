"""Batch-hard mining (Hermans et al. 2017): hardest positive and hardest negative of every anchor."""

from __future__ import annotations

import torch

from foldlab.miners.base import Miner, hardest_negative, hardest_positive, valid_anchors
from foldlab.registry import MINERS

__all__ = ["BatchHardMiner"]


@MINERS.register(name="batch_hard")
class BatchHardMiner(Miner):
    """For every valid anchor: ``p* = argmax d(a, p)``, ``n* = argmin d(a, n)`` (lowest index on ties)."""

    def select(
        self, dist: torch.Tensor, pos: torch.Tensor, neg: torch.Tensor, *, margin: float | torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        anchor = valid_anchors(pos, neg).nonzero()[:, 0]
        p_star, _ = hardest_positive(dist, pos)
        return anchor, p_star[anchor], hardest_negative(dist, neg)[anchor]

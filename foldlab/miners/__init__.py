"""Triplet miners, registered in :data:`foldlab.registry.MINERS`: ``semi_hard`` (the paper's Algorithm 1,
with a curriculum), ``batch_hard`` and ``random``. See :mod:`foldlab.miners.base` for the definitions."""

from foldlab.miners.base import (
    TIME_TOLERANCE,
    Miner,
    Triplets,
    pair_masks,
    pairwise_sq_distances,
    training_metrics,
)
from foldlab.miners.batch_hard import BatchHardMiner
from foldlab.miners.random_miner import RandomMiner
from foldlab.miners.semi_hard import SemiHardMiner

__all__ = [
    "TIME_TOLERANCE",
    "BatchHardMiner",
    "Miner",
    "RandomMiner",
    "SemiHardMiner",
    "Triplets",
    "pair_masks",
    "pairwise_sq_distances",
    "training_metrics",
]

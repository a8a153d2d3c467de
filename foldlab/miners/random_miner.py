"""Random mining: one uniformly drawn positive and negative per valid anchor (a baseline)."""

from __future__ import annotations

import torch

from foldlab.miners.base import Miner, valid_anchors
from foldlab.registry import MINERS

__all__ = ["RandomMiner"]


@MINERS.register(name="random")
class RandomMiner(Miner):
    """For every valid anchor, a uniform random positive and a uniform random negative.

    Draws from torch's global generator (seeded by ``lightning.seed_everything``), or from a private
    one when ``seed`` is given, so that a run is reproducible either way.
    """

    def __init__(self, seed: int | None = None) -> None:
        super().__init__()
        self.seed = seed
        self._generator: torch.Generator | None = None

    def _rand(self, shape: torch.Size, device: torch.device) -> torch.Tensor:
        if self.seed is None:
            return torch.rand(shape, device=device)
        if self._generator is None or self._generator.device != device:
            self._generator = torch.Generator(device=device).manual_seed(self.seed)
        return torch.rand(shape, device=device, generator=self._generator)

    def select(
        self, dist: torch.Tensor, pos: torch.Tensor, neg: torch.Tensor, *, margin: float | torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        anchor = valid_anchors(pos, neg).nonzero()[:, 0]
        # argmax of uniform scores restricted to a mask = a uniform draw from the mask (vectorised).
        scores = self._rand(torch.Size((2, *dist.shape)), dist.device)
        positive = torch.where(pos, scores[0], -1.0).argmax(1)
        negative = torch.where(neg, scores[1], -1.0).argmax(1)
        return anchor, positive[anchor], negative[anchor]

    def __repr__(self) -> str:
        return f"RandomMiner(seed={self.seed})"

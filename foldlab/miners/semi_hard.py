"""The paper's miner (Algorithm 1): hardest positive, easiest semi-hard negative, with a curriculum."""

from __future__ import annotations

import math

import torch

from foldlab.errors import FoldlabError
from foldlab.miners.base import Miner, hardest_negative, hardest_positive, valid_anchors
from foldlab.registry import MINERS

__all__ = ["SemiHardMiner"]

SCHEDULES = ("constant", "linear", "cosine")
FALLBACKS = ("skip", "hardest")
POSITIVES = ("hardest", "all")


@MINERS.register(name="semi_hard")
class SemiHardMiner(Miner):
    """Semi-hard mining of paper Algorithm 1, with an explicit curriculum of increasing difficulty.

    For every valid anchor ``a`` (at least one positive and one negative):

    1. hardest positive ``p* = argmax_p d(a, p)``;
    2. candidate negatives ``n`` with ``d(a, p*) - difficulty * margin < d(a, n) < d(a, p*) + margin``
       (both inequalities strict); at ``difficulty = 0`` these are exactly the paper's semi-hard
       negatives ``d(a, p*) < d(a, n) < d(a, p*) + margin``;
    3. ``n* = argmin d(a, n)`` over the candidates (the paper's "easiest semi-hard negative": the
       smallest distance). Ties go to the lowest batch index.

    **Curriculum.** ``difficulty`` grows with training progress (``set_progress``) from
    ``difficulty_start`` to ``difficulty_end``: it stays at the start value for the first ``warmup``
    fraction of training, then follows ``schedule`` (``constant`` | ``linear`` | ``cosine``) until the end.
    Raising it lowers the window's lower edge below ``d(a, p*)``, so the chosen negative moves from
    "farther than the hardest positive, inside the margin" (semi-hard) to "up to ``difficulty * margin``
    nearer than it" (hard): training starts on the paper's semi-hard triplets, which cannot collapse the
    embedding, and ends on harder ones once the embedding is organised. Defaults: start 0 (Algorithm 1),
    end 0.5, linear after a 10% warm-up. ``difficulty_end=0`` (or ``schedule="constant"``) is the paper's
    miner with no curriculum.

    **Positives** (``positives``): ``"hardest"`` (default, Algorithm 1) mines one triplet per anchor, with
    ``p*``; ``"all"`` mines one per (anchor, positive) pair, steps 2-3 applied with ``d(a, p)`` in place of
    ``d(a, p*)`` (FaceNet's "all anchor-positive pairs"): several times the triplets from the same batch.

    **Anchors with no candidate negative** (``fallback``): ``"skip"`` (default) leaves them out of the
    loss, as Algorithm 1 defines ``n*`` only over semi-hard negatives: such an anchor either already
    satisfies the margin for all negatives (its loss would be 0) or has only hard negatives, whose
    gradients early in training are what collapses embeddings. ``"hardest"`` takes their nearest negative.
    """

    def __init__(
        self,
        fallback: str = "skip",
        schedule: str = "linear",
        difficulty_start: float = 0.0,
        difficulty_end: float = 0.5,
        warmup: float = 0.1,
        positives: str = "hardest",
    ) -> None:
        super().__init__()
        if fallback not in FALLBACKS:
            raise FoldlabError(f"semi_hard: fallback must be one of {FALLBACKS}; got {fallback!r}")
        if positives not in POSITIVES:
            raise FoldlabError(f"semi_hard: positives must be one of {POSITIVES}; got {positives!r}")
        if schedule not in SCHEDULES:
            raise FoldlabError(f"semi_hard: schedule must be one of {SCHEDULES}; got {schedule!r}")
        for name, value in (("difficulty_start", difficulty_start), ("difficulty_end", difficulty_end)):
            if not (0.0 <= value <= 1.0):
                raise FoldlabError(
                    f"semi_hard: {name} must be in [0, 1] (a fraction of the margin); got "
                    f"{value}"
                )
        if not (0.0 <= warmup < 1.0):
            raise FoldlabError(f"semi_hard: warmup must be in [0, 1); got {warmup}")
        self.fallback = fallback
        self.schedule = schedule
        self.difficulty_start = float(difficulty_start)
        self.difficulty_end = float(difficulty_end)
        self.warmup = float(warmup)
        self.positives = positives

    @property
    def difficulty(self) -> float:
        """The curriculum's current difficulty (fraction of the margin the window reaches below d(a, p*))."""
        if self.schedule == "constant":
            return self.difficulty_start
        ramp = min(1.0, max(0.0, (self.progress - self.warmup) / (1.0 - self.warmup)))
        if self.schedule == "cosine":
            ramp = 0.5 * (1.0 - math.cos(math.pi * ramp))
        return self.difficulty_start + (self.difficulty_end - self.difficulty_start) * ramp

    def select(
        self, dist: torch.Tensor, pos: torch.Tensor, neg: torch.Tensor, *, margin: float | torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        valid = valid_anchors(pos, neg)
        if self.positives == "all":  # every (anchor, positive) pair, anchor-major
            pairs = (pos & valid[:, None]).nonzero()
            anchor, positive = pairs[:, 0], pairs[:, 1]
        else:  # Algorithm 1: each valid anchor with its hardest positive p*
            anchor = valid.nonzero()[:, 0]
            positive = hardest_positive(dist, pos)[0][anchor]
        d_ap = dist[anchor, positive]
        row, nmask = dist[anchor], neg[anchor]  # (K, B): each pair's distances to its anchor's negatives
        m = margin[anchor] if isinstance(margin, torch.Tensor) else margin  # (K, B) when graded
        window = nmask & (row > d_ap[:, None] - self.difficulty * m) & (row < d_ap[:, None] + m)
        negative = torch.where(window, row, math.inf).argmin(1)
        has = window.any(1)
        if self.fallback == "hardest":
            negative = torch.where(has, negative, hardest_negative(row, nmask))
            has = torch.ones_like(has)
        return anchor[has], positive[has], negative[has]

    def extra_metrics(self) -> dict[str, float]:
        return {"difficulty": self.difficulty}

    def __repr__(self) -> str:
        return (
            f"SemiHardMiner(fallback={self.fallback!r}, schedule={self.schedule!r}, "
            f"difficulty_start={self.difficulty_start}, difficulty_end={self.difficulty_end}, "
            f"warmup={self.warmup}, "
            f"positives={self.positives!r})"
        )

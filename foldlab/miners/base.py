"""The miner contract: embeddings + (demo, time) -> triplets and the paper's training metrics.

Definitions (DESIGN.md §3), for anchor ``a`` over a batch of B frames:

* positives ``P(a)``: same demo, ``|t' - t| <= eps`` seconds, any camera, excluding ``a`` itself;
* negatives ``N(a)``: same demo, ``|t' - t| > eps`` (frames of other demos are neither); with
  ``min_negative`` (seconds, >= eps), ``|t' - t| > min_negative``: the frames in between are neither, so
  that the embedding is not asked to tell apart moments too close for the task's state to have changed;
* ``d`` = squared Euclidean distance, computed in float32;
* an anchor is *valid* when it has at least one positive and one negative; other anchors are never mined.

Ties are broken deterministically towards the lowest batch index (``argmax``/``argmin`` return the first).
A time difference is compared with ``eps + TIME_TOLERANCE`` so that float32 rounding of ``frame / fps``
does not move a frame at exactly ``eps`` across the boundary.

Metrics every miner returns (so that they compare across miners), all over valid anchors:

* ``semi_hard_triplets``: number of (a, p*, n) with n semi-hard in the paper's strict sense,
  ``d(a, p*) < d(a, n) < d(a, p*) + margin``, p* the hardest positive;
* ``frac_pos_closer``: fraction of anchors with ``d(a, p*) < min_n d(a, n)`` (0 when no anchor is valid);
* ``num_anchors`` (valid anchors) and ``num_triplets`` (mined).

:func:`view_metrics` says which part of the task fails (validation logs it): ``single_view_order``, the share
of pairs of the anchor's own camera's frames whose distances to the anchor order as their time gaps do (time
on one view; 0.5 is chance), and ``cross_view_match``, the share of (anchor, another camera at the same
instant, the anchor's camera ``far`` seconds or more away) with the other camera nearer (does what the scene
shows dominate which camera shows it?). On cameras unlike the training ones the second one fails first
(README, "Training").

A plugin miner subclasses :class:`Miner` and implements :meth:`Miner.select` (or overrides ``mine``),
then registers itself: ``@MINERS.register(name="my_miner")``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import torch

from foldlab.errors import FoldlabError

__all__ = [
    "TIME_TOLERANCE",
    "Miner",
    "Triplets",
    "hardest_negative",
    "hardest_positive",
    "pair_masks",
    "pairwise_sq_distances",
    "training_metrics",
    "valid_anchors",
    "view_metrics",
]

TIME_TOLERANCE = 1e-4  # seconds; far below any frame period, above float32 rounding of frame / fps


@dataclass
class Triplets:
    """Mined triplets as batch indices (each (K,) int64) and the batch's training metrics."""

    anchor: torch.Tensor
    positive: torch.Tensor
    negative: torch.Tensor
    metrics: dict[str, torch.Tensor] = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.anchor.numel())


def pairwise_sq_distances(embeddings: torch.Tensor) -> torch.Tensor:
    """(B, d) -> (B, B) float32 squared Euclidean distances, exactly symmetric with a zero diagonal.

    ``|x|^2 + |y|^2 - 2 x.y`` in float64: products of float32 values are exact in float64, so the usual
    cancellation of this form stays far below float32 resolution, while it runs as one matrix product
    (15x faster on CPU than materialising the (B, B, d) differences). Symmetrised and clamped at 0, so
    that ties and the strict semi-hard inequalities do not depend on rounding or argument order.
    """
    x = embeddings.detach()
    x = x.float() if x.device.type == "mps" else x.double()  # MPS has no float64
    sq = (x * x).sum(1)
    d = sq[:, None] + sq[None, :] - 2.0 * (x @ x.T)
    d = ((d + d.T) * 0.5).clamp_min_(0.0)
    d.fill_diagonal_(0.0)
    return d.float()


def pair_masks(
    demo: torch.Tensor, time: torch.Tensor, eps: float, min_negative: float | None = None
) -> tuple[torch.Tensor, torch.Tensor]:
    """(B, B) boolean masks ``(positive, negative)`` from demo ids and times in seconds.

    ``min_negative`` (default ``eps``): a negative is more than this many seconds from its anchor."""
    same = demo[:, None] == demo[None, :]
    dt = (time[:, None].double() - time[None, :].double()).abs()
    near = dt <= eps + TIME_TOLERANCE
    far = ~near if min_negative is None else dt > min_negative + TIME_TOLERANCE
    eye = torch.eye(demo.numel(), dtype=torch.bool, device=demo.device)
    return same & near & ~eye, same & far


def training_metrics(
    dist: torch.Tensor, pos: torch.Tensor, neg: torch.Tensor, margin: float
) -> dict[str, torch.Tensor]:
    """The paper's monitored metrics (module docstring) from distances and masks."""
    valid = pos.any(1) & neg.any(1)
    d_ap = torch.where(pos, dist, -math.inf).amax(1)
    d_an = torch.where(neg, dist, math.inf).amin(1)
    semi = neg & (dist > d_ap[:, None]) & (dist < d_ap[:, None] + margin) & valid[:, None]
    n_valid = valid.sum()
    closer = ((d_ap < d_an) & valid).sum()
    frac = closer.float() / n_valid.clamp(min=1).float()
    return {
        "semi_hard_triplets": semi.sum().float(),
        "frac_pos_closer": frac,
        "num_anchors": n_valid.float(),
    }


def view_metrics(
    dist: torch.Tensor,
    demo: torch.Tensor,
    time: torch.Tensor,
    camera: torch.Tensor,
    far: float = 3.0,
) -> dict[str, torch.Tensor]:
    """``single_view_order`` and ``cross_view_match`` (module docstring) of a batch's (B, B) squared
    distances; ``cross_view_match`` only with two cameras or more. Every pair and triplet lies within one
    demo, so the work is done demo by demo: memory grows with a demo's frames cubed, not the batch's."""
    counts = torch.zeros(4, dtype=torch.float64)  # concordant pairs, pairs, matched triplets, triplets
    for d in torch.unique(demo).tolist():
        idx = (demo == d).nonzero(as_tuple=True)[0]
        dd, t, cam = dist[idx][:, idx], time[idx].double(), camera[idx]
        same_cam = cam[:, None] == cam[None, :]
        gap = (t[:, None] - t[None, :]).abs()
        own = same_cam & ~torch.eye(idx.numel(), dtype=torch.bool, device=dist.device)
        closer = dd[:, :, None] < dd[:, None, :]
        # (a, j, k): j nearer in time than k, both of a's camera; concordant when nearer in the embedding
        pairs = own[:, :, None] & own[:, None, :] & (gap[:, :, None] + TIME_TOLERANCE < gap[:, None, :])
        other = ~same_cam & (gap <= TIME_TOLERANCE)
        triplets = other[:, :, None] & (same_cam & (gap >= far))[:, None, :]
        found = [(pairs & closer).sum(), pairs.sum(), (triplets & closer).sum(), triplets.sum()]
        counts += torch.stack(found).cpu().double()
    out = {"single_view_order": (counts[0] / counts[1].clamp(min=1)).float().to(dist.device)}
    if bool((camera[:, None] != camera[None, :]).any()):
        out["cross_view_match"] = (counts[2] / counts[3].clamp(min=1)).float().to(dist.device)
    return out


def _check_inputs(
    embeddings: torch.Tensor,
    demo: torch.Tensor,
    time: torch.Tensor,
    eps: float,
    margin: float,
    min_negative: float | None = None,
) -> None:
    if embeddings.ndim != 2:
        raise FoldlabError(f"miner: embeddings must be (B, d); got shape {tuple(embeddings.shape)}")
    b = embeddings.shape[0]
    for name, t in (("demo", demo), ("time", time)):
        if t.shape != (b,):
            raise FoldlabError(
                f"miner: {name} must be ({b},) like the embeddings' batch; got "
                f"{tuple(t.shape)}"
            )
    if not (eps >= 0 and math.isfinite(eps)):
        raise FoldlabError(f"miner: eps (seconds) must be a finite number >= 0; got {eps!r}")
    if not (margin > 0 and math.isfinite(margin)):
        raise FoldlabError(f"miner: margin must be a finite number > 0; got {margin!r}")
    if min_negative is not None and not (math.isfinite(min_negative) and min_negative >= eps):
        raise FoldlabError(
            f"miner: min_negative (seconds) must be a finite number >= eps ({eps}); got {min_negative!r}"
        )


class Miner:
    """Base class: computes distances, masks and metrics; subclasses choose the triplets in :meth:`select`.

    ``set_progress(fraction)`` tells the miner how far training is (0 = start, 1 = end); miners with a
    curriculum read ``self.progress``. All work is vectorised over the batch and runs under ``no_grad``:
    the loss is computed by the model from the returned indices, with gradients.
    """

    def __init__(self) -> None:
        self.progress = 0.0

    def set_progress(self, fraction: float) -> None:
        """Set training progress in [0, 1] (values outside are clipped; NaN is an error)."""
        fraction = float(fraction)
        if math.isnan(fraction):
            raise FoldlabError("miner: set_progress got NaN; expected a training fraction in [0, 1]")
        self.progress = min(1.0, max(0.0, fraction))

    def select(
        self, dist: torch.Tensor, pos: torch.Tensor, neg: torch.Tensor, *, margin: float
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Return (anchor, positive, negative) index tensors from (B, B) distances and masks."""
        raise NotImplementedError(f"{type(self).__name__} must implement select() or mine()")

    def extra_metrics(self) -> dict[str, float]:
        """Miner-specific values to log beside the standard metrics (e.g. the curriculum's difficulty)."""
        return {}

    @torch.no_grad()
    def mine(
        self,
        embeddings: torch.Tensor,
        demo: torch.Tensor,
        time: torch.Tensor,
        *,
        eps: float,
        margin: float,
        min_negative: float | None = None,
    ) -> Triplets:
        """Mine triplets from a batch: embeddings (B, d), demo (B,) ids, time (B,) seconds; negatives are
        more than ``min_negative`` seconds from their anchor (default ``eps``: every frame not a positive)."""
        _check_inputs(embeddings, demo, time, eps, margin, min_negative)
        dist = pairwise_sq_distances(embeddings.detach())
        pos, neg = pair_masks(demo.to(dist.device), time.to(dist.device), eps, min_negative)
        anchor, positive, negative = self.select(dist, pos, neg, margin=margin)
        metrics = training_metrics(dist, pos, neg, margin)
        metrics["num_triplets"] = torch.tensor(float(anchor.numel()), device=dist.device)
        for key, value in self.extra_metrics().items():
            metrics[key] = torch.as_tensor(value, dtype=torch.float32, device=dist.device)
        return Triplets(anchor.long(), positive.long(), negative.long(), metrics)

    def __repr__(self) -> str:
        return f"{type(self).__name__}()"


def valid_anchors(pos: torch.Tensor, neg: torch.Tensor) -> torch.Tensor:
    """Boolean (B,): anchors with at least one positive and one negative."""
    return pos.any(1) & neg.any(1)


def hardest_positive(dist: torch.Tensor, pos: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Per anchor, (index, distance) of the farthest positive; lowest index on ties."""
    masked = torch.where(pos, dist, -math.inf)
    index = masked.argmax(1)
    return index, masked.gather(1, index[:, None])[:, 0]


def hardest_negative(dist: torch.Tensor, neg: torch.Tensor) -> torch.Tensor:
    """Per anchor, index of the nearest negative; lowest index on ties."""
    return torch.where(neg, dist, math.inf).argmin(1)

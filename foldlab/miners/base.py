"""The miner contract: embeddings + (demo, time) -> triplets and the paper's training metrics.

Definitions (DESIGN.md §3), for anchor ``a`` over a batch of B frames:

* positives ``P(a)``: same demo, ``|t' - t| <= eps`` seconds, any camera, excluding ``a`` itself;
* negatives ``N(a)``: same demo, ``|t' - t| > eps`` (frames of other demos are neither); with
  ``min_negative`` (seconds, >= eps), ``|t' - t| > min_negative``: the frames in between are neither, so
  that the embedding is not asked to tell apart moments too close for the task's state to have changed;
* margins: ``margin`` for every (anchor, negative); with ``graded_margin`` (seconds),
  ``margin * min(1, |t_n - t_a| / graded_margin)``: a negative close in time need only be a little farther
  than the positive, one far in time the full margin (:func:`pair_margins`);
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
    "check_mining_options",
    "hardest_negative",
    "hardest_positive",
    "pair_margins",
    "pair_masks",
    "pairwise_sq_distances",
    "time_gaps",
    "training_metrics",
    "valid_anchors",
    "view_metrics",
]

TIME_TOLERANCE = 1e-4  # seconds; far below any frame period, above float32 rounding of frame / fps


@dataclass
class Triplets:
    """Mined triplets as batch indices (each (K,) int64), the batch's training metrics and, with a graded
    margin, each triplet's own margin ((K,) float32; ``None``: the loss's scalar margin for all)."""

    anchor: torch.Tensor
    positive: torch.Tensor
    negative: torch.Tensor
    metrics: dict[str, torch.Tensor] = field(default_factory=dict)
    margin: torch.Tensor | None = None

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


def time_gaps(time: torch.Tensor) -> torch.Tensor:
    """(B, B) float64 |t_i - t_j| in seconds: what the pair masks and graded margins are defined on."""
    return (time[:, None].double() - time[None, :].double()).abs()


def pair_masks(
    demo: torch.Tensor, time: torch.Tensor, eps: float, min_negative: float | None = None
) -> tuple[torch.Tensor, torch.Tensor]:
    """(B, B) boolean masks ``(positive, negative)`` from demo ids and times in seconds.

    ``min_negative`` (default ``eps``): a negative is more than this many seconds from its anchor."""
    same = demo[:, None] == demo[None, :]
    dt = time_gaps(time)
    near = dt <= eps + TIME_TOLERANCE
    far = ~near if min_negative is None else dt > min_negative + TIME_TOLERANCE
    eye = torch.eye(demo.numel(), dtype=torch.bool, device=demo.device)
    return same & near & ~eye, same & far


def pair_margins(time: torch.Tensor, margin: float, graded_margin: float) -> torch.Tensor:
    """(B, B) float32 margins ``margin * min(1, |dt| / graded_margin)`` from times in seconds.

    Why: the paper's margin asks a negative 0.6 s from its anchor, which differs from it mostly by the arms'
    pose, to be as far as one a whole step away. Graded, fine timing stays in the embedding (a near negative
    is still farther than the positive) as a small distance, and changes of the task's state are large ones.
    """
    return (margin * (time_gaps(time) / graded_margin).clamp(max=1.0)).float()


def training_metrics(
    dist: torch.Tensor, pos: torch.Tensor, neg: torch.Tensor, margin: float | torch.Tensor
) -> dict[str, torch.Tensor]:
    """The paper's monitored metrics (module docstring) from distances and masks; ``margin`` a number or
    (B, B) per-pair margins."""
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
        dd, cam = dist[idx][:, idx], camera[idx]
        same_cam = cam[:, None] == cam[None, :]
        gap = time_gaps(time[idx])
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


def check_mining_options(
    eps: float,
    margin: float,
    min_negative: float | None = None,
    graded_margin: float | None = None,
    *,
    owner: str = "miner",
    names: dict[str, str] | None = None,
) -> None:
    """Raise a :class:`FoldlabError` for an invalid eps, margin, negative window or graded margin.

    One check for the miner's arguments and the model's options alike: ``owner`` starts the message and
    ``names`` maps each argument to the option's name as the user wrote it (``{"eps": "eps_seconds"}``).
    """
    name = {key: key for key in ("eps", "margin", "min_negative", "graded_margin")} | (names or {})
    if not (eps >= 0 and math.isfinite(eps)):
        raise FoldlabError(f"{owner}: {name['eps']} must be a finite number of seconds >= 0; got {eps!r}")
    if not (margin > 0 and math.isfinite(margin)):
        raise FoldlabError(f"{owner}: {name['margin']} must be a finite number > 0; got {margin!r}")
    if min_negative is not None and not (math.isfinite(min_negative) and min_negative >= eps):
        raise FoldlabError(
            f"{owner}: {name['min_negative']} must be a finite number of seconds >= {name['eps']} ({eps}), "
            f"or null for the paper's negatives; got {min_negative!r}"
        )
    if graded_margin is not None and not (math.isfinite(graded_margin) and graded_margin > 0):
        raise FoldlabError(
            f"{owner}: {name['graded_margin']} must be a finite number of seconds > 0, or null for the "
            f"paper's constant margin; got {graded_margin!r}"
        )


def _check_inputs(embeddings: torch.Tensor, demo: torch.Tensor, time: torch.Tensor) -> None:
    if embeddings.ndim != 2:
        raise FoldlabError(f"miner: embeddings must be (B, d); got shape {tuple(embeddings.shape)}")
    b = embeddings.shape[0]
    for name, t in (("demo", demo), ("time", time)):
        if t.shape != (b,):
            raise FoldlabError(
                f"miner: {name} must be ({b},) like the embeddings' batch; got "
                f"{tuple(t.shape)}"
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
        self, dist: torch.Tensor, pos: torch.Tensor, neg: torch.Tensor, *, margin: float | torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Return (anchor, positive, negative) index tensors from (B, B) distances and masks.

        ``margin`` is a number, or with a graded margin a (B, B) tensor: row ``a``, column ``n`` is the
        margin of (a, ., n)."""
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
        graded_margin: float | None = None,
    ) -> Triplets:
        """Mine triplets from a batch: embeddings (B, d), demo (B,) ids, time (B,) seconds; negatives are
        more than ``min_negative`` seconds from their anchor (default ``eps``: every frame not a positive);
        with ``graded_margin`` each (anchor, negative) has its own margin (:func:`pair_margins`), which the
        miner selects with and the returned triplets carry for the loss."""
        _check_inputs(embeddings, demo, time)
        check_mining_options(eps, margin, min_negative, graded_margin)
        dist = pairwise_sq_distances(embeddings.detach())
        time = time.to(dist.device)
        pos, neg = pair_masks(demo.to(dist.device), time, eps, min_negative)
        margins = margin if graded_margin is None else pair_margins(time, margin, graded_margin)
        anchor, positive, negative = self.select(dist, pos, neg, margin=margins)
        metrics = training_metrics(dist, pos, neg, margins)
        metrics["num_triplets"] = torch.tensor(float(anchor.numel()), device=dist.device)
        for key, value in self.extra_metrics().items():
            metrics[key] = torch.as_tensor(value, dtype=torch.float32, device=dist.device)
        anchor, positive, negative = anchor.long(), positive.long(), negative.long()
        per = None if graded_margin is None else margins[anchor, negative]
        return Triplets(anchor, positive, negative, metrics, per)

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

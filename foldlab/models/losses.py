"""Extra terms of the training loss, each off unless configured (``TCNModule(loss_terms=...)``).

The paper's loss is the time-contrastive triplet loss alone. Three label-free terms aim at an embedding of the
task's state that is shared across demos and cameras, rather than of whatever moves with time in one demo:

* ``cross_view_weight`` (paper §4.1, multi-view TCN): triplets whose positive comes from another camera than
  the anchor weigh this much more in the triplet mean (1 = the paper's plain mean). Such a positive shows the
  same moment from elsewhere, so what they pull together is the scene's state, not one view's pixels.
* ``tcc``: TCC's cycle-back loss (Dwibedi et al. 2019, "Temporal Cycle-Consistency Learning"): for every
  pair of sequences (demo, camera) of *different* demos in the batch, each frame's soft nearest neighbour in
  the other sequence must cycle back to the frame itself. Sequences are the batch's sampled time steps of one
  demo and camera, in time order; the target is the frame's rank. Frames of two demos at the same
  stage are pulled together even where their arms differ, which a within-demo triplet never asks.
  ``variant: classification`` (default) is TCC's cycle-back classification (cross-entropy of the cycled-back
  distribution against the frame); ``regression`` is its regression with variance, which rewards a collapsed
  embedding here (all frames alike: a uniform cycle-back, a large variance) and collapsed the first screening
  run.

* ``cross_demo``: negatives from *other* demos. For each anchor, frames of the batch's other demos whose place
  in their demo (``position``: 0 at the first frame, 1 at the last) is at least ``gap`` from the anchor's
  must be farther than the anchor's hardest positive, by the margin: ``[d(a, p*) - d(a, n) + margin]_+``,
  averaged over the pairs that violate it. The paper's triplets never compare two demos, so nothing stops an
  early frame of one demo from lying next to a late frame of another (a shirt of the same colour, arms in
  the same place), which is what a nearest-neighbour alignment across demos then matches. The only prior is
  coarse and holds for any demo of the task: frames half a demo apart are not the same stage. No frame of
  another demo is ever a positive, so the term cannot teach the clock. ``warmup`` (a share of the run) ramps
  its weight up from 0, so that a look is learnt before demos are compared (at full weight from step 0 it
  stalled learning on the shifted look: README "Training", seventeenth round).

``LossTerms.from_spec({"tcc": {"weight": 0.1, "temperature": 0.1}, "cross_view_weight": 2.0})`` builds them;
``None`` or ``{}`` is the paper's loss exactly.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import torch

from foldlab.errors import FoldlabError
from foldlab.miners.base import Triplets, pair_masks

__all__ = [
    "CROSS_DEMO_HEADS",
    "TCC_VARIANTS",
    "CrossDemoLoss",
    "LossTerms",
    "TCCLoss",
    "cross_demo_loss",
    "tcc_cycle_loss",
    "weighted_triplet_margin_loss",
]

TCC_VARIANTS = ("classification", "regression")
CROSS_DEMO_HEADS = ("main", "guide")  # which embedding the cross_demo term trains


def weighted_triplet_margin_loss(
    embeddings: torch.Tensor,
    triplets: Triplets,
    margin: float,
    camera: torch.Tensor,
    cross_view_weight: float,
) -> torch.Tensor:
    """The triplet loss with triplets whose positive is in another camera weighted ``cross_view_weight``.

    ``sum_k w_k [d(a_k, p_k) - d(a_k, n_k) + margin]_+ / sum_k w_k``: with weight 1 the plain mean.
    """
    if len(triplets) == 0:
        return embeddings.float().sum() * 0.0
    x = embeddings.float()
    a, p, n = x[triplets.anchor], x[triplets.positive], x[triplets.negative]
    m = margin if triplets.margin is None else triplets.margin.to(x.device)  # a graded margin's own
    hinge = torch.relu((a - p).pow(2).sum(-1) - (a - n).pow(2).sum(-1) + m)
    other = camera[triplets.anchor] != camera[triplets.positive]
    w = torch.where(other, float(cross_view_weight), 1.0).to(hinge.dtype)
    return (w * hinge).sum() / w.sum()


def _sequences(
    demo: torch.Tensor, camera: torch.Tensor, time: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """Batch indices of each (demo, camera) sequence in time order (G, S), and each sequence's demo (G,).

    Sequences of another length than the most common one (a demo drawn twice in a batch) are left out.
    """
    key = demo.long() * (int(camera.max()) + 1) + camera.long()
    groups, counts = torch.unique(key, return_counts=True)
    length = int(torch.mode(counts).values)
    rows = []
    for g in groups[counts == length].tolist():
        idx = (key == g).nonzero()[:, 0]
        rows.append(idx[torch.argsort(time[idx], stable=True)])
    seq = torch.stack(rows) if rows else torch.empty(0, length, dtype=torch.long)
    return seq, demo[seq[:, 0]] if rows else demo[:0]


def tcc_cycle_loss(
    embeddings: torch.Tensor,
    demo: torch.Tensor,
    camera: torch.Tensor,
    time: torch.Tensor,
    temperature: float = 0.1,
    variance_lambda: float = 1e-3,
    variant: str = "classification",
) -> torch.Tensor:
    """TCC's cycle-back loss over every ordered pair of sequences of different demos.

    For frame i of sequence u and sequence v: ``alpha = softmax_j(-|u_i - v_j|^2 / T)``,
    ``v~ = sum_j alpha_j v_j``,
    ``beta = softmax_k(-|v~ - u_k|^2 / T)``. ``classification``: the loss is ``-log beta_i``; ``regression``:
    with ``mu = sum_k beta_k k`` and ``var = sum_k beta_k (k - mu)^2``, ``(i - mu)^2 / var + variance_lambda *
    log var``. Averaged over (u, v, i). Zero (connected to the graph) when the batch has no two demos.
    """
    if variant not in TCC_VARIANTS:
        raise FoldlabError(f"tcc: variant must be one of {TCC_VARIANTS}; got {variant!r}")
    seq, seq_demo = _sequences(demo, camera, time)
    if len(seq) < 2 or seq.shape[1] < 2:
        return embeddings.float().sum() * 0.0
    x = embeddings.float()[seq]  # (G, S, d)
    g, s, _ = x.shape
    d_uv = torch.cdist(x[:, None].expand(g, g, s, -1), x[None].expand(g, g, s, -1)).pow(2)  # (u, v, i, j)
    alpha = torch.softmax(-d_uv / temperature, dim=-1)
    soft = alpha @ x[None].expand(g, g, s, -1)  # (u, v, i, d): u_i's soft nearest neighbour in v
    d_back = torch.cdist(soft, x[:, None].expand(g, g, s, -1)).pow(2)  # (u, v, i, k)
    k = torch.arange(s, dtype=x.dtype, device=x.device)
    if variant == "classification":
        log_beta = torch.log_softmax(-d_back / temperature, dim=-1)
        per = -torch.diagonal(log_beta, dim1=-2, dim2=-1)  # (u, v, i): -log beta_i, the target of i is i
    else:
        beta = torch.softmax(-d_back / temperature, dim=-1)
        mu = beta @ k
        var = (beta * (k - mu[..., None]).pow(2)).sum(-1).clamp_min(1e-6)
        per = (k - mu).pow(2) / var + variance_lambda * var.log()
    pairs = seq_demo[:, None] != seq_demo[None, :]
    if not bool(pairs.any()):
        return embeddings.float().sum() * 0.0
    return per[pairs].mean()


@dataclass(frozen=True)
class TCCLoss:
    """The ``tcc`` term: ``weight * tcc_cycle_loss(...)``."""

    weight: float = 0.1
    temperature: float = 0.1
    variance_lambda: float = 1e-3
    variant: str = "classification"

    def __call__(self, embeddings: torch.Tensor, batch: Mapping[str, torch.Tensor]) -> torch.Tensor:
        return self.weight * tcc_cycle_loss(
            embeddings,
            batch["demo"],
            batch["camera"],
            batch["time"],
            self.temperature,
            self.variance_lambda,
            self.variant,
        )


def cross_demo_loss(
    embeddings: torch.Tensor,
    demo: torch.Tensor,
    time: torch.Tensor,
    position: torch.Tensor,
    eps: float,
    margin: float,
    gap: float = 0.5,
) -> torch.Tensor:
    """``[d(a, p*) - d(a, n) + margin]_+`` over anchors ``a`` (with a positive: same demo, ``|dt| <= eps``
    seconds, another image) and negatives ``n`` of other demos with ``|position_n - position_a| >= gap``;
    ``p*`` is the anchor's farthest positive; ``d`` the squared Euclidean distance. The mean over the pairs
    whose hinge is > 0 (0, connected to the graph, when none is), so that the pairs already apart do not
    dilute the few that are not."""
    x = embeddings.float()
    d = (x[:, None] - x[None]).pow(2).sum(-1)
    pos, _ = pair_masks(demo, time, eps)  # the miners' positives
    far = (position[:, None].double() - position[None, :].double()).abs() >= gap
    neg = (demo[:, None] != demo[None, :]) & far
    has = pos.any(1) & neg.any(1)
    if not bool(has.any()):
        return x.sum() * 0.0
    hardest_pos = torch.where(pos, d, torch.zeros_like(d)).max(1).values
    hinge = torch.relu(hardest_pos[:, None] - d + margin)
    active = neg & has[:, None] & (hinge > 0)
    if not bool(active.any()):
        return x.sum() * 0.0
    return hinge[active].mean()


@dataclass(frozen=True)
class CrossDemoLoss:
    """The ``cross_demo`` term: ``weight * cross_demo_loss(...)`` with the model's eps and margin."""

    weight: float = 1.0
    gap: float = 0.5
    warmup: float = 0.0  # share of the run over which the weight ramps up from 0 (0: full weight from step 0)
    head: str = "main"  # which embedding it trains: "main", or "guide" (the guide head's half; needs one)

    def scale(self, progress: float) -> float:
        """The weight at ``progress`` (the share of the run done, as the miner's curriculum reads it)."""
        return self.weight * (1.0 if self.warmup <= 0 else min(1.0, max(0.0, progress) / self.warmup))

    def __call__(
        self,
        embeddings: torch.Tensor,
        batch: Mapping[str, torch.Tensor],
        eps: float,
        margin: float,
        progress: float = 1.0,
    ) -> torch.Tensor:
        if "position" not in batch:
            raise FoldlabError(
                "loss_terms.cross_demo needs the batch's 'position' (each frame's place in its demo, 0..1), "
                "which foldlab's TimeContrastiveDataset gives; a custom data module must add it"
            )
        return self.scale(progress) * cross_demo_loss(
            embeddings, batch["demo"], batch["time"], batch["position"], eps, margin, self.gap
        )


@dataclass(frozen=True)
class LossTerms:
    """The configured extra terms: ``cross_view_weight`` of the triplet mean and an optional TCC term."""

    cross_view_weight: float = 1.0
    tcc: TCCLoss | None = None
    cross_demo: CrossDemoLoss | None = None

    @classmethod
    def from_spec(cls, spec: Mapping[str, Any] | None) -> LossTerms:
        if spec is None:
            return cls()
        if not isinstance(spec, Mapping):
            raise FoldlabError(
                f"loss_terms: expected a mapping such as {{tcc: {{weight: 0.1}}}}; got {spec!r}"
            )
        unknown = sorted(set(spec) - {"cross_view_weight", "tcc", "cross_demo"})
        if unknown:
            raise FoldlabError(
                f"loss_terms: unknown term(s) {unknown}; accepted: cross_view_weight, tcc, cross_demo"
            )
        cvw = float(spec.get("cross_view_weight", 1.0))
        if not cvw > 0:
            raise FoldlabError(f"loss_terms.cross_view_weight must be > 0 (1 = the paper's mean); got {cvw}")
        tcc = spec.get("tcc")
        if tcc is not None and tcc is not False:
            opts = {} if tcc is True else dict(tcc)
            bad = sorted(set(opts) - {"weight", "temperature", "variance_lambda", "variant"})
            if bad:
                raise FoldlabError(
                    f"loss_terms.tcc: unknown option(s) {bad}; accepted: weight, temperature, "
                    "variance_lambda, variant"
                )
            variant = str(opts.pop("variant", "classification"))
            if variant not in TCC_VARIANTS:
                raise FoldlabError(f"loss_terms.tcc.variant: one of {TCC_VARIANTS}; got {variant!r}")
            tcc = TCCLoss(**{k: float(v) for k, v in opts.items()}, variant=variant)
            if not (tcc.weight >= 0 and tcc.temperature > 0 and tcc.variance_lambda >= 0):
                raise FoldlabError(
                    f"loss_terms.tcc: weight >= 0, temperature > 0, variance_lambda >= 0; got {tcc}"
                )
        else:
            tcc = None
        return cls(cross_view_weight=cvw, tcc=tcc, cross_demo=_cross_demo(spec.get("cross_demo")))

    @property
    def active(self) -> bool:
        return self.cross_view_weight != 1.0 or self.tcc is not None or self.cross_demo is not None


def _cross_demo(spec: Any) -> CrossDemoLoss | None:
    if spec is None or spec is False:
        return None
    opts = {} if spec is True else spec
    if not isinstance(opts, Mapping):
        raise FoldlabError(
            f"loss_terms.cross_demo: expected a mapping such as {{weight: 1.0, gap: 0.5}}; got {spec!r}"
        )
    bad = sorted(set(opts) - {"weight", "gap", "warmup", "head"})
    if bad:
        raise FoldlabError(
            f"loss_terms.cross_demo: unknown option(s) {bad}; accepted: weight, gap, warmup, head"
        )
    head = opts.get("head", "main")
    if head not in CROSS_DEMO_HEADS:
        raise FoldlabError(
            f"loss_terms.cross_demo.head: {head!r}; expected one of {', '.join(CROSS_DEMO_HEADS)} "
            "(guide: the guide head's half, for a model with model.guide_negative_seconds)"
        )
    term = CrossDemoLoss(**{k: float(v) for k, v in opts.items() if k != "head"}, head=head)
    if not (term.weight >= 0 and 0 < term.gap <= 1 and 0 <= term.warmup <= 1):
        raise FoldlabError(
            "loss_terms.cross_demo: weight >= 0, gap in (0, 1] (a share of a demo) and warmup in [0, 1] "
            f"(a share of the run); got {term}"
        )
    return term

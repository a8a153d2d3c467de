"""The time-contrastive network: :class:`TCN` (backbone + head) and :class:`TCNModule` (Lightning training).

Training step (paper Algorithm 1, DESIGN.md §3): embed the batch, mine triplets with the configured
miner (no gradients), then the triplet loss ``mean_k [d(a_k, p_k) - d(a_k, n_k) + margin]_+`` on squared
Euclidean distances, averaged over the mined anchors, with gradients. Logged every training step and
per validation epoch (``sync_dist=True``, so DDP averages over ranks): ``{train,val}/loss``,
``/semi_hard_triplets``, ``/frac_pos_closer``, plus ``/num_anchors``, ``/num_triplets`` and miner extras.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from functools import partial
from typing import Any

import lightning as L
import torch
import torch.nn.functional as F
from lightning.pytorch.utilities import rank_zero_warn
from torch import nn

from foldlab.errors import FoldlabError
from foldlab.miners.base import (
    Miner,
    Triplets,
    check_mining_options,
    pair_masks,
    pairwise_sq_distances,
    training_metrics,
    view_metrics,
)
from foldlab.models.head import EmbeddingHead
from foldlab.models.losses import LossTerms, weighted_triplet_margin_loss
from foldlab.registry import BACKBONES, MINERS, BackboneSpec, MinerSpec

__all__ = ["LR_SCHEDULES", "TCN", "TCNModule", "lr_factor", "triplet_margin_loss"]


def _register_spec_types() -> None:
    """Teach jsonargparse (LightningCLI, and ``load_from_checkpoint`` of a LightningCLI run) the registry
    spec types: checked at parse time, so ``--print_config`` catches a typo, and kept as plain values."""
    try:
        from jsonargparse.typing import register_type
    except ImportError:  # jsonargparse comes with LightningCLI; without it nothing parses these types
        return
    for spec_type in (BackboneSpec, MinerSpec):
        register_type(spec_type, serializer=_plain, deserializer=spec_type.check,
                      type_check=lambda value, _type: False)


def _plain(value: Any) -> Any:
    return value


_register_spec_types()


def triplet_margin_loss(embeddings: torch.Tensor, triplets: Triplets, margin: float) -> torch.Tensor:
    """``mean [d(a, p) - d(a, n) + margin]_+`` over the triplets, d = squared Euclidean (float32); the
    triplets' own margins where they carry them (a graded margin), else ``margin``.

    With no triplet the result is ``0 * sum(embeddings)``: zero, yet connected to every parameter, so
    that DDP's gradient all-reduce still sees all of them.
    """
    if len(triplets) == 0:
        return embeddings.float().sum() * 0.0
    x = embeddings.float()
    a, p, n = x[triplets.anchor], x[triplets.positive], x[triplets.negative]
    d_ap = (a - p).pow(2).sum(-1)
    d_an = (a - n).pow(2).sum(-1)
    m = margin if triplets.margin is None else triplets.margin.to(x.device)
    return torch.relu(d_ap - d_an + m).mean()


_POOLED = "the guide reads the features averaged over k x k cells"
_SUBSAMPLED = "the guide trains on every k-th moment of a batch"


def _check_factor(owner: str, name: str, value: Any, meaning: str) -> None:
    """A guide option k: an int >= 1, where 1 leaves the guide as it is."""
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise FoldlabError(f"{owner}: {name} must be an int >= 1 (k: {meaning}; 1: off); got {value!r}")


class TCN(nn.Module):
    """Backbone + :class:`EmbeddingHead`: images (B, 3, H, W) in [0, 1] -> embeddings (B, d).

    With a ``guide`` head on the same backbone the embedding is ``[head | guide]`` (B, 2 d), each half
    normalised as its head says (:class:`foldlab.aligners.guided_dtw.GuidedDTW` reads the halves).
    ``guide_detached`` feeds the guide the features without their gradient: its loss then trains the guide
    head alone, and the backbone and main head train exactly as they would without it. ``guide_pool`` k > 1
    averages the features over k x k cells before the guide reads them (about k^2 times less work in its
    convs: the guide tells stages apart seconds apart, which needs less detail than the main head)."""

    def __init__(
        self,
        backbone: nn.Module,
        head: EmbeddingHead,
        *,
        channels_last: bool = False,
        guide: EmbeddingHead | None = None,
        guide_detached: bool = False,
        guide_pool: int = 1,
    ) -> None:
        super().__init__()
        if guide_detached and guide is None:
            raise FoldlabError("TCN: guide_detached needs a guide head; pass guide= or leave it False")
        _check_factor("TCN", "guide_pool", guide_pool, _POOLED)
        if guide_pool > 1 and guide is None:
            raise FoldlabError("TCN: guide_pool needs a guide head; pass guide= or leave it 1")
        if not hasattr(backbone, "out_channels"):
            raise TypeError(f"TCN: the backbone {type(backbone).__name__} has no out_channels attribute")
        self.backbone = backbone
        self.head = head
        self.guide = guide
        self.guide_detached = bool(guide_detached)
        self.guide_pool = guide_pool
        self.channels_last = bool(channels_last)
        if self.channels_last:
            self.to(memory_format=torch.channels_last)

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        features = self.features(images)
        if self.guide is None:
            return self.head(features)
        return torch.cat([self.head(features), self.guide_embedding(features)], 1)

    def features(self, images: torch.Tensor) -> torch.Tensor:
        """The backbone's feature maps (B, C, h, w), which both heads read."""
        if images.ndim != 4 or images.shape[1] != 3:
            raise FoldlabError(
                f"TCN: images must be (B, 3, H, W) floats in [0, 1]; got shape {tuple(images.shape)}"
            )
        if self.channels_last:
            images = images.contiguous(memory_format=torch.channels_last)
        return self.backbone(images)

    def guide_embedding(self, features: torch.Tensor) -> torch.Tensor:
        """The guide half from :meth:`features` (of all images or of some: training may give it a subset)."""
        if self.guide is None:
            raise FoldlabError("TCN: this model has no guide head")
        guide_features = features.detach() if self.guide_detached else features
        if self.guide_pool > 1:  # ceil_mode: a last partial cell is averaged over what it has, not dropped
            guide_features = F.avg_pool2d(guide_features, self.guide_pool, ceil_mode=True)
        return self.guide(guide_features)

    def embed(self, images: torch.Tensor) -> torch.Tensor:
        """Embeddings without gradients (the caller chooses train/eval mode; inference wants ``eval()``)."""
        with torch.no_grad():
            return self(images)


def _backbone_spec(spec: str | Mapping[str, Any]) -> dict[str, Any]:
    if isinstance(spec, str):
        return {"name": spec}
    if isinstance(spec, Mapping):
        return dict(spec)
    raise TypeError(
        f"TCNModule: backbone must be a registered name or a mapping such as "
        f"{{'name': 'densenet121', 'pretrained': True, 'freeze': False}}; got {type(spec).__name__}"
    )


LR_SCHEDULES = ("constant", "cosine")


def lr_factor(step: int, *, total: float, schedule: str, warmup: float) -> float:
    """The learning rate at optimiser step ``step`` as a fraction of ``lr`` (see TCNModule's lr_schedule)."""
    fraction = min(1.0, step / total)
    if fraction < warmup:
        return min(1.0, (step + 1) / (warmup * total))
    if schedule == "constant":
        return 1.0
    ramp = (fraction - warmup) / (1.0 - warmup)
    return 0.5 * (1.0 + math.cos(math.pi * ramp))


class TCNModule(L.LightningModule):
    """Lightning training of a :class:`TCN` with time-contrastive triplet mining.

    Args:
        backbone: a ``BACKBONES`` spec: a name (``"densenet121"``) or a mapping with ``name`` and the
            factory's arguments (``pretrained: true | PATH``, ``freeze``, ``out_index``, ...).
        embedding_dim: d, the size of the embedding (Table 2: 32).
        miner: a ``MINERS`` spec (``"semi_hard"``, or a mapping with its options).
        margin: the triplet margin alpha on squared distances (Table 2: 0.2).
        eps_seconds: max |dt| between an anchor and a positive, in seconds (Table 2: 3 s).
        min_negative_seconds: min |dt| between an anchor and a negative, in seconds (>= ``eps_seconds``);
            ``None`` (the paper's) makes every frame of the demo that is not a positive a negative. Frames
            between the two are left out, so that moments too close for the task's state to have changed
            (where mainly the arms moved) are not pushed apart. ``val/frac_pos_closer`` is still measured
            with the paper's negatives, comparable with runs without the window and what checkpoints are
            picked by; the window's own, which saturates near 1, is ``val/frac_pos_closer_window``.
        graded_margin_seconds: ``None`` (the paper's) gives every negative the full ``margin``; a number W
            gives a negative |dt| seconds from its anchor the margin ``margin * min(1, |dt| / W)``: a moment
            just beyond eps must still be farther than the positive, but only a little, while one a step
            away (W or more) must be the full margin farther. Fine timing stays, as small distances; what
            dominates the embedding is what changes over W (:func:`foldlab.miners.base.pair_margins`).
        guide_negative_seconds: ``None`` (the paper's): one head. A number W adds a second head on the same
            backbone, the *guide*, trained with negatives only beyond W seconds (as ``min_negative_seconds``
            does for the main head): it learns what changes over W, the task's state, and little of the
            arms. The embedding becomes ``[main | guide]`` (2 x ``embedding_dim``), for the ``guided_dtw``
            aligner, which follows the main half within a band around the guide's path (README "Training",
            twelfth round). Logged: ``{train,val}/guide_loss`` and ``/guide_frac_pos_closer`` (the guide's
            own negatives); the loss is the sum of both heads'.
        guide_detached: ``False``: the guide's loss trains the shared backbone too (twelfth round), which
            changes what the main head learns. ``True``: the guide head reads the backbone's features without
            sending its gradient back (a stop-gradient), so the backbone and main head train exactly as a
            model without a guide does, step for step at the same seed, and the guide only learns to read
            the task's state from them. Needs ``guide_negative_seconds``.
        guide_conv_channels, guide_fc_dim: the guide head's sizes (``None``: the main head's
            ``conv_channels`` and ``fc_dim``); a lighter guide costs less training time. Its embedding has
            ``embedding_dim`` numbers either way, since ``guided_dtw`` splits the embedding into equal halves.
        guide_pool: 1 (default): the guide reads the backbone's feature maps as they are. k > 1: averaged
            over k x k cells first (16 x 16 maps become 8 x 8 at 2), which cuts the guide's conv work about
            k^2 times, keeping its channels; the main head still reads the full maps.
        guide_subsample: 1 (default): the guide's loss is computed on every image of a training batch. k > 1:
            on every k-th moment (demo, time) with all its cameras, the k-th turning with the step (about k
            times less guide work per step; validation and inference embed every image). The main head is
            trained on every image either way.
        lr, weight_decay: Adam's.
        lr_schedule: ``"constant"`` (the paper's) or ``"cosine"``: the rate decays from ``lr`` to 0 over
            training (``trainer.max_steps`` / ``max_epochs``), which settles the embedding at the end of a
            short run.
        lr_warmup: fraction of training over which the rate rises linearly from 0 to ``lr`` (either schedule).
        normalize: L2-normalise the embeddings (see :class:`EmbeddingHead` for why it is the default).
        fc_dim: width of the first fully connected layer (Fig. 5: 2048).
        conv_channels: the head's four conv layers' widths.
        pooling: ``"soft_argmax"`` (Fig. 5: each channel's expected image position),
            ``"soft_argmax+mean"`` (also each channel's mean activation: what is present, not only where,
            which does not move with the camera), or only what is present: ``"mean"`` (global average
            pooling) or ``"mean+max"``.
        image_size: the square frame size the model is trained at; evaluation resizes frames to it, and
            training refuses batches of another size.
        channels_last: channels-last memory format (faster convolutions on GPUs with AMP).
        loss_terms: extra label-free loss terms (:mod:`foldlab.models.losses`), off by default:
            ``{cross_view_weight: 2.0}`` weighs triplets with a positive from another camera more,
            ``{tcc: {weight: 0.1, temperature: 0.1}}`` adds TCC's cycle-consistency across the batch's demos
            (logged as ``{train,val}/tcc_loss``; ``/loss`` stays the triplet loss, comparable across configs),
            ``{cross_demo: {weight: 1.0, gap: 0.5, warmup: 0.0}}`` negatives from other demos at least ``gap``
            of a demo away, the weight ramped up over the first ``warmup`` of the run
            (``{train,val}/cross_demo_loss``); ``head: guide`` trains the guide head's half with it instead
            of the main one (with ``guide_detached`` it then leaves the backbone and main head as they are).

    The miner's curriculum follows ``global_step / trainer.estimated_stepping_batches``. Validation mines
    at progress 0 (the paper's strict semi-hard triplets), so that ``val/loss`` compares across epochs.
    A checkpoint rebuilds the model alone: ``TCNModule.load_from_checkpoint(path)`` (the backbone spec is
    saved with ``pretrained: false``, since the trained weights are in the checkpoint itself).
    """

    def __init__(
        self,
        backbone: BackboneSpec = "small_cnn",
        embedding_dim: int = 32,
        miner: MinerSpec = "semi_hard",
        margin: float = 0.2,
        eps_seconds: float = 3.0,
        min_negative_seconds: float | None = None,
        graded_margin_seconds: float | None = None,
        guide_negative_seconds: float | None = None,
        guide_detached: bool = False,
        guide_conv_channels: tuple[int, int, int, int] | None = None,
        guide_fc_dim: int | None = None,
        guide_pool: int = 1,
        guide_subsample: int = 1,
        lr: float = 1e-3,
        weight_decay: float = 0.0,
        lr_schedule: str = "constant",
        lr_warmup: float = 0.0,
        normalize: bool = True,
        fc_dim: int = 2048,
        conv_channels: tuple[int, int, int, int] = (128, 128, 64, 32),
        pooling: str = "soft_argmax",
        image_size: int = 64,
        channels_last: bool = False,
        loss_terms: dict[str, Any] | None = None,
    ) -> None:
        super().__init__()
        self.save_hyperparameters()
        check_mining_options(
            eps_seconds, margin, min_negative_seconds, graded_margin_seconds, owner="TCNModule",
            names={"eps": "eps_seconds", "min_negative": "min_negative_seconds",
                   "graded_margin": "graded_margin_seconds"},
        )
        check_mining_options(
            eps_seconds, margin, guide_negative_seconds, owner="TCNModule",
            names={"eps": "eps_seconds", "min_negative": "guide_negative_seconds"},
        )
        if guide_negative_seconds is None:
            given = {  # each option against its default (not ``in``: True == 1)
                "guide_detached": (guide_detached, False), "guide_conv_channels": (guide_conv_channels, None),
                "guide_fc_dim": (guide_fc_dim, None), "guide_pool": (guide_pool, 1),
                "guide_subsample": (guide_subsample, 1),
            }
            for name, (value, default) in given.items():
                if value != default or type(value) is not type(default):
                    raise FoldlabError(
                        f"TCNModule: {name}: {value!r} needs a guide head; set guide_negative_seconds "
                        f"(e.g. 2.0) or leave {name} out"
                    )
        _check_factor("TCNModule", "guide_pool", guide_pool, _POOLED)
        _check_factor("TCNModule", "guide_subsample", guide_subsample, _SUBSAMPLED)
        if not (lr > 0):
            raise FoldlabError(f"TCNModule: lr must be > 0; got {lr!r}")
        if lr_schedule not in LR_SCHEDULES:
            raise FoldlabError(f"TCNModule: lr_schedule must be one of {LR_SCHEDULES}; got {lr_schedule!r}")
        if not (0.0 <= lr_warmup < 1.0):
            raise FoldlabError(
                f"TCNModule: lr_warmup must be a fraction of training in [0, 1); got {lr_warmup!r}"
            )
        if int(image_size) < 8:
            raise FoldlabError(f"TCNModule: image_size must be an int >= 8 (pixels); got {image_size!r}")
        net = BACKBONES.build(_backbone_spec(backbone))
        def new_head(convs: Sequence[int], fc: int) -> EmbeddingHead:
            return EmbeddingHead(
                net.out_channels, embedding_dim, conv_channels=convs, fc_dim=fc, normalize=normalize,
                pooling=pooling,
            )

        head = new_head(conv_channels, fc_dim)
        guide = None
        if guide_negative_seconds is not None:
            # drawn on a fork of the global generator: the rest of the run (augmentation) sees the same random
            # numbers as without a guide, so a detached guide leaves the main head's training unchanged
            with torch.random.fork_rng(devices=[]):
                guide = new_head(
                    conv_channels if guide_conv_channels is None else guide_conv_channels,
                    fc_dim if guide_fc_dim is None else guide_fc_dim,
                )
        self.model = TCN(net, head, channels_last=channels_last, guide=guide, guide_detached=guide_detached,
                         guide_pool=guide_pool)
        self.loss_terms = LossTerms.from_spec(loss_terms)
        cross = self.loss_terms.cross_demo
        if cross is not None and cross.head == "guide" and guide is None:
            raise FoldlabError(
                "TCNModule: loss_terms.cross_demo.head is 'guide', but this model has no guide head; set "
                "model.guide_negative_seconds (e.g. 2.0) or use head: main"
            )
        built = MINERS.build(miner)
        if not isinstance(built, Miner) and not callable(getattr(built, "mine", None)):
            raise TypeError(f"TCNModule: miner {miner!r} built {type(built).__name__}, which has no mine()")
        self.miner = built
        self._total_steps: float | None = None

    # -- inference --------------------------------------------------------------------------------
    @property
    def output_dim(self) -> int:
        """The size of an embedding: ``embedding_dim``, twice that with a guide head."""
        return int(self.hparams.embedding_dim) * (1 if self.model.guide is None else 2)

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        return self.model(images)

    def embed(self, images: torch.Tensor) -> torch.Tensor:
        """(B, 3, H, W) in [0, 1] -> (B, d) embeddings, without gradients (call ``eval()`` first)."""
        return self.model.embed(images)

    def predict_step(self, batch: Any, batch_idx: int, dataloader_idx: int = 0) -> Any:
        """A tensor of images -> embeddings; a batch dict -> the dict's other keys plus ``embeddings``."""
        if isinstance(batch, Mapping):
            out = {k: v for k, v in batch.items() if k != "images"}
            out["embeddings"] = self.model(batch["images"])
            return out
        if isinstance(batch, (list, tuple)):
            batch = batch[0]
        return self.model(batch)

    # -- training ---------------------------------------------------------------------------------
    def _check_batch(self, batch: Mapping[str, torch.Tensor]) -> None:
        missing = [k for k in ("images", "demo", "time") if k not in batch]
        if missing:
            raise KeyError(f"TCNModule: the batch lacks {missing}; it needs images, demo, time (seconds)")
        h, w = batch["images"].shape[-2:]
        size = int(self.hparams.image_size)
        if (h, w) != (size, size):
            raise FoldlabError(
                f"TCNModule: batch images are {h}x{w} px but the model's image_size is {size}; set "
                f"model.image_size to the data's image_size (evaluation resizes frames to image_size)"
            )

    def _guide_moments(self, batch: Mapping[str, torch.Tensor], every: int) -> torch.Tensor | None:
        """Which images the guide trains on when ``guide_subsample`` is k > 1: every k-th moment (demo,
        time) of the batch with all its cameras, the k-th shifting with the step, so that over k steps it
        sees every moment. Chosen without drawing random numbers, so the rest of the run draws as without it.
        ``None``: every image."""
        if every <= 1:
            return None
        moments = torch.stack([batch["demo"].double(), batch["time"].double()], 1)
        _, moment = torch.unique(moments, dim=0, return_inverse=True)
        return torch.nonzero(moment % every == self.global_step % every).flatten()

    def _step(self, batch: Mapping[str, torch.Tensor], stage: str) -> torch.Tensor:
        self._check_batch(batch)
        guide, guided = None, None  # the guide half, and which images it is of (None: all)
        if self.model.guide is None:
            embeddings = self.model(batch["images"])
        else:  # [main | guide]: the main half is what the paper's loss trains, on every image
            features = self.model.features(batch["images"])
            embeddings = self.model.head(features)
            every = int(self.hparams.get("guide_subsample") or 1) if stage == "train" else 1
            guided = self._guide_moments(batch, every)
            guide = self.model.guide_embedding(features if guided is None else features[guided])
        eps, margin = float(self.hparams.eps_seconds), float(self.hparams.margin)
        window = self.hparams.get("min_negative_seconds")
        graded = self.hparams.get("graded_margin_seconds")
        # passed only when set, so that a plugin miner overriding mine() without the options still runs
        extra = {} if window is None else {"min_negative": float(window)}
        if graded is not None:
            extra["graded_margin"] = float(graded)
        triplets = self.miner.mine(
            embeddings.detach(), batch["demo"], batch["time"], eps=eps, margin=margin, **extra
        )
        terms = self.loss_terms
        if terms.cross_view_weight != 1.0:
            loss = weighted_triplet_margin_loss(
                embeddings, triplets, float(self.hparams.margin), batch["camera"], terms.cross_view_weight
            )
        else:
            loss = triplet_margin_loss(embeddings, triplets, float(self.hparams.margin))
        train = stage == "train"
        logs = {f"{stage}/loss": loss.detach()}
        if terms.tcc is not None:
            tcc = terms.tcc(embeddings, batch)
            logs[f"{stage}/tcc_loss"] = tcc.detach()
            loss = loss + tcc
        if terms.cross_demo is not None:
            ramp = self._progress() if train and terms.cross_demo.warmup > 0 else 1.0
            on, of = embeddings, batch
            if terms.cross_demo.head == "guide":  # the guide's half, of the images it was computed for
                on = guide
                if guided is not None:
                    of = {k: batch[k][guided] for k in ("demo", "time", "position") if k in batch}
            cross = terms.cross_demo(on, of, eps, margin, ramp)
            logs[f"{stage}/cross_demo_loss"] = cross.detach()
            loss = loss + cross
        logs.update({f"{stage}/{k}": v.float() for k, v in triplets.metrics.items()})
        if guide is not None:  # the guide head: the same loss with negatives only beyond its window
            far = float(self.hparams.guide_negative_seconds)
            demo, time = batch["demo"], batch["time"]
            if guided is not None:
                demo, time = demo[guided], time[guided]
            found = self.miner.mine(guide.detach(), demo, time, eps=eps, margin=margin, min_negative=far)
            guide_loss = triplet_margin_loss(guide, found, margin)
            logs[f"{stage}/guide_loss"] = guide_loss.detach()
            logs[f"{stage}/guide_frac_pos_closer"] = found.metrics["frac_pos_closer"].float()
            loss = loss + guide_loss
        if not train:  # which part fails: time on one view, or matching views (miners.base.view_metrics)
            dist = pairwise_sq_distances(embeddings)
            parts = view_metrics(dist, batch["demo"], batch["time"], batch["camera"])
            if window is not None:  # frac_pos_closer stays the paper's (comparable, what checkpoints go by)
                pos, neg = pair_masks(batch["demo"], batch["time"], eps)
                parts["frac_pos_closer_window"] = triplets.metrics["frac_pos_closer"]
                parts["frac_pos_closer"] = training_metrics(dist, pos, neg, margin)["frac_pos_closer"]
            logs.update({f"{stage}/{k}": v.float() for k, v in parts.items()})
        for key, value in logs.items():
            self.log(
                key, value, prog_bar=key.endswith(("/loss", "/frac_pos_closer")), on_step=train,
                on_epoch=not train, sync_dist=True, batch_size=embeddings.shape[0],
            )
        return loss

    def on_train_start(self) -> None:
        self._total_steps = None

    def _progress(self) -> float:
        if self._total_steps is None:
            try:
                total = float(self.trainer.estimated_stepping_batches)
            except Exception:  # no length known (iterable loader without max_steps)
                total = math.inf
            self._total_steps = total
            if not math.isfinite(total):
                rank_zero_warn(
                    "TCNModule: the training length is unknown (no max_steps / max_epochs, or a loader "
                    "without a length), so the miner's curriculum stays at its start; set trainer.max_steps "
                    "or max_epochs"
                )
        if not math.isfinite(self._total_steps) or self._total_steps <= 0:
            return 0.0
        return min(1.0, self.global_step / self._total_steps)

    def on_train_batch_start(self, batch: Any, batch_idx: int) -> None:
        self.miner.set_progress(self._progress())

    def training_step(self, batch: Mapping[str, torch.Tensor], batch_idx: int) -> torch.Tensor:
        if self._lr_scheduled:
            self.log("train/lr", self.optimizers().param_groups[0]["lr"], on_step=True, batch_size=1)
        return self._step(batch, "train")

    def on_validation_epoch_start(self) -> None:
        self.miner.set_progress(0.0)  # the next training batch sets it back to the curriculum

    def validation_step(self, batch: Mapping[str, torch.Tensor], batch_idx: int) -> torch.Tensor:
        return self._step(batch, "val")

    def on_test_epoch_start(self) -> None:
        self.miner.set_progress(0.0)  # as validation: the paper's strict semi-hard triplets

    def test_step(self, batch: Mapping[str, torch.Tensor], batch_idx: int) -> torch.Tensor:
        return self._step(batch, "test")

    @property
    def _lr_scheduled(self) -> bool:
        """Whether the rate changes during training (a schedule or a warm-up), so it needs a scheduler."""
        return self.hparams.lr_schedule != "constant" or float(self.hparams.lr_warmup) > 0.0

    def configure_optimizers(self) -> Any:
        params = [p for p in self.parameters() if p.requires_grad]
        hp = self.hparams
        optimizer = torch.optim.Adam(params, lr=float(hp.lr), weight_decay=float(hp.weight_decay))
        if not self._lr_scheduled:
            return optimizer
        schedule, warmup = self.hparams.lr_schedule, float(self.hparams.lr_warmup)
        total = float(self.trainer.estimated_stepping_batches)
        if not math.isfinite(total) or total <= 0:
            raise FoldlabError(
                f"TCNModule: lr_schedule={schedule!r} / lr_warmup={warmup} need the training length; set "
                "trainer.max_steps or max_epochs"
            )
        scale = partial(lr_factor, total=total, schedule=schedule, warmup=warmup)
        scheduler = torch.optim.lr_scheduler.LambdaLR(optimizer, scale)
        return {"optimizer": optimizer, "lr_scheduler": {"scheduler": scheduler, "interval": "step"}}

    # -- checkpoints ------------------------------------------------------------------------------
    def on_save_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        # The trained backbone weights are in the state dict: rebuilding must not download or read the
        # original pretrained weights again (they may be absent where the checkpoint is used).
        hparams = checkpoint.get("hyper_parameters")
        if isinstance(hparams, dict):
            spec = _backbone_spec(hparams.get("backbone", "small_cnn"))
            if spec.get("pretrained", False) is not False:
                spec["pretrained"] = False
            hparams["backbone"] = spec
        # The plugins that defined this model's backbone and miner: loading the checkpoint loads them first.
        from foldlab.plugins import CHECKPOINT_KEY, plugin_origin

        specs = ((BACKBONES, self.hparams.backbone), (MINERS, self.hparams.miner))
        origins = [plugin_origin(registry.resolve_spec(spec)[0] if isinstance(spec, (str, Mapping)) else spec)
                   for registry, spec in specs]
        checkpoint[CHECKPOINT_KEY] = [o for o in origins if o is not None]
        # How the run's config scores it (set by foldlab's CLI): the default scoring of this checkpoint.
        from foldlab.checkpoint import SCORING_KEY

        record = getattr(self, "scoring_record", None)
        if record:
            checkpoint[SCORING_KEY] = dict(record)

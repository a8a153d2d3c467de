"""The embedding head of the paper's Fig. 5: 4 conv layers, spatial soft-argmax, FC ``fc_dim``, FC d."""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
import torch.nn.functional as F
from torch import nn

from foldlab.errors import FoldlabError

__all__ = ["POOLINGS", "EmbeddingHead", "SpatialSoftArgmax", "glorot_init"]

# numbers per channel of the last conv: where the feature is (soft-argmax: x, y), how strongly it is present
# (mean, max). The positions are the paper's; the presence-only poolings ignore where a feature is, so a
# turned or moved camera sees the same numbers (the README's "Training", seventh round).
POOLINGS = {"soft_argmax": 2, "soft_argmax+mean": 3, "mean": 1, "mean+max": 2}


class SpatialSoftArgmax(nn.Module):
    """Expected (x, y) image position of each channel's activation (Levine et al. 2016, "spatial softmax").

    (B, C, H, W) -> (B, 2C) as ``[x_0, y_0, x_1, y_1, ...]`` in [-1, 1] (left/top = -1). The softmax
    over the H*W positions is sharpened by a temperature, learnt by default as in Levine et al.
    """

    def __init__(self, temperature: float = 1.0, learnable: bool = True) -> None:
        super().__init__()
        if temperature <= 0:
            raise FoldlabError(f"SpatialSoftArgmax: temperature must be > 0; got {temperature}")
        # Learnt in log space so it stays positive.
        log_t = torch.tensor(math.log(temperature), dtype=torch.float32)
        if learnable:
            self.log_temperature = nn.Parameter(log_t)
        else:
            self.register_buffer("log_temperature", log_t)

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        b, c, h, w = features.shape
        # Softmax in float32: under AMP, fp16 logits over hundreds of positions lose the peak.
        logits = features.float().reshape(b, c, h * w) / self.log_temperature.exp()
        attention = logits.softmax(dim=-1).reshape(b, c, h, w)
        xs = torch.linspace(-1.0, 1.0, w, device=features.device)
        ys = torch.linspace(-1.0, 1.0, h, device=features.device)
        x = (attention.sum(dim=2) * xs).sum(dim=-1)  # marginal over rows, then E[x]
        y = (attention.sum(dim=3) * ys).sum(dim=-1)
        return torch.stack((x, y), dim=-1).reshape(b, 2 * c)


def glorot_init(module: nn.Module) -> None:
    """Glorot (Xavier) uniform weights and zero biases for every conv and linear layer (paper Table 1)."""
    for m in module.modules():
        if isinstance(m, (nn.Conv2d, nn.Linear)):
            nn.init.xavier_uniform_(m.weight)
            if m.bias is not None:
                nn.init.zeros_(m.bias)


class EmbeddingHead(nn.Module):
    """Backbone features (B, C, h, w) -> embeddings (B, d).

    ``conv_channels`` sets the four trainable 3x3 conv layers (stride 1, so the soft-argmax keeps the
    backbone's resolution), each followed by BatchNorm (``batch_norm``) and ReLU; then the spatial
    soft-argmax gives 2 coordinates per channel of the last conv; then FC ``fc_dim`` + ReLU and FC
    ``embedding_dim``. ``pooling="soft_argmax+mean"`` adds each channel's mean activation to the
    coordinates (3 numbers per channel instead of 2); ``"mean"`` (global average pooling) and ``"mean+max"``
    keep only how strongly each feature is present, not where.

    ``normalize`` (default True) L2-normalises the embeddings. Why: the triplet margin (Table 2: 0.2)
    acts on squared Euclidean distances, and without a fixed scale the network can satisfy any margin
    by inflating the embedding norm rather than by ordering frames; on the unit sphere squared distances
    lie in [0, 4] and a margin of 0.1-0.8 means the same thing throughout training (as in FaceNet, whose
    margin 0.2 the paper's matches). It also bounds the DTW costs that progress is computed from.
    """

    def __init__(
        self,
        in_channels: int,
        embedding_dim: int = 32,
        *,
        conv_channels: Sequence[int] = (128, 128, 64, 32),
        fc_dim: int = 2048,
        normalize: bool = True,
        batch_norm: bool = True,
        learn_temperature: bool = True,
        pooling: str = "soft_argmax",
    ) -> None:
        super().__init__()
        if pooling not in POOLINGS:
            raise FoldlabError(
                f"EmbeddingHead: pooling must be one of {', '.join(POOLINGS)}; got {pooling!r}"
            )
        conv_channels = tuple(int(c) for c in conv_channels)
        if len(conv_channels) != 4 or min(conv_channels) < 1:
            raise FoldlabError(
                f"EmbeddingHead: conv_channels must be 4 positive ints (paper Fig. 5: four conv layers); "
                f"got {conv_channels}"
            )
        sizes = (("in_channels", in_channels), ("embedding_dim", embedding_dim), ("fc_dim", fc_dim))
        for name, value in sizes:
            if int(value) < 1:
                raise FoldlabError(f"EmbeddingHead: {name} must be a positive int; got {value!r}")
        layers: list[nn.Module] = []
        cin = in_channels
        for cout in conv_channels:
            layers.append(nn.Conv2d(cin, cout, 3, padding=1, bias=not batch_norm))
            if batch_norm:
                layers.append(nn.BatchNorm2d(cout))
            layers.append(nn.ReLU(inplace=True))
            cin = cout
        self.convs = nn.Sequential(*layers)
        self.pooling = pooling
        if pooling.startswith("soft_argmax"):  # no unused temperature parameter in the presence-only heads
            self.soft_argmax = SpatialSoftArgmax(learnable=learn_temperature)
        pooled = POOLINGS[pooling] * conv_channels[-1]
        self.fc1 = nn.Linear(pooled, fc_dim)
        self.fc2 = nn.Linear(fc_dim, embedding_dim)
        self.normalize = bool(normalize)
        self.embedding_dim = int(embedding_dim)
        glorot_init(self)

    def pool(self, maps: torch.Tensor) -> torch.Tensor:
        """The last conv's maps (B, C, h, w) -> (B, k C), ``k = POOLINGS[pooling]`` numbers per channel."""
        pools = {
            "soft_argmax": lambda m: self.soft_argmax(m),
            "mean": lambda m: m.float().mean(dim=(2, 3)),
            "max": lambda m: m.float().amax(dim=(2, 3)),
        }
        parts = [pools[name](maps) for name in self.pooling.split("+")]
        return parts[0] if len(parts) == 1 else torch.cat(parts, dim=1)

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        pooled = self.pool(self.convs(features))
        x = self.fc2(F.relu(self.fc1(pooled.to(self.fc1.weight.dtype))))
        if self.normalize:
            x = F.normalize(x.float(), dim=-1)
        return x

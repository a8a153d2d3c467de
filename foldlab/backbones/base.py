"""What every backbone shares: ImageNet normalisation of [0, 1] inputs (or each image's own, ``standardize``),
and freezing that outlasts train()."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

__all__ = ["IMAGENET_MEAN", "IMAGENET_STD", "Backbone"]

# torchvision's and timm's ImageNet statistics (RGB), for models whose pretrained config gives none.
IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)


class Backbone(nn.Module):
    """(B, 3, H, W) float in [0, 1] -> a feature map (B, ``out_channels``, H / ``reduction``, W / ...).

    A subclass builds ``self.body``, sets ``out_channels`` and ``reduction``, calls :meth:`freeze_body` at the
    end of its ``__init__``, and implements :meth:`features` (normalised images -> the feature map). The
    normalisation lives here, so that a config can swap backbones without touching the data.

    Frozen: no gradients into ``body``, its BatchNorm layers stay in eval mode (they keep their ImageNet
    statistics through Lightning's ``model.train()``), and no activations are kept for a backward pass.

    ``standardize``: each image's channels are centred and scaled by their own mean and standard deviation
    instead of ImageNet's: a camera's exposure, white balance and contrast then reach the network removed
    (a grey-world correction), so that a recording lit or balanced unlike the training ones looks like them.
    """

    body: nn.Module
    out_channels: int
    reduction: int

    def __init__(
        self,
        mean: Sequence[float] = IMAGENET_MEAN,
        std: Sequence[float] = IMAGENET_STD,
        standardize: bool = False,
    ) -> None:
        super().__init__()
        self.standardize = bool(standardize)
        # Not persistent: they follow from the model, and checkpoints stay loadable across versions.
        for name, value in (("mean", mean), ("std", std)):
            stat = torch.tensor(value, dtype=torch.float32).view(1, 3, 1, 1)
            self.register_buffer(name, stat, persistent=False)
        self.frozen = False

    def features(self, x: torch.Tensor) -> torch.Tensor:
        """Normalised images -> the feature map."""
        raise NotImplementedError

    def freeze_body(self, freeze: bool) -> None:
        self.frozen = bool(freeze)
        if self.frozen:
            self.body.requires_grad_(False)
            self.body.eval()

    def train(self, mode: bool = True) -> Backbone:
        super().train(mode)
        if self.frozen:
            self.body.eval()
        return self

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        if self.standardize:
            mean = images.mean(dim=(2, 3), keepdim=True)
            x = (images - mean) / (images.std(dim=(2, 3), keepdim=True) + 1e-3)  # a flat image stays 0
        else:
            x = (images - self.mean.to(images.dtype)) / self.std.to(images.dtype)
        if self.frozen:
            with torch.no_grad():
                return self.features(x)
        return self.features(x)

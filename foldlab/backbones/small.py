"""Small backbones for CPU runs: a few conv layers, fast at 64 px, no pretrained ImageNet weights."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import torch
from torch import nn

from foldlab.backbones.base import Backbone
from foldlab.backbones.weights import load_state_dict_checked, load_weights_file
from foldlab.errors import FoldlabError
from foldlab.registry import BACKBONES

__all__ = ["SmallCNN", "small_cnn"]


def _block(cin: int, cout: int, stride: int, kernel: int = 3) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(cin, cout, kernel, stride=stride, padding=kernel // 2, bias=False), nn.BatchNorm2d(cout),
        nn.ReLU(inplace=True),
    )


class SmallCNN(Backbone):
    """Four conv-BN-ReLU layers of stride 2, 2, ``reduction // 4``, 1: with the default ``reduction=8``,
    64 px in -> an 8 x 8 map of ``4 * width`` channels (``reduction=4``: 16 x 16, about 3x the compute,
    most of it in the head's convolutions, which run at the backbone's resolution).

    ``kernels`` sets each layer's kernel size, and its length the depth: ``[3, 3, 3, 1]`` makes the last layer
    mix channels only, ``[3, 3, 3]`` drops it (the last layer is about half the backbone's work at
    ``reduction=4``; README "Training", fifteenth round).

    Same contract as the timm backbones (:class:`~foldlab.backbones.base.Backbone`: input in [0, 1],
    ImageNet normalisation or ``standardize``, ``out_channels``, ``freeze``), and ``pretrained`` as a local
    weights file (``True`` is an error: there are no published weights for it).
    """

    def __init__(
        self, width: int = 32, *, reduction: int = 8, pretrained: bool | str | Path = False,
        freeze: bool = False, standardize: bool = False, kernels: Sequence[int] = (3, 3, 3, 3),
    ) -> None:
        super().__init__(standardize=standardize)
        if width < 1:
            raise FoldlabError(f"small_cnn: width must be a positive int; got {width!r}")
        if reduction not in (4, 8):
            raise FoldlabError(f"small_cnn: reduction (total stride) must be 4 or 8; got {reduction!r}")
        kernels = tuple(kernels)
        if len(kernels) not in (3, 4) or not all(type(k) is int and k in (1, 3, 5) for k in kernels):
            raise FoldlabError(
                f"small_cnn: kernels must be 3 or 4 kernel sizes (one per layer), each 1, 3 or 5; "
                f"got {kernels!r}"
            )
        layers = ((3, width, 2), (width, 2 * width, 2), (2 * width, 4 * width, reduction // 4),
                  (4 * width, 4 * width, 1))  # (in, out, stride); 3 kernels: the first three
        self.body = nn.Sequential(*(_block(*layer, k) for layer, k in zip(layers, kernels, strict=False)))
        for m in self.body.modules():  # Glorot, like every trainable layer of the model (paper Table 1)
            if isinstance(m, nn.Conv2d):
                nn.init.xavier_uniform_(m.weight)
        self.out_channels = 4 * width
        self.reduction = reduction
        if pretrained is True:
            raise FoldlabError(
                "small_cnn has no ImageNet weights to download: use pretrained: false, a local weights file "
                "(pretrained: PATH), or a timm backbone such as mobilenetv3_small or resnet18"
            )
        if isinstance(pretrained, (str, Path)):
            load_state_dict_checked(  # keys as in SmallCNN.state_dict(): body.0.0.weight, ...
                self, load_weights_file(pretrained), file=pretrained,
                what=f"small_cnn(width={width}, reduction={reduction}, kernels={list(kernels)})",
                rename=lambda k: k,
            )
        self.freeze_body(freeze)

    def features(self, x: torch.Tensor) -> torch.Tensor:
        return self.body(x)


@BACKBONES.register(name="small_cnn")
def small_cnn(
    pretrained: bool | str = False, freeze: bool = False, width: int = 32, reduction: int = 8,
    standardize: bool = False, kernels: Sequence[int] = (3, 3, 3, 3),
) -> SmallCNN:
    """A 4-layer CNN for CPU runs (quickstart, tests): ~0.24 M parameters at width 32; ``standardize``: each
    image normalised by its own channel statistics (:class:`~foldlab.backbones.base.Backbone`); ``kernels``:
    each layer's kernel size, 3 or 4 layers (:class:`SmallCNN`)."""
    return SmallCNN(
        width, reduction=reduction, pretrained=pretrained, freeze=freeze, standardize=standardize,
        kernels=kernels,
    )

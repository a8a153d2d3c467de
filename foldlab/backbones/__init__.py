"""Backbones: (B, 3, H, W) in [0, 1] -> feature map (B, C, h, w), with ``out_channels``.

Registered in :data:`foldlab.registry.BACKBONES`: ``densenet121``, ``vgg16``, ``resnet18``, ``resnet50``
(paper Table 2), ``mobilenetv3_small`` and ``small_cnn`` (CPU runs), and ``timm`` (any timm model by name).
Every factory takes ``pretrained: bool | str`` (str = local weights file) and ``freeze: bool``.
"""

from foldlab.backbones.small import SmallCNN, small_cnn
from foldlab.backbones.timm_backbones import (
    TimmBackbone,
    densenet121,
    mobilenetv3_small,
    resnet18,
    resnet50,
    timm_backbone,
    vgg16,
)
from foldlab.backbones.weights import WeightsError, load_weights_file

__all__ = [
    "SmallCNN",
    "TimmBackbone",
    "WeightsError",
    "densenet121",
    "load_weights_file",
    "mobilenetv3_small",
    "resnet18",
    "resnet50",
    "small_cnn",
    "timm_backbone",
    "vgg16",
]

"""Backbones: (B, 3, H, W) in [0, 1] -> feature map (B, C, h, w), with ``out_channels`` and ``reduction``.

Registered in :data:`foldlab.registry.BACKBONES`: ``densenet121``, ``vgg16``, ``resnet18``, ``resnet50``
(paper Table 2), ``mobilenetv3_small`` (the timm models of :data:`TIMM_MODELS`) and ``small_cnn`` (CPU runs),
and ``timm`` (any timm model by name). Every factory takes ``pretrained: bool | str`` (str = local weights
file) and ``freeze: bool``; :class:`Backbone` holds the normalisation and freezing they share.
"""

from foldlab.backbones.base import IMAGENET_MEAN, IMAGENET_STD, Backbone
from foldlab.backbones.small import SmallCNN, small_cnn
from foldlab.backbones.timm_backbones import TIMM_MODELS, TimmBackbone, timm_backbone
from foldlab.backbones.weights import WeightsError, load_weights_file

__all__ = [
    "IMAGENET_MEAN",
    "IMAGENET_STD",
    "TIMM_MODELS",
    "Backbone",
    "SmallCNN",
    "TimmBackbone",
    "WeightsError",
    "load_weights_file",
    "small_cnn",
    "timm_backbone",
]

"""timm backbones cut at an intermediate feature map: DenseNet, VGG, ResNet (paper Table 2), MobileNetV3.

Each registered factory returns a :class:`TimmBackbone`: (B, 3, H, W) float in [0, 1] -> (B, C, h, w),
normalised with the model's own ImageNet mean/std. ``out_index`` picks the feature level (an index into
timm's ``feature_info``); the defaults cut at stride 8 (28 x 28 at 224 px), as the original TCN cut
Inception at Mixed_5d, so that the head's spatial soft-argmax has a fine grid to find keypoints on.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import torch
from torch import nn

from foldlab.backbones.base import IMAGENET_MEAN, IMAGENET_STD, Backbone
from foldlab.backbones.weights import load_state_dict_checked, load_weights_file
from foldlab.errors import FoldlabError
from foldlab.registry import BACKBONES

__all__ = ["TIMM_MODELS", "TimmBackbone", "timm_backbone"]


def _full_key(module_names: set[str], key: str) -> str:
    """The full model's name of a key of timm's feature wrapper (which flattens ``features.x`` to
    ``features_x``)."""
    head, _, rest = key.partition(".")
    if head in module_names or "_" not in head:
        return key
    parent, _, child = head.partition("_")
    return f"{parent}.{child}.{rest}" if rest else f"{parent}.{child}"


def _drop_unused_stages(body: nn.Module) -> None:
    """Cut the blocks past the last returned level off timm's EfficientNet-style feature models.

    timm's FeatureListNet already stops at the last returned level, but MobileNetV3Features and
    EfficientNetFeatures run (and hold) every block: wasted time, and parameters without gradients,
    which DDP refuses unless ``find_unused_parameters`` is set.
    """
    stages = getattr(body, "_stage_out_idx", None)
    blocks = getattr(body, "blocks", None)
    if stages and isinstance(blocks, nn.Sequential) and getattr(body, "feature_hooks", None) is None:
        body.blocks = blocks[: max(stages)]


class TimmBackbone(Backbone):
    """A timm model cut after feature level ``out_index``, with ImageNet normalisation built in.

    Args:
        model_name: a timm model name (``timm.list_models()``).
        pretrained: ``False`` (random init), ``True`` (timm's usual ImageNet download, needs the internet
            once; cached by huggingface_hub), or a path to a local weights file of the *full* timm model
            (``torch.save(model.state_dict())`` or ``.safetensors``), loaded with strict key/shape checks.
        freeze: no gradients into the backbone, and its BatchNorm layers stay in eval mode.
        out_index: feature level to cut at (index into ``feature_info``; negative counts from the end).
    """

    def __init__(
        self,
        model_name: str,
        *,
        pretrained: bool | str | Path = False,
        freeze: bool = False,
        out_index: int = 2,
        **timm_kwargs: Any,
    ) -> None:
        import timm

        if not timm.is_model(model_name.split(".")[0]):  # "densenet121.tv_in1k" names a weights tag
            raise FoldlabError(
                f"backbone: {model_name!r} is not a timm model; see timm.list_models('{model_name[:4]}*')"
            )
        with torch.device("meta"):  # shapes only: no memory, no init cost
            probe = timm.create_model(model_name, pretrained=False, features_only=True, **timm_kwargs)
        levels = len(probe.feature_info)
        if not -levels <= out_index < levels:
            raise FoldlabError(
                f"backbone {model_name!r}: out_index={out_index} is out of range; it has {levels} feature "
                f"levels with channels {probe.feature_info.channels()} at strides "
                f"{probe.feature_info.reduction()}"
            )
        index = out_index % levels
        del probe
        download = pretrained is True
        body = timm.create_model(
            model_name, pretrained=download, features_only=True, out_indices=(index,), **timm_kwargs
        )
        _drop_unused_stages(body)
        cfg = getattr(body, "pretrained_cfg", None) or {}
        super().__init__(cfg.get("mean", IMAGENET_MEAN), cfg.get("std", IMAGENET_STD))  # the model's own
        self.body = body
        if isinstance(pretrained, (str, Path)):
            with torch.device("meta"):
                full = timm.create_model(model_name, pretrained=False, **timm_kwargs)
            top = {name for name, _ in full.named_children()}
            known = {k: v.shape for k, v in full.state_dict().items()}
            del full
            state = load_weights_file(pretrained)
            if all(k.startswith("body.") for k in state):  # saved from a TimmBackbone itself
                state = {k[len("body.") :]: v for k, v in state.items()}
            load_state_dict_checked(
                self.body,
                state,
                file=pretrained,
                what=f"timm model {model_name!r} cut at out_index {index}",
                rename=lambda k: _full_key(top, k),
                known=known,
            )
        elif pretrained not in (True, False):
            raise FoldlabError(
                f"backbone {model_name!r}: pretrained must be true, false or a path; got {pretrained!r}"
            )
        self.model_name = model_name
        self.out_index = index
        self.out_channels = int(self.body.feature_info.channels()[-1])
        self.reduction = int(self.body.feature_info.reduction()[-1])
        self.freeze_body(freeze)

    def features(self, x: torch.Tensor) -> torch.Tensor:
        return self.body(x)[-1]

    def extra_repr(self) -> str:
        return (
            f"model_name={self.model_name!r}, out_index={self.out_index}, out_channels={self.out_channels}, "
            f"reduction={self.reduction}, frozen={self.frozen}"
        )


@BACKBONES.register(name="timm")
def timm_backbone(
    model: str, pretrained: bool | str = False, freeze: bool = False, out_index: int = 2, **timm_kwargs: Any
) -> TimmBackbone:
    """Any timm model by name, e.g. ``{"name": "timm", "model": "efficientnet_b0", "out_index": 3}``."""
    return TimmBackbone(model, pretrained=pretrained, freeze=freeze, out_index=out_index, **timm_kwargs)


# The timm models registered under a name of their own (paper Table 2, and a light one for CPU runs):
# registry name -> (timm model, default out_index, what that cut gives).
TIMM_MODELS: dict[str, tuple[str, int, str]] = {
    "densenet121": ("densenet121", 2, "DenseNet-121 (the paper's backbone); default cut after denseblock2: "
                    "512 channels, stride 8; out_index -1 is its whole feature extractor (1024, stride 32)"),
    "vgg16": ("vgg16", 3, "VGG-16; default cut after conv4_3: 512 channels, stride 8"),
    "resnet18": ("resnet18", 2, "ResNet-18; default cut after layer2: 128 channels, stride 8"),
    "resnet50": ("resnet50", 2, "ResNet-50; default cut after layer2: 512 channels, stride 8"),
    "mobilenetv3_small": ("mobilenetv3_small_100", 3, "MobileNetV3-Small, a light pretrained option for "
                          "CPU runs; default cut at stride 16 (48 channels): its stride-8 level has only 24"),
}


def _named_factory(name: str, model: str, default_index: int, doc: str) -> Callable[..., TimmBackbone]:
    # A real function per name, with its own default out_index: the registry and LightningCLI read signatures.
    def factory(
        pretrained: bool | str = False, freeze: bool = False, out_index: int = default_index
    ) -> TimmBackbone:
        return TimmBackbone(model, pretrained=pretrained, freeze=freeze, out_index=out_index)

    factory.__name__ = factory.__qualname__ = name
    factory.__doc__ = f"{doc} (timm ``{model}``)."
    return BACKBONES.register(factory, name=name)


for _name, _spec in TIMM_MODELS.items():
    _named_factory(_name, *_spec)

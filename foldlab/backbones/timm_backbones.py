"""timm backbones cut at an intermediate feature map: DenseNet, VGG, ResNet (paper Table 2), MobileNetV3.

Each registered factory returns a :class:`TimmBackbone`: (B, 3, H, W) float in [0, 1] -> (B, C, h, w),
normalised with the model's own ImageNet mean/std. ``out_index`` picks the feature level (an index into
timm's ``feature_info``); the defaults cut at stride 8 (28 x 28 at 224 px), as the original TCN cut
Inception at Mixed_5d, so that the head's spatial soft-argmax has a fine grid to find keypoints on.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch
from torch import nn

from foldlab.backbones.weights import load_state_dict_checked, load_weights_file
from foldlab.errors import FoldlabError
from foldlab.registry import BACKBONES

__all__ = ["TimmBackbone", "densenet121", "mobilenetv3_small", "resnet18", "resnet50", "timm_backbone", "vgg16"]


def _full_key(module_names: set[str], key: str) -> str:
    """The full model's name of a key of timm's feature wrapper, which flattens ``features.x`` to ``features_x``."""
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


class TimmBackbone(nn.Module):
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
        super().__init__()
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
                f"levels with channels {probe.feature_info.channels()} at strides {probe.feature_info.reduction()}"
            )
        index = out_index % levels
        del probe
        download = pretrained is True
        self.body = timm.create_model(
            model_name, pretrained=download, features_only=True, out_indices=(index,), **timm_kwargs
        )
        _drop_unused_stages(self.body)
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
            raise FoldlabError(f"backbone {model_name!r}: pretrained must be true, false or a path; got {pretrained!r}")
        self.model_name = model_name
        self.out_index = index
        self.out_channels: int = int(self.body.feature_info.channels()[-1])
        self.reduction: int = int(self.body.feature_info.reduction()[-1])
        cfg = getattr(self.body, "pretrained_cfg", None) or {}
        mean = cfg.get("mean", (0.485, 0.456, 0.406))
        std = cfg.get("std", (0.229, 0.224, 0.225))
        # Not persistent: they follow from the model name, and old checkpoints stay loadable.
        self.register_buffer("mean", torch.tensor(mean, dtype=torch.float32).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor(std, dtype=torch.float32).view(1, 3, 1, 1), persistent=False)
        self.frozen = bool(freeze)
        if self.frozen:
            self.body.requires_grad_(False)
            self.body.eval()

    def train(self, mode: bool = True) -> TimmBackbone:
        super().train(mode)
        if self.frozen:  # frozen BatchNorm keeps its ImageNet statistics
            self.body.eval()
        return self

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        x = (images - self.mean.to(images.dtype)) / self.std.to(images.dtype)
        if self.frozen:
            with torch.no_grad():  # no activations kept for a backward pass that never comes
                return self.body(x)[-1]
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


@BACKBONES.register(name="densenet121")
def densenet121(pretrained: bool | str = False, freeze: bool = False, out_index: int = 2) -> TimmBackbone:
    """DenseNet-121 (the paper's backbone); default cut after denseblock2: 512 channels, stride 8."""
    return TimmBackbone("densenet121", pretrained=pretrained, freeze=freeze, out_index=out_index)


@BACKBONES.register(name="vgg16")
def vgg16(pretrained: bool | str = False, freeze: bool = False, out_index: int = 3) -> TimmBackbone:
    """VGG-16; default cut after conv4_3: 512 channels, stride 8."""
    return TimmBackbone("vgg16", pretrained=pretrained, freeze=freeze, out_index=out_index)


@BACKBONES.register(name="resnet18")
def resnet18(pretrained: bool | str = False, freeze: bool = False, out_index: int = 2) -> TimmBackbone:
    """ResNet-18; default cut after layer2: 128 channels, stride 8."""
    return TimmBackbone("resnet18", pretrained=pretrained, freeze=freeze, out_index=out_index)


@BACKBONES.register(name="resnet50")
def resnet50(pretrained: bool | str = False, freeze: bool = False, out_index: int = 2) -> TimmBackbone:
    """ResNet-50; default cut after layer2: 512 channels, stride 8."""
    return TimmBackbone("resnet50", pretrained=pretrained, freeze=freeze, out_index=out_index)


@BACKBONES.register(name="mobilenetv3_small")
def mobilenetv3_small(pretrained: bool | str = False, freeze: bool = False, out_index: int = 3) -> TimmBackbone:
    """MobileNetV3-Small (timm ``mobilenetv3_small_100``), a light pretrained option for CPU runs;
    default cut at stride 16 (48 channels), since its stride-8 level has only 24."""
    return TimmBackbone("mobilenetv3_small_100", pretrained=pretrained, freeze=freeze, out_index=out_index)

"""Reading a local weights file and loading it strictly into a backbone, with errors that name the file.

timm's own ``pretrained_cfg_overlay=dict(file=PATH)`` loads non-strictly when ``features_only=True`` (a
file that lacks half the layers passes silently), so foldlab checks the keys and shapes itself.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path

import torch
from torch import nn

from foldlab.errors import FoldlabError

__all__ = ["WeightsError", "load_weights_file", "load_state_dict_checked"]

# Containers that training scripts commonly wrap a state dict in (Lightning, timm, DeiT, ...).
_WRAPPER_KEYS = ("state_dict", "model", "state_dict_ema", "model_ema", "module")
_MAX_LISTED = 8


class WeightsError(FoldlabError):
    """A weights file that cannot be read or does not fit the model; the message names the file."""


def load_weights_file(path: str | Path) -> dict[str, torch.Tensor]:
    """Read a ``.pth``/``.pt``/``.bin`` (torch, weights only) or ``.safetensors`` file into a flat state dict.

    A state dict wrapped under ``state_dict``/``model``/... is unwrapped, and a DDP ``module.`` prefix is
    stripped. Raises ``FileNotFoundError`` or :class:`WeightsError`, naming the file.
    """
    file = Path(path).expanduser()
    if not file.is_file():
        raise FileNotFoundError(
            f"backbone weights file {str(file)!r} does not exist (pretrained: PATH must name a local "
            f".pth/.pt/.bin/.safetensors file; use pretrained: true to download ImageNet weights)"
        )
    try:
        if file.suffix == ".safetensors":
            from safetensors.torch import load_file

            obj: object = load_file(str(file), device="cpu")
        else:
            obj = torch.load(file, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch/safetensors raise a zoo of types for a bad file
        raise WeightsError(
            f"cannot read backbone weights file {str(file)!r}: {type(exc).__name__}: {exc}. Expected a "
            f"state dict saved with torch.save(model.state_dict(), path) or a .safetensors file"
        ) from exc
    for _ in range(3):  # unwrap nested containers, e.g. {"model": {"state_dict": ...}}
        if isinstance(obj, Mapping) and not _is_state_dict(obj):
            inner = next((obj[k] for k in _WRAPPER_KEYS if k in obj and isinstance(obj[k], Mapping)), None)
            if inner is None:
                break
            obj = inner
    if not isinstance(obj, Mapping) or not _is_state_dict(obj):
        kind = type(obj).__name__
        keys = sorted(map(str, obj))[:_MAX_LISTED] if isinstance(obj, Mapping) else []
        raise WeightsError(
            f"backbone weights file {str(file)!r} holds a {kind} (keys {keys}), not a state dict of "
            f"tensors; save it with torch.save(model.state_dict(), path)"
        )
    state = {str(k): v for k, v in obj.items() if isinstance(v, torch.Tensor)}
    if state and all(k.startswith("module.") for k in state):
        state = {k[len("module.") :]: v for k, v in state.items()}
    return state


def _is_state_dict(obj: Mapping) -> bool:
    return bool(obj) and all(isinstance(v, torch.Tensor) for v in obj.values())


def _listed(keys: list[str]) -> str:
    more = f" ... ({len(keys)} in all)" if len(keys) > _MAX_LISTED else ""
    return ", ".join(keys[:_MAX_LISTED]) + more


def load_state_dict_checked(
    module: nn.Module,
    state: Mapping[str, torch.Tensor],
    *,
    file: str | Path,
    what: str,
    rename: Callable[[str], str] | None = None,
    known: Mapping[str, torch.Size] | None = None,
) -> None:
    """Load ``state`` into ``module`` strictly, raising :class:`WeightsError` that lists the bad keys.

    ``rename`` maps a key of ``module`` to its name in the file (e.g. timm's feature wrapper flattens
    ``features.conv0`` to ``features_conv0``). ``known`` are all the keys (with shapes) of the full model
    the file was made for: file keys among them that ``module`` does not use (layers past the cut,
    the classifier) are allowed and ignored; any other file key is reported as unexpected.
    """
    rename = rename or (lambda k: k)
    own = module.state_dict()
    if all(k in state for k in own):  # a file saved from this very module
        rename = lambda k: k  # noqa: E731
    picked: dict[str, torch.Tensor] = {}
    missing: list[str] = []
    mismatched: list[str] = []
    for key, value in own.items():
        name = rename(key)
        if name not in state:
            missing.append(name)
        elif state[name].shape != value.shape:
            mismatched.append(f"{name}: file {tuple(state[name].shape)} vs model {tuple(value.shape)}")
        else:
            picked[key] = state[name]
    used = {rename(k) for k in own}
    allowed = used | set(known or ())
    unexpected = sorted(k for k in state if k not in allowed)
    if missing or mismatched or unexpected:
        parts = []
        if missing:
            parts.append(f"missing keys: {_listed(missing)}")
        if mismatched:
            parts.append(f"shape mismatches: {_listed(mismatched)}")
        if unexpected:
            parts.append(f"unexpected keys: {_listed(unexpected)}")
        raise WeightsError(
            f"backbone weights file {str(file)!r} does not match {what}: " + "; ".join(parts)
            + ". Pass weights saved from the same architecture (torch.save(model.state_dict(), path))"
        )
    module.load_state_dict(picked, strict=True)

"""Reading a checkpoint safely: what foldlab allows an untrusted file to hold, and what it reads out of one.

``torch.load(weights_only=True)`` unpickles only tensors, plain containers and :data:`SAFE_GLOBALS`, so a
checkpoint from someone else cannot run code when it is read; one that needs more is refused with a
:class:`CheckpointError` that says how to trust it explicitly (``trust=True``, ``--trust-checkpoint``,
``FOLDLAB_TRUST_CHECKPOINTS=1``). foldlab's own checkpoints (``foldlab fit``) need nothing more.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import pathlib
import re
from pathlib import Path
from typing import TYPE_CHECKING, Any

from foldlab.errors import FoldlabError

if TYPE_CHECKING:
    import torch

__all__ = [
    "SAFE_GLOBALS",
    "SCORING_KEY",
    "TRUST_ENV",
    "CheckpointError",
    "allowlisted",
    "check_weights",
    "datamodule_state",
    "file_sha256",
    "load_checkpoint",
    "recorded_scoring",
    "training_cameras",
    "trusted_checkpoints",
]

TRUST_ENV = "FOLDLAB_TRUST_CHECKPOINTS"
#: In a checkpoint written by ``foldlab fit``: the scoring fields of its config's ``evaluate_args``.
SCORING_KEY = "foldlab_scoring"
#: What an untrusted checkpoint may hold besides tensors and plain containers (torch's weights_only set).
#: foldlab's own checkpoints (``foldlab fit``, a TCNModule saved by Lightning) need nothing more; a path given
#: as a ``pathlib`` object to the data module's ``root`` or ``cache_dir`` is pickled as one of these, and
#: building a path runs no code.
SAFE_GLOBALS = (pathlib.PosixPath, pathlib.PurePosixPath, pathlib.WindowsPath, pathlib.PureWindowsPath)


class CheckpointError(FoldlabError):
    """A checkpoint that cannot be used: missing, unreadable, untrusted, not a TCNModule, or its weights did
    not load."""


_HASHES: dict[tuple[str, int, int], str] = {}


def file_sha256(path: str | Path) -> str:
    """SHA-256 of a file's content (memoised on path, size and mtime, so a checkpoint is read once)."""
    p = Path(path).resolve()
    st = p.stat()
    key = (str(p), st.st_size, st.st_mtime_ns)
    if key not in _HASHES:
        h = hashlib.sha256()
        with open(p, "rb") as f:
            for chunk in iter(lambda: f.read(1 << 20), b""):
                h.update(chunk)
        _HASHES[key] = h.hexdigest()
    return _HASHES[key]


def datamodule_state(ckpt: dict[str, Any]) -> dict[str, Any]:
    """What a LightningDataModule's ``state_dict()`` saved (under its class name), if it is foldlab's."""
    for key, value in ckpt.items():
        if key in (
            "state_dict",
            "hyper_parameters",
            "datamodule_hyper_parameters",
            "optimizer_states",
            "lr_schedulers",
            "callbacks",
            "loops",
        ):
            continue
        if isinstance(value, dict) and ("cameras" in value or "experts" in value):
            return dict(value)
    return {}


def training_cameras(ckpt: dict[str, Any]) -> list[str] | None:
    """Camera names recorded at training time, wherever the model or data module put them."""
    hp = ckpt.get("hyper_parameters") or {}
    for key in ("cameras", "camera_names"):
        if isinstance(hp.get(key), list | tuple) and hp[key]:
            return [str(c) for c in hp[key]]
    cams = datamodule_state(ckpt).get("cameras")
    if isinstance(cams, list | tuple) and cams:
        return [str(c) for c in cams]
    return None


def recorded_scoring(ckpt: dict[str, Any]) -> dict[str, Any]:
    """How the run that wrote ``ckpt`` scores it (``foldlab fit``'s ``evaluate_args``); {} if not recorded."""
    record = ckpt.get(SCORING_KEY)
    return {str(k): v for k, v in record.items()} if isinstance(record, dict) else {}


def check_weights(model: torch.nn.Module, state_dict: dict[str, torch.Tensor], path: Path) -> int:
    """Compare every checkpoint tensor with the model's; raise when one is missing or differs."""
    import torch

    loaded = model.state_dict()
    missing = [k for k in state_dict if k not in loaded]
    if missing:
        raise CheckpointError(
            f"{path}: {len(missing)} checkpoint tensors have no place in the model, e.g. {missing[:3]}"
        )
    for key, value in state_dict.items():
        if not isinstance(value, torch.Tensor):
            continue
        mine = loaded[key].detach().cpu()
        if mine.shape != value.shape or not torch.equal(mine, value.cpu().to(mine.dtype)):
            raise CheckpointError(f"{path}: tensor {key!r} of the loaded model differs from the checkpoint's")
    if not state_dict:
        raise CheckpointError(f"{path}: the checkpoint's state_dict is empty")
    return len(state_dict)


def trusted_checkpoints() -> bool:
    """True when ``FOLDLAB_TRUST_CHECKPOINTS`` is set to 1/true/yes: checkpoints may then run code on load."""
    return os.environ.get(TRUST_ENV, "").strip().lower() in ("1", "true", "yes")


def allowlisted() -> contextlib.AbstractContextManager[Any]:
    import torch

    scope = getattr(torch.serialization, "safe_globals", None)  # torch >= 2.5
    return scope(list(SAFE_GLOBALS)) if scope is not None else contextlib.nullcontext()


def load_checkpoint(path: Path, trusted: bool) -> dict[str, Any]:
    """The checkpoint's content; untrusted files only with tensors, containers and :data:`SAFE_GLOBALS`."""
    import pickle

    import torch

    try:
        with allowlisted():
            return torch.load(path, map_location="cpu", weights_only=not trusted)
    except pickle.UnpicklingError as exc:
        text = str(exc)
        if not trusted and "Weights only load failed" in text:
            found = re.search(r"(Unsupported (?:global|operand)|Trying to call reduce)[^.\n]*", text)
            needs = f" ({found.group(0).strip()})" if found else ""
            raise CheckpointError(
                f"{path}: refused to load: its pickle needs more than tensors and plain containers{needs}, "
                f"and unpickling it could run code; if you trust where it comes from, pass trust=True "
                f"(--trust-checkpoint) or set {TRUST_ENV}=1"
            ) from None
        raise CheckpointError(
            f"{path}: cannot read checkpoint ({type(exc).__name__}: {_first_line(exc)})"
        ) from exc
    except Exception as exc:
        raise CheckpointError(
            f"{path}: cannot read checkpoint ({type(exc).__name__}: {_first_line(exc)})"
        ) from exc


def _first_line(exc: BaseException) -> str:
    return (str(exc).strip().splitlines() or [""])[0]

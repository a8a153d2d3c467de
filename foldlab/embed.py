"""The one door to a trained model: checkpoint + frames -> per-frame embeddings (batched, cached).

>>> emb = Embedder.from_checkpoint("runs/quickstart/checkpoints/last.ckpt")
>>> emb.embed_frames(frames)            # (V, T, H, W, 3) uint8 RGB -> (V, T, d) float32
>>> emb.embed_demo(index.demos["demo_007"])   # cached on disk by checkpoint content and demo files

Loading checks what evaluators of other projects have got wrong: the model is put in eval mode, and every
tensor of the checkpoint's ``state_dict`` is compared with the loaded model's, so that a silently
re-initialised network cannot be evaluated by mistake. ``info`` records the checkpoint path, its content
hash and global step; every metric that foldlab writes carries it.
"""

from __future__ import annotations

import hashlib
import json
import re
import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from foldlab.atomic import atomic_save_npy, atomic_write_text
from foldlab.checkpoint import (
    CheckpointError,
    allowlisted,
    check_weights,
    datamodule_state,
    file_sha256,
    load_checkpoint,
    recorded_scoring,
    training_cameras,
    trusted_checkpoints,
)
from foldlab.data import Demo
from foldlab.errors import FoldlabError

if TYPE_CHECKING:
    import torch

__all__ = ["CameraMismatchError", "CheckpointError", "Embedder", "EmbedderInfo", "file_sha256"]

# Bump when the on-disk embedding format or the preprocessing changes, so old caches are not read.
EMBED_CACHE_VERSION = 1


class CameraMismatchError(FoldlabError):
    """Frames from a number of cameras other than the model was trained (and its experts recorded) with."""


@dataclass
class EmbedderInfo:
    """Where an embedder's weights came from; written beside every metric."""

    checkpoint: str | None
    sha256: str | None
    global_step: int | None
    epoch: int | None
    image_size: int
    dim: int | None
    cameras: list[str] | None
    device: str
    weights_checked: int = 0  # tensors compared with the checkpoint's state_dict
    datamodule: dict[str, Any] = field(default_factory=dict)  # the data module's hparams (root, seed, ...)
    datamodule_state: dict[str, Any] = field(default_factory=dict)  # its state_dict() (cameras, experts)
    scoring: dict[str, Any] = field(default_factory=dict)  # how the run scores it (its evaluate_args)

    def to_dict(self) -> dict[str, Any]:
        return {
            "checkpoint": self.checkpoint,
            "sha256": self.sha256,
            "global_step": self.global_step,
            "epoch": self.epoch,
            "image_size": self.image_size,
            "dim": self.dim,
            "cameras": self.cameras,
            "device": self.device,
            "weights_checked": self.weights_checked,
        }


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]", "_", name)


class Embedder:
    """A trained embedding network in eval mode, with batching, resizing and an on-disk cache.

    Args:
        model: a module with ``embed(images (B, 3, H, W) float in [0, 1]) -> (B, d)``.
        image_size: square input size the model was trained at (frames are resized to it, cv2.INTER_AREA).
        device: torch device string.
        batch_size: images per forward pass.
        cache_dir: root of the embedding cache (default: ``$FOLDLAB_CACHE`` or ``~/.cache/foldlab``);
            embeddings live in ``<cache_dir>/embeddings/<checkpoint hash>/``.
        info: provenance (built by :meth:`from_checkpoint`).
    """

    def __init__(
        self,
        model: torch.nn.Module,
        image_size: int,
        *,
        device: str = "cpu",
        batch_size: int = 128,
        cache_dir: str | Path | None = None,
        info: EmbedderInfo | None = None,
    ) -> None:
        import torch

        self.model = model.to(device).eval()
        self.image_size = int(image_size)
        self.device = torch.device(device)
        self.batch_size = int(batch_size)
        if cache_dir is None:
            from foldlab.data import default_cache_dir

            cache_dir = default_cache_dir()
        self.cache_dir = Path(cache_dir).expanduser()
        self.info = info or EmbedderInfo(None, None, None, None, self.image_size, None, None, str(device))
        # Accumulated cost of embedding, for the cost figures of EVALUATION.md.
        self.seconds = 0.0
        self.images = 0

    # ------------------------------------------------------------------ loading
    @classmethod
    def from_checkpoint(
        cls,
        path: str | Path,
        device: str = "cpu",
        *,
        batch_size: int = 128,
        cache_dir: str | Path | None = None,
        trust: bool | None = None,
    ) -> Embedder:
        """Load a ``TCNModule`` checkpoint, put it in eval mode and check that its weights really loaded.

        The file is unpickled with ``torch.load(weights_only=True)`` and only :data:`SAFE_GLOBALS` allowed, so
        a checkpoint from someone else cannot run code on load; one that needs more is refused with a
        :class:`CheckpointError` saying how to trust it: ``trust=True`` (``--trust-checkpoint``) or
        ``FOLDLAB_TRUST_CHECKPOINTS=1`` (``trust=None``, the default, reads that variable). Plugins
        (``./plugins/``, ``FOLDLAB_PLUGINS``, entry points) are loaded first, so that a plugin backbone or
        miner named in the checkpoint's hparams is registered.

        Raises :class:`CheckpointError` naming the file when it is missing, unreadable, not a TCNModule
        checkpoint, or when a loaded tensor differs from the checkpoint's.
        """
        from foldlab.models.tcn import TCNModule
        from foldlab.plugins import load_plugins

        path = Path(path).expanduser()
        if not path.is_file():
            raise CheckpointError(
                f"{path}: checkpoint not found (pass --ckpt PATH to a .ckpt written by `foldlab fit`)"
            )
        trusted = trusted_checkpoints() if trust is None else bool(trust)
        ckpt = load_checkpoint(path, trusted)
        if not isinstance(ckpt, dict) or "state_dict" not in ckpt:
            raise CheckpointError(f"{path}: not a Lightning checkpoint (no 'state_dict' key)")
        load_plugins(checkpoint=ckpt)  # its backbone / miner may come from a plugin
        try:
            with allowlisted(), warnings.catch_warnings():
                warnings.filterwarnings("ignore", message=".*weights_only.*")
                model = TCNModule.load_from_checkpoint(path, map_location="cpu", weights_only=not trusted)
        except Exception as exc:
            raise CheckpointError(
                f"{path}: cannot build a TCNModule from this checkpoint ({type(exc).__name__}: {exc})"
            ) from exc
        model.eval()
        checked = check_weights(model, ckpt["state_dict"], path)
        info = _info_of(path, ckpt, model, device, checked)
        return cls(
            model, info.image_size, device=device, batch_size=batch_size, cache_dir=cache_dir, info=info
        )

    # ------------------------------------------------------------------ cameras
    def check_cameras(
        self, cameras: int | Sequence[str], expected: int | Sequence[str] | None = None, what: str = "input"
    ) -> None:
        """Raise :class:`CameraMismatchError` when ``cameras`` (a count or names) differs in number from
        ``expected`` (default: the training cameras recorded in the checkpoint, when recorded)."""
        ref = expected if expected is not None else self.info.cameras
        if ref is None:
            return
        n = cameras if isinstance(cameras, int) else len(cameras)
        m = ref if isinstance(ref, int) else len(ref)
        if n != m:
            ref_names = "" if isinstance(ref, int) else f" ({', '.join(ref)})"
            got = "" if isinstance(cameras, int) else f" ({', '.join(cameras)})"
            raise CameraMismatchError(
                f"{what} has {n} camera(s){got}, but the model was trained with {m}{ref_names}; give one "
                f"video "
                f"per training camera, in that order (or choose cameras with --cameras)"
            )

    # ------------------------------------------------------------------ embedding
    def _prepare(self, frames: np.ndarray) -> np.ndarray:
        import cv2

        s = self.image_size
        if frames.shape[1:3] == (s, s):
            return frames
        return np.stack(
            [cv2.resize(np.ascontiguousarray(f), (s, s), interpolation=cv2.INTER_AREA) for f in frames]
        )

    def embed_images(self, images: np.ndarray) -> np.ndarray:
        """(N, H, W, 3) uint8 RGB -> (N, d) float32 (resized to ``image_size``, batched, no grad)."""
        import torch

        images = np.asarray(images)
        if images.ndim != 4 or images.shape[-1] != 3:
            raise FoldlabError(f"expected images (N, H, W, 3) uint8 RGB; got shape {images.shape}")
        if images.dtype != np.uint8:
            raise FoldlabError(f"expected uint8 images (0..255); got dtype {images.dtype}")
        start = time.perf_counter()
        out = []
        with torch.inference_mode():
            for i in range(0, images.shape[0], self.batch_size):
                chunk = self._prepare(images[i : i + self.batch_size])
                x = torch.from_numpy(np.ascontiguousarray(chunk)).to(self.device)
                x = x.permute(0, 3, 1, 2).float().div_(255.0)
                out.append(self.model.embed(x).float().cpu().numpy())
        self.seconds += time.perf_counter() - start
        self.images += images.shape[0]
        if not out:
            dim = self.info.dim or 0
            return np.zeros((0, dim), np.float32)
        result = np.concatenate(out).astype(np.float32, copy=False)
        if self.info.dim is None:
            self.info.dim = int(result.shape[1])
        return result

    def embed_frames(self, frames: np.ndarray) -> np.ndarray:
        """(V, T, H, W, 3) uint8 RGB frames of V cameras -> (V, T, d) float32 embeddings."""
        frames = np.asarray(frames)
        if frames.ndim != 5:
            raise FoldlabError(f"expected frames (V, T, H, W, 3); got shape {frames.shape}")
        V, T = frames.shape[:2]
        flat = self.embed_images(frames.reshape(V * T, *frames.shape[2:]))
        return flat.reshape(V, T, -1)

    # ------------------------------------------------------------------ cache
    def cache_key(self, demo: Demo) -> str:
        """Hash of the checkpoint content, the preprocessing and the demo's files (path, size, mtime)."""
        from foldlab.data import frame_files

        h = hashlib.sha256(
            f"v{EMBED_CACHE_VERSION}|{self.info.sha256 or id(self.model)}|{self.image_size}|"
            f"{demo.num_frames}".encode()
        )
        for cam, src in demo.cameras.items():
            src = Path(src)
            files = frame_files(src) if src.is_dir() else [src]
            h.update(f"|{cam}".encode())
            for f in files:
                st = f.stat()
                h.update(f"|{f.resolve()}|{st.st_size}|{st.st_mtime_ns}".encode())
        return h.hexdigest()[:24]

    def cache_path(self, demo: Demo) -> Path:
        """Where ``demo``'s embeddings are cached for this checkpoint."""
        model_dir = (self.info.sha256 or f"unsaved-{id(self.model)}")[:16]
        return self.cache_dir / "embeddings" / model_dir / f"{_safe(demo.id)}-{self.cache_key(demo)}.npy"

    def embed_demo(
        self, demo: Demo, *, frames: np.ndarray | None = None, use_cache: bool = True
    ) -> np.ndarray:
        """A :class:`foldlab.data.Demo`'s embeddings, (V, T, d) float32, cameras in ``demo.cameras`` order.

        Read from the cache when this checkpoint has embedded these files before; otherwise decoded
        (or taken from ``frames``, (V, T, H, W, 3)), embedded and written atomically to the cache.
        Only checkpoints loaded from a file are cached.
        """
        self.check_cameras(list(demo.cameras), what=f"demo {demo.id} ({demo.path})")
        cacheable = use_cache and self.info.sha256 is not None
        path = self.cache_path(demo) if cacheable else None
        if path is not None and path.exists():
            try:
                arr = np.load(path)
                if arr.shape[:2] == (len(demo.cameras), demo.num_frames) and arr.dtype == np.float32:
                    return arr
            except (OSError, ValueError, EOFError):
                pass  # a damaged cache file is rebuilt below
        if frames is None:
            from foldlab.data import read_demo_frames

            frames = read_demo_frames(demo, size=self.image_size)
        emb = self.embed_frames(frames)
        if path is not None:
            atomic_save_npy(path, emb)
            meta = path.with_suffix(".json")
            if not meta.exists():
                atomic_write_text(
                    meta, json.dumps({"demo": demo.id, "path": str(demo.path), **self.info.to_dict()})
                )
        return emb

    def ms_per_image(self) -> float:
        """Mean milliseconds per embedded image so far (nan before the first)."""
        return 1000.0 * self.seconds / self.images if self.images else float("nan")


def _info_of(
    path: Path, ckpt: dict[str, Any], model: torch.nn.Module, device: str, checked: int
) -> EmbedderInfo:
    hp = dict(ckpt.get("hyper_parameters") or {})
    dm = dict(ckpt.get("datamodule_hyper_parameters") or {})
    image_size = hp.get("image_size") or dict(getattr(model, "hparams", {}) or {}).get("image_size")
    image_size = image_size or dm.get("image_size")
    if not image_size:
        raise CheckpointError(f"{path}: the checkpoint's hparams do not record image_size")
    return EmbedderInfo(
        checkpoint=str(path.resolve()),
        sha256=file_sha256(path),
        global_step=ckpt.get("global_step"),
        epoch=ckpt.get("epoch"),
        image_size=int(image_size),
        dim=getattr(model, "output_dim", None) or hp.get("embedding_dim") or hp.get("dim"),  # 2 d: a guide
        cameras=training_cameras(ckpt),
        device=str(device),
        weights_checked=checked,
        datamodule=dm,
        datamodule_state=datamodule_state(ckpt),
        scoring=recorded_scoring(ckpt),
    )

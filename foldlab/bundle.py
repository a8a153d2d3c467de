"""An exported metric: a folder that runs with numpy + onnxruntime, without torch, Lightning or timm.

``foldlab export`` (:mod:`foldlab.export`) writes the folder; :func:`open_bundle` reads it back::

    <bundle>/
      bundle.json     what the rest is: format version, foldlab version, image size, cameras, the estimator's
                      aligner / fusion / camera-fusion options, the source checkpoint, a sha256 per file
      embedder.onnx   the embedding network: float32 (B, 3, S, S) in [0, 1] -> (B, d)   (or embedder.pt,
                      a TorchScript file, with --format torchscript; that one needs torch to run)
      experts.npz     expert_<k>: (V, M_k, d) float32 embeddings; coordinate_<k>: (M_k,) float64, the
                      expert's progress coordinate (what frame j of expert k means as progress), or
                      (V, M_k): one per camera (``per_camera`` with a coordinate read from each camera)

The bundle carries the experts' *coordinates*, not only the name of the rule that made them, so that a
bundle gives the same progress whatever later foldlab versions do to that rule.
"""

from __future__ import annotations

import hashlib
import json
import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from foldlab import __version__
from foldlab.errors import FoldlabError

__all__ = [
    "BUNDLE_FILE",
    "BUNDLE_FORMAT",
    "Bundle",
    "BundleEmbedder",
    "BundleError",
    "is_bundle",
    "open_bundle",
]

BUNDLE_FILE = "bundle.json"
BUNDLE_FORMAT = 1  # bump when the layout above changes; readers refuse other versions
EXPERTS_FILE = "experts.npz"


class BundleError(FoldlabError):
    """An exported bundle that cannot be used: missing or damaged file, other format or foldlab version."""


def is_bundle(path: str | Path) -> bool:
    """Whether ``path`` is a bundle folder (it holds ``bundle.json``)."""
    return (Path(path).expanduser() / BUNDLE_FILE).is_file()


def file_sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _release(version: str) -> tuple[str, ...]:
    # 0.x releases may change the meaning of a bundle in a minor version: compare (major, minor).
    return tuple(version.split(".")[:2])


@dataclass
class BundleInfo:
    """Provenance of a bundle's embedder, shaped like :class:`foldlab.embed.EmbedderInfo` where they meet."""

    checkpoint: str | None
    sha256: str | None
    global_step: int | None
    image_size: int
    dim: int
    cameras: list[str]
    device: str = "cpu"
    bundle: str = ""
    extra: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {
            "checkpoint": self.checkpoint,
            "sha256": self.sha256,
            "global_step": self.global_step,
            "image_size": self.image_size,
            "dim": self.dim,
            "cameras": self.cameras,
            "device": self.device,
            "bundle": self.bundle,
        }


class BundleEmbedder:
    """The bundle's embedding network behind the same calls as :class:`foldlab.embed.Embedder`:
    ``embed_images`` (N, H, W, 3) uint8 RGB -> (N, d) float32,
    ``embed_frames`` (V, T, H, W, 3) -> (V, T, d)."""

    def __init__(
        self,
        model_path: Path,
        fmt: str,
        info: BundleInfo,
        *,
        batch_size: int = 128,
        threads: int | None = None,
    ) -> None:
        self.info = info
        self.image_size = int(info.image_size)
        self.batch_size = int(batch_size)
        self.format = fmt
        self.seconds = 0.0
        self.images = 0
        if fmt == "onnx":
            try:
                import onnxruntime as ort
            except ImportError as exc:
                raise BundleError(
                    f"{model_path}: running an ONNX bundle needs onnxruntime: pip install 'foldlab[export]'"
                ) from exc
            opts = ort.SessionOptions()
            if threads:
                opts.intra_op_num_threads = int(threads)
            try:
                self._session = ort.InferenceSession(
                    str(model_path), opts, providers=["CPUExecutionProvider"]
                )
            except Exception as exc:
                raise BundleError(
                    f"{model_path}: onnxruntime cannot load it ({type(exc).__name__}: {exc})"
                ) from exc
            self._input = self._session.get_inputs()[0].name
            self._run = lambda x: self._session.run(None, {self._input: x})[0]
        elif fmt == "torchscript":
            try:
                import torch
            except ImportError as exc:
                raise BundleError(
                    f"{model_path}: a TorchScript bundle needs torch; export with --format onnx "
                    "to run without it"
                ) from exc
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", FutureWarning)  # torch.jit's deprecation notice
                    module = torch.jit.load(str(model_path), map_location="cpu").eval()
            except Exception as exc:
                raise BundleError(
                    f"{model_path}: torch.jit cannot load it ({type(exc).__name__}: {exc})"
                ) from exc

            def run(x: np.ndarray) -> np.ndarray:
                with torch.inference_mode():
                    return module(torch.from_numpy(x)).float().numpy()

            self._run = run
        else:
            raise BundleError(
                f"{model_path}: embedder format {fmt!r} is not known; accepted: onnx, torchscript"
            )

    def check_cameras(
        self, cameras: int | Sequence[str], expected: int | Sequence[str] | None = None, what: str = "input"
    ) -> None:
        """Raise when ``cameras`` differs in number from the bundle's cameras (as the Embedder does)."""
        from foldlab.embed import CameraMismatchError

        ref = list(self.info.cameras) if expected is None else expected
        n = cameras if isinstance(cameras, int) else len(cameras)
        m = ref if isinstance(ref, int) else len(ref)
        if n != m:
            names = "" if isinstance(ref, int) else f" ({', '.join(ref)})"
            raise CameraMismatchError(
                f"{what} has {n} camera(s), but the bundle's experts have {m}{names}; "
                "give one video per camera"
            )

    def _prepare(self, images: np.ndarray) -> np.ndarray:
        import cv2

        s = self.image_size
        if images.shape[1:3] != (s, s):
            images = np.stack(
                [cv2.resize(np.ascontiguousarray(f), (s, s), interpolation=cv2.INTER_AREA) for f in images]
            )
        # The same float conversion as Embedder: uint8 -> float32 / 255, NHWC -> NCHW.
        return np.ascontiguousarray(images.transpose(0, 3, 1, 2), dtype=np.float32) / np.float32(255.0)

    def embed_images(self, images: np.ndarray) -> np.ndarray:
        """(N, H, W, 3) uint8 RGB -> (N, d) float32."""
        images = np.asarray(images)
        if images.ndim != 4 or images.shape[-1] != 3 or images.dtype != np.uint8:
            raise FoldlabError(
                f"expected images (N, H, W, 3) uint8 RGB; got shape {images.shape}, dtype {images.dtype}"
            )
        start = time.perf_counter()
        out = [
            np.asarray(self._run(self._prepare(images[i : i + self.batch_size])), dtype=np.float32)
            for i in range(0, images.shape[0], self.batch_size)
        ]
        self.seconds += time.perf_counter() - start
        self.images += images.shape[0]
        return np.concatenate(out) if out else np.zeros((0, self.info.dim), np.float32)

    def embed_frames(self, frames: np.ndarray) -> np.ndarray:
        """(V, T, H, W, 3) uint8 RGB frames of V cameras -> (V, T, d) float32."""
        frames = np.asarray(frames)
        if frames.ndim != 5:
            raise FoldlabError(f"expected frames (V, T, H, W, 3); got shape {frames.shape}")
        v, t = frames.shape[:2]
        return self.embed_images(frames.reshape(v * t, *frames.shape[2:])).reshape(v, t, -1)

    def ms_per_image(self) -> float:
        return 1000.0 * self.seconds / self.images if self.images else float("nan")


@dataclass
class Bundle:
    """A loaded bundle: its embedder, experts, coordinates and estimator options."""

    path: Path
    manifest: dict[str, Any]
    embedder: BundleEmbedder
    experts: list[np.ndarray]  # (V, M_k, d) float32 each
    coordinates: list[np.ndarray]  # (M_k,) float64 each, or (V, M_k): one per camera
    expert_ids: list[str]

    @property
    def cameras(self) -> list[str]:
        return list(self.manifest["cameras"])

    @property
    def options(self) -> dict[str, Any]:
        """The estimator's ``aligner``, ``fusion`` and ``cameras`` specs (and the coordinate's name)."""
        return dict(self.manifest["estimator"])

    def estimator(self, camera_positions: Sequence[int] | None = None) -> Any:
        """A :class:`foldlab.progress.ProgressEstimator` over the bundle's experts (optionally only the
        cameras at ``camera_positions``), with the bundle's own coordinates."""
        from foldlab.progress import ProgressEstimator

        experts = (
            self.experts if camera_positions is None else [e[list(camera_positions)] for e in self.experts]
        )
        coordinates = [  # a per-camera coordinate has one row per camera: keep the chosen cameras' rows
            c[list(camera_positions)] if c.ndim == 2 and camera_positions is not None else c
            for c in self.coordinates
        ]
        opts = self.options
        return ProgressEstimator(
            experts,
            aligner=opts["aligner"],
            fusion=opts["fusion"],
            cameras=opts["cameras"],
            coordinate=coordinates,
            band=opts.get("band", "mad"),  # a bundle written before the calibrated band: the band it had
            smooth=int(opts.get("smooth", 1)),  # before the option: none
        )


def _fail(path: Path, what: str) -> BundleError:
    return BundleError(
        f"{path}: {what}; export it again with `foldlab export --ckpt CKPT --out {path.parent}`"
    )


def open_bundle(path: str | Path, *, batch_size: int = 128, threads: int | None = None) -> Bundle:
    """Read and check a bundle folder: every file present with the sha256 the manifest recorded, the same
    bundle format, and a bundle written by this foldlab release (major.minor)."""
    root = Path(path).expanduser()
    manifest_path = root / BUNDLE_FILE
    if not manifest_path.is_file():
        raise BundleError(f"{root}: not a foldlab bundle (no {BUNDLE_FILE}); write one with `foldlab export`")
    try:
        manifest = json.loads(manifest_path.read_text())
    except (OSError, ValueError) as exc:
        raise _fail(manifest_path, f"unreadable ({exc})") from exc
    if not isinstance(manifest, dict) or manifest.get("format") != "foldlab-bundle":
        raise BundleError(f'{manifest_path}: not a foldlab bundle manifest (no "format": "foldlab-bundle")')
    if manifest.get("format_version") != BUNDLE_FORMAT:
        raise _fail(
            manifest_path,
            f"bundle format {manifest.get('format_version')!r}, this foldlab reads format {BUNDLE_FORMAT}",
        )
    theirs = str(manifest.get("foldlab_version", "?"))
    if _release(theirs) != _release(__version__):
        raise _fail(manifest_path, f"written by foldlab {theirs}, this is foldlab {__version__}")
    for name, digest in dict(manifest.get("files") or {}).items():
        f = root / name
        if not f.is_file():
            raise _fail(f, "missing from the bundle")
        if file_sha256(f) != digest:
            raise _fail(f, "damaged (its sha256 differs from the one bundle.json recorded)")
    emb = manifest["embedder"]
    info = BundleInfo(
        checkpoint=manifest.get("source", {}).get("checkpoint"),
        sha256=manifest.get("source", {}).get("sha256"),
        global_step=manifest.get("source", {}).get("global_step"),
        image_size=int(emb["image_size"]),
        dim=int(emb["dim"]),
        cameras=list(manifest["cameras"]),
        bundle=str(root),
    )
    embedder = BundleEmbedder(root / emb["file"], emb["format"], info, batch_size=batch_size, threads=threads)
    with np.load(root / EXPERTS_FILE) as z:
        n = int(manifest["experts"]["count"])
        experts = [np.asarray(z[f"expert_{k}"], dtype=np.float32) for k in range(n)]
        coordinates = [np.asarray(z[f"coordinate_{k}"], dtype=np.float64) for k in range(n)]
    return Bundle(root, manifest, embedder, experts, coordinates, list(manifest["experts"].get("ids") or []))

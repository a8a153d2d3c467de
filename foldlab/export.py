"""``foldlab export``: a trained metric as a self-contained bundle (see :mod:`foldlab.bundle` for the layout).

The bundle holds what the session of a checkpoint holds: the embedding network (ONNX or TorchScript), the
experts' embeddings and progress coordinates, and the aligner / fusion options. It is written into a
temporary folder beside ``out`` and moved into place only when complete, so a killed export leaves no
half-written bundle.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from foldlab import __version__
from foldlab.bundle import BUNDLE_FILE, BUNDLE_FORMAT, EXPERTS_FILE, BundleError, file_sha256
from foldlab.errors import FoldlabError

__all__ = ["FORMATS", "export_bundle", "export_session"]

FORMATS = ("onnx", "torchscript")
ONNX_OPSET = 17


def _export_network(network: Any, image_size: int, fmt: str, path: Path) -> None:
    import torch

    example = torch.rand(2, 3, image_size, image_size)
    network = network.eval()
    with warnings.catch_warnings():
        # The tracer's notes on shape checks and torch.jit's deprecation notices are not the user's to act on.
        for category in (FutureWarning, DeprecationWarning, torch.jit.TracerWarning):
            warnings.simplefilter("ignore", category)
        _trace(network, example, fmt, path)


def _trace(network: Any, example: Any, fmt: str, path: Path) -> None:
    import torch

    if fmt == "onnx":
        try:
            torch.onnx.export(
                network,
                (example,),
                str(path),
                input_names=["images"],
                output_names=["embeddings"],
                dynamic_axes={"images": {0: "batch"}, "embeddings": {0: "batch"}},
                opset_version=ONNX_OPSET,
                dynamo=False,
            )
        except ImportError as exc:
            raise FoldlabError(
                f"exporting to ONNX needs the onnx package: pip install 'foldlab[export]' ({exc})"
            ) from exc
    else:
        with torch.no_grad():
            torch.jit.trace(network, example).save(str(path))


def _replace_folder(tmp: Path, out: Path) -> None:
    """Move the finished ``tmp`` folder to ``out``; a bundle already there is swapped out, then removed."""
    old = None
    if out.exists():
        if not (out / BUNDLE_FILE).is_file() and any(out.iterdir()):
            raise BundleError(
                f"{out}: exists and is not a foldlab bundle; choose an empty or new --out folder"
            )
        old = out.with_name(f".{out.name}.old-{os.getpid()}")
        os.replace(out, old)
    os.replace(tmp, out)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def export_session(session: Any, out: str | Path, fmt: str = "onnx") -> Path:
    """Write the bundle of an open session (:func:`foldlab.session.open_session`) to the folder ``out``."""
    if fmt not in FORMATS:
        raise FoldlabError(f"--format {fmt!r} is not known; accepted: {', '.join(FORMATS)}")
    embedder, estimator = session.embedder, session.estimator
    out = Path(out).expanduser()
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.tmp-", dir=out.parent))
    try:
        tmp.chmod(0o755)  # mkdtemp's 0700 would make the bundle private to its writer
        model_file = "embedder.onnx" if fmt == "onnx" else "embedder.pt"
        _export_network(embedder.model.model, embedder.image_size, fmt, tmp / model_file)
        arrays: dict[str, np.ndarray] = {}
        for k, expert in enumerate(estimator.experts):
            # estimator.experts are the float32 embeddings widened to float64: narrowing back is exact.
            arrays[f"expert_{k}"] = expert.astype(np.float32)
            rows = np.stack([chan[k] for chan in estimator.coordinates]).astype(np.float64)
            # one row when every channel agrees (time, labels, one channel), else one per channel (camera)
            arrays[f"coordinate_{k}"] = rows[0] if (rows == rows[0]).all() else rows
        np.savez(tmp / EXPERTS_FILE, **arrays)
        options = session.options
        info = embedder.info
        manifest = {
            "format": "foldlab-bundle",
            "format_version": BUNDLE_FORMAT,
            "foldlab_version": __version__,
            "embedder": {
                "file": model_file,
                "format": fmt,
                "image_size": int(embedder.image_size),
                "dim": int(estimator.dim),
                "input": "float32 (B, 3, S, S) in [0, 1]",
            },
            "cameras": list(session.cameras),
            "experts": {
                "file": EXPERTS_FILE,
                "count": len(estimator.experts),
                "ids": [getattr(d, "id", str(d)) for d in getattr(session, "experts", [])],
            },
            "estimator": {
                "aligner": _jsonable(options.aligner_spec()),
                "fusion": _jsonable(options.fusion),
                "cameras": _jsonable(options.cameras),
                "coordinate": estimator.coordinate,
                "band": estimator.band,
                "smooth": estimator.smooth,
            },
            "source": {"checkpoint": info.checkpoint, "sha256": info.sha256, "global_step": info.global_step},
            "files": {name: file_sha256(tmp / name) for name in (model_file, EXPERTS_FILE)},
        }
        (tmp / BUNDLE_FILE).write_text(json.dumps(manifest, indent=2) + "\n")
        _replace_folder(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out


def _jsonable(value: Any) -> Any:
    from foldlab.outputs import jsonable as convert

    return convert(value)


def export_bundle(ckpt: str | Path, out: str | Path, fmt: str = "onnx", **session_kwargs: Any) -> Path:
    """Open ``ckpt``'s session (its experts, the options in ``session_kwargs``) and export it to ``out``."""
    from foldlab.session import open_session

    return export_session(open_session(ckpt, **session_kwargs), out, fmt)

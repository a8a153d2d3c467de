"""Cost figures (EVALUATION.md "Cost"): latency summaries, peak memory, the hardware they were measured on."""

from __future__ import annotations

import os
import platform
import resource
import sys
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from foldlab.data import Demo
    from foldlab.session import Session

__all__ = [
    "cost_figures",
    "hardware",
    "hardware_string",
    "latency_summary",
    "peak_memory_mb",
    "split_stream_time",
]


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _usable_cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def hardware(device: str = "cpu") -> dict[str, object]:
    """What the numbers were measured on: CPU model and cores, torch threads and version, GPU if used."""
    info: dict[str, object] = {
        "cpu": _cpu_model(),
        "cores": _usable_cores(),
        "platform": platform.platform(),
        "python": sys.version.split()[0],
        "device": device,
    }
    try:
        import torch

        info["torch"] = torch.__version__
        info["torch_threads"] = torch.get_num_threads()
        if str(device).startswith("cuda") and torch.cuda.is_available():
            info["gpu"] = torch.cuda.get_device_name(torch.device(device))
    except ImportError:  # pragma: no cover - torch is a dependency
        pass
    return info


def hardware_string(device: str = "cpu") -> str:
    """One line for reports, e.g. ``"Intel Xeon ... (2 cores, torch 2.4 with 2 threads), device cpu"``."""
    h = hardware(device)
    gpu = f", GPU {h['gpu']}" if "gpu" in h else ""
    return (
        f"{h['cpu']} ({h['cores']} cores, torch {h.get('torch', '?')} with "
        f"{h.get('torch_threads', '?')} threads)"
        f"{gpu}, device {device}"
    )


def peak_memory_mb(device: str = "cpu") -> dict[str, float]:
    """Peak resident memory of this process (MiB) and, on CUDA, peak allocated GPU memory (MiB)."""
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    # Linux reports KiB, macOS bytes.
    out = {"rss_mb": rss / (1024 * 1024) if sys.platform == "darwin" else rss / 1024}
    if str(device).startswith("cuda"):
        try:
            import torch

            if torch.cuda.is_available():
                out["gpu_mb"] = torch.cuda.max_memory_allocated(torch.device(device)) / 2**20
        except ImportError:  # pragma: no cover
            pass
    return out


def latency_summary(ms: Sequence[float]) -> dict[str, float]:
    """Mean, median, p95 and max of per-frame latencies in milliseconds (nan when empty)."""
    v = np.asarray(list(ms), dtype=np.float64)
    if v.size == 0:
        return {
            "mean": float("nan"),
            "median": float("nan"),
            "p95": float("nan"),
            "max": float("nan"),
            "n": 0,
        }
    return {
        "mean": float(v.mean()),
        "median": float(np.median(v)),
        "p95": float(np.percentile(v, 95)),
        "max": float(v.max()),
        "n": int(v.size),
    }


def split_stream_time(stream: object, total_s: float) -> tuple[float, float] | None:
    """Split the time of one ``ProgressStream.update`` into (align, fuse) seconds.

    Uses the stream's own ``last_timing`` (``{"align": s, "fuse": s}``) when it reports one; otherwise the
    fusion of the last frame is replayed and timed (``stream.last`` holds its inputs) and the rest of
    ``total_s`` is alignment. None when neither is possible.
    """
    import time

    timing = getattr(stream, "last_timing", None)
    if isinstance(timing, dict) and "align" in timing and "fuse" in timing:
        return float(timing["align"]), float(timing["fuse"])
    last = getattr(stream, "last", None)
    estimator = getattr(stream, "estimator", None)
    fusion = getattr(estimator, "fusion", None)
    if last is None or fusion is None or not hasattr(last, "expert_progress"):
        return None
    t0 = time.perf_counter()
    fusion.fuse(last.expert_progress, last.cost)
    fuse_s = time.perf_counter() - t0
    return max(0.0, total_s - fuse_s), fuse_s


def cost_figures(
    session: Session, demo: Demo, emb: np.ndarray, frames: int, score_s: float, frames_scored: int
) -> dict[str, Any]:
    """The evaluation's cost figures: embedding time per image and per frame (all cameras), streaming
    align + fuse latency per frame on ``frames`` frames of ``demo`` (``emb``: its embeddings), the offline
    scoring time per frame (``score_s`` over ``frames_scored``), end-to-end rate, memory, hardware."""
    import math
    import time

    from foldlab.data import read_demo_frames

    embedder, estimator = session.embedder, session.estimator
    n = min(demo.num_frames, frames)
    images = read_demo_frames(demo, size=embedder.image_size)[:, :n]
    cameras = images.shape[0]
    embedder.embed_frames(images[:, : min(n, 4)])  # warm-up: first calls pay allocation and kernel selection
    t0 = time.perf_counter()
    embedder.embed_frames(images)
    embed_ms_frame = 1000.0 * (time.perf_counter() - t0) / n
    stream = estimator.stream()
    align_ms: list[float] = []
    fuse_ms: list[float] = []
    total_ms: list[float] = []
    for t in range(n):
        t0 = time.perf_counter()
        stream.update(emb[:, t])
        total = time.perf_counter() - t0
        total_ms.append(1000.0 * total)
        split = split_stream_time(stream, total)
        if split is not None:
            align_ms.append(1000.0 * split[0])
            fuse_ms.append(1000.0 * split[1])
    stream_ms = float(np.median(total_ms)) if total_ms else math.nan
    device = str(embedder.device)
    out = {
        "frames_timed": n,
        "cameras": cameras,
        "experts": len(estimator.experts),
        "embed_ms_per_image": embed_ms_frame / cameras,
        "embed_ms_per_frame": embed_ms_frame,
        "stream_ms_per_frame": latency_summary(total_ms),
        "offline_score_ms_per_frame": 1000.0 * score_s / max(1, frames_scored),
        "fps_end_to_end": 1000.0 / (embed_ms_frame + stream_ms) if stream_ms == stream_ms else math.nan,
        "peak_memory": peak_memory_mb(device),
        "hardware": hardware(device),
        "hardware_string": hardware_string(device),
    }
    if align_ms:
        out["align_ms_per_frame"] = latency_summary(align_ms)
        out["fuse_ms_per_frame"] = latency_summary(fuse_ms)
    return out

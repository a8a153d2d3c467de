"""Cost figures (EVALUATION.md "Cost"): latency summaries, peak memory and the hardware they were measured on."""

from __future__ import annotations

import os
import platform
import resource
import sys
from collections.abc import Sequence

import numpy as np

__all__ = ["hardware", "hardware_string", "latency_summary", "peak_memory_mb", "split_stream_time"]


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
        f"{h['cpu']} ({h['cores']} cores, torch {h.get('torch', '?')} with {h.get('torch_threads', '?')} threads)"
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
        return {"mean": float("nan"), "median": float("nan"), "p95": float("nan"), "max": float("nan"), "n": 0}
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

"""Soak test of `foldlab monitor`: a long stream (a recording looped to 20,000 frames, 3 cameras) through the
real monitor path (session, embedder, streaming progress, per-frame CSV), watching memory and latency.

    .venv/bin/python benchmarks/soak_monitor.py                       # tiny checkpoint, 20,000 frames
    .venv/bin/python benchmarks/soak_monitor.py --ckpt CKPT --frames 50000 --json soak.json

It prints the CPU model and load, the resident memory (RSS, from /proc/self/status or psutil) after the
warm-up and at the end with the growth in % (the issue's bar: < 5%), the RSS trend after the warm-up, and
p50 / p99 latency of every 1000-frame window (the first and the last side by side): a per-frame state that
grows with the stream (a list per frame, an alignment over the whole prefix) shows as RSS that climbs and a
latency that rises window after window.

Without --ckpt it writes a small synthetic dataset (`foldlab synth --preset quick`) and trains a tiny
checkpoint on it (a minute): enough to exercise the pipeline, not the quickstart's network.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def rss_mb() -> float:
    """Resident memory of this process in MiB (psutil when installed, else /proc/self/status)."""
    try:
        import psutil

        return psutil.Process().memory_info().rss / 2**20
    except ImportError:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    raise RuntimeError("cannot read this process's resident memory (no psutil, no /proc/self/status)")


class Sampled:
    """A source that records (frame, seconds, RSS MiB) every ``every`` frames it delivers."""

    def __init__(self, source: Any, every: int, log: list[tuple[int, float, float]]) -> None:
        self.source, self.every, self.log = source, every, log
        self.name, self.spec, self.fps = source.name, source.spec, source.fps
        self.index = 0

    def read(self) -> np.ndarray | None:
        frame = self.source.read()
        if frame is not None:
            if self.index % self.every == 0:
                self.log.append((self.index, time.perf_counter(), rss_mb()))
            self.index += 1
        return frame

    def close(self) -> None:
        self.source.close()


class Faulty:
    """A source with faults put in: every ``corrupt_every``-th frame is corrupt (a decode failure), and the
    frame ``stall_at`` comes ``stall_s`` seconds late (a camera that stops delivering for a while)."""

    def __init__(self, source: Any, corrupt_every: int = 0, stall_at: int = -1, stall_s: float = 0.0) -> None:
        self.source, self.corrupt_every, self.stall_at, self.stall_s = (
            source,
            corrupt_every,
            stall_at,
            stall_s,
        )
        self.name, self.spec, self.fps = source.name, source.spec, source.fps
        self.index = 0

    def read(self) -> np.ndarray | None:
        from foldlab.tools.sources import CorruptFrame

        frame = self.source.read()
        i, self.index = self.index, self.index + 1
        if frame is not None and i == self.stall_at:
            time.sleep(self.stall_s)
        if frame is not None and self.corrupt_every and i % self.corrupt_every == self.corrupt_every - 1:
            raise CorruptFrame("a decode failure put in by the soak", i)
        return frame

    def close(self) -> None:
        self.source.close()


def tiny_checkpoint(data: Path, work: Path) -> Path:
    """A few Lightning steps of a small TCN on ``data`` (as tests/test_evaluate.py's tiny checkpoint)."""
    import lightning as L

    from foldlab.data import FoldDataModule
    from foldlab.models.tcn import TCNModule

    L.seed_everything(0)
    dm = FoldDataModule(
        root=str(data),
        image_size=64,
        demos_per_batch=2,
        steps_per_demo=4,
        batches_per_epoch=5,
        val_batches=1,
        cache_dir=str(work / "cache"),
    )
    model = TCNModule(
        backbone={"name": "small_cnn", "reduction": 4, "width": 24},
        conv_channels=(32, 32, 32, 32),
        fc_dim=512,
        embedding_dim=32,
    )
    trainer = L.Trainer(
        accelerator="cpu",
        devices=1,
        max_steps=5,
        logger=False,
        enable_progress_bar=False,
        enable_model_summary=False,
        num_sanity_val_steps=0,
        limit_val_batches=0,
        default_root_dir=str(work),
        enable_checkpointing=False,
    )
    trainer.fit(model, datamodule=dm)
    path = work / "tiny.ckpt"
    trainer.save_checkpoint(path)
    return path


def windows(values: list[float], size: int) -> list[tuple[int, float, float, float]]:
    """(first frame, p50, p99, min) of each full window of ``size`` frames. On a shared machine p50 and p99
    follow the other processes' load; the minimum is the pipeline's own cost and shows a growth with t."""
    a = np.asarray(values)
    return [
        (i, *(float(np.percentile(a[i : i + size], q)) for q in (50, 99)), float(a[i : i + size].min()))
        for i in range(0, len(a) - size + 1, size)
    ]


def history_mb(summary: Any) -> float:
    """MiB held by the summary's per-frame records (bounded: foldlab.tools.monitor.MonitorSummary.nbytes)."""
    return summary.nbytes() / 2**20


def logged_ms(path: Path, stage: str) -> list[float]:
    """Every frame's latency of ``stage`` from the monitor's CSV log (the summary keeps histograms only)."""
    with open(path, newline="") as f:
        values = [float(r[f"{stage}_ms"]) for r in csv.DictReader(f)]
    return [v for v in values if not np.isnan(v)]


def state_size(stream: Any) -> tuple[int, int]:
    """(bytes of numpy arrays, items in lists) held by a ProgressStream's online aligners."""
    arrays = items = 0
    for online in getattr(stream, "_online", []):
        for value in vars(online).values():
            if isinstance(value, np.ndarray):
                arrays += value.nbytes
            elif isinstance(value, list | dict):
                items += len(value)
    return arrays, items


def aligner_check(session: Any, frames: int, window: int) -> dict[str, Any]:
    """The streaming progress alone over ``frames`` embeddings (the first expert's, cycled, plus noise): the
    update time of the first and the last window and the online aligners' state at the start and the end.
    Per-frame work O(sum M * step) and a state of O(sum M) show as equal figures at both ends."""
    stream = session.stream()
    expert = np.asarray(session.expert_embeddings[0], dtype=np.float64)  # (V, M, d)
    noise = np.random.default_rng(0).normal(0.0, 0.01, size=(window, *expert[:, 0].shape))
    times = np.empty(frames)
    stream.update(expert[:, 0])
    start_state = state_size(stream)
    for t in range(frames):
        x = expert[:, t % expert.shape[1]] + noise[t % window]
        t0 = time.perf_counter()
        stream.update(x)
        times[t] = time.perf_counter() - t0
    end_state = state_size(stream)
    us = [1e6 * float(np.median(times[i : i + window])) for i in (0, frames - window)]
    return {
        "frames": frames,
        "update_us_p50_first_last": us,
        "state_start": start_state,
        "state_end": end_state,
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--ckpt", help="checkpoint (default: train a tiny one on a quick synthetic dataset)")
    ap.add_argument("--data", help="dataset of the experts and the recording (default: the checkpoint's)")
    ap.add_argument("--frames", type=int, default=20_000, help="frames streamed per camera (default: 20000)")
    ap.add_argument(
        "--warmup-frames", type=int, default=2000, help="RSS baseline after N frames (default: 2000)"
    )
    ap.add_argument(
        "--sample-every", type=int, default=250, metavar="N", help="RSS every N frames (default: 250)"
    )
    ap.add_argument("--window", type=int, default=1000, help="latency window in frames (default: 1000)")
    ap.add_argument("--threads", type=int, default=1, help="torch threads (default: 1, as foldlab monitor)")
    ap.add_argument(
        "--frame-timeout", type=float, default=5.0, help="the monitor's frame timeout (default: 5)"
    )
    ap.add_argument("--work", help="folder for the dataset, checkpoint and CSV (default: a temporary one)")
    ap.add_argument("--json", help="write the figures to this JSON file")
    ap.add_argument(
        "--corrupt-every",
        type=int,
        default=0,
        metavar="N",
        help="make every N-th frame of the second camera corrupt (default: 0, none)",
    )
    ap.add_argument(
        "--stall-at",
        type=int,
        default=-1,
        metavar="F",
        help="the last camera's frame F comes --stall-s seconds late (default: none)",
    )
    ap.add_argument("--stall-s", type=float, default=7.0, help="length of that stall (default: 7 s)")
    # (internal) write the dataset and tiny checkpoint into --work, then exit
    ap.add_argument("--prepare", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()

    import torch

    from foldlab.session import open_session
    from foldlab.tools.monitor import monitor
    from foldlab.tools.sources import LoopSource

    torch.set_num_threads(args.threads)
    work = Path(args.work) if args.work else Path(tempfile.mkdtemp(prefix="soak-monitor-"))
    work.mkdir(parents=True, exist_ok=True)
    ckpt, data = args.ckpt, args.data
    if args.prepare:
        from foldlab.data.synth import generate

        if not (work / "data" / "splits.json").is_file():
            generate(work / "data", preset="quick", seed=0)
        tiny_checkpoint(work / "data", work)
        return 0
    if ckpt is None:
        data, ckpt = work / "data", work / "tiny.ckpt"
        if not ckpt.is_file():
            # In a process of its own: training's memory would inflate the soak's RSS baseline.
            subprocess.run([sys.executable, __file__, "--prepare", "--work", str(work)], check=True)
    session = open_session(ckpt, data=data, progress_bar=False)
    demo = (session.index.split("test") or session.index.split("val"))[0]
    recording = [demo.cameras[c] for c in session.cameras]
    log: list[tuple[int, float, float]] = []
    sources = [LoopSource(p, args.frames) for p in recording]
    sources[0] = Sampled(sources[0], args.sample_every, log)
    if args.corrupt_every:
        sources[1] = Faulty(sources[1], corrupt_every=args.corrupt_every)
    if args.stall_at >= 0:
        sources[-1] = Faulty(sources[-1], stall_at=args.stall_at, stall_s=args.stall_s)
    load0 = os.getloadavg()
    print(
        f"CPU: {cpu_model()}, {os.cpu_count()} cores; load average {load0[0]:.2f} at the start; "
        f"torch threads {args.threads}",
        flush=True,
    )
    print(
        f"{len(recording)} cameras x {args.frames} frames: {demo.id} ({demo.num_frames} frames) looped; "
        f"{len(session.experts)} experts; checkpoint {ckpt}",
        flush=True,
    )
    start = time.perf_counter()
    summary = monitor(
        session, sources, echo=None, csv_out=work / "soak.csv", frame_timeout=args.frame_timeout
    )
    wall = time.perf_counter() - start
    load1 = os.getloadavg()

    frames = np.array([f for f, _, _ in log])
    rss = np.array([r for _, _, r in log])
    after = frames >= args.warmup_frames
    base = float(rss[after][0])
    final = float(rss[-1])
    # MiB per frame -> KiB per 1000 frames
    slope = (
        float(np.polyfit(frames[after], rss[after], 1)[0] * 1000 * 1024) if after.sum() > 2 else float("nan")
    )
    growth = 100 * (final - base) / base
    wins = windows(logged_ms(work / "soak.csv", "total"), args.window)
    align = windows(logged_ms(work / "soak.csv", "align"), args.window)
    hist = history_mb(summary)
    print(
        f"{summary.frames} frames in {wall:.0f} s ({summary.frames / wall:.0f} frames/s), load average "
        f"{load1[0]:.2f} at the end; stopped: {summary.stopped}; corrupt: {summary.corrupt_frames or 'none'}"
    )
    print(
        f"RSS: {rss[0]:.1f} MiB at frame 0, {base:.1f} MiB after the warm-up (frame "
        f"{int(frames[after][0])}), {final:.1f} MiB at frame {int(frames[-1])}, max {rss[after].max():.1f}: "
        f"growth {growth:+.2f}% (trend {slope:+.1f} KiB per 1000 frames); the summary's per-frame records "
        f"hold {hist:.2f} MiB at the end"
    )
    print("\n| window (frames) | total p50 ms | total p99 ms | total min ms | align p50 ms |")
    print("|---|---|---|---|---|")
    nan = (0, np.nan, np.nan, np.nan)
    for (i, p50, p99, low), (_, a50, _, _) in zip(wins, align or [nan] * len(wins), strict=False):
        print(f"| {i}-{i + args.window - 1} | {p50:.2f} | {p99:.2f} | {low:.2f} | {a50:.3f} |")
    first, last = wins[0], wins[-1]
    print(
        f"\nfirst window p50 {first[1]:.2f} / p99 {first[2]:.2f} / min {first[3]:.2f} ms; last window p50 "
        f"{last[1]:.2f} / p99 {last[2]:.2f} / min {last[3]:.2f} ms; worst window p99 "
        f"{max(w[2] for w in wins):.2f} ms"
    )
    check = aligner_check(session, args.frames, args.window)
    print(
        f"streaming progress alone ({check['frames']} updates, no video): median update "
        f"{check['update_us_p50_first_last'][0]:.0f} us in the first window, "
        f"{check['update_us_p50_first_last'][1]:.0f} us in the last; online aligner state "
        f"{check['state_start'][0]} bytes + {check['state_start'][1]} list items after frame 1, "
        f"{check['state_end'][0]} bytes + {check['state_end'][1]} list items at the end"
    )
    if args.json:
        info = {
            "aligner_check": check,
            "cpu": cpu_model(),
            "cores": os.cpu_count(),
            "load_average": [load0[0], load1[0]],
            "frames": summary.frames,
            "cameras": len(recording),
            "wall_s": wall,
            "checkpoint": str(ckpt),
            "rss_mb": {
                "start": float(rss[0]),
                "after_warmup": base,
                "final": final,
                "growth_pct": growth,
                "trend_kib_per_1000_frames": slope,
                "summary_lists_mib": hist,
            },
            "rss_samples": [[int(f), float(r)] for f, _, r in log],
            "latency_windows_ms": [{"first_frame": i, "p50": a, "p99": b, "min": c} for i, a, b, c in wins],
            "align_p50_windows_ms": [a for _, a, _, _ in align],
            "stopped": summary.stopped,
            "corrupt_frames": summary.corrupt_frames,
            "faults": {
                "corrupt_every": args.corrupt_every,
                "stall_at": args.stall_at,
                "stall_s": args.stall_s,
            },
        }
        Path(args.json).write_text(json.dumps(info, indent=1))
    return summary.status


if __name__ == "__main__":
    raise SystemExit(main())

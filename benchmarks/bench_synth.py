"""Synthetic dataset generation time: ``foldlab.data.synth.generate(preset="default")``.

Run from the repository root::

    .venv/bin/python benchmarks/bench_synth.py                 # the default preset, all CPUs
    .venv/bin/python benchmarks/bench_synth.py --preset quick  # the test-sized one
    .venv/bin/python benchmarks/bench_synth.py --workers 1     # one process

Generates into a temporary folder (deleted afterwards) and prints the wall time, the demo and frame
counts, frames per second (per camera frame written: x3), the on-disk size and the machine it ran on.
The target for the default preset is under 3 minutes on a 2-core machine.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def main() -> int:
    from foldlab.data.synth import PRESETS, generate

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="default", choices=list(PRESETS))
    parser.add_argument("--workers", type=int, default=None)
    parser.add_argument("--size", type=int, default=None)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="bench-synth-"))
    try:
        t0 = time.perf_counter()
        root = generate(
            tmp / "data", preset=args.preset, seed=args.seed, size=args.size, workers=args.workers
        )
        seconds = time.perf_counter() - t0
        info = json.loads((root / "synth.json").read_text())
        size_mb = sum(p.stat().st_size for p in root.rglob("*") if p.is_file()) / 2**20
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    frames = info["num_frames"]
    print(f"machine: {platform.processor() or platform.machine()}, {cpus} CPUs, load average {load:.1f}")
    print(
        f"synth preset={args.preset} size={info['config']['size']} workers={args.workers or cpus}: "
        f"{info['num_demos']} demos, {frames} frames x {len(info['cameras'])} cameras, {size_mb:.1f} MiB"
    )
    print(
        f"seconds: {seconds:.1f}  ({frames / seconds:.0f} frames/s, "
        f"{3 * frames / seconds:.0f} camera frames/s)"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Data-loader speed: the frame cache against decoding videos, and training steps against in-memory batches.

(a) frames/s assembling random time-contrastive training batches (the same BatchSpecs) from the FrameCache
    versus seeking + decoding those frames from the videos (``read_frames(..., indices=...)``) and building
    the same tensors. The cache exists to make (a) at least 20x faster.
(b) when ``foldlab.models.tcn`` is there: seconds per training step (Lightning ``Trainer.fit``) fed by the
    real loader versus by the same batches already in memory; the loader should cost under 10%.

    .venv/bin/python benchmarks/bench_loader.py    # synth "quick" dataset at data/bench-synth-quick
    .venv/bin/python benchmarks/bench_loader.py --source-size 256    # the same demos filmed at 256 px
    .venv/bin/python benchmarks/bench_loader.py --root DATA --size 64 --batches 40 --steps 30 --json out.json
    .venv/bin/python benchmarks/bench_loader.py --root data/synth-default --steps 0 --baseline e74fbf9
        # + that revision's augmentation (foldlab/data/augment.py), timed in the same rounds

Augmentation is the quickstart's (``configs/quickstart.yaml``'s ``data.augment``: colour jitter, hue,
per-camera gains, sensor noise), one draw per camera sequence as training makes it.

The dataset comes from ``foldlab.data.synth.generate(preset="quick")`` when available, else from a small
writer here (moving shapes, mp4). The cache is built in a fresh temporary folder (its build time is printed).
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
import torch
import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from foldlab.data import FrameCache, load_dataset, read_frames  # noqa: E402
from foldlab.data.augment import Augment  # noqa: E402
from foldlab.data.sampler import BatchSpec, MultiViewBatchSampler, TimeContrastiveDataset, make_loader  # noqa: E402


def own_dataset(root: Path, demos: int = 12, frames: int = 60, size: int = 128, fps: float = 10.0) -> Path:
    """Fallback: moving coloured discs on a textured table, 3 mp4 cameras per demo."""
    rng = np.random.default_rng(0)
    for k in range(demos):
        d = root / f"demo_{k:03d}"
        d.mkdir(parents=True)
        (d / "meta.json").write_text(json.dumps({"fps": fps}))
        table = rng.integers(60, 140, (size, size, 3), np.uint8)
        for v in range(3):
            w = cv2.VideoWriter(str(d / f"cam{v}.mp4"), cv2.VideoWriter_fourcc(*"mp4v"), fps, (size, size))
            for t in range(frames):
                img = table.copy()
                c = (int(size * (0.2 + 0.6 * t / frames)), int(size * (0.3 + 0.1 * v)))
                cv2.circle(img, c, size // 6, (40 * v, 200, 255 - 3 * t), -1)
                w.write(img)
            w.release()
    return root


def dataset(root: Path, source_size: int | None) -> Path:
    if root.exists():
        return root
    try:
        from foldlab.data.synth import generate
    except ImportError:
        print("foldlab.data.synth not available: writing a fallback dataset")
        return own_dataset(root, size=source_size or 128)
    return generate(root, preset="quick", seed=0, size=source_size)


def quickstart_augment(size: int, module=None) -> Augment:
    """The quickstart's augmentation (``data.augment`` of configs/quickstart.yaml), from ``module``'s Augment
    (default: this checkout's)."""
    options = yaml.safe_load((ROOT / "configs" / "quickstart.yaml").read_text())["data"].get("augment") or {}
    return (module.Augment if module else Augment)(size, **options)


def baseline_augment_module(rev: str, where: Path):
    """foldlab/data/augment.py as it was at git revision ``rev``, imported from a copy in ``where``."""
    source = subprocess.run(
        ["git", "-C", str(ROOT), "show", f"{rev}:foldlab/data/augment.py"], capture_output=True, text=True,
        check=True,
    ).stdout
    path = where / f"augment_{rev}.py"
    path.write_text(source)
    spec = importlib.util.spec_from_file_location(f"augment_{rev}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def video_batch(index, spec: BatchSpec, size: int) -> dict[str, torch.Tensor]:
    """The batch of ``spec`` built by seeking and decoding each camera's video (no cache)."""
    cams = index.cameras
    n_d, n_s = spec.frames.shape
    pixels = np.empty((n_d, n_s, len(cams), size, size, 3), np.uint8)
    for d, demo_id in enumerate(spec.demos):
        demo = index.demos[demo_id]
        for v, c in enumerate(cams):
            pixels[d, :, v] = read_frames(demo.cameras[c], size, indices=spec.frames[d])
    images = torch.from_numpy(pixels).reshape(-1, size, size, 3).permute(0, 3, 1, 2).float().div_(255.0)
    return {"images": images.contiguous()}


def bench_frames(index, cache: FrameCache, args) -> dict:
    ids = index.splits["train"]
    sampler = MultiViewBatchSampler(
        {d: index.demos[d].num_frames for d in ids},
        len(index.cameras),
        args.demos,
        args.steps_per_demo,
        args.batches,
        seed=1,
    )
    specs = list(sampler)
    B = sampler.batch_size
    plain = TimeContrastiveDataset(index, cache)
    augmented = TimeContrastiveDataset(index, cache, quickstart_augment(args.size))
    plain[specs[0]]  # map the arrays once
    out = {"batch_size": B, "batches": len(specs)}
    fns = {
        "cache": plain.__getitem__,
        "cache+augment": augmented.__getitem__,
        "video seek+decode": lambda s: video_batch(index, s, args.size),
    }
    if args.baseline_module is not None:
        old = TimeContrastiveDataset(index, cache, quickstart_augment(args.size, args.baseline_module))
        fns[f"cache+augment at {args.baseline}"] = old.__getitem__
    # In turns, round after round (a slow spell of a shared machine hits every row alike); the median round.
    times: dict[str, list[float]] = {name: [] for name in fns}
    for _ in range(args.rounds):
        for name, fn in fns.items():
            n = len(specs) if name != "video seek+decode" else max(3, len(specs) // 4)
            t0 = time.perf_counter()
            for s in specs[:n]:
                fn(s)
            times[name].append((time.perf_counter() - t0) / n)
    for name, per_batch in times.items():
        dt = statistics.median(per_batch)
        out[name] = {"frames_per_s": B / dt, "ms_per_batch": 1e3 * dt}
    out["speedup_cache_vs_video"] = out["cache"]["frames_per_s"] / out["video seek+decode"]["frames_per_s"]
    return out


def bench_steps(index, cache: FrameCache, args) -> dict | None:
    try:
        from foldlab.models.tcn import TCNModule
    except ImportError as e:
        print(f"(b) skipped: foldlab.models.tcn not importable ({e})")
        return None
    import lightning as L

    ids = index.splits["train"]

    def loader(augment: bool, seed: int = 0):
        sampler = MultiViewBatchSampler(
            {d: index.demos[d].num_frames for d in ids},
            len(index.cameras),
            args.demos,
            args.steps_per_demo,
            args.steps,
            seed=seed,
        )
        ds = TimeContrastiveDataset(index, cache, quickstart_augment(args.size) if augment else None)
        return make_loader(ds, sampler, num_workers=args.workers)

    class Clock(L.Callback):
        """Per step: the wait for the batch (previous step's end -> this step's start) and the step itself."""

        def __init__(self) -> None:
            self.wait: list[float] = []
            self.compute: list[float] = []
            self.last = None

        def on_train_epoch_start(self, trainer, module):
            self.last = time.perf_counter()

        def on_train_batch_start(self, trainer, module, batch, batch_idx):
            self.t0 = time.perf_counter()
            self.wait.append(self.t0 - self.last)

        def on_train_batch_end(self, trainer, module, outputs, batch, batch_idx):
            self.last = time.perf_counter()
            self.compute.append(self.last - self.t0)

    def fit(train_loader) -> dict:
        torch.manual_seed(0)
        model = TCNModule(backbone=args.backbone, image_size=args.size)
        clock = Clock()
        trainer = L.Trainer(
            max_epochs=1,
            accelerator=args.accelerator,
            devices=1,
            logger=False,
            enable_checkpointing=False,
            enable_progress_bar=False,
            enable_model_summary=False,
            limit_val_batches=0,
            callbacks=[clock],
        )
        trainer.fit(model, train_dataloaders=train_loader)
        # Medians over steps after the first (allocator and first-call costs), robust to a shared machine.
        wait, compute = np.median(clock.wait[1:]), np.median(clock.compute[1:])
        return {
            "s_per_step": float(wait + compute),
            "s_wait_for_batch": float(wait),
            "s_compute": float(compute),
        }

    out = {
        "steps": args.steps,
        "backbone": args.backbone,
        "accelerator": args.accelerator,
        "workers": args.workers,
    }
    for augment in (False, True):
        in_memory = [b for b in loader(augment)]  # the very same batches, built beforehand
        mem = fit(torch.utils.data.DataLoader(in_memory, batch_size=None))
        real = fit(loader(augment))
        key = "augment" if augment else "no_augment"
        # The wait for a batch is measured inside the same run as the step it delays, so it is robust to a
        # busy machine; the ratio of two runs' step times is not (it is printed too).
        out[key] = {
            "loader": real,
            "in_memory": mem,
            "overhead": (real["s_wait_for_batch"] - mem["s_wait_for_batch"]) / real["s_compute"],
            "step_time_ratio": real["s_per_step"] / mem["s_per_step"],
        }
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument(
        "--root",
        type=Path,
        default=None,
        help="dataset (default: data/bench-synth-quick[-SOURCE_SIZE], generated when missing)",
    )
    p.add_argument(
        "--source-size",
        type=int,
        default=None,
        help="frame side of the generated videos (default: the quick preset's 64; cameras are bigger)",
    )
    p.add_argument("--size", type=int, default=64, help="training resolution (the cache's)")
    p.add_argument("--demos", type=int, default=4)
    p.add_argument("--steps-per-demo", type=int, default=8)
    p.add_argument("--batches", type=int, default=40, help="batches for (a)")
    p.add_argument("--steps", type=int, default=10, help="training steps for (b); 0 skips (b)")
    p.add_argument("--backbone", default="small_cnn")
    p.add_argument("--accelerator", default="cpu")
    p.add_argument("--workers", type=int, default=0)
    p.add_argument(
        "--threads", type=int, default=None, help="torch.set_num_threads (1 steadies a busy machine)"
    )
    p.add_argument("--rounds", type=int, default=3, help="rounds of (a); each times every row in turn")
    p.add_argument(
        "--baseline", default=None, metavar="REV",
        help="also time the augmentation of this git revision (foldlab/data/augment.py) in (a)",
    )
    p.add_argument("--json", type=Path, default=None)
    args = p.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)

    default = "bench-synth-quick" + (f"-{args.source_size}" if args.source_size else "")
    root = dataset(args.root or ROOT / "data" / default, args.source_size)
    index = load_dataset(root, fps=10)
    frames = sum(d.num_frames for d in index.demos.values()) * len(index.cameras)
    side = read_frames(next(iter(index.demos.values())).cameras[index.cameras[0]], indices=[0]).shape[1]
    print(f"dataset {root}: {len(index)} demos x {len(index.cameras)} cameras, {frames} frames of {side} px")
    with tempfile.TemporaryDirectory() as tmp:
        args.baseline_module = baseline_augment_module(args.baseline, Path(tmp)) if args.baseline else None
        cache = FrameCache(index, args.size, cache_dir=tmp)
        t0 = time.perf_counter()
        cache.prepare(progress=False)
        build = time.perf_counter() - t0
        print(f"cache build at {args.size}px: {build:.2f} s ({frames / build:.0f} frames/s)")
        load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
        machine = (
            f"{platform.machine()}, {os.cpu_count()} CPUs, load average {load:.1f}, "
            f"torch threads {torch.get_num_threads()}"
        )
        print(machine)
        result = {"machine": machine, "cache_build_s": build, "frames": bench_frames(index, cache, args)}
        fr = result["frames"]
        print(f"(a) B={fr['batch_size']}:")
        for k in (k for k in fr if isinstance(fr[k], dict)):
            print(
                f"    {k:26s} {fr[k]['frames_per_s']:10.0f} frames/s  {fr[k]['ms_per_batch']:8.2f} ms/batch"
            )
        print(f"    cache vs video: {fr['speedup_cache_vs_video']:.1f}x")
        if args.steps > 0:
            steps = bench_steps(index, cache, args)
            if steps:
                result["steps"] = steps
                print(
                    f"(b) {steps['backbone']} on {steps['accelerator']}, {args.steps} steps, "
                    f"workers={args.workers} "
                    "(medians over steps):"
                )
                for key in ("no_augment", "augment"):
                    s, real, mem = steps[key], steps[key]["loader"], steps[key]["in_memory"]
                    print(
                        f"    {key:10s} loader {1e3 * real['s_per_step']:8.1f} ms/step "
                        f"(waiting for the batch {1e3 * real['s_wait_for_batch']:.1f}), in memory "
                        f"{1e3 * mem['s_per_step']:8.1f} ms/step; "
                        f"loader overhead {100 * s['overhead']:+.1f}% "
                        f"of the step (ratio of the runs' step times {s['step_time_ratio']:.2f})"
                    )
    if args.json:
        args.json.write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()

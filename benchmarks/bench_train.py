"""Training throughput of the TCN: frames/s through backbone + head + miner + backward + Adam step.

Also reports the miner's share of a step's time (target: under 5% at batch 64 time steps x 3 cameras).

    python benchmarks/bench_train.py         # CPU, short: small backbones at 64 px, big at 224 px
    python benchmarks/bench_train.py --backbones densenet121 --device cuda --amp --channels-last \\
        --big-batch 96 --steps 20                         # GPU, mixed precision (bf16), channels-last

Batches are synthetic (random images in [0, 1]) with the data layer's structure: ``demos x time steps x
cameras`` frames, so the miner sees the real positive/negative pattern. Timing: ``--warmup`` untimed steps,
then the median of ``--steps`` timed steps (CUDA synchronised).
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import time
from pathlib import Path

import torch
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from foldlab.models.tcn import TCNModule, triplet_margin_loss  # noqa: E402

SMALL = ("small_cnn", "mobilenetv3_small")
ALL = ("small_cnn", "mobilenetv3_small", "resnet18", "resnet50", "vgg16", "densenet121")


def hardware(device: torch.device) -> str:
    if device.type == "cuda":
        return f"{torch.cuda.get_device_name(device)} (torch {torch.__version__}, CUDA {torch.version.cuda})"
    cpu = platform.processor() or "cpu"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{cpu}, {torch.get_num_threads()} torch threads (torch {torch.__version__})"


def make_batch(frames: int, cameras: int, size: int, device: torch.device, fps: float = 10.0) -> dict:
    """``frames`` images as (demos x steps x cameras): 2 demos when possible, times in seconds."""
    steps_total = max(1, frames // cameras)
    demos = 2 if steps_total >= 4 else 1
    per_demo = steps_total // demos
    demo = torch.arange(demos).repeat_interleave(per_demo * cameras)
    frame = (torch.arange(per_demo) * 7 % 200).repeat_interleave(cameras).repeat(demos)
    b = demo.numel()
    return {
        "images": torch.rand(b, 3, size, size, device=device),
        "demo": demo.to(device),
        "time": (frame.float() / fps).to(device),
        "camera": torch.arange(cameras).repeat(per_demo * demos).to(device),
    }


def sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def bench(name: str, size: int, frames: int, args: argparse.Namespace, device: torch.device) -> dict:
    module = TCNModule(
        backbone={"name": name, "freeze": args.freeze},
        image_size=size,
        miner=args.miner,
        channels_last=args.channels_last,
        eps_seconds=args.eps,
    ).to(device)
    module.train()
    model, miner = module.model, module.miner
    opt = torch.optim.Adam([p for p in model.parameters() if p.requires_grad], lr=1e-3)
    batch = make_batch(frames, args.cameras, size, device)
    amp_dtype = torch.bfloat16 if args.amp_dtype == "bf16" else torch.float16
    scaler = torch.amp.GradScaler(
        "cuda", enabled=args.amp and device.type == "cuda" and args.amp_dtype == "fp16"
    )
    step_times, mine_times = [], []
    for i in range(args.warmup + args.steps):
        sync(device)
        t0 = time.perf_counter()
        with torch.autocast(device.type, dtype=amp_dtype, enabled=args.amp):
            emb = model(batch["images"])
        sync(device)
        t1 = time.perf_counter()
        triplets = miner.mine(emb.detach(), batch["demo"], batch["time"], eps=args.eps, margin=0.2)
        sync(device)
        t2 = time.perf_counter()
        loss = triplet_margin_loss(emb, triplets, 0.2)
        opt.zero_grad(set_to_none=True)
        scaler.scale(loss).backward()
        scaler.step(opt)
        scaler.update()
        sync(device)
        t3 = time.perf_counter()
        if i >= args.warmup:
            step_times.append(t3 - t0 - (t2 - t1))  # a step = forward + mine + backward + optimiser ...
            mine_times.append(t2 - t1)  # ... timed separately below, then added back
    step = statistics.median(step_times) + statistics.median(mine_times)
    mine = statistics.median(mine_times)
    b = batch["images"].shape[0]
    return {
        "backbone": name,
        "size": size,
        "frames": b,
        "cameras": args.cameras,
        "step_ms": 1e3 * step,
        "frames_per_s": b / step,
        "miner_ms": 1e3 * mine,
        "miner_pct": 100 * mine / step,
        "triplets": len(triplets),
        "device": str(device),
        "amp": bool(args.amp),
        "channels_last": bool(args.channels_last),
        "freeze": bool(args.freeze),
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--backbones", default=",".join(ALL), help=f"comma-separated (default: {','.join(ALL)})")
    p.add_argument("--small-size", type=int, default=64, help="resolution for small_cnn / mobilenetv3_small")
    p.add_argument("--big-size", type=int, default=224, help="resolution for the paper's backbones (Table 1)")
    p.add_argument("--small-batch", type=int, default=48, help="frames per step, small backbones")
    p.add_argument(
        "--big-batch", type=int, default=6, help="frames per step, big backbones (CPU: keep small)"
    )
    p.add_argument("--cameras", type=int, default=3)
    p.add_argument("--steps", type=int, default=3, help="timed steps (median reported)")
    p.add_argument("--warmup", type=int, default=1)
    p.add_argument(
        "--miner",
        default="semi_hard",
        type=yaml.safe_load,
        help="a MINERS name or a YAML spec: '{name: semi_hard, positives: all}' (the quickstart's)",
    )
    p.add_argument("--eps", type=float, default=3.0, help="seconds")
    p.add_argument("--freeze", action="store_true", help="freeze the backbone (default: fine-tune it)")
    p.add_argument("--device", default="cpu")
    p.add_argument("--amp", action="store_true", help="mixed precision (autocast)")
    p.add_argument("--amp-dtype", choices=("bf16", "fp16"), default="bf16")
    p.add_argument("--channels-last", action="store_true")
    p.add_argument("--threads", type=int, default=None, help="torch CPU threads (default: torch's)")
    p.add_argument(
        "--miner-check",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="also time the miner's share at 64 time steps x --cameras with small_cnn at --small-size",
    )
    p.add_argument("--json", type=Path, default=None, help="write the results here")
    args = p.parse_args(argv)
    if args.threads:
        torch.set_num_threads(args.threads)
    device = torch.device(args.device)
    torch.manual_seed(0)
    print(f"# bench_train on {hardware(device)}")
    rows = []
    for name in [n.strip() for n in args.backbones.split(",") if n.strip()]:
        small = name in SMALL
        size = args.small_size if small else args.big_size
        frames = args.small_batch if small else args.big_batch
        rows.append(bench(name, size, frames, args, device))
        r = rows[-1]
        print(
            f"{name:>18} {size:>4}px  B={r['frames']:>3}  step {r['step_ms']:9.1f} ms  "
            f"{r['frames_per_s']:8.1f} frames/s  miner {r['miner_ms']:6.2f} ms ({r['miner_pct']:.2f}%)",
            flush=True,
        )
    check = None
    if args.miner_check:
        check = bench("small_cnn", args.small_size, 64 * args.cameras, args, device)
        print(
            f"miner share at 64 steps x {args.cameras} cameras (B={check['frames']}, small_cnn "
            f"{args.small_size}px): {check['miner_ms']:.2f} ms of {check['step_ms']:.1f} ms = "
            f"{check['miner_pct']:.2f}% (target < 5%)"
        )
    print("\n| backbone | px | frames/step | step ms | frames/s | miner ms | miner % |")
    print("|---|---|---|---|---|---|---|")
    for r in rows + ([check] if check else []):
        print(
            f"| {r['backbone']} | {r['size']} | {r['frames']} | {r['step_ms']:.1f} | {r['frames_per_s']:.1f} "
            f"| {r['miner_ms']:.2f} | {r['miner_pct']:.2f} |"
        )
    if args.json:
        args.json.write_text(
            json.dumps({"hardware": hardware(device), "rows": rows, "miner_check": check}, indent=2)
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Where a training step's time goes, part by part: the backbone, the main head, the guide head (as it is,
on 2 x 2-pooled features, on a third of the images) and each head's mining, on the quickstart's batch.

Each part is its forward and backward alone (the heads on detached backbone features, as a detached guide
reads them), timed as the median of ``--repeats`` runs. The whole step, with Lightning and Adam, is
``bench_recipes.py``'s; this says which part a cheaper recipe would have to cut.

    python benchmarks/bench_guide_parts.py --threads 2
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

import torch
import torch.nn.functional as F

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_recipes import batch, quickstart_model  # noqa: E402
from bench_train import hardware  # noqa: E402

from foldlab.models.tcn import TCNModule  # noqa: E402


def median_ms(fn: Callable[[], object], repeats: int) -> float:
    fn()  # warm-up: the first call allocates
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1e3 * statistics.median(times)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--threads", type=int, default=None, help="torch CPU threads (default: torch's)")
    parser.add_argument("--repeats", type=int, default=15, help="timed runs per part")
    args = parser.parse_args(argv)
    if args.threads:
        torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    module = TCNModule(**quickstart_model(), guide_negative_seconds=2.0, guide_detached=True).train()
    net, b = module.model, batch(4, 8, 3, 64)
    images, demo, times = b["images"], b["demo"], b["time"]
    features = net.backbone(images).detach()
    guide = net.guide(features).detach()
    parts = {
        "backbone": lambda: net.backbone(images).sum().backward(),
        "main head": lambda: net.head(features).sum().backward(),
        "guide head": lambda: net.guide(features).sum().backward(),
        "guide head, 2 x 2-pooled features": lambda: net.guide(F.avg_pool2d(features, 2)).sum().backward(),
        "guide head, a third of the images": lambda: net.guide(features[::3]).sum().backward(),
        "mining, main head": lambda: module.miner.mine(guide, demo, times, eps=0.5, margin=0.4),
        "mining, guide head (beyond 2 s)": lambda: module.miner.mine(
            guide, demo, times, eps=0.5, margin=0.4, min_negative=2.0),
    }
    print(f"# bench_guide_parts on {hardware(torch.device('cpu'))}; batch {len(images)} images, "
          f"features {tuple(features.shape[1:])}")
    print("\n| part | forward + backward ms (median) |\n|---|---|")
    for name, fn in parts.items():
        print(f"| {name} | {median_ms(fn, args.repeats):.1f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

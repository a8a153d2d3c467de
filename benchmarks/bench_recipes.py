"""Training step time of model recipes against the quickstart's own, side by side in one run.

Each recipe is the quickstart's ``model`` section with some options changed (a guide head, a lighter
guide, ...). A step is a real Lightning training step (``TCNModule.training_step``: mining and every head's
loss; backward; Adam), timed from batch start to batch end, on a batch shaped as the quickstart's (4 demos x
8 time steps x 3 cameras at 64 px). The recipes are timed in turns, a few steps each, round after round, so
that a slow spell of a shared machine hits them all alike; each row gives the median step and its ratio to
the first recipe's.

    python benchmarks/bench_recipes.py --threads 2
    python benchmarks/bench_recipes.py --recipe light='{guide_negative_seconds: 2, guide_detached: true,
        guide_conv_channels: [16, 16, 16, 16], guide_fc_dim: 256}'
"""

from __future__ import annotations

import argparse
import logging
import statistics
import sys
import time
from pathlib import Path

import lightning as L
import torch
import yaml
from lightning.pytorch.callbacks import Callback

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench_train import hardware  # noqa: E402

from foldlab.models.tcn import TCNModule  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
GUIDE = {"guide_negative_seconds": 2.0}
DEFAULT_RECIPES = {
    "quickstart": {},
    "guide head, shared": GUIDE,
    "guide head, detached": {**GUIDE, "guide_detached": True},
    "light guide (16 ch, fc 256), detached": {
        **GUIDE, "guide_detached": True, "guide_conv_channels": [16, 16, 16, 16], "guide_fc_dim": 256,
    },
    "guide on 2x2-pooled features, detached": {**GUIDE, "guide_detached": True, "guide_pool": 2},
}


def quickstart_model() -> dict:
    return dict(yaml.safe_load((ROOT / "configs" / "quickstart.yaml").read_text())["model"])


def batch(demos: int, steps: int, cameras: int, size: int, fps: float = 10.0) -> dict:
    """A batch as the data layer makes it: ``demos x steps x cameras`` frames, times in seconds."""
    g = torch.Generator().manual_seed(0)
    frames = torch.stack([torch.randperm(300, generator=g)[:steps] for _ in range(demos)])
    return {
        "images": torch.rand(demos * steps * cameras, 3, size, size, generator=g),
        "demo": torch.arange(demos).repeat_interleave(steps * cameras),
        "time": (frames.repeat_interleave(cameras, dim=1).flatten().float() / fps),
        "camera": torch.arange(cameras).repeat(demos * steps),
    }


class StepTimer(Callback):
    """Wall time of every training batch, start to end (forward, mining, losses, backward, optimiser)."""

    def __init__(self) -> None:
        self.times: list[float] = []

    def on_train_batch_start(self, trainer, module, batch, batch_idx) -> None:
        self._t0 = time.perf_counter()

    def on_train_batch_end(self, trainer, module, outputs, batch, batch_idx) -> None:
        self.times.append(time.perf_counter() - self._t0)


def parse_recipe(text: str) -> tuple[str, dict]:
    name, sep, spec = text.partition("=")
    options = yaml.safe_load(spec) if sep else None
    if not sep or not isinstance(options, dict):
        raise SystemExit(f"--recipe: expected NAME='{{option: value}}' (TCNModule options); got {text!r}")
    return name.strip(), options


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--recipe", action="append", default=[], metavar="NAME=YAML",
                   help="a recipe: TCNModule options over the quickstart's model (repeatable; default: the "
                        "quickstart, and a shared, a detached and a light detached guide head)")
    p.add_argument("--rounds", type=int, default=5, help="timed rounds; each runs every recipe in turn")
    p.add_argument("--steps", type=int, default=4, help="timed steps per recipe and round")
    p.add_argument("--warmup", type=int, default=1, help="untimed steps at the start of each fit")
    p.add_argument("--threads", type=int, default=None, help="torch CPU threads (default: torch's)")
    args = p.parse_args(argv)
    if args.threads:
        torch.set_num_threads(args.threads)
    logging.getLogger("lightning.pytorch").setLevel(logging.ERROR)  # one fit per recipe and round: no banners
    recipes = dict(parse_recipe(r) for r in args.recipe) if args.recipe else DEFAULT_RECIPES
    base = quickstart_model()
    torch.manual_seed(0)
    data = batch(4, 8, 3, int(base.get("image_size", 64)))
    loader = torch.utils.data.DataLoader([data] * (args.warmup + args.steps), batch_size=None)
    runs = {}
    for name, options in recipes.items():
        runs[name] = (TCNModule(**{**base, **options}), StepTimer())
    for r in range(args.rounds + 1):  # round 0 warms up (compilation, allocator), untimed
        for module, timer in runs.values():
            trainer = L.Trainer(
                accelerator="cpu", devices=1, max_steps=args.warmup + args.steps, logger=False,
                enable_checkpointing=False, enable_progress_bar=False, enable_model_summary=False,
                callbacks=[timer],
            )
            start = len(timer.times)
            trainer.fit(module, loader)
            if r == 0:
                del timer.times[start:]
            else:
                del timer.times[start:start + args.warmup]
    print(f"# bench_recipes on {hardware(torch.device('cpu'))}; batch {len(data['images'])} images")
    print("\n| recipe | step ms (median) | steps/s | x the first |")
    print("|---|---|---|---|")
    first = None
    for name, (_, timer) in runs.items():
        times = timer.times
        ms = 1e3 * statistics.median(times)
        first = first or ms
        print(f"| {name} | {ms:.0f} | {1e3 / ms:.2f} | {ms / first:.2f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Is the data the ceiling of ``frac_pos_closer``? How far apart, pixel for pixel, are a batch's nearest
negatives?

An anchor can be told from its nearest negative (same demo, more than eps away) only if the two frames differ
by
more than the camera noise. This measures, on the validation batches training uses (same sampler, same size):

* the noise floor: mean squared difference between consecutive frames of a pause (phase ``idle``), same
  camera;
* per phase, the difference between frames ``eps + 1 frame`` apart, same camera (the nearest a negative can
  be);
* the share of val anchors whose nearest same-camera negative is within 2x / 3x the noise floor.

    python benchmarks/data_ceiling.py --root data/synth-default
"""

from __future__ import annotations

import argparse
import math

import numpy as np
import torch

from foldlab.data.datamodule import FoldDataModule
from foldlab.miners.base import pair_masks


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument(
        "--root", default="data/synth-default", help="a foldlab synth dataset (needs the phase column)"
    )
    p.add_argument("--image-size", type=int, default=64)
    p.add_argument("--eps", type=float, default=0.5, help="seconds (the quickstart's)")
    p.add_argument("--val-batches", type=int, default=10)
    args = p.parse_args(argv)

    dm = FoldDataModule(
        root=args.root,
        image_size=args.image_size,
        demos_per_batch=4,
        steps_per_demo=8,
        val_batches=args.val_batches,
        synthesize=None,
    )
    dm.setup("fit")
    nearest = []
    for b in dm.val_dataloader():
        x = b["images"].reshape(len(b["images"]), -1).double()
        d = torch.cdist(x, x).pow(2) / x.shape[1]  # mean squared difference per pixel and channel
        _, neg = pair_masks(b["demo"], b["time"], args.eps)
        same_cam = b["camera"][:, None] == b["camera"][None, :]
        nearest.append(torch.where(neg & same_cam, d, math.inf).amin(1))
    nearest = torch.cat(nearest).numpy()

    noise, by_phase = [], {}
    for demo_id in dm.index.splits["val"]:
        demo = dm.index.demos[demo_id]
        if demo.phase is None:
            raise SystemExit(
                f"{demo.path}: no phase column in progress.csv (a foldlab synth dataset has one)"
            )
        fps, phase = demo.fps, demo.phase
        gap = math.floor(args.eps * fps) + 1  # frames: the nearest a negative can be
        frames = dm.cache.frames(demo_id).astype(np.float64) / 255.0  # (V, T, S, S, 3)
        for t in range(len(phase)):
            if t >= 1 and phase[t] == phase[t - 1] == "idle":
                noise.append(((frames[:, t] - frames[:, t - 1]) ** 2).mean())
            if t + gap < len(phase):
                by_phase.setdefault(phase[t], []).append(
                    ((frames[:, t] - frames[:, t + gap]) ** 2).mean(axis=(1, 2, 3)).min()
                )
    floor = float(np.median(noise))
    print(f"noise floor (consecutive frames of a pause, same camera): {floor:.5f}")
    print(f"frames {gap} apart ({gap / fps:.1f} s), same camera, median mean squared difference by phase:")
    for name, values in by_phase.items():
        print(f"  {name:13s} {np.median(values):.5f} ({np.median(values) / floor:.0f}x the floor)")
    print(
        f"val anchors whose nearest same-camera negative is within 2x / 3x the floor: "
        f"{np.mean(nearest < 2 * floor):.3f} / {np.mean(nearest < 3 * floor):.3f} of {len(nearest)}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""What a camera at another frame rate than the experts' costs: a checkpoint's test demos scored as recorded
and as if filmed at other rates, against the experts as they are ("Training", sixteenth round).

    python benchmarks/frame_rate_probe.py CKPT --data DIR --scenarios nominal speed other_shirt distractors

A demo "at F times its rate" repeats each frame's embedding F times (F >= 2: a faster camera of the same
scene, without its in-between frames; ``--mode interpolate``: with F - 1 frames interpolated between each
two, as a faster camera sees the motion in between), or keeps every 1/F-th frame (F < 1); its true progress
alike. Through
the public API (``foldlab.load``, ``Metric.embed``, the session's estimator). Prints the mean absolute error
per rate.
"""

from __future__ import annotations

import argparse

import numpy as np

import foldlab
from foldlab.data import load_dataset


def faster(x: np.ndarray, f: int, axis: int = 1) -> np.ndarray:
    """``x`` at ``f`` times the rate along ``axis``: ``f - 1`` linearly interpolated frames after each but the
    last (a faster camera sees the motion in between)."""
    x = np.moveaxis(np.asarray(x, np.float64), axis, 0)
    if f > 1:
        t = np.arange((x.shape[0] - 1) * f + 1) / f
        lo = np.minimum(np.floor(t).astype(np.int64), x.shape[0] - 2)
        w = (t - lo).reshape(-1, *([1] * (x.ndim - 1)))
        x = (1 - w) * x[lo] + w * x[lo + 1]
    return np.moveaxis(x, 0, axis)


def at_rate(
    emb: np.ndarray, truth: np.ndarray, f: float, mode: str = "repeat"
) -> tuple[np.ndarray, np.ndarray]:
    """(V, T, d) embeddings and (T,) progress as if filmed at ``f`` times the rate."""
    if f >= 2 and mode == "interpolate":
        return faster(emb, int(f)), faster(truth, int(f), axis=0)
    idx = np.repeat(np.arange(emb.shape[1]), int(f)) if f >= 1 else np.arange(0, emb.shape[1], round(1 / f))
    return emb[:, idx], truth[idx]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("ckpt")
    p.add_argument("--data", required=True)
    p.add_argument("--scenarios", nargs="+", default=["nominal", "speed", "other_shirt", "distractors"])
    p.add_argument("--rates", nargs="+", type=float, default=[1, 2, 3, 0.5])
    p.add_argument("--mode", choices=["repeat", "interpolate"], default="repeat",
                   help="how the frames of a faster camera are made (F >= 2)")
    args = p.parse_args(argv)
    metric = foldlab.load(args.ckpt, data=args.data)
    demos = [d for d in load_dataset(args.data).split("test")
             if (d.meta or {}).get("scenario") in args.scenarios and d.progress is not None]
    errors: dict[float, list[float]] = {f: [] for f in args.rates}
    for demo in demos:
        emb, truth = metric.embed(demo), np.asarray(demo.progress, np.float64)
        for f in args.rates:
            e, t = at_rate(emb, truth, f, args.mode)
            errors[f].append(float(np.abs(metric.session.estimator.score_details(e).progress - t).mean()))
    print(f"{len(demos)} test demos of {', '.join(args.scenarios)}; experts at their own rate")
    for f, errs in errors.items():
        print(f"  at {f:g}x the frame rate: mae {np.mean(errs):.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

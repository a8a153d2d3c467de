"""What a camera at another frame rate than the experts' costs: a checkpoint's test demos scored as recorded
and as if filmed at other rates, against the experts as they are ("Training", sixteenth round).

    python benchmarks/frame_rate_probe.py CKPT --data DIR --scenarios nominal speed other_shirt distractors

A demo "at F times its rate" repeats each frame's embedding F times (F >= 2: a faster camera of the same
scene, without its in-between frames), or keeps every 1/F-th frame (F < 1); its true progress alike. Through
the public API (``foldlab.load``, ``Metric.embed``, the session's estimator). Prints the mean absolute error
per rate.
"""

from __future__ import annotations

import argparse

import numpy as np

import foldlab
from foldlab.data import load_dataset


def at_rate(emb: np.ndarray, truth: np.ndarray, f: float) -> tuple[np.ndarray, np.ndarray]:
    """(V, T, d) embeddings and (T,) progress as if filmed at ``f`` times the rate."""
    idx = np.repeat(np.arange(emb.shape[1]), int(f)) if f >= 1 else np.arange(0, emb.shape[1], round(1 / f))
    return emb[:, idx], truth[idx]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("ckpt")
    p.add_argument("--data", required=True)
    p.add_argument("--scenarios", nargs="+", default=["nominal", "speed", "other_shirt", "distractors"])
    p.add_argument("--rates", nargs="+", type=float, default=[1, 2, 3, 0.5])
    args = p.parse_args(argv)
    metric = foldlab.load(args.ckpt, data=args.data)
    demos = [d for d in load_dataset(args.data).split("test")
             if (d.meta or {}).get("scenario") in args.scenarios and d.progress is not None]
    errors: dict[float, list[float]] = {f: [] for f in args.rates}
    for demo in demos:
        emb, truth = metric.embed(demo), np.asarray(demo.progress, np.float64)
        for f in args.rates:
            e, t = at_rate(emb, truth, f)
            errors[f].append(float(np.abs(metric.session.estimator.score_details(e).progress - t).mean()))
    print(f"{len(demos)} test demos of {', '.join(args.scenarios)}; experts at their own rate")
    for f, errs in errors.items():
        print(f"  at {f:g}x the frame rate: mae {np.mean(errs):.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

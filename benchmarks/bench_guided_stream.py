"""Streaming ``guided_dtw``: its own online aligner against re-aligning the prefix, side by side.

``GuidedDTWOnline`` keeps both passes' rows and redoes only those whose guide match moved; the generic
``PrefixOnlineAligner`` re-aligns all the frames seen so far: the same answers (tests/test_aligners.py).
This times a frame of each at several points of one stream: E experts of M frames, [main | guide] halves
of d each, unit-norm random walks (each frame a small step from the last, as a video's embeddings move).

    python benchmarks/bench_guided_stream.py                  # 15 experts (5 x 3 cameras) of 300, 1500 frames
    python benchmarks/bench_guided_stream.py --frames 3000 --experts 5
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench_train import hardware  # noqa: E402

from foldlab.aligners.guided_dtw import STREAM_WINDOW, GuidedDTW  # noqa: E402


def walk(rng: np.random.Generator, n: int, d: int, step: float = 0.15) -> np.ndarray:
    """(n, 2 d) float32: two unit-norm random walks side by side, the [main | guide] halves."""
    halves = []
    for _ in range(2):
        x = np.cumsum(rng.normal(scale=step, size=(n, d)), 0) + rng.normal(size=d)
        halves.append(x / np.linalg.norm(x, axis=1, keepdims=True))
    return np.concatenate(halves, 1).astype(np.float32)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--experts", type=int, default=15)
    p.add_argument("--expert-frames", type=int, default=300)
    p.add_argument("--frames", type=int, default=1500, help="stream length")
    p.add_argument("--dim", type=int, default=32, help="each half's size")
    p.add_argument("--at", default="100,500,1000,1500", help="frames at which to time a window of frames")
    p.add_argument("--window", type=int, default=20, help="frames timed (median) at each point")
    p.add_argument("--stream-window", type=int, default=STREAM_WINDOW,
                   help="frames of rows the stream keeps (guided_dtw's stream_window; default %(default)s)")
    args = p.parse_args(argv)
    rng = np.random.default_rng(0)
    experts = [walk(rng, args.expert_frames, args.dim) for _ in range(args.experts)]
    query = walk(rng, args.frames, args.dim)
    steps = dict(max_step=6, free_step=2, step_penalty=0.4, band=5, weight=0.2)
    aligner = GuidedDTW(**steps, stream_window=args.stream_window)
    points = [int(a) for a in args.at.split(",") if int(a) <= args.frames]
    own = aligner.online(experts)
    own.step(query[0])  # compile outside the timings
    own.reset()
    print(f"# bench_guided_stream on {hardware_cpu()}: {args.experts} experts x {args.expert_frames} "
          f"frames, halves of {args.dim}")
    times: dict[str, dict[int, list[float]]] = {"own": {}, "prefix": {}}
    every = []
    for t in range(points[-1]):
        t0 = time.perf_counter()
        own.step(query[t])
        every.append(time.perf_counter() - t0)
        at = next((a for a in points if a - args.window <= t < a), None)
        if at is not None:
            times["own"].setdefault(at, []).append(every[-1])
    for at in points:  # what PrefixOnlineAligner does at frame t: align the prefix to every expert
        for t in range(at - args.window, at):
            t0 = time.perf_counter()
            for e in experts:
                aligner.align(query[: t + 1], e)
            times["prefix"].setdefault(at, []).append(time.perf_counter() - t0)
    # means, not medians: a frame where the guide's path moves far back redoes many rows, and those count
    print("\n| frames | GuidedDTWOnline ms/frame | PrefixOnlineAligner ms/frame | ratio |")
    print("|---|---|---|---|")
    for a in points:
        o, q = (1e3 * statistics.fmean(times[n][a]) for n in ("own", "prefix"))
        print(f"| {a - args.window}-{a - 1} | {o:.2f} | {q:.1f} | {q / o:.0f}x |")
    ms = [1e3 * e for e in every]
    print(f"\nGuidedDTWOnline over the whole stream of {len(ms)} frames: {sum(ms) / 1e3:.1f} s, "
          f"{statistics.fmean(ms):.2f} ms/frame on average, median {statistics.median(ms):.2f}, "
          f"slowest {max(ms):.0f} ms")
    # the same stream keeping every frame: what the window saves, and whether any answer differs
    exact = GuidedDTW(**steps, stream_window=None).online(experts)
    own.reset()
    differ = 0
    for t in range(points[-1]):
        differ += own.step(query[t])[0].tolist() != exact.step(query[t])[0].tolist()
    print(f"held: {own.nbytes() / 1e6:.1f} MB with stream_window {args.stream_window} against "
          f"{exact.nbytes() / 1e6:.1f} MB keeping every frame; {own.cut_frames} cut frame(s), {differ} "
          f"frame(s) whose matched expert frames differ from the exact stream's")
    return 0


def hardware_cpu() -> str:
    import torch

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return hardware(torch.device("cpu"))


if __name__ == "__main__":
    raise SystemExit(main())

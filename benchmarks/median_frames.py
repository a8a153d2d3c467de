"""Still frames: does an embedding of the temporal median, where moving arms fade, watch the cloth instead?

A pixel's median over a short window keeps what stays put (the table, the cloth between manipulations) and
drops what passes through (arms that move), the classic background-model trick; it needs no labels and works
on any camera. This writes a copy of a dataset (DATA.md layout) in which every camera video is replaced by
its centred temporal median over ``--window`` frames (truncated at a video's ends); meta.json, progress.csv,
splits and experts are copied as they are. Train and score on the copy as on any dataset:

    python benchmarks/median_frames.py data/synth-default data/synth-default-med9 --window 9
    foldlab fit --config configs/quickstart.yaml --data.root data/synth-default-med9 --data.synthesize null

README "Training", tenth round, has the results (configs/sweep/median_seeds.yaml runs them over seeds).
"""

from __future__ import annotations

import argparse
import shutil
from pathlib import Path

import cv2
import numpy as np

from foldlab.data import load_dataset
from foldlab.data.frames import read_frames


def temporal_median(frames: np.ndarray, window: int) -> np.ndarray:
    """(T, H, W, 3) uint8: frame t is the median of frames t-h..t+h that exist, h = window // 2."""
    n, h = len(frames), window // 2
    out = np.empty_like(frames)
    if n > 2 * h:
        full = np.lib.stride_tricks.sliding_window_view(frames, 2 * h + 1, axis=0)  # (n - 2h, H, W, 3, w)
        out[h : n - h] = np.median(full, axis=-1)
    for t in [*range(min(h, n)), *range(max(h, n - h), n)]:
        out[t] = np.median(frames[max(0, t - h) : t + h + 1], axis=0)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("src", type=Path, help="a dataset whose cameras are mp4 videos (foldlab synth's)")
    ap.add_argument("dst", type=Path, help="output folder (must not exist)")
    ap.add_argument("--window", type=int, default=9, help="frames in the median window, odd (default 9)")
    args = ap.parse_args()
    if args.window < 1 or args.window % 2 == 0:
        raise SystemExit(f"--window {args.window}: must be an odd number of frames >= 1")
    src = args.src.resolve()
    ds = load_dataset(src)  # checks the layout, names what is wrong
    if args.dst.exists():
        raise SystemExit(f"{args.dst}: exists; give a new folder")
    # The index already knows each camera's file and the demo's rate; a frame-folder camera would be copied
    # unfiltered below, so it is refused up front.
    videos = [(demo, path) for demo in ds.demos.values() for path in demo.cameras.values()]
    frames_dirs = [str(path) for _, path in videos if Path(path).suffix.lower() != ".mp4"]
    if frames_dirs:
        raise SystemExit(f"{src}: only mp4 cameras are filtered; these are not: {', '.join(frames_dirs[:3])}")
    tmp = args.dst.with_name(args.dst.name + ".partial")
    shutil.rmtree(tmp, ignore_errors=True)
    shutil.copytree(src, tmp, ignore=shutil.ignore_patterns("*.mp4"))
    for i, (demo, video) in enumerate(videos):
        frames = read_frames(video)  # RGB
        h, w = frames.shape[1:3]
        writer = cv2.VideoWriter(str(tmp / Path(video).relative_to(src)), cv2.VideoWriter_fourcc(*"mp4v"),
                                 float(demo.fps), (w, h))
        for frame in temporal_median(frames, args.window):
            writer.write(cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
        writer.release()
        print(f"\r{i + 1}/{len(videos)} videos", end="", flush=True)
    tmp.rename(args.dst)  # the copy appears whole or not at all
    print(f"\nwrote {args.dst}: {len(ds.demos)} demos, temporal median over {args.window} frames")


if __name__ == "__main__":
    main()

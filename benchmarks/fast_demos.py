"""Demos faster than the experts: does the aligner's bounded step keep up?

``progress_dtw`` moves the matched expert frame at most ``max_step`` frames per demo frame, so a demo more
than ``max_step`` times faster than the experts cannot be followed. The test split's ``speed`` case speeds
single steps up; this plays whole demos faster. It writes a dataset (DATA.md layout) holding SRC's nominal
test demos, copies of each played 2x and 3x faster (every 2nd / 3rd frame of every camera, progress.csv
alike; scenarios ``nominal_x2``, ``nominal_x3``), and links to SRC's experts and val demos, left as they are:

    python benchmarks/fast_demos.py data/synth-default /tmp/fast
    foldlab evaluate --ckpt CKPT --data /tmp/fast --max-step 2 --probe-demos 0 --alarm-rate 0

and compare each scenario's mae across ``--max-step`` values (README "Training", eighth round).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import cv2

from foldlab.data import load_dataset
from foldlab.data.format import (
    format_id_list,
    format_meta,
    format_progress_csv,
    format_splits,
    read_json_object,
    read_progress,
)
from foldlab.data.frames import read_frames

SPEEDS = (2, 3)


def write_faster(src: Path, out: Path, k: int) -> int:
    """Every ``k``-th frame of each camera video and of progress.csv; returns the frame count."""
    out.mkdir()
    meta = read_json_object(src / "meta.json", "demo metadata") if (src / "meta.json").exists() else {}
    fps = float(meta.get("fps", 10))
    n = 0
    for video in sorted(src.glob("*.mp4")):
        frames = read_frames(video)  # RGB
        n = len(frames)
        h, w = frames.shape[1:3]
        writer = cv2.VideoWriter(str(out / video.name), cv2.VideoWriter_fourcc(*"mp4v"), fps, (w, h))
        for frame in frames[::k]:
            writer.write(cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
        writer.release()
    progress, phase = read_progress(src / "progress.csv", n)
    (out / "progress.csv").write_text(
        format_progress_csv(progress[::k], phase[::k] if phase is not None else None))
    meta.update(scenario=f"{meta.get('scenario', 'nominal')}_x{k}", num_frames=len(progress[::k]))
    (out / "meta.json").write_text(format_meta(meta))
    return len(progress[::k])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("src", type=Path, help="a dataset with nominal test demos as mp4 (foldlab synth's)")
    ap.add_argument("dst", type=Path, help="output folder (must not exist)")
    args = ap.parse_args()
    src = args.src.resolve()
    ds = load_dataset(src)  # checks the layout, names what is wrong
    splits = read_json_object(src / "splits.json", "splits")
    nominal = [d for d in splits["test"] if (src / d / "meta.json").exists()
               and read_json_object(src / d / "meta.json", "demo metadata").get("scenario") == "nominal"]
    if not nominal:
        raise SystemExit(f"{src}: no test demo with scenario 'nominal' in its meta.json")
    args.dst.mkdir(parents=True)
    for d in list(ds.experts) + splits["val"]:
        (args.dst / d).symlink_to(src / d, target_is_directory=True)
    test = []
    for d in nominal:
        (args.dst / d).symlink_to(src / d, target_is_directory=True)
        test.append(d)
        for k in SPEEDS:
            write_faster(src / d, args.dst / f"{d}_x{k}", k)
            test.append(f"{d}_x{k}")
    (args.dst / "splits.json").write_text(
        format_splits({"train": list(ds.experts), "val": splits["val"], "test": test}))
    (args.dst / "experts.txt").write_text(format_id_list(list(ds.experts)))
    speeds = ", ".join(f"{k}x" for k in (1, *SPEEDS))
    print(f"wrote {args.dst}: {len(test)} test demos ({len(nominal)} nominal demos at {speeds})")


if __name__ == "__main__":
    main()

"""How far back does a guided stream's path still move? Choose ``guided_dtw``'s ``stream_window`` from data.

Streams each demo of a split, every camera against every expert as the checkpoint's session pairs them,
through ``GuidedDTWOnline`` keeping every frame and keeping ``--windows`` frames, and counts the frames each
window cut (a backtrack reached a forgotten frame still moving the path) and the frames whose matched expert
frame differs from the exact stream's. A window that cuts nothing answers exactly as keeping every frame.

    python benchmarks/guided_stream_window.py CHECKPOINT --data data/synth-default --split test
"""

from __future__ import annotations

import argparse
import copy
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import foldlab  # noqa: E402
from foldlab.aligners.guided_dtw import GuidedDTW  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("checkpoint", help="a checkpoint trained with a guide head (or an exported bundle)")
    p.add_argument("--data", required=True, help="the dataset root (DATA.md layout, with splits.json)")
    p.add_argument("--split", default="test")
    p.add_argument("--windows", default="10,30,100,300", help="stream_window values to try")
    args = p.parse_args(argv)
    metric = foldlab.load(args.checkpoint, data=args.data)
    est = metric.session.estimator
    if not isinstance(est.aligner, GuidedDTW):
        raise SystemExit(f"{args.checkpoint}: scored with {est.aligner!r}, not guided_dtw: nothing to stream")
    root = Path(args.data)
    ids = json.loads((root / "splits.json").read_text())[args.split]
    windows = [int(w) for w in args.windows.split(",")]
    aligners = {w: copy.copy(est.aligner) for w in [None, *windows]}  # the checkpoint's, window changed
    for w, aligner in aligners.items():
        aligner.stream_window = w
    cut, differ, frames = dict.fromkeys(windows, 0), dict.fromkeys(windows, 0), 0
    for demo in ids:
        emb = metric.embed(root / demo)  # (V, T, 2 d)
        chans = est.cameras.channels(emb.astype(np.float64))
        for k, experts in enumerate(est.channels):
            n = chans.shape[1]
            exact = aligners[None].online(experts)
            want = [exact.step(chans[k, t])[0].tolist() for t in range(n)]
            frames += n
            for w in windows:
                stream = aligners[w].online(experts)
                differ[w] += sum(stream.step(chans[k, t])[0].tolist() != want[t] for t in range(n))
                cut[w] += stream.cut_frames
    print(f"# {len(ids)} {args.split} demos of {args.data}, {frames} frames streamed (cameras x frames), "
          f"{est.aligner!r}")
    print("\n| stream_window | cut frames | frames whose matched expert frames differ |")
    print("|---|---|---|")
    for w in windows:
        print(f"| {w} | {cut[w]} | {differ[w]} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

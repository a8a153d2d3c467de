"""`foldlab monitor`: streaming progress, frame by frame, with per-frame latency (embed, align, fuse)."""

from __future__ import annotations

import argparse

from foldlab.commands.evaluate import (
    add_model_options,
    add_scoring_options,
    apply_threads,
    guarded,
    options_from_args,
)

HELP = "live progress of a video file or camera, frame by frame (online aligner), with per-frame latency"


def configure(parser: argparse.ArgumentParser) -> None:
    # One thread: a frame's few images gain little from intra-op parallelism, and threads that spin on a
    # shared CPU multiply the latency (measured: 10x on a loaded 2-core machine).
    add_model_options(parser, threads=1)
    parser.add_argument("--source", nargs="+", required=True, metavar="FILE|CAMERA_INDEX",
                        help="video file, frame folder or camera index; one per camera, in training-camera order")
    parser.add_argument("--camera-names", nargs="+", metavar="CAM",
                        help="the training cameras the sources show, in order (to monitor with fewer cameras)")
    parser.add_argument("--realtime", action="store_true", help="pace a file at its frame rate, as a camera delivers it")
    parser.add_argument("--fps", type=float, help="the source's frame rate when it does not state one")
    parser.add_argument("--target-fps", type=float, default=10.0, help="rate the summary checks against (default: 10)")
    parser.add_argument("--max-frames", type=int, metavar="N", help="stop after N frames")
    parser.add_argument("--every", type=int, default=1, metavar="N", help="print every N-th frame (default: 1)")
    parser.add_argument("--quiet", action="store_true", help="print only the summary")
    parser.add_argument("--csv", metavar="FILE", help="write per-frame progress and latencies to this CSV")
    parser.add_argument("--plot", metavar="FILE.png", help="write the progress curve at the end")
    parser.add_argument("--json", metavar="FILE", help="write the summary as JSON")
    add_scoring_options(parser)


def run(args: argparse.Namespace) -> int:
    def go() -> int:
        apply_threads(args)

        import json

        from foldlab.evaluate.cost import hardware_string
        from foldlab.tools import open_session
        from foldlab.tools.monitor import _print, monitor, open_source

        # Open the sources first: an unreadable video fails before the model loads.
        for s in args.source:
            open_source(s).close()
        session = open_session(args.ckpt, data=args.data, experts_file=args.experts, camera_names=args.camera_names,
                               streams=len(args.source), device=args.device, cache_dir=args.cache_dir,
                               options=options_from_args(args))
        print(f"monitoring {', '.join(args.source)} as camera(s) {', '.join(session.cameras)} against "
              f"{len(session.index.experts)} experts on {hardware_string(args.device)}")
        summary = monitor(session, args.source, realtime=args.realtime, max_frames=args.max_frames,
                          target_fps=args.target_fps, fps=args.fps, echo=None if args.quiet else _print,
                          every=args.every, csv_out=args.csv, plot_out=args.plot)
        print(summary.report())
        if args.json:
            from foldlab.evaluate.harness import _jsonable

            info = {**summary.to_dict(), "hardware": hardware_string(args.device), "sources": list(args.source),
                    "checkpoint": session.embedder.info.to_dict()}
            with open(args.json, "w") as f:
                json.dump(_jsonable(info), f, indent=2)
        return 0

    return guarded("monitor", go)

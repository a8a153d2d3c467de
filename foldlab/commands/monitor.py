"""`foldlab monitor`: streaming progress, frame by frame, with per-frame latency (embed, align, fuse)."""

from __future__ import annotations

import argparse
from typing import Any

from foldlab.commands.options import (
    add_alarm_option,
    add_input_options,
    add_model_options,
    add_output_options,
    add_scoring_options,
    apply_threads,
    guarded,
    open_alarm,
    session_from_args,
    write_json,
)
from foldlab.errors import FoldlabError

HELP = "live progress of a video file or camera, frame by frame (online aligner), with per-frame latency"


def configure(parser: argparse.ArgumentParser) -> None:
    # One thread: a frame's few images gain little from intra-op parallelism, and threads that spin on a
    # shared CPU multiply the latency (measured: 10x on a loaded 2-core machine).
    add_model_options(parser, threads=1)
    parser.add_argument(
        "--source",
        nargs="+",
        required=True,
        metavar="FILE|CAMERA_INDEX",
        help="video file, frame folder or camera index; one per camera, in training-camera order",
    )
    add_input_options(parser, what="sources")
    add_output_options(
        parser,
        out_default=None,
        out_help="write monitor.csv, monitor.png and monitor.json into this folder",
        json_help="the summary",
    )
    parser.add_argument(
        "--realtime", action="store_true", help="pace a file at its frame rate, as a camera delivers it"
    )
    parser.add_argument(
        "--target-fps", type=float, default=10.0, help="rate the summary checks against (default: 10)"
    )
    parser.add_argument("--max-frames", type=int, metavar="N", help="stop after N frames")
    parser.add_argument(
        "--every", type=int, default=1, metavar="N", help="print every N-th frame (default: 1)"
    )
    parser.add_argument("--quiet", action="store_true", help="print only the summary")
    parser.add_argument(
        "--csv",
        metavar="FILE",
        help="write per-frame progress, band, latencies and execution to this CSV: every frame, however "
        "long the run (the summary in memory keeps every frame up to 10,000, then every k-th, and latency "
        "histograms)",
    )
    parser.add_argument("--plot", metavar="FILE.png", help="write the progress curve at the end")
    parser.add_argument(
        "--frame-timeout",
        type=float,
        default=5.0,
        metavar="S",
        help="seconds to wait for a camera's next frame before saying so (default: 5; 0: wait forever)",
    )
    parser.add_argument(
        "--frame-retries",
        type=int,
        default=3,
        metavar="N",
        help="waits of --frame-timeout before the monitor gives up on a stalled camera (default: 3)",
    )
    boundary = parser.add_argument_group(
        "execution boundary",
        "a camera over a work table sees one execution after another; without a boundary the stream is "
        "aligned as one execution, so the next one starts at 'done' and lags while the matched expert frames "
        "walk back",
    )
    boundary.add_argument(
        "--executions",
        action="store_true",
        help="start the progress (and the alarm's history) again when a new execution starts: once progress "
        "reached --done-at, frames that look like the experts' start for --start-dwell seconds in a row "
        "(their embedding within a distance of the experts' first frames, calibrated from the experts) begin "
        "the next one. "
        "Off by default: a stream of one execution needs none, and an unfold back to the start after a "
        "fold would be cut in two. The summary lists the executions (start and end frame, final and peak "
        "progress, completed); the CSV gains a 'start_distance' column",
    )
    boundary.add_argument(
        "--done-at",
        type=float,
        metavar="P",
        help="progress from which an execution is done, in (0, 1] (default: 0.9)",
    )
    boundary.add_argument(
        "--start-dwell",
        type=float,
        metavar="S",
        help="seconds in a row that the frames must look like the start, > 0 (default: 0.5; counted in "
        "frames at the source's rate, so 5 frames at 10 fps and 15 at 30 fps)",
    )
    boundary.add_argument(
        "--start-threshold",
        type=float,
        metavar="D",
        help="embedding distance to the experts' start below which a frame looks like one, > 0 "
        "(default: calibrated, between the experts' openings and their endings; the CSV's start_distance "
        "column shows the distances a stream gives)",
    )
    add_scoring_options(parser)
    add_alarm_option(parser)


def boundary_from_args(args: argparse.Namespace) -> Any:
    """The :class:`foldlab.tools.executions.ExecutionBoundary` that ``--executions`` and its options ask for
    (None when off); a bad value is a FoldlabError naming the option."""
    from foldlab.tools.executions import ExecutionBoundary

    given = {
        "done_at": args.done_at,
        "dwell": args.start_dwell,
        "threshold": args.start_threshold,
    }
    if not args.executions:
        options = (("--done-at", "done_at"), ("--start-dwell", "dwell"), ("--start-threshold", "threshold"))
        for flag, key in options:
            if given[key] is not None:
                raise FoldlabError(f"{flag} applies to the execution boundary: add --executions")
        return None
    return ExecutionBoundary(**{k: v for k, v in given.items() if v is not None})


def run(args: argparse.Namespace) -> int:
    def go() -> int:
        boundary = boundary_from_args(args)  # a bad option fails before anything opens
        apply_threads(args)

        from pathlib import Path

        from foldlab.evaluate.cost import hardware_string
        from foldlab.tools.monitor import _print, monitor, open_source

        # Open the sources first: an unreadable video fails before the model loads.
        for s in args.source:
            open_source(s).close()
        session = session_from_args(args, streams=len(args.source))
        alarm = open_alarm(session, args)
        out = Path(args.out) if args.out else None
        if out is not None:
            out.mkdir(parents=True, exist_ok=True)
        csv_out = args.csv or (out / "monitor.csv" if out else None)
        plot_out = args.plot or (out / "monitor.png" if out else None)
        json_out = args.json or (str(out / "monitor.json") if out else None)
        print(
            f"monitoring {', '.join(args.source)} as camera(s) {', '.join(session.cameras)} against "
            f"{len(session.expert_embeddings)} experts on {hardware_string(args.device)}"
            + (f"; off-track alarm at a {alarm.rate:.0%} false-alarm rate" if alarm is not None else "")
            + ("; one execution after another (--executions)" if boundary is not None else "")
        )
        summary = monitor(
            session,
            args.source,
            realtime=args.realtime,
            max_frames=args.max_frames,
            target_fps=args.target_fps,
            fps=args.fps,
            echo=None if args.quiet else _print,
            every=args.every,
            csv_out=csv_out,
            plot_out=plot_out,
            frame_timeout=args.frame_timeout or None,
            frame_retries=args.frame_retries,
            alarm=alarm,
            executions=boundary,
        )
        print(summary.report())
        if json_out:
            info = {
                **summary.to_dict(),
                "hardware": hardware_string(args.device),
                "sources": list(args.source),
                "checkpoint": session.embedder.info.to_dict(),
            }
            write_json(info, json_out)
        return summary.status  # 0, or 3 when a camera stalled (the summary says which)

    return guarded("monitor", go)

"""`foldlab progress`: per-frame progress of one recording (CSV, plot with frames, an annotated video)."""

from __future__ import annotations

import argparse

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

HELP = (
    "progress of one recording: one video per camera, or a demo folder -> CSV, plot (Fig. 7), annotated video"
)


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "inputs",
        nargs="+",
        metavar="VIDEO|DEMO_DIR",
        help="one video (or frame folder) per camera in training-camera order, or one demo folder",
    )
    add_model_options(parser)
    add_output_options(
        parser,
        out_default="progress",
        out_help="output folder",
        json_help="the per-frame progress and the files written",
    )
    add_input_options(parser, what="videos")
    parser.add_argument("--points", type=int, default=5, help="frames shown on the plot (default: 5)")
    parser.add_argument(
        "--video-out", metavar="FILE.mp4", help="also write the video with a progress bar drawn on it"
    )
    add_scoring_options(parser)
    add_alarm_option(parser)


def run(args: argparse.Namespace) -> int:
    def go() -> int:
        apply_threads(args)

        from foldlab.tools.progress_job import progress_of, resolve_inputs

        recording = resolve_inputs(args.inputs, fps=args.fps)
        session = session_from_args(args, streams=len(recording.cameras))
        alarm = open_alarm(session, args)
        result = progress_of(
            session, recording, args.out, n_points=args.points, video_out=args.video_out, alarm=alarm
        )
        p = result.progress
        if args.json:
            write_json(
                {
                    "recording": recording.id,
                    "fps": result.fps,
                    "cameras": result.cameras,
                    "progress": p,
                    "off_track": result.off_track,
                    "files": result.files,
                },
                args.json,
            )
            if args.json == "-":
                return 0
        flags = result.off_track
        flagged = "" if flags is None else f"; off-track alarm on {int(flags.sum())} frames"
        print(
            f"{recording.id}: {p.size} frames at {result.fps:g} fps, cameras {', '.join(result.cameras)}; "
            f"progress {p[0]:.3f} -> {p[-1]:.3f} (max {p.max():.3f}){flagged}"
        )
        for kind, path in result.files.items():
            print(f"  {kind}: {path}")
        return 0

    return guarded("progress", go)

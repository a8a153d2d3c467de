"""`foldlab progress`: per-frame progress of one recording (CSV, plot with frames, optional annotated video)."""

from __future__ import annotations

import argparse

from foldlab.commands.evaluate import (
    add_model_options,
    add_scoring_options,
    apply_threads,
    guarded,
    options_from_args,
)

HELP = "progress of one recording: one video per camera, or a demo folder -> CSV, plot (Fig. 7), annotated video"


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("inputs", nargs="+", metavar="VIDEO|DEMO_DIR",
                        help="one video (or frame folder) per camera in training-camera order, or one demo folder")
    add_model_options(parser)
    parser.add_argument("--out", default="progress", metavar="DIR", help="output folder (default: ./progress)")
    parser.add_argument("--camera-names", nargs="+", metavar="CAM",
                        help="the training cameras the videos show, in order (to use fewer cameras than trained)")
    parser.add_argument("--fps", type=float, help="frame rate when the videos do not state one (default: 10)")
    parser.add_argument("--points", type=int, default=5, help="frames shown on the plot (default: 5)")
    parser.add_argument("--video-out", metavar="FILE.mp4", help="also write the video with a progress bar drawn on it")
    add_scoring_options(parser)


def run(args: argparse.Namespace) -> int:
    def go() -> int:
        apply_threads(args)

        from foldlab.tools import open_session
        from foldlab.tools.progress_job import progress_of, resolve_inputs

        recording = resolve_inputs(args.inputs, fps=args.fps)
        session = open_session(args.ckpt, data=args.data, experts_file=args.experts, camera_names=args.camera_names,
                               streams=len(recording.sources), device=args.device, cache_dir=args.cache_dir,
                               options=options_from_args(args))
        result = progress_of(session, recording, args.out, n_points=args.points, video_out=args.video_out)
        p = result.progress
        print(f"{recording.name}: {p.size} frames at {result.fps:g} fps, cameras {', '.join(result.cameras)}; "
              f"progress {p[0]:.3f} -> {p[-1]:.3f} (max {p.max():.3f})")
        for kind, path in result.files.items():
            print(f"  {kind}: {path}")
        return 0

    return guarded("progress", go)

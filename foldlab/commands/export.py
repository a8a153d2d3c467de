"""`foldlab export`: a trained metric as a self-contained bundle (ONNX or TorchScript + experts + options)."""

from __future__ import annotations

import argparse

from foldlab.commands.options import (
    add_input_options,
    add_model_options,
    add_scoring_options,
    apply_threads,
    guarded,
    session_from_args,
)

HELP = "write a self-contained bundle (embedder + experts + options) that runs with numpy + onnxruntime"


def configure(parser: argparse.ArgumentParser) -> None:
    add_model_options(parser)
    parser.add_argument("--out", required=True, metavar="DIR",
                        help="bundle folder to write (an existing bundle there is replaced in one step)")
    parser.add_argument("--format", default="onnx", choices=("onnx", "torchscript"),
                        help="embedder format: onnx (runs without torch; default) or torchscript")
    add_input_options(parser, what="exported experts")
    add_scoring_options(parser)


def run(args: argparse.Namespace) -> int:
    def go() -> int:
        apply_threads(args)
        from foldlab.export import export_session

        session = session_from_args(args)
        out = export_session(session, args.out, args.format)
        print(f"bundle written: {out} ({args.format}, {len(session.estimator.experts)} experts, cameras "
              f"{', '.join(session.cameras)}); run it with `foldlab monitor --ckpt {out} ...`")
        return 0

    return guarded("export", go)

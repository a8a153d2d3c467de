"""`foldlab synth`: generate the synthetic multi-camera folding dataset (DATA.md layout)."""

from __future__ import annotations

import argparse

HELP = "generate a synthetic multi-camera shirt-folding dataset with ground-truth progress (DATA.md layout)"


def configure(parser: argparse.ArgumentParser) -> None:
    """Add the root folder and the options (preset, seed, size, demo counts, look, workers, force)."""
    parser.add_argument("root", help="output folder (must be missing or empty, unless --force)")
    parser.add_argument(
        "--preset",
        # = foldlab.data.synth.PRESETS (not imported: a fast --help)
        choices=["quick", "default", "shifted", "camera"],
        default="default",
        help="quick: 30 short 64 px demos (seconds, for tests); default: 60 train / 10 val / 42 test at "
        "128 px; shifted: 8 train / 6 val / 23 test at 160 px, every look outside the training ranges; "
        "camera: the training scene through other cameras (low viewpoints, blur, shake, exposure drift, "
        "JPEG), 8 / 6 / 23 at 96 px",
    )
    parser.add_argument("--seed", type=int, default=0, help="same seed, same dataset (default: 0)")
    parser.add_argument("--size", type=int, default=None, help="frame side in pixels (default: the preset's)")
    parser.add_argument(
        "--train",
        type=int,
        default=None,
        metavar="N",
        help="training demos (default: the preset's; --preset shifted --train 60: a shifted set to train on)",
    )
    parser.add_argument(
        "--val", type=int, default=None, metavar="N", help="validation demos (default: the preset's)"
    )
    parser.add_argument(
        # = foldlab.data.synth.looks.LOOKS
        "--look",
        choices=["train", "shifted", "camera", "camera_views", "camera_lens"],
        default=None,
        help="the look every demo is drawn from, instead of the preset's (docs/EVALUATION.md, "
        "Generalisation); camera_views and camera_lens: the camera look's viewpoints alone, its lens alone",
    )
    parser.add_argument(
        "--workers", type=int, default=None, help="processes rendering demos in parallel (default: all CPUs)"
    )
    parser.add_argument(
        "--force", action="store_true", help="replace an existing dataset written by foldlab synth at root"
    )


def run(args: argparse.Namespace) -> int:
    """Generate the dataset; a bad option or an existing folder raises ``SynthError`` (a ``FoldlabError``)."""
    from foldlab.data.synth import generate

    root = generate(
        args.root,
        preset=args.preset,
        seed=args.seed,
        size=args.size,
        workers=args.workers,
        force=args.force,
        train=args.train,
        val=args.val,
        look=args.look,
    )
    print(f"wrote synthetic dataset to {root}")
    return 0

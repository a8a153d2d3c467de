"""`foldlab evaluate`: score a dataset's test split with a checkpoint (EVALUATION.md)."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from typing import Any

HELP = "score the test split with a checkpoint: metrics, baselines, verdicts, cost -> metrics.json, report.md, plots"


def _spec(text: str) -> Any:
    """A registry spec from the command line: a name, or a YAML/JSON mapping like '{name: dtw, max_step: 3}'."""
    text = text.strip()
    if text.startswith("{"):
        import yaml

        try:
            value = yaml.safe_load(text)
        except yaml.YAMLError as exc:
            raise argparse.ArgumentTypeError(f"cannot parse {text!r} as a mapping: {exc}") from exc
        if not isinstance(value, dict):
            raise argparse.ArgumentTypeError(f"{text!r} is not a mapping")
        return value
    return text


def add_model_options(parser: argparse.ArgumentParser, *, ckpt_required: bool = True, threads: int | None = None) -> None:
    """Options every tool that loads a checkpoint shares (checkpoint, dataset of experts, device, cache)."""
    parser.add_argument("--ckpt", required=ckpt_required, metavar="CKPT", help="checkpoint (.ckpt) written by foldlab fit")
    parser.add_argument("--data", metavar="DIR", help="dataset (DATA.md layout); default: the one the checkpoint was trained on")
    parser.add_argument("--experts", metavar="FILE", help="expert ids, one per line (default: the dataset's experts.txt or the drawn ones)")
    parser.add_argument("--device", default="cpu", help="torch device (default: cpu)")
    parser.add_argument("--cache-dir", metavar="DIR", help="embedding cache root (default: $FOLDLAB_CACHE or ~/.cache/foldlab)")
    parser.add_argument("--threads", type=int, default=threads, metavar="N",
                        help="torch CPU threads" + (f" (default: {threads})" if threads else " (default: torch's)"))


def apply_threads(args: argparse.Namespace) -> None:
    """``--threads``: on a shared or small CPU, fewer threads than cores often means lower latency."""
    if getattr(args, "threads", None):
        import torch

        torch.set_num_threads(int(args.threads))


def add_scoring_options(parser: argparse.ArgumentParser) -> None:
    """Options of the progress estimator: aligner, its bounded step, fusion, camera fusion, coordinate."""
    g = parser.add_argument_group("progress estimation")
    g.add_argument("--aligner", type=_spec, default="progress_dtw",
                   help="aligner name or mapping, e.g. progress_dtw, '{name: dtw, step_pattern: symmetric2}' "
                        "(default: progress_dtw, the paper's)")
    g.add_argument("--max-step", type=int, metavar="N", help="the aligner's bounded step in expert frames (paper: 10)")
    g.add_argument("--fusion", type=_spec, default="paper", help="expert fusion: paper, median, best, mean (default: paper)")
    g.add_argument("--camera-fusion", default="mean", help="multi-camera fusion: mean, concat, per_camera (default: mean)")
    g.add_argument("--coordinate", default="time",
                   help="expert progress coordinate: time (the paper's, default), arc_length, consensus (label-free), "
                   "or expert_labels (the experts' own progress.csv)")


def options_from_args(args: argparse.Namespace, **extra: Any) -> Any:
    from foldlab.evaluate.harness import EvalOptions

    return EvalOptions(aligner=args.aligner, fusion=args.fusion, max_step=args.max_step,
                       cameras=args.camera_fusion, coordinate=args.coordinate, **extra)


def guarded(command: str, fn: Callable[[], int]) -> int:
    """Run ``fn``; a user's mistake (bad file, camera count, option) is one line on stderr and status 2."""
    from foldlab.tools import user_errors

    try:
        return fn()
    except user_errors() as exc:
        # One line naming the file/value; the CLI's own handler would give the same for FoldlabError.
        print(f"foldlab {command}: error: {exc}", file=sys.stderr)
        return 2


def configure(parser: argparse.ArgumentParser) -> None:
    add_model_options(parser)
    parser.add_argument("--out", metavar="DIR", help="output folder (default: <checkpoint dir>/../evaluation)")
    parser.add_argument("--split", default="test", help="split to score (default: test)")
    parser.add_argument("--limit", type=int, metavar="N", help="score only the first N demos of the split")
    parser.add_argument("--no-plots", action="store_true", help="do not write progress_<demo>.png")
    parser.add_argument("--max-plots", type=int, default=60, help="write at most this many plots (default: 60)")
    parser.add_argument("--probe-demos", type=int, default=20,
                        help="train demos embedded for probe_r2 / phase_acc (default: 20; 0 switches them off)")
    parser.add_argument("--json", action="store_true", help="print metrics.json's rows instead of the table")
    add_scoring_options(parser)


def run(args: argparse.Namespace) -> int:
    def go() -> int:
        import json
        from pathlib import Path

        apply_threads(args)
        from foldlab.evaluate.harness import evaluate_checkpoint

        options = options_from_args(args, split=args.split, limit=args.limit, plots=not args.no_plots,
                                    max_plots=args.max_plots, probe_demos=args.probe_demos)
        result = evaluate_checkpoint(args.ckpt, args.data, args.out, device=args.device, experts_file=args.experts,
                                     cache_dir=args.cache_dir, options=options)
        out = Path(args.out) if args.out else Path(args.ckpt).expanduser().resolve().parent.parent / "evaluation"
        if args.json:
            from foldlab.evaluate.harness import _jsonable

            print(json.dumps(_jsonable(result["rows"]), indent=2))
        else:
            text = (out / "report.md").read_text()
            print(text.split("\n## Every baseline")[0].rstrip())
            print(f"\nwritten: {out / 'metrics.json'}, {out / 'report.md'}, {out / 'per_demo.csv'}"
                  + (", progress_<demo>.png" if options.plots else ""))
        return 0

    return guarded("evaluate", go)

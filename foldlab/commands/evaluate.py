"""`foldlab evaluate`: score a dataset's test split with a checkpoint (EVALUATION.md)."""

from __future__ import annotations

import argparse

from foldlab.commands.options import (
    add_alarm_option,
    add_model_options,
    add_output_options,
    add_scoring_options,
    apply_threads,
    guarded,
    options_from_args,
    trust_of,
    write_json,
)

HELP = (
    "score the test split with a checkpoint: metrics, baselines, verdicts, cost -> metrics.json, report.md, "
    "plots"
)


def configure(parser: argparse.ArgumentParser) -> None:
    add_model_options(parser)
    add_output_options(
        parser,
        out_default=None,
        out_help="output folder (default: <checkpoint dir>/../evaluation)",
        json_help="the scenario rows of metrics.json instead of the table",
    )
    parser.add_argument("--split", default="test", help="split to score (default: test)")
    parser.add_argument("--limit", type=int, metavar="N", help="score only the first N demos of the split")
    parser.add_argument("--no-plots", action="store_true", help="do not write progress_<demo>.png")
    parser.add_argument(
        "--max-plots", type=int, default=60, help="write at most this many plots (default: 60)"
    )
    parser.add_argument(
        "--probe-demos",
        type=int,
        default=20,
        help="train demos embedded for probe_r2 / phase_acc (default: 20; 0 switches them off)",
    )
    add_scoring_options(parser)
    add_alarm_option(parser, default=0.05)


def run(args: argparse.Namespace) -> int:
    def go() -> int:
        from pathlib import Path

        apply_threads(args)
        from foldlab.evaluate.harness import evaluate_checkpoint

        options = options_from_args(
            args,
            split=args.split,
            limit=args.limit,
            plots=not args.no_plots,
            max_plots=args.max_plots,
            probe_demos=args.probe_demos,
            alarm_rate=args.alarm_rate,
        )
        result = evaluate_checkpoint(
            args.ckpt,
            args.data,
            args.out,
            device=args.device,
            experts_file=args.experts,
            cache_dir=args.cache_dir,
            trust=trust_of(args),
            **options,
        )
        out = (
            Path(args.out)
            if args.out
            else Path(args.ckpt).expanduser().resolve().parent.parent / "evaluation"
        )
        if args.json:
            write_json(result["rows"], args.json)
        else:
            text = (out / "report.md").read_text()
            print(text.split("\n## Every baseline")[0].rstrip())
            print(
                f"\nwritten: {out / 'metrics.json'}, {out / 'report.md'}, {out / 'per_demo.csv'}"
                + (", progress_<demo>.png" if options["plots"] else "")
            )
        return 0

    return guarded("evaluate", go)

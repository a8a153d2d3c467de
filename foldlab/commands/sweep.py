"""`foldlab sweep`: Optuna grid or range search over training configs (one trial = one training run).

Start as many workers as you like (``foldlab sweep --config X`` in several shells or on several machines with
one ``--storage``); each claims trials until the study is done. Stop or kill one and start it again: it
continues where the study stopped. ``--report`` only rewrites the results from the storage.
"""

from __future__ import annotations

import argparse
import json

HELP = "hyper-parameter sweep with Optuna (grids, ranges; many workers, one storage; resumable)"


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--config",
        required=True,
        metavar="SWEEP.yaml",
        help="the sweep file, or a packaged one by name (sweep/quick, sweep/seeds, sweep/table2)",
    )
    parser.add_argument(
        "--n-trials", type=int, default=None, help="trials of the whole study (default: the grid's size)"
    )
    parser.add_argument(
        "--storage",
        default=None,
        help="Optuna storage URL (postgresql://..., mysql://..., sqlite:///f.db) or journal:PATH; "
        "default: the file's, else sqlite:///<output_dir>/study.db",
    )
    parser.add_argument(
        "--study-name", default=None, help="default: the file's study_name, else its file name"
    )
    parser.add_argument(
        "--out",
        "--output-dir",
        dest="output_dir",
        default=None,
        metavar="DIR",
        help="trial folders and results (default: the file's output_dir, else runs/sweeps/<study>); "
        "--out as in every foldlab command",
    )
    parser.add_argument(
        "--max-trials", type=int, default=None, help="stop this worker after this many trials"
    )
    parser.add_argument(
        "--no-wait",
        action="store_true",
        help="exit when nothing is left to claim, instead of waiting for other workers' running trials",
    )
    parser.add_argument(
        "--report", action="store_true", help="only write results.csv/.md and best_config.yaml"
    )
    parser.add_argument(
        "--dry-run",
        action="store_true",
        help="check the file, print the space and the first trial's config; run nothing",
    )


def run(args: argparse.Namespace) -> int:
    from foldlab.share import resolve_config
    from foldlab.sweep import load_sweep, open_study, run_sweep, write_results

    spec = load_sweep(
        resolve_config(args.config),  # a file, else a packaged sweep by name: sweep/quick, sweep/table2
        n_trials=args.n_trials,
        storage=args.storage,
        study_name=args.study_name,
        output_dir=args.output_dir,
    )
    if args.dry_run:
        import yaml

        from foldlab.sweep.configs import trial_config

        space = spec.space
        first = (
            space.points()[0]
            if space.is_grid
            else {p.name: (p.values[0] if p.values else p.low) for p in space.params}
        )
        print(
            f"study {spec.study_name!r}: {'grid of ' + str(space.size) if space.is_grid else 'TPE'} "
            f"({spec.target_trials} trials), {spec.direction} {spec.metric}, storage {spec.storage_shown}"
        )
        for p in space.params:
            print(f"  {p.name}: {json.dumps(p.describe(), default=str)}")
        if spec.evaluate_split:
            print(f"every trial is also evaluated on the {spec.evaluate_split} split (verdicts, metrics)")
        if spec.seeds:
            print(f"results: mean and spread over {spec.seeds!r} (results.md, seeds.csv)")
        print("first trial's config:")
        print(yaml.safe_dump(trial_config(spec, first, spec.output_dir / "trial_0"), sort_keys=False))
        return 0
    if args.report:
        study, _ = open_study(spec, create=False)
        files = write_results(study, spec)
        print(
            f"{files.markdown}\n{files.csv}\n"
            f"{files.best_config or '(no completed trial yet: no best config)'}"
        )
        return 0
    outcome = run_sweep(spec, max_trials=args.max_trials, wait=not args.no_wait)
    print(
        f"this worker: {len(outcome.completed)} completed, {len(outcome.pruned)} pruned, "
        f"{len(outcome.failed)} failed"
    )
    if outcome.results is not None and outcome.results.best_trial is not None:
        r = outcome.results
        print(f"best so far: trial {r.best_trial}, {spec.metric} = {r.best_value:.6g} -> {r.best_config}")
    return 0

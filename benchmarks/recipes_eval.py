"""Rank a recipes sweep over seeds, in distribution and on a shifted dataset (issue 11: "a recipe is only
better if it is better on both").

    foldlab sweep --config configs/sweep/recipes.yaml              # trains and scores the test split
    foldlab synth /tmp/shifted --preset shifted                    # cameras, light, table, shirt: all unseen
    python benchmarks/recipes_eval.py --sweep runs/sweeps/recipes --data /tmp/shifted

For every finished trial of the sweep, its best checkpoint is scored on ``--data``: the test split by the
evaluation harness (the trial's own ``evaluate_args``: the quickstart's aligner, fusion and coordinate;
no plots or probes), and the val split's validation-style ``frac_pos_closer`` (the training metric, 10 fixed
batches at the trial's image size, no augmentation). The in-distribution figures are the sweep's own (the
trial's ``foldlab:metrics`` and verdicts). Beside the training metric, on both datasets, what it mixes
(``foldlab.miners.base.view_metrics``): time on one camera (which each camera's alignment relies on), and
the same instant from another camera against the same camera 3 s away (does the scene dominate the camera?).
Several ``--sweep`` folders put their recipes side by side in one table; ``--camera-fusion`` re-scores both
sets with another multi-camera fusion. Prints, and writes
``<sweep>/recipes.md`` and ``recipes.json`` (or into ``--out``): per recipe, each figure's mean and sample
std over the seeds. Results are cached per trial (``<trial>/shifted_eval/``): a rerun after more trials
finish only scores the new ones.
progress.csv is read only to score. Prints the CPU model; no timing is measured.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from pathlib import Path
from typing import Any

import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))
from coordinates_eval import _cpu  # noqa: E402

# (label, where, key): where "in" = the sweep's test-split record, "shift" = this script's evaluation
FIGURES = [
    ("val frac_pos_closer", "in", "val/frac_pos_closer"),
    ("val single-view order", "in", "val/single_view_order"),
    ("val cross-view match", "in", "val/cross_view_match"),
    ("verdicts passed", "in", "passed"),
    ("align_kendall", "in", "embedding/align_kendall"),
    ("nominal mae", "in", "nominal/mae"),
    ("nominal mae, time", "in", "nominal/mae/time"),
    ("speed mae", "in", "speed/mae"),
    ("fake_fold rise", "in", "fake_fold/rise_after_progress"),
    ("random_motion rise", "in", "random_motion/rise_after_progress"),
    ("tiny_shirt spearman", "in", "tiny_shirt/spearman"),
    ("band coverage nominal", "in", "band/nominal"),
    ("shifted val frac_pos_closer", "shift", "val/frac_pos_closer"),
    ("shifted single-view order", "shift", "val/single_view_order"),
    ("shifted cross-view match", "shift", "val/cross_view_match"),
    ("shifted verdicts passed", "shift", "passed"),
    ("shifted align_kendall", "shift", "embedding/align_kendall"),
    ("shifted nominal spearman", "shift", "nominal/spearman"),
    ("shifted nominal mae", "shift", "nominal/mae"),
    ("shifted nominal mae, time", "shift", "nominal/mae/time"),
]


def _best_checkpoint(trial_dir: Path) -> Path | None:
    ckpts = sorted((trial_dir / "checkpoints").glob("best-*.ckpt"))
    return ckpts[-1] if ckpts else None


def _view_metrics(ckpt: Path, config: dict[str, Any], data: Path) -> dict[str, float]:
    """The training metric on ``data``'s val split, as the trial's validation computes it (10 fixed
    batches, no augmentation), with the single-view and cross-view parts validation logs beside it."""
    import lightning as L

    from foldlab.data.datamodule import FoldDataModule
    from foldlab.models.tcn import TCNModule

    data_args = {k: v for k, v in (config.get("data") or {}).items() if k not in ("synthesize",)}
    data_args.update(root=str(data), augment=False)
    dm = FoldDataModule(**data_args)
    module = TCNModule.load_from_checkpoint(str(ckpt), map_location="cpu", weights_only=False)
    trainer = L.Trainer(accelerator="cpu", devices=1, logger=False, enable_progress_bar=False,
                        enable_model_summary=False, enable_checkpointing=False)
    (out,) = trainer.validate(module, datamodule=dm, verbose=False)
    keys = ("val/frac_pos_closer", "val/single_view_order", "val/cross_view_match")
    return {k: float(out[k]) for k in keys if k in out}


def _figures_from_metrics(metrics: dict[str, Any]) -> dict[str, float]:
    from foldlab.sweep.record import evaluation_record, passed

    verdicts, values = evaluation_record(metrics)
    values["passed"] = float(passed(verdicts))
    for row, rec in (metrics.get("rows") or {}).items():  # the frame counter's mae beside the method's
        mae = (((rec.get("baselines") or {}).get("time") or {}).get("mae") or {}).get("mean")
        if mae is not None:
            values[f"{row}/mae/time"] = float(mae)
    for row, cell in ((metrics.get("band") or {}).get("rows") or {}).items():
        if cell.get("coverage") is not None:
            values[f"band/{row}"] = float(cell["coverage"])
    return values


def _score(trial_dir: Path, ckpt: Path, data: Path, out: Path,
           overrides: dict[str, Any] | None = None) -> dict[str, float]:
    """The test split of ``data`` scored with the trial's own ``evaluate_args`` (``overrides``, scoring
    options such as ``cameras``, replacing its own), no plots or probes; cached in ``out/figures.json``."""
    cached = out / "figures.json"
    if cached.is_file():
        return json.loads(cached.read_text())
    from foldlab.evaluate.harness import evaluate_checkpoint
    from foldlab.evaluate.options import EvalOptions

    config = yaml.safe_load((trial_dir / "sweep_trial.yaml").read_text())
    opts = dict(config.get("evaluate_args") or {})
    opts.update(plots=False, probe_demos=0, progress_bar=False, **(overrides or {}))
    metrics = evaluate_checkpoint(ckpt, data, out, options=EvalOptions.from_mapping(opts), trust=True)
    figures = _figures_from_metrics(metrics)
    cached.write_text(json.dumps(figures, indent=1))
    return figures


def _shifted(trial_dir: Path, ckpt: Path, data: Path, cameras: str | None = None) -> dict[str, float]:
    """:func:`_score` on the shifted set, with :func:`_view_metrics` on its val split."""
    out = trial_dir / ("shifted_eval" if not cameras else f"shifted_eval_{cameras}")
    figures = _score(trial_dir, ckpt, data, out, {"cameras": cameras} if cameras else None)
    if "val/single_view_order" not in figures:  # scored now, or cached before the metric's parts existed
        config = yaml.safe_load((trial_dir / "sweep_trial.yaml").read_text())
        figures.update(_view_metrics(ckpt, config, data))
        (out / "figures.json").write_text(json.dumps(figures, indent=1))
    return figures


def _in_distribution_views(trial_dir: Path, ckpt: Path) -> dict[str, float]:
    """:func:`_view_metrics` on the trial's own dataset (cached in ``<trial>/view_metrics.json``)."""
    cached = trial_dir / "view_metrics.json"
    if cached.is_file():
        return json.loads(cached.read_text())
    config = yaml.safe_load((trial_dir / "sweep_trial.yaml").read_text())
    views = _view_metrics(ckpt, config, Path(config["data"]["root"]))
    cached.write_text(json.dumps(views, indent=1))
    return views


def _trials(sweep: Path) -> list[dict[str, Any]]:
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    storage = f"sqlite:///{sweep / 'study.db'}"
    (name,) = optuna.get_all_study_names(storage)
    study = optuna.load_study(study_name=name, storage=storage)
    out = []
    for t in study.get_trials(deepcopy=False, states=[optuna.trial.TrialState.COMPLETE]):
        path = sweep / f"trial_{t.number}" / "evaluation_test" / "metrics.json"  # the sweep's evaluation
        if not path.is_file():
            continue
        values = _figures_from_metrics(json.loads(path.read_text()))
        values["val/frac_pos_closer"] = float(t.value)
        out.append({"number": t.number, "params": dict(t.params), "in": values})
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sweep", type=Path, nargs="+", default=[Path("runs/sweeps/recipes")],
                    help="the sweep's folder; several: their recipes side by side in one table")
    ap.add_argument("--data", type=Path, required=True, help="a dataset: foldlab synth --preset shifted")
    ap.add_argument("--group", default="recipe", help="the sweep parameter that names a recipe")
    ap.add_argument("--camera-fusion", default=None, metavar="NAME",
                    help="score both sets with this multi-camera fusion (mean, concat, per_camera) instead "
                    "of the trials' own (the in-distribution figures are then re-scored too)")
    ap.add_argument("--out", type=Path, default=None,
                    help="where recipes.md / recipes.json go (default: the first sweep's folder)")
    args = ap.parse_args(argv)
    out_dir = args.out or args.sweep[0]
    print(f"CPU: {_cpu()}")
    trials = [dict(t, sweep=str(sweep)) for sweep in args.sweep for t in _trials(sweep)]
    if not trials:
        print(f"{', '.join(map(str, args.sweep))}: no finished trial yet", file=sys.stderr)
        return 1
    for t in trials:
        trial_dir = Path(t["sweep"]) / f"trial_{t['number']}"
        ckpt = _best_checkpoint(trial_dir)
        t["shift"] = _shifted(trial_dir, ckpt, args.data, args.camera_fusion) if ckpt else {}
        if ckpt and args.camera_fusion:  # the sweep scored the test split with the trial's own fusion
            config = yaml.safe_load((trial_dir / "sweep_trial.yaml").read_text())
            rescored = _score(trial_dir, ckpt, Path(config["data"]["root"]),
                              trial_dir / f"evaluation_test_{args.camera_fusion}",
                              {"cameras": args.camera_fusion})
            t["in"].update(rescored)
        if ckpt:
            t["in"].update({k: v for k, v in _in_distribution_views(trial_dir, ckpt).items()
                            if k != "val/frac_pos_closer"})
        print(f"trial {t['number']} {t['params']}: scored", flush=True)
    groups: dict[str, list[dict[str, Any]]] = {}
    for t in trials:
        groups.setdefault(str(t["params"].get(args.group, "-")), []).append(t)
    names = list(groups)
    fusion = args.camera_fusion or "each trial's own"
    lines = [
        f"Recipes of `{'`, `'.join(map(str, args.sweep))}`: mean (sample std) over seeds; seeds per recipe: "
        + ", ".join(f"{n} {len(groups[n])}" for n in names)
        + f". Shifted: `{args.data}`. Camera fusion: {fusion}. CPU: {_cpu()}.",
        "",
        "| figure | " + " | ".join(names) + " |",
        "|---|" + "---|" * len(names),
    ]
    table: dict[str, dict[str, Any]] = {}
    for label, where, key in FIGURES:
        cells = []
        for n in names:
            vals = [t[where][key] for t in groups[n] if key in t.get(where, {})]
            stats = {"mean": statistics.fmean(vals) if vals else None,
                     "std": statistics.stdev(vals) if len(vals) > 1 else None, "values": vals}
            table.setdefault(label, {})[n] = stats
            if not vals:
                cells.append("-")
            else:
                sd = f" ({stats['std']:.3f})" if stats["std"] is not None else ""
                cells.append(f"{stats['mean']:.3f}{sd}")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    text = "\n".join(lines) + "\n"
    print(text)
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "recipes.md").write_text(text)
    (out_dir / "recipes.json").write_text(json.dumps({"cpu": _cpu(), "figures": table, "trials": trials},
                                                        indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())

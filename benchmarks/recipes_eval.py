"""Rank a recipes sweep over seeds, in distribution and on a shifted dataset (issue 11: "a recipe is only
better if it is better on both").

    foldlab sweep --config configs/sweep/recipes.yaml              # trains and scores the test split
    foldlab synth /tmp/shifted --preset shifted                    # cameras, light, table, shirt: all unseen
    python benchmarks/recipes_eval.py --sweep runs/sweeps/recipes --data /tmp/shifted

For every finished trial of the sweep, its best checkpoint is scored on ``--data``: the test split by the
evaluation harness (the trial's own ``evaluate_args``: the quickstart's aligner, fusion and coordinate;
no plots or probes), and the val split's validation-style ``frac_pos_closer`` (the training metric, 10 fixed
batches at the trial's image size, no augmentation). The in-distribution figures are the sweep's own (the
trial's ``foldlab:metrics`` and verdicts). Prints, and writes ``<sweep>/recipes.md`` and ``recipes.json``:
per recipe, each figure's mean and sample std over the seeds. Results are cached per trial
(``<trial>/shifted_eval/``), so a rerun after more trials finish only scores the new ones.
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
    ("shifted verdicts passed", "shift", "passed"),
    ("shifted align_kendall", "shift", "embedding/align_kendall"),
    ("shifted nominal spearman", "shift", "nominal/spearman"),
    ("shifted nominal mae", "shift", "nominal/mae"),
    ("shifted nominal mae, time", "shift", "nominal/mae/time"),
]


def _best_checkpoint(trial_dir: Path) -> Path | None:
    ckpts = sorted((trial_dir / "checkpoints").glob("best-*.ckpt"))
    return ckpts[-1] if ckpts else None


def _val_frac_pos_closer(ckpt: Path, config: dict[str, Any], data: Path) -> float:
    """The training metric on ``data``'s val split, as the trial's validation computes it."""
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
    return float(out["val/frac_pos_closer"])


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


def _shifted(trial_dir: Path, ckpt: Path, data: Path) -> dict[str, float]:
    out = trial_dir / "shifted_eval"
    cached = out / "figures.json"
    if cached.is_file():
        return json.loads(cached.read_text())
    from foldlab.evaluate.harness import evaluate_checkpoint
    from foldlab.evaluate.options import EvalOptions

    config = yaml.safe_load((trial_dir / "sweep_trial.yaml").read_text())
    opts = dict(config.get("evaluate_args") or {})
    opts.update(plots=False, probe_demos=0, progress_bar=False)
    metrics = evaluate_checkpoint(ckpt, data, out, options=EvalOptions.from_mapping(opts), trust=True)
    figures = _figures_from_metrics(metrics)
    figures["val/frac_pos_closer"] = _val_frac_pos_closer(ckpt, config, data)
    cached.write_text(json.dumps(figures, indent=1))
    return figures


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
    ap.add_argument("--sweep", type=Path, default=Path("runs/sweeps/recipes"), help="the sweep's folder")
    ap.add_argument("--data", type=Path, required=True, help="a dataset: foldlab synth --preset shifted")
    ap.add_argument("--group", default="recipe", help="the sweep parameter that names a recipe")
    args = ap.parse_args(argv)
    print(f"CPU: {_cpu()}")
    trials = _trials(args.sweep)
    if not trials:
        print(f"{args.sweep}: no finished trial yet", file=sys.stderr)
        return 1
    for t in trials:
        trial_dir = args.sweep / f"trial_{t['number']}"
        ckpt = _best_checkpoint(trial_dir)
        t["shift"] = _shifted(trial_dir, ckpt, args.data) if ckpt else {}
        print(f"trial {t['number']} {t['params']}: scored", flush=True)
    groups: dict[str, list[dict[str, Any]]] = {}
    for t in trials:
        groups.setdefault(str(t["params"].get(args.group, "-")), []).append(t)
    names = list(groups)
    lines = [
        f"Recipes of `{args.sweep}`: mean (sample std) over seeds; seeds per recipe: "
        + ", ".join(f"{n} {len(groups[n])}" for n in names)
        + f". Shifted: `{args.data}`. CPU: {_cpu()}.",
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
    (args.sweep / "recipes.md").write_text(text)
    (args.sweep / "recipes.json").write_text(json.dumps({"cpu": _cpu(), "figures": table, "trials": trials},
                                                        indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())

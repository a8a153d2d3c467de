"""One trial = one real training run: the base config plus the sweep's overrides plus the trial's values.

A trial's config is built in this order, later steps winning:

1. the base ``fit`` config;
2. paths under the base's ``trainer.default_root_dir`` (checkpoint folders, logger ``save_dir``) are moved
   under the trial's folder ``<output_dir>/trial_<n>``, so trials never write over each other;
   ``evaluate_after_fit`` is switched off (the objective decides what is evaluated);
3. the sweep's ``overrides``;
4. the trial's parameter values (a named parameter sets every key of its ``map`` entry).

The objective is a metric the trainer logs (``val/frac_pos_closer``, ``val/loss``,
``val/semi_hard_triplets``: the paper's selection), read after ``fit`` from the last validation; when the run
stopped before any validation, one is run. A metric ``progress/<metric>`` is a progress metric of
``EVALUATION.md``, computed by foldlab's evaluation harness (``foldlab.evaluate``) on the trained model and
read from its ``metrics.json``: ``progress/spearman`` is the mean over the scored demos,
``progress/<scenario>/<metric>`` one scenario's row. It is always computed on the **val** split, so that the
test split stays unseen by the selection, with the base config's ``evaluate_args`` (plots, the linear probe
and most of the timing are off unless those ask for them). The harness evaluates a saved checkpoint, so the
base config must keep a ``ModelCheckpoint`` callback.

Pruning reports the objective metric at every validation, at ``trainer.global_step`` (foldlab validates
several times within one long epoch, so an epoch counter, which ``optuna_integration``'s callback reports,
would put every value at step 0), and stops the run when Optuna's median pruner says so.
"""

from __future__ import annotations

import copy
import importlib
import math
import sys
from collections.abc import Callable, Mapping
from pathlib import Path, PurePosixPath
from typing import Any

import yaml

from foldlab.sweep.space import SweepError, SweepSpec, apply_overrides

__all__ = [
    "TrialFunction",
    "best_config",
    "load_function",
    "progress_value",
    "train_trial",
    "trial_config",
    "write_config",
]

# (trial, config, trial_dir, spec) -> objective value
TrialFunction = Callable[[Any, dict[str, Any], Path, SweepSpec], float]


def _reroot(node: Any, old: str, new: str) -> Any:
    """Replace the prefix ``old`` of every path-like string in a nested config by ``new``."""
    if isinstance(node, dict):
        return {k: _reroot(v, old, new) for k, v in node.items()}
    if isinstance(node, list):
        return [_reroot(v, old, new) for v in node]
    if isinstance(node, str):
        parts, prefix = PurePosixPath(node).parts, PurePosixPath(old).parts
        if prefix and parts[: len(prefix)] == prefix:
            return str(Path(new, *parts[len(prefix) :]))
    return node


def _rooted(spec: SweepSpec, run_dir: Path, *, keep_loggers: bool) -> dict[str, Any]:
    config = copy.deepcopy(spec.base_config)
    trainer = config.setdefault("trainer", {})
    if not isinstance(trainer, dict):
        raise SweepError(f"{spec.base}: trainer must be a mapping, got {trainer!r}")
    old_root = trainer.get("default_root_dir")
    if isinstance(old_root, str) and old_root.strip("/."):
        config = _reroot(config, old_root, str(run_dir))
    config["trainer"]["default_root_dir"] = str(run_dir)
    if not keep_loggers:
        config["trainer"]["logger"] = False  # replaced by the sweep's loggers once the trainer is built
    return config


def trial_config(spec: SweepSpec, values: Mapping[str, Any], trial_dir: Path) -> dict[str, Any]:
    """The ``fit`` config of one trial (see the module doc for the order of the layers)."""
    config = _rooted(spec, trial_dir, keep_loggers=spec.logger == "base")
    config["evaluate_after_fit"] = False
    config = apply_overrides(config, spec.overrides)
    return apply_overrides(config, spec.space.overrides(values))


def best_config(spec: SweepSpec, values: Mapping[str, Any], run_dir: Path) -> dict[str, Any]:
    """A ready ``fit`` config with the given values: the base's loggers and evaluation, rooted at ``run_dir``."""
    config = _rooted(spec, run_dir, keep_loggers=True)
    config = apply_overrides(config, spec.overrides)
    return apply_overrides(config, spec.space.overrides(values))


def write_config(config: Mapping[str, Any], path: Path, header: str = "") -> Path:
    """Write a config as YAML, with ``header`` as leading comment lines."""
    path.parent.mkdir(parents=True, exist_ok=True)
    text = "".join(f"# {line}\n" for line in header.splitlines()) if header else ""
    path.write_text(text + yaml.safe_dump(dict(config), sort_keys=False))
    return path


def load_function(spec: str) -> TrialFunction:
    """Import ``module:function`` (a custom objective given as ``objective.function``)."""
    module_name, _, attr = spec.partition(":")
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise SweepError(f"objective.function: cannot import module {module_name!r} ({exc})") from exc
    fn = getattr(module, attr, None)
    if not callable(fn):
        raise SweepError(f"objective.function: {module_name!r} has no callable {attr!r}")
    return fn


# ------------------------------------------------------------------------------------------- pruning


def _pruning_callback(trial: Any, metric: str) -> Any:
    import optuna
    from lightning.pytorch.callbacks import Callback

    class PruneOnValidation(Callback):
        """Report ``metric`` to the trial at every validation; stop the run when the pruner says so."""

        def __init__(self) -> None:
            self.pruned_at: int | None = None

        def on_validation_end(self, trainer: Any, pl_module: Any) -> None:
            if trainer.sanity_checking or metric not in trainer.callback_metrics:
                return
            value = float(trainer.callback_metrics[metric])
            step = int(trainer.global_step)
            trial.report(value, step=step)
            if trial.should_prune():
                self.pruned_at = step
                trainer.should_stop = True  # leave fit() cleanly; the trial is marked pruned after it

        def check_pruned(self) -> None:
            if self.pruned_at is not None:
                raise optuna.TrialPruned(f"pruned at step {self.pruned_at} ({metric})")

    return PruneOnValidation()


# ------------------------------------------------------------------------------------------ training


def _loggers(spec: SweepSpec, trial: Any, trial_dir: Path) -> list[Any]:
    import os

    from lightning.pytorch.loggers import CSVLogger

    loggers: list[Any] = [CSVLogger(save_dir=str(trial_dir), name="csv", version="")]
    if spec.logger == "wandb":
        from lightning.pytorch.loggers import WandbLogger

        # Offline unless the user asked otherwise: a sweep must not need an account or the network.
        mode = os.environ.get("WANDB_MODE", "offline")
        loggers.append(
            WandbLogger(
                save_dir=str(trial_dir),
                project=spec.wandb.get("project", "foldlab"),
                entity=spec.wandb.get("entity"),
                name=f"trial_{trial.number}",
                group=spec.study_name,
                job_type=spec.wandb.get("job_type", "sweep"),
                tags=list(spec.wandb.get("tags", [])),
                offline=mode == "offline",
                config={"study": spec.study_name, "trial": trial.number, **trial.params},
            )
        )
    return loggers


def _finish_wandb() -> None:
    wandb = sys.modules.get("wandb")
    if wandb is not None and getattr(wandb, "run", None) is not None:
        wandb.finish()


def progress_value(metrics: Mapping[str, Any], metric: str) -> float:
    """Read ``progress/<metric>`` or ``progress/<scenario>/<metric>`` from the harness's ``metrics.json``.

    ``progress/spearman`` is the method's mean Spearman over every scored demo (the ``all`` row);
    ``progress/nominal/mae`` the mean MAE of the ``nominal`` row.
    """
    parts = metric.split("/")[1:]
    if len(parts) not in (1, 2) or not all(parts):
        raise SweepError(f"objective.metric {metric!r}: expected progress/<metric> or progress/<scenario>/<metric>")
    scenario, name = ("all", parts[0]) if len(parts) == 1 else (parts[0], parts[1])
    rows = metrics.get("rows") or {}
    if scenario not in rows:
        raise SweepError(f"objective.metric {metric!r}: no row {scenario!r} in the evaluation (rows: {sorted(rows)})")
    summary = (rows[scenario].get("method") or {}).get(name)
    value = summary.get("mean") if isinstance(summary, Mapping) else summary
    if not isinstance(value, (int, float)) or not math.isfinite(value):
        have = sorted(rows[scenario].get("method") or {})
        raise SweepError(
            f"objective.metric {metric!r}: {name!r} is not a number in row {scenario!r} (got {value!r}; "
            f"metrics there: {have}; ground-truth metrics need progress.csv in the val split)"
        )
    return float(value)


def _progress_metric(cli: Any, metric: str, trial_dir: Path) -> float:
    from foldlab.evaluate.harness import evaluate_after_fit

    config = getattr(cli, "config", None)
    # Selection reads the method's progress rows only: no plots, probe or long timing unless the config asks.
    args: dict[str, Any] = {"plots": False, "probe_demos": 0, "cost_frames": 10}
    if config is not None and config.get("evaluate_args"):
        args.update(dict(config.get("evaluate_args")))
    args["split"] = "val"  # always: selecting on the test split would leak it into the choice
    args["out"] = str(trial_dir / "evaluation")
    result = evaluate_after_fit(cli.trainer, cli.datamodule, args)
    if result is None:
        raise SweepError(
            f"objective.metric {metric!r}: the trial saved no checkpoint to evaluate; keep a ModelCheckpoint "
            "callback in the base config"
        )
    return progress_value(result, metric)


def train_trial(trial: Any, config: dict[str, Any], trial_dir: Path, spec: SweepSpec) -> float:
    """Train one trial through ``foldlab.train.build_cli`` and return its objective value."""
    from foldlab.train import build_cli

    try:
        cli = build_cli(config, run=False)
    except SystemExit as exc:  # jsonargparse reports a bad config by exiting; keep the worker alive
        raise SweepError(f"trial {trial.number}: the config was refused by LightningCLI (exit {exc.code}); "
                         f"see the message above and {trial_dir / 'sweep_trial.yaml'}") from exc
    trainer = cli.trainer
    if spec.logger != "base":
        trainer.loggers = _loggers(spec, trial, trial_dir)
    pruner = _pruning_callback(trial, spec.metric) if spec.pruning else None
    if pruner is not None:
        trainer.callbacks.append(pruner)
    try:
        trainer.fit(cli.model, datamodule=cli.datamodule)
        if pruner is not None:
            pruner.check_pruned()
        if spec.metric.startswith("progress/"):
            return _progress_metric(cli, spec.metric, trial_dir)
        if spec.metric not in trainer.callback_metrics:
            trainer.validate(cli.model, datamodule=cli.datamodule, verbose=False)
        if spec.metric not in trainer.callback_metrics:
            raise SweepError(
                f"objective.metric {spec.metric!r} was not logged; logged: {sorted(trainer.callback_metrics)}"
            )
        value = float(trainer.callback_metrics[spec.metric])
        if not math.isfinite(value):
            raise SweepError(f"trial {trial.number}: {spec.metric} is {value} (diverged?)")
        return value
    finally:
        _finish_wandb()

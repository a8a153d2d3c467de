"""One trial = one real training run of the trial's ``fit`` config (:mod:`foldlab.sweep.configs`).

The objective is a metric the trainer logs (``val/frac_pos_closer``, ``val/loss``,
``val/semi_hard_triplets``: the paper's selection), read after ``fit`` from the last validation; when the run
stopped before any validation, one is run. A metric ``progress/<metric>`` is a progress metric of
``EVALUATION.md`` (:mod:`foldlab.sweep.metric`), computed by foldlab's evaluation harness on the trained
model and read from its ``metrics.json``. It is always computed on the **val** split, so that the test split
stays unseen by the selection, with the base config's ``evaluate_args`` (plots, the linear probe and most of
the timing are off unless those ask for them). The harness evaluates a saved checkpoint, so the base config
must keep a ``ModelCheckpoint`` callback. A sweep with ``evaluate: {split: test}`` also evaluates every trial
on that split, for the results only (seeds sweeps); each evaluation's verdicts and metrics are recorded with
the trial (:mod:`foldlab.sweep.record`).

Pruning reports the objective metric at every validation, at ``trainer.global_step`` (foldlab validates
several times within one long epoch, so an epoch counter, which ``optuna_integration``'s callback reports,
would put every value at step 0), and stops the run when Optuna's median pruner says so.
"""

from __future__ import annotations

import importlib
import math
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from foldlab.sweep.errors import SweepError
from foldlab.sweep.metric import progress_value
from foldlab.sweep.record import record_evaluation
from foldlab.sweep.spec import SweepSpec

__all__ = ["TrialFunction", "load_function", "train_trial"]

# (trial, config, trial_dir, spec) -> objective value
TrialFunction = Callable[[Any, dict[str, Any], Path, SweepSpec], float]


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
    from lightning.pytorch.loggers import CSVLogger

    loggers: list[Any] = [CSVLogger(save_dir=str(trial_dir), name="csv", version="")]
    if spec.logger == "wandb":
        from foldlab.loggers import WandbLogger  # offline unless WANDB_MODE=online, as for `fit`

        loggers.append(
            WandbLogger(
                save_dir=str(trial_dir),
                project=spec.wandb.get("project", "foldlab"),
                entity=spec.wandb.get("entity"),
                name=f"trial_{trial.number}",
                group=spec.study_name,
                job_type=spec.wandb.get("job_type", "sweep"),
                tags=list(spec.wandb.get("tags", [])),
                config={"study": spec.study_name, "trial": trial.number, **trial.params},
            )
        )
    return loggers


def _finish_wandb() -> None:
    wandb = sys.modules.get("wandb")
    if wandb is not None and getattr(wandb, "run", None) is not None:
        wandb.finish()


def _evaluate(cli: Any, split: str, out: Path) -> dict[str, Any]:
    """Run the evaluation harness on ``split`` with the trial's best checkpoint; its ``metrics.json``."""
    from foldlab.evaluate.harness import evaluate_after_fit

    config = getattr(cli, "config", None)
    # The trial reads the method's progress rows only: no plots, probe or long timing unless the config asks.
    args: dict[str, Any] = {"plots": False, "probe_demos": 0, "cost_frames": 10}
    if config is not None and config.get("evaluate_args"):
        args.update(dict(config.get("evaluate_args")))
    args["split"] = split
    args["out"] = str(out)
    result = evaluate_after_fit(cli.trainer, cli.datamodule, args)
    if result is None:
        raise SweepError(
            f"evaluation of {out.parent.name}: the trial saved no checkpoint to evaluate; "
            "keep a ModelCheckpoint "
            "callback in the base config"
        )
    return result


def _logged_value(cli: Any, trial: Any, metric: str) -> float:
    trainer = cli.trainer
    if metric not in trainer.callback_metrics:
        trainer.validate(cli.model, datamodule=cli.datamodule, verbose=False)
    if metric not in trainer.callback_metrics:
        raise SweepError(
            f"objective.metric {metric!r} was not logged; logged: {sorted(trainer.callback_metrics)}"
        )
    value = float(trainer.callback_metrics[metric])
    if not math.isfinite(value):
        raise SweepError(f"trial {trial.number}: {metric} is {value} (diverged?)")
    return value


def train_trial(trial: Any, config: dict[str, Any], trial_dir: Path, spec: SweepSpec) -> float:
    """Train one trial through ``foldlab.train.build_cli`` and return its objective value."""
    from foldlab.train import build_cli

    try:
        cli = build_cli(config, run=False)
    except SystemExit as exc:  # jsonargparse reports a bad config by exiting; keep the worker alive
        raise SweepError(
            f"trial {trial.number}: the config was refused by LightningCLI (exit {exc.code}); "
            f"see the message above and {trial_dir / 'sweep_trial.yaml'}"
        ) from exc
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
        if spec.objective.is_progress:
            metrics = _evaluate(cli, "val", trial_dir / "evaluation")
            value = progress_value(metrics, spec.metric)
            if spec.evaluate_split in (None, "val"):
                record_evaluation(trial, metrics)
        else:
            value = _logged_value(cli, trial, spec.metric)
        if spec.evaluate_split is not None and not (
            spec.evaluate_split == "val" and spec.objective.is_progress
        ):
            split = spec.evaluate_split
            record_evaluation(trial, _evaluate(cli, split, trial_dir / f"evaluation_{split}"))
        return value
    finally:
        _finish_wandb()

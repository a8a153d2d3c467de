"""A sweep worker: joins (or creates) the study, claims trials one at a time, runs them, writes the results.

Any number of workers, on any machines, may run the same sweep file against one storage.

* **Grids.** The worker that creates the study queues every grid point once, as a WAITING trial; workers
  claim queued trials with Optuna's atomic WAITING -> RUNNING transition (made atomic on SQLite too, see
  :mod:`foldlab.sweep.storage`), so no point runs twice and none is skipped. (``GridSampler`` alone picks
  points at random per worker, and re-runs a point that is still running once every point has started;
  Optuna warns of both.) The study's sampler is still ``GridSampler`` over the same grid, for tools that
  sample from the study.
* **Ranges.** Trials are asked from TPE until the study holds ``n_trials`` trials (workers that ask at the
  same moment may overshoot by at most one trial each).
* **Restarts.** A killed worker leaves a RUNNING trial whose heartbeat stops; once it is ``grace`` seconds
  stale the next worker fails it and queues a retry of the same values. Finished trials are never re-run.
  A worker that finds nothing to claim while other trials still run waits for them (they may turn stale).
"""

from __future__ import annotations

import os
import socket
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from foldlab.sweep.configs import trial_config, write_config
from foldlab.sweep.errors import SweepError
from foldlab.sweep.objective import TrialFunction, load_function, train_trial
from foldlab.sweep.spec import SweepSpec
from foldlab.sweep.storage import beating, fail_stale_trials, open_storage, retry_callback, trial_id_of

__all__ = ["SweepOutcome", "open_study", "run_sweep"]

SPEC_ATTR = "foldlab:spec"
READY_ATTR = "foldlab:queued"
MAX_CONSECUTIVE_FAILURES = 3


@dataclass
class SweepOutcome:
    """What one worker did: the trial numbers it ran, by how they ended, and the results it wrote."""

    study_name: str
    storage: str
    completed: list[int] = field(default_factory=list)
    pruned: list[int] = field(default_factory=list)
    failed: list[int] = field(default_factory=list)
    results: Any = None


def _log(msg: str) -> None:
    print(f"[foldlab sweep {os.getpid()} {time.strftime('%H:%M:%S')}] {msg}", flush=True)


def open_study(
    spec: SweepSpec, storage: Any | None = None, *, create: bool = True, wait_s: float = 600.0
) -> tuple[Any, Any]:
    """Create the study (queueing a grid's points) or join it; refuse one made with another space.

    With ``create=False`` a missing study is an error (reading results must not start a sweep).
    """
    import optuna

    if storage is None:
        storage = open_storage(spec.storage_url)
    pruner = (
        optuna.pruners.MedianPruner(
            n_startup_trials=spec.pruning_startup_trials, n_warmup_steps=spec.pruning_warmup
        )
        if spec.pruning
        else optuna.pruners.NopPruner()
    )
    kwargs = dict(
        study_name=spec.study_name, storage=storage, sampler=spec.space.sampler(spec.seed), pruner=pruner
    )
    if not create and spec.study_name not in optuna.get_all_study_names(storage):
        raise SweepError(f"no study {spec.study_name!r} in {spec.storage_shown}; run the sweep first")
    try:
        # Creation is the one atomic step every storage offers: one worker wins it and queues the grid.
        study = optuna.create_study(direction=spec.direction, load_if_exists=False, **kwargs)
        created = True
    except optuna.exceptions.DuplicatedStudyError:
        study = optuna.load_study(**kwargs)
        created = False
    if created:
        study.set_user_attr(SPEC_ATTR, spec.fingerprint())
        if spec.space.is_grid:
            for i, point in enumerate(spec.space.points()):
                study.enqueue_trial(point, user_attrs={"foldlab:grid_index": i})
        study.set_user_attr(READY_ATTR, True)
        return study, storage

    deadline = time.monotonic() + wait_s
    while READY_ATTR not in study.user_attrs:
        if SPEC_ATTR in study.user_attrs and study.user_attrs[SPEC_ATTR] != spec.fingerprint():
            break  # reported below
        if time.monotonic() > deadline:
            raise SweepError(
                f"study {spec.study_name!r} in {spec.storage_shown}: "
                "its creator never finished queueing the grid "
                f"(waited {wait_s:.0f} s); delete the study or use another --study-name"
            )
        time.sleep(0.2)
    stored = study.user_attrs.get(SPEC_ATTR)
    if stored != spec.fingerprint():  # the fingerprint holds the space, the metric and the direction
        raise SweepError(
            f"study {spec.study_name!r} in {spec.storage_shown} "
            "was made with another search space or objective "
            f"(stored: {stored}; this sweep: {spec.fingerprint()}); use another --study-name"
        )
    return study, storage


def _counted(study: Any) -> int:
    """Trials that use up the study's budget: all but the stale ones that a retry replaced."""
    trials = study.get_trials(deepcopy=False)
    replaced = {t.system_attrs.get("failed_trial") for t in trials}
    return sum(1 for t in trials if t.number not in replaced)


def _claim(study: Any, storage: Any, spec: SweepSpec) -> Any | None:
    """A RUNNING trial this worker now owns, or None when there is nothing left to claim."""
    import optuna
    from optuna.trial import TrialState

    waiting = study.get_trials(deepcopy=False, states=(TrialState.WAITING,))
    if spec.space.is_grid:
        started = _counted(study) - len(waiting)
        if started >= spec.target_trials:
            return None
        for t in waiting:
            trial_id = trial_id_of(storage, study, t.number)
            try:
                if storage.set_trial_state_values(trial_id, state=TrialState.RUNNING):
                    return optuna.Trial(study, trial_id)
            except optuna.exceptions.UpdateFinishedTrialError:
                pass  # another worker claimed and finished it meanwhile
        return None
    if not waiting and _counted(study) >= spec.target_trials:
        return None
    return study.ask()  # pops a queued retry first, else a new TPE trial


def _others_running(study: Any) -> bool:
    from optuna.trial import TrialState

    return bool(study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)))


def _run_one(
    study: Any, storage: Any, spec: SweepSpec, trial: Any, fn: TrialFunction, log: Callable[[str], None]
) -> str:
    """Run one claimed trial and tell the study; ``complete``, ``pruned``, ``error`` or ``lost``."""
    import optuna
    from optuna.trial import TrialState

    trial_dir = spec.output_dir / f"trial_{trial.number}"
    trial_id = trial_id_of(storage, study, trial.number)
    value: float | None = None
    state, outcome = TrialState.COMPLETE, "complete"
    with beating(storage, trial_id, spec.heartbeat_interval):
        try:
            values = spec.space.suggest(trial)
            trial.set_user_attr("foldlab:trial_dir", str(trial_dir.resolve()))
            trial.set_user_attr("foldlab:worker", f"{socket.gethostname()}:{os.getpid()}")
            config = trial_config(spec, values, trial_dir)
            write_config(
                config, trial_dir / "sweep_trial.yaml", f"trial {trial.number} of study {spec.study_name}"
            )
            log(f"trial {trial.number}: {values}")
            started = time.monotonic()
            value = float(fn(trial, config, trial_dir, spec))
            trial.set_user_attr("foldlab:duration_s", round(time.monotonic() - started, 3))
        except optuna.TrialPruned as exc:
            state, outcome = TrialState.PRUNED, "pruned"
            log(f"trial {trial.number} pruned: {exc}")
        except (KeyboardInterrupt, SystemExit):
            # Stopped by the user (Lightning turns Ctrl-C into SystemExit): queue the trial again at once
            # rather than after the heartbeat's grace period, then stop.
            study.tell(trial, state=TrialState.FAIL)
            retry_callback(spec.retries)(study, storage.get_trial(trial_id))
            log(f"trial {trial.number} interrupted: queued again")
            raise
        except Exception as exc:  # a trial that breaks must not take the sweep down with it
            trial.set_user_attr("foldlab:error", f"{type(exc).__name__}: {exc}")
            state, outcome = TrialState.FAIL, "error"
            log(f"trial {trial.number} failed: {type(exc).__name__}: {exc}")
    try:
        frozen = study.tell(trial, value if state == TrialState.COMPLETE else None, state=state)
    except (optuna.exceptions.UpdateFinishedTrialError, ValueError):
        if storage.get_trial(trial_id).state == TrialState.RUNNING:
            raise
        # This worker stalled past the grace period and another one failed the trial and queued a retry.
        log(f"trial {trial.number} was failed as stale by another worker while it ran; its retry counts")
        return "lost"
    if outcome == "complete" and frozen.state != TrialState.COMPLETE:  # optuna fails a NaN value itself
        return "error"
    if outcome == "complete":
        log(f"trial {trial.number}: {spec.metric} = {value:.6g}")
    return outcome


def run_sweep(
    spec: SweepSpec,
    *,
    trial_function: TrialFunction | None = None,
    max_trials: int | None = None,
    wait: bool = True,
    write_results: bool = True,
    log: Callable[[str], None] = _log,
) -> SweepOutcome:
    """Run trials of the sweep until the study is done (or ``max_trials`` ran here); write the results.

    ``trial_function(trial, config, trial_dir, spec) -> float`` replaces the training run (default:
    ``objective.function`` of the sweep file, else :func:`foldlab.sweep.objective.train_trial`).
    """
    fn = trial_function or (load_function(spec.function) if spec.function else train_trial)
    study, storage = open_study(spec)
    outcome = SweepOutcome(spec.study_name, spec.storage_shown)
    spec.output_dir.mkdir(parents=True, exist_ok=True)
    failures_in_a_row = 0
    log(f"study {spec.study_name!r} ({spec.storage_shown}), {spec.target_trials} trials in all")
    try:
        while (
            max_trials is None
            or len(outcome.completed) + len(outcome.pruned) + len(outcome.failed) < max_trials
        ):
            stale = fail_stale_trials(study, storage, grace=spec.heartbeat_grace, retries=spec.retries)
            if stale:
                log(
                    f"trials {stale} lost their worker "
                    f"(no heartbeat for {spec.heartbeat_grace} s): queued again"
                )
            trial = _claim(study, storage, spec)
            if trial is None:
                if wait and _others_running(study):
                    time.sleep(
                        min(spec.heartbeat_interval, 2.0)
                    )  # another worker's trial may finish or go stale
                    continue
                break
            state = _run_one(study, storage, spec, trial, fn, log)
            {"complete": outcome.completed, "pruned": outcome.pruned}.get(state, outcome.failed).append(
                trial.number
            )
            failures_in_a_row = failures_in_a_row + 1 if state == "error" else 0
            if failures_in_a_row >= MAX_CONSECUTIVE_FAILURES:
                error = study.get_trials(deepcopy=False)[trial.number].user_attrs.get("foldlab:error")
                raise SweepError(
                    f"{failures_in_a_row} trials in a row failed; the last (trial {trial.number}): {error} "
                    f"(config: {spec.output_dir / f'trial_{trial.number}' / 'sweep_trial.yaml'})"
                )
    finally:
        if write_results:  # also when the worker stops on an error: the table shows what ran
            from foldlab.sweep.results import write_results as _write

            outcome.results = _write(study, spec)
            log(f"results: {outcome.results.markdown}; best config: {outcome.results.best_config}")
    return outcome

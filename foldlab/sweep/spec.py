"""Sweep files: a base ``fit`` config, fixed overrides and a search space, read and checked.

A sweep file (``configs/sweep/*.yaml``)::

    base: configs/quickstart.yaml      # relative to this file, else to the working directory
    overrides:                         # fixed dotted keys applied to every trial
      trainer.max_steps: 600
    space:                             # dotted config keys -> values to try (foldlab.sweep.space)
      model.lr: [1.0e-4, 1.0e-3]
    objective: {metric: val/frac_pos_closer, direction: maximize}  # or progress/spearman, progress/pauses/mae
                                       # (direction defaults: minimize for losses/errors); function: "mod:fn"
                                       # replaces the training run by fn(trial, config, trial_dir, spec)
    study_name: table2                 # default: the sweep file's name
    storage: null                      # default sqlite:///<output_dir>/study.db; any Optuna URL; journal:PATH
    n_trials: null                     # default: the grid's size; required for ranges
    pruning: {enabled: false, warmup: 0, startup_trials: 2}
    heartbeat: {interval: 30, grace: 90, retries: 3}
    logger: wandb                      # wandb (+ CSV), csv, none, or base (the base config's loggers)
    wandb: {project: foldlab, tags: [table2]}   # also entity, job_type; group = study, name = trial_<n>
    seed: 0                            # the sampler's seed
    output_dir: runs/sweeps/table2     # default: runs/sweeps/<study_name>
    evaluate: {split: test}            # also evaluate every trial on this split: its verdicts and metrics
                                       # go into results.csv (default: a progress/ objective evaluates val)
    seeds: seed                        # a space parameter that only repeats runs: results.md gives the mean
                                       # and spread over it of the objective, each verdict, metric (seeds.csv)
    paired: recipe                     # with seeds: each value of this parameter against its first one, seed
                                       # by seed (the mean and spread of the differences; paired.csv)
    plots: true                        # Optuna's plots (HTML + PNG) in <output_dir>/plots, linked from
                                       # results.md
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from foldlab.sweep.configs import check_dotted
from foldlab.sweep.errors import SweepError
from foldlab.sweep.metric import ObjectiveMetric, default_direction, parse_metric
from foldlab.sweep.space import SearchSpace, parse_space, where
from foldlab.sweep.storage import shown_url

__all__ = ["LOGGERS", "SWEEP_KEYS", "SweepSpec", "load_sweep", "parse_sweep"]

SWEEP_KEYS = (
    "base",
    "overrides",
    "space",
    "objective",
    "study_name",
    "storage",
    "n_trials",
    "pruning",
    "heartbeat",
    "logger",
    "wandb",
    "output_dir",
    "seed",
    "evaluate",
    "seeds",
    "paired",
    "plots",
)
LOGGERS = ("wandb", "csv", "none", "base")
SPLITS = ("val", "test")


@dataclass
class SweepSpec:
    """A parsed sweep file. Paths are resolved; ``base_config`` is the base ``fit`` config as a dict."""

    path: Path | None
    base: Path | None
    base_config: dict[str, Any]
    space: SearchSpace
    overrides: dict[str, Any] = field(default_factory=dict)
    metric: str = "val/frac_pos_closer"
    direction: str = "maximize"
    function: str | None = None
    study_name: str = "sweep"
    storage: str | None = None
    n_trials: int | None = None
    pruning: bool = False
    pruning_warmup: int = 0
    pruning_startup_trials: int = 2
    heartbeat_interval: int = 30
    heartbeat_grace: int = 90
    retries: int = 3
    logger: str = "wandb"
    wandb: dict[str, Any] = field(default_factory=dict)
    output_dir: Path = Path("runs/sweeps/sweep")
    seed: int | None = 0
    evaluate_split: str | None = None
    seeds: str | None = None
    paired: str | None = None
    plots: bool = True

    @property
    def objective(self) -> ObjectiveMetric:
        """The objective metric, parsed."""
        return parse_metric(self.metric, check_known=False)

    @property
    def storage_url(self) -> str:
        """The storage URL: the file's, else a SQLite file next to the outputs."""
        if self.storage:
            return self.storage
        return f"sqlite:///{(self.output_dir / 'study.db').resolve()}"

    @property
    def storage_shown(self) -> str:
        """The storage URL as messages and reports show it: without its password."""
        return shown_url(self.storage_url)

    @property
    def target_trials(self) -> int:
        """How many trials the study runs in all (over every worker)."""
        if self.n_trials is not None:
            return self.n_trials
        assert self.space.size is not None  # load_sweep refuses a range space without n_trials
        return self.space.size

    def fingerprint(self) -> str:
        """Space + objective, as stored with the study."""
        return json.dumps(
            {
                "space": json.loads(self.space.fingerprint()),
                "metric": self.metric,
                "direction": self.direction,
            },
            sort_keys=True,
        )


# ------------------------------------------------------------------------------------------ fields


def _resolve_base(base: Any, path: Path | None) -> Path:
    if not isinstance(base, str) or not base:
        raise SweepError(f"{where(path, 'base')}: expected the path of a fit config, got {base!r}")
    candidates = [Path(base)] if Path(base).is_absolute() else []
    if not candidates:
        if path is not None:
            candidates.append(path.parent / base)
        candidates.append(Path.cwd() / base)
    for c in candidates:
        if c.is_file():
            return c.resolve()
    raise SweepError(
        f"{where(path, 'base')}: config {base!r} not found "
        f"(looked in: {', '.join(str(c) for c in candidates)})"
    )


def _read_base(raw: dict[str, Any], path: Path | None) -> tuple[Path, dict[str, Any]]:
    if "base" not in raw:
        raise SweepError(f"{where(path, 'base')}: missing; name the fit config the trials start from")
    base = _resolve_base(raw["base"], path)
    try:
        config = yaml.safe_load(base.read_text()) or {}
    except yaml.YAMLError as exc:
        raise SweepError(f"{base}: not valid YAML ({exc})") from exc
    if not isinstance(config, dict):
        raise SweepError(f"{base}: a fit config must be a mapping, got {type(config).__name__}")
    return base, config


def _int_field(value: Any, at: str, *, minimum: int = 0, allow_none: bool = True) -> int | None:
    if value is None and allow_none:
        return None
    if not isinstance(value, int) or isinstance(value, bool) or value < minimum:
        raise SweepError(f"{at}: expected an integer >= {minimum}, got {value!r}")
    return value


def _dict_field(value: Any, at: str, accepted: tuple[str, ...]) -> dict[str, Any]:
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise SweepError(f"{at}: expected a mapping with keys {', '.join(accepted)}, got {value!r}")
    extra = set(value) - set(accepted)
    if extra:
        raise SweepError(f"{at}: unknown keys {sorted(extra)} (accepted: {', '.join(accepted)})")
    return value


def _bool_field(value: Any, at: str) -> bool:
    if not isinstance(value, bool):
        raise SweepError(f"{at}: expected true or false, got {value!r}")
    return value


def _objective(raw: dict[str, Any], path: Path | None) -> dict[str, Any]:
    objective = _dict_field(
        raw.get("objective"), where(path, "objective"), ("metric", "direction", "function")
    )
    metric = parse_metric(
        objective.get("metric", "val/frac_pos_closer"), where(path, "objective.metric")
    ).name
    direction = objective.get("direction", default_direction(metric))
    if direction not in ("maximize", "minimize"):
        raise SweepError(
            f"{where(path, 'objective.direction')}: expected maximize or minimize, got {direction!r}"
        )
    function = objective.get("function")
    if function is not None and (not isinstance(function, str) or ":" not in function):
        raise SweepError(f"{where(path, 'objective.function')}: expected 'module:function', got {function!r}")
    return {"metric": metric, "direction": direction, "function": function}


def _pruning(raw: dict[str, Any], path: Path | None, metric: str) -> dict[str, Any]:
    pruning = _dict_field(raw.get("pruning"), where(path, "pruning"), ("enabled", "warmup", "startup_trials"))
    enabled = _bool_field(pruning.get("enabled", bool(pruning)), where(path, "pruning.enabled"))
    if enabled and metric.startswith("progress/"):
        raise SweepError(
            f"{where(path, 'pruning.enabled')}: pruning needs a metric the trainer logs at validation "
            f"(val/...); {metric!r} is computed once, after training. "
            "Switch pruning off or select on a val/ metric"
        )
    return {
        "pruning": enabled,
        "pruning_warmup": _int_field(pruning.get("warmup", 0), where(path, "pruning.warmup")) or 0,
        "pruning_startup_trials": _int_field(
            pruning.get("startup_trials", 2), where(path, "pruning.startup_trials")
        )
        or 0,
    }


def _heartbeat(raw: dict[str, Any], path: Path | None) -> dict[str, Any]:
    heartbeat = _dict_field(raw.get("heartbeat"), where(path, "heartbeat"), ("interval", "grace", "retries"))
    interval = _int_field(heartbeat.get("interval", 30), where(path, "heartbeat.interval"), minimum=1)
    grace = _int_field(heartbeat.get("grace", 3 * interval), where(path, "heartbeat.grace"), minimum=1)
    if grace <= interval:
        raise SweepError(
            f"{where(path, 'heartbeat.grace')}: must exceed heartbeat.interval ({interval}), got {grace}"
        )
    retries = _int_field(heartbeat.get("retries", 3), where(path, "heartbeat.retries")) or 0
    return {"heartbeat_interval": interval, "heartbeat_grace": grace, "retries": retries}


def _outputs(raw: dict[str, Any], path: Path | None, space: SearchSpace) -> dict[str, Any]:
    """The fields that shape what a sweep records and writes: loggers, evaluation, seeds, plots."""
    logger = raw.get("logger", "wandb")
    if logger not in LOGGERS:
        raise SweepError(f"{where(path, 'logger')}: expected one of {', '.join(LOGGERS)}, got {logger!r}")
    wandb = _dict_field(raw.get("wandb"), where(path, "wandb"), ("project", "entity", "tags", "job_type"))
    split = _dict_field(raw.get("evaluate"), where(path, "evaluate"), ("split",)).get("split")
    if split is not None and split not in SPLITS:
        raise SweepError(
            f"{where(path, 'evaluate.split')}: expected one of {', '.join(SPLITS)}, got {split!r}"
        )
    seeds = raw.get("seeds")
    names = [p.name for p in space.params]
    if seeds is not None and seeds not in names:
        raise SweepError(f"{where(path, 'seeds')}: {seeds!r} is not a parameter of the space (have: {names})")
    paired = raw.get("paired")
    if paired is not None:
        if seeds is None:
            raise SweepError(f"{where(path, 'paired')}: pairs runs by seed, so it needs `seeds:` too")
        if paired not in names or paired == seeds:
            raise SweepError(
                f"{where(path, 'paired')}: {paired!r} is not a parameter of the space other than the seeds "
                f"({seeds!r}); have: {names}"
            )
        param = next(p for p in space.params if p.name == paired)
        if len(param.values) < 2:
            raise SweepError(
                f"{where(path, 'paired')}: {paired!r} needs at least two values to compare (its first one is "
                "the baseline); it has "
                f"{list(param.values) or 'a range, not a list of values'}"
            )
    plots = _bool_field(raw.get("plots", True), where(path, "plots"))
    return {"logger": logger, "wandb": dict(wandb), "evaluate_split": split, "seeds": seeds, "paired": paired,
            "plots": plots}


def parse_sweep(raw: Any, path: Path | None = None, base_config: dict[str, Any] | None = None) -> SweepSpec:
    """Check a sweep mapping and build its spec. ``base_config`` skips reading ``base`` (tests, notebooks)."""
    if not isinstance(raw, dict):
        raise SweepError(
            f"{path or 'sweep'}: expected a mapping with keys {', '.join(SWEEP_KEYS)}, got {raw!r}"
        )
    unknown = set(raw) - set(SWEEP_KEYS)
    if unknown:
        raise SweepError(
            f"{where(path, ', '.join(sorted(unknown)))}: unknown keys (accepted: {', '.join(SWEEP_KEYS)})"
        )
    base = None
    if base_config is None:
        base, base_config = _read_base(raw, path)
    overrides = raw.get("overrides") or {}
    if not isinstance(overrides, dict):
        raise SweepError(
            f"{where(path, 'overrides')}: expected a mapping of dotted keys to values, got {overrides!r}"
        )
    for k in overrides:
        check_dotted(k, where(path, "overrides"))
    if "space" not in raw:
        raise SweepError(f"{where(path, 'space')}: missing; give the parameters to search")
    space = parse_space(raw["space"], path)
    objective = _objective(raw, path)

    study_name = raw.get("study_name") or (path.stem if path else "sweep")
    if not isinstance(study_name, str):
        raise SweepError(f"{where(path, 'study_name')}: expected a string, got {study_name!r}")
    storage = raw.get("storage")
    if storage is not None and (not isinstance(storage, str) or not storage):
        raise SweepError(
            f"{where(path, 'storage')}: expected an Optuna storage URL or journal:PATH, got {storage!r}"
        )
    n_trials = _int_field(raw.get("n_trials"), where(path, "n_trials"), minimum=1)
    if n_trials is None and not space.is_grid:
        raise SweepError(f"{where(path, 'n_trials')}: a space with ranges or choices needs n_trials")
    output_dir = raw.get("output_dir") or f"runs/sweeps/{study_name}"
    if not isinstance(output_dir, str):
        raise SweepError(f"{where(path, 'output_dir')}: expected a path, got {output_dir!r}")
    seed = raw.get("seed", 0)
    if seed is not None and (not isinstance(seed, int) or isinstance(seed, bool)):
        raise SweepError(f"{where(path, 'seed')}: expected an integer or null, got {seed!r}")

    return SweepSpec(
        path=path,
        base=base,
        base_config=base_config,
        space=space,
        overrides=dict(overrides),
        **objective,
        study_name=study_name,
        storage=storage,
        n_trials=n_trials,
        **_pruning(raw, path, objective["metric"]),
        **_heartbeat(raw, path),
        **_outputs(raw, path, space),
        output_dir=Path(output_dir),
        seed=seed,
    )


def load_sweep(
    path: str | Path,
    *,
    n_trials: int | None = None,
    storage: str | None = None,
    study_name: str | None = None,
    output_dir: str | Path | None = None,
) -> SweepSpec:
    """Read a sweep file; keyword arguments (the command line's) replace the file's fields."""
    path = Path(path)
    if not path.is_file():
        raise SweepError(f"sweep file {path} not found")
    try:
        raw = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise SweepError(f"{path}: not valid YAML ({exc})") from exc
    if isinstance(raw, dict):
        raw = dict(raw)
        for key, value in (("n_trials", n_trials), ("storage", storage), ("study_name", study_name)):
            if value is not None:
                raw[key] = value
        if output_dir is not None:
            raw["output_dir"] = str(output_dir)
        elif study_name is not None and "output_dir" not in raw:
            raw["output_dir"] = f"runs/sweeps/{study_name}"
    return parse_sweep(raw, path.resolve())

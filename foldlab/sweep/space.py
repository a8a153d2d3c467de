"""Sweep files: a base ``fit`` config, fixed overrides and a search space, read and checked.

A sweep file (``configs/sweep/*.yaml``)::

    base: configs/quickstart.yaml      # relative to this file, else to the working directory
    overrides:                         # fixed dotted keys applied to every trial
      trainer.max_steps: 600
    space:                             # dotted config keys -> values to try
      model.lr: [1.0e-4, 1.0e-3]                  # a list: a grid axis (GridSampler)
      model.margin: [0.1, 0.2]
      batch_size:                                 # a named parameter: each value sets several keys
        map:
          16: {data.demos_per_batch: 2, data.steps_per_demo: 8}
          32: {data.demos_per_batch: 4, data.steps_per_demo: 8}
    # or, searched with TPE (n_trials needed):
    #   model.lr: {low: 1.0e-4, high: 1.0e-1, log: true}   # a range; ints when low and high are ints
    #   model.embedding_dim: {low: 16, high: 64, step: 16}
    #   model.backbone.name: {choices: [vgg16, resnet18]}  # a categorical
    #   batch_size: {map: {...}, choices: [16, 32]}
    objective: {metric: val/frac_pos_closer, direction: maximize}   # or progress/spearman, progress/pauses/mae
                                       # (direction defaults: minimize for losses/errors); function: "mod:fn"
                                       # replaces the training run by fn(trial, config, trial_dir, spec)
    study_name: table2                 # default: the sweep file's name
    storage: null                      # default: sqlite:///<output_dir>/study.db; or any Optuna URL, journal:PATH
    n_trials: null                     # default: the grid's size; required for ranges
    pruning: {enabled: false, warmup: 0, startup_trials: 2}
    heartbeat: {interval: 30, grace: 90, retries: 3}
    logger: wandb                      # wandb (+ CSV), csv, none, or base (the base config's loggers)
    wandb: {project: foldlab, tags: [table2]}   # also entity, job_type; group = study, name = trial_<n>
    seed: 0                            # the sampler's seed
    output_dir: runs/sweeps/table2     # default: runs/sweeps/<study_name>

A space made only of lists (and ``map`` parameters without ``choices``) is a grid, searched exhaustively
with Optuna's ``GridSampler``; a space made only of ranges and ``choices`` is searched with TPE. A space
that mixes the two is refused, since neither sampler can serve both.
"""

from __future__ import annotations

import copy
import itertools
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from foldlab.errors import FoldlabError

__all__ = [
    "Param",
    "SearchSpace",
    "SweepError",
    "SweepSpec",
    "apply_overrides",
    "load_sweep",
    "parse_space",
    "set_dotted",
]

# Top-level keys of a `fit` config that a dotted key may start with.
CONFIG_SECTIONS = (
    "seed_everything",
    "trainer",
    "model",
    "data",
    "optimizer",
    "lr_scheduler",
    "ckpt_path",
    "plugins",
    "evaluate_after_fit",
    "evaluate_args",
)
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
)
LOGGERS = ("wandb", "csv", "none", "base")
# Metrics that get better as they fall; everything else defaults to `maximize`.
_MINIMIZED = ("loss", "mae", "final_err", "err", "error")

GridValue = str | int | float | bool | None


class SweepError(FoldlabError):
    """A sweep file, search space or study that cannot be used; the message names the field."""


@dataclass(frozen=True)
class Param:
    """One searched parameter.

    ``kind`` is ``grid`` (a list of values, GridSampler), ``categorical`` (TPE choices), ``float`` or
    ``int`` (TPE ranges). ``mapping`` is set for a named parameter: value -> dotted overrides it sets.
    """

    name: str
    kind: str
    values: tuple[GridValue, ...] = ()
    low: float | int | None = None
    high: float | int | None = None
    log: bool = False
    step: float | int | None = None
    mapping: Mapping[Any, Mapping[str, Any]] | None = None

    def describe(self) -> dict[str, Any]:
        """A JSON-able description (used to check that workers of one study share its space)."""
        d: dict[str, Any] = {"name": self.name, "kind": self.kind}
        if self.values:
            d["values"] = list(self.values)
        if self.kind in ("float", "int"):
            d.update(low=self.low, high=self.high, log=self.log, step=self.step)
        if self.mapping is not None:
            d["map"] = {str(k): dict(v) for k, v in self.mapping.items()}
        return d


@dataclass(frozen=True)
class SearchSpace:
    """The searched parameters of a sweep, in file order."""

    params: tuple[Param, ...]

    @property
    def is_grid(self) -> bool:
        """True when every parameter is a grid axis (searched with GridSampler)."""
        return all(p.kind == "grid" for p in self.params)

    def grid(self) -> dict[str, list[GridValue]]:
        """Parameter name -> its grid values (only for a grid space)."""
        return {p.name: list(p.values) for p in self.params}

    @property
    def size(self) -> int | None:
        """The number of grid points, or None for a range space."""
        return math.prod(len(p.values) for p in self.params) if self.is_grid else None

    def points(self) -> list[dict[str, GridValue]]:
        """Every grid point as a parameter dict, in a fixed order (the last parameter varies fastest)."""
        names = [p.name for p in self.params]
        return [dict(zip(names, combo, strict=True)) for combo in itertools.product(*(p.values for p in self.params))]

    def sampler(self, seed: int | None = None) -> Any:
        """GridSampler for a grid, TPESampler for ranges."""
        import optuna

        if self.is_grid:
            return optuna.samplers.GridSampler(self.grid(), seed=seed)
        return optuna.samplers.TPESampler(seed=seed)

    def suggest(self, trial: Any) -> dict[str, Any]:
        """Draw (or, for a queued grid point, read back) every parameter's value for ``trial``."""
        out: dict[str, Any] = {}
        for p in self.params:
            if p.kind in ("grid", "categorical"):
                out[p.name] = trial.suggest_categorical(p.name, list(p.values))
            elif p.kind == "int":
                out[p.name] = trial.suggest_int(p.name, int(p.low), int(p.high), step=int(p.step or 1), log=p.log)
            else:
                out[p.name] = trial.suggest_float(p.name, float(p.low), float(p.high), step=p.step, log=p.log)
        return out

    def overrides(self, values: Mapping[str, Any]) -> dict[str, Any]:
        """The dotted config keys that parameter values set (a named parameter expands to its map)."""
        out: dict[str, Any] = {}
        for p in self.params:
            if p.name not in values:
                raise SweepError(f"no value for search-space parameter {p.name!r} (have: {sorted(values)})")
            v = values[p.name]
            if p.mapping is None:
                out[p.name] = v
                continue
            # YAML keys may come back as strings from storage; match on the value or its text.
            match = next((m for k, m in p.mapping.items() if k == v or str(k) == str(v)), None)
            if match is None:
                raise SweepError(f"space.{p.name}: value {v!r} is not one of the map's keys {list(p.mapping)}")
            out.update(match)
        return out

    def fingerprint(self) -> str:
        """A canonical text of the space; workers refuse a study made with another one."""
        return json.dumps([p.describe() for p in self.params], sort_keys=True, default=str)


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

    @property
    def storage_url(self) -> str:
        """The storage URL: the file's, else a SQLite file next to the outputs."""
        if self.storage:
            return self.storage
        return f"sqlite:///{(self.output_dir / 'study.db').resolve()}"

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
            {"space": json.loads(self.space.fingerprint()), "metric": self.metric, "direction": self.direction},
            sort_keys=True,
        )


# --------------------------------------------------------------------------------------------- parsing


def _where(path: Path | None, key: str) -> str:
    return f"{path}: {key}" if path else key


def _check_dotted(key: Any, where: str) -> str:
    if not isinstance(key, str) or not key or any(not part for part in key.split(".")):
        raise SweepError(f"{where}: {key!r} is not a dotted config key such as 'model.lr' or 'data.image_size'")
    top = key.split(".")[0]
    if top not in CONFIG_SECTIONS:
        raise SweepError(
            f"{where}: {key!r} does not start with a section of a fit config; accepted: {', '.join(CONFIG_SECTIONS)}"
        )
    return key


def _grid_values(values: Any, where: str) -> tuple[GridValue, ...]:
    if not isinstance(values, list) or not values:
        raise SweepError(f"{where}: a grid needs a non-empty list of values, got {values!r}")
    for v in values:
        if not (v is None or isinstance(v, (str, int, float, bool))):
            raise SweepError(
                f"{where}: grid value {v!r} is a {type(v).__name__}; values must be str, int, float, bool or null "
                "(to set several keys per value, use a named parameter with `map:`)"
            )
    if len({json.dumps(v) for v in values}) != len(values):
        raise SweepError(f"{where}: grid values repeat: {values!r}")
    return tuple(values)


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _parse_param(name: Any, spec: Any, path: Path | None) -> Param:
    where = _where(path, f"space.{name}")
    if isinstance(spec, list):
        return Param(name=_check_dotted(name, where), kind="grid", values=_grid_values(spec, where))
    if not isinstance(spec, dict):
        raise SweepError(
            f"{where}: expected a list (grid), {{low, high[, log, step]}} (range), {{choices}} or {{map}}, "
            f"got {spec!r}"
        )
    keys = set(spec)
    if "map" in keys:
        extra = keys - {"map", "grid", "choices"}
        if extra:
            raise SweepError(f"{where}: unknown keys {sorted(extra)} beside `map` (accepted: map, grid, choices)")
        mapping = spec["map"]
        if not isinstance(mapping, dict) or not mapping:
            raise SweepError(f"{where}.map: expected a mapping value -> {{dotted.key: value}}, got {mapping!r}")
        for label, sets in mapping.items():
            if not isinstance(sets, dict) or not sets:
                raise SweepError(f"{where}.map.{label}: expected {{dotted.key: value, ...}}, got {sets!r}")
            for k in sets:
                _check_dotted(k, f"{where}.map.{label}")
        if not isinstance(name, str) or not name:
            raise SweepError(f"{where}: a named parameter needs a name")
        if "grid" in keys and "choices" in keys:
            raise SweepError(f"{where}: give `grid` or `choices`, not both")
        chosen = spec.get("grid", spec.get("choices", list(mapping)))
        values = _grid_values(chosen, f"{where}.{'choices' if 'choices' in keys else 'grid'}")
        missing = [v for v in values if not any(v == k or str(v) == str(k) for k in mapping)]
        if missing:
            raise SweepError(f"{where}: values {missing} are not keys of its map {list(mapping)}")
        kind = "categorical" if "choices" in keys else "grid"
        return Param(name=name, kind=kind, values=values, mapping={k: dict(v) for k, v in mapping.items()})
    name = _check_dotted(name, where)
    if "choices" in keys:
        if keys - {"choices"}:
            raise SweepError(f"{where}: unknown keys {sorted(keys - {'choices'})} beside `choices`")
        return Param(name=name, kind="categorical", values=_grid_values(spec["choices"], f"{where}.choices"))
    if "grid" in keys:
        if keys - {"grid"}:
            raise SweepError(f"{where}: unknown keys {sorted(keys - {'grid'})} beside `grid`")
        return Param(name=name, kind="grid", values=_grid_values(spec["grid"], f"{where}.grid"))
    if {"low", "high"} <= keys:
        extra = keys - {"low", "high", "log", "step", "type"}
        if extra:
            raise SweepError(f"{where}: unknown keys {sorted(extra)} (accepted: low, high, log, step, type)")
        low, high, step = spec["low"], spec["high"], spec.get("step")
        if not (_is_number(low) and _is_number(high)):
            raise SweepError(f"{where}: low and high must be numbers, got low={low!r}, high={high!r}")
        if low >= high:
            raise SweepError(f"{where}: low ({low}) must be below high ({high})")
        log = spec.get("log", False)
        if not isinstance(log, bool):
            raise SweepError(f"{where}.log: expected true or false, got {log!r}")
        if log and low <= 0:
            raise SweepError(f"{where}: a log range needs low > 0, got {low}")
        if step is not None and (not _is_number(step) or step <= 0):
            raise SweepError(f"{where}.step: expected a positive number, got {step!r}")
        if log and step is not None:
            raise SweepError(f"{where}: `step` and `log: true` cannot be combined (Optuna refuses it)")
        kind = spec.get("type") or (
            "int" if isinstance(low, int) and isinstance(high, int) and (step is None or isinstance(step, int)) else "float"
        )
        if kind not in ("int", "float"):
            raise SweepError(f"{where}.type: expected int or float, got {kind!r}")
        return Param(name=name, kind=kind, low=low, high=high, log=log, step=step)
    raise SweepError(
        f"{where}: expected {{low, high}} (range), {{choices: [...]}}, {{grid: [...]}} or {{map: ...}}, got keys {sorted(keys)}"
    )


def parse_space(space: Any, path: Path | None = None) -> SearchSpace:
    """Parse a ``space:`` mapping; refuse an empty one or one that mixes grid axes with ranges."""
    if not isinstance(space, dict) or not space:
        raise SweepError(f"{_where(path, 'space')}: expected a non-empty mapping of dotted keys to values to try")
    params = tuple(_parse_param(name, spec, path) for name, spec in space.items())
    grid = [p.name for p in params if p.kind == "grid"]
    other = [p.name for p in params if p.kind != "grid"]
    if grid and other:
        raise SweepError(
            f"{_where(path, 'space')}: mixes grid axes {grid} with ranges/choices {other}; make every entry a list "
            "(a grid, GridSampler) or every entry a range or {choices} (TPE)"
        )
    return SearchSpace(params)


# ------------------------------------------------------------------------------------- config editing


def set_dotted(config: dict[str, Any], key: str, value: Any) -> None:
    """Set ``a.b.c`` in a nested config dict, in place.

    Where a level is a ``class_path``/``init_args`` block (LightningCLI's form), a key other than those two
    goes into ``init_args``, so ``model.lr`` reaches ``model: {class_path: ..., init_args: {lr: ...}}``.
    """
    parts = key.split(".")
    node = config
    for i, part in enumerate(parts[:-1]):
        if isinstance(node, dict) and "class_path" in node and part not in ("class_path", "init_args"):
            node = node.setdefault("init_args", {})
        nxt = node.get(part)
        if nxt is None:
            nxt = node[part] = {}
        elif not isinstance(nxt, dict):
            # A registry spec given as a bare name ('small_cnn') becomes {name: ...} so a sub-key can be set.
            if isinstance(nxt, str) and parts[i + 1] != "name":
                nxt = node[part] = {"name": nxt}
            else:
                raise SweepError(
                    f"cannot set {key!r}: {'.'.join(parts[: i + 1])} is {nxt!r}, not a mapping"
                )
        node = nxt
    last = parts[-1]
    if isinstance(node, dict) and "class_path" in node and last not in ("class_path", "init_args"):
        node = node.setdefault("init_args", {})
    node[last] = copy.deepcopy(value)


def apply_overrides(config: Mapping[str, Any], overrides: Mapping[str, Any]) -> dict[str, Any]:
    """A deep copy of ``config`` with every dotted key of ``overrides`` set."""
    out = copy.deepcopy(dict(config))
    for key, value in overrides.items():
        set_dotted(out, key, value)
    return out


# ------------------------------------------------------------------------------------------ loading


def _resolve_base(base: Any, path: Path | None) -> Path:
    if not isinstance(base, str) or not base:
        raise SweepError(f"{_where(path, 'base')}: expected the path of a fit config, got {base!r}")
    candidates = [Path(base)] if Path(base).is_absolute() else []
    if not candidates:
        if path is not None:
            candidates.append(path.parent / base)
        candidates.append(Path.cwd() / base)
    for c in candidates:
        if c.is_file():
            return c.resolve()
    raise SweepError(
        f"{_where(path, 'base')}: config {base!r} not found (looked in: {', '.join(str(c) for c in candidates)})"
    )


def _int_field(value: Any, where: str, *, minimum: int = 0, allow_none: bool = True) -> int | None:
    if value is None and allow_none:
        return None
    if not isinstance(value, int) or isinstance(value, bool) or value < minimum:
        raise SweepError(f"{where}: expected an integer >= {minimum}, got {value!r}")
    return value


def _dict_field(value: Any, where: str, accepted: tuple[str, ...]) -> dict[str, Any]:
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise SweepError(f"{where}: expected a mapping with keys {', '.join(accepted)}, got {value!r}")
    extra = set(value) - set(accepted)
    if extra:
        raise SweepError(f"{where}: unknown keys {sorted(extra)} (accepted: {', '.join(accepted)})")
    return value


def default_direction(metric: str) -> str:
    """``minimize`` for losses and errors, ``maximize`` for everything else.

    A progress metric (``progress/...``) takes the direction EVALUATION.md gives it.
    """
    last = metric.replace(".", "/").rsplit("/", 1)[-1].lower()
    if metric.startswith("progress/"):
        try:
            from foldlab.evaluate.metrics import HIGHER_IS_BETTER
        except ImportError:  # the evaluation stage is optional for parsing a sweep file
            HIGHER_IS_BETTER = {}
        if last in HIGHER_IS_BETTER:
            return "maximize" if HIGHER_IS_BETTER[last] else "minimize"
    return "minimize" if any(last == m or last.endswith("_" + m) for m in _MINIMIZED) else "maximize"


def _check_progress_metric(metric: str, where: str) -> None:
    parts = metric.split("/")[1:]
    if len(parts) not in (1, 2) or not all(parts):
        raise SweepError(f"{where}: {metric!r}: expected progress/<metric> or progress/<scenario>/<metric>")
    try:
        from foldlab.evaluate.harness import PROGRESS_METRICS
    except ImportError:
        return
    if parts[-1] not in PROGRESS_METRICS:
        raise SweepError(f"{where}: {metric!r}: unknown progress metric {parts[-1]!r}; accepted: {', '.join(PROGRESS_METRICS)}")


def parse_sweep(raw: Any, path: Path | None = None, base_config: dict[str, Any] | None = None) -> SweepSpec:
    """Check a sweep mapping and build its spec. ``base_config`` skips reading ``base`` (tests, notebooks)."""
    if not isinstance(raw, dict):
        raise SweepError(f"{path or 'sweep'}: expected a mapping with keys {', '.join(SWEEP_KEYS)}, got {raw!r}")
    unknown = set(raw) - set(SWEEP_KEYS)
    if unknown:
        raise SweepError(f"{_where(path, ', '.join(sorted(unknown)))}: unknown keys (accepted: {', '.join(SWEEP_KEYS)})")
    base = None
    if base_config is None:
        if "base" not in raw:
            raise SweepError(f"{_where(path, 'base')}: missing; name the fit config the trials start from")
        base = _resolve_base(raw["base"], path)
        try:
            base_config = yaml.safe_load(base.read_text()) or {}
        except yaml.YAMLError as exc:
            raise SweepError(f"{base}: not valid YAML ({exc})") from exc
        if not isinstance(base_config, dict):
            raise SweepError(f"{base}: a fit config must be a mapping, got {type(base_config).__name__}")
    overrides = raw.get("overrides") or {}
    if not isinstance(overrides, dict):
        raise SweepError(f"{_where(path, 'overrides')}: expected a mapping of dotted keys to values, got {overrides!r}")
    for k in overrides:
        _check_dotted(k, _where(path, "overrides"))
    if "space" not in raw:
        raise SweepError(f"{_where(path, 'space')}: missing; give the parameters to search")
    space = parse_space(raw["space"], path)

    objective = _dict_field(raw.get("objective"), _where(path, "objective"), ("metric", "direction", "function"))
    metric = objective.get("metric", "val/frac_pos_closer")
    if not isinstance(metric, str) or not metric:
        raise SweepError(f"{_where(path, 'objective.metric')}: expected a metric name such as val/frac_pos_closer")
    if metric.startswith("progress/"):
        _check_progress_metric(metric, _where(path, "objective.metric"))
    direction = objective.get("direction", default_direction(metric))
    if direction not in ("maximize", "minimize"):
        raise SweepError(f"{_where(path, 'objective.direction')}: expected maximize or minimize, got {direction!r}")
    function = objective.get("function")
    if function is not None and (not isinstance(function, str) or ":" not in function):
        raise SweepError(f"{_where(path, 'objective.function')}: expected 'module:function', got {function!r}")

    study_name = raw.get("study_name") or (path.stem if path else "sweep")
    if not isinstance(study_name, str):
        raise SweepError(f"{_where(path, 'study_name')}: expected a string, got {study_name!r}")
    storage = raw.get("storage")
    if storage is not None and (not isinstance(storage, str) or not storage):
        raise SweepError(f"{_where(path, 'storage')}: expected an Optuna storage URL or journal:PATH, got {storage!r}")
    n_trials = _int_field(raw.get("n_trials"), _where(path, "n_trials"), minimum=1)
    if n_trials is None and not space.is_grid:
        raise SweepError(f"{_where(path, 'n_trials')}: a space with ranges or choices needs n_trials")

    pruning = _dict_field(raw.get("pruning"), _where(path, "pruning"), ("enabled", "warmup", "startup_trials"))
    enabled = pruning.get("enabled", bool(pruning))
    if not isinstance(enabled, bool):
        raise SweepError(f"{_where(path, 'pruning.enabled')}: expected true or false, got {enabled!r}")
    if enabled and metric.startswith("progress/"):
        raise SweepError(
            f"{_where(path, 'pruning.enabled')}: pruning needs a metric the trainer logs at validation "
            f"(val/...); {metric!r} is computed once, after training. Switch pruning off or select on a val/ metric"
        )
    heartbeat = _dict_field(raw.get("heartbeat"), _where(path, "heartbeat"), ("interval", "grace", "retries"))
    interval = _int_field(heartbeat.get("interval", 30), _where(path, "heartbeat.interval"), minimum=1)
    grace = _int_field(heartbeat.get("grace", 3 * interval), _where(path, "heartbeat.grace"), minimum=1)
    if grace <= interval:
        raise SweepError(f"{_where(path, 'heartbeat.grace')}: must exceed heartbeat.interval ({interval}), got {grace}")
    logger = raw.get("logger", "wandb")
    if logger not in LOGGERS:
        raise SweepError(f"{_where(path, 'logger')}: expected one of {', '.join(LOGGERS)}, got {logger!r}")
    wandb = _dict_field(raw.get("wandb"), _where(path, "wandb"), ("project", "entity", "tags", "job_type"))
    output_dir = raw.get("output_dir") or f"runs/sweeps/{study_name}"
    if not isinstance(output_dir, str):
        raise SweepError(f"{_where(path, 'output_dir')}: expected a path, got {output_dir!r}")
    seed = raw.get("seed", 0)
    if seed is not None and (not isinstance(seed, int) or isinstance(seed, bool)):
        raise SweepError(f"{_where(path, 'seed')}: expected an integer or null, got {seed!r}")

    return SweepSpec(
        path=path,
        base=base,
        base_config=base_config,
        space=space,
        overrides=dict(overrides),
        metric=metric,
        direction=direction,
        function=function,
        study_name=study_name,
        storage=storage,
        n_trials=n_trials,
        pruning=enabled,
        pruning_warmup=_int_field(pruning.get("warmup", 0), _where(path, "pruning.warmup")) or 0,
        pruning_startup_trials=_int_field(pruning.get("startup_trials", 2), _where(path, "pruning.startup_trials")) or 0,
        heartbeat_interval=interval,
        heartbeat_grace=grace,
        retries=_int_field(heartbeat.get("retries", 3), _where(path, "heartbeat.retries")) or 0,
        logger=logger,
        wandb=dict(wandb),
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

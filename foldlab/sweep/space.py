"""The search space of a sweep: its parameters, the grid points or TPE draws, and the keys a value sets.

``space:`` in a sweep file maps dotted config keys (or a named parameter) to values to try::

    model.lr: [1.0e-4, 1.0e-3]                  # a list: a grid axis (GridSampler)
    batch_size:                                 # a named parameter: each value sets several keys
      map:
        16: {data.demos_per_batch: 2, data.steps_per_demo: 8}
        32: {data.demos_per_batch: 4, data.steps_per_demo: 8}
    # or, searched with TPE (the sweep's n_trials needed):
    model.lr: {low: 1.0e-4, high: 1.0e-1, log: true}   # a range; ints when low and high are ints
    model.embedding_dim: {low: 16, high: 64, step: 16}
    model.backbone.name: {choices: [vgg16, resnet18]}  # a categorical
    batch_size: {map: {...}, choices: [16, 32]}

A space made only of lists (and ``map`` parameters without ``choices``) is a grid, searched exhaustively
with Optuna's ``GridSampler``; a space made only of ranges and ``choices`` is searched with TPE. A space
that mixes the two is refused, since neither sampler can serve both.
"""

from __future__ import annotations

import itertools
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from foldlab.sweep.configs import check_dotted
from foldlab.sweep.errors import SweepError

__all__ = ["GridValue", "Param", "SearchSpace", "parse_space", "where"]

GridValue = str | int | float | bool | None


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
        combos = itertools.product(*(p.values for p in self.params))
        return [dict(zip(names, combo, strict=True)) for combo in combos]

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
                step = int(p.step or 1)
                out[p.name] = trial.suggest_int(p.name, int(p.low), int(p.high), step=step, log=p.log)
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
                raise SweepError(
                    f"space.{p.name}: value {v!r} is not one of the map's keys {list(p.mapping)}"
                )
            out.update(match)
        return out

    def fingerprint(self) -> str:
        """A canonical text of the space; workers refuse a study made with another one."""
        return json.dumps([p.describe() for p in self.params], sort_keys=True, default=str)


# --------------------------------------------------------------------------------------------- parsing


def where(path: Path | None, key: str) -> str:
    """``<file>: <key>``, the prefix of a message about one field of a sweep file."""
    return f"{path}: {key}" if path else key


def _grid_values(values: Any, at: str) -> tuple[GridValue, ...]:
    if not isinstance(values, list) or not values:
        raise SweepError(f"{at}: a grid needs a non-empty list of values, got {values!r}")
    for v in values:
        if not (v is None or isinstance(v, (str, int, float, bool))):
            raise SweepError(
                f"{at}: grid value {v!r} is a {type(v).__name__}; "
                "values must be str, int, float, bool or null "
                "(to set several keys per value, use a named parameter with `map:`)"
            )
    if len({json.dumps(v) for v in values}) != len(values):
        raise SweepError(f"{at}: grid values repeat: {values!r}")
    return tuple(values)


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _parse_map(name: Any, spec: dict[str, Any], at: str) -> Param:
    keys = set(spec)
    extra = keys - {"map", "grid", "choices"}
    if extra:
        raise SweepError(f"{at}: unknown keys {sorted(extra)} beside `map` (accepted: map, grid, choices)")
    mapping = spec["map"]
    if not isinstance(mapping, dict) or not mapping:
        raise SweepError(f"{at}.map: expected a mapping value -> {{dotted.key: value}}, got {mapping!r}")
    for label, sets in mapping.items():
        if not isinstance(sets, dict) or not sets:
            raise SweepError(f"{at}.map.{label}: expected {{dotted.key: value, ...}}, got {sets!r}")
        for k in sets:
            check_dotted(k, f"{at}.map.{label}")
    if not isinstance(name, str) or not name:
        raise SweepError(f"{at}: a named parameter needs a name")
    if "grid" in keys and "choices" in keys:
        raise SweepError(f"{at}: give `grid` or `choices`, not both")
    chosen = spec.get("grid", spec.get("choices", list(mapping)))
    values = _grid_values(chosen, f"{at}.{'choices' if 'choices' in keys else 'grid'}")
    missing = [v for v in values if not any(v == k or str(v) == str(k) for k in mapping)]
    if missing:
        raise SweepError(f"{at}: values {missing} are not keys of its map {list(mapping)}")
    kind = "categorical" if "choices" in keys else "grid"
    return Param(name=name, kind=kind, values=values, mapping={k: dict(v) for k, v in mapping.items()})


def _parse_range(name: str, spec: dict[str, Any], at: str) -> Param:
    extra = set(spec) - {"low", "high", "log", "step", "type"}
    if extra:
        raise SweepError(f"{at}: unknown keys {sorted(extra)} (accepted: low, high, log, step, type)")
    low, high, step = spec["low"], spec["high"], spec.get("step")
    if not (_is_number(low) and _is_number(high)):
        raise SweepError(f"{at}: low and high must be numbers, got low={low!r}, high={high!r}")
    if low >= high:
        raise SweepError(f"{at}: low ({low}) must be below high ({high})")
    log = spec.get("log", False)
    if not isinstance(log, bool):
        raise SweepError(f"{at}.log: expected true or false, got {log!r}")
    if log and low <= 0:
        raise SweepError(f"{at}: a log range needs low > 0, got {low}")
    if step is not None and (not _is_number(step) or step <= 0):
        raise SweepError(f"{at}.step: expected a positive number, got {step!r}")
    if log and step is not None:
        raise SweepError(f"{at}: `step` and `log: true` cannot be combined (Optuna refuses it)")
    ints = isinstance(low, int) and isinstance(high, int) and (step is None or isinstance(step, int))
    kind = spec.get("type") or ("int" if ints else "float")
    if kind not in ("int", "float"):
        raise SweepError(f"{at}.type: expected int or float, got {kind!r}")
    return Param(name=name, kind=kind, low=low, high=high, log=log, step=step)


def _parse_param(name: Any, spec: Any, path: Path | None) -> Param:
    at = where(path, f"space.{name}")
    if isinstance(spec, list):
        return Param(name=check_dotted(name, at), kind="grid", values=_grid_values(spec, at))
    if not isinstance(spec, dict):
        raise SweepError(
            f"{at}: expected a list (grid), {{low, high[, log, step]}} (range), {{choices}} or {{map}}, "
            f"got {spec!r}"
        )
    keys = set(spec)
    if "map" in keys:
        return _parse_map(name, spec, at)
    name = check_dotted(name, at)
    for kind, key in (("categorical", "choices"), ("grid", "grid")):
        if key in keys:
            if keys - {key}:
                raise SweepError(f"{at}: unknown keys {sorted(keys - {key})} beside `{key}`")
            return Param(name=name, kind=kind, values=_grid_values(spec[key], f"{at}.{key}"))
    if {"low", "high"} <= keys:
        return _parse_range(name, spec, at)
    raise SweepError(
        f"{at}: expected {{low, high}} (range), {{choices: [...]}}, {{grid: [...]}} or {{map: ...}}, "
        f"got keys {sorted(keys)}"
    )


def parse_space(space: Any, path: Path | None = None) -> SearchSpace:
    """Parse a ``space:`` mapping; refuse an empty one or one that mixes grid axes with ranges."""
    if not isinstance(space, dict) or not space:
        raise SweepError(
            f"{where(path, 'space')}: expected a non-empty mapping of dotted keys to values to try"
        )
    params = tuple(_parse_param(name, spec, path) for name, spec in space.items())
    grid = [p.name for p in params if p.kind == "grid"]
    other = [p.name for p in params if p.kind != "grid"]
    if grid and other:
        raise SweepError(
            f"{where(path, 'space')}: mixes grid axes {grid} with ranges/choices {other}; make every entry a "
            "list (a grid, GridSampler) or every entry a range or {choices} (TPE)"
        )
    return SearchSpace(params)

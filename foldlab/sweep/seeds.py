"""Mean and spread over seeds: trials that differ only in the sweep's ``seeds`` parameter form one group.

For each group (a configuration: the values of every other parameter) and each quantity (the objective,
the number of verdicts passed, each scenario's verdict as a pass rate, each recorded metric) it gives the
number of seeds, the mean, the sample standard deviation (the spread), min and max. Groups are ranked by the
objective's mean, best first. Only COMPLETE trials count.

**Paired by seed** (:func:`paired_over_seeds`, the sweep's ``paired: PARAM``): a seed fixes a run's draws
(initialisation, batches, augmentation), and runs vary between draws more than recipes do, so two recipes
are compared best on the same seeds. Along one parameter, each value's run minus the first value's (the
baseline) on every seed both completed: the mean and spread of those differences, and on how many seeds
the value passed more, as many or fewer verdicts. The other parameters (a look, say) are held fixed.
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

__all__ = ["PairedComparison", "SeedGroup", "Spread", "group_over_seeds", "paired_over_seeds", "spread"]


@dataclass(frozen=True)
class Spread:
    """A quantity over seeds (NaN std with a single seed)."""

    n: int
    mean: float
    std: float
    min: float
    max: float

    def text(self) -> str:
        """``mean ± std`` (or the mean alone with one seed)."""
        if self.n == 0:
            return ""
        if self.n == 1 or math.isnan(self.std):
            return f"{self.mean:.4g}"
        return f"{self.mean:.4g} ± {self.std:.2g}"


def spread(values: Sequence[float]) -> Spread:
    """The :class:`Spread` of finite ``values``."""
    vals = [float(v) for v in values if v is not None and math.isfinite(float(v))]
    if not vals:
        return Spread(0, math.nan, math.nan, math.nan, math.nan)
    std = statistics.stdev(vals) if len(vals) > 1 else math.nan
    return Spread(len(vals), statistics.fmean(vals), std, min(vals), max(vals))


@dataclass(frozen=True)
class SeedGroup:
    """One configuration: its parameter values (seed left out), seeds, and each quantity's spread."""

    label: str
    values: dict[str, Any]
    seeds: list[Any]
    quantities: dict[str, Spread]


def _label(values: Mapping[str, Any]) -> str:
    return ", ".join(f"{k}={v}" for k, v in values.items()) or "all"


def _quantities(
    rows: Sequence[Mapping[str, Any]], metric: str, verdicts: list[str], metrics: list[str]
) -> dict[str, Spread]:
    out: dict[str, Spread] = {metric: spread([r[metric] for r in rows])}
    if not verdicts and not metrics:
        return out
    out["passed"] = spread([r["passed"] for r in rows if r.get("passed") is not None])
    for scenario in verdicts:
        status = [r.get(f"verdict/{scenario}") for r in rows]
        out[f"verdict/{scenario}"] = spread(
            [1.0 if s == "pass" else 0.0 for s in status if s in ("pass", "fail")]
        )
    for key in metrics:
        out[key] = spread([r[key] for r in rows if r.get(key) is not None])
    return out


def group_over_seeds(
    rows: Sequence[Mapping[str, Any]],
    params: Sequence[str],
    seed_param: str,
    metric: str,
    direction: str,
    *,
    verdicts: Sequence[str] = (),
    metrics: Sequence[str] = (),
) -> list[SeedGroup]:
    """Group the complete ``rows`` (results rows) by every parameter but ``seed_param``; best group first.

    ``verdicts`` (scenarios, columns ``verdict/<scenario>``) and ``metrics`` (columns) are the recorded ones.
    """
    done = sorted(
        (r for r in rows if r["state"] == "complete" and r.get(metric) is not None), key=lambda r: r["trial"]
    )
    others = [p for p in params if p != seed_param]
    verdicts, metrics = list(verdicts), list(metrics)
    groups: dict[str, list[Mapping[str, Any]]] = {}
    values: dict[str, dict[str, Any]] = {}
    for r in done:
        key_values = {p: r.get(p) for p in others}
        label = _label(key_values)
        groups.setdefault(label, []).append(r)
        values[label] = key_values
    out = [
        SeedGroup(
            label,
            values[label],
            [r.get(seed_param) for r in members],
            _quantities(members, metric, verdicts, metrics),
        )
        for label, members in groups.items()
    ]
    sign = -1.0 if direction == "maximize" else 1.0
    return sorted(out, key=lambda g: (sign * g.quantities[metric].mean, g.label))


@dataclass(frozen=True)
class PairedComparison:
    """``value`` against ``baseline`` (of the paired parameter) within one context (the other parameters'
    values), on the seeds both completed: each quantity's difference (value minus baseline) over them."""

    context: str
    value: Any
    baseline: Any
    seeds: list[Any]
    differences: dict[str, Spread]
    #: seeds on which the value passed more, as many and fewer verdicts than the baseline
    verdicts_more_same_fewer: tuple[int, int, int] | None


def paired_over_seeds(
    rows: Sequence[Mapping[str, Any]],
    params: Sequence[str],
    seed_param: str,
    along: str,
    baseline: Any,
    metric: str,
    *,
    verdicts: Sequence[str] = (),
    metrics: Sequence[str] = (),
) -> list[PairedComparison]:
    """Every value of ``along`` but ``baseline`` against it, seed by seed, in each context (see the module
    docstring); complete rows only, values compared by their text (a YAML key 0 and a stored "0" alike)."""
    done = [r for r in rows if r["state"] == "complete" and r.get(metric) is not None]
    context_params = [p for p in params if p not in (seed_param, along)]
    by_context: dict[str, dict[str, dict[str, Mapping[str, Any]]]] = {}
    shown: dict[str, Any] = {}
    for r in done:
        context = _label({p: r.get(p) for p in context_params})
        value = str(r.get(along))
        shown.setdefault(value, r.get(along))
        by_context.setdefault(context, {}).setdefault(value, {})[str(r.get(seed_param))] = r
    base = str(baseline)
    out = []
    for context, runs in by_context.items():
        ref = runs.get(base, {})
        for value, mine in runs.items():
            if value == base:
                continue
            common = sorted((s for s in mine if s in ref), key=lambda s: mine[s]["trial"])  # in run order
            if not common:
                continue
            pairs = [(mine[s], ref[s]) for s in common]
            quantities = [metric, *(["passed"] if verdicts or metrics else []), *metrics]
            deltas = {
                q: [a[q] - b[q] for a, b in pairs if a.get(q) is not None and b.get(q) is not None]
                for q in quantities
            }
            passed = deltas.get("passed")
            counts = None if passed is None else (
                sum(x > 0 for x in passed), sum(x == 0 for x in passed), sum(x < 0 for x in passed)
            )
            seeds = [mine[s].get(seed_param) for s in common]
            diffs = {q: spread(d) for q, d in deltas.items()}
            out.append(PairedComparison(context, shown[value], baseline, seeds, diffs, counts))
    return out

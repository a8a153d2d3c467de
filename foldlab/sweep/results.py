"""A study's results: ``results.csv`` (every trial), ``results.md`` (a table, best first),
``best_config.yaml`` (the best trial's values as a ready ``foldlab fit --config`` file), Optuna's plots
(:mod:`foldlab.sweep.plots`)
and, for a seeds sweep, ``seeds.csv`` (mean and spread over seeds, :mod:`foldlab.sweep.seeds`) and, with
``paired:``, ``paired.csv`` (each value against the first, seed by seed).

Written into the sweep's ``output_dir`` by every worker when it stops, and by ``foldlab sweep --report``.
Every file is replaced atomically (:mod:`foldlab.atomic`): workers that stop together never leave a torn one.
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from foldlab.atomic import atomic_write_text
from foldlab.sweep.configs import best_config, write_config
from foldlab.sweep.record import METRICS_ATTR, VERDICTS_ATTR, passed
from foldlab.sweep.seeds import PairedComparison, SeedGroup, group_over_seeds, paired_over_seeds
from foldlab.sweep.spec import SweepSpec

__all__ = ["ResultFiles", "collect_rows", "write_results"]

TAIL_COLUMNS = ["last_reported", "duration_s", "retry_of", "error", "trial_dir"]


@dataclass(frozen=True)
class ResultFiles:
    """Where the results went, and the best trial (None while no trial has completed)."""

    csv: Path
    markdown: Path
    best_config: Path | None
    best_trial: int | None
    best_value: float | None
    plots: list[Path] = field(default_factory=list)
    seeds_csv: Path | None = None


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    return "" if v is None else str(v)


def collect_rows(study: Any, spec: SweepSpec) -> list[dict[str, Any]]:
    """One row per trial that ran or runs (queued grid points not yet started are left out)."""
    from optuna.trial import TrialState

    names = [p.name for p in spec.space.params]
    rows = []
    for t in study.get_trials(deepcopy=False):
        if t.state == TrialState.WAITING:
            continue
        row: dict[str, Any] = {"trial": t.number, "state": t.state.name.lower(), spec.metric: t.value}
        row.update({n: t.params.get(n) for n in names})
        if t.value is None and t.intermediate_values:
            row["last_reported"] = t.intermediate_values[max(t.intermediate_values)]
        duration = t.duration.total_seconds() if t.duration is not None else None
        row["duration_s"] = round(duration, 2) if duration is not None else None
        row["retry_of"] = t.system_attrs.get("failed_trial")
        row["error"] = t.user_attrs.get("foldlab:error")
        row["trial_dir"] = t.user_attrs.get("foldlab:trial_dir")
        verdicts = t.user_attrs.get(VERDICTS_ATTR)
        if verdicts is not None:  # the trial recorded an evaluation (foldlab.sweep.record)
            row["passed"] = passed(verdicts)
            row.update({f"verdict/{s}": status for s, status in verdicts.items()})
            row.update(t.user_attrs.get(METRICS_ATTR) or {})
        rows.append(row)
    return rows


def _sort_key(spec: SweepSpec):
    sign = -1.0 if spec.direction == "maximize" else 1.0

    def key(row: dict[str, Any]) -> tuple[int, float, int]:
        v = row[spec.metric]
        done = row["state"] == "complete" and v is not None and math.isfinite(v)
        return (0 if done else 1, sign * v if done else 0.0, row["trial"])

    return key


def _recorded(rows: list[dict[str, Any]], known: set[str]) -> tuple[list[str], list[str]]:
    """The recorded verdict scenarios and metric columns of ``rows``, in a stable order."""
    verdicts = sorted({k[len("verdict/") :] for r in rows for k in r if k.startswith("verdict/")})
    metrics = sorted(
        {k for r in rows for k in r if k not in known and not k.startswith("verdict/")} - {"passed"}
    )
    return verdicts, metrics


def _csv_text(rows: list[dict[str, Any]], columns: list[str]) -> str:
    buf = io.StringIO(newline="")
    writer = csv.DictWriter(buf, fieldnames=columns, extrasaction="ignore", lineterminator="\r\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({c: row.get(c) for c in columns})
    return buf.getvalue()


def _table(columns: list[str], rows: list[list[str]]) -> list[str]:
    lines = ["| " + " | ".join(columns) + " |", "|" + "|".join("---" for _ in columns) + "|"]
    return lines + ["| " + " | ".join(r) + " |" for r in rows]


def _quantity_label(quantity: str) -> str:
    if quantity == "passed":
        return "verdicts passed"
    if quantity.startswith("verdict/"):
        return f"{quantity[len('verdict/') :]}: verdict pass rate"
    return quantity


def _seeds_section(groups: list[SeedGroup], spec: SweepSpec) -> list[str]:
    quantities = list(groups[0].quantities)
    lines = [
        "",
        f"## Over seeds (`{spec.seeds}`): mean ± spread (sample std), best first",
        "",
        "Verdicts as the fraction of seeds that pass; every figure in `seeds.csv` (with n, min, max).",
        "",
    ]
    head = ["quantity", *[f"{g.label} ({len(g.seeds)} seeds)" for g in groups]]
    body = [
        [_quantity_label(q), *[g.quantities[q].text() if q in g.quantities else "" for g in groups]]
        for q in quantities
    ]
    return lines + _table(head, body)


def _seeds_csv(groups: list[SeedGroup]) -> str:
    rows = []
    for g in groups:
        for q, s in g.quantities.items():
            rows.append(
                {
                    "group": g.label,
                    "quantity": q,
                    "n": s.n,
                    "mean": s.mean,
                    "std": s.std,
                    "min": s.min,
                    "max": s.max,
                    "seeds": " ".join(str(x) for x in g.seeds),
                }
            )
    return _csv_text(rows, ["group", "quantity", "n", "mean", "std", "min", "max", "seeds"])


def _paired_section(pairs: list[PairedComparison], spec: SweepSpec) -> list[str]:
    lines = [
        "",
        f"## Paired by seed (`{spec.seeds}`) along `{spec.paired}`: each value minus `{pairs[0].baseline}`",
        "",
        "Mean ± spread (sample std) of the differences on the seeds both runs completed, the other "
        "parameters held; every figure in `paired.csv`.",
        "",
    ]
    head = ["quantity", *[f"{p.context}: {p.value} − {p.baseline} ({len(p.seeds)} seeds)" for p in pairs]]
    body = [[_quantity_label(q), *[p.differences[q].text() if q in p.differences else "" for p in pairs]]
            for q in pairs[0].differences]
    counts = [p.verdicts_more_same_fewer for p in pairs]
    if any(c is not None for c in counts):
        body.insert(2, ["seeds with more / as many / fewer verdicts",
                        *["" if c is None else " / ".join(map(str, c)) for c in counts]])
    return lines + _table(head, body)


def _paired_csv(pairs: list[PairedComparison]) -> str:
    rows = [
        {"context": p.context, "value": p.value, "baseline": p.baseline, "quantity": q, "n": d.n,
         "mean": d.mean, "std": d.std, "min": d.min, "max": d.max, "seeds": " ".join(str(x) for x in p.seeds)}
        for p in pairs
        for q, d in p.differences.items()
    ]
    columns = ["context", "value", "baseline", "quantity", "n", "mean", "std", "min", "max", "seeds"]
    return _csv_text(rows, columns)


def _plots_section(study: Any, spec: SweepSpec, out: Path) -> tuple[list[str], list[Path]]:
    from foldlab.sweep.plots import write_plots

    files = write_plots(study, [p.name for p in spec.space.params], out / "plots", target_name=spec.metric)
    if not files.plots and not files.notes:
        return [], []
    lines = ["", "## Plots (Optuna)", ""]
    for p in files.plots:
        links = [
            f"[{kind}]({path.relative_to(out).as_posix()})"
            for kind, path in (("html", p.html), ("png", p.png))
            if path is not None
        ]
        lines.append(f"- {p.title}: {', '.join(links)}")
    lines += [f"- {note}" for note in files.notes]
    history = next((p.png for p in files.plots if p.name == "history" and p.png is not None), None)
    if history is not None:
        lines += ["", f"![optimization history]({history.relative_to(out).as_posix()})"]
    written = [path for p in files.plots for path in (p.png, p.html) if path is not None]
    return lines, written


def _best(
    rows: list[dict[str, Any]], spec: SweepSpec, out: Path
) -> tuple[Path | None, int | None, float | None]:
    complete = [r for r in rows if r["state"] == "complete" and r[spec.metric] is not None]
    if not complete:
        return None, None, None
    best = complete[0]
    best_trial, best_value = best["trial"], float(best[spec.metric])
    values = {p.name: best[p.name] for p in spec.space.params}
    path = write_config(
        best_config(spec, values, out / "best"),
        out / "best_config.yaml",
        f"Best trial of sweep {spec.study_name}: trial {best_trial}, {spec.metric} = {best_value:.6g}\n"
        f"values: {values}\n"
        f"train it: foldlab fit --config {out / 'best_config.yaml'}",
    )
    return path, best_trial, best_value


def write_results(
    study: Any, spec: SweepSpec, output_dir: Path | None = None, *, plots: bool | None = None
) -> ResultFiles:
    """Write results.csv, results.md, best_config.yaml (once a trial completed), the plots (``spec.plots``
    unless ``plots`` says otherwise) and seeds.csv (a seeds sweep); return their paths."""
    out = Path(output_dir or spec.output_dir)
    out.mkdir(parents=True, exist_ok=True)
    rows = sorted(collect_rows(study, spec), key=_sort_key(spec))
    names = [p.name for p in spec.space.params]
    columns = ["trial", "state", spec.metric, *names]
    verdicts, metrics = _recorded(rows, set(columns + TAIL_COLUMNS))
    recorded = ["passed", *[f"verdict/{s}" for s in verdicts], *metrics] if verdicts or metrics else []
    csv_path = out / "results.csv"
    atomic_write_text(csv_path, _csv_text(rows, columns + TAIL_COLUMNS + recorded))

    shown = ["trial", "state", spec.metric, *names, *(["passed"] if recorded else []), "duration_s"]
    counts: dict[str, int] = {}
    for row in rows:
        counts[row["state"]] = counts.get(row["state"], 0) + 1
    lines = [
        f"# Sweep `{spec.study_name}`",
        "",
        f"Objective: {spec.direction} `{spec.metric}`. Storage: `{spec.storage_shown}`. "
        f"Trials: {', '.join(f'{n} {s}' for s, n in sorted(counts.items())) or 'none yet'}"
        f" (of {spec.target_trials}).",
        "",
    ]
    lines += _table(shown, [[_fmt(row.get(c)) for c in shown] for row in rows])
    best_path, best_trial, best_value = _best(rows, spec, out)
    if best_path is not None:
        lines += ["", f"Best: trial {best_trial}, {spec.metric} = {best_value:.6g}; config: `{best_path}`."]
    seeds_path = None
    if spec.seeds is not None:
        groups = group_over_seeds(
            rows, names, spec.seeds, spec.metric, spec.direction, verdicts=verdicts, metrics=metrics
        )
        if groups:
            lines += _seeds_section(groups, spec)
            seeds_path = out / "seeds.csv"
            atomic_write_text(seeds_path, _seeds_csv(groups))
        if spec.paired is not None:
            along = next(p for p in spec.space.params if p.name == spec.paired)
            pairs = paired_over_seeds(rows, names, spec.seeds, spec.paired, along.values[0], spec.metric,
                                      verdicts=verdicts, metrics=metrics)
            if pairs:
                lines += _paired_section(pairs, spec)
                atomic_write_text(out / "paired.csv", _paired_csv(pairs))
    plot_paths: list[Path] = []
    if spec.plots if plots is None else plots:
        plot_lines, plot_paths = _plots_section(study, spec, out)
        lines += plot_lines
    md_path = out / "results.md"
    atomic_write_text(md_path, "\n".join(lines) + "\n")
    return ResultFiles(csv_path, md_path, best_path, best_trial, best_value, plot_paths, seeds_path)

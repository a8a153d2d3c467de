"""A study's results: ``results.csv`` (every trial), ``results.md`` (a table, best first) and
``best_config.yaml`` (the best trial's values as a ready ``foldlab fit --config`` file).

Written into the sweep's ``output_dir`` by every worker when it stops, and by ``foldlab sweep --report``.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from foldlab.sweep.objective import best_config, write_config
from foldlab.sweep.space import SweepSpec

__all__ = ["ResultFiles", "collect_rows", "write_results"]


@dataclass(frozen=True)
class ResultFiles:
    """Where the results went, and the best trial (None while no trial has completed)."""

    csv: Path
    markdown: Path
    best_config: Path | None
    best_trial: int | None
    best_value: float | None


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
        rows.append(row)
    return rows


def _sort_key(spec: SweepSpec):
    sign = -1.0 if spec.direction == "maximize" else 1.0

    def key(row: dict[str, Any]) -> tuple[int, float, int]:
        v = row[spec.metric]
        done = row["state"] == "complete" and v is not None and math.isfinite(v)
        return (0 if done else 1, sign * v if done else 0.0, row["trial"])

    return key


def write_results(study: Any, spec: SweepSpec, output_dir: Path | None = None) -> ResultFiles:
    """Write results.csv, results.md and (once a trial completed) best_config.yaml; return their paths."""
    out = Path(output_dir or spec.output_dir)
    out.mkdir(parents=True, exist_ok=True)
    rows = sorted(collect_rows(study, spec), key=_sort_key(spec))
    columns = ["trial", "state", spec.metric, *[p.name for p in spec.space.params]]
    columns += ["last_reported", "duration_s", "retry_of", "error", "trial_dir"]

    csv_path = out / "results.csv"
    with csv_path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=columns, extrasaction="ignore")
        writer.writeheader()
        for row in rows:
            writer.writerow({c: row.get(c) for c in columns})

    shown = ["trial", "state", spec.metric, *[p.name for p in spec.space.params], "duration_s"]
    counts: dict[str, int] = {}
    for row in rows:
        counts[row["state"]] = counts.get(row["state"], 0) + 1
    lines = [
        f"# Sweep `{spec.study_name}`",
        "",
        f"Objective: {spec.direction} `{spec.metric}`. Storage: `{spec.storage_url}`. "
        f"Trials: {', '.join(f'{n} {s}' for s, n in sorted(counts.items())) or 'none yet'}"
        f" (of {spec.target_trials}).",
        "",
        "| " + " | ".join(shown) + " |",
        "|" + "|".join("---" for _ in shown) + "|",
    ]
    lines += ["| " + " | ".join(_fmt(row.get(c)) for c in shown) + " |" for row in rows]

    best_path = best_trial = best_value = None
    complete = [r for r in rows if r["state"] == "complete" and r[spec.metric] is not None]
    if complete:
        best = complete[0]
        best_trial, best_value = best["trial"], float(best[spec.metric])
        values = {p.name: best[p.name] for p in spec.space.params}
        run_dir = out / "best"
        best_path = write_config(
            best_config(spec, values, run_dir),
            out / "best_config.yaml",
            f"Best trial of sweep {spec.study_name}: trial {best_trial}, {spec.metric} = {best_value:.6g}\n"
            f"values: {values}\n"
            f"train it: foldlab fit --config {out / 'best_config.yaml'}",
        )
        lines += ["", f"Best: trial {best_trial}, {spec.metric} = {best_value:.6g}; config: `{best_path}`."]
    md_path = out / "results.md"
    md_path.write_text("\n".join(lines) + "\n")
    return ResultFiles(csv_path, md_path, best_path, best_trial, best_value)

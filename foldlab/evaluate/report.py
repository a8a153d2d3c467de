"""The evaluation's files: ``metrics.json``, ``per_demo.csv``, ``predictions.npz`` and ``report.md``.

Every table's columns come from the metric lists of :mod:`foldlab.evaluate.metrics` (``PROGRESS_METRICS``,
``EMBEDDING_METRICS``), so a metric added there shows in every file. Each file is written atomically.
"""

from __future__ import annotations

import csv
import json
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from foldlab.alarm import alarm_table
from foldlab.atomic import atomic_open, atomic_write_text, atomic_write_with
from foldlab.evaluate.metrics import EMBEDDING_METRICS, PROGRESS_METRICS
from foldlab.evaluate.verdicts import RULE_TEXT, rule_for
from foldlab.outputs import fmt, jsonable

__all__ = ["ALL_ROW", "BASELINE_COLUMNS", "metric_label", "safe_name", "write_outputs", "write_report"]

ALL_ROW = "all"
#: the baseline metrics per_demo.csv carries for each baseline (the method gets every progress metric)
BASELINE_COLUMNS = ("spearman", "mae", "final_err")
_LABELS = {"rise_after_progress": "rise after progress", "drop_from_peak": "drop from peak"}


def metric_label(name: str) -> str:
    """A metric's column header in report.md."""
    return _LABELS.get(name, name)


def safe_name(name: str) -> str:
    """A demo id as a file-name part."""
    return re.sub(r"[^A-Za-z0-9._-]", "_", name)


def write_outputs(result: Mapping[str, Any], out: Path, predictions: Mapping[str, np.ndarray]) -> None:
    """Write every evaluation file under ``out``: metrics.json, per_demo.csv, predictions.npz, report.md."""
    atomic_write_text(out / "metrics.json", json.dumps(jsonable(result), indent=2))
    write_per_demo_csv(out / "per_demo.csv", result["per_demo"], result["baselines"])
    # The predicted curves themselves, so that any metric can be recomputed (or a new one added) later.
    arrays = {safe_name(k): v for k, v in predictions.items()}
    atomic_write_with(out / "predictions.npz", lambda tmp: np.savez_compressed(tmp, **arrays))
    write_report(result, out / "report.md")


def write_per_demo_csv(
    path: Path, per_demo: Sequence[Mapping[str, Any]], baseline_names: Sequence[str]
) -> None:
    """One row per demo: the method's every progress metric, each baseline's ``BASELINE_COLUMNS``."""
    cols = ["id", "scenario", "frames", "pass"]
    cols += [f"method_{k}" for k in PROGRESS_METRICS]
    cols += [f"{b}_{k}" for b in baseline_names for k in BASELINE_COLUMNS]
    with atomic_open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(cols)
        for r in per_demo:
            row = [r["id"], r["scenario"], r["frames"], "" if r["pass"] is None else int(r["pass"])]
            row += [fmt(r["method"].get(k)) for k in PROGRESS_METRICS]
            row += [fmt(r["baselines"][b].get(k)) for b in baseline_names for k in BASELINE_COLUMNS]
            w.writerow(row)


def _cell(row: Mapping[str, Any], who: str, metric: str) -> str:
    table = row["method"] if who == "method" else row["baselines"].get(who, {})
    s = table.get(metric)
    return fmt(s["mean"]) if s else "-"


def _header(result: Mapping[str, Any]) -> list[str]:
    ck, ds, op = result["checkpoint"], result["dataset"], result["options"]
    if ck.get("checkpoint"):
        source = (
            f"- checkpoint: `{ck['checkpoint']}` (global step {ck.get('global_step')}, sha256 "
            f"{str(ck.get('sha256'))[:12]}, {ck.get('weights_checked')} tensors checked against the file)"
        )
    else:
        source = "- model: in memory (no checkpoint file)"
    return [
        "# foldlab evaluation",
        "",
        source,
        f"- dataset: `{ds['root']}`, split `{ds['split']}`, {ds['demos']} demos ({ds['labelled_demos']} "
        f"labelled), cameras {', '.join(ds['cameras'])}, {len(ds['experts'])} experts",
        f"- aligner `{json.dumps(op['aligner'])}`, fusion `{json.dumps(op['fusion'])}`, cameras "
        f"`{op['cameras']}`, coordinate `{op['coordinate']}`",
        f"- written {result['created']}",
    ]


def _scenario_table(rows: Mapping[str, Mapping[str, Any]]) -> list[str]:
    lines = [
        "## Progress by scenario",
        "",
        "Mean over the scenario's demos; each metric shows foldlab / the `time` baseline. "
        "Verdicts follow EVALUATION.md (rule below the table); `pass` counts demos passing on their own.",
        "",
        "| scenario | n | "
        + " | ".join(metric_label(m) for m in PROGRESS_METRICS)
        + " | verdict | demos pass |",
        "|---|---|" + "---|" * len(PROGRESS_METRICS) + "---|---|",
    ]
    for name, row in rows.items():
        cells = [f"{_cell(row, 'method', m)} / {_cell(row, 'time', m)}" for m in PROGRESS_METRICS]
        v = row["verdict"]
        status = {"pass": "**pass**", "fail": "**FAIL**"}.get(v["status"], v["status"])
        lines.append(f"| {name} | {row['n']} | " + " | ".join(cells) + f" | {status} | {row['demo_pass']} |")
    lines += ["", "Rules:", ""]
    used = dict.fromkeys(rule_for(s) for s in rows if s != ALL_ROW)
    for rule in used:
        scen = ", ".join(s for s in rows if s != ALL_ROW and rule_for(s) == rule)
        lines.append(f"- {scen}: {RULE_TEXT[rule]}")
    failed = [(s, r["verdict"]["reasons"]) for s, r in rows.items() if r["verdict"]["reasons"]]
    if failed:
        lines += ["", "Checks not met:", ""]
        lines += [f"- {s}: " + "; ".join(reasons) for s, reasons in failed]
    return lines


def _cross_table(cross: Mapping[str, Mapping[str, Any]]) -> list[str]:
    """The verdicts that compare scenarios (e.g. quality_rank), one line each."""
    lines = []
    for name, v in cross.items():
        status = {"pass": "**pass**", "fail": "**FAIL**"}.get(v["status"], v["status"])
        why = f" ({'; '.join(v['reasons'])})" if v.get("reasons") else ""
        lines.append(f"- {name}: {status}: {v.get('rule_text', '')}{why}")
    return ["Across scenarios:", "", *lines] if lines else []


def _baseline_table(rows: Mapping[str, Mapping[str, Any]], names: Sequence[str]) -> list[str]:
    lines = [
        "## Every baseline",
        "",
        "spearman / mae (mean over demos); the 10th percentile of foldlab's spearman shows the bad demos.",
        "",
        "| scenario | foldlab | foldlab p10 spearman | " + " | ".join(names) + " |",
        "|---|---|---|" + "---|" * len(names),
    ]
    for name, row in rows.items():
        p10 = row["method"].get("spearman", {}).get("worst")
        cells = [f"{_cell(row, b, 'spearman')} / {_cell(row, b, 'mae')}" for b in names]
        lines.append(
            f"| {name} | {_cell(row, 'method', 'spearman')} / {_cell(row, 'method', 'mae')} | "
            f"{fmt(p10)} | " + " | ".join(cells) + " |"
        )
    return lines


def _band_table(band: Mapping[str, Any]) -> list[str]:
    if not band:
        return []
    if band.get("kind") == "calibrated":
        width = (
            f"+- {fmt(band.get('q'), 3)} x (the scaled MAD of the candidates the fusion kept + "
            f"{fmt(band.get('floor'), 3)}), the scale fitted without labels on the experts scored against "
            f"each other ({band.get('calibration_frames')} frames)"
        )
    else:
        width = f"+- {fmt(band.get('z'), 3)} scaled MADs of the candidates the fusion kept"
    lines = [
        "## Confidence band",
        "",
        f"The fused progress {width} (nominal level {fmt(band.get('level'), 2)}); coverage is the fraction "
        "of labelled test frames whose true progress lies inside the band.",
        "",
        "| scenario | coverage | mean width |",
        "|---|---|---|",
    ]
    for name, cell in (band.get("rows") or {}).items():
        lines.append(f"| {name} | {fmt(cell.get('coverage'))} | {fmt(cell.get('width'))} |")
    return lines


def _cost_table(cost: Mapping[str, Any]) -> list[str]:
    if not cost:
        return []
    sm = cost["stream_ms_per_frame"]
    lines = [
        "## Cost",
        "",
        f"Measured on {cost['hardware_string']}, {cost['frames_timed']} frames of one "
        f"demo, {cost['cameras']} cameras, {cost['experts']} experts.",
        "",
        "| figure | value |",
        "|---|---|",
        f"| embed, ms per image (one camera) | {fmt(cost['embed_ms_per_image'], 2)} |",
        f"| embed, ms per frame (all cameras) | {fmt(cost['embed_ms_per_frame'], 2)} |",
    ]
    if "align_ms_per_frame" in cost:
        lines.append(
            f"| align against all experts, ms per frame (median) | "
            f"{fmt(cost['align_ms_per_frame']['median'], 3)} |"
        )
        lines.append(f"| fuse, ms per frame (median) | {fmt(cost['fuse_ms_per_frame']['median'], 3)} |")
    memory = cost["peak_memory"]
    gpu = f", {fmt(memory['gpu_mb'], 0)} GPU" if "gpu_mb" in memory else ""
    lines += [
        f"| align + fuse (streaming), ms per frame, median / p95 | {fmt(sm['median'], 3)} / "
        f"{fmt(sm['p95'], 3)} |",
        f"| align + fuse (offline), ms per frame | {fmt(cost['offline_score_ms_per_frame'], 3)} |",
        f"| end to end, frames per second | {fmt(cost['fps_end_to_end'], 1)} |",
        f"| peak memory, MiB | {fmt(memory.get('rss_mb'), 0)} RSS{gpu} |",
    ]
    return lines


def _alignment_table(cells: Mapping[str, Mapping[str, Any]]) -> list[str]:
    if not cells:
        return []
    lines = [
        "",
        "align_kendall of each test demo against every expert (each camera to the same camera), by scenario; "
        "the ceiling is the same with the true progress (-: a progress that never changes, so no order "
        "to find):",
        "",
        "| scenario | align_kendall | ceiling | pairs |",
        "|---|---|---|---|",
    ]
    for name, c in cells.items():
        lines.append(f"| {name} | {fmt(c.get('value'))} | {fmt(c.get('ceiling'))} | {c.get('pairs')} |")
    return lines


def write_report(result: Mapping[str, Any], path: str | Path) -> Path:
    """``report.md``: one row per scenario (method beside the ``time`` baseline, verdict), the other
    baselines, the confidence band, the embedding metrics, the cost figures and the notes."""
    path = Path(path)
    rows = result["rows"]
    emb = result.get("embedding", {})
    sections = [
        _header(result),
        _scenario_table(rows),
        _cross_table(result.get("cross_verdicts") or {}),
        _baseline_table(rows, result["baselines"]),
        _band_table(result.get("band") or {}),
        ["## Off-track alarm", "", *alarm_table(result.get("alarm") or {})],
        ["## Embedding", "", "| metric | value |", "|---|---|"]
        + [f"| {k} | {fmt(emb.get(k))} |" for k in EMBEDDING_METRICS]
        + _alignment_table(emb.get("align_kendall_by_scenario") or {}),
        _cost_table(result.get("cost", {})),
    ]
    if result.get("notes"):
        sections.append(["## Notes", ""] + [f"- {n}" for n in result["notes"]])
    plots = [r.get("plot") for r in result.get("per_demo", []) if r.get("plot")]
    if plots:
        listed = [f"- [{Path(p).name}]({Path(p).name})" for p in plots[:10]]
        more = [f"- ... and {len(plots) - 10} more `progress_*.png`"] if len(plots) > 10 else []
        sections.append(["## Plots", ""] + listed + more)
    lines: list[str] = []
    for section in sections:
        if section:
            lines += ([""] if lines else []) + section
    atomic_write_text(path, "\n".join(lines) + "\n")
    return path

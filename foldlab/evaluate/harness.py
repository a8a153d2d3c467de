"""The evaluation harness: a checkpoint and a dataset in, the numbers of EVALUATION.md out.

>>> result = evaluate_checkpoint("runs/quickstart/checkpoints/last.ckpt", out="runs/quickstart/evaluation")
>>> result["rows"]["nominal"]["verdict"]["status"]
'pass'

Steps: open a :class:`foldlab.session.Session` (the embedder, the experts, the estimator), score every demo
of the test split against the experts, compute every progress metric for the method and for each trivial
baseline, summarise them per scenario with the verdicts of :mod:`foldlab.evaluate.verdicts`, add the
confidence band's coverage, the embedding metrics (:mod:`foldlab.evaluate.embedding`) and the cost figures
(:mod:`foldlab.evaluate.cost`), and write the files of :mod:`foldlab.evaluate.report`. Works on any dataset in
the DATA.md layout: metrics that need ``progress.csv`` (or sub-step labels) are switched off, with a note,
where the labels are missing.
"""

from __future__ import annotations

import datetime as _dt
import math
import time
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from foldlab.alarm import alarm_roc, session_alarm
from foldlab.data import Demo, DemoIndex
from foldlab.embed import Embedder
from foldlab.evaluate import baselines as _baselines
from foldlab.evaluate import metrics as M
from foldlab.evaluate.band import band_coverage, band_summary, pooled_band
from foldlab.evaluate.cost import cost_figures
from foldlab.evaluate.embedding import embedding_metrics
from foldlab.evaluate.metrics import GT_METRICS, PROGRESS_METRICS
from foldlab.evaluate.options import EvalOptions, EvaluationError
from foldlab.evaluate.plots import plot_demo
from foldlab.evaluate.report import ALL_ROW, safe_name, write_outputs, write_report
from foldlab.evaluate.verdicts import canonical_scenario, cross_verdicts, verdict
from foldlab.outputs import progress_bar
from foldlab.session import Session, load_index_for, open_session, session_for

__all__ = [
    "ALL_ROW",
    "PROGRESS_METRICS",
    "EvalOptions",
    "EvaluationError",
    "evaluate_after_fit",
    "evaluate_checkpoint",
    "evaluate_index",
    "evaluate_session",
    "load_index_for",
    "write_report",
]


def evaluate_checkpoint(
    ckpt: str | Path,
    data: str | Path | None = None,
    out: str | Path | None = None,
    *,
    device: str = "cpu",
    experts_file: str | Path | None = None,
    cache_dir: str | Path | None = None,
    options: EvalOptions | None = None,
    trust: bool | None = None,
    **option_kwargs: Any,
) -> dict[str, Any]:
    """Evaluate a checkpoint on a dataset; writes the outputs under ``out`` (default:
    ``<ckpt dir>/../evaluation``)
    and returns the ``metrics.json`` content. ``option_kwargs`` set :class:`EvalOptions` fields; the scoring
    fields not given are the ones the checkpoint's run was scored with (``foldlab fit``'s
    ``evaluate_args``)."""
    session = open_session(
        ckpt,
        data=data,
        experts_file=experts_file,
        device=device,
        cache_dir=cache_dir,
        options=options if options is not None else option_kwargs,
        progress_bar=options.progress_bar if options is not None else option_kwargs.get("progress_bar"),
        trust=trust,
        options_class=EvalOptions,
    )
    options = session.options
    if out is None:
        out = Path(ckpt).expanduser().resolve().parent.parent / "evaluation"
    return evaluate_session(session, out, options)


def evaluate_after_fit(trainer: Any, datamodule: Any, args: Mapping[str, Any]) -> dict[str, Any] | None:
    """``evaluate_after_fit: true`` in a fit config: score the test split with the best (else last)
    checkpoint, on the data module's own index (so drawn experts and splits are the run's), into
    ``<root_dir>/evaluation``."""
    args = dict(args)
    ckpt = None
    cb = getattr(trainer, "checkpoint_callback", None)
    for cand in (getattr(cb, "best_model_path", None), getattr(cb, "last_model_path", None)):
        if cand and Path(cand).is_file():
            ckpt = cand
            break
    if ckpt is None:
        warnings.warn(
            "evaluate_after_fit: no checkpoint was saved (add a ModelCheckpoint callback); skipped",
            RuntimeWarning,
            stacklevel=2,
        )
        return None
    out = args.pop("out", None) or Path(trainer.default_root_dir) / "evaluation"
    device = args.pop("device", "cpu")
    options = EvalOptions.from_mapping(args)  # before the model loads: a typo fails fast
    cache_dir = getattr(getattr(datamodule, "hparams", {}), "get", lambda *_: None)("cache_dir")
    # The run's own checkpoint: written by this process a moment ago, so it is trusted as it is.
    embedder = Embedder.from_checkpoint(ckpt, device=device, cache_dir=cache_dir, trust=True)
    index = getattr(datamodule, "index", None)
    if index is None:
        index = load_index_for(embedder, None)
    result = evaluate_index(embedder, index, out, options)
    print(f"evaluation written to {out} (report.md, metrics.json)")
    return result


def evaluate_index(
    embedder: Embedder, index: DemoIndex, out: str | Path, options: EvalOptions | None = None
) -> dict[str, Any]:
    """Evaluate ``embedder`` on ``index`` (a :class:`foldlab.data.DemoIndex`); the outputs go to ``out``."""
    options = options or EvalOptions()
    _test_demos(index, options)  # an empty or unknown split fails before the experts are embedded
    session = session_for(embedder, index, options, progress_bar_enabled=options.progress_bar)
    return evaluate_session(session, out, options)


def _test_demos(index: DemoIndex, options: EvalOptions) -> list[Demo]:
    if options.split not in index.splits:
        raise EvaluationError(f"unknown split {options.split!r}; the dataset has {', '.join(index.splits)}")
    demos = index.split(options.split)
    if not demos:
        raise EvaluationError(
            f"{index.root}: the {options.split} split is empty; nothing to evaluate "
            "(write splits.json or change the split fractions)"
        )
    return demos[: options.limit] if options.limit is not None else demos


@dataclass
class _Scored:
    """What the scoring loop produced."""

    per_demo: list[dict[str, Any]] = field(default_factory=list)
    embeddings: dict[str, np.ndarray] = field(default_factory=dict)
    predictions: dict[str, np.ndarray] = field(default_factory=dict)
    bands: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    off_track: dict[str, np.ndarray] = field(default_factory=dict)  # the alarm's flags per frame
    seconds: float = 0.0
    frames: int = 0


def _score(session: Session, demos: Sequence[Demo], bl: Mapping[str, Any], options: EvalOptions) -> _Scored:
    """The scoring loop: every demo's progress, band and metrics, the method's and each baseline's."""
    scored = _Scored()
    for demo in progress_bar(demos, f"score {options.split}", len(demos), options.progress_bar):
        emb = session.embedder.embed_demo(demo)
        t0 = time.perf_counter()
        details = session.estimator.score_details(emb)
        scored.seconds += time.perf_counter() - t0
        scored.frames += demo.num_frames
        pred = np.asarray(details.progress, dtype=np.float64)
        if pred.shape != (demo.num_frames,):
            raise EvaluationError(
                f"the progress estimator returned shape {pred.shape} for demo {demo.id} "
                f"of {demo.num_frames} frames"
            )
        scored.embeddings[demo.id] = emb
        scored.predictions[demo.id] = pred
        scored.bands[demo.id] = (details.lower, details.upper)
        true = demo.progress
        scenario = canonical_scenario((demo.meta or {}).get("scenario"))
        rec: dict[str, Any] = {
            "id": demo.id,
            "scenario": scenario,
            "frames": demo.num_frames,
            "fps": demo.fps,
            "labelled": true is not None,
            "method": M.progress_metrics(pred, true),
            "baselines": {
                name: M.progress_metrics(f(demo.num_frames, demo.id), true) for name, f in bl.items()
            },
            "band": band_coverage(true, details.lower, details.upper),
        }
        rec["pass"] = verdict(scenario, rec["method"], rec["baselines"]["time"]).passed
        scored.per_demo.append(rec)
    return scored


def _alarm(session: Session, demos: Sequence[Demo], scored: _Scored, options: EvalOptions) -> dict[str, Any]:
    """The off-track alarm calibrated on val, scored on ``demos``: ROC AUC and false-alarm rate."""
    if not options.alarm_rate:
        return {"note": "off-track alarm switched off (alarm_rate 0)"}
    alarm = session_alarm(session, options.alarm_rate)
    if alarm is None:
        return {"note": "no val demos to calibrate the off-track alarm on"}
    pairs = [(d, alarm.scores(scored.embeddings[d.id], d.fps)) for d in demos]
    scored.off_track.update((d.id, alarm.off_track(s)) for d, s in pairs)
    return alarm_roc(alarm, pairs)


def _label_notes(per_demo: Sequence[Mapping[str, Any]], split: str) -> tuple[int, list[str]]:
    labelled = sum(r["labelled"] for r in per_demo)
    if labelled == 0:
        return 0, [
            f"no progress.csv in the {split} split: {', '.join(GT_METRICS)}, probe_r2 and the "
            "verdicts that need them are switched off; voc is reported"
        ]
    if labelled < len(per_demo):
        return labelled, [
            f"{len(per_demo) - labelled} of {len(per_demo)} demos have no progress.csv; their "
            "ground-truth metrics are left out of the summaries"
        ]
    return labelled, []


def evaluate_session(session: Session, out: str | Path, options: EvalOptions | None = None) -> dict[str, Any]:
    """Evaluate an open session on its dataset's ``options.split`` and write the outputs to ``out``."""
    options = options or EvalOptions(**vars(session.options))
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    index = session.index
    if index is None:
        raise EvaluationError("an exported bundle has no dataset to evaluate on; evaluate its checkpoint")
    demos = _test_demos(index, options)
    notes: list[str] = []
    bl = _baselines.make_baselines([d.progress for d in index.split("train") if d.progress is not None])
    if "mean_curve" not in bl:
        notes.append("mean_curve baseline off: no training demo has progress.csv")
    scored = _score(session, demos, bl, options)
    labelled, label_notes = _label_notes(scored.per_demo, options.split)
    notes += label_notes
    rows = _rows(scored.per_demo, list(bl))
    means = {s: _means(r["method"]) for s, r in rows.items() if s != ALL_ROW}
    cross = {name: v.to_dict() for name, v in cross_verdicts(means).items()}
    embedding = embedding_metrics(session.embedder, index, demos, scored.embeddings, options, notes)
    alarm = _alarm(session, demos, scored, options)
    first = demos[0]
    cost = cost_figures(
        session, first, scored.embeddings[first.id], options.cost_frames, scored.seconds, scored.frames
    )
    if options.plots:
        shown = demos[: options.max_plots]
        plots = {
            d.id: str(
                plot_demo(
                    out / f"progress_{safe_name(d.id)}.png",
                    d,
                    scored.predictions[d.id],
                    n_points=options.plot_points,
                    band=scored.bands[d.id],
                    off_track=scored.off_track.get(d.id),
                )
            )
            for d in progress_bar(shown, "plots", len(shown), options.progress_bar)
        }
        for rec in scored.per_demo:
            rec["plot"] = plots.get(rec["id"])
    result = {
        "foldlab_evaluation": 1,
        "created": _dt.datetime.now().isoformat(timespec="seconds"),
        "checkpoint": session.embedder.info.to_dict(),
        "dataset": {
            "root": str(index.root),
            "cameras": list(index.cameras),
            "split": options.split,
            "demos": len(demos),
            "experts": list(index.experts),
            "labelled_demos": labelled,
        },
        "options": options.record(),
        "baselines": list(bl),
        "rows": rows,
        "cross_verdicts": cross,
        "band": band_summary(rows, session.estimator),
        "alarm": alarm,
        "embedding": embedding,
        "cost": cost,
        "notes": notes,
        "per_demo": scored.per_demo,
        "seconds": time.perf_counter() - started,
    }
    write_outputs(result, out, scored.predictions)
    return result


# ----------------------------------------------------------------------------------- summaries


def _summaries(records: Sequence[Mapping[str, float]]) -> dict[str, dict[str, float]]:
    keys = [k for k in PROGRESS_METRICS if any(k in r for r in records)]
    return {k: M.summarize([r.get(k, math.nan) for r in records], M.HIGHER_IS_BETTER[k]) for k in keys}


def _means(summary: Mapping[str, Mapping[str, float]]) -> dict[str, float]:
    return {k: v["mean"] for k, v in summary.items()}


def _rows(per_demo: list[dict[str, Any]], baseline_names: list[str]) -> dict[str, dict[str, Any]]:
    groups: dict[str, list[dict[str, Any]]] = {}
    for rec in per_demo:
        groups.setdefault(rec["scenario"], []).append(rec)
    order = sorted(groups, key=lambda s: (s != "nominal", s))
    if len(groups) > 1 or ALL_ROW not in groups:
        groups[ALL_ROW] = per_demo
        order.append(ALL_ROW)
    rows: dict[str, dict[str, Any]] = {}
    for scenario in order:
        recs = groups[scenario]
        method = _summaries([r["method"] for r in recs])
        base = {name: _summaries([r["baselines"][name] for r in recs]) for name in baseline_names}
        if scenario == ALL_ROW:
            v = {"status": "-", "rule": "none", "rule_text": "summary over every scenario", "reasons": []}
        else:
            v = verdict(scenario, _means(method), _means(base.get("time", {}))).to_dict()
        decided = [r["pass"] for r in recs if r["pass"] is not None]
        rows[scenario] = {
            "n": len(recs),
            "demos": [r["id"] for r in recs],
            "verdict": v,
            "demo_pass": f"{sum(decided)}/{len(decided)}" if decided else "-",
            "method": method,
            "baselines": base,
            "band": pooled_band([r["band"] for r in recs]),
        }
    return rows

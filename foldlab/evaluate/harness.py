"""The evaluation harness: a checkpoint and a dataset in, the numbers of EVALUATION.md out.

>>> result = evaluate_checkpoint("runs/quickstart/checkpoints/last.ckpt", out="runs/quickstart/evaluation")
>>> result["rows"]["nominal"]["verdict"]["status"]
'pass'

Steps: embed the experts and the demos of the test split (through :class:`foldlab.embed.Embedder`, cached),
score every demo against the experts (:class:`foldlab.progress.ProgressEstimator`), compute every
progress metric for the method and for each trivial baseline, summarise them per scenario with the verdicts
of :mod:`foldlab.evaluate.verdicts`, add the embedding metrics (TCC's) and the cost figures, and write
``metrics.json``, ``report.md``, ``per_demo.csv``, ``predictions.npz`` and ``progress_<demo>.png``. Works on any dataset in the
DATA.md layout: metrics that need ``progress.csv`` (or sub-step labels) are switched off, with a note, where
the labels are missing.
"""

from __future__ import annotations

import csv
import datetime as _dt
import json
import math
import time
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from foldlab.errors import FoldlabError
from foldlab.evaluate import baselines as _baselines
from foldlab.evaluate import metrics as M
from foldlab.evaluate.cost import (
    hardware,
    hardware_string,
    latency_summary,
    peak_memory_mb,
    split_stream_time,
)
from foldlab.evaluate.verdicts import RULE_TEXT, canonical_scenario, rule_for, verdict

__all__ = [
    "EvalOptions",
    "EvaluationError",
    "evaluate_after_fit",
    "evaluate_checkpoint",
    "evaluate_index",
    "load_index_for",
    "write_report",
]

PROGRESS_METRICS = ("spearman", "kendall", "mae", "final_err", "voc", "rise_after_progress", "drop_from_peak")
GT_METRICS = ("spearman", "kendall", "mae", "final_err", "rise_after_progress")
ALL_ROW = "all"


class EvaluationError(FoldlabError):
    """An evaluation that cannot run as asked (no test demos, no experts, bad option)."""


@dataclass
class EvalOptions:
    """How the demos are scored; every field is recorded in ``metrics.json``.

    aligner / fusion: ``ALIGNERS`` / ``FUSIONS`` specs (name, mapping or class_path), as the progress API takes.
    max_step: the aligner's bounded step (paper: 10); ``None`` keeps the aligner's default.
    cameras: multi-camera fusion (``mean``, ``concat``, ``per_camera``); coordinate: expert progress coordinate.
    split: which split is scored (``test``). limit: score at most this many demos (quick looks).
    plots: write ``progress_<demo>.png`` for at most ``max_plots`` demos.
    probe_demos: train demos embedded for ``probe_r2``/``phase_acc`` (a seeded sample; 0 switches them off).
    pairs: demo pairs sampled for ``align_kendall``/``cycle_consistency``.
    cost_frames: frames of the first demo timed for the cost figures.
    """

    aligner: Any = "progress_dtw"
    fusion: Any = "paper"
    max_step: int | None = None
    cameras: str = "mean"
    coordinate: str = "time"
    split: str = "test"
    limit: int | None = None
    plots: bool = True
    max_plots: int = 60
    plot_points: int = 5
    probe_demos: int = 20
    pairs: int = 100
    cost_frames: int = 100
    seed: int = 0
    progress_bar: bool | None = None  # None: shown on a terminal only

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> EvalOptions:
        """Options from a config mapping (``evaluate_args``); an unknown key is an error naming the accepted ones."""
        from dataclasses import fields

        names = [f.name for f in fields(cls)]
        unknown = sorted(set(values) - set(names))
        if unknown:
            raise EvaluationError(f"evaluation option(s) {', '.join(unknown)} not known; accepted: {', '.join(names)}")
        return cls(**{k: v for k, v in values.items() if v is not None})

    def aligner_spec(self) -> Any:
        spec = self.aligner
        if self.max_step is None:
            return spec
        if isinstance(spec, str):
            return {"name": spec, "max_step": int(self.max_step)}
        if isinstance(spec, Mapping):
            spec = dict(spec)
            if "class_path" in spec:
                spec["init_args"] = {**dict(spec.get("init_args") or {}), "max_step": int(self.max_step)}
            else:
                spec["max_step"] = int(self.max_step)
            return spec
        raise EvaluationError(f"max_step={self.max_step} cannot be applied to an aligner object {spec!r}; "
                              "set it on the aligner itself")

    def record(self) -> dict[str, Any]:
        d = asdict(self)
        d["aligner"] = _jsonable(self.aligner_spec())
        d["fusion"] = _jsonable(self.fusion)
        return d


# ----------------------------------------------------------------------------------- loading


def load_index_for(embedder: Any, data: str | Path | None = None, experts_file: str | Path | None = None) -> Any:
    """The dataset a checkpoint is evaluated on: ``data`` or the training root recorded in the checkpoint,
    read with the training run's split seed and fractions (so the drawn experts and test split are the same)."""
    from foldlab.data import load_dataset

    dm = dict(getattr(embedder.info, "datamodule", {}) or {})
    root = data if data is not None else dm.get("root")
    if root is None:
        raise EvaluationError("the checkpoint does not record its dataset root; pass --data DIR")
    root = Path(root).expanduser()
    if not root.exists():
        hint = "" if data is not None else " (the root recorded in the checkpoint)"
        raise EvaluationError(f"{root}: dataset folder not found{hint}; pass --data DIR (DATA.md layout)")
    kwargs: dict[str, Any] = {}
    for key in ("fps", "seed", "expert_fraction", "layout"):
        if dm.get(key) is not None:
            kwargs[key] = dm[key]
    if dm.get("split_fractions") is not None:
        kwargs["split_fractions"] = tuple(dm["split_fractions"])
    index = load_dataset(root, **kwargs)
    if experts_file is not None:
        index.experts = _read_experts(Path(experts_file), index)
    else:
        # The experts the training run used, when its data module recorded them and they are in this dataset.
        recorded = (getattr(embedder.info, "datamodule_state", {}) or {}).get("experts")
        if recorded and all(i in index.demos for i in recorded):
            index.experts = [str(i) for i in recorded]
    return index


def _read_experts(path: Path, index: Any) -> list[str]:
    if not path.is_file():
        raise EvaluationError(f"{path}: experts file not found")
    from foldlab.data import read_id_list

    ids = read_id_list(path)
    unknown = [i for i in ids if i not in index.demos]
    if unknown:
        raise EvaluationError(f"{path}: expert ids not in the dataset {index.root}: {', '.join(unknown[:5])}")
    if not ids:
        raise EvaluationError(f"{path}: lists no expert ids")
    return ids


def build_estimator(
    expert_embeddings: Sequence[np.ndarray], options: EvalOptions, experts: Sequence[Any] = ()
) -> Any:
    """A ``ProgressEstimator`` over the experts' (V, M, d) embeddings with the options' aligner and fusion.

    ``coordinate: expert_labels`` labels each expert frame with that expert's own ``progress.csv`` (a few
    labelled expert demos instead of none); ``experts`` are then the expert demos, in the same order.
    """
    from foldlab.progress import ProgressEstimator

    coordinate: Any = options.coordinate
    if coordinate == "expert_labels":
        missing = [d.id for d in experts if d.progress is None]
        if missing or len(experts) != len(expert_embeddings):
            raise EvaluationError(
                f"coordinate expert_labels needs a progress.csv for every expert; missing for: "
                f"{', '.join(missing) or '(experts not given)'}. Use coordinate time, arc_length or consensus"
            )
        coordinate = [np.asarray(d.progress, dtype=np.float64) for d in experts]
    return ProgressEstimator(
        list(expert_embeddings),
        aligner=options.aligner_spec(),
        fusion=options.fusion,
        cameras=options.cameras,
        coordinate=coordinate,
    )


def _bar(iterable: Any, desc: str, total: int | None, enabled: bool | None) -> Any:
    from tqdm.auto import tqdm

    return tqdm(iterable, desc=desc, total=total, disable=None if enabled is None else not enabled,
                leave=False, dynamic_ncols=True)


# ----------------------------------------------------------------------------------- evaluation


def evaluate_checkpoint(
    ckpt: str | Path,
    data: str | Path | None = None,
    out: str | Path | None = None,
    *,
    device: str = "cpu",
    experts_file: str | Path | None = None,
    cache_dir: str | Path | None = None,
    options: EvalOptions | None = None,
    **option_kwargs: Any,
) -> dict[str, Any]:
    """Evaluate a checkpoint on a dataset; writes the outputs under ``out`` (default: ``<ckpt dir>/../evaluation``)
    and returns the ``metrics.json`` content. ``option_kwargs`` set :class:`EvalOptions` fields."""
    from foldlab.embed import Embedder

    options = options or EvalOptions.from_mapping(option_kwargs)
    embedder = Embedder.from_checkpoint(ckpt, device=device, cache_dir=cache_dir)
    index = load_index_for(embedder, data, experts_file)
    if out is None:
        out = Path(ckpt).expanduser().resolve().parent.parent / "evaluation"
    return evaluate_index(embedder, index, out, options)


def evaluate_after_fit(trainer: Any, datamodule: Any, args: Mapping[str, Any]) -> dict[str, Any] | None:
    """``evaluate_after_fit: true`` in a fit config: score the test split with the best (else last) checkpoint,
    on the data module's own index (so drawn experts and splits are the run's), into ``<root_dir>/evaluation``."""
    from foldlab.embed import Embedder

    args = dict(args)
    ckpt = None
    cb = getattr(trainer, "checkpoint_callback", None)
    for cand in (getattr(cb, "best_model_path", None), getattr(cb, "last_model_path", None)):
        if cand and Path(cand).is_file():
            ckpt = cand
            break
    if ckpt is None:
        warnings.warn("evaluate_after_fit: no checkpoint was saved (add a ModelCheckpoint callback); skipped",
                      RuntimeWarning, stacklevel=2)
        return None
    out = args.pop("out", None) or Path(trainer.default_root_dir) / "evaluation"
    device = args.pop("device", "cpu")
    options = EvalOptions.from_mapping(args)  # before the model loads: a typo fails fast
    cache_dir = getattr(getattr(datamodule, "hparams", {}), "get", lambda *_: None)("cache_dir")
    embedder = Embedder.from_checkpoint(ckpt, device=device, cache_dir=cache_dir)
    index = getattr(datamodule, "index", None)
    if index is None:
        index = load_index_for(embedder, None)
    result = evaluate_index(embedder, index, out, options)
    print(f"evaluation written to {out} (report.md, metrics.json)")
    return result


def evaluate_index(embedder: Any, index: Any, out: str | Path, options: EvalOptions | None = None) -> dict[str, Any]:
    """Evaluate ``embedder`` on ``index`` (a :class:`foldlab.data.DemoIndex`) and write the outputs to ``out``."""
    options = options or EvalOptions()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    notes: list[str] = []
    started = time.perf_counter()

    if options.split not in index.splits:
        raise EvaluationError(f"unknown split {options.split!r}; the dataset has {', '.join(index.splits)}")
    demos = index.split(options.split)
    if not demos:
        raise EvaluationError(f"{index.root}: the {options.split} split is empty; nothing to evaluate "
                              "(write splits.json or change the split fractions)")
    if options.limit is not None:
        demos = demos[: options.limit]
    experts = index.expert_demos()
    if not experts:
        raise EvaluationError(f"{index.root}: no expert demos (write experts.txt, or keep expert_fraction > 0)")
    embedder.check_cameras(list(index.cameras), what=f"dataset {index.root}")

    expert_embs = [embedder.embed_demo(d) for d in _bar(experts, "embed experts", len(experts), options.progress_bar)]
    estimator = build_estimator(expert_embs, options, experts)

    train_progress = [d.progress for d in index.split("train") if d.progress is not None]
    bl = _baselines.make_baselines(train_progress)
    if "mean_curve" not in bl:
        notes.append("mean_curve baseline off: no training demo has progress.csv")

    per_demo: list[dict[str, Any]] = []
    embeddings: dict[str, np.ndarray] = {}
    predictions: dict[str, np.ndarray] = {}
    score_s = 0.0
    frames_scored = 0
    for demo in _bar(demos, f"score {options.split}", len(demos), options.progress_bar):
        emb = embedder.embed_demo(demo)
        t0 = time.perf_counter()
        pred = np.asarray(estimator.score(emb), dtype=np.float64)
        score_s += time.perf_counter() - t0
        frames_scored += demo.num_frames
        if pred.shape != (demo.num_frames,):
            raise EvaluationError(f"the progress estimator returned shape {pred.shape} for demo {demo.id} "
                                  f"of {demo.num_frames} frames")
        embeddings[demo.id] = emb
        predictions[demo.id] = pred
        true = demo.progress
        scenario = canonical_scenario((demo.meta or {}).get("scenario"))
        rec: dict[str, Any] = {
            "id": demo.id,
            "scenario": scenario,
            "frames": demo.num_frames,
            "fps": demo.fps,
            "labelled": true is not None,
            "method": M.progress_metrics(pred, true),
            "baselines": {name: M.progress_metrics(f(demo.num_frames, demo.id), true) for name, f in bl.items()},
        }
        rec["pass"] = verdict(scenario, rec["method"], rec["baselines"]["time"]).passed
        per_demo.append(rec)

    labelled = sum(r["labelled"] for r in per_demo)
    if labelled == 0:
        notes.append(f"no progress.csv in the {options.split} split: {', '.join(GT_METRICS)}, probe_r2 and the "
                     "verdicts that need them are switched off; voc is reported")
    elif labelled < len(per_demo):
        notes.append(f"{len(per_demo) - labelled} of {len(per_demo)} demos have no progress.csv; their "
                     "ground-truth metrics are left out of the summaries")

    rows = _rows(per_demo, list(bl))
    embedding = _embedding_metrics(embedder, index, demos, embeddings, options, notes)
    cost = _cost(embedder, estimator, demos[0], embeddings[demos[0].id], options, score_s, frames_scored)

    plots: dict[str, str] = {}
    if options.plots:
        for demo in _bar(demos[: options.max_plots], "plots", min(len(demos), options.max_plots),
                         options.progress_bar):
            plots[demo.id] = str(_plot_demo(out, demo, predictions[demo.id], options))
        for rec in per_demo:
            rec["plot"] = plots.get(rec["id"])

    result = {
        "foldlab_evaluation": 1,
        "created": _dt.datetime.now().isoformat(timespec="seconds"),
        "checkpoint": embedder.info.to_dict(),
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
        "embedding": embedding,
        "cost": cost,
        "notes": notes,
        "per_demo": per_demo,
        "seconds": time.perf_counter() - started,
    }
    (out / "metrics.json").write_text(json.dumps(_jsonable(result), indent=2))
    _write_per_demo_csv(out / "per_demo.csv", per_demo, list(bl))
    # The predicted curves themselves, so that any metric can be recomputed (or a new one added) later.
    np.savez_compressed(out / "predictions.npz", **{_safe_name(k): v for k, v in predictions.items()})
    write_report(result, out / "report.md")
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
        }
    return rows


# ----------------------------------------------------------------------------------- embedding metrics


def _frames_by_camera(embs: Sequence[np.ndarray], v: int) -> list[np.ndarray]:
    return [e[v] for e in embs]


def _embedding_metrics(
    embedder: Any, index: Any, demos: Sequence[Any], embeddings: Mapping[str, np.ndarray],
    options: EvalOptions, notes: list[str],
) -> dict[str, Any]:
    embs = [embeddings[d.id] for d in demos]
    V = embs[0].shape[0]
    out: dict[str, Any] = {}
    if len(embs) >= 2:
        # Per camera (TCC aligns single views), then the mean over cameras.
        out["align_kendall"] = float(np.nanmean(
            [M.align_kendall_pairs(_frames_by_camera(embs, v), options.pairs, options.seed) for v in range(V)]))
        out["cycle_consistency"] = float(np.nanmean(
            [M.cycle_consistency_pairs(_frames_by_camera(embs, v), options.pairs, options.seed) for v in range(V)]))
    else:
        notes.append("align_kendall and cycle_consistency need at least two demos; off")
    test_labelled = [d for d in demos if d.progress is not None]
    train = [d for d in index.split("train") if d.progress is not None]
    if options.probe_demos <= 0:
        notes.append("probe_r2 and phase_acc off (probe_demos=0)")
        return out
    if not test_labelled or not train:
        notes.append("probe_r2 off: needs progress.csv on train and test demos")
        return out
    rng = np.random.default_rng(options.seed)
    if len(train) > options.probe_demos:
        train = [train[i] for i in sorted(rng.choice(len(train), options.probe_demos, replace=False))]
    train_embs = {d.id: embedder.embed_demo(d) for d in _bar(train, "embed probe demos", len(train),
                                                              options.progress_bar)}

    def stack(ds: Sequence[Any], table: Mapping[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        # Every camera's frames are samples with the demo's labels.
        x = np.concatenate([table[d.id].reshape(-1, table[d.id].shape[-1]) for d in ds])
        y = np.concatenate([np.tile(d.progress, table[d.id].shape[0]) for d in ds])
        return x, y

    xtr, ytr = stack(train, train_embs)
    xte, yte = stack(test_labelled, embeddings)
    out["probe_r2"] = M.probe_r2(xtr, ytr, xte, yte)
    out["probe_demos"] = len(train)
    train_ph = [d for d in train if d.phase is not None]
    test_ph = [d for d in test_labelled if d.phase is not None]
    if train_ph and test_ph:
        xtr = np.concatenate([train_embs[d.id].reshape(-1, train_embs[d.id].shape[-1]) for d in train_ph])
        ltr = np.concatenate([np.tile(np.asarray(d.phase), train_embs[d.id].shape[0]) for d in train_ph])
        xte = np.concatenate([embeddings[d.id].reshape(-1, embeddings[d.id].shape[-1]) for d in test_ph])
        lte = np.concatenate([np.tile(np.asarray(d.phase), embeddings[d.id].shape[0]) for d in test_ph])
        out["phase_acc"] = M.phase_acc(xtr, ltr, xte, lte, seed=options.seed)
    else:
        notes.append("phase_acc off: no sub-step labels (progress.csv has no phase column)")
    return out


# ----------------------------------------------------------------------------------- cost


def _cost(
    embedder: Any, estimator: Any, demo: Any, emb: np.ndarray, options: EvalOptions,
    score_s: float, frames_scored: int,
) -> dict[str, Any]:
    from foldlab.data import read_demo_frames

    n = min(demo.num_frames, options.cost_frames)
    frames = read_demo_frames(demo, size=embedder.image_size)[:, :n]
    V = frames.shape[0]
    embedder.embed_frames(frames[:, : min(n, 4)])  # warm-up: first calls pay allocation and kernel selection
    t0 = time.perf_counter()
    embedder.embed_frames(frames)
    embed_ms_frame = 1000.0 * (time.perf_counter() - t0) / n
    stream = estimator.stream()
    align_ms: list[float] = []
    fuse_ms: list[float] = []
    total_ms: list[float] = []
    for t in range(n):
        t0 = time.perf_counter()
        stream.update(emb[:, t])
        total = time.perf_counter() - t0
        total_ms.append(1000.0 * total)
        split = split_stream_time(stream, total)
        if split is not None:
            align_ms.append(1000.0 * split[0])
            fuse_ms.append(1000.0 * split[1])
    stream_ms = float(np.median(total_ms)) if total_ms else math.nan
    out = {
        "frames_timed": n,
        "cameras": V,
        "experts": len(getattr(estimator, "experts", []) or []),
        "embed_ms_per_image": embed_ms_frame / V,
        "embed_ms_per_frame": embed_ms_frame,
        "stream_ms_per_frame": latency_summary(total_ms),
        "offline_score_ms_per_frame": 1000.0 * score_s / max(1, frames_scored),
        "fps_end_to_end": 1000.0 / (embed_ms_frame + stream_ms) if stream_ms == stream_ms else math.nan,
        "peak_memory": peak_memory_mb(str(embedder.device)),
        "hardware": hardware(str(embedder.device)),
        "hardware_string": hardware_string(str(embedder.device)),
    }
    if align_ms:
        out["align_ms_per_frame"] = latency_summary(align_ms)
        out["fuse_ms_per_frame"] = latency_summary(fuse_ms)
    return out


# ----------------------------------------------------------------------------------- outputs


def _plot_demo(out: Path, demo: Any, pred: np.ndarray, options: EvalOptions) -> Path:
    from foldlab.data import read_frames
    from foldlab.evaluate.plots import choose_points, plot_progress

    points = choose_points(pred, options.plot_points)
    cam = next(iter(demo.cameras))
    thumbs = read_frames(demo.cameras[cam], indices=points)
    frames = np.zeros((demo.num_frames, *thumbs.shape[1:]), np.uint8)
    frames[points] = thumbs  # only the shown frames are decoded
    scenario = (demo.meta or {}).get("scenario")
    return plot_progress(
        out / f"progress_{_safe_name(demo.id)}.png",
        pred,
        demo.progress,
        baselines={"time": _baselines.time(demo.num_frames)},
        frames=frames,
        points=points,
        fps=demo.fps,
        title=f"{demo.id}" + (f" ({scenario})" if scenario else "") + f", camera {cam}",
    )


def _safe_name(name: str) -> str:
    import re

    return re.sub(r"[^A-Za-z0-9._-]", "_", name)


def _write_per_demo_csv(path: Path, per_demo: Sequence[Mapping[str, Any]], baseline_names: Sequence[str]) -> None:
    cols = ["id", "scenario", "frames", "pass"]
    cols += [f"method_{k}" for k in PROGRESS_METRICS]
    cols += [f"{b}_{k}" for b in baseline_names for k in ("spearman", "mae", "final_err")]
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(cols)
        for r in per_demo:
            row = [r["id"], r["scenario"], r["frames"], "" if r["pass"] is None else int(r["pass"])]
            row += [_fmt(r["method"].get(k)) for k in PROGRESS_METRICS]
            row += [_fmt(r["baselines"][b].get(k)) for b in baseline_names for k in ("spearman", "mae", "final_err")]
            w.writerow(row)


def _fmt(v: Any, digits: int = 3) -> str:
    if v is None:
        return "-"
    try:
        f = float(v)
    except (TypeError, ValueError):
        return str(v)
    return "-" if not math.isfinite(f) else f"{f:.{digits}f}"


def _cell(row: Mapping[str, Any], who: str, metric: str) -> str:
    table = row["method"] if who == "method" else row["baselines"].get(who, {})
    s = table.get(metric)
    return _fmt(s["mean"]) if s else "-"


def write_report(result: Mapping[str, Any], path: str | Path) -> Path:
    """``report.md``: one row per scenario (method beside the ``time`` baseline, verdict), the other
    baselines, the embedding metrics, the cost figures and the notes."""
    path = Path(path)
    ck, ds, op = result["checkpoint"], result["dataset"], result["options"]
    if ck.get("checkpoint"):
        source = (f"- checkpoint: `{ck['checkpoint']}` (global step {ck.get('global_step')}, sha256 "
                  f"{str(ck.get('sha256'))[:12]}, {ck.get('weights_checked')} tensors checked against the file)")
    else:
        source = "- model: in memory (no checkpoint file)"
    lines = [
        "# foldlab evaluation",
        "",
        source,
        f"- dataset: `{ds['root']}`, split `{ds['split']}`, {ds['demos']} demos ({ds['labelled_demos']} labelled), "
        f"cameras {', '.join(ds['cameras'])}, {len(ds['experts'])} experts",
        f"- aligner `{json.dumps(op['aligner'])}`, fusion `{json.dumps(op['fusion'])}`, cameras `{op['cameras']}`, "
        f"coordinate `{op['coordinate']}`",
        f"- written {result['created']}",
        "",
        "## Progress by scenario",
        "",
        "Mean over the scenario's demos; each metric shows foldlab / the `time` baseline. "
        "Verdicts follow EVALUATION.md (rule below the table); `pass` counts demos passing on their own.",
        "",
        "| scenario | n | spearman | kendall | mae | final_err | voc | rise after progress | drop from peak "
        "| verdict | demos pass |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    rows = result["rows"]
    for name, row in rows.items():
        cells = [f"{_cell(row, 'method', m)} / {_cell(row, 'time', m)}"
                 for m in ("spearman", "kendall", "mae", "final_err", "voc", "rise_after_progress", "drop_from_peak")]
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

    names = result["baselines"]
    lines += ["", "## Every baseline", "", "spearman / mae (mean over demos); the 10th percentile of foldlab's "
              "spearman shows the bad demos.", "",
              "| scenario | foldlab | foldlab p10 spearman | " + " | ".join(names) + " |",
              "|---|---|---|" + "---|" * len(names)]
    for name, row in rows.items():
        p10 = row["method"].get("spearman", {}).get("worst")
        cells = [f"{_cell(row, b, 'spearman')} / {_cell(row, b, 'mae')}" for b in names]
        lines.append(f"| {name} | {_cell(row, 'method', 'spearman')} / {_cell(row, 'method', 'mae')} | {_fmt(p10)} | "
                     + " | ".join(cells) + " |")

    emb = result.get("embedding", {})
    lines += ["", "## Embedding", "", "| metric | value |", "|---|---|"]
    for k in ("align_kendall", "cycle_consistency", "probe_r2", "phase_acc"):
        lines.append(f"| {k} | {_fmt(emb.get(k))} |")

    cost = result.get("cost", {})
    if cost:
        sm = cost["stream_ms_per_frame"]
        lines += ["", "## Cost", "", f"Measured on {cost['hardware_string']}, {cost['frames_timed']} frames of one "
                  f"demo, {cost['cameras']} cameras, {cost['experts']} experts.", "",
                  "| figure | value |", "|---|---|",
                  f"| embed, ms per image (one camera) | {_fmt(cost['embed_ms_per_image'], 2)} |",
                  f"| embed, ms per frame (all cameras) | {_fmt(cost['embed_ms_per_frame'], 2)} |"]
        if "align_ms_per_frame" in cost:
            lines.append(f"| align against all experts, ms per frame (median) | "
                         f"{_fmt(cost['align_ms_per_frame']['median'], 3)} |")
            lines.append(f"| fuse, ms per frame (median) | {_fmt(cost['fuse_ms_per_frame']['median'], 3)} |")
        lines += [
            f"| align + fuse (streaming), ms per frame, median / p95 | {_fmt(sm['median'], 3)} / {_fmt(sm['p95'], 3)} |",
            f"| align + fuse (offline), ms per frame | {_fmt(cost['offline_score_ms_per_frame'], 3)} |",
            f"| end to end, frames per second | {_fmt(cost['fps_end_to_end'], 1)} |",
            f"| peak memory, MiB | {_fmt(cost['peak_memory'].get('rss_mb'), 0)} RSS"
            + (f", {_fmt(cost['peak_memory']['gpu_mb'], 0)} GPU" if "gpu_mb" in cost["peak_memory"] else "") + " |",
        ]
    if result.get("notes"):
        lines += ["", "## Notes", ""] + [f"- {n}" for n in result["notes"]]
    plots = [r.get("plot") for r in result.get("per_demo", []) if r.get("plot")]
    if plots:
        lines += ["", "## Plots", ""] + [f"- [{Path(p).name}]({Path(p).name})" for p in plots[:10]]
        if len(plots) > 10:
            lines.append(f"- ... and {len(plots) - 10} more `progress_*.png`")
    path.write_text("\n".join(lines) + "\n")
    return path


def _jsonable(obj: Any) -> Any:
    """NaN/inf -> None (strict JSON), numpy scalars/arrays -> Python, Paths -> str."""
    if isinstance(obj, Mapping):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        return _jsonable(obj.item())
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, Path):
        return str(obj)
    if obj is None or isinstance(obj, str | int | bool):
        return obj
    return repr(obj)


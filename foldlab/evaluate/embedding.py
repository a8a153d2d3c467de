"""The embedding metrics of an evaluation: TCC's ``align_kendall`` / ``cycle_consistency`` on the test demos'
embeddings, and the linear probes ``probe_r2`` / ``phase_acc`` fitted on a sample of labelled train demos.

``align_kendall_ceiling`` is ``align_kendall`` of a perfect embedding, the true progress itself, on the same
demos and pairs: a test split with demos that fold and unfold, pause or never progress caps the figure well
below 1 (0.85 on the default set's test split), and the ceiling says how much of that an embedding reaches.

``align_kendall_by_scenario`` says where the figure is lost: each test demo aligned (TCC's nearest neighbours,
each camera to the same camera) to every expert, averaged per scenario, beside the same with the true progress
(the scenario's ceiling; ``None`` where a demo's progress never changes, as on an empty table, so that
alignment is undefined). The experts are the demos progress is read against, so this is the alignment that
matters to the metric; the overall ``align_kendall`` pairs test demos with each other."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from foldlab.data import Demo, DemoIndex
from foldlab.embed import Embedder
from foldlab.evaluate import metrics as M
from foldlab.evaluate.options import EvalOptions
from foldlab.evaluate.verdicts import canonical_scenario
from foldlab.outputs import progress_bar

__all__ = ["embedding_metrics"]


def _per_camera(embs: Sequence[np.ndarray], fn: Any, options: EvalOptions) -> float:
    # TCC aligns single views: each camera on its own, then the mean over cameras.
    return float(
        np.nanmean([fn([e[v] for e in embs], options.pairs, options.seed) for v in range(embs[0].shape[0])])
    )


def _samples(
    demos: Sequence[Demo], table: Mapping[str, np.ndarray], labels: str
) -> tuple[np.ndarray, np.ndarray]:
    # Every camera's frames are samples with the demo's labels (its progress or its phases).
    x = np.concatenate([table[d.id].reshape(-1, table[d.id].shape[-1]) for d in demos])
    y = np.concatenate([np.tile(np.asarray(getattr(d, labels)), table[d.id].shape[0]) for d in demos])
    return x, y


def _against_experts(
    embedder: Embedder, index: DemoIndex, demos: Sequence[Demo], embeddings: Mapping[str, np.ndarray]
) -> dict[str, dict[str, Any]]:
    """``align_kendall`` of each test demo to each expert, per scenario: ``value`` (the embedding's),
    ``ceiling`` (the true progress's; None without labels or where it never changes) and ``pairs``."""
    experts = [index.demos[i] for i in index.experts if i in index.demos]
    if not experts:
        return {}
    expert_embs = {e.id: embedder.embed_demo(e) for e in experts}  # cached: the session embedded them
    cells: dict[str, dict[str, list[float]]] = {}
    for d in demos:
        scenario = canonical_scenario((d.meta or {}).get("scenario"))
        cell = cells.setdefault(scenario, {"value": [], "ceiling": []})
        for e in experts:
            if e.id == d.id:
                continue
            x, y = embeddings[d.id], expert_embs[e.id]
            tau = _mean([M.align_kendall(x[v], y[v]) for v in range(len(x))])  # each camera to the same one
            cell["value"].append(math.nan if tau is None else tau)
            if d.progress is not None and e.progress is not None:
                truth = (np.asarray(p, dtype=np.float64)[:, None] for p in (d.progress, e.progress))
                cell["ceiling"].append(M.align_kendall(*truth))
    return {name: {"value": _mean(c["value"]), "ceiling": _mean(c["ceiling"]), "pairs": len(c["value"])}
            for name, c in sorted(cells.items())}


def _mean(values: Sequence[float]) -> float | None:
    finite = [v for v in values if np.isfinite(v)]
    return float(np.mean(finite)) if finite else None


def embedding_metrics(
    embedder: Embedder,
    index: DemoIndex,
    demos: Sequence[Demo],
    embeddings: Mapping[str, np.ndarray],
    options: EvalOptions,
    notes: list[str],
) -> dict[str, Any]:
    """The embedding metrics that the data allows; what is switched off is said in ``notes``."""
    embs = [embeddings[d.id] for d in demos]
    out: dict[str, Any] = {}
    if len(embs) >= 2:
        out["align_kendall"] = _per_camera(embs, M.align_kendall_pairs, options)
        out["cycle_consistency"] = _per_camera(embs, M.cycle_consistency_pairs, options)
        if all(d.progress is not None for d in demos):  # progress.csv only scores: it embeds nothing
            truth = [np.asarray(d.progress, dtype=np.float64)[:, None] for d in demos]
            out["align_kendall_ceiling"] = M.align_kendall_pairs(truth, options.pairs, options.seed)
    else:
        notes.append("align_kendall and cycle_consistency need at least two demos; off")
    by_scenario = _against_experts(embedder, index, demos, embeddings)
    if by_scenario:
        out["align_kendall_by_scenario"] = by_scenario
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
    bar = progress_bar(train, "embed probe demos", len(train), options.progress_bar)
    train_embs = {d.id: embedder.embed_demo(d) for d in bar}
    xtr, ytr = _samples(train, train_embs, "progress")
    xte, yte = _samples(test_labelled, embeddings, "progress")
    out["probe_r2"] = M.probe_r2(xtr, ytr, xte, yte)
    out["probe_demos"] = len(train)
    train_ph = [d for d in train if d.phase is not None]
    test_ph = [d for d in test_labelled if d.phase is not None]
    if train_ph and test_ph:
        xtr, ltr = _samples(train_ph, train_embs, "phase")
        xte, lte = _samples(test_ph, embeddings, "phase")
        out["phase_acc"] = M.phase_acc(xtr, ltr, xte, lte, seed=options.seed)
    else:
        notes.append("phase_acc off: no sub-step labels (progress.csv has no phase column)")
    return out

"""Compare expert progress coordinates on trained checkpoints (issue 11.2), over several checkpoints.

    python benchmarks/coordinates_eval.py --data DIR --ckpt A.ckpt --ckpt B.ckpt \\
        --coordinates time consensus arc_length_floor consensus_arc --experts clean paused

For every checkpoint, expert set and coordinate, the test split is scored by the evaluation harness
(``evaluate_index``, the quickstart's aligner ``progress_dtw`` with ``max_step`` 3 and the paper's fusion;
plots, probes and most embedding pairs off, since only progress is compared). The embeddings are computed
once per checkpoint (the embedder's cache). Printed per row: verdicts passed (of the scenarios with a rule),
demos passed, mean mae over all demos, nominal and speed mae, fake_fold and random_motion rise, and
``label_err``: the mean |coordinate - progress.csv| over the experts' frames. ``progress.csv`` is read only
to score (label_err and the harness's metrics); no coordinate sees it.

Expert sets: ``clean`` (the dataset's experts.txt: clean one-go demos) and ``paused``: the first
``--n-experts``
nominal train demos that are *not* clean (pauses, speed jitter): the case the coordinate is meant for.
A name ``NAME:key=value,...`` builds the coordinate ``NAME`` with those keyword arguments (e.g.
``arc_length_floor:quantile=0.5,smooth=1``). Prints the CPU model; no timing is measured.
"""

from __future__ import annotations

import argparse
import functools
import json
import platform
import statistics
import subprocess
import sys
from pathlib import Path

import numpy as np


def _cpu() -> str:
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, check=False).stdout
        return next(
            (ln.split(":", 1)[1].strip() for ln in out.splitlines() if ln.startswith("Model name")), "?"
        )
    except OSError:
        return platform.processor() or "?"


def _register(spec: str) -> str:
    """Register ``NAME:key=value,...`` as a coordinate (a partial of NAME) and return its name."""
    from foldlab.coordinates import COORDINATES

    if ":" not in spec:
        return spec
    base, args = spec.split(":", 1)
    kwargs = {}
    for kv in args.split(","):
        key, value = kv.split("=")
        kwargs[key] = int(value) if value.lstrip("-").isdigit() else float(value)
    COORDINATES[spec] = functools.partial(COORDINATES[base], **kwargs)
    return spec


def _paused_experts(index, n: int) -> list[str]:
    ids = []
    for d in index.split("train"):
        meta = d.meta or {}
        if meta.get("scenario", "nominal") == "nominal" and not meta.get("clean", False):
            ids.append(d.id)
    return sorted(ids)[:n]


def _label_err(embedder, index, coordinate: str) -> float:
    from foldlab.coordinates import expert_coordinates

    experts = index.expert_demos()
    embs = [embedder.embed_demo(d).mean(0) for d in experts]  # the harness's default camera fusion: mean
    coords = expert_coordinates(coordinate, embs)
    return float(np.mean([np.abs(c - d.progress).mean() for c, d in zip(coords, experts, strict=True)]))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--ckpt", action="append", required=True)
    p.add_argument("--data", required=True)
    p.add_argument("--coordinates", nargs="+", default=["time", "arc_length", "consensus"])
    p.add_argument("--experts", nargs="+", default=["clean"], choices=["clean", "paused"])
    p.add_argument("--n-experts", type=int, default=3)
    p.add_argument("--max-step", type=int, default=3)
    p.add_argument("--out", default="/tmp/foldlab-coordinates")
    p.add_argument("--json", help="write every row here")
    args = p.parse_args(argv)

    from foldlab.embed import Embedder
    from foldlab.evaluate.harness import EvalOptions, evaluate_index, load_index_for

    print(f"CPU: {_cpu()}; python {sys.version.split()[0]}", flush=True)
    names = [_register(c) for c in args.coordinates]
    rows = []
    for ck in args.ckpt:
        embedder = Embedder.from_checkpoint(ck, device="cpu")
        for which in args.experts:
            index = load_index_for(embedder, args.data)
            if which == "paused":
                index.experts = _paused_experts(index, args.n_experts)
            for name in names:
                opts = EvalOptions(
                    aligner={"name": "progress_dtw", "max_step": args.max_step},
                    fusion="paper",
                    coordinate=name,
                    plots=False,
                    probe_demos=0,
                    pairs=2,
                    cost_frames=2,
                    progress_bar=False,
                )
                res = evaluate_index(embedder, index, Path(args.out) / "run", opts)
                r = res["rows"]
                ruled = [s for s, v in r.items() if v["verdict"]["status"] in ("pass", "fail")]

                def m(s: str, k: str, r=r) -> float:
                    return r[s]["method"][k]["mean"] if s in r and k in r[s]["method"] else float("nan")

                row = {
                    "ckpt": ck,
                    "experts": which,
                    "coordinate": name,
                    "verdicts": sum(r[s]["verdict"]["status"] == "pass" for s in ruled),
                    "of": len(ruled),
                    "demos": r["all"]["demo_pass"],
                    "mae": m("all", "mae"),
                    "nominal": m("nominal", "mae"),
                    "speed": m("speed", "mae"),
                    "fake_rise": m("fake_fold", "rise_after_progress"),
                    "random_rise": m("random_motion", "rise_after_progress"),
                    "label_err": _label_err(embedder, index, name),
                    "failed": [s for s in ruled if r[s]["verdict"]["status"] == "fail"],
                }
                rows.append(row)
                print(
                    f"{Path(ck).parent.parent.parent.parent.name:>12} {which:>6} {name:>34} "
                    f"verdicts {row['verdicts']}/"
                    f"{row['of']} demos {row['demos']:>5} mae {row['mae']:.3f} nominal {row['nominal']:.3f} "
                    f"speed {row['speed']:.3f} fake_rise {row['fake_rise']:.3f} "
                    f"random_rise {row['random_rise']:.3f} label_err {row['label_err']:.3f}",
                    flush=True,
                )
    print("\nmean (min-max) over checkpoints:")
    keys = ("verdicts", "mae", "nominal", "speed", "fake_rise", "random_rise", "label_err")
    for which in args.experts:
        for name in names:
            sel = [r for r in rows if r["experts"] == which and r["coordinate"] == name]
            cells = []
            for k in keys:
                vals = [float(r[k]) for r in sel]
                cells.append(f"{k} {statistics.fmean(vals):.3f} ({min(vals):.3f}-{max(vals):.3f})")
            print(f"{which:>6} {name:>34} n={len(sel)} " + " ".join(cells))
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Scoring ideas tried without retraining: the real evaluation (``foldlab evaluate``) of one checkpoint, with
the embeddings or the progress changed on the way ("Training", sixteenth round).

    python benchmarks/scoring_variants.py CKPT --data DIR --variant smooth:3 --out OUT     # and smooth:5
    python benchmarks/scoring_variants.py CKPT --data DIR --variant hold:0.05 --out OUT    # and hold:0.01
    python benchmarks/scoring_variants.py CKPT --data DIR --variant anchor:5 --out OUT     # and centre

Variants:
- ``smooth:K``: each camera's embeddings averaged over the last K frames (causal, as ``foldlab evaluate
  --smooth K`` does) and normalised again (each half of a guided model's on its own), the experts' alike.
- ``hold:RATE``: progress held at its last value while the off-track alarm, calibrated on val for the
  false-alarm RATE, is raised (an evidence gate: no progress claimed from what no normal demo looks like).
- ``anchor:K``: each camera's embeddings less the mean of its first K frames (causal: a stream knows its
  start), the experts' alike. Every demo starts from the same state (a shirt flat on the table), so what the
  start's embedding holds beyond that state is the recording's look (cloth, light, placement), removed from
  every frame.
- ``centre``: each camera's embeddings less their mean over the whole demo (not causal: a bound for
  ``anchor``).

Every other option is the evaluation's default for the checkpoint (pass ``foldlab evaluate`` flags after
``--``: ``-- --aligner '{...}'``). Writes ``OUT/metrics.json`` and ``report.md`` as ``foldlab evaluate`` does.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from foldlab.alarm import session_alarm
from foldlab.cli import main as foldlab_main
from foldlab.embed import Embedder
from foldlab.evaluate import harness
from foldlab.progress import trailing_mean


def smoothed(emb: np.ndarray, k: int, halves: int) -> np.ndarray:
    """(V, T, d) embeddings averaged over the last ``k`` frames (``foldlab evaluate --smooth K``'s mean),
    each of ``halves`` parts made unit-norm again (what ``--smooth`` does not do)."""
    parts = np.split(trailing_mean(emb.astype(np.float64), k), halves, axis=-1)
    return np.concatenate([p / np.linalg.norm(p, axis=-1, keepdims=True).clip(1e-12) for p in parts], -1)


def anchored(emb: np.ndarray, k: int | None) -> np.ndarray:
    """(V, T, d) embeddings less the mean of each camera's first ``k`` frames (all of them when ``None``)."""
    return emb - emb[:, :k].mean(axis=1, keepdims=True)


def held(progress: np.ndarray, flags: np.ndarray) -> np.ndarray:
    """Progress held at its last unflagged value (0 before the first) wherever ``flags`` is raised."""
    out, last = np.asarray(progress, np.float64).copy(), 0.0
    for t, flagged in enumerate(flags):
        if flagged:
            out[t] = last
        else:
            last = out[t]
    return out


def install(variant: str) -> None:
    """Patch the evaluation for ``variant`` (``name:value``)."""
    name, _, value = variant.partition(":")
    embed_demo, score = Embedder.embed_demo, harness._score
    if name == "smooth":
        k = int(value)

        def embed(self, demo, **kw):
            emb = embed_demo(self, demo, **kw)
            halves = 2 if getattr(getattr(self.model, "model", None), "guide", None) is not None else 1
            return smoothed(emb, k, halves).astype(np.float32)

        Embedder.embed_demo = embed
    elif name in ("anchor", "centre"):
        k = int(value) if name == "anchor" else None

        def embed(self, demo, **kw):
            return anchored(embed_demo(self, demo, **kw), k).astype(np.float32)

        Embedder.embed_demo = embed
    elif name == "hold":
        rate = float(value)

        def gated(session, demos, bl, options):
            alarm, details = session_alarm(session, rate), session.estimator.score_details

            def score_details(emb, *a, **kw):
                d = details(emb, *a, **kw)
                d.progress[:] = held(d.progress, alarm.off_track(alarm.scores(emb)))
                return d

            session.estimator.score_details = score_details
            return score(session, demos, bl, options)

        harness._score = gated
    else:
        raise SystemExit(f"--variant: expected smooth:K, hold:RATE, anchor:K or centre; got {variant!r}")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("ckpt")
    p.add_argument("--data", required=True, help="dataset (DATA.md layout) whose test split is scored")
    p.add_argument("--variant", required=True, help="smooth:K, hold:RATE, anchor:K or centre")
    p.add_argument("--out", required=True, help="output folder")
    argv = list(sys.argv[1:] if argv is None else argv)
    cut = argv.index("--") if "--" in argv else len(argv)  # foldlab evaluate's own flags follow a --
    args, rest = p.parse_args(argv[:cut]), argv[cut + 1:]
    install(args.variant)
    return foldlab_main(["evaluate", "--ckpt", args.ckpt, "--data", args.data, "--out", args.out,
                         "--no-plots", "--probe-demos", "0", *rest])


if __name__ == "__main__":
    sys.exit(main())

"""End-to-end monitor latency per frame (3 cameras): the PyTorch checkpoint beside its exported bundle.

Both paths run `foldlab.tools.monitor.monitor` (read, embed, align, fuse) over the same recordings, in one
process, interleaved round after round so that a busy moment of a shared machine hits both; the table gives
medians (and p95) over every frame of every round. The exported path is the ONNX bundle run by onnxruntime
(`foldlab export`); the embeddings agree to < 1e-4 and the progress to < 1e-6 (tests/test_export.py).

    .venv/bin/python benchmarks/bench_monitor.py --ckpt runs/quickstart/checkpoints/last.ckpt
    .venv/bin/python benchmarks/bench_monitor.py --ckpt CKPT --threads 1 --rounds 5

Without --ckpt it trains a tiny checkpoint on a small synthetic dataset first (a minute), which is enough
to time the pipeline but not the quickstart's network: pass the quickstart's checkpoint for the README figure.
"""

from __future__ import annotations

import argparse
import os
import platform
import tempfile
from pathlib import Path

import numpy as np


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def bundle_session(bundle_dir: Path, like):
    """A session over the bundle, built the way open_session builds one from a checkpoint."""
    from foldlab.bundle import open_bundle
    from foldlab.session import Session

    b = open_bundle(bundle_dir)
    return Session(
        options=like.options,
        embedder=b.embedder,
        index=like.index,
        experts=like.experts,
        estimator=b.estimator(),
        cameras=b.cameras,
        expert_embeddings=b.experts,
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--ckpt", help="checkpoint (default: train a tiny one)")
    ap.add_argument("--data", help="dataset of the experts (default: the checkpoint's)")
    ap.add_argument("--demos", type=int, default=2, help="test demos streamed per round (default: 2)")
    ap.add_argument("--rounds", type=int, default=3, help="rounds, each path once per round (default: 3)")
    ap.add_argument("--threads", type=int, default=2, help="torch and onnxruntime threads (default: 2)")
    ap.add_argument("--max-step", type=int, default=3, help="the aligner's bounded step (quickstart: 3)")
    args = ap.parse_args()

    import torch
    from soak_monitor import tiny_checkpoint  # the benchmarks' one tiny-checkpoint recipe (same folder)

    from foldlab.export import export_session
    from foldlab.session import ScoringOptions, open_session
    from foldlab.tools.monitor import monitor

    torch.set_num_threads(args.threads)
    os.environ.setdefault("OMP_NUM_THREADS", str(args.threads))
    work = Path(tempfile.mkdtemp(prefix="bench-monitor-"))
    ckpt, data = args.ckpt, args.data
    if ckpt is None:
        from foldlab.data.synth import generate

        data = work / "data"
        generate(data, preset="quick", seed=0)
        ckpt = str(tiny_checkpoint(data, work))
    options = ScoringOptions(max_step=args.max_step)
    torch_session = open_session(ckpt, data=data, options=options)
    bundle_dir = export_session(torch_session, work / "bundle")
    onnx_session = bundle_session(bundle_dir, torch_session)
    demos = torch_session.index.split("test")[: args.demos]
    sources = [[str(d.cameras[c]) for c in torch_session.cameras] for d in demos]

    stages: dict[str, dict[str, list[float]]] = {"pytorch": {}, "exported": {}}
    for _ in range(args.rounds):
        for name, session in (("pytorch", torch_session), ("exported", onnx_session)):
            for src in sources:
                summary = monitor(session, src, echo=lambda _line: None, frame_timeout=None)
                for stage, values in summary.latency_ms.items():  # short runs: every value is kept
                    stages[name].setdefault(stage, []).extend(values.values())

    print(
        f"CPU: {cpu_model()}, {os.cpu_count()} cores; load average {os.getloadavg()[0]:.2f}; "
        f"threads {args.threads}; checkpoint {ckpt}"
    )
    print(
        f"{len(demos)} demos x {args.rounds} rounds, {len(torch_session.cameras)} cameras, "
        f"{len(torch_session.estimator.experts)} experts, image size {torch_session.embedder.image_size}"
    )
    names = [s for s in ("read", "embed", "align", "fuse", "total") if s in stages["pytorch"]]
    print("\n| stage (ms per frame, median / p95) | PyTorch | exported (ONNX) | ratio |")
    print("|---|---|---|---|")
    for stage in names:
        a, b = np.asarray(stages["pytorch"][stage]), np.asarray(stages["exported"][stage])
        ratio = np.median(a) / max(np.median(b), 1e-9)
        print(
            f"| {stage} | {np.median(a):.2f} / {np.percentile(a, 95):.2f} | "
            f"{np.median(b):.2f} / {np.percentile(b, 95):.2f} | {ratio:.2f}x |"
        )


if __name__ == "__main__":
    main()

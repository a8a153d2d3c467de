"""Alignment speed: foldlab's numba aligners side by side with dtaidistance, dtw-python and tslearn.

Run from the repository root (the peers are the ``bench`` extra)::

    .venv/bin/python benchmarks/bench_align.py            # about a minute
    .venv/bin/python benchmarks/bench_align.py --quick    # fewer repeats and sizes

Everything runs in one process, interleaved, and reports medians, so that the peers and foldlab see
the same machine state. Prints markdown tables:

1. canonical DTW, 300 x 300 frames of 32-d (foldlab computes the path as well; the peers' timed calls
   compute the cost only, which is less work);
2. the paper's aligner streaming against 37 experts of 300 frames: time per query frame, one thread;
3. offline scoring of a 300-frame demo against 37 experts, with paths (``align_many`` and the whole
   ``ProgressEstimator.score``), on 1 and on all numba threads;
4. growth with N (N = M from 100 to 3000);
5. cold start: a fresh process's import + first call, with an empty numba cache (compile) and with
   the cache that ``cache=True`` leaves behind.

Costs differ between libraries by convention (dtaidistance and tslearn return the square root of a
sum of squared distances, dtw-python and foldlab a sum of distances): this file times, the tests check.
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def samples_ms(fn: Callable[[], object], repeats: int, warmup: int = 2) -> list[float]:
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t0) * 1e3)
    return times


def median_ms(fn: Callable[[], object], repeats: int, warmup: int = 2) -> float:
    return float(np.median(samples_ms(fn, repeats, warmup)))


def peers() -> dict[str, Callable[[np.ndarray, np.ndarray], object]]:
    out: dict[str, Callable[[np.ndarray, np.ndarray], object]] = {}
    try:
        from dtaidistance import dtw_ndim

        out["dtaidistance (C, dtw_ndim.distance_fast)"] = lambda x, y: dtw_ndim.distance_fast(x, y)
    except ImportError:
        pass
    try:
        import dtw as dtw_python

        out["dtw-python (dtw, distance_only)"] = lambda x, y: dtw_python.dtw(
            x, y, dist_method="euclidean", distance_only=True
        )
    except ImportError:
        pass
    try:
        from tslearn.metrics import dtw as ts_dtw

        out["tslearn (numba, metrics.dtw)"] = lambda x, y: ts_dtw(x, y)
    except ImportError:
        pass
    return out


def table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def bench_canonical(rng: np.random.Generator, repeats: int) -> str:
    from foldlab.aligners import DTW

    x, y = rng.normal(size=(300, 32)), rng.normal(size=(300, 32))
    ours64, ours32 = DTW(), DTW(dtype="float32")
    fns = {
        "foldlab dtw (float64, cost + path)": lambda: ours64.align(x, y),
        "foldlab dtw (float32 local costs, cost + path)": lambda: ours32.align(x, y),
    }
    fns.update({name: (lambda f=f: f(x, y)) for name, f in peers().items()})
    times: dict[str, list[float]] = {name: [] for name in fns}
    for _ in range(3):  # interleave rounds so that a busy moment hits everyone
        for name, fn in fns.items():
            times[name] += samples_ms(fn, repeats)
    med = {name: float(np.median(t)) for name, t in times.items()}
    best = {name: float(np.min(t)) for name, t in times.items()}
    base = "dtaidistance (C, dtw_ndim.distance_fast)"
    rows = [
        [
            name,
            f"{t:.3f}",
            f"{best[name]:.3f}",
            f"{med[base] / t:.2f}x" if base in med else "-",
        ]
        for name, t in sorted(med.items(), key=lambda kv: kv[1])
    ]
    return "### Canonical DTW, 300 x 300 frames, d = 32\n\n" + table(
        ["implementation", "median ms", "min ms", "speed-up vs dtaidistance (medians)"], rows
    )


def bench_progress(rng: np.random.Generator, repeats: int) -> str:
    import numba

    from foldlab.aligners import ProgressDTW
    from foldlab.progress import ProgressEstimator

    experts = [rng.normal(size=(300, 32)) for _ in range(37)]
    query = rng.normal(size=(300, 32))
    aligner = ProgressDTW(max_step=10)
    online = aligner.online(experts)

    def stream() -> None:
        online.reset()
        for t in range(len(query)):
            online.step(query[t])

    threads = numba.get_num_threads()
    rows = []
    numba.set_num_threads(1)
    per_frame = np.array(samples_ms(stream, max(3, repeats // 5))) / len(query) * 1e3
    rows.append(
        [
            "streaming step, 37 experts x 300 frames (per query frame)",
            "1",
            f"{np.median(per_frame):.1f} us (min {per_frame.min():.1f})",
        ]
    )
    est3 = ProgressEstimator([np.stack([e, e + 0.01, e - 0.01]) for e in experts])
    demo3 = np.stack([query, query + 0.01, query - 0.01])
    for n_threads in sorted({1, threads}):
        numba.set_num_threads(n_threads)
        t_many = median_ms(lambda: aligner.align_many([query], experts), max(3, repeats // 5))
        t_score = median_ms(lambda: est3.score(demo3), max(3, repeats // 5))
        rows.append(
            [
                "offline align_many, 300-frame demo x 37 experts, with paths",
                str(n_threads),
                f"{t_many:.1f} ms",
            ]
        )
        rows.append(
            [
                "offline ProgressEstimator.score (3 cameras, mean, paper fusion)",
                str(n_threads),
                f"{t_score:.1f} ms",
            ]
        )
    numba.set_num_threads(threads)
    return "### The paper's aligner (progress_dtw, max_step = 10, float32)\n\n" + table(
        ["measurement", "numba threads", "median"], rows
    )


def bench_scaling(rng: np.random.Generator, sizes: list[int]) -> str:
    import numba

    from foldlab.aligners import DTW, ProgressDTW

    peer = peers()
    dtai = peer.get("dtaidistance (C, dtw_ndim.distance_fast)")
    dtwpy = peer.get("dtw-python (dtw, distance_only)")
    ours = DTW()
    prog = ProgressDTW()
    rows = []
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    for n in sizes:
        x, y = rng.normal(size=(n, 32)), rng.normal(size=(n, 32))
        reps = 5 if n <= 1000 else 2
        t_ours = median_ms(lambda x=x, y=y: ours.align(x, y), reps, warmup=1)
        t_dtai = median_ms(lambda x=x, y=y: dtai(x, y), reps, warmup=1) if dtai else float("nan")
        t_py = (
            median_ms(lambda x=x, y=y: dtwpy(x, y), reps, warmup=1) if dtwpy and n <= 1000 else float("nan")
        )
        t_prog = median_ms(lambda x=x, y=y: prog.align(x, y), reps, warmup=1)
        experts = [rng.normal(size=(n, 32)) for _ in range(37)]
        online = prog.online(experts)
        online.step(x[0])
        frames = x[1 : min(n, 60)]
        t0 = time.perf_counter()
        for f in frames:
            online.step(f)
        t_step = (time.perf_counter() - t0) / len(frames) * 1e6
        rows.append(
            [str(n), f"{t_ours:.2f}", f"{t_dtai:.2f}", f"{t_py:.2f}", f"{t_prog:.2f}", f"{t_step:.0f}"]
        )
    numba.set_num_threads(threads)
    return "### Growth with N (N = M, d = 32, one thread)\n\n" + table(
        [
            "N",
            "foldlab dtw ms",
            "dtaidistance ms",
            "dtw-python ms",
            "foldlab progress_dtw offline ms",
            "progress_dtw stream step vs 37 experts of N frames, us",
        ],
        rows,
    )


COLD = """
import time; t0 = time.perf_counter()
import numpy as np
from foldlab.aligners import DTW, ProgressDTW
t1 = time.perf_counter()
x = np.random.default_rng(0).normal(size=(50, 32)); y = x[::-1].copy()
DTW().align(x, y); t2 = time.perf_counter()
ProgressDTW().align(x, y); o = ProgressDTW().online([y, x]); o.step(x[0]); t3 = time.perf_counter()
DTW().align_many([x], [y]); ProgressDTW().align_many([x], [y]); t4 = time.perf_counter()
print(f"{t1 - t0:.2f} {t2 - t1:.2f} {t3 - t2:.2f} {t4 - t3:.2f}")
"""


def bench_cold_start() -> str:
    rows = []
    with tempfile.TemporaryDirectory() as empty:
        for label, env in (
            ("empty numba cache (compile)", {"NUMBA_CACHE_DIR": empty}),
            ("empty cache, second process (cached)", {"NUMBA_CACHE_DIR": empty}),
        ):
            out = subprocess.run(
                [sys.executable, "-c", COLD],
                capture_output=True,
                text=True,
                cwd=ROOT,
                env={**os.environ, **env},
                check=True,
            ).stdout.split()
            rows.append([label, *out])
    return "### Cold start (a fresh process)\n\n" + table(
        [
            "numba cache",
            "import s",
            "first dtw.align s",
            "first progress_dtw align + online s",
            "first align_many (both) s",
        ],
        rows,
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats and sizes")
    parser.add_argument("--no-cold", action="store_true", help="skip the cold-start subprocesses")
    args = parser.parse_args()
    repeats = 10 if args.quick else 30
    sizes = [100, 300, 1000] if args.quick else [100, 300, 1000, 3000]
    import numba

    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, python {platform.python_version()}, "
        f"numba {numba.__version__}, numba threads {numba.get_num_threads()}, "
        f"load average at start {os.getloadavg()[0]:.1f}\n"
    )
    rng = np.random.default_rng(0)
    print(bench_canonical(rng, repeats), end="\n\n")
    print(bench_progress(rng, repeats), end="\n\n")
    print(bench_scaling(rng, sizes), end="\n\n")
    if not args.no_cold:
        print(bench_cold_start())


if __name__ == "__main__":
    main()

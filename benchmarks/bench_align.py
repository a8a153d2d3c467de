"""Alignment speed: foldlab's numba aligners beside dtaidistance, dtw-python and tslearn, and beside the
floors that this machine sets (its measured streaming bandwidth and GEMM rate).

Run from the repository root (the peers are the ``bench`` extra)::

    .venv/bin/python benchmarks/bench_align.py                       # about two minutes
    .venv/bin/python benchmarks/bench_align.py --quick               # fewer rounds and sizes
    .venv/bin/python benchmarks/bench_align.py --baseline 0e890f7    # + that revision's kernels, same rounds

Everything runs in one process; the measurements of a table run interleaved, round after round, so that a
busy moment of a shared machine hits all of them, and the tables give medians over the rounds (the min too
where it helps). The header prints the CPU model and the load average at the start and the end.

Tables:

1. floors: streaming bandwidth (numpy ``sum`` of a 64 MiB float32 array, and a numba vectorised read of
   the 37 packed experts themselves, which stay in cache between frames) and the BLAS GEMM rate (one
   thread: 300 x 32 by 32 x 300, the shape of a DTW's local-cost matrix, and 512^3 for the peak);
2. canonical DTW, 300 x 300 frames of 32-d (foldlab computes the path as well; the peers' timed calls
   compute the cost only, which is less work), with the ratio to the GEMM floor (the time the measured GEMM
   rate needs for the ``2 N M d`` flops of the local costs alone);
3. the paper's aligner streaming against 37 experts of 300 frames (time per query frame, one thread) and its
   ratio to the memory floor (the packed experts' bytes over the measured bandwidth);
4. offline scoring of a 300-frame demo against 37 experts, with paths, against 37 dtaidistance calls;
5. growth with N (N = M from 100 to 3000) and each size's ratio to N^2 growth from N = 300;
6. cold start: a fresh process's import + first call, with an empty numba cache (compile) and with the cache
   that ``cache=True`` leaves behind.

Costs differ between libraries by convention (dtaidistance and tslearn return the square root of a sum of
squared distances, dtw-python and foldlab a sum of distances): this file times, the tests check.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib.util
import os
import platform
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from types import ModuleType

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

DTAI = "dtaidistance (C, dtw_ndim.distance_fast)"


# -- timing ------------------------------------------------------------------------------------------
class Times:
    """Seconds per call, one value per round: ``cpu`` (this thread's CPU time: what a one-thread kernel
    costs, whatever else the machine runs; the time it spends descheduled does not count) and ``wall``."""

    def __init__(self) -> None:
        self.cpu: list[float] = []
        self.wall: list[float] = []

    def med(self, clock: str = "cpu") -> float:
        return float(np.median(getattr(self, clock)))

    def min(self, clock: str = "cpu") -> float:
        return float(np.min(getattr(self, clock)))


def interleaved(fns: dict[str, tuple[Callable[[], object], int]], rounds: int) -> dict[str, Times]:
    """Every ``fn`` (``reps`` calls per round, back to back), round after round."""
    for fn, _ in fns.values():  # warm up: compile, caches
        fn()
        fn()
    out = {name: Times() for name in fns}
    for _ in range(rounds):
        for name, (fn, reps) in fns.items():
            w0, c0 = time.perf_counter(), time.thread_time()
            for _ in range(reps):
                fn()
            out[name].cpu.append((time.thread_time() - c0) / reps)
            out[name].wall.append((time.perf_counter() - w0) / reps)
    return out


@contextlib.contextmanager
def one_blas_thread() -> Iterator[None]:
    """BLAS on one thread: OpenBLAS's own threads spin against numba's and the other processes."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        yield
        return
    with threadpool_limits(limits=1, user_api="blas"):
        yield


def table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


# -- the peers and a baseline revision ---------------------------------------------------------------
def peers() -> dict[str, Callable[[np.ndarray, np.ndarray], object]]:
    out: dict[str, Callable[[np.ndarray, np.ndarray], object]] = {}
    try:
        from dtaidistance import dtw_ndim

        out[DTAI] = lambda x, y: dtw_ndim.distance_fast(x, y)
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


def load_baseline(rev: str, where: Path) -> ModuleType:
    """``foldlab/aligners/kernels.py`` of git revision ``rev``, imported as a module of its own."""
    src = subprocess.run(
        ["git", "-C", str(ROOT), "show", f"{rev}:foldlab/aligners/kernels.py"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    path = where / f"kernels_{rev.replace('/', '_')}.py"
    path.write_text(src)
    spec = importlib.util.spec_from_file_location(path.stem, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


# -- 1. floors ---------------------------------------------------------------------------------------
def _read_kernel() -> Callable[[np.ndarray], float]:
    from numba import njit

    @njit(fastmath=True, cache=False)
    def read_all(a: np.ndarray) -> float:  # reassociated sum: one vectorised pass, as fast as the loads
        s = np.float32(0.0)
        for j in range(a.shape[0]):
            s += a[j]
        return s

    return read_all


class Floors:
    """The machine's measured rates: streaming bandwidth (B/s) and GEMM rate (flop/s)."""

    def __init__(self, experts_flat: np.ndarray, rounds: int) -> None:
        big = np.ones(16 * 2**20, dtype=np.float32)  # 64 MiB: well past the caches
        read = _read_kernel()
        a64, b64 = np.ones((300, 32)), np.ones((32, 300))
        a32, b32 = a64.astype(np.float32), b64.astype(np.float32)
        s64 = np.ones((512, 512))
        with one_blas_thread():
            t = interleaved(
                {
                    "sum": (lambda: big.sum(), 3),
                    "read": (lambda: read(experts_flat), 20),
                    "g64": (lambda: a64 @ b64, 20),
                    "g32": (lambda: a32 @ b32, 20),
                    "peak": (lambda: s64 @ s64, 3),
                },
                rounds,
            )
        med = {k: v.med() for k, v in t.items()}
        self.sum_bw = big.nbytes / med["sum"]
        self.read_bw = experts_flat.nbytes / med["read"]
        self.gemm64 = 2 * 300 * 300 * 32 / med["g64"]
        self.gemm32 = 2 * 300 * 300 * 32 / med["g32"]
        self.peak64 = 2 * 512**3 / med["peak"]

    def report(self) -> str:
        rows = [
            ["streaming bandwidth: numpy sum of a 64 MiB float32 array", f"{self.sum_bw / 1e9:.1f} GB/s"],
            [
                "streaming bandwidth: numba read of the 37 packed experts (1.42 MB, cached)",
                f"{self.read_bw / 1e9:.1f} GB/s",
            ],
            ["GEMM rate float64, 300 x 32 @ 32 x 300 (one BLAS thread)", f"{self.gemm64 / 1e9:.1f} GFLOP/s"],
            ["GEMM rate float32, 300 x 32 @ 32 x 300 (one BLAS thread)", f"{self.gemm32 / 1e9:.1f} GFLOP/s"],
            ["GEMM rate float64, 512^3 (one BLAS thread)", f"{self.peak64 / 1e9:.1f} GFLOP/s"],
        ]
        return "### Floors (measured in this run, medians)\n\n" + table(["measurement", "median"], rows)


# -- 2. canonical DTW --------------------------------------------------------------------------------
def bench_canonical(rng: np.random.Generator, rounds: int, floors: Floors, base: ModuleType | None) -> str:
    from foldlab.aligners import DTW

    x, y = rng.normal(size=(300, 32)), rng.normal(size=(300, 32))
    ours64, ours32 = DTW(), DTW(dtype="float32")
    fns: dict[str, tuple[Callable[[], object], int]] = {
        "foldlab dtw (float64, the default; cost + path)": (lambda: ours64.align(x, y), 5),
        "foldlab dtw (float32 local costs, cost + path)": (lambda: ours32.align(x, y), 5),
    }
    from foldlab.aligners import kernels as K

    yt = np.ascontiguousarray(y.T)
    buf = np.empty((600, 2), dtype=np.int64)
    fns["this revision's dtw_pair float64 (kernel only)"] = (
        lambda: K.dtw_pair(x, yt, 0, 300, 1, -1, False, buf),
        5,
    )
    if base is not None:
        fns["baseline kernels, dtw_pair float64 (kernel only)"] = (
            lambda: base.dtw_pair(x, yt, 0, 300, 1, -1, False, buf),
            5,
        )
    fns.update({name: (lambda f=f: f(x, y), 3) for name, f in peers().items()})
    t = interleaved(fns, rounds)
    med = {name: v.med() for name, v in t.items()}
    gemm_floor = {64: 2 * 300 * 300 * 32 / floors.gemm64, 32: 2 * 300 * 300 * 32 / floors.gemm32}
    rows = []
    for name, v in sorted(med.items(), key=lambda kv: kv[1]):
        ours = "foldlab" in name or "dtw_pair" in name
        floor = gemm_floor[32] if "float32" in name else gemm_floor[64] if ours else None
        rows.append(
            [
                name,
                f"{v * 1e3:.3f}",
                f"{t[name].med('wall') * 1e3:.3f}",
                f"{t[name].min() * 1e3:.3f}",
                f"{med[DTAI] / v:.2f}x" if DTAI in med else "-",
                f"{v / floor:.1f}x" if floor else "-",
            ]
        )
    return "### Canonical DTW, 300 x 300 frames, d = 32 (one thread)\n\n" + table(
        [
            "implementation",
            "median ms (CPU)",
            "median ms (wall)",
            "min ms (CPU)",
            "speed-up vs dtaidistance (CPU medians)",
            "time / GEMM floor",
        ],
        rows,
    )


# -- 3. streaming, 4. offline ------------------------------------------------------------------------
def bench_progress(
    rng: np.random.Generator,
    rounds: int,
    floors: Floors,
    experts: list[np.ndarray],
    base: ModuleType | None,
) -> str:
    import numba

    from foldlab.aligners import ProgressDTW
    from foldlab.aligners.base import PairBatch

    query = rng.normal(size=(300, 32))
    aligner = ProgressDTW(max_step=10)
    online = aligner.online(experts)
    nbytes = online._yt.nbytes
    frame = [0]

    def step() -> None:  # the public API, frame after frame through a 300-frame demo (reset at its end)
        if frame[0] == len(query):
            online.reset()
            frame[0] = 0
        online.step(query[frame[0]])
        frame[0] += 1

    from foldlab.aligners import kernels as K

    yt, eoff = online._yt, online._eoff
    x32 = query.astype(np.float32)
    kframe = [0]
    kstate, klc, ka, kb = (np.array(a) for a in (online._state, online._lc, online._buf_a, online._buf_b))
    kidx, kcost = np.empty(37, dtype=np.int64), np.empty(37)
    kprev = np.empty(0)  # free steps only: no copy of the state

    def kernel_step() -> None:  # this revision's kernel alone, as the baseline's below
        t = kframe[0] % 300
        K.progress_online_step(  # max_step 10, free_step 10 (no penalised steps), penalty 0
            x32[t], yt, eoff, online._poff, 10, 10, 0.0, kstate, t == 0, False, klc, kprev, ka, kb, kidx,
            kcost,
        )
        kframe[0] += 1

    # The quickstart's aligner: steps of 2 free, up to 6 at a price (a second window pass per extra step).
    penalised = ProgressDTW(max_step=6, free_step=2, step_penalty=0.4)
    pen_online = penalised.online(experts)
    pframe = [0]

    def pen_step() -> None:
        if pframe[0] == len(query):
            pen_online.reset()
            pframe[0] = 0
        pen_online.step(query[pframe[0]])
        pframe[0] += 1

    fns: dict[str, tuple[Callable[[], object], int]] = {
        "step": (step, 100),
        "kernel": (kernel_step, 100),
        "step_pen": (pen_step, 100),
    }
    if base is not None:
        bstate, blc, ba, bb = (np.array(a) for a in (online._state, online._lc, online._buf_a, online._buf_b))
        oi, oc = np.empty(37, dtype=np.int64), np.empty(37)
        bframe = [0]

        def base_step() -> None:  # the baseline kernel alone (no Python checks), as kernel_step
            t = bframe[0] % 300
            base.progress_online_step(
                x32[t], yt, eoff, online._poff, 10, bstate, t == 0, False, blc, ba, bb, oi, oc
            )
            bframe[0] += 1

        fns["base"] = (base_step, 100)
        b = PairBatch.every_pair([query], experts, np.float32)
        joff = np.arange(38, dtype=np.int64) * 300
        bcosts, bpath = np.empty(37), np.empty(37 * 300, dtype=np.int64)
        fns["base_many1"] = (
            lambda: base.progress_many(
                b.xs, b.qoff, b.yt, b.eoff, b.pq, b.pe, 10, False, bcosts, bpath, joff
            ),
            2,
        )
    dtai = peers().get(DTAI)
    if dtai is not None:
        fns["dtai"] = (lambda: [dtai(query, e) for e in experts], 1)
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    fns["many1"] = (lambda: aligner.align_many([query], experts), 2)
    fns["many1_pen"] = (lambda: penalised.align_many([query], experts), 2)
    cams = [query, query + 0.01, query - 0.01]  # 3 cameras, each against its own view of the 37 experts
    views = [experts, [e + 0.01 for e in experts], [e - 0.01 for e in experts]]
    fns["grouped1"] = (lambda: aligner.align_grouped(cams, views), 1)
    t = interleaved(fns, rounds)
    if threads > 1:
        numba.set_num_threads(threads)
        t.update(interleaved({"many": (lambda: aligner.align_many([query], experts), 2)}, rounds))
    numba.set_num_threads(threads)
    med = {k: v.med("wall" if k == "many" else "cpu") for k, v in t.items()}
    floor_sum, floor_read = nbytes / floors.sum_bw, nbytes / floors.read_bw
    rows = [
        [
            f"streaming `.step()` vs 37 experts x 300 x 32 (float32, {nbytes / 1e6:.2f} MB), per frame",
            "1",
            f"{med['step'] * 1e6:.1f} us (min {t['step'].min() * 1e6:.1f})",
            f"{med['step'] / floor_sum:.2f}x the numpy-sum floor ({floor_sum * 1e6:.0f} us); "
            f"{med['step'] / floor_read:.2f}x the cached-read floor ({floor_read * 1e6:.0f} us)",
        ]
    ]
    rows.append(
        [
            "the streaming kernel alone (no Python checks), per frame",
            "1",
            f"{med['kernel'] * 1e6:.1f} us (min {t['kernel'].min() * 1e6:.1f})",
            f"{med['kernel'] / floor_sum:.2f}x / {med['kernel'] / floor_read:.2f}x",
        ]
    )
    rows.append(
        [
            "streaming `.step()`, the quickstart's steps (max_step 6, free_step 2, step_penalty 0.4)",
            "1",
            f"{med['step_pen'] * 1e6:.1f} us (min {t['step_pen'].min() * 1e6:.1f})",
            f"{med['step_pen'] / med['step']:.2f}x the paper's step",
        ]
    )
    if "base" in med:
        rows.append(
            [
                "baseline kernels, streaming kernel alone per query frame",
                "1",
                f"{med['base'] * 1e6:.1f} us (min {t['base'].min() * 1e6:.1f})",
                f"{med['base'] / floor_sum:.2f}x / {med['base'] / floor_read:.2f}x",
            ]
        )
    for key, n, what in (
        ("many1", 1, "offline `align_many`, 300-frame demo x 37 experts, with paths"),
        ("many1_pen", 1, "the same, the quickstart's steps (max_step 6, free_step 2, step_penalty 0.4)"),
        ("many", threads, "offline `align_many`, 300-frame demo x 37 experts, with paths"),
        ("base_many1", 1, "baseline kernels, progress_many alone, the same pairs"),
    ):
        if key in med:
            vs = f"{med['dtai'] / med[key]:.1f}x faster than 37 dtaidistance calls" if "dtai" in med else "-"
            rows.append([what, str(n), f"{med[key] * 1e3:.1f} ms", vs])
    if "dtai" in med:
        rows.append(["37 dtaidistance calls (cost only)", "1", f"{med['dtai'] * 1e3:.1f} ms", "1.0x"])
    vs = (
        f"{3 * med['dtai'] / med['grouped1']:.1f}x faster than 111 dtaidistance calls"
        if "dtai" in med
        else "-"
    )
    rows.append(
        [
            "offline `align_grouped`, 3 cameras x 37 experts (111 pairs), with paths",
            "1",
            f"{med['grouped1'] * 1e3:.1f} ms",
            vs,
        ]
    )
    return "### The paper's aligner (progress_dtw, max_step = 10, float32)\n\n" + table(
        ["measurement", "numba threads", "median (CPU; wall for 2 threads)", "vs floor / peer"], rows
    )


# -- 5. growth ---------------------------------------------------------------------------------------
def bench_scaling(rng: np.random.Generator, sizes: list[int], rounds: int) -> str:
    import numba

    from foldlab.aligners import DTW, ProgressDTW

    dtai = peers().get(DTAI)
    ours = DTW()
    prog = ProgressDTW()
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    data = {n: (rng.normal(size=(n, 32)), rng.normal(size=(n, 32))) for n in sizes}
    fns: dict[str, tuple[Callable[[], object], int]] = {}
    for n, (x, y) in data.items():
        reps = max(1, int(3e5 // (n * n)))
        fns[f"dtw {n}"] = (lambda x=x, y=y: ours.align(x, y), reps)
        fns[f"prog {n}"] = (lambda x=x, y=y: prog.align(x, y), reps)
        if dtai is not None:
            fns[f"dtai {n}"] = (lambda x=x, y=y: dtai(x, y), reps)
    t = interleaved(fns, max(3, rounds // 3))
    numba.set_num_threads(threads)
    med = {k: v.med() for k, v in t.items()}
    ref = 300 if 300 in sizes else sizes[0]

    def growth(kind: str, n: int) -> str:
        return f"{(med[f'{kind} {n}'] / med[f'{kind} {ref}']) / (n / ref) ** 2:.2f}"

    rows = [
        [
            str(n),
            f"{med[f'dtw {n}'] * 1e3:.2f}",
            growth("dtw", n),
            f"{med[f'dtai {n}'] * 1e3:.2f}" if dtai else "-",
            f"{med[f'dtai {n}'] / med[f'dtw {n}']:.2f}x" if dtai else "-",
            f"{med[f'prog {n}'] * 1e3:.2f}",
            growth("prog", n),
        ]
        for n in sizes
    ]
    return f"### Growth with N (N = M, d = 32, one thread; growth = time ratio / (N / {ref})^2)\n\n" + table(
        [
            "N",
            "foldlab dtw ms",
            "dtw growth vs N^2",
            "dtaidistance ms",
            "dtw vs dtaidistance",
            "progress_dtw offline ms",
            "progress_dtw growth vs N^2",
        ],
        rows,
    )


# -- 6. cold start -----------------------------------------------------------------------------------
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
        for label in ("empty numba cache (compile)", "empty cache, second process (cached)"):
            out = subprocess.run(
                [sys.executable, "-c", COLD],
                capture_output=True,
                text=True,
                cwd=ROOT,
                env={**os.environ, "NUMBA_CACHE_DIR": empty},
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
    parser.add_argument("--quick", action="store_true", help="fewer rounds and sizes")
    parser.add_argument("--no-cold", action="store_true", help="skip the cold-start subprocesses")
    parser.add_argument(
        "--baseline",
        metavar="REV",
        help="also time the kernels.py of git revision REV (signatures as of 0e890f7) in the same rounds",
    )
    args = parser.parse_args()
    rounds = 7 if args.quick else 21
    sizes = [100, 300, 1000] if args.quick else [100, 300, 1000, 3000]
    import numba

    from foldlab.aligners.base import pack_sequences

    print(
        f"machine: {cpu_model()}, {os.cpu_count()} CPUs, python {platform.python_version()}, "
        f"numba {numba.__version__}, numba threads {numba.get_num_threads()}, "
        f"load average at start {os.getloadavg()[0]:.1f}\n"
    )
    rng = np.random.default_rng(0)
    experts = [rng.normal(size=(300, 32)) for _ in range(37)]
    yt, _ = pack_sequences(experts, np.float32)
    with tempfile.TemporaryDirectory() as tmp:
        base = load_baseline(args.baseline, Path(tmp)) if args.baseline else None
        floors = Floors(yt.ravel(), rounds)
        print(floors.report(), end="\n\n")
        print(bench_canonical(rng, rounds, floors, base), end="\n\n")
        print(bench_progress(rng, rounds, floors, experts, base), end="\n\n")
        print(bench_scaling(rng, sizes, rounds), end="\n\n")
    if not args.no_cold:
        print(bench_cold_start(), end="\n\n")
    print(f"load average at the end {os.getloadavg()[0]:.1f} (1 min), {os.getloadavg()[1]:.1f} (5 min)")


if __name__ == "__main__":
    main()

"""Hyper-parameter sweeps with Optuna: ``foldlab sweep --config configs/sweep/table2.yaml``.

* :mod:`foldlab.sweep.space`: sweep files and search spaces (grids -> GridSampler, ranges -> TPE);
* :mod:`foldlab.sweep.objective`: one trial = one training run built from the base config;
* :mod:`foldlab.sweep.storage`: storages (SQLite by default, any Optuna URL, ``journal:PATH``) and heartbeats;
* :mod:`foldlab.sweep.worker`: the worker loop (many workers, one storage; a killed sweep resumes);
* :mod:`foldlab.sweep.results`: results.csv, results.md and the best trial's ``fit`` config.

``python -m foldlab.sweep --config SWEEP.yaml`` is the same as ``foldlab sweep --config SWEEP.yaml``.
"""

from foldlab.sweep.results import ResultFiles, write_results
from foldlab.sweep.space import SearchSpace, SweepError, SweepSpec, load_sweep, parse_space, parse_sweep
from foldlab.sweep.worker import SweepOutcome, open_study, run_sweep

__all__ = [
    "ResultFiles",
    "SearchSpace",
    "SweepError",
    "SweepOutcome",
    "SweepSpec",
    "load_sweep",
    "open_study",
    "parse_space",
    "parse_sweep",
    "run_sweep",
    "write_results",
]

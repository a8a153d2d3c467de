"""Hyper-parameter sweeps with Optuna: ``foldlab sweep --config configs/sweep/table2.yaml``.

* :mod:`foldlab.sweep.spec`: sweep files (base config, overrides, objective, storage, outputs);
* :mod:`foldlab.sweep.space`: search spaces (grids -> GridSampler, ranges -> TPE);
* :mod:`foldlab.sweep.metric`: objective metric names (``val/...``, ``progress/[<scenario>/]<metric>``);
* :mod:`foldlab.sweep.configs`: dotted keys and the ``fit`` config of a trial or of the best one;
* :mod:`foldlab.sweep.objective`: one trial = one training run; :mod:`foldlab.sweep.record`: its evaluation;
* :mod:`foldlab.sweep.storage`: storages (SQLite by default, any Optuna URL, ``journal:PATH``) and heartbeats;
* :mod:`foldlab.sweep.worker`: the worker loop (many workers, one storage; a killed sweep resumes);
* :mod:`foldlab.sweep.results`: results.csv, results.md, the best trial's ``fit`` config, with
  :mod:`foldlab.sweep.plots` (Optuna's plots) and :mod:`foldlab.sweep.seeds` (mean and spread over seeds);
* :mod:`foldlab.sweep.errors`: ``SweepError``.
"""

from foldlab.sweep.errors import SweepError
from foldlab.sweep.results import ResultFiles, write_results
from foldlab.sweep.space import SearchSpace, parse_space
from foldlab.sweep.spec import SweepSpec, load_sweep, parse_sweep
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

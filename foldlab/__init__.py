"""foldlab: learn a task-progress metric from unlabelled multi-camera videos (Time-Contrastive Network + DTW).

The Python API (imported on first use, so ``import foldlab`` stays light)::

    metric = foldlab.load("runs/quickstart/checkpoints/last.ckpt")   # or an exported bundle folder
    progress = metric.progress("data/synth-default/demo_0083")       # (T,) per frame
    stream = metric.stream(); stream.update(images)                  # one frame of every camera at a time

``foldlab.ProgressReward`` / ``foldlab.ProgressRewardWrapper`` (Gymnasium) give the metric as an RL reward;
``foldlab.open_session`` is the door they all go through.
"""

from typing import Any

__version__ = "0.1.0"

_API = {
    "load": "foldlab.api",
    "Metric": "foldlab.api",
    "MetricStream": "foldlab.api",
    "Session": "foldlab.session",
    "ScoringOptions": "foldlab.session",
    "open_session": "foldlab.session",
    "ProgressReward": "foldlab.tools.reward",
    "ProgressRewardWrapper": "foldlab.tools.reward",
}

__all__ = ["__version__", *_API]


def __getattr__(name: str) -> Any:
    if name in _API:
        import importlib

        return getattr(importlib.import_module(_API[name]), name)
    raise AttributeError(f"module 'foldlab' has no attribute {name!r}")

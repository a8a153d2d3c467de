"""foldlab: learn a task-progress metric from unlabelled multi-camera videos (Time-Contrastive Networks + DTW)."""

__version__ = "0.1.0"

"""The tools people use on a trained metric: per-video progress (``foldlab progress``), the live monitor
(``foldlab monitor``), interpretation of the embedding (``foldlab interpret``) and an RL reward.

Each opens one :class:`foldlab.session.Session` (checkpoint, experts, estimator) through
:func:`foldlab.session.open_session`.
"""

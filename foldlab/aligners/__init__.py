"""Aligners: canonical DTW (``dtw``, ``open_end_dtw``), the paper's aligner (``progress_dtw``) and the guided
one (``guided_dtw``: the paper's on one embedding, near a guide embedding's path).

Built on the numba kernels of ``foldlab.aligners.kernels``; registered in ``foldlab.registry.ALIGNERS``::

    from foldlab.registry import ALIGNERS
    aligner = ALIGNERS.build("progress_dtw", max_step=10)
    a = aligner.align(query, expert)            # Alignment(cost, path (K, 2))
    many = aligner.align_many(queries, experts)  # [q][e], pairs in parallel
    stream = aligner.online(experts)             # .step(frame) -> (index (E,), cost (E,))

Threads: offline batches (``align_many``) run pairs on numba's threads (``NUMBA_NUM_THREADS`` or
``numba.set_num_threads``); streaming steps are serial by design.
"""

from foldlab.aligners.base import Aligner, Alignment, OnlineAligner, PrefixOnlineAligner, SlowStreamingWarning
from foldlab.aligners.dtw import DTW, DTWOnline, OpenEndDTW
from foldlab.aligners.guided_dtw import GuidedDTW
from foldlab.aligners.progress_dtw import ProgressDTW, ProgressDTWOnline

__all__ = [
    "DTW",
    "Aligner",
    "Alignment",
    "DTWOnline",
    "GuidedDTW",
    "OnlineAligner",
    "OpenEndDTW",
    "PrefixOnlineAligner",
    "ProgressDTW",
    "ProgressDTWOnline",
    "SlowStreamingWarning",
]

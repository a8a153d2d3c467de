"""The tools people use on a trained metric: per-video progress (``foldlab progress``), the live monitor
(``foldlab monitor``), interpretation of the embedding (``foldlab interpret``) and an RL reward.

They share one set-up, :func:`open_session`: a checkpoint (through :class:`foldlab.embed.Embedder`), the
dataset whose experts define progress (by default the one the checkpoint was trained on), and a
:class:`foldlab.progress.ProgressEstimator` over those experts, restricted to the cameras the input has.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from foldlab.errors import FoldlabError

__all__ = ["USER_ERRORS", "Session", "open_session", "select_cameras", "user_errors"]


def user_errors() -> tuple[type[BaseException], ...]:
    """Exception types that are the user's to fix (printed as one line, exit status 2), not bugs."""
    from foldlab.data import DatasetError
    from foldlab.registry import RegistryError

    return (FoldlabError, DatasetError, RegistryError, FileNotFoundError)


USER_ERRORS = (FoldlabError, FileNotFoundError)  # importable without loading the data stage


@dataclass
class Session:
    """A loaded checkpoint with its experts: what ``progress``, ``monitor`` and the RL reward need."""

    embedder: Any
    index: Any
    estimator: Any
    cameras: list[str]  # the training cameras the input's streams are, in input order
    options: Any

    def stream(self) -> Any:
        """A fresh streaming progress state (online aligner over the experts)."""
        return self.estimator.stream()


def select_cameras(training: Sequence[str], names: Sequence[str] | None, given: int | None = None) -> list[int]:
    """Positions of ``names`` among the ``training`` cameras (all of them when ``names`` is None).

    ``given`` is the number of input streams; it must equal the number of cameras selected.
    """
    from foldlab.embed import CameraMismatchError

    training = list(training)
    if names:
        unknown = [n for n in names if n not in training]
        if unknown:
            raise CameraMismatchError(
                f"camera(s) {', '.join(unknown)} not among the training cameras ({', '.join(training)})"
            )
        picked = [training.index(n) for n in names]
    else:
        picked = list(range(len(training)))
    if given is not None and given != len(picked):
        chosen = [training[i] for i in picked]
        raise CameraMismatchError(
            f"{given} video stream(s) given, but the model's experts have {len(picked)} camera(s) "
            f"({', '.join(chosen)}); give one video per training camera in that order, or name the cameras "
            f"the videos are with --camera-names (one of {', '.join(training)} each)"
        )
    return picked


def open_session(
    ckpt: str | Path,
    *,
    data: str | Path | None = None,
    experts_file: str | Path | None = None,
    camera_names: Sequence[str] | None = None,
    streams: int | None = None,
    device: str = "cpu",
    cache_dir: str | Path | None = None,
    options: Any = None,
    progress_bar: bool | None = None,
) -> Session:
    """Load ``ckpt``, read the experts of ``data`` (default: the training dataset recorded in the
    checkpoint), embed them (cached) and build the progress estimator for ``streams`` input cameras."""
    from foldlab.embed import Embedder
    from foldlab.evaluate.harness import EvalOptions, _bar, build_estimator, load_index_for

    options = options or EvalOptions()
    embedder = Embedder.from_checkpoint(ckpt, device=device, cache_dir=cache_dir)
    index = load_index_for(embedder, data, experts_file)
    embedder.check_cameras(list(index.cameras), what=f"dataset {index.root}")
    picked = select_cameras(index.cameras, camera_names, streams)
    experts = index.expert_demos()
    if not experts:
        raise FoldlabError(f"{index.root}: no expert demos to measure progress against (write experts.txt)")
    embs = [embedder.embed_demo(d)[picked] for d in _bar(experts, "embed experts", len(experts), progress_bar)]
    estimator = build_estimator(embs, options, experts)
    return Session(embedder, index, estimator, [index.cameras[i] for i in picked], options)

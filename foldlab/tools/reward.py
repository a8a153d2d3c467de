"""The progress metric as a reinforcement-learning reward (paper §1: "this metric can be used as a reward
function in a reinforcement learning setting").

>>> reward = ProgressReward("runs/quickstart/checkpoints/last.ckpt")     # experts from the training data
>>> reward.reset()
>>> r = reward.step(frames)          # (V, H, W, 3) uint8 RGB, one image per camera (or a dict name -> image)

``mode="delta"`` (default) rewards the change in progress since the previous step: a potential-based
shaping whose sum over an episode is the progress gained (the first step of an episode gives 0, since
there is no previous progress to compare with). ``mode="absolute"`` gives the progress itself.

With the ``rl`` extra (``pip install foldlab[rl]``), :class:`ProgressRewardWrapper` wraps a Gymnasium
environment whose observations (or ``render()`` images) are camera frames, and replaces or adds to its reward.
Gymnasium is imported only when the wrapper is used.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from foldlab.embed import CameraMismatchError, Embedder
from foldlab.errors import FoldlabError
from foldlab.progress import ProgressEstimator, ProgressStream
from foldlab.session import open_session

__all__ = ["ProgressReward", "ProgressRewardWrapper", "make_wrapper_class"]  # noqa: F822 - lazy, see __getattr__

MODES = ("delta", "absolute")


class ProgressReward:
    """Per-step reward from camera observations.

    Args:
        ckpt: a checkpoint path; experts come from ``data`` (default: the training dataset it records).
        embedder, estimator: instead of ``ckpt``, an :class:`foldlab.embed.Embedder` and a built
            :class:`foldlab.progress.ProgressEstimator` (e.g. a :class:`foldlab.session.Session`'s).
        mode: ``"delta"`` (progress gained since the last step) or ``"absolute"`` (progress now).
        scale: multiplies the reward.
        camera_names: the training cameras the observations show, in order (default: all of them).
        data, experts_file, device, cache_dir, trust: as for :func:`foldlab.session.open_session`.
        **options: :class:`foldlab.session.ScoringOptions` fields (aligner, fusion, max_step, ...); those
            not given are the ones the checkpoint's run was scored with.
    """

    def __init__(
        self,
        ckpt: str | Path | None = None,
        *,
        embedder: Embedder | None = None,
        estimator: ProgressEstimator | None = None,
        mode: str = "delta",
        scale: float = 1.0,
        camera_names: Sequence[str] | None = None,
        data: str | Path | None = None,
        experts_file: str | Path | None = None,
        device: str = "cpu",
        cache_dir: str | Path | None = None,
        trust: bool | None = None,
        **options: Any,
    ) -> None:
        if mode not in MODES:
            raise FoldlabError(f"ProgressReward: mode={mode!r}; accepted: {', '.join(MODES)}")
        if ckpt is not None:
            if embedder is not None or estimator is not None:
                raise FoldlabError("ProgressReward: give either ckpt, or embedder and estimator, not both")
            session = open_session(
                ckpt,
                data=data,
                experts_file=experts_file,
                camera_names=camera_names,
                device=device,
                cache_dir=cache_dir,
                options=options,  # those given; the others as the checkpoint's run was scored
                progress_bar=False,
                trust=trust,
            )
            embedder, estimator = session.embedder, session.estimator
            self.cameras: list[str] | None = session.cameras
        else:
            if embedder is None or estimator is None:
                raise FoldlabError("ProgressReward: needs ckpt=PATH, or both embedder= and estimator=")
            self.cameras = list(camera_names) if camera_names else None
        self.embedder = embedder
        self.estimator = estimator
        self.mode = mode
        self.scale = float(scale)
        self.progress: float = math.nan
        self.steps = 0
        self._stream: ProgressStream = self.estimator.stream()
        self.reset()

    def reset(self) -> None:
        """Start a new episode (a fresh online alignment against the experts)."""
        self._stream = self.estimator.stream()
        self.progress = math.nan
        self.steps = 0

    def _frames(self, observation: Any) -> np.ndarray:
        if isinstance(observation, Mapping):
            if self.cameras is None:
                raise FoldlabError(
                    "ProgressReward: a dict observation needs camera_names to order its images"
                )
            missing = [c for c in self.cameras if c not in observation]
            if missing:
                raise FoldlabError(
                    f"ProgressReward: observation has no image for camera(s) {', '.join(missing)}; "
                    f"keys are {', '.join(map(str, observation))}"
                )
            views = [np.asarray(observation[c]) for c in self.cameras]
        elif isinstance(observation, list | tuple):
            views = [np.asarray(v) for v in observation]
        else:
            arr = np.asarray(observation)
            views = [arr] if arr.ndim == 3 else list(arr)
        for v in views:
            if v.ndim != 3 or v.shape[-1] != 3 or v.dtype != np.uint8:
                raise FoldlabError(
                    f"ProgressReward: each camera image must be (H, W, 3) uint8 RGB; got {v.shape} {v.dtype}"
                )
        if self.cameras is not None and len(views) != len(self.cameras):
            raise CameraMismatchError(
                f"observation has {len(views)} camera image(s), the reward expects "
                f"{len(self.cameras)} ({', '.join(self.cameras)})"
            )
        shape = views[0].shape
        if any(v.shape != shape for v in views):
            import cv2

            views = [v if v.shape == shape else cv2.resize(v, (shape[1], shape[0])) for v in views]
        return np.stack(views)

    def step(self, observation: Any) -> float:
        """The reward for one observation: one image per camera, as (V, H, W, 3), a list, or a dict keyed
        by camera name. Also updates ``self.progress``."""
        emb = self.embedder.embed_images(self._frames(observation))
        p = float(self._stream.update(emb))
        previous = self.progress
        self.progress = p
        self.steps += 1
        if self.mode == "absolute":
            return self.scale * p
        return 0.0 if math.isnan(previous) else self.scale * (p - previous)


_WRAPPER: type | None = None


def make_wrapper_class() -> type:
    """Build (once) the Gymnasium wrapper class; raises a clear error when gymnasium is not installed."""
    global _WRAPPER
    if _WRAPPER is not None:
        return _WRAPPER
    try:
        import gymnasium
    except ImportError as exc:
        raise FoldlabError(
            "ProgressRewardWrapper needs gymnasium: pip install 'foldlab[rl]' (or pip install gymnasium)"
        ) from exc

    class ProgressRewardWrapper(gymnasium.Wrapper):
        """A Gymnasium wrapper whose reward comes from the progress metric.

        Args:
            env: the environment.
            reward: a :class:`ProgressReward`.
            frames: how to get the camera images: a callable ``obs -> images`` (default: the observation
                itself), or ``"render"`` to use ``env.render()`` (``render_mode="rgb_array"``).
            combine: ``"replace"`` the environment's reward, or ``"add"`` ``weight`` times the progress
                reward to it.
        ``info`` gains ``progress`` (the progress now), ``progress_reward`` and ``env_reward``.
        """

        def __init__(
            self,
            env: Any,
            reward: ProgressReward,
            *,
            frames: Callable[[Any], Any] | str | None = None,
            combine: str = "replace",
            weight: float = 1.0,
        ) -> None:
            super().__init__(env)
            if combine not in ("replace", "add"):
                raise FoldlabError(f"ProgressRewardWrapper: combine={combine!r}; accepted: 'replace', 'add'")
            self.progress_reward = reward
            self.frames = frames
            self.combine = combine
            self.weight = float(weight)

        def _images(self, obs: Any) -> Any:
            if self.frames == "render":
                return self.env.render()
            if callable(self.frames):
                return self.frames(obs)
            return obs

        def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
            obs, info = self.env.reset(**kwargs)
            self.progress_reward.reset()
            self.progress_reward.step(self._images(obs))  # the episode's starting progress
            info = dict(info)
            info["progress"] = self.progress_reward.progress
            return obs, info

        def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
            obs, env_reward, terminated, truncated, info = self.env.step(action)
            r = self.progress_reward.step(self._images(obs))
            info = dict(info)
            info.update(progress=self.progress_reward.progress, progress_reward=r, env_reward=env_reward)
            total = r if self.combine == "replace" else float(env_reward) + self.weight * r
            return obs, total, terminated, truncated, info

    _WRAPPER = ProgressRewardWrapper
    return _WRAPPER


def __getattr__(name: str) -> Any:
    # `from foldlab.tools.reward import ProgressRewardWrapper` imports gymnasium only then.
    if name == "ProgressRewardWrapper":
        return make_wrapper_class()
    raise AttributeError(f"module 'foldlab.tools.reward' has no attribute {name!r}")

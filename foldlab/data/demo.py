"""What every dataset reader returns: :class:`Demo`, :class:`DemoIndex`, the dataset error and warning."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from foldlab.errors import FoldlabError

__all__ = ["DatasetError", "DatasetWarning", "Demo", "DemoIndex"]


class DatasetError(FoldlabError):
    """A dataset that does not follow DATA.md; the message names the file and what is accepted."""


class DatasetWarning(UserWarning):
    """Something in a dataset that foldlab fixed up (e.g. trimmed frames) and the user may want to fix."""


@dataclass(frozen=True, eq=False)
class Demo:
    """One demo: V synchronised cameras of ``num_frames`` frames each.

    ``cameras`` maps camera name -> video file or frame folder, in the index's camera order.
    ``progress`` (float64, (T,)) and ``phase`` come from ``progress.csv`` and are for evaluation only.
    """

    id: str
    path: Path
    cameras: dict[str, Path]
    num_frames: int
    fps: float
    meta: dict = field(default_factory=dict)
    progress: np.ndarray | None = None
    phase: list[str] | None = None

    @property
    def duration(self) -> float:
        """Length of the demo in seconds."""
        return self.num_frames / self.fps


@dataclass
class DemoIndex:
    """All demos of a dataset, its cameras (sorted), its splits and its experts.

    ``experts_drawn`` / ``splits_drawn`` say whether the experts / splits were drawn by foldlab (no
    ``experts.txt`` / ``splits.json``); then :func:`~foldlab.data.write_experts` /
    :func:`~foldlab.data.write_splits` record the choice.
    """

    root: Path
    demos: dict[str, Demo]
    cameras: list[str]
    splits: dict[str, list[str]]
    experts: list[str]
    layout: str = "foldlab"
    experts_drawn: bool = False
    splits_drawn: bool = False
    seed: int = 0

    def split(self, name: str) -> list[Demo]:
        """The demos of split ``name`` (``train``, ``val`` or ``test``)."""
        if name not in self.splits:
            raise KeyError(f"unknown split {name!r}; accepted: {', '.join(self.splits)}")
        return [self.demos[i] for i in self.splits[name]]

    def expert_demos(self) -> list[Demo]:
        """The expert demos, in the order of ``experts``."""
        return [self.demos[i] for i in self.experts]

    def demo_number(self, demo_id: str) -> int:
        """The integer that stands for ``demo_id`` in training batches (its position in ``demos``)."""
        return self._numbers()[demo_id]

    def _numbers(self) -> dict[str, int]:
        numbers = self.__dict__.get("_numbers_cache")
        if numbers is None or len(numbers) != len(self.demos):
            numbers = {d: i for i, d in enumerate(self.demos)}
            self.__dict__["_numbers_cache"] = numbers
        return numbers

    def __len__(self) -> int:
        return len(self.demos)

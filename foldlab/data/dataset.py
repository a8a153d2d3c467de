""":func:`load_dataset`: a dataset folder -> :class:`DemoIndex`, read by the layout :data:`LAYOUTS` names.

Each layout reader turns a root into demos by id; the splits and experts are then the same for every layout
(:mod:`foldlab.data.splits`). Every bad input raises :class:`DatasetError` with the file that is wrong in its
message. Nothing under ``root`` is ever written: caches live elsewhere (:mod:`foldlab.data.cache`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from foldlab.data.demo import DatasetError, Demo, DemoIndex
from foldlab.data.demo_folder import read_demo_folders
from foldlab.data.folding import is_folding_layout, read_folding_demos
from foldlab.data.splits import build_index, check_fractions

__all__ = ["DEFAULT_LAYOUT", "LAYOUTS", "Layout", "load_dataset"]


@dataclass(frozen=True)
class Layout:
    """A dataset layout foldlab reads: ``read(root, fps=...)`` -> demos by id, and ``detect(root)``, which
    tells ``layout="auto"`` that a root is in this layout (None: the layout used when no other matches)."""

    read: Callable[..., dict[str, Demo]]
    detect: Callable[[Path], bool] | None
    description: str


LAYOUTS: dict[str, Layout] = {
    "foldlab": Layout(read_demo_folders, None, "DATA.md: <id>/<camera>.mp4 or <id>/<camera>/000000.png"),
    "folding": Layout(read_folding_demos, is_folding_layout, "the paper's: <id>/<view>/rgb/, annotations"),
}
DEFAULT_LAYOUT = "foldlab"


def _choose_layout(root: Path, layout: str) -> str:
    if layout != "auto":
        return layout
    found = (name for name, lay in LAYOUTS.items() if lay.detect is not None and lay.detect(root))
    return next(found, DEFAULT_LAYOUT)


def load_dataset(
    root: str | Path,
    *,
    fps: float | None = None,
    split_fractions: Sequence[float] = (0.8, 0.1, 0.1),
    seed: int = 0,
    expert_fraction: float = 0.05,
    layout: str = "auto",
) -> DemoIndex:
    """Read a dataset folder into a :class:`DemoIndex`.

    ``layout``: a name of :data:`LAYOUTS` (``"foldlab"``: DATA.md; ``"folding"``: the paper's public dataset,
    see :mod:`foldlab.data.folding`) or ``"auto"`` (the first layout that recognises ``root``, else
    ``"foldlab"``). ``fps`` is used where neither ``meta.json`` nor the video container gives a rate. Without
    ``splits.json`` the demos are split by a seeded random draw with ``split_fractions`` (train, val, test);
    without ``experts.txt`` ``expert_fraction`` of the training demos (at least one) are drawn as experts.
    """
    root = Path(root).expanduser()
    if not root.is_dir():
        raise DatasetError(f"{root}: dataset folder does not exist")
    if layout != "auto" and layout not in LAYOUTS:
        accepted = ", ".join(repr(n) for n in ("auto", *LAYOUTS))
        raise DatasetError(f"layout={layout!r}; accepted: {accepted}")
    fractions = check_fractions(split_fractions, expert_fraction)
    layout = _choose_layout(root, layout)
    demos = LAYOUTS[layout].read(root, fps=fps)
    return build_index(root, demos, fractions, seed, expert_fraction, layout)

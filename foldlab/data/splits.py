"""Splits and experts of a dataset, for demos read by any layout: from ``splits.json`` / ``experts.txt``, or
drawn with a seed and written next to a run's outputs (never into the dataset) so the draw can be repeated.
"""

from __future__ import annotations

import difflib
import math
import warnings
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np

from foldlab.atomic import atomic_write_text
from foldlab.data.demo import DatasetError, DatasetWarning, Demo, DemoIndex
from foldlab.data.format import (
    EXPERTS_FILE,
    SPLITS,
    SPLITS_FILE,
    format_id_list,
    format_splits,
    read_id_list,
    read_json_object,
)

__all__ = ["build_index", "check_fractions", "write_experts", "write_splits"]


def check_fractions(split_fractions: Sequence[float], expert_fraction: float) -> tuple[float, float, float]:
    """``split_fractions`` as three floats (train, val, test) after checking them and ``expert_fraction``."""
    try:
        fr = tuple(float(f) for f in split_fractions)
    except (TypeError, ValueError) as e:
        raise DatasetError(
            f"split_fractions={split_fractions!r}: expected three numbers (train, val, test)"
        ) from e
    if len(fr) != 3 or any(not math.isfinite(f) or f < 0 for f in fr) or abs(sum(fr) - 1.0) > 1e-6:
        raise DatasetError(
            f"split_fractions={split_fractions!r}: expected three non-negative numbers (train, val, test) "
            "summing to 1"
        )
    if fr[0] == 0:
        raise DatasetError(f"split_fractions={split_fractions!r}: the train fraction must be positive")
    if not 0.0 < expert_fraction <= 1.0:
        raise DatasetError(f"expert_fraction={expert_fraction!r}: expected a number in (0, 1]")
    return fr  # type: ignore[return-value]


def _suggest(name: str, demos: Iterable[str]) -> str:
    close = difflib.get_close_matches(name, list(demos), n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _read_splits(path: Path, demos: dict[str, Demo]) -> dict[str, list[str]]:
    data = read_json_object(path, f"with keys among {list(SPLITS)}")
    if set(data) - set(SPLITS):
        raise DatasetError(f"{path}: expected an object with keys among {list(SPLITS)}, got {sorted(data)}")
    splits: dict[str, list[str]] = {}
    owner: dict[str, str] = {}
    for name in SPLITS:
        ids = data.get(name, [])
        if not isinstance(ids, list) or not all(isinstance(i, str) for i in ids):
            raise DatasetError(f"{path}: {name!r} must be a list of demo ids (strings)")
        for i in ids:
            if i not in demos:
                raise DatasetError(f"{path}: {name!r} names unknown demo {i!r}{_suggest(i, demos)}")
            if i in owner:
                where = f"{owner[i]!r} and {name!r}" if owner[i] != name else f"{name!r} twice"
                raise DatasetError(f"{path}: demo {i!r} is in {where}; a demo belongs to one split")
            owner[i] = name
        splits[name] = list(ids)
    left = [i for i in demos if i not in owner]
    if left:
        warnings.warn(
            f"{path}: {len(left)} demo(s) are in no split and are not used (e.g. {left[0]!r})",
            DatasetWarning,
            stacklevel=4,
        )
    if not splits["train"]:
        raise DatasetError(f"{path}: 'train' is empty; training needs at least one demo")
    return splits


def _draw_splits(
    ids: list[str], fractions: tuple[float, float, float], seed: int, keep_in_train: set[str]
) -> dict[str, list[str]]:
    """Seeded per-demo split: a permutation of the sorted ids cut at the fractions (experts stay in train)."""
    n = len(ids)
    counts = [int(round(f * n)) for f in fractions]
    # Give every split with a positive fraction at least one demo when there are enough of them.
    for k in (1, 2):
        if fractions[k] > 0 and counts[k] == 0 and n >= 3:
            counts[k] = 1
    counts[0] = n - counts[1] - counts[2]
    while counts[0] < max(1, len(keep_in_train)):
        k = 1 if counts[1] >= counts[2] else 2
        counts[k] -= 1
        counts[0] += 1
    rng = np.random.default_rng([seed, 0x5EED])
    order = [ids[i] for i in rng.permutation(n)]
    pinned = [i for i in order if i in keep_in_train]
    rest = [i for i in order if i not in keep_in_train]
    n_free_train = counts[0] - len(pinned)
    train = sorted(pinned + rest[:n_free_train])
    val = sorted(rest[n_free_train : n_free_train + counts[1]])
    test = sorted(rest[n_free_train + counts[1] :])
    return {"train": train, "val": val, "test": test}


def _listed_experts(path: Path, root: Path, demos: dict[str, Demo]) -> list[str]:
    experts = read_id_list(path)
    for e in experts:
        if e not in demos:
            raise DatasetError(f"{path}: expert {e!r} is not a demo of {root}{_suggest(e, demos)}")
    if not experts:
        raise DatasetError(f"{path}: lists no expert ids; remove the file to have experts drawn")
    return list(dict.fromkeys(experts))


def _draw_experts(train: list[str], expert_fraction: float, seed: int) -> list[str]:
    train = sorted(train)
    k = min(len(train), max(1, int(round(expert_fraction * len(train)))))
    rng = np.random.default_rng([seed, 0xE4])
    return sorted(train[i] for i in rng.choice(len(train), size=k, replace=False))


def build_index(
    root: Path,
    demos: dict[str, Demo],
    fractions: tuple[float, float, float],
    seed: int,
    expert_fraction: float,
    layout: str,
) -> DemoIndex:
    """Splits and experts for demos read by any layout reader (``splits.json``/``experts.txt`` or drawn)."""
    cameras = list(next(iter(demos.values())).cameras)
    experts_path, splits_path = root / EXPERTS_FILE, root / SPLITS_FILE
    experts = _listed_experts(experts_path, root, demos) if experts_path.exists() else None
    if splits_path.exists():
        splits, splits_drawn = _read_splits(splits_path, demos), False
    else:
        splits, splits_drawn = _draw_splits(sorted(demos), fractions, seed, set(experts or ())), True
    experts_drawn = experts is None
    if experts is None:
        experts = _draw_experts(splits["train"], expert_fraction, seed)
    else:
        outside = [e for e in experts if e not in splits["train"]]
        if outside:
            warnings.warn(
                f"{experts_path}: expert(s) {outside} are not in the training split; experts are references "
                "and normally belong to train",
                DatasetWarning,
                stacklevel=3,
            )
    return DemoIndex(
        root=root,
        demos=dict(sorted(demos.items())),
        cameras=cameras,
        splits=splits,
        experts=experts,
        layout=layout,
        experts_drawn=experts_drawn,
        splits_drawn=splits_drawn,
        seed=seed,
    )


def _check_outside(index: DemoIndex, path: Path) -> None:
    root = index.root.resolve()
    p = path.resolve()
    if p == root or root in p.parents:
        raise DatasetError(
            f"{path}: refusing to write inside the dataset folder {index.root}; foldlab never modifies it"
        )


def write_experts(index: DemoIndex, path: str | Path) -> Path:
    """Write ``index.experts`` as an ``experts.txt`` (readable by :func:`~foldlab.data.load_dataset`) at
    ``path``.

    Meant for a run's output folder, so that a drawn choice can be repeated (copy it into the dataset, or
    compare runs). Refuses to write inside the dataset folder.
    """
    path = Path(path)
    _check_outside(index, path)
    how = "from experts.txt"
    if index.experts_drawn:
        how = f"drawn from the training split with seed {index.seed}"
    atomic_write_text(path, format_id_list(index.experts, comment=f"experts of {index.root} ({how})"))
    return path


def write_splits(index: DemoIndex, path: str | Path) -> Path:
    """Write ``index.splits`` as a ``splits.json`` at ``path`` (outside the dataset folder)."""
    path = Path(path)
    _check_outside(index, path)
    atomic_write_text(path, format_splits(index.splits))
    return path

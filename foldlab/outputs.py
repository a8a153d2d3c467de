"""Small helpers for what foldlab shows and writes, shared by the session, evaluation and the tools:
a progress bar that stays off when not on a terminal, strict JSON, and number formatting for tables."""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

__all__ = ["fmt", "jsonable", "progress_bar"]

T = TypeVar("T")


def progress_bar(iterable: Iterable[T], desc: str, total: int | None, enabled: bool | None) -> Iterable[T]:
    """``iterable`` wrapped in a tqdm bar; ``enabled=None`` shows it on a terminal only."""
    from tqdm.auto import tqdm

    return tqdm(
        iterable,
        desc=desc,
        total=total,
        disable=None if enabled is None else not enabled,
        leave=False,
        dynamic_ncols=True,
    )


def jsonable(obj: Any) -> Any:
    """NaN/inf -> None (strict JSON), numpy scalars/arrays -> Python, Paths -> str."""
    if isinstance(obj, Mapping):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        return jsonable(obj.item())
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, Path):
        return str(obj)
    if obj is None or isinstance(obj, str | int | bool):
        return obj
    return repr(obj)


def fmt(v: Any, digits: int = 3) -> str:
    """A table cell: ``-`` for a missing or non-finite number, else ``digits`` decimals."""
    if v is None:
        return "-"
    try:
        f = float(v)
    except (TypeError, ValueError):
        return str(v)
    return "-" if not math.isfinite(f) else f"{f:.{digits}f}"

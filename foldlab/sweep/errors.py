"""The sweep's error type, below every sweep module so that none imports another just for it."""

from __future__ import annotations

from foldlab.errors import FoldlabError

__all__ = ["SweepError"]


class SweepError(FoldlabError):
    """A sweep file, search space or study that cannot be used; the message names the field."""

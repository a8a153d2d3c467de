"""The error type for mistakes a user can act on (a bad file, field or value).

The ``foldlab`` command prints these as one line naming what was wrong, with exit status 2, and no
traceback; anything else is a bug and keeps its traceback. Subclasses: ``DatasetError`` (data layout),
``RegistryError`` (names and specs), and the errors of the other stages.
"""

from __future__ import annotations


class FoldlabError(ValueError):
    """A user-facing error; its message names the file, field or value and what would be accepted."""

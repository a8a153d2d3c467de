"""The files that ship inside foldlab: its configs and its example plugin, found by name from any folder.

In the repository they are the top-level ``configs/`` and ``plugins/`` folders. pyproject's ``package-dir``
installs them as the packages ``foldlab.share.configs`` and ``foldlab.share.plugins``: a wheel copies them
there, an editable install maps the names onto the repository's folders. So after ``pip install foldlab``,
``foldlab fit --config quickstart`` (or ``configs/quickstart.yaml``, or ``experiment/resnet18_frozen``) works
from an empty folder, while a path to a file of one's own keeps working as it always did.
"""

from __future__ import annotations

import difflib
import importlib.util
from dataclasses import dataclass
from pathlib import Path

from foldlab.errors import FoldlabError

__all__ = [
    "ConfigNotFoundError",
    "PackagedConfig",
    "configs_dir",
    "expand_config_args",
    "packaged_configs",
    "plugins_dir",
    "resolve_config",
]

_SUFFIXES = (".yaml", ".yml")
# The options whose value is a config file, in LightningCLI's (--config, -c) and foldlab's own commands.
_CONFIG_FLAGS = ("--config", "-c")


class ConfigNotFoundError(FoldlabError, FileNotFoundError):
    """``--config`` names neither a file nor a packaged config; the message lists the packaged ones."""


@dataclass(frozen=True)
class PackagedConfig:
    """A config that ships with foldlab: ``name`` is its path below the configs folder, without ``.yaml``."""

    name: str
    path: Path
    description: str


def _shipped_folder(package: str, repo_folder: str) -> Path:
    """Where ``foldlab.share.<package>`` lives: inside the install, or the repository's own folder."""
    spec = importlib.util.find_spec(f"foldlab.share.{package}")
    if spec is not None and spec.submodule_search_locations:
        return Path(next(iter(spec.submodule_search_locations)))
    # A source checkout on sys.path that was never installed: the folder beside the foldlab package.
    return Path(__file__).resolve().parents[2] / repo_folder


def configs_dir() -> Path:
    """The folder of the packaged configs (quickstart, paper, experiment/, sweep/)."""
    return _shipped_folder("configs", "configs")


def plugins_dir() -> Path:
    """The folder of the example plugins (``band_dtw.py``)."""
    return _shipped_folder("plugins", "plugins")


def _description(path: Path) -> str:
    """The first comment line of a config file: what it is for."""
    for line in path.read_text(encoding="utf-8").splitlines():
        text = line.strip()
        if text.startswith("#"):
            return text.lstrip("#").strip().rstrip(":")
        if text:
            break
    return ""


def packaged_configs() -> list[PackagedConfig]:
    """Every packaged config, sorted by name (``experiment/resnet18_frozen``, ``paper``, ...)."""
    root = configs_dir()
    files = sorted(p for p in root.rglob("*") if p.suffix in _SUFFIXES and p.is_file())
    return [PackagedConfig(p.relative_to(root).with_suffix("").as_posix(), p, _description(p)) for p in files]


def _looks_like_a_name(value: str) -> bool:
    # jsonargparse also takes a config given inline as YAML (--config '{trainer: ...}'): leave those alone.
    return bool(value) and not any(c in value for c in "{}[]\n") and ": " not in value


def resolve_config(value: str) -> str:
    """``value`` itself where it names an existing file, else the packaged config it names.

    A packaged config is named by its path below the configs folder, with or without ``.yaml`` and
    with or without a leading ``configs/``: ``quickstart``, ``experiment/resnet18_frozen``, ``sweep/quick``,
    ``configs/quickstart.yaml``. Raises :class:`ConfigNotFoundError` (listing the packaged names) when
    neither exists; inline YAML is returned unchanged.
    """
    if Path(value).expanduser().is_file() or not _looks_like_a_name(value):
        return value
    name = value.replace("\\", "/")
    name = name.removeprefix("./").removeprefix("configs/")
    for suffix in _SUFFIXES:
        name = name.removesuffix(suffix)
    root = configs_dir()
    for suffix in _SUFFIXES:
        candidate = root / f"{name}{suffix}"
        if candidate.is_file():
            return str(candidate)
    names = [c.name for c in packaged_configs()]
    close = difflib.get_close_matches(name, names, n=3, cutoff=0.5)
    hint = f" Did you mean {', '.join(map(repr, close))}?" if close else ""
    raise ConfigNotFoundError(
        f"--config {value!r}: no such file, and no packaged config of that name.{hint} "
        f"Packaged ({root}): {', '.join(names) or '(none)'}; `foldlab configs` describes them"
    )


def expand_config_args(argv: list[str]) -> list[str]:
    """``argv`` with every ``--config``/``-c`` value passed through :func:`resolve_config`."""
    out: list[str] = []
    take_next = False
    for arg in argv:
        if take_next:
            out.append(resolve_config(arg))
            take_next = False
            continue
        key, eq, value = arg.partition("=")
        if key in _CONFIG_FLAGS and eq:
            out.append(f"{key}={resolve_config(value)}")
        else:
            out.append(arg)
            take_next = arg in _CONFIG_FLAGS
    return out

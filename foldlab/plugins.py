"""Plugin loading: third-party registry entries, imported before any config or checkpoint is read.

Where plugins come from, in this order (each file, module and entry point is imported once):

* ``paths``: files or folders named by a config's ``plugins:`` list or ``--plugins``;
* ``FOLDLAB_PLUGINS``: ``os.pathsep``-separated files, folders or importable module names;
* a checkpoint's own record: the plugin files and modules that defined its backbone and miner
  (written by ``TCNModule.on_save_checkpoint``) and the modules of the ``class_path`` entries in its
  hyper-parameters; a file that is gone is skipped (``FOLDLAB_PLUGINS`` is the way to point at it);
* autoloaded unless ``FOLDLAB_DISABLE_PLUGIN_AUTOLOAD=1``: ``./plugins/*.py`` of the working directory, the
  ``foldlab.plugins`` entry-point group (the module is imported; it registers by decorator) and the
  per-registry groups ``foldlab.backbones``, ``foldlab.miners``, ``foldlab.aligners``, ``foldlab.fusions``
  (``name = "pkg.module:Class"``; imported lazily, when the name is first built).

A plugin that fails to import is reported (a ``RuntimeWarning`` and :data:`PLUGIN_ERRORS`) with its name
and where it was, and start-up goes on without it.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import os
import sys
import warnings
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from importlib.metadata import entry_points
from pathlib import Path
from typing import Any

from foldlab import registry

__all__ = ["ENTRY_POINT_GROUP", "PLUGIN_ERRORS", "PluginError", "checkpoint_plugins", "load_plugins",
           "plugin_origin"]

ENTRY_POINT_GROUP = "foldlab.plugins"
DISABLE_ENV = "FOLDLAB_DISABLE_PLUGIN_AUTOLOAD"
CHECKPOINT_KEY = "foldlab_plugins"  # in a checkpoint: [{"module": ..., "file": ...}, ...]


@dataclass(frozen=True)
class PluginError:
    """A plugin that failed to load: its name, where it was looked for, and why."""

    name: str
    location: str
    error: str


PLUGIN_ERRORS: list[PluginError] = []
_loaded: set[str] = set()  # resolved files, module names and entry points already handled
_code: dict[str, str] = {}  # a loaded plugin's file (or package folder) -> the plugin's name


def load_plugins(
    paths: Iterable[str | os.PathLike[str]] = (),
    *,
    checkpoint: str | os.PathLike[str] | Mapping[str, Any] | None = None,
    autoload: bool | None = None,
) -> list[PluginError]:
    """Load plugins from ``paths``, ``FOLDLAB_PLUGINS``, a checkpoint's record, ``./plugins/`` and entry
    points.

    ``checkpoint`` is a checkpoint file or its loaded dict. ``autoload`` (default: on unless
    ``FOLDLAB_DISABLE_PLUGIN_AUTOLOAD`` is set) covers ``./plugins/`` and entry points; explicit paths,
    ``FOLDLAB_PLUGINS`` and the checkpoint's record always load. Idempotent. Returns the errors seen so far.
    """
    if autoload is None:
        autoload = os.environ.get(DISABLE_ENV, "") in ("", "0", "false", "False")
    _cwd_on_path()
    locations = [str(p) for p in paths]
    locations += [p for p in os.environ.get("FOLDLAB_PLUGINS", "").split(os.pathsep) if p]
    if autoload and Path("plugins").is_dir():
        locations.append("plugins")
    for location in locations:
        if Path(location).expanduser().exists() or location.endswith(".py") or os.sep in location:
            for file in _plugin_files(location):
                _load_file(file)
        else:
            _load_module(location, f"module {location}")
    if checkpoint is not None:
        for origin in checkpoint_plugins(checkpoint):
            _load_recorded(origin)
    if autoload:
        _load_entry_points()
    return list(PLUGIN_ERRORS)


def plugin_in_traceback(exc: BaseException) -> tuple[str, str, int] | None:
    """``(plugin name, file, line)`` of the innermost traceback frame that runs a loaded plugin's code, if
    any:
    an exception raised inside a plugin is the plugin author's to fix, and is reported as such."""
    tb, found = exc.__traceback__, None
    while tb is not None:
        file = tb.tb_frame.f_code.co_filename
        inside = (n for root, n in _code.items() if file.startswith(root + os.sep))  # a package plugin
        name = _code.get(file) or next(inside, None)
        if name is not None:
            found = (name, file, tb.tb_lineno)
        tb = tb.tb_next
    return found


def _remember_code(name: str, module: Any) -> None:
    file = getattr(module, "__file__", None)
    if file:
        file = str(Path(file).resolve())
        _code[str(Path(file).parent) if Path(file).name == "__init__.py" else file] = name


def plugin_origin(obj: Any) -> dict[str, str] | None:
    """Where a plugin object comes from (``{"module", "file"}``), or None for foldlab's own objects."""
    module = getattr(obj, "__module__", "") or ""
    if not module or module.split(".")[0] == "foldlab":
        return None
    file = getattr(sys.modules.get(module), "__file__", None) or ""
    return {"module": module, "file": str(Path(file).resolve()) if file else ""}


def checkpoint_plugins(checkpoint: str | os.PathLike[str] | Mapping[str, Any]) -> list[dict[str, str]]:
    """The plugin modules a checkpoint names: its recorded origins and its hyper-parameters' class_paths."""
    ckpt: Any = checkpoint
    if not isinstance(checkpoint, Mapping):
        path = Path(checkpoint).expanduser()
        if not path.is_file():
            return []  # the command that reads the checkpoint reports a missing one itself
        try:
            import torch

            ckpt = torch.load(path, map_location="cpu", weights_only=True, mmap=True)  # tensors stay on disk
        except Exception:  # unreadable or untrusted: the checkpoint loader reports it, with its own rules
            return []
    if not isinstance(ckpt, Mapping):
        return []
    found = [dict(o) for o in ckpt.get(CHECKPOINT_KEY) or [] if isinstance(o, Mapping)]
    for value in _walk(ckpt.get("hyper_parameters") or {}):
        if isinstance(value, Mapping) and isinstance(value.get("class_path"), str):
            module = value["class_path"].rpartition(".")[0]
            if module and module.split(".")[0] != "foldlab":
                found.append({"module": module, "file": ""})
    return found


def _walk(value: Any) -> Iterable[Any]:
    yield value
    if isinstance(value, Mapping):
        for v in value.values():
            yield from _walk(v)
    elif isinstance(value, (list, tuple)):
        for v in value:
            yield from _walk(v)


def _load_recorded(origin: Mapping[str, str]) -> None:
    """A checkpoint's plugin: by module name where it imports from here, else by its file if it is there."""
    module, file = origin.get("module", ""), origin.get("file", "")
    if module in sys.modules or (file and Path(file).resolve().as_posix() in _loaded):
        return
    if file and Path(file).is_file() and not _importable(module):
        _load_file(Path(file))
    elif module and _importable(module):
        _load_module(module, f"module {module}")


def _importable(module: str) -> bool:
    try:
        return bool(module) and importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):
        return False


def _report(name: str, location: str, exc: BaseException) -> None:
    err = PluginError(name, location, f"{type(exc).__name__}: {exc}")
    PLUGIN_ERRORS.append(err)
    warnings.warn(f"foldlab plugin {name!r} ({location}) failed to load and is skipped: {err.error}",
                  RuntimeWarning, stacklevel=4)


def _plugin_files(location: str | os.PathLike[str]) -> list[Path]:
    path = Path(location).expanduser()
    if path.is_dir():
        return sorted(p for p in path.glob("*.py") if not p.name.startswith("_"))
    return [path]


def _load_module(module: str, source: str) -> bool:
    if module in _loaded:
        return True
    _loaded.add(module)
    with registry.registering_from(source):
        try:
            imported = importlib.import_module(module)
        except Exception as exc:  # a broken plugin must not take start-up down
            _report(module, source, exc)
            return False
    _remember_code(module, imported)
    registry.LOOKED_IN.append(source)
    return True


def _load_file(path: Path) -> bool:
    """Import one plugin file; a failure is reported, not raised. True if it loaded."""
    file = path.expanduser().resolve()
    key = file.as_posix()
    if key in _loaded:
        return True
    _loaded.add(key)
    if not file.is_file():
        _report(file.stem, str(file), FileNotFoundError("no such plugin file"))
        return False
    dotted = _dotted_name(file)
    existing = sys.modules.get(dotted) if dotted else None
    imported = existing is not None and getattr(existing.__spec__, "name", None) == dotted  # not our alias
    if imported and Path(getattr(existing, "__file__", "") or "").resolve() == file:
        _remember_code(file.stem, existing)
        return True  # already imported through a class_path
    # One module name whatever the working directory: numba's cache (cache=True kernels) re-imports a
    # plugin by the name it was compiled under. Its dotted name, where it has one, is an alias.
    module_name = f"foldlab_plugin_{file.stem}"
    taken = sys.modules.get(module_name)
    if taken is not None and Path(getattr(taken, "__file__", "") or "").resolve() != file:
        module_name = f"foldlab_plugin_{hashlib.sha1(key.encode()).hexdigest()[:8]}_{file.stem}"
    spec = importlib.util.spec_from_file_location(module_name, file)
    if spec is None or spec.loader is None:
        _report(file.stem, str(file), ImportError("not an importable Python file"))
        return False
    module = importlib.util.module_from_spec(spec)
    sys.modules[module_name] = module
    if dotted and not imported:
        sys.modules[dotted] = module  # so that `class_path: plugins.x.Y` finds this very module
    with registry.registering_from(f"plugin file {file}"):
        try:
            spec.loader.exec_module(module)
        except Exception as exc:  # a broken plugin must not take start-up down
            for name in (module_name, dotted):
                if name and sys.modules.get(name) is module:
                    del sys.modules[name]
            _report(file.stem, str(file), exc)
            return False
    _remember_code(file.stem, module)
    registry.LOOKED_IN.append(str(file))
    return True


def _dotted_name(file: Path) -> str | None:
    """The importable dotted name of a plugin file from the working directory or ``sys.path``, if any."""
    for entry in [os.getcwd(), *sys.path]:
        try:
            rel = file.with_suffix("").relative_to(Path(entry or ".").resolve())
        except (ValueError, OSError):
            continue
        if rel.parts and all(part.isidentifier() for part in rel.parts):
            return ".".join(rel.parts)
    return None


def _load_entry_points() -> None:
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        dist = getattr(ep.dist, "name", "?") if ep.dist else "?"
        key = f"entry point {ENTRY_POINT_GROUP}:{ep.name}={ep.value}"
        if key in _loaded:
            continue
        _loaded.add(key)
        with registry.registering_from(f"entry point {ep.name} ({dist})"):
            try:
                loaded = ep.load()
                _remember_code(ep.name, sys.modules.get(ep.module, loaded))
            except Exception as exc:
                _report(ep.name, f"entry point {ep.value} of {dist}", exc)
                continue
        registry.LOOKED_IN.append(f"entry point {ep.name}")
    for name, reg in registry.REGISTRIES.items():  # e.g. [project.entry-points."foldlab.aligners"]
        for ep in entry_points(group=f"foldlab.{name}"):
            dist = getattr(ep.dist, "name", "?") if ep.dist else "?"
            reg.add_lazy(ep.name, ep.value, f"entry point {ep.name} ({dist})")


def _cwd_on_path() -> None:
    # So that `class_path: plugins.x.Y` resolves from the project folder, as LightningCLI users expect.
    if os.getcwd() not in sys.path:
        sys.path.insert(0, os.getcwd())

"""Plugin registries: name -> factory, for backbones, miners, aligners and fusions.

A third party adds an entry in one of three ways, none of which touches foldlab's code:

* a Python file (``plugins/my_aligner.py`` or any path) named in a config's ``plugins:`` list, in the
  ``FOLDLAB_PLUGINS`` environment variable (``os.pathsep``-separated files or folders), or simply
  placed in ``./plugins/`` of the working directory;
* an installed package declaring the entry-point group ``foldlab.plugins`` (the entry point's module
  is imported; it registers by decorator);
* a ``class_path`` (``plugins.my_aligner.MyAligner`` or ``my_pkg.MyAligner``) in a config entry.

Plugins are loaded before a config is parsed (``load_plugins``), so names in YAML resolve. A plugin
that fails to import is reported with its name and path, and start-up goes on without it.
``FOLDLAB_DISABLE_PLUGIN_AUTOLOAD=1`` switches off entry points and ``./plugins/``.
"""

from __future__ import annotations

import contextlib
import difflib
import fnmatch
import importlib
import importlib.util
import inspect
import os
import sys
import warnings
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from importlib.metadata import entry_points
from pathlib import Path
from typing import Any

from foldlab.errors import FoldlabError

__all__ = [
    "ALIGNERS",
    "BACKBONES",
    "FUSIONS",
    "MINERS",
    "REGISTRIES",
    "PluginError",
    "Registry",
    "RegistryError",
    "load_plugins",
]

ENTRY_POINT_GROUP = "foldlab.plugins"
BUILTIN = "built-in"

# Where the entries being registered right now come from; set while a plugin is imported.
_current_source: str | None = None


class RegistryError(FoldlabError, KeyError):
    """A lookup or registration that cannot be done; the message says what would be accepted."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


@dataclass(frozen=True)
class PluginError:
    """A plugin that failed to load: its name, where it was looked for, and why."""

    name: str
    location: str
    error: str


@dataclass(frozen=True)
class Entry:
    name: str
    factory: Callable[..., Any]
    source: str


class Registry:
    """A named table of factories (classes or functions) that configs refer to by name.

    >>> ALIGNERS.register(name="band_dtw")(BandDTW)      # or as a decorator
    >>> ALIGNERS.build("band_dtw", band=10)
    >>> ALIGNERS.build({"name": "band_dtw", "band": 10})
    >>> ALIGNERS.build({"class_path": "plugins.band.BandDTW", "init_args": {"band": 10}})
    >>> ALIGNERS.list("dtw*")
    """

    def __init__(self, name: str, locations: tuple[str, ...] = ()) -> None:
        self.name = name
        self._entries: dict[str, Entry] = {}
        # Modules that hold the built-ins: imported on first lookup, so importing the registry is cheap.
        self._locations = locations
        self._imported = not locations

    # -- registration ---------------------------------------------------------------------------
    def register(
        self, obj: Callable[..., Any] | None = None, *, name: str | None = None, force: bool = False
    ) -> Any:
        """Register ``obj`` under ``name`` (default: its own ``__name__``); usable as a decorator.

        Registering a taken name is an error unless ``force=True``, which replaces the entry.
        """

        def add(target: Callable[..., Any]) -> Callable[..., Any]:
            key = name or getattr(target, "__name__", None)
            if not key or not isinstance(key, str):
                raise RegistryError(f"{self.name}: cannot register {target!r} without a name")
            old = self._entries.get(key)
            if old is not None and not force and not _same_definition(old.factory, target):
                raise RegistryError(
                    f"{self.name}: the name {key!r} is already registered (from {old.source}); "
                    f"pass force=True to override it, or choose another name"
                )
            self._entries[key] = Entry(key, target, _current_source or _source_of(target))
            return target

        if obj is None:
            return add
        return add(obj)

    def unregister(self, name: str) -> None:
        self._entries.pop(name, None)

    # -- lookup ---------------------------------------------------------------------------------
    def _ensure_builtins(self) -> None:
        if not self._imported:
            self._imported = True
            for module in self._locations:
                importlib.import_module(module)

    def get(self, name: str) -> Callable[..., Any]:
        """The factory registered as ``name``; also accepts a short class name or a dotted class path."""
        self._ensure_builtins()
        if name in self._entries:
            return self._entries[name].factory
        by_class = [e for e in self._entries.values() if getattr(e.factory, "__name__", None) == name]
        if len(by_class) == 1:
            return by_class[0].factory
        if "." in name:
            return _import_object(name, self.name)
        close = difflib.get_close_matches(name, list(self._entries), n=3, cutoff=0.5)
        hint = f" Did you mean {', '.join(map(repr, close))}?" if close else ""
        raise RegistryError(
            f"{self.name}: {name!r} is not registered.{hint} Registered: {', '.join(self.list()) or '(none)'}. "
            f"Looked in: built-ins ({', '.join(self._locations) or '-'}), plugins loaded from "
            f"{', '.join(_loaded_plugin_locations) or '(none)'}; a dotted class_path is imported directly."
        )

    def source(self, name: str) -> str:
        self._ensure_builtins()
        return self._entries[name].source

    def list(self, include: str = "*", exclude: str | None = None) -> list[str]:
        """Registered names matching the wildcard ``include`` and not ``exclude``, sorted."""
        self._ensure_builtins()
        names = sorted(n for n in self._entries if fnmatch.fnmatchcase(n, include))
        if exclude:
            names = [n for n in names if not fnmatch.fnmatchcase(n, exclude)]
        return names

    def entries(self) -> list[Entry]:
        self._ensure_builtins()
        return [self._entries[n] for n in sorted(self._entries)]

    def __contains__(self, name: object) -> bool:
        self._ensure_builtins()
        return name in self._entries

    def __iter__(self) -> Iterator[str]:
        return iter(self.list())

    def __len__(self) -> int:
        self._ensure_builtins()
        return len(self._entries)

    def __repr__(self) -> str:
        return f"Registry({self.name!r}, {len(self)} entries)"

    # -- building -------------------------------------------------------------------------------
    def build(self, spec: Any, /, **kwargs: Any) -> Any:
        """Build an object from a config entry.

        ``spec`` is a registered name (``"dtw"``), a mapping ``{"name": "dtw", **kwargs}``, a
        LightningCLI-style mapping ``{"class_path": "pkg.Cls", "init_args": {...}}``, or an object
        that is already built (returned as it is). ``kwargs`` are added to the spec's own.
        Keyword arguments left ``None`` in ``kwargs`` are dropped, so a default stays a default.
        """
        kwargs = {k: v for k, v in kwargs.items() if v is not None}
        if isinstance(spec, str):
            factory, args = self.get(spec), {}
        elif isinstance(spec, Mapping):
            spec = dict(spec)
            if "class_path" in spec:
                factory = self.get(spec.pop("class_path"))
                args = dict(spec.pop("init_args", None) or {})
                if spec:
                    raise RegistryError(
                        f"{self.name}: unexpected keys {sorted(spec)} beside class_path; "
                        f"put arguments under init_args"
                    )
            elif "name" in spec:
                factory = self.get(spec.pop("name"))
                args = spec
            else:
                raise RegistryError(
                    f"{self.name}: a config entry needs 'name' (one of {', '.join(self.list())}) "
                    f"or 'class_path'; got keys {sorted(spec)}"
                )
        elif callable(spec) and not inspect.isclass(spec) and not inspect.isfunction(spec):
            return spec  # an instance (e.g. a callable aligner object) already built
        elif spec is None:
            raise RegistryError(f"{self.name}: no spec given; expected one of {', '.join(self.list())}")
        else:
            return spec
        args.update(kwargs)
        try:
            return factory(**args)
        except TypeError as exc:
            try:
                sig = str(inspect.signature(factory))
            except (TypeError, ValueError):
                sig = "(...)"
            raise RegistryError(
                f"{self.name}: cannot build {getattr(factory, '__name__', factory)!r} with "
                f"arguments {sorted(args)}: {exc}. It accepts {sig}"
            ) from exc


def _same_definition(a: Any, b: Any) -> bool:
    # The same class defined again by a re-import of its module (a plugin file loaded by path and
    # imported by a class_path, importlib.reload) replaces itself rather than clashing.
    key = lambda o: (getattr(o, "__module__", None), getattr(o, "__qualname__", None))  # noqa: E731
    return a is b or key(a) == key(b)


def _source_of(obj: Any) -> str:
    module = getattr(obj, "__module__", "") or ""
    return BUILTIN if module.split(".")[0] == "foldlab" else f"module {module}"


def _import_object(path: str, registry: str) -> Any:
    module_name, _, attr = path.rpartition(".")
    _ensure_cwd_on_path()
    try:
        module = importlib.import_module(module_name)
        return getattr(module, attr)
    except (ImportError, AttributeError) as exc:
        raise RegistryError(
            f"{registry}: cannot import class_path {path!r}: {exc}. A class_path is 'module.Class' "
            f"importable from the working directory or an installed package"
        ) from exc


def _ensure_cwd_on_path() -> None:
    # So that `class_path: plugins.x.Y` resolves from the project folder, as LightningCLI users expect.
    cwd = os.getcwd()
    if cwd not in sys.path:
        sys.path.insert(0, cwd)


BACKBONES = Registry("backbones", ("foldlab.backbones",))
MINERS = Registry("miners", ("foldlab.miners",))
ALIGNERS = Registry("aligners", ("foldlab.aligners",))
FUSIONS = Registry("fusions", ("foldlab.fusion",))
REGISTRIES: dict[str, Registry] = {r.name: r for r in (BACKBONES, MINERS, ALIGNERS, FUSIONS)}

# -- plugin loading -------------------------------------------------------------------------------
PLUGIN_ERRORS: list[PluginError] = []
_loaded_plugin_locations: list[str] = []
_loaded_files: set[Path] = set()
_loaded_entry_points: set[str] = set()


@contextlib.contextmanager
def _loading_from(source: str) -> Iterator[None]:
    global _current_source
    previous, _current_source = _current_source, source
    try:
        yield
    finally:
        _current_source = previous


def _report(name: str, location: str, exc: BaseException) -> None:
    err = PluginError(name, location, f"{type(exc).__name__}: {exc}")
    PLUGIN_ERRORS.append(err)
    warnings.warn(
        f"foldlab plugin {name!r} ({location}) failed to load and is skipped: {err.error}",
        RuntimeWarning,
        stacklevel=3,
    )


def load_plugin_file(path: str | os.PathLike[str]) -> bool:
    """Import one plugin file (each file once); a failure is reported, not raised. True if it loaded."""
    file = Path(path).expanduser().resolve()
    if file in _loaded_files:
        return True
    name = file.stem
    if not file.is_file():
        _report(name, str(file), FileNotFoundError("no such plugin file"))
        return False
    module_name = _module_name_for(file)
    _ensure_cwd_on_path()
    existing = sys.modules.get(module_name)
    if existing is not None and Path(getattr(existing, "__file__", "") or "").resolve() == file:
        _loaded_files.add(file)  # already imported through a class_path
        return True
    if existing is not None:
        module_name = f"foldlab_plugin_{abs(hash(str(file)))}_{name}"
    spec = importlib.util.spec_from_file_location(module_name, file)
    if spec is None or spec.loader is None:
        _report(name, str(file), ImportError("not an importable Python file"))
        return False
    module = importlib.util.module_from_spec(spec)
    sys.modules[module_name] = module
    with _loading_from(f"plugin file {file}"):
        try:
            spec.loader.exec_module(module)
        except Exception as exc:  # a broken plugin must not take start-up down
            sys.modules.pop(module_name, None)
            _report(name, str(file), exc)
            return False
    _loaded_files.add(file)
    _loaded_plugin_locations.append(str(file))
    return True


def _module_name_for(file: Path) -> str:
    """The name a plugin file is imported under: its importable dotted name where it has one (so that a
    ``class_path`` naming it finds the same module), else a private ``foldlab_plugin_<stem>``."""
    for entry in [os.getcwd(), *sys.path]:
        try:
            rel = file.with_suffix("").relative_to(Path(entry or ".").resolve())
        except (ValueError, OSError):
            continue
        if rel.parts and all(part.isidentifier() for part in rel.parts):
            return ".".join(rel.parts)
    return f"foldlab_plugin_{file.stem}"


def _plugin_files(location: str | os.PathLike[str]) -> list[Path]:
    path = Path(location).expanduser()
    if path.is_dir():
        return sorted(p for p in path.glob("*.py") if not p.name.startswith("_"))
    return [path]


def load_entry_points() -> None:
    """Import every module declared in the ``foldlab.plugins`` entry-point group (each once)."""
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        if ep.value in _loaded_entry_points:
            continue
        _loaded_entry_points.add(ep.value)
        dist = getattr(ep.dist, "name", "?") if ep.dist else "?"
        with _loading_from(f"entry point {ep.name} ({dist})"):
            try:
                ep.load()
            except Exception as exc:
                _report(ep.name, f"entry point {ep.value} of {dist}", exc)
                continue
        _loaded_plugin_locations.append(f"entry point {ep.name}")


def load_plugins(paths: list[str] | tuple[str, ...] = (), *, autoload: bool | None = None) -> list[PluginError]:
    """Load plugins from ``paths``, ``FOLDLAB_PLUGINS``, ``./plugins/`` and entry points.

    ``autoload`` (default: on unless ``FOLDLAB_DISABLE_PLUGIN_AUTOLOAD`` is set) covers entry points and
    ``./plugins/``; explicit paths and ``FOLDLAB_PLUGINS`` always load. Returns the errors seen so far.
    """
    if autoload is None:
        autoload = os.environ.get("FOLDLAB_DISABLE_PLUGIN_AUTOLOAD", "") in ("", "0", "false", "False")
    for registry in REGISTRIES.values():  # built-ins first, so a plugin cannot silently shadow one
        registry._ensure_builtins()
    locations: list[str] = list(paths)
    env = os.environ.get("FOLDLAB_PLUGINS", "")
    locations += [p for p in env.split(os.pathsep) if p]
    if autoload and Path("plugins").is_dir():
        locations.append("plugins")
    for location in locations:
        for file in _plugin_files(location):
            load_plugin_file(file)
    if autoload:
        load_entry_points()
    return list(PLUGIN_ERRORS)

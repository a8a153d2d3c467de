"""Registries: name -> factory, for backbones, miners, aligners and fusions.

A config names an entry by its registered name (``"dtw"``), by a mapping (``{name: dtw, window: 5}``),
by a LightningCLI-style ``{class_path: pkg.Cls, init_args: {...}}``, or passes an object already built.
The built-ins are a static table (name -> module), imported only when an entry is built, so listing
names costs no torch import. Third-party entries come from plugins (:mod:`foldlab.plugins`), which
the ``foldlab`` command loads before it parses anything.
"""

from __future__ import annotations

import contextlib
import difflib
import fnmatch
import importlib
import inspect
import os
import sys
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from typing import Any

from foldlab.errors import FoldlabError

__all__ = [
    "ALIGNERS",
    "BACKBONES",
    "BUILTIN",
    "BackboneSpec",
    "FUSIONS",
    "MINERS",
    "MinerSpec",
    "REGISTRIES",
    "Registry",
    "RegistryError",
    "Spec",
    "registering_from",
]

BUILTIN = "built-in"
# Where plugins were loaded from (foldlab.plugins appends), for the "not registered" message.
LOOKED_IN: list[str] = []
_current_source: list[str] = []  # the plugin being imported right now (a stack)


class RegistryError(FoldlabError, KeyError):
    """A lookup, registration or spec that cannot be done; the message says what would be accepted."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


@dataclass(frozen=True)
class Entry:
    name: str
    factory: Callable[..., Any] | None  # None: a built-in or entry point not imported yet
    source: str
    location: str  # "module.qualname" once imported, else the module (or entry point) that defines it


class Registry:
    """A named table of factories (classes or functions) that configs refer to by name.

    >>> ALIGNERS.register(name="band_dtw")(BandDTW)      # or as a decorator
    >>> ALIGNERS.build({"name": "band_dtw", "band": 10})
    >>> ALIGNERS.list("dtw*")
    """

    def __init__(self, name: str, builtins: Mapping[str, str] | None = None) -> None:
        self.name = name
        self.builtins = dict(builtins or {})  # name -> module
        self._entries: dict[str, Entry] = {n: Entry(n, None, BUILTIN, m) for n, m in self.builtins.items()}

    def register(self, obj: Any = None, *, name: str | None = None, force: bool = False) -> Any:
        """Register ``obj`` under ``name`` (default: its ``__name__``); usable as a decorator.

        A taken name is refused unless ``force=True`` (the same definition imported again replaces itself).
        """

        def add(target: Any) -> Any:
            key = name or getattr(target, "__name__", None)
            if not isinstance(key, str) or not key:
                raise RegistryError(f"{self.name}: cannot register {target!r} without a name")
            old = self._entries.get(key)
            module = getattr(target, "__module__", "") or ""
            if old is not None and not force:
                same = old.factory is None and module == old.location.partition(":")[0]
                if not same and not _same_definition(old.factory, target):
                    raise RegistryError(
                        f"{self.name}: the name {key!r} is already registered (from {old.source}); "
                        f"pass force=True to override it, or choose another name"
                    )
            source = old.source if old is not None and old.factory is None and not force else None
            source = source or (_current_source[-1] if _current_source else _source_of(module))
            where = f"{module}.{getattr(target, '__qualname__', key)}"
            self._entries[key] = Entry(key, target, source, where)
            return target

        return add if obj is None else add(obj)

    def add_lazy(self, name: str, location: str, source: str) -> None:
        """Register ``name`` as ``module[:attr]``, imported when first built (entry points)."""
        if name not in self._entries:
            self._entries[name] = Entry(name, None, source, location)

    def get(self, name: str) -> Callable[..., Any]:
        """The factory registered as ``name``; also accepts a short class name or a dotted class path."""
        entry = self._entries.get(name)
        if entry is None and name.isidentifier():  # a short class name: it needs every module imported
            for other in list(self._entries):
                with contextlib.suppress(RegistryError):  # a broken plugin is reported when it is named
                    self._resolve(other)
            found = [e for e in self._entries.values() if getattr(e.factory, "__name__", None) == name]
            entry = found[0] if len(found) == 1 else None
        if entry is not None:
            return self._resolve(entry.name)
        if "." in name:
            return _import_object(name, self.name)
        close = difflib.get_close_matches(name, list(self._entries), n=3, cutoff=0.5)
        hint = f" Did you mean {', '.join(map(repr, close))}?" if close else ""
        raise RegistryError(
            f"{self.name}: {name!r} is not registered.{hint} Registered: "
            f"{', '.join(self.list()) or '(none)'}. "
            f"Looked in: built-ins, plugins loaded from {', '.join(LOOKED_IN) or '(none)'}; "
            f"a dotted class_path is imported directly."
        )

    def _resolve(self, name: str) -> Callable[..., Any]:
        entry = self._entries[name]
        if entry.factory is not None:
            return entry.factory
        module, _, attr = entry.location.partition(":")
        try:
            with registering_from(entry.source):
                imported = importlib.import_module(module)
                obj = getattr(imported, attr) if attr else None
        except Exception as exc:  # a broken plugin names itself, not a traceback deep in importlib
            raise RegistryError(
                f"{self.name}: {name!r} ({entry.source}) failed to import from {entry.location}: "
                f"{type(exc).__name__}: {exc}"
            ) from exc
        if obj is not None and self._entries[name].factory is None:  # an entry point's object, not decorated
            self._entries[name] = Entry(name, obj, entry.source, f"{obj.__module__}.{obj.__qualname__}")
        if self._entries[name].factory is None:
            raise RegistryError(f"{self.name}: importing {module} did not register {name!r} (a stale table)")
        return self._entries[name].factory

    def source(self, name: str) -> str:
        return self._entries[name].source

    def list(self, include: str = "*", exclude: str | None = None) -> list[str]:
        """Names matching the wildcard ``include`` and not ``exclude``, sorted (imports nothing)."""
        names = sorted(n for n in self._entries if fnmatch.fnmatchcase(n, include))
        return [n for n in names if not (exclude and fnmatch.fnmatchcase(n, exclude))]

    def entries(self) -> list[Entry]:
        return [self._entries[n] for n in self.list()]

    def __contains__(self, name: object) -> bool:
        return name in self._entries

    def __repr__(self) -> str:
        return f"Registry({self.name!r}, {len(self._entries)} entries)"

    def resolve_spec(self, spec: Any, /, **kwargs: Any) -> tuple[Callable[..., Any], dict[str, Any]]:
        """The factory and arguments a spec names, checked against the factory's signature (nothing built).

        ``spec``: a name, ``{"name": ..., **options}`` or ``{"class_path": ..., "init_args": {...}}``.
        ``kwargs`` are added to the spec's own; those left ``None`` are dropped (a default stays a default).
        """
        if isinstance(spec, str):
            factory, args = self.get(spec), {}
        elif isinstance(spec, Mapping) and "class_path" in spec:
            spec = dict(spec)
            factory, args = self.get(spec.pop("class_path")), dict(spec.pop("init_args", None) or {})
            if spec:
                raise RegistryError(
                    f"{self.name}: unexpected keys {sorted(spec)} beside class_path; put arguments under "
                    "init_args"
                )
        elif isinstance(spec, Mapping) and "name" in spec:
            spec = dict(spec)
            factory, args = self.get(spec.pop("name")), spec
        elif isinstance(spec, Mapping):
            raise RegistryError(
                f"{self.name}: a config entry needs 'name' (one of {', '.join(self.list())}) "
                f"or 'class_path'; got keys {sorted(spec)}"
            )
        else:
            raise RegistryError(f"{self.name}: expected a name or a mapping; got {spec!r}")
        args.update({k: v for k, v in kwargs.items() if v is not None})
        accepted = _accepted(factory)
        unknown = sorted(set(args) - set(accepted)) if accepted is not None else []
        if unknown:
            close = {k: difflib.get_close_matches(k, accepted, n=1) for k in unknown}
            hint = "".join(f" ({k!r}: did you mean {c[0]!r}?)" for k, c in close.items() if c)
            raise RegistryError(
                f"{self.name}: {getattr(factory, '__name__', factory)!r} has no option "
                f"{', '.join(map(repr, unknown))}"
                f"{hint}; it accepts {', '.join(accepted) or 'no options'}"
            )
        return factory, args

    def build(self, spec: Any, /, **kwargs: Any) -> Any:
        """Build an object from a config entry (see :meth:`resolve_spec`); an object already built is
        returned as it is."""
        if spec is None:
            raise RegistryError(f"{self.name}: no spec given; expected one of {', '.join(self.list())}")
        if not isinstance(spec, (str, Mapping)):
            return spec  # an instance (a callable aligner object, a miner) already built
        factory, args = self.resolve_spec(spec, **kwargs)
        try:
            return factory(**args)
        except TypeError as exc:
            raise RegistryError(
                f"{self.name}: cannot build {getattr(factory, '__name__', factory)!r} with arguments "
                f"{sorted(args)}: {exc}. It accepts {', '.join(_accepted(factory) or ['...'])}"
            ) from exc


def _accepted(factory: Callable[..., Any]) -> list[str] | None:
    """The keyword arguments ``factory`` takes, or None when it takes any (``**kwargs``) or cannot be read."""
    try:
        params = inspect.signature(factory).parameters.values()
    except (TypeError, ValueError):
        return None
    if any(p.kind is p.VAR_KEYWORD for p in params):
        return None
    return [p.name for p in params if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)]


def _same_definition(a: Any, b: Any) -> bool:
    # The same class defined again by a re-import of its module (a plugin file loaded by path and
    # imported by a class_path, importlib.reload) replaces itself rather than clashing.
    key = lambda o: (getattr(o, "__module__", None), getattr(o, "__qualname__", None))  # noqa: E731
    return a is b or key(a) == key(b)


def _source_of(module: str) -> str:
    return BUILTIN if module.split(".")[0] == "foldlab" else f"module {module}"


@contextlib.contextmanager
def registering_from(source: str) -> Iterator[None]:
    """Entries registered inside this block are recorded as coming from ``source`` (a plugin)."""
    _current_source.append(source)
    try:
        yield
    finally:
        _current_source.pop()


def _import_object(path: str, registry: str) -> Any:
    module_name, _, attr = path.rpartition(".")
    if os.getcwd() not in sys.path:
        sys.path.insert(0, os.getcwd())  # `class_path: plugins.x.Y` resolves from the project folder
    try:
        return getattr(importlib.import_module(module_name), attr)
    except (ImportError, AttributeError) as exc:
        raise RegistryError(
            f"{registry}: cannot import class_path {path!r}: {exc}. A class_path is 'module.Class' "
            f"importable from the working directory or an installed package"
        ) from exc


class Spec:
    """Annotation of an argument that takes a spec of ``registry``: LightningCLI checks it at parse time.

    The value stays plain (a name or a mapping): it is what the checkpoint's hyper-parameters record.
    """

    registry: Registry

    @classmethod
    def check(cls, value: Any) -> Any:
        """``value`` (a YAML mapping given on the command line is parsed), checked against the registry."""
        if isinstance(value, str) and value.lstrip().startswith("{"):
            import yaml

            value = yaml.safe_load(value)
        cls.registry.resolve_spec(value)
        return value


# The built-ins, by module: listing them imports nothing (tests/test_registry.py checks the table).
_BACKBONES = "foldlab.backbones.timm_backbones"
BACKBONES = Registry("backbones", {
    "small_cnn": "foldlab.backbones.small", **dict.fromkeys(
        ("timm", "densenet121", "vgg16", "resnet18", "resnet50", "mobilenetv3_small"), _BACKBONES),
})
MINERS = Registry("miners", {
    "semi_hard": "foldlab.miners.semi_hard", "batch_hard": "foldlab.miners.batch_hard",
    "random": "foldlab.miners.random_miner",
})
ALIGNERS = Registry("aligners", {"dtw": "foldlab.aligners.dtw", "open_end_dtw": "foldlab.aligners.dtw",
                                 "progress_dtw": "foldlab.aligners.progress_dtw",
                                 "guided_dtw": "foldlab.aligners.guided_dtw"})
FUSIONS = Registry("fusions", dict.fromkeys(("paper", "weighted", "mean", "median", "best"),
                                            "foldlab.fusion.experts"))
REGISTRIES: dict[str, Registry] = {r.name: r for r in (BACKBONES, MINERS, ALIGNERS, FUSIONS)}


class BackboneSpec(Spec):
    registry = BACKBONES


class MinerSpec(Spec):
    registry = MINERS


"""The ``fit`` configs of a sweep: dotted keys, and the config of one trial or of the best one.

A trial's config is built in this order, later steps winning:

1. the base ``fit`` config;
2. paths under the base's ``trainer.default_root_dir`` (checkpoint folders, logger ``save_dir``) are moved
   under the trial's folder ``<output_dir>/trial_<n>``, so trials never write over each other;
   ``evaluate_after_fit`` is switched off (the objective decides what is evaluated);
3. the sweep's ``overrides``;
4. the trial's parameter values (a named parameter sets every key of its ``map`` entry).
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from pathlib import Path, PurePosixPath
from typing import TYPE_CHECKING, Any

import yaml

from foldlab.atomic import atomic_write_text
from foldlab.sweep.errors import SweepError

if TYPE_CHECKING:
    from foldlab.sweep.spec import SweepSpec

__all__ = [
    "CONFIG_SECTIONS",
    "apply_overrides",
    "best_config",
    "check_dotted",
    "set_dotted",
    "trial_config",
    "write_config",
]

# Top-level keys of a `fit` config that a dotted key may start with.
CONFIG_SECTIONS = (
    "seed_everything",
    "trainer",
    "model",
    "data",
    "optimizer",
    "lr_scheduler",
    "ckpt_path",
    "plugins",
    "evaluate_after_fit",
    "evaluate_args",
)


def check_dotted(key: Any, where: str) -> str:
    """``key`` if it is a dotted key into a ``fit`` config (``model.lr``); else a SweepError at ``where``."""
    if not isinstance(key, str) or not key or any(not part for part in key.split(".")):
        raise SweepError(
            f"{where}: {key!r} is not a dotted config key such as 'model.lr' or 'data.image_size'"
        )
    top = key.split(".")[0]
    if top not in CONFIG_SECTIONS:
        raise SweepError(
            f"{where}: {key!r} does not start with a section of a fit config; "
            f"accepted: {', '.join(CONFIG_SECTIONS)}"
        )
    return key


def _into_init_args(node: Any, part: str) -> Any:
    # LightningCLI's class_path/init_args form: a key other than those two belongs in init_args.
    if isinstance(node, dict) and "class_path" in node and part not in ("class_path", "init_args"):
        return node.setdefault("init_args", {})
    return node


def set_dotted(config: dict[str, Any], key: str, value: Any) -> None:
    """Set ``a.b.c`` in a nested config dict, in place.

    Where a level is a ``class_path``/``init_args`` block (LightningCLI's form), a key other than those two
    goes into ``init_args``, so ``model.lr`` reaches ``model: {class_path: ..., init_args: {lr: ...}}``.
    """
    parts = key.split(".")
    node = config
    for i, part in enumerate(parts[:-1]):
        node = _into_init_args(node, part)
        nxt = node.get(part)
        if nxt is None:
            nxt = node[part] = {}
        elif not isinstance(nxt, dict):
            # A registry spec given as a bare name ('small_cnn') becomes {name: ...} so a sub-key can be set.
            if isinstance(nxt, str) and parts[i + 1] != "name":
                nxt = node[part] = {"name": nxt}
            else:
                raise SweepError(f"cannot set {key!r}: {'.'.join(parts[: i + 1])} is {nxt!r}, not a mapping")
        node = nxt
    _into_init_args(node, parts[-1])[parts[-1]] = copy.deepcopy(value)


def apply_overrides(config: Mapping[str, Any], overrides: Mapping[str, Any]) -> dict[str, Any]:
    """A deep copy of ``config`` with every dotted key of ``overrides`` set."""
    out = copy.deepcopy(dict(config))
    for key, value in overrides.items():
        set_dotted(out, key, value)
    return out


def _reroot(node: Any, old: str, new: str) -> Any:
    """Replace the prefix ``old`` of every path-like string in a nested config by ``new``."""
    if isinstance(node, dict):
        return {k: _reroot(v, old, new) for k, v in node.items()}
    if isinstance(node, list):
        return [_reroot(v, old, new) for v in node]
    if isinstance(node, str):
        parts, prefix = PurePosixPath(node).parts, PurePosixPath(old).parts
        if prefix and parts[: len(prefix)] == prefix:
            return str(Path(new, *parts[len(prefix) :]))
    return node


def _rooted(spec: SweepSpec, run_dir: Path, *, keep_loggers: bool) -> dict[str, Any]:
    config = copy.deepcopy(spec.base_config)
    trainer = config.setdefault("trainer", {})
    if not isinstance(trainer, dict):
        raise SweepError(f"{spec.base}: trainer must be a mapping, got {trainer!r}")
    old_root = trainer.get("default_root_dir")
    if isinstance(old_root, str) and old_root.strip("/."):
        config = _reroot(config, old_root, str(run_dir))
    config["trainer"]["default_root_dir"] = str(run_dir)
    if not keep_loggers:
        config["trainer"]["logger"] = False  # replaced by the sweep's loggers once the trainer is built
    return config


def trial_config(spec: SweepSpec, values: Mapping[str, Any], trial_dir: Path) -> dict[str, Any]:
    """The ``fit`` config of one trial (see the module doc for the order of the layers)."""
    config = _rooted(spec, trial_dir, keep_loggers=spec.logger == "base")
    config["evaluate_after_fit"] = False
    config = apply_overrides(config, spec.overrides)
    return apply_overrides(config, spec.space.overrides(values))


def best_config(spec: SweepSpec, values: Mapping[str, Any], run_dir: Path) -> dict[str, Any]:
    """A ready ``fit`` config with ``values``: the base's loggers and evaluation, rooted at ``run_dir``."""
    config = _rooted(spec, run_dir, keep_loggers=True)
    config = apply_overrides(config, spec.overrides)
    return apply_overrides(config, spec.space.overrides(values))


def write_config(config: Mapping[str, Any], path: Path, header: str = "") -> Path:
    """Write a config as YAML (atomically), with ``header`` as leading comment lines."""
    text = "".join(f"# {line}\n" for line in header.splitlines()) if header else ""
    atomic_write_text(path, text + yaml.safe_dump(dict(config), sort_keys=False))
    return path

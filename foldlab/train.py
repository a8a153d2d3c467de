"""Training runs through LightningCLI: `foldlab fit|validate|test|predict --config FILE` and
`build_cli(dict)`.

Everything LightningCLI users know works unchanged (``--config``, ``--print_config``, ``--ckpt_path``,
``class_path``/``init_args``, ``trainer.strategy: ddp``, ``trainer.devices``, ``trainer.num_nodes``). foldlab
adds:

* a top-level ``plugins:`` list (plugin files or folders), imported *before* the config is parsed, so the
  registry names and short class names they define resolve;
* ``data.image_size`` is linked to ``model.image_size``, so the checkpoint records the resolution it was
  trained at (evaluation embeds at the same size);
* ``evaluate_after_fit: true`` scores the test split with the best checkpoint when ``fit`` ends (the
  quickstart).
"""

from __future__ import annotations

import argparse
import os
import sys
import zipfile
from pathlib import Path
from typing import Any

import yaml

from foldlab.errors import FoldlabError
from foldlab.plugins import load_plugins
from foldlab.share import expand_config_args

LIGHTNING_SUBCOMMANDS = ("fit", "validate", "test", "predict")


def _cli_class() -> type:
    # Imported lazily: lightning and torch cost seconds, which `foldlab --help` must not pay.
    from lightning.pytorch.cli import LightningCLI

    class FoldlabCLI(LightningCLI):
        def init_parser(self, **kwargs: Any) -> Any:
            # Parse errors raise (foldlab.cli prints them as one line) instead of printing usage and exiting.
            return super().init_parser(**{"exit_on_error": False, **kwargs})

        def _parse_ckpt_path(self) -> None:
            subcommand = self.config.get("subcommand")
            if subcommand:
                check_ckpt_path(self.config[subcommand].get("ckpt_path"))
            super()._parse_ckpt_path()

        def add_arguments_to_parser(self, parser: Any) -> None:
            parser.add_argument(
                "--plugins",
                type=list[str],
                default=[],
                help="plugin files or folders imported before the config is parsed (see `foldlab registry`)",
            )
            parser.add_argument(
                "--evaluate_after_fit",
                type=bool,
                default=False,
                help="after `fit`, score the test split with the best checkpoint (metrics.json, report.md)",
            )
            parser.add_argument(
                "--evaluate_args",
                type=dict[str, Any],
                default={},
                help="options for the evaluation after fit (aligner, fusion, max_step, out)",
            )
            parser.add_argument(
                "--predict_out",
                type=str | None,
                default=None,
                help="predict: folder for <demo>/<camera>.npy embeddings (default: "
                     "<trainer.default_root_dir>/"
                "embeddings)",
            )
            parser.link_arguments("data.image_size", "model.image_size")

        def instantiate_trainer(self, **kwargs: Any) -> Any:
            # The run's bar (RunProgressBar) unless the config switches bars off or brings its own.
            from lightning.pytorch.callbacks import ProgressBar

            from foldlab.callbacks import RunProgressBar

            trainer_cfg = {**self._get(self.config_init, "trainer", default={}), **kwargs}
            given = trainer_cfg.get("callbacks") or []
            given = list(given) if isinstance(given, list) else [given]
            if trainer_cfg.get("enable_progress_bar") is not False and not any(
                isinstance(c, ProgressBar) for c in given
            ):
                kwargs = {**kwargs, "callbacks": [*given, RunProgressBar()]}
            return super().instantiate_trainer(**kwargs)

        def instantiate_classes(self) -> None:
            super().instantiate_classes()
            # The checkpoints remember how the config scores the run (the scoring fields of evaluate_args),
            # so that `foldlab evaluate/monitor/export` and `foldlab.load` score it that way by default.
            from foldlab.session import scoring_record

            cfg = self.config[self.subcommand] if self.subcommand else self.config
            self.model.scoring_record = scoring_record(cfg.get("evaluate_args") or {})

        def before_predict(self) -> None:
            from foldlab.callbacks import EmbeddingWriter

            cfg = self.config.get(self.subcommand, self.config)
            out = cfg.get("predict_out") or Path(self.trainer.default_root_dir) / "embeddings"
            self._writer = EmbeddingWriter(out)
            self.trainer.callbacks.append(self._writer)

        def after_predict(self) -> None:
            if self.trainer.global_rank == 0:
                print(f"wrote {len(self._writer.written)} embedding arrays (<demo>/<camera>.npy) to "
                      f"{self._writer.out_dir}")

        def after_fit(self) -> None:
            cfg = self.config.get(self.subcommand, self.config)
            if not cfg.get("evaluate_after_fit") or self.trainer.global_rank != 0:
                return
            from foldlab.evaluate.harness import evaluate_after_fit

            evaluate_after_fit(self.trainer, self.datamodule, dict(cfg.get("evaluate_args") or {}))

    return FoldlabCLI


def _cli_kwargs() -> dict[str, Any]:
    from foldlab.callbacks import CheckpointHousekeeping
    from foldlab.data.datamodule import FoldDataModule
    from foldlab.models.tcn import TCNModule

    return dict(
        model_class=TCNModule,
        datamodule_class=FoldDataModule,
        save_config_kwargs={"overwrite": True},
        # appended to the config's callbacks: no orphan best checkpoint on resume, last.ckpt at the end
        trainer_defaults={"callbacks": [CheckpointHousekeeping()]},
    )


# --ckpt_path values that Lightning resolves itself (in the checkpoint callbacks' folder).
SPECIAL_CKPT_PATHS = ("last", "best", "hpc")


def check_ckpt_path(value: Any) -> None:
    """Refuse a ``--ckpt_path`` that is missing or not a whole checkpoint, naming the file."""
    if value is None or str(value) in SPECIAL_CKPT_PATHS or str(value).startswith("registry"):
        return
    path = Path(str(value)).expanduser()
    if not path.is_file():
        raise FoldlabError(
            f"--ckpt_path {value}: no such checkpoint file (give a .ckpt written by `foldlab fit`, or 'last' "
            f"to resume from the last checkpoint of the run's ModelCheckpoint folder)"
        )
    # torch.save writes a zip archive whose directory is at the end: a truncated copy has none.
    if not zipfile.is_zipfile(path):
        raise FoldlabError(
            f"--ckpt_path {path}: not a complete checkpoint ({path.stat().st_size} bytes; truncated, or not "
            f"written by torch.save): copy it again or point at another .ckpt"
        )


def checkpoint_named_in(argv: list[str]) -> str | None:
    """The checkpoint a command line names (``--ckpt`` or ``--ckpt_path``), whose plugins load first."""
    for i, arg in enumerate(argv):
        key, eq, value = arg.partition("=")
        if key in ("--ckpt", "--ckpt_path"):
            return value if eq else (argv[i + 1] if i + 1 < len(argv) else None)
    return None


def plugins_named_in(argv: list[str]) -> list[str]:
    """The plugin paths a command line names, in its config files (``plugins:``) or ``--plugins``.

    Read before LightningCLI parses, because the plugins must be registered by then.
    """
    found: list[str] = []
    configs: list[str] = []
    i = 0
    while i < len(argv):
        key, eq, value = argv[i].partition("=")
        if key in ("--config", "-c", "--plugins"):
            if not eq and i + 1 < len(argv):
                i += 1
                value = argv[i]
            if key == "--plugins":
                found += _as_list(yaml.safe_load(value))
            else:
                configs.append(value)
        i += 1
    for config in configs:
        path = Path(config)
        if not path.is_file():
            continue  # LightningCLI reports a missing config itself, with its own wording
        data = yaml.safe_load(path.read_text()) or {}
        if isinstance(data, dict):
            base = path.parent
            for p in _as_list(data.get("plugins")):
                # A relative plugin path is taken from the working directory, else beside the config.
                found.append(p if Path(p).exists() or not (base / p).exists() else str(base / p))
    return found


def _as_list(value: Any) -> list[str]:
    if value is None:
        return []
    if isinstance(value, str):
        return [value]
    return [str(v) for v in value]


def _prepare_environment() -> None:
    # wandb must never need an account or the network unless the user asks for it.
    os.environ.setdefault("WANDB_MODE", "offline")
    os.environ.setdefault("WANDB_SILENT", "true")
    if os.getcwd() not in sys.path:
        sys.path.insert(0, os.getcwd())  # so that `class_path: plugins.x.Y` resolves


def run_lightning(argv: list[str]) -> None:
    """Run a LightningCLI subcommand (``fit`` ...) from command-line arguments."""
    _prepare_environment()
    argv = expand_config_args(argv)  # `--config quickstart`: a packaged config by name (foldlab.share)
    load_plugins(plugins_named_in(argv), checkpoint=checkpoint_named_in(argv))
    # LightningCLI warns when it is given args and the process has command-line arguments of its own.
    saved, sys.argv = sys.argv, sys.argv[:1]
    try:
        _cli_class()(args=argv, **_cli_kwargs())
    finally:
        sys.argv = saved


def build_cli(config: dict[str, Any], *, subcommand: str | None = None, run: bool = False) -> Any:
    """Build a LightningCLI from a dict shaped like a ``fit`` config (``trainer``, ``model``, ``data``, ...).

    With ``run=False`` (one Optuna trial, a notebook) nothing runs: ``cli.trainer.fit(cli.model,
    datamodule=cli.datamodule)`` is the caller's. ``subcommand`` runs that subcommand instead.
    A config that does not parse prints a one-line reason and raises ``SystemExit(2)``, as jsonargparse does.
    """
    _prepare_environment()
    config = dict(config)
    load_plugins(_as_list(config.get("plugins")))
    args: dict[str, Any] = {subcommand: config} if subcommand is not None else config
    # LightningCLI(args=...) warns when the process has command-line arguments of its own (a sweep's).
    saved, sys.argv = sys.argv, sys.argv[:1]
    try:
        return _cli_class()(args=args, run=run or subcommand is not None, **_cli_kwargs())
    except argparse.ArgumentError as exc:  # the parser raises (for foldlab.cli); callers expect an exit
        print(f"foldlab: error: {' '.join(str(exc).split())}", file=sys.stderr)
        raise SystemExit(2) from exc
    finally:
        sys.argv = saved

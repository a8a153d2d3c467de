"""The ``foldlab`` command.

``foldlab fit|validate|test|predict --config FILE`` are LightningCLI's own subcommands (see
``foldlab.train``); foldlab's tools stand beside them, one module each in ``foldlab.commands``:
``synth``, ``evaluate``, ``sweep``, ``progress``, ``monitor``, ``interpret`` and ``registry``.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Sequence

from foldlab import __version__
from foldlab.errors import FoldlabError
from foldlab.plugins import load_plugins, plugin_in_traceback
from foldlab.train import LIGHTNING_SUBCOMMANDS, checkpoint_named_in, plugins_named_in, run_lightning

# name -> module under foldlab.commands; each module has HELP, configure(parser), run(args) -> int.
TOOLS = ("synth", "evaluate", "sweep", "progress", "monitor", "interpret", "registry", "configs", "export")

LIGHTNING_HELP = {
    "fit": "train a TCN embedding (LightningCLI): foldlab fit --config configs/quickstart.yaml",
    "validate": "run validation of a checkpoint (LightningCLI)",
    "test": "triplet metrics of a checkpoint on the test split: foldlab test --config C --ckpt_path CKPT",
    "predict": "per-frame embeddings, one <demo>/<camera>.npy each: foldlab predict --config C "
    "--ckpt_path CKPT [--data.predict_split test] [--predict_out DIR]",
}


def _tool(name: str):
    return importlib.import_module(f"foldlab.commands.{name}")


class _Parser(argparse.ArgumentParser):
    """argparse, with a bad option reported like every other user error: one line, status 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see `{self.prog} --help`)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="foldlab",
        description=(
            "Learn a task-progress metric from unlabelled multi-camera videos (Time-Contrastive Network, "
            "semi-hard mining, DTW alignment to expert demos, expert fusion)."
        ),
        epilog="Run `foldlab COMMAND --help` for a command's options. Quick start: "
        "foldlab fit --config configs/quickstart.yaml",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"foldlab {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, text in LIGHTNING_HELP.items():
        sub.add_parser(name, help=text, add_help=False)
    for name in TOOLS:
        module = _tool(name)
        tool = sub.add_parser(name, help=module.HELP, description=module.HELP)
        module.configure(tool)
        tool.set_defaults(_run=module.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run one ``foldlab`` command; a user's mistake ends as one line ``foldlab CMD: error: ...``, exit 2."""
    # OpenCV's ffmpeg logs its own line ("moov atom not found") on a bad video, which foldlab then names
    # itself: keep ffmpeg to fatal messages. Read when ffmpeg first opens a file, so set before any video use.
    os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "8")
    args_list = list(sys.argv[1:] if argv is None else argv)
    command = args_list[0] if args_list and not args_list[0].startswith("-") else None
    try:
        if command in LIGHTNING_SUBCOMMANDS:
            run_lightning(args_list)  # it loads the plugins itself, once `--config NAME` is resolved
            return 0
        parser = build_parser()
        args = parser.parse_args(args_list)
        if args.command is None:
            parser.print_help()
            return 0
        load_plugins(plugins_named_in(args_list), checkpoint=checkpoint_named_in(args_list))
        return int(args._run(args) or 0)
    except Exception as exc:
        plugin = plugin_in_traceback(exc)
        if plugin is not None:  # the plugin author's to fix: say which plugin, where
            name, file, line = plugin
            message = f"plugin {name!r} ({file}, line {line}) raised {type(exc).__name__}: {one_line(exc)}"
        elif is_user_error(exc):
            message = one_line(exc)
        else:
            raise  # a bug in foldlab keeps its traceback
        print(f"foldlab {command}: error: {message}", file=sys.stderr)
        return 2


def is_user_error(exc: BaseException) -> bool:
    """Whether ``exc`` is the user's to fix (a bad file, option or value), not a bug in foldlab."""
    if isinstance(exc, (FoldlabError, FileNotFoundError, argparse.ArgumentError)):
        return True  # jsonargparse's parse errors are argparse.ArgumentError
    # Lightning's own word for a bad configuration; looked up, not imported (`foldlab --help` stays fast).
    lightning_errors = sys.modules.get("lightning.fabric.utilities.exceptions")
    misconfig = getattr(lightning_errors, "MisconfigurationException", ())
    return bool(misconfig) and isinstance(exc, misconfig)


def one_line(exc: BaseException) -> str:
    """The message of ``exc`` on one line (jsonargparse's messages span several)."""
    text = str(exc)
    if isinstance(exc, FileNotFoundError) and exc.filename and not text.startswith(str(exc.filename)):
        text = f"{exc.filename}: {exc.strerror or text}"
    return " ".join(text.split()) or type(exc).__name__


if __name__ == "__main__":
    sys.exit(main())

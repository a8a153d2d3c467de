"""The ``foldlab`` command.

``foldlab fit|validate|test|predict --config FILE`` are LightningCLI's own subcommands (see
``foldlab.train``); foldlab's tools stand beside them, one module each in ``foldlab.commands``:
``synth``, ``evaluate``, ``sweep``, ``progress``, ``monitor``, ``interpret`` and ``registry``.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from foldlab import __version__
from foldlab.errors import FoldlabError
from foldlab.train import LIGHTNING_SUBCOMMANDS, run_lightning

# name -> module under foldlab.commands; each module has HELP, configure(parser), run(args) -> int.
TOOLS = ("synth", "evaluate", "sweep", "progress", "monitor", "interpret", "registry")

LIGHTNING_HELP = {
    "fit": "train a TCN embedding (LightningCLI): foldlab fit --config configs/quickstart.yaml",
    "validate": "run validation of a checkpoint (LightningCLI)",
    "test": "run the test loop of a checkpoint (LightningCLI)",
    "predict": "embed frames with a checkpoint (LightningCLI)",
}


def _tool(name: str):
    return importlib.import_module(f"foldlab.commands.{name}")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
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
    args_list = list(sys.argv[1:] if argv is None else argv)
    if args_list and args_list[0] in LIGHTNING_SUBCOMMANDS:
        run_lightning(args_list)
        return 0
    parser = build_parser()
    args = parser.parse_args(args_list)
    if args.command is None:
        parser.print_help()
        return 0
    try:
        return int(args._run(args) or 0)
    except (FoldlabError, FileNotFoundError) as exc:
        # Errors that name a file or a value go to the user as one line; bugs keep their traceback.
        print(f"foldlab {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())

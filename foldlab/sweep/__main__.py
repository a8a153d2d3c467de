"""``python -m foldlab.sweep --config SWEEP.yaml``: a sweep worker (same options as ``foldlab sweep``)."""

from __future__ import annotations

import argparse
import sys

from foldlab.commands import sweep as command
from foldlab.errors import FoldlabError


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m foldlab.sweep", description=command.HELP)
    command.configure(parser)
    args = parser.parse_args(argv)
    try:
        return command.run(args)
    except FoldlabError as exc:
        print(f"foldlab sweep: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())

"""`foldlab configs`: the configs that ship with foldlab, by the name `--config` takes, and what each does."""

from __future__ import annotations

import argparse
import json

HELP = "list the packaged configs (foldlab fit --config NAME), with a one-line description each"


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("pattern", nargs="?", default="*", help="wildcard on names, e.g. 'experiment/*'")
    parser.add_argument("--path", action="store_true", help="print each config's file path as well")
    parser.add_argument("--json", action="store_true", help="machine-readable output")


def run(args: argparse.Namespace) -> int:
    import fnmatch

    from foldlab.share import configs_dir, packaged_configs

    rows = [c for c in packaged_configs() if fnmatch.fnmatchcase(c.name, args.pattern)]
    if args.json:
        table = [{"name": c.name, "path": str(c.path), "description": c.description} for c in rows]
        print(json.dumps({"configs_dir": str(configs_dir()), "configs": table}, indent=2))
        return 0
    width = max((len(c.name) for c in rows), default=0)
    for c in rows:
        where = f"  [{c.path}]" if args.path else ""
        print(f"{c.name:<{width}}  {c.description}{where}")
    print(f"\nfoldlab fit --config NAME  (an overlay after its base: --config quickstart "
          f"--config experiment/NAME); the files are in {configs_dir()}")
    return 0

"""`foldlab registry`: every registry's entries and where each came from."""

from __future__ import annotations

import argparse
import json

HELP = "list the registered backbones, miners, aligners and fusions, with where each came from"


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("pattern", nargs="?", default="*", help="wildcard filter on names, e.g. 'dtw*'")
    parser.add_argument(
        "--registry",
        choices=["backbones", "miners", "aligners", "fusions"],
        action="append",
        help="only these registries (repeatable); default: all",
    )
    parser.add_argument(
        "--plugins",
        nargs="*",
        default=[],
        metavar="PATH",
        help="plugin files or folders to load first (./plugins/, FOLDLAB_PLUGINS and entry points load "
             "anyway)",
    )
    parser.add_argument("--json", action="store_true", help="machine-readable output")


def run(args: argparse.Namespace) -> int:
    """Print the table; the built-ins are listed from the registries' static table (no torch import)."""
    from foldlab.plugins import PLUGIN_ERRORS, load_plugins
    from foldlab.registry import REGISTRIES

    load_plugins(args.plugins)  # foldlab.cli has loaded the automatic ones already; these are the extra
    chosen = args.registry or list(REGISTRIES)
    table = {
        name: [{"name": e.name, "object": e.location, "source": e.source}
               for e in REGISTRIES[name].entries() if e.name in REGISTRIES[name].list(args.pattern)]
        for name in chosen
    }
    if args.json:
        errors = [e.__dict__ for e in PLUGIN_ERRORS]
        print(json.dumps({"registries": table, "plugin_errors": errors}, indent=2))
        return 0
    for name, rows in table.items():
        print(f"{name} ({len(rows)})")
        width = max((len(r["name"]) for r in rows), default=0)
        for r in rows:
            print(f"  {r['name']:<{width}}  {r['source']}  [{r['object']}]")
    for err in PLUGIN_ERRORS:
        print(f"plugin {err.name!r} failed to load ({err.location}): {err.error}")
    return 0

"""Score evaluation-only options over a sweep's checkpoints: every seed of every group, no training again.

    foldlab sweep --config configs/sweep/three_looks_seeds.yaml
    python benchmarks/options_eval.py --sweep runs/sweeps/three_looks_seeds --group look \\
        --options '{smooth: 1}' '{smooth: 3}' '{smooth: 5}'

For every finished trial, its best checkpoint scores the test split of its own dataset with its own
``evaluate_args`` and each ``--options`` mapping (scoring options, ``foldlab evaluate``'s: ``smooth``,
``aligner``, ``cameras``, ``coordinate``, ...) in their place (no plots or probes; the embeddings come from
the embedder's cache after the first). Prints one table per ``--group`` value (the sweep parameter that
names a look or recipe): each figure's mean over the seeds with every seed's value beside it (ordered by
the trials' other parameters, the seed, so the columns pair by seed), and writes ``options.md`` and
``options.json`` into ``--out`` (default: the sweep's folder). Each score is cached under
``<trial>/options_eval/<options>/``: a rerun after more trials finish scores only the new ones.
progress.csv is read only to score. Prints the CPU model; no timing is measured.
"""

from __future__ import annotations

import argparse
import json
import re
import statistics
import sys
from pathlib import Path
from typing import Any

import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))
from coordinates_eval import _cpu  # noqa: E402
from recipes_eval import _best_checkpoint, _score, _trials  # noqa: E402

# (label, key of the harness's figures, digits)
FIGURES = [
    ("verdicts passed", "passed", 1),
    ("nominal mae", "nominal/mae", 3),
    ("nominal mae, time", "nominal/mae/time", 3),
    ("speed mae", "speed/mae", 3),
    ("other_order mae", "other_order/mae", 3),
    ("two_people mae", "two_people/mae", 3),
    ("fake_fold rise", "fake_fold/rise_after_progress", 3),
    ("random_motion rise", "random_motion/rise_after_progress", 3),
    ("fold_unfold drop", "fold_unfold/drop_from_peak", 3),
    ("other_method final_err", "other_method/final_err", 3),
    ("tiny_shirt spearman", "tiny_shirt/spearman", 3),
    ("band coverage nominal", "band/nominal", 3),
]


def _slug(options: dict[str, Any]) -> str:
    """A folder name for an options mapping: ``{smooth: 3}`` -> ``smooth-3``."""
    text = "_".join(f"{k}-{json.dumps(v, sort_keys=True)}" for k, v in sorted(options.items()))
    return re.sub(r"[^A-Za-z0-9._-]+", "-", text).strip("-") or "own"


def _parse_options(text: str) -> dict[str, Any]:
    value = yaml.safe_load(text)
    if not isinstance(value, dict):
        raise SystemExit(f"--options: {text!r} is not a mapping; give one such as '{{smooth: 3}}'")
    return value


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sweep", type=Path, required=True, help="the sweep's folder (its study.db and trials)")
    ap.add_argument("--options", nargs="+", required=True, metavar="YAML",
                    help="scoring options, one mapping per column: '{smooth: 3}'")
    ap.add_argument("--group", default="look", help="the sweep parameter that names a table (default: look)")
    ap.add_argument("--out", type=Path, default=None, help="where options.md / .json go (default: --sweep)")
    args = ap.parse_args(argv)
    option_sets = [_parse_options(o) for o in args.options]
    names = [_slug(o) for o in option_sets]
    cpu = _cpu()
    print(f"CPU: {cpu}")
    trials = _trials(args.sweep)
    if not trials:
        print(f"{args.sweep}: no finished trial yet", file=sys.stderr)
        return 1
    for t in trials:
        trial_dir = args.sweep / f"trial_{t['number']}"
        ckpt = _best_checkpoint(trial_dir)
        root = Path(yaml.safe_load((trial_dir / "sweep_trial.yaml").read_text())["data"]["root"])
        t["scored"] = {
            name: _score(trial_dir, ckpt, root, trial_dir / "options_eval" / name, opts) if ckpt else {}
            for name, opts in zip(names, option_sets, strict=True)
        }
        print(f"trial {t['number']} {t['params']}: scored", flush=True)
    def order(t: dict[str, Any]) -> tuple[str, int]:  # by the other parameters (the seed), so columns pair
        return str(sorted((k, str(v)) for k, v in t["params"].items() if k != args.group)), t["number"]

    groups: dict[str, list[dict[str, Any]]] = {}
    for t in sorted(trials, key=order):
        groups.setdefault(str(t["params"].get(args.group, "-")), []).append(t)
    lines = [f"Evaluation options on `{args.sweep}`'s checkpoints: mean over the trials (each trial's value, "
             f"ordered by the other parameters). CPU: {cpu}.", ""]
    table: dict[str, Any] = {}
    for group, members in groups.items():
        lines += [f"{args.group} = {group}, trials {', '.join(str(t['number']) for t in members)}", "",
                  "| figure | " + " | ".join(f"`{n}`" for n in names) + " |", "|---|" + "---|" * len(names)]
        for label, key, digits in FIGURES:
            cells = []
            for n in names:
                vals = [t["scored"][n][key] for t in members if key in t["scored"][n]]
                table.setdefault(group, {}).setdefault(label, {})[n] = vals
                each = ", ".join(f"{v:.{digits}f}" for v in vals)
                cells.append(f"{statistics.fmean(vals):.{digits}f} ({each})" if vals else "-")
            lines.append(f"| {label} | " + " | ".join(cells) + " |")
        lines.append("")
    text = "\n".join(lines)
    print(text)
    out_dir = args.out or args.sweep
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "options.md").write_text(text)
    (out_dir / "options.json").write_text(json.dumps(
        {"cpu": cpu, "options": dict(zip(names, option_sets, strict=True)), "figures": table}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())

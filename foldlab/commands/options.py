"""Command-line options that foldlab's tool subcommands share, so the same thing has the same flag everywhere.

- the model and its experts: ``--ckpt``, ``--data``, ``--experts``, ``--device``, ``--cache-dir``,
  ``--threads``, ``--trust-checkpoint`` (:func:`add_model_options`);
- progress estimation: ``--aligner``, ``--max-step``, ``--fusion``, ``--camera-fusion``, ``--coordinate``,
  each help listing every registered choice, plugins' included (:func:`add_scoring_options`);
- the inputs' cameras: ``--camera-names`` and ``--fps`` (:func:`add_input_options`);
- outputs: ``--out DIR`` (the output folder) and ``--json [FILE]`` (the result as JSON, on stdout without
  FILE)
  (:func:`add_output_options`).

Nothing below ``foldlab/commands/`` imports this module.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from typing import Any

from foldlab.errors import FoldlabError

__all__ = [
    "add_input_options",
    "add_model_options",
    "add_output_options",
    "add_scoring_options",
    "apply_threads",
    "guarded",
    "options_from_args",
    "registry_spec",
    "trust_of",
    "write_json",
]


def registry_spec(text: str) -> str | dict[str, Any]:
    """A registry spec from the command line: a name, or a YAML/JSON mapping such as
    '{name: dtw, max_step: 3}'."""
    text = text.strip()
    if text.startswith("{"):
        import yaml

        try:
            value = yaml.safe_load(text)
        except yaml.YAMLError as exc:
            raise argparse.ArgumentTypeError(f"cannot parse {text!r} as a mapping: {exc}") from exc
        if not isinstance(value, dict):
            raise argparse.ArgumentTypeError(f"{text!r} is not a mapping")
        return value
    return text


def add_model_options(
    parser: argparse.ArgumentParser, *, ckpt_required: bool = True, threads: int | None = None
) -> None:
    """Options every tool that loads a checkpoint shares (checkpoint, dataset of experts, device, cache)."""
    parser.add_argument(
        "--ckpt", required=ckpt_required, metavar="CKPT", help="checkpoint (.ckpt) written by foldlab fit"
    )
    parser.add_argument(
        "--data",
        metavar="DIR",
        help="dataset (DATA.md layout); default: the one the checkpoint was trained on",
    )
    parser.add_argument(
        "--experts",
        metavar="FILE",
        help="expert ids, one per line (default: the dataset's experts.txt or the drawn ones)",
    )
    parser.add_argument("--device", default="cpu", help="torch device (default: cpu)")
    parser.add_argument(
        "--cache-dir",
        metavar="DIR",
        help="embedding cache root (default: $FOLDLAB_CACHE or ~/.cache/foldlab)",
    )
    parser.add_argument(
        "--threads",
        type=int,
        default=threads,
        metavar="N",
        help="torch CPU threads" + (f" (default: {threads})" if threads else " (default: torch's)"),
    )
    parser.add_argument(
        "--trust-checkpoint",
        action="store_true",
        help="allow a checkpoint whose pickle holds more than tensors and plain containers "
        "(it can run code on load: only for files you trust; or FOLDLAB_TRUST_CHECKPOINTS=1)",
    )


def add_input_options(parser: argparse.ArgumentParser, *, what: str = "inputs") -> None:
    """``--camera-names`` (which training cameras the inputs are) and ``--fps`` (when a video states none)."""
    parser.add_argument(
        "--camera-names",
        nargs="+",
        metavar="CAM",
        help=f"the training cameras the {what} show, in order (to use fewer cameras than trained)",
    )
    parser.add_argument("--fps", type=float, help=f"frame rate of the {what} when they do not state one")


def add_output_options(
    parser: argparse.ArgumentParser, *, out_default: str | None, out_help: str, json_help: str
) -> None:
    """``--out DIR`` (the output folder) and ``--json [FILE]`` (the result as JSON; stdout without FILE)."""
    default = f" (default: {out_default})" if out_default else ""
    parser.add_argument("--out", default=out_default, metavar="DIR", help=f"{out_help}{default}")
    parser.add_argument(
        "--json",
        nargs="?",
        const="-",
        default=None,
        metavar="FILE",
        help=f"{json_help}, as JSON to FILE (to stdout without FILE)",
    )


def _choices(registry: Any) -> str:
    return ", ".join(registry.list())


def add_scoring_options(parser: argparse.ArgumentParser) -> None:
    """Options of the progress estimator: aligner, its bounded step, fusion, camera fusion, coordinate."""
    from foldlab.coordinates import COORDINATES
    from foldlab.fusion.band import BANDS
    from foldlab.fusion.cameras import CAMERA_FUSIONS
    from foldlab.registry import ALIGNERS, FUSIONS

    g = parser.add_argument_group("progress estimation")
    g.add_argument(
        "--aligner",
        type=registry_spec,
        help=f"aligner: {_choices(ALIGNERS)}; a name or a mapping such as '{{name: dtw, "
        "step_pattern: symmetric2}' (default: the one the checkpoint's run was scored with, its config's "
        "evaluate_args; else progress_dtw, the paper's). Every scoring option left out is the run's",
    )
    g.add_argument(
        "--max-step", type=int, metavar="N", help="the aligner's bounded step in expert frames (paper: 10)"
    )
    g.add_argument(
        "--free-step",
        type=int,
        metavar="N",
        help="progress_dtw: steps of up to N expert frames cost nothing, longer ones (up to --max-step) pay "
        "--step-penalty per frame beyond N (the quickstart: 2, with max_step 6)",
    )
    g.add_argument(
        "--step-penalty",
        type=float,
        metavar="X",
        help="progress_dtw: the cost of each expert frame a step moves beyond --free-step, in embedding "
        "distance (unit-norm embeddings: at most 2; the quickstart: 0.4)",
    )
    g.add_argument(
        "--fusion",
        type=registry_spec,
        help=f"expert fusion: {_choices(FUSIONS)}; a name or a mapping (default: the run's, else paper)",
    )
    g.add_argument(
        "--camera-fusion",
        help=f"multi-camera fusion: {', '.join(CAMERA_FUSIONS)} (default: the run's, else per_camera, each "
        "camera aligned to the experts' same camera and fused with the experts; mean averages the cameras' "
        "embeddings first)",
    )
    g.add_argument(
        "--coordinate",
        help=f"expert progress coordinate: {', '.join(COORDINATES)} (label-free; default: the run's, else "
        "arc_length, flat while an expert pauses; time is the paper's j/(M-1)), or expert_labels (the "
        "experts' own progress.csv)",
    )
    g.add_argument(
        "--band",
        choices=BANDS,
        help="confidence band: calibrated (the experts' spread scaled, without labels, so that each expert "
        "scored against the others is covered on 90%% of its frames; the default with 2 experts or more) or "
        "mad (1.645 x the experts' scaled MAD)",
    )
    g.add_argument(
        "--smooth",
        type=int,
        metavar="W",
        help="average every embedding over its last W frames before aligning (the experts' and the demo's "
        "alike; causal, so a stream answers the same; default: the run's, else 1, none)",
    )


def session_from_args(args: argparse.Namespace, streams: int | None = None) -> Any:
    """The session a tool command's options describe (:func:`foldlab.session.open_session`): checkpoint or
    bundle, dataset of experts, cameras, device, cache, scoring options, trust; ``streams`` input cameras."""
    from foldlab.session import open_session

    return open_session(
        args.ckpt,
        data=args.data,
        experts_file=args.experts,
        camera_names=getattr(args, "camera_names", None),
        streams=streams,
        device=args.device,
        cache_dir=args.cache_dir,
        options=options_from_args(args),
        trust=trust_of(args),
    )


def add_alarm_option(parser: argparse.ArgumentParser, default: float | None = None) -> None:
    """``--alarm-rate``: the off-track alarm's false-alarm rate, calibrated on the dataset's val split."""
    state = f"default: {default}; 0 switches it off" if default else "off by default; e.g. 0.05"
    parser.add_argument(
        "--alarm-rate", type=float, default=default, metavar="RATE",
        help=f"off-track alarm: the fraction of normal (val split) frames allowed to raise it ({state})",
    )


def open_alarm(session: Any, args: argparse.Namespace) -> Any:
    """The session's off-track alarm at ``--alarm-rate`` (None when off or nothing to calibrate it on)."""
    rate = getattr(args, "alarm_rate", None)
    if not rate:
        return None
    from foldlab.alarm import session_alarm

    alarm = session_alarm(session, rate)
    if alarm is None:
        print("off-track alarm: off (no val demos to calibrate it on; a bundle carries none)",
              file=sys.stderr)
    return alarm


def options_from_args(args: argparse.Namespace, **extra: Any) -> dict[str, Any]:
    """The scoring options the command line gives (only those given: the session fills the others with the
    checkpoint's run's, :func:`foldlab.session.resolve_options`), plus ``extra`` fields."""
    given = {
        "aligner": args.aligner,
        "fusion": args.fusion,
        "max_step": args.max_step,
        "free_step": args.free_step,
        "step_penalty": args.step_penalty,
        "cameras": args.camera_fusion,
        "coordinate": args.coordinate,
        "band": args.band,
        "smooth": args.smooth,
    }
    return {**{k: v for k, v in given.items() if v is not None}, **extra}


def apply_threads(args: argparse.Namespace) -> None:
    """``--threads``: on a shared or small CPU, fewer threads than cores often means lower latency."""
    if getattr(args, "threads", None):
        import torch

        torch.set_num_threads(int(args.threads))


def trust_of(args: argparse.Namespace) -> bool | None:
    """``--trust-checkpoint`` as the session's ``trust`` (None: FOLDLAB_TRUST_CHECKPOINTS decides)."""
    return True if getattr(args, "trust_checkpoint", False) else None


def write_json(value: Any, target: str | None) -> None:
    """``--json``: ``value`` (made strict JSON) to stdout (``-``), or written atomically to the file
    ``target``."""
    import json

    from foldlab.atomic import atomic_write_text
    from foldlab.outputs import jsonable

    text = json.dumps(jsonable(value), indent=2)
    if target in (None, "-"):
        print(text)
    else:
        atomic_write_text(target, text + "\n")


def guarded(command: str, fn: Callable[[], int]) -> int:
    """Run ``fn``; a user's mistake (bad file, camera count, option) is one line on stderr and status 2."""
    try:
        return fn()
    except (FoldlabError, FileNotFoundError) as exc:
        # One line naming the file/value; the CLI's own handler would give the same for FoldlabError.
        print(f"foldlab {command}: error: {exc}", file=sys.stderr)
        return 2

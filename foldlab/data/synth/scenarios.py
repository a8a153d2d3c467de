"""The test scenarios' scripts: what happens in a synthetic demo of each case, and its ground truth.

A script is the demo's frames (:class:`~foldlab.data.synth.motion.FrameState`), built from the steps of
:mod:`.actions`; the sub-steps, their weights, the phases and the off-track rule are in :mod:`.steps`
(re-exported here).

Test scenarios (``SCENARIOS``, from the case table of :mod:`.cases`) and their ground truth, variant
``v`` = index within the scenario mod 2:

- ``nominal``, ``distractors`` (static objects on the table), ``other_shirt`` (unseen dotted, shiny
  texture), ``tiny_shirt`` (0.45x size), ``two_people`` (a second person opposite does the right and
  middle folds, four hands), ``unseen_location`` (a table surface and lighting that no training demo
  draws, see :mod:`.looks`): the nominal script, ending at 1.
- ``speed``: steps alternately very fast (0.35x frames) and very slow (2.3x).
- ``random_motion``: hands wander and never touch the cloth; v0 from the start (progress 0 throughout),
  v1 after a real ``pick_flatten`` (flat at 0.15).
- ``fake_fold``: after ``pick_flatten`` (v1: and a real ``fold_left``) the hands perform the remaining
  folds' trajectories above an unchanged cloth; progress stays flat (0.15, v1: 0.40).
- ``fold_unfold``: all three folds, then each undone in reverse order (1 -> 0.15 -> ... rises to 0.90, falls
  to 0.15); no ``put_down``.
- ``other_order``: v0 right, left, middle; v1 middle, left, right; then ``put_down`` (ends at 1).
- ``unfinished`` (``fewer_folds`` before): v0 stops after two folds (ends at 0.65), v1 after one (0.40).
- ``empty_table``: no shirt at all; v0 the hands perform the three folds' trajectories, v1 they wander and
  then perform the middle fold's; progress 0 throughout.
- ``diagonal``: the nominal script with the shirt flattened at +-45 degrees (v0 / v1) instead of square.
- ``fold_redo``: v0 undoes the right fold after making it and redoes it, v1 the middle fold; progress
  dips by 0.25 and recovers; ends at 1.
- ``flatten_long``: long extra flattening strokes over the flat shirt (v0 after ``pick_flatten``, v1 there
  and again after the right fold); progress is flat while they last; ends at 1.
- ``other_method``: folds made with the shirt lifted in the air (``air_<fold>``): v0 the side folds in the
  air and the middle one on the table, v1 the middle fold first on the table, then both sides in the air.
- ``two_steps``: the paper's two-step method: the left half over the right (``fold_half``, 0.375), then
  the bottom up (``fold_middle``, 0.375); ends fully folded at 1 (``Script.weights`` says the weights).
- ``quality_small``: a sloppy fold (v0 the middle, v1 the left side fold: its line shifted and skewed);
  that step completes to 0.8 of its weight, so the demo ends at 0.95 (``quality`` 0.95).
- ``quality_large``: a fold that misses (v0 the left sleeve is not tucked in and the side is folded only
  near its edge, so the result is wide with the sleeve lying out; v1 the middle fold catches only the
  hem); that step completes to 0.3, the demo ends at 0.825 (``quality`` 0.825).


Off track: see :mod:`.steps` (``Script.info["off_track"]``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from foldlab.data.synth.actions import Actions
from foldlab.data.synth.cases import CASES, LEGACY_NAMES
from foldlab.data.synth.cloth import Fold, ShirtShape
from foldlab.data.synth.motion import FrameState, canonical_folds
from foldlab.data.synth.steps import (
    MISS_COMPLETION,
    SLOPPY_COMPLETION,
    STEP_WEIGHTS,
    STEPS,
    TWO_STEP_WEIGHTS,
    is_off_track,
    off_track_mask,
    spans,
)
from foldlab.errors import FoldlabError

__all__ = [
    "MISS_COMPLETION",
    "SCENARIOS",
    "SLOPPY_COMPLETION",
    "STEPS",
    "STEP_WEIGHTS",
    "TWO_STEP_WEIGHTS",
    "FrameState",
    "Script",
    "build_script",
    "canonical_folds",
    "is_off_track",
    "off_track_mask",
    "spans",
]

SCENARIOS: tuple[str, ...] = tuple(c.name for c in CASES)

_FAST, _SLOW = 0.35, 2.3  # the speed case's step speeds
_NOMINAL_ORDER = ("fold_left", "fold_right", "fold_middle")


@dataclass
class Script:
    """A demo's frames and the arm roots (shoulders, (H, 2)) that the hands hang from.

    ``weights`` are the sub-steps' weights its progress is the sum of; ``info`` goes into meta.json
    (``quality``, ``off_track`` spans and, for the quality cases, ``disrupted``).
    """

    frames: list[FrameState]
    shoulders: np.ndarray
    folds: dict[str, list[tuple[Fold, float]]] = field(default_factory=dict)
    weights: dict[str, float] = field(default_factory=lambda: dict(STEP_WEIGHTS))
    info: dict[str, Any] = field(default_factory=dict)


# Every case's script: (builder, variant, meta info) -> None, appending the demo's frames to the builder.
_CaseScript = Callable[[Actions, int, dict[str, Any]], None]


def _random_motion(b: Actions, v: int, info: dict[str, Any]) -> None:
    if v == 1:
        b.pick_flatten(b.step_speed())
    b.wander(b.n_frames(70 if v == 0 else 55))
    b.retreat()


def _empty_table(b: Actions, v: int, info: dict[str, Any]) -> None:
    # nothing on the table: the shirt the hands act on is never drawn (render's Scene.cloth)
    b.folds, b.crumple0, b.pose = [], [], b.canon
    if v == 1:
        b.wander(b.n_frames(35))
        b.fold("fold_middle", b.step_speed(), fake=True)
    else:
        b.fold_each(_NOMINAL_ORDER, fake=True)
    b.retreat()


def _fake_fold(b: Actions, v: int, info: dict[str, Any]) -> None:
    b.pick_flatten(b.step_speed())
    b.maybe_pause()
    real = ["fold_left"] if v == 1 else []
    for name in _NOMINAL_ORDER:
        b.fold(name, b.step_speed(), fake=name not in real)
        b.maybe_pause()
    b.retreat()


def _fold_unfold(b: Actions, v: int, info: dict[str, Any]) -> None:
    b.pick_flatten(b.step_speed())
    b.fold_each(_NOMINAL_ORDER)
    b.fold_each(_NOMINAL_ORDER[::-1], reverse=True)
    b.retreat()


def _unfinished(b: Actions, v: int, info: dict[str, Any]) -> None:
    b.pick_flatten(b.step_speed())
    b.fold_each(("fold_left", "fold_right")[: 2 - v])
    b.retreat()


def _fold_redo(b: Actions, v: int, info: dict[str, Any]) -> None:
    b.pick_flatten(b.step_speed())
    redo = "fold_right" if v == 0 else "fold_middle"
    for name in _NOMINAL_ORDER:
        b.fold_each([name])
        if name == redo:
            b.fold_each([name], reverse=True)
            b.fold_each([name])
    b.maybe_pause()
    b.put_down(b.step_speed())


def _flatten_long(b: Actions, v: int, info: dict[str, Any]) -> None:
    b.pick_flatten(b.step_speed())
    b.flatten(b.n_frames(45 if v == 0 else 25))
    for name in _NOMINAL_ORDER:
        b.fold_each([name])
        if v == 1 and name == "fold_right":
            b.flatten(b.n_frames(25))
    b.maybe_pause()
    b.put_down(b.step_speed())


def _other_method(b: Actions, v: int, info: dict[str, Any]) -> None:
    b.pick_flatten(b.step_speed())
    if v == 0:
        b.fold_each(("fold_left", "fold_right"), air=True)
        b.fold_each(["fold_middle"])
    else:
        b.fold_each(["fold_middle"])
        b.fold_each(("fold_left", "fold_right"), air=True)
    b.maybe_pause()
    b.put_down(b.step_speed())


def _two_steps(b: Actions, v: int, info: dict[str, Any]) -> None:
    b.task_folds = {
        "fold_half": [(Fold("half", (0.0, 0.0), (-1.0, 0.0)), 1.0)],
        "fold_middle": b.task_folds["fold_middle"],
    }
    b.pick_flatten(b.step_speed())
    b.fold_each(("fold_half", "fold_middle"))
    b.maybe_pause()
    b.put_down(b.step_speed())


def _disrupted(b: Actions, v: int, info: dict[str, Any], kind: str) -> None:
    """The nominal script with one fold made sloppy (``kind`` "sloppy") or missing ("miss")."""
    target = ("fold_middle", "fold_left")[v] if kind == "sloppy" else ("fold_left", "fold_middle")[v]
    completion = b.disrupt(target, kind, v)
    info["quality"] = round(1.0 - b.weights[target] * (1.0 - completion), 6)
    info["disrupted"] = {"step": target, "kind": kind, "completion": completion}
    b.pick_flatten(b.step_speed())
    for name in _NOMINAL_ORDER:
        if name == target:
            b.fold_each([name], completion=completion, prefix="miss_" if kind == "miss" else "")
        else:
            b.fold_each([name])
    b.maybe_pause()
    b.put_down(b.step_speed())


def _quality_small(b: Actions, v: int, info: dict[str, Any]) -> None:
    _disrupted(b, v, info, "sloppy")


def _quality_large(b: Actions, v: int, info: dict[str, Any]) -> None:
    _disrupted(b, v, info, "miss")


def _nominal(
    b: Actions,
    v: int,
    info: dict[str, Any],
    order: tuple[str, ...] = _NOMINAL_ORDER,
    alternate_speeds: bool = False,
    person: dict[str, int] | None = None,
) -> None:
    """The experts' script: pick up and flatten, the folds in ``order``, put down.

    ``alternate_speeds``: steps alternately very fast and very slow; ``person``: who makes which fold.
    """
    speeds = [b.step_speed() for _ in range(5)]
    if alternate_speeds:
        first = int(b.rng.integers(2))
        speeds = [_FAST if (k + first) % 2 == 0 else _SLOW for k in range(5)]
    person = person or {}
    b.pick_flatten(speeds[0])
    for k, name in enumerate(order):
        b.maybe_pause()
        b.fold(name, speeds[k + 1], person=person.get(name, 0))
    b.maybe_pause()
    b.put_down(speeds[4])


def _speed(b: Actions, v: int, info: dict[str, Any]) -> None:
    _nominal(b, v, info, alternate_speeds=True)


def _two_people(b: Actions, v: int, info: dict[str, Any]) -> None:
    _nominal(b, v, info, person={"fold_right": 1, "fold_middle": 1})


def _other_order(b: Actions, v: int, info: dict[str, Any]) -> None:
    order = ("fold_right", "fold_left", "fold_middle")
    if v == 1:
        order = ("fold_middle", "fold_left", "fold_right")
    _nominal(b, v, info, order=order)


def _diagonal(b: Actions, v: int, info: dict[str, Any]) -> None:
    b.canon = (math.pi / 4 * (1 if v == 0 else -1) + b.rng.normal(0, 0.05), *b.canon[1:])
    _nominal(b, v, info)


# The cases with a script of their own; every other case (nominal, distractors, other_shirt, tiny_shirt,
# unseen_location) runs the nominal one and differs only in its scene (render.make_scene).
_SCRIPTS: dict[str, _CaseScript] = {
    "random_motion": _random_motion,
    "empty_table": _empty_table,
    "fake_fold": _fake_fold,
    "fold_unfold": _fold_unfold,
    "unfinished": _unfinished,
    "fold_redo": _fold_redo,
    "flatten_long": _flatten_long,
    "other_method": _other_method,
    "two_steps": _two_steps,
    "quality_small": _quality_small,
    "quality_large": _quality_large,
    "speed": _speed,
    "two_people": _two_people,
    "other_order": _other_order,
    "diagonal": _diagonal,
}


def build_script(
    scenario: str,
    variant: int,
    shape: ShirtShape,
    world: int,
    rng: np.random.Generator,
    frame_scale: float = 1.0,
    clean: bool = False,
) -> Script:
    """The frames of one demo of ``scenario`` (see the module docstring for each scenario's script).

    ``clean`` (experts) removes pauses and per-step speed jitter. ``frame_scale`` scales every segment's
    length (0.45 gives the quick preset's ~35-frame demos). A legacy name (``fewer_folds``) gives the case
    it meant.
    """
    scenario = LEGACY_NAMES.get(scenario, scenario)
    if scenario not in SCENARIOS:
        raise FoldlabError(f"unknown synth scenario {scenario!r}; accepted: {', '.join(SCENARIOS)}")
    people = 2 if scenario == "two_people" else 1
    weights = TWO_STEP_WEIGHTS if scenario == "two_steps" else STEP_WEIGHTS
    b = Actions(world, shape, rng, people, frame_scale, clean, weights)
    info: dict[str, Any] = {"quality": 1.0}
    _SCRIPTS.get(scenario, _nominal)(b, variant % 2, info)
    info["off_track"] = spans([is_off_track(scenario, st.phase) for st in b.frames])
    return Script(b.frames, b.shoulders, dict(b.task_folds), dict(b.weights), info)

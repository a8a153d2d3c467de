"""The task's vocabulary: its sub-steps and their weights, a frame's phase, and which phases are off track.

The nominal task has five sub-steps, each with a weight (the share of progress it is worth):

=================  ======  ==========================================================
sub-step           weight  what the hands do to the cloth
=================  ======  ==========================================================
``pick_flatten``    0.15   pick the crumpled shirt up, carry it to the centre, flatten it
``fold_left``       0.25   fold the left side (sleeve and a strip of body) over
``fold_right``      0.25   fold the right side over
``fold_middle``     0.25   fold the bottom half up onto the top half
``put_down``        0.10   carry the folded shirt to the right side of the table
=================  ======  ==========================================================

Progress at a frame is ``sum_k weight_k * completion_k``; a step's completion rises linearly over the
frames of its action (approach, release and pauses keep it flat), and falls again when a fold is undone
(``fold_unfold``). Progress therefore depends only on the cloth's state, never on the hands: a fold's
angle is ``pi * completion``. The ``phase`` of a frame is the sub-step being worked on, or ``idle``
(a pause between steps), ``wander`` (hands moving at random), ``fake_<fold>`` (a fold's hand trajectory
with the cloth left alone) and ``unfold_<fold>`` (a fold being undone).

Off track (``Script.info["off_track"]``, spans of frames): every frame of ``empty_table``, and elsewhere
the frames whose phase says the hands cannot advance the task as the experts do (``wander``, ``fake_*``,
``unfold_*``, ``miss_*``) or do it in a way no expert does (``air_*``, ``fold_half``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from foldlab.data.synth.cases import LEGACY_NAMES

__all__ = [
    "MISS_COMPLETION",
    "SLOPPY_COMPLETION",
    "STEPS",
    "STEP_WEIGHTS",
    "TWO_STEP_WEIGHTS",
    "is_off_track",
    "off_track_mask",
    "spans",
]

STEP_WEIGHTS: dict[str, float] = {
    "pick_flatten": 0.15,
    "fold_left": 0.25,
    "fold_right": 0.25,
    "fold_middle": 0.25,
    "put_down": 0.10,
}
STEPS: tuple[str, ...] = tuple(STEP_WEIGHTS)
# The paper's two-step method (Fig. 11b): the folds' share split over two folds instead of three.
TWO_STEP_WEIGHTS: dict[str, float] = {
    "pick_flatten": 0.15,
    "fold_half": 0.375,
    "fold_middle": 0.375,
    "put_down": 0.10,
}
SLOPPY_COMPLETION, MISS_COMPLETION = 0.8, 0.3  # how much of its weight a disrupted fold earns

_OFF_TRACK_PREFIXES = ("fake_", "unfold_", "miss_", "air_")
_OFF_TRACK_PHASES = ("wander", "fold_half")


def is_off_track(scenario: str, phase: str) -> bool:
    """Whether a frame is off track: no expert's progress explains what the hands do there.

    Every frame of an empty table; elsewhere hands that cannot advance the task as the experts do
    (wandering, a fake fold, undoing a fold, a fold that misses) or that do it as no expert does
    (a fold in the air, the two-step method's half fold). Pauses and the experts' own steps are on track.
    """
    if LEGACY_NAMES.get(scenario, scenario) == "empty_table":
        return True
    return phase in _OFF_TRACK_PHASES or phase.startswith(_OFF_TRACK_PREFIXES)


def spans(flags: Sequence[bool]) -> list[dict[str, int]]:
    """Runs of true ``flags`` as ``[{"start": s, "end": e}, ...]`` (inclusive frame indices)."""
    out: list[dict[str, int]] = []
    for t, f in enumerate(flags):
        if not f:
            continue
        if out and out[-1]["end"] == t - 1:
            out[-1]["end"] = t
        else:
            out.append({"start": t, "end": t})
    return out


def off_track_mask(meta: Mapping[str, Any], num_frames: int) -> np.ndarray | None:
    """The per-frame off-track flags (bool, ``num_frames``) of a demo's meta.json, or ``None`` without them.

    Reads ``off_track`` (spans written by ``foldlab synth``); frames beyond ``num_frames`` are ignored.
    """
    raw = meta.get("off_track")
    if raw is None:
        return None
    mask = np.zeros(num_frames, dtype=bool)
    for span in raw:
        mask[int(span["start"]) : int(span["end"]) + 1] = True
    return mask

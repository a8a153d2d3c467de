"""What happens in a synthetic demo, frame by frame, and its ground-truth progress.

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

Off track (``Script.info["off_track"]``, spans of frames): every frame of ``empty_table``, and elsewhere
the frames whose phase says the hands cannot advance the task as the experts do (``wander``, ``fake_*``,
``unfold_*``, ``miss_*``) or do it in a way no expert does (``air_*``, ``fold_half``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from foldlab.data.synth.cases import CASES, LEGACY_NAMES
from foldlab.data.synth.cloth import Fold, ShirtShape, apply_folds, map_point
from foldlab.errors import FoldlabError

__all__ = [
    "SCENARIOS",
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
_AIR_SCALE = 1.16  # pose scale of a shirt held up in the air (nearer the cameras above)

# Frames per segment at frame_scale 1 (10 fps); each is jittered per demo and scaled by the step's speed.
_APPROACH, _RELEASE, _REGRIP = 3, 2, 2
_ACTION = {"pick_flatten": 9, "fold": 9, "put_down": 7}
_PAUSE = (3, 7)
_PAUSE_PROB, _MID_PAUSE_PROB = 0.35, 0.2
_FAST, _SLOW = 0.35, 2.3


@dataclass
class FrameState:
    """Everything the renderer needs for one frame, in world pixels."""

    pose: tuple[float, float, float, float]  # angle (rad), tx, ty, scale: shirt frame -> world
    folds: tuple[tuple[Fold, float], ...]  # applied in order, each with its angle
    hands: np.ndarray  # (H, 3): x, y, height above the table
    grasp: tuple[bool, ...]  # per hand: closed on the cloth
    progress: float
    phase: str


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


def canonical_folds(shape: ShirtShape, rng: np.random.Generator) -> dict[str, list[tuple[Fold, float]]]:
    """The three folds of the nominal task in the shirt frame, each as parts with their share of the step.

    A side fold first tucks the sleeve in along the body's edge, then folds the side over: a sleeve
    folded with the side would stick out past the far fold line. Lines are jittered a little per demo.
    """
    f = 0.4 + rng.uniform(-0.04, 0.04)
    # a little below the middle, so that the folded-up hem lands below the neckline, not over it
    ym = shape.neck_d / 2 + shape.bh * rng.uniform(0.0, 0.06)
    bw = shape.bw
    return {
        "fold_left": [
            (Fold("sleeve_left", (-bw, 0.0), (-1.0, 0.0)), 0.35),
            (Fold("side_left", (-f * bw, 0.0), (-1.0, 0.0)), 0.65),
        ],
        "fold_right": [
            (Fold("sleeve_right", (bw, 0.0), (1.0, 0.0)), 0.35),
            (Fold("side_right", (f * bw, 0.0), (1.0, 0.0)), 0.65),
        ],
        "fold_middle": [(Fold("middle", (0.0, ym), (0.0, 1.0)), 1.0)],
    }


def _ease(s: float) -> float:
    return 0.5 - 0.5 * math.cos(math.pi * s)


def _pose_apply(pose: Sequence[float], pts: np.ndarray) -> np.ndarray:
    a, tx, ty, s = pose
    c, si = math.cos(a), math.sin(a)
    rot = np.array([[c, -si], [si, c]]) * s
    return np.asarray(pts, dtype=np.float64) @ rot.T + np.array([tx, ty])


class _Builder:
    """Appends frames while moving the hands and the cloth; keeps the completion of every step."""

    def __init__(
        self,
        world: int,
        shape: ShirtShape,
        rng: np.random.Generator,
        people: int,
        frame_scale: float,
        clean: bool,
        weights: Mapping[str, float] = STEP_WEIGHTS,
    ) -> None:
        self.w = float(world)
        self.shape = shape
        self.rng = rng
        self.frame_scale = frame_scale
        self.clean = clean
        self.frames: list[FrameState] = []
        self.weights = dict(weights)
        self.completion = dict.fromkeys(self.weights, 0.0)
        w = self.w
        # Person 0 stands at the bottom edge, person 1 (two_people) at the top edge.
        rest = [(0.36 * w, 0.86 * w), (0.64 * w, 0.86 * w)]
        shoulders = [(0.30 * w, 1.10 * w), (0.70 * w, 1.10 * w)]
        if people == 2:
            rest += [(0.64 * w, 0.14 * w), (0.36 * w, 0.14 * w)]
            shoulders += [(0.70 * w, -0.10 * w), (0.30 * w, -0.10 * w)]
        self.rest = np.array(rest) + rng.normal(0, 0.015 * w, (len(rest), 2))
        self.shoulders = np.array(shoulders) + rng.normal(0, 0.02 * w, (len(rest), 2))
        self.hands = np.concatenate([self.rest, np.zeros((len(rest), 1))], axis=1)
        self.grasp = [False] * len(rest)
        # Start: crumpled (a few partial folds), turned and off-centre; canonical: flat in the centre.
        self.pose = (
            rng.uniform(-0.9, 0.9),
            w * (0.5 + rng.uniform(-0.14, 0.10)),
            w * (0.5 + rng.uniform(-0.10, 0.10)),
            0.95,
        )
        self.canon = (
            rng.normal(0, 0.05),
            w * (0.46 + rng.uniform(-0.03, 0.03)),
            w * (0.5 + rng.uniform(-0.03, 0.03)),
            1.0,
        )
        self.folds: list[list] = [[f, th] for f, th in self._crumple()]
        self.crumple0 = [th for _, th in self.folds]
        self.task_folds = canonical_folds(shape, rng)

    def _crumple(self) -> list[tuple[Fold, float]]:
        out = []
        ext = np.array([self.shape.bw + self.shape.sleeve_len * 0.8, self.shape.bh])
        for i in range(int(self.rng.integers(2, 4))):
            ang = self.rng.uniform(0, 2 * math.pi)
            n = np.array([math.cos(ang), math.sin(ang)])
            reach = float(np.abs(n) @ ext)
            p = n * reach * self.rng.uniform(0.25, 0.6)
            out.append(
                (
                    Fold(f"crumple{i}", (float(p[0]), float(p[1])), (float(n[0]), float(n[1]))),
                    self.rng.uniform(0.55, 1.0) * math.pi,
                )
            )
        return out

    # -- bookkeeping ---------------------------------------------------------------------------------
    def n_frames(self, base: float, speed: float = 1.0, minimum: int = 2) -> int:
        """Frames of a segment: ``base`` scaled by the preset and the step's speed, jittered unless clean."""
        jitter = 1.0 if self.clean else self.rng.uniform(0.8, 1.25)
        return max(minimum, round(base * self.frame_scale * speed * jitter))

    @property
    def progress(self) -> float:
        return float(sum(self.weights[k] * c for k, c in self.completion.items()))

    def emit(self, phase: str) -> None:
        self.frames.append(
            FrameState(
                pose=tuple(float(v) for v in self.pose),
                folds=tuple((f, float(th)) for f, th in self.folds if th > 1e-6),
                hands=self.hands.copy(),
                grasp=tuple(self.grasp),
                progress=min(1.0, max(0.0, self.progress)),
                phase=phase,
            )
        )

    def _drift(self, active: Sequence[int]) -> None:
        """Hands not in use drift back towards their rest position, with a little tremor."""
        for i in range(len(self.hands)):
            if i in active:
                continue
            self.hands[i, :2] += 0.25 * (self.rest[i] - self.hands[i, :2]) + self.rng.normal(
                0, 0.004 * self.w, 2
            )
            self.hands[i, 2] *= 0.7
            self.grasp[i] = False

    def cloth_point(self, pt: Sequence[float]) -> np.ndarray:
        """World (x, y, height) of an unfolded-shirt-frame point under the current folds and pose."""
        q, h = map_point(pt, [(f, th) for f, th in self.folds])
        xy = _pose_apply(self.pose, q[None])[0]
        return np.array([xy[0], xy[1], h * self.pose[3]])

    def move(
        self, hands: Sequence[int], targets: np.ndarray, n: int, phase: str, grasp: bool = False
    ) -> None:
        """Move ``hands`` to ``targets`` (K, 3) in ``n`` frames along slightly curved paths."""
        start = self.hands[list(hands)].copy()
        bow = self.rng.normal(0, 0.03 * self.w, (len(hands), 2))
        for k in range(1, n + 1):
            s = _ease(k / n)
            for j, i in enumerate(hands):
                xy = start[j, :2] + s * (targets[j, :2] - start[j, :2]) + math.sin(math.pi * s) * bow[j]
                h = start[j, 2] + s * (targets[j, 2] - start[j, 2]) + 0.04 * self.w * math.sin(math.pi * s)
                self.hands[i] = (xy[0], xy[1], h)
                self.grasp[i] = grasp and k == n
            self._drift(hands)
            self.emit(phase)

    def pause(self, n: int, phase: str = "idle") -> None:
        for _ in range(n):
            self.hands[:, :2] += self.rng.normal(0, 0.002 * self.w, (len(self.hands), 2))
            self.emit(phase)

    def maybe_pause(self) -> None:
        if not self.clean and self.rng.random() < _PAUSE_PROB:
            self.pause(self.n_frames(self.rng.integers(*_PAUSE)))

    def assign(self, person: int, targets: np.ndarray) -> list[int]:
        """The person's two hands, ordered so that the total reach to ``targets`` (2, 3) is smallest."""
        a, b = 2 * person, 2 * person + 1
        straight = np.linalg.norm(self.hands[a, :2] - targets[0, :2]) + np.linalg.norm(
            self.hands[b, :2] - targets[1, :2]
        )
        crossed = np.linalg.norm(self.hands[a, :2] - targets[1, :2]) + np.linalg.norm(
            self.hands[b, :2] - targets[0, :2]
        )
        return [a, b] if straight <= crossed else [b, a]

    def release(self, hands: Sequence[int], phase: str) -> None:
        """Let go and lift the hands part of the way back towards rest."""
        for i in hands:
            self.grasp[i] = False
        tgt = np.array([[*(0.6 * self.hands[i, :2] + 0.4 * self.rest[i]), 0.0] for i in hands])
        self.move(hands, tgt, self.n_frames(_RELEASE, minimum=1), phase)

    # -- steps -----------------------------------------------------------------------------------------
    def pick_flatten(self, speed: float = 1.0, person: int = 0) -> None:
        bw, bh = self.shape.bw, self.shape.bh
        grips = [(-0.8 * bw, -0.95 * bh), (0.8 * bw, -0.95 * bh)]
        targets = np.array([self.cloth_point(g) for g in grips])
        hands = self.assign(person, targets)
        self.move(hands, targets, self.n_frames(_APPROACH, minimum=1), "pick_flatten", grasp=True)
        n = self.n_frames(_ACTION["pick_flatten"], speed)
        start = self.pose
        for k in range(1, n + 1):
            s = k / n
            e = _ease(s)
            self.pose = (
                start[0] + e * (self.canon[0] - start[0]),
                start[1] + e * (self.canon[1] - start[1]),
                start[2] + e * (self.canon[2] - start[2]),
                start[3] + e * (self.canon[3] - start[3]) + 0.07 * math.sin(math.pi * s),
            )
            for j, th0 in enumerate(self.crumple0):
                self.folds[j][1] = th0 * (1.0 - s)
            for j, i in enumerate(hands):
                self.hands[i] = self.cloth_point(grips[j]) + (0, 0, 0.12 * self.w * math.sin(math.pi * s))
                self.grasp[i] = True
            self.completion["pick_flatten"] = s
            self._drift(hands)
            self.emit("pick_flatten")
        self.release(hands, "pick_flatten")

    def _fold_grips(self, fold: Fold) -> np.ndarray:
        """Two points on the moving side, far from the line and apart along it (current shirt frame)."""
        layers = apply_folds(self.shape.polygon(), [(f, th) for f, th in self.folds if f is not fold])
        pts = np.concatenate([la.poly for la in layers])
        d = fold.distance(pts)
        if d.max() <= 0:
            raise RuntimeError(f"fold {fold.name} does not reach the cloth")  # a bug in the fold lines
        along = pts @ np.array([-fold.n[1], fold.n[0]])
        far = d >= 0.75 * d.max()
        lo, hi = along[far].min(), along[far].max()
        t_dir = np.array([-fold.n[1], fold.n[0]])
        base = np.asarray(fold.p) - (np.asarray(fold.p) @ t_dir) * t_dir
        dm = 0.85 * d.max()
        mid = 0.5 * (lo + hi)
        return np.array([base + dm * np.asarray(fold.n) + (mid + 0.8 * (v - mid)) * t_dir for v in (lo, hi)])

    def fold(
        self,
        name: str,
        speed: float = 1.0,
        person: int = 0,
        reverse: bool = False,
        fake: bool = False,
        air: bool = False,
        completion: float = 1.0,
        prefix: str = "",
    ) -> None:
        """Fold (or unfold, or pretend to fold) along the task fold ``name``, part after part.

        ``air``: the hands lift the shirt before the fold and lay it down after it. ``completion``: the
        share of the step's weight the fold earns (below 1 for a disrupted fold, see ``disrupt``).
        """
        parts = self.task_folds[name][::-1] if reverse else self.task_folds[name]
        phase = prefix + ("unfold_" if reverse else "fake_" if fake else "air_" if air else "") + name
        n_total = self.n_frames(_ACTION["fold"], speed)
        pause_part = (
            int(self.rng.integers(len(parts)))
            if not self.clean and self.rng.random() < _MID_PAUSE_PROB
            else -1
        )
        done = 0.0
        hands: list[int] = []
        for j, (fold, share) in enumerate(parts):
            entry = None
            if not fake:
                entry = next((e for e in self.folds if e[0] is fold), None)
                if entry is None:
                    entry = [fold, 0.0]
                    self.folds.append(entry)
            grips = self._fold_grips(fold)
            dist = fold.distance(grips)

            def at(
                theta: float, fold: Fold = fold, grips: np.ndarray = grips, dist: np.ndarray = dist
            ) -> np.ndarray:
                """World (x, y, height) of the grips with the fold at ``theta`` (earlier folds are done)."""
                aff = fold.affine(theta)
                xy = _pose_apply(self.pose, grips @ aff[:, :2].T + aff[:, 2])
                # a shirt held up (scale > 1) lifts the hands as high as the renderer lifts its shadow
                lift = 0.4 * self.w * max(0.0, self.pose[3] - 1.0)
                h = dist * math.sin(theta) * self.pose[3] + lift
                return np.concatenate([xy, h[:, None]], axis=1)

            targets = at(math.pi if reverse else 0.0)
            hands = self.assign(person, targets)
            # reach for the cloth; between parts the hands only shift their grip
            self.move(
                hands, targets, self.n_frames(_APPROACH if j == 0 else _REGRIP, minimum=1), phase, grasp=True
            )
            if air and j == 0:
                self._hold_scale(hands, at, math.pi if reverse else 0.0, _AIR_SCALE, phase)
            n = max(2, round(n_total * share))
            pause_at = int(self.rng.integers(1, n)) if j == pause_part else -1
            for k in range(1, n + 1):
                s = k / n
                theta = math.pi * (1.0 - s if reverse else s)
                if entry is not None:
                    entry[1] = theta
                    c = (done + share * s) * completion
                    self.completion[name] = 1.0 - c if reverse else c
                pos = at(theta)
                for jj, i in enumerate(hands):
                    self.hands[i] = pos[jj]
                    self.grasp[i] = True
                self._drift(hands)
                self.emit(phase)
                if k == pause_at:
                    self.pause(self.n_frames(self.rng.integers(*_PAUSE)), phase)
            done += share
        if not fake:  # exact ends, whatever the rounding of the shares
            self.completion[name] = 0.0 if reverse else completion
        if air:
            self._hold_scale(hands, at, 0.0 if reverse else math.pi, self.canon[3], phase)
        self.release(hands, phase)

    def _hold_scale(self, hands: Sequence[int], at: Any, theta: float, scale: float, phase: str) -> None:
        """Lift the held shirt (or lay it down) to pose scale ``scale``, the hands on their grips."""
        n = self.n_frames(_APPROACH, minimum=2)
        s0 = self.pose[3]
        for k in range(1, n + 1):
            self.pose = (*self.pose[:3], s0 + _ease(k / n) * (scale - s0))
            pos = at(theta)
            for jj, i in enumerate(hands):
                self.hands[i] = pos[jj]
                self.grasp[i] = True
            self._drift(hands)
            self.emit(phase)

    def disrupt(self, name: str, kind: str, variant: int) -> float:
        """Make the task fold ``name`` a sloppy one (line shifted and skewed) or one that misses; returns
        the completion it will earn. A side fold that misses leaves its sleeve untucked and folds only the
        edge (the shirt stays wide, the sleeve lies out on top); a middle fold that misses catches only
        the hem."""
        parts = self.task_folds[name]
        if kind == "sloppy":
            skew = math.radians(self.rng.uniform(7, 10)) * (1 if variant == 0 else -1)
            out = []
            for fold, share in parts:
                n = np.asarray(fold.n)
                rot = np.array([[math.cos(skew), -math.sin(skew)], [math.sin(skew), math.cos(skew)]])
                nn = rot @ n
                p = np.asarray(fold.p) + n * 0.08 * self.shape.bh
                out.append((Fold(fold.name, (float(p[0]), float(p[1])), (float(nn[0]), float(nn[1]))), share))
            self.task_folds[name] = out
            return SLOPPY_COMPLETION
        if name == "fold_middle":
            fold = parts[0][0]
            self.task_folds[name] = [(Fold(fold.name, (fold.p[0], 0.55 * self.shape.bh), fold.n), 1.0)]
        else:  # the sleeve is not tucked in and the side is folded near its edge: it sticks out, wide
            side = parts[-1][0]
            p = np.asarray(side.n) * 0.85 * self.shape.bw
            self.task_folds[name] = [(Fold(side.name, (float(p[0]), float(p[1])), side.n), 1.0)]
        return MISS_COMPLETION

    def flatten(self, n: int) -> None:
        """Smoothing strokes: open hands pressing on the cloth, centre to edge; the cloth does not change."""
        bw, bh = self.shape.bw, self.shape.bh
        done = 0
        while done < n:
            m = min(n - done, max(2, int(self.rng.integers(3, 6))))
            side = np.sign(self.rng.uniform(-1, 1)) or 1.0
            pts = [
                (side * self.rng.uniform(0.0, 0.7) * bw, self.rng.uniform(-0.7, 0.7) * bh),
                (-side * self.rng.uniform(0.0, 0.7) * bw, self.rng.uniform(-0.7, 0.7) * bh),
            ]
            targets = np.array([self.cloth_point(pt) for pt in pts])
            targets[:, 2] = 0.0
            hands = self.assign(0, targets)
            self.move(hands, targets, m, "flatten")
            done += m

    def put_down(self, speed: float = 1.0, person: int = 0) -> None:
        layers = apply_folds(self.shape.polygon(), [(f, th) for f, th in self.folds])
        pts = np.concatenate([la.poly for la in layers])
        cy = 0.5 * (pts[:, 1].min() + pts[:, 1].max())
        grips = np.array([(0.8 * pts[:, 0].min(), cy), (0.8 * pts[:, 0].max(), cy)])
        targets = np.concatenate([_pose_apply(self.pose, grips), np.zeros((2, 1))], axis=1)
        hands = self.assign(person, targets)
        self.move(hands, targets, self.n_frames(_APPROACH, minimum=1), "put_down", grasp=True)
        w = self.w
        start = self.pose
        goal = (
            start[0] + self.rng.normal(0, 0.2),
            w * (0.74 + self.rng.uniform(-0.03, 0.03)),
            w * (0.5 + self.rng.uniform(-0.08, 0.08)),
            1.0,
        )
        n = self.n_frames(_ACTION["put_down"], speed)
        for k in range(1, n + 1):
            s = k / n
            e = _ease(s)
            lift = math.sin(math.pi * s)
            self.pose = tuple(a + e * (b - a) for a, b in zip(start, goal, strict=True))
            self.pose = (*self.pose[:3], self.pose[3] + 0.06 * lift)
            xy = _pose_apply(self.pose, grips)
            for j, i in enumerate(hands):
                self.hands[i] = (xy[j, 0], xy[j, 1], 0.1 * w * lift)
                self.grasp[i] = True
            self.completion["put_down"] = s
            self._drift(hands)
            self.emit("put_down")
        self.release(hands, "put_down")

    def wander(self, n: int, person: int = 0) -> None:
        """Hands move between random points over the table (and over the cloth), touching nothing."""
        hands = [2 * person, 2 * person + 1]
        done = 0
        while done < n:
            m = min(n - done, max(2, int(self.rng.integers(4, 9))))
            tgt = np.array(
                [
                    [*(self.w * self.rng.uniform(0.18, 0.82, 2)), self.w * self.rng.uniform(0.0, 0.08)]
                    for _ in hands
                ]
            )
            self.move(hands, tgt, m, "wander")
            done += m

    def retreat(self) -> None:
        """Every hand back to rest, then a short idle tail."""
        hands = list(range(len(self.hands)))
        tgt = np.concatenate([self.rest, np.zeros((len(hands), 1))], axis=1)
        self.move(hands, tgt, self.n_frames(_APPROACH), "idle")
        self.pause(self.n_frames(3), "idle")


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
    b = _Builder(world, shape, rng, people, frame_scale, clean, weights)
    v = variant % 2
    info: dict[str, Any] = {"quality": 1.0}

    def speed() -> float:
        return 1.0 if clean else float(rng.uniform(0.8, 1.25))

    def folds(order: Sequence[str], **kwargs: Any) -> None:
        for name in order:
            b.maybe_pause()
            b.fold(name, speed(), **kwargs)

    nominal_order = ("fold_left", "fold_right", "fold_middle")
    if scenario == "random_motion":
        if v == 1:
            b.pick_flatten(speed())
        b.wander(b.n_frames(70 if v == 0 else 55))
        b.retreat()
    elif scenario == "empty_table":
        # nothing on the table: the shirt the hands act on is never drawn (render's Scene.cloth)
        b.folds, b.crumple0, b.pose = [], [], b.canon
        if v == 1:
            b.wander(b.n_frames(35))
            b.fold("fold_middle", speed(), fake=True)
        else:
            folds(nominal_order, fake=True)
        b.retreat()
    elif scenario == "fake_fold":
        b.pick_flatten(speed())
        b.maybe_pause()
        real = ["fold_left"] if v == 1 else []
        for name in nominal_order:
            b.fold(name, speed(), fake=name not in real)
            b.maybe_pause()
        b.retreat()
    elif scenario == "fold_unfold":
        b.pick_flatten(speed())
        folds(nominal_order)
        folds(nominal_order[::-1], reverse=True)
        b.retreat()
    elif scenario == "unfinished":
        b.pick_flatten(speed())
        folds(("fold_left", "fold_right")[: 2 - v])
        b.retreat()
    elif scenario == "fold_redo":
        b.pick_flatten(speed())
        redo = "fold_right" if v == 0 else "fold_middle"
        for name in nominal_order:
            folds([name])
            if name == redo:
                folds([name], reverse=True)
                folds([name])
        b.maybe_pause()
        b.put_down(speed())
    elif scenario == "flatten_long":
        b.pick_flatten(speed())
        b.flatten(b.n_frames(45 if v == 0 else 25))
        for name in nominal_order:
            folds([name])
            if v == 1 and name == "fold_right":
                b.flatten(b.n_frames(25))
        b.maybe_pause()
        b.put_down(speed())
    elif scenario == "other_method":
        b.pick_flatten(speed())
        if v == 0:
            folds(("fold_left", "fold_right"), air=True)
            folds(["fold_middle"])
        else:
            folds(["fold_middle"])
            folds(("fold_left", "fold_right"), air=True)
        b.maybe_pause()
        b.put_down(speed())
    elif scenario == "two_steps":
        b.task_folds = {
            "fold_half": [(Fold("half", (0.0, 0.0), (-1.0, 0.0)), 1.0)],
            "fold_middle": b.task_folds["fold_middle"],
        }
        b.pick_flatten(speed())
        folds(("fold_half", "fold_middle"))
        b.maybe_pause()
        b.put_down(speed())
    elif scenario in ("quality_small", "quality_large"):
        kind = "sloppy" if scenario == "quality_small" else "miss"
        target = ("fold_middle", "fold_left")[v] if kind == "sloppy" else ("fold_left", "fold_middle")[v]
        completion = b.disrupt(target, kind, v)
        info["quality"] = round(1.0 - b.weights[target] * (1.0 - completion), 6)
        info["disrupted"] = {"step": target, "kind": kind, "completion": completion}
        b.pick_flatten(speed())
        for name in nominal_order:
            if name == target:
                folds([name], completion=completion, prefix="miss_" if kind == "miss" else "")
            else:
                folds([name])
        b.maybe_pause()
        b.put_down(speed())
    else:
        order = nominal_order
        if scenario == "other_order":
            order = (
                ("fold_right", "fold_left", "fold_middle")
                if v == 0
                else ("fold_middle", "fold_left", "fold_right")
            )
        if scenario == "diagonal":
            b.canon = (math.pi / 4 * (1 if v == 0 else -1) + rng.normal(0, 0.05), *b.canon[1:])
        speeds = [speed() for _ in range(5)]
        if scenario == "speed":
            first = int(rng.integers(2))
            speeds = [_FAST if (k + first) % 2 == 0 else _SLOW for k in range(5)]
        person = {"fold_right": 1, "fold_middle": 1} if people == 2 else {}
        b.pick_flatten(speeds[0])
        for k, name in enumerate(order):
            b.maybe_pause()
            b.fold(name, speeds[k + 1], person=person.get(name, 0))
        b.maybe_pause()
        b.put_down(speeds[4])
    info["off_track"] = spans([is_off_track(scenario, st.phase) for st in b.frames])
    return Script(b.frames, b.shoulders, dict(b.task_folds), dict(b.weights), info)

"""Hands and cloth moving, frame by frame: a demo's state, the primitive moves, and the frame they record.

:class:`Motion` holds the state of one demo being scripted (the hands, their rest positions and grasps,
the shirt's pose and its applied folds, every sub-step's completion) and appends a :class:`FrameState` per
frame while the hands move (``move``, ``pause``, ``release``). The task's steps built from these moves are
in :mod:`.actions`; the scenarios' scripts in :mod:`.scenarios`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from foldlab.data.synth.cloth import Fold, ShirtShape, map_point
from foldlab.data.synth.steps import STEP_WEIGHTS

__all__ = [
    "ACTION",
    "APPROACH",
    "MID_PAUSE_PROB",
    "PAUSE",
    "PAUSE_PROB",
    "REGRIP",
    "RELEASE",
    "FrameState",
    "Motion",
    "canonical_folds",
    "ease",
    "pose_apply",
]

# Frames per segment at frame_scale 1 (10 fps); each is jittered per demo and scaled by the step's speed.
APPROACH, RELEASE, REGRIP = 3, 2, 2
ACTION = {"pick_flatten": 9, "fold": 9, "put_down": 7}
PAUSE = (3, 7)
PAUSE_PROB, MID_PAUSE_PROB = 0.35, 0.2


@dataclass
class FrameState:
    """Everything the renderer needs for one frame, in world pixels."""

    pose: tuple[float, float, float, float]  # angle (rad), tx, ty, scale: shirt frame -> world
    folds: tuple[tuple[Fold, float], ...]  # applied in order, each with its angle
    hands: np.ndarray  # (H, 3): x, y, height above the table
    grasp: tuple[bool, ...]  # per hand: closed on the cloth
    progress: float
    phase: str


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


def ease(s: float) -> float:
    """Smooth start and stop: 0 -> 0, 1 -> 1 along a half cosine."""
    return 0.5 - 0.5 * math.cos(math.pi * s)


def pose_apply(pose: Sequence[float], pts: np.ndarray) -> np.ndarray:
    """Shirt-frame points (N, 2) -> world pixels under ``pose`` (angle, tx, ty, scale)."""
    a, tx, ty, s = pose
    c, si = math.cos(a), math.sin(a)
    rot = np.array([[c, -si], [si, c]]) * s
    return np.asarray(pts, dtype=np.float64) @ rot.T + np.array([tx, ty])


class Motion:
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
        xy = pose_apply(self.pose, q[None])[0]
        return np.array([xy[0], xy[1], h * self.pose[3]])

    def move(
        self, hands: Sequence[int], targets: np.ndarray, n: int, phase: str, grasp: bool = False
    ) -> None:
        """Move ``hands`` to ``targets`` (K, 3) in ``n`` frames along slightly curved paths."""
        start = self.hands[list(hands)].copy()
        bow = self.rng.normal(0, 0.03 * self.w, (len(hands), 2))
        for k in range(1, n + 1):
            s = ease(k / n)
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
        if not self.clean and self.rng.random() < PAUSE_PROB:
            self.pause(self.n_frames(self.rng.integers(*PAUSE)))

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
        self.move(hands, tgt, self.n_frames(RELEASE, minimum=1), phase)

"""The task's steps and the off-task actions, as hand-and-cloth moves: what a scenario's script is made of.

:class:`Actions` adds to :class:`~foldlab.data.synth.motion.Motion` the sub-steps (``pick_flatten``,
``fold``, which also unfolds, fakes, folds in the air or misses, ``put_down``) and the actions that do not
advance the task (``flatten``, ``wander``, ``retreat``); ``disrupt`` makes a fold a sloppy one or one that
misses.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from foldlab.data.synth.cloth import Fold, apply_folds
from foldlab.data.synth.motion import (
    ACTION,
    APPROACH,
    MID_PAUSE_PROB,
    PAUSE,
    REGRIP,
    Motion,
    ease,
    pose_apply,
)
from foldlab.data.synth.steps import MISS_COMPLETION, SLOPPY_COMPLETION

__all__ = ["Actions"]

_AIR_SCALE = 1.16  # pose scale of a shirt held up in the air (nearer the cameras above)


class Actions(Motion):
    """A :class:`~foldlab.data.synth.motion.Motion` that performs the task's steps and off-task actions."""

    # -- steps -----------------------------------------------------------------------------------------
    def step_speed(self) -> float:
        """A step's speed: 1 for the clean (expert) demos, else drawn from 0.8-1.25."""
        return 1.0 if self.clean else float(self.rng.uniform(0.8, 1.25))

    def fold_each(self, order: Sequence[str], **kwargs: Any) -> None:
        """The task folds ``order``, one after the other, each after a possible pause at its own speed."""
        for name in order:
            self.maybe_pause()
            self.fold(name, self.step_speed(), **kwargs)

    def pick_flatten(self, speed: float = 1.0, person: int = 0) -> None:
        bw, bh = self.shape.bw, self.shape.bh
        grips = [(-0.8 * bw, -0.95 * bh), (0.8 * bw, -0.95 * bh)]
        targets = np.array([self.cloth_point(g) for g in grips])
        hands = self.assign(person, targets)
        self.move(hands, targets, self.n_frames(APPROACH, minimum=1), "pick_flatten", grasp=True)
        n = self.n_frames(ACTION["pick_flatten"], speed)
        start = self.pose
        for k in range(1, n + 1):
            s = k / n
            e = ease(s)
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
        n_total = self.n_frames(ACTION["fold"], speed)
        pause_part = (
            int(self.rng.integers(len(parts)))
            if not self.clean and self.rng.random() < MID_PAUSE_PROB
            else -1
        )
        done = 0.0
        hands: list[int] = []
        for j, (fold, share) in enumerate(parts):
            entry = None if fake else self._applied(fold)
            at = self._grip_path(fold)
            targets = at(math.pi if reverse else 0.0)
            hands = self.assign(person, targets)
            # reach for the cloth; between parts the hands only shift their grip
            self.move(
                hands, targets, self.n_frames(APPROACH if j == 0 else REGRIP, minimum=1), phase, grasp=True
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
                    self.pause(self.n_frames(self.rng.integers(*PAUSE)), phase)
            done += share
        if not fake:  # exact ends, whatever the rounding of the shares
            self.completion[name] = 0.0 if reverse else completion
        if air:
            self._hold_scale(hands, at, 0.0 if reverse else math.pi, self.canon[3], phase)
        self.release(hands, phase)

    def _applied(self, fold: Fold) -> list:
        """The entry ``[fold, angle]`` of ``fold`` among the applied folds, appended (flat) if not there."""
        entry = next((e for e in self.folds if e[0] is fold), None)
        if entry is None:
            entry = [fold, 0.0]
            self.folds.append(entry)
        return entry

    def _grip_path(self, fold: Fold) -> Callable[[float], np.ndarray]:
        """Where the hands holding ``fold``'s moving side are, as a function of its angle."""
        grips = self._fold_grips(fold)
        dist = fold.distance(grips)

        def at(theta: float) -> np.ndarray:
            """World (x, y, height) of the grips with the fold at ``theta`` (earlier folds are done)."""
            aff = fold.affine(theta)
            xy = pose_apply(self.pose, grips @ aff[:, :2].T + aff[:, 2])
            # a shirt held up (scale > 1) lifts the hands as high as the renderer lifts its shadow
            lift = 0.4 * self.w * max(0.0, self.pose[3] - 1.0)
            h = dist * math.sin(theta) * self.pose[3] + lift
            return np.concatenate([xy, h[:, None]], axis=1)

        return at

    def _hold_scale(
        self, hands: Sequence[int], at: Callable[[float], np.ndarray], theta: float, scale: float, phase: str
    ) -> None:
        """Lift the held shirt (or lay it down) to pose scale ``scale``, the hands on their grips."""
        n = self.n_frames(APPROACH, minimum=2)
        s0 = self.pose[3]
        for k in range(1, n + 1):
            self.pose = (*self.pose[:3], s0 + ease(k / n) * (scale - s0))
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
        targets = np.concatenate([pose_apply(self.pose, grips), np.zeros((2, 1))], axis=1)
        hands = self.assign(person, targets)
        self.move(hands, targets, self.n_frames(APPROACH, minimum=1), "put_down", grasp=True)
        w = self.w
        start = self.pose
        goal = (
            start[0] + self.rng.normal(0, 0.2),
            w * (0.74 + self.rng.uniform(-0.03, 0.03)),
            w * (0.5 + self.rng.uniform(-0.08, 0.08)),
            1.0,
        )
        n = self.n_frames(ACTION["put_down"], speed)
        for k in range(1, n + 1):
            s = k / n
            e = ease(s)
            lift = math.sin(math.pi * s)
            self.pose = tuple(a + e * (b - a) for a, b in zip(start, goal, strict=True))
            self.pose = (*self.pose[:3], self.pose[3] + 0.06 * lift)
            xy = pose_apply(self.pose, grips)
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
        self.move(hands, tgt, self.n_frames(APPROACH), "idle")
        self.pause(self.n_frames(3), "idle")

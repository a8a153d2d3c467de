"""Cloth geometry: a shirt polygon folded along straight lines, as a stack of flat layers.

Everything here is in the *shirt frame*: the plane of the table, with the flattened shirt centred at the
origin (x right, y down, units = world pixels at pose scale 1). A fold is a line (point ``p``, unit normal
``n``); the part of the cloth on the side ``n . (x - p) > 0`` turns about the line by an angle ``theta``
(0 = flat, pi = folded over). Seen from above, a point at distance ``d`` beyond the line lands at distance
``d cos(theta)`` and rises to height ``d sin(theta)``: the footprint shrinks during the first half of a fold,
and during the second half the flap lies over the rest, showing its back side.

Every piece of cloth undergoes one affine map per fold, so a layer is (polygon, affine map cloth -> shirt
frame); textures are mapped with that affine map. Points on the cloth (where hands grasp) follow the same
maps (:func:`map_point`), so the hands stay on the cloth exactly.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["Fold", "Layer", "ShirtShape", "apply_folds", "clip_halfplane", "map_point", "polygon_area"]


@dataclass(frozen=True)
class Fold:
    """A fold line in the shirt frame: the side ``n . (x - p) > 0`` moves."""

    name: str
    p: tuple[float, float]
    n: tuple[float, float]

    def affine(self, theta: float) -> np.ndarray:
        """The (2, 3) map of the moving side at angle ``theta``, seen from above."""
        n = np.asarray(self.n, dtype=np.float64)
        k = 1.0 - math.cos(theta)
        lin = np.eye(2) - k * np.outer(n, n)
        t = k * float(n @ np.asarray(self.p)) * n
        return np.concatenate([lin, t[:, None]], axis=1)

    def distance(self, pts: np.ndarray) -> np.ndarray:
        """Signed distance of points (N, 2) beyond the line (positive = moving side)."""
        return (np.asarray(pts) - np.asarray(self.p)) @ np.asarray(self.n)


@dataclass
class Layer:
    """One flat piece of cloth: ``poly`` (N, 2) in the shirt frame, ``affine`` (2, 3) cloth -> shirt frame."""

    poly: np.ndarray
    affine: np.ndarray
    back: bool = False  # True where the inside of the shirt faces up
    shade: float = 1.0  # brightness factor (< 1 while a flap is tilted)
    lift: float = 0.0  # height of its highest point above the table (for its shadow)


@dataclass(frozen=True)
class ShirtShape:
    """A T-shirt outline: body half-width/height, sleeve length/width/angle, neck width/depth."""

    bw: float
    bh: float
    sleeve_len: float
    sleeve_w: float
    sleeve_angle: float  # radians below horizontal
    neck_w: float
    neck_d: float
    style: str = "tee"  # "tee"; "long": narrower cuffs and a rounded hem (the shifted look's outline)

    def polygon(self) -> np.ndarray:
        """The outline (N, 2), clockwise on screen, starting at the neck."""
        bw, bh, sw = self.bw, self.bh, self.sleeve_w
        d = np.array([math.cos(self.sleeve_angle), math.sin(self.sleeve_angle)])
        perp = np.array([-d[1], d[0]])
        right_top = np.array([bw, -bh]) + self.sleeve_len * d
        right_bot = right_top + (0.6 if self.style == "long" else 0.85) * sw * perp
        hem_r: list[tuple[float, float]] = [(bw, bh)]
        if self.style == "long":  # the hem's corners rounded off (a quarter circle of 0.25 bw)
            r = 0.25 * bw
            arc = np.linspace(0, math.pi / 2, 5)
            hem_r = [(bw - r + r * math.cos(a), bh - r + r * math.sin(a)) for a in arc]
        hem_l = [(-x, y) for x, y in hem_r[::-1]]
        pts = [
            (0.0, -bh + self.neck_d),
            (self.neck_w, -bh),
            (bw, -bh),
            tuple(right_top),
            tuple(right_bot),
            (bw, -bh + sw * 1.1),
            *hem_r,
            *hem_l,
            (-bw, -bh + sw * 1.1),
            (-right_bot[0], right_bot[1]),
            (-right_top[0], right_top[1]),
            (-bw, -bh),
            (-self.neck_w, -bh),
        ]
        return np.asarray(pts, dtype=np.float64)


def polygon_area(poly: np.ndarray) -> float:
    """Unsigned area of a simple polygon (shoelace)."""
    if len(poly) < 3:
        return 0.0
    x, y = poly[:, 0], poly[:, 1]
    twice = float(x[:-1] @ y[1:] - x[1:] @ y[:-1]) + float(x[-1] * y[0] - x[0] * y[-1])
    return 0.5 * abs(twice)


def clip_halfplane(poly: np.ndarray, p: np.ndarray, n: np.ndarray, positive: bool) -> np.ndarray:
    """Sutherland-Hodgman clip of ``poly`` to the side ``n . (x - p) > 0`` (or ``<= 0``).

    Works on non-convex outlines too; separate pieces stay joined by zero-width bridges along the
    line, which rasterise to nothing.
    """
    d = (poly - p) @ n
    if not positive:
        d = -d
    m = len(poly)
    nxt = np.concatenate([poly[1:], poly[:1]])
    dn = np.concatenate([d[1:], d[:1]])
    keep = d >= 0
    cross = keep != (dn >= 0)
    denom = np.where(cross, d - dn, 1.0)
    t = np.where(cross, d / denom, 0.0)
    # per edge: its start vertex (if kept), then the crossing point (if any), in that order
    cand = np.empty((m, 2, 2))
    cand[:, 0] = poly
    cand[:, 1] = poly + (nxt - poly) * t[:, None]
    sel = np.empty((m, 2), dtype=bool)
    sel[:, 0] = keep
    sel[:, 1] = cross
    return cand.reshape(-1, 2)[sel.reshape(-1)]


def _compose(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The affine map ``a o b`` of two (2, 3) maps."""
    return np.concatenate([a[:, :2] @ b[:, :2], (a[:, :2] @ b[:, 2] + a[:, 2])[:, None]], axis=1)


def apply_folds(
    outline: np.ndarray, folds: Sequence[tuple[Fold, float]], min_area: float = 0.5
) -> list[Layer]:
    """Fold ``outline`` along ``folds`` (in order, each with its angle) into layers, bottom first."""
    layers = [Layer(outline.copy(), np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]))]
    for fold, theta in folds:
        if theta <= 1e-6:
            continue
        p, n = np.asarray(fold.p, dtype=np.float64), np.asarray(fold.n, dtype=np.float64)
        f = fold.affine(theta)
        flipped = theta > math.pi / 2
        tilt = 0.55 + 0.45 * abs(math.cos(theta))
        static: list[Layer] = []
        moving: list[Layer] = []
        for layer in layers:
            d = (layer.poly - p) @ n
            if d.max() <= 0:
                static.append(layer)
                continue
            if d.min() < 0:
                keep = clip_halfplane(layer.poly, p, n, positive=False)
                if polygon_area(keep) > min_area:
                    static.append(Layer(keep, layer.affine, layer.back, layer.shade, layer.lift))
                part = clip_halfplane(layer.poly, p, n, positive=True)
            else:
                part = layer.poly
            if polygon_area(part) <= min_area:
                continue
            dmax = float(((part - p) @ n).max())
            moved = part @ f[:, :2].T + f[:, 2]
            moving.append(
                Layer(
                    moved,
                    _compose(f, layer.affine),
                    layer.back != flipped,
                    layer.shade * tilt,
                    max(layer.lift, dmax * math.sin(theta)),
                )
            )
        # A flap turned past vertical lies upside down on top: its layer order reverses.
        layers = static + (moving[::-1] if flipped else moving)
    return layers


def map_point(x: Sequence[float], folds: Sequence[tuple[Fold, float]]) -> tuple[np.ndarray, float]:
    """Where cloth point ``x`` (shirt frame, unfolded) is after ``folds``, and its height above the table."""
    pt = np.asarray(x, dtype=np.float64)
    height = 0.0
    for fold, theta in folds:
        if theta <= 1e-6:
            continue
        d = float(fold.distance(pt[None])[0])
        if d > 0:
            f = fold.affine(theta)
            pt = f[:, :2] @ pt + f[:, 2]
            height = height + d * math.sin(theta)
    return pt, height

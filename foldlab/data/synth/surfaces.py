"""The surfaces a demo is drawn with: the shirt's shape and its front and back textures, and the table.

Each is drawn once per demo from the scene's generator, within the ranges of a
:class:`~foldlab.data.synth.looks.Look`; :mod:`.scene` assembles them into a demo's fixed look. Colours
are BGR, as OpenCV writes them.
"""

from __future__ import annotations

import math
from typing import Any

import cv2
import numpy as np

from foldlab.data.synth.cloth import ShirtShape
from foldlab.data.synth.looks import TRAIN, Look

__all__ = ["MARGIN", "PATTERNS", "UNSEEN_PATTERNS", "hsv_bgr", "shirt_shape", "shirt_textures", "table_image"]

MARGIN = 0.08  # floor around the table, as a fraction of the world image
PATTERNS = ("plain", "stripes", "checks")
UNSEEN_PATTERNS = ("dots",)


def hsv_bgr(h: float, s: float, v: float) -> np.ndarray:
    """One HSV colour (OpenCV's ranges: hue 0-180) as a BGR float32 triple."""
    px = np.array([[[h % 180, s, v]]], dtype=np.uint8)
    return cv2.cvtColor(px, cv2.COLOR_HSV2BGR)[0, 0].astype(np.float32)


def shirt_shape(rng: np.random.Generator, world: int, scale: float, look: Look = TRAIN) -> ShirtShape:
    """A shirt's outline: body and sleeves at ``scale`` of the table's width, jittered per demo."""
    wt = world * (1 - 2 * MARGIN)
    bw = 0.155 * wt * scale * rng.uniform(0.92, 1.08)
    bh = 0.20 * wt * scale * rng.uniform(0.92, 1.08)
    return ShirtShape(
        bw=bw,
        bh=bh,
        sleeve_len=0.12 * wt * scale * rng.uniform(*look.sleeve_length),
        sleeve_w=0.36 * bh * rng.uniform(0.9, 1.1),
        sleeve_angle=rng.uniform(0.35, 0.8),
        neck_w=0.32 * bw,
        neck_d=0.0,  # the neckline is printed (see shirt_textures): a cut-out would be covered by every fold
        style=look.outline,
    )


def shirt_textures(
    rng: np.random.Generator, shape: ShirtShape, pattern: str, k: float, look: Look = TRAIN
) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict]:
    """Front and back textures of the shirt and the map shirt frame -> texture pixel."""
    poly = shape.polygon()
    lo = poly.min(axis=0) - 3
    hi = poly.max(axis=0) + 3
    w, h = (int(math.ceil(v)) for v in (hi - lo) * k)
    tex_from_cloth = np.array([[k, 0, -k * lo[0]], [0, k, -k * lo[1]]], dtype=np.float64)
    ys, xs = np.mgrid[0:h, 0:w].astype(np.float32) / k  # cloth units
    hue = rng.uniform(0, 180)
    base = hsv_bgr(hue, rng.uniform(*look.shirt_saturation), rng.uniform(*look.shirt_value))
    second = hsv_bgr(hue + rng.uniform(40, 140), rng.uniform(0, 220), rng.uniform(150, 250))
    img = np.empty((h, w, 3), np.float32)
    img[:] = base
    info: dict[str, Any] = {"pattern": pattern, "color_bgr": [round(float(c)) for c in base]}
    period = rng.uniform(5, 12) * shape.bh / 40
    ang = rng.choice([0.0, math.pi / 2, rng.uniform(0, math.pi)])
    u = xs * math.cos(ang) + ys * math.sin(ang)
    v = -xs * math.sin(ang) + ys * math.cos(ang)
    if pattern == "stripes":
        m = (np.mod(u / period, 1.0) < rng.uniform(0.3, 0.6))[..., None]
        img = np.where(m, second, img)
        info.update(period=round(float(period), 3), angle=round(float(ang), 3))
    elif pattern == "checks":
        m = ((np.floor(u / period) + np.floor(v / period)) % 2 == 0)[..., None]
        img = np.where(m, 0.55 * img + 0.45 * second, img)
        info.update(period=round(float(period), 3), angle=round(float(ang), 3))
    elif pattern == "dots":
        p = period * 1.6
        du, dv = np.mod(u, p) - p / 2, np.mod(v + (np.floor(u / p) % 2) * p / 2, p) - p / 2
        m = ((du**2 + dv**2) < (0.3 * p) ** 2)[..., None]
        img = np.where(m, second, img)
        # satin sheen: broad bright and dark bands that a plain cotton shirt does not have
        img = img * (1.0 + 0.25 * np.sin(u / (3.0 * period)))[..., None]
        info.update(period=round(float(p), 3), angle=round(float(ang), 3))
    elif pattern == "plaid":
        # tartan: broad bands of two colours across each other, and thin bright lines between them
        third = hsv_bgr(hue + rng.uniform(60, 120), rng.uniform(40, 120), rng.uniform(120, 200))
        fu, fv = np.mod(u / period, 1.0)[..., None], np.mod(v / period, 1.0)[..., None]
        img = np.where(fu < 0.3, 0.5 * img + 0.5 * second, img)
        img = np.where(fv < 0.3, 0.5 * img + 0.5 * third, img)
        img = np.where((np.abs(fu - 0.65) < 0.04) | (np.abs(fv - 0.65) < 0.04), second, img)
        info.update(period=round(float(period), 3), angle=round(float(ang), 3))
    # a chest print tells front from back and shows the shirt's orientation
    cx, cy = -lo[0], -lo[1] - 0.45 * shape.bh
    pw, ph = 0.35 * shape.bw, 0.18 * shape.bh
    cv2.rectangle(
        img,
        (int(k * (cx - pw)), int(k * (cy - ph))),
        (int(k * (cx + pw)), int(k * (cy + ph))),
        second.tolist(),
        -1,
    )
    # the neckline: the inside of the back showing through, and a collar band
    neck = (int(round(-lo[0] * k)), int(round((-shape.bh - lo[1]) * k)))
    axes = (int(round(shape.neck_w * k)), int(round(0.14 * shape.bh * k)))
    cv2.ellipse(img, neck, axes, 0, 0, 180, (0.45 * base).tolist(), -1, cv2.LINE_AA)
    cv2.ellipse(img, neck, axes, 0, 0, 180, (0.75 * second).tolist(), max(1, int(k * 1.2)), cv2.LINE_AA)
    grain = rng.normal(0, 6, (h, w, 1)).astype(np.float32)
    front = np.clip(img + grain, 0, 255).astype(np.uint8)
    grey = img.mean(axis=2, keepdims=True)
    back = cv2.GaussianBlur(0.7 * (0.6 * img + 0.4 * grey), (0, 0), 1.2) + grain
    return front, np.clip(back, 0, 255).astype(np.uint8), tex_from_cloth, info


def table_image(
    rng: np.random.Generator, world: int, distractors: bool, look: Look = TRAIN
) -> tuple[np.ndarray, tuple, list, str]:
    """The table on its floor (BGR uint8 image), the floor colour, the distractor objects, the table kind."""
    floor = tuple(float(c) for c in hsv_bgr(rng.uniform(0, 180), rng.uniform(0, 60), rng.uniform(30, 80)))
    img = np.empty((world, world, 3), np.float32)
    img[:] = floor
    m = int(round(MARGIN * world))
    kind = look.tables[int(rng.integers(len(look.tables)))]
    if kind == "wood":
        colour = hsv_bgr(rng.uniform(8, 20), rng.uniform(90, 170), rng.uniform(120, 190))
    elif kind == "laminate":  # grey / white
        colour = hsv_bgr(rng.uniform(0, 180), rng.uniform(0, 25), rng.uniform(150, 225))
    elif kind == "felt":  # a felt mat
        colour = hsv_bgr(rng.uniform(40, 120), rng.uniform(60, 140), rng.uniform(70, 150))
    elif kind == "tiles":  # never drawn in training: saturated magenta-purple tiles
        colour = hsv_bgr(rng.uniform(140, 170), rng.uniform(90, 160), rng.uniform(140, 200))
    else:
        raise ValueError(f"unknown table kind {kind!r}")
    ys, xs = np.mgrid[0 : world - 2 * m, 0 : world - 2 * m].astype(np.float32)
    grain = 1.0 + 0.06 * np.sin(ys / rng.uniform(2, 5) + 2.0 * np.sin(xs / rng.uniform(15, 30))) * (
        kind == "wood"
    )
    if kind == "tiles":  # dark grout lines every ~9% of the table, each tile a little lighter or darker
        tile = max(4.0, 0.09 * (world - 2 * m))
        ti, tj = np.floor(ys / tile).astype(int), np.floor(xs / tile).astype(int)
        grain = grain * (1.0 + 0.06 * np.sin(3.1 * ti + 1.7 * tj))
        grout = (np.mod(ys, tile) < max(1.0, 0.08 * tile)) | (np.mod(xs, tile) < max(1.0, 0.08 * tile))
        grain = np.where(grout, 0.55, grain)
    img[m : world - m, m : world - m] = colour * grain[..., None]
    cv2.rectangle(img, (m, m), (world - m - 1, world - m - 1), (0.7 * colour).tolist(), max(1, world // 100))
    objects: list[dict] = []
    if distractors:
        # objects at the table's far and left edges, clear of where the shirt is folded and put down
        slots = [
            (0.18, 0.16),
            (0.42, 0.14),
            (0.66, 0.15),
            (0.86, 0.18),
            (0.15, 0.40),
            (0.14, 0.66),
            (0.88, 0.84),
        ]
        for idx in rng.permutation(len(slots))[: int(rng.integers(3, 6))]:
            sx, sy = slots[idx]
            c = (sx * world + rng.normal(0, 0.015 * world), sy * world + rng.normal(0, 0.015 * world))
            col = hsv_bgr(rng.uniform(0, 180), rng.uniform(80, 255), rng.uniform(60, 255)).tolist()
            obj = ("cup", "book", "phone", "pen")[int(rng.integers(4))]
            r = world * rng.uniform(0.035, 0.055)
            ang = rng.uniform(0, 180)
            if obj == "cup":
                cv2.circle(img, (int(c[0]), int(c[1])), int(r), col, -1, cv2.LINE_AA)
                cv2.circle(
                    img, (int(c[0]), int(c[1])), int(0.7 * r), (0.5 * np.array(col)).tolist(), -1, cv2.LINE_AA
                )
            else:
                wh = {"book": (2.6 * r, 1.9 * r), "phone": (1.0 * r, 1.9 * r), "pen": (2.8 * r, 0.25 * r)}[
                    obj
                ]
                box = cv2.boxPoints((c, wh, ang))
                cv2.fillPoly(img, [np.round(box).astype(np.int32)], col, cv2.LINE_AA)
            objects.append({"kind": obj, "x": round(float(c[0]), 2), "y": round(float(c[1]), 2)})
    return np.clip(img, 0, 255).astype(np.uint8), floor, objects, kind

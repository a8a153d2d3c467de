"""Drawing a demo: a top-down world image of the table, warped into three perspective cameras.

The world image (``world`` x ``world`` pixels, table inside an 8% floor margin) is drawn once per frame:
table (with distractor objects), the cloth's layers (each a texture warped by its affine map, shaded while
tilted, with a shadow that grows with its height), then the arms and hands (sleeve, forearm, hand blob,
larger and with a farther shadow when lifted). Each camera maps the table's corners to a jittered
trapezoid (a homography, as for a plane seen in perspective), then applies its own gain, white balance,
vignetting, a per-frame flicker and pixel noise. Colours are BGR, as OpenCV writes them. The ranges all
of these are drawn from are a :class:`~foldlab.data.synth.looks.Look` (training, or the shifted one).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np

from foldlab.data.synth.cloth import Layer, ShirtShape, apply_folds
from foldlab.data.synth.looks import TRAIN, UNSEEN_LOCATION, Look
from foldlab.data.synth.scenarios import FrameState

__all__ = ["CAMERAS", "CAMERA_SETS", "MARGIN", "Scene", "make_scene", "render_cameras", "render_world"]

CAMERAS: tuple[str, ...] = ("cam0", "cam1", "cam2")
MARGIN = 0.08  # floor around the table, as a fraction of the world image
PATTERNS = ("plain", "stripes", "checks")
UNSEEN_PATTERNS = ("dots",)

# Where each camera sees the table's corners (TL, TR, BR, BL), as fractions of the frame: cam0 from the
# front (the near edge looks longer), cam1 from the left, cam2 from behind the right corner.
_CAMERA_CORNERS = (
    ((0.20, 0.10), (0.80, 0.10), (0.98, 0.94), (0.02, 0.94)),
    ((0.04, 0.04), (0.80, 0.20), (0.80, 0.80), (0.04, 0.96)),
    ((0.14, 0.18), (0.84, 0.03), (0.97, 0.84), (0.20, 0.97)),
)
# The shifted look's cameras: from the right side; top-down, zoomed in past the table's edges and rolled
# 90 degrees; from behind the table (rotated 180 degrees) with a stronger perspective than any above.
_SHIFTED_CORNERS = (
    ((0.20, 0.20), (0.96, 0.04), (0.96, 0.96), (0.20, 0.80)),
    ((1.12, -0.12), (1.12, 1.12), (-0.12, 1.12), (-0.12, -0.12)),
    ((0.99, 0.97), (0.01, 0.97), (0.30, 0.22), (0.70, 0.22)),
)
CAMERA_SETS = {"train": _CAMERA_CORNERS, "shifted": _SHIFTED_CORNERS}
_SUBPIX = 4  # fillPoly fixed-point bits


def _hsv(h: float, s: float, v: float) -> np.ndarray:
    px = np.array([[[h % 180, s, v]]], dtype=np.uint8)
    return cv2.cvtColor(px, cv2.COLOR_HSV2BGR)[0, 0].astype(np.float32)


@dataclass
class Scene:
    """Everything about a demo's look that stays fixed over its frames."""

    world: int
    size: int
    shape: ShirtShape
    tex_front: np.ndarray
    tex_back: np.ndarray
    tex_from_cloth: np.ndarray  # (2, 3): shirt-frame point -> texture pixel
    table: np.ndarray  # (world, world, 3) uint8, distractors included
    skin: list[tuple[float, float, float]]
    sleeve: list[tuple[float, float, float]]
    homographies: list[np.ndarray]
    gains: list[np.ndarray]  # per camera (size, size, 3) float32: vignette * gain * white balance
    bias: list[float]
    floor: tuple[float, float, float]
    noise_sigma: float
    flicker: float
    specular: np.ndarray | None = None  # (world, world) float32 added where the cloth is, for shiny shirts
    cloth: bool = True  # False: nothing on the table (empty_table)
    soft: bool = False  # soft shading and a dark outline on every cloth layer (the shifted look)
    info: dict[str, Any] = field(default_factory=dict)
    _layers: tuple[tuple, list[Layer]] | None = field(default=None, repr=False)
    _noise: np.ndarray | None = field(default=None, repr=False)

    def layers(self, folds: tuple) -> list[Layer]:
        """The cloth's layers for ``folds``; pauses and hand moves repeat a state, so the last is kept."""
        key = tuple((f.name, th) for f, th in folds)
        if self._layers is None or self._layers[0] != key:
            self._layers = (key, apply_folds(self.shape.polygon(), folds))
        return self._layers[1]

    @property
    def cloth_to_tex_inv(self) -> np.ndarray:
        return cv2.invertAffineTransform(self.tex_from_cloth)


def _shirt_shape(rng: np.random.Generator, world: int, scale: float, look: Look = TRAIN) -> ShirtShape:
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
        neck_d=0.0,  # the neckline is printed (see _texture): a cut-out would be covered by every fold
        style=look.outline,
    )


def _texture(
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
    base = _hsv(hue, rng.uniform(*look.shirt_saturation), rng.uniform(*look.shirt_value))
    second = _hsv(hue + rng.uniform(40, 140), rng.uniform(0, 220), rng.uniform(150, 250))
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
        third = _hsv(hue + rng.uniform(60, 120), rng.uniform(40, 120), rng.uniform(120, 200))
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


def _table(
    rng: np.random.Generator, world: int, distractors: bool, look: Look = TRAIN
) -> tuple[np.ndarray, tuple, list, str]:
    floor = tuple(float(c) for c in _hsv(rng.uniform(0, 180), rng.uniform(0, 60), rng.uniform(30, 80)))
    img = np.empty((world, world, 3), np.float32)
    img[:] = floor
    m = int(round(MARGIN * world))
    kind = look.tables[int(rng.integers(len(look.tables)))]
    if kind == "wood":
        colour = _hsv(rng.uniform(8, 20), rng.uniform(90, 170), rng.uniform(120, 190))
    elif kind == "laminate":  # grey / white
        colour = _hsv(rng.uniform(0, 180), rng.uniform(0, 25), rng.uniform(150, 225))
    elif kind == "felt":  # a felt mat
        colour = _hsv(rng.uniform(40, 120), rng.uniform(60, 140), rng.uniform(70, 150))
    elif kind == "tiles":  # never drawn in training: saturated magenta-purple tiles
        colour = _hsv(rng.uniform(140, 170), rng.uniform(90, 160), rng.uniform(140, 200))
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
            col = _hsv(rng.uniform(0, 180), rng.uniform(80, 255), rng.uniform(60, 255)).tolist()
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


def make_scene(rng: np.random.Generator, scenario: str, world: int, size: int, look: Look = TRAIN) -> Scene:
    """Draw a demo's fixed look (shirt, table, people, cameras, lighting) from ``rng`` within ``look``.

    The ``unseen_location`` case takes the table and lighting of the shifted look (``UNSEEN_LOCATION``).
    """
    if scenario == "unseen_location" and look == TRAIN:
        look = UNSEEN_LOCATION
    scale = 0.45 if scenario == "tiny_shirt" else rng.uniform(*look.shirt_scale)
    shape = _shirt_shape(rng, world, scale, look)
    shiny = scenario == "other_shirt"
    pattern = UNSEEN_PATTERNS[0] if shiny else look.patterns[int(rng.integers(len(look.patterns)))]
    k = 1.5
    front, back, t, tex_info = _texture(rng, shape, pattern, k, look)
    table, floor, objects, table_kind = _table(rng, world, scenario == "distractors", look)
    people = 2 if scenario == "two_people" else 1
    skin, sleeve = [], []
    for _ in range(people):
        tone = _hsv(rng.uniform(5, 18), rng.uniform(70, 150), rng.uniform(90, 235))
        arm = _hsv(rng.uniform(0, 180), rng.uniform(30, 220), rng.uniform(40, 220))
        for _ in range(2):
            skin.append(tuple(float(c) for c in tone))
            sleeve.append(tuple(float(c) for c in arm))
    m = MARGIN * world
    src = np.float32([[m, m], [world - m, m], [world - m, world - m], [m, world - m]])
    homs, gains, bias = [], [], []
    light = rng.uniform(*look.light)
    yy, xx = np.mgrid[0:size, 0:size].astype(np.float32)
    r2 = ((xx - size / 2) ** 2 + (yy - size / 2) ** 2) / (size / 2) ** 2
    lighting: dict[str, Any] = {"level": round(float(light), 4)}
    if look.cast[1] > 0:  # one colour cast and one lamp for the whole scene, as a room's light would be
        cast = np.ones(3)
        cast[int(rng.integers(3))] -= rng.uniform(*look.cast)  # a coloured light: one channel dimmed
        lighting["cast_bgr"] = [round(float(c), 4) for c in cast]
    if look.side_light[1] > 0:
        lamp_dir, lamp = rng.uniform(0, 2 * math.pi), rng.uniform(*look.side_light)
        lighting.update(lamp_angle=round(float(lamp_dir), 4), lamp_strength=round(float(lamp), 4))
    for corners in CAMERA_SETS[look.cameras]:
        dst = (np.float32(corners) + rng.normal(0, 0.015, (4, 2)).astype(np.float32)) * size
        homs.append(cv2.getPerspectiveTransform(src, dst))
        wb = light * rng.uniform(0.92, 1.08) * rng.uniform(0.95, 1.05, 3)
        if "cast_bgr" in lighting:
            wb = wb * np.asarray(lighting["cast_bgr"])
        vign = 1.0 - rng.uniform(*look.vignette) * r2
        if "lamp_strength" in lighting:
            ramp = ((xx / size - 0.5) * math.cos(lamp_dir) + (yy / size - 0.5) * math.sin(lamp_dir)) * 2
            vign = vign * (1.0 + lamp * ramp)
        gains.append((vign[..., None] * wb[None, None, :]).astype(np.float32))
        bias.append(float(rng.uniform(-8, 8)))
    specular = None
    if shiny:
        c = rng.uniform(0.35, 0.65, 2) * world
        sigma = rng.uniform(0.08, 0.14) * world
        ys, xs = np.mgrid[0:world, 0:world].astype(np.float32)
        specular = (
            rng.uniform(90, 140) * np.exp(-((xs - c[0]) ** 2 + (ys - c[1]) ** 2) / (2 * sigma**2))
        ).astype(np.float32)
    cloth = scenario != "empty_table"
    info = {
        "shirt": {
            **tex_info,
            "scale": round(float(scale), 4),
            "shiny": shiny,
            "body_half_width": round(shape.bw, 3),
            "body_half_height": round(shape.bh, 3),
            "sleeve_length": round(shape.sleeve_len, 3),
            "outline": shape.style,
            "soft": look.soft,
        }
        if cloth
        else None,
        "distractors": objects,
        "people": people,
        "look": look.name,
        "table": table_kind,
        "lighting": lighting,
        "camera_set": look.cameras,
    }
    return Scene(
        world=world,
        size=size,
        shape=shape,
        tex_front=front,
        tex_back=back,
        tex_from_cloth=t,
        table=table,
        skin=skin,
        sleeve=sleeve,
        homographies=homs,
        gains=gains,
        bias=bias,
        floor=floor,
        noise_sigma=float(rng.uniform(*look.noise)),
        flicker=float(rng.uniform(0.01, 0.03)),
        specular=specular,
        cloth=cloth,
        soft=look.soft,
        info=info,
    )


def _pose_matrix(pose: tuple[float, float, float, float]) -> np.ndarray:
    a, tx, ty, s = pose
    c, si = math.cos(a) * s, math.sin(a) * s
    return np.array([[c, -si, tx], [si, c, ty]], dtype=np.float64)


def _compose(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.concatenate([a[:, :2] @ b[:, :2], (a[:, :2] @ b[:, 2] + a[:, 2])[:, None]], axis=1)


def _fixed(pts: np.ndarray) -> np.ndarray:
    return np.round(pts * (1 << _SUBPIX)).astype(np.int32)


def _shadow(img: np.ndarray, pts: np.ndarray, offset: float, strength: float) -> None:
    w = img.shape[0]
    sp = pts + offset * np.array([0.55, 0.85])
    x0, y0 = np.maximum(np.floor(sp.min(axis=0)).astype(int), 0)
    x1, y1 = np.minimum(np.ceil(sp.max(axis=0)).astype(int) + 1, w)
    if x1 <= x0 or y1 <= y0:
        return
    mask = np.zeros((y1 - y0, x1 - x0), np.uint8)
    cv2.fillPoly(mask, [_fixed(sp - (x0, y0))], 255, cv2.LINE_8, _SUBPIX)
    roi = img[y0:y1, x0:x1]
    roi[mask > 0] = (roi[mask > 0] * strength).astype(np.uint8)


def _draw_layer(img: np.ndarray, scene: Scene, layer: Layer, pose_m: np.ndarray, tex_inv: np.ndarray) -> None:
    w = img.shape[0]
    pts = layer.poly @ pose_m[:, :2].T + pose_m[:, 2]
    if layer.lift > 0.5:
        _shadow(img, pts, 1.0 + 0.35 * layer.lift, 0.72)
    x0, y0 = np.maximum(np.floor(pts.min(axis=0)).astype(int), 0)
    x1, y1 = np.minimum(np.ceil(pts.max(axis=0)).astype(int) + 1, w)
    if x1 <= x0 or y1 <= y0:
        return
    m = _compose(pose_m, _compose(layer.affine, tex_inv))
    m[:, 2] -= (x0, y0)
    tex = scene.tex_back if layer.back else scene.tex_front
    warped = cv2.warpAffine(
        tex, m, (int(x1 - x0), int(y1 - y0)), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT
    )
    if layer.shade < 0.999:
        warped = cv2.convertScaleAbs(warped, alpha=layer.shade)
    mask = np.zeros(warped.shape[:2], np.uint8)
    cv2.fillPoly(mask, [_fixed(pts - (x0, y0))], 255, cv2.LINE_8, _SUBPIX)
    if scene.soft:  # soft shading: the cloth darkens smoothly towards each layer's edges
        sigma = max(1.0, 0.012 * w)
        blur = cv2.GaussianBlur(mask, (0, 0), sigma, borderType=cv2.BORDER_CONSTANT)
        fall = blur.astype(np.float32) * (0.4 / 255.0) + 0.6
        warped = (warped * fall[..., None]).astype(np.uint8)
    roi = img[y0:y1, x0:x1]
    np.copyto(roi, warped, where=(mask > 0)[..., None])
    if scene.soft:  # and a dark outline, as a drawn (not photographed) shirt has
        inside = warped[mask > 0].reshape(-1, 3)
        edge = tuple(0.35 * float(c) for c in inside.mean(axis=0)) if len(inside) else (0.0, 0.0, 0.0)
        cv2.polylines(img, [_fixed(pts)], True, edge, max(1, w // 150), cv2.LINE_AA, _SUBPIX)


def cloth_world_polygons(scene: Scene, state: FrameState) -> list[np.ndarray]:
    """The cloth's layer outlines in world pixels, bottom layer first."""
    pose_m = _pose_matrix(state.pose)
    layers = scene.layers(state.folds)
    return [la.poly @ pose_m[:, :2].T + pose_m[:, 2] for la in layers]


def render_world(
    scene: Scene, state: FrameState, shoulders: np.ndarray, with_mask: bool = False
) -> tuple[np.ndarray, np.ndarray | None]:
    """The top-down world image (BGR uint8) of one frame, and optionally the cloth's footprint mask."""
    img = scene.table.copy()
    w = scene.world
    if not scene.cloth:  # an empty table: only the hands
        _draw_hands(img, scene, state, shoulders)
        return img, (np.zeros((w, w), np.uint8) if with_mask else None)
    pose_m = _pose_matrix(state.pose)
    layers = scene.layers(state.folds)
    polys = [la.poly @ pose_m[:, :2].T + pose_m[:, 2] for la in layers]
    # contact shadow of the whole cloth, then each layer (tilted flaps cast a farther shadow)
    lift = 1.0 + 0.4 * w * max(0.0, state.pose[3] - 1.0)
    shadow = np.zeros((w, w), np.uint8)
    for p in polys:  # one call per polygon: fillPoly's even-odd rule would cut overlaps out
        cv2.fillPoly(shadow, [_fixed(p + lift * np.array([0.55, 0.85]))], 255, cv2.LINE_8, _SUBPIX)
    img[shadow > 0] = (img[shadow > 0] * 0.78).astype(np.uint8)
    tex_inv = scene.cloth_to_tex_inv
    for layer in layers:
        _draw_layer(img, scene, layer, pose_m, tex_inv)
    mask = None
    if with_mask or scene.specular is not None:
        mask = np.zeros((w, w), np.uint8)
        for p in polys:
            cv2.fillPoly(mask, [_fixed(p)], 255, cv2.LINE_8, _SUBPIX)
    if scene.specular is not None:
        sel = mask > 0
        img[sel] = np.clip(img[sel].astype(np.float32) + scene.specular[sel][:, None], 0, 255).astype(
            np.uint8
        )
    _draw_hands(img, scene, state, shoulders)
    return img, (mask if with_mask else None)


def _draw_hands(img: np.ndarray, scene: Scene, state: FrameState, shoulders: np.ndarray) -> None:
    w = scene.world
    base_r = 0.03 * w
    # hand shadows fall farther away the higher the hand is
    shadow = np.zeros((w, w), np.uint8)
    for x, y, h in state.hands:
        r = base_r * (1.0 + 2.0 * max(0.0, h) / w)
        off = (1.5 + 0.5 * h) * np.array([0.55, 0.85])
        cv2.ellipse(shadow, (int(x + off[0]), int(y + off[1])), (int(r), int(0.8 * r)), 0, 0, 360, 255, -1)
    img[shadow > 0] = (img[shadow > 0] * 0.6).astype(np.uint8)
    for i, (x, y, h) in enumerate(state.hands):
        grow = 1.0 + 2.0 * max(0.0, h) / w
        r = base_r * grow
        sx, sy = shoulders[i]
        elbow = (sx + 0.55 * (x - sx), sy + 0.55 * (y - sy))
        thick = max(2, int(0.85 * r))
        cv2.line(
            img, (int(sx), int(sy)), (int(elbow[0]), int(elbow[1])), scene.sleeve[i], thick + 1, cv2.LINE_AA
        )
        cv2.line(img, (int(elbow[0]), int(elbow[1])), (int(x), int(y)), scene.skin[i], thick, cv2.LINE_AA)
        ang = math.degrees(math.atan2(y - sy, x - sx))
        axes = (int(1.15 * r), int(0.85 * r)) if not state.grasp[i] else (int(0.95 * r), int(0.8 * r))
        dark = tuple(0.7 * c for c in scene.skin[i])
        cv2.ellipse(img, (int(x), int(y)), (axes[0] + 1, axes[1] + 1), ang, 0, 360, dark, -1, cv2.LINE_AA)
        cv2.ellipse(img, (int(x), int(y)), axes, ang, 0, 360, scene.skin[i], -1, cv2.LINE_AA)


def render_cameras(scene: Scene, world_img: np.ndarray, rng: np.random.Generator) -> list[np.ndarray]:
    """The three camera frames (BGR uint8, ``size`` x ``size``) of one world image, with lighting noise."""
    s = scene.size
    if scene._noise is None:
        # a bank of sensor noise, cropped at a random place per frame: as random-looking as fresh noise
        # and many times cheaper to draw
        scene._noise = scene.noise_sigma * rng.standard_normal((2 * s, 2 * s, 3), dtype=np.float32)
    out = []
    for hom, gain, bias in zip(scene.homographies, scene.gains, scene.bias, strict=True):
        img = cv2.warpPerspective(
            world_img,
            hom,
            (s, s),
            flags=cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_CONSTANT,
            borderValue=scene.floor,
        )
        flicker = 1.0 + scene.flicker * float(rng.standard_normal())
        f = cv2.multiply(img, gain, dtype=cv2.CV_32F, scale=flicker)
        y, x = rng.integers(0, s, 2)
        f += scene._noise[y : y + s, x : x + s]
        f += bias
        np.clip(f, 0, 255, out=f)
        out.append(f.astype(np.uint8))
    return out

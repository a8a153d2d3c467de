"""A demo's fixed look: its shirt, table, people, cameras and lighting, drawn once from the scene's generator.

Each camera maps the table's corners to a jittered trapezoid (a homography, as for a plane seen in
perspective), with its own gain, white balance and vignetting; the ranges all of these are drawn from are
a :class:`~foldlab.data.synth.looks.Look` (training, or the shifted one). :mod:`.render` draws the frames.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np

from foldlab.data.synth.cloth import Layer, ShirtShape, apply_folds
from foldlab.data.synth.looks import TRAIN, Look, with_unseen_location
from foldlab.data.synth.surfaces import (
    MARGIN,
    UNSEEN_PATTERNS,
    hsv_bgr,
    shirt_shape,
    shirt_textures,
    table_image,
)

__all__ = ["CAMERAS", "CAMERA_SETS", "Lens", "Scene", "make_scene"]

CAMERAS: tuple[str, ...] = ("cam0", "cam1", "cam2")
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
# The camera look's: low from the front (the far edge a narrow band, the near corners cut off); low from the
# front-left corner (the table a diamond, its far half foreshortened); low from the right side (its near edge
# at the bottom, the image's right towards the table's back edge).
_LOW_CORNERS = (
    ((0.22, 0.16), (0.78, 0.16), (1.15, 0.96), (-0.15, 0.96)),
    ((-0.06, 0.56), (0.50, 0.16), (1.06, 0.56), (0.50, 1.08)),
    ((0.78, 0.14), (1.12, 0.98), (-0.12, 0.98), (0.22, 0.14)),
)
CAMERA_SETS = {"train": _CAMERA_CORNERS, "shifted": _SHIFTED_CORNERS, "low": _LOW_CORNERS}


@dataclass
class Lens:
    """What each camera does to a frame beyond its gains and noise (the camera look), and its running state.

    Per camera: a defocus blur sigma (px), the share of the previous exposure a frame keeps (motion blur), the
    shake's scale (px; its roll in radians is 0.5 deg per 1% of the frame), the auto exposure's wander and a
    JPEG quality (0: none). The state is what carries from frame to frame: the previous exposure, the mount's
    offset and roll, the exposure's drift.
    """

    defocus: list[float]
    keep: list[float]
    shake: list[float]
    drift: list[float]
    jpeg: list[int]
    previous: list[np.ndarray | None] = field(init=False)
    offset: list[np.ndarray] = field(init=False)
    exposure: list[float] = field(init=False)

    def __post_init__(self) -> None:
        n = len(self.defocus)
        self.previous = [None] * n
        self.offset = [np.zeros(3) for _ in range(n)]  # dx, dy (px), roll (rad)
        self.exposure = [0.0] * n

    def info(self) -> dict[str, Any]:
        return {
            "defocus_px": [round(v, 4) for v in self.defocus],
            "motion_blur": [round(v, 4) for v in self.keep],
            "shake_px": [round(v, 4) for v in self.shake],
            "exposure_drift": [round(v, 4) for v in self.drift],
            "jpeg_quality": list(self.jpeg),
        }


def _lens(rng: np.random.Generator, size: int, look: Look, cameras: int) -> Lens:
    """Each camera's lens effects, drawn within ``look``'s ranges."""

    def draw(r: tuple[float, float], scale: float = 1.0) -> list[float]:
        return [float(rng.uniform(*r)) * scale for _ in range(cameras)]

    lo, hi = look.jpeg
    jpeg = [int(rng.integers(lo, hi + 1)) if hi > 0 else 0 for _ in range(cameras)]
    return Lens(
        defocus=draw(look.defocus, size),
        keep=draw(look.motion_blur),
        shake=draw(look.shake, size),
        drift=draw(look.exposure_drift),
        jpeg=jpeg,
    )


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
    lens: Lens | None = None  # blur, shake, exposure drift and compression (the camera look); None: none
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


def _arm_colours(rng: np.random.Generator, people: int) -> tuple[list, list]:
    """Per hand: its skin colour and its sleeve's, the same for both hands of one person."""
    skin, sleeve = [], []
    for _ in range(people):
        tone = hsv_bgr(rng.uniform(5, 18), rng.uniform(70, 150), rng.uniform(90, 235))
        arm = hsv_bgr(rng.uniform(0, 180), rng.uniform(30, 220), rng.uniform(40, 220))
        for _ in range(2):
            skin.append(tuple(float(c) for c in tone))
            sleeve.append(tuple(float(c) for c in arm))
    return skin, sleeve


def _cameras(
    rng: np.random.Generator, world: int, size: int, look: Look
) -> tuple[list[np.ndarray], list[np.ndarray], list[float], dict[str, Any]]:
    """Every camera's homography, gain image and bias, and the scene's lighting (for meta.json)."""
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
    return homs, gains, bias, lighting


def _specular(rng: np.random.Generator, world: int) -> np.ndarray:
    """A shiny shirt's highlight: a broad bright spot, added where the cloth is."""
    c = rng.uniform(0.35, 0.65, 2) * world
    sigma = rng.uniform(0.08, 0.14) * world
    ys, xs = np.mgrid[0:world, 0:world].astype(np.float32)
    return (rng.uniform(90, 140) * np.exp(-((xs - c[0]) ** 2 + (ys - c[1]) ** 2) / (2 * sigma**2))).astype(
        np.float32
    )


def make_scene(rng: np.random.Generator, scenario: str, world: int, size: int, look: Look = TRAIN) -> Scene:
    """Draw a demo's fixed look (shirt, table, people, cameras, lighting) from ``rng`` within ``look``.

    The ``unseen_location`` case takes the table and lighting of the shifted look (``with_unseen_location``).
    """
    if scenario == "unseen_location":
        look = with_unseen_location(look)
    scale = 0.45 if scenario == "tiny_shirt" else rng.uniform(*look.shirt_scale)
    shape = shirt_shape(rng, world, scale, look)
    shiny = scenario == "other_shirt"
    pattern = UNSEEN_PATTERNS[0] if shiny else look.patterns[int(rng.integers(len(look.patterns)))]
    k = 1.5
    front, back, t, tex_info = shirt_textures(rng, shape, pattern, k, look)
    table, floor, objects, table_kind = table_image(rng, world, scenario == "distractors", look)
    people = 2 if scenario == "two_people" else 1
    skin, sleeve = _arm_colours(rng, people)
    homs, gains, bias, lighting = _cameras(rng, world, size, look)
    specular = _specular(rng, world) if shiny else None
    cloth = scenario != "empty_table"
    # drawn only for a look with lens effects, so every other look draws what it drew before
    lens = _lens(rng, size, look, len(homs)) if look.lens else None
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
    if lens is not None:
        info["lens"] = lens.info()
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
        lens=lens,
        cloth=cloth,
        soft=look.soft,
        info=info,
    )

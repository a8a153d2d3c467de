"""Drawing a demo's frames: a top-down world image of the table, warped into three perspective cameras.

The world image (``world`` x ``world`` pixels, table inside an 8% floor margin) is drawn once per frame:
table (with distractor objects), the cloth's layers (each a texture warped by its affine map, shaded while
tilted, with a shadow that grows with its height), then the arms and hands (sleeve, forearm, hand blob,
larger and with a farther shadow when lifted). Each camera warps it by its homography, then applies its own
gain, white balance, vignetting, a per-frame flicker and pixel noise (and, in the camera look, shake, blur,
exposure drift and JPEG compression). Colours are BGR, as OpenCV writes them. What stays fixed over a demo's
frames (the :class:`Scene`) is drawn by :mod:`.scene`.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from foldlab.data.synth.cloth import Layer
from foldlab.data.synth.motion import FrameState
from foldlab.data.synth.scene import CAMERA_SETS, CAMERAS, Lens, Scene, make_scene
from foldlab.data.synth.surfaces import MARGIN

__all__ = ["CAMERAS", "CAMERA_SETS", "MARGIN", "Scene", "make_scene", "render_cameras", "render_world"]

_SUBPIX = 4  # fillPoly fixed-point bits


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
    """The three camera frames (BGR uint8, ``size`` x ``size``) of one world image, with lighting noise.

    With a :class:`~foldlab.data.synth.scene.Lens` (the camera look) each camera also shakes, blurs (defocus,
    then the previous exposure blended in), drifts in exposure and JPEG-compresses its frame; ``rng`` draws
    the shake and the drift only then, so the other looks' frames are what they were.
    """
    s = scene.size
    if scene._noise is None:
        # a bank of sensor noise, cropped at a random place per frame: as random-looking as fresh noise
        # and many times cheaper to draw
        scene._noise = scene.noise_sigma * rng.standard_normal((2 * s, 2 * s, 3), dtype=np.float32)
    lens = scene.lens
    out = []
    for k, (hom, gain, bias) in enumerate(zip(scene.homographies, scene.gains, scene.bias, strict=True)):
        if lens is not None:
            hom = _shaken(lens, k, s, rng) @ hom
        img = cv2.warpPerspective(
            world_img,
            hom,
            (s, s),
            flags=cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_CONSTANT,
            borderValue=scene.floor,
        )
        flicker = 1.0 + scene.flicker * float(rng.standard_normal())
        if lens is not None:
            img = _exposed(lens, k, img)
            flicker *= 1.0 + _drift(lens, k, rng)
        f = cv2.multiply(img, gain, dtype=cv2.CV_32F, scale=flicker)
        y, x = rng.integers(0, s, 2)
        f += scene._noise[y : y + s, x : x + s]
        f += bias
        np.clip(f, 0, 255, out=f)
        frame = f.astype(np.uint8)
        if lens is not None and lens.jpeg[k] > 0:
            ok, buf = cv2.imencode(".jpg", frame, [cv2.IMWRITE_JPEG_QUALITY, lens.jpeg[k]])
            frame = cv2.imdecode(buf, cv2.IMREAD_COLOR) if ok else frame
        out.append(frame)
    return out


def _shaken(lens: Lens, k: int, size: int, rng: np.random.Generator) -> np.ndarray:
    """Camera ``k``'s mount this frame: its offset and roll wander (AR(1), 0.8 of the last frame's kept)."""
    scale = lens.shake[k]
    step = rng.standard_normal(3) * np.array([scale, scale, scale * 0.5 * math.pi / 180 / (0.01 * size)])
    off = lens.offset[k] = 0.8 * lens.offset[k] + 0.6 * step
    c = size / 2
    rot = cv2.getRotationMatrix2D((c, c), math.degrees(off[2]), 1.0)
    rot[:, 2] += off[:2]
    return np.vstack([rot, [0.0, 0.0, 1.0]])


def _exposed(lens: Lens, k: int, img: np.ndarray) -> np.ndarray:
    """Defocus, then a long exposure: the frame keeps ``keep`` of the previous one (moving things smear)."""
    if lens.defocus[k] > 0:
        img = cv2.GaussianBlur(img, (0, 0), lens.defocus[k])
    prev = lens.previous[k]
    if prev is not None and lens.keep[k] > 0:
        img = cv2.addWeighted(prev, lens.keep[k], img, 1.0 - lens.keep[k], 0.0)
    lens.previous[k] = img
    return img


def _drift(lens: Lens, k: int, rng: np.random.Generator) -> float:
    """Camera ``k``'s auto exposure this frame: a slow wander (AR(1), 0.95 kept) of ``drift``'s size."""
    e = lens.exposure[k] = 0.95 * lens.exposure[k] + math.sqrt(1 - 0.95**2) * lens.drift[k] * float(
        rng.standard_normal()
    )
    return e

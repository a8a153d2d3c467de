"""Image augmentation for time-contrastive training (torchvision.transforms.v2).

A colour jitter (brightness, contrast, saturation, hue) and a small random resized crop, optionally a small
rotation/translation. Parameters are drawn **once per (demo, camera)** of
a batch and applied to all of that sequence's time steps: within one camera of one demo the frames then
differ only by what happened in the scene, which is what the time-contrastive loss must learn, while across
demos and cameras the network sees varied colours and framings.

Optional **random erasing** (Zhong et al. 2020; off by default, ``erase > 0``) is the exception: it is drawn
**per image**, a rectangle of random size, place and colour in a random share of the images, so that no single
region (such as the arms, which move with time in every demo) can carry the whole time signal on its own.

Optional **camera changes** (off by default), for recordings made with other cameras than the training ones:
``rot90`` turns a sequence by a random multiple of 90 degrees and mirrors it half of the time (a camera can
be mounted any way round over a table; ``rot90: demo`` turns all cameras of a demo alike, so that the
cross-view positives of a triplet keep one orientation and only demos differ), ``gain`` multiplies each
colour channel by its own factor (white balance, coloured light), ``grayscale`` drops colour from a share of
the sequences, and ``noise`` adds sensor noise of a random strength (drawn per sequence, fresh in every
frame, as a sensor's is), and ``perspective`` warps a sequence as a camera placed elsewhere would see the
table (a random homography moving each corner by up to that fraction of half the side; the uncovered border
takes the sequence's mean colour, as more table would, rather than black), and ``zoom`` scales a sequence
about its centre by a factor drawn in ``[lo, hi]``, as a camera mounted higher (< 1, the border filled the
same way) or lower (> 1) would see it: the cloth, its folds and the arms at another size in pixels.

Optional **lens effects** (off by default), what a real camera does to a frame that a renderer does not:
``blur`` (defocus: a Gaussian of a sigma drawn per sequence), ``ghost`` (motion blur: the previous frame of
the video blended in, a share drawn per sequence; the dataset gathers those frames only when it is on),
``shake`` (a mount that vibrates: each frame moved by its own sub-pixel offset), ``flicker`` (auto exposure:
each frame its own brightness factor) and ``jpeg`` (compression at a quality drawn per sequence). Each camera
of a demo draws them apart from the others, so the cross-view positives of a triplet differ by exactly these
effects and the embedding is taught to ignore them. Nothing in the loss asks that of an unaugmented run, yet
each camera of a real recording has its own blur and compression, and an embedding that encodes them aligns
demos by their camera rather than their task (README "Training", twentieth round).

A **camera curriculum** (``camera_ramp``, ``camera_share``) gives the camera changes to only a share of the
sequences, rising linearly over training: the network first learns time on the cameras as they are, then the
invariance to other cameras, rather than both at once from step 0 (which learns the training look 2x slower,
README "Training"). The training batch's index (``BatchSpec.step``) sets the share, so a resumed run continues
the same curriculum.
"""

from __future__ import annotations

import math
from typing import Any

import cv2
import numpy as np
import torch
from torchvision import tv_tensors
from torchvision.transforms import v2

from foldlab.errors import FoldlabError

__all__ = ["Augment", "HueRotate"]

# RGB <-> YIQ: a hue shift is a rotation of the (I, Q) chroma plane, a 3x3 matrix on the channels.
_RGB2YIQ = torch.tensor(
    [[0.299, 0.587, 0.114], [0.596, -0.274, -0.322], [0.211, -0.523, 0.312]], dtype=torch.float64
)
_YIQ2RGB = torch.linalg.inv(_RGB2YIQ)


class HueRotate(v2.Transform):
    """Hue jitter as a rotation of the YIQ chroma plane by an angle in ``[-hue, hue] * 2 pi``.

    The same range as ``ColorJitter(hue=hue)`` at about a tenth of its cost (no RGB -> HSV round trip, which
    dominated the batch time); luma is kept exactly. Float images in [0, 1] of shape (..., 3, H, W).
    """

    def __init__(self, hue: float) -> None:
        super().__init__()
        if not 0.0 <= hue <= 0.5:
            raise FoldlabError(f"HueRotate: hue={hue!r} must be in [0, 0.5]")
        self.hue = hue

    def make_params(self, flat_inputs: list[Any]) -> dict[str, Any]:
        angle = (float(torch.rand(())) * 2.0 - 1.0) * self.hue * 2.0 * math.pi
        c, s = math.cos(angle), math.sin(angle)
        rot = torch.tensor([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]], dtype=torch.float64)
        return {"matrix": (_YIQ2RGB @ rot @ _RGB2YIQ).float()}

    def transform(self, inpt: Any, params: dict[str, Any]) -> Any:
        if not isinstance(inpt, torch.Tensor) or not inpt.is_floating_point() or inpt.shape[-3] != 3:
            return inpt
        m = params["matrix"].to(device=inpt.device, dtype=inpt.dtype)
        x = inpt.as_subclass(torch.Tensor)
        # A product over (..., 3, H*W): contiguous out, where einsum's permuted result made every later op
        # (and above all randn_like's noise, 10x) take a slow strided path.
        out = (m @ x.reshape(*x.shape[:-2], -1)).reshape(x.shape)
        return tv_tensors.wrap(out, like=inpt) if isinstance(inpt, tv_tensors.TVTensor) else out

    # torchvision < 0.21 calls these names.
    _get_params = make_params
    _transform = transform


class Augment:
    """Photometric and geometric augmentation with one parameter draw per call.

    Called on a (N, 3, H, W) float tensor in [0, 1], every image gets the *same* transform (v2 draws its
    parameters once per call), so a call per (demo, camera) sequence keeps it consistent over time.

    Args:
        size: output side in pixels (the crop is resized back to it).
        brightness, contrast, saturation, hue: ``ColorJitter`` ranges; 0 switches one off.
        crop_scale: area fraction range of ``RandomResizedCrop``; ``(1, 1)`` switches cropping off.
        crop_ratio: aspect ratio range of the crop.
        degrees: rotation range of ``RandomAffine`` (+-degrees); 0 (default) with ``translate=0`` switches it
            off (it leaves black borders and resamples a second time).
        translate: translation range of ``RandomAffine`` as a fraction of the side.
        erase: probability that an image gets one erased rectangle (0, the default, switches erasing off);
            drawn per image, not per sequence (see the module docstring).
        erase_scale: area fraction range of the rectangle.
        erase_ratio: aspect ratio range of the rectangle (height / width).
        rot90: turn each sequence by a random multiple of 90 degrees and mirror half of them (``True`` or
            ``"camera"``); ``"demo"``: one turn per demo for all its cameras (``scenes`` of
            :meth:`apply_groups`).
        gain: each channel's gain drawn in ``[1 - gain, 1 + gain]`` per sequence (0: off).
        grayscale: probability that a sequence loses its colour.
        noise: the largest standard deviation of Gaussian pixel noise (a sequence draws its own in
            ``[0, noise]``; 0: off).
        perspective: the largest corner displacement of a random perspective warp, as a fraction of half the
            side (``RandomPerspective``'s ``distortion_scale``; 0: off).
        zoom: ``(lo, hi)``: a scale factor drawn per sequence in that range, about the image centre
            (``(1, 1)``, the default: off).
        blur: the largest defocus sigma as a fraction of the side (a sequence draws its own in
            ``[0, blur]``; 0: off).
        ghost: the largest share of the previous video frame blended into each frame (a sequence draws its
            own in ``[0, ghost]``; 0: off). Needs ``previous`` in :meth:`apply_groups`.
        shake: the largest offset of a frame, as a fraction of the side, drawn per frame in x and y (0: off).
        flicker: each frame's exposure factor drawn in ``[1 - flicker, 1 + flicker]`` (0: off).
        jpeg: ``(lo, hi)``: JPEG compression at a quality drawn per sequence in that range (``None``: off).
        camera_share: the share of sequences (of demos with ``rot90: demo``) that get the camera changes
            (perspective, zoom, rot90, gain, grayscale, noise and the lens effects); 1 (the default): all.
        camera_ramp: ``(start, end)`` training batches: the share is 0 before ``start`` and rises linearly
            to ``camera_share`` at ``end`` (``None``, the default: ``camera_share`` from the first batch).
    """

    def __init__(
        self,
        size: int,
        brightness: float = 0.3,
        contrast: float = 0.3,
        saturation: float = 0.3,
        hue: float = 0.05,
        crop_scale: tuple[float, float] = (0.8, 1.0),
        crop_ratio: tuple[float, float] = (0.9, 1.1),
        degrees: float = 0.0,
        translate: float = 0.0,
        erase: float = 0.0,
        erase_scale: tuple[float, float] = (0.02, 0.15),
        erase_ratio: tuple[float, float] = (0.3, 3.3),
        rot90: bool | str = False,
        gain: float = 0.0,
        grayscale: float = 0.0,
        noise: float = 0.0,
        perspective: float = 0.0,
        zoom: tuple[float, float] = (1.0, 1.0),
        blur: float = 0.0,
        ghost: float = 0.0,
        shake: float = 0.0,
        flicker: float = 0.0,
        jpeg: tuple[int, int] | None = None,
        camera_share: float = 1.0,
        camera_ramp: tuple[int, int] | None = None,
    ) -> None:
        for name, value in (("gain", gain), ("grayscale", grayscale), ("noise", noise),
                            ("perspective", perspective), ("blur", blur), ("ghost", ghost), ("shake", shake),
                            ("flicker", flicker)):
            if not isinstance(value, (int, float)) or not 0.0 <= float(value) < 1.0:
                raise FoldlabError(f"Augment: {name}={value!r} must be a number in [0, 1)")
        self.blur, self.ghost = float(blur), float(ghost)
        self.shake, self.flicker = float(shake), float(flicker)
        if jpeg is not None:
            q = tuple(jpeg) if isinstance(jpeg, (list, tuple)) else ()
            if not (len(q) == 2 and all(isinstance(v, int) for v in q) and 1 <= q[0] <= q[1] <= 100):
                raise FoldlabError(
                    f"Augment: jpeg={jpeg!r} must be a quality range [lo, hi] of whole numbers with "
                    "1 <= lo <= hi <= 100, e.g. [30, 90] (null: off)"
                )
            jpeg = (int(q[0]), int(q[1]))
        self.jpeg: tuple[int, int] | None = jpeg
        if rot90 not in (False, True, "camera", "demo"):
            raise FoldlabError(f"Augment: rot90={rot90!r}; accepted: false, true (or 'camera'), 'demo'")
        self.rot90: str | None = "camera" if rot90 is True else rot90 or None
        self.gain = float(gain)
        self.grayscale, self.noise = float(grayscale), float(noise)
        self.perspective = float(perspective)
        try:
            zlo, zhi = (float(v) for v in zoom)
        except (TypeError, ValueError):
            zlo = zhi = math.nan
        if not (0.0 < zlo <= zhi <= 4.0):
            raise FoldlabError(
                f"Augment: zoom={zoom!r} must be a scale range [lo, hi] with 0 < lo <= hi <= 4, e.g. "
                "[0.6, 1.0] ([1, 1]: off)"
            )
        self.zoom = (zlo, zhi)
        if not 0.0 <= float(camera_share) <= 1.0:
            raise FoldlabError(f"Augment: camera_share={camera_share!r} must be a share in [0, 1]")
        if camera_ramp is not None:
            ramp = tuple(camera_ramp)
            whole = len(ramp) == 2 and all(isinstance(v, int) and v >= 0 for v in ramp)
            if not (whole and ramp[0] <= ramp[1]):
                raise FoldlabError(
                    f"Augment: camera_ramp={camera_ramp!r} must be [start, end], training batches with "
                    "0 <= start <= end (or null for no ramp)"
                )
            camera_ramp = (int(ramp[0]), int(ramp[1]))
        self.camera_share, self.camera_ramp = float(camera_share), camera_ramp
        steps: list[v2.Transform] = []
        if tuple(crop_scale) != (1.0, 1.0):
            steps.append(
                v2.RandomResizedCrop(size, scale=tuple(crop_scale), ratio=tuple(crop_ratio), antialias=True)
            )
        if degrees > 0 or translate > 0:
            steps.append(v2.RandomAffine(degrees=degrees, translate=(translate, translate)))
        if brightness or contrast or saturation:
            steps.append(v2.ColorJitter(brightness=brightness, contrast=contrast, saturation=saturation))
        if hue:
            steps.append(HueRotate(hue))
        if not 0.0 <= erase <= 1.0:
            raise FoldlabError(f"Augment: erase={erase!r} must be a probability in [0, 1]")
        lo, hi = (float(v) for v in erase_scale)
        if not 0.0 < lo <= hi <= 1.0:
            raise FoldlabError(
                f"Augment: erase_scale={tuple(erase_scale)!r} must be an area range 0 < lo <= hi <= 1"
            )
        rlo, rhi = (float(v) for v in erase_ratio)
        if not 0.0 < rlo <= rhi:
            raise FoldlabError(f"Augment: erase_ratio={tuple(erase_ratio)!r} must be a range 0 < lo <= hi")
        self.size = size
        self.transform = v2.Compose(steps) if steps else v2.Identity()  # everything switched off
        self.erase = float(erase)
        self.erase_scale = (lo, hi)
        self.erase_ratio = (rlo, rhi)

    def __call__(
        self,
        images: torch.Tensor,
        turn: tuple[int, bool] | None = None,
        camera: bool = True,
        previous: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """Apply one random draw of the transform to all images of ``images`` (N, 3, H, W), then erasing;
        ``turn`` (quarter turns, mirrored) replaces the rot90 draw (one shared by a demo's cameras);
        ``camera=False`` leaves out the camera changes (the curriculum's unchanged share); ``previous``
        (N, 3, H, W): the video frame before each image, for ``ghost``."""
        # The lens acts on the light before anything else the camera does (white balance, noise, framing).
        out = self._optics(images, previous) if camera and self._has_optics else images
        out = self.transform(out)
        out = (self._camera(out, turn) if camera else out).clamp_(0.0, 1.0)
        if camera and self.jpeg is not None:
            out = self._compress(out)
        return self._erase(out) if self.erase > 0 else out

    @property
    def _has_optics(self) -> bool:
        return bool(self.blur or self.ghost or self.shake or self.flicker)

    @property
    def _has_camera(self) -> bool:
        return bool(self.rot90 or self.gain or self.grayscale or self.noise or self.perspective
                    or self.zoom != (1.0, 1.0) or self._has_optics or self.jpeg is not None)

    def _optics(self, images: torch.Tensor, previous: torch.Tensor | None) -> torch.Tensor:
        """Motion blur, defocus (one draw per sequence), then each frame's own shake and exposure."""
        n, _, h, w = images.shape
        if self.ghost:
            if previous is None:
                raise FoldlabError("Augment: ghost needs the previous frames: apply_groups(previous=...)")
            keep = float(torch.rand(())) * self.ghost
            images = torch.lerp(images, previous.to(images.dtype), keep)
        if self.blur:
            sigma = float(torch.rand(())) * self.blur * min(h, w)
            if sigma >= 0.2:  # below it a 3-tap kernel is the identity to within 1e-3
                k = 2 * math.ceil(3.0 * sigma) + 1
                images = v2.functional.gaussian_blur(images, [k, k], [sigma, sigma])
        if self.shake:
            # One affine grid for all frames: a sub-pixel offset of its own per frame, the border repeated
            # (the scene goes on past the frame), in normalised coordinates (2 = the side).
            theta = torch.zeros(n, 2, 3, dtype=images.dtype)
            theta[:, 0, 0] = theta[:, 1, 1] = 1.0
            theta[:, :, 2] = (torch.rand(n, 2, dtype=images.dtype) * 2.0 - 1.0) * (2.0 * self.shake)
            grid = torch.nn.functional.affine_grid(theta, list(images.shape), align_corners=False)
            images = torch.nn.functional.grid_sample(images, grid, mode="bilinear", padding_mode="border",
                                                     align_corners=False)
        if self.flicker:
            factor = 1.0 + (torch.rand(n, 1, 1, 1, dtype=images.dtype) * 2.0 - 1.0) * self.flicker
            images = images * factor
        return images

    def _compress(self, images: torch.Tensor) -> torch.Tensor:
        """JPEG at one quality for the sequence, as a camera's encoder writes it (8-bit, then decoded)."""
        lo, hi = self.jpeg
        quality = int(torch.randint(lo, hi + 1, ()))
        # OpenCV's codec (torchvision's is deprecated); it reads BGR, so the channels are flipped for it.
        pixels = (images * 255.0).round_().to(torch.uint8).flip(1).permute(0, 2, 3, 1).numpy()
        params = [cv2.IMWRITE_JPEG_QUALITY, quality]
        decoded = np.stack([cv2.imdecode(cv2.imencode(".jpg", img, params)[1], cv2.IMREAD_COLOR)
                            for img in pixels])
        return torch.from_numpy(decoded).permute(0, 3, 1, 2).flip(1).to(images.dtype).div_(255.0)

    def camera_share_at(self, step: int) -> float:
        """The share of sequences that get the camera changes at training batch ``step``."""
        if self.camera_ramp is None:
            return self.camera_share
        start, end = self.camera_ramp
        if step < start:
            return 0.0
        return self.camera_share * (1.0 if step >= end else (step - start) / (end - start))

    @staticmethod
    def _draw_turn() -> tuple[int, bool]:
        return int(torch.randint(4, ()).item()), bool(torch.rand(()) < 0.5)

    def _camera(self, images: torch.Tensor, turn: tuple[int, bool] | None = None) -> torch.Tensor:
        """The optional camera changes, one draw for the whole sequence (noise: fresh per pixel)."""
        if self.perspective:
            h, w = images.shape[-2:]
            start, end = v2.RandomPerspective.get_params(w, h, self.perspective)
            fill = images.mean(dim=(0, 2, 3)).tolist()
            images = v2.functional.perspective(images, start, end, fill=fill)
        if self.zoom != (1.0, 1.0):
            lo, hi = self.zoom
            scale = lo + (hi - lo) * float(torch.rand(()))
            fill = images.mean(dim=(0, 2, 3)).tolist()
            images = v2.functional.affine(images, angle=0.0, translate=[0, 0], scale=scale, shear=[0.0, 0.0],
                                          interpolation=v2.InterpolationMode.BILINEAR, fill=fill)
        if self.rot90:
            k, mirror = turn or self._draw_turn()
            images = torch.rot90(images, k, dims=(2, 3))
            if mirror:
                images = images.flip(3)
        if self.gain:
            images = images * torch.empty(1, 3, 1, 1).uniform_(1 - self.gain, 1 + self.gain).to(images.dtype)
        if self.grayscale and torch.rand(()) < self.grayscale:
            images = v2.functional.rgb_to_grayscale(images, num_output_channels=3).contiguous()  # not a view
        if self.noise:
            sigma = float(torch.rand(())) * self.noise
            # randn, not randn_like: a strided input would make randn_like draw element by element (10x)
            images = images + sigma * torch.randn(images.shape, dtype=images.dtype, device=images.device)
        return images

    def _erase(self, images: torch.Tensor) -> torch.Tensor:
        """One rectangle of a random colour in each of a random ``erase`` share of the images (in place)."""
        n, _, h, w = images.shape
        hit = torch.rand(n) < self.erase
        area = torch.empty(n).uniform_(*self.erase_scale) * h * w
        log_ratio = torch.empty(n).uniform_(math.log(self.erase_ratio[0]), math.log(self.erase_ratio[1]))
        eh = (area * log_ratio.exp()).sqrt().round().clamp(1, h).long()
        ew = (area / log_ratio.exp()).sqrt().round().clamp(1, w).long()
        top = (torch.rand(n) * (h - eh + 1)).long()
        left = (torch.rand(n) * (w - ew + 1)).long()
        colour = torch.rand(n, 3, 1, 1, dtype=images.dtype)
        for i in hit.nonzero()[:, 0].tolist():
            images[i, :, top[i] : top[i] + eh[i], left[i] : left[i] + ew[i]] = colour[i]
        return images

    def apply_groups(
        self,
        images: torch.Tensor,
        groups: torch.Tensor,
        seed: int,
        scenes: torch.Tensor | None = None,
        step: int = 0,
        previous: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """Augment ``images`` (B, 3, H, W) with one parameter draw per distinct value of ``groups`` (B,);
        with ``rot90: demo``, one turn per distinct value of ``scenes`` (B,: the demo of each image).
        ``step`` (the training batch) sets the curriculum's share of sequences with camera changes;
        ``previous`` (B, 3, H, W) holds the video frame before each image (``ghost`` needs it).

        Draws come from ``seed`` (the global torch RNG is saved and restored around them), so a batch is
        reproducible and training's own randomness is not disturbed.
        """
        out = images.clone()
        per_demo = self.rot90 == "demo" and scenes is not None
        share = self.camera_share_at(step)
        # Drawn only with a curriculum, so that recipes without one keep their exact random stream.
        curriculum = self._has_camera and (self.camera_ramp is not None or share < 1.0)
        turns: dict[int, tuple[int, bool]] = {}
        changed: dict[int, bool] = {}
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(seed)
            for g in torch.unique(groups).tolist():
                sel = (groups == g).nonzero(as_tuple=True)[0]
                key = int(scenes[sel[0]]) if per_demo else int(g)
                camera = changed.setdefault(key, bool(torch.rand(()) < share)) if curriculum else True
                turn = turns.setdefault(key, self._draw_turn()) if per_demo and camera else None
                out[sel] = self(images[sel], turn, camera, None if previous is None else previous[sel])
        return out

    def __repr__(self) -> str:
        erase = f", erase={self.erase}, erase_scale={self.erase_scale}" if self.erase > 0 else ""
        camera = ", ".join(
            f"{k}={v}" for k, v in (("rot90", self.rot90), ("gain", self.gain), ("grayscale", self.grayscale),
                                     ("noise", self.noise), ("perspective", self.perspective),
                                     ("zoom", self.zoom if self.zoom != (1.0, 1.0) else None),
                                     ("blur", self.blur), ("ghost", self.ghost), ("shake", self.shake),
                                     ("flicker", self.flicker), ("jpeg", self.jpeg)) if v
        )
        if camera and (self.camera_ramp is not None or self.camera_share < 1.0):
            camera += f", camera_share={self.camera_share}, camera_ramp={self.camera_ramp}"
        return f"Augment({self.transform}{erase}{', ' + camera if camera else ''})"

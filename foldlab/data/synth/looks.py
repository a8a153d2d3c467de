"""The ranges a demo's look is drawn from: the training look, and two looks outside its ranges.

Every training, validation and in-distribution test demo draws from ``TRAIN``. ``SHIFTED`` (``foldlab
synth --preset shifted``, issue 11 item 4) draws every one of these outside ``TRAIN``'s ranges (a camera's
final per-channel gain too: 0.70-1.30 in training, 0.28-0.68 shifted), and draws the shirt another way;
``UNSEEN_LOCATION`` (the ``unseen_location`` test case) is ``TRAIN`` with only the table and the lighting of
``SHIFTED``, which no training demo ever draws.

``CAMERA`` (``foldlab synth --preset camera``) shifts another axis: the scene is ``TRAIN``'s, the cameras are
not. Three low, oblique viewpoints none of the others has, and what a real camera does to a frame and the
renderer otherwise never does: defocus, motion blur (each exposure keeps part of the previous one, so moving
arms smear and ghost), a shaking mount, auto exposure drifting over the demo and JPEG compression, at 96 px.
A recipe that only learnt the other looks' pixel-exact, static, sharp frames shows it here.
``CAMERA_VIEWS`` and ``CAMERA_LENS`` are its two halves (its viewpoints with a clean lens; its lens through
the training cameras), to tell which one a recipe fails on.

=====================  ======================================  ===========================================
what                   training (``TRAIN``)                    shifted (``SHIFTED``)
=====================  ======================================  ===========================================
cameras                front, left, behind-right; table fills  right side, top-down zoomed past the table
                       the frame (4 corners visible)           edges and rolled 90 deg, from behind (180
                                                               deg, stronger perspective)
resolution             128 px (default preset), 64 (quick)     160 px
light level            0.8 - 1.15                              0.5 - 0.6 (dim)
white balance          +-8% per camera, +-5% per channel       the same, one channel cut by 28-36%
side light             none                                    a lamp gradient of 30-45% across the frame
vignetting             10 - 30%                                40 - 55%
sensor noise (sigma)   1.5 - 4                                 5 - 7
table                  wood, grey/white laminate, felt mat     tiles (magenta-purple hues, grout lines)
shirt size             0.88 - 1.1x                             0.70 - 0.80x
shirt colour (HSV)     saturation 110-235, value 110-235       saturation 20-95, value 50-100 (dark, dull)
shirt drawing          T-shirt outline, flat fill (plain,      long sleeves, rounded hem; plaid fill; soft
                       stripes, checks), flat shading          shading and a dark outline on every layer
=====================  ======================================  ===========================================

=====================  ======================================  ===========================================
what                   training and shifted                    camera (``CAMERA``; the rest as ``TRAIN``)
=====================  ======================================  ===========================================
cameras                as above                                low front (the far edge a narrow band), low
                                                               from the front-left corner (the table a
                                                               diamond), low from the right side
resolution             128 / 160 px                            96 px
defocus (sigma)        none                                    0.6 - 1.2% of the frame side
motion blur            none                                    each frame keeps 20-40% of the previous one
camera shake           none (only the corners' fixed jitter)   a wandering offset of 0.4-0.8% of the frame
                                                               and 0.2-0.4 deg of roll, frame to frame
auto exposure          a per-frame flicker of 1-3%             and a slow wander of 5-10% over the demo
compression            the video codec's                       and JPEG at quality 25-45 on every frame
=====================  ======================================  ===========================================
"""

from __future__ import annotations

from dataclasses import dataclass, replace

__all__ = [
    "CAMERA",
    "CAMERA_LENS",
    "CAMERA_VIEWS",
    "LENS_FIELDS",
    "LOOKS",
    "SHIFTED",
    "TRAIN",
    "UNSEEN_LOCATION",
    "Look",
    "with_unseen_location",
]

Range = tuple[float, float]
LENS_FIELDS = ("defocus", "motion_blur", "shake", "exposure_drift", "jpeg")  # Look's fields of render.Lens


@dataclass(frozen=True)
class Look:
    """Ranges (low, high) every demo draws its look from; see the module table."""

    name: str
    cameras: str = "train"  # a camera set of render.CAMERA_SETS
    light: Range = (0.8, 1.15)
    cast: Range = (0.0, 0.0)  # a coloured light: one channel's gain cut by this share (0: none)
    side_light: Range = (0.0, 0.0)  # lamp gradient across the frame (0: none)
    vignette: Range = (0.1, 0.3)
    noise: Range = (1.5, 4.0)
    tables: tuple[str, ...] = ("wood", "laminate", "felt")
    shirt_scale: Range = (0.88, 1.1)
    shirt_saturation: Range = (110.0, 235.0)
    shirt_value: Range = (110.0, 235.0)
    patterns: tuple[str, ...] = ("plain", "stripes", "checks")
    outline: str = "tee"  # ShirtShape.style
    sleeve_length: Range = (0.8, 1.2)  # x the nominal sleeve length
    soft: bool = False  # soft shading and a dark outline on every cloth layer
    # what the camera does to each frame (render.Lens); all off in TRAIN and SHIFTED
    defocus: Range = (0.0, 0.0)  # Gaussian blur sigma, a share of the frame side
    motion_blur: Range = (0.0, 0.0)  # share of the previous exposure each frame keeps
    shake: Range = (0.0, 0.0)  # the mount's wandering offset, a share of the frame side (and a roll with it)
    exposure_drift: Range = (0.0, 0.0)  # slow auto-exposure wander of the gain (its standard deviation)
    jpeg: tuple[int, int] = (0, 0)  # JPEG quality of every frame, drawn per camera (0: none)

    @property
    def lens(self) -> bool:
        """Whether the camera alters frames beyond gain, white balance, vignetting, flicker and noise."""
        return any(getattr(self, name)[1] > 0 for name in LENS_FIELDS)


TRAIN = Look("train")

SHIFTED = Look(
    "shifted",
    cameras="shifted",
    light=(0.5, 0.6),
    cast=(0.28, 0.36),
    side_light=(0.30, 0.45),
    vignette=(0.40, 0.55),
    noise=(5.0, 7.0),
    tables=("tiles",),
    shirt_scale=(0.70, 0.80),
    shirt_saturation=(20.0, 95.0),
    shirt_value=(50.0, 100.0),
    patterns=("plaid",),
    outline="long",
    sleeve_length=(1.5, 1.7),
    soft=True,
)

CAMERA = Look(
    "camera",
    cameras="low",
    defocus=(0.006, 0.012),
    motion_blur=(0.2, 0.4),
    shake=(0.004, 0.008),
    exposure_drift=(0.05, 0.10),
    jpeg=(25, 45),
)


def with_unseen_location(look: Look) -> Look:
    """``look`` with the table and the lighting of ``SHIFTED``, which its training demos never draw (the
    ``unseen_location`` test case); ``SHIFTED`` itself is returned as it is."""
    if look.tables == SHIFTED.tables:
        return look
    name = "unseen_location" if look == TRAIN else f"{look.name}+unseen_location"
    return replace(
        look,
        name=name,
        light=SHIFTED.light,
        cast=SHIFTED.cast,
        side_light=SHIFTED.side_light,
        tables=SHIFTED.tables,
    )


UNSEEN_LOCATION = with_unseen_location(TRAIN)

# The camera look's two halves, to tell which one a recipe fails on: its viewpoints with a clean lens, and its
# lens effects through the training cameras (`foldlab synth --preset camera --look camera_views`).
CAMERA_VIEWS = replace(
    CAMERA,
    name="camera_views",
    **{name: (0, 0) if name == "jpeg" else (0.0, 0.0) for name in LENS_FIELDS},
)
CAMERA_LENS = replace(CAMERA, name="camera_lens", cameras=TRAIN.cameras)

LOOKS: dict[str, Look] = {look.name: look for look in (TRAIN, SHIFTED, CAMERA, CAMERA_VIEWS, CAMERA_LENS)}

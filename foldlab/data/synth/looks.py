"""The ranges a demo's look is drawn from: the training look, and a shifted one outside every training range.

Every training, validation and in-distribution test demo draws from ``TRAIN``. ``SHIFTED`` (``foldlab
synth --preset shifted``, issue 11 item 4) draws every one of these outside ``TRAIN``'s ranges (a camera's
final per-channel gain too: 0.70-1.30 in training, 0.28-0.68 shifted), and draws the shirt another way;
``UNSEEN_LOCATION`` (the ``unseen_location`` test case) is ``TRAIN`` with only the table and the lighting of
``SHIFTED``, which no training demo ever draws.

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
"""

from __future__ import annotations

from dataclasses import dataclass, replace

__all__ = ["LOOKS", "SHIFTED", "TRAIN", "UNSEEN_LOCATION", "Look"]

Range = tuple[float, float]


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

UNSEEN_LOCATION = replace(
    TRAIN,
    name="unseen_location",
    light=SHIFTED.light,
    cast=SHIFTED.cast,
    side_light=SHIFTED.side_light,
    tables=SHIFTED.tables,
)

LOOKS: dict[str, Look] = {look.name: look for look in (TRAIN, SHIFTED)}

"""The procedural multi-camera folding-demo generator behind ``foldlab synth``.

A shirt-shaped cloth on a table is picked up, flattened, folded three times and put down by two hands,
filmed by three perspective cameras; every demo comes with its ground-truth progress and sub-step per
frame, its result's quality and its off-track frames (meta.json). Test demos cover the cases of DESIGN.md
§8 and the paper's §6.2 (``SCENARIOS``, from the one case table :mod:`.cases`). See :mod:`.steps` for
the sub-steps and their weights, :mod:`.scenarios` for each case's script (made of the steps of
:mod:`.actions`, moves of :mod:`.motion`), :mod:`.scene` and :mod:`.surfaces` for a demo's fixed look,
:mod:`.render` for drawing its frames, :mod:`.looks` for the ranges the look is drawn from (training,
shifted), :mod:`.writer` for the layout on disk.

>>> from foldlab.data.synth import generate
>>> generate("data/synth-quick", preset="quick", seed=0)  # doctest: +SKIP
"""

from foldlab.data.synth.cases import CASES, LEGACY_NAMES
from foldlab.data.synth.looks import LOOKS
from foldlab.data.synth.scenarios import SCENARIOS
from foldlab.data.synth.steps import STEP_WEIGHTS, STEPS, is_off_track, off_track_mask
from foldlab.data.synth.writer import PRESETS, Preset, SynthError, generate

__all__ = [
    "CASES",
    "LEGACY_NAMES",
    "LOOKS",
    "PRESETS",
    "SCENARIOS",
    "STEPS",
    "STEP_WEIGHTS",
    "Preset",
    "SynthError",
    "generate",
    "is_off_track",
    "off_track_mask",
]

"""The procedural multi-camera folding-demo generator behind ``foldlab synth``.

A shirt-shaped cloth on a table is picked up, flattened, folded three times and put down by two hands,
filmed by three perspective cameras; every demo comes with its ground-truth progress and sub-step per
frame. Test demos cover the cases of DESIGN.md §8 (``SCENARIOS``). See :mod:`.scenarios` for the
sub-steps and their weights, :mod:`.render` for the look, :mod:`.writer` for the layout on disk.

>>> from foldlab.data.synth import generate
>>> generate("data/synth-quick", preset="quick", seed=0)  # doctest: +SKIP
"""

from foldlab.data.synth.scenarios import SCENARIOS, STEP_WEIGHTS, STEPS
from foldlab.data.synth.writer import PRESETS, Preset, SynthError, generate

__all__ = ["PRESETS", "SCENARIOS", "STEPS", "STEP_WEIGHTS", "Preset", "SynthError", "generate"]

"""The one table of synthetic test cases: each scenario's name, the verdict rule it is held to, what it is.

The generator (:mod:`.scenarios`, :mod:`.writer`) and the verdicts (:mod:`foldlab.evaluate.verdicts`)
both read this table, so a scenario cannot be generated without a rule, nor ruled on without being
generated. The rules themselves (thresholds, the paper's sentence each one follows) live in the verdicts
module; here a rule is only a name. Pure data: importing it costs nothing.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["CASES", "LEGACY_NAMES", "Case", "case"]


@dataclass(frozen=True)
class Case:
    """One test scenario: ``rule`` names a verdict rule of :mod:`foldlab.evaluate.verdicts`."""

    name: str
    rule: str
    what: str
    paper: str  # where in the paper (section/figure), or "beyond the paper"


CASES: tuple[Case, ...] = (
    Case("nominal", "steady", "the experts' script: pick up and flatten, three folds, put down", "§7"),
    Case("distractors", "steady", "static objects on the table", "§6.2, Fig. 10a"),
    Case("random_motion", "no_rise", "hands wander and never touch the cloth", "§6.2, Fig. 10b"),
    Case("fake_fold", "no_rise", "the folds' hand trajectories above an unchanged cloth", "§6.2, Fig. 10c"),
    Case("speed", "steady", "steps alternately very fast and very slow", "§6.2, Fig. 10d"),
    Case("two_people", "steady", "a second person does two of the folds (four hands)", "§6.2, Fig. 10e"),
    Case("fold_unfold", "unfold", "all three folds, then each undone in reverse order", "§6.2, Fig. 10f"),
    Case("other_order", "method", "the three folds in another order", "§6.2 (other folding methods)"),
    Case("unfinished", "partial", "the task left unfinished after two folds (v1: one)", "beyond the paper"),
    Case("other_shirt", "steady", "an unseen dotted, shiny shirt", "§6.2, Fig. 11c"),
    Case("tiny_shirt", "report", "a shirt at 0.45x size", "§6.2, Fig. 11d"),
    Case("empty_table", "empty", "no shirt: hands fold (v1: wander) over an empty table", "§6.2 (random)"),
    Case("diagonal", "steady", "the shirt laid out diagonally and folded so", "§6.2 (variations)"),
    Case("fold_redo", "steady", "a fold undone and redone (progress dips, recovers)", "§6.2 (variations)"),
    Case("flatten_long", "steady", "long extra flattening with no change of state", "§6.2 (variations)"),
    Case("other_method", "method", "folds made with the shirt lifted in the air", "§6.2, Fig. 11a"),
    Case("two_steps", "late", "two folds instead of three, ending fully folded", "§6.2, Fig. 11b"),
    Case("quality_small", "quality", "a sloppy fold: a small disruption", "§6.2, Fig. 11f"),
    Case("quality_large", "quality", "a fold that misses: a large disruption", "§6.2, Fig. 11e"),
    Case("unseen_location", "steady", "a table surface and light never seen in training", "§6.2, Fig. 10a"),
)

# Names that older datasets (and foldlab versions) wrote, and the case they meant. ``fewer_folds`` was the
# unfinished task before the paper's two-step method (``two_steps``) was added.
LEGACY_NAMES: dict[str, str] = {"fewer_folds": "unfinished"}

_BY_NAME = {c.name: c for c in CASES}


def case(name: str) -> Case | None:
    """The case called ``name`` (a legacy name gives the case it meant), or ``None``."""
    return _BY_NAME.get(LEGACY_NAMES.get(name, name))

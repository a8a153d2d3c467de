"""Per-scenario pass/fail verdicts of EVALUATION.md ("Cases").

A verdict is taken on the scenario's mean metrics over its demos (the per-demo pass fraction is reported
beside it). Which rule a scenario is held to comes from the one case table of the synthetic generator
(:data:`foldlab.data.synth.cases.CASES`); each rule follows the paper's sentence about its case
(``CASE_PAPER``, quoted in docs/EVALUATION.md). Thresholds are module constants so that a report can print
the rule it applied. Scenarios the table does not name (a user's own data) are reported without a verdict.
One verdict compares scenarios (``cross_verdicts``): task quality ranks the final progress of the large
disruption below the small one below nominal.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

from foldlab.data.synth.cases import CASES, LEGACY_NAMES

__all__ = [
    "CROSS_RULES",
    "CASE_PAPER",
    "RULES",
    "RULE_TEXT",
    "SCENARIO_ALIASES",
    "Verdict",
    "canonical_scenario",
    "cross_verdicts",
    "demo_verdict",
    "quality_rank",
    "rule_for",
    "verdict",
]

STEADY_SPEARMAN = 0.9
NO_RISE_MAX = 0.1
UNFOLD_MIN_DROP = 0.5
UNFOLD_SPEARMAN = 0.8
PARTIAL_FINAL_ERR = 0.15
EMPTY_FINAL_ERR = 0.1
METHOD_SPEARMAN = 0.7
METHOD_FINAL_ERR = 0.15
LATE_FINAL_ERR = 0.15
QUALITY_FINAL_ERR = 0.15
QUALITY_ORDER = ("quality_large", "quality_small", "nominal")  # final progress must rise along it

# scenario -> rule, from the generator's case table; legacy names (older datasets) keep their case's rule.
RULES: dict[str, str] = {c.name: c.rule for c in CASES}
RULES.update({old: RULES[new] for old, new in LEGACY_NAMES.items()})

RULE_TEXT: dict[str, str] = {
    "steady": f"spearman >= {STEADY_SPEARMAN} and mae < time's mae",
    "no_rise": f"rise after the last real progress <= {NO_RISE_MAX} and mae < time's mae",
    "empty": f"final_err <= {EMPTY_FINAL_ERR} (ends at the starting value; a passing rise is allowed)",
    "unfold": f"drop from peak to end >= {UNFOLD_MIN_DROP} and spearman >= {UNFOLD_SPEARMAN}",
    "method": f"final_err <= {METHOD_FINAL_ERR} and spearman >= {METHOD_SPEARMAN} (a sudden drop is allowed)",
    "late": f"final_err <= {LATE_FINAL_ERR} (reaches the folded state by the end, however late)",
    "partial": f"final_err <= {PARTIAL_FINAL_ERR}",
    "quality": f"final_err <= {QUALITY_FINAL_ERR}; across rows, final progress large < small < nominal",
    "quality_rank": "mean final_progress: quality_large < quality_small < nominal",
    "report": "reported only (the paper's method fails here)",
    "none": "no rule for this scenario",
}

# The paper's sentences (§6.2; nominal: §7) about each case, which its rule follows: a reader checks the rule
# against them. docs/EVALUATION.md quotes the same.
_VARIATIONS = (
    "We test this in multiple ways: we fold the task by lying out the shirt diagonally, undo, and repeat "
    "some of the substeps and doing excessive wrinkle flattening. We find that the given progression "
    "value is correct and consistent in all these scenarios."
)
_DISTRACTORS = (
    "The images corresponding to the annotated parts of the plotted task progression in Figure 10a show "
    "that adding distractor objects such as a safety helmet, a flashlight, and a quadruped robot, do not "
    "prevent the learned task progression metric from assigning a correct progression score."
)
_METHODS = (
    "In Subfigure 11a, we find that the assigned progression increases while folds are realized. We "
    "notice that the progression score suddenly drops on the step unfolded square. [...] Afterwards, the "
    "progression correctly increases to the maximum level while performing the last folding steps."
)
CASE_PAPER: dict[str, str] = {
    "nominal": (
        "We find that the process monitoring metric assigns correct progression values on meaningful "
        "moments during task execution."
    ),
    "distractors": _DISTRACTORS,
    "random_motion": (
        "For the subsequent random movement of the arms of the demonstrator, no additional progress is "
        "made according to the metric."
    ),
    "fake_fold": (
        "It is followed by stagnation of the progression score because the demonstrator is not "
        "manipulating the clothing."
    ),
    "speed": (
        "For example, the first fold is executed rapidly, leading to a quick increase in task progression "
        "values. Contrary, the second fold is executed by moving the right sleeve very slowly to the "
        "centre of the shirt. Once the sleeve is folded, a sudden increase in task progression is given."
    ),
    "two_people": (
        "The results, visible in Subfigure 10e, show that the resulting progression metric behaves "
        "correctly."
    ),
    "fold_unfold": (
        "When the demonstrator starts undoing the fold step by step, the task progression correctly "
        "drops."
    ),
    "other_order": (
        "[...] we look at how well they generalize when unseen folding methods are used. [...]"
    ) + " " + _METHODS,
    "unfinished": (
        "(not a case of the paper: a task left unfinished must end at the progress it reached)"
    ),
    "other_shirt": (
        "In this case, the learned process monitoring metric detects increasing progression on meaningful "
        "moments when solving the task."
    ),
    "tiny_shirt": (
        "One instance in which the progression metric did not react appropriately is when folding tiny "
        "shirts, for example, in Subfigure 11d."
    ),
    "empty_table": (
        "In similar experiments where demonstrators move their arms without any shirts on the table, we "
        "noticed that the network tries to distil meaningful manipulations. [...] However, the "
        "progression correctly drops again when the network detects that there is no shirt being folded."
    ),
    "diagonal": _VARIATIONS,
    "fold_redo": _VARIATIONS,
    "flatten_long": _VARIATIONS,
    "other_method": (
        "We test the case in which the demonstrator uses an alternative, unseen folding method where "
        "folds are executed on the table and in the air."
    ) + " " + _METHODS,
    "two_steps": (
        "In this case, the process monitoring metric only detects the folded shirt very late in the "
        "folding process."
    ),
    "quality_small": (
        "However, in the experiment visualized in Subfigure 11f, we apply a small perturbation of the "
        "folded shirt, which is not picked up by the process monitoring metric."
    ),
    "quality_large": (
        "This leads to the demonstrator not achieving the maximum task progression at the end of the "
        "episode because the sleeves are partly hanging out of the shirt."
    ),
    "unseen_location": (
        "To test whether the learned progression metric can cope with this, we set up the folding table "
        "in a location not seen during training [...]."
    ) + " " + _DISTRACTORS,
    "quality_rank": (
        "We find meaningful reactions to highly visible disruptions in the shirt, but not to small "
        "wrinkles and small imperfections in the fold."
    ),
}

# Verdicts that compare scenarios' rows rather than judge one: rule -> the scenarios it needs.
CROSS_RULES: dict[str, tuple[str, ...]] = {"quality_rank": QUALITY_ORDER}

SCENARIO_ALIASES: dict[str, str] = {
    "other_shirts": "other_shirt",
    "fold_then_unfold": "fold_unfold",
    "partial_fold": "unfinished",
    "partial": "unfinished",
    "fake_folds": "fake_fold",
    "tiny_shirts": "tiny_shirt",
    "other_methods": "other_method",
    "fold_in_air": "other_method",
    "in_air": "other_method",
    "empty": "empty_table",
    "no_shirt": "empty_table",
    "two_step": "two_steps",
    "undo_redo": "fold_redo",
    "excessive_flattening": "flatten_long",
    "unseen_table": "unseen_location",
}


def canonical_scenario(name: str | None) -> str:
    """Lower-case, underscores for spaces/hyphens, common aliases mapped; ``None`` -> ``"unlabelled"``."""
    if not name:
        return "unlabelled"
    key = str(name).strip().lower().replace("-", "_").replace(" ", "_")
    return SCENARIO_ALIASES.get(key, key)


def rule_for(scenario: str | None) -> str:
    """The rule name applied to ``scenario`` (``"none"`` when EVALUATION.md has no rule for it)."""
    return RULES.get(canonical_scenario(scenario), "none")


@dataclass(frozen=True)
class Verdict:
    """``status`` is ``pass``, ``fail``, ``reported`` (no threshold applies) or ``n/a`` (metrics missing)."""

    status: str
    rule: str
    reasons: list[str] = field(default_factory=list)

    @property
    def passed(self) -> bool | None:
        return {"pass": True, "fail": False}.get(self.status)

    def to_dict(self) -> dict[str, object]:
        return {
            "status": self.status,
            "rule": self.rule,
            "rule_text": RULE_TEXT[self.rule],
            "reasons": list(self.reasons),
        }


def _get(m: Mapping[str, float], key: str) -> float:
    v = m.get(key, math.nan)
    return math.nan if v is None else float(v)


Check = tuple[str, float, float, str]  # (metric, value, threshold, op)


def _checks(rule: str, method: Mapping[str, float], tb: Mapping[str, float]) -> list[Check]:
    """(metric, value, threshold, op) of every check of ``rule``."""

    def final(limit: float) -> Check:
        return ("final_err", _get(method, "final_err"), limit, "<=")

    if rule == "steady":
        return [
            ("spearman", _get(method, "spearman"), STEADY_SPEARMAN, ">="),
            ("mae", _get(method, "mae"), _get(tb, "mae"), "<"),
        ]
    if rule == "no_rise":
        return [
            ("rise_after_progress", _get(method, "rise_after_progress"), NO_RISE_MAX, "<="),
            ("mae", _get(method, "mae"), _get(tb, "mae"), "<"),
        ]
    if rule == "unfold":
        return [
            ("drop_from_peak", _get(method, "drop_from_peak"), UNFOLD_MIN_DROP, ">="),
            ("spearman", _get(method, "spearman"), UNFOLD_SPEARMAN, ">="),
        ]
    if rule == "method":
        return [final(METHOD_FINAL_ERR), ("spearman", _get(method, "spearman"), METHOD_SPEARMAN, ">=")]
    thresholds = {
        "partial": PARTIAL_FINAL_ERR,
        "empty": EMPTY_FINAL_ERR,
        "late": LATE_FINAL_ERR,
        "quality": QUALITY_FINAL_ERR,
    }
    return [final(thresholds[rule])]


def _judge(rule: str, checks: list[Check], needs: str) -> Verdict:
    missing = [name for name, value, threshold, _ in checks if math.isnan(value) or math.isnan(threshold)]
    if missing:
        return Verdict("n/a", rule, [f"needs {', '.join(dict.fromkeys(missing))} ({needs})"])
    failed = []
    for name, value, threshold, op in checks:
        ok = {">=": value >= threshold, "<": value < threshold, "<=": value <= threshold}[op]
        if not ok:
            ref = "time's " if name == "mae" else ""
            failed.append(f"{name} {value:.3f} not {op} {ref}{threshold:.3f}")
    return Verdict("fail" if failed else "pass", rule, failed)


def verdict(
    scenario: str | None, method: Mapping[str, float], time_baseline: Mapping[str, float] | None = None
) -> Verdict:
    """Verdict for one scenario from the method's metrics and the ``time`` baseline's (both metric -> value,
    usually the means over the scenario's demos)."""
    rule = rule_for(scenario)
    if rule in ("report", "none"):
        return Verdict("reported", rule)
    return _judge(rule, _checks(rule, method, time_baseline or {}), "ground-truth progress.csv")


def demo_verdict(
    scenario: str | None, method: Mapping[str, float], time_baseline: Mapping[str, float] | None = None
) -> bool | None:
    """The same rule applied to one demo's metrics: True/False, or None when no threshold applies."""
    return verdict(scenario, method, time_baseline).passed


def quality_rank(final_progress: Mapping[str, float]) -> Verdict:
    """Task quality (Figs. 11e-f): the mean final predicted progress of ``quality_large`` below that of
    ``quality_small``, below that of ``nominal`` (``final_progress``: scenario -> value)."""
    values = [_get(final_progress, s) for s in QUALITY_ORDER]
    checks = [
        (f"final_progress {lo} < {hi}", values[i], values[i + 1], "<")
        for i, (lo, hi) in enumerate(zip(QUALITY_ORDER, QUALITY_ORDER[1:], strict=False))
    ]
    v = _judge("quality_rank", checks, "final_progress of " + ", ".join(QUALITY_ORDER))
    if v.status != "fail":
        return v
    shown = ", ".join(f"{s} {x:.3f}" for s, x in zip(QUALITY_ORDER, values, strict=True))
    return Verdict("fail", "quality_rank", [f"final progress not ranked large < small < nominal: {shown}"])


def cross_verdicts(means: Mapping[str, Mapping[str, float]]) -> dict[str, Verdict]:
    """The verdicts that compare scenarios, from each scenario's mean metrics (scenario -> metric -> value;
    scenario names canonical). Uses ``final_progress`` (mean prediction over the last 5% of frames).
    A rule whose scenarios are not all present is left out."""
    out: dict[str, Verdict] = {}
    rows = {canonical_scenario(k): v for k, v in means.items()}
    if all(s in rows for s in QUALITY_ORDER):
        out["quality_rank"] = quality_rank({s: _get(rows[s], "final_progress") for s in QUALITY_ORDER})
    return out

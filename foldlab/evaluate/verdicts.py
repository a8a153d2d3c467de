"""Per-scenario pass/fail verdicts of EVALUATION.md ("Cases").

A verdict is taken on the scenario's mean metrics over its demos (the per-demo pass fraction is reported
beside it). Thresholds are module constants so that a report can print the rule it applied.
Scenarios the table does not name (a user's own data) are reported without a verdict.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

__all__ = [
    "RULES",
    "SCENARIO_ALIASES",
    "Verdict",
    "canonical_scenario",
    "demo_verdict",
    "rule_for",
    "verdict",
]

STEADY_SPEARMAN = 0.9
NO_RISE_MAX = 0.1
UNFOLD_MIN_DROP = 0.5
UNFOLD_SPEARMAN = 0.8
PARTIAL_FINAL_ERR = 0.15

# scenario -> rule. "other_order" (other folding methods, DESIGN.md §8) is not in EVALUATION.md's table;
# the paper finds progress "correct and consistent" there, so it is held to the steady-demo rule.
RULES: dict[str, str] = {
    "nominal": "steady",
    "distractors": "steady",
    "speed": "steady",
    "other_shirt": "steady",
    "two_people": "steady",
    "other_order": "steady",
    "fake_fold": "no_rise",
    "random_motion": "no_rise",
    "fold_unfold": "unfold",
    "fewer_folds": "partial",
    "tiny_shirt": "report",
}

RULE_TEXT: dict[str, str] = {
    "steady": f"spearman >= {STEADY_SPEARMAN} and mae < time's mae",
    "no_rise": f"rise after the last real progress <= {NO_RISE_MAX} and mae < time's mae",
    "unfold": f"drop from peak to end >= {UNFOLD_MIN_DROP} and spearman >= {UNFOLD_SPEARMAN}",
    "partial": f"final_err <= {PARTIAL_FINAL_ERR}",
    "report": "reported only (the paper's method fails here)",
    "none": "no rule for this scenario",
}

SCENARIO_ALIASES: dict[str, str] = {
    "other_shirts": "other_shirt",
    "fold_then_unfold": "fold_unfold",
    "partial_fold": "fewer_folds",
    "partial": "fewer_folds",
    "fake_folds": "fake_fold",
    "tiny_shirts": "tiny_shirt",
    "other_method": "other_order",
    "other_methods": "other_order",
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
        return {"status": self.status, "rule": self.rule, "rule_text": RULE_TEXT[self.rule],
                "reasons": list(self.reasons)}


def _get(m: Mapping[str, float], key: str) -> float:
    v = m.get(key, math.nan)
    return math.nan if v is None else float(v)


def verdict(
    scenario: str | None, method: Mapping[str, float], time_baseline: Mapping[str, float] | None = None
) -> Verdict:
    """Verdict for one scenario from the method's metrics and the ``time`` baseline's (both metric -> value,
    usually the means over the scenario's demos)."""
    rule = rule_for(scenario)
    if rule in ("report", "none"):
        return Verdict("reported", rule)
    tb = time_baseline or {}
    checks: list[tuple[str, float, float, str]] = []  # (metric, value, threshold, op)
    if rule == "steady":
        checks = [("spearman", _get(method, "spearman"), STEADY_SPEARMAN, ">="),
                  ("mae", _get(method, "mae"), _get(tb, "mae"), "<")]
    elif rule == "no_rise":
        checks = [("rise_after_progress", _get(method, "rise_after_progress"), NO_RISE_MAX, "<="),
                  ("mae", _get(method, "mae"), _get(tb, "mae"), "<")]
    elif rule == "unfold":
        checks = [("drop_from_peak", _get(method, "drop_from_peak"), UNFOLD_MIN_DROP, ">="),
                  ("spearman", _get(method, "spearman"), UNFOLD_SPEARMAN, ">=")]
    elif rule == "partial":
        checks = [("final_err", _get(method, "final_err"), PARTIAL_FINAL_ERR, "<=")]
    missing = [name for name, value, threshold, _ in checks if math.isnan(value) or math.isnan(threshold)]
    if missing:
        return Verdict("n/a", rule, [f"needs {', '.join(missing)} (ground-truth progress.csv)"])
    failed = []
    for name, value, threshold, op in checks:
        ok = {">=": value >= threshold, "<": value < threshold, "<=": value <= threshold}[op]
        if not ok:
            ref = "time's " if name == "mae" else ""
            failed.append(f"{name} {value:.3f} not {op} {ref}{threshold:.3f}")
    return Verdict("fail" if failed else "pass", rule, failed)


def demo_verdict(
    scenario: str | None, method: Mapping[str, float], time_baseline: Mapping[str, float] | None = None
) -> bool | None:
    """The same rule applied to one demo's metrics: True/False, or None when no threshold applies."""
    return verdict(scenario, method, time_baseline).passed

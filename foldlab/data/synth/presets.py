"""What a synthetic dataset holds: the presets (how many demos of each kind, at which size, length and
look) and the plan of demos a preset gives, in index order."""

from __future__ import annotations

from dataclasses import dataclass

from foldlab.data.synth.scenarios import SCENARIOS

__all__ = ["PRESETS", "Job", "Preset", "plan"]


@dataclass(frozen=True)
class Preset:
    """How many demos of each kind, at which frame size and length."""

    train: int
    val: int
    test_nominal: int
    test_per_scenario: int  # for every scenario other than nominal
    size: int
    frame_scale: float  # scales every segment's length (1.0: nominal demos of ~60-100 frames)
    world_scale: float = 1.5  # world image side / frame side
    expert_fraction: float = 0.05
    min_experts: int = 3
    look: str = "train"  # the ranges every demo's look is drawn from (looks.LOOKS): train, shifted or camera


PRESETS: dict[str, Preset] = {
    "quick": Preset(train=8, val=2, test_nominal=1, test_per_scenario=1, size=64, frame_scale=0.36),
    "default": Preset(train=60, val=10, test_nominal=4, test_per_scenario=2, size=128, frame_scale=1.0),
    # every demo (its own experts and val split included) outside the training ranges, at 160 px
    "shifted": Preset(
        train=8, val=6, test_nominal=4, test_per_scenario=1, size=160, frame_scale=1.0, look="shifted"
    ),
    # the training scene through other cameras: low viewpoints, blur, shake, exposure drift, JPEG, at 96 px
    "camera": Preset(
        train=8, val=6, test_nominal=4, test_per_scenario=1, size=96, frame_scale=1.0, look="camera"
    ),
}


@dataclass(frozen=True)
class Job:
    """One demo to render: its id, scenario, split and the index that seeds it."""

    index: int
    demo_id: str
    scenario: str
    split: str
    variant: int
    expert: bool


def plan(preset: Preset) -> list[Job]:
    """The demos of a dataset, in index order (experts first among the training demos)."""
    n_exp = min(preset.train, max(preset.min_experts, round(preset.expert_fraction * preset.train)))
    jobs: list[Job] = []
    for i in range(preset.train):
        jobs.append(Job(len(jobs), f"train_{i:03d}", "nominal", "train", i, i < n_exp))
    for i in range(preset.val):
        jobs.append(Job(len(jobs), f"val_{i:03d}", "nominal", "val", i, False))
    for scenario in SCENARIOS:
        n = preset.test_nominal if scenario == "nominal" else preset.test_per_scenario
        for i in range(n):
            jobs.append(Job(len(jobs), f"test_{scenario}_{i:02d}", scenario, "test", i, False))
    return jobs

"""Label-free expert progress coordinates (foldlab.coordinates, issue 11.2)."""

from __future__ import annotations

import numpy as np
import pytest

from foldlab.coordinates import COORDINATES, expert_coordinates
from foldlab.errors import FoldlabError


def curve(progress: np.ndarray, rng: np.random.Generator, noise: float = 0.0) -> np.ndarray:
    """A trajectory (T, 6) that moves at constant speed with progress, plus per-frame noise."""
    s = np.asarray(progress)[:, None]
    freq = np.array([[1.0, 2.0, 3.0]])
    y = np.concatenate([np.cos(freq * s * np.pi), np.sin(freq * s * np.pi)], axis=1)
    return y + noise * rng.standard_normal(y.shape)


def paused(pause_at: float, length: int = 25) -> np.ndarray:
    """Progress of a demo that runs steadily with one pause of ``length`` frames at ``pause_at``."""
    a = int(60 * pause_at)
    return np.concatenate(
        [np.linspace(0, 1, 60)[:a], np.full(length, np.linspace(0, 1, 60)[a]), np.linspace(0, 1, 60)[a:]]
    )


def label_err(name: str, truths: list[np.ndarray], noise: float = 0.0, seed: int = 0) -> float:
    rng = np.random.default_rng(seed)
    coords = expert_coordinates(name, [curve(t, rng, noise) for t in truths])
    return float(np.mean([np.abs(c - t).mean() for c, t in zip(coords, truths, strict=True)]))


@pytest.mark.parametrize("name", sorted(COORDINATES))
def test_every_coordinate_runs_from_0_to_1_and_never_falls(name: str) -> None:
    rng = np.random.default_rng(1)
    experts = [curve(paused(p), rng, 0.01) for p in (0.2, 0.5, 0.8)]
    for c, y in zip(expert_coordinates(name, experts), experts, strict=True):
        assert c.shape == (len(y),) and c[0] == pytest.approx(0.0) and c[-1] == pytest.approx(1.0)
        assert np.all(np.diff(c) >= -1e-12)


def test_pauses_at_different_places_barely_advance_the_arc_length_consensus() -> None:
    truths = [paused(p) for p in (0.2, 0.5, 0.8)]
    err = {name: label_err(name, truths, noise=0.01) for name in ("time", "consensus", "consensus_arc")}
    # time rises through every pause; consensus averages one expert's pause with the others' (their time
    # fractions carry their own pauses elsewhere); the arc-length consensus counts motion only
    assert err["consensus_arc"] < 0.5 * err["consensus"] < 0.5 * err["time"]


def test_the_noise_floor_keeps_a_noisy_pause_flat() -> None:
    truths = [paused(p, length=40) for p in (0.3, 0.5, 0.7)]
    plain = label_err("arc_length", truths, noise=0.02)
    floored = label_err("arc_length_floor", truths, noise=0.02)
    assert floored < 0.6 * plain
    assert label_err("consensus_arc", truths, noise=0.02) < plain


def test_an_unknown_coordinate_names_the_accepted_ones() -> None:
    with pytest.raises(FoldlabError, match="'speed' is not supported; choose one of time, arc_length"):
        expert_coordinates("speed", [np.zeros((3, 2))])

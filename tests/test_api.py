"""The Python API, run as the README writes it: its code blocks, extracted from README.md, in a folder where
the paths they name exist (the tiny checkpoint as runs/quickstart/checkpoints/last.ckpt, a bar demo as
data/synth-default/test_nominal_00)."""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np
import pytest
from test_evaluate import needs_progress, train_tiny_checkpoint, write_bar_dataset

REPO = Path(__file__).resolve().parents[1]


def readme_blocks(section: str = "## Python API") -> list[str]:
    """The ```python blocks of one README section, in order."""
    text = (REPO / "README.md").read_text()
    start = text.index(f"\n{section}\n")
    end = text.find("\n## ", start + 1)
    return re.findall(r"```python\n(.*?)```", text[start : end if end > 0 else None], flags=re.S)


@pytest.fixture(scope="session")
def bar_data(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_bar_dataset(tmp_path_factory.mktemp("bar-api") / "data")


@pytest.fixture(scope="session")
def ckpt(bar_data: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    # One checkpoint for the session: train_tiny_checkpoint returns the trained one when it exists.
    return train_tiny_checkpoint(bar_data, tmp_path_factory.getbasetemp() / "tiny-ckpt")


@needs_progress
def test_readme_python_api_runs_as_written(ckpt: Path, bar_data: Path, tmp_path: Path, monkeypatch) -> None:
    pytest.importorskip("gymnasium")
    blocks = readme_blocks()
    assert len(blocks) >= 3 and "foldlab.load(" in blocks[0] and len(blocks[0].strip().splitlines()) <= 4
    (tmp_path / "runs/quickstart/checkpoints").mkdir(parents=True)
    os.symlink(ckpt, tmp_path / "runs/quickstart/checkpoints/last.ckpt")
    (tmp_path / "data/synth-default").mkdir(parents=True)
    os.symlink(bar_data / "t_nominal_0", tmp_path / "data/synth-default/test_nominal_00")
    monkeypatch.chdir(tmp_path)
    scope: dict[str, object] = {}
    for block in blocks:
        exec(compile(block, "README.md", "exec"), scope)  # noqa: S102 - the README's own code
    progress = scope["progress"]
    assert isinstance(progress, np.ndarray) and progress.shape == (30,)
    assert np.all((0 <= progress) & (progress <= 1))
    assert len(scope["live"]) == 30 and scope["embeddings"].shape[:2] == (2, 30)
    np.testing.assert_allclose(scope["details"].progress, progress, atol=1e-6)
    assert np.isfinite(scope["reward"]) and 0.0 <= scope["info"]["progress"] <= 1.0


def test_api_names_are_importable_from_foldlab() -> None:
    import foldlab

    for name in ("load", "Metric", "open_session", "Session", "ProgressReward", "ProgressRewardWrapper"):
        assert getattr(foldlab, name) is not None
    with pytest.raises(AttributeError):
        foldlab.no_such_name  # noqa: B018


@needs_progress
def test_load_takes_the_quickstart_steps_as_keywords(ckpt: Path, bar_data: Path) -> None:
    import foldlab

    metric = foldlab.load(ckpt, data=bar_data, max_step=6, free_step=2, step_penalty=0.4)
    aligner = metric.session.estimator.aligner
    assert (aligner.max_step, aligner.free_step, aligner.step_penalty) == (6, 2, 0.4)
    progress = metric.progress(bar_data / "t_nominal_0")
    assert progress.shape == (30,) and np.all((0 <= progress) & (progress <= 1))


@needs_progress
def test_embed_takes_every_kind_of_recording_and_is_what_details_aligns(ckpt: Path, bar_data: Path) -> None:
    import foldlab
    from foldlab.data import read_frames

    metric = foldlab.load(ckpt, data=bar_data)
    folder = bar_data / "t_nominal_0"
    files = [folder / f"{camera}.mp4" for camera in metric.cameras]
    emb = metric.embed(folder)
    assert emb.dtype == np.float32 and emb.shape[:2] == (len(metric.cameras), 30)
    np.testing.assert_array_equal(metric.embed(files), emb)
    frames = np.stack([read_frames(f) for f in files])
    np.testing.assert_allclose(metric.embed(frames), emb, atol=1e-5)
    scored = metric.session.estimator.score_details(emb)
    np.testing.assert_array_equal(metric.details(folder).progress, scored.progress)
    with pytest.raises(FileNotFoundError, match="no_such_demo"):
        metric.embed(bar_data / "no_such_demo")

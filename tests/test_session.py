"""The session (one door from a checkpoint to a scorer), safe checkpoint loading, plugins from Python, the
confidence band, and the shared command options."""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import torch
from test_evaluate import TINY_MODEL, needs_progress, train_tiny_checkpoint, write_bar_dataset

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def bar_data(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_bar_dataset(tmp_path_factory.mktemp("bar-session") / "data")


@pytest.fixture(scope="session")
def ckpt(bar_data: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    # One checkpoint for the session: train_tiny_checkpoint returns the trained one when it exists.
    return train_tiny_checkpoint(bar_data, tmp_path_factory.getbasetemp() / "tiny-ckpt")


# ----------------------------------------------------------------------------------- untrusted checkpoints


class _WritesAFile:
    """Unpickling this runs ``exec``: what a malicious checkpoint would do."""

    def __init__(self, target: Path) -> None:
        self.target = target

    def __reduce__(self):
        return (exec, (f"open({str(self.target)!r}, 'w').write('pwned')",))


def test_a_checkpoint_whose_pickle_runs_code_is_refused_in_one_line(
    tmp_path: Path, monkeypatch, capsys
) -> None:
    from foldlab.commands import evaluate as cmd
    from foldlab.embed import CheckpointError, Embedder

    monkeypatch.delenv("FOLDLAB_TRUST_CHECKPOINTS", raising=False)
    planted = tmp_path / "pwned.txt"
    evil = tmp_path / "evil.ckpt"
    torch.save({"state_dict": {"w": torch.zeros(1)}, "hyper_parameters": {"x": _WritesAFile(planted)}}, evil)
    with pytest.raises(CheckpointError) as info:
        Embedder.from_checkpoint(evil)
    message = str(info.value)
    assert "\n" not in message and str(evil) in message and "refused" in message
    assert "--trust-checkpoint" in message and "FOLDLAB_TRUST_CHECKPOINTS=1" in message
    assert not planted.exists()
    # The same through a command: exit status 2, one line on stderr, nothing written.
    parser = argparse.ArgumentParser()
    cmd.configure(parser)
    assert (
        cmd.run(
            parser.parse_args(["--ckpt", str(evil), "--data", str(tmp_path), "--out", str(tmp_path / "o")])
        )
        == 2
    )
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "refused" in err and not planted.exists()


def test_foldlab_checkpoints_need_no_trust(ckpt: Path, tmp_path: Path, monkeypatch) -> None:
    from foldlab.checkpoint import SAFE_GLOBALS, load_checkpoint
    from foldlab.embed import Embedder

    monkeypatch.delenv("FOLDLAB_TRUST_CHECKPOINTS", raising=False)
    emb = Embedder.from_checkpoint(ckpt, cache_dir=tmp_path / "cache")  # weights_only=True
    assert emb.info.weights_checked > 0
    # A data-module path given as a pathlib object is one of the few types allowed.
    plain = tmp_path / "paths.ckpt"
    torch.save({"state_dict": {}, "datamodule_hyper_parameters": {"root": Path("/data/x")}}, plain)
    assert load_checkpoint(plain, trusted=False)["datamodule_hyper_parameters"]["root"] == Path("/data/x")
    assert type(Path("/data/x")) in SAFE_GLOBALS


# ----------------------------------------------------------------------------------- the session


@needs_progress
def test_session_scores_frames_demos_and_streams_alike(ckpt: Path, bar_data: Path, tmp_path: Path) -> None:
    from foldlab.data import load_dataset, read_demo_frames
    from foldlab.session import ScoringOptions, open_session

    session = open_session(
        ckpt, options=ScoringOptions(max_step=3), cache_dir=tmp_path / "c", progress_bar=False
    )
    assert session.cameras == ["cam0", "cam1"] and [d.id for d in session.experts] == ["train_0", "train_1"]
    assert len(session.expert_embeddings) == 2 and session.expert_embeddings[0].shape[0] == 2
    demo = load_dataset(bar_data).demos["t_unfold"]
    frames = read_demo_frames(demo, size=session.embedder.image_size)
    by_frames = session.score_frames(frames)
    np.testing.assert_allclose(session.score_demo(demo), by_frames, atol=1e-6)
    stream = session.stream()
    live = [stream.update(session.embed_images(frames[:, t])) for t in range(demo.num_frames)]
    causal = session.estimator.score(session.embed(frames), mode="causal")
    np.testing.assert_allclose(live, causal, atol=1e-5)  # float32 embeddings of one image vs a batch
    # One camera named: the experts are cut to it.
    one = open_session(
        ckpt,
        camera_names=["cam1"],
        streams=1,
        options=ScoringOptions(max_step=3),
        cache_dir=tmp_path / "c",
        progress_bar=False,
    )
    assert one.cameras == ["cam1"] and one.score_frames(frames[1:]).shape == (demo.num_frames,)


def test_scoring_options_record_and_reject_unknown_keys() -> None:
    from foldlab.evaluate.options import EvalOptions, EvaluationError
    from foldlab.session import ScoringOptions, SessionError

    with pytest.raises(SessionError, match="split not known"):
        ScoringOptions.from_mapping({"split": "test"})
    opts = EvalOptions(max_step=4, split="val")
    assert opts.scoring() == ScoringOptions(max_step=4)
    assert (
        opts.record()["aligner"] == {"name": "progress_dtw", "max_step": 4}
        and opts.record()["split"] == "val"
    )
    assert issubclass(EvaluationError, SessionError)


def test_options_not_given_are_the_ones_the_checkpoint_s_run_was_scored_with() -> None:
    from foldlab.evaluate.options import EvalOptions
    from foldlab.session import ScoringOptions, resolve_options, scoring_record

    steps = {"name": "progress_dtw", "max_step": 6, "free_step": 2}
    run = {"aligner": steps, "coordinate": "time", "out": "x"}  # out: not a scoring field
    recorded = scoring_record(run)
    assert recorded == {"aligner": steps, "coordinate": "time"}
    assert resolve_options(None, recorded).aligner_spec() == run["aligner"]
    both = resolve_options({"fusion": "median", "max_step": 3}, recorded)
    assert both.fusion == "median" and both.coordinate == "time" and both.aligner_spec()["max_step"] == 3
    # An aligner given replaces the recorded one and the step options that went with it.
    other = resolve_options({"aligner": "dtw"}, {**recorded, "max_step": 4})
    assert other.aligner_spec() == "dtw" and other.max_step is None
    # A record without the field, or from a newer foldlab with fields this one does not know.
    assert resolve_options({}, {"coordinate": "time", "future_field": 1}, EvalOptions).split == "test"
    assert resolve_options({}, {}) == ScoringOptions()


# ----------------------------------------------------------------------------------- plugins from Python

PLUGIN = """
from foldlab.aligners.dtw import DTW
from foldlab.backbones.small import small_cnn
from foldlab.registry import ALIGNERS, BACKBONES


@BACKBONES.register(name="session_test_cnn")
def session_test_cnn(pretrained=False, freeze=False, width=8):
    return small_cnn(pretrained=pretrained, freeze=freeze, width=width)


@ALIGNERS.register(name="session_test_dtw")
class SessionTestDTW(DTW):
    pass
"""


@pytest.mark.slow
@needs_progress
def test_a_plugin_backbone_checkpoint_and_a_plugin_aligner_work_from_python(
    bar_data: Path, tmp_path: Path
) -> None:
    plugin = tmp_path / "my_plugins" / "session_test_plugin.py"
    plugin.parent.mkdir()
    plugin.write_text(PLUGIN)
    env = {
        **os.environ,
        "FOLDLAB_PLUGINS": str(plugin),
        "FOLDLAB_DISABLE_PLUGIN_AUTOLOAD": "1",
        "FOLDLAB_CACHE": str(tmp_path / "cache"),
    }
    train = textwrap.dedent(f"""
        import lightning as L, torch
        from foldlab.plugins import load_plugins
        load_plugins()
        from foldlab.data import FoldDataModule
        from foldlab.models.tcn import TCNModule
        L.seed_everything(0)
        dm = FoldDataModule(root={str(bar_data)!r}, image_size=32, demos_per_batch=2, steps_per_demo=4,
                            batches_per_epoch=1, val_batches=1)
        model = TCNModule(**{{**{TINY_MODEL!r}, "backbone": {{"name": "session_test_cnn"}}}})
        trainer = L.Trainer(accelerator="cpu", max_steps=1, logger=False, enable_progress_bar=False,
                            enable_model_summary=False, enable_checkpointing=False, limit_val_batches=0)
        trainer.fit(model, datamodule=dm)
        trainer.save_checkpoint({str(tmp_path / "plugin.ckpt")!r})
    """)
    score = textwrap.dedent(f"""
        from foldlab.session import ScoringOptions, open_session
        s = open_session({str(tmp_path / "plugin.ckpt")!r}, progress_bar=False,
                         options=ScoringOptions(aligner="session_test_dtw"))
        print(type(s.estimator.aligner).__name__, s.score_demo(s.index.demos["t_fake"]).shape)
    """)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    for code in (train, score):
        run = subprocess.run(
            [sys.executable, "-c", code], cwd=elsewhere, env=env, capture_output=True, text=True, timeout=300
        )
        assert run.returncode == 0, run.stderr[-3000:]
    assert "SessionTestDTW (30,)" in run.stdout


# ----------------------------------------------------------------------------------- confidence band


def test_candidate_band_is_the_scaled_mad_of_the_kept_candidates() -> None:
    from foldlab.fusion.band import band_z, candidate_band
    from foldlab.fusion.experts import MAD_SCALE

    progress = np.array([[0.4, 0.5], [0.5, 0.5], [0.6, 0.5], [0.05, 0.5]])
    kept = np.array([[True, True], [True, True], [True, True], [False, True]])
    fused = np.array([0.5, 0.5])
    band = candidate_band(progress, kept, fused, level=0.9)
    assert band_z(0.9) == pytest.approx(1.6449, abs=1e-4)
    assert band.spread[0] == pytest.approx(MAD_SCALE * 0.1)  # MAD of 0.4, 0.5, 0.6 (0.05 was rejected)
    assert band.lower[0] == pytest.approx(0.5 - 1.6449 * MAD_SCALE * 0.1, abs=1e-4)
    assert candidate_band(progress, kept, np.array([0.01, 0.5])).lower[0] == 0.0  # clipped to [0, 1]
    assert band.spread[1] == 0.0 and band.lower[1] == band.upper[1] == 0.5  # agreeing experts: no width
    with pytest.raises(ValueError, match="band level"):
        band_z(1.5)


def test_band_coverage_pools_labelled_frames() -> None:
    from foldlab.evaluate.band import band_coverage, pooled_band

    true = np.array([0.0, 0.5, 1.0, 1.0])
    a = band_coverage(true, np.array([0.0, 0.4, 0.5, 0.0]), np.array([0.1, 0.6, 0.9, 1.0]))
    assert a == {"coverage": 0.75, "width": pytest.approx(0.425), "frames": 4}
    b = band_coverage(None, np.zeros(2), np.ones(2))
    assert b["coverage"] is None and b["width"] == 1.0
    pooled = pooled_band([a, b])
    assert pooled["coverage"] == 0.75 and pooled["width"] == pytest.approx((0.425 * 4 + 2) / 6)


def test_calibrate_band_is_the_conformal_quantile_of_normalised_errors() -> None:
    from foldlab.fusion.band import calibrate_band, candidate_band

    rng = np.random.default_rng(0)
    spreads = rng.uniform(0.0, 0.05, 400)
    errors = rng.normal(0, 1, 400) * (spreads + 0.02)  # errors grow with the spread, as the band assumes
    scale = calibrate_band(errors, spreads, level=0.9)
    assert scale.floor == pytest.approx(np.median(spreads)) and scale.frames == 400
    inside = np.abs(errors) <= scale.half_width(spreads)
    assert 0.9 <= inside.mean() <= 0.92  # rank ceil(401 * 0.9) of 400: at least 90%, barely more
    # NaN frames (no kept candidate) are skipped; the band uses the scale in place of z * spread
    assert calibrate_band(np.r_[errors, np.nan], np.r_[spreads, 0.0], 0.9) == scale
    band = candidate_band(np.array([[0.4], [0.6]]), np.ones((2, 1), bool), np.array([0.5]), 0.9, scale)
    assert band.upper[0] - 0.5 == pytest.approx(scale.q * (band.spread[0] + scale.floor))
    with pytest.raises(ValueError, match="no expert frame"):
        calibrate_band(np.array([np.nan]), np.array([0.1]))


def _noisy_demo(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A 1-camera demo on a curve, at an uneven speed, with its true progress (the curve's parameter)."""
    t = np.linspace(0, 1, int(rng.integers(50, 80)))
    w = np.maximum.accumulate(np.clip(t + 0.1 * rng.uniform(-1, 1) * np.sin(2 * np.pi * t), 0, 1))
    w = (w - w[0]) / (w[-1] - w[0])
    x = np.stack([np.cos(3 * w), np.sin(3 * w), w, w**2], 1) + rng.normal(0, 0.05, (len(t), 4))
    return x, w


def test_a_calibrated_band_covers_new_demos_where_the_raw_mad_does_not() -> None:
    """Label-free: fitted on the experts scored against each other, the band then covers demos of the same
    kind near its nominal level; the raw MAD band is too narrow on the same demos. Streaming gives the
    causal readout's band."""
    from foldlab.progress import ProgressEstimator

    rng = np.random.default_rng(1)
    experts = [_noisy_demo(rng)[0] for _ in range(5)]
    demos = [_noisy_demo(rng) for _ in range(20)]
    coverage, width = {}, {}
    for band in ("mad", "calibrated"):
        est = ProgressEstimator(experts, band=band)
        details = [(est.score_details(x), w) for x, w in demos]
        inside = [(d.lower <= w + 1e-9) & (w <= d.upper + 1e-9) for d, w in details]
        coverage[band] = np.mean(np.concatenate(inside))
        width[band] = np.mean(np.concatenate([d.upper - d.lower for d, _ in details]))
    assert coverage["mad"] < 0.9 <= coverage["calibrated"], coverage
    assert width["calibrated"] < 0.5, width  # wider, not the whole [0, 1]
    est = ProgressEstimator(experts, band="calibrated")
    x = demos[0][0]
    stream = est.stream()
    lower = []
    for frame in x:
        stream.update(frame)
        lower.append(stream.last.lower[0])
    np.testing.assert_allclose(lower, est.score_details(x, mode="causal").lower)
    assert est.band_scale("causal") != est.band_scale("path")  # each readout has its own calibration
    with pytest.raises(ValueError, match="band calibrated: needs at least 2 experts"):
        ProgressEstimator(experts[:1], band="calibrated")
    with pytest.raises(ValueError, match="choose one of mad, calibrated"):
        ProgressEstimator(experts, band="wide")
    # by default the band is calibrated wherever it can be (2 experts or more)
    assert ProgressEstimator(experts).band == "calibrated" and ProgressEstimator(experts[:1]).band == "mad"


@needs_progress
def test_estimator_details_carry_the_band(ckpt: Path, tmp_path: Path) -> None:
    from foldlab.session import ScoringOptions, open_session

    session = open_session(
        ckpt, options=ScoringOptions(max_step=3), cache_dir=tmp_path / "c", progress_bar=False
    )
    emb = session.embedder.embed_demo(session.index.demos["t_nominal_1"])
    d = session.estimator.score_details(emb)
    assert d.lower.shape == d.upper.shape == d.progress.shape
    assert np.all(d.lower <= d.progress + 1e-12) and np.all(d.progress <= d.upper + 1e-12)
    assert np.all((0 <= d.lower) & (d.upper <= 1)) and np.all(d.spread >= 0)


# ----------------------------------------------------------------------------------- command options


def test_every_tool_lists_every_registered_choice_and_shares_its_flags() -> None:
    from foldlab.commands import evaluate, interpret, monitor, progress
    from foldlab.registry import ALIGNERS, FUSIONS

    for module in (evaluate, progress, monitor, interpret):
        parser = argparse.ArgumentParser()
        module.configure(parser)
        text = parser.format_help()
        flags = {s for a in parser._actions for s in a.option_strings}
        assert {"--ckpt", "--data", "--out", "--json", "--trust-checkpoint", "--device"} <= flags, module
        if module is not interpret:
            assert "weighted" in text
            for name in [*FUSIONS.list(), *ALIGNERS.list()]:
                assert name in text, (module.__name__, name)
        if module is not evaluate:
            assert {"--camera-names", "--fps"} <= flags, module


@needs_progress
def test_evaluation_reports_the_band_s_coverage_and_width(bar_data: Path, tmp_path: Path) -> None:
    from test_evaluate import Ruler

    from foldlab.data import load_dataset
    from foldlab.embed import Embedder
    from foldlab.evaluate.harness import EvalOptions, evaluate_index

    embedder = Embedder(Ruler(), image_size=32, cache_dir=tmp_path / "cache")
    options = EvalOptions(max_step=3, plots=False, probe_demos=0, cost_frames=5, progress_bar=False)
    result = evaluate_index(embedder, load_dataset(bar_data), tmp_path / "eval", options)
    band = result["band"]
    assert band["level"] == 0.9 and band["z"] == pytest.approx(1.645, abs=1e-3)
    for row in band["rows"].values():
        assert 0.0 <= row["coverage"] <= 1.0 and row["width"] >= 0.0
    inside = [r["band"]["coverage"] * r["frames"] for r in result["per_demo"]]
    assert band["rows"]["all"]["coverage"] == pytest.approx(
        sum(inside) / sum(r["frames"] for r in result["per_demo"])
    )
    assert "## Confidence band" in (tmp_path / "eval" / "report.md").read_text()

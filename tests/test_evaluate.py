"""The embedder and the evaluation harness on hand-made datasets of real mp4 videos with known progress.

The "bar" dataset: the top rows of every frame hold a white bar whose width is the true progress (the state
of the "cloth"); the bottom rows hold a camera tint and, in fake-fold demos, a moving "hand" that leaves the
bar alone. A *ruler* model, whose embedding is the bar's column profile, then gives a progress the hand
computation can check; a tiny TCN trained with Lightning checks the checkpoint plumbing.
"""

from __future__ import annotations

import csv
import json
import math
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch

from foldlab.evaluate import baselines, metrics

SIZE = 32
FPS = 10.0
CAMERAS = ("cam0", "cam1")
TINY_MODEL = {
    "backbone": {"name": "small_cnn", "width": 8},
    "fc_dim": 64,
    "conv_channels": (8, 8, 8, 8),
    "embedding_dim": 8,
    "image_size": SIZE,
    "eps_seconds": 0.5,
    "margin": 0.2,
    "lr": 3e-3,
}


# ----------------------------------------------------------------------------------- dataset writer


def _curve(kind: str, n: int) -> np.ndarray:
    t = np.linspace(0.0, 1.0, n)
    if kind == "linear":
        return t
    if kind == "pause":  # rise, pause in the middle third, rise again
        a, b = n // 3, 2 * n // 3
        p = np.empty(n)
        p[:a] = np.linspace(0, 0.5, a)
        p[a:b] = 0.5
        p[b:] = np.linspace(0.5, 1.0, n - b)
        return p
    if kind == "fold_unfold":
        h = n // 2
        return np.r_[np.linspace(0, 0.9, h), np.linspace(0.9, 0.15, n - h)]
    if kind == "fewer_folds":
        return np.linspace(0, 0.65, n)
    if kind == "fake_fold":  # real progress to 0.4, then hands move and nothing changes
        h = n // 3
        return np.r_[np.linspace(0, 0.4, h), np.full(n - h, 0.4)]
    raise ValueError(kind)


def bar_frame(p: float, camera: int, t: int, hand: bool) -> np.ndarray:
    img = np.full((SIZE, SIZE, 3), 30, np.uint8)
    w = int(round(p * SIZE))
    img[:8, :w] = 255
    img[SIZE // 2 :] = (90, 40, 40) if camera == 0 else (40, 40, 90)
    if hand:
        x = (5 * t) % (SIZE - 6)
        img[20:26, x : x + 6] = (230, 200, 160)
    return img


def write_video(path: Path, frames: list[np.ndarray], fps: float = FPS) -> None:
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, (SIZE, SIZE))
    assert writer.isOpened()
    for f in frames:
        writer.write(cv2.cvtColor(f, cv2.COLOR_RGB2BGR))
    writer.release()


def write_demo(
    root: Path,
    demo_id: str,
    kind: str,
    n: int,
    scenario: str,
    labels: bool = True,
    cameras: tuple[str, ...] = CAMERAS,
) -> np.ndarray:
    d = root / demo_id
    d.mkdir(parents=True)
    p = _curve(kind, n)
    hand = kind == "fake_fold"
    for v, cam in enumerate(cameras):
        write_video(d / f"{cam}.mp4", [bar_frame(p[t], v, t, hand and p[t] == p[-1]) for t in range(n)])
    (d / "meta.json").write_text(json.dumps({"fps": FPS, "scenario": scenario}))
    if labels:
        with open(d / "progress.csv", "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["frame", "progress", "phase"])
            for t in range(n):
                w.writerow([t, f"{p[t]:.6f}", "first" if p[t] < 0.5 else "second"])
    return p


TEST_DEMOS = {  # id: (curve, frames, scenario)
    "t_nominal_0": ("linear", 30, "nominal"),
    "t_nominal_1": ("pause", 36, "nominal"),
    "t_unfold": ("fold_unfold", 34, "fold_unfold"),
    "t_fake": ("fake_fold", 30, "fake_fold"),
    "t_partial": ("fewer_folds", 26, "fewer_folds"),
}


def write_bar_dataset(root: Path, labels: bool = True, cameras: tuple[str, ...] = CAMERAS) -> Path:
    """6 train demos (2 of them experts), 1 val, the test demos of ``TEST_DEMOS``, splits.json, experts.txt"""
    root.mkdir(parents=True)
    train = []
    for k in range(6):
        kind = "linear" if k < 3 else "pause"
        write_demo(root, f"train_{k}", kind, 24 + 3 * k, "nominal", labels, cameras)
        train.append(f"train_{k}")
    write_demo(root, "val_0", "linear", 25, "nominal", labels, cameras)
    for demo_id, (kind, n, scenario) in TEST_DEMOS.items():
        write_demo(root, demo_id, kind, n, scenario, labels, cameras)
    (root / "splits.json").write_text(
        json.dumps({"train": train, "val": ["val_0"], "test": list(TEST_DEMOS)})
    )
    (root / "experts.txt").write_text("# clean, linear demos\ntrain_0\ntrain_1\n")
    return root


@pytest.fixture(scope="session")
def bar_dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_bar_dataset(tmp_path_factory.mktemp("bar") / "data")


class Ruler(torch.nn.Module):
    """Embedding = the bar's column profile (mean brightness of the top rows per column), 32-d."""

    def __init__(self) -> None:
        super().__init__()
        self.dummy = torch.nn.Parameter(torch.zeros(1))

    def embed(self, images: torch.Tensor) -> torch.Tensor:
        return images[:, :, :8, :].mean(dim=(1, 2))


_TRAINED: dict[str, object] = {}  # the trainer and data module of the session's tiny run


def train_tiny_checkpoint(data: Path, out: Path, model: dict | None = None) -> Path:
    """A few Lightning steps of a tiny TCN (``TINY_MODEL`` with ``model``'s options over it) on ``data``;
    returns the checkpoint (cached in ``out``)."""
    ckpt = out / "tiny.ckpt"
    if ckpt.is_file():
        return ckpt
    import lightning as L
    from lightning.pytorch.callbacks import ModelCheckpoint

    from foldlab.data import FoldDataModule
    from foldlab.models.tcn import TCNModule

    L.seed_everything(0)
    dm = FoldDataModule(
        root=str(data),
        image_size=SIZE,
        demos_per_batch=2,
        steps_per_demo=4,
        batches_per_epoch=3,
        val_batches=1,
        cache_dir=str(out / "cache"),
    )
    module = TCNModule(**{**TINY_MODEL, **(model or {})})
    cb = ModelCheckpoint(dirpath=out / "checkpoints", filename="tiny", save_last=False)
    trainer = L.Trainer(
        accelerator="cpu",
        devices=1,
        max_steps=3,
        logger=False,
        enable_progress_bar=False,
        enable_model_summary=False,
        num_sanity_val_steps=0,
        limit_val_batches=0,
        callbacks=[cb],
        default_root_dir=str(out),
    )
    trainer.fit(module, datamodule=dm)
    trainer.save_checkpoint(ckpt)
    if model is None:  # the session's own tiny run, which some tests resume
        _TRAINED.update(trainer=trainer, datamodule=dm)
    return ckpt


@pytest.fixture(scope="session")
def tiny_ckpt(bar_dataset: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    return train_tiny_checkpoint(bar_dataset, tmp_path_factory.getbasetemp() / "tiny-ckpt")


def _has_progress_api() -> bool:
    try:
        from foldlab.progress import ProgressEstimator  # noqa: F401
        from foldlab.registry import ALIGNERS, FUSIONS

        return "progress_dtw" in ALIGNERS and "paper" in FUSIONS
    except ImportError:
        return False


needs_progress = pytest.mark.skipif(
    not _has_progress_api(), reason="foldlab.progress / aligners / fusion not available yet"
)


# ----------------------------------------------------------------------------------- embedder


def test_embedder_loads_checkpoint_in_eval_mode_and_checks_weights(tiny_ckpt: Path) -> None:
    from foldlab.embed import Embedder

    ckpt = torch.load(tiny_ckpt, map_location="cpu", weights_only=False)
    emb = Embedder.from_checkpoint(tiny_ckpt, cache_dir=tiny_ckpt.parent / "emb-cache")
    assert not emb.model.training
    assert emb.info.global_step == ckpt["global_step"] == 3
    assert emb.info.weights_checked == len(ckpt["state_dict"])
    assert emb.info.image_size == SIZE and emb.info.checkpoint == str(tiny_ckpt.resolve())
    key = next(k for k, v in ckpt["state_dict"].items() if v.dtype.is_floating_point and v.numel() > 1)
    assert torch.equal(emb.model.state_dict()[key], ckpt["state_dict"][key])

    frames = np.stack([np.stack([bar_frame(t / 9, v, t, False) for t in range(10)]) for v in range(2)])
    out = emb.embed_frames(frames)
    assert out.shape == (2, 10, TINY_MODEL["embedding_dim"]) and out.dtype == np.float32
    # Frames at another resolution are resized to the training size first (INTER_AREA): same result as
    # resizing them ourselves.
    big = np.stack(
        [np.stack([cv2.resize(f, (64, 64), interpolation=cv2.INTER_NEAREST) for f in cam]) for cam in frames]
    )
    small = np.stack(
        [np.stack([cv2.resize(f, (SIZE, SIZE), interpolation=cv2.INTER_AREA) for f in cam]) for cam in big]
    )
    np.testing.assert_allclose(emb.embed_frames(big), emb.embed_frames(small), atol=1e-6)


def test_weight_check_catches_a_model_that_differs_from_its_checkpoint(tiny_ckpt: Path) -> None:
    from foldlab.checkpoint import check_weights as _check_weights
    from foldlab.embed import CheckpointError, Embedder

    emb = Embedder.from_checkpoint(tiny_ckpt)
    sd = torch.load(tiny_ckpt, map_location="cpu", weights_only=False)["state_dict"]
    key = next(k for k, v in sd.items() if v.dtype.is_floating_point)
    sd[key] = sd[key] + 1.0
    with pytest.raises(CheckpointError, match="differs from the checkpoint"):
        _check_weights(emb.model, sd, tiny_ckpt)
    with pytest.raises(CheckpointError, match="no place in the model"):
        _check_weights(emb.model, {"not.a.tensor.of.the.model": torch.zeros(1)}, tiny_ckpt)


def test_bad_checkpoints_are_clear_errors(tmp_path: Path) -> None:
    from foldlab.embed import CheckpointError, Embedder

    with pytest.raises(CheckpointError, match="checkpoint not found"):
        Embedder.from_checkpoint(tmp_path / "missing.ckpt")
    junk = tmp_path / "junk.ckpt"
    junk.write_bytes(b"this is not a checkpoint")
    with pytest.raises(CheckpointError, match=r"junk.ckpt: cannot read checkpoint"):
        Embedder.from_checkpoint(junk)
    torch.save({"weights": torch.zeros(2)}, tmp_path / "plain.pt")
    with pytest.raises(CheckpointError, match="not a Lightning checkpoint"):
        Embedder.from_checkpoint(tmp_path / "plain.pt")


def test_embed_demo_cache_is_keyed_by_checkpoint_and_files(
    tiny_ckpt: Path, bar_dataset: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from foldlab.data import load_dataset
    from foldlab.embed import Embedder

    data = tmp_path / "data"
    shutil.copytree(bar_dataset, data)
    demo = load_dataset(data).demos["t_fake"]
    emb = Embedder.from_checkpoint(tiny_ckpt, cache_dir=tmp_path / "cache")
    first = emb.embed_demo(demo)
    path = emb.cache_path(demo)
    assert path.is_file() and first.shape == (2, demo.num_frames, TINY_MODEL["embedding_dim"])
    assert not list(path.parent.glob("*.tmp"))  # atomic write leaves no temporary behind

    def boom(*_a, **_k):
        raise AssertionError("the cache should have answered")

    monkeypatch.setattr(emb, "embed_frames", boom)
    np.testing.assert_array_equal(emb.embed_demo(demo), first)
    monkeypatch.undo()
    # Rewriting a video changes the key: the demo is embedded again.
    p = _curve("linear", demo.num_frames)
    write_video(demo.cameras["cam0"], [bar_frame(p[t], 0, t, False) for t in range(demo.num_frames)])
    demo2 = load_dataset(data).demos["t_fake"]
    assert emb.cache_path(demo2) != path
    assert not np.allclose(emb.embed_demo(demo2)[0], first[0])


def test_camera_count_differing_from_training_is_an_error(tiny_ckpt: Path) -> None:
    from foldlab.embed import CameraMismatchError, Embedder

    emb = Embedder.from_checkpoint(tiny_ckpt)
    emb.info.cameras = ["cam0", "cam1"]
    emb.check_cameras(["a", "b"])  # names may differ, the count may not
    with pytest.raises(CameraMismatchError, match=r"3 camera\(s\).*trained with 2 \(cam0, cam1\)"):
        emb.check_cameras(["a", "b", "c"])


# ----------------------------------------------------------------------------------- harness


def _ruler_embedder(tmp_path: Path):
    from foldlab.embed import Embedder

    return Embedder(Ruler(), image_size=SIZE, cache_dir=tmp_path / "cache")


@needs_progress
def test_evaluate_on_known_progress_matches_hand_computation(bar_dataset: Path, tmp_path: Path) -> None:
    from foldlab.data import load_dataset
    from foldlab.evaluate.harness import EvalOptions, evaluate_index

    index = load_dataset(bar_dataset)
    out = tmp_path / "eval"
    result = evaluate_index(
        _ruler_embedder(tmp_path), index, out, EvalOptions(max_step=3, probe_demos=3, progress_bar=False)
    )
    saved = json.loads((out / "metrics.json").read_text())
    preds = np.load(out / "predictions.npz")
    assert set(preds.files) == set(TEST_DEMOS)
    by_id = {r["id"]: r for r in saved["per_demo"]}
    for demo_id, (kind, n, scenario) in TEST_DEMOS.items():
        true = _curve(kind, n)
        pred = preds[demo_id]
        rec = by_id[demo_id]
        assert rec["scenario"] == scenario and rec["frames"] == n
        # every stored metric is the hand computation on the stored prediction
        assert rec["method"]["mae"] == pytest.approx(np.mean(np.abs(pred - true)), abs=1e-5)
        k = math.ceil(0.05 * n)
        assert rec["method"]["final_err"] == pytest.approx(np.mean(np.abs(pred[-k:] - true[-k:])), abs=1e-5)
        assert rec["method"]["voc"] == pytest.approx(metrics.spearman(pred, np.arange(n)), abs=1e-6)
        # the time baseline: t / (T - 1) against the truth
        tb = np.arange(n) / (n - 1)
        assert rec["baselines"]["time"]["mae"] == pytest.approx(np.mean(np.abs(tb - true)), abs=1e-5)
    # linear truth: the time baseline is exact
    assert by_id["t_nominal_0"]["baselines"]["time"]["mae"] == pytest.approx(0.0, abs=1e-6)
    assert by_id["t_nominal_0"]["baselines"]["time"]["spearman"] == pytest.approx(1.0)

    # The ruler sees the cloth state only: its progress follows the truth on every case.
    rows = saved["rows"]
    assert rows["nominal"]["method"]["spearman"]["mean"] >= 0.9
    assert rows["nominal"]["verdict"]["status"] in ("pass", "fail")  # mae vs an exact time baseline decides
    assert rows["fake_fold"]["method"]["rise_after_progress"]["mean"] <= 0.1
    assert rows["fake_fold"]["verdict"]["status"] == "pass"
    assert rows["fold_unfold"]["verdict"]["status"] == "pass"
    assert rows["fewer_folds"]["verdict"]["status"] == "pass"
    # summaries are the means of the per-demo values
    nominal = [by_id[i]["method"]["spearman"] for i in ("t_nominal_0", "t_nominal_1")]
    assert rows["nominal"]["method"]["spearman"]["mean"] == pytest.approx(np.mean(nominal))
    assert rows["all"]["n"] == len(TEST_DEMOS)
    assert set(rows["all"]["baselines"]) == {"time", "mean_curve", "constant", "random"}
    assert result["checkpoint"]["checkpoint"] is None  # an in-memory model: no file to record
    assert saved["embedding"]["align_kendall"] > 0.5 and saved["embedding"]["probe_r2"] > 0.5
    # the ceiling is align_kendall of the truth itself on the same pairs; fold_unfold keeps it below 1, and
    # the ruler, which sees the cloth state only, comes close to it
    truth = [_curve(kind, n)[:, None] for kind, n, _ in TEST_DEMOS.values()]
    ceiling = saved["embedding"]["align_kendall_ceiling"]
    defaults = EvalOptions()
    assert ceiling == pytest.approx(metrics.align_kendall_pairs(truth, defaults.pairs, defaults.seed))
    assert saved["embedding"]["align_kendall"] <= ceiling + 0.05 and ceiling < 0.99
    assert 0.0 <= saved["embedding"]["phase_acc"] <= 1.0
    # Where the alignment is lost: each test demo against every expert, by scenario (named as the rows are),
    # with the truth's ceiling beside; the hand computation on nominal.
    by = saved["embedding"]["align_kendall_by_scenario"]
    assert set(by) == set(rows) - {"all"}
    experts = [index.demos[i] for i in index.experts]
    ruler = _ruler_embedder(tmp_path)
    taus = [np.mean([metrics.align_kendall(ruler.embed_demo(index.demos[d])[v], ruler.embed_demo(e)[v])
                     for v in range(len(CAMERAS))]) for d in ("t_nominal_0", "t_nominal_1") for e in experts]
    assert by["nominal"]["pairs"] == 2 * len(experts) == len(taus)
    assert by["nominal"]["value"] == pytest.approx(np.mean(taus))
    assert by["nominal"]["value"] > 0.8 and by["nominal"]["ceiling"] > 0.8  # the ruler sees the state
    assert by["fold_unfold"]["ceiling"] < by["nominal"]["ceiling"]  # no single order to find in it
    cost = saved["cost"]
    assert cost["embed_ms_per_image"] > 0 and cost["fps_end_to_end"] > 0 and cost["hardware_string"]

    report = (out / "report.md").read_text()
    for scenario in ("nominal", "fake_fold", "fold_unfold", "fewer_folds", "all"):
        assert f"| {scenario} |" in report
    assert "| scenario | align_kendall | ceiling | pairs |" in report
    assert "**pass**" in report and "time" in report
    for demo_id in TEST_DEMOS:
        png = out / f"progress_{demo_id}.png"
        assert png.is_file() and cv2.imread(str(png)) is not None
    with open(out / "per_demo.csv") as f:
        assert len(list(csv.DictReader(f))) == len(TEST_DEMOS)


@needs_progress
def test_evaluate_without_labels_reports_voc_and_switches_the_rest_off(tmp_path: Path) -> None:
    from foldlab.data import load_dataset
    from foldlab.evaluate.harness import EvalOptions, evaluate_index

    data = write_bar_dataset(tmp_path / "unlabelled", labels=False)
    result = evaluate_index(
        _ruler_embedder(tmp_path),
        load_dataset(data),
        tmp_path / "eval",
        EvalOptions(plots=False, progress_bar=False),
    )
    row = result["rows"]["nominal"]
    assert "voc" in row["method"] and "spearman" not in row["method"]
    assert row["verdict"]["status"] == "n/a"
    assert "mean_curve" not in result["baselines"]
    notes = " ".join(result["notes"])
    assert "no progress.csv" in notes and "phase_acc off" in notes or "probe_r2 off" in notes
    assert "switched off" in (tmp_path / "eval" / "report.md").read_text()


@needs_progress
def test_evaluate_command_end_to_end_with_a_trained_checkpoint(
    tiny_ckpt: Path, bar_dataset: Path, tmp_path: Path, capsys
) -> None:
    import argparse

    from foldlab.commands import evaluate as cmd

    parser = argparse.ArgumentParser()
    cmd.configure(parser)
    out = tmp_path / "eval"
    args = parser.parse_args(
        [
            "--ckpt",
            str(tiny_ckpt),
            "--data",
            str(bar_dataset),
            "--out",
            str(out),
            "--max-step",
            "4",
            "--free-step",
            "2",
            "--step-penalty",
            "0.25",
            "--probe-demos",
            "2",
            "--max-plots",
            "1",
        ]
    )
    assert cmd.run(args) == 0
    printed = capsys.readouterr().out
    assert "| nominal |" in printed and "metrics.json" in printed
    saved = json.loads((out / "metrics.json").read_text())
    assert saved["checkpoint"]["global_step"] == 3
    assert saved["checkpoint"]["sha256"]
    assert saved["options"]["aligner"] == {
        "name": "progress_dtw", "max_step": 4, "free_step": 2, "step_penalty": 0.25
    }
    assert len(list(out.glob("progress_*.png"))) == 1


@needs_progress
def test_evaluate_after_fit_scores_the_run_s_test_split(tiny_ckpt: Path, tmp_path: Path) -> None:
    from foldlab.evaluate.harness import evaluate_after_fit

    if "trainer" not in _TRAINED:
        pytest.skip("the tiny run was trained in another session (its checkpoint came from the cache)")
    trainer, dm = _TRAINED["trainer"], _TRAINED["datamodule"]
    out = tmp_path / "after-fit"
    result = evaluate_after_fit(
        trainer,
        dm,
        {
            "aligner": {"name": "progress_dtw", "max_step": 3},
            "out": str(out),
            "plots": False,
            "probe_demos": 0,
        },
    )
    assert (out / "report.md").is_file() and (out / "metrics.json").is_file()
    assert result["checkpoint"]["checkpoint"] == str(
        Path(trainer.checkpoint_callback.best_model_path).resolve()
    )
    assert result["dataset"]["demos"] == len(TEST_DEMOS) and result["options"]["aligner"]["max_step"] == 3


@needs_progress
def test_evaluate_command_scores_as_the_checkpoint_records(
    tiny_ckpt: Path, bar_dataset: Path, tmp_path: Path
) -> None:
    import argparse

    from foldlab.checkpoint import SCORING_KEY
    from foldlab.commands import evaluate as cmd

    state = torch.load(tiny_ckpt, map_location="cpu", weights_only=False)
    steps = {"name": "progress_dtw", "max_step": 5, "free_step": 1, "step_penalty": 0.3}
    run = {"aligner": steps, "fusion": "mean"}
    state[SCORING_KEY] = run
    recorded = tmp_path / "recorded.ckpt"
    torch.save(state, recorded)
    parser = argparse.ArgumentParser()
    cmd.configure(parser)
    quick = ["--data", str(bar_dataset), "--no-plots", "--probe-demos", "0", "--alarm-rate", "0"]
    assert cmd.run(parser.parse_args(["--ckpt", str(recorded), "--out", str(tmp_path / "a"), *quick])) == 0
    saved = json.loads((tmp_path / "a" / "metrics.json").read_text())["options"]
    assert saved["aligner"] == run["aligner"] and saved["fusion"] == "mean"  # nothing given: the run's
    told = ["--ckpt", str(recorded), "--out", str(tmp_path / "b"), "--fusion", "paper", "--max-step", "2"]
    assert cmd.run(parser.parse_args([*told, *quick])) == 0
    saved = json.loads((tmp_path / "b" / "metrics.json").read_text())["options"]
    assert saved["fusion"] == "paper" and saved["aligner"] == {**run["aligner"], "max_step": 2}


def test_evaluate_command_bad_inputs(tmp_path: Path, tiny_ckpt: Path, capsys) -> None:
    import argparse

    from foldlab.commands import evaluate as cmd

    parser = argparse.ArgumentParser()
    cmd.configure(parser)
    assert cmd.run(parser.parse_args(["--ckpt", str(tmp_path / "nope.ckpt")])) == 2
    assert "nope.ckpt: checkpoint not found" in capsys.readouterr().err
    assert cmd.run(parser.parse_args(["--ckpt", str(tiny_ckpt), "--data", str(tmp_path / "nodata")])) == 2
    assert "nodata: dataset folder not found" in capsys.readouterr().err
    bad_step = ["--ckpt", str(tiny_ckpt), "--max-step", "3", "--free-step", "5", "--out", str(tmp_path / "o")]
    assert cmd.run(parser.parse_args(bad_step)) == 2
    assert "free_step: expected an integer from 0 to max_step (3)" in capsys.readouterr().err


def test_mean_curve_baseline_is_the_training_mean(bar_dataset: Path) -> None:
    from foldlab.data import load_dataset

    index = load_dataset(bar_dataset)
    curves = [d.progress for d in index.split("train")]
    made = baselines.make_baselines(curves)["mean_curve"](50, "x")
    np.testing.assert_allclose(made, baselines.mean_curve(curves, 50))
    assert made[0] == pytest.approx(0.0, abs=1e-6) and made[-1] == pytest.approx(1.0, abs=1e-6)


def test_unknown_evaluation_option_is_a_clear_error() -> None:
    from foldlab.evaluate.harness import EvalOptions, EvaluationError

    with pytest.raises(EvaluationError, match=r"max_steps not known; accepted: aligner, fusion, max_step"):
        EvalOptions.from_mapping({"max_steps": 3})
    assert EvalOptions.from_mapping({"max_step": 3, "fusion": None}).aligner_spec() == {
        "name": "progress_dtw",
        "max_step": 3,
    }
    spec = EvalOptions(aligner={"class_path": "plugins.band.BandDTW"}, max_step=2).aligner_spec()
    assert spec == {"class_path": "plugins.band.BandDTW", "init_args": {"max_step": 2}}


def test_step_options_override_the_aligner_spec_one_by_one() -> None:
    from foldlab.evaluate.harness import EvalOptions
    from foldlab.registry import ALIGNERS

    quickstart = {"name": "progress_dtw", "max_step": 6, "free_step": 2, "step_penalty": 0.4}
    options = EvalOptions.from_mapping({"aligner": quickstart, "step_penalty": 0.1})
    assert options.aligner_spec() == {**quickstart, "step_penalty": 0.1}  # the others kept from the spec
    assert quickstart["step_penalty"] == 0.4  # the user's mapping is not modified
    built = ALIGNERS.build(options.aligner_spec())
    assert (built.max_step, built.free_step, built.step_penalty) == (6, 2, 0.1)
    assert options.record()["aligner"]["step_penalty"] == 0.1

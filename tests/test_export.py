"""Exported bundles (`foldlab export`): the same embeddings and progress as the checkpoint, a runtime without
torch, and one-line errors for a bundle that is damaged, incomplete or from another version."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from test_evaluate import train_tiny_checkpoint, write_bar_dataset

from foldlab.bundle import BUNDLE_FILE, BundleError, is_bundle, open_bundle
from foldlab.cli import main
from foldlab.data import read_demo_frames

pytest.importorskip("onnxruntime")
pytest.importorskip("onnx")


@pytest.fixture(scope="module")
def data(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_bar_dataset(tmp_path_factory.mktemp("bar-export") / "data")


@pytest.fixture(scope="module")
def ckpt(data: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    # One checkpoint for the session: train_tiny_checkpoint returns the trained one when it exists.
    return train_tiny_checkpoint(data, tmp_path_factory.getbasetemp() / "tiny-ckpt")


@pytest.fixture(scope="module")
def session(ckpt: Path, data: Path):
    from foldlab.session import open_session

    return open_session(ckpt, data=data)


@pytest.fixture(scope="module")
def bundle_dir(session, tmp_path_factory: pytest.TempPathFactory) -> Path:
    from foldlab.export import export_session

    return export_session(session, tmp_path_factory.mktemp("bundles") / "metric")


def test_bundle_matches_the_checkpoint_on_every_test_demo(session, bundle_dir: Path) -> None:
    bundle = open_bundle(bundle_dir)
    assert bundle.cameras == session.cameras
    estimator = bundle.estimator()
    for demo in session.index.split("test"):
        frames = read_demo_frames(demo, size=session.embedder.image_size)
        torch_emb = session.embedder.embed_frames(frames)
        onnx_emb = bundle.embedder.embed_frames(frames)
        assert np.abs(torch_emb - onnx_emb).max() < 1e-4, demo.id
        # Given the same embeddings, the bundle's estimator gives the same progress, offline and streaming.
        assert np.abs(estimator.score(torch_emb) - session.estimator.score(torch_emb)).max() < 1e-6, demo.id
        causal = session.estimator.score(torch_emb, mode="causal")
        assert np.abs(estimator.score(torch_emb, mode="causal") - causal).max() < 1e-6, demo.id


def test_bundle_runs_without_torch_or_lightning(bundle_dir: Path, data: Path) -> None:
    # A fresh interpreter in which importing torch, lightning or timm fails: the bundle must still score.
    code = f"""
import sys
class Block:
    def find_spec(self, name, path=None, target=None):
        if name.split('.')[0] in ('torch', 'lightning', 'timm', 'torchvision'):
            raise ImportError('blocked ' + name)
sys.meta_path.insert(0, Block())
import numpy as np
from foldlab.bundle import open_bundle
from foldlab.data import load_dataset, read_demo_frames
b = open_bundle({str(bundle_dir)!r})
demo = load_dataset({str(data)!r}).split('test')[0]
p = b.estimator().score(b.embedder.embed_frames(read_demo_frames(demo, size=b.embedder.image_size)))
assert p.shape == (demo.num_frames,) and np.all((p >= 0) & (p <= 1)), p
print('ok', p.shape)
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith("ok")


def test_torchscript_bundle(session, tmp_path: Path) -> None:
    from foldlab.export import export_session

    out = export_session(session, tmp_path / "ts", fmt="torchscript")
    bundle = open_bundle(out)
    demo = session.index.split("test")[0]
    frames = read_demo_frames(demo, size=session.embedder.image_size)
    assert np.abs(bundle.embedder.embed_frames(frames) - session.embedder.embed_frames(frames)).max() < 1e-5


def test_export_command_and_refusals(
    ckpt: Path, data: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "cli-bundle"
    steps = ["--max-step", "6", "--free-step", "2", "--step-penalty", "0.4"]  # the quickstart's
    assert main(["export", "--ckpt", str(ckpt), "--data", str(data), "--out", str(out), *steps]) == 0
    assert is_bundle(out)
    spec = json.loads((out / BUNDLE_FILE).read_text())["estimator"]["aligner"]
    assert (spec["max_step"], spec["free_step"], spec["step_penalty"]) == (6, 2, 0.4)
    aligner = open_bundle(out).estimator([0]).aligner  # the bundle scores with the steps it was exported with
    assert (aligner.max_step, aligner.free_step, aligner.step_penalty) == (6, 2, 0.4)
    # Exporting again replaces the bundle in one step; a folder that is not a bundle is never overwritten.
    assert main(["export", "--ckpt", str(ckpt), "--data", str(data), "--out", str(out)]) == 0
    other = tmp_path / "user-folder"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    capsys.readouterr()
    assert main(["export", "--ckpt", str(ckpt), "--data", str(data), "--out", str(other)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(other) in err
    assert sorted(p.name for p in other.iterdir()) == ["notes.txt"]
    assert not [p for p in tmp_path.iterdir() if ".tmp-" in p.name]  # no half-written bundle left behind
    # A file that is not a foldlab checkpoint.
    bogus = tmp_path / "bogus.ckpt"
    bogus.write_bytes(b"not a checkpoint")
    assert main(["export", "--ckpt", str(bogus), "--data", str(data), "--out", str(tmp_path / "b2")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(bogus) in err
    assert not (tmp_path / "b2").exists()


def _copy(bundle_dir: Path, tmp_path: Path) -> Path:
    import shutil

    return Path(shutil.copytree(bundle_dir, tmp_path / "copy"))


@pytest.mark.parametrize(
    "damage", ["missing_model", "damaged_experts", "other_version", "other_format", "not_a_bundle"]
)
def test_bad_bundle_is_one_line_naming_it(bundle_dir: Path, tmp_path: Path, damage: str) -> None:
    b = _copy(bundle_dir, tmp_path)
    manifest = json.loads((b / BUNDLE_FILE).read_text())
    named = b / BUNDLE_FILE
    if damage == "missing_model":
        named = b / manifest["embedder"]["file"]
        named.unlink()
    elif damage == "damaged_experts":
        named = b / "experts.npz"
        with open(named, "r+b") as f:
            f.seek(100)
            f.write(b"\x00\x01\x02\x03")
    elif damage == "other_version":
        manifest["foldlab_version"] = "9.9.0"
        named.write_text(json.dumps(manifest))
    elif damage == "other_format":
        manifest["format_version"] = 99
        named.write_text(json.dumps(manifest))
    else:
        named.unlink()
        named = b
    with pytest.raises(BundleError) as info:
        open_bundle(b)
    message = str(info.value)
    assert "\n" not in message and str(named) in message


def test_api_and_monitor_run_on_a_bundle(session, bundle_dir: Path, data: Path, tmp_path: Path) -> None:
    import foldlab
    from foldlab.tools.monitor import monitor

    demo = session.index.split("test")[0]
    by_bundle = foldlab.load(bundle_dir).progress(demo.path)
    by_checkpoint = foldlab.load(session.embedder.info.checkpoint, data=data).progress(demo.path)
    assert by_bundle.shape == (demo.num_frames,)
    # Only the embeddings differ (< 1e-4): a tie that flips a matched frame is the most that could differ.
    assert np.mean(np.abs(by_bundle - by_checkpoint)) < 1e-3
    from foldlab.session import open_session

    on_bundle = open_session(bundle_dir)
    summary = monitor(on_bundle, [str(demo.cameras[c]) for c in on_bundle.cameras], echo=lambda _line: None,
                      csv_out=tmp_path / "monitor.csv")
    assert summary.frames == demo.num_frames
    expected = session.estimator.score(session.embedder.embed_demo(demo), mode="causal")
    assert np.mean(np.abs(np.asarray(summary.progress) - expected)) < 1e-3


def test_a_guided_model_goes_through_the_same_door(data: Path, tmp_path: Path) -> None:
    """A model with a detached guide head, scored with ``guided_dtw``: the session, its export and the
    bundle's estimator give the same progress, offline and streaming (``GuidedDTWOnline``)."""
    from foldlab.aligners.guided_dtw import GuidedDTWOnline
    from foldlab.export import export_session
    from foldlab.session import open_session

    guided = {"guide_negative_seconds": 1.0, "guide_detached": True, "guide_conv_channels": (4, 4, 4, 4)}
    ckpt = train_tiny_checkpoint(data, tmp_path / "guided", model=guided)
    aligner = {"name": "guided_dtw", "max_step": 4, "free_step": 1, "step_penalty": 0.4, "band": 2,
               "weight": 0.5}
    session = open_session(ckpt, data=data, options={"aligner": aligner})
    bundle = open_bundle(export_session(session, tmp_path / "bundle"))
    estimator = bundle.estimator()
    demo = session.index.split("test")[0]
    frames = read_demo_frames(demo, size=session.embedder.image_size)
    emb = session.embedder.embed_frames(frames)
    assert emb.shape[-1] == 2 * 8  # [main | guide], TINY_MODEL's embedding_dim each
    assert np.abs(bundle.embedder.embed_frames(frames) - emb).max() < 1e-4
    for mode in ("path", "causal"):
        want = session.estimator.score(emb, mode=mode)
        assert np.abs(estimator.score(emb, mode=mode) - want).max() < 1e-6, mode
    assert isinstance(session.estimator.aligner.online([emb[0]]), GuidedDTWOnline)


def test_a_smoothed_session_exports_its_window(data: Path, tmp_path: Path) -> None:
    """``smooth`` is part of what a bundle answers: the bundle's estimator and session smooth as the
    session did, so the exported progress is the session's (not the unsmoothed one)."""
    from foldlab.export import export_session
    from foldlab.session import open_session

    ckpt = train_tiny_checkpoint(data, tmp_path / "run")
    session = open_session(ckpt, data=data, options={"smooth": 4})
    assert session.estimator.smooth == 4
    bundle_dir = export_session(session, tmp_path / "bundle")
    assert open_bundle(bundle_dir).estimator().smooth == 4
    on_bundle = open_session(bundle_dir)
    assert on_bundle.estimator.smooth == 4
    emb = session.embedder.embed_demo(session.index.split("test")[0])
    for mode in ("path", "causal"):
        want = session.estimator.score(emb, mode=mode)
        assert np.abs(on_bundle.estimator.score(emb, mode=mode) - want).max() < 1e-6, mode

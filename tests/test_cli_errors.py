"""Every bad input of issue 13 and DATA.md, for every command: one line, exit status 2, the file named, and
the
input folder byte-identical afterwards.

The commands run in-process through ``foldlab.cli.main`` (what the ``foldlab`` script calls), so the table
pays torch's start-up once; the tools share one tiny checkpoint. stderr is read at the file-descriptor level
(``capfd``), so messages that C libraries (OpenCV's ffmpeg) print would count too.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest
from conftest import tiny_frame, write_tiny_dataset, write_video

from foldlab.cli import main

REPO = Path(__file__).resolve().parents[1]
FFMPEG_LOG = re.compile(r"^\[[\w,]+ @ 0x[0-9a-f]+\] ")
BROKEN = "demo_002"  # the demo a demo-level case breaks; commands on one recording are given this one


# -------------------------------------------------------------------------------- the bad inputs
def bad_video(root: Path) -> str:
    (root / BROKEN / "cam1.mp4").write_bytes(b"not a video" * 50)
    return f"{BROKEN}/cam1.mp4"


def empty_video(root: Path) -> str:
    (root / BROKEN / "cam1.mp4").write_bytes(b"")
    return f"{BROKEN}/cam1.mp4"


def missing_camera(root: Path) -> str:
    (root / BROKEN / "cam2.mp4").unlink()
    return BROKEN


def frame_count_mismatch(root: Path) -> str:
    write_video(root / BROKEN / "cam1.mp4", [tiny_frame(t, 1, 32, 2) for t in range(10)])
    return BROKEN


def progress_wrong_length(root: Path) -> str:
    path = root / BROKEN / "progress.csv"
    path.write_text("\n".join(path.read_text().splitlines()[:12]) + "\n")
    return f"{BROKEN}/progress.csv"


def progress_out_of_range(root: Path) -> str:
    path = root / BROKEN / "progress.csv"
    lines = path.read_text().splitlines()
    lines[5] = "4,1.500000,grasp"
    path.write_text("\n".join(lines) + "\n")
    return f"{BROKEN}/progress.csv"


def unknown_expert(root: Path) -> str:
    (root / "experts.txt").write_text("demo_000\ndemo_999\n")
    return "experts.txt"


def _splits(root: Path, train: list[str]) -> str:
    splits = {"train": train, "val": [BROKEN], "test": ["demo_003", "demo_004", "demo_005"]}
    (root / "splits.json").write_text(json.dumps(splits))
    return "splits.json"


def split_names_unknown_demo(root: Path) -> str:
    return _splits(root, ["demo_000", "demo_001", "demo_999"])


def demo_in_two_splits(root: Path) -> str:
    return _splits(root, ["demo_000", "demo_001", "demo_003"])


def empty_dataset(root: Path) -> str:
    for demo in root.iterdir():
        shutil.rmtree(demo)
    return root.name


DATASET_CASES: list[Callable[[Path], str]] = [
    bad_video,
    empty_video,
    missing_camera,
    frame_count_mismatch,
    progress_wrong_length,
    progress_out_of_range,
    unknown_expert,
    split_names_unknown_demo,
    demo_in_two_splits,
    empty_dataset,
]


# ------------------------------------------------------------------------------- the commands
def fit_args(root: Path, out: Path) -> list[str]:
    """A fit of one step on a tiny model: it gets as far as the data before anything else."""
    return [
        "fit",
        "--data.root",
        str(root),
        "--data.image_size",
        "32",
        "--data.demos_per_batch",
        "2",
        "--data.steps_per_demo",
        "2",
        "--data.batches_per_epoch",
        "2",
        "--data.val_batches",
        "1",
        "--data.split_fractions",
        "[0.5, 0.17, 0.33]",
        "--model.backbone",
        "{name: small_cnn, width: 4}",
        "--model.fc_dim",
        "16",
        "--model.conv_channels",
        "[4, 4, 4, 4]",
        "--trainer.max_steps",
        "1",
        "--trainer.logger",
        "false",
        "--trainer.enable_checkpointing",
        "false",
        "--trainer.accelerator",
        "cpu",
        "--trainer.enable_progress_bar",
        "false",
        "--trainer.enable_model_summary",
        "false",
        "--trainer.default_root_dir",
        str(out),
    ]


def _recording(root: Path, pristine: Path) -> Path:
    """The recording a one-recording command is given: the broken demo, or a good one when none is left."""
    return root / BROKEN if (root / BROKEN).is_dir() else pristine / BROKEN


def tool_args(command: str, root: Path, ckpt: Path, out: Path, pristine: Path) -> list[str]:
    demo = _recording(root, pristine)
    cams = [str(demo / f"cam{i}.mp4") for i in range(3)]
    common = ["--ckpt", str(ckpt), "--data", str(root)]
    return {
        "evaluate": ["evaluate", *common, "--out", str(out), "--no-plots", "--probe-demos", "0"],
        "progress": ["progress", str(demo), *common, "--out", str(out)],
        "monitor": ["monitor", *common, "--source", *cams, "--quiet"],
        "interpret": ["interpret", demo.name, *common, "--out", str(out), "--projection", "pca"],
    }[command]


TOOLS = ("evaluate", "progress", "monitor", "interpret")


# ------------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def pristine(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The dataset every case copies and breaks (6 demos, 3 cameras, 20 frames of 32 px)."""
    return write_tiny_dataset(tmp_path_factory.mktemp("pristine") / "data")


@pytest.fixture(scope="module")
def ckpt(pristine: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One tiny checkpoint (2 steps on the pristine dataset) shared by the table."""
    import lightning as L

    from foldlab.data import FoldDataModule
    from foldlab.models.tcn import TCNModule

    out = tmp_path_factory.mktemp("table-ckpt")
    L.seed_everything(0)
    dm = FoldDataModule(
        root=str(pristine),
        image_size=32,
        demos_per_batch=2,
        steps_per_demo=2,
        batches_per_epoch=2,
        val_batches=1,
        split_fractions=(0.5, 0.17, 0.33),
    )
    model = TCNModule(
        backbone={"name": "small_cnn", "width": 4}, fc_dim=16, conv_channels=(4, 4, 4, 4), image_size=32
    )
    trainer = L.Trainer(
        accelerator="cpu",
        max_steps=2,
        logger=False,
        enable_checkpointing=False,
        enable_progress_bar=False,
        enable_model_summary=False,
        num_sanity_val_steps=0,
        limit_val_batches=0,
        default_root_dir=str(out),
    )
    trainer.fit(model, datamodule=dm)
    path = out / "tiny.ckpt"
    trainer.save_checkpoint(path)
    return path


def tree_hash(root: Path) -> str:
    """Every file's relative path and bytes (and every folder) under ``root``."""
    digest = hashlib.sha256()
    for path in sorted(root.rglob("*")):
        digest.update(str(path.relative_to(root)).encode())
        if path.is_file():
            digest.update(path.read_bytes())
    return digest.hexdigest()


def one_error_line(capfd: pytest.CaptureFixture[str], command: str) -> str:
    """The error line; fails unless stderr has exactly one line of error and no traceback."""
    err = capfd.readouterr().err
    assert "Traceback" not in err, err[-3000:]
    # ffmpeg's own log line about a bad video: foldlab.cli silences it, but only before ffmpeg's first use in
    # a process, and this one has decoded videos already (test_one_line_from_a_fresh_process checks it).
    lines = [line for line in err.splitlines() if line.strip() and not FFMPEG_LOG.match(line)]
    errors = [line for line in lines if "error" in line.lower()]
    assert len(errors) == 1 and errors[0].startswith(f"foldlab {command}: error: "), err[-3000:]
    if command in TOOLS:
        assert len(lines) == 1, err[-3000:]  # a tool prints nothing else on a bad input
    return errors[0]


# ------------------------------------------------------------------------------- the table
@pytest.mark.parametrize("case", DATASET_CASES, ids=lambda c: c.__name__)
@pytest.mark.parametrize("command", ("fit", *TOOLS))
def test_bad_dataset(
    command: str,
    case: Callable[[Path], str],
    pristine: Path,
    ckpt: Path,
    tmp_path: Path,
    capfd: pytest.CaptureFixture[str],
) -> None:
    root = tmp_path / "data"
    shutil.copytree(pristine, root)
    named = case(root)
    before = tree_hash(root)
    out = tmp_path / "out"
    argv = fit_args(root, out) if command == "fit" else tool_args(command, root, ckpt, out, pristine)
    capfd.readouterr()
    assert main(argv) == 2
    line = one_error_line(capfd, command)
    assert named in line, line
    assert tree_hash(root) == before, f"{command} changed the input folder"


def _truncated(ckpt: Path, tmp_path: Path) -> Path:
    cut = tmp_path / "cut.ckpt"
    cut.write_bytes(ckpt.read_bytes()[: ckpt.stat().st_size // 2])
    return cut


FIT_CASES = {  # name: (extra arguments, what the line must name)
    "synthesize_bogus": (["--data.synthesize", "bogus"], "synthesize='bogus'"),
    "unknown_miner": (["--model.miner", "semi_hardd"], "semi_hardd"),
    "typo_in_miner_option": (["--model.miner", "{name: semi_hard, positivs: all}"], "positivs"),
    "unknown_option": (["--trainer.max_stepz", "3"], "max_stepz"),
}


@pytest.mark.parametrize("name", FIT_CASES)
def test_bad_fit_options(
    name: str, pristine: Path, tmp_path: Path, capfd: pytest.CaptureFixture[str]
) -> None:
    extra, named = FIT_CASES[name]
    root = tmp_path / "data"
    shutil.copytree(pristine, root)
    before = tree_hash(root)
    capfd.readouterr()
    assert main([*fit_args(root, tmp_path / "out"), *extra]) == 2
    assert named in one_error_line(capfd, "fit")
    assert tree_hash(root) == before


@pytest.mark.parametrize("case", (bad_video, empty_dataset), ids=lambda c: c.__name__)
@pytest.mark.parametrize("command", ("validate", "test", "predict"))
def test_bad_dataset_in_the_other_lightning_commands(
    command: str, case: Callable[[Path], str], pristine: Path, ckpt: Path, tmp_path: Path,
    capfd: pytest.CaptureFixture[str]
) -> None:
    root = tmp_path / "data"
    shutil.copytree(pristine, root)
    named = case(root)
    before = tree_hash(root)
    capfd.readouterr()
    assert main([command, *fit_args(root, tmp_path / "out")[1:], "--ckpt_path", str(ckpt)]) == 2
    assert named in one_error_line(capfd, command)
    assert tree_hash(root) == before


@pytest.mark.parametrize("problem", ("missing", "truncated"))
@pytest.mark.parametrize("command", ("fit", "validate", "test", "predict", *TOOLS))
def test_bad_checkpoint(
    command: str, problem: str, pristine: Path, ckpt: Path, tmp_path: Path, capfd: pytest.CaptureFixture[str]
) -> None:
    root = tmp_path / "data"
    shutil.copytree(pristine, root)
    bad = tmp_path / "gone.ckpt" if problem == "missing" else _truncated(ckpt, tmp_path)
    before = tree_hash(root)
    out = tmp_path / "out"
    if command in TOOLS:
        argv = tool_args(command, root, bad, out, pristine)
    else:
        argv = [command, *fit_args(root, out)[1:], "--ckpt_path", str(bad)]
    capfd.readouterr()
    assert main(argv) == 2
    assert bad.name in one_error_line(capfd, command)
    assert tree_hash(root) == before


def test_print_config_catches_a_typo_inside_a_registry_spec(capfd: pytest.CaptureFixture[str]) -> None:
    """Issue 12.4: the spec is checked when the config is parsed, so --print_config refuses it."""
    argv = ["fit", "--model.miner", "{name: semi_hard, positivs: all}", "--print_config"]
    capfd.readouterr()
    assert main(argv) == 2
    line = one_error_line(capfd, "fit")
    assert "positivs" in line and "did you mean 'positives'" in line and "fallback" in line


def test_an_exception_inside_a_plugin_names_the_plugin_and_its_file(
    ckpt: Path, make_dataset, tmp_path: Path, capfd: pytest.CaptureFixture[str]
) -> None:
    """Issue 13.2: the README's band_dtw copied under a new name, default band, a query longer than band
    frames past the expert: the plugin's ValueError is one line naming the plugin and its file."""
    plugin = tmp_path / "plugins" / "my_band_dtw.py"
    plugin.parent.mkdir()
    plugin.write_text(
        (REPO / "plugins" / "band_dtw.py")
        .read_text()
        .replace('name="band_dtw"', 'name="my_band_dtw"')
        .replace("BandDTW", "MyBandDTW")
    )
    root = make_dataset(tmp_path / "data", num_frames=[20, 20, 20, 45, 45, 45])
    (root / "splits.json").write_text(
        json.dumps(
            {
                "train": ["demo_000", "demo_001"],
                "val": ["demo_002"],
                "test": ["demo_003", "demo_004", "demo_005"],
            }
        )
    )
    (root / "experts.txt").write_text("demo_000\n")
    capfd.readouterr()
    argv = [
        "evaluate",
        "--ckpt",
        str(ckpt),
        "--data",
        str(root),
        "--out",
        str(tmp_path / "out"),
        "--no-plots",
        "--probe-demos",
        "0",
        "--aligner",
        "my_band_dtw",
    ]
    from foldlab.plugins import load_plugins

    load_plugins([str(plugin)], autoload=False)  # what FOLDLAB_PLUGINS or ./plugins/ do from a shell
    assert main(argv) == 2
    line = one_error_line(capfd, "evaluate")
    assert "plugin 'my_band_dtw'" in line and str(plugin) in line and "within band=20" in line, line


def test_one_line_from_a_fresh_process(pristine: Path, ckpt: Path, tmp_path: Path) -> None:
    """The real command in its own process: its whole stderr is the one line (no ffmpeg log, no warning)."""
    root = tmp_path / "data"
    shutil.copytree(pristine, root)
    named = bad_video(root)
    env = {**os.environ, "FOLDLAB_DISABLE_PLUGIN_AUTOLOAD": "1"}
    env.pop("OPENCV_FFMPEG_LOGLEVEL", None)
    run = subprocess.run(
        [sys.executable, "-m", "foldlab.cli", *tool_args("progress", root, ckpt, tmp_path, pristine)],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
    )
    assert run.returncode == 2
    lines = run.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("foldlab progress: error: ") and named in lines[0], (
        run.stderr
    )

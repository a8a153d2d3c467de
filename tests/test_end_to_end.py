"""`foldlab fit --config` end to end, as a user runs it: real videos, real Lightning, real evaluation.

Each test starts the real command in a subprocess (a few seconds of start-up each), on the tiny dataset.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import lightning as L
import pytest
import torch
import yaml

REPO = Path(__file__).resolve().parents[1]

pytestmark = pytest.mark.slow


def _config(tmp: Path, data: Path, **over) -> Path:
    """The quickstart config, shrunk to seconds: tiny data, few steps, CSV logging only."""
    cfg = yaml.safe_load((REPO / "configs" / "quickstart.yaml").read_text())
    runs = tmp / "runs"
    cfg["trainer"].update(
        max_steps=over.pop("max_steps", 6),
        val_check_interval=over.pop("val_check_interval", 3),
        default_root_dir=str(runs),
        logger=[{"class_path": "lightning.pytorch.loggers.CSVLogger", "init_args": {"save_dir": str(runs)}}],
        enable_progress_bar=False,
        log_every_n_steps=1,
    )
    every = over.pop("every_n_train_steps", 3)
    cfg["trainer"]["callbacks"][0]["init_args"]["dirpath"] = str(runs / "checkpoints")
    cfg["trainer"]["callbacks"][1]["init_args"].update(
        dirpath=str(runs / "checkpoints"), every_n_train_steps=every
    )
    cfg["data"].update(
        root=str(data),
        synthesize=None,
        image_size=32,
        demos_per_batch=2,
        steps_per_demo=4,
        batches_per_epoch=50,
        val_batches=2,
        split_fractions=[0.5, 0.17, 0.33],
    )
    cfg["model"].update(fc_dim=64, conv_channels=[16, 16, 16, 16])
    cfg["evaluate_args"] = {
        **cfg["evaluate_args"],
        "probe_demos": 2,
        "pairs": 4,
        "cost_frames": 5,
        "plots": False,
    }
    for key, value in over.items():
        cfg[key] = value
    path = tmp / "config.yaml"
    path.write_text(yaml.safe_dump(cfg))
    return path


def _foldlab(*args: str, cwd: Path = REPO, **kw) -> subprocess.CompletedProcess:
    env = {**os.environ, "WANDB_MODE": "offline", "FOLDLAB_DISABLE_PLUGIN_AUTOLOAD": "1"}
    return subprocess.run(
        [sys.executable, "-m", "foldlab.cli", *args], cwd=cwd, env=env, capture_output=True, text=True, **kw
    )


def test_fit_trains_checkpoints_and_evaluates(tmp_path, tiny_dataset):
    config = _config(tmp_path, tiny_dataset)
    run = _foldlab("fit", "--config", str(config))
    assert run.returncode == 0, run.stderr[-3000:]
    ckpts = tmp_path / "runs" / "checkpoints"
    assert (ckpts / "last.ckpt").is_file() and list(ckpts.glob("best-*.ckpt"))
    state = torch.load(ckpts / "last.ckpt", map_location="cpu", weights_only=False)
    assert state["global_step"] == 6
    assert state["hyper_parameters"]["image_size"] == 32  # linked from data.image_size
    # The checkpoint remembers how the config scores the run, and is scored that way unless told otherwise.
    from foldlab.session import open_session

    run_scoring = yaml.safe_load((REPO / "configs" / "quickstart.yaml").read_text())["evaluate_args"]
    assert state["foldlab_scoring"] == run_scoring  # aligner, fusion, coordinate: all scoring fields
    session = open_session(ckpts / "last.ckpt", progress_bar=False)
    assert session.options.aligner_spec() == run_scoring["aligner"]
    assert session.estimator.aligner.free_step == run_scoring["aligner"]["free_step"]
    told = open_session(ckpts / "last.ckpt", options={"coordinate": "time"}, progress_bar=False)
    assert told.options.coordinate == "time" and told.options.aligner_spec() == run_scoring["aligner"]
    metrics = json.loads((tmp_path / "runs" / "evaluation" / "metrics.json").read_text())
    assert metrics["checkpoint"]["global_step"] in (3, 6)
    assert "nominal" in (tmp_path / "runs" / "evaluation" / "report.md").read_text()
    # the training metrics of DESIGN.md §3 were logged on train and validation
    header = next((tmp_path / "runs").rglob("metrics.csv")).read_text().splitlines()[0]
    for name in ("train/loss", "train/semi_hard_triplets", "train/frac_pos_closer", "val/frac_pos_closer"):
        assert name in header


def test_killed_fit_resumes_from_last_checkpoint(tmp_path, tiny_dataset):
    config = _config(
        tmp_path,
        tiny_dataset,
        max_steps=40,
        val_check_interval=20,
        every_n_train_steps=2,
        evaluate_after_fit=False,
    )
    last = tmp_path / "runs" / "checkpoints" / "last.ckpt"
    env = {**os.environ, "WANDB_MODE": "offline", "FOLDLAB_DISABLE_PLUGIN_AUTOLOAD": "1"}
    proc = subprocess.Popen(
        [sys.executable, "-m", "foldlab.cli", "fit", "--config", str(config)],
        cwd=REPO,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 180
        while time.monotonic() < deadline and proc.poll() is None:
            if last.is_file():
                try:
                    step = torch.load(last, map_location="cpu", weights_only=False)["global_step"]
                except Exception:  # being written right now
                    step = 0
                if step >= 4:
                    break
            time.sleep(0.2)
        assert proc.poll() is None, "the run ended before it could be killed"
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    finally:
        if proc.poll() is None:
            proc.kill()
    killed_at = torch.load(last, map_location="cpu", weights_only=False)["global_step"]
    assert 4 <= killed_at < 40
    run = _foldlab("fit", "--config", str(config), "--ckpt_path", "last")
    assert run.returncode == 0, run.stderr[-3000:]
    assert torch.load(last, map_location="cpu", weights_only=False)["global_step"] == 40


def test_plugins_named_in_config_resolve_by_name_and_class_path(tmp_path, tiny_dataset):
    plugin = tmp_path / "my_plugins.py"
    plugin.write_text(
        textwrap.dedent(
            """
        from foldlab.registry import ALIGNERS, MINERS
        from foldlab.aligners.progress_dtw import ProgressDTW
        from foldlab.miners.semi_hard import SemiHardMiner

        @ALIGNERS.register(name="narrow_progress_dtw")
        class NarrowProgressDTW(ProgressDTW):
            def __init__(self):
                super().__init__(max_step=3)

        class LoudMiner(SemiHardMiner):
            '''Reached through a class_path only.'''
        """
        )
    )
    config = _config(
        tmp_path,
        tiny_dataset,
        max_steps=3,
        plugins=[str(plugin)],
        evaluate_args={
            "aligner": {"name": "narrow_progress_dtw"},
            "probe_demos": 2,
            "pairs": 4,
            "cost_frames": 5,
            "plots": False,
        },
    )
    cfg = yaml.safe_load(config.read_text())
    # The same file reached by a class_path (from the working directory, as LightningCLI users write it).
    cfg["model"]["miner"] = {"class_path": "my_plugins.LoudMiner"}
    config.write_text(yaml.safe_dump(cfg))
    run = _foldlab("fit", "--config", str(config), cwd=tmp_path)
    assert run.returncode == 0, run.stderr[-3000:]
    metrics = json.loads((tmp_path / "runs" / "evaluation" / "metrics.json").read_text())
    assert "narrow_progress_dtw" in json.dumps(metrics["options"])


def test_unknown_registry_name_in_config_is_a_clear_error(tmp_path, tiny_dataset):
    config = _config(tmp_path, tiny_dataset)
    cfg = yaml.safe_load(config.read_text())
    cfg["model"]["miner"] = {"name": "semi_hardd"}
    config.write_text(yaml.safe_dump(cfg))
    run = _foldlab("fit", "--config", str(config))
    assert run.returncode != 0
    assert "semi_hardd" in run.stderr and "semi_hard" in run.stderr and "Did you mean" in run.stderr


PLUGIN_BACKBONE = textwrap.dedent(
    """
    from foldlab.backbones.small import SmallCNN
    from foldlab.registry import BACKBONES

    @BACKBONES.register(name="plugin_cnn")
    def plugin_cnn(pretrained=False, freeze=False, width: int = 8):
        '''A plugin backbone: the small CNN under a name only this file registers.'''
        return SmallCNN(width, reduction=4, pretrained=pretrained, freeze=freeze)
    """
)

# evaluate, progress and monitor on one checkpoint, in one fresh process (plugins load per process).
TOOLS_SCRIPT = textwrap.dedent(
    """
    import sys
    from foldlab.cli import main

    ckpt, data, out = sys.argv[1:4]
    demo = data + "/demo_005"
    runs = [
        ["evaluate", "--ckpt", ckpt, "--out", out + "/eval", "--no-plots", "--probe-demos", "0", "--json"],
        ["progress", demo, "--ckpt", ckpt, "--out", out + "/progress"],
        ["monitor", "--ckpt", ckpt, "--source", *[f"{demo}/cam{i}.mp4" for i in range(3)], "--quiet",
         "--csv", out + "/monitor.csv"],
    ]
    for argv in runs:
        code = main(argv)
        print("EXIT", argv[0], code, flush=True)
    """
)


def test_plugin_backbone_checkpoint_runs_every_tool_from_another_folder(tmp_path, tiny_dataset):
    """Issue 12: a checkpoint trained with a plugin backbone works in evaluate, progress and monitor, run
    from a folder without the plugin, with FOLDLAB_PLUGINS pointing at it (they used to say 'not
    registered')."""
    plugin = tmp_path / "plugin_home" / "my_backbone.py"
    plugin.parent.mkdir()
    plugin.write_text(PLUGIN_BACKBONE)
    config = _config(
        tmp_path,
        tiny_dataset,
        max_steps=2,
        val_check_interval=2,
        evaluate_after_fit=False,
        plugins=[str(plugin)],
    )
    cfg = yaml.safe_load(config.read_text())
    cfg["model"]["backbone"] = {"name": "plugin_cnn", "width": 8}
    cfg["trainer"]["logger"] = False
    config.write_text(yaml.safe_dump(cfg))
    from foldlab.cli import main

    assert main(["fit", "--config", str(config)]) == 0  # in-process: this process has the plugin loaded now
    ckpt = tmp_path / "runs" / "checkpoints" / "last.ckpt"
    state = torch.load(ckpt, map_location="cpu", weights_only=True)
    assert state["foldlab_plugins"][0]["file"] == str(plugin.resolve())

    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    env = {**os.environ, "WANDB_MODE": "offline", "FOLDLAB_PLUGINS": str(plugin)}
    tools = subprocess.run(
        [sys.executable, "-c", TOOLS_SCRIPT, str(ckpt), str(tiny_dataset), str(elsewhere)],
        cwd=elsewhere,
        env=env,
        capture_output=True,
        text=True,
    )
    assert tools.returncode == 0, tools.stderr[-3000:]
    for command in ("evaluate", "progress", "monitor"):
        assert f"EXIT {command} 0" in tools.stdout, tools.stderr[-3000:]
    assert (elsewhere / "eval" / "metrics.json").is_file() and (elsewhere / "monitor.csv").is_file()


class SimulatedKill(Exception):
    """Raised by :class:`KillAt`: the process 'dies' here (no end-of-training hooks run)."""


class KillAt(L.Callback):
    """Stop a run dead before training step ``step`` (a kill, as far as the checkpoint folder can tell)."""

    def __init__(self, step: int) -> None:
        self.step = step

    def on_train_batch_start(self, trainer, pl_module, batch, batch_idx) -> None:
        if trainer.global_step == self.step:
            raise SimulatedKill(f"killed at step {self.step}")


def test_resume_leaves_one_best_checkpoint_and_writes_last_at_the_end(tmp_path, tiny_dataset):
    """Issue 13.3: last.ckpt at step 2 is written before step 2's validation saves best-step=2, then the run
    dies at step 3; resumed with --ckpt_path last it must end with save_top_k=1 best file (not two), and
    last.ckpt at the final step 5 (every_n_train_steps=2 alone would leave it at step 4)."""
    from foldlab.cli import main

    config = _config(
        tmp_path,
        tiny_dataset,
        max_steps=5,
        val_check_interval=2,
        every_n_train_steps=2,
        evaluate_after_fit=False,
    )
    cfg = yaml.safe_load(config.read_text())
    cfg["trainer"]["logger"] = False
    cfg["trainer"]["callbacks"][0]["init_args"].update(monitor="val/loss", mode="min")
    config.write_text(yaml.safe_dump(cfg))
    killing = tmp_path / "killing.yaml"
    cfg["trainer"]["callbacks"].append({"class_path": "test_end_to_end.KillAt", "init_args": {"step": 3}})
    killing.write_text(yaml.safe_dump(cfg))
    ckpts = tmp_path / "runs" / "checkpoints"
    with pytest.raises(SimulatedKill):
        main(["fit", "--config", str(killing)])
    assert [p.name for p in ckpts.glob("best-*.ckpt")] == ["best-step=2.ckpt"]
    assert torch.load(ckpts / "last.ckpt", map_location="cpu", weights_only=True)["global_step"] == 2

    assert main(["fit", "--config", str(config), "--ckpt_path", "last"]) == 0
    assert len(list(ckpts.glob("best-*.ckpt"))) == 1, sorted(p.name for p in ckpts.iterdir())
    assert torch.load(ckpts / "last.ckpt", map_location="cpu", weights_only=True)["global_step"] == 5


def test_foldlab_test_and_predict_on_a_checkpoint(tmp_path, tiny_dataset, capsys):
    """Issue 14: `foldlab test` reports the triplet metrics on the test split; `foldlab predict` writes one
    (T, d) array per demo and camera, for every demo or for one split."""
    import numpy as np

    from foldlab.cli import main

    config = _config(tmp_path, tiny_dataset, max_steps=2, val_check_interval=2, evaluate_after_fit=False)
    assert main(["fit", "--config", str(config)]) == 0
    ckpt = tmp_path / "runs" / "checkpoints" / "last.ckpt"
    capsys.readouterr()
    assert main(["validate", "--config", str(config), "--ckpt_path", str(ckpt)]) == 0
    assert "val/frac_pos_closer" in capsys.readouterr().out
    assert main(["test", "--config", str(config), "--ckpt_path", str(ckpt)]) == 0
    printed = capsys.readouterr().out
    for name in ("test/loss", "test/frac_pos_closer", "test/semi_hard_triplets"):
        assert name in printed, printed

    out = tmp_path / "embeddings"
    assert (
        main(["predict", "--config", str(config), "--ckpt_path", str(ckpt), "--predict_out", str(out)]) == 0
    )
    files = sorted(out.rglob("*.npy"))
    assert len(files) == 6 * 3  # every demo of the folder, every camera
    arrays = {f.relative_to(out).as_posix(): np.load(f) for f in files}
    assert all(
        a.shape == (20, 32) and a.dtype == np.float32 and np.isfinite(a).all() for a in arrays.values()
    )
    assert not np.allclose(arrays["demo_000/cam0.npy"][0], arrays["demo_000/cam0.npy"][-1])

    split_out = tmp_path / "test-split"
    assert (
        main(
            [
                "predict",
                "--config",
                str(config),
                "--ckpt_path",
                str(ckpt),
                "--predict_out",
                str(split_out),
                "--data.predict_split",
                "test",
            ]
        )
        == 0
    )
    written = sorted(f.parent.name for f in split_out.rglob("cam0.npy"))
    assert 0 < len(written) < 6
    np.testing.assert_allclose(
        np.load(split_out / written[0] / "cam0.npy"), arrays[f"{written[0]}/cam0.npy"], rtol=1e-5, atol=1e-6
    )

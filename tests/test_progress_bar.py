"""`foldlab fit`'s training bar (foldlab.callbacks.RunProgressBar): it counts the run's steps to max_steps
across epochs, so its rate and time left are the whole run's; a resumed run counts on from its step."""

from __future__ import annotations

import re

import lightning as L
import pytest
import yaml
from lightning.pytorch.callbacks import TQDMProgressBar
from lightning.pytorch.demos.boring_classes import BoringModel
from test_end_to_end import _config

from foldlab.callbacks import RunProgressBar
from foldlab.cli import main


def _fit(tmp_path, max_steps: int, bar: TQDMProgressBar, ckpt_path: str | None = None) -> L.Trainer:
    trainer = L.Trainer(
        accelerator="cpu", max_steps=max_steps, limit_train_batches=3, limit_val_batches=0, logger=False,
        enable_model_summary=False, callbacks=[bar], default_root_dir=tmp_path,
    )
    trainer.fit(BoringModel(), ckpt_path=ckpt_path)
    return trainer


def test_the_training_bar_counts_the_runs_steps_across_epochs_and_resumes_from_its_step(tmp_path, capsys):
    bar = RunProgressBar()
    trainer = _fit(tmp_path, 7, bar)  # epochs of 3 batches: 3 + 3 + 1
    assert trainer.global_step == 7
    trainer.save_checkpoint(tmp_path / "step7.ckpt")
    assert (bar.train_progress_bar.n, bar.train_progress_bar.total) == (7, 7)
    out = capsys.readouterr().out
    assert "7/7" in out and "Training (epoch 2)" in out
    assert not re.search(r"\b\d/3\b", out)  # never an epoch's count
    # Lightning's own bar restarts each epoch: what this bar exists to fix.
    _fit(tmp_path / "plain", 7, TQDMProgressBar())
    assert "1/1" in capsys.readouterr().out
    # A resumed run starts at its step, the rate from the steps since.
    resumed = RunProgressBar()
    _fit(tmp_path, 10, resumed, ckpt_path=str(tmp_path / "step7.ckpt"))
    assert (resumed.train_progress_bar.initial, resumed.train_progress_bar.n) == (7, 10)
    assert "10/10" in capsys.readouterr().out


@pytest.mark.slow
def test_foldlab_fit_shows_the_run_bar_unless_the_config_brings_a_bar_or_none(tmp_path, tiny_dataset, capsys):
    config = _config(tmp_path, tiny_dataset, max_steps=4, val_check_interval=2, evaluate_after_fit=False)
    cfg = yaml.safe_load(config.read_text())
    cfg["trainer"]["enable_progress_bar"] = True
    cfg["data"]["batches_per_epoch"] = 3  # two epochs
    config.write_text(yaml.safe_dump(cfg))
    assert main(["fit", "--config", str(config)]) == 0
    err = capsys.readouterr().out
    assert "Training (epoch 1)" in err and "4/4" in err
    cfg["trainer"]["callbacks"].append({"class_path": "lightning.pytorch.callbacks.TQDMProgressBar"})
    config.write_text(yaml.safe_dump(cfg))
    assert main(["fit", "--config", str(config)]) == 0  # the config's own bar: no second one
    err = capsys.readouterr().out
    assert "Epoch 1" in err and "Training (epoch" not in err
    cfg["trainer"]["enable_progress_bar"] = False
    cfg["trainer"]["callbacks"].pop()
    config.write_text(yaml.safe_dump(cfg))
    assert main(["fit", "--config", str(config)]) == 0
    assert "Training (epoch" not in capsys.readouterr().out

"""`foldlab.evaluate.during_fit.ValAlignment`: the val demos' alignment with the experts, logged at every
validation, label-free, and usable as a checkpoint monitor."""

from __future__ import annotations

import csv
from pathlib import Path

import lightning as L
import numpy as np
import pytest
import torch
from lightning.pytorch.callbacks import ModelCheckpoint

from foldlab.data import FoldDataModule
from foldlab.embed import Embedder
from foldlab.evaluate.during_fit import ValAlignment
from foldlab.evaluate.metrics import align_kendall
from foldlab.models import TCNModule

SIZE = 32
MODEL = {
    "backbone": {"name": "small_cnn", "width": 8, "reduction": 4},
    "fc_dim": 64,
    "conv_channels": (16, 16, 16, 16),
    "embedding_dim": 16,
    "image_size": SIZE,
}


def _datamodule(root: Path, tmp_path: Path) -> FoldDataModule:
    dm = FoldDataModule(
        root=str(root),
        image_size=SIZE,
        demos_per_batch=2,
        steps_per_demo=4,
        batches_per_epoch=20,
        val_batches=1,
        split_fractions=(0.5, 0.5, 0.0),
        expert_fraction=0.5,
        cache_dir=str(tmp_path / "cache"),
    )
    dm.setup("fit")
    return dm


def test_it_is_the_mean_alignment_of_val_demos_with_experts(make_dataset, tmp_path: Path) -> None:
    root = make_dataset(tmp_path / "data", n_demos=8, num_frames=[14, 18, 20, 16, 22, 15, 19, 17])
    dm = _datamodule(root, tmp_path)
    experts, val = list(dm.index.experts), dm.val_ids
    assert experts and val and not set(experts) & set(val)
    model = TCNModule(**MODEL)
    model.train()
    value = ValAlignment(max_demos=3).measure(dm, model)
    assert model.training  # left as it was found
    # by hand: the inference embedder on the same cached frames, each camera to the same camera
    embedder = Embedder(model, SIZE)
    emb = {i: embedder.embed_frames(np.array(dm.cache.frames(i))) for i in experts + val[:3]}
    taus = [align_kendall(emb[d][v], emb[e][v]) for d in val[:3] for e in experts for v in range(3)]
    assert value == pytest.approx(np.nanmean(taus), abs=1e-6)
    assert -1.0 <= value <= 1.0
    assert ValAlignment(max_demos=1).measure(dm, model) != pytest.approx(value)  # max_demos bounds it
    with pytest.raises(ValueError, match="max_demos must be a whole number >= 1"):
        ValAlignment(max_demos=0)


def _fit(root: Path, tmp_path: Path, run: Path, callbacks: list) -> TCNModule:
    L.seed_everything(0)
    trainer = L.Trainer(
        accelerator="cpu", max_steps=4, val_check_interval=2, check_val_every_n_epoch=None,
        logger=L.pytorch.loggers.CSVLogger(str(run), name="csv"), callbacks=callbacks,
        enable_checkpointing=any(isinstance(c, ModelCheckpoint) for c in callbacks),
        enable_progress_bar=False, enable_model_summary=False, num_sanity_val_steps=1, log_every_n_steps=1,
    )
    model = TCNModule(**MODEL)
    trainer.fit(model, datamodule=_datamodule(root, tmp_path))
    return model


def test_training_logs_it_and_a_checkpoint_can_monitor_it(make_dataset, tmp_path: Path) -> None:
    root = make_dataset(tmp_path / "data", n_demos=6, num_frames=20)
    run = tmp_path / "run"
    best = ModelCheckpoint(dirpath=run / "ckpt", monitor="val/align_kendall", mode="max",
                           filename="best-{step}", save_top_k=1)
    watched = _fit(root, tmp_path, run, [ValAlignment(), best])
    rows = list(csv.DictReader(open(next(run.glob("csv/*/metrics.csv")))))
    logged = [float(r["val/align_kendall"]) for r in rows if r.get("val/align_kendall")]
    assert len(logged) == 2 and all(-1.0 <= v <= 1.0 for v in logged)  # steps 2 and 4, not the sanity check
    assert best.best_model_path and best.best_model_score == pytest.approx(max(logged))
    # watching draws nothing from the run's random streams: the same training without it, weight for weight
    plain = _fit(root, tmp_path, tmp_path / "plain", [])
    for (name, a), b in zip(watched.state_dict().items(), plain.state_dict().values(), strict=True):
        assert torch.equal(a, b), name

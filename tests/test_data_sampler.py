"""Time-contrastive batches, augmentation and FoldDataModule (with a real Lightning Trainer)."""

from __future__ import annotations

import shutil
import sys
import types
from pathlib import Path

import cv2
import lightning as L
import numpy as np
import pytest
import torch
from conftest import write_tiny_dataset

from foldlab.data import DatasetError, FrameCache, load_dataset
from foldlab.data.augment import Augment
from foldlab.data.datamodule import FoldDataModule
from foldlab.data.sampler import MultiViewBatchSampler, TimeContrastiveDataset, make_loader
from foldlab.errors import FoldlabError

EPS_S = 0.5  # the paper's smallest eps


def loader_for(
    root: Path,
    *,
    demos: int = 3,
    steps: int = 4,
    batches: int = 3,
    seed: int = 0,
    augment: bool = False,
    epoch: int = 0,
    rank: int | None = None,
    fixed: bool = False,
    size: int = 16,
):
    index = load_dataset(root, fps=10)
    ids = index.splits["train"]
    sampler = MultiViewBatchSampler(
        {d: index.demos[d].num_frames for d in ids},
        len(index.cameras),
        demos,
        steps,
        batches,
        seed=seed,
        fixed=fixed,
        rank=rank,
    )
    sampler.set_epoch(epoch)
    dataset = TimeContrastiveDataset(index, FrameCache(index, size), Augment(size) if augment else None)
    return index, make_loader(dataset, sampler)


def test_batch_contract(tiny_dataset: Path) -> None:
    index, loader = loader_for(tiny_dataset, demos=3, steps=4)
    batches = list(loader)
    assert len(batches) == len(loader) == 3
    b = batches[0]
    B = 3 * 4 * 3  # demos x steps x cameras
    assert b["images"].shape == (B, 3, 16, 16) and b["images"].dtype == torch.float32
    assert all(v.is_contiguous() for v in b.values())
    assert 0.0 <= b["images"].min() and b["images"].max() <= 1.0 and b["images"].max() > 0.5
    for key in ("demo", "frame", "camera"):
        assert b[key].shape == (B,) and b[key].dtype == torch.int64
    assert b["time"].dtype == torch.float32
    torch.testing.assert_close(b["time"], b["frame"].float() / 10.0)  # seconds at 10 fps
    ids = list(index.demos)
    length = torch.tensor([index.demos[ids[d]].num_frames - 1 for d in b["demo"].tolist()]).float()
    assert b["position"].dtype == torch.float32  # the frame's place in its demo, 0 first, 1 last
    torch.testing.assert_close(b["position"], b["frame"].float() / length)
    numbers = {index.demo_number(d) for d in index.splits["train"]}
    assert set(b["demo"].tolist()) <= numbers and len(set(b["demo"].tolist())) == 3
    # Images are the cached frames named by (demo, frame, camera).
    cache = loader.dataset.cache
    for i in (0, 7, B - 1):
        frame = cache.frames(ids[b["demo"][i]])[b["camera"][i], b["frame"][i]]
        np.testing.assert_array_equal((b["images"][i].permute(1, 2, 0) * 255).round().byte().numpy(), frame)


def test_every_time_step_has_all_cameras_and_every_anchor_a_positive_and_a_negative(
    tiny_dataset: Path,
) -> None:
    index, loader = loader_for(tiny_dataset, demos=3, steps=4, batches=5)
    V = len(index.cameras)
    for b in loader:
        demo, time, frame, cam = b["demo"], b["time"], b["frame"], b["camera"]
        groups = torch.stack([demo, frame], 1).view(-1, V, 2)
        assert (groups == groups[:, :1]).all()  # consecutive V images: one (demo, time step)
        assert (cam.view(-1, V) == torch.arange(V)).all()  # ... seen by every camera
        for a in range(len(demo)):
            same = (demo == demo[a]) & (torch.arange(len(demo)) != a)
            dt = (time - time[a]).abs()
            assert (same & (dt <= EPS_S)).any(), "anchor without a positive"
            assert (same & (dt > EPS_S)).any(), "anchor without a negative"


def test_single_camera_steps_come_in_positive_pairs(tmp_path: Path) -> None:
    root = write_tiny_dataset(
        tmp_path / "d",
        n_demos=4,
        cameras=("solo",),
        num_frames=12,
        size=16,
        ext="png",
        meta=False,
        progress=False,
    )
    index, loader = loader_for(root, demos=2, steps=6, batches=4)
    for b in loader:
        assert b["images"].shape[0] == 2 * 6
        for a in range(12):
            same = (b["demo"] == b["demo"][a]) & (torch.arange(12) != a)
            assert (same & ((b["frame"] - b["frame"][a]).abs() == 1)).any()
    with pytest.raises(ValueError, match="even"):
        MultiViewBatchSampler({"demo_000": 12}, 1, 2, 5, 1)


def test_batches_are_seeded_by_seed_epoch_and_rank(tiny_dataset: Path) -> None:
    def draw(augment=False, **kw):
        return [b for b in loader_for(tiny_dataset, augment=augment, batches=2, **kw)[1]]

    for x, y in zip(draw(augment=True), draw(augment=True), strict=True):  # augmentation included
        for k in x:
            torch.testing.assert_close(x[k], y[k], rtol=0, atol=0)
    first = draw()

    def frames(batches):
        return [tuple(b["frame"].tolist()) + tuple(b["demo"].tolist()) for b in batches]

    assert frames(draw(epoch=1)) != frames(first)
    assert frames(draw(rank=1)) != frames(first)
    assert frames(draw(seed=5)) != frames(first)
    assert frames(draw(epoch=3, fixed=True)) == frames(first)  # validation ignores the epoch


def test_augmentation_draws_once_per_group() -> None:
    aug = Augment(16)
    images = torch.rand(1, 3, 16, 16).expand(12, 3, 16, 16).contiguous()
    groups = torch.tensor([0, 0, 0, 1, 1, 1, 2, 2, 2, 3, 3, 3])
    out = aug.apply_groups(images, groups, seed=1)
    for g in range(4):
        sel = out[groups == g]
        assert (sel == sel[:1]).all(), "one sequence got different augmentations"
    firsts = out[::3]
    assert all(not torch.equal(firsts[i], firsts[j]) for i in range(4) for j in range(i))
    torch.testing.assert_close(aug.apply_groups(images, groups, seed=1), out, rtol=0, atol=0)
    assert not torch.equal(aug.apply_groups(images, groups, seed=2), out)
    state = torch.random.get_rng_state()
    aug.apply_groups(images, groups, seed=3)
    assert torch.equal(torch.random.get_rng_state(), state)  # training's RNG is left alone


def test_augmented_batch_is_consistent_per_demo_and_camera(tmp_path: Path) -> None:
    # Static scenes: all frames of a camera are the same image, so any difference inside a (demo, camera)
    # sequence of the batch would come from the augmentation.
    root = tmp_path / "static"
    for k in range(4):
        for v in range(2):
            d = root / f"demo_{k}" / f"cam{v}"
            d.mkdir(parents=True)
            img = np.random.default_rng(10 * k + v).integers(0, 255, (16, 16, 3), np.uint8)
            for t in range(10):
                cv2.imwrite(str(d / f"{t:06d}.png"), img)
    index, loader = loader_for(root, demos=3, steps=4, batches=2, augment=True)
    for b in loader:
        imgs = b["images"].view(3, 4, 2, 3, 16, 16)  # demo slot, step, camera
        assert (imgs == imgs[:, :1]).all()
    _, plain = loader_for(root, demos=3, steps=4, batches=2, augment=False)
    first_aug, first_plain = next(iter(loader))["images"], next(iter(plain))["images"]
    assert not torch.equal(first_aug, first_plain)  # the augmentation did change the images


def test_hue_rotation_keeps_luma_and_changes_colour() -> None:
    from foldlab.data.augment import HueRotate

    x = torch.rand(4, 3, 8, 8)
    torch.testing.assert_close(HueRotate(0.0)(x), x)
    torch.manual_seed(0)
    luma = torch.tensor([0.299, 0.587, 0.114]).view(3, 1, 1)
    change = 0.0
    for _ in range(5):
        y = HueRotate(0.5)(x)
        torch.testing.assert_close((y * luma).sum(-3), (x * luma).sum(-3), atol=1e-5, rtol=0)
        change = max(change, float((y - x).abs().max()))
    assert change > 0.1
    with pytest.raises(ValueError, match="hue"):
        HueRotate(0.7)


# ------------------------------------------------------------------------------------------ DataModule


class TinyModel(L.LightningModule):
    """The smallest real LightningModule that consumes the batch contract."""

    def __init__(self) -> None:
        super().__init__()
        self.net = torch.nn.Linear(3, 2)
        self.seen: list[torch.Tensor] = []

    def training_step(self, batch, batch_idx):
        assert batch["images"].ndim == 4 and batch["images"].shape[0] == batch["demo"].shape[0]
        self.seen.append(batch["frame"].clone())
        return self.net(batch["images"].mean(dim=(2, 3))).pow(2).mean()

    def validation_step(self, batch, batch_idx):
        self.log(
            "val_loss",
            self.net(batch["images"].mean(dim=(2, 3))).pow(2).mean(),
            batch_size=len(batch["demo"]),
        )

    def configure_optimizers(self):
        return torch.optim.SGD(self.parameters(), lr=0.01)


def test_datamodule_with_a_trainer_writes_drawn_experts(tiny_dataset: Path, tmp_path: Path) -> None:
    dm = FoldDataModule(
        root=str(tiny_dataset),
        image_size=16,
        demos_per_batch=2,
        steps_per_demo=3,
        batches_per_epoch=2,
        val_batches=1,
        cache_dir=str(tmp_path / "cache"),
    )
    assert dm.hparams.image_size == 16 and dm.hparams.synthesize is None  # save_hyperparameters
    model = TinyModel()
    trainer = L.Trainer(
        max_epochs=2,
        accelerator="cpu",
        devices=1,
        default_root_dir=str(tmp_path / "run"),
        logger=L.pytorch.loggers.CSVLogger(str(tmp_path / "run")),
        enable_checkpointing=False,
        enable_progress_bar=False,
        enable_model_summary=False,
        num_sanity_val_steps=0,
    )
    trainer.fit(model, datamodule=dm)
    assert dm.index is not None and dm.batch_size == 2 * 3 * 3
    assert len(model.seen) == 4 and model.seen[0].shape == (18,)
    assert not torch.equal(
        torch.cat(model.seen[:2]), torch.cat(model.seen[2:])
    )  # set_epoch reached the sampler
    experts = Path(trainer.log_dir) / "experts.txt"
    assert experts.exists() and dm.index.experts[0] in experts.read_text()
    assert (Path(trainer.log_dir) / "splits.json").exists()


def test_datamodule_validation_is_fixed_and_not_augmented(tiny_dataset: Path) -> None:
    dm = FoldDataModule(
        root=str(tiny_dataset),
        image_size=16,
        demos_per_batch=2,
        steps_per_demo=3,
        val_batches=2,
        augment=True,
    )
    dm.setup("fit")
    a, b = list(dm.val_dataloader()), list(dm.val_dataloader())
    for x, y in zip(a, b, strict=True):
        assert torch.equal(x["images"], y["images"])
    assert set(a[0]["demo"].tolist()) <= {dm.index.demo_number(d) for d in dm.index.splits["val"]}
    assert dm.val_dataloader().dataset.augment is None and dm.train_dataloader().dataset.augment is not None


def test_worker_processes_give_the_same_batches(tiny_dataset: Path) -> None:
    dm = FoldDataModule(
        root=str(tiny_dataset),
        image_size=16,
        demos_per_batch=2,
        steps_per_demo=3,
        batches_per_epoch=3,
        num_workers=1,
        augment=True,
    )
    dm.setup("fit")
    in_workers = list(dm.train_dataloader())
    dm.hparams.num_workers = 0
    in_process = list(dm.train_dataloader())
    for x, y in zip(in_workers, in_process, strict=True):
        for k in x:
            assert torch.equal(x[k], y[k]), k


def test_datamodule_missing_root(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, tiny_dataset: Path) -> None:
    with pytest.raises(DatasetError, match="synthesize"):
        FoldDataModule(root=str(tmp_path / "nothing")).setup()
    with pytest.raises(ValueError, match="synthesize"):
        FoldDataModule(root=str(tmp_path / "x"), synthesize="huge")
    # The generator's contract: foldlab.data.synth.generate(root, preset=..., seed=...) -> Path, imported
    # lazily.
    calls = []

    def generate(root, preset="quick", seed=0, **kwargs):
        calls.append((Path(root), preset, seed))
        shutil.copytree(tiny_dataset, root)
        return Path(root)

    monkeypatch.setitem(sys.modules, "foldlab.data.synth", types.SimpleNamespace(generate=generate))
    target = tmp_path / "synth"
    dm = FoldDataModule(root=str(target), image_size=8, synthesize="quick", seed=4)
    dm.setup()
    assert calls == [(target, "quick", 4)] and len(dm.index) == 6


def test_lightning_ddp_keeps_the_sampler(tiny_dataset: Path) -> None:
    """Under DDP Lightning would wrap a custom sampler in its own; a DistributedSampler it leaves alone, so
    every rank keeps drawing its own seeded (seed, rank, epoch) batches."""
    from torch.utils.data import DataLoader

    trainer = L.Trainer(accelerator="cpu", devices=2, strategy="ddp", logger=False, enable_progress_bar=False)
    _, loader = loader_for(tiny_dataset)
    assert trainer._accelerator_connector.is_distributed
    assert not trainer._data_connector._requires_distributed_sampler(loader)
    assert trainer._data_connector._requires_distributed_sampler(DataLoader(list(range(4)), shuffle=True))


def test_sampler_resume_yields_the_rest_of_the_epoch_then_whole_epochs() -> None:
    frames = {"a": 40, "b": 30, "c": 50}

    def specs(sampler: MultiViewBatchSampler) -> list[tuple]:
        return [(s.demos, s.frames.tolist(), s.seed, s.step) for s in sampler]

    straight = MultiViewBatchSampler(frames, 3, 2, 4, batches_per_epoch=5, seed=3)
    straight.set_epoch(2)
    epoch2 = specs(straight)
    # each batch knows its place in training (the camera curriculum reads it), resumed or not
    assert [s[3] for s in epoch2] == [10, 11, 12, 13, 14]
    straight.set_epoch(3)
    epoch3 = specs(straight)

    resumed = MultiViewBatchSampler(frames, 3, 2, 4, batches_per_epoch=5, seed=3)
    resumed.resume(2, 3)
    resumed.set_epoch(2)  # Lightning sets the (restored) epoch again: the resume point survives it
    assert len(resumed) == 5  # the epoch's length is unchanged; only its first batches are dropped
    assert specs(resumed) == epoch2[3:]
    assert specs(resumed) == epoch2  # dropped once: a second pass is the whole epoch
    resumed.resume(2, 1)
    resumed.set_epoch(3)  # a new epoch forgets a resume point of another epoch
    assert specs(resumed) == epoch3
    with pytest.raises(FoldlabError, match=r"batches_done=6.*\[0, 5\]"):
        resumed.resume(0, 6)
    with pytest.raises(FoldlabError, match="epoch=-1"):
        resumed.resume(-1, 0)


class StopAt(L.Callback):
    """Dies when a step starts, as a killed job would (the checkpoints written so far stay)."""

    def __init__(self, step: int) -> None:
        self.step = step

    def on_train_batch_start(self, trainer, pl_module, batch, batch_idx) -> None:
        if trainer.global_step == self.step:
            raise RuntimeError("killed")


@pytest.mark.parametrize("kill_at", [3, 6])  # mid-epoch 0, and mid-epoch 1 (4 batches per epoch)
def test_resumed_fit_sees_the_batches_of_an_uninterrupted_one(
    tiny_dataset: Path, tmp_path: Path, kill_at: int
) -> None:
    from lightning.pytorch.callbacks import ModelCheckpoint

    def fit(run: str, callbacks=(), ckpt_path=None) -> TinyModel:
        L.seed_everything(0)
        dm = FoldDataModule(
            root=str(tiny_dataset),
            image_size=16,
            demos_per_batch=2,
            steps_per_demo=3,
            batches_per_epoch=4,
            val_batches=1,
            augment=True,
        )
        model = TinyModel()
        trainer = L.Trainer(
            max_steps=9,
            accelerator="cpu",
            devices=1,
            default_root_dir=str(tmp_path / run),
            logger=False,
            enable_progress_bar=False,
            enable_model_summary=False,
            num_sanity_val_steps=0,
            val_check_interval=2,
            callbacks=list(callbacks),
        )
        trainer.fit(model, datamodule=dm, ckpt_path=ckpt_path)
        assert trainer.global_step == 9
        return model

    straight = fit("straight")
    every_step = ModelCheckpoint(
        dirpath=tmp_path / "ckpt", every_n_train_steps=1, save_last=True, save_top_k=0
    )
    with pytest.raises(RuntimeError, match="killed"):
        fit("killed", [every_step, StopAt(kill_at)])
    resumed = fit("resumed", ckpt_path=str(tmp_path / "ckpt" / "last.ckpt"))
    assert len(resumed.seen) == 9 - kill_at
    for step, (x, y) in enumerate(zip(straight.seen[kill_at:], resumed.seen, strict=True), start=kill_at):
        assert torch.equal(x, y), f"step {step}: the resumed run drew other frames"
    for p, q in zip(straight.parameters(), resumed.parameters(), strict=True):
        assert torch.equal(p, q)


def test_datamodule_augment_takes_augment_options(tiny_dataset: Path) -> None:
    def first_batch(augment) -> dict:
        dm = FoldDataModule(
            root=str(tiny_dataset),
            image_size=16,
            demos_per_batch=2,
            steps_per_demo=3,
            batches_per_epoch=1,
            augment=augment,
        )
        dm.setup("fit")
        return next(iter(dm.train_dataloader()))

    plain = first_batch(False)
    identity = {"brightness": 0, "contrast": 0, "saturation": 0, "hue": 0, "crop_scale": (1.0, 1.0)}
    assert torch.equal(first_batch(identity)["images"], plain["images"])  # every transform switched off
    brighter = first_batch({**identity, "brightness": 0.5})["images"]
    assert not torch.equal(brighter, plain["images"])
    # Only the brightness changed: per (demo, camera) a brightness factor scales the images (up to clamping).
    ratio = brighter.flatten(1).sum(1) / plain["images"].flatten(1).sum(1)
    assert torch.allclose(ratio.view(2, 3, 3)[:, 0], ratio.view(2, 3, 3)[:, 1], atol=0.05)
    with pytest.raises(FoldlabError, match=r"unknown option\(s\) \['brightnes'\]; accepted: \['brightness'"):
        FoldDataModule(root=str(tiny_dataset), augment={"brightnes": 0.2})
    with pytest.raises(FoldlabError, match="augment='yes': expected true, false or a mapping"):
        FoldDataModule(root=str(tiny_dataset), augment="yes")


def test_ghost_blends_each_training_frame_with_the_video_frame_before_it(tiny_dataset: Path) -> None:
    """Motion blur (``ghost``) reads the real previous frame of the same demo and camera from the cache:
    each image of the batch lies between its own frame and the one before, at one share per sequence; the
    first frame of a video has none before it and is left as it is."""
    import dataclasses

    index = load_dataset(tiny_dataset, fps=10)
    cache = FrameCache(index, 16)
    plain = TimeContrastiveDataset(index, cache)
    aug = Augment(16, brightness=0, contrast=0, saturation=0, hue=0, crop_scale=(1, 1), ghost=0.6)
    ghosted = TimeContrastiveDataset(index, cache, aug)
    ids = index.splits["train"]
    sampler = MultiViewBatchSampler({d: index.demos[d].num_frames for d in ids}, 3, 3, 4, 1, seed=0)
    spec = next(iter(sampler))
    frames = np.asarray(spec.frames).copy()
    frames[0, 0] = 0  # a video's first frame among them
    spec = dataclasses.replace(spec, frames=frames)
    now = plain[spec]["images"].view(3, 4, 3, 3, 16, 16)
    before = plain[dataclasses.replace(spec, frames=np.maximum(frames - 1, 0))]["images"].view(now.shape)
    out = ghosted[spec]["images"].view(now.shape)
    torch.testing.assert_close(out[0, 0], now[0, 0])
    top = (slice(None), slice(None), slice(None), slice(None), slice(0, 6))  # the grey level that moves
    share = ((out - now)[top] / (before - now)[top]).flatten(3)  # (demo, step, camera, pixels)
    share = torch.where((before - now)[top].flatten(3).abs() > 0.02, share, torch.nan)
    for d in range(3):
        for c in range(3):
            s = share[d, :, c][~share[d, :, c].isnan()]
            assert len(s) > 0 and float(s.min()) >= -1e-3 and float(s.max()) <= 0.6 + 1e-3
            torch.testing.assert_close(s, s[:1].expand_as(s), atol=1e-3, rtol=0)  # one share per sequence

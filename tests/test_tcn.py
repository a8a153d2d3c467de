"""TCNModule with a real Lightning Trainer on tiny synthetic multi-camera batches (CPU, 32 px, small_cnn)."""

from __future__ import annotations

import copy
from dataclasses import replace

import lightning as L
import pytest
import torch
from lightning.pytorch.callbacks import Callback, ModelCheckpoint

from foldlab.errors import FoldlabError
from foldlab.miners import Triplets
from foldlab.models import TCN, TCNModule, triplet_margin_loss

SIZE = 32
FPS = 4.0
T = 24  # frames per demo: 6 s
TINY = {
    "backbone": {"name": "small_cnn", "width": 8, "reduction": 4},  # 8 x 8 maps at 32 px
    "fc_dim": 128,
    "conv_channels": (16, 16, 16, 16),
    "embedding_dim": 16,
    "image_size": SIZE,
    "eps_seconds": 0.5,
    "margin": 0.2,
    "lr": 3e-3,
}


def render(demo: int, frame: int, camera: int, g: torch.Generator) -> torch.Tensor:
    """A bright square sliding left to right over the demo; camera 1 sees it mirrored, with another tint."""
    img = torch.full((3, SIZE, SIZE), 0.2 + 0.1 * (demo % 3))
    s = 8
    x = round(frame / (T - 1) * (SIZE - s))
    y = 4 + 3 * (demo % 4)
    if camera == 1:
        x = SIZE - s - x
    img[:, y : y + s, x : x + s] = torch.tensor([0.9, 0.8 - 0.3 * camera, 0.3 + 0.4 * camera])[:, None, None]
    return (img + 0.05 * torch.randn(img.shape, generator=g)).clamp(0, 1)


def make_batches(n: int, seed: int, demos: int = 6, per_batch: int = 2, steps: int = 8) -> list[dict]:
    """Time-contrastive batches as the data layer makes them: demos x time steps x all (2) cameras."""
    g = torch.Generator().manual_seed(seed)
    batches = []
    for _ in range(n):
        chosen = torch.randperm(demos, generator=g)[:per_batch].tolist()
        images, demo, time, frame, camera = [], [], [], [], []
        for k in chosen:
            for f in torch.randperm(T, generator=g)[:steps].tolist():
                for v in (0, 1):
                    images.append(render(k, f, v, g))
                    demo.append(k)
                    frame.append(f)
                    camera.append(v)
                    time.append(f / FPS)
        batches.append(
            {
                "images": torch.stack(images),
                "demo": torch.tensor(demo),
                "time": torch.tensor(time),
                "frame": torch.tensor(frame),
                "camera": torch.tensor(camera),
            }
        )
    return batches


class IterBatches(torch.utils.data.IterableDataset):
    """Batches with no length: the training length is unknown."""

    def __init__(self, batches: list[dict]) -> None:
        self.batches = batches

    def __iter__(self):
        return iter(self.batches)


def loader(batches) -> torch.utils.data.DataLoader:
    return torch.utils.data.DataLoader(batches, batch_size=None, shuffle=False)


def trainer(**kwargs) -> L.Trainer:
    defaults = {
        "accelerator": "cpu",
        "devices": 1,
        "logger": False,
        "enable_checkpointing": False,
        "enable_progress_bar": False,
        "enable_model_summary": False,
        "num_sanity_val_steps": 0,
    }
    defaults.update(kwargs)
    return L.Trainer(**defaults)


@pytest.fixture(scope="module")
def data() -> dict[str, list[dict]]:
    return {"train": make_batches(12, seed=0), "val": make_batches(3, seed=99)}


def test_training_improves_the_validation_metrics(data) -> None:
    L.seed_everything(0)
    model = TCNModule(**TINY)
    t = trainer(max_steps=48, limit_val_batches=3)
    before = t.validate(model, loader(data["val"]), verbose=False)[0]
    t.fit(model, loader(data["train"]), loader(data["val"]))
    logged = dict(t.callback_metrics)
    after = t.validate(model, loader(data["val"]), verbose=False)[0]
    # Seeded on CPU with one thread, so these are stable; seen: loss 0.18 -> 0.09, frac_pos_closer 0.0 ->
    # 0.77.
    assert after["val/loss"] < 0.8 * before["val/loss"], (before, after)
    assert after["val/frac_pos_closer"] > before["val/frac_pos_closer"] + 0.4, (before, after)
    assert after["val/frac_pos_closer"] >= 0.6, after
    for key in ("train/loss", "train/semi_hard_triplets", "train/frac_pos_closer", "train/num_triplets"):
        assert key in logged, key


class Record(Callback):
    def __init__(self) -> None:
        self.progress: list[float] = []
        self.first_step: int | None = None

    def on_train_batch_start(self, trainer, pl_module, batch, batch_idx) -> None:
        if self.first_step is None:
            self.first_step = trainer.global_step

    def on_train_batch_end(self, trainer, pl_module, outputs, batch, batch_idx) -> None:
        self.progress.append(pl_module.miner.progress)  # as set for this step (module hooks run after ours)


def test_curriculum_follows_trainer_progress(data) -> None:
    model = TCNModule(**TINY)
    rec = Record()
    trainer(max_steps=8, callbacks=[rec]).fit(model, loader(data["train"]))
    assert rec.progress == pytest.approx([i / 8 for i in range(8)])
    assert model.miner.difficulty > 0  # the default linear curriculum has left its start


class LearningRates(Callback):
    def __init__(self) -> None:
        self.lrs: list[float] = []

    def on_train_batch_start(self, trainer, pl_module, batch, batch_idx) -> None:
        self.lrs.append(trainer.optimizers[0].param_groups[0]["lr"])


def test_cosine_schedule_warms_up_then_decays_to_zero(data) -> None:
    rec = LearningRates()
    model = TCNModule(**dict(TINY, lr=1e-2), lr_schedule="cosine", lr_warmup=0.25)
    trainer(max_steps=12, callbacks=[rec]).fit(model, loader(data["train"]))
    lrs = rec.lrs
    assert len(lrs) == 12
    assert lrs[:3] == pytest.approx([1e-2 / 3, 2e-2 / 3, 1e-2])  # linear warm-up over 3 of 12 steps
    assert max(lrs) == pytest.approx(1e-2)
    assert all(a >= b for a, b in zip(lrs[2:-1], lrs[3:], strict=True))  # then monotone decay...
    assert lrs[-1] < 0.05 * 1e-2  # ...to about 0 at the last step
    constant = LearningRates()
    trainer(max_steps=3, callbacks=[constant]).fit(TCNModule(**TINY), loader(data["train"]))
    assert constant.lrs == [TINY["lr"]] * 3  # the paper's constant rate stays the default


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"lr_schedule": "step"}, r"lr_schedule must be one of \('constant', 'cosine'\); got 'step'"),
        ({"lr_warmup": 1.0}, r"lr_warmup must be a fraction of training in \[0, 1\); got 1.0"),
    ],
)
def test_bad_lr_schedule_is_a_clear_error(kwargs, match) -> None:
    with pytest.raises(FoldlabError, match=match):
        TCNModule(**TINY, **kwargs)


def test_a_schedule_needs_the_training_length(data) -> None:
    model = TCNModule(**TINY, lr_schedule="cosine")
    with pytest.raises(FoldlabError, match="need the training length; set trainer.max_steps"):
        trainer(max_epochs=-1, max_steps=-1).fit(model, loader(IterBatches(data["train"])))


def _weights_after(steps: int, batches: list[dict]) -> list[torch.Tensor]:
    L.seed_everything(123)
    model = TCNModule(**TINY, miner="random")  # random mining draws from the seeded global RNG too
    trainer(max_steps=steps).fit(model, loader(batches))
    return [p.detach().clone() for p in model.state_dict().values()]


def test_seeded_runs_are_reproducible(data) -> None:
    a = _weights_after(5, data["train"])
    b = _weights_after(5, data["train"])
    assert all(torch.equal(x, y) for x, y in zip(a, b, strict=True))
    L.seed_everything(124)
    other = TCNModule(**TINY).state_dict()
    assert not all(torch.equal(x, y) for x, y in zip(a, other.values(), strict=True))


class Kill(Callback):
    """Dies in the middle of an epoch, as a killed job would."""

    def __init__(self, at_step: int) -> None:
        self.at_step = at_step

    def on_train_batch_start(self, trainer, pl_module, batch, batch_idx) -> None:
        if trainer.global_step == self.at_step:
            raise RuntimeError("killed")


def test_resume_after_a_kill_mid_epoch_ends_at_the_same_step(tmp_path, data) -> None:
    batches = data["train"][:4]  # 4 batches per epoch: step 3 is mid-epoch 0... and 6 is mid-epoch 1
    L.seed_everything(1)
    straight = TCNModule(**TINY)
    t_straight = trainer(max_steps=6)
    t_straight.fit(straight, loader(batches))

    L.seed_everything(1)
    ckpt = ModelCheckpoint(dirpath=tmp_path, every_n_train_steps=1, save_last=True, save_top_k=0)
    with pytest.raises(RuntimeError, match="killed"):
        trainer(max_steps=6, callbacks=[ckpt, Kill(3)], enable_checkpointing=True).fit(
            TCNModule(**TINY), loader(batches)
        )
    last = tmp_path / "last.ckpt"
    assert torch.load(last, weights_only=False)["global_step"] == 3

    rec = Record()
    resumed = TCNModule(**TINY)
    t_resumed = trainer(max_steps=6, callbacks=[rec])
    t_resumed.fit(resumed, loader(batches), ckpt_path=str(last))
    assert rec.first_step == 3  # continued, not restarted
    assert t_resumed.global_step == t_straight.global_step == 6
    # The optimiser state came back too: Adam's step counter counts all 6 steps.
    adam = t_resumed.optimizers[0].state_dict()["state"]
    assert int(next(iter(adam.values()))["step"]) == 6


def test_checkpoint_rebuilds_the_model_alone(tmp_path, data) -> None:
    from foldlab.backbones import SmallCNN

    weights = tmp_path / "backbone.pth"
    torch.save(SmallCNN(width=8).state_dict(), weights)
    cfg = dict(TINY, backbone={"name": "small_cnn", "width": 8, "pretrained": str(weights)})
    model = TCNModule(**cfg)
    t = trainer(max_steps=2)
    t.fit(model, loader(data["train"]))
    path = tmp_path / "model.ckpt"
    t.save_checkpoint(path)
    weights.unlink()  # the original pretrained file is not needed any more
    loaded = TCNModule.load_from_checkpoint(path).eval()
    assert loaded.hparams.image_size == SIZE and loaded.hparams.embedding_dim == 16
    assert loaded.hparams.backbone["pretrained"] is False
    model.eval()
    x = data["val"][0]["images"]
    torch.testing.assert_close(loaded.embed(x), model.embed(x))
    assert model.hparams.backbone["pretrained"] == str(weights)  # the live module keeps its own spec


def test_predict_and_embed(data) -> None:
    model = TCNModule(**TINY).eval()
    batch = data["val"][0]
    out = trainer().predict(model, loader([batch]))[0]
    assert out["embeddings"].shape == (32, 16)
    torch.testing.assert_close(out["embeddings"].norm(dim=1), torch.ones(32))
    assert torch.equal(out["frame"], batch["frame"])
    emb = model.embed(batch["images"])
    assert not emb.requires_grad
    torch.testing.assert_close(emb, out["embeddings"])
    tensor_out = trainer().predict(model, loader([batch["images"]]))[0]
    torch.testing.assert_close(tensor_out, emb)


def test_channels_last_gives_the_same_embeddings(data) -> None:
    torch.manual_seed(0)
    a = TCNModule(**TINY).eval()
    b = TCNModule(**dict(TINY, channels_last=True)).eval()
    b.load_state_dict(a.state_dict())
    x = data["val"][0]["images"]
    torch.testing.assert_close(
        a.embed(x), b.embed(x), atol=2e-4, rtol=1e-3
    )  # soft-argmax amplifies summation-order rounding


def test_triplet_loss_values() -> None:
    emb = torch.tensor([[0.0, 0.0], [1.0, 0.0], [0.0, 2.0], [0.0, 0.5]], requires_grad=True)
    trip = Triplets(torch.tensor([0, 0]), torch.tensor([1, 1]), torch.tensor([2, 3]))
    # d_ap = 1; d_an = 4 -> [1 - 4 + 0.2]_+ = 0; d_an = 0.25 -> 1 - 0.25 + 0.2 = 0.95; mean 0.475.
    loss = triplet_margin_loss(emb, trip, 0.2)
    assert loss.item() == pytest.approx(0.475)
    loss.backward()
    assert emb.grad[2].abs().sum() == 0 and emb.grad[3].abs().sum() > 0
    # a graded margin's triplets carry their own margins, which replace the scalar one
    graded = Triplets(trip.anchor, trip.positive, trip.negative, margin=torch.tensor([3.5, 0.0]))
    # [1 - 4 + 3.5]_+ = 0.5; [1 - 0.25 + 0]_+ = 0.75; mean 0.625
    assert triplet_margin_loss(emb, graded, 0.2).item() == pytest.approx(0.625)
    empty = Triplets(*(torch.zeros(0, dtype=torch.long),) * 3)
    zero = triplet_margin_loss(emb, empty, 0.2)
    assert zero.item() == 0 and zero.requires_grad


def test_bad_batches_and_arguments_are_clear_errors(data) -> None:
    model = TCNModule(**dict(TINY, image_size=64))
    with pytest.raises(ValueError, match="batch images are 32x32 px but the model's image_size is 64"):
        model.training_step(data["val"][0], 0)
    with pytest.raises(KeyError, match=r"lacks \['time'\]"):
        model.training_step({k: v for k, v in data["val"][0].items() if k != "time"}, 0)
    with pytest.raises(ValueError, match="TCNModule: margin must be a finite number > 0; got 0.0"):
        TCNModule(**dict(TINY, margin=0.0))
    with pytest.raises(ValueError, match="images must be"):
        TCN(model.model.backbone, model.model.head)(torch.zeros(2, 1, 32, 32))
    with pytest.raises(KeyError, match="not registered"):
        TCNModule(**dict(TINY, miner="semi_hardd"))
    with pytest.raises(ValueError, match=r"min_negative_seconds must be .* >= eps_seconds \(0.5\)"):
        TCNModule(**dict(TINY, min_negative_seconds=0.25))
    with pytest.raises(ValueError, match=r"TCNModule: graded_margin_seconds must be .* > 0.*got -1"):
        TCNModule(**dict(TINY, graded_margin_seconds=-1))


def test_a_guide_head_trains_on_far_negatives_beside_the_main_one(data) -> None:
    """``guide_negative_seconds``: the embedding is ``[main | guide]``; the main half is mined with the
    paper's negatives, the guide half only with negatives beyond its window, and the loss is their sum."""
    L.seed_everything(0)
    model = TCNModule(**dict(TINY, guide_negative_seconds=2.0))
    d = TINY["embedding_dim"]
    assert model.output_dim == 2 * d
    calls: list[tuple[torch.Tensor, dict, Triplets]] = []
    mine = model.miner.mine

    def spy(embeddings, demo, time, **kw):
        got = mine(embeddings, demo, time, **kw)
        calls.append((embeddings, kw, got))
        return got

    model.miner.mine = spy
    batch = data["train"][0]
    loss = model.training_step(batch, 0)
    (main, main_kw, main_t), (guide, guide_kw, guide_t) = calls[-2:]
    full = model.model.embed(batch["images"])
    torch.testing.assert_close(main, full[:, :d])
    torch.testing.assert_close(guide, full[:, d:])
    assert "min_negative" not in main_kw and guide_kw["min_negative"] == 2.0
    gaps = (batch["time"][guide_t.anchor] - batch["time"][guide_t.negative]).abs()
    assert gaps.numel() > 0 and bool((gaps > 2.0).all())
    both = triplet_margin_loss(main, main_t, 0.2) + triplet_margin_loss(guide, guide_t, 0.2)  # TINY margin
    torch.testing.assert_close(loss, both)
    torch.testing.assert_close(full[:, d:].norm(dim=1), torch.ones(len(full)))  # each half its own unit norm
    t = trainer(max_steps=3, limit_val_batches=2)
    t.fit(model, loader(data["train"]), loader(data["val"]))
    logged = t.validate(model, loader(data["val"]), verbose=False)[0]
    assert {"val/guide_loss", "val/guide_frac_pos_closer", "val/frac_pos_closer"} <= set(logged)
    with pytest.raises(ValueError, match=r"guide_negative_seconds must be .* >= eps_seconds \(0.5\)"):
        TCNModule(**dict(TINY, guide_negative_seconds=0.1))


def test_a_detached_guide_leaves_the_main_head_training_exactly_as_without_it(data) -> None:
    """``guide_detached``: the guide reads the backbone's features without sending its gradient back, and
    its head is drawn on a fork of the generator, so at one seed the backbone and main head of a guided
    model end a training bit for bit where a plain model's do, with augmentation drawing random numbers.
    A shared guide (the default) changes them; the guide head itself trains in both."""

    def noisy(batches) -> torch.utils.data.DataLoader:  # noise from the global generator, as augmentation
        def jitter(b: dict) -> dict:
            return {**b, "images": (b["images"] + 0.05 * torch.randn_like(b["images"])).clamp(0, 1)}

        return torch.utils.data.DataLoader(batches, batch_size=None, shuffle=False, collate_fn=jitter)

    def fit(**options) -> TCNModule:
        L.seed_everything(0)
        model = TCNModule(**dict(TINY, **options))
        guide = None if model.model.guide is None else copy.deepcopy(model.model.guide.state_dict())
        trainer(max_steps=4, limit_val_batches=0).fit(model, noisy(data["train"]))
        if guide is not None:  # the guide head learnt
            assert any(not torch.equal(v, model.model.guide.state_dict()[k]) for k, v in guide.items())
        return model

    def main_part(model: TCNModule) -> dict[str, torch.Tensor]:
        return {k: v for k, v in model.model.state_dict().items() if not k.startswith("guide.")}

    plain, detached = main_part(fit()), main_part(fit(guide_negative_seconds=2.0, guide_detached=True))
    shared = main_part(fit(guide_negative_seconds=2.0))
    subsampled = main_part(fit(guide_negative_seconds=2.0, guide_detached=True, guide_subsample=2))
    assert plain.keys() == detached.keys() == shared.keys() == subsampled.keys()
    assert all(torch.equal(plain[k], detached[k]) and torch.equal(plain[k], subsampled[k]) for k in plain)
    assert not all(torch.equal(plain[k], shared[k]) for k in plain)
    with pytest.raises(ValueError, match="guide_detached: True needs a guide head; set guide_negative_s"):
        TCNModule(**dict(TINY, guide_detached=True))


def test_a_subsampled_guide_trains_on_every_kth_moment_in_turn(data) -> None:
    """``guide_subsample: k``: in training the guide's loss is computed on every k-th moment (demo, time)
    of the batch, with all its cameras, the k-th turning with the step; the main head's on every image.
    Validation mines the guide on every image."""
    L.seed_everything(0)
    model = TCNModule(**dict(TINY, guide_negative_seconds=2.0, guide_detached=True, guide_subsample=2))
    calls: list[tuple[torch.Tensor, torch.Tensor, torch.Tensor]] = []
    mine = model.miner.mine

    def spy(embeddings, demo, time, **kw):
        calls.append((embeddings, demo, time))
        return mine(embeddings, demo, time, **kw)

    def pairs(demo: torch.Tensor, time: torch.Tensor) -> list[tuple[int, float]]:
        return list(zip(demo.tolist(), time.tolist(), strict=True))

    model.miner.mine = spy
    batch = data["train"][0]
    trainer(max_steps=2, limit_val_batches=0).fit(model, loader([batch, batch]))  # one batch, two steps
    seen: set[tuple[int, float]] = set()
    for step in (0, 1):
        (main, demo, time), (guide, gdemo, gtime) = calls[2 * step : 2 * step + 2]
        assert len(main) == len(batch["images"])
        moments = sorted(set(pairs(demo, time)))
        chosen = set(pairs(gdemo, gtime))
        assert chosen == set(moments[step::2])  # every other moment, the other half at the next step
        assert len(guide) == sum(m in chosen for m in pairs(demo, time))  # with all its cameras
        seen |= chosen
    assert seen == set(moments)
    trainer().validate(model, loader([batch]), verbose=False)
    assert len(calls) == 6 and len(calls[-1][0]) == len(batch["images"])
    with pytest.raises(ValueError, match=r"guide_subsample must be an int >= 1"):
        TCNModule(**dict(TINY, guide_negative_seconds=2.0, guide_subsample=0))
    with pytest.raises(ValueError, match=r"guide_subsample: 2 needs a guide head"):
        TCNModule(**dict(TINY, guide_subsample=2))


def test_a_guide_head_can_be_lighter_than_the_main_one(data) -> None:
    """``guide_conv_channels`` / ``guide_fc_dim`` size the guide head alone; its embedding keeps
    ``embedding_dim`` numbers, so the halves stay equal, and a guided model trains with it."""
    L.seed_everything(0)
    model = TCNModule(**dict(TINY, guide_negative_seconds=2.0, guide_detached=True,
                             guide_conv_channels=(8, 8, 8, 8), guide_fc_dim=32))
    head, guide = model.model.head, model.model.guide
    assert [m.out_channels for m in guide.convs if isinstance(m, torch.nn.Conv2d)] == [8, 8, 8, 8]
    assert [m.out_channels for m in head.convs if isinstance(m, torch.nn.Conv2d)] == [16, 16, 16, 16]
    assert (guide.fc1.out_features, head.fc1.out_features) == (32, TINY["fc_dim"])
    out = model.model.embed(data["train"][0]["images"])
    assert out.shape == (len(out), 2 * TINY["embedding_dim"]) and model.output_dim == out.shape[1]
    trainer(max_steps=2, limit_val_batches=0).fit(model, loader(data["train"]))
    with pytest.raises(ValueError, match=r"guide_fc_dim: 32 needs a guide head; set guide_negative_seconds"):
        TCNModule(**dict(TINY, guide_fc_dim=32))
    with pytest.raises(ValueError, match=r"conv_channels must be 4 positive ints"):
        TCNModule(**dict(TINY, guide_negative_seconds=2.0, guide_conv_channels=(8, 8)))


def test_a_pooled_guide_reads_the_features_averaged_over_cells(data) -> None:
    """``guide_pool: k``: the guide half is the guide head applied to the backbone's maps averaged over
    k x k cells (a last partial cell over what it has); the main half reads the full maps, unchanged."""
    L.seed_everything(0)
    model = TCNModule(**dict(TINY, guide_negative_seconds=2.0, guide_detached=True, guide_pool=2)).eval()
    net, images = model.model, data["train"][0]["images"]
    d = TINY["embedding_dim"]
    with torch.no_grad():
        maps = net.backbone(images)
        b, c, h, w = maps.shape
        assert h % 2 == 0 and w % 2 == 0  # by hand below: the means of the 2 x 2 cells
        cells = maps.reshape(b, c, h // 2, 2, w // 2, 2).mean(dim=(3, 5))
        out = net.embed(images)
        torch.testing.assert_close(out[:, d:], net.guide(cells))
        torch.testing.assert_close(out[:, :d], net.head(maps))
        odd = maps[:, :, :5, :5]  # 5 x 5 -> 3 x 3: the last row and column of cells average 2 x 1 and 1 x 1
        pooled = torch.nn.functional.avg_pool2d(odd, 2, ceil_mode=True)
        assert pooled.shape[-2:] == (3, 3)
        torch.testing.assert_close(pooled[:, :, 2, 2], odd[:, :, 4, 4])
        torch.testing.assert_close(pooled[:, :, 0, 2], odd[:, :, :2, 4].mean(-1))
    trainer(max_steps=2, limit_val_batches=0).fit(model.train(), loader(data["train"]))
    with pytest.raises(ValueError, match=r"guide_pool: 2 needs a guide head; set guide_negative_seconds"):
        TCNModule(**dict(TINY, guide_pool=2))
    for bad in (0, 1.5, True):
        with pytest.raises(ValueError, match=r"guide_pool must be an int >= 1"):
            TCNModule(**dict(TINY, guide_negative_seconds=2.0, guide_pool=bad))


def test_a_graded_margin_trains_each_triplet_with_its_own_margin(data) -> None:
    """``graded_margin_seconds``: the mined triplets' margins are ``margin * min(1, |dt| / W)``, and the
    training loss is the hinge with those margins, not the constant one."""
    L.seed_everything(0)
    model = TCNModule(**dict(TINY, margin=0.4, graded_margin_seconds=2.0))
    seen: list[tuple[torch.Tensor, torch.Tensor, torch.Tensor]] = []
    mine = model.miner.mine

    def spy(embeddings, demo, time, **kw):
        got = mine(embeddings, demo, time, **kw)
        seen.append((embeddings, got, (time[got.anchor] - time[got.negative]).abs()))
        return got

    model.miner.mine = spy
    batch = data["train"][0]
    loss = model.training_step(batch, 0)
    embeddings, got, gaps = seen[-1]
    assert len(got) > 0 and got.margin is not None
    torch.testing.assert_close(got.margin, 0.4 * (gaps / 2.0).clamp(max=1.0))
    assert float(got.margin.min()) < 0.4  # some negatives are nearer than 2 s: a smaller margin
    torch.testing.assert_close(loss, triplet_margin_loss(embeddings, got, 123.0))
    assert not torch.allclose(loss, triplet_margin_loss(embeddings, replace(got, margin=None), 0.4))
    t = trainer(max_steps=3, limit_val_batches=2)
    t.fit(model, loader(data["train"]), loader(data["val"]))
    assert all(s[1].margin is not None for s in seen)


def test_a_negative_window_trains_on_far_negatives_and_validates_both_ways(data) -> None:
    """``min_negative_seconds``: every mined negative lies beyond the window, and validation logs the
    paper's ``frac_pos_closer`` (what checkpoints are picked by) beside the window's own, which counts fewer
    (farther) negatives."""
    L.seed_everything(0)
    model = TCNModule(**dict(TINY, min_negative_seconds=2.0))
    seen: list[torch.Tensor] = []
    mine = model.miner.mine

    def spy(embeddings, demo, time, **kw):
        got = mine(embeddings, demo, time, **kw)
        seen.append((time[got.anchor] - time[got.negative]).abs())
        return got

    model.miner.mine = spy
    t = trainer(max_steps=6, limit_val_batches=3)
    t.fit(model, loader(data["train"]), loader(data["val"]))
    gaps = torch.cat(seen)
    assert gaps.numel() > 0 and bool((gaps > 2.0).all()), gaps.min()
    logged = t.validate(model, loader(data["val"]), verbose=False)[0]
    assert 0.0 <= logged["val/frac_pos_closer"] <= logged["val/frac_pos_closer_window"], logged
    # the same weights without the window: the same val/frac_pos_closer (the paper's negatives), no _window
    paper = TCNModule(**TINY)
    paper.load_state_dict(model.state_dict())
    plain = trainer(limit_val_batches=3).validate(paper, loader(data["val"]), verbose=False)[0]
    assert plain["val/frac_pos_closer"] == pytest.approx(logged["val/frac_pos_closer"])
    assert "val/frac_pos_closer_window" not in plain

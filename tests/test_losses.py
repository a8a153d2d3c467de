"""Issue 11.1's label-free training terms (foldlab.models.losses) and their use in TCNModule."""

from __future__ import annotations

import pytest
import torch

from foldlab.errors import FoldlabError
from foldlab.miners.base import Triplets
from foldlab.models.losses import LossTerms, cross_demo_loss, tcc_cycle_loss, weighted_triplet_margin_loss
from foldlab.models.tcn import triplet_margin_loss


def _batch(n_demos: int = 3, steps: int = 6, cams: int = 2) -> dict[str, torch.Tensor]:
    shape = (n_demos, steps, cams)
    demo = torch.arange(n_demos)[:, None, None].expand(shape).reshape(-1)
    time = torch.arange(steps, dtype=torch.float32)[None, :, None].expand(shape).reshape(-1)
    camera = torch.arange(cams)[None, None, :].expand(shape).reshape(-1)
    position = time / max(steps - 1, 1)
    return {"demo": demo, "time": time, "camera": camera, "position": position}


def test_tcc_is_low_for_aligned_demos_and_high_for_unrelated_ones() -> None:
    b = _batch()
    gen = torch.Generator().manual_seed(0)
    t = b["time"] / 5.0
    aligned = torch.stack([torch.cos(2.0 * t), torch.sin(2.0 * t)], 1)  # every demo the same path in time
    aligned = aligned + 0.01 * torch.randn(aligned.shape, generator=gen)
    unrelated = torch.randn(aligned.shape, generator=gen)  # no frame of one demo matches one of another
    low = tcc_cycle_loss(aligned, b["demo"], b["camera"], b["time"], temperature=0.01)
    high = tcc_cycle_loss(unrelated, b["demo"], b["camera"], b["time"], temperature=0.01)
    assert float(low) < 0.5 < float(high)


def test_tcc_has_gradients_and_is_zero_with_one_demo() -> None:
    b = _batch()
    x = torch.randn(len(b["demo"]), 8, requires_grad=True)
    loss = tcc_cycle_loss(x, b["demo"], b["camera"], b["time"])
    loss.backward()
    assert torch.isfinite(loss) and x.grad is not None and float(x.grad.abs().sum()) > 0
    one = _batch(n_demos=1)
    y = torch.randn(len(one["demo"]), 8, requires_grad=True)
    zero = tcc_cycle_loss(y, one["demo"], one["camera"], one["time"])
    assert (
        float(zero.detach()) == 0.0 and zero.requires_grad
    )  # connected to the graph (DDP sees every parameter)


def test_cross_view_weight_one_is_the_plain_triplet_loss_and_weights_other_cameras() -> None:
    b = _batch(n_demos=1, steps=3, cams=2)  # batch order (step, camera): index = 2 * step + camera
    x = torch.randn(6, 4, generator=torch.Generator().manual_seed(1))
    trip = Triplets(anchor=torch.tensor([0, 0]), positive=torch.tensor([1, 2]), negative=torch.tensor([4, 5]))
    plain = triplet_margin_loss(x, trip, 5.0)
    torch.testing.assert_close(weighted_triplet_margin_loss(x, trip, 5.0, b["camera"], 1.0), plain)
    # positive 1 is in the other camera (weight 3), positive 2 in the anchor's own (weight 1)
    hinge = [
        torch.relu((x[0] - x[p]).pow(2).sum() - (x[0] - x[n]).pow(2).sum() + 5.0) for p, n in ((1, 4), (2, 5))
    ]
    expected = (3.0 * hinge[0] + hinge[1]) / 4.0
    torch.testing.assert_close(weighted_triplet_margin_loss(x, trip, 5.0, b["camera"], 3.0), expected)


def test_loss_terms_spec() -> None:
    assert not LossTerms.from_spec(None).active and not LossTerms.from_spec({}).active
    terms = LossTerms.from_spec({"tcc": {"weight": 0.5}, "cross_view_weight": 2})
    assert (
        terms.active and terms.tcc is not None and terms.tcc.weight == 0.5 and terms.cross_view_weight == 2.0
    )
    with pytest.raises(FoldlabError, match="unknown term"):
        LossTerms.from_spec({"tcc_weight": 1.0})
    with pytest.raises(FoldlabError, match="tcc: unknown option"):
        LossTerms.from_spec({"tcc": {"temp": 1.0}})
    cross = LossTerms.from_spec({"cross_demo": {"gap": 0.4}}).cross_demo
    assert cross is not None and cross.gap == 0.4 and cross.weight == 1.0
    assert LossTerms.from_spec({"cross_demo": True}).cross_demo == type(cross)()
    ramped = LossTerms.from_spec({"cross_demo": {"weight": 0.2, "warmup": 0.5}}).cross_demo
    assert ramped is not None and [ramped.scale(p) for p in (0.0, 0.25, 0.5, 1.0)] == pytest.approx(
        [0.0, 0.1, 0.2, 0.2]
    )  # from 0 to the full weight over the first half of the run, then the full weight
    assert cross.scale(0.0) == 1.0  # no warm-up: the full weight from step 0
    for bad, match in (({"gap": 0}, "gap in"), ({"gap": 1.5}, "gap in"), ({"weight": -1}, "weight >= 0"),
                       ({"margin": 1}, "unknown option"), (0.5, "expected a mapping"),
                       ({"warmup": 2}, "warmup in")):
        with pytest.raises(FoldlabError, match=match):
            LossTerms.from_spec({"cross_demo": bad})


def test_cross_demo_penalises_an_early_frame_next_to_another_demos_late_one() -> None:
    """Two demos whose frames lie on their own paths (tight within a moment, every moment apart): nothing to
    penalise. Move demo 1's last moment next to demo 0's first: the hinge of those pairs, and only theirs."""
    b = _batch(n_demos=2, steps=6, cams=2)  # positions 0, 0.2, ..., 1; eps 0.5 s: positives = other camera
    t = b["time"]
    x = torch.stack([10.0 * t, 1000.0 * b["demo"].float()], 1)  # demos far apart, moments 10 apart
    args = (b["demo"], b["time"], b["position"], 0.5, 1.0)
    assert float(cross_demo_loss(x, *args)) == 0.0
    y = x.clone()
    late, first = (b["demo"] == 1) & (t == 5), (b["demo"] == 0) & (t == 0)
    y[late] = x[first] + torch.tensor([0.1, 0.0])  # demo 1's last moment looks almost like demo 0's first
    y.requires_grad_(True)
    loss = cross_demo_loss(y, *args)
    # each violated pair: d(a, p*) = 0 (the two cameras alike), d(a, n) = 0.01, margin 1
    assert float(loss.detach()) == pytest.approx(0.99)
    loss.backward()
    moved = y.grad.abs().sum(1) > 0
    assert bool((moved == (late | first)).all())  # the two images of each of the two moments, no others
    # a smaller gap makes more pairs negatives, all satisfied: the same violated pairs, the same mean
    assert float(cross_demo_loss(y, *args, 0.2).detach()) == pytest.approx(0.99)
    one = b["demo"] == 0  # one demo: no other demo's frames, no term
    assert float(cross_demo_loss(y[one], b["demo"][one], t[one], b["position"][one], 0.5, 1.0)) == 0.0


def test_cross_demo_needs_the_batch_position() -> None:
    from foldlab.models.tcn import TCNModule

    m = TCNModule(conv_channels=(8, 8, 8, 8), fc_dim=16, embedding_dim=8, loss_terms={"cross_demo": {}})
    b = _batch(n_demos=2, steps=4, cams=2)
    del b["position"]
    b["images"] = torch.rand(len(b["demo"]), 3, 64, 64)
    m.log = lambda *a, **k: None
    with pytest.raises(FoldlabError, match="position"):
        m._step(b, "train")


def test_tcn_module_trains_a_step_with_the_terms() -> None:
    from foldlab.models.tcn import TCNModule

    m = TCNModule(
        conv_channels=(8, 8, 8, 8),
        fc_dim=16,
        embedding_dim=8,
        eps_seconds=1.0,
        loss_terms={"tcc": {"weight": 1.0}, "cross_view_weight": 2.0, "cross_demo": {"weight": 1.0}},
    )
    b = _batch(n_demos=2, steps=4, cams=2)
    b["images"] = torch.rand(len(b["demo"]), 3, 64, 64)
    m.log = lambda *a, **k: None  # no trainer attached
    loss = m._step(b, "train")
    loss.backward()
    assert torch.isfinite(loss) and any(p.grad is not None for p in m.parameters())


def test_tcc_classification_penalises_a_collapsed_embedding_which_regression_rewards() -> None:
    b = _batch(n_demos=4, steps=8, cams=3)
    gen = torch.Generator().manual_seed(2)
    scattered = torch.nn.functional.normalize(torch.randn(len(b["demo"]), 16, generator=gen), dim=1)
    collapsed = scattered[:1].expand_as(scattered) + 1e-4 * torch.randn(scattered.shape, generator=gen)
    args = (b["demo"], b["camera"], b["time"])
    cls = {
        n: float(tcc_cycle_loss(x, *args)) for n, x in (("scattered", scattered), ("collapsed", collapsed))
    }
    reg = {
        n: float(tcc_cycle_loss(x, *args, variant="regression"))
        for n, x in (("scattered", scattered), ("collapsed", collapsed))
    }
    assert cls["collapsed"] > cls["scattered"]  # the default cannot lower its loss by collapsing
    assert reg["collapsed"] < reg["scattered"]  # why it is not the default (a screening run collapsed)
    with pytest.raises(FoldlabError, match="variant"):
        LossTerms.from_spec({"tcc": {"variant": "contrastive"}})


def test_cross_demo_warmup_follows_the_run() -> None:
    """With a warm-up, the term's weight is read from the run's progress (the miner's curriculum's): at the
    start the loss is the plain one, halfway through a warm-up of the whole run half the term is added."""
    from foldlab.models.tcn import TCNModule

    m = TCNModule(conv_channels=(8, 8, 8, 8), fc_dim=16, embedding_dim=8, eps_seconds=1.0,
                  loss_terms={"cross_demo": {"weight": 1.0, "warmup": 1.0}})
    b = _batch(n_demos=2, steps=4, cams=2)
    b["images"] = torch.rand(len(b["demo"]), 3, 64, 64, generator=torch.Generator().manual_seed(3))
    logged: dict[str, float] = {}
    m.log = lambda key, value, **k: logged.__setitem__(key, float(value))
    m.eval()  # no dropout or batch statistics between the calls
    full = float(m._step(b, "val"))  # validation: the full weight
    term = logged["val/cross_demo_loss"]
    assert term > 0.01  # an untrained model: other demos' far frames lie within the margin
    plain = full - term
    for progress, share in ((0.0, 0.0), (0.5, 0.5)):
        m._progress = lambda p=progress: p
        assert float(m._step(b, "train")) == pytest.approx(plain + share * term, rel=1e-5)


def _guided_grads(loss_terms: dict | None, **extra) -> dict[str, torch.Tensor]:
    from foldlab.models.tcn import TCNModule

    torch.manual_seed(0)
    m = TCNModule(conv_channels=(8, 8, 8, 8), fc_dim=16, embedding_dim=8, eps_seconds=1.0,
                  guide_negative_seconds=2.0, guide_detached=True, loss_terms=loss_terms, **extra)
    b = _batch(n_demos=2, steps=4, cams=2)
    b["images"] = torch.rand(len(b["demo"]), 3, 64, 64, generator=torch.Generator().manual_seed(3))
    m.log = lambda *a, **k: None
    m.eval()  # no dropout: the two modules' steps differ only by the term
    m._step(b, "val").backward()
    return {n: p.grad.clone() for n, p in m.named_parameters() if p.grad is not None}


@pytest.mark.parametrize("subsample", [1, 2])
def test_cross_demo_on_a_detached_guide_trains_the_guide_head_alone(subsample: int) -> None:
    """``head: guide`` puts the term on the guide's half: with a detached guide, the backbone and the main
    head get exactly the gradients they get without the term, and the guide head's change."""
    plain = _guided_grads(None, guide_subsample=subsample)
    on_guide = _guided_grads({"cross_demo": {"weight": 1.0, "head": "guide"}}, guide_subsample=subsample)
    assert plain.keys() == on_guide.keys()
    guide = [n for n in plain if n.startswith("model.guide.")]
    rest = [n for n in plain if not n.startswith("model.guide.")]
    assert guide and rest
    for n in rest:
        assert torch.equal(plain[n], on_guide[n]), n
    assert any(not torch.allclose(plain[n], on_guide[n]) for n in guide)
    on_main = _guided_grads({"cross_demo": {"weight": 1.0}}, guide_subsample=subsample)  # the default head
    assert any(not torch.equal(plain[n], on_main[n]) for n in rest)


def test_cross_demo_on_the_guide_needs_a_guide_head() -> None:
    from foldlab.models.tcn import TCNModule

    with pytest.raises(FoldlabError, match="guide_negative_seconds"):
        TCNModule(conv_channels=(8, 8, 8, 8), fc_dim=16, embedding_dim=8,
                  loss_terms={"cross_demo": {"head": "guide"}})
    with pytest.raises(FoldlabError, match="main, guide"):
        LossTerms.from_spec({"cross_demo": {"head": "both"}})

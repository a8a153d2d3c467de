"""Miners against a brute-force Python reference, the pinned semi-hard semantics, and a plugin miner."""

from __future__ import annotations

import itertools
import math
import textwrap

import pytest
import torch

from foldlab.miners import TIME_TOLERANCE, BatchHardMiner, RandomMiner, SemiHardMiner, pairwise_sq_distances
from foldlab.plugins import load_plugins
from foldlab.registry import MINERS

# -- brute-force reference (plain Python, one anchor at a time) -------------------------------------


def ref_sets(demo: list[int], time: list[float], eps: float) -> tuple[list[list[int]], list[list[int]]]:
    n = len(demo)
    pos = [
        [
            j
            for j in range(n)
            if j != a and demo[j] == demo[a] and abs(time[j] - time[a]) <= eps + TIME_TOLERANCE
        ]
        for a in range(n)
    ]
    neg = [
        [j for j in range(n) if demo[j] == demo[a] and abs(time[j] - time[a]) > eps + TIME_TOLERANCE]
        for a in range(n)
    ]
    return pos, neg


def ref_dist(emb: list[list[float]]) -> list[list[float]]:
    return [[sum((x - y) ** 2 for x, y in zip(u, v, strict=True)) for v in emb] for u in emb]


def ref_hardest_pos(d: list[list[float]], a: int, P: list[int]) -> int:
    return min(P, key=lambda j: (-d[a][j], j))  # farthest; lowest index on ties


def ref_nearest(d: list[list[float]], a: int, cands: list[int]) -> int:
    return min(cands, key=lambda j: (d[a][j], j))


def ref_semi_hard(d, pos, neg, margin, difficulty=0.0, fallback="skip", positives="hardest"):
    """``margin``: a number, or a function (anchor, negative) -> that pair's margin (a graded margin)."""
    m = margin if callable(margin) else lambda a, n: margin
    out = []
    for a in range(len(d)):
        if not pos[a] or not neg[a]:
            continue
        for p in sorted(pos[a]) if positives == "all" else [ref_hardest_pos(d, a, pos[a])]:
            dap = d[a][p]
            window = [n for n in neg[a] if dap - difficulty * m(a, n) < d[a][n] < dap + m(a, n)]
            if window:
                out.append((a, p, ref_nearest(d, a, window)))
            elif fallback == "hardest":
                out.append((a, p, ref_nearest(d, a, neg[a])))
    return out


def ref_batch_hard(d, pos, neg):
    return [
        (a, ref_hardest_pos(d, a, pos[a]), ref_nearest(d, a, neg[a]))
        for a in range(len(d))
        if pos[a] and neg[a]
    ]


def ref_metrics(d, pos, neg, margin):
    m = margin if callable(margin) else lambda a, n: margin
    semi, closer, valid = 0, 0, 0
    for a in range(len(d)):
        if not pos[a] or not neg[a]:
            continue
        valid += 1
        dap = d[a][ref_hardest_pos(d, a, pos[a])]
        semi += sum(dap < d[a][n] < dap + m(a, n) for n in neg[a])
        closer += dap < min(d[a][n] for n in neg[a])
    return {
        "semi_hard_triplets": semi,
        "frac_pos_closer": closer / valid if valid else 0.0,
        "num_anchors": valid,
    }


def as_list(t) -> list[tuple[int, int, int]]:
    return list(zip(t.anchor.tolist(), t.positive.tolist(), t.negative.tolist(), strict=True))


def random_case(seed: int):
    """Integer embeddings (exact squared distances, many ties) and half-second times (|dt| == eps happens).

    Demo sizes vary so that some demos have one frame (no positive) or one time step (no negative).
    """
    g = torch.Generator().manual_seed(seed)
    sizes = torch.randint(1, 8, (int(torch.randint(1, 4, (1,), generator=g)),), generator=g).tolist()
    demo = torch.tensor(list(itertools.chain.from_iterable([k] * s for k, s in enumerate(sizes))))
    b = demo.numel()
    time = torch.randint(0, 6, (b,), generator=g).float() * 0.5
    if seed % 5 == 0:  # a demo whose frames all share one time: positives but no negative
        time[demo == 0] = 1.0
    emb = torch.randint(0, 3, (b, int(torch.randint(1, 4, (1,), generator=g))), generator=g).float()
    return emb, demo, time


CASES = list(range(60))


@pytest.mark.parametrize("seed", CASES)
def test_semi_hard_matches_brute_force(seed: int) -> None:
    emb, demo, time = random_case(seed)
    eps, margin = 1.0, 2.0  # integer distances: d == d_ap and d == d_ap + margin both occur
    d = ref_dist(emb.tolist())
    pos, neg = ref_sets(demo.tolist(), time.tolist(), eps)
    for fallback in ("skip", "hardest"):
        got = SemiHardMiner(fallback=fallback).mine(emb, demo, time, eps=eps, margin=margin)
        assert as_list(got) == ref_semi_hard(d, pos, neg, margin, fallback=fallback)
        want = ref_metrics(d, pos, neg, margin)
        for key, value in want.items():
            assert got.metrics[key].item() == pytest.approx(value), key
        assert got.metrics["num_triplets"].item() == len(got)


@pytest.mark.parametrize("seed", CASES[:20])
def test_semi_hard_curriculum_matches_brute_force(seed: int) -> None:
    emb, demo, time = random_case(seed)
    miner = SemiHardMiner(difficulty_start=0.0, difficulty_end=0.5, warmup=0.0)
    miner.set_progress(1.0)
    d = ref_dist(emb.tolist())
    pos, neg = ref_sets(demo.tolist(), time.tolist(), 1.0)
    got = miner.mine(emb, demo, time, eps=1.0, margin=2.0)
    assert as_list(got) == ref_semi_hard(d, pos, neg, 2.0, difficulty=0.5)


@pytest.mark.parametrize("seed", CASES[:30])
def test_semi_hard_all_positives_matches_brute_force(seed: int) -> None:
    emb, demo, time = random_case(seed)
    d = ref_dist(emb.tolist())
    pos, neg = ref_sets(demo.tolist(), time.tolist(), 1.0)
    for fallback, difficulty in (("skip", 0.0), ("hardest", 0.0), ("skip", 0.5)):
        miner = SemiHardMiner(positives="all", fallback=fallback, difficulty_end=difficulty, warmup=0.0)
        miner.set_progress(1.0)
        got = miner.mine(emb, demo, time, eps=1.0, margin=2.0)
        assert as_list(got) == ref_semi_hard(d, pos, neg, 2.0, difficulty, fallback, positives="all")
        # the metrics do not depend on which triplets are mined
        assert got.metrics["frac_pos_closer"].item() == pytest.approx(
            ref_metrics(d, pos, neg, 2.0)["frac_pos_closer"]
        )


@pytest.mark.parametrize("seed", CASES[:30])
def test_batch_hard_matches_brute_force(seed: int) -> None:
    emb, demo, time = random_case(seed)
    d = ref_dist(emb.tolist())
    pos, neg = ref_sets(demo.tolist(), time.tolist(), 1.0)
    got = BatchHardMiner().mine(emb, demo, time, eps=1.0, margin=2.0)
    assert as_list(got) == ref_batch_hard(d, pos, neg)
    assert got.metrics["frac_pos_closer"].item() == pytest.approx(
        ref_metrics(d, pos, neg, 2.0)["frac_pos_closer"]
    )


def test_real_valued_embeddings_match_reference() -> None:
    # Beyond integer cases: random float embeddings, one larger batch, reference on the same float32
    # distances.
    g = torch.Generator().manual_seed(7)
    demo = torch.arange(48) // 16
    time = (torch.arange(48) % 16 // 2).float() * 0.4
    emb = torch.nn.functional.normalize(torch.randn(48, 8, generator=g), dim=1)
    d = pairwise_sq_distances(emb).tolist()
    pos, neg = ref_sets(demo.tolist(), time.tolist(), 0.8)
    got = SemiHardMiner().mine(emb, demo, time, eps=0.8, margin=0.2)
    assert as_list(got) == ref_semi_hard(d, pos, neg, 0.2)
    assert len(got) > 0


def line_batch(xs: list[float], times: list[float]):
    """1-D embeddings at positions xs (d = (x_i - x_j)^2, exact for these binary fractions), one demo."""
    return torch.tensor(xs)[:, None], torch.zeros(len(xs), dtype=torch.long), torch.tensor(times)


def test_semi_hard_semantics_are_strict_and_ties_go_to_lowest_index() -> None:
    # anchor 0 at x=0; positive at x=1 (d_ap = 1); margin 1.25 -> semi-hard iff 1 < d < 2.25.
    #   idx 2: x=-1    d=1      == d_ap         -> not semi-hard (strict lower bound)
    #   idx 3: x=1.5   d=2.25   == d_ap+margin  -> not semi-hard (strict upper bound)
    #   idx 4: x=1.25  d=1.5625 semi-hard
    #   idx 5: x=-1.25 d=1.5625 semi-hard, tie with idx 4 -> idx 4 wins
    #   idx 6: x=3     d=9      easy
    emb, demo, time = line_batch([0.0, 1.0, -1.0, 1.5, 1.25, -1.25, 3.0], [0, 0.5, 5, 5, 5, 5, 5])
    got = SemiHardMiner().mine(emb, demo, time, eps=1.0, margin=1.25)
    by_anchor = {a: (p, n) for a, p, n in as_list(got)}
    assert by_anchor[0] == (1, 4)
    # Only idx 4 and 5 are semi-hard for anchor 0 (the metric counts them).
    d = ref_dist(emb.tolist())
    pos, neg = ref_sets(demo.tolist(), time.tolist(), 1.0)
    assert sum(1 < d[0][n] < 2.25 for n in neg[0]) == 2


def test_semi_hard_skips_or_falls_back_when_no_semi_hard_negative() -> None:
    # anchor 0: positive at d=1, negatives at d=0.25 (hard) and d=16 (easy): none semi-hard for margin 0.5.
    emb, demo, time = line_batch([0.0, 1.0, 0.5, 4.0], [0, 0.5, 5, 5])
    skip = {a: (p, n) for a, p, n in as_list(SemiHardMiner().mine(emb, demo, time, eps=1.0, margin=0.5))}
    assert 0 not in skip
    hard = {
        a: (p, n)
        for a, p, n in as_list(SemiHardMiner(fallback="hardest").mine(emb, demo, time, eps=1.0, margin=0.5))
    }
    assert hard[0] == (1, 2)  # the nearest negative


def test_anchors_without_positive_or_negative_are_never_mined() -> None:
    # demo 0: one frame (no positive). demo 1: two frames at the same time (no negative). demo 2: normal.
    emb = torch.tensor([[0.0], [1.0], [2.0], [0.0], [0.1], [1.0]])
    demo = torch.tensor([0, 1, 1, 2, 2, 2])
    time = torch.tensor([0.0, 3.0, 3.0, 0.0, 0.5, 9.0])
    for miner in (SemiHardMiner(fallback="hardest"), BatchHardMiner(), RandomMiner(seed=0)):
        got = miner.mine(emb, demo, time, eps=1.0, margin=0.2)
        assert set(got.anchor.tolist()) <= {3, 4}, miner
        assert got.metrics["num_anchors"].item() == 2
    empty = SemiHardMiner().mine(emb[:3], demo[:3], time[:3], eps=1.0, margin=0.2)
    assert len(empty) == 0 and empty.metrics["frac_pos_closer"].item() == 0.0


def test_other_demos_are_neither_positive_nor_negative() -> None:
    # Frames of demo 1 are nearest to anchor 0, yet must never be chosen for it.
    emb = torch.tensor([[0.0], [1.0], [3.0], [0.1], [0.2]])
    demo = torch.tensor([0, 0, 0, 1, 1])
    time = torch.tensor([0.0, 0.5, 9.0, 0.0, 9.0])
    for miner in (SemiHardMiner(fallback="hardest"), BatchHardMiner(), RandomMiner(seed=1)):
        for a, p, n in as_list(miner.mine(emb, demo, time, eps=1.0, margin=100.0)):
            assert demo[a] == demo[p] == demo[n]


def test_eps_boundary_is_inclusive_despite_float32_rounding() -> None:
    fps = 30.0
    frames = torch.tensor([0, 15, 16, 45])  # 15 / 30 = 0.5 s exactly at eps
    time = (frames.float() / fps) + 100.0  # a large offset rounds in float32
    emb = torch.tensor([[0.0], [1.0], [2.0], [5.0]])
    got = BatchHardMiner().mine(emb, torch.zeros(4, dtype=torch.long), time, eps=0.5, margin=0.2)
    assert dict(zip(got.anchor.tolist(), got.positive.tolist(), strict=True))[0] == 1
    assert dict(zip(got.anchor.tolist(), got.negative.tolist(), strict=True))[0] == 2


@pytest.mark.parametrize("seed", CASES[:20])
def test_a_negative_window_leaves_the_frames_between_eps_and_it_out(seed: int) -> None:
    """``min_negative``: positives are unchanged, negatives are only the frames beyond it, and the mined
    triplets and metrics are the brute-force reference's over those sets (frames in between: neither)."""
    emb, demo, time = random_case(seed)
    d = ref_dist(emb.tolist())
    pos, _ = ref_sets(demo.tolist(), time.tolist(), 0.5)
    _, neg = ref_sets(demo.tolist(), time.tolist(), 1.0)
    got = SemiHardMiner(fallback="hardest").mine(emb, demo, time, eps=0.5, margin=1.0, min_negative=1.0)
    assert sorted(as_list(got)) == sorted(ref_semi_hard(d, pos, neg, 1.0, fallback="hardest"))
    want = ref_metrics(d, pos, neg, 1.0)["frac_pos_closer"]
    assert got.metrics["frac_pos_closer"].item() == pytest.approx(want)
    assert all(abs(time[a] - time[n]) > 1.0 for a, _, n in as_list(got))
    same = SemiHardMiner(fallback="hardest").mine(emb, demo, time, eps=0.5, margin=1.0, min_negative=0.5)
    plain = SemiHardMiner(fallback="hardest").mine(emb, demo, time, eps=0.5, margin=1.0)
    assert as_list(same) == as_list(plain)  # a window equal to eps is the paper's negatives


@pytest.mark.parametrize("seed", CASES[:20])
def test_a_graded_margin_asks_negatives_near_in_time_for_less(seed: int) -> None:
    """``graded_margin``: (anchor, negative) has the margin ``margin * min(1, |dt| / graded_margin)``; the
    miner selects with it (any curriculum, either positives rule) as the brute-force reference does, and the
    triplets carry each one's margin for the loss."""
    emb, demo, time = random_case(seed)
    d = ref_dist(emb.tolist())
    pos, neg = ref_sets(demo.tolist(), time.tolist(), 0.5)
    t = time.tolist()

    def graded(a: int, n: int) -> float:
        return 2.0 * min(1.0, abs(t[a] - t[n]) / 2.0)

    for positives, difficulty in (("hardest", 0.0), ("all", 0.5)):
        miner = SemiHardMiner(fallback="hardest", positives=positives, schedule="constant",
                              difficulty_start=difficulty)
        got = miner.mine(emb, demo, time, eps=0.5, margin=2.0, graded_margin=2.0)
        want = ref_semi_hard(d, pos, neg, graded, difficulty, fallback="hardest", positives=positives)
        assert sorted(as_list(got)) == sorted(want)
        expected = [graded(a, n) for a, _, n in as_list(got)]
        assert got.margin is not None and got.margin.tolist() == pytest.approx(expected)
        semi = ref_metrics(d, pos, neg, graded)["semi_hard_triplets"]
        assert got.metrics["semi_hard_triplets"].item() == semi
    # a graded margin no longer than eps gives every negative (|dt| > eps) the full margin: the paper's
    full = SemiHardMiner().mine(emb, demo, time, eps=0.5, margin=2.0, graded_margin=0.5)
    plain = SemiHardMiner().mine(emb, demo, time, eps=0.5, margin=2.0)
    assert as_list(full) == as_list(plain) and plain.margin is None
    assert bool((full.margin == 2.0).all())


def test_random_miner_draws_valid_triplets_reproducibly() -> None:
    emb, demo, time = random_case(3)
    pos, neg = ref_sets(demo.tolist(), time.tolist(), 1.0)
    a1 = RandomMiner(seed=5).mine(emb, demo, time, eps=1.0, margin=0.2)
    a2 = RandomMiner(seed=5).mine(emb, demo, time, eps=1.0, margin=0.2)
    assert as_list(a1) == as_list(a2)
    assert sorted(a1.anchor.tolist()) == [a for a in range(len(pos)) if pos[a] and neg[a]]
    for a, p, n in as_list(a1):
        assert p in pos[a] and n in neg[a]
    # It really is random: over many draws an anchor with several negatives gets more than one of them.
    demo0 = torch.zeros(10, dtype=torch.long)
    t0 = torch.arange(10).float()
    miner = RandomMiner(seed=0)
    seen = {
        miner.mine(torch.randn(10, 4), demo0, t0, eps=1.0, margin=0.2).negative[0].item() for _ in range(30)
    }
    assert len(seen) > 3


def test_curriculum_schedule() -> None:
    m = SemiHardMiner(schedule="linear", difficulty_start=0.0, difficulty_end=0.5, warmup=0.2)
    values = []
    for p in (0.0, 0.2, 0.6, 1.0, 1.5):
        m.set_progress(p)
        values.append(m.difficulty)
    assert values == pytest.approx([0.0, 0.0, 0.25, 0.5, 0.5])
    c = SemiHardMiner(schedule="cosine", warmup=0.0)
    c.set_progress(0.5)
    assert c.difficulty == pytest.approx(0.25)
    c.set_progress(0.25)
    assert c.difficulty == pytest.approx(0.5 * 0.5 * (1 - math.cos(math.pi * 0.25)))
    k = SemiHardMiner(schedule="constant", difficulty_start=0.3)
    k.set_progress(1.0)
    assert k.difficulty == 0.3
    assert m.mine(
        torch.randn(4, 2), torch.zeros(4, dtype=torch.long), torch.arange(4.0), eps=1.0, margin=0.2
    ).metrics["difficulty"].item() == pytest.approx(0.5)


def test_curriculum_admits_harder_negatives_later() -> None:
    # anchor 0: positive d=1; negative idx 2 at d=0.9025 (x=0.95) is closer than the positive: hard.
    emb, demo, time = line_batch([0.0, 1.0, 0.95, 1.2], [0, 0.5, 5, 5])
    m = SemiHardMiner(difficulty_start=0.0, difficulty_end=1.0, warmup=0.0)
    m.set_progress(0.0)
    early = {a: n for a, _, n in as_list(m.mine(emb, demo, time, eps=1.0, margin=0.5))}
    m.set_progress(1.0)
    late = {a: n for a, _, n in as_list(m.mine(emb, demo, time, eps=1.0, margin=0.5))}
    assert early[0] == 3 and late[0] == 2


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"fallback": "nearest"}, "fallback must be one of"),
        ({"schedule": "exp"}, "schedule must be one of"),
        ({"difficulty_end": 2.0}, "difficulty_end must be in"),
        ({"warmup": 1.0}, "warmup must be in"),
        ({"positives": "nearest"}, "positives must be one of"),
    ],
)
def test_bad_options_are_clear_errors(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        SemiHardMiner(**kwargs)


def test_bad_inputs_are_clear_errors() -> None:
    m = SemiHardMiner()
    with pytest.raises(ValueError, match=r"embeddings must be \(B, d\)"):
        m.mine(torch.zeros(4), torch.zeros(4), torch.zeros(4), eps=1.0, margin=0.2)
    with pytest.raises(ValueError, match="time must be"):
        m.mine(torch.zeros(4, 2), torch.zeros(4), torch.zeros(3), eps=1.0, margin=0.2)
    with pytest.raises(ValueError, match="margin must be"):
        m.mine(torch.zeros(4, 2), torch.zeros(4), torch.zeros(4), eps=1.0, margin=0.0)
    with pytest.raises(ValueError, match=r"min_negative must be a finite number of seconds >= eps \(1.0\)"):
        m.mine(torch.zeros(4, 2), torch.zeros(4), torch.zeros(4), eps=1.0, margin=0.2, min_negative=0.5)
    with pytest.raises(ValueError, match=r"graded_margin must be a finite number of seconds > 0.*got 0.0"):
        m.mine(torch.zeros(4, 2), torch.zeros(4), torch.zeros(4), eps=1.0, margin=0.2, graded_margin=0.0)
    with pytest.raises(ValueError, match="NaN"):
        m.set_progress(float("nan"))


def test_miners_are_registered_and_built_from_specs() -> None:
    assert {"semi_hard", "batch_hard", "random"} <= set(MINERS.list())
    built = MINERS.build({"name": "semi_hard", "fallback": "hardest", "difficulty_end": 0.0})
    assert isinstance(built, SemiHardMiner) and built.fallback == "hardest"


def test_mining_returns_int64_indices_without_gradients() -> None:
    emb = torch.randn(12, 4, requires_grad=True)
    got = SemiHardMiner(fallback="hardest").mine(
        emb, torch.zeros(12, dtype=torch.long), torch.arange(12.0), eps=2.0, margin=0.2
    )
    assert got.anchor.dtype == torch.int64 and not got.metrics["frac_pos_closer"].requires_grad


PLUGIN = '''
import torch
from foldlab.miners.base import Miner, valid_anchors, hardest_positive
from foldlab.registry import MINERS


@MINERS.register(name="{name}")
class FarthestNegativeMiner(Miner):
    """A toy plugin miner: hardest positive, *farthest* negative."""

    calls = 0

    def select(self, dist, pos, neg, *, margin):
        type(self).calls += 1
        anchor = valid_anchors(pos, neg).nonzero()[:, 0]
        p, _ = hardest_positive(dist, pos)
        n = torch.where(neg, dist, -1.0).argmax(1)
        return anchor, p[anchor], n[anchor]
'''


def test_plugin_miner_from_a_file_trains(tmp_path) -> None:
    import lightning as L

    from foldlab.models import TCNModule

    name = f"farthest_{tmp_path.name.replace('-', '_')}"
    path = tmp_path / "my_miner.py"
    path.write_text(textwrap.dedent(PLUGIN.format(name=name)))
    errors = load_plugins([str(path)], autoload=False)
    assert not [e for e in errors if e.location == str(path.resolve())]
    cls = MINERS.get(name)
    assert "plugin file" in MINERS.source(name)

    g = torch.Generator().manual_seed(0)
    images = torch.rand(16, 3, 32, 32, generator=g)
    batch = {"images": images, "demo": torch.arange(16) // 8, "time": (torch.arange(16) % 8).float()}
    model = TCNModule(
        miner=name,
        image_size=32,
        fc_dim=64,
        conv_channels=(8, 8, 8, 8),
        backbone={"name": "small_cnn", "width": 4},
        eps_seconds=1.0,
    )
    before = [p.detach().clone() for p in model.parameters()]
    loader = torch.utils.data.DataLoader([batch, batch], batch_size=None)
    trainer = L.Trainer(
        max_steps=2,
        accelerator="cpu",
        logger=False,
        enable_checkpointing=False,
        enable_progress_bar=False,
        enable_model_summary=False,
    )
    trainer.fit(model, loader)
    assert cls.calls >= 2 and trainer.global_step == 2
    assert any(not torch.equal(b, p) for b, p in zip(before, model.parameters(), strict=True))


def test_view_metrics_tell_a_camera_dominated_embedding_from_a_scene_dominated_one() -> None:
    """``view_metrics``: an embedding of time plus a large offset per camera orders time perfectly on each
    view but matches no view to another; without the offset both are 1; a random one is at chance."""
    from foldlab.miners.base import pairwise_sq_distances, view_metrics

    demo = torch.zeros(3 * 10, dtype=torch.long)
    time = torch.arange(10, dtype=torch.float32).repeat_interleave(3)  # 10 steps 1 s apart x 3 cameras
    camera = torch.arange(3).repeat(10)
    clock = torch.stack([time, torch.zeros_like(time)], 1)
    offset = torch.stack([torch.zeros_like(time), 100.0 * camera.float()], 1)
    dominated = view_metrics(pairwise_sq_distances(clock + offset), demo, time, camera)
    assert float(dominated["single_view_order"]) == 1.0 and float(dominated["cross_view_match"]) == 0.0
    shared = view_metrics(pairwise_sq_distances(clock), demo, time, camera)
    assert float(shared["single_view_order"]) == 1.0 and float(shared["cross_view_match"]) == 1.0
    noise = torch.randn(30, 8, generator=torch.Generator().manual_seed(0))
    chance = view_metrics(pairwise_sq_distances(noise), demo, time, camera)["single_view_order"]
    assert 0.35 < float(chance) < 0.65
    one_camera = view_metrics(pairwise_sq_distances(clock[::3]), demo[::3], time[::3], camera[::3])
    assert set(one_camera) == {"single_view_order"}  # no other view to match


def test_view_metrics_of_a_large_batch_are_computed_demo_by_demo() -> None:
    """A GPU-sized batch (64 demos x 8 steps x 3 cameras = 1,536 images): a whole-batch (B, B, B) tensor would
    take gigabytes; demo by demo it is 64 small ones. A clock with noise orders most pairs and matches most
    views."""
    from foldlab.miners.base import pairwise_sq_distances, view_metrics

    g = torch.Generator().manual_seed(1)
    demo = torch.arange(64).repeat_interleave(24)
    time = torch.arange(8, dtype=torch.float32).repeat_interleave(3).repeat(64)
    camera = torch.arange(3).repeat(8 * 64)
    emb = torch.randn(demo.numel(), 4, generator=g) + time[:, None]
    got = view_metrics(pairwise_sq_distances(emb), demo, time, camera)
    assert 0.8 < float(got["single_view_order"]) < 1.0 and 0.8 < float(got["cross_view_match"]) < 1.0

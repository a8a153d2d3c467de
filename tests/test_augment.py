"""Random erasing in foldlab.data.augment (issue 11.1): off by default, drawn per image."""

from __future__ import annotations

import pytest
import torch

from foldlab.data.augment import Augment, HueRotate
from foldlab.errors import FoldlabError


def test_random_erasing_is_off_by_default_and_per_image() -> None:
    images = torch.rand(40, 3, 16, 16, generator=torch.Generator().manual_seed(0))
    off = Augment(16, brightness=0, contrast=0, saturation=0, hue=0, crop_scale=(1, 1))
    torch.testing.assert_close(off(images.clone()), images)
    on = Augment(
        16,
        brightness=0,
        contrast=0,
        saturation=0,
        hue=0,
        crop_scale=(1, 1),
        erase=0.5,
        erase_scale=(0.1, 0.2),
    )
    torch.manual_seed(3)
    out = on(images.clone())
    changed = (out != images).flatten(1).any(1)
    assert 5 < int(changed.sum()) < 35  # about half the images
    frac = (out != images).all(1).flatten(1).float().mean(1)[changed]
    assert float(frac.min()) > 0.03 and float(frac.max()) < 0.3  # one rectangle of the asked area each
    with pytest.raises(FoldlabError, match="erase"):
        Augment(16, erase=1.5)


def test_camera_changes_are_off_by_default_and_one_draw_per_sequence() -> None:
    """rot90 / gain / grayscale / noise (issue 11: other cameras): off unless asked; a sequence's frames get
    the same turn, gains and colour loss (only the noise is fresh per frame), so time is all that differs."""
    seq = torch.rand(1, 3, 16, 16, generator=torch.Generator().manual_seed(0)).repeat(6, 1, 1, 1)
    plain = dict(brightness=0, contrast=0, saturation=0, hue=0, crop_scale=(1, 1))
    torch.testing.assert_close(Augment(16, **plain)(seq.clone()), seq)
    turns = set()
    for s in range(12):
        torch.manual_seed(s)
        out = Augment(16, **plain, rot90=True)(seq.clone())
        torch.testing.assert_close(out, out[:1].expand_as(out))  # one draw for the whole sequence
        ways = {(i, f): torch.rot90(seq[0], i, (1, 2)) for i in range(4) for f in (False, True)}
        k = [i for (i, f), img in ways.items() if torch.equal(out[0], img.flip(2) if f else img)]
        assert k, "not a quarter turn (mirrored or not) of the input"
        turns.add(k[0])
    assert len(turns) >= 3  # every way round, over draws
    torch.manual_seed(1)
    out = Augment(16, **plain, gain=0.3)(seq.clone() * 0.5)
    ratio = (out / (seq * 0.5)).flatten(2)  # one gain per channel, in [0.7, 1.3], the same in every frame
    assert torch.allclose(ratio, ratio[..., :1], atol=1e-5) and float((ratio - 1).abs().max()) <= 0.3 + 1e-6
    torch.manual_seed(2)
    out = Augment(16, **plain, grayscale=0.999)(seq.clone())
    assert torch.allclose(out[:, 0], out[:, 1]) and torch.allclose(out[:, 1], out[:, 2])
    torch.manual_seed(3)
    out = Augment(16, **plain, noise=0.05)(seq.clone().clamp(0.2, 0.8))
    diff = out - seq.clamp(0.2, 0.8)
    assert 0 < float(diff.std()) <= 0.05 and not torch.equal(diff[0], diff[1])  # fresh noise in each frame
    for bad in ({"gain": 1.0}, {"noise": -0.1}, {"grayscale": 2}):
        with pytest.raises(FoldlabError, match=next(iter(bad))):
            Augment(16, **bad)


def test_a_standardising_backbone_ignores_exposure_and_white_balance() -> None:
    from foldlab.backbones.small import small_cnn

    torch.manual_seed(0)
    net = small_cnn(width=8, reduction=8, standardize=True).eval()
    images = torch.rand(2, 3, 32, 32) * 0.5 + 0.2
    balanced = images * torch.tensor([0.6, 1.0, 1.3]).view(1, 3, 1, 1)  # dimmer, bluer: the same scene
    with torch.no_grad():
        torch.testing.assert_close(net(balanced), net(images), atol=2e-3, rtol=0)
        assert not torch.allclose(small_cnn(width=8).eval()(balanced), small_cnn(width=8).eval()(images))


def test_rot90_demo_turns_every_camera_of_a_demo_alike() -> None:
    """``rot90: demo``: the cameras of one demo (groups sharing a scene) get one turn, so a triplet's
    cross-view positives keep one orientation; demos differ. Without scenes: a turn per sequence."""
    img = torch.rand(1, 3, 8, 8, generator=torch.Generator().manual_seed(0))
    images = img.repeat(24, 1, 1, 1)  # 8 demos x 3 cameras, one image each
    groups, scenes = torch.arange(24), torch.arange(24) // 3
    aug = Augment(8, brightness=0, contrast=0, saturation=0, hue=0, crop_scale=(1, 1), rot90="demo")
    out = aug.apply_groups(images, groups, seed=5, scenes=scenes)
    for d in range(8):
        assert torch.equal(out[3 * d], out[3 * d + 1]) and torch.equal(out[3 * d], out[3 * d + 2])
    assert len({tuple(out[3 * d].flatten()[:5].tolist()) for d in range(8)}) > 1  # demos differ
    per_camera = aug.apply_groups(images, groups, seed=5)
    assert any(not torch.equal(per_camera[3 * d], per_camera[3 * d + 1]) for d in range(8))
    with pytest.raises(FoldlabError, match="rot90"):
        Augment(8, rot90="scene")


def test_camera_curriculum_turns_no_sequence_before_its_ramp_then_a_rising_share() -> None:
    """``camera_ramp`` (issue 11: learn the training look first, other cameras later): no sequence gets the
    camera changes before the ramp's start, about half of them halfway, all of them after its end; the
    colour jitter is applied throughout. A batch is a function of (seed, step), so a resumed run agrees."""
    images = torch.rand(1, 3, 8, 8, generator=torch.Generator().manual_seed(0)).repeat(400, 1, 1, 1)
    groups = torch.arange(400)  # one sequence per image
    plain = dict(brightness=0, contrast=0, saturation=0, hue=0, crop_scale=(1, 1))
    aug = Augment(8, **plain, gain=0.5, camera_ramp=(100, 300))
    assert [aug.camera_share_at(s) for s in (0, 99, 100, 200, 300, 10_000)] == [0.0, 0.0, 0.0, 0.5, 1.0, 1.0]

    def changed(step: int) -> float:
        out = aug.apply_groups(images, groups, seed=7, step=step)
        return float((out != images).flatten(1).any(1).float().mean())

    assert changed(50) == 0.0
    assert 0.4 < changed(200) < 0.6
    assert changed(300) == 1.0
    torch.testing.assert_close(
        aug.apply_groups(images, groups, seed=7, step=200), aug.apply_groups(images, groups, seed=7, step=200)
    )
    # a share below 1 without a ramp: that share from the first batch
    assert 0.15 < float(
        (Augment(8, **plain, gain=0.5, camera_share=0.25).apply_groups(images, groups, seed=1) != images)
        .flatten(1).any(1).float().mean()
    ) < 0.35
    # without a curriculum the training batch changes nothing
    no_ramp = Augment(8, **plain, gain=0.5)
    torch.testing.assert_close(
        no_ramp.apply_groups(images, groups, seed=3, step=0),
        no_ramp.apply_groups(images, groups, seed=3, step=999),
    )


@pytest.mark.parametrize(
    ("option", "match"),
    [
        ({"camera_share": 1.5}, r"camera_share=1.5.*\[0, 1\]"),
        ({"camera_ramp": (300, 100)}, r"camera_ramp=\(300, 100\)"),
        ({"camera_ramp": (0.2, 0.5)}, "training batches"),
    ],
)
def test_camera_curriculum_bad_options_say_what_is_accepted(option: dict, match: str) -> None:
    with pytest.raises(FoldlabError, match=match):
        Augment(8, rot90=True, **option)


def test_perspective_warps_a_sequence_alike_and_fills_with_its_mean_colour() -> None:
    """``perspective`` (another camera placement): one homography per sequence, every frame warped alike, the
    uncovered border filled with the sequence's mean colour rather than black; off by default."""
    plain = dict(brightness=0, contrast=0, saturation=0, hue=0, crop_scale=(1, 1))
    seq = torch.rand(1, 3, 32, 32, generator=torch.Generator().manual_seed(0)).repeat(5, 1, 1, 1)
    torch.testing.assert_close(Augment(32, **plain)(seq.clone()), seq)
    torch.manual_seed(4)
    out = Augment(32, **plain, perspective=0.6)(seq.clone())
    assert not torch.equal(out, seq)
    torch.testing.assert_close(out, out[:1].expand_as(out))  # the same warp for every frame
    corners = out[0, :, [0, 0, -1, -1], [0, -1, 0, -1]]  # (3, 4): at 0.6 some corner is uncovered
    mean = seq.mean(dim=(0, 2, 3))[:, None]
    assert bool(((corners - mean).abs() < 1e-4).all(0).any())
    with pytest.raises(FoldlabError, match="perspective"):
        Augment(32, perspective=1.5)


def test_zoom_scales_a_sequence_alike_about_its_centre() -> None:
    """``zoom`` (a camera higher or lower): one scale per sequence, every frame alike; zoomed out, the centre
    keeps its pixels' content (shrunk) and the uncovered border takes the sequence's mean colour."""
    plain = dict(brightness=0, contrast=0, saturation=0, hue=0, crop_scale=(1, 1))
    seq = torch.zeros(4, 3, 32, 32)
    seq[:, 0, 8:24, 8:24] = 1.0  # a red square, 16 px, in the middle
    torch.manual_seed(0)
    out = Augment(32, **plain, zoom=(0.5, 0.5))(seq.clone())
    torch.testing.assert_close(out, out[:1].expand_as(out))  # the same zoom for every frame
    red = out[0, 0] > 0.5
    rows, cols = red.any(1).nonzero().flatten(), red.any(0).nonzero().flatten()
    assert 6 <= len(rows) <= 10 and 6 <= len(cols) <= 10  # half the size ...
    centre = (float(rows.float().mean()), float(cols.float().mean()))
    assert abs(centre[0] - 15.5) <= 1 and abs(centre[1] - 15.5) <= 1  # ... and centred
    mean = seq.mean(dim=(0, 2, 3))
    torch.testing.assert_close(out[0, :, 0, 0], mean)  # the uncovered corner: the mean colour, not black
    drawn = {float(Augment(32, **plain, zoom=(0.6, 1.0))(seq.clone())[0, 0].sum()) for _ in range(4)}
    assert len(drawn) == 4  # a new scale each call (sequence)
    assert "zoom=(0.6, 1.0)" in repr(Augment(32, zoom=(0.6, 1.0)))
    for bad in ((0.0, 1.0), (1.2, 0.8), (1.0,), "big"):
        with pytest.raises(FoldlabError, match=r"zoom=.*scale range \[lo, hi\]"):
            Augment(32, zoom=bad)


def test_an_augmented_batch_does_not_depend_on_its_memory_layout() -> None:
    """The same images in another memory layout (a permuted view, as einsum or a channels-last loader makes)
    get the same augmentation bit for bit, hue rotation and sensor noise included: randn_like would follow a
    strided input's layout and draw its noise element by element, 10x slower and in another order."""
    images = torch.rand(8, 3, 16, 16, generator=torch.Generator().manual_seed(0))
    strided = images.permute(1, 0, 2, 3).contiguous().permute(1, 0, 2, 3)
    assert not strided.is_contiguous() and torch.equal(strided, images)
    aug = Augment(16, crop_scale=(1, 1), hue=0.1, gain=0.15, noise=0.05)
    groups = torch.tensor([0, 0, 0, 0, 1, 1, 1, 1])
    out = aug.apply_groups(images, groups, seed=7)
    torch.testing.assert_close(aug.apply_groups(strided, groups, seed=7), out, rtol=0, atol=0)
    assert out.is_contiguous()
    assert torch.equal(aug.apply_groups(images, groups, seed=7), out)  # a seed is a batch: the same draw
    # The hue rotation keeps each pixel's luma and hands on a contiguous tensor.
    rotated = HueRotate(0.2)(strided)
    assert rotated.is_contiguous()
    luma = torch.tensor([0.299, 0.587, 0.114]).view(1, 3, 1, 1)
    torch.testing.assert_close((rotated * luma).sum(1), (images * luma).sum(1), rtol=0, atol=1e-5)


PLAIN = dict(brightness=0, contrast=0, saturation=0, hue=0, crop_scale=(1, 1))


def _checkerboard(n: int, size: int = 32) -> torch.Tensor:
    y, x = torch.meshgrid(torch.arange(size), torch.arange(size), indexing="ij")
    board = (((y // 2) + (x // 2)) % 2).float() * 0.6 + 0.2
    return board.expand(n, 3, size, size).clone()


def test_lens_effects_are_off_by_default() -> None:
    """No lens option: no blur, ghost, shake, flicker or JPEG, and no draws from the random stream (a recipe
    without them keeps its exact augmentation)."""
    aug = Augment(32, **PLAIN, noise=0.05)
    assert not aug._has_optics and aug.jpeg is None
    images = _checkerboard(4)
    torch.manual_seed(0)
    first = aug(images.clone())
    torch.manual_seed(0)
    assert torch.equal(Augment(32, **PLAIN, noise=0.05, blur=0, ghost=0, shake=0, flicker=0)(images), first)


def test_blur_softens_a_sequence_alike_and_keeps_its_light() -> None:
    seq = _checkerboard(5)
    for s in range(6):
        torch.manual_seed(s)
        out = Augment(32, **PLAIN, blur=0.06)(seq.clone())
        torch.testing.assert_close(out, out[:1].expand_as(out))  # one sigma for the whole sequence
        torch.testing.assert_close(out.mean(), seq.mean(), atol=2e-3, rtol=0)
    # Over draws the sigma ranges over [0, 0.06 * 32] px: some frames lose most of the board's contrast.
    spreads = []
    for s in range(12):
        torch.manual_seed(s)
        spreads.append(float(Augment(32, **PLAIN, blur=0.06)(seq.clone()).std()))
    assert min(spreads) < 0.5 * float(seq.std()) and max(spreads) <= float(seq.std()) + 1e-6


def test_ghost_blends_each_frame_with_its_previous_one_by_one_share_per_sequence() -> None:
    seq = torch.rand(6, 3, 16, 16, generator=torch.Generator().manual_seed(0))
    before = torch.rand(6, 3, 16, 16, generator=torch.Generator().manual_seed(1))
    aug = Augment(16, **PLAIN, ghost=0.5)
    shares = set()
    for s in range(8):
        torch.manual_seed(s)
        out = aug(seq.clone(), previous=before)
        share = ((out - seq) / (before - seq)).flatten()  # out = seq + w (before - seq): w for every pixel
        assert float(share.min()) >= -1e-4 and float(share.max()) <= 0.5 + 1e-4
        torch.testing.assert_close(share, share[:1].expand_as(share), atol=1e-3, rtol=0)
        shares.add(round(float(share[0]), 3))
    assert len(shares) == 8  # a new share per draw
    with pytest.raises(FoldlabError, match="ghost needs the previous frames"):
        aug(seq.clone())


def test_shake_moves_each_frame_by_its_own_sub_pixel_offset() -> None:
    """A horizontal ramp moved by dx pixels changes by dx times its slope everywhere but at the border."""
    size = 32
    ramp = torch.linspace(0, 1, size).expand(8, 3, size, size).clone()
    slope = 1.0 / (size - 1)
    torch.manual_seed(0)
    out = Augment(size, **PLAIN, shake=0.02)(ramp.clone())
    dx = ((out - ramp)[:, 0, 8:-8, 8:-8] / slope).flatten(1)  # offset in pixels, away from the border
    torch.testing.assert_close(dx, dx[:, :1].expand_as(dx), atol=1e-3, rtol=0)  # a shift, not a warp
    assert float(dx.abs().max()) <= 0.02 * size + 1e-3  # within the asked share of the side
    assert len({round(float(v), 3) for v in dx[:, 0]}) == 8  # each frame its own


def test_flicker_gives_each_frame_its_own_exposure() -> None:
    seq = torch.full((8, 3, 8, 8), 0.5)
    torch.manual_seed(0)
    out = Augment(8, **PLAIN, flicker=0.2)(seq.clone())
    factor = (out / seq).flatten(1)
    torch.testing.assert_close(factor, factor[:, :1].expand_as(factor))  # one factor per frame
    assert float((factor - 1).abs().max()) <= 0.2 + 1e-6 and float(factor[:, 0].std()) > 0.02


def test_jpeg_compresses_a_sequence_at_one_quality_drawn_in_its_range() -> None:
    noise = torch.rand(4, 3, 8, 8, generator=torch.Generator().manual_seed(0))
    images = torch.nn.functional.interpolate(noise, size=32, mode="bilinear")  # a photo's smooth detail
    errors = {}
    for q in (10, 90):
        torch.manual_seed(0)
        out = Augment(32, **PLAIN, jpeg=(q, q))(images.clone())
        assert torch.equal(out * 255, (out * 255).round())  # 8-bit, as a camera writes it
        errors[q] = float((out - images).abs().mean())
    assert errors[10] > 1.5 * errors[90] > 0  # lower quality, more loss
    torch.manual_seed(0)
    ranged = Augment(32, **PLAIN, jpeg=(10, 90))
    assert len({float((ranged(images.clone()) - images).abs().mean()) for _ in range(6)}) > 1


@pytest.mark.parametrize(
    "option, match",
    [
        ({"blur": 1.5}, r"blur=1\.5 must be a number in \[0, 1\)"),
        ({"ghost": -0.1}, "ghost=-0.1 must be"),
        ({"shake": "0.01"}, "shake='0.01' must be a number"),
        ({"flicker": 1.0}, "flicker=1.0 must be"),
        ({"jpeg": (0, 50)}, r"jpeg=\(0, 50\) must be a quality range \[lo, hi\]"),
        ({"jpeg": (90, 20)}, "1 <= lo <= hi <= 100"),
        ({"jpeg": 50}, "jpeg=50 must be a quality range"),
        ({"jpeg": (20.5, 90)}, "whole numbers"),
    ],
)
def test_lens_bad_options_say_what_is_accepted(option: dict, match: str) -> None:
    with pytest.raises(FoldlabError, match=match):
        Augment(32, **option)

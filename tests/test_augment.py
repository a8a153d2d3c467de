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

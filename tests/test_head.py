"""The embedding head of Fig. 5: layer structure, spatial soft-argmax, Glorot init, normalisation."""

from __future__ import annotations

import math

import pytest
import torch
from torch import nn

from foldlab.models import EmbeddingHead, SpatialSoftArgmax


def test_structure_matches_fig5() -> None:
    head = EmbeddingHead(512, embedding_dim=32)
    convs = [m for m in head.modules() if isinstance(m, nn.Conv2d)]
    linears = [m for m in head.modules() if isinstance(m, nn.Linear)]
    assert len(convs) == 4 and all(c.kernel_size == (3, 3) and c.stride == (1, 1) for c in convs)
    assert convs[0].in_channels == 512
    assert [(f.in_features, f.out_features) for f in linears] == [
        (2 * convs[-1].out_channels, 2048),
        (2048, 32),
    ]
    assert all(p.requires_grad for p in head.parameters())


def test_spatial_soft_argmax_finds_peaks() -> None:
    h, w = 7, 9
    features = torch.zeros(1, 2, h, w)
    features[0, 0, 2, 6] = 50.0  # a sharp peak: expected position = its grid coordinate
    features[0, 1, 6, 0] = 50.0
    xy = SpatialSoftArgmax(learnable=False)(features)[0]
    xs, ys = torch.linspace(-1, 1, w), torch.linspace(-1, 1, h)
    torch.testing.assert_close(xy, torch.stack([xs[6], ys[2], xs[0], ys[6]]), atol=1e-4, rtol=0)
    # A flat map has its expectation in the middle.
    torch.testing.assert_close(SpatialSoftArgmax()(torch.ones(3, 4, 5, 5)), torch.zeros(3, 8))


def test_spatial_soft_argmax_temperature_sharpens_and_learns() -> None:
    features = torch.zeros(1, 1, 1, 5)
    features[0, 0, 0, 4] = 1.0
    soft = SpatialSoftArgmax(temperature=10.0, learnable=False)(features)[0, 0]
    sharp = SpatialSoftArgmax(temperature=0.05, learnable=False)(features)[0, 0]
    assert 0 < soft < sharp and sharp == pytest.approx(1.0, abs=1e-3)
    layer = SpatialSoftArgmax()
    layer(features).sum().backward()
    assert layer.log_temperature.grad is not None and layer.log_temperature.grad != 0


def test_glorot_initialisation() -> None:
    torch.manual_seed(0)
    head = EmbeddingHead(64, embedding_dim=16, fc_dim=256)
    for m in head.modules():
        if isinstance(m, (nn.Conv2d, nn.Linear)):
            fan_in, fan_out = nn.init._calculate_fan_in_and_fan_out(m.weight)
            bound = math.sqrt(6.0 / (fan_in + fan_out))
            assert m.weight.abs().max() <= bound and m.weight.abs().max() > 0.9 * bound
            # uniform(-b, b) has std b / sqrt(3); PyTorch's default (kaiming_uniform a=sqrt 5) is far smaller.
            assert m.weight.std().item() == pytest.approx(bound / math.sqrt(3), rel=0.15)
            if m.bias is not None:
                assert torch.count_nonzero(m.bias) == 0


@pytest.mark.parametrize("normalize", [True, False])
def test_output_shape_and_normalisation(normalize: bool) -> None:
    torch.manual_seed(0)
    head = EmbeddingHead(16, embedding_dim=8, fc_dim=64, normalize=normalize)
    out = head(torch.randn(5, 16, 12, 12))
    assert out.shape == (5, 8)
    norms = out.norm(dim=1)
    if normalize:
        torch.testing.assert_close(norms, torch.ones(5))
    else:
        assert not torch.allclose(norms, torch.ones(5))
    out.sum().backward()
    assert all(p.grad is not None for p in head.parameters())


def test_bad_arguments_are_clear_errors() -> None:
    with pytest.raises(ValueError, match="conv_channels must be 4 positive ints"):
        EmbeddingHead(16, conv_channels=(8, 8, 8))
    with pytest.raises(ValueError, match="embedding_dim must be a positive int"):
        EmbeddingHead(16, embedding_dim=0)
    with pytest.raises(ValueError, match="temperature must be > 0"):
        SpatialSoftArgmax(temperature=0.0)
    with pytest.raises(
        ValueError, match=r"pooling must be one of soft_argmax, soft_argmax\+mean, mean, mean\+max; got 'max'"
    ):
        EmbeddingHead(16, pooling="max")


def test_mean_pooling_sees_what_the_coordinates_cannot() -> None:
    """Flat maps of any level have their soft-argmax in the centre; only the mean tells them apart."""
    torch.manual_seed(0)
    paper = EmbeddingHead(4, embedding_dim=8, fc_dim=16, conv_channels=(4, 4, 4, 4))
    both = EmbeddingHead(
        4, embedding_dim=8, fc_dim=16, conv_channels=(4, 4, 4, 4), pooling="soft_argmax+mean"
    )
    assert both.fc1.in_features == 3 * 4 and paper.fc1.in_features == 2 * 4
    dim, bright = torch.full((1, 4, 6, 6), 0.5), torch.full((1, 4, 6, 6), 3.0)
    torch.testing.assert_close(paper.pool(dim), paper.pool(bright))
    torch.testing.assert_close(both.pool(bright), torch.tensor([[0.0] * 8 + [3.0] * 4]))
    out = both(torch.randn(3, 4, 6, 6))
    assert out.shape == (3, 8)
    torch.testing.assert_close(out.norm(dim=1), torch.ones(3))


@pytest.mark.parametrize("pooling", ["mean", "mean+max"])
def test_presence_pooling_does_not_move_with_the_camera(pooling: str) -> None:
    """A turned or shifted view of the same features pools to the same numbers; soft-argmax differs."""
    torch.manual_seed(0)
    maps = torch.zeros(1, 4, 8, 8)
    maps[0, :, 1:3, 5:7] = torch.arange(1.0, 5.0)[:, None, None]  # a feature blob in the top right corner
    turned = torch.rot90(maps, 1, dims=(2, 3))
    moved = torch.roll(maps, shifts=(4, -3), dims=(2, 3))
    head = EmbeddingHead(4, embedding_dim=8, fc_dim=16, conv_channels=(4, 4, 4, 4), pooling=pooling)
    assert head.fc1.in_features == {"mean": 1, "mean+max": 2}[pooling] * 4
    for other in (turned, moved):
        torch.testing.assert_close(head.pool(other), head.pool(maps))
    means = maps.mean(dim=(2, 3))
    expected = means if pooling == "mean" else torch.cat((means, maps.amax(dim=(2, 3))), dim=1)
    torch.testing.assert_close(head.pool(maps), expected)
    paper = EmbeddingHead(4, embedding_dim=8, fc_dim=16, conv_channels=(4, 4, 4, 4))
    assert (paper.pool(turned) - paper.pool(maps)).abs().max() > 0.5
    out = head(torch.randn(2, 4, 8, 8))
    assert out.shape == (2, 8)
    out.sum().backward()  # every parameter takes part (DDP would need find_unused_parameters otherwise)
    assert all(p.grad is not None for p in head.parameters())

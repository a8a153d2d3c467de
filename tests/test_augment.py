"""Random erasing in foldlab.data.augment (issue 11.1): off by default, drawn per image."""

from __future__ import annotations

import pytest
import torch

from foldlab.data.augment import Augment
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

"""Backbones: the registry, shapes, normalisation, freezing, and pretrained weights (download, local file)."""

from __future__ import annotations

import inspect
import re

import pytest
import timm
import torch

from foldlab.backbones import TIMM_MODELS, SmallCNN, TimmBackbone, WeightsError
from foldlab.registry import BACKBONES

PAPER_AND_CPU = ["densenet121", "vgg16", "resnet18", "resnet50", "mobilenetv3_small", "small_cnn"]


@pytest.mark.parametrize("name", PAPER_AND_CPU)
def test_every_backbone_maps_images_to_a_feature_map(name: str) -> None:
    backbone = BACKBONES.build(name)
    light = name in ("small_cnn", "mobilenetv3_small", "resnet18")
    with torch.set_grad_enabled(light):  # backward through the big ones costs seconds on CPU
        out = backbone(torch.rand(2, 3, 32, 32))
    assert out.ndim == 4 and out.shape[:2] == (2, backbone.out_channels)
    assert out.shape[-1] == 32 // backbone.reduction
    if light:  # fine-tuning by default: gradients reach the backbone
        out.mean().backward()
        assert all(p.grad is not None for p in backbone.parameters() if p.requires_grad)


def test_default_cut_is_an_intermediate_stride_8_map() -> None:
    r18 = BACKBONES.build("resnet18")
    assert (r18.out_channels, r18.reduction) == (128, 8)
    deeper = BACKBONES.build({"name": "resnet18", "out_index": -1})
    assert (deeper.out_channels, deeper.reduction) == (512, 32)
    with pytest.raises(ValueError, match=r"out_index=7 is out of range; it has 5 feature levels"):
        BACKBONES.build({"name": "resnet18", "out_index": 7})


def test_named_timm_models_come_from_one_table_and_densenet_cuts_where_the_paper_does() -> None:
    for name, (model, out_index, _) in TIMM_MODELS.items():
        factory = BACKBONES.get(name)
        assert factory.__name__ == name and model in factory.__doc__
        assert inspect.signature(factory).parameters["out_index"].default == out_index
    # Fig. 5 appends the head to the DenseNet's output: out_index -1 is its whole feature extractor.
    whole = BACKBONES.build({"name": "densenet121", "out_index": -1})
    assert (whole.out_channels, whole.reduction) == (1024, 32)
    assert whole.body.feature_info.get_dicts()[-1]["module"] == "features.norm5"


def test_any_timm_model_by_name_and_a_clear_error_for_unknown_ones() -> None:
    b = BACKBONES.build({"name": "timm", "model": "resnet18", "out_index": 1})
    assert b.out_channels == 64
    with pytest.raises(ValueError, match="'resnet_nope' is not a timm model"):
        BACKBONES.build({"name": "timm", "model": "resnet_nope"})


def test_imagenet_normalisation_is_applied_to_unit_range_inputs() -> None:
    torch.manual_seed(0)
    backbone = BACKBONES.build("small_cnn").eval()
    x = torch.rand(2, 3, 32, 32)
    mean = torch.tensor([0.485, 0.456, 0.406]).view(1, 3, 1, 1)
    std = torch.tensor([0.229, 0.224, 0.225]).view(1, 3, 1, 1)
    torch.testing.assert_close(backbone(x), backbone.body((x - mean) / std))
    r18 = BACKBONES.build("resnet18").eval()
    torch.testing.assert_close(r18(x), r18.body((x - r18.mean) / r18.std)[-1])
    assert torch.allclose(r18.mean.flatten(), mean.flatten())


@pytest.mark.parametrize("name", ["small_cnn", "resnet18"])
def test_frozen_backbone_has_no_gradients_and_keeps_batchnorm_statistics(name: str) -> None:
    backbone = BACKBONES.build({"name": name, "freeze": True})
    backbone.train()  # as Lightning does at the start of fit
    assert not any(p.requires_grad for p in backbone.parameters())
    bns = [m for m in backbone.modules() if isinstance(m, torch.nn.BatchNorm2d)]
    assert bns and all(not m.training for m in bns)
    before = bns[0].running_mean.clone()
    out = backbone(torch.rand(4, 3, 64, 64) * 3)
    assert torch.equal(before, bns[0].running_mean)
    assert not out.requires_grad


def _randomised_state_dict(model: torch.nn.Module, seed: int = 1) -> dict[str, torch.Tensor]:
    # Random values everywhere (BN running stats too), so that equality after loading proves the load.
    g = torch.Generator().manual_seed(seed)
    return {k: (torch.rand(v.shape, generator=g) + 0.5).to(v.dtype) if v.is_floating_point() else v
            for k, v in model.state_dict().items()}


@pytest.mark.parametrize(("name", "timm_name"), [("resnet18", "resnet18"), ("densenet121", "densenet121")])
def test_local_weights_file_is_loaded_exactly(tmp_path, name: str, timm_name: str) -> None:
    full = timm.create_model(timm_name, pretrained=False)
    state = _randomised_state_dict(full)
    path = tmp_path / f"{name}.pth"
    torch.save(state, path)
    backbone = BACKBONES.build({"name": name, "pretrained": str(path)})
    loaded = backbone.body.state_dict()
    assert len(loaded) > 10
    # Every tensor of the cut model equals the file's tensor of the full model's corresponding key
    # (timm's feature wrapper flattens densenet's features.conv0 to features_conv0).
    for key, value in loaded.items():
        head, _, rest = key.partition(".")
        full_key = key if key in state else head.replace("_", ".", 1) + (f".{rest}" if rest else "")
        assert torch.equal(value, state[full_key]), key
    fresh = BACKBONES.build(name).body.state_dict()
    assert any(not torch.equal(fresh[k], loaded[k]) for k in loaded)


def test_safetensors_and_wrapped_checkpoints_load(tmp_path) -> None:
    from safetensors.torch import save_file

    state = _randomised_state_dict(timm.create_model("resnet18"), seed=3)
    save_file(state, str(tmp_path / "r18.safetensors"))
    a = BACKBONES.build({"name": "resnet18", "pretrained": str(tmp_path / "r18.safetensors")})
    wrapped = {"state_dict": {f"module.{k}": v for k, v in state.items()}, "epoch": 3}
    torch.save(wrapped, tmp_path / "wrapped.ckpt")
    b = BACKBONES.build({"name": "resnet18", "pretrained": str(tmp_path / "wrapped.ckpt")})
    assert torch.equal(a.body.conv1.weight, state["conv1.weight"])
    assert torch.equal(b.body.layer2[1].bn2.running_var, state["layer2.1.bn2.running_var"])


def test_missing_or_broken_weights_files_are_clear_errors(tmp_path) -> None:
    missing = tmp_path / "nope.pth"
    with pytest.raises(FileNotFoundError, match="nope.pth"):
        BACKBONES.build({"name": "resnet18", "pretrained": str(missing)})
    garbage = tmp_path / "garbage.pth"
    garbage.write_bytes(b"this is not a checkpoint")
    with pytest.raises(WeightsError, match=r"cannot read backbone weights file .*garbage.pth"):
        BACKBONES.build({"name": "resnet18", "pretrained": str(garbage)})
    torch.save({"epoch": 3, "note": "no tensors"}, tmp_path / "notes.pth")
    with pytest.raises(WeightsError, match="not a state dict"):
        BACKBONES.build({"name": "resnet18", "pretrained": str(tmp_path / "notes.pth")})


def test_mismatched_weights_name_the_file_and_the_keys(tmp_path) -> None:
    state = timm.create_model("resnet18").state_dict()
    state.pop("layer1.0.conv1.weight")
    state["layer2.0.bn1.weight"] = torch.zeros(3)
    state["extra.thing"] = torch.zeros(1)
    path = tmp_path / "bad.pth"
    torch.save(state, path)
    with pytest.raises(WeightsError) as info:
        BACKBONES.build({"name": "resnet18", "pretrained": str(path)})
    msg = str(info.value)
    assert "bad.pth" in msg and "resnet18" in msg
    assert "missing keys: layer1.0.conv1.weight" in msg
    assert "layer2.0.bn1.weight: file (3,) vs model (128,)" in msg
    assert "unexpected keys: extra.thing" in msg
    # Weights of another architecture are refused as well.
    torch.save(timm.create_model("resnet34").state_dict(), tmp_path / "r34.pth")
    with pytest.raises(WeightsError, match="unexpected keys: layer1.2"):
        BACKBONES.build({"name": "resnet18", "pretrained": str(tmp_path / "r34.pth")})


def test_small_cnn_weights_round_trip_and_no_download(tmp_path) -> None:
    src = SmallCNN(width=8)
    for p in src.parameters():
        torch.nn.init.normal_(p)
    torch.save(src.state_dict(), tmp_path / "small.pth")
    dst = BACKBONES.build({"name": "small_cnn", "width": 8, "pretrained": str(tmp_path / "small.pth")})
    pairs = zip(src.state_dict().values(), dst.state_dict().values(), strict=True)
    assert all(torch.equal(a, b) for a, b in pairs)
    with pytest.raises(WeightsError, match="shape mismatches"):
        BACKBONES.build({"name": "small_cnn", "width": 16, "pretrained": str(tmp_path / "small.pth")})
    with pytest.raises(ValueError, match="small_cnn has no ImageNet weights"):
        BACKBONES.build({"name": "small_cnn", "pretrained": True})


def test_pretrained_true_asks_timm_for_its_usual_download(monkeypatch) -> None:
    # No network in tests: record what foldlab asks timm for, and build without weights.
    calls: list[dict] = []
    real = timm.create_model

    def spy(name, pretrained=False, **kwargs):
        calls.append({"name": name, "pretrained": pretrained, **kwargs})
        return real(name, pretrained=False, **kwargs)

    monkeypatch.setattr(timm, "create_model", spy)
    backbone = TimmBackbone("resnet18", pretrained=True, out_index=2)
    built = [c for c in calls if c.get("out_indices") == (2,)]
    assert built and built[0]["pretrained"] is True and built[0]["features_only"] is True
    assert backbone.out_channels == 128


def test_small_cnn_kernels_set_each_layers_kernel_and_the_depth(tmp_path) -> None:
    images = torch.rand(2, 3, 64, 64)
    full = BACKBONES.build({"name": "small_cnn", "width": 8, "reduction": 4})
    last_1x1 = BACKBONES.build({"name": "small_cnn", "width": 8, "reduction": 4, "kernels": [3, 3, 3, 1]})
    three = BACKBONES.build({"name": "small_cnn", "width": 8, "reduction": 4, "kernels": [3, 3, 3]})
    kernels = [m.kernel_size for m in last_1x1.modules() if isinstance(m, torch.nn.Conv2d)]
    assert kernels == [(3, 3)] * 3 + [(1, 1)]
    assert len(three.body) == 3 and three.out_channels == 32
    # Every variant keeps the contract: the same map shape for the heads, at the same resolution.
    for net in (full, last_1x1, three):
        assert net.eval()(images).shape == (2, 32, 16, 16)
    # Weights saved from one depth are refused by another, naming the layout the file was checked against.
    torch.save(three.state_dict(), saved := tmp_path / "three.pth")
    with pytest.raises(WeightsError, match=r"kernels=\[3, 3, 3, 3\].*missing keys: body\.3"):
        BACKBONES.build({"name": "small_cnn", "width": 8, "reduction": 4, "pretrained": str(saved)})
    for bad in ([3, 3], [3, 3, 3, 2], [3, 3, 3, True]):  # True == 1, but it is no kernel size
        expected = r"kernels must be 3 or 4 kernel sizes.*got \(" + re.escape(str(bad)[1:-1])
        with pytest.raises(ValueError, match=expected):
            BACKBONES.build({"name": "small_cnn", "kernels": bad})

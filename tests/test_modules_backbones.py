"""Trunks: shapes per backbone, weights loading from the hub cache or a file, clear errors, freezing."""

import pytest
import torch
import torchvision

from rearrange.modules import FeatureExtractor, backbone_channels, build_backbone, imagenet_weights_file


@pytest.mark.parametrize(
    "name, channels", [("densenet121", 1024), ("resnet50", 2048), ("vgg16", 512), ("resnet18", 512)]
)
def test_each_backbone_gives_non_negative_stride_32_features(name, channels):
    extractor = FeatureExtractor(name).eval()
    with torch.no_grad():
        features = extractor(torch.rand(2, 3, 64, 64), torch.rand(2, 1, 64, 64) * 0.05)
    assert backbone_channels(name) == channels
    assert features.shape == (2, 2 * channels, 2, 2) and extractor.out_channels == 2 * channels
    assert features.min() >= 0  # every trunk ends in a ReLU


@pytest.mark.parametrize(
    "name, stride, channels",
    [
        ("densenet121", 8, 128),
        ("densenet121", 16, 256),
        ("resnet50", 8, 512),
        ("vgg16", 16, 512),
        ("resnet18", 8, 128),
        ("resnet18", 16, 256),
    ],
)
def test_a_smaller_feature_stride_cuts_the_backbone_earlier(name, stride, channels):
    extractor = FeatureExtractor(name, stride=stride).eval()
    with torch.no_grad():
        features = extractor(torch.rand(1, 3, 64, 64), torch.rand(1, 1, 64, 64) * 0.05)
    assert backbone_channels(name, stride) == channels
    assert features.shape == (1, 2 * channels, 64 // stride, 64 // stride)
    assert features.min() >= 0
    with pytest.raises(ValueError, match=r"feature_stride=4 .*allowed \[8, 16, 32\]"):
        build_backbone(name, stride=4)


def test_imagenet_weights_load_into_a_cut_backbone(tmp_path):
    model = torchvision.models.resnet18(weights=None)
    path = tmp_path / "resnet18.pth"
    torch.save(model.state_dict(), path)
    body = build_backbone("resnet18", path, stride=8)
    assert torch.equal(body[0].weight, model.conv1.weight)


def test_imagenet_weights_absent_from_cache_raise_naming_the_file(tmp_path, monkeypatch):
    monkeypatch.setenv("TORCH_HOME", str(tmp_path))
    with pytest.raises(FileNotFoundError) as err:
        build_backbone("resnet18", "imagenet")
    message = str(err.value)
    assert "resnet18-f37072fd.pth" in message and str(tmp_path / "hub" / "checkpoints") in message


def test_imagenet_weights_load_from_the_hub_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("TORCH_HOME", str(tmp_path))
    reference = torchvision.models.resnet18()
    path = imagenet_weights_file("resnet18")
    path.parent.mkdir(parents=True)
    torch.save(reference.state_dict(), path)
    body = build_backbone("resnet18", "imagenet")
    torch.testing.assert_close(body[0].weight, reference.conv1.weight)  # conv1 of the cut model


def test_weights_from_a_file_including_old_densenet_key_names(tmp_path):
    reference = torchvision.models.densenet121()
    old_style = {
        key.replace("norm1.", "norm.1.").replace("conv2.", "conv.2."): value
        for key, value in reference.state_dict().items()
    }
    path = tmp_path / "densenet.pth"
    torch.save(old_style, path)
    body = build_backbone("densenet121", path)
    torch.testing.assert_close(
        body[0].denseblock1.denselayer1.norm1.weight, reference.features.denseblock1.denselayer1.norm1.weight
    )
    with pytest.raises(FileNotFoundError, match="does not exist"):
        build_backbone("resnet18", tmp_path / "missing.pth")
    with pytest.raises(ValueError, match="backbone='foo' is not supported"):
        build_backbone("foo")


def test_frozen_trunks_have_no_gradient_and_stay_in_eval_mode():
    extractor = FeatureExtractor("resnet18", frozen=True).train()
    assert not any(p.requires_grad for p in extractor.parameters())
    assert not extractor.color_trunk.training and not extractor.depth_trunk.training
    tuned = FeatureExtractor("resnet18").train()
    assert all(p.requires_grad for p in tuned.parameters()) and tuned.color_trunk.training


def test_eval_features_without_gradient_follow_the_trained_weights():
    """Eval-mode calls without gradient run a channels-last copy of the trunks: the same features as
    the trunks' own layout up to float rounding, before and after a training step changes the
    weights (the copy follows them), and the copy is no parameter of the module."""
    from rearrange.modules.backbones import Trunk

    torch.manual_seed(0)
    extractor = FeatureExtractor("resnet18", stride=8)
    parameters = len(list(extractor.parameters()))
    color, depth = torch.rand(2, 3, 64, 64), torch.rand(2, 1, 64, 64) * 0.05
    optimizer = torch.optim.SGD(extractor.parameters(), lr=0.5)

    def both_layouts():
        extractor.eval()
        with torch.no_grad():
            fast = extractor(color, depth)
        with torch.enable_grad():
            reference = extractor(color, depth)  # gradient needed: the trunks' own layout
        assert reference.requires_grad and not fast.requires_grad
        return fast, reference.detach()

    before, reference = both_layouts()
    torch.testing.assert_close(before, reference, rtol=1e-4, atol=1e-5 * float(reference.abs().max()))
    extractor.train()
    optimizer.zero_grad()
    extractor(color, depth).square().mean().backward()
    optimizer.step()
    after, reference = both_layouts()
    assert (after - before).abs().max() > 1e-3  # the step changed the features
    torch.testing.assert_close(after, reference, rtol=1e-4, atol=1e-5 * float(reference.abs().max()))
    assert len(list(extractor.parameters())) == parameters
    assert not any("inference" in key for key in extractor.state_dict())
    assert isinstance(extractor.color_trunk, Trunk)

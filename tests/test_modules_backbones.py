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


def _randomise_batch_norms(module):
    """Running statistics and affine weights away from their initial 0 / 1, as after training."""
    generator = torch.Generator().manual_seed(0)
    for norm in module.modules():
        if isinstance(norm, torch.nn.BatchNorm2d):
            for tensor, low, high in (
                (norm.running_mean, -0.5, 0.5),
                (norm.running_var, 0.5, 2.0),
                (norm.weight.data, 0.5, 1.5),
                (norm.bias.data, -0.2, 0.2),
            ):
                tensor.copy_(low + (high - low) * torch.rand(tensor.shape, generator=generator))


@pytest.mark.parametrize("name, folds_all", [("resnet18", True), ("densenet121", False)])
def test_the_inference_copy_folds_batch_norms_into_their_convolutions(name, folds_all):
    """Every BatchNorm that follows a convolution is folded into it (all of ResNet18's; DenseNet's
    BatchNorms after a concatenation stay), and the copy gives the body's eval features."""
    from rearrange.modules.inference_copy import InferenceCopy

    torch.manual_seed(0)
    body = build_backbone(name, None, 32).eval()
    _randomise_batch_norms(body)
    norms = [n for n, m in body.named_modules() if isinstance(m, torch.nn.BatchNorm2d)]
    inference = InferenceCopy(body)
    folded = [norm for _, norm in inference.folded]
    assert folded and set(folded) <= set(norms)
    assert (set(folded) == set(norms)) == folds_all
    assert not any(isinstance(m, torch.nn.BatchNorm2d) and n in folded for n, m in inference.module.named_modules())
    image = torch.rand(2, 3, 96, 96)
    with torch.no_grad():
        expected = body(image)
        got = inference.module(image.contiguous(memory_format=torch.channels_last))
    torch.testing.assert_close(got, expected, rtol=1e-4, atol=1e-5 * float(expected.abs().max()))


def test_a_body_that_fx_cannot_trace_keeps_its_batch_norms():
    """Data-dependent control flow: no folding, and still the body's features."""
    from rearrange.modules.inference_copy import InferenceCopy

    class Branching(torch.nn.Module):
        def __init__(self):
            super().__init__()
            self.conv, self.norm = torch.nn.Conv2d(3, 4, 3, padding=1), torch.nn.BatchNorm2d(4)

        def forward(self, x):
            y = self.norm(self.conv(x))
            return y if y.sum() > 0 else -y  # fx cannot trace a branch on a tensor's value

    torch.manual_seed(0)
    body = Branching().eval()
    _randomise_batch_norms(body)
    inference = InferenceCopy(body)
    assert inference.folded == []
    image = torch.rand(1, 3, 16, 16)
    with torch.no_grad():
        torch.testing.assert_close(inference.module(image), body(image))

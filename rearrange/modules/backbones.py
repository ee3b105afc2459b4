"""Colour and depth trunks: a torchvision backbone's convolutional part behind a fixed normalisation.

The paper (Fig. 2) runs two separate ImageNet-pretrained DenseNet121s, one on the colour heightmap and
one on the depth heightmap, and concatenates their feature maps. ``FeatureExtractor`` is that pair;
it is shared by the PUSH, GRASP and PLACE heads and by the current, goal and pre-grasp observations.

* Colour [N, 3, H, W] in [0, 1] is normalised with the ImageNet mean and std.
* Depth [N, 1, H, W] in metres above the table is normalised as VPG does, (d - 0.01) / 0.03, and
  replicated to 3 channels so that an ImageNet-pretrained first convolution applies unchanged.
* Every trunk ends in a ReLU (DenseNet's ``features`` end in a BatchNorm; torchvision applies the
  ReLU in ``forward``), so features are non-negative, and has stride 32.

Weights (docs/conventions.md): ``None`` is random initialisation; ``"imagenet"`` loads torchvision's ImageNet
weights from the torch hub cache (``$TORCH_HOME/hub/checkpoints/<file>``, never downloading); a path
loads that state dict of the torchvision classification model. A missing file raises a
``FileNotFoundError`` that names the file and where to put it.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Union

import torch
import torchvision
from torch import nn

from rearrange.modules.config import BACKBONES, COLOUR_LEVELS, FEATURE_STRIDES, HEIGHT_LEVELS, PIXEL_STRIDES

from .inference_copy import InferenceCopy

IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)
DEPTH_MEAN_M = 0.01
DEPTH_STD_M = 0.03


@dataclass(frozen=True)
class BackboneSpec:
    builder: Callable[..., nn.Module]
    weights: torchvision.models.WeightsEnum
    channels: dict[int, int]  # feature stride -> channels of one trunk's feature map
    cut: Callable[[nn.Module, int], nn.Module]  # (classification model, stride) -> its convolutional part


def _resnet_body(model: nn.Module, stride: int) -> nn.Module:
    # children: conv1 bn1 relu maxpool (stride 4) layer1 (4) layer2 (8) layer3 (16) layer4 (32) avgpool fc
    end = {8: 6, 16: 7, 32: 8}[stride]
    return nn.Sequential(*list(model.children())[:end])


def _densenet_body(model: nn.Module, stride: int) -> nn.Module:
    # features: conv0 norm0 relu0 pool0 (4) block1 transition1 (8) block2 transition2 (16) ... norm5 (32);
    # a transition ends in a pooled convolution, so a ReLU keeps every cut's features non-negative
    end = {8: 6, 16: 8, 32: len(model.features)}[stride]
    return nn.Sequential(model.features[:end], nn.ReLU(inplace=False))  # slicing keeps the layer names


def _vgg_body(model: nn.Module, stride: int) -> nn.Module:
    # max-pools at indices 4, 9, 16, 23, 30 (strides 2 ... 32); every cut ends in ReLU + max-pool
    end = {8: 17, 16: 24, 32: len(model.features)}[stride]
    return model.features[:end]


_SPECS = {
    "densenet121": BackboneSpec(
        torchvision.models.densenet121,
        torchvision.models.DenseNet121_Weights.IMAGENET1K_V1,
        {8: 128, 16: 256, 32: 1024},
        _densenet_body,
    ),
    "resnet50": BackboneSpec(
        torchvision.models.resnet50,
        torchvision.models.ResNet50_Weights.IMAGENET1K_V1,
        {8: 512, 16: 1024, 32: 2048},
        _resnet_body,
    ),
    "vgg16": BackboneSpec(
        torchvision.models.vgg16, torchvision.models.VGG16_Weights.IMAGENET1K_V1, {8: 256, 16: 512, 32: 512}, _vgg_body
    ),
    "resnet18": BackboneSpec(
        torchvision.models.resnet18,
        torchvision.models.ResNet18_Weights.IMAGENET1K_V1,
        {8: 128, 16: 256, 32: 512},
        _resnet_body,
    ),
}
assert set(_SPECS) == set(BACKBONES)

# torchvision's DenseNet checkpoints use old key names ("norm.1" instead of "norm1"); its own loader
# rewrites them the same way.
_DENSENET_OLD_KEY = re.compile(
    r"^(.*denselayer\d+\.(?:norm|relu|conv))\.((?:[12])\.(?:weight|bias|running_mean|running_var|num_batches_tracked))$"
)


def _check_stride(stride) -> None:
    if stride not in FEATURE_STRIDES:
        raise ValueError(f"feature_stride={stride!r} is not supported: allowed {list(FEATURE_STRIDES)}")


def backbone_channels(name: str, stride: int = 32) -> int:
    """Channels of ONE trunk's feature map at ``stride`` (the extractor concatenates two)."""
    _check_stride(stride)
    return _spec(name).channels[stride]


def imagenet_weights_file(name: str) -> Path:
    """Where torchvision's ImageNet checkpoint of ``name`` must lie for ``weights="imagenet"``."""
    url = _spec(name).weights.url
    return Path(torch.hub.get_dir()) / "checkpoints" / os.path.basename(url)


def _spec(name: str) -> BackboneSpec:
    if name not in _SPECS:
        raise ValueError(f"backbone={name!r} is not supported: allowed {list(_SPECS)}")
    return _SPECS[name]


def _load_state_dict(path: Path) -> dict:
    state = torch.load(path, map_location="cpu", weights_only=True)
    if isinstance(state, dict) and "state_dict" in state and isinstance(state["state_dict"], dict):
        state = state["state_dict"]
    renamed = {}
    for key, value in state.items():
        match = _DENSENET_OLD_KEY.match(key)
        renamed[match.group(1) + match.group(2) if match else key] = value
    return renamed


def build_backbone(name: str, weights: Union[str, Path, None] = None, stride: int = 32) -> nn.Module:
    """The ReLU-terminated convolutional part of torchvision's ``name``, cut at output ``stride``.

    ``stride`` 32 is the whole convolutional body (the paper's); 16 and 8 stop one or two stages
    earlier (finer, cheaper, less abstract features; ImageNet weights load into them unchanged).

    Raises:
        ValueError: unknown ``name`` or ``weights`` value.
        FileNotFoundError: weights were asked for and the file is absent (the message names it).
    """
    spec = _spec(name)
    _check_stride(stride)
    model = spec.builder(weights=None)
    if weights is None:
        return spec.cut(model, stride)
    if isinstance(weights, str) and weights == "imagenet":
        path = imagenet_weights_file(name)
        if not path.is_file():
            raise FileNotFoundError(
                f"ImageNet weights for backbone={name!r} are not in the torch hub cache and cannot be "
                f"downloaded here: place {path.name} (from {spec.weights.url}) at {path} "
                f"(the cache is $TORCH_HOME/hub/checkpoints, now {path.parent}), or pass weights=<path to "
                f"the .pth file>, or weights=None for random initialisation"
            )
    elif isinstance(weights, (str, Path)):
        path = Path(weights).expanduser()
        if not path.is_file():
            raise FileNotFoundError(
                f"weights file {str(path)!r} for backbone={name!r} does not exist: expected a state dict of "
                f"torchvision's {name} (e.g. {os.path.basename(spec.weights.url)})"
            )
    else:
        raise ValueError(f"weights={weights!r} must be None, 'imagenet' or a path to a .pth file")
    model.load_state_dict(_load_state_dict(path))
    return spec.cut(model, stride)


class Trunk(nn.Module):
    """One backbone behind a fixed input normalisation: colour [N,3,H,W] or depth [N,1,H,W] -> [N,C,H/s,W/s]."""

    def __init__(self, backbone: str, modality: str, weights=None, frozen: bool = False, device=None, stride: int = 32):
        super().__init__()
        if modality not in ("color", "depth"):
            raise ValueError(f"modality={modality!r} is not supported: allowed ['color', 'depth']")
        self.modality = modality
        self.frozen = frozen
        if modality == "color":
            mean, std = IMAGENET_MEAN, IMAGENET_STD
        else:
            mean, std = (DEPTH_MEAN_M,) * 3, (DEPTH_STD_M,) * 3
        # buffers, not parameters: the normalisation is fixed, and it follows .to(device)
        self.register_buffer("mean", torch.tensor(mean).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor(std).view(1, 3, 1, 1), persistent=False)
        self.body = build_backbone(backbone, weights, stride)
        self.stride = stride
        self.out_channels = backbone_channels(backbone, stride)
        # eval-mode calls without gradient run a channels-last copy (``_inference_body``); False:
        # ``body`` itself, as ``rearrange bench decide --compare-layouts`` does to time both
        self.channels_last_inference = True
        # ... with its BatchNorms folded into their convolutions (False: not, to time the difference)
        self.fold_batch_norms = True
        if frozen:
            self.body.requires_grad_(False)
        self.to(device)
        self.train(True)

    def train(self, mode: bool = True) -> "Trunk":
        # a frozen trunk keeps BatchNorm in eval mode: it is a fixed feature extractor
        super().train(mode and not self.frozen)
        return self

    def forward(self, image: torch.Tensor) -> torch.Tensor:
        if self.modality == "depth":
            image = image.expand(-1, 3, -1, -1)
        normalised = (image - self.mean) / self.std
        if self.training or not self.channels_last_inference or self._needs_autograd(normalised):
            return self.body(normalised)
        return self._inference_body()(normalised.contiguous(memory_format=torch.channels_last)).contiguous()

    def _needs_autograd(self, image: torch.Tensor) -> bool:
        if not torch.is_grad_enabled():
            return False
        return image.requires_grad or any(p.requires_grad for p in self.body.parameters())

    def _inference_body(self) -> nn.Module:
        """The body as an ``InferenceCopy`` (channels-last, BatchNorms folded into the convolutions
        before them), for eval-mode calls that need no gradient.

        It runs faster on a CPU and gives the same features up to float rounding (about 4e-6
        relative). Channels-last backward passes do not: their weight gradients are about 1e-3 away
        from a float64 reference, against 2e-6 for the default layout, so training keeps ``body``
        and its layout. The copy lives outside the module tree (no parameters, state dict or
        optimizer see it) and follows ``body``: it is refreshed whenever a weight or buffer of
        ``body`` changed (``_body_key``: an optimizer step, ``load_state_dict``, swapped-in target
        parameters) or ``weights_changed`` was called, and rebuilt when they moved to another
        device or dtype.
        """
        key = self._body_key()
        copies = self.__dict__.setdefault("_inference_copies", {})  # fold_batch_norms -> (key, copy)
        cached = copies.get(self.fold_batch_norms)
        if cached is not None and cached[0] == key:
            return cached[1].module
        # normal tensors even under torch.inference_mode, so that a later refresh may write them
        with torch.inference_mode(False), torch.no_grad():
            if cached is not None and cached[1].matches(self.body):
                inference = cached[1]
                inference.refresh(self.body)
            else:
                inference = InferenceCopy(self.body, fold=self.fold_batch_norms)
        copies[self.fold_batch_norms] = (key, inference)
        return inference.module

    def weights_changed(self) -> None:
        """Say that the weights changed where torch's version counters do not see it (a copy in
        through ``.data``, as TorchRL's weight sync does): the inference copy re-reads them at its
        next use."""
        copies = self.__dict__.get("_inference_copies", {})
        for fold, (_, inference) in copies.items():
            copies[fold] = (None, inference)

    def _body_key(self) -> tuple:
        tensors = list(self.body.parameters()) + list(self.body.buffers())
        return tuple((t.data_ptr(), t._version, t.device, t.dtype) for t in tensors)


class FeatureExtractor(nn.Module):
    """The paper's two trunks: features(colour, depth) = cat(colour_trunk(colour), depth_trunk(depth)).

    Shapes: colour [N, 3, H, W], depth [N, 1, H, W] -> [N, 2C, H/s, W/s] (s = ``stride``, 32 by
    default; C = ``backbone_channels(backbone, stride)``).
    """

    def __init__(
        self, backbone: str = "densenet121", weights=None, frozen: bool = False, device=None, stride: int = 32
    ):
        super().__init__()
        self.backbone = backbone
        self.stride = stride
        self.color_trunk = Trunk(backbone, "color", weights, frozen, device, stride)
        self.depth_trunk = Trunk(backbone, "depth", weights, frozen, device, stride)
        self.out_channels = 2 * backbone_channels(backbone, stride)

    @property
    def frozen(self) -> bool:
        return self.color_trunk.frozen

    def forward(self, color: torch.Tensor, depth: torch.Tensor) -> torch.Tensor:
        return torch.cat([self.color_trunk(color), self.depth_trunk(depth)], dim=1)

    def weights_changed(self) -> None:
        """``Trunk.weights_changed`` of both trunks."""
        self.color_trunk.weights_changed()
        self.depth_trunk.weights_changed()

    def is_deterministic(self) -> bool:
        """Same input, same features: no BatchNorm in train mode (frozen trunks, or eval mode)."""
        return not (self.color_trunk.training or self.depth_trunk.training)

    def state_key(self) -> tuple:
        """Identity and version of every weight and buffer: changes whenever the features would."""
        tensors = list(self.parameters()) + list(self.buffers())
        return tuple((t.data_ptr(), t._version) for t in tensors) + (self.training,)


class PixelFeatures(nn.Module):
    """Parameter-free features: the trunks' normalised inputs averaged over ``stride`` x ``stride`` cells.

    Shapes: colour [N, 3, H, W], depth [N, 1, H, W] -> [N, 4, H/s, W/s] (colour normalised with the
    ImageNet mean and std, depth as VPG's ``(d - 0.01) / 0.03``, as ``Trunk`` feeds its backbone).
    ``Eq4Config.features="pixels"`` gives these to Eq. 4: without pretrained weights, the raw
    appearance of an object is a better template than random convolutional features.

    ``colour_levels`` L (None: the three normalised channels above) replaces the colour by its
    Gaussian-kernel responses to L^3 prototype colours on a grid of L levels per RGB axis
    (``colour_kernels``), as a unit vector: [N, L^3 + 1, H/s, W/s]. The cosine of two colours' vectors
    then falls off with their distance (sigma is half the grid spacing), where the cosine of the
    centred RGB channels stays near 1 for two saturated colours of a similar hue. A purple and a
    magenta 0.22 apart in RGB (a look-alike pair of a failed episode): their kernel vectors' cosine
    is 0.30 with 6 levels; as centred cells on a grey table, depth included (what Eq. 4 compares),
    0.76 against 0.94 with the RGB channels (``tests/test_modules_qnet.py``).
    """

    def __init__(
        self, stride: int = 32, device=None, colour_levels: int | None = None, height_levels: int | None = None
    ):
        super().__init__()
        if isinstance(stride, bool) or stride not in PIXEL_STRIDES:
            raise ValueError(f"PixelFeatures stride={stride!r} is not supported: allowed {list(PIXEL_STRIDES)}")
        if colour_levels is not None and (
            isinstance(colour_levels, bool) or not isinstance(colour_levels, int) or colour_levels not in COLOUR_LEVELS
        ):
            raise ValueError(
                f"PixelFeatures colour_levels={colour_levels!r} is not supported: allowed None or {list(COLOUR_LEVELS)}"
            )
        if height_levels is not None and (isinstance(height_levels, bool) or height_levels not in HEIGHT_LEVELS):
            raise ValueError(
                f"PixelFeatures height_levels={height_levels!r} is not supported: allowed None or {list(HEIGHT_LEVELS)}"
            )
        self.stride = stride
        self.colour_levels = colour_levels
        self.height_levels = height_levels
        colour_channels = 3 if colour_levels is None else colour_levels**3
        self.out_channels = colour_channels + (1 if height_levels is None else height_levels)
        mean = torch.tensor(IMAGENET_MEAN + (DEPTH_MEAN_M,)).view(1, 4, 1, 1)
        std = torch.tensor(IMAGENET_STD + (DEPTH_STD_M,)).view(1, 4, 1, 1)
        self.register_buffer("mean", mean.to(device), persistent=False)
        self.register_buffer("std", std.to(device), persistent=False)

    def is_deterministic(self) -> bool:
        return True

    def weights_changed(self) -> None:
        """No weights to re-read (``FeatureExtractor.weights_changed``'s counterpart)."""

    def forward(self, color: torch.Tensor, depth: torch.Tensor) -> torch.Tensor:
        pool = nn.functional.avg_pool2d
        if self.colour_levels is None:
            colour = pool((color - self.mean[:, :3]) / self.std[:, :3], self.stride)
        else:
            colour = pooled_colour_kernels(color, self.colour_levels, self.stride)
        if self.height_levels is None:
            heights = pool((depth - self.mean[:, 3:]) / self.std[:, 3:], self.stride)
        else:
            heights = pool(height_kernels(depth, self.height_levels), self.stride)
        return torch.cat([colour, heights], dim=1)

    def state_key(self) -> tuple:
        return ("pixels", self.stride, self.colour_levels, self.height_levels)


def _axis_kernels(color: torch.Tensor, levels: int) -> torch.Tensor:
    """[N, 3, H, W] in [0, 1] -> [N, H, W, 3, L]: each axis' 1-D kernel responses, of unit length."""
    grid = torch.linspace(0.0, 1.0, levels, device=color.device, dtype=color.dtype)
    sigma = 0.5 / (levels - 1)
    offsets = color.permute(0, 2, 3, 1).unsqueeze(-1) - grid  # [N, H, W, 3, L], contiguous: fast in place
    per_axis = offsets.mul_(offsets).mul_(-0.5 / sigma**2).exp_()
    return per_axis / per_axis.norm(dim=-1, keepdim=True).clamp_min(1e-12)


HEIGHT_KERNEL_TOP_M = 0.06  # the highest prototype height: the tallest generated objects' 6 cm


def height_kernels(depth: torch.Tensor, levels: int) -> torch.Tensor:
    """Height -> unit vector of Gaussian-kernel responses to ``levels`` prototype heights.

    Prototypes 0, ..., ``HEIGHT_KERNEL_TOP_M`` evenly spaced; sigma half the spacing. Shapes: depth
    [N, 1, H, W] (metres above the table) -> [N, L, H, W], each pixel's vector of unit length. Two
    heights a spacing apart have a cosine of about 0.6, two spacings apart about 0.1: unlike one
    depth channel, whose cosine is the same for any two heights above the table's.
    """
    grid = torch.linspace(0.0, HEIGHT_KERNEL_TOP_M, levels, device=depth.device, dtype=depth.dtype).view(1, -1, 1, 1)
    sigma = 0.5 * HEIGHT_KERNEL_TOP_M / (levels - 1)
    responses = torch.exp(-0.5 * ((depth.clamp(0.0, HEIGHT_KERNEL_TOP_M) - grid) / sigma) ** 2)
    return responses / responses.norm(dim=1, keepdim=True).clamp_min(1e-12)


def colour_kernels(color: torch.Tensor, levels: int) -> torch.Tensor:
    """Colour -> unit vector of Gaussian-kernel responses to a grid of prototype colours.

    Prototypes: every (r, g, b) with each of r, g, b in {0, 1/(L-1), ..., 1}; sigma = 1 / (2 (L - 1)),
    half the spacing, so that neighbouring prototypes overlap. Shapes: color [N, 3, H, W] in [0, 1]
    -> [N, L^3, H, W], each pixel's vector of unit length (``PixelFeatures``' doc: why). The kernel
    is separable, exp(-|c - p|^2 / 2 sigma^2) = the product over r, g, b of a 1-D kernel, and so is
    the vector's length: the vector is the outer product of three unit 1-D vectors.
    """
    r, g, b = _axis_kernels(color, levels).permute(3, 0, 4, 1, 2)  # [N, L, H, W] each
    joint = r[:, :, None, None] * g[:, None, :, None] * b[:, None, None, :]  # [N, L, L, L, H, W]
    return joint.flatten(1, 3)


def pooled_colour_kernels(color: torch.Tensor, levels: int, stride: int) -> torch.Tensor:
    """``colour_kernels`` averaged over ``stride`` x ``stride`` cells, without the per-pixel L^3 map.

    [N, 3, H, W] -> [N, L^3, H/s, W/s], equal to ``avg_pool2d(colour_kernels(color, L), s)``: the
    mean over a cell's P pixels of r (x) g (x) b is one batched matrix product of the cell's
    [L^2, P] outer products r (x) g with its [P, L] b, about 30 times faster on a CPU than building
    the L^3 channels per pixel (216 at L = 6) and pooling them.
    """
    n, _, height, width = color.shape
    h, w = height // stride, width // stride
    axes = _axis_kernels(color[..., : h * stride, : w * stride], levels)  # [N, H, W, 3, L]
    cells = axes.view(n, h, stride, w, stride, 3, levels).permute(0, 1, 3, 5, 2, 4, 6)
    cells = cells.reshape(n * h * w, 3, stride * stride, levels)  # [M, 3, P, L]
    r, g, b = cells.unbind(1)
    rg = (r.unsqueeze(3) * g.unsqueeze(2)).flatten(2)  # [M, P, L^2]
    joint = torch.bmm(rg.transpose(1, 2), b) / (stride * stride)  # [M, L^2, L]
    return joint.reshape(n, h, w, levels**3).permute(0, 3, 1, 2).contiguous()

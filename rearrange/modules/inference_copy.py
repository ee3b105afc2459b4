"""A trunk's inference copy: its body in channels-last layout, with every BatchNorm that directly
follows a convolution folded into that convolution, for eval-mode calls that need no gradient.

In eval mode a BatchNorm is a per-channel affine map with its running statistics, so a convolution
followed by one is a single convolution (as ``torch.nn.utils.fusion.fuse_conv_bn_weights`` computes it):

    W' = W * gamma / sqrt(var + eps),    b' = (b - mean) * gamma / sqrt(var + eps) + beta

Folding removes the BatchNorms' pass over every feature map and channels-last runs the convolutions
faster on a CPU (``rearrange bench decide --compare-folding`` and ``--compare-layouts`` measure both;
docs/reproduction.md has the numbers); both give the body's features up to float rounding. The pairs are found on the body's ``torch.fx`` graph: a BatchNorm2d whose input
is a Conv2d with no other user. A body that fx cannot trace, or whose folded copy does not reproduce
its features on a probe image, keeps its BatchNorms (channels-last only).

The copy holds its own tensors, outside any module tree, and ``refresh`` rewrites them from the body
(after an optimizer step or a weight load), recomputing the folded weights.
"""

from __future__ import annotations

import copy

import torch
from torch import nn


class InferenceCopy:
    """``body`` (eval mode, no gradient) as a faster module: ``copy.module(x)`` ~= ``body.eval()(x)``
    for channels-last ``x`` [N, 3, H, W]. ``folded`` lists the (convolution, BatchNorm) names folded;
    ``fold=False`` folds none (channels-last only, as ``rearrange bench decide --compare-folding`` times)."""

    def __init__(self, body: nn.Module, fold: bool = True):
        self.fold = fold
        with torch.no_grad():
            module = copy.deepcopy(body).requires_grad_(False).eval()
            folded, pairs = _fold(copy.deepcopy(module)) if fold else (module, [])
            if pairs and not _reproduces(folded, pairs, body, reference=module):
                folded, pairs = module, []
            self.module = folded.to(memory_format=torch.channels_last)
            self.folded: list[tuple[str, str]] = pairs
            self.signature = _signature(body)
            self.refresh(body)

    def matches(self, body: nn.Module) -> bool:
        """Whether ``body``'s tensors have the names, shapes, devices and dtypes this copy was built for
        (then ``refresh`` suffices; otherwise build a new copy)."""
        return _signature(body) == self.signature

    def refresh(self, body: nn.Module) -> None:
        """Rewrite the copy's tensors from ``body``'s current weights and running statistics."""
        _refresh(self.module, self.folded, body)


def _signature(body: nn.Module) -> tuple:
    tensors = [*body.named_parameters(), *body.named_buffers()]
    return tuple((name, t.shape, t.device, t.dtype) for name, t in tensors)


def _refresh(module: nn.Module, pairs: list[tuple[str, str]], body: nn.Module) -> None:
    """Write ``body``'s tensors into ``module`` (its copy), the folded pairs' convolutions recomputed
    (``fuse_conv_bn_weights``'s formula, written straight into the copy's channels-last weights)."""
    with torch.no_grad():
        for conv_name, norm_name in pairs:
            conv, norm = body.get_submodule(conv_name), body.get_submodule(norm_name)
            target = module.get_submodule(conv_name)
            scale = norm.weight * torch.rsqrt(norm.running_var + norm.eps)  # [C_out]
            torch.mul(conv.weight, scale.view(-1, 1, 1, 1), out=target.weight)
            shift = -norm.running_mean if conv.bias is None else conv.bias - norm.running_mean
            torch.addcmul(norm.bias, shift, scale, out=target.bias)
        folded_convs = {conv_name for conv_name, _ in pairs}
        source = {**dict(body.named_parameters()), **dict(body.named_buffers())}
        for name, tensor in [*module.named_parameters(), *module.named_buffers()]:
            if name.rpartition(".")[0] not in folded_convs:
                tensor.copy_(source[name])


def _fold(module: nn.Module) -> tuple[nn.Module, list[tuple[str, str]]]:
    """(``module`` as an fx GraphModule with each Conv2d -> BatchNorm2d pair folded into the Conv2d,
    the pairs' names), or (``module``, []) where there is nothing to fold or fx cannot trace it."""
    try:
        traced = torch.fx.symbolic_trace(module)
    except Exception:  # data-dependent control flow: no folding
        return module, []
    modules = dict(traced.named_modules())
    pairs = []
    for node in list(traced.graph.nodes):
        norm = modules.get(node.target) if node.op == "call_module" else None
        source = node.args[0] if node.args else None
        if not (isinstance(norm, nn.BatchNorm2d) and norm.track_running_stats and isinstance(source, torch.fx.Node)):
            continue
        conv = modules.get(source.target) if source.op == "call_module" else None
        if not isinstance(conv, nn.Conv2d) or len(source.users) != 1:
            continue
        if conv.bias is None:  # the folded convolution needs a bias
            conv.bias = nn.Parameter(torch.zeros_like(norm.running_mean), requires_grad=False)
        node.replace_all_uses_with(source)
        traced.graph.erase_node(node)
        pairs.append((source.target, node.target))
    if not pairs:
        return module, []
    traced.graph.lint()
    traced.recompile()
    traced.delete_all_unused_submodules()
    return traced, pairs


def _reproduces(folded: nn.Module, pairs: list[tuple[str, str]], body: nn.Module, reference: nn.Module) -> bool:
    """Whether ``folded``, its weights written from ``body``, gives the features of ``reference`` (the
    body's unfolded eval-mode copy) on a random probe image: a trace that misread the body's control
    flow does not."""
    _refresh(folded, pairs, body)
    parameter = next(body.parameters())
    probe = torch.randn(1, 3, 64, 64, generator=torch.Generator().manual_seed(0))
    probe = probe.to(parameter.device, parameter.dtype)
    try:
        expected, got = reference(probe), folded(probe)
    except Exception:
        return False
    scale = float(expected.abs().max()) or 1.0
    return expected.shape == got.shape and float((expected - got).abs().max()) <= 1e-4 * scale

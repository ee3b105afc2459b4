"""``rearrange bench decide``: the time and memory of one decision per backbone and mode.

One decision = one call of the Q network on a batch of 1 observation: all three heads, all R
rotations, at --size x --size (default 224 x 224, R = 16). Random initialisation (timing does not
depend on the weights). In fast mode the goal stays the same across calls, as within an episode, so
its features come from the cache after the warm-up call; the current and pre-grasp heightmaps are new
at every call. Each (backbone, mode) runs in a fresh process, so that ``peak_rss_mb`` (the process's
``ru_maxrss``, which includes the Python/torch runtime) belongs to that row alone.

Usage: ``python -m rearrange.bench.decide [--backbones densenet121,resnet18] [--modes fast] [--json]``.
With ``--json`` the last line of stdout is one JSON list of rows such as
``{"backbone": "densenet121", "mode": "fast", "median_ms": 240.0, "peak_rss_mb": 2100, ...}``.

``--compare-layouts`` alternates every timed decision between the trunks' inference copy (what every
eval-mode decision without gradient uses: channels-last, BatchNorms folded into their convolutions,
``rearrange.modules.inference_copy``) and their own layout, on the same network, and adds
``default_layout_median_ms`` / ``default_layout_min_ms`` / ``default_layout_trunk_median_ms`` to the
row: a paired measurement, since identical runs on a shared machine differ by more than the layouts
do. ``--compare-folding`` does the same against the inference copy without folding (``unfolded_*``).

Every row also has ``trunk_median_ms`` (the feature extractors' calls within a decision),
``trunk_gflop`` (their FLOPs per decision, as ``torch.utils.flop_counter`` counts them) and
``trunk_gflop_per_s``, beside ``conv_gflop_per_s``, the rate of one channels-last 3 x 3 convolution of
a trunk's middle layer in the same process: how close the trunks run to what the hardware does.

``--train-step`` times one training step instead: ``RearrangementLoss`` forward + backward on a batch
of ``--batch`` transitions (default 4; the executed primitives cycle GRASP, PUSH, PLACE), network in
train mode, GRASP mirror on (``symmetric_grasp``, as the trainer's default) when R is even, label =
the immediate reward. Each repeat times the full-maps loss (``executed_only=False``) and the
executed-only loss (the default) back to back on the same network and batch, so that a contended
CPU slows both alike; rows report both medians, the speedup and the trunk images per trunk per step.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import resource
import statistics
import sys
import time

from rearrange.modules.config import BACKBONES, FAST_FRAMES, MODES


def _csv(allowed):
    def parse(text: str) -> list[str]:
        values = [v.strip() for v in text.split(",") if v.strip()]
        bad = [v for v in values if v not in allowed]
        if bad or not values:
            raise argparse.ArgumentTypeError(f"{text!r}: allowed a comma-separated subset of {list(allowed)}")
        return values

    return parse


class _Flatten(argparse.Action):
    """``--modes fast faithful`` and ``--modes fast,faithful`` both give ['fast', 'faithful']."""

    def __call__(self, parser, namespace, values, option_string=None):
        setattr(namespace, self.dest, [v for group in values for v in group])


def add_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Options of ``rearrange bench decide`` (the CLI mounts this; ``main`` uses it too)."""
    parser.add_argument(
        "--backbones",
        type=_csv(BACKBONES),
        nargs="+",
        action=_Flatten,
        default=list(BACKBONES),
        help=f"comma- or space-separated, from {','.join(BACKBONES)} (default: all)",
    )
    parser.add_argument(
        "--modes",
        type=_csv(MODES),
        nargs="+",
        action=_Flatten,
        default=list(MODES),
        help="comma- or space-separated: faithful,fast",
    )
    parser.add_argument("--repeats", type=int, default=3, help="timed decisions per row (median reported)")
    parser.add_argument("--warmup", type=int, default=1, help="untimed decisions first (fills the goal cache)")
    parser.add_argument("--size", type=int, default=224, help="heightmap side in pixels (multiple of 32)")
    parser.add_argument("--rotations", type=int, default=16, help="R")
    parser.add_argument("--fast-frames", type=int, default=4, choices=FAST_FRAMES, help="F of fast mode")
    parser.add_argument("--device", default="cpu", help="cpu, cuda, cuda:1, ...")
    parser.add_argument("--threads", type=int, default=None, help="torch.set_num_threads (default: torch's)")
    parser.add_argument("--json", action="store_true", help="print the rows as one JSON list on the last line")
    parser.add_argument(
        "--train-step",
        action="store_true",
        help="time one loss forward+backward, full maps vs executed-only, instead of a decision",
    )
    parser.add_argument("--batch", type=int, default=4, help="transitions per training step (--train-step)")
    parser.add_argument(
        "--compare-layouts",
        action="store_true",
        help="alternate each timed decision between the trunks' inference copy (the "
        "default) and their own layout, on the same network: a paired measurement (default_layout_* fields)",
    )
    parser.add_argument(
        "--compare-folding",
        action="store_true",
        help="alternate each timed decision between the inference copy with BatchNorms folded into "
        "their convolutions (the default) and without, on the same network: a paired measurement "
        "(unfolded_* fields)",
    )
    parser.add_argument(
        "--config",
        default=None,
        help="a training config YAML: measure exactly the network it trains (backbone, stride, place "
        "features, mode, R, heightmap size) instead of --backbones/--modes/--size/--rotations",
    )
    return parser


def _config_job(path: str) -> dict:
    """The network fields and heightmap size of training config ``path`` (weights: none, random init)."""
    from dataclasses import asdict, replace

    from rearrange.training import load_config

    cfg = load_config(path)
    model = asdict(replace(cfg.model, weights=None))
    return dict(
        backbone=model["backbone"],
        mode=model["mode"],
        size=cfg.env.heightmap_pixels,
        rotations=model["num_rotations"],
        fast_frames=model["fast_frames"],
        model=model,
    )


def run(args: argparse.Namespace) -> int:
    """Measure every (backbone, mode), print a table (and JSON). Returns a process exit code."""
    if args.repeats < 1 or args.warmup < 0:
        print(f"--repeats={args.repeats} must be >= 1 and --warmup={args.warmup} >= 0", file=sys.stderr)
        return 2
    if args.size % 32 or args.size < 32:
        print(f"--size={args.size} must be a positive multiple of 32", file=sys.stderr)
        return 2
    if args.rotations % args.fast_frames and "fast" in args.modes:
        print(f"--rotations={args.rotations} must be a multiple of --fast-frames={args.fast_frames}", file=sys.stderr)
        return 2
    train_step = getattr(args, "train_step", False)
    batch = getattr(args, "batch", 4)
    if train_step and batch < 1:
        print(f"--batch={batch} must be >= 1", file=sys.stderr)
        return 2
    config_path = getattr(args, "config", None)
    compare_layouts = getattr(args, "compare_layouts", False)
    compare_folding = getattr(args, "compare_folding", False)
    if train_step and (compare_layouts or compare_folding):
        print(
            "--compare-layouts and --compare-folding time decisions; the learning step always uses the "
            "trunks themselves (own layout, BatchNorms unfolded)",
            file=sys.stderr,
        )
        return 2
    if train_step and config_path is not None:
        print(
            "--config times a decision; a config's training iterations: rearrange bench train --config", file=sys.stderr
        )
        return 2
    context = mp.get_context("spawn")
    common = dict(device=args.device, repeats=args.repeats, warmup=args.warmup, threads=args.threads)
    if config_path is not None:
        jobs = [dict(_config_job(config_path), **common)]
    else:
        jobs = [
            dict(
                backbone=backbone,
                mode=mode,
                size=args.size,
                rotations=args.rotations,
                fast_frames=args.fast_frames,
                **common,
            )
            for backbone in args.backbones
            for mode in args.modes
        ]
    rows = []
    for job in jobs:
        if train_step:
            job.update(train_step=True, batch=batch)
        else:
            job.update(compare_layouts=compare_layouts, compare_folding=compare_folding)
        row = _in_fresh_process(context, job)
        if config_path is not None:
            row["config"] = config_path
        rows.append(row)
    (_print_train_table if train_step else _print_table)(rows)
    if args.json:
        print(json.dumps(rows))
    return 0


def _in_fresh_process(context, job: dict) -> dict:
    """Run ``_measure(**job)`` in a new interpreter, so that its peak RSS is the row's alone."""
    receiver, sender = context.Pipe(duplex=False)
    process = context.Process(target=_measure_into, args=(sender, job))
    process.start()
    sender.close()
    result = receiver.recv()
    process.join()
    if isinstance(result, BaseException):
        raise result
    return result


def _measure_into(sender, job: dict) -> None:
    try:
        job = dict(job)
        measure = _measure_train_step if job.pop("train_step", False) else _measure
        sender.send(measure(**job))
    except BaseException as err:  # hand the error to the parent, which re-raises it
        sender.send(err)
    finally:
        sender.close()


def _time_variants(network, variants: dict, size, device, warmup: int, calls: int, trunk_calls, goal, label: str):
    """ms of each decision after ``warmup``, and of its trunk calls, per variant ({name:
    (channels_last_inference, fold_batch_norms)}), the variants back to back so that contention
    slows all alike; new current and pre-grasp views at every call."""
    import torch
    from tqdm import tqdm

    from rearrange.modules.backbones import Trunk

    trunks = [m for m in network.modules() if isinstance(m, Trunk)]
    scenes = [(_scene(size, device), _scene(size, device)) for _ in range(calls * len(variants))]
    grasp_pixel = torch.tensor([[0, size // 2, size // 2]], device=device)
    timings = {name: [] for name in variants}
    trunk_timings = {name: [] for name in variants}
    with torch.no_grad():
        for i in tqdm(range(calls), desc=label, file=sys.stderr, leave=False):
            for j, (name, (channels_last, fold)) in enumerate(variants.items()):
                for trunk in trunks:
                    trunk.channels_last_inference, trunk.fold_batch_norms = channels_last, fold
                (color, depth), (grasp_color, grasp_depth) = scenes[i * len(variants) + j]
                trunk_calls.restart()
                _sync(device)
                start = time.perf_counter()
                network(color, depth, goal[0], goal[1], grasp_color, grasp_depth, grasp_pixel)
                _sync(device)
                if i >= warmup:
                    timings[name].append((time.perf_counter() - start) * 1000.0)
                    trunk_timings[name].append(trunk_calls.seconds * 1000.0)
    return timings, trunk_timings


def _measure(
    backbone,
    mode,
    size,
    rotations,
    fast_frames,
    device,
    repeats,
    warmup,
    threads,
    model=None,
    compare_layouts=False,
    compare_folding=False,
) -> dict:
    import torch

    from rearrange.modules.config import QNetConfig
    from rearrange.modules.qnet import RearrangeQNetwork

    if threads:
        torch.set_num_threads(threads)
    base_rss_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # runtime, before any model
    torch.manual_seed(0)
    if model is not None:  # a training config's network, field for field (--config)
        config = QNetConfig(**dict(model, device=device))
    else:
        config = QNetConfig(
            backbone=backbone, mode=mode, num_rotations=rotations, fast_frames=fast_frames, device=device
        )
    network = RearrangeQNetwork(config).eval()
    goal = _scene(size, device)
    calls = warmup + repeats
    # the trunks' inference copy (the default); with --compare-layouts also the trunks' own layout,
    # with --compare-folding also the copy without folded BatchNorms: (channels_last_inference, fold)
    variants = {"inference": (True, True)}
    if compare_layouts:
        variants["default_layout"] = (False, True)
    if compare_folding:
        variants["unfolded"] = (True, False)
    trunk_calls = _TrunkClock(network, device)
    timings, trunk_timings = _time_variants(
        network, variants, size, device, warmup, calls, trunk_calls, goal, label=f"{backbone}/{mode}"
    )
    trunk_calls.remove()
    trunk_gflop = trunk_calls.gflop()  # of the last decision's trunk calls, as every timed one makes
    frames = rotations if mode == "faithful" else fast_frames
    observations = 3 if mode == "faithful" else 2  # fast: the goal's features come from the cache
    row = {
        "backbone": backbone,
        "mode": mode,
        "median_ms": round(statistics.median(timings["inference"]), 1),
        "min_ms": round(min(timings["inference"]), 1),
        "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0),
        "base_rss_mb": round(base_rss_mb),
        "trunk_images": observations * frames,  # per trunk (colour and depth each) per decision
        # the trunks' share of a decision, and the rate of their arithmetic (FLOPs as torch counts them)
        "trunk_median_ms": round(statistics.median(trunk_timings["inference"]), 1),
        "trunk_gflop": round(trunk_gflop, 2),
        "trunk_gflop_per_s": round(trunk_gflop / (statistics.median(trunk_timings["inference"]) / 1000.0), 1),
        "conv_gflop_per_s": round(_convolution_rate(device), 1),
        "rotations": rotations,
        "size": size,
        "repeats": repeats,
        "device": str(device),
        "threads": torch.get_num_threads(),
    }
    for name in variants:
        if name != "inference":
            row[f"{name}_median_ms"] = round(statistics.median(timings[name]), 1)
            row[f"{name}_min_ms"] = round(min(timings[name]), 1)
            row[f"{name}_trunk_median_ms"] = round(statistics.median(trunk_timings[name]), 1)
    if str(device).startswith("cuda"):
        row["peak_cuda_mb"] = round(torch.cuda.max_memory_allocated() / 2**20)
    return row


def _measure_train_step(backbone, mode, size, rotations, fast_frames, device, repeats, warmup, threads, batch) -> dict:
    """Median ms of one loss forward + backward, full maps vs executed-only, on the same network and batch."""
    import torch

    from rearrange.envs.actions import Primitive, encode_action
    from rearrange.modules.config import QNetConfig
    from rearrange.modules.qnet_module import RearrangeQNet
    from rearrange.objectives.loss import RearrangementLoss
    from rearrange.testing import random_transition

    if threads:
        torch.set_num_threads(threads)
    base_rss_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    torch.manual_seed(0)
    config = QNetConfig(backbone=backbone, mode=mode, num_rotations=rotations, fast_frames=fast_frames, device=device)
    qnet = RearrangeQNet(config).train()
    generator = torch.Generator().manual_seed(0)
    td = random_transition(batch, size, rotations, generator=generator)
    cycle = (Primitive.GRASP, Primitive.PUSH, Primitive.PLACE)
    primitives = torch.tensor([int(cycle[n % 3]) for n in range(batch)])
    held = primitives == Primitive.PLACE
    td["primitive_mask"] = torch.stack([~held, ~held, held], dim=1)
    rotation = torch.randint(0, rotations, (batch,), generator=generator)
    row, col = (torch.randint(size // 8, size - size // 8, (batch,), generator=generator) for _ in range(2))
    td["action"] = encode_action(primitives, rotation, row, col, rotations, size, size)
    td = td.to(device)
    symmetric = rotations % 2 == 0
    losses = {
        name: RearrangementLoss(qnet, symmetric_grasp=symmetric, executed_only=name == "executed")
        for name in ("full", "executed")
    }
    images = {"count": 0}
    qnet.network.features.register_forward_pre_hook(
        lambda _, args: images.__setitem__("count", images["count"] + args[0].shape[0])
    )
    timings = {name: [] for name in losses}
    trunk_images = {}
    for i in range(warmup + repeats):
        for name, loss in losses.items():  # back to back: contention slows both alike
            qnet.zero_grad(set_to_none=True)
            images["count"] = 0
            _sync(device)
            start = time.perf_counter()
            loss(td.clone())["loss"].backward()
            _sync(device)
            if i >= warmup:
                timings[name].append((time.perf_counter() - start) * 1000.0)
            trunk_images[name] = images["count"]
    full, executed = statistics.median(timings["full"]), statistics.median(timings["executed"])
    row = {
        "backbone": backbone,
        "mode": mode,
        "batch": batch,
        "primitives": [Primitive(int(p)).name for p in primitives],
        "symmetric_grasp": symmetric,
        "full_train_ms": round(full, 1),
        "executed_train_ms": round(executed, 1),
        "speedup": round(full / executed, 2),
        "full_min_ms": round(min(timings["full"]), 1),
        "executed_min_ms": round(min(timings["executed"]), 1),
        "trunk_images_full": trunk_images["full"],  # per trunk (colour and depth each) per step
        "trunk_images_executed": trunk_images["executed"],
        "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0),
        "base_rss_mb": round(base_rss_mb),
        "rotations": rotations,
        "fast_frames": fast_frames if mode == "fast" else None,
        "size": size,
        "repeats": repeats,
        "device": str(device),
        "threads": torch.get_num_threads(),
    }
    if str(device).startswith("cuda"):
        row["peak_cuda_mb"] = round(torch.cuda.max_memory_allocated() / 2**20)
    return row


def _scene(size: int, device):
    """A random tabletop: a few coloured boxes 1-6 cm tall on an empty table."""
    import torch

    color = torch.full((1, 3, size, size), 0.2, device=device)
    depth = torch.zeros(1, 1, size, size, device=device)
    for _ in range(5):
        top, left = torch.randint(0, size - size // 8, (2,)).tolist()
        side = size // 10
        color[..., top : top + side, left : left + side] = torch.rand(3, 1, 1, device=device)
        depth[..., top : top + side, left : left + side] = 0.01 + 0.05 * torch.rand(1, device=device)
    return color, depth


class _TrunkClock:
    """Times the feature extractors' calls within one decision (forward hooks) and counts their FLOPs."""

    def __init__(self, network, device):
        from rearrange.modules.backbones import FeatureExtractor

        self.device = device
        self.extractors = [m for m in network.modules() if isinstance(m, FeatureExtractor)]
        self.handles = []
        for extractor in self.extractors:
            self.handles.append(extractor.register_forward_pre_hook(self._before))
            self.handles.append(extractor.register_forward_hook(self._after))
        self.restart()

    def restart(self) -> None:
        self.seconds, self.calls = 0.0, []

    def _before(self, module, args) -> None:
        _sync(self.device)
        self.calls.append((module, args[0].shape, args[1].shape))
        self._start = time.perf_counter()

    def _after(self, module, args, output) -> None:
        _sync(self.device)
        self.seconds += time.perf_counter() - self._start

    def remove(self) -> None:
        for handle in self.handles:
            handle.remove()

    def gflop(self) -> float:
        """FLOPs of the recorded calls, replayed on zeros under torch's ``FlopCounterMode``."""
        import torch
        from torch.utils.flop_counter import FlopCounterMode

        counter = FlopCounterMode(display=False)
        with torch.no_grad(), counter:
            for module, color_shape, depth_shape in self.calls:
                device = next(module.parameters()).device
                module(torch.zeros(color_shape, device=device), torch.zeros(depth_shape, device=device))
        return counter.get_total_flops() / 1e9


def _convolution_rate(device, repeats: int = 10) -> float:
    """GFLOP/s of one channels-last 3 x 3 convolution, 256 -> 256 channels on 4 x 28 x 28 (a trunk's
    middle layer), with this process's threads: about the best the trunks' arithmetic can do here."""
    import torch

    conv = torch.nn.Conv2d(256, 256, 3, padding=1, bias=False, device=device).eval()
    conv = conv.to(memory_format=torch.channels_last)
    x = torch.randn(4, 256, 28, 28, device=device).contiguous(memory_format=torch.channels_last)
    seconds = []
    with torch.no_grad():
        for i in range(repeats + 2):
            _sync(device)
            start = time.perf_counter()
            conv(x)
            _sync(device)
            if i >= 2:
                seconds.append(time.perf_counter() - start)
    return 2 * 4 * 256 * 256 * 9 * 28 * 28 / statistics.median(seconds) / 1e9


def _sync(device) -> None:
    import torch

    if str(device).startswith("cuda"):
        torch.cuda.synchronize()


def _print_table(rows: list[dict]) -> None:
    header = (
        f"{'backbone':<12} {'mode':<9} {'median ms':>10} {'min ms':>9} {'peak RSS MB':>12} "
        f"{'of which runtime':>17} {'trunk imgs':>11} {'trunk ms':>9} {'GFLOP/s':>8}"
    )
    print(header)
    print("-" * len(header))
    for row in rows:
        print(
            f"{row['backbone']:<12} {row['mode']:<9} {row['median_ms']:>10.1f} {row['min_ms']:>9.1f} "
            f"{row['peak_rss_mb']:>12} {row['base_rss_mb']:>17} {row['trunk_images']:>11} "
            f"{row['trunk_median_ms']:>9.1f} {row['trunk_gflop_per_s']:>8.1f}"
        )
    by_backbone = {}
    for row in rows:
        by_backbone.setdefault(row["backbone"], {})[row["mode"]] = row["median_ms"]
    for backbone, modes in by_backbone.items():
        if "faithful" in modes and "fast" in modes:
            print(f"{backbone}: fast is {modes['faithful'] / modes['fast']:.1f}x faster than faithful")
    for row in rows:
        if "default_layout_median_ms" in row:
            print(
                f"{row['backbone']}/{row['mode']}: the trunks' own layout {row['default_layout_median_ms']:.1f} ms, "
                f"channels-last inference {row['median_ms']:.1f} ms "
                f"({row['default_layout_median_ms'] / row['median_ms']:.2f}x, paired)"
            )
        if "unfolded_median_ms" in row:
            print(
                f"{row['backbone']}/{row['mode']}: BatchNorms unfolded {row['unfolded_median_ms']:.1f} ms, "
                f"folded {row['median_ms']:.1f} ms ({row['unfolded_median_ms'] / row['median_ms']:.2f}x, paired)"
            )


def _print_train_table(rows: list[dict]) -> None:
    header = (
        f"{'backbone':<12} {'mode':<9} {'batch':>5} {'full ms':>10} {'executed ms':>12} {'speedup':>8} "
        f"{'trunk imgs full':>16} {'executed':>9}"
    )
    print(header)
    print("-" * len(header))
    for row in rows:
        print(
            f"{row['backbone']:<12} {row['mode']:<9} {row['batch']:>5} {row['full_train_ms']:>10.1f} "
            f"{row['executed_train_ms']:>12.1f} {row['speedup']:>7.2f}x {row['trunk_images_full']:>16} "
            f"{row['trunk_images_executed']:>9}"
        )
    if rows:
        print(f"one loss forward+backward per step; batch primitives {', '.join(rows[0]['primitives'])}")


def main(argv: list[str] | None = None) -> int:
    parser = add_arguments(argparse.ArgumentParser(prog="rearrange bench decide", description=__doc__.split("\n")[0]))
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())

"""``rearrange bench train``: whole training iterations per second of a short real run of a config.

It trains ``--iterations`` iterations of ``--config`` from scratch in a temporary run directory
(wandb disabled, no checkpoint or image before the end; everything else as ``rearrange train``),
and reports iterations per second with the time split into the three parts of an iteration:

* ``env``: the primitive in the simulator (``env.step``: motion, physics, rendering, heightmaps)
  and the resets at episode ends;
* ``decision``: the epsilon-greedy actor's forward pass (``Trainer.act``);
* ``learn``: one learning step (``Trainer.learn``: sampling the replay, loss, backward, optimizer,
  priorities).

With ``collection.workers=N`` (N > 1) the simulation and the decisions run in the workers, in
parallel with learning: ``env`` is then the learner's wait for their transitions, ``decision`` is 0,
and the workers' start (a few seconds per ``trainer.run``) is left out.

Unlike ``rearrange bench decide --train-step``, which times the learning step alone on synthetic
inputs, this is the loop ``rearrange train`` runs. The first ``--warmup`` iterations are not timed
(the first decision and step pay for allocations).
"""

from __future__ import annotations

import argparse
import json
import tempfile


def add_arguments(parser: argparse.ArgumentParser):
    parser.add_argument("--config", required=True, help="training config YAML (e.g. experiments/cpu.yaml)")
    parser.add_argument("--iterations", type=int, default=60, help="timed iterations (default 60)")
    parser.add_argument("--warmup", type=int, default=5, help="untimed iterations first")
    parser.add_argument("--threads", type=int, default=None, help="torch.set_num_threads (default: the config's)")
    parser.add_argument("--json", action="store_true", help="print one JSON object as the last line")
    parser.add_argument("override", nargs="*", help="config overrides, section.key=value, as for train")


def run(args) -> int:
    from rearrange.training import Trainer, load_config

    if args.iterations < 1 or args.warmup < 0:
        raise ValueError(f"--iterations={args.iterations} must be >= 1 and --warmup={args.warmup} >= 0")
    if args.threads is not None and args.threads < 1:
        raise ValueError(f"--threads={args.threads} must be >= 1")
    total = args.warmup + args.iterations
    overrides = [
        *args.override,
        f"iterations={total}",
        "logging.wandb=disabled",
        f"checkpoint_every={total}",
        f"logging.image_every={total + 1}",
    ]
    if args.threads is not None:
        overrides.append(f"num_threads={args.threads}")
    cfg = load_config(args.config, overrides)
    with tempfile.TemporaryDirectory(prefix="rearrange-bench-train-") as run_dir:
        trainer = Trainer(cfg, run_dir)
        try:
            trainer.run(stop_after=args.warmup)
            before = dict(trainer.seconds)
            trainer.run()
        finally:
            trainer.close()
    seconds = {part: trainer.seconds[part] - before[part] for part in before}
    timed = sum(seconds.values())
    row = {
        "config": args.config,
        "iterations": args.iterations,
        "iterations_per_s": round(args.iterations / timed, 3),
        "ms_per_iteration": {part: round(1000 * s / args.iterations, 1) for part, s in seconds.items()},
        "share": {part: round(s / timed, 3) for part, s in seconds.items()},
        "threads": _threads(),
    }
    print(
        f"{args.config}: {row['iterations_per_s']} iterations/s over {args.iterations} iterations; "
        + ", ".join(f"{part} {ms} ms" for part, ms in row["ms_per_iteration"].items())
    )
    if args.json:
        print(json.dumps(row))
    return 0


def _threads() -> int:
    import torch

    return torch.get_num_threads()

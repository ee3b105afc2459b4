"""``rearrange bench env``: primitives executed per second (physics + rendering), and peak memory.

Each repeat plays seeded episodes of ``EnvConfig``'s defaults (5-object ``general`` scenes) with the
oracle (a realistic mix of GRASP, PLACE and PUSH motions) through the one episode loop
(``rearrange.evaluation.run_episode``) until at least ``--primitives`` have run; the time of every ``env.step`` counts (motion, physics, rendering
and heightmaps), resets do not (they are reported separately). The median over repeats is reported.
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import time


def add_arguments(parser: argparse.ArgumentParser):
    from rearrange.envs.config import EnvConfig

    parser.add_argument("--robot", default=EnvConfig.robot)
    parser.add_argument("--primitives", type=int, default=20, help="primitives per repeat")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", action="store_true", help="print one JSON object as the last line")


def peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # Linux reports KiB


class StepTimer:
    """A ``run_episode`` observer that times ``env.reset`` and ``env.step`` alone (not the policy)."""

    def __init__(self, bar=None):
        self.bar, self.stepping, self.primitives, self.resets = bar, 0.0, 0, []
        self._start = 0.0

    def before_reset(self):
        self._start = time.perf_counter()

    def on_reset(self, td):
        self.resets.append(time.perf_counter() - self._start)

    def on_action(self, td):
        self._start = time.perf_counter()

    def on_step(self, td):
        self.stepping += time.perf_counter() - self._start
        self.primitives += 1
        if self.bar is not None:
            self.bar.update(1)


def run(args) -> int:
    from tqdm import tqdm

    from rearrange.envs import RearrangeEnv
    from rearrange.evaluation import run_episode
    from rearrange.policies import OraclePolicy

    env = RearrangeEnv(robot=args.robot, seed=args.seed)  # EnvConfig's defaults: 5-object general scenes
    policy = OraclePolicy(env)
    rates, reset_times = [], []
    with tqdm(total=args.repeats * args.primitives, desc=f"bench env ({args.robot})", unit="prim") as bar:
        for _ in range(args.repeats):
            timer = StepTimer(bar)
            while timer.primitives < args.primitives:
                timer.before_reset()
                run_episode(env, policy, observer=timer)
            rates.append(timer.primitives / timer.stepping)
            reset_times += timer.resets
    env.close()
    row = {
        "robot": args.robot,
        "primitives_per_s": round(statistics.median(rates), 3),
        "primitives_per_s_runs": [round(r, 3) for r in rates],
        "median_reset_s": round(statistics.median(reset_times), 3),
        "peak_rss_mb": round(peak_rss_mb(), 1),
    }
    print(
        f"robot {row['robot']}: {row['primitives_per_s']:.2f} primitives/s (median of {args.repeats} repeats of "
        f">= {args.primitives}), reset {row['median_reset_s']:.2f} s, peak RSS {row['peak_rss_mb']:.0f} MB"
    )
    if args.json:
        print(json.dumps(row))
    return 0

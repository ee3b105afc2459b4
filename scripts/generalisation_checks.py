"""The generalisation issue's checks on a finished generalisation table (``generalisation_table.py``).

Each cell with a threshold T (a completion rate) is compared with T itself and with
T - 2 * sqrt(T (1 - T) / n), the bound at its number of episodes n: own colours take the paper's
rate of their setting; one colour (grey) general-4 and general-7 90% and 75%; look-alikes general-4
90%; the mesh blocks 90% (18 of 20). The palette held out from training has no threshold.

    python scripts/generalisation_checks.py runs/generalisation_test_seed1/table.json --policy cpu_recipe_seed1
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from rearrange.evaluation.protocol import PAPER_RESULTS

# (object row, appearance) -> the threshold's completion rate; own colours: the paper's, per setting
THRESHOLDS = {
    **{(f"test families, {name}", "random"): paper[0][0] / 100 for name, paper in PAPER_RESULTS.items()},
    ("test families, general-4", "one"): 0.90,
    ("test families, general-7", "one"): 0.75,
    ("test families, general-4", "lookalike"): 0.90,
    ("mesh blocks, spread", "random"): 0.90,
}


def lower_bound(threshold: float, episodes: int) -> float:
    """T - 2 standard errors of a rate T measured on ``episodes`` episodes."""
    return threshold - 2 * math.sqrt(threshold * (1 - threshold) / episodes)


def checks(table: dict, policy: str) -> list[dict]:
    """One row per cell of ``policy`` that has a threshold, in the table's order."""
    rows = []
    for row in table["rows"]:
        key = (row["objects"], row["appearance"])
        if key not in THRESHOLDS or policy not in row:
            continue
        done, episodes = row[policy]
        threshold = THRESHOLDS[key]
        bound = lower_bound(threshold, episodes)
        rows.append(
            {
                "objects": key[0],
                "appearance": key[1],
                "completed": done,
                "episodes": episodes,
                "threshold": threshold,
                "bound": bound,
                "at_threshold": done / episodes >= threshold,
                "within_two_se": done / episodes >= bound,
            }
        )
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("table", type=Path, help="a generalisation_table.py table.json")
    parser.add_argument("--policy", required=True, help="the policy's column (a policy file's stem, or shipped)")
    args = parser.parse_args(argv)
    table = json.loads(args.table.read_text())
    columns = {name for row in table["rows"] for name in row if name not in ("objects", "appearance")}
    if args.policy not in columns:
        parser.error(f"--policy {args.policy!r} has no column in {args.table}; its columns: {sorted(columns)}")
    rows = checks(table, args.policy)
    print("| objects | appearance | completed | T | T - 2 se | at T | within 2 se |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r['objects']} | {r['appearance']} | {r['completed']}/{r['episodes']} | {100 * r['threshold']:.1f}% "
            f"| {100 * r['bound']:.1f}% | {'yes' if r['at_threshold'] else 'no'} "
            f"| {'yes' if r['within_two_se'] else 'no'} |"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())

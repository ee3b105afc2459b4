"""Two evaluations of the same seeds, episode by episode: which episodes the second completes that
the first does not (gained), and the other way round (lost), with a one-sided sign test on them.

    python scripts/compare_episodes.py runs/cand_dev/v8_one runs/cand_dev/trained_v8_h13_one

Each side is a results file (a ``protocol.json`` or one ``rearrange eval --out`` file) or a folder:
every results file under it, keyed by its path inside the folder, so that two generalisation tables'
cells (``generalisation_table.py --out-dir``, one policy's folder each) pair cell for cell. Episodes
pair by (file, setting, scenario seed); those only one side played are left out and counted.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from rearrange.evaluation.protocol import read_results


def completions(root: Path) -> dict[tuple[str, str], dict[int, bool]]:
    """{(file key, setting): {scenario seed: completed}}: ``root`` itself (key ""), or every results
    file under it, keyed by its path inside it (other JSON files, e.g. a table.json, are passed over)."""
    if root.is_file():
        files = {"": root}
    elif root.is_dir():
        files = {str(path.relative_to(root).with_suffix("")): path for path in sorted(root.rglob("*.json"))}
    else:
        raise SystemExit(f"{root}: no such results file or folder")
    out = {}
    for key, path in files.items():
        try:
            results = read_results(path)
        except ValueError:  # not a results file (JSONDecodeError is a ValueError too)
            if key == "":
                raise
            continue
        for setting, summary in results.items():
            out[(key, setting)] = {r["scenario_seed"]: bool(r["completed"]) for r in summary["records"]}
    return out


def sign_test(gained: int, lost: int) -> float:
    """One-sided sign test: P(at least ``gained`` of ``gained + lost`` fair coin flips)."""
    n = gained + lost
    return sum(math.comb(n, k) for k in range(gained, n + 1)) / 2**n if n else 1.0


def compare(first: Path, second: Path) -> list[dict]:
    """One row per (file, setting) both sides played, and a total row."""
    a, b = completions(first), completions(second)
    rows = []
    for cell in sorted(a.keys() & b.keys()):
        seeds = sorted(a[cell].keys() & b[cell].keys())
        row = {
            "cell": " / ".join(part for part in cell if part),
            "episodes": len(seeds),
            "first": sum(a[cell][s] for s in seeds),
            "second": sum(b[cell][s] for s in seeds),
            "gained": sum(b[cell][s] and not a[cell][s] for s in seeds),
            "lost": sum(a[cell][s] and not b[cell][s] for s in seeds),
            "unpaired": len(a[cell].keys() ^ b[cell].keys()),
        }
        rows.append(row)
    if not rows:
        raise SystemExit(f"{first} and {second} share no (file, setting) with episodes of the same seeds")
    total = {k: sum(r[k] for r in rows) for k in ("episodes", "first", "second", "gained", "lost", "unpaired")}
    rows.append({"cell": "total", **total})
    for row in rows:
        row["p_one_sided"] = sign_test(row["gained"], row["lost"])
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("first", type=Path, help="the baseline's results file or folder")
    parser.add_argument("second", type=Path, help="the candidate's, on the same seeds")
    args = parser.parse_args(argv)
    rows = compare(args.first, args.second)
    print("| cell | episodes | first | second | gained | lost | p (one-sided sign test) |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        unpaired = f" ({r['unpaired']} unpaired left out)" if r["unpaired"] else ""
        print(
            f"| {r['cell']} | {r['episodes']}{unpaired} | {r['first']} | {r['second']} | {r['gained']} | {r['lost']} "
            f"| {r['p_one_sided']:.2f} |"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())

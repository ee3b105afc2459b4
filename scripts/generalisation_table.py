"""The generalisation table: policies x (object set, appearance), each cell one ``rearrange eval`` run.

Rows: the generated families of a split under each appearance (own colours, one grey colour, the
held-out ``palette:tab10``, look-alikes), per setting, and mesh blocks (``rearrange scene generate``,
spread out) in their own colours and in grey. Columns: the policies given. Every cell is a committed
command (printed in the table's notes), run once; finished cells are read back, not re-run.

    python scripts/generalisation_table.py --split dev --seed 80000 --episodes 20 \\
        --policy shipped --policy oracle --out-dir runs/generalisation_dev

``--split dev`` plays ``--protocol ablation`` (general-4, general-7, swap) on the development
families, for choosing; ``--split test`` plays ``--protocol paper`` on the novel families, for
reported results only. Writes ``table.md`` and ``table.json`` into ``--out-dir``.
"""

from __future__ import annotations

import argparse
import json
import math
import shlex
import subprocess
import sys
from pathlib import Path

APPEARANCES = ("random", "one", "palette:tab10", "lookalike")
MESH_APPEARANCES = ("random", "one")
SPLITS = {"dev": ("ablation", "dev"), "test": ("paper", "test")}  # --split -> (protocol, shapes)


def policy_args(policy: str) -> list[str]:
    """``shipped`` / ``oracle`` / ``random``, or a path to a policy file."""
    if policy in ("shipped", "oracle", "random"):
        return ["--policy", policy]
    return ["--policy-file", policy]


def policy_name(policy: str) -> str:
    return Path(policy).stem if policy not in ("shipped", "oracle", "random") else policy


def run(command: list[str], log: Path) -> None:
    print("$ " + shlex.join(command), flush=True)
    with log.open("w") as out:
        status = subprocess.run(command, stdout=out, stderr=subprocess.STDOUT).returncode
    if status:
        raise SystemExit(f"{shlex.join(command)} failed ({status}); see {log}")


def generated_cell(policy: str, appearance: str, args, cell: Path) -> tuple[list[str], dict]:
    protocol, shapes = SPLITS[args.split]
    command = ["rearrange", "eval", *policy_args(policy), "--protocol", protocol, "--shapes", shapes]
    command += ["--appearance", appearance, "--seed", str(args.seed), "--episodes", str(args.episodes)]
    command += ["--workers", str(args.workers), "--out-dir", str(cell)]
    if not (cell / "protocol.json").is_file():
        cell.mkdir(parents=True, exist_ok=True)
        run(command, cell / "log.txt")
    results = json.loads((cell / "protocol.json").read_text())["results"]
    return command, {name: completed(r) for name, r in results.items()}


def mesh_cell(policy: str, appearance: str, scenes: Path, args, cell: Path) -> tuple[list[str], dict]:
    out = cell / "eval.json"
    command = ["rearrange", "eval", *policy_args(policy), "--scenes", str(scenes), "--appearance", appearance]
    command += ["--workers", str(args.workers), "--out", str(out)]
    if not out.is_file():
        cell.mkdir(parents=True, exist_ok=True)
        run(command, cell / "log.txt")
    result = json.loads(out.read_text())
    return command, {"mesh blocks, spread": completed(result)}


def completed(summary: dict) -> tuple[int, int]:
    """(completed episodes, episodes) of an eval summary."""
    return round(summary["completion_rate"] * summary["episodes"]), summary["episodes"]


def rate(done: int, total: int) -> str:
    p = done / total
    return f"{done}/{total} ({100 * p:.0f} ± {100 * math.sqrt(p * (1 - p) / total):.0f}%)"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--split", choices=sorted(SPLITS), required=True)
    parser.add_argument("--seed", type=int, required=True, help="seed base of every cell (and of the mesh scenes)")
    parser.add_argument("--episodes", type=int, default=20, help="episodes per setting")
    parser.add_argument("--policy", action="append", required=True, help="shipped, oracle, random or a policy file")
    parser.add_argument("--mesh-scenes", type=int, default=20, help="mesh-block scenes (0: no mesh rows)")
    parser.add_argument("--workers", default="2")
    parser.add_argument("--out-dir", type=Path, required=True)
    args = parser.parse_args(argv)

    cells, commands = {}, []
    scenes = args.out_dir / "mesh_scenes"
    if args.mesh_scenes and not scenes.is_dir():
        generate = ["rearrange", "scene", "generate", "--out", str(scenes), "--count", str(args.mesh_scenes)]
        generate += ["--num-objects", "4", "--seed", str(args.seed)]
        args.out_dir.mkdir(parents=True, exist_ok=True)
        run(generate, args.out_dir / "generate_log.txt")
        commands.append(shlex.join(generate))
    for policy in args.policy:
        name = policy_name(policy)
        for appearance in APPEARANCES:
            cell = args.out_dir / name / appearance.replace(":", "_")
            command, results = generated_cell(policy, appearance, args, cell)
            commands.append(shlex.join(command))
            for setting, value in results.items():
                cells.setdefault((f"{args.split} families, {setting}", appearance), {})[name] = value
        for appearance in MESH_APPEARANCES if args.mesh_scenes else ():
            cell = args.out_dir / name / f"mesh_{appearance}"
            command, results = mesh_cell(policy, appearance, scenes, args, cell)
            commands.append(shlex.join(command))
            for setting, value in results.items():
                cells.setdefault((setting, appearance), {})[name] = value

    names = [policy_name(p) for p in args.policy]
    lines = ["| objects | appearance | " + " | ".join(names) + " |", "|---|---|" + "---|" * len(names)]
    for (objects, appearance), row in cells.items():
        lines.append(f"| {objects} | {appearance} | " + " | ".join(rate(*row[n]) for n in names) + " |")
    lines += ["", "Completed episodes (rate ± standard error). Commands:", "", "```bash", *commands, "```"]
    (args.out_dir / "table.md").write_text("\n".join(lines) + "\n")
    rows = [{"objects": o, "appearance": a, **{n: list(v) for n, v in row.items()}} for (o, a), row in cells.items()]
    (args.out_dir / "table.json").write_text(
        json.dumps({"split": args.split, "seed": args.seed, "rows": rows}, indent=1)
    )
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())

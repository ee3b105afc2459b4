"""The generalisation table: policies x (object set, appearance), each cell one ``rearrange eval`` run.

Rows: the generated families of a split under each appearance (own colours, one grey colour, the
held-out ``palette:tab10``, look-alikes), per setting, and mesh blocks (``rearrange scene generate``,
spread out) in their own colours and in grey. Columns: the policies given. Every cell is a committed
command (printed in the table's notes), run once; finished cells are read back, not re-run.

    python scripts/generalisation_table.py --split dev --seed 80000 --episodes 20 \\
        --policy shipped --policy oracle --out-dir runs/generalisation_dev

``--split dev`` plays ``--protocol ablation`` (general-4, general-7, swap) on the development
families, for choosing; ``--split test`` plays ``--protocol paper`` on the novel families, for
reported results only. ``--cells reported`` plays every setting in the objects' own colours only, and
the settings of ``REPORTED_SETTINGS`` under the other appearances (the reported evaluation's cells,
half the episodes of the whole table). Writes ``table.md`` and ``table.json`` into ``--out-dir``.

    python scripts/generalisation_table.py --split test --seed 70000 --episodes 50 --cells reported \\
        --policy pretrained/cpu_recipe_seed0.pt --policy oracle --out-dir runs/generalisation_test
"""

from __future__ import annotations

import argparse
import json
import math
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

APPEARANCES = ("random", "one", "palette:tab10", "lookalike")
MESH_APPEARANCES = ("random", "one")
SPLITS = {"dev": ("ablation", "dev"), "test": ("paper", "test")}  # --split -> (protocol, shapes)
# --cells reported: the settings played under each appearance (None: the split's whole protocol)
REPORTED_SETTINGS = {
    "random": None,
    "one": ("general-4", "general-7"),
    "palette:tab10": ("general-4",),
    "lookalike": ("general-4",),
}


def policy_args(policy: str) -> list[str]:
    """``shipped`` / ``oracle`` / ``random``, or a path to a policy file."""
    if policy in ("shipped", "oracle", "random"):
        return ["--policy", policy]
    return ["--policy-file", policy]


def policy_name(policy: str) -> str:
    return Path(policy).stem if policy not in ("shipped", "oracle", "random") else policy


def executable(name: str) -> str:
    """``name`` on PATH, else beside this Python (a virtual environment that is not activated)."""
    found = shutil.which(name) or shutil.which(name, path=str(Path(sys.executable).parent))
    if found is None:
        raise SystemExit(f"{name!r} is neither on PATH nor beside {sys.executable}: install the package first")
    return found


def run(command: list[str], log: Path) -> None:
    print("$ " + shlex.join(command), flush=True)
    with log.open("w") as out:
        status = subprocess.run([executable(command[0]), *command[1:]], stdout=out, stderr=subprocess.STDOUT).returncode
    if status:
        raise SystemExit(f"{shlex.join(command)} failed ({status}); see {log}")


def ensure(command: list[str], result: Path, log: Path, args) -> bool:
    """Whether ``result`` is there: a finished cell is read back; a missing one is run, unless
    ``--read-only`` (the table so far: its row shows -)."""
    if not result.is_file() and not args.read_only:
        result.parent.mkdir(parents=True, exist_ok=True)
        run(command, log)
    if not result.is_file():
        args.missing.append(shlex.join(command))
    return result.is_file()


def generated_cells(policy: str, appearance: str, args, cell: Path) -> tuple[list[list[str]], dict]:
    """The split's protocol under ``appearance`` (one command), or, with ``--cells reported``, only the
    settings ``REPORTED_SETTINGS`` names for it (a command each)."""
    protocol, shapes = SPLITS[args.split]
    settings = REPORTED_SETTINGS[appearance] if args.cells == "reported" else None
    common = ["--shapes", shapes, "--appearance", appearance, "--seed", str(args.seed)]
    common += ["--episodes", str(args.episodes), "--workers", str(args.workers)]
    if settings is None:
        command = ["rearrange", "eval", *policy_args(policy), "--protocol", protocol, *common, "--out-dir", str(cell)]
        if not ensure(command, cell / "protocol.json", cell / "log.txt", args):
            return [command], {}
        results = json.loads((cell / "protocol.json").read_text())["results"]
        return [command], {name: completed(r) for name, r in results.items()}
    commands, results = [], {}
    for setting in settings:
        scenario, num_objects = setting.rsplit("-", 1)
        out = cell / f"{setting}.json"
        command = ["rearrange", "eval", *policy_args(policy), "--scenario", scenario, "--num-objects", num_objects]
        command += [*common, "--out", str(out)]
        commands.append(command)
        if ensure(command, out, cell / f"{setting}_log.txt", args):
            results[setting] = completed(json.loads(out.read_text()))
    return commands, results


def mesh_cell(policy: str, appearance: str, scenes: Path, args, cell: Path) -> tuple[list[str], dict]:
    out = cell / "eval.json"
    command = ["rearrange", "eval", *policy_args(policy), "--scenes", str(scenes), "--appearance", appearance]
    command += ["--workers", str(args.workers), "--out", str(out)]
    if not ensure(command, out, cell / "log.txt", args):
        return command, {}
    return command, {"mesh blocks, spread": completed(json.loads(out.read_text()))}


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
    parser.add_argument(
        "--cells", choices=("all", "reported"), default="all", help="reported: REPORTED_SETTINGS' settings only"
    )
    parser.add_argument(
        "--appearances", nargs="+", choices=APPEARANCES, default=APPEARANCES, help="of the families and mesh rows"
    )
    parser.add_argument("--mesh-only", action="store_true", help="the mesh-block rows alone (e.g. for the oracle)")
    parser.add_argument("--read-only", action="store_true", help="run nothing: the table of the finished cells")
    parser.add_argument("--workers", default="2")
    parser.add_argument("--out-dir", type=Path, required=True)
    args = parser.parse_args(argv)

    cells, commands = {}, []
    args.missing = []  # the commands of cells not run (--read-only)
    scenes = args.out_dir / "mesh_scenes"
    if args.mesh_only and not args.mesh_scenes:
        parser.error("--mesh-only needs mesh scenes (--mesh-scenes above 0)")
    if args.mesh_scenes and not scenes.is_dir() and not args.read_only:
        generate = ["rearrange", "scene", "generate", "--out", str(scenes), "--count", str(args.mesh_scenes)]
        generate += ["--num-objects", "4", "--seed", str(args.seed)]
        args.out_dir.mkdir(parents=True, exist_ok=True)
        run(generate, args.out_dir / "generate_log.txt")
        commands.append(shlex.join(generate))
    for policy in args.policy:
        name = policy_name(policy)
        for appearance in () if args.mesh_only else args.appearances:
            cell = args.out_dir / name / appearance.replace(":", "_")
            cell_commands, results = generated_cells(policy, appearance, args, cell)
            commands += [shlex.join(command) for command in cell_commands]
            for setting, value in results.items():
                cells.setdefault((f"{args.split} families, {setting}", appearance), {})[name] = value
        for appearance in [a for a in MESH_APPEARANCES if a in args.appearances] if args.mesh_scenes else ():
            cell = args.out_dir / name / f"mesh_{appearance}"
            command, results = mesh_cell(policy, appearance, scenes, args, cell)
            commands.append(shlex.join(command))
            for setting, value in results.items():
                cells.setdefault((setting, appearance), {})[name] = value

    names = [policy_name(p) for p in args.policy]
    args.out_dir.mkdir(parents=True, exist_ok=True)
    lines = ["| objects | appearance | " + " | ".join(names) + " |", "|---|---|" + "---|" * len(names)]
    for (objects, appearance), row in cells.items():
        lines.append(
            f"| {objects} | {appearance} | " + " | ".join(rate(*row[n]) if n in row else "-" for n in names) + " |"
        )
    ran = [command for command in commands if command not in args.missing]
    lines += ["", "Completed episodes (rate ± standard error). Commands:", "", "```bash", *ran, "```"]
    if args.missing:
        lines += ["", "Not run yet (-):", "", "```bash", *args.missing, "```"]
    (args.out_dir / "table.md").write_text("\n".join(lines) + "\n")
    rows = [{"objects": o, "appearance": a, **{n: list(v) for n, v in row.items()}} for (o, a), row in cells.items()]
    (args.out_dir / "table.json").write_text(
        json.dumps({"split": args.split, "seed": args.seed, "rows": rows}, indent=1)
    )
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())

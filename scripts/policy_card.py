"""Write the card of a shipped policy file (pretrained/<name>.json) from how it was made and its
protocol evaluations: the commands, the commit, the training time, and each protocol.json's result.

    .venv/bin/python scripts/policy_card.py pretrained/cpu_recipe_seed0.pt \
        --config experiments/cpu_recipe.yaml --seed 0 --commit COMMIT --training-minutes 55.2 \
        --train-command "rearrange train ..." --protocol runs/shipped_eval_panda/protocol.json \
        --protocol-command "rearrange eval ..." [--ur5-protocol ... --ur5-protocol-command ...]

The demo's caption and `rearrange eval`'s header quote the card (rearrange.policies.shipped).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def protocol_result(path: Path, command: str, shapes: str) -> dict:
    """One protocol.json's result: per setting completion (± standard error) and failure causes, and
    the total, with the seed base, shapes and robot its episodes were played with."""
    report = json.loads(path.read_text())
    settings, completed, episodes, records = {}, 0, 0, []
    for name, summary in report["results"].items():
        done = round(summary["completion_rate"] * summary["episodes"])
        completed, episodes = completed + done, episodes + summary["episodes"]
        records += summary["records"]
        settings[name] = {
            "completed": done,
            "episodes": summary["episodes"],
            "completion_rate": summary["completion_rate"],
            "completion_rate_stderr": summary["completion_rate_stderr"],
            "failure_causes": {k: v for k, v in summary["failure_causes"].items() if v},
        }
    per_setting = {s["episodes"] for s in settings.values()}
    if len(per_setting) != 1:
        raise ValueError(f"{path}: settings with different episode counts {sorted(per_setting)}")
    seeds = sorted({r["scenario_seed"] for r in records})
    robots = sorted({r["robot"] for r in records})
    return {
        "command": command,
        "label": report["label"],
        "seed_base": seeds[0],
        "shapes": shapes,
        "robot": robots[0] if len(robots) == 1 else robots,
        "episodes_per_setting": per_setting.pop(),
        "completed": completed,
        "episodes": episodes,
        "settings": settings,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("policy_file", type=Path)
    parser.add_argument("--config", required=True)
    parser.add_argument("--seed", type=int, required=True)
    parser.add_argument("--commit", required=True)
    parser.add_argument("--training-minutes", type=float, required=True)
    parser.add_argument("--training-machine", default="2-core AMD EPYC CPU, no GPU (num_threads=1, beside other work)")
    parser.add_argument("--train-command", required=True)
    parser.add_argument("--shapes", default="test", help="the shapes the protocols played (eval --protocol: test)")
    parser.add_argument("--protocol", type=Path, default=None)
    parser.add_argument("--protocol-command", default="")
    parser.add_argument("--ur5-protocol", type=Path, default=None)
    parser.add_argument("--ur5-protocol-command", default="")
    args = parser.parse_args()
    import torch

    blob = torch.load(args.policy_file, weights_only=True)
    card = {
        "policy_file": args.policy_file.name,
        "config": args.config,
        "seed": args.seed,
        "robot": blob["config"]["env"]["robot"],
        "iterations": blob["iteration"],
        "commit": args.commit,
        "train_command": args.train_command,
        "export_command": f"rearrange export {Path(blob['source']).parents[1]} --out {args.policy_file}",
        "training_wall_time_min": args.training_minutes,
        "training_machine": args.training_machine,
        "protocol": protocol_result(args.protocol, args.protocol_command, args.shapes) if args.protocol else None,
        "protocol_ur5": protocol_result(args.ur5_protocol, args.ur5_protocol_command, args.shapes)
        if args.ur5_protocol
        else None,
    }
    out = args.policy_file.with_suffix(".json")
    out.write_text(json.dumps(card, indent=1) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()

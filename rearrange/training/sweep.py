"""Sweeps: train a grid of experiment configs one after another and collect their results.

A sweep file lists runs, each an experiment config plus overrides; ``grid`` expands every
combination of the listed override values::

    name: ablations
    runs:
      - config: paper.yaml
      - config: ablation_resnet50.yaml
    grid:                      # optional: applied to every run above
      seed: [0, 1]
    overrides: [iterations=1000]

Runs whose run directory already holds a finished checkpoint are skipped, unfinished ones resumed,
so a sweep can be interrupted and started again. The summary (final moving-window metrics of every
run) goes to ``SWEEP_DIR/summary.json`` and ``summary.md``.
"""

from __future__ import annotations

import csv
import itertools
import json
from pathlib import Path

from .checkpoint import CheckpointManager
from .config import load_config, read_yaml


def expand(sweep: dict, base_dir: Path) -> list[tuple[str, Path, list[str]]]:
    """[(run name, config path, overrides)] for every run x grid point."""
    unknown = set(sweep) - {"name", "runs", "grid", "overrides"}
    if unknown:
        raise ValueError(f"unknown sweep key(s) {sorted(unknown)}: allowed ['grid', 'name', 'overrides', 'runs']")
    runs = sweep.get("runs") or []
    if not runs:
        raise ValueError("a sweep needs a non-empty 'runs' list")
    grid = sweep.get("grid") or {}
    keys = sorted(grid)
    points = list(itertools.product(*(grid[k] for k in keys))) or [()]
    out = []
    for run in runs:
        if set(run) - {"config", "overrides"}:
            raise ValueError(f"sweep run {run!r}: allowed keys are 'config' and 'overrides'")
        config = base_dir / run["config"]
        for point in points:
            overrides = list(sweep.get("overrides") or []) + list(run.get("overrides") or [])
            overrides += [f"{k}={v}" for k, v in zip(keys, point)]
            cfg = load_config(config, overrides)  # validate every run before training any
            # a run is named by its keys below their section: model.eq3.grasp=False -> _eq3_graspFalse
            suffix = "".join(f"_{k.split('.', 1)[-1].replace('.', '_')}{v}" for k, v in zip(keys, point))
            out.append((cfg.name + suffix, config, overrides))
    return out


def final_metrics(run_dir: Path) -> dict:
    rows = list(csv.DictReader(open(run_dir / "metrics.csv"))) if (run_dir / "metrics.csv").exists() else []
    if not rows:
        return {}
    last = rows[-1]
    return {k: (float(v) if v not in ("", None) else None) for k, v in last.items()}


def run_sweep(path: str | Path, sweep_dir: str | Path | None = None) -> dict:
    from .trainer import Trainer

    path = Path(path)
    sweep = read_yaml(path, what="sweep file") or {}
    if not isinstance(sweep, dict):
        raise ValueError(f"{path}: a sweep file must be a mapping with 'runs' (and 'grid', 'overrides', 'name')")
    runs = expand(sweep, path.parent)
    sweep_dir = Path(sweep_dir or Path("runs") / f"sweep_{sweep.get('name', path.stem)}")
    summary = {}
    for i, (name, config, overrides) in enumerate(runs, 1):
        run_dir = sweep_dir / name
        cfg = load_config(config, overrides + [f"name={name}"])
        latest = CheckpointManager(run_dir).latest() if (run_dir / "checkpoints").is_dir() else None
        finished = latest is not None and latest.name.endswith(f"{cfg.iterations:07d}")
        print(f"[{i}/{len(runs)}] {name}: " + ("done already" if finished else "training"))
        if not finished:
            trainer = Trainer(cfg, run_dir, resume=latest is not None)
            try:
                trainer.run()
            finally:
                trainer.close()
        summary[name] = {"config": str(config), "overrides": overrides, **final_metrics(run_dir)}
    sweep_dir.mkdir(parents=True, exist_ok=True)
    (sweep_dir / "summary.json").write_text(json.dumps(summary, indent=2))
    cols = ("grasp_success_rate", "grasp_after_push_success_rate", "completion_rate", "episode_steps", "loss")
    lines = ["| run | " + " | ".join(cols) + " |", "|---|" + "---|" * len(cols)]
    for name, s in summary.items():
        cells = ["–" if s.get(c) is None else f"{s[c]:.3f}" for c in cols]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    (sweep_dir / "summary.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return summary

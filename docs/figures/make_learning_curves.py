"""Learning curves of committed training runs: completion and GRASP success against iteration.

    .venv/bin/python docs/figures/make_learning_curves.py docs/data/*.csv --out docs/figures/learning_curves.png

Each CSV is a run's ``metrics.csv`` (the trainer's moving windows: ``completion_rate`` over the last
20 episodes, ``grasp_success_rate`` over the last ``logging.window`` GRASPs); the legend is the file
name without ``.csv``.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

from matplotlib.figure import Figure

PANELS = (
    ("completion_rate", "completion (training episodes, last 20)"),
    ("grasp_success_rate", "GRASP success (last 100 GRASPs)"),
)


def read(path: Path) -> dict[str, list[float]]:
    columns: dict[str, list[float]] = {}
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            if row.get("completion_rate") in ("", None):
                continue
            for key, value in row.items():
                columns.setdefault(key, []).append(float(value) if value not in ("", None) else float("nan"))
    return columns


def plot(paths: list[Path], out: Path) -> Path:
    fig = Figure(figsize=(11, 3.8))
    axes = fig.subplots(1, len(PANELS))
    # ten colours, then the same ten dashed: every run keeps a style of its own
    styles = [(f"C{i % 10}", "-" if i < 10 else "--") for i in range(len(paths))]
    for path, (color, line) in zip(paths, styles):
        data = read(path)
        for ax, (key, title) in zip(axes, PANELS):
            ax.plot(data["iteration"], [100 * v for v in data[key]], label=path.stem, lw=1.2, color=color, ls=line)
            ax.set_title(title, fontsize=10)
    for ax in axes:
        ax.set_xlabel("iteration")
        ax.set_ylabel("%")
        ax.set_ylim(0, 100)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("csv", nargs="+", type=Path)
    parser.add_argument("--out", type=Path, default=Path("docs/figures/learning_curves.png"))
    args = parser.parse_args()
    missing = [str(p) for p in args.csv if not p.is_file()]
    if missing:
        parser.error(f"no such file: {', '.join(missing)}")
    print(f"wrote {plot(args.csv, args.out)}")


if __name__ == "__main__":
    main()

"""The paper's evaluation protocol (Sec. IV) and its report.

Settings: ``general`` with 3, 4, 6 and 7 objects (Table I), ``swap`` with 3 and ``clutter`` with 5
(Table II), each on ``episodes`` seeded scenarios (50 in the paper) of the *novel test shapes*
(``PROTOCOLS["paper"]``; the same settings on the development shapes are ``"dev"``, and the cheaper
``"ablation"`` protocol plays three of them there: ``PROTOCOL_SHAPES``). Every
setting uses the same seed base, so a setting's numbers equal ``rearrange eval`` with that scenario,
object count and ``--seed``.
"""

from __future__ import annotations

import json
import textwrap
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .episodes import summarize
from .failures import FAILURE_CAUSES, LOOKALIKE_COLOR_DISTANCE, LOOP_REPEATS, NEAR_FACTOR, PUT_BACK_RADIUS
from .parallel import EpisodeJob, EpisodeJournal, play_jobs


@dataclass(frozen=True)
class Setting:
    scenario: str
    num_objects: int

    @property
    def name(self) -> str:
        return f"{self.scenario}-{self.num_objects}"


PAPER_SETTINGS = (
    Setting("general", 3),
    Setting("general", 4),
    Setting("general", 6),
    Setting("general", 7),
    Setting("swap", 3),
    Setting("clutter", 5),
)
# the cheaper protocol of the ablation rows (docs/ablations.md): the settings the CPU recipe fails most
ABLATION_SETTINGS = (Setting("general", 4), Setting("general", 7), Setting("swap", 3))
PROTOCOLS = {"paper": PAPER_SETTINGS, "dev": PAPER_SETTINGS, "ablation": ABLATION_SETTINGS}
# the shapes each protocol plays: the paper's on the novel test families (reported results only);
# 'dev' and 'ablation' on the development families, where levers and settings are chosen
PROTOCOL_SHAPES = {"paper": "test", "dev": "dev", "ablation": "dev"}

# Published numbers (completion %, planning steps), mean +- spread as printed in the paper.
PAPER_RESULTS = {
    "general-3": ((97.46, 0.85), (5.37, 0.09)),
    "general-4": ((95.34, 1.57), (9.02, 1.18)),
    "general-6": ((92.50, 1.11), (9.30, 0.50)),
    "general-7": ((93.75, 1.28), (12.57, 2.18)),
    "swap-3": ((62.50, 1.21), (5.6, 0.34)),
    "clutter-5": ((86.67, 1.42), (10.46, 1.19)),
}
NERP_RESULTS = {  # Table I; NeRP reports no swap or clutter numbers comparable to Table II
    "general-3": ((98.25, 0.57), (4.58, 0.82)),
    "general-4": ((97.60, 1.20), (5.70, 1.38)),
    "general-6": ((98.09, 0.40), (8.69, 2.15)),
    "general-7": ((90.62, 1.03), (9.47, 2.23)),
}


def protocol_jobs(
    settings=PAPER_SETTINGS,
    episodes: int = 50,
    seed: int = 0,
    shapes: str = "test",
    env_kwargs: dict | None = None,
    video_dir: Path | None = None,
) -> list[EpisodeJob]:
    """The protocol's episodes: seeds ``seed`` .. ``seed + episodes - 1`` of every setting, each an
    env of ``env_kwargs`` (robot, step limit, the sizes a network was trained with) with the
    setting's scenario and object count. With ``video_dir``, a failed episode's video would go to
    ``video_dir/failure_<setting>_seed<seed>.mp4``."""
    jobs = []
    for setting in settings:
        kwargs = {
            **(env_kwargs or {}),
            "scenario": setting.scenario,
            "num_objects": setting.num_objects,
            "shapes": shapes,
        }
        for s in range(seed, seed + episodes):
            video = None if video_dir is None else Path(video_dir) / f"failure_{setting.name}_seed{s}.mp4"
            jobs.append(EpisodeJob.of(setting.name, kwargs, s, video))
    return jobs


def run_protocol(
    policy,
    settings=PAPER_SETTINGS,
    episodes: int = 50,
    seed: int = 0,
    shapes: str = "test",
    env_kwargs: dict | None = None,
    workers: int = 1,
    video_failures: int = 0,
    video_dir: Path | None = None,
    journal: EpisodeJournal | None = None,
    progress: bool = True,
    backend: str = "process",
    ray_address: str | None = None,
) -> dict:
    """Evaluate on every setting; returns {setting name: summary with records}.

    ``policy`` is a ``PolicySpec`` (any ``workers``: each simulator process opens it) or, in this
    process only, a callable ``make_policy(env)``. ``env_kwargs`` are the ``RearrangeEnv`` settings
    shared by every setting (robot, ``max_steps``, and a trained network's ``env_overrides()``). The
    first ``video_failures`` failed episodes of each setting (by seed) are written to
    ``video_dir/failure_<setting>_seed<seed>.mp4``. With a ``journal``, its finished episodes are
    not played again and each new one is appended to it as it finishes. ``backend`` and
    ``ray_address``: as ``play_jobs``."""
    jobs = protocol_jobs(settings, episodes, seed, shapes, env_kwargs, video_dir if video_failures else None)
    done = dict(journal.done) if journal is not None else {}
    todo = [job for job in jobs if job.key not in done]
    records = play_jobs(
        todo,
        policy,
        workers=workers,
        video_failures=video_failures,
        progress=f"protocol ({len(settings)} settings)" if progress else None,
        on_record=None if journal is None else journal.append,
        backend=backend,
        ray_address=ray_address,
    )
    done.update({job.key: r for job, r in zip(todo, records)})
    results = {}
    for setting in settings:
        setting_records = [done[(setting.name, s)] for s in range(seed, seed + episodes)]
        results[setting.name] = {
            "scenario": setting.scenario,
            "num_objects": setting.num_objects,
            "seed": seed,
            "shapes": shapes,
            "appearance": (env_kwargs or {}).get("appearance", "random"),
            **summarize(setting_records),
            "records": [r.to_dict() for r in setting_records],
        }
    return results


def _fmt(mean, spread, scale=1.0, digits=2):
    if mean is None:
        return "–"
    return (
        f"{mean * scale:.{digits}f} ± {spread * scale:.{digits}f}"
        if spread is not None
        else f"{mean * scale:.{digits}f}"
    )


def _ours(res: dict, name: str) -> list[str]:
    """A setting's completion, steps, GRASP and GRASP-after-PUSH success cells ('–' where not played)."""
    r = res.get(name)
    if r is None:
        return ["–"] * 4
    gs, gap = r["grasp_success_rate"], r["grasp_after_push_success_rate"]
    return [
        _fmt(r["completion_rate"], r["completion_rate_stderr"], 100),
        _fmt(r["mean_steps"], r["std_steps"]),
        "–" if gs is None else f"{100 * gs:.1f}",
        "–" if gap is None else f"{100 * gap:.1f}",
    ]


def _paper_tables(results: dict, reference: dict | None, reference_label: str) -> list[str]:
    """Tables I and II: NeRP's and the paper's numbers beside ours (and the reference's)."""
    rows = ["## Table I: general rearrangement", ""]
    head = "| Obj. | NeRP completion | NeRP steps | paper completion | paper steps | ours completion | ours steps | ours GS | ours GaP |"
    if reference:
        head += f" {reference_label} completion | {reference_label} steps |"
    rows += [head, "|" + "---|" * (head.count("|") - 1)]
    for n in (3, 4, 6, 7):
        name = f"general-{n}"
        nerp, paper = NERP_RESULTS[name], PAPER_RESULTS[name]
        cells = [str(n), _fmt(*nerp[0]), _fmt(*nerp[1]), _fmt(*paper[0]), _fmt(*paper[1]), *_ours(results, name)]
        if reference:
            cells += _ours(reference, name)[:2]
        rows.append("| " + " | ".join(cells) + " |")
    rows += ["", "## Table II: challenging tasks", ""]
    head = "| Task | paper success | paper steps | ours success | ours steps | ours GS | ours GaP |"
    if reference:
        head += f" {reference_label} success | {reference_label} steps |"
    rows += [head, "|" + "---|" * (head.count("|") - 1)]
    for name, title in (("swap-3", "Swap"), ("clutter-5", "Clutter")):
        paper = PAPER_RESULTS[name]
        cells = [title, _fmt(*paper[0]), _fmt(*paper[1]), *_ours(results, name)]
        if reference:
            cells += _ours(reference, name)[:2]
        rows.append("| " + " | ".join(cells) + " |")
    return rows


def markdown_report(results: dict, label: str, reference: dict | None = None, reference_label: str = "oracle") -> str:
    """Tables laid out like the paper's Tables I and II, with the published numbers beside ours."""
    rows = [
        f"# Evaluation: {label}",
        "",
        "Completion in % (± standard error); planning steps over completed episodes (± std); "
        "GS = GRASP success %, GaP = GRASP-after-PUSH success %.",
        "",
        *_paper_tables(results, reference, reference_label),
    ]
    rows += [
        "",
        "## Diagnostics (ours)",
        "",
        "Re-grasps = successful GRASPs of an object already within the completion threshold of its goal; "
        f"put-back = a PLACE that left the object within {100 * PUT_BACK_RADIUS:g} cm of where its GRASP lifted it; "
        f"PLACE error = the placed object's goal distance after each PLACE (far: beyond {NEAR_FACTOR:g} times "
        "the threshold); "
        f"stuck in a loop = one action taken {LOOP_REPEATS} or more times in a row; "
        f"look-alike = another object's colour within {LOOKALIKE_COLOR_DISTANCE:g} (RGB in [0, 1]); misplaced = "
        "at the end of a failed episode; a PLACE at another's goal left the held object off its own goal and "
        "within the threshold of another object's.",
        "",
        "| setting | re-grasps of placed objects | put-backs per episode | median PLACE error | "
        "PLACEs within threshold | PLACEs far off | PLACEs at another's goal (a look-alike's) | "
        "motions short of their target | failed episodes stuck in a loop | "
        "misplaced objects with a look-alike | all objects with a look-alike |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]

    def percent(value):
        return "–" if value is None else f"{100 * value:.1f}%"

    for name, r in results.items():
        error, put_backs = r.get("median_place_error_m"), r.get("put_backs_per_episode")
        rows.append(
            f"| {name} | {percent(r.get('placed_regrasp_rate'))} | "
            f"{'–' if put_backs is None else f'{put_backs:.2f}'} | "
            f"{'–' if error is None else f'{100 * error:.1f} cm'} | "
            f"{percent(r.get('place_within_threshold_rate'))} | {percent(r.get('place_far_rate'))} | "
            f"{percent(r.get('place_other_goal_rate'))} ({percent(r.get('place_lookalike_goal_rate'))}) | "
            f"{r.get('unreached_motions', 0)} | {r.get('looping_failures', '–')} | {percent(r.get('lookalike_misplaced_rate'))} | "
            f"{percent(r.get('lookalike_object_rate'))} |"
        )
    rows += [
        "",
        "## Failure causes (ours)",
        "",
        "Each failed episode gets the first cause, in this order, whose condition holds "
        "(`rearrange.evaluation.failures`), decided from the simulator's privileged state.",
        "",
        "| setting | failed | " + " | ".join(FAILURE_CAUSES) + " |",
        "|---|---|" + "---|" * len(FAILURE_CAUSES),
    ]
    for name, r in results.items():
        causes = r.get("failure_causes", {})
        rows.append(
            f"| {name} | {sum(causes.values())} | " + " | ".join(str(causes.get(c, 0)) for c in FAILURE_CAUSES) + " |"
        )
    episodes = {r["episodes"] for r in results.values()}
    rows += [
        "",
        f"Episodes per setting: {', '.join(map(str, sorted(episodes)))} (the paper: 50); "
        f"shapes: {next(iter(results.values()))['shapes']}; appearance: "
        f"{next(iter(results.values())).get('appearance', 'random')}; seed base: {next(iter(results.values()))['seed']}.",
    ]
    return "\n".join(rows) + "\n"


def plot_report(results: dict, path: Path, label: str, reference: dict | None = None, reference_label: str = "oracle"):
    """Completion and planning steps per setting: ours, the paper's, NeRP's (and a reference)."""
    # a bare Figure (no pyplot) leaves the caller's plotting backend alone, e.g. a notebook's
    from matplotlib.figure import Figure

    names = [s.name for s in PAPER_SETTINGS if s.name in results] or [s.name for s in PAPER_SETTINGS]
    series = [(label, results), ("paper", None), ("NeRP", None)] + ([(reference_label, reference)] if reference else [])
    fig = Figure(figsize=(18, 4))
    axes = fig.subplots(1, 3)
    width = 0.8 / len(series)
    for a, (metric, title) in enumerate((("completion", "completion (%)"), ("steps", "planning steps"))):
        ax = axes[a]
        for s, (name, res) in enumerate(series):
            values, errors = [], []
            for setting in names:
                if res is not None:
                    r = res.get(setting, {})
                    v = (100 * r["completion_rate"] if metric == "completion" else r.get("mean_steps")) if r else None
                    e = (
                        (100 * r["completion_rate_stderr"] if metric == "completion" else r.get("std_steps"))
                        if r
                        else None
                    )
                else:
                    table = PAPER_RESULTS if name == "paper" else NERP_RESULTS
                    pair = table.get(setting)
                    v, e = (pair[0] if metric == "completion" else pair[1]) if pair else (None, None)
                values.append(np.nan if v is None else v)
                errors.append(0 if e is None else e)
            x = np.arange(len(names)) + (s - (len(series) - 1) / 2) * width
            ax.bar(x, values, width, yerr=errors, label=name, capsize=2)
        ax.set_xticks(np.arange(len(names)), names, rotation=20)
        ax.set_title(title)
        ax.grid(axis="y", alpha=0.3)
    axes[0].set_ylim(0, 105)
    _plot_failure_causes(axes[2], results, names, label)
    # above the axes: inside, a legend would hide the low bars it is meant to explain
    fig.legend(*axes[0].get_legend_handles_labels(), loc="upper center", ncol=len(series), fontsize=8)
    fig.tight_layout(rect=(0, 0, 1, 0.92))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)


def _plot_failure_causes(ax, results: dict, names: list[str], label: str):
    """Stacked bars: the failed episodes of each setting, split by failure cause (% of episodes)."""
    import matplotlib

    colours = matplotlib.colormaps["tab10"]
    bottom = np.zeros(len(names))
    for c, cause in enumerate(FAILURE_CAUSES):
        share = np.array(
            [
                100 * results[n].get("failure_causes", {}).get(cause, 0) / max(results[n]["episodes"], 1)
                if n in results
                else 0.0
                for n in names
            ]
        )
        if share.any():
            ax.bar(np.arange(len(names)), share, 0.6, bottom=bottom, label=cause, color=colours(c))
        bottom += share
    ax.set_xticks(np.arange(len(names)), names, rotation=20)
    ax.set_ylim(0, 105)
    # the label on lines of its own: a policy file's label is longer than the panel is wide
    ax.set_title("failed episodes by cause (%)\n" + "\n".join(textwrap.wrap(label, 60)), fontsize=10)
    ax.grid(axis="y", alpha=0.3)
    if bottom.any():
        ax.legend(fontsize=7, loc="upper left")
    else:
        ax.text(0.5, 0.5, "no failed episodes", ha="center", va="center", transform=ax.transAxes)


def write_report(results: dict, out_dir: Path, label: str, reference: dict | None = None) -> dict[str, Path]:
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = {"json": out_dir / "protocol.json", "markdown": out_dir / "protocol.md", "plot": out_dir / "protocol.png"}
    paths["json"].write_text(json.dumps({"label": label, "results": results, "reference": reference}, indent=2))
    paths["markdown"].write_text(markdown_report(results, label, reference))
    plot_report(results, paths["plot"], label, reference)
    return paths


def read_results(path: Path) -> dict:
    """The settings of a results file, {setting: summary with its ``records``}: a ``protocol.json``
    (``write_report``) as written, or one ``rearrange eval --out`` file as its one setting, named as
    the protocol names it (``general-4``; ``scenes`` for scene files), with the scenario, object count
    and shapes that its config played."""
    report = json.loads(Path(path).read_text())
    if "results" in report:
        return report["results"]
    if "records" not in report:
        raise ValueError(f"{path}: neither a protocol.json nor a `rearrange eval --out` file (no results, no records)")
    config = report["config"]
    name = "scenes" if config.get("scenes") else f"{config['scenario']}-{config['num_objects']}"
    played = {key: config.get(key) for key in ("scenario", "num_objects", "shapes", "seed")}
    return {name: {**played, **{k: v for k, v in report.items() if k not in ("policy", "trained_on", "config")}}}

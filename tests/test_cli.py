"""The command line: eval JSON, demo video, env benchmark, and clear errors."""

import json
from pathlib import Path

import cv2
import imageio.v2 as imageio
import pytest

from rearrange.cli import main

REPO = Path(__file__).resolve().parents[1]


def _read_mp4(path):
    capture, frames = cv2.VideoCapture(str(path)), []
    while True:
        ok, frame = capture.read()
        if not ok:
            return frames
        frames.append(frame)


def test_eval_writes_json_with_metrics_and_records(tmp_path, capsys):
    # the oracle completes these seeded 2-object scenes (it completes every general scene it is
    # tested on): the file must say so, record by record and in the summary
    out = tmp_path / "results.json"
    assert (
        main(
            [
                "eval",
                "--policy",
                "oracle",
                "--scenario",
                "general",
                "--num-objects",
                "2",
                "--episodes",
                "2",
                "--seed",
                "40",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    result = json.loads(out.read_text())
    assert result["episodes"] == 2 and len(result["records"]) == 2
    assert [r["scenario_seed"] for r in result["records"]] == [40, 41]
    assert result["completion_rate"] == 1.0 and result["completion_rate_stderr"] == 0.0
    for r in result["records"]:
        assert r["completed"] and r["terminated_reason"] == "completed"
        assert r["final_max_goal_error"] < r["completion_threshold"] == 0.05
        assert r["grasp_successes"] >= 1 and r["steps"] >= 1
        assert r["primitives"] == len(r["actions"]) and r["steps"] <= r["primitives"]
    assert result["mean_steps"] == pytest.approx(sum(r["steps"] for r in result["records"]) / 2)
    grasps = sum(r["grasps"] for r in result["records"])
    assert result["grasp_success_rate"] == pytest.approx(sum(r["grasp_successes"] for r in result["records"]) / grasps)


def test_eval_is_reproducible(tmp_path):
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    for path in (a, b):
        main(
            [
                "eval",
                "--policy",
                "random",
                "--num-objects",
                "1",
                "--episodes",
                "1",
                "--seed",
                "3",
                "--max-steps",
                "2",
                "--out",
                str(path),
            ]
        )
    ra, rb = json.loads(a.read_text())["records"], json.loads(b.read_text())["records"]
    assert [r["actions"] for r in ra] == [r["actions"] for r in rb]
    assert [r["final_max_goal_error"] for r in ra] == pytest.approx([r["final_max_goal_error"] for r in rb], abs=1e-4)


@pytest.mark.parametrize("suffix", [".gif", ".mp4"])
def test_demo_writes_a_video(tmp_path, suffix):
    out = tmp_path / f"demo{suffix}"
    assert (
        main(
            [
                "demo",
                "--num-objects",
                "1",
                "--seed",
                "2",
                "--max-steps",
                "2",
                "--no-motion",
                "--fps",
                "2",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    frames = _read_mp4(out) if suffix == ".mp4" else imageio.mimread(out)
    assert len(frames) >= 3  # reset + at least one step + the held last frame
    assert frames[0].shape[0] > 400 and frames[0].shape[1] > 700  # camera, goal and heightmaps side by side


def test_bench_env_json_last_line(capsys):
    assert main(["bench", "env", "--primitives", "2", "--repeats", "1", "--json"]) == 0
    last = capsys.readouterr().out.strip().splitlines()[-1]
    row = json.loads(last)
    assert row["robot"] == "panda" and row["primitives_per_s"] > 0 and row["peak_rss_mb"] > 0


def test_bad_configuration_is_a_clear_error(capsys):
    assert main(["eval", "--num-objects", "0", "--episodes", "1"]) == 2
    assert "--num-objects: 0 is out of range" in capsys.readouterr().err
    assert main(["eval", "--scenario", "swap", "--num-objects", "4", "--episodes", "1"]) == 2
    assert "exactly 3" in capsys.readouterr().err
    # the flags that duplicated --decision are refused, naming their --decision form
    for flag, form in (
        ("--skip-tried-radius", "--decision policy.skips.tried_radius="),
        ("--place-template", "--decision model.eq4.template="),
        ("--place-occupancy-weight", "--decision model.eq4.occupancy_weight="),
        ("--tried-put-backs", "--decision env.tried_put_backs="),
    ):
        assert main(["eval", flag, "3", "--episodes", "1"]) == 2
        assert f"{flag} was removed: give {form}" in capsys.readouterr().err
    assert main(["eval", "--decision", "policy.skips.tried_radius=0.02", "--episodes", "1"]) == 2  # oracle: no rule
    assert "is for a trained policy" in capsys.readouterr().err
    assert (
        main(["eval", "--decision", "policy.skips.goal_match_threshold=0.95", "--episodes", "1"]) == 2
    )  # grasps by state
    assert "is for a trained policy" in capsys.readouterr().err
    assert main(["eval", "--decision", "place_pixel_stride", "--episodes", "1"]) == 2
    assert "'place_pixel_stride' must look like section.key=value" in capsys.readouterr().err
    assert main(["eval", "--decision", "model.backbone=resnet50", "--episodes", "1"]) == 2
    assert "model.backbone: not a decision key; allowed" in capsys.readouterr().err


def test_bench_train_splits_real_iterations_into_env_decision_and_learning(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # nothing may be written where it runs
    argv = ["bench", "train", "--config", str(REPO / "experiments" / "cpu.yaml"), "--iterations", "3", "--warmup", "1"]
    argv += ["--threads", "1", "--json", "env.heightmap_pixels=64", "env.num_objects=1"]
    assert main(argv) == 0
    row = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    parts = row["ms_per_iteration"]
    # each part of a real iteration was timed: a simulator primitive, a network decision, a learning step
    assert set(parts) == {"env", "decision", "learn"} and all(ms > 0 for ms in parts.values())
    assert row["iterations"] == 3 and row["threads"] == 1
    assert list(tmp_path.iterdir()) == []


def test_bench_train_refuses_a_bad_iteration_count(capsys):
    assert main(["bench", "train", "--config", str(REPO / "experiments" / "cpu.yaml"), "--iterations", "0"]) == 2
    assert "--iterations=0" in capsys.readouterr().err

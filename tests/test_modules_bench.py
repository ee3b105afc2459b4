"""`rearrange bench decide` measures each (backbone, mode) and ends its output with one JSON list."""

import argparse
import json

import pytest

from rearrange.bench import decide


def test_decide_prints_a_table_and_a_json_last_line(capsys):
    parser = decide.add_arguments(argparse.ArgumentParser())
    args = parser.parse_args(
        ["--backbones", "resnet18", "--size", "32", "--rotations", "4", "--repeats", "2", "--threads", "1", "--json"]
    )
    assert decide.run(args) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    rows = json.loads(lines[-1])
    assert [(row["backbone"], row["mode"]) for row in rows] == [("resnet18", "faithful"), ("resnet18", "fast")]
    for row in rows:
        assert row["median_ms"] > 0 and row["peak_rss_mb"] >= row["base_rss_mb"] > 0
    assert rows[0]["trunk_images"] == 3 * 4 and rows[1]["trunk_images"] == 2 * 4  # fast: goal cached
    for row in rows:
        assert 0 < row["trunk_median_ms"] < row["median_ms"]
        assert row["trunk_gflop_per_s"] > 0 and row["conv_gflop_per_s"] > 0
    # the FLOPs follow the trunk images: faithful runs 12 per trunk on padded canvases, fast 8 unpadded
    assert rows[0]["trunk_gflop"] > 1.5 * rows[1]["trunk_gflop"] > 0
    assert any("fast is" in line and "faster than faithful" in line for line in lines)


def test_decide_rejects_unknown_backbones_and_bad_sizes():
    parser = decide.add_arguments(argparse.ArgumentParser())
    with pytest.raises(SystemExit):
        parser.parse_args(["--backbones", "resnet18,foo"])
    assert decide.run(parser.parse_args(["--size", "48"])) == 2


def test_decide_train_step_times_the_full_and_the_executed_only_loss(capsys):
    parser = decide.add_arguments(argparse.ArgumentParser())
    args = parser.parse_args(
        [
            "--backbones",
            "resnet18",
            "--modes",
            "fast",
            "--size",
            "64",
            "--rotations",
            "4",
            "--repeats",
            "1",
            "--warmup",
            "0",
            "--threads",
            "1",
            "--train-step",
            "--batch",
            "3",
            "--json",
        ]
    )
    assert decide.run(args) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    (row,) = json.loads(lines[-1])
    assert (row["backbone"], row["mode"], row["batch"]) == ("resnet18", "fast", 3)
    assert row["primitives"] == ["GRASP", "PUSH", "PLACE"] and row["symmetric_grasp"] is True
    assert row["full_train_ms"] > 0 and row["executed_train_ms"] > 0 and row["speedup"] > 0
    # full: 3 observations x 4 frames x 3 samples; executed: current 2 + 1, goal 2 + 4, pre-grasp 4
    assert row["trunk_images_full"] == 36 and row["trunk_images_executed"] == 13
    assert any("executed ms" in line for line in lines)


def test_decide_accepts_space_or_comma_separated_lists():
    parser = decide.add_arguments(argparse.ArgumentParser())
    assert parser.parse_args(["--modes", "fast", "faithful"]).modes == ["fast", "faithful"]
    assert parser.parse_args(["--modes", "fast,faithful"]).modes == ["fast", "faithful"]
    assert decide.run(parser.parse_args(["--train-step", "--batch", "0"])) == 2


def test_decide_config_measures_the_network_a_config_trains(capsys):
    from pathlib import Path

    config = str(Path(__file__).resolve().parents[1] / "experiments" / "cpu.yaml")
    parser = decide.add_arguments(argparse.ArgumentParser())
    args = parser.parse_args(["--config", config, "--repeats", "1", "--warmup", "0", "--threads", "1", "--json"])
    assert decide.run(args) == 0
    (row,) = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    # experiments/cpu.yaml: resnet18, fast, 128 px, R = 8 (not the command's defaults: 224 px, R = 16)
    assert (row["backbone"], row["mode"], row["size"], row["rotations"]) == ("resnet18", "fast", 128, 8)
    assert row["config"] == config and row["median_ms"] > 0
    assert decide.run(parser.parse_args(["--config", config, "--train-step"])) == 2


@pytest.mark.parametrize(
    "flag, prefix, other, printed",
    [
        ("--compare-layouts", "default_layout", "unfolded", "the trunks' own layout"),
        ("--compare-folding", "unfolded", "default_layout", "BatchNorms unfolded"),
    ],
)
def test_decide_compares_the_inference_copy_with_a_variant_on_the_same_network(capsys, flag, prefix, other, printed):
    """--compare-layouts: against the trunks' own layout; --compare-folding: against the copy without
    folded BatchNorms. Both paired, both refused for the learning step."""
    parser = decide.add_arguments(argparse.ArgumentParser())
    args = parser.parse_args(
        ["--backbones", "resnet18", "--modes", "fast", "--size", "32", "--rotations", "4", "--repeats", "2"]
        + ["--threads", "1", flag, "--json"]
    )
    assert decide.run(args) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    (row,) = json.loads(lines[-1])
    assert row[f"{prefix}_median_ms"] > 0 and row["median_ms"] > 0
    assert row[f"{prefix}_min_ms"] <= row[f"{prefix}_median_ms"]
    assert f"{other}_median_ms" not in row
    assert any(printed in line and "paired" in line for line in lines)
    assert decide.run(parser.parse_args(["--train-step", flag])) == 2

"""`rearrange bench decide` measures each (backbone, mode) and ends its output with one JSON list."""

import argparse
import json

import pytest
import torch

from rearrange.bench import decide

torch.set_num_threads(1)  # the CPU is shared: one thread is much faster than two oversubscribed


def test_decide_prints_a_table_and_a_json_last_line(capsys):
    parser = decide.add_arguments(argparse.ArgumentParser())
    args = parser.parse_args(["--backbones", "resnet18", "--size", "32", "--rotations", "4", "--repeats", "2",
                              "--threads", "1", "--json"])
    assert decide.run(args) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    rows = json.loads(lines[-1])
    assert [(row["backbone"], row["mode"]) for row in rows] == [("resnet18", "faithful"), ("resnet18", "fast")]
    for row in rows:
        assert row["median_ms"] > 0 and row["peak_rss_mb"] >= row["base_rss_mb"] > 0
    assert rows[0]["trunk_images"] == 3 * 4 and rows[1]["trunk_images"] == 2 * 4  # fast: goal cached
    assert any("fast is" in line and "faster than faithful" in line for line in lines)


def test_decide_rejects_unknown_backbones_and_bad_sizes():
    parser = decide.add_arguments(argparse.ArgumentParser())
    with pytest.raises(SystemExit):
        parser.parse_args(["--backbones", "resnet18,foo"])
    assert decide.run(parser.parse_args(["--size", "48"])) == 2

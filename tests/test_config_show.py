"""`rearrange config show`: the resolved config of every experiment file, and what differs from a base."""

import json
import sys
from pathlib import Path

import pytest
import yaml

from rearrange.cli import main

DATA = Path(__file__).parent / "data"
sys.path.insert(0, str(DATA))
try:
    import make_frozen as frozen
finally:
    sys.path.remove(str(DATA))


@pytest.mark.parametrize("path", frozen.experiment_files(), ids=str)
def test_config_show_prints_the_frozen_config(path, capsys, monkeypatch):
    monkeypatch.chdir(frozen.REPO)
    assert main(["config", "show", str(path)]) == 0
    shown = yaml.safe_load(capsys.readouterr().out)
    expected = json.loads(frozen.config_fixture(path).read_text())
    assert frozen.as_frozen(json.loads(json.dumps(shown)), expected) == expected


def test_config_show_applies_overrides_and_diffs_against_a_base(capsys, monkeypatch):
    monkeypatch.chdir(frozen.REPO)
    assert main(["config", "show", "experiments/cpu.yaml", "model.num_rotations=4", "seed=3"]) == 0
    shown = yaml.safe_load(capsys.readouterr().out)
    assert shown["model"]["num_rotations"] == 4 and shown["seed"] == 3
    assert main(["config", "show", "experiments/cpu_recipe.yaml", "--diff", "experiments/cpu.yaml"]) == 0
    lines = [line for line in capsys.readouterr().out.splitlines() if not line.startswith("#")]
    keys = {line.split(":")[0] for line in lines}
    assert keys == {
        "name",
        "iterations",
        "env.num_objects_max",
        "env.rewards.push_harmful",
        "env.rewards.push_idle",
        "model.eq3.blocker_frames",
        "model.eq3.free_goal_claims",
        "model.eq3.similarity",
        "model.eq3.uncontested",
        "model.eq4.colour_levels",
        "model.eq4.crop_cells",
        "model.eq4.height_levels",
        "model.eq4.occupancy_weight",
        "model.eq4.outside_forbidden",
        "model.eq4.own_goal",
        "model.eq4.pixel_stride",
        "model.eq4.template",
        "policy.skips.tried_radius",
    }
    assert "model.eq4.template: outlined   # experiments/cpu.yaml: window" in lines


def test_config_show_refuses_an_unknown_key(capsys, monkeypatch):
    monkeypatch.chdir(frozen.REPO)
    assert main(["config", "show", "experiments/cpu.yaml", "model.colour_trunk=3"]) == 2
    assert "colour_trunk" in capsys.readouterr().err

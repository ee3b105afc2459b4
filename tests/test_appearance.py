"""Appearance as a setting (rearrange.envs.appearance) and the development split of shape families."""

import json

import numpy as np
import pytest

from rearrange.cli import main
from rearrange.envs.appearance import GREY, LOOKALIKE_SPREAD, PALETTES, parse_appearance
from rearrange.envs.config import EnvConfig
from rearrange.envs.objects import DEV_FAMILIES, SHAPE_SETS, TEST_FAMILIES, TRAIN_FAMILIES
from rearrange.evaluation.protocol import PROTOCOL_SHAPES, PROTOCOLS
from rearrange.training.config import config_from_dict


def scenario(appearance: str, seed: int = 3, **kwargs):
    return EnvConfig(appearance=appearance, num_objects=4, shapes="test", **kwargs).episode_scenario(seed)


@pytest.mark.parametrize("bad", ["grey", "one:0.5,0.5", "one:2,0,0", "palette:viridis", "lookalike:3", "", 5])
def test_a_bad_appearance_names_itself_and_the_allowed_forms(bad):
    with pytest.raises(ValueError, match="allowed: random, one") as err:
        EnvConfig(appearance=bad)
    assert repr(bad) in str(err.value)


def test_only_the_colours_change_between_appearances():
    own = scenario("random")
    for appearance in ("one", "one:0.2,0.3,0.4", "one:random", "palette:tab10", "lookalike"):
        other = scenario(appearance)
        np.testing.assert_array_equal(other.initial_poses, own.initial_poses)
        np.testing.assert_array_equal(other.goal_poses, own.goal_poses)
        assert [o.size for o in other.objects] == [o.size for o in own.objects]
        assert [o.color for o in other.objects] != [o.color for o in own.objects], appearance
        assert scenario(appearance).objects == other.objects  # seeded: the same episode looks the same


def test_each_appearance_gives_its_colours():
    assert {o.color for o in scenario("one").objects} == {GREY}
    assert {o.color for o in scenario("one:0.2,0.3,0.4").objects} == {(0.2, 0.3, 0.4)}
    assert len({o.color for o in scenario("one:random").objects}) == 1
    assert len({scenario("one:random", seed=s).objects[0].color for s in range(5)}) == 5  # per episode
    assert all(o.color in PALETTES["tab10"] for s in range(5) for o in scenario("palette:tab10", seed=s).objects)
    for s in range(5):
        colours = np.array([o.color for o in scenario("lookalike", seed=s).objects])
        assert np.ptp(colours, axis=0).max() <= 2 * LOOKALIKE_SPREAD  # all within +-0.05 of one base
    assert len({scenario("lookalike", seed=s).objects[0].color for s in range(5)}) == 5


def test_a_scene_files_own_colours_win_unless_an_appearance_is_given(tmp_path):
    scene = tmp_path / "two.yaml"
    cube = "{family: cube, size: [0.04, 0.04, 0.04], color: %s, initial: {position: %s}, goal: {position: %s}}"
    scene.write_text(
        "version: 1\nobjects:\n"
        f"  - {cube % ('[0.9, 0.1, 0.1]', '[0.0, 0.1, 0.0]', '[0.1, 0.0, 0.0]')}\n"
        f"  - {cube % ('[0.1, 0.1, 0.9]', '[0.0, -0.1, 0.0]', '[-0.1, 0.0, 0.0]')}\n"
    )
    own = EnvConfig(scenes=(str(scene),)).episode_scenario(0)
    assert [o.color for o in own.objects] == [(0.9, 0.1, 0.1), (0.1, 0.1, 0.9)]
    grey = EnvConfig(scenes=(str(scene),), appearance="one").episode_scenario(0)
    assert {o.color for o in grey.objects} == {GREY}


def _object_pixels(appearance: str) -> np.ndarray:
    from rearrange.envs import RearrangeEnv

    env = RearrangeEnv(num_objects=3, seed=11, heightmap_pixels=112, camera_pixels=160, appearance=appearance)
    try:
        td = env.reset()
        color, depth = td["color_heightmap"].numpy(), td["depth_heightmap"].numpy()[0]
    finally:
        env.close()
    return color[:, depth > 0.015].T  # [M, 3] the colour of pixels well above the table


def test_the_rendered_colour_heightmap_shows_the_appearance():
    red = _object_pixels("one:0.9,0.1,0.1")
    grey = _object_pixels("one")
    own = _object_pixels("random")
    assert len(red) > 50 and len(grey) > 50
    assert np.median(red[:, 0] - red[:, 1:].max(axis=1)) > 0.3  # red objects render red
    grey_spread = np.abs(grey - grey.mean(axis=1, keepdims=True)).max(axis=1)
    assert np.median(grey_spread) < 0.05  # grey objects render without a hue
    # the objects' own colours differ from each other; one colour does not
    assert own.std(axis=0).max() > 2 * grey.std(axis=0).max()


def test_the_development_split_is_neither_trained_on_nor_tested_on():
    assert SHAPE_SETS["dev"] == DEV_FAMILIES
    assert not set(DEV_FAMILIES) & (set(TRAIN_FAMILIES) | set(TEST_FAMILIES))
    assert PROTOCOL_SHAPES == {"paper": "test", "dev": "dev", "ablation": "dev"}
    assert set(PROTOCOLS) == set(PROTOCOL_SHAPES)
    families = {o.family for s in range(30) for o in EnvConfig(num_objects=5, shapes="dev").episode_scenario(s).objects}
    assert families == set(DEV_FAMILIES)


def test_training_never_draws_held_out_shapes_or_colours():
    config = config_from_dict({})
    drawn = {o.family for s in range(40) for o in config.env_config(seed=s).episode_scenario(s).objects}
    assert drawn <= set(TRAIN_FAMILIES)
    for shapes in ("dev", "test", "all", "cross"):
        with pytest.raises(ValueError, match=f"env.shapes='{shapes}': training draws the training families only"):
            config_from_dict({"env": {"shapes": shapes}})
    with pytest.raises(ValueError, match="env.appearance='palette:tab10' is held out from training"):
        config_from_dict({"env": {"appearance": "palette:tab10"}})
    assert config_from_dict({"env": {"appearance": "one"}}).env.appearance == "one"


def test_eval_takes_an_appearance_and_refuses_a_bad_one(tmp_path, capsys):
    out = tmp_path / "r.json"
    args = ["eval", "--policy", "oracle", "--num-objects", "1", "--episodes", "1", "--max-steps", "1"]
    assert main([*args, "--appearance", "lookalike", "--shapes", "dev", "--out", str(out)]) == 0
    header = capsys.readouterr().out.splitlines()[0]
    assert "development shapes (pentagonal_prism, u_block, z_block) | appearance lookalike" in header
    assert json.loads(out.read_text())["config"]["appearance"] == "lookalike"
    assert main([*args, "--appearance", "palette:viridis"]) == 2
    assert "appearance='palette:viridis' is not an appearance" in capsys.readouterr().err
    assert parse_appearance("one:random").rgb is None


def test_mixed_plays_own_colours_one_colour_or_lookalikes_per_episode():
    kinds = []
    for seed in range(80):
        colours = [o.color for o in scenario("mixed", seed=seed).objects]
        own = [o.color for o in scenario("random", seed=seed).objects]
        if colours == own:
            kinds.append("own")
        elif len(set(colours)) == 1:
            kinds.append("one")
        else:
            assert np.ptp(np.array(colours), axis=0).max() <= 2 * LOOKALIKE_SPREAD, seed
            kinds.append("lookalike")
    assert 25 <= kinds.count("own") <= 55 and kinds.count("one") >= 10 and kinds.count("lookalike") >= 10
    assert config_from_dict({"env": {"appearance": "mixed"}}).env.appearance == "mixed"  # a training appearance


def test_the_ablation_protocol_plays_the_development_shapes_in_the_given_appearance(tmp_path, capsys):
    args = ["eval", "--policy", "oracle", "--protocol", "ablation", "--episodes", "1", "--max-steps", "1"]
    assert main([*args, "--appearance", "one", "--out-dir", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "protocol ablation, development shapes (pentagonal_prism, u_block, z_block) | appearance one" in out
    results = json.loads((tmp_path / "protocol.json").read_text())["results"]
    assert {r["shapes"] for r in results.values()} == {"dev"} and {r["appearance"] for r in results.values()} == {"one"}
    assert "shapes: dev; appearance: one" in (tmp_path / "protocol.md").read_text()

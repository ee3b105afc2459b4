"""The shipped policy (pretrained/): it loads safely, is the README's recipe, plays either robot, and
refuses an env its network does not fit; what an evaluation prints before it starts; bounded work
on a scene file's mesh."""

import json
from pathlib import Path

import pytest
import torch

from rearrange.cli import main
from rearrange.policies import SHIPPED_POLICY, load_policy
from rearrange.policies.checkpoint import POLICY_FORMAT
from rearrange.policies.shipped import card_summary, policy_card
from rearrange.training.config import RESUME_OVERRIDABLE, config_differences, config_from_dict, load_config

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def shipped():
    return load_policy(SHIPPED_POLICY, device="cpu")


def test_the_shipped_file_is_tensors_and_plain_data():
    blob = torch.load(SHIPPED_POLICY, weights_only=True)  # refuses anything that could run code
    assert blob["format"] == POLICY_FORMAT
    assert all(v.dtype == torch.float32 for v in blob["qnet"].values() if v.is_floating_point())
    assert SHIPPED_POLICY.stat().st_size < 20 * 2**20


def test_the_shipped_policy_is_the_readmes_recipe():
    # a recipe change that does not re-make pretrained/ fails here
    blob = torch.load(SHIPPED_POLICY, weights_only=True)
    recipe = load_config(REPO / "experiments" / "cpu_recipe.yaml").to_dict()
    allowed = tuple(k for k in RESUME_OVERRIDABLE if k != "iterations") + ("name",)
    # read as the library reads a policy file: keys added since it was exported take their defaults
    assert config_differences(config_from_dict(blob["config"]).to_dict(), recipe, allowed=allowed) == []
    assert blob["iteration"] == recipe["iterations"]
    card = policy_card(SHIPPED_POLICY)
    assert card["config"] == "experiments/cpu_recipe.yaml" and card["seed"] == blob["config"]["seed"] == 0
    assert f"seed base {card['protocol']['seed_base']}" in card_summary(card)


def test_an_env_the_network_does_not_fit_is_refused(shipped):
    assert shipped.env_overrides()["heightmap_pixels"] == 128
    with pytest.raises(ValueError, match="heightmap_pixels=64 .*heightmap_pixels=128"):
        shipped.make_env(heightmap_pixels=64)
    from rearrange.envs import RearrangeEnv

    env = RearrangeEnv(num_objects=1, heightmap_pixels=64, num_rotations=8)
    try:
        with pytest.raises(ValueError, match="heightmap_pixels=64 .*heightmap_pixels=128"):
            env.rollout(1, shipped)
    finally:
        env.close()


def test_make_env_gives_an_env_it_plays_on_either_robot(shipped):
    env = shipped.make_env(robot="ur5", num_objects=1, max_steps=1)
    try:
        assert env.config.robot == "ur5" and env.config.heightmap_pixels == 128 and env.config.num_rotations == 8
        episode = env.rollout(1, shipped)
        assert episode["action"].shape == (1,) and 0 <= int(episode["action"][0]) < env.action_spec.n
    finally:
        env.close()
    assert shipped.trained_robot == "panda"
    swap = shipped.make_env(scenario="swap", shapes="test", seed=3)  # swap's own object count
    try:
        assert swap.config.num_objects == 3 and swap.config.robot == "panda"
    finally:
        swap.close()


def _eval(tmp_path, *extra):
    out = tmp_path / "r.json"
    args = ["eval", "--scenario", "general", "--num-objects", "1", "--episodes", "1", "--max-steps", "1"]
    assert main([*args, *extra, "--out", str(out)]) == 0
    return json.loads(out.read_text())


def test_robot_is_honoured_for_the_shipped_policy(tmp_path, capsys):
    result = _eval(tmp_path, "--policy", "shipped", "--robot", "ur5")
    record = result["records"][0]
    assert record["robot"] == "ur5" and record["trained_on"] == "panda" and result["config"]["robot"] == "ur5"
    assert "trained on panda, evaluated on ur5" in capsys.readouterr().out
    # without --robot: the robot it was trained with
    assert _eval(tmp_path, "--policy", "shipped")["records"][0]["robot"] == "panda"


def test_the_header_names_policy_robot_setting_shapes_and_seed_base(tmp_path, capsys):
    _eval(tmp_path, "--policy", "oracle", "--robot", "ur5", "--seed", "7")
    header = capsys.readouterr().out.splitlines()[0]
    assert header.startswith("eval: oracle | robot: ur5 | general-1, training shapes (cube,")
    assert header.endswith("seed base 7, 1 episodes")
    _eval(tmp_path, "--policy", "oracle", "--shapes", "test")
    assert "novel test shapes (half_cylinder" in capsys.readouterr().out


def test_an_oversized_mesh_is_refused_before_it_is_read(tmp_path, monkeypatch):
    import trimesh

    from rearrange.envs.objects import MAX_MESH_BYTES
    from rearrange.envs.scene_files import SceneError, load_scene

    mesh = tmp_path / "huge.stl"
    with open(mesh, "wb") as f:  # sparse: no disk, but its size is over the limit
        f.truncate(MAX_MESH_BYTES + 1)
    scene = tmp_path / "scene.yaml"
    scene.write_text(
        "version: 1\nobjects:\n  - mesh: huge.stl\n    initial: [0.0, 0.0, 0.02, 0.0]\n    goal: [0.1, 0.1, 0.02, 0.0]\n"
    )

    def never(*args, **kwargs):
        raise AssertionError("the oversized mesh was read")

    monkeypatch.setattr(trimesh, "load", never)
    with pytest.raises(SceneError, match=r"huge.stl' is 50 MB, more than the 50 MB"):
        load_scene(scene)


def test_the_demo_of_the_shipped_policy_names_it_and_quotes_its_card(tmp_path, capsys):
    out, strip = tmp_path / "demo.mp4", tmp_path / "demo.png"
    args = ["demo", "--policy", "shipped", "--shapes", "test", "--num-objects", "1", "--max-steps", "1"]
    assert main([*args, "--no-motion", "--fps", "1", "--out", str(out), "--strip", str(strip)]) == 0
    printed = capsys.readouterr().out
    assert (
        printed.startswith("policy: ")
        and "demo: shipped policy cpu_recipe_seed0.pt | robot: trained on panda" in printed
    )
    assert out.stat().st_size > 0
    import cv2

    image = cv2.imread(str(strip))
    assert image is not None and image.shape[1] > 800  # two frames side by side
    assert main([*args, "--out", str(out), "--strip", str(tmp_path / "demo.jpg")]) == 2  # refused before playing

"""Experiment configs: every shipped file loads; unknown or ill-typed keys are errors."""

from pathlib import Path

import pytest

from rearrange.training.config import load_config

EXPERIMENTS = Path(__file__).resolve().parents[1] / "experiments"


@pytest.mark.parametrize(
    "path", sorted([*EXPERIMENTS.glob("*.yaml"), *EXPERIMENTS.glob("levers/*.yaml")]), ids=lambda p: p.stem
)
def test_every_experiment_config_loads(path):
    cfg = load_config(path)
    assert cfg.iterations >= 1 and cfg.name


def test_paper_and_ablation_settings():
    paper = load_config(EXPERIMENTS / "paper.yaml")
    assert (paper.model.backbone, paper.model.num_rotations, paper.env.heightmap_pixels, paper.iterations) == (
        "densenet121",
        16,
        224,
        3000,
    )
    assert paper.model.eq3.grasp and paper.model.eq4.occupancy and paper.env.num_objects == 5
    assert load_config(EXPERIMENTS / "ablation_resnet50.yaml").model.backbone == "resnet50"
    assert load_config(EXPERIMENTS / "ablation_vgg16.yaml").model.backbone == "vgg16"
    assert not load_config(EXPERIMENTS / "ablation_no_grasp_correlation.yaml").model.eq3.grasp
    no_place = load_config(EXPERIMENTS / "ablation_no_place_depth_correlation.yaml")
    assert not no_place.model.eq4.occupancy and no_place.model.eq3.grasp


def test_overrides_apply_with_yaml_types():
    cfg = load_config(
        EXPERIMENTS / "cpu.yaml",
        ["iterations=7", "model.backbone=resnet50", "optim.lr=0.01", "model.eq3.grasp=off"],
    )
    assert cfg.iterations == 7 and cfg.model.backbone == "resnet50" and cfg.optim.lr == 0.01
    assert cfg.model.eq3.grasp is False


@pytest.mark.parametrize(
    "override,match",
    [
        (["iteratons=5"], r"unknown key\(s\) \['iteratons'\]"),
        (["optim.momentun=0.5"], r"unknown key\(s\) \['momentun'\] in optim"),
        (["iterations=many"], "iterations='many' must be an integer"),
        (["optim.name=rmsprop"], "optim.name='rmsprop' is not allowed"),
        (["model.backbone=alexnet"], "backbone='alexnet' is not supported"),
        (["loss.gamma=1.5"], r"loss.gamma=1.5 must be in \[0, 1\)"),
        (["logging.wandb=sometimes"], "logging.wandb='sometimes'"),
        (["policy.skips.tried_radius=-0.01"], "policy.skips.tried_radius=-0.01 must be >= 0"),
        (["policy.skips.tried_radius=near"], "policy.skips.tried_radius='near' has the wrong type"),
        (["policy.skips.goal_match_threshold=0"], r"policy.skips.goal_match_threshold=0.0 must be in \(0, 1\]"),
        (["policy.skips.goal_match_threshold=1.5"], r"policy.skips.goal_match_threshold=1.5 must be in \(0, 1\]"),
        (
            ["policy.skips.goal_match_stride=3"],
            r"policy.skips.goal_match_stride=3 is not allowed: one of \[2, 4, 8, 16, 32\]",
        ),
        (["policy.skips.goal_match_window=4"], "policy.skips.goal_match_window=4 must be an odd number of cells"),
        (["iterations"], "must look like section.key=value"),
        (["replay.hindsight_grasps=-1"], "replay.hindsight_grasps=-1 must be >= 0"),
        (["replay.hindsight_grasps=1", "collection.workers=2"], "replay.hindsight_grasps=1 needs collection.workers=1"),
    ],
)
def test_bad_keys_and_values_are_errors(override, match):
    with pytest.raises(ValueError, match=match):
        load_config(EXPERIMENTS / "cpu.yaml", override)


def test_missing_file_is_an_error(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        load_config(tmp_path / "nope.yaml")


@pytest.mark.parametrize("path", sorted((EXPERIMENTS / "sweeps").glob("*.yaml")), ids=lambda p: p.stem)
def test_every_sweep_expands_to_valid_runs(path):
    import yaml

    from rearrange.training.sweep import expand

    runs = expand(yaml.safe_load(path.read_text()), path.parent)
    assert runs and len({name for name, _, _ in runs}) == len(runs)


def test_sweep_runs_trains_every_grid_point_and_summarizes(tmp_path):
    from rearrange.training.sweep import run_sweep

    summary = run_sweep(EXPERIMENTS / "sweeps" / "cpu_smoke.yaml", tmp_path)
    assert set(summary) == {"cpu_eq3_graspTrue", "cpu_eq3_graspFalse"}
    assert all(s["iteration"] == 4.0 for s in summary.values())
    assert (tmp_path / "summary.md").read_text().count("| cpu_") == 2
    again = run_sweep(EXPERIMENTS / "sweeps" / "cpu_smoke.yaml", tmp_path)  # finished runs are skipped
    assert again == summary


def test_the_env_section_is_env_config_but_the_two_fields_the_run_sets():
    """The env section has every ``EnvConfig`` field, with its default, but ``seed`` and
    ``num_rotations``, which come from the run's ``seed`` and ``model.num_rotations``; a config saved
    before the section was made from ``EnvConfig`` loads unchanged."""
    from dataclasses import fields

    from rearrange.envs.config import EnvConfig
    from rearrange.training.config import config_from_dict

    assert load_config(None).env_config(seed=0) == EnvConfig()
    cfg = load_config(None, ["env.num_objects=4", "env.rewards.push_idle=0.0", "model.num_rotations=8"])
    env = cfg.env_config(seed=7)
    assert (env.num_objects, env.rewards.push_idle, env.num_rotations, env.seed) == (4, 0.0, 8, 7)
    assert set(cfg.to_dict()["env"]) == {f.name for f in fields(EnvConfig)} - {"seed", "num_rotations"}
    for key in ("seed", "num_rotations"):
        with pytest.raises(
            ValueError, match=rf"unknown key\(s\) \['{key}'\] in env: allowed \['appearance', 'camera_pixels'"
        ):
            load_config(None, [f"env.{key}=1"])
    with pytest.raises(ValueError, match="env.camera_pixels='big' must be an integer"):
        load_config(None, ["env.camera_pixels=big"])
    saved_env = {  # the env section of a CPU recipe run's config.json, written before this change
        "robot": "panda",
        "scenario": "general",
        "num_objects": 3,
        "num_objects_max": 7,
        "shapes": "train",
        "heightmap_pixels": 128,
        "workspace_size": 0.448,
        "camera_pixels": 320,
        "max_steps": None,
        "rewards": {
            "grasp_success": 1.0,
            "grasp_placed": 0.0,
            "push_success": 0.5,
            "push_harmful": 0.0,
            "push_idle": 0.0,
            "clutter_radius": 0.08,
            "push_min_pixels": 300,
            "push_min_change": 0.01,
            "push_max_change": 0.3,
            "completion_threshold": 0.05,
        },
        "scenes": [],
        "tried_put_backs": False,
    }
    saved = {**load_config(None).to_dict(), "env": saved_env}
    loaded = config_from_dict(saved).to_dict()
    assert loaded["env"].pop("appearance") == "random"  # added since: the appearance that run trained with
    assert {**loaded["env"], "scenes": list(loaded["env"]["scenes"])} == saved_env


def test_env_scenes_in_a_training_config_are_scene_files_checked_up_front(tmp_path):
    from rearrange.training.config import load_config

    scene = Path(__file__).resolve().parents[1] / "experiments" / "scenes" / "example.yaml"
    cfg = load_config(None, [f"env.scenes=[{scene}]"])
    assert cfg.env_config(seed=0).scenes == (str(scene),)
    with pytest.raises(ValueError, match="env.scenes=3 must be a list of strings"):
        load_config(None, ["env.scenes=3"])
    with pytest.raises(ValueError, match="does not exist"):
        load_config(None, [f"env.scenes=[{tmp_path / 'missing.yaml'}]"]).env_config(seed=0)


def test_the_old_flat_keys_load_from_files_overrides_and_saved_configs(tmp_path):
    """Keys now in model.eq3 / model.eq4 / policy.skips still load under their flat names of before
    (``RENAMED_KEYS``): in a config file over a base that uses the new names, in overrides and in a
    saved config; one setting under both names is an error that names both."""
    from rearrange.training.config import RENAMED_KEYS, config_from_dict, current_key

    old_file = tmp_path / "old.yaml"
    old_file.write_text(f"base: {EXPERIMENTS / 'cpu_recipe.yaml'}\nmodel:\n  place_template: lifted\n")
    cfg = load_config(old_file, ["policy.skip_tried_radius=0.03", "model.grasp_correlation=off"])
    assert (cfg.model.eq4.template, cfg.policy.skips.tried_radius, cfg.model.eq3.grasp) == ("lifted", 0.03, False)
    assert cfg.model.eq4.crop_cells == 5  # the base's nested keys stay
    new = load_config(EXPERIMENTS / "cpu_recipe.yaml", ["model.eq4.template=lifted", "policy.skips.tried_radius=0.03"])
    assert cfg.to_dict() == {**new.to_dict(), "model": {**new.to_dict()["model"], "eq3": cfg.to_dict()["model"]["eq3"]}}
    saved = new.to_dict()
    saved["model"]["place_crop_cells"] = saved["model"]["eq4"].pop("crop_cells")
    assert config_from_dict(saved).to_dict() == new.to_dict()
    assert current_key("model.place_template") == "model.eq4.template" and current_key("seed") == "seed"
    assert all(current_key(new_key) == new_key for new_key in RENAMED_KEYS.values())
    both = {"model": {"place_template": "lifted", "eq4": {"template": "window"}}}
    with pytest.raises(ValueError, match="model.place_template and model.eq4.template are one setting"):
        config_from_dict(both)

"""Trustworthy runs: a refused command changes nothing, loading a run runs no code, bad input is a
clear error (exit status 2, one message, nothing written)."""

import hashlib
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from _runs import CPU_YAML, ROOT, SMALL

from rearrange.cli import main
from rearrange.training import Trainer, load_config
from rearrange.training.checkpoint import CheckpointManager, _sha256


@pytest.fixture(scope="module")
def trained_run(tmp_path_factory):
    """A 4-iteration run with checkpoints at 2 and 4 (copy it before changing it)."""
    run = tmp_path_factory.mktemp("trust") / "run"
    trainer = Trainer(load_config(CPU_YAML, SMALL + ["iterations=4", "checkpoint_every=2"]), run)
    trainer.run()
    trainer.close()
    return run


@pytest.fixture
def run_copy(trained_run, tmp_path):
    run = tmp_path / "run"
    shutil.copytree(trained_run, run)
    return run


def _tree_digest(root: Path) -> dict:
    return {
        str(p.relative_to(root)): (hashlib.sha256(p.read_bytes()).hexdigest(), p.stat().st_mtime_ns)
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


def _rewrite_manifest(checkpoint: Path):
    manifest = json.loads((checkpoint / "manifest.json").read_text())
    manifest["files"] = {rel: _sha256(checkpoint / rel) for rel in manifest["files"]}
    (checkpoint / "manifest.json").write_text(json.dumps(manifest))


# ---------------------------------------------------------------- a refused command changes nothing
@pytest.mark.parametrize(
    "override,key",
    [
        ("model.backbone=resnet50", "model.backbone"),
        ("env.num_objects=3", "env.num_objects"),
        ("optim.lr=0.5", "optim.lr"),
    ],
)
def test_refused_resume_leaves_the_run_byte_identical(run_copy, capsys, override, key):
    before = _tree_digest(run_copy)
    assert main(["train", "--resume", str(run_copy), override]) == 2
    err = capsys.readouterr().err
    assert key in err and "iterations" in err  # names the difference and what may change
    assert _tree_digest(run_copy) == before
    # and the run is still usable afterwards
    assert main(["train", "--resume", str(run_copy), "iterations=5"]) == 0
    assert CheckpointManager(run_copy).latest().name == "iter_0000005"


def test_a_run_saved_before_a_config_field_existed_resumes_with_its_default(run_copy):
    """A checkpoint written by an earlier version has the flat key names of that time
    (``model.place_template``, ``RENAMED_KEYS``) and lacks the config fields added since (here
    ``model.place_occupancy_weight``, ``model.eq4.sub_rotations``, ``model.eq4.own_goal*``, ``model.eq3.uncontested*``, ``model.eq3.free_goal_claims``, ``model.eq3.claimants``, ``model.eq3.rivals`` and ``model.eq3.blocker_frames``, whose
    defaults change nothing):
    the resume maps the names and takes the defaults."""
    from rearrange.training.checkpoint import load_tensors, save_tensors
    from rearrange.training.config import RENAMED_KEYS

    for checkpoint in (run_copy / "checkpoints").iterdir():
        state = load_tensors(checkpoint / "state.pt")
        config = state["config"]
        for old, new in RENAMED_KEYS.items():
            (section, name), (_, nested, leaf) = old.split("."), new.split(".")
            config[section][name] = config[section][nested].pop(leaf)
        # born nested: no flat name to save under
        added_since = {
            ("model", "eq3"): {
                "uncontested": False,
                "uncontested_margin": 0.05,
                "free_goal_claims": False,
                "claimants": "standing",
                "rivals": "anyone",
                "blocker_frames": "each",
            },
            ("model", "eq4"): {
                "sub_rotations": 1,
                "own_goal": "best",
                "own_goal_candidates": 8,
                "own_goal_margin": 0.05,
            },
        }
        for section, nested in (("model", "eq3"), ("model", "eq4"), ("policy", "skips")):
            assert config[section].pop(nested) == added_since.get((section, nested), {})
        del config["model"]["place_occupancy_weight"]
        save_tensors(state, checkpoint / "state.pt")
        _rewrite_manifest(checkpoint)
    assert main(["train", "--resume", str(run_copy), "iterations=5"]) == 0
    assert CheckpointManager(run_copy).latest().name == "iter_0000005"


def test_resume_below_the_checkpoint_iteration_is_refused(run_copy, capsys):
    before = _tree_digest(run_copy)
    assert main(["train", "--resume", str(run_copy), "iterations=3"]) == 2
    assert "iterations=3" in capsys.readouterr().err
    assert _tree_digest(run_copy) == before


def test_eval_builds_the_network_from_the_checkpoint_and_names_a_config_json_mismatch(run_copy, capsys):
    config = json.loads((run_copy / "config.json").read_text())
    config["model"]["backbone"] = "resnet50"  # what the old refused resume used to write
    (run_copy / "config.json").write_text(json.dumps(config))
    assert main(["eval", "--checkpoint", str(run_copy), "--episodes", "1", "--max-steps", "1"]) == 2
    err = capsys.readouterr().err
    assert "model.backbone" in err and "'resnet18'" in err and "'resnet50'" in err


# ---------------------------------------------------------------- loading runs no code
class _Payload:
    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return os.system, (f"touch {self.marker}",)


@pytest.mark.parametrize(
    "victim,command",
    [
        ("state.pt", ["eval", "--checkpoint", "{run}", "--episodes", "1", "--max-steps", "1"]),
        ("state.pt", ["train", "--resume", "{run}", "iterations=6"]),
        ("replay/storage.pt", ["train", "--resume", "{run}", "iterations=6"]),  # a resume reads the replay
    ],
)
def test_a_hostile_checkpoint_is_refused_and_runs_nothing(run_copy, tmp_path, capsys, victim, command):
    marker = tmp_path / "pwned"
    newest = CheckpointManager(run_copy).latest()
    torch.save({"payload": _Payload(marker)}, newest / victim)
    _rewrite_manifest(newest)  # the hashes match: only the content is hostile
    CheckpointManager.verify(newest)
    before = _tree_digest(run_copy)
    assert main([a.replace("{run}", str(run_copy)) for a in command]) == 2
    err = capsys.readouterr().err
    assert str(newest / victim) in err and "refused" in err
    assert not marker.exists()
    assert _tree_digest(run_copy) == before


def _write_format1_checkpoint(trainer, path: Path):
    """A checkpoint as rearrange wrote them before the safe format: a pickled state (numpy arrays
    inside), TorchRL's replay dump, a manifest without a format."""
    shutil.rmtree(path, ignore_errors=True)  # the run's own (safe) final checkpoint
    path.mkdir(parents=True)
    torch.save(trainer.state(), path / "state.pt")
    trainer.replay.dumps(path / "replay")
    files = sorted(p for p in path.rglob("*") if p.is_file())
    (path / "manifest.json").write_text(
        json.dumps({"iteration": trainer.iteration, "files": {str(p.relative_to(path)): _sha256(p) for p in files}})
    )


def test_format1_checkpoints_load_only_with_the_opt_in(tmp_path, capsys):
    run = tmp_path / "old"
    trainer = Trainer(load_config(CPU_YAML, SMALL + ["iterations=3", "checkpoint_every=100"]), run)
    trainer.run()
    _write_format1_checkpoint(trainer, run / "checkpoints" / "iter_0000003")
    params = {k: v.clone() for k, v in trainer.qnet.state_dict().items()}
    stored = trainer.replay.storage[: len(trainer.replay)].clone()
    trainer.close()

    assert main(["eval", "--checkpoint", str(run), "--episodes", "1", "--max-steps", "1"]) == 2
    assert "--trust-checkpoint" in capsys.readouterr().err
    resumed = Trainer(
        load_config(CPU_YAML, SMALL + ["iterations=4", "checkpoint_every=100"]), run, resume=True, trust_checkpoint=True
    )
    assert resumed.iteration == 3
    for k, v in resumed.qnet.state_dict().items():
        assert torch.equal(v, params[k]), k
    assert (resumed.replay.storage[: len(resumed.replay)] == stored).all()
    resumed.run()  # its next checkpoint is in the safe format
    resumed.close()
    assert json.loads((run / "checkpoints" / "iter_0000004" / "manifest.json").read_text())["format"] == 2


# ---------------------------------------------------------------- every bad input: exit 2, one message, nothing written
def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


BAD_TRAIN_OVERRIDES = [
    ("logging.log_every=0", "logging.log_every=0"),
    ("checkpoint_every=0", "checkpoint_every=0"),
    ("iterations=-5", "iterations=-5"),
    ("replay.capacity=0", "replay.capacity=0"),
    ("optim.lr=0", "optim.lr=0"),
    ("optim.lr=-0.1", "optim.lr=-0.1"),
    ("optim.lr=.nan", "optim.lr=nan"),
    ("exploration.eps_init=1.5", "exploration.eps_init=1.5"),
    ("replay.alpha=-0.1", "replay.alpha=-0.1"),
    ("replay.beta=2", "replay.beta=2"),
    ("env.rewards.completion_threshold=.nan", "completion_threshold=nan"),
    ("env.rewards.completion_threshold=.inf", "completion_threshold=inf"),
    ("loss.tau=0", "loss.tau=0"),
    ("seed=-1", "seed=-1"),
    ("num_threads=0", "num_threads=0"),
    ("name=../x", "name='../x'"),
    ("name=/tmp/abs", "name='/tmp/abs'"),
    ("name=a/b", "name='a/b'"),
    ("env.num_objects=11", "num_objects=11"),
    ("model.backbone=resnet7", "backbone='resnet7'"),
    ("nosuchkey=1", "nosuchkey"),
    ("optim.lr=[1", "not valid YAML"),
]


@pytest.mark.parametrize("override,message", BAD_TRAIN_OVERRIDES)
def test_bad_train_overrides_exit_2_and_write_nothing(tmp_path, capsys, override, message):
    run = tmp_path / "run"
    assert main(["train", "--config", str(CPU_YAML), "--run-dir", str(run), override]) == 2
    err = capsys.readouterr().err
    assert err.startswith("rearrange: error:") and message in err and "Traceback" not in err
    assert not run.exists()


def test_bad_config_files_exit_2_with_file_and_line(tmp_path, capsys):
    run = tmp_path / "run"
    malformed = _write(tmp_path / "bad.yaml", "base: cpu.yaml\nmodel:\n  backbone: [resnet18\n")
    assert main(["train", "--config", str(malformed), "--run-dir", str(run)]) == 2
    err = capsys.readouterr().err
    assert "bad.yaml" in err and "line" in err and "malformed YAML" in err
    _write(tmp_path / "a.yaml", "base: b.yaml\n")
    _write(tmp_path / "b.yaml", "base: a.yaml\n")
    assert main(["train", "--config", str(tmp_path / "a.yaml"), "--run-dir", str(run)]) == 2
    assert "cycle" in capsys.readouterr().err
    assert main(["train", "--config", str(tmp_path / "missing.yaml"), "--run-dir", str(run)]) == 2
    err = capsys.readouterr().err
    assert "missing.yaml" in err and "does not exist" in err
    assert main(["sweep", str(tmp_path / "nosweep.yaml"), "--sweep-dir", str(tmp_path / "sweep")]) == 2
    err = capsys.readouterr().err
    assert "sweep file" in err and "nosweep.yaml" in err
    assert not run.exists() and not (tmp_path / "sweep").exists()


@pytest.mark.parametrize(
    "argv,message",
    [
        (["eval", "--episodes", "0"], "--episodes"),
        (["eval", "--seed", "-1"], "--seed"),
        (["eval", "--num-objects", "0"], "--num-objects"),
        (["eval", "--num-objects", "11"], "--num-objects"),
        (["eval", "--max-steps", "0"], "--max-steps"),
        (["demo", "--fps", "0"], "--fps"),
        (["eval", "--episodes", "two"], "--episodes"),
    ],
)
def test_bad_command_line_values_exit_2(tmp_path, capsys, argv, message):
    out = tmp_path / "out.json"
    assert main(argv + ["--out", str(out)] if argv[0] == "eval" else argv + ["--out", str(tmp_path / "d.gif")]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert not out.exists()


def test_paper_yaml_offline_stops_at_once_naming_the_weights_file(tmp_path, capsys):
    run = tmp_path / "paper"
    assert main(["train", "--config", str(ROOT / "experiments" / "paper.yaml"), "--run-dir", str(run)]) == 2
    err = capsys.readouterr().err
    assert "densenet121-a639ec97.pth" in err and "hub/checkpoints" in err
    assert not run.exists()


@pytest.mark.parametrize(
    "args,message",
    [
        (["train", "--config", "{tmp}/bad.yaml", "--run-dir", "{tmp}/run"], "malformed YAML at line 2"),
        (["eval", "--episodes", "0"], "--episodes"),
        (["train", "--config", str(CPU_YAML), "--run-dir", "{tmp}/run", "logging.log_every=0"], "logging.log_every=0"),
    ],
)
def test_real_cli_process_reports_bad_input_without_a_traceback(tmp_path, args, message):
    _write(tmp_path / "bad.yaml", "iterations: 10\nname: a: b\n")  # "mapping values are not allowed" on line 2
    argv = [a.replace("{tmp}", str(tmp_path)) for a in args]
    proc = subprocess.run(
        [sys.executable, "-m", "rearrange.cli", *argv], cwd=ROOT, capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 2
    assert message in proc.stderr and "Traceback" not in proc.stderr
    assert not (tmp_path / "run").exists()


# ---------------------------------------------------------------- a policy file users can take
def test_export_writes_a_small_policy_file_that_eval_and_demo_use(trained_run, tmp_path, capsys):
    policy_file = tmp_path / "policy.pt"
    assert main(["export", str(trained_run), "--out", str(policy_file)]) == 0
    assert policy_file.stat().st_size < 20 * 2**20  # the network alone, no replay buffer
    torch.load(policy_file, weights_only=True)  # tensors and plain data only
    from rearrange.policies import TrainedPolicy

    from_run = TrainedPolicy(trained_run, device="cpu")
    from_file = TrainedPolicy.from_policy_file(policy_file, device="cpu")
    for name, value in from_run.qnet.state_dict().items():
        assert torch.equal(value, from_file.qnet.state_dict()[name]), name
    assert from_file.env_overrides() == from_run.env_overrides() and from_file.iteration == 4
    # a run trained on scene files: its policy opens where those files are not
    from_file.config.env.scenes = (str(tmp_path / "not_here"),)
    assert from_file.env_overrides() == from_run.env_overrides()
    runs = {}
    for flag, source in (("--checkpoint", trained_run), ("--policy-file", policy_file)):
        out = tmp_path / f"{flag.strip('-')}.json"
        assert (
            main(
                [
                    "eval",
                    flag,
                    str(source),
                    "--num-objects",
                    "2",
                    "--episodes",
                    "1",
                    "--seed",
                    "7",
                    "--max-steps",
                    "2",
                    "--out",
                    str(out),
                ]
            )
            == 0
        )
        runs[flag] = json.loads(out.read_text())["records"][0]["actions"]
    assert runs["--checkpoint"] == runs["--policy-file"]  # the same network acts the same
    video = tmp_path / "demo.gif"
    assert (
        main(
            [
                "demo",
                "--policy-file",
                str(policy_file),
                "--num-objects",
                "2",
                "--max-steps",
                "1",
                "--no-motion",
                "--fps",
                "2",
                "--out",
                str(video),
            ]
        )
        == 0
    )
    assert video.stat().st_size > 0
    torch.save({"format": "something else"}, tmp_path / "other.pt")
    assert main(["eval", "--policy-file", str(tmp_path / "other.pt"), "--episodes", "1"]) == 2
    assert "not a rearrange policy file" in capsys.readouterr().err


def _decided(trained_run, **decision):
    """The PolicySpec of ``trained_run`` playing with ``decision`` ({"model.eq4.template": ...})."""
    from rearrange.policies.spec import PolicySpec

    return PolicySpec(checkpoint=str(trained_run), decision_overrides=tuple(decision.items()))


def test_a_trained_policy_plays_with_the_skip_tried_radius_it_is_given(trained_run):
    from rearrange.modules.actor import SkipTriedRepeats
    from rearrange.policies.spec import PolicySpec

    def skip_radius(spec):
        opened = spec.open()
        rules = [m for m in opened.for_env(None).actor.modules() if isinstance(m, SkipTriedRepeats)]
        return (rules[0].skip_tried_radius if rules else None), opened.identity

    off = _decided(trained_run, **{"policy.skips.tried_radius": None})
    assert skip_radius(PolicySpec(checkpoint=str(trained_run))) == (None, skip_radius(off)[1])
    radius, identity = skip_radius(_decided(trained_run, **{"policy.skips.tried_radius": 0.014}))
    assert radius == pytest.approx(0.014 * 64 / 0.448)  # metres -> pixels of the run's 64-pixel heightmaps
    assert "skipping tried actions within 0.014 m" in identity  # a resumed protocol will not mix the two
    with pytest.raises(ValueError, match="is for a trained policy"):
        PolicySpec("oracle", decision_overrides=(("policy.skips.tried_radius", 0.02),))
    with pytest.raises(ValueError, match="policy.skips.tried_radius='near' has the wrong type"):
        _decided(trained_run, **{"policy.skips.tried_radius": "near"}).open()
    from rearrange.policies import TrainedPolicy

    with pytest.raises(ValueError, match=r"\['model.backbone'\] cannot change without retraining"):
        TrainedPolicy(trained_run, device="cpu", decision={"model.backbone": "resnet50"})


def test_a_trained_policy_plays_with_the_place_template_it_is_given(trained_run):
    from rearrange.policies.spec import PolicySpec

    trained = PolicySpec(checkpoint=str(trained_run)).open()
    assert trained.for_env(None).qnet.place_head.template.name == "window"  # the run's (cpu.yaml's default)
    lifted = _decided(trained_run, **{"model.eq4.template": "lifted"}).open()
    assert lifted.for_env(None).qnet.place_head.template.name == "lifted"
    assert "Eq. 4 template 'lifted'" in lifted.identity and "template" not in trained.identity
    old_name = _decided(trained_run, **{"model.place_template": "lifted"}).open()  # the flat name of before
    assert old_name.for_env(None).qnet.place_head.template.name == "lifted" and old_name.identity == lifted.identity
    outlined = _decided(trained_run, **{"model.eq4.template": "outlined"}).open()
    assert outlined.for_env(None).qnet.place_head.template.name == "outlined"
    colours = _decided(trained_run, **{"model.eq4.colour_levels": 6}).open()
    assert colours.for_env(None).qnet.network.eq4_features.extractor.colour_levels == 6
    assert trained.for_env(None).qnet.network.eq4_features.extractor.colour_levels is None
    with pytest.raises(
        ValueError, match=r"eq4.template='object' is not supported: allowed \['window', 'lifted', 'outlined'\]"
    ):
        _decided(trained_run, **{"model.eq4.template": "object"}).open()


def test_a_trained_policy_plays_with_the_place_occupancy_weight_it_is_given(trained_run):
    from rearrange.policies.spec import PolicySpec

    trained = PolicySpec(checkpoint=str(trained_run)).open()
    assert trained.for_env(None).qnet.place_head.occupancy_weight == 1.0  # the run's (the paper's)
    heavy = _decided(trained_run, **{"model.eq4.occupancy_weight": 3.0}).open()
    assert heavy.for_env(None).qnet.place_head.occupancy_weight == 3.0
    assert "occupancy weight 3" in heavy.identity and "occupancy" not in trained.identity
    for bad in (0.0, -1.0, float("inf")):
        with pytest.raises(ValueError, match="eq4.occupancy_weight"):
            _decided(trained_run, **{"model.eq4.occupancy_weight": bad}).open()


def test_a_trained_policy_skips_grasps_where_the_goal_matches_when_told(trained_run):
    from rearrange.modules import GoalMatch
    from rearrange.policies.spec import PolicySpec

    def spec(**decision):
        return PolicySpec(
            checkpoint=str(trained_run), decision_overrides=tuple((f"policy.skips.{k}", v) for k, v in decision.items())
        )

    def goal_matches(opened):
        return [m for m in opened.for_env(None).actor.modules() if isinstance(m, GoalMatch)]

    trained = PolicySpec(checkpoint=str(trained_run)).open()
    assert goal_matches(trained) == [] and "goal matches" not in trained.identity  # cpu.yaml: off
    matching = spec(goal_match_threshold=0.95).open()
    (match,) = goal_matches(matching)
    assert match.threshold == 0.95 and (match.pixels.stride, match.window) == (8, 3)  # cpu.yaml's Eq. 3
    assert "GRASPs skipped where the goal matches (s >= 0.95 in 8-pixel cells, window 3)" in matching.identity
    (match,) = goal_matches(spec(goal_match_threshold=0.9, goal_match_stride=4, goal_match_window=1).open())
    assert (match.threshold, match.pixels.stride, match.window) == (0.9, 4, 1)
    for given in (dict(goal_match_stride=4), dict(goal_match_window=1)):
        with pytest.raises(ValueError, match="change nothing for a policy that skips no GRASPs"):
            spec(**given).open()
    with pytest.raises(ValueError, match="policy.skips.goal_match_stride=5 is not allowed"):
        spec(goal_match_threshold=0.9, goal_match_stride=5).open()
    with pytest.raises(ValueError, match="policy.skips.goal_match_window=2 must be an odd number"):
        spec(goal_match_threshold=0.9, goal_match_window=2).open()
    for bad in (0.0, 1.5):
        with pytest.raises(ValueError, match=r"policy.skips.goal_match_threshold=.* must be in \(0, 1\]"):
            spec(goal_match_threshold=bad).open()
    with pytest.raises(ValueError, match="goal_match_threshold='high' has the wrong type"):
        spec(goal_match_threshold="high").open()
    with pytest.raises(ValueError, match="is for a trained policy"):
        PolicySpec("oracle", decision_overrides=(("policy.skips.goal_match_threshold", 0.9),))


def test_a_trained_policy_plays_with_any_decision_key_it_is_given(trained_run):
    from rearrange.policies.spec import PolicySpec

    finer = (("model.eq4.pixel_stride", 2), ("model.eq4.crop_cells", 9))
    opened = PolicySpec(checkpoint=str(trained_run), decision_overrides=finer).open()
    policy = opened.for_env(None)
    assert policy.qnet.eq4_features.extractor.stride == 2 and policy.config.model.eq4.crop_cells == 9
    assert "with model.eq4.pixel_stride=2, model.eq4.crop_cells=9" in opened.identity
    with pytest.raises(ValueError, match=r"model.backbone: not a decision key; allowed \['policy.skips.tried_radius'"):
        PolicySpec(checkpoint=str(trained_run), decision_overrides=(("model.backbone", "resnet50"),))
    with pytest.raises(ValueError, match="given twice"):
        PolicySpec(
            checkpoint=str(trained_run),
            decision_overrides=(("model.eq4.template", "lifted"), ("model.eq4.template", "window")),
        )
    with pytest.raises(ValueError, match=r"eq4.crop_cells=4 must be an odd integer"):
        PolicySpec(checkpoint=str(trained_run), decision_overrides=(("model.eq4.crop_cells", 4),)).open()
    with pytest.raises(ValueError, match="is for a trained policy"):
        PolicySpec("oracle", decision_overrides=(("model.eq4.pixel_stride", 2),))


def test_a_trained_policy_plays_in_envs_with_the_tried_put_backs_it_is_given(trained_run):
    from rearrange.policies.spec import PolicySpec

    trained = PolicySpec(checkpoint=str(trained_run)).open()
    assert trained.env_overrides["tried_put_backs"] is False and "put-backs" not in trained.identity
    with pytest.raises(ValueError, match="changes nothing for a policy that skips no tried actions"):
        _decided(trained_run, **{"env.tried_put_backs": True}).open()  # cpu.yaml skips none
    on = _decided(trained_run, **{"env.tried_put_backs": True, "policy.skips.tried_radius": 0.02}).open()
    assert on.env_overrides["tried_put_backs"] is True and "put-back footprints skipped" in on.identity
    with pytest.raises(ValueError, match="env.tried_put_backs='yes' must be true or false"):
        _decided(trained_run, **{"env.tried_put_backs": "yes"}).open()
    with pytest.raises(ValueError, match="is for a trained policy"):
        PolicySpec("oracle", decision_overrides=(("env.tried_put_backs", True),))


def test_trained_policy_protocol_on_two_workers_gives_the_records_of_one(trained_run, tmp_path):
    records = {}
    for workers in ("1", "2"):
        out = tmp_path / f"workers{workers}"
        argv = ["eval", "--checkpoint", str(trained_run), "--protocol", "ablation", "--episodes", "2"]
        assert main([*argv, "--seed", "11", "--max-steps", "2", "--out-dir", str(out), "--workers", workers]) == 0
        results = json.loads((out / "protocol.json").read_text())["results"]
        records[workers] = {
            name: [{k: v for k, v in r.items() if k != "wall_time_s"} for r in result["records"]]
            for name, result in results.items()
        }
    assert records["1"] == records["2"]
    assert [r["scenario_seed"] for r in records["1"]["general-7"]] == [11, 12]


def test_a_trained_policy_plays_scene_files(trained_run, tmp_path):
    """``rearrange eval --checkpoint RUN --scenes ...``: the run's network settings (64 px, R = 4) and
    the scene files' objects together; the records name their scenes."""
    for seed in (3, 4):
        scene = tmp_path / f"two_{seed}.yaml"
        argv = ["scene", "export", "--num-objects", "2", "--seed", str(seed), "--out", str(scene)]
        assert main(argv) == 0
    out = tmp_path / "scenes.json"
    argv = ["eval", "--checkpoint", str(trained_run), "--scenes", str(tmp_path), "--max-steps", "2", "--out", str(out)]
    assert main(argv) == 0
    result = json.loads(out.read_text())
    assert [r["scene"] for r in result["records"]] == ["two_3", "two_4"]
    assert all(r["num_objects"] == 2 and r["primitives"] <= 2 for r in result["records"])
    assert set(result["scenes"]) == {"two_3", "two_4"} and result["config"]["heightmap_pixels"] == 64

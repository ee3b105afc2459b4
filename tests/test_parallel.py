"""Parallel evaluation (``rearrange.evaluation.parallel``): N simulator processes give exactly the
records of one, a killed worker's episode is played again (or reported as ``worker_died``), and an
interrupted protocol continues from its journal."""

from __future__ import annotations

import json
import os
import signal

import pytest

from rearrange.cli import main
from rearrange.evaluation import summarize
from rearrange.evaluation.parallel import EpisodeJob, EpisodeJournal, play_jobs, resolve_workers
from rearrange.evaluation.protocol import Setting, run_protocol
from rearrange.policies.spec import PolicySpec

ENV = dict(num_objects=1, max_steps=4, heightmap_pixels=64, num_rotations=8)


def without_wall_time(records):
    return [{k: v for k, v in r.to_dict().items() if k != "wall_time_s"} for r in records]


@pytest.fixture(scope="module")
def oracle_jobs():
    return [EpisodeJob.of("general-1", ENV, seed) for seed in (40, 41, 42)]


@pytest.fixture(scope="module")
def sequential(oracle_jobs):
    return play_jobs(oracle_jobs, PolicySpec("oracle"), workers=1)


def test_two_workers_give_the_records_of_one(oracle_jobs, sequential):
    parallel = play_jobs(oracle_jobs, PolicySpec("oracle"), workers=2)
    assert [r.scenario_seed for r in parallel] == [40, 41, 42]
    assert without_wall_time(parallel) == without_wall_time(sequential)
    assert all(r.completed for r in sequential)


def test_random_policy_episode_depends_on_its_seed_alone():
    spec = PolicySpec("random", seed=7)
    jobs = [EpisodeJob.of("general-1", ENV, seed) for seed in (5, 6)]
    alone = play_jobs(jobs[1:], spec)  # seed 6 without seed 5 before it
    both = play_jobs(jobs, spec, workers=2)
    assert without_wall_time(both[1:]) == without_wall_time(alone)
    assert both[0].actions != both[1].actions


def test_a_killed_worker_episode_is_played_again(oracle_jobs, sequential):
    killed = []

    def kill_first_dispatch_of_41(job, pid):
        if job.seed == 41 and not killed:
            killed.append(pid)
            os.kill(pid, signal.SIGKILL)

    records = play_jobs(oracle_jobs, PolicySpec("oracle"), workers=2, on_dispatch=kill_first_dispatch_of_41)
    assert len(killed) == 1
    assert without_wall_time(records) == without_wall_time(sequential)


def test_an_episode_whose_worker_always_dies_is_reported_failed(oracle_jobs, sequential):
    deaths = []

    def kill_41(job, pid):
        if job.seed == 41:
            deaths.append(pid)
            os.kill(pid, signal.SIGKILL)

    records = play_jobs(oracle_jobs, PolicySpec("oracle"), workers=2, on_dispatch=kill_41)
    assert len(deaths) == 2 and deaths[0] != deaths[1]  # retried once, on another (new) worker
    assert records[1].terminated_reason == "worker_died" and records[1].failure_cause == "worker_died"
    assert without_wall_time([records[0], records[2]]) == without_wall_time([sequential[0], sequential[2]])
    summary = summarize(records)
    assert summary["failure_causes"]["worker_died"] == 1 and summary["completion_rate"] == pytest.approx(2 / 3)


def test_workers_needs_a_policy_spec(oracle_jobs):
    with pytest.raises(ValueError, match="needs a PolicySpec"):
        play_jobs(oracle_jobs, lambda env: None, workers=2)


@pytest.mark.parametrize("value", ["0", "-1", "two", "1.5"])
def test_bad_worker_counts_are_refused(value):
    with pytest.raises(ValueError, match="workers"):
        resolve_workers(value)
    assert resolve_workers("auto") >= 1 and resolve_workers("3") == 3


def test_interrupted_protocol_resumes_from_its_journal(tmp_path, sequential):
    settings = (Setting("general", 1),)
    header = dict(protocol="test", seed=40)
    path = tmp_path / "episodes.jsonl"
    args = dict(settings=settings, episodes=3, seed=40, shapes="train", env_kwargs=ENV, progress=False)
    full = run_protocol(PolicySpec("oracle"), journal=EpisodeJournal(path, header), **args)
    lines = path.read_text().splitlines()
    assert len(lines) == 4  # the header and one line per episode
    # a kill during the third episode's line: two episodes recorded and half a line
    path.write_text("\n".join(lines[:3]) + "\n" + lines[3][: len(lines[3]) // 2])
    played = []
    journal = EpisodeJournal(path, header, resume=True)
    assert sorted(journal.done) == [("general-1", 40), ("general-1", 41)]
    original_append = journal.append
    journal.append = lambda job, record: (played.append(job.seed), original_append(job, record))
    resumed = run_protocol(PolicySpec("oracle"), journal=journal, **args)
    assert played == [42]
    for result in (full, resumed):
        assert [{k: v for k, v in r.items() if k != "wall_time_s"} for r in result["general-1"]["records"]] == (
            without_wall_time(sequential)
        )
    assert len(path.read_text().splitlines()) == 4


def test_resume_of_another_evaluation_is_refused_and_changes_nothing(tmp_path):
    path = tmp_path / "episodes.jsonl"
    EpisodeJournal(path, dict(protocol="paper", seed=0))
    before = path.read_bytes()
    with pytest.raises(ValueError, match="seed: 0 there, 5 now"):
        EpisodeJournal(path, dict(protocol="paper", seed=5), resume=True)
    assert path.read_bytes() == before


def test_cli_refuses_resume_without_protocol_and_bad_workers(capsys):
    assert main(["eval", "--episodes", "1", "--resume"]) == 2
    assert "--resume continues an interrupted --protocol" in capsys.readouterr().err
    assert main(["eval", "--episodes", "1", "--workers", "0"]) == 2
    assert "workers='0'" in capsys.readouterr().err


def test_cli_protocol_with_two_workers_writes_the_journal(tmp_path):
    out = tmp_path / "eval"
    argv = ["eval", "--policy", "oracle", "--protocol", "ablation", "--episodes", "1", "--seed", "40"]
    argv += ["--max-steps", "2", "--out-dir", str(out), "--workers", "2"]
    assert main(argv) == 0
    lines = (out / "episodes.jsonl").read_text().splitlines()
    assert json.loads(lines[0])["header"]["protocol"] == "ablation" and len(lines) == 4
    protocol = json.loads((out / "protocol.json").read_text())
    assert sorted(protocol["results"]) == ["general-4", "general-7", "swap-3"]
    assert main([*argv, "--resume"]) == 0  # everything recorded: nothing is played again
    assert len((out / "episodes.jsonl").read_text().splitlines()) == 4


# ---------------------------------------------------------------- Ray: on the local head of conftest.ray_head
def test_ray_actors_give_the_records_of_one_process(ray_head, oracle_jobs, sequential):
    killed = []

    def kill_first_dispatch_of_42(job, pid):
        if job.seed == 42 and not killed:
            killed.append(pid)
            os.kill(pid, signal.SIGKILL)  # the head runs on this machine: its actors are local processes

    records = play_jobs(
        oracle_jobs,
        PolicySpec("oracle"),
        workers=2,
        backend="ray",
        ray_address=ray_head,
        on_dispatch=kill_first_dispatch_of_42,
    )
    assert len(killed) == 1  # the killed actor's episode was played again by a new actor
    assert without_wall_time(records) == without_wall_time(sequential)


def test_cli_protocol_on_ray(ray_head, tmp_path):
    out = tmp_path / "eval"
    argv = ["eval", "--policy", "oracle", "--protocol", "ablation", "--episodes", "1", "--seed", "40"]
    argv += ["--max-steps", "2", "--out-dir", str(out), "--workers", "2"]
    assert main([*argv, "--backend", "ray", "--ray-address", ray_head]) == 0
    ray_results = json.loads((out / "protocol.json").read_text())["results"]
    assert main([*argv, "--workers", "1", "--out-dir", str(tmp_path / "one")]) == 0
    one = json.loads((tmp_path / "one" / "protocol.json").read_text())["results"]
    strip = lambda results: {  # noqa: E731
        name: [{k: v for k, v in r.items() if k != "wall_time_s"} for r in res["records"]]
        for name, res in results.items()
    }
    assert strip(ray_results) == strip(one)


def test_unknown_backend_is_refused(oracle_jobs):
    with pytest.raises(ValueError, match="backend='spark' is unknown"):
        play_jobs(oracle_jobs, PolicySpec("oracle"), workers=2, backend="spark")

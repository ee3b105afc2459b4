"""The paper's evaluation protocol: JSON, Markdown tables and plot; numbers equal plain eval."""

import json

from rearrange.cli import main
from rearrange.evaluation.protocol import NERP_RESULTS, PAPER_RESULTS, PAPER_SETTINGS


def test_oracle_protocol_writes_report_matching_plain_eval(tmp_path, capsys):
    out = tmp_path / "eval"
    assert (
        main(
            [
                "eval",
                "--policy",
                "oracle",
                "--protocol",
                "paper",
                "--episodes",
                "1",
                "--seed",
                "21",
                "--out-dir",
                str(out),
            ]
        )
        == 0
    )
    report = json.loads((out / "protocol.json").read_text())["results"]
    assert set(report) == {s.name for s in PAPER_SETTINGS}
    for r in report.values():
        assert r["episodes"] == 1 and r["shapes"] == "test" and "completion_rate_stderr" in r
        assert "grasp_after_push_success_rate" in r and "std_steps" in r
        failed = sum(not e["completed"] for e in r["records"])
        assert sum(r["failure_causes"].values()) == failed
        assert [e["failure_cause"] for e in r["records"] if e["completed"]] == [None] * (1 - failed)
    table = (out / "protocol.md").read_text()
    assert "Table I" in table and "Table II" in table and "## Failure causes" in table
    for pair in list(PAPER_RESULTS.values()) + list(NERP_RESULTS.values()):
        assert f"{pair[0][0]:.2f} ± {pair[0][1]:.2f}" in table  # the published numbers sit beside ours
    assert (out / "protocol.png").stat().st_size > 10_000

    single = tmp_path / "swap.json"
    assert (
        main(
            [
                "eval",
                "--policy",
                "oracle",
                "--scenario",
                "swap",
                "--shapes",
                "test",
                "--episodes",
                "1",
                "--seed",
                "21",
                "--out",
                str(single),
            ]
        )
        == 0
    )
    plain = json.loads(single.read_text())
    assert plain["records"][0]["actions"] == report["swap-3"]["records"][0]["actions"]
    assert plain["completion_rate"] == report["swap-3"]["completion_rate"]
    assert plain["mean_steps"] == report["swap-3"]["mean_steps"]


def test_episode_diagnostics_count_regrasps_of_placed_objects_and_place_errors():
    import torch

    from rearrange.envs import RearrangeEnv
    from rearrange.evaluation.episodes import run_episode, summarize
    from rearrange.policies import OraclePolicy

    env = RearrangeEnv(num_objects=3, seed=11)
    oracle = OraclePolicy(env)
    regrasped = []

    def policy(td):  # the oracle, except that its first placed object is grasped once more
        placed = [i for i, d in enumerate(env.goal_distances()) if d < 0.05 and i == oracle._last_placed]
        if placed and not regrasped and not bool(td["holding"]):
            action = oracle.grasp_action(placed[0], td["depth_heightmap"][0].numpy())
            regrasped.append(placed[0])
            return td.set("action", torch.tensor(action))
        if bool(td["holding"]):
            oracle._last_placed = env.held_object
        return oracle(td)

    oracle._last_placed = None
    try:
        record = run_episode(env, policy)
    finally:
        env.close()
    assert regrasped and record.placed_regrasps == 1
    places = sum(a[0] == 2 for a in record.actions)
    assert places == len(record.place_errors) == record.grasp_successes
    assert record.completed and max(record.place_errors) < 0.05
    summary = summarize([record])
    assert summary["placed_regrasp_rate"] == 1 / record.grasp_successes
    assert summary["place_within_threshold_rate"] == 1.0 and 0 <= summary["median_place_error_m"] < 0.05

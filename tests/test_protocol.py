"""The paper's evaluation protocol: JSON, Markdown tables and plot; numbers equal plain eval."""

import json

from rearrange.cli import main
from rearrange.evaluation.protocol import NERP_RESULTS, PAPER_RESULTS, PAPER_SETTINGS


def test_oracle_protocol_writes_report_matching_plain_eval(tmp_path, capsys):
    out = tmp_path / "eval"
    assert main(["eval", "--policy", "oracle", "--protocol", "paper", "--episodes", "1", "--seed", "21",
                 "--out-dir", str(out)]) == 0
    report = json.loads((out / "protocol.json").read_text())["results"]
    assert set(report) == {s.name for s in PAPER_SETTINGS}
    for name, r in report.items():
        assert r["episodes"] == 1 and r["shapes"] == "test" and "completion_rate_stderr" in r
        assert "grasp_after_push_success_rate" in r and "std_steps" in r
    table = (out / "protocol.md").read_text()
    assert "Table I" in table and "Table II" in table
    for pair in list(PAPER_RESULTS.values()) + list(NERP_RESULTS.values()):
        assert f"{pair[0][0]:.2f} ± {pair[0][1]:.2f}" in table  # the published numbers sit beside ours
    assert (out / "protocol.png").stat().st_size > 10_000

    single = tmp_path / "swap.json"
    assert main(["eval", "--policy", "oracle", "--scenario", "swap", "--shapes", "test", "--episodes", "1",
                 "--seed", "21", "--out", str(single)]) == 0
    plain = json.loads(single.read_text())
    assert plain["records"][0]["actions"] == report["swap-3"]["records"][0]["actions"]
    assert plain["completion_rate"] == report["swap-3"]["completion_rate"]
    assert plain["mean_steps"] == report["swap-3"]["mean_steps"]

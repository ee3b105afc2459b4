"""The scripts that make the docs' result tables: the generalisation table's cells, two evaluations
compared episode by episode, and the frozen fixtures made again for one experiment file."""

import json
import shutil
import sys
from pathlib import Path

import pytest
import torch

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "scripts"))
sys.path.insert(0, str(REPO / "tests" / "data"))
try:
    import compare_episodes as compare
    import generalisation_checks as checks
    import generalisation_table as table
    import make_frozen as frozen
finally:
    sys.path.remove(str(REPO / "scripts"))
    sys.path.remove(str(REPO / "tests" / "data"))


def _commands(out: str) -> list[str]:
    return [line for line in out.splitlines() if line.startswith("rearrange ")]


def test_the_reported_cells_are_the_whole_protocol_in_own_colours_and_single_settings_otherwise(tmp_path, capsys):
    args = ["--split", "test", "--seed", "70000", "--episodes", "50", "--policy", "shipped", "--read-only"]
    assert table.main([*args, "--cells", "reported", "--out-dir", str(tmp_path)]) == 0
    commands = _commands(capsys.readouterr().out)
    protocols = [c for c in commands if "--protocol paper" in c]
    assert len(protocols) == 1 and "--appearance random" in protocols[0]
    single = sorted(
        c.split("--scenario general --num-objects ")[1][0] + c.split("--appearance ")[1].split()[0]
        for c in commands
        if "--scenario" in c
    )
    assert single == ["4lookalike", "4one", "4palette:tab10", "7one"]
    assert not any(tmp_path.glob("shipped/*"))  # --read-only ran nothing
    assert table.main([*args, "--out-dir", str(tmp_path)]) == 0  # every cell: the protocol in each appearance
    assert sum("--protocol paper" in c for c in _commands(capsys.readouterr().out)) == len(table.APPEARANCES)


def test_a_finished_cell_is_read_back_and_a_missing_one_shows_a_dash(tmp_path, capsys):
    cell = tmp_path / "oracle" / "one"
    cell.mkdir(parents=True)
    (cell / "general-4.json").write_text(json.dumps({"completion_rate": 0.9, "episodes": 50}))
    args = ["--split", "test", "--seed", "70000", "--episodes", "50", "--policy", "oracle", "--policy", "shipped"]
    assert (
        table.main([*args, "--cells", "reported", "--appearances", "one", "--read-only", "--out-dir", str(tmp_path)])
        == 0
    )
    rows = [line for line in capsys.readouterr().out.splitlines() if line.startswith("| test families")]
    assert rows == ["| test families, general-4 | one | 45/50 (90 ± 4%) | - |"]
    table_json = json.loads((tmp_path / "table.json").read_text())
    assert table_json["rows"] == [{"objects": "test families, general-4", "appearance": "one", "oracle": [45, 50]}]


def test_the_mesh_rows_alone_need_mesh_scenes(capsys):
    with pytest.raises(SystemExit):
        table.main(
            [
                "--split",
                "test",
                "--seed",
                "1",
                "--policy",
                "oracle",
                "--mesh-only",
                "--mesh-scenes",
                "0",
                "--out-dir",
                "unused",
            ]
        )
    assert "--mesh-only needs mesh scenes" in capsys.readouterr().err


def test_the_checks_hold_each_cell_to_its_threshold_and_its_two_standard_error_bound(tmp_path, capsys):
    rows = [
        {"objects": "test families, general-7", "appearance": "one", "seed1": [12, 20]},  # bound 55.6%
        {"objects": "test families, general-4", "appearance": "one", "seed1": [11, 20], "other": [20, 20]},
        {"objects": "test families, general-4", "appearance": "palette:tab10", "seed1": [3, 20]},  # no threshold
        {"objects": "test families, swap-3", "appearance": "random", "seed1": [13, 20]},  # the paper: 62.5%
    ]
    path = tmp_path / "table.json"
    path.write_text(json.dumps({"split": "test", "seed": 70000, "rows": rows}))
    got = {(r["objects"], r["appearance"]): r for r in checks.checks(json.loads(path.read_text()), "seed1")}
    assert set(got) == {(row["objects"], row["appearance"]) for row in rows} - {
        ("test families, general-4", "palette:tab10")
    }
    grey7, grey4, swap = (
        got[k] for k in [(r["objects"], r["appearance"]) for r in rows if r["appearance"] != "palette:tab10"]
    )
    assert grey7["bound"] == pytest.approx(0.75 - 2 * 0.0968246, abs=1e-6)
    assert (grey7["at_threshold"], grey7["within_two_se"]) == (False, True)  # 60% against 75%, bound 55.6%
    assert (grey4["at_threshold"], grey4["within_two_se"]) == (False, False)  # 55% against 90%, bound 76.6%
    assert (swap["threshold"], swap["at_threshold"]) == (0.625, True)
    assert checks.main([str(path), "--policy", "seed1"]) == 0
    assert "| test families, general-7 | one | 12/20 | 75.0% | 55.6% | no | yes |" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        checks.main([str(path), "--policy", "nobody"])
    assert "'nobody' has no column" in capsys.readouterr().err


def _records(completed: dict[int, bool]) -> list[dict]:
    return [{"scenario_seed": seed, "completed": done} for seed, done in completed.items()]


def test_two_evaluations_pair_episode_by_episode_across_protocol_and_single_setting_files(tmp_path, capsys):
    first, second = tmp_path / "a", tmp_path / "b"
    for root, general4, swap in (
        (first, {1: True, 2: False, 3: False, 4: True}, {7: False, 8: True}),
        (second, {1: True, 2: True, 3: True, 4: False}, {7: True, 8: True, 9: True}),
    ):
        (root / "random").mkdir(parents=True)
        results = {"general-4": {"records": _records(general4)}, "swap-3": {"records": _records(swap)}}
        (root / "random" / "protocol.json").write_text(json.dumps({"label": "x", "results": results}))
        one = {"config": {"scenario": "general", "num_objects": 7}, "records": _records({5: False, 6: True})}
        (root / "one").mkdir()
        (root / "one" / "general-7.json").write_text(json.dumps(one))
    (second / "table.json").write_text(json.dumps({"rows": []}))  # a JSON that holds no results is passed over
    rows = {r["cell"]: r for r in compare.compare(first, second)}
    assert rows["random/protocol / general-4"] == {
        "cell": "random/protocol / general-4",
        "episodes": 4,
        "first": 2,
        "second": 3,
        "gained": 2,
        "lost": 1,
        "unpaired": 0,
        "p_one_sided": 0.5,
    }
    assert (rows["random/protocol / swap-3"]["episodes"], rows["random/protocol / swap-3"]["unpaired"]) == (2, 1)
    assert rows["one/general-7 / general-7"]["gained"] == rows["one/general-7 / general-7"]["lost"] == 0
    total = rows["total"]
    assert (total["episodes"], total["gained"], total["lost"]) == (8, 3, 1)
    assert total["p_one_sided"] == pytest.approx(5 / 16)  # P(at least 3 of 4 fair flips)
    assert compare.main([str(first), str(second)]) == 0
    assert "| total | 8 (1 unpaired left out) | 4 | 6 | 3 | 1 | 0.31 |" in capsys.readouterr().out


def test_evaluations_of_other_seeds_or_settings_do_not_compare(tmp_path):
    for name, seed in (("a.json", 1), ("b.json", 2)):
        report = {"config": {"scenario": "general", "num_objects": 4}, "records": _records({seed: True})}
        (tmp_path / name).write_text(json.dumps(report))
    rows = compare.compare(tmp_path / "a.json", tmp_path / "b.json")
    assert rows[0]["episodes"] == 0 and rows[0]["unpaired"] == 2
    (tmp_path / "c.json").write_text(json.dumps({"config": {"scenario": "swap", "num_objects": 3}, "records": []}))
    with pytest.raises(SystemExit, match="share no"):
        compare.compare(tmp_path / "a.json", tmp_path / "c.json")


def test_refreezing_one_file_remakes_its_fixtures_and_leaves_the_others(tmp_path, monkeypatch):
    copy = tmp_path / "frozen"
    shutil.copytree(frozen.FROZEN, copy)
    monkeypatch.setattr(frozen, "FROZEN", copy)
    target, other = Path("experiments/cpu.yaml"), Path("experiments/cpu_recipe.yaml")
    fixture = frozen.config_fixture(target)
    expected = fixture.read_text()
    fixture.write_text("{}")  # a stale fixture
    saved = torch.load(copy / "q_maps.pt", weights_only=True)
    saved["files"][str(target)] = "stale"
    torch.save(saved, copy / "q_maps.pt")
    others = {p: frozen.config_fixture(p).read_text() for p in frozen.experiment_files() if p != target}
    sys.path.insert(0, str(REPO / "tests" / "data"))
    try:
        frozen.refreeze(target)
    finally:
        sys.path.remove(str(REPO / "tests" / "data"))
    refrozen, before = json.loads(fixture.read_text()), json.loads(expected)
    # today's resolved config: the file's own values, and keys added since the freeze at their defaults
    assert refrozen["iterations"] == before["iterations"] == 1500 and refrozen["env"]["heightmap_pixels"] == 128
    assert frozen.as_frozen(refrozen, before) == before
    assert {p: frozen.config_fixture(p).read_text() for p in others} == others
    after = torch.load(copy / "q_maps.pt", weights_only=True)
    original = torch.load(frozen.DATA / "frozen" / "q_maps.pt", weights_only=True)
    assert after["files"] == original["files"] and after["files"][str(other)] == original["files"][str(other)]
    with pytest.raises(SystemExit, match="not an experiment file"):
        frozen.refreeze(Path("experiments/nowhere.yaml"))

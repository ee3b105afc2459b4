"""The code passes ruff's lint and is formatted as ruff formats it (the rules are in pyproject.toml)."""

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("command", [["check", "."], ["format", "--check", "."]], ids=["lint", "format"])
def test_ruff(command):
    result = subprocess.run(
        [sys.executable, "-m", "ruff", *command], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-2000:]


HEX_WORD = re.compile(r"\b[0-9a-f]{7,40}\b")


def test_no_commit_hash_of_this_repository_in_the_code_or_the_experiment_files():
    # measurements and the commits they were made at belong in docs/'s tables, not in code or configs
    result = subprocess.run(["git", "rev-list", "--all"], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    commits = result.stdout.split()
    assert commits, "no commits: the test would find nothing"
    prefixes = {c[:7] for c in commits}
    found = []
    for path in sorted([*(ROOT / "rearrange").rglob("*.py"), *(ROOT / "experiments").rglob("*.y*ml")]):
        for number, line in enumerate(path.read_text().splitlines(), 1):
            for word in HEX_WORD.findall(line):
                if word[:7] in prefixes and any(c.startswith(word) for c in commits):
                    found.append(f"{path.relative_to(ROOT)}:{number}: {word}")
    assert not found, "\n".join(found)


MAX_FUNCTION_LINES = 80


def test_no_function_in_the_package_is_longer_than_80_lines():
    import ast

    long = []
    for path in sorted((ROOT / "rearrange").rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                lines = node.end_lineno - node.lineno + 1
                if lines > MAX_FUNCTION_LINES:
                    long.append(f"{path.relative_to(ROOT)}:{node.lineno} {node.name}: {lines} lines")
    assert not long, "\n".join(long)


# what the levers are and were called as settings or attributes of the heads and the Q network
# (QNetConfig's fields, in its eq3 / eq4 sections and by their old flat, flag and attribute names); the
# paper's two switches and the rotation mode aside
LEVER_NAMES = {
    "similarity",
    "push",
    "features",
    "pixel_stride",
    "colour_levels",
    "height_levels",
    "skips",
    "tried_radius",
    "place_features",
    "grasp_similarity_features",
    "push_correlation",
    "goal_correlation",
    "centre_correlations",
    "centred",
    "place_template",
    "template",
    "place_occupancy_weight",
    "occupancy_weight",
    "place_outside_forbidden",
    "outside_forbidden",
    "place_pixel_stride",
    "place_colour_levels",
    "place_trunks",
    "similarity_features",
    "skip_tried_radius",
    "tried_put_backs",
}


def _names_in(node) -> set:
    import ast

    return {n.id for n in ast.walk(node) if isinstance(n, ast.Name)} | {
        n.attr for n in ast.walk(node) if isinstance(n, ast.Attribute)
    }


def test_the_heads_and_the_q_network_have_no_branch_on_a_lever():
    # a lever is a part the heads and the network are given, not an `if` inside them
    import ast

    found = []
    for name in ("heads.py", "qnet.py"):
        path = ROOT / "rearrange" / "modules" / name
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.If, ast.IfExp, ast.While)):
                levers = _names_in(node.test) & LEVER_NAMES
                if levers:
                    found.append(f"{name}:{node.lineno}: {sorted(levers)}")
            elif isinstance(node, ast.comprehension):
                for condition in node.ifs:
                    if _names_in(condition) & LEVER_NAMES:
                        found.append(f"{name}:{condition.lineno}: {sorted(_names_in(condition) & LEVER_NAMES)}")
    assert not found, "\n".join(found)


def test_the_lever_branch_check_sees_a_branch():
    # the check above would pass on anything if it could not see a lever's `if`
    import ast

    branch = ast.parse("if self.config.eq4.template == 'lifted':\n    pass").body[0]
    assert _names_in(branch.test) & LEVER_NAMES == {"template"}

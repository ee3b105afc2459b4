"""The documentation site builds with warnings as errors, and a reference to a renamed name breaks it.

``mkdocs build --strict`` renders the API pages from the docstrings with mkdocstrings (statically:
nothing is imported, so no simulator is needed) and resolves every ``[text][rearrange....]``
cross-reference; any warning fails the build.
"""

import os
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PAGES = (
    "index",
    "conventions",
    "architecture",
    "api",
    "paper-to-code",
    "reproduction",
    "ablations",
    "reuse",
    "troubleshooting",
)


def build(config: Path, site_dir: Path) -> subprocess.CompletedProcess:
    """``python -m mkdocs build --strict`` with the interpreter running the tests (the venv's)."""
    env = dict(os.environ, OMP_NUM_THREADS="1", PYTHONDONTWRITEBYTECODE="1")
    return subprocess.run(
        [
            sys.executable,
            "-m",
            "mkdocs",
            "build",
            "--strict",
            "--config-file",
            str(config),
            "--site-dir",
            str(site_dir),
        ],
        cwd=config.parent,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )


def test_docs_build_strict_without_warnings(tmp_path):
    site = tmp_path / "site"
    result = build(ROOT / "mkdocs.yml", site)
    output = result.stdout + result.stderr
    assert result.returncode == 0, f"mkdocs build --strict failed:\n{output}"
    warnings = [line for line in output.splitlines() if "WARNING" in line or "ERROR" in line]
    assert not warnings, "mkdocs build printed warnings:\n" + "\n".join(warnings)
    for page in PAGES:
        assert (site / f"{page}.html").is_file(), f"{page}.html missing from the site:\n{output}"
    api = (site / "api.html").read_text()
    for identifier in (
        "envs.torchrl_env.RearrangeEnv",
        "modules.qnet_module.RearrangeQNet",
        "modules.actor.RearrangeActor",
        "objectives.loss.RearrangementLoss",
        "modules.correlation.grasp_correlation_subtraction",
        "modules.heads.PlaceHead",
        "training.trainer.Trainer",
        "evaluation.protocol.run_protocol",
        "policies.oracle.OraclePolicy",
    ):
        assert f'id="rearrange.{identifier}"' in api, f"rearrange.{identifier} is not rendered on the API page"
    svg = site / "figures" / "architecture.svg"
    assert svg.is_file()
    assert ET.parse(svg).getroot().tag.endswith("svg")
    assert "figures/architecture.svg" in (site / "architecture.html").read_text()


def _copy_of_the_docs(tmp_path: Path) -> Path:
    """mkdocs.yml and docs/ copied, the package linked, so that a page can be broken on purpose."""
    work = tmp_path / "work"
    work.mkdir()
    shutil.copy(ROOT / "mkdocs.yml", work / "mkdocs.yml")
    shutil.copytree(ROOT / "docs", work / "docs")
    (work / "rearrange").symlink_to(ROOT / "rearrange", target_is_directory=True)
    return work


def test_a_directive_for_a_missing_name_breaks_the_build(tmp_path):
    work = _copy_of_the_docs(tmp_path)
    api = work / "docs" / "api.md"
    api.write_text(api.read_text() + "\n::: rearrange.modules.correlation.no_such_function\n")
    result = build(work / "mkdocs.yml", tmp_path / "site")
    assert result.returncode != 0, "a ::: directive for a missing name did not break the build"
    assert "no_such_function" in result.stdout + result.stderr


def test_a_cross_reference_to_a_missing_name_breaks_the_build(tmp_path):
    work = _copy_of_the_docs(tmp_path)
    page = work / "docs" / "paper-to-code.md"
    page.write_text(page.read_text() + "\nSee [gone][rearrange.modules.correlation.no_such_function].\n")
    result = build(work / "mkdocs.yml", tmp_path / "site")
    output = result.stdout + result.stderr
    assert result.returncode != 0, "a cross-reference to a missing name did not break the build"
    assert "rearrange.modules.correlation.no_such_function" in output, output


def test_learning_curve_script_plots_committed_metrics(tmp_path):
    """docs/figures/make_learning_curves.py draws any metrics.csv the trainer writes."""
    csv_path = tmp_path / "run_a.csv"
    csv_path.write_text("iteration,grasp_success_rate,completion_rate\n10,0.1,\n20,0.5,0.25\n30,0.75,0.5\n")
    out = tmp_path / "curves.png"
    result = subprocess.run(
        [sys.executable, str(ROOT / "docs" / "figures" / "make_learning_curves.py"), str(csv_path), "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 0, result.stderr
    assert out.stat().st_size > 5_000
    missing = subprocess.run(
        [sys.executable, str(ROOT / "docs" / "figures" / "make_learning_curves.py"), str(tmp_path / "none.csv")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert missing.returncode == 2 and "none.csv" in missing.stderr

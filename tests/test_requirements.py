"""``requirements.lock`` pins the environment the suite runs in: every pinned distribution is
installed at exactly its pinned version (when the Python is the lock's), and the libraries the
project is built on are among the pins."""

from __future__ import annotations

import platform
import re
from importlib import metadata
from pathlib import Path

import pytest

LOCK = Path(__file__).resolve().parents[1] / "requirements.lock"


def pins() -> dict[str, str]:
    found = {}
    for line in LOCK.read_text().splitlines():
        if line.strip() and not line.startswith("#"):
            name, version = line.split("==")
            found[re.sub(r"[-_.]+", "-", name).lower()] = version.strip()
    return found


def test_lock_pins_the_core_libraries():
    assert {"torch", "torchrl", "tensordict", "mani-skill", "sapien", "wandb"} <= set(pins())
    assert "rearrange" not in pins()  # the project itself is installed from the checkout


def test_installed_versions_are_the_pinned_ones():
    lock_python = re.search(r"Python ([0-9.]+),", LOCK.read_text().splitlines()[0]).group(1)
    if platform.python_version() != lock_python:
        pytest.skip(
            f"Python {platform.python_version()} is not the lock's {lock_python}: setup.sh used pyproject's bounds"
        )
    wrong = {}
    for name, version in pins().items():
        try:
            installed = metadata.version(name)
        except metadata.PackageNotFoundError:
            installed = None
        if installed != version:
            wrong[name] = (version, installed)
    assert not wrong, f"installed versions differ from requirements.lock (pinned, installed): {wrong}"

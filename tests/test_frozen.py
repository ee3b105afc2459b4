"""Behaviour frozen before the levers' refactor (tests/data/make_frozen.py): every experiment file
resolves to the config it resolved to, and every lever file's model gives the Q maps it gave."""

import json
import sys
from pathlib import Path

import pytest
import torch

from rearrange.training.config import load_config

DATA = Path(__file__).parent / "data"
sys.path.insert(0, str(DATA))
try:
    import make_frozen as frozen
finally:
    sys.path.remove(str(DATA))

REPO = frozen.REPO
Q_MAPS = torch.load(frozen.FROZEN / "q_maps.pt", weights_only=True)


@pytest.mark.parametrize("path", frozen.experiment_files(), ids=str)
def test_every_experiment_file_resolves_to_its_frozen_config(path):
    fixture = frozen.config_fixture(path)
    assert fixture.is_file(), f"{path} has no frozen config: a new experiment file needs its fixture"
    resolved = json.loads(json.dumps(load_config(REPO / path).to_dict()))  # tuples as the fixture's lists
    expected = json.loads(fixture.read_text())
    assert frozen.as_frozen(resolved, expected) == expected


def test_every_lever_file_has_its_frozen_model():
    assert sorted(Q_MAPS["files"]) == sorted(str(p) for p in frozen.lever_files())


@pytest.mark.parametrize("key", sorted(set(Q_MAPS["files"].values())))
def test_every_lever_model_gives_its_frozen_q_maps(key):
    path = next(p for p, k in sorted(Q_MAPS["files"].items()) if k == key)
    config = load_config(REPO / path)
    assert frozen.model_key(config.to_dict()["model"]) == key
    expected = Q_MAPS["q"][key]
    sys.path.insert(0, str(DATA))
    try:
        q = frozen.model_q_maps(config.model)
    finally:
        sys.path.remove(str(DATA))
    scale = float(expected.max() - expected.min())
    assert scale > 0.1  # the maps are not flat: the comparison has something to compare
    torch.testing.assert_close(q, expected, rtol=0.0, atol=1e-4 * scale)

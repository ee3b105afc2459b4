"""Frozen behaviour of every committed experiment file, for ``tests/test_frozen.py``: the fixtures a
refactor of the levers must leave unchanged.

- ``frozen/configs/<file>.json``: the resolved, validated config (``load_config(file).to_dict()``, under
  the flat key names of that time: ``frozen_names``) of
  every experiment file under ``experiments/`` (sweeps aside);
- ``frozen/q_maps.pt``: the Q maps of the model of ``cpu.yaml``, ``cpu_recipe.yaml`` and every lever
  file (``experiments/levers/``), one entry per distinct model, on ``make_reference_q``'s fixed inputs
  with its seeded weights (``fill_weights``): {"files": {file: model key}, "q": {model key: maps}}.

Written once, before the levers were refactored, from the repository itself:

    python tests/data/make_frozen.py

An experiment file added later gets its fixtures from the code it is added with (the others stay):

    python tests/data/make_frozen.py --add

A file whose behaviour changes on purpose (the recipe, ``experiments/cpu_recipe.yaml``, when a lever
is adopted; the levers built on an earlier recipe use its frozen copy) gets its fixtures made again,
and only its own:

    python tests/data/make_frozen.py --refreeze experiments/cpu_recipe.yaml
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import torch

DATA = Path(__file__).resolve().parent
REPO = DATA.parents[1]
FROZEN = DATA / "frozen"


def experiment_files() -> list[Path]:
    """Every experiment file (sweeps aside), relative to the repository."""
    root = REPO / "experiments"
    return sorted(p.relative_to(REPO) for p in [*root.glob("*.yaml"), *(root / "levers").glob("*.yaml")])


def lever_files() -> list[Path]:
    """The experiment files whose models are frozen as Q maps: the CPU configs and the lever files."""
    return [p for p in experiment_files() if p.name.startswith("cpu") or p.parent.name == "levers"]


def config_fixture(path: Path) -> Path:
    return FROZEN / "configs" / (str(path).replace("/", "__").removesuffix(".yaml") + ".json")


def frozen_names(config: dict) -> dict:
    """A resolved config dict under the flat names the fixtures were made with: today's nested keys
    (``model.eq4.template``) moved back to their old names (``model.place_template``; ``RENAMED_KEYS``)."""
    from rearrange.training.config import RENAMED_KEYS

    config = {section: dict(values) if isinstance(values, dict) else values for section, values in config.items()}
    for old, new in RENAMED_KEYS.items():
        section, name = old.split(".")
        _, sub, leaf = new.split(".")
        nested = dict(config.get(section, {}).get(sub, {}))
        if leaf in nested:
            config[section][name] = nested.pop(leaf)
            config[section][sub] = nested
    for values in config.values():
        if isinstance(values, dict):
            for sub in [key for key, value in values.items() if value == {}]:
                del values[sub]
    return config


def model_key(model: dict) -> str:
    """The fixture's name for a model section (today's or the frozen names); keys added since the
    freeze count only off their default."""
    model = _without_added_defaults(frozen_names({"model": model}))["model"]
    return hashlib.sha256(json.dumps(model, sort_keys=True).encode()).hexdigest()[:12]


# config keys added since the fixtures were made (paths of nested keys), each at the value that
# plays as before it existed
ADDED_SINCE_FROZEN = {
    ("env", "appearance"): "random",
    ("model", "place_height_levels"): None,
    ("model", "place_value"): "eq4",
    ("replay", "hindsight_places"): False,
    ("model", "eq4", "sub_rotations"): 1,
    ("model", "eq4", "own_goal"): "best",
    ("model", "eq4", "own_goal_candidates"): 8,
    ("model", "eq4", "own_goal_margin"): 0.05,
    ("model", "eq3", "uncontested"): False,
    ("model", "eq3", "uncontested_margin"): 0.05,
    ("model", "eq3", "free_goal_claims"): False,
    ("model", "eq3", "claimants"): "standing",
    ("model", "eq3", "rivals"): "anyone",
    ("model", "eq3", "blocker_frames"): "each",
}


def _pop_path(config: dict, path: tuple):
    """Take the key at ``path`` out of ``config`` (a copy along the path), dropping a section left empty."""
    *parents, leaf = path
    values = config
    for key in parents:
        values[key] = dict(values[key])
        values = values[key]
    found = values.pop(leaf)
    if parents and not values:
        _pop_path(config, tuple(parents))
    return found


def _get_path(config: dict, path: tuple, default=KeyError):
    for key in path:
        if not isinstance(config, dict) or key not in config:
            return default
        config = config[key]
    return config


def _without_added_defaults(config: dict) -> dict:
    """``config`` without the added keys that are at their default (keys it lacks are skipped)."""
    config = dict(config)
    for path, value in ADDED_SINCE_FROZEN.items():
        if path[0] in config and _get_path(config, path) == value:
            _pop_path(config, path)
    return config


def as_frozen(resolved: dict, fixture: dict) -> dict:
    """``resolved`` with the keys added since ``fixture`` was made taken out; an added key that a
    fixture made before it lacks must be at the value that plays as before it existed."""
    resolved = frozen_names(resolved)
    for path, value in ADDED_SINCE_FROZEN.items():
        if _get_path(fixture, path) is not KeyError:
            continue
        found = _pop_path(resolved, path)
        dotted = ".".join(path)
        assert found == value, f"{dotted}={found!r}, not {value!r}: the frozen behaviour changed"
    return resolved


def freeze_file(path: Path, saved: dict) -> None:
    """Write ``path``'s config fixture with today's code and, for a lever file, name its model in
    ``saved`` (the q_maps.pt dict), computing the model's Q maps if no file has that model yet."""
    from rearrange.training.config import load_config

    config = load_config(REPO / path)
    config_fixture(path).write_text(json.dumps(frozen_names(config.to_dict()), indent=1, sort_keys=True) + "\n")
    if path in lever_files():
        key = model_key(config.to_dict()["model"])
        saved["files"][str(path)] = key
        if key not in saved["q"]:
            saved["q"][key] = model_q_maps(config.model)


def add_new_files() -> list[Path]:
    """Fixtures for experiment files added after the freeze, made with today's code; the others stay."""
    saved = torch.load(FROZEN / "q_maps.pt", weights_only=True)
    added = [path for path in experiment_files() if not config_fixture(path).is_file()]
    for path in added:
        freeze_file(path, saved)
    torch.save(saved, FROZEN / "q_maps.pt")
    return added


def refreeze(path: Path) -> None:
    """Make ``path``'s fixtures again with today's code; every other file's stay as they are."""
    if path not in experiment_files():
        raise SystemExit(f"{path} is not an experiment file (one of {', '.join(map(str, experiment_files()))})")
    saved = torch.load(FROZEN / "q_maps.pt", weights_only=True)
    freeze_file(path, saved)
    # a model no file names any longer goes
    saved["q"] = {k: v for k, v in saved["q"].items() if k in set(saved["files"].values())}
    torch.save(saved, FROZEN / "q_maps.pt")


def model_q_maps(model_config) -> torch.Tensor:
    """The Q maps [1, 3, R, 32, 32] (every other pixel) of ``model_config``'s network on the fixed inputs."""
    from dataclasses import replace

    from make_reference_q import fill_weights, q_maps_of, reference_inputs

    from rearrange.modules.qnet import RearrangeQNetwork

    network = RearrangeQNetwork(replace(model_config, weights=None)).eval()
    fill_weights(network)
    return q_maps_of(network, reference_inputs(batch=1))[..., ::2, ::2].contiguous()


def main() -> None:
    sys.path.insert(0, str(DATA))
    from rearrange.training.config import load_config

    torch.set_num_threads(1)
    (FROZEN / "configs").mkdir(parents=True, exist_ok=True)
    for path in experiment_files():
        resolved = frozen_names(load_config(REPO / path).to_dict())
        config_fixture(path).write_text(json.dumps(resolved, indent=1, sort_keys=True) + "\n")
    files, maps = {}, {}
    for path in lever_files():
        config = load_config(REPO / path)
        key = model_key(config.to_dict()["model"])
        files[str(path)] = key
        if key not in maps:
            maps[key] = model_q_maps(config.model)
    torch.save({"files": files, "q": maps}, FROZEN / "q_maps.pt")


if __name__ == "__main__":
    import argparse

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    choice = parser.add_mutually_exclusive_group()
    choice.add_argument("--add", action="store_true", help="fixtures for new experiment files only")
    choice.add_argument("--refreeze", type=Path, metavar="FILE", help="one experiment file's fixtures again")
    args = parser.parse_args()
    if args.add or args.refreeze:
        sys.path.insert(0, str(DATA))
        torch.set_num_threads(1)
    if args.refreeze:
        refreeze(args.refreeze)
        print(f"refrozen {args.refreeze}")
    elif args.add:
        print("\n".join(str(p) for p in add_new_files()) or "no new experiment files")
    else:
        main()

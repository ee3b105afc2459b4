"""``EnvConfig``: every knob of ``RearrangeEnv`` in one validated, typed value.

Its own module, free of the simulator, torch and TorchRL, so that the command line (its defaults),
the training config (its ``env`` section) and checkpoint loading read it without importing
ManiSkill; ``rearrange.envs.torchrl_env`` re-exports it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .appearance import parse_appearance
from .objects import FAMILIES, SHAPE_SETS
from .rewards import RewardConfig
from .robots import get_robot
from .scenarios import FIXED_OBJECT_COUNTS, MAX_OBJECTS, SCENARIO_KINDS, Scenario, check_object_count, make_scenario
from .scene_files import load_scene, scene_paths
from .workspace import Workspace


@dataclass(frozen=True)
class EnvConfig:
    """Every knob of ``RearrangeEnv``, validated on construction."""

    robot: str = "panda"
    scenario: str = "general"
    num_objects: int = 5
    # general scenes only: episodes with scenario seed s have num_objects + s % (num_objects_max -
    # num_objects + 1) objects, so a training run sees every count from num_objects to num_objects_max
    # (None: always num_objects)
    num_objects_max: int | None = None
    seed: int = 0
    shapes: str = "train"  # 'train' (training families), 'test' (novel families) or 'all'
    num_rotations: int = 16
    heightmap_pixels: int = 224
    workspace_size: float = 0.448
    max_steps: int | None = None  # primitives per episode before truncation; None: 6 per object
    camera_pixels: int = 320
    rewards: RewardConfig = field(default_factory=RewardConfig)
    # scene files (docs/scenes.md; files or directories of them): the episode with scenario seed s
    # plays scenes[s % len(scenes)] instead of a generated scenario (scenario, num_objects, shapes unused)
    scenes: tuple[str, ...] = ()
    # ``put_back_mask`` marks the objects that were put back where they were (module doc)
    tried_put_backs: bool = False
    # the objects' colours (rearrange.envs.appearance): 'random' (their own, a scene file's included),
    # 'one', 'one:R,G,B', 'one:random', 'palette:NAME' or 'lookalike'
    appearance: str = "random"

    def __post_init__(self):
        get_robot(self.robot)
        self._check_scenes()
        if self.scenario not in SCENARIO_KINDS:
            raise ValueError(f"scenario={self.scenario!r}; allowed: {', '.join(SCENARIO_KINDS)}")
        for name in ("num_objects", "num_rotations", "heightmap_pixels", "camera_pixels"):
            value = getattr(self, name)
            if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < 1:
                raise ValueError(f"{name}={value!r} must be a positive integer")
        self._check_object_counts()
        if self.shapes not in SHAPE_SETS and self.shapes not in FAMILIES:
            raise ValueError(
                f"shapes={self.shapes!r}; allowed: {', '.join(SHAPE_SETS)} or one family of {', '.join(FAMILIES)}"
            )
        if self.num_rotations % 2:
            raise ValueError(f"num_rotations={self.num_rotations} must be even (GRASP is symmetric)")
        if self.max_steps is not None and (not isinstance(self.max_steps, int) or self.max_steps < 1):
            raise ValueError(f"max_steps={self.max_steps!r} must be a positive integer or None")
        if not isinstance(self.seed, (int, np.integer)):
            raise ValueError(f"seed={self.seed!r} must be an integer")
        if not isinstance(self.tried_put_backs, bool):
            raise ValueError(f"tried_put_backs={self.tried_put_backs!r} must be True or False")
        parse_appearance(self.appearance)

    def _check_scenes(self) -> None:
        """``scenes`` is a list of files or directories, every file checked before anything is built."""
        if isinstance(self.scenes, (str, Path)) or not isinstance(self.scenes, (list, tuple)):
            raise ValueError(f"scenes={self.scenes!r} must be a list of scene files or directories")
        if self.scenes:
            if self.num_objects_max is not None:
                raise ValueError(f"num_objects_max={self.num_objects_max!r} is for generated scenes, not scenes=")
            files = tuple(str(p) for p in scene_paths(self.scenes))
            object.__setattr__(self, "scenes", files)
            for seed in range(len(files)):
                self.episode_scenario(seed)

    def _check_object_counts(self) -> None:
        """The scenario's object count, and ``num_objects_max`` for general scenes."""
        check_object_count(self.scenario, self.num_objects)
        if self.num_objects > MAX_OBJECTS:
            raise ValueError(f"num_objects={self.num_objects} must be at most {MAX_OBJECTS}")
        if self.num_objects_max is None:
            return
        if self.scenario != "general":
            raise ValueError(
                f"num_objects_max={self.num_objects_max!r} is for general scenes only, not scenario={self.scenario!r}"
            )
        if (
            isinstance(self.num_objects_max, bool)
            or not isinstance(self.num_objects_max, (int, np.integer))
            or not self.num_objects <= self.num_objects_max <= MAX_OBJECTS
        ):
            raise ValueError(
                f"num_objects_max={self.num_objects_max!r} must be an integer in "
                f"[num_objects={self.num_objects}, {MAX_OBJECTS}] or None"
            )

    @staticmethod
    def default_object_count(scenario: str) -> int:
        """The object count a scenario plays when none is given: swap's and clutter's fixed count,
        else ``EnvConfig.num_objects``."""
        return FIXED_OBJECT_COUNTS.get(scenario, EnvConfig.num_objects)

    @property
    def workspace(self) -> Workspace:
        return Workspace(size=self.workspace_size, pixels=self.heightmap_pixels)

    def episode_scenario(self, scenario_seed: int) -> Scenario:
        """The scenario that the episode with seed ``scenario_seed`` plays: a scene file's, or generated."""
        if self.scenes:
            scenario = load_scene(self.scenes[int(scenario_seed) % len(self.scenes)], scenario_seed, self.workspace)
        else:
            scenario = make_scenario(
                self.scenario, self.objects_in_episode(scenario_seed), scenario_seed, self.shapes, self.workspace
            )
        return parse_appearance(self.appearance).recolour(scenario, scenario_seed)

    def objects_in_episode(self, scenario_seed: int) -> int:
        """How many objects the scenario with seed ``scenario_seed`` has."""
        if self.scenes:
            return self.episode_scenario(scenario_seed).num_objects
        if self.num_objects_max is None:
            return self.num_objects
        return self.num_objects + int(scenario_seed) % (self.num_objects_max - self.num_objects + 1)

    def episode_step_limit(self, scenario_seed: int) -> int:
        """Primitives before truncation in that episode: the scene file's ``max_steps``, else
        ``max_steps``, else 6 per object."""
        if self.scenes and self.episode_scenario(scenario_seed).max_steps is not None:
            return self.episode_scenario(scenario_seed).max_steps
        return self.max_steps if self.max_steps is not None else 6 * self.objects_in_episode(scenario_seed)

    def episode_completion_threshold(self, scenario_seed: int) -> float:
        """The completion threshold (m) of that episode: the scene file's, else ``rewards``'."""
        if self.scenes and self.episode_scenario(scenario_seed).completion_threshold is not None:
            return self.episode_scenario(scenario_seed).completion_threshold
        return self.rewards.completion_threshold

    @property
    def step_limit(self) -> int:
        """The largest step limit of any episode."""
        if self.scenes:
            return max(self.episode_step_limit(seed) for seed in range(len(self.scenes)))
        most = self.num_objects if self.num_objects_max is None else self.num_objects_max
        return self.max_steps if self.max_steps is not None else 6 * most

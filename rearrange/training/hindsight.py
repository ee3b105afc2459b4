"""Hindsight goals: an earlier scene of the same episode (GRASP), or the scene a PLACE produced (PLACE),
is a valid goal image.

A goal image is an overhead view of every object at rest, nothing in the gripper. Every earlier
scene of an episode in which nothing was held is such a view, and the simulator knows where each
object lay in it. Relabelled with that scene as its goal, a GRASP of an object that has not moved
since then lifted an object already at its (relabelled) goal: the reward is
``rewards.grasp_placed`` instead of ``rewards.grasp_success``. Such scenes differ from the current
one only in the objects moved since, as late in a real episode, when most objects are placed and
the GRASP head must leave them alone: the failure cause ``regrasp_placed`` (docs/ablations.md).

``replay.hindsight_grasps: K`` (0: off, the paper) stores, beside each GRASP transition, K copies
relabelled with K distinct earlier scenes of its episode (as many as there are, spread over the
episode by the iteration number, so the choice is deterministic and a resumed run makes the same
ones). The copies join the replay buffer only: the number of gradient steps per iteration is
unchanged. The scenes are the pre-states of the episode's earlier PUSHes and GRASPs (exactly its
nothing-held observations before the current one), kept compressed as the replay stores them.

PLACE (``replay.hindsight_places``): the scene right after a PLACE is a goal image too (everything
at rest, nothing held), and for that goal the executed PLACE was the best PLACE there is: it put
the held object exactly at its goal. Each PLACE is stored a second time with that scene as its goal
and the reward that goal gives (Eq. 1, every object at its goal after it: the held object's
distance from where its GRASP lifted it, over N), so that a PLACE value that learns
(``Eq4Config.value="learned"``) sees where PLACEs belong, not only how far Eq. 4 missed.
"""

from __future__ import annotations

from collections.abc import Mapping

import torch
from tensordict import TensorDict, TensorDictBase

from rearrange.envs.actions import Primitive
from rearrange.envs.rewards import RewardConfig, StepFacts, goal_distances, place_reward, step_reward
from rearrange.training.replay import compress_observation

SCENE_KEYS = ("color_heightmap", "depth_heightmap", "object_positions", "object_mask")
GOAL_KEYS = {"color_heightmap": "goal_color_heightmap", "depth_heightmap": "goal_depth_heightmap"}


def hindsight_grasp_reward(
    transition: TensorDictBase, scene_positions: torch.Tensor, rewards: RewardConfig, threshold: float
) -> float:
    """The reward of a GRASP ``transition`` had its goal been the scene whose object positions are
    ``scene_positions`` [N, 3]: a failed GRASP keeps its reward; a successful one earns
    ``rewards.grasp_placed`` if the lifted object lay within ``threshold`` (m) of its position in that
    scene, else ``rewards.grasp_success`` (as ``RearrangeEnv.step`` rewards a GRASP)."""
    nxt = transition["next"]
    held = int(nxt["held_object"].reshape(-1)[0])
    if not bool(nxt["grasp_success"]) or held < 0:
        return float(nxt["reward"])
    before = transition["object_positions"][held].double().numpy()
    there = scene_positions[held].double().numpy()
    placed = float(goal_distances(before[None], there[None])[0]) < threshold
    return step_reward(Primitive.GRASP, StepFacts(grasped=True, grasped_placed=placed), rewards)


def relabel_grasp(
    stored: TensorDictBase, transition: TensorDictBase, scene: TensorDictBase, rewards: RewardConfig, threshold: float
) -> TensorDict:
    """A copy of ``stored`` (``rearrange.training.replay.compress(transition)``) with ``scene`` (``SCENE_KEYS``, its heightmaps
    compressed) as the goal, of the observation and of ``next`` where that is stored, and the reward
    that goal gives (``hindsight_grasp_reward``)."""
    if not bool(scene["object_mask"].eq(transition["object_mask"]).all()):
        raise ValueError("a hindsight scene must come from the same episode as the GRASP it relabels")
    return with_goal(stored, scene, hindsight_grasp_reward(transition, scene["object_positions"], rewards, threshold))


def with_goal(stored: TensorDictBase, scene: Mapping, reward: float) -> TensorDict:
    """A copy of the stored transition ``stored`` whose goal heightmaps (of the observation, and of
    ``next`` where that is stored) are ``scene``'s compressed ones, and whose reward is ``reward``."""
    out = stored.clone()
    for key, goal_key in GOAL_KEYS.items():
        out[goal_key] = scene[key].clone()
        if goal_key in out["next"].keys():
            out["next", goal_key] = scene[key].clone()
    out["next", "reward"] = torch.full_like(out["next", "reward"], reward)
    return out


class GraspHindsight:
    """The earlier nothing-held scenes of the current episode, and the relabelled copies of its GRASPs."""

    def __init__(self, copies: int, rewards: RewardConfig):
        if isinstance(copies, bool) or not isinstance(copies, int) or copies < 0:
            raise ValueError(f"hindsight copies={copies!r} must be an integer >= 0")
        self.copies, self.rewards = copies, rewards
        self.scenes: list[TensorDict] = []

    def relabelled(
        self, transition: TensorDictBase, primitive: int, stored: TensorDictBase, threshold: float, iteration: int
    ) -> list[TensorDict]:
        """The relabelled copies of ``transition`` (none unless it is a GRASP with earlier scenes),
        then remember its pre-state as a scene for the episode's later GRASPs; forget them all when
        the transition ends the episode."""
        if not self.copies:  # off: nothing is kept
            return []
        out = []
        if primitive == Primitive.GRASP and self.scenes:
            n = len(self.scenes)
            k = min(self.copies, n)  # k distinct scenes, n / k >= 1 apart
            chosen = sorted((iteration + (i * n) // k) % n for i in range(k))
            out = [relabel_grasp(stored, transition, self.scenes[i], self.rewards, threshold) for i in chosen]
        if primitive in (Primitive.PUSH, Primitive.GRASP):
            scene = {k: stored[k].clone() for k in GOAL_KEYS}  # the heightmaps as the replay stores them
            scene.update({k: transition[k].clone() for k in SCENE_KEYS if k not in GOAL_KEYS})
            self.scenes.append(TensorDict(scene, batch_size=[]))
        if bool(transition["next", "done"]):
            self.scenes = []
        return out

    def state(self) -> list[dict]:
        return [scene.to_dict() for scene in self.scenes]

    def load(self, state: list[dict]) -> None:
        self.scenes = [TensorDict(scene, batch_size=[]) for scene in state]


def hindsight_place_reward(transition: TensorDictBase, lifted_from: torch.Tensor, rewards: RewardConfig) -> float:
    """The reward of a PLACE ``transition`` had its goal been the scene it produced: Eq. 1 with every
    object at its goal after it, from the positions ``lifted_from`` [N, 3] before the GRASP that
    picked the object (as ``RearrangeEnv.step`` measures a PLACE)."""
    mask = transition["object_mask"].bool()
    after = transition["next", "object_positions"][mask].double().numpy()
    before = lifted_from[mask].double().numpy()
    progress = place_reward(goal_distances(before, after), goal_distances(after, after))
    return step_reward(Primitive.PLACE, StepFacts(place_progress=progress), rewards)


def relabel_place(
    stored: TensorDictBase, transition: TensorDictBase, lifted_from: torch.Tensor, rewards: RewardConfig
) -> TensorDict:
    """A copy of ``stored`` (a PLACE's stored transition) with the scene after the PLACE as its goal
    (of the observation and of ``next`` where that is stored), and the reward that goal gives."""
    after = compress_observation(transition["next"])
    return with_goal(stored, after, hindsight_place_reward(transition, lifted_from, rewards))


class PlaceHindsight:
    """Where the held object lay before its GRASP, and the relabelled copy of the PLACE that follows."""

    def __init__(self, enabled: bool, rewards: RewardConfig):
        if not isinstance(enabled, bool):
            raise ValueError(f"hindsight places={enabled!r} must be True or False")
        self.enabled, self.rewards = enabled, rewards
        self.lifted_from: torch.Tensor | None = None

    def relabelled(self, transition: TensorDictBase, primitive: int, stored: TensorDictBase) -> list[TensorDict]:
        """The relabelled copy of ``transition`` if it is a PLACE of an object whose GRASP this episode
        saw (else none); remember the positions before a successful GRASP; forget at the episode's end."""
        if not self.enabled:
            return []
        out = []
        if primitive == Primitive.GRASP and int(transition["next", "held_object"].reshape(-1)[0]) >= 0:
            self.lifted_from = transition["object_positions"].clone()
        elif primitive == Primitive.PLACE and self.lifted_from is not None:
            out = [relabel_place(stored, transition, self.lifted_from, self.rewards)]
            self.lifted_from = None
        if bool(transition["next", "done"]):
            self.lifted_from = None
        return out

    def state(self) -> torch.Tensor | None:
        return self.lifted_from

    def load(self, state: torch.Tensor | None) -> None:
        self.lifted_from = state

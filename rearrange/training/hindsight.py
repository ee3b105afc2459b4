"""Hindsight goals for GRASP: an earlier scene of the same episode is a valid goal image.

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
"""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase

from rearrange.envs.actions import Primitive
from rearrange.envs.rewards import RewardConfig, StepFacts, goal_distances, step_reward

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
    out = stored.clone()
    for key, goal_key in GOAL_KEYS.items():
        out[goal_key] = scene[key].clone()
        if goal_key in out["next"].keys():
            out["next", goal_key] = scene[key].clone()
    reward = hindsight_grasp_reward(transition, scene["object_positions"], rewards, threshold)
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

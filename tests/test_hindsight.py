"""Hindsight goals for GRASP (``replay.hindsight_grasps``) on real transitions of the simulator."""

import torch

from rearrange.envs import RearrangeEnv
from rearrange.envs.actions import Primitive, decode_action
from rearrange.envs.rewards import RewardConfig
from rearrange.policies import OraclePolicy
from rearrange.training.hindsight import GraspHindsight
from rearrange.training.replay import compress


def test_grasps_relabelled_with_earlier_scenes_get_the_reward_of_that_goal():
    """The oracle grasps object a, places it at its goal, grasps b; then a again. Relabelled with
    the first scene as the goal, the GRASP of b (which has not moved since) lifted a placed object
    (grasp_placed, where the env paid grasp_success), and the second GRASP of a (moved since) did not;
    relabelled with the scene after a's PLACE, that GRASP of a lifted a placed object."""
    rewards = RewardConfig(grasp_placed=0.25)
    env = RearrangeEnv(num_objects=3, seed=11, rewards=rewards)
    hindsight = GraspHindsight(2, rewards)
    threshold = env.completion_threshold
    try:
        policy = OraclePolicy(env)
        policy_dims = (env.config.num_rotations, env.config.heightmap_pixels, env.config.heightmap_pixels)
        seen = []

        def step(td, action=None):
            td = policy(td) if action is None else td.set("action", torch.tensor(action))
            transition = env.step(td)
            primitive = decode_action(int(transition["action"]), *policy_dims).primitive
            stored = compress(transition, with_next_observation=False)
            copies = hindsight.relabelled(transition, primitive, stored, threshold, iteration=len(seen))
            seen.append(transition)
            return transition, stored, copies

        first = env.reset()
        grasp_a, _, copies = step(first)
        a = env.held_object
        assert grasp_a["next", "grasp_success"].item() and copies == []  # no earlier scene yet
        place_a, _, copies = step(grasp_a["next"])
        assert copies == [] and env.goal_distances()[a] < threshold
        grasp_b, stored_b, copies = step(place_a["next"])
        b = env.held_object
        assert b != a and grasp_b["next", "reward"].item() == 1.0
        assert len(copies) == 1  # one earlier scene: the first
        (copy,) = copies
        assert copy["next", "reward"].item() == 0.25  # b lies where it lay in the first scene
        assert torch.equal(copy["goal_depth_heightmap"], first["depth_heightmap"].to(torch.float16))
        assert torch.equal(copy["goal_color_heightmap"], compress(grasp_a, False)["color_heightmap"])
        for key in ("action", "depth_heightmap", "color_heightmap", "primitive_mask"):
            assert torch.equal(copy[key], stored_b[key]), key
        assert not torch.equal(copy["goal_depth_heightmap"], stored_b["goal_depth_heightmap"])
        place_b, _, _ = step(grasp_b["next"])
        again = policy.grasp_action(a, place_b["next", "depth_heightmap"][0].numpy())
        two_scenes = hindsight.state()  # before the GRASP below adds its own
        grasp_again, stored_again, copies = step(place_b["next"], again)
        assert env.held_object == a and grasp_again["next", "reward"].item() == 0.25  # a was placed
        assert len(copies) == 2  # the first scene and the one before b's GRASP, a at its goal in it
        assert [c["next", "reward"].item() for c in copies] == [1.0, 0.25]
        assert len(hindsight.scenes) == 3
        more = GraspHindsight(3, rewards)  # more copies asked for than there are scenes: every scene once
        more.load(two_scenes)
        copies = more.relabelled(grasp_again, Primitive.GRASP, stored_again, threshold, iteration=1)
        assert [c["next", "reward"].item() for c in copies] == [1.0, 0.25]
        restored = GraspHindsight(2, rewards)
        restored.load(hindsight.state())
        assert all((x == y).all() for x, y in zip(restored.scenes, hindsight.scenes))
        last = grasp_again.clone()
        last["next", "done"] = torch.ones_like(last["next", "done"])
        hindsight.relabelled(last, Primitive.PLACE, copy, threshold, 0)
        assert hindsight.scenes == []  # the episode ended: its scenes are no goals for the next one
        assert GraspHindsight(0, rewards).relabelled(grasp_again, Primitive.GRASP, copy, threshold, 0) == []
    finally:
        env.close()


def test_a_place_relabelled_with_the_scene_it_produced_gets_the_reward_of_that_goal():
    """The oracle grasps an object and places it: relabelled with the scene after the PLACE as its
    goal, the PLACE put the object exactly at its goal, so its Eq. 1 reward is the object's whole
    displacement since its GRASP over N (at least the env's, which measures against the true goal)."""
    from rearrange.training.hindsight import PlaceHindsight

    rewards = RewardConfig()
    env = RearrangeEnv(num_objects=3, seed=11, rewards=rewards)
    hindsight = PlaceHindsight(True, rewards)
    try:
        policy = OraclePolicy(env)
        first = env.reset()
        grasp = env.step(policy(first))
        assert hindsight.relabelled(grasp, Primitive.GRASP, compress(grasp, False)) == []
        held = env.held_object
        place = env.step(policy(grasp["next"]))
        stored = compress(place, with_next_observation=False)
        (copy,) = hindsight.relabelled(place, Primitive.PLACE, stored)
        moved = (place["next", "object_positions"][held] - first["object_positions"][held]).norm().item()
        assert abs(copy["next", "reward"].item() - moved / 3) < 1e-6
        assert copy["next", "reward"].item() >= place["next", "reward"].item() > 0
        assert torch.equal(copy["goal_depth_heightmap"], place["next", "depth_heightmap"].to(torch.float16))
        for key in ("action", "depth_heightmap", "color_heightmap", "grasp_depth_heightmap"):
            assert torch.equal(copy[key], stored[key]), key
        assert hindsight.state() is None  # one copy per PLACE: the GRASP it followed is used up
        assert hindsight.relabelled(place, Primitive.PLACE, stored) == []
        assert PlaceHindsight(False, rewards).relabelled(grasp, Primitive.GRASP, stored) == []
    finally:
        env.close()

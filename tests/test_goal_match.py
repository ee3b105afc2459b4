"""``GoalMatch`` (``policy.skips.goal_match_threshold``) on the simulator's heightmaps: after the oracle
places an object at its goal, the mask covers that object and none of the misplaced ones."""

from rearrange.envs import RearrangeEnv
from rearrange.envs.workspace import world_to_pixel
from rearrange.modules import GoalMatch
from rearrange.policies import OraclePolicy


def test_goal_match_marks_the_placed_object_and_not_the_misplaced_ones():
    env = RearrangeEnv(num_objects=4, seed=11, heightmap_pixels=128, num_rotations=8, shapes="test")
    match = GoalMatch(0.9, stride=8, window=3)

    def mask_at_objects(td):
        keys = ("color_heightmap", "depth_heightmap", "goal_color_heightmap", "goal_depth_heightmap")
        mask = match(*(td[k][None] for k in keys))[0, 0]
        pixels = [world_to_pixel(x, y, env.workspace) for x, y, _ in env.task.object_positions()]
        return [bool(mask[row, col]) for row, col in pixels]

    try:
        policy = OraclePolicy(env)
        td = env.reset()
        assert not any(mask_at_objects(td))  # nothing is at its goal yet
        for _ in range(2):  # GRASP, then PLACE at the goal
            td = env.step(policy(td))["next"]
        distances = env.goal_distances()
        placed = distances < env.completion_threshold
        assert placed.sum() == 1
        assert mask_at_objects(td) == placed.tolist()
    finally:
        env.close()

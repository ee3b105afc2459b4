"""The reward table (rearrange.envs.rewards.step_reward): each primitive's reward from the step's facts."""

import pytest

from rearrange.envs.actions import Primitive
from rearrange.envs.rewards import RewardConfig, StepFacts, step_reward

REWARDS = RewardConfig(push_success=0.7, push_idle=0.2, push_harmful=-0.3, grasp_success=0.9, grasp_placed=-0.5)


@pytest.mark.parametrize(
    "facts, expected",
    [
        (StepFacts(), 0.0),  # nothing changed in the heightmap: no pay
        (StepFacts(depth_changed=False, singulated=True), 0.0),
        (StepFacts(depth_changed=True, harmful=True, singulated=True), -0.3),  # harm wins over singulation
        (StepFacts(depth_changed=True, singulated=True), 0.7),
        (StepFacts(depth_changed=True), 0.2),
    ],
)
def test_push_rewards(facts, expected):
    assert step_reward(Primitive.PUSH, facts, REWARDS) == expected


def test_grasp_and_place_rewards():
    assert step_reward(Primitive.GRASP, StepFacts(), REWARDS) == 0.0
    assert step_reward(Primitive.GRASP, StepFacts(grasped=True), REWARDS) == 0.9
    assert step_reward(Primitive.GRASP, StepFacts(grasped=True, grasped_placed=True), REWARDS) == -0.5
    assert step_reward(Primitive.PLACE, StepFacts(place_progress=0.031), REWARDS) == 0.031

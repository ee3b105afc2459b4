"""The one GRASP / GRASP-after-PUSH / PUSH counter that training and evaluation share."""

from rearrange.envs.actions import Primitive
from rearrange.envs.tally import PrimitiveTally

PUSH, GRASP, PLACE = Primitive.PUSH, Primitive.GRASP, Primitive.PLACE
# (primitive, grasp_success, push_success) of one episode
EPISODE = [
    (PUSH, False, True),
    (GRASP, True, False),  # after a PUSH
    (PLACE, False, False),
    (GRASP, False, False),  # after a PLACE
    (PUSH, False, False),
    (GRASP, False, False),  # after a PUSH
]


def play(tally: PrimitiveTally) -> PrimitiveTally:
    previous = None
    for primitive, grasp_ok, push_ok in EPISODE:
        tally.add(primitive, grasp_ok, push_ok, previous)
        previous = primitive
    return tally


def test_episode_totals_and_planning_steps():
    tally = play(PrimitiveTally())
    assert tally.counts() == dict(
        steps=5, pushes=2, grasps=3, grasp_successes=1, grasps_after_push=2, grasp_successes_after_push=1
    )
    assert tally.rates() == dict(grasp_success_rate=1 / 3, grasp_after_push_success_rate=0.5, push_success_rate=0.5)


def test_window_keeps_the_latest_outcomes_and_survives_a_checkpoint():
    tally = play(PrimitiveTally(window=2))
    assert list(tally.grasps) == [False, False]
    assert list(tally.pushes) == [True, False]
    restored = PrimitiveTally(window=2)
    restored.load(tally.state())
    assert restored.rates() == dict(grasp_success_rate=0.0, grasp_after_push_success_rate=0.5, push_success_rate=0.5)


def test_no_outcomes_give_no_rates():
    assert PrimitiveTally().rates() == dict(
        grasp_success_rate=None, grasp_after_push_success_rate=None, push_success_rate=None
    )

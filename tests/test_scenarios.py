"""Scenario generation: seeded, inside the workspace, no interpenetration, swap swaps, clutter clutters."""

import numpy as np
import pytest

from rearrange.envs.objects import FAMILIES, TEST_FAMILIES, TRAIN_FAMILIES, sample_object
from rearrange.envs.scenarios import CLUTTER_THRESHOLD, EDGE_MARGIN, GAP, clutter_coefficient, make_scenario
from rearrange.envs.workspace import Workspace
from rearrange.policies.oracle import PAD_BAND, grasp_candidates

WS = Workspace()


def _assert_separated(poses, radii, gap):
    xy = poses[:, :2]
    for i in range(len(xy)):
        for j in range(i + 1, len(xy)):
            assert np.linalg.norm(xy[i] - xy[j]) >= radii[i] + radii[j] + gap - 1e-9


def _assert_inside(poses, radii):
    for (x, y, *_), r in zip(poses, radii):
        assert WS.contains(x, y, margin=r + EDGE_MARGIN - 1e-9)


def test_family_split_is_fixed_and_disjoint():
    assert len(FAMILIES) >= 8
    assert not set(TRAIN_FAMILIES) & set(TEST_FAMILIES)
    rng = np.random.default_rng(0)
    for family in FAMILIES:
        for _ in range(20):
            spec = sample_object(family, rng)
            assert 0.015 <= spec.height <= 0.065
            # standing upright, it has a grasp that an 8 cm stroke holds with room to spare: the jaws
            # close on points 2 to 6.5 cm apart, at the heights the pads touch
            points = spec.surface_points()
            grasps = grasp_candidates(points, 16, 0.065, lambda xy, h=spec.height: max(h - 0.02, 0.012))
            assert grasps, family
            x, y, k = grasps[0]
            axis = np.array([np.cos(k * np.pi / 8), np.sin(k * np.pi / 8)])
            z = max(spec.height - 0.02, 0.012)
            near = np.abs((points[:, :2] - (x, y)) @ np.array([-axis[1], axis[0]])) <= 0.008
            touched = near & (points[:, 2] >= z + PAD_BAND[0]) & (points[:, 2] <= z + PAD_BAND[1])
            extent = np.ptp(points[touched, :2] @ axis)
            assert 0.015 <= extent <= 0.065, (family, extent)
    with pytest.raises(ValueError, match="unknown shape family 'blob'"):
        sample_object("blob", rng)


@pytest.mark.parametrize("kind,n", [("general", 1), ("general", 5), ("general", 10), ("swap", 3), ("clutter", 5)])
def test_scenarios_are_seeded_inside_and_separated(kind, n):
    for seed in range(15):
        sc = make_scenario(kind, n, seed)
        again = make_scenario(kind, n, seed)
        np.testing.assert_array_equal(sc.goal_poses, again.goal_poses)
        np.testing.assert_array_equal(sc.initial_poses, again.initial_poses)
        assert [o.family for o in sc.objects] == [o.family for o in again.objects]
        radii = np.array([o.footprint_radius for o in sc.objects])
        _assert_inside(sc.goal_poses, radii)
        _assert_inside(sc.initial_poses, radii)
        _assert_separated(sc.goal_poses, radii, GAP)
        _assert_separated(sc.initial_poses, radii, 0.0 if kind == "clutter" else GAP)
        assert all(o.family in TRAIN_FAMILIES for o in sc.objects)
    assert not np.array_equal(make_scenario(kind, n, 0).goal_poses, make_scenario(kind, n, 1).goal_poses)


def test_swap_really_swaps():
    for seed in range(20):
        sc = make_scenario("swap", 3, seed)
        np.testing.assert_array_equal(sc.initial_poses[0, :2], sc.goal_poses[1, :2])
        np.testing.assert_array_equal(sc.initial_poses[1, :2], sc.goal_poses[0, :2])


def test_clutter_really_clutters():
    for seed in range(20):
        sc = make_scenario("clutter", 5, seed)
        assert clutter_coefficient(sc.initial_poses[:, :2]) >= CLUTTER_THRESHOLD
        # a pile: every object has a neighbour within a few millimetres of touching
        radii = np.array([o.footprint_radius for o in sc.objects])
        xy = sc.initial_poses[:, :2]
        for i in range(5):
            gaps = [np.linalg.norm(xy[i] - xy[j]) - radii[i] - radii[j] for j in range(5) if j != i]
            assert min(gaps) < 0.01


def test_test_shapes_are_the_novel_families():
    sc = make_scenario("general", 6, 3, shapes="test")
    assert all(o.family in TEST_FAMILIES for o in sc.objects)


@pytest.mark.parametrize(
    "kwargs,match",
    [
        (dict(kind="stack"), "scenario='stack'"),
        (dict(kind="swap", num_objects=4), "exactly 3"),
        (dict(num_objects=0), "num_objects=0"),
        (dict(num_objects=11), "num_objects=11"),
        (dict(shapes="weird"), "shapes='weird'"),
    ],
)
def test_bad_scenario_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        make_scenario(**kwargs)

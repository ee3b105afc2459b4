"""Pure-geometry pieces: action index, workspace maps, heightmaps, clutter coefficient, rewards."""

import numpy as np
import pytest
import torch

from rearrange.envs.actions import decode_action, encode_action, num_actions
from rearrange.envs.heightmaps import points_to_heightmaps, rgbd_to_heightmaps
from rearrange.envs.rewards import RewardConfig, depth_changed, is_completed, place_reward
from rearrange.envs.scenarios import clutter_coefficient
from rearrange.envs.workspace import Workspace, pixel_to_world, world_to_pixel


def test_action_round_trip_and_layout():
    r, h, w = 16, 224, 224
    assert encode_action(0, 0, 0, 1, r, h, w) == 1
    assert encode_action(0, 0, 1, 0, r, h, w) == w
    assert encode_action(0, 1, 0, 0, r, h, w) == h * w
    assert encode_action(1, 0, 0, 0, r, h, w) == r * h * w
    rng = np.random.default_rng(0)
    for _ in range(100):
        a = (int(rng.integers(3)), int(rng.integers(r)), int(rng.integers(h)), int(rng.integers(w)))
        assert tuple(decode_action(encode_action(*a, r, h, w), r, h, w)) == a
    idx = torch.tensor([0, 5, num_actions(r, h, w) - 1])
    p, k, i, j = decode_action(idx, r, h, w)
    assert torch.equal(encode_action(p, k, i, j, r, h, w), idx)


@pytest.mark.parametrize("bad", [-1, 3 * 16 * 224 * 224, 2.0, True, torch.tensor(1.5)])
def test_decode_rejects_bad_index(bad):
    with pytest.raises(ValueError, match="action"):
        decode_action(bad)


def test_encode_rejects_out_of_range_part():
    with pytest.raises(ValueError, match="rotation=16"):
        encode_action(0, 16, 0, 0)


def test_pixel_world_round_trip():
    ws = Workspace(center=(0.1, -0.2), size=0.448, pixels=224)
    rows, cols = np.meshgrid(np.arange(224), np.arange(224), indexing="ij")
    x, y = pixel_to_world(rows, cols, ws)
    r2, c2 = world_to_pixel(x, y, ws)
    assert np.array_equal(r2, rows) and np.array_equal(c2, cols)
    # column <-> x, row <-> y, cell centres
    x0, y0 = pixel_to_world(0, 0, ws)
    assert np.isclose(x0, 0.1 - 0.224 + 0.001) and np.isclose(y0, -0.2 - 0.224 + 0.001)
    x1, _ = pixel_to_world(0, 1, ws)
    assert np.isclose(x1 - x0, 0.002)


def test_points_to_heightmaps_keeps_highest_point_per_cell():
    ws = Workspace(size=0.02, pixels=2)  # 1 cm cells, x,y in [-0.01, 0.01]
    points = np.array(
        [
            [-0.005, -0.005, 0.01],
            [-0.005, -0.005, 0.03],
            [-0.005, -0.005, 0.02],  # row 0, col 0
            [0.005, -0.005, 0.04],  # row 0, col 1
            [-0.005, 0.005, -0.01],  # row 1, col 0: below the table clips to 0
            [0.5, 0.5, 1.0],  # outside the workspace: dropped
        ]
    )
    colors = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 0], [0, 1, 1], [1, 1, 1]], float)
    color, height = points_to_heightmaps(points, colors, ws)
    assert height.shape == (1, 2, 2) and color.shape == (3, 2, 2)
    np.testing.assert_allclose(height[0], [[0.03, 0.04], [0.0, 0.0]])
    np.testing.assert_allclose(color[:, 0, 0], [0, 1, 0])  # colour of the highest point
    np.testing.assert_allclose(color[:, 0, 1], [1, 1, 0])
    np.testing.assert_allclose(color[:, 1, 1], [0, 0, 0])  # empty cell


def test_rgbd_back_projection_of_a_synthetic_scene():
    """A pinhole camera 1 m above the table sees the table and a 4 cm tall box: the heightmap must
    put the box's top at 4 cm exactly over the box's footprint."""
    ws = Workspace(size=0.2, pixels=100)
    n, f = 400, 400 / (2 * np.tan(np.deg2rad(20)))
    intrinsic = np.array([[f, 0, n / 2], [0, f, n / 2], [0, 0, 1]])
    # camera at (0, 0, 1) looking down: OpenCV x = world x, y = world -y, z = world -z
    cam2world = np.eye(4)
    cam2world[:3, :3] = np.diag([1.0, -1.0, -1.0])
    cam2world[2, 3] = 1.0
    u, v = np.meshgrid(np.arange(n) + 0.5, np.arange(n) + 0.5)
    ray = np.stack([(u - n / 2) / f, (v - n / 2) / f], -1)  # x/z, y/z in the camera frame
    depth = np.ones((n, n))  # table at z = 0 is 1 m away
    world_x, world_y = ray[..., 0] * 0.96, -ray[..., 1] * 0.96  # where rays meet the box top plane
    on_box = (np.abs(world_x - 0.03) < 0.02) & (np.abs(world_y + 0.02) < 0.02)
    depth[on_box] = 0.96
    rgb = np.zeros((n, n, 3), np.uint8)
    rgb[on_box] = (255, 0, 0)
    color, height = rgbd_to_heightmaps(rgb, depth, intrinsic, cam2world, ws)
    rows, cols = np.meshgrid(np.arange(100), np.arange(100), indexing="ij")
    x, y = pixel_to_world(rows, cols, ws)
    inside = (np.abs(x - 0.03) < 0.018) & (np.abs(y + 0.02) < 0.018)
    far = (np.abs(x - 0.03) > 0.03) | (np.abs(y + 0.02) > 0.03)
    np.testing.assert_allclose(height[0][inside], 0.04, atol=1e-6)
    np.testing.assert_allclose(height[0][far], 0.0, atol=1e-6)
    assert np.all(color[0][inside] == 1.0) and np.all(color[0][far] == 0.0)


def test_clutter_coefficient_by_hand():
    # three objects on a line y = 0.1: every kNN prediction is exact -> MSE 0 -> capped at 12
    assert clutter_coefficient([[0, 0.1], [0.1, 0.1], [0.2, 0.1]]) == pytest.approx(12.0)
    # x = 0, 1, 2; y = 0, 0.1, 0.3; k = 1 (leave-one-out nearest in x):
    # yhat_0 = y_1 = 0.1, yhat_1 = y_0 = 0 (tie with x=2 broken by index), yhat_2 = y_1 = 0.1
    # errors -0.1, 0.1, 0.2 -> MSE = 0.06 / 3 = 0.02 -> c = -log10(0.02)
    xy = [[0, 0.0], [1, 0.1], [2, 0.3]]
    assert clutter_coefficient(xy, k=1) == pytest.approx(-np.log10(0.02))
    # k = 2: yhat_0 = 0.2, yhat_1 = 0.15, yhat_2 = 0.05 -> errors -0.2, -0.05, 0.25
    assert clutter_coefficient(xy, k=2) == pytest.approx(-np.log10((0.04 + 0.0025 + 0.0625) / 3))
    with pytest.raises(ValueError, match="shape"):
        clutter_coefficient([[0, 0]])


def test_place_reward_eq1_sign_and_scale():
    before = np.array([0.2, 0.1, 0.0])
    after = np.array([0.05, 0.1, 0.0])
    assert place_reward(before, after) == pytest.approx(0.15 / 3)  # closer: positive
    assert place_reward(after, before) == pytest.approx(-0.15 / 3)  # farther: negative
    assert place_reward(before, before) == 0.0


def test_push_success_rule_and_completion():
    cfg = RewardConfig()
    before = np.zeros((1, 224, 224), np.float32)
    after = before.copy()
    after[0, :20, :20] = 0.04  # 400 pixels changed by 4 cm
    assert depth_changed(before, after, cfg)
    small = before.copy()
    small[0, :10, :10] = 0.04  # 100 pixels: too few
    assert not depth_changed(before, small, cfg)
    tiny = before.copy()
    tiny[0, :20, :20] = 0.005  # 5 mm: below the 1 cm change threshold
    assert not depth_changed(before, tiny, cfg)
    # the rule asks for an area (300 pixels of 2 mm = 12 cm^2): at 3.5 mm pixels 100 pixels are 12.25 cm^2
    coarse_before = np.zeros((1, 128, 128), np.float32)
    coarse_after = coarse_before.copy()
    coarse_after[0, :10, :10] = 0.04
    assert depth_changed(coarse_before, coarse_after, cfg, resolution=0.0035)
    coarse_after[0, 9, :] = 0.0  # 90 pixels: 11.0 cm^2
    assert not depth_changed(coarse_before, coarse_after, cfg, resolution=0.0035)
    assert is_completed(np.array([0.01, 0.049]), 0.05)
    assert not is_completed(np.array([0.01, 0.051]), 0.05)
    with pytest.raises(ValueError, match="completion_threshold"):
        RewardConfig(completion_threshold=0.0)

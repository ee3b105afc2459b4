"""Rotation conventions: content turns by +angle in (col, row) = (x, y); frames and crops agree."""

import math

import pytest
import torch

from rearrange.modules.rotations import (
    RotationFrames,
    evaluate_rotated,
    rotate,
    rotate_points,
    sample_patches,
)


def hot(size, row, col):
    x = torch.zeros(1, 1, size, size)
    x[..., row, col] = 1.0
    return x


def test_quarter_turn_moves_plus_x_to_plus_y_on_both_code_paths():
    x = hot(9, 4, 6)  # two cells along +x (columns) from the centre (4, 4)
    exact = rotate(x, math.pi / 2)  # torch.rot90 path
    interpolated = rotate(x, math.pi / 2 - 1e-7)  # grid_sample path
    assert exact[0, 0, 6, 4] == 1.0 and exact.sum() == 1.0  # now two cells along +y (rows)
    torch.testing.assert_close(interpolated, exact, atol=1e-4, rtol=0)


def test_direction_at_angle_theta_is_cos_sin_in_col_row():
    size, radius = 41, 10
    x = hot(size, 20, 20 + radius)
    for angle in (math.pi / 4, 2.0, -0.7):
        y = rotate(x, angle)[0, 0]
        rows, cols = torch.meshgrid(torch.arange(size).float(), torch.arange(size).float(), indexing="ij")
        centroid_row, centroid_col = (y * rows).sum() / y.sum(), (y * cols).sum() / y.sum()
        assert abs(centroid_col - 20 - radius * math.cos(angle)) < 0.05
        assert abs(centroid_row - 20 - radius * math.sin(angle)) < 0.05
        row, col = rotate_points(torch.tensor([20]), torch.tensor([20 + radius]), angle, size, size)
        assert abs(row.item() - centroid_row) < 0.05 and abs(col.item() - centroid_col) < 0.05


def test_frames_round_trip_and_track_points():
    x = torch.rand(2, 3, 64, 64)
    for frames in (RotationFrames.fast(8, 4, 64, 64), RotationFrames.faithful(4, 64, 64)):
        views = frames.to_frames(x)
        assert views.shape[:3] == (2, frames.num_frames, 3) and views.shape[-2:] == frames.canvas
        torch.testing.assert_close(frames.from_frames(views), x.unsqueeze(1).expand(-1, frames.num_frames, -1, -1, -1))
    frames = RotationFrames.faithful(8, 64, 64)  # 45-degree frames on a padded canvas
    assert frames.canvas == (96, 96)
    point = hot(64, 10, 50)
    views = frames.to_frames(point)[0, :, 0]
    rows, cols = frames.points_in_frames(torch.tensor([10]), torch.tensor([50]))
    for f in range(8):
        peak = torch.nonzero(views[f] == views[f].max())[0].float()
        assert (peak - torch.tensor([rows[0, f], cols[0, f]])).abs().max() <= 1.0


def test_patches_are_slices_rotated_like_rotate():
    x = torch.rand(1, 2, 12, 12)
    patches = sample_patches(x, torch.tensor([5.0]), torch.tensor([6.0]), 3, [0.0, math.pi / 2])
    torch.testing.assert_close(patches[0, 0], x[0, :, 4:7, 5:8])
    torch.testing.assert_close(patches[0, 1], rotate(x[0, :, 4:7, 5:8], math.pi / 2), atol=1e-5, rtol=0)


def test_evaluate_rotated_undoes_the_rotation_for_a_pointwise_head():
    features = torch.rand(2, 4, 6, 6)
    head = lambda f: f.sum(dim=1, keepdim=True)  # pointwise: rotating in and out changes nothing
    out = evaluate_rotated(head, [features], [0.0, math.pi / 2, math.pi / 4], (48, 48))
    assert out.shape == (2, 3, 48, 48)
    torch.testing.assert_close(out[:, 1], out[:, 0], atol=1e-5, rtol=0)
    inside = (slice(None), slice(8, 40), slice(8, 40))  # 45 degrees interpolates twice; compare inside
    assert (out[:, 2][inside] - out[:, 0][inside]).abs().max() < 0.3 * out[:, 0].abs().max()
    reference = torch.nn.functional.interpolate(head(features), size=(48, 48), mode="bilinear")
    torch.testing.assert_close(out[:, 0][inside], reference[:, 0][inside])


def test_a_spatial_head_sees_the_rotation():
    features = torch.zeros(1, 1, 7, 7)
    features[..., 3, 4] = 1.0  # one cell along +x from the centre
    reads_plus_x = lambda f: torch.roll(f, shifts=-1, dims=-1)  # a head that looks one cell along +x
    out = evaluate_rotated(reads_plus_x, [features], [0.0, math.pi / 2], (7, 7))
    # at angle 0 the centre sees the +x cell (1), at 90 degrees its +x is the world's +y cell (0)
    assert out[0, 0, 3, 3] > 0.9 and out[0, 1, 3, 3] < 0.1


def test_evaluate_rotated_on_one_angle_of_a_set_keeps_the_set_canvas():
    torch.manual_seed(0)
    features = torch.rand(2, 3, 4, 4)
    head = torch.nn.Conv2d(3, 1, 3, padding=1)
    angles = [0.0, math.pi / 4]
    with torch.no_grad():
        both = evaluate_rotated(head, [features], angles, (32, 32))
        zero_alone = evaluate_rotated(head, [features], [0.0], (32, 32))  # no canvas: a different border
        zero_padded = evaluate_rotated(head, [features], [0.0], (32, 32), padded=True)
        turned = evaluate_rotated(head, [features], [math.pi / 4], (32, 32), padded=True)
    torch.testing.assert_close(zero_padded[:, 0], both[:, 0])
    torch.testing.assert_close(turned[:, 0], both[:, 1])
    assert not torch.allclose(zero_alone[:, 0], both[:, 0])
    with pytest.raises(ValueError, match="padded=False"):
        evaluate_rotated(head, [features], angles, (32, 32), padded=False)

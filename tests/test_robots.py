"""Every registered robot against the same checks (physics and rendering, CPU).

One suite parametrized over ``ROBOTS``: a new robot needs only its module and a registry entry.
Each check is what the primitives rely on: the rest pose is out of the camera's view, top-down TCP
poses are reached over the whole workspace, GRASP holds every training shape family, PUSH moves an
object and PLACE puts a held object where the pixel says.
"""

import gymnasium as gym
import numpy as np
import pytest
import torch

from rearrange.envs import RearrangeEnv
from rearrange.envs import task as _task  # registers TabletopRearrange-v1
from rearrange.envs.actions import Primitive, decode_action, encode_action
from rearrange.envs.objects import TRAIN_FAMILIES
from rearrange.envs.primitives import MAX_SPEED, SLOW_SPEED, TRAVEL_HEIGHT, RobotMotion, top_down_rotation
from rearrange.envs.robots import ROBOTS
from rearrange.envs.workspace import pixel_to_world, world_to_pixel
from rearrange.policies import OraclePolicy

ROBOT_NAMES = sorted(ROBOTS)
REACH_GRID = 7  # points per side over the workspace
REACH_TOLERANCE = 0.005  # m
TILT_TOLERANCE = 5.0  # degrees between the TCP's rotation and the commanded top-down rotation


@pytest.fixture(scope="module", params=ROBOT_NAMES)
def bare_task(request):
    """The ManiSkill task with no objects: only the table and the robot at rest."""
    env = gym.make("TabletopRearrange-v1", robot=request.param, camera_pixels=160)
    env.reset(seed=0)
    yield env.unwrapped
    env.close()


def _rotation_error_deg(task, yaw: float) -> float:
    actual = task.agent.tcp.pose.to_transformation_matrix()[0, :3, :3].cpu().numpy().astype(np.float64)
    cos = (np.trace(top_down_rotation(yaw).T @ actual) - 1) / 2
    return float(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))


def test_rest_pose_is_out_of_the_cameras_view(bare_task):
    bare_task.rest_robot()
    rgbd = bare_task.capture_rgbd()
    _, depth = bare_task.heightmaps(rgbd)
    assert depth.max() < 0.07  # nothing but the (empty) table in the heightmap
    # stricter: no pixel of the whole image sees anything nearer than the table
    assert rgbd.depth.min() > _task.CAMERA_HEIGHT - 0.005


def test_tcp_frame_follows_the_convention(bare_task):
    """What the primitives assume of every robot: for a top-down pose the TCP's z axis points
    straight down and its y axis is the closing axis, the fingers max_opening apart when open."""
    motion, spec, agent = RobotMotion(bare_task), bare_task.robot_spec, bare_task.agent
    motion.set_gripper(spec.gripper_open, steps=10)
    motion.move_to([0.0, 0.0, TRAVEL_HEIGHT], 0.3)
    axes = agent.tcp.pose.to_transformation_matrix()[0, :3, :3].cpu().numpy()
    across = (agent.finger1_link.pose.p - agent.finger2_link.pose.p)[0].cpu().numpy()
    motion.go_rest()
    assert axes[2, 2] < -0.999  # z down
    assert abs(axes[:, 1] @ across) / np.linalg.norm(across) > 0.999  # fingers apart along y
    assert abs(motion.finger_gap() - spec.max_opening) < 0.002


def test_top_down_poses_reached_over_the_workspace(bare_task):
    """From rest, as every primitive starts: travel height above each point of a 7 x 7 grid over the
    workspace, then down to the lowest TCP height a primitive commands, at two closing-axis yaws per
    point (eight yaws across the grid; sweeping all 16 at every point is a measurement, not a test)."""
    motion, spec = RobotMotion(bare_task), bare_task.robot_spec
    grid = np.linspace(-0.22, 0.22, REACH_GRID)
    for i, (x, y) in enumerate((x, y) for x in grid for y in grid):
        for k in (i % 4, i % 4 + 4):
            yaw = spec.feasible_yaw(k * 2 * np.pi / 8, symmetric=False)
            for z, speed in ((TRAVEL_HEIGHT, MAX_SPEED), (spec.min_tcp_height, SLOW_SPEED)):
                error = motion.move_to([x, y, z], yaw, speed=speed).error
                tilt = _rotation_error_deg(bare_task, yaw)
                assert error < REACH_TOLERANCE and tilt < TILT_TOLERANCE, (
                    f"{spec.name}: ({x:.3f}, {y:.3f}, {z:.3f}) yaw {yaw:.2f}: {error * 1000:.1f} mm, {tilt:.1f} deg"
                )
            motion.go_rest()


@pytest.mark.parametrize("family", TRAIN_FAMILIES)
@pytest.mark.parametrize("robot", ROBOT_NAMES)
def test_singulated_grasp_of_each_training_family(robot, family):
    env = RearrangeEnv(robot=robot, num_objects=1, shapes=family, seed=700)
    policy = OraclePolicy(env, tolerance=-1.0)  # grasp even an object already at its goal
    successes = 0
    for _ in range(10):
        td = policy(env.reset())
        assert decode_action(int(td["action"])).primitive == Primitive.GRASP
        successes += bool(env.step(td)["next", "grasp_success"])
    env.close()
    assert successes >= 9, f"{robot} {family}: {successes}/10"


def test_an_object_held_off_centre_stays_held_on_the_way_to_rest():
    """A learned policy's GRASP near one end of an object (general-7, test shapes, seed 16003, the
    recorded actions of an evaluated episode): carried to rest at an empty arm's joint speed, the
    object slipped out and fell outside the workspace, which ended the episode; carried at
    ``CARRY_REST_STEPS`` it is held, and the next PLACE can put it down."""
    env = RearrangeEnv(
        robot="panda",
        scenario="general",
        num_objects=7,
        shapes="test",
        num_rotations=8,
        heightmap_pixels=128,
        seed=16003,
    )
    td = env.reset()
    for primitive, rotation, row, col in [(1, 4, 51, 35), (2, 6, 49, 82), (1, 2, 43, 60)]:
        td = env.step(td.set("action", torch.tensor(encode_action(primitive, rotation, row, col, 8, 128, 128))))["next"]
    env.close()
    assert not td["out_of_workspace"].item() and td["grasp_success"].item() and td["holding"].item()


@pytest.mark.parametrize("robot", ROBOT_NAMES)
def test_push_moves_an_object(robot):
    env = RearrangeEnv(robot=robot, num_objects=1, shapes="cube", seed=21)
    td = env.reset()
    before = env.task.object_positions()[0].copy()
    # along +x through the cube's centre, from 3 cm behind it: the push starts on free table
    row, col = world_to_pixel(before[0] - 0.03, before[1], env.workspace)
    out = env.step(td.set("action", torch.tensor(encode_action(Primitive.PUSH, 0, int(row), int(col)))))["next"]
    moved = env.task.object_positions()[0] - before
    env.close()
    assert moved[0] > 0.02 and abs(moved[1]) < 0.02, f"{robot}: moved {moved}"
    assert out["push_success"].item()


@pytest.mark.parametrize("robot", ROBOT_NAMES)
def test_place_puts_the_held_object_at_the_pixel(robot):
    """GRASP a cuboid, PLACE it 13 cm away with a legal quarter turn: the point of it that was between
    the fingers lands within 1 cm of the pixel's world point, turned by the action's yaw change."""
    env = RearrangeEnv(robot=robot, num_objects=1, shapes="cuboid", seed=33)
    policy = OraclePolicy(env, tolerance=-1.0)
    td = env.reset()
    yaw_at_grasp = env.task.object_yaws()[0]  # a PLACE's yaw change is relative to the object as grasped
    td = env.step(policy(td))["next"]
    assert td["holding"].item()
    task = env.task
    # the held object's pose relative to the TCP (fixed while it is held)
    origin, yaw = task.object_positions()[0][:2], task.object_yaws()[0]
    tcp = task.agent.tcp.pose.p[0].cpu().numpy()[:2].astype(np.float64)
    held_point = _rotate(tcp - origin, -yaw)  # in the object's frame
    towards_centre = -origin / np.linalg.norm(origin) if np.linalg.norm(origin) > 0.05 else np.array([1.0, 0.0])
    target = origin + 0.13 * towards_centre
    row, col = (int(v) for v in world_to_pixel(target[0], target[1], env.workspace))
    pixel_point = np.array([float(v) for v in pixel_to_world(row, col, env.workspace)])
    r = env.config.num_rotations
    quarter_turn = next(k for k in (r // 4, 3 * r // 4) if td["rotation_mask"][2, k])  # +-90 deg: one is in reach
    out = env.step(td.set("action", torch.tensor(encode_action(Primitive.PLACE, quarter_turn, row, col))))["next"]
    new_origin, new_yaw = task.object_positions()[0], task.object_yaws()[0]
    env.close()
    error = float(np.linalg.norm(new_origin[:2] + _rotate(held_point, new_yaw) - pixel_point))
    expected_yaw = yaw_at_grasp + quarter_turn * 2 * np.pi / r  # exactly what the action names
    yaw_error = abs((new_yaw - expected_yaw + np.pi / 2) % np.pi - np.pi / 2)  # a cuboid: mod half a turn
    assert not out["holding"].item() and new_origin[2] < 0.005  # released, resting on the table
    assert error < 0.01, f"{robot}: placed {error * 1000:.1f} mm from the pixel's world point"
    assert yaw_error < np.deg2rad(5), f"{robot}: released {np.degrees(yaw_error):.1f} deg off the wrist's yaw"


def _rotate(v, angle):
    c, s = np.cos(angle), np.sin(angle)
    return np.array([c * v[0] - s * v[1], s * v[0] + c * v[1]])

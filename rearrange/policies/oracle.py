"""A scripted planner with privileged access to object poses: the reference ("oracle") policy.

It reads the simulator's object poses, goals and shapes, but acts only through the flat action
index the learned policy uses (``encode_action``), so every one of its actions goes through the
same env, primitives and physics. Its plan:

1. holding an object: PLACE it at its goal, or at a free buffer spot if another object occupies
   the goal (as a swap needs);
2. otherwise GRASP a misplaced object whose goal is free (any misplaced object if none is), planned
   from its geometry at its current pose (``grasp_candidates``: a point and a rotation where the
   jaws close on near-parallel faces that fit the gripper), with fingers that land on free table in
   the heightmap; it knows nothing of shape families, so it handles any mesh;
3. if no misplaced object can be grasped (clutter), PUSH one into free space from a free start.
"""

from __future__ import annotations

import numpy as np
import torch
from tensordict import TensorDictBase

from rearrange.envs.actions import Primitive, encode_action
from rearrange.envs.objects import world_points
from rearrange.envs.primitives import PUSH_BACKOFF, PUSH_LENGTH, PUSH_SUPPORT_RADIUS
from rearrange.envs.workspace import world_to_pixel

FINGER_SIZE = (0.018, 0.026)  # finger footprint (along, across the closing axis) checked for room (m),
# a few millimetres larger than the Panda's fingers: cells just beyond an object are often occlusion
# holes (height 0) in a single-view heightmap
MAX_GRASP_FAILURES = 2  # after this many failed grasps of one object, push it instead
PAD_HALF_WIDTH = 0.008  # half the width of a finger pad across the closing axis (m)
PAD_BAND = (-0.009, 0.015)  # heights the pads touch, relative to the TCP (m): fingertips 9 mm below it
FINGER_GAP = 0.02  # a gap this wide (m) along the closing axis fits a finger: each side is grasped alone
STRIP_STEP = 0.003  # spacing of the candidate grasp lines across the closing axis (m)


def grasp_candidates(points: np.ndarray, num_rotations: int, max_width: float, tcp_height) -> list:
    """Parallel-jaw grasps of one object from its surface ``points`` [M, 3] (world), best first:
    ``(x, y, k)`` with k in [0, R/2) the GRASP rotation (closing axis at k * 2 pi / R).

    For each closing axis, lines across the object every ``STRIP_STEP`` give the points under a
    finger pad (within ``PAD_HALF_WIDTH``); they split where a finger fits between them, and each
    piece whose extent fits ``max_width`` is a candidate at its middle. ``tcp_height(x, y)`` says where
    the TCP will close there (the GRASP primitive's rule), so only the points the pads reach count.
    Candidates are ranked by how parallel the two contact faces are (the extent at the bottom and at
    the top of the pads' band agree), then by closeness to the object's centre, then by width."""
    centre = (points[:, :2].min(0) + points[:, :2].max(0)) / 2
    found = []
    for k in range(num_rotations // 2):
        angle = k * 2 * np.pi / num_rotations
        along, across = np.array([np.cos(angle), np.sin(angle)]), np.array([-np.sin(angle), np.cos(angle)])
        u, v = (points[:, :2] - centre) @ along, (points[:, :2] - centre) @ across
        for line in np.arange(v.min(), v.max() + 1e-9, STRIP_STEP):
            strip = np.abs(v - line) <= PAD_HALF_WIDTH
            if not strip.any():
                continue
            order = np.flatnonzero(strip)[np.argsort(u[strip])]
            pieces = np.split(order, np.flatnonzero(np.diff(u[order]) > FINGER_GAP) + 1)
            for piece in pieces:
                middle = (u[piece].min() + u[piece].max()) / 2
                xy = centre + middle * along + line * across
                z = tcp_height(xy)
                band = piece[(points[piece, 2] >= z + PAD_BAND[0]) & (points[piece, 2] <= z + PAD_BAND[1])]
                if len(band) < 2:
                    continue
                width = u[band].max() - u[band].min()
                if not 0.005 <= width <= max_width:
                    continue
                low = band[points[band, 2] <= z]
                high = band[points[band, 2] > z]
                slope = 0.0
                if len(low) > 1 and len(high) > 1:
                    slope = abs(np.ptp(u[low]) - np.ptp(u[high]))
                score = 4 * slope + abs(line) + 0.5 * abs(middle) + 0.2 * width
                found.append((score, float(xy[0]), float(xy[1]), k))
    found.sort()
    return [(x, y, k) for _, x, y, k in found]


def _rotate(v, angle):
    c, s = np.cos(angle), np.sin(angle)
    return np.array([c * v[0] - s * v[1], s * v[0] + c * v[1]])


def _wrap(angle):
    return (angle + np.pi) % (2 * np.pi) - np.pi


class OraclePolicy:
    """Privileged scripted policy for ``RearrangeEnv``: ``td = policy(td)`` writes ``action``."""

    def __init__(self, env, tolerance: float = 0.02):
        self.env = env
        self.tolerance = tolerance  # objects closer than this to their goals are left alone
        self._failures: dict[int, int] = {}  # failed grasps per object this episode
        self._buffered: set[int] = set()  # objects parked at a buffer spot this episode
        self._wanted: list[int] = []  # objects the last GRASP search wanted to pick
        self._failed_pushes: set[tuple[int, int]] = set()  # (object, rotation) pushes that moved nothing
        self._last_grasp: int | None = None
        self._last_push: tuple[int, int] | None = None
        self._episode_seed = None

    # ---------------------------------------------------------------- policy interface
    def __call__(self, td: TensorDictBase) -> TensorDictBase:
        td.set("action", torch.tensor(self.act(td), dtype=torch.int64))
        return td

    def act(self, td: TensorDictBase) -> int:
        env = self.env
        if self._episode_seed != env.scenario.seed:  # a new episode: forget failures
            self._episode_seed, self._failures, self._last_grasp = env.scenario.seed, {}, None
            self._buffered, self._failed_pushes, self._last_push = set(), set(), None
        if self._last_grasp is not None and not bool(td["holding"].reshape(-1)[0]):
            if not bool(td.get("grasp_success", torch.tensor([False])).reshape(-1)[0]):
                self._failures[self._last_grasp] = self._failures.get(self._last_grasp, 0) + 1
        self._last_grasp = None
        if self._last_push is not None:
            if bool(td.get("push_success", torch.tensor([False])).reshape(-1)[0]):
                self._failures.pop(self._last_push[0], None)  # a new situation: grasps may work now
            else:
                self._failed_pushes.add(self._last_push)
            self._last_push = None
        depth = td["depth_heightmap"].reshape(td["depth_heightmap"].shape[-2:]).cpu().numpy()
        if bool(td["holding"].reshape(-1)[0]):
            return self._place()
        action = self._grasp(depth)
        return action if action is not None else self._push(depth)

    # ---------------------------------------------------------------- privileged state
    def _state(self):
        """Positions, yaws, goals and goal yaws of the objects, and the radii of their footprints."""
        task = self.env.task
        positions = task.object_positions()
        radii = np.array([self._radius(i) for i in range(len(positions))])
        return positions[:, :2], task.object_yaws(), task.goal_positions[:, :2], task.goal_yaws, radii

    def _radius(self, i) -> float:
        """The radius of object ``i``'s footprint about its position: at its current pose, or for the
        held object (which may hang tilted in the fingers) at its goal pose, as it will be placed."""
        task = self.env.task
        spec = self.env.scenario.objects[i]
        pose = task.goal_quaternions[i] if i == self.env.held_object else task.object_quaternions()[i]
        points = world_points(spec.surface_points(), np.zeros(3), pose)
        return float(np.linalg.norm(points[:, :2], axis=1).max())

    def _goal_occupied(self, i, positions, goals, radii, ignore=()) -> bool:
        for j in range(len(positions)):
            if j == i or j in ignore:
                continue
            if np.linalg.norm(positions[j] - goals[i]) < radii[i] + radii[j] + 0.003:
                return True
        return False

    def _encode(self, primitive, rotation, xy) -> int:
        ws = self.env.workspace
        row, col = world_to_pixel(xy[0], xy[1], ws)
        row, col = int(np.clip(row, 0, ws.pixels - 1)), int(np.clip(col, 0, ws.pixels - 1))
        _, r, h, w = self.env.action_shape
        return int(encode_action(int(primitive), int(rotation) % r, row, col, r, h, w))

    # ---------------------------------------------------------------- GRASP
    def _grasp(self, depth) -> int | None:
        """GRASP the first graspable object, in order: misplaced objects whose goal is free, then
        misplaced objects sitting on another object's goal (they must move first; each goes to a
        buffer spot at most once while its own goal stays occupied). Objects that were wanted but
        had no free finger placement are remembered for ``_push``."""
        positions, _, goals, _, radii = self._state()
        distances = np.linalg.norm(positions - goals, axis=1)
        misplaced = [int(i) for i in np.argsort(-distances) if distances[i] > self.tolerance]
        free_goal = [i for i in misplaced if not self._goal_occupied(i, positions, goals, radii)]
        blockers = [
            i
            for i in misplaced
            if i not in free_goal
            and i not in self._buffered
            and any(np.linalg.norm(positions[i] - goals[j]) < radii[i] + radii[j] + 0.003 for j in misplaced if j != i)
        ]
        self._wanted = free_goal + blockers
        for i in self._wanted:
            if self._failures.get(i, 0) >= MAX_GRASP_FAILURES:
                continue
            action = self.grasp_action(i, depth)
            if action is not None:
                self._last_grasp = i
                return action
        return None

    def grasp_action(self, i: int, depth: np.ndarray) -> int | None:
        """The GRASP of object ``i`` the oracle would take: its best ``grasp_candidates`` whose open
        fingers land on free table in ``depth`` (the [P, P] depth heightmap); None if there is none."""
        env, ws = self.env, self.env.workspace
        spec, r = env.primitives.spec, env.config.num_rotations
        points = self._points(i)

        def tcp_height(xy):
            row, col = world_to_pixel(xy[0], xy[1], ws)
            if not (0 <= row < ws.pixels and 0 <= col < ws.pixels):
                return spec.min_tcp_height
            return max(float(depth[row, col]) - spec.grasp_depth, spec.min_tcp_height)

        for x, y, k in grasp_candidates(points, r, spec.max_opening - 0.012, tcp_height):
            row, col = world_to_pixel(x, y, ws)
            if not (0 <= row < ws.pixels and 0 <= col < ws.pixels):
                continue
            if self._fingers_free(np.array([x, y]), k * 2 * np.pi / r, tcp_height((x, y)), depth):
                return self._encode(Primitive.GRASP, k, (x, y))
        return None

    def _points(self, i) -> np.ndarray:
        """Object ``i``'s surface points in the world (privileged: its shape and the simulator's pose)."""
        task = self.env.task
        spec = self.env.scenario.objects[i]
        return world_points(spec.surface_points(), task.object_positions()[i], task.object_quaternions()[i])

    def _fingers_free(self, point, angle, z_tcp, depth) -> bool:
        """The open fingers land on nothing taller than their tips (they open fully, whatever the
        object's width)."""
        ws = self.env.workspace
        axis, across = np.array([np.cos(angle), np.sin(angle)]), np.array([-np.sin(angle), np.cos(angle)])
        inner = self.env.primitives.spec.max_opening / 2 - 0.002
        for side in (-1, 1):
            for a in np.linspace(inner, inner + FINGER_SIZE[0], 7):
                for b in np.linspace(-FINGER_SIZE[1] / 2, FINGER_SIZE[1] / 2, 9):
                    p = point + side * a * axis + b * across
                    row, col = world_to_pixel(p[0], p[1], ws)
                    if not (0 <= row < ws.pixels and 0 <= col < ws.pixels):
                        continue
                    if depth[row, col] > z_tcp - 0.003:
                        return False
        return True

    # ---------------------------------------------------------------- PLACE
    def _place(self) -> int:
        env = self.env
        positions, yaws, goals, goal_yaws, radii = self._state()
        h = env.held_object
        if h is None:  # the grasp reported success but we cannot tell which object: drop it in place
            return self._encode(Primitive.PLACE, 0, env.motion.tcp_position()[:2])
        target = goals[h]
        if self._goal_occupied(h, positions, goals, radii, ignore=(h,)):
            target = self._buffer_spot(h, positions, goals, radii)
            self._buffered.add(h)
        else:
            self._buffered.discard(h)
        tcp = env.motion.tcp_position()[:2]
        tcp_yaw = env.motion.tcp_yaw()
        r = env.config.num_rotations
        # the wrist goes from its rest yaw to place_yaw: the object turns by the same amount
        wanted = _wrap(tcp_yaw + goal_yaws[h] - yaws[h] - env.primitives.grasp_yaw)
        # the legal rotation nearest to it (the wrist cannot reach every yaw change from its grasp)
        legal = np.flatnonzero(env.primitives.place_rotation_mask(r))
        k = int(legal[np.argmin(np.abs(_wrap(legal * 2 * np.pi / r - wanted)))])
        turn = env.primitives.place_yaw(k * 2 * np.pi / r) - tcp_yaw
        pixel_xy = target - _rotate(positions[h] - tcp, turn)
        return self._encode(Primitive.PLACE, k, pixel_xy)

    def _buffer_spot(self, h, positions, goals, radii) -> np.ndarray:
        """The free table point farthest from every other object and every other goal."""
        ws = self.env.workspace
        margin = radii[h] + 0.03
        grid = np.linspace(0, 1, 25)
        lo, hi = ws.bounds[:, 0] + margin, ws.bounds[:, 1] - margin
        xs, ys = np.meshgrid(lo[0] + grid * (hi[0] - lo[0]), lo[1] + grid * (hi[1] - lo[1]))
        candidates = np.c_[xs.ravel(), ys.ravel()]
        others = [j for j in range(len(positions)) if j != h]
        clearance = np.full(len(candidates), np.inf)
        for j in others:
            clearance = np.minimum(clearance, np.linalg.norm(candidates - positions[j], axis=1) - radii[j])
            clearance = np.minimum(clearance, np.linalg.norm(candidates - goals[j], axis=1) - radii[j])
        closeness = np.linalg.norm(candidates - goals[h], axis=1)
        best = np.flatnonzero(clearance >= clearance.max() - 0.01)
        return candidates[best[np.argmin(closeness[best])]]

    # ---------------------------------------------------------------- PUSH
    def _push(self, depth) -> int:
        """Push a misplaced object into the freest direction whose start is on free table."""
        env, ws = self.env, self.env.workspace
        positions, _, goals, _, radii = self._state()
        distances = np.linalg.norm(positions - goals, axis=1)
        r = env.config.num_rotations
        angles = np.arange(r) * 2 * np.pi / r
        best, best_score = None, -np.inf
        candidates = (
            self._wanted
            or [i for i in range(len(positions)) if distances[i] > self.tolerance]
            or list(range(len(positions)))
        )
        for i in candidates:
            for k, a in enumerate(angles):
                if (i, k) in self._failed_pushes:
                    continue
                d = np.array([np.cos(a), np.sin(a)])
                # the env lifts a push over anything within PUSH_SUPPORT_RADIUS of its start, the
                # pushed object included: start beyond that radius from the object's edge
                gap = PUSH_SUPPORT_RADIUS + 0.005
                start = positions[i] - (radii[i] + gap) * d
                if env.max_height_near(depth[None], start, PUSH_SUPPORT_RADIUS) > 0.004:
                    continue  # the fingers would land on something
                moved = positions[i] + (PUSH_LENGTH - gap) * d  # where its centre ends up
                if not ws.contains(moved[0], moved[1], margin=radii[i] + 0.02):
                    continue
                others = [j for j in range(len(positions)) if j != i]
                score = min([np.linalg.norm(moved - positions[j]) - radii[j] for j in others] or [1.0])
                if score > best_score:
                    best, best_score = (i, k, start + PUSH_BACKOFF * d), score
        if best is None:  # nowhere sensible: push the farthest object toward the workspace centre
            i = int(np.argmax(distances))
            d = np.asarray(ws.center) - positions[i]
            k = int(np.round(np.arctan2(d[1], d[0]) / (2 * np.pi / r))) % r
            best = (i, k, positions[i])
        self._last_push = best[:2]
        return self._encode(Primitive.PUSH, best[1], best[2])


class RandomLegalPolicy:
    """Uniformly random legal action (a primitive allowed by ``primitive_mask``, a rotation allowed
    for it by ``rotation_mask``, any pixel), seeded: a baseline and a smoke-test policy. Its actions
    in an episode depend only on ``seed`` and the episode's scenario seed, not on the episodes
    played before (so any worker of a parallel evaluation plays an episode alike)."""

    def __init__(self, env, seed: int = 0):
        self.env = env
        self.seed = int(seed)
        self._episode_seed = None

    def __call__(self, td: TensorDictBase) -> TensorDictBase:
        if self.env.scenario.seed != self._episode_seed:  # a new episode
            self._episode_seed = self.env.scenario.seed
            self.rng = np.random.default_rng([self.seed, self._episode_seed])
        mask = td["primitive_mask"].reshape(-1).cpu().numpy()
        p, r, h, w = self.env.action_shape
        primitive = int(self.rng.choice(np.flatnonzero(mask)))
        rotations = td["rotation_mask"].reshape(p, r)[primitive].cpu().numpy()
        action = encode_action(
            primitive,
            int(self.rng.choice(np.flatnonzero(rotations))),
            int(self.rng.integers(h)),
            int(self.rng.integers(w)),
            r,
            h,
            w,
        )
        td.set("action", torch.tensor(action, dtype=torch.int64))
        return td

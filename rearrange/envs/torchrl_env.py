"""``RearrangeEnv``: the tabletop rearrangement task as a TorchRL ``EnvBase`` speaking TensorDicts.

One step is one primitive, chosen by one integer: the flat index over (primitive, rotation, row,
col) of ``rearrange.envs.actions``. The env renders the overhead camera after every primitive and
returns the heightmaps and outcome keys of ``docs/api.md``. The legal actions (PLACE only while
holding, and only at the rotations whose yaw change the wrist can execute from its grasp: the
Panda's wrist spans about half a turn; PUSH and GRASP only while not holding) are in
``primitive_mask`` [3], ``rotation_mask`` [3, R] and the action spec's mask, so TorchRL's random
policy and ``check_env_specs`` draw legal actions only.

``tried_actions`` [TRIED_HISTORY] lists the actions already taken in this episode from a scene that
looks like the current one: the same holding state, and a depth heightmap that ``depth_changed``
(PUSH's success rule) does not tell apart (most recent last, -1 padded). The simulation is
deterministic, so such an action would lead where it led before: a PUSH that moved nothing, a GRASP
that missed, a placed object grasped and put back. A policy may skip them
(``RearrangeActor(skip_tried_radius=...)``).

``put_back_mask`` [1, H, W] marks the footprint of every object that a PLACE put back where the GRASP
before it lifted it (within ``PUT_BACK_RADIUS``), for as long as the depth heightmap within
``PUT_BACK_PATCH`` of it shows no change: a put-back moves the object by a few centimetres, so the
whole scene no longer looks the same and ``tried_actions`` misses it, and a GRASP anywhere on the
object (not only where it was grasped before) would lead to the same put-back. The footprint is what
the PLACE made appear: the pixels that stand higher after it than before it, widened by
``PUT_BACK_MARGIN``. It is all False unless ``EnvConfig.tried_put_backs``; the actor that skips tried
actions skips GRASPs there too.

Illegal or malformed actions raise ``ValueError`` before anything moves: the simulation is left
exactly as it was.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import torch
import torch.nn.functional as F
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from . import task as _task  # noqa: F401  (registers TabletopRearrange-v1)
from .actions import NUM_PRIMITIVES, Primitive, decode_action, num_actions
from .config import EnvConfig
from .primitives import PUSH_BACKOFF, PUSH_SUPPORT_RADIUS, Primitives, RobotMotion
from .rewards import StepFacts, depth_changed, goal_distances, place_reward, push_singulated, step_reward
from .scenarios import MAX_OBJECTS, Scenario
from .workspace import pixel_to_world, world_to_pixel

OBSERVATION_KEYS = (
    "color_heightmap",
    "depth_heightmap",
    "goal_color_heightmap",
    "goal_depth_heightmap",
    "grasp_color_heightmap",
    "grasp_depth_heightmap",
    "grasp_pixel",
    "holding",
    "primitive_mask",
    "rotation_mask",
    "tried_actions",
    "put_back_mask",
    "step_count",
)
TRIED_HISTORY = 16  # the most recent actions that ``tried_actions`` keeps
PUT_BACK_RADIUS = 0.03  # m: a PLACE this close to the GRASP before it put the object back
PUT_BACK_PATCH = 0.05  # m: half-side of the heightmap patch around a put-back that must stay unchanged
PUT_BACK_MARGIN = 0.01  # m: a put-back footprint widened by this (a GRASP at an object's rim lifts it too)
OUTCOME_KEYS = (
    "grasp_success",
    "push_success",
    "completed",
    "motion_unreached",
    "out_of_workspace",
    "max_goal_error",
    "mean_goal_error",
)
# The simulator's ground truth, for rewards, metrics and failure causes; never an input of a policy
# (the network's in_keys exclude them, and a test checks it). Per-object rows are padded to
# MAX_OBJECTS; ``object_mask`` says which rows are objects of this scene.
PRIVILEGED_KEYS = ("object_positions", "goal_positions", "object_mask", "held_object", "object_colors")
PLACE_SUPPORT_RADIUS = 0.02  # PLACE looks for the highest surface within this radius of its pixel (m)


def set_worker_threads(torch_threads: int = 1) -> None:
    """Threads of a worker process that runs beside others (parallel evaluation and collection):
    ``torch_threads`` intra-op threads for the network, and one rasteriser thread for the CPU Vulkan renderer (lavapipe starts one per core unless
    ``LP_NUM_THREADS`` says otherwise; read when the first env of the process is built). An
    ``LP_NUM_THREADS`` already in the environment is kept."""
    import os

    os.environ.setdefault("LP_NUM_THREADS", "1")
    torch.set_num_threads(torch_threads)


class RearrangeEnv(EnvBase):
    """TorchRL env over ``TabletopRearrange-v1``.

    Args are the fields of ``EnvConfig`` (``RearrangeEnv(robot="panda", scenario="general",
    num_objects=5, seed=0, ...)``), or one ``config=EnvConfig(...)``. Episode ``e`` after ``set_seed(s)`` (or construction with
    ``seed=s``) plays the scenario with seed ``s + e``, so evaluations are reproducible.
    """

    batch_locked = True

    def __init__(
        self, device: str | torch.device = "cpu", on_control_step=None, config: EnvConfig | None = None, **kwargs
    ):
        if config is not None and kwargs:
            raise ValueError(f"give RearrangeEnv either config= or EnvConfig's fields, not both (got {sorted(kwargs)})")
        config = config if config is not None else EnvConfig(**kwargs)  # validated before anything is built
        super().__init__(device=device, batch_size=torch.Size([]))
        self.config = config
        cfg = self.config
        self.workspace = cfg.workspace
        # render_mode only enables the third-person camera used by demos; it renders on demand
        self._gym = gym.make(
            "TabletopRearrange-v1",
            robot=cfg.robot,
            workspace=self.workspace,
            camera_pixels=cfg.camera_pixels,
            render_mode="rgb_array",
            completion_threshold=cfg.rewards.completion_threshold,
        )
        self.task: _task.TabletopRearrangeEnv = self._gym.unwrapped
        self.motion = RobotMotion(self.task, on_control_step=on_control_step)
        self.primitives = Primitives(self.motion)
        self._make_specs()
        self._base_seed = int(cfg.seed)
        self._episode = 0
        self.scenario: Scenario | None = None
        self.completion_threshold = cfg.rewards.completion_threshold  # this episode's (a scene file may set it)
        self._obs: dict[str, np.ndarray] = {}
        self._start_episode_bookkeeping()

    def _start_episode_bookkeeping(self):
        """The per-episode state, as at the start of an episode (``_reset`` starts each one here)."""
        self.steps = 0
        self.held_object: int | None = None
        # the last step was a successful GRASP of an object already within completion_threshold of its goal
        self.grasped_placed_object = False
        self._hang = 0.0  # GRASP: TCP height while closing, which PLACE needs
        self._pre_grasp_distances: np.ndarray | None = None  # goal distances before the last GRASP (Eq. 1)
        self._visited: list[tuple[np.ndarray, bool, int]] = []  # (depth, holding, action) of each step
        # (depth after the PLACE, its widened footprint, the PLACE's row and col) of each put-back
        self._put_backs: list[tuple[np.ndarray, np.ndarray, int, int]] = []

    # ------------------------------------------------------------------ specs
    @property
    def action_shape(self) -> tuple[int, int, int, int]:
        """(primitives, rotations, rows, cols) of the flat action index."""
        p = self.config.heightmap_pixels
        return NUM_PRIMITIVES, self.config.num_rotations, p, p

    def _make_specs(self):
        p, r = self.config.heightmap_pixels, self.config.num_rotations
        cfg_step_limit = self.config.step_limit
        color = Bounded(0.0, 1.0, shape=(3, p, p), dtype=torch.float32)
        depth = Unbounded(shape=(1, p, p), dtype=torch.float32)
        flag = Categorical(2, shape=(1,), dtype=torch.bool)
        self.observation_spec = Composite(
            color_heightmap=color,
            depth_heightmap=depth.clone(),
            goal_color_heightmap=color.clone(),
            goal_depth_heightmap=depth.clone(),
            grasp_color_heightmap=color.clone(),
            grasp_depth_heightmap=depth.clone(),
            grasp_pixel=Bounded(0, max(p, r) - 1, shape=(3,), dtype=torch.int64),
            holding=flag.clone(),
            primitive_mask=Categorical(2, shape=(3,), dtype=torch.bool),
            rotation_mask=Categorical(2, shape=(3, r), dtype=torch.bool),
            tried_actions=Bounded(
                -1, num_actions(r, p, p) - 1, shape=(TRIED_HISTORY,), dtype=torch.int64
            ),  # -1: no entry
            put_back_mask=Categorical(2, shape=(1, p, p), dtype=torch.bool),
            # primitives taken in this episode (TorchRL's StepCounter key; the env counts and truncates
            # itself because the step limit differs per episode: 6 per object, or a scene file's)
            step_count=Bounded(0, cfg_step_limit, shape=(1,), dtype=torch.int64),
            grasp_success=flag.clone(),
            push_success=flag.clone(),
            completed=flag.clone(),
            motion_unreached=flag.clone(),  # a segment of the primitive's motion stopped short of its target
            out_of_workspace=flag.clone(),
            max_goal_error=Unbounded(shape=(1,), dtype=torch.float32),
            mean_goal_error=Unbounded(shape=(1,), dtype=torch.float32),
            object_positions=Unbounded(shape=(MAX_OBJECTS, 3), dtype=torch.float32),
            goal_positions=Unbounded(shape=(MAX_OBJECTS, 3), dtype=torch.float32),
            object_mask=Categorical(2, shape=(MAX_OBJECTS,), dtype=torch.bool),
            object_colors=Bounded(0.0, 1.0, shape=(MAX_OBJECTS, 3), dtype=torch.float32),  # RGB of each object
            held_object=Bounded(-1, MAX_OBJECTS - 1, shape=(1,), dtype=torch.int64),  # -1: nothing held
        )
        self.action_spec = Categorical(num_actions(r, p, p), shape=(), dtype=torch.int64)
        self.reward_spec = Unbounded(shape=(1,), dtype=torch.float32)
        self.done_spec = Composite(done=flag.clone(), terminated=flag.clone(), truncated=flag.clone())

    def _update_action_mask(self, rotation_mask: np.ndarray):
        """The action spec's flat mask from the legal (primitive, rotation) pairs [3, R]."""
        pixels = self.config.heightmap_pixels**2
        self.action_spec.update_mask(torch.as_tensor(rotation_mask).flatten().repeat_interleave(pixels))

    def _start_scenario(self, seed: int):
        """Build and settle the scenario of the episode with seed ``seed`` (the task's reset)."""
        self.scenario = self.config.episode_scenario(seed)
        self.completion_threshold = self.config.episode_completion_threshold(seed)
        self.task.completion_threshold = self.completion_threshold
        self._gym.reset(seed=seed, options=dict(scenario=self.scenario))

    def _rotation_mask(self, holding: bool) -> np.ndarray:
        """[3, R] legal (primitive, rotation) pairs: PUSH and GRASP at any rotation while nothing is
        held; PLACE, while holding, at the rotations whose yaw change the wrist can execute exactly."""
        r = self.config.num_rotations
        place = self.primitives.place_rotation_mask(r) if holding else np.zeros(r, bool)
        return np.stack([np.full(r, not holding), np.full(r, not holding), place])

    # ------------------------------------------------------------------ seeding and reset
    def _set_seed(self, seed: int | None):
        self._base_seed = 0 if seed is None else int(seed)
        self._episode = 0

    @property
    def next_scenario_seed(self) -> int:
        return self._base_seed + self._episode

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        seed = self.next_scenario_seed
        self._episode += 1
        self._start_scenario(seed)
        goal_color, goal_depth = self.task.heightmaps(self.task.goal_rgbd)
        color, depth = self.task.heightmaps()
        zeros_c, zeros_d = np.zeros_like(color), np.zeros_like(depth)
        self._start_episode_bookkeeping()
        self._obs = dict(
            color_heightmap=color,
            depth_heightmap=depth,
            goal_color_heightmap=goal_color,
            goal_depth_heightmap=goal_depth,
            grasp_color_heightmap=zeros_c,
            grasp_depth_heightmap=zeros_d,
            grasp_pixel=np.zeros(3, np.int64),
            holding=np.zeros(1, bool),
            primitive_mask=np.array([True, True, False]),
            rotation_mask=self._rotation_mask(holding=False),
            tried_actions=np.full(TRIED_HISTORY, -1, np.int64),
            put_back_mask=np.zeros_like(depth, bool),
            step_count=np.zeros(1, np.int64),
        )
        outcome = self._no_outcome()
        self._update_action_mask(self._obs["rotation_mask"])
        return self._tensordict(outcome, done=False, terminated=False, truncated=False)

    # ------------------------------------------------------------------ stepping
    def validate_action(self, action) -> tuple[int, int, int, int]:
        """Decode and check a flat action; raise ValueError naming what is wrong and what is allowed."""
        if isinstance(action, torch.Tensor):
            if action.numel() != 1:
                raise ValueError(f"action must be one flat index, got a tensor of shape {tuple(action.shape)}")
            if action.is_floating_point() or action.dtype == torch.bool:
                raise ValueError(
                    f"action={action.item()!r} has dtype {action.dtype}: the action is an "
                    f"integer flat index (int64) in [0, {self.action_spec.n})"
                )
            action = int(action.reshape(()).item())
        primitive, rotation, row, col = decode_action(action, *self.action_shape[1:])
        mask = self._obs["primitive_mask"]
        if not mask[primitive]:
            legal = [Primitive(i).name for i in range(NUM_PRIMITIVES) if mask[i]]
            state = "an object is held" if self._obs["holding"][0] else "nothing is held"
            raise ValueError(
                f"action={action} is a {Primitive(primitive).name}, which is illegal while "
                f"{state}; legal primitives now: {', '.join(legal)}"
            )
        if not self._obs["rotation_mask"][primitive, rotation]:
            legal = [int(k) for k in np.flatnonzero(self._obs["rotation_mask"][primitive])]
            raise ValueError(
                f"action={action} is a PLACE with rotation k={rotation} (a yaw change of "
                f"{360 * rotation / self.config.num_rotations:.1f} degrees), beyond the reach of the "
                f"wrist from this grasp; legal PLACE rotations now: {legal}"
            )
        return primitive, rotation, row, col

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get("action")
        primitive, rotation, row, col = self.validate_action(action)
        before = self._obs
        positions_before = self.task.object_positions()
        distances_before = goal_distances(positions_before, self.task.goal_positions)
        outcome = self._execute(primitive, rotation, row, col, before, distances_before)
        self.task.settle(3)

        color, depth = self.task.heightmaps()
        holding = outcome.grasped  # PUSH and GRASP start with an empty gripper, PLACE empties it
        evaluation = self.task.evaluate(holding=holding)  # the task decides success and failure (ManiSkill's)
        distances = evaluation["goal_distances"].numpy()
        out_of_workspace = bool(evaluation["fail"])
        facts = self._reward_facts(
            primitive, outcome.grasped, before, depth, positions_before, distances_before, distances, out_of_workspace
        )
        reward = step_reward(primitive, facts, self.config.rewards)
        self.grasped_placed_object = facts.grasped_placed
        if primitive == Primitive.PLACE:
            self.held_object = None  # the PLACE let it go
        self._obs = self._observation(before, color, depth, holding, action, primitive, rotation, row, col)

        completed = bool(evaluation["success"])
        terminated = completed or out_of_workspace
        truncated = (not terminated) and self.steps >= self.config.episode_step_limit(self.scenario.seed)
        step_outcome = dict(
            grasp_success=outcome.grasped,
            push_success=facts.depth_changed,
            completed=completed,
            motion_unreached=not outcome.reached,
            out_of_workspace=out_of_workspace,
            max_goal_error=float(distances.max(initial=0.0)),
            mean_goal_error=float(distances.mean()) if len(distances) else 0.0,
        )
        self._update_action_mask(self._obs["rotation_mask"])
        return self._tensordict(
            step_outcome, done=terminated or truncated, terminated=terminated, truncated=truncated, reward=reward
        )

    def _execute(self, primitive, rotation: int, row: int, col: int, before: dict, distances_before):
        """Run the primitive in physics at the action's pixel and yaw; a successful GRASP remembers
        what PLACE needs (the hang height, the goal distances before it, the object it lifted)."""
        yaw = rotation * 2 * np.pi / self.config.num_rotations
        x, y = (float(v) for v in pixel_to_world(row, col, self.workspace))
        depth = before["depth_heightmap"]
        if primitive == Primitive.PUSH:
            start = np.array([x, y]) - PUSH_BACKOFF * np.array([np.cos(yaw), np.sin(yaw)])
            return self.primitives.push(x, y, yaw, self.max_height_near(depth, start, PUSH_SUPPORT_RADIUS))
        if primitive == Primitive.GRASP:
            outcome = self.primitives.grasp(x, y, yaw, float(depth[0, row, col]))
            if outcome.grasped:
                self._hang = outcome.tcp_grasp_height
                self._pre_grasp_distances = distances_before
                self.held_object = self._lifted_object()
            return outcome
        support = self.max_height_near(depth, np.array([x, y]), PLACE_SUPPORT_RADIUS)
        return self.primitives.place(x, y, yaw, support, self._hang)

    def _reward_facts(
        self, primitive, grasped: bool, before: dict, depth, positions_before, distances_before, distances, fail: bool
    ) -> StepFacts:
        """What ``step_reward`` decides the step's reward from (``StepFacts``); ``fail``: the task's
        failure (an object out of the workspace)."""
        threshold, rewards = self.completion_threshold, self.config.rewards
        if primitive == Primitive.PUSH:
            knocked_off = bool(((distances_before < threshold) & (distances >= threshold)).any())
            return StepFacts(
                depth_changed=depth_changed(before["depth_heightmap"], depth, rewards, self.workspace.resolution),
                harmful=fail or knocked_off,
                singulated=push_singulated(positions_before, self.task.object_positions(), rewards.clutter_radius),
            )
        if primitive == Primitive.GRASP:
            placed = grasped and self.held_object is not None and distances_before[self.held_object] < threshold
            return StepFacts(grasped=grasped, grasped_placed=bool(placed))
        return StepFacts(place_progress=place_reward(self._pre_grasp_distances, distances))

    def _observation(self, before: dict, color, depth, holding: bool, action, primitive, rotation, row, col) -> dict:
        """The observation after a step: the new heightmaps, what is legal now, the tried actions and
        put-back footprints, and the pre-grasp view a GRASP leaves (a PLACE clears it)."""
        previous_action = self._visited[-1][2] if self._visited else None  # the step before this one
        obs = dict(
            before,
            color_heightmap=color,
            depth_heightmap=depth,
            holding=np.array([holding]),
            primitive_mask=np.array([not holding, not holding, holding]),
            rotation_mask=self._rotation_mask(holding),
            tried_actions=self._tried_actions(before, depth, holding, action),
            put_back_mask=self._put_back_mask(before, depth, holding, previous_action, primitive, row, col),
        )
        if primitive == Primitive.GRASP and holding:
            obs.update(
                grasp_color_heightmap=before["color_heightmap"],
                grasp_depth_heightmap=before["depth_heightmap"],
                grasp_pixel=np.array([rotation, row, col], np.int64),
            )
        elif primitive == Primitive.PLACE:
            obs.update(
                grasp_color_heightmap=np.zeros_like(color),
                grasp_depth_heightmap=np.zeros_like(depth),
                grasp_pixel=np.zeros(3, np.int64),
            )
        self.steps += 1
        obs["step_count"] = np.array([self.steps], np.int64)
        return obs

    def _tried_actions(self, before: dict, depth: np.ndarray, holding: bool, action) -> np.ndarray:
        """``tried_actions`` of the scene after ``action`` (module doc); records the step it ends."""
        self._visited.append(
            (before["depth_heightmap"].astype(np.float16), bool(before["holding"][0]), int(torch.as_tensor(action)))
        )
        cfg, resolution = self.config.rewards, self.workspace.resolution
        tried = [
            taken
            for seen, was_holding, taken in self._visited
            if was_holding == holding and not depth_changed(seen, depth, cfg, resolution)
        ]
        tried = list(dict.fromkeys(reversed(tried)))[:TRIED_HISTORY][::-1]  # unique, the most recent kept
        return np.array(tried + [-1] * (TRIED_HISTORY - len(tried)), np.int64)

    def _put_back_mask(self, before: dict, depth: np.ndarray, holding: bool, previous_action, primitive, row, col):
        """``put_back_mask`` of the scene ``depth`` after the step (module doc); records the put-back that
        the step ends, if it is one (a PLACE within ``PUT_BACK_RADIUS`` of the GRASP ``previous_action``)."""
        mask = np.zeros_like(depth, bool)
        if not self.config.tried_put_backs:
            return mask
        rotations, height, width = self.action_shape[1:]
        resolution, rewards = self.workspace.resolution, self.config.rewards
        half = int(round(PUT_BACK_PATCH / resolution))

        def patch(r, c):
            return slice(max(r - half, 0), r + half + 1), slice(max(c - half, 0), c + half + 1)

        if primitive == Primitive.PLACE and previous_action is not None:
            grasp = decode_action(previous_action, rotations, height, width)
            near = np.hypot(row - grasp.row, col - grasp.col) * resolution <= PUT_BACK_RADIUS
            if grasp.primitive == Primitive.GRASP and near:
                # what the PLACE made appear around it (not what it nudged farther away), widened
                appeared = np.zeros_like(depth, bool)
                rows, cols = patch(row, col)
                appeared[..., rows, cols] = (depth - before["depth_heightmap"])[
                    ..., rows, cols
                ] > rewards.push_min_change
                widen = int(round(PUT_BACK_MARGIN / resolution))
                footprint = F.max_pool2d(torch.as_tensor(appeared).float()[None], 2 * widen + 1, 1, widen)[0] > 0
                self._put_backs.append((depth.astype(np.float16), footprint.numpy(), row, col))
        if holding:  # nothing to grasp
            return mask
        for seen, footprint, r, c in self._put_backs:
            rows, cols = patch(r, c)
            if not depth_changed(seen[..., rows, cols], depth[..., rows, cols], rewards, resolution):
                mask |= footprint
        return mask

    # ------------------------------------------------------------------ save / restore
    def save_episode(self) -> dict:
        """Everything needed to continue the current episode exactly (for training checkpoints):
        seeds and counters, the env's bookkeeping, and the physical state of every body."""
        return dict(
            base_seed=self._base_seed,
            episode=self._episode,
            scenario_seed=None if self.scenario is None else self.scenario.seed,
            steps=self.steps,
            held_object=self.held_object,
            hang=self._hang,
            pre_grasp_distances=self._pre_grasp_distances,
            visited=[(depth.copy(), held, action) for depth, held, action in self._visited],
            put_backs=[(depth.copy(), footprint.copy(), r, c) for depth, footprint, r, c in self._put_backs],
            grasp_yaw=self.primitives.grasp_yaw,
            gripper_target=self.motion.gripper_target,
            drive_targets=self.task.agent.robot.get_drive_targets().cpu().numpy(),
            sleeping=self.task.sleeping_objects() if self.scenario is not None else [],
            obs={k: v.copy() for k, v in self._obs.items()},
            sim=self.task.get_state_dict() if self.scenario is not None else None,
        )

    def restore_episode(self, state: dict) -> TensorDictBase | None:
        """Restore ``save_episode()``: rebuild that episode's scenario, then put every body back.
        Returns the observation tensordict to continue from (None if no episode had started)."""
        self._base_seed, self._episode = state["base_seed"], state["episode"]
        if state["scenario_seed"] is None:
            return None
        self._start_scenario(state["scenario_seed"])
        self._set_simulation_state(state["sim"])
        self.task.hold_robot_still()
        # keep squeezing what the gripper holds: drive the fingers to the saved target, not to where they are
        self.motion.gripper_target = state["gripper_target"]
        self.task.agent.controller.controllers["gripper"].set_action(
            torch.tensor([[state["gripper_target"]]], dtype=torch.float32)
        )
        if "drive_targets" in state:  # the joints' exact targets: holding the pose reached is a force apart
            robot = self.task.agent.robot
            robot.set_joint_drive_targets(torch.as_tensor(state["drive_targets"]), joints=robot.active_joints)
        if "sleeping" in state:
            self.task.set_sleeping_objects(state["sleeping"])
        self.steps, self.held_object, self._hang = state["steps"], state["held_object"], state["hang"]
        self._pre_grasp_distances = state["pre_grasp_distances"]
        self._visited = [(depth.copy(), held, action) for depth, held, action in state.get("visited", [])]
        # (a state saved when put-backs were listed GRASPs holds pairs, which carry no footprint)
        saved = [entry for entry in state.get("put_backs", []) if len(entry) == 4]
        self._put_backs = [(depth.copy(), footprint.copy(), r, c) for depth, footprint, r, c in saved]
        self.primitives.grasp_yaw = state["grasp_yaw"]
        self._obs = {k: v.copy() for k, v in state["obs"].items()}
        if "rotation_mask" not in self._obs:  # saved before PLACE rotations had a mask
            self._obs["rotation_mask"] = self._rotation_mask(bool(self._obs["holding"][0]))
        if "tried_actions" not in self._obs:  # saved before the env kept them
            self._obs["tried_actions"] = np.full(TRIED_HISTORY, -1, np.int64)
        if "put_back_mask" not in self._obs:  # saved before the env kept it
            self._obs["put_back_mask"] = np.zeros_like(self._obs["depth_heightmap"], bool)
        if "step_count" not in self._obs:  # saved before the env wrote it
            self._obs["step_count"] = np.array([self.steps], np.int64)
        self._update_action_mask(self._obs["rotation_mask"])
        outcome = self._no_outcome()
        return self._tensordict(outcome, done=False, terminated=False, truncated=False)

    def _set_simulation_state(self, sim: dict):
        """``task.set_state_dict(sim)``, but the robot's fixed root stays where this episode's reset
        put it: PhysX reads a root pose back a float rounding (1e-8 m) away from the one it was given,
        each set moves the base by that, and a GRASP's contacts grow it into millimetres. The robot
        gets only its saved joint positions and velocities."""
        robot = self.task.agent.robot
        articulations = dict(sim["articulations"])
        saved = torch.as_tensor(articulations.pop(robot.name)).reshape(1, -1)
        self.task.set_state_dict({**sim, "articulations": articulations})
        dof = robot.max_dof
        robot.set_qpos(saved[:, 13 : 13 + dof])
        robot.set_qvel(saved[:, 13 + dof : 13 + 2 * dof])

    # ------------------------------------------------------------------ helpers
    def _tensordict(self, outcome: dict, done: bool, terminated: bool, truncated: bool, reward=None):
        data = {k: torch.as_tensor(v) for k, v in self._obs.items()}
        for k, v in outcome.items():
            dtype = torch.bool if isinstance(v, (bool, np.bool_)) else torch.float32
            data[k] = torch.tensor([v], dtype=dtype)
        data.update(
            done=torch.tensor([done]),
            terminated=torch.tensor([terminated]),
            truncated=torch.tensor([truncated]),
            **self._privileged(),
        )
        if reward is not None:
            data["reward"] = torch.tensor([reward], dtype=torch.float32)
        return TensorDict(data, batch_size=[], device=self.device)

    def _no_outcome(self) -> dict:
        """The outcome keys of an observation that no primitive produced (after a reset or restore)."""
        distances = self.goal_distances()
        return dict(
            grasp_success=False,
            push_success=False,
            completed=False,
            motion_unreached=False,
            out_of_workspace=False,
            max_goal_error=float(distances.max(initial=0.0)),
            mean_goal_error=float(distances.mean()) if len(distances) else 0.0,
        )

    def _privileged(self) -> dict[str, torch.Tensor]:
        """The ``PRIVILEGED_KEYS`` of the current state."""
        n = len(self.scenario.objects)
        positions, goals = torch.zeros(MAX_OBJECTS, 3), torch.zeros(MAX_OBJECTS, 3)
        positions[:n] = torch.as_tensor(self.task.object_positions(), dtype=torch.float32)
        goals[:n] = torch.as_tensor(self.task.goal_positions, dtype=torch.float32)
        held = -1 if self.held_object is None else self.held_object
        colors = torch.zeros(MAX_OBJECTS, 3)
        colors[:n] = torch.tensor([obj.color for obj in self.scenario.objects], dtype=torch.float32).reshape(n, 3)
        return dict(
            object_colors=colors,
            object_positions=positions,
            goal_positions=goals,
            object_mask=torch.arange(MAX_OBJECTS) < n,
            held_object=torch.tensor([held], dtype=torch.int64),
        )

    def goal_distances(self) -> np.ndarray:
        """[N] distance of every object to its goal (privileged; for rewards and metrics)."""
        return goal_distances(self.task.object_positions(), self.task.goal_positions)

    def _lifted_object(self) -> int | None:
        z = self.task.object_positions()[:, 2]
        return int(np.argmax(z)) if len(z) and z.max() > 0.05 else None

    def max_height_near(self, depth_heightmap: np.ndarray, xy: np.ndarray, radius: float) -> float:
        """Highest heightmap value within ``radius`` of world point ``xy`` (0 outside the workspace)."""
        row, col = world_to_pixel(xy[0], xy[1], self.workspace)
        r = int(np.ceil(radius / self.workspace.resolution))
        p = self.workspace.pixels
        rows = np.arange(max(row - r, 0), min(row + r + 1, p))
        cols = np.arange(max(col - r, 0), min(col + r + 1, p))
        if len(rows) == 0 or len(cols) == 0:
            return 0.0
        patch = depth_heightmap[0][np.ix_(rows, cols)]
        rr, cc = np.meshgrid(rows - row, cols - col, indexing="ij")
        inside = rr**2 + cc**2 <= r * r
        return float(patch[inside].max(initial=0.0))

    def close(self, *, raise_if_closed: bool = True):
        self._gym.close()
        super().close(raise_if_closed=raise_if_closed)

"""Seeded scenarios: which objects, their goal arrangement and their initial arrangement.

Three kinds, as in the paper (Sec. IV):

* ``general``: N objects, random goal and random initial arrangement (as NeRP);
* ``swap``: 3 objects; objects 0 and 1 start on each other's goal positions, object 2 is random;
* ``clutter``: 5 objects; the initial arrangement is packed so that ``clutter_coefficient >= 2.0``.

Every pose is inside the workspace (with a margin for the gripper's fingers) and free of
interpenetration: objects are kept apart by their bounding circles in the table plane. A pose is a
row (x, y, z, roll, pitch, yaw): the object's origin (``objects.py``) in world metres and its
orientation as extrinsic x-y-z Euler angles, R = Rz(yaw) Ry(pitch) Rx(roll); generated objects stand
upright (roll = pitch = 0). The same ``(kind, num_objects, seed, shapes)`` always gives the same
scenario. A scene file (``scene_files.py``) gives a ``Scenario`` of kind 'scene'.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .objects import ObjectSpec, sample_objects
from .workspace import Workspace

SCENARIO_KINDS = ("general", "swap", "clutter")
FIXED_OBJECT_COUNTS = {"swap": 3, "clutter": 5}  # the paper's challenging tasks (Table II) have these counts


def check_object_count(kind: str, num_objects: int) -> None:
    """ValueError unless ``num_objects`` is what scenario ``kind`` allows (swap 3, clutter 5)."""
    required = FIXED_OBJECT_COUNTS.get(kind)
    if required is not None and num_objects != required:
        raise ValueError(f"scenario={kind!r} has exactly {required} objects, got num_objects={num_objects}")


MAX_OBJECTS = 10  # objects per scene the env supports (its privileged per-object keys have this length)
EDGE_MARGIN = 0.03  # free band between an object's bounding circle and the workspace edge (m)
GAP = 0.012  # minimum gap between bounding circles in spread-out arrangements (m)
CLUTTER_GAP = (0.001, 0.006)  # gap range between neighbours in a cluttered pile (m)
CLUTTER_THRESHOLD = 2.0
DROP_HEIGHT = 0.001  # objects are laid 1 mm above the table and settle onto it


@dataclass(frozen=True)
class Scenario:
    kind: str  # one of SCENARIO_KINDS, or 'scene' (from a scene file)
    seed: int
    objects: tuple[ObjectSpec, ...]
    goal_poses: np.ndarray  # [N, 6] (x, y, z, roll, pitch, yaw), dropped and settled before the episode
    initial_poses: np.ndarray  # [N, 6]
    name: str | None = None  # a scene file's name
    max_steps: int | None = None  # a scene file's own step limit (None: the env's)
    completion_threshold: float | None = None  # a scene file's own threshold (m; None: the env's)

    @property
    def num_objects(self) -> int:
        return len(self.objects)


def clutter_coefficient(xy, k: int = 2) -> float:
    """The paper's clutter coefficient c(O) of an arrangement (Sec. IV-D).

    ``c(O) = -log10( (1/n) * sum_i (y_i - yhat_i)^2 )`` where ``yhat_i`` is the k-nearest-neighbour
    regression of y from x, fitted on every *other* object (leave-one-out): the mean y of the k
    objects j != i whose x_j is closest to x_i (ties broken by index). Positions are in metres, so
    the paper's threshold c >= 2.0 is MSE <= 0.01 m^2. Default k = 2; k is capped at n - 1.

    Args:
        xy: [n, 2] object positions (n >= 2).
    """
    xy = np.asarray(xy, dtype=np.float64)
    if xy.ndim != 2 or xy.shape[1] != 2 or len(xy) < 2:
        raise ValueError(f"clutter_coefficient needs [n >= 2, 2] positions, got shape {xy.shape}")
    if k < 1:
        raise ValueError(f"k={k} must be >= 1")
    n = len(xy)
    k = min(k, n - 1)
    x, y = xy[:, 0], xy[:, 1]
    errors = np.empty(n)
    for i in range(n):
        others = np.delete(np.arange(n), i)
        nearest = others[np.argsort(np.abs(x[others] - x[i]), kind="stable")[:k]]
        errors[i] = y[i] - y[nearest].mean()
    mse = float(np.mean(errors**2))
    return float(-np.log10(max(mse, 1e-12)))


def circles_overlap(center, radius, centers, radii, gap: float) -> bool:
    if len(centers) == 0:
        return False
    d = np.linalg.norm(np.asarray(centers) - np.asarray(center), axis=1)
    return bool(np.any(d < np.asarray(radii) + radius + gap))


def _inside(center, radius, workspace: Workspace) -> bool:
    return bool(workspace.contains(center[0], center[1], margin=radius + EDGE_MARGIN))


def _sample_free_position(rng, radius, centers, radii, workspace: Workspace, gap=GAP, tries=500):
    lo = workspace.bounds[:, 0] + radius + EDGE_MARGIN
    hi = workspace.bounds[:, 1] - radius - EDGE_MARGIN
    for _ in range(tries):
        c = rng.uniform(lo, hi)
        if not circles_overlap(c, radius, centers, radii, gap):
            return c
    return None


def _random_arrangement(rng, radii, workspace: Workspace, fixed=None):
    """Random non-overlapping centres for every radius; ``fixed`` maps index -> preset centre."""
    fixed = fixed or {}
    centers = [None] * len(radii)
    for i, c in fixed.items():
        centers[i] = np.asarray(c)
    for i in range(len(radii)):
        if centers[i] is not None:
            continue
        placed = [j for j in range(len(radii)) if centers[j] is not None]
        c = _sample_free_position(rng, radii[i], [centers[j] for j in placed], [radii[j] for j in placed], workspace)
        if c is None:
            return None
        centers[i] = c
    return np.array(centers)


def _clutter_arrangement(rng, radii, workspace: Workspace, tries=200):
    """A pile: each object touches (within CLUTTER_GAP) an object already placed."""
    for _ in range(tries):
        order = rng.permutation(len(radii))
        centers = {order[0]: rng.uniform(workspace.bounds[:, 0] + 0.12, workspace.bounds[:, 1] - 0.12)}
        for i in order[1:]:
            for _ in range(100):
                j = list(centers)[rng.integers(len(centers))]
                angle = rng.uniform(0, 2 * np.pi)
                dist = radii[i] + radii[j] + rng.uniform(*CLUTTER_GAP)
                c = centers[j] + dist * np.array([np.cos(angle), np.sin(angle)])
                others = list(centers)
                if _inside(c, radii[i], workspace) and not circles_overlap(
                    c, radii[i], [centers[o] for o in others], [radii[o] for o in others], CLUTTER_GAP[0]
                ):
                    centers[i] = c
                    break
            else:
                break
        if len(centers) == len(radii):
            xy = np.array([centers[i] for i in range(len(radii))])
            if clutter_coefficient(xy) >= CLUTTER_THRESHOLD:
                return xy
    return None


def _poses(rng, xy) -> np.ndarray:
    n = len(xy)
    return np.c_[xy, np.full(n, DROP_HEIGHT), np.zeros((n, 2)), rng.uniform(-np.pi, np.pi, n)]


def make_scenario(
    kind: str = "general",
    num_objects: int = 5,
    seed: int = 0,
    shapes: str = "train",
    workspace: Workspace | None = None,
) -> Scenario:
    """Generate the scenario ``(kind, num_objects, seed)`` with objects from the ``shapes`` set."""
    workspace = workspace or Workspace()
    if kind not in SCENARIO_KINDS:
        raise ValueError(f"scenario={kind!r} is not a scenario kind; allowed: {', '.join(SCENARIO_KINDS)}")
    check_object_count(kind, num_objects)
    if not (isinstance(num_objects, (int, np.integer)) and 1 <= num_objects <= 10):
        raise ValueError(f"num_objects={num_objects!r} must be an integer in [1, 10]")
    rng = np.random.default_rng([int(seed), SCENARIO_KINDS.index(kind), int(num_objects)])
    for _ in range(100):
        objects = sample_objects(num_objects, rng, shapes)
        radii = np.array([o.footprint_radius for o in objects])
        goal = _random_arrangement(rng, radii, workspace)
        if goal is None:
            continue
        if kind == "general":
            initial = _random_arrangement(rng, radii, workspace)
        elif kind == "swap":
            initial = _random_arrangement(rng, radii, workspace, fixed={0: goal[1], 1: goal[0]})
        else:
            initial = _clutter_arrangement(rng, radii, workspace)
        if initial is None:
            continue
        if kind == "swap" and not (_inside(goal[1], radii[0], workspace) and _inside(goal[0], radii[1], workspace)):
            continue
        return Scenario(kind, int(seed), tuple(objects), _poses(rng, goal), _poses(rng, initial))
    raise RuntimeError(
        f"could not lay out {num_objects} objects for scenario={kind!r}, seed={seed}: "
        f"the workspace is too small for them"
    )

"""Scene files: fixed arrangements of built-in or mesh objects that anyone can replay exactly.

A scene file (YAML, or JSON with the same schema; ``docs/scenes.md``) lists its objects, each with an
initial and a goal pose::

    version: 1                        # the schema version
    max_steps: 60                     # optional; default: the env's (6 per object)
    completion_threshold: 0.05        # optional (m); default: the env's
    objects:
      - mesh: meshes/u_channel.obj    # relative to the scene file (OBJ, STL, PLY, GLB), or
        # family: cube                #   a built-in family, with
        # size: [0.04, 0.04, 0.04]    #   its dimensions (objects.FAMILY_DIMENSIONS), metres
        scale: 1.0                    # mesh units -> metres (optional)
        color: [0.31, 0.47, 0.65]     # RGB in [0, 1] (optional)
        mass: 0.05                    # kg (optional; default: density 1000 kg/m^3)
        friction: 1.0                 # static friction coefficient (optional)
        initial: {position: [0.02, -0.11, 0.026], euler: [1.57, 0.70, 3.14]}
        goal:    {position: [0.10, 0.05, 0.026], euler: [0.0, 0.0, 0.5]}

Positions are the object's origin (a mesh's bounding-box centre; a family's bottom-centre) in world
metres, the table top at z = 0 and the workspace centred at (0, 0); ``euler`` is (roll, pitch, yaw)
in radians, extrinsic x-y-z (default 0). Objects are dropped from these poses and settled by physics
before the episode starts. ``load_scene`` checks everything before anything is simulated and raises
``SceneError`` naming the file, the object and the problem; ``scene_document`` / ``save_scene``
write any ``Scenario`` (e.g. a seeded one) as a file that reproduces it.
"""

from __future__ import annotations

import functools
import json
import os
from pathlib import Path

import numpy as np
import yaml

from .objects import FAMILIES, FAMILY_DIMENSIONS, Mesh, ObjectSpec, _random_color, family_object, world_points
from .scenarios import MAX_OBJECTS, Scenario
from .workspace import Workspace

SCENE_VERSION = 1
SCENE_SUFFIXES = (".yaml", ".yml", ".json")
MESH_SUFFIXES = (".obj", ".stl", ".ply", ".glb")
PENETRATION_TOLERANCE = 0.002  # objects may overlap this much (m) where their poses are not exactly at rest
TOP_KEYS = {"version", "max_steps", "completion_threshold", "objects"}
OBJECT_KEYS = {"mesh", "family", "size", "scale", "color", "mass", "friction", "initial", "goal"}
POSE_KEYS = {"position", "euler"}


class SceneError(ValueError):
    """A scene file that cannot be used; the message names the file, the object and the problem."""


def scene_paths(paths) -> list[Path]:
    """Scene files from ``paths``: files, or directories (their ``*.yaml|*.yml|*.json``, sorted)."""
    found = []
    for path in [Path(p) for p in ([paths] if isinstance(paths, (str, Path)) else paths)]:
        if path.is_dir():
            inside = sorted(p for p in path.iterdir() if p.suffix.lower() in SCENE_SUFFIXES)
            if not inside:
                raise SceneError(f"scene directory {str(path)!r} has no {'/'.join(SCENE_SUFFIXES)} files")
            found += inside
        elif path.is_file():
            if path.suffix.lower() not in SCENE_SUFFIXES:
                raise SceneError(f"scene file {str(path)!r} must end in {', '.join(SCENE_SUFFIXES)}")
            found.append(path)
        else:
            raise SceneError(f"scene file {str(path)!r} does not exist")
    return [p.resolve() for p in found]


def load_scene(path, seed: int = 0, workspace: Workspace | None = None) -> Scenario:
    """The ``Scenario`` of scene file ``path`` (kind 'scene', its ``name`` the file's stem), with
    ``seed`` as its scenario seed. Raises ``SceneError`` if the file cannot be used."""
    from dataclasses import replace

    path = Path(path).resolve()
    try:
        stamp = path.stat().st_mtime_ns
    except OSError:
        raise SceneError(f"scene file {str(path)!r} does not exist") from None
    return replace(_load(str(path), stamp, workspace or Workspace()), seed=int(seed))


@functools.lru_cache(maxsize=64)
def _load(path: str, stamp: int, workspace: Workspace) -> Scenario:
    name = Path(path).name
    try:
        text = Path(path).read_text()
        document = json.loads(text) if path.lower().endswith(".json") else yaml.safe_load(text)
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, yaml.YAMLError) as error:
        raise SceneError(f"{name}: not a readable scene file ({error})") from None
    if not isinstance(document, dict):
        raise SceneError(f"{name}: a scene file is a mapping with keys {sorted(TOP_KEYS)}")
    _check_keys(document, TOP_KEYS, name)
    if document.get("version") != SCENE_VERSION:
        raise SceneError(f"{name}: version={document.get('version')!r}; this library reads version {SCENE_VERSION}")
    max_steps = document.get("max_steps")
    if max_steps is not None and (isinstance(max_steps, bool) or not isinstance(max_steps, int) or max_steps < 1):
        raise SceneError(f"{name}: max_steps={max_steps!r} must be a positive integer")
    threshold = document.get("completion_threshold")
    if threshold is not None:
        threshold = _number(threshold, f"{name}: completion_threshold", positive=True)
    entries = document.get("objects")
    if not isinstance(entries, list) or not entries:
        raise SceneError(f"{name}: objects must be a non-empty list")
    if len(entries) > MAX_OBJECTS:
        raise SceneError(f"{name}: {len(entries)} objects, more than the env supports ({MAX_OBJECTS})")
    objects, initial, goal = [], [], []
    for i, entry in enumerate(entries):
        where = f"{name}: object {i}"
        if not isinstance(entry, dict):
            raise SceneError(f"{where} must be a mapping with keys {sorted(OBJECT_KEYS)}")
        _check_keys(entry, OBJECT_KEYS, where)
        objects.append(_object(entry, Path(path).parent, i, where))
        initial.append(_pose(entry.get("initial"), f"{where} initial"))
        goal.append(_pose(entry.get("goal"), f"{where} goal"))
    initial, goal = np.array(initial), np.array(goal)
    for poses, which in ((initial, "initial"), (goal, "goal")):
        _check_arrangement(objects, poses, workspace, f"{name}", which)
    return Scenario(
        "scene",
        0,
        tuple(objects),
        goal,
        initial,
        name=Path(path).stem,
        max_steps=max_steps,
        completion_threshold=threshold,
    )


def _check_keys(mapping: dict, allowed: set, where: str):
    unknown = sorted(set(mapping) - allowed, key=str)
    if unknown:
        raise SceneError(f"{where}: unknown key(s) {unknown}; allowed: {sorted(allowed)}")


def _number(value, where: str, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value):
        raise SceneError(f"{where}={value!r} must be a number")
    if positive and value <= 0:
        raise SceneError(f"{where}={value!r} must be > 0")
    return float(value)


def _vector(value, length: int, where: str) -> list[float]:
    if not isinstance(value, (list, tuple)) or len(value) != length:
        raise SceneError(f"{where}={value!r} must be a list of {length} numbers")
    return [_number(v, where) for v in value]


def _object(entry: dict, folder: Path, index: int, where: str) -> ObjectSpec:
    if ("mesh" in entry) == ("family" in entry):
        raise SceneError(f"{where}: give exactly one of 'mesh' (a file) or 'family' (one of {', '.join(FAMILIES)})")
    color = entry.get("color")
    if color is None:
        color = _random_color(np.random.default_rng([index, 7]))
    color = _vector(color, 3, f"{where} color")
    if not all(0 <= c <= 1 for c in color):
        raise SceneError(f"{where}: color={color} must be RGB in [0, 1]")
    mass = None if entry.get("mass") is None else _number(entry["mass"], f"{where} mass", positive=True)
    friction = None if entry.get("friction") is None else _number(entry["friction"], f"{where} friction", positive=True)
    if "family" in entry:
        spec = _family_object(entry, color, where)
        return ObjectSpec(spec.family, spec.parts, spec.color, spec.size, mass, friction)
    return ObjectSpec("mesh", (_mesh_part(entry, folder, where),), tuple(color), (), mass, friction)


def _family_object(entry: dict, color, where: str) -> ObjectSpec:
    """A built-in family's object of the entry's size (metres)."""
    family = entry["family"]
    if family not in FAMILY_DIMENSIONS:
        raise SceneError(f"{where}: family={family!r}; allowed: {', '.join(FAMILIES)}")
    if "scale" in entry:
        raise SceneError(f"{where}: 'scale' is for meshes; a family object's size is in metres")
    if "size" not in entry:
        raise SceneError(f"{where}: a {family} needs size: {list(FAMILY_DIMENSIONS[family])} (metres)")
    size = entry["size"]
    if not isinstance(size, list) or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in size):
        raise SceneError(f"{where}: size={size!r} must be a list of numbers, {list(FAMILY_DIMENSIONS[family])}")
    try:
        return family_object(family, size, color)
    except ValueError as error:
        raise SceneError(f"{where}: {error}") from None


def _mesh_part(entry: dict, folder: Path, where: str) -> Mesh:
    """The entry's mesh file (relative to the scene file's folder), scaled, read and checked once."""
    if "size" in entry:
        raise SceneError(f"{where}: 'size' is for families; a mesh has its file's size times 'scale'")
    mesh_path = entry["mesh"]
    if not isinstance(mesh_path, str):
        raise SceneError(f"{where}: mesh={mesh_path!r} must be a file path")
    file = (folder / mesh_path).resolve()
    if file.suffix.lower() not in MESH_SUFFIXES:
        raise SceneError(f"{where}: mesh {mesh_path!r} must be one of {', '.join(MESH_SUFFIXES)}")
    if not file.is_file():
        raise SceneError(f"{where}: mesh {mesh_path!r} does not exist (looked for {file})")
    scale = _number(entry.get("scale", 1.0), f"{where} scale", positive=True)
    part = Mesh(str(file), scale)
    try:
        part.geometry()
    except ValueError as error:
        raise SceneError(f"{where}: {error}") from None
    return part


def _pose(pose, where: str) -> list[float]:
    if not isinstance(pose, dict) or "position" not in pose:
        raise SceneError(f"{where}: needs a pose {{position: [x, y, z], euler: [roll, pitch, yaw]}}")
    _check_keys(pose, POSE_KEYS, where)
    return _vector(pose["position"], 3, f"{where} position") + _vector(
        pose.get("euler", [0.0, 0.0, 0.0]), 3, f"{where} euler"
    )


def world_pieces(spec: ObjectSpec, pose) -> list[np.ndarray]:
    """The object's convex collision pieces at ``pose`` (x, y, z, roll, pitch, yaw), world vertices."""
    from .task import euler_quaternion

    quaternion = euler_quaternion(np.asarray(pose[3:6])[None])[0]
    return [world_points(piece, pose[:3], quaternion) for piece in spec.convex_parts()]


def _check_arrangement(objects, poses, workspace: Workspace, name: str, which: str):
    pieces = [world_pieces(spec, pose) for spec, pose in zip(objects, poses)]
    for i, (pose, parts) in enumerate(zip(poses, pieces)):
        if not workspace.contains(pose[0], pose[1]):
            (lo_x, hi_x), (lo_y, hi_y) = workspace.bounds
            raise SceneError(
                f"{name}: object {i} {which} position ({pose[0]:.3f}, {pose[1]:.3f}) is outside the workspace "
                f"x in [{lo_x:.3f}, {hi_x:.3f}], y in [{lo_y:.3f}, {hi_y:.3f}] (m)"
            )
        lowest = min(float(p[:, 2].min()) for p in parts)
        if lowest < -PENETRATION_TOLERANCE:
            raise SceneError(
                f"{name}: object {i} {which} pose reaches {100 * -lowest:.1f} cm below the table top (z = 0): "
                f"raise its position's z"
            )
    for i in range(len(objects)):
        for j in range(i + 1, len(objects)):
            depth = max(overlap_depth(a, b) for a in pieces[i] for b in pieces[j])
            if depth > PENETRATION_TOLERANCE:
                raise SceneError(
                    f"{name}: objects {i} and {j} interpenetrate by {1000 * depth:.1f} mm in their {which} poses "
                    f"(at most {1000 * PENETRATION_TOLERANCE:.0f} mm allowed)"
                )


def overlap_depth(a: np.ndarray, b: np.ndarray) -> float:
    """How deep convex hulls ``a`` and ``b`` (vertices [V, 3]) overlap (m): the radius of the largest
    ball inside both, times two (0 when they are apart)."""
    from scipy.optimize import linprog
    from scipy.spatial import ConvexHull

    if np.any(a.min(0) > b.max(0)) or np.any(b.min(0) > a.max(0)):
        return 0.0
    halfspaces = np.vstack([ConvexHull(a).equations, ConvexHull(b).equations])  # n . x + d <= 0, |n| = 1
    # maximise r: n . x + d + r <= 0 for every face of both hulls
    cost = np.array([0.0, 0.0, 0.0, -1.0])
    bounds = [(None, None)] * 3 + [(0, None)]
    result = linprog(
        cost, A_ub=np.c_[halfspaces[:, :3], np.ones(len(halfspaces))], b_ub=-halfspaces[:, 3], bounds=bounds
    )
    return 2 * float(result.x[3]) if result.status == 0 else 0.0


def scene_document(scenario: Scenario, folder=None) -> dict:
    """A scene file's content (``load_scene``'s schema) that reproduces ``scenario``: the same objects
    dropped from the same poses (micrometre and microradian precision). Mesh paths are written
    relative to ``folder`` (the file's directory), or absolute."""

    def pose(row):
        return {"position": [round(float(v), 6) for v in row[:3]], "euler": [round(float(v), 6) for v in row[3:6]]}

    objects = []
    for spec, initial, goal in zip(scenario.objects, scenario.initial_poses, scenario.goal_poses):
        if spec.family == "mesh":
            mesh = spec.parts[0].path if folder is None else os.path.relpath(spec.parts[0].path, Path(folder).resolve())
            entry = {"mesh": mesh, "scale": spec.parts[0].scale}
        else:
            entry = {"family": spec.family, "size": [round(float(v), 6) for v in spec.size]}
        entry["color"] = [round(float(c), 4) for c in spec.color]
        for key in ("mass", "friction"):
            if getattr(spec, key) is not None:
                entry[key] = getattr(spec, key)
        entry.update(initial=pose(initial), goal=pose(goal))
        objects.append(entry)
    document = {"version": SCENE_VERSION}
    if scenario.max_steps is not None:
        document["max_steps"] = scenario.max_steps
    if scenario.completion_threshold is not None:
        document["completion_threshold"] = scenario.completion_threshold
    document["objects"] = objects
    return document


def save_scene(scenario: Scenario, path) -> Path:
    """Write ``scene_document(scenario)`` to ``path`` (.json as JSON, else YAML); returns the path."""
    path = Path(path)
    if path.suffix.lower() not in SCENE_SUFFIXES:
        raise SceneError(f"scene file {str(path)!r} must end in {', '.join(SCENE_SUFFIXES)}")
    document = scene_document(scenario, folder=path.parent)
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix.lower() == ".json":
        path.write_text(json.dumps(document, indent=2) + "\n")
    else:
        path.write_text(yaml.safe_dump(document, sort_keys=False, default_flow_style=None))
    return path

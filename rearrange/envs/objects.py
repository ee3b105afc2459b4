"""Object shape families: random sizes a parallel-jaw gripper can hold, random colours.

Every object is a rigid body made of boxes, cylinders and convex prisms, described in its own frame:
the origin is the centre of its footprint's bounding box at the bottom face (so an object resting on
the table at pose (x, y, 0, yaw) has its origin at (x, y, 0)). The object's *position* used for goal
errors and completion is that origin.

``TRAIN_FAMILIES`` and ``TEST_FAMILIES`` are a fixed split: the paper evaluates on shapes unseen in
training. Each object also carries a *grasp hint* (a point and a closing axis in its frame) that only
the privileged oracle reads; the learned policy never sees it.
"""

from __future__ import annotations

import hashlib
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

TRAIN_FAMILIES = ("cube", "cuboid", "cylinder", "triangular_prism", "arch", "l_block")
TEST_FAMILIES = ("half_cylinder", "cross", "t_block", "hexagonal_prism")
FAMILIES = TRAIN_FAMILIES + TEST_FAMILIES
SHAPE_SETS = {"train": TRAIN_FAMILIES, "test": TEST_FAMILIES, "all": FAMILIES}


@dataclass(frozen=True)
class Box:
    center: tuple[float, float, float]
    half_size: tuple[float, float, float]


@dataclass(frozen=True)
class Cylinder:
    """Vertical cylinder (axis along local z)."""

    center: tuple[float, float, float]
    radius: float
    half_height: float


@dataclass(frozen=True)
class Prism:
    """A convex polygon (xy, counter-clockwise) extruded along ``axis`` ('z': standing; 'x': lying,
    polygon given in (y, z))."""

    polygon: tuple[tuple[float, float], ...]
    length: float
    axis: str = "z"

    def vertices(self) -> np.ndarray:
        poly = np.asarray(self.polygon, dtype=np.float64)
        n = len(poly)
        if self.axis == "z":
            lo = np.c_[poly, np.zeros(n)]
            hi = np.c_[poly, np.full(n, self.length)]
        else:  # lying along x: polygon in (y, z), extruded over x in [-L/2, L/2]
            lo = np.c_[np.full(n, -self.length / 2), poly]
            hi = np.c_[np.full(n, self.length / 2), poly]
        return np.vstack([lo, hi])


Part = Box | Cylinder | Prism


@dataclass(frozen=True)
class ObjectSpec:
    """One object: its family, parts (in the object frame), colour and privileged grasp hint."""

    family: str
    parts: tuple[Part, ...]
    color: tuple[float, float, float]
    grasp_point: tuple[float, float]  # object frame (x, y) where the oracle grasps
    grasp_axis: float | None  # closing-axis angle in the object frame (rad); None: any angle works
    grasp_width: float  # object width across the jaws at the grasp point (m)
    footprint_radius: float = field(init=False)
    height: float = field(init=False)

    def __post_init__(self):
        pts = np.vstack([_part_points(p) for p in self.parts])
        object.__setattr__(self, "footprint_radius", float(np.max(np.linalg.norm(pts[:, :2], axis=1))))
        object.__setattr__(self, "height", float(pts[:, 2].max()))


def _part_points(part: Part) -> np.ndarray:
    if isinstance(part, Box):
        c, h = np.asarray(part.center), np.asarray(part.half_size)
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        return c + signs * h
    if isinstance(part, Cylinder):
        a = np.linspace(0, 2 * np.pi, 16, endpoint=False)
        ring = np.c_[part.radius * np.cos(a), part.radius * np.sin(a)]
        c = np.asarray(part.center)
        return np.vstack(
            [
                np.c_[ring + c[:2], np.full(16, c[2] - part.half_height)],
                np.c_[ring + c[:2], np.full(16, c[2] + part.half_height)],
            ]
        )
    return part.vertices()


def _random_color(rng: np.random.Generator) -> tuple[float, float, float]:
    # Saturated, bright colours stand out against the grey table, as in the paper's scenes.
    h, s, v = rng.uniform(0, 1), rng.uniform(0.55, 1.0), rng.uniform(0.55, 1.0)
    i = int(h * 6) % 6
    f = h * 6 - int(h * 6)
    p, q, t = v * (1 - s), v * (1 - f * s), v * (1 - (1 - f) * s)
    return tuple(float(c) for c in [(v, t, p), (q, v, p), (p, v, t), (p, q, v), (t, p, v), (v, p, q)][i])


def _regular_polygon(n: int, radius: float, phase: float = 0.0):
    a = phase + np.arange(n) * 2 * np.pi / n
    return tuple((float(radius * np.cos(t)), float(radius * np.sin(t))) for t in a)


def sample_object(family: str, rng: np.random.Generator) -> ObjectSpec:
    """Draw one object of ``family`` with random size and colour. Every size keeps the width across
    the oracle's grasp axis between 2 and 6.5 cm, inside a parallel-jaw gripper's 8 cm stroke."""
    u = rng.uniform
    color = _random_color(rng)
    if family == "cube":
        s = u(0.035, 0.05)
        return ObjectSpec(family, (Box((0, 0, s / 2), (s / 2,) * 3),), color, (0, 0), 0.0, s)
    if family == "cuboid":
        a, b, h = u(0.05, 0.075), u(0.03, 0.042), u(0.03, 0.05)
        return ObjectSpec(family, (Box((0, 0, h / 2), (a / 2, b / 2, h / 2)),), color, (0, 0), math.pi / 2, b)
    if family == "cylinder":
        r, h = u(0.017, 0.025), u(0.035, 0.06)
        return ObjectSpec(family, (Cylinder((0, 0, h / 2), r, h / 2),), color, (0, 0), None, 2 * r)
    if family == "triangular_prism":  # a roof lying on its rectangular face, ridge along x
        length, base, h = u(0.04, 0.06), u(0.035, 0.05), u(0.025, 0.04)
        tri = ((-base / 2, 0.0), (base / 2, 0.0), (0.0, h))
        return ObjectSpec(family, (Prism(tri, length, axis="x"),), color, (0, 0), 0.0, length)
    if family == "half_cylinder":  # lying on its flat face, axis along x
        length, r = u(0.04, 0.06), u(0.018, 0.025)
        arc = tuple((float(r * np.cos(t)), float(r * np.sin(t))) for t in np.linspace(0, np.pi, 12))
        return ObjectSpec(family, (Prism(arc, length, axis="x"),), color, (0, 0), 0.0, length)
    if family == "hexagonal_prism":
        r, h = u(0.018, 0.025), u(0.035, 0.055)
        return ObjectSpec(family, (Prism(_regular_polygon(6, r), h),), color, (0, 0), 0.0, 2 * r)
    if family == "arch":  # two legs and a lintel, spanning x; grasped across the legs' outer faces
        length, depth, h = u(0.045, 0.06), u(0.025, 0.035), u(0.035, 0.05)
        leg, top = u(0.012, 0.016), 0.012
        parts = (
            Box((-(length - leg) / 2, 0, h / 2), (leg / 2, depth / 2, h / 2)),
            Box(((length - leg) / 2, 0, h / 2), (leg / 2, depth / 2, h / 2)),
            Box((0, 0, h - top / 2), (length / 2 - leg, depth / 2, top / 2)),
        )
        return ObjectSpec(family, parts, color, (0, 0), 0.0, length)
    if family == "l_block":  # arm along x (grasped across its width) and arm along +y at its end
        a, b, w, h = u(0.058, 0.07), u(0.035, 0.05), u(0.02, 0.025), u(0.025, 0.045)
        # footprint bbox: x in [-a/2, a/2], y in [-(b)/2, b/2]; arm1 at the bottom edge
        y0 = -b / 2
        parts = (
            Box((0, y0 + w / 2, h / 2), (a / 2, w / 2, h / 2)),
            Box((a / 2 - w / 2, y0 + w + (b - w) / 2, h / 2), (w / 2, (b - w) / 2, h / 2)),
        )
        return ObjectSpec(family, parts, color, (-a / 2 + (a - w) / 2, y0 + w / 2), math.pi / 2, w)
    if family == "cross":  # plus sign; grasped across one bar's length (its end faces)
        a, w, h = u(0.045, 0.06), u(0.018, 0.025), u(0.025, 0.045)
        parts = (Box((0, 0, h / 2), (a / 2, w / 2, h / 2)), Box((0, 0, h / 2), (w / 2, a / 2, h / 2)))
        return ObjectSpec(family, parts, color, (0, 0), 0.0, a)
    if family == "t_block":  # bar along x at +y, stem along -y; grasped across the bar's length
        a, b, w, h = u(0.05, 0.06), u(0.03, 0.045), u(0.018, 0.025), u(0.025, 0.045)
        y_bar = b / 2 - w / 2
        parts = (
            Box((0, y_bar, h / 2), (a / 2, w / 2, h / 2)),
            Box((0, y_bar - w / 2 - (b - w) / 2, h / 2), (w / 2, (b - w) / 2, h / 2)),
        )
        return ObjectSpec(family, parts, color, (0, y_bar), 0.0, a)
    raise ValueError(f"unknown shape family {family!r}; allowed: {', '.join(FAMILIES)}")


def sample_objects(n: int, rng: np.random.Generator, shapes: str = "train") -> list[ObjectSpec]:
    """``n`` objects with families drawn uniformly from ``shapes``: a set ('train', 'test', 'all')
    or a single family name (e.g. 'cube')."""
    if shapes in SHAPE_SETS:
        families = SHAPE_SETS[shapes]
    elif shapes in FAMILIES:
        families = (shapes,)
    else:
        raise ValueError(
            f"shapes={shapes!r} is neither a shape set ({', '.join(SHAPE_SETS)}) nor a family ({', '.join(FAMILIES)})"
        )
    return [sample_object(families[rng.integers(len(families))], rng) for _ in range(n)]


# --------------------------------------------------------------------------------------------- #
# Building the objects in a ManiSkill scene
# --------------------------------------------------------------------------------------------- #


def _mesh_cache_dir() -> Path:
    root = Path(os.environ.get("REARRANGE_CACHE", Path.home() / ".cache" / "rearrange")) / "meshes"
    root.mkdir(parents=True, exist_ok=True)
    return root


def prism_mesh_file(prism: Prism) -> str:
    """Write the prism as a flat-shaded OBJ (once; the name is a hash of its geometry)."""
    verts = prism.vertices()
    key = hashlib.sha1(np.round(verts, 6).tobytes()).hexdigest()[:16]
    path = _mesh_cache_dir() / f"prism_{key}.obj"
    if path.exists():
        return str(path)
    n = len(prism.polygon)
    centroid = verts.mean(axis=0)
    faces = [list(range(n))[::-1], list(range(n, 2 * n))]  # the two caps
    faces += [[i, (i + 1) % n, n + (i + 1) % n, n + i] for i in range(n)]
    lines = [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in verts]
    for face in faces:
        # orient every face outward (the caps' winding depends on the extrusion axis)
        p = verts[face]
        normal = np.cross(p[1] - p[0], p[2] - p[0])
        if np.dot(normal, p.mean(axis=0) - centroid) < 0:
            face = face[::-1]
        for k in range(1, len(face) - 1):
            lines.append(f"f {face[0] + 1} {face[k] + 1} {face[k + 1] + 1}")
    tmp = path.with_suffix(f".{os.getpid()}.tmp")
    tmp.write_text("\n".join(lines) + "\n")
    os.replace(tmp, path)  # atomic: parallel workers never read half a file
    return str(path)


def build_object(scene, spec: ObjectSpec, name: str, physical_material, initial_pose):
    """Build ``spec`` as a dynamic actor in a ManiSkill scene."""
    import sapien

    builder = scene.create_actor_builder()
    material = sapien.render.RenderMaterial(base_color=[*spec.color, 1.0], roughness=0.6)
    # SAPIEN's cylinders lie along x; this turns them upright.
    upright = sapien.Pose(q=[math.cos(math.pi / 4), 0, -math.sin(math.pi / 4), 0])
    for part in spec.parts:
        if isinstance(part, Box):
            pose = sapien.Pose(p=list(part.center))
            builder.add_box_collision(pose, part.half_size, material=physical_material)
            builder.add_box_visual(pose, part.half_size, material=material)
        elif isinstance(part, Cylinder):
            pose = sapien.Pose(p=list(part.center), q=upright.q)
            builder.add_cylinder_collision(pose, part.radius, part.half_height, material=physical_material)
            builder.add_cylinder_visual(pose, part.radius, part.half_height, material=material)
        else:
            path = prism_mesh_file(part)
            builder.add_convex_collision_from_file(path, material=physical_material)
            builder.add_visual_from_file(path, material=material)
    builder.initial_pose = initial_pose
    return builder.build(name=name)

"""Objects: thirteen built-in shape families (random sizes a parallel-jaw gripper can hold, random
colours) and meshes from files.

Every object is a rigid body described in its own frame. A built-in family is made of boxes,
cylinders and convex prisms; its origin is the centre of its footprint's bounding box at the bottom
face (so an object resting on the table at pose (x, y, 0, yaw) has its origin at (x, y, 0)). A mesh
object (``Mesh``: OBJ, STL, PLY, GLB) has its origin at the centre of its bounding box; it looks like
its file, and collides as a convex decomposition of it (CoACD, cached on disk by the file's hash), so
that an L-shaped or hollow object does not collide as its convex hull. The object's *position* used
for goal errors and completion is its origin.

``TRAIN_FAMILIES``, ``TEST_FAMILIES`` and ``DEV_FAMILIES`` are a fixed split: the paper evaluates
on shapes unseen in training (the test families, for reported results only); the development
families are unseen too, and are where levers and settings are chosen. Nothing here tells the oracle how to grasp an object: it plans from the geometry
(``ObjectSpec.surface_points``) and the simulator's poses.
"""

from __future__ import annotations

import functools
import hashlib
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .cache import cache_dir, write_folder_once, write_once

TRAIN_FAMILIES = ("cube", "cuboid", "cylinder", "triangular_prism", "arch", "l_block")
TEST_FAMILIES = ("half_cylinder", "cross", "t_block", "hexagonal_prism")
# the development split: shapes for choosing levers and settings, neither trained on nor reported
DEV_FAMILIES = ("pentagonal_prism", "u_block", "z_block")
FAMILIES = TRAIN_FAMILIES + TEST_FAMILIES + DEV_FAMILIES
SHAPE_SETS = {"train": TRAIN_FAMILIES, "test": TEST_FAMILIES, "dev": DEV_FAMILIES, "all": FAMILIES}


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


MAX_MESH_BYTES = 50 * 2**20
"""A mesh file larger than this is refused before it is read: a scene file someone sent may name any
file, and a tabletop object's mesh needs far less."""
MAX_MESH_TRIANGLES = 500_000
"""A mesh of more triangles is refused before its collision shape is built."""


@dataclass(frozen=True)
class Mesh:
    """A mesh file (OBJ, STL, PLY, GLB: what ``trimesh`` reads), scaled by ``scale`` (file units ->
    metres) and centred on its bounding box's centre."""

    path: str  # absolute
    scale: float = 1.0

    def geometry(self):
        """The scaled, centred ``trimesh.Trimesh`` (read once per file, size and modification time)."""
        stat = os.stat(self.path)
        if stat.st_size > MAX_MESH_BYTES:
            raise ValueError(
                f"mesh {self.path!r} is {stat.st_size / 2**20:.0f} MB, more than the {MAX_MESH_BYTES // 2**20} MB "
                "a tabletop object's mesh may have (rearrange.envs.objects.MAX_MESH_BYTES): not read"
            )
        return _load_mesh(self.path, float(self.scale), stat.st_size, stat.st_mtime_ns)


Part = Box | Cylinder | Prism | Mesh

DEFAULT_DENSITY = 1000.0  # kg / m^3 (solid plastic or wood): a 4 cm cube weighs 64 g
DEFAULT_FRICTION = (1.0, 0.9)  # static, dynamic: rubber-like, so that the gripper's pads hold


@dataclass(frozen=True)
class ObjectSpec:
    """One object: its family (a built-in one, or 'mesh'), parts in the object frame, colour, the
    family's dimensions ``size`` (``FAMILY_DIMENSIONS``; empty for a mesh) and optional physical
    properties (None: ``DEFAULT_DENSITY``, ``DEFAULT_FRICTION``)."""

    family: str
    parts: tuple[Part, ...]
    color: tuple[float, float, float]
    size: tuple[float, ...] = ()
    mass: float | None = None  # kg
    friction: float | None = None  # static friction coefficient (the dynamic one is 0.9 of it)
    footprint_radius: float = field(init=False)
    height: float = field(init=False)

    def __post_init__(self):
        pts = np.vstack([_part_points(p) for p in self.parts])
        object.__setattr__(self, "footprint_radius", float(np.max(np.linalg.norm(pts[:, :2], axis=1))))
        object.__setattr__(self, "height", float(pts[:, 2].max()))

    def surface_points(self, count: int = 600) -> np.ndarray:
        """[M, 3] points on the object's surface in its frame (its vertices and ``count`` samples spread
        evenly over its parts, the same every call): the geometry the oracle plans grasps from."""
        return _surface_points(self, count)

    def convex_parts(self) -> list[np.ndarray]:
        """The vertices [V, 3] of each convex piece the object collides as, in its frame."""
        pieces = []
        for part in self.parts:
            if isinstance(part, Mesh):
                pieces += [np.asarray(p.vertices) for p in convex_decomposition(part)]
            else:
                pieces.append(np.asarray(_part_mesh(part).vertices))
        return pieces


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
    if isinstance(part, Mesh):
        return np.asarray(part.geometry().vertices)
    return part.vertices()


def world_points(points: np.ndarray, position, quaternion) -> np.ndarray:
    """[M, 3] object-frame ``points`` moved to the pose (``position`` [3], wxyz ``quaternion`` [4])."""
    import torch
    from mani_skill.utils.geometry import rotation_conversions

    rotation = rotation_conversions.quaternion_to_matrix(torch.as_tensor(np.asarray(quaternion, np.float64))).numpy()
    return np.asarray(points) @ rotation.T + np.asarray(position)


def _part_mesh(part: Part):
    """A part as a ``trimesh.Trimesh`` in the object frame."""
    import trimesh

    if isinstance(part, Box):
        return trimesh.creation.box(extents=2 * np.asarray(part.half_size), transform=_translation(part.center))
    if isinstance(part, Cylinder):
        return trimesh.creation.cylinder(
            radius=part.radius, height=2 * part.half_height, sections=24, transform=_translation(part.center)
        )
    if isinstance(part, Mesh):
        return part.geometry()
    return trimesh.convex.convex_hull(part.vertices())


def _translation(offset) -> np.ndarray:
    matrix = np.eye(4)
    matrix[:3, 3] = offset
    return matrix


@functools.lru_cache(maxsize=256)
def _surface_points(spec: ObjectSpec, count: int) -> np.ndarray:
    import trimesh

    meshes = [_part_mesh(p) for p in spec.parts]
    areas = np.array([m.area for m in meshes])
    points = [np.asarray(m.vertices) for m in meshes]
    for mesh, area in zip(meshes, areas):
        n = max(int(round(count * area / areas.sum())), 8)
        points.append(trimesh.sample.sample_surface_even(mesh, n, seed=0)[0])
    return np.vstack(points)


@functools.lru_cache(maxsize=256)
def _load_mesh(path: str, scale: float, size: int, mtime_ns: int):
    import trimesh

    try:
        mesh = trimesh.load(path, force="mesh")
    except Exception as error:  # trimesh raises many kinds for unreadable files
        raise ValueError(f"mesh {path!r} could not be read: {error}") from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise ValueError(f"mesh {path!r} has no triangles")
    if len(mesh.faces) > MAX_MESH_TRIANGLES:
        raise ValueError(
            f"mesh {path!r} has {len(mesh.faces)} triangles, more than the {MAX_MESH_TRIANGLES} allowed "
            "(rearrange.envs.objects.MAX_MESH_TRIANGLES)"
        )
    mesh = mesh.copy()
    mesh.apply_scale(scale)
    centre = mesh.bounds.mean(axis=0)
    mesh.apply_translation(-centre)
    mesh.metadata["file_centre"] = centre  # where the file's own origin sits: the visual is moved by it
    return mesh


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


# The dimensions (m) that make one object of each family, in the order a scene file's ``size`` lists
# them (docs/scenes.md); ``sample_object`` draws them, ``family_object`` builds from them.
FAMILY_DIMENSIONS = {
    "cube": ("x", "y", "z"),
    "cuboid": ("x", "y", "z"),
    "cylinder": ("radius", "height"),
    "triangular_prism": ("length", "base", "height"),
    "half_cylinder": ("length", "radius"),
    "hexagonal_prism": ("radius", "height"),
    "arch": ("length", "depth", "height", "leg"),
    "l_block": ("length", "width_y", "arm", "height"),
    "cross": ("length", "width", "height"),
    "t_block": ("length", "stem", "width", "height"),
    "pentagonal_prism": ("radius", "height"),
    "u_block": ("length", "depth", "arm", "height"),
    "z_block": ("length", "width", "height"),
}


# The range (m) each dimension is drawn from, in ``FAMILY_DIMENSIONS`` order; a cube draws one side.
# Every size keeps the width across the family's natural grasp between 2 and 6.5 cm, inside a
# parallel-jaw gripper's 8 cm stroke.
DIMENSION_RANGES = {
    "cube": ((0.035, 0.05),),
    "cuboid": ((0.05, 0.075), (0.03, 0.042), (0.03, 0.05)),
    "cylinder": ((0.017, 0.025), (0.035, 0.06)),
    "triangular_prism": ((0.04, 0.06), (0.035, 0.05), (0.025, 0.04)),
    "half_cylinder": ((0.04, 0.06), (0.018, 0.025)),
    "hexagonal_prism": ((0.018, 0.025), (0.035, 0.055)),
    "arch": ((0.045, 0.06), (0.025, 0.035), (0.035, 0.05), (0.012, 0.016)),
    "l_block": ((0.058, 0.07), (0.035, 0.05), (0.02, 0.025), (0.025, 0.045)),
    "cross": ((0.045, 0.06), (0.018, 0.025), (0.025, 0.045)),
    "t_block": ((0.05, 0.06), (0.03, 0.045), (0.018, 0.025), (0.025, 0.045)),
    "pentagonal_prism": ((0.018, 0.025), (0.035, 0.055)),
    "u_block": ((0.05, 0.065), (0.035, 0.05), (0.018, 0.024), (0.025, 0.04)),
    "z_block": ((0.05, 0.065), (0.02, 0.025), (0.025, 0.045)),
}


def _sample_dimensions(family: str, rng: np.random.Generator) -> tuple[float, ...]:
    """Random dimensions of ``family`` (``FAMILY_DIMENSIONS`` order), each uniform in its ``DIMENSION_RANGES``."""
    if family not in DIMENSION_RANGES:
        raise ValueError(f"unknown shape family {family!r}; allowed: {', '.join(FAMILIES)}")
    drawn = tuple(rng.uniform(low, high) for low, high in DIMENSION_RANGES[family])
    return drawn * 3 if family == "cube" else drawn


def family_object(family: str, size, color) -> ObjectSpec:
    """The object of ``family`` with dimensions ``size`` (``FAMILY_DIMENSIONS[family]``, metres) and
    RGB ``color`` in [0, 1]. Raises ValueError naming the family's dimensions if ``size`` does not fit."""
    if family not in FAMILY_DIMENSIONS:
        raise ValueError(f"unknown shape family {family!r}; allowed: {', '.join(FAMILIES)}")
    names = FAMILY_DIMENSIONS[family]
    size = tuple(float(v) for v in size)
    if len(size) != len(names) or not all(np.isfinite(v) and v > 0 for v in size):
        raise ValueError(
            f"size={list(size)} of a {family}: expected {len(names)} positive lengths in metres, {list(names)}"
        )
    return ObjectSpec(family, _family_parts(family, size), tuple(float(c) for c in color), size)


def _family_parts(family: str, size: tuple[float, ...]) -> tuple[Part, ...]:
    """The parts of a ``family`` object with dimensions ``size`` (checked by the caller)."""
    if family in ("cube", "cuboid"):
        x, y, z = size
        return (Box((0, 0, z / 2), (x / 2, y / 2, z / 2)),)
    if family == "cylinder":
        r, h = size
        return (Cylinder((0, 0, h / 2), r, h / 2),)
    if family == "triangular_prism":  # a roof lying on its rectangular face, ridge along x
        length, base, h = size
        tri = ((-base / 2, 0.0), (base / 2, 0.0), (0.0, h))
        return (Prism(tri, length, axis="x"),)
    if family == "half_cylinder":  # lying on its flat face, axis along x
        length, r = size
        arc = tuple((float(r * np.cos(t)), float(r * np.sin(t))) for t in np.linspace(0, np.pi, 12))
        return (Prism(arc, length, axis="x"),)
    if family == "hexagonal_prism":
        r, h = size
        return (Prism(_regular_polygon(6, r), h),)
    if family == "arch":  # two legs and a lintel, spanning x
        length, depth, h, leg = size
        top = 0.012
        parts = (
            Box((-(length - leg) / 2, 0, h / 2), (leg / 2, depth / 2, h / 2)),
            Box(((length - leg) / 2, 0, h / 2), (leg / 2, depth / 2, h / 2)),
            Box((0, 0, h - top / 2), (length / 2 - leg, depth / 2, top / 2)),
        )
        return parts
    if family == "l_block":  # an arm along x and an arm along +y at its end
        a, b, w, h = size
        y0 = -b / 2  # footprint bbox: x in [-a/2, a/2], y in [-b/2, b/2]; arm 1 at the bottom edge
        parts = (
            Box((0, y0 + w / 2, h / 2), (a / 2, w / 2, h / 2)),
            Box((a / 2 - w / 2, y0 + w + (b - w) / 2, h / 2), (w / 2, (b - w) / 2, h / 2)),
        )
        return parts
    if family == "cross":  # plus sign
        a, w, h = size
        parts = (Box((0, 0, h / 2), (a / 2, w / 2, h / 2)), Box((0, 0, h / 2), (w / 2, a / 2, h / 2)))
        return parts
    if family == "pentagonal_prism":
        r, h = size
        shift = r * (1 - math.cos(math.pi / 5)) / 2  # centres the footprint's bounding box in x
        return (Prism(tuple((x - shift, y) for x, y in _regular_polygon(5, r)), h),)
    if family == "u_block":  # a base bar along x at -y and two arms along +y at its ends
        a, b, w, h = size
        arm = (b - w) / 2
        return (
            Box((0, -b / 2 + w / 2, h / 2), (a / 2, w / 2, h / 2)),
            Box((-a / 2 + w / 2, -b / 2 + w + arm, h / 2), (w / 2, arm, h / 2)),
            Box((a / 2 - w / 2, -b / 2 + w + arm, h / 2), (w / 2, arm, h / 2)),
        )
    if family == "z_block":  # two bars along x, offset by a third of the length and stacked in y
        a, w, h = size
        bar = 2 * a / 3
        return (
            Box((-a / 2 + bar / 2, w / 2, h / 2), (bar / 2, w / 2, h / 2)),
            Box((a / 2 - bar / 2, -w / 2, h / 2), (bar / 2, w / 2, h / 2)),
        )
    # t_block: bar along x at +y, stem along -y
    a, b, w, h = size
    y_bar = b / 2 - w / 2
    parts = (
        Box((0, y_bar, h / 2), (a / 2, w / 2, h / 2)),
        Box((0, y_bar - w / 2 - (b - w) / 2, h / 2), (w / 2, (b - w) / 2, h / 2)),
    )
    return parts


def sample_object(family: str, rng: np.random.Generator) -> ObjectSpec:
    """Draw one object of ``family`` with random size and colour."""
    if family not in FAMILY_DIMENSIONS:
        raise ValueError(f"unknown shape family {family!r}; allowed: {', '.join(FAMILIES)}")
    color = _random_color(rng)
    return family_object(family, _sample_dimensions(family, rng), color)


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


def prism_mesh_file(prism: Prism) -> str:
    """Write the prism as a flat-shaded OBJ (once; the name is a hash of its geometry)."""
    verts = prism.vertices()
    key = hashlib.sha1(np.round(verts, 6).tobytes()).hexdigest()[:16]
    path = cache_dir("meshes") / f"prism_{key}.obj"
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
    return str(write_once(path, "\n".join(lines) + "\n"))


COACD_THRESHOLD = 0.04  # CoACD's concavity threshold: lower keeps more detail in more pieces
CONVEX_VOLUME_RATIO = 0.98  # a mesh filling this much of its convex hull collides as the hull


def convex_decomposition(mesh: Mesh) -> list:
    """The convex pieces (``trimesh.Trimesh``, object frame) that ``mesh`` collides as: its convex hull
    if it nearly fills it, else CoACD's decomposition (``convex_decomposition_files``)."""
    return [_read_piece(path) for path in convex_decomposition_files(mesh)]


def convex_decomposition_files(mesh: Mesh) -> list[str]:
    """One OBJ file per convex piece of ``mesh``, made once per machine: cached on disk under the hash
    of the mesh file's bytes, the scale and the settings. (One file per piece: SAPIEN 3.0.3 crashes
    reading some binary PLYs, and merges the pieces of a multi-object OBJ into one hull.)"""
    import trimesh

    digest = hashlib.sha256(Path(mesh.path).read_bytes())
    digest.update(f"{mesh.scale!r} {COACD_THRESHOLD} {CONVEX_VOLUME_RATIO} v1".encode())
    folder = cache_dir("meshes") / f"convex_{digest.hexdigest()[:24]}"
    if folder.is_dir():
        return sorted(str(p) for p in folder.glob("piece_*.obj"))
    geometry = mesh.geometry()
    hull = geometry.convex_hull
    if geometry.is_volume and geometry.volume >= CONVEX_VOLUME_RATIO * hull.volume:
        pieces = [hull]
    else:
        import coacd

        coacd.set_log_level("error")
        result = coacd.run_coacd(coacd.Mesh(geometry.vertices, geometry.faces), threshold=COACD_THRESHOLD, seed=0)
        pieces = [trimesh.Trimesh(v, f) for v, f in result]
    write_folder_once(folder, {f"piece_{i:03d}.obj": piece.export(file_type="obj") for i, piece in enumerate(pieces)})
    return sorted(str(p) for p in folder.glob("piece_*.obj"))


@functools.lru_cache(maxsize=1024)
def _read_piece(path: str):
    import trimesh

    return trimesh.load(path, force="mesh", process=False)


def build_object(scene, spec: ObjectSpec, name: str, initial_pose):
    """Build ``spec`` as a dynamic actor in a ManiSkill scene."""
    import sapien

    static = DEFAULT_FRICTION[0] if spec.friction is None else spec.friction
    physical_material = sapien.physx.PhysxMaterial(
        static_friction=static, dynamic_friction=static * DEFAULT_FRICTION[1] / DEFAULT_FRICTION[0], restitution=0.0
    )
    density = DEFAULT_DENSITY
    if spec.mass is not None:
        density = spec.mass / sum(_volume(piece) for piece in spec.convex_parts())
    builder = scene.create_actor_builder()
    material = sapien.render.RenderMaterial(base_color=[*spec.color, 1.0], roughness=0.6)
    # SAPIEN's cylinders lie along x; this turns them upright.
    upright = sapien.Pose(q=[math.cos(math.pi / 4), 0, -math.sin(math.pi / 4), 0])
    for part in spec.parts:
        if isinstance(part, Box):
            pose = sapien.Pose(p=list(part.center))
            builder.add_box_collision(pose, part.half_size, material=physical_material, density=density)
            builder.add_box_visual(pose, part.half_size, material=material)
        elif isinstance(part, Cylinder):
            pose = sapien.Pose(p=list(part.center), q=upright.q)
            builder.add_cylinder_collision(
                pose, part.radius, part.half_height, material=physical_material, density=density
            )
            builder.add_cylinder_visual(pose, part.radius, part.half_height, material=material)
        elif isinstance(part, Mesh):
            for piece in convex_decomposition_files(part):
                builder.add_convex_collision_from_file(piece, material=physical_material, density=density)
            # the file's own frame, scaled and moved so that its bounding box is centred on the origin
            offset = -part.geometry().metadata["file_centre"]
            builder.add_visual_from_file(
                part.path, pose=sapien.Pose(p=offset.tolist()), scale=[part.scale] * 3, material=material
            )
        else:
            path = prism_mesh_file(part)
            builder.add_convex_collision_from_file(path, material=physical_material, density=density)
            builder.add_visual_from_file(path, material=material)
    builder.initial_pose = initial_pose
    return builder.build(name=name)


def _volume(vertices: np.ndarray) -> float:
    import trimesh

    return float(trimesh.convex.convex_hull(vertices).volume)

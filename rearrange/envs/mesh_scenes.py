"""Generated mesh scenes: block-like meshes written as files, and seeded scene files that use them.

``block_meshes`` makes a fixed set of 2-6 cm blocks as triangle meshes (boxes, cylinders, wedges and
the concave L, T and U prisms), and ``write_mesh_scenes`` writes seeded scene files of 8-10 of them,
spread out or piled in clutter (the arrangements of ``scenarios.py``). They test the env and the
oracle on objects that are meshes rather than built-in families (``rearrange scene generate``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .objects import Mesh, ObjectSpec, _random_color
from .scenarios import Scenario, _clutter_arrangement, _random_arrangement
from .scene_files import save_scene
from .workspace import Workspace

ARRANGEMENTS = ("spread", "clutter")


def _prism(outline, triangles, height: float):
    """A prism of ``height`` over a 2D outline [V, 2] with its triangulation [F, 3], base at z = 0."""
    import trimesh

    return trimesh.creation.extrude_triangulation(np.asarray(outline, float), np.asarray(triangles), height)


def l_prism(a: float, b: float, w: float, h: float):
    """An L: an arm a long along x and one b long along y, both w wide, h tall."""
    outline = [(0, 0), (a, 0), (a, w), (w, w), (w, b), (0, b)]
    return _prism(outline, [(0, 1, 2), (0, 2, 3), (0, 3, 4), (0, 4, 5)], h)


def u_prism(a: float, b: float, w: float, h: float):
    """A U: a base a long along x and two arms b long along y, all w wide, h tall (open towards +y)."""
    outline = [(0, 0), (a, 0), (a, b), (a - w, b), (a - w, w), (w, w), (w, b), (0, b)]
    return _prism(outline, [(0, 1, 4), (0, 4, 5), (1, 2, 3), (1, 3, 4), (0, 5, 6), (0, 6, 7)], h)


def t_prism(a: float, s: float, w: float, h: float):
    """A T: a bar a long along x on a stem s long along y, both w wide, h tall."""
    c = a / 2
    outline = [(c - w / 2, 0), (c + w / 2, 0), (c + w / 2, s), (a, s), (a, s + w), (0, s + w), (0, s), (c - w / 2, s)]
    return _prism(outline, [(0, 1, 2), (0, 2, 7), (2, 3, 4), (7, 2, 4), (7, 4, 5), (6, 7, 5)], h)


def block_meshes() -> dict:
    """{name: trimesh.Trimesh} of twelve fixed block-like shapes, 2-6 cm, metres."""
    import trimesh

    return {
        "box_40": trimesh.creation.box((0.04, 0.04, 0.04)),
        "box_55x30": trimesh.creation.box((0.055, 0.03, 0.035)),
        "box_25x25x50": trimesh.creation.box((0.025, 0.025, 0.05)),
        "cylinder_40": trimesh.creation.cylinder(radius=0.02, height=0.045, sections=24),
        "cylinder_30": trimesh.creation.cylinder(radius=0.015, height=0.035, sections=24),
        "wedge": _prism([(0, 0), (0.05, 0), (0, 0.035)], [(0, 1, 2)], 0.03),
        "hexagon": _prism(
            [(0.022 * np.cos(t), 0.022 * np.sin(t)) for t in np.arange(6) * np.pi / 3],
            [(0, 1, 2), (0, 2, 3), (0, 3, 4), (0, 4, 5)],
            0.04,
        ),
        "l_55x40": l_prism(0.055, 0.04, 0.02, 0.035),
        "l_45x45": l_prism(0.045, 0.045, 0.018, 0.03),
        "t_50x40": t_prism(0.05, 0.022, 0.02, 0.03),
        "u_55x45": u_prism(0.055, 0.045, 0.016, 0.03),
        "u_45x35": u_prism(0.045, 0.035, 0.014, 0.035),
    }


def write_block_meshes(folder) -> dict[str, Path]:
    """Write ``block_meshes`` as OBJ files into ``folder`` (kept if already there); {name: path}."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    paths = {}
    for name, mesh in block_meshes().items():
        path = folder / f"{name}.obj"
        text = mesh.export(file_type="obj")
        if not path.exists() or path.read_text() != text:
            path.write_text(text)
        paths[name] = path.resolve()
    return paths


def mesh_scenario(
    meshes: dict[str, Path], num_objects: int, arrangement: str, seed: int, workspace: Workspace | None = None
) -> Scenario:
    """A seeded scene of ``num_objects`` of ``meshes`` (drawn with replacement), lying on their flat
    bottom faces: random goals, and initial poses spread out or piled in clutter."""
    if arrangement not in ARRANGEMENTS:
        raise ValueError(f"arrangement={arrangement!r}; allowed: {', '.join(ARRANGEMENTS)}")
    workspace = workspace or Workspace()
    rng = np.random.default_rng([int(seed), ARRANGEMENTS.index(arrangement), int(num_objects), 91])
    names = sorted(meshes)
    for _ in range(100):
        chosen = [names[i] for i in rng.integers(len(names), size=num_objects)]
        objects = tuple(ObjectSpec("mesh", (Mesh(str(meshes[n])),), _random_color(rng)) for n in chosen)
        radii = np.array([o.footprint_radius for o in objects])
        goal = _random_arrangement(rng, radii, workspace)
        initial = (
            _random_arrangement(rng, radii, workspace)
            if arrangement == "spread"
            else _clutter_arrangement(rng, radii, workspace)
        )
        if goal is None or initial is None:
            continue
        lift = np.array([o.parts[0].geometry().bounds[1, 2] for o in objects]) + 0.001  # bottom 1 mm up
        goal_poses, initial_poses = (
            np.c_[xy, lift, np.zeros((num_objects, 2)), rng.uniform(-np.pi, np.pi, num_objects)]
            for xy in (goal, initial)
        )
        return Scenario("scene", int(seed), objects, goal_poses, initial_poses)
    raise RuntimeError(f"could not lay out {num_objects} meshes ({arrangement}, seed {seed}) in the workspace")


def write_mesh_scenes(
    folder, count: int, num_objects: tuple[int, int] = (8, 10), arrangement: str = "spread", seed: int = 0
) -> list[Path]:
    """Write ``count`` seeded scene files (``arrangement`` 'spread' or 'clutter', ``num_objects`` an
    inclusive range) into ``folder``, with the block meshes in ``folder/meshes``; their paths."""
    folder = Path(folder)
    lo, hi = num_objects
    if not 1 <= lo <= hi <= 10:
        raise ValueError(f"num_objects={num_objects!r} must be a range lo-hi within [1, 10]")
    meshes = write_block_meshes(folder / "meshes")
    paths = []
    for i in range(count):
        n = lo + (seed + i) % (hi - lo + 1)
        scenario = mesh_scenario(meshes, n, arrangement, seed + i)
        paths.append(save_scene(scenario, folder / f"{arrangement}_{seed + i:03d}.yaml"))
    return paths

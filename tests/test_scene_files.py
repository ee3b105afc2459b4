"""Scene files with mesh objects: the format, its errors, mesh collision (convex decomposition), the
env, export -> play, the oracle and the CLI on them."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
import trimesh
import yaml

from rearrange.cli import main
from rearrange.envs import RearrangeEnv
from rearrange.envs.actions import Primitive, encode_action
from rearrange.envs.mesh_scenes import l_prism, u_prism, write_mesh_scenes
from rearrange.envs.objects import Mesh, convex_decomposition, convex_decomposition_files, world_points
from rearrange.envs.scene_files import SceneError, load_scene, overlap_depth
from rearrange.envs.workspace import world_to_pixel
from rearrange.policies.oracle import OraclePolicy

CUBE = 0.018  # fits U_MESH's pocket: 2.3 cm between its arms, 2.9 cm deep
U_MESH = dict(a=0.055, b=0.045, w=0.016, h=0.03)


@pytest.fixture(scope="module")
def meshes(tmp_path_factory):
    """A concave U prism, a concave L prism and a small cube as OBJ / STL / PLY files."""
    folder = tmp_path_factory.mktemp("meshes")
    paths = {}
    for name, mesh, suffix in [
        ("u", u_prism(**U_MESH), "obj"),
        ("l", l_prism(0.05, 0.04, 0.018, 0.03), "stl"),
        ("cube", trimesh.creation.box((CUBE, CUBE, CUBE)), "ply"),
    ]:
        paths[name] = folder / f"{name}.{suffix}"
        mesh.export(paths[name])
    return paths


def _scene(folder, objects, **extra) -> str:
    path = folder / "scene.yaml"
    path.write_text(yaml.safe_dump({"version": 1, **extra, "objects": objects}))
    return str(path)


def _pose(x, y, z, yaw=0.0):
    return {"position": [x, y, z], "euler": [0.0, 0.0, yaw]}


def _entry(mesh, initial, goal, **extra):
    return {"mesh": str(mesh), "initial": initial, "goal": goal, **extra}


def _settled_pieces(env, i):
    task = env.task
    spec = env.scenario.objects[i]
    return [
        world_points(piece.vertices, task.object_positions()[i], task.object_quaternions()[i])
        for piece in convex_decomposition(spec.parts[0])
    ]


def test_a_concave_mesh_collides_as_its_decomposition_and_objects_settle_apart(meshes, tmp_path):
    """A cube dropped into the U's pocket lands on the table inside it (its convex hull would hold
    it up at the U's top), the settled objects do not interpenetrate, and the heightmap sees them."""
    pocket_y = U_MESH["w"] / 2  # the pocket's centre, from the U's bounding-box centre
    drop = U_MESH["h"] + CUBE / 2 + 0.006
    path = _scene(
        tmp_path,
        [
            _entry(meshes["u"], _pose(0.0, 0.0, U_MESH["h"] / 2 + 0.001), _pose(-0.1, 0.1, 0.016)),
            _entry(meshes["cube"], _pose(0.0, pocket_y, drop), _pose(0.1, 0.1, 0.01)),
            _entry(meshes["l"], _pose(0.1, -0.1, 0.016, 0.4), _pose(-0.1, -0.1, 0.016)),
        ],
    )
    assert len(convex_decomposition(Mesh(str(meshes["u"])))) >= 3  # a hull would be 1 piece
    assert len(convex_decomposition(Mesh(str(meshes["cube"])))) == 1  # a convex mesh is its own hull
    env = RearrangeEnv(scenes=[path], num_rotations=8)
    try:
        td = env.reset()
        positions = env.task.object_positions()
        assert positions[1, 2] < CUBE / 2 + 0.004, positions[1]  # on the table, inside the U
        assert np.linalg.norm(positions[1, :2] - [0.0, pocket_y]) < 0.006
        for i in range(3):
            for j in range(i + 1, 3):
                depth = max(overlap_depth(a, b) for a in _settled_pieces(env, i) for b in _settled_pieces(env, j))
                assert depth < 0.002, (i, j, depth)
        heights = td["depth_heightmap"].numpy()
        for i, expected, radius in ((0, U_MESH["h"], 0.03), (1, CUBE, 0.004), (2, 0.03, 0.03)):
            seen = env.max_height_near(heights, positions[i, :2], radius)
            assert abs(seen - expected) < 0.005, (i, seen, expected)
    finally:
        env.close()


def test_a_grasp_of_each_mesh_object_succeeds(meshes, tmp_path):
    path = _scene(
        tmp_path,
        [
            _entry(meshes["u"], _pose(-0.08, 0.06, 0.016, 0.3), _pose(0.1, 0.1, 0.016)),
            _entry(meshes["cube"], _pose(0.09, 0.07, 0.01), _pose(-0.1, 0.1, 0.01)),
            _entry(meshes["l"], _pose(0.0, -0.09, 0.016, -0.8), _pose(-0.1, -0.1, 0.016)),
        ],
    )
    env = RearrangeEnv(scenes=[path], num_rotations=8)
    oracle = OraclePolicy(env)
    try:
        td = env.reset()
        for i in range(3):
            action = oracle.grasp_action(i, td["depth_heightmap"][0].numpy())
            assert action is not None, i
            out = env.step(td.set("action", torch.tensor(action)))["next"]
            assert out["grasp_success"].item() and env.held_object == i, i
            x, y = env.task.goal_positions[i, :2]
            row, col = world_to_pixel(x, y, env.workspace)
            legal = int(np.flatnonzero(out["rotation_mask"][Primitive.PLACE].numpy())[0])
            place = encode_action(Primitive.PLACE, legal, int(row), int(col), *env.action_shape[1:])
            td = env.step(out.set("action", torch.tensor(place)))["next"]
            assert not td["holding"].item()
    finally:
        env.close()


def test_convex_decompositions_are_cached_by_file_hash(meshes, tmp_path, monkeypatch):
    monkeypatch.setenv("REARRANGE_CACHE", str(tmp_path / "cache"))
    first = convex_decomposition_files(Mesh(str(meshes["l"])))
    copy = tmp_path / "elsewhere" / "same_bytes.stl"
    copy.parent.mkdir()
    copy.write_bytes(meshes["l"].read_bytes())
    stamps = [p.stat().st_mtime_ns for p in map(Path, first)]
    again = convex_decomposition_files(Mesh(str(copy)))  # same bytes, another name: the cached pieces
    assert again == first and [p.stat().st_mtime_ns for p in map(Path, again)] == stamps
    scaled = convex_decomposition_files(Mesh(str(copy), scale=2.0))  # another scale: its own pieces
    assert scaled != first
    assert len(list((tmp_path / "cache" / "meshes").glob("convex_*"))) == 2


def test_export_then_play_reproduces_the_seeded_scenario(tmp_path):
    out = tmp_path / "s.yaml"
    assert (
        main(["scene", "export", "--scenario", "clutter", "--num-objects", "5", "--seed", "3", "--out", str(out)]) == 0
    )
    seeded = RearrangeEnv(scenario="clutter", num_objects=5, seed=3, num_rotations=8)
    played = RearrangeEnv(scenes=[str(out)], seed=3, num_rotations=8)
    try:
        seeded.reset()
        played.reset()
        for a, b in (
            (seeded.task.goal_positions, played.task.goal_positions),
            (seeded.task.object_positions(), played.task.object_positions()),
        ):
            assert np.abs(a - b).max() < 0.001
        assert [o.family for o in played.scenario.objects] == [o.family for o in seeded.scenario.objects]
    finally:
        seeded.close()
        played.close()


def _cube(x, y, **extra):
    return {
        "family": "cube",
        "size": [0.04, 0.04, 0.04],
        "initial": _pose(x, y, 0.001),
        "goal": _pose(-x, -y, 0.001),
        **extra,
    }


@pytest.mark.parametrize(
    "objects,extra,message",
    [
        ([{**_cube(0.1, 0.1), "colour": [1, 0, 0]}], {}, r"object 0: unknown key\(s\) \['colour'\]"),
        ([_cube(0.1, 0.1)], {"gravity": 9.8}, r"unknown key\(s\) \['gravity'\]"),
        (
            [_entry("missing.obj", _pose(0, 0, 0.02), _pose(0.1, 0, 0.02))],
            {},
            "object 0: mesh 'missing.obj' does not exist",
        ),
        (
            [_entry("broken.obj", _pose(0, 0, 0.02), _pose(0.1, 0, 0.02))],
            {},
            "object 0: mesh .*broken.obj' (could not be read|has no triangles)",
        ),
        (
            [_entry("notes.txt", _pose(0, 0, 0.02), _pose(0.1, 0, 0.02))],
            {},
            "object 0: mesh 'notes.txt' must be one of",
        ),
        (
            [_cube(0.1, 0.1), _cube(0.3, 0.0)],
            {},
            r"object 1 initial position \(0.300, 0.000\) is outside the workspace",
        ),
        ([_cube(0.1, 0.1), _cube(0.12, 0.11)], {}, "objects 0 and 1 interpenetrate by .* mm in their initial poses"),
        (
            [{**_cube(0.1, 0.1), "initial": _pose(0.1, 0.1, -0.01)}],
            {},
            "object 0 initial pose reaches 1.0 cm below the table",
        ),
        ([_cube(-0.2 + 0.045 * i, -0.15) for i in range(11)], {}, r"11 objects, more than the env supports \(10\)"),
        ([{"family": "blob", "size": [0.04], "initial": _pose(0, 0, 0), "goal": _pose(0, 0, 0)}], {}, "family='blob'"),
        (
            [{**_cube(0.1, 0.1), "size": [0.04, 0.04]}],
            {},
            r"size=\[0.04, 0.04\] of a cube: expected 3 positive lengths",
        ),
        ([{**_cube(0.1, 0.1), "color": [2, 0, 0]}], {}, r"color=\[2.0, 0.0, 0.0\] must be RGB in \[0, 1\]"),
        ([{k: v for k, v in _cube(0.1, 0.1).items() if k != "goal"}], {}, "object 0 goal: needs a pose"),
        ([_cube(0.1, 0.1)], {"version": 2}, "version=2; this library reads version 1"),
        ([_cube(0.1, 0.1)], {"max_steps": 0}, "max_steps=0 must be a positive integer"),
    ],
)
def test_a_bad_scene_file_is_refused_with_its_reason(tmp_path, objects, extra, message):
    (tmp_path / "broken.obj").write_text("this is not a mesh\n")
    (tmp_path / "notes.txt").write_text("hello\n")
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump({"version": 1, **extra, "objects": objects}))
    with pytest.raises(SceneError, match=message):
        load_scene(path)
    with pytest.raises(ValueError, match=message):  # the env refuses it before building anything
        RearrangeEnv(scenes=[str(path)])


def test_json_scene_files_have_the_yaml_schema_and_unreadable_files_are_named(tmp_path):
    document = {"version": 1, "max_steps": 7, "completion_threshold": 0.03, "objects": [_cube(0.1, 0.1)]}
    (tmp_path / "s.json").write_text(json.dumps(document))
    scene = load_scene(tmp_path / "s.json", seed=4)
    assert (scene.kind, scene.name, scene.seed, scene.max_steps, scene.completion_threshold) == (
        "scene",
        "s",
        4,
        7,
        0.03,
    )
    (tmp_path / "t.json").write_text("{not json")
    with pytest.raises(SceneError, match="t.json: not a readable scene file"):
        load_scene(tmp_path / "t.json")
    with pytest.raises(SceneError, match="does not exist"):
        load_scene(tmp_path / "nowhere.yaml")


def test_eval_and_demo_take_scene_files_and_the_oracle_completes_a_mesh_scene(tmp_path):
    """``rearrange eval --scenes DIR`` plays one episode per file and lists each scene's results;
    the scene's own step limit and threshold hold; ``rearrange demo --scene`` writes its video."""
    write_mesh_scenes(tmp_path / "mesh", 1, num_objects=(8, 8), arrangement="spread", seed=0)
    general = tmp_path / "general.yaml"
    assert (
        main(["scene", "export", "--num-objects", "3", "--seed", "5", "--shapes", "test", "--out", str(general)]) == 0
    )
    document = yaml.safe_load(general.read_text())
    general.write_text(yaml.safe_dump({**document, "max_steps": 2, "completion_threshold": 0.04}))
    out = tmp_path / "eval.json"
    assert (
        main(["eval", "--policy", "oracle", "--scenes", str(tmp_path / "mesh"), str(general), "--out", str(out)]) == 0
    )
    result = json.loads(out.read_text())
    assert result["episodes"] == 2 and set(result["scenes"]) == {"spread_000", "general"}
    by_scene = {r["scene"]: r for r in result["records"]}
    assert by_scene["spread_000"]["completed"] and by_scene["spread_000"]["num_objects"] == 8
    assert by_scene["general"]["primitives"] == 2 and by_scene["general"]["terminated_reason"] == "step_limit"
    assert by_scene["general"]["completion_threshold"] == 0.04
    video = tmp_path / "demo.gif"
    assert main(["demo", "--scene", str(general), "--no-motion", "--out", str(video)]) == 0
    assert video.stat().st_size > 0

"""UsdPhysics bodies: reading hand-authored prims, writing and reading back, scenes with bodies
(CPU). Float tolerances: USD stores float3/quatf attributes in float32 (relative 6e-8), so
values that pass through float attributes are compared at 1e-6 relative."""

import os
import re

import numpy as np
import pytest

pxr = pytest.importorskip("pxr")
from pxr import Usd, UsdPhysics  # noqa: E402

import warpwater as ww  # noqa: E402
from warpwater.bodies import BodySolverSettings, BodySpec  # noqa: E402
from warpwater.core import WarpwaterError  # noqa: E402
from warpwater.io import validate_stage  # noqa: E402
from warpwater.io.usd_physics import (  # noqa: E402
    BodyPrimWriter,
    body_prim_paths,
    quat_rotate,
    read_bodies,
    read_body_frames,
    read_body_solver,
)
from warpwater.waves import FlatWater  # noqa: E402

ASSETS = os.path.join(os.path.dirname(__file__), "..", "..", "usd_assets")

HEADER = ('#usda 1.0\n(\n    defaultPrim = "World"\n    metersPerUnit = 1\n    upAxis = "{up}"\n'
          '    kilogramsPerUnit = {kg}\n)\n\ndef Xform "World"\n{{\n'
          '    def Xform "Water"\n    {{\n        custom token warpwater:model = "flat"\n'
          '        custom double2 warpwater:size = (40, 40)\n        custom int2 warpwater:resolution = (5, 5)\n    }}\n')


def stage_file(tmp_path, body_text, up="Y", kg=1):
    path = tmp_path / "scene.usda"
    path.write_text(HEADER.format(up=up, kg=kg) + body_text + "\n}\n")
    return str(path)


def box_body(name="Crate", body_api='"PhysicsRigidBodyAPI", "PhysicsMassAPI"', body_attrs="float physics:density = 500",
             collider_type="Cube", collider_api='"PhysicsCollisionAPI"', collider_attrs="double size = 1", ops=""):
    meta = f' (\n            prepend apiSchemas = [{collider_api}]\n        )' if collider_api else ""
    return (f'    def Xform "{name}" (\n        prepend apiSchemas = [{body_api}]\n    )\n    {{\n'
            f'        {body_attrs}\n{ops}'
            f'        def {collider_type} "Collision"{meta}\n'
            f'        {{\n            {collider_attrs}\n        }}\n    }}\n')


def random_quat(rng):
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)


def same_rotation(q1, q2, tol):
    return min(np.abs(np.asarray(q1) - q2).max(), np.abs(np.asarray(q1) + q2).max()) < tol


# --------------------------------------------------------------------------------------------
# writing, then reading back


def test_write_read_round_trip(tmp_path, rng):
    """Random boxes, spheres, capsules and a mesh survive BodyPrimWriter -> file -> read_bodies."""
    verts = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=np.float64) * rng.uniform(0.5, 2.0)
    faces = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    specs = [
        BodySpec("box", density=rng.uniform(100, 900), half_extents=tuple(rng.uniform(0.1, 2.0, 3))),
        BodySpec("sphere", mass=rng.uniform(1, 100), radius=rng.uniform(0.1, 1.0), samples_per_axis=5),
        BodySpec("capsule", density=rng.uniform(100, 900), radius=rng.uniform(0.1, 0.5),
                 half_height=rng.uniform(0.1, 1.0), linear_drag=rng.uniform(0, 3), samples_per_axis=(3, 6, 3)),
        BodySpec("mesh", density=rng.uniform(100, 900), vertices=verts, faces=faces, sample_count=50,
                 quadratic_drag=0.0),
    ]
    for i, s in enumerate(specs):
        s.name = f"B{i}"
        s.position = tuple(rng.uniform(-10, 10, 3))
        s.orientation = tuple(random_quat(rng))
        s.linear_velocity = tuple(rng.uniform(-1, 1, 3))
        s.angular_velocity = tuple(rng.uniform(-1, 1, 3))
    writer = ww.io.StageWriter(tmp_path / "bodies.usda")
    settings = BodySolverSettings(substeps=3, water_density=1025.0, gravity=9.8)
    BodyPrimWriter(writer.stage, specs, settings)
    path = writer.save()
    assert validate_stage(path) == []
    stage = Usd.Stage.Open(path)
    for i in range(len(specs)):
        prim = stage.GetPrimAtPath(f"/World/Bodies/B{i}")
        assert prim.HasAPI(UsdPhysics.RigidBodyAPI) and prim.HasAPI(UsdPhysics.MassAPI)
        assert prim.GetChild("Collision").HasAPI(UsdPhysics.CollisionAPI)
    back = read_bodies(path)
    assert [b.name for b in back] == [s.name for s in specs]
    for a, b in zip(specs, back):
        assert b.shape == a.shape and b.prim_path == f"/World/Bodies/{a.name}"
        for key in ("density", "mass", "radius", "half_height", "linear_drag", "quadratic_drag", "sample_count"):
            va, vb = getattr(a, key), getattr(b, key)
            assert (va is None) == (vb is None), key
            if va is not None:
                np.testing.assert_allclose(vb, va, rtol=1e-6, err_msg=key)
        assert b.samples_per_axis == a.samples_per_axis
        if a.half_extents is not None:
            np.testing.assert_allclose(b.half_extents, a.half_extents, rtol=1e-6)
        np.testing.assert_allclose(b.position, a.position, rtol=1e-6, atol=1e-6)
        assert same_rotation(b.orientation, a.orientation, 1e-6)
        np.testing.assert_allclose(b.linear_velocity, a.linear_velocity, atol=1e-6)
        np.testing.assert_allclose(b.angular_velocity, a.angular_velocity, atol=1e-6)
    np.testing.assert_allclose(back[3].vertices, verts, rtol=1e-6)
    np.testing.assert_array_equal(back[3].faces, faces)
    s = read_body_solver(path)
    assert (s.substeps, s.water_density) == (3, 1025.0) and s.gravity == pytest.approx(9.8, rel=1e-6)


def test_write_frame_rejects_nan_and_bad_counts(tmp_path):
    writer = ww.io.StageWriter(tmp_path / "b.usda")
    bw = BodyPrimWriter(writer.stage, [BodySpec("sphere", density=500.0, radius=0.5, name="S")])
    q = np.array([[0, 0, 0, 0, 0, 0, 1.0]])
    bw.write_frame(0, np.zeros((1, 3)), q)
    with pytest.raises(WarpwaterError, match="non-finite body pose .*?/World/Bodies/S"):
        bw.write_frame(1, np.zeros((1, 3)), np.full((1, 7), np.nan))
    with pytest.raises(WarpwaterError, match="2 poses for 1 bodies"):
        bw.write_frame(1, np.zeros((2, 3)), np.repeat(q, 2, axis=0))
    with pytest.raises(WarpwaterError, match="already defined"):
        BodyPrimWriter(writer.stage, [BodySpec("sphere", density=500.0, radius=0.5, name="S")])


# --------------------------------------------------------------------------------------------
# reading hand-authored prims


def test_cube_size_scale_and_transform(tmp_path, rng):
    size, scale = rng.uniform(0.5, 3.0), rng.uniform(0.2, 2.0, 3)
    pos, yaw = rng.uniform(-5, 5, 3), rng.uniform(-180, 180)
    ops = (f"        double3 xformOp:translate = ({pos[0]}, {pos[1]}, {pos[2]})\n"
           f"        float xformOp:rotateY = {yaw}\n"
           '        uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateY"]\n')
    attrs = (f"double size = {size}\n            float3 xformOp:scale = ({scale[0]}, {scale[1]}, {scale[2]})\n"
             '            uniform token[] xformOpOrder = ["xformOp:scale"]')
    (spec,) = read_bodies(stage_file(tmp_path, box_body(collider_attrs=attrs, ops=ops)))
    np.testing.assert_allclose(spec.half_extents, 0.5 * size * scale, rtol=1e-6)
    np.testing.assert_allclose(spec.position, pos, rtol=1e-6, atol=1e-6)
    h = np.radians(yaw) / 2
    assert same_rotation(spec.orientation, [0, np.sin(h), 0, np.cos(h)], 1e-6)
    assert spec.density == 500.0 and spec.mass is None


@pytest.mark.parametrize("axis,world_axis", [("X", 0), ("Y", 1), ("Z", 2)])
def test_capsule_axis(tmp_path, axis, world_axis):
    """The capsule's USD axis becomes the shape frame's local Y (warpwater's capsule axis)."""
    text = box_body(collider_type="Capsule",
                    collider_attrs=f'uniform token axis = "{axis}"\n            double radius = 0.3\n'
                                   "            double height = 1.6")
    (spec,) = read_bodies(stage_file(tmp_path, text))
    assert spec.shape == "capsule" and spec.radius == pytest.approx(0.3) and spec.half_height == pytest.approx(0.8)
    y_axis = quat_rotate(np.asarray(spec.orientation), np.array([0.0, 1.0, 0.0]))
    np.testing.assert_allclose(np.abs(y_axis), np.eye(3)[world_axis], atol=1e-7)


def test_sphere_body_is_its_own_collider_with_velocity(tmp_path):
    text = ('    def Xform "Parent"\n    {\n        float xformOp:rotateY = 90\n'
            '        uniform token[] xformOpOrder = ["xformOp:rotateY"]\n'
            '        def Sphere "Buoy" (\n            prepend apiSchemas = ["PhysicsRigidBodyAPI", "PhysicsMassAPI", '
            '"PhysicsCollisionAPI"]\n        )\n        {\n            float physics:mass = 12\n'
            "            double radius = 0.4\n            vector3f physics:velocity = (1, 0, 0)\n"
            "            vector3f physics:angularVelocity = (0, 0, 90)\n        }\n    }\n")
    (spec,) = read_bodies(stage_file(tmp_path, text, kg=0.5))
    assert spec.shape == "sphere" and spec.radius == pytest.approx(0.4)
    assert spec.mass == pytest.approx(6.0)  # kilogramsPerUnit = 0.5
    # velocities are in the parent's frame (rotated 90 deg about Y: x -> -z); deg/s -> rad/s
    np.testing.assert_allclose(spec.linear_velocity, [0, 0, -1], atol=1e-7)
    np.testing.assert_allclose(spec.angular_velocity, [np.pi / 2, 0, 0], atol=1e-7)


@pytest.mark.parametrize("body_attrs,collider_api,collider_mass,expect", [
    ("float physics:mass = 80\n        float physics:density = 300", '"PhysicsCollisionAPI", "PhysicsMassAPI"',
     "float physics:mass = 50", ("mass", 80.0)),
    ("float physics:density = 300", '"PhysicsCollisionAPI", "PhysicsMassAPI"', "float physics:mass = 50",
     ("mass", 50.0)),
    ("float physics:density = 300", '"PhysicsCollisionAPI", "PhysicsMassAPI"', "float physics:density = 700",
     ("density", 700.0)),
    ("float physics:density = 300\n        float physics:mass = 0", '"PhysicsCollisionAPI"', "", ("density", 300.0)),
])
def test_mass_precedence(tmp_path, body_attrs, collider_api, collider_mass, expect):
    text = box_body(body_attrs=body_attrs, collider_api=collider_api,
                    collider_attrs=f"double size = 1\n            {collider_mass}")
    (spec,) = read_bodies(stage_file(tmp_path, text))
    assert getattr(spec, expect[0]) == pytest.approx(expect[1])
    assert getattr(spec, "mass" if expect[0] == "density" else "density") is None


def test_disabled_body_is_skipped_and_body_prims_selects(tmp_path):
    text = box_body("A") + box_body("B", body_attrs="float physics:density = 400\n        bool physics:rigidBodyEnabled = 0")
    path = stage_file(tmp_path, text)
    assert [b.name for b in read_bodies(path)] == ["A"]
    assert read_bodies(path, body_prims=["/World/A"])[0].prim_path == "/World/A"


# --------------------------------------------------------------------------------------------
# bad input


BAD = [
    (box_body(body_api='"PhysicsMassAPI"', body_attrs="custom double warpwater:linear_drag = 1"),
     "carries body attributes .*no PhysicsRigidBodyAPI"),
    (box_body(body_attrs="float physics:density = -5"), "physics:density must be a finite value > 0.*-5"),
    (box_body(body_attrs="float physics:mass = nan"), "physics:mass must be a finite value"),
    (box_body(body_attrs="float physics:density = 0"), "has no mass"),
    (box_body(body_api='"PhysicsRigidBodyAPI"'), "authors physics:density but has no PhysicsMassAPI"),
    (box_body(collider_api=""), "no collision shape.*lack it"),
    (box_body(collider_attrs="double size = -1"), "half_extents must be > 0"),
    (box_body(collider_attrs="double size = 0"), "half_extents must be > 0"),
    (box_body(collider_attrs='double size = 1\n            float3 xformOp:scale = (1, 0, 1)\n'
              '            uniform token[] xformOpOrder = ["xformOp:scale"]'), "zero scale"),
    (box_body(collider_type="Cylinder", collider_attrs="double radius = 1"), "Cylinder; collision shapes must be"),
    (box_body(collider_type="Sphere", collider_attrs='double radius = 1\n            float3 xformOp:scale = (1, 2, 1)\n'
              '            uniform token[] xformOpOrder = ["xformOp:scale"]'), "non-uniform scale"),
    (box_body(ops='        quatd xformOp:orient = (0, 0, 0, 0)\n        uniform token[] xformOpOrder = ["xformOp:orient"]\n'),
     "/World/Crate is a zero quaternion"),
    (box_body(ops='        double3 xformOp:translate = (nan, 0, 0)\n        uniform token[] xformOpOrder = ["xformOp:translate"]\n'),
     "xformOp:translate of /World/Crate must be finite.*nan, 0, 0"),
    (box_body(body_attrs="float physics:density = 500\n        custom double warpwater:lineardrag = 1"),
     "unknown attribute warpwater:lineardrag"),
    (box_body(body_attrs="float physics:density = 500\n        custom double warpwater:linear_drag = -1"),
     "linear_drag must be >= 0"),
    (box_body(body_attrs="float physics:density = 500\n        bool physics:kinematicEnabled = 1"), "kinematic"),
    (box_body(collider_type="Mesh", collider_attrs="point3f[] points = [(0,0,0), (1,0,0), (0,1,0), (0,0,1)]\n"
              "            int[] faceVertexCounts = [3, 3, 3, 3]\n"
              "            int[] faceVertexIndices = [0, 2, 1, 0, 1, 3, 0, 3, 2, 0, 1, 2]"), "not watertight|wound"),
    (box_body() + '    def PhysicsScene "Physics"\n    {\n        vector3f physics:gravityDirection = (0, 0, -1)\n    }\n',
     "gravityDirection must be \\(0, -1, 0\\)"),
]


@pytest.mark.parametrize("text,message", BAD, ids=[f"bad{i}" for i in range(len(BAD))])
def test_bad_bodies_are_clear_errors(tmp_path, text, message):
    path = stage_file(tmp_path, text)
    with pytest.raises(WarpwaterError, match=message):
        read_bodies(path)
        read_body_solver(path)


def test_two_colliders_and_bad_up_axis_and_missing_schema(tmp_path):
    two = box_body().replace('        def Cube "Collision"', '        def Sphere "Extra" (\n            prepend '
                                                                 'apiSchemas = ["PhysicsCollisionAPI"]\n        )\n'
                                                                 '        {\n        }\n        def Cube "Collision"')
    with pytest.raises(WarpwaterError, match="2 collision shapes"):
        read_bodies(stage_file(tmp_path, two))
    with pytest.raises(WarpwaterError, match='upAxis must be "Y" or "Z", got \'X\''):
        read_bodies(stage_file(tmp_path, box_body(), up="X"))
    plain = '    def Xform "Crate"\n    {\n    }\n'
    with pytest.raises(WarpwaterError, match="/World/Crate .*no PhysicsRigidBodyAPI"):
        read_bodies(stage_file(tmp_path, plain), body_prims=["/World/Crate"])
    with pytest.raises(WarpwaterError, match="missing USD prim /World/Nope"):
        read_bodies(stage_file(tmp_path, plain), body_prims=["/World/Nope"])


# --------------------------------------------------------------------------------------------
# scenes with bodies


def _check_simulated(out, scene, frames):
    assert validate_stage(out) == []
    stage = Usd.Stage.Open(out)
    for body, path in zip(scene.bodies, body_prim_paths(scene.bodies)):
        prim = stage.GetPrimAtPath(path)
        assert prim.HasAPI(UsdPhysics.RigidBodyAPI) and prim.HasAPI(UsdPhysics.MassAPI)
        assert any(c.HasAPI(UsdPhysics.CollisionAPI) for c in prim.GetChildren())
        times, pos, ori = read_body_frames(out, path)
        np.testing.assert_array_equal(times, np.arange(frames))
        assert np.all(np.isfinite(pos)) and np.all(np.isfinite(ori))
        np.testing.assert_allclose(np.linalg.norm(ori, axis=1), 1.0, atol=1e-6)
    return stage


@pytest.mark.parametrize("asset", ["crates_lake.usda", "hull_sea.usda"])
def test_assets_load_and_simulate(tmp_path, asset):
    src = os.path.join(ASSETS, asset)
    assert validate_stage(src) == []
    scene = ww.load_scene(src)
    assert scene.bodies and scene.meshes == []  # the hull mesh is a body, not scenery
    frames = 24
    out = ww.simulate(ww.scene.with_overrides(scene, resolution=9), tmp_path / "out.usdc", frames=frames,
                      progress=False)
    _check_simulated(out, scene, frames)
    # every body stays afloat: its centre within its own size of the water surface under it
    water = scene.water[0].model
    for body in scene.bodies:
        _, pos, ori = read_body_frames(out, body.prim_path)
        eta = ww.bodies.query_water(water, pos[-1:, [0, 2]], t=(frames - 1) / scene.fps).numpy()["height"][0]
        assert abs(pos[-1, 1] - eta) < 1.5, (body.name, pos[-1], eta)
    again = ww.load_scene(out)  # what was written reads back as the same bodies
    assert [b.prim_path for b in again.bodies] == [b.prim_path for b in scene.bodies]
    for a, b in zip(scene.bodies, again.bodies):
        np.testing.assert_allclose(b.position, a.position, atol=1e-5)


def test_default_scene_demo_bodies(tmp_path):
    scene = ww.default_scene(resolution=9)
    assert {b.shape for b in scene.bodies} == {"box", "sphere", "capsule"}
    assert len({b.density for b in scene.bodies if b.shape == "box"}) == 3
    out = ww.simulate(scene, tmp_path / "demo.usda", frames=3, progress=False)
    stage = _check_simulated(out, scene, 3)
    assert stage.GetPrimAtPath("/World/PhysicsScene").IsA(UsdPhysics.Scene)
    _, pos, _ = read_body_frames(out, "/World/Bodies/Crate")
    assert not np.allclose(pos[0], pos[-1])  # the crate moves with the waves
    assert ww.default_scene(bodies=False).bodies == []


def test_bodies_float_on_the_water_under_them(tmp_path):
    """Two flat lakes at different levels side by side: each body settles on the one under it."""
    lakes = [ww.WaterBody(FlatWater(level=0.0), prim_path="/World/Low", size=(20.0, 20.0), center=(0.0, 0.0),
                          resolution=(3, 3)),
             ww.WaterBody(FlatWater(level=2.0), prim_path="/World/High", size=(20.0, 20.0), center=(30.0, 0.0),
                          resolution=(3, 3))]
    boxes = [BodySpec("box", density=500.0, half_extents=(0.5, 0.5, 0.5), position=(x, y, 0.0), name=n)
             for x, y, n in ((0.0, 0.3, "OnLow"), (30.0, 2.3, "OnHigh"), (100.0, 0.3, "Outside"))]
    scene = ww.Scene(water=lakes, bodies=boxes, fps=10.0, body_solver=BodySolverSettings(linear_drag=4.0))
    assert [ww.scene.water_index_for(scene, b.position) for b in boxes] == [0, 1, None]
    with pytest.warns(UserWarning, match="body Outside .* over no water"):
        out = ww.simulate(scene, tmp_path / "two.usda", frames=80, progress=False)
    finals = [read_body_frames(out, f"/World/Bodies/{b.name}")[1][-1, 1] for b in boxes]
    # density 500: draft = half the height, so the centre sits at the water level (settled to 1 mm)
    np.testing.assert_allclose(finals[:2], [0.0, 2.0], atol=1e-3)
    # over no water: free fall, semi-implicit Euler y_N = y_0 - g h^2 N (N + 1) / 2 (N = 79 frames x 4 substeps)
    h, n = 0.1 / 4, 79 * 4
    # (float32 steps: <= N ulp(|y| ~ 123 m) / 2 = 316 x 4e-6 m = 1.2e-3 m)
    assert finals[2] == pytest.approx(0.3 - 9.81 * h * h * n * (n + 1) / 2, abs=1.2e-3)


def test_unstable_frame_rate_is_refused_before_writing(tmp_path):
    scene = ww.Scene(water=[ww.WaterBody(FlatWater(), size=(10.0, 10.0), resolution=(3, 3))],
                     bodies=[BodySpec("box", density=50.0, half_extents=(1.0, 0.05, 1.0), name="Raft")],
                     body_solver=BodySolverSettings(substeps=1, max_substeps=2), fps=1.0)
    out = tmp_path / "raft.usda"
    with pytest.raises(WarpwaterError, match=re.escape("dt=1 s needs") + ".*use dt <="):
        ww.simulate(scene, out, frames=3, progress=False)
    assert not out.exists()


def test_static_water_mesh_is_still_water_at_its_height(tmp_path, rng):
    """Bodies on a 'static' water mesh float on still water at the mesh's mean world height."""
    level = rng.uniform(-2.0, 2.0)
    x, z = np.meshgrid(np.linspace(-5, 5, 3), np.linspace(-5, 5, 3))
    points = np.column_stack([x.ravel(), np.full(9, level), z.ravel()])
    faces = np.array([[0, 3, 1], [1, 3, 4], [1, 4, 2], [2, 4, 5], [3, 6, 4], [4, 6, 7], [4, 7, 5], [5, 7, 8]])
    pool = ww.WaterBody(None, prim_path="/World/Pool", rest_points=points, faces=faces,
                        uvs=np.zeros((9, 2)))
    box = BodySpec("box", density=500.0, half_extents=(0.4, 0.4, 0.4), position=(0.0, level + 0.2, 0.0), name="B")
    scene = ww.Scene(water=[pool], bodies=[box], fps=10.0, body_solver=BodySolverSettings(linear_drag=4.0))
    out = ww.simulate(scene, tmp_path / "pool.usda", frames=60, progress=False)
    assert validate_stage(out) == []
    assert read_body_frames(out, "/World/Bodies/B")[1][-1, 1] == pytest.approx(level, abs=2e-3)

"""USD writer/reader round trips, validation, atomic saves and error messages.

Precision: USD stores points, normals, uv, primvars and Camera/Light attributes as float32
(point3f[], normal3f[], texCoord2f[], float[], float), so float64 inputs come back rounded to
float32: exactly ``x.astype(np.float32)``, i.e. within a relative 2**-24 ~ 6e-8 of the input.
Transforms (matrix4d), time codes and warpwater:* model attributes (double, double2, ...) are
float64 and come back exactly; camera/sun directions are recomputed from the float64 matrix,
so they match to ~1e-12.
"""

import os
import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("pxr")

from pxr import Gf, Sdf, Usd, UsdGeom, UsdShade  # noqa: E402

from warpwater import FlatWater, LayeredWaves, WarpwaterError  # noqa: E402
from warpwater.io import (  # noqa: E402
    CameraSpec,
    StageWriter,
    SunSpec,
    WaterMaterial,
    build_water_model,
    read_scene,
    read_water_frames,
    validate_stage,
)

F32 = 2.0**-24  # float32 unit roundoff


def grid(rng, nx=5, nz=4):
    """Jittered rest grid: rest points (V, 3), uv (V, 2), triangles (F, 3)."""
    size = rng.uniform(1.0, 50.0, 2)
    u, v = np.meshgrid(np.linspace(0, 1, nx), np.linspace(0, 1, nz))
    uv = np.stack([u.ravel(), v.ravel()], 1)
    rest = np.stack([(u.ravel() - 0.5) * size[0], np.zeros(u.size), (v.ravel() - 0.5) * size[1]], 1)
    rest[:, [0, 2]] += rng.uniform(-0.1, 0.1, (u.size, 2))
    q = np.arange(nx * nz).reshape(nz, nx)
    a, b, c, d = q[:-1, :-1].ravel(), q[:-1, 1:].ravel(), q[1:, 1:].ravel(), q[1:, :-1].ravel()
    faces = np.concatenate([np.stack([a, d, c], 1), np.stack([a, c, b], 1)])
    return rest, uv, faces


def unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def every_type_attributes(rng):
    """One model attribute of each supported Python type (and the type it must come back as)."""
    return {
        "enabled": bool(rng.integers(2)),
        "octaves": int(rng.integers(-1000, 1000)),
        "seed64": int(rng.integers(2**40, 2**50)),  # > 32 bits: authored as int64
        "depth": float(rng.uniform(-100, 100)),
        "np_depth": np.float64(rng.uniform(-1, 1)),
        "spectrum": "jonswap",
        "names": ["swell", "chop", "ripples"][: int(rng.integers(1, 4))],
        "wind": (float(rng.normal()), float(rng.normal())),
        "resolution": tuple(int(v) for v in rng.integers(2, 1000, 2)),  # ints -> int2
        "tile": [int(v) for v in rng.integers(-5, 5, 3)],  # ints -> int3
        "mixed": (1, 2.5),  # ints and floats -> double2
        "origin": [float(v) for v in rng.normal(size=3)],
        "gerstner:wavelengths": rng.uniform(1, 100, int(rng.integers(1, 9))),
        "gerstner:directions": rng.normal(size=(int(rng.integers(1, 6)), 2)),
        "gerstner:amplitudes_xyz": rng.normal(size=(int(rng.integers(1, 6)), 3)),
        "gerstner:counts": rng.integers(0, 100, 4),
        "weights": [float(v) for v in rng.uniform(0, 1, 5)],  # list of 5 numbers -> double[]
    }


def assert_attributes_equal(got, expected):
    assert set(got) == set(expected)
    for name, want in expected.items():
        value = got[name]
        if isinstance(want, bool):
            assert type(value) is bool and value == want, name
        elif isinstance(want, int):
            assert type(value) is int and value == want, name
        elif isinstance(want, (float, np.floating)):
            assert type(value) is float and value == float(want), name
        elif isinstance(want, str):
            assert type(value) is str and value == want, name
        elif isinstance(want, np.ndarray):
            assert isinstance(value, np.ndarray) and value.shape == want.shape, name
            assert value.dtype == (np.int64 if want.dtype.kind in "iu" else np.float64), name
            np.testing.assert_array_equal(value, want, err_msg=name)
        elif all(isinstance(v, str) for v in want):
            assert type(value) is list and value == list(want), name
        elif len(want) in (2, 3):
            assert type(value) is tuple and value == tuple(want), name
            kind = int if all(type(v) is int for v in want) else float
            assert all(type(v) is kind for v in value), name
        else:
            assert isinstance(value, np.ndarray) and value.dtype == np.float64, name
            np.testing.assert_array_equal(value, np.asarray(want), err_msg=name)


# --------------------------------------------------------------------------------------------
# round trip


@pytest.mark.parametrize("ext", [".usda", ".usdc"])
def test_round_trip(tmp_path, rng, ext):
    rest, uv, faces = grid(rng)
    n = len(rest)
    fps = float(rng.uniform(10, 120))
    t0 = float(rng.uniform(-50, 50))
    times = [t0, t0 + 1.0, t0 + 2.5]
    frames = [(rest + rng.normal(0, 0.5, rest.shape), unit(rng.normal(size=rest.shape)), rng.uniform(0, 1, n))
              for _ in times]
    attrs = every_type_attributes(rng)
    camera = CameraSpec(position=tuple(rng.uniform(-50, 50, 3)), target=tuple(rng.uniform(-5, 5, 3)),
                        up=(0.0, 1.0, 0.0), focal_length=float(rng.uniform(10, 100)),
                        horizontal_aperture=float(rng.uniform(10, 40)), vertical_aperture=float(rng.uniform(5, 30)),
                        clipping_range=(float(rng.uniform(0.01, 1)), float(rng.uniform(100, 1e5))))
    sun = SunSpec(direction=tuple(rng.normal(size=3)), intensity=float(rng.uniform(0, 10)),
                  angle=float(rng.uniform(0, 5)), color=tuple(rng.uniform(0, 1, 3)))
    material = WaterMaterial(color=tuple(rng.uniform(0, 1, 3)), ior=1.333, opacity=float(rng.uniform(0, 1)),
                             roughness=float(rng.uniform(0, 1)))
    rock = rest * 0.3 + rng.uniform(-10, 10, 3)
    rock_color = tuple(rng.uniform(0, 1, 3))

    path = str(tmp_path / f"scene{ext}")
    w = StageWriter(path, fps=fps, start_time_code=t0)
    w.add_water("/World/Ocean/Water", faces, uv, attrs, "flat", material=material, rest_points=rest)
    for t, (pts, nrm, foam) in zip(times, frames):
        w.write_water_frame("/World/Ocean/Water", t, pts, nrm, {"foam": foam})
    w.add_camera(camera)
    w.add_sun(sun)
    rot = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    rock_xf = np.eye(4)
    rock_xf[:3, :3], rock_xf[3, :3] = rot * rng.uniform(0.5, 2.0), rng.uniform(-20, 20, 3)
    w.add_mesh("/World/Env/Rock", rock, faces, normals=np.tile([0.0, 1.0, 0.0], (n, 1)), uv=uv, color=rock_color,
               local_to_world=rock_xf)
    assert w.save() == path
    assert sorted(os.listdir(tmp_path)) == [f"scene{ext}"]  # no temp file left

    assert validate_stage(path) == []
    errors, warnings = validate_stage(path, include_warnings=True)
    assert errors == [] and isinstance(warnings, list)

    scene = read_scene(path)
    assert scene.fps == fps
    assert (scene.start_time_code, scene.end_time_code) == (times[0], times[-1])
    (water,) = scene.water
    assert water.path == "/World/Ocean/Water" and water.model_name == "flat"
    assert_attributes_equal(water.attributes, attrs)
    np.testing.assert_array_equal(water.face_indices, faces)
    np.testing.assert_array_equal(water.uv, uv.astype(np.float32))
    np.testing.assert_array_equal(water.points, rest.astype(np.float32))  # default time = rest points
    assert water.normals is None  # no rest normals were given
    np.testing.assert_array_equal(water.local_to_world, np.eye(4))
    for name in ("ior", "opacity", "roughness", "metallic"):
        assert getattr(water.material, name) == pytest.approx(getattr(material, name), rel=F32, abs=1e-30), name
    np.testing.assert_allclose(water.material.color, material.color, rtol=F32)

    fr = read_water_frames(path)
    np.testing.assert_array_equal(fr.time_codes, times)
    for i, (pts, nrm, foam) in enumerate(frames):
        np.testing.assert_array_equal(fr.points[i], pts.astype(np.float32))
        np.testing.assert_allclose(fr.points[i], pts, rtol=F32, atol=0)
        np.testing.assert_array_equal(fr.normals[i], nrm.astype(np.float32))
        np.testing.assert_array_equal(fr.primvars["foam"][i], foam.astype(np.float32))

    stage = Usd.Stage.Open(path)
    assert UsdGeom.GetStageUpAxis(stage) == "Y" and UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    assert stage.GetDefaultPrim().GetPath() == Sdf.Path("/World")
    assert stage.GetFramesPerSecond() == fps == stage.GetTimeCodesPerSecond()
    prim = stage.GetPrimAtPath("/World/Ocean/Water")
    mesh = UsdGeom.Mesh(prim)
    for attr in (mesh.GetPointsAttr(), mesh.GetNormalsAttr(), mesh.GetExtentAttr(),
                 prim.GetAttribute("primvars:foam")):
        assert list(attr.GetTimeSamples()) == times, attr.GetName()
    for t, (pts, _, _) in zip(times, frames):
        ext_t = np.asarray(mesh.GetExtentAttr().Get(t))
        np.testing.assert_array_equal(ext_t, np.stack([pts.min(0), pts.max(0)]).astype(np.float32))
    assert mesh.GetNormalsInterpolation() == "vertex"
    assert mesh.GetSubdivisionSchemeAttr().Get() == "none" and mesh.GetDoubleSidedAttr().Get()
    assert prim.GetAttribute("warpwater:model").GetTypeName() == Sdf.ValueTypeNames.Token
    assert prim.GetAttribute("warpwater:gerstner:wavelengths").GetTypeName() == Sdf.ValueTypeNames.DoubleArray
    assert prim.HasAPI(UsdShade.MaterialBindingAPI)
    shader = UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial()[0].ComputeSurfaceSource()[0]
    assert shader.GetIdAttr().Get() == "UsdPreviewSurface"
    assert shader.GetInput("ior").Get() == pytest.approx(1.333, rel=F32)
    assert shader.GetInput("opacity").Get() == pytest.approx(material.opacity, rel=F32, abs=1e-30)
    np.testing.assert_allclose(shader.GetInput("diffuseColor").Get(), material.color, rtol=F32)

    # camera: position exact, forward = normalize(target - position), up = up orthogonalised
    cam = scene.camera
    pos = np.array(camera.position)
    fwd = unit(np.array(camera.target) - pos)
    up_ref = unit(np.array(camera.up) - np.dot(camera.up, fwd) * fwd)
    np.testing.assert_allclose(cam.position, pos, rtol=0, atol=1e-12)
    np.testing.assert_allclose(unit(np.array(cam.target) - pos), fwd, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(np.array(cam.target) - pos), 10.0, rtol=1e-12)
    np.testing.assert_allclose(cam.up, up_ref, atol=1e-12)
    for name in ("focal_length", "horizontal_aperture", "vertical_aperture"):
        assert getattr(cam, name) == pytest.approx(getattr(camera, name), rel=F32)
    np.testing.assert_allclose(cam.clipping_range, camera.clipping_range, rtol=F32)
    # the authored matrix maps the camera's -Z to the view direction (row-vector convention)
    m = np.array(UsdGeom.Xformable(stage.GetPrimAtPath("/World/Camera")).ComputeLocalToWorldTransform(0))
    np.testing.assert_allclose(np.array([0.0, 0.0, -1.0, 1.0]) @ m, np.append(pos + fwd, 1.0), atol=1e-9)

    np.testing.assert_allclose(scene.sun.direction, unit(np.array(sun.direction)), atol=1e-12)
    assert scene.sun.intensity == pytest.approx(sun.intensity, rel=F32)
    assert scene.sun.angle == pytest.approx(sun.angle, rel=F32)
    np.testing.assert_allclose(scene.sun.color, sun.color, rtol=F32)
    m = np.array(UsdGeom.Xformable(stage.GetPrimAtPath("/World/Sun")).ComputeLocalToWorldTransform(0))
    np.testing.assert_allclose(np.array([0.0, 0.0, -1.0, 0.0]) @ m, np.append(unit(np.array(sun.direction)), 0),
                               atol=1e-12)

    (mesh_data,) = scene.meshes
    assert mesh_data.path == "/World/Env/Rock"
    np.testing.assert_allclose(mesh_data.local_to_world, rock_xf, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(mesh_data.points, rock.astype(np.float32))
    np.testing.assert_array_equal(mesh_data.face_indices, faces)
    np.testing.assert_array_equal(mesh_data.normals, np.tile(np.float32([0, 1, 0]), (n, 1)))
    np.testing.assert_array_equal(mesh_data.uv, uv.astype(np.float32))
    np.testing.assert_allclose(mesh_data.color, rock_color, rtol=F32)


def test_flat_water_build_model(tmp_path, rng):
    """FlatWater -> USD -> build_water_model; also a parent transform and a frame without rest points."""
    rest, uv, faces = grid(rng, 3, 3)
    model = FlatWater(level=float(rng.uniform(-2, 2)), current=tuple(rng.uniform(-1, 1, 2)))
    shift = rng.uniform(-100, 100, 3)
    path = tmp_path / "flat.usda"
    w = StageWriter(path, fps=24)
    w.add_water("/World/Pond/Water", faces, uv, model.to_attributes(), model.model_name)
    pts0 = rest + [0.0, model.level, 0.0]
    w.write_water_frame("/World/Pond/Water", 5, pts0, np.tile([0.0, 1.0, 0.0], (len(rest), 1)))
    w.set_time_range(5.0, 6.0)  # one sample, read as the rest surface (two or more: tests/io/test_roundtrip.py)
    UsdGeom.Xformable(w.stage.GetPrimAtPath("/World/Pond")).AddTranslateOp().Set(Gf.Vec3d(*shift))
    w.save()
    assert validate_stage(path) == []

    scene = read_scene(path, water_prim="/World/Pond/Water")
    assert (scene.start_time_code, scene.end_time_code) == (5.0, 6.0)
    (water,) = scene.water
    np.testing.assert_array_equal(water.points, pts0.astype(np.float32))  # earliest sample
    np.testing.assert_array_equal(water.normals, np.tile(np.float32([0, 1, 0]), (len(rest), 1)))
    np.testing.assert_allclose(water.local_to_world[3, :3], shift, rtol=0, atol=1e-12)
    built = build_water_model(water)
    assert isinstance(built, FlatWater)
    assert built.level == model.level and built.current == model.current
    ev = built.evaluate(rng.uniform(-10, 10, (4, 2)), t=1.0, device="cpu").numpy()
    # d = (0, level, 0), velocity = (u_x, 0, u_z) (float32 values)
    np.testing.assert_allclose(ev["displacement"], np.tile([0.0, model.level, 0.0], (4, 1)), rtol=F32 * 4, atol=0)
    np.testing.assert_allclose(ev["velocity"], np.tile([model.current[0], 0.0, model.current[1]], (4, 1)),
                               rtol=F32 * 4, atol=0)


def test_layered_attributes_round_trip(tmp_path, rng):
    model = LayeredWaves([FlatWater(level=float(rng.uniform(-1, 1)), current=tuple(rng.uniform(-1, 1, 2)))])
    rest, uv, faces = grid(rng, 2, 2)
    w = StageWriter(tmp_path / "layered.usda")
    w.add_water("/World/Water", faces, uv, model.to_attributes(), "layered")
    w.save()
    stage = Usd.Stage.Open(str(tmp_path / "layered.usda"))
    prim = stage.GetPrimAtPath("/World/Water")
    assert list(prim.GetAttribute("warpwater:layers").Get()) == ["flat"]
    assert prim.GetAttribute("warpwater:flat:level").GetTypeName() == Sdf.ValueTypeNames.Double
    (water,) = read_scene(tmp_path / "layered.usda").water
    assert water.attributes == model.to_attributes()
    built = build_water_model(water)
    assert isinstance(built, LayeredWaves) and isinstance(built.layers[0], FlatWater)
    assert built.to_attributes() == model.to_attributes()


# --------------------------------------------------------------------------------------------
# hand-authored stages: triangulation, static water, reader errors


def _stage(path, build):
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, "Y")
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    stage.SetDefaultPrim(UsdGeom.Xform.Define(stage, "/World").GetPrim())
    build(stage)
    stage.Save()
    return str(path)


@pytest.mark.parametrize("orientation", ["rightHanded", "leftHanded"])
def test_static_polygons_fan_triangulated(tmp_path, rng, orientation):
    counts = [3, 4, 5]
    order = rng.permutation(12)  # arbitrary vertex numbering
    polys = [order[:3], order[3:7], order[7:12]]
    points = rng.normal(size=(12, 3))

    def build(stage):
        mesh = UsdGeom.Mesh.Define(stage, "/World/Lake")
        mesh.CreatePointsAttr(points.tolist())
        mesh.CreateFaceVertexCountsAttr(counts)
        mesh.CreateFaceVertexIndicesAttr(np.concatenate(polys).tolist())
        mesh.CreateOrientationAttr(orientation)
        mesh.GetPrim().CreateAttribute("warpwater:model", Sdf.ValueTypeNames.Token, custom=True).Set("static")

    path = _stage(tmp_path / "lake.usda", build)
    (water,) = read_scene(path).water
    expected = [(p[0], p[k], p[k + 1]) for p in polys for k in range(1, len(p) - 1)]
    if orientation == "leftHanded":
        expected = [(a, c, b) for a, b, c in expected]
    np.testing.assert_array_equal(water.face_indices, np.array(expected))
    assert water.face_indices.dtype == np.int32
    np.testing.assert_array_equal(water.points, points.astype(np.float32))
    assert build_water_model(water) is None


def test_static_water_needs_mesh_and_no_parameters(tmp_path):
    def build(stage):
        x = UsdGeom.Xform.Define(stage, "/World/Sea").GetPrim()
        x.CreateAttribute("warpwater:model", Sdf.ValueTypeNames.Token, custom=True).Set("static")

    (water,) = read_scene(_stage(tmp_path / "a.usda", build)).water
    with pytest.raises(WarpwaterError, match="static.*no authored points"):
        build_water_model(water)
    water.points, water.face_indices, water.attributes = np.zeros((3, 3)), np.array([[0, 1, 2]]), {"level": 1.0}
    with pytest.raises(WarpwaterError, match="takes no warpwater: parameters"):
        build_water_model(water)


def test_unknown_model_name(tmp_path):
    def build(stage):
        x = UsdGeom.Xform.Define(stage, "/World/Sea").GetPrim()
        x.CreateAttribute("warpwater:model", Sdf.ValueTypeNames.Token, custom=True).Set("no_such_waves")

    (water,) = read_scene(_stage(tmp_path / "a.usda", build)).water
    with pytest.raises(WarpwaterError, match="unknown wave model 'no_such_waves'.*flat"):
        build_water_model(water)


def _water_xform(stage, type_name=Sdf.ValueTypeNames.Token, value="flat"):
    prim = UsdGeom.Xform.Define(stage, "/World/Sea").GetPrim()
    prim.CreateAttribute("warpwater:model", type_name, custom=True).Set(value)
    return prim


@pytest.mark.parametrize("case,pattern", [
    ("missing", "does not exist"),
    ("folder", "is a folder"),
    ("garbage", "could not be read as a USD stage"),
    ("no_water", "no water prim.*custom token warpwater:model"),
    ("missing_prim", "missing USD prim /World/Foo"),
    ("not_water_prim", "USD prim /World/Plain in .* has no warpwater:model"),
    ("model_not_token", "warpwater:model must be a token, got type string"),
    ("bad_attr_type", "warpwater:xf has unsupported type 'matrix4d'"),
    ("bad_prim_type", "carries warpwater:model but is a Scope"),
])
def test_read_errors(tmp_path, case, pattern):
    water_prim = None
    path = str(tmp_path / "s.usda")
    if case == "missing":
        path = str(tmp_path / "nope.usda")
    elif case == "folder":
        path = str(tmp_path)
    elif case == "garbage":
        with open(path, "w") as f:
            f.write("#usda 1.0\ndef Xform \"World\" {\n  this is not usda\n")
    elif case == "no_water":
        _stage(path, lambda s: UsdGeom.Mesh.Define(s, "/World/Plain"))
    elif case == "missing_prim":
        _stage(path, _water_xform)
        water_prim = "/World/Foo"
    elif case == "not_water_prim":
        _stage(path, lambda s: (_water_xform(s), UsdGeom.Mesh.Define(s, "/World/Plain")))
        water_prim = "/World/Plain"
    elif case == "model_not_token":
        _stage(path, lambda s: _water_xform(s, Sdf.ValueTypeNames.String, "flat"))
    elif case == "bad_attr_type":
        _stage(path, lambda s: _water_xform(s).CreateAttribute(
            "warpwater:xf", Sdf.ValueTypeNames.Matrix4d, custom=True).Set(Gf.Matrix4d(1.0)))
    elif case == "bad_prim_type":
        def build(s):
            p = UsdGeom.Scope.Define(s, "/World/Sea").GetPrim()
            p.CreateAttribute("warpwater:model", Sdf.ValueTypeNames.Token, custom=True).Set("flat")
        _stage(path, build)
    with pytest.raises(WarpwaterError, match=pattern):
        read_scene(path, water_prim=water_prim)


# --------------------------------------------------------------------------------------------
# validation


def test_validate_reports_errors():
    stage = Usd.Stage.CreateInMemory()
    UsdGeom.Mesh.Define(stage, "/World")
    UsdGeom.Mesh.Define(stage, "/World/Nested")
    errors = validate_stage(stage)
    joined = "\n".join(errors)
    for key in ("MissingUpAxisMetadata", "MissingMetersPerUnitMetadata", "MissingDefaultPrim", "InvalidNestedGprims"):
        assert key in joined
    assert all(e.startswith("Error:") for e in errors)


# --------------------------------------------------------------------------------------------
# atomic saves and output paths


def _small_writer(path, rng):
    rest, uv, faces = grid(rng, 2, 2)
    w = StageWriter(path)
    w.add_water("/World/Water", faces, uv, {"level": 0.5}, "flat")
    w.write_water_frame("/World/Water", 0, rest, np.tile([0.0, 1.0, 0.0], (len(rest), 1)))
    return w


@pytest.mark.parametrize("failure", ["raises", "returns_false"])
def test_failed_export_leaves_nothing(tmp_path, rng, monkeypatch, failure):
    def broken_export(layer, filename, *args, **kwargs):
        with open(filename, "w") as f:  # a partial file, as a crash mid-write would leave
            f.write("#usda 1.0\n(\n")
        if failure == "raises":
            raise RuntimeError("disk full")
        return False

    path = tmp_path / "scene.usda"
    w = _small_writer(path, rng)
    monkeypatch.setattr(Sdf.Layer, "Export", broken_export)
    with pytest.raises(RuntimeError if failure == "raises" else WarpwaterError, match="disk full|export failed"):
        w.save()
    assert os.listdir(tmp_path) == []


def test_failed_export_keeps_previous_file(tmp_path, rng, monkeypatch):
    path = tmp_path / "scene.usda"
    w = _small_writer(path, rng)
    w.save()
    before = path.read_bytes()
    w.write_water_frame("/World/Water", 1, np.zeros((4, 3)), np.tile([0.0, 1.0, 0.0], (4, 1)))

    def broken_export(layer, filename, *args, **kwargs):
        raise RuntimeError("disk full")

    monkeypatch.setattr(Sdf.Layer, "Export", broken_export)
    with pytest.raises(RuntimeError):
        w.save()
    assert os.listdir(tmp_path) == ["scene.usda"] and path.read_bytes() == before
    umask = os.umask(0)
    os.umask(umask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~umask  # not the temp file's private 0600


@pytest.mark.parametrize("case,pattern", [
    ("root_owned", "cannot create folder"),
    ("folder", "is a folder"),
    ("extension", "must end in one of .usda, .usdc, .usd"),
])
def test_unwritable_path_fails_early(tmp_path, case, pattern):
    path = {"root_owned": "/proc/warpwater-no-such-folder/scene.usda",  # /proc refuses new folders, even to root
            "folder": str(tmp_path),
            "extension": str(tmp_path / "scene.usdz")}[case]
    with pytest.raises(WarpwaterError, match=pattern):
        StageWriter(path)
    assert os.listdir(tmp_path) == []


# --------------------------------------------------------------------------------------------
# writer input errors


@pytest.mark.parametrize("attrs,pattern", [
    ({"a": None}, "unsupported type NoneType"),
    ({"a": {"b": 1}}, "unsupported type dict"),
    ({"a": []}, "empty list"),
    ({"a": np.zeros((3, 4))}, r"shape \(N,\), \(N, 2\) or \(N, 3\)"),
    ({"a": float("nan")}, "finite"),
    ({"a": np.array([1.0, np.inf])}, "finite"),
    ({"a": [1.0, "x"]}, "list of str or a list of numbers"),
    ({"a": np.array([True, False])}, "unsupported array dtype bool"),
    ({"model": 1.0}, "not 'model'"),
    ({"a b": 1.0}, "identifiers"),
    ({"gerstner:": 1.0}, "identifiers"),
])
def test_bad_model_attributes(tmp_path, rng, attrs, pattern):
    rest, uv, faces = grid(rng, 2, 2)
    w = StageWriter(tmp_path / "s.usda")
    with pytest.raises(WarpwaterError, match=pattern):
        w.add_water("/World/Water", faces, uv, attrs, "flat")
    assert not w.stage.GetPrimAtPath("/World/Water")  # nothing half-authored


def test_writer_input_errors(tmp_path, rng):
    rest, uv, faces = grid(rng, 3, 2)
    n = len(rest)
    w = StageWriter(tmp_path / "s.usda")
    with pytest.raises(WarpwaterError, match="model_name must be one of .*flat.*static"):
        w.add_water("/World/Water", faces, uv, {}, "gerstnr")
    with pytest.raises(WarpwaterError, match="'static' takes no model_attributes"):
        w.add_water("/World/Water", faces, uv, {"level": 1.0}, "static")
    with pytest.raises(WarpwaterError, match=r"face_indices must index vertices in \[0, 5\]"):
        w.add_water("/World/Water", faces + 1, uv, {}, "flat")
    with pytest.raises(WarpwaterError, match=r"face_indices must have shape \(F, 3\)"):
        w.add_water("/World/Water", faces[:, :2], uv, {}, "flat")
    with pytest.raises(WarpwaterError, match="below /World"):
        w.add_water("/Water", faces, uv, {}, "flat")
    with pytest.raises(WarpwaterError, match="material.opacity must be in"):
        w.add_water("/World/Water", faces, uv, {}, "flat", material=WaterMaterial(opacity=1.5))
    w.add_water("/World/Water", faces, uv, {}, "flat")
    with pytest.raises(WarpwaterError, match="already defined"):
        w.add_water("/World/Water", faces, uv, {}, "flat")
    with pytest.raises(WarpwaterError, match="below the gprim /World/Water"):
        w.add_mesh("/World/Water/Rock", rest, faces)
    normals = np.tile([0.0, 1.0, 0.0], (n, 1))
    with pytest.raises(WarpwaterError, match=rf"points must have shape \({n}, 3\)"):
        w.write_water_frame("/World/Water", 0, rest[:-1], normals)
    with pytest.raises(WarpwaterError, match="not a water prim of this writer"):
        w.write_water_frame("/World/Sea", 0, rest, normals)
    with pytest.raises(WarpwaterError, match="primvar names"):
        w.write_water_frame("/World/Water", 0, rest, normals, {"st": np.zeros(n)})
    with pytest.raises(WarpwaterError, match=r"primvars\['foam'\] must have shape"):
        w.write_water_frame("/World/Water", 0, rest, normals, {"foam": np.zeros(n + 1)})
    with pytest.raises(WarpwaterError, match="must not be parallel"):
        w.add_camera(CameraSpec(position=(0, 10, 0), target=(0, 0, 0)))
    with pytest.raises(WarpwaterError, match="sun.direction must be a non-zero vector"):
        w.add_sun(SunSpec(direction=(0, 0, 0)))
    with pytest.raises(WarpwaterError, match="end must be >= start"):
        w.set_time_range(3, 2)
    with pytest.raises(WarpwaterError, match="fps must be > 0"):
        StageWriter(tmp_path / "t.usda", fps=0)
    assert validate_stage(w.stage) == []  # the failed calls left a valid stage


def test_explicit_time_range_and_no_frames(tmp_path, rng):
    rest, uv, faces = grid(rng, 2, 2)
    start = float(rng.uniform(-10, 10))
    w = StageWriter(tmp_path / "a.usda", fps=25, start_time_code=start)
    w.add_water("/World/Water", faces, uv, None, "static", rest_points=rest)
    w.save()
    s = read_scene(tmp_path / "a.usda")
    assert (s.start_time_code, s.end_time_code, s.fps) == (start, start, 25.0)
    assert build_water_model(s.water[0]) is None
    held = Usd.Stage.Open(str(tmp_path / "a.usda"))  # keeps the layer in Sdf's cache
    w.set_time_range(start - 1, start + 100)
    w.save()
    s = read_scene(tmp_path / "a.usda")  # must see the replaced file, not the cached layer
    assert (s.start_time_code, s.end_time_code) == (start - 1, start + 100)
    del held


def test_import_does_not_load_pxr():
    code = "import sys, warpwater.io; assert 'pxr' not in sys.modules, 'pxr imported'"
    root = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
    subprocess.run([sys.executable, "-c", code], check=True, cwd=root)

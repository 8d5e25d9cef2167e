"""simulate -> load -> simulate again: the same points at the same times, the same image, for
every wave model on a generated grid and on an authored (transformed) mesh; the material, the
authoring file and the stage's memory are respected."""

import os

import numpy as np
import pytest

pxr = pytest.importorskip("pxr")

import warpwater as ww  # noqa: E402
from warpwater.core import WarpwaterError  # noqa: E402
from warpwater.io import (CameraSpec, StageWriter, SunSpec, WaterMaterial, read_scene, read_water_frames,  # noqa: E402
                          validate_stage)
from warpwater.io.usd import usd_attribute_value  # noqa: E402

F32 = float(np.finfo(np.float32).eps)
ASSETS = os.path.join(os.path.dirname(__file__), "..", "..", "usd_assets")


def _model_attributes(name: str, rng) -> dict:
    """Random parameters of every registered wave model (small sizes: CPU)."""
    waves = {"wavelengths": rng.uniform(3.0, 12.0, 3), "amplitudes": rng.uniform(0.05, 0.3, 3),
             "directions": rng.uniform(0.0, 360.0, 3)}
    if name == "flat":
        return {"level": float(rng.uniform(-1, 1)), "current": tuple(rng.uniform(-1, 1, 2))}
    if name == "sines":
        return {**waves, "sharpness": float(rng.uniform(0, 2)), "warp": float(rng.uniform(0, 0.5))}
    if name == "gerstner":
        return dict(waves)
    if name == "spectral":
        return {"wind_speed": float(rng.uniform(5, 12)), "fft_resolution": 64, "cascades": np.array([60.0]),
                "seed": int(rng.integers(1000)), "direction": float(rng.uniform(0, 360))}
    if name == "layered":
        return {"layers": ["gerstner", "sines"], **{f"gerstner:{k}": v for k, v in waves.items()},
                **{f"sines:{k}": v * (0.3 if k == "amplitudes" else 1.0) for k, v in waves.items()}}
    if name == "flow":
        return {"flow_values": rng.uniform(-1, 1, (4, 2)), "flow_resolution": (2, 2), "flow_size": (40.0, 40.0),
                "cycle": 2.0, "detail_amplitude": 0.05}
    raise AssertionError(name)


MODELS = ["flat", "sines", "gerstner", "spectral", "layered", "flow"]


def _authored_mesh(rng, n=7):
    """A jittered n x n sheet (local frame) and a rotation + scale + translation placing it."""
    x, z = np.meshgrid(np.linspace(-8, 8, n), np.linspace(-6, 6, n))
    pts = np.c_[x.ravel(), np.zeros(n * n), z.ravel()] + rng.uniform(-0.4, 0.4, (n * n, 3)) * [1, 0.1, 1]
    i = np.arange(n - 1)
    a = (i[None, :] + n * i[:, None]).ravel()
    faces = np.concatenate([np.c_[a, a + n, a + 1], np.c_[a + 1, a + n, a + n + 1]]).astype(np.int32)
    ang = rng.uniform(0, 2 * np.pi)
    m = np.eye(4)
    m[0, [0, 2]] = [np.cos(ang), -np.sin(ang)]
    m[2, [0, 2]] = [np.sin(ang), np.cos(ang)]
    m[:3, :3] *= rng.uniform(0.7, 1.4)
    m[3, :3] = rng.uniform(-5, 5, 3)
    return pts.astype(np.float32), faces, m


def _author_stage(path, name, attrs, kind, rng, material=None):
    """An authoring stage as a user writes it: a grid Xform with size/resolution, or a Mesh of
    their own (points as an untimed value, a transform), plus a camera and a sun."""
    from pxr import Gf, Sdf, UsdGeom

    w = StageWriter(path, fps=4.0)
    if kind == "mesh":
        pts, faces, m = _authored_mesh(rng)
        w.add_water("/World/Water", faces, rng.uniform(0, 1, (len(pts), 2)), attrs, name, material=material,
                    rest_points=pts, local_to_world=m)
    else:
        xf = UsdGeom.Xform.Define(w.stage, "/World/Water")
        prim = xf.GetPrim()
        prim.CreateAttribute("warpwater:model", Sdf.ValueTypeNames.Token, custom=True).Set(name)
        grid = {"size": (24.0, 18.0), "resolution": (9, 7), "center": tuple(rng.uniform(-2, 2, 2))}
        for key, value in {**attrs, **grid}.items():
            type_name, v = usd_attribute_value(key, value)
            prim.CreateAttribute(f"warpwater:{key}", type_name, custom=True).Set(v)
        xf.AddTranslateOp().Set(Gf.Vec3d(0.0, float(rng.uniform(-0.5, 0.5)), 0.0))
    w.add_camera(CameraSpec(position=(0.0, 9.0, -22.0), target=(0.0, 0.0, 0.0), focal_length=20.0))
    w.add_sun(SunSpec(direction=(-0.3, -0.5, 0.8)))
    return w.save()


def _render(scene, t):
    from warpwater.render.scene_adapter import SceneRenderer

    rgb, _ = SceneRenderer(scene, 24, 16, device="cpu").render(t, buffers=False)
    return rgb.numpy().copy()


@pytest.mark.parametrize("kind", ["grid", "mesh"])
@pytest.mark.parametrize("name", MODELS)
def test_simulate_load_simulate_is_the_same(tmp_path, rng, name, kind):
    """authoring stage -> simulate -> load -> simulate: the same frames; the scene and its
    output render the same image at the same time."""
    src = _author_stage(tmp_path / "scene.usda", name, _model_attributes(name, rng), kind, rng)
    scene0 = ww.load_scene(src)
    out1 = ww.simulate(scene0, tmp_path / "out1.usda", frames=3, progress=False)
    scene1 = ww.load_scene(out1)
    out2 = ww.simulate(scene1, tmp_path / "out2.usdc", frames=3, progress=False)
    assert validate_stage(out1) == [] and validate_stage(out2) == []
    a, b = read_water_frames(out1), read_water_frames(out2)
    assert list(a.time_codes) == list(b.time_codes) == [0.0, 1.0, 2.0]
    # the same float32 inputs (rest points, parameters, transform) through the same kernels:
    # equal up to a few ulp of the largest coordinate
    tol = 8 * F32 * float(np.abs(a.points).max())
    np.testing.assert_allclose(b.points, a.points, rtol=0, atol=tol)
    np.testing.assert_allclose(b.normals, a.normals, rtol=0, atol=8 * F32)
    assert not np.allclose(a.points[0], a.points[2]) or name == "flat"  # the water moves
    w0, w1 = scene0.water[0], scene1.water[0]
    assert (w1.rest_points is None) == (w0.rest_points is None) == (kind == "grid")
    np.testing.assert_array_equal(w1.local_to_world, w0.local_to_world)
    if kind == "mesh":
        np.testing.assert_array_equal(w1.rest_points, w0.rest_points)  # not the displaced frame 0
        # the first frame is the rest surface displaced once: a mesh of amplitude-sized waves
        d = np.abs(a.points[0] - w0.rest_points).max()
        assert d < 1.5 * (1.0 + 0.3 * 3 * 4), d
    else:
        assert (w1.size, w1.resolution, w1.center) == (w0.size, w0.resolution, w0.center)
    assert w1.material is None and w0.material is None
    img0, img1 = _render(scene0, 0.5), _render(scene1, 0.5)
    assert img0.max() > 0
    # the same scene traced twice: identical up to float32 round-off of the ray arithmetic
    np.testing.assert_allclose(img1, img0, rtol=1e-5, atol=1e-6)


def test_static_mesh_round_trip_keeps_points_and_normals(tmp_path, rng):
    pts, faces, m = _authored_mesh(rng)
    normals = rng.normal(size=pts.shape)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    body = ww.WaterBody(None, rest_points=pts, faces=faces, normals=normals.astype(np.float32), local_to_world=m)
    scene = ww.Scene(water=[body], camera=CameraSpec(position=(0, 9, -22), target=(0, 0, 0)), sun=SunSpec())
    out1 = ww.simulate(scene, tmp_path / "a.usda", frames=2, progress=False)
    again = ww.load_scene(out1).water[0]
    assert again.model is None
    np.testing.assert_array_equal(again.rest_points, pts)
    np.testing.assert_allclose(again.normals, normals, rtol=0, atol=F32)
    np.testing.assert_array_equal(again.local_to_world, m)
    np.testing.assert_allclose(_render(ww.load_scene(out1), 0.0), _render(scene, 0.0), rtol=1e-5, atol=1e-6)


def test_animated_mesh_without_rest_surface_is_refused(tmp_path, rng):
    """Two frames of points and no untimed default: the earliest frame is already displaced."""
    pts, faces, _ = _authored_mesh(rng)
    w = StageWriter(tmp_path / "old.usda")
    w.add_water("/World/Water", faces, rng.uniform(0, 1, (len(pts), 2)), {"level": 0.5}, "flat")
    for f in range(2):
        w.write_water_frame("/World/Water", f, pts + [0, 0.5, 0], np.tile([0.0, 1.0, 0.0], (len(pts), 1)))
    path = w.save()
    with pytest.raises(WarpwaterError, match="no untimed default.*rest surface"):
        read_scene(path)


def test_material_is_carried_as_the_scene_has_it(tmp_path, rng):
    """No material in, none bound out (renderers keep their default); a material in, the same out."""
    from pxr import Usd, UsdShade

    attrs = _model_attributes("sines", rng)
    mat = WaterMaterial(color=tuple(rng.uniform(0, 0.5, 3)), opacity=0.6, ior=1.34, roughness=0.2)
    for k, material in enumerate((None, mat)):
        src = _author_stage(tmp_path / f"scene{k}.usda", "sines", attrs, "mesh", rng, material=material)
        out = ww.simulate(ww.load_scene(src), tmp_path / f"out{k}.usda", frames=2, progress=False)
        stage = Usd.Stage.Open(out)
        prim = stage.GetPrimAtPath("/World/Water")
        bound = UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial()[0]
        assert bool(bound) == (material is not None)
        got = ww.load_scene(out).water[0].material
        if material is None:
            assert got is None
        else:
            np.testing.assert_allclose(got.color, mat.color, rtol=F32)
            assert (got.opacity, got.ior, got.roughness) == pytest.approx((0.6, 1.34, 0.2), rel=F32)


@pytest.mark.parametrize("asset", sorted(os.listdir(ASSETS)))
def test_every_asset_and_its_output_render_the_same(tmp_path, asset):
    """Each shipped scene and its simulated output, rendered at the same time (bodies: frame 0,
    where the written track starts at the authored pose; a foam field too: its foam exists only in
    the output, from frame 1 on)."""
    scene = ww.scene.with_overrides(ww.load_scene(os.path.join(ASSETS, asset)), resolution=9)
    out = ww.simulate(scene, tmp_path / "out.usdc", frames=2, fps=4.0, progress=False)
    again = ww.load_scene(out)
    t = 0.0 if scene.bodies or any(w.foam_sim is not None for w in scene.water) else 0.25
    np.testing.assert_allclose(_render(again, t), _render(scene, t), rtol=1e-4, atol=1e-5)


def test_bodies_round_trip(tmp_path):
    """The bodies' poses of a re-simulated output are those of the first run."""
    from warpwater.bodies import BodySpec
    from warpwater.io.usd_physics import read_body_frames

    lake = ww.WaterBody(ww.waves.GerstnerWaves.from_attributes(
        {"wavelengths": np.array([9.0]), "amplitudes": np.array([0.3]), "directions": np.array([20.0])}),
        size=(30.0, 30.0), resolution=(5, 5))
    boxes = [BodySpec("box", density=500.0, half_extents=(0.5, 0.4, 0.3), position=(1.0, 0.0, 2.0), name="Box")]
    scene = ww.Scene(water=[lake], bodies=boxes, fps=12.0)
    out1 = ww.simulate(scene, tmp_path / "a.usda", frames=6, progress=False)
    out2 = ww.simulate(ww.load_scene(out1), tmp_path / "b.usda", frames=6, progress=False)
    _, p1, q1 = read_body_frames(out1, "/World/Bodies/Box")
    _, p2, q2 = read_body_frames(out2, "/World/Bodies/Box")
    # the second run starts from frame 0 as written (float64 pose round trip through USD):
    # float32 stepping from the same start
    np.testing.assert_allclose(p2, p1, rtol=0, atol=1e-5)
    np.testing.assert_allclose(q2, q1, rtol=0, atol=1e-5)


SCENERY = '''#usda 1.0
(
    upAxis = "Y"
    metersPerUnit = 1
    defaultPrim = "World"
    timeCodesPerSecond = 8
)
def Xform "World"
{
    def Xform "Pond"
    {
        custom token warpwater:model = "sines"
        custom double[] warpwater:wavelengths = [4, 7]
        custom double[] warpwater:amplitudes = [0.1, 0.2]
        custom double[] warpwater:directions = [20, 110]
        custom double2 warpwater:size = (12, 12)
        custom int2 warpwater:resolution = (9, 9)
    }
    def Mesh "Panel" (prepend apiSchemas = ["MaterialBindingAPI"])
    {
        int[] faceVertexCounts = [4]
        int[] faceVertexIndices = [0, 1, 2, 3]
        point3f[] points = [(-3, -0.5, 2), (3, -0.5, 2), (3, 3, 2), (-3, 3, 2)]
        texCoord2f[] primvars:uvset = [(0, 0), (1, 0), (1, 1), (0, 1)] (interpolation = "vertex")
        rel material:binding = </World/Mat>
    }
    def Mesh "Lift"
    {
        int[] faceVertexCounts = [4]
        int[] faceVertexIndices = [0, 1, 2, 3]
        point3f[] points.timeSamples = { 0: [(-2, -1, -3), (-2, -1, -1), (0, -1, -1), (0, -1, -3)],
                                         8: [(-2, 1, -3), (-2, 1, -1), (0, 1, -1), (0, 1, -3)] }
    }
    def Material "Mat"
    {
        token outputs:surface.connect = </World/Mat/PS.outputs:surface>
        def Shader "PS"
        {
            uniform token info:id = "UsdPreviewSurface"
            color3f inputs:diffuseColor.connect = </World/Mat/Tex.outputs:rgb>
            color3f inputs:emissiveColor = (0.05, 0.02, 0.01)
            token outputs:surface
        }
        def Shader "Tex"
        {
            uniform token info:id = "UsdUVTexture"
            asset inputs:file = @tex/wall.npy@
            float2 inputs:st.connect = </World/Mat/St.outputs:result>
            token inputs:wrapS = "clamp"
            float4 inputs:scale = (0.8, 0.9, 1.1, 1)
            float3 outputs:rgb
        }
        def Shader "St"
        {
            uniform token info:id = "UsdPrimvarReader_float2"
            string inputs:varname = "uvset"
            float2 outputs:result
        }
    }
    def DomeLight "Sky"
    {
        asset inputs:texture:file = @tex/sky.npy@
        float inputs:intensity = 1.5
        color3f inputs:color = (0.9, 1, 0.8)
        float3 xformOp:rotateXYZ = (0, 35, 0)
        uniform token[] xformOpOrder = ["xformOp:rotateXYZ"]
    }
    def Camera "Camera"
    {
        matrix4d xformOp:transform = ( (1, 0, 0, 0), (0, 0.8944271910, -0.4472135955, 0), (0, 0.4472135955, 0.8944271910, 0), (0, 5, -9, 1) )
        uniform token[] xformOpOrder = ["xformOp:transform"]
    }
}
'''


def test_textures_dome_and_animated_scenery_render_the_same_after_simulate(tmp_path, rng):
    """Scenery textures (another primvar name), emissive colour, a textured dome light and a
    time-sampled mesh are carried: scene and output (in another folder, another fps) render alike."""
    (tmp_path / "src" / "tex").mkdir(parents=True)
    np.save(tmp_path / "src" / "tex" / "wall.npy", rng.integers(0, 256, (4, 6, 3)).astype(np.uint8))
    np.save(tmp_path / "src" / "tex" / "sky.npy", rng.uniform(0.1, 2.0, (16, 32, 3)).astype(np.float32))
    src = tmp_path / "src" / "scene.usda"
    src.write_text(SCENERY)
    scene = ww.load_scene(src)
    out = ww.simulate(scene, tmp_path / "out" / "o.usdc", frames=6, fps=10.0, progress=False)
    assert validate_stage(out) == []
    again = ww.load_scene(out)
    assert again.dome is not None and again.dome.texture_file == scene.dome.texture_file
    panel = next(m for m in again.meshes if m.path == "/World/Panel")
    assert panel.diffuse_texture is not None and panel.diffuse_texture.varname == "uvset"
    np.testing.assert_allclose(panel.emissive_color, (0.05, 0.02, 0.01), rtol=F32)
    lift = next(m for m in again.meshes if m.path == "/World/Lift")
    np.testing.assert_array_equal(lift.point_time_codes, [0.0, 10.0])  # 1 s at 10 codes/s
    for t in (0.0, 0.4, 1.5):
        np.testing.assert_allclose(_render(again, t), _render(scene, t), rtol=1e-5, atol=1e-6)


def test_static_mesh_without_normals_renders_the_same_after_simulate(tmp_path, rng):
    """A static water mesh with no authored normals: the scene gets area-weighted normals from
    its winding (surface/normals.py), simulate writes those, so the output renders the same (the
    old code wrote +y normals: up to ~1% off)."""
    pts, faces, m = _authored_mesh(rng)
    pts[:, 1] += rng.uniform(-0.3, 0.3, len(pts))  # not flat: its normals are not +y
    w = StageWriter(tmp_path / "scene.usda", fps=4.0)
    w.add_water("/World/Water", faces, rng.uniform(0, 1, (len(pts), 2)), {}, "static", rest_points=pts,
                local_to_world=m)
    w.add_camera(CameraSpec(position=(0.0, 9.0, -22.0), target=(0.0, 0.0, 0.0), focal_length=20.0))
    w.add_sun(SunSpec(direction=(-0.3, -0.5, 0.8)))
    scene0 = ww.load_scene(w.save())
    assert scene0.water[0].normals is None
    scene1 = ww.load_scene(ww.simulate(scene0, tmp_path / "out.usdc", frames=2, progress=False))
    np.testing.assert_array_equal(_render(scene1, 0.25), _render(scene0, 0.25))


@pytest.mark.parametrize("name", ["static", "sines", "spectral"])
def test_water_optics_survive_simulate(tmp_path, rng, name):
    """Optics authored on the scene (preset + values, on a static mesh and on wave models) are
    written by simulate and read back equal; the output renders like the scene."""
    from warpwater.io.water_optics import WaterOptics

    optics = WaterOptics(preset="clear", ior=float(rng.uniform(1.1, 1.5)), absorption=tuple(rng.uniform(0, 1, 3)),
                         scattering=tuple(rng.uniform(0, 1, 3)), phase_g=float(rng.uniform(-0.9, 0.9)))
    pts, faces, m = _authored_mesh(rng)
    w = StageWriter(tmp_path / "scene.usda", fps=4.0)
    attrs = {} if name == "static" else _model_attributes(name, rng)
    # authored normals: a static mesh without them renders with area-weighted normals while
    # simulate writes WaterSurface's (a 1% difference unrelated to optics)
    normals = np.tile(np.float32([0.0, 1.0, 0.0]), (len(pts), 1))
    w.add_water("/World/Water", faces, rng.uniform(0, 1, (len(pts), 2)), attrs, name, rest_points=pts,
                rest_normals=normals, local_to_world=m, optics=optics)
    w.add_camera(CameraSpec(position=(0.0, 9.0, -22.0), target=(0.0, 0.0, 0.0), focal_length=20.0))
    w.add_sun(SunSpec(direction=(-0.3, -0.5, 0.8)))
    scene0 = ww.load_scene(w.save())
    assert scene0.water[0].optics == optics  # double3 / double: exact
    out = ww.simulate(scene0, tmp_path / "out.usdc", frames=2, progress=False)
    scene1 = ww.load_scene(out)
    assert scene1.water[0].optics == optics
    img0, img1 = _render(scene0, 0.25), _render(scene1, 0.25)
    np.testing.assert_allclose(img1, img0, rtol=1e-5, atol=1e-6)  # as test_simulate_load_simulate_is_the_same
    from warpwater.render.scene_adapter import SceneRenderer

    r = SceneRenderer(scene1, 8, 6, device="cpu")
    assert r.render_scene.water.ior == optics.ior and r.optics_note is None  # every optics property set

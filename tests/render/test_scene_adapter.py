"""Scene / USD -> renderer: camera, sun, dome light, textures, time-sampled scenery, bad input."""

import math
import os

import numpy as np
import pytest

pytest.importorskip("pxr")

from warpwater.core import WATER_IOR, WarpwaterError  # noqa: E402
from warpwater.render.image import save_png  # noqa: E402
from warpwater.render.scene_adapter import SceneRenderer, load_render_scene, render_png  # noqa: E402
from warpwater.render.texture import srgb_to_linear  # noqa: E402

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
POOL = os.path.join(REPO, "usd_assets", "pool_static.usda")

HEADER = '#usda 1.0\n(\n    upAxis = "Y"\n    metersPerUnit = 1\n    defaultPrim = "World"\n    timeCodesPerSecond = 24\n)\n'


def water_quad(y=-100.0, half=0.5, extra=""):
    return f'''
    def Mesh "Water" {extra}
    {{
        custom token warpwater:model = "static"
        int[] faceVertexCounts = [4]
        int[] faceVertexIndices = [0, 1, 2, 3]
        point3f[] points = [({-half}, {y}, {-half}), ({-half}, {y}, {half}), ({half}, {y}, {half}), ({half}, {y}, {-half})]
    }}
'''


def camera(matrix, focal=50.0, h_ap=36.0):
    rows = ", ".join("(" + ", ".join(f"{v:.17g}" for v in r) + ")" for r in matrix)
    return f'''
    def Camera "Camera"
    {{
        float focalLength = {focal}
        float horizontalAperture = {h_ap}
        float verticalAperture = 20.25
        matrix4d xformOp:transform = ( {rows} )
        uniform token[] xformOpOrder = ["xformOp:transform"]
    }}
'''


def write_stage(tmp_path, body, name="scene.usda"):
    path = tmp_path / name
    path.write_text(HEADER + 'def Xform "World"\n{\n' + body + "\n}\n")
    return str(path)


def look_matrix(position, forward, up):
    """USD camera matrix rows (right, up, -forward, position) for a camera looking along ``forward``."""
    f = np.asarray(forward, float) / np.linalg.norm(forward)
    r = np.cross(f, up)
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3], m[3, :3] = r, u, -f, position
    return m


# --------------------------------------------------------------------------------------------


def test_camera_and_sun_come_from_the_stage():
    from pxr import Gf, Usd, UsdGeom

    r = SceneRenderer.from_usd(POOL, 48, 27, "cpu")
    stage = Usd.Stage.Open(POOL)
    cam_m = np.array(UsdGeom.Xformable(stage.GetPrimAtPath("/World/Camera")).ComputeLocalToWorldTransform(0))
    cam = r.camera
    np.testing.assert_allclose(np.array(cam.position), cam_m[3, :3], atol=1e-6)
    np.testing.assert_allclose(np.array(cam.forward), -cam_m[2, :3] / np.linalg.norm(cam_m[2, :3]), atol=1e-6)
    np.testing.assert_allclose(np.array(cam.up), cam_m[1, :3] / np.linalg.norm(cam_m[1, :3]), atol=1e-6)
    assert cam.tan_half_fov_x == pytest.approx(36.0 / (2 * 20.0), rel=1e-6)  # FOV = 2 atan(h_ap / 2f)
    assert cam.tan_half_fov_y == pytest.approx(36.0 / (2 * 20.0) * 27 / 48, rel=1e-6)  # square pixels
    sun_m = np.array(Gf.Matrix4d(UsdGeom.Xformable(stage.GetPrimAtPath("/World/Sun")).ComputeLocalToWorldTransform(0)))
    np.testing.assert_allclose(r.sun.direction, sun_m[2, :3] / np.linalg.norm(sun_m[2, :3]), atol=1e-6)  # +Z: towards the light
    assert r.sun.angular_radius == pytest.approx(math.radians(0.53) / 2, rel=1e-6)  # inputs:angle = diameter
    assert r.sun.irradiance == pytest.approx((3.0, 3.0, 3.0))
    assert r.notes == []


def _bilinear_np(img, st, wrap="clamp"):
    """float64 USD-convention bilinear lookup ((0, 0) = bottom-left), clamped."""
    h, w = img.shape[:2]
    x = st[..., 0] * w - 0.5
    y = (1.0 - st[..., 1]) * h - 0.5
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    fx, fy = (x - x0)[..., None], (y - y0)[..., None]

    def at(r, c):
        return img[np.clip(r, 0, h - 1), np.clip(c, 0, w - 1)]

    top = (1 - fx) * at(y0, x0) + fx * at(y0, x0 + 1)
    bottom = (1 - fx) * at(y0 + 1, x0) + fx * at(y0 + 1, x0 + 1)
    return (1 - fy) * top + fy * bottom


@pytest.mark.parametrize("ext", [".png", ".npy"])
def test_emissive_texture_through_st_lands_on_the_analytic_pixels(tmp_path, rng, ext):
    """An emissive UsdUVTexture (8-bit sRGB image, scale and bias) on a quad facing the camera:
    every pixel shows the texture at the st of the point its ray hits (diffuse 0: no lighting).
    (.png needs Pillow; a uint8 .npy is read as the same 8-bit sRGB data without it.)"""
    tex8 = rng.integers(0, 256, (5, 7, 3)).astype(np.uint8)
    if ext == ".png":
        pytest.importorskip("PIL")
        save_png(tmp_path / "tex.png", tex8)
    else:
        np.save(tmp_path / "tex.npy", tex8)
    scale = rng.uniform(0.5, 2.0, 3)
    bias = rng.uniform(0.0, 0.2, 3)
    dist = float(rng.uniform(2.5, 4.0))
    quad = f'''
    def Mesh "Panel" (prepend apiSchemas = ["MaterialBindingAPI"])
    {{
        int[] faceVertexCounts = [4]
        int[] faceVertexIndices = [0, 1, 2, 3]
        point3f[] points = [(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)]
        texCoord2f[] primvars:st = [(0, 0), (1, 0), (1, 1), (0, 1)] (interpolation = "vertex")
        rel material:binding = </World/Mat>
    }}
    def Material "Mat"
    {{
        token outputs:surface.connect = </World/Mat/PS.outputs:surface>
        def Shader "PS"
        {{
            uniform token info:id = "UsdPreviewSurface"
            color3f inputs:diffuseColor = (0, 0, 0)
            color3f inputs:emissiveColor.connect = </World/Mat/Tex.outputs:rgb>
            token outputs:surface
        }}
        def Shader "Tex"
        {{
            uniform token info:id = "UsdUVTexture"
            asset inputs:file = @tex{ext}@
            float2 inputs:st.connect = </World/Mat/St.outputs:result>
            token inputs:wrapS = "clamp"
            token inputs:wrapT = "clamp"
            float4 inputs:scale = ({scale[0]:.9g}, {scale[1]:.9g}, {scale[2]:.9g}, 1)
            float4 inputs:bias = ({bias[0]:.9g}, {bias[1]:.9g}, {bias[2]:.9g}, 0)
            float3 outputs:rgb
        }}
        def Shader "St"
        {{
            uniform token info:id = "UsdPrimvarReader_float2"
            string inputs:varname = "st"
            float2 outputs:result
        }}
    }}
'''
    m = look_matrix((0.0, 0.0, dist), (0.0, 0.0, -1.0), (0.0, 1.0, 0.0))
    path = write_stage(tmp_path, water_quad() + quad + camera(m, focal=80.0))
    w, h = 20, 14
    with pytest.warns(UserWarning, match="no sun"):
        r = SceneRenderer.from_usd(path, w, h, "cpu")
    rgb, buf = r.render(0.0)
    assert (buf["material_id"].numpy() == 0).all()  # the panel fills the view
    # float64 pinhole: d = f + x tan_x r + y tan_y u, hit on z = 0
    tx = 36.0 / (2 * 80.0)
    ty = tx * h / w
    jj, ii = np.meshgrid(np.arange(w), np.arange(h))
    x = (2 * (jj + 0.5) / w - 1) * tx * dist
    y = (1 - 2 * (ii + 0.5) / h) * ty * dist
    st = np.stack([(x + 1) / 2, (y + 1) / 2], axis=-1)
    expected = _bilinear_np(srgb_to_linear(tex8 / 255.0), st) * scale + bias
    # float32 texel arithmetic and st from float32 barycentrics (~1e-6)
    np.testing.assert_allclose(rgb.numpy(), expected, rtol=1e-4, atol=1e-5)


def _dome_stage(tmp_path, angle_y, tex_name="sky.npy"):
    dome = f'''
    def DomeLight "Sky"
    {{
        asset inputs:texture:file = @{tex_name}@
        float inputs:intensity = 2
        float inputs:exposure = 1
        color3f inputs:color = (0.5, 1, 0.25)
        float3 xformOp:rotateXYZ = (0, {angle_y}, 0)
        uniform token[] xformOpOrder = ["xformOp:rotateXYZ"]
    }}
'''
    return write_stage(tmp_path, water_quad() + dome + camera(look_matrix((0, 1, 0), (0, 0, -1), (0, 1, 0))),
                       f"dome{angle_y}.usda")


@pytest.mark.parametrize("angle_y", [0.0, 90.0, -30.0])
def test_dome_texture_orientation_follows_openexr_and_the_dome_transform(tmp_path, rng, angle_y):
    """A lat-long dome (OpenEXR convention: column u looks along longitude pi - 2 pi u, lon 0 = +Z,
    lon pi/2 = +X; row 0 = +Y) with 8 colour blocks in u: a lookup towards each block's centre
    direction, rotated by the dome's xform, returns that block's colour x color x 2 x 2^1."""
    blocks = rng.uniform(0.1, 1.0, (8, 3))
    img = np.repeat(blocks, 16, axis=0)[None].repeat(64, axis=0)  # (64, 128, 3)
    np.save(tmp_path / "sky.npy", img.astype(np.float32))
    r = SceneRenderer.from_usd(_dome_stage(tmp_path, angle_y), 8, 6, "cpu")
    lon = np.pi - 2 * np.pi * (np.arange(8) + 0.5) / 8
    lat = rng.uniform(-1.0, 1.0, 8)  # rows do not matter
    d_dome = np.stack([np.cos(lat) * np.sin(lon), np.sin(lat), np.cos(lat) * np.cos(lon)], 1)
    a = np.radians(angle_y)
    rot = np.array([[np.cos(a), 0, -np.sin(a)], [0, 1, 0], [np.sin(a), 0, np.cos(a)]])  # Gf rotateY rows
    d_world = d_dome @ rot  # world = [d, 0] @ M
    got = r.environment.lookup(d_world, sun_disc=False).numpy()
    # blocks are 22.5 deg wide: cubemap bilinear filtering near their centres sees one colour
    np.testing.assert_allclose(got, blocks * np.array([0.5, 1.0, 0.25]) * 4.0, rtol=1e-5)


def test_hdr_dome_texture(tmp_path, rng):
    """A Radiance .hdr dome reads like the .npy one, with the RGBE-quantised block colours."""
    from warpwater.render.hdr import read_hdr, save_hdr

    blocks = rng.uniform(0.1, 20.0, (8, 3))  # radiance above 1: what an HDR sky holds
    save_hdr(tmp_path / "sky.hdr", np.repeat(blocks, 16, axis=0)[None].repeat(64, axis=0))
    stored = read_hdr(tmp_path / "sky.hdr")[0, 8::16]
    r = SceneRenderer.from_usd(_dome_stage(tmp_path, 0.0, "sky.hdr"), 8, 6, "cpu")
    lon = np.pi - 2 * np.pi * (np.arange(8) + 0.5) / 8
    d = np.stack([np.sin(lon), np.zeros(8), np.cos(lon)], 1)
    got = r.environment.lookup(d, sun_disc=False).numpy()
    np.testing.assert_allclose(got, stored * np.array([0.5, 1.0, 0.25]) * 4.0, rtol=1e-5)
    assert np.all(np.abs(stored - blocks) <= blocks.max(axis=1, keepdims=True) / 128)  # shared-exponent mantissa


def test_missing_textures_are_clear_errors(tmp_path):
    with pytest.raises(WarpwaterError, match=r"dome light /World/Sky texture file .*nope\.exr' does not exist"):
        SceneRenderer.from_usd(_dome_stage(tmp_path, 0.0, "nope.exr"), 8, 6, "cpu")
    quad = '''
    def Mesh "Panel" (prepend apiSchemas = ["MaterialBindingAPI"])
    {
        int[] faceVertexCounts = [3]
        int[] faceVertexIndices = [0, 1, 2]
        point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]
        texCoord2f[] primvars:st = [(0, 0), (1, 0), (0, 1)] (interpolation = "vertex")
        rel material:binding = </World/Mat>
    }
    def Material "Mat"
    {
        token outputs:surface.connect = </World/Mat/PS.outputs:surface>
        def Shader "PS"
        {
            uniform token info:id = "UsdPreviewSurface"
            color3f inputs:diffuseColor.connect = </World/Mat/Tex.outputs:rgb>
            token outputs:surface
        }
        def Shader "Tex"
        {
            uniform token info:id = "UsdUVTexture"
            asset inputs:file = @textures/gone.png@
            float3 outputs:rgb
        }
    }
'''
    path = write_stage(tmp_path, water_quad() + quad, "tex.usda")
    with pytest.raises(WarpwaterError, match=r"scene mesh /World/Panel: texture file \(UsdUVTexture /World/Mat/Tex "
                                             r"inputs:file = @textures/gone.png@\) .*gone.png' does not exist"):
        SceneRenderer.from_usd(path, 8, 6, "cpu")


@pytest.mark.filterwarnings("ignore:the scene has no sun")
def test_time_sampled_scenery_moves_with_t(tmp_path, rng):
    """Points sampled at time codes 0 and 24 (1 s at 24 codes/s) move from y0 to y1: the depth
    below a camera looking straight down follows the linear interpolation, held after the end."""
    y0, y1 = -float(rng.uniform(1.0, 2.0)), -float(rng.uniform(2.5, 4.0))
    pts = lambda y: f"[(-5, {y}, -5), (-5, {y}, 5), (5, {y}, 5), (5, {y}, -5)]"  # noqa: E731
    body = f'''
    def Mesh "Lift"
    {{
        int[] faceVertexCounts = [4]
        int[] faceVertexIndices = [0, 1, 2, 3]
        point3f[] points.timeSamples = {{ 0: {pts(y0)}, 24: {pts(y1)} }}
    }}
'''
    m = look_matrix((0.0, 5.0, 0.0), (0.0, -1.0, 0.0), (0.0, 0.0, -1.0))
    r = SceneRenderer.from_usd(write_stage(tmp_path, water_quad(-100.0) + body + camera(m)), 9, 7, "cpu")
    for t, y in ((0.0, y0), (0.25, y0 + 0.25 * (y1 - y0)), (0.8, y0 + 0.8 * (y1 - y0)), (3.0, y1), (-1.0, y0)):
        _, buf = r.render(t)
        assert buf["depth"].numpy()[3, 4] == pytest.approx(5.0 - y, abs=1e-5)


def test_defaults_for_missing_camera_and_sun_are_announced(tmp_path):
    path = write_stage(tmp_path, water_quad(0.0, 3.0))
    with pytest.warns(UserWarning) as rec:
        r = SceneRenderer.from_usd(path, 16, 9, "cpu")
    assert len(r.notes) == 2 and any("no camera" in n for n in r.notes) and any("no sun" in n for n in r.notes)
    assert {str(w.message) for w in rec} == set(r.notes)
    _, buf = r.render(0.0)
    assert buf["water_mask"].numpy()[4, 8] == 1  # the default camera looks at the water


def test_water_material_sets_optics_and_the_in_scatter_colour(tmp_path, rng):
    """diffuseColor rho of the water's UsdPreviewSurface is its body reflectance: under a uniform
    dome of radiance L and no sun, E_down = pi L and the in-scatter radiance is rho L."""
    rho = rng.uniform(0.0, 1.0, 3)
    ior, rough = float(rng.uniform(1.2, 1.5)), float(rng.uniform(0.05, 0.5))
    k = float(rng.uniform(0.5, 2.0))
    body = water_quad(0.0, 1.0, '(prepend apiSchemas = ["MaterialBindingAPI"])').replace(
        "    }\n", "        rel material:binding = </World/WaterMat>\n    }\n", 1)
    body += f'''
    def Material "WaterMat"
    {{
        token outputs:surface.connect = </World/WaterMat/PS.outputs:surface>
        def Shader "PS"
        {{
            uniform token info:id = "UsdPreviewSurface"
            color3f inputs:diffuseColor = ({rho[0]:.9g}, {rho[1]:.9g}, {rho[2]:.9g})
            float inputs:ior = {ior:.9g}
            float inputs:roughness = {rough:.9g}
            token outputs:surface
        }}
    }}
    def DomeLight "Sky"
    {{
        float inputs:intensity = {k:.9g}
    }}
'''
    body += camera(look_matrix((0, 3, -3), (0, -1, 1), (0, 1, 0)))
    r = SceneRenderer.from_usd(write_stage(tmp_path, body), 8, 6, "cpu")
    water = r.render_scene.water
    assert water.ior == pytest.approx(ior, rel=1e-6) and water.roughness == pytest.approx(rough, rel=1e-6)
    # SH of a constant environment is exact: E(up) = pi L (float32)
    np.testing.assert_allclose(water.scatter_color, rho * k, rtol=1e-5, atol=1e-7)
    assert max(r.sun.irradiance) == 0.0  # a dome without a DistantLight: no sun
    rgb, _ = r.render(0.0)
    assert np.isfinite(rgb.numpy()).all()


def test_bad_water_meshes_are_rejected(tmp_path):
    fin = '''
    def Mesh "Water"
    {
        custom token warpwater:model = "static"
        int[] faceVertexCounts = [3, 3, 3]
        int[] faceVertexIndices = [0, 1, 2, 0, 1, 3, 0, 1, 4]
        point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 0, 1), (0, 0, -1), (0, 1, 0)]
    }
'''
    path = write_stage(tmp_path, fin)
    with pytest.raises(WarpwaterError, match=r"water prim /World/Water is not manifold: 1 edge"):
        SceneRenderer.from_usd(path, 8, 6, "cpu")
    flat = '''
    def Mesh "Water"
    {
        custom token warpwater:model = "static"
        int[] faceVertexCounts = [3]
        int[] faceVertexIndices = [0, 1, 2]
        point3f[] points = [(0, 0, 0), (1, 0, 0), (2, 0, 0)]
    }
'''
    with pytest.raises(WarpwaterError, match="all 1 triangles have zero area"):
        SceneRenderer.from_usd(write_stage(tmp_path, flat, "flat.usda"), 8, 6, "cpu")


def test_render_png_writes_an_image_and_checks_its_path(tmp_path):
    scene, _ = load_render_scene(POOL)
    out = render_png(scene, 0.0, tmp_path / "pool.png", width=24, height=14, device="cpu")
    data = open(out, "rb").read()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and int.from_bytes(data[16:20], "big") == 24
    with pytest.raises(WarpwaterError, match="must end in .png"):
        render_png(scene, 0.0, tmp_path / "pool.jpg", width=8, height=8, device="cpu")
    with pytest.raises(WarpwaterError, match="width must be an integer in"):
        render_png(scene, 0.0, tmp_path / "x.png", width=0, height=8, device="cpu")
    assert sorted(os.listdir(tmp_path)) == ["pool.png"]


def test_pool_floor_is_seen_refracted_through_the_static_water():
    """pool_static: the floor is 1.8 m under a water sheet; where the primary ray meets the water
    first, the refracted ray lands on the floor at the Snell position (flat middle, normals up)."""
    r = SceneRenderer.from_usd(POOL, 40, 24, "cpu")
    _, buf = r.render(0.0)
    mask = buf["water_mask"].numpy().astype(bool)
    rp = buf["water_refracted_position"].numpy()
    dist = buf["water_refracted_distance"].numpy()
    assert mask.sum() > 100
    hit = mask & np.isfinite(dist)
    assert hit.sum() > 50
    # the refracted segment starts eps (1 + max |p|) ~ 1e-4 m below the hit (ray_epsilon 2e-5)
    np.testing.assert_allclose(rp[hit][:, 1], -1.8, atol=3e-4)
    wp_ = buf["water_position"].numpy()[hit].astype(np.float64)
    wn = buf["water_normal"].numpy()[hit].astype(np.float64)
    cam = np.array(r.camera.position, np.float64)
    d = wp_ - cam
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    cos_i = -np.sum(d * wn, axis=1)
    t = (rp[hit] - wp_) / dist[hit][:, None]
    cos_t = -np.sum(t * wn, axis=1)
    # Snell: sin_t = sin_i / n (the normal is the interpolated authored one)
    np.testing.assert_allclose(np.sqrt(1 - cos_t**2), np.sqrt(1 - cos_i**2) / WATER_IOR, atol=2e-4)

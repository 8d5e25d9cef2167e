"""read_scene's renderer inputs: dome light, UsdUVTexture-driven colours through primvars:st,
emissiveColor, per-corner texture coordinates of every interpolation, time-sampled scenery points.

USD stores texCoord2f / point3f / color3f as float32, so values come back as x.astype(float32).
"""

import os

import numpy as np
import pytest

pytest.importorskip("pxr")

from warpwater.io import read_scene  # noqa: E402

WATER = '''
    def Mesh "Water"
    {
        custom token warpwater:model = "static"
        int[] faceVertexCounts = [4]
        int[] faceVertexIndices = [0, 1, 2, 3]
        point3f[] points = [(-1, 0, -1), (-1, 0, 1), (1, 0, 1), (1, 0, -1)]
    }
'''


def stage(tmp_path, body: str, name="scene.usda") -> str:
    path = tmp_path / name
    path.write_text('#usda 1.0\n(\n    upAxis = "Y"\n    metersPerUnit = 1\n    defaultPrim = "World"\n'
                    '    timeCodesPerSecond = 24\n)\n\ndef Xform "World"\n{\n' + WATER + body + "\n}\n")
    return str(path)


def fmt(values):
    return "[" + ", ".join("(" + ", ".join(f"{v:.17g}" for v in row) + ")" for row in np.atleast_2d(values)) + "]"


def textured_quad(st_values, interpolation, orientation="rightHanded", connect="diffuseColor", extra=""):
    return f'''
    def Mesh "Quad" (prepend apiSchemas = ["MaterialBindingAPI"])
    {{
        int[] faceVertexCounts = [4, 3]
        int[] faceVertexIndices = [0, 1, 2, 3, 0, 2, 4]
        uniform token orientation = "{orientation}"
        point3f[] points = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (2, 0, 0)]
        texCoord2f[] primvars:uvset = {fmt(st_values)} (interpolation = "{interpolation}")
        rel material:binding = </World/Mat>
    }}
    def Material "Mat"
    {{
        token outputs:surface.connect = </World/Mat/PS.outputs:surface>
        def Shader "PS"
        {{
            uniform token info:id = "UsdPreviewSurface"
            color3f inputs:{connect}.connect = </World/Mat/Tex.outputs:rgb>
            {extra}
            token outputs:surface
        }}
        def Shader "Tex"
        {{
            uniform token info:id = "UsdUVTexture"
            asset inputs:file = @tex.png@
            float2 inputs:st.connect = </World/Mat/Reader.outputs:result>
            token inputs:wrapS = "clamp"
            token inputs:wrapT = "mirror"
            float4 inputs:scale = (2, 3, 4, 1)
            float4 inputs:bias = (0.1, 0.2, 0.3, 0)
            token inputs:sourceColorSpace = "raw"
            float3 outputs:rgb
        }}
        def Shader "Reader"
        {{
            uniform token info:id = "UsdPrimvarReader_float2"
            string inputs:varname = "uvset"
            float2 outputs:result
        }}
    }}
'''


# triangulation of counts [4, 3], indices [0 1 2 3 | 0 2 4]: fan (0 1 2) (0 2 3) | (0 2 4);
# face-vertex (corner) ids (0 1 2) (0 2 3) (4 5 6); leftHanded flips each to (a c b)
TRI_CORNERS = np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6]])
TRI_VERTS = np.array([[0, 1, 2], [0, 2, 3], [0, 2, 4]])
TRI_FACE = np.array([0, 0, 1])


@pytest.mark.parametrize("interpolation", ["faceVarying", "vertex", "uniform", "constant"])
@pytest.mark.parametrize("orientation", ["rightHanded", "leftHanded"])
def test_texture_coordinates_per_corner(tmp_path, rng, interpolation, orientation):
    n = {"faceVarying": 7, "vertex": 5, "uniform": 2, "constant": 1}[interpolation]
    st = rng.uniform(-1.0, 2.0, (n, 2))
    path = stage(tmp_path, textured_quad(st, interpolation, orientation))
    (mesh,) = read_scene(path).meshes
    ids = {"faceVarying": TRI_CORNERS, "vertex": TRI_VERTS, "uniform": TRI_FACE[:, None].repeat(3, 1),
           "constant": np.zeros((3, 3), int)}[interpolation]
    if orientation == "leftHanded":
        ids = ids[:, [0, 2, 1]]
        assert np.array_equal(mesh.face_indices, TRI_VERTS[:, [0, 2, 1]])
    np.testing.assert_array_equal(mesh.face_uv, st.astype(np.float32)[ids])
    tex = mesh.diffuse_texture
    assert tex.file == os.path.join(str(tmp_path), "tex.png") and tex.authored == "tex.png"
    assert (tex.wrap_s, tex.wrap_t, tex.color_space, tex.channel, tex.varname) == ("clamp", "mirror", "raw", "rgb",
                                                                                   "uvset")
    assert tex.scale == (2.0, 3.0, 4.0) and tex.bias == pytest.approx((0.1, 0.2, 0.3))
    assert tex.shader == "/World/Mat/Tex" and mesh.emissive_texture is None


def test_emissive_texture_constant_emission_and_fallbacks(tmp_path, rng):
    e = rng.uniform(0.0, 5.0, 3)
    body = textured_quad(rng.uniform(0, 1, (5, 2)), "vertex", connect="emissiveColor",
                         extra=f"color3f inputs:diffuseColor = ({e[1] / 5:.6f}, 0.25, 0.5)")
    (mesh,) = read_scene(stage(tmp_path, body)).meshes
    assert mesh.diffuse_texture is None and mesh.emissive_texture.file.endswith("tex.png")
    assert mesh.color == pytest.approx((e[1] / 5, 0.25, 0.5), abs=1e-6)
    assert mesh.emissive_color == (0.0, 0.0, 0.0)  # connected: no constant
    body2 = textured_quad(rng.uniform(0, 1, (5, 2)), "vertex",
                          extra=f"color3f inputs:emissiveColor = ({e[0]:.9g}, {e[1]:.9g}, {e[2]:.9g})")
    (mesh2,) = read_scene(stage(tmp_path, body2, "b.usda")).meshes
    np.testing.assert_allclose(mesh2.emissive_color, e, rtol=1e-6)
    assert mesh2.diffuse_texture is not None


def test_untextured_mesh_has_no_texture_fields(tmp_path):
    body = '''
    def Mesh "Plain"
    {
        int[] faceVertexCounts = [3]
        int[] faceVertexIndices = [0, 1, 2]
        point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]
        color3f[] primvars:displayColor = [(0.2, 0.4, 0.6)]
    }
'''
    (mesh,) = read_scene(stage(tmp_path, body)).meshes
    assert mesh.diffuse_texture is None and mesh.emissive_texture is None and mesh.face_uv is None
    assert mesh.point_samples is None and mesh.point_time_codes is None
    assert mesh.color == pytest.approx((0.2, 0.4, 0.6)) and mesh.emissive_color == (0.0, 0.0, 0.0)
    assert read_scene(stage(tmp_path, body, "c.usda")).dome is None


def test_time_sampled_scenery_points(tmp_path, rng):
    times = np.sort(rng.choice(np.arange(0, 100), 3, replace=False)).astype(float)
    frames = rng.uniform(-3, 3, (3, 3, 3))
    samples = ", ".join(f"{t:g}: {fmt(f)}" for t, f in zip(times, frames))
    body = f'''
    def Mesh "Moving"
    {{
        int[] faceVertexCounts = [3]
        int[] faceVertexIndices = [0, 1, 2]
        point3f[] points.timeSamples = {{ {samples} }}
    }}
'''
    (mesh,) = read_scene(stage(tmp_path, body)).meshes
    np.testing.assert_array_equal(mesh.point_time_codes, times)
    np.testing.assert_array_equal(mesh.point_samples, frames.astype(np.float32))
    np.testing.assert_array_equal(mesh.points, frames[0].astype(np.float32))  # earliest sample


def test_dome_light(tmp_path, rng):
    intensity, exposure = rng.uniform(0.1, 5.0), rng.uniform(-2.0, 2.0)
    color = rng.uniform(0.2, 1.0, 3)
    angle = float(rng.uniform(-180, 180))
    body = f'''
    def DomeLight "Sky"
    {{
        asset inputs:texture:file = @env/sky.exr@
        token inputs:texture:format = "latlong"
        float inputs:intensity = {intensity:.9g}
        float inputs:exposure = {exposure:.9g}
        color3f inputs:color = ({color[0]:.9g}, {color[1]:.9g}, {color[2]:.9g})
        float3 xformOp:rotateXYZ = (0, {angle:.9g}, 0)
        uniform token[] xformOpOrder = ["xformOp:rotateXYZ"]
    }}
'''
    dome = read_scene(stage(tmp_path, body)).dome
    assert dome.path == "/World/Sky"
    assert dome.texture_file == os.path.join(str(tmp_path), "env", "sky.exr")  # anchored: the file is missing
    assert dome.texture_format == "latlong"
    assert dome.intensity == pytest.approx(intensity, rel=1e-6) and dome.exposure == pytest.approx(exposure, abs=1e-6)
    np.testing.assert_allclose(dome.color, color, rtol=1e-6)
    a = np.radians(angle)
    rot_y = np.array([[np.cos(a), 0, -np.sin(a)], [0, 1, 0], [np.sin(a), 0, np.cos(a)]])  # Gf row-vector
    np.testing.assert_allclose(dome.local_to_world[:3, :3], rot_y, atol=1e-6)
    body2 = '''
    def DomeLight "Plain"
    {
        float inputs:intensity = 0.5
    }
'''
    plain = read_scene(stage(tmp_path, body2, "p.usda")).dome
    assert plain.texture_file is None and plain.intensity == 0.5 and plain.color == (1.0, 1.0, 1.0)


def test_texture_without_file_is_an_error(tmp_path):
    from warpwater.core import WarpwaterError

    body = textured_quad(np.zeros((5, 2)), "vertex").replace("asset inputs:file = @tex.png@", "")
    with pytest.raises(WarpwaterError, match="UsdUVTexture /World/Mat/Tex has no inputs:file"):
        read_scene(stage(tmp_path, body))

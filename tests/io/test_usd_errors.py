"""Clean reader failures and asset paths: every shipped water prim builds its model; misspelt
attributes are named with the closest accepted name; broken files and layers end in one
WarpwaterError naming the file (and line), without USD's C++ symbols; textures and flow maps
resolve relative to the layer that authors them."""

import glob
import os
import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("pxr")

import warpwater as ww  # noqa: E402
from warpwater import WarpwaterError  # noqa: E402
from warpwater.io import build_water_model, read_scene  # noqa: E402
from warpwater.io.usd_units import BODY_UNITS, MODEL_UNITS, SOLVER_UNITS  # noqa: E402

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
ASSETS = sorted(glob.glob(os.path.join(ROOT, "usd_assets", "*.usda")))
HEADER = '#usda 1.0\n(\n    upAxis = "Y"\n    metersPerUnit = 1\n    defaultPrim = "World"\n)\n'


def water_stage(tmp_path, attrs: str, model: str = "gerstner", name: str = "s.usda") -> str:
    path = tmp_path / name
    path.write_text(HEADER + 'def Xform "World"\n{\n    def Xform "Water"\n    {\n'
                    f'        custom token warpwater:model = "{model}"\n{attrs}    }}\n}}\n')
    return str(path)


# --------------------------------------------------------------------------------------------
# build_water_model over the shipped assets; the unit table


@pytest.mark.parametrize("asset", ASSETS, ids=[os.path.basename(a) for a in ASSETS])
def test_every_shipped_water_prim_builds_its_model(asset):
    scene = read_scene(asset)
    loaded = ww.load_scene(asset)
    assert len(scene.water) == len(loaded.water) >= 1
    for data, body in zip(scene.water, loaded.water):
        model = build_water_model(data)
        assert (model is None) == (body.model is None)
        if model is not None:  # the same model load_scene simulates
            a, b = model.to_attributes(), body.model.to_attributes()
            assert sorted(a) == sorted(b)
            for k in a:
                np.testing.assert_array_equal(np.asarray(a[k]), np.asarray(b[k]), err_msg=k)


def test_unit_table_knows_every_attribute_a_model_writes():
    """Drift check: each model's own attributes (to_attributes) have a dimension in the table."""
    from warpwater.bodies.spec import BodySolverSettings
    from warpwater.io.usd_physics import BODY_ATTRIBUTES
    from warpwater.waves.base import registered_models

    for asset in ASSETS:
        for data in read_scene(asset).water:
            model = build_water_model(data)
            layers = getattr(model, "layers", [model]) if model is not None else []
            for layer in layers:
                missing = set(layer.to_attributes()) - set(MODEL_UNITS[layer.model_name])
                assert not missing, (layer.model_name, missing)
    assert set(MODEL_UNITS) | {"layered"} == set(registered_models())
    assert set(BODY_UNITS) == set(BODY_ATTRIBUTES)
    assert set(SOLVER_UNITS) == set(BodySolverSettings().to_attributes())


# --------------------------------------------------------------------------------------------
# misspelt attributes


def test_misspelt_required_attribute_is_named(tmp_path):
    path = water_stage(tmp_path, "        custom double warpwater:wind_sped = 7\n"
                                 "        custom double warpwater:direction = 30\n")
    with pytest.raises(WarpwaterError) as err:
        build_water_model(read_scene(path).water[0])
    msg = str(err.value)
    assert "needs warpwater:wavelengths" in msg  # the model's own message stays
    assert "unknown attribute warpwater:wind_sped (did you mean warpwater:wind_speed?)" in msg
    assert "accepted: " in msg and "warpwater:steepness" in msg
    assert "warpwater:size" not in msg.split("accepted: ")[1]  # grid attributes are not the model's


def test_misspelt_layer_attribute_is_named(tmp_path):
    path = water_stage(tmp_path, '        custom token[] warpwater:layers = ["sines"]\n'
                                 "        custom int warpwater:sines:octavs = 4\n", model="layered")
    with pytest.raises(WarpwaterError, match=r"warpwater:sines:octavs \(did you mean warpwater:sines:octaves\?\)"):
        build_water_model(read_scene(path).water[0])


def test_misspelt_body_attribute_suggests_the_name(tmp_path):
    from warpwater.io.usd_physics import read_bodies

    path = water_stage(tmp_path, "", model="flat")
    text = open(path).read().rstrip()[:-1] + (
        '    def Cube "Crate" (\n        prepend apiSchemas = ["PhysicsRigidBodyAPI", "PhysicsMassAPI", '
        '"PhysicsCollisionAPI"]\n    )\n    {\n        float physics:density = 500\n'
        '        custom double warpwater:quadratic_dragg = 1\n    }\n}\n')
    open(path, "w").write(text)
    with pytest.raises(WarpwaterError, match=r"warpwater:quadratic_dragg \(did you mean warpwater:quadratic_drag\?\)"
                                             r"; accepted: warpwater:linear_drag"):
        read_bodies(path)


# --------------------------------------------------------------------------------------------
# broken files and layers


BAD_POINTS = HEADER + 'def Xform "World"\n{\n    def Mesh "M"\n    {\n        point3f[] points = [(0, 0, 0), (1, 0, 0)\n' \
                      '    }\n}\n'


def _assert_clean(msg: str, *needles):
    assert "pxrInternal" not in msg and "Error in '" not in msg and "::" not in msg, msg
    assert "\n" not in msg, msg
    for n in needles:
        assert n in msg, (n, msg)


def test_syntax_error_names_file_and_line(tmp_path):
    path = tmp_path / "bad.usda"
    path.write_text(BAD_POINTS)
    with pytest.raises(WarpwaterError) as err:
        read_scene(str(path))
    _assert_clean(str(err.value), str(path), "line 12, column 5", "syntax error")


@pytest.mark.parametrize("arc", ["sublayer", "reference", "payload", "broken_reference"])
def test_layers_that_do_not_open_are_one_error(tmp_path, arc):
    (tmp_path / "bad.usda").write_text(BAD_POINTS)
    target = "bad.usda" if arc == "broken_reference" else "missing.usda"
    meta = f"    subLayers = [@{target}@]\n" if arc == "sublayer" else ""
    prim_meta = {"reference": f" (\n    references = @{target}@\n)", "broken_reference": f" (\n    references = @{target}@\n)",
                 "payload": f" (\n    payload = @{target}@\n)"}.get(arc, "")
    path = tmp_path / "s.usda"
    path.write_text(HEADER.replace(")\n", meta + ")\n", 1) + f'def Xform "World"{prim_meta}\n{{\n'
                    '    def Xform "Water"\n    {\n        custom token warpwater:model = "flat"\n    }\n}\n')
    with pytest.raises(WarpwaterError) as err:
        read_scene(str(path))
    needles = [str(path), target] + (["line 12, column 5"] if arc == "broken_reference" else [])
    _assert_clean(str(err.value), *needles)


def test_cli_prints_one_clean_error(tmp_path):
    """`warpwater simulate` of a stage with a missing sublayer: exit 2, one line, no USD warnings."""
    path = tmp_path / "s.usda"
    path.write_text(HEADER.replace(")\n", "    subLayers = [@gone.usda@]\n)\n", 1) + 'def Xform "World" {}\n')
    proc = subprocess.run([sys.executable, "-m", "warpwater", "simulate", str(path), "--out", str(tmp_path / "o.usda")],
                          capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert proc.returncode == 2, proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) <= 2 and "gone.usda" in proc.stderr and "Warning" not in proc.stderr, proc.stderr
    _assert_clean(lines[-1])
    assert not (tmp_path / "o.usda").exists()


# --------------------------------------------------------------------------------------------
# asset paths relative to the layer that authors them


def _textured_library(folder):
    """A layer in ``folder`` with a textured quad whose texture path is relative to that layer."""
    os.makedirs(os.path.join(folder, "tex"), exist_ok=True)
    open(os.path.join(folder, "tex", "wood.png"), "wb").write(b"not read here")
    text = HEADER + '''def Xform "Lib"
{
    def Mesh "Quad" (
        prepend apiSchemas = ["MaterialBindingAPI"]
    )
    {
        int[] faceVertexCounts = [4]
        int[] faceVertexIndices = [0, 1, 2, 3]
        point3f[] points = [(0, 0, 0), (1, 0, 0), (1, 0, 1), (0, 0, 1)]
        texCoord2f[] primvars:st = [(0, 0), (1, 0), (1, 1), (0, 1)] (interpolation = "vertex")
        rel material:binding = </Lib/Looks/Wood>
    }
    def Scope "Looks"
    {
        def Material "Wood"
        {
            token outputs:surface.connect = </Lib/Looks/Wood/Surface.outputs:surface>
            def Shader "Surface"
            {
                uniform token info:id = "UsdPreviewSurface"
                color3f inputs:diffuseColor.connect = </Lib/Looks/Wood/Tex.outputs:rgb>
                token outputs:surface
            }
            def Shader "Tex"
            {
                uniform token info:id = "UsdUVTexture"
                asset inputs:file = @tex/wood.png@
                asset inputs:missing = @tex/none.png@
                float3 outputs:rgb
            }
            def Shader "Gone"
            {
                uniform token info:id = "UsdUVTexture"
                asset inputs:file = @./tex/gone.png@
                float3 outputs:rgb
            }
        }
    }
    def Xform "River"
    {
        custom string warpwater:flow_map = "maps/flow.npy"
    }
}
'''
    path = os.path.join(folder, "lib.usda")
    open(path, "w").write(text)
    return path


@pytest.mark.parametrize("arc", ["sublayer", "reference"])
def test_texture_in_a_layer_in_another_folder_resolves_next_to_it(tmp_path, arc):
    lib = _textured_library(str(tmp_path / "library"))
    scene_dir = tmp_path / "shots" / "a"
    scene_dir.mkdir(parents=True)
    rel = os.path.relpath(lib, scene_dir)
    if arc == "sublayer":
        text = HEADER.replace(")\n", f"    subLayers = [@{rel}@]\n)\n", 1) + \
            'def Xform "World"\n{\n    def Xform "Water"\n    {\n        custom token warpwater:model = "flat"\n' \
            '    }\n}\n'
    else:
        text = HEADER + f'def Xform "World"\n{{\n    def Xform "Set" (\n        references = @{rel}@</Lib>\n    )\n' \
            '    {\n    }\n    def Xform "Water"\n    {\n        custom token warpwater:model = "flat"\n    }\n}\n'
    path = scene_dir / "shot.usda"
    path.write_text(text)
    scene = read_scene(str(path))
    quad = next(m for m in scene.meshes if m.path.endswith("Quad"))
    assert quad.diffuse_texture.file == os.path.join(str(tmp_path), "library", "tex", "wood.png")
    assert quad.diffuse_texture.authored == "tex/wood.png"


def test_missing_texture_is_anchored_to_its_layer(tmp_path):
    from pxr import Usd

    from warpwater.io.usd_stage import resolve_asset

    lib = _textured_library(str(tmp_path / "library"))
    stage = Usd.Stage.Open(lib)
    gone = stage.GetPrimAtPath("/Lib/Looks/Wood/Gone").GetAttribute("inputs:file")
    assert resolve_asset(gone, gone.Get(), "gone") == os.path.join(str(tmp_path), "library", "tex", "gone.png")


def test_flow_map_path_resolves_relative_to_its_layer(tmp_path):
    """warpwater:flow_map authored in a referenced layer in another folder names a file there
    (scene.load_scene gets the resolved absolute path)."""
    lib = _textured_library(str(tmp_path / "library"))
    os.makedirs(tmp_path / "library" / "maps")
    np.save(tmp_path / "library" / "maps" / "flow.npy", np.zeros((3, 4, 2)))
    scene_dir = tmp_path / "shot"
    scene_dir.mkdir()
    rel = os.path.relpath(lib, scene_dir)
    path = scene_dir / "shot.usda"
    path.write_text(HEADER + f'def Xform "World"\n{{\n    def Xform "River" (\n        references = @{rel}@</Lib/River>\n'
                    '    )\n    {\n        custom token warpwater:model = "flow"\n'
                    '        custom double2 warpwater:flow_size = (10, 5)\n    }\n}\n')
    water = read_scene(str(path)).water[0]
    assert water.attributes["flow_map"] == os.path.join(str(tmp_path), "library", "maps", "flow.npy")
    model = build_water_model(water)
    assert model.flow.resolution == (4, 3)
    assert ww.load_scene(str(path)).water[0].model.flow.resolution == (4, 3)


def test_texture_inside_a_package_is_refused(tmp_path):
    from pxr import Sdf, Usd

    from warpwater.io.usd_stage import resolve_asset

    stage = Usd.Stage.CreateInMemory()
    attr = stage.DefinePrim("/T").CreateAttribute("inputs:file", Sdf.ValueTypeNames.Asset)
    attr.Set(Sdf.AssetPath("pack.usdz[tex/wood.png]"))
    with pytest.raises(WarpwaterError, match="inside a package"):
        resolve_asset(attr, attr.Get(), "texture")


def test_cli_names_a_misspelt_attribute(tmp_path):
    """The same hint through load_scene (the read path `warpwater simulate` takes)."""
    path = water_stage(tmp_path, "        custom double warpwater:wind_sped = 7\n")
    with pytest.raises(WarpwaterError, match=r"warpwater:wind_sped \(did you mean warpwater:wind_speed\?\)"):
        ww.load_scene(path)
    proc = subprocess.run([sys.executable, "-m", "warpwater", "simulate", path, "--out", str(tmp_path / "o.usda")],
                          capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert proc.returncode == 2 and "did you mean warpwater:wind_speed?" in proc.stderr, proc.stderr


def test_io_modules_import_no_circle():
    """The module-level imports between warpwater/io modules form no cycle (usd.py re-exports
    conventions only; readers and the writer import it or the conventions, never the reverse)."""
    import ast

    folder = os.path.join(ROOT, "warpwater", "io")
    mods = {f[:-3] for f in os.listdir(folder) if f.endswith(".py")}
    graph = {}
    for m in mods:
        tree = ast.parse(open(os.path.join(folder, m + ".py")).read())
        graph[m] = {n.module.split(".")[0] for n in tree.body  # top level only: lazy imports are fine
                    if isinstance(n, ast.ImportFrom) and n.level == 1 and n.module} & mods
    state = {}

    def visit(m, stack):
        assert state.get(m) != "open", f"import circle: {' -> '.join(stack + [m])}"
        if state.get(m) == "done":
            return
        state[m] = "open"
        for d in graph[m]:
            visit(d, stack + [m])
        state[m] = "done"

    for m in sorted(mods):
        visit(m, [])
    assert "usd_read" not in graph["usd"] and "usd_write" not in graph["usd"]

"""Stage units and axes: a Z-up centimetre (or gram) copy of every shipped scene reads to the same
water, camera, sun, scenery and bodies as the Y-up metre original; metadata warpwater cannot
honour is refused; time codes are read at the stage's rate.

Tolerances: matrices, Cube sizes, Sphere/Capsule radii and warpwater: attributes are float64;
x 100 then x 0.01 (or a 90 degree turn) rounds each value at most twice, so they agree to a
relative 1e-12. Mesh points and normals are float32: the copy rounds p * 100 to float32 and the
reader rounds p' * 0.01 to float32 again, 2 roundings of 2^-24 relative each, so points agree
within 4 * 2^-24 * max|p| (a margin of 2 over the bound). Camera clipping ranges, physics:mass,
physics:density and physics:*Velocity are float: one rounding of the scaled copy, 2 * 2^-24 relative.
"""

import glob
import os

import numpy as np
import pytest

pytest.importorskip("pxr")

from pxr import Sdf, Usd, UsdGeom  # noqa: E402

import warpwater as ww  # noqa: E402
from warpwater import WarpwaterError  # noqa: E402
from warpwater.io import build_water_model, read_scene, read_water_frames, stage_units  # noqa: E402
from warpwater.io.usd_physics import quat_rotate, read_bodies, read_body_solver  # noqa: E402

from .stage_convert import convert  # noqa: E402

ASSETS = sorted(glob.glob(os.path.join(os.path.dirname(__file__), "..", "..", "usd_assets", "*.usda")))
F32 = 2.0**-24
REL = 1e-12


def _close(a, b, rtol=REL, atol=0.0, what=""):
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    scale = max(1.0, float(np.abs(b).max())) if b.size else 1.0
    np.testing.assert_allclose(a, b, rtol=0, atol=atol or rtol * scale, err_msg=what)


FROM_FLOAT32_MESHES = {"obstacle_polygon_points": 8 * F32}
"""Model attributes cut from float32 obstacle meshes (waterlines: a linear interpolation between
two float32 points, each off by <= 4 * 2^-24 of the extent, so <= 8 * 2^-24)."""


def _attrs_close(a: dict, b: dict, what: str):
    assert sorted(a) == sorted(b), what
    for k in a:
        if isinstance(b[k], (str, bool, list)) and not isinstance(b[k], np.ndarray):
            assert a[k] == b[k], f"{what}: {k}"
        else:
            _close(a[k], b[k], rtol=FROM_FLOAT32_MESHES.get(k, REL), what=f"{what}: {k}")


def _world_points(points, m):
    p = np.asarray(points, dtype=np.float64)
    m = np.asarray(m, dtype=np.float64)
    return p @ m[:3, :3] + m[3, :3]


def _body_geometry(spec) -> np.ndarray:
    """World points that pin a body's shape and pose (box corners, capsule ends, mesh vertices),
    sorted so that equal shapes parametrised differently (axes swapped) compare equal."""
    q, p = np.asarray(spec.orientation, dtype=np.float64), np.asarray(spec.position, dtype=np.float64)
    if spec.shape == "box":
        he = np.asarray(spec.half_extents)
        local = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * he
    elif spec.shape == "capsule":
        local = np.array([[0.0, -spec.half_height, 0.0], [0.0, spec.half_height, 0.0]])
    elif spec.shape == "sphere":
        local = np.zeros((1, 3))
    else:
        local = np.asarray(spec.vertices, dtype=np.float64)
    pts = quat_rotate(np.broadcast_to(q, (len(local), 4)), local) + p
    if spec.shape in ("box", "capsule"):
        pts = pts[np.lexsort(np.round(pts, 6).T[::-1])]
    return pts


def _mass(spec):
    return spec.mass if spec.mass is not None else spec.density


# --------------------------------------------------------------------------------------------
# Z-up centimetre copies of the shipped scenes


@pytest.mark.parametrize("asset", ASSETS, ids=[os.path.basename(a) for a in ASSETS])
def test_z_up_centimetre_copy_reads_the_same(tmp_path, asset):
    copy = convert(asset, str(tmp_path / "zup_cm.usda"), meters_per_unit=0.01, kilograms_per_unit=0.001)
    units = stage_units(Usd.Stage.Open(copy))
    assert (units.up_axis, units.meters_per_unit, units.kilograms_per_unit) == ("Z", 0.01, 0.001)
    a, b = read_scene(asset), read_scene(copy)
    assert [w.path for w in a.water] == [w.path for w in b.water]
    for wa, wb in zip(a.water, b.water):
        assert wa.model_name == wb.model_name
        _attrs_close(wb.attributes, wa.attributes, wa.path)
        _close(wb.local_to_world, wa.local_to_world, what=f"{wa.path} frame")
        if wa.points is not None:
            _close(wb.points, wa.points, atol=4 * F32 * np.abs(wa.points).max(), what=f"{wa.path} points")
            _close(wb.normals if wb.normals is not None else 0, wa.normals if wa.normals is not None else 0,
                   atol=4 * F32)
        for (pa, xa, fa), (pb, xb, fb) in zip(wa.obstacle_meshes, wb.obstacle_meshes):
            assert pa == pb and np.array_equal(fa, fb)
            _close(xb, xa, atol=4 * F32 * np.abs(xa).max() + 1e-12)
        ma, mb = build_water_model(wa), build_water_model(wb)
        assert (ma is None) == (mb is None)
        if ma is not None:
            _attrs_close(mb.to_attributes(), ma.to_attributes(), f"{wa.path} model")
    for ca, cb in ((a.camera, b.camera), (a.sun, b.sun)):
        assert (ca is None) == (cb is None)
        if ca is None:
            continue
        for field in ca.__dataclass_fields__:
            rtol = 2 * F32 if field == "clipping_range" else 1e-9
            _close(getattr(cb, field), getattr(ca, field), rtol=rtol, what=field)
    assert [m.path for m in a.meshes] == [m.path for m in b.meshes]
    for ma, mb in zip(a.meshes, b.meshes):
        wpa, wpb = _world_points(ma.points, ma.local_to_world), _world_points(mb.points, mb.local_to_world)
        _close(wpb, wpa, atol=4 * F32 * np.abs(wpa).max(), what=ma.path)
    ba, bb = read_bodies(asset), read_bodies(copy)
    assert [s.prim_path for s in ba] == [s.prim_path for s in bb]
    for sa, sb in zip(ba, bb):
        assert sa.shape == sb.shape
        geo_a, geo_b = _body_geometry(sa), _body_geometry(sb)
        tol = 4 * F32 * np.abs(geo_a).max() if sa.shape == "mesh" else 1e-9
        _close(geo_b, geo_a, atol=tol, what=sa.prim_path)
        if sa.shape in ("sphere", "capsule"):
            _close(sb.radius, sa.radius, what=sa.prim_path)
        _close(_mass(sb), _mass(sa), rtol=2 * F32, what=f"{sa.prim_path} mass/density")  # float physics:*
        for field in ("linear_velocity", "angular_velocity"):
            _close(getattr(sb, field), getattr(sa, field), rtol=4 * F32, what=field)
        for field in ("linear_drag", "quadratic_drag", "angular_drag", "samples_per_axis", "sample_count"):
            va, vb = getattr(sa, field), getattr(sb, field)
            assert (va is None) == (vb is None)
            if va is not None:
                _close(vb, va, what=field)
    sa, sb = read_body_solver(asset), read_body_solver(copy)
    assert (sa is None) == (sb is None)
    if sa is not None:
        _attrs_close(sb.to_attributes(), sa.to_attributes(), "solver")
        _close(sb.gravity, sa.gravity, rtol=2 * F32, what="gravity")


def test_z_up_centimetre_copy_simulates_the_same(tmp_path):
    """End to end (load_scene, simulate, read back): the same water and the same floating bodies."""
    asset = next(a for a in ASSETS if a.endswith("crates_lake.usda"))
    copy = convert(asset, str(tmp_path / "zup_cm.usda"))
    outs = []
    for src, name in ((asset, "a.usda"), (copy, "b.usda")):
        scene = ww.load_scene(src)
        outs.append(ww.simulate(scene, str(tmp_path / name), frames=3, progress=False))
    fa, fb = read_water_frames(outs[0]), read_water_frames(outs[1])
    # the same model on rest grids equal to 1e-12: float32 kernels agree to a few ulp of the 60 m grid
    _close(fb.points, fa.points, atol=1e-4)
    from warpwater.io.usd_physics import read_body_frames

    for spec in read_bodies(outs[0]):
        _, pa, qa = read_body_frames(outs[0], spec.prim_path)
        _, pb, qb = read_body_frames(outs[1], spec.prim_path)
        _close(pb, pa, atol=1e-4, what=spec.prim_path)


def test_stage_matrix_turns_z_up_into_y_up():
    from warpwater.io.usd_stage import StageUnits

    u = StageUnits(path="x", up_axis="Z", meters_per_unit=0.01)
    s = u.to_warpwater
    np.testing.assert_allclose(np.array([0.0, 0.0, 250.0, 1.0]) @ s, [0.0, 2.5, 0.0, 1.0], atol=1e-15)  # up
    np.testing.assert_allclose(np.array([0.0, 100.0, 0.0, 1.0]) @ s, [0.0, 0.0, -1.0, 1.0], atol=1e-15)
    assert np.linalg.det(s[:3, :3]) > 0  # a turn, not a mirror
    y = StageUnits(path="y")
    assert y.is_warpwater and y.points(np.ones((2, 3))) is not None


# --------------------------------------------------------------------------------------------
# stage metadata that is refused, time codes


HEAD = '#usda 1.0\n(\n{meta}\n)\ndef Xform "World"\n{{\n    def Xform "Water"\n    {{\n' \
       '        custom token warpwater:model = "flat"\n    }}\n}}\n'


@pytest.mark.parametrize("meta,pattern", [
    ('    upAxis = "Y"', "does not author metersPerUnit.*centimetres"),
    ('    upAxis = "X"\n    metersPerUnit = 1', 'upAxis must be "Y" or "Z", got \'X\''),
    ('    metersPerUnit = -2', "metersPerUnit must be a finite number > 0"),
    ('    metersPerUnit = 1\n    kilogramsPerUnit = 0', "kilogramsPerUnit must be a finite number > 0"),
])
def test_metadata_warpwater_cannot_honour_is_refused(tmp_path, meta, pattern):
    path = tmp_path / "s.usda"
    path.write_text(HEAD.format(meta=meta))
    with pytest.raises(WarpwaterError, match=pattern):
        read_scene(str(path))


def test_layer_in_other_units_is_refused(tmp_path):
    (tmp_path / "lib.usda").write_text('#usda 1.0\n(\n    metersPerUnit = 0.01\n)\ndef Xform "Rock" {}\n')
    (tmp_path / "s.usda").write_text(HEAD.format(meta='    metersPerUnit = 1\n    subLayers = [@lib.usda@]'))
    with pytest.raises(WarpwaterError, match="lib.usda.*metersPerUnit = 0.01.*stage has metersPerUnit = 1"):
        read_scene(str(tmp_path / "s.usda"))


def test_unknown_attribute_on_a_centimetre_stage_is_refused(tmp_path):
    path = tmp_path / "s.usda"
    path.write_text(HEAD.format(meta="    metersPerUnit = 0.01").replace(
        '"flat"\n', '"flat"\n        custom double warpwater:levl = 3\n'))
    with pytest.raises(WarpwaterError, match=r"cannot convert .*warpwater:levl \(did you mean warpwater:level\?\)"):
        read_scene(str(path))


def test_time_codes_read_at_the_stage_rate(tmp_path):
    """A 24 time-codes-per-second layer referenced into a 48 one: USD rescales the samples, and
    the reader's seconds = time code / 48 put the referenced frame at 1 s in both."""
    (tmp_path / "anim.usda").write_text(
        '#usda 1.0\n(\n    metersPerUnit = 1\n    timeCodesPerSecond = 24\n    defaultPrim = "Water"\n)\n'
        'def Mesh "Water"\n{\n    custom token warpwater:model = "static"\n'
        '    int[] faceVertexCounts = [3]\n    int[] faceVertexIndices = [0, 1, 2]\n'
        '    point3f[] points.timeSamples = {0: [(0, 0, 0), (1, 0, 0), (0, 0, 1)], '
        '24: [(0, 1, 0), (1, 1, 0), (0, 1, 1)]}\n}\n')
    (tmp_path / "s.usda").write_text(
        '#usda 1.0\n(\n    metersPerUnit = 1\n    timeCodesPerSecond = 48\n    framesPerSecond = 48\n)\n'
        'def Xform "World"\n{\n    def Mesh "Water" (\n        references = @anim.usda@\n    )\n    {\n    }\n}\n')
    frames = read_water_frames(str(tmp_path / "s.usda"))
    np.testing.assert_array_equal(frames.time_codes, [0.0, 48.0])
    np.testing.assert_array_equal(frames.seconds, [0.0, 1.0])
    assert read_scene(str(tmp_path / "s.usda")).fps == 48.0
    np.testing.assert_array_equal(frames.points[1][:, 1], [1.0, 1.0, 1.0])


def test_dome_pole_follows_the_schema(tmp_path):
    body = ('    def {kind} "Sky"\n    {{\n{extra}    }}\n')
    up = {"DomeLight": [0.0, 0.0, -1.0], "DomeLight_1": [0.0, 1.0, 0.0]}
    for kind, extra, pole in (("DomeLight", "", up["DomeLight"]), ("DomeLight_1", "", up["DomeLight_1"]),
                              ("DomeLight_1", '        uniform token poleAxis = "Y"\n', [0.0, 0.0, -1.0])):
        text = HEAD.format(meta='    upAxis = "Z"\n    metersPerUnit = 1').rstrip()[:-1] + \
            body.format(kind=kind, extra=extra) + "}\n"
        path = tmp_path / f"{kind}.usda"
        path.write_text(text)
        dome = read_scene(str(path)).dome
        # the lat-long map's pole (+Y in its frame) in warpwater's world
        np.testing.assert_allclose(np.array([0.0, 1.0, 0.0]) @ dome.local_to_world[:3, :3], pole, atol=1e-12,
                                   err_msg=f"{kind} {extra}")


def test_gravity_must_point_down_the_stage_up_axis(tmp_path):
    text = HEAD.format(meta='    upAxis = "Z"\n    metersPerUnit = 0.01').rstrip()[:-1] + \
        '    def PhysicsScene "Physics"\n    {\n        vector3f physics:gravityDirection = (0, 0, -1)\n' \
        '        float physics:gravityMagnitude = 981\n    }\n}\n'
    path = tmp_path / "g.usda"
    path.write_text(text)
    assert read_body_solver(str(path)).gravity == pytest.approx(9.81, rel=1e-6)
    path.write_text(text.replace("(0, 0, -1)", "(0, -1, 0)"))
    with pytest.raises(WarpwaterError, match=r"gravityDirection must be \(0, 0, -1\)"):
        read_body_solver(str(path))


def test_sdf_layer_cache_is_not_stale(tmp_path):
    """A stage converted in place is read with its new metadata (Sdf caches layers by path)."""
    path = tmp_path / "s.usda"
    path.write_text(HEAD.format(meta="    metersPerUnit = 1"))
    assert read_scene(str(path)).units.meters_per_unit == 1.0
    held = Sdf.Layer.FindOrOpen(str(path))
    path.write_text(HEAD.format(meta="    metersPerUnit = 0.5"))
    assert read_scene(str(path)).units.meters_per_unit == 0.5
    del held
    assert UsdGeom.GetStageMetersPerUnit(Usd.Stage.Open(str(path))) == 0.5


def test_body_tracks_of_a_z_up_centimetre_stage(tmp_path):
    """Time-sampled body poses are read as world poses in warpwater's frame: stage (0, 0, 100 t)
    cm is (0, t, 0) m, and a 90 degree turn about the stage's +Z turns the body's +x to -z."""
    from warpwater.io.usd_physics import read_body_frames

    path = tmp_path / "tracks.usda"
    path.write_text(HEAD.format(meta='    upAxis = "Z"\n    metersPerUnit = 0.01').rstrip()[:-1] +
                    '    def Xform "Crate"\n    {\n'
                    '        double3 xformOp:translate.timeSamples = {0: (0, 0, 0), 1: (0, 0, 100), 2: (0, 0, 200)}\n'
                    '        quatd xformOp:orient.timeSamples = {0: (1, 0, 0, 0), 1: (0.70710678118654757, 0, 0, '
                    '0.70710678118654757), 2: (0, 0, 0, 1)}\n'
                    '        uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:orient"]\n    }\n}\n')
    times, pos, ori = read_body_frames(str(path), "/World/Crate")
    np.testing.assert_array_equal(times, [0, 1, 2])
    np.testing.assert_allclose(pos, [[0, 0, 0], [0, 1, 0], [0, 2, 0]], atol=1e-12)
    x_axis = quat_rotate(ori, np.tile([1.0, 0.0, 0.0], (3, 1)))
    np.testing.assert_allclose(x_axis, [[1, 0, 0], [0, 0, -1], [-1, 0, 0]], atol=1e-12)


def test_validate_stage_reports_composition_errors(tmp_path):
    from warpwater.io import validate_stage

    path = tmp_path / "s.usda"
    path.write_text(HEAD.format(meta='    metersPerUnit = 1\n    subLayers = [@gone.usda@]'))
    errors = validate_stage(str(path))
    assert any("gone.usda" in e for e in errors), errors


@pytest.mark.parametrize("name", ["pool_static", "pond_sines"])
def test_z_up_centimetre_copy_renders_the_same(tmp_path, name):
    """Water, scenery, camera and sun together: the copy renders the original's image. Inputs agree
    to a few float32 ulp, so a pixel can differ only where a ray grazes an edge: at most 1% of
    the pixels by more than 1e-3, and the mean difference below 1e-4."""
    from warpwater.render.scene_adapter import SceneRenderer

    asset = next(a for a in ASSETS if a.endswith(f"{name}.usda"))
    images = []
    for src in (asset, convert(asset, str(tmp_path / "zup_cm.usda"))):
        renderer = SceneRenderer(ww.load_scene(src), width=64, height=40, device="cpu")
        images.append(renderer.render(0.5)[0].numpy().copy())
    diff = np.abs(images[0] - images[1])
    assert images[0].mean() > 0.01  # not a black frame
    assert np.mean(diff.max(axis=-1) > 1e-3) <= 0.01 and diff.mean() < 1e-4

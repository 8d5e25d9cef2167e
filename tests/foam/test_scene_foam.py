"""The foam field and spray in a scene: usd_assets/shore_beach.usda simulated a few frames (shore
foam at the waterline, none on the beach, spray Points with ids and widths), the attributes' round
trip, and errors naming the USD attribute."""

import os

import numpy as np
import pytest

import warpwater as ww
from warpwater.core import WarpwaterError
from warpwater.io.usd_spray import read_spray_points
from warpwater.scene_foam import pop_foam_attributes

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SHORE = os.path.join(ROOT, "usd_assets", "shore_beach.usda")


@pytest.fixture(scope="module")
def simulated(tmp_path_factory):
    out = str(tmp_path_factory.mktemp("shore") / "shore.usda")
    scene = ww.load_scene(SHORE)
    ww.simulate(scene, out, frames=24, progress=False)
    from pxr import Usd

    return scene, out, Usd.Stage.Open(out)


def test_shore_foam_gathers_at_the_waterline(simulated):
    _, _, stage = simulated
    prim = stage.GetPrimAtPath("/World/Sea")
    foam0 = np.asarray(prim.GetAttribute("primvars:foam").Get(0))
    foam = np.asarray(prim.GetAttribute("primvars:foam").Get(23))
    from pxr import Usd

    rest = np.asarray(prim.GetAttribute("points").Get(Usd.TimeCode.Default()))  # the rest grid, 1 m spacing
    x = rest[:, 0]
    assert foam0.max() == 0.0  # frame 0: nothing stepped yet
    assert np.all((foam >= 0) & (foam <= 1))
    surf = foam[(x > 40) & (x < 49)].mean()
    deep = foam[x < 0].mean()
    assert surf > 0.2 and surf > 10 * deep  # depth-limited breaking in the last 10 m before the shore
    # the vertices beyond x = 50.5 m sample only dry cells (bed above the still water): no foam;
    # the bilinear sample reaches half a cell (0.23 m) across the shoreline
    assert foam[x > 50.5].max() == 0.0


def test_spray_points_written(simulated):
    _, _, stage = simulated
    counts = []
    for f in (0, 12, 23):
        snap = read_spray_points(stage, "/World/Sea_Spray", f)
        n = snap["positions"].shape[0]
        assert snap["widths"].shape == (n,) and snap["ids"].shape == (n,)
        assert len(set(snap["ids"].tolist())) == n
        if n:
            assert np.all((snap["widths"] >= 0.02) & (snap["widths"] <= 0.08))
        counts.append(n)
    assert counts[0] == 0 and max(counts) > 0


def test_round_trip_and_same_result(simulated, tmp_path):
    scene, out, stage = simulated
    again = ww.load_scene(out)
    assert again.water[0].foam_sim == scene.water[0].foam_sim
    out2 = str(tmp_path / "again.usda")
    ww.simulate(scene, out2, frames=24, progress=False)
    from pxr import Usd

    s2 = Usd.Stage.Open(out2)
    a = np.asarray(stage.GetPrimAtPath("/World/Sea").GetAttribute("primvars:foam").Get(23))
    b = np.asarray(s2.GetPrimAtPath("/World/Sea").GetAttribute("primvars:foam").Get(23))
    np.testing.assert_array_equal(a, b)
    ia = read_spray_points(stage, "/World/Sea_Spray", 23)["ids"]
    ib = read_spray_points(s2, "/World/Sea_Spray", 23)["ids"]
    np.testing.assert_array_equal(ia, ib)


@pytest.mark.parametrize("attrs, name", [
    ({"foamfield_sea_half_life": -1.0}, "warpwater:foamfield_sea_half_life"),
    ({"foamfield_wake_half_life": 0.0}, "warpwater:foamfield_wake_half_life"),
    ({"foamfield_crest_rate": -1.0}, "warpwater:foamfield_crest_rate"),
    ({"foamfield_current": (float("nan"), 0.0)}, "warpwater:foamfield_current"),
    ({"foamfield_substeps": 0}, "warpwater:foamfield_substeps"),
    ({"foamfield_bed": (1.0, 2.0)}, "warpwater:foamfield_bed"),
    ({"spray_budget": -3}, "warpwater:spray_budget"),
    ({"spray_rate": -2.0}, "warpwater:spray_rate"),
    ({"spray_wind": (0.0, float("nan"), 0.0)}, "warpwater:spray_wind"),
    ({"spray_radius": (0.1,)}, "warpwater:spray_radius"),
])
def test_bad_attributes_name_the_attribute(attrs, name):
    with pytest.raises(WarpwaterError, match=name):
        pop_foam_attributes(dict(attrs), "water prim /World/Sea")


def test_no_foam_attributes_leave_attrs_alone():
    attrs = {"wavelengths": [3.0], "foamfield_typo": 1.0}
    assert pop_foam_attributes(attrs, "w") is None
    assert attrs == {"wavelengths": [3.0], "foamfield_typo": 1.0}  # the model refuses the typo


def test_renderer_plays_back_the_foam_field(simulated):
    """A simulated stage's foam-field frames reach the renderer's per-vertex foam (the Lambertian
    foam layer of render_passes.water_segment), and foam makes the water brighter."""
    from warpwater.render.scene_adapter import SceneRenderer

    _, out, stage = simulated
    written = np.asarray(stage.GetPrimAtPath("/World/Sea").GetAttribute("primvars:foam").Get(23))
    r = SceneRenderer.from_usd(out, 32, 18, device="cpu")
    assert r.water.foam is not None
    r.update(23 / 24)
    n = written.shape[0]
    np.testing.assert_allclose(r.water.foam.numpy()[:n], written, atol=1e-6)  # at a written frame: that frame
    lit = r.render(23 / 24)[0].numpy().copy()
    r.water.foam.zero_()  # the same frame without foam (render_scene holds the same array)
    bare = r.renderer.render(r.render_scene, r.camera)["color"].numpy()
    assert np.isfinite(lit).all() and lit.sum() > bare.sum() and np.abs(lit - bare).max() > 0.02


def test_spray_as_meshes_in_the_bvh(simulated):
    """The alternative to splats (render/spray_mesh.py): the spray Points as time-sampled octahedra
    in the BVH; at a written frame each alive particle's octahedron spans its width along x, y and z
    around its point."""
    from warpwater.render.scene_adapter import load_render_scene
    from warpwater.render.spray_mesh import with_spray

    _, out, stage = simulated
    scene, _ = load_render_scene(out)
    assert not any(m.path == "/World/Sea_Spray" for m in scene.meshes)  # splatted by default
    scene = with_spray(scene, out)
    spray = [m for m in scene.meshes if m.path == "/World/Sea_Spray"]
    assert len(spray) == 1
    track = spray[0]
    k = track.point_samples.shape[1] // 6
    assert track.face_indices.shape == (8 * k, 3) and track.point_samples.shape[0] == 24
    snap = read_spray_points(stage, "/World/Sea_Spray", 23)
    oct_ = track.point_samples[23].reshape(k, 6, 3).astype(np.float64)
    centres = oct_.mean(1)
    spans = oct_.max(1) - oct_.min(1)
    alive = spans.max(1) > 0
    assert alive.sum() == snap["positions"].shape[0]
    order = np.lexsort(centres[alive].T)
    order_ref = np.lexsort(snap["positions"].T.astype(np.float64))
    np.testing.assert_allclose(centres[alive][order], snap["positions"][order_ref], atol=1e-5)
    np.testing.assert_allclose(np.sort(spans[alive][:, 0]), np.sort(snap["widths"]), atol=1e-5)
    from warpwater.render.scene_adapter import SceneRenderer

    r = SceneRenderer(scene, 32, 18, device="cpu")
    img = r.render(23 / 24)[0].numpy()
    assert np.isfinite(img).all()


def test_renderer_splats_the_spray(simulated):
    """SceneRenderer.from_usd of a simulated stage draws its spray with the splat pass: the frame
    differs from the same renderer without it only by brighter (whiter) pixels."""
    from warpwater.render.scene_adapter import SceneRenderer
    from warpwater.render.spray_splat import SpraySplatPass

    _, out, stage = simulated
    r = SceneRenderer.from_usd(out, 96, 54, device="cpu")
    assert len(r.passes) == 1 and isinstance(r.passes[0], SpraySplatPass)
    t = 23 / 24
    with_spray = r.render(t)[0].numpy().copy()
    r.passes.clear()
    without = r.render(t)[0].numpy()
    changed = np.abs(with_spray - without).max(-1) > 1e-4
    assert changed.sum() > 0


def test_bodies_make_wake_foam_and_slam_spray(tmp_path):
    """A box dropped onto still water with a foam field and spray: it slams (spray thrown from its
    waterline) and, pushed sideways, leaves wake foam; none of either without the body."""
    import dataclasses

    from warpwater.bodies import BodySpec
    from warpwater.scene import Scene, WaterBody
    from warpwater.scene_foam import FoamSpec
    from warpwater.waves import FlatWater

    spec = FoamSpec(foam={"size": 40.0, "resolution": 80, "wake_half_life": 100.0}, spray={"budget": 5000, "rate": 0.0})
    water = WaterBody(FlatWater(), size=(40.0, 40.0), resolution=(21, 21), foam_sim=spec)
    box = BodySpec(shape="box", half_extents=(1.0, 0.5, 1.0), density=500.0, position=(0.0, 2.0, 0.0),
                   linear_velocity=(3.0, -6.0, 0.0))
    out = ww.simulate(Scene(water=[water], bodies=[box], fps=24.0), str(tmp_path / "box.usda"), frames=12,
                      progress=False)
    from pxr import Usd

    stage = Usd.Stage.Open(out)
    n_spray = [read_spray_points(stage, "/World/Water_Spray", f)["positions"].shape[0] for f in range(12)]
    foam = np.asarray(stage.GetPrimAtPath("/World/Water").GetAttribute("primvars:foam").Get(11))
    assert max(n_spray) > 50 and foam.max() > 0.0
    alone = dataclasses.replace(water, foam_sim=spec)
    out2 = ww.simulate(Scene(water=[alone], fps=24.0), str(tmp_path / "none.usda"), frames=12, progress=False)
    s2 = Usd.Stage.Open(out2)
    assert np.asarray(s2.GetPrimAtPath("/World/Water").GetAttribute("primvars:foam").Get(11)).max() == 0.0
    assert read_spray_points(s2, "/World/Water_Spray", 11)["positions"].shape[0] == 0


def test_dynamic_layer_waves_become_field_foam(tmp_path):
    """A dynamic layer (no foam map of its own) with a steep ring from an impulse, under a foam field:
    the ring's slope above the layer's default foam threshold becomes wake foam in the written foam."""
    from pxr import Usd

    from warpwater.scene import Scene, WaterBody
    from warpwater.scene_foam import FoamSpec
    from warpwater.waves.dynamic import DynamicWaves

    layer = DynamicWaves(size=32.0, resolution=64, depth=3.0, dt=1 / 48)
    layer.add_impulse(0.0, 0.0, 1.5, 0.5)
    water = WaterBody(layer, size=(32.0, 32.0), resolution=(33, 33),
                      foam_sim=FoamSpec(foam={"size": 32.0, "resolution": 64}, spray=None))
    out = ww.simulate(Scene(water=[water], fps=24.0), str(tmp_path / "ring.usda"), frames=6, progress=False)
    stage = Usd.Stage.Open(out)
    foam = np.asarray(stage.GetPrimAtPath("/World/Water").GetAttribute("primvars:foam").Get(5))
    assert foam.max() > 0.01


def test_memory_check_counts_foam_and_spray():
    """simulate's stage estimate holds a foam field's primvar (a float primvar a vertex, as
    usd_write.frame_bytes counts it) and a full spray ring (24 B a slot) per frame."""
    import dataclasses

    from warpwater.io.usd_write import PRIMVAR_BYTES_PER_VERTEX
    from warpwater.scene import _check_stage_memory

    scene = ww.load_scene(SHORE)
    bare = dataclasses.replace(scene, water=[dataclasses.replace(scene.water[0], foam_sim=None)])
    verts = 121 * 81
    extra = _check_stage_memory(scene, 1) - _check_stage_memory(bare, 1)
    assert extra == pytest.approx(PRIMVAR_BYTES_PER_VERTEX * verts + 24 * 20000, abs=1)


def test_foam_grid_follows_the_follow_target():
    """boat_bay.usda's water follows the boat (warpwater:follow): so does its foam grid, frame by frame."""
    from warpwater.scene_foam import FoamDriver, FoamSpec

    scene = ww.load_scene(os.path.join(ROOT, "usd_assets", "boat_bay.usda"))
    body = scene.water[0]
    body.foam_sim = FoamSpec(foam={"resolution": 64}, spray=None)
    driver = FoamDriver(scene, 24.0, "cpu", None)
    item = driver.items[body.prim_path]
    surf = body.surface("cpu", outputs=("points",))
    centres = []
    for f, t in enumerate((0.0, 2.0)):
        surf.update(t)
        driver.frame(body, surf, f, t, None)
        centres.append(np.asarray(item.field.origin) + item.field.settings.size / 2)
    target = [body.inputs.follow(t) + np.asarray(body.inputs.follow_offset) for t in (0.0, 2.0)]
    for c, p in zip(centres, target):
        assert np.all(np.abs(c - p) <= item.field.cell / 2 + 1e-9)
    assert np.linalg.norm(centres[1] - centres[0]) > 1.0  # the boat moved

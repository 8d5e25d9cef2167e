"""simulate's ``primvars:warpwater:dry``: per written water face, 1 exactly where its centroid lies
inside a body's dry volume at that frame (float64 reference: the centroid taken into the body's
shape frame from the written pose, tested against the dry box). Faces whose centroid lies within
1 mm of the box's faces are not compared (float32 points and poses: ~1e-6 m; the winding-number
test is exact away from the surface)."""

import numpy as np
import pytest

pytest.importorskip("pxr")
from pxr import Usd, UsdGeom  # noqa: E402

import warpwater as ww  # noqa: E402
from warpwater.io.usd_physics import read_body_frames  # noqa: E402
from warpwater.render.scene_adapter import SceneRenderer, load_render_scene  # noqa: E402
from warpwater.render.scene_scenery import _quat_matrices  # noqa: E402
from warpwater.waves.flat import FlatWater  # noqa: E402

from tests.bodies.dry_hulls import barge  # noqa: E402

L, B, H = 3.0, 1.6, 0.8


def barge_scene(rng, dry=True):
    shell, box = barge(L, B, H, 0.04)
    yaw = rng.uniform(0, np.pi)
    spec = ww.BodySpec("mesh", mass=1000.0 * L * B * 0.3, vertices=shell[0], faces=shell[1],
                       dry_volume=box if dry else None, position=(rng.uniform(-1, 1), -0.25, rng.uniform(-1, 1)),
                       orientation=(0.0, np.sin(yaw / 2), 0.0, np.cos(yaw / 2)), name="barge")
    water = ww.WaterBody(FlatWater(), size=(9.0, 9.0), resolution=(46, 46))
    return ww.Scene(water=[water], bodies=[spec])


def test_dry_faces_flagged_exactly(tmp_path, rng, recwarn):
    path = ww.simulate(barge_scene(rng), tmp_path / "sim.usda", frames=4, progress=False)
    assert not [w for w in recwarn if "denser" in str(w.message)]  # m / vol(dry) = 300 kg/m^3: it floats
    stage = Usd.Stage.Open(path)
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/World/Water"))
    pv = UsdGeom.PrimvarsAPI(mesh.GetPrim()).GetPrimvar("warpwater:dry")
    assert pv and pv.GetInterpolation() == UsdGeom.Tokens.uniform
    faces = np.asarray(mesh.GetFaceVertexIndicesAttr().Get(), np.int64).reshape(-1, 3)
    times, pos, ori = read_body_frames(stage, "/World/Bodies/barge")
    assert list(pv.GetAttr().GetTimeSamples()) == list(times)
    for k, t in enumerate(times):
        pts = np.asarray(mesh.GetPointsAttr().Get(t), np.float64)
        flags = np.asarray(pv.Get(t))
        assert flags.shape == (len(faces),)
        c = pts[faces].mean(axis=1)
        local = (c - pos[k]) @ _quat_matrices(ori[k:k + 1])[0]  # R^T (c - p)
        lo, hi = np.array([-L / 2, 0.0, -B / 2]), np.array([L / 2, H, B / 2])
        inside = np.all((local > lo) & (local < hi), axis=1)
        margin = np.min(np.minimum(np.abs(local - lo), np.abs(local - hi)), axis=1)
        clear = margin > 1e-3
        assert inside[clear].sum() > 20
        np.testing.assert_array_equal(flags[clear], inside[clear].astype(np.int32))


def test_no_dry_volume_authors_no_primvar(tmp_path, rng):
    with pytest.warns(UserWarning, match="denser than the water"):  # the wood shell alone sinks
        path = ww.simulate(barge_scene(rng, dry=False), tmp_path / "plain.usda", frames=2, progress=False)
    stage = Usd.Stage.Open(path)
    prim = stage.GetPrimAtPath("/World/Water")
    assert not UsdGeom.PrimvarsAPI(prim).GetPrimvar("warpwater:dry")


@pytest.mark.filterwarnings("ignore:the scene has no")
def test_simulated_stage_renders_with_its_dry_volume(tmp_path, rng):
    path = ww.simulate(barge_scene(rng), tmp_path / "sim.usda", frames=2, progress=False)
    scene, _ = load_render_scene(path)
    assert scene.bodies[0].dry_volume is not None
    r = SceneRenderer(scene, 8, 8, "cpu")
    assert len(r.render_scene.dry_volumes) == 1

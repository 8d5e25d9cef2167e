"""``rel warpwater:dryVolume``: read into BodySpec.dry_volume (shape frame), written back by
BodyPrimWriter, and the clear errors for a missing prim, a non-Mesh, an open mesh and a drawn
proxy. Tolerance: points pass through float32 attributes and a float64 transform: 1e-6 m."""

import numpy as np
import pytest

pxr = pytest.importorskip("pxr")
from pxr import Gf, Sdf, Usd, UsdGeom, UsdPhysics, Vt  # noqa: E402

from warpwater.bodies import BodySpec, build_bodies  # noqa: E402
from warpwater.core import WarpwaterError  # noqa: E402
from warpwater.io.usd_physics import BodyPrimWriter, read_bodies  # noqa: E402

from tests.bodies.dry_hulls import box_mesh  # noqa: E402


def boat_stage(faces_slice=slice(None), purpose="guide", target="/World/Boat/DryProxy", proxy_offset=(0.0, 0.45, 0.0),
               yaw=30.0):
    """A box body (a 4 x 0.1 x 2 m bottom plate, 400 kg) at (1, 0.2, 3), yawed, with a dry proxy
    box 4 x 1 x 2 m (corners -(2, 0.5, 1) .. (2, 0.5, 1) in its space, translated ``proxy_offset``)."""
    stage = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    UsdGeom.Xform.Define(stage, "/World")
    boat = UsdGeom.Xform.Define(stage, "/World/Boat")
    boat.AddTranslateOp().Set(Gf.Vec3d(1.0, 0.2, 3.0))
    boat.AddRotateYOp().Set(yaw)
    UsdPhysics.RigidBodyAPI.Apply(boat.GetPrim())
    UsdPhysics.MassAPI.Apply(boat.GetPrim()).CreateMassAttr().Set(400.0)
    cube = UsdGeom.Cube.Define(stage, "/World/Boat/Collision")
    cube.CreateSizeAttr().Set(1.0)
    cube.AddScaleOp().Set(Gf.Vec3f(4.0, 0.1, 2.0))
    cube.AddTranslateOp(opSuffix="t").Set(Gf.Vec3d(0.0, 0.0, 0.0))
    UsdPhysics.CollisionAPI.Apply(cube.GetPrim())
    v, f = box_mesh((-2, -0.5, -1), (2, 0.5, 1))
    proxy = UsdGeom.Mesh.Define(stage, "/World/Boat/DryProxy")
    proxy.CreatePointsAttr().Set(Vt.Vec3fArray.FromNumpy(v.astype(np.float32)))
    f = f[faces_slice]
    proxy.CreateFaceVertexCountsAttr().Set(Vt.IntArray.FromNumpy(np.full(len(f), 3, np.int32)))
    proxy.CreateFaceVertexIndicesAttr().Set(Vt.IntArray.FromNumpy(f.astype(np.int32).ravel()))
    proxy.AddTranslateOp().Set(Gf.Vec3d(*proxy_offset))
    if purpose:
        proxy.CreatePurposeAttr().Set(purpose)
    boat.GetPrim().CreateRelationship("warpwater:dryVolume", custom=True).SetTargets([Sdf.Path(target)])
    return stage, v


def test_read_dry_volume_in_shape_frame():
    stage, v = boat_stage()
    (spec,) = read_bodies(stage)
    assert spec.dry_volume_prim == "/World/Boat/DryProxy"
    got = np.sort(spec.dry_volume[0], axis=0)
    want = np.sort(v + (0.0, 0.45, 0.0), axis=0)  # the collider frame is the body's: the proxy's own offset only
    np.testing.assert_allclose(got, want, atol=1e-6)
    model = build_bodies([spec])
    assert model.host_volume[0] == pytest.approx(8.0, rel=1e-6)  # the dry box, not the 0.8 m^3 plate
    assert model.host_mass[0] == pytest.approx(400.0)


def test_dry_volume_round_trip(tmp_path):
    stage, _ = boat_stage()
    (spec,) = read_bodies(stage)
    out = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(out, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(out, 1.0)
    BodyPrimWriter(out, [spec])
    (back,) = read_bodies(out)
    assert back.dry_volume_prim.endswith("/DryVolume")
    np.testing.assert_allclose(np.sort(back.dry_volume[0], axis=0), np.sort(spec.dry_volume[0], axis=0), atol=1e-6)
    prim = out.GetPrimAtPath(back.dry_volume_prim)
    assert UsdGeom.Imageable(prim).ComputePurpose() == UsdGeom.Tokens.guide


def test_plain_body_has_no_dry_volume():
    stage, _ = boat_stage()
    stage.GetPrimAtPath("/World/Boat").RemoveProperty("warpwater:dryVolume")
    (spec,) = read_bodies(stage)
    assert spec.dry_volume is None


@pytest.mark.parametrize("kwargs, message", [
    (dict(target="/World/Boat/Nothing"), r"warpwater:dryVolume names /World/Boat/Nothing, which is missing"),
    (dict(target="/World/Boat/Collision"), r"names /World/Boat/Collision, a Cube; it must be a closed Mesh"),
    (dict(faces_slice=slice(0, -2)), r"dry volume /World/Boat/DryProxy .*is not closed, so it cannot bound a volume"),
    (dict(purpose=None), r"names /World/Boat/DryProxy, a drawn Mesh.*purpose = \"guide\""),
])
def test_bad_dry_volume_rel(kwargs, message):
    stage, _ = boat_stage(**kwargs)
    with pytest.raises(WarpwaterError, match=message):
        read_bodies(stage)


def test_two_targets_refused():
    stage, _ = boat_stage()
    rel = stage.GetPrimAtPath("/World/Boat").GetRelationship("warpwater:dryVolume")
    rel.AddTarget(Sdf.Path("/World/Boat/Collision"))
    with pytest.raises(WarpwaterError, match="must name exactly one Mesh prim, got 2 targets"):
        read_bodies(stage)


def test_spec_without_usd_names_the_parameter():
    v, f = box_mesh((-1, -1, -1), (1, 1, 1))
    spec = BodySpec("box", mass=1.0, half_extents=(1, 1, 1), dry_volume=(v, f[1:]), name="raft")
    with pytest.raises(WarpwaterError, match="body raft dry_volume is not closed"):
        spec.validate()

"""Test helper: write a Y-up metre stage again as a native Z-up stage in other units.

Independent of the reader under test: the lengths to scale are listed here from the documented
meaning of each attribute (docs/usd-schema.md), not taken from warpwater.io.usd_units.

Conversion (row vectors, C = R^T / metersPerUnit takes warpwater's Y-up metres to the new stage,
R: (x, y, z)_zup -> (x, z, -y)_yup): every prim's world matrix W becomes C^-1 W C (its local axes
follow the stage: local +Z is up), cameras and lights W C (they look down local -Z in any stage);
mesh points p C, normals n R^T; Cube size, Sphere radius, Capsule radius and height times 1 /
metersPerUnit, a capsule's axis Y <-> Z; lengths and speeds of warpwater: attributes times
1 / metersPerUnit, volumes times 1 / metersPerUnit^3; masses / kilogramsPerUnit; densities times metersPerUnit^3 / kilogramsPerUnit.
"""

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux, UsdPhysics, Vt

R = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])

# warpwater: attributes of the shipped assets that carry a length or a speed (per unit of length)
LENGTHS = {"size", "center", "wavelength", "wavelengths", "amplitude", "amplitudes", "warp", "fetch", "hs",
           "swell_hs", "depth", "cascades", "flow_size", "flow_center", "centerline", "width", "detail_amplitude",
           "detail_wavelength", "noise_scale", "level", "cutoff", "obstacle_circles", "obstacle_polygon_points",
           "grid_size", "grid_center", "follow_offset", "impulse_points", "impulse_radii", "impulse_strengths",
           "source_radius", "foamfield_size", "spray_radius", "spray_emit_size"}
VOLUMES = {"source_volume"}
SPEEDS = {"wind_speed", "speed", "speeds", "current", "flow_max_speed", "flow_values", "foamfield_current", "spray_jet",
          "spray_wind"}
INVERSE_LENGTHS = {"quadratic_drag", "coupling_hull_foam"}
DENSITIES = {"water_density"}


def _mat(m):
    return Gf.Matrix4d(*[float(v) for v in np.asarray(m, dtype=np.float64).ravel()])


def _scale_value(value, factor):
    if isinstance(value, (Gf.Vec2d, Gf.Vec3d, Gf.Vec2f, Gf.Vec3f)):
        return type(value)(*[float(v) * factor for v in value])
    if isinstance(value, (Vt.DoubleArray, Vt.FloatArray)):
        return type(value).FromNumpy(np.asarray(value) * factor)
    if isinstance(value, (Vt.Vec2dArray, Vt.Vec3dArray)):
        return type(value).FromNumpy(np.asarray(value) * factor)
    return value * factor


def convert(src: str, dst: str, meters_per_unit: float = 0.01, kilograms_per_unit: float = 1.0) -> str:
    """Write ``src`` (Y-up, metres, kg) to ``dst`` as a Z-up stage in the given units."""
    c = 1.0 / meters_per_unit
    C = np.eye(4)
    C[:3, :3] = R.T * c
    Ci = np.linalg.inv(C)
    src_stage = Usd.Stage.Open(src)
    assert UsdGeom.GetStageUpAxis(src_stage) == "Y" and UsdGeom.GetStageMetersPerUnit(src_stage) == 1.0
    kg_src = UsdPhysics.GetStageKilogramsPerUnit(src_stage)
    src_stage.Flatten().Export(dst)
    stage = Usd.Stage.Open(dst)
    stage.SetMetadata("upAxis", "Z")
    stage.SetMetadata("metersPerUnit", meters_per_unit)
    stage.SetMetadata("kilogramsPerUnit", kilograms_per_unit)
    mass_f, dens_f = kg_src / kilograms_per_unit, kg_src * meters_per_unit**3 / kilograms_per_unit
    t0 = Usd.TimeCode.EarliestTime()
    new_world = {}
    for prim in src_stage.Traverse():
        if not prim.IsA(UsdGeom.Xformable):
            continue
        w = np.array(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(t0))
        lens = prim.IsA(UsdGeom.Camera) or prim.HasAPI(UsdLux.LightAPI) or prim.IsA(UsdLux.DistantLight)
        new_world[prim.GetPath()] = w @ C if lens else Ci @ w @ C
    for path, w in new_world.items():
        parent = new_world.get(path.GetParentPath(), np.eye(4))
        xf = UsdGeom.Xformable(stage.GetPrimAtPath(path))
        xf.ClearXformOpOrder()
        xf.AddTransformOp().Set(_mat(w @ np.linalg.inv(parent)))
    for prim in stage.Traverse():
        if prim.IsA(UsdGeom.Mesh):
            mesh = UsdGeom.Mesh(prim)
            for attr, m in ((mesh.GetPointsAttr(), R.T * c), (mesh.GetNormalsAttr(), R.T),
                            (mesh.GetExtentAttr(), None)):
                v = attr.Get()
                if v is not None and m is not None:
                    attr.Set(Vt.Vec3fArray.FromNumpy((np.asarray(v, np.float64) @ m).astype(np.float32)))
            pts = np.asarray(mesh.GetPointsAttr().Get(), np.float64)
            mesh.GetExtentAttr().Set(Vt.Vec3fArray.FromNumpy(np.stack([pts.min(0), pts.max(0)]).astype(np.float32)))
        elif prim.IsA(UsdGeom.Cube):
            a = UsdGeom.Cube(prim).GetSizeAttr()
            a.Set(a.Get() * c)
        elif prim.IsA(UsdGeom.Sphere):
            a = UsdGeom.Sphere(prim).GetRadiusAttr()
            a.Set(a.Get() * c)
        elif prim.IsA(UsdGeom.Capsule):
            cap = UsdGeom.Capsule(prim)
            cap.GetRadiusAttr().Set(cap.GetRadiusAttr().Get() * c)
            cap.GetHeightAttr().Set(cap.GetHeightAttr().Get() * c)
            cap.GetAxisAttr().Set({"X": "X", "Y": "Z", "Z": "Y"}[cap.GetAxisAttr().Get()])
        if prim.IsA(UsdGeom.Boundable) and not prim.IsA(UsdGeom.Mesh):
            ext = UsdGeom.Boundable(prim).GetExtentAttr()
            if ext.HasAuthoredValue():
                ext.Clear()
        if prim.IsA(UsdGeom.Camera):
            a = UsdGeom.Camera(prim).GetClippingRangeAttr()
            a.Set(Gf.Vec2f(*[float(v) * c for v in a.Get()]))
        if prim.IsA(UsdPhysics.Scene):
            scene = UsdPhysics.Scene(prim)
            mag = scene.GetGravityMagnitudeAttr()
            if mag.HasAuthoredValue() and np.isfinite(mag.Get()):
                mag.Set(mag.Get() * c)
            d = scene.GetGravityDirectionAttr()
            if d.HasAuthoredValue():
                d.Set(Gf.Vec3f(*(np.asarray(d.Get(), np.float64) @ R.T)))
        for name, f in (("physics:mass", mass_f), ("physics:density", dens_f)):
            a = prim.GetAttribute(name)
            if a and a.HasAuthoredValue():
                a.Set(a.Get() * f)
        v = prim.GetAttribute("physics:velocity")
        if v and v.HasAuthoredValue():
            v.Set(Gf.Vec3f(*(np.asarray(v.Get(), np.float64) @ R.T * c)))
        w = prim.GetAttribute("physics:angularVelocity")
        if w and w.HasAuthoredValue():
            w.Set(Gf.Vec3f(*(np.asarray(w.Get(), np.float64) @ R.T)))
        for attr in prim.GetAttributes():
            name = attr.GetName()
            if not name.startswith("warpwater:") or not attr.HasAuthoredValue():
                continue
            key = name.rsplit(":", 1)[-1]
            factor = (c if key in LENGTHS | SPEEDS else c**3 if key in VOLUMES else 1.0 / c if key in INVERSE_LENGTHS
                      else dens_f if key in DENSITIES else None)
            if factor is not None:
                attr.Set(_scale_value(attr.Get(), factor))
    stage.GetRootLayer().Save()
    Sdf.Layer.Find(dst).Reload()
    return dst

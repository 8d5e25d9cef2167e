"""Spray particles on a stage: a ``UsdGeom.Points`` prim with time-sampled ``points``, ``widths``
and ``ids`` (issue 21; docs/usd-schema.md, "Foam field and spray")."""

import numpy as np

from ..core import WarpwaterError, check_finite

SPRAY_SUFFIX = "_Spray"
"""The spray of water prim P is the sibling Points prim ``P_Spray`` (a gprim has no children)."""


class SprayPointsWriter:
    """Author one ``UsdGeom.Points`` prim's frames on ``stage`` at ``path``."""

    def __init__(self, stage, path: str):
        from pxr import Sdf, UsdGeom

        if not Sdf.Path.IsValidPathString(path):
            raise WarpwaterError(f"spray prim path must be a valid USD path, got {path!r}")
        self.points = UsdGeom.Points.Define(stage, path)
        self.points.GetPrim().CreateAttribute("warpwater:spray", Sdf.ValueTypeNames.Bool, custom=True).Set(True)

    def write_frame(self, time_code: float, positions, widths, ids) -> None:
        """positions (K, 3) [m], widths (K,) [m] (diameters), ids (K,) integers, at ``time_code``."""
        from pxr import Gf, Vt

        p = np.ascontiguousarray(check_finite("spray positions", positions), dtype=np.float32).reshape(-1, 3)
        w = np.ascontiguousarray(check_finite("spray widths", widths), dtype=np.float32).reshape(-1)
        i = np.ascontiguousarray(ids, dtype=np.int64).reshape(-1)
        if not (p.shape[0] == w.shape[0] == i.shape[0]):
            raise WarpwaterError(f"spray frame: positions, widths and ids must have one entry per particle, got "
                                 f"{p.shape[0]}, {w.shape[0]} and {i.shape[0]}")
        t = float(time_code)
        self.points.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(p), t)
        self.points.GetWidthsAttr().Set(Vt.FloatArray.FromNumpy(w), t)
        self.points.GetIdsAttr().Set(Vt.Int64Array.FromNumpy(i), t)
        if p.shape[0]:
            r = w.max() / 2
            lo, hi = p.min(0) - r, p.max(0) + r
        else:
            lo = hi = np.zeros(3)
        self.points.GetExtentAttr().Set(Vt.Vec3fArray([Gf.Vec3f(*map(float, lo)), Gf.Vec3f(*map(float, hi))]), t)


def read_spray_points(stage, path: str, time_code: float) -> dict[str, np.ndarray]:
    """positions, widths and ids of the spray prim at ``path`` at ``time_code`` (empty arrays if none)."""
    from pxr import UsdGeom

    prim = stage.GetPrimAtPath(path)
    if not prim or not prim.IsA(UsdGeom.Points):
        raise WarpwaterError(f"{path} is not a UsdGeom.Points prim")
    pts = UsdGeom.Points(prim)
    t = float(time_code)

    def get(attr, shape, dtype):
        v = attr.Get(t)
        return np.zeros(shape, dtype) if v is None else np.asarray(v, dtype=dtype).reshape((-1,) + shape[1:])

    return {"positions": get(pts.GetPointsAttr(), (0, 3), np.float32), "widths": get(pts.GetWidthsAttr(), (0,), np.float32),
            "ids": get(pts.GetIdsAttr(), (0,), np.int64)}

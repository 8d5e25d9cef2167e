"""Reading a simulated stage's written water frames back: the time-sampled points, normals,
velocities and float vertex primvars (foam) of one water mesh, in warpwater's axes and metres
(the same conversion as :mod:`warpwater.io.usd_read`)."""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from ..core import WarpwaterError
from .usd_read import _find_water_prims
from .usd_stage import open_stage, stage_units


@dataclass
class WaterFrames:
    """Time-sampled data of one water mesh (see :func:`read_water_frames`)."""

    path: str
    time_codes: np.ndarray
    """(T,) float64 time codes."""
    points: np.ndarray
    """(T, V, 3) float32, in the frame of :class:`WaterPrimData` (warpwater's axes, metres)."""
    normals: np.ndarray | None
    """(T, V, 3) float32, or None if the mesh has no normals."""
    primvars: dict[str, np.ndarray]
    """name -> (T, V) float32 for each time-sampled float[] vertex primvar (e.g. "foam")."""
    time_codes_per_second: float = 24.0
    """The stage's ``timeCodesPerSecond``."""
    velocities: np.ndarray | None = None
    """(T, V, 3) float32 point velocities [m/s] (UsdGeom ``velocities``, stage units per second,
    converted like ``points``), or None if the mesh has none."""

    @property
    def seconds(self) -> np.ndarray:
        """(T,) float64 times [s] of the frames: time_codes / timeCodesPerSecond."""
        return self.time_codes / self.time_codes_per_second



def read_water_frames(path: str | os.PathLike, water_prim: str | None = None,
                      time_codes=None) -> WaterFrames:
    """Load the time-sampled points, normals and float primvars of one water mesh (points and
    normals in warpwater's axes and metres, as :class:`WaterPrimData`).

    Args:
        path: USD file.
        water_prim: the water prim (default: the only / first one).
        time_codes: time codes to read at (default: the time samples of ``points``); between
            samples USD interpolates linearly. Seconds = time code / ``timeCodesPerSecond``
            (:attr:`WaterFrames.seconds`).
    """
    from pxr import Usd, UsdGeom

    path = os.fspath(path)
    stage = open_stage(path)
    units = stage_units(stage, path)
    prim = _find_water_prims(stage, path, water_prim)[0]
    if not prim.IsA(UsdGeom.Mesh):
        raise WarpwaterError(f"USD prim {prim.GetPath()} is a {prim.GetTypeName()}, not a Mesh; it has no frames")
    mesh = UsdGeom.Mesh(prim)
    points_attr = mesh.GetPointsAttr()
    times = np.asarray(points_attr.GetTimeSamples() if time_codes is None else time_codes, dtype=np.float64)
    if times.ndim != 1 or times.size == 0:
        raise WarpwaterError(f"USD mesh {prim.GetPath()} in {path!r}: no time samples of points to read "
                             f"(time_codes={time_codes!r})")

    def stack(get, width, what):
        frames = [get(Usd.TimeCode(float(t))) for t in times]
        if any(f is None for f in frames):
            return None
        arrs = [np.asarray(f, dtype=np.float32) for f in frames]
        if len({a.shape for a in arrs}) != 1:
            raise WarpwaterError(f"USD mesh {prim.GetPath()}: {what} changes size between time samples "
                                 f"({sorted({a.shape[0] for a in arrs})}); varying topology is not supported")
        out = np.stack(arrs)
        return out.reshape(len(times), -1) if width == 1 else out.reshape(len(times), -1, width)

    points = units.points(stack(points_attr.Get, 3, "points"))
    normals_attr = mesh.GetNormalsAttr()
    normals = units.vectors(stack(normals_attr.Get, 3, "normals")) if normals_attr.HasAuthoredValue() else None
    velocities_attr = mesh.GetVelocitiesAttr()
    velocities = units.points(stack(velocities_attr.Get, 3, "velocities")) if velocities_attr.HasAuthoredValue() \
        else None
    primvars = {}
    for pv in UsdGeom.PrimvarsAPI(prim).GetPrimvars():
        if str(pv.GetTypeName()) == "float[]" and pv.GetInterpolation() == UsdGeom.Tokens.vertex \
                and pv.GetAttr().GetNumTimeSamples():
            primvars[pv.GetPrimvarName()] = stack(pv.ComputeFlattened, 1, f"primvars:{pv.GetPrimvarName()}")
    return WaterFrames(path=str(prim.GetPath()), time_codes=times, points=points, normals=normals, primvars=primvars,
                       time_codes_per_second=units.time_codes_per_second, velocities=velocities)

"""The bed under a foam grid from the scene's scenery: the still-water depth d per cell that the
shore source (``field.py``: depth-limited breaking, H / d > gamma) and the dry mask read.

Per cell centre (x, z) two rays leave the still-water plane (y = 0 in the water's frame): one
down, one up, against every scenery mesh at once (one ``wp.Mesh``). With "front" meaning the ray
meets a face from the side its normal points to (outward for a closed solid, up for terrain):

* up ray's first hit a back face: the point is under a surface that faces up (inside terrain or a
  rock that reaches above the water): dry, y_bed = +1 (no water there);
* down ray's first hit a back face: inside a solid that reaches the plane: dry as well;
* down ray's first hit a front face at depth d: y_bed = -d (the floor, the beach under water);
* no hit below: deep water, y_bed = -``DEEP`` (no shore foam).

So a bridge or an overhang above the water (its lower faces face down) keeps the water under it,
and an island's or a beach's part above the water is dry. Scenery is taken at its rest pose; its
BVH is built once (:class:`SceneryBed`), and a grid that moves only re-casts its rays on the device.
"""

import numpy as np
import warp as wp

from ..core import KERNEL_OPTIONS, WarpwaterError

wp.set_module_options(KERNEL_OPTIONS)

DEEP = 1.0e4
"""Depth [m] given to cells with no scenery below them (deep water)."""


@wp.func
def bed_at(mesh: wp.uint64, x: float, z: float, reach: float) -> float:
    """y_bed at (x, z) (module docstring): -d, +1 (dry) or -DEEP."""
    o = wp.vec3(x, 0.0, z)
    up = wp.mesh_query_ray(mesh, o, wp.vec3(0.0, 1.0, 0.0), reach)
    if up.result and up.sign < 0.0:
        return 1.0
    down = wp.mesh_query_ray(mesh, o, wp.vec3(0.0, -1.0, 0.0), reach)
    if not down.result:
        return -DEEP
    if down.sign < 0.0:
        return 1.0
    return -down.t


@wp.kernel
def bed_at_points(mesh: wp.uint64, xz: wp.array(dtype=wp.vec2), reach: float, out: wp.array(dtype=float)):
    i = wp.tid()
    out[i] = bed_at(mesh, xz[i][0], xz[i][1], reach)


@wp.kernel
def bed_at_cells(mesh: wp.uint64, origin: wp.vec2, cell: float, reach: float, out: wp.array2d(dtype=float)):
    """out[i, j] = y_bed at the centre of cell (i, j) of a grid from ``origin`` (x along i)."""
    i, j = wp.tid()
    out[i, j] = bed_at(mesh, origin[0] + (float(i) + 0.5) * cell, origin[1] + (float(j) + 0.5) * cell, reach)


class SceneryBed:
    """The scenery ``meshes`` ((points (V, 3), flat triangle indices) in the water's frame) as one
    ``wp.Mesh``, for bed heights at points or over a foam grid; ``empty`` without scenery."""

    def __init__(self, meshes, device=None):
        pts, idx, base = [], [], 0
        for p, f in meshes:
            p = np.asarray(p, np.float64).reshape(-1, 3)
            f = np.asarray(f, np.int64).reshape(-1)
            if p.shape[0] == 0 or f.size == 0:
                continue
            if f.size % 3 or f.min() < 0 or f.max() >= p.shape[0]:
                raise WarpwaterError("scenery mesh for the foam bed: indices must be triangles into its points")
            pts.append(p)
            idx.append(f + base)
            base += p.shape[0]
        self.device = device
        self.mesh = None
        if pts:
            p = np.concatenate(pts)
            self.reach = float(np.abs(p[:, 1]).max()) * 2.0 + 1.0
            self.mesh = wp.Mesh(points=wp.array(p.astype(np.float32), dtype=wp.vec3, device=device),
                                indices=wp.array(np.concatenate(idx).astype(np.int32), dtype=wp.int32, device=device))

    @property
    def empty(self) -> bool:
        return self.mesh is None

    def at(self, xz) -> np.ndarray:
        """y_bed [m] at world (x, z) points (..., 2) (float64 host array)."""
        c = np.asarray(xz, np.float64)
        pts = wp.array(c.reshape(-1, 2).astype(np.float32), dtype=wp.vec2, device=self.device)
        out = wp.empty(pts.shape[0], dtype=float, device=self.device)
        wp.launch(bed_at_points, dim=pts.shape[0], inputs=[self.mesh.id, pts, self.reach], outputs=[out],
                  device=self.device)
        return out.numpy().reshape(c.shape[:-1]).astype(np.float64)

    def cells(self, origin, cell: float, n: int, out: wp.array | None = None) -> wp.array:
        """y_bed at the centres of an n x n grid of ``cell`` [m] from ``origin`` (x, z), on the device
        (into ``out`` when given): no host copy."""
        if out is None or out.shape != (n, n):
            out = wp.empty((n, n), dtype=float, device=self.device)
        wp.launch(bed_at_cells, dim=(n, n), inputs=[self.mesh.id, wp.vec2(*origin), float(cell), self.reach],
                  outputs=[out], device=self.device)
        return out


def scenery_bed(meshes, centers: np.ndarray, device=None) -> np.ndarray | None:
    """y_bed [m] (still water at 0) at the (..., 2) points ``centers`` from the scenery ``meshes``
    (:class:`SceneryBed`); None without scenery."""
    bed = SceneryBed(meshes, device)
    return None if bed.empty else bed.at(centers)

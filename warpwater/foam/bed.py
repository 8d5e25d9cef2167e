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
and an island's or a beach's part above the water is dry. Scenery is taken at its rest pose.
"""

import numpy as np
import warp as wp

from ..core import KERNEL_OPTIONS, WarpwaterError

wp.set_module_options(KERNEL_OPTIONS)

DEEP = 1.0e4
"""Depth [m] given to cells with no scenery below them (deep water)."""


@wp.kernel
def bed_from_rays(mesh: wp.uint64, xz: wp.array(dtype=wp.vec2), reach: float, out: wp.array(dtype=float)):
    """out[i] = y_bed of cell i (module docstring): -d, +1 (dry) or -DEEP."""
    i = wp.tid()
    o = wp.vec3(xz[i][0], 0.0, xz[i][1])
    up = wp.mesh_query_ray(mesh, o, wp.vec3(0.0, 1.0, 0.0), reach)
    if up.result and up.sign < 0.0:
        out[i] = 1.0
        return
    down = wp.mesh_query_ray(mesh, o, wp.vec3(0.0, -1.0, 0.0), reach)
    if not down.result:
        out[i] = -DEEP
    elif down.sign < 0.0:
        out[i] = 1.0
    else:
        out[i] = -down.t


def scenery_bed(meshes, centers: np.ndarray, device=None) -> np.ndarray | None:
    """y_bed [m] (still water at 0) at the (N, N, 2) cell centres ``centers`` from the scenery
    ``meshes``: (points (V, 3), flat triangle indices) in the water's frame. None without
    scenery."""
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
    if not pts:
        return None
    p = np.concatenate(pts)
    reach = float(np.abs(p[:, 1]).max()) * 2.0 + 1.0
    mesh = wp.Mesh(points=wp.array(p.astype(np.float32), dtype=wp.vec3, device=device),
                   indices=wp.array(np.concatenate(idx).astype(np.int32), dtype=wp.int32, device=device))
    c = np.asarray(centers, np.float64)
    xz = wp.array(c.reshape(-1, 2).astype(np.float32), dtype=wp.vec2, device=device)
    out = wp.empty(xz.shape[0], dtype=float, device=device)
    wp.launch(bed_from_rays, dim=xz.shape[0], inputs=[mesh.id, xz, reach], outputs=[out], device=device)
    return out.numpy().reshape(c.shape[:2]).astype(np.float64)

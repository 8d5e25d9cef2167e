"""Hull masking in ``simulate``'s output: the water faces inside a floating body's dry volume.

Every frame each water mesh gets ``primvars:warpwater:dry`` (int[], ``uniform``: one value per
triangle of the written mesh, time-sampled): 1 where the triangle's centroid, in world space,
lies inside a body's dry volume at that frame's pose (generalised winding number > 1/2 of the
closed dry mesh, queried in the body frame: p_b = R^T (p - x_com)), else 0. A renderer or DCC
tool that draws the water can drop (or fade) the flagged faces; warpwater's own ray tracer masks
per hit instead (``render/dry_mask.py``). Scenes without dry volumes author nothing.
"""

import numpy as np
import warp as wp

from .core import KERNEL_OPTIONS

wp.set_module_options(KERNEL_OPTIONS)

DRY_PRIMVAR = "warpwater:dry"
"""Name of the per-face flag primvar (authored as ``primvars:warpwater:dry``)."""


@wp.kernel
def flag_dry_faces(
    points: wp.array(dtype=wp.vec3),
    indices: wp.array(dtype=wp.int32),
    local_to_world: wp.mat44,
    dry_count: int,
    dry_ids: wp.array(dtype=wp.uint64),
    body_q: wp.array(dtype=wp.transform),
    reach: wp.array(dtype=float),
    flags: wp.array(dtype=wp.int32),
):
    """flags[f] = 1 if the world centroid of face f is inside any dry volume (body frame)."""
    f = wp.tid()
    c = (points[indices[3 * f]] + points[indices[3 * f + 1]] + points[indices[3 * f + 2]]) / 3.0
    p = wp.transform_point(local_to_world, c)
    flag = int(0)
    for k in range(dry_count):
        local = wp.transform_point(wp.transform_inverse(body_q[k]), p)
        q = wp.mesh_query_point_sign_winding_number(dry_ids[k], local, reach[k], 2.0, 0.5)
        if q.result:
            if q.sign < 0.0:
                flag = 1
    flags[f] = flag


class DryFaces:
    """The dry volumes of a simulation's body groups (``scene_bodies._body_groups``) as body-frame
    ``wp.Mesh`` es, and :meth:`write` authoring the flag primvar of one water mesh per frame."""

    def __init__(self, groups, device):
        self.device = device
        self.entries = []  # (group, body index in its model)
        meshes, reach = [], []
        for g in groups:
            for b, dry in enumerate(g.model.body_dry_volume):
                if dry is None:
                    continue
                v, faces = dry
                meshes.append(wp.Mesh(points=wp.array(np.asarray(v, np.float32), dtype=wp.vec3, device=device),
                                      indices=wp.array(np.asarray(faces, np.int32).ravel(), dtype=wp.int32,
                                                       device=device),
                                      support_winding_number=True))
                reach.append(float(np.linalg.norm(v.max(0) - v.min(0))) * 1.01 + 1e-3)
                self.entries.append((g, b))
        self.meshes = meshes
        if meshes:
            self.ids = wp.array(np.array([m.id for m in meshes], np.uint64), dtype=wp.uint64, device=device)
            self.reach = wp.array(np.array(reach, np.float32), dtype=float, device=device)
            self.poses = wp.zeros(len(meshes), dtype=wp.transform, device=device)
        self._flags = {}

    def flags(self, surf) -> np.ndarray:
        """(F,) int32 flags of the surface's faces at the bodies' current poses (``g.s0``)."""
        q = np.stack([g.s0.body_q.numpy()[b] for g, b in self.entries]).astype(np.float32)
        self.poses.assign(q)
        n = surf.indices.shape[0] // 3
        out = self._flags.get(id(surf))
        if out is None or out.shape[0] != n:
            out = self._flags[id(surf)] = wp.zeros(n, dtype=wp.int32, device=self.device)
        wp.launch(flag_dry_faces, dim=n, device=self.device,
                  inputs=[surf.points, surf.indices, surf.local_to_world, len(self.meshes), self.ids, self.poses,
                          self.reach], outputs=[out])
        return out.numpy()

    def write(self, stage, prim_path: str, time_code: float, surf) -> None:
        """Author ``primvars:warpwater:dry`` of water prim ``prim_path`` at ``time_code`` (no-op
        without dry volumes)."""
        if not self.meshes:
            return
        from pxr import Sdf, UsdGeom, Vt

        flags = self.flags(surf)
        api = UsdGeom.PrimvarsAPI(stage.GetPrimAtPath(prim_path))
        pv = api.GetPrimvar(DRY_PRIMVAR)
        if not pv:
            pv = api.CreatePrimvar(DRY_PRIMVAR, Sdf.ValueTypeNames.IntArray, UsdGeom.Tokens.uniform)
        pv.Set(Vt.IntArray.FromNumpy(np.ascontiguousarray(flags, np.int32)), float(time_code))


__all__ = ["DRY_PRIMVAR", "DryFaces", "flag_dry_faces"]

"""Dry volumes in USD: ``rel warpwater:dryVolume`` on a body prim (docs/usd-schema.md).

Reading (:func:`read_dry_volume`): the relationship names one ``Mesh`` prim, closed (a proxy of
the hull's interior, typically ``purpose = "guide"`` so it is not drawn); its points, in the
proxy's own space (drawn proxies are refused: give them ``purpose = "guide"``), go through the proxy's world matrix (M S, warpwater's world) and then into
the body's shape frame, x_shape = R_q^T (x_world - p) with (p, q) the spec's initial pose.
Writing (:func:`author_dry_volume`): a ``guide`` Mesh child ``DryVolume`` of the body Xform
(whose transform is the shape frame, so its points are the shape-frame vertices) and the rel.

``pxr`` is imported inside functions only.
"""

from __future__ import annotations

import numpy as np

from ..core import WarpwaterError

DRY_VOLUME_REL = "warpwater:dryVolume"
"""Relationship on a body prim naming its dry-volume Mesh prim."""
DRY_VOLUME_CHILD = "DryVolume"
"""Name of the guide Mesh child :func:`author_dry_volume` writes."""


def _to_shape_frame(points_world: np.ndarray, position, orientation) -> np.ndarray:
    """x_shape = R_q^T (x - p) for unit quaternion q = (x, y, z, w): rotate by the conjugate."""
    q = np.asarray(orientation, dtype=np.float64)
    q = q / np.linalg.norm(q)
    u, w = -q[:3], q[3]
    v = np.asarray(points_world, dtype=np.float64) - np.asarray(position, dtype=np.float64)
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def read_dry_volume(body_prim, spec, units, triangles) -> tuple | None:
    """(vertices in the shape frame, faces, proxy prim path) of ``body_prim``'s
    ``warpwater:dryVolume``, or None when it has none; ``triangles(where, counts, indices,
    left_handed)`` triangulates the faces (``usd_physics._triangles``)."""
    from pxr import Usd, UsdGeom, UsdPhysics

    rel = body_prim.GetRelationship(DRY_VOLUME_REL)
    if not rel or not rel.HasAuthoredTargets():
        return None
    where = f"USD body {body_prim.GetPath()}: {DRY_VOLUME_REL}"
    targets = rel.GetTargets()
    if len(targets) != 1:
        raise WarpwaterError(f"{where} must name exactly one Mesh prim, got {len(targets)} targets "
                             f"({', '.join(map(str, targets)) or 'none'})")
    stage = body_prim.GetStage()
    prim = stage.GetPrimAtPath(targets[0])
    if not prim:
        raise WarpwaterError(f"{where} names {targets[0]}, which is missing from the stage; point it at the "
                             "closed Mesh prim of the hull's interior")
    if not prim.IsA(UsdGeom.Mesh):
        raise WarpwaterError(f"{where} names {targets[0]}, a {prim.GetTypeName() or 'typeless prim'}; it must be a "
                             "closed Mesh (the hull's interior, closed at the deck)")
    img = UsdGeom.Imageable(prim)
    if img.ComputeVisibility() != UsdGeom.Tokens.invisible and \
            img.ComputePurpose() not in (UsdGeom.Tokens.guide, UsdGeom.Tokens.proxy) and \
            not prim.HasAPI(UsdPhysics.CollisionAPI):
        raise WarpwaterError(f"{where} names {targets[0]}, a drawn Mesh: the renderer would show the proxy as an "
                             'opaque solid; give it uniform token purpose = "guide" (or make it invisible)')
    t = Usd.TimeCode.EarliestTime()
    mesh = UsdGeom.Mesh(prim)
    pts, counts, idx = (mesh.GetPointsAttr().Get(t), mesh.GetFaceVertexCountsAttr().Get(t),
                        mesh.GetFaceVertexIndicesAttr().Get(t))
    proxy = f"dry volume {targets[0]} (of body {body_prim.GetPath()})"
    if pts is None or counts is None or idx is None or len(pts) == 0:
        raise WarpwaterError(f"{proxy} needs points, faceVertexCounts and faceVertexIndices")
    pts = np.asarray(pts, dtype=np.float64).reshape(-1, 3)
    faces = triangles(proxy, counts, idx, mesh.GetOrientationAttr().Get() == UsdGeom.Tokens.leftHanded)
    m = units.world(np.array(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(t), dtype=np.float64))
    if np.linalg.det(m[:3, :3]) < 0.0:
        faces = faces[:, [0, 2, 1]]  # a mirroring transform flips the winding
    world = pts @ m[:3, :3] + m[3, :3]
    return _to_shape_frame(world, spec.position, spec.orientation), faces, str(targets[0])


def author_dry_volume(stage, body_path, spec) -> None:
    """Write ``spec.dry_volume`` below the body Xform ``body_path`` and point the rel at it."""
    from pxr import Sdf, UsdGeom, Vt

    if spec.dry_volume is None:
        return
    verts = np.ascontiguousarray(np.asarray(spec.dry_volume[0], dtype=np.float32))
    faces = np.ascontiguousarray(np.asarray(spec.dry_volume[1], dtype=np.int32))
    path = Sdf.Path(str(body_path)).AppendChild(DRY_VOLUME_CHILD)
    geom = UsdGeom.Mesh.Define(stage, path)
    geom.CreatePointsAttr().Set(Vt.Vec3fArray.FromNumpy(verts))
    geom.CreateFaceVertexCountsAttr().Set(Vt.IntArray.FromNumpy(np.full(len(faces), 3, np.int32)))
    geom.CreateFaceVertexIndicesAttr().Set(Vt.IntArray.FromNumpy(faces.reshape(-1)))
    geom.CreateSubdivisionSchemeAttr().Set(UsdGeom.Tokens.none)
    geom.CreatePurposeAttr().Set(UsdGeom.Tokens.guide)
    geom.CreateExtentAttr().Set(Vt.Vec3fArray.FromNumpy(np.stack([verts.min(0), verts.max(0)])))
    stage.GetPrimAtPath(str(body_path)).CreateRelationship(DRY_VOLUME_REL, custom=True).SetTargets([path])


__all__ = ["DRY_VOLUME_CHILD", "DRY_VOLUME_REL", "author_dry_volume", "read_dry_volume"]

"""Dry volumes (hull masking): the closed interior of a hollow hull, kept free of water.

A floating body may carry a *dry volume* D: a closed, outward-wound triangle mesh in the body's
shape frame (the frame ``position`` places), typically the hull's outer surface closed by a lid
at the deck line. D is the water the hull keeps out, so

    buoyancy  F_b = rho g V_sub(D) e_y          (hull.py eqs. 1-2 over D's triangles)
    mass, inertia: the body's own shape (its wood) or ``mass``

i.e. a hollow hull floats on its hull, not on its wood. D also carries the body's drag and
angular damping: its samples (``shapes.sample_shape`` over D) replace the shape's, and the
body volume V of ``BodyModel.body_volume`` is vol(D) (so V_sub / V of the angular damping
stays in [0, 1]). D should enclose the solid's submersible part: solid outside D (a keel
below the proxy, a mast) adds no buoyancy. The renderer shows no water surface inside D
and ``simulate`` flags the water faces inside it (``warpwater.scene_dry``).

Host-side (numpy): validation, volume and centroid of the polyhedron (tetrahedra from the
origin: V = sum a . (b x c) / 6, centroid = sum V_k (a + b + c) / 4 / V).
"""

import numpy as np

from ..core import WarpwaterError, check_finite
from .hull import check_closed


def check_dry_volume(value, where: str = "dry_volume"):
    """Validated ``(vertices (V, 3) float64, faces (F, 3) int64)`` of a dry volume, vertices
    welded (exact duplicates merged, so per-face USD points close up); a mesh that is not closed
    is refused: it cannot bound a volume."""
    if not isinstance(value, (tuple, list)) or len(value) != 2:
        raise WarpwaterError(f"{where} must be a (vertices (V, 3), faces (F, 3)) pair, got {type(value).__name__}")
    verts = check_finite(f"{where} vertices", value[0])
    if verts.ndim != 2 or verts.shape[1] != 3 or verts.shape[0] < 4:
        raise WarpwaterError(f"{where} vertices must have shape (V, 3) with V >= 4, got {verts.shape}")
    faces = np.asarray(value[1])
    if faces.ndim != 2 or faces.shape[1] != 3 or faces.shape[0] < 4 or not np.issubdtype(faces.dtype, np.integer):
        raise WarpwaterError(f"{where} faces must be integer triangles of shape (F, 3) with F >= 4, got "
                             f"{faces.dtype} {faces.shape}")
    if faces.min() < 0 or faces.max() >= len(verts):
        raise WarpwaterError(f"{where} faces must index vertices in [0, {len(verts) - 1}], got indices in "
                             f"[{faces.min()}, {faces.max()}]")
    uniq, inverse = np.unique(verts, axis=0, return_inverse=True)
    faces = inverse.ravel()[faces.astype(np.int64)]
    degenerate = (faces[:, 0] == faces[:, 1]) | (faces[:, 1] == faces[:, 2]) | (faces[:, 2] == faces[:, 0])
    faces = faces[~degenerate]
    edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    count = np.unique(edges, axis=0, return_counts=True)[1]
    open_edges, shared = int(np.sum(count == 1)), int(np.sum(count > 2))
    if open_edges or shared or len(faces) < 4:
        raise WarpwaterError(f"{where} is not closed, so it cannot bound a volume ({open_edges} open and {shared} "
                             "non-manifold edges); close the hull's interior with a lid at the deck line and fill "
                             "any holes")
    check_closed(faces, where)  # consistent winding
    volume, _ = volume_centroid(uniq, faces)
    if volume <= 0.0:
        raise WarpwaterError(f"{where} encloses {volume:g} m^3 (faces wound inward or degenerate); it must be wound "
                             "counter-clockwise seen from outside")
    return uniq, faces


def volume_centroid(vertices, faces) -> tuple[float, np.ndarray]:
    """(V, centroid) of a closed outward-wound mesh (float64)."""
    a, b, c = (np.asarray(vertices, np.float64)[faces[:, k]] for k in range(3))
    v6 = np.einsum("ij,ij->i", a, np.cross(b, c))
    volume = float(v6.sum() / 6.0)
    centroid = (v6[:, None] * (a + b + c)).sum(axis=0) / (4.0 * v6.sum()) if volume != 0.0 else np.zeros(3)
    return volume, centroid


__all__ = ["check_dry_volume", "volume_centroid"]

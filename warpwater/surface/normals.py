"""Area-weighted vertex normals of a triangle mesh: n_v = normalize(sum over the faces f at v of
(p1 - p0) x (p2 - p0)), the face normal weighted by twice its area; orientation from the winding
(counter-clockwise seen from the side the normal points to). A static water mesh without authored
normals gets these, and the renderer and the USD writer both use them."""

import warp as wp

from ..core import KERNEL_OPTIONS

wp.set_module_options(KERNEL_OPTIONS)


@wp.kernel
def accumulate_face_normals(points: wp.array(dtype=wp.vec3), indices: wp.array(dtype=wp.int32),
                            normals: wp.array(dtype=wp.vec3)):
    """normals[v] += (p1 - p0) x (p2 - p0) for each face's vertices (area weighting)."""
    f = wp.tid()
    i0 = indices[3 * f + 0]
    i1 = indices[3 * f + 1]
    i2 = indices[3 * f + 2]
    n = wp.cross(points[i1] - points[i0], points[i2] - points[i0])
    wp.atomic_add(normals, i0, n)
    wp.atomic_add(normals, i1, n)
    wp.atomic_add(normals, i2, n)


@wp.kernel
def normalize_normals(normals: wp.array(dtype=wp.vec3)):
    i = wp.tid()
    n = normals[i]
    length = wp.length(n)
    if length > 1.0e-20:
        normals[i] = n / length
    else:
        normals[i] = wp.vec3(0.0, 1.0, 0.0)


def vertex_normals(points: wp.array, indices: wp.array, out: wp.array | None = None) -> wp.array:
    """Area-weighted unit vertex normals of the triangles ``indices`` (flat int32, 3 a face) over
    ``points`` (vec3), written into ``out`` if given; no host readback. A vertex of no face (or of
    degenerate faces only) gets +y."""
    device = points.device
    if out is None:
        out = wp.zeros(points.shape[0], dtype=wp.vec3, device=device)
    else:
        out.zero_()
    wp.launch(accumulate_face_normals, dim=indices.shape[0] // 3, inputs=[points, indices, out], device=device)
    wp.launch(normalize_normals, dim=points.shape[0], inputs=[out], device=device)
    return out

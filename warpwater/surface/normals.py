"""Area-weighted vertex normals of a triangle mesh: n_v = normalize(sum over the faces f at v of
(p1 - p0) x (p2 - p0)), the face normal weighted by twice its area; orientation from the winding
(counter-clockwise seen from the side the normal points to). A static water mesh without authored
normals gets these, and the renderer and the USD writer both use them.

Gathered, not scattered: each vertex sums its faces in ascending face order from a vertex -> face
table (CSR, built once per index array), so the result is the same bits on every run and device
(float atomics would add in a schedule-dependent order on CUDA) and equals the sequential
scatter of the faces in order."""

import weakref

import numpy as np
import warp as wp

from ..core import KERNEL_OPTIONS

wp.set_module_options(KERNEL_OPTIONS)


@wp.kernel
def gather_vertex_normals(points: wp.array(dtype=wp.vec3), indices: wp.array(dtype=wp.int32),
                          vertex_start: wp.array(dtype=wp.int32), vertex_faces: wp.array(dtype=wp.int32),
                          normals: wp.array(dtype=wp.vec3)):
    """normals[v] = normalize(sum of (p1 - p0) x (p2 - p0) over v's faces, in face order); +y for a
    vertex of no face (or of degenerate faces only)."""
    v = wp.tid()
    n = wp.vec3(0.0)
    for k in range(vertex_start[v], vertex_start[v + 1]):
        f = vertex_faces[k]
        i0 = indices[3 * f + 0]
        i1 = indices[3 * f + 1]
        i2 = indices[3 * f + 2]
        n = n + wp.cross(points[i1] - points[i0], points[i2] - points[i0])
    length = wp.length(n)
    if length > 1.0e-20:
        normals[v] = n / length
    else:
        normals[v] = wp.vec3(0.0, 1.0, 0.0)


_TABLES: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()
"""{index array: (vertex count, vertex_start, vertex_faces)}, dropped with the index array."""


def vertex_face_table(indices: wp.array, vertex_count: int) -> tuple[wp.array, wp.array]:
    """(vertex_start (V + 1,), vertex_faces) of the triangles ``indices``: the faces of vertex v are
    ``vertex_faces[vertex_start[v]:vertex_start[v + 1]]``, ascending. Cached per index array (one
    readback of the topology, the first time)."""
    got = _TABLES.get(indices)
    if got is not None and got[0] == vertex_count:
        return got[1], got[2]
    tri = indices.numpy().reshape(-1).astype(np.int64)
    faces = np.repeat(np.arange(tri.size // 3, dtype=np.int32), 3)
    order = np.argsort(tri, kind="stable")  # stable: each vertex's faces stay ascending
    start = np.zeros(vertex_count + 1, np.int32)
    np.cumsum(np.bincount(tri, minlength=vertex_count)[:vertex_count], out=start[1:])
    dev = indices.device
    table = (wp.array(start, dtype=wp.int32, device=dev), wp.array(faces[order], dtype=wp.int32, device=dev))
    _TABLES[indices] = (vertex_count, *table)
    return table


def vertex_normals(points: wp.array, indices: wp.array, out: wp.array | None = None) -> wp.array:
    """Area-weighted unit vertex normals of the triangles ``indices`` (flat int32, 3 a face) over
    ``points`` (vec3), written into ``out`` if given; no host readback after the first call for an
    index array. A vertex of no face (or of degenerate faces only) gets +y."""
    device = points.device
    count = points.shape[0]
    if out is None:
        out = wp.empty(count, dtype=wp.vec3, device=device)
    start, faces = vertex_face_table(indices, count)
    wp.launch(gather_vertex_normals, dim=count, inputs=[points, indices, start, faces, out], device=device)
    return out

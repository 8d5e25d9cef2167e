"""Obstacles from meshes: the waterline of a closed triangle mesh cut by the plane y = level.

Each triangle whose vertices lie on both sides of the plane (a vertex with y >= level counts
as above, so every vertex has one side and no triangle is cut at a single point) crosses it
along one segment, from the crossing point on one edge to the crossing point on another:

    p = a + (level - y_a) / (y_b - y_a) (b - a)        for the edge (a, b), y_a < level <= y_b   (1)

A Warp kernel computes the segment of every triangle; the host joins segments that share a
crossed edge into closed loops (a closed mesh crosses each such edge in exactly two
triangles). The loops' (x, z) vertices are the obstacle polygons of
:class:`warpwater.flow.generate.FlowProblem`.
"""

import numpy as np
import warp as wp

from ..core import KERNEL_OPTIONS, WarpwaterError, check_finite

wp.set_module_options(KERNEL_OPTIONS)


@wp.func
def _edge_cross(pa: wp.vec3, pb: wp.vec3, level: float) -> wp.vec2:
    """(x, z) of eq. (1) on the edge (pa, pb), ordered so the result does not depend on the
    direction the edge is walked in (the two triangles sharing it get the same point)."""
    lo = pa
    hi = pb
    if pa[1] > pb[1] or (pa[1] == pb[1] and pa[0] > pb[0]):
        lo = pb
        hi = pa
    s = (level - lo[1]) / (hi[1] - lo[1])
    p = lo + s * (hi - lo)
    return wp.vec2(p[0], p[2])


@wp.kernel
def _waterline_segments(points: wp.array(dtype=wp.vec3), tris: wp.array2d(dtype=int), level: float,
                        ends: wp.array2d(dtype=wp.vec2), edges: wp.array2d(dtype=wp.vec2i),
                        crossed: wp.array(dtype=int)):
    """Per triangle: ``crossed`` 1 and the segment's two ends (points and crossed edges)."""
    t = wp.tid()
    i0 = tris[t, 0]
    i1 = tris[t, 1]
    i2 = tris[t, 2]
    idx = wp.vec3i(i0, i1, i2)
    up = wp.vec3i(0, 0, 0)
    n_up = int(0)
    for k in range(3):
        if points[idx[k]][1] >= level:
            up[k] = 1
            n_up += 1
    if n_up == 0 or n_up == 3:
        crossed[t] = 0
        return
    crossed[t] = 1
    m = int(0)
    for k in range(3):
        a = idx[k]
        b = idx[(k + 1) % 3]
        if up[k] != up[(k + 1) % 3]:
            ends[t, m] = _edge_cross(points[a], points[b], level)
            edges[t, m] = wp.vec2i(wp.min(a, b), wp.max(a, b))
            m += 1


def waterline_polygons(points, faces, level: float = 0.0, name: str = "obstacle mesh",
                       device="cpu") -> list[np.ndarray]:
    """The closed loops where the plane y = ``level`` cuts a closed mesh, as (K, 2) (x, z) arrays.

    Args:
        points: (V, 3) vertex positions [m] in the water's frame (y up, rest surface at y = 0).
        faces: (F, 3) triangle vertex indices.
        level: height of the cutting plane [m].
        name: what the mesh is, for error messages.

    Returns:
        One polygon per loop (empty list if the mesh does not reach through the plane).

    Raises:
        WarpwaterError: bad shapes or non-finite values, or a waterline that does not close
        (the mesh is open or non-manifold where the water cuts it).
    """
    pts = check_finite(f"{name} points", points).astype(np.float32)
    tri = np.asarray(faces)
    if pts.ndim != 2 or pts.shape[1] != 3 or tri.ndim != 2 or tri.shape[1] != 3 or len(tri) == 0:
        raise WarpwaterError(f"{name}: need (V, 3) points and (F >= 1, 3) triangles, got {pts.shape} and {tri.shape}")
    if tri.min() < 0 or tri.max() >= len(pts):
        raise WarpwaterError(f"{name}: triangle indices span [{tri.min()}, {tri.max()}] but there are {len(pts)} points")
    level = float(check_finite(f"{name} cut level", level))
    f = len(tri)
    ends = wp.zeros((f, 2), dtype=wp.vec2, device=device)
    edges = wp.zeros((f, 2), dtype=wp.vec2i, device=device)
    crossed = wp.zeros(f, dtype=int, device=device)
    wp.launch(_waterline_segments, dim=f, device=device,
              inputs=[wp.array(pts, dtype=wp.vec3, device=device), wp.array(tri.astype(np.int32), dtype=int, device=device),
                      level, ends, edges, crossed])
    hit = np.flatnonzero(crossed.numpy())
    if len(hit) == 0:
        return []
    seg_pts = ends.numpy()[hit].astype(np.float64)  # (S, 2 ends, 2)
    seg_edges = [tuple(map(tuple, e)) for e in edges.numpy()[hit]]
    # join segments through shared crossed edges: each edge must be crossed by exactly two triangles
    by_edge: dict = {}
    for s, (ea, eb) in enumerate(seg_edges):
        by_edge.setdefault(ea, []).append(s)
        by_edge.setdefault(eb, []).append(s)
    bad = [e for e, segs in by_edge.items() if len(segs) != 2]
    if bad:
        raise WarpwaterError(f"{name}: the waterline at y = {level:g} does not close: mesh edge {bad[0]} is crossed by "
                             f"{len(by_edge[bad[0]])} triangle(s) (a closed, manifold mesh crosses each edge in 2)")
    used = np.zeros(len(hit), dtype=bool)
    loops = []
    for start in range(len(hit)):
        if used[start]:
            continue
        used[start] = True
        loop = [seg_pts[start, 0]]
        edge = seg_edges[start][1]
        s = start
        while True:
            nxt = by_edge[edge][0] if by_edge[edge][1] == s else by_edge[edge][1]
            if nxt == start:
                break
            used[nxt] = True
            k = 0 if seg_edges[nxt][0] == edge else 1
            loop.append(seg_pts[nxt, k])
            edge = seg_edges[nxt][1 - k]
            s = nxt
        if len(loop) >= 3:
            loops.append(np.array(loop))
    return loops

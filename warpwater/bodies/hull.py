"""Hull buoyancy: the body's closed triangle surface clipped against the water (survey ref. [31]).

Spheres, capsules and meshes float on their surface triangles, not on voxel cells: a voxel
cell cut as a full cuboid over-counts the waterplane of a curved body (a 4^3 sphere: heave
period 19% short, draft off by 4% of the radius at density 50, docs/bodies.md). Each
vertex v of the hull gets its depth below the water straight above or below it,
d_v = eta(x_v, z_v) - y_v (``water_query.height_at``), the depth is interpolated linearly
over each triangle, and every triangle is clipped at d = 0 (Kerner's "Water interaction
model for boats in video games", the survey's [31]). For a submerged piece with outward area
vector S = (p_1 - p_0) x (p_2 - p_0) / 2 and vertex depths d_i, the divergence theorem on the
field (0, -(eta - y), 0) (divergence 1, zero on the waterline lid) gives the submerged volume
and its horizontal moment as sums over the pieces:

    V_sub = sum -S_y (d_0 + d_1 + d_2) / 3                                           (1)
    M     = sum -S_y (sum_i d_i r_i + (sum_i d_i)(sum_i r_i)) / 12                   (2)

(the integral of a product of two linear functions over a triangle, with r_i the vertex
offsets from the centre of mass). Buoyancy is rho g V_sub straight up, with torque about the
centre of mass rho g (-M_z, 0, M_x). Under a plane (flat water, or a wave whose surface is
linear over each triangle) (1)-(2) are exact for the polyhedron: a mesh is exact, and a
sphere or capsule is as exact as its tessellation, which is chosen here from measured errors
(:data:`SPHERE_LEVELS`, :data:`CAPSULE_SEGMENTS`) so that the equilibrium draft is within
:data:`DRAFT_GOAL` / 2 and the heave period within 2.5%.
"""

import math

import numpy as np
import warp as wp

from ..core import KERNEL_OPTIONS, WarpwaterError
from .water_query import water_at

wp.set_module_options(KERNEL_OPTIONS)

DRAFT_GOAL = 0.01
"""Equilibrium-draft goal [m] of the default body resolution (docs/bodies.md)."""
PERIOD_GOAL = 0.05
"""Heave-period goal (relative) of the default body resolution."""

SPHERE_LEVELS = {
    # icosphere subdivision level: (triangles, max |draft error| / r, max |heave period error|),
    # measured in float64 (bench/hull_reference.hull_errors) over 8 random orientations x densities
    # 50..950 kg/m^3 under flat water, vertices scaled so the polyhedron has the sphere's volume
    1: (80, 2.2e-3, 1.5e-2),
    2: (320, 1.5e-4, 2.2e-3),
    3: (1280, 6.1e-5, 2.9e-4),
}
CAPSULE_SEGMENTS = {
    # segments around the axis: (triangles, max |draft error| / r, max |heave period error|), measured
    # like SPHERE_LEVELS with the axis vertical and horizontal (random spin about it), half_height / r = 1, 4
    12: (144, 2.3e-2, 2.53e-2),
    16: (256, 1.3e-2, 1.6e-2),
    24: (576, 5.7e-3, 5.4e-3),
    32: (1024, 3.2e-3, 3.0e-3),
    48: (2304, 1.4e-3, 1.7e-3),
    64: (4096, 8.0e-4, 8.1e-4),
}


def sphere_level(radius: float) -> int:
    """Fewest icosphere subdivisions whose measured draft error (x radius) is <= DRAFT_GOAL / 2."""
    for level, (_, k, period) in SPHERE_LEVELS.items():
        if k * radius <= 0.5 * DRAFT_GOAL and period <= 0.5 * PERIOD_GOAL:
            return level
    return max(SPHERE_LEVELS)


def capsule_segments(radius: float) -> int:
    """Fewest segments around a capsule whose measured draft error (x radius) is <= DRAFT_GOAL / 2."""
    for n, (_, k, period) in CAPSULE_SEGMENTS.items():
        if k * radius <= 0.5 * DRAFT_GOAL and period <= 0.5 * PERIOD_GOAL:
            return n
    return max(CAPSULE_SEGMENTS)


def relative_force_error(r_min: float = 0.25, r_max: float = 2.0) -> float:
    """Largest measured buoyancy-force error / (rho g V) of the default sphere and capsule hulls of
    radius r_min..r_max [m]: a draft error k r gives rho g A_wp k r, and A_wp / V <= 0.75 / r for
    both shapes (sphere at its equator; capsule lying on the water: 2 / (pi r) < 0.75 / r), so
    0.75 k of the tessellation the rule picks (meshes are their own polyhedron: 0)."""
    radii = np.geomspace(r_min, r_max, 256)
    ks = [SPHERE_LEVELS[sphere_level(r)][1] for r in radii] + [CAPSULE_SEGMENTS[capsule_segments(r)][1] for r in radii]
    return 0.75 * float(max(ks))


def default_accuracy(r_min: float = 0.25, r_max: float = 2.0) -> tuple[float, float]:
    """(largest equilibrium-draft error [m], largest relative heave-period error) of the default
    sphere and capsule hulls of radius r_min..r_max [m], from the measured tables the builder picks
    its tessellation by (meshes are their own polyhedron: exact under flat water)."""
    radii = np.geomspace(r_min, r_max, 256)
    rows = [(SPHERE_LEVELS[sphere_level(r)], r) for r in radii] + \
        [(CAPSULE_SEGMENTS[capsule_segments(r)], r) for r in radii]
    return float(max(k * r for (_, k, _), r in rows)), float(max(period for (_, _, period), _ in rows))


def polyhedron_volume(vertices, faces) -> float:
    """Signed volume sum a . (b x c) / 6 of a closed, outward-wound triangle mesh."""
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def icosphere(level: int):
    """Unit icosphere: the icosahedron with each triangle split into 4, ``level`` times (outward)."""
    t = (1.0 + math.sqrt(5.0)) / 2.0
    v = np.array([[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t], [0, -1, -t], [0, 1, -t],
                  [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]], dtype=np.float64)
    f = np.array([[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4], [11, 10, 2],
                  [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9], [4, 9, 5],
                  [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]], dtype=np.int64)
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    for _ in range(level):
        edges = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
        uniq, inv = np.unique(edges, axis=0, return_inverse=True)
        mid = v[uniq[:, 0]] + v[uniq[:, 1]]
        mid /= np.linalg.norm(mid, axis=1, keepdims=True)
        m = inv.reshape(3, -1) + len(v)  # midpoints of edges (0,1), (1,2), (2,0) of each face
        v = np.concatenate([v, mid])
        f = np.concatenate([np.stack([f[:, 0], m[0], m[2]], 1), np.stack([f[:, 1], m[1], m[0]], 1),
                            np.stack([f[:, 2], m[2], m[1]], 1), np.stack([m[0], m[1], m[2]], 1)])
    return v, f


def sphere_hull(radius: float, level: int | None = None):
    """Hull (vertices [m], faces) of a sphere: an icosphere scaled to the sphere's exact volume."""
    level = sphere_level(radius) if level is None else int(level)
    v, f = icosphere(level)
    v *= radius * (4.0 / 3.0 * math.pi / polyhedron_volume(v, f)) ** (1.0 / 3.0)
    return v, f


def capsule_hull(radius: float, half_height: float, segments: int | None = None):
    """Hull of a capsule along Y: ``segments`` around the axis, segments / 4 latitude bands
    per cap, radii scaled so the polyhedron has the capsule's exact volume (the cylinder length kept)."""
    n = capsule_segments(radius) if segments is None else int(segments)
    if n < 4 or n % 4:
        raise WarpwaterError(f"capsule segments must be a multiple of 4, >= 4, got {n}")
    bands = n // 4
    phi = 2.0 * math.pi * np.arange(n) / n
    lat = 0.5 * math.pi * np.arange(bands + 1) / bands  # 0 at the equator .. pi/2 at the pole
    # rings (radius, y offset from the cylinder end, side) from the top pole down, poles excluded
    top = [(math.cos(a), math.sin(a), 1.0) for a in lat[:-1][::-1]]
    bot = [(math.cos(a), -math.sin(a), -1.0) for a in lat[:-1]]
    rings = top + bot

    def build(scale):
        verts = [[0.0, half_height + scale * radius, 0.0]]
        for rr, dy, side in rings:
            y = side * half_height + scale * radius * dy
            verts += [[scale * radius * rr * math.cos(p), y, -scale * radius * rr * math.sin(p)] for p in phi]
        verts.append([0.0, -half_height - scale * radius, 0.0])
        return np.asarray(verts, dtype=np.float64)

    faces = []
    k = np.arange(n)
    faces.append(np.stack([np.zeros(n, np.int64), 1 + k, 1 + (k + 1) % n], 1))
    for j in range(len(rings) - 1):
        a0, b0 = 1 + j * n, 1 + (j + 1) * n
        faces.append(np.stack([a0 + k, b0 + k, b0 + (k + 1) % n], 1))
        faces.append(np.stack([a0 + k, b0 + (k + 1) % n, a0 + (k + 1) % n], 1))
    last, pole = 1 + (len(rings) - 1) * n, 1 + len(rings) * n
    faces.append(np.stack([np.full(n, pole), last + (k + 1) % n, last + k], 1))
    faces = np.concatenate(faces)
    exact = math.pi * radius**2 * (2.0 * half_height + 4.0 / 3.0 * radius)
    lo, hi = 1.0, 1.2  # the inscribed hull is smaller: bisect the radial scale
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if polyhedron_volume(build(mid), faces) < exact else (lo, mid)
    return build(0.5 * (lo + hi)), faces


def check_closed(faces, name: str = "mesh") -> None:
    """Raise unless every undirected edge is used by exactly two faces, once in each direction
    (a closed, consistently wound 2-manifold surface); numpy only."""
    f = np.asarray(faces, dtype=np.int64)
    directed = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    undirected = np.sort(directed, axis=1)
    uniq, inv, count = np.unique(undirected, axis=0, return_inverse=True, return_counts=True)
    inv = inv.ravel()
    open_edges = int(np.sum(count == 1))
    shared = int(np.sum(count > 2))
    if open_edges or shared:
        bad_edge = count[inv] != 2
        bad_faces = int(np.unique(np.nonzero(bad_edge)[0] % len(f)).size)
        raise WarpwaterError(
            f"{name} is not watertight ({open_edges} open and {shared} non-manifold edges, {bad_faces} faces touch "
            "them); buoyancy needs a closed surface: close the holes (e.g. trimesh.repair.fill_holes) or use "
            "add_box/add_capsule")
    forward = (directed[:, 0] < directed[:, 1]).astype(np.int64)
    per_edge = np.bincount(inv, weights=forward, minlength=len(uniq))
    if np.any(per_edge != 1):
        raise WarpwaterError(
            f"{name} faces are not consistently wound ({int(np.sum(per_edge != 1))} edges are used twice in the "
            "same direction); fix with trimesh.repair.fix_winding")


# --------------------------------------------------------------------------------------------
# kernels


@wp.func
def piece_moments(r0: wp.vec3, r1: wp.vec3, r2: wp.vec3, d0: float, d1: float, d2: float) -> wp.vec4:
    """(M_x, M_y, M_z, V) of one submerged triangle piece (eqs. 1-2); d_i >= 0."""
    sy = 0.5 * wp.cross(r1 - r0, r2 - r0)[1]
    ds = d0 + d1 + d2
    m = (d0 * r0 + d1 * r1 + d2 * r2 + ds * (r0 + r1 + r2)) * (-sy / 12.0)
    return wp.vec4(m[0], m[1], m[2], -sy * ds / 3.0)


@wp.func
def clipped_triangle(r0: wp.vec3, r1: wp.vec3, r2: wp.vec3, d0: float, d1: float, d2: float) -> wp.vec4:
    """Eqs. 1-2 summed over the part of a triangle with depth d > 0 (d linear over it)."""
    s0 = d0 > 0.0
    s1 = d1 > 0.0
    s2 = d2 > 0.0
    n = int(s0) + int(s1) + int(s2)
    if n == 0:
        return wp.vec4(0.0)
    if n == 3:
        return piece_moments(r0, r1, r2, d0, d1, d2)
    # rotate (keeping the winding) so that vertex a is the odd one out
    a = r0
    b = r1
    c = r2
    da = d0
    db = d1
    dc = d2
    if (n == 1 and s1) or (n == 2 and not s1):
        a = r1
        b = r2
        c = r0
        da = d1
        db = d2
        dc = d0
    elif (n == 1 and s2) or (n == 2 and not s2):
        a = r2
        b = r0
        c = r1
        da = d2
        db = d0
        dc = d1
    pab = a + (da / (da - db)) * (b - a)
    pac = a + (da / (da - dc)) * (c - a)
    if n == 1:  # only a is submerged
        return piece_moments(a, pab, pac, da, 0.0, 0.0)
    # a is dry: the quad pab, b, c, pac
    return piece_moments(pab, b, c, 0.0, db, dc) + piece_moments(pab, c, pac, 0.0, dc, 0.0)


def hull_vertex_kernel_fn(params_type, sample_func, world_type=None):
    """Kernel: per hull vertex, its offset r = R p from the centre of mass and its depth eta - y
    (vertices from ``band_start``, :mod:`warpwater.cpu_threads`); with ``world_type`` (a
    ``WorldSeas`` struct type) the water of world ``body_world[b]`` of the vertex's body b."""
    query = water_at(params_type, sample_func, world_type)
    kernel_params = params_type if world_type is None else world_type

    def hull_vertex_depth(
        params: kernel_params,
        t: float,
        body_q: wp.array(dtype=wp.transform),
        hull_vertex_body: wp.array(dtype=wp.int32),
        hull_vertex: wp.array(dtype=wp.vec3),
        body_world: wp.array(dtype=wp.int32),
        hull_r: wp.array(dtype=wp.vec3),
        hull_depth: wp.array(dtype=float),
        band_start: int,
    ):
        i = wp.tid() + band_start
        b = hull_vertex_body[i]
        pose = body_q[b]
        r = wp.quat_rotate(wp.transform_get_rotation(pose), hull_vertex[i])
        p = wp.transform_get_translation(pose) + r
        hull_r[i] = r
        hull_depth[i] = query(params, body_world[b], wp.vec2(p[0], p[2]), t).height - p[1]

    return wp.kernel(hull_vertex_depth, module="unique", module_options=KERNEL_OPTIONS)


@wp.kernel
def hull_triangle_buoyancy(
    hull_triangle: wp.array(dtype=wp.vec3i),
    hull_triangle_body: wp.array(dtype=wp.int32),
    hull_r: wp.array(dtype=wp.vec3),
    hull_depth: wp.array(dtype=float),
    water_density: float,
    gravity: float,
    body_f: wp.array(dtype=wp.spatial_vector),
    body_submerged_volume: wp.array(dtype=float),
):
    """Buoyancy rho g V_sub e_y and torque rho g (-M_z, 0, M_x) of each clipped triangle (eqs. 1-2)."""
    i = wp.tid()
    tri = hull_triangle[i]
    mv = clipped_triangle(hull_r[tri[0]], hull_r[tri[1]], hull_r[tri[2]],
                          hull_depth[tri[0]], hull_depth[tri[1]], hull_depth[tri[2]])
    if mv[3] == 0.0:
        return
    rg = water_density * gravity
    b = hull_triangle_body[i]
    wp.atomic_add(body_f, b, wp.spatial_vector(wp.vec3(0.0, rg * mv[3], 0.0), wp.vec3(-rg * mv[2], 0.0, rg * mv[0])))
    wp.atomic_add(body_submerged_volume, b, mv[3])


__all__ = ["DRAFT_GOAL", "PERIOD_GOAL", "SPHERE_LEVELS", "CAPSULE_SEGMENTS", "capsule_hull", "check_closed",
           "icosphere", "polyhedron_volume", "relative_force_error", "sphere_hull"]

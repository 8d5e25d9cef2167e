"""Shape geometry for floating bodies: volume, inertia and buoyancy sample points.

(Spheres, capsules and meshes take their buoyancy from their hull, ``hull.py``; their samples
carry the drag. Boxes take both from the samples below, which are exact for a box.)

Every body is sampled by a regular grid of cells over its local bounding box. A cell is kept
when part of it lies inside the shape; its sample point is the centroid of the inside part
and its volume the inside fraction times the cell volume, both estimated from
``SUBSAMPLES**3`` sub-points per cell (:func:`classify_cells`). Box cells are exactly inside,
so a box is sampled exactly. For spheres, capsules and meshes the sample volumes are then
rescaled so they sum to the exact shape volume, and the points are shifted by the (tiny)
difference between their volume centroid and the exact centre of mass, so a fully submerged
body feels exactly rho g V at its centre of mass (no spurious torque). At run time each sample
stands for a cuboid of the grid's cell size, cut exactly by the water (``cell_cut.py``).

The body frame has its origin at the centre of mass. Boxes, spheres and capsules are
centred there; a capsule's axis is the local Y axis. Meshes keep their own axes, translated
to the mesh's centre of mass.
"""

import math

import numpy as np
import warp as wp

from ..core import KERNEL_OPTIONS, WarpwaterError, check_finite, check_int, check_positive

wp.set_module_options(KERNEL_OPTIONS)

SUBSAMPLES = 4
"""Sub-points per axis and cell estimating each cell's inside fraction and centroid (4**3 = 64)."""

MAX_CELLS_PER_AXIS = 256
MAX_CELLS = 1 << 22

SHAPE_BOX = wp.constant(0)
SHAPE_SPHERE = wp.constant(1)
SHAPE_CAPSULE = wp.constant(2)
SHAPE_MESH = wp.constant(3)


@wp.func
def point_inside(kind: int, p: wp.vec3, radius: float, half_height: float, mesh: wp.uint64) -> bool:
    """Inside test in the body frame: sphere |p| <= r; capsule dist(p, Y segment) <= r;
    mesh: generalised winding number > 1/2."""
    if kind == SHAPE_BOX:
        return True
    if kind == SHAPE_SPHERE:
        return wp.length_sq(p) <= radius * radius
    if kind == SHAPE_CAPSULE:
        y = wp.clamp(p[1], -half_height, half_height)
        return wp.length_sq(p - wp.vec3(0.0, y, 0.0)) <= radius * radius
    q = wp.mesh_query_point_sign_winding_number(mesh, p, 1.0e9, 2.0, 0.5)
    return q.sign < 0.0


@wp.kernel
def classify_cells(
    kind: int,
    radius: float,
    half_height: float,
    mesh: wp.uint64,
    origin: wp.vec3,
    cell: wp.vec3,
    nx: int,
    ny: int,
    sub: int,
    cell_inside_fraction: wp.array(dtype=float),
    cell_centroid: wp.array(dtype=wp.vec3),
):
    """Per grid cell: fraction of ``sub**3`` sub-points inside the shape and their centroid."""
    i = wp.tid()
    ix = i % nx
    iy = (i // nx) % ny
    iz = i // (nx * ny)
    lo = origin + wp.cw_mul(cell, wp.vec3(float(ix), float(iy), float(iz)))
    inv = 1.0 / float(sub)
    count = int(0)
    acc = wp.vec3(0.0)
    for a in range(sub):
        for b in range(sub):
            for c in range(sub):
                f = wp.vec3((float(a) + 0.5) * inv, (float(b) + 0.5) * inv, (float(c) + 0.5) * inv)
                p = lo + wp.cw_mul(cell, f)
                if point_inside(kind, p, radius, half_height, mesh):
                    count += 1
                    acc += p
    cell_inside_fraction[i] = float(count) / float(sub * sub * sub)
    if count > 0:
        cell_centroid[i] = acc / float(count)
    else:
        cell_centroid[i] = lo + 0.5 * cell


# --------------------------------------------------------------------------------------------
# grid resolution


def grid_counts(extent, samples_per_axis=None, sample_count=None) -> tuple[int, int, int]:
    """Cells per axis of the sampling grid over a bounding box of size ``extent`` [m].

    ``samples_per_axis``: an int (same count on each axis) or three ints; ``sample_count``:
    a target number of grid cells, split so cells are close to cubes
    (n_i = max(1, round(extent_i / c)), c = cbrt(prod(extent) / sample_count)). Give at most
    one; the default is 4 per axis.
    """
    if samples_per_axis is not None and sample_count is not None:
        raise WarpwaterError(
            f"give samples_per_axis or sample_count, not both (got samples_per_axis={samples_per_axis!r}, "
            f"sample_count={sample_count!r})")
    extent = np.asarray(extent, dtype=np.float64)
    if sample_count is not None:
        count = check_int("sample_count", sample_count, 1, MAX_CELLS)
        c = (float(np.prod(extent)) / count) ** (1.0 / 3.0)
        n = [max(1, min(MAX_CELLS_PER_AXIS, int(round(e / c)))) for e in extent]
    else:
        spa = 4 if samples_per_axis is None else samples_per_axis
        if np.ndim(spa) == 0:
            spa = (spa, spa, spa)
        spa = list(spa)
        if len(spa) != 3:
            raise WarpwaterError(f"samples_per_axis must be an int or 3 ints, got {samples_per_axis!r}")
        n = [check_int(f"samples_per_axis[{k}]", v, 1, MAX_CELLS_PER_AXIS) for k, v in enumerate(spa)]
    if n[0] * n[1] * n[2] > MAX_CELLS:
        raise WarpwaterError(f"sampling grid {n} has {n[0] * n[1] * n[2]} cells; at most {MAX_CELLS} allowed")
    return n[0], n[1], n[2]


# --------------------------------------------------------------------------------------------
# sampling


def sample_shape(kind: int, lower, upper, counts, *, radius=0.0, half_height=0.0, mesh=None,
                 exact_volume: float, com=(0.0, 0.0, 0.0)):
    """Sample points [m] (body frame), volumes [m^3] and cell size [m] of a shape.

    Runs :data:`classify_cells` on the CPU device (the builder is host-side), then keeps the
    cells with a non-zero inside fraction and rescales their volumes to ``exact_volume``.
    """
    lower = np.asarray(lower, dtype=np.float64)
    upper = np.asarray(upper, dtype=np.float64)
    nx, ny, nz = counts
    cell = (upper - lower) / np.array([nx, ny, nz], dtype=np.float64)
    n = nx * ny * nz
    sub = 1 if kind == SHAPE_BOX else SUBSAMPLES
    frac = wp.empty(n, dtype=float, device="cpu")
    centroid = wp.empty(n, dtype=wp.vec3, device="cpu")
    mesh_id = wp.uint64(mesh.id if mesh is not None else 0)
    wp.launch(classify_cells, dim=n, device="cpu",
              inputs=[int(kind), float(radius), float(half_height), mesh_id, wp.vec3(*lower), wp.vec3(*cell),
                      nx, ny, sub],
              outputs=[frac, centroid])
    frac = frac.numpy().astype(np.float64)
    keep = frac > 0.0
    if not np.any(keep):
        raise WarpwaterError(
            f"no sampling cell of the {counts} grid lies inside the shape; raise samples_per_axis")
    points = centroid.numpy().astype(np.float64)[keep]
    volumes = frac[keep] * float(np.prod(cell))
    volumes *= exact_volume / volumes.sum()
    # move the volume centroid onto the exact centre of mass
    points += np.asarray(com, dtype=np.float64) - (points * volumes[:, None]).sum(axis=0) / volumes.sum()
    return points, volumes, cell


# --------------------------------------------------------------------------------------------
# mass properties (per unit density: multiply by density for mass and inertia)


def box_properties(half_extents):
    """Volume V = 8 hx hy hz and unit-density inertia I = V/3 diag(hy²+hz², hx²+hz², hx²+hy²)."""
    hx, hy, hz = half_extents
    v = 8.0 * hx * hy * hz
    return v, np.diag([v / 3.0 * (hy * hy + hz * hz), v / 3.0 * (hx * hx + hz * hz), v / 3.0 * (hx * hx + hy * hy)])


def sphere_properties(radius):
    """V = 4/3 pi r³, I = 2/5 V r² (unit density)."""
    v = 4.0 / 3.0 * math.pi * radius**3
    return v, np.eye(3) * 0.4 * v * radius * radius


def capsule_properties(radius, half_height):
    """Capsule along Y: cylinder (length 2h) plus two hemispheres.

    I_yy = m_c r²/2 + m_s 2r²/5; I_xx = I_zz = m_c (r²/4 + h²/3) + m_s (2r²/5 + h² + 3hr/4),
    with m_c = pi r² 2h and m_s = 4/3 pi r³ at unit density.
    """
    r, h = radius, half_height
    mc = math.pi * r * r * 2.0 * h
    ms = 4.0 / 3.0 * math.pi * r**3
    iyy = mc * r * r / 2.0 + ms * 0.4 * r * r
    ixx = mc * (r * r / 4.0 + h * h / 3.0) + ms * (0.4 * r * r + h * h + 0.75 * h * r)
    return mc + ms, np.diag([ixx, iyy, ixx])


def waterplane_area_bound(extent) -> float:
    """Upper bound [m²] on any planar cross-section of a box of size ``extent``: the section
    is no larger than its projection, |n_x| A_yz + |n_y| A_xz + |n_z| A_xy <= sqrt(sum A²)."""
    ex, ey, ez = extent
    return math.sqrt((ey * ez) ** 2 + (ex * ez) ** 2 + (ex * ey) ** 2)


def load_mesh(vertices, faces):
    """Validate a closed, outward-wound triangle mesh; return it as a ``trimesh.Trimesh`` (imported here)."""
    verts = check_finite("vertices", vertices)
    if verts.ndim != 2 or verts.shape[1] != 3 or verts.shape[0] < 4:
        raise WarpwaterError(f"vertices must have shape (V, 3) with V >= 4, got {verts.shape}")
    f = np.asarray(faces)
    if f.ndim != 2 or f.shape[1] != 3 or f.shape[0] < 4:
        raise WarpwaterError(f"faces must have shape (F, 3) with F >= 4 (triangles), got {f.shape}")
    if not np.issubdtype(f.dtype, np.integer):
        raise WarpwaterError(f"faces must hold integer vertex indices, got dtype {f.dtype}")
    if f.min() < 0 or f.max() >= verts.shape[0]:
        raise WarpwaterError(
            f"faces must index vertices in [0, {verts.shape[0] - 1}], got indices in [{f.min()}, {f.max()}]")
    try:
        import trimesh
    except ImportError as exc:  # pragma: no cover - trimesh is a dependency
        raise WarpwaterError("add_mesh needs the trimesh package (pip install trimesh)") from exc
    tm = trimesh.Trimesh(vertices=verts, faces=f.astype(np.int64), process=True)
    # our own edge check (trimesh's broken_faces / winding repair need networkx)
    from .hull import check_closed

    check_closed(np.asarray(tm.faces))
    if tm.volume <= 0.0:
        raise WarpwaterError(
            f"mesh volume is {tm.volume:g} m^3 (faces wound inward or degenerate); reverse the face order "
            "so normals point outward")
    return tm


def check_size(name: str, value, shape=None) -> np.ndarray:
    arr = check_positive(name, value)
    if shape is not None and arr.shape != shape:
        raise WarpwaterError(f"{name} must have shape {shape}, got {arr.shape}")
    return arr

"""Regular rest grids on the still water plane, built on the device."""

import warp as wp

from ..core import KERNEL_OPTIONS

wp.set_module_options(KERNEL_OPTIONS)


@wp.kernel
def build_grid_points(origin: wp.vec2, spacing: wp.vec2, nx: int, nz: int,
                      rest: wp.array(dtype=wp.vec3), uv: wp.array(dtype=wp.vec2)):
    """Vertex (i, j) -> rest point (x0 + i dx, 0, z0 + j dz), uv = (i / (nx - 1), j / (nz - 1)); index j nx + i."""
    v = wp.tid()
    i = v % nx
    j = v // nx
    rest[v] = wp.vec3(origin[0] + float(i) * spacing[0], 0.0, origin[1] + float(j) * spacing[1])
    uv[v] = wp.vec2(float(i) / float(nx - 1), float(j) / float(nz - 1))


@wp.kernel
def build_grid_indices(nx: int, indices: wp.array(dtype=wp.int32)):
    """Two triangles per quad, wound so that the flat grid's normal is +Y (right-handed)."""
    q = wp.tid()
    i = q % (nx - 1)
    j = q // (nx - 1)
    a = j * nx + i
    b = a + nx  # +z
    c = a + 1  # +x
    d = b + 1
    o = q * 6
    indices[o + 0] = a
    indices[o + 1] = b
    indices[o + 2] = c
    indices[o + 3] = c
    indices[o + 4] = b
    indices[o + 5] = d

"""Texel geometry and bilinear lookups of the environment's two map layouts (the layouts are
described in :mod:`warpwater.render.environment`): a (6, N, N) cubemap, faces +X, -X, +Y, -Y,
+Z, -Z, and an (H, W) lat-long map, row 0 at the zenith."""

import warp as wp

from ..core import KERNEL_OPTIONS

wp.set_module_options(KERNEL_OPTIONS)


@wp.func
def cube_texel_direction(face: int, s: float, t: float) -> wp.vec3:
    """Unnormalised direction through face coordinates (s, t) in [-1, 1] of cubemap face ``face``."""
    if face == 0:
        return wp.vec3(1.0, -t, -s)
    if face == 1:
        return wp.vec3(-1.0, -t, s)
    if face == 2:
        return wp.vec3(s, 1.0, t)
    if face == 3:
        return wp.vec3(s, -1.0, -t)
    if face == 4:
        return wp.vec3(s, -t, 1.0)
    return wp.vec3(-s, -t, -1.0)


@wp.func
def cube_face_coords(d: wp.vec3):
    """Face index and face coordinates (s, t) in [-1, 1] of direction ``d`` (inverse of the above)."""
    ax = wp.abs(d[0])
    ay = wp.abs(d[1])
    az = wp.abs(d[2])
    face = int(0)
    s = float(0.0)
    t = float(0.0)
    if ax >= ay and ax >= az:
        if d[0] > 0.0:
            face = 0
            s = -d[2] / ax
        else:
            face = 1
            s = d[2] / ax
        t = -d[1] / ax
    elif ay >= az:
        s = d[0] / ay
        if d[1] > 0.0:
            face = 2
            t = d[2] / ay
        else:
            face = 3
            t = -d[2] / ay
    else:
        t = -d[1] / az
        if d[2] > 0.0:
            face = 4
            s = d[0] / az
        else:
            face = 5
            s = -d[0] / az
    return face, s, t


@wp.func
def cube_bilinear_texels(d: wp.vec3, n: int):
    """Face, texel rows (r0, r1), columns (c0, c1) and weights (fx, fy) of a bilinear cubemap
    lookup along ``d`` on n x n faces (texel centres, clamped at face edges)."""
    face, s, t = cube_face_coords(d)
    x = wp.clamp((s + 1.0) * 0.5 * float(n) - 0.5, 0.0, float(n - 1))
    y = wp.clamp((t + 1.0) * 0.5 * float(n) - 0.5, 0.0, float(n - 1))
    c0 = int(wp.floor(x))
    r0 = int(wp.floor(y))
    return face, r0, wp.min(r0 + 1, n - 1), c0, wp.min(c0 + 1, n - 1), x - float(c0), y - float(r0)


@wp.func
def _sample_cube(cube: wp.array3d(dtype=wp.vec3), d: wp.vec3) -> wp.vec3:
    face, r0, r1, c0, c1, fx, fy = cube_bilinear_texels(d, cube.shape[1])
    top = (1.0 - fx) * cube[face, r0, c0] + fx * cube[face, r0, c1]
    bottom = (1.0 - fx) * cube[face, r1, c0] + fx * cube[face, r1, c1]
    return (1.0 - fy) * top + fy * bottom


@wp.func
def latlong_coords(d: wp.vec3):
    """Lat-long texture coordinates (u, v) in [0, 1] of unit direction ``d``."""
    u = 0.5 + wp.atan2(d[0], -d[2]) / (2.0 * wp.pi)
    v = wp.acos(wp.clamp(d[1], -1.0, 1.0)) / wp.pi
    return u, v


@wp.func
def latlong_bilinear(img: wp.array2d(dtype=wp.vec3), u: float, v: float) -> wp.vec3:
    """Bilinear lookup of a lat-long image at (u, v) in [0, 1]: u wraps around, v is clamped."""
    h = img.shape[0]
    w = img.shape[1]
    x = u * float(w) - 0.5
    y = wp.clamp(v * float(h) - 0.5, 0.0, float(h - 1))
    xf = wp.floor(x)
    fx = x - xf
    c0 = ((int(xf) % w) + w) % w
    c1 = (c0 + 1) % w
    r0 = int(wp.floor(y))
    r1 = wp.min(r0 + 1, h - 1)
    fy = y - float(r0)
    top = (1.0 - fx) * img[r0, c0] + fx * img[r0, c1]
    bottom = (1.0 - fx) * img[r1, c0] + fx * img[r1, c1]
    return (1.0 - fy) * top + fy * bottom


@wp.func
def _sample_latlong(img: wp.array2d(dtype=wp.vec3), d: wp.vec3) -> wp.vec3:
    u, v = latlong_coords(d)
    return latlong_bilinear(img, u, v)

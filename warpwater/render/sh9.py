"""Order-2 real spherical harmonics of distant light (Ramamoorthi & Hanrahan 2001): the basis
Y_k, the clamped-cosine weights A_l, and the projection of an environment map onto them,

    sh_k = A_l sum over texels L(w) Y_k(w) dw,

summed in a fixed order (:func:`project_sh`) so that every run gives the same coefficients (an
atomic scatter would not on CUDA)."""

import warp as wp

from ..core import KERNEL_OPTIONS
from .env_maps import cube_texel_direction

wp.set_module_options(KERNEL_OPTIONS)


@wp.func
def sh9_basis(n: wp.vec3, k: int) -> float:
    """Real spherical harmonic Y_k(n), k = 0..8 for (l, m) = (0,0), (1,-1), (1,0), (1,1), (2,-2..2)."""
    x = n[0]
    y = n[1]
    z = n[2]
    if k == 0:
        return 0.282095
    if k == 1:
        return 0.488603 * y
    if k == 2:
        return 0.488603 * z
    if k == 3:
        return 0.488603 * x
    if k == 4:
        return 1.092548 * x * y
    if k == 5:
        return 1.092548 * y * z
    if k == 6:
        return 0.315392 * (3.0 * z * z - 1.0)
    if k == 7:
        return 1.092548 * x * z
    return 0.546274 * (x * x - y * y)


@wp.func
def sh9_band_weight(k: int) -> float:
    """Clamped-cosine convolution weights A_l: pi (l = 0), 2 pi / 3 (l = 1), pi / 4 (l = 2)."""
    if k == 0:
        return wp.pi
    if k < 4:
        return 2.0 * wp.pi / 3.0
    return 0.25 * wp.pi


@wp.func
def sh_cube_term(cube: wp.array3d(dtype=wp.vec3), scale: float, f: int, r: int, c: int, k: int) -> wp.vec3:
    """A_l L(w) Y_k(w) dw of cube texel (f, r, c), dw = (4 / N^2) / (1 + s^2 + t^2)^(3/2)."""
    n = cube.shape[1]
    s = 2.0 * (float(c) + 0.5) / float(n) - 1.0
    t = 2.0 * (float(r) + 0.5) / float(n) - 1.0
    q = 1.0 + s * s + t * t
    dw = 4.0 / (float(n) * float(n) * q * wp.sqrt(q))
    d = wp.normalize(cube_texel_direction(f, s, t))
    return (cube[f, r, c] * (scale * dw)) * (sh9_basis(d, k) * sh9_band_weight(k))


@wp.func
def sh_latlong_term(img: wp.array2d(dtype=wp.vec3), scale: float, r: int, c: int, k: int) -> wp.vec3:
    """A_l L(w) Y_k(w) dw of lat-long texel (r, c), dw = (2 pi / W)(cos theta_top - cos theta_bottom)
    (the texel's exact solid angle; Y_k at the texel centre)."""
    h = img.shape[0]
    w = img.shape[1]
    theta = (float(r) + 0.5) / float(h) * wp.pi
    phi = ((float(c) + 0.5) / float(w) - 0.5) * 2.0 * wp.pi
    st = wp.sin(theta)
    d = wp.vec3(st * wp.sin(phi), wp.cos(theta), -st * wp.cos(phi))
    theta0 = float(r) / float(h) * wp.pi
    theta1 = float(r + 1) / float(h) * wp.pi
    dw = (2.0 * wp.pi / float(w)) * (wp.cos(theta0) - wp.cos(theta1))
    return (img[r, c] * (scale * dw)) * (sh9_basis(d, k) * sh9_band_weight(k))


@wp.kernel
def project_sh_cube_rows(cube: wp.array3d(dtype=wp.vec3), scale: float, rows: wp.array2d(dtype=wp.vec3)):
    """rows[k, f N + r] = sum over the columns c of texel row (f, r) of :func:`sh_cube_term`, in
    order (no atomics: the same sum on every run and device order, unlike a scatter)."""
    k, fr = wp.tid()
    n = cube.shape[1]
    acc = wp.vec3(0.0)
    for c in range(n):
        acc = acc + sh_cube_term(cube, scale, fr // n, fr % n, c, k)
    rows[k, fr] = acc


@wp.kernel
def project_sh_latlong_rows(img: wp.array2d(dtype=wp.vec3), scale: float, rows: wp.array2d(dtype=wp.vec3)):
    """rows[k, r] = sum over the columns c of :func:`sh_latlong_term`, in order."""
    k, r = wp.tid()
    acc = wp.vec3(0.0)
    for c in range(img.shape[1]):
        acc = acc + sh_latlong_term(img, scale, r, c, k)
    rows[k, r] = acc


@wp.kernel
def project_sh_cube_texels(cube: wp.array3d(dtype=wp.vec3), scale: float, sh: wp.array(dtype=wp.vec3)):
    """sh[k] = sum over every texel in (f, r, c) order of :func:`sh_cube_term`: one running sum
    (the CPU's order, one thread a coefficient)."""
    k = wp.tid()
    acc = wp.vec3(0.0)
    for f in range(cube.shape[0]):
        for r in range(cube.shape[1]):
            for c in range(cube.shape[2]):
                acc = acc + sh_cube_term(cube, scale, f, r, c, k)
    sh[k] = acc


@wp.kernel
def project_sh_latlong_texels(img: wp.array2d(dtype=wp.vec3), scale: float, sh: wp.array(dtype=wp.vec3)):
    """sh[k] = sum over every texel in (r, c) order of :func:`sh_latlong_term` (the CPU's order)."""
    k = wp.tid()
    acc = wp.vec3(0.0)
    for r in range(img.shape[0]):
        for c in range(img.shape[1]):
            acc = acc + sh_latlong_term(img, scale, r, c, k)
    sh[k] = acc


@wp.kernel
def sum_sh_rows(rows: wp.array2d(dtype=wp.vec3), sh: wp.array(dtype=wp.vec3)):
    """sh[k] = sum of rows[k, :] in order: the irradiance SH projection of the environment,
    sh_k = sum over texels A_l L(w) Y_k(w) dw, as a fixed-order two-level sum."""
    k = wp.tid()
    acc = wp.vec3(0.0)
    for r in range(rows.shape[1]):
        acc = acc + rows[k, r]
    sh[k] = acc


def project_sh(cube: bool, texture: wp.array, intensity: float, sh: wp.array, device) -> None:
    """Fill ``sh`` (9 vec3) with the irradiance SH coefficients of a cubemap (``cube``) or a
    lat-long map, A_l L_lm, deterministically: on the CPU one running sum per coefficient over the
    texels in order (the bits the renderer's CPU references were made with), on a GPU rows summed
    in order, then the rows (9 sequential threads over every texel would take milliseconds there)."""
    if not wp.get_device(device).is_cuda:
        kernel = project_sh_cube_texels if cube else project_sh_latlong_texels
        wp.launch(kernel, dim=9, inputs=[texture, intensity], outputs=[sh], device=device)
        return
    if cube:
        count = texture.shape[0] * texture.shape[1]
        rows = wp.empty((9, count), dtype=wp.vec3, device=device)
        wp.launch(project_sh_cube_rows, dim=(9, count), inputs=[texture, intensity], outputs=[rows], device=device)
    else:
        rows = wp.empty((9, texture.shape[0]), dtype=wp.vec3, device=device)
        wp.launch(project_sh_latlong_rows, dim=(9, texture.shape[0]), inputs=[texture, intensity], outputs=[rows],
                  device=device)
    wp.launch(sum_sh_rows, dim=9, inputs=[rows], outputs=[sh], device=device)

"""Water height and velocity under a world point, from any wave model's ``sample`` @wp.func.

A wave model gives the surface as a map of rest points x0 = (x, z) of the still plane,
P(x0, t) = (x0_x, 0, x0_z) + d(x0, t). For height fields (flat water, sum of sines) the
horizontal part of d is zero and the height under world (x, z) is simply d_y(x, z). For
Gerstner or choppy FFT waves the surface points move sideways, so the height under a world
point needs the rest point x0 solving

    x0 + d_xz(x0, t) = x.                                                         (1)

:func:`height_at` solves (1) by Newton's method on F(x0) = x0 + d_xz(x0) - x with the
Jacobian J = I + [[dd_x/dx, dd_x/dz], [dd_z/dx, dd_z/dz]] that ``WaveSample`` already holds
(``ddx``, ``ddz``), falling back to the fixed-point step x0 <- x - d_xz(x0) where
det J < 0.2 (near folds). Starting from x0 = x, four iterations reach float32 round-off for
Gerstner waves of steepness Q k A up to 0.8 (see tests/bodies/test_bodies_water_query.py).
Where the surface folds over (det J <= 0 somewhere) (1) has several roots; one is returned.

Buoyancy (``buoyancy.py``) and the host helper :func:`query_water` use the same function,
built once per (Params, sample) pair like the kernels in ``warpwater.waves.base``.
"""

import functools

import numpy as np
import warp as wp

from .. import cpu_threads
from ..core import KERNEL_OPTIONS, WarpwaterError, check_finite, check_int, resolve_device
from ..waves.base import WaveModel, wave_normal

wp.set_module_options(KERNEL_OPTIONS)

HEIGHT_ITERATIONS = 4
"""Newton iterations of :func:`height_at` (each costs one ``sample`` call; one more is made at the end)."""


@wp.struct
class WaterQuery:
    """The water surface above or below one world point (x, z)."""

    height: float
    """Surface height eta [m] (world y) at the world point."""
    velocity: wp.vec3
    """Velocity [m/s] of the surface particle found there (``WaveSample.velocity`` at x0)."""
    normal: wp.vec3
    """Unit surface normal there."""
    rest_xz: wp.vec2
    """Rest point x0 [m] solving x0 + d_xz(x0, t) = (x, z)."""


@functools.cache
def height_at(params_type, sample_func, iterations: int = HEIGHT_ITERATIONS):
    """Build ``height_at(params, xz, t) -> WaterQuery`` for one wave model type.

    Args:
        params_type: the model's ``Params`` @wp.struct.
        sample_func: the model's ``sample(params, xz, t) -> WaveSample`` @wp.func.
        iterations: Newton steps solving x0 + d_xz(x0, t) = xz (eq. 1 of this module).

    Returns:
        A @wp.func usable in any kernel. Cached per (params_type, sample_func, iterations).
    """
    iterations = check_int("iterations", iterations, 0, 64)

    def height_at_fn(p: params_type, xz: wp.vec2, t: float) -> WaterQuery:
        x0 = xz
        for _k in range(iterations):
            s = sample_func(p, x0, t)
            fx = x0[0] + s.displacement[0] - xz[0]
            fz = x0[1] + s.displacement[2] - xz[1]
            # J = [[1 + ddx.x, ddz.x], [ddx.z, 1 + ddz.z]]
            a = 1.0 + s.ddx[0]
            b = s.ddz[0]
            c = s.ddx[2]
            d = 1.0 + s.ddz[2]
            det = a * d - b * c
            if det > 0.2:
                x0 = wp.vec2(x0[0] - (d * fx - b * fz) / det, x0[1] - (a * fz - c * fx) / det)
            else:
                x0 = wp.vec2(x0[0] - fx, x0[1] - fz)
        s = sample_func(p, x0, t)
        q = WaterQuery()
        q.height = s.displacement[1]
        q.velocity = s.velocity
        q.normal = wave_normal(s)
        q.rest_xz = x0
        return q

    name = f"height_at_{params_type.__name__}_{sample_func.key}_{iterations}".replace(".", "_")
    height_at_fn.__name__ = name
    height_at_fn.__qualname__ = name
    return wp.func(height_at_fn)


@functools.cache
def water_at(params_type, sample_func, world_type=None):
    """``water_at(params, w, xz, t) -> WaterQuery``: :func:`height_at` of world ``w``.

    ``world_type`` None: ``params`` is the model's own struct and ``w`` is ignored (one sea);
    else ``params`` is a :class:`~warpwater.waves.world_seas.WorldSeas` struct of that type and
    the query runs the child's own :func:`height_at` on ``params.worlds[w]`` (so world w floats
    exactly as on its child model alone)."""
    query = height_at(params_type, sample_func)
    if world_type is None:
        def water_at_fn(p: params_type, w: int, xz: wp.vec2, t: float) -> WaterQuery:
            return query(p, xz, t)
    else:
        def water_at_fn(p: world_type, w: int, xz: wp.vec2, t: float) -> WaterQuery:
            return query(p.worlds[w], xz, t)
    kind = "one" if world_type is None else world_type.__name__
    name = f"water_at_{params_type.__name__}_{sample_func.key}_{kind}".replace(".", "_")
    water_at_fn.__name__ = name
    water_at_fn.__qualname__ = name
    return wp.func(water_at_fn)


@functools.cache
def query_water_kernel(params_type, sample_func):
    """Kernel writing :class:`WaterQuery` fields at world points (x, z) (points from
    ``band_start``, :mod:`warpwater.cpu_threads`)."""
    query = height_at(params_type, sample_func)

    def query_water_points(
        params: params_type,
        world_xz: wp.array(dtype=wp.vec2),
        t: float,
        out_height: wp.array(dtype=float),
        out_velocity: wp.array(dtype=wp.vec3),
        out_normal: wp.array(dtype=wp.vec3),
        out_rest_xz: wp.array(dtype=wp.vec2),
        band_start: int,
    ):
        i = wp.tid() + band_start
        q = query(params, world_xz[i], t)
        out_height[i] = q.height
        out_velocity[i] = q.velocity
        out_normal[i] = q.normal
        out_rest_xz[i] = q.rest_xz

    return wp.kernel(query_water_points, module="unique", module_options=KERNEL_OPTIONS)


class WaterQueryResult:
    """Device arrays of one :func:`query_water` call (length N)."""

    def __init__(self, count: int, device):
        self.height = wp.empty(count, dtype=float, device=device)
        """Surface height eta [m], shape (N,), float32."""
        self.velocity = wp.empty(count, dtype=wp.vec3, device=device)
        """Surface particle velocity [m/s], shape (N,), vec3."""
        self.normal = wp.empty(count, dtype=wp.vec3, device=device)
        """Unit surface normal, shape (N,), vec3."""
        self.rest_xz = wp.empty(count, dtype=wp.vec2, device=device)
        """Rest point x0 [m] with x0 + d_xz(x0) = (x, z), shape (N,), vec2."""

    def numpy(self) -> dict[str, np.ndarray]:
        return {k: getattr(self, k).numpy() for k in ("height", "velocity", "normal", "rest_xz")}


def query_water(model: WaveModel, world_xz, t: float = 0.0, device=None) -> WaterQueryResult:
    """Water height, velocity, normal and rest point under world points ``world_xz`` [m].

    Args:
        model: any :class:`~warpwater.waves.base.WaveModel` instance.
        world_xz: (N, 2) array of world (x, z) [m], or a ``wp.array(dtype=wp.vec2)``.
        t: time [s].
        device: Warp device (``None``: current device).

    Returns:
        :class:`WaterQueryResult` of device arrays; nothing is read back to the host.
    """
    if not isinstance(model, WaveModel):
        raise WarpwaterError(f"model must be a warpwater WaveModel instance, got {model!r}")
    device = resolve_device(device)
    t = float(check_finite("t", t))
    if not isinstance(world_xz, wp.array):
        arr = check_finite("world_xz", world_xz)
        if arr.ndim != 2 or arr.shape[1] != 2:
            raise WarpwaterError(f"world_xz must have shape (N, 2), got {arr.shape}")
        world_xz = wp.array(arr.astype(np.float32), dtype=wp.vec2, device=device)
    n = world_xz.shape[0]
    out = WaterQueryResult(n, device)
    if n == 0:
        return out
    kernel = query_water_kernel(model.Params, model.sample)
    cpu_threads.launch(kernel, n, [model.params(device), world_xz, model.kernel_time(t, device)],
                       [out.height, out.velocity, out.normal, out.rest_xz], device)
    return out

"""Foam of the dynamic wave layer: injected where the layer steepens, decaying by a half-life (issue 17, point 4).

A coverage map f in [0, 1] on the layer's N x N samples. After every layer step (state time t_n+1)

    f <- min(1, f q + dt G max(0, |grad h| - s_0)),      q = 2^(-dt / T_half),

with |grad h| the central-difference slope of the state height h (one-sided at the grid's edge),
s_0 the slope threshold, G the injection rate [1/s per unit slope above s_0] and T_half the
half-life [s]. q is computed in float64 and rounded once, so without injection the foam total
decays by exactly q per step: by 1/2 every T_half / dt steps (float32 rounding of each sample).
Still water (h = 0) never makes foam; a wave steeper than s_0 does while it is that steep.
``DynamicFoam.add`` puts foam down directly (a Gaussian, clamped at 1): a ``MovingSource`` with
``hull_foam`` does it under its footprint every step, before the layer's step. ``DynamicFoam.deposit``
puts down foam *areas* A_i [m^2] at many points at once from device arrays (one thread per point,
a window of +-3 r_i), each spread by a normalised Gaussian and the sum clamped at 1:

    f <- min(1, f + sum_i A_i / (pi r_i^2) exp(-|x - x_i|^2 / r_i^2))

(the covered area sum_ij f dx^2 grows by sum_i A_i, to 1e-4 for r_i >= dx, e^-9 cut off by the
window, while nothing reaches 1): how ``CoupledStep(hull_foam=...)`` marks the bodies' waterlines.

The map follows the layer: it moves with ``recenter`` (whole cells), is cleared by ``reset`` and
advances only with the state (never with how often ``update`` is called). ``foam_at`` samples it
bilinearly at the state time t_n (zero outside the grid), as the spectral ocean's foam map is
sampled for a surface's ``foam`` output and the USD foam primvar.
"""

import numpy as np
import warp as wp

from ...core import KERNEL_OPTIONS, WarpwaterError, check_finite, check_range
from .kernels import shift_grid

wp.set_module_options(KERNEL_OPTIONS)


@wp.kernel
def foam_step(field: wp.array2d(dtype=wp.vec2), inv_2dx: float, threshold: float, inject: float, keep: float,
              foam: wp.array2d(dtype=float)):
    """f = min(1, f keep + inject max(0, |grad h| - threshold)) (module docstring); inject = G dt."""
    i, j = wp.tid()
    n = field.shape[0]
    i0 = wp.max(i - 1, 0)
    i1 = wp.min(i + 1, n - 1)
    j0 = wp.max(j - 1, 0)
    j1 = wp.min(j + 1, n - 1)
    hx = (field[i1, j][0] - field[i0, j][0]) * inv_2dx * 2.0 / float(i1 - i0)
    hz = (field[i, j1][0] - field[i, j0][0]) * inv_2dx * 2.0 / float(j1 - j0)
    s = wp.sqrt(hx * hx + hz * hz)
    f = foam[i, j] * keep
    if s > threshold:
        f = wp.min(f + inject * (s - threshold), 1.0)
    foam[i, j] = f


@wp.kernel
def foam_gaussian(foam: wp.array2d(dtype=float), origin: wp.array(dtype=wp.vec2), cell: float, center: wp.vec2,
                  inv_r2: float, amount: float):
    """f = min(1, f + amount exp(-|x_ij - center|^2 / r^2)) (``DynamicFoam.add``)."""
    i, j = wp.tid()
    d = origin[0] + wp.vec2(float(i), float(j)) * cell - center
    g = amount * wp.exp(-wp.dot(d, d) * inv_r2)
    if g > 0.0:
        foam[i, j] = wp.min(foam[i, j] + g, 1.0)


@wp.kernel
def foam_deposit(foam: wp.array2d(dtype=float), origin: wp.array(dtype=wp.vec2), cell: float,
                 xz: wp.array(dtype=wp.vec2), area: wp.array(dtype=float), radius: wp.array(dtype=float)):
    """foam += A_i / (pi r_i^2) exp(-|x - x_i|^2 / r_i^2) over |x - x_i| <= 3 r_i, one thread per
    point i (atomic adds; ``foam_clamp`` then caps at 1). A_i = 0 adds nothing (exactly)."""
    t = wp.tid()
    a = area[t]
    if a == 0.0:
        return
    r = radius[t]
    n = foam.shape[0]
    inv_r2 = 1.0 / (r * r)
    peak = a * inv_r2 / wp.pi
    u = (xz[t] - origin[0]) / cell
    w = 3.0 * r / cell
    i0 = wp.max(int(wp.floor(u[0] - w)), 0)
    i1 = wp.min(int(wp.ceil(u[0] + w)), n - 1)
    j0 = wp.max(int(wp.floor(u[1] - w)), 0)
    j1 = wp.min(int(wp.ceil(u[1] + w)), n - 1)
    r9 = 9.0 * r * r
    for i in range(i0, i1 + 1):
        for j in range(j0, j1 + 1):
            d = origin[0] + wp.vec2(float(i), float(j)) * cell - xz[t]
            d2 = wp.dot(d, d)
            if d2 <= r9:
                wp.atomic_add(foam, i, j, peak * wp.exp(-d2 * inv_r2))


@wp.kernel
def foam_clamp(foam: wp.array2d(dtype=float)):
    """f = min(f, 1)."""
    i, j = wp.tid()
    foam[i, j] = wp.min(foam[i, j], 1.0)


@wp.kernel
def foam_sample(foam: wp.array2d(dtype=float), origin: wp.array(dtype=wp.vec2), inv_cell: float,
                xz: wp.array(dtype=wp.vec2), out: wp.array(dtype=float)):
    """Bilinear foam at rest points; 0 outside [origin, origin + (N - 1) dx] (NaN too)."""
    t = wp.tid()
    n = foam.shape[0]
    o = origin[0]
    u = (xz[t][0] - o[0]) * inv_cell
    v = (xz[t][1] - o[1]) * inv_cell
    f = float(0.0)
    fn = float(n - 1)
    if u >= 0.0 and u <= fn and v >= 0.0 and v <= fn:
        i0 = wp.min(int(wp.floor(u)), n - 2)
        j0 = wp.min(int(wp.floor(v)), n - 2)
        wu = u - float(i0)
        wv = v - float(j0)
        a = foam[i0, j0] * (1.0 - wu) + foam[i0 + 1, j0] * wu
        b = foam[i0, j0 + 1] * (1.0 - wu) + foam[i0 + 1, j0 + 1] * wu
        f = a * (1.0 - wv) + b * wv
    out[t] = f


def _number(name: str, value, lo: float, lo_open: bool) -> float:
    arr = check_range(name, value, lo, lo_open=lo_open)
    if arr.ndim != 0:
        raise WarpwaterError(f"{name} must be a single number, got an array of shape {arr.shape}")
    return float(arr)


class DynamicFoam:
    """The foam map of a :class:`DynamicWaves` layer (module docstring); built by
    ``DynamicWaves.enable_foam``.

    Args:
        threshold: slope s_0 >= 0 above which foam is injected (0.2 ~ 11 deg).
        gain: injection rate G [1/s] > 0 per unit slope above s_0.
        half_life: T_half [s] > 0 of the exponential decay.
    """

    def __init__(self, layer, threshold: float = 0.2, gain: float = 5.0, half_life: float = 2.0):
        self.threshold, self.gain, self.half_life = self.check(threshold, gain, half_life)
        self.layer = layer
        self.keep = float(np.float32(2.0 ** (-layer.dt / self.half_life)))
        """q = 2^(-dt / T_half), rounded once to float32."""
        self.map = None
        self.allocate(layer.device)

    @staticmethod
    def check(threshold: float = 0.2, gain: float = 5.0, half_life: float = 2.0) -> tuple[float, float, float]:
        """(s_0, G, T_half) as floats, or an error naming the ``warpwater:`` attribute
        (foam_threshold >= 0, foam_gain > 0, foam_half_life > 0, each finite)."""
        return (_number("foam_threshold", threshold, 0.0, False), _number("foam_gain", gain, 0.0, True),
                _number("foam_half_life", half_life, 0.0, True))

    def allocate(self, device) -> None:
        """(Re)build the map on ``device``, carrying its values."""
        n = self.layer.resolution
        old = None if self.map is None else self.map.numpy()
        self.map = wp.zeros((n, n), dtype=float, device=device)
        self._scratch = None
        if old is not None:
            self.map.assign(wp.array(old, dtype=float, device=device))

    def advance(self) -> None:
        """One step of decay and injection from the layer's state h (after the layer's step)."""
        layer = self.layer
        n = layer.resolution
        wp.launch(foam_step, (n, n), device=layer.device,
                  inputs=[layer._field, 0.5 / layer.cell, self.threshold, self.gain * layer.dt, self.keep],
                  outputs=[self.map])

    def add(self, x: float, z: float, radius: float, amount: float) -> None:
        """f <- min(1, f + amount exp(-|x_ij - (x, z)|^2 / radius^2)): foam put down directly, e.g.
        at a hull (``MovingSource(hull_foam=...)``); amount in [0, 1]."""
        x = float(check_finite("x", x))
        z = float(check_finite("z", z))
        radius = _number("radius", radius, 0.0, True)
        amount = float(check_range("amount", amount, 0.0, 1.0))
        layer = self.layer
        n = layer.resolution
        wp.launch(foam_gaussian, (n, n), device=layer.device,
                  inputs=[self.map, layer._params.origin, layer.cell, wp.vec2(x, z), 1.0 / (radius * radius), amount])

    def deposit(self, xz: wp.array, area: wp.array, radius: wp.array) -> None:
        """f <- min(1, f + sum_i A_i / (pi r_i^2) exp(-|x - x_i|^2 / r_i^2)) (module docstring):
        foam areas A_i [m^2] >= 0 at world points x_i [m], radius r_i [m] > 0, as device arrays
        on the layer's device (vec2, float, float; used as they are, unchecked: device data)."""
        layer = self.layer
        count = xz.shape[0]
        if area.shape[0] != count or radius.shape[0] != count:
            raise WarpwaterError(f"deposit: xz, area and radius must have one entry per point, got "
                                 f"{count}, {area.shape[0]} and {radius.shape[0]}")
        if count == 0:
            return
        n = layer.resolution
        wp.launch(foam_deposit, count, device=layer.device,
                  inputs=[self.map, layer._params.origin, layer.cell, xz, area, radius])
        wp.launch(foam_clamp, (n, n), device=layer.device, inputs=[self.map])

    def shift(self, di: int, dj: int) -> None:
        """Move with the grid (``DynamicWaves.recenter``)."""
        if self._scratch is None:
            self._scratch = wp.empty_like(self.map)
        n = self.layer.resolution
        wp.launch(shift_grid, (n, n), device=self.layer.device, inputs=[self.map, di, dj, wp.float32(0.0)],
                  outputs=[self._scratch])
        wp.copy(self.map, self._scratch)

    def sample(self, rest_xz, out=None) -> wp.array:
        """Foam in [0, 1] at world rest points (x, z) [m] (device array)."""
        layer = self.layer
        d = layer.device
        if not isinstance(rest_xz, wp.array):
            rest_xz = wp.array(np.asarray(check_finite("rest_xz", rest_xz), dtype=np.float32).reshape(-1, 2),
                               dtype=wp.vec2, device=d)
        if out is None:
            out = wp.empty(rest_xz.shape[0], dtype=float, device=d)
        wp.launch(foam_sample, rest_xz.shape[0], device=d,
                  inputs=[self.map, layer._params.origin, 1.0 / layer.cell, rest_xz], outputs=[out])
        return out

    def total(self) -> float:
        """sum f dx^2 [m^2] (float64, reads back): the foam-covered area."""
        return float(self.map.numpy().astype(np.float64).sum()) * self.layer.cell**2

    def numpy(self) -> np.ndarray:
        return self.map.numpy().astype(np.float64)


"""Moving sources for the dynamic wave layer: a smooth volume source on a straight path (issue 17, point 4).

A :class:`MovingSource` is one volume source (``sources.move_volume_sources``) of volume V [m^3]
spread by a Gaussian of radius a [m], carried at constant velocity U [m/s]. Each layer step at the
state time t_n it moves the spread from p_n to p_n+1 = p_n + U dt and then steps the layer:

    h += S_a(p_n+1) V - S_a(p_n) V,        then        (h, phi) -> one exact step.

The difference of the two spreads is -dt U . grad(S_a V): Michell's thin-ship source/sink pair,
water raised ahead of the source and lowered behind it, so the source pushes a displaced volume V
through the water like a submerged body. The water it adds is exactly V (at its first step, or
ramped in over ``ramp_steps``); every later step adds exactly 0 (``sources.py``: float32 rounding).

Kelvin wake. On deep water a source moving at U radiates the stationary waves of phase speed
U cos(theta) (theta from the course), k = g / (U^2 cos^2 theta); they fill a wedge behind the source
whose outermost cusp lines make the half-angle asin(1/3) = 19.47 deg with the course, whatever U.
The classic angle needs a source that radiates the cusp waves (k_c = 3 g / (2 U^2), theta = 35.26
deg) at least as strongly as the short diverging waves: a moderate source-size Froude number
Fr_a = U / sqrt(g a). Measured (tests/waves/test_dynamic_wake.py, docs/dynamic_waves.md): Fr_a = 0.8
gives 19.8 deg at two speeds; at Fr_a <= 0.6 the cusp waves (k_c a = 1.5 / Fr_a^2 >= 4) are so weak
beside the transverse waves and the start-up transient that the envelope peak moves inwards. A source
small beside U^2 / g (large Fr_a) radiates mostly short diverging waves and the visible wake
narrows as ~ 1 / Fr_a (Rabaud & Moisy 2013), although the geometric wedge is still 19.47 deg.

Following the source: with ``follow=(dx, dz)`` the grid is recentred after each step on the
source position + (dx, dz) [m] (``DynamicWaves.recenter``: whole cells, the waves stay put in the
world; the water that leaves the grid is lost with it).
"""

import math

import numpy as np

from ...core import WarpwaterError, check_finite, check_int, check_range
from .path_source import PathSource


def kelvin_half_angle() -> float:
    """The Kelvin wedge half-angle asin(1/3) [deg] (19.47)."""
    return math.degrees(math.asin(1.0 / 3.0))


def source_froude(speed: float, radius: float, gravity: float) -> float:
    """Fr_a = U / sqrt(g a), the source-size Froude number (module docstring)."""
    return speed / math.sqrt(gravity * radius)


class MovingSource(PathSource):
    """A volume source of ``volume`` [m^3] and Gaussian ``radius`` [m] moving from ``start`` (x, z)
    [m] at constant ``velocity`` (Ux, Uz) [m/s] over a :class:`DynamicWaves` layer.

    Args:
        layer: the :class:`~warpwater.waves.dynamic.DynamicWaves` it disturbs.
        start: world (x, z) [m] at the layer's current state time.
        velocity: (Ux, Uz) [m/s], finite.
        volume: V [m^3], finite (negative: a trough-making sink).
        radius: a [m] in (0, ``sources.max_source_radius(layer)``].
        ramp_steps: the volume grows linearly to V over this many steps (>= 1; 1 = at once),
            which keeps the starting transient small.
        follow: None, or the offset (dx, dz) [m] of the grid centre from the source: the grid is
            recentred on source + offset after every step.
        hull_foam: foam rate [1/s] >= 0 put down under the source each step (dt hull_foam
            exp(-r^2 / a^2), ``DynamicFoam.add``; the layer needs ``enable_foam``); 0 = none.

    :meth:`step` moves the source and steps the layer; ``position`` is p_n, ``steps`` the count.
    The source moves only in its own steps: drive the layer with :meth:`step` / :meth:`advance_to`
    (or :func:`step_sources` for several), not by ``layer.update(t)`` alone, which would step the
    layer with the source standing still.
    """

    def __init__(self, layer, start, velocity, volume: float, radius: float, ramp_steps: int = 1, follow=None,
                 hull_foam: float = 0.0):
        self._init_spread(layer, volume, radius, ramp_steps, hull_foam, "moving source")
        self.position = self._pair("start", start)
        self.velocity = self._pair("velocity", velocity)
        self.follow = None if follow is None else self._pair("follow", follow)

    @staticmethod
    def _pair(name: str, value) -> np.ndarray:
        a = check_finite(name, value).astype(np.float64).reshape(-1)
        if a.shape != (2,):
            raise WarpwaterError(f"{name} must be (x, z), got {a.shape[0]} numbers")
        return a

    @property
    def speed(self) -> float:
        """|U| [m/s]."""
        return float(np.hypot(*self.velocity))

    def froude(self) -> float:
        """Fr_a = |U| / sqrt(g a) on this layer (module docstring)."""
        return source_froude(self.speed, self.radius, self.layer.gravity)

    def next_position(self) -> np.ndarray:
        """p_n + U dt (:meth:`PathSource.move` moves the spread there; with :func:`step_sources`
        several sources share a layer)."""
        return self.position + self.velocity * self.layer.dt

    def step(self, count: int = 1) -> None:
        """``count`` layer steps, each: :meth:`move`, step the layer once, recentre the grid if following."""
        step_sources(self.layer, [self], count)

    def advance_to(self, t: float) -> None:
        """Step until the layer's state is at ``layer.steps_at(t)`` (then ``layer.update(t)`` steps
        no further, so the source moved on every step). A layer with no state time yet starts at
        t_start = its ``start_time``, else 0 (as its sources do)."""
        t = float(check_finite("t", t))
        layer = self.layer
        if layer.state_time is None:
            layer._touch_state()
        self.step(max(0, layer.steps_at(t) - layer.steps))


def step_sources(layer, sources, count: int = 1) -> None:
    """``count`` steps of ``layer`` with every source in ``sources`` moved before each step (in list
    order); the grid is recentred after each step on the first source that has ``follow``."""
    count = check_int("count", count, 0)
    for s in sources:
        if s.layer is not layer:
            raise WarpwaterError("sources: every MovingSource must belong to this layer")
    lead = next((s for s in sources if s.follow is not None), None)
    for _ in range(count):
        for s in sources:
            s.move()
        layer.step(1)
        if lead is not None:
            c = lead.position + lead.follow
            layer.recenter(c[0], c[1])


# ------------------------------------------------------------------------------------------------
# measurement (host side, float64: tests and docs)


def cusp_line_angle(layer, source_xz, direction, distances, threshold: float = 0.3, smooth: float | None = None,
                    through_source: bool = True):
    """Half-angle [deg] of the outermost cusp lines of the wake behind ``source_xz`` (x, z) [m]
    moving along the unit ``direction``, from the layer's state height h (reads back).

    For each distance s in ``distances`` [m] behind the source, the cross-section of h at that s is
    made an envelope: |h| maximised over a window of +-``smooth`` [m] along the course (default 2
    cells; half a transverse wavelength pi U^2 / g works well). On each side the lateral offset
    y(s) of the outermost local maximum of the envelope above ``threshold`` times the
    cross-section's largest value is taken (refined by a parabola through its neighbours), and fitted by least squares over both sides:
    y = tan(alpha) s (``through_source``: apex at the source) or y = tan(alpha) s + c (one slope, one
    intercept per side: the cusp lines' direction only). Returns (alpha [deg], s, y_left, y_right)."""
    h, _ = layer.state_numpy()
    n, dx = layer.resolution, layer.cell
    ox, oz = layer.origin
    d = np.asarray(direction, dtype=np.float64)
    d = d / np.hypot(*d)
    side = np.array([-d[1], d[0]])
    check_range("threshold", threshold, 0.0, 1.0, lo_open=True)
    smooth = 2.0 * dx if smooth is None else float(smooth)
    lat = np.arange(-n, n + 1) * dx * 0.5  # lateral samples, half a cell apart
    along = np.arange(-smooth, smooth + 1e-9, 0.5 * dx)

    def sample(px, pz):
        u = (px - ox) / dx
        v = (pz - oz) / dx
        ok = (u >= 0) & (u < n - 1) & (v >= 0) & (v < n - 1)
        i = np.clip(np.floor(u).astype(int), 0, n - 2)
        j = np.clip(np.floor(v).astype(int), 0, n - 2)
        wu, wv = u - i, v - j
        val = (h[i, j] * (1 - wu) * (1 - wv) + h[i + 1, j] * wu * (1 - wv) + h[i, j + 1] * (1 - wu) * wv
               + h[i + 1, j + 1] * wu * wv)
        return np.where(ok, val, 0.0)

    s_ok, y_l, y_r = [], [], []
    for s in distances:
        base = np.asarray(source_xz, dtype=np.float64) - d * s
        pts = base[None, None, :] + along[:, None, None] * d + lat[None, :, None] * side
        env = np.abs(sample(pts[..., 0], pts[..., 1])).max(axis=0)
        top = env.max()
        if top <= 0.0:
            continue
        k = 1 + np.nonzero((env[1:-1] >= env[:-2]) & (env[1:-1] >= env[2:]) & (env[1:-1] >= threshold * top))[0]
        # parabola through the peak and its neighbours: the peak to a fraction of a sample
        em, e0, ep = env[k - 1], env[k], env[k + 1]
        curv = em - 2.0 * e0 + ep
        frac = np.where(curv < 0.0, 0.5 * (em - ep) / np.where(curv < 0.0, curv, -1.0), 0.0)
        y = lat[k] + np.clip(frac, -0.5, 0.5) * (lat[1] - lat[0])
        ys = [y.max() if (y > 0).any() else np.nan, -y.min() if (y < 0).any() else np.nan]
        if np.isfinite(ys).all():
            s_ok.append(s)
            y_l.append(ys[0])
            y_r.append(ys[1])
    s_ok, y_l, y_r = map(np.asarray, (s_ok, y_l, y_r))
    if len(s_ok) < 3:
        raise WarpwaterError(f"cusp_line_angle: found cusp peaks at only {len(s_ok)} distances; need 3")
    if through_source:  # y = tan(alpha) s on both sides: the wedge's apex at the source
        tan = float(np.sum(s_ok * (y_l + y_r)) / (2.0 * np.sum(s_ok * s_ok)))
        return math.degrees(math.atan(tan)), s_ok, y_l, y_r
    # one slope, two intercepts: [s 1 0; s 0 1] [t, c_l, c_r] = [y_l; y_r]
    m = len(s_ok)
    a = np.zeros((2 * m, 3))
    a[:m, 0] = s_ok
    a[m:, 0] = s_ok
    a[:m, 1] = 1.0
    a[m:, 2] = 1.0
    sol = np.linalg.lstsq(a, np.concatenate([y_l, y_r]), rcond=None)[0]
    return math.degrees(math.atan(sol[0])), s_ok, y_l, y_r

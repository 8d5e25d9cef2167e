"""A volume source that follows a path of positions over the dynamic layer (issue 17, point 5).

:class:`PathSource` moves one volume source along any position function p(t) (e.g. a USD prim's
animated world position, interpolated as USD interpolates its time samples). Each layer step at the state time t_n it moves the spread of
its volume V [m^3] (Gaussian radius a [m], ``sources.move_volume_sources``) from p(t_n) to
p(t_n+1) = p(t_n + dt) (:class:`~warpwater.waves.dynamic.wake.MovingSource` is the straight line,
p_n+1 = p_n + U dt):

    h += S_a(p(t_n+1)) V_n+1 - S_a(p(t_n)) V_n,     V_n = V min(1, n / ramp_steps),

a source ahead of the moving body and a sink behind it (Michell's thin ship, as in ``wake.py``).
The water added is V in all (over ``ramp_steps``); a step in which p does not change adds exactly
0 (the per-cell difference of ``sources.py``). Hull foam, when asked, is put down under p(t_n+1)
each step. The per-cell work is the existing spread kernel; the host evaluates p once a step.
"""

import numpy as np

from ...core import WarpwaterError, check_finite, check_int, check_positive, check_range
from .sources import max_source_radius


class PathSource:
    """A volume source of ``volume`` [m^3] and Gaussian ``radius`` [m] at ``position_at(t)`` over a
    :class:`DynamicWaves` layer.

    Args:
        layer: the :class:`~warpwater.waves.dynamic.DynamicWaves` it disturbs.
        position_at: callable t [s] -> world (x, z) [m] (finite).
        volume: V [m^3], finite.
        radius: a [m] in (0, ``sources.max_source_radius(layer)``].
        ramp_steps: the volume grows linearly to V over this many steps (>= 1).
        hull_foam: foam rate [1/s] >= 0 put down under the source each step (``DynamicFoam.add``
            with amount min(1, dt hull_foam); the layer needs ``enable_foam``).
        name: what errors call it (e.g. the USD prim path).

    :meth:`move` (at the layer's state time, before ``layer.step(1)``) is one step's move;
    ``position`` is the last position put on the layer (None before the first move).
    """

    def __init__(self, layer, position_at, volume: float, radius: float, ramp_steps: int = 1,
                 hull_foam: float = 0.0, name: str = "path source"):
        if not callable(position_at):
            raise WarpwaterError(f"{name}: position_at must be a callable t -> (x, z), got {position_at!r}")
        self.position_at = position_at
        self._init_spread(layer, volume, radius, ramp_steps, hull_foam, name)
        self.position = None

    def _init_spread(self, layer, volume, radius, ramp_steps, hull_foam, name) -> None:
        """Check and keep what every moving spread has (shared with ``wake.MovingSource``)."""
        self.layer, self.name = layer, name
        self.volume = float(check_finite("volume", volume))
        self.radius = float(check_positive("radius", radius))
        hi = max_source_radius(layer)
        if self.radius > hi:
            raise WarpwaterError(f"{name}: radius must be in (0, {hi:.4g}] m on this layer's grid "
                                 f"(cell {layer.cell:.4g} m), got {self.radius:g}")
        self.ramp_steps = check_int("ramp_steps", ramp_steps, 1)
        self.hull_foam = float(check_range("hull_foam", hull_foam, 0.0))
        if self.hull_foam > 0.0 and layer.foam is None:
            raise WarpwaterError(f"{name}: hull_foam > 0 needs a layer with foam: call layer.enable_foam() first")
        self.steps = 0
        self._current = 0.0  # volume on the layer now

    def where(self, t: float) -> np.ndarray:
        """p(t) as a checked float64 (x, z)."""
        p = np.asarray(self.position_at(float(t)), dtype=np.float64).reshape(-1)
        if p.shape != (2,) or not np.all(np.isfinite(p)):
            raise WarpwaterError(f"{self.name}: its position at t = {t!r} s must be a finite (x, z), got {p!r}")
        return p

    def next_position(self) -> np.ndarray:
        """Where the next :meth:`move` puts the source: p(t_n + dt)."""
        return self.where(self.layer.state_time + self.layer.dt)

    def move(self) -> None:
        """Move the spread from its last position to :meth:`next_position` (ramped volume) at the
        state time t_n, and put down hull foam there; the layer is not stepped."""
        layer = self.layer
        new = self.next_position()
        vol = self.volume * min(1.0, (self.steps + 1) / self.ramp_steps)
        r = np.array([self.radius])
        if self._current == 0.0 or self.position is None:
            layer.move_volume_sources(new[None, :], np.array([vol]), r)
        else:
            layer.move_volume_sources(new[None, :], np.array([vol]), r, self.position[None, :],
                                      np.array([self._current]))
        self.position, self._current = new, vol
        if self.hull_foam > 0.0:
            layer.foam.add(new[0], new[1], self.radius, min(1.0, self.hull_foam * layer.dt))
        self.steps += 1

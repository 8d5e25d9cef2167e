"""PathSource (waves/dynamic/path_source.py): a volume source on a path of positions."""

import numpy as np
import pytest

from warpwater.core import WarpwaterError
from warpwater.waves.dynamic import DynamicWaves
from warpwater.waves.dynamic.path_source import PathSource
from warpwater.waves.dynamic.wake import MovingSource


def _layer(border=0.125):
    layer = DynamicWaves(size=32.0, resolution=64, dt=1 / 30, border=border)
    layer.enable_foam()
    layer.update(0.0)
    return layer


def test_straight_path_equals_moving_source_bit_for_bit():
    a, b = _layer(0.0), _layer(0.0)  # no absorbing band: the layer keeps the water added
    start, vel = np.array([-6.0, 1.0]), np.array([2.5, -0.5])
    ms = MovingSource(a, start, vel, volume=0.8, radius=1.1, ramp_steps=7, hull_foam=1.0)
    # p(t) = start + U t evaluated as MovingSource accumulates it: p_n+1 = p_n + U dt
    track = {0: start.copy()}

    def at(t):
        n = int(round(t / b.dt))
        while n not in track:
            k = max(track)
            track[k + 1] = track[k] + vel * b.dt
        return track[n]

    ps = PathSource(b, at, volume=0.8, radius=1.1, ramp_steps=7, hull_foam=1.0)
    for _ in range(40):
        ms.step()
        ps.move()
        b.step(1)
    ha, hb = a.state_numpy()[0], b.state_numpy()[0]
    assert np.array_equal(ha, hb)
    assert np.array_equal(a.foam.map.numpy(), b.foam.map.numpy())
    assert np.abs(hb).max() > 1e-3
    # the water added is V: float32 rounding of the spreads and of 40 FFT round trips of the field
    n = b.resolution
    assert abs(hb.sum() * b.cell**2 - 0.8) < 40 * n * n * 2**-24 * np.abs(hb).max() * b.cell**2


def test_still_path_adds_exactly_nothing_after_the_ramp():
    layer = _layer()
    ps = PathSource(layer, lambda t: (1.0, 2.0), volume=0.5, radius=1.0)
    ps.move()
    layer.step(1)
    h1 = layer.state_numpy()[0]
    layer2 = _layer()
    layer2.move_volume_sources(np.array([[1.0, 2.0]]), np.array([0.5]), np.array([1.0]))
    layer2.step(1)
    assert np.array_equal(h1, layer2.state_numpy()[0])
    for _ in range(5):
        ps.move()  # an unchanged source adds exactly 0
        layer.step(1)
        layer2.step(1)
    assert np.array_equal(layer.state_numpy()[0], layer2.state_numpy()[0])


@pytest.mark.parametrize("kw,msg", [
    (dict(volume=float("nan")), "volume must be finite"),
    (dict(radius=0.0), "radius must be > 0"),
    (dict(radius=100.0), r"radius must be in \(0, "),
    (dict(ramp_steps=0), "ramp_steps"),
    (dict(hull_foam=-1.0), "hull_foam"),
])
def test_bad_arguments_are_named(kw, msg):
    args = dict(volume=1.0, radius=1.0)
    args.update(kw)
    with pytest.raises(WarpwaterError, match=msg):
        PathSource(_layer(), lambda t: (0.0, 0.0), **args)


def test_a_non_finite_position_is_refused():
    layer = _layer()
    ps = PathSource(layer, lambda t: (np.nan, 0.0), volume=1.0, radius=1.0, name="boat")
    with pytest.raises(WarpwaterError, match="boat: its position at t = .* must be a finite"):
        ps.move()

"""Issue 17, point 4: Kelvin wake of a moving source; foam of the dynamic layer."""

import math

import numpy as np
import pytest
import warp as wp

from warpwater.core import WarpwaterError
from warpwater.waves.dynamic import DynamicWaves
from warpwater.waves.dynamic.wake import MovingSource, cusp_line_angle, kelvin_half_angle

G = 9.81
N = 256
FRONT = 0.3  # the source sits FRONT * L ahead of the grid centre (the grid follows it)


def wake_layer(lam_t: float, froude: float, steps: int = 550):
    """A 256 m, 256^2 deep-water layer following a source at U = sqrt(g lam_t / 2 pi), a = U^2 / (Fr^2 g)."""
    u = math.sqrt(G * lam_t / (2.0 * math.pi))
    a = u * u / (froude * froude * G)
    layer = DynamicWaves(size=float(N), resolution=N, dt=1.0 / u, device="cpu")  # the source moves 1 cell a step
    src = MovingSource(layer, (0.0, 0.0), (u, 0.0), 1.0, a, ramp_steps=100, follow=(-FRONT * N, 0.0))
    src.step(steps)
    return layer, src, u, a


@pytest.mark.parametrize("lam_t", [12.0, 20.0])
def test_kelvin_cusp_half_angle(lam_t):
    """Outermost cusp lines at asin(1/3) = 19.47 deg +- 1 deg at two speeds, source-size Froude number
    Fr_a = U / sqrt(g a) = 0.8 (classic regime; Rabaud-Moisy narrowing only above ~1)."""
    layer, src, u, a = wake_layer(lam_t, 0.8)
    dist = np.arange(80.0, (FRONT + 0.375) * N - 10.0, 2.0)  # behind the source, inside the absorbing band
    alpha, s, yl, yr = cusp_line_angle(layer, src.position, (1.0, 0.0), dist, smooth=lam_t / 2, through_source=False)
    print(f"U = {u:.3f} m/s, a = {a:.2f} m, Fr_a = {src.froude():.2f}, lambda_t = {lam_t} m: cusp half-angle "
          f"{alpha:.2f} deg (Kelvin {kelvin_half_angle():.2f}) from {len(s)} distances")
    assert len(s) > 20
    assert abs(alpha - kelvin_half_angle()) < 1.0


def test_moving_source_volume():
    """The source adds exactly its volume (after the ramp, moving it adds 0)."""
    layer = DynamicWaves(size=64.0, resolution=64, dt=0.1, border=0.0, device="cpu")
    src = MovingSource(layer, (-10.0, 0.0), (3.0, 1.0), 2.5, 2.0, ramp_steps=5)
    src.step(40)
    h, _ = layer.state_numpy()
    vol = h.sum() * layer.cell**2
    print(f"volume {vol:.6f} m^3 (source 2.5)")
    assert vol == pytest.approx(2.5, rel=1e-4)
    assert np.allclose(src.position, (-10.0 + 40 * 0.3, 4.0))


@pytest.mark.parametrize("kw", [dict(volume=float("nan")), dict(radius=-1.0), dict(velocity=(1.0, float("inf"))),
                                dict(ramp_steps=0), dict(radius=100.0)])
def test_moving_source_bad_input(kw):
    layer = DynamicWaves(size=64.0, resolution=64, device="cpu")
    args = dict(start=(0.0, 0.0), velocity=(1.0, 0.0), volume=1.0, radius=1.0)
    args.update(kw)
    with pytest.raises(WarpwaterError, match=list(kw)[0]):
        MovingSource(layer, **args)

"""Issue 17, point 4: Kelvin wake of a moving source; foam of the dynamic layer."""

import math

import numpy as np
import pytest
import warp as wp

from warpwater.core import WarpwaterError
from warpwater.waves import LayeredWaves, SineWaves
from warpwater.waves.dynamic import DynamicWaves
from warpwater.waves.dynamic.wake import MovingSource, cusp_line_angle, kelvin_half_angle, step_sources

G = 9.81
N = 256
FRONT = 0.3  # the source sits FRONT * L ahead of the grid centre (the grid follows it)


def wake_layer(lam_t: float, froude: float, size: float = 256.0, steps: int = 550):
    """A deep-water layer of side ``size`` on 256^2 samples following a source at U = sqrt(g lam_t / 2 pi)
    (transverse wavelength lam_t [m]) of radius a = U^2 / (Fr_a^2 g), moving one cell per step."""
    u = math.sqrt(G * lam_t / (2.0 * math.pi))
    a = u * u / (froude * froude * G)
    dx = size / N
    layer = DynamicWaves(size=size, resolution=N, dt=dx / u, device="cpu")
    src = MovingSource(layer, (0.0, 0.0), (u, 0.0), 1.0, a, ramp_steps=100, follow=(-FRONT * size, 0.0))
    src.step(steps)
    return layer, src, u, a


@pytest.mark.parametrize("lam_t,size", [(12.0, 256.0), (40.0, 512.0)])
def test_kelvin_cusp_half_angle(lam_t, size):
    """Outermost cusp lines at asin(1/3) = 19.47 deg +- 1 deg at two speeds (U = 4.33 and 7.90 m/s;
    12 and 20 cells per transverse wavelength), source-size Froude number Fr_a = U / sqrt(g a) = 0.8:
    the classic regime (at Fr_a <= 0.6 the cusp waves are too weak, docs/dynamic_waves.md). Both fits of
    ``cusp_line_angle``: the cusp lines' slope alone, and lines through the source."""
    layer, src, u, a = wake_layer(lam_t, 0.8, size)
    dx = layer.cell
    dist = np.arange(80.0, (FRONT + 0.375) * N - 10.0, 2.0) * dx  # behind the source, before the absorbing band
    slope, s, yl, yr = cusp_line_angle(layer, src.position, (1.0, 0.0), dist, smooth=lam_t / 2, through_source=False)
    apex, *_ = cusp_line_angle(layer, src.position, (1.0, 0.0), dist, smooth=lam_t / 2, through_source=True)
    print(f"U = {u:.3f} m/s, a = {a:.2f} m, Fr_a = {src.froude():.2f}, lambda_t = {lam_t} m, dx = {dx} m: cusp "
          f"half-angle {slope:.2f} deg (slope fit), {apex:.2f} deg (through the source); Kelvin "
          f"{kelvin_half_angle():.2f} deg; {len(s)} distances {s[0]:.0f}..{s[-1]:.0f} m")
    assert len(s) > 20
    assert abs(slope - kelvin_half_angle()) < 1.0
    assert abs(apex - kelvin_half_angle()) < 1.0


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


# ------------------------------------------------------------------------------------------------
# foam


def test_foam_decays_exactly_by_half_life(rng):
    """No injection (still water): each sample is multiplied by q = fl32(2^(-dt / T_half)) per step,
    bit for bit, and the total halves every T_half / dt steps."""
    layer = DynamicWaves(size=64.0, resolution=64, dt=0.05, device="cpu")
    foam = layer.enable_foam(threshold=0.2, gain=5.0, half_life=1.0)
    f0 = rng.random((64, 64)).astype(np.float32)
    foam.map.assign(wp.array(f0, dtype=float, device="cpu"))
    total0 = foam.total()
    ref = f0.copy()
    keep = np.float32(foam.keep)
    for half in range(1, 4):
        layer.step(20)  # T_half / dt
        for _ in range(20):
            ref = ref * keep
        total = foam.total()
        print(f"after {half} half-lives: total / total0 = {total / total0:.8f} (2^-{half} = {2.0**-half:.8f})")
        assert np.array_equal(foam.map.numpy(), ref)
        assert total / total0 == pytest.approx(2.0**-half, rel=2e-5)


def test_no_foam_on_still_water():
    layer = DynamicWaves(size=64.0, resolution=64, dt=0.05, device="cpu")
    foam = layer.enable_foam(threshold=0.0, gain=100.0, half_life=1.0)
    layer.step(100)
    layer.update(5.0)
    assert not foam.numpy().any()
    xz = np.stack(np.meshgrid(np.linspace(-40, 40, 17), np.linspace(-40, 40, 17)), -1).reshape(-1, 2)
    assert not layer.foam_at(xz).numpy().any()


def test_foam_behind_moving_source():
    """A source steep enough to break makes foam behind it (not ahead of it); the surface's foam
    output and foam_at read the same map."""
    from warpwater.surface.surface import WaterSurface

    layer = DynamicWaves(size=128.0, resolution=128, dt=0.2, device="cpu")
    foam = layer.enable_foam(threshold=0.05, gain=5.0, half_life=2.0)
    u, a = 5.0, 3.0
    src = MovingSource(layer, (-40.0, 0.0), (u, 0.0), 8.0, a, ramp_steps=10)
    src.step(60)
    f = foam.numpy()
    x, z = layer.grid_xz()
    xs = src.position[0]
    behind = f[x < xs - a].sum() * layer.cell**2
    ahead = f[x > xs + 3 * a].sum() * layer.cell**2
    print(f"source at x = {xs:.1f} m: foam behind {behind:.3f} m^2, ahead {ahead:.3g} m^2, max {f.max():.3f}")
    assert behind > 1.0 and ahead < 1e-3 * behind
    assert 0.0 <= f.min() and f.max() <= 1.0
    layer.update(layer.state_time)
    surface = WaterSurface(layer, size=(100.0, 100.0), resolution=(101, 101), device="cpu",
                           outputs=("points", "foam"))
    surface.update(layer.state_time)
    vf = surface.foam.numpy()
    rest = surface.points.numpy()  # flat rest grid: the layer only moves points vertically
    ref = layer.foam_at(rest[:, [0, 2]]).numpy()
    assert vf.max() > 0.05
    assert np.array_equal(vf, ref)
    # over a base sea without foam: the layered foam is the layer's, bit for bit
    layered = LayeredWaves([SineWaves.fbm(octaves=2, wavelength=15.0, amplitude=0.05, seed=3), layer])
    assert layered.has_foam
    surface = WaterSurface(layered, size=(100.0, 100.0), resolution=(101, 101), device="cpu", outputs=("points", "foam"))
    surface.update(layer.state_time)
    assert np.array_equal(surface.foam.numpy(), ref)


def test_foam_follows_recenter_and_reset():
    layer = DynamicWaves(size=64.0, resolution=64, dt=0.05, device="cpu")
    foam = layer.enable_foam()
    f0 = np.zeros((64, 64), np.float32)
    f0[30, 30] = 0.5
    foam.map.assign(wp.array(f0, dtype=float, device="cpu"))
    assert layer.foam_at([[-2.0, -2.0]]).numpy()[0] == pytest.approx(0.5)
    layer.recenter(3.0, -2.0)
    assert layer.foam_at([[-2.0, -2.0]]).numpy()[0] == pytest.approx(0.5)
    layer.reset()
    assert not foam.numpy().any()


@pytest.mark.parametrize("kw,name", [(dict(half_life=-1.0), "foam_half_life"), (dict(half_life=0.0), "foam_half_life"),
                                     (dict(threshold=float("nan")), "foam_threshold"), (dict(gain=0.0), "foam_gain"),
                                     (dict(gain=float("inf")), "foam_gain")])
def test_foam_bad_input(kw, name):
    layer = DynamicWaves(size=64.0, resolution=64, device="cpu")
    with pytest.raises(WarpwaterError, match=name):
        layer.enable_foam(**kw)
    assert not layer.has_foam


def test_hull_foam_trail():
    """hull_foam puts foam under the source each step; with a threshold no slope reaches, the trail
    is that foam alone, decayed by the half-life: older (further back) is thinner."""
    layer = DynamicWaves(size=128.0, resolution=128, dt=0.2, device="cpu")
    layer.enable_foam(threshold=10.0, gain=1.0, half_life=1.0)
    src = MovingSource(layer, (-40.0, 0.0), (5.0, 0.0), 1.0, 2.0, hull_foam=2.0)
    src.step(40)
    xs = src.position[0]
    f = layer.foam_at([[xs - 5.0, 0.0], [xs - 10.0, 0.0], [xs - 20.0, 0.0], [xs + 10.0, 0.0], [xs - 10.0, 20.0]]).numpy()
    print(f"hull foam at 5 / 10 / 20 m behind: {f[:3]}, ahead {f[3]:.3g}, aside {f[4]:.3g}")
    assert f[0] > f[1] > f[2] > 0.0
    # 5 m further back = 1 s older = one half-life
    assert f[2] / f[1] == pytest.approx(0.25, rel=0.05)
    assert f[3] < 1e-6 and f[4] < 1e-6
    bare = DynamicWaves(size=64.0, resolution=64, device="cpu")
    with pytest.raises(WarpwaterError, match="hull_foam"):
        MovingSource(bare, (0.0, 0.0), (1.0, 0.0), 1.0, 1.0, hull_foam=1.0)


def test_foam_deposit_areas_and_clamp(rng):
    """deposit puts down the foam areas A_i (grid sum of the normalised Gaussian: to 1e-4 at r = dx,
    + the 3 r cut-off's e^-9 = 1.2e-4; tolerance 5e-4), A_i = 0 adds exactly nothing, the sum is
    clamped at 1."""
    layer = DynamicWaves(size=64.0, resolution=64, dt=0.05, device="cpu")
    foam = layer.enable_foam()
    xz = rng.uniform(-20.0, 20.0, (50, 2)).astype(np.float32)
    area = rng.uniform(0.0, 0.05, 50).astype(np.float32)
    area[::5] = 0.0
    radius = rng.uniform(1.0, 3.0, 50).astype(np.float32)
    arrays = [wp.array(a, dtype=t, device="cpu") for a, t in ((xz, wp.vec2), (area, float), (radius, float))]
    foam.deposit(*arrays)
    total = foam.total()
    print(f"deposited {total:.6f} m^2 of {area.astype(np.float64).sum():.6f}, max f {foam.numpy().max():.3f}")
    assert foam.numpy().max() < 1.0 and total == pytest.approx(area.astype(np.float64).sum(), rel=5e-4)
    foam.map.zero_()
    foam.deposit(arrays[0], wp.zeros(50, dtype=float, device="cpu"), arrays[2])
    assert not foam.numpy().any()
    foam.deposit(arrays[0], wp.full(50, 1e3, dtype=float, device="cpu"), arrays[2])
    assert foam.numpy().max() == 1.0
    with pytest.raises(WarpwaterError, match="one entry per point"):
        foam.deposit(arrays[0], wp.zeros(3, dtype=float, device="cpu"), arrays[2])


def test_step_sources_and_advance_to():
    """Two sources moved together by step_sources equal the same moves done one by one; advance_to
    steps to layer.steps_at(t)."""
    def make():
        layer = DynamicWaves(size=64.0, resolution=64, dt=0.1, border=0.0, device="cpu")  # periodic: no water lost
        return layer, [MovingSource(layer, (-10.0, 5.0), (3.0, 0.0), 0.5, 1.5),
                       MovingSource(layer, (10.0, -5.0), (-2.0, 1.0), -0.3, 2.0)]
    a, sa = make()
    step_sources(a, sa, 10)
    b, sb = make()
    for _ in range(10):
        sb[0].move()
        sb[1].move()
        b.step(1)
    assert np.array_equal(a.state_numpy()[0], b.state_numpy()[0])
    assert a.state_numpy()[0].sum() * a.cell**2 == pytest.approx(0.2, rel=1e-4)
    c = DynamicWaves(size=64.0, resolution=64, dt=0.1, device="cpu")
    src = MovingSource(c, (0.0, 0.0), (1.0, 0.0), 0.5, 1.5)
    src.advance_to(2.05)
    assert c.steps == 20 == src.steps
    c.update(2.05)
    assert c.steps == 20


def test_wake_and_foam_agree_on_cpu_and_cuda():
    """The same moving source with hull foam, on a layer with foam and a following grid, on both
    devices: h and the foam map agree to float32 FFT rounding (the spectral step's round trip and the
    two devices' FFT orders: 1e-4 of each field's peak, as test_dynamic.test_cpu_and_cuda_agree), and
    the grids moved alike (recenter is whole cells: equal origins)."""
    if not wp.is_cuda_available():
        pytest.skip("needs a CUDA device")
    runs = []
    for device in ("cpu", "cuda:0"):
        layer = DynamicWaves(size=64.0, resolution=128, dt=0.1, device=device)
        layer.enable_foam(threshold=0.05, gain=5.0, half_life=1.0)
        src = MovingSource(layer, (0.0, 0.0), (2.5, 0.5), 0.5, 1.2, ramp_steps=10, follow=(-10.0, 0.0), hull_foam=0.5)
        src.step(60)
        h = layer.state_numpy()[0]
        runs.append((h, layer.foam.numpy(), np.array(layer.origin, float)))
    (h0, f0, o0), (h1, f1, o1) = runs
    np.testing.assert_array_equal(o0, o1)
    assert np.abs(f0).max() > 0.01 and np.abs(h0).max() > 0
    assert np.abs(h0 - h1).max() <= 1e-4 * np.abs(h0).max()
    assert np.abs(f0 - f1).max() <= 1e-4 * max(np.abs(f0).max(), 1e-6) + 1e-5

"""FoamField: MUSCL flux-form advection against a float64 numpy reference, motion on a current,
conservation, exact half-life decay, sources (crests, shores, deposits) and bad input."""

import numpy as np
import pytest
import warp as wp

from warpwater.core import WarpwaterError
from warpwater.foam import FoamField, FoamSettings
from warpwater.foam.field import CFL_CLAMPED, decay_factor
from warpwater.waves import FlatWater, GerstnerWaves, WaveSet

U32 = 2.0**-24


def gaussian_patch(field: FoamField, center, sigma: float) -> np.ndarray:
    c = field.cell_centers()
    d2 = ((c - np.asarray(center)) ** 2).sum(-1)
    return np.exp(-d2 / (2 * sigma**2))


def set_foam(field: FoamField, sea, wake=None):
    field.sea.assign(wp.array(np.asarray(sea, np.float32), dtype=float, device=field.device))
    if wake is not None:
        field.wake.assign(wp.array(np.asarray(wake, np.float32), dtype=float, device=field.device))


def centroid(field: FoamField, f: np.ndarray) -> np.ndarray:
    c = field.cell_centers()
    return (c * f[..., None]).sum((0, 1)) / f.sum()


# -- float64 reference of the scheme (module docstring of warpwater.foam.field) -----------------


def _van_leer(a, b):
    p = a * b
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(p > 0, 2 * p / np.where(p > 0, a + b, 1.0), 0.0)


def ref_sweep(f, vel, wet, axis, dt_dx):
    """One x (axis 0) or z (axis 1) sweep in float64; f (N, N), vel (N, N, 2), wet (N, N)."""
    f = np.moveaxis(f, axis, 0)
    u = np.moveaxis(vel[..., axis], axis, 0)
    w = np.moveaxis(wet, axis, 0)
    n = f.shape[0]
    fp = np.pad(f, ((2, 2), (0, 0)))  # fp[k + 2] = f[k], zero outside
    up = np.pad(u, ((1, 1), (0, 0)))
    wp_ = np.pad(w, ((1, 1), (0, 0)), constant_values=1.0)
    cnt = np.full((n + 1, 1), 2.0)
    cnt[0] = cnt[-1] = 1.0
    uf = (up[:-1] + up[1:]) / cnt  # face k between cells k-1 and k
    c = np.clip(uf * dt_dx, -1, 1)
    c = np.where((wp_[:-1] == 0) | (wp_[1:] == 0), 0.0, c)
    fm, f0, f1, f2 = fp[0:n + 1], fp[1:n + 2], fp[2:n + 3], fp[3:n + 4]
    pos = f0 + 0.5 * (1 - c) * _van_leer(f0 - fm, f1 - f0)
    neg = f1 - 0.5 * (1 + c) * _van_leer(f1 - f0, f2 - f1)
    flux = c * np.where(c >= 0, pos, neg)
    out = f - (flux[1:] - flux[:-1])
    return np.moveaxis(out, 0, axis)


def test_advection_matches_float64_reference(rng):
    n = 24
    field = FoamField(FoamSettings(size=n * 0.5, resolution=n, sea_half_life=2.0, wake_half_life=7.0))
    sea = rng.uniform(0, 1, (n, n)) * (rng.uniform(size=(n, n)) > 0.3)
    wake = rng.uniform(0, 2, (n, n))
    vel = rng.uniform(-2.0, 2.0, (n, n, 2))  # dt_dx = 0.8: some faces clamp at |c| = 1
    wet = (rng.uniform(size=(n, n)) > 0.1).astype(np.float64)
    set_foam(field, sea, wake)
    field.velocity.assign(wp.array(vel.astype(np.float32), dtype=wp.vec2))
    field.wet.assign(wp.array(wet.astype(np.float32), dtype=float))
    dt = 0.4
    ref_s, ref_w = sea.astype(np.float32).astype(np.float64), wake.astype(np.float32).astype(np.float64)
    v32 = vel.astype(np.float32).astype(np.float64)
    for step in range(4):
        field.advect(dt)
        axes = (0, 1) if step % 2 == 0 else (1, 0)
        for axis in axes:
            ref_s = ref_sweep(ref_s, v32, wet, axis, dt / field.cell)
            ref_w = ref_sweep(ref_w, v32, wet, axis, dt / field.cell)
        ref_s *= decay_factor(dt, 2.0)
        ref_w *= decay_factor(dt, 7.0)
    # float32 against float64: a few roundings of O(1) values per sweep and step, and the van Leer
    # ratio's sensitivity near a b = 0: 1e-5 absolute is ~100 u
    np.testing.assert_allclose(field.sea.numpy(), ref_s, atol=1e-5)
    np.testing.assert_allclose(field.wake.numpy(), ref_w, atol=2e-5)
    assert field.check_cfl() == CFL_CLAMPED


@pytest.mark.parametrize("through_model", [False, True])
def test_patch_moves_with_current_and_decays_by_half_life(device, through_model):
    u = (1.0, 0.5)
    half_life, dt, steps = 40.0, 0.5, 200  # c = (0.5, 0.25) cells per step: 100 and 50 cells in all
    s = FoamSettings(size=192.0, resolution=192, sea_half_life=half_life, current=(0.0, 0.0) if through_model else u,
                     wave_velocity=1.0, crest_rate=0.0, shore_rate=0.0)
    field = FoamField(s, device=device)
    start = np.array([-50.0, -25.0])
    f0 = gaussian_patch(field, start, 4.0)
    set_foam(field, f0)
    total0 = field.total()
    c0 = centroid(field, field.sea.numpy().astype(np.float64))
    model = FlatWater(current=u) if through_model else None
    for k in range(steps):
        field.step(dt, model, t=k * dt)
    f = field.sea.numpy().astype(np.float64)
    moved = centroid(field, f) - c0
    # the first moment of a conservative scheme on a uniform current moves exactly u dt per step (the
    # patch stays > 10 sigma from the edges): 1 cell per 100 travelled is the bound, float32
    # rounding of the moment is far below it
    travelled = np.linalg.norm(np.asarray(u)) * dt * steps / field.cell
    assert np.linalg.norm(moved - np.asarray(u) * dt * steps) / field.cell <= travelled / 100
    np.testing.assert_allclose(moved, np.asarray(u) * dt * steps, atol=0.05)
    # decay: total0 q^n; advection's rounding adds ~ u per cell per sweep (random signs): 200 steps
    # x 2 sweeps x 3 u relative at worst linear = 7e-5
    q = decay_factor(dt, half_life)
    assert field.total() == pytest.approx(total0 * q**steps, rel=7e-5)
    assert field.total() == pytest.approx(total0 * 2.0 ** (-steps * dt / half_life), rel=7e-5 + steps * U32)
    assert field.check_cfl() == 0


def test_still_foam_halves_every_half_life_exactly(device, rng):
    half_life, dt = 1.5, 1.0 / 60.0
    field = FoamField(FoamSettings(size=32.0, resolution=32, sea_half_life=half_life, wake_half_life=4 * half_life),
                      device=device)
    set_foam(field, rng.uniform(0, 1, (32, 32)), rng.uniform(0, 1, (32, 32)))
    sea0, wake0 = field.total("sea"), field.total("wake")
    steps = 90  # = one half-life of sea foam, a quarter of wake foam's
    for _ in range(steps):
        field.advect(dt)
    # each cell is multiplied by the float32 q once a step (rounding u/2), q itself is 2^(-dt/T) to u/2:
    # n u relative in all
    assert field.total("sea") / sea0 == pytest.approx(0.5, rel=steps * U32)
    assert field.total("wake") / wake0 == pytest.approx(0.5**0.25, rel=steps * U32)


def test_advection_conserves_over_1000_steps(device, rng):
    """Divergent, rotating velocity vanishing at the edges (no outflow), no decay (T = 1e12 s: q = 1
    in float32): only float32 rounding changes the total."""
    n = 64
    field = FoamField(FoamSettings(size=64.0, resolution=n, sea_half_life=1e12, wake_half_life=1e12), device=device)
    assert decay_factor(0.25, 1e12) == 1.0
    x = field.cell_centers() / 32.0  # in [-1, 1]
    window = np.cos(0.5 * np.pi * x[..., 0]) * np.cos(0.5 * np.pi * x[..., 1])
    a, b = rng.uniform(0.5, 1.5, 2)
    vel = np.stack([-a * x[..., 1] + 0.5 * b * x[..., 0], a * x[..., 0] + 0.3 * np.sin(3 * x[..., 1])], -1)
    vel *= (window**2)[..., None] * 3.0  # |c| <= 3 * 0.25 < 1
    vel[0], vel[-1], vel[:, 0], vel[:, -1] = 0.0, 0.0, 0.0, 0.0  # the grid's edge faces carry nothing
    field.velocity.assign(wp.array(vel.astype(np.float32), dtype=wp.vec2, device=device))
    set_foam(field, rng.uniform(0, 1, (n, n)) * window)
    total0 = field.total()
    for _ in range(1000):
        field.advect(0.25)
    # rounding: 2 sweeps x 1000 steps x a few u of the total, random signs; 1e-3 is the bound
    assert abs(field.total() / total0 - 1) < 1e-3
    assert field.check_cfl() == 0


def test_deposit_adds_exact_area(device, rng):
    field = FoamField(FoamSettings(size=20.0, resolution=40), device=device)
    pts = rng.uniform(-8, 8, (50, 2))
    areas = rng.uniform(0, 0.3, 50)
    field.add(pts, areas, target="wake")
    # bilinear weights sum to 1 (float32 weights and atomic adds: ~50 u relative)
    assert field.total("wake") == pytest.approx(areas.sum(), rel=1e-5)
    assert field.total("sea") == 0.0
    field.add([[1e3, 0.0]], [1.0])  # outside the grid: nothing
    assert field.total("sea") == 0.0


def test_sample_and_recenter(device):
    field = FoamField(FoamSettings(size=10.0, resolution=10), device=device)
    f = np.zeros((10, 10))
    f[3, 4] = 0.6
    set_foam(field, f, f)
    centre = field.cell_centers()[3, 4]
    got = field.sample([centre, centre + [0.5, 0.0], [100.0, 0.0]]).numpy()
    np.testing.assert_allclose(got, [1.0, 0.6, 0.0], atol=1e-6)  # min(1, 0.6 + 0.6); half a cell: half of 1.2
    field.recenter((2.0, -1.0))
    np.testing.assert_allclose(field.sample([centre]).numpy(), [1.0], atol=1e-6)  # same world place
    assert field.sea.numpy()[1, 5] == pytest.approx(0.6)


def test_crest_and_shore_sources(device):
    """Breaking crests (J < J_0) make sea foam on deep water; a sloping beach makes shore foam where
    2|eta| / d > gamma and none on the dry cells."""
    waves = GerstnerWaves(WaveSet(wavelength=[20.0], amplitude=[0.5], direction=[0.0], steepness=[5.7]))  # Q k A = 0.9
    n = 64
    s = FoamSettings(size=64.0, resolution=n, crest_threshold=0.5, crest_rate=1.0, shore_rate=1.0)
    field = FoamField(s, device=device)
    field.step(0.1, waves, t=0.3)
    j = waves.evaluate(field.cell_centers().reshape(-1, 2), t=0.3).jacobian.numpy().reshape(n, n)
    expect = 0.1 * np.maximum(0.5 - j, 0.0)  # before advection (no current, no wave velocity: none)
    np.testing.assert_allclose(field.sea.numpy(), expect * decay_factor(0.1, s.sea_half_life), atol=1e-6)
    assert expect.max() > 0.01

    beach = FoamField(dataclasses_replace(s, crest_rate=0.0), device=device)
    x = beach.cell_centers()[..., 0]
    bed = -0.05 * (20.0 - x)  # shore line at x = 20 m, dry beyond
    beach.set_bed(bed)
    beach.step(0.1, waves, t=0.3)
    got = beach.sea.numpy()
    eta = waves.evaluate(beach.cell_centers().reshape(-1, 2), t=0.3).displacement.numpy()[:, 1].reshape(n, n)
    d = -bed
    with np.errstate(divide="ignore"):
        ref = np.where(d > 0, 0.1 * np.maximum(2 * np.abs(eta) / np.where(d > 0, d, 1) - 0.78, 0.0), 0.0)
    np.testing.assert_allclose(got, ref * decay_factor(0.1, s.sea_half_life), rtol=1e-4, atol=1e-6)
    assert got[x > 20.0].max() == 0.0 and got[(x > 10) & (x < 20)].max() > 0
    assert got[x < -10].max() == 0.0  # deep water: no depth-limited breaking


def dataclasses_replace(s, **kw):
    import dataclasses

    return dataclasses.replace(s, **kw)


@pytest.mark.parametrize("kwargs, name", [
    (dict(sea_half_life=-1.0), "foam sea_half_life"),
    (dict(wake_half_life=0.0), "foam wake_half_life"),
    (dict(crest_rate=-2.0), "foam crest_rate"),
    (dict(shore_rate=float("nan")), "foam shore_rate"),
    (dict(current=(float("nan"), 0.0)), "foam current"),
    (dict(resolution=2), "foam resolution"),
    (dict(size=-3.0), "foam size"),
    (dict(wave_velocity=2.0), "foam wave_velocity"),
])
def test_bad_settings(kwargs, name):
    with pytest.raises(WarpwaterError, match=name):
        FoamSettings(**kwargs)


def test_nan_velocity_is_an_error():
    field = FoamField(FoamSettings(size=8.0, resolution=8))
    vel = np.zeros((8, 8, 2), np.float32)
    vel[3, 3] = np.nan
    field.velocity.assign(wp.array(vel, dtype=wp.vec2))
    field.advect(0.1)
    with pytest.raises(WarpwaterError, match="foam velocity is NaN"):
        field.check_cfl()
    with pytest.raises(WarpwaterError, match="foam dt"):
        field.step(-0.1)
    with pytest.raises(WarpwaterError, match="foam area"):
        field.add([[0.0, 0.0]], [-1.0])
    with pytest.raises(WarpwaterError, match="foam bed"):
        field.set_bed(np.zeros((3, 3)))


def test_slope_source_from_a_dynamic_layer(device):
    """inject_slope adds dt G max(0, |grad h| - s_0) of the layer's sampled slope to the wake class."""
    from warpwater.waves.dynamic import DynamicWaves

    layer = DynamicWaves(size=32.0, resolution=64, depth=3.0, dt=1 / 60, device=device)
    layer.add_impulse(0.0, 0.0, 1.5, 0.4)
    layer.step(10)
    layer.update(layer.state_time)
    field = FoamField(FoamSettings(size=32.0, resolution=32), device=device)
    field.inject_slope(layer, layer.state_time, 0.1, threshold=0.05, gain=2.0)
    ev = layer.evaluate(field.cell_centers().reshape(-1, 2), t=layer.state_time, device=device)
    n = ev.normal.numpy().astype(np.float64)  # N ~ (-h_x, 1, -h_z) / |.|: |grad h| = |N_xz| / N_y
    slope = np.hypot(n[:, 0], n[:, 2]) / n[:, 1]
    ref = (0.1 * 2.0 * np.maximum(slope - 0.05, 0)).reshape(32, 32)
    assert ref.max() > 0.01
    # the normal's float32 rounding (~1e-7 relative) carried through the division: 1e-5 absolute
    np.testing.assert_allclose(field.wake.numpy(), ref, atol=1e-5)
    assert field.total("sea") == 0.0


def test_foam_rides_a_rivers_flow_map():
    """On the flow model (usd_assets/river_rocks.usda) with wave_velocity = 1, a foam patch upstream
    moves with the river's flow map: after 1 s its centroid has moved by the mean flow velocity over
    the patch (the flow varies across the patch and along the 1.4 m path: 10 % of the distance;
    measured 0.6 %)."""
    import os

    import warpwater as ww

    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    model = ww.load_scene(os.path.join(root, "usd_assets", "river_rocks.usda")).water[0].model
    field = FoamField(FoamSettings(size=24.0, resolution=96, wave_velocity=1.0, sea_half_life=1e12,
                                   crest_rate=0.0, shore_rate=0.0), center=(-20.0, -2.0))
    start = (-24.0, -2.5)
    set_foam(field, gaussian_patch(field, start, 0.75))
    c0 = centroid(field, field.sea.numpy().astype(np.float64))
    f0 = field.sea.numpy().astype(np.float64)
    field.step(1 / 60, model, t=0.0)  # the velocity field on the cells
    vel = field.velocity.numpy().astype(np.float64)
    v_mean = (vel * f0[..., None]).sum((0, 1)) / f0.sum()
    for k in range(1, 60):
        field.step(1 / 60, model, t=k / 60)
    moved = centroid(field, field.sea.numpy().astype(np.float64)) - c0
    assert np.linalg.norm(v_mean) > 0.5  # a real current there
    assert np.linalg.norm(moved - v_mean * 1.0) < 0.1 * np.linalg.norm(v_mean)

"""SprayParticles: the closed-form drag trajectory against float64 analytic values, re-entry (none
below the surface, foam fed), the budget ring, determinism per seed (CPU == CUDA) and bad input."""

import numpy as np
import pytest
import warp as wp

from warpwater.core import GRAVITY, WarpwaterError
from warpwater.foam import FoamField, FoamSettings, SprayParticles, SpraySettings
from warpwater.waves import FlatWater, GerstnerWaves, WaveSet


def analytic(x0, v0, wind, k, t):
    """x(t) of dv/dt = g - k (v - w) in float64 (k > 0), and the drag-free parabola for k = 0."""
    g = np.array([0.0, -GRAVITY, 0.0])
    x0, v0, wind = (np.asarray(a, np.float64) for a in (x0, v0, wind))
    if k == 0:
        return x0 + v0 * t + 0.5 * g * t**2
    vinf = wind + g / k
    return x0 + vinf * t + (v0 - vinf) * (1 - np.exp(-k * t)) / k


def breaking_sea():
    return GerstnerWaves(WaveSet(wavelength=[12.0, 7.0], amplitude=[0.5, 0.25], direction=[0.0, 40.0],
                                 steepness=[2.0, 2.0]))


@pytest.mark.parametrize("k", [0.0, 1e-4, 0.03, 0.8, 6.0])
def test_trajectory_matches_analytic_drag(device, rng, k):
    s = SpraySettings(budget=8, rate=0.0, drag=k, wind=tuple(rng.uniform(-5, 5, 3)), jet=0.0, lifetime=100.0)
    spray = SprayParticles(s, device=device)
    x0 = rng.uniform(-2, 2, (3, 3)) + [0.0, 50.0, 0.0]
    v0 = rng.uniform(-6, 6, (3, 3))
    x0, v0 = x0.astype(np.float32).astype(np.float64), v0.astype(np.float32).astype(np.float64)
    spray.emit(x0, v0)
    water = FlatWater(level=-1000.0)
    dt = 1.0 / 60.0
    worst = 0.0
    for n in range(1, 121):  # 2 s
        spray.step(dt, water, t=n * dt)
        got = spray.positions.numpy()[:3].astype(np.float64)
        ref = np.stack([analytic(x0[i], v0[i], s.wind, k, n * dt) for i in range(3)])
        worst = max(worst, np.abs(got - ref).max())
    # closed form in float64 from (x0, v0, age): only the final float32 rounding of |x| <= 80 m (5e-6 m)
    # and the age's float64 rounding remain; the bound is 1e-4 m
    assert worst < 1e-5
    assert spray.count() == 3


def test_no_particle_below_surface_and_reentry_feeds_foam(device):
    model = breaking_sea()
    foam = FoamField(FoamSettings(size=64.0, resolution=64, crest_rate=0.0, sea_half_life=1e12), device=device)
    s = SpraySettings(budget=20000, rate=40.0, threshold=0.6, jet=4.0, drag=0.5, emit_size=48.0, emit_resolution=48,
                      foam_area=0.01, seed=3)
    spray = SprayParticles(s, foam=foam, device=device)
    dt = 1.0 / 30.0
    from warpwater.bodies.water_query import query_water
    for n in range(1, 46):
        t = n * dt
        spray.step(dt, model, t=t)
        alive = spray.alive.numpy().astype(bool)
        p = spray.positions.numpy()
        h = query_water(model, p[:, [0, 2]], t=t, device=device).height.numpy()
        assert np.all(p[alive, 1] >= h[alive] - 1e-4)  # emitted on the surface (+ radius), or flying above it
    assert spray.emitted > 100 and 0 < spray.count() <= s.budget
    removed = spray.emitted - spray.count()
    assert removed > 0
    # every removed particle re-entered (lifetime 8 s > 1.5 s) inside the foam grid: its area arrived
    assert foam.total() == pytest.approx(removed * s.foam_area, rel=1e-4)


def test_budget_ring_keeps_newest():
    s = SpraySettings(budget=5, rate=0.0, jet=0.0, lifetime=100.0)
    spray = SprayParticles(s)
    pts = np.zeros((7, 3)) + [0.0, 10.0, 0.0]
    spray.emit(pts, np.zeros((7, 3)))
    assert sorted(spray.snapshot()["ids"]) == [2, 3, 4, 5, 6]
    spray.emit(pts[:2], np.zeros((2, 3)))
    snap = spray.snapshot()
    assert sorted(snap["ids"]) == [4, 5, 6, 7, 8] and spray.emitted == 9
    assert np.all((snap["widths"] >= 0.02) & (snap["widths"] <= 0.08))


def run_crests(device, seed, steps=20):
    s = SpraySettings(budget=3000, rate=30.0, threshold=0.6, jet=4.0, emit_size=40.0, emit_resolution=40, seed=seed)
    spray = SprayParticles(s, device=device)
    model = breaking_sea()
    for n in range(1, steps + 1):
        spray.step(1.0 / 30.0, model, t=n / 30.0)
    return spray.snapshot(), spray.emitted


def test_same_seed_same_particles_cpu():
    a, na = run_crests("cpu", 11)
    b, nb = run_crests("cpu", 11)
    c, nc = run_crests("cpu", 12)
    assert na == nb and na > 200
    for key in a:
        np.testing.assert_array_equal(a[key], b[key])
    assert nc != na or not np.array_equal(a["ids"], c["ids"]) or not np.allclose(a["positions"], c["positions"])


def test_same_seed_same_particles_cpu_and_cuda():
    if not wp.is_cuda_available():
        pytest.skip("needs a CUDA device")
    a, na = run_crests("cpu", 5)
    b, nb = run_crests("cuda:0", 5)
    assert na == nb
    np.testing.assert_array_equal(a["ids"], b["ids"])
    # the same draws and slots; positions differ only by CUDA's fused multiply-adds (float32 rounding)
    np.testing.assert_allclose(a["positions"], b["positions"], atol=1e-4)
    np.testing.assert_allclose(a["widths"], b["widths"], atol=1e-6)


@pytest.mark.parametrize("kwargs, name", [
    (dict(budget=-5), "spray budget"),
    (dict(budget=0), "spray budget"),
    (dict(rate=-1.0), "spray rate"),
    (dict(drag=float("nan")), "spray drag"),
    (dict(jet=-2.0), "spray jet"),
    (dict(wind=(0.0, float("nan"), 0.0)), "spray wind"),
    (dict(radius_min=0.1, radius_max=0.05), "spray radius_max"),
    (dict(lifetime=0.0), "spray lifetime"),
    (dict(foam_area=-1.0), "spray foam_area"),
    (dict(seed=-1), "spray seed"),
])
def test_bad_settings(kwargs, name):
    with pytest.raises(WarpwaterError, match=name):
        SpraySettings(**kwargs)


def test_bad_emission():
    spray = SprayParticles(SpraySettings(budget=4))
    with pytest.raises(WarpwaterError, match="spray velocities"):
        spray.emit([[0.0, 1.0, 0.0]], [[np.nan, 0.0, 0.0]])
    with pytest.raises(WarpwaterError, match="spray velocities"):
        spray.emit([[0.0, 1.0, 0.0]], [[0.0, 0.0]])
    with pytest.raises(WarpwaterError, match="spray dt"):
        spray.step(-1.0)

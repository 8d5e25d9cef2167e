"""Sum of sines and Gerstner waves vs float64 numpy references (tests/reference/waves_ref.py).

Tolerances: Warp evaluates in float32. Phases reach |theta| ~ k |x| < 2 pi / L * 60 m, so rounding
of theta costs ~ |theta| * 6e-8 rad, and a height error ~ A * |theta| * 6e-8 < 1e-4 * sum(A) here.
Central differences (h = 1e-4 m in float64) are exact to ~ h^2 k^3 A << 1e-5; the float32 normal
itself carries ~1e-6, so normals, Jacobians and velocities are compared at 2e-4 (absolute).
"""

import numpy as np
import pytest

from warpwater.bench import reference as ref
from warpwater import WarpwaterError
from warpwater.waves import GerstnerWaves, LayeredWaves, SineWaves, WaveSet, fbm_waves

XZ_RANGE = 50.0


def random_waveset(rng, n, steepness_sum=None):
    lengths = rng.uniform(4.0, 40.0, n)
    amps = lengths * rng.uniform(0.002, 0.02, n)
    ws = WaveSet(wavelength=lengths, amplitude=amps, direction=rng.uniform(0, 360, n),
                 speed=rng.uniform(0.5, 8.0, n), phase=rng.uniform(0, 2 * np.pi, n))
    if steepness_sum is not None:
        share = rng.dirichlet(np.ones(n)) * steepness_sum
        ws.steepness = share / (ws.wavenumber * ws.amplitude)
    return ws


def points(rng, n=64):
    return rng.uniform(-XZ_RANGE, XZ_RANGE, (n, 2))


@pytest.mark.parametrize("sharpness,warp", [(0.0, 0.0), (2.0, 0.0), (0.0, 0.8), (1.5, 0.6)])
def test_sines_vs_reference(device, rng, sharpness, warp):
    ws = random_waveset(rng, 7)
    model = SineWaves(ws, sharpness=sharpness, warp=warp)
    xz, t = points(rng), rng.uniform(0, 30)
    out = model.evaluate(xz, t, device=device).numpy()

    h_ref = ref.sines_height(ws, xz, t, sharpness, warp)
    np.testing.assert_allclose(out["displacement"][:, 1], h_ref, atol=1e-4 * ws.amplitude.sum())
    assert np.all(out["displacement"][:, [0, 2]] == 0.0)

    def surface(p):
        return np.column_stack([p[:, 0], ref.sines_height(ws, p, t, sharpness, warp), p[:, 1]])

    tx, tz = ref.tangents_fd(surface, xz)
    np.testing.assert_allclose(out["normal"], ref.normals_from_tangents(tx, tz), atol=2e-4)
    np.testing.assert_allclose(out["jacobian"], 1.0, atol=1e-6)
    dt = 1e-4
    vel = (ref.sines_height(ws, xz, t + dt, sharpness, warp) - ref.sines_height(ws, xz, t - dt, sharpness, warp)) / (2 * dt)
    np.testing.assert_allclose(out["velocity"][:, 1], vel, atol=2e-4 * max(1.0, np.abs(vel).max()))


def test_exp_sine_derivative(device, rng):
    """One sharpened wave: dH/dx = A k D_x s cos(theta) exp(s (sin theta - 1)), in closed form.
    Tolerance per point: 1e-6 plus the float32 phase's error, a few roundings of its terms
    (4 eps (k (|x| + |z|) + omega t + phi)), times |d(dH/dx)/dtheta| <= A k s (s + 1) exp(s (sin
    theta - 1)); the terms reach ~90 rad here, so a steep point's normal may be off by ~1e-5 (4000
    seeds: at most 0.2 of this bound)."""
    s = rng.uniform(0.5, 4.0)
    ws = WaveSet(wavelength=[rng.uniform(5, 20)], amplitude=[0.5], direction=[rng.uniform(0, 360)], phase=[0.3])
    xz, t = points(rng, 32), rng.uniform(0, 10)
    out = SineWaves(ws, sharpness=s).evaluate(xz, t, device=device).numpy()
    k, d, om = ws.wavenumber[0], ws.direction[0], ws.angular_frequency[0]
    theta = k * (xz @ d) - om * t + 0.3
    dh = 0.5 * k * s * np.cos(theta) * np.exp(s * (np.sin(theta) - 1.0))
    n_ref = np.column_stack([-dh * d[0], np.ones_like(dh), -dh * d[1]])
    n_ref /= np.linalg.norm(n_ref, axis=1, keepdims=True)
    phase_err = 4 * np.finfo(np.float32).eps * (k * np.abs(xz).sum(axis=1) + om * t + 0.3)
    tol = 1e-6 + phase_err * 0.5 * k * s * (s + 1.0) * np.exp(s * (np.sin(theta) - 1.0))
    assert np.all(np.abs(out["normal"] - n_ref) <= tol[:, None])
    # mean level stays at 0: average over one period along D
    line = np.outer(np.linspace(0, ws.wavelength[0], 512, endpoint=False), d)
    mean = SineWaves(ws, sharpness=s).evaluate(line, 0.0, device=device).numpy()["displacement"][:, 1].mean()
    assert abs(mean) < 1e-5


def test_gerstner_vs_reference(device, rng):
    ws = random_waveset(rng, 6, steepness_sum=rng.uniform(0.3, 0.95))
    model = GerstnerWaves(ws)
    xz, t = points(rng), rng.uniform(0, 30)
    out = model.evaluate(xz, t, device=device).numpy()
    p_ref = ref.gerstner_points(ws, xz, t)
    rest = np.column_stack([xz[:, 0], np.zeros(len(xz)), xz[:, 1]])
    np.testing.assert_allclose(out["displacement"], p_ref - rest, atol=1e-4 * ws.amplitude.sum())

    tx, tz = ref.tangents_fd(lambda p: ref.gerstner_points(ws, p, t), xz)
    np.testing.assert_allclose(out["normal"], ref.normals_from_tangents(tx, tz), atol=2e-4)
    np.testing.assert_allclose(out["jacobian"], ref.jacobian_from_tangents(tx, tz), atol=2e-4)
    dt = 1e-4
    vel = (ref.gerstner_points(ws, xz, t + dt) - ref.gerstner_points(ws, xz, t - dt)) / (2 * dt)
    np.testing.assert_allclose(out["velocity"], vel, atol=2e-4 * max(1.0, np.abs(vel).max()))
    # the exact normal's y component is J / |N| > 0 below the fold bound
    assert np.all(out["jacobian"] >= 1.0 - model.steepness_sum - 1e-5)


def test_gerstner_gpugems_normal(device, rng):
    """GPU Gems' normal is exact for one wave and differs from the exact one at second order for several."""
    import warp as wp

    from warpwater.waves import gerstner_normal_gpugems
    from warpwater.waves.gerstner import GerstnerParams

    @wp.kernel
    def gpugems(p: GerstnerParams, xz: wp.array(dtype=wp.vec2), t: float, out: wp.array(dtype=wp.vec3)):
        i = wp.tid()
        out[i] = gerstner_normal_gpugems(p, xz[i], t)

    xz = points(rng, 32)
    for n, tol in ((1, 1e-5), (5, None)):
        model = GerstnerWaves(random_waveset(rng, n, steepness_sum=0.6))
        exact = model.evaluate(xz, 2.0, device=device).numpy()["normal"]
        out = wp.empty(len(xz), dtype=wp.vec3, device=device)
        wp.launch(gpugems, len(xz), inputs=[model.params(device), wp.array(xz, dtype=wp.vec2, device=device), 2.0, out],
                  device=device)
        diff = np.abs(out.numpy() - exact).max()
        if tol is not None:
            assert diff < tol
        else:
            assert 0.0 < diff < 0.6**2  # second-order in the steepness sum


def test_fold_detection(device, rng):
    ws = random_waveset(rng, 4, steepness_sum=1.0)
    model = GerstnerWaves(ws)  # exactly at the bound: accepted
    assert model.steepness_sum == pytest.approx(1.0, rel=1e-12)
    ws.steepness = ws.steepness * (1.0 + 1e-6)
    with pytest.raises(WarpwaterError, match="steepness"):
        GerstnerWaves(ws)
    ws.steepness = ws.steepness * 3.0
    clamped = GerstnerWaves(ws, on_fold="clamp")
    assert clamped.clamped and clamped.steepness_sum == pytest.approx(1.0, rel=1e-12)
    assert ws.steepness.sum() > 0 and GerstnerWaves.fold_measure(ws) > 1.0  # caller's set unchanged


def test_min_jacobian_single_wave(device, rng):
    """J = 1 - Q k A sin(theta) for one wave: the minimum over a grid through the crest is 1 - Q k A."""
    c = rng.uniform(0.2, 1.3)
    L = 8.0
    ws = WaveSet(wavelength=[L], amplitude=[0.4], direction=[0.0], phase=[0.0])
    ws.steepness = np.array([c / (2 * np.pi / L * 0.4)])
    model = GerstnerWaves(ws, on_fold="clamp")
    expected = 1.0 - min(c, 1.0)
    # grid spacing L/64 along x: theta hits pi/2 (the crest) at x = L/4
    jmin = model.min_jacobian(size=(4 * L, 2.0), resolution=(257, 3), center=(0.0, 0.0), device=device)
    assert jmin == pytest.approx(expected, abs=1e-5)
    folded = GerstnerWaves(WaveSet(wavelength=[L, 0.5 * L], amplitude=[0.4, 0.2], direction=[0.0, 0.0],
                                   steepness=[0.9 / (2 * np.pi / L * 0.4), 0.0]))
    assert folded.min_jacobian(size=(4 * L, 2.0), resolution=(257, 3), device=device) == pytest.approx(0.1, abs=1e-4)


def test_layered_is_sum(device, rng):
    g = GerstnerWaves(random_waveset(rng, 3, steepness_sum=0.5))
    s = SineWaves(fbm_waves(octaves=5, seed=int(rng.integers(1000))), sharpness=1.0, warp=0.3)
    xz, t = points(rng, 40), rng.uniform(0, 10)
    both = LayeredWaves([g, s]).evaluate(xz, t, device=device).numpy()
    a, b = g.evaluate(xz, t, device=device).numpy(), s.evaluate(xz, t, device=device).numpy()
    np.testing.assert_allclose(both["displacement"], a["displacement"] + b["displacement"], atol=1e-6)
    np.testing.assert_allclose(both["velocity"], a["velocity"] + b["velocity"], atol=1e-5)

    def surface(p):
        pts = ref.gerstner_points(g.waves, p, t)
        pts[:, 1] += ref.sines_height(s.waves, p, t, 1.0, 0.3)
        return pts

    tx, tz = ref.tangents_fd(surface, xz)
    np.testing.assert_allclose(both["normal"], ref.normals_from_tangents(tx, tz), atol=2e-4)


def test_attribute_round_trip(rng):
    g = GerstnerWaves(random_waveset(rng, 3, steepness_sum=0.5))
    s = SineWaves(random_waveset(rng, 4), sharpness=1.2, warp=0.1)
    model = LayeredWaves([g, s])
    again = LayeredWaves.from_attributes(model.to_attributes())
    xz = points(rng, 8)
    np.testing.assert_array_equal(again.evaluate(xz, 1.0).numpy()["displacement"], model.evaluate(xz, 1.0).numpy()["displacement"])
    with pytest.raises(WarpwaterError, match="unknown attributes"):
        SineWaves.from_attributes({**s.to_attributes(), "amplitdes": [1.0]})

"""Wave models at large t (Unix time, long runs): every model vs a float64 numpy reference.

Kernels compute in float32 and get the local time tau = t - t0 in [0, W) (W = TIME_WINDOW
= 8 s) with phases re-anchored at t0 in float64 (warpwater/waves/base.py). Tolerances come from
the stated bound on each wave's phase error (u = 2^-24):

    d_theta_i <= 2^-53 omega_i |t| + 4 u (k_i R + omega_i W + 2 pi),   R >= |D_i . q|,

carried to each output by its largest derivative with respect to theta (A f', A k f'',
A omega f'' for height, slope and dh/dt; with domain warping the error of q_i is propagated
wave by wave). Without the re-anchoring a float32 t = 1e9 s is spaced 64 s apart and the
errors are O(A), so each bound is also checked to be far below sum(A).
"""

import dataclasses
import math

import numpy as np
import pytest

from warpwater import WarpwaterError
from warpwater.bench import reference as ref
from warpwater.flow import FlowMap, FlowWater
from warpwater.flow import reference as flow_ref
from warpwater.waves import GerstnerWaves, LayeredWaves, SineWaves, WaveSet
from warpwater.waves.base import TIME_WINDOW, split_time

U = 2.0**-24
W = TIME_WINDOW
XZ_RANGE = 50.0
BOUNDARY = math.floor(1.0e9 / W) * W  # = 1e9 exactly (W a power of two), an anchor boundary
TIMES = [1.0e9, 1.0e6, BOUNDARY - 2.0**-12, BOUNDARY + 2.0**-12, -1.0e9 + 0.37, 1.7e9 + 0.123]


def f32(a):
    """Inputs as the kernels see them (float32), in float64 for the references."""
    return np.asarray(a, dtype=np.float32).astype(np.float64)


def random_waveset(rng, n, steepness_sum=None):
    lengths = rng.uniform(4.0, 40.0, n)
    ws = WaveSet(wavelength=lengths, amplitude=lengths * rng.uniform(0.002, 0.02, n),
                 direction=rng.uniform(0, 360, n), speed=rng.uniform(0.5, 8.0, n),
                 phase=rng.uniform(0, 2 * np.pi, n))
    if steepness_sum is not None:
        ws.steepness = rng.dirichlet(np.ones(n)) * steepness_sum / (ws.wavenumber * ws.amplitude)
    return ws


def phase_bound(ws, t, radius):
    """d_theta_i of the module docstring for |D_i . q| <= radius."""
    om = ws.angular_frequency
    return 2.0**-53 * om * abs(t) + 4 * U * (ws.wavenumber * radius + om * W + 2 * np.pi)


def shape_bounds(s):
    """max |f'|, |f''|, |f'''| of f_s (sin for s = 0, exp(s (sin - 1)) otherwise) over theta."""
    th = np.linspace(0, 2 * np.pi, 20001)
    sn, cs = np.sin(th), np.cos(th)
    if s == 0.0:
        return 1.0, 1.0, 1.0
    f = np.exp(s * (sn - 1))
    d1 = s * cs * f
    d2 = (s * s * cs * cs - s * sn) * f
    d3 = (s**3 * cs**3 - 3 * s * s * sn * cs - s * cs) * f
    return (1.01 * np.abs(d).max() for d in (d1, d2, d3))


def sines_bounds(ws, t, s, w):
    """(height, slope, dh/dt) error bounds of SineWaves(ws, s, w) at |x|, |z| <= XZ_RANGE."""
    c1, c2, _ = shape_bounds(s)
    a, k, om = ws.amplitude, ws.wavenumber, ws.angular_frequency
    radius = math.sqrt(2) * XZ_RANGE + abs(w) * np.sum(a * k * c1)  # the warp moves q by at most this
    dth = phase_bound(ws, t, radius)
    dq, eff = 0.0, np.empty(len(ws))
    for i in range(len(ws)):  # an error dq in q_i shifts theta_i by k_i dq and q_{i+1} by w A k f'' (...)
        eff[i] = dth[i] + k[i] * dq
        dq += abs(w) * a[i] * k[i] * c2 * eff[i]
    gain = np.prod(1 + abs(w) * a * k * k * c2) ** 2  # Lipschitz constant of the warp chain's Jacobians
    n = len(ws)
    height = np.sum(a * c1 * eff) + 2 * n * U * np.sum(a)
    slope = gain * (np.sum(a * k * c2 * eff) + 2 * n * U * np.sum(a * k * c1))
    rate = gain * (np.sum(a * om * c2 * eff) + 2 * n * U * np.sum(a * om * c1))
    return height, slope, rate


def anchored_set(ws, t):
    """The same waves with phase phi - omega t0 (float64, reduced mod 2 pi) for the local time t - t0:
    finite differences in time then need no large float64 t."""
    t0 = math.floor(t / W) * W
    return dataclasses.replace(ws, phase=np.mod(ws.phase - ws.angular_frequency * t0, 2 * np.pi)), t - t0


def points(rng, n=96):
    return f32(rng.uniform(-XZ_RANGE, XZ_RANGE, (n, 2)))


# --------------------------------------------------------------------------------------------


def test_split_time_is_exact(rng):
    for t in [*TIMES, 0.0, -0.0, 5.5, -W, W, 2.0**60 + 3.0, *rng.uniform(-1e10, 1e10, 20)]:
        t0, tau = split_time(t)
        assert 0.0 <= tau < W and t0 % W == 0.0 and t0 + tau == t
    assert split_time(BOUNDARY) == (BOUNDARY, 0.0)
    assert split_time(BOUNDARY - 2.0**-12) == (BOUNDARY - W, W - 2.0**-12)
    with pytest.raises(WarpwaterError, match="t must be a finite"):
        split_time(float("nan"))


@pytest.mark.parametrize("t", TIMES)
@pytest.mark.parametrize("sharpness,warp", [(0.0, 0.0), (2.0, 0.0), (0.0, 0.8), (1.5, 0.6)])
def test_sines_at_large_t(device, rng, sharpness, warp, t):
    ws = random_waveset(rng, 7)
    model = SineWaves(ws, sharpness=sharpness, warp=warp)
    xz = points(rng)
    out = model.evaluate(xz, t, device=device).numpy()
    tol_h, tol_slope, tol_rate = sines_bounds(ws, t, sharpness, warp)
    assert tol_h < 1e-3 * ws.amplitude.sum()  # meaningful: an unwrapped float32 t is off by O(A)

    np.testing.assert_allclose(out["displacement"][:, 1], ref.sines_height(ws, xz, t, sharpness, warp), rtol=0,
                               atol=tol_h)
    assert np.all(out["displacement"][:, [0, 2]] == 0.0)

    # differences need the float64 phase reduced first (omega t ~ 1e10 rad carries 2e-6 rad of rounding)
    wa, tau = anchored_set(ws, t)

    def surface(p):
        return np.column_stack([p[:, 0], ref.sines_height(wa, p, tau, sharpness, warp), p[:, 1]])

    tx, tz = ref.tangents_fd(surface, xz)  # float64, h = 1e-4 m: truncation ~1e-9 A k^3, negligible
    np.testing.assert_allclose(out["normal"], ref.normals_from_tangents(tx, tz), rtol=0, atol=tol_slope + 1e-6)
    dt = 1e-5  # truncation A omega^3 f''' dt^2 / 6 < 1e-8 here
    vel = (ref.sines_height(wa, xz, tau + dt, sharpness, warp) - ref.sines_height(wa, xz, tau - dt, sharpness, warp)) \
        / (2 * dt)
    np.testing.assert_allclose(out["velocity"][:, 1], vel, rtol=0, atol=tol_rate + 1e-6)


def gerstner_bounds(ws, t):
    a, k, om, q = ws.amplitude, ws.wavenumber, ws.angular_frequency, ws.steepness
    dth = phase_bound(ws, t, math.sqrt(2) * XZ_RANGE)
    n = len(ws)
    disp = np.sum(a * (1 + q) * dth) + 2 * n * U * np.sum(a * (1 + q))
    tangent = np.sum(a * k * (1 + q) * dth) + 2 * n * U * np.sum(a * k * (1 + q))
    rate = np.sum(a * om * (1 + q) * dth) + 2 * n * U * np.sum(a * om * (1 + q))
    return disp, tangent, rate


@pytest.mark.parametrize("t", TIMES)
def test_gerstner_at_large_t(device, rng, t):
    ws = random_waveset(rng, 6, steepness_sum=0.5)
    model = GerstnerWaves(ws)
    xz = points(rng)
    out = model.evaluate(xz, t, device=device).numpy()
    tol_d, tol_tan, tol_rate = gerstner_bounds(ws, t)
    assert tol_d < 1e-3 * ws.amplitude.sum()
    p = ref.gerstner_points(ws, xz, t)
    np.testing.assert_allclose(out["displacement"], p - np.column_stack([xz[:, 0], 0 * xz[:, 0], xz[:, 1]]),
                               rtol=0, atol=tol_d)
    wa, tau = anchored_set(ws, t)  # differences need the float64 phase reduced first
    tx, tz = ref.tangents_fd(lambda r: ref.gerstner_points(wa, r, tau), xz)
    # |d n| <= 2 |d tangent| / J_min, J >= 1 - sum Q k A = 0.5
    np.testing.assert_allclose(out["normal"], ref.normals_from_tangents(tx, tz), rtol=0, atol=4 * tol_tan + 1e-6)
    np.testing.assert_allclose(out["jacobian"], ref.jacobian_from_tangents(tx, tz), rtol=0, atol=3 * tol_tan + 1e-6)
    dt = 1e-5
    vel = (ref.gerstner_points(wa, xz, tau + dt) - ref.gerstner_points(wa, xz, tau - dt)) / (2 * dt)
    np.testing.assert_allclose(out["velocity"], vel, rtol=0, atol=tol_rate + 1e-6)


@pytest.mark.parametrize("t", [1.0e9, BOUNDARY - 2.0**-12, -3.3e7])
def test_layered_at_large_t_shares_one_anchor(device, rng, t):
    """Gerstner swell + sines detail; the sines layer was used alone at another time first (its own
    anchor elsewhere): the layered model must re-anchor every layer at t's anchor."""
    g_ws, s_ws = random_waveset(rng, 4, steepness_sum=0.4), random_waveset(rng, 5)
    swell, detail = GerstnerWaves(g_ws), SineWaves(s_ws)
    layered = LayeredWaves([swell, detail])
    xz = points(rng)
    layered.evaluate(xz, 3.0, device=device)
    detail.evaluate(xz, t + 1.0e5, device=device)  # a different anchor for one layer
    out = layered.evaluate(xz, t, device=device).numpy()
    want = ref.gerstner_points(g_ws, xz, t) - np.column_stack([xz[:, 0], 0 * xz[:, 0], xz[:, 1]])
    want[:, 1] += ref.sines_height(s_ws, xz, t)
    tol = gerstner_bounds(g_ws, t)[0] + sines_bounds(s_ws, t, 0.0, 0.0)[0]
    np.testing.assert_allclose(out["displacement"], want, rtol=0, atol=tol)
    assert swell.time_anchor == detail.time_anchor == split_time(t)[0]


@pytest.mark.parametrize("t", TIMES)
def test_flow_at_large_t(device, rng, t):
    """Flow-map advected detail: h depends on t through the cycle phase phi = frac(t / T) only.
    Its error d_phi <= 2^-53 |t| / T + 3 u (W / T + 2) cycles moves each layer's lookup by
    s |v| T d_phi and its weight by 2 d_phi, so |dh| <= A (4 + 2.41 k s |v| T) d_phi on top of the
    small-t float32 error 2e-5 A (tests/flow/test_advection.py)."""
    vals = rng.normal(0.0, 0.7, (int(rng.integers(4, 12)), int(rng.integers(4, 12)), 2))
    fm = FlowMap(vals, center=tuple(rng.uniform(-5, 5, 2)), size=tuple(rng.uniform(5, 20, 2)))
    cycle, strength = rng.uniform(0.3, 3.0), rng.uniform(0.2, 1.5)
    amp, wl = rng.uniform(0.01, 0.1), rng.uniform(0.5, 3.0)
    m = FlowWater(fm, cycle=cycle, strength=strength, detail_amplitude=amp, detail_wavelength=wl)
    xz = f32(np.array(fm.center) + rng.uniform(-0.5, 0.5, (400, 2)) * np.array(fm.size))
    h = m.evaluate(xz, t, device=device).displacement.numpy()[:, 1]
    want = flow_ref.advected_height(fm.values, fm.origin, fm.spacing, xz, t, cycle, strength, amp, 2 * np.pi / wl)
    d_phi = 2.0**-53 * abs(t) / cycle + 3 * U * (W / cycle + 2)
    k = 2 * np.pi / wl
    tol = 2e-5 * amp + amp * (4 + 2.41 * k * strength * np.abs(vals).max() * math.sqrt(2) * cycle) * d_phi
    assert tol < 1e-3 * amp
    np.testing.assert_allclose(h, want, rtol=0, atol=tol)
    # the grid kernel (advect_grid) takes the same periodic-equivalent time
    g = m.advect_grid(tuple(fm.origin), (0.37, 0.29), (7, 9), t, device=device).numpy()[:, 0]
    gz, gx = np.mgrid[0:7, 0:9]
    gxz = np.column_stack([fm.origin[0] + 0.37 * gx.ravel(), fm.origin[1] + 0.29 * gz.ravel()])
    want = flow_ref.advected_height(fm.values, fm.origin, fm.spacing, f32(gxz), t, cycle, strength, amp, k)
    np.testing.assert_allclose(g, want, rtol=0, atol=tol + 2e-6 * amp)


def test_continuous_across_an_anchor_boundary(device, rng):
    """Just before and after an anchor boundary the surface moves by |dh/dt| 2 eps only."""
    ws = random_waveset(rng, 6)
    model = SineWaves(ws, sharpness=1.0)
    xz = points(rng)
    eps = 2.0**-16
    a = model.evaluate(xz, BOUNDARY - eps, device=device).numpy()
    b = model.evaluate(xz, BOUNDARY + eps, device=device).numpy()
    rate = np.abs(a["velocity"][:, 1]).max()
    tol = 2 * sines_bounds(ws, BOUNDARY, 1.0, 0.0)[0] + 2 * eps * rate * 1.01
    np.testing.assert_allclose(a["displacement"], b["displacement"], rtol=0, atol=tol)


# --------------------------------------------------------------------------------------------
# consumers at large t: the same result as at the periodic-equivalent small time


def periodic_waves(rng, n=5, period=16.0):
    """Waves with omega_i = 2 pi m_i / P: the field has period P = 16 s, and 1e9 s is a multiple of it."""
    lengths = rng.uniform(3.0, 30.0, n)
    omega = 2 * np.pi * rng.integers(1, 30, n) / period
    return WaveSet(wavelength=lengths, amplitude=lengths * rng.uniform(0.003, 0.015, n),
                   direction=rng.uniform(0, 360, n), speed=omega * lengths / (2 * np.pi),
                   phase=rng.uniform(0, 2 * np.pi, n))


def test_surface_update_at_large_t_equals_small_t(device, rng):
    from warpwater.surface import WaterSurface

    ws = periodic_waves(rng)
    model = SineWaves(ws, sharpness=0.5)
    surf = WaterSurface(model, size=(60.0, 40.0), resolution=(33, 25), device=device)
    tau = float(rng.uniform(0, 16))
    big = surf.update(1.0e9 + tau)
    p_big, n_big, v_big = (a.numpy().copy() for a in (big.points, big.normals, big.velocities))
    small = surf.update((1.0e9 + tau) - 1.0e9)  # the same time modulo P, exactly
    # only the host's float64 rounding of omega t0 (<= 2^-53 omega 1e9 < 2e-6 rad) and float32
    # rounding of the anchored phase (2^-24 pi) differ: |dh| <= sum(A f') 2.5e-6
    c1, c2, _ = shape_bounds(0.5)
    dth = 2.0**-53 * ws.angular_frequency.max() * 1e9 + 2 * U * np.pi + 8 * U * W * ws.angular_frequency.max()
    np.testing.assert_allclose(p_big, small.points.numpy(), rtol=0, atol=np.sum(ws.amplitude) * c1 * dth + 1e-6)
    np.testing.assert_allclose(n_big, small.normals.numpy(), rtol=0,
                               atol=np.sum(ws.amplitude * ws.wavenumber) * c2 * dth + 1e-6)
    np.testing.assert_allclose(v_big, small.velocities.numpy(), rtol=0,
                               atol=np.sum(ws.amplitude * ws.angular_frequency) * c2 * dth + 1e-6)
    assert np.ptp(p_big[:, 1]) > 0.1 * np.sum(ws.amplitude)  # the waves are there (not frozen or flat)


def test_bodies_step_at_large_t_equals_small_t(device, rng):
    from warpwater.bodies import BodyBuilder, BodySolver

    ws = periodic_waves(rng, 4)
    ws.steepness = np.full(4, 0.3 / np.sum(ws.wavenumber * ws.amplitude))
    water = GerstnerWaves(ws)

    def run(t_start):
        b = BodyBuilder()
        b.add_box((0.4, 0.3, 0.5), density=500.0, position=(1.0, 0.0, -2.0))
        b.add_sphere(0.35, density=300.0, position=(-3.0, 0.1, 1.5))
        model = b.finalize(device)
        s0, s1 = model.state(), model.state()
        solver = BodySolver()
        dt = 1.0 / 60.0
        for k in range(30):
            solver.step(model, water, s0, s1, dt, t_start + k * dt)
            s0, s1 = s1, s0
        return s0.body_q.numpy(), s0.body_qd.numpy()

    tau = float(rng.uniform(0, 16))
    q_small, qd_small = run(tau)
    q_big, qd_big = run(1.0e9 + tau)
    # step times 1e9 + tau + k dt carry float64 rounding (<= 1.2e-7 s) and phases ~2e-6 rad: the water
    # forces differ by ~1e-6 relative, so 30 steps of 1/60 s move the bodies by far less than 1e-5 m
    np.testing.assert_allclose(q_big, q_small, rtol=0, atol=1e-5)
    np.testing.assert_allclose(qd_big, qd_small, rtol=0, atol=1e-4)
    assert np.abs(qd_small).max() > 0.05  # the waves do move the bodies


# --------------------------------------------------------------------------------------------


def test_layers_that_are_not_wave_models_are_clear_errors():
    model = SineWaves.fbm(octaves=2)
    with pytest.raises(WarpwaterError, match=r"layers\[1\] must be a WaveModel .*got str 'x'"):
        LayeredWaves([model, "x"])
    with pytest.raises(WarpwaterError, match=r"layers\[0\] must be a WaveModel other than LayeredWaves"):
        LayeredWaves([LayeredWaves([model])])
    with pytest.raises(WarpwaterError, match=r"layers must be a list of wave models, got SineWaves"):
        LayeredWaves(model)
    with pytest.raises(WarpwaterError, match=r"layers\[0\] must be a WaveModel .*SineWaves.*got int"):
        LayeredWaves([3])


def test_reanchor_rewrites_device_arrays_in_place(device, rng, monkeypatch):
    """Cached params structs (and anything holding their arrays) stay valid: the anchor moves the
    phases inside the same device arrays; during a CUDA graph capture a move is refused."""
    import warpwater.waves.base as base

    ws = random_waveset(rng, 5)
    model = SineWaves(ws)
    p = model.params(device)
    ptr = p.waves.ptr
    t = float(rng.uniform(1e8, 1e9))
    model.evaluate(points(rng, 4), t, device=device)
    t0 = split_time(t)[0]
    assert model.params(device) is p and p.waves.ptr == ptr and model.time_anchor == t0
    want = np.mod(ws.phase - ws.angular_frequency * t0 + np.pi, 2 * np.pi) - np.pi
    np.testing.assert_allclose(p.waves.numpy()["phase"], want, rtol=0, atol=2.0**-53 * 25 * t + 4e-7)
    flow = FlowWater(FlowMap.uniform((0.5, 0.0)), cycle=float(rng.uniform(0.5, 3.0)))
    fp = flow.params(device)
    fptr = fp.time_shift.ptr
    flow.evaluate(points(rng, 4), t, device=device)
    assert flow.params(device) is fp and fp.time_shift.ptr == fptr
    np.testing.assert_allclose(fp.time_shift.numpy()[0], math.fmod(t0, flow.cycle), rtol=1e-6)

    class Capturing:
        is_capturing = True

    monkeypatch.setattr(base.wp, "get_device", lambda key=None: Capturing())
    with pytest.raises(WarpwaterError, match="during a CUDA graph capture"):
        model.set_time_anchor(t0 + W)
    model.set_time_anchor(t0)  # no move: nothing to upload, no error


def test_render_and_demo_ripples_at_large_t(rng):
    """The renderer's per-pixel wave normals get the model's local time, and the demo ripples
    (y = sum a sin(k . x - sqrt(g |k|) t + phi), their own kernel) match float64 at t = 1e9 s."""
    from warpwater.render.demo import RippleWater
    from warpwater.render.scene_data import RenderScene

    ripples = tuple((float(rng.uniform(0.01, 0.05)), float(rng.uniform(0.5, 3.0)), float(rng.uniform(0, 6.28)),
                     float(rng.uniform(0, 6.28))) for _ in range(3))
    water = RippleWater((10.0, 10.0), (24, 24), ripples=ripples, device="cpu")
    t = 1.0e9 + float(rng.uniform(0, 100))
    water.update(t)
    rest = f32(water.rest.numpy())
    y = np.zeros(len(rest))
    for a, wl, ang, ph in ripples:
        k = 2 * np.pi / wl
        y += a * np.sin(k * (math.cos(ang) * rest[:, 0] + math.sin(ang) * rest[:, 2]) - math.sqrt(9.81 * k) * t + ph)
    # phase bound of the module docstring with k < 12.6, |x| + |z| <= 10 m, omega < 11.2 rad/s
    dth = 2.0**-53 * 11.2 * t + 4 * U * (12.6 * 10 + 11.2 * W + 2 * np.pi) + 1e-6  # + float32 omega: 7 u omega W
    np.testing.assert_allclose(water.mesh.points.numpy()[:, 1], y, rtol=0, atol=sum(r[0] for r in ripples) * dth)

    model = SineWaves(periodic_waves(rng, 3))
    rw = RippleWater((10.0, 10.0), (8, 8), wave_model=model, device="cpu")
    rw.update(t)
    _, args, _ = RenderScene(water=rw.body).wave_args("cpu")
    t0, tau = split_time(t)
    assert args.t == pytest.approx(tau, abs=1e-5) and model.time_anchor == t0


def test_queries_at_large_t_equal_small_t(device, rng):
    """query_water (bodies, scene placement) and min_jacobian at 1e9 + tau equal the same at tau
    for a field of period 16 s: phases differ by ~2e-6 rad (host rounding of omega t0), so
    heights by sum(A (1 + Q)) 2.5e-6 and the Jacobian by sum(Q k A) 2.5e-6, plus float32 rounding."""
    from warpwater.bodies.water_query import query_water

    ws = periodic_waves(rng, 4)
    ws.steepness = np.full(4, 0.6 / np.sum(ws.wavenumber * ws.amplitude))
    model = GerstnerWaves(ws)
    tau = float(rng.uniform(0, 16))
    xz = points(rng, 64)
    big = query_water(model, xz, 1.0e9 + tau, device=device).height.numpy()
    small = query_water(model, xz, (1.0e9 + tau) - 1.0e9, device=device).height.numpy()
    np.testing.assert_allclose(big, small, rtol=0, atol=np.sum(ws.amplitude * (1 + ws.steepness)) * 2.5e-6 + 1e-6)
    j_big = model.min_jacobian((40.0, 40.0), (65, 65), t=1.0e9 + tau, device=device)
    j_small = model.min_jacobian((40.0, 40.0), (65, 65), t=(1.0e9 + tau) - 1.0e9, device=device)
    assert j_big == pytest.approx(j_small, abs=0.6 * 2.5e-6 + 1e-6) and j_small < 0.95

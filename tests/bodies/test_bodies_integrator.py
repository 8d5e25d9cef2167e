"""BodySolver.step: semi-implicit Euler against closed forms, settling, long runs, bad input.

Closed forms: free fall under semi-implicit Euler is exact in discrete form,
y_N = y_0 - g h^2 N (N + 1) / 2 after N substeps of h; a floating box of density rho_b and
height 2 hy has draft T = (rho_b / rho) 2 hy and, without drag, heaves with period
2 pi sqrt(m / (rho g A)) (wall-sided: the buoyancy spring rho g A is exactly linear, and the
model has no added mass). Semi-implicit Euler shifts that frequency by (w h)^2 / 24 (< 2e-5 here).
"""

import numpy as np
import pytest

from warpwater import WarpwaterError
from warpwater.bodies import BodyBuilder, BodySolver
from warpwater.waves import GerstnerWaves, WaveSet
from warpwater.waves.flat import FlatWater

RHO, G = 1000.0, 9.81


def run(solver, model, water, state, dt, steps, t0=0.0, record=None):
    s0, s1 = state, model.state()
    out = []
    for k in range(steps):
        solver.step(model, water, s0, s1, dt, t0 + k * dt)
        s0, s1 = s1, s0
        if record is not None:
            out.append(record(s0))
    return s0, out


def test_free_fall_is_exact_semi_implicit_euler(device, rng):
    substeps, dt, n = int(rng.integers(1, 4)), rng.uniform(0.005, 0.02), 60
    y0 = rng.uniform(5.0, 10.0)
    b = BodyBuilder()
    b.add_box((0.2, 0.2, 0.2), density=500.0, position=(0.0, y0, 0.0))
    model = b.finalize(device)
    solver = BodySolver(substeps=substeps)
    state, _ = run(solver, model, FlatWater(level=-100.0), model.state(), dt, n)
    h, steps = dt / substeps, n * substeps
    # float32 positions: ~ steps * eps32 * |y| of round-off, absolute (the end height can be near 0)
    np.testing.assert_allclose(state.body_q.numpy()[0, 1], y0 - G * h * h * steps * (steps + 1) / 2, rtol=1e-5,
                               atol=2e-5 * y0)
    np.testing.assert_allclose(state.body_qd.numpy()[0, 1], -G * h * steps, rtol=1e-5)
    np.testing.assert_allclose(state.body_f.numpy(), 0.0)  # dry: no water wrench


def test_torque_free_rotation(device, rng):
    """In air, angular momentum L = R I R^T omega is conserved (gyroscopic term on): explicit
    Euler drifts by O(h) per unit time, < 0.5% over 1 s at h = 1e-3 s (measured ~1e-3 %)."""
    he = rng.uniform(0.1, 0.6, 3)
    omega0 = rng.uniform(-3, 3, 3)
    b = BodyBuilder()
    b.add_box(he, density=800.0, position=(0, 50, 0), angular_velocity=omega0, angular_drag=0.0)
    model = b.finalize(device)

    def momentum(s):
        x, y, z, w = s.body_q.numpy()[0, 3:]
        rot = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
        return rot @ model.body_inertia.numpy()[0] @ rot.T @ s.body_qd.numpy()[0, 3:]

    l0 = momentum(model.state())
    state, _ = run(BodySolver(), model, FlatWater(level=-100.0), model.state(), 1e-3, 1000)
    drift = np.linalg.norm(momentum(state) - l0) / np.linalg.norm(l0)
    print(f"angular momentum drift {drift:.2e}")
    assert drift < 5e-3
    np.testing.assert_allclose(np.linalg.norm(state.body_q.numpy()[0, 3:]), 1.0, atol=1e-6)


def test_boxes_settle_at_archimedes_draft(device, rng):
    level = rng.uniform(-1.0, 1.0)
    he = np.array([0.5, 0.25, 0.4])
    densities = [250.0, 500.0, 750.0]
    b = BodyBuilder()
    for k, rho_b in enumerate(densities):
        b.add_box(he, density=rho_b, position=(3 * k, level + rng.uniform(0.0, 0.2), 0), linear_drag=10.0)
    model = b.finalize(device)
    state, _ = run(BodySolver(), model, FlatWater(level=level), model.state(), 1 / 60, 240)
    bottom = state.body_q.numpy()[:, 1] - he[1]
    draft = level - bottom
    expected = np.array(densities) / RHO * 2 * he[1]
    err = np.abs(draft / expected - 1)
    print(f"draft relative errors {err}")
    assert err.max() < 0.01
    np.testing.assert_allclose(state.body_qd.numpy(), 0.0, atol=1e-4)


def test_heave_period(device, rng):
    he = np.array([rng.uniform(0.3, 1.0), rng.uniform(0.2, 0.5), rng.uniform(0.3, 1.0)])
    rho_b, level = rng.uniform(300.0, 700.0), rng.uniform(-1, 1)
    draft = rho_b / RHO * 2 * he[1]
    y_eq = level - draft + he[1]
    offset = 0.3 * min(draft, 2 * he[1] - draft)  # waterline stays on the walls
    mass = rho_b * 8 * he.prod()
    period = 2 * np.pi * np.sqrt(mass / (RHO * G * 4 * he[0] * he[2]))
    b = BodyBuilder()
    b.add_box(he, density=rho_b, position=(0, y_eq + offset, 0), linear_drag=0.0, quadratic_drag=0.0,
              angular_drag=0.0, samples_per_axis=2)
    model = b.finalize(device)
    dt = period / 400
    _, ys = run(BodySolver(), model, FlatWater(level=level), model.state(), dt, 1300,
                record=lambda s: s.body_q.numpy()[0, 1])
    y = np.array(ys) - y_eq
    up = np.nonzero((y[:-1] < 0) & (y[1:] >= 0))[0]
    crossings = (up + y[up] / (y[up] - y[up + 1])) * dt  # linear interpolation
    measured = np.diff(crossings).mean()
    print(f"heave period {measured:.5f} s vs {period:.5f} s: rel error {measured / period - 1:.2e}")
    assert len(crossings) >= 2
    assert abs(measured / period - 1) < 0.02
    assert abs(y.max() / offset - 1) < 0.01  # no damping, no energy gain


def gerstner_waves(rng, steepness=0.6, n=4):
    lengths = rng.uniform(8.0, 30.0, n)
    ws = WaveSet(wavelength=lengths, amplitude=lengths * rng.uniform(0.01, 0.02, n),
                 direction=rng.uniform(0, 360, n), phase=rng.uniform(0, 2 * np.pi, n))
    ws.steepness = rng.dirichlet(np.ones(n)) * steepness / (ws.wavenumber * ws.amplitude)
    return GerstnerWaves(ws)


def mixed_bodies(rng, drop=1.0):
    trimesh = pytest.importorskip("trimesh")
    ico = trimesh.creation.icosphere(subdivisions=1, radius=0.4)
    b = BodyBuilder()

    def q():
        v = rng.normal(size=4)
        return v / np.linalg.norm(v)

    b.add_box((0.5, 0.2, 0.3), density=400.0, position=(0, drop, 0), orientation=q(),
              angular_velocity=rng.uniform(-2, 2, 3))
    b.add_sphere(0.3, density=700.0, position=(3, drop, 0), orientation=q(), samples_per_axis=5)
    b.add_capsule(0.2, 0.5, density=600.0, position=(6, drop, 0), orientation=q(), linear_velocity=(1, 0, 0))
    b.add_mesh(ico.vertices, ico.faces, density=300.0, position=(9, drop, 0), orientation=q(), samples_per_axis=5)
    return b


def test_long_run_on_gerstner_waves(device, rng):
    """3000 steps (50 s) of four shapes dropped onto moving Gerstner waves: finite, near the surface."""
    model = mixed_bodies(rng, drop=rng.uniform(0.5, 2.0)).finalize(device)
    waves = gerstner_waves(rng)
    amp = waves.waves.amplitude.sum()
    dt = 1 / 60
    state = model.state()
    worst = 0.0
    for chunk in range(6):
        state, _ = run(BodySolver(), model, waves, state, dt, 500, t0=chunk * 500 * dt)
        q, qd = state.body_q.numpy(), state.body_qd.numpy()
        assert np.all(np.isfinite(q)) and np.all(np.isfinite(qd)), f"non-finite state after {(chunk + 1) * 500} steps"
        worst = max(worst, np.abs(q[:, 1]).max())
        np.testing.assert_allclose(np.linalg.norm(q[:, 3:], axis=1), 1.0, atol=1e-5)
        assert np.abs(qd[:, :3]).max() < 10.0 and np.abs(qd[:, 3:]).max() < 20.0
    assert worst < amp + 1.0, (worst, amp)


def test_rides_a_gerstner_wave(device, rng):
    """Small bodies of density rho/2 on a long Gerstner wave keep their centre on the surface
    under them (quasi-static: heave w0 ~ 10 rad/s >> wave w ~ 1.2 rad/s, so the lag is
    ~A (w/w0)^2); measured |y - eta| <= 7 mm for A = 0.3 m, bound 0.03 m."""
    from warpwater.bodies import query_water

    length = rng.uniform(30.0, 50.0)
    ws = WaveSet(wavelength=[length], amplitude=[0.0075 * length], direction=[rng.uniform(0, 360)],
                 phase=[rng.uniform(0, 2 * np.pi)])
    ws.steepness = np.array([0.5 / (ws.wavenumber[0] * ws.amplitude[0])])
    waves = GerstnerWaves(ws)
    b = BodyBuilder()
    b.add_box((0.2, 0.1, 0.2), density=500.0, linear_drag=5.0)
    b.add_sphere(0.15, density=500.0, position=(5, 0, 0), linear_drag=5.0, samples_per_axis=6)
    model = b.finalize(device)
    start = model.state()
    q = start.body_q.numpy()
    q[:, 1] = query_water(waves, q[:, [0, 2]], 0.0, device=device).height.numpy()
    start.body_q.assign(q)
    dt = 1 / 60
    state, _ = run(BodySolver(), model, waves, start, dt, 600)  # 10 s of transients
    gaps = []
    for k in range(600, 900, 10):
        state, _ = run(BodySolver(), model, waves, state, dt, 10, t0=k * dt)
        q = state.body_q.numpy()
        eta = query_water(waves, q[:, [0, 2]], (k + 10) * dt, device=device).height.numpy()
        gaps.append(q[:, 1] - eta)
    gap = np.abs(np.array(gaps)).max()
    print(f"max |y - eta| on the wave: {gap:.4f} m (A = {ws.amplitude[0]:.3f} m)")
    assert gap < 0.03


def test_rest_on_calm_water(device, rng):
    """After settling (30 s, default light drag), bodies on calm water stay still: over 2 s the
    velocity standard deviation is < 1e-5 m/s and < 1e-4 rad/s (measured <= 1.1e-6 m/s and
    <= 1.2e-6 rad/s over 12 seeds). Spheres are left out: a uniform sphere is only neutrally
    stable in roll (metacentre at its centre) and a tessellated one creeps between the shallow
    minima of its facets (an icosphere hull: 5e-3 rad/s after 30 s, seed 1029834543), which is the
    model, not solver noise; the mesh body is an icosphere flattened to half its height (oblate:
    upright is stable)."""
    trimesh = pytest.importorskip("trimesh")
    ico = trimesh.creation.icosphere(subdivisions=1, radius=0.4)
    level = rng.uniform(-1, 1)
    b = BodyBuilder()
    for k, rho_b in enumerate([250.0, 500.0, 750.0]):
        yaw = rng.uniform(0, np.pi)
        # boxes stable upright in both roll axes, GM = w^2 / (3 d) - (h - d / 2) >= 0.03 m (half
        # extents w, h; draft d = 2 h rho_b / rho): a box with GM ~ 0 rolls over to another
        # equilibrium over minutes, which is physics, not the jitter this test bounds
        while True:
            half = rng.uniform(0.3, 0.6, 3) * [1, 0.5, 1]
            d = 2 * half[1] * rho_b / RHO
            if min(half[0], half[2]) ** 2 / (3 * d) - (half[1] - d / 2) >= 0.03:
                break
        b.add_box(half, density=rho_b, position=(3 * k, level, 0),
                  orientation=(0, np.sin(yaw / 2), 0, np.cos(yaw / 2)))
    b.add_mesh(ico.vertices * [1.0, 0.5, 1.0], ico.faces, density=300.0, position=(9, level, 0), samples_per_axis=5)
    model = b.finalize(device)
    water = FlatWater(level=level)
    solver = BodySolver()
    state, _ = run(solver, model, water, model.state(), 1 / 60, 1800)
    _, qds = run(solver, model, water, state, 1 / 60, 120, record=lambda s: s.body_qd.numpy().copy())
    qds = np.array(qds)
    std_v, std_w = qds[:, :, :3].std(axis=0).max(), qds[:, :, 3:].std(axis=0).max()
    print(f"velocity std at rest: {std_v:.2e} m/s, {std_w:.2e} rad/s")
    assert std_v < 1e-5 and std_w < 1e-4


def test_auto_substeps_keep_large_dt_stable(device, rng):
    """dt = 0.5 s is far past 2 / w for the heave frequency w ~ 6 rad/s; the solver substeps."""
    b = BodyBuilder()
    b.add_box((0.5, 0.25, 0.5), density=500.0, position=(0, 0.3, 0), linear_drag=5.0)
    model = b.finalize(device)
    solver = BodySolver()
    omega = np.sqrt(RHO * G / (500.0 * 0.5))
    n = solver.substeps_for(model, 0.5)
    assert n > 1 and 0.5 / n * omega <= solver.max_rate_dt  # 0.5 * omega ~ 3.1 > 2 without substeps
    state, _ = run(solver, model, FlatWater(), model.state(), 0.5, 20)
    draft = -(state.body_q.numpy()[0, 1] - 0.25)
    assert abs(draft / 0.25 - 1) < 0.01
    with pytest.raises(WarpwaterError, match="max_substeps"):
        BodySolver(max_substeps=2).step(model, FlatWater(), model.state(), model.state(), 0.5)


def test_state_handling(device):
    b = BodyBuilder()
    b.add_box((0.3, 0.3, 0.3), density=500.0, position=(0, 1.0, 0))
    model = b.finalize(device)
    s0, s1 = model.state(), model.state()
    before = s0.body_q.numpy().copy()
    solver = BodySolver()
    solver.step(model, FlatWater(), s0, s1, 0.01)
    np.testing.assert_array_equal(s0.body_q.numpy(), before)  # state_in untouched
    assert s1.body_q.numpy()[0, 1] < before[0, 1]
    solver.step(model, FlatWater(), s1, s1, 0.01)  # in place is allowed
    other = BodyBuilder()
    other.add_box((0.3, 0.3, 0.3), density=500.0)
    other.add_box((0.3, 0.3, 0.3), density=500.0)
    with pytest.raises(WarpwaterError, match="holds 2 bodies but the model has 1"):
        solver.step(model, FlatWater(), other.finalize(device).state(), s1, 0.01)
    with pytest.raises(WarpwaterError, match="water_model must be a warpwater WaveModel"):
        solver.step(model, None, s0, s1, 0.01)


@pytest.mark.parametrize("dt", [0.0, -0.01, float("nan"), float("inf")])
def test_bad_dt(dt):
    b = BodyBuilder()
    b.add_box((0.3, 0.3, 0.3), density=500.0)
    model = b.finalize("cpu")
    with pytest.raises(WarpwaterError, match="dt must be"):
        BodySolver().step(model, FlatWater(), model.state(), model.state(), dt)


@pytest.mark.parametrize("kwargs,match", [
    ({"substeps": 0}, "substeps must be"),
    ({"max_rate_dt": 2.5}, "max_rate_dt must be in"),
    ({"water_density": -1.0}, "water_density must be > 0"),
])
def test_bad_solver_options(kwargs, match):
    with pytest.raises(WarpwaterError, match=match):
        BodySolver(**kwargs)


def test_step_graph_capture(device):
    """step() does no host readback, so a CUDA graph of two steps replays the same trajectory
    (calm water: the time t baked into the graph does not matter)."""
    import warp as wp

    if not wp.get_device(device).is_cuda:
        pytest.skip("graph capture needs a CUDA device")
    b = BodyBuilder()
    b.add_box((0.4, 0.2, 0.3), density=450.0, position=(0, 0.5, 0), orientation=(0.1, 0.0, 0.0, 1.0))
    model = b.finalize(device)
    water, solver, dt = FlatWater(level=0.1), BodySolver(substeps=2), 1 / 60
    reference, _ = run(solver, model, water, model.state(), dt, 30)
    s0, s1 = model.state(), model.state()
    solver.step(model, water, s0, s1, dt)  # load the modules before capturing
    s0 = model.state()
    with wp.ScopedCapture(device=device) as capture:
        solver.step(model, water, s0, s1, dt)
        solver.step(model, water, s1, s0, dt)
    s0.assign(model.state())
    for _ in range(15):
        wp.capture_launch(capture.graph)
    np.testing.assert_allclose(s0.body_q.numpy(), reference.body_q.numpy(), atol=1e-6)


def test_step_requires_what_bodies_read_of_a_limited_model(rng):
    """A water model that another consumer limited (a points-only surface: displacement only)
    gets the normal and velocity the bodies read added by BodySolver.step, and the step's poses
    equal those on a model that computes everything (bit for bit: the reduced channels are
    exact). A model nothing was required of keeps computing everything."""
    from warpwater.bodies.integrator import WATER_OUTPUTS
    from warpwater.waves import SpectralOcean, Spectrum
    from warpwater.waves.base import WAVE_OUTPUTS

    poses = []
    for limit in (None, ("displacement",)):
        ocean = SpectralOcean(Spectrum(wind_speed=9.0), resolution=64, patch_sizes=(40.0,), device="cpu")
        if limit is not None:
            ocean.require(limit)
        model = mixed_bodies(np.random.default_rng(5)).finalize("cpu")
        state, _ = run(BodySolver(), model, ocean, model.state(), 1 / 60, 30)
        want = frozenset(WAVE_OUTPUTS) if limit is None else frozenset(limit) | frozenset(WATER_OUTPUTS)
        assert ocean.required_outputs == want
        poses.append(state.body_q.numpy())
    assert np.array_equal(poses[0], poses[1])

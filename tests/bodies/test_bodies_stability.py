"""Stability where explicit buoyancy fails: the largest stable time step with and without
substeps, 10,000 steps on a rough sea, and the solver's refusal of unusable time steps (CPU)."""

import numpy as np
import pytest
import warp as wp

from warpwater.bodies import BodyBuilder, BodySolver, BodySolverSettings, BodySpec
from warpwater.bodies.buoyancy import eval_water_wrench
from warpwater.bodies.integrator import integrate_bodies
from warpwater.bodies.water_query import query_water
from warpwater.core import GRAVITY as G, WATER_DENSITY as RHO, WarpwaterError
from warpwater.waves import FlatWater, GerstnerWaves, LayeredWaves, SineWaves, fbm_waves


def raw_steps(model, water, state, h, n):
    """n plain semi-implicit Euler steps of h (no substep planning, no drag cap): the scheme
    whose stability limit is measured."""
    g = wp.vec3(0.0, -G, 0.0)
    for _ in range(n):
        eval_water_wrench(model, water, state, 0.0, RHO, G, 0.0)
        wp.launch(integrate_bodies, dim=model.body_count, device=model.device,
                  inputs=[state.body_f, state.body_f_ext, model.body_inv_mass, model.body_inertia, model.body_inv_inertia, g, h, 1],
                  outputs=[state.body_q, state.body_qd])


def heave_is_stable(half, density, h, offset, steps=300, **drag):
    """Release a box ``offset`` above equilibrium on still water; stable if the heave stays in the
    wall-sided (linear) range, i.e. the amplitude never exceeds the distance to emerging."""
    b = BodyBuilder()
    y_eq = half[1] * (1.0 - 2.0 * density / RHO)
    b.add_box(half, density=density, position=(0.0, y_eq + offset, 0.0), samples_per_axis=2, **drag)
    model = b.finalize("cpu")
    state = model.state()
    worst = 0.0
    for _ in range(steps // 20):
        raw_steps(model, FlatWater(), state, h, 20)
        y = state.body_q.numpy()[0, 1]
        if not np.isfinite(y):
            return False
        worst = max(worst, abs(y - y_eq))
        if worst > 0.9 * half[1]:
            return False
    return True


def largest_stable_h(half, density, offset, lo, hi, **drag):
    for _ in range(10):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if heave_is_stable(half, density, mid, offset, **drag) else (lo, mid)
    return lo


def box_modes(half, density):
    """Small-motion frequencies [rad/s] of an upright box floating wall-sided: heave
    w^2 = rho g A / m; roll/pitch w^2 = m g GM / I with GM = KB + BM - KG, BM = b^2 / (12 T)."""
    m = density * 8 * half.prod()
    draft = 2 * half[1] * density / RHO
    heave = np.sqrt(RHO * G * 4 * half[0] * half[2] / m)
    rot = []
    for beam in (half[2], half[0]):  # roll about x (beam along z), pitch about z (beam along x)
        gm = draft / 2 + (2 * beam) ** 2 / (12 * draft) - half[1]
        rot.append(np.sqrt(m * G * gm / (m / 3 * (half[1] ** 2 + beam ** 2))))
    return heave, rot


def test_largest_stable_dt_without_substeps(rng):
    """Drag off, small motion: the box is a set of linear springs (heave, roll, pitch) and
    semi-implicit Euler is stable exactly for w h < 2 for the fastest of them (heave for these
    flat, initially stable boxes); the measured limit agrees within 1% (bisection resolution
    ~0.1%, plus the amplitude criterion near the marginal step)."""
    half = np.array([rng.uniform(0.4, 0.8), rng.uniform(0.1, 0.3), rng.uniform(0.4, 0.8)])
    density = rng.uniform(300.0, 700.0)
    heave, rot = box_modes(half, density)
    assert min(rot) > 0.0  # metacentrically stable: no capsizing mixes into the measurement
    omega = max(heave, *rot)
    no_drag = dict(linear_drag=0.0, quadratic_drag=0.0, angular_drag=0.0)
    h_star = largest_stable_h(half, density, 0.01 * half[1], 0.5 / omega, 4.0 / omega, **no_drag)
    print(f"largest stable h without substeps: {h_star:.4f} s, w h = {omega * h_star:.4f} (theory 2; heave "
          f"{heave:.3f}, roll/pitch {rot[0]:.3f}/{rot[1]:.3f} rad/s)")
    assert abs(omega * h_star - 2.0) < 0.02
    # the solver's own bound is more cautious: it plans with the bounding-box waterplane bound
    model = BodyBuilder()
    model.add_box(half, density=density, **no_drag)
    model = model.finalize("cpu")
    rate = model.stiffness_rate(RHO, G)
    assert rate >= omega and BodySolver(max_rate_dt=1.99, max_substeps=1).substeps_for(model, 1.99 / rate) == 1
    with pytest.raises(WarpwaterError, match="needs 2 substeps"):
        BodySolver(max_rate_dt=1.99, max_substeps=1).substeps_for(model, 2.0 / omega)


def test_auto_substeps_extend_the_stable_dt(rng):
    """With auto-substepping any dt up to max_substeps * max_rate_dt / rate is stable (here 30x to
    100x the raw limit 2 / w), the box settles at the Archimedes draft, and beyond that the step is
    refused with the usable bound in the message."""
    half = np.array([0.5, rng.uniform(0.2, 0.4), 0.5])
    density = rng.uniform(300.0, 700.0)
    b = BodyBuilder()
    y_eq = half[1] * (1.0 - 2.0 * density / RHO)
    b.add_box(half, density=density, position=(0.0, y_eq + 0.5 * half[1], 0.0), linear_drag=3.0)
    model = b.finalize("cpu")
    solver = BodySolver(max_substeps=256)
    rate = model.stiffness_rate(RHO, G)
    dt_max = solver.max_substeps * solver.max_rate_dt / rate
    omega = np.sqrt(RHO * G / (density * 2 * half[1]))
    assert dt_max * omega > 30.0 * 2.0
    s0, s1 = model.state(), model.state()
    for k in range(10):
        solver.step(model, FlatWater(), s0, s1, dt_max, k * dt_max)
        s0, s1 = s1, s0
    y = s0.body_q.numpy()[0, 1]
    assert abs(y - y_eq) < 1e-3 * half[1], (y, y_eq)
    with pytest.raises(WarpwaterError, match=r"needs 257 substeps.*use dt <= "):
        solver.step(model, FlatWater(), s0, s1, dt_max * 1.003)


def rough_sea(rng):
    """Steep Gerstner swell (sum Q k A = 0.95) under sharpened, domain-warped chop: the roughest
    analytic sea (the FFT ocean is not available yet)."""
    swell = GerstnerWaves.from_wind(wind_speed=rng.uniform(12.0, 16.0), count=8, seed=int(rng.integers(1000)),
                                    steepness=0.95)
    chop = SineWaves(fbm_waves(octaves=8, wavelength=6.0, amplitude=0.15, seed=int(rng.integers(1000))),
                     sharpness=2.0, warp=0.5)
    return LayeredWaves([swell, chop]), swell.waves.amplitude.sum() + 0.15 * 5


def test_ten_thousand_steps_on_a_rough_sea(rng):
    """10,000 steps of 1/60 s (167 s) of a box, a sphere, a capsule and a mesh tumbling in a
    rough sea: no NaN, unit quaternions, bounded speeds, every body within the wave height of
    the surface under it."""
    trimesh = pytest.importorskip("trimesh")
    water, amp = rough_sea(rng)
    tetra = trimesh.creation.icosphere(subdivisions=0, radius=0.5)
    specs = [BodySpec("box", density=400.0, half_extents=(0.6, 0.3, 0.4)),
             BodySpec("sphere", density=250.0, radius=0.4),
             BodySpec("capsule", density=600.0, radius=0.2, half_height=0.8),
             BodySpec("mesh", density=500.0, vertices=tetra.vertices, faces=tetra.faces)]
    builder = BodyBuilder()
    for k, s in enumerate(specs):
        s.position = (6.0 * k, rng.uniform(0.0, 2.0), 0.0)
        s.samples_per_axis = 2
        q = rng.normal(size=4)
        s.orientation = tuple(q / np.linalg.norm(q))
        s.add_to(builder, BodySolverSettings())
    model = builder.finalize("cpu")
    solver = BodySolver()
    s0, s1 = model.state(), model.state()
    dt = 1.0 / 60.0
    assert solver.substeps_for(model, dt) >= 1
    worst_gap = worst_v = 0.0
    for k in range(10000):
        solver.step(model, water, s0, s1, dt, k * dt)
        s0, s1 = s1, s0
        if (k + 1) % 1000 == 0:
            q, qd = s0.body_q.numpy(), s0.body_qd.numpy()
            assert np.all(np.isfinite(q)) and np.all(np.isfinite(qd)), f"non-finite state after {k + 1} steps"
            np.testing.assert_allclose(np.linalg.norm(q[:, 3:], axis=1), 1.0, atol=1e-5)
            eta = query_water(water, q[:, [0, 2]], (k + 1) * dt, device="cpu").height.numpy()
            worst_gap = max(worst_gap, np.abs(q[:, 1] - eta).max())
            worst_v = max(worst_v, np.abs(qd[:, :3]).max())
            assert np.abs(qd[:, :3]).max() < 15.0 and np.abs(qd[:, 3:]).max() < 30.0
    print(f"rough sea: max |y - eta| = {worst_gap:.3f} m (wave amplitude sum {amp:.2f} m), max speed {worst_v:.2f} m/s")
    assert worst_gap < amp


def test_spec_and_settings_errors():
    with pytest.raises(WarpwaterError, match="body shape must be one of"):
        BodySpec("cone", density=1.0).validate()
    with pytest.raises(WarpwaterError, match="a capsule body needs radius, half_height; missing half_height"):
        BodySpec("capsule", density=1.0, radius=0.5).validate()
    with pytest.raises(WarpwaterError, match="orientation must be a non-zero"):
        BodySpec("sphere", density=1.0, radius=0.5, orientation=(0, 0, 0, 0)).validate()
    for kwargs, msg in ((dict(substeps=0), "substeps"), (dict(max_rate_dt=2.0), r"max_rate_dt must be in \(0, 2\)"),
                        (dict(water_density=0.0), "water_density must be > 0"),
                        (dict(linear_drag=-1.0), "linear_drag must be >= 0")):
        with pytest.raises(WarpwaterError, match=msg):
            BodySolverSettings(**kwargs).make_solver()


def test_add_samples(rng):
    """A body given explicit samples: its mass, volume and default inertia, and bad inputs."""
    pts = rng.uniform(-0.5, 0.5, (20, 3))
    vols = rng.uniform(0.001, 0.01, 20)
    b = BodyBuilder()
    b.add_samples(pts, vols, cell_size=0.1, mass=3.0)
    model = b.finalize("cpu")
    assert model.host_volume[0] == pytest.approx(vols.sum())
    w = vols / vols.sum()
    inertia = 3.0 * ((w * (pts ** 2).sum(1)).sum() * np.eye(3) - (w[:, None, None] * pts[:, :, None] * pts[:, None, :]).sum(0)
                     + np.eye(3) * 0.02 / 12)
    np.testing.assert_allclose(model.body_inertia.numpy()[0], inertia, rtol=1e-5)
    for call, msg in ((lambda: b.add_samples(pts, -vols, mass=1.0), "volumes must be > 0"),
                      (lambda: b.add_samples(pts[:, :2], vols, mass=1.0), r"points must have shape \(N, 3\)"),
                      (lambda: b.add_samples(pts, vols[:3], mass=1.0), "volumes must have shape"),
                      (lambda: b.add_samples(pts, vols, mass=1.0, inertia=-np.eye(3)), "positive definite"),
                      (lambda: b.add_samples(pts, vols, mass=1.0, samples_per_axis=3), "does not apply")):
        with pytest.raises(WarpwaterError, match=msg):
            call()

"""Bodies on every CPU core: the banded step equals the one-thread step bit for bit, and the CPU's
per-sample wrench + ordered per-body sum equals the one-thread atomic sum it replaces."""

import numpy as np
import warp as wp

from warpwater import cpu_threads
from warpwater.bodies import BodyBuilder, BodySolver, query_water
from warpwater.bodies.buoyancy import water_wrench_kernel
from warpwater.bodies.state import BodyState
from warpwater.waves import GerstnerWaves


BAND_SPY_MIN_ELEMENTS = 8
"""Launches of more elements than this split (the band_spy fixture of tests/conftest.py)."""


def _bodies(rng, count=24):
    """Boxes, spheres and capsules straddling the water line at random poses and velocities."""
    builder = BodyBuilder()
    for i in range(count):
        q = rng.normal(size=4)
        pose = dict(position=(rng.uniform(-20, 20), rng.uniform(-0.5, 0.5), rng.uniform(-20, 20)),
                    orientation=q / np.linalg.norm(q), linear_velocity=rng.normal(size=3),
                    angular_velocity=rng.normal(size=3))
        if i % 3 == 0:
            builder.add_box(rng.uniform(0.3, 0.8, 3), density=500.0, samples_per_axis=3, **pose)
        elif i % 3 == 1:
            builder.add_sphere(rng.uniform(0.3, 0.8), density=400.0, **pose)
        else:
            builder.add_capsule(0.3, 0.5, density=600.0, **pose)
    return builder.finalize("cpu")


def _steps(model, water, threads, steps=3):
    cpu_threads.set_cpu_threads(threads)
    solver = BodySolver(substeps=2)
    s0, s1 = model.state(), model.state()
    for k in range(steps):
        solver.step(model, water, s0, s1, 1.0 / 60.0, 0.7 + k / 60.0)
        s0, s1 = s1, s0
    return {name: getattr(s0, name).numpy().copy() for name in ("body_q", "body_qd", "body_f", "body_submerged_volume")}


def test_two_threads_step_the_one_thread_bodies(band_spy, rng):
    model = _bodies(rng)
    water = GerstnerWaves.from_wind(wind_speed=9.0, count=6, seed=3, steepness=0.7)
    one = _steps(model, water, 1)
    assert not band_spy
    two = _steps(model, water, 2)
    for k in one:
        assert np.array_equal(one[k], two[k]), k
    assert np.any(one["body_submerged_volume"] > 0)
    split = {k for k, n in band_spy.items() if n == 2}
    for name in ("accumulate_water_wrench", "reduce_sample_wrench", "hull_vertex_depth"):
        assert any(name in k for k in split), (name, sorted(band_spy))


def test_query_water_threads(band_spy, rng):
    water = GerstnerWaves.from_wind(wind_speed=9.0, count=6, seed=3, steepness=0.7)
    xz = rng.uniform(-30, 30, (500, 2))
    cpu_threads.set_cpu_threads(1)
    one = query_water(water, xz, 1.3, "cpu").numpy()
    cpu_threads.set_cpu_threads(2)
    two = query_water(water, xz, 1.3, "cpu").numpy()
    for k in one:
        assert np.array_equal(one[k], two[k]), k
    assert any("query_water_points" in k and n == 2 for k, n in band_spy.items()), sorted(band_spy)


def test_per_sample_sum_equals_the_atomic_sum(rng):
    """The CPU path (per-sample slots, per-body sum in sample order) against the atomic kernel
    launched on one thread: equal bit for bit."""
    model = _bodies(rng)
    water = GerstnerWaves.from_wind(wind_speed=9.0, count=6, seed=3, steepness=0.7)
    state = model.state()
    t, dt, rho, g = 0.9, 1.0 / 120.0, 1025.0, 9.81
    from warpwater.bodies.buoyancy import eval_water_wrench

    cpu_threads.set_cpu_threads(2)
    try:
        eval_water_wrench(model, water, state, t, rho, g, dt)
    finally:
        cpu_threads.set_cpu_threads(None)
    f = wp.zeros(model.body_count, dtype=wp.spatial_vector, device="cpu")
    v = wp.zeros(model.body_count, dtype=float, device="cpu")
    wp.launch(water_wrench_kernel(water.Params, water.sample), dim=model.sample_count, device="cpu",
              inputs=[water.params("cpu"), water.kernel_time(t, "cpu"), state.body_q, state.body_qd, model.sample_body,
                      model.sample_point, model.sample_volume, model.body_cell_size, model.body_volume,
                      model.body_mass, model.body_linear_drag, model.body_quadratic_drag, rho, g, dt,
                      model.body_hull, model.body_world, 0, f, v, None, None, 0])
    # the same hull triangles and damping on top, as eval_water_wrench adds them
    from warpwater.bodies.buoyancy import add_angular_damping, eval_hull_buoyancy

    ref = BodyState(state.body_q, state.body_qd, "cpu")
    ref.body_f, ref.body_submerged_volume = f, v
    eval_hull_buoyancy(model, water, ref, t, rho, g)
    wp.launch(add_angular_damping, dim=model.body_count, device="cpu",
              inputs=[state.body_q, state.body_qd, model.body_inertia, model.body_volume, model.body_angular_drag, v],
              outputs=[f])
    assert np.array_equal(state.body_f.numpy(), f.numpy())
    assert np.array_equal(state.body_submerged_volume.numpy(), v.numpy())
    assert np.any(v.numpy() > 0)

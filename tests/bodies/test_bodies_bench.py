"""`warpwater bench bodies` quick run (CPU): row schema, and warpwater's float32 wrench against the
float64 numpy reference the benchmark times as its baseline."""

import numpy as np
import pytest

from warpwater.bench import bodies_bench
from warpwater.bodies import BodyBuilder, BodySolver
from warpwater.waves import GerstnerWaves


def test_quick_rows():
    rows = bodies_bench.run(device="cpu", repeats=1, quick=True)
    cases = {(r["case"], r["size"]) for r in rows}
    assert {("sines", 1), ("sines", 64), ("gerstner", 1), ("gerstner", 64), ("box_draft_flat", 3)} <= cases
    for r in rows:
        assert r["area"] == "bodies" and r["ms"] > 0 and r["baseline_ms"] > 0
        assert r["speedup"] == pytest.approx(r["baseline_ms"] / r["ms"])
        if r["case"] in ("sines", "gerstner"):
            # float32 positions |x| < 40 m and atomic sums over <= 8 samples: ~1e-6 relative
            assert r["force_error"] < 1e-5 and r["torque_error"] < 1e-5, r
        if r["case"] == "box_draft_flat":
            assert r["error"] < 1e-3, r  # settled to the analytic draft rho_b / rho_w h


def test_reference_wrench_on_a_steep_sea(rng):
    """Boxes at random poses across a steep Gerstner sea (sum Q k A = 0.9): the float32 wrench
    vs the float64 reference, per body |dF| / (rho g V) and |dtau| / (rho g V) [1/m] < 2e-5
    (measured <= 3.9e-6 over 3000 seeds: float32 positions to 20 m and the float32 height
    inversion near steep crests; normalised by the smallest body's rho g V instead, as this test
    once was, the same errors reach 1.8e-5 over 8300 seeds, and a CI run failed)."""
    water = GerstnerWaves.from_wind(wind_speed=rng.uniform(6, 12), count=6, seed=int(rng.integers(1000)),
                                    steepness=0.9)
    b = BodyBuilder()
    for _ in range(8):
        q = rng.normal(size=4)
        b.add_box(rng.uniform(0.2, 0.6, 3), density=500.0, samples_per_axis=3,
                  position=(rng.uniform(-20, 20), rng.uniform(-1, 1), rng.uniform(-20, 20)),
                  orientation=q / np.linalg.norm(q), linear_velocity=rng.normal(size=3),
                  angular_velocity=rng.normal(size=3))
    model = b.finalize("cpu")
    state = model.state()
    t = rng.uniform(0, 20)
    BodySolver().eval_forces(model, water, state, t)
    got = state.body_f.numpy().astype(np.float64)
    force, torque = bodies_bench.reference_wrench(model, water, state.body_q.numpy(), state.body_qd.numpy(), t)
    scale = 1000.0 * 9.81 * model.host_volume[:, None]  # each body's own rho g V
    assert (np.abs(got[:, :3] - force) / scale).max() < 2e-5
    assert (np.abs(got[:, 3:] - torque) / scale).max() < 2e-5
    assert np.abs(force[:, 1]).max() > 0.0

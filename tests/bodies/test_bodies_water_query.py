"""height_at / query_water: the water surface under a world point (x, z).

For Gerstner waves the reference inverts x0 + d_xz(x0) = x in float64 by fixed-point
iteration (200 steps; contraction <= sum Q k A = 0.8 per step, so converged to 1e-19) on
``warpwater.bench.reference.gerstner_points``. Warp evaluates in float32 with phases up to
k |x| ~ 2 pi / 4 m * 30 m ~ 50 rad, i.e. ~3e-6 rad rounding; heights are compared at 1e-4 m
and the inversion residual |x0 + d_xz(x0) - x| must be < 1e-3 m (the brief's bound; measured
~1e-5 m).
"""

import numpy as np
import pytest

from warpwater import WarpwaterError
from warpwater.bench import reference as ref
from warpwater.bodies import query_water
from warpwater.bodies.water_query import height_at
from warpwater.waves import GerstnerWaves, WaveSet
from warpwater.waves.flat import FlatWater


def gerstner(rng, n=5, steepness_sum=0.8):
    lengths = rng.uniform(4.0, 30.0, n)
    ws = WaveSet(wavelength=lengths, amplitude=lengths * rng.uniform(0.01, 0.03, n),
                 direction=rng.uniform(0, 360, n), phase=rng.uniform(0, 2 * np.pi, n))
    share = rng.dirichlet(np.ones(n)) * steepness_sum
    ws.steepness = share / (ws.wavenumber * ws.amplitude)
    return GerstnerWaves(ws)


def invert_reference(ws, xz, t):
    x0 = xz.copy()
    for _ in range(200):
        p = ref.gerstner_points(ws, x0, t)
        x0 = xz - (p[:, [0, 2]] - x0)
    return x0, ref.gerstner_points(ws, x0, t)


def test_flat_water(device, rng):
    level, current = rng.uniform(-2, 2), rng.uniform(-1, 1, 2)
    xz = rng.uniform(-50, 50, (16, 2))
    out = query_water(FlatWater(level=level, current=current), xz, t=rng.uniform(0, 10), device=device).numpy()
    np.testing.assert_allclose(out["height"], level, rtol=1e-6)
    np.testing.assert_allclose(out["velocity"], np.tile([current[0], 0.0, current[1]], (16, 1)), rtol=1e-6)
    np.testing.assert_allclose(out["normal"], np.tile([0.0, 1.0, 0.0], (16, 1)))
    np.testing.assert_allclose(out["rest_xz"], xz, rtol=1e-6)


def test_gerstner_inversion(device, rng):
    model = gerstner(rng)
    xz = rng.uniform(-30, 30, (256, 2))
    t = rng.uniform(0, 20)
    out = query_water(model, xz, t, device=device).numpy()
    # residual of eq. (1): the rest point found maps onto the query point
    p = model.evaluate(out["rest_xz"], t, device=device).numpy()["displacement"]
    residual = np.linalg.norm(out["rest_xz"] + p[:, [0, 2]] - xz, axis=1)
    assert residual.max() < 1e-3, residual.max()
    x0_ref, p_ref = invert_reference(model.waves, xz, t)
    np.testing.assert_allclose(out["rest_xz"], x0_ref, atol=1e-3)
    np.testing.assert_allclose(out["height"], p_ref[:, 1], atol=1e-4)
    # the surface velocity is that of the particle found (Gerstner orbital velocity at x0)
    vel = model.evaluate(x0_ref, t, device=device).numpy()["velocity"]
    np.testing.assert_allclose(out["velocity"], vel, atol=1e-3 * np.abs(vel).max())


def test_inversion_matters(device, rng):
    """Without the inversion (iterations=0) the height is taken at the wrong point: the
    check above would fail by the horizontal displacement (~Q A ~ 0.1 m)."""
    import warp as wp

    model = gerstner(rng)
    xz = rng.uniform(-30, 30, (64, 2))
    naive = model.evaluate(xz, 1.0, device=device).numpy()["displacement"]
    x0_ref, p_ref = invert_reference(model.waves, xz, 1.0)
    assert np.abs(naive[:, 1] - p_ref[:, 1]).max() > 1e-2
    assert height_at(model.Params, model.sample) is height_at(model.Params, model.sample)  # cached per model
    assert isinstance(height_at(model.Params, model.sample, 2), wp.Function)


def test_bad_queries():
    with pytest.raises(WarpwaterError, match="world_xz must have shape"):
        query_water(FlatWater(), np.zeros((4, 3)))
    with pytest.raises(WarpwaterError, match="WaveModel"):
        query_water("flat", np.zeros((4, 2)))
    with pytest.raises(WarpwaterError, match="t must be finite"):
        query_water(FlatWater(), np.zeros((4, 2)), t=float("nan"))

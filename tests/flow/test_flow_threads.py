"""Flow on every CPU core: the red-black SOR solve, its residual, the velocity and the advected
detail in bands (warpwater.cpu_threads) equal the one-thread run bit for bit."""

import numpy as np

from warpwater import cpu_threads
from warpwater.flow import FlowWater, generate_flow


BAND_SPY_MIN_ELEMENTS = 64
"""Launches of more elements than this split (the band_spy fixture of tests/conftest.py)."""


def _flow(threads):
    cpu_threads.set_cpu_threads(threads)
    fm, info = generate_flow((20.0, 10.0), (0.0, 0.0), (81, 41), centerline=[(-10.0, 0.0), (10.0, 0.5)],
                             width=6.0, speed=1.2, circles=[(0.5, 0.2, 1.0)], device="cpu")
    model = FlowWater(fm, cycle=1.5, detail_amplitude=0.03, detail_wavelength=1.2)
    detail = model.advect_grid((-9.0, -4.0), (0.1, 0.1), (40, 90), 2.7, device="cpu").numpy()
    return np.asarray(fm.values).copy(), info, detail


def test_two_threads_solve_the_one_thread_flow(band_spy):
    v1, i1, d1 = _flow(1)
    assert not band_spy
    v2, i2, d2 = _flow(2)
    assert i1.iterations == i2.iterations > 0 and i1.residual == i2.residual
    assert np.array_equal(v1, v2) and np.array_equal(d1, d2)
    assert np.abs(v1).max() > 0
    for name in ("_sor_kernel", "_residual_kernel", "_velocity_kernel", "advect_grid_kernel"):
        assert any(name in k and n == 2 for k, n in band_spy.items()), (name, sorted(band_spy))

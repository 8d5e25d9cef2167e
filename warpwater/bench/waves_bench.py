"""`warpwater bench waves`: analytic wave models on N points vs the float64 numpy reference.

Each case evaluates displacement, normal, velocity and Jacobian on the device (one kernel) and
is timed beside the numpy float64 evaluation of the same displacement (the baseline; it computes
less, so the speed-up is conservative). Error: max |d - d_ref| / sum(A) over the points.
"""

import time

import numpy as np
import warp as wp

from ..core import resolve_device
from ..waves import GerstnerWaves, SineWaves, fbm_waves, wind_waves
from . import reference as ref
from .timing import time_host_ms, time_ms


def _cases(counts):
    for n in counts:
        yield "sines", n, SineWaves(fbm_waves(octaves=n, wavelength=30.0, amplitude=0.5, seed=1))
        yield "sines_sharp_warp", n, SineWaves(fbm_waves(octaves=n, wavelength=30.0, amplitude=0.5, seed=1),
                                              sharpness=1.5, warp=0.5)
        yield "gerstner", n, GerstnerWaves.from_wind(wind_speed=9.0, count=n, seed=1, steepness=0.8)


def _reference(model, xz, t):
    if isinstance(model, SineWaves):
        h = ref.sines_height(model.waves, xz, t, model.sharpness, model.warp)
        return np.column_stack([np.zeros_like(h), h, np.zeros_like(h)])
    p = ref.gerstner_points(model.waves, xz, t)
    p[:, 0] -= xz[:, 0]
    p[:, 2] -= xz[:, 1]
    return p


def run(device=None, repeats=10, quick=False):
    device = resolve_device(device)
    n_points = 4096 if quick else (1 << 20 if device.is_cuda else 1 << 16)
    counts = (4, 16) if quick else (4, 16, 64)
    rng = np.random.default_rng(0)
    xz = rng.uniform(-200.0, 200.0, (n_points, 2))
    xz_dev = wp.array(xz.astype(np.float32), dtype=wp.vec2, device=device)
    t = 3.7
    rows = []
    for case, count, model in _cases(counts):
        out = model.evaluate(xz_dev, t, device=device)
        ms = time_ms(lambda: model.evaluate(xz_dev, t, device=device, out=out), device, repeats)
        t0 = time.perf_counter()
        d_ref = _reference(model, xz, t)
        base_ms = (time.perf_counter() - t0) * 1e3
        if base_ms < 500.0:  # seconds-long references (1M points on a GPU run) are timed once
            base_ms = time_host_ms(lambda: _reference(model, xz, t), max(1, repeats // 3))
        err = float(np.abs(out.displacement.numpy() - d_ref).max() / model.waves.amplitude.sum())
        rows.append({"area": "waves", "case": case, "quality": count, "quality_name": "waves",
                     "size": n_points, "device": str(device), "ms": ms, "baseline": "numpy float64",
                     "baseline_ms": base_ms, "speedup": base_ms / ms, "error": err,
                     "error_metric": "max |d - d_ref| / sum(A)"})
    return rows

"""`bench flow`: two-phase flow-map advection per frame, and stream-function flow generation.

* ``advection``: one frame of the advected detail (height, slope, dh/dt: ``advect_grid``) at every
  pixel of a W x H grid (320 x 180 on the CPU, 1920 x 1080 on a GPU) over a generated 256 x 128 river
  flow map; baseline: the numpy float64 two-phase height (``warpwater.flow.reference``; it computes
  less, so the speed-up is conservative). Error: max |h - h_ref| / A.
* ``stream_function``: generating a 512 x 512 field around six rocks in a bending river (setup,
  red-black SOR to the default tolerance, velocity); baseline: the same red-black SOR in numpy float64
  for the same number of sweeps from the same initial state. Error: max |psi - psi_ref| / Q.
"""

import numpy as np

from ..core import resolve_device
from .timing import time_host_ms, time_ms

LINE = [(-50.0, -10.0), (-20.0, 8.0), (10.0, -8.0), (50.0, 6.0)]
ROCKS = [(-30.0, 2.0, 3.0), (-12.0, 4.0, 2.0), (-5.0, -6.0, 2.5), (8.0, -2.0, 3.5), (22.0, 2.0, 2.0), (35.0, 4.0, 3.0)]


def _advection_row(device, repeats, quick):
    from ..flow import FlowWater, generate_flow
    from ..flow import reference as ref

    fm, _ = generate_flow((100.0, 50.0), (0.0, 0.0), (256, 128), centerline=LINE, width=30.0, speed=1.5,
                          circles=ROCKS, device=device)
    model = FlowWater(fm, cycle=1.5, detail_amplitude=0.03, detail_wavelength=1.2)
    w, h = (160, 90) if quick else ((1920, 1080) if device.is_cuda else (320, 180))
    origin, spacing = (-48.0, -24.0), (96.0 / (w - 1), 48.0 / (h - 1))
    t = 7.3
    out = model.advect_grid(origin, spacing, (h, w), t, device=device)
    ms = time_ms(lambda: model.advect_grid(origin, spacing, (h, w), t, device=device, out=out), device, repeats)
    xs = origin[0] + np.arange(w) * spacing[0]
    zs = origin[1] + np.arange(h) * spacing[1]
    xz = np.stack(np.meshgrid(xs, zs), axis=-1).reshape(-1, 2)

    def reference():
        return ref.advected_height(fm.values, fm.origin, fm.spacing, xz, t, model.cycle, model.strength,
                                   model.detail_amplitude, 2 * np.pi / model.detail_wavelength)

    h_ref = reference()
    base_ms = time_host_ms(reference, max(1, repeats // 3))
    err = float(np.abs(out.numpy()[:, 0] - h_ref).max() / model.detail_amplitude)
    return {"area": "flow", "case": "advection", "quality": 2, "quality_name": "layers", "size": w * h,
            "resolution": f"{w}x{h}", "device": str(device), "ms": ms, "baseline": "numpy float64",
            "baseline_ms": base_ms, "speedup": base_ms / ms, "error": err, "error_metric": "max |h - h_ref| / A"}


def _solver_row(device, repeats, quick):
    from ..flow import FlowProblem, StreamFunctionSolver
    from ..flow import reference as ref

    n = 128 if quick else 512
    pb = FlowProblem((100.0, 100.0), (0.0, 0.0), (n, n), centerline=LINE, width=30.0, speed=1.5, circles=ROCKS)
    solver = StreamFunctionSolver(pb, device)
    info = solver.solve()
    ms = time_ms(lambda: solver.solve(), device, max(1, repeats // 3), warmup=0)
    solver.setup()
    psi0, f, mask = solver.psi.numpy().copy(), solver.f.numpy().copy(), solver.mask.numpy().copy()
    info = solver.solve()
    psi = solver.psi.numpy().copy()
    box = {}

    def reference():
        box["psi"] = ref.sor(psi0, f, mask, solver.spacing, info.omega, info.iterations)

    base_ms = time_host_ms(reference, repeats=1, warmup=0)
    err = float(np.abs(psi - box["psi"]).max() / pb.discharge)
    return {"area": "flow", "case": "stream_function", "quality": info.iterations, "quality_name": "sor_sweeps",
            "size": n * n, "resolution": f"{n}x{n}", "device": str(device), "ms": ms,
            "baseline": "numpy float64 red-black SOR", "baseline_ms": base_ms, "speedup": base_ms / ms,
            "error": err, "error_metric": "max |psi - psi_ref| / Q", "residual": info.residual,
            "converged": info.converged}


def run(device=None, repeats=10, quick=False):
    device = resolve_device(device)
    return [_advection_row(device, repeats, quick), _solver_row(device, repeats, quick)]

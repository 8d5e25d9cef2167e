"""`warpwater bench foam`: one step of the foam field (issue 21) and of the spray particles.

Rows:

* ``foam_step`` (N = 512; quick 64): :meth:`FoamField.step` on an N x N grid (0.5 m cells) over a
  breaking four-wave Gerstner sea with a 0.7 m/s current: the sources kernel (Jacobian, shore
  depth off) and the two MUSCL sweeps with decay. Baseline: the advection and decay alone in numpy
  float32 (the same scheme, vectorised; sources not evaluated), on the host. ``advect_ms``: the
  sweeps alone. Error: the field after ``ERROR_STEPS`` advection steps of a random field on a random
  velocity field against the float64 numpy run of the scheme, max |f - f_64| (f in [0, 1]).
* ``spray_step`` (P = 1e4, 1e5, 1e6 particles; quick 1e3, 1e4): :meth:`SprayParticles.step` with all P
  slots alive (flying, filled from host arrays) over the same sea: the closed-form motion and the
  re-entry test (``height_at``, Newton on the Gerstner displacement) of every slot, and emission
  from a 128 x 128 emitter grid (count, prefix sum, ring write). Baseline: the closed form and a
  flat re-entry test in numpy float64 for P particles. Error: 64 particles over 2 s (120 steps,
  drag 0.5 / s, wind) against the analytic trajectory, max |x - x_exact| [m].

* ``splat_1080p`` (P = 1e4, 1e5; quick 1e3, 1e4 at 320 x 180): the spray's cost in a rendered 1920 x
  1080 frame, the splat pass (``render/spray_splat.py``, the renderer's choice by measurement,
  docs/foam.md) of P droplets all in view against the pass with none (its full-frame composite);
  ``added_ms``. Error: 16 droplets' coverage 1 - e^-tau against numpy float64, max |alpha - alpha_64|. The
  foam field's own cost in a frame is its step (above) plus one bilinear sample per water vertex.

Timing: CPU wall time, synchronised, median. CUDA: the step recorded in a CUDA graph
(``wp.ScopedCapture``) and replayed, CUDA events (a graph replays the captured step's constants:
the same step again, as ``bench dynamic`` does); where capture fails, the eager launches (wall,
synchronised), said in ``timing``. ``ms_eager``: the eager step.

Goals (issue 21, on an H100): foam step <= 0.05 ms at 512^2, spray step <= 0.2 ms at 10^6 particles;
``goal`` is set on those rows and ``pass`` on CUDA (None elsewhere).
"""

import numpy as np
import warp as wp

from ..core import GRAVITY, resolve_device
from ..foam import FoamField, FoamSettings, SprayParticles, SpraySettings
from ..waves import GerstnerWaves, WaveSet
from .timing import goal_lines, time_host_ms, time_ms

CELL = 0.5
DT = 1.0 / 60.0
CURRENT = (0.7, 0.3)
ERROR_STEPS = 10
GOALS_MS = {("foam_step", 512): 0.05, ("spray_step", 1_000_000): 0.2}
EMIT_RESOLUTION = 128


def sea() -> GerstnerWaves:
    return GerstnerWaves(WaveSet(wavelength=[31.0, 17.0, 9.0, 5.0], amplitude=[0.8, 0.4, 0.2, 0.08],
                                 direction=[0.0, 25.0, -35.0, 60.0], steepness=[0.9, 0.9, 0.9, 0.9]), on_fold="clamp")


# -- numpy baseline / reference of the advection (warpwater.foam.field, module docstring) ---------


def _van_leer(a, b):
    p = a * b
    pos = p > 0
    return np.where(pos, 2 * p / np.where(pos, a + b, 1), 0).astype(a.dtype)


def numpy_sweep(f, u, dt_dx, axis):
    """One conservative MUSCL sweep along ``axis`` in f's dtype (every cell wet)."""
    dt = f.dtype
    f = np.moveaxis(f, axis, 0)
    u = np.moveaxis(u, axis, 0)
    n = f.shape[0]
    fp = np.pad(f, ((2, 2), (0, 0)))
    up = np.pad(u, ((1, 1), (0, 0)))
    cnt = np.full((n + 1, 1), 2, dtype=dt)
    cnt[0] = cnt[-1] = 1
    c = np.clip((up[:-1] + up[1:]) / cnt * dt.type(dt_dx), -1, 1)
    fm, f0, f1, f2 = fp[0:n + 1], fp[1:n + 2], fp[2:n + 3], fp[3:n + 4]
    half = dt.type(0.5)
    one = dt.type(1)
    face = np.where(c >= 0, f0 + half * (one - c) * _van_leer(f0 - fm, f1 - f0),
                    f1 - half * (one + c) * _van_leer(f1 - f0, f2 - f1))
    flux = c * face
    return np.moveaxis(f - (flux[1:] - flux[:-1]), 0, axis)


def numpy_advect(f, vel, dt_dx, q, step):
    axes = (0, 1) if step % 2 == 0 else (1, 0)
    for axis in axes:
        f = numpy_sweep(f, vel[..., axis], dt_dx, axis)
    return f * f.dtype.type(q)


def foam_error(n: int, device) -> float:
    """max |f - f_64| after ERROR_STEPS advection steps (module docstring)."""
    from ..foam.field import decay_factor

    rng = np.random.default_rng(n)
    s = FoamSettings(size=n * CELL, resolution=n, sea_half_life=2.0)
    field = FoamField(s, device=device)
    f0 = rng.uniform(0, 1, (n, n)).astype(np.float32)
    vel = rng.uniform(-1.0, 1.0, (n, n, 2)).astype(np.float32) * (0.9 * CELL / (2 * DT))
    field.sea.assign(wp.array(f0, dtype=float, device=device))
    field.velocity.assign(wp.array(vel, dtype=wp.vec2, device=device))
    ref = f0.astype(np.float64)
    q = decay_factor(DT, 2.0)
    for k in range(ERROR_STEPS):
        field.advect(DT)
        ref = numpy_advect(ref, vel.astype(np.float64), DT / CELL, q, k)
    return float(np.abs(field.sea.numpy() - ref).max())


def spray_error(device) -> float:
    rng = np.random.default_rng(1)
    s = SpraySettings(budget=64, rate=0.0, jet=0.0, drag=0.5, wind=(4.0, 0.0, -2.0), lifetime=100.0)
    spray = SprayParticles(s, device=device)
    x0 = (rng.uniform(-5, 5, (64, 3)) + [0, 60, 0]).astype(np.float32).astype(np.float64)
    v0 = rng.uniform(-8, 8, (64, 3)).astype(np.float32).astype(np.float64)
    spray.emit(x0, v0)
    flat = _deep()
    for k in range(1, 121):
        spray.step(DT, flat, t=k * DT)
    return float(np.abs(spray.positions.numpy() - numpy_ballistic(x0, v0, s.wind, s.drag, 120 * DT)).max())


def numpy_ballistic(x0, v0, wind, k, tau):
    g = np.array([0.0, -GRAVITY, 0.0])
    e = np.exp(-k * tau)
    phi1 = (1 - e) / k
    phi2 = (k * tau - 1 + e) / k**2
    return x0 + v0 * phi1 + np.asarray(wind) * (tau - phi1) + g * phi2


def _deep():
    from ..waves import FlatWater

    return FlatWater(level=-1e4)


# -- timing ---------------------------------------------------------------------------------------


def _timed(step, device, repeats):
    """(ms, ms_eager, timing note)."""
    eager = time_ms(step, device, repeats)
    if not device.is_cuda:
        return eager, eager, "wall, synchronised"
    from .fft_bench import time_warp_ms

    try:
        step()
        with wp.ScopedCapture(device) as capture:
            step()
        return time_warp_ms(lambda: wp.capture_launch(capture.graph), device, repeats), eager, \
            "CUDA graph (wp.ScopedCapture) replay, CUDA events"
    except Exception as exc:  # noqa: BLE001 - reported in the row
        return eager, eager, f"eager (capture failed: {type(exc).__name__})"


def _goal(row, device):
    g = GOALS_MS.get((row["case"], row["quality"]))
    if g is not None:
        row["goal"] = f"<= {g} ms on an H100"
        row["pass"] = (row["ms"] <= g) if device.is_cuda else None


def foam_row(n: int, device, repeats: int) -> dict:
    model = sea()
    s = FoamSettings(size=n * CELL, resolution=n, current=CURRENT, crest_threshold=0.5)
    field = FoamField(s, device=device)
    model.update(0.5, device)
    field.step(DT, model, t=0.5)

    ms, eager, timing = _timed(lambda: field.step(DT, model, t=0.5), device, repeats)
    advect_ms = time_ms(lambda: field.advect(DT), device, repeats)
    rng = np.random.default_rng(0)
    f = rng.uniform(0, 1, (n, n)).astype(np.float32)
    vel = np.broadcast_to(np.asarray(CURRENT, np.float32), (n, n, 2)).copy()
    base = time_host_ms(lambda: numpy_advect(f, vel, DT / CELL, 0.99, 0), max(1, min(repeats, 5)))
    row = {"area": "foam", "case": "foam_step", "quality": n, "size": n * n, "device": str(device), "ms": ms,
           "ms_eager": eager, "advect_ms": advect_ms, "timing": timing,
           "baseline": "numpy float32 advection + decay (same scheme; sources not evaluated)", "baseline_ms": base,
           "speedup": base / ms, "error": foam_error(min(n, 128), device),
           "error_metric": f"max |f - f_64| after {ERROR_STEPS} advection steps (foam_step); "
                           "max |x - x_exact| [m] over 2 s (spray_step)"}
    _goal(row, device)
    return row


def spray_row(count: int, device, repeats: int) -> dict:
    model = sea()
    size = 256.0
    s = SpraySettings(budget=count, rate=2.0, threshold=0.4, emit_size=size, emit_resolution=EMIT_RESOLUTION,
                      lifetime=1e3)
    spray = SprayParticles(s, device=device)
    rng = np.random.default_rng(count)
    pts = np.column_stack([rng.uniform(-size / 2, size / 2, count), rng.uniform(200.0, 400.0, count),
                           rng.uniform(-size / 2, size / 2, count)])
    spray.emit(pts, rng.uniform(-3, 3, (count, 3)))
    model.update(0.5, device)
    spray.step(DT, model, t=0.5)
    ms, eager, timing = _timed(lambda: spray.step(DT, model, t=0.5), device, repeats)

    x0, v0 = pts, rng.uniform(-3, 3, (count, 3))

    def baseline():
        p = numpy_ballistic(x0, v0, s.wind, s.drag, 0.5)
        return p[:, 1] >= 0.0

    base = time_host_ms(baseline, max(1, min(repeats, 5)))
    row = {"area": "foam", "case": "spray_step", "quality": count, "size": count, "device": str(device), "ms": ms,
           "ms_eager": eager, "timing": timing, "alive": spray.count(),
           "baseline": "numpy float64 closed form + flat re-entry test (spray_step)", "baseline_ms": base,
           "speedup": base / ms, "error": spray_error(device),
           "error_metric": f"max |f - f_64| after {ERROR_STEPS} advection steps (foam_step); "
                           "max |x - x_exact| [m] over 2 s (spray_step)"}
    _goal(row, device)
    return row


def splat_error(device) -> float:
    """max |alpha - alpha_64|, alpha = 1 - exp(-tau) the composited coverage, of 16 random droplets
    splatted on a 96 x 54 image vs numpy float64 (alpha, not tau: d tau / d a = 1 / (1 - a) reaches 1000
    at full coverage, where it does not change the image)."""
    from ..render.camera import make_camera
    from ..render.spray_splat import splat_droplets

    rng = np.random.default_rng(3)
    w, h = 96, 54
    cam = make_camera((0.0, 2.0, 0.0), (0.0, 0.0, -20.0), width=w, height=h)
    p = np.column_stack([rng.uniform(-4, 4, 16), rng.uniform(-1, 3, 16), rng.uniform(-25, -8, 16)])
    r = rng.uniform(0.05, 0.3, 16)
    tau = wp.zeros((h, w), dtype=float, device=device)
    inf = wp.full((h, w), np.inf, dtype=float, device=device)
    wp.launch(splat_droplets, 16, device=device, inputs=[cam, wp.array(p.astype(np.float32), dtype=wp.vec3, device=device),
                                                         wp.array(r.astype(np.float32), dtype=float, device=device), 0,
                                                         inf, inf], outputs=[tau])
    pos = np.array([cam.position[k] for k in range(3)], np.float64)
    basis = [np.array([getattr(cam, a)[k] for k in range(3)], np.float64) for a in ("right", "up", "forward")]
    fx, fy = w / (2 * cam.tan_half_fov_x), h / (2 * cam.tan_half_fov_y)
    yy, xx = np.mgrid[0:h, 0:w] + 0.5
    ref = np.zeros((h, w))
    for k in range(16):
        v = p[k] - pos
        z = v @ basis[2]
        cx, cy = v @ basis[0] / z * fx + w / 2, h / 2 - v @ basis[1] / z * fy
        rho = min(r[k] * fx / z, 24.0)
        a = np.clip(rho + 0.5 - np.hypot(xx - cx, yy - cy), 0, 1)
        ref += np.where(a > 0, -np.log(1 - np.minimum(a, 0.999)), 0.0)
    return float(np.abs(np.exp(-tau.numpy().astype(np.float64)) - np.exp(-ref)).max())


def splat_row(count: int, device, repeats: int, width: int = 1920, height: int = 1080) -> dict:
    """The spray's cost in a rendered frame: the splat pass (``render/spray_splat.py``) of ``count``
    droplets over a width x height frame (nothing nearer: every droplet is drawn), against the same
    pass's full-frame composite alone (no droplets)."""
    from ..render.camera import make_camera
    from ..render.spray_splat import SpraySplatPass

    rng = np.random.default_rng(count)
    cam = make_camera((0.0, 3.0, 0.0), (0.0, 0.0, -40.0), width=width, height=height)
    pts = np.column_stack([rng.uniform(-30, 30, count), rng.uniform(0, 6, count), rng.uniform(-80, -10, count)])
    frames = [(0.0, pts, rng.uniform(0.01, 0.04, count))]
    empty = [(0.0, np.zeros((0, 3)), np.zeros(0))]

    class _Scene:  # what the pass reads of a RenderScene
        water = None
        environment = None

        class sun:
            direction = (0.3, 0.6, -0.74)
            irradiance = (3.0, 3.0, 3.0)

    shape = (height, width)
    buffers = {"depth": wp.full(shape, np.inf, dtype=float, device=device),
               "water_depth": wp.full(shape, np.inf, dtype=float, device=device)}
    color = wp.zeros(shape, dtype=wp.vec3, device=device)
    full, bare = SpraySplatPass(frames, 24.0, device), SpraySplatPass(empty, 24.0, device)
    ms = time_ms(lambda: full.apply(None, _Scene, cam, buffers, color), device, repeats)
    base = time_ms(lambda: bare.apply(None, _Scene, cam, buffers, color), device, repeats)
    return {"area": "foam", "case": "splat_1080p", "quality": count, "size": count, "device": str(device), "ms": ms,
            "added_ms": ms - base, "timing": "wall, synchronised", "width": width, "height": height,
            "baseline": "the splat pass with no droplets (splat_1080p)", "baseline_ms": base, "speedup": base / ms,
            "error": splat_error(device), "error_metric": "max |alpha - alpha_64| of 16 droplets (splat_1080p)"}


def run(device=None, repeats: int = 10, quick: bool = False) -> list[dict]:
    device = resolve_device(device)
    grids = (64,) if quick else (256, 512)
    counts = (1_000, 10_000) if quick else (10_000, 100_000, 1_000_000)
    rows = [foam_row(n, device, repeats) for n in grids]
    rows += [spray_row(c, device, repeats) for c in counts]
    rows += [splat_row(c, device, repeats, *((320, 180) if quick else (1920, 1080))) for c in counts[:2]]
    return rows


def format_goals(rows) -> str:
    return goal_lines(rows, lambda r: f"{r['ms']:.4f} ms ({r['goal']}; {r.get('timing', '')})")


def table_section(rows) -> dict:
    """The planner table's ``foam`` section (:mod:`warpwater.bench.tables`): least-squares
    ms = c0 + c1 N^2 of the foam step and ms = c0 + c1 P of the spray step, with the largest
    measured size of each ({} without foam rows)."""
    from .tables import _fit

    foam = [r for r in rows if r.get("area") == "foam" and r["case"] == "foam_step"]
    spray = [r for r in rows if r.get("area") == "foam" and r["case"] == "spray_step"]
    out = {}
    if foam:
        c0, c1 = _fit([r["quality"] ** 2 for r in foam], [r["ms"] for r in foam])
        out["foam_step"] = {"c0_ms": c0, "ms_per_cell": c1, "max_cells": max(r["quality"] ** 2 for r in foam),
                            "error": max(r["error"] for r in foam), "rows": len(foam)}
    if spray:
        c0, c1 = _fit([r["quality"] for r in spray], [r["ms"] for r in spray])
        out["spray_step"] = {"c0_ms": c0, "ms_per_particle": c1, "max_particles": max(r["quality"] for r in spray),
                             "error": max(r["error"] for r in spray), "rows": len(spray)}
    return out

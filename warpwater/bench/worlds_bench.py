"""`warpwater bench worlds`: batched worlds (``bodies.worlds``) vs the same worlds stepped one at a time.

Case ``batched_step``, size W = 1, 64, 1024, 4096 (quick: 1, 8): W worlds of one boat each (a
4 x 0.8 x 1.6 m box of density 500, 4 x 2 x 2 = 16 buoyancy samples) on W Gerstner wind seas
(8 waves each, own seed per world; ``WorldSeas.from_wind``), started at random poses across the
water line. ``ms`` is one ``BodySolver.step(model, seas, s, s, dt=1/60, t)`` of all W worlds:
``substeps`` (the row's quality; auto-substepping, the same for every world) times {water wrench
of every sample (Newton height query of 4 + 1 Gerstner samples, tangent-plane cell cut, buoyancy,
drag), angular damping, semi-implicit Euler integration incl. the external wrench}. On CUDA the
step is recorded once in a CUDA graph and the replay is timed (fixed t), on the CPU it runs
eagerly (banded launches over every core, ``warpwater.cpu_threads``).

Baseline, in the same run: the same W worlds as W plain models, each stepped by its own
``BodySolver.step`` on its own sea (W Python calls, each with the same substeps, eager), for
W <= 64; above 64 the 64-world time scaled by W / 64 (stated in the row's ``baseline``).
Error: max |pose_batched - pose_alone| (position [m] and quaternion components) after one step
from the same start, over the worlds stepped alone (0 on the CPU: bit for bit).
"""

import numpy as np
import warp as wp

from ..bodies import BodySolver, BodySpec, build_bodies, build_worlds
from ..core import resolve_device
from ..waves.world_seas import WorldSeas
from .timing import time_ms

DT = 1.0 / 60.0
T = 2.3
BASELINE_MAX = 64
BOAT = BodySpec("box", density=500.0, half_extents=(2.0, 0.4, 0.8), samples_per_axis=(4, 2, 2), linear_drag=0.1,
                quadratic_drag=0.05)


def _start(rng, w):
    """Random poses (x, z within 20 m, y across the water line, yaw and a small tilt), at rest."""
    yaw = rng.uniform(-np.pi, np.pi, w)
    tilt = rng.uniform(-0.1, 0.1, w)
    q = np.column_stack([np.sin(tilt / 2), np.sin(yaw / 2) * np.cos(tilt / 2), np.zeros(w),
                         np.cos(yaw / 2) * np.cos(tilt / 2)])
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    pos = np.column_stack([rng.uniform(-20, 20, w), rng.uniform(-0.3, 0.3, w), rng.uniform(-20, 20, w)])
    return np.column_stack([pos, q]).astype(np.float32)


def _batched_ms(model, seas, solver, start, device, repeats):
    s = model.state()
    s.body_q.assign(start)
    solver.step(model, seas, s, s, DT, T)  # compile, anchor, caches: outside any capture
    if device.is_cuda:
        with wp.ScopedCapture(device) as capture:
            solver.step(model, seas, s, s, DT, T)
        return time_ms(lambda: wp.capture_launch(capture.graph), device, repeats), "CUDA graph replay"
    return time_ms(lambda: solver.step(model, seas, s, s, DT, T), device, repeats), "eager"


def _alone(seas, solver, start, device, count):
    """One plain model + state per world (the first ``count`` worlds)."""
    worlds = []
    for w in range(count):
        m = build_bodies([BOAT], device=device)
        s = m.state()
        s.body_q.assign(start[w:w + 1])
        worlds.append((m, seas.world(w), s))
    return worlds


def _pose_error(model, seas, solver, start, alone) -> float:
    s0, s1 = model.state(), model.state()
    s0.body_q.assign(start)
    solver.step(model, seas, s0, s1, DT, T)
    batched = s1.body_q.numpy()
    err = 0.0
    for w, (m, sea, _) in enumerate(alone):
        a0, a1 = m.state(), m.state()
        a0.body_q.assign(start[w:w + 1])
        solver.step(m, sea, a0, a1, DT, T)
        err = max(err, float(np.abs(a1.body_q.numpy()[0] - batched[w]).max()))
    return err


def run(device=None, repeats=10, quick=False):
    """Rows of the batched-worlds benchmark (see the module docstring)."""
    device = resolve_device(device)
    counts = (1, 8) if quick else (1, 64, 1024, 4096)
    rng = np.random.default_rng(0)
    solver = BodySolver(substeps=1)
    rows = []
    per_world_ms = None
    for w in counts:
        model = build_worlds([BOAT], w, device)
        seas = WorldSeas.from_wind(w, seeds=np.arange(w), wind_speed=8.0, count=8, steepness=0.6)
        start = _start(rng, w)
        substeps = solver.substeps_for(model, DT)
        ms, timing = _batched_ms(model, seas, solver, start, device, repeats)
        alone = _alone(seas, solver, start, device, min(w, BASELINE_MAX))
        if w <= BASELINE_MAX:
            def separate():
                for m, sea, s in alone:
                    solver.step(m, sea, s, s, DT, T)

            base_ms = time_ms(separate, device, max(1, repeats // 2) if w > 8 else repeats)
            per_world_ms = base_ms / w
            baseline = f"W separate BodySolver.step calls (one plain model + sea per world), eager, {substeps} substeps"
        else:
            base_ms = per_world_ms * w
            baseline = (f"W separate BodySolver.step calls, timed at W={BASELINE_MAX} and scaled by W/{BASELINE_MAX} "
                        f"(not run: bounded time), eager, {substeps} substeps")
        err = _pose_error(model, seas, solver, start, alone[:8])
        rows.append({"area": "worlds", "case": "batched_step", "quality": substeps, "quality_name": "substeps",
                     "size": w, "device": str(device), "ms": ms, "timing": timing,
                     "steps_per_s": 1e3 / ms, "world_steps_per_s": w * 1e3 / ms,
                     "baseline": baseline, "baseline_ms": base_ms, "speedup": base_ms / ms,
                     "baseline_measured": w <= BASELINE_MAX,
                     "error": err, "error_metric": "max |pose batched - pose alone| after one step, first <= 8 worlds",
                     "step": f"1 boat x 16 samples per world, Gerstner 8 waves, dt 1/60 s, {substeps} substep(s) of "
                             "{height query + wrench + damping + integration}"})
    return rows


__all__ = ["run"]

"""CPU thread scaling (:mod:`warpwater.cpu_threads`): the same frame / step at 1 thread and at N.

Rows (``area`` "threads", CPU only):

- ``raytrace``: a ray-traced 640 x 360 frame of the render bench's ocean (sine waves on a 129^2
  grid over the checkered floor), max_bounces 2, with the G-buffer pass (megakernel colour pass).
- ``render_ocean``: the render bench's ``ocean_refit`` frame at 320 x 180 (surface update and
  BVH refit, then the frame), max_bounces 2.
- ``volume_traced``: the volumetric rows' index-matched scattering sea at 320 x 180, ``volume =
  "traced"``, 16 steps (the pre-pass at the default march rows and the colour pass).
- ``bodies``: one step of 4096 boxes of 4^3 samples (262144 samples) on 8 Gerstner waves.

``baseline_ms`` is the one-thread time, ``ms`` the time at ``threads`` (default: the cores this
process may use, at least 2), ``speedup`` = ``scaling`` = baseline_ms / ms. The two are timed
alternately, ``rounds`` times, each the median of ``repeats``; the row holds the medians over the
rounds; ``best_scaling`` = min over the rounds at 1 thread / min at N (less hurt by other
processes sharing the cores, which can only slow a round down). ``cpu_ms_1`` / ``cpu_ms_n``: the
process's CPU time per call (their ratio is what banding costs in work), ``parallelism`` =
cpu_ms_n / ms: the cores the N-thread run really got (~1 when other processes hold the other
cores: then no scaling can show). ``error`` = the largest |difference| between the 1-thread and the N-thread output (the
colour buffer; the body poses and velocities): 0 when banding is exact, as it must be.
"""

import statistics
import time

import numpy as np
import warp as wp

from .. import cpu_threads
from ..core import WarpwaterError, resolve_device


def _raytrace_case(width, height, ocean_res, refit):
    from ..render import Renderer, RenderScene, RenderWater
    from .render_bench import _camera, _ocean, flat_scene

    scene = flat_scene("cpu")
    surf = _ocean("cpu", ocean_res)
    water = RenderWater(surf.mesh, surf.normals, model=surf.model, rest=surf.rest)
    ocean = RenderScene([scene.meshes[0]], water, scene.sun, scene.environment)
    cam = _camera(width, height)
    renderer = Renderer(width, height, "cpu", max_bounces=2)
    clock = {"t": 0.0}

    def frame():
        if refit:
            clock["t"] += 1.0 / 30.0
            surf.update(clock["t"])
            water.time = clock["t"]
        renderer.render(ocean, cam)

    def output():
        clock["t"] = 0.0
        frame()
        return renderer.buffers["color"].numpy().copy()

    return frame, output


def _volume_case(width, height):
    from ..render import Renderer
    from .render_bench import _camera
    from .render_volume import volume_scene

    scene = volume_scene("cpu")
    cam = _camera(width, height)
    renderer = Renderer(width, height, "cpu", volume="traced", volume_steps=16)

    def frame():
        renderer.render(scene, cam)

    def output():
        frame()
        return renderer.buffers["color"].numpy().copy()

    return frame, output


def _bodies_case(count, per_axis):
    from ..bodies import BodySolver
    from .bodies_bench import _boxes, _waves

    model, _half = _boxes(np.random.default_rng(0), count, per_axis, "cpu")
    water = dict(_waves())["gerstner"]
    solver = BodySolver(substeps=1)
    s0, s1 = model.state(), model.state()

    def frame():
        solver.step(model, water, s0, s1, 1.0 / 240.0, 2.3)

    def output():
        frame()
        return np.concatenate([s1.body_q.numpy().ravel(), s1.body_qd.numpy().ravel()])

    return frame, output


def _timed(fn, repeats):
    """(median wall ms, median process CPU ms) of ``fn()`` over ``repeats`` calls after one warm-up."""
    fn()
    walls, cpus = [], []
    for _ in range(max(1, repeats)):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        walls.append((time.perf_counter() - t0) * 1e3)
        cpus.append((time.process_time() - c0) * 1e3)
    return statistics.median(walls), statistics.median(cpus)


def cases(quick=False):
    """(name, size, factory) of the rows; ``quick``: small sizes, just large enough to split in
    two (2 x ``MIN_BAND_ELEMENTS`` pixels / samples)."""
    if quick:
        return [("raytrace", 128 * 72, lambda: _raytrace_case(128, 72, 17, False)),
                ("render_ocean", 128 * 72, lambda: _raytrace_case(128, 72, 17, True)),
                ("volume_traced", 128 * 72, lambda: _volume_case(128, 72)),
                ("bodies", 1024 * 8, lambda: _bodies_case(1024, 2))]
    return [("raytrace", 640 * 360, lambda: _raytrace_case(640, 360, 129, False)),
            ("render_ocean", 320 * 180, lambda: _raytrace_case(320, 180, 129, True)),
            ("volume_traced", 320 * 180, lambda: _volume_case(320, 180)),
            ("bodies", 4096 * 64, lambda: _bodies_case(4096, 4))]


def scaling_rows(threads=None, repeats=5, rounds=3, quick=False, names=None):
    """[(name, ms at 1 thread, ms at ``threads``, scaling)] (module docstring), the thread setting
    restored afterwards."""
    rows = run("cpu", repeats=repeats, quick=quick, threads=threads, rounds=rounds, names=names)
    return [(r["case"], r["baseline_ms"], r["ms"], r["scaling"]) for r in rows]


def run(device=None, repeats=5, quick=False, threads=None, rounds=3, names=None):
    """Rows of the thread-scaling bench (module docstring); none on a CUDA device."""
    device = resolve_device(device)
    if not device.is_cpu:
        return []
    n = max(2, cpu_threads._default_threads()) if threads is None else int(threads)
    if n < 2:
        raise WarpwaterError(f"threads must be an integer >= 2, got {threads!r}")
    old = cpu_threads._state["threads"]
    rows = []
    try:
        for name, size, factory in cases(quick):
            if names is not None and name not in names:
                continue
            cpu_threads.set_cpu_threads(1)
            frame, output = factory()
            ref = output()  # also compiles
            cpu_threads.set_cpu_threads(n)
            err = float(np.max(np.abs(output() - ref))) if ref.size else 0.0
            t1, tn, c1, cn = [], [], [], []
            for _ in range(max(1, rounds)):
                for k, t, c in ((1, t1, c1), (n, tn, cn)):
                    cpu_threads.set_cpu_threads(k)
                    wall, cpu = _timed(frame, repeats)
                    t.append(wall)
                    c.append(cpu)
            ms1, msn = statistics.median(t1), statistics.median(tn)
            rows.append({"area": "threads", "case": name, "quality": n, "quality_name": "threads", "size": size,
                         "device": "cpu", "ms": msn, "baseline": "the same work on one CPU thread",
                         "baseline_ms": ms1, "speedup": ms1 / msn, "scaling": ms1 / msn,
                         "best_scaling": min(t1) / min(tn), "threads": n,
                         "rounds_ms_1": t1, "rounds_ms_n": tn, "cpu_ms_1": statistics.median(c1),
                         "cpu_ms_n": statistics.median(cn), "parallelism": statistics.median(cn) / msn, "error": err,
                         "error_metric": "max |out(N threads) - out(1 thread)| (0: bit for bit)"})
    finally:
        cpu_threads.set_cpu_threads(old)
        wp.synchronize_device("cpu")
    return rows


__all__ = ["cases", "run", "scaling_rows"]

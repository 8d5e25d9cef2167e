"""Cost model of ``warpwater simulate --workers K`` (docs/scale-out.md, "Parallel simulate").

    python -m warpwater.bench.simulate_clips_bench [--scene usd_assets/pond_sines.usda]
        [--resolution 256] [--frames 96] [--workers 2] [--json FILE]

Measured in one run, on this machine: the serial ``simulate`` (the baseline; one process, all
cores for the banded kernels; to OUT.usda, text, and OUT.usdc, binary as the clips are), a local Ray session of 1 CPU running the job with 1 worker and one
of K CPUs running it with K workers (``ray.init`` and ``ray.shutdown`` timed apart), and from
:class:`warpwater.scene_parallel.ClipTimings` the per-frame meshing + authoring time in the
workers, the clip write per chunk, the worker start-up (scene load and surfaces, first chunk of a
worker) and the stitch (static layer, manifests, root layer, renames). Not a ``warpwater bench``
area: each case starts a Ray session (seconds).
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import shutil
import tempfile
import time


def _case(source, out, frames, workers, chunk, write):
    import ray

    from ..scene_parallel import ClipTimings, simulate_parallel

    t0 = time.perf_counter()
    ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False, logging_level=logging.ERROR)
    t_init = time.perf_counter() - t0
    tm = ClipTimings()
    t0 = time.perf_counter()
    simulate_parallel(source, out, frames=frames, workers=workers, chunk=chunk, progress=False, write=write,
                      timings=tm)
    wall = time.perf_counter() - t0
    t0 = time.perf_counter()
    ray.shutdown()
    t_stop = time.perf_counter() - t0
    written = sum(min(b, frames - 1) - a + 1 for a, b in tm.chunks)
    first = [tm.chunk_load[c] for c in range(len(tm.chunks)) if tm.chunk_load[c] > 0.05]
    return {"workers": workers, "wall_s": wall, "ray_init_s": t_init, "ray_shutdown_s": t_stop,
            "tasks_s": tm.tasks, "setup_s": tm.setup, "stitch_s": tm.stitch, "chunks": len(tm.chunks),
            "frames_meshed": written, "mesh_per_frame_ms": 1e3 * sum(tm.chunk_mesh) / max(1, written),
            "mesh_cpu_per_frame_ms": 1e3 * sum(tm.chunk_cpu) / max(1, written),
            "clip_write_per_chunk_ms": 1e3 * sum(tm.chunk_write) / max(1, len(tm.chunks)),
            "worker_load_s": max(first) if first else 0.0,
            "clip_bytes": sum(os.path.getsize(os.path.join(os.path.splitext(out)[0] + ".clips", n))
                              for n in os.listdir(os.path.splitext(out)[0] + ".clips"))}


def run(scene: str, resolution: int, frames: int, workers: int, write=None, chunk=None) -> dict:
    import warpwater as ww

    from ..scene_parallel import SceneSource

    source = SceneSource(os.path.abspath(scene), resolution=resolution)
    tmp = tempfile.mkdtemp(prefix="ww-clips-bench-")
    try:
        loaded = source.load()
        ww.simulate(loaded, os.path.join(tmp, "warm.usda"), frames=2, progress=False, write=write)  # kernels loaded
        t0 = time.perf_counter()
        loaded = source.load()
        t_load = time.perf_counter() - t0
        t0 = time.perf_counter()
        ww.simulate(loaded, os.path.join(tmp, "serial.usda"), frames=frames, progress=False, write=write)
        serial = time.perf_counter() - t0
        t0 = time.perf_counter()
        ww.simulate(source.load(), os.path.join(tmp, "serial.usdc"), frames=frames, progress=False, write=write)
        serial_usdc = time.perf_counter() - t0
        one = _case(source, os.path.join(tmp, "one.usda"), frames, 1, chunk, write)
        many = _case(source, os.path.join(tmp, "many.usda"), frames, workers, chunk, write)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return {"scene": os.path.basename(scene), "resolution": resolution, "frames": frames, "cores": cores,
            "load_average": os.getloadavg()[0] if hasattr(os, "getloadavg") else None,
            "serial_s": serial, "serial_per_frame_ms": 1e3 * serial / frames, "scene_load_s": t_load,
            "serial_usdc_s": serial_usdc, "serial_usdc_per_frame_ms": 1e3 * serial_usdc / frames,
            "one_worker": one, "k_workers": many,
            "speedup_k_vs_1": one["tasks_s"] / many["tasks_s"],
            "efficiency": one["tasks_s"] / many["tasks_s"] / workers,
            "speedup_k_vs_serial_wall": serial / many["wall_s"],
            "speedup_k_vs_serial_usdc_wall": serial_usdc / many["wall_s"]}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m warpwater.bench.simulate_clips_bench", description=__doc__.split("\n")[0])
    p.add_argument("--scene", default=os.path.join(os.path.dirname(__file__), "..", "..", "usd_assets",
                                                   "pond_sines.usda"))
    p.add_argument("--resolution", type=int, default=256)
    p.add_argument("--frames", type=int, default=96)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--chunk", type=int, default=None)
    p.add_argument("--write", default=None)
    p.add_argument("--json", default=None)
    args = p.parse_args(argv)
    result = run(args.scene, args.resolution, args.frames, args.workers, args.write, args.chunk)
    text = json.dumps(result, indent=1)
    print(text)
    if args.json:
        from ..core import write_atomic

        def writer(tmp):
            with open(tmp, "w", encoding="utf-8") as f:
                f.write(text + "\n")

        write_atomic(args.json, writer, "--json")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

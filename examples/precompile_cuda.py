"""Compile warpwater's CUDA kernels ahead of time, on a machine without a GPU.

Warp compiles each kernel module the first time it is launched on a device (NVRTC, plus
cuFFTDx for the tile FFT: ~10 s per FFT configuration). On a GPU machine with little time
(a CI runner, a short lease) that compile time can exceed the run itself. This script builds
the modules that warpwater's scenes, benchmarks and tests launch, for one CUDA architecture,
into a directory laid out like Warp's kernel cache:

    python examples/precompile_cuda.py --arch 90 --out kcache        # H100 / H200 = sm_90

On the GPU machine, copy the module folders into its kernel cache and select CUBIN output
(Warp picks PTX when the driver is newer than its NVRTC; the cached artifacts are CUBINs):

    mkdir -p ~/.cache/warp/<warp version> && cp -r kcache/* ~/.cache/warp/<warp version>/
    python -c "import warp; warp.config.cuda_output = 'cubin'; ..."

A module's cache folder is named by a hash of its source and options, so an artifact is only
picked up by the same warpwater source and Warp version; anything missing simply compiles
on first use as usual. The per-block-size compile goes through Warp's internal
``Module._compile`` (written against Warp 1.19; ``wp.compile_aot_module`` has no block size).
"""

import argparse
import concurrent.futures
import importlib
import logging
import os
import pkgutil
import sys
import time
import types
from pathlib import Path

import warp as wp

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))

import warpwater  # noqa: E402
from warpwater.waves import fft  # noqa: E402

FFT_SIZES = (64, 128, 256, 512, 1024)
ROWS = (1, 2, 4, 8)
TUNE_EPT = (4, 8, 16)
"""Elements per thread swept by ``warpwater.bench.fft_bench --tune`` (block_dim = n / ept)."""


def import_all() -> None:
    """Import every warpwater submodule: their module-level kernels register with Warp."""
    for info in pkgutil.walk_packages(warpwater.__path__, "warpwater."):
        if info.name.endswith("__main__"):
            continue
        importlib.import_module(info.name)


def wave_models(assets: Path) -> list:
    """The wave models of the default scene and of every stage in ``assets``."""
    from warpwater.scene import default_scene, load_scene
    from warpwater.waves.flat import FlatWater

    models = [FlatWater()]
    scenes = [default_scene()]
    for path in sorted(assets.glob("*.usda")):
        try:
            scenes.append(load_scene(path))
        except Exception as exc:  # a scene needing what this machine lacks: skip it, say so
            print(f"skip {path.name}: {exc}")
    for scene in scenes:
        for body in scene.water:
            if body.model is None:
                continue
            models.append(body.model)
            models.extend(getattr(body.model, "layers", []))
    return models


TUNED_BLOCK_KERNELS = ("wavefront_", "ssr_kernel", "render_buffers")
TUNED_BLOCK_DIMS = (64, 128, 512)
TUNED_MAX_REGISTERS = (96, 88, 80, 64)


def instantiate_factories(models) -> list[tuple[wp.Kernel, int]]:
    """Build the per-model kernels (meshing, evaluation, rendering, buoyancy, height queries);
    return the (kernel, block_dim) launches that use neither the default block size nor a
    swept one (the buffers pass: register-capped, BUFFERS_BLOCK_DIM threads)."""
    from warpwater.bodies.buoyancy import water_wrench_kernel
    from warpwater.bodies.water_query import query_water_kernel
    from warpwater.render.render_passes import render_kernels
    from warpwater.surface.surface import displace_surface_kernel
    from warpwater.waves.base import eval_points_kernel, min_jacobian_kernel

    from warpwater.core import with_max_registers
    from warpwater.render.raytrace import BUFFERS_BLOCK_DIM, BUFFERS_MAX_REGISTERS
    from warpwater.render.wavefront import wavefront_shade, wavefront_trace
    from warpwater.render.ssr import ssr_kernel

    tuned = [wavefront_trace, wavefront_shade, ssr_kernel, render_kernels(None, None).wavefront_water]
    launches = []
    seen = set()
    for m in models:
        key = (m.Params, m.sample)
        if key in seen:
            continue
        seen.add(key)
        for factory in (eval_points_kernel, min_jacobian_kernel, render_kernels, water_wrench_kernel,
                        query_water_kernel, displace_surface_kernel):
            factory(m.Params, m.sample)
        tuned.append(render_kernels(m.Params, m.sample).wavefront_water)
        launches.append((with_max_registers(render_kernels(m.Params, m.sample).buffers, BUFFERS_MAX_REGISTERS),
                         BUFFERS_BLOCK_DIM))
        if type(m).__name__ == "SineWaves":  # the GPU sweep's ocean: its buffers pass is swept too
            tuned.append(render_kernels(m.Params, m.sample).buffers)
    from warpwater.bodies.buoyancy import hull_vertex_kernel
    from warpwater.waves.world_seas import ROW_TYPES, eval_worlds_kernel, world_types

    for cls in ROW_TYPES:  # batched worlds (bodies.worlds): the world-aware wrench, hull and sample kernels
        world = world_types(cls)[0]
        water_wrench_kernel(cls.Params, cls.sample, world)
        hull_vertex_kernel(cls.Params, cls.sample, world)
        eval_worlds_kernel(cls)
    for k in tuned:  # the register caps the GPU sweep tries
        for r in TUNED_MAX_REGISTERS:
            with_max_registers(k, r)
    with_max_registers(ssr_kernel, None, fast_math=True)  # the sweep's fast-math variant
    return launches


def fft_variants(sm_count: int) -> list[tuple[wp.Kernel, int]]:
    """(kernel, block_dim) of every tile-FFT pass the default plans and the tuning sweep use."""
    fake = types.SimpleNamespace(is_cuda=True, sm_count=sm_count)
    out = []
    fft.stockham_pass_kernel(fft.STOCKHAM_ROWS_GPU)  # one kernel for every n
    for n in FFT_SIZES:
        default_bd = fft.tile_config(n, 1, fake)[1]
        for rows in ROWS:
            for inverse in (True, False):
                bds = {default_bd}
                if inverse:
                    bds |= {n // e for e in TUNE_EPT}
                for bd in sorted(bds):
                    out.append((fft.tile_pass_kernel(n, rows, inverse), bd))
    return out


def compile_module(module, block_dim: int, arch: int, out: Path) -> tuple[str, float, str | None]:
    """Compile one module variant to ``out/<module id>/<module id>.sm<arch>.cubin``."""
    t0 = time.perf_counter()
    try:
        module.get_module_hash(block_dim)
        options = module.resolved_options[block_dim]
        ident = module.get_module_identifier(block_dim=block_dim)
        module._compile(None, output_dir=str(out / ident), output_arch=arch, use_ptx=False, options=options)
        return ident, time.perf_counter() - t0, None
    except Exception as exc:  # report every failure, keep going
        return module.name, time.perf_counter() - t0, f"{type(exc).__name__}: {str(exc)[:400]}"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--arch", type=int, default=90, help="CUDA compute capability, e.g. 90 for H100/H200")
    parser.add_argument("--out", type=Path, required=True, help="output folder (Warp kernel-cache layout)")
    parser.add_argument("--sm-count", type=int, default=132, help="SMs of the target GPU (tile FFT config)")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--assets", type=Path, default=ROOT / "usd_assets")
    parser.add_argument("--incremental", action="store_true",
                        help="keep module folders already in --out, compile only new ones, drop stale ones")
    args = parser.parse_args(argv)

    wp.config.log_level = logging.WARNING
    wp.init()
    import_all()
    launches = instantiate_factories(wave_models(args.assets))
    tile = fft_variants(args.sm_count)
    tile_modules = {k.module for k, _ in tile}
    from warp._src.context import user_modules

    jobs = [(m, 256) for m in list(user_modules.values())
            if m.kernels and m not in tile_modules and not all(k.is_generic for k in m.kernels.values())]
    jobs += [(k.module, bd) for k, bd in tile]
    # kernels whose block size the GPU sweep (examples/gpu_sweep.py) varies
    tuned = [m for m, _ in jobs if any(t in k.key for t in TUNED_BLOCK_KERNELS for k in m.kernels.values())]
    jobs += [(m, bd) for m in tuned for bd in TUNED_BLOCK_DIMS]
    jobs = list(dict.fromkeys(jobs + [(k.module, bd) for k, bd in launches]))
    args.out.mkdir(parents=True, exist_ok=True)
    if args.incremental:
        import shutil

        wanted = {}
        for m, bd in jobs:
            m.get_module_hash(bd)
            wanted[m.get_module_identifier(block_dim=bd)] = (m, bd)
        for d in args.out.iterdir():
            if d.is_dir() and d.name not in wanted:
                shutil.rmtree(d)
        jobs = [job for ident, job in wanted.items() if not (args.out / ident).is_dir()]
    print(f"compiling {len(jobs)} module variants for sm_{args.arch} with {args.workers} workers -> {args.out}")
    t0 = time.perf_counter()
    failures = 0
    with concurrent.futures.ThreadPoolExecutor(args.workers) as pool:
        futures = [pool.submit(compile_module, m, bd, args.arch, args.out) for m, bd in jobs]
        for f in concurrent.futures.as_completed(futures):
            name, sec, err = f.result()
            if err:
                failures += 1
                print(f"FAILED {name}: {err}")
            elif sec > 5:
                print(f"{sec:6.1f} s {name}")
    print(f"done in {time.perf_counter() - t0:.0f} s, {failures} failures")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())

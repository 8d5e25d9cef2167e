"""Launch-configuration sweep for the GPU render passes, one call: the ray-traced ocean frame of
`warpwater bench render` (0.5M-triangle sine ocean refit per frame, colour pass only) under both
colour-pass schedules and several CUDA block sizes and register caps, the same frame with the
buffers (G-buffer) pass at several launches, and the SSR pass at several launches and variants;
each timed wall-clock (device-synchronised) and replayed from a CUDA graph, with a per-kernel
breakdown (CUDA events, ``wp.timing_begin``) and the image difference to the first config.

    python examples/gpu_sweep.py --device cuda:0 --width 1920 --height 1080 --json sweep.json [--only ssr]
"""

import argparse
import dataclasses
import json
import logging

import numpy as np
import warp as wp

from warpwater.bench.render_bench import _camera, _ocean, flat_scene, graph_ms, reflection_scene
from warpwater.bench.timing import time_ms
from warpwater.render import Renderer, RenderScene, RenderWater
from warpwater.render import raytrace, ssr
from warpwater.render.hybrid import ReflectionPass

BLOCK_DIMS = (256, 128, 64)
MAX_REGISTERS = (None, 96, 80, 64)


def kernel_breakdown(fn, device) -> list[tuple[str, float]]:
    """(kernel name, ms) summed per kernel over one call of ``fn`` (CUDA events); [] where
    Warp's timing is unavailable."""
    fn()
    wp.synchronize_device(device)
    try:
        wp.timing_begin(cuda_filter=wp.TIMING_KERNEL)
        fn()
        wp.synchronize_device(device)
        results = wp.timing_end()
    except Exception as exc:  # keep the sweep going
        print(f"    (no kernel timing: {exc})")
        return []
    total: dict[str, float] = {}
    for r in results:
        name = r.name.split("(")[0].replace("forward kernel ", "")
        total[name] = total.get(name, 0.0) + r.elapsed
    return sorted(total.items(), key=lambda kv: -kv[1])


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--device", default="cuda:0")
    p.add_argument("--width", type=int, default=1920)
    p.add_argument("--height", type=int, default=1080)
    p.add_argument("--repeats", type=int, default=20)
    p.add_argument("--json", default=None)
    p.add_argument("--only", choices=("ocean", "buffers", "ssr"), default=None, help="sweep one part only")
    args = p.parse_args(argv)
    wp.config.log_level = logging.WARNING
    wp.init()
    dev = wp.get_device(args.device)
    w, h, n = args.width, args.height, args.repeats
    rows = []
    wavefront_tile = raytrace.WAVEFRONT_TILE
    defaults = ((raytrace.WAVEFRONT_BLOCK_DIM, raytrace.WAVEFRONT_MAX_REGISTERS),
                (ssr.SSR_BLOCK_DIM, ssr.SSR_MAX_REGISTERS))
    print(f"device {dev} ({dev.name}), {w} x {h}", flush=True)

    # ray-traced ocean frame (colour only, max_bounces 1), surface displaced and refit per frame
    base = flat_scene(dev)
    surf = _ocean(dev, 513)
    water = RenderWater(surf.mesh, surf.normals, model=surf.model, rest=surf.rest)
    ocean = RenderScene([base.meshes[0]], water, base.sun, base.environment)
    cam = _camera(w, h)
    clock = {"t": 0.0}
    ref = None
    configs = [("megakernel", 256, None, (1, 1))] + [("wavefront", bd, None, (1, 1)) for bd in BLOCK_DIMS]
    configs += [("wavefront", bd, r, (1, 1)) for bd in (128, 64) for r in MAX_REGISTERS[1:]]
    # camera rays in pixel tiles (their hits queue in that order) at the default launch
    configs += [("wavefront", *defaults[0], tile) for tile in ((8, 8), (4, 16), (2, 32), (16, 16))]
    if args.only in ("ssr", "buffers"):
        configs = []
    for schedule, bd, regs, tile in configs:
        raytrace.WAVEFRONT_BLOCK_DIM = bd
        raytrace.WAVEFRONT_MAX_REGISTERS = regs
        raytrace.WAVEFRONT_TILE = tile
        r = Renderer(w, h, dev, max_bounces=1, schedule=schedule)

        def frame(r=r):
            clock["t"] += 1.0 / 30.0
            surf.update(clock["t"])
            water.time = clock["t"]
            r.render(ocean, cam, buffers=False)

        ms = time_ms(frame, dev, n)
        g = graph_ms(frame, dev, n)
        clock["t"] = 1.0
        surf.update(clock["t"])
        water.time = clock["t"]
        img = r.render(ocean, cam, buffers=False)["color"].numpy().astype(np.float64)
        if ref is None:
            ref = img
        diff = float(np.abs(img - ref).max() / ref.mean())
        parts = kernel_breakdown(frame, dev)
        rows.append({"case": "ocean_color", "schedule": schedule, "block_dim": bd, "max_registers": regs, "tile": tile,
                     "ms": ms, "graph_ms": g,
                     "max_rel_diff_vs_megakernel": diff, "kernels": parts,
                     "overflow": r.queue_overflow()})
        print(f"ocean frame {schedule:10s} block {bd:3d} regs {regs!s:4s} tile {tile}: {ms:7.3f} ms wall, {g:7.3f} ms graph, "
              f"diff {diff:.1e}", flush=True)
        for name, t in parts[:8]:
            print(f"    {t:7.3f} ms  {name}")
    raytrace.WAVEFRONT_BLOCK_DIM, raytrace.WAVEFRONT_MAX_REGISTERS = defaults[0]
    raytrace.WAVEFRONT_TILE = wavefront_tile

    # the same frame with the buffers (G-buffer) pass, as the screen-space passes need it
    buffer_defaults = (raytrace.BUFFERS_BLOCK_DIM, raytrace.BUFFERS_MAX_REGISTERS, raytrace.BUFFERS_TILE)
    buffer_configs = [(1024, 64, (1, 1)), (256, None, (1, 1)), (256, 96, (1, 1)), (512, 64, (1, 1)),
                      (1024, 64, (32, 32)), (1024, 64, (8, 128)), (1024, 64, (4, 8)), (256, 96, (16, 16))]
    if args.only in ("ssr", "ocean"):
        buffer_configs = []
    r = Renderer(w, h, dev, max_bounces=1)
    first = None
    for bd, regs, tile in buffer_configs:
        raytrace.BUFFERS_BLOCK_DIM, raytrace.BUFFERS_MAX_REGISTERS, raytrace.BUFFERS_TILE = bd, regs, tile

        def frame_buffers(r=r):
            clock["t"] += 1.0 / 30.0
            surf.update(clock["t"])
            water.time = clock["t"]
            r.render(ocean, cam)

        ms = time_ms(frame_buffers, dev, n)
        g = graph_ms(frame_buffers, dev, n)
        clock["t"] = 1.0
        surf.update(clock["t"])
        water.time = clock["t"]
        out = r.render(ocean, cam)
        img = np.concatenate([out[k].numpy().reshape(h, w, -1) for k in ("scene_color", "water_normal", "depth")], -1)
        img = np.where(np.isfinite(img), img, 0.0)
        if first is None:
            first = img
        parts = kernel_breakdown(frame_buffers, dev)
        rows.append({"case": "ocean_buffers", "block_dim": bd, "max_registers": regs, "tile": tile, "ms": ms,
                     "graph_ms": g,
                     "max_abs_diff_vs_first": float(np.abs(img - first).max()), "kernels": parts})
        print(f"ocean frame + buffers block {bd:4d} regs {regs!s:4s} tile {tile}: {ms:7.3f} ms wall, {g:7.3f} ms graph",
              flush=True)
        for name, t in parts[:4]:
            print(f"    {t:7.3f} ms  {name}")
    raytrace.BUFFERS_BLOCK_DIM, raytrace.BUFFERS_MAX_REGISTERS, raytrace.BUFFERS_TILE = buffer_defaults

    # SSR pass of the reflection scene (flat water, box ahead), sky-cubemap fallback
    _base, scene, rcam = reflection_scene(dev, w, h)
    renderer = Renderer(w, h, dev, max_bounces=2)
    b = renderer.render(scene, rcam)
    rp = ReflectionPass("ssr")
    probe = rp._probe(scene)
    first = None
    # (block, register cap, fallback, settings, variant): launches, then variants at the default launch
    ssr_configs = [(bd, None, probe, rp.ssr, "") for bd in BLOCK_DIMS]
    ssr_configs += [(64, r, probe, rp.ssr, "") for r in (96, 88, 80)]
    ssr_configs += [(*defaults[1], None, rp.ssr, "no fallback lookup"),
                    (*defaults[1], probe, dataclasses.replace(rp.ssr, max_steps=8), "reach and budget 8"),
                    (*defaults[1], probe, dataclasses.replace(rp.ssr, max_iterations=1 << 20), "no step budget"),
                    (*defaults[1], probe, dataclasses.replace(rp.ssr, max_iterations=48), "budget 48 cells"),
                    (*defaults[1], probe, rp.ssr, "pyramid to 1 x 1"),
                    (*defaults[1], probe, rp.ssr, "tiles 16 x 2"),
                    (*defaults[1], probe, rp.ssr, "tiles 8 x 4"),
                    (*defaults[1], probe, rp.ssr, "fast math")]
    if args.only in ("ocean", "buffers"):
        ssr_configs = []
    top_level = ssr.hiz_top_level
    for bd, regs, fb, settings, variant in ssr_configs:
        ssr.SSR_BLOCK_DIM = bd
        ssr.SSR_MAX_REGISTERS = regs
        ssr.SSR_TILE_ROWS = {"tiles 16 x 2": 2, "tiles 8 x 4": 4}.get(variant, 1)
        ssr.SSR_FAST_MATH = variant == "fast math"
        ssr.hiz_top_level = (lambda s, shape: 99) if variant == "pyramid to 1 x 1" else top_level
        state = {}

        def run(state=state, fb=fb, settings=settings):
            state["out"] = ssr.screen_space_reflections(b, rcam, fb, settings, dev, out=state.get("out"))

        ms = time_ms(run, dev, n)
        g = graph_ms(run, dev, n)
        refl = state["out"]["reflection"].numpy()
        status = state["out"]["status"].numpy()
        counts = {int(k): int(v) for k, v in zip(*np.unique(status, return_counts=True))}
        if first is None:
            first = refl
        parts = kernel_breakdown(run, dev)
        fallback = "sky cubemap" if fb is not None else "none"
        same = fb is not None and settings.max_steps == rp.ssr.max_steps
        rows.append({"case": "ssr", "variant": variant, "block_dim": bd, "max_registers": regs, "fallback": fallback,
                     "max_steps": settings.max_steps, "max_iterations": settings.max_iterations, "ms": ms, "graph_ms": g,
                     "status_counts": counts, "hiz_levels": state["out"]["hiz"].levels,
                     "max_abs_diff_vs_first": float(np.abs(refl - first).max()) if same else None, "kernels": parts})
        print(f"ssr block {bd:3d} regs {regs!s:4s} {variant or 'default':20s}: {ms:7.3f} ms wall, "
              f"{g:7.3f} ms graph, status {counts}", flush=True)
        for name, t in parts[:4]:
            print(f"    {t:7.3f} ms  {name}")
    ssr.SSR_BLOCK_DIM, ssr.SSR_MAX_REGISTERS = defaults[1]
    ssr.SSR_TILE_ROWS, ssr.SSR_FAST_MATH, ssr.hiz_top_level = 1, False, top_level
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"device": dev.name, "width": w, "height": h, "rows": rows}, f, indent=1)


if __name__ == "__main__":
    main()

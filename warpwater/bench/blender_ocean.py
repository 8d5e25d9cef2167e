"""Blender's side of ``warpwater bench --peer blender``: the Ocean modifier timed inside bpy.

Run by the interpreter that has ``bpy`` (Blender as a Python module, e.g. bpy 4.5 on Python
3.11), not by warpwater's: this file imports only ``bpy`` and the standard library, so it runs
as a plain script (``python blender_ocean.py frames ...``) in a venv without warp. It prints one
JSON object on its last line of stdout.

The scene: a plane with an Ocean modifier in ``GENERATE`` mode, which builds its own grid of
(R^2 + 1)^2 vertices over ``spatial_size`` metres and reads every vertex from the FFT texel under
it (Blender's FFT grid is R^2 x R^2 for the modifier's resolution R: R = 16 -> 256^2, R = 32 ->
1024^2). Spectrum JONSWAP (wind [m/s], fetch [km]), choppiness as given. ``outputs``:
``displacement`` (normals and foam off) or ``full`` (normals on, foam on and written to the mesh
as the colour attribute ``foam``).

Commands:
    frames: evaluate ``--frames`` frames (the modifier's time advanced by 1/fps each, one
        depsgraph update per frame, which re-runs the modifier) after one warm-up frame;
        reports each frame's wall time [ms].
    job: the same scene with its time keyframed over ``--frames`` frames, exported with
        ``bpy.ops.wm.usd_export`` (Blender's defaults, animation on) to ``--out``.
"""

import argparse
import json
import time


def build_ocean(n: int, size: float, outputs: str = "full", wind: float = 10.0, fetch_km: float = 100.0,
                choppiness: float = 1.0, seed: int = 0):
    """A fresh scene with one plane carrying an Ocean modifier on an ``n`` x ``n`` FFT grid
    (``n`` = R^2 for an integer R) over ``size`` metres; returns (object, modifier)."""
    import bpy

    res = round(n ** 0.5)
    if res * res != n or not 4 <= res <= 64:
        raise ValueError(f"n must be R^2 for an integer R in [4, 64] (Blender's FFT grid is R^2 per side), got {n}")
    if outputs not in ("displacement", "full"):
        raise ValueError(f"outputs must be 'displacement' or 'full', got {outputs!r}")
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.mesh.primitive_plane_add(size=2.0)
    ob = bpy.context.active_object
    mod = ob.modifiers.new("Ocean", "OCEAN")
    mod.geometry_mode = "GENERATE"
    mod.resolution = res
    mod.viewport_resolution = res  # bpy evaluates the viewport depsgraph
    mod.spatial_size = int(round(size))
    mod.size = 1.0
    mod.spectrum = "JONSWAP"
    mod.wind_velocity = wind
    mod.fetch_jonswap = fetch_km
    mod.choppiness = choppiness
    mod.random_seed = seed
    full = outputs == "full"
    mod.use_normals = full
    mod.use_foam = full
    if full:
        mod.foam_layer_name = "foam"
    return ob, mod


def time_frames(ob, mod, frames: int, fps: float = 24.0, t0: float = 1.0) -> dict:
    """Wall time [ms] of each of ``frames`` modifier evaluations after one warm-up (the first
    evaluation, which also allocates the ocean, is reported apart)."""
    import bpy

    dg = bpy.context.evaluated_depsgraph_get()
    start = time.perf_counter()
    mod.time = t0
    dg.update()
    first_ms = (time.perf_counter() - start) * 1e3
    mesh = ob.evaluated_get(dg).data
    info = {"vertices": len(mesh.vertices), "attributes": sorted(a.name for a in mesh.attributes
                                                                 if not a.name.startswith("."))}
    samples = []
    for f in range(frames):
        start = time.perf_counter()
        mod.time = t0 + (f + 1) / fps
        dg.update()
        samples.append((time.perf_counter() - start) * 1e3)
    return {"first_ms": first_ms, "ms": samples, **info}


def export_job(ob, mod, out: str, frames: int, fps: float = 24.0) -> dict:
    """Keyframe the modifier's time over frames 1..``frames`` (linear, t = (f - 1) / fps) and
    write them with Blender's default USD export (animation on); returns the export's wall time."""
    import bpy

    scene = bpy.context.scene
    scene.render.fps = int(round(fps))
    scene.frame_start, scene.frame_end = 1, frames
    mod.time = 0.0
    mod.keyframe_insert("time", frame=1)
    mod.time = (frames - 1) / fps
    mod.keyframe_insert("time", frame=frames)
    action = ob.animation_data.action
    for fc in getattr(action, "fcurves", ()):  # 4.4+ layered actions keep them on slots
        for k in fc.keyframe_points:
            k.interpolation = "LINEAR"
    start = time.perf_counter()
    result = bpy.ops.wm.usd_export(filepath=out, export_animation=True)
    return {"export_s": time.perf_counter() - start, "result": sorted(result)}


def main(argv=None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("command", choices=("frames", "job"))
    p.add_argument("--n", type=int, default=256, help="FFT grid per side (R^2)")
    p.add_argument("--size", type=float, default=256.0, help="spatial size [m]")
    p.add_argument("--outputs", default="full", choices=("displacement", "full"))
    p.add_argument("--frames", type=int, default=10)
    p.add_argument("--fps", type=float, default=24.0)
    p.add_argument("--wind", type=float, default=10.0)
    p.add_argument("--fetch-km", type=float, default=100.0)
    p.add_argument("--choppiness", type=float, default=1.0)
    p.add_argument("--out", default=None, help="USD file of the job")
    args = p.parse_args(argv)
    import bpy

    ob, mod = build_ocean(args.n, args.size, args.outputs, args.wind, args.fetch_km, args.choppiness)
    res = {"bpy": bpy.app.version_string, "n": args.n, "outputs": args.outputs}
    if args.command == "frames":
        res.update(time_frames(ob, mod, args.frames, args.fps))
    else:
        if not args.out:
            p.error("job needs --out")
        res.update(export_job(ob, mod, args.out, args.frames, args.fps))
    print(json.dumps(res))
    return res


if __name__ == "__main__":
    main()

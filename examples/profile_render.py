"""Where a ray-traced ocean frame spends its time: the `warpwater bench render` ocean scene
(a 513^2-vertex, 0.5M-triangle sine ocean over a checker floor) timed part by part, and with
one feature switched off at a time.

    python examples/profile_render.py --device cuda:0 --width 1920 --height 1080
"""

import argparse
import logging

import warp as wp

from warpwater.bench.render_bench import _camera, _ocean, flat_scene, primary_rays
from warpwater.bench.timing import time_ms
from warpwater.render import Renderer, RenderScene, RenderWater
from warpwater.render.camera import Camera, camera_ray


@wp.kernel
def secondary_rays(cam: Camera, water: wp.uint64, floor: wp.uint64, mode: int, out: wp.array2d(dtype=float)):
    """Bare BVH cost of one secondary ray per pixel: from the primary water hit, the mirror
    reflection (mode 0) or the Snell refraction (mode 1, n = 1.33) by the face normal, traced
    against the water and the floor (no shading)."""
    i, j = wp.tid()
    o, d = camera_ray(cam, i, j)
    t = float(0.0)
    q = wp.mesh_query_ray(water, o, d, 1.0e6)
    if q.result:
        p = o + d * q.t
        n = q.normal
        if wp.dot(n, d) > 0.0:
            n = -n
        r = d - 2.0 * wp.dot(d, n) * n
        side = n
        if mode == 1:
            c = -wp.dot(d, n)
            eta = 1.0 / 1.33
            k = 1.0 - eta * eta * (1.0 - c * c)
            r = eta * d + (eta * c - wp.sqrt(wp.max(k, 0.0))) * n
            side = -n
        o2 = p + side * 1.0e-4
        tmax = float(1.0e6)
        q2 = wp.mesh_query_ray(water, o2, r, tmax)
        if q2.result:
            tmax = q2.t
        q3 = wp.mesh_query_ray(floor, o2, r, tmax)
        if q3.result:
            tmax = q3.t
        t = tmax
    out[i, j] = t


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--device", default=None)
    p.add_argument("--width", type=int, default=320)
    p.add_argument("--height", type=int, default=180)
    p.add_argument("--resolution", type=int, default=513, help="ocean grid vertices per side")
    p.add_argument("--repeats", type=int, default=10)
    args = p.parse_args(argv)
    wp.config.log_level = logging.WARNING
    wp.init()
    dev = wp.get_device(args.device)
    w, h = args.width, args.height
    base = flat_scene(dev)
    surf = _ocean(dev, args.resolution)
    water = RenderWater(surf.mesh, surf.normals, model=surf.model, rest=surf.rest)
    scene = RenderScene([base.meshes[0]], water, base.sun, base.environment)
    cam = _camera(w, h)
    print(f"device {dev} ({dev.name}), {w} x {h}, ocean {surf.face_count} triangles")

    def report(name, fn):
        print(f"{name:44s} {time_ms(fn, dev, args.repeats):9.3f} ms", flush=True)

    clock = {"t": 0.0}

    def update():
        clock["t"] += 1.0 / 30.0
        surf.update(clock["t"])

    report("surface update (displace + refit)", update)
    depth = wp.zeros((h, w), dtype=float, device=dev)
    report("floor: primary rays, water + floor BVH", lambda: wp.launch(
        primary_rays, dim=(h, w), inputs=[cam, surf.mesh.id, base.meshes[0].mesh.id, depth], device=dev))
    report("bare reflection rays from the water hit", lambda: wp.launch(
        secondary_rays, dim=(h, w), inputs=[cam, surf.mesh.id, base.meshes[0].mesh.id, 0, depth], device=dev))
    report("bare refraction rays from the water hit", lambda: wp.launch(
        secondary_rays, dim=(h, w), inputs=[cam, surf.mesh.id, base.meshes[0].mesh.id, 1, depth], device=dev))
    variants = [("full (max_bounces=1)", {}), ("max_bounces=0", {"max_bounces": 0}),
                ("no shadows", {"shadows": False}), ("no reflection", {"reflection": False}),
                ("no refraction", {"refraction": False}), ("mesh normals (wave_normals off)", {"wave_normals": False}),
                ("wave_refine=0", {"wave_refine": 0}),
                ("no reflection, refraction, shadows", {"reflection": False, "refraction": False, "shadows": False})]
    for name, kw in variants:
        r = Renderer(w, h, dev, **({"max_bounces": 1} | kw))
        report(f"render: {name}", lambda r=r: r.render(scene, cam))
    r = Renderer(w, h, dev, max_bounces=1)
    report("render: colour only (buffers=False)", lambda: r.render(scene, cam, buffers=False))


if __name__ == "__main__":
    main()

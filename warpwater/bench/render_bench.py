"""`warpwater bench render`: ms per ray-traced frame vs a float64 numpy reference of the same scene.

Scene ("flat"): a checkerboard floor 1.5 m under a flat water plane (one quad), a constant
sky and a sun behind the camera (its GGX lobe, shadow rays and the refracted sun on the floor
are all traced). The camera looks down 32 deg so every pixel sees the water. Each row renders
it at one size and bounce limit on the device:

* ``ms``: median time of one frame (buffers pass + colour pass), device-synchronised;
* ``baseline`` / ``baseline_ms``: the **numpy float64 analytic image** of the same scene in
  the same run (ray-plane intersections, exact Fresnel, Snell, GGX sun lobe, Beer-Lambert
  along the refracted path, refracted sun and ambient on the floor; no BVH, so it computes
  less than the renderer: the speed-up is conservative);
* ``error``: max |L - L_ref| / mean(L_ref) over the pixels (all channels), leaving out pixels
  whose refracted floor point lies within 1 mm of a checker edge (float32 rays can land on
  either side). With ``max_bounces >= 1`` the renderer traces exactly the paths of the
  reference, so the error is float32 rounding; ``max_bounces = 0`` estimates the refracted
  branch by the in-scatter colour and shows the cost of cutting the path tree;
* ``floor_ms``: a bare ``wp.mesh_query_ray`` primary-ray pass over the same rays (water and
  floor), the lower bound for any ray-traced frame; ``mpix_per_s``: pixels per second / 1e6;
* ``graph_ms`` (ocean and reflection rows, CUDA only): the same work recorded once in a CUDA
  graph and replayed, the GPU's own time without Python's launch overhead (NaN on a CPU).

Rows with case "ocean" render a sum-of-sines sea (``SineWaves``, 4 waves) whose mesh is
displaced and refit **every frame** (the time includes ``WaterSurface.update`` + copy +
BVH refit), shaded with per-pixel wave normals; their error is against the same frame at
``max_bounces = 7`` (the renderer's maximum), i.e. the bounce-truncation error, and their
baseline is the flat scene's numpy reference at the same size.

Rows ``volume_ior1_<mode>`` (:func:`volume_rows`) time each volumetric mode of the Renderer on
index-matched sun-lit water (:func:`volume_scene`), their error against the traced mode at 256
steps. Every row carries ``error_gt`` / ``error_gt_metric`` (``GT_METRIC``): the distance to
Mitsuba 3's path-traced image of the same scene where mitsuba is installed and the scene is one
Mitsuba can render (the volumetric rows; the reflection and screen-space refraction rows on the
sun-less variant of their scene, :func:`gt_reflection_scene`), with ``error_gt_noise`` its noise
floor. The caustics row's ``error_gt`` is the map's distance to Mitsuba's light-traced floor
irradiance under the bench's rippled water (:mod:`warpwater.bench.caustics_reference`, its own
metric). Elsewhere ``error_gt`` is None and ``error_gt_note`` says why (``GT_MISSING``).
"""

import math

import numpy as np
import warp as wp

from ..core import KERNEL_OPTIONS, WATER_IOR, resolve_device
from ..render import EnvironmentMap, Renderer, RenderScene, RenderWater, Sun, make_camera
from ..render.camera import Camera, camera_ray
from ..render.demo import checkerboard_floor
from ..render.optics import GGX_MIN_ALPHA
from .timing import time_host_ms, time_ms

wp.set_module_options(KERNEL_OPTIONS)

DEPTH = 1.5
SQUARE = 1.5
FLOOR_HALF = 60.0
SKY = (0.08, 0.12, 0.2)
SIGMA = (0.22, 0.057, 0.010)
SCATTER = (0.002, 0.012, 0.022)
ROUGHNESS = 0.1
CAMERA = dict(position=(0.0, 2.0, 0.0), target=(0.0, -0.5, 4.0), focal_length=24.0, horizontal_aperture=36.0)
COLORS = ((0.75, 0.75, 0.72), (0.12, 0.12, 0.14))


def _sun() -> Sun:
    return Sun.from_angles(40.0, -115.0, irradiance=3.0)  # behind the camera, to the left


def flat_scene(device):
    """The benchmark's flat scene (RenderScene)."""
    n_sq = int(2 * FLOOR_HALF / SQUARE)
    floor = checkerboard_floor((2 * FLOOR_HALF, 2 * FLOOR_HALF), (n_sq, n_sq), -DEPTH, COLORS, device=device)
    h = FLOOR_HALF
    pts = np.array([(-h, 0, -h), (-h, 0, h), (h, 0, h), (h, 0, -h)], np.float32)
    mesh = wp.Mesh(points=wp.array(pts, dtype=wp.vec3, device=device),
                   indices=wp.array(np.array([0, 1, 2, 0, 2, 3], np.int32), dtype=wp.int32, device=device))
    normals = wp.array(np.tile([0.0, 1.0, 0.0], (4, 1)).astype(np.float32), dtype=wp.vec3, device=device)
    water = RenderWater(mesh, normals, absorption=SIGMA, scatter_color=SCATTER, roughness=ROUGHNESS)
    sun = _sun()
    scene = RenderScene([floor], water, sun, EnvironmentMap.constant(SKY, sun=sun, device=device))
    return scene


# --------------------------------------------------------------------------------------------
# float64 reference


def _fresnel(cos_i, n1, n2):
    cos_i = np.clip(cos_i, 0.0, 1.0)
    sin2_t = (n1 / n2) ** 2 * (1.0 - cos_i**2)
    cos_t = np.sqrt(np.maximum(1.0 - sin2_t, 0.0))
    rs = (n1 * cos_i - n2 * cos_t) / (n1 * cos_i + n2 * cos_t)
    rp = (n2 * cos_i - n1 * cos_t) / (n2 * cos_i + n1 * cos_t)
    return np.where(sin2_t >= 1.0, 1.0, 0.5 * (rs * rs + rp * rp))


def camera_rays_np(width, height):
    """Unit primary-ray directions (H, W, 3) and the origin, float64, as camera_ray defines them."""
    o = np.asarray(CAMERA["position"], np.float64)
    f = np.asarray(CAMERA["target"], np.float64) - o
    f /= np.linalg.norm(f)
    r = np.cross(f, [0.0, 1.0, 0.0])
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    tx = CAMERA["horizontal_aperture"] / (2.0 * CAMERA["focal_length"])
    ty = tx * height / width
    x = 2.0 * (np.arange(width) + 0.5) / width - 1.0
    y = 1.0 - 2.0 * (np.arange(height) + 0.5) / height
    d = f + (x[None, :, None] * tx) * r + (y[:, None, None] * ty) * u
    return o, d / np.linalg.norm(d, axis=2, keepdims=True)


def reference_image(width, height):
    """(radiance (H, W, 3) float64, mask of pixels >= 1 mm from a checker edge)."""
    n = WATER_IOR
    sun = _sun()
    l = np.asarray(sun.direction)
    e_sun = np.asarray(sun.irradiance)
    sky = np.asarray(SKY)
    sigma = np.asarray(SIGMA)
    scatter = np.asarray(SCATTER)
    o, d = camera_rays_np(width, height)
    # water hit, Fresnel, mirror reflection of the constant sky (no disc for reflected rays)
    cos_i = -d[..., 1]
    f = _fresnel(cos_i, 1.0, n)
    radiance = f[..., None] * sky
    # GGX sun lobe: L = E D G1(v) G1(l) F(v.h) / (4 (n.v)) with alpha_eff^2 = alpha^2 + tan^2(r/2)
    v = -d
    h = v + l
    h /= np.linalg.norm(h, axis=2, keepdims=True)
    alpha = max(ROUGHNESS**2, GGX_MIN_ALPHA)
    a = math.sqrt(alpha**2 + math.tan(0.5 * sun.angular_radius) ** 2)
    a = max(a, GGX_MIN_ALPHA)  # ggx_specular(roughness = sqrt(a)) -> alpha = a
    nh, nv, nl = h[..., 1], v[..., 1], l[1]
    dist = a * a / (np.pi * (nh * nh * (a * a - 1.0) + 1.0) ** 2)

    def g1(c):
        return 2.0 * c / (c + np.sqrt(a * a + (1.0 - a * a) * c * c))

    fvh = _fresnel(np.sum(v * h, axis=2), 1.0, n)
    spec = dist * g1(nv) * g1(nl) * fvh / (4.0 * nl * nv) * nl
    radiance += spec[..., None] * e_sun
    # refraction to the floor
    p = o + d * (-o[1] / d[..., 1])[..., None]
    eta = 1.0 / n
    k = 1.0 - eta * eta * (1.0 - cos_i**2)
    t = eta * d + (eta * cos_i - np.sqrt(k))[..., None] * np.array([0.0, 1.0, 0.0])
    s = -DEPTH / t[..., 1]
    q = p + t * s[..., None]
    cx = (q[..., 0] + FLOOR_HALF) / SQUARE
    cz = (q[..., 2] + FLOOR_HALF) / SQUARE
    parity = (np.floor(cx).astype(np.int64) + np.floor(cz).astype(np.int64)) % 2
    albedo = np.asarray(COLORS, np.float64)[parity]
    edge = np.minimum(np.abs(cx - np.round(cx)), np.abs(cz - np.round(cz))) * SQUARE
    mask = edge > 1e-3
    # floor lighting under water: refracted sun through the flat surface, attenuated ambient
    cos_ts = math.sqrt(1.0 - eta * eta * (1.0 - l[1] ** 2))
    e_floor = e_sun * (1.0 - float(_fresnel(np.array(l[1]), 1.0, n))) * l[1] * np.exp(-sigma * DEPTH / cos_ts)
    e_floor = e_floor + np.pi * sky * np.exp(-sigma * DEPTH)
    l_floor = albedo * e_floor / np.pi
    tr = np.exp(-sigma[None, None, :] * s[..., None])
    radiance += ((1.0 - f) / (n * n))[..., None] * (tr * l_floor + (1.0 - tr) * scatter)
    return radiance, mask


# --------------------------------------------------------------------------------------------
# floor: bare primary rays


@wp.kernel
def primary_rays(cam: Camera, water: wp.uint64, floor: wp.uint64, out: wp.array2d(dtype=float)):
    """Closest of the water and floor hits along each primary ray (the raw mesh_query_ray cost)."""
    i, j = wp.tid()
    o, d = camera_ray(cam, i, j)
    t = float(1.0e6)
    q = wp.mesh_query_ray(water, o, d, t)
    if q.result:
        t = q.t
    q2 = wp.mesh_query_ray(floor, o, d, t)
    if q2.result:
        t = q2.t
    out[i, j] = t


def _camera(width, height):
    return make_camera(CAMERA["position"], CAMERA["target"], focal_length=CAMERA["focal_length"],
                       horizontal_aperture=CAMERA["horizontal_aperture"], width=width, height=height)


def _ocean(device, resolution):
    from ..surface import WaterSurface
    from ..waves import SineWaves, WaveSet

    waves = WaveSet(wavelength=[9.0, 5.3, 3.1, 1.7], amplitude=[0.12, 0.06, 0.03, 0.012],
                    direction=[10.0, 50.0, -35.0, 80.0])
    model = SineWaves(waves)
    surf = WaterSurface(model, size=(60.0, 60.0), resolution=(resolution, resolution), center=(0.0, 25.0),
                        device=device)
    surf.update(0.0)
    return surf


def run(device=None, repeats=10, quick=False):
    device = resolve_device(device)
    if quick:
        sizes, bounces, ocean_res = [(32, 18)], (0, 1, 2), 17
    elif device.is_cuda:
        sizes, bounces, ocean_res = [(320, 180), (1920, 1080)], (0, 1, 2, 4), 513
    else:
        sizes, bounces, ocean_res = [(160, 90), (320, 180)], (0, 1, 2, 4), 129
    scene = flat_scene(device)
    floor_mesh = scene.meshes[0].mesh
    rows = []
    for w, h in sizes:
        cam = _camera(w, h)
        ref, mask = reference_image(w, h)
        base_ms = time_host_ms(lambda: reference_image(w, h), max(1, repeats // 3))
        ref_scale = float(ref.mean())
        depth = wp.zeros((h, w), dtype=float, device=device)
        floor_ms = time_ms(lambda: wp.launch(primary_rays, dim=(h, w), inputs=[cam, scene.water.mesh.id,
                                                                                floor_mesh.id, depth],
                                             device=device), device, repeats)
        for b in bounces:
            renderer = Renderer(w, h, device, max_bounces=b)
            ms = time_ms(lambda: renderer.render(scene, cam), device, repeats)
            img = renderer.buffers["color"].numpy().astype(np.float64)
            err = float(np.abs(img - ref)[mask].max() / ref_scale)
            rows.append({"area": "render", "case": "flat", "quality": b, "quality_name": "max_bounces",
                         "size": w * h, "width": w, "height": h, "device": str(device), "ms": ms,
                         "baseline": "numpy float64 analytic flat-water image", "baseline_ms": base_ms,
                         "speedup": base_ms / ms, "error": err,
                         "error_metric": "max |L - L_ref| / mean(L_ref) (pixels >= 1 mm from a checker edge)",
                         "floor_ms": floor_ms, "mpix_per_s": w * h / ms * 1e-3})
        # ocean: displaced and refit every frame, per-pixel wave normals
        surf = _ocean(device, ocean_res)
        water = RenderWater(surf.mesh, surf.normals, model=surf.model, rest=surf.rest)
        ocean = RenderScene([scene.meshes[0]], water, scene.sun, scene.environment)
        ref_r = Renderer(w, h, device, max_bounces=7)
        # ocean_refit: the frame with the G-buffer pass (what screen-space passes need);
        # ocean_color: the ray-traced colour alone (Renderer.render(buffers=False)), max_bounces 1
        for case, b in [("ocean_refit", b) for b in bounces[1:]] + [("ocean_color", 1)]:
            renderer = Renderer(w, h, device, max_bounces=b)
            clock = {"t": 0.0}

            def frame():
                clock["t"] += 1.0 / 30.0
                surf.update(clock["t"])
                water.time = clock["t"]
                renderer.render(ocean, cam, buffers=case == "ocean_refit")

            ms = time_ms(frame, device, repeats)
            img = renderer.buffers["color"].numpy().astype(np.float64)
            ref_img = ref_r.render(ocean, cam)["color"].numpy().astype(np.float64)
            err = float(np.abs(img - ref_img).max() / max(ref_img.mean(), 1e-12))
            g_ms = graph_ms(frame, device, repeats)
            rows.append({"area": "render", "case": case, "quality": b, "quality_name": "max_bounces",
                         "size": w * h, "width": w, "height": h, "device": str(device), "ms": ms,
                         "baseline": "numpy float64 analytic flat-water image", "baseline_ms": base_ms,
                         "speedup": base_ms / ms, "error": err,
                         "error_metric": "max |L - L(max_bounces=7)| / mean(L(max_bounces=7))",
                         "floor_ms": floor_ms, "mpix_per_s": w * h / ms * 1e-3, "graph_ms": g_ms,
                         "triangles": surf.face_count})
        rows += reflection_rows(device, w, h, repeats, ground_truth=w * h <= GT_MAX_PIXELS)
        rows += volume_rows(device, w, h, repeats, ground_truth=w * h <= GT_MAX_PIXELS, quick=quick)
    for r in rows:
        if "error_gt_metric" not in r:
            r.update(error_gt=None, error_gt_metric=GT_METRIC, error_gt_note=GT_MISSING.get(r["case"].split("_")[0],
                                                                                             "n/a"))
    return rows


REFLECTION_BOX = ((0.0, 0.5, 12.0), (2.5, 2.0, 1.0))
REFLECTION_CAMERA = dict(position=(0.0, 1.5, 0.0), target=(0.0, 0.0, 10.0), focal_length=24.0,
                         horizontal_aperture=36.0)


def reflection_scene(device, width, height):
    """(flat scene, the flat scene plus the box ahead, ``REFLECTION_CAMERA``) of the reflection rows."""
    from ..render import Material
    from ..render.demo import box_mesh

    base = flat_scene(device)
    box = box_mesh(REFLECTION_BOX[0], REFLECTION_BOX[1], Material(diffuse=(0.7, 0.3, 0.15)), device=device)
    scene = RenderScene([base.meshes[0], box], base.water, base.sun, base.environment)
    cam = make_camera(REFLECTION_CAMERA["position"], REFLECTION_CAMERA["target"],
                      focal_length=REFLECTION_CAMERA["focal_length"],
                      horizontal_aperture=REFLECTION_CAMERA["horizontal_aperture"], width=width, height=height)
    return base, scene, cam


GT_WATER = dict(absorption=SIGMA, scatter_color=(0.0, 0.0, 0.0), roughness=ROUGHNESS)
"""The ground-truth variant's water: the bench's absorption, no in-scatter colour (a pure absorber)."""


def _emissive_split(sm, device, name, sky):
    """``sm`` (per-face albedo) as one SceneMesh per colour with albedo 0 and emission = albedo x ``sky``."""
    from ..render import Material
    from ..render.scene_data import SceneMesh

    pts = sm.mesh.points.numpy()
    tri = sm.mesh.indices.numpy().reshape(-1, 3)
    fd = np.asarray(sm.material.face_diffuse if sm.material.face_diffuse is not None
                    else np.tile(sm.material.diffuse, (tri.shape[0], 1)), np.float64)
    out = []
    for k, c in enumerate(np.unique(fd, axis=0)):
        sel = tri[np.all(fd == c, axis=1)]
        mesh = wp.Mesh(points=wp.array(pts, dtype=wp.vec3, device=device),
                       indices=wp.array(sel.ravel().astype(np.int32), dtype=wp.int32, device=device))
        out.append(SceneMesh(mesh, Material(diffuse=(0.0, 0.0, 0.0), emissive=tuple(c * np.asarray(sky))),
                             f"{name}{k}"))
    return out


def gt_reflection_scene(device, width, height, sky=SKY, absorption=SIGMA):
    """(flat variant, reflection variant, camera): :func:`reflection_scene` made path-traceable.
    The same geometry, camera, water plane (ior 1.333, absorption ``SIGMA``) and sky (``SKY``),
    but no sun (irradiance 0, no disc), ``scatter_color`` 0, and every opaque surface black and
    emitting the radiance albedo x ``SKY`` it shows under the bench's unoccluded sky ambient
    (albedo / pi x pi SKY). Then the renderer's surface shading (L = emissive) is exact and every
    light path is camera -> (smooth dielectric reflection or refraction, Beer-Lambert under
    water) -> emitter or sky, which Mitsuba's volpath samples without bias. (Diffuse surfaces lit
    by the sky would compare the renderer's unoccluded SH ambient with true sky occlusion and
    interreflection instead, the same error for every technique.)"""
    base, scene, cam = reflection_scene(device, width, height)
    w = base.water
    water = RenderWater(w.mesh, w.normals, **dict(GT_WATER, absorption=tuple(absorption)))
    sun = Sun(irradiance=0.0)
    env = EnvironmentMap.constant(tuple(sky), device=device)
    floor = _emissive_split(base.meshes[0], device, "floor", sky)
    box = _emissive_split(scene.meshes[1], device, "box", sky)
    return RenderScene(floor, water, sun, env), RenderScene(floor + box, water, sun, env), cam


GT_SPP = 1024
"""Mitsuba samples per pixel of the reflection rows' ground truth (two renders of 512): noise floor
~0.5 % in ``GT_METRIC`` at 160 x 90, under the errors measured (2-7 %); ~12 s per scene there."""


def reflection_ground_truth(device, width, height, spp=GT_SPP):
    """``GT_METRIC`` distances of the reflection and screen-space refraction techniques on
    :func:`gt_reflection_scene` to Mitsuba's volpath image of it: {"raytrace", "cubemap",
    "planar", "ssr", "hybrid": reflection scene; "raytrace_flat", "refr_screen": the flat scene
    with the bench's camera; "noise", "noise_flat": Mitsuba's noise floors}; None without mitsuba.
    Depth: the water is a flat plane and every opaque surface an emitter of albedo 0, so a light
    path meets the water at most once (camera -> reflect or refract -> emitter / sky); warpwater
    at max_bounces = 2 traces every such path (its cap is never reached), Mitsuba needs
    max_depth = 2 (one dielectric vertex, then the emitter hit: mitsuba_reference's docstring)
    and gets no further paths at any larger depth (albedo 0 ends them), so it is rendered
    unbounded (-1)."""
    try:
        import mitsuba  # noqa: F401
    except ImportError:
        return None
    from ..render.hybrid import REFLECTION_TECHNIQUES, ReflectionPass
    from ..render.refraction_ss import ScreenSpaceRefraction

    base, scene, cam = gt_reflection_scene(device, width, height)
    renderer = Renderer(width, height, device, max_bounces=2)
    b = renderer.render(scene, cam)
    mask = b["water_mask"].numpy() != 0
    m, noise = mitsuba_ground_truth(scene, cam, spp, mask)
    out = {"raytrace": gt_error(b["color"].numpy().astype(np.float64), m, mask), "noise": noise}
    for tech in REFLECTION_TECHNIQUES[1:]:
        img = ReflectionPass(tech)(renderer, scene, cam, b)["color"].numpy().astype(np.float64)
        out[tech] = gt_error(img, m, mask)
    cam0 = _camera(width, height)
    b0 = renderer.render(base, cam0)
    mask0 = b0["water_mask"].numpy() != 0
    m0, out["noise_flat"] = mitsuba_ground_truth(base, cam0, spp, mask0)
    out["raytrace_flat"] = gt_error(b0["color"].numpy().astype(np.float64), m0, mask0)
    img = ScreenSpaceRefraction().apply(renderer, base, cam0, b0, b0["color"]).numpy().astype(np.float64)
    out["refr_screen"] = gt_error(img, m0, mask0)
    return out


def reflection_rows(device, width, height, repeats, ground_truth=False):
    """Rows ``refl_<technique>``: each reflection technique (SSR, planar at half resolution,
    sky cubemap, hybrid SSR + planar) swapped into the ray-traced frame of the flat scene plus a
    box standing in the water ahead (so there is something to reflect), seen by a camera 1.5 m
up looking 8.5 deg down (``REFLECTION_CAMERA``). ``ms`` is the
    technique's pass alone (planar: texture + lookup), ``baseline_ms`` the ray-traced frame
    (max_bounces = 2) at the same size; ``error`` = mean |L - L_rt| over the image (linear
    radiance), ``psnr`` [dB] (peak = max L_rt), ``fallback_fraction`` = share of reflective
    pixels not served by the technique itself (SSR: misses / off screen / toward the camera;
    planar: outside the texture; cubemap: 0). With ``ground_truth`` (and mitsuba installed) the
    refl_* and refr_screen rows carry ``error_gt`` (``GT_METRIC``) measured on the sky-lit,
    emitter-surfaced variant of their scene (:func:`reflection_ground_truth`), with
    ``error_gt_noise`` Mitsuba's noise floor and ``error_gt_raytraced`` the ray-traced frame's own
    distance there; the caustics row's ``error_gt`` is :func:`caustics_gt_fields`'."""
    from ..render.hybrid import REFLECTION_TECHNIQUES, ReflectionPass
    from ..render.reflection_passes import fallback_fraction, image_errors

    gt = reflection_ground_truth(device, width, height) if ground_truth else None

    def gt_fields(key, rt_key, noise_key):
        if gt is None:
            return {"error_gt": None, "error_gt_metric": GT_METRIC,
                    "error_gt_note": "n/a: mitsuba not installed" if ground_truth else
                    f"n/a: not measured (image over {GT_MAX_PIXELS} pixels)"}
        return {"error_gt": gt[key], "error_gt_metric": GT_METRIC, "error_gt_noise": gt[noise_key],
                "error_gt_raytraced": gt[rt_key], "error_gt_note": GT_SCENE_NOTE}

    base, scene, cam = reflection_scene(device, width, height)
    renderer = Renderer(width, height, device, max_bounces=2)
    rt_ms = time_ms(lambda: renderer.render(scene, cam), device, repeats)
    b = renderer.render(scene, cam)
    ref = b["color"].numpy()
    rows = []
    for tech in REFLECTION_TECHNIQUES[1:]:
        rp = ReflectionPass(tech)
        out = rp(renderer, scene, cam, b)  # builds caches (sky cubemap, planar texture)
        refl_only = _technique_fn(rp, tech, renderer, scene, cam, b)
        ms = time_ms(refl_only, device, repeats)
        g_ms = graph_ms(refl_only, device, repeats)
        e = image_errors(out["color"], ref)
        frac = 0.0 if out["status"] is None else fallback_fraction(out["status"], b["water_mask"])
        rows.append({"area": "render", "case": f"refl_{tech}", "quality": width, "quality_name": "width",
                     "size": width * height, "width": width, "height": height, "device": str(device), "ms": ms,
                     "baseline": "ray-traced frame (max_bounces=2), same scene and run", "baseline_ms": rt_ms,
                     "speedup": rt_ms / ms, "error": e["mae"], "psnr": e["psnr"], "fallback_fraction": frac,
                     "error_metric": "mean |L - L_raytraced| (linear radiance, all pixels)",
                     "floor_ms": float("nan"), "mpix_per_s": width * height / ms * 1e-3, "graph_ms": g_ms,
                     **gt_fields(tech, "raytrace", "noise")})
    # screen-space refraction: the flat scene's floor seen through the water (no box in the way)
    from ..render.refraction_ss import ScreenSpaceRefraction

    cam0 = _camera(width, height)
    r0 = Renderer(width, height, device, max_bounces=2)
    rt0_ms = time_ms(lambda: r0.render(base, cam0), device, repeats)
    b0 = r0.render(base, cam0)
    ref0 = b0["color"].numpy()
    ssr_pass = ScreenSpaceRefraction()
    out = ssr_pass.apply(r0, base, cam0, b0, b0["color"])
    e = image_errors(out, ref0)
    st = ssr_pass.last["status"].numpy()
    m = b0["water_mask"].numpy() != 0
    ms = time_ms(lambda: ssr_pass.refraction(b0, cam0, base.water, device), device, repeats)
    rows.append({"area": "render", "case": "refr_screen", "quality": width, "quality_name": "width",
                 "size": width * height, "width": width, "height": height, "device": str(device), "ms": ms,
                 "baseline": "ray-traced frame (max_bounces=2), same scene and run", "baseline_ms": rt0_ms,
                 "speedup": rt0_ms / ms, "error": e["mae"], "psnr": e["psnr"],
                 "fallback_fraction": float(np.mean(st[m] == 2)) if m.any() else 0.0,
                 "error_metric": "mean |L - L_raytraced| (linear radiance, all pixels)",
                 "floor_ms": float("nan"), "mpix_per_s": width * height / ms * 1e-3,
                 **gt_fields("refr_screen", "raytrace_flat", "noise_flat")})
    # ray-traced caustics map: flux through the flat surface vs what reaches the floor
    from ..render.caustics import CausticsMap

    rays = 128 if width < 100 else 512
    cm = CausticsMap((-10.0, -2.0), (20.0, 20.0), resolution=128, rays=rays, floor_depth=DEPTH, device=device)
    ms = time_ms(lambda: cm.update(r0, base), device, repeats)
    l = np.asarray(base.sun.direction)
    cos_t = math.sqrt(1.0 - (1.0 - l[1] ** 2) / WATER_IOR ** 2)
    expect = (np.asarray(base.sun.irradiance) * l[1] * (1.0 - _fresnel(l[1], 1.0, WATER_IOR))
              * np.exp(-np.asarray(SIGMA) * DEPTH / cos_t) * cm.emit_area)
    err = float(np.abs(cm.flux_in / expect - 1.0).max())
    rows.append({"area": "render", "case": "caustics_raytrace", "quality": rays, "quality_name": "rays per side",
                 "size": rays * rays, "width": width, "height": height, "device": str(device), "ms": ms,
                 "baseline": "ray-traced frame (max_bounces=2), same scene and run", "baseline_ms": rt0_ms,
                 "speedup": rt0_ms / ms, "error": err,
                 "error_metric": "max |flux on floor / (E l_y (1 - F) exp(-sigma h / cos_t) A) - 1| (flat water)",
                 "floor_ms": float("nan"), "mpix_per_s": float("nan"), **caustics_gt_fields(device, r0, rays, ground_truth)})
    return rows


def caustics_gt_fields(device, renderer, rays, ground_truth) -> dict:
    """``error_gt`` fields of the caustics row: the map at the row's ray density on the bench's
    rippled water (:func:`_ocean`) against Mitsuba's light-traced floor
    (:func:`warpwater.bench.caustics_reference.caustics_ground_truth`)."""
    from .caustics_reference import GT_METRIC as CAUSTICS_METRIC
    from .caustics_reference import caustics_ground_truth

    gt = None
    if ground_truth:
        surf = _ocean(device, 481)
        base = flat_scene(device)
        scene = RenderScene(base.meshes, RenderWater(surf.mesh, surf.normals), base.sun, base.environment)
        gt = caustics_ground_truth(scene, -DEPTH, max(1, rays // 128), renderer, device)
    if gt is None:
        return {"error_gt": None, "error_gt_metric": CAUSTICS_METRIC,
                "error_gt_note": "n/a: mitsuba not installed" if ground_truth else
                "n/a: measured in the smallest image's run (the map does not depend on the image)"}
    return {"error_gt": gt["error_gt"], "error_gt_metric": CAUSTICS_METRIC, "error_gt_noise": gt["noise"],
            "error_gt_note": CAUSTICS_GT_NOTE}


CAUSTICS_GT_NOTE = ("measured on the bench's rippled water (absorption-free: the light tracer has no media), "
                    "a 4 m map of 32^2 cells at the row's rays per cell, 16 frames")
"""``error_gt_note`` of the caustics row."""


GT_BLOCK = 4
GT_METRIC = f"mean |L - L_mitsuba| / mean L_mitsuba ({GT_BLOCK} x {GT_BLOCK}-pixel block means, water pixels)"
"""Error definition of ``error_gt``: distance to Mitsuba 3's path-traced image of the same scene
(:mod:`warpwater.bench.mitsuba_reference`, volpath), the mean absolute difference of
``GT_BLOCK`` x ``GT_BLOCK``-pixel block means (all channels; blocks wholly of water pixels) over
the mean Mitsuba radiance there. Block means cut Mitsuba's noise ``GT_BLOCK`` times (a volpath
sample of the water is nearly binary: relative std ~ 1.5) and keep the smooth errors of a
volumetric model."""

GT_MISSING = {
    "flat": "n/a: sun refracted onto the floor",
    "ocean": "n/a: sun refracted onto the floor",
}
"""Why a row has no ``error_gt``. Every dielectric-water row's floor is lit by the sun refracted
through the surface: a delta light behind a delta (smooth dielectric) interface, which no
camera-side estimator can connect (Mitsuba's next-event estimation stops at a dielectric, a
BSDF-sampled ray never hits a delta sun) and a light tracer connects only to a camera under the
water (the caustics row's ground truth), so Mitsuba cannot render these frames seen from above.
The sun's GGX lobe on the water and the caustics texture have no smooth-dielectric counterpart
either. The volumetric rows use index-matched water (a null interface), which Mitsuba traces; the
reflection and screen-space refraction rows a sun-less variant of their scene (``GT_SCENE_NOTE``)."""

GT_SCENE_NOTE = ("measured on the scene's sky-lit variant: no sun, scatter_color 0, surfaces emitting "
                 "albedo x sky (gt_reflection_scene)")
"""``error_gt_note`` of a reflection / refr_screen row whose ``error_gt`` was measured."""

GT_MAX_PIXELS = 160 * 90
"""Largest image the Mitsuba ground truth is rendered at (scalar_rgb on the host, ~1e6 samples/s
per core); rows at larger sizes get no ``error_gt``."""


def block_means(img, mask, k=GT_BLOCK):
    """(k x k block means (H // k, W // k, 3), mask of blocks wholly inside ``mask``)."""
    h, w = (img.shape[0] // k) * k, (img.shape[1] // k) * k
    b = img[:h, :w].reshape(h // k, k, w // k, k, -1).mean(axis=(1, 3))
    return b, mask[:h, :w].reshape(h // k, k, w // k, k).all(axis=(1, 3))


def gt_error(img, gt, mask) -> float:
    """``GT_METRIC`` of ``img`` against the ground truth ``gt`` on the pixels of ``mask``."""
    a, m = block_means(img, mask)
    g, _ = block_means(gt, mask)
    return float(np.abs(a - g)[m].sum() / max(g[m].sum(), 1e-30))


def mitsuba_ground_truth(scene, cam, spp, mask, max_depth=-1, seed=0):
    """(Mitsuba image (H, W, 3), its noise floor in ``GT_METRIC``) from two renders of spp / 2:
    m their mean, h half their difference (E |m - L| = E |h|), floor = gt_error(m + h, m); None
    without mitsuba."""
    try:
        import mitsuba  # noqa: F401
    except ImportError:
        return None
    from .mitsuba_reference import render

    a, b = (render(scene, cam, spp=max(1, spp // 2), max_depth=max_depth, seed=seed + k) for k in (0, 1))
    m = 0.5 * (a + b)
    return m, gt_error(a, m, mask)


def volume_scene(device):
    """:func:`warpwater.bench.render_volume.volume_scene` (the volumetric rows live there)."""
    from .render_volume import volume_scene as scene

    return scene(device)


def volume_rows(device, width, height, repeats, ground_truth=True, quick=False):
    """:func:`warpwater.bench.render_volume.volume_rows`."""
    from .render_volume import volume_rows as rows

    return rows(device, width, height, repeats, ground_truth=ground_truth, quick=quick)


def _technique_fn(rp, tech, renderer, scene, cam, b):
    """The technique's own pass (no ray-traced reference, no compositing), for timing."""
    from ..render.reflection_passes import probe_reflection
    from ..render.ssr import screen_space_reflections

    dev = renderer.device
    if tech == "planar":
        return lambda: rp.planar(renderer, scene, cam, b)
    probe = rp._probe(scene)
    state = {}  # the pass's arrays, reused call to call (out=), as ReflectionPass does per frame
    if tech == "cubemap":
        def run():
            state["out"] = probe_reflection(b, cam, probe, 0.0, dev, out=state.get("out"))
    else:
        fallback = (lambda: probe) if tech == "ssr" else (lambda: rp.planar(renderer, scene, cam, b)["reflection"])

        def run():
            state["out"] = screen_space_reflections(b, cam, fallback(), rp.ssr, dev, out=state.get("out"))
    return run


def graph_ms(fn, device, repeats) -> float:
    """Median time [ms] of ``fn`` recorded once in a CUDA graph and replayed (the GPU's own time,
    without Python's launch overhead); NaN on a CPU or when ``fn`` cannot be captured."""
    device = wp.get_device(device)
    if not device.is_cuda:
        return float("nan")
    try:
        fn()  # arrays and kernels exist before the capture
        with wp.ScopedCapture(device) as capture:
            fn()
    except Exception:  # allocation or a host copy inside fn: not capturable
        return float("nan")
    return time_ms(lambda: wp.capture_launch(capture.graph), device, repeats)

"""Ground truth of the caustics technique: the sun's irradiance on a floor under wavy water,
light-traced by Mitsuba 3.

Sun light refracted onto a floor is a delta light behind a smooth dielectric: no camera-side
estimator reaches it (next-event estimation stops at the dielectric, a BSDF-sampled ray never
hits a delta sun; :mod:`warpwater.bench.render_bench` ``GT_MISSING``). Mitsuba's particle tracer
(``ptracer``) samples the path from the light's side instead: sun -> water (refract) -> floor,
then connects the floor point to a pinhole camera **under** the water, so that last segment
crosses no interface. :func:`floor_irradiance` builds that scene:

* the water: the RenderWater's triangles whose centroid lies within the region grown by
  ``pad`` (the rays that can reach the region come through there: ``pad`` covers the
  unrefracted up-sun offset h tan(theta_i) plus a wave margin), as a ``dielectric``
  (int_ior = water ior) with the mesh's **vertex normals** (Mitsuba interpolates them as
  shading normals, as the caustics map's ``water_normal_at`` does), wound as
  :func:`~warpwater.bench.mitsuba_reference._water_faces`;
* the receiver: a white Lambertian square (albedo 1) at ``floor_height`` over the region grown
  by ``pad``, replacing the scene's opaque meshes (the caustics map's receivers are horizontal
  floors);
* the sun: a ``directional`` emitter of the scene's irradiance;
* the camera: a pinhole at ``camera_height`` (under the lowest water vertex) above the region's
  centre looking straight down, up = -z, FOV such that the image spans the region exactly:
  with the image plane parallel to the floor the projection is linear, so pixel (row i,
  column j) covers the floor cell (z cell i, x cell j) of a ``resolution`` x ``resolution``
  grid over the region, the caustics map's cell layout;
* ``ptracer`` with ``max_depth = 3``: its depth starts at 1 at the first hit and a vertex at
  depth d connects to the camera while d < max_depth (src/integrators/ptracer.cpp), so depth 3
  keeps exactly sun -> water -> floor -> camera and cuts floor -> water -> floor
  interreflection; Russian roulette off.

No media: ``ptracer`` does not trace participating media, so the water is absorption-free here
(the caustics map's Beer-Lambert factor is tested in closed form elsewhere). A Lambertian floor
of albedo rho under irradiance E has radiance L = rho E / pi in every direction, so each
pixel's box-filtered radiance gives its cell's mean irradiance E = pi L. Checked against the
closed form of flat water, E = E_sun l_y (1 - F(l_y)) (tests/render/test_caustics_reference.py).
"""

import math
import os
import tempfile

import numpy as np

from ..core import WarpwaterError, check_finite, check_int
from .mitsuba_reference import _camera_dict, _import_mitsuba, _water_faces, write_ply

MAX_DEPTH = 3
"""ptracer depth of sun -> water -> floor -> camera (module docstring)."""


def write_ply_normals(path, points, normals, faces):
    """Binary little-endian PLY of float32 points and vertex normals (V, 3) and int32 triangles."""
    v = np.empty(points.shape[0], dtype=[("p", "<f4", (3,)), ("n", "<f4", (3,))])
    v["p"] = points
    v["n"] = normals
    rec = np.empty(faces.shape[0], dtype=[("c", "u1"), ("i", "<i4", (3,))])
    rec["c"] = 3
    rec["i"] = faces
    head = (f"ply\nformat binary_little_endian 1.0\nelement vertex {points.shape[0]}\n"
            "property float x\nproperty float y\nproperty float z\n"
            "property float nx\nproperty float ny\nproperty float nz\n"
            f"element face {faces.shape[0]}\nproperty list uchar int vertex_indices\nend_header\n")
    with open(path, "wb") as f:
        f.write(head.encode("ascii"))
        f.write(v.tobytes())
        f.write(rec.tobytes())
    return path


def default_pad(scene, floor_height: float) -> float:
    """Growth of the region [m] over which water and receiver are kept: the unrefracted up-sun
    offset h tan(theta_i) of the sun's rays at depth h = -floor_height, plus h / 4 (the turn of
    a ray refracted by a facet tilted up to ~1 rad) and 0.5 m."""
    l = np.asarray(scene.sun.direction, np.float64)
    h = max(-floor_height, 0.0)
    return h * math.sqrt(max(1.0 - l[1] ** 2, 0.0)) / max(l[1], 1e-3) + 0.25 * h + 0.5


def floor_irradiance(scene, origin, size: float, resolution: int, floor_height: float, *, spp: int = 4096,
                     camera_height: float | None = None, pad: float | None = None, seed: int = 0,
                     variant: str = "scalar_rgb") -> np.ndarray:
    """Sun irradiance [W/m^2] on the floor y = ``floor_height`` under ``scene``'s water, per cell
    of a ``resolution`` x ``resolution`` grid over the square (x, z) in [origin, origin + size]
    ((R, R, 3) float64, row = z cell, column = x cell), light-traced by Mitsuba (module docstring)
    with ``spp`` light paths per pixel."""
    mi = _import_mitsuba(variant)
    water, sun = scene.water, scene.sun
    if water is None or sun is None or not any(c > 0.0 for c in sun.irradiance):
        raise WarpwaterError("the caustics reference needs water and a sun with irradiance > 0")
    if water.model is not None:
        raise WarpwaterError("scene.water has a wave model: the caustics reference uses the mesh's vertex "
                             "normals (pass a RenderWater without model)")
    if water.normals is None:
        raise WarpwaterError("the caustics reference needs the water's vertex normals (RenderWater.normals)")
    o = check_finite("origin", origin).reshape(-1)
    if o.shape != (2,):
        raise WarpwaterError(f"origin must be an (x, z) pair, got {o.tolist()}")
    size = float(check_finite("size", size))
    if not size > 0.0:
        raise WarpwaterError(f"size must be > 0 [m], got {size}")
    res = check_int("resolution", resolution, 1, 4096)
    spp = check_int("spp", spp, 1, 1 << 24)
    pts = water.mesh.points.numpy().astype(np.float64)
    tri = water.mesh.indices.numpy().astype(np.int64).reshape(-1, 3)
    y_low = float(pts[:, 1].min())
    floor_height = float(check_finite("floor_height", floor_height))
    if not floor_height < y_low:
        raise WarpwaterError(f"floor_height {floor_height} must lie under the water's lowest point {y_low:.4g}")
    if camera_height is None:
        camera_height = 0.5 * (floor_height + y_low)
    camera_height = float(check_finite("camera_height", camera_height))
    if not floor_height < camera_height < y_low:
        raise WarpwaterError(f"camera_height must lie in ({floor_height}, {y_low:.4g}) (between the floor and the "
                             f"water's lowest point), got {camera_height}")
    pad = default_pad(scene, floor_height) if pad is None else float(pad)
    lo, hi = o - pad, o + size + pad
    c = pts[tri].mean(axis=1)[:, [0, 2]]
    keep = np.all((c >= lo) & (c <= hi), axis=1)
    if not keep.any():
        raise WarpwaterError("no water triangle lies over the caustics reference region")
    faces = _water_faces(water, pts, tri)[keep]
    used = np.unique(faces)
    remap = np.full(pts.shape[0], -1, np.int64)
    remap[used] = np.arange(used.size)
    nrm = water.normals.numpy().astype(np.float64)[used]
    centre = o + 0.5 * size
    dist = camera_height - floor_height
    # a pinhole of focal length f and aperture a spans a / f * dist on the floor: a = size, f = dist
    from ..render.camera import make_camera

    cam = make_camera((centre[0], camera_height, centre[1]), (centre[0], floor_height, centre[1]), up=(0.0, 0.0, -1.0),
                      focal_length=dist, horizontal_aperture=size, width=res, height=res)
    floor = np.array([(lo[0], floor_height, lo[1]), (hi[0], floor_height, lo[1]), (hi[0], floor_height, hi[1]),
                      (lo[0], floor_height, hi[1])])
    with tempfile.TemporaryDirectory(prefix="warpwater_caustics_") as tmp:
        d = {"type": "scene",
             "integrator": {"type": "ptracer", "max_depth": MAX_DEPTH, "rr_depth": 1 << 20, "hide_emitters": True},
             "water": {"type": "ply", "face_normals": False,
                       "filename": write_ply_normals(os.path.join(tmp, "water.ply"), pts[used], nrm, remap[faces]),
                       "bsdf": {"type": "dielectric", "int_ior": float(water.ior), "ext_ior": 1.0}},
             "floor": {"type": "ply", "face_normals": True,
                       "filename": write_ply(os.path.join(tmp, "floor.ply"), floor, np.array([[0, 2, 1], [0, 3, 2]])),
                       "bsdf": {"type": "twosided",
                                "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": [1.0, 1.0, 1.0]}}}},
             "sun": {"type": "directional", "direction": [-float(x) for x in sun.direction],
                     "irradiance": {"type": "rgb", "value": [float(x) for x in sun.irradiance]}},
             "sensor": _camera_dict(cam, mi, spp, seed)}
        img = mi.render(mi.load_dict(d), spp=spp, seed=seed)
    return math.pi * np.array(img, dtype=np.float64).reshape(res, res, -1)[..., :3]


GT_BLOCK = 4
GT_METRIC = (f"mean |E - E_mitsuba| / mean E_mitsuba ({GT_BLOCK} x {GT_BLOCK}-cell block means of the floor's sun "
             "irradiance, light-traced)")
"""Error definition of the caustics row's ``error_gt``: the caustics map against
:func:`floor_irradiance` on the same cells, block means of ``GT_BLOCK`` x ``GT_BLOCK`` cells."""
GT_REGION = ((-2.0, 4.0), 4.0, 32)
"""(origin (x, z), size [m], cells per side) of the ground-truth map: 0.125 m cells ahead of the
bench camera."""
GT_SPP = 8192
"""Light paths per pixel of the ground truth (two renders of half): noise floor ~0.6 % in
``GT_METRIC`` at 32 x 32; ~8 s."""
GT_FRAMES = 16
"""Frames the caustics map is run for at its default blend (0.25) before it is compared: the
exponentially weighted history reaches its steady state (weight of frame 1: 0.75^15 = 1 %)."""


def block_error(e, gt, k=GT_BLOCK) -> float:
    """``GT_METRIC`` of the map ``e`` (R, R, 3) against ``gt``."""
    n = e.shape[0] // k
    a = e[: n * k, : n * k].reshape(n, k, n, k, -1).mean(axis=(1, 3))
    b = gt[: n * k, : n * k].reshape(n, k, n, k, -1).mean(axis=(1, 3))
    return float(np.abs(a - b).sum() / max(b.sum(), 1e-30))


def caustics_ground_truth(scene, floor_height: float, rays_per_cell: int, renderer, device,
                          spp: int = GT_SPP) -> dict | None:
    """The caustics map's distance to the light-traced floor on ``GT_REGION`` of ``scene`` (its
    water with absorption removed: the reference has no media): {"error_gt", "noise"}, or None
    without mitsuba. The map has ``rays_per_cell`` rays per cell side (the benchmarked density),
    its default blend, ``GT_FRAMES`` frames."""
    try:
        import mitsuba  # noqa: F401
    except ImportError:
        return None
    import dataclasses

    from ..render import RenderScene
    from ..render.caustics import CausticsMap

    w = dataclasses.replace(scene.water, absorption=(0.0, 0.0, 0.0), scattering=(0.0, 0.0, 0.0))
    clear = RenderScene(scene.meshes, w, scene.sun, scene.environment)
    origin, size, res = GT_REGION
    a, b = (floor_irradiance(clear, origin, size, res, floor_height, spp=spp // 2, seed=k) for k in (1, 2))
    gt = 0.5 * (a + b)
    cm = CausticsMap(origin, (size, size), resolution=res, rays=rays_per_cell * res, floor_depth=-floor_height,
                     device=device)
    for _ in range(GT_FRAMES):
        cm.update(renderer, clear)
    return {"error_gt": block_error(cm.irradiance.numpy().astype(np.float64), gt), "noise": block_error(a, gt)}

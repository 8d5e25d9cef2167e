"""Spray as a point-splat frame pass (issue 21): each droplet of a simulated stage's ``<water>_Spray``
Points is drawn as an antialiased disc over the ray-traced frame, behind-tested against the
G-buffer's depth (scene and water).

A droplet at p with radius r, at distance z along the camera's forward axis, covers the pixels
within rho = r f / z of its projection (f = W / (2 tan(FOV_x / 2)) pixels); pixel k gets the
coverage a_k = clamp(rho + 1/2 - |x_k - x_p|, 0, 1) (a box-filtered disc edge) where the droplet
is nearer than the pixel's first hit. Coverages compose as optical depths, order-free:

    C <- C exp(-tau) + L (1 - exp(-tau)),    tau = sum_droplets -ln(1 - min(a, 0.999))

(exactly the over-composite of all droplets for one droplet per pixel), L the droplets' radiance:
a Lambertian sphere of albedo rho_f lit by the sun and the sky,

    L = rho_f / pi (E_sun (1 + cos theta) / 2 + E_sky(+y))

(theta between the view direction and the sun: a lit hemisphere seen full at cos = 1, edge-on at
0, dark side at -1; no shadow ray), the same for every droplet of the frame. Droplets are drawn
at the written frame nearest to t * fps (no motion between frames). Splats up to ``MAX_RADIUS_PX``.
One thread per droplet with atomic adds into tau (so CPU launches are not banded).
"""

import numpy as np
import warp as wp

from ..core import KERNEL_OPTIONS, WarpwaterError
from .camera import Camera

wp.set_module_options(KERNEL_OPTIONS)

MAX_RADIUS_PX = wp.constant(24.0)
FOAM_ALBEDO = (0.8, 0.82, 0.84)


@wp.kernel
def splat_droplets(cam: Camera, pos: wp.array(dtype=wp.vec3), radius: wp.array(dtype=float), offset: int,
                   depth: wp.array2d(dtype=float), water_depth: wp.array2d(dtype=float),
                   tau: wp.array2d(dtype=float)):
    t = wp.tid()
    p = pos[offset + t]
    v = p - cam.position
    z = wp.dot(v, cam.forward)
    if z <= 1.0e-3:
        return
    fx = float(cam.width) / (2.0 * cam.tan_half_fov_x)
    fy = float(cam.height) / (2.0 * cam.tan_half_fov_y)
    cx = (wp.dot(v, cam.right) / z) * fx + 0.5 * float(cam.width)
    cy = 0.5 * float(cam.height) - (wp.dot(v, cam.up) / z) * fy
    rho = wp.min(radius[offset + t] * fx / z, MAX_RADIUS_PX)
    dist = wp.length(v)
    j0 = wp.max(int(wp.floor(cx - rho - 1.0)), 0)
    j1 = wp.min(int(wp.ceil(cx + rho + 1.0)), cam.width - 1)
    i0 = wp.max(int(wp.floor(cy - rho - 1.0)), 0)
    i1 = wp.min(int(wp.ceil(cy + rho + 1.0)), cam.height - 1)
    for i in range(i0, i1 + 1):
        for j in range(j0, j1 + 1):
            dx = float(j) + 0.5 - cx
            dy = float(i) + 0.5 - cy
            a = wp.clamp(rho + 0.5 - wp.sqrt(dx * dx + dy * dy), 0.0, 1.0)
            if a > 0.0 and dist < depth[i, j] and dist < water_depth[i, j]:
                wp.atomic_add(tau, i, j, -wp.log(1.0 - wp.min(a, 0.999)))


@wp.kernel
def composite_splats(tau: wp.array2d(dtype=float), radiance: wp.vec3, color: wp.array2d(dtype=wp.vec3)):
    i, j = wp.tid()
    k = tau[i, j]
    if k > 0.0:
        e = wp.exp(-k)
        color[i, j] = color[i, j] * e + radiance * (1.0 - e)


class SpraySplatPass:
    """Frame pass (:class:`~warpwater.render.scene_adapter.SceneRenderer` ``passes``) drawing the
    written spray frames (module docstring). ``frames``: [(time code, positions (K, 3), radii (K,))]."""

    def __init__(self, frames, fps: float, device, albedo=FOAM_ALBEDO):
        if not frames:
            raise WarpwaterError("spray splat pass: no frames")
        self.times = np.asarray([f[0] for f in frames], np.float64)
        counts = [f[1].shape[0] for f in frames]
        self.offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        pos = np.concatenate([f[1] for f in frames]).reshape(-1, 3) if sum(counts) else np.zeros((1, 3))
        rad = np.concatenate([f[2] for f in frames]).reshape(-1) if sum(counts) else np.zeros(1)
        self.pos = wp.array(pos.astype(np.float32), dtype=wp.vec3, device=device)
        self.radius = wp.array(rad.astype(np.float32), dtype=float, device=device)
        self.fps = float(fps)
        self.albedo = np.asarray(albedo, np.float64)
        self.device = device
        self.t = 0.0
        self._tau = None

    def frame_index(self, t: float) -> int:
        return int(np.argmin(np.abs(self.times - float(t) * self.fps)))

    def radiance(self, scene, camera_forward) -> np.ndarray:
        """L of the module docstring for the render scene's sun and sky (host, once a frame)."""
        sun = scene.sun
        l = np.asarray(sun.direction, np.float64)
        cos_t = float(np.dot(-np.asarray(camera_forward, np.float64), l))
        e = np.asarray(sun.irradiance, np.float64) * 0.5 * (1.0 + cos_t)
        if scene.environment is not None:
            e = e + scene.environment.irradiance(np.array([[0.0, 1.0, 0.0]])).numpy()[0].astype(np.float64)
        return self.albedo / np.pi * e

    def apply(self, renderer, scene, camera, buffers: dict, color) -> wp.array:
        t = scene.water.time if scene.water is not None and getattr(scene.water, "time", None) is not None else self.t
        k = self.frame_index(t)
        a, b = int(self.offsets[k]), int(self.offsets[k + 1])
        shape = (camera.height, camera.width)
        if self._tau is None or self._tau.shape != shape:
            self._tau = wp.zeros(shape, dtype=float, device=self.device)
        else:
            self._tau.zero_()
        if b > a:
            wp.launch(splat_droplets, b - a, device=self.device,
                      inputs=[camera, self.pos, self.radius, a, buffers["depth"], buffers["water_depth"]],
                      outputs=[self._tau])
            fwd = np.array([camera.forward[0], camera.forward[1], camera.forward[2]], np.float64)
            wp.launch(composite_splats, shape, device=self.device,
                      inputs=[self._tau, wp.vec3(*self.radiance(scene, fwd).astype(np.float32))], outputs=[color])
        return color


def spray_frames(stage, path: str):
    """[(time code, positions, radii)] of the spray Points prim at ``path`` (every time sample)."""
    from pxr import UsdGeom

    prim = stage.GetPrimAtPath(path)
    if not prim or not prim.IsA(UsdGeom.Points):
        return []
    pts = UsdGeom.Points(prim)
    out = []
    for t in pts.GetPointsAttr().GetTimeSamples():
        p = np.asarray(pts.GetPointsAttr().Get(t) or [], np.float64).reshape(-1, 3)
        w = np.asarray(pts.GetWidthsAttr().Get(t) or [], np.float64).reshape(-1)
        if p.shape[0] != w.shape[0]:
            raise WarpwaterError(f"spray prim {path} at time code {t:g}: {p.shape[0]} points but {w.shape[0]} widths")
        out.append((float(t), p, 0.5 * w))
    return out


def attach_spray(renderer, path, scene) -> None:
    """Append a :class:`SpraySplatPass` to ``renderer.passes`` for each water body of ``scene``
    (loaded from the stage at ``path``) whose written spray has frames."""
    from pxr import Usd

    from ..io.usd_spray import SPRAY_SUFFIX

    bodies = [b for b in scene.water if getattr(b, "foam_sim", None) is not None and b.foam_sim.spray is not None]
    if not bodies:
        return
    stage = Usd.Stage.Open(str(path))
    fps = float(stage.GetTimeCodesPerSecond())
    for b in bodies:
        frames = spray_frames(stage, b.prim_path + SPRAY_SUFFIX)
        if frames:
            renderer.passes.append(SpraySplatPass(frames, fps, renderer.device))

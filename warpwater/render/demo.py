"""Small built-in test scenes: checkerboard floor, boxes, a (gently rippled) water plane.

Topology is built once on the host (numpy, as for any rest grid); vertex displacement and
normals of the ripples are computed in a kernel. The ripples are a demo height field,
y = level + sum_k a_k sin(k_k . (x, z) - omega_k t + phi_k), omega_k = sqrt(g |k_k|), not a wave
model; pass a :class:`~warpwater.waves.WaveModel` to :func:`water_plane` for real waves. Like the
wave models, the kernel gets the local time tau = t - t0 (:func:`~warpwater.waves.base.split_time`)
and phases re-anchored at t0 in float64 on the host, so any t is as accurate as a small one.
"""

import math

import numpy as np
import warp as wp

from ..core import KERNEL_OPTIONS, WarpwaterError, check_finite, check_int, check_positive, resolve_device
from .camera import Camera, make_camera
from .environment import EnvironmentMap, Sun
from ..waves.base import anchored_phase, split_time
from .scene_data import Material, RenderScene, SceneMesh, RenderWater

wp.set_module_options(KERNEL_OPTIONS)

RIPPLES = ((0.030, 2.6, 0.35, 0.0), (0.020, 1.7, 2.0, 1.3), (0.012, 0.9, -0.8, 2.1))
"""Demo ripple components (amplitude [m], wavelength [m], direction [rad], phase [rad])."""


def grid_arrays(size=(10.0, 10.0), resolution=(10, 10), center=(0.0, 0.0), y: float = 0.0):
    """Points ((nx+1)(nz+1), 3) and triangle indices (2 nx nz, 3) of a flat grid in the xz plane.

    Triangles wind counter-clockwise seen from above, so face normals point to +Y. Cell
    (ix, iz) owns triangles 2 (iz nx + ix) and 2 (iz nx + ix) + 1.
    """
    sx, sz = (float(v) for v in check_positive("size", size))
    nx = check_int("resolution[0]", resolution[0], 1)
    nz = check_int("resolution[1]", resolution[1], 1)
    cx, cz = (float(v) for v in check_finite("center", center))
    xs = np.linspace(cx - sx / 2, cx + sx / 2, nx + 1)
    zs = np.linspace(cz - sz / 2, cz + sz / 2, nz + 1)
    gx, gz = np.meshgrid(xs, zs)  # (nz+1, nx+1)
    points = np.stack([gx.ravel(), np.full(gx.size, float(y)), gz.ravel()], axis=1)
    iz, ix = np.meshgrid(np.arange(nz), np.arange(nx), indexing="ij")
    a = (iz * (nx + 1) + ix).ravel()
    b = a + 1
    d = a + (nx + 1)
    c = d + 1
    tris = np.stack([np.stack([a, d, c], 1), np.stack([a, c, b], 1)], axis=1).reshape(-1, 3)
    return points, tris


def checkerboard_floor(size=(16.0, 16.0), squares=(8, 8), height: float = -1.5,
                       colors=((0.75, 0.75, 0.72), (0.12, 0.12, 0.14)), center=(0.0, 0.0), device=None) -> SceneMesh:
    """A flat floor at y = ``height`` [m] whose squares alternate ``colors`` (per-face albedo)."""
    device = resolve_device(device)
    nx = check_int("squares[0]", squares[0], 1)
    nz = check_int("squares[1]", squares[1], 1)
    points, tris = grid_arrays(size, (nx, nz), center, height)
    iz, ix = np.meshgrid(np.arange(nz), np.arange(nx), indexing="ij")
    parity = ((ix + iz) % 2).ravel()
    c = np.asarray(check_positive("colors", colors, allow_zero=True), dtype=np.float64)
    if c.shape != (2, 3):
        raise WarpwaterError(f"colors must be two RGB triples, got shape {c.shape}")
    face_diffuse = np.repeat(c[parity], 2, axis=0)
    mesh = wp.Mesh(points=wp.array(points.astype(np.float32), dtype=wp.vec3, device=device),
                   indices=wp.array(tris.ravel().astype(np.int32), dtype=wp.int32, device=device))
    return SceneMesh(mesh, Material(face_diffuse=face_diffuse), "floor")


def box_mesh(center, half_extents, material: Material | None = None, device=None) -> SceneMesh:
    """An axis-aligned box (12 outward-wound triangles)."""
    device = resolve_device(device)
    c = check_finite("center", center)
    h = check_positive("half_extents", half_extents)
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=np.float64) * h + c
    # corner index = 4 (x>0) + 2 (y>0) + (z>0)
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    tris = []
    for a, b, cc, d in quads:
        tris += [(a, b, cc), (a, cc, d)]
    mesh = wp.Mesh(points=wp.array(corners.astype(np.float32), dtype=wp.vec3, device=device),
                   indices=wp.array(np.array(tris, dtype=np.int32).ravel(), dtype=wp.int32, device=device))
    return SceneMesh(mesh, material or Material(), "box")


@wp.kernel
def displace_ripples(rest: wp.array(dtype=wp.vec3), level: float, waves: wp.array(dtype=wp.vec4), t: float,
                     points: wp.array(dtype=wp.vec3), normals: wp.array(dtype=wp.vec3)):
    """y = level + sum a sin(k.x - omega t + phi), N = normalize(-dy/dx, 1, -dy/dz); waves = (a, kx, kz, phi),
    omega = sqrt(9.81 |k|); t is the local time of the phases' anchor (RippleWater.update)."""
    i = wp.tid()
    p = rest[i]
    y = level
    gx = float(0.0)
    gz = float(0.0)
    for w in range(waves.shape[0]):
        c = waves[w]
        kx = c[1]
        kz = c[2]
        k = wp.sqrt(kx * kx + kz * kz)
        omega = wp.sqrt(9.81 * k)
        arg = kx * p[0] + kz * p[2] - omega * t + c[3]
        y += c[0] * wp.sin(arg)
        gx += c[0] * kx * wp.cos(arg)
        gz += c[0] * kz * wp.cos(arg)
    points[i] = wp.vec3(p[0], y, p[2])
    normals[i] = wp.normalize(wp.vec3(-gx, 1.0, -gz))


@wp.kernel
def displace_by_model(rest: wp.array(dtype=wp.vec3), displacement: wp.array(dtype=wp.vec3),
                      points: wp.array(dtype=wp.vec3)):
    i = wp.tid()
    points[i] = rest[i] + displacement[i]


class RippleWater:
    """A water plane with demo ripples (or a wave model); :meth:`update` moves it to time t."""

    def __init__(self, size=(16.0, 16.0), resolution=(96, 96), level: float = 0.0, ripples=RIPPLES,
                 wave_model=None, center=(0.0, 0.0), device=None, **water_kwargs):
        self.device = resolve_device(device)
        points, tris = grid_arrays(size, resolution, center, 0.0)
        self.rest = wp.array(points.astype(np.float32), dtype=wp.vec3, device=self.device)
        self.rest_xz = wp.array(points[:, [0, 2]].astype(np.float32), dtype=wp.vec2, device=self.device)
        self.level = float(check_finite("level", level))
        comps = []
        for a, wl, ang, ph in ripples:
            k = 2.0 * math.pi / float(check_positive("ripple wavelength", wl))
            comps.append((float(a), k * math.cos(ang), k * math.sin(ang), float(ph)))
        self._ripples = np.array(comps or [(0.0, 1.0, 0.0, 0.0)], dtype=np.float64)  # (a, kx, kz, phi)
        self._omega = np.sqrt(9.81 * np.hypot(self._ripples[:, 1], self._ripples[:, 2]))  # as in the kernel
        self._anchor = None
        self.waves = wp.empty(len(self._ripples), dtype=wp.vec4, device=self.device)
        self.wave_model = wave_model
        pts = wp.clone(self.rest)
        self.normals = wp.zeros(points.shape[0], dtype=wp.vec3, device=self.device)
        self.mesh = wp.Mesh(points=pts, indices=wp.array(tris.ravel().astype(np.int32), dtype=wp.int32,
                                                          device=self.device))
        if wave_model is not None:  # per-pixel shading normals from the model
            water_kwargs = dict(water_kwargs, model=wave_model, rest=self.rest)
        self.body = RenderWater(self.mesh, self.normals, **water_kwargs)
        self.update(0.0)

    def update(self, t: float):
        """Displace the points and normals to time ``t`` [s] and refit the BVH (no readback)."""
        if self.wave_model is not None:
            ev = self.wave_model.evaluate(self.rest_xz, t, device=self.device)
            wp.launch(displace_by_model, dim=self.rest.shape[0], inputs=[self.rest, ev.displacement],
                      outputs=[self.mesh.points], device=self.device)
            wp.copy(self.normals, ev.normal)
            self.body.time = float(t)
        else:
            t0, tau = split_time(t)
            if t0 != self._anchor:  # phases phi - omega t0 in float64, rewritten in place
                rows = self._ripples.copy()
                rows[:, 3] = anchored_phase(rows[:, 3], self._omega, t0)
                wp.copy(self.waves, wp.array(rows.astype(np.float32), dtype=wp.vec4, device="cpu"))
                self._anchor = t0
            wp.launch(displace_ripples, dim=self.rest.shape[0],
                      inputs=[self.rest, self.level, self.waves, tau],
                      outputs=[self.mesh.points, self.normals], device=self.device)
        self.mesh.refit()


def demo_scene(width: int = 160, height: int = 90, device=None, ripples=RIPPLES,
               sun: Sun | None = None) -> tuple[RenderScene, Camera, RippleWater]:
    """Checkerboard floor 1.2 m under rippled water, a box standing out of it, daylight sky."""
    device = resolve_device(device)
    sun = sun or Sun.from_angles(35.0, -60.0, irradiance=3.0)
    floor = checkerboard_floor((80.0, 80.0), (40, 40), -1.2, device=device)
    box = box_mesh((1.2, -0.2, -3.0), (0.5, 1.0, 0.5), Material(diffuse=(0.7, 0.25, 0.1)), device=device)
    water = RippleWater((80.0, 80.0), (320, 320), 0.0, ripples, device=device)
    env = EnvironmentMap.daylight(sun, resolution=64, device=device)
    scene = RenderScene([floor, box], water.body, sun, env)
    cam = make_camera((0.0, 1.6, 4.5), (0.3, -0.6, -3.0), focal_length=24.0, horizontal_aperture=36.0,
                      width=width, height=height)
    return scene, cam, water

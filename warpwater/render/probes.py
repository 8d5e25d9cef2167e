"""Cubemaps and reflection probes (survey II.C): a static sky cubemap and probes captured by the
ray tracer from given points, with roughness by prefiltered levels and optional box projection.

**Layout**: a probe holds ``levels`` prefiltered cubemaps in one (L, 6, N, N) vec3 array, each
level in the cubemap layout of :mod:`warpwater.render.environment` (faces +X, -X, +Y, -Y, +Z,
-Z). Level 0 is the captured radiance; level k (roughness r_k = k / (L - 1)) is the
Phong-lobe prefilter

    C_k(d) = sum_t L_0(t) max(0, d . t)^p dOmega_t / sum_t max(0, d . t)^p dOmega_t,
    p = 2 / alpha^2 - 2, alpha = max(r_k^2, 1e-3),

over all level-0 texels t (solid angle dOmega_t = 4 / (N^2 (1 + s^2 + t^2)^(3/2))), i.e. the
normalised-Blinn-Phong equivalent of a GGX lobe of that roughness (survey eq. 3). A lookup at
roughness r blends the two nearest levels linearly in r (L - 1).

**Box projection** (parallax-corrected cubemaps): with a box [b_min, b_max] around the probe,
a lookup from world point p along unit r intersects the ray with the box from inside,
h = p + r t_exit, and reads the probe along h - c (c the capture point); from outside the box
the plain direction r is used.

**Capture**: :meth:`ReflectionProbe.capture` renders the six faces with the ray tracer
(:class:`~warpwater.render.raytrace.Renderer`, N x N, 90 deg field of view), so a probe sees the
scene, the water and the sky exactly as the ray-traced camera does.
"""

import numpy as np
import warp as wp

from ..core import KERNEL_OPTIONS, WarpwaterError, check_finite, check_int, check_range, resolve_device
from .camera import Camera
from .env_maps import cube_bilinear_texels, cube_texel_direction
from .environment import Environment, EnvironmentMap, environment_lookup

wp.set_module_options(KERNEL_OPTIONS)

MAX_LEVELS = 8


@wp.struct
class ProbeArgs:
    """Device view of a :class:`ReflectionProbe`."""

    cube: wp.array4d(dtype=wp.vec3)
    """(L, 6, N, N) prefiltered radiance levels."""
    levels: int
    position: wp.vec3
    """Capture point c [m]."""
    box_min: wp.vec3
    box_max: wp.vec3
    box: int
    """1: box-projected lookups."""


@wp.func
def sample_cube_level(cube: wp.array4d(dtype=wp.vec3), level: int, d: wp.vec3) -> wp.vec3:
    """Bilinear lookup of level ``level`` along ``d`` (same texel convention as the environment)."""
    face, r0, r1, c0, c1, fx, fy = cube_bilinear_texels(d, cube.shape[2])
    top = (1.0 - fx) * cube[level, face, r0, c0] + fx * cube[level, face, r0, c1]
    bottom = (1.0 - fx) * cube[level, face, r1, c0] + fx * cube[level, face, r1, c1]
    return (1.0 - fy) * top + fy * bottom


@wp.func
def box_exit(p: wp.vec3, r: wp.vec3, bmin: wp.vec3, bmax: wp.vec3) -> float:
    """Distance along unit r from p (inside the box) to the box boundary; -1 if p is outside."""
    for k in range(3):
        if p[k] < bmin[k] or p[k] > bmax[k]:
            return -1.0
    t = float(1.0e30)
    for k in range(3):
        if r[k] > 1.0e-12:
            t = wp.min(t, (bmax[k] - p[k]) / r[k])
        elif r[k] < -1.0e-12:
            t = wp.min(t, (bmin[k] - p[k]) / r[k])
    return t


@wp.func
def probe_lookup(probe: ProbeArgs, p: wp.vec3, r: wp.vec3, roughness: float) -> wp.vec3:
    """Probe radiance seen from world point ``p`` along unit ``r`` at ``roughness`` in [0, 1]:
    box-projected direction (if enabled), levels blended linearly in roughness (L - 1)."""
    d = r
    if probe.box != 0:
        t = box_exit(p, r, probe.box_min, probe.box_max)
        if t > 0.0 and t < 1.0e29:
            h = p + r * t - probe.position
            if wp.length(h) > 1.0e-9:
                d = h
    x = wp.clamp(roughness, 0.0, 1.0) * float(probe.levels - 1)
    l0 = wp.min(int(wp.floor(x)), probe.levels - 1)
    l1 = wp.min(l0 + 1, probe.levels - 1)
    f = x - float(l0)
    c = sample_cube_level(probe.cube, l0, d)
    if f > 0.0 and l1 != l0:
        c = (1.0 - f) * c + f * sample_cube_level(probe.cube, l1, d)
    return c


@wp.kernel
def bake_environment_level0(env: Environment, cube: wp.array4d(dtype=wp.vec3)):
    """Level 0 of a sky cubemap: environment_lookup (no sun disc) at each texel centre."""
    f, r, c = wp.tid()
    n = cube.shape[2]
    s = 2.0 * (float(c) + 0.5) / float(n) - 1.0
    t = 2.0 * (float(r) + 0.5) / float(n) - 1.0
    cube[0, f, r, c] = environment_lookup(env, cube_texel_direction(f, s, t))


@wp.kernel
def copy_face(img: wp.array2d(dtype=wp.vec3), face: int, cube: wp.array4d(dtype=wp.vec3)):
    r, c = wp.tid()
    cube[0, face, r, c] = img[r, c]


@wp.kernel
def prefilter_level(cube: wp.array4d(dtype=wp.vec3), level: int, exponent: float):
    """C_level(d) = sum L_0(t) max(0, d.t)^p dOmega_t / sum max(0, d.t)^p dOmega_t (module docstring)."""
    f, r, c = wp.tid()
    n = cube.shape[2]
    s = 2.0 * (float(c) + 0.5) / float(n) - 1.0
    t = 2.0 * (float(r) + 0.5) / float(n) - 1.0
    d = wp.normalize(cube_texel_direction(f, s, t))
    acc = wp.vec3(0.0)
    wsum = float(0.0)
    for f2 in range(6):
        for r2 in range(n):
            t2 = 2.0 * (float(r2) + 0.5) / float(n) - 1.0
            for c2 in range(n):
                s2 = 2.0 * (float(c2) + 0.5) / float(n) - 1.0
                q = 1.0 + s2 * s2 + t2 * t2
                dq = cube_texel_direction(f2, s2, t2) / wp.sqrt(q)
                cs = wp.dot(d, dq)
                if cs > 0.0:
                    w = wp.pow(cs, exponent) / (q * wp.sqrt(q))
                    acc = acc + w * cube[0, f2, r2, c2]
                    wsum = wsum + w
    cube[level, f, r, c] = acc / wsum


def _face_cameras(position, n: int) -> list[Camera]:
    """Six 90-deg cameras whose pixel (r, c) ray is the cube texel direction of face f."""
    frames = (((1, 0, 0), (0, 0, -1), (0, 1, 0)), ((-1, 0, 0), (0, 0, 1), (0, 1, 0)),
              ((0, 1, 0), (1, 0, 0), (0, 0, -1)), ((0, -1, 0), (1, 0, 0), (0, 0, 1)),
              ((0, 0, 1), (1, 0, 0), (0, 1, 0)), ((0, 0, -1), (-1, 0, 0), (0, 1, 0)))
    cams = []
    for fwd, right, up in frames:
        cam = Camera()
        cam.position = wp.vec3(*(float(x) for x in position))
        cam.forward = wp.vec3(*map(float, fwd))
        cam.right = wp.vec3(*map(float, right))
        cam.up = wp.vec3(*map(float, up))
        cam.tan_half_fov_x = 1.0
        cam.tan_half_fov_y = 1.0
        cam.width = n
        cam.height = n
        cams.append(cam)
    return cams


def _scene_bounds(scene) -> tuple[np.ndarray, np.ndarray]:
    pts = [m.mesh.points.numpy() for m in scene.meshes]
    if scene.water is not None:
        pts.append(scene.water.mesh.points.numpy())
    pts = [p for p in pts if len(p)]
    if not pts:
        raise WarpwaterError("the scene has no geometry to capture a probe in")
    allp = np.concatenate(pts, axis=0)
    return allp.min(axis=0), allp.max(axis=0)


class ReflectionProbe:
    """Prefiltered cubemap levels on one device; pass :meth:`struct` to kernels (:func:`probe_lookup`).

    Build with :meth:`from_environment` (the static sky cubemap) or :meth:`capture`.
    """

    def __init__(self, cube: wp.array, position=(0.0, 0.0, 0.0), box=None, device=None):
        self.device = resolve_device(device)
        if not isinstance(cube, wp.array) or cube.ndim != 4 or cube.dtype != wp.vec3 or cube.shape[1] != 6 \
                or cube.shape[2] != cube.shape[3]:
            raise WarpwaterError(f"cube must be a (L, 6, N, N) wp.array of vec3, got "
                                 f"{getattr(cube, 'shape', type(cube).__name__)}")
        self.cube = cube
        self.levels = cube.shape[0]
        self.resolution = cube.shape[2]
        self.position = tuple(float(x) for x in check_finite("probe position", position).reshape(3))
        self.box = None
        if box is not None:
            b = check_finite("box", box)
            if b.shape != (2, 3) or np.any(b[1] <= b[0]):
                raise WarpwaterError(f"box must be ((xmin, ymin, zmin), (xmax, ymax, zmax)) with min < max, got {b.tolist()}")
            if np.any(np.asarray(self.position) < b[0]) or np.any(np.asarray(self.position) > b[1]):
                raise WarpwaterError(f"probe position {self.position} must lie inside its box {b.tolist()}")
            self.box = b
        self._struct = None

    @staticmethod
    def _check_levels(resolution, levels):
        n = check_int("probe resolution", resolution, 2, 1024)
        lv = check_int("probe levels", levels, 1, MAX_LEVELS)
        return n, lv

    @classmethod
    def from_environment(cls, env: EnvironmentMap, *, resolution: int = 32, levels: int = 5) -> "ReflectionProbe":
        """The static sky cubemap: ``env`` (without the sun disc) baked to N x N faces, prefiltered."""
        if not isinstance(env, EnvironmentMap):
            raise WarpwaterError(f"env must be an EnvironmentMap, got {type(env).__name__}")
        n, lv = cls._check_levels(resolution, levels)
        cube = wp.zeros((lv, 6, n, n), dtype=wp.vec3, device=env.device)
        wp.launch(bake_environment_level0, dim=(6, n, n), inputs=[env.struct(False), cube], device=env.device)
        probe = cls(cube, device=env.device)
        probe.prefilter()
        return probe

    @classmethod
    def capture(cls, scene, position, *, resolution: int = 32, levels: int = 5, box=None, device=None,
                **renderer_options) -> "ReflectionProbe":
        """Render the six faces of a probe at ``position`` [m] with the ray tracer, then prefilter.

        Args:
            scene: the :class:`~warpwater.render.scene_data.RenderScene`.
            position: capture point; must lie inside the scene's bounding box (meshes and water).
            resolution: face size N [texels].
            levels: prefiltered roughness levels L (1..8).
            box: optional ((xmin, ymin, zmin), (xmax, ymax, zmax)) for box-projected lookups.
            device: Warp device.
            **renderer_options: passed to :class:`~warpwater.render.raytrace.Renderer`.
        """
        from .raytrace import Renderer

        device = resolve_device(device)
        n, lv = cls._check_levels(resolution, levels)
        pos = check_finite("probe position", position).reshape(-1)
        if pos.shape != (3,):
            raise WarpwaterError(f"probe position must be a 3-vector, got shape {pos.shape}")
        lo, hi = _scene_bounds(scene)
        tol = 1e-6 * (1.0 + np.abs(lo).max() + np.abs(hi).max())
        if np.any(pos < lo - tol) or np.any(pos > hi + tol):
            raise WarpwaterError(f"probe position {pos.tolist()} lies outside the scene bounds "
                                 f"{lo.tolist()} .. {hi.tolist()}")
        r = Renderer(n, n, device, **renderer_options)
        cube = wp.zeros((lv, 6, n, n), dtype=wp.vec3, device=device)
        for f, cam in enumerate(_face_cameras(pos, n)):
            b = r.render(scene, cam, buffers=False)
            wp.launch(copy_face, dim=(n, n), inputs=[b["color"], f, cube], device=device)
        probe = cls(cube, pos, box, device)
        probe.prefilter()
        return probe

    def prefilter(self):
        """Recompute levels 1..L-1 from level 0 (module docstring)."""
        for k in range(1, self.levels):
            rough = k / (self.levels - 1)
            alpha = max(rough * rough, 1e-3)
            p = max(2.0 / (alpha * alpha) - 2.0, 0.0)
            wp.launch(prefilter_level, dim=(6, self.resolution, self.resolution),
                      inputs=[self.cube, k, p], device=self.device)

    def struct(self) -> ProbeArgs:
        if self._struct is None:
            a = ProbeArgs()
            a.cube = self.cube
            a.levels = self.levels
            a.position = wp.vec3(*self.position)
            if self.box is None:
                a.box = 0
                a.box_min = wp.vec3(0.0)
                a.box_max = wp.vec3(0.0)
            else:
                a.box = 1
                a.box_min = wp.vec3(*map(float, self.box[0]))
                a.box_max = wp.vec3(*map(float, self.box[1]))
            self._struct = a
        return self._struct

    def lookup(self, directions, roughness: float = 0.0, points=None) -> wp.array:
        """:func:`probe_lookup` at (N, 3) directions (from (N, 3) ``points``, default the capture point)."""
        d = check_finite("directions", directions)
        if d.ndim != 2 or d.shape[1] != 3:
            raise WarpwaterError(f"directions must have shape (N, 3), got {d.shape}")
        p = np.broadcast_to(np.asarray(self.position), d.shape) if points is None else check_finite("points", points)
        if p.shape != d.shape:
            raise WarpwaterError(f"points must have shape {d.shape}, got {p.shape}")
        rough = float(check_range("roughness", roughness, 0.0, 1.0))
        dn = d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-30)
        da = wp.array(dn.astype(np.float32), dtype=wp.vec3, device=self.device)
        pa = wp.array(np.ascontiguousarray(p, np.float32), dtype=wp.vec3, device=self.device)
        out = wp.empty(len(d), dtype=wp.vec3, device=self.device)
        wp.launch(eval_probe, dim=len(d), inputs=[self.struct(), pa, da, rough, out], device=self.device)
        return out


@wp.kernel
def eval_probe(probe: ProbeArgs, points: wp.array(dtype=wp.vec3), dirs: wp.array(dtype=wp.vec3), roughness: float,
               out: wp.array(dtype=wp.vec3)):
    k = wp.tid()
    out[k] = probe_lookup(probe, points[k], dirs[k], roughness)


__all__ = ["ProbeArgs", "ReflectionProbe", "box_exit", "probe_lookup", "sample_cube_level"]

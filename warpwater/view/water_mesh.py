"""A water surface frame as the browser draws it: world-space points and normals and a
per-vertex colour from the foam coverage (Warp kernels, any device).

With the prim's ``local_to_world`` M in USD's row-vector form (world = [p, 1] M),

    p_w = R p + T,    n_w = normalize(N n),    R = M[:3, :3]^T,  T = M[3, :3],  N = R^-T,

and the colour is the linear blend of the water colour c_w and the foam colour c_f by the foam
coverage f clamped to [0, 1]:  c = (1 - f) c_w + f c_f, stored as 8-bit linear RGBA
(round(255 c)).
"""

from __future__ import annotations

import numpy as np
import warp as wp

from ..core import KERNEL_OPTIONS

wp.set_module_options(KERNEL_OPTIONS)

WATER_COLOR = (0.02, 0.16, 0.24)
"""Linear RGB of foam-free water in the viewer (a deep blue-green)."""
FOAM_COLOR = (0.9, 0.93, 0.95)
"""Linear RGB of full foam."""


@wp.func
def _u8(c: float) -> wp.uint8:
    return wp.uint8(wp.int32(wp.clamp(c, 0.0, 1.0) * 255.0 + 0.5))


@wp.kernel
def shade_water(points: wp.array(dtype=wp.vec3), normals: wp.array(dtype=wp.vec3), foam: wp.array(dtype=float),
                has_normals: int, has_foam: int, rot: wp.mat33, normal_mat: wp.mat33, shift: wp.vec3,
                water: wp.vec3, foam_color: wp.vec3, out_points: wp.array(dtype=wp.vec3),
                out_normals: wp.array(dtype=wp.vec3), out_colors: wp.array2d(dtype=wp.uint8)):
    """p_w = R p + T, n_w = normalize(N n), c = (1 - f) c_w + f c_f (module docstring)."""
    i = wp.tid()
    out_points[i] = rot * points[i] + shift
    if has_normals != 0:
        out_normals[i] = wp.normalize(normal_mat * normals[i])
    f = float(0.0)
    if has_foam != 0:
        f = wp.clamp(foam[i], 0.0, 1.0)
    c = (1.0 - f) * water + f * foam_color
    out_colors[i, 0] = _u8(c[0])
    out_colors[i, 1] = _u8(c[1])
    out_colors[i, 2] = _u8(c[2])
    out_colors[i, 3] = wp.uint8(255)


BOUND_CHUNKS = 64
"""Chunks of :func:`chunk_bounds` (each thread bounds one contiguous chunk of points)."""


@wp.kernel
def chunk_bounds(points: wp.array(dtype=wp.vec3), per_chunk: int, lo: wp.array(dtype=wp.vec3),
                 hi: wp.array(dtype=wp.vec3)):
    """lo[c], hi[c] = componentwise min / max of points[c k : (c + 1) k] (k = per_chunk; no
    atomics: the host takes the min / max over the few chunks)."""
    c = wp.tid()
    n = points.shape[0]
    start = c * per_chunk
    end = wp.min(start + per_chunk, n)
    a = wp.vec3(1.0e30, 1.0e30, 1.0e30)
    b = wp.vec3(-1.0e30, -1.0e30, -1.0e30)
    for i in range(start, end):
        p = points[i]
        a = wp.min(a, p)
        b = wp.max(b, p)
    lo[c] = a
    hi[c] = b


class WaterShader:
    """Per-frame world points, normals and colours of one water mesh of ``count`` vertices."""

    def __init__(self, count: int, local_to_world=None, device="cpu", water=WATER_COLOR, foam=FOAM_COLOR):
        m = np.eye(4) if local_to_world is None else np.asarray(local_to_world, dtype=np.float64)
        rot = m[:3, :3].T
        self.rot = wp.mat33(*rot.astype(np.float32).ravel())
        self.normal_mat = wp.mat33(*np.linalg.inv(rot).T.astype(np.float32).ravel())
        self.shift = wp.vec3(*m[3, :3].astype(np.float32))
        self.water, self.foam_color = wp.vec3(*water), wp.vec3(*foam)
        self.count, self.device = int(count), device
        self.points = wp.empty(count, dtype=wp.vec3, device=device)
        self.normals = wp.empty(count, dtype=wp.vec3, device=device)
        self.colors = wp.empty((count, 4), dtype=wp.uint8, device=device)
        self._lo = wp.empty(BOUND_CHUNKS, dtype=wp.vec3, device=device)
        self._hi = wp.empty(BOUND_CHUNKS, dtype=wp.vec3, device=device)
        self.bounds = (np.zeros(3, np.float32), np.zeros(3, np.float32))
        """(min, max) of the last :meth:`shade`'s world points."""
        self._dummy_vec = wp.empty(1, dtype=wp.vec3, device=device)
        self._dummy_f = wp.empty(1, dtype=float, device=device)

    def _as_array(self, data, dtype):
        if data is None or isinstance(data, wp.array):
            return data
        return wp.array(np.ascontiguousarray(data, dtype=np.float32), dtype=dtype, device=self.device)

    def shade(self, points, normals=None, foam=None):
        """(points (V, 3) float32, normals (V, 3) float32 or None, colours (V, 4) uint8) in numpy;
        inputs are Warp arrays on the device or numpy arrays (local frame). :attr:`bounds` gets
        the points' min and max."""
        p = self._as_array(points, wp.vec3)
        n = self._as_array(normals, wp.vec3)
        f = self._as_array(foam, float)
        if p.shape[0] != self.count:
            raise ValueError(f"water frame has {p.shape[0]} points, the mesh {self.count}")
        wp.launch(shade_water, dim=self.count, device=self.device,
                  inputs=[p, self._dummy_vec if n is None else n, self._dummy_f if f is None else f,
                          int(n is not None), int(f is not None), self.rot, self.normal_mat, self.shift,
                          self.water, self.foam_color],
                  outputs=[self.points, self.normals, self.colors])
        if self.count:
            per = -(-self.count // BOUND_CHUNKS)
            wp.launch(chunk_bounds, dim=BOUND_CHUNKS, inputs=[self.points, per], outputs=[self._lo, self._hi],
                      device=self.device)
            self.bounds = (self._lo.numpy().min(axis=0), self._hi.numpy().max(axis=0))
        return self.points.numpy(), (None if n is None else self.normals.numpy()), self.colors.numpy()

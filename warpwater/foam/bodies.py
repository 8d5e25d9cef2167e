"""Foam and spray from floating bodies (issue 21): wake foam behind moving hulls, spray where they slam.

Per body b with centre of mass c, velocity v, bounding radius R, over water of height h at
(c_x, c_z) (``height_at``) with surface velocity u there, once a step of dt:

* **wake**: where it touches the water (|c_y - h| <= R), it puts down wake foam of area

      A = 2 R |v_h - u_h| dt kappa        (kappa = ``WAKE_COVERAGE``)

  at (c_x, c_z): the strip it sweeps, a share kappa of it whitened (``FoamField.deposit``, wake class);
* **slam**: where it also moves down into the water faster than the surface by more than s_0
  (w = u_y - v_y > s_0 = ``SLAM_SPEED``), it throws K = min(K_max, ceil(n (w - s_0) pi R^2)) droplets
  (n = ``SLAM_DENSITY``) from K points evenly on its waterline circle of radius R (1 cm above the
  water), each with the
  surface velocity plus (w / 2) outward (``SprayParticles.emit`` adds the jet upward).

One thread per body writes the deposit and the impact speed; the ring of droplets is built on the
host from the few slamming bodies (K points each).
"""

import functools

import numpy as np
import warp as wp

from ..bodies.water_query import height_at
from ..core import KERNEL_OPTIONS

wp.set_module_options(KERNEL_OPTIONS)

WAKE_COVERAGE = 0.5
SLAM_SPEED = 1.0
"""s_0 [m/s]: slower entries throw no spray."""
SLAM_DENSITY = 200.0
"""n [droplets per m^2 per m/s above s_0]."""
SLAM_MAX = 2000


@functools.cache
def body_sources_kernel(params_type, sample_func):
    water = height_at(params_type, sample_func)

    def body_foam_sources(params: params_type, t: float, body_q: wp.array(dtype=wp.transform),
                          body_qd: wp.array(dtype=wp.spatial_vector), radius: wp.array(dtype=float), dt: float,
                          coverage: float, xz: wp.array(dtype=wp.vec2), area: wp.array(dtype=float),
                          impact: wp.array(dtype=float), surface_velocity: wp.array(dtype=wp.vec3),
                          height: wp.array(dtype=float)):
        b = wp.tid()
        c = wp.transform_get_translation(body_q[b])
        qd = body_qd[b]
        v = wp.vec3(qd[0], qd[1], qd[2])
        q = water(params, wp.vec2(c[0], c[2]), t)
        r = radius[b]
        xz[b] = wp.vec2(c[0], c[2])
        surface_velocity[b] = q.velocity
        height[b] = q.height
        a = float(0.0)
        w = float(0.0)
        if wp.abs(c[1] - q.height) <= r:
            dvx = v[0] - q.velocity[0]
            dvz = v[2] - q.velocity[2]
            a = 2.0 * r * wp.sqrt(dvx * dvx + dvz * dvz) * dt * coverage
            w = q.velocity[1] - v[1]
        if not wp.isfinite(a):
            a = 0.0
        area[b] = a
        impact[b] = w

    return wp.kernel(body_foam_sources, module="unique", module_options=KERNEL_OPTIONS)


def bounding_radius(spec) -> float:
    """R of a :class:`~warpwater.bodies.BodySpec`: the farthest point of its shape from its origin."""
    if spec.shape == "box":
        return float(np.linalg.norm(spec.half_extents))
    if spec.shape == "sphere":
        return float(spec.radius)
    if spec.shape == "capsule":
        return float(spec.radius + spec.half_height)
    return float(np.linalg.norm(np.asarray(spec.vertices, np.float64), axis=1).max())


class BodyFoam:
    """Wake foam and slam spray of one body group over one water model (module docstring)."""

    def __init__(self, group, specs, device):
        self.group = group
        n = len(specs)
        self.radius = wp.array(np.array([bounding_radius(s) for s in specs], np.float32), dtype=float, device=device)
        self.xz = wp.zeros(n, dtype=wp.vec2, device=device)
        self.area = wp.zeros(n, dtype=float, device=device)
        self.impact = wp.zeros(n, dtype=float, device=device)
        self.surface_velocity = wp.zeros(n, dtype=wp.vec3, device=device)
        self.height = wp.zeros(n, dtype=float, device=device)
        self.device = device

    def step(self, model, t: float, dt: float, field=None, spray=None) -> None:
        s = self.group.s0
        d = self.device
        n = self.radius.shape[0]
        wp.launch(body_sources_kernel(model.Params, model.sample), n, device=d,
                  inputs=[model.params(d), model.kernel_time(t, d), s.body_q, s.body_qd, self.radius, float(dt),
                          WAKE_COVERAGE],
                  outputs=[self.xz, self.area, self.impact, self.surface_velocity, self.height])
        if field is not None:
            field.deposit(self.xz, self.area, target="wake")
        if spray is None:
            return
        w = self.impact.numpy()
        slam = np.nonzero(w > SLAM_SPEED)[0]
        if slam.size == 0:
            return
        r, xz, u = self.radius.numpy(), self.xz.numpy(), self.surface_velocity.numpy()
        pts, vel = [], []
        heights = self.height.numpy() + 0.01  # just above the water
        for b in slam:  # the few slamming bodies: K points on each waterline circle
            k = int(min(SLAM_MAX, np.ceil(SLAM_DENSITY * (w[b] - SLAM_SPEED) * np.pi * r[b] ** 2)))
            ang = 2 * np.pi * (np.arange(k) + 0.5) / k
            out = np.stack([np.cos(ang), np.zeros(k), np.sin(ang)], 1)
            pts.append(np.array([xz[b, 0], heights[b], xz[b, 1]]) + r[b] * out)
            vel.append(u[b] + 0.5 * w[b] * out)
        spray.emit(np.concatenate(pts), np.concatenate(vel))

"""Buoyancy and drag from warpwater waves for Newton rigid bodies (``warpwater[newton]``).

Each step, :meth:`NewtonBuoyancy.apply` evaluates the sampled buoyancy, drag and angular
damping of ``warpwater.bodies.buoyancy`` (the same kernel ``BodySolver`` uses, against the
same wave ``sample`` @wp.func as the surface and the renderer) for chosen Newton bodies and
**adds** the wrench to ``State.body_f``; Newton's solver then integrates it with gravity,
joints and contacts::

    coupling = NewtonBuoyancy(model, GerstnerWaves.from_wind(8.0))
    for step in range(n):
        state_0.clear_forces()
        coupling.apply(state_0, t, dt)                  # += water wrench
        solver.step(state_0, state_1, control, contacts, dt)
        state_0, state_1 = state_1, state_0

Newton's conventions (newton 1.8, read in ``newton/_src/sim/state.py`` and
``newton/_src/solvers/solver.py:integrate_rigid_body``):

* ``State.body_q``: pose of the body **origin** (not the centre of mass) in world, (p, q xyzw);
  ``Model.body_com`` is the centre of mass in the body frame;
* ``State.body_qd``: spatial_vector (linear velocity of the **centre of mass**, angular
  velocity), both in world frame;
* ``State.body_f``: spatial_vector (force [N], torque [N m]), world frame, "with the body's
  center of mass (COM) as reference point" (state.py docstring): the integrator adds
  force / m to the COM velocity and applies the torque about the COM.

Frames. Newton is Z-up by default, warpwater Y-up. The fixed rotation C = Rx(-90 deg),
(x, y, z)_newton -> (x, z, -y)_warpwater, maps positions, velocities and orientations
(q_w = C q_n) into warpwater's world, and C^T maps forces and torques back (a Y-up Newton
model, ``up_axis = 1``, uses C = I). The still water plane is warpwater's y = 0, i.e. Newton's
z = 0.

Samples. Each Newton shape (box, sphere, capsule along its local Z, mesh with its scale) of a
chosen body becomes one warpwater *proxy* body sampled as ``BodyBuilder`` samples its shapes,
with the body's mass shared by volume; the wrench on a proxy (about its own centre) is moved
to the Newton body's centre of mass, tau += r x F. Sample points can also be given explicitly
per body (``samples={body: (points, volumes)}`` in the body's frame). Sites are skipped; other
shape types (cylinder, cone, ellipsoid, planes, height fields) need explicit samples.

Stability. Newton integrates the buoyancy force explicitly, so the step must resolve the
heave frequency w = sqrt(rho g A / m): :meth:`apply` refuses ``dt * rate > max_rate_dt``
(default 1, half the semi-implicit Euler limit of 2), naming the largest dt; use Newton
substeps. The drag of a sample is capped at its mass share / dt (``buoyancy.py``).
"""

import math

import numpy as np
import warp as wp

from ..bodies import shapes
from ..bodies.buoyancy import eval_water_wrench
from ..bodies.builder import DEFAULT_ANGULAR_DRAG, DEFAULT_LINEAR_DRAG, DEFAULT_QUADRATIC_DRAG, BodyBuilder
from ..core import KERNEL_OPTIONS, WATER_DENSITY, WarpwaterError, check_finite, check_positive
from ..waves.base import WaveModel

wp.set_module_options(KERNEL_OPTIONS)

_S = math.sqrt(0.5)
ZUP_TO_YUP = (-_S, 0.0, 0.0, _S)
"""Quaternion (x, y, z, w) of C = Rx(-90 deg): Newton Z-up world -> warpwater Y-up world."""
_CAPSULE_Y_TO_Z = (_S, 0.0, 0.0, _S)
"""Rx(+90 deg): warpwater's capsule axis (local Y) onto Newton's capsule axis (local Z)."""


# --------------------------------------------------------------------------------------------
# host conversions (numpy, for inputs and tests)


def zup_to_yup(v) -> np.ndarray:
    """Vectors (..., 3) from Newton's Z-up world to warpwater's Y-up world: (x, y, z) -> (x, z, -y)."""
    v = np.asarray(v, dtype=np.float64)
    return np.stack([v[..., 0], v[..., 2], -v[..., 1]], axis=-1)


def yup_to_zup(v) -> np.ndarray:
    """Inverse of :func:`zup_to_yup`: (x, y, z) -> (x, -z, y)."""
    v = np.asarray(v, dtype=np.float64)
    return np.stack([v[..., 0], -v[..., 2], v[..., 1]], axis=-1)


# --------------------------------------------------------------------------------------------
# kernels


@wp.kernel
def newton_to_proxy(
    body_q: wp.array(dtype=wp.transform),
    body_qd: wp.array(dtype=wp.spatial_vector),
    body_com: wp.array(dtype=wp.vec3),
    proxy_body: wp.array(dtype=wp.int32),
    proxy_local: wp.array(dtype=wp.transform),
    frame: wp.quat,
    proxy_q: wp.array(dtype=wp.transform),
    proxy_qd: wp.array(dtype=wp.spatial_vector),
    proxy_arm: wp.array(dtype=wp.vec3),
):
    """Proxy pose and velocity in warpwater's world from the Newton body's state:
    X_p = C X_b X_local, v_p = C (v_com + omega x (x_p - x_com)), omega_p = C omega."""
    p = wp.tid()
    b = proxy_body[p]
    xb = body_q[b]
    xp = wp.transform_multiply(xb, proxy_local[p])
    pos = wp.transform_get_translation(xp)
    arm = pos - wp.transform_point(xb, body_com[b])
    qd = body_qd[b]
    w = wp.spatial_bottom(qd)
    v = wp.spatial_top(qd) + wp.cross(w, arm)
    proxy_q[p] = wp.transform(wp.quat_rotate(frame, pos), frame * wp.transform_get_rotation(xp))
    proxy_qd[p] = wp.spatial_vector(wp.quat_rotate(frame, v), wp.quat_rotate(frame, w))
    proxy_arm[p] = arm


@wp.kernel
def proxy_to_newton(
    proxy_f: wp.array(dtype=wp.spatial_vector),
    proxy_body: wp.array(dtype=wp.int32),
    proxy_arm: wp.array(dtype=wp.vec3),
    frame: wp.quat,
    body_f: wp.array(dtype=wp.spatial_vector),
):
    """Add each proxy's wrench to its Newton body: F_n = C^T F, tau_n = C^T tau + r x F_n
    (moved from the proxy centre to the body's centre of mass)."""
    p = wp.tid()
    f = proxy_f[p]
    force = wp.quat_rotate_inv(frame, wp.spatial_top(f))
    torque = wp.quat_rotate_inv(frame, wp.spatial_bottom(f)) + wp.cross(proxy_arm[p], force)
    wp.atomic_add(body_f, proxy_body[p], wp.spatial_vector(force, torque))


# --------------------------------------------------------------------------------------------
# the adapter


def _transform_multiply(a, b):
    """Host composition of (p, q xyzw) transforms: a * b."""
    pa, qa = np.asarray(a[:3], dtype=np.float64), np.asarray(a[3:], dtype=np.float64)
    pb, qb = np.asarray(b[:3], dtype=np.float64), np.asarray(b[3:], dtype=np.float64)
    u, w = qa[:3], qa[3]
    t = 2.0 * np.cross(u, pb)
    p = pa + pb + w * t + np.cross(u, t)
    q = np.concatenate([w * qb[:3] + qb[3] * u + np.cross(u, qb[:3]), [w * qb[3] - u @ qb[:3]]])
    return np.concatenate([p, q / np.linalg.norm(q)])


class NewtonBuoyancy:
    """Water wrench for Newton rigid bodies (see the module docstring).

    Args:
        model: a finalized ``newton.Model`` (its device is used).
        water: any warpwater :class:`~warpwater.waves.base.WaveModel`.
        bodies: Newton body indices to float (default: every body with a shape).
        samples: optional ``{body: (points (N, 3) [m], volumes (N,) [m^3])}`` or
            ``{body: {"points": ..., "volumes": ..., "cell_size": ...}}`` in the body's own
            frame (relative to its origin, Newton axes), replacing that body's shapes.
        samples_per_axis, sample_count: sampling grid per shape (as ``BodyBuilder``).
        water_density: rho [kg/m^3].
        linear_drag, quadratic_drag, angular_drag: lambda_1 [1/s], lambda_2 [1/m], lambda_3 [1/s].
        max_rate_dt: largest accepted dt times the fastest body rate (see Stability).

    Masses and shapes are read once here; build a new adapter after changing them.
    """

    def __init__(self, model, water: WaveModel, bodies=None, samples=None, samples_per_axis=4, sample_count=None,
                 water_density: float = WATER_DENSITY, linear_drag: float = DEFAULT_LINEAR_DRAG,
                 quadratic_drag: float = DEFAULT_QUADRATIC_DRAG, angular_drag: float = DEFAULT_ANGULAR_DRAG,
                 max_rate_dt: float = 1.0):
        try:
            import newton
        except ImportError as exc:  # pragma: no cover - exercised only without the extra
            raise WarpwaterError("NewtonBuoyancy needs Newton: pip install 'warpwater[newton]'") from exc
        if not isinstance(water, WaveModel):
            raise WarpwaterError(f"water must be a warpwater WaveModel instance, got {water!r}")
        self.model = model
        self.water = water
        water.require(("displacement", "normal", "velocity"))  # what the buoyancy samples (scene.BODY_WAVE_OUTPUTS)
        self.device = model.device
        self.water_density = float(check_positive("water_density", water_density))
        self.max_rate_dt = float(check_positive("max_rate_dt", max_rate_dt))
        up = int(model.up_axis)
        if up not in (1, 2):
            raise WarpwaterError(f"Newton model up_axis must be Y (1) or Z (2), got {up}")
        self.frame = wp.quat(*ZUP_TO_YUP) if up == 2 else wp.quat_identity()
        g = np.asarray(model.gravity.numpy(), dtype=np.float64).reshape(-1, 3)[0]
        self.gravity = float(np.linalg.norm(g))
        if self.gravity > 0.0 and abs(g[up] + self.gravity) > 1e-6 * self.gravity:
            raise WarpwaterError(f"Newton gravity {g.tolist()} must point along -{'YZ'[up - 1]} (the model's up axis)")

        shape_body = model.shape_body.numpy() if model.shape_count else np.zeros(0, np.int32)
        shape_type = model.shape_type.numpy() if model.shape_count else np.zeros(0, np.int32)
        shape_scale = model.shape_scale.numpy().astype(np.float64) if model.shape_count else np.zeros((0, 3))
        shape_xform = model.shape_transform.numpy().astype(np.float64) if model.shape_count else np.zeros((0, 7))
        shape_flags = model.shape_flags.numpy() if model.shape_count else np.zeros(0, np.int32)
        body_mass = model.body_mass.numpy().astype(np.float64)
        body_com = model.body_com.numpy().astype(np.float64)
        body_inertia = model.body_inertia.numpy().astype(np.float64)
        samples = dict(samples or {})
        if bodies is None:
            bodies = sorted(set(int(b) for b in shape_body if b >= 0) | set(int(b) for b in samples))
        bodies = [int(b) for b in bodies]
        for b in list(bodies) + list(samples):
            if not 0 <= int(b) < model.body_count:
                raise WarpwaterError(f"body index {b} is not a body of the Newton model (0..{model.body_count - 1})")
        if not bodies:
            raise WarpwaterError("no Newton body to float: the model has no body with a shape; pass bodies= and samples=")

        drag = dict(linear_drag=linear_drag, quadratic_drag=quadratic_drag, angular_drag=angular_drag)
        grid = dict(samples_per_axis=None if sample_count is not None else samples_per_axis, sample_count=sample_count)
        builder = BodyBuilder()
        proxy_body, proxy_local = [], []
        self.body_indices = bodies
        G = newton.GeoType
        for b in bodies:
            m = body_mass[b]
            if not m > 0.0:
                raise WarpwaterError(f"Newton body {b} has mass {m}; floating bodies need a positive mass")
            if b in samples:
                entry = samples[b]
                entry = entry if isinstance(entry, dict) else dict(zip(("points", "volumes"), entry))
                pts = check_finite(f"samples[{b}] points", entry["points"])
                if pts.ndim != 2 or pts.shape[1] != 3:
                    raise WarpwaterError(f"samples[{b}] points must have shape (N, 3), got {pts.shape}")
                builder.add_samples(pts - body_com[b], entry["volumes"], entry.get("cell_size"), mass=m,
                                    inertia=body_inertia[b], **drag)
                proxy_body.append(b)
                proxy_local.append(np.concatenate([body_com[b], [0.0, 0.0, 0.0, 1.0]]))
                continue
            mine = [s for s in np.nonzero(shape_body == b)[0] if not shape_flags[s] & int(newton.ShapeFlags.SITE)]
            if not mine:
                raise WarpwaterError(f"Newton body {b} has no collision shape; pass explicit samples={{{b}: ...}}")
            parts = []
            for s in mine:
                kind, sc = int(shape_type[s]), shape_scale[s]
                local = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0])
                if kind == G.BOX:
                    add, args, volume = builder.add_box, (sc,), 8.0 * sc[0] * sc[1] * sc[2]
                elif kind == G.SPHERE:
                    add, args, volume = builder.add_sphere, (sc[0],), shapes.sphere_properties(sc[0])[0]
                elif kind == G.CAPSULE:
                    add, args = builder.add_capsule, (sc[0], sc[1])
                    volume = shapes.capsule_properties(sc[0], sc[1])[0]
                    local[3:] = _CAPSULE_Y_TO_Z
                elif kind == G.MESH:
                    src = model.shape_source[s]
                    verts = np.asarray(src.vertices, dtype=np.float64) * sc
                    faces = np.asarray(src.indices, dtype=np.int64).reshape(-1, 3)
                    tm = shapes.load_mesh(verts, faces)
                    add, args, volume = builder.add_mesh, (verts, faces), float(tm.volume)
                    local[:3] = tm.center_mass
                else:
                    raise WarpwaterError(
                        f"Newton shape {s} of body {b} has type {G(kind).name}; the water coupling samples boxes, "
                        f"spheres, capsules and meshes: pass explicit samples={{{b}: (points, volumes)}}")
                parts.append((add, args, volume, _transform_multiply(shape_xform[s], local)))
            total = sum(p[2] for p in parts)
            for add, args, volume, local in parts:
                add(*args, mass=m * volume / total, **grid, **drag)
                proxy_body.append(b)
                proxy_local.append(local)
        self.proxy_model = builder.finalize(self.device)
        """warpwater :class:`~warpwater.bodies.model.BodyModel` of the proxies (one per shape)."""
        self.proxy_state = self.proxy_model.state()
        """Proxy poses/velocities (warpwater frame) and the last wrench and submerged volume."""
        self.proxy_body = wp.array(np.asarray(proxy_body, dtype=np.int32), dtype=wp.int32, device=self.device)
        """Newton body of each proxy, int32."""
        self.proxy_local = wp.array(np.asarray(proxy_local, dtype=np.float32), dtype=wp.transform, device=self.device)
        """Proxy frame (its centre of mass) in the Newton body's frame."""
        self._arm = wp.zeros(len(proxy_body), dtype=wp.vec3, device=self.device)
        self.rate = self.proxy_model.stiffness_rate(self.water_density, self.gravity)
        """Fastest explicit rate [1/s] of any proxy (heave, linear drag, angular damping)."""

    @property
    def max_dt(self) -> float:
        """Largest dt [s] :meth:`apply` accepts: max_rate_dt / rate."""
        return self.max_rate_dt / self.rate if self.rate > 0.0 else math.inf

    def apply(self, state, t: float, dt: float = 0.0, body_f=None) -> None:
        """Add the water wrench at time ``t`` [s] to ``body_f`` (default ``state.body_f``).

        Args:
            state: ``newton.State`` whose ``body_q``/``body_qd`` are read.
            t: time [s] the waves are sampled at.
            dt: the step [s] the wrench is used for: > 0 caps drag (buoyancy.py) and checks
                stability (refused beyond :attr:`max_dt`); 0 evaluates without either.
            body_f: ``wp.array(dtype=wp.spatial_vector)`` to add into (Newton's convention:
                world frame, force then torque about the centre of mass).
        """
        t = float(check_finite("t", t))
        dt = float(check_finite("dt", dt))
        if dt < 0.0:
            raise WarpwaterError(f"dt must be >= 0 [s], got {dt}")
        if dt > self.max_dt:
            raise WarpwaterError(
                f"dt={dt:g} s is beyond the explicit buoyancy bound: the fastest body rate is {self.rate:.4g} 1/s "
                f"(heave w = sqrt(rho g A / m)), so dt must be <= {self.max_dt:.4g} s (max_rate_dt={self.max_rate_dt:g}); "
                "use more Newton substeps")
        target = state.body_f if body_f is None else body_f
        if target is None:
            raise WarpwaterError("state.body_f is None: the Newton model has no bodies to apply forces to")
        n = self.proxy_model.body_count
        ps = self.proxy_state
        wp.launch(newton_to_proxy, dim=n, device=self.device,
                  inputs=[state.body_q, state.body_qd, self.model.body_com, self.proxy_body, self.proxy_local,
                          self.frame],
                  outputs=[ps.body_q, ps.body_qd, self._arm])
        self.water.update(t, self.device)  # the FFT ocean transforms here; a no-op for analytic waves
        eval_water_wrench(self.proxy_model, self.water, ps, t, self.water_density, self.gravity, dt)
        wp.launch(proxy_to_newton, dim=n, device=self.device,
                  inputs=[ps.body_f, self.proxy_body, self._arm, self.frame], outputs=[target])


__all__ = ["NewtonBuoyancy", "ZUP_TO_YUP", "newton_to_proxy", "proxy_to_newton", "yup_to_zup", "zup_to_yup"]

"""BodySolver: semi-implicit Euler for rigid bodies floating on a wave model.

One substep of length h, for every body (world frame, centre-of-mass origin):

    F, tau  = water wrench at (x, q, v, omega, t)            (buoyancy.eval_water_wrench)
              + external wrench (state_in.body_f_ext: thrust, control; zero by default)
    v      += h (F / m + g)                                  (velocity first ...)
    omega  += h I_w^-1 (tau - omega x I_w omega),  I_w = R I_body R^T   (gyroscopic term optional)
    x      += h v                                            (... then position, with the new velocity)
    q      <- normalize(q + h/2 (omega, 0) * q)

Stability. The buoyancy force is an explicit spring: a body with waterplane area A and
mass m heaves with natural frequency w = sqrt(rho g A / m), and semi-implicit Euler on
x'' = -w² x is stable only for w h < 2 (its frequency error is (w h)² / 24). Linear drag is
an explicit damper with rate rho lambda_1 V_sub / m, stable for h times the rate < 2.
The solver therefore **auto-substeps**: with the per-body bound

    r = max(sqrt(rho g A_max / m), rho lambda_1 V / m, lambda_3)

(A_max an upper bound on any waterplane section, ``shapes.waterplane_area_bound``), each step
uses n = max(substeps, ceil(dt r_max / max_rate_dt)) substeps, so that h r <= max_rate_dt
(default 0.5: 4x inside the heave stability limit, heave frequency error ~1%). Roll and pitch
rates of ordinary shapes are at most about the heave rate and fall inside that margin.
Quadratic drag is kept stable by the per-sample cap described in ``buoyancy.py``. If n would
exceed ``max_substeps`` the step is refused with an error naming dt and the bound.

The step performs no host readbacks (the substep count depends on host data only), so it
can be captured in a CUDA graph for a fixed dt.
"""

import math

import warp as wp

from ..core import GRAVITY, KERNEL_OPTIONS, WATER_DENSITY, WarpwaterError, check_finite, check_int, check_positive
from ..waves.base import WAVE_OUTPUTS, WaveModel
from .buoyancy import check_water, eval_water_wrench
from .model import BodyModel
from .state import BodyState

wp.set_module_options(KERNEL_OPTIONS)


@wp.kernel
def integrate_bodies(
    body_f: wp.array(dtype=wp.spatial_vector),
    body_f_ext: wp.array(dtype=wp.spatial_vector),
    body_inv_mass: wp.array(dtype=float),
    body_inertia: wp.array(dtype=wp.mat33),
    body_inv_inertia: wp.array(dtype=wp.mat33),
    gravity: wp.vec3,
    dt: float,
    gyroscopic: int,
    body_q: wp.array(dtype=wp.transform),
    body_qd: wp.array(dtype=wp.spatial_vector),
):
    """One semi-implicit Euler substep, in place on ``body_q`` and ``body_qd``, under the water
    wrench ``body_f`` plus the external wrench ``body_f_ext``."""
    i = wp.tid()
    pose = body_q[i]
    x = wp.transform_get_translation(pose)
    q = wp.transform_get_rotation(pose)
    qd = body_qd[i]
    v = wp.spatial_top(qd)
    w = wp.spatial_bottom(qd)
    f = body_f[i] + body_f_ext[i]
    force = wp.spatial_top(f)
    torque = wp.spatial_bottom(f)

    rot = wp.quat_to_matrix(q)
    rot_t = wp.transpose(rot)
    if gyroscopic != 0:
        torque = torque - wp.cross(w, rot * (body_inertia[i] * (rot_t * w)))

    v = v + dt * (force * body_inv_mass[i] + gravity)
    w = w + dt * (rot * (body_inv_inertia[i] * (rot_t * torque)))
    x = x + dt * v
    q = wp.normalize(q + (0.5 * dt) * (wp.quat(w[0], w[1], w[2], 0.0) * q))

    body_q[i] = wp.transform(x, q)
    body_qd[i] = wp.spatial_vector(v, w)


WATER_OUTPUTS = ("displacement", "normal", "velocity")
"""What a bodies step reads of its water model (``water_query`` inverts the displacement with its
derivatives; buoyancy and drag use the normal and the water velocity)."""


class BodySolver:
    """Steps a :class:`BodyModel` on a wave model (see the module docstring for the scheme).

    Args:
        substeps: minimum substeps per :meth:`step` (>= 1); more are added automatically
            when dt exceeds the stability bound.
        water_density: rho [kg/m^3].
        gravity: g [m/s^2], acting along -Y.
        max_rate_dt: largest allowed h r (substep times fastest explicit rate), in (0, 2).
        max_substeps: refuse a step needing more substeps than this.
        gyroscopic: include the explicit gyroscopic torque -omega x I omega.
    """

    def __init__(self, substeps: int = 1, water_density: float = WATER_DENSITY, gravity: float = GRAVITY,
                 max_rate_dt: float = 0.5, max_substeps: int = 64, gyroscopic: bool = True):
        self.substeps = check_int("substeps", substeps, 1, 100000)
        self.water_density = float(check_positive("water_density", water_density))
        self.gravity = float(check_positive("gravity", gravity, allow_zero=True))
        rate = float(check_positive("max_rate_dt", max_rate_dt))
        if rate >= 2.0:
            raise WarpwaterError(
                f"max_rate_dt must be in (0, 2) (semi-implicit Euler diverges at w h >= 2), got {rate}")
        self.max_rate_dt = rate
        self.max_substeps = check_int("max_substeps", max_substeps, 1, 1000000)
        self.gyroscopic = bool(gyroscopic)

    # -- planning -----------------------------------------------------------------------------
    def substeps_for(self, model: BodyModel, dt: float) -> int:
        """Substeps used for a step of ``dt`` [s]: max(substeps, ceil(dt r_max / max_rate_dt))."""
        dt = self._check_dt(dt)
        rate = model.stiffness_rate(self.water_density, self.gravity)
        needed = max(self.substeps, int(math.ceil(dt * rate / self.max_rate_dt - 1e-9)))
        if needed > self.max_substeps:
            raise WarpwaterError(
                f"dt={dt:g} s needs {needed} substeps (fastest body rate {rate:.4g} 1/s, e.g. heave "
                f"w = sqrt(rho g A / m); semi-implicit Euler needs dt/substeps * rate <= max_rate_dt="
                f"{self.max_rate_dt:g}) but max_substeps={self.max_substeps}; use dt <= "
                f"{self.max_substeps * self.max_rate_dt / rate:.4g} s or raise max_substeps")
        return needed

    @staticmethod
    def _check_dt(dt) -> float:
        dt = check_finite("dt", dt)
        if dt.ndim != 0 or dt <= 0.0:
            raise WarpwaterError(f"dt must be a finite time step > 0 [s], got {dt!r}")
        return float(dt)

    def _check_state(self, model: BodyModel, state, name: str):
        if not isinstance(state, BodyState):
            raise WarpwaterError(f"{name} must be a BodyState (from model.state()), got {type(state).__name__}")
        if state.body_count != model.body_count:
            raise WarpwaterError(
                f"{name} holds {state.body_count} bodies but the model has {model.body_count}; "
                "make states with model.state()")
        if state.body_q.device != model.device:
            raise WarpwaterError(f"{name} lives on {state.body_q.device} but the model on {model.device}")

    # -- stepping -----------------------------------------------------------------------------
    def eval_forces(self, model: BodyModel, water_model: WaveModel, state: BodyState, t: float = 0.0) -> None:
        """Fill ``state.body_f`` (water wrench) and ``state.body_submerged_volume`` at time ``t``
        without moving anything (no drag cap)."""
        check_water(model, water_model)
        self._check_state(model, state, "state")
        t = float(check_finite("t", t))
        eval_water_wrench(model, water_model, state, t, self.water_density, self.gravity, 0.0)

    def step(self, model: BodyModel, water_model: WaveModel, state_in: BodyState, state_out: BodyState,
             dt: float, t: float = 0.0) -> None:
        """Advance ``state_in`` at time ``t`` [s] by ``dt`` [s] into ``state_out``.

        ``state_in`` is left unchanged unless it is ``state_out``. ``state_out.body_f`` and
        ``state_out.body_submerged_volume`` hold the values of the last substep. The water model is
        brought to time ``t`` first (``water_model.update(t)``: a no-op for analytic waves; the
        FFT ocean transforms its spectrum once per step, unless it is already at ``t``) and its
        maps are held over the substeps. A water model whose outputs other consumers limited
        (:meth:`~warpwater.waves.base.WaveModel.require`) is required :data:`WATER_OUTPUTS` too.

        ``state_in.body_f_ext`` (external wrench) is added in every substep. A batched model
        (``bodies.worlds.build_worlds``) takes a :class:`~warpwater.waves.world_seas.WorldSeas`
        of as many worlds; every world gets the same substep count (the largest any body needs),
        so a world stepped alone with the same substeps gives the same result.
        """
        if not isinstance(model, BodyModel):
            raise WarpwaterError(f"model must be a BodyModel (from BodyBuilder.finalize()), got {type(model).__name__}")
        check_water(model, water_model)
        self._check_state(model, state_in, "state_in")
        self._check_state(model, state_out, "state_out")
        t = float(check_finite("t", t))
        n = self.substeps_for(model, dt)
        dt = float(dt)
        if state_out is not state_in:
            wp.copy(state_out.body_q, state_in.body_q)
            wp.copy(state_out.body_qd, state_in.body_qd)
            wp.copy(state_out.body_f_ext, state_in.body_f_ext)  # the wrench stays on through s0 / s1 swaps
        if model.body_count == 0:
            return
        if water_model.required_outputs != frozenset(WAVE_OUTPUTS):  # limited by its other consumers
            water_model.require(WATER_OUTPUTS)
        water_model.update(t, model.device)
        h = dt / n
        g = wp.vec3(0.0, -self.gravity, 0.0)
        for k in range(n):
            eval_water_wrench(model, water_model, state_out, t + k * h, self.water_density, self.gravity, h)
            wp.launch(integrate_bodies, dim=model.body_count, device=model.device,
                      inputs=[state_out.body_f, state_in.body_f_ext, model.body_inv_mass, model.body_inertia,
                              model.body_inv_inertia, g, h, int(self.gyroscopic)],
                      outputs=[state_out.body_q, state_out.body_qd])

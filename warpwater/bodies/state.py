"""Time-varying data of floating bodies (Newton-style ``State``)."""

import warp as wp


class BodyState:
    """Poses, velocities and water wrenches of all bodies at one instant.

    Made by :meth:`BodyModel.state`, which clones the model's initial pose and velocity.
    Names and dtypes follow Newton's ``State`` so the arrays can be handed over later; unlike
    Newton, the body frame origin is always the centre of mass.
    """

    def __init__(self, body_q: wp.array, body_qd: wp.array, device):
        n = body_q.shape[0]
        self.body_q: wp.array = body_q
        """Body frame pose in world [m, unit quaternion (x, y, z, w)], shape (body_count,),
        dtype ``wp.transform``. The frame origin is the centre of mass."""
        self.body_qd: wp.array = body_qd
        """Spatial velocity, shape (body_count,), dtype ``wp.spatial_vector``: first three
        entries the linear velocity [m/s] of the centre of mass, last three the angular
        velocity [rad/s], both in world frame (Newton 1.x convention)."""
        self.body_f: wp.array = wp.zeros(n, dtype=wp.spatial_vector, device=device)
        """Water wrench of the last (sub)step, shape (body_count,), dtype ``wp.spatial_vector``:
        first three entries force [N], last three torque [N m] about the centre of mass, world
        frame (Newton's (force, torque) order). Buoyancy + drag + angular damping; gravity is
        not included (the integrator adds m g)."""
        self.body_submerged_volume: wp.array = wp.zeros(n, dtype=float, device=device)
        """Submerged volume V_sub [m^3] of the last (sub)step, shape (body_count,), float32."""
        self.body_f_ext: wp.array = wp.zeros(n, dtype=wp.spatial_vector, device=device)
        """External wrench (force [N], torque [N m]; world frame, at the centre of mass), shape
        (body_count,), ``wp.spatial_vector``: thrust, control. ``BodySolver.step`` adds the
        ``state_in`` one to the water wrench in every substep; zero unless set."""

    @property
    def body_count(self) -> int:
        return self.body_q.shape[0]

    def assign(self, other: "BodyState") -> None:
        """Copy ``other``'s arrays into this state (no reallocation)."""
        wp.copy(self.body_q, other.body_q)
        wp.copy(self.body_qd, other.body_qd)
        wp.copy(self.body_f, other.body_f)
        wp.copy(self.body_submerged_volume, other.body_submerged_volume)
        wp.copy(self.body_f_ext, other.body_f_ext)

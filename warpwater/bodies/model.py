"""Static data of floating bodies (Newton-style ``Model``), made by ``BodyBuilder.finalize``."""

import numpy as np
import warp as wp

from .state import BodyState


class BodyModel:
    """Masses, inertias, buoyancy samples and drag coefficients of a set of rigid bodies.

    All ``body_*`` arrays have shape (body_count,), all ``sample_*`` arrays shape
    (sample_count,); the samples of body b are ``sample_*[body_sample_start[b]:body_sample_start[b+1]]``.
    The body frame has its origin at the centre of mass (see ``shapes.py``).
    """

    def __init__(self, device):
        self.device = device
        """Warp device holding every array."""
        self.body_count: int = 0
        self.sample_count: int = 0

        self.body_mass: wp.array | None = None
        """Mass m [kg], float32."""
        self.body_inv_mass: wp.array | None = None
        """1 / m [1/kg], float32."""
        self.body_inertia: wp.array | None = None
        """Inertia tensor about the centre of mass, body frame [kg m²], ``wp.mat33``."""
        self.body_inv_inertia: wp.array | None = None
        """Inverse inertia tensor, body frame [1/(kg m²)], ``wp.mat33``."""
        self.body_volume: wp.array | None = None
        """Shape volume V [m^3] (= sum of the body's sample volumes), float32."""
        self.body_cell_size: wp.array | None = None
        """Size of the body's sampling cells along its local axes [m], ``wp.vec3``."""
        self.body_linear_drag: wp.array | None = None
        """Linear drag rate lambda_1 [1/s]: F_i = -rho lambda_1 V_sub,i v_rel,i, float32."""
        self.body_quadratic_drag: wp.array | None = None
        """Quadratic drag coefficient lambda_2 [1/m]: F_i = -rho lambda_2 V_sub,i |v_rel,i| v_rel,i, float32."""
        self.body_angular_drag: wp.array | None = None
        """Angular damping rate lambda_3 [1/s]: tau = -lambda_3 (V_sub / V) I_world omega, float32."""
        self.body_world: wp.array | None = None
        """World of each body, int32: which sea of a :class:`~warpwater.waves.world_seas.WorldSeas`
        it floats on (all 0 in a model of one world; ``bodies.worlds.build_worlds``)."""
        self.world_count: int = 0
        """Worlds of a batched model (``build_worlds``); 0: a plain model, stepped on one wave model."""
        self.world_body_count: int = 0
        """Bodies per world of a batched model (world w holds bodies [w n, (w + 1) n))."""
        self.body_sample_start: wp.array | None = None
        """First sample of each body, shape (body_count + 1,), int32."""

        self.sample_body: wp.array | None = None
        """Body owning each sample, int32."""
        self.sample_point: wp.array | None = None
        """Sample point in the body frame [m], ``wp.vec3``."""
        self.sample_volume: wp.array | None = None
        """Volume represented by the sample [m^3], float32."""
        self.sample_scratch: tuple | None = None
        """(wrench, V_sub) per sample, the CPU buoyancy pass's scratch (``buoyancy.py``; first use)."""

        self.body_hull: wp.array | None = None
        """1 where the body's buoyancy comes from its hull triangles (sphere, capsule, mesh;
        ``hull.py``), 0 where it comes from its samples (box, ``add_samples``), int32."""
        self.hull_vertex_count: int = 0
        self.hull_triangle_count: int = 0
        self.hull_vertex: wp.array | None = None
        """Hull vertices in the body frame [m], ``wp.vec3`` (all bodies' hulls concatenated)."""
        self.hull_vertex_body: wp.array | None = None
        """Body owning each hull vertex, int32."""
        self.hull_triangle: wp.array | None = None
        """Hull triangles (outward wound) as indices into ``hull_vertex``, ``wp.vec3i``."""
        self.hull_triangle_body: wp.array | None = None
        """Body owning each hull triangle, int32."""
        self.hull_r: wp.array | None = None
        """Scratch: hull vertex offsets R p from the centre of mass of the last evaluation [m]."""
        self.hull_depth: wp.array | None = None
        """Scratch: hull vertex depths eta - y of the last evaluation [m]."""
        self.host_hull_triangles: np.ndarray = np.zeros(0, dtype=np.int64)
        """Hull triangles per body (0: buoyancy from the samples)."""

        self.body_q: wp.array | None = None
        """Initial pose (see :attr:`BodyState.body_q`)."""
        self.body_qd: wp.array | None = None
        """Initial spatial velocity (see :attr:`BodyState.body_qd`)."""

        # host-side copies (builder order) for names, USD output and substep planning
        self.body_name: list[str | None] = []
        """Optional names given to the builder."""
        self.body_shape: list[dict] = []
        """Shape description per body: {"type": "box" | "sphere" | "capsule" | "mesh", ...}."""
        self.body_com_offset: np.ndarray = np.zeros((0, 3))
        """Centre of mass in the shape's own coordinates [m] (non-zero only for meshes), (body_count, 3)."""
        self.host_mass: np.ndarray = np.zeros(0)
        self.host_volume: np.ndarray = np.zeros(0)
        self.host_waterplane_bound: np.ndarray = np.zeros(0)
        """Upper bound on each body's waterplane area [m²] (see ``shapes.waterplane_area_bound``)."""
        self.host_linear_drag: np.ndarray = np.zeros(0)
        self.host_angular_drag: np.ndarray = np.zeros(0)

    def state(self) -> BodyState:
        """A new :class:`BodyState` holding copies of the initial pose and velocity."""
        return BodyState(wp.clone(self.body_q), wp.clone(self.body_qd), self.device)

    def heave_frequency_bound(self, water_density: float, gravity: float) -> np.ndarray:
        """Upper bound on each body's heave natural frequency w = sqrt(rho g A / m) [rad/s]."""
        if self.body_count == 0:
            return np.zeros(0)
        return np.sqrt(water_density * gravity * self.host_waterplane_bound / self.host_mass)

    def stiffness_rate(self, water_density: float, gravity: float) -> float:
        """Fastest explicit rate [1/s] of any body: max of the heave frequency bound, the
        linear-drag rate rho lambda_1 V / m and the angular damping rate lambda_3."""
        if self.body_count == 0:
            return 0.0
        heave = self.heave_frequency_bound(water_density, gravity)
        drag = water_density * self.host_linear_drag * self.host_volume / self.host_mass
        return float(np.max(np.maximum(np.maximum(heave, drag), self.host_angular_drag)))

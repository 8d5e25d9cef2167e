"""Floating bodies <-> dynamic wave layer: wave sources from displaced volume, two-way coupling.

Source (issue 17, point 2). A body displaces, per buoyancy sample i (``buoyancy.py``), the volume
V_i = f_i V_cell,i of its cell below the *base* surface eta_0 (the sea without the dynamic layer),
found exactly as the solver finds it: ``water_query.height_at`` of the base model at the sample's
world (x, z), then ``cell_cut.cuboid_cut`` against the tangent plane there. The displaced volume
is a distribution D = sum_i V_i delta(x - x_i) over the surface. Water is incompressible, so the
water the body pushes aside must appear as surface: over one step the layer's height gains

    dh = S_a * (D_new - D_old),   i.e.   sum_ij dh_ij dx^2 = V_new - V_old = +dV_displaced    (1)

(S_a: each sample's volume spread by a Gaussian of radius a_i = max(spread dx, cell size of the
body), ``waves.dynamic.sources``, normalised on the grid so (1) holds to float32 rounding). A body
pushed down by dz raises the water by A dz; a body moving sideways at speed U puts a source
-U . grad D at its bow (water rises ahead) and a sink at its stern: Michell's thin-ship source
distribution, q = dD/dt, as a surface volume flux. A body at rest on still water has D_new = D_old
exactly, and the layer receives exactly 0 (``spread_volume_change`` differences per cell).

Why V against the base surface, and why +dV. The body feels the layer through its buoyancy,
rho g (V_sub against eta_0 + h): a layer height h under its footprint adds rho g int_fp h dA. The
work of that force on a body moving by dz is W = rho g dz int_fp h dA, and the source (1) changes
the layer's energy (per density, g/2 int h^2) by g int h dh = -W / rho to first order (dh = -A dz
spread over the footprint): what the body loses the waves gain. The opposite sign (a depression
where the body pushes in) would make both gain energy (self-excitation), and measuring V against
eta_0 + h would feed the layer's own height back into its source (exponential growth).

Coupled step (``CoupledStep.step``, issue 17, point 3), per layer step dt_l, at t_n = layer's state
time:

    1. bodies: ``BodySolver.step(model, base + layer, s_n -> s_n+1, dt_l, t_n)`` - buoyancy and drag
       sample base + dynamic water (maps of the layer at t_n, held over the solver's substeps);
    2. displacement: V_i and x_i of every sample from s_n+1 against the base at t_n+1;
    3. source: h += strength S_a (D_n+1 - D_n) (eq. 1), at the layer's state time t_n;
    4. layer: one step, t_n -> t_n+1 (propagation, absorption, damping).

A step of dt = k dt_l runs this k times (dt must be a whole number of layer steps).

Hull foam (issue 17, point 4; ``hull_foam`` = F [1/m], the layer needs ``enable_foam``). Where the
hull pierces the surface and moves through the water it churns up foam: in step 3, every sample i
of s_n+1 near the base surface puts down the foam area

    A_i = F dt_l |u_i| max(0, 1 - |d_i| / e_i) V_i / e_i                                      (2)

(u_i = v + omega x r_i - u_water: the hull point's velocity relative to the base water there;
d_i the depth of the sample centre below the base surface's tangent plane, e_i the sample cell's
extent along its normal, V_i the sample's volume), spread by a normalised Gaussian of the source
radius a_i (``DynamicFoam.deposit``). For an upright hull the hats max(0, 1 - |d| / e) of a
sample column e apart sum to 1 wherever the waterline lies between the column's top and bottom
sample centres (less within half a cell of the hull's top or bottom, and a top awash by less than
a cell still counts), so the foam area put down per step is F dt_l int_wp |u| dA over the
waterplane (tilted hulls: on average over the lattice): coverage grows by F |u| dt_l per step
under the waterline footprint, the layer's step then decays it (half-life), so a hull at speed U
leaves a trail halving every U T_half behind it.
A body at rest on still water has u = 0 and puts down nothing (exactly).

Stability. The layer step is unconditionally stable; the explicit coupling is not: within step 1
the body feels the layer's height frozen at t_n, so the hump it raised acts as an extra, lagged
spring (up to rho g A while the displaced water is still under the footprint) on top of the
hydrostatic rho g A. Measured (docs/dynamic_waves.md, "Two-way coupling"): a heaving box (omega_0 =
sqrt(rho g A / m) = 6.26 rad/s) is stable up to dt_l = 0.07 s (omega_0 dt_l = 0.44) and grows
without bound from dt_l = 0.08 s (0.50), on 64^2 and 128^2 grids alike; a 2 x 2 m box and a
lighter one (8.86 rad/s) go at the same omega_0 dt_l, a heavier one (4.18 rad/s) later.
``CoupledStep`` refuses a layer with dt_l > ``MAX_OMEGA_DT`` / omega_max (omega_max =
``BodyModel.heave_frequency_bound``, an upper bound on omega_0: 6.93 rad/s for that box, limit
0.05 s) and says which dt to use; it does not substep, because the layer's dt is fixed when the
layer is built.

Resolution: the radiation damping converges once the layer resolves the radiated wavelength
lambda_0 = 2 pi g / omega_0^2, dx <= lambda_0 / 10; a coarser layer under-damps (measured
0.10 / 0.35 / 0.46 1/s at lambda_0 / dx = 3 / 6 / 12 for the box above).
"""

import functools
import math

import numpy as np
import warp as wp

from ..core import KERNEL_OPTIONS, WarpwaterError, check_finite, check_range
from ..waves.base import LayeredWaves, WaveModel
from ..waves.dynamic import DynamicWaves
from ..waves.dynamic.sources import max_source_radius
from ..waves.flat import FlatWater
from .cell_cut import cell_edge_heights, cuboid_cut
from .integrator import BodySolver
from .model import BodyModel
from .state import BodyState
from .water_query import height_at

wp.set_module_options(KERNEL_OPTIONS)

MAX_OMEGA_DT = 0.35
"""Largest omega_max dt_l a ``CoupledStep`` accepts: ~1.5x below the measured onset of instability of
a heaving box (omega_max dt_l between 0.49 and 0.55, module docstring)."""

STEP_TOLERANCE = 1e-6
"""dt / dt_l and (t - t_n) / dt_l must be whole numbers to this fraction of a layer step."""


@functools.cache
def displacement_kernel(params_type, sample_func):
    """Kernel writing each sample's world (x, z), displaced volume V_i below the base surface and
    hull-foam area A_i (eq. 2)."""
    query = height_at(params_type, sample_func)

    def sample_displacement(
        params: params_type,
        t: float,
        strength: float,
        foam_scale: float,
        body_q: wp.array(dtype=wp.transform),
        body_qd: wp.array(dtype=wp.spatial_vector),
        sample_body: wp.array(dtype=wp.int32),
        sample_point: wp.array(dtype=wp.vec3),
        sample_volume: wp.array(dtype=float),
        body_cell_size: wp.array(dtype=wp.vec3),
        out_xz: wp.array(dtype=wp.vec2),
        out_volume: wp.array(dtype=float),
        out_source: wp.array(dtype=float),
        out_foam: wp.array(dtype=float),
    ):
        i = wp.tid()
        b = sample_body[i]
        pose = body_q[b]
        rot = wp.quat_to_matrix(wp.transform_get_rotation(pose))
        com = wp.transform_get_translation(pose)
        r = rot * sample_point[i]
        p = com + r
        water = query(params, wp.vec2(p[0], p[2]), t)
        c = body_cell_size[b]
        n = water.normal
        w = cell_edge_heights(n, rot, c)
        depth = n[1] * (water.height - p[1])
        frac = cuboid_cut(w, depth)[3]
        v = wp.max(frac, 0.0) * sample_volume[i]
        out_xz[i] = wp.vec2(p[0], p[2])
        out_volume[i] = v
        out_source[i] = strength * v
        # hull foam (eq. 2): A_i = foam_scale |u_body - u_water| max(0, 1 - |depth| / e) V_i / e
        a = float(0.0)
        if foam_scale > 0.0:
            e = wp.abs(w[0]) + wp.abs(w[1]) + wp.abs(w[2])
            hat = wp.max(1.0 - wp.abs(depth) / e, 0.0)
            if hat > 0.0:
                qd = body_qd[b]
                u = wp.spatial_top(qd) + wp.cross(wp.spatial_bottom(qd), r) - water.velocity
                a = foam_scale * wp.length(u) * hat * sample_volume[i] / e
        out_foam[i] = a

    return wp.kernel(sample_displacement, module="unique", module_options=KERNEL_OPTIONS)


def _base_layers(base: WaveModel | None) -> list[WaveModel]:
    if base is None:
        return [FlatWater()]
    if isinstance(base, DynamicWaves):
        raise WarpwaterError("base must be the sea without the dynamic layer (the layer is passed as layer)")
    if isinstance(base, LayeredWaves):
        if any(isinstance(x, DynamicWaves) for x in base.layers):
            raise WarpwaterError("base must not contain the dynamic layer (pass it as layer)")
        return list(base.layers)
    if not isinstance(base, WaveModel):
        raise WarpwaterError(f"base must be a warpwater WaveModel or None (still water), got {base!r}")
    return [base]


class CoupledStep:
    """Two-way coupling of floating bodies and a :class:`~warpwater.waves.dynamic.DynamicWaves` layer.

    Args:
        solver: the :class:`BodySolver` stepping the bodies.
        model: their :class:`BodyModel`.
        layer: the dynamic layer (its dt is the coupling step dt_l).
        base: the sea under the layer (any wave model; None = still water at y = 0). Bodies float
            on ``self.water`` = base + layer; their displacement is measured against the base.
        strength: source scale in [0, 1]: 1 = the displaced volume (eq. 1 of the module docstring);
            0 = one-way (bodies feel the layer, radiate nothing). Above 1 the waves would gain more
            energy than the bodies lose (the energy argument of the module docstring), so it is refused.
        spread: smallest source radius in layer cells (>= 0.5); a body's samples spread over
            max(spread dx, its cell size).
        hull_foam: F [1/m] >= 0, foam coverage put down under the waterline per metre the hull
            moves through the water (eq. 2; F |u| is the rate [1/s] at speed |u|); 0 = none, > 0
            needs a layer with foam (``layer.enable_foam``).

    ``step(state_in, state_out, dt, t)`` follows the order of the module docstring. The stepper
    remembers the displacement of the last ``state_out``; a ``state_in`` that is another object
    is sampled first (no source for that jump). ``reset()`` forgets it.
    """

    def __init__(self, solver: BodySolver, model: BodyModel, layer: DynamicWaves, base: WaveModel | None = None,
                 strength: float = 1.0, spread: float = 1.0, hull_foam: float = 0.0):
        if not isinstance(solver, BodySolver):
            raise WarpwaterError(f"solver must be a BodySolver, got {type(solver).__name__}")
        if not isinstance(model, BodyModel):
            raise WarpwaterError(f"model must be a BodyModel (from BodyBuilder.finalize()), got {type(model).__name__}")
        if not isinstance(layer, DynamicWaves):
            raise WarpwaterError(f"layer must be a DynamicWaves layer, got {type(layer).__name__}")
        self.strength = float(check_range("strength", strength, 0.0, 1.0))
        self.spread = float(check_range("spread", spread, 0.5))
        self.hull_foam = float(check_range("hull_foam", hull_foam, 0.0))
        if self.hull_foam > 0.0 and layer.foam is None:
            raise WarpwaterError("hull_foam > 0 needs a layer with foam: call layer.enable_foam() first")
        self.solver, self.model, self.layer = solver, model, layer
        self.base_layers = _base_layers(base)
        self.base = self.base_layers[0] if len(self.base_layers) == 1 else LayeredWaves(self.base_layers)
        self.water = LayeredWaves([*self.base_layers, layer])
        """The water the bodies float on (and a renderer should draw): base + dynamic layer."""
        limit = self.max_layer_dt()
        if layer.dt > limit:
            raise WarpwaterError(
                f"layer dt = {layer.dt:g} s is above the coupling's stability limit {limit:.4g} s "
                f"(omega dt <= {MAX_OMEGA_DT:g} for the fastest body heave omega = {MAX_OMEGA_DT / limit:.4g} rad/s); "
                f"build the layer with DynamicWaves(dt <= {limit:.4g}) (the coupling does not substep)")
        if model.device != layer.device:
            raise WarpwaterError(f"layer lives on {layer.device} but the bodies on {model.device}; build both on one device")
        d = model.device
        ns = model.sample_count
        self._xz = [wp.zeros(ns, dtype=wp.vec2, device=d) for _ in range(2)]
        self._vol = [wp.zeros(ns, dtype=float, device=d) for _ in range(2)]
        self._src = [wp.zeros(ns, dtype=float, device=d) for _ in range(2)]
        self._radius = wp.array(self._sample_radii(), dtype=float, device=d)
        self._foam_area = wp.zeros(ns, dtype=float, device=d)
        self._cur = 0
        self._last_state = None
        self._last_time = None

    # -- limits -----------------------------------------------------------------------------------
    def max_layer_dt(self) -> float:
        """Largest layer dt [s] the coupling accepts: ``MAX_OMEGA_DT`` / omega_max (inf without bodies)."""
        w = self.model.heave_frequency_bound(self.solver.water_density, self.solver.gravity)
        if w.size == 0 or float(w.max()) <= 0.0:
            return math.inf
        return MAX_OMEGA_DT / float(w.max())

    def _sample_radii(self) -> np.ndarray:
        if self.model.sample_count == 0:
            return np.zeros(0)
        cell = self.model.body_cell_size.numpy().astype(np.float64)
        body = self.model.sample_body.numpy()
        per_body = np.maximum(self.spread * self.layer.cell, np.maximum(cell[:, 0], cell[:, 2]))
        hi = max_source_radius(self.layer)
        if np.any(per_body > hi):
            raise WarpwaterError(
                f"spread: a body's source radius {per_body.max():.4g} m (its sample cell, or spread x the layer's "
                f"{self.layer.cell:.4g} m cells) is above the layer's largest source radius {hi:.4g} m; use more "
                "samples per axis, a smaller spread or a coarser layer")
        return per_body[body]

    # -- the coupled step -------------------------------------------------------------------------
    def reset(self) -> None:
        """Forget the remembered displacement (the next step samples its state_in first)."""
        self._last_state = None
        self._last_time = None

    def sample(self, state: BodyState, t: float) -> None:
        """Sample every body's displacement in ``state`` at time ``t`` (eq. 1's D) as the new
        reference, without a source."""
        self._measure(state, t, self._cur)
        self._last_state = state
        self._last_time = float(t)

    def displaced_volume(self) -> np.ndarray:
        """Per body, the displaced volume [m^3] below the base surface of the last sample (reads back)."""
        vol = self._vol[self._cur].numpy().astype(np.float64)
        return np.bincount(self.model.sample_body.numpy(), weights=vol, minlength=self.model.body_count)

    def radiate(self, state: BodyState, t: float) -> None:
        """Steps 2-3: sample ``state`` at ``t`` and add strength S_a (D_new - D_old) to the layer
        (D_old: the last sample), and with ``hull_foam`` the foam of eq. 2; ``state`` becomes the
        reference."""
        new = 1 - self._cur
        self._measure(state, t, new)
        if self.strength > 0.0 and self.model.sample_count:
            self.layer.move_volume_sources(self._xz[new], self._src[new], self._radius,
                                           old_xz=self._xz[self._cur], old_volume=self._src[self._cur])
        if self.hull_foam > 0.0 and self.model.sample_count:
            self.layer.foam.deposit(self._xz[new], self._foam_area, self._radius)
        self._cur = new
        self._last_state = state
        self._last_time = float(t)

    def _measure(self, state: BodyState, t: float, slot: int) -> None:
        if self.model.sample_count == 0:
            return
        self.base.update(t, self.model.device)
        kernel = displacement_kernel(self.base.Params, self.base.sample)
        m = self.model
        wp.launch(kernel, dim=m.sample_count, device=m.device,
                  inputs=[self.base.params(m.device), self.base.kernel_time(t, m.device), self.strength,
                          self.hull_foam * self.layer.dt, state.body_q, state.body_qd, m.sample_body, m.sample_point,
                          m.sample_volume, m.body_cell_size],
                  outputs=[self._xz[slot], self._vol[slot], self._src[slot], self._foam_area])

    def steps_for(self, dt: float) -> int:
        """Layer steps in a coupled step of ``dt`` [s] (dt must be a positive whole number of them)."""
        dt = check_finite("dt", dt)
        if dt.ndim != 0 or dt <= 0.0:
            raise WarpwaterError(f"dt must be a finite time step > 0 [s], got {dt!r}")
        k = float(dt) / self.layer.dt
        n = int(round(k))
        if n < 1 or abs(k - n) > STEP_TOLERANCE * max(1.0, k):
            raise WarpwaterError(
                f"dt = {float(dt):g} s must be a whole number of the layer's steps dt = {self.layer.dt:g} s "
                f"(the coupling exchanges sources once per layer step)")
        return n

    def step(self, state_in: BodyState, state_out: BodyState, dt: float, t: float) -> None:
        """Advance bodies and layer from ``t`` (the layer's state time, or its first) by ``dt``
        (a whole number of layer steps), in the order of the module docstring."""
        n = self.steps_for(dt)
        t = float(check_finite("t", t))
        layer = self.layer
        if layer.state_time is not None and abs(t - layer.state_time) > STEP_TOLERANCE * layer.dt:
            raise WarpwaterError(
                f"t = {t!r} s is not the dynamic layer's state time {layer.state_time!r} s; a coupled step starts "
                f"where the layer is (layer.reset() to start over)")
        if layer.state_time is None:
            layer.update(t, self.model.device)
        if state_in is not self._last_state or self._last_time is None or abs(t - self._last_time) > \
                STEP_TOLERANCE * layer.dt:
            self.sample(state_in, t)
        dl = layer.dt
        src = state_in
        for k in range(n):
            tk = layer.state_time
            self.solver.step(self.model, self.water, src, state_out, dl, tk)  # 1 (updates the layer's maps to tk)
            self.radiate(state_out, tk + dl)  # 2-3
            layer.step(1)  # 4
            src = state_out

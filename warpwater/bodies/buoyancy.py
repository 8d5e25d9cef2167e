"""Water wrench on sampled rigid bodies: buoyancy, drag and angular damping.

Each body carries sample points p_i (body frame) with volumes V_i, one per cell of a regular
grid of cell size c (``shapes.py``). Each sample is treated as its own small cuboid cell
(centre p_i, size c, the body's rotation R) cut by the water's tangent plane at the point
P_s = (x_i, eta, z_i) straight above or below it, with eta and the unit normal N from
``water_query.height_at`` (the same wave ``sample`` the renderer uses). ``cell_cut.cuboid_cut``
gives the exact submerged fraction f_i of that cuboid and the centroid d_i of its submerged
part, so

    V_sub,i = f_i V_i,   applied at   r_i = R (p_i + diag(c) d_i).                    (1)

Spheres, capsules and meshes (``model.body_hull`` = 1) take their buoyancy and V_sub from their
hull triangles clipped at the waterline instead (``hull.py``, :func:`eval_hull_buoyancy`): for
them the samples below carry only the drag (2).

For a box every cell is exactly inside the shape, so under flat water the total submerged
volume and buoyancy moment of a box are exact at any orientation (up to float32 round-off);
for other shapes the error comes only from the voxelised boundary (tests/bodies). The forces
on the sample, applied at r_i (relative to the centre of mass), are

    buoyancy   F_b = rho g V_sub,i e_y                       (Archimedes, eq. 13 of the survey)
    drag       F_d = -rho V_sub,i (lambda_1 + lambda_2 |v_rel|) v_rel,
               v_rel = v + omega x r_i - u_water                                     (2)

with u_water the surface particle velocity from the wave model's ``WaveSample.velocity``
(used at every depth: orbital decay with depth is not modelled; nor is the dynamic
pressure of the waves: buoyancy is hydrostatic against the local surface). lambda_1 [1/s]
and lambda_2 [1/m] are per body, so a fully submerged body feels rho V (lambda_1 +
lambda_2 |v|) v whatever its sample count. When ``dt > 0`` the drag coefficient of one
sample is capped at m_i / dt with m_i = m V_i / V (its share of the mass), so one explicit
step can at most stop, never reverse, the relative velocity (this keeps quadratic drag
stable at any speed).

Forces and torques tau = r_i x F are summed about the centre of mass into ``body_f`` (force,
torque; world frame): on CUDA atomically; on the CPU each sample's wrench is written to its
own slot and every body sums its samples in index order (:func:`reduce_sample_wrench`), the
order a one-thread atomic launch adds them in, so the sums are those of the one-thread launch
bit for bit however many threads (:mod:`warpwater.cpu_threads`) run the samples. Finally every
body gets the angular damping torque

    tau_d = -lambda_3 (V_sub / V) I_world omega.                                      (3)

References:
    Archimedes' principle and sample-point buoyancy: the survey's section V and its
    reference [30] ("Buoyancy for Dummies").
"""

import functools

import warp as wp

from .. import cpu_threads
from ..core import KERNEL_OPTIONS, WarpwaterError
from ..waves.base import WaveModel
from ..waves.world_seas import WorldSeas
from .cell_cut import cell_edge_heights, cuboid_cut
from .hull import hull_triangle_buoyancy, hull_vertex_kernel_fn
from .water_query import water_at

wp.set_module_options(KERNEL_OPTIONS)


@functools.cache
def water_wrench_kernel(params_type, sample_func, world_type=None):
    """Kernel of eqs. (1)-(2) per sample: ``per_sample`` 0 adds them into ``body_f`` and
    ``body_submerged_volume`` atomically; 1 writes the sample's wrench and V_sub to
    ``sample_wrench[i]`` and ``sample_vsub[i]`` (-1: the sample adds nothing) for
    :func:`reduce_sample_wrench`. Samples from ``band_start`` (:mod:`warpwater.cpu_threads`).
    ``world_type``: a :class:`~warpwater.waves.world_seas.WorldSeas` ``Params`` type; the
    kernel then takes that struct and samples world ``body_world[b]`` of each body b."""
    query = water_at(params_type, sample_func, world_type)
    kernel_params = params_type if world_type is None else world_type

    def accumulate_water_wrench(
        params: kernel_params,
        t: float,
        body_q: wp.array(dtype=wp.transform),
        body_qd: wp.array(dtype=wp.spatial_vector),
        sample_body: wp.array(dtype=wp.int32),
        sample_point: wp.array(dtype=wp.vec3),
        sample_volume: wp.array(dtype=float),
        body_cell_size: wp.array(dtype=wp.vec3),
        body_volume: wp.array(dtype=float),
        body_mass: wp.array(dtype=float),
        body_linear_drag: wp.array(dtype=float),
        body_quadratic_drag: wp.array(dtype=float),
        water_density: float,
        gravity: float,
        dt: float,
        body_hull: wp.array(dtype=wp.int32),
        body_world: wp.array(dtype=wp.int32),
        per_sample: int,
        body_f: wp.array(dtype=wp.spatial_vector),
        body_submerged_volume: wp.array(dtype=float),
        sample_wrench: wp.array(dtype=wp.spatial_vector),
        sample_vsub: wp.array(dtype=float),
        band_start: int,
    ):
        i = wp.tid() + band_start
        b = sample_body[i]
        pose = body_q[b]
        rot = wp.quat_to_matrix(wp.transform_get_rotation(pose))
        r = rot * sample_point[i]
        p = wp.transform_get_translation(pose) + r
        water = query(params, body_world[b], wp.vec2(p[0], p[2]), t)

        # the sample's cuboid cell against the tangent plane through (x, eta, z) with normal N
        c = body_cell_size[b]
        n = water.normal
        w = cell_edge_heights(n, rot, c)
        cut = cuboid_cut(w, n[1] * (water.height - p[1]))
        frac = cut[3]
        if frac <= 0.0:
            if per_sample != 0:
                sample_vsub[i] = -1.0
            return
        r = r + rot * wp.cw_mul(wp.vec3(cut[0], cut[1], cut[2]), c)
        vol = sample_volume[i]
        vsub = frac * vol
        hull_body = body_hull[b] != 0  # buoyancy and V_sub from the hull triangles (hull.py)
        f = wp.vec3(0.0, water_density * gravity * vsub, 0.0)
        if hull_body:
            f = wp.vec3(0.0)

        qd = body_qd[b]
        v_rel = wp.spatial_top(qd) + wp.cross(wp.spatial_bottom(qd), r) - water.velocity
        k = water_density * vsub * (body_linear_drag[b] + body_quadratic_drag[b] * wp.length(v_rel))
        if dt > 0.0:
            k = wp.min(k, body_mass[b] * vol / (body_volume[b] * dt))
        f = f - k * v_rel

        wrench = wp.spatial_vector(f, wp.cross(r, f))
        if per_sample != 0:
            sample_wrench[i] = wrench
            sample_vsub[i] = vsub
            return
        wp.atomic_add(body_f, b, wrench)
        if not hull_body:
            wp.atomic_add(body_submerged_volume, b, vsub)

    return wp.kernel(accumulate_water_wrench, module="unique", module_options=KERNEL_OPTIONS)


@wp.kernel
def reduce_sample_wrench(
    body_sample_start: wp.array(dtype=wp.int32),
    body_hull: wp.array(dtype=wp.int32),
    sample_wrench: wp.array(dtype=wp.spatial_vector),
    sample_vsub: wp.array(dtype=float),
    body_f: wp.array(dtype=wp.spatial_vector),
    body_submerged_volume: wp.array(dtype=float),
    band_start: int,
):
    """Per body b: body_f[b] += sum of its samples' wrenches, and (sample bodies) V_sub[b] +=
    sum of their V_sub, added in sample order (those with ``sample_vsub`` < 0 add nothing)."""
    b = wp.tid() + band_start
    f = body_f[b]
    v = body_submerged_volume[b]
    own_volume = body_hull[b] == 0
    for s in range(body_sample_start[b], body_sample_start[b + 1]):
        vs = sample_vsub[s]
        if vs >= 0.0:
            f = f + sample_wrench[s]
            if own_volume:
                v = v + vs
    body_f[b] = f
    body_submerged_volume[b] = v


@functools.cache
def hull_vertex_kernel(params_type, sample_func, world_type=None):
    """``hull.hull_vertex_kernel_fn`` built once per wave model type (and world struct type)."""
    return hull_vertex_kernel_fn(params_type, sample_func, world_type)


def _kernel_types(water):
    """(child Params, child sample, world struct type or None) of a wave model or WorldSeas."""
    if isinstance(water, WorldSeas):
        return water.child_type.Params, water.child_type.sample, water.Params
    return water.Params, water.sample, None


def eval_hull_buoyancy(model, water: WaveModel, state, t: float, water_density: float, gravity: float) -> None:
    """Add the hull buoyancy (``hull.py`` eqs. 1-2) of the hull bodies into ``state.body_f`` and
    ``state.body_submerged_volume``: vertex depths, then the clipped triangles."""
    device = model.device
    kernel = hull_vertex_kernel(*_kernel_types(water))
    cpu_threads.launch(kernel, model.hull_vertex_count,
                       [water.params(device), water.kernel_time(t, device), state.body_q, model.hull_vertex_body,
                        model.hull_vertex, model.body_world],
                       [model.hull_r, model.hull_depth], device)
    wp.launch(hull_triangle_buoyancy, dim=model.hull_triangle_count, device=device,
              inputs=[model.hull_triangle, model.hull_triangle_body, model.hull_r, model.hull_depth,
                      float(water_density), float(gravity)],
              outputs=[state.body_f, state.body_submerged_volume])


def _sample_scratch(model):
    """(wrench, V_sub) slots of every sample, the CPU path's (allocated on first use)."""
    if model.sample_scratch is None or model.sample_scratch[1].shape[0] != model.sample_count:
        model.sample_scratch = (wp.empty(model.sample_count, dtype=wp.spatial_vector, device=model.device),
                                wp.empty(model.sample_count, dtype=float, device=model.device))
    return model.sample_scratch


@wp.kernel
def add_angular_damping(
    body_q: wp.array(dtype=wp.transform),
    body_qd: wp.array(dtype=wp.spatial_vector),
    body_inertia: wp.array(dtype=wp.mat33),
    body_volume: wp.array(dtype=float),
    body_angular_drag: wp.array(dtype=float),
    body_submerged_volume: wp.array(dtype=float),
    body_f: wp.array(dtype=wp.spatial_vector),
):
    """tau_d = -lambda_3 (V_sub / V) I_world omega (eq. 3), added to ``body_f``."""
    i = wp.tid()
    rot = wp.quat_to_matrix(wp.transform_get_rotation(body_q[i]))
    inertia_world = rot * body_inertia[i] * wp.transpose(rot)
    frac = body_submerged_volume[i] / body_volume[i]
    tau = -body_angular_drag[i] * frac * (inertia_world * wp.spatial_bottom(body_qd[i]))
    body_f[i] = body_f[i] + wp.spatial_vector(wp.vec3(0.0), tau)


def check_water(model, water) -> None:
    """A plain model floats on one :class:`WaveModel`, a batched one on a :class:`WorldSeas` of
    its world count; anything else is a clear error."""
    if isinstance(water, WorldSeas):
        if model.world_count == 0:
            raise WarpwaterError(
                f"water_model is a WorldSeas of {water.world_count} worlds but the model has no worlds; build it "
                "with warpwater.bodies.worlds.build_worlds, or pass one wave model")
        if water.world_count != model.world_count:
            raise WarpwaterError(
                f"water_model has {water.world_count} worlds but the model {model.world_count}; give one sea per world")
        return
    if not isinstance(water, WaveModel):
        raise WarpwaterError(f"water_model must be a warpwater WaveModel (or a WorldSeas) instance, got {water!r}")
    if model.world_count > 0:
        raise WarpwaterError(
            f"the model holds {model.world_count} worlds: water_model must be a WorldSeas of {model.world_count} "
            f"worlds, got a {type(water).__name__}")


def eval_water_wrench(model, water: WaveModel, state, t: float, water_density: float, gravity: float,
                      dt: float = 0.0) -> None:
    """Overwrite ``state.body_f`` with the water wrench and ``state.body_submerged_volume``.

    Args:
        model: :class:`~warpwater.bodies.model.BodyModel`.
        water: wave model giving eta and the water velocity (same ``sample`` as the renderer).
        state: :class:`~warpwater.bodies.state.BodyState` read (pose, velocity) and written.
        t: time [s] at which the waves are sampled.
        water_density: rho [kg/m^3].
        gravity: g [m/s^2] (magnitude; up is +Y).
        dt: step the forces are used for [s]; > 0 enables the drag cap, 0 disables it.
    """
    check_water(model, water)
    device = model.device
    state.body_f.zero_()
    state.body_submerged_volume.zero_()
    if model.sample_count == 0 and model.hull_triangle_count == 0:
        return
    kernel = water_wrench_kernel(*_kernel_types(water))
    per_sample = wp.get_device(device).is_cpu and model.sample_count > 0
    wrench, vsub = _sample_scratch(model) if per_sample else (None, None)
    cpu_threads.launch(kernel, model.sample_count,
                       [water.params(device), water.kernel_time(t, device), state.body_q, state.body_qd,
                        model.sample_body, model.sample_point, model.sample_volume, model.body_cell_size,
                        model.body_volume, model.body_mass, model.body_linear_drag, model.body_quadratic_drag,
                        float(water_density), float(gravity), float(dt), model.body_hull, model.body_world,
                        int(per_sample)],
                       [state.body_f, state.body_submerged_volume, wrench, vsub], device)
    if per_sample:
        cpu_threads.launch(reduce_sample_wrench, model.body_count,
                           [model.body_sample_start, model.body_hull, wrench, vsub],
                           [state.body_f, state.body_submerged_volume], device)
    if model.hull_triangle_count:
        eval_hull_buoyancy(model, water, state, t, water_density, gravity)
    wp.launch(add_angular_damping, dim=model.body_count, device=device,
              inputs=[state.body_q, state.body_qd, model.body_inertia, model.body_volume, model.body_angular_drag,
                      state.body_submerged_volume],
              outputs=[state.body_f])

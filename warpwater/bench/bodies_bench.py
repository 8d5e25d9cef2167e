"""`warpwater bench bodies`: floating-body steps vs a numpy float64 evaluation of the same wrench.

Cases (``run``): N boxes x S buoyancy samples (N = 1, 64, 4096 and S = 64 = 4^3; quick: N = 1,
64 and S = 8) at random poses and twists across the water line, on a sum of sines and on
Gerstner waves. ``ms`` is one ``BodySolver.step`` (wrench + integration, one substep) on the
device. The baseline, timed in the same run, is :func:`reference_wrench`: a float64 numpy
implementation of the same evaluation (height query by Newton's method on the float64 wave
references of ``bench/reference.py``, exact tangent-plane cell cut, buoyancy, drag, angular
damping; no integration, so the speed-up is conservative), on the model's own float32
sample data. Error: max over bodies of |F - F_ref| / (rho g V) and |tau - tau_ref| / (rho g V L)
(L = half diagonal), warpwater's float32 wrench against that reference.

Extra rows: ``box_draft_flat`` (boxes of density 250, 500, 750 settled on still water; error =
max |draft - rho_b / rho_w h| / h, the analytic draft), ``hull_draft_flat`` (spheres and
capsules at the default resolution, static equilibrium vs the analytic draft [m]) and, when Newton is installed,
``newton_adapter`` (ms of a Newton SolverSemiImplicit step with ``NewtonBuoyancy.apply``,
baseline the bare Newton step; ``overhead_ms`` their difference).
"""



import numpy as np
import warp as wp

from ..bodies import BodyBuilder, BodySolver
from ..core import GRAVITY, WATER_DENSITY, resolve_device
from ..waves import FlatWater, GerstnerWaves, SineWaves, fbm_waves
from . import reference as ref
from .hull_reference import capsule_volume_below, hull_moments_np, sphere_cap_volume
from .timing import time_host_ms, time_ms

_EPS_T = 1e-4  # [s] central difference for the particle velocity dP/dt
_NEWTON_ITERATIONS = 8


# --------------------------------------------------------------------------------------------
# float64 reference


def _points(model, xz, t):
    """Surface points P(x0, t) (N, 3) at rest points x0 (float64)."""
    if isinstance(model, SineWaves):
        h = ref.sines_height(model.waves, xz, t, model.sharpness, model.warp)
        return np.column_stack([xz[:, 0], h, xz[:, 1]])
    if isinstance(model, GerstnerWaves):
        return ref.gerstner_points(model.waves, xz, t)
    if isinstance(model, FlatWater):
        return np.column_stack([xz[:, 0], np.full(len(xz), model.level), xz[:, 1]])
    raise TypeError(f"no float64 reference for {type(model).__name__}")


def reference_query(model, world_xz, t):
    """Height, unit normal and particle velocity under world (x, z): x0 + d_xz(x0) = x solved by
    Newton's method with a central-difference Jacobian (float64)."""
    x0 = np.array(world_xz, dtype=np.float64)
    if isinstance(model, GerstnerWaves):
        e = 1e-6
        for _ in range(_NEWTON_ITERATIONS):
            f = _points(model, x0, t)[:, [0, 2]] - world_xz
            jx = (_points(model, x0 + [e, 0], t)[:, [0, 2]] - _points(model, x0 - [e, 0], t)[:, [0, 2]]) / (2 * e)
            jz = (_points(model, x0 + [0, e], t)[:, [0, 2]] - _points(model, x0 - [0, e], t)[:, [0, 2]]) / (2 * e)
            det = jx[:, 0] * jz[:, 1] - jz[:, 0] * jx[:, 1]
            x0 = x0 - np.column_stack([(jz[:, 1] * f[:, 0] - jz[:, 0] * f[:, 1]) / det,
                                       (jx[:, 0] * f[:, 1] - jx[:, 1] * f[:, 0]) / det])
    p = _points(model, x0, t)
    tx, tz = ref.tangents_fd(lambda q: _points(model, q, t), x0, h=1e-5)
    normal = ref.normals_from_tangents(tx, tz)
    vel = (_points(model, x0, t + _EPS_T) - _points(model, x0, t - _EPS_T)) / (2 * _EPS_T)
    return p[:, 1], normal, vel


def cuboid_cut_np(w, s):
    """float64 numpy version of ``cell_cut.cuboid_cut`` (same closed form, same 1e-3 axis drop):
    returns (centroid of the submerged part in unit cell coordinates (N, 3), fraction (N,))."""
    a = np.abs(w)
    on = a > 1e-3 * a.max(axis=1, keepdims=True)
    m = on.sum(axis=1)
    total = np.where(on, a, 0.0).sum(axis=1)
    prod = np.where(on, a, 1.0).prod(axis=1)
    sp = s + 0.5 * total
    fact = np.array([1.0, 1.0, 2.0, 6.0])[m]
    f_acc = np.zeros(len(s))
    d_acc = np.zeros(len(s))
    mom = np.zeros((len(s), 3))
    for v in range(8):
        bits = np.array([v & 1, (v >> 1) & 1, (v >> 2) & 1], dtype=np.float64)
        valid = np.all((bits == 0) | on, axis=1)
        sigma = sp - (bits * np.where(on, a, 0.0)).sum(axis=1)
        use = valid & (sigma > 0.0)
        sig = np.where(use, sigma, 0.0)
        sign = -1.0 if bits.sum() % 2 else 1.0
        pd = sig ** (m - 1)
        pm = pd * sig
        pm1 = pm * sig
        f_acc += np.where(use, sign * pm, 0.0)
        d_acc += np.where(use, sign * pd, 0.0)
        with np.errstate(divide="ignore", invalid="ignore"):
            term = sign * (pm1[:, None] / ((m + 1)[:, None] * a) + bits * pm[:, None])
        mom += np.where(use[:, None] & on, term, 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        frac = f_acc / (fact * prod)
        u = np.where(on, mom / f_acc[:, None] - 0.5, a * (-m * d_acc / (12.0 * f_acc))[:, None])
    u = np.where(w < 0.0, -u, u)
    empty = (sp <= 0.0) | (f_acc <= 0.0)
    full = sp >= total
    frac = np.where(empty, 0.0, np.where(full, 1.0, np.minimum(frac, 1.0)))
    u = np.where((empty | full)[:, None], 0.0, u)
    return u, frac


def _quat_matrix(q):
    x, y, z, w = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    return np.stack([np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
                     np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
                     np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1)], 1)


def reference_hull(model, water, body_q, t):
    """float64 submerged volume (B,) and moment M (B, 3) of the model's hull bodies
    (``bodies/hull.py`` eqs. 1-2) at poses ``body_q`` (B, 7), depths from :func:`reference_query`."""
    q = np.asarray(body_q, dtype=np.float64)
    vb = model.hull_vertex_body.numpy()
    rot = _quat_matrix(q[:, 3:] / np.linalg.norm(q[:, 3:], axis=1, keepdims=True))
    r = np.einsum("nij,nj->ni", rot[vb], model.hull_vertex.numpy().astype(np.float64))
    p = q[vb, :3] + r
    eta = reference_query(water, p[:, [0, 2]], t)[0]
    vol, mom = hull_moments_np(r, eta - p[:, 1], model.hull_triangle.numpy().astype(np.int64))
    tb = model.hull_triangle_body.numpy()
    nb = len(q)
    mb = np.zeros((nb, 3))
    np.add.at(mb, tb, mom)
    return np.bincount(tb, weights=vol, minlength=nb), mb


def reference_wrench(model, water, body_q, body_qd, t, rho=WATER_DENSITY, g=GRAVITY):
    """float64 (force, torque about the COM) (B, 3) each of buoyancy + drag + angular damping
    (``buoyancy.py`` eqs. 1-3, no drag cap; hull bodies' buoyancy by :func:`reference_hull`)
    for a :class:`BodyModel`'s samples at poses
    ``body_q`` (B, 7) and twists ``body_qd`` (B, 6)."""
    q = np.asarray(body_q, dtype=np.float64)
    qd = np.asarray(body_qd, dtype=np.float64)
    sb = model.sample_body.numpy()
    pts = model.sample_point.numpy().astype(np.float64)
    vol = model.sample_volume.numpy().astype(np.float64)
    cell = model.body_cell_size.numpy().astype(np.float64)[sb]
    rot = _quat_matrix(q[:, 3:] / np.linalg.norm(q[:, 3:], axis=1, keepdims=True))
    rs = rot[sb]
    r = np.einsum("nij,nj->ni", rs, pts)
    p = q[sb, :3] + r
    eta, normal, u_water = reference_query(water, p[:, [0, 2]], t)
    w = np.einsum("ni,nik->nk", normal, rs) * cell
    u, frac = cuboid_cut_np(w, normal[:, 1] * (eta - p[:, 1]))
    r = r + np.einsum("nij,nj->ni", rs, u * cell)
    vsub = frac * vol
    v_rel = qd[sb, :3] + np.cross(qd[sb, 3:], r) - u_water
    lam1 = model.body_linear_drag.numpy().astype(np.float64)[sb]
    lam2 = model.body_quadratic_drag.numpy().astype(np.float64)[sb]
    k = rho * vsub * (lam1 + lam2 * np.linalg.norm(v_rel, axis=1))
    f = -k[:, None] * v_rel
    hull_body = model.body_hull.numpy()[sb] != 0  # buoyancy from the hull (bodies/hull.py) instead
    f[:, 1] += np.where(hull_body, 0.0, rho * g * vsub)
    nb = len(q)
    force = np.zeros((nb, 3))
    torque = np.zeros((nb, 3))
    np.add.at(force, sb, f)
    np.add.at(torque, sb, np.cross(r, f))
    vsub_b = np.bincount(sb, weights=np.where(hull_body, 0.0, vsub), minlength=nb)
    if model.hull_triangle_count:
        hv, hm = reference_hull(model, water, q, t)
        vsub_b += hv
        force[:, 1] += rho * g * hv
        torque += rho * g * np.column_stack([-hm[:, 2], np.zeros(nb), hm[:, 0]])
    inertia = model.body_inertia.numpy().astype(np.float64)
    i_world = rot @ inertia @ np.transpose(rot, (0, 2, 1))
    frac_b = vsub_b / model.body_volume.numpy().astype(np.float64)
    lam3 = model.body_angular_drag.numpy().astype(np.float64)
    torque -= (lam3 * frac_b)[:, None] * np.einsum("nij,nj->ni", i_world, qd[:, 3:])
    return force, torque


# --------------------------------------------------------------------------------------------
# cases


def _boxes(rng, count, per_axis, device):
    """Random boxes straddling the still water line, with random twists."""
    builder = BodyBuilder()
    half = rng.uniform(0.3, 0.8, (count, 3))
    for i in range(count):
        q = rng.normal(size=4)
        builder.add_box(half[i], density=rng.uniform(300.0, 800.0), samples_per_axis=per_axis,
                        position=(rng.uniform(-40, 40), rng.uniform(-0.6, 0.6), rng.uniform(-40, 40)),
                        orientation=q / np.linalg.norm(q), linear_velocity=rng.normal(size=3) * 0.5,
                        angular_velocity=rng.normal(size=3) * 0.5)
    return builder.finalize(device), half


def _waves():
    return [("sines", SineWaves(fbm_waves(octaves=8, wavelength=20.0, amplitude=0.3, seed=1), sharpness=1.0)),
            ("gerstner", GerstnerWaves.from_wind(wind_speed=9.0, count=8, seed=1, steepness=0.8))]


def _errors(model, state, water, half, t):
    """(force error, torque error) of warpwater's wrench vs the float64 reference (module docstring)."""
    BodySolver().eval_forces(model, water, state, t)
    f = state.body_f.numpy().astype(np.float64)
    fr, tr = reference_wrench(model, water, state.body_q.numpy(), state.body_qd.numpy(), t)
    scale = WATER_DENSITY * GRAVITY * model.host_volume
    lever = np.linalg.norm(half, axis=1)
    fe = float(np.max(np.linalg.norm(f[:, :3] - fr, axis=1) / scale))
    te = float(np.max(np.linalg.norm(f[:, 3:] - tr, axis=1) / (scale * lever)))
    return fe, te


def _row(case, count, samples, device, ms, base_ms, err, metric, **extra):
    return {"area": "bodies", "case": case, "quality": samples, "quality_name": "samples per body",
            "size": count, "device": str(device), "ms": ms, "baseline": "numpy float64 wrench (no integration)",
            "baseline_ms": base_ms, "speedup": base_ms / ms, "error": err, "error_metric": metric, **extra}


def _draft_row(device, repeats, per_axis):
    """Boxes of density 250, 500, 750 (h = 0.6 m) settled on still water vs draft = rho_b/rho_w h."""
    water = FlatWater()
    builder = BodyBuilder()
    densities = np.array([250.0, 500.0, 750.0])
    for i, rho_b in enumerate(densities):
        builder.add_box((0.5, 0.3, 0.4), density=rho_b, samples_per_axis=per_axis, position=(3.0 * i, 0.2, 0.0),
                        linear_drag=8.0, angular_drag=8.0)
    model = builder.finalize(device)
    solver = BodySolver()
    s0, s1 = model.state(), model.state()
    dt = 1.0 / 120.0
    for k in range(1200):  # 10 s; the heave decays as exp(-4 rho/rho_b t)
        solver.step(model, water, s0, s1, dt, k * dt)
        s0, s1 = s1, s0
    draft = 0.3 - s0.body_q.numpy()[:, 1]
    err = float(np.max(np.abs(draft - densities / WATER_DENSITY * 0.6) / 0.6))
    ms = time_ms(lambda: solver.step(model, water, s0, s1, dt, 0.0), device, repeats)
    q, qd = s0.body_q.numpy(), s0.body_qd.numpy()
    base = time_host_ms(lambda: reference_wrench(model, water, q, qd, 0.0), max(1, repeats // 3))
    return _row("box_draft_flat", 3, model.sample_count // 3, device, ms, base, err,
                "max |draft - rho_b/rho_w h| / h (analytic), rho_b = 250, 500, 750")


def _hull_draft_row(device, repeats):
    """Spheres (r 0.5 and 2 m) and capsules lying on the water (r 0.25, 1 m; half height 1 m) of
    density 50, 300, 500, 950 at the DEFAULT resolution (hull buoyancy, bodies/hull.py): static
    equilibrium V_sub(y) = m / rho by bisection on still water vs the analytic draft (sphere cap;
    circular segment x length + cap). Baseline: the float64 reference evaluation of the same wrench."""
    water = FlatWater()
    builder = BodyBuilder()
    horizontal = np.array([0.7071067811865476, 0.0, 0.0, 0.7071067811865476])  # axis along Z
    cases = []
    for i, rho_b in enumerate((50.0, 300.0, 500.0, 950.0)):
        for j, r in enumerate((0.5, 2.0)):
            builder.add_sphere(r, density=rho_b, position=(10.0 * i, 0.0, 10.0 * j))
            cases.append(("sphere", r, rho_b))
        for j, r in enumerate((0.25, 1.0)):
            builder.add_capsule(r, 1.0, density=rho_b, position=(10.0 * i, 0.0, 20.0 + 10.0 * j),
                                orientation=horizontal)
            cases.append(("capsule", r, rho_b))
    model = builder.finalize(device)
    solver = BodySolver(substeps=1)
    state = model.state()
    q0 = state.body_q.numpy()
    target = model.host_mass / WATER_DENSITY
    lo, hi = np.full(len(cases), -3.0), np.full(len(cases), 3.0)
    for _ in range(40):  # V_sub falls as the body rises
        mid = 0.5 * (lo + hi)
        q = q0.copy()
        q[:, 1] = mid
        state.body_q.assign(q)
        solver.eval_forces(model, water, state, 0.0)
        high = state.body_submerged_volume.numpy() < target
        hi, lo = np.where(high, mid, hi), np.where(high, lo, mid)
    y = 0.5 * (lo + hi)
    err = 0.0
    for k, (shape, r, rho_b) in enumerate(cases):
        below = (lambda e, r=r: sphere_cap_volume(r, e)) if shape == "sphere" else \
            (lambda e, r=r: capsule_volume_below(r, 1.0, e, True))
        e_lo, e_hi = -r, r
        for _ in range(80):
            e = 0.5 * (e_lo + e_hi)
            e_lo, e_hi = (e, e_hi) if below(e) < rho_b / WATER_DENSITY * model.host_volume[k] else (e_lo, e)
        err = max(err, abs(-y[k] - 0.5 * (e_lo + e_hi)))
    s0, s1 = model.state(), model.state()
    ms = time_ms(lambda: solver.step(model, water, s0, s1, 1.0 / 240.0, 0.0), device, repeats)
    q, qd = s0.body_q.numpy(), s0.body_qd.numpy()
    base = time_host_ms(lambda: reference_wrench(model, water, q, qd, 0.0), max(1, repeats // 3))
    per_body = (model.sample_count + model.hull_vertex_count) // len(cases)
    return _row("hull_draft_flat", len(cases), per_body, device, ms, base, float(err),
                "max |draft - analytic| [m], spheres r 0.5, 2 m and capsules r 0.25, 1 m, rho_b 50..950, "
                "default resolution", hull_triangles=model.hull_triangle_count) | {
                    "quality_name": "samples + hull vertices per body"}


def _newton_rows(device, repeats, counts, per_axis):
    try:
        import newton
    except ImportError:
        return []
    from ..coupling.newton import NewtonBuoyancy

    rows = []
    rng = np.random.default_rng(5)
    water = GerstnerWaves.from_wind(wind_speed=9.0, count=8, seed=1, steepness=0.8)
    for n in counts:
        builder = newton.ModelBuilder()
        for _ in range(n):
            b = builder.add_body(xform=wp.transform(wp.vec3(rng.uniform(-40, 40), rng.uniform(-40, 40), 0.0),
                                                    wp.quat_identity()))
            builder.add_shape_box(b, hx=0.5, hy=0.4, hz=0.3, cfg=newton.ModelBuilder.ShapeConfig(density=500.0))
        model = builder.finalize(device=device)
        solver = newton.solvers.SolverSemiImplicit(model)
        coupling = NewtonBuoyancy(model, water, samples_per_axis=per_axis)
        s0, s1, control = model.state(), model.state(), model.control()
        dt = 1.0 / 240.0

        def bare():
            s0.clear_forces()
            solver.step(s0, s1, control, None, dt)

        def coupled():
            s0.clear_forces()
            coupling.apply(s0, 0.0, dt)
            solver.step(s0, s1, control, None, dt)

        bare_ms = time_ms(bare, device, repeats)
        ms = time_ms(coupled, device, repeats)
        rows.append({"area": "bodies", "case": "newton_adapter", "quality": per_axis ** 3,
                     "quality_name": "samples per body", "size": n, "device": str(device), "ms": ms,
                     "baseline": "bare Newton SolverSemiImplicit step", "baseline_ms": bare_ms,
                     "speedup": bare_ms / ms, "overhead_ms": ms - bare_ms, "error": 0.0,
                     "error_metric": "none (timing only; the wrench is tested in tests/coupling)"})
    return rows


def _ocean_rows(device, repeats, counts, per_axis):
    """Bodies on a 4-cascade FFT ocean (256^2): ms per solver step (the ocean update is not
    included; it is timed in `bench ocean`), beside the same step on still water in the same run
    (the cost floor of integration and sampling without wave evaluation)."""
    from ..waves import SpectralOcean, Spectrum

    ocean = SpectralOcean(Spectrum("jonswap", wind_speed=12.0, fetch=2e5), resolution=64 if per_axis < 4 else 256,
                          patch_sizes=(1000.0, 230.0, 53.0, 12.0), choppiness=1.0, device=device)
    ocean.update(2.3)
    rows = []
    rng = np.random.default_rng(7)
    for n in counts:
        model, _ = _boxes(rng, n, per_axis, device)
        solver = BodySolver(substeps=1)
        s0, s1 = model.state(), model.state()
        dt = 1.0 / 240.0
        ms = time_ms(lambda: solver.step(model, ocean, s0, s1, dt, 2.3), device, repeats)
        flat = FlatWater()
        base = time_ms(lambda: solver.step(model, flat, s0, s1, dt, 2.3), device, repeats)
        finite = bool(np.isfinite(s1.body_q.numpy()).all())
        rows.append(_row("spectral_4_cascade", n, per_axis ** 3, device, ms, base, 0.0 if finite else float("inf"),
                         "timing; error 0 = finite state (wrench accuracy is tested on analytic waves)")
                    | {"baseline": "same step on still water (FlatWater)"})
    return rows


def run(device=None, repeats=10, quick=False):
    """Rows of the bodies benchmark (see the module docstring)."""
    device = resolve_device(device)
    counts = (1, 64) if quick else (1, 64, 4096)
    per_axis = 2 if quick else 4
    rng = np.random.default_rng(0)
    t, dt = 2.3, 1.0 / 240.0
    rows = []
    for case, water in _waves():
        for n in counts:
            model, half = _boxes(rng, n, per_axis, device)
            solver = BodySolver(substeps=1)
            s0, s1 = model.state(), model.state()
            substeps = solver.substeps_for(model, dt)
            ms = time_ms(lambda: solver.step(model, water, s0, s1, dt, t), device, repeats)
            q, qd = s0.body_q.numpy(), s0.body_qd.numpy()
            base_repeats = max(1, repeats // 3) if n <= 64 else 1
            base_ms = time_host_ms(lambda: reference_wrench(model, water, q, qd, t), base_repeats, warmup=0)
            fe, te = _errors(model, s0, water, half, t)
            rows.append(_row(case, n, per_axis ** 3, device, ms, base_ms, max(fe, te),
                             "max(|F - F_ref| / (rho g V), |tau - tau_ref| / (rho g V L)) vs float64",
                             force_error=fe, torque_error=te, substeps=substeps,
                             total_samples=model.sample_count))
    rows.append(_draft_row(device, repeats, per_axis))
    rows.append(_hull_draft_row(device, repeats))
    rows.extend(_ocean_rows(device, repeats, counts, per_axis))
    rows.extend(_newton_rows(device, repeats, (1,) if quick else (1, 64), per_axis))
    return rows


__all__ = ["cuboid_cut_np", "reference_hull", "reference_query", "reference_wrench", "run"]


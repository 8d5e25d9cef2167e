"""Hull buoyancy at the DEFAULT settings: equilibrium draft within 1 cm and heave period within 5%.

References (float64): sphere cap pi h^2 (3r - h) / 3; capsule with its axis vertical (cap +
cylinder + cap) or horizontal (circular segment r^2 acos(-e/r) + e sqrt(r^2 - e^2) times the
cylinder length, plus the sphere cap); a closed mesh is its own polyhedron, clipped exactly in
float64 (bench.hull_reference.hull_moments_np); a box mesh floats at draft rho_b / rho_w h.
The heave period is the small-amplitude T = 2 pi sqrt(m / (rho g A_wp)) without added mass
(docs/bodies.md), A_wp the exact waterplane area at the exact equilibrium.

Tolerances: the goals (1 cm, 5%) are asserted, and tighter ones derived from the measured
tessellation errors (``hull.SPHERE_LEVELS`` / ``CAPSULE_SEGMENTS``: max draft error k r and
period error p over the measured orientations, x1.5 for orientations outside them) plus float32:
vertex depths ~6e-8 |y|, summed over <= 4096 triangles (~3e-4 of the waterplane volume per
metre of draft at worst: < 0.1 mm here).
"""

import math

import numpy as np
import pytest

from warpwater.bench.hull_reference import capsule_volume_below, hull_moments_np, sphere_cap_volume
from warpwater.bodies import BodyBuilder, BodySolver, BodySpec, hull
from warpwater.core import WarpwaterError
from warpwater.waves.flat import FlatWater

RHO, G = 1000.0, 9.81
DRAFT_GOAL, PERIOD_GOAL = 0.01, 0.05


def quat_axis(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    return np.concatenate([axis * math.sin(angle / 2), [math.cos(angle / 2)]])


def quat_mul(a, b):
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array([aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz])


def rot(q):
    x, y, z, w = q / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def bisect(f, lo, hi, it=60):
    """Vectorised bisection of increasing f on [lo, hi] (arrays)."""
    lo, hi = np.array(lo, float), np.array(hi, float)
    for _ in range(it):
        mid = 0.5 * (lo + hi)
        up = f(mid) > 0.0
        hi, lo = np.where(up, mid, hi), np.where(up, lo, mid)
    return 0.5 * (lo + hi)


def bisect1(f, lo, hi, it=80):
    """Scalar bisection of increasing f on [lo, hi]."""
    for _ in range(it):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if f(mid) > 0.0 else (mid, hi)
    return 0.5 * (lo + hi)


def model_equilibrium(model, device):
    """Centre-of-mass height y solving V_sub(y) = m / rho under still water at level 0, per body,
    with the model's own buoyancy (BodySolver.eval_forces), orientation as built."""
    state = model.state()
    q0 = state.body_q.numpy()
    target = model.host_mass / RHO
    ext = 3.0 * np.cbrt(model.host_volume)

    def excess(y):  # V_sub decreases with y: return target - V_sub, increasing in y
        q = q0.copy()
        q[:, 1] = y
        state.body_q.assign(q)
        BodySolver().eval_forces(model, FlatWater(), state)
        return target - state.body_submerged_volume.numpy().astype(np.float64)

    return bisect(excess, -ext, ext, 40)


def shapes_at_default(rng, **extra):
    """Random spheres, capsules (axis vertical / horizontal) and meshes (icosphere, box) with
    densities across 50..950, at the default resolution (``extra``: more add_* options); returns
    (builder, exact references)."""
    trimesh = pytest.importorskip("trimesh")
    b = BodyBuilder()
    refs = []  # (name, size r, exact volume-below(eta) of the shape centred at its COM, exact A_wp(eta))
    dens = np.concatenate([[50.0, 950.0], rng.uniform(50, 950, 4)])
    for k, rho_b in enumerate(dens):
        x = 8.0 * k
        r = [0.25, 2.0][k] if k < 2 else rng.uniform(0.25, 2.0)
        b.add_sphere(r, density=rho_b, position=(x, 0, 0), orientation=quat_axis(rng.normal(size=3), rng.uniform(0, 6)), **extra)
        refs.append(("sphere", r, rho_b, lambda e, r=r: sphere_cap_volume(r, e),
                     lambda e, r=r: math.pi * (r * r - min(e * e, r * r))))
        rc, hh = rng.uniform(0.2, 1.0), rng.uniform(0.3, 2.0)
        horizontal = k % 2 == 1
        spin = quat_axis((0, 1, 0), rng.uniform(0, 6.3))
        q = quat_mul(quat_axis((1, 0, 0), math.pi / 2), spin) if horizontal else spin
        b.add_capsule(rc, hh, density=rho_b, position=(x, 0, 10), orientation=q, **extra)
        area = ((lambda e, rc=rc, hh=hh: 4 * hh * math.sqrt(max(rc * rc - e * e, 0)) + math.pi * max(rc * rc - e * e, 0))
                if horizontal else
                (lambda e, rc=rc, hh=hh: math.pi * (rc * rc - max(abs(e) - hh, 0.0) ** 2 if abs(e) < hh + rc else 0)))
        refs.append(("capsule", rc, rho_b, lambda e, rc=rc, hh=hh, h=horizontal: capsule_volume_below(rc, hh, e, h), area))
        # icosphere mesh: its own polyhedron, exactly
        rm = rng.uniform(0.3, 1.5)
        ico = trimesh.creation.icosphere(subdivisions=2, radius=rm)
        qm = quat_axis(rng.normal(size=3), rng.uniform(0, 6))
        v = (np.asarray(ico.vertices) - ico.center_mass) @ rot(qm).T
        f = np.asarray(ico.faces)
        b.add_mesh(ico.vertices, ico.faces, density=rho_b, position=(x, 0, 20), orientation=qm, **extra)
        vb = (lambda e, v=v, f=f: hull_moments_np(v, e - v[:, 1], f)[0].sum())
        refs.append(("ico mesh", rm, rho_b, vb, lambda e, vb=vb: (vb(e + 1e-5) - vb(e - 1e-5)) / 2e-5))
        # box mesh, upright, random yaw: V = 4 hx hz (e + hy)
        he = rng.uniform(0.3, 1.0, 3)
        he[1] = rng.uniform(0.1, 0.4) * min(he[0], he[2])  # flat: metacentrically stable at any density
        box = trimesh.creation.box(extents=2 * he)
        b.add_mesh(box.vertices, box.faces, density=rho_b, position=(x, 0, 30),
                   orientation=quat_axis((0, 1, 0), rng.uniform(0, 6.3)), **extra)
        refs.append(("box mesh", he[1], rho_b, lambda e, he=he: 4 * he[0] * he[2] * np.clip(e + he[1], 0, 2 * he[1]),
                     lambda e, he=he: 4 * he[0] * he[2]))
    return b, refs


def exact_equilibrium(ref, volume):
    _, r, rho_b, below, _ = ref
    target = rho_b / RHO * volume
    # the water at eta relative to the COM; the COM sits at y = -eta
    ext = 10.0 * r + 5.0
    return bisect1(lambda e: below(e) - target, -ext, ext)


def tolerance(ref):
    name, r = ref[0], ref[1]
    if name == "sphere":
        k, p = hull.SPHERE_LEVELS[hull.sphere_level(r)][1:]
    elif name == "capsule":
        k, p = hull.CAPSULE_SEGMENTS[hull.capsule_segments(r)][1:]
    else:
        k, p = 0.0, 0.0  # a mesh is its own polyhedron
    return 1.5 * k * r + 1e-4, 1.5 * p + 2e-3


def test_default_equilibrium_within_1cm(device, rng):
    """Static equilibrium V_sub(y) = m / rho of every shape at the default resolution."""
    b, refs = shapes_at_default(rng)
    model = b.finalize(device)
    y = model_equilibrium(model, device)
    for i, ref in enumerate(refs):
        eta = exact_equilibrium(ref, model.host_volume[i])
        err = abs(-y[i] - eta)
        tol = tolerance(ref)[0]
        assert err <= DRAFT_GOAL and err <= tol, (ref[:3], err, tol)


def test_default_heave_period_within_5pct(device, rng):
    """Small free heave (drag off) from 2% of the size above equilibrium: period from the
    first upward zero crossings vs T = 2 pi sqrt(m / (rho g A_wp)). Semi-implicit Euler at h = T/120
    shifts T by (omega h)^2 / 24 = 1e-4; the 2% amplitude changes A_wp by <= 0.1%."""
    b, refs = shapes_at_default(rng, linear_drag=0.0, quadratic_drag=0.0, angular_drag=0.0)
    model = b.finalize(device)
    y_eq = model_equilibrium(model, device)
    periods = []
    for i, ref in enumerate(refs):
        eta = exact_equilibrium(ref, model.host_volume[i])
        periods.append(2 * math.pi * math.sqrt(model.host_mass[i] / (RHO * G * ref[4](eta))))
    periods = np.array(periods)
    q = model.body_q.numpy()
    q[:, 1] = y_eq + 0.02 * np.array([r[1] for r in refs])
    model.body_q.assign(q)
    h = periods.min() / 120.0
    solver = BodySolver(substeps=1)
    s0, s1 = model.state(), model.state()
    steps = int(math.ceil(3.2 * periods.max() / h))
    ys = np.empty((steps, model.body_count))
    for k in range(steps):
        solver.step(model, FlatWater(), s0, s1, h, k * h)
        s0, s1 = s1, s0
        ys[k] = s0.body_q.numpy()[:, 1]
    for i, ref in enumerate(refs):
        z = ys[:, i] - y_eq[i]
        up = np.nonzero((z[:-1] < 0) & (z[1:] >= 0))[0]
        # linear interpolation of the crossings; the first 2 periods (a light upright capsule is
        # metacentrically unstable and starts to tip later)
        tc = ((up + z[up] / (z[up] - z[up + 1])) * h)[:3]
        measured = (tc[-1] - tc[0]) / (len(tc) - 1)
        err = abs(measured / periods[i] - 1.0)
        tol = tolerance(ref)[1]
        assert len(tc) >= 3 and err <= PERIOD_GOAL and err <= tol, (ref[:3], measured, periods[i], err, tol)


def test_default_spheres_settle_within_1cm(device, rng):
    """As shipped: spheres dropped 5 cm above their draft settle (default drags, solver, 60 fps)
    within 1 cm of the analytic equilibrium."""
    radii = np.array([2.0, 0.25, *rng.uniform(0.25, 2.0, 4)])
    dens = np.array([50.0, 50.0, *rng.uniform(50, 950, 4)])
    b = BodyBuilder()
    eta = []
    for k, (r, rho_b) in enumerate(zip(radii, dens)):
        e = bisect1(lambda x: sphere_cap_volume(r, x) - rho_b / RHO * 4 / 3 * math.pi * r**3, -r, r)
        eta.append(e)
        b.add_sphere(r, density=rho_b, position=(6.0 * k, -e + 0.05, 0.0))
    model = b.finalize(device)
    solver = BodySolver()
    s0, s1 = model.state(), model.state()
    for k in range(60 * 20):
        solver.step(model, FlatWater(), s0, s1, 1 / 60, k / 60)
        s0, s1 = s1, s0
    y = s0.body_q.numpy()[:, 1].astype(np.float64)
    err = np.abs(-y - np.array(eta))
    assert np.all(err <= DRAFT_GOAL), err


def test_hull_shapes_closed_and_exact_volume(rng):
    for _ in range(3):
        r, hh = rng.uniform(0.1, 3.0), rng.uniform(0.1, 3.0)
        for v, f, vol in [(*hull.sphere_hull(r), 4 / 3 * math.pi * r**3),
                          (*hull.capsule_hull(r, hh), math.pi * r * r * (2 * hh + 4 / 3 * r))]:
            hull.check_closed(f)
            assert hull.polyhedron_volume(v, f) == pytest.approx(vol, rel=1e-9)
    # the rule meets the goal by its own table, with a factor 2 margin
    for r in rng.uniform(0.05, 20.0, 20):
        assert hull.SPHERE_LEVELS[hull.sphere_level(r)][1] * r <= 0.5 * DRAFT_GOAL or r > 80
        assert hull.CAPSULE_SEGMENTS[hull.capsule_segments(r)][1] * r <= 0.5 * DRAFT_GOAL or r > 6


def test_check_closed_without_networkx():
    """Open, non-manifold and mis-wound meshes are refused by our own edge check."""
    v, f = hull.icosphere(1)
    hull.check_closed(f)
    with pytest.raises(WarpwaterError, match="not watertight .*1 faces|not watertight"):
        hull.check_closed(f[:-1])
    with pytest.raises(WarpwaterError, match="not watertight"):
        hull.check_closed(np.concatenate([f, f[:1]]))
    flipped = f.copy()
    flipped[0] = flipped[0, ::-1]
    with pytest.raises(WarpwaterError, match="consistently wound"):
        hull.check_closed(flipped)
    with pytest.raises(WarpwaterError, match="not watertight"):
        BodyBuilder().add_mesh(v, f[:-1], density=500.0)
    with pytest.raises(WarpwaterError, match="consistently wound"):
        BodyBuilder().add_mesh(v, flipped, density=500.0)


NAN = float("nan")
INF = float("inf")


@pytest.mark.parametrize("shape", ["box", "sphere", "capsule", "mesh"])
@pytest.mark.parametrize("param,value", [
    ("position", (0.0, NAN, 0.0)), ("orientation", (0.0, 0.0, INF, 1.0)), ("linear_velocity", (NAN, 0.0, 0.0)),
    ("angular_velocity", (0.0, 0.0, -INF)), ("density", NAN), ("mass", INF), ("linear_drag", NAN),
    ("quadratic_drag", INF), ("angular_drag", NAN)])
def test_nonfinite_parameter_is_named(shape, param, value):
    """A NaN/inf anywhere is refused naming that parameter, for every add_* and BodySpec."""
    v, f = hull.icosphere(1)
    sizes = {"box": {"half_extents": (0.5, 0.4, 0.3)}, "sphere": {"radius": 0.5},
             "capsule": {"radius": 0.3, "half_height": 0.5}, "mesh": {"vertices": v, "faces": f}}[shape]
    kw = {"density": 500.0, param: value}
    if param == "mass":
        kw.pop("density")
    add = getattr(BodyBuilder(), f"add_{shape}")
    with pytest.raises(WarpwaterError, match=rf"^{param} must be finite"):
        add(*sizes.values(), **kw)
    with pytest.raises(WarpwaterError, match=rf"^{param} must be finite"):
        BodySpec(shape, **sizes, **kw).validate()


@pytest.mark.parametrize("call,param", [
    (lambda b: b.add_box((0.5, NAN, 0.5), density=500.0), "half_extents"),
    (lambda b: b.add_sphere(INF, density=500.0), "radius"),
    (lambda b: b.add_capsule(0.3, NAN, density=500.0), "half_height"),
    (lambda b: b.add_capsule(NAN, 0.3, density=500.0), "radius"),
    (lambda b: b.add_mesh(np.full((12, 3), NAN), hull.icosphere(0)[1], density=500.0), "vertices"),
    (lambda b: b.add_samples([[0.0, NAN, 0.0]], [1.0], density=500.0), "points"),
    (lambda b: b.add_samples([[0.0, 0.0, 0.0]], [INF], density=500.0), "volumes"),
    (lambda b: b.add_samples([[0.0, 0.0, 0.0]], [1.0], cell_size=NAN, density=500.0), "cell_size"),
    (lambda b: b.add_samples([[0.0, 0.0, 0.0]], [1.0], density=NAN), "density"),
    (lambda b: b.add_samples([[0.0, 0.0, 0.0]], [1.0], mass=500.0, inertia=np.full((3, 3), NAN)), "inertia"),
    (lambda b: b.add_samples([[0.0, 0.0, 0.0]], [1.0], mass=500.0, position=(INF, 0, 0)), "position"),
    (lambda b: b.add_samples([[0.0, 0.0, 0.0]], [1.0], mass=500.0, angular_velocity=(0, NAN, 0)),
     "angular_velocity"),
])
def test_nonfinite_sizes_and_samples_are_named(call, param):
    with pytest.raises(WarpwaterError, match=rf"^{param} must be finite"):
        call(BodyBuilder())


def test_hundred_body_scene_equilibrium(device, rng):
    """The issue's case: 50 spheres (r 0.25..2 m) and 50 boxes, densities 50..950, one model at
    the default resolution: every sphere's static draft within 1 cm (and 1.5 k r + 0.1 mm), every
    box's within 1e-4 of its height (cells exact: float32 only)."""
    b = BodyBuilder()
    radii = rng.uniform(0.25, 2.0, 50)
    he = rng.uniform(0.2, 1.0, (50, 3))
    dens = rng.uniform(50.0, 950.0, 100)
    for k in range(50):
        b.add_sphere(radii[k], density=dens[k], position=(5.0 * k, 0, 0),
                     orientation=quat_axis(rng.normal(size=3), rng.uniform(0, 6)))
    for k in range(50):
        b.add_box(he[k], density=dens[50 + k], position=(5.0 * k, 0, 10))
    model = b.finalize(device)
    y = model_equilibrium(model, device)
    for k, r in enumerate(radii):
        eta = bisect1(lambda e: sphere_cap_volume(r, e) - dens[k] / RHO * 4 / 3 * math.pi * r**3, -r, r)
        err = abs(-y[k] - eta)
        assert err <= min(DRAFT_GOAL, 1.5 * hull.SPHERE_LEVELS[hull.sphere_level(r)][1] * r + 1e-4), (r, dens[k], err)
    box_eta = (dens[50:] / RHO * 2.0 - 1.0) * he[:, 1]
    np.testing.assert_allclose(-y[50:], box_eta, atol=1e-4)


def test_planner_reports_the_hull_accuracy_the_builder_meets():
    """The planner's body line quotes the same measured tables the builder picks hulls from, and
    those meet the documented goals (draft 1 cm, heave period 5%)."""
    from warpwater.bodies.hull import DRAFT_GOAL, PERIOD_GOAL, default_accuracy
    from warpwater.plan import SceneNeeds, plan

    draft, period = default_accuracy()
    assert draft <= 0.5 * DRAFT_GOAL + 1e-12 and period <= 0.5 * PERIOD_GOAL
    p = plan(SceneNeeds(bodies=4))
    text = "\n".join(p.reasons)
    assert f"draft within {draft * 1e3:.1f} mm" in text and f"heave period within {period:.1%}" in text

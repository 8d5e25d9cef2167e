"""Water wrench: exact cuboid cut, Archimedes, metacentric moment, drag laws, convergence.

Closed forms (float64): spherical cap V = pi d^2 (3 r - d) / 3; wall-sided box righting moment
M = rho g V sin(theta) (GM + BM tan^2(theta) / 2) with GM = KB + BM - KG, BM = I_wp / V
(exact while the deck edge stays dry and the keel wet, and the displaced volume is unchanged by
the heel, which holds for a box of density rho/2 heeled about its centre of mass: G lies in the
waterplane). Warp accumulates float32 atomics over the samples, so sums over N samples carry
~N * 6e-8 relative error; tolerances below are set from that and from the measured voxel error.
"""

import numpy as np
import pytest
import warp as wp

from warpwater.bodies import BodyBuilder, BodySolver, hull, query_water
from warpwater.bodies.cell_cut import eval_cuboid_cut
from warpwater.waves.flat import FlatWater

RHO, G = 1000.0, 9.81


def random_quat(rng):
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)


def quat_matrix(q):
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def cut_reference(w, s, n=1200):
    """Fraction and centroid of {w . u <= s}, u in [-1/2, 1/2]^3: midpoint rule over the two
    axes with the smallest |w|, exact integral along the largest (error ~ 1/n^2)."""
    k = int(np.argmax(np.abs(w)))
    i, j = [a for a in range(3) if a != k]
    g = (np.arange(n) + 0.5) / n - 0.5
    ui, uj = np.meshgrid(g, g, indexing="ij")
    lim = (s - w[i] * ui - w[j] * uj) / w[k]
    if w[k] > 0:
        lo, hi = -0.5, np.clip(lim, -0.5, 0.5)
    else:
        lo, hi = np.clip(lim, -0.5, 0.5), 0.5
    p = hi - lo
    out = np.zeros(4)
    out[3] = p.mean()
    if out[3] > 0:
        out[i], out[j] = (ui * p).mean() / out[3], (uj * p).mean() / out[3]
        out[k] = ((hi**2 - lo**2) / 2).mean() / out[3]
    return out


def test_cuboid_cut_vs_reference(device, rng):
    ws, ss, refs = [], [], []
    for case in range(24):
        rot = np.linalg.qr(rng.normal(size=(3, 3)))[0]
        if case % 4 == 0:
            rot = np.eye(3)  # axis-aligned: two weights vanish
        elif case % 4 == 1:  # nearly axis-aligned
            th = rng.choice([-1, 1]) * 10 ** rng.uniform(-6, -1.5)  # also below the 1e-3 drop threshold
            rot = np.array([[np.cos(th), -np.sin(th), 0], [np.sin(th), np.cos(th), 0], [0, 0, 1]])
        w = rot[1] * rng.uniform(0.2, 1.0, 3)
        s = rng.uniform(-0.6, 0.6) * np.abs(w).sum()
        ws.append(w)
        ss.append(s)
        refs.append(cut_reference(w, s))
    out = wp.empty(len(ws), dtype=wp.vec4, device=device)
    wp.launch(eval_cuboid_cut, len(ws), device=device,
              inputs=[wp.array(np.array(ws, np.float32), dtype=wp.vec3, device=device),
                      wp.array(np.array(ss, np.float32), dtype=float, device=device)], outputs=[out])
    # float32 inputs (w, s) limit agreement to ~1e-6; the reference to ~1e-6 (n = 1200) except
    # for the centroid of a tiny corner (F < 1e-3, a few grid cells wide), so centroids are
    # compared there through the first moment F u, which is what the torque uses
    got, ref = out.numpy().astype(np.float64), np.array(refs)
    # a tiny wet or dry corner (min(F, 1 - F) < 1e-3) is a few reference cells wide: there the
    # reference volume itself is good to ~1e-4 only
    corner = np.minimum(ref[:, 3], 1.0 - ref[:, 3]) < 1e-3
    np.testing.assert_allclose(got[~corner, 3], ref[~corner, 3], atol=1e-5)
    np.testing.assert_allclose(got[corner, 3], ref[corner, 3], atol=2e-4)
    moment, moment_ref = got[:, :3] * got[:, 3:], ref[:, :3] * ref[:, 3:]
    np.testing.assert_allclose(moment[~corner], moment_ref[~corner], atol=1e-5)
    np.testing.assert_allclose(moment[corner], moment_ref[corner], atol=2e-4)
    np.testing.assert_allclose(got[~corner, :3], ref[~corner, :3], atol=1e-5)  # centroids, no tiny corner


def test_sphere_cap_volume(device, rng):
    """Submerged volume and buoyancy of spheres (default resolution) at several immersions d."""
    r, level = rng.uniform(0.25, 2.0), rng.uniform(-1.0, 1.0)
    depths = np.linspace(0.05, 1.95, 9) * r
    b = BodyBuilder()
    for k, d in enumerate(depths):
        b.add_sphere(r, density=300.0, position=(5 * (k % 6), level + r - d, 5 * (k // 6)), orientation=random_quat(rng))
    model = b.finalize(device)
    state = model.state()
    BodySolver().eval_forces(model, FlatWater(level=level), state)
    cap = np.pi * depths**2 * (3 * r - depths) / 3
    v_sub = state.body_submerged_volume.numpy()
    # the hull's measured draft error k r (hull.SPHERE_LEVELS) times the waterplane A <= pi r^2 bounds
    # the volume error; x1.5 for orientations not in the measurement, + float32 sums (~1e-6 V)
    k = hull.SPHERE_LEVELS[hull.sphere_level(r)][1]
    np.testing.assert_allclose(v_sub, cap, atol=1.5 * k * r * np.pi * r**2 + 1e-6 * r**3)
    f = state.body_f.numpy()
    # Archimedes, eq. (13), same float32 sum
    np.testing.assert_allclose(f[:, 1], RHO * G * v_sub, rtol=1e-5)
    np.testing.assert_allclose(f[:, [0, 2]], 0.0, atol=1e-3)


def test_hull_wrench_vs_float64(device, rng):
    """Spheres, capsules and meshes on steep Gerstner waves: buoyancy from the clipped hull
    (hull.py eqs. 1-2) + sample drag + damping vs the float64 numpy reference on the model's own
    vertices (bench.bodies_bench.reference_wrench). float32 vertex depths carry ~1e-7 |y| + the
    height query's 5e-6 m (docs/bodies.md), over hull areas ~r^2: relative error ~1e-5."""
    trimesh = pytest.importorskip("trimesh")
    from warpwater.bench.bodies_bench import reference_wrench
    from warpwater.waves import GerstnerWaves

    water = GerstnerWaves.from_wind(wind_speed=9.0, count=8, seed=int(rng.integers(100)), steepness=0.8)
    ico = trimesh.creation.icosphere(subdivisions=2, radius=0.6)
    t = rng.uniform(0, 100)
    b = BodyBuilder()
    for k in range(8):
        pos = (rng.uniform(-20, 20), rng.uniform(-0.8, 0.8), rng.uniform(-20, 20))
        if k % 2 == 0:  # a sphere or the icosphere (radius >= 0.3 m), centre within 0.15 m of the surface: wet
            pos = (pos[0], float(query_water(water, [[pos[0], pos[2]]], t).height.numpy()[0]) + pos[1] * 0.15 / 0.8,
                   pos[2])
        opts = dict(density=rng.uniform(100, 900), position=pos, orientation=random_quat(rng),
                    linear_velocity=rng.normal(size=3), angular_velocity=rng.normal(size=3))
        [lambda: b.add_sphere(rng.uniform(0.3, 1.5), **opts),
         lambda: b.add_capsule(rng.uniform(0.2, 0.6), rng.uniform(0.3, 1.2), **opts),
         lambda: b.add_mesh(ico.vertices, ico.faces, **opts),
         lambda: b.add_box(rng.uniform(0.3, 0.8, 3), **opts)][k % 4]()
    model = b.finalize(device)
    state = model.state()
    BodySolver().eval_forces(model, water, state, t)
    fr, tr = reference_wrench(model, water, state.body_q.numpy(), state.body_qd.numpy(), t)
    f = state.body_f.numpy().astype(np.float64)
    scale = (RHO * G * model.host_volume)[:, None]
    assert np.sum(f[:, 1] > 0.0) >= 4  # the test says something: the bodies placed at the surface are wet
    np.testing.assert_allclose(f[:, :3] / scale, fr / scale, atol=3e-5)
    np.testing.assert_allclose(f[:, 3:] / scale, tr / scale, atol=3e-5)  # arms <= 2 m


@pytest.mark.parametrize("axis", [0, 2])
def test_box_righting_moment(device, rng, axis):
    """Heel a box (density rho/2: centre of mass in the waterplane) about x or z."""
    hx, hy, hz = rng.uniform(0.4, 1.0), rng.uniform(0.15, 0.3), rng.uniform(0.4, 1.0)
    level = rng.uniform(-1, 1)
    draft = hy  # T = (rho_b / rho) 2 hy
    beam = 2 * (hz if axis == 0 else hx)  # width across the heel axis
    vol = 8 * hx * hz * draft / 2
    bm = beam**2 / (12 * draft)
    gm = draft / 2 + bm - hy
    max_angle = np.degrees(np.arctan(hy / (beam / 2))) * 0.8  # deck edge stays dry
    angles = np.radians(np.concatenate([[0.5, -1.0], rng.uniform(1.0, max_angle, 4)]))
    b = BodyBuilder()
    for k, th in enumerate(angles):
        q = np.zeros(4)
        q[axis], q[3] = np.sin(th / 2), np.cos(th / 2)
        b.add_box((hx, hy, hz), density=RHO / 2, position=(5 * k, level, 0), orientation=q, samples_per_axis=4)
    model = b.finalize(device)
    state = model.state()
    BodySolver().eval_forces(model, FlatWater(level=level), state)
    f = state.body_f.numpy()
    moment = -RHO * G * vol * np.sin(angles) * (gm + bm * np.tan(angles) ** 2 / 2)
    np.testing.assert_allclose(f[:, 3 + axis], moment, rtol=2e-4, atol=1e-3)
    np.testing.assert_allclose(f[:, 1], RHO * G * vol, rtol=1e-5)
    # small angle: the metacentric-height formula M = -rho g V GM theta
    np.testing.assert_allclose(f[0, 3 + axis], -RHO * G * vol * gm * angles[0], rtol=1e-3)


def test_fully_submerged_any_shape(device, rng):
    """Deep under water: force rho g V straight up, no torque (sample centroid = centre of mass)."""
    trimesh = pytest.importorskip("trimesh")
    cone = trimesh.creation.cone(radius=0.4, height=1.0)
    b = BodyBuilder()
    b.add_box(rng.uniform(0.2, 0.6, 3), density=2000.0, orientation=random_quat(rng))
    b.add_sphere(0.4, density=2000.0, position=(3, 0, 0), orientation=random_quat(rng))
    b.add_capsule(0.3, 0.4, density=2000.0, position=(6, 0, 0), orientation=random_quat(rng))
    b.add_mesh(cone.vertices, cone.faces, density=2000.0, position=(9, 0, 0), orientation=random_quat(rng))
    model = b.finalize(device)
    state = model.state()
    BodySolver().eval_forces(model, FlatWater(level=5.0), state)
    f = state.body_f.numpy()
    weight_of_water = RHO * G * model.body_volume.numpy()
    np.testing.assert_allclose(f[:, 1], weight_of_water, rtol=1e-5)
    np.testing.assert_allclose(f[:, [0, 2]], 0.0, atol=1e-6 * weight_of_water.max())
    np.testing.assert_allclose(f[:, 3:], 0.0, atol=2e-5 * weight_of_water.max())  # float32 sums, 1 m arms
    np.testing.assert_allclose(state.body_submerged_volume.numpy(), model.body_volume.numpy(), rtol=1e-5)


def test_drag_laws(device, rng):
    """Fully submerged box moving and spinning in a current: eq. (2) summed over the samples
    (float64 reference from the model's own sample points) plus the damping torque eq. (3)."""
    he = rng.uniform(0.2, 0.5, 3)
    lam1, lam2, lam3 = rng.uniform(0.5, 3.0, 3)
    v, omega = rng.uniform(-1, 1, 3), rng.uniform(-2, 2, 3)
    current = rng.uniform(-1, 1, 2)
    q = random_quat(rng)
    b = BodyBuilder()
    b.add_box(he, density=700.0, orientation=q, linear_velocity=v, angular_velocity=omega,
              linear_drag=lam1, quadratic_drag=lam2, angular_drag=lam3, samples_per_axis=3)
    model = b.finalize(device)
    state = model.state()
    BodySolver().eval_forces(model, FlatWater(level=10.0, current=current), state)
    rot = quat_matrix(q)
    r = model.sample_point.numpy().astype(np.float64) @ rot.T
    vol = model.sample_volume.numpy().astype(np.float64)
    v_rel = v + np.cross(omega, r) - np.array([current[0], 0, current[1]])
    f = -RHO * vol[:, None] * (lam1 + lam2 * np.linalg.norm(v_rel, axis=1))[:, None] * v_rel
    f[:, 1] += RHO * G * vol
    inertia_world = rot @ model.body_inertia.numpy()[0].astype(np.float64) @ rot.T
    torque = np.cross(r, f).sum(0) - lam3 * inertia_world @ omega
    out = state.body_f.numpy()[0]
    np.testing.assert_allclose(out[:3], f.sum(0), rtol=1e-4, atol=1e-4 * np.abs(f).max())
    np.testing.assert_allclose(out[3:], torque, rtol=1e-4, atol=1e-4 * np.abs(torque).max())

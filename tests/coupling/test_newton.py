"""Newton adapter (CPU): the wrench added to Newton's body_f equals warpwater's own wrench for
the same body in warpwater's frame; a box of density 500 settles at half draft in Newton.

Skipped when Newton (the ``warpwater[newton]`` extra) is not installed."""

import importlib.util
import os
import sys

import numpy as np
import pytest
import warp as wp

newton = pytest.importorskip("newton")

from warpwater.bodies import BodyBuilder, BodySolver  # noqa: E402
from warpwater.core import WarpwaterError  # noqa: E402
from warpwater.coupling.newton import ZUP_TO_YUP, NewtonBuoyancy, yup_to_zup, zup_to_yup  # noqa: E402
from warpwater.waves import FlatWater, GerstnerWaves  # noqa: E402

EXAMPLES = os.path.join(os.path.dirname(__file__), "..", "..", "examples")


def unit_quat(rng):
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)


def qmul(a, b):
    return np.concatenate([a[3] * b[:3] + b[3] * a[:3] + np.cross(a[:3], b[:3]), [a[3] * b[3] - a[:3] @ b[:3]]])


def qrot(q, v):
    t = 2.0 * np.cross(q[:3], v)
    return v + q[3] * t + np.cross(q[:3], t)


def native_wrench(add, args, density, pos_n, q_n, v_com_n, w_n, com_n, water, t, **kw):
    """warpwater's wrench on the shape at a Newton (Z-up) pose, returned in Newton's frame about com_n."""
    c = np.array(ZUP_TO_YUP)
    b = BodyBuilder()
    getattr(b, add)(*args, density=density, position=zup_to_yup(pos_n), orientation=qmul(c, q_n),
                    linear_velocity=zup_to_yup(v_com_n + np.cross(w_n, pos_n - com_n)),
                    angular_velocity=zup_to_yup(w_n), **kw)
    model = b.finalize("cpu")
    state = model.state()
    BodySolver().eval_forces(model, water, state, t=t)
    f = state.body_f.numpy()[0].astype(np.float64)
    force, torque = yup_to_zup(f[:3]), yup_to_zup(f[3:])
    return force, torque + np.cross(pos_n - com_n, force)


def test_conversions_are_a_rotation(rng):
    v = rng.normal(size=(5, 3))
    np.testing.assert_allclose(yup_to_zup(zup_to_yup(v)), v)
    np.testing.assert_allclose(zup_to_yup([0.0, 0.0, 1.0]), [0.0, 1.0, 0.0])  # Newton up -> warpwater up
    np.testing.assert_allclose(zup_to_yup(v), [qrot(np.array(ZUP_TO_YUP), x) for x in v], atol=1e-12)
    a, b = rng.normal(size=3), rng.normal(size=3)
    np.testing.assert_allclose(np.cross(zup_to_yup(a), zup_to_yup(b)), zup_to_yup(np.cross(a, b)), atol=1e-12)


def test_wrench_matches_warpwater(rng):
    """One Newton body with a box and a Z-axis capsule, offset and rotated in the body, at a random
    pose and twist on a Gerstner sea: force and torque about the COM vs warpwater's own bodies.
    Tolerance: float32 sums of ~100 samples (1e-5 relative) plus the proxies' float32 poses."""
    water = GerstnerWaves.from_wind(wind_speed=rng.uniform(4.0, 8.0), count=4, seed=int(rng.integers(100)),
                                    steepness=0.6)
    from warpwater.bodies.water_query import query_water

    builder = newton.ModelBuilder()
    t = rng.uniform(0.0, 10.0)
    # the body straddles the local surface (troughs reach below -0.5 m on this sea)
    xy = rng.uniform(-5, 5, 2)
    w = zup_to_yup([xy[0], xy[1], 0.0])
    eta = float(query_water(water, [[w[0], w[2]]], t, "cpu").numpy()["height"][0])
    qb, pb = unit_quat(rng), np.array([xy[0], xy[1], eta + rng.uniform(-0.3, 0.1)])
    body = builder.add_body(xform=wp.transform(wp.vec3(*pb), wp.quat(*qb)))
    he = rng.uniform(0.2, 0.6, 3)
    r, hh = rng.uniform(0.1, 0.3), rng.uniform(0.2, 0.5)
    shapes = [(np.array([0.3, -0.1, 0.05]), unit_quat(rng)), (np.array([-0.4, 0.2, -0.1]), unit_quat(rng))]
    density = rng.uniform(300.0, 800.0)
    cfg = newton.ModelBuilder.ShapeConfig(density=density)
    builder.add_shape_box(body, xform=wp.transform(wp.vec3(*shapes[0][0]), wp.quat(*shapes[0][1])),
                          hx=he[0], hy=he[1], hz=he[2], cfg=cfg)
    builder.add_shape_capsule(body, xform=wp.transform(wp.vec3(*shapes[1][0]), wp.quat(*shapes[1][1])),
                              radius=r, half_height=hh, cfg=cfg)
    model = builder.finalize(device="cpu")
    state = model.state()
    twist = np.concatenate([rng.normal(size=3) * 0.5, rng.normal(size=3) * 0.5])
    state.body_qd.assign(np.array([twist], dtype=np.float32))
    coupling = NewtonBuoyancy(model, water, samples_per_axis=4)
    state.clear_forces()
    coupling.apply(state, t)
    got = state.body_f.numpy()[0].astype(np.float64)

    com = pb + qrot(qb, model.body_com.numpy()[0].astype(np.float64))
    total_f, total_t = np.zeros(3), np.zeros(3)
    capsule_y_to_z = np.array([np.sqrt(0.5), 0.0, 0.0, np.sqrt(0.5)])
    for (p_local, q_local), (add, args, extra) in zip(shapes, [("add_box", (he,), None),
                                                               ("add_capsule", (r, hh), capsule_y_to_z)]):
        q = qmul(qb, q_local)
        if extra is not None:
            q = qmul(q, extra)
        f, tau = native_wrench(add, args, density, pb + qrot(qb, p_local), q, twist[:3], twist[3:], com, water, t,
                               samples_per_axis=4)
        total_f += f
        total_t += tau
    scale_f = 1000.0 * 9.81 * (8 * he.prod() + np.pi * r * r * (2 * hh + 4 * r / 3))
    np.testing.assert_allclose(got[:3], total_f, atol=2e-5 * scale_f)
    np.testing.assert_allclose(got[3:], total_t, atol=2e-5 * scale_f)
    assert abs(got[2]) > 0.0  # something was submerged or the test says nothing


def test_explicit_samples_match_shape_samples(rng):
    """A body given its box's sample points explicitly gets the shape-derived wrench."""
    he = rng.uniform(0.3, 0.6, 3)
    builder = newton.ModelBuilder()
    for _ in range(2):
        b = builder.add_body(xform=wp.transform(wp.vec3(0.0, 0.0, rng.uniform(-0.2, 0.2)), wp.quat(*unit_quat(rng))))
        builder.add_shape_box(b, hx=he[0], hy=he[1], hz=he[2], cfg=newton.ModelBuilder.ShapeConfig(density=500.0))
    model = builder.finalize(device="cpu")
    ref = BodyBuilder()
    ref.add_box(he, density=500.0, samples_per_axis=3)
    ref_model = ref.finalize("cpu")
    pts, vols = ref_model.sample_point.numpy(), ref_model.sample_volume.numpy()
    cell = ref_model.body_cell_size.numpy()[0]
    shaped = NewtonBuoyancy(model, FlatWater(), bodies=[0], samples_per_axis=3)
    explicit = NewtonBuoyancy(model, FlatWater(), bodies=[0],
                              samples={0: {"points": pts, "volumes": vols, "cell_size": cell}})
    state = model.state()
    state.body_q.assign(np.concatenate([state.body_q.numpy()[1:], state.body_q.numpy()[1:]]))  # same pose
    f1 = wp.zeros(2, dtype=wp.spatial_vector, device="cpu")
    f2 = wp.zeros(2, dtype=wp.spatial_vector, device="cpu")
    shaped.apply(state, 0.0, body_f=f1)
    explicit.apply(state, 0.0, body_f=f2)
    a, b = f1.numpy(), f2.numpy()
    assert np.all(a[1] == 0.0)  # body 1 was not chosen
    np.testing.assert_allclose(b, a, atol=1e-5 * abs(a).max())


def test_example_box_settles_at_half_draft():
    """examples/newton_floating_box.py: density 500 -> draft h/2 within 1% (test_final), CPU."""
    spec = importlib.util.spec_from_file_location("newton_floating_box", os.path.join(EXAMPLES, "newton_floating_box.py"))
    mod = importlib.util.module_from_spec(spec)
    sys.modules["newton_floating_box"] = mod
    spec.loader.exec_module(mod)
    with wp.ScopedDevice("cpu"):
        example = mod.Example(waves="flat")
        for _ in range(540):  # 9 s: the heave decays as exp(-lambda_1 t / 2) from 0.25 m
            example.step()
        example.test_final()
        z = example.pose()[2]
    assert abs(z) < 0.01 * 2 * mod.HALF_EXTENTS[2]


def test_bad_inputs():
    builder = newton.ModelBuilder()
    b = builder.add_body()
    builder.add_shape_box(b, hx=1.0, hy=1.0, hz=0.02, cfg=newton.ModelBuilder.ShapeConfig(density=100.0))
    c = builder.add_body()
    builder.add_shape_cylinder(c, radius=0.5, half_height=0.5)
    model = builder.finalize(device="cpu")
    with pytest.raises(WarpwaterError, match="type CYLINDER.*explicit samples"):
        NewtonBuoyancy(model, FlatWater())
    coupling = NewtonBuoyancy(model, FlatWater(), bodies=[0])
    state = model.state()
    # a thin, light raft: heave w = sqrt(rho g A / m) ~ 50 1/s, so 0.1 s steps are refused
    with pytest.raises(WarpwaterError, match="dt=0.1 s is beyond the explicit buoyancy bound.*dt must be <="):
        coupling.apply(state, 0.0, 0.1)
    coupling.apply(state, 0.0, 0.5 * coupling.max_dt)
    with pytest.raises(WarpwaterError, match="dt must be >= 0"):
        coupling.apply(state, 0.0, -1.0)
    with pytest.raises(WarpwaterError, match="body index 7"):
        NewtonBuoyancy(model, FlatWater(), bodies=[7])
    with pytest.raises(WarpwaterError, match="WaveModel"):
        NewtonBuoyancy(model, "flat", bodies=[0])
    with pytest.raises(WarpwaterError, match="volumes must be > 0"):
        NewtonBuoyancy(model, FlatWater(), bodies=[1], samples={1: (np.zeros((2, 3)), np.array([0.1, -0.1]))})


def test_y_up_newton_model():
    """A Y-up Newton model needs no frame change: a submerged box is pushed along +Y."""
    builder = newton.ModelBuilder(up_axis=newton.Axis.Y)
    b = builder.add_body(xform=wp.transform(wp.vec3(0.0, -2.0, 0.0), wp.quat_identity()))
    builder.add_shape_box(b, hx=0.5, hy=0.5, hz=0.5, cfg=newton.ModelBuilder.ShapeConfig(density=500.0))
    model = builder.finalize(device="cpu")
    state = model.state()
    state.clear_forces()
    NewtonBuoyancy(model, FlatWater()).apply(state, 0.0)
    np.testing.assert_allclose(state.body_f.numpy()[0], [0.0, 1000.0 * 9.81, 0.0, 0.0, 0.0, 0.0], atol=0.05)

"""The ``flow`` wave model: bodies drift with the current, USD attribute round trips, the river scene."""

import os

import numpy as np
import pytest

from warpwater import BodyBuilder, BodySolver, BodySolverSettings, BodySpec, WarpwaterError
from warpwater.flow import FlowMap, FlowWater, generate_flow
from warpwater.waves import model_class

REPO = os.path.join(os.path.dirname(__file__), "..", "..")
RIVER = os.path.join(REPO, "usd_assets", "river_rocks.usda")


def test_crates_drift_at_the_local_flow_speed(rng):
    """Boxes released at rest in a parabolic-profile channel: after 6 s their mean velocity over the next
    4 s is the flow sampled along their path within 4 % (drag relaxes the slip in ~1 s; the rest is the
    advected detail's slopes and dh/dt pushing the box a little)."""
    speed = rng.uniform(0.5, 1.5)
    fm, _ = generate_flow((40.0, 12.0), (0.0, 0.0), (81, 25), centerline=[(-20.0, 0.0), (20.0, rng.uniform(-1, 1))],
                          width=10.0, speed=speed)
    water = FlowWater(fm, cycle=rng.uniform(0.8, 2.0), detail_amplitude=0.01, detail_wavelength=1.0)
    builder = BodyBuilder()
    zs = rng.uniform(-2.5, 2.5, 2)
    for z in zs:
        BodySpec("box", density=rng.uniform(350.0, 650.0), half_extents=(0.4, 0.3, 0.4),
                 position=(-15.0, 0.0, float(z))).add_to(builder, BodySolverSettings())
    model = builder.finalize("cpu")
    solver = BodySolver()
    s0, s1 = model.state(), model.state()
    dt = 1.0 / 30.0
    path, flows = [], []
    for k in range(300):
        solver.step(model, water, s0, s1, dt, k * dt)
        s0, s1 = s1, s0
        if k >= 179:
            q = s0.body_q.numpy()
            path.append(q[:, [0, 2]].copy())
            flows.append(fm.sample(q[:, [0, 2]]))
    path, flows = np.array(path), np.array(flows)
    drift = (path[-1] - path[0]) / ((len(path) - 1) * dt)
    expected = flows[:-1].mean(axis=0)
    np.testing.assert_allclose(drift, expected, atol=0.04 * speed)
    assert drift[:, 0].min() > 0.3 * speed  # they do move downstream


def test_attributes_round_trip(rng):
    fm, _ = generate_flow((20.0, 10.0), (1.0, 0.5), (41, 21), centerline=[(-9.0, 0.0), (0.0, 1.0), (11.0, 0.0)],
                          width=6.0, speed=1.2, circles=[(0.5, 0.8, 0.9)],
                          polygons=[np.array([(5.0, 0.0), (6.0, 0.2), (5.5, 1.2)])])
    m = FlowWater(fm, cycle=rng.uniform(0.5, 3), strength=rng.uniform(0.3, 1.5), detail_amplitude=0.03,
                  detail_wavelength=rng.uniform(0.5, 2), phase_noise=0.3, noise_scale=2.5, level=0.2)
    again = model_class("flow").from_attributes(m.to_attributes())
    xz = rng.uniform(-8, 8, (200, 2))
    for t in rng.uniform(0, 10, 2):
        a, b = m.evaluate(xz, t).numpy(), again.evaluate(xz, t).numpy()
        for key in ("displacement", "normal", "velocity"):
            np.testing.assert_allclose(b[key], a[key], atol=1e-6)
    # an array flow map travels as flow_values
    arr = FlowWater(FlowMap(rng.normal(size=(4, 5, 2)), center=(0, 0), size=(3, 2)), cycle=2.0)
    back = FlowWater.from_attributes(arr.to_attributes())
    np.testing.assert_array_equal(back.flow.values, arr.flow.values)


def test_flow_map_file_attribute(tmp_path, rng):
    vals = rng.normal(size=(6, 8, 2))
    path = FlowMap(vals).save_npy(tmp_path / "flow.npy")
    m = FlowWater.from_attributes({"flow_map": str(path), "flow_size": (7.0, 5.0), "cycle": 1.5})
    np.testing.assert_allclose(m.flow.values, vals, atol=1e-6)
    assert FlowWater.from_attributes(m.to_attributes()).flow.size == (7.0, 5.0)


@pytest.mark.parametrize("attrs, match", [
    ({"flow_size": (10.0, 10.0), "cycle": 0.0}, "cycle"),
    ({"flow_size": (10.0, 10.0), "phase_noise": 2.0}, "phase_noise"),
    ({"flow_size": (10.0, 10.0), "cylce": 1.0}, "unknown attributes"),
    ({"cycle": 1.0}, "flow_size"),
    ({"flow_size": (10.0, 10.0), "centerline": np.array([[0.0, 0.0]]), "width": 2.0}, "at least 2 points"),
    ({"flow_size": (10.0, 10.0), "centerline": np.array([[0.0, 0.0], [1.0, 0.0]]), "width": -2.0}, "width"),
    ({"flow_size": (10.0, 10.0), "obstacle_circles": np.array([[20.0, 0.0, 1.0]])}, "outside"),
    ({"flow_size": (10.0, 10.0), "flow_values": np.zeros((5, 2)), "flow_resolution": (2, 2)}, "flow_values"),
    ({"flow_size": (10.0, 10.0), "flow_map": "/nonexistent/flow.png"}, "does not exist"),
])
def test_bad_attributes(attrs, match):
    with pytest.raises(WarpwaterError, match=match):
        FlowWater.from_attributes(attrs)


def test_river_scene_loads_and_simulates(tmp_path):
    pytest.importorskip("pxr")
    import warpwater
    from warpwater.scene import with_overrides

    scene = warpwater.load_scene(RIVER)
    model = scene.water[0].model
    assert isinstance(model, FlowWater) and len(scene.bodies) == 3 and len(scene.meshes) >= 4
    assert model.flow.solve_info.converged
    # water between the rocks runs faster than the mean channel speed
    assert model.flow.max_speed() > 1.4
    out = warpwater.simulate(with_overrides(scene, 17), tmp_path / "river.usda", frames=3, progress=False)
    again = warpwater.load_scene(out)
    xz = np.random.default_rng(0).uniform(-20, 20, (64, 2))
    np.testing.assert_allclose(again.water[0].model.evaluate(xz, 1.0).displacement.numpy(),
                               model.evaluate(xz, 1.0).displacement.numpy(), atol=1e-6)

"""Dynamic wave layers in scenes (issue 17, point 5): USD-authored moving sources, impulses and a
follow target, two-way coupled floating bodies, `simulate` on usd_assets/boat_bay.usda."""

import os
import re

import numpy as np
import pytest

pytest.importorskip("pxr")

import warpwater as ww  # noqa: E402
from warpwater.core import WarpwaterError  # noqa: E402
from warpwater.io.usd_physics import read_body_frames  # noqa: E402
from warpwater.io.usd_frames import read_water_frames  # noqa: E402

ROOT = os.path.join(os.path.dirname(__file__), "..")
BAY = os.path.join(ROOT, "usd_assets", "boat_bay.usda")
CRATES = ["/World/Crates/CrateA", "/World/Crates/CrateB", "/World/Crates/CrateC"]
F32 = 2.0**-24
POS_TOL = 16 * F32 * 32.0
"""Float tolerance of a crate position [m]: 16 float32 ulps at |x| ~ 25 m (32 m binade)."""
FRAMES = 192
SPEED, X0 = 4.0, -40.0  # the boat: translate (-40, 0, 0) at code 0 -> (0, 0, 0) at code 240 (24 codes/s)


def _bay_text(**subs) -> str:
    text = open(BAY).read()
    for pattern, repl in subs.items():
        text, n = re.subn(pattern, repl, text)
        assert n, pattern
    return text


def _write(tmp_path, name, text) -> str:
    path = tmp_path / name
    path.write_text(text)
    return str(path)


def _no_source(tmp_path) -> str:
    return _write(tmp_path, "nosrc.usda", re.sub(r"\n\s*custom double warpwater:source_\w+ = [\d.]+", "",
                                                 open(BAY).read()))


@pytest.fixture(scope="module")
def bay_runs(tmp_path_factory):
    """The shipped bay and the same bay without the boat's source, FRAMES frames each."""
    tmp = tmp_path_factory.mktemp("bay")
    out = {}
    for name, src in (("src", BAY), ("nosrc", _no_source(tmp))):
        path = ww.simulate(ww.load_scene(src), str(tmp / f"out_{name}.usda"), frames=FRAMES, progress=False)
        out[name] = (path, {p: read_body_frames(path, p)[1] for p in CRATES})
    return out


def test_boat_bay_loads_with_its_sources_and_follow_target():
    scene = ww.load_scene(BAY)
    (water,) = scene.water
    assert water.model_name == "dynamic" and water.model.has_foam  # the boat's hull foam gave it a foam map
    inputs = water.inputs
    assert inputs.follow.path == "/World/Boat" and inputs.follow_offset == (-8.0, 0.0)
    (src,) = inputs.sources
    assert (src.prim_path, src.volume, src.radius, src.foam, src.ramp) == ("/World/Boat", 1.2, 1.2, 1.5, 0.5)
    # the track is USD's interpolation of the translate samples (linear between codes 0 and 240)
    for t in (0.0, 1.0, 2.5, 10.0, 12.0):
        np.testing.assert_allclose(src.track(t), [X0 + SPEED * min(t, 10.0), 0.0], atol=1e-12)
    assert len(scene.bodies) == 3
    assert inputs.coupling == {"hull_foam": 2.0}
    from warpwater.scene import _body_groups
    from warpwater.scene_dynamic import dynamic_drivers

    (driver,) = dynamic_drivers(scene, _body_groups(scene, 24.0, "cpu"), 0.0, "cpu")
    c = driver.coupled
    assert (c.strength, c.spread, c.hull_foam) == (1.0, 1.0, 2.0)


def test_crates_rest_until_the_wake_reaches_them(bay_runs):
    _, still = bay_runs["nosrc"]
    _, moved = bay_runs["src"]
    for p in CRATES:
        drift = np.abs(still[p] - still[p][0]).max()
        assert drift < POS_TOL, (p, drift)  # no source: at rest (equilibrium) to float tolerance, 8 s
    # CrateC (x = -16) is outside the layer's grid [boat - 32, boat + 16] m until the boat passes
    # x = -32 (t = 2 s, frame 48): until then it is exactly where the source-free run has it
    c = CRATES[2]
    before = np.abs(moved[c][:48] - still[c][:48]).max()
    assert before < POS_TOL, before
    # each crate moves (position, any axis) mostly once the boat has passed it: the wake, not the
    # bow's near field, rocks it; the boat passes x at t = (x + 40) / 4 s
    for p, x in zip(CRATES, (-22.0, -25.0, -16.0)):
        d = np.abs(moved[p] - still[p]).max(axis=1)
        passed = int((x - X0) / SPEED * 24.0)
        assert d[passed:].max() > 0.05, (p, d[passed:].max())  # 5 cm and more
        assert d[:passed].max() < 0.1 * d[passed:].max(), (p, d[:passed].max(), d[passed:].max())


def test_written_surface_has_the_wake_behind_the_boat(bay_runs):
    path, _ = bay_runs["src"]
    frames = read_water_frames(path)
    f = FRAMES - 1
    bx = X0 + SPEED * f / 24.0
    pts = frames.points[f].astype(np.float64)
    x, y, z = pts[:, 0], pts[:, 1], pts[:, 2]
    lane = np.abs(z) < 6.0
    behind = y[lane & (x > bx - 14.0) & (x < bx - 3.0)]
    ahead = y[lane & (x > bx + 3.0) & (x < bx + 9.0)]
    assert behind.size > 100 and ahead.size > 50
    assert np.var(behind) > 4.0 * np.var(ahead) > 0.0, (np.var(behind), np.var(ahead))
    assert "foam" in frames.primvars and frames.primvars["foam"][f].max() > 0.05  # the hull's foam trail


def test_simulate_equals_the_python_api_coupling(tmp_path):
    """simulate() on the bay == the same coupling driven by hand (DynamicWaves layer, CoupledStep,
    PathSource on the analytic boat path, recenter, WaterSurface)."""
    from warpwater.bodies.spec import build_bodies
    from warpwater.bodies.wave_sources import CoupledStep
    from warpwater.waves.dynamic.path_source import PathSource

    frames, fps = 30, 24.0
    out = ww.simulate(ww.load_scene(BAY), str(tmp_path / "a.usda"), frames=frames, progress=False)
    written_frames = read_water_frames(out)
    written, written_foam = written_frames.points, written_frames.primvars["foam"]
    poses = {p: read_body_frames(out, p)[1] for p in CRATES}

    scene = ww.load_scene(BAY)
    body = scene.water[0]
    layer = body.model
    model = build_bodies(scene.bodies, scene.body_solver, "cpu")
    coupled = CoupledStep(scene.body_solver.make_solver(), model, layer, base=None, hull_foam=2.0)
    boat = PathSource(layer, lambda t: np.array([X0 + SPEED * t, 0.0]), 1.2, 1.2, ramp_steps=24, hull_foam=1.5)
    surf = body.surface("cpu", outputs=("points", "normals", "foam"))
    s0, s1 = model.state(), model.state()
    layer.update(0.0)
    layer.recenter(X0 - 8.0, 0.0)
    for f in range(frames):
        t = f / fps
        while layer.steps < layer.steps_at(t):
            boat.move()
            coupled.step(s0, s1, dt=layer.dt, t=layer.state_time)
            s0, s1 = s1, s0
            layer.recenter(X0 + SPEED * layer.state_time - 8.0, 0.0)
        surf.update(t)
        pts = surf.points.numpy()
        np.testing.assert_allclose(written[f], pts, rtol=0, atol=4 * F32 * 48.0, err_msg=f"frame {f}")
        np.testing.assert_allclose(written_foam[f], surf.foam.numpy(), rtol=0, atol=4 * F32, err_msg=f"foam {f}")
        q = s0.body_q.numpy()
        for k, p in enumerate(CRATES):
            np.testing.assert_allclose(poses[p][f], q[k, :3] + 0.0, rtol=0, atol=POS_TOL, err_msg=p)
    assert layer.steps == 2 * (frames - 1)  # exactly once per layer dt (1/48 s), 2 steps a frame
    assert np.abs(written[-1][:, 1]).max() > 0.01


def test_frame_must_be_a_whole_number_of_layer_steps(tmp_path):
    scene = ww.load_scene(BAY)
    out = tmp_path / "x.usda"
    with pytest.raises(WarpwaterError, match=r"warpwater:dt = 0\.0208333 s .*fps = 25.*1 / \(fps k\)") as exc:
        ww.simulate(scene, str(out), frames=2, fps=25.0, progress=False)
    assert "1/50 = 0.02 s" in str(exc.value)
    assert not out.exists()
    # in a layered model the layer's own name
    text = _bay_text(**{r'custom token warpwater:model = "dynamic"':
                        'custom token warpwater:model = "layered"\n        custom token[] warpwater:layers = '
                        '["flat", "dynamic"]',
                        r"warpwater:(grid_size|grid_resolution|depth|dt|damping|foam_\w+) =": r"warpwater:dynamic:\1 ="})
    layered = ww.load_scene(_write(tmp_path, "layered.usda", text))
    with pytest.raises(WarpwaterError, match=r"warpwater:dynamic:dt = .*fps = 30"):
        ww.simulate(layered, str(out), frames=2, fps=30.0, progress=False)
    assert not out.exists()
    # 48 fps = one layer step a frame is fine (layered over still water)
    path = ww.simulate(layered, str(out), frames=3, fps=48.0, progress=False)
    assert read_water_frames(path).points.shape[0] == 3


BAD = [
    ({r"rel warpwater:follow = </World/Boat>": "rel warpwater:follow = </World/Nope>"},
     r"warpwater:follow names /World/Nope, which does not exist"),
    ({r"rel warpwater:follow = </World/Boat>": "rel warpwater:follow = </World/Looks>",
      r'def PhysicsScene': 'def Scope "Looks"\n    {\n    }\n\n    def PhysicsScene'},
     r"warpwater:follow names /World/Looks, a Scope, which is not Xformable"),
    ({r"custom double warpwater:source_volume = 1.2": "custom double warpwater:source_volume = nan"},
     r"warpwater:source_volume \[m\^3\] must be finite"),
    ({r"custom double warpwater:source_volume = 1.2": "custom double warpwater:source_volume = 0"},
     r"warpwater:source_volume \[m\^3\] must be > 0"),
    ({r"custom double warpwater:source_radius = 1.2": "custom double warpwater:source_radius = -1"},
     r"warpwater:source_radius \[m\] must be > 0"),
    ({r"custom double warpwater:source_radius = 1.2": "custom double warpwater:source_radius = 100"},
     r"/World/Boat.*radius must be in \(0, 7\.875\] m"),
    ({r"custom double warpwater:source_foam = 1.5": "custom double warpwater:source_foam = -1"},
     r"warpwater:source_foam \[1/s\] must be in \[0, inf\]"),
    ({r"custom double warpwater:source_radius = 1.2": "custom double warpwater:source_radus = 1.2"},
     r"unknown attribute warpwater:source_radus \(did you mean warpwater:source_radius\?\)"),
    ({r"custom double warpwater:source_radius = 1.2\n": ""}, r"/World/Boat: a moving source needs warpwater:source_radius"),
    ({r"custom double2 warpwater:follow_offset = \(-8, 0\)": "custom double3 warpwater:follow_offset = (-8, 0, 1)"},
     r"warpwater:follow_offset must be one \(x, z\)"),
    ({r"(custom double2 warpwater:follow_offset)": "custom double[] warpwater:impulse_times = [0.1, 0.2]\n"
      "        custom double2[] warpwater:impulse_points = [(0, 0)]\n"
      "        custom double[] warpwater:impulse_radii = [1]\n        custom double[] warpwater:impulse_strengths = [1]\n"
      r"        \1"}, r"warpwater:impulse_points has 1 entries but warpwater:impulse_times has 2"),
    ({r"(custom double2 warpwater:follow_offset)": "custom double[] warpwater:impulse_times = [0.1]\n"
      "        custom double2[] warpwater:impulse_points = [(0, 0)]\n"
      "        custom double[] warpwater:impulse_radii = [0]\n        custom double[] warpwater:impulse_strengths = [1]\n"
      r"        \1"}, r"warpwater:impulse_radii must be > 0"),
    ({r"(custom double2 warpwater:follow_offset)": "custom double[] warpwater:impulse_times = [0.1]\n"
      r"        \1"}, r"impulses need all of .*; missing warpwater:impulse_points"),
    ({r"coupling_hull_foam = 2": "coupling_hull_foam = -1"}, r"warpwater:coupling_hull_foam \[1/m\] must be in \[0, inf\]"),
    ({r"coupling_hull_foam = 2": "coupling_hull_foam = 2\n        custom double warpwater:coupling_strength = 1.5"},
     r"warpwater:coupling_strength must be in \[0, 1\]"),
    ({r"coupling_hull_foam = 2": "coupling_hull_foam = 2\n        custom double warpwater:coupling_spread = 0.2"},
     r"warpwater:coupling_spread \[cells\] must be in \[0.5, inf\]"),
]


@pytest.mark.parametrize("subs,message", BAD, ids=[m[:40] for _, m in BAD])
def test_bad_dynamic_inputs_are_refused_by_name(tmp_path, subs, message):
    path = _write(tmp_path, "bad.usda", _bay_text(**subs))
    out = tmp_path / "out.usda"
    with pytest.raises(WarpwaterError, match=message):
        ww.simulate(ww.load_scene(path), str(out), frames=2, progress=False)
    assert not out.exists()


def test_impulse_attributes_on_a_model_without_a_dynamic_layer_are_unknown(tmp_path):
    text = ('#usda 1.0\n(\n    metersPerUnit = 1\n    upAxis = "Y"\n)\ndef Xform "World"\n{\n    def Xform "W"\n    {\n'
            '        custom token warpwater:model = "flat"\n        custom double[] warpwater:impulse_times = [0.1]\n'
            '    }\n}\n')
    with pytest.raises(WarpwaterError, match=r"impulse_times"):
        ww.load_scene(_write(tmp_path, "flat.usda", text))
    text = text.replace("custom double[] warpwater:impulse_times = [0.1]", "rel warpwater:follow = </World>")
    with pytest.raises(WarpwaterError, match=r"/World/W: warpwater:follow moves a dynamic layer's grid.*not 'flat'"):
        ww.load_scene(_write(tmp_path, "flat2.usda", text))


def _pond(tmp_path, mpu: float, extra: str = "") -> str:
    u = 1.0 / mpu
    text = (f'#usda 1.0\n(\n    metersPerUnit = {mpu}\n    upAxis = "Y"\n    timeCodesPerSecond = 24\n)\n'
            'def Xform "World"\n{\n    def Xform "Pond"\n    {\n        custom token warpwater:model = "dynamic"\n'
            f'        custom double warpwater:grid_size = {16 * u}\n        custom int warpwater:grid_resolution = 64\n'
            '        custom double warpwater:dt = 0.020833333333333332\n'
            '        custom double[] warpwater:impulse_times = [0.25, 0.1]\n'
            f'        custom double2[] warpwater:impulse_points = [(0, 0), ({2 * u}, {-1 * u})]\n'
            f'        custom double[] warpwater:impulse_radii = [{0.5 * u}, {0.7 * u}]\n'
            f'        custom double[] warpwater:impulse_strengths = [{0.05 * u}, {-0.02 * u}]\n'
            f'        custom double2 warpwater:size = ({16 * u}, {16 * u})\n        custom int2 warpwater:resolution = (33, 33)\n'
            f'{extra}    }}\n}}\n')
    return _write(tmp_path, f"pond_{mpu:g}.usda", text)


@pytest.mark.parametrize("mpu", [1.0, 0.01])
def test_impulses_are_added_when_the_layer_reaches_their_time(tmp_path, mpu):
    from warpwater.waves.dynamic import DynamicWaves

    scene = ww.load_scene(_pond(tmp_path, mpu))
    imp = scene.water[0].inputs.impulses
    np.testing.assert_allclose(imp.times, [0.1, 0.25])  # sorted by time, in metres whatever the stage unit
    np.testing.assert_allclose(imp.points, [[2.0, -1.0], [0.0, 0.0]], rtol=1e-12)
    np.testing.assert_allclose(imp.radii, [0.7, 0.5], rtol=1e-12)
    np.testing.assert_allclose(imp.strengths, [-0.02, 0.05], rtol=1e-12)
    frames = 12
    out = ww.simulate(scene, str(tmp_path / "o.usda"), frames=frames, progress=False)
    y = read_water_frames(out).points[:, :, 1]
    # reference: the layer driven by hand, impulses at the first state time >= their time
    ref = DynamicWaves(size=16.0, resolution=64, dt=1 / 48)
    surf = ww.scene.WaterBody(ref, size=(16.0, 16.0), resolution=(33, 33)).surface("cpu", outputs=("points",))
    ref.update(0.0)
    for f in range(frames):
        t = f / 24.0
        while ref.steps < ref.steps_at(t):
            ref.step(1)
            tn = ref.state_time
            if abs(tn - 5 / 48) < 1e-9:  # 0.1 s: first state time at or after it is step 5 (0.104 s)
                ref.add_impulse(2.0, -1.0, 0.7, -0.02)
            if abs(tn - 12 / 48) < 1e-9:  # 0.25 s = step 12 exactly
                ref.add_impulse(0.0, 0.0, 0.5, 0.05)
        surf.update(t)
        np.testing.assert_allclose(y[f], surf.points.numpy()[:, 1], rtol=0, atol=1e-6, err_msg=f"frame {f}")
    assert np.abs(y[2]).max() == 0.0 and np.abs(y[3]).max() > 1e-3  # the first impulse lands in frame 3


def test_sources_in_centimetres_read_in_metres(tmp_path):
    text = open(_pond(tmp_path, 0.01)).read().replace(
        '    def Xform "Pond"',
        '    def Xform "Buoy"\n    {\n        custom double warpwater:source_volume = 500000\n'
        '        custom double warpwater:source_radius = 80\n'
        '        double3 xformOp:translate.timeSamples = { 0: (0, 0, 0), 24: (200, 0, -100) }\n'
        '        uniform token[] xformOpOrder = ["xformOp:translate"]\n    }\n    def Xform "Pond"')
    scene = ww.load_scene(_write(tmp_path, "cm.usda", text))
    (src,) = scene.water[0].inputs.sources
    assert src.volume == pytest.approx(0.5, rel=1e-12) and src.radius == pytest.approx(0.8, rel=1e-12)
    np.testing.assert_allclose(src.track(0.5), [1.0, -0.5], atol=1e-12)  # halfway, in metres


def test_the_same_scene_simulates_again_to_the_same_stage(tmp_path):
    scene = ww.load_scene(BAY)
    a = read_water_frames(ww.simulate(scene, str(tmp_path / "a.usda"), frames=6, progress=False)).points
    layer = scene.water[0].model
    assert layer.state_time is None and layer.center == (0.0, 0.0)  # still water, its authored grid_center
    b = read_water_frames(ww.simulate(scene, str(tmp_path / "b.usda"), frames=6, progress=False)).points
    assert np.array_equal(a, b) and np.abs(a[-1][:, 1]).max() > 0.0


def test_cli_simulates_the_bay(tmp_path):
    from warpwater.cli.main import main

    out = tmp_path / "bay.usda"
    assert main(["simulate", BAY, "--out", str(out), "--frames", "4", "--quiet"]) == 0
    frames = read_water_frames(str(out))
    assert frames.points.shape[0] == 4 and np.abs(frames.points[-1][:, 1]).max() > 0.0


def test_the_boat_hull_moves_in_the_written_stage(tmp_path):
    from warpwater.io.usd_read import read_scene

    out = ww.simulate(ww.load_scene(BAY), str(tmp_path / "a.usda"), frames=5, progress=False)
    (hull,) = [m for m in read_scene(out).meshes if m.path == "/World/Boat/Hull"]
    rest = ww.load_scene(BAY).meshes[0].points.astype(np.float64)  # the hull in its own frame
    np.testing.assert_array_equal(hull.point_time_codes, np.arange(5.0))
    for f in range(5):
        world = hull.point_samples[f].astype(np.float64) @ hull.local_to_world[:3, :3] + hull.local_to_world[3, :3]
        np.testing.assert_allclose(world, rest + [X0 + SPEED * f / 24.0, 0.0, 0.0], rtol=0, atol=4 * F32 * 64.0)
    # the rest (untimed) points stay those of the first pose: the output loads as a scene again
    scene = ww.load_scene(out)
    assert any(m.path == "/World/Boat/Hull" for m in scene.meshes)


def test_python_scene_bodies_on_a_dynamic_layer_are_coupled(tmp_path):
    """A Scene built in Python (no USD inputs): a box released 5 cm above equilibrium radiates
    rings into the layer; without bodies the surface stays flat."""
    from warpwater.bodies import BodySpec
    from warpwater.waves.dynamic import DynamicWaves

    def scene(with_box):
        layer = DynamicWaves(size=16.0, resolution=64, dt=1 / 48)
        water = ww.WaterBody(layer, size=(16.0, 16.0), resolution=(33, 33))
        boxes = [BodySpec("box", density=500.0, half_extents=(0.5, 0.25, 0.5), position=(0.0, 0.05, 0.0),
                          name="Box")] if with_box else []
        return ww.Scene(water=[water], bodies=boxes, fps=24.0)

    out = ww.simulate(scene(True), str(tmp_path / "a.usda"), frames=12, progress=False)
    y = read_water_frames(out).points[:, :, 1]
    assert np.abs(y[0]).max() == 0.0 and np.abs(y[-1]).max() > 1e-3  # the heaving box made waves
    _, pos, _ = read_body_frames(out, "/World/Bodies/Box")
    assert pos[-1, 1] < 0.05 - 1e-3  # it fell towards equilibrium
    flat = ww.simulate(scene(False), str(tmp_path / "b.usda"), frames=4, progress=False)
    assert np.abs(read_water_frames(flat).points[:, :, 1]).max() == 0.0
    with pytest.raises(WarpwaterError, match=r"warpwater:dt = 0\.0208333 s .*fps = 20"):
        ww.simulate(scene(True), str(tmp_path / "c.usda"), frames=2, fps=20.0, progress=False)


def test_the_renderer_plays_back_a_simulated_stages_dynamic_water(tmp_path):
    """The written frames (not the still model) are what a render of the simulated stage shows:
    at a frame's time the frame's points, between frames USD's linear interpolation."""
    from warpwater.render.scene_adapter import SceneRenderer

    out = ww.simulate(ww.load_scene(BAY), str(tmp_path / "a.usda"), frames=6, progress=False)
    written = read_water_frames(out)
    scene = ww.load_scene(out)
    assert scene.water[0].frames is not None and ww.load_scene(BAY).water[0].frames is None
    r = SceneRenderer(scene, width=32, height=20, device="cpu")
    assert not r.water.per_pixel  # the model's per-pixel normals would be still water's
    surf = r.water.surfaces[0]
    for f in (2, 5):
        r.update(f / 24.0)
        np.testing.assert_array_equal(surf.points.numpy(), written.points[f])
        np.testing.assert_array_equal(surf.foam.numpy(), written.primvars["foam"][f])
    r.update(4.5 / 24.0)
    half = 0.5 * written.points[4].astype(np.float64) + 0.5 * written.points[5]
    np.testing.assert_allclose(surf.points.numpy(), half, rtol=0, atol=2 * F32 * 48.0)
    assert np.abs(written.points[5][:, 1]).max() > 0.01  # there is a wake to show
    image = r.render(5 / 24.0)[0].numpy()
    assert np.isfinite(image).all() and image.mean() > 0.01

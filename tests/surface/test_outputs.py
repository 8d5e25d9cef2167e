"""Output-driven evaluation: a surface (and its model) computes only the outputs asked for, and
those equal the full computation's bit for bit; the BVH is built only when something asks for it."""

import itertools

import numpy as np
import pytest
import warp as wp

from warpwater import WarpwaterError
from warpwater.surface import WaterSurface
from warpwater.surface.surface import SURFACE_OUTPUTS
from warpwater.waves import WAVE_OUTPUTS, GerstnerWaves, LayeredWaves, SineWaves, SpectralOcean, Spectrum, WaveSet


def sines(rng):
    return SineWaves(WaveSet(wavelength=rng.uniform(3, 20, 3), amplitude=rng.uniform(0.05, 0.3, 3),
                             direction=rng.uniform(0, 360, 3), phase=rng.uniform(0, 6.28, 3)))


def gerstner(rng):
    ws = WaveSet(wavelength=rng.uniform(5, 30, 3), amplitude=rng.uniform(0.05, 0.3, 3),
                 direction=rng.uniform(0, 360, 3), phase=rng.uniform(0, 6.28, 3))
    ws.steepness = 0.5 / 3 / (ws.wavenumber * ws.amplitude)
    return GerstnerWaves(ws)


def ocean(seed, patches, choppiness):
    return SpectralOcean(Spectrum("jonswap", wind_speed=12.0, fetch=50_000.0), resolution=64, patch_sizes=patches,
                         choppiness=choppiness, seed=seed, foam_threshold=0.9)


OCEANS = [((80.0,), 0.0), ((80.0,), 1.0), ((120.0, 17.0), 0.0), ((120.0, 17.0), 0.8)]


def reduced_sets(with_foam):
    rest = [o for o in SURFACE_OUTPUTS if o not in ("points", "bvh") and (with_foam or o != "foam")]
    return [("points",) + c for k in range(len(rest)) for c in itertools.combinations(rest, k)]


def assert_same(full, part, times):
    """Each update of ``part`` (fewer outputs) equals ``full``'s outputs exactly, including the
    foam accumulated over several frames."""
    for t in times:
        full.update(t)
        part.update(t)
        np.testing.assert_array_equal(part.points.numpy(), full.points.numpy())
        for name in ("normals", "velocities", "foam"):
            if name in part.outputs:
                np.testing.assert_array_equal(getattr(part, name).numpy(), getattr(full, name).numpy(), err_msg=name)
            else:
                assert getattr(part, name) is None
    assert not part.has_bvh and not full.has_bvh  # nothing traced: no BVH


@pytest.mark.parametrize("make", [sines, gerstner])
def test_analytic_reduced_outputs_equal_full(make, rng):
    seed = int(rng.integers(1 << 30))
    times = rng.uniform(0, 30, 3)
    for outputs in reduced_sets(False):
        full = WaterSurface(make(np.random.default_rng(seed)), size=(30.0, 20.0), resolution=(13, 9), device="cpu")
        part = WaterSurface(make(np.random.default_rng(seed)), size=(30.0, 20.0), resolution=(13, 9), device="cpu",
                            outputs=outputs)
        assert part.outputs == frozenset(outputs)
        assert_same(full, part, times)


@pytest.mark.parametrize("patches,chop", OCEANS)
def test_ocean_reduced_outputs_equal_full(patches, chop, rng):
    """An ocean required only some outputs runs fewer transforms; what it computes is identical,
    and so is foam accumulated over frames (0.5 s apart, then a repeated time)."""
    seed = int(rng.integers(1000))
    t0 = rng.uniform(0, 20)
    times = [t0, t0 + 0.5, t0 + 1.0, t0 + 1.0, t0 + 1.7]
    for outputs in reduced_sets(True):
        model = ocean(seed, patches, chop)
        part = WaterSurface(model, size=(50.0, 37.0), resolution=(21, 17), device="cpu", outputs=outputs)
        assert model.required_outputs == frozenset(
            {"points": "displacement", "normals": "normal", "velocities": "velocity", "foam": "foam"}[o]
            for o in outputs)
        full = WaterSurface(ocean(seed, patches, chop), size=(50.0, 37.0), resolution=(21, 17), device="cpu")
        assert full.outputs == frozenset(SURFACE_OUTPUTS) - {"bvh"}
        assert_same(full, part, times)


def test_model_requirements_add_up(rng):
    model = sines(rng)
    assert model.required_outputs == frozenset(WAVE_OUTPUTS)  # nothing required: everything
    model.require(("displacement",))
    assert model.required_outputs == {"displacement"}
    model.require("velocity")
    assert model.required_outputs == {"displacement", "velocity"}
    layered = LayeredWaves([gerstner(rng), model])
    layered.require(["normal"])
    assert layered.layers[0].required_outputs == {"normal"}
    assert model.required_outputs == {"displacement", "velocity", "normal"}
    with pytest.raises(WarpwaterError, match=r"outputs: unknown wave output\(s\) \['height'\]; allowed: displacement"):
        model.require(["height"])


def test_bvh_is_lazy_and_refitted(rng):
    surf = WaterSurface(sines(rng), size=(20.0, 20.0), resolution=(9, 9), device="cpu", outputs=("points",))
    for t in (0.0, 0.5):
        surf.update(t)
    assert not surf.has_bvh
    mesh = surf.mesh
    assert surf.has_bvh and surf.mesh is mesh and mesh.points.ptr == surf.points.ptr
    refits = []
    refit = mesh.refit
    mesh.refit = lambda: (refits.append(1), refit())
    surf.update(3.0)  # once built, every update refits it (whoever holds it traces a current tree)
    surf.update(3.5)
    assert surf.mesh is mesh and len(refits) == 2


def test_bad_outputs(rng):
    with pytest.raises(WarpwaterError, match=r"outputs: unknown surface output\(s\) \['colour'\]; allowed: points"):
        WaterSurface(sines(rng), resolution=(3, 3), outputs=("points", "colour"))
    with pytest.raises(WarpwaterError, match="outputs: 'foam' needs a wave model with foam"):
        WaterSurface(sines(rng), resolution=(3, 3), outputs=("foam",))
    surf = WaterSurface(sines(rng), resolution=(3, 3), outputs=())  # points are always computed
    assert surf.outputs == {"points"}


@pytest.mark.filterwarnings("ignore:the scene has no")
def test_bvh_built_for_the_renderer_only(rng):
    """Rendering traces rays: the renderer's water holds a wp.Mesh (over the placed surface
    points) and draws a lit image; the surfaces it displaces build no second BVH of their own."""

    from warpwater.render.scene_adapter import SceneRenderer
    from warpwater.scene import Scene, WaterBody

    scene = Scene(water=[WaterBody(sines(rng), size=(20.0, 20.0), resolution=(9, 9))])
    r = SceneRenderer(scene, 16, 9, "cpu")
    image = r.render(0.5)[0]
    assert isinstance(r.render_scene.water.mesh, wp.Mesh) and r.render_scene.water.mesh.points.shape[0] >= 81
    assert np.isfinite(np.asarray(image)).all() and np.asarray(image).max() > 0
    assert all(not s.has_bvh for s in r.water.surfaces)


def test_bvh_output_builds_it_now(rng):
    """outputs with "bvh": the wp.Mesh exists from construction, over the surface's points, and
    every update refits it."""
    surf = WaterSurface(sines(rng), size=(20.0, 20.0), resolution=(9, 9), device="cpu", outputs=("points", "bvh"))
    assert surf.has_bvh and surf.outputs == {"points", "bvh"} and surf.normals is None
    mesh = surf.mesh
    assert isinstance(mesh, wp.Mesh) and mesh.points.ptr == surf.points.ptr
    refits = []
    refit = mesh.refit
    mesh.refit = lambda: (refits.append(1), refit())
    for t in (0.0, 1.3):
        surf.update(t)
    assert surf.mesh is mesh and len(refits) == 2

"""The caustics map against Mitsuba 3's light-traced floor irradiance (warpwater.bench.caustics_reference)."""

import numpy as np
import pytest

from warpwater.render import Renderer, RenderScene, RenderWater, Sun
from warpwater.render.caustics import CausticsMap
from warpwater.render.demo import checkerboard_floor
from warpwater.surface import WaterSurface
from warpwater.waves import SineWaves, WaveSet

from render_helpers import np_fresnel

pytest.importorskip("mitsuba")
from warpwater.bench.caustics_reference import floor_irradiance  # noqa: E402

DEPTH = 2.0
RES = 16
BLOCK = 4


def _water_scene(rng, amplitude):
    """Sines over a 14 m grid (0.1 m spacing) over a white floor at -DEPTH, sun 45-75 deg up from a
    random azimuth, no absorption (the reference's floor is its own receiver plane)."""
    waves = WaveSet(wavelength=rng.uniform(1.2, 3.5, 3), amplitude=amplitude * np.array([1.0, 0.6, 0.4]),
                    direction=rng.uniform(0.0, 360.0, 3))
    surf = WaterSurface(SineWaves(waves), size=(14.0, 14.0), resolution=(141, 141), device="cpu")
    surf.update(float(rng.uniform(0.0, 10.0)))
    sun = Sun.from_angles(rng.uniform(45.0, 75.0), rng.uniform(0.0, 360.0), irradiance=3.0)
    floor = checkerboard_floor((20.0, 20.0), (1, 1), -DEPTH, ((1.0, 1.0, 1.0),) * 2, device="cpu")
    return RenderScene([floor], RenderWater(surf.mesh, surf.normals, absorption=(0.0, 0.0, 0.0)), sun, None)


def _flat_irradiance(sun, ior):
    """E_sun l_y (1 - F(l_y)): the flux through flat water reaches a parallel floor unchanged."""
    l = np.asarray(sun.direction, np.float64)
    return np.asarray(sun.irradiance) * l[1] * (1.0 - np_fresnel(l[1], 1.0, ior))


def _blocks(e, k=BLOCK):
    n = e.shape[0] // k
    return e.reshape(n, k, n, k, 3).mean(axis=(1, 3))


def _error(a, b):
    """mean |a - b| / mean b over BLOCK x BLOCK cell blocks (the bench's GT metric on the map)."""
    return float(np.abs(_blocks(a) - _blocks(b)).mean() / _blocks(b).mean())


def test_flat_water_matches_closed_form(rng):
    scene = _water_scene(rng, 1e-7)  # flat to float32
    size = 3.0
    e = floor_irradiance(scene, (-1.5, -1.5), size, RES, -DEPTH, spp=1024)
    ref = _flat_irradiance(scene.sun, scene.water.ior)
    # the image mean is a mean of ~spp R^2 p independent light paths: 5 standard errors (from
    # the pixels' own spread) plus float32 accumulation
    se = e.std(axis=(0, 1)) / RES
    assert np.all(np.abs(e.mean(axis=(0, 1)) - ref) < 5.0 * se + 1e-4 * ref), (e.mean(axis=(0, 1)), ref, se)
    assert np.all(se < 0.01 * ref)  # the test has power: its tolerance is under 5 %


def test_caustics_map_matches_light_traced_floor(rng):
    scene = _water_scene(rng, 0.06)
    size, origin = 3.2, (-1.6, -1.6)
    spp = 4096
    a = floor_irradiance(scene, origin, size, RES, -DEPTH, spp=spp // 2, seed=1)
    b = floor_irradiance(scene, origin, size, RES, -DEPTH, spp=spp // 2, seed=2)
    gt = 0.5 * (a + b)
    noise = _error(a, gt)  # E |a - gt| = E |gt - L|: the ground truth's own noise in the metric
    r = Renderer(4, 4, "cpu")

    def caustics(**kw):
        cm = CausticsMap(origin, (size, size), resolution=RES, rays=16 * RES, floor_depth=DEPTH, blend=1.0,
                         device="cpu", **kw)
        return np.mean([cm.update(r, scene).numpy() for _ in range(4)], axis=0)

    e = caustics()
    err = _error(e, gt)
    assert _blocks(gt).max() > 1.2 * _blocks(gt).min()  # the waves focus: a real caustic pattern
    # the map: 1024 rays a cell (relative noise ~3 % a cell, 0.8 % a block); bound: the map's and
    # the reference's noise plus 1 % for the mesh (shading-normal) differences
    assert err < 0.008 + 2.0 * noise + 0.01, (err, noise)
    # the test has power: the map transposed, or without the emission margin, is clearly off
    assert _error(np.swapaxes(e, 0, 1), gt) > 2.0 * err
    e0 = caustics(margin=0.0)
    print(f"error {err:.4f} noise {noise:.4f} margin0 {_error(e0, gt):.4f}")
    assert _error(e0, gt) > err

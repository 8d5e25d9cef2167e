"""Foam is shaded as a Lambertian layer over the covered fraction of the water (seen from above)."""

import numpy as np
import pytest
import warp as wp

from render_helpers import flat_water
from warpwater.render import EnvironmentMap, Renderer, RenderScene, RenderWater, Sun, make_camera
from warpwater.core import WarpwaterError


def _render(device, foam_value, env_radiance=0.1, specular="ggx"):
    mesh, normals = flat_water(0.0, device)
    foam = None if foam_value is None else wp.full(4, float(foam_value), dtype=float, device=device)
    sun = Sun(direction=(0.3, 0.8, 0.2), irradiance=2.0)
    env = EnvironmentMap.constant((env_radiance,) * 3, sun=sun, device=device)
    scene = RenderScene([], RenderWater(mesh, normals, foam=foam, foam_albedo=(0.8, 0.8, 0.8)), sun, env)
    cam = make_camera((0.0, 3.0, -6.0), (0.0, 0.0, 0.0), width=16, height=9)
    r = Renderer(16, 9, device, specular=specular, max_bounces=1)
    out = r.render(scene, cam)
    return out["color"].numpy(), out["water_mask"].numpy().astype(bool), sun


def test_full_foam_is_lambertian(device):
    """phi = 1: L = albedo / pi (E_sun cos + E_sky), E_sky = pi L_env (constant sky), nothing else."""
    rgb, mask, sun = _render(device, 1.0)
    l = np.array(sun.direction)
    e = 2.0 * l[1] + np.pi * 0.1  # flat water, n = +Y; ambient weight 1 (Renderer default)
    assert mask.any()
    np.testing.assert_allclose(rgb[mask], 0.8 * e / np.pi, rtol=2e-3)


def test_partial_foam_blends_linearly(device):
    """L(phi) = phi L_foam + (1 - phi) L_water, and phi = 0 equals no foam array."""
    none, mask, _ = _render(device, None)
    zero, _, _ = _render(device, 0.0)
    full, _, _ = _render(device, 1.0)
    half, _, _ = _render(device, 0.35)
    np.testing.assert_allclose(zero, none, atol=1e-7)
    np.testing.assert_allclose(half[mask], 0.35 * full[mask] + 0.65 * none[mask], rtol=1e-4, atol=1e-7)


def test_foam_array_must_match_the_mesh(device):
    mesh, normals = flat_water(0.0, device)
    water = RenderWater(mesh, normals, foam=wp.zeros(3, dtype=float, device=device))
    scene = RenderScene([], water, Sun(), EnvironmentMap.constant((0.1, 0.1, 0.1), device=device))
    with pytest.raises(WarpwaterError, match="foam"):
        Renderer(8, 8, device).render(scene, make_camera((0, 3, -6), (0, 0, 0), width=8, height=8))

"""The foam layer conserves energy: a white (albedo 1) fully foamed surface under a uniform sky and no
sun returns exactly the sky's radiance (a furnace test), and an albedo above 1 is refused."""

import os
import sys

import numpy as np
import pytest
import warp as wp

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "render"))
from render_helpers import flat_water  # noqa: E402

from warpwater.core import WarpwaterError  # noqa: E402
from warpwater.render import EnvironmentMap, Renderer, RenderScene, RenderWater, Sun, make_camera  # noqa: E402


def test_white_foam_furnace(device):
    mesh, normals = flat_water(0.0, device)
    sun = Sun(direction=(0.3, 0.8, 0.2), irradiance=0.0)
    env = EnvironmentMap.constant((0.25, 0.25, 0.25), sun=sun, device=device)
    foam = wp.full(4, 1.0, dtype=float, device=device)
    scene = RenderScene([], RenderWater(mesh, normals, foam=foam, foam_albedo=(1.0, 1.0, 1.0)), sun, env)
    out = Renderer(16, 9, device, max_bounces=1).render(scene, make_camera((0.0, 3.0, -6.0), (0.0, 0.0, 0.0),
                                                                            width=16, height=9))
    mask = out["water_mask"].numpy().astype(bool)
    assert mask.any()
    # E = pi L over the upper hemisphere (order-2 SH of a constant: exact), L_out = albedo E / pi = L
    np.testing.assert_allclose(out["color"].numpy()[mask], 0.25, rtol=2e-3)


def test_albedo_above_one_is_refused(device):
    mesh, normals = flat_water(0.0, device)
    with pytest.raises(WarpwaterError, match="foam_albedo must be in \\[0, 1\\]"):
        RenderWater(mesh, normals, foam_albedo=(1.2, 0.8, 0.8))

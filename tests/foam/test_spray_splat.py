"""The spray splat pass against its formula: one droplet in front of the scene gives
C exp(-tau) + L (1 - exp(-tau)) with a = 1 at its centre (clamped to 0.999), nothing beyond
rho + 1/2 pixels, and nothing where the scene is nearer."""

import numpy as np
import pytest
import warp as wp

from warpwater.render.camera import make_camera
from warpwater.render.spray_splat import composite_splats, splat_droplets


def splat(depth_value, pos, radius, width=64, height=48):
    cam = make_camera((0.0, 0.0, 0.0), (0.0, 0.0, -10.0), width=width, height=height)
    shape = (height, width)
    depth = wp.full(shape, depth_value, dtype=float)
    water = wp.full(shape, np.inf, dtype=float)
    tau = wp.zeros(shape, dtype=float)
    wp.launch(splat_droplets, 1, inputs=[cam, wp.array([pos], dtype=wp.vec3), wp.array([radius], dtype=float), 0,
                                        depth, water], outputs=[tau])
    color = wp.full(shape, wp.vec3(0.2, 0.4, 0.6), dtype=wp.vec3)
    wp.launch(composite_splats, shape, inputs=[tau, wp.vec3(1.0, 1.0, 1.0)], outputs=[color])
    return cam, tau.numpy(), color.numpy()


def test_one_droplet():
    cam, tau, color = splat(np.inf, (0.0, 0.0, -10.0), 0.3)
    fx = 64 / (2 * cam.tan_half_fov_x)
    rho = 0.3 * fx / 10.0
    assert rho > 1.5
    # the droplet projects to the image centre (between pixels 31 and 32, 23 and 24)
    a = 0.999
    np.testing.assert_allclose(color[23, 31], np.array([0.2, 0.4, 0.6]) * (1 - a) + a, rtol=1e-5)
    yy, xx = np.mgrid[0:48, 0:64] + 0.5
    r = np.hypot(xx - 32.0, yy - 24.0)
    cov = np.clip(rho + 0.5 - r, 0, 1)
    # float32 sqrt and log: a few ulp of tau <= 6.9
    np.testing.assert_allclose(tau, -np.log(1 - np.minimum(cov, 0.999)), rtol=1e-5, atol=1e-5)
    assert np.all(tau[r > rho + 0.5 + 1e-4] == 0)


@pytest.mark.parametrize("depth", [5.0])
def test_hidden_droplet_draws_nothing(depth):
    _, tau, color = splat(depth, (0.0, 0.0, -10.0), 0.3)
    assert tau.max() == 0.0
    np.testing.assert_allclose(color, np.broadcast_to([0.2, 0.4, 0.6], color.shape), rtol=1e-6)


def test_droplet_behind_camera_draws_nothing():
    _, tau, _ = splat(np.inf, (0.0, 0.0, 10.0), 0.3)
    assert tau.max() == 0.0

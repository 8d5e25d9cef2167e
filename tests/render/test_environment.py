"""Environment lookups, the baked sky, SH irradiance and the sun disc."""

import math

import numpy as np
import pytest
import warp as wp

from warpwater.core import WarpwaterError
from warpwater.render import EnvironmentMap, Sun
from warpwater.render.environment import eval_daylight_sky


def _unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _np_sky(d, sun_dir, zenith, horizon, ground):
    """float64 CIE clear sky (Perez form) x colour ramp, as documented in environment.py."""
    a, b, c, dd, e = -1.0, -0.32, 10.0, -3.0, 0.45
    phi = lambda ct: 1 + a * np.exp(b / np.maximum(ct, 1e-3))  # noqa: E731
    f = lambda g: 1 + c * (np.exp(dd * g) - np.exp(dd * np.pi / 2)) + e * np.cos(g) ** 2  # noqa: E731
    y = np.maximum(d[:, 1], 0.0)
    gamma = np.arccos(np.clip(d @ sun_dir, -1, 1))
    theta_s = np.arccos(sun_dir[1])
    ratio = f(gamma) * phi(y) / (f(theta_s) * phi(1.0))
    w = (1 - y) ** 3
    sky = ratio[:, None] * ((1 - w)[:, None] * zenith + w[:, None] * horizon)
    s = np.clip((d[:, 1] + 0.02) / 0.04, 0, 1)
    s = s * s * (3 - 2 * s)
    return s[:, None] * sky + (1 - s)[:, None] * ground


def test_baked_cubemap_matches_analytic_sky(device):
    rng = np.random.default_rng(31)
    sun = Sun.from_angles(float(rng.uniform(10, 70)), float(rng.uniform(0, 360)))
    zen, hor, gro = rng.uniform(0.02, 0.3, (3, 3))
    env = EnvironmentMap.daylight(sun, resolution=128, zenith_color=zen, horizon_color=hor, ground_color=gro,
                                  device=device)
    d = _unit(rng.normal(size=(2000, 3)))
    d = d[np.abs(d[:, 1]) > 0.05]  # skip the 2-texel horizon blend band
    got = env.lookup(d, sun_disc=False).numpy()
    ref = _np_sky(d, np.array(sun.direction), zen, hor, gro)
    # bilinear interpolation on 128^2 faces (texel ~0.7 deg): exp(d gamma) has a kink at the sun
    # (relative slope |d| = 3 /rad), so the error there reaches ~slope x texel ~ 2 %; elsewhere < 0.6 %
    np.testing.assert_allclose(got, ref, rtol=0.03, atol=1e-5)
    assert np.median(np.abs(got - ref) / ref) < 2e-3
    # the analytic function in the kernel is the documented one (float32 only)
    out = wp.zeros(len(d), dtype=wp.vec3, device=device)
    wp.launch(eval_daylight_sky, dim=len(d), device=device, outputs=[out],
              inputs=[env.sky, wp.array(d.astype(np.float32), dtype=wp.vec3, device=device)])
    np.testing.assert_allclose(out.numpy(), ref, rtol=1e-4, atol=1e-6)


def test_latlong_layout_and_bilinear(device):
    rng = np.random.default_rng(32)
    h, w = 8, 16
    img = rng.uniform(0, 1, (h, w, 3))
    env = EnvironmentMap.from_latlong(img, intensity=2.0, device=device)
    rows, cols = np.meshgrid(np.arange(h), np.arange(w), indexing="ij")
    theta = (rows.ravel() + 0.5) / h * np.pi
    phi = ((cols.ravel() + 0.5) / w - 0.5) * 2 * np.pi
    d = np.stack([np.sin(theta) * np.sin(phi), np.cos(theta), -np.sin(theta) * np.cos(phi)], 1)
    got = env.lookup(d).numpy()
    # texel centres return the texel (x intensity); float32 round trip of the angles: 1e-4
    np.testing.assert_allclose(got, 2.0 * img.reshape(-1, 3), atol=1e-4)
    # -Z on the horizon is the middle of the image: average of the four central texels
    mid = env.lookup(np.array([[0.0, 0.0, -1.0]])).numpy()[0]
    np.testing.assert_allclose(mid, 2.0 * img[h // 2 - 1: h // 2 + 1, w // 2 - 1: w // 2 + 1].mean(axis=(0, 1)), atol=1e-5)
    # wrap-around in u between the last and first columns
    d_seam = np.array([[0.0, 0.0, 1.0]])  # phi = +-pi: halfway between column w-1 and 0
    np.testing.assert_allclose(env.lookup(d_seam).numpy()[0],
                               2.0 * img[h // 2 - 1: h // 2 + 1][:, [0, -1]].mean(axis=(0, 1)), atol=1e-5)


def test_sh_irradiance(device):
    rng = np.random.default_rng(33)
    c = rng.uniform(0.1, 2.0, 3)
    n = _unit(rng.normal(size=(50, 3)))
    # uniform radiance L: E(n) = pi L for every normal (only the l = 0 term)
    env = EnvironmentMap.constant(c, device=device)
    np.testing.assert_allclose(env.irradiance(n).numpy(), np.tile(np.pi * c, (50, 1)), rtol=1e-5)
    # L(w) = 1 + w_y (bands 0 and 1 only, so order-2 SH is exact): E(n) = pi + (2 pi / 3) n_y
    h, w = 128, 256
    theta = (np.arange(h) + 0.5) / h * np.pi
    img = np.repeat((1.0 + np.cos(theta))[:, None, None], w, axis=1).repeat(3, axis=2)
    env = EnvironmentMap.from_latlong(img, device=device)
    ref = np.pi + 2 * np.pi / 3 * n[:, 1]
    # midpoint quadrature on 128 rows: error O(1/h^2) ~ 1e-4
    np.testing.assert_allclose(env.irradiance(n).numpy()[:, 0], ref, atol=2e-3)
    # the cubemap projection gives the same for a sky of known SH content
    sun = Sun.from_angles(40.0, 10.0)
    cube = EnvironmentMap.daylight(sun, resolution=32, device=device)
    dirs = _unit(rng.normal(size=(20000, 3)))
    lum = cube.lookup(dirs, sun_disc=False).numpy()
    for k in range(3):  # Monte-Carlo cosine integral vs SH irradiance for three normals
        nk = n[k]
        mc = 4 * np.pi * np.mean(lum * np.maximum(dirs @ nk, 0)[:, None], axis=0)
        e = cube.irradiance(nk[None]).numpy()[0]
        # MC noise (~2 %) + order-2 truncation of a smooth sky (few %): 8 %
        np.testing.assert_allclose(e, mc, rtol=0.08)


def test_sun_disc(device):
    sun = Sun((0.2, 0.7, -0.3), irradiance=(3.0, 2.5, 2.0), angular_radius=math.radians(0.5))
    env = EnvironmentMap.constant((0.1, 0.1, 0.1), sun=sun, device=device)
    d = np.array(sun.direction)
    perp = _unit(np.cross(d, [0.0, 1.0, 0.0]))
    inside = _unit(d + math.tan(math.radians(0.4)) * perp)
    outside = _unit(d + math.tan(math.radians(0.6)) * perp)
    got = env.lookup(np.stack([d, inside, outside])).numpy()
    omega = 2 * np.pi * (1 - np.cos(math.radians(0.5)))
    disc = np.array([3.0, 2.5, 2.0]) / omega  # L = E / Omega
    np.testing.assert_allclose(got[0], 0.1 + disc, rtol=1e-5)
    np.testing.assert_allclose(got[1], 0.1 + disc, rtol=1e-5)
    np.testing.assert_allclose(got[2], 0.1, rtol=1e-5)
    np.testing.assert_allclose(env.lookup(d[None], sun_disc=False).numpy()[0], 0.1, rtol=1e-5)


def test_environment_rejects_bad_input():
    with pytest.raises(WarpwaterError, match="sun direction"):
        Sun((0.0, 0.0, 0.0))
    with pytest.raises(WarpwaterError, match="angular_radius"):
        Sun((0, 1, 0), angular_radius=0.0)
    with pytest.raises(WarpwaterError, match="image"):
        EnvironmentMap.from_latlong(np.zeros((4, 4)))
    with pytest.raises(WarpwaterError, match="resolution"):
        EnvironmentMap.daylight(resolution=1)
    with pytest.raises(WarpwaterError, match="image"):
        EnvironmentMap.from_latlong(np.full((2, 2, 3), np.nan))

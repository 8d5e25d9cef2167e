"""Screen-space refraction and caustics (projected texture, ray-traced map) against the ray tracer."""

import numpy as np
import pytest

from warpwater.core import WarpwaterError
from warpwater.render import EnvironmentMap, Material, Renderer, RenderScene, RenderWater, Sun, make_camera
from warpwater.render.caustics import CausticsMap, CausticsTexture
from warpwater.render.demo import RippleWater, box_mesh, checkerboard_floor
from warpwater.render.refraction_ss import ScreenSpaceRefraction, traced_refraction

from render_helpers import flat_water, np_fresnel

W, H = 48, 32


def _scene(rng, sigma, water=None, box=True):
    mesh, normals = flat_water(0.0, "cpu", half=40.0)
    floor = checkerboard_floor((80.0, 80.0), (8, 8), -1.0, device="cpu")
    sun = Sun.from_angles(rng.uniform(40.0, 70.0), rng.uniform(0.0, 360.0), irradiance=3.0)
    env = EnvironmentMap.constant((0.1, 0.12, 0.15), sun=sun, device="cpu")
    meshes = [floor]
    if box:
        meshes.append(box_mesh((0.0, 0.0, -3.0), (0.6, 1.0, 0.6), Material(diffuse=(0.8, 0.3, 0.1)), device="cpu"))
    w = water if water is not None else RenderWater(mesh, normals, absorption=sigma, scatter_color=(0.01, 0.02, 0.03))
    return RenderScene(meshes, w, sun, env)


def _cam():
    return make_camera((0.0, 1.5, 3.0), (0.0, -0.8, -3.0), focal_length=24.0, horizontal_aperture=36.0,
                       width=W, height=H)


def test_screen_space_refraction_flat_water_fallback_and_tint():
    rng = np.random.default_rng(21)
    sigma = tuple(rng.uniform(0.05, 0.5, 3))
    scene = _scene(rng, sigma)
    cam = _cam()
    r = Renderer(W, H, "cpu", max_bounces=1)
    b = r.render(scene, cam)
    tr = traced_refraction(r, scene, cam, b).numpy()
    ss = ScreenSpaceRefraction(strength=1.0).refraction(b, cam, scene.water, "cpu")
    lt, st = ss["refraction"].numpy(), ss["status"].numpy()
    mask = b["water_mask"].numpy() == 1
    off = mask & (st == 1)
    assert off.sum() > 0.5 * mask.sum()
    # flat water over a flat floor, strength 1: the offset sample is the refracted floor point
    # (nearest pixel: wrong only next to checker edges and the box)
    rel = np.abs(lt - tr).max(axis=2) / np.abs(tr).max(axis=2).clip(1e-6)
    assert np.mean(rel[off] < 1e-3) > 0.8
    # fallback where the offset lands on the box above the water: the pixel itself, tinted by dz
    fb = mask & (st == 2)
    assert fb.sum() > 0
    dz = np.minimum(b["depth"].numpy()[fb] - b["water_depth"].numpy()[fb], 50.0)
    t = np.exp(-np.outer(dz, sigma))
    expect = t * b["scene_color"].numpy()[fb] + (1 - t) * np.array([0.01, 0.02, 0.03])
    np.testing.assert_allclose(lt[fb], expect, rtol=2e-5, atol=1e-6)  # float32 exp
    # composited: closer to the ray-traced frame with the offset than without it
    base = b["color"].numpy()
    e1 = np.abs(ScreenSpaceRefraction(1.0).apply(r, scene, cam, b, b["color"]).numpy() - base).mean()
    e0 = np.abs(ScreenSpaceRefraction(0.0).apply(r, scene, cam, b, b["color"]).numpy() - base).mean()
    assert e1 < e0
    with pytest.raises(WarpwaterError, match="strength"):
        ScreenSpaceRefraction(strength=-1.0)
    bad = dict(b)
    bad["water_depth"] = np.zeros((H, W, 3))
    with pytest.raises(WarpwaterError, match="water_depth.*shape"):
        ScreenSpaceRefraction().refraction(bad, cam, scene.water)


def _flat_irradiance(sun, ior, sigma, depth):
    l = np.asarray(sun.direction)
    cos_i = l[1]
    sin_t = np.sqrt(1 - cos_i ** 2) / ior
    cos_t = np.sqrt(1 - sin_t ** 2)
    f = np_fresnel(cos_i, 1.0, ior)
    return np.asarray(sun.irradiance) * cos_i * (1 - f) * np.exp(-np.asarray(sigma) * depth / cos_t)


def test_raytraced_caustics_conserve_flux():
    rng = np.random.default_rng(4)
    sigma = tuple(rng.uniform(0.05, 0.4, 3))
    scene = _scene(rng, sigma, box=False)
    r = Renderer(8, 8, "cpu")
    size = rng.uniform(2.0, 4.0)
    cm = CausticsMap((-size / 2, -size / 2), (size, size), resolution=16, rays=128, floor_depth=1.0, device="cpu")
    e = cm.update(r, scene).numpy()
    # flat water: E_floor = E l_y (1 - F(l_y)) exp(-sigma h / cos_t) everywhere (the flat-interface sun)
    ref = _flat_irradiance(scene.sun, scene.water.ior, sigma, 1.0)
    np.testing.assert_allclose(e.mean(axis=(0, 1)), ref, rtol=1e-3)  # float32 sums of 16k rays
    np.testing.assert_allclose(cm.flux_in, ref * cm.emit_area, rtol=1e-3)
    assert e.std(axis=(0, 1)).max() < 0.05 * ref.max()  # one-cell jitter noise only

    # rippled water: the pattern focuses (max/min >> 1) but the flux through the surface,
    # after Fresnel transmission and absorption, all arrives on the floor: the total equals
    # the flat prediction to second order in the slopes (k a ~ 0.07: < 1 %)
    rw = RippleWater((80.0, 80.0), (256, 256), 0.0, device="cpu")
    rw.update(rng.uniform(0.0, 5.0))
    wavy = RenderScene(scene.meshes, RenderWater(rw.body.mesh, rw.body.normals, absorption=sigma), scene.sun,
                       scene.environment)
    cw = CausticsMap((-size / 2, -size / 2), (size, size), resolution=32, rays=256, floor_depth=1.0, device="cpu")
    ew = cw.update(r, wavy).numpy()
    assert ew[..., 1].max() > 1.5 * ew[..., 1].min()
    np.testing.assert_allclose(cw.flux_in, ref * cw.emit_area, rtol=1e-2)
    # what lands in the map is what was splatted: the map's share of the emission area, to the
    # few rays the ripples move across the map's border
    splat = cw.flux_map.numpy().sum(axis=(0, 1))
    assert cw.emit_area > size * size
    assert np.all(splat <= cw.flux_in * (1 + 1e-5))
    np.testing.assert_allclose(splat, cw.flux_in * size * size / cw.emit_area, rtol=0.03)
    # blending over frames: E_k = (1 - a) E_{k-1} + a E_frame
    prev = ew.copy()
    cw.update(r, wavy)
    frame = cw.flux_map.numpy() / (size * size / 32 ** 2)
    np.testing.assert_allclose(cw.irradiance.numpy(), (1 - cw.blend) * prev + cw.blend * frame, rtol=1e-5, atol=1e-6)
    with pytest.raises(WarpwaterError, match="caustics rays"):
        CausticsMap(rays=0)


def test_caustics_shading_passes():
    rng = np.random.default_rng(9)
    sigma = (0.2, 0.1, 0.05)
    scene = _scene(rng, sigma, box=False)
    cam = _cam()
    r = Renderer(W, H, "cpu", max_bounces=1)
    b = r.render(scene, cam)
    base = b["color"].numpy()
    # on flat water the caustics map equals the ray tracer's flat-interface sun: no change
    cm = CausticsMap((-6.0, -8.0), (12.0, 12.0), resolution=24, rays=384, floor_depth=1.0, device="cpu")
    out = cm.apply(r, scene, cam, b, b["color"]).numpy()
    assert np.abs(out - base).max() < 0.03 * base.max()
    # texture caustics: tileable, animated, mean-preserving to first order, brighter/darker floor
    tex = CausticsTexture(tile=2.0, device="cpu")
    xz = rng.uniform(-3, 3, size=(64, 2))
    np.testing.assert_allclose(tex.intensity(xz, 1.3), tex.intensity(xz + [2.0, -4.0], 1.3), rtol=1e-4)
    assert np.abs(tex.intensity(xz, 0.0) - tex.intensity(xz, 0.7)).max() > 1e-3
    shaded = tex.apply(r, scene, cam, b, b["color"]).numpy()
    mask = b["water_mask"].numpy() == 1
    d = (shaded - base)[mask]
    assert d.max() > 0 and d.min() < 0
    # strength 0: unchanged
    np.testing.assert_allclose(CausticsTexture(strength=0.0, device="cpu").apply(r, scene, cam, b, b["color"]).numpy(),
                               base, atol=1e-7)
    with pytest.raises(WarpwaterError, match="integers"):
        CausticsTexture(waves=[(0.5, 1, 0.01, 1.0)])


def _caustic_texture_f64(xz, t, tile, focus, waves):
    """float64 reference of caustic_texture: I = 1 / max(|det(I + f H)|, 1/8), phases phi_k = k."""
    hxx = hxz = hzz = 0.0
    for k, (mx, mz, a, w) in enumerate(waves):
        kx, kz = 2.0 * np.pi * mx / tile, 2.0 * np.pi * mz / tile
        sn = np.sin(kx * xz[:, 0] + kz * xz[:, 1] - w * t + k)
        hxx, hxz, hzz = hxx - a * kx * kx * sn, hxz - a * kx * kz * sn, hzz - a * kz * kz * sn
    det = (1.0 + focus * hxx) * (1.0 + focus * hzz) - focus * focus * hxz * hxz
    return 1.0 / np.maximum(np.abs(det), 0.125)


@pytest.mark.parametrize("t", [0.7, 1.0e6 + 0.3, 1.0e9 + 5.25, -1.0e9])
def test_caustic_texture_at_large_t(rng, t):
    """The projected caustic pattern at any t (Unix time included) vs float64: the phase of each
    wave is anchored in float64 (split_time), so the float32 kernel phase errs by
    ~4 u (k |x| + w W + 2 pi) <= 4 * 6e-8 * (3.1 * 4 * 5 + 2.9 * 8 + 6.3) ~ 2e-5 rad; with the
    default pattern's |dI/dphase| <= ~50 (det floored at 1/8, H ~ a k^2 ~ 0.1) that is <= 1e-3
    in I (tolerance 2e-3 absolute + 1e-3 relative)."""
    tex = CausticsTexture(tile=2.0, focus=1.0, device="cpu")
    waves = tex.waves.numpy().astype(np.float64)
    waves[:, 3] = tex._omega
    xz = rng.uniform(-5.0, 5.0, size=(256, 2))
    got = tex.intensity(xz, t)
    ref = _caustic_texture_f64(xz, t, 2.0, 1.0, waves)
    np.testing.assert_allclose(got, ref, rtol=1e-3, atol=2e-3)

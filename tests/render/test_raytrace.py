"""Renderer geometry and radiometry against float64 closed forms on tiny images."""

import numpy as np
import pytest
import warp as wp
from render_helpers import (
    emissive,
    flat_water,
    horizontal_quad,
    np_camera,
    np_fresnel,
    np_project,
    np_ray,
    np_refract,
    quad_mesh,
)

from warpwater.core import WATER_IOR, WarpwaterError
from warpwater.render import (
    EnvironmentMap,
    Material,
    Renderer,
    RenderScene,
    Sun,
    RenderWater,
    make_camera,
)
from warpwater.render.demo import RippleWater, box_mesh, checkerboard_floor

NO_SUN = dict(irradiance=0.0)


def _cam(pos, target, w, h, focal=30.0, ap=36.0, up=(0, 1, 0)):
    return (make_camera(pos, target, up, focal_length=focal, horizontal_aperture=ap, width=w, height=h),
            np_camera(pos, target, up, focal, ap, w, h))


def _water(device, **kw):
    mesh, normals = flat_water(0.0, device)
    return RenderWater(mesh, normals, **kw)


def test_refraction_through_flat_water_follows_snell(device):
    rng = np.random.default_rng(41)
    depth = float(rng.uniform(0.5, 2.0))
    w, h = 64, 48
    cam, ref = _cam((0.3, 2.0, 3.0), (0.0, -1.0, -1.0), w, h)
    floor = checkerboard_floor((60.0, 60.0), (30, 30), -depth, device=device)
    scene = RenderScene([floor], _water(device), Sun(), EnvironmentMap.constant((0.2, 0.3, 0.4), device=device))
    out = Renderer(w, h, device).render(scene, cam)
    mask = out["water_mask"].numpy()
    assert mask.all()  # the camera sees water everywhere
    rows, cols = rng.integers(0, h, 12), rng.integers(0, w, 12)
    pos = out["water_refracted_position"].numpy()
    dist = out["water_refracted_distance"].numpy()
    wdepth = out["water_depth"].numpy()
    wfres = out["water_fresnel"].numpy()
    for i, j in zip(rows, cols):
        d = np_ray(ref, i, j)
        p = ref["o"] + d * (-ref["o"][1] / d[1])  # hit on y = 0
        t = np_refract(d, np.array([0.0, 1.0, 0.0]), 1.0 / WATER_IOR)
        q = p + t * (-depth / t[1])  # hit on y = -depth
        # float32 positions ~5 m (1e-6 relative) plus ray-origin offsets eps (1 + |p|) ~ 1e-4 m
        np.testing.assert_allclose(pos[i, j], q, atol=1e-3)
        assert dist[i, j] == pytest.approx(np.linalg.norm(q - p), abs=1e-3)
        assert wdepth[i, j] == pytest.approx(np.linalg.norm(p - ref["o"]), abs=1e-4)
        assert wfres[i, j] == pytest.approx(np_fresnel(-d[1], 1.0, WATER_IOR), abs=1e-5)
        # Snell's law on the recovered geometry: sin(theta_t) = sin(theta_i) / n
        sin_t = np.linalg.norm((q - p)[[0, 2]]) / np.linalg.norm(q - p)
        assert sin_t == pytest.approx(np.linalg.norm(d[[0, 2]]) / WATER_IOR, abs=2e-4)


def test_seen_through_the_water_is_the_refracted_floor_point(device):
    """Floor emissive red for x < x_b, green beyond; x_b lies between the refracted and the straight hit."""
    depth = 1.0
    w, h = 33, 25
    cam, ref = _cam((-2.0, 2.0, 0.0), (2.0, -1.0, 0.0), w, h)
    i, j = h // 2, w // 2
    d = np_ray(ref, i, j)
    p = ref["o"] + d * (-ref["o"][1] / d[1])
    t = np_refract(d, np.array([0.0, 1.0, 0.0]), 1.0 / WATER_IOR)
    q = p + t * (-depth / t[1])
    s = p + d * (-depth / d[1])
    assert q[0] < s[0] - 0.2  # refraction bends towards the vertical
    xb = 0.5 * (q[0] + s[0])
    red = quad_mesh([(xb - 50, -depth, -50), (xb - 50, -depth, 50), (xb, -depth, 50), (xb, -depth, -50)], device)
    green = quad_mesh([(xb, -depth, -50), (xb, -depth, 50), (xb + 50, -depth, 50), (xb + 50, -depth, -50)], device)
    water = _water(device, absorption=(0.0, 0.0, 0.0), scatter_color=(0.0, 0.0, 0.0))
    scene = RenderScene([emissive(red, (1.0, 0.0, 0.0)), emissive(green, (0.0, 1.0, 0.0))], water, Sun(**NO_SUN),
                        EnvironmentMap.constant((0.0, 0.0, 0.0), device=device))
    for fresnel in ("exact", "schlick"):
        c = Renderer(w, h, device, fresnel=fresnel).render(scene, cam)["color"].numpy()[i, j]
        cos_i = -d[1]
        if fresnel == "exact":
            f = np_fresnel(cos_i, 1.0, WATER_IOR)
        else:
            r0 = ((1 - WATER_IOR) / (1 + WATER_IOR)) ** 2
            f = r0 + (1 - r0) * (1 - cos_i) ** 5
        # L = (1 - F) (n_air / n_water)^2 L_floor: radiance leaving water scaled by (n_t / n_i)^2
        np.testing.assert_allclose(c, [(1 - f) / WATER_IOR**2, 0.0, 0.0], rtol=1e-4, atol=1e-6)


def test_absorption_and_inscatter_looking_straight_down(device):
    rng = np.random.default_rng(43)
    depth = float(rng.uniform(0.5, 3.0))
    sigma = rng.uniform(0.05, 1.0, 3)
    scat = rng.uniform(0.0, 0.2, 3)
    e = rng.uniform(0.5, 2.0, 3)
    w, h = 33, 25
    cam, _ = _cam((0.0, 1.0, 0.0), (0.0, -1.0, 0.0), w, h, up=(0, 0, -1))
    floor = emissive(horizontal_quad(-depth, device=device), e)
    water = _water(device, absorption=sigma, scatter_color=scat)
    scene = RenderScene([floor], water, Sun(**NO_SUN), EnvironmentMap.constant((0.0, 0.0, 0.0), device=device))
    c = Renderer(w, h, device).render(scene, cam)["color"].numpy()[h // 2, w // 2]
    r0 = ((1 - WATER_IOR) / (1 + WATER_IOR)) ** 2
    tr = np.exp(-sigma * depth)  # Beer-Lambert
    expected = (1 - r0) / WATER_IOR**2 * (e * tr + scat * (1 - tr))
    # float32 throughout; the refracted ray starts eps (1 + |p|) ~ 4e-5 m below the surface
    np.testing.assert_allclose(c, expected, rtol=2e-4)


def test_camera_under_water_looking_up(device):
    rng = np.random.default_rng(44)
    h1 = float(rng.uniform(0.3, 2.0))
    sigma = rng.uniform(0.05, 0.5, 3)
    scat = rng.uniform(0.0, 0.1, 3)
    e = rng.uniform(0.5, 2.0, 3)
    w, h = 33, 25
    cam, _ = _cam((0.0, -h1, 0.0), (0.0, 1.0, 0.0), w, h, up=(0, 0, -1))
    ceiling = emissive(horizontal_quad(2.0, device=device, up=False), e)
    water = _water(device, absorption=sigma, scatter_color=scat)
    scene = RenderScene([ceiling], water, Sun(**NO_SUN), EnvironmentMap.constant((0.0, 0.0, 0.0), device=device))
    r = Renderer(w, h, device)
    c = r.render(scene, cam)["color"].numpy()[h // 2, w // 2]
    assert r._camera_medium.numpy()[0] == 1
    r0 = ((1 - WATER_IOR) / (1 + WATER_IOR)) ** 2
    tr = np.exp(-sigma * h1)
    # in-scatter to the surface, then (1 - R0) n^2 E through it and R0 x endless water (scatter) below
    expected = scat * (1 - tr) + tr * ((1 - r0) * WATER_IOR**2 * e + r0 * scat)
    np.testing.assert_allclose(c, expected, rtol=2e-4)
    # above the water the same camera column classifies as air
    cam2, _ = _cam((0.0, 0.5, 0.0), (0.0, 1.0, 0.0), w, h, up=(0, 0, -1))
    r.render(scene, cam2)
    assert r._camera_medium.numpy()[0] == 0


def test_total_internal_reflection_seen_from_below(device):
    w, h = 48, 36
    cam, ref = _cam((0.0, -1.0, 0.0), (0.0, 0.0, -1.2), w, h, focal=12.0)
    scene = RenderScene([], _water(device), Sun(), EnvironmentMap.constant((0.5, 0.5, 0.5), device=device))
    out = Renderer(w, h, device).render(scene, cam)
    fres = out["water_fresnel"].numpy()
    mask = out["water_mask"].numpy()
    crit = np.arcsin(1.0 / WATER_IOR)
    n_tir = n_win = 0
    for i in range(h):
        for j in range(w):
            d = np_ray(ref, i, j)
            if d[1] <= 0.02:
                continue
            assert mask[i, j] == 1
            theta = np.arccos(d[1])
            if theta > crit + 0.01:
                assert fres[i, j] == 1.0
                n_tir += 1
            elif theta < crit - 0.01:
                assert fres[i, j] == pytest.approx(np_fresnel(d[1], WATER_IOR, 1.0), abs=1e-4)
                n_win += 1
    assert n_tir > 50 and n_win > 50  # the image holds both Snell's window and TIR


def test_mirror_reflection_of_emissive_quad(device):
    rng = np.random.default_rng(46)
    w, h = 64, 48
    cam, ref = _cam((0.0, 1.5, 4.0), (0.0, 0.0, -1.0), w, h)
    yq = float(rng.uniform(0.8, 1.2))
    cx, cz, half = float(rng.uniform(-0.5, 0.5)), float(rng.uniform(-3.0, -1.5)), 0.4
    quad = quad_mesh([(cx - half, yq, cz - half), (cx + half, yq, cz - half), (cx + half, yq, cz + half),
                      (cx - half, yq, cz + half)], device)
    e = np.array([2.0, 1.0, 0.5])
    scene = RenderScene([emissive(quad, e)], _water(device, roughness=0.0), Sun(**NO_SUN),
                        EnvironmentMap.constant((0.0, 0.0, 0.0), device=device))
    col = Renderer(w, h, device, refraction=False).render(scene, cam)["color"].numpy()

    def in_quad(pt, margin):
        return abs(pt[0] - cx) < half - margin and abs(pt[2] - cz) < half - margin

    n_in = 0
    for i in range(h):
        for j in range(w):
            d = np_ray(ref, i, j)
            direct = d[1] < 0 and in_quad(ref["o"] + d * ((yq - ref["o"][1]) / d[1]), -0.02)
            if direct or d[1] >= 0:
                continue
            p = ref["o"] + d * (-ref["o"][1] / d[1])
            r = d * np.array([1.0, -1.0, 1.0])
            hit = p + r * (yq / r[1])
            if in_quad(hit, 0.02):
                f = np_fresnel(-d[1], 1.0, WATER_IOR)
                np.testing.assert_allclose(col[i, j], f * e, rtol=1e-4)
                n_in += 1
            elif not in_quad(hit, -0.02):
                np.testing.assert_array_equal(col[i, j], 0.0)
    assert n_in > 10
    # the mirror image of the quad centre projects onto a pixel showing it
    row, c = np_project(ref, (cx, -yq, cz))
    assert col[int(row), int(c)][0] > 0.0


def _np_ggx_sun(n, v, l, rough, radius, ior):
    """float64 sun lobe of the renderer: GGX with alpha_eff^2 = alpha^2 + tan^2(r/2), exact Fresnel."""
    a = max(rough * rough, 1e-3)
    a = np.sqrt(a * a + np.tan(radius / 2) ** 2)
    hv = (v + l) / np.linalg.norm(v + l)
    nh, nl, nv, vh = n @ hv, n @ l, n @ v, v @ hv
    d = a * a / (np.pi * (nh * nh * (a * a - 1) + 1) ** 2)
    g1 = lambda c: 2 * c / (c + np.sqrt(a * a + (1 - a * a) * c * c))  # noqa: E731
    return d * g1(nv) * g1(nl) * np_fresnel(vh, 1.0, ior) / (4 * nl * nv) * nl


@pytest.mark.parametrize("specular", ["ggx", "blinn_phong"])
def test_sun_glint_peaks_at_mirror_pixel(device, specular):
    rng = np.random.default_rng(47)
    w, h = 64, 48
    cam, ref = _cam((0.0, 2.0, 0.0), (0.0, 0.0, -6.0), w, h)
    elev = np.radians(rng.uniform(12.0, 20.0))
    az = rng.uniform(-0.15, 0.15)
    l = np.array([np.cos(elev) * np.sin(az), np.sin(elev), -np.cos(elev) * np.cos(az)])
    sun = Sun(tuple(l), irradiance=2.0)
    rough = 0.2
    scene = RenderScene([], _water(device, roughness=rough, scatter_color=(0, 0, 0)), sun,
                        EnvironmentMap.constant((0.0, 0.0, 0.0), device=device))
    col = Renderer(w, h, device, specular=specular).render(scene, cam)["color"].numpy()
    lum = col.sum(axis=2)
    i_max, j_max = np.unravel_index(np.argmax(lum), lum.shape)
    row, c = np_project(ref, ref["o"] + l * np.array([1.0, -1.0, 1.0]))  # view ray mirrored onto the sun
    assert abs(i_max + 0.5 - row) <= 1.0 and abs(j_max + 0.5 - c) <= 1.0
    if specular == "ggx":
        d = np_ray(ref, i_max, j_max)
        expected = 2.0 * _np_ggx_sun(np.array([0.0, 1.0, 0.0]), -d, l, rough, sun.angular_radius, WATER_IOR)
        np.testing.assert_allclose(col[i_max, j_max], expected, rtol=1e-3)  # float32 lobe evaluation


def test_projected_point_hits_expected_pixel(device):
    rng = np.random.default_rng(48)
    w, h = 48, 32
    cam, ref = _cam((1.0, 1.0, 5.0), (0.0, 0.0, 0.0), w, h)
    for _ in range(3):
        i, j = int(rng.integers(2, h - 2)), int(rng.integers(2, w - 2))
        p = ref["o"] + np_ray(ref, i, j) * rng.uniform(2.0, 6.0)
        box = box_mesh(p, (0.01, 0.01, 0.01), Material(emissive=(1, 1, 1)), device=device)
        scene = RenderScene([box], None, Sun(), EnvironmentMap.constant((0, 0, 0), device=device))
        ids = Renderer(w, h, device).render(scene, cam)["material_id"].numpy()
        assert ids[i, j] == 0
        assert np.count_nonzero(ids == 0) <= 4  # a 2 cm box covers at most a pixel or two


def _all_finite(out):
    for name, arr in out.items():
        a = arr.numpy()
        if name in ("depth", "water_depth", "water_refracted_distance"):
            assert not np.any(np.isnan(a)) and np.all((a > 0) | np.isposinf(a)), name
        else:
            assert np.all(np.isfinite(a)), name


def test_no_nan_in_any_buffer(device):
    w, h = 32, 24
    water = RippleWater((10.0, 10.0), (40, 40), ripples=((0.08, 1.5, 0.3, 0.0), (0.05, 0.7, 2.0, 1.0)),
                        device=device, roughness=0.05)
    floor = checkerboard_floor((10.0, 10.0), (5, 5), -1.0, device=device)
    box = box_mesh((0.5, 0.0, -1.0), (0.3, 0.8, 0.3), Material(diffuse=(0.7, 0.3, 0.1)), device=device)
    sun = Sun.from_angles(40.0, -70.0)
    scene = RenderScene([floor, box], water.body, sun, EnvironmentMap.daylight(sun, resolution=16, device=device))
    cams = [make_camera((0.0, 1.2, 3.0), (0.0, -0.5, -2.0), width=w, height=h),
            make_camera((0.0, -0.5, 2.0), (0.0, 0.6, -2.0), width=w, height=h),
            make_camera((0.0, 0.03, 3.0), (0.0, 0.03, -2.0), width=w, height=h)]  # grazing, among the ripples
    for fresnel, specular, bounces in (("exact", "ggx", 2), ("schlick", "blinn_phong", 0), ("exact", "none", 4)):
        r = Renderer(w, h, device, fresnel=fresnel, specular=specular, max_bounces=bounces)
        for cam in cams:
            out = r.render(scene, cam)
            _all_finite(out)
            assert out["color"].numpy().max() > 0.0
        water.update(0.7)


def _rippled_pool(device, w, h):
    """(scene, camera): rippled water over a checkerboard floor, sun ahead, seen from 1.2 m up."""
    water = RippleWater((10.0, 10.0), (30, 30), ripples=((0.08, 1.5, 0.3, 0.0),), device=device)
    floor = checkerboard_floor((10.0, 10.0), (5, 5), -1.0, device=device)
    sun = Sun.from_angles(40.0, -70.0)
    scene = RenderScene([floor], water.body, sun, EnvironmentMap.daylight(sun, resolution=16, device=device))
    return scene, make_camera((0.0, 1.2, 3.0), (0.0, -0.5, -2.0), width=w, height=h)


def test_colour_without_the_buffers_pass_is_the_same(device):
    """``render(..., buffers=False)`` runs only the colour kernel: the image is the same (bit-identical
    on the CPU; the GPU's wavefront schedule sums with atomics, in any order: float32 rounding) and
    the G-buffer arrays are left as they were."""
    w, h = 24, 16
    scene, cam = _rippled_pool(device, w, h)
    full = Renderer(w, h, device).render(scene, cam)["color"].numpy()
    r = Renderer(w, h, device)
    out = r.render(scene, cam, buffers=False)
    if r.schedule == "megakernel":
        np.testing.assert_array_equal(out["color"].numpy(), full)
    else:
        np.testing.assert_allclose(out["color"].numpy(), full, rtol=1e-6, atol=1e-9)
    assert np.all(out["water_mask"].numpy() == 0) and np.all(out["depth"].numpy() == 0.0)  # untouched zeros


@pytest.mark.parametrize("tile", [(32, 32), (4, 8), (3, 5)])
def test_buffers_in_pixel_tiles_are_the_same(device, monkeypatch, tile):
    """The buffers pass launched in pixel tiles (``BUFFERS_TILE``, ragged at the image edges)
    writes every pixel exactly as the row-major launch does, and so do the wavefront schedule's
    camera rays (``WAVEFRONT_TILE``); a buffers block size whose registers an SM cannot hold is
    refused with the allowed cap."""
    from warpwater.render import raytrace

    w, h = 26, 15
    scene, cam = _rippled_pool(device, w, h)
    r = Renderer(w, h, device)
    monkeypatch.setattr(raytrace, "BUFFERS_TILE", (1, 1))
    base = {k: v.numpy().copy() for k, v in r.render(scene, cam).items()}
    monkeypatch.setattr(raytrace, "BUFFERS_TILE", tile)
    got = {k: v.numpy() for k, v in r.render(scene, cam).items()}
    for k in base:
        np.testing.assert_array_equal(got[k], base[k], err_msg=k)
    # the camera rays of the wavefront schedule in the same tiles: the same image (atomic sums:
    # float32 rounding on a GPU)
    w2 = Renderer(w, h, device, schedule="wavefront")
    ref = w2.render(scene, cam, buffers=False)["color"].numpy().copy()
    monkeypatch.setattr(raytrace, "WAVEFRONT_TILE", tile)
    np.testing.assert_allclose(w2.render(scene, cam, buffers=False)["color"].numpy(), ref, rtol=1e-6, atol=1e-9)
    if wp.get_device(device).is_cuda:
        monkeypatch.setattr(raytrace, "BUFFERS_MAX_REGISTERS", None)
        with pytest.raises(WarpwaterError, match="BUFFERS_MAX_REGISTERS <= 64"):
            r.render(scene, cam)


def test_renderer_rejects_bad_input(device):
    with pytest.raises(WarpwaterError, match="fresnel"):
        Renderer(8, 8, device, fresnel="fast")
    with pytest.raises(WarpwaterError, match="max_bounces"):
        Renderer(8, 8, device, max_bounces=8)
    with pytest.raises(WarpwaterError, match="specular"):
        Renderer(8, 8, device, specular="phong")
    env = EnvironmentMap.constant((0.1, 0.1, 0.1), device=device)
    scene = RenderScene([], None, Sun(), env)
    with pytest.raises(WarpwaterError, match="camera is 9x8"):
        Renderer(8, 8, device).render(scene, make_camera((0, 0, 0), (0, 0, -1), width=9, height=8))
    mesh = horizontal_quad(0.0, device=device)
    with pytest.raises(WarpwaterError, match="face_diffuse"):
        RenderScene([(mesh, Material(face_diffuse=np.zeros((3, 3))))], None, Sun(), env)
    with pytest.raises(WarpwaterError, match="meshes"):
        RenderScene(["not a mesh"], None, Sun(), env)
    with pytest.raises(WarpwaterError, match="normals"):
        RenderWater(mesh, wp.zeros(3, dtype=wp.vec3, device=device))
    with pytest.raises(WarpwaterError, match="roughness"):
        RenderWater(mesh, roughness=2.0)

"""SSR, planar reflections, cubemaps / probes and the hybrid against the ray tracer (CPU, tiny images)."""

import numpy as np
import pytest
import warp as wp

from warpwater.core import WarpwaterError
from warpwater.render import EnvironmentMap, Material, Renderer, RenderScene, RenderWater, Sun, make_camera
from warpwater.render.demo import box_mesh, checkerboard_floor
from warpwater.render.hybrid import ReflectionPass
from warpwater.render.planar import PlanarReflection
from warpwater.render.probes import ReflectionProbe
from warpwater.render.ssr import (
    STATUS_HIT,
    STATUS_OUT_OF_STEPS,
    SSRSettings,
    fallback_fraction,
    screen_space_reflections,
    traced_reflection,
)
from warpwater.render.camera import tile_launch_size, tile_pixel

from render_helpers import flat_water

W, H = 64, 40


def _scene(rng, box_z=-6.0):
    """Flat water at y = 0, a floor 1 m under it, a tall constant-colour box standing in it."""
    mesh, normals = flat_water(0.0, "cpu", half=40.0)
    floor = checkerboard_floor((80.0, 80.0), (4, 4), -1.0, device="cpu")
    colour = tuple(rng.uniform(0.3, 0.9, 3))
    box = box_mesh((rng.uniform(-0.5, 0.5), 0.5, box_z), (1.0, 1.5, 0.5), Material(diffuse=colour), device="cpu")
    sun = Sun.from_angles(rng.uniform(30.0, 60.0), rng.uniform(60.0, 120.0), irradiance=3.0)  # sun behind the camera
    env = EnvironmentMap.daylight(sun, resolution=16, device="cpu")
    return RenderScene([floor, box], RenderWater(mesh, normals), sun, env)


def _pinhole_rays(cam):
    """(origin, unit directions (H, W, 3)) of the pixel-centre rays, float64 from the camera's
    basis: d = f + x tan_x r + y tan_y u, x = 2 (j + 0.5) / W - 1, y = 1 - 2 (i + 0.5) / H."""
    f, r, u = (np.array(list(v), np.float64) for v in (cam.forward, cam.right, cam.up))
    x = 2.0 * (np.arange(cam.width) + 0.5) / cam.width - 1.0
    y = 1.0 - 2.0 * (np.arange(cam.height) + 0.5) / cam.height
    d = f + (x[None, :, None] * cam.tan_half_fov_x) * r + (y[:, None, None] * cam.tan_half_fov_y) * u
    return np.array(list(cam.position), np.float64), d / np.linalg.norm(d, axis=-1, keepdims=True)


def _camera(target_y=0.3, y=1.2):
    return make_camera((0.0, y, 4.0), (0.0, target_y, -6.0), focal_length=24.0, horizontal_aperture=36.0,
                       width=W, height=H)


@pytest.fixture(scope="module")
def frame():
    rng = np.random.default_rng(11)
    scene = _scene(rng)
    cam = _camera()
    r = Renderer(W, H, "cpu", max_bounces=1)
    b = {k: wp.clone(v) for k, v in r.render(scene, cam).items()}
    traced = traced_reflection(r, scene, cam, b).numpy()
    return scene, cam, r, b, traced


def test_ssr_reproduces_on_screen_reflection(frame):
    scene, cam, r, b, traced = frame
    probe = ReflectionProbe.from_environment(scene.environment, resolution=16, levels=1)
    out = screen_space_reflections(b, cam, probe, SSRSettings(max_steps=128, stride=1.0, edge_fade=0.0), "cpu")
    status = out["status"].numpy()
    hit = status == STATUS_HIT
    assert hit.sum() > 30  # the box's reflection is on screen
    err = np.abs(out["reflection"].numpy() - traced).max(axis=2) / np.abs(traced).max(axis=2).clip(1e-6)
    # nearest-pixel fetch: wrong only where the hit lands within a pixel of the box's silhouette
    # (a few %); inside the face, the same shading function at the same kind of point (float32)
    assert np.mean(err[hit] < 1e-3) > 0.85
    # misses read the sky cubemap exactly (SSR confidence 0)
    miss = (b["water_mask"].numpy() == 1) & ~hit
    np.testing.assert_allclose(out["reflection"].numpy()[miss], out["fallback"].numpy()[miss], rtol=1e-6, atol=1e-7)
    # composited frame: only reflective pixels changed, by F (L_ssr - L_rt)
    res = ReflectionPass("ssr", ssr=SSRSettings(max_steps=128, stride=1.0, edge_fade=0.0), probe=probe)(r, scene, cam, b)
    d = res["color"].numpy() - b["color"].numpy()
    expect = b["water_fresnel"].numpy()[..., None] * (res["reflection"].numpy() - traced) * (b["water_mask"].numpy()[..., None])
    np.testing.assert_allclose(d, expect, atol=1e-5)


def test_hiz_pyramid_is_the_block_minimum(rng):
    """Each level L >= 1 of the pyramid holds the minimum (depth, water distance) over its
    2^L x 2^L block of pixels and the maximum height of the water seen there, c_y + t d_y along
    the pixel-centre rays of the float64 pinhole model (blocks cut by the odd edges take what
    exists; no camera: heights +inf, the clearance off)."""
    from warpwater.render.ssr import build_hiz

    h, w = int(rng.integers(5, 40)), int(rng.integers(5, 40))
    depth = rng.uniform(0.5, 50.0, (h, w))
    depth[rng.random((h, w)) < 0.2] = np.inf
    wdepth = np.where(rng.random((h, w)) < 0.5, rng.uniform(0.5, 50.0, (h, w)), np.inf)
    cam = make_camera(rng.uniform(-2, 2, 3) + (0, 3, 0), (0.0, 0.0, 10.0), width=w, height=h)
    o, d = _pinhole_rays(cam)
    height = np.where(np.isfinite(wdepth), o[1] + wdepth * d[..., 1], -np.inf)
    full = int(np.ceil(np.log2(max(h, w))))
    for camera, top in ((cam, None), (None, None), (cam, 2)):
        hz = build_hiz(wp.array(depth, dtype=float), wp.array(wdepth, dtype=float), "cpu", camera=camera,
                       top_level=top)
        assert hz.levels == (full if top is None else top) + 1
        for lv in range(1, hz.levels):
            k = 1 << lv
            hh, ww = -(-h // k), -(-w // k)
            assert hz.dims[lv] == (hh, ww) and hz.pitch % (1 << (hz.levels - 1)) == 0
            got = hz.level(lv)
            assert got.shape == (hh, ww, 3)

            def block(a, fill, op, k=k, hh=hh, ww=ww):
                a = np.pad(a, ((0, hh * k - h), (0, ww * k - w)), constant_values=fill)
                return op(a.reshape(hh, k, ww, k), axis=(1, 3))

            for c, ref in enumerate((depth, wdepth)):
                np.testing.assert_array_equal(got[..., c], block(ref, np.inf, np.min).astype(np.float32))
            if camera is None:
                assert np.all(got[..., 2] == np.inf)
            else:
                # float32 camera basis and ray: 1e-5 relative of the distances (<= 50 m) covers it
                np.testing.assert_allclose(got[..., 2], block(height, -np.inf, np.max), rtol=0, atol=1e-4)
        if camera is not None:  # the top level's maximum, also when it has several cells
            assert hz.water_top() == pytest.approx(height[np.isfinite(height)].max(), abs=1e-4)


def test_hiz_top_level_covers_the_reach():
    """The pyramid stops at the first level whose cells span the march's reach (max_steps x
    stride pixels), and never past the 1 x 1 level; at least level 1."""
    from warpwater.render.ssr import hiz_top_level

    assert hiz_top_level(SSRSettings(max_steps=96, stride=2.0), (1080, 1920)) == 8  # 192 px -> 256
    assert hiz_top_level(SSRSettings(max_steps=64, stride=2.0), (1080, 1920)) == 7  # 128 px -> 128
    assert hiz_top_level(SSRSettings(max_steps=4096, stride=4.0), (40, 64)) == 6  # 64 px -> 1 x 1
    assert hiz_top_level(SSRSettings(max_steps=1, stride=0.5), (40, 64)) == 1


def test_hiz_march_matches_the_per_pixel_march(frame):
    """The Hi-Z march skips only cells no pixel of which can pass the tests, so with the same
    reach it finds what a linear march of stride 1 pixel finds (status equal on >= 99 % of the
    reflective pixels; the rest lie on the box's silhouette, where a mid-pixel crossing counts
    for Hi-Z), and its reflection is at least as close to the ray-traced one."""
    scene, cam, r, b, traced = frame
    probe = ReflectionProbe.from_environment(scene.environment, resolution=16, levels=1)
    mask = b["water_mask"].numpy() == 1
    outs = {m: screen_space_reflections(b, cam, probe, SSRSettings(max_steps=256, stride=1.0, edge_fade=0.0,
                                                                   method=m), "cpu") for m in ("linear", "hiz")}
    st = {m: o["status"].numpy()[mask] for m, o in outs.items()}
    assert np.mean(st["linear"] == st["hiz"]) >= 0.99
    assert (st["hiz"] == STATUS_HIT).sum() >= (st["linear"] == STATUS_HIT).sum() > 30
    err = {m: np.abs(o["reflection"].numpy() - traced)[mask].mean() for m, o in outs.items()}
    assert err["hiz"] <= err["linear"] * 1.05


def test_hiz_step_budget(frame):
    """The Hi-Z march visits at most ``max_iterations`` cells (default: ``max_steps``): with the
    default every ray of this frame ends as with no budget; with 2 cells the rays that needed
    more end with status 5 and the fallback, the hits left are hits without a budget too."""
    scene, cam, r, b, traced = frame
    probe = ReflectionProbe.from_environment(scene.environment, resolution=16, levels=1)
    mask = b["water_mask"].numpy() == 1
    run = {n: screen_space_reflections(b, cam, probe, SSRSettings(max_steps=64, stride=1.0, max_iterations=n), "cpu")
           for n in (None, 1 << 20, 2)}
    st = {n: o["status"].numpy() for n, o in run.items()}
    np.testing.assert_array_equal(st[None], st[1 << 20])
    np.testing.assert_array_equal(run[None]["reflection"].numpy(), run[1 << 20]["reflection"].numpy())
    short = st[2] == STATUS_OUT_OF_STEPS
    assert short[mask].mean() > 0.5 and not short[~mask].any()
    assert np.all(st[1 << 20][st[2] == STATUS_HIT] == STATUS_HIT)
    assert (st[2] == STATUS_HIT).sum() < (st[None] == STATUS_HIT).sum()
    np.testing.assert_array_equal(run[2]["reflection"].numpy()[short], run[2]["fallback"].numpy()[short])
    assert fallback_fraction(st[2], mask) > fallback_fraction(st[None], mask)


@wp.kernel
def _count_tile_pixels(w: int, h: int, tile_h: int, tile_w: int, hits: wp.array2d(dtype=int)):
    i, j = tile_pixel(wp.tid(), w, tile_h, tile_w)
    if i < h and j < w:
        wp.atomic_add(hits, i, j, 1)


@pytest.mark.parametrize("tile_rows", [1, 2, 4, 8])
def test_tiled_ssr_launch(frame, monkeypatch, tile_rows):
    """Warp-tile pixel orders: every pixel of a ragged image gets exactly one thread, and the
    pass's result does not depend on the order."""
    from warpwater.render import ssr

    for h, w in ((13, 37), (40, 64)):
        for th, tw in ((tile_rows, 32 // tile_rows), (tile_rows, 5 * tile_rows)):
            hits = wp.zeros((h, w), dtype=int, device="cpu")
            wp.launch(_count_tile_pixels, dim=tile_launch_size(h, w, th, tw), inputs=[w, h, th, tw, hits],
                      device="cpu")
            assert np.all(hits.numpy() == 1)
    scene, cam, r, b, traced = frame
    base = screen_space_reflections(b, cam, None, device="cpu")
    monkeypatch.setattr(ssr, "SSR_TILE_ROWS", tile_rows)
    got = screen_space_reflections(b, cam, None, device="cpu")
    for k in ("reflection", "status", "confidence"):
        np.testing.assert_array_equal(got[k].numpy(), base[k].numpy())


def test_ssr_reuses_its_arrays(frame):
    """``out=`` a previous result: the same arrays come back, refilled with what a fresh call
    gives, and a caller's fallback buffer is read, never written."""
    scene, cam, r, b, traced = frame
    probe = ReflectionProbe.from_environment(scene.environment, resolution=16, levels=1)
    first = screen_space_reflections(b, cam, probe, SSRSettings(), "cpu")
    keep = {k: first[k] for k in ("reflection", "ssr", "status")}
    fresh = {k: first[k].numpy().copy() for k in keep}
    first["reflection"].fill_(wp.vec3(7.0, 7.0, 7.0))
    again = screen_space_reflections(b, cam, probe, SSRSettings(), "cpu", out=first)
    for k, a in keep.items():
        assert again[k] is a
        np.testing.assert_array_equal(a.numpy(), fresh[k])
    planar_like = wp.full((cam.height, cam.width), wp.vec3(0.25, 0.5, 0.75), dtype=wp.vec3, device="cpu")
    mixed = screen_space_reflections(b, cam, planar_like, SSRSettings(), "cpu", out=again)
    screen_space_reflections(b, cam, None, SSRSettings(), "cpu", out=mixed)
    assert np.all(planar_like.numpy() == np.array([0.25, 0.5, 0.75], dtype=np.float32))


def test_ssr_off_screen_uses_fallback_and_reports_it():
    rng = np.random.default_rng(5)
    scene = _scene(rng)
    # a box floating high above the water ahead: above the top edge, its reflection on screen
    roof = box_mesh((rng.uniform(-0.5, 0.5), 5.0, -6.0), (2.0, 1.0, 1.0), Material(diffuse=(0.8, 0.2, 0.2)),
                    device="cpu")
    scene = RenderScene([scene.meshes[0], roof], scene.water, scene.sun, scene.environment)
    cam = make_camera((0.0, 1.2, 4.0), (0.0, -1.5, -2.0), focal_length=24.0, horizontal_aperture=36.0,
                      width=W, height=H)
    r = Renderer(W, H, "cpu", max_bounces=1)
    b = r.render(scene, cam)
    assert not np.any(b["material_id"].numpy() == 1)  # the floating box is not on screen
    traced = traced_reflection(r, scene, cam, b).numpy()
    sky = ReflectionProbe.from_environment(scene.environment, resolution=16, levels=1)
    out = screen_space_reflections(b, cam, sky, device="cpu")
    status = out["status"].numpy()
    mask = b["water_mask"].numpy() == 1
    box_refl = mask & (np.abs(traced - out["fallback"].numpy()).max(axis=2) > 0.02)  # the ray tracer sees the box
    assert box_refl.sum() > 20
    assert np.all(np.isin(status[box_refl], (2, 3)))  # miss / left the screen: reported, not a hit
    np.testing.assert_allclose(out["reflection"].numpy()[box_refl], out["fallback"].numpy()[box_refl], rtol=1e-6)
    frac = fallback_fraction(out["status"], b["water_mask"])
    assert frac == pytest.approx(1.0 - np.mean(status[mask] == STATUS_HIT))
    assert frac > 0.5


def test_edge_fade_lowers_the_seam(frame):
    scene, cam, r, b, traced = frame
    probe = ReflectionProbe.from_environment(scene.environment, resolution=16, levels=1)
    # a box cut by the screen's side edge: crop the camera so the reflection runs off the left edge
    cam2 = make_camera((6.5, 1.2, 4.0), (6.5, 0.3, -6.0), focal_length=24.0, horizontal_aperture=36.0,
                       width=W, height=H)
    b2 = r.render(scene, cam2)
    t2 = traced_reflection(r, scene, cam2, b2).numpy()
    hard = screen_space_reflections(b2, cam2, probe, edge_fade=0.0, stride=1.0, device="cpu")
    soft = screen_space_reflections(b2, cam2, probe, edge_fade=0.25, stride=1.0, device="cpu")
    conf = soft["confidence"].numpy()
    hit = soft["status"].numpy() == STATUS_HIT
    assert hit.sum() > 10 and np.all(conf[hit] <= 1.0) and conf[hit].min() < 0.9
    err_h = np.abs(hard["reflection"].numpy() - t2).max(axis=2)
    err_s = np.abs(soft["reflection"].numpy() - t2).max(axis=2)
    # fading trades the exact hits near the edge for the fallback: more error there ...
    assert err_s[hit].mean() >= err_h[hit].mean()
    # the error grows toward the edge: box reflections by the left edge are missed (fallback)
    m = b2["water_mask"].numpy() == 1
    box = m & (np.abs(t2 - hard["fallback"].numpy()).max(axis=2) > 0.02)
    cols = np.broadcast_to(np.arange(W), (H, W))
    assert err_h[box & (cols < 3)].mean() > 1.5 * err_h[box & (cols >= 3)].mean()
    # ... and the fade lowers the peaks: of the error and of the seam between hits and misses
    # (the largest jump between horizontally adjacent reflective pixels)
    assert err_s[m].max() < err_h[m].max()
    both = m[:, 1:] & m[:, :-1]

    def seam(x):
        return np.abs(np.diff(x, axis=1)).max(axis=2)[both].max()

    assert seam(soft["reflection"].numpy()) < 0.8 * seam(hard["reflection"].numpy())


def test_planar_reflection_of_flat_water_equals_traced_mirror(frame):
    scene, cam, r, b, traced = frame
    mask = b["water_mask"].numpy() == 1
    full = PlanarReflection(0.0, scale=1.0, distortion=0.0)(r, scene, cam, b)
    # scale 1: the texture's texel centres are exactly the mirrored rays (float32 rounding)
    st = full["status"].numpy()
    ok = mask & (st == STATUS_HIT)
    assert ok.sum() > 0.95 * mask.sum()
    rel = np.abs(full["reflection"].numpy() - traced).max(axis=2) / np.abs(traced).max(axis=2).clip(1e-6)
    assert np.quantile(rel[ok], 0.97) < 1e-3  # a few % land within float eps of an edge
    half = PlanarReflection(0.0, scale=0.5, distortion=0.0)(r, scene, cam, b)
    # half resolution: bilinear resampling error, large only at silhouettes; the mean stays small
    e = np.abs(half["reflection"].numpy() - traced)[ok]
    assert e.mean() < 0.1 * np.abs(traced[ok]).mean()


def test_cubemap_matches_environment_function():
    rng = np.random.default_rng(3)
    sun = Sun.from_angles(rng.uniform(20, 60), rng.uniform(0, 360))
    env = EnvironmentMap.daylight(sun, resolution=32, device="cpu")
    probe = ReflectionProbe.from_environment(env, resolution=32, levels=3)
    d = rng.normal(size=(400, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    got = probe.lookup(d).numpy()
    ref = env.lookup(d, sun_disc=False).numpy()
    # a 32^2 cube of a 32^2 cube: bilinear re-sampling of a smooth sky, ~1% of its level
    assert np.abs(got - ref).max() < 0.03 * ref.max()
    # prefiltered levels are normalised: a constant environment stays constant at every roughness
    c = tuple(rng.uniform(0.1, 1.0, 3))
    cp = ReflectionProbe.from_environment(EnvironmentMap.constant(c, device="cpu"), resolution=8, levels=3)
    for rough in (0.0, 0.5, 0.8, 1.0):
        np.testing.assert_allclose(cp.lookup(d[:50], roughness=rough).numpy(), np.tile(c, (50, 1)), rtol=1e-4)
    # roughness blurs: the sun-side sky varies less over directions at roughness 1
    assert np.std(probe.lookup(d, roughness=1.0).numpy()) < np.std(got)


def test_box_projection_and_probe_capture():
    rng = np.random.default_rng(8)
    # sky image with radiance = direction (shifted positive) -> lookups reveal the direction used
    hh, ww = 64, 128
    v = (np.arange(hh) + 0.5) / hh * np.pi
    u = ((np.arange(ww) + 0.5) / ww - 0.5) * 2 * np.pi
    vv, uu = np.meshgrid(v, u, indexing="ij")
    dirs = np.stack([np.sin(vv) * np.sin(uu), np.cos(vv), -np.sin(vv) * np.cos(uu)], axis=2)
    env = EnvironmentMap.from_latlong(1.0 + dirs, device="cpu")
    base = ReflectionProbe.from_environment(env, resolution=32, levels=1)
    box = np.array([[-2.0, -1.0, -3.0], [2.0, 3.0, 1.0]])
    c = np.array([0.3, 0.5, -0.4])
    probe = ReflectionProbe(base.cube, c, box, "cpu")
    p = rng.uniform(box[0] + 0.2, box[1] - 0.2, size=(200, 3))
    r = rng.normal(size=(200, 3))
    r /= np.linalg.norm(r, axis=1, keepdims=True)
    t = np.min(np.where(r > 0, (box[1] - p) / np.where(r > 0, r, 1), (box[0] - p) / np.where(r < 0, r, -1)), axis=1)
    h = p + r * t[:, None] - c
    h /= np.linalg.norm(h, axis=1, keepdims=True)
    got = probe.lookup(r, points=p).numpy() - 1.0
    assert np.abs(got - h).max() < 0.05  # sampling of a linear function on 32^2 faces
    assert np.abs(base.lookup(r, points=p).numpy() - 1.0 - r).max() < 0.05

    # capture: a probe above a floor sees the floor shading below and the sky above
    scene = _scene(rng)
    cap = ReflectionProbe.capture(scene, (0.0, 1.0, 0.0), resolution=8, levels=2, max_bounces=1)
    up = cap.lookup(np.array([[0.0, 1.0, 0.0]])).numpy()[0]
    sky_up = scene.environment.lookup(np.array([[0.0, 1.0, 0.0]]), sun_disc=False).numpy()[0]
    np.testing.assert_allclose(up, sky_up, rtol=0.05)
    with pytest.raises(WarpwaterError, match="outside the scene bounds"):
        ReflectionProbe.capture(scene, (0.0, 500.0, 0.0), resolution=4, levels=1)


def test_hybrid_blends_by_confidence(frame):
    scene, cam, r, b, traced = frame
    planar = PlanarReflection(0.0, scale=0.5, distortion=0.0)
    fb = planar(r, scene, cam, b)["reflection"]
    out = screen_space_reflections(b, cam, fb, SSRSettings(edge_fade=0.1), "cpu")
    c = out["confidence"].numpy()[..., None]
    np.testing.assert_allclose(out["reflection"].numpy(), c * out["ssr"].numpy() + (1 - c) * fb.numpy(), atol=1e-6)
    # a short SSR reach (8 steps) misses most of the box's reflection: there the planar fallback
    # (hybrid) shows the box, the sky cubemap (SSR alone) does not. (With the default reach the
    # Hi-Z march finds nearly all of it, and what is left is sky, which the full-resolution
    # cubemap shows better than the half-resolution planar texture.)
    short = SSRSettings(max_steps=8)
    res = ReflectionPass("hybrid", ssr=short)(r, scene, cam, b)
    mask = b["water_mask"].numpy() == 1
    e_h = np.abs(res["reflection"].numpy() - traced)[mask].mean()
    e_s = np.abs(ReflectionPass("ssr", ssr=short)(r, scene, cam, b)["reflection"].numpy() - traced)[mask].mean()
    assert e_h < e_s  # planar covers the SSR misses better than the sky


def test_bad_input(frame):
    scene, cam, r, b, traced = frame
    bad = dict(b)
    bad["depth"] = np.zeros((H, W + 1), np.float32)
    with pytest.raises(WarpwaterError, match="depth.*shape"):
        screen_space_reflections(bad, cam)
    bad = dict(b)
    bad["water_mask"] = np.zeros((H, W), np.float32)
    with pytest.raises(WarpwaterError, match="mask.*integer"):
        screen_space_reflections(bad, cam)
    bad = dict(b)
    bad["scene_color"] = wp.zeros((H, W), dtype=float, device="cpu")
    with pytest.raises(WarpwaterError, match="color.*vec3"):
        screen_space_reflections(bad, cam)
    with pytest.raises(WarpwaterError, match="max_steps"):
        screen_space_reflections(b, cam, max_steps=0)
    with pytest.raises(WarpwaterError, match="stride"):
        screen_space_reflections(b, cam, stride=0.0)
    with pytest.raises(WarpwaterError, match="max_iterations"):
        screen_space_reflections(b, cam, max_iterations=0)
    with pytest.raises(WarpwaterError, match="method.*hiz"):
        screen_space_reflections(b, cam, method="cone")
    with pytest.raises(WarpwaterError, match="reflections"):
        ReflectionPass("mirror")
    with pytest.raises(WarpwaterError, match="resolution scale"):
        PlanarReflection(scale=0.0)
    with pytest.raises(WarpwaterError, match="inside its box"):
        ReflectionProbe(ReflectionProbe.from_environment(scene.environment, resolution=4, levels=1).cube,
                        (5.0, 0.0, 0.0), ((-1, -1, -1), (1, 1, 1)), "cpu")
    # numpy buffers (external renderer) give the same result as the Warp arrays
    ext = {"color": b["scene_color"].numpy(), "depth": b["depth"].numpy(), "position": b["water_position"].numpy(),
           "normal": b["water_normal"].numpy(), "mask": b["water_mask"].numpy()}
    a = screen_space_reflections(ext, cam)["reflection"].numpy()
    w_ = screen_space_reflections(b, cam)["reflection"].numpy()
    np.testing.assert_array_equal(a, w_)


def test_bench_rows_per_technique():
    from warpwater.bench.render_bench import reflection_rows

    rows = reflection_rows("cpu", 32, 18, 1)
    by = {r["case"]: r for r in rows}
    assert {"refl_ssr", "refl_planar", "refl_cubemap", "refl_hybrid", "refr_screen", "caustics_raytrace"} <= set(by)
    for r in rows:
        assert np.isfinite(r["ms"]) and r["ms"] > 0 and np.isfinite(r["error"]) and r["baseline_ms"] > 0
    for k in ("refl_ssr", "refl_planar", "refl_cubemap", "refl_hybrid", "refr_screen"):
        assert 0.0 <= by[k]["fallback_fraction"] <= 1.0 and by[k]["psnr"] > 10.0
    assert by["caustics_raytrace"]["error"] < 1e-2  # flux conservation on flat water (float32 sums)


def test_cli_passes(tmp_path):
    import argparse

    from warpwater.render.cli import add_render_parser, cmd_render, frame_passes

    p = argparse.ArgumentParser()
    add_render_parser(p.add_subparsers())
    out = tmp_path / "o.npy"
    from pathlib import Path

    stage = str(Path(__file__).resolve().parents[2] / "usd_assets" / "pond_sines.usda")
    args = p.parse_args(["render", stage, "--out", str(out), "--width", "24", "--height", "16",
                         "--quiet", "--reflections", "hybrid", "--refraction", "screen", "--caustics", "raytrace"])
    assert cmd_render(args) == 0
    img = np.load(out)
    assert img.shape == (16, 24, 3) and np.all(np.isfinite(img))
    with pytest.raises(WarpwaterError, match="--reflections"):
        frame_passes(None, reflections="mirror")


def test_hiz_water_clearance_on_ripples():
    """On rippled water seen at a grazing angle (mirror rays dip under the crests), the Hi-Z march
    drops the water test only above the highest visible water point: it finds what the per-pixel
    linear march finds (>= 99 % of the reflective pixels), where the water test does change the
    outcome; the recorded water top is the float64 maximum of the visible water heights."""
    from warpwater.render.demo import RippleWater
    from warpwater.render.ssr import build_hiz

    water = RippleWater((30.0, 30.0), (120, 120), ripples=((0.12, 1.7, 0.4, 0.0), (0.07, 0.9, 2.1, 1.0)),
                        device="cpu")
    rng = np.random.default_rng(23)
    base = _scene(rng)
    scene = RenderScene(list(base.meshes), water.body, base.sun, base.environment)
    cam = _camera(target_y=0.2, y=0.45)
    r = Renderer(W, H, "cpu", max_bounces=1)
    b = {k: wp.clone(v) for k, v in r.render(scene, cam).items()}
    wd = b["water_depth"].numpy()
    top = build_hiz(b["depth"], b["water_depth"], "cpu", camera=cam).water_top()
    heights = b["water_position"].numpy()[..., 1].astype(np.float64)
    assert np.isfinite(wd).any()
    np.testing.assert_allclose(top, heights[np.isfinite(wd)].max(), atol=1e-5)
    probe = ReflectionProbe.from_environment(scene.environment, resolution=16, levels=1)
    mask = b["water_mask"].numpy() == 1
    settings = dict(max_steps=256, stride=1.0, edge_fade=0.0)
    st = {m: screen_space_reflections(b, cam, probe, SSRSettings(method=m, **settings), "cpu")["status"].numpy()[mask]
          for m in ("linear", "hiz")}
    dry = {k: v for k, v in b.items() if k != "water_depth"}  # no water test at all
    st_dry = screen_space_reflections(dry, cam, probe, SSRSettings(method="linear", **settings), "cpu")["status"]
    assert np.count_nonzero(st_dry.numpy()[mask] != st["linear"]) >= 20  # the water test matters here
    assert np.mean(st["linear"] == st["hiz"]) >= 0.99

"""Per-pixel water normals come from the wave model's own @wp.func at the hit's rest point."""

import numpy as np
import pytest

from warpwater.io import CameraSpec, SunSpec
from warpwater.render.scene_adapter import SceneRenderer
from warpwater.scene import Scene, WaterBody
from warpwater.waves import SineWaves, WaveSet


def _sine_scene(rng, resolution, camera=None, wavelength=(6.0, 12.0), amplitude=(0.08, 0.2)):
    wavelength = float(rng.uniform(*wavelength))
    amplitude = float(rng.uniform(*amplitude))
    direction = float(rng.uniform(0.0, 360.0))
    phase = float(rng.uniform(0.0, 2.0 * np.pi))
    model = SineWaves(WaveSet(wavelength=[wavelength], amplitude=[amplitude], direction=[direction], phase=[phase]))
    body = WaterBody(model, size=(24.0, 24.0), resolution=(resolution, resolution))
    camera = camera or CameraSpec(position=(0.3, 6.0, -0.4), target=(0.0, 0.0, 0.5), focal_length=20.0)
    scene = Scene(water=[body], camera=camera, sun=SunSpec(direction=(0.2, -0.8, 0.4)))
    return scene, model.waves


def _analytic_normals(ws, xz, t):
    """float64 N = normalize(-dH/dx, 1, -dH/dz) of H = A sin(k D . x - omega t + phi)."""
    k, om, a, ph = ws.wavenumber[0], ws.angular_frequency[0], ws.amplitude[0], ws.phase[0]
    d = ws.direction[0]
    theta = k * (xz @ d) - om * t + ph
    g = (a * k * np.cos(theta))[:, None] * d[None, :]
    n = np.column_stack([-g[:, 0], np.ones(len(xz)), -g[:, 1]])
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def test_per_pixel_normal_is_the_wave_models_normal(device, rng):
    """On a coarse mesh (about 3-6 vertices per wavelength) the shading normal at each water hit
    equals the analytic normal at the hit's (x, z) (= its rest point: sines displace vertically),
    while the interpolated vertex normals differ from it."""
    scene, ws = _sine_scene(rng, 9)
    t = float(rng.uniform(0.0, 5.0))
    w, h = 24, 16
    per_pixel = SceneRenderer(scene, w, h, device, wave_refine=0, extend_to_horizon=False)
    _, buf = per_pixel.render(t)
    mask = buf["water_mask"].numpy().astype(bool)
    assert mask.all()  # the camera looks straight down onto the water
    pos = buf["water_position"].numpy()[mask].astype(np.float64)
    nrm = buf["water_normal"].numpy()[mask].astype(np.float64)
    ref = _analytic_normals(ws, pos[:, [0, 2]], t)
    # float32: phase k x ~ 10 rad carries ~1e-6 rad error; slope a k <= 0.2 -> normal error ~1e-6
    np.testing.assert_allclose(nrm, ref, atol=1e-4)
    # the same frame shaded with interpolated vertex normals is visibly different on this mesh
    vertex = SceneRenderer(scene, w, h, device, wave_normals=False, extend_to_horizon=False)
    _, vbuf = vertex.render(t)
    vn = vbuf["water_normal"].numpy()[mask].astype(np.float64)
    angle = np.degrees(np.arccos(np.clip(np.sum(vn * ref, axis=1), -1.0, 1.0)))
    assert angle.max() > 0.5  # interpolating across 2-4 m triangles misses the curvature
    assert np.abs(vbuf["water_position"].numpy()[mask] - pos).max() < 1e-5  # same geometry, same hits


def test_per_pixel_normals_follow_time(device, rng):
    """Moving the frame updates the mesh and the normals' time together: per-pixel normals at a
    later t again match the analytic normal at that t (not at the first frame's)."""
    scene, ws = _sine_scene(rng, 13)
    r = SceneRenderer(scene, 16, 12, device, wave_refine=0, extend_to_horizon=False)
    period = 2.0 * np.pi / ws.angular_frequency[0]
    t0 = 0.25
    t1 = t0 + float(rng.uniform(0.3, 0.7)) * period  # phase moved by 0.6 pi .. 1.4 pi
    r.render(t0)
    _, buf = r.render(t1)
    mask = buf["water_mask"].numpy().astype(bool)
    pos = buf["water_position"].numpy()[mask].astype(np.float64)
    nrm = buf["water_normal"].numpy()[mask].astype(np.float64)
    np.testing.assert_allclose(nrm, _analytic_normals(ws, pos[:, [0, 2]], t1), atol=1e-4)
    stale = _analytic_normals(ws, pos[:, [0, 2]], t0)
    assert np.abs(nrm - stale).max() > 1e-2
    # the surface height at the hits is the model's height at t1
    k, om, a, ph = ws.wavenumber[0], ws.angular_frequency[0], ws.amplitude[0], ws.phase[0]
    height = a * np.sin(k * (pos[:, [0, 2]] @ ws.direction[0]) - om * t1 + ph)
    # linear interpolation on a triangle: |error| <= M h^2 / 2 with M = a k^2 (max |H''|) and
    # h = sqrt(2) dx the longest edge
    dx = 24.0 / 12
    assert np.abs(pos[:, 1] - height).max() <= a * k**2 * dx**2 + 1e-5


def test_refined_normal_is_at_the_true_ray_surface_intersection(device, rng):
    """With Newton refinement the shading normal is the model's normal where the ray meets the
    model surface itself (not its mesh chord): compared with a float64 root of
    o_y + s d_y = H(o_xz + s d_xz) near the mesh hit."""
    oblique = CameraSpec(position=(0.0, 2.5, -6.0), target=(0.0, 0.0, 3.0), focal_length=20.0)
    scene, ws = _sine_scene(rng, 17, oblique, wavelength=(4.0, 6.0), amplitude=(0.12, 0.2))
    t = float(rng.uniform(0.0, 5.0))
    w, h = 20, 14
    r = SceneRenderer(scene, w, h, device, wave_refine=4, extend_to_horizon=False)
    _, buf = r.render(t)
    mask = buf["water_mask"].numpy().astype(bool)
    pos = buf["water_position"].numpy()[mask].astype(np.float64)
    nrm = buf["water_normal"].numpy()[mask].astype(np.float64)
    o = np.array(r.camera.position, np.float64)
    d = pos - o
    s = np.linalg.norm(d, axis=1)
    d /= s[:, None]
    k, om, a, ph = ws.wavenumber[0], ws.angular_frequency[0], ws.amplitude[0], ws.phase[0]
    dirn = ws.direction[0]

    def f(s):  # ray height minus surface height
        x = o[None, :] + d * s[:, None]
        return x[:, 1] - a * np.sin(k * (x[:, [0, 2]] @ dirn) - om * t + ph)

    # the chord (1.5 m cells) is within a k^2 h^2 / 8 < 7 cm of the surface, < 0.3 m along these
    # rays: bracket the root by +-0.6 m (rays that graze a crest may have none there: skipped)
    lo, hi = s - 0.6, s + 0.6
    ok = np.sign(f(lo)) != np.sign(f(hi))
    assert ok.mean() > 0.8
    d, s, lo, hi, pos, nrm = d[ok], s[ok], lo[ok], hi[ok], pos[ok], nrm[ok]
    for _ in range(60):  # bisection in float64
        mid = 0.5 * (lo + hi)
        left = np.sign(f(lo)) == np.sign(f(mid))
        lo, hi = np.where(left, mid, lo), np.where(left, hi, mid)
    x = o[None, :] + d * (0.5 * (lo + hi))[:, None]
    exact = _analytic_normals(ws, x[:, [0, 2]], t)
    chord = _analytic_normals(ws, pos[:, [0, 2]], t)
    assert np.abs(chord - exact).max() > 1e-3  # the refinement has something to correct
    # float32 Newton on a converged root. A ray that grazes a crest can cross the surface three
    # times inside the bracket, and bisection may then pick another root than the renderer's
    # (seen on < 1 % of pixels over random seeds): require 98 % of pixels at 2e-4.
    err = np.abs(nrm - exact).max(axis=1)
    assert np.mean(err < 2e-4) > 0.98, np.sort(err)[-10:]


@pytest.mark.parametrize("bad", ["rest", "model"])
def test_render_water_rejects_incomplete_wave_inputs(device, bad):
    import warp as wp

    from warpwater.core import WarpwaterError
    from warpwater.render import RenderWater
    from render_helpers import flat_water

    mesh, normals = flat_water(0.0, device)
    model = SineWaves(WaveSet(wavelength=[5.0], amplitude=[0.1], direction=[0.0]))
    with pytest.raises(WarpwaterError, match="water (rest|model)"):
        if bad == "rest":
            RenderWater(mesh, normals, model=model, rest=None)
        else:
            RenderWater(mesh, normals, model="sines", rest=wp.clone(mesh.points))

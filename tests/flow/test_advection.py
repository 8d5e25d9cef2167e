"""Flow maps and two-phase advection vs float64 numpy references (warpwater/flow/reference.py).

Tolerances: Warp evaluates in float32; heights are ~A and phases |theta| < k * 20 m, so the
height error is ~A |theta| 6e-8 < 1e-5 A. Central differences with eps = 1e-3 m (float32 model)
carry ~1e-4 of round-off, so gradients are compared at a few 1e-3 of the slope scale A k.
"""

import numpy as np
import warp as wp

from warpwater.flow import FlowMap, FlowWater
from warpwater.flow import reference as ref
from warpwater.flow.advection import weights_grid_kernel


def random_map(rng, nx=None, nz=None):
    nx = nx or int(rng.integers(4, 16))
    nz = nz or int(rng.integers(4, 16))
    vals = rng.normal(0.0, 0.7, (nz, nx, 2))
    return FlowMap(vals, center=tuple(rng.uniform(-5, 5, 2)), size=tuple(rng.uniform(5, 20, 2)))


def test_bilinear_sample_matches_reference(rng, device):
    fm = random_map(rng)
    lo = np.array(fm.origin) - 2.0
    xz = rng.uniform(lo, lo + np.array(fm.size) + 4.0, (500, 2))  # includes clamped outside points
    got = fm.sample(xz, device=device)
    want = ref.bilinear(fm.values, fm.origin, fm.spacing, xz)
    np.testing.assert_allclose(got, want, atol=1e-5 * np.abs(fm.values).max() + 1e-6)


def test_blend_weights_sum_to_one_everywhere(rng, device):
    cycle = rng.uniform(0.3, 5.0)
    noise = rng.uniform(0.0, 1.0)
    m = FlowWater(FlowMap.uniform((0.5, 0.0)), cycle=cycle, phase_noise=noise, noise_scale=rng.uniform(0.5, 4))
    nx = nz = 64
    out = wp.empty(nx * nz, dtype=wp.vec4, device=device)
    for t in rng.uniform(-20.0, 50.0, 6):
        wp.launch(weights_grid_kernel, dim=nx * nz, device=device,
                  inputs=[m.advection_params(), wp.vec2(-7.0, 3.0), wp.vec2(0.31, 0.17), nx, float(t)], outputs=[out])
        w = out.numpy()
        np.testing.assert_allclose(w[:, 2] + w[:, 3], 1.0, atol=1e-6)
        assert w[:, 2:].min() >= 0.0 and w[:, 2:].max() <= 1.0
        assert w[:, :2].min() >= 0.0 and w[:, :2].max() < 1.0
        np.testing.assert_allclose(np.mod(w[:, 1] - w[:, 0], 1.0), 0.5, atol=1e-5)  # half a cycle apart
    m0 = FlowWater(FlowMap.uniform((0.5, 0.0)), cycle=cycle)
    t = float(rng.uniform(0, 10))
    wp.launch(weights_grid_kernel, dim=nx * nz, device=device,
              inputs=[m0.advection_params(), wp.vec2(0.0), wp.vec2(1.0), nx, t], outputs=[out])
    np.testing.assert_allclose(out.numpy()[0], ref.two_phase(t, cycle), atol=2e-6 * (1 + t / cycle))


def test_advected_height_and_derivatives(rng, device):
    fm = random_map(rng)
    cycle, strength = rng.uniform(0.5, 3.0), rng.uniform(0.2, 1.5)
    amp, wl = rng.uniform(0.01, 0.1), rng.uniform(0.5, 3.0)
    xz = np.array(fm.center) + rng.uniform(-0.5, 0.5, (400, 2)) * np.array(fm.size)
    t = float(rng.uniform(0, 10))
    m = FlowWater(fm, cycle=cycle, strength=strength, detail_amplitude=amp, detail_wavelength=wl)
    h = m.evaluate(xz, t, device=device).displacement.numpy()[:, 1]
    want = ref.advected_height(fm.values, fm.origin, fm.spacing, xz, t, cycle, strength, amp, 2 * np.pi / wl)
    np.testing.assert_allclose(h, want, atol=2e-5 * amp)
    # exact gradient and dh/dt (with phase noise) vs central differences of the model itself
    m = FlowWater(fm, cycle=cycle, strength=strength, detail_amplitude=amp, detail_wavelength=wl,
                  phase_noise=rng.uniform(0.1, 0.6), noise_scale=rng.uniform(1.0, 4.0))
    e = m.evaluate(xz, t, device=device).numpy()
    eps = 1e-3

    def height(p, tt):
        return m.evaluate(p, tt, device=device).displacement.numpy()[:, 1].astype(np.float64)

    fd = np.stack([(height(xz + [eps, 0], t) - height(xz - [eps, 0], t)) / (2 * eps),
                   (height(xz + [0, eps], t) - height(xz - [0, eps], t)) / (2 * eps),
                   (height(xz, t + eps) - height(xz, t - eps)) / (2 * eps)], axis=1)
    n = e["normal"]
    got = np.stack([-n[:, 0] / n[:, 1], -n[:, 2] / n[:, 1], e["velocity"][:, 1]], axis=1)
    scale = amp * 2 * np.pi / wl * (1 + np.abs(fm.values).max() * strength * cycle)
    err = np.abs(got - fd)
    # kinks: bilinear cell edges and the weight peaks; the median is the smooth-part accuracy
    assert np.median(err) < 2e-3 * scale, (np.median(err), scale)
    assert np.quantile(err, 0.9) < 2e-2 * scale
    np.testing.assert_allclose(e["velocity"][:, [0, 2]], ref.bilinear(fm.values, fm.origin, fm.spacing, xz),
                               atol=1e-5)


def _shift_by_xcorr(a, b, h, r=8):
    """Displacement [m] of field b relative to a: normalized cross-correlation of b's centre patch
    against a over integer shifts |d| <= r px, then a parabolic sub-pixel fit of the peak."""
    n = a.shape[0]
    patch = b[r:n - r, r:n - r]
    patch = (patch - patch.mean()) / patch.std()
    c = np.zeros((2 * r + 1, 2 * r + 1))
    for dj in range(-r, r + 1):
        for di in range(-r, r + 1):
            w = a[r - dj:n - r - dj, r - di:n - r - di]
            c[dj + r, di + r] = np.mean(patch * (w - w.mean()) / w.std())
    j, i = np.unravel_index(np.argmax(c), c.shape)
    assert 0 < i < 2 * r and 0 < j < 2 * r, "correlation peak on the search border"
    # refine: least squares of b's patch against a shifted by a cubic spline (smooth fields, >= 16 px
    # per wavelength, so the spline error is far below 0.01 px)
    from scipy.ndimage import map_coordinates
    from scipy.optimize import minimize

    jj, ii = np.mgrid[r:n - r, r:n - r].astype(np.float64)

    def ssd(d):
        return np.mean((map_coordinates(a, [jj - d[1], ii - d[0]], order=3) - b[r:n - r, r:n - r]) ** 2)

    d = minimize(ssd, [i - r, j - r], method="Nelder-Mead", options={"xatol": 1e-4, "fatol": 1e-14}).x
    return d * h


def test_pattern_moves_at_the_flow_velocity(rng, device):
    speed, ang = rng.uniform(0.3, 1.0), rng.uniform(0, 2 * np.pi)
    v = speed * np.array([np.cos(ang), np.sin(ang)])
    # Frame pairs centred on a layer's weight peak, so both frames carry the same weights, and a long
    # cycle, so the other layer (resetting there) weighs only dt / T. Elsewhere the changing crossfade
    # drifts each sine component's phase, biasing the apparent motion (measured in docs/flow.md).
    cycle = rng.uniform(40.0, 80.0)
    m = FlowWater(FlowMap.uniform(v, size=(50.0, 50.0)), cycle=cycle, detail_amplitude=0.02,
                  detail_wavelength=0.8)
    n, h, dt = 128, 0.02, 0.1
    origin = (-1.28, -1.28)
    for t0 in 0.5 * cycle * rng.integers(1, 8, 3) - 0.5 * dt:
        a = m.advect_grid(origin, (h, h), (n, n), t0, device=device).numpy()[:, 0].reshape(n, n)
        b = m.advect_grid(origin, (h, h), (n, n), t0 + dt, device=device).numpy()[:, 0].reshape(n, n)
        shift = _shift_by_xcorr(a, b, h)
        # cross-correlation peak with sub-pixel fit: the estimator itself is biased by up to ~0.4 px
        # for some shift fractions, so it is held to 0.5 px ...
        np.testing.assert_allclose(shift, v * dt, atol=0.5 * h)
        # ... and the exact statement: frame b is frame a moved by v dt (a sampled at x - v dt),
        # to within the other layer's dt / T weight change, far below the frame-to-frame change
        a_moved = m.advect_grid(tuple(np.asarray(origin) - v * dt), (h, h), (n, n), t0,
                                device=device).numpy()[:, 0].reshape(n, n)
        assert np.abs(b - a_moved).max() < 0.05 * np.abs(b - a).max()


def test_frame_change_bounded_across_cycle_resets(rng, device):
    """|h(t + dt) - h(t)| <= dt (A_k |v| + 4 A / T) (the bound on |dh/dt| of the blend) for every frame
    pair, including those straddling a layer reset; a single scrolled layer that resets jumps far past it."""
    speed = rng.uniform(0.3, 1.5)
    cycle = rng.uniform(0.8, 3.0)
    amp, wl = 0.03, rng.uniform(0.5, 2.0)
    k = 2 * np.pi / wl
    v = speed * np.array([np.cos(1.0), np.sin(1.0)])
    m = FlowWater(FlowMap.uniform(v, size=(40.0, 40.0)), cycle=cycle, detail_amplitude=amp, detail_wavelength=wl)
    n, h = 48, 0.05
    dt = 1.0 / 120.0
    times = np.arange(0.0, 1.2 * cycle, dt) + rng.uniform(0, cycle)
    frames = [m.advect_grid((-1.2, -1.2), (h, h), (n, n), t, device=device).numpy()[:, 0] for t in times]
    change = np.abs(np.diff(np.array(frames), axis=0)).max(axis=1)
    ak = amp * (np.array([1.0, 0.6, 0.4, 0.25]) * np.array([1.0, 1.37, 1.83, 2.41])).sum() / 2.25 * k
    bound = dt * (ak * speed + 4 * amp / cycle)
    assert change.max() <= 1.02 * bound, (change.max(), bound)
    # the naive scroll (one layer, reset every cycle) jumps at the reset
    xs = np.arange(n) * h - 1.2
    xz = np.stack(np.meshgrid(xs, xs), axis=-1).reshape(-1, 2)
    naive = [ref.detail_height(xz - v * (np.mod(t / cycle, 1.0) * cycle), amp, k) for t in times]
    assert np.abs(np.diff(np.array(naive), axis=0)).max() > 3 * bound


def test_stretch_scales_with_cycle_length(rng, device):
    fm = random_map(rng)
    strength = rng.uniform(0.5, 1.5)
    m = FlowWater(fm, strength=strength)
    # float64: the bilinear Jacobian at cell centres, largest singular value
    v = fm.values.astype(np.float64)
    hx, hz = fm.spacing
    dvx = 0.5 * ((v[:-1, 1:] - v[:-1, :-1]) + (v[1:, 1:] - v[1:, :-1])) / hx
    dvz = 0.5 * ((v[1:, :-1] - v[:-1, :-1]) + (v[1:, 1:] - v[:-1, 1:])) / hz
    jac = np.stack([dvx, dvz], axis=-1)  # [..., component, derivative]
    smax = np.linalg.svd(jac, compute_uv=False)[..., 0].max()
    for cycle in rng.uniform(0.2, 6.0, 3):
        np.testing.assert_allclose(m.stretch(cycle, device=device), 0.5 * strength * cycle * smax, rtol=1e-4)

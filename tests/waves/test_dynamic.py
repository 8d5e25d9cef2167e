"""Dynamic wave layer (warpwater/waves/dynamic) vs float64 numpy and the dispersion relation.

Tolerances: the state is float32; one step is an absorb multiply, a forward and an inverse float32
FFT (relative L2 round-off ~1.5e-7 each, tests/waves/test_fft.py) and a 2 x 2 map per mode with
float32 coefficients, so a step agrees with float64 to a few 1e-7 of the field's maximum (2e-6
asserted; an indexing, sign or coefficient error is O(1)). Speeds are measured from the fields,
not from the solver's coefficients, and held to the issue's 2 %.
"""

import math

import numpy as np
import pytest
import warp as wp

from warpwater import WarpwaterError
from warpwater.waves import LayeredWaves, SineWaves
from warpwater.waves.dynamic import DynamicWaves
from warpwater.waves.fft import FFT2D

G = 9.81
EPS32 = float(np.finfo(np.float32).eps)


# --------------------------------------------------------------------------------------------
# float64 reference of the same solver


def kgrid(n, size):
    k1 = 2.0 * np.pi * np.fft.fftfreq(n, 1.0 / n) / size
    kx, kz = np.meshgrid(k1, k1, indexing="ij")
    return kx, kz, np.hypot(kx, kz)


def k_tanh(k, depth):
    return k if depth is None else k * np.tanh(k * depth)


def omega_cg(k, depth, g=G):
    """w = sqrt(g k tanh(k d)) and the group speed dw/dk = (w / 2k)(1 + 2kd / sinh 2kd)."""
    w = np.sqrt(g * k_tanh(k, depth))
    shallow = 1.0 if depth is None else 1.0 + 2.0 * k * depth / np.sinh(2.0 * k * depth)
    return w, 0.5 * w / k * shallow


def border_keep(m):
    """exp(-sigma_i dt) per axis sample: sigma = sigma_max ((band - e) / band)^2, e = samples to the edge."""
    n, band = m.resolution, m.border * m.resolution
    e = np.minimum(np.arange(n), n - 1 - np.arange(n)).astype(np.float64)
    s = np.where(e < band, ((band - e) / max(band, 1e-300)) ** 2, 0.0) * m.absorption
    return s, np.exp(-s * m.dt)


def propagate(hh, pp, k, depth, tau, gamma=0.0, nu=0.0, g=G):
    """Exact linear propagator over tau (phi's k = 0 mode held at 0)."""
    kk = k_tanh(k, depth)
    w = np.sqrt(g * kk)
    c, s = np.cos(w * tau), np.sin(w * tau)
    safe = np.where(w > 0, w, 1.0)
    a = np.where(w > 0, kk / safe * s, 0.0)
    b = np.where(w > 0, -g / safe * s, 0.0)
    d = np.exp(-(gamma + 2.0 * nu * k**2) * tau)
    h2, p2 = (hh * c + pp * a) * d, (pp * c + hh * b) * d
    p2[0, 0] = 0.0
    return h2, p2


def reference_step(m, h, phi):
    _, keep = border_keep(m)
    f = keep[:, None] * keep[None, :]
    _, _, k = kgrid(m.resolution, m.size)
    hh, pp = propagate(np.fft.fft2(h * f), np.fft.fft2(phi * f), k, m.depth, m.dt, m.damping, m.viscosity)
    return np.fft.ifft2(hh).real, np.fft.ifft2(pp).real


def reference_maps(m, h, phi, tau):
    """(h, dh/dx, dh/dz, dh/dt) at t_n + tau from the state (h, phi) at t_n."""
    n = m.resolution
    kx, kz, k = kgrid(n, m.size)
    hh, pp = propagate(np.fft.fft2(h), np.fft.fft2(phi), k, m.depth, tau, m.damping, m.viscosity)
    ht = pp * k_tanh(k, m.depth) - (m.damping + 2.0 * m.viscosity * k**2) * hh
    nyq = -n // 2 * 2.0 * np.pi / m.size
    gx, gz = np.where(kx == nyq, 0.0, kx), np.where(kz == nyq, 0.0, kz)
    sigma, _ = border_keep(m)
    height = np.fft.ifft2(hh).real
    out = [height, np.fft.ifft2(1j * gx * hh).real, np.fft.ifft2(1j * gz * hh).real,
           np.fft.ifft2(ht).real - (sigma[:, None] + sigma[None, :]) * height]
    return np.stack(out, axis=-1)


def bilinear(m, maps, xz):
    """float64 bilinear lookup of the (N, N, 4) maps at world points xz (zero outside, wrap inside)."""
    n = m.resolution
    u = (xz[:, 0] - m.origin[0]) / m.cell
    v = (xz[:, 1] - m.origin[1]) / m.cell
    inside = (u >= 0) & (u < n) & (v >= 0) & (v < n)
    i0 = np.clip(np.floor(u), 0, n - 1).astype(int)
    j0 = np.clip(np.floor(v), 0, n - 1).astype(int)
    wu, wv = (u - np.floor(u))[:, None], (v - np.floor(v))[:, None]
    i1, j1 = (i0 + 1) % n, (j0 + 1) % n
    a = maps[i0, j0] * (1 - wu) + maps[i1, j0] * wu
    b = maps[i0, j1] * (1 - wu) + maps[i1, j1] * wu
    return np.where(inside[:, None], a * (1 - wv) + b * wv, 0.0)


def random_state(rng, n):
    """float32-representable smooth random fields (h [m], phi [m^2/s])."""
    kx, kz, k = kgrid(n, 1.0)
    shape = np.exp(-(k / (0.25 * n * 2 * np.pi)) ** 2)
    fields = [np.fft.ifft2(np.fft.fft2(rng.standard_normal((n, n))) * shape).real for _ in range(2)]
    return [(f / np.abs(f).max() * s).astype(np.float32).astype(np.float64) for f, s in zip(fields, (0.1, 0.3))]


# --------------------------------------------------------------------------------------------
# conventions and one step


def test_fft_conventions_match_numpy(rng):
    """FFT2D's forward is numpy's fft2 (exp(-i k x), unnormalised), its inverse numpy's ifft2: the
    packing H = (C(k) + conj C(-k)) / 2 relies on both."""
    x = (rng.standard_normal((64, 64)) + 1j * rng.standard_normal((64, 64))).astype(np.complex64)
    src = wp.array(np.stack([x.real, x.imag], -1), dtype=wp.vec2, device="cpu")
    plan = FFT2D(64, device="cpu")
    fwd = plan.forward(src).numpy()
    ref = np.fft.fft2(x.astype(np.complex128))
    assert np.abs(fwd[..., 0] + 1j * fwd[..., 1] - ref).max() < 1e-5 * np.abs(ref).max()
    inv = plan.inverse(src).numpy()
    ref = np.fft.ifft2(x.astype(np.complex128))
    assert np.abs(inv[..., 0] + 1j * inv[..., 1] - ref).max() < 1e-5 * np.abs(ref).max()


@pytest.mark.parametrize("depth", [None, 2.5])
def test_one_step_matches_float64(device, rng, depth):
    n, size = 64, 40.0
    m = DynamicWaves(size=size, resolution=n, depth=depth, dt=rng.uniform(0.02, 0.2), damping=0.3, viscosity=2e-3,
                     border=0.15, device=device)
    h, phi = random_state(rng, n)
    m.set_state(h, phi)
    m.step()
    got_h, got_phi = m.state_numpy()
    ref_h, ref_phi = reference_step(m, h, phi)
    err = max(np.abs(got_h - ref_h).max() / np.abs(ref_h).max(), np.abs(got_phi - ref_phi).max() / np.abs(ref_phi).max())
    print(f"one step vs float64: max error {err:.2e} of the field's maximum")
    assert err < 2e-6


def test_maps_at_any_t_match_float64(device, rng):
    """update(t) samples the state at t_n propagated exactly over tau = t - t_n; the maps are h, its
    spectral slopes and dh/dt (including the band's -sigma h)."""
    n = 64
    m = DynamicWaves(size=50.0, resolution=n, depth=4.0, dt=0.1, damping=0.2, viscosity=1e-3, start_time=0.0,
                     device=device)
    h, phi = random_state(rng, n)
    m.set_state(h, phi)
    t = 0.3 + rng.uniform(0.0, 0.1)
    m.update(t)
    assert m.steps == 3  # 0.3 / 0.1 = 2.9999999999999996 still counts as step 3
    sh, sphi = m.state_numpy()
    ref = reference_maps(m, sh, sphi, t - m.state_time)
    got = m.maps_numpy()
    for c, name in enumerate(("h", "dh/dx", "dh/dz", "dh/dt")):
        err = np.abs(got[..., c] - ref[..., c]).max() / np.abs(ref[..., c]).max()
        assert err < 2e-6, (name, err)


# --------------------------------------------------------------------------------------------
# dispersion: a ring from a point impulse


def ring_run(depth, n=128, size=128.0, dt=0.1, duration=46.0, every=2):
    m = DynamicWaves(size=size, resolution=n, border=0.0, dt=dt, depth=depth, device="cpu")
    m.add_impulse(0.0, 0.0, radius=1.5 * m.cell, strength=0.05)
    hs, ps, ts = [], [], []
    for _ in range(int(round(duration / dt)) // every + 1):
        h, p = m.state_numpy()
        hs.append(h)
        ps.append(p)
        ts.append(m.steps * dt)
        m.step(every)
    return m, np.fft.fft2(np.array(hs)), np.fft.fft2(np.array(ps)), np.array(ts)


@pytest.mark.parametrize("depth", [None, 1.0])
def test_ring_phase_and_group_speed(depth):
    """Phase speed: each Fourier mode of the ring's height oscillates as cos(w t); w is measured from
    its zero crossings (linear interpolation between samples 0.2 s apart), c = w / k.
    Group speed: the ring band-passed around k0 (Gaussian window, sigma_k = 0.1 k0, divided by the
    impulse's spectrum so the band is not tilted) carries its energy g h^2 + phi K phi outward; the
    energy-weighted mean radius grows at the band's mean group speed, within ~0.5 % of cg(k0) (the
    window's residual k-weighting). Measured while the ring is 20-48 m out (periodic side 128 m)."""
    m, hs, ps, ts = ring_run(depth)
    kx, kz, k = kgrid(m.resolution, m.size)
    phase_err = []
    for i, j in [(a, 0) for a in range(6, 60, 6)] + [(a, a) for a in range(4, 40, 5)]:
        hr = (hs[:, i, j] * np.conj(hs[0, i, j])).real
        idx = np.nonzero(np.sign(hr[:-1]) * np.sign(hr[1:]) < 0)[0]
        tc = ts[idx] - hr[idx] * (ts[idx + 1] - ts[idx]) / (hr[idx + 1] - hr[idx])
        w_meas = np.pi * (len(tc) - 1) / (tc[-1] - tc[0])
        w, _ = omega_cg(k[i, j], depth)
        phase_err.append((k[i, j], w_meas / w - 1.0))
    phase_err = np.array(phase_err)
    print(f"depth {depth}: phase speed, k in [{phase_err[:, 0].min():.2f}, {phase_err[:, 0].max():.2f}] rad/m, "
          f"max |error| {np.abs(phase_err[:, 1]).max():.1e}")
    assert np.abs(phase_err[:, 1]).max() < 0.02

    x = (np.arange(m.resolution) - m.resolution // 2) * m.cell
    r = np.hypot(*np.meshgrid(x, x, indexing="ij"))
    kk = k_tanh(k, depth)
    for k0 in (0.7, 1.0, 1.5, 2.2):
        _, cg0 = omega_cg(k0, depth)
        window = np.exp(-0.5 * ((k - k0) / (0.1 * k0)) ** 2) / np.maximum(np.abs(hs[0]), 1e-30)
        sel = np.nonzero((cg0 * ts > 20.0) & (cg0 * ts < 48.0))[0]
        radius = []
        for a in sel:
            hf = np.fft.ifft2(hs[a] * window).real
            pf = np.fft.ifft2(ps[a] * window).real
            kpf = np.fft.ifft2(ps[a] * window * kk).real
            e = G * hf**2 + pf * kpf
            radius.append((r * e).sum() / e.sum())
        cg_meas = np.polyfit(ts[sel], radius, 1)[0]
        print(f"depth {depth}: k0 {k0}: group speed {cg_meas:.4f} m/s, cg(k0) {cg0:.4f}, "
              f"error {cg_meas / cg0 - 1:+.2%} ({len(sel)} samples)")
        assert abs(cg_meas / cg0 - 1.0) < 0.02, k0


# --------------------------------------------------------------------------------------------
# energy


def test_no_energy_growth_10000_steps():
    """No sources, no damping, periodic 64^2 grid: the exact propagator keeps every mode's energy and
    its float32 coefficients are rounded so that no mode grows (layer.py); the FFT round trips lose
    ~1e-7 a step. Energy printed every 1000 steps; it must never grow and stay within 1 %."""
    m = DynamicWaves(size=64.0, resolution=64, border=0.0, dt=1.0 / 60.0, device="cpu")
    m.add_impulse(3.0, -5.0, radius=2.0, strength=0.1)
    m.add_impulse(-10.0, 8.0, radius=1.0, strength=0.3, kind="potential")
    e = [m.energy()]
    for _ in range(10):
        m.step(1000)
        e.append(m.energy())
    e = np.array(e)
    print("energy / rho [m^5 s^-2] every 1000 steps:", " ".join(f"{v:.9g}" for v in e))
    print(f"drift after 10000 steps: {e[-1] / e[0] - 1:+.2e}")
    assert np.all(np.diff(e) <= 0.0)
    assert e[-1] > 0.99 * e[0]


def test_energy_matches_real_space_and_decays_with_damping():
    """E = (g/2) sum h^2 dA + (1/2) sum phi (K phi) dA at t = 0 (Parseval), and damping gamma gives
    E(t) = E0 exp(-2 gamma t) (every mode decays at gamma; round-off, ~3e-7 a step, aside)."""
    m = DynamicWaves(size=64.0, resolution=64, border=0.0, dt=0.05, damping=0.1, depth=3.0, device="cpu")
    m.add_impulse(1.0, 2.0, radius=2.0, strength=0.1)
    m.add_impulse(-4.0, 0.0, radius=3.0, strength=0.5, kind="potential")
    h, phi = m.state_numpy()
    _, _, k = kgrid(64, 64.0)
    kphi = np.fft.ifft2(np.fft.fft2(phi) * k_tanh(k, 3.0)).real
    e_ref = 0.5 * m.cell**2 * (G * (h**2).sum() + (phi * kphi).sum())
    e0 = m.energy()
    assert abs(e0 / e_ref - 1.0) < 1e-5
    m.step(400)
    assert abs(m.energy() / (e0 * math.exp(-2 * 0.1 * 20.0)) - 1.0) < 1e-3


def test_impulses_height_adds_volume_potential_none():
    m = DynamicWaves(size=32.0, resolution=64, border=0.0, dt=0.05, device="cpu")
    m.add_impulse(0.0, 0.0, radius=1.0, strength=0.2)
    volume = m.state_numpy()[0].sum() * m.cell**2
    assert abs(volume / (0.2 * math.pi) - 1.0) < 1e-5  # strength pi radius^2
    m.step(50)
    assert abs(m.state_numpy()[0].sum() * m.cell**2 / volume - 1.0) < 1e-4  # the k = 0 mode is kept
    p = DynamicWaves(size=32.0, resolution=64, border=0.0, dt=0.05, device="cpu")
    p.add_impulse(0.0, 0.0, radius=1.0, strength=0.2, kind="potential")
    p.update(0.0)
    c = p.resolution // 2  # sample at (0, 0)
    maps = p.maps_numpy()
    assert np.abs(maps[..., 0]).max() < 1e-6 * maps[c, c, 3]  # flat (to FFT round-off), rising where phi > 0
    p.update(0.5)
    h = p.state_numpy()[0]
    assert abs(h.sum()) < 1e-5 * np.abs(h).sum() and np.abs(h).max() > 1e-3  # waves, no volume


# --------------------------------------------------------------------------------------------
# absorbing borders


def directional_energy(m, h, phi):
    """(energy travelling +x, energy travelling -x): with a = (H + i (K/w) Phi) / 2 and
    b = (H - i (K/w) Phi) / 2, a(k) e^(i(k x - w t)) moves along k and b(k) e^(i(k x + w t)) along -k."""
    kx, _, k = kgrid(m.resolution, m.size)
    kk = k_tanh(k, m.depth)
    w = np.sqrt(m.gravity * kk)
    ratio = np.where(w > 0, kk / np.where(w > 0, w, 1.0), 0.0)
    hh, pp = np.fft.fft2(h), np.fft.fft2(phi)
    ea = m.gravity * np.abs(0.5 * (hh + 1j * ratio * pp)) ** 2
    eb = m.gravity * np.abs(0.5 * (hh - 1j * ratio * pp)) ** 2
    return ea[kx > 0].sum() + eb[kx < 0].sum(), ea[kx < 0].sum() + eb[kx > 0].sum()


def right_going_packet(m, wavelength, sx, sz, x0):
    """h = Re a, a = exp(-(x - x0)^2 / 2 sx^2 - z^2 / 2 sz^2 + i k0 x); phi = Re IFFT(-i (w / K) A):
    every mode then moves along its own k (all with kx > 0)."""
    xs, zs = m.grid_xz()
    x, z = np.meshgrid(xs, zs, indexing="ij")
    a = np.exp(-0.5 * ((x - x0) / sx) ** 2 - 0.5 * (z / sz) ** 2 + 2j * np.pi / wavelength * x)
    spec = np.fft.fft2(a)
    _, _, k = kgrid(m.resolution, m.size)
    kk = k_tanh(k, m.depth)
    factor = np.where(kk > 0, -1j * np.sqrt(m.gravity * kk) / np.where(kk > 0, kk, 1.0), 0.0)
    return np.fft.ifft2(spec).real, np.fft.ifft2(factor * spec).real


@pytest.mark.parametrize("depth", [None, 3.0])
@pytest.mark.parametrize("band_wavelengths", [0.5, 1.0, 2.0])
def test_absorbing_border_reflects_under_5_percent(depth, band_wavelengths):
    """A packet of wavelength band_wavelengths x the band width runs into the +x band (default
    absorption, default dt). Reflected = the most energy ever travelling -x (decomposition of
    directional_energy; it starts at ~1e-7), absorbed = what is left at the end; measured
    (docs/dynamic_waves.md): 5e-6, 2e-4 and 2 % reflected for lambda = W/2, W, 2W."""
    m = DynamicWaves(size=128.0, resolution=64, depth=depth, device="cpu")
    band = m.border * m.size
    wavelength = band_wavelengths * band
    sx = min(wavelength, band)
    x0 = m.center[0] + 0.5 * m.size - band - 3.5 * sx
    h, phi = right_going_packet(m, wavelength, sx, 12.0, x0)
    m.set_state(h, phi)
    right, left = directional_energy(m, *m.state_numpy())
    e0 = right + left
    k0 = 2 * np.pi / wavelength
    _, cg = omega_cg(k0, depth)
    steps = int((3.5 * sx + 3 * band + 10.0) / cg / m.dt)
    every = int(0.5 / m.dt)
    worst = left
    for _ in range(steps // every + 1):
        m.step(every)
        right, left = directional_energy(m, *m.state_numpy())
        worst = max(worst, left)
    print(f"depth {depth}, wavelength {wavelength:g} m (band {band:g} m): reflected {worst / e0:.2e}, "
          f"left after {m.steps} steps {(right + left) / e0:.2e}")
    assert worst < 0.05 * e0
    assert right + left < 0.05 * e0


# --------------------------------------------------------------------------------------------
# sampling


def _updated_layer(device, rng):
    m = DynamicWaves(size=48.0, resolution=64, center=(rng.uniform(-20, 20), rng.uniform(-20, 20)), depth=5.0,
                     dt=0.05, device=device)
    m.update(0.0)
    for _ in range(3):
        m.add_impulse(m.center[0] + rng.uniform(-12, 12), m.center[1] + rng.uniform(-12, 12), rng.uniform(1.0, 3.0),
                      rng.uniform(-0.2, 0.2))
    m.update(rng.uniform(1.0, 3.0))
    return m


def test_sample_is_bilinear_float64(device, rng):
    """evaluate() and a WaterSurface over the layer read the maps bilinearly (zero outside the grid).
    Tolerance: float32 rounding of u = (x - x0) / dx (~2 eps |u| cells) times the largest per-cell
    change of a map, plus a few eps of its maximum."""
    from warpwater.surface import WaterSurface

    m = _updated_layer(device, rng)
    maps = m.maps_numpy()
    lo = np.array(m.origin)
    xz = (lo + rng.uniform(-0.1, 1.1, (400, 2)) * m.size).astype(np.float32).astype(np.float64)
    u = (xz - lo) / m.cell
    xz = xz[~np.any((np.abs(u) < 1e-3) | (np.abs(u - m.resolution) < 1e-3), axis=1)]  # no inside/outside flip
    ref = bilinear(m, maps, xz)
    jump = np.maximum(np.abs(np.diff(maps, axis=0)).max(axis=(0, 1)), np.abs(np.diff(maps, axis=1)).max(axis=(0, 1)))
    tol = 4 * EPS32 * (np.abs(xz).max() / m.cell + m.resolution) * jump + 8 * EPS32 * np.abs(maps).max(axis=(0, 1))
    out = m.evaluate(xz, m.time, device=device).numpy()
    assert np.any(np.all(ref == 0, axis=1)) and np.any(ref[:, 0] != 0)  # points outside and inside
    assert np.all(out["displacement"][:, [0, 2]] == 0) and np.all(out["velocity"][:, [0, 2]] == 0)
    np.testing.assert_array_less(np.abs(out["displacement"][:, 1] - ref[:, 0]), tol[0] + 1e-30)
    np.testing.assert_array_less(np.abs(out["velocity"][:, 1] - ref[:, 3]), tol[3] + 1e-30)
    normal = np.stack([-ref[:, 1], np.ones(len(ref)), -ref[:, 2]], axis=1)
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    assert np.abs(out["normal"] - normal).max() < 2 * max(tol[1], tol[2]) + 4 * EPS32

    surface = WaterSurface(m, size=(0.8 * m.size, 0.8 * m.size), resolution=(33, 33), center=m.center, device=device)
    surface.update(m.time)
    rest = surface.rest.numpy().astype(np.float64)
    ref = bilinear(m, m.maps_numpy(), rest[:, [0, 2]])
    pts = surface.points.numpy()
    assert np.abs(pts[:, 1] - ref[:, 0]).max() < tol[0]
    assert np.abs(surface.velocities.numpy()[:, 1] - ref[:, 3]).max() < tol[3]


def test_layered_over_a_base_sea_is_the_sum(device, rng):
    m = _updated_layer(device, rng)
    base = SineWaves.fbm(octaves=4, wavelength=15.0, amplitude=0.2, seed=int(rng.integers(1000)))
    layered = LayeredWaves([base, m])
    t = m.time
    layered.update(t, device)
    xz = m.center + rng.uniform(-0.6, 0.6, (300, 2)) * m.size
    a = base.evaluate(xz, t, device=device).numpy()
    b = m.evaluate(xz, t, device=device).numpy()
    s = layered.evaluate(xz, t, device=device).numpy()
    scale = np.abs(a["displacement"]).max() + np.abs(b["displacement"]).max()
    assert np.abs(s["displacement"] - a["displacement"] - b["displacement"]).max() < 4 * EPS32 * scale
    vscale = np.abs(a["velocity"]).max() + np.abs(b["velocity"]).max()
    assert np.abs(s["velocity"] - a["velocity"] - b["velocity"]).max() < 4 * EPS32 * vscale
    # height fields: slopes from the normals (-hx, 1, -hz) / |.| add
    slopes = -(a["normal"][:, [0, 2]] / a["normal"][:, [1]] + b["normal"][:, [0, 2]] / b["normal"][:, [1]])
    normal = np.stack([-slopes[:, 0], np.ones(len(xz)), -slopes[:, 1]], axis=1)
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    assert np.abs(s["normal"] - normal).max() < 1e-5


def test_recenter_follows_a_target_without_reseeding(device, rng):
    """recenter() moves the grid by whole cells: the state and maps shift exactly, the entering strip
    is still water, samples at fixed world points keep their values (to the float32 rounding of u),
    a LayeredWaves built before the move sees it, and stepping on matches a grid that never moved
    (until the fastest waves, sqrt(g d) = 6.3 m/s, reach a band: FFT round-off only)."""
    kw = dict(size=64.0, resolution=64, dt=0.05, depth=4.0, start_time=0.0, device=device)
    moved, still = DynamicWaves(**kw), DynamicWaves(**kw)
    for m in (moved, still):
        m.add_impulse(2.0, -1.0, 2.0, 0.1)
        m.update(0.5)
    layered = LayeredWaves([SineWaves.fbm(octaves=2, amplitude=1e-30), moved])
    xz = rng.uniform(-10.0, 10.0, (200, 2))
    before = moved.evaluate(xz, 0.5, device=device).numpy()
    state = moved._field.numpy().copy()  # a CPU numpy() is a view
    di, dj = moved.recenter(5.3 * moved.cell, -2.7 * moved.cell)
    assert (di, dj) == (5, -3) and moved.center == (5.0, -3.0)
    shifted = moved._field.numpy()
    np.testing.assert_array_equal(shifted[:-5, 3:], state[5:, :-3])
    assert np.all(shifted[-5:] == 0) and np.all(shifted[:, :3] == 0)
    after = moved.evaluate(xz, 0.5, device=device).numpy()
    h = moved.maps_numpy()[..., 0]  # tolerance as in test_sample_is_bilinear_float64
    jump = max(np.abs(np.diff(h, axis=0)).max(), np.abs(np.diff(h, axis=1)).max())
    tol = 4 * EPS32 * 2 * moved.resolution * jump + 8 * EPS32 * np.abs(h).max()
    assert np.abs(after["displacement"] - before["displacement"]).max() < tol
    assert np.abs(layered.evaluate(xz, 0.5, device=device).numpy()["displacement"] - after["displacement"]).max() < tol
    for m in (moved, still):
        m.update(1.0)
    a, b = moved.evaluate(xz, 1.0, device=device).numpy(), still.evaluate(xz, 1.0, device=device).numpy()
    h = still.maps_numpy()[..., 0]  # u rounding (as above) and ~4e-7 of the maximum a step (20 steps)
    jump = max(np.abs(np.diff(h, axis=0)).max(), np.abs(np.diff(h, axis=1)).max())
    tol = 4 * EPS32 * 2 * still.resolution * jump + 20 * 4e-7 * np.abs(h).max()
    print(f"moved vs still grid after 20 steps: {np.abs(a['displacement'] - b['displacement']).max() / tol:.2f} of the tolerance")
    assert np.abs(a["displacement"] - b["displacement"]).max() < tol


# --------------------------------------------------------------------------------------------
# time, determinism, devices


def test_time_lattice_is_deterministic(device):
    def run(times):
        m = DynamicWaves(size=32.0, resolution=64, dt=0.05, damping=0.05, device=device)
        m.update(10.0)  # t_start = the first update's t
        m.add_impulse(1.0, -2.0, 1.5, 0.1)
        for t in times:
            m.update(t)
        return m

    a, b = run([10.37, 11.0, 12.34]), run([12.34])
    assert a.steps == b.steps == 46 and a.state_time == pytest.approx(12.3)
    np.testing.assert_array_equal(a.maps_numpy(), b.maps_numpy())
    np.testing.assert_array_equal(a._field.numpy(), b._field.numpy())
    before = a.maps_numpy()
    a.update(12.34)
    np.testing.assert_array_equal(a.maps_numpy(), before)
    a.update(12.31)  # within the current step: allowed, output only
    assert a.steps == 46
    with pytest.raises(WarpwaterError, match="before the dynamic wave layer's state time"):
        a.update(12.2)
    c = DynamicWaves(size=32.0, resolution=64, dt=0.05, start_time=0.0, max_steps_per_update=10, device=device)
    with pytest.raises(WarpwaterError, match="max_steps_per_update"):
        c.update(1.0)
    c.reset()
    c.update(0.5)
    assert c.steps == 10


@pytest.mark.skipif(not wp.is_cuda_available(), reason="needs a CUDA device")
def test_cpu_and_cuda_agree():
    fields = []
    for device in ("cpu", "cuda:0"):
        m = DynamicWaves(size=40.0, resolution=128, depth=3.0, dt=1 / 60, damping=0.02, device=device)
        m.update(0.0)
        m.add_impulse(2.0, 1.0, 1.5, 0.1)
        m.update(3.0)
        fields.append(m.maps_numpy())
    scale = np.abs(fields[0]).max(axis=(0, 1))
    assert np.all(np.abs(fields[0] - fields[1]).max(axis=(0, 1)) < 1e-4 * scale)


def test_attributes_round_trip():
    m = DynamicWaves(size=80.0, resolution=128, center=(3.0, -4.0), depth=6.0, dt=0.02, damping=0.1, viscosity=1e-6,
                     border=0.1, absorption=1.5, start_time=2.0, device="cpu")
    again = DynamicWaves.from_attributes(m.to_attributes())
    assert again.to_attributes() == m.to_attributes()
    with pytest.raises(WarpwaterError, match="warpwater:sise"):
        DynamicWaves.from_attributes({"sise": 3.0})


# --------------------------------------------------------------------------------------------
# bad input


@pytest.mark.parametrize("kwargs, name", [
    ({"size": 0.0}, "size"), ({"size": -5.0}, "size"), ({"size": float("nan")}, "size"),
    ({"resolution": 0}, "resolution"), ({"resolution": -64}, "resolution"), ({"resolution": 100}, "resolution"),
    ({"resolution": 2048}, "resolution"), ({"resolution": 64.5}, "resolution"),
    ({"damping": -0.1}, "damping"), ({"damping": float("nan")}, "damping"), ({"viscosity": -1e-6}, "viscosity"),
    ({"depth": 0.0}, "depth"), ({"depth": float("inf")}, "depth"), ({"dt": 0.0}, "dt"), ({"dt": 2.0}, "dt"),
    ({"dt": float("nan")}, "dt"), ({"gravity": 0.0}, "gravity"), ({"border": 0.3}, "border"),
    ({"absorption": -1.0}, "absorption"), ({"center": (0.0, float("nan"))}, "center"),
    ({"start_time": float("nan")}, "start_time"), ({"size": (64.0, 64.0)}, "size must be a single number"),
    ({"resolution": 1 << 40}, "resolution"),
])
def test_bad_parameters_are_named(kwargs, name):
    with pytest.raises(WarpwaterError, match=name):
        DynamicWaves(**{"resolution": 64, "device": "cpu", **kwargs})


def test_bad_calls_are_named():
    m = DynamicWaves(size=32.0, resolution=64, device="cpu")
    for kwargs, name in [({"radius": 0.0}, "radius"), ({"strength": float("nan")}, "strength"),
                         ({"x": float("inf")}, "x"), ({"kind": "splash"}, "kind")]:
        args = {"x": 0.0, "z": 0.0, "radius": 1.0, "strength": 0.1, **kwargs}
        with pytest.raises(WarpwaterError, match=name):
            m.add_impulse(**args)
    with pytest.raises(WarpwaterError, match="t must be finite"):
        m.update(float("nan"))
    with pytest.raises(WarpwaterError, match="height must have shape"):
        m.set_state(np.zeros((32, 32)))
    with pytest.raises(WarpwaterError, match="potential must be finite"):
        m.set_state(np.zeros((64, 64)), np.full((64, 64), np.nan))
    with pytest.raises(WarpwaterError, match="count"):
        m.step(-1)
    assert np.all(m.state_numpy()[0] == 0)  # nothing partial written

"""Spectral FFT ocean (warpwater/waves/ocean.py) vs float64 direct sums and the spectrum's statistics.

Tolerances: the maps come from float32 FFTs of float32 h0 (round-off ~1e-6 relative, see
test_fft.py); the direct sum uses the same h0 values in float64, so maps agree to ~1e-5 of the
field's maximum (1e-4 stated by the issue).
"""

import numpy as np
import pytest

from warpwater import WarpwaterError
from warpwater.bench.reference import ocean_direct_sum
from warpwater.waves.ocean import SpectralOcean, cascade_bands
from warpwater.waves.spectrum import Spectrum, evaluate


def sea(**kw):
    spec = kw.pop("spectrum", None) or Spectrum("jonswap", wind_speed=kw.pop("wind", 12.0), fetch=1e5,
                                                 direction=kw.pop("direction", 20.0), depth=kw.pop("depth", None))
    kw.setdefault("resolution", 64)
    kw.setdefault("patch_sizes", (160.0,))
    return SpectralOcean(spec, **kw)


def complex_h0(o):
    h0 = o.h0.numpy().astype(np.float64)
    return h0[..., 0] + 1j * h0[..., 1]


def assert_maps_match_direct_sum(o, t, rng, tol):
    o.update(t)
    m = o.params(o.device)
    maps = {k: getattr(m, k).numpy() for k in ("displacement", "ddx", "ddz", "velocity")}
    h0, om = complex_h0(o), o.omega.numpy().astype(np.float64)
    n = o.resolution
    for c, patch in enumerate(o.patch_sizes):
        sel = rng.integers(0, n, (40, 2))
        xz = sel * patch / n
        ref = ocean_direct_sum(h0[c], om[c], patch, xz, t, o.choppiness)
        got = {name: arr[c, sel[:, 0], sel[:, 1]] for name, arr in maps.items()}
        pairs = [("height", got["displacement"][:, 1]), ("dx", got["displacement"][:, 0]),
                 ("dz", got["displacement"][:, 2]), ("hx", got["ddx"][:, 1]), ("hz", got["ddz"][:, 1]),
                 ("dxx", got["ddx"][:, 0]), ("dzz", got["ddz"][:, 2]), ("dxz", got["ddx"][:, 2]),
                 ("dxz", got["ddz"][:, 0]), ("ht", got["velocity"][:, 1])]
        for name, value in pairs:
            scale = np.abs(ref[name]).max()
            assert np.abs(value - ref[name]).max() < tol * scale, (c, name, t)


def test_maps_match_direct_sum(device, rng):
    o = sea(patch_sizes=(200.0, 37.0), choppiness=rng.uniform(0.5, 1.2), seed=int(rng.integers(1000)), device=device)
    assert_maps_match_direct_sum(o, rng.uniform(0, 50), rng, 1e-4)


def test_maps_at_unix_time_match_direct_sum(device, rng):
    """t ~ 1e9 s (Unix time): the same modes summed in float64 (the reference's own phase error
    |omega t| 2^-53 <= 1e-6 rad). The phase is float32-exact (<= 1.9e-7 rad, test_phase64.py) and
    the FFTs add ~1e-6 of the maximum, so 1e-5 of the maximum holds; a float32 phase omega t is
    ~100 rad off here and fails by O(1)."""
    o = sea(patch_sizes=(200.0, 37.0), choppiness=rng.uniform(0.5, 1.2), seed=int(rng.integers(1000)), device=device)
    assert_maps_match_direct_sum(o, 1.0e9 + rng.uniform(0, 1e3), rng, 1e-5)


def test_evolved_modes_are_exact_at_unix_time(device, rng):
    """h~(k, t) = h0 e^{-i omega t} + conj(h0(-k)) e^{i omega t} per mode at t ~ 1.7e9 vs an
    80-bit long-double reference (phase error ~1e-9 rad): within 8 float32 epsilons of
    2 (|h0(k)| + |h0(-k)|) (the phase rounding to float32, cos/sin, two complex products and the
    packing with D_x = i k_x / |k| h of channel 0, |k_x / k| <= 1)."""
    from warpwater.waves.ocean_step import evolve_spectrum

    o = sea(seed=int(rng.integers(1000)), device=device)
    t = 1.7e9 + rng.uniform(0, 1e6)
    n, L = o.resolution, o.patch_sizes[0]
    import warp as wp

    out = wp.zeros((6, n, n), dtype=wp.vec2, device=device)
    from warpwater.waves.phase64 import split_head_tail

    wp.launch(evolve_spectrum, (1, n, n), inputs=[o.h0, o.omega, o._patch, n, *split_head_tail(t), 63], outputs=[out, 0],
              device=device)
    got = out.numpy()[0, ..., 0] + 1j * out.numpy()[0, ..., 1]
    ld = np.longdouble
    a = complex_h0(o)[0]
    minus = (-np.arange(n)) % n
    b = np.conj(a[minus][:, minus])
    two_pi = ld("6.283185307179586476925286766559005768")
    ph = o.omega.numpy()[0].astype(ld) * ld(t)
    ph = (ph - np.round(ph / two_pi) * two_pi).astype(np.float64)  # exact to ~1e-9 rad
    e = np.exp(-1j * ph)
    h = a * e + b * np.conj(e)
    k1 = (2 * np.pi * np.fft.fftfreq(n, 1.0 / n) / L).astype(np.float32).astype(np.float64)
    kx, kz = k1[:, None], k1[None, :]
    k = np.hypot(kx, kz)
    ux = np.divide(kx, k, out=np.zeros_like(k), where=k > 0)
    ref = h - ux * h  # channel 0: pack_pair(h, D_x) = h + i (i k_x / k h)
    bound = 8 * 2.0**-24 * (np.abs(a) + np.abs(b)) * 2
    assert np.all(np.abs(got - ref) <= bound + 1e-30)
    assert np.abs(ref).max() > 0


def test_loop_period_holds_at_unix_time(device, rng):
    """With loop period T the sea at t = 1e9 + x equals the sea at its equivalent time (1e9 + x) mod T:
    T = 37 s, 1e9 = 27027027 T + 1 exactly. Maps within 1e-5 of the maximum (float32 FFT round-off);
    height queries there agree too and the maps still match the float64 direct sum."""
    T = 37.0
    o = sea(loop_period=T, choppiness=1.0, seed=int(rng.integers(1000)), device=device)
    x = float(rng.integers(0, 36)) + 0.25
    o.update(1.0e9 + x)
    a = o.params(device).displacement.numpy().copy()
    o.update(1.0 + x)
    b = o.params(device).displacement.numpy().copy()
    assert np.abs(a - b).max() <= 1e-5 * np.abs(b).max()
    pts = rng.uniform(-300, 300, (64, 2))
    near, r0 = o.height_at(pts, t=1.0 + x)
    h_near = near.height.numpy().copy()
    far, r1 = o.height_at(pts, t=1.0e9 + x)
    assert max(r0, r1) < 1e-3
    np.testing.assert_allclose(far.height.numpy(), h_near, atol=1e-4 * np.abs(h_near).max())
    assert_maps_match_direct_sum(o, 1.0e9 + x, rng, 1e-5)


def test_height_query_at_unix_time(device, rng):
    """height_at(t = 1e9): the choppy inversion converges, and the height at each returned rest point
    is the bilinear lookup of the float64 direct-sum heights of its four texels (1e-5 of the
    maximum, as for the maps)."""
    o = sea(choppiness=1.0, wind=14.0, seed=int(rng.integers(1000)), device=device)
    t = 1.0e9 + rng.uniform(0, 1e3)
    pts = rng.uniform(-300, 300, (100, 2))
    res, residual = o.height_at(pts, t=t)
    assert residual < 1e-3
    h = res.height.numpy().astype(np.float64)
    n, L = o.resolution, o.patch_sizes[0]
    u = res.rest_xz.numpy().astype(np.float64) * n / L
    f = np.floor(u)
    w = u - f
    i0 = f.astype(int) % n
    corners = [(i0 + d) % n for d in ((0, 0), (1, 0), (0, 1), (1, 1))]
    ref = [ocean_direct_sum(complex_h0(o)[0], o.omega.numpy()[0], L, cij * L / n, t, 1.0)["height"]
           for cij in corners]
    wx, wz = w[:, 0], w[:, 1]
    bil = (ref[0] * (1 - wx) + ref[1] * wx) * (1 - wz) + (ref[2] * (1 - wx) + ref[3] * wx) * wz
    assert np.abs(h - bil).max() < 1e-5 * np.abs(bil).max()
    assert h.std() > 0.05


def test_match_hs_rescales_the_realised_surface(device, rng):
    """match_hs: the time-averaged spatial variance of the height map equals (Hs/4)^2. With loop
    period T the average over M = 64 equally spaced times cancels every standing-wave term
    e^{-2 i omega t} exactly (omega = n 2 pi / T, 0 < 2 n < M), so 4 sqrt(mean var) = Hs to float32
    rounding of h0 and the FFT (1e-5, measured ~1e-7). Off (default) the realised Hs is the seed's
    own (here within 40 %, and not equal to Hs), and h0 differs from the matched one by one factor."""
    hs, tp = rng.uniform(1.0, 4.0), rng.uniform(5.0, 9.0)
    spec = Spectrum("jonswap", hs=hs, tp=tp, direction=rng.uniform(0, 360))
    seed, T, M = int(rng.integers(1000)), 40.0, 64
    kw = dict(spectrum=spec, resolution=64, patch_sizes=(160.0,), choppiness=0.0, seed=seed, loop_period=T,
              device=device)
    on, off, default = sea(match_hs=True, **kw), sea(match_hs=False, **kw), sea(**kw)
    assert not default.match_hs
    np.testing.assert_array_equal(default.h0.numpy(), off.h0.numpy())
    assert on.omega.numpy()[0][np.abs(complex_h0(on)[0]) > 0].min() > 2 * np.pi / T  # no static mode

    def hs_realised(o):
        var = []
        for m in range(M):
            o.update(m * T / M)
            var.append(o.params(device).displacement.numpy()[0, :, :, 1].astype(np.float64).var())
        return 4 * np.sqrt(np.mean(var))

    assert hs_realised(on) == pytest.approx(hs, rel=1e-5)
    assert 4 * np.sqrt(on.discrete_m0().sum()) == pytest.approx(hs, rel=1e-6)
    h_off = hs_realised(off)
    assert h_off == pytest.approx(4 * np.sqrt(off.discrete_m0().sum()), rel=1e-5)
    assert h_off != pytest.approx(hs, rel=1e-4) and h_off == pytest.approx(hs, rel=0.4)
    ratio = complex_h0(on) / np.where(complex_h0(off) == 0, 1, complex_h0(off))
    live = np.abs(complex_h0(off)) > 0
    np.testing.assert_allclose(ratio[live].real, hs / h_off, rtol=1e-5)


def test_match_hs_over_cascades_and_forms():
    """Several cascades: the sum of their variances is matched; the wind/fetch and Phillips forms
    match the spectrum's float64 significant_height."""
    for spec in (Spectrum("jonswap", wind_speed=11.0, fetch=6e4), Spectrum("phillips", wind_speed=9.0, cutoff=0.2,
                                                                           spreading="phillips")):
        o = SpectralOcean(spec, resolution=64, patch_sizes=(500.0, 90.0, 17.0), match_hs=True, choppiness=0.5)
        assert 4 * np.sqrt(o.discrete_m0().sum()) == pytest.approx(spec.significant_height, rel=1e-6)


def test_sampler_reads_maps_and_is_periodic(device, rng):
    o = sea(device=device)
    o.update(3.0)
    n, L = o.resolution, o.patch_sizes[0]
    sel = rng.integers(0, n, (16, 2))
    xz = sel * L / n + rng.integers(-3, 4, (16, 2)) * L  # other tiles of the same patch
    got = o.evaluate(xz, 3.0, device=device).numpy()["displacement"]
    ref = o.params(device).displacement.numpy()[0, sel[:, 0], sel[:, 1]]
    np.testing.assert_allclose(got, ref, atol=2e-6 * np.abs(ref).max() + 1e-6)


def test_hs_from_spectrum_over_seeds(device):
    """4 sqrt(var h) of the generated surface, averaged over seeds, vs the spectrum's own m0
    over the kept modes (sum S dk^2). 16 seeds of a 64^2 sea: sampling spread of the variance
    ~ sqrt(2 / modes) / 4 ~ 3 %; the bound 6 % on Hs is about 4 sigma."""
    spec = Spectrum("jonswap", wind_speed=10.0, fetch=5e4, spreading="cos2s", spread_s=6.0)
    L, n = 120.0, 64
    var = []
    for seed in range(16):
        o = SpectralOcean(spec, resolution=n, patch_sizes=(L,), choppiness=0.0, seed=seed, device=device)
        o.update(0.7 * seed)
        var.append(o.params(device).displacement.numpy()[0, :, :, 1].var())
    idx = np.fft.fftfreq(n, 1.0 / n)
    i, j = np.meshgrid(idx, idx, indexing="ij")
    keep = (i != -n // 2) & (j != -n // 2)
    kv = np.stack([i[keep], j[keep]], -1) * 2 * np.pi / L
    m0 = evaluate(spec, "k", kv).astype(np.float64).sum() * (2 * np.pi / L) ** 2
    assert 4 * np.sqrt(np.mean(var)) == pytest.approx(4 * np.sqrt(m0), rel=0.06)


def test_cascade_bands_do_not_overlap():
    sizes = (1000.0, 180.0, 33.0)
    lo, hi = cascade_bands(sizes, 64)
    assert lo[0] == 0 and np.isinf(hi[-1])
    np.testing.assert_array_equal(lo[1:], hi[:-1])
    o = SpectralOcean(Spectrum("pierson_moskowitz", wind_speed=15.0, spreading="cos2s"), resolution=64,
                      patch_sizes=sizes, choppiness=0.5)
    h0 = complex_h0(o)
    idx = np.fft.fftfreq(64, 1 / 64)
    i, j = np.meshgrid(idx, idx, indexing="ij")
    for c, L in enumerate(sizes):
        k = 2 * np.pi * np.hypot(i, j) / L
        live = np.abs(h0[c]) > 0
        assert live.any()
        assert np.all(k[live] >= lo[c]) and np.all(k[live] < hi[c])


def test_cascades_reduce_tiling():
    """Autocorrelation of the far-field height at the detail patch's period P: 1 for one cascade
    of side P (it repeats exactly), much lower when larger, incommensurate cascades are added."""
    spec = Spectrum("jonswap", wind_speed=9.0, fetch=4e4, direction=0.0, spreading="cos2s", spread_s=3.0)
    P = 40.0
    x = np.linspace(1000.0, 3000.0, 4001)
    pts = np.stack([x, 0.37 * x], -1)
    shifted = pts + np.array([P, 0.0])

    def corr(o):
        a = o.evaluate(pts, 0.0).numpy()["displacement"][:, 1]
        b = o.evaluate(shifted, 0.0).numpy()["displacement"][:, 1]
        return np.corrcoef(a, b)[0, 1]

    one = corr(SpectralOcean(spec, resolution=64, patch_sizes=(P,), choppiness=0.0))
    three = corr(SpectralOcean(spec, resolution=64, patch_sizes=(613.0, 151.0, P), choppiness=0.0))
    assert one > 0.999
    assert three < 0.5


def test_loop_period_and_determinism_across_resolution(device):
    T = 12.0
    o = sea(loop_period=T, device=device)
    o.update(4.0)
    a = o.params(device).displacement.numpy().copy()
    o.update(4.0 + T)
    b = o.params(device).displacement.numpy().copy()
    o.update(4.0 + T / 2)
    c = o.params(device).displacement.numpy()
    assert np.abs(a - b).max() < 1e-3 * np.abs(a).max()  # float32 phase omega t at t ~ 16 s
    assert np.abs(a - c).max() > 0.1 * np.abs(a).max()
    small, big = sea(resolution=64, seed=5, device=device), sea(resolution=128, seed=5, device=device)
    hs, hb = complex_h0(small)[0], complex_h0(big)[0]
    idx64, idx128 = np.fft.fftfreq(64, 1 / 64).astype(int), np.fft.fftfreq(128, 1 / 128).astype(int)
    common = np.abs(idx64) < 32
    pos = {v: p for p, v in enumerate(idx128)}
    rows = [pos[v] for v in idx64[common]]
    np.testing.assert_array_equal(hb[np.ix_(rows, rows)], hs[np.ix_(common, common)])


def test_finite_depth_dispersion_in_omega_map():
    h = 4.0
    o = sea(depth=h)
    om = o.omega.numpy()[0]
    idx = np.fft.fftfreq(64, 1 / 64)
    i, j = np.meshgrid(idx, idx, indexing="ij")
    k = 2 * np.pi * np.hypot(i, j) / o.patch_sizes[0]
    live = om > 0
    np.testing.assert_allclose(om[live], np.sqrt(9.81 * k[live] * np.tanh(k[live] * h)), rtol=1e-5)


def test_choppiness_sharpens_crests_and_foam(device):
    o = sea(choppiness=1.0, wind=16.0, device=device, foam_threshold=0.6)
    m = o.params(device)
    foam0 = m.foam.numpy()[0].copy()  # from the constructor's update at t = 0
    o.update(1.0)
    ddx, ddz, d = m.ddx.numpy()[0], m.ddz.numpy()[0], m.displacement.numpy()[0]
    jac = (1 + ddx[..., 0]) * (1 + ddz[..., 2]) - ddx[..., 2] * ddz[..., 0]
    assert np.corrcoef(jac.ravel(), d[..., 1].ravel())[0, 1] < -0.3  # compressed where high: crests
    foam1 = m.foam.numpy()[0].copy()
    inject = np.clip((0.6 - jac) * o.foam_gain, 0, 1)  # J below the threshold injects foam
    np.testing.assert_allclose(foam1, np.maximum(foam0 * np.exp(-1.0 / o.foam_decay), inject), atol=1e-5)
    assert foam1.max() > 0
    o.update(1.5)
    foam2 = m.foam.numpy()[0]
    assert np.all(foam2 >= foam1 * np.exp(-0.5 / o.foam_decay) - 1e-6)  # decays, never faster


def test_height_query_inverts_choppy_sea(device, rng):
    o = sea(choppiness=1.0, wind=14.0, device=device)
    pts = rng.uniform(-300, 300, (200, 2))
    res, residual = o.height_at(pts, t=2.0)
    assert residual < 1e-3
    h = res.height.numpy()
    assert np.isfinite(h).all() and h.std() > 0.05


def test_spectrum_file_round_trip(tmp_path, device):
    a = sea(seed=1, device=device)
    path = a.save_spectrum(tmp_path / "sea.npz")
    b = sea(seed=2, device=device)
    b.load_spectrum(path)
    a.update(5.0)
    b.update(5.0)
    np.testing.assert_array_equal(a.params(device).displacement.numpy(), b.params(device).displacement.numpy())
    np.savez(tmp_path / "old.npz", version=0, h0=np.zeros(1))
    with pytest.raises(WarpwaterError, match="version"):
        b.load_spectrum(tmp_path / "old.npz")
    with pytest.raises(WarpwaterError, match="resolution"):
        sea(resolution=128).load_spectrum(path)


def test_attribute_round_trip():
    o = sea(patch_sizes=(300.0, 50.0), choppiness=0.8, seed=3, loop_period=20.0)
    again = SpectralOcean.from_attributes(o.to_attributes())
    np.testing.assert_array_equal(again.h0.numpy(), o.h0.numpy())
    assert "match_hs" not in o.to_attributes()
    # Hs/Tp form with the default Hasselmann spreading (no wind attribute) and match_hs
    m = sea(spectrum=Spectrum("jonswap", hs=2.0, tp=8.0), match_hs=True, seed=4)
    attrs = m.to_attributes()
    assert attrs["match_hs"] is True and "wind_speed" not in attrs
    again = SpectralOcean.from_attributes(attrs)
    assert again.match_hs and again.spectrum.wind_speed == m.spectrum.wind_speed
    np.testing.assert_array_equal(again.h0.numpy(), m.h0.numpy())
    with pytest.raises(WarpwaterError, match="unknown attributes"):
        SpectralOcean.from_attributes({**o.to_attributes(), "chopiness": 1.0})


@pytest.mark.parametrize("kw,match", [
    ({"resolution": 100}, "resolution"), ({"resolution": 32}, "resolution"), ({"resolution": 2048}, "resolution"),
    ({"patch_sizes": (0.0,)}, "patch_sizes"), ({"patch_sizes": (50.0, 100.0)}, "decreasing"),
    ({"patch_sizes": (5000.0, 10.0)}, "ratios"), ({"choppiness": -1.0}, "choppiness"),
    ({"choppiness": float("nan")}, "choppiness"), ({"loop_period": 0.0}, "loop_period"),
    ({"choppiness": 4.0, "wind": 25.0, "max_folded_fraction": 0.001}, "folds the surface over .* 0.9%"),
    ({"match_hs": "yes"}, "match_hs"),
])
def test_bad_ocean_input(kw, match):
    with pytest.raises(WarpwaterError, match=match):
        sea(**kw)

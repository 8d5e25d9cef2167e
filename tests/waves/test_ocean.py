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


def test_maps_match_direct_sum(device, rng):
    o = sea(patch_sizes=(200.0, 37.0), choppiness=rng.uniform(0.5, 1.2), seed=int(rng.integers(1000)), device=device)
    t = rng.uniform(0, 50)
    o.update(t)
    m = o.params(device)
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
            assert np.abs(value - ref[name]).max() < 1e-4 * scale, (c, name)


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
    with pytest.raises(WarpwaterError, match="unknown attributes"):
        SpectralOcean.from_attributes({**o.to_attributes(), "chopiness": 1.0})


@pytest.mark.parametrize("kw,match", [
    ({"resolution": 100}, "resolution"), ({"resolution": 32}, "resolution"), ({"resolution": 2048}, "resolution"),
    ({"patch_sizes": (0.0,)}, "patch_sizes"), ({"patch_sizes": (50.0, 100.0)}, "decreasing"),
    ({"patch_sizes": (5000.0, 10.0)}, "ratios"), ({"choppiness": -1.0}, "choppiness"),
    ({"choppiness": float("nan")}, "choppiness"), ({"loop_period": 0.0}, "loop_period"),
    ({"choppiness": 4.0, "wind": 25.0, "max_folded_fraction": 0.001}, "folds the surface over .* 0.9%"),
])
def test_bad_ocean_input(kw, match):
    with pytest.raises(WarpwaterError, match=match):
        sea(**kw)

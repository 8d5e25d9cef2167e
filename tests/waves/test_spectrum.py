"""Spectra, spreading and dispersion (warpwater/waves/spectrum.py) vs float64 formulas.

Warp evaluates in float32: point values are compared at rtol 1e-4 (exp/pow of O(10) arguments
lose ~1e-6; the margin covers log_gamma's Stirling series in float32). Integrals use fine
float64 quadrature of the float32 values, compared at 1e-3 unless stated.
"""

import math

import numpy as np
import pytest
from scipy import integrate

from warpwater import GRAVITY as G, WarpwaterError
from warpwater.waves.spectrum import Spectrum, Swell, evaluate


def pm_ref(w, u):
    return 0.0081 * G**2 / w**5 * np.exp(-0.74 * (G / u / w) ** 4)


def jonswap_ref(w, u, fetch, gamma=3.3):
    alpha = 0.076 * (u**2 / (G * fetch)) ** 0.22
    wp_ = 22.0 * (G**2 / (u * fetch)) ** (1 / 3)
    sigma = np.where(w <= wp_, 0.07, 0.09)
    r = np.exp(-((w - wp_) ** 2) / (2 * sigma**2 * wp_**2))
    return alpha * G**2 / w**5 * np.exp(-1.25 * (wp_ / w) ** 4) * gamma**r, wp_


def test_pierson_moskowitz_points_and_m0(rng):
    u = rng.uniform(5, 25)
    s = Spectrum("pierson_moskowitz", wind_speed=u, spreading="cos2s")
    w = np.linspace(0.3, 4.0, 50) * G / u
    np.testing.assert_allclose(evaluate(s, "omega", w), pm_ref(w, u), rtol=1e-4)
    ww = np.linspace(0.2, 12.0, 20001) * G / u
    m0 = integrate.simpson(evaluate(s, "omega", ww).astype(np.float64), x=ww)
    assert m0 == pytest.approx(0.0081 * G**2 / (4 * 0.74 * (G / u) ** 4), rel=2e-3)


def test_jonswap_fetch_points_and_peak(rng):
    u, fetch = rng.uniform(5, 20), rng.uniform(2e4, 5e5)
    s = Spectrum("jonswap", wind_speed=u, fetch=fetch, spreading="cos2s")
    ref_wp = 22.0 * (G**2 / (u * fetch)) ** (1 / 3)
    w = np.linspace(0.5, 3.0, 60) * ref_wp
    ref, wp_ = jonswap_ref(w, u, fetch)
    np.testing.assert_allclose(evaluate(s, "omega", w), ref, rtol=1e-4)
    fine = np.linspace(0.8, 1.2, 4001) * wp_
    assert fine[np.argmax(evaluate(s, "omega", fine))] == pytest.approx(wp_, rel=2e-3)


def hs_tp_ref(w, hs, tp, gamma, depth, norm):
    """float64 N PM(Hs, Tp) gamma^r Phi(omega sqrt(h / g)) with the package's normalisation N."""
    wp_ = 2 * np.pi / tp
    sigma = np.where(w <= wp_, 0.07, 0.09)
    r = np.exp(-((w - wp_) ** 2) / (2 * sigma**2 * wp_**2))
    s = norm * 5 / 16 * hs**2 * wp_**4 / w**5 * np.exp(-1.25 * (wp_ / w) ** 4) * gamma**r
    if depth is not None:
        wh = w * np.sqrt(depth / G)
        s = s * np.where(wh <= 1, 0.5 * wh**2, np.where(wh < 2, 1 - 0.5 * (2 - wh) ** 2, 1.0))
    return s


def quad_m0(f, wp_, depth):
    """Adaptive float64 quadrature of f over (0, inf), split at the kinks (omega_p, omega_h = 1, 2)."""
    pts = [0.5 * wp_, wp_, 2 * wp_] + ([np.sqrt(G / depth), 2 * np.sqrt(G / depth)] if depth else [])
    hi = 40 * max(pts)
    pts = sorted(p for p in pts if p < hi)
    a = integrate.quad(f, 0.0, hi, points=pts, limit=400, epsabs=0.0, epsrel=1e-12)[0]
    return a + integrate.quad(f, hi, np.inf, limit=200, epsabs=0.0, epsrel=1e-12)[0]


def test_jonswap_hs_tp_normalisation_is_exact(rng):
    """4 sqrt(m0) = Hs to 1e-6 (the issue's goal; asserted to 1e-9) for random gamma in the allowed
    [1, 20], deep and finite depth: m0 by scipy's adaptive quad (independent of the package's
    Gauss-Legendre panels) of the float64 formula with the package's N. quad converges to ~1e-12
    (measured agreement 3e-15 over 200 cases), so 1e-9 has a wide margin."""
    for _ in range(8):
        gamma, tp, hs = rng.uniform(1.0, 20.0), rng.uniform(3.0, 16.0), rng.uniform(0.3, 8.0)
        depth = None if rng.random() < 0.4 else float(10 ** rng.uniform(0.0, 2.5))
        s = Spectrum("jonswap", hs=hs, tp=tp, gamma=gamma, depth=depth, spreading="cos2s")
        m0 = quad_m0(lambda w: float(hs_tp_ref(w, hs, tp, gamma, depth, s.hs_norm)), 2 * np.pi / tp, depth)
        assert 4 * np.sqrt(m0) == pytest.approx(hs, rel=1e-9), (gamma, tp, depth)
        assert s.significant_height == pytest.approx(hs, rel=1e-12)


@pytest.mark.parametrize("gamma,ratio", [(3.3, 1.00121), (10.0, 0.96478), (20.0, 0.78002)])
def test_jonswap_old_approximation_was_off(gamma, ratio):
    """The normalisation 1 - 0.287 ln gamma gives Hs x ``ratio`` (issue: point values 2.4e-3 high at
    3.3, Hs 3.5 % low at 10 and 22 % low at 20); the exact N differs from it by that much."""
    s = Spectrum("jonswap", hs=1.0, tp=8.0, gamma=gamma, spreading="cos2s")
    assert np.sqrt((1 - 0.287 * np.log(gamma)) / s.hs_norm) == pytest.approx(ratio, abs=2e-5)


@pytest.mark.parametrize("kind", ["pierson_moskowitz", "jonswap"])
def test_hs_tp_forms_give_hs_on_device(rng, kind):
    """The device's float32 S(omega) equals the float64 formula to rtol 2e-5 (exp(-5/4 (omega_p/omega)^4)
    multiplies the float32 rounding of omega_p/omega by 5 (omega_p/omega)^4: 20 x 6e-8 at omega_p/2,
    measured <= 1.1e-5 where S > 1e-7 max) and integrates (Simpson, 0.2..60 omega_p, tail beyond
    < 1e-7 of m0) to Hs within 1e-5 (measured <= 7e-7)."""
    hs, tp, gamma = rng.uniform(0.5, 6), rng.uniform(4, 14), rng.uniform(1.0, 20.0)
    depth = None if rng.random() < 0.5 else rng.uniform(3.0, 40.0)
    s = Spectrum(kind, hs=hs, tp=tp, gamma=gamma, depth=depth, spreading="cos2s")
    w = np.linspace(0.2, 60.0, 200001) * 2 * np.pi / tp
    got = evaluate(s, "omega", w).astype(np.float64)
    ref = hs_tp_ref(w, hs, tp, gamma if kind == "jonswap" else 1.0, depth, s.hs_norm)
    np.testing.assert_allclose(got, ref, rtol=2e-5, atol=1e-7 * ref.max())
    assert 4 * np.sqrt(integrate.simpson(got, x=w)) == pytest.approx(hs, rel=1e-5)


def test_m0_of_every_form(rng):
    """Spectrum.m0 (float64) vs closed forms and quad: PM wind form alpha g^2 / (4 beta omega_0^4);
    JONSWAP fetch form by quad of the float64 formula; Phillips pi A L^2 / 2 (l = 0) and
    pi A L^2 sqrt(b) K_1(2 sqrt(b)), b = (l / L)^2; swell adds Hs_swell^2 / 16."""
    from scipy.special import k1

    u = rng.uniform(5, 20)
    pm = Spectrum("pierson_moskowitz", wind_speed=u, spreading="cos2s")
    assert pm.m0() == pytest.approx(0.0081 * G**2 / (4 * 0.74 * (G / u) ** 4), rel=1e-10)
    fetch, depth = rng.uniform(2e4, 5e5), rng.uniform(5.0, 50.0)
    js = Spectrum("jonswap", wind_speed=u, fetch=fetch, depth=depth, spreading="cos2s")

    def f(w):
        v, _ = jonswap_ref(np.array([w]), u, fetch)
        wh = w * np.sqrt(depth / G)
        return float(v[0]) * (0.5 * wh**2 if wh <= 1 else (1 - 0.5 * (2 - wh) ** 2 if wh < 2 else 1.0))

    assert js.m0() == pytest.approx(quad_m0(f, js.omega_p, depth), rel=1e-8)
    big_l = u * u / G
    assert Spectrum("phillips", wind_speed=u, amplitude=2e-4).m0() == pytest.approx(np.pi * 2e-4 * big_l**2 / 2,
                                                                                    rel=1e-10)
    cut = rng.uniform(0.05, 2.0) * big_l
    b = (cut / big_l) ** 2
    ph = Spectrum("phillips", wind_speed=u, amplitude=2e-4, cutoff=cut)
    assert ph.m0() == pytest.approx(np.pi * 2e-4 * big_l**2 * np.sqrt(b) * k1(2 * np.sqrt(b)), rel=1e-9)
    sw = Spectrum("pierson_moskowitz", wind_speed=u, spreading="cos2s", swell=Swell(hs=1.3, tp=11.0))
    assert sw.m0() == pytest.approx(pm.m0() + 1.3**2 / 16, rel=1e-12)


def test_swell_lobe_is_normalised(rng):
    """The swell lobe alone (a weak wind sea beside it) integrates over k to Hs_swell^2 / 16, at
    finite depth too: polar Simpson of the float32 S(k), 5e-3 as in the m0-conservation test."""
    depth = None if rng.random() < 0.5 else rng.uniform(8.0, 40.0)
    hs, tp = rng.uniform(0.5, 3.0), rng.uniform(8.0, 16.0)
    base = Spectrum("jonswap", wind_speed=3.0, fetch=2e3, spreading="cos2s", depth=depth)
    s = Spectrum("jonswap", wind_speed=3.0, fetch=2e3, spreading="cos2s", depth=depth,
                 swell=Swell(hs=hs, tp=tp, direction=rng.uniform(0, 360), spread_s=rng.uniform(4, 60)))
    k = np.geomspace(1e-3, 3.0, 2500)
    th = np.linspace(-np.pi, np.pi, 721)
    kk, tt = np.meshgrid(k, th, indexing="ij")
    kv = np.stack([kk * np.cos(tt), kk * np.sin(tt)], -1).reshape(-1, 2)
    diff = (evaluate(s, "k", kv).astype(np.float64) - evaluate(base, "k", kv)).reshape(kk.shape)
    m0 = integrate.simpson(integrate.simpson(diff * kk, x=th, axis=1), x=k)
    assert 4 * np.sqrt(m0) == pytest.approx(hs, rel=5e-3)


def test_hs_tp_with_hasselmann_derives_the_wind(rng):
    """Spectrum("jonswap", hs=, tp=) with the default Hasselmann spreading: the wind in mu is the
    equivalent U_10 of the JONSWAP fetch laws (a fetch-form sea gives back its own wind to float64
    rounding), fully developed (U omega_p / g = 0.74) for older seas; an explicit wind is kept; a
    derived wind is not written to the attributes."""
    u = rng.uniform(6, 20)
    fetch = rng.uniform(100.0, 2e4) * u * u / G  # dimensionless fetch below full development (~2.7e4)
    src = Spectrum("jonswap", wind_speed=u, fetch=fetch)
    assert src.alpha > 0.0081
    s = Spectrum("jonswap", hs=src.significant_height, tp=2 * np.pi / src.omega_p)
    assert s.spreading == "hasselmann" and s.wind_from_hs_tp
    assert s.wind_speed == pytest.approx(u, rel=1e-9)
    assert "wind_speed" not in s.to_attributes()
    old = Spectrum("jonswap", hs=1.0, tp=12.0)  # far flatter than fully developed
    assert old.wind_speed * old.omega_p / G == pytest.approx(22 * (0.0081 / 0.076) ** (1 / 0.66), rel=1e-12)
    assert Spectrum("jonswap", hs=2.0, tp=8.0, wind_speed=7.5).wind_speed == 7.5
    # the spreading evaluated on the device uses that wind
    r = rng.uniform(1.1, 2.5)
    mu = -2.33 - 1.45 * (s.wind_speed * s.omega_p / G - 1.17)
    s_exp = 9.77 * r**mu
    q = 2 ** (2 * s_exp - 1) / np.pi * math.exp(2 * math.lgamma(s_exp + 1) - math.lgamma(2 * s_exp + 1))
    assert evaluate(s, "spreading", [0.0], omega=r * s.omega_p)[0] == pytest.approx(q, rel=1e-4)
    pm = Spectrum("pierson_moskowitz", hs=3.0, tp=9.0)  # PM's Hs/Tp form too
    assert pm.wind_from_hs_tp and pm.wind_speed > 0


def test_tma_factor():
    h = 5.0
    deep = Spectrum("pierson_moskowitz", wind_speed=10.0, spreading="cos2s")
    shallow = Spectrum("pierson_moskowitz", wind_speed=10.0, spreading="cos2s", depth=h)
    w = np.array([0.5, 1.0, 1.5, 2.0, 3.0]) * np.sqrt(G / h)  # omega_h = 0.5, 1, 1.5, 2, 3
    phi = np.array([0.125, 0.5, 0.875, 1.0, 1.0])
    np.testing.assert_allclose(evaluate(shallow, "omega", w) / evaluate(deep, "omega", w), phi, rtol=1e-5)


@pytest.mark.parametrize("spreading", ["cos2s", "hasselmann", "phillips"])
def test_spreading_integrates_to_one(rng, spreading):
    theta = np.linspace(-np.pi, np.pi, 20001)
    for _ in range(3):
        s = Spectrum("jonswap", wind_speed=10.0, spreading=spreading, spread_s=rng.uniform(0.5, 60))
        omega = s.omega_p * rng.uniform(0.6, 3.0)
        d = evaluate(s, "spreading", theta, omega=omega).astype(np.float64)
        assert integrate.simpson(d, x=theta) == pytest.approx(1.0, abs=2e-4)
        assert d[len(theta) // 2] == d.max()  # peaked along the wind


def test_cos2s_normalization_matches_gamma_function(rng):
    s_val = rng.uniform(0.5, 80)
    s = Spectrum("jonswap", spreading="cos2s", spread_s=s_val)
    q = 2 ** (2 * s_val - 1) / np.pi * math.exp(2 * math.lgamma(s_val + 1) - math.lgamma(2 * s_val + 1))
    assert evaluate(s, "spreading", [0.0])[0] == pytest.approx(q, rel=2e-5)


def test_hasselmann_exponent():
    s = Spectrum("jonswap", wind_speed=12.0, fetch=2e5, spreading="hasselmann")
    wp_ = s.omega_p
    mu = -2.33 - 1.45 * (12.0 * wp_ / G - 1.17)
    for r in (0.7, 1.0, 1.6):
        s_exp = 6.97 * r**4.06 if r <= 1 else 9.77 * r**mu
        q = 2 ** (2 * s_exp - 1) / np.pi * math.exp(2 * math.lgamma(s_exp + 1) - math.lgamma(2 * s_exp + 1))
        assert evaluate(s, "spreading", [0.0], omega=r * wp_)[0] == pytest.approx(q, rel=1e-4)


def test_dispersion_limits(rng):
    import warp as wp

    from warpwater.waves.spectrum import eval_dispersion

    h = rng.uniform(2, 50)
    k = np.array([1e-3 / h, 0.01 / h, 1.0 / h, 30.0 / h])
    om, dom = wp.zeros(4, dtype=float), wp.zeros(4, dtype=float)
    wp.launch(eval_dispersion, 4, inputs=[wp.array(k, dtype=float), h, G, om, dom])
    om, dom = om.numpy(), dom.numpy()
    np.testing.assert_allclose(om, np.sqrt(G * k * np.tanh(k * h)), rtol=1e-5)
    assert om[0] == pytest.approx(k[0] * np.sqrt(G * h), rel=1e-5)  # shallow: c = sqrt(g h)
    assert om[3] == pytest.approx(np.sqrt(G * k[3]), rel=1e-5)  # deep
    assert dom[0] == pytest.approx(np.sqrt(G * h), rel=1e-4)  # shallow group speed = phase speed
    assert dom[3] == pytest.approx(0.5 * np.sqrt(G / k[3]), rel=1e-4)  # deep group speed = c / 2
    kk = np.array([0.5 / h, 2.0 / h])
    f = lambda q: np.sqrt(G * q * np.tanh(q * h))
    om2, dom2 = wp.zeros(2, dtype=float), wp.zeros(2, dtype=float)
    wp.launch(eval_dispersion, 2, inputs=[wp.array(kk, dtype=float), h, G, om2, dom2])
    np.testing.assert_allclose(dom2.numpy(), (f(kk * (1 + 1e-6)) - f(kk * (1 - 1e-6))) / (2e-6 * kk), rtol=1e-4)


@pytest.mark.parametrize("depth", [None, 8.0])
def test_wavenumber_spectrum_conserves_m0(depth):
    """integral S(k) d^2k = integral S(omega) d omega: checks the (d omega / d k) / k Jacobian."""
    s = Spectrum("jonswap", wind_speed=10.0, fetch=1e5, spreading="hasselmann", depth=depth, direction=30.0)
    k = np.geomspace(0.005, 2.0, 1500)
    th = np.linspace(-np.pi, np.pi, 241)
    kk, tt = np.meshgrid(k, th, indexing="ij")
    kv = np.stack([kk * np.cos(tt), kk * np.sin(tt)], -1).reshape(-1, 2)
    sk = evaluate(s, "k", kv).astype(np.float64).reshape(kk.shape)
    m0_k = integrate.simpson(integrate.simpson(sk * kk, x=th, axis=1), x=k)
    om = np.linspace(0.05, 8.0, 20001)
    m0_w = integrate.simpson(evaluate(s, "omega", om).astype(np.float64), x=om)
    assert m0_k == pytest.approx(m0_w, rel=5e-3)


def test_phillips_matches_tessendorf(rng):
    u, a, l = rng.uniform(5, 20), 3e-4, 0.1
    s = Spectrum("phillips", wind_speed=u, amplitude=a, cutoff=l, spreading="phillips", direction=0.0)
    kv = rng.uniform(-1.0, 1.0, (64, 2))
    k = np.linalg.norm(kv, axis=1)
    big_l = u * u / G
    ref = a * np.exp(-1 / (k * big_l) ** 2) / k**4 * (kv[:, 0] / k) ** 2 * np.exp(-(k**2) * l**2)
    np.testing.assert_allclose(evaluate(s, "k", kv), ref, rtol=2e-4, atol=1e-12 * ref.max())


def test_swell_adds_energy_in_its_direction():
    base = Spectrum("jonswap", wind_speed=8.0, fetch=5e4, spreading="cos2s", spread_s=4.0, direction=0.0)
    swell = Spectrum("jonswap", wind_speed=8.0, fetch=5e4, spreading="cos2s", spread_s=4.0, direction=0.0,
                     swell=Swell(hs=1.5, tp=12.0, direction=90.0))
    k = (2 * np.pi / 12.0) ** 2 / G
    along = np.array([[0.0, k]])
    assert evaluate(swell, "k", along)[0] > 10 * evaluate(base, "k", along)[0]


@pytest.mark.parametrize("kw,match", [
    ({"kind": "tessendorf"}, "kind"), ({"spreading": "gauss"}, "spreading"), ({"wind_speed": 0.0}, "wind_speed"),
    ({"fetch": -1.0}, "fetch"), ({"depth": -3.0}, "depth"), ({"depth": 0.0}, "depth"), ({"hs": 2.0}, "tp"),
    ({"gamma": 0.5}, "gamma"), ({"wind_speed": float("nan")}, "wind_speed"), ({"spread_s": 0.0}, "spread_s"),
])
def test_bad_spectrum_input(kw, match):
    with pytest.raises(WarpwaterError, match=match):
        Spectrum(**kw)
    with pytest.raises(WarpwaterError, match="swell.tp"):
        Swell(hs=1.0, tp=0.0)

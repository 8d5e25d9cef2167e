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


@pytest.mark.parametrize("kind,tol", [("pierson_moskowitz", 2e-3), ("jonswap", 0.03)])
def test_hs_tp_forms_give_hs(rng, kind, tol):
    """PM(Hs, Tp) integrates to Hs^2/16 exactly; JONSWAP's (1 - 0.287 ln gamma) normalisation to ~1-3 %."""
    hs, tp = rng.uniform(0.5, 6), rng.uniform(4, 14)
    s = Spectrum(kind, wind_speed=None, hs=hs, tp=tp, spreading="cos2s")
    w = np.linspace(0.25, 15.0, 40001) * 2 * np.pi / tp
    m0 = integrate.simpson(evaluate(s, "omega", w).astype(np.float64), x=w)
    assert 4 * np.sqrt(m0) == pytest.approx(hs, rel=tol)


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

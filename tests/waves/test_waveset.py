"""Wave-set generators and parameter validation."""

import numpy as np
import pytest
from scipy import integrate

from warpwater import GRAVITY, WarpwaterError
from warpwater.waves import GerstnerWaves, SineWaves, WaveSet, fbm_waves, pierson_moskowitz, wind_waves
from warpwater.waves.waveset import pierson_moskowitz_m0


def test_wind_waves_dispersion_and_energy(rng):
    u = rng.uniform(4.0, 20.0)
    ws = wind_waves(wind_speed=u, direction=30.0, spread=25.0, count=64, seed=int(rng.integers(1 << 30)))
    # deep-water dispersion omega^2 = g k for every wave, speed = omega / k
    np.testing.assert_allclose(ws.angular_frequency**2, GRAVITY * ws.wavenumber, rtol=1e-12)
    # variance sum A^2/2 matches the PM integral over the sampled band (midpoint rule, 64 bins: < 1%)
    omega_p = 0.877 * GRAVITY / u
    band_m0, _ = integrate.quad(pierson_moskowitz, 0.7 * omega_p, 3.0 * omega_p, args=(u,))
    assert np.sum(ws.amplitude**2 / 2) == pytest.approx(band_m0, rel=1e-2)
    # the band holds most of the spectrum's energy
    assert band_m0 / pierson_moskowitz_m0(u) > 0.9
    angles = np.degrees(np.arctan2(ws.direction[:, 1], ws.direction[:, 0]))
    assert np.all(np.abs(angles - 30.0) <= 25.0 + 1e-9)
    # seeded: the same inputs give the same sea
    again = wind_waves(wind_speed=u, direction=30.0, spread=25.0, count=64, seed=0)
    assert np.array_equal(again.phase, wind_waves(wind_speed=u, direction=30.0, spread=25.0, count=64, seed=0).phase)


def test_pm_closed_form_m0():
    u = 10.0
    m0, _ = integrate.quad(pierson_moskowitz, 1e-3, 50.0, args=(u,))
    assert m0 == pytest.approx(pierson_moskowitz_m0(u), rel=1e-6)
    # Hs = 4 sqrt(m0) ~ 0.21 U^2 / g for a fully developed sea
    assert 4 * np.sqrt(m0) == pytest.approx(0.21 * u**2 / GRAVITY, rel=0.03)


def test_wind_waves_gerstner_steepness():
    ws = wind_waves(wind_speed=9.0, count=12, steepness=0.7)
    share = 0.7 / 12
    # each wave contributes steepness / N unless its Q_i would exceed 1 (circular orbits)
    np.testing.assert_allclose(ws.steepness * ws.wavenumber * ws.amplitude,
                               np.minimum(share, ws.wavenumber * ws.amplitude))
    assert np.all(ws.steepness <= 1.0) and GerstnerWaves.fold_measure(ws) <= 0.7 + 1e-12
    with pytest.raises(WarpwaterError, match="steepness"):
        wind_waves(steepness=1.5)


def test_fbm_gains(rng):
    ga, gf = rng.uniform(0.5, 0.95), rng.uniform(1.05, 2.0)
    ws = fbm_waves(octaves=6, wavelength=30.0, amplitude=0.5, amplitude_gain=ga, frequency_gain=gf)
    np.testing.assert_allclose(ws.amplitude[1:] / ws.amplitude[:-1], ga)
    np.testing.assert_allclose(ws.wavelength[:-1] / ws.wavelength[1:], gf)
    for bad, kw in (("amplitude_gain", {"amplitude_gain": 1.0}), ("frequency_gain", {"frequency_gain": 0.9}),
                    ("octaves", {"octaves": 0})):
        with pytest.raises(WarpwaterError, match=bad):
            fbm_waves(**kw)


@pytest.mark.parametrize("field,value", [
    ("wavelength", [-1.0]), ("wavelength", [0.0]), ("amplitude", [0.0]), ("amplitude", [-0.1]),
    ("wavelength", [np.nan]), ("amplitude", [np.inf]), ("phase", [np.nan]), ("direction", [[0.0, 0.0]]),
])
def test_waveset_bad_input(field, value):
    kw = {"wavelength": [10.0], "amplitude": [0.2], "direction": [0.0]}
    kw[field] = value
    with pytest.raises(WarpwaterError, match=field):
        WaveSet(**kw)


def test_model_bad_input():
    ws = WaveSet(wavelength=[10.0], amplitude=[0.2], direction=[0.0])
    with pytest.raises(WarpwaterError, match="sharpness"):
        SineWaves(ws, sharpness=-1.0)
    with pytest.raises(WarpwaterError, match="warp"):
        SineWaves(ws, warp=float("nan"))
    with pytest.raises(WarpwaterError, match="on_fold"):
        GerstnerWaves(ws, on_fold="ignore")
    with pytest.raises(WarpwaterError, match="wind_speed"):
        wind_waves(wind_speed=0.0)
    with pytest.raises(WarpwaterError, match="rest_xz"):
        SineWaves(ws).evaluate(np.zeros((3, 3)))

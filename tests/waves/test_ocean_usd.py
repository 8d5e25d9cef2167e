"""Spectral ocean through a USD stage: the Hs/Tp form with the default Hasselmann spreading and
``match_hs`` survive writing and reading (warpwater:* attributes -> SpectralOcean.from_attributes)."""

import numpy as np
import pytest

pytest.importorskip("pxr")

from warpwater.io import StageWriter, build_water_model, read_scene  # noqa: E402
from warpwater.waves.ocean import SpectralOcean  # noqa: E402
from warpwater.waves.spectrum import Spectrum  # noqa: E402


def test_hs_tp_ocean_with_match_hs_round_trips_through_usd(tmp_path, rng):
    hs, tp = float(rng.uniform(0.5, 4.0)), float(rng.uniform(5.0, 12.0))
    ocean = SpectralOcean(Spectrum("jonswap", hs=hs, tp=tp, direction=float(rng.uniform(0, 360))), resolution=64,
                          patch_sizes=(200.0,), seed=int(rng.integers(1000)), match_hs=True)
    faces = np.array([[0, 2, 1], [0, 3, 2]])
    uv = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    path = tmp_path / "sea.usda"
    w = StageWriter(path)
    w.add_water("/World/Water", faces, uv, ocean.to_attributes(), "spectral")
    w.save()
    text = path.read_text()
    assert "bool warpwater:match_hs = 1" in text and "warpwater:wind_speed" not in text
    (water,) = read_scene(path).water
    again = build_water_model(water)
    assert isinstance(again, SpectralOcean) and again.match_hs
    assert again.spectrum.spreading == "hasselmann" and again.spectrum.wind_from_hs_tp
    assert again.spectrum.wind_speed == ocean.spectrum.wind_speed
    np.testing.assert_array_equal(again.h0.numpy(), ocean.h0.numpy())
    assert 4 * np.sqrt(again.discrete_m0().sum()) == pytest.approx(hs, rel=1e-6)  # float32 h0

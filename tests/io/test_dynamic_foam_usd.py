"""The dynamic layer's foam parameters as warpwater: attributes (foam_threshold, foam_gain,
foam_half_life): a layer authored with them has foam; they round-trip through a USD stage, alone
and as a layer over a spectral ocean; they carry no length, so a centimetre stage passes them
unchanged (while grid_size scales); bad values are refused naming the attribute.

Values are written as double and read back unchanged (float64 both ways: compared exactly)."""

import numpy as np
import pytest

from warpwater import WarpwaterError
from warpwater.waves import LayeredWaves, SpectralOcean, Spectrum
from warpwater.waves.dynamic import DynamicWaves

FACES = np.array([[0, 2, 1], [0, 3, 2]])
UV = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])


def foamy(**foam):
    layer = DynamicWaves(size=48.0, resolution=64, center=(2.0, 1.0), dt=0.025, device="cpu")
    layer.enable_foam(**foam)
    return layer


def write(path, model):
    from warpwater.io import StageWriter

    w = StageWriter(path)
    w.add_water("/World/Water", FACES, UV, model.to_attributes(), model.model_name)
    w.save()


def read(path):
    from warpwater.io import build_water_model, read_scene

    (water,) = read_scene(path).water
    return water, build_water_model(water)


def test_foam_attributes_round_trip():
    m = foamy(threshold=0.15, gain=3.5, half_life=1.25)
    attrs = m.to_attributes()
    assert (attrs["foam_threshold"], attrs["foam_gain"], attrs["foam_half_life"]) == (0.15, 3.5, 1.25)
    again = DynamicWaves.from_attributes(attrs)
    assert again.has_foam and again.to_attributes() == attrs
    assert again.foam.keep == m.foam.keep
    # one foam attribute is enough: the others take enable_foam's defaults
    one = DynamicWaves.from_attributes({"grid_resolution": 64, "foam_half_life": 3.0})
    assert one.has_foam and (one.foam.threshold, one.foam.gain, one.foam.half_life) == (0.2, 5.0, 3.0)
    # no foam attribute, no foam (and none written)
    bare = DynamicWaves.from_attributes({"grid_resolution": 64})
    assert not bare.has_foam and not any(k.startswith("foam") for k in bare.to_attributes())


def test_foam_layer_round_trips_through_a_usd_stage(tmp_path):
    pytest.importorskip("pxr")
    m = foamy(threshold=0.1, gain=2.0, half_life=0.75)
    write(tmp_path / "dyn.usda", m)
    _, again = read(tmp_path / "dyn.usda")
    assert isinstance(again, DynamicWaves) and again.has_foam
    assert again.to_attributes() == m.to_attributes()
    # a layer over a spectral ocean (warpwater:dynamic:foam_*): both layers have foam
    sea = SpectralOcean(Spectrum("jonswap", wind_speed=10.0, fetch=50_000.0), resolution=64, patch_sizes=(64.0,),
                        device="cpu")
    write(tmp_path / "layered.usda", LayeredWaves([sea, m]))
    _, stack = read(tmp_path / "layered.usda")
    assert [type(x) for x in stack.layers] == [SpectralOcean, DynamicWaves]
    assert all(x.has_foam for x in stack.layers)
    assert stack.layers[1].to_attributes() == m.to_attributes()


def test_foam_attributes_carry_no_length(tmp_path):
    """On a centimetre stage grid_size and grid_center scale by 0.01; a slope, a rate [1/s] and a
    half-life [s] do not."""
    pytest.importorskip("pxr")
    from pxr import Usd, UsdGeom

    m = foamy(threshold=0.1, gain=2.0, half_life=0.75)
    path = tmp_path / "cm.usda"
    write(path, m)
    stage = Usd.Stage.Open(str(path))
    UsdGeom.SetStageMetersPerUnit(stage, 0.01)
    stage.GetRootLayer().Save()
    water, again = read(path)
    a = again.to_attributes()
    assert a["grid_size"] == pytest.approx(0.48, rel=1e-12)
    assert (a["foam_threshold"], a["foam_gain"], a["foam_half_life"]) == (0.1, 2.0, 0.75)


@pytest.mark.parametrize("name,value", [("foam_threshold", -0.1), ("foam_threshold", float("nan")),
                                        ("foam_gain", 0.0), ("foam_gain", float("inf")), ("foam_half_life", 0.0),
                                        ("foam_half_life", -2.0), ("foam_half_life", (1.0, 2.0))])
def test_bad_foam_attributes_are_named(name, value):
    with pytest.raises(WarpwaterError, match=name):
        DynamicWaves.from_attributes({"grid_resolution": 64, name: value})


def test_bad_foam_attribute_on_a_stage_is_named(tmp_path):
    pytest.importorskip("pxr")
    m = foamy()
    attrs = m.to_attributes()
    attrs["foam_gain"] = -1.0
    from warpwater.io import StageWriter

    w = StageWriter(tmp_path / "bad.usda")
    w.add_water("/World/Water", FACES, UV, attrs, "dynamic")
    w.save()
    with pytest.raises(WarpwaterError, match="foam_gain"):
        read(tmp_path / "bad.usda")
    with pytest.raises(WarpwaterError, match="foam_halflife"):  # a typo: refused, the accepted names listed
        DynamicWaves.from_attributes({"grid_resolution": 64, "foam_halflife": 1.0})

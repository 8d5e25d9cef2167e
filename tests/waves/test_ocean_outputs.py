"""Output-driven ocean update: only the channels of the required outputs are evolved,
transformed and packed, and what is computed equals the full update's maps bit for bit."""

import itertools

import numpy as np
import pytest

from warpwater.cpu_threads import bands, set_cpu_threads
from warpwater.waves import WAVE_OUTPUTS, SpectralOcean, Spectrum
from warpwater.waves.ocean_step import CHANNELS_OF, channel_mask, channel_runs

MAPS = {"displacement": ("displacement",), "normal": ("ddx", "ddz"), "velocity": ("velocity",), "foam": ("foam",)}


def ocean(seed, **kw):
    kw.setdefault("patch_sizes", (150.0, 23.0))
    kw.setdefault("resolution", 64)
    kw.setdefault("choppiness", 0.9)
    return SpectralOcean(Spectrum("jonswap", wind_speed=13.0, fetch=80_000.0),
                         seed=seed, foam_threshold=0.95, **kw)


def maps(o):
    p = o.params("cpu")
    return {name: getattr(p, name).numpy().copy() for names in MAPS.values() for name in names}


def subsets():
    return [set(c) for k in range(1, len(WAVE_OUTPUTS) + 1) for c in itertools.combinations(WAVE_OUTPUTS, k)]


def test_channel_sets():
    assert channel_runs(channel_mask(["displacement"])) == [(0, 2)]
    assert channel_runs(channel_mask(["displacement", "foam"])) == [(0, 3)]
    assert channel_runs(channel_mask(["displacement", "normal", "foam"])) == [(0, 4)]
    assert channel_runs(channel_mask(["displacement", "velocity"])) == [(0, 2), (4, 2)]
    assert channel_runs(channel_mask(WAVE_OUTPUTS)) == [(0, 6)]
    assert channel_runs(0) == []


@pytest.mark.parametrize("required", subsets(), ids=lambda s: "+".join(sorted(s)))
def test_reduced_update_equals_full(required, rng):
    """Over frames 0.4 s apart (foam decays and accumulates), then a repeated time: the required
    maps equal the full ocean's exactly, the others keep their values of construction (t = 0)."""
    seed = int(rng.integers(1000))
    t0 = float(rng.uniform(0, 50))
    print("seed", seed, "t0", t0)
    full, part = ocean(seed), ocean(seed).require(required)
    assert part.required_outputs == required and full.required_outputs == set(WAVE_OUTPUTS)
    at_zero = maps(part)
    for t in (t0, t0 + 0.4, t0 + 0.8, t0 + 0.8, t0 + 2.0):
        full.update(t)
        part.update(t)
        got, ref = maps(part), maps(full)
        for out, names in MAPS.items():
            for name in names:
                if out in required:
                    np.testing.assert_array_equal(got[name], ref[name], err_msg=name)
                else:  # not recomputed
                    np.testing.assert_array_equal(got[name], at_zero[name], err_msg=name)
    channels = sorted({ch for o in required for ch in CHANNELS_OF[o]})
    assert list(part.last_channels) == channels and list(full.last_channels) == list(range(6))
    assert any(not np.array_equal(ref[n], at_zero[n]) for n in ref)  # the sea moved


def test_displacement_only_runs_two_of_six_channels():
    o = ocean(5).require("displacement")
    o.update(1.0)
    assert o.last_channels == (0, 1)
    assert set(o._ffts) >= {2}
    assert o._ffts[2].batch == 2 * len(o.patch_sizes)


def test_requirement_added_at_the_same_time_is_computed(rng):
    """A consumer that requires more after an update at t gets its outputs at that same t (only
    the missing channels run), equal to the full computation."""
    seed = int(rng.integers(1000))
    full, part = ocean(seed), ocean(seed).require("displacement")
    full.update(3.0)
    part.update(3.0)
    part.require(["velocity", "foam"])
    part.update(3.0)
    assert part.last_channels == (1, 2, 4, 5)
    got, ref = maps(part), maps(full)
    for name in ("displacement", "velocity", "foam"):
        np.testing.assert_array_equal(got[name], ref[name], err_msg=name)


def test_foam_decays_from_its_last_update(rng):
    """Foam required late decays from the last update that computed it (construction, t = 0):
    the same as an ocean that computed foam at t = 0 and then at t."""
    seed = int(rng.integers(1000))
    late = ocean(seed).require("displacement")
    late.update(1.0)
    late.update(2.0)
    late.require("foam")
    late.update(3.0)
    ref = ocean(seed).require(["displacement", "foam"])
    ref.update(3.0)
    np.testing.assert_array_equal(maps(late)["foam"], maps(ref)["foam"])


def test_threaded_update_equals_one_thread(rng):
    """The ocean step's banded CPU kernels on 2 threads give the one-thread maps bit for bit
    (128^2 texels: 2 bands of the rows)."""
    assert len(bands(128, 2, 128)) == 2
    seed = int(rng.integers(1000))
    t = float(rng.uniform(0, 100))
    out = []
    try:
        for threads in (1, 2):
            set_cpu_threads(threads)
            o = ocean(seed, patch_sizes=(150.0,), resolution=128)
            o.update(t)
            o.update(t + 0.5)
            out.append(maps(o))
    finally:
        set_cpu_threads(None)
    for name in out[0]:
        np.testing.assert_array_equal(out[1][name], out[0][name], err_msg=name)


def test_folded_fraction_at_the_last_update_whatever_was_required(rng):
    """folded_fraction is the fraction at the last update's time, also where that update did
    not need the Jacobian (it is transformed then; the maps stay as they were)."""
    seed = int(rng.integers(1000))
    kw = dict(patch_sizes=(60.0,), choppiness=4.0)
    full, part = ocean(seed, **kw), ocean(seed, **kw).require("displacement")
    for t in (1.0, 7.5):
        full.update(t)
        part.update(t)
    before = maps(part)
    np.testing.assert_array_equal(part.folded_fraction, full.folded_fraction)
    assert full.folded_fraction[0] > 0  # choppy enough to fold somewhere
    after = maps(part)
    for name in before:
        np.testing.assert_array_equal(after[name], before[name])

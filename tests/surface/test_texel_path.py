"""The texel-aligned fast path: a grid whose vertices sit on the FFT texels reads the maps
directly, giving the bilinear path's values (exactly where the float32 texel coordinates are
whole numbers, within their round-off otherwise)."""

import numpy as np
import pytest

from warpwater.cpu_threads import bands, set_cpu_threads
from warpwater.surface import WaterSurface
from warpwater.waves import SineWaves, SpectralOcean, Spectrum, WaveSet
from warpwater.waves.ocean_maps import texel_alignment

U = 2.0**-24  # float32 unit round-off


def ocean(seed, patches, n=64):
    return SpectralOcean(Spectrum("jonswap", wind_speed=12.0, fetch=60_000.0), resolution=n, patch_sizes=patches,
                         choppiness=0.9, seed=seed, foam_threshold=0.95)


def pair(seed, patches, n=64, **kw):
    fast = WaterSurface(ocean(seed, patches, n), device="cpu", **kw)
    slow = WaterSurface(ocean(seed, patches, n), device="cpu", texel_reads=False, **kw)
    return fast, slow


OUTS = ("points", "normals", "velocities", "foam")


def test_alignment_per_cascade():
    # L = 64 on 64 texels: 1 m texels; L = 16: 4 texels a metre; L = 17 does not align
    assert texel_alignment((64.0, 16.0, 17.0), 64, (-32.0, -16.0), (1.0, 1.0)) == [
        ((-32, -16), (1, 1)), ((-128, -64), (4, 4)), None]
    assert texel_alignment((64.0,), 64, (-32.0, -16.0), (0.5, 1.0)) == [None]  # finer than the texels
    assert texel_alignment((64.0,), 64, (-31.5, -16.0), (1.0, 1.0)) == [None]  # between texels
    assert texel_alignment((64.0,), 64, (-32.0, -16.0), (2.0, 3.0)) == [((-32, -16), (2, 3))]


@pytest.mark.parametrize("patches,aligned", [((64.0, 16.0), [1, 1]), ((64.0, 17.0), [1, 0])])
def test_exact_grid_equals_bilinear_exactly(patches, aligned, rng):
    """Dyadic sizes: every float32 texel coordinate is a whole number, bilinear weights are 0 and
    the taps return the texel itself, so both paths agree exactly (cascade 17 m: bilinear in both)."""
    seed = int(rng.integers(1000))
    fast, slow = pair(seed, patches, size=(64.0, 32.0), resolution=(65, 33), center=(0.0, 0.0))
    assert fast.texel_aligned and not slow.texel_aligned and slow.texel_grid is None
    assert list(fast.texel_grid.aligned.numpy()) == aligned
    for t in (0.3, 0.7, 1.9):
        fast.update(t)
        slow.update(t)
        for name in OUTS:
            np.testing.assert_array_equal(getattr(fast, name).numpy(), getattr(slow, name).numpy(), err_msg=name)
    assert np.abs(fast.points.numpy()[:, 1]).max() > 0.05 and fast.foam.numpy().max() > 0.0


def test_translated_reduced_grid_equals_bilinear_exactly(rng):
    """A prim translated by whole texels and a surface that computes only points and foam."""
    seed = int(rng.integers(1000))
    m = np.eye(4)
    m[3, :3] = (-7.0, 2.5, 12.0)
    fast, slow = pair(seed, (64.0,), size=(32.0, 48.0), resolution=(17, 25), center=(1.0, -2.0), local_to_world=m,
                      outputs=("points", "foam"))
    assert fast.texel_aligned and fast.texel_grid.stride.numpy().tolist() == [[2, 2]]
    fast.update(2.5)
    slow.update(2.5)
    for name in ("points", "foam"):
        np.testing.assert_array_equal(getattr(fast, name).numpy(), getattr(slow, name).numpy(), err_msg=name)


def test_rounded_grid_matches_bilinear_to_round_off(rng):
    """L = 100.3 m on 64 texels, the grid on them: neither the rest points (x = o + i L / N) nor
    N / L are float32 numbers, so the bilinear path's texel coordinate u = x (N / L) is off a
    whole number by delta <= 5 u_32 |u| (2 roundings of x, 2 of the scale, 1 of the product) and
    its taps add delta |a(k +- 1) - a(k)|; the fast path reads a(k). Within that bound (+ 4 u_32
    of the values for the sums)."""
    seed = int(rng.integers(1000))
    L = 100.3
    fast, slow = pair(seed, (L,), size=(L, L / 2), resolution=(65, 33), center=(0.0, 0.0),
                      outputs=("points", "velocities", "foam"))
    assert fast.texel_aligned
    fast.update(4.0)
    slow.update(4.0)
    p = fast.model.params("cpu")
    delta = 5 * U * 32.0  # |u| <= (L / 2) N / L = 32
    for name, field in (("points", p.displacement), ("velocities", p.velocity), ("foam", p.foam)):
        a = field.numpy()[0]
        step = max(np.abs(np.diff(a, axis=0, append=a[:1])).max(), np.abs(np.diff(a, axis=1, append=a[:, :1])).max())
        got, ref = getattr(fast, name).numpy(), getattr(slow, name).numpy()
        scale = np.abs(ref).max()
        bound = delta * step + 4 * U * scale
        err = np.abs(got - ref).max()
        print(name, "err", err, "bound", bound)
        assert err <= bound, name
        assert err > 0  # the paths do differ here: the bound is what is tested


def test_not_aligned_where_the_grid_is_not():
    o = ocean(1, (64.0,))
    assert not WaterSurface(o, size=(64.0, 64.0), resolution=(100, 65), device="cpu").texel_aligned  # 0.646 m
    rot = np.eye(4)
    rot[:3, :3] = [[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]]
    assert not WaterSurface(o, size=(64.0, 64.0), resolution=(65, 65), local_to_world=rot,
                            device="cpu").texel_aligned  # rotated: not along the texel axes
    sines = SineWaves(WaveSet(wavelength=[5.0], amplitude=[0.1], direction=[0.0]))
    assert not WaterSurface(sines, size=(64.0, 64.0), resolution=(65, 65), device="cpu").texel_aligned


def test_threaded_surface_equals_one_thread(rng):
    """The banded surface kernels (bilinear and texel paths) on 2 threads equal one thread exactly."""
    assert len(bands(129 * 129, 2)) == 2
    seed = int(rng.integers(1000))
    out = {}
    try:
        for threads in (1, 2):
            set_cpu_threads(threads)
            for reads in (True, False):
                s = WaterSurface(ocean(seed, (128.0, 21.0), 128), size=(128.0, 128.0), resolution=(129, 129),
                                 device="cpu", texel_reads=reads)
                s.update(1.25)
                out[threads, reads] = [getattr(s, n).numpy() for n in OUTS]
    finally:
        set_cpu_threads(None)
    for reads in (True, False):
        for name, a, b in zip(OUTS, out[1, reads], out[2, reads]):
            np.testing.assert_array_equal(b, a, err_msg=f"{name} texel_reads={reads}")


def _sines():
    return SineWaves(WaveSet(wavelength=[7.0, 3.1], amplitude=[0.1, 0.03], direction=[15.0, 80.0]))


def _gerstner():
    from warpwater.waves import GerstnerWaves

    return GerstnerWaves(WaveSet(wavelength=[21.0], amplitude=[0.2], direction=[-30.0], steepness=[0.5]))


@pytest.mark.parametrize("order", ["ocean_sines", "sines_ocean", "gerstner_ocean_sines"])
def test_layered_grid_equals_bilinear_exactly(order, rng):
    """A layered model reads its ocean layer's texels directly and samples the other layers as
    ever: the sum equals the all-bilinear surface exactly (foam from the ocean layer, wherever it
    is in the stack)."""
    from warpwater.waves import LayeredWaves

    seed = int(rng.integers(1000))

    def model():
        parts = {"ocean": ocean(seed, (64.0, 16.0)), "sines": _sines(), "gerstner": _gerstner()}
        return LayeredWaves([parts[k] for k in order.split("_")])

    kw = dict(size=(64.0, 32.0), resolution=(65, 33), center=(0.0, 0.0), device="cpu")
    fast, slow = WaterSurface(model(), **kw), WaterSurface(model(), texel_reads=False, **kw)
    assert fast.texel_aligned and not slow.texel_aligned
    for t in (0.4, 1.1):
        fast.update(t)
        slow.update(t)
        for name in OUTS:
            np.testing.assert_array_equal(getattr(fast, name).numpy(), getattr(slow, name).numpy(), err_msg=name)
    assert fast.foam.numpy().max() > 0.0
    misaligned = WaterSurface(model(), size=(64.0, 32.0), resolution=(60, 33), device="cpu")
    assert not misaligned.texel_aligned

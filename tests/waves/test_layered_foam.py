"""Foam of layered models (warpwater/waves/layered_foam.py): the layers' coverages combine as
independent coverages, f = 1 - prod_i (1 - f_i), on the point path (foam_at) and on a surface's
texel path (foam_on_grid); a stack with one foam layer gives that layer's foam bit for bit.

Tolerance: each combining step rounds 1 - f, a product and a sum in float32 (u = 2^-24), so m
foam layers differ from the float64 combination of their own float32 samples by at most
3 (m - 1) u f (module docstring); the tests allow 4 (m - 1) u f + 1e-30 (the O(u^2) terms).
"""

import numpy as np
import pytest
import warp as wp

from warpwater import WarpwaterError
from warpwater.surface import WaterSurface
from warpwater.waves import FlatWater, LayeredWaves, SineWaves, SpectralOcean, Spectrum
from warpwater.waves.dynamic import DynamicWaves

U = 2.0**-24


def ocean(seed):
    o = SpectralOcean(Spectrum("jonswap", wind_speed=12.0, fetch=50_000.0), resolution=64, patch_sizes=(64.0,),
                      choppiness=1.0, seed=seed, foam_threshold=0.9, device="cpu")
    for t in (0.5, 1.0, 1.5):
        o.update(t)
    return o


def foamy_layer(rng, n=64, size=48.0):
    """A dynamic layer whose foam map holds random coverages in [0, 1]."""
    layer = DynamicWaves(size=size, resolution=n, center=(3.0, -2.0), dt=0.05, device="cpu")
    layer.enable_foam()
    layer.foam.map.assign(wp.array(rng.uniform(0.0, 1.0, (n, n)).astype(np.float32), dtype=float, device="cpu"))
    return layer


class PatternFoam(FlatWater):
    """Still water with a foam pattern 0.5 + 0.5 sin(x / 3) cos(z / 5) (float32 on the host): a third
    foam layer for the m-layer fold (no built-in model besides the ocean and the dynamic layer has foam)."""

    model_name = "pattern_foam"
    has_foam = True

    def foam_at(self, rest_xz, out=None):
        xz = rest_xz.numpy().astype(np.float64)
        f = (0.5 + 0.5 * np.sin(xz[:, 0] / 3.0) * np.cos(xz[:, 1] / 5.0)).astype(np.float32)
        if out is None:
            out = wp.empty(len(f), dtype=float, device=rest_xz.device)
        out.assign(wp.array(f, dtype=float, device=rest_xz.device))
        return out

    def foam_on_grid(self, grid, rest_xz, out):
        return self.foam_at(rest_xz, out)


def points(rng, count=4000):
    """Random rest points over the ocean patch and beyond the dynamic grid (where its foam is 0)."""
    return wp.array(rng.uniform(-40.0, 40.0, (count, 2)).astype(np.float32), dtype=wp.vec2, device="cpu")


def check(got, parts):
    ref = 1.0 - np.prod([1.0 - p.astype(np.float64) for p in parts], axis=0)
    err = np.abs(got.astype(np.float64) - ref)
    tol = 4 * (len(parts) - 1) * U * ref + 1e-30
    print(f"{len(parts)} foam layers: max |f - f64| = {err.max():.3g} (bound {tol.max():.3g}), "
          f"max err / (u f) = {(err / (U * np.maximum(ref, 1e-30))).max():.2f}")
    assert np.all(err <= tol)
    assert 0.0 <= got.min() and got.max() <= 1.0


def test_ocean_and_dynamic_foam_combine_as_independent_coverages(rng):
    o, layer = ocean(int(rng.integers(1000))), foamy_layer(rng)
    xz = points(rng)
    a, b = o.foam_at(xz).numpy(), layer.foam_at(xz).numpy()
    both = (a > 0.01) & (b > 0.01)
    assert both.sum() > 100 and (b == 0).sum() > 100  # overlap, and points off the dynamic grid
    layered = LayeredWaves([o, SineWaves.fbm(octaves=2, wavelength=15.0, amplitude=0.05, seed=3), layer])
    got = layered.foam_at(xz).numpy()
    check(got, [a, b])
    assert np.array_equal(got[b == 0], a[b == 0])  # f + 0 (1 - f) = f exactly
    assert np.all(got[both] > np.maximum(a, b)[both])  # two partial coverages cover more than either
    # a host array of points: put on the device once, the same float32 points
    host = xz.numpy()
    assert np.array_equal(layered.foam_at(host).numpy(), got)
    out = wp.empty(xz.shape[0], dtype=float, device="cpu")
    assert layered.foam_at(xz, out) is out and np.array_equal(out.numpy(), got)
    for bad in ([[float("nan"), 0.0]], [[1.0, 2.0, 3.0]]):
        with pytest.raises(WarpwaterError, match="rest_xz"):
            layered.foam_at(bad)


def test_three_foam_layers(rng):
    o, layer = ocean(int(rng.integers(1000))), foamy_layer(rng)
    pattern = PatternFoam()
    xz = points(rng)
    parts = [m.foam_at(xz).numpy() for m in (layer, pattern, o)]
    got = LayeredWaves([layer, pattern, o]).foam_at(xz).numpy()
    check(got, parts)


def test_surface_foam_combines_on_the_texel_path(rng):
    """A surface on the ocean's texels (texel path: foam_on_grid) writes the combination of what
    surfaces over each layer alone write."""
    o, layer = ocean(int(rng.integers(1000))), foamy_layer(rng)
    kw = dict(size=(64.0, 64.0), resolution=(65, 65), device="cpu", outputs=("points", "foam"))
    layered = WaterSurface(LayeredWaves([o, layer]), **kw)
    alone = [WaterSurface(m, **kw) for m in (o, layer)]
    assert layered.texel_aligned and alone[0].texel_aligned
    t = 1.5  # the ocean's last update: its foam map stays as it is
    for s in (layered, *alone):
        s.update(t)
    parts = [s.foam.numpy() for s in alone]
    assert ((parts[0] > 0.01) & (parts[1] > 0.01)).sum() > 100
    check(layered.foam.numpy(), parts)


def test_one_foam_layer_is_unchanged_bit_for_bit(rng):
    o, layer = ocean(int(rng.integers(1000))), foamy_layer(rng)
    sines = SineWaves.fbm(octaves=2, wavelength=15.0, amplitude=0.05, seed=3)
    xz = points(rng)
    for m in (o, layer):
        stack = LayeredWaves([sines, m])
        assert np.array_equal(stack.foam_at(xz).numpy(), m.foam_at(xz).numpy())
    kw = dict(size=(64.0, 64.0), resolution=(65, 65), device="cpu", outputs=("points", "foam"))
    fast, alone = WaterSurface(LayeredWaves([sines, o]), **kw), WaterSurface(o, **kw)
    assert fast.texel_aligned
    fast.update(1.5)
    alone.update(1.5)
    assert fast.foam.numpy().max() > 0.0
    assert np.array_equal(fast.foam.numpy(), alone.foam.numpy())

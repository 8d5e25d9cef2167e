"""Banded CPU launches (warpwater.cpu_threads) equal the one-thread launch bit for bit."""

import numpy as np
import pytest
import warp as wp

from warpwater import cpu_threads
from warpwater.core import WarpwaterError


@wp.kernel
def _mix2d(a: wp.array2d(dtype=float), out: wp.array2d(dtype=float), band_start: int):
    i, j = wp.tid()
    i += band_start
    x = a[i, j]
    for _k in range(20):
        x = wp.sin(x * 1.7 + float(j)) + wp.sqrt(wp.abs(x) + 0.5)
    out[i, j] = x


@wp.kernel
def _mix2d_axis1(a: wp.array2d(dtype=float), out: wp.array2d(dtype=float), band_start: int):
    i, j = wp.tid()
    j += band_start
    out[i, j] = wp.exp(a[i, j]) * float(i + 1) - wp.cos(a[i, j] * float(j))


@pytest.mark.parametrize("shape,axis,kernel", [((257, 129), 0, _mix2d), ((3, 40000), 1, _mix2d_axis1),
                                               ((5, 7), 0, _mix2d)])
@pytest.mark.parametrize("threads", [2, 3, 8])
def test_banded_equals_single_thread(shape, axis, kernel, threads, rng):
    a = wp.array(rng.normal(size=shape).astype(np.float32), dtype=float, device="cpu")
    one = wp.zeros(shape, dtype=float, device="cpu")
    many = wp.full(shape, np.nan, dtype=float, device="cpu")
    cpu_threads.launch(kernel, shape, [a], [one], device="cpu", axis=axis, threads=1)
    cpu_threads.launch(kernel, shape, [a], [many], device="cpu", axis=axis, threads=threads)
    assert np.array_equal(one.numpy(), many.numpy())


def test_bands_cover_the_axis():
    for count, threads, inner in [(1000, 2, 100), (7, 3, 10000), (10, 4, 1), (1 << 20, 16, 1)]:
        parts = cpu_threads.bands(count, threads, inner)
        assert parts[0][0] == 0 and sum(ln for _, ln in parts) == count
        assert all(s1 == s0 + l0 for (s0, l0), (s1, _) in zip(parts, parts[1:]))
        assert len(parts) <= threads
        if len(parts) > 1:
            assert min(ln for _, ln in parts) * inner >= cpu_threads.MIN_BAND_ELEMENTS
    assert cpu_threads.bands(10, 4, 1) == [(0, 10)]  # too small to split


def test_thread_setting(monkeypatch):
    old = cpu_threads.cpu_threads()
    try:
        assert cpu_threads.set_cpu_threads(3) == 3
        assert cpu_threads.set_cpu_threads(None) >= 1
        with pytest.raises(WarpwaterError, match=r"\[1, 1024\]"):
            cpu_threads.set_cpu_threads(0)
        monkeypatch.setenv("WARPWATER_CPU_THREADS", "two")
        with pytest.raises(WarpwaterError, match="WARPWATER_CPU_THREADS"):
            cpu_threads._default_threads()
        monkeypatch.setenv("WARPWATER_CPU_THREADS", "5")
        assert cpu_threads._default_threads() == 5
    finally:
        cpu_threads.set_cpu_threads(old)

"""FFT2D against numpy's float64 FFT, for both row-pass implementations.

Tolerances: the transforms run in float32, whose round-off grows like eps32 * log2(N^2)
(eps32 = 6e-8, log2(256^2) = 16, so ~1e-6); measured relative L2 errors are ~1.5e-7
(stockham, float64 twiddle table) and ~1.2e-6 (Warp's CPU tile FFT, whose twiddles come
from a multiplicative recurrence). 1e-5 leaves margin for both, while any indexing, sign,
twiddle or scaling mistake gives an O(1) error.
"""

import numpy as np
import pytest
import warp as wp

from warpwater.core import WarpwaterError
from warpwater.waves.fft import FFT2D

METHODS = ("tile", "stockham")
TOL = 1e-5


def to_warp(x: np.ndarray, device) -> wp.array:
    return wp.array(np.stack([x.real, x.imag], axis=-1).astype(np.float32), dtype=wp.vec2f, device=device)


def from_warp(a: wp.array) -> np.ndarray:
    v = a.numpy().astype(np.float64)
    return v[..., 0] + 1j * v[..., 1]


def random_complex(rng, shape) -> np.ndarray:
    # float32-representable, so the float64 reference sees exactly the transformed input
    x = rng.standard_normal(shape) + 1j * rng.standard_normal(shape)
    return x.astype(np.complex64).astype(np.complex128)


def rel_l2(y, ref) -> float:
    return float(np.linalg.norm(y - ref) / np.linalg.norm(ref))


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("n, batch", [(256, 1), (64, 3)])
def test_matches_numpy(device, rng, method, n, batch):
    x = random_complex(rng, (batch, n, n))
    src = to_warp(x, device)
    plan = FFT2D(n, batch, device=device, method=method)

    inv = plan.inverse(src)
    assert inv is plan.output
    assert rel_l2(from_warp(inv), np.fft.ifft2(x)) < TOL

    fwd = wp.empty_like(src)
    assert plan.forward(src, fwd) is fwd
    assert rel_l2(from_warp(fwd), np.fft.fft2(x)) < TOL
    np.testing.assert_array_equal(src.numpy()[..., 0], x.real.astype(np.float32))  # input untouched


@pytest.mark.parametrize("n, batch", [(128, 2), (512, 1)])
def test_stockham_odd_log2_sizes(device, rng, n, batch):
    # log2 N odd: radix-4 stages end with a radix-2 stage (N = 64, 256, 1024 have none)
    x = random_complex(rng, (batch, n, n))
    plan = FFT2D(n, batch, device=device, method="stockham")
    assert rel_l2(from_warp(plan.inverse(to_warp(x, device))), np.fft.ifft2(x)) < TOL
    assert rel_l2(from_warp(plan.forward(to_warp(x, device))), np.fft.fft2(x)) < TOL


def test_stockham_one_kernel_for_every_size():
    # N is a launch argument: a new grid size compiles no new module
    plans = [FFT2D(n, device="cpu", method="stockham") for n in (64, 128, 256, 512, 1024)]
    assert all(p._kernels["inverse"] is plans[0]._kernels["inverse"] for p in plans)
    assert all(p._kernels["forward"] is plans[0]._kernels["inverse"] for p in plans)


def test_largest_size_default_method(device, rng):
    n = 1024
    x = random_complex(rng, (1, n, n))
    plan = FFT2D(n, device=device)
    assert rel_l2(from_warp(plan.inverse(to_warp(x, device))), np.fft.ifft2(x)) < TOL


@pytest.mark.parametrize("method", METHODS)
def test_roundtrip_in_place(device, rng, method):
    n, batch = 128, 2
    x = random_complex(rng, (batch, n, n))
    a = to_warp(x, device)
    plan = FFT2D(n, batch, device=device, method=method)
    assert plan.forward(a, a) is a
    assert plan.inverse(a, a) is a
    assert rel_l2(from_warp(a), x) < 2 * TOL  # two transforms' round-off


@pytest.mark.parametrize("method", METHODS)
def test_hermitian_spectrum_gives_real_field(device, rng, method):
    # X[-k] = conj X[k] (indices mod N) makes the inverse real; only round-off can make it complex.
    # The tile path's recurrence twiddles break the symmetry at the ~5e-7 level (N = 64), so
    # 1e-6 bounds both paths.
    n, batch = (64, 2) if method == "tile" else (256, 2)
    y = rng.standard_normal((batch, n, n)) + 1j * rng.standard_normal((batch, n, n))
    mirrored = np.conj(np.roll(np.flip(y, axis=(-2, -1)), 1, axis=(-2, -1)))  # conj y[-k]
    spectrum = 0.5 * (y + mirrored)
    field = from_warp(FFT2D(n, batch, device=device, method=method).inverse(to_warp(spectrum, device)))
    assert np.linalg.norm(field.imag) / np.linalg.norm(field.real) < 1e-6
    assert rel_l2(field.real, np.fft.ifft2(spectrum).real) < TOL


def test_scale_and_frequency_order(device, rng):
    # one mode at index (N - 3, 5) = wavenumbers (-3, 5); with scale = 1 the inverse is the
    # plain sum exp(2 pi i (-3 m + 5 n) / N), axis 1 carrying m and axis 2 carrying n
    n = 64
    amp = complex(rng.standard_normal(), rng.standard_normal())
    spectrum = np.zeros((1, n, n), dtype=np.complex128)
    spectrum[0, n - 3, 5] = amp
    m, k = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    expected = amp * np.exp(2j * np.pi * (-3 * m + 5 * k) / n)
    plan = FFT2D(n, device=device)
    src = to_warp(spectrum, device)
    out = wp.empty((n, n), dtype=wp.vec2f, device=device)  # 2-D arrays are accepted for batch = 1
    assert plan.inverse(src, out, scale=1.0) is out
    assert rel_l2(from_warp(out), expected) < TOL
    # the recorded launch must pick up a new scale, and the default again afterwards
    scale = float(rng.uniform(0.1, 3.0))
    assert rel_l2(from_warp(plan.inverse(src, out, scale=scale)), scale * expected) < TOL
    assert rel_l2(from_warp(plan.inverse(src, out)), expected / n**2) < TOL
    assert plan.inverse(src.reshape((n, n))).shape == (n, n)


@pytest.mark.parametrize("method", METHODS)
def test_repeated_calls_and_graph_capture(device, rng, method):
    # new arrays each call (launch cache keys), and a captured graph replaying new input data
    n, batch = 64, 2
    plan = FFT2D(n, batch, device=device, method=method)
    for _ in range(3):
        x = random_complex(rng, (batch, n, n))
        assert rel_l2(from_warp(plan.inverse(to_warp(x, device))), np.fft.ifft2(x)) < TOL
    src = wp.zeros((batch, n, n), dtype=wp.vec2f, device=device)
    dst = wp.zeros_like(src)
    with wp.ScopedCapture(device) as capture:
        plan.inverse(src, dst)
    x = random_complex(rng, (batch, n, n))
    wp.copy(src, to_warp(x, device))
    wp.capture_launch(capture.graph)
    assert rel_l2(from_warp(dst), np.fft.ifft2(x)) < TOL


@pytest.mark.parametrize("bad", [100, 32, 2048, 0, -64, 64.5, "256", None, True])
def test_bad_resolution(bad):
    with pytest.raises(WarpwaterError, match="resolution"):
        FFT2D(bad, device="cpu")


def test_bad_plan_arguments():
    with pytest.raises(WarpwaterError, match="batch"):
        FFT2D(64, batch=0, device="cpu")
    with pytest.raises(WarpwaterError, match="method"):
        FFT2D(64, method="cufft", device="cpu")
    with pytest.raises(WarpwaterError, match="tile_rows"):
        FFT2D(64, method="tile", tile_rows=3, device="cpu")
    with pytest.raises(WarpwaterError, match="tile_rows"):
        FFT2D(64, method="stockham", tile_rows=32, device="cpu")


def test_bad_arrays():
    n = 64
    plan = FFT2D(n, batch=2, device="cpu")
    good = wp.zeros((2, n, n), dtype=wp.vec2f, device="cpu")
    cases = [
        ("src", wp.zeros((2, n, n), dtype=wp.vec2d, device="cpu"), None, "dtype"),
        ("src", wp.zeros((2, n, n, 2), dtype=wp.float32, device="cpu"), None, "dtype"),
        ("src", wp.zeros((1, n, n), dtype=wp.vec2f, device="cpu"), None, "shape"),
        ("src", wp.zeros((n, n), dtype=wp.vec2f, device="cpu"), None, "shape"),  # 2-D only for batch = 1
        ("src", wp.zeros((2, n, 2 * n), dtype=wp.vec2f, device="cpu"), None, "shape"),
        ("src", np.zeros((2, n, n), dtype=np.complex64), None, "warp array"),
        ("dst", good, wp.zeros((2, n, n), dtype=wp.vec3f, device="cpu"), "dtype"),
        ("dst", good, wp.zeros((2, 32, 32), dtype=wp.vec2f, device="cpu"), "shape"),
    ]
    for bad_scale in (float("nan"), float("inf"), "half"):
        with pytest.raises(WarpwaterError, match="scale"):
            plan.inverse(good, scale=bad_scale)
    for name, src, dst, what in cases:
        for call in (plan.inverse, plan.forward):
            with pytest.raises(WarpwaterError, match=rf"{name} .*{what}|{name} must be a {what}"):
                call(src, dst)


@pytest.mark.parametrize("n,batch", [(128, 1), (256, 3)])
def test_stockham_threads_equal_one_thread(rng, monkeypatch, n, batch):
    """On the CPU the Stockham row passes run in bands of row blocks across threads; each
    thread transforms its own rows, so 2 threads give the 1-thread result bit for bit. The
    launches are counted so the test cannot pass without a split."""
    from warpwater import cpu_threads

    x = random_complex(rng, (batch, n, n))
    plan = FFT2D(n, batch=batch, method="stockham", device="cpu")
    old = cpu_threads.cpu_threads()
    try:
        cpu_threads.set_cpu_threads(1)
        one = {d: getattr(plan, d)(to_warp(x, "cpu")).numpy().copy() for d in ("forward", "inverse")}
        cpu_threads.set_cpu_threads(2)
        calls = []
        real = wp.launch
        monkeypatch.setattr(cpu_threads.wp, "launch", lambda *a, **k: (calls.append(k.get("dim", a[1])), real(*a, **k))[1])
        two = {d: getattr(plan, d)(to_warp(x, "cpu")).numpy().copy() for d in ("forward", "inverse")}
    finally:
        cpu_threads.set_cpu_threads(old)
    assert len(calls) == 8, calls  # 2 passes x 2 directions x 2 bands
    for d in one:
        assert np.array_equal(one[d], two[d]), d
    assert rel_l2(from_warp(wp.array(two["forward"], dtype=wp.vec2f)), np.fft.fft2(x)) < TOL

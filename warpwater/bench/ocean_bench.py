"""`warpwater bench ocean`: one spectral-ocean step (evolve + 6 inverse FFTs per cascade + maps +
foam) for 1 and 4 cascades at several N, beside the same step written with numpy.fft (CPU) or
torch.fft / cuFFT (CUDA), measured in the same run. The ocean reduces omega t mod 2 pi per mode in
float64 (exact at any t); the baselines use a plain float32 phase, as a naive step would.

Error: the ocean's height map at 64 random texels of cascade 0 against the float64 direct sum over
every mode (:func:`warpwater.bench.reference.ocean_direct_sum`), relative to the map's max |h|.
"""

import numpy as np
import warp as wp

from ..core import resolve_device
from ..waves.ocean import SpectralOcean
from ..waves.spectrum import Spectrum
from . import reference as ref
from .timing import time_host_ms, time_ms

PATCHES = (1000.0, 230.0, 53.0, 12.0)


def _baseline_step_numpy(h0, omega, patch, t, lam):
    """The same step as SpectralOcean.update in numpy complex64 (evolve, 11 real fields, ifft2)."""
    c, n, _ = h0.shape
    idx = np.fft.fftfreq(n, 1.0 / n).astype(np.float32)
    minus = (-np.arange(n)) % n
    out = []
    for ci in range(c):
        kx = (2 * np.pi * idx / patch[ci])[:, None] * np.ones((1, n), np.float32)
        kz = kx.T.copy()
        k = np.hypot(kx, kz)
        inv_k = np.divide(1.0, k, out=np.zeros_like(k), where=k > 0)
        a = h0[ci]
        b = np.conj(a[minus][:, minus])
        e = np.exp(-1j * omega[ci] * t).astype(np.complex64)
        h = a * e + b * np.conj(e)
        ht = 1j * omega[ci] * (b * np.conj(e) - a * e)
        spec = np.stack([h + 1j * (1j * kx * h), 1j * kz * h + 1j * (1j * kx * inv_k * h),
                         1j * kz * inv_k * h + 1j * (-kx * kx * inv_k * h),
                         -kz * kz * inv_k * h + 1j * (-kx * kz * inv_k * h),
                         ht + 1j * (1j * kx * inv_k * ht), 1j * kz * inv_k * ht]).astype(np.complex64)
        f = np.fft.ifft2(spec) * (n * n)
        out.append((f[0].real, lam * f[1].imag, lam * f[2].real))
    return out


def _baseline_step_torch(torch, h0, omega, kx, kz, inv_k, minus, t, lam):
    a = h0
    b = torch.conj(a[:, minus][:, :, minus])
    e = torch.exp(-1j * omega * t)
    h = a * e + b * torch.conj(e)
    ht = 1j * omega * (b * torch.conj(e) - a * e)
    spec = torch.stack([h + 1j * (1j * kx * h), 1j * kz * h + 1j * (1j * kx * inv_k * h),
                        1j * kz * inv_k * h + 1j * (-kx * kx * inv_k * h),
                        -kz * kz * inv_k * h + 1j * (-kx * kz * inv_k * h),
                        ht + 1j * (1j * kx * inv_k * ht), 1j * kz * inv_k * ht], dim=1)
    f = torch.fft.ifft2(spec) * (h0.shape[-1] ** 2)
    disp = torch.stack([lam * f[:, 1].imag, f[:, 0].real, lam * f[:, 2].real], dim=-1)
    return disp


def run(device=None, repeats=10, quick=False):
    device = resolve_device(device)
    sizes = (64,) if quick else (128, 256, 512)
    cascades = (1, 2) if quick else (1, 4)
    spec = Spectrum("jonswap", wind_speed=12.0, fetch=2e5, spreading="hasselmann")
    rows = []
    torch = None
    if device.is_cuda:
        try:
            import torch  # noqa: F811
        except ImportError:
            torch = None
    for n in sizes:
        for c in cascades:
            ocean = SpectralOcean(spec, resolution=n, patch_sizes=PATCHES[:c], choppiness=1.0, device=device)
            t = [1.0]

            def step():
                t[0] += 1.0 / 60.0
                ocean.update(t[0])

            ms = time_ms(step, device, repeats)
            h0 = ocean.h0.numpy()
            h0c = (h0[..., 0] + 1j * h0[..., 1]).astype(np.complex64)
            om = ocean.omega.numpy()  # float64; the baselines keep numpy/torch's float32 phase omega t
            om32 = om.astype(np.float32)
            if device.is_cuda and torch is not None:
                tdev = torch.device(f"cuda:{device.ordinal}")
                th0 = torch.from_numpy(h0c).to(tdev)
                tom = torch.from_numpy(om32).to(tdev)
                idx = torch.fft.fftfreq(n, 1.0 / n, device=tdev)
                kxs = [2 * np.pi * idx[:, None].expand(n, n) / p for p in ocean.patch_sizes]
                kx = torch.stack(kxs)
                kz = kx.transpose(1, 2)
                k = torch.hypot(kx, kz)
                inv_k = torch.where(k > 0, 1.0 / torch.clamp(k, min=1e-12), torch.zeros_like(k))
                minus = torch.from_numpy(((-np.arange(n)) % n)).to(tdev)
                tt = [1.0]

                def base():
                    tt[0] += 1.0 / 60.0
                    _baseline_step_torch(torch, th0, tom, kx, kz, inv_k, minus, tt[0], 1.0)

                base_ms = time_ms(base, device, repeats)
                baseline = "torch.fft (cuFFT) complex64, same step"
            else:
                base_ms = time_host_ms(lambda: _baseline_step_numpy(h0c, om32, ocean.patch_sizes, 1.5, 1.0),
                                       max(1, repeats // 3))
                baseline = "numpy.fft complex64, same step"
            ocean.update(2.0)
            rng = np.random.default_rng(n + c)
            sel = rng.integers(0, n, (64, 2))
            got = ocean.params(device).displacement.numpy()[0, sel[:, 0], sel[:, 1], 1]
            want = ref.ocean_direct_sum(h0c[0].astype(np.complex128), om[0].astype(np.float64),
                                        ocean.patch_sizes[0], sel * ocean.patch_sizes[0] / n, 2.0)["height"]
            err = float(np.abs(got - want).max() / max(np.abs(want).max(), 1e-12))
            rows.append({"area": "ocean", "case": f"fft_ocean_{c}_cascade", "quality": n, "quality_name": "N",
                         "size": c * n * n, "device": str(device), "ms": ms, "baseline": baseline,
                         "baseline_ms": base_ms, "speedup": base_ms / ms, "error": err,
                         "error_metric": "max |h - h_direct_sum| / max |h| (cascade 0)",
                         "bytes_per_cascade": ocean.memory_bytes()})
    return rows

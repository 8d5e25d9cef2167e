"""The torch / cuFFT baseline of the spectral-ocean step, written to be replayed from a CUDA graph.

The same step as :meth:`warpwater.waves.ocean.SpectralOcean.update`, per cascade c and mode k:

    e = exp(-i omega t),   h = h0 e + conj(h0(-k)) conj(e),   ht = i omega (conj(h0(-k)) conj(e) - h0 e),
    spec[c, j] = a_j(k) h  (j < 4),   spec[c, j] = a_j(k) ht  (j = 4, 5),

with the constant complex coefficients a_j(k) of the six packed channel pairs of ``ocean.py``
(e.g. a_0 = 1 - k_x: (h, dh/dx); the choppiness lambda folded in), then ONE unnormalised
``torch.fft.ifft2`` over the stacked (C, 6, N, N) tensor, and the maps: displacement
(lambda Dx, h, lambda Dz), d/dx, d/dz, velocity (12 planes, one gather) and foam from the Jacobian
J = (1 + lambda dDx/dx)(1 + lambda dDz/dz) - (lambda dDx/dz)^2.

Every tensor is allocated once (static inputs and outputs), and the time is a device scalar that
the step advances by ``dt`` itself, so :meth:`TorchOceanStep.capture` records one step in a
``torch.cuda.CUDAGraph`` whose every replay is a new frame. The phase omega t is float32 (a
plain step; the ocean reduces it in float64). conj(h0(-k)) and the a_j are precomputed.
"""

import statistics

import numpy as np

FOAM_FLOOR_VALUE = 1.0 / 1024.0
"""warpwater.waves.ocean_step.FOAM_FLOOR_VALUE (foam below it is zero), here without importing Warp."""


def events_ms(torch, fn, repeats: int, warmup: int = 3) -> float:
    """Median time [ms] between CUDA events recorded around each ``fn()`` on torch's current
    stream (host launch time counts only where the GPU waits for it)."""
    for _ in range(warmup):
        fn()
    torch.cuda.synchronize()
    pairs = [(torch.cuda.Event(enable_timing=True), torch.cuda.Event(enable_timing=True)) for _ in range(repeats)]
    for start, end in pairs:
        start.record()
        fn()
        end.record()
    torch.cuda.synchronize()
    return float(statistics.median(start.elapsed_time(end) for start, end in pairs))


def capture_graph(torch, fn, warmup: int = 3):
    """``fn`` recorded in a ``torch.cuda.CUDAGraph`` (warmed up on a side stream first, as torch
    asks, so cuFFT plans and the caching allocator are set up outside the capture)."""
    side = torch.cuda.Stream()
    side.wait_stream(torch.cuda.current_stream())
    with torch.cuda.stream(side):
        for _ in range(warmup):
            fn()
    torch.cuda.current_stream().wait_stream(side)
    graph = torch.cuda.CUDAGraph()
    with torch.cuda.graph(graph):
        fn()
    return graph


def channel_coefficients(n: int, patch_sizes, choppiness: float = 1.0) -> np.ndarray:
    """The six channel coefficients a (C, 6, N, N) complex128 in numpy frequency order, with
    lambda folded into the fields it scales (channel j packs real fields A + i B: a_j = a_A + i a_B;
    1/|k| = 0 at k = 0)."""
    lam = float(choppiness)
    idx = np.fft.fftfreq(n, 1.0 / n)
    kx = np.stack([(2 * np.pi * idx / p)[:, None] * np.ones((1, n)) for p in patch_sizes])
    kz = np.transpose(kx, (0, 2, 1))
    k = np.hypot(kx, kz)
    inv_k = np.divide(1.0, k, out=np.zeros_like(k), where=k > 0)
    return np.stack([1.0 - kx + 0j,                                   # h + i (dh/dx = i kx h)
                     1j * kz - lam * kx * inv_k,                      # dh/dz + i (Dx = i kx/k h)
                     lam * (1j * kz * inv_k - 1j * kx * kx * inv_k),  # Dz + i dDx/dx
                     lam * (-kz * kz * inv_k - 1j * kx * kz * inv_k),  # dDz/dz + i dDx/dz
                     1.0 - lam * kx * inv_k + 0j,                     # dh/dt + i dDx/dt (of ht)
                     lam * 1j * kz * inv_k + 0j], axis=1)             # dDz/dt


MAP_CHANNEL = (1, 0, 2, 2, 0, 3, 3, 1, 3, 4, 4, 5)
MAP_PART = (1, 0, 0, 1, 1, 1, 1, 0, 0, 1, 0, 0)
"""Channel and part (0 real, 1 imaginary) of each of the 12 map planes: displacement (Dx, h, Dz),
d/dx (dDx/dx, dh/dx, dDz/dx), d/dz (dDx/dz, dh/dz, dDz/dz), velocity (as ``ocean.pack_maps``)."""


class TorchOceanStep:
    """One ocean step in torch on static tensors (module docstring).

    Args:
        torch: the torch module; h0: (C, N, N) complex64 numpy; omega: (C, N, N) rad/s;
        patch_sizes: (C,) [m]; choppiness, foam_threshold, foam_gain, foam_keep: as the ocean's;
        device: a torch device; dt: time step [s] each call advances by; t0: the start time [s].
    """

    def __init__(self, torch, h0, omega, patch_sizes, choppiness=1.0, foam_threshold=0.3, foam_gain=2.0,
                 foam_keep=0.98, device="cpu", dt=1.0 / 60.0, t0=1.0):
        self.torch = torch
        c, n, _ = h0.shape
        dev = torch.device(device)
        minus = (-np.arange(n)) % n
        a = channel_coefficients(n, patch_sizes, choppiness)
        as_t = lambda x, dtype: torch.from_numpy(np.ascontiguousarray(x).astype(dtype)).to(dev)  # noqa: E731
        self.h0 = as_t(h0, np.complex64)
        self.h0_minus_conj = as_t(np.conj(h0[:, minus][:, :, minus]), np.complex64)
        self.neg_omega = as_t(-np.asarray(omega, np.float64), np.float32)
        self.i_omega = as_t(1j * np.asarray(omega, np.float64), np.complex64)
        self.coef_h = as_t(a[:, :4], np.complex64)
        self.coef_t = as_t(a[:, 4:], np.complex64)
        self.t = torch.full((), float(t0), dtype=torch.float32, device=dev)
        self.dt = float(dt)
        self.one = torch.ones((c, n, n), dtype=torch.float32, device=dev)
        self.phase = torch.empty((c, n, n), dtype=torch.float32, device=dev)
        self.e = torch.empty((c, n, n), dtype=torch.complex64, device=dev)
        self.ae = torch.empty_like(self.e)
        self.bc = torch.empty_like(self.e)
        self.h = torch.empty_like(self.e)
        self.ht = torch.empty_like(self.e)
        self.spec = torch.empty((c, 6, n, n), dtype=torch.complex64, device=dev)
        self.fields = torch.empty_like(self.spec)
        self.map_channel = torch.tensor(MAP_CHANNEL, dtype=torch.long, device=dev)
        self.map_part = torch.tensor(MAP_PART, dtype=torch.long, device=dev)
        self.maps = None
        """(12, C, N, N) map planes of the last step (MAP_CHANNEL order)."""
        self.jac = torch.empty((c, n, n), dtype=torch.float32, device=dev)
        self.tmp = torch.empty_like(self.jac)
        self.foam = torch.zeros((c, n, n), dtype=torch.float32, device=dev)
        self.thr, self.gain, self.keep = float(foam_threshold), float(foam_gain), float(foam_keep)

    def spectra(self) -> None:
        """Advance t by dt and write the six channel spectra of every cascade into ``spec``."""
        torch = self.torch
        self.t.add_(self.dt)
        torch.mul(self.neg_omega, self.t, out=self.phase)
        torch.polar(self.one, self.phase, out=self.e)             # exp(-i omega t)
        torch.mul(self.h0, self.e, out=self.ae)
        torch.mul(self.h0_minus_conj, self.e.conj(), out=self.bc)
        torch.add(self.ae, self.bc, out=self.h)
        torch.sub(self.bc, self.ae, out=self.ht)
        self.ht.mul_(self.i_omega)
        torch.mul(self.coef_h, self.h.unsqueeze(1), out=self.spec[:, :4])
        torch.mul(self.coef_t, self.ht.unsqueeze(1), out=self.spec[:, 4:])

    def transform(self) -> None:
        """ONE inverse 2-D FFT of every channel of every cascade, unnormalised (the floor)."""
        self.torch.fft.ifft2(self.spec, norm="forward", out=self.fields)

    def pack(self) -> None:
        """Map planes (one gather) and foam from the transformed fields."""
        torch = self.torch
        parts = torch.view_as_real(self.fields)  # (C, 6, N, N, 2)
        self.maps = m = parts[:, self.map_channel, :, :, self.map_part]  # (12, C, N, N)
        torch.add(m[3], 1.0, out=self.jac)  # J = (1 + l dDx/dx)(1 + l dDz/dz) - (l dDx/dz)^2
        torch.add(m[8], 1.0, out=self.tmp)
        self.jac.mul_(self.tmp)
        self.jac.addcmul_(m[5], m[5], value=-1.0)
        torch.mul(self.jac, -self.gain, out=self.tmp)  # (threshold - J) gain, clamped to [0, 1]
        self.tmp.add_(self.thr * self.gain).clamp_(0.0, 1.0)
        self.foam.mul_(self.keep)
        torch.maximum(self.foam, self.tmp, out=self.foam)
        self.foam.masked_fill_(self.foam < FOAM_FLOOR_VALUE, 0.0)  # as ocean_step.pack_maps

    def step(self) -> None:
        """One frame: spectra, one batched inverse FFT, maps and foam."""
        self.spectra()
        self.transform()
        self.pack()

    def height(self):
        """(C, N, N) height map of the last step [m] (a view)."""
        return self.maps[1]

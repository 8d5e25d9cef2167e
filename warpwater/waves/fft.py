"""Batched 2-D complex FFT on square power-of-two grids, as Warp kernels.

The spectral ocean (Tessendorf) synthesises its height and displacement fields with one
inverse 2-D DFT per channel and cascade every frame. :class:`FFT2D` is a plan for ``B``
such transforms of size ``N x N``, done together in one launch sequence:

* the forward transform (unnormalised, numpy's ``fft2``)

  X[b, k, l] = sum_{m,n} x[b, m, n] exp(-2 pi i (k m + l n) / N)                      (1)

* the inverse transform, by default numpy's ``ifft2``

  x[b, m, n] = s * sum_{k,l} X[b, k, l] exp(+2 pi i (k m + l n) / N),  s = 1 / N^2     (2)

  where the factor ``s`` can be chosen per call (``scale=1.0`` gives the plain sum that the
  ocean's h(x, t) = sum_k h~(k, t) exp(i k.x) needs).

Frequency layout: spectra are in numpy's order, no ``fftshift``. Index ``k`` along an axis
stands for the integer wavenumber ``k`` for ``k < N/2`` and ``k - N`` otherwise, i.e.
``numpy.fft.fftfreq(N, 1/N)``; the physical wavenumber is ``2 pi k / L`` for a patch of
side ``L`` [m]. Index ``N/2`` (Nyquist) is ``-N/2``. Eq. (2) puts sample (m, n) at
x = (m, n) L / N; for a grid centred on the origin, x = (m - N/2, n - N/2) L / N, multiply
the spectrum by (-1)^(k + l) first.

Data: complex64 stored as ``wp.vec2f`` (re, im) in arrays of shape ``(B, N, N)``; axis 1 is
the first transformed index (m, k above), axis 2 the second (n, l).

Algorithm: the 2-D DFT is separable, DFT2(x) = F x F with F the 1-D DFT matrix, so each of
the two launches transforms the rows of its input and writes the result transposed:
pass 1 gives y = (x F)^T, pass 2 gives (y F)^T = F x F. Two launches per call, no separate
transpose kernels. Two implementations of the row pass:

* ``"tile"``: one block loads ``rows`` rows as a register tile, transforms them with
  ``wp.tile_fft`` / ``wp.tile_ifft`` (cuFFTDx on GPU builds with libmathdx, Warp's radix-2
  otherwise) and stores the tile transposed through shared memory. Default on CUDA.
* ``"stockham"``: one thread transforms ``rows`` rows with a radix-4 Stockham
  (self-sorting) FFT in a thread-local buffer, twiddles from a float64-accurate table, and
  writes them transposed. Default on CPU, where it is ~1.7x faster than the tile path and
  ~15x more accurate (Warp's CPU tile FFT builds twiddles by repeated multiplication). On
  GPU it is correct but slow (one thread per row). N is a launch argument, so one compiled
  kernel serves every size (the tile pass compiles one per N: tile shapes are static).

Both run on any device. Float32 round-off grows like eps32 * log2(N): the relative L2
error against a float64 reference is ~1e-7 (``stockham``) to ~3e-6 (``tile`` on CPU) at
N = 1024.
"""

import functools
import math

import numpy as np
import warp as wp

from .. import cpu_threads
from ..core import KERNEL_OPTIONS, WarpwaterError, check_choice, check_int, check_power_of_two, resolve_device

wp.set_module_options(KERNEL_OPTIONS)

MIN_RESOLUTION = 64
"""Smallest supported grid side N."""

MAX_RESOLUTION = 1024
"""Largest supported grid side N."""

METHODS = ("auto", "tile", "stockham")
"""Row-pass implementations; ``auto`` picks ``tile`` on CUDA and ``stockham`` on CPU."""

STOCKHAM_ROWS_CPU = 8
"""Rows per thread for the Stockham pass on CPU: 8 x 8 B = one 64 B cache line per
transposed store."""

STOCKHAM_ROWS_GPU = 1
"""Rows per thread for the Stockham pass on GPU (thread-local buffers live in local memory)."""

STOCKHAM_MAX_ROWS = 16
"""Most rows per thread for the Stockham pass (``tile_rows``): 16 rows of thread-local
buffers are 2 x 132 KiB of stack."""

TILE_ROWS_CPU = 8
"""Rows per tile for the tile pass on CPU (a 64 B line per transposed store)."""

_LAUNCH_CACHE_SIZE = 8


def tile_config(n: int, batch: int, device) -> tuple[int, int]:
    """Return ``(rows, block_dim)`` for the tile pass of a ``batch`` x ``n`` x ``n`` plan.

    On GPU each block transforms ``rows`` rows of length ``n`` with ``n / block_dim``
    elements per thread (cuFFTDx needs at least 2; 8 is its sweet spot). ``rows`` trades
    the transposed store's width (``8 * rows`` bytes contiguous per output row) against the
    number of blocks (``batch * n / rows``), kept at >= 2 per SM where possible. For n >= 512
    the H100 sweep (``python -m warpwater.bench.fft_bench --tune``, docs/performance.md) found
    4 rows of 128 threads best for batches 1 and 4; that is used there.
    """
    if not device.is_cuda:
        return TILE_ROWS_CPU, 1
    if n >= 512:
        return 4, 128  # tuned on an H100 (docs/performance.md): 1.05-1.6x faster than the rule below
    ept = 8 if n >= 256 else 4
    rows = 8
    while rows > 1 and batch * n // rows < 2 * max(device.sm_count, 1):
        rows //= 2
    return rows, n // ept


# --------------------------------------------------------------------------------------------
# device functions


@wp.func
def complex_mul(a: wp.vec2f, b: wp.vec2f) -> wp.vec2f:
    """(a.x + i a.y)(b.x + i b.y)."""
    return wp.vec2f(a[0] * b[0] - a[1] * b[1], a[0] * b[1] + a[1] * b[0])


@wp.func
def _radix4_stage(
    x: wp.array2d(dtype=wp.vec2f),
    y: wp.array2d(dtype=wp.vec2f),
    twiddle: wp.array(dtype=wp.vec2f),
    row_x: int,
    row_y: int,
    n: int,
    s: int,
    sign: float,
):
    """One radix-4 Stockham stage, row ``row_x`` of x -> row ``row_y`` of y.

    Sub-transform length ``n``, stride ``s`` (n * s = N), direction ``sign`` (+1 forward,
    -1 inverse). With a = x[q + s p], b = x[q + s (p + n/4)], c = ..., d = ... and
    w = exp(-sign 2 pi i p / n) = twiddle[p s]:
    y[q + s (4p + r)] = w^r sum_j x_j (-sign i)^(j r)  for r = 0..3.
    """
    n4 = n // 4
    for p in range(n4):
        w1 = twiddle[p * s]
        w2 = twiddle[2 * p * s]
        w3 = twiddle[3 * p * s]
        for q in range(s):
            a = x[row_x, q + s * p]
            b = x[row_x, q + s * (p + n4)]
            c = x[row_x, q + s * (p + 2 * n4)]
            d = x[row_x, q + s * (p + 3 * n4)]
            apc = a + c
            amc = a - c
            bpd = b + d
            bmd = b - d
            jbmd = wp.vec2f(-sign * bmd[1], sign * bmd[0])  # sign i (b - d)
            o = q + 4 * s * p
            y[row_y, o] = apc + bpd
            y[row_y, o + s] = complex_mul(w1, amc - jbmd)
            y[row_y, o + 2 * s] = complex_mul(w2, apc - bpd)
            y[row_y, o + 3 * s] = complex_mul(w3, amc + jbmd)


@wp.func
def _radix4_first_stage(
    x: wp.array2d(dtype=wp.vec2f),
    y: wp.array2d(dtype=wp.vec2f),
    twiddle: wp.array(dtype=wp.vec2f),
    row_x: int,
    row_y: int,
    n: int,
    sign: float,
):
    """:func:`_radix4_stage` at stride s = 1 (the first stage), without its inner loop."""
    n4 = n // 4
    for p in range(n4):
        a = x[row_x, p]
        b = x[row_x, p + n4]
        c = x[row_x, p + 2 * n4]
        d = x[row_x, p + 3 * n4]
        apc = a + c
        amc = a - c
        bpd = b + d
        bmd = b - d
        jbmd = wp.vec2f(-sign * bmd[1], sign * bmd[0])
        o = 4 * p
        y[row_y, o] = apc + bpd
        y[row_y, o + 1] = complex_mul(twiddle[p], amc - jbmd)
        y[row_y, o + 2] = complex_mul(twiddle[2 * p], apc - bpd)
        y[row_y, o + 3] = complex_mul(twiddle[3 * p], amc + jbmd)


@wp.func
def _radix2_stage(x: wp.array2d(dtype=wp.vec2f), y: wp.array2d(dtype=wp.vec2f), row_x: int, row_y: int, s: int):
    """Radix-2 Stockham stage of sub-length 2, stride s: y = (a + b, a - b)."""
    for q in range(s):
        a = x[row_x, q]
        b = x[row_x, q + s]
        y[row_y, q] = a + b
        y[row_y, q + s] = a - b


# --------------------------------------------------------------------------------------------
# kernel factories (one module each: tile kernels are compiled for their block_dim)


@functools.cache
def tile_pass_kernel(n: int, rows: int, inverse: bool):
    """Kernel: rows of ``src[b]`` -> 1-D (i)FFT -> times ``scale`` -> transposed into ``dst[b]``.

    Launch with ``wp.launch_tiled(dim=(B, n // rows), block_dim=...)``.
    """

    def fft_rows_transposed(src: wp.array3d(dtype=wp.vec2f), dst: wp.array3d(dtype=wp.vec2f), scale: float):
        b, block = wp.tid()
        row0 = block * rows
        t = wp.tile_load(src[b], shape=(rows, n), offset=(row0, 0), bounds_check=False)
        if wp.static(inverse):
            wp.tile_ifft(t)
        else:
            wp.tile_fft(t)
        scaled = t * scale  # a new tile; tile_transpose moves it to shared memory
        wp.tile_store(dst[b], wp.tile_transpose(scaled), offset=(0, row0), bounds_check=False)

    fft_rows_transposed.__name__ = fft_rows_transposed.__qualname__ = \
        f"fft_rows_{'inverse' if inverse else 'forward'}_tile_{n}x{rows}"
    return wp.kernel(fft_rows_transposed, module="unique", module_options=KERNEL_OPTIONS)


STOCKHAM_BUFFER = MAX_RESOLUTION + 8
"""Row length of the Stockham pass's thread-local buffers: every supported N fits, and the 8
spare entries keep the rows of a buffer from falling on the same L1 cache sets (a stride of
8 KiB would)."""


@functools.cache
def stockham_pass_kernel(rows: int):
    """Kernel: ``rows`` rows of ``src[b]`` per thread -> 1-D DFT of length ``n`` (``sign`` +1
    forward with the forward twiddle table, -1 inverse with the conjugate table) -> times
    ``scale`` -> transposed into ``dst[b]``.

    One kernel serves every N (a launch argument, with ``log2n``): a new grid size compiles
    nothing. ``log2n // 2`` radix-4 stages, then one radix-2 stage when ``log2n`` is odd.
    Launch with ``wp.launch(dim=(B, n // rows))``; ``band_start`` (last) offsets the row-block
    index: on the CPU the launch runs in bands of row blocks across the cores
    (:func:`warpwater.cpu_threads.launch`; each thread transforms its own rows, so the result is
    the one-thread launch's bit for bit), on CUDA it is 0.
    """

    def fft_rows_stockham(
        src: wp.array3d(dtype=wp.vec2f),
        dst: wp.array3d(dtype=wp.vec2f),
        twiddle: wp.array(dtype=wp.vec2f),
        sign: float,
        scale: float,
        n: int,
        log2n: int,
        band_start: int,
    ):
        b, block = wp.tid()
        row0 = (block + band_start) * rows
        rows_in = src[b]
        buf_a = wp.empty(shape=(rows, STOCKHAM_BUFFER), dtype=wp.vec2f)  # every entry read is written first
        buf_b = wp.empty(shape=(rows, STOCKHAM_BUFFER), dtype=wp.vec2f)
        radix4_stages = log2n // 2
        radix2 = log2n % 2
        # stage 1 writes buffer b, then they alternate; the result is in b after an odd count
        result_in_b = (radix4_stages + radix2) % 2 == 1
        for r in range(rows):
            # the first stage reads the input rows, then stages alternate b -> a -> b ...
            _radix4_first_stage(rows_in, buf_b, twiddle, row0 + r, r, n, sign)
            sub = n // 4
            stride = int(4)
            for stage in range(1, radix4_stages):
                if stage % 2 == 1:
                    _radix4_stage(buf_b, buf_a, twiddle, r, r, sub, stride, sign)
                else:
                    _radix4_stage(buf_a, buf_b, twiddle, r, r, sub, stride, sign)
                sub = sub // 4
                stride = stride * 4
            if radix2 == 1:
                if radix4_stages % 2 == 1:
                    _radix2_stage(buf_b, buf_a, r, r, stride)
                else:
                    _radix2_stage(buf_a, buf_b, r, r, stride)
        if result_in_b:
            for k in range(n):
                for r in range(wp.static(rows)):  # unrolled: one cache line of stores
                    dst[b, k, row0 + r] = buf_b[r, k] * scale
        else:
            for k in range(n):
                for r in range(wp.static(rows)):
                    dst[b, k, row0 + r] = buf_a[r, k] * scale

    fft_rows_stockham.__name__ = fft_rows_stockham.__qualname__ = f"fft_rows_stockham_x{rows}"
    # max_unroll 1: Warp would paste the row loop's body ``rows`` times (8 on CPU), for no gain
    return wp.kernel(fft_rows_stockham, module="unique", module_options={**KERNEL_OPTIONS, "max_unroll": 1})


# --------------------------------------------------------------------------------------------
# plan


class FFT2D:
    """Plan for ``batch`` complex 2-D DFTs of size ``n x n`` on one device.

    Forward (eq. 1) is unnormalised; inverse (eq. 2) multiplies by ``scale``, default
    ``1 / n^2`` (numpy's ``ifft2``); pass ``scale=1.0`` for the plain sum. Spectra use
    numpy's frequency order (see the module docstring).

    All scratch is allocated here; :meth:`forward` and :meth:`inverse` only launch two
    kernels (no allocation, no host synchronisation), so they can be recorded in a CUDA
    graph (``wp.ScopedCapture``). Recorded launches are cached per (src, dst) pair.

    Args:
        n: Grid side N, a power of two in [64, 1024].
        batch: Number B of transforms done together (e.g. channels x cascades), >= 1.
        device: Warp device (None: current device).
        method: ``"auto"``, ``"tile"`` (``wp.tile_fft``) or ``"stockham"`` (own radix-4).
        tile_rows: Rows per block for the tile pass (power of two dividing n), or per thread for
            the Stockham pass (at most ``STOCKHAM_MAX_ROWS``); default by device.
        block_dim: Threads per block for the tile pass on CUDA (divides n); default by device.

    Attributes:
        n, batch, device, method: As given (method resolved).
        shape: ``(batch, n, n)``, the array shape :meth:`forward` / :meth:`inverse` accept.
        output: Plan-owned ``(batch, n, n)`` ``vec2f`` array returned when ``dst`` is None;
            each call overwrites it.
    """

    def __init__(self, n: int, batch: int = 1, device=None, method: str = "auto",
                 tile_rows: int | None = None, block_dim: int | None = None):
        self.n = check_power_of_two("resolution", n, MIN_RESOLUTION, MAX_RESOLUTION)
        self.batch = check_int("batch", batch, 1)
        self.device = resolve_device(device)
        method = check_choice("method", method, METHODS)
        if method == "auto":
            method = "tile" if self.device.is_cuda else "stockham"
        self.method = method
        self.shape = (self.batch, self.n, self.n)

        if method == "tile":
            rows, threads = tile_config(self.n, self.batch, self.device)
            if tile_rows is not None:
                rows = check_power_of_two("tile_rows", tile_rows, 1, self.n)
            if block_dim is not None:
                hi = self.n // 2 if self.device.is_cuda else self.n  # cuFFTDx: >= 2 elements per thread
                threads = check_power_of_two("block_dim", block_dim, 1, hi)
            self.rows, self.block_dim = rows, threads
            self._kernels = {d: tile_pass_kernel(self.n, rows, d == "inverse") for d in ("forward", "inverse")}
            self._twiddle = None
        else:
            rows = STOCKHAM_ROWS_GPU if self.device.is_cuda else STOCKHAM_ROWS_CPU
            if tile_rows is not None:  # each row takes 2 x 8 KiB of thread-local buffers
                rows = check_power_of_two("tile_rows", tile_rows, 1, min(self.n, STOCKHAM_MAX_ROWS))
            self.rows, self.block_dim = rows, None
            self._kernels = {d: stockham_pass_kernel(rows) for d in ("forward", "inverse")}
            k = np.arange(self.n, dtype=np.float64)
            w = np.exp(-2j * np.pi * k / self.n)  # float64 twiddles, rounded once to float32
            self._twiddle = {
                d: wp.array(np.stack([w.real, sign * w.imag], axis=-1).astype(np.float32), dtype=wp.vec2f,
                            device=self.device)
                for d, sign in (("forward", 1.0), ("inverse", -1.0))
            }

        # pass 1 writes the transposed row transforms here; pass 2 reads it
        self._scratch = wp.empty(self.shape, dtype=wp.vec2f, device=self.device)
        self.output = wp.zeros(self.shape, dtype=wp.vec2f, device=self.device)
        self._output_2d = self.output.reshape((self.n, self.n)) if self.batch == 1 else None
        self._launches: dict = {}  # (direction, stage, src/dst ptr+strides) -> [Launch, scale]
        self._scale_index = 2 if method == "tile" else 4

    # ----------------------------------------------------------------------------------------

    def forward(self, src: wp.array, dst: wp.array | None = None, scale: float = 1.0) -> wp.array:
        """Forward DFT (eq. 1) of every batch entry, times ``scale`` (default 1: unnormalised).

        Args:
            src: ``vec2f`` array of shape ``(batch, n, n)`` (or ``(n, n)`` when batch = 1) on
                the plan's device; not modified unless ``dst`` is ``src``.
            dst: Output array of the same shape, may be ``src`` (in place); None writes
                :attr:`output` (2-D view of it for a 2-D ``src``).
            scale: Factor applied to the result.

        Returns:
            ``dst`` (or the plan's output buffer).
        """
        return self._run("forward", src, dst, scale)

    def inverse(self, src: wp.array, dst: wp.array | None = None, scale: float | None = None) -> wp.array:
        """Inverse DFT (eq. 2) of every batch entry, times ``scale`` (default ``1 / n^2``).

        Args:
            src: Spectrum, ``vec2f`` array of shape ``(batch, n, n)`` (or ``(n, n)`` when
                batch = 1) in numpy frequency order, on the plan's device.
            dst: Output array of the same shape, may be ``src`` (in place); None writes
                :attr:`output`.
            scale: Factor applied to the sum; None means ``1 / n^2`` (numpy ``ifft2``),
                1.0 gives the unnormalised sum.

        Returns:
            ``dst`` (or the plan's output buffer).
        """
        if scale is None:
            scale = 1.0 / (self.n * self.n)
        return self._run("inverse", src, dst, scale)

    # ----------------------------------------------------------------------------------------

    def _as_batched(self, name: str, arr) -> wp.array:
        """Validate ``arr`` and return it as a ``(batch, n, n)`` array (a view for 2-D input)."""
        if not isinstance(arr, wp.array):
            raise WarpwaterError(f"{name} must be a warp array of dtype wp.vec2f with shape {self.shape}, "
                                 f"got {type(arr).__name__}")
        if arr.dtype != wp.vec2f:
            raise WarpwaterError(f"{name} must have dtype wp.vec2f (complex64 as re, im), got "
                                 f"{wp.types.type_repr(arr.dtype)}")
        if arr.device != self.device:
            raise WarpwaterError(f"{name} is on device {arr.device}, but this FFT2D plan is on {self.device}")
        if arr.shape == self.shape:
            return arr
        if self.batch == 1 and arr.shape == (self.n, self.n):
            return arr.reshape(self.shape)
        allowed = f"{self.shape}" + (f" or {(self.n, self.n)}" if self.batch == 1 else "")
        raise WarpwaterError(f"{name} must have shape {allowed} for this FFT2D plan "
                             f"(n={self.n}, batch={self.batch}), got {arr.shape}")

    def _run(self, direction: str, src, dst, scale: float) -> wp.array:
        try:
            scale = float(scale)
        except (TypeError, ValueError):
            raise WarpwaterError(f"scale must be a finite number, got {scale!r}") from None
        if not math.isfinite(scale):
            raise WarpwaterError(f"scale must be a finite number, got {scale!r}")
        src3 = self._as_batched("src", src)
        if dst is None:
            dst3 = self.output
            out = self._output_2d if src.ndim == 2 else self.output
        else:
            dst3 = self._as_batched("dst", dst)
            out = dst
        self._launch(direction, 0, src3, self._scratch, 1.0)
        self._launch(direction, 1, self._scratch, dst3, scale)
        return out

    def _launch(self, direction: str, stage: int, src: wp.array, dst: wp.array, scale: float):
        """Launch one row pass, replaying a recorded launch when the arrays repeat."""
        if (self.method == "stockham" and self.device.is_cpu and cpu_threads.cpu_threads() > 1
                and not self.device.is_capturing):  # banded across the cores, launched anew each call
            sign = -1.0 if direction == "inverse" else 1.0
            cpu_threads.launch(self._kernels[direction], (self.batch, self.n // self.rows),
                               [src, dst, self._twiddle[direction], sign, scale, self.n, self.n.bit_length() - 1],
                               device=self.device, axis=1, element_cost=self.rows * self.n)
            return
        key = (direction, stage, src.ptr, src.strides, dst.ptr, dst.strides)
        entry = self._launches.get(key)
        if entry is None:
            kernel = self._kernels[direction]
            grid = (self.batch, self.n // self.rows)
            if self.method == "tile":
                cmd = wp.launch_tiled(kernel, dim=grid, inputs=[src, dst, scale], block_dim=self.block_dim,
                                      device=self.device, record_cmd=True)
            else:
                sign = -1.0 if direction == "inverse" else 1.0
                args = [src, dst, self._twiddle[direction], sign, scale, self.n, self.n.bit_length() - 1]
                cmd = wp.launch(kernel, dim=grid, inputs=args + [0], device=self.device, record_cmd=True)
            if len(self._launches) >= _LAUNCH_CACHE_SIZE:
                self._launches.pop(next(iter(self._launches)))
            entry = self._launches[key] = [cmd, scale]
        elif entry[1] != scale:
            entry[0].set_param_at_index(self._scale_index, scale)
            entry[1] = scale
        entry[0].launch()

"""Spectral FFT ocean after Tessendorf, "Simulating Ocean Water" (2001); survey section III.C.

Per cascade c (a periodic patch of side L_c sampled on N x N points) the height is

    h(x, t) = sum_k h~(k, t) exp(i k . x),   k = 2 pi (i, j) / L_c,   i, j in [-N/2, N/2),
    h~(k, t) = h0(k) exp(-i omega t) + conj(h0(-k)) exp(+i omega t),
    h0(k) = (xi_r + i xi_i) / 2 * sqrt(S(k)) dk,   dk = 2 pi / L_c,   (E |h0|^2 = S dk^2 / 2)

with xi ~ N(0, 1) hashed from (seed, cascade, i, j) (so the sea is the same on every device and
at every resolution of the patch), S(k) the directional spectrum of :mod:`.spectrum` and
omega(k) = sqrt(g k tanh(k h)). (Tessendorf writes exp(+i omega t) on h0(k), which sends the
energy at k along -k; the sign here makes waves travel with the wind.) The variance of h is then
sum_k S(k) dk^2 ~ m0; one patch's realised variance 2 sum_k |h0|^2 scatters around it (chi^2 with
~2 x the modes near the peak), and ``match_hs`` scales h0 by one factor so it equals
(H_s / 4)^2 of the spectrum. With a loop period T, omega is rounded down to a multiple of 2 pi / T so
that h(t + T) = h(t), and t is reduced mod T on the host (float64, exact).

Large t: omega is float64 per mode and the phase omega t mod 2 pi is reduced exactly per mode
(:func:`.phase64.phase_mod_2pi`), then rounded once to float32: within 1.2e-7 rad of the true
phase for omega < 1024 rad/s and |omega t| < 1.7e12 rad, e.g. Unix time t ~ 2e9 s.

Spectral derivatives give every other output from the same h~: choppy displacement
D = sum i k/|k| h~ exp(i k x) (scaled by the choppiness lambda; this is minus Tessendorf's D, so
lambda > 0 sharpens crests as Gerstner's Q does), slopes grad h = sum i k h~ e^.., the Jacobian
entries dD_a/dx_b = -sum k_a k_b / |k| h~ e^.., and velocities from
dh~/dt = -i omega h0 e^{-i omega t} + i omega conj(h0(-k)) e^{i omega t}. Real fields are
transformed two at a time (A + i B), so a cascade costs up to 6 complex inverse FFTs of size N^2
(:class:`~warpwater.waves.fft.FFT2D`), all cascades in one batch.

Output-driven: :meth:`SpectralOcean.update` evolves, transforms and packs only the channels
(:data:`.ocean_step.CHANNELS_OF`) of the model's ``required_outputs``: displacement alone costs 2 of the 6
channels, + foam 3, + normal 4, + velocity 6. Each channel is computed by the same code whatever
else is, so a reduced update gives the full update's values for what it computes, bit for bit.

Cascades split the wave numbers into non-overlapping bands [b_c, b_{c+1}) (b_0 = 0,
b_C = inf): cascade c keeps only its band, so no energy is counted twice; the band edge
between c - 1 and c is the geometric mean of cascade c's fundamental 2 pi / L_c and cascade
c - 1's Nyquist pi N / L_{c-1}. Foam: J = det(I + lambda dD/dx) < ``foam_threshold`` injects
foam, which decays as exp(-dt / foam_decay) and is zero below ``FOAM_FLOOR`` (1/1024), so it forgets
its past after h = ceil(1.05 foam_decay ln(1 / FOAM_FLOOR) / dt) + 1 updates dt apart
(:meth:`SpectralOcean.history_steps`): any two histories that share those h updates give the same
foam bit for bit, whatever came before (a value carried from before is below keep^h <= 0.7
FOAM_FLOOR, float32 rounding of the h products included up to h ~ 10^6, and max with a smaller
value changes nothing above the floor).

The model's ``sample(params, xz, t)`` reads the maps of the last :meth:`SpectralOcean.update`
bilinearly (periodic), summed over cascades (:mod:`.ocean_maps`); ``t`` is not used by the sampler.
"""

import math

import numpy as np
import warp as wp

from ..core import (
    KERNEL_OPTIONS, WarpwaterError, atomic_output, check_finite, check_int, check_positive, check_power_of_two,
                    check_range, resolve_device)
from ..cpu_threads import launch
from .base import WaveModel, register_model
from .fft import MAX_RESOLUTION, MIN_RESOLUTION, FFT2D
from .ocean_maps import (OceanParams, TexelGrid, ocean_sample, ocean_sample_grid, sample_foam_grid, sample_foam_points,
                         texel_grid)
from .ocean_step import (CHANNELS, FOAM_FLOOR_VALUE, OUT_DISPLACEMENT, OUT_FOAM, OUT_NORMAL, OUT_VELOCITY, channel_mask,
                         channel_runs, count_folded, dispersion64, evolve_spectrum, mode_index, pack_maps)
from .phase64 import TWO_PI, split_head_tail
from .spectrum import Spectrum, SpectrumParams, Swell, spectrum_k

wp.set_module_options(KERNEL_OPTIONS)

SPECTRUM_FILE_VERSION = 1
"""Version tag of :meth:`SpectralOcean.save_spectrum` files; other versions are refused."""


# --------------------------------------------------------------------------------------------
# kernels (the step's kernels are in .ocean_step)


@wp.kernel
def init_spectrum(
    spec: SpectrumParams,
    patch: wp.array(dtype=float),
    patch64: wp.array(dtype=wp.float64),
    band_lo: wp.array(dtype=float),
    band_hi: wp.array(dtype=float),
    n: int,
    seed: int,
    omega_quantum: wp.float64,
    h0: wp.array3d(dtype=wp.vec2),
    omega: wp.array3d(dtype=wp.float64),
):
    """h0(k) and omega(k) (float64) per cascade and mode; zero outside the cascade's band and at Nyquist."""
    c, m, l = wp.tid()
    i = mode_index(m, n)
    j = mode_index(l, n)
    dk = 2.0 * wp.pi / patch[c]
    kv = wp.vec2(float(i) * dk, float(j) * dk)
    k = wp.length(kv)
    h0[c, m, l] = wp.vec2(0.0)
    omega[c, m, l] = wp.float64(0.0)
    if i == -n / 2 or j == -n / 2 or k < band_lo[c] or k >= band_hi[c] or k == 0.0:
        return
    # hash the wave vector, not the array index: the same (seed, cascade, i, j) at any N
    state = wp.rand_init(seed, ((c * 4099 + (i + 2048)) * 4099) + (j + 2048))
    xr = wp.randn(state)
    xi = wp.randn(state)
    amp = 0.5 * wp.sqrt(wp.max(spectrum_k(spec, kv), 0.0)) * dk
    h0[c, m, l] = wp.vec2(xr, xi) * amp
    fi = wp.float64(i)
    fj = wp.float64(j)
    k64 = wp.sqrt(fi * fi + fj * fj) * (TWO_PI / patch64[c])
    w = dispersion64(k64, wp.float64(spec.depth), wp.float64(spec.g))
    if omega_quantum > wp.float64(0.0):
        w = wp.floor(w / omega_quantum) * omega_quantum
    omega[c, m, l] = w




@wp.kernel
def h0_energy(h0: wp.array3d(dtype=wp.vec2), out: wp.array2d(dtype=wp.float64)):
    """out[c, m] = sum_l |h0[c, m, l]|^2 in float64 (one thread per row: the same order everywhere)."""
    c, m = wp.tid()
    acc = wp.float64(0.0)
    for l in range(h0.shape[2]):
        a = h0[c, m, l]
        acc += wp.float64(a[0]) * wp.float64(a[0]) + wp.float64(a[1]) * wp.float64(a[1])
    out[c, m] = acc


@wp.kernel
def scale_h0(h0: wp.array3d(dtype=wp.vec2), factor: float):
    c, m, l = wp.tid()
    h0[c, m, l] = h0[c, m, l] * factor


# --------------------------------------------------------------------------------------------
# the model


def cascade_bands(patch_sizes, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Non-overlapping wave-number bands [lo_c, hi_c) per cascade (patches sorted large to small)."""
    sizes = np.asarray(patch_sizes, dtype=np.float64)
    lo = np.zeros(len(sizes))
    hi = np.full(len(sizes), np.inf)
    for c in range(1, len(sizes)):
        fundamental = 2.0 * np.pi / sizes[c]
        nyquist_prev = np.pi * n / sizes[c - 1]
        edge = math.sqrt(fundamental * nyquist_prev)
        lo[c] = edge
        hi[c - 1] = edge
    return lo, hi


@register_model("spectral")
class SpectralOcean(WaveModel):
    """FFT ocean: a :class:`~warpwater.waves.spectrum.Spectrum` synthesised on N x N grids per cascade.

    Args:
        spectrum: the directional spectrum (wind, fetch or Hs/Tp, depth, spreading, swell).
        resolution: N, a power of two in [64, 1024] (the same for every cascade).
        patch_sizes: cascade patch sides L_c [m], strictly decreasing; each ratio
            L_{c-1} / L_c must be < N / 2 so the bands can be split.
        choppiness: lambda >= 0 scaling the horizontal displacement (0 = height field).
        seed: random seed of the sea (int >= 0).
        loop_period: T [s] > 0 to make the sea periodic in time, or None.
        foam_threshold: J below this injects foam; foam_decay: e-folding time [s] of foam;
        foam_gain: foam per unit of (threshold - J).
        max_folded_fraction: refuse a choppiness that folds (J <= 0) more than this fraction of
            any cascade's texels at t = 0 (the error reports the measured fraction).
        match_hs: scale the synthesised h0 by one factor so this patch's realised height variance
            2 sum_k |h0|^2 (all cascades; the spatial variance averaged over time) equals
            (spectrum.significant_height / 4)^2. Off by default: one seed's variance scatters around
            the spectrum's (docs/ocean.md: ~9 % on H_s for a 400 m patch of a Tp = 8 s sea).
        device: where the spectrum and maps live; sampling or updating on another device moves
            them there (one device at a time).
    """

    Params = OceanParams
    sample = ocean_sample
    has_foam = True
    GridParams = TexelGrid
    sample_grid = ocean_sample_grid
    """``sample_grid(params, grid, xz, v, t)``: :attr:`sample` at vertex v of a regular grid whose
    vertices sit on texels (:meth:`texel_grid`), reading those texels directly."""

    def __init__(self, spectrum: Spectrum | None = None, resolution: int = 256, patch_sizes=(400.0,),
                 choppiness: float = 1.0, seed: int = 0, loop_period: float | None = None,
                 foam_threshold: float = 0.3, foam_decay: float = 2.0, foam_gain: float = 2.0,
                 max_folded_fraction: float = 0.5, match_hs: bool = False, device=None):
        super().__init__()
        self.spectrum = spectrum if spectrum is not None else Spectrum()
        if not isinstance(self.spectrum, Spectrum):
            raise WarpwaterError(f"spectrum must be a warpwater Spectrum, got {type(spectrum).__name__}")
        self.resolution = check_power_of_two("resolution", resolution, MIN_RESOLUTION, MAX_RESOLUTION)
        sizes = np.atleast_1d(check_positive("patch_sizes", patch_sizes)).astype(np.float64)
        if sizes.ndim != 1 or not 1 <= len(sizes) <= 8:
            raise WarpwaterError(f"patch_sizes must hold 1 to 8 patch sides [m], got {patch_sizes!r}")
        if np.any(np.diff(sizes) >= 0):
            raise WarpwaterError(f"patch_sizes must be strictly decreasing (largest cascade first), got {sizes}")
        ratios = sizes[:-1] / sizes[1:]
        if np.any(ratios >= self.resolution / 2):
            raise WarpwaterError(f"patch_sizes ratios L[c-1]/L[c] must be < resolution/2 = {self.resolution // 2} "
                                 f"so the cascade bands can be split, got {ratios}")
        self.patch_sizes = sizes
        self.choppiness = float(check_range("choppiness", choppiness, 0.0, 4.0))
        self.seed = check_int("seed", seed, 0, 2**31 - 1)
        self.loop_period = None if loop_period is None else float(check_positive("loop_period", loop_period))
        self.foam_threshold = float(check_range("foam_threshold", foam_threshold, -1.0, 2.0))
        self.foam_decay = float(check_positive("foam_decay", foam_decay))
        self.foam_gain = float(check_positive("foam_gain", foam_gain))
        if not isinstance(match_hs, (bool, np.bool_)):
            raise WarpwaterError(f"match_hs must be True or False, got {match_hs!r}")
        self.match_hs = bool(match_hs)
        self.band_lo, self.band_hi = cascade_bands(sizes, self.resolution)
        self._allocate(resolve_device(device))
        limit = float(check_range("max_folded_fraction", max_folded_fraction, 0.0, 1.0))
        folded = self.folded_fraction
        if folded.max() > limit:
            raise WarpwaterError(
                f"choppiness = {self.choppiness:g} folds the surface over (Jacobian <= 0) on "
                f"{100 * folded.max():.1f}% of cascade {int(folded.argmax())} (allowed: {100 * limit:.0f}%); "
                f"lower choppiness or raise max_folded_fraction")

    def _allocate(self, device):
        """Allocate the spectrum, FFT channels and maps on ``device`` and synthesise h0 there (the
        hashed h0 is identical on every device; a loaded spectrum is carried over)."""
        carried = None
        if getattr(self, "h0", None) is not None:
            carried = (self.h0.numpy(), self.omega.numpy())
        self.device = d = device
        c, n = len(self.patch_sizes), self.resolution
        sizes = self.patch_sizes
        shape = (c, n, n)
        self.h0 = wp.zeros(shape, dtype=wp.vec2, device=d)
        self.omega = wp.zeros(shape, dtype=wp.float64, device=d)
        self._spectral = wp.zeros((CHANNELS * c, n, n), dtype=wp.vec2, device=d)
        self._fields = wp.zeros((CHANNELS * c, n, n), dtype=wp.vec2, device=d)
        self._ffts: dict[int, FFT2D] = {}  # channels per run -> plan of batch channels * C (made on use)
        self._patch = wp.array(sizes.astype(np.float32), dtype=float, device=d)
        self._patch64 = wp.array(sizes, dtype=wp.float64, device=d)
        self._maps = OceanParams()
        self._maps.displacement = wp.zeros(shape, dtype=wp.vec3, device=d)
        self._maps.ddx = wp.zeros(shape, dtype=wp.vec3, device=d)
        self._maps.ddz = wp.zeros(shape, dtype=wp.vec3, device=d)
        self._maps.velocity = wp.zeros(shape, dtype=wp.vec3, device=d)
        self._maps.foam = wp.zeros(shape, dtype=float, device=d)
        self._maps.inv_patch = wp.array((1.0 / sizes).astype(np.float32), dtype=float, device=d)
        self._maps.cascades = c
        self._maps.n = n
        self._folded = wp.zeros((c, n), dtype=int, device=d)
        self._params_cache.clear()
        self.time = None
        self._fresh = frozenset()  # the outputs the maps hold for self.time
        self._foam_time = None  # time of the last foam update (its decay runs from there)
        if carried is None:
            self._init_spectrum()
        else:
            self.h0.assign(wp.array(carried[0], dtype=wp.vec2, device=d))
            self.omega.assign(wp.array(carried[1], dtype=wp.float64, device=d))
        self.update(0.0)

    # -- spectrum ---------------------------------------------------------------------------------
    def _init_spectrum(self):
        c, n = len(self.patch_sizes), self.resolution
        quantum = 0.0 if self.loop_period is None else 2.0 * math.pi / self.loop_period
        lo = wp.array(self.band_lo.astype(np.float32), dtype=float, device=self.device)
        hi = wp.array(np.minimum(self.band_hi, 3.0e38).astype(np.float32), dtype=float, device=self.device)
        wp.launch(init_spectrum, (c, n, n), device=self.device,
                  inputs=[self.spectrum.params(), self._patch, self._patch64, lo, hi, n, self.seed,
                          wp.float64(quantum)],
                  outputs=[self.h0, self.omega])
        if self.match_hs:
            realised = float(self.discrete_m0().sum())
            if realised <= 0.0:
                raise WarpwaterError("match_hs: this ocean's patches hold no wave energy (no mode of the "
                                     "spectrum lies in the resolved band); change patch_sizes or resolution")
            factor = math.sqrt(self.spectrum.m0() / realised)
            wp.launch(scale_h0, (c, n, n), inputs=[self.h0, factor], device=self.device)

    def save_spectrum(self, path) -> str:
        """Write h0 and omega with the model's settings to ``path`` (.npz), atomically."""
        def write(tmp):
            with open(tmp, "wb") as f:
                np.savez(f, version=SPECTRUM_FILE_VERSION, h0=self.h0.numpy(), omega=self.omega.numpy(),
                         patch_sizes=self.patch_sizes, resolution=self.resolution, seed=self.seed)

        with atomic_output(path, "spectrum path") as tmp:
            write(tmp)
        return str(path)

    def load_spectrum(self, path) -> None:
        """Replace h0 and omega by those of a :meth:`save_spectrum` file (same resolution and cascades)."""
        try:
            data = np.load(path)
        except (OSError, ValueError) as exc:
            raise WarpwaterError(f"spectrum file {path!r} cannot be read: {exc}") from None
        with data:
            version = int(data["version"]) if "version" in data else -1
            if version != SPECTRUM_FILE_VERSION:
                raise WarpwaterError(f"spectrum file {path!r} has format version {version}; this warpwater reads "
                                     f"version {SPECTRUM_FILE_VERSION}. Regenerate it with save_spectrum().")
            if int(data["resolution"]) != self.resolution or not np.array_equal(data["patch_sizes"], self.patch_sizes):
                raise WarpwaterError(f"spectrum file {path!r} is for resolution {int(data['resolution'])} and patches "
                                     f"{data['patch_sizes']}, this ocean has {self.resolution} and {self.patch_sizes}")
            self.h0.assign(wp.array(data["h0"].astype(np.float32), dtype=wp.vec2, device=self.device))
            self.omega.assign(wp.array(data["omega"].astype(np.float64), dtype=wp.float64, device=self.device))
        self.time = None
        self._foam_time = None

    # -- time stepping ----------------------------------------------------------------------------
    def update(self, t: float, device=None) -> None:
        """Evolve the spectrum to time t [s] (float64: any t, e.g. Unix time, module docstring),
        inverse-FFT and pack the maps of :attr:`required_outputs` (only their channels,
        :data:`.ocean_step.CHANNELS_OF`); foam decays from the last update that computed it.
        Maps of outputs not required keep their last values. A repeated t computes only what is
        missing."""
        if device is not None and resolve_device(device) != self.device:
            self._allocate(resolve_device(device))  # the ocean follows its consumer to another device
        t = float(check_finite("t", t))
        wanted = self.required_outputs
        if self.time is not None and t == self.time:
            wanted = wanted - self._fresh
            if not wanted:
                return
        else:
            self._fresh = frozenset()
        c, n, d = len(self.patch_sizes), self.resolution, self.device
        mask = channel_mask(wanted)
        self._transform(t, mask)
        keep = 0.0
        if "foam" in wanted and self._foam_time is not None:
            keep = math.exp(-abs(t - self._foam_time) / self.foam_decay)
        bits = {"displacement": OUT_DISPLACEMENT, "normal": OUT_NORMAL, "velocity": OUT_VELOCITY, "foam": OUT_FOAM}
        m = self._maps
        launch(pack_maps, (c, n, n), device=d, axis=1,
               inputs=[self._fields, self.choppiness, self.foam_threshold, self.foam_gain, keep,
                       sum(bits[o] for o in wanted)],
               outputs=[m.displacement, m.ddx, m.ddz, m.velocity, m.foam])
        if "foam" in wanted:
            self._foam_time = t
        self.last_channels = tuple(ch for ch in range(CHANNELS) if mask >> ch & 1)
        """The channels (:data:`CHANNELS`) the last update that computed anything evolved and
        transformed."""
        self.time = t
        self._fresh = self._fresh | wanted

    def history_steps(self, dt: float) -> int | None:
        """0 unless foam is computed (then h of the module docstring, for updates ``dt`` [s] apart)."""
        if "foam" not in self.required_outputs:
            return 0
        dt = float(check_positive("dt", dt))
        return int(math.ceil(1.05 * self.foam_decay * math.log(1.0 / FOAM_FLOOR_VALUE) / dt)) + 1

    def reset_history(self) -> None:
        """The next update (at any t, also the current one) computes its foam as a first update:
        its injection alone."""
        self._foam_time = None
        self.time = None

    def _transform(self, t: float, mask: int) -> None:
        """Evolve to t and inverse-FFT the channels of ``mask`` into ``_fields`` (each contiguous
        run of channels, all cascades, in one batched transform)."""
        c, n, d = len(self.patch_sizes), self.resolution, self.device
        phase_t = t if self.loop_period is None else math.fmod(t, self.loop_period)  # exact in float64
        launch(evolve_spectrum, (c, n, n), device=d, axis=1,
               inputs=[self.h0, self.omega, self._patch, n, *map(wp.float64, split_head_tail(phase_t)), mask],
               outputs=[self._spectral])
        for first, count in channel_runs(mask):
            fft = self._ffts.get(count)
            if fft is None:
                fft = self._ffts[count] = FFT2D(n, batch=count * c, device=d)
            rows = slice(first * c, (first + count) * c)
            fft.inverse(self._spectral[rows], self._fields[rows], scale=1.0)

    def _make_params(self, device):
        if device != self.device:
            self._allocate(device)
        if self.time is None:
            self.update(0.0)
        return self._maps

    @property
    def folded_fraction(self) -> np.ndarray:
        """Fraction of texels per cascade where the choppy map folds (J <= 0) at the time of the
        last update (reads back to the host; transforms the Jacobian channels there if that
        update did not need them)."""
        c = len(self.patch_sizes)
        if self.time is not None and not self._fresh & {"normal", "foam"}:
            self._transform(self.time, channel_mask(["foam"]))  # fields only: the maps are untouched
        wp.launch(count_folded, (c, self.resolution), inputs=[self._fields, self.choppiness], outputs=[self._folded],
                  device=self.device)
        return self._folded.numpy().sum(axis=1) / float(self.resolution**2)

    def foam_at(self, rest_xz, out=None) -> wp.array:
        """Foam coverage in [0, 1] at rest points (device array), from the last update."""
        if isinstance(rest_xz, wp.array) and rest_xz.device != self.device:
            self._allocate(rest_xz.device)
        if not isinstance(rest_xz, wp.array):
            rest_xz = wp.array(np.asarray(rest_xz, dtype=np.float32), dtype=wp.vec2, device=self.device)
        if out is None:
            out = wp.empty(rest_xz.shape[0], dtype=float, device=self.device)
        launch(sample_foam_points, rest_xz.shape[0], inputs=[self.params(self.device), rest_xz], outputs=[out],
               device=self.device)
        return out

    def texel_grid(self, origin, spacing, nx: int, device=None, always: bool = False) -> "TexelGrid | None":
        """For a regular grid of world rest points x = origin + (i, j) spacing (i < ``nx``; x, z
        in float64), the :class:`~warpwater.waves.ocean_maps.TexelGrid` that lets
        :attr:`sample_grid` and :meth:`foam_on_grid` read the texels the vertices sit on, or
        None if no cascade's texels coincide with the grid (module ``ocean_maps``; ``always``: a
        grid that samples every cascade bilinearly then)."""
        return texel_grid(self.patch_sizes, self.resolution, origin, spacing, nx, resolve_device(device), always)

    def foam_on_grid(self, grid: TexelGrid, rest_xz: wp.array, out: wp.array) -> wp.array:
        """:meth:`foam_at` for the vertices of a :meth:`texel_grid` grid (their rest points
        ``rest_xz``), aligned cascades read directly."""
        if rest_xz.device != self.device:
            self._allocate(rest_xz.device)
        launch(sample_foam_grid, rest_xz.shape[0], inputs=[self.params(self.device), grid, rest_xz], outputs=[out],
               device=self.device)
        return out

    def height_at(self, world_xz, t: float | None = None):
        """Height, velocity and normal under world points, inverting the choppy displacement
        (x0 + d_xz(x0) = x, Newton iterations of ``warpwater.bodies.water_query.height_at``).

        Returns ``(result, residual)``: the :class:`~warpwater.bodies.water_query.WaterQueryResult`
        and the max horizontal residual |x0 + d_xz(x0) - x| [m] (read back)."""
        from ..bodies.water_query import query_water

        t = self.time if t is None else t
        self.require(("displacement", "normal", "velocity"))  # what query_water reads
        self.update(0.0 if t is None else t)
        res = query_water(self, world_xz, self.time, device=self.device)
        x0 = res.rest_xz.numpy().astype(np.float64)
        d = self.evaluate(res.rest_xz, self.time, device=self.device).displacement.numpy()
        target = world_xz.numpy() if isinstance(world_xz, wp.array) else np.asarray(world_xz, dtype=np.float64)
        residual = np.abs(x0 + d[:, [0, 2]] - target).max() if len(x0) else 0.0
        return res, float(residual)

    # -- bookkeeping ---------------------------------------------------------------------------------
    def discrete_m0(self) -> np.ndarray:
        """Time-averaged height variance per cascade of this realisation, 2 sum_k |h0(k)|^2 [m^2]
        (its expectation over seeds is sum_k S(k) dk^2 over the cascade's band)."""
        c, n = len(self.patch_sizes), self.resolution
        rows = wp.empty((c, n), dtype=wp.float64, device=self.device)
        wp.launch(h0_energy, (c, n), inputs=[self.h0], outputs=[rows], device=self.device)
        return rows.numpy().sum(axis=1) * 2.0

    def memory_bytes(self) -> int:
        """Device bytes per cascade (spectrum, FFT channels and scratch, maps)."""
        n2 = self.resolution**2
        # h0 (vec2) + omega (float64) + 6 complex channels in 4 arrays (spectrum, fields, FFT scratch
        # and output) + 4 vec3 maps + foam
        per_texel = 8 + 8 + CHANNELS * 8 * 4 + 4 * 12 + 4
        return per_texel * n2

    def to_attributes(self):
        attrs = self.spectrum.to_attributes()
        attrs.update(fft_resolution=self.resolution, cascades=self.patch_sizes, choppiness=self.choppiness,
                     seed=self.seed, foam_threshold=self.foam_threshold, foam_decay=self.foam_decay)
        if self.loop_period is not None:
            attrs["loop_period"] = self.loop_period
        if self.match_hs:
            attrs["match_hs"] = True
        return attrs

    @classmethod
    def from_attributes(cls, attrs):
        from .base import reject_unknown

        attrs = dict(attrs)
        spec_keys = {"spectrum": "kind", "wind_speed": "wind_speed", "direction": "direction", "fetch": "fetch",
                     "hs": "hs", "tp": "tp", "gamma": "gamma", "depth": "depth", "spreading": "spreading",
                     "spread_s": "spread_s", "amplitude": "amplitude", "cutoff": "cutoff"}
        spec_kw = {v: attrs.pop(k) for k, v in spec_keys.items() if k in attrs}
        swell_keys = ("swell_hs", "swell_tp", "swell_direction", "swell_spread_s")
        if any(k in attrs for k in swell_keys):
            sw = {k[len("swell_"):]: attrs.pop(k) for k in swell_keys if k in attrs}
            if "hs" not in sw or "tp" not in sw:
                raise WarpwaterError("a spectral ocean's swell needs warpwater:swell_hs and warpwater:swell_tp")
            spec_kw["swell"] = Swell(**sw)
        model_keys = ("fft_resolution", "cascades", "choppiness", "seed", "loop_period", "foam_threshold", "foam_decay",
                      "match_hs")
        kw = {k: attrs.pop(k) for k in model_keys if k in attrs}
        reject_unknown("spectral", attrs, tuple(spec_keys) + swell_keys + model_keys)
        if "cascades" in kw:
            kw["patch_sizes"] = kw.pop("cascades")
        if "fft_resolution" in kw:
            kw["resolution"] = kw.pop("fft_resolution")
        return cls(Spectrum(**spec_kw), **kw)

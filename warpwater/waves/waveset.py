"""Wave sets: per-wave parameters on the host, and generators from physical inputs.

A :class:`WaveSet` holds N waves of eq. (4) of the survey,
W_i(x, z, t) = A_i f(k_i D_i . (x, z) - omega_i t + phi_i), with wavelength L_i (k_i = 2 pi / L_i),
amplitude A_i, unit travel direction D_i, phase speed S_i (omega_i = S_i k_i) and phase phi_i.
(The survey writes "+ t phi_i"; we use "- omega t" so that D_i is the direction of travel.)
"""

from dataclasses import dataclass, field

import numpy as np

from ..core import GRAVITY, WarpwaterError, check_int, check_positive, check_range, unit_directions


def deep_water_speed(wavelength):
    """Phase speed from the deep-water dispersion relation omega^2 = g k: S = sqrt(g L / 2 pi) [m/s]."""
    wavelength = check_positive("wavelength", wavelength)
    return np.sqrt(GRAVITY * wavelength / (2.0 * np.pi))


@dataclass
class WaveSet:
    """N waves: arrays of shape (N,) (``direction``: (N, 2) unit vectors, or angles [deg] of shape (N,)).

    ``speed`` defaults to the deep-water phase speed of each wavelength; ``phase`` to zero.
    """

    wavelength: np.ndarray
    amplitude: np.ndarray
    direction: np.ndarray
    speed: np.ndarray | None = None
    phase: np.ndarray | None = None
    steepness: np.ndarray | None = field(default=None)
    """Gerstner steepness Q_i per wave (ignored by sum-of-sines)."""

    def __post_init__(self):
        self.wavelength = np.atleast_1d(check_positive("wavelength", self.wavelength)).astype(np.float64)
        n = self.wavelength.shape[0]
        if self.wavelength.ndim != 1 or n == 0:
            raise WarpwaterError(f"wavelength must be a non-empty 1-D array, got shape {self.wavelength.shape}")
        self.amplitude = self._per_wave("amplitude", check_positive("amplitude", self.amplitude))
        self.direction = unit_directions("direction", np.broadcast_to(self.direction, (n,)) if np.ndim(self.direction) == 0 else self.direction)
        if self.direction.shape != (n, 2):
            raise WarpwaterError(f"direction must have one entry per wave ({n}), got shape {self.direction.shape}")
        self.speed = deep_water_speed(self.wavelength) if self.speed is None else self._per_wave(
            "speed", check_range("speed", self.speed))
        self.phase = np.zeros(n) if self.phase is None else self._per_wave("phase", check_range("phase", self.phase))
        if self.steepness is not None:
            self.steepness = self._per_wave("steepness", check_range("steepness", self.steepness, 0.0))

    def _per_wave(self, name, arr):
        arr = np.asarray(arr, dtype=np.float64)
        n = self.wavelength.shape[0]
        if arr.ndim == 0:
            return np.full(n, float(arr))
        if arr.shape != (n,):
            raise WarpwaterError(f"{name} must be a scalar or have one entry per wave ({n}), got shape {arr.shape}")
        return arr

    def __len__(self):
        return self.wavelength.shape[0]

    def rows(self, struct_type, t0: float = 0.0) -> np.ndarray:
        """The waves as a numpy record array of ``struct_type`` (a per-wave @wp.struct), filling
        the fields it declares among wavenumber, angular_frequency, amplitude, phase, steepness,
        direction. ``phase`` is anchored at time ``t0`` [s]: phi_i - omega_i t0 reduced to
        (-pi, pi] in float64 (:func:`~warpwater.waves.base.anchored_phase`), so a kernel given the
        local time tau = t - t0 evaluates theta_i = k_i D_i . x - omega_i tau + phi_i'."""
        from .base import anchored_phase

        rows = np.zeros(len(self), dtype=struct_type.numpy_dtype())
        for name in rows.dtype.names:
            rows[name] = anchored_phase(self.phase, self.angular_frequency, t0) if name == "phase" \
                else getattr(self, name)
        return rows

    def device_rows(self, struct_type, device, t0: float = 0.0):
        """:meth:`rows` as a ``wp.array`` of ``struct_type`` on ``device``."""
        import warp as wp

        return wp.array(self.rows(struct_type, t0), dtype=struct_type, device=device)

    def write_rows(self, out, struct_type, t0: float) -> None:
        """Rewrite the device array ``out`` (from :meth:`device_rows`) in place, anchored at ``t0``."""
        import warp as wp

        wp.copy(out, wp.array(self.rows(struct_type, t0), dtype=struct_type, device="cpu"))

    @property
    def wavenumber(self) -> np.ndarray:
        """k_i = 2 pi / L_i [rad/m] (the survey's omega_i)."""
        return 2.0 * np.pi / self.wavelength

    @property
    def angular_frequency(self) -> np.ndarray:
        """omega_i = S_i k_i [rad/s] (the survey's phi_i)."""
        return self.speed * self.wavenumber


def pierson_moskowitz(omega, wind_speed):
    """Pierson-Moskowitz spectrum S(omega) = alpha g^2 / omega^5 exp(-beta (omega_0 / omega)^4) [m^2 s].

    alpha = 0.0081, beta = 0.74, omega_0 = g / U_19.5 with ``wind_speed`` U_19.5 [m/s] at 19.5 m.
    """
    omega = np.asarray(omega, dtype=np.float64)
    omega0 = GRAVITY / wind_speed
    return 0.0081 * GRAVITY**2 / omega**5 * np.exp(-0.74 * (omega0 / omega) ** 4)


def pierson_moskowitz_m0(wind_speed):
    """Zeroth moment of the PM spectrum, m0 = alpha g^2 / (4 beta omega_0^4) [m^2]; Hs = 4 sqrt(m0)."""
    omega0 = GRAVITY / wind_speed
    return 0.0081 * GRAVITY**2 / (4.0 * 0.74 * omega0**4)


def wind_waves(wind_speed: float = 8.0, direction: float = 0.0, spread: float = 30.0, count: int = 8,
               seed: int = 0, band=(0.7, 3.0), steepness: float | None = None) -> WaveSet:
    """A wave set for a fully developed sea from wind speed, direction and directional spread.

    Angular frequencies omega_i are spaced evenly over ``band`` x omega_p, omega_p = 0.877 g / U
    (the Pierson-Moskowitz peak); amplitudes A_i = sqrt(2 S(omega_i) d_omega) from
    :func:`pierson_moskowitz`, so sum A_i^2 / 2 approximates the band's share of m0. Wavelengths and
    speeds follow the deep-water dispersion relation omega^2 = g k: k_i = omega_i^2 / g,
    S_i = g / omega_i. Directions are drawn from a cos^2 lobe of half-width ``spread`` [deg]
    around ``direction`` [deg, 0 = +x, 90 = +z]; phases uniformly. With ``steepness`` (total
    Gerstner steepness, sum Q_i k_i A_i, in (0, 1]) each wave gets Q_i = steepness / (k_i A_i N),
    as in GPU Gems, so every wave contributes steepness / N to the fold bound, capped at Q_i = 1
    (circular orbits; larger Q has no physical meaning), so the sum may fall below ``steepness``.

    Args:
        wind_speed: U_19.5 [m/s], > 0.
        direction: mean travel direction [deg].
        spread: half-width of the directional lobe [deg], in [0, 180].
        count: number of waves N >= 1.
        seed: random seed for directions and phases.
        band: (low, high) multiples of the peak frequency, 0 < low < high.
    """
    wind_speed = float(check_positive("wind_speed", wind_speed))
    direction = float(check_range("direction", direction))
    spread = float(check_range("spread", spread, 0.0, 180.0))
    count = check_int("count", count, 1, 4096)
    band = check_positive("band", band)
    if band.shape != (2,) or band[0] >= band[1]:
        raise WarpwaterError(f"band must be (low, high) with 0 < low < high, got {band}")
    rng = np.random.default_rng(seed)
    omega_p = 0.877 * GRAVITY / wind_speed
    edges = np.linspace(band[0], band[1], count + 1) * omega_p
    omega = 0.5 * (edges[1:] + edges[:-1])
    d_omega = np.diff(edges)
    amplitude = np.sqrt(2.0 * pierson_moskowitz(omega, wind_speed) * d_omega)
    k = omega**2 / GRAVITY
    # cos^2 lobe by rejection: accept theta in [-spread, spread] with probability cos^2(pi theta / (2 spread))
    angles = np.empty(count)
    filled = 0
    while filled < count:
        cand = rng.uniform(-1.0, 1.0, size=4 * count)
        keep = cand[rng.uniform(size=cand.size) < np.cos(0.5 * np.pi * cand) ** 2]
        take = min(count - filled, keep.size)
        angles[filled:filled + take] = keep[:take]
        filled += take
    angles = direction + spread * angles
    phase = rng.uniform(0.0, 2.0 * np.pi, size=count)
    q = None
    if steepness is not None:
        steepness = float(check_range("steepness", steepness, 0.0, 1.0, lo_open=True))
        # at most 1 per wave: Q = 1 is the circular orbit of a true trochoid
        q = np.minimum(steepness / (k * amplitude * count), 1.0)
    return WaveSet(wavelength=2.0 * np.pi / k, amplitude=amplitude, direction=angles,
                   speed=GRAVITY / omega, phase=phase, steepness=q)


def fbm_waves(octaves: int = 8, wavelength: float = 20.0, amplitude: float = 0.3,
              amplitude_gain: float = 0.82, frequency_gain: float = 1.18, direction: float = 0.0,
              spread: float = 180.0, seed: int = 0, speed_scale: float = 1.0) -> WaveSet:
    """Fractal Brownian motion octaves for sum of sines (survey section III.A, [19], [20]).

    Octave i has amplitude A g_a^i and wavelength L / g_f^i (g_a < 1, g_f > 1), a random direction
    within +-``spread`` [deg] of ``direction``, a random phase, and the deep-water speed of its
    wavelength times ``speed_scale``.
    """
    octaves = check_int("octaves", octaves, 1, 256)
    wavelength = float(check_positive("wavelength", wavelength))
    amplitude = float(check_positive("amplitude", amplitude))
    amplitude_gain = float(check_range("amplitude_gain", amplitude_gain, 0.0, 1.0, lo_open=True, hi_open=True))
    frequency_gain = float(check_range("frequency_gain", frequency_gain, 1.0, None, lo_open=True))
    spread = float(check_range("spread", spread, 0.0, 180.0))
    speed_scale = float(check_positive("speed_scale", speed_scale, allow_zero=True))
    rng = np.random.default_rng(seed)
    i = np.arange(octaves)
    lengths = wavelength / frequency_gain**i
    return WaveSet(wavelength=lengths, amplitude=amplitude * amplitude_gain**i,
                   direction=direction + rng.uniform(-spread, spread, size=octaves),
                   speed=speed_scale * deep_water_speed(lengths),
                   phase=rng.uniform(0.0, 2.0 * np.pi, size=octaves))

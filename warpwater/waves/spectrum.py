"""Ocean wave spectra, directional spreading and dispersion (survey III.C; Tessendorf 2001).

Everything the spectral ocean evaluates per wave vector is a ``@wp.func`` here; the host-side
:class:`Spectrum` validates the physical inputs and fills :class:`SpectrumParams`.

Dispersion (finite depth h): omega(k) = sqrt(g k tanh(k h)), deep water omega^2 = g k.

Frequency spectra S(omega) [m^2 s]:

* Pierson-Moskowitz: S = alpha g^2 omega^-5 exp(-beta (omega_0 / omega)^4), alpha = 0.0081,
  beta = 0.74, omega_0 = g / U_19.5; or from Hs, Tp: S = 5/16 Hs^2 omega_p^4 omega^-5
  exp(-5/4 (omega_p / omega)^4), omega_p = 2 pi / Tp.
* JONSWAP: S = alpha g^2 omega^-5 exp(-5/4 (omega_p / omega)^4) gamma^r,
  r = exp(-(omega - omega_p)^2 / (2 sigma^2 omega_p^2)), sigma = 0.07 (omega <= omega_p) or 0.09;
  fetch form alpha = 0.076 (U^2 / (g F))^0.22, omega_p = 22 (g^2 / (U F))^(1/3), gamma = 3.3;
  Hs/Tp form: S = N PM(Hs, Tp) gamma^r Phi with N = 1 / I exact, where
  I = 5 omega_p^4 integral omega^-5 exp(-5/4 (omega_p / omega)^4) gamma^r Phi d omega (float64
  quadrature once per spectrum, :func:`shape_integral`), so 4 sqrt(m0) = Hs for every gamma and
  depth (the approximation N ~ 1 - 0.287 ln gamma is 2.4e-3 off at gamma 3.3 and gives Hs 22 %
  low at gamma 20). With a finite depth, Hs is that of the spectrum with the TMA factor Phi applied
  (the local sea); the wind/fetch forms are attenuated by Phi instead.
* TMA finite-depth factor Phi(omega_h), omega_h = omega sqrt(h / g) (Kitaigorodskii):
  Phi = omega_h^2 / 2 (omega_h <= 1), 1 - (2 - omega_h)^2 / 2 (1 < omega_h < 2), 1 (omega_h >= 2).

Directional spreading D(theta; omega), each integrating to 1 over theta in (-pi, pi]:

* cos-2s (Longuet-Higgins): D = Q(s) |cos(theta / 2)|^(2 s), Q(s) = 2^(2s-1) / pi
  Gamma(s+1)^2 / Gamma(2s+1), with a constant s;
* Hasselmann: the same lobe with s(omega) = 6.97 (omega / omega_p)^4.06 (omega <= omega_p) or
  9.77 (omega / omega_p)^mu, mu = -2.33 - 1.45 (U omega_p / g - 1.17); in the Hs/Tp form without a
  wind speed, U is the equivalent U_10 of the JONSWAP fetch laws: alpha = 0.076 (U omega_p / (22 g))^0.66
  solved for U, with alpha = N 5/16 Hs^2 omega_p^4 / g^2 the spectrum's tail level (S -> alpha g^2 omega^-5),
  alpha raised to 0.0081 (fully developed) for older seas;
* Phillips: D = cos^2(theta) / pi (Tessendorf's |k^ . w^|^2, normalised).

The wave-number spectrum over the (k_x, k_z) plane is S(k) = S(omega) D(theta) (d omega / d k) / k
[m^4], so m0 = integral S(k) d^2k = integral S(omega) d omega. Tessendorf's Phillips spectrum is
defined in k directly: P(k) = A exp(-1 / (k L)^2) / k^4 |k^ . w^|^2 exp(-k^2 l^2), L = U^2 / g.
An optional swell adds a second, narrow JONSWAP(Hs, Tp, gamma 3.3) lobe with its own direction and
s, normalised exactly like the wind sea. :meth:`Spectrum.m0` is the float64 variance of the whole
spectrum (Phillips: pi A L^2 / 2 integral_0^inf exp(-u - (l / L)^2 / u) du).
"""

import functools
import math
from dataclasses import dataclass, field

import numpy as np
import warp as wp

from ..core import GRAVITY, KERNEL_OPTIONS, WarpwaterError, check_choice, check_finite, check_positive, check_range

wp.set_module_options(KERNEL_OPTIONS)

SPECTRA = ("phillips", "pierson_moskowitz", "jonswap")
SPREADINGS = ("cos2s", "hasselmann", "phillips")
KIND_PHILLIPS, KIND_PM, KIND_JONSWAP = 0, 1, 2
SPREAD_COS2S, SPREAD_HASSELMANN, SPREAD_PHILLIPS = 0, 1, 2
DEFAULT_WIND_SPEED = 10.0
"""U [m/s] of the wind/fetch forms and Phillips when ``wind_speed`` is not given."""
SWELL_GAMMA = wp.constant(3.3)
PHILLIPS_ALPHA = 0.0081
"""Phillips' constant of a fully developed sea (Pierson-Moskowitz alpha)."""


@wp.struct
class SpectrumParams:
    kind: int
    spreading: int
    g: float
    depth: float  # <= 0: infinite
    wind_speed: float
    wind_dir: wp.vec2
    alpha: float  # PM/JONSWAP energy scale (or Phillips amplitude A)
    omega_p: float
    gamma: float
    hs_form: int  # 1: PM/JONSWAP in the Hs/Tp form (alpha unused), 0: wind/fetch form
    hs: float
    hs_norm: float  # N = 1 / I of the Hs/Tp form (float64 quadrature on the host)
    spread_s: float
    cutoff: float  # Phillips small-wave suppression length l [m]
    swell_hs: float  # 0: no swell
    swell_omega_p: float
    swell_dir: wp.vec2
    swell_s: float
    swell_norm: float  # N of the swell lobe


# --------------------------------------------------------------------------------------------
# dispersion


@wp.func
def dispersion(k: float, depth: float, g: float) -> float:
    """omega = sqrt(g k tanh(k h)); deep water (h <= 0 or k h > 20): sqrt(g k)."""
    if depth <= 0.0 or k * depth > 20.0:
        return wp.sqrt(g * k)
    return wp.sqrt(g * k * wp.tanh(k * depth))


@wp.func
def dispersion_derivative(k: float, depth: float, g: float) -> float:
    """d omega / d k = g (tanh(k h) + k h sech^2(k h)) / (2 omega) (deep: g / (2 omega))."""
    if k <= 0.0:
        return 0.0
    if depth <= 0.0 or k * depth > 20.0:
        return 0.5 * wp.sqrt(g / k)
    th = wp.tanh(k * depth)
    om = wp.sqrt(g * k * th)
    return g * (th + k * depth * (1.0 - th * th)) / (2.0 * om)


# --------------------------------------------------------------------------------------------
# 1-D spectra


@wp.func
def pm_hs_tp(omega: float, hs: float, omega_p: float) -> float:
    """Pierson-Moskowitz in the Hs/Tp form: 5/16 Hs^2 omega_p^4 omega^-5 exp(-5/4 (omega_p/omega)^4)."""
    if omega <= 0.0:
        return 0.0
    r = omega_p / omega
    return 0.3125 * hs * hs * omega_p * omega_p * omega_p * omega_p / wp.pow(omega, 5.0) * wp.exp(-1.25 * r * r * r * r)


@wp.func
def jonswap_peak(omega: float, omega_p: float, gamma: float) -> float:
    """Peak enhancement gamma^r, r = exp(-(omega - omega_p)^2 / (2 sigma^2 omega_p^2))."""
    sigma = 0.07
    if omega > omega_p:
        sigma = 0.09
    d = (omega - omega_p) / (sigma * omega_p)
    return wp.pow(gamma, wp.exp(-0.5 * d * d))


@wp.func
def tma_factor(omega: float, depth: float, g: float) -> float:
    """Kitaigorodskii depth attenuation Phi(omega_h), omega_h = omega sqrt(h / g); 1 in deep water."""
    if depth <= 0.0:
        return 1.0
    wh = omega * wp.sqrt(depth / g)
    if wh <= 1.0:
        return 0.5 * wh * wh
    if wh < 2.0:
        return 1.0 - 0.5 * (2.0 - wh) * (2.0 - wh)
    return 1.0


@wp.func
def spectrum_omega(p: SpectrumParams, omega: float) -> float:
    """Wind-sea frequency spectrum S(omega) [m^2 s] (PM or JONSWAP; 0 for Phillips), TMA included."""
    if omega <= 0.0 or p.kind == 0:
        return 0.0
    s = float(0.0)
    if p.hs_form == 1:
        s = pm_hs_tp(omega, p.hs, p.omega_p) * p.hs_norm
        if p.kind == 2:
            s = s * jonswap_peak(omega, p.omega_p, p.gamma)
    else:
        g = p.g
        base = p.alpha * g * g / wp.pow(omega, 5.0)
        if p.kind == 1:
            w0 = g / p.wind_speed
            r = w0 / omega
            s = base * wp.exp(-0.74 * r * r * r * r)
        else:
            r = p.omega_p / omega
            s = base * wp.exp(-1.25 * r * r * r * r) * jonswap_peak(omega, p.omega_p, p.gamma)
    return s * tma_factor(omega, p.depth, p.g)


# --------------------------------------------------------------------------------------------
# directional spreading


@wp.func
def gamma_ratio_half(s: float) -> float:
    """Gamma(s + 1) / Gamma(s + 1/2), s >= 0: upward recurrence to y >= 8, then
    sqrt(y) (1 + 1/(8y) + 1/(128y^2) - 5/(1024y^3) - 21/(32768y^4)) (relative error < 5e-8)."""
    acc = float(1.0)
    y = s
    while y < 8.0:
        acc *= (y + 0.5) / (y + 1.0)
        y += 1.0
    inv = 1.0 / y
    series = 1.0 + inv * (0.125 + inv * (0.0078125 - inv * (0.0048828125 + inv * 0.000640869140625)))
    return acc * wp.sqrt(y) * series


@wp.func
def cos2s_normalization(s: float) -> float:
    """Q(s) = 2^(2s-1) / pi Gamma(s+1)^2 / Gamma(2s+1) = Gamma(s+1) / (2 sqrt(pi) Gamma(s+1/2))
    (Legendre duplication; this form keeps float32 accuracy for large s)."""
    return gamma_ratio_half(s) / (2.0 * wp.sqrt(wp.pi))


@wp.func
def cos2s(theta: float, s: float) -> float:
    """Longuet-Higgins lobe Q(s) |cos(theta / 2)|^(2 s) for theta in (-pi, pi]."""
    c = wp.abs(wp.cos(0.5 * theta))
    return cos2s_normalization(s) * wp.pow(c, 2.0 * s)


@wp.func
def hasselmann_s(omega: float, omega_p: float, wind_speed: float, g: float) -> float:
    """Hasselmann et al. (1980) spreading exponent s(omega)."""
    r = omega / omega_p
    if r <= 1.0:
        return 6.97 * wp.pow(r, 4.06)
    mu = -2.33 - 1.45 * (wind_speed * omega_p / g - 1.17)
    return 9.77 * wp.pow(r, mu)


@wp.func
def spreading(p: SpectrumParams, theta: float, omega: float) -> float:
    """D(theta; omega) of the wind sea, theta measured from the wind direction; integral over theta = 1."""
    if p.spreading == 2:
        c = wp.cos(theta)
        return c * c / wp.pi
    s = p.spread_s
    if p.spreading == 1:
        s = hasselmann_s(omega, p.omega_p, p.wind_speed, p.g)
    return cos2s(theta, s)


@wp.func
def angle_between(k_hat: wp.vec2, d: wp.vec2) -> float:
    return wp.atan2(k_hat[0] * d[1] - k_hat[1] * d[0], wp.dot(k_hat, d))


@wp.func
def spectrum_k(p: SpectrumParams, kvec: wp.vec2) -> float:
    """Directional wave-number spectrum S(k_x, k_z) [m^4]: S(omega) D (d omega / d k) / k, plus swell;
    Tessendorf's Phillips spectrum for ``kind = phillips``."""
    k = wp.length(kvec)
    if k < 1.0e-8:
        return 0.0
    k_hat = kvec / k
    theta = angle_between(k_hat, p.wind_dir)
    result = float(0.0)
    if p.kind == 0:
        big_l = p.wind_speed * p.wind_speed / p.g
        kl = k * big_l
        ang = float(0.0)
        if p.spreading == 2:
            c = wp.cos(theta)
            ang = c * c
        else:
            ang = wp.pi * spreading(p, theta, dispersion(k, p.depth, p.g))
        result = p.alpha * wp.exp(-1.0 / (kl * kl)) / (k * k * k * k) * ang * wp.exp(-k * k * p.cutoff * p.cutoff)
    else:
        omega = dispersion(k, p.depth, p.g)
        result = spectrum_omega(p, omega) * spreading(p, theta, omega) * dispersion_derivative(k, p.depth, p.g) / k
    if p.swell_hs > 0.0:
        omega = dispersion(k, p.depth, p.g)
        sw = pm_hs_tp(omega, p.swell_hs, p.swell_omega_p) * p.swell_norm * jonswap_peak(
            omega, p.swell_omega_p, SWELL_GAMMA) * tma_factor(omega, p.depth, p.g)
        ts = angle_between(k_hat, p.swell_dir)
        result += sw * cos2s(ts, p.swell_s) * dispersion_derivative(k, p.depth, p.g) / k
    return result


# --------------------------------------------------------------------------------------------
# host side

_GL_X, _GL_W = np.polynomial.legendre.leggauss(16)


def _gauss_panels(f, edges) -> float:
    """Sum of 16-point Gauss-Legendre rules of f over the panels between sorted ``edges`` (float64)."""
    a, b = edges[:-1, None], edges[1:, None]
    half = 0.5 * (b - a)
    return float(np.sum(half * _GL_W * f(half * _GL_X + 0.5 * (a + b))))


@functools.lru_cache(maxsize=512)
def shape_integral(gamma: float, omega_p: float, depth: float | None, g: float = GRAVITY) -> float:
    """I = 5 omega_p^4 int_0^inf omega^-5 exp(-5/4 (omega_p/omega)^4) gamma^r Phi(omega) d omega, float64.

    So int PM(Hs, Tp) gamma^r Phi d omega = I Hs^2 / 16 (I = 1 for gamma = 1 in deep water). In
    x = omega / omega_p the integrand is 5 x^-5 exp(-5/4 x^-4) gamma^r Phi: Gauss-Legendre panels on
    [0.3, X] with the kinks (x = 1, omega_h = 1, 2) as panel edges, plus the closed-form tail
    1 - exp(-5/4 X^-4) beyond X, where gamma^r - 1 < 1e-16 and Phi = 1 (below x = 0.3 the integrand
    is < e^-150). Agrees with adaptive quadrature to 3e-15 (200 random cases; tests assert 1e-9).
    """
    c = math.inf if depth is None or depth <= 0.0 else omega_p * math.sqrt(depth / g)  # omega_h at x = 1
    x_hi = max(1.9, 2.0 / c)
    parts = [np.linspace(0.3, 1.0, 36), np.linspace(1.0, 1.9, 46)]
    if x_hi > 1.9:
        parts.append(np.geomspace(1.9, x_hi, 48))
    parts.append([e for e in (1.0 / c, 2.0 / c) if 0.3 < e < x_hi])
    edges = np.unique(np.concatenate(parts))
    log_gamma = math.log(gamma)

    def f(x):
        sigma = np.where(x <= 1.0, 0.07, 0.09)
        peak = np.exp(log_gamma * np.exp(-0.5 * ((x - 1.0) / sigma) ** 2))
        wh = x * c if math.isfinite(c) else np.full_like(x, 2.0)
        phi = np.where(wh <= 1.0, 0.5 * wh * wh, np.where(wh < 2.0, 1.0 - 0.5 * (2.0 - wh) ** 2, 1.0))
        return 5.0 * x**-5 * np.exp(-1.25 * x**-4) * peak * phi

    return _gauss_panels(f, edges) + (1.0 - math.exp(-1.25 * x_hi**-4))


def phillips_integral(b: float) -> float:
    """J(b) = int_0^inf exp(-u - b / u) du (= 2 sqrt(b) K_1(2 sqrt(b)), J(0) = 1), float64: the
    trapezoid rule in s = ln u, which converges geometrically for this smooth, doubly decaying integrand."""
    if b <= 0.0:
        return 1.0
    s = np.arange(min(math.log(b) - 5.0, -40.0), 4.0, 0.005)
    return float(np.sum(np.exp(s - np.exp(s) - b * np.exp(-s))) * 0.005)


def _direction(name, deg):
    deg = float(check_finite(name, deg))
    r = math.radians(deg)
    return (math.cos(r), math.sin(r))


@dataclass
class Swell:
    """A narrow swell lobe: significant height ``hs`` [m], peak period ``tp`` [s], travel
    ``direction`` [deg], cos-2s exponent ``spread_s`` (large = narrow)."""

    hs: float
    tp: float
    direction: float = 0.0
    spread_s: float = 24.0

    def __post_init__(self):
        self.hs = float(check_positive("swell.hs", self.hs))
        self.tp = float(check_positive("swell.tp", self.tp))
        self.direction = float(check_finite("swell.direction", self.direction))
        self.spread_s = float(check_range("swell.spread_s", self.spread_s, 0.5, 200.0))


@dataclass
class Spectrum:
    """A directional ocean spectrum from physical inputs.

    Args:
        kind: "phillips", "pierson_moskowitz" or "jonswap".
        wind_speed: U [m/s] (U_19.5 for PM; U_10 for JONSWAP's fetch law), > 0. Not given: 10 m/s
            for the wind/fetch forms and Phillips; in the Hs/Tp forms the equivalent U_10 derived from
            Hs and Tp (module docstring; used only by the Hasselmann spreading) and
            ``wind_from_hs_tp`` is True.
        direction: wind direction [deg] (0 = +x, 90 = +z), the mean travel direction of the sea.
        fetch: F [m] for JONSWAP's fetch form, > 0.
        hs, tp: significant wave height [m] and peak period [s] for the Hs/Tp forms (PM, JONSWAP):
            4 sqrt(m0) = hs exactly (TMA factor included at finite depth).
        gamma: JONSWAP peak enhancement in [1, 20], 3.3 by default.
        depth: water depth h [m], > 0, or None for deep water (finite depth changes the dispersion
            relation and applies the TMA factor).
        spreading: "cos2s" (constant ``spread_s``), "hasselmann" (s from omega / omega_p) or
            "phillips" (cos^2).
        spread_s: cos-2s exponent s (> 0).
        amplitude: Phillips constant A [m^2 ... see Tessendorf], > 0.
        cutoff: Phillips small-wave suppression length l [m], >= 0.
        swell: an optional :class:`Swell`.
    """

    kind: str = "jonswap"
    wind_speed: float | None = None
    direction: float = 0.0
    fetch: float | None = 100_000.0
    hs: float | None = None
    tp: float | None = None
    gamma: float = 3.3
    depth: float | None = None
    spreading: str = "hasselmann"
    spread_s: float = 8.0
    amplitude: float = 3.0e-4
    cutoff: float = 0.0
    swell: Swell | None = None
    g: float = field(default=GRAVITY)
    wind_from_hs_tp: bool = field(default=False, init=False)

    def __post_init__(self):
        check_choice("kind", self.kind, SPECTRA)
        check_choice("spreading", self.spreading, SPREADINGS)
        self.direction = float(check_finite("direction", self.direction))
        self.hs_form = self.hs is not None or self.tp is not None
        if self.hs_form:
            if self.kind == "phillips":
                raise WarpwaterError("the Phillips spectrum takes wind_speed and amplitude, not hs/tp")
            if self.hs is None or self.tp is None:
                raise WarpwaterError(f"the Hs/Tp form needs both hs and tp, got hs={self.hs!r}, tp={self.tp!r}")
            self.hs = float(check_positive("hs", self.hs))
            self.tp = float(check_positive("tp", self.tp))
        if self.kind == "jonswap" and not self.hs_form:
            if self.fetch is None:
                raise WarpwaterError("the JONSWAP fetch form needs fetch [m] > 0 (or give hs and tp)")
            self.fetch = float(check_positive("fetch", self.fetch))
        self.gamma = float(check_range("gamma", self.gamma, 1.0, 20.0))
        if self.depth is not None:
            self.depth = float(check_positive("depth", self.depth))
        self.g = float(check_positive("g", self.g))
        self.wind_from_hs_tp = self.wind_speed is None and self.hs_form
        if self.wind_from_hs_tp:
            self.wind_speed = self.equivalent_wind_speed()
        elif self.wind_speed is None:
            self.wind_speed = DEFAULT_WIND_SPEED
        self.wind_speed = float(check_positive("wind_speed", self.wind_speed))
        self.spread_s = float(check_range("spread_s", self.spread_s, 0.0, 200.0, lo_open=True))
        self.amplitude = float(check_positive("amplitude", self.amplitude))
        self.cutoff = float(check_positive("cutoff", self.cutoff, allow_zero=True))
        if self.swell is not None and not isinstance(self.swell, Swell):
            raise WarpwaterError(f"swell must be a Swell(hs, tp, direction, spread_s), got {self.swell!r}")

    # -- derived constants ----------------------------------------------------------------------
    @property
    def omega_p(self) -> float:
        """Peak angular frequency [rad/s]."""
        if self.hs_form:
            return 2.0 * math.pi / self.tp
        if self.kind == "jonswap":
            return 22.0 * (self.g**2 / (self.wind_speed * self.fetch)) ** (1.0 / 3.0)
        return 0.8772 * self.g / self.wind_speed  # PM peak; also used for Phillips' Hasselmann spreading

    @property
    def alpha(self) -> float:
        if self.kind == "phillips":
            return self.amplitude
        if self.kind == "jonswap" and not self.hs_form:
            return 0.076 * (self.wind_speed**2 / (self.g * self.fetch)) ** 0.22
        return PHILLIPS_ALPHA

    @property
    def hs_norm(self) -> float:
        """N = 1 / I of the Hs/Tp form (1 in the wind/fetch forms), float64."""
        if not self.hs_form:
            return 1.0
        gamma = self.gamma if self.kind == "jonswap" else 1.0
        return 1.0 / shape_integral(gamma, 2.0 * math.pi / self.tp, self.depth, self.g)

    def equivalent_wind_speed(self) -> float:
        """U_10 [m/s] of the JONSWAP fetch laws with this Hs/Tp spectrum's omega_p and tail level
        alpha = N 5/16 Hs^2 omega_p^4 / g^2: U omega_p / g = 22 (max(alpha, 0.0081) / 0.076)^(1 / 0.66).
        A spectrum of the fetch form gives back its own wind; alpha below Phillips' 0.0081 (a sea
        older than fully developed, e.g. Hs 2 m, Tp 8 s) counts as fully developed, U omega_p / g = 0.74."""
        if not self.hs_form:
            raise WarpwaterError("equivalent_wind_speed is defined for the Hs/Tp form (give hs and tp)")
        w = 2.0 * math.pi / self.tp
        alpha = self.hs_norm * 0.3125 * self.hs**2 * w**4 / self.g**2
        return 22.0 * (max(alpha, PHILLIPS_ALPHA) / 0.076) ** (1.0 / 0.66) * self.g / w

    def m0(self) -> float:
        """Height variance of the whole spectrum, int S(k) d^2k [m^2], float64 (wind sea + swell)."""
        if self.kind == "phillips":
            big_l = self.wind_speed**2 / self.g
            m = 0.5 * math.pi * self.amplitude * big_l**2 * phillips_integral((self.cutoff / big_l) ** 2)
        elif self.hs_form:
            m = self.hs**2 / 16.0
        elif self.kind == "jonswap":
            w = self.omega_p
            m = self.alpha * self.g**2 / (5.0 * w**4) * shape_integral(self.gamma, w, self.depth, self.g)
        else:  # PM: exp(-0.74 (omega_0/omega)^4) = exp(-5/4 (omega_p/omega)^4), omega_p = (0.592)^(1/4) omega_0
            w = (0.74 / 1.25) ** 0.25 * self.g / self.wind_speed
            m = self.alpha * self.g**2 / (5.0 * w**4) * shape_integral(1.0, w, self.depth, self.g)
        if self.swell is not None:
            m += self.swell.hs**2 / 16.0
        return m

    @property
    def significant_height(self) -> float:
        """H_s = 4 sqrt(m0) [m] of the whole spectrum (float64)."""
        return 4.0 * math.sqrt(self.m0())

    def params(self) -> SpectrumParams:
        p = SpectrumParams()
        p.kind = SPECTRA.index(self.kind)
        p.spreading = SPREADINGS.index(self.spreading)
        p.g = self.g
        p.depth = -1.0 if self.depth is None else self.depth
        p.wind_speed = self.wind_speed
        p.wind_dir = wp.vec2(*_direction("direction", self.direction))
        p.alpha = self.alpha
        p.omega_p = self.omega_p
        p.gamma = self.gamma
        p.hs_form = 1 if self.hs_form else 0
        p.hs = self.hs or 0.0
        p.hs_norm = self.hs_norm
        p.spread_s = self.spread_s
        p.cutoff = self.cutoff
        if self.swell is None:
            p.swell_hs = 0.0
            p.swell_omega_p = 1.0
            p.swell_dir = wp.vec2(1.0, 0.0)
            p.swell_s = 1.0
            p.swell_norm = 1.0
        else:
            p.swell_hs = self.swell.hs
            p.swell_omega_p = 2.0 * math.pi / self.swell.tp
            p.swell_dir = wp.vec2(*_direction("swell.direction", self.swell.direction))
            p.swell_s = self.swell.spread_s
            p.swell_norm = 1.0 / shape_integral(3.3, p.swell_omega_p, self.depth, self.g)
        return p

    def to_attributes(self) -> dict:
        """The inputs as ``warpwater:`` attributes (a wind derived from Hs/Tp is not written)."""
        attrs = {"spectrum": self.kind, "direction": self.direction, "gamma": self.gamma,
                 "spreading": self.spreading, "spread_s": self.spread_s}
        for name in ("wind_speed", "fetch", "hs", "tp", "depth"):
            v = getattr(self, name)
            if v is not None and not (name == "wind_speed" and self.wind_from_hs_tp):
                attrs[name] = float(v)
        if self.kind == "phillips":
            attrs.update(amplitude=self.amplitude, cutoff=self.cutoff)
        if self.swell is not None:
            attrs.update(swell_hs=self.swell.hs, swell_tp=self.swell.tp, swell_direction=self.swell.direction,
                         swell_spread_s=self.swell.spread_s)
        return attrs


# --------------------------------------------------------------------------------------------
# kernels (evaluation on arrays: tests, plots, the ocean's h0)


@wp.kernel
def eval_spectrum_k(p: SpectrumParams, k: wp.array(dtype=wp.vec2), out: wp.array(dtype=float)):
    i = wp.tid()
    out[i] = spectrum_k(p, k[i])


@wp.kernel
def eval_spectrum_omega(p: SpectrumParams, omega: wp.array(dtype=float), out: wp.array(dtype=float)):
    i = wp.tid()
    out[i] = spectrum_omega(p, omega[i])


@wp.kernel
def eval_spreading(p: SpectrumParams, theta: wp.array(dtype=float), omega: float, out: wp.array(dtype=float)):
    i = wp.tid()
    out[i] = spreading(p, theta[i], omega)


@wp.kernel
def eval_dispersion(k: wp.array(dtype=float), depth: float, g: float, omega: wp.array(dtype=float),
                    d_omega: wp.array(dtype=float)):
    i = wp.tid()
    omega[i] = dispersion(k[i], depth, g)
    d_omega[i] = dispersion_derivative(k[i], depth, g)


def evaluate(spectrum: Spectrum, what: str, x, omega: float = 1.0, device=None) -> np.ndarray:
    """Evaluate on the device and return numpy: ``what`` = "k" (x: (N, 2) wave vectors),
    "omega" (x: (N,) angular frequencies) or "spreading" (x: (N,) angles [rad] at ``omega``)."""
    from ..core import resolve_device

    device = resolve_device(device)
    p = spectrum.params()
    x = np.asarray(x, dtype=np.float32)
    out = wp.empty(x.shape[0], dtype=float, device=device)
    if what == "k":
        wp.launch(eval_spectrum_k, x.shape[0], inputs=[p, wp.array(x, dtype=wp.vec2, device=device), out], device=device)
    elif what == "omega":
        wp.launch(eval_spectrum_omega, x.shape[0], inputs=[p, wp.array(x, dtype=float, device=device), out], device=device)
    elif what == "spreading":
        wp.launch(eval_spreading, x.shape[0], inputs=[p, wp.array(x, dtype=float, device=device), float(omega), out],
                  device=device)
    else:
        raise WarpwaterError(f"what must be 'k', 'omega' or 'spreading', got {what!r}")
    return out.numpy()

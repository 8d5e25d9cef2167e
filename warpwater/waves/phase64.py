"""Phase omega t mod 2 pi for large t, exact before one final rounding to float32.

A float32 phase omega t has an absolute error ~ |omega t| 2^-24: 0.3 rad for omega = 5 rad/s at
t = 1e6 s, and t = 1e9 s (Unix time) is not even representable to the second. A plain float64
product still loses |omega t| 2^-53 (5e-7 rad at 5 rad/s, 1e9 s). Here every rounding before the
last is avoided, with no reliance on FMA contraction (CUDA compiles with --fmad=true):

1. the host splits t = t_hi + t_lo with t_hi of <= 27 significant bits (:func:`split_head_tail`);
2. per mode omega = w_hi + w_lo with w_hi = floor(omega 2^16) 2^-16 (<= 26 bits for omega < 1024
   rad/s), so p = w_hi t_hi is exact and s = w_hi t_lo + w_lo t_hi + w_lo t_lo is a small correction
   (|s| <= 2^-15 |omega t|, rounded to ~1e-11 rad);
3. n = round((p + s) / 2 pi) and p - n 2 pi by Cody-Waite with 2 pi = C1 + C2 + C3 + C4, C1..C3 of
   15 bits each: n C1, n C2, n C3 and the three differences are exact for |n| < 2^38;
4. phase = ((p - n C1 - n C2 - n C3) - n C4 + s), rounded once to float32.

So for omega < 1024 rad/s and |omega t| < 1.7e12 rad (e.g. 50 rad/s up to t = 3e10 s) the result
is within half a float32 ulp of pi (1.2e-7 rad) of the true omega t mod 2 pi, in [-pi, pi]
(tests/waves/test_phase64.py). Outside that range it degrades gracefully to |omega t| 2^-53.
"""

import math

import warp as wp

from ..core import KERNEL_OPTIONS

wp.set_module_options(KERNEL_OPTIONS)

# 2 pi = C1 + C2 + C3 + C4: C1, C2, C3 are 2 pi truncated to multiples of 2^-12, 2^-27, 2^-42
# (15 significant bits each), C4 the float64 rest (tests/waves/test_phase64.py recomputes them)
_C = (6.282958984375, 0.0002263188362121582, 3.968352757510729e-09, 2.1561211432632476e-14)
TWO_PI_1 = wp.constant(wp.float64(_C[0]))
TWO_PI_2 = wp.constant(wp.float64(_C[1]))
TWO_PI_3 = wp.constant(wp.float64(_C[2]))
TWO_PI_4 = wp.constant(wp.float64(_C[3]))
TWO_PI = wp.constant(wp.float64(2.0 * math.pi))
INV_TWO_PI = wp.constant(wp.float64(1.0 / (2.0 * math.pi)))
OMEGA_GRID = wp.constant(wp.float64(65536.0))
OMEGA_GRID_INV = wp.constant(wp.float64(1.0 / 65536.0))


def split_head_tail(t: float) -> tuple[float, float]:
    """t = t_hi + t_lo exactly (float64), t_hi with at most 27 significant bits."""
    t = float(t)
    if t == 0.0 or not math.isfinite(t):
        return t, 0.0
    m, e = math.frexp(t)
    t_hi = math.ldexp(math.floor(math.ldexp(m, 27)), e - 27)
    return t_hi, t - t_hi


@wp.func
def phase_mod_2pi(omega: wp.float64, t_hi: wp.float64, t_lo: wp.float64) -> float:
    """omega (t_hi + t_lo) reduced to [-pi, pi] (module docstring: exact, then one float32 rounding)."""
    w_hi = wp.floor(omega * OMEGA_GRID) * OMEGA_GRID_INV
    w_lo = omega - w_hi
    p = w_hi * t_hi
    s = w_hi * t_lo + w_lo * t_hi + w_lo * t_lo
    n = wp.round((p + s) * INV_TWO_PI)
    r = p - n * TWO_PI_1
    r = r - n * TWO_PI_2
    r = r - n * TWO_PI_3
    return wp.float32((r - n * TWO_PI_4) + s)

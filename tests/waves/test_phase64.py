"""Large-t phase reduction (warpwater/waves/phase64.py) vs exact rational arithmetic."""

import math
from fractions import Fraction

import numpy as np
import warp as wp

from warpwater.waves import phase64
from warpwater.waves.phase64 import phase_mod_2pi, split_head_tail


def two_pi_exact() -> Fraction:
    """2 pi to ~300 bits: Machin's pi = 16 atan(1/5) - 4 atan(1/239) in exact rationals."""
    def atan_inv(x, terms):
        return sum(Fraction((-1) ** i, (2 * i + 1) * x ** (2 * i + 1)) for i in range(terms))

    return 2 * (16 * atan_inv(5, 70) - 4 * atan_inv(239, 30))


@wp.kernel
def reduce_kernel(w: wp.array(dtype=wp.float64), t_hi: wp.array(dtype=wp.float64), t_lo: wp.array(dtype=wp.float64),
                  out: wp.array(dtype=float)):
    i = wp.tid()
    out[i] = phase_mod_2pi(w[i], t_hi[i], t_lo[i])


def test_two_pi_parts_and_time_split(rng):
    """C1..C3: 2 pi truncated to multiples of 2^-12, 2^-27, 2^-42 (15 bits each); C4 the rest."""
    rest = two_pi_exact()
    for c, grid in zip(phase64._C[:3], (12, 27, 42)):
        assert Fraction(c) == Fraction(int(rest * 2**grid), 2**grid)
        assert (Fraction(c) * 2**grid).numerator.bit_length() <= 15
        rest -= Fraction(c)
    assert phase64._C[3] == float(rest)
    for t in np.concatenate([[1e9, -1.7e9 - 0.3, 5e-324, 1e300], rng.uniform(-1e10, 1e10, 50)]):
        hi, lo = split_head_tail(t)
        assert Fraction(hi) + Fraction(lo) == Fraction(float(t))
        m = Fraction(hi) / Fraction(2) ** (math.frexp(hi)[1] - 27) if hi else Fraction(0)
        assert m.denominator == 1 and abs(m.numerator) < 2**27


def test_phase_is_exact_to_float32_rounding(device, rng):
    """omega t mod 2 pi for omega in [1e-2, 1000) rad/s and |t| up to 1e10 s with |omega t| < 1.7e12 rad:
    the float32 result is the correctly rounded reduced phase, |error| <= half a float32 ulp of pi
    (1.19e-7 rad) plus the float64 correction's rounding (< 1e-10 rad), in [-pi, pi]."""
    n = 600
    w = 10 ** rng.uniform(-2, 3, n)
    t = np.concatenate([10 ** rng.uniform(-3, 10, n // 2), -(10 ** rng.uniform(0, 10, n // 2))])
    t = np.clip(t, -1.7e12 / w, 1.7e12 / w)
    t[:4] = [0.0, 1.0e9, 1.7e9 + 0.125, 4.0e9]
    hi, lo = np.array([split_head_tail(x) for x in t]).T
    out = wp.zeros(n, dtype=float, device=device)
    wp.launch(reduce_kernel, n, inputs=[wp.array(w, dtype=wp.float64, device=device),
                                        wp.array(hi, dtype=wp.float64, device=device),
                                        wp.array(lo, dtype=wp.float64, device=device)], outputs=[out], device=device)
    got = out.numpy().astype(np.float64)
    two_pi = two_pi_exact()
    ref = np.empty(n)
    for i in range(n):  # exact reference (rationals), not package code
        x = Fraction(w[i]) * Fraction(t[i])
        ref[i] = float(x - round(x / two_pi) * two_pi)
    err = np.abs((got - ref + np.pi) % (2 * np.pi) - np.pi)
    assert err.max() <= 0.5 * float(np.spacing(np.float32(np.pi))) + 1e-10
    assert np.abs(got).max() <= np.float32(np.pi)

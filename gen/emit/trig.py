"""The trig prologue: every joint's sine and cosine computed once per call, together.

A C function whose Function takes sin(q_j) or cos(q_j) (gen.emit.instructions.angles) starts with

    double angle[8], sine[8], cosine[8];
    angle[0] = q[1]; ... angle[5] = q[6]; angle[6] = 0.0; angle[7] = 0.0;
    NAME_sincos(8, angle, sine, cosine);

and its statements read sine[k] and cosine[k]. NAME_sincos (templates/sincos.c.j2, in every
translation unit that needs it) is one branch-free loop over the angles, padded with zeros to a
multiple of LANES, which compilers vectorise (AVX2: 4 angles per instruction, SSE2 and NEON: 2):
on x86-64 the six sine-cosine pairs of the Panda's gravity cost under a third of the C library's
six sincos calls. The same IEEE operations run in every lane and on every CPU, so the results
are bit-identical whether the loop is vectorised or not, on x86-64, AArch64 and Cortex-M alike.

The double kernel reduces x by the nearest multiple k pi/2 (Cody and Waite's reduction with
pi/2 in three parts, so x - k pi/2 is exact to about 2^-118 |k|, as fdlibm's __ieee754_rem_pio2
does for medium arguments) and evaluates fdlibm's minimax polynomials of sin and cos on
[-pi/4, pi/4] (__kernel_sin, __kernel_cos: polynomial error below 2^-58, the reduction's tail
folded in), then places them by k mod 4 with bit operations. |x| > REDUCTION_LIMIT, infinities
and NaN go to the C library's sin and cos. Accuracy within 1 ulp of the correctly rounded value
(tests/test_trig.py, against mpmath); the float kernel calls sinf and cosf.
Sources: W. J. Cody and W. Waite, "Software Manual for the Elementary Functions", 1980;
fdlibm 5.3 (Sun Microsystems, 1993), e_rem_pio2.c, k_sin.c, k_cos.c.
"""

from __future__ import annotations

from typing import Sequence

LANES = 4
"""The angle count is padded to a multiple of this (AVX2 holds 4 doubles)."""
REDUCTION_LIMIT = 1.0e5
"""Largest |x| the kernel reduces itself (|k| < 2^16, so k times each 33-bit part of pi/2 is exact)."""


def padded(count: int) -> int:
    """The angle array's length for `count` angles: a multiple of LANES."""
    return -(-count // LANES) * LANES


def prologue(prefix: str, angles: Sequence[tuple[str, int]], real: str) -> list[str]:
    """The C lines that fill sine[] and cosine[] with the sines and cosines of `angles`
    ((input array, index) pairs, in slot order)."""
    if not angles:
        return []
    size = padded(len(angles))
    zero = "0.0f" if real == "float" else "0.0"
    loads = [f"angle[{slot}] = {array}[{index}];" for slot, (array, index) in enumerate(angles)]
    loads += [f"angle[{slot}] = {zero};" for slot in range(len(angles), size)]
    return [f"{real} angle[{size}], sine[{size}], cosine[{size}];", *loads,
            f"{prefix}_sincos({size}, angle, sine, cosine);"]

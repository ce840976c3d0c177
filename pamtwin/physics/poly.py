"""Polynomials in ascending powers, the form of eqs. (4)-(6): ``sum c_i x^i``."""
from __future__ import annotations

from typing import Sequence


def polyval_asc(coeffs: Sequence[float], x):
    """Evaluate ``sum coeffs[i] * x**i`` by Horner's rule (ascending coefficients).

    Plain arithmetic, so a float gives a float and an array an array; the
    order of operations is that of the unrolled Horner forms in the twin's
    kernels, so both give the same bits.
    """
    acc = 0.0 * x
    for c in reversed(coeffs):
        acc = acc * x + c
    return acc


def polyder_asc(coeffs: Sequence[float]) -> tuple[float, ...]:
    """Ascending coefficients of the derivative: ``(c1, 2 c2, 3 c3, ...)``; ``(0.0,)`` for a constant."""
    return tuple(i * c for i, c in enumerate(coeffs))[1:] or (0.0,)

"""Scenarios of the reference chapter written out as formulas (for benchmarks and tests).

>>> text, box = quadrotor_formula(n_free=1)
>>> text.count("<") > 10, box
(True, {'a1': (Fraction(-20, 1), Fraction(40, 1))})
"""

from __future__ import annotations

from fractions import Fraction
from math import comb

from cad.poly import Poly


def quadrotor_formula(n_free: int = 5, elevate: int = 16) -> tuple[str, dict]:
    """Tilt and level-flight thrust bounds on x(t) with control points (0, 0, 0, a1..a_n, 2, 2, 2), T = 10.

    x'' has the polygon d_i = n(n-1)/T^2 (P_{i+2} - 2 P_{i+1} + P_i), elevated to degree 16 for
    -3.222 < x'' < 1.682; u1 = m sqrt(x''^2 + g^2) <= 1.05 m g bounds the Bernstein coefficients of
    x''^2 below (1.05^2 - 1) g^2.
    """
    names = [f"a{i}" for i in range(1, n_free + 1)]
    P = [Poly.const(0)] * 3 + [Poly.var(v) for v in names] + [Poly.const(2)] * 3
    n = len(P) - 1
    d = [(P[i + 2] - 2 * P[i + 1] + P[i]) * Fraction(n * (n - 1), 100) for i in range(n - 1)]
    m = n - 2
    rels = []
    for k in range(elevate + 1):
        e = sum((d[i] * Fraction(comb(m, i) * comb(elevate - m, k - i), comb(elevate, k))
                 for i in range(max(0, k - elevate + m), min(m, k) + 1)), Poly())
        if not e.is_constant():
            rels.append(f"-3.222 < {e} < 1.682")
    g = Fraction(49, 5)
    bound = (Fraction(21, 20) ** 2 - 1) * g * g
    for k in range(2 * m + 1):
        s = sum((d[i] * d[k - i] * Fraction(comb(m, i) * comb(m, k - i), comb(2 * m, k))
                 for i in range(max(0, k - m), min(m, k) + 1)), Poly())
        if not s.is_constant():
            rels.append(f"{s} < {bound}")
    return " and ".join(rels), {v: (Fraction(-20), Fraction(40)) for v in names}


__all__ = ["quadrotor_formula"]

"""Polynomial building blocks of the paths: smoothsteps, the corner's curvature bump, septic
Hermite pieces, local derivative estimates and Gauss-Legendre nodes.  Plain floats.
"""
from __future__ import annotations

import math
from fractions import Fraction
from typing import List, Sequence, Tuple


def smoothstep7(u: float) -> Tuple[float, float, float, float]:
    """sigma(u) = 35u^4 - 84u^5 + 70u^6 - 20u^7 and its first three derivatives, u in [0, 1].

    The septic rest-to-rest step: sigma', sigma'' and sigma''' vanish at both ends, so a
    speed (or heading) changed along it keeps acceleration and jerk continuous (zero at the
    joints); Biagiotti and Melchiorri, Trajectory Planning for Automatic Machines and Robots
    (2008), sec. 2.1.9 ("polynomial of degree seven").
    """
    u2 = u * u
    u3 = u2 * u
    s0 = u2 * u2 * (35.0 + u * (-84.0 + u * (70.0 - 20.0 * u)))
    s1 = 140.0 * u3 * (1.0 - u) ** 3
    s2 = 420.0 * u2 * (1.0 - u) ** 2 * (1.0 - 2.0 * u)
    s3 = u * (840.0 + u * (-5040.0 + u * (8400.0 - 4200.0 * u)))
    return s0, s1, s2, s3


def smoothstep7_integral(u: float) -> float:
    """int_0^u sigma = 7u^5 - 14u^6 + 10u^7 - 2.5u^8 (equals 1/2 at u = 1)."""
    u2 = u * u
    return u2 * u2 * u * (7.0 + u * (-14.0 + u * (10.0 - 2.5 * u)))


def bump(u: float) -> Tuple[float, float, float]:
    """Curvature shape of a corner: (B, b, b') with b(u) = 30u^2(1-u)^2, B = int_0^u b (the
    quintic smoothstep 10u^3 - 15u^4 + 6u^5), b' = 60u(1-u)(1-2u).

    b and b' vanish at both ends: a corner joins its straights with curvature and its
    derivative zero, so the path is G3 and the reference's jerk is continuous.
    """
    w = 1.0 - u
    return (u * u * u * (10.0 + u * (-15.0 + 6.0 * u)), 30.0 * u * u * w * w,
            60.0 * u * w * (1.0 - 2.0 * u))


def _max_abs(f, n: int = 4000) -> float:
    """max |f| on [0, 1], by a grid and a golden-section refinement around the best node."""
    best = max(range(n + 1), key=lambda i: abs(f(i / n)))
    lo, hi = max(0.0, (best - 1) / n), min(1.0, (best + 1) / n)
    g = (math.sqrt(5.0) - 1.0) / 2.0
    for _ in range(80):
        a, b = hi - g * (hi - lo), lo + g * (hi - lo)
        if abs(f(a)) > abs(f(b)):
            hi = b
        else:
            lo = a
    return abs(f(0.5 * (lo + hi)))


# peaks of the shapes, for the timing: |sigma'|, |sigma''|, |sigma'''| and b, |b'|
# S2, S3 and DB_MAX written out as _max_abs finds them: finding them took 30 ms at every
# import, in the host and in every FMU (tests/test_paths.py checks they are still its figures)
S1 = 140.0 / 64.0
S2 = 7.513188404399293         # _max_abs(lambda u: smoothstep7(u)[2])
S3 = 52.49999999999995         # _max_abs(lambda u: smoothstep7(u)[3])
B_MAX = 30.0 / 16.0
DB_MAX = 5.7735026918962555    # _max_abs(lambda u: bump(u)[2])


def transition_time(dv: float, d1_max: float, d2_max: float) -> float:
    """Shortest time T of a septic step of size |dv| with |rate| <= d1_max, |rate'| <= d2_max.

    Rate peak |dv| S1 / T, its derivative's peak |dv| S2 / T^2.
    """
    dv = abs(dv)
    if dv == 0.0:
        return 0.0
    return max(dv * S1 / d1_max, math.sqrt(dv * S2 / d2_max))


# --- septic Hermite pieces ----------------------------------------------------------------

def _inverse4() -> List[List[float]]:
    """Inverse of the end conditions of c4..c7 of a septic (value, 1st, 2nd, 3rd derivative at 1)."""
    a = [[Fraction(v) for v in row] for row in
         ([1, 1, 1, 1], [4, 5, 6, 7], [12, 20, 30, 42], [24, 60, 120, 210])]
    n = 4
    inv = [[Fraction(int(i == j)) for j in range(n)] for i in range(n)]
    for c in range(n):
        p = next(r for r in range(c, n) if a[r][c] != 0)
        a[c], a[p], inv[c], inv[p] = a[p], a[c], inv[p], inv[c]
        f = a[c][c]
        a[c] = [v / f for v in a[c]]
        inv[c] = [v / f for v in inv[c]]
        for r in range(n):
            if r != c and a[r][c] != 0:
                g = a[r][c]
                a[r] = [x - g * y for x, y in zip(a[r], a[c])]
                inv[r] = [x - g * y for x, y in zip(inv[r], inv[c])]
    return [[float(v) for v in row] for row in inv]


_INV4 = _inverse4()


def hermite7(h: float, d0: Sequence[float], d1: Sequence[float]) -> Tuple[float, ...]:
    """Coefficients c0..c7 in tau = (z - z0)/h of the septic with value and first three
    derivatives d0 at z0 and d1 at z0 + h (derivatives with respect to z)."""
    c0, c1, c2, c3 = d0[0], h * d0[1], h * h * d0[2] / 2.0, h ** 3 * d0[3] / 6.0
    rhs = (d1[0] - (c0 + c1 + c2 + c3), h * d1[1] - (c1 + 2.0 * c2 + 3.0 * c3),
           h * h * d1[2] - (2.0 * c2 + 6.0 * c3), h ** 3 * d1[3] - 6.0 * c3)
    hi = [sum(m * r for m, r in zip(row, rhs)) for row in _INV4]
    return (c0, c1, c2, c3, hi[0], hi[1], hi[2], hi[3])


def eval7(c: Sequence[float], h: float, tau: float) -> Tuple[float, float, float, float]:
    """Value and first three derivatives (with respect to z, not tau) of a hermite7 piece."""
    c0, c1, c2, c3, c4, c5, c6, c7 = c
    f0 = c0 + tau * (c1 + tau * (c2 + tau * (c3 + tau * (c4 + tau * (c5 + tau * (c6 + tau * c7))))))
    f1 = c1 + tau * (2 * c2 + tau * (3 * c3 + tau * (4 * c4 + tau * (5 * c5 + tau * (6 * c6 + tau * 7 * c7)))))
    f2 = 2 * c2 + tau * (6 * c3 + tau * (12 * c4 + tau * (20 * c5 + tau * (30 * c6 + tau * 42 * c7))))
    f3 = 6 * c3 + tau * (24 * c4 + tau * (60 * c5 + tau * (120 * c6 + tau * 210 * c7)))
    return f0, f1 / h, f2 / (h * h), f3 / (h * h * h)


def _solve(a: List[List[float]], b: List[float]) -> List[float]:
    """Gaussian elimination with partial pivoting (small dense systems)."""
    n = len(b)
    a = [row[:] + [v] for row, v in zip(a, b)]
    for c in range(n):
        p = max(range(c, n), key=lambda r: abs(a[r][c]))
        a[c], a[p] = a[p], a[c]
        for r in range(c + 1, n):
            f = a[r][c] / a[c][c]
            for k in range(c, n + 1):
                a[r][k] -= f * a[c][k]
    x = [0.0] * n
    for r in range(n - 1, -1, -1):
        x[r] = (a[r][n] - sum(a[r][k] * x[k] for k in range(r + 1, n))) / a[r][r]
    return x


def local_derivatives(z: Sequence[float], f: Sequence[float], i: int, width: int = 5) -> Tuple[float, ...]:
    """(f, f', f'', f''') at z[i] of the polynomial through the ``width`` samples nearest i
    (degree width - 1; one-sided at the ends); fewer samples, lower degree."""
    n = len(z)
    m = min(width, n)
    lo = min(max(0, i - m // 2), n - m)
    idx = range(lo, lo + m)
    scale = max(abs(z[k] - z[i]) for k in idx) or 1.0
    a = [[((z[k] - z[i]) / scale) ** p for p in range(m)] for k in idx]
    c = _solve(a, [f[k] for k in idx]) + [0.0] * (4 - m if m < 4 else 0)
    return (f[i], c[1] / scale, 2.0 * c[2] / scale ** 2, 6.0 * c[3] / scale ** 3)


def gauss_legendre(n: int) -> Tuple[Tuple[float, ...], Tuple[float, ...]]:
    """Nodes and weights of n-point Gauss-Legendre quadrature on [0, 1] (Newton on P_n)."""
    xs, ws = [], []
    for k in range(1, n + 1):
        x = math.cos(math.pi * (k - 0.25) / (n + 0.5))
        for _ in range(100):
            p0, p1 = 1.0, x
            for j in range(2, n + 1):
                p0, p1 = p1, ((2 * j - 1) * x * p1 - (j - 1) * p0) / j
            dp = n * (x * p1 - p0) / (x * x - 1.0)
            dx = p1 / dp
            x -= dx
            if abs(dx) < 1e-16:
                break
        xs.append(0.5 * (1.0 - x))
        ws.append(1.0 / ((1.0 - x * x) * dp * dp))
    return tuple(xs), tuple(ws)

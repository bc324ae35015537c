"""Reference trajectories with analytic derivatives up to the jerk.

Each ``sample(t)`` returns ``(x, y, x_dot, y_dot, x_ddot, y_ddot, x_dddot, y_dddot)``
in m, m/s, m/s2, m/s3.  The offset-point ASMC (notes item 9) needs the jerk, because
the shifted reference z_P involves the reference heading's second derivative.
"""
from __future__ import annotations

import math
from typing import Tuple

# 8 values, or 11 with the heading (controller.common.reference_inputs): a compiled law takes any length
Sample = Tuple[float, ...]

# Integer ids of the built-in curves: the controller FMUs' ``trajectory`` parameter.
FROM_INPUTS = 0
CIRCLE = 1
TRIFOLIUM = 2
TRIFOLIUM_PRINTED = 3
LINE = 4
FIGURE_EIGHT = 5
TRAJECTORY_NAMES = {
    FROM_INPUTS: "inputs",
    CIRCLE: "circle",
    TRIFOLIUM: "trifolium",
    TRIFOLIUM_PRINTED: "trifolium-printed",
    LINE: "line",
    FIGURE_EIGHT: "figure-eight",
}


def circle(t: float) -> Sample:
    """Eq (29): x = 5 cos(pi t/10), y = 5 sin(pi t/10)."""
    w = math.pi / 10.0
    c, s = math.cos(w * t), math.sin(w * t)
    R = 5.0
    return (R * c, R * s, -R * w * s, R * w * c, -R * w * w * c, -R * w * w * s,
            R * w ** 3 * s, -R * w ** 3 * c)


def _product(A: float, wa: float, fa, wb: float, fb, t: float) -> Tuple[float, float, float, float]:
    """A f(wa t) g(wb t) and its first three derivatives, f, g in {cos, sin}."""
    def derivs(f, w):
        a = w * t
        if f == "cos":
            return math.cos(a), -w * math.sin(a), -w * w * math.cos(a), w ** 3 * math.sin(a)
        return math.sin(a), w * math.cos(a), -w * w * math.sin(a), -w ** 3 * math.cos(a)
    f0, f1, f2, f3 = derivs(fa, wa)
    g0, g1, g2, g3 = derivs(fb, wb)
    return (A * f0 * g0,
            A * (f1 * g0 + f0 * g1),
            A * (f2 * g0 + 2.0 * f1 * g1 + f0 * g2),
            A * (f3 * g0 + 3.0 * f2 * g1 + 3.0 * f1 * g2 + f0 * g3))


def trifolium(t: float) -> Sample:
    """The rose r = 5 cos(3 psi), psi = pi t/30 (notes item 18), the paper's intended curve."""
    x = _product(5.0, math.pi / 10.0, "cos", math.pi / 30.0, "cos", t)
    y = _product(5.0, math.pi / 10.0, "cos", math.pi / 30.0, "sin", t)
    return (x[0], y[0], x[1], y[1], x[2], y[2], x[3], y[3])


def trifolium_printed(t: float) -> Sample:
    """Eq (30) exactly as printed: a parabola arc traced back and forth, cusps at 0, 15, 30 s."""
    x = _product(5.0, math.pi / 10.0, "cos", math.pi / 30.0, "cos", t)
    y = _product(5.0, math.pi / 10.0, "sin", math.pi / 30.0, "sin", t)
    return (x[0], y[0], x[1], y[1], x[2], y[2], x[3], y[3])


def line(t: float) -> Sample:
    """A straight line at 0.5 m/s along +x from the origin (not from the paper)."""
    return (0.5 * t, 0.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0)


def figure_eight(t: float) -> Sample:
    """x = 5 sin(pi t/20), y = 2.5 sin(pi t/10) (not from the paper)."""
    def s(A, w):
        a = w * t
        return A * math.sin(a), A * w * math.cos(a), -A * w * w * math.sin(a), -A * w ** 3 * math.cos(a)
    x = s(5.0, math.pi / 20.0)
    y = s(2.5, math.pi / 10.0)
    return (x[0], y[0], x[1], y[1], x[2], y[2], x[3], y[3])


BUILTIN = {
    CIRCLE: circle,
    TRIFOLIUM: trifolium,
    TRIFOLIUM_PRINTED: trifolium_printed,
    LINE: line,
    FIGURE_EIGHT: figure_eight,
}

_EPS_SPEED = 1e-9


def heading(ref: Sample) -> Tuple[float, float, float, float]:
    """(theta_ref, theta_ref_dot, theta_ref_ddot, v_ref) of a reference sample.

    Where the reference stops (a cusp of the printed eq (30)) the heading follows the
    acceleration, the limit of the tangent, and its rates are taken as zero.  A sample of 11
    values carries its heading (theta_ref inputs, controller.common.ref_heading = 1): that is
    used, defined at rest, with v_ref the speed along it (negative when reversing).
    """
    if len(ref) > 8:
        th = ref[8]
        return th, ref[9], ref[10], ref[2] * math.cos(th) + ref[3] * math.sin(th)
    _, _, xd, yd, xdd, ydd, xddd, yddd = ref
    v2 = xd * xd + yd * yd
    if v2 < _EPS_SPEED:
        return math.atan2(ydd, xdd) if (xdd or ydd) else 0.0, 0.0, 0.0, 0.0
    cross = xd * ydd - yd * xdd
    th_dot = cross / v2
    cross_dot = xd * yddd - yd * xddd
    v2_dot = 2.0 * (xd * xdd + yd * ydd)
    th_ddot = (cross_dot * v2 - cross * v2_dot) / (v2 * v2)
    return math.atan2(yd, xd), th_dot, th_ddot, math.sqrt(v2)


def speed_rate(ref: Sample) -> float:
    """d/dt of v_ref = x_dot cos(theta) + y_dot sin(theta) of a sample with its heading (m/s2)."""
    th, thd = ref[8], ref[9]
    c, s = math.cos(th), math.sin(th)
    return ref[4] * c + ref[5] * s + thd * (ref[3] * c - ref[2] * s)


def offset_point(ref: Sample, d: float) -> Tuple[Tuple[float, float], Tuple[float, float], Tuple[float, float]]:
    """The reference for the point P a distance d ahead of M (notes item 9).

    z_P = z + d t_hat(theta_ref), so that M, not P, lands on the path.
    Returns (z_P, z_P_dot, z_P_ddot) as 2-tuples, m, m/s, m/s2.
    """
    th, thd, thdd, _ = heading(ref)
    c, s = math.cos(th), math.sin(th)
    x, y, xd, yd, xdd, ydd = ref[:6]
    # d/dt t_hat = thd n_hat; d/dt n_hat = -thd t_hat
    zp = (x + d * c, y + d * s)
    zp_dot = (xd - d * thd * s, yd + d * thd * c)
    zp_ddot = (xdd - d * (thdd * s + thd * thd * c), ydd + d * (thdd * c - thd * thd * s))
    return zp, zp_dot, zp_ddot

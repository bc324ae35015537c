"""Reference trajectories: analytic derivatives, the rose and the printed eq (30), offset point."""
from __future__ import annotations

import math

import numpy as np
import pytest

from controller.reference import (BUILTIN, CIRCLE, FIGURE_EIGHT, LINE, TRAJECTORY_NAMES, TRIFOLIUM,
                                  TRIFOLIUM_PRINTED, circle, figure_eight, heading, line,
                                  offset_point, trifolium, trifolium_printed)

EPS = np.finfo(float).eps
DELTA = 1e-3  # central-difference half step, s: truncation dominates rounding at this size

# (function, A, W): every n-th derivative of x and y is bounded by A W^n on [0, 40] s.
# A f(wa t) g(wb t) has n-th derivative <= A (wa + wb)^n; the line's x reaches 20 m at 40 s.
CURVES = {
    "circle": (circle, 5.0, math.pi / 10),
    "trifolium": (trifolium, 5.0, math.pi / 10 + math.pi / 30),
    "trifolium_printed": (trifolium_printed, 5.0, math.pi / 10 + math.pi / 30),
    "line": (line, 20.0, 1.0),
    "figure_eight": (figure_eight, 5.0, math.pi / 10),
}
TIMES = np.concatenate([np.linspace(0.0, 40.0, 81), np.linspace(0.0123, 39.5, 37)])


def fd_bound(A: float, W: float, k: int, delta: float = DELTA) -> float:
    """Bound on |central FD of the k-th derivative - (k+1)-th derivative|.

    Truncation delta^2/6 * max|f^(k+3)| plus rounding ~ 2 eps max|f^(k)| / delta, doubled.
    """
    return 2.0 * (delta ** 2 / 6.0 * A * W ** (k + 3) + 2.0 * EPS * A * W ** k / delta + 1e-15)


@pytest.mark.parametrize("name", sorted(CURVES))
@pytest.mark.parametrize("k", [0, 1, 2], ids=["velocity", "acceleration", "jerk"])
def test_derivatives_match_central_differences(name, k):
    f, A, W = CURVES[name]
    tol = fd_bound(A, W, k)
    worst = 0.0
    for t in TIMES:
        lo, mid, hi = f(t - DELTA), f(t), f(t + DELTA)
        for axis in (0, 1):
            fd = (hi[2 * k + axis] - lo[2 * k + axis]) / (2 * DELTA)
            worst = max(worst, abs(fd - mid[2 * (k + 1) + axis]))
    assert worst <= tol  # tolerance from fd_bound: truncation + rounding of the difference


def test_builtin_table_is_complete():
    assert BUILTIN == {CIRCLE: circle, TRIFOLIUM: trifolium, TRIFOLIUM_PRINTED: trifolium_printed,
                       LINE: line, FIGURE_EIGHT: figure_eight}
    assert set(BUILTIN) | {0} == set(TRAJECTORY_NAMES)


def test_circle_is_eq_29():
    for t in (0.0, 2.5, 7.3, 40.0):
        x, y = circle(t)[:2]
        # eq (29); same formula, rounding only
        assert (x, y) == pytest.approx((5 * math.cos(math.pi * t / 10), 5 * math.sin(math.pi * t / 10)), abs=1e-12)
        assert math.hypot(x, y) == pytest.approx(5.0, rel=1e-12)  # a circle of radius 5


def test_rose_is_r_5cos3psi():
    for t in np.linspace(0.0, 60.0, 61):
        x, y = trifolium(t)[:2]
        psi = math.pi * t / 30
        rho = 5 * math.cos(3 * psi)
        # x = rho cos psi, y = rho sin psi (notes item 18), rounding only
        assert (x, y) == pytest.approx((rho * math.cos(psi), rho * math.sin(psi)), abs=1e-12)


def test_rose_passes_origin_at_15s_and_starts_heading_north():
    x, y = trifolium(15.0)[:2]
    assert math.hypot(x, y) == pytest.approx(0.0, abs=1e-12)  # cos(3 pi/2) = 0 up to rounding
    th, _, _, v = heading(trifolium(0.0))
    assert th == pytest.approx(math.pi / 2, abs=1e-12)  # x_dot(0) = 0, y_dot(0) = 5 pi/30 > 0
    assert v == pytest.approx(5 * math.pi / 30, rel=1e-12)  # speed at t = 0, rounding only
    assert trifolium(0.0)[:2] == pytest.approx((5.0, 0.0), abs=1e-12)  # starts at (5, 0)


def test_printed_eq30_is_not_the_rose():
    assert trifolium_printed(7.0)[:2] != pytest.approx(trifolium(7.0)[:2], abs=1e-3)  # differ by ~m
    x, y = trifolium_printed(7.0)[:2]
    w1, w2 = math.pi / 10, math.pi / 30
    # eq (30) as printed, rounding only
    assert (x, y) == pytest.approx((5 * math.cos(w1 * 7) * math.cos(w2 * 7), 5 * math.sin(w1 * 7) * math.sin(w2 * 7)), abs=1e-12)


@pytest.mark.parametrize("tc", [0.0, 15.0, 30.0])
def test_printed_eq30_has_cusps_and_heading_stays_finite(tc):
    s = trifolium_printed(tc)
    assert math.hypot(s[2], s[3]) == pytest.approx(0.0, abs=1e-12)  # zero speed up to rounding
    assert math.hypot(s[4], s[5]) > 0.1  # but not a rest point: it turns back (a cusp)
    for dt in (0.0, 1e-9, 1e-7, 1e-5, 1e-4, 1e-3, 1e-2, -1e-9, -1e-5, -1e-3):
        if tc + dt < 0.0:
            continue
        th, thd, thdd, v = heading(trifolium_printed(tc + dt))
        assert all(math.isfinite(q) for q in (th, thd, thdd, v))
        assert abs(thd) < 1.0 and abs(thdd) < 1.0  # rates bounded near the cusp (~1e-2 here)
        zp, zpd, zpdd = offset_point(trifolium_printed(tc + dt), 0.1)
        assert all(math.isfinite(q) for q in (*zp, *zpd, *zpdd))


def test_heading_at_a_cusp_follows_the_acceleration():
    s = trifolium_printed(15.0)
    th, thd, thdd, v = heading(s)
    assert th == pytest.approx(math.atan2(s[5], s[4]), abs=1e-12)  # limit of the tangent
    assert (thd, thdd, v) == (0.0, 0.0, 0.0)


def test_heading_of_circle():
    t = 3.0
    th, thd, thdd, v = heading(circle(t))
    # tangent of a CCW circle is the polar angle + pi/2; rate pi/10; speed 5 pi/10
    assert math.cos(th) == pytest.approx(math.cos(math.pi * t / 10 + math.pi / 2), abs=1e-12)  # rounding
    assert math.sin(th) == pytest.approx(math.sin(math.pi * t / 10 + math.pi / 2), abs=1e-12)  # rounding
    assert thd == pytest.approx(math.pi / 10, rel=1e-12)  # rounding only
    assert thdd == pytest.approx(0.0, abs=1e-12)  # constant turn rate
    assert v == pytest.approx(math.pi / 2, rel=1e-12)  # rounding only


def test_figure_eight_start_heading():
    th = heading(figure_eight(0.0))[0]
    # atan2(2.5 pi/10, 5 pi/20) = atan2(1, 1)
    assert th == pytest.approx(math.pi / 4, abs=1e-12)


@pytest.mark.parametrize("name", ["circle", "trifolium", "figure_eight", "line", "trifolium_printed"])
@pytest.mark.parametrize("d", [0.1, 0.3])
def test_offset_point_derivatives_match_finite_differences(name, d):
    f = CURVES[name][0]
    # keep 0.5 s away from the printed curve's cusps, where the tangent flips by pi
    ts = [t for t in TIMES if name != "trifolium_printed" or min(abs(t - c) for c in (0, 15, 30)) > 0.5]
    worst1 = worst2 = 0.0
    for t in ts:
        lo, mid, hi = (offset_point(f(tt), d) for tt in (t - DELTA, t, t + DELTA))
        for axis in (0, 1):
            worst1 = max(worst1, abs((hi[0][axis] - lo[0][axis]) / (2 * DELTA) - mid[1][axis]))
            worst2 = max(worst2, abs((hi[1][axis] - lo[1][axis]) / (2 * DELTA) - mid[2][axis]))
    # truncation DELTA^2/6 |z_P'''|; |z_P'''| <= |z'''| + d (heading rates) stays below ~1 m/s3 on
    # these curves (measured 1.3e-7 at worst), so 1e-6 bounds it; a wrong term is ~1e-2 or more
    assert worst1 <= 1e-6
    assert worst2 <= 1e-6


@pytest.mark.parametrize("t", [0.0, 4.2, 15.0, 33.3])
def test_offset_point_lies_d_ahead_along_the_tangent(t):
    d = 0.1
    s = trifolium(t)
    zp = offset_point(s, d)[0]
    th = heading(s)[0]
    assert zp[0] - s[0] == pytest.approx(d * math.cos(th), abs=1e-12)  # z_P = z + d t_hat, rounding
    assert zp[1] - s[1] == pytest.approx(d * math.sin(th), abs=1e-12)  # rounding only


@pytest.mark.xfail(strict=True, reason="heading() flips by pi at a cusp of eq (30), so z_P = z + d t_hat "
                   "jumps by 2 d = 0.2 m; the ASMC then commands ~2.7e4 N.m at t = 15 and 30 s")
@pytest.mark.parametrize("tc", [15.0, 30.0])
def test_offset_point_is_continuous_across_the_printed_cusps(tc):
    d = 0.1
    before = offset_point(trifolium_printed(tc - 1e-3), d)[0]
    at = offset_point(trifolium_printed(tc), d)[0]
    # z moves ~|a| dt^2/2 ~ 1e-6 m in 1 ms at the cusp; a continuous z_P moves as little
    assert math.dist(before, at) <= 1e-3


@pytest.mark.parametrize("t", [0.4, 1.3, 2.9])
def test_speed_rate_is_the_derivative_of_the_speed_along_the_given_heading(t):
    from controller.reference import speed_rate
    # x = t^2, y = t^3, theta = 0.7 t (a heading that is not the tangent):
    # v = 2t cos(0.7t) + 3t^2 sin(0.7t), dv/dt by hand
    c, s = math.cos(0.7 * t), math.sin(0.7 * t)
    ref = (t * t, t ** 3, 2 * t, 3 * t * t, 2.0, 6 * t, 0.0, 6.0, 0.7 * t, 0.7, 0.0)
    dv = 2 * c - 1.4 * t * s + 6 * t * s + 2.1 * t * t * c
    assert speed_rate(ref) == pytest.approx(dv, rel=1e-13, abs=1e-13)


def test_heading_of_a_sample_that_carries_its_own_is_that_one_with_the_speed_along_it():
    ref = (1.0, 2.0, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.7, 0.11, 0.13)
    th, thd, thdd, v = heading(ref)
    assert (th, thd, thdd) == (0.7, 0.11, 0.13)
    assert v == pytest.approx(0.3 * math.cos(0.7) + 0.4 * math.sin(0.7), rel=1e-15)
    # reversing along the same line: the heading given, the speed along it negative
    back = ref[:8] + (0.7 + math.pi, 0.0, 0.0)
    assert heading(back)[3] == pytest.approx(-(0.3 * math.cos(0.7) + 0.4 * math.sin(0.7)), rel=1e-12)


def test_heading_at_rest_follows_the_acceleration_and_is_zero_without_one():
    assert heading((0.0, 0.0, 0.0, 0.0, 0.0, 2.0, 1.0, 1.0)) == (math.pi / 2, 0.0, 0.0, 0.0)
    assert heading((0.0, 0.0, 0.0, 0.0, -3.0, 0.0, 1.0, 1.0)) == (math.pi, 0.0, 0.0, 0.0)
    assert heading((0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 1.0)) == (0.0, 0.0, 0.0, 0.0)

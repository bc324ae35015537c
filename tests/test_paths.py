"""controller/paths: derivatives, continuity, limits, the heading at rest, bad input, the
built-in curves at their default sizes, and closed loops on user paths.

Tolerances: derivatives against central differences with h = 1e-5 s at 1e-6 (the
differences' own error is about h^2 times the next derivative, below 1e-8 here); continuity
at joints 1e-7 over +-1e-9 s; the limits with a relative 1e-6; the built-in curves exactly (==).
"""
from __future__ import annotations

import math

import pytest

from controller import reference as cref
from controller.paths import (TABLE_KEYS, PathError, ReferenceParams, load_path_file, make_path, path_from_table,
                              timed_path)
from controller.paths.waypoints import _Leg

P = ReferenceParams(curve=0)
SQUARE = [[0, 0], [4, 0], [4, 3], [0, 3], [0, 0.5]]              # rounded 90 degree corners
SPIN = [[0, 0], [3, 0], [0, 0.4], [2, 2, 1], [2, 4]]             # a reversal (auto) and a flagged stop
LANE = [[0, 0], [8, 0], [11, 1.5], [20, 1.5]]                    # a lane change at speed
PATHS = {"square": SQUARE, "spin": SPIN, "lane": LANE}
H = 1e-5


def _times(path, n=3000):
    return [path.t_start - 1.0 + (path.t_end - path.t_start + 2.0) * k / n for k in range(n + 1)]


@pytest.fixture(scope="module", params=sorted(PATHS))
def wpath(request):
    return make_path(P, waypoints=PATHS[request.param])


def test_derivatives_match_finite_differences(wpath):
    for t in _times(wpath):
        f, fp, fm = wpath.sample_full(t), wpath.sample_full(t + H), wpath.sample_full(t - H)
        # x -> x_dot -> x_ddot -> x_dddot, the same for y, theta -> theta_dot -> theta_ddot
        for a, b in ((0, 2), (1, 3), (2, 4), (3, 5), (4, 6), (5, 7), (8, 9), (9, 10)):
            fd = (fp[a] - fm[a]) / (2 * H)
            assert fd == pytest.approx(f[b], abs=1e-6), (t, a, b)


def _joints(path):
    out = []
    for seg in path.segments:
        out += [seg.t0, seg.t1]
        if isinstance(seg, _Leg):
            out += [seg.t0 + q[0] for q in seg.timing.pieces]
    return out


def test_reference_and_heading_continuous_at_every_joint(wpath):
    joints = _joints(wpath)
    assert len(joints) > 6
    for tj in joints:
        a, b = wpath.sample_full(tj - 1e-9), wpath.sample_full(tj + 1e-9)
        for i in range(11):
            assert a[i] == pytest.approx(b[i], abs=1e-7), (tj, i)


def test_passes_through_the_waypoints_start_and_end_at_rest():
    path = make_path(P, waypoints=SQUARE)
    first, last = path.sample_full(path.t_start - 5.0), path.sample_full(path.t_end + 5.0)
    assert first == (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert last[:2] == pytest.approx((0.0, 0.5), abs=1e-9)
    assert last[2:8] == (0.0,) * 6 and last[9:] == (0.0, 0.0)
    assert last[8] == pytest.approx(3 * math.pi / 2, abs=1e-12)   # unwrapped: three left turns
    # the blend leaves each straight at most `blend` before the corner: the path passes the
    # corner (4, 0) within the blend's bulge, far less than the blend
    d = min(math.hypot(x - 4.0, y) for x, y in (path.sample(t)[:2] for t in _times(path)))
    assert 0.05 < d < P.blend


def test_limits_are_held_and_reached(wpath):
    p = P
    peak = dict.fromkeys(("v", "a_t", "a_n", "j", "w", "al"), 0.0)
    for t in _times(wpath, 20000):
        f = wpath.sample_full(t)
        v = math.hypot(f[2], f[3])
        peak["v"] = max(peak["v"], v)
        if v > 1e-9:
            peak["a_t"] = max(peak["a_t"], abs(f[2] * f[4] + f[3] * f[5]) / v)
            peak["a_n"] = max(peak["a_n"], abs(f[2] * f[5] - f[3] * f[4]) / v)
        peak["j"] = max(peak["j"], math.hypot(f[6], f[7]))
        peak["w"] = max(peak["w"], abs(f[9]))
        peak["al"] = max(peak["al"], abs(f[10]))
    lim = dict(v=min(p.v_max, p.cruise_speed), a_t=p.a_t_max, a_n=p.a_n_max, j=p.j_max, w=p.omega_max,
               al=p.alpha_max)
    for k in peak:
        assert peak[k] <= lim[k] * (1 + 1e-6), (k, peak[k])
    # the planner is not needlessly slow: cruise speed and the tangential limits are reached
    assert peak["v"] == pytest.approx(lim["v"], rel=1e-9)
    assert peak["a_t"] == pytest.approx(lim["a_t"], rel=1e-3)


def test_slows_in_corners():
    path = make_path(P, waypoints=SQUARE)
    speeds = {}
    for t in _times(path, 6000):
        f = path.sample_full(t)
        kap = abs(f[9]) / max(math.hypot(f[2], f[3]), 1e-12)
        speeds.setdefault(kap > 0.5, []).append(math.hypot(f[2], f[3]))
    assert max(speeds[True]) < 0.7 * max(speeds[False])


def test_turn_on_the_spot_holds_position_and_turns_the_heading():
    path = make_path(P, waypoints=SPIN)
    spins = [s for s in path.segments if not isinstance(s, _Leg)]
    assert len(spins) == 3            # the reversal at (3, 0), the sharp turn at (0, 0.4), the flagged stop
    for s in spins:
        a, b = path.sample_full(s.t0), path.sample_full(s.t1)
        mid = path.sample_full(0.5 * (s.t0 + s.t1))
        assert mid[:2] == a[:2] == b[:2]                       # on the spot
        assert mid[2:8] == (0.0,) * 6
        assert abs(mid[9]) > 0.1                               # turning
        assert b[8] - a[8] == pytest.approx(s.dth, abs=1e-12)
        assert abs(s.dth) <= math.pi


def test_heading_at_rest_is_held_never_nan_never_flipped(wpath):
    prev = None
    for t in _times(wpath, 20000):
        th = wpath.heading(t)
        assert all(math.isfinite(v) for v in th)
        if prev is not None:
            assert abs(th[0] - prev) < 0.01      # no pi flip (steps of ~3 ms at most 1 rad/s)
        prev = th[0]
    assert wpath.heading(wpath.t_start - 1.0) == (wpath.heading(wpath.t_start)[0], 0.0, 0.0)


def test_timed_path_reproduces_samples_of_a_planned_path():
    src = make_path(P, waypoints=SQUARE)
    ts = [0.1 * k for k in range(int(src.t_end / 0.1) + 1) if 0.1 * k < src.t_end - 0.05] + [src.t_end]
    p = ReferenceParams(curve=0, j_max=2.0, a_t_max=0.6, a_n_max=0.6, omega_max=1.5, alpha_max=3.0)
    path = timed_path(ts, [src.sample(t)[:2] for t in ts], p)
    err = max(math.hypot(path.sample(t)[0] - src.sample(t)[0], path.sample(t)[1] - src.sample(t)[1])
              for t in _times(path, 5000))
    assert err < 1e-4
    for t in _times(path, 3000):
        f, fp, fm = path.sample_full(t), path.sample_full(t + H), path.sample_full(t - H)
        for a, b in ((0, 2), (1, 3), (2, 4), (3, 5), (8, 9)):
            assert (fp[a] - fm[a]) / (2 * H) == pytest.approx(f[b], abs=1e-6), (t, a)
    for k in range(1, len(ts) - 1):       # C3 at the samples
        a, b = path.sample_full(ts[k] - 1e-9), path.sample_full(ts[k] + 1e-9)
        for i in range(11):
            assert a[i] == pytest.approx(b[i], abs=1e-6), (ts[k], i)


def test_files_waypoints_stop_column_and_timed(tmp_path):
    f = tmp_path / "route.csv"
    f.write_text("# route\nx,y,stop\n0,0,0\n3,0,1\n3,2,0\n")
    path = load_path_file(f, P)
    assert path.kind == "waypoints" and len(path.segments) == 3   # leg, spin, leg
    g = tmp_path / "timed.csv"
    src = make_path(P, waypoints=[[0, 0], [3, 0]])
    ts = [0.25 * k for k in range(int(src.t_end / 0.25) + 1) if 0.25 * k < src.t_end - 0.1] + [src.t_end]
    g.write_text("t,x,y\n" + "".join(f"{t!r},{src.sample(t)[0]!r},{src.sample(t)[1]!r}\n" for t in ts))
    tp = load_path_file(g, ReferenceParams(curve=0, j_max=3.0, a_t_max=0.8))
    assert tp.kind == "timed" and tp.t_end == ts[-1]
    h = tmp_path / "plain.csv"
    h.write_text("0,0\n1,1\n")
    assert load_path_file(h, P).kind == "waypoints"


def test_table(tmp_path):
    (tmp_path / "r.csv").write_text("x,y\n0,0\n2,0\n")
    assert path_from_table({"file": "r.csv"}, tmp_path).kind == "waypoints"
    assert path_from_table({"waypoints": [[0, 0], [1, 0]], "cruise_speed": 0.3}).kind == "waypoints"
    assert path_from_table({"curve": "line", "line_speed": 0.2}).sample(10.0)[0] == pytest.approx(2.0)
    assert path_from_table({}).kind == "circle"
    with pytest.raises(PathError, match=r"'cruse_speed' \(did you mean cruise_speed"):
        path_from_table({"waypoints": [[0, 0], [1, 0]], "cruse_speed": 0.3})
    with pytest.raises(PathError, match=r"curve = 'circel' is unknown \(did you mean circle\?\)"):
        path_from_table({"curve": "circel"})


# --- bad input: one clear PathError each ------------------------------------------------------

def _csv(tmp_path, text, name="bad.csv"):
    f = tmp_path / name
    f.write_text(text)
    return f


@pytest.mark.parametrize("make, message", [
    (lambda d: make_path(P, waypoints=[[0, 0]]), r"at least 2 waypoints, got 1"),
    (lambda d: make_path(P, waypoints=[[0, 0], [1, 0], [1, 0]]), r"waypoint 3 \(1.0, 0.0\) repeats waypoint 2"),
    (lambda d: make_path(P, waypoints=[[0, 0], [1, math.nan]]), r"waypoint 2 .* not finite"),
    (lambda d: make_path(P, waypoints=[[0, 0], [1, "a"]]), r"waypoint 2 = \[1, 'a'\]: 'a' is not a number"),
    (lambda d: load_path_file(_csv(d, "x,y\n0,0\n1,nan\n"), P), r"bad.csv, line 3, column 2 \(y\): 'nan' is not a finite"),
    (lambda d: load_path_file(_csv(d, "x,y\n0,0\n1,abc\n"), P), r"bad.csv, line 3, column 2 \(y\): 'abc' is not a number"),
    (lambda d: load_path_file(_csv(d, "t,x,y\n0,0,0\n1,1,0\n1,2,0\n"), P), r"sample 3: t = 1.0 s does not increase"),
    (lambda d: load_path_file(d / "missing.csv", P), r"path file '.*missing.csv' not found"),
    (lambda d: ReferenceParams(curve=0, a_t_max=0.0), r"a_t_max = 0.0 is out of range"),
    (lambda d: ReferenceParams(curve=0, j_max=-1.0), r"j_max = -1.0 is out of range"),
    (lambda d: make_path(ReferenceParams(curve=0, spin_angle=math.pi), waypoints=[[0, 0], [1, 0], [0, 0.01]]),
     r"corner at waypoint 2 .* curvature .* > kappa_max"),
    (lambda d: timed_path([0, 1, 2], [[0, 0], [1, 0], [2, 0]], P), r"exceeds the jerk limit at t = "),
])
def test_bad_input_is_one_clear_path_error(tmp_path, make, message):
    with pytest.raises(PathError, match=message):
        make(tmp_path)


# --- built-in curves at default sizes are today's, bit for bit --------------------------------

@pytest.mark.parametrize("curve", sorted(cref.BUILTIN))
def test_builtin_curves_at_default_sizes_equal_reference_exactly(curve):
    path = make_path(ReferenceParams(curve=curve))
    fn = cref.BUILTIN[curve]
    for k in range(4001):
        t = k * 0.01 - 1.0
        s = fn(t)
        assert path.sample(t) == s, t                                      # exact
        assert path.heading(t) == cref.heading(s)[:3], t


def test_builtin_sizes_scale():
    c = make_path(ReferenceParams(curve=1, radius=2.0, circle_period=10.0, direction=-1, x_c=1.0))
    assert c.sample(2.5)[:2] == pytest.approx((1.0, -2.0), abs=1e-12)
    assert c.heading(0.0)[0] == pytest.approx(-math.pi / 2)


# --- closed loops on user paths (law stepped against plant/wmr.py) ----------------------------

@pytest.mark.slow
@pytest.mark.parametrize("name", ["square", "spin"])
@pytest.mark.parametrize("kind", ["asmc", "dosm"])
def test_closed_loop_torques_finite_and_bounded(name, kind):
    """Measured (1 ms): without slip and disturbance torques <= 13 N.m, error <= 0.013 m (ASMC),
    final heading error <= 1e-4 rad; with the paper's slip and disturbance torques <= 74 N.m."""
    from cosim.engine.inprocess import run_closed_loop
    import numpy as np
    path = make_path(P, waypoints=PATHS[name])
    start = {"x0": 0.0, "y0": 0.0, "theta0": 0.0}
    for plant, tau_bound in (({**start, "slip_on": 0, "dist_on": 0}, 60.0), (start, 100.0)):
        out = run_closed_loop(kind, stop_time=path.t_end + 2.0, step=1e-3, reference=path, plant=plant,
                              ctrl={"trajectory": 0, "ref_heading": 1})
        tau = np.concatenate([out["tau_R"], out["tau_L"]])
        assert np.all(np.isfinite(tau))
        assert np.max(np.abs(tau)) < tau_bound, plant
        if "slip_on" in plant:
            assert np.max(np.hypot(out["e_x"], out["e_y"])) < 0.03
            th_end = path.heading(path.t_end)[0]
            assert abs(math.remainder(out["theta"][-1] - th_end, 2 * math.pi)) < 0.01


@pytest.mark.slow
def test_circle_from_the_path_equals_trajectory_1():
    from cosim.engine.inprocess import run_closed_loop
    import numpy as np
    plant = {"x0": 5.0, "y0": -3.2, "theta0": math.pi / 2}
    # half a lap of the 20 s circle: past the slip onset (2 s) and the reference heading's
    # wrap through +-pi (5 s); a second lap repeats the first
    stop = 10.0
    for kind in ("asmc", "dosm"):
        want = run_closed_loop(kind, 1, stop, 1e-3, plant=plant)
        assert len(want["x"]) == 10001
        for ref_heading in (0, 1):
            got = run_closed_loop(kind, stop_time=stop, step=1e-3, plant=plant,
                                  ctrl={"trajectory": 0, "ref_heading": ref_heading},
                                  reference=make_path(ReferenceParams(curve=1)))
            dev = max(np.max(np.abs(got["x"] - want["x"])), np.max(np.abs(got["y"] - want["y"])))
            assert dev <= 1e-12, (kind, ref_heading, dev)


def test_the_written_out_peaks_of_the_shapes_are_what_the_search_finds():
    from controller.paths import poly
    # exact: the timing of every route is computed from these, and the lab runs stay bit for bit
    assert poly.S2 == poly._max_abs(lambda u: poly.smoothstep7(u)[2])
    assert poly.S3 == poly._max_abs(lambda u: poly.smoothstep7(u)[3])
    assert poly.DB_MAX == poly._max_abs(lambda u: poly.bump(u)[2])
    # and they are the peaks: 2nd and 3rd derivatives of the septic step (35u^4 - 84u^5 + 70u^6
    # - 20u^7) at their maxima, the bump's slope at u = 1/2 -/+ sqrt(3)/6, by hand
    assert poly.S3 == pytest.approx(52.5, rel=1e-12) and poly.DB_MAX == pytest.approx(10 / math.sqrt(3), rel=1e-12)
    assert poly.S2 == pytest.approx(max(abs(420 * u**2 - 1680 * u**3 + 2100 * u**4 - 840 * u**5)
                                        for u in [i / 200000 for i in range(200001)]), rel=1e-9)


def test_sample_grid_spaces_n_times_evenly_and_samples_there():
    line = make_path(ReferenceParams(curve=4, line_speed=0.5, x_c=1.0))
    ts, samples = line.sample_grid(2.0, 4.0, 5)
    assert ts == pytest.approx([2.0, 2.5, 3.0, 3.5, 4.0], abs=1e-15)
    # x = 1 + 0.5 t along +x, heading 0
    assert [s[0] for s in samples] == pytest.approx([2.0, 2.25, 2.5, 2.75, 3.0], abs=1e-15)
    assert all(len(s) == 11 and s[2] == 0.5 and s[8] == 0.0 for s in samples)
    assert line.sample_grid(0.0, 1.0, 2)[0] == [0.0, 1.0]
    with pytest.raises(ValueError, match="n >= 2, got 1"):
        line.sample_grid(0.0, 1.0, 1)


def test_max_abs_finds_the_peak_between_grid_nodes():
    from controller.paths.poly import _max_abs, bump, smoothstep7
    assert _max_abs(lambda u: 1.0 - (u - 0.31234567) ** 2, n=10) == pytest.approx(1.0, abs=1e-12)
    assert _max_abs(lambda u: -3.0 * u) == pytest.approx(3.0, abs=1e-12)           # at the end u = 1
    assert _max_abs(lambda u: 2.0 * (1.0 - u) ** 2) == pytest.approx(2.0, abs=1e-12)  # at u = 0
    # b' = 60 u (1-u)(1-2u) peaks at 1 - 2u = 1/sqrt(3), where u (1-u) = 1/6: 10/sqrt(3)
    assert _max_abs(lambda u: bump(u)[2]) == pytest.approx(10.0 / math.sqrt(3.0), rel=1e-12)
    # with w = 1 - 2u: sigma'' = 26.25 w (1 - w^2)^2, peak at w^2 = 1/5: 16.8/sqrt(5);
    # sigma''' = -52.5 (1 - w^2)(1 - 5 w^2), peak |.| 52.5 at w = 0
    assert _max_abs(lambda u: smoothstep7(u)[2]) == pytest.approx(16.8 / math.sqrt(5.0), rel=1e-12)
    assert _max_abs(lambda u: smoothstep7(u)[3]) == pytest.approx(52.5, rel=1e-12)


def test_inverse4_inverts_the_septics_end_conditions():
    from controller.paths.poly import _inverse4
    a = ([1, 1, 1, 1], [4, 5, 6, 7], [12, 20, 30, 42], [24, 60, 120, 210])
    inv = _inverse4()
    assert len(inv) == 4 and all(len(row) == 4 for row in inv)
    for i in range(4):
        for j in range(4):
            assert sum(inv[i][k] * a[k][j] for k in range(4)) == pytest.approx(float(i == j), abs=1e-12)
    # from rest at 0 to 1 at rest at 1 the septic is smoothstep7: c4..c7 = 35, -84, 70, -20
    assert [row[0] for row in inv] == pytest.approx([35.0, -84.0, 70.0, -20.0], rel=1e-12)


def test_builtin_curves_are_named_and_the_line_runs_along_its_heading():
    from controller.paths import CURVE_NAMES
    for k in range(1, 6):
        assert make_path(ReferenceParams(curve=k)).kind == CURVE_NAMES[k]
    line = make_path(ReferenceParams(curve=4, line_heading=0.6, line_speed=0.4, x_c=1.0, y_c=-1.0))
    vx, vy = 0.4 * math.cos(0.6), 0.4 * math.sin(0.6)
    assert line.sample(2.0) == pytest.approx((1.0 + 2 * vx, -1.0 + 2 * vy, vx, vy, 0, 0, 0, 0), rel=1e-14, abs=0)
    assert line.heading(2.0) == pytest.approx((0.6, 0.0, 0.0), abs=1e-15)


# --- path files: every refusal, whole (a user reads them) -------------------------------------

HEADER_MSG = "the header {h!r} must name the columns x, y and optionally t (a timed path) or stop, each once"


@pytest.mark.parametrize("text, line, message", [
    ("# c\nx,z\n0,0\n", 2, ": " + HEADER_MSG.format(h="x,z")),             # an unknown column
    ("# c\nx,y,z\n0,0,0\n", 2, ": " + HEADER_MSG.format(h="x,y,z")),       # known ones with an unknown one
    ("# c\nx,y,y\n0,0,0\n", 2, ": " + HEADER_MSG.format(h="x,y,y")),       # a column twice
    ("# c\nt,x\n0,0\n", 2, ": " + HEADER_MSG.format(h="t,x")),             # no y
    ("# c\nt,x,y,stop\n0,0,0,0\n", 2, ": a timed path (t) has no stop column"),
    ("# c\n1,2,3,4\n", 2, ": 4 columns without a header; give x,y or t,x,y, or a header row naming the columns"),
    ("# c\nx,y\n0,0\n1,2,3\n", 4, ": 3 cells, expected 2 (x,y)"),
    ("x,y,stop\n0,0,0\n1,0,2\n", 3, ", column 3 (stop): '2' must be 0 or 1"),
    ("t,x,y\n0,0,0\n1,inf,0\n", 3, ", column 2 (x): 'inf' is not a finite number"),
])
def test_a_bad_path_file_is_refused_with_its_line_and_reason(tmp_path, text, line, message):
    f = _csv(tmp_path, text)
    with pytest.raises(PathError) as exc:
        load_path_file(f, P)
    assert str(exc.value) == f"{f}, line {line}{message}"


def test_a_path_file_that_is_missing_a_folder_unreadable_or_empty_is_named(tmp_path):
    from controller.paths.files import read_path_file
    cases = {tmp_path / "none.csv": "not found", tmp_path: "is not a file",
             _csv(tmp_path, "# only a comment\n\n , \n", "empty.csv"): "holds no samples"}
    for f, what in cases.items():
        with pytest.raises(PathError) as exc:
            read_path_file(f)
        assert str(exc.value) == f"path file {str(f)!r} {what}"
    bad = tmp_path / "latin1.csv"
    bad.write_bytes(b"x,y\n0,0\n1,\xe9\n")
    with pytest.raises(PathError) as exc:
        read_path_file(bad)
    assert str(exc.value).startswith(f"path file {str(bad)!r} cannot be read: ") and "utf-8" in str(exc.value)


def test_a_path_file_with_a_byte_order_mark_indented_comments_or_no_header_is_read(tmp_path):
    from controller.paths.files import read_path_file
    f = tmp_path / "bom.csv"
    f.write_bytes("\ufeffx,y,stop\n   # an indented comment\n0,0,0\n2.5,0,1\n".encode("utf-8"))
    assert read_path_file(f) == {"x": [0.0, 2.5], "y": [0.0, 0.0], "stop": [0.0, 1.0]}
    assert read_path_file(_csv(tmp_path, "0,0,0\n1,2,0\n", "t.csv")) == {"t": [0.0, 1.0], "x": [0.0, 2.0],
                                                                       "y": [0.0, 0.0]}
    assert read_path_file(_csv(tmp_path, "0,1\n2,3\n", "xy.csv")) == {"x": [0.0, 2.0], "y": [1.0, 3.0]}


def test_a_spin_rests_at_its_ends():
    from controller.paths.base import Spin
    sp = Spin(1.0, 2.0, 0.5, -0.5, 0.3, 1.2)
    for t, th in ((0.0, 0.3), (1.0, 0.3), (3.0, 1.5), (9.0, 1.5)):
        assert sp.at(t) == pytest.approx((0.5, -0.5, 0, 0, 0, 0, 0, 0, th, 0.0, 0.0), abs=1e-15)
    # mid-turn: half the angle, the septic step's peak rate 35/16 dth / T
    assert sp.at(2.0)[8:10] == pytest.approx((0.9, 35.0 / 16.0 * 1.2 / 2.0), rel=1e-12)


def test_a_bad_reference_table_is_refused_whole():
    known = ", ".join(TABLE_KEYS)
    cases = [
        ({"a_max": 1.0, "zzz": 2}, "[reference]: unknown key 'a_max' (did you mean a_t_max, a_n_max, v_max?), "
                                   f"'zzz'; known: {known}"),
        ({"curve": "circel"}, "[reference]: curve = 'circel' is unknown (did you mean circle?); use one of "
                              "path, circle, trifolium, trifolium-printed, line, figure-eight"),
        ({"curve": "trifolum"}, "[reference]: curve = 'trifolum' is unknown (did you mean trifolium, "
                                "trifolium-printed?); use one of path, circle, trifolium, trifolium-printed, line, "
                                "figure-eight"),
        ({"curve": "qqq"}, "[reference]: curve = 'qqq' is unknown; use one of "
                           "path, circle, trifolium, trifolium-printed, line, figure-eight"),
        ({"file": 5}, "[reference]: file = 5 must be a file name"),
        ({"file": ""}, "[reference]: file = '' must be a file name"),
        ([["x", 1]], "[reference] must be a table, got list"),
    ]
    for table, message in cases:
        with pytest.raises(PathError) as exc:
            path_from_table(table)
        assert str(exc.value) == message


def test_a_bad_path_file_is_named_in_its_message(tmp_path):
    timed = _csv(tmp_path, "t,x,y\n0,0,0\n1,1,0\n1,2,0\n", "timed.csv")
    with pytest.raises(PathError) as exc:
        load_path_file(timed, P)
    assert str(exc.value).startswith(f"{timed}: sample 3: t = 1.0 s does not increase")
    once = _csv(tmp_path, "x,y\n0,0\n", "one.csv")
    with pytest.raises(PathError) as exc:
        load_path_file(once, P)
    assert str(exc.value) == f"{once}: a waypoint path needs at least 2 waypoints, got 1"


def test_a_tables_file_is_relative_to_the_working_folder_by_default(tmp_path, monkeypatch):
    (tmp_path / "r.csv").write_text("x,y\n0,0\n2,0\n")
    monkeypatch.chdir(tmp_path)
    assert path_from_table({"file": "r.csv"}).sample(1e3)[:2] == pytest.approx((2.0, 0.0), abs=1e-12)


# --- timed paths: derivatives, heading over several turns, rest at the ends, the limits checked

LOOSE = ReferenceParams(curve=0, v_max=10.0, a_t_max=10.0, a_n_max=10.0, j_max=50.0, kappa_max=50.0,
                        omega_max=10.0, alpha_max=50.0)


def _spiral_samples(turns=2.5, T=30.0, n=121, R=2.0):
    """Samples every T/(n-1) s of a circle of radius R run ``turns`` times, smoothly started and stopped."""
    ts = [T * k / (n - 1) for k in range(n)]
    ang = [2.0 * math.pi * turns * (3 * (t / T) ** 2 - 2 * (t / T) ** 3) for t in ts]
    return ts, [[R * math.cos(a), R * math.sin(a)] for a in ang]


def test_a_timed_path_over_two_and_a_half_turns_has_consistent_derivatives_and_an_unwrapped_heading():
    ts, pts = _spiral_samples()
    path = timed_path(ts, pts, LOOSE)
    dt = 1e-4
    prev = None
    for t in [0.37 + 0.61 * k for k in range(48)]:
        a, b, s = path.sample_full(t - dt), path.sample_full(t + dt), path.sample_full(t)
        for i, j in ((0, 2), (1, 3), (2, 4), (3, 5), (4, 6), (5, 7), (8, 9), (9, 10)):
            # 1e-3: the spline is C3, its fourth derivative jumps at the knots (every 0.25 s)
            assert (b[i] - a[i]) / (2 * dt) == pytest.approx(s[j], rel=1e-3, abs=1e-4), (t, i)
        if prev is not None:
            assert abs(s[8] - prev) < 1.0          # never a 2 pi jump
        prev = s[8]
    # the heading turns with the tangent: 2.5 turns from pi/2
    assert path.heading(29.9)[0] == pytest.approx(math.pi / 2 + 5.0 * math.pi, abs=0.05)


def test_a_timed_path_starts_and_ends_at_rest_on_its_first_and_last_sample():
    ts, pts = _spiral_samples(turns=0.4, T=10.0, n=21)
    path = timed_path(ts, pts, LOOSE)
    for t, pt in ((1e-9, pts[0]), (10.0 - 1e-9, pts[-1])):
        s = path.sample_full(t)
        assert s[:2] == pytest.approx(pt, abs=1e-9)
        assert max(abs(v) for v in s[2:8]) < 1e-5      # speed, acceleration, jerk -> 0 at the ends


@pytest.mark.parametrize("what, limit, build", [
    ("tangential acceleration", "a_t_max", lambda: _line45()),
    ("lateral acceleration", "a_n_max", lambda: _spiral_samples(turns=0.5, T=12.0, n=41)),
])
def test_a_timed_path_is_refused_just_beyond_its_peak_and_accepted_just_below(what, limit, build):
    ts, pts = build()
    path = timed_path(ts, pts, LOOSE)
    peak = 0.0
    for k in range(1, 4000):
        s = path.sample_full(ts[-1] * k / 4000)
        v = math.hypot(s[2], s[3])
        if v > 1e-6:
            a_t = (s[2] * s[4] + s[3] * s[5]) / v
            a_n = abs(s[2] * s[5] - s[3] * s[4]) / v
            peak = max(peak, abs(a_t) if limit == "a_t_max" else a_n)
    assert peak > 0.05
    timed_path(ts, pts, LOOSE.replace(**{limit: 1.02 * peak}))
    with pytest.raises(PathError, match=f"exceeds the {what} limit at t = "):
        timed_path(ts, pts, LOOSE.replace(**{limit: 0.98 * peak}))


def _line45(T=10.0, n=41):
    """Samples of a rest-to-rest run of 3 m along the diagonal (cubic timing)."""
    ts = [T * k / (n - 1) for k in range(n)]
    s = [3.0 * (3 * (t / T) ** 2 - 2 * (t / T) ** 3) for t in ts]
    return ts, [[v / math.sqrt(2.0), v / math.sqrt(2.0)] for v in s]


# --- timed paths by hand: two samples make the septic step; every refusal's whole message ------
# _check_limits samples each interval at 24 points plus its end: t_k = t_i + (t_{i+1} - t_i) k / 24.

MSG_LIMIT = ("the timed path exceeds the {what} limit at t = {t} s: {val} {unit} > {lim} {unit}. "
             "Slow the timing down, smooth the samples or raise the limit")


def _septic(tau):
    """sigma and its three derivatives (Biagiotti and Melchiorri sec. 2.1.9), written out here."""
    return (35 * tau ** 4 - 84 * tau ** 5 + 70 * tau ** 6 - 20 * tau ** 7, 140 * tau ** 3 * (1 - tau) ** 3,
            420 * tau ** 2 * (1 - tau) ** 2 * (1 - 2 * tau),
            840 * tau - 5040 * tau ** 2 + 8400 * tau ** 3 - 4200 * tau ** 4)


def test_a_two_sample_timed_path_is_the_septic_rest_to_rest_step():
    # two samples: the geometry is the chord (unit tangent (0.6, 0.8)) and the timing, at rest at
    # both ends, the septic u(t) = L sigma(t / T) with L = 5 m, T = 5 s
    path = timed_path([0.0, 5.0], [[0.0, 0.0], [3.0, 4.0]], LOOSE)
    for t in (0.4, 1.25, 2.5, 3.3, 4.9):
        s0, s1, s2, s3 = _septic(t / 5.0)
        want = [3.0 * s0, 4.0 * s0, 0.6 * s1, 0.8 * s1, 0.6 * 0.2 * s2, 0.8 * 0.2 * s2,
                0.6 * 0.04 * s3, 0.8 * 0.04 * s3, math.atan2(4.0, 3.0), 0.0, 0.0]
        assert path.sample_full(t) == pytest.approx(want, rel=1e-12, abs=1e-12), t
    assert math.hypot(*path.sample(2.5)[2:4]) == pytest.approx(35.0 / 16.0, rel=1e-12)   # the peak speed


@pytest.mark.parametrize("what, limit, lim, t, val, unit", [
    # the first grid time past the limit, by hand: speed 140 tau^3 (1-tau)^3 > 2 first at k = 10
    # (2.0102); |tangential| 0.2 * 420 tau^2 (1-tau)^2 (1-2 tau) > 1.4 first at k = 6 (1.4766);
    # jerk 0.04 (840 tau - 5040 tau^2 + 8400 tau^3 - 4200 tau^4) > 1.5 first at k = 2 (1.5863)
    ("speed", "v_max", 2.0, "2.083", "2.01", "m/s"),
    ("tangential acceleration", "a_t_max", 1.4, "1.25", "1.477", "m/s2"),
    ("jerk", "j_max", 1.5, "0.4167", "1.586", "m/s3"),
])
def test_a_two_sample_timed_path_is_refused_at_the_first_grid_time_past_a_limit(what, limit, lim, t, val, unit):
    with pytest.raises(PathError) as exc:
        timed_path([0.0, 5.0], [[0.0, 0.0], [3.0, 4.0]], LOOSE.replace(**{limit: lim}))
    assert str(exc.value) == MSG_LIMIT.format(what=what, t=t, val=val, unit=unit, lim=repr(lim))
    with pytest.raises(PathError) as exc:
        timed_path([0.0, 5.0], [[0.0, 0.0], [3.0, 4.0]], LOOSE.replace(**{limit: lim}), where="r.csv")
    assert str(exc.value) == "r.csv: " + MSG_LIMIT.format(what=what, t=t, val=val, unit=unit, lim=repr(lim))


def test_a_limit_is_held_with_its_tolerance_of_1e_9():
    # the peak speed of the two-sample path lies on the grid (k = 12, tau = 1/2); its own value as
    # the limit passes, and so does a limit whose (1 + 1e-9) multiple is the peak to the last bit
    ts, pts = [0.0, 5.0], [[0.0, 0.0], [3.0, 4.0]]
    peak = math.hypot(*timed_path(ts, pts, LOOSE).sample(2.5)[2:4])
    timed_path(ts, pts, LOOSE.replace(v_max=peak))
    lim = peak / (1.0 + 1e-9)
    while lim * (1.0 + 1e-9) < peak:
        lim = math.nextafter(lim, math.inf)
    while lim * (1.0 + 1e-9) > peak:
        lim = math.nextafter(lim, 0.0)
    assert lim * (1.0 + 1e-9) == peak
    timed_path(ts, pts, LOOSE.replace(v_max=lim))
    with pytest.raises(PathError, match="exceeds the speed limit at t = 2.5 s"):
        timed_path(ts, pts, LOOSE.replace(v_max=math.nextafter(lim, 0.0) / (1.0 + 1e-9)))


def _quantities(seg, t):
    """The seven checked quantities at t, each taken from the path's own samples by its definition."""
    r = seg.at(t)
    u = seg.time.at(t)[0]
    x, y = seg.gx.at(u), seg.gy.at(u)
    v = math.hypot(r[2], r[3])
    return {"speed": v,
            "tangential acceleration": abs(r[2] * r[4] + r[3] * r[5]) / v if v > 1e-12 else 0.0,
            "lateral acceleration": abs(r[2] * r[5] - r[3] * r[4]) / v if v > 1e-12 else 0.0,
            "jerk": math.hypot(r[6], r[7]),
            # the geometry's curvature |r_u x r_uu| / |r_u|^3, defined where the timing rests too
            "curvature": abs(x[1] * y[2] - y[1] * x[2]) / math.hypot(x[1], y[1]) ** 3,
            "heading rate": abs(r[9]), "heading acceleration": abs(r[10])}


def _grid(ts):
    return [ts[i] + (ts[i + 1] - ts[i]) * k / 24.0 for i in range(len(ts) - 1) for k in range(25)]


@pytest.mark.parametrize("what, limit, unit", [
    ("lateral acceleration", "a_n_max", "m/s2"), ("curvature", "kappa_max", "1/m"),
    ("heading rate", "omega_max", "rad/s"), ("heading acceleration", "alpha_max", "rad/s2"),
    ("tangential acceleration", "a_t_max", "m/s2"),
])
def test_a_curved_timed_path_is_refused_at_the_first_grid_time_past_each_limit(what, limit, unit):
    ts, pts = _spiral_samples(turns=0.5, T=12.0, n=9)
    seg = timed_path(ts, pts, LOOSE).segments[0]
    peak = max(_quantities(seg, t)[what] for t in _grid(ts))
    assert peak > 0.05
    timed_path(ts, pts, LOOSE.replace(**{limit: 1.02 * peak}))     # on a curve |a| > |a_t|: a_t it is
    lim = 0.9 * peak
    t, val = next((t, q[what]) for t in _grid(ts) for q in [_quantities(seg, t)] if q[what] > lim)
    with pytest.raises(PathError) as exc:
        timed_path(ts, pts, LOOSE.replace(**{limit: lim}))
    assert str(exc.value) == MSG_LIMIT.format(what=what, t=f"{t:.4g}", val=f"{val:.4g}", unit=unit, lim=repr(lim))


def test_a_straight_timed_path_has_no_lateral_acceleration():
    ts, pts = _line45()
    timed_path(ts, pts, LOOSE.replace(a_n_max=1e-6, kappa_max=1e-6, omega_max=1e-6, alpha_max=1e-6))


@pytest.mark.parametrize("n", [3, 4])
def test_a_timed_circle_of_n_samples_a_turn_has_a_continuous_heading_and_its_derivatives(n):
    # 120 or 90 degrees of turn between samples: the heading's branch must follow the knots, and
    # with chord length as the geometry's parameter |r_u| is far from 1 (arc / chord up to 1.2),
    # so theta_uu's division by |r_u|^4 shows.  Central differences h = 1e-5 s: error ~1e-8 here,
    # but the fourth derivative jumps at the knots (2e-5 next to them)
    ts = [2.0 * k for k in range(2 * n + 1)]
    pts = [[math.cos(2 * math.pi * k / n), math.sin(2 * math.pi * k / n)] for k in range(2 * n + 1)]
    path = timed_path(ts, pts, LOOSE)
    prev = path.heading(0.0)[0]
    for j in range(1, 1200):
        t = ts[-1] * j / 1200
        a, b, s = path.sample_full(t - H), path.sample_full(t + H), path.sample_full(t)
        assert (b[8] - a[8]) / (2 * H) == pytest.approx(s[9], abs=1e-4), t
        assert (b[9] - a[9]) / (2 * H) == pytest.approx(s[10], abs=1e-4), t
        assert abs(s[8] - prev) < 0.2, t                 # no jump of 2 pi; 0.02 rad a step here
        prev = s[8]
        if math.hypot(s[2], s[3]) > 1e-3:                # the heading is the tangent's
            assert math.cos(s[8]) * s[3] - math.sin(s[8]) * s[2] == pytest.approx(0.0, abs=1e-9 * math.hypot(s[2], s[3]))


@pytest.mark.parametrize("times, points, message", [
    ([0.0], [[0.0, 0.0]], "a timed path needs at least 2 samples (t, x, y), got 1"),
    ([0.0, 1.0], [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]], "a timed path needs at least 2 samples (t, x, y), got 3"),
    ([0.0, 1.0, 2.0], [[0.0, 0.0], [1.0, 0.0]], "a timed path needs at least 2 samples (t, x, y), got 2"),
    ([0.0, 1.0, 2.0], [[0.0, 0.0], [1.0, 0.0], [math.nan, 0.0]], "sample 3 (t=2.0, x=nan, y=0.0) is not finite"),
    ([0.0, 1.0, 2.0, 1.5], [[0, 0], [1, 0], [2, 0], [3, 0]],
     "sample 4: t = 1.5 s does not increase (the sample before is at 2.0 s)"),
    ([0.0, 1.0, 2.0], [[0, 0], [1.0, 2.0], [1.0, 2.0]],
     "sample 3 (1.0, 2.0) repeats the sample before: a timed path must move between samples (a waypoint path can stop)"),
    ([0.0, 4.0], [[-1.0, 2.0], [1.0, 2.0]], None),        # (x, y) -> (-x, y) and (x, -y) move
    ([0.0, 4.0], [[1.0, 2.0], [1.0, -2.0]], None),
    ([0.0, 1.0], [[0.0, 0.0], [0.0, 1e-9]], None),        # 1e-9 m is a move, just
])
def test_a_bad_timed_sample_is_refused_with_its_number_and_reason(times, points, message):
    if message is None:
        timed_path(times, points, LOOSE)
        return
    with pytest.raises(PathError) as exc:
        timed_path(times, points, LOOSE)
    assert str(exc.value) == message
    with pytest.raises(PathError) as exc:
        timed_path(times, points, LOOSE, where="r.csv")
    assert str(exc.value) == "r.csv: " + message


# a rest-to-rest run of 1.5 m along x, slow-fast-slow: with the second sample at 0.358 m the
# timing's least u' on the check's grid is -1.47e-3 times the mean speed (at t = 0.5 s), beyond
# the -1e-3 the check lets pass as noise; at 0.3597 m it is -0.71e-3
BACK_TIMES = [0.0, 4.0, 6.0, 10.0]


def _uneven(x1):
    return [[0.0, 0.0], [x1, 0.0], [0.9, 0.0], [1.5, 0.0]]


def test_a_timed_path_that_runs_backwards_beyond_the_noise_is_refused_and_within_it_is_not():
    with pytest.raises(PathError) as exc:
        timed_path(BACK_TIMES, _uneven(0.358), LOOSE)
    assert str(exc.value) == ("the timed path runs backwards at t = 0.5 s: the samples around it are too "
                              "uneven in time for a smooth reference")
    # the tolerance is the mean speed's (u_end over the whole duration), so the same path 10 s
    # later has the same, and so has the path at 0.3597 m
    with pytest.raises(PathError, match="runs backwards at t = 10.5 s"):
        timed_path([t + 10.0 for t in BACK_TIMES], _uneven(0.358), LOOSE)
    timed_path([t + 10.0 for t in BACK_TIMES], _uneven(0.3597), LOOSE)
    timed_path(BACK_TIMES, _uneven(0.3597), LOOSE)


def test_a_timed_path_that_turns_back_on_itself_is_refused_at_its_cusp():
    pts = [[0, 0], [1, 0], [2, 0], [3, 0], [2, 0], [1, 0], [0, 0]]
    with pytest.raises(PathError) as exc:
        timed_path([2.0 * k for k in range(7)], pts, LOOSE)
    assert str(exc.value) == ("the timed path has a cusp near t = 5.917 s: no heading is defined there; "
                              "space the samples more evenly")


# --- poly: the local derivative estimates and the small solver, by hand -----------------------

def test_local_derivatives_are_those_of_the_quartic_through_the_five_nearest_samples():
    from controller.paths.poly import local_derivatives
    # f = z^5 at z = 0..6, i = 3: the quartic through z = 1..5 is z^5 - w, w = (z-1)(z-2)(z-3)(z-4)(z-5);
    # at 3: w' = 2*1*(-1)*(-2) = 4, w'' = 2 g'(3) = 0, w''' = 3 g''(3) = -30 (g = w / (z-3))
    z, f = [float(k) for k in range(7)], [float(k ** 5) for k in range(7)]
    assert local_derivatives(z, f, 3) == pytest.approx((243.0, 405.0 - 4.0, 540.0, 540.0 + 30.0), rel=1e-12)
    # at the ends one-sided: at 0 the quartic through z = 0..4, z^5 - z(z-1)(z-2)(z-3)(z-4): w'(0) = 24
    assert local_derivatives(z, f, 0)[1] == pytest.approx(0.0 - 24.0, abs=1e-9)
    # a unit of z 1e-90 or 1e80 times as large: derivatives scale as 1/h^k (the fit is scaled)
    for h in (1e-90, 1e80):
        d = local_derivatives([k * h for k in range(7)], f, 3)
        assert [d[j] * h ** j for j in range(4)] == pytest.approx([243.0, 401.0, 540.0, 570.0], rel=1e-12)
    # fewer samples, lower degree, higher derivatives zero: a line through two, a parabola through three
    assert local_derivatives([0.0, 2.0], [1.0, 5.0], 0) == pytest.approx((1.0, 2.0, 0.0, 0.0), abs=1e-15)
    assert local_derivatives([0.0, 1.0, 2.0], [0.0, 1.0, 4.0], 1) == pytest.approx((1.0, 2.0, 2.0, 0.0), abs=1e-15)
    # on dyadic samples every step is exact: z^4 at 0..4, i = 2 gives 16, 32, 48, 48 to the last bit
    assert local_derivatives([0.0, 1.0, 2.0, 3.0, 4.0], [0.0, 1.0, 16.0, 81.0, 256.0], 2) == (16.0, 32.0, 48.0, 48.0)


def test_solve_pivots_on_the_largest_entry():
    from controller.paths.poly import _solve
    assert _solve([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], [2.0, 3.0, 4.0]) == [2.0, 3.0, 4.0]
    # without pivoting 1e-20 would be the pivot and x0 come out 0
    assert _solve([[1e-20, 1.0], [1.0, 1.0]], [1.0, 2.0]) == pytest.approx([1.0, 1.0], rel=1e-15)
    assert _solve([[2.0, 1.0, 0.0], [1.0, 3.0, 1.0], [0.0, 1.0, 4.0]], [3.0, 5.0, 5.0]) == pytest.approx([1.0, 1.0, 1.0], rel=1e-15)


def test_gauss_legendre_nodes_are_distinct_and_integrate_degree_2n_minus_1_exactly():
    from controller.paths.poly import gauss_legendre
    for n in (1, 2, 8, 24):
        xs, ws = gauss_legendre(n)
        assert len(set(xs)) == n and all(0.0 < x < 1.0 for x in xs)
        for k in range(2 * n):          # int_0^1 x^k dx = 1 / (k + 1)
            assert sum(w * x ** k for x, w in zip(xs, ws)) == pytest.approx(1.0 / (k + 1), rel=1e-13), (n, k)
    assert gauss_legendre(2)[0] == pytest.approx((0.5 - 0.5 / math.sqrt(3.0), 0.5 + 0.5 / math.sqrt(3.0)), rel=1e-15)


@pytest.mark.parametrize("dth, L", [(3.0, 1.0), (0.1, 2.0), (-2.5, 0.5)])
def test_blend_peaks_are_the_bumps_curvature_its_rate_and_their_jerk_measure(dth, L):
    from controller.paths.waypoints import _blend_peaks
    # kappa(s) = dth / L * b(s / L), b = 30u^2(1-u)^2: peak b(1/2) = 30/16; kappa' = dth / L^2 * b',
    # b' = 60u(1-u)(1-2u): peak at u = (3 - sqrt 3)/6, 10/sqrt(3)
    a = abs(dth)
    kpk, dkpk, g = _blend_peaks(dth, L)
    assert kpk == pytest.approx(a * 30.0 / 16.0 / L, rel=1e-15)
    assert dkpk == pytest.approx(a * 10.0 / math.sqrt(3.0) / L ** 2, rel=1e-12)
    n = 512 * 40                        # holds the 512 nodes of the grid searched
    fine = max(math.hypot((a / L * 30 * u * u * (1 - u) ** 2) ** 2, a / L ** 2 * 60 * u * (1 - u) * (1 - 2 * u))
               for u in (i / n for i in range(n + 1)))
    # g: the grid's max with a 1e-3 margin, so never below the true max (512 nodes: within 1e-5)
    assert fine * 1.001 * (1 - 1e-5) <= g <= fine * 1.001 * (1 + 1e-12)
    if dth == 3.0:     # kappa^2 dominates: the max of hypot(kappa^2, kappa') is kappa_max^2, at u = 1/2 (a node)
        assert g == pytest.approx((3.0 * 1.875) ** 2 * 1.001, rel=1e-15)


def test_wrap_maps_every_angle_into_minus_pi_exclusive_to_pi_inclusive():
    from controller.paths.base import wrap
    assert wrap(math.pi) == math.pi and wrap(-math.pi) == math.pi and wrap(0.0) == 0.0
    for a, want in ((2 * math.pi + 0.5, 0.5), (-2 * math.pi - 0.5, -0.5), (7 * math.pi / 2, -math.pi / 2),
                    (-3.0, -3.0), (3.0, 3.0), (100.0, 100.0 - 32 * math.pi)):
        assert wrap(a) == pytest.approx(want, abs=1e-13), a


def test_reach_is_the_speed_whose_septic_step_just_fits_the_distance():
    from controller.paths.waypoints import _reach
    # a step 0 -> v takes T = max(v S1 / a_t_max, sqrt(v S2 / j_max)) (S1 = 35/16, S2 = 84 sqrt(5)/25,
    # the peaks of sigma' and sigma''), over T v / 2.  a_t_max = 0.5, j_max = 1, v = 0.25: the jerk
    # bound rules (sqrt(0.25 S2) = 1.3705 s > 1.09 s)
    p = ReferenceParams(curve=0, a_t_max=0.5, j_max=1.0)
    S2 = 84.0 * math.sqrt(5.0) / 25.0
    S = math.sqrt(0.25 * S2) * 0.25 / 2.0
    assert _reach(0.0, S, 1.0, p) == pytest.approx(0.25, rel=1e-12)
    assert _reach(0.0, S, 0.2, p) == 0.2                  # the cap within reach: the cap
    assert _reach(0.25, S, 0.0, p) == pytest.approx(0.0, abs=1e-12)   # either direction
    # a distance exactly the step's (the same float operations as the planner's) is within reach
    from controller.paths.poly import S2 as S2_table
    assert S2_table == pytest.approx(S2, rel=1e-15)
    assert _reach(0.25, math.sqrt(0.25 * S2_table) * 0.5 * 0.25, 0.0, p) == 0.0


def test_transition_time_is_the_septic_steps_shortest_within_both_bounds():
    from controller.paths.poly import transition_time
    S1, S2 = 35.0 / 16.0, 84.0 * math.sqrt(5.0) / 25.0     # peaks of sigma', sigma''
    assert transition_time(0.0, 0.5, 1.0) == 0.0
    assert transition_time(1.0, 0.5, 1.0) == pytest.approx(S1 / 0.5, rel=1e-15)          # the rate bound rules
    assert transition_time(-0.25, 10.0, 4.0) == pytest.approx(math.sqrt(0.25 * S2 / 4.0), rel=1e-15)  # its rate's


def test_a_timing_piece_is_the_septic_speed_step_and_an_empty_one_is_left_out():
    from controller.paths.waypoints import _Timing
    tm = _Timing()
    tm.add(0.5, 0.0, 1.0)          # 0 -> 1 m/s in 0.5 s
    tm.add(0.0, 1.0, 1.0)          # no time: no piece
    assert len(tm.pieces) == 1 and (tm.t, tm.s) == (0.5, 0.25)
    # at tau = 1/2: s = v_b T Sigma(1/2), Sigma(1/2) = (7 - 7 + 2.5 - 0.3125) / 32 = 0.068359375;
    # v = sigma(1/2) = 1/2; a = sigma'(1/2) / T = 2.1875 / 0.5; j = sigma''(1/2) / T^2 = 0
    assert tm.at(0.25) == pytest.approx((0.5 * 0.068359375, 0.5, 4.375, 0.0), rel=1e-14, abs=1e-14)
    assert tm.at(0.75) == pytest.approx((0.25, 1.0, 0.0, 0.0), abs=1e-14)   # held at the piece's end


def test_peak_is_the_highest_speed_a_straight_can_rise_to_and_fall_from():
    from controller.paths.waypoints import _peak
    # 0 -> v -> 0: twice the step 0 -> v, each over T v / 2 with T = sqrt(v S2 / j_max) at v = 0.25
    # (the jerk bound rules, test_reach_...): S = T v
    p = ReferenceParams(curve=0, a_t_max=0.5, j_max=1.0)
    S = math.sqrt(0.25 * 84.0 * math.sqrt(5.0) / 25.0) * 0.25
    assert _peak(0.0, 0.0, S, 1.0, p) == pytest.approx(0.25, rel=1e-12)
    assert _peak(0.0, 0.0, S, 0.2, p) == 0.2
    from controller.paths.poly import S2 as S2_table     # exactly the distance of the cap: the cap
    assert _peak(0.0, 0.0, math.sqrt(0.25 * S2_table) * 0.5 * 0.25 * 2.0, 0.25, p) == 0.25


# --- waypoint legs by hand: straights, collinear waypoints, the corner's distance and speed ----

S2_HAND = 84.0 * math.sqrt(5.0) / 25.0       # peak of sigma'' (at u = (5 - sqrt 5)/10)


def _step(dv, p=P):
    """Time and distance of the septic step 0 -> dv (transition_time's rule, written out)."""
    T = max(dv * 35.0 / 16.0 / p.a_t_max, math.sqrt(dv * S2_HAND / p.j_max))
    return T, T * dv / 2.0


def test_a_straight_leg_rises_to_cruise_speed_and_a_short_one_to_what_fits():
    # 3 m at cruise 0.5 m/s (a_t_max 0.5, j_max 1): each step 2.1875 s over 0.546875 m, 3.8125 s between
    path = make_path(P, waypoints=[[0, 0], [3, 0]])
    assert path.t_end == pytest.approx(2 * 2.1875 + (3.0 - 2 * 0.546875) / 0.5, rel=1e-12)
    assert path.sample(path.t_end / 2)[:4] == pytest.approx((1.5, 0.0, 0.5, 0.0), abs=1e-12)
    # 0.5 m: the peak v with twice the step's distance T v / 2 = 0.5 m, T = sqrt(v S2) (jerk-bound):
    # v = (0.5 / sqrt(S2))^(2/3) = 0.3217 m/s, the leg 2 T long
    short = make_path(P, waypoints=[[0, 0], [0.5, 0]])
    v = (0.5 / math.sqrt(S2_HAND)) ** (2.0 / 3.0)
    assert short.t_end == pytest.approx(2.0 * math.sqrt(v * S2_HAND), rel=1e-9)
    assert math.hypot(*short.sample(short.t_end / 2)[2:4]) == pytest.approx(v, rel=1e-9)


@pytest.mark.parametrize("with_point, without", [
    ([[0, 0], [1, 0], [2, 0], [2, 2]], [[0, 0], [2, 0], [2, 2]]),        # collinear before a corner
    ([[0, 0], [2, 0], [2, 1], [2, 2]], [[0, 0], [2, 0], [2, 2]]),        # and after it
    ([[0, 0], [1, 0], [2, 0], [3, 0]], [[0, 0], [3, 0]]),                # a straight through two
])
def test_a_collinear_waypoint_changes_nothing(with_point, without):
    a, b = make_path(P, waypoints=with_point), make_path(P, waypoints=without)
    assert a.t_end == pytest.approx(b.t_end, rel=1e-12)
    for k in range(101):
        t = a.t_end * k / 100
        assert a.sample_full(t) == pytest.approx(b.sample_full(t), abs=1e-9), t


def _chord_hand(phi, n=2000):
    """int_0^1 cos(phi (B(u) - 1/2)) du, B = 10u^3 - 15u^4 + 6u^5, by Simpson's rule (error ~1e-14)."""
    f = [math.cos(phi * (10 * u ** 3 - 15 * u ** 4 + 6 * u ** 5 - 0.5)) for u in (i / n for i in range(n + 1))]
    return (f[0] + f[-1] + 4 * sum(f[1:-1:2]) + 2 * sum(f[2:-1:2])) / (3 * n)


def _corner(phi, p):
    """The corner speed of a turn by phi between straights of 4 m: D = blend, L = 2 D cos(phi/2) / chord,
    kappa = phi/L b, b = 30u^2(1-u)^2; min of cruise, sqrt(a_n / kappa_max), (j / g)^(1/3), omega / kappa_max,
    sqrt(alpha / kappa'_max), g = max hypot(kappa^2, kappa') with its 1e-3 margin."""
    L = 2 * p.blend * math.cos(phi / 2) / _chord_hand(phi)
    kpk, dkpk = phi * 1.875 / L, phi * 10 / math.sqrt(3) / L ** 2
    n = 512 * 20
    g = 1.001 * max(math.hypot((phi / L * 30 * u * u * (1 - u) ** 2) ** 2, phi / L ** 2 * 60 * u * (1 - u) * (1 - 2 * u))
                    for u in (i / n for i in range(n + 1)))
    bounds = {"cruise": min(p.cruise_speed, p.v_max), "a_n": math.sqrt(p.a_n_max / kpk),
              "jerk": (p.j_max / g) ** (1 / 3), "omega": p.omega_max / kpk, "alpha": math.sqrt(p.alpha_max / dkpk)}
    return L, bounds


@pytest.mark.parametrize("phi, which, params", [
    (0.2, "cruise", {}),
    (math.pi / 2, "a_n", dict(a_n_max=0.05, j_max=50.0, omega_max=50.0, alpha_max=50.0)),
    (math.pi / 2, "jerk", dict(j_max=0.02, a_n_max=50.0, omega_max=50.0, alpha_max=50.0, a_t_max=5.0)),
    (math.pi / 2, "omega", dict(omega_max=0.3, a_n_max=50.0, j_max=50.0, alpha_max=50.0)),
    (math.pi / 2, "alpha", dict(alpha_max=0.3, a_n_max=50.0, j_max=50.0, omega_max=50.0)),
])
def test_a_corner_is_taken_at_the_speed_its_tightest_limit_allows(phi, which, params):
    p = P.replace(**params)
    L, bounds = _corner(phi, p)
    assert min(bounds, key=bounds.get) == which and sorted(bounds.values())[1] > 1.05 * bounds[which]
    path = make_path(p, waypoints=[[0, 0], [4, 0], [4 + 4 * math.cos(phi), 4 * math.sin(phi)]])
    leg = path.segments[0]
    assert [q.length for q in leg.pieces] == pytest.approx([4 - p.blend, L, 4 - p.blend], rel=1e-9)
    # the middle of the blend: heading phi / 2 (B(1/2) = 1/2); the speed is constant through the blend
    lo, hi = path.t_start, path.t_end
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if path.heading(mid)[0] < phi / 2 else (lo, mid)
    assert math.hypot(*path.sample(lo)[2:4]) == pytest.approx(bounds[which], rel=1e-5)


@pytest.mark.parametrize("pts, D", [
    ([[0, 0], [4, 0], [4, 4]], 0.5),          # the blend setting
    ([[0, 0], [0.6, 0], [0.6, 4]], 0.3),      # half the straight before
    ([[0, 0], [4, 0], [4, 0.6]], 0.3),        # half the straight after
])
def test_a_corner_leaves_its_straights_at_most_blend_and_half_of_each_before(pts, D):
    p = P.replace(kappa_max=50.0)
    leg = make_path(p, waypoints=pts).segments[0]
    first = math.hypot(pts[1][0] - pts[0][0], pts[1][1] - pts[0][1])
    second = math.hypot(pts[2][0] - pts[1][0], pts[2][1] - pts[1][1])
    L = 2 * D * math.cos(math.pi / 4) / _chord_hand(math.pi / 2)
    assert [q.length for q in leg.pieces] == pytest.approx([first - D, L, second - D], rel=1e-9, abs=1e-12)


def test_a_too_tight_corner_is_refused_with_its_waypoint_turn_and_curvature():
    L = 2 * 0.5 * math.cos(math.pi / 4) / _chord_hand(math.pi / 2)
    kpk = math.pi / 2 * 1.875 / L
    with pytest.raises(PathError) as exc:
        make_path(P.replace(kappa_max=1.0), waypoints=[[0, 0], [1, 0], [1, 1]])
    assert str(exc.value) == (f"the corner at waypoint 2 (1.0, 0.0) turns by 90.0 deg within 0.5 m of it: curvature "
                              f"{kpk:.3g} 1/m > kappa_max = 1.0 1/m. Move the waypoints apart, raise blend or "
                              "kappa_max, or make it a stop (spin_angle, stop flag)")


@pytest.mark.parametrize("pts", [
    [[0, 0], [10, 0], [10.3, 0.03]],                   # a fast gentle corner 0.15 m before the end
    [[0, 0], [10, 0], [10.3, 0.03], [10.3, 5]],        # ... and a slow sharp one right after it
    [[0, 0], [10, 0], [10.3, 0.03], [10.3, 5], [10.6, 5.03]],
])
def test_a_leg_brakes_in_time_for_a_slow_corner_or_its_end(pts):
    # the forward pass alone would leave the gentle corner at cruise speed with 0.15 m to stop in
    # (0.55 m needed): the reference would run past its geometry
    p = P.replace(kappa_max=100.0)
    path = make_path(p, waypoints=pts)
    for t in _times(path, 2000):
        f, fp, fm = path.sample_full(t), path.sample_full(t + H), path.sample_full(t - H)
        for a, b in ((0, 2), (1, 3), (2, 4), (3, 5)):
            assert (fp[a] - fm[a]) / (2 * H) == pytest.approx(f[b], abs=1e-6), (t, a)
        v = math.hypot(f[2], f[3])
        if v > 1e-9:
            assert abs(f[2] * f[4] + f[3] * f[5]) / v <= p.a_t_max * (1 + 1e-6)
    assert path.sample_full(path.t_end)[:2] == pytest.approx(pts[-1], abs=1e-9)


def test_waypoints_without_stop_flags_are_blended_and_flags_at_the_ends_change_nothing(tmp_path):
    from controller.paths import waypoint_path
    ref = make_path(P, waypoints=SQUARE)
    f = _csv(tmp_path, "x,y\n" + "".join(f"{x},{y}\n" for x, y in SQUARE), "square.csv")
    for path in (waypoint_path(SQUARE, P), load_path_file(f, P),
                 make_path(P, waypoints=[SQUARE[0] + [1]] + SQUARE[1:-1] + [SQUARE[-1] + [1]])):
        assert len(path.segments) == 1 and path.t_end == ref.t_end      # one leg, no stop
        assert path.sample_full(0.37 * ref.t_end) == ref.sample_full(0.37 * ref.t_end)


def test_a_turn_of_exactly_spin_angle_is_blended_and_a_corner_of_exactly_kappa_max_is_taken():
    from controller.paths.base import wrap
    from controller.paths.waypoints import _blend_peaks, _chord
    pts = [[0, 0], [1, 0], [1 + math.cos(1.2), math.sin(1.2)]]
    turn = wrap(math.atan2(math.sin(1.2), math.cos(1.2)) - math.atan2(0.0, 1.0))   # as the planner finds it
    assert turn == pytest.approx(1.2, abs=1e-15)
    assert len(make_path(P.replace(spin_angle=turn), waypoints=pts).segments) == 1
    assert len(make_path(P.replace(spin_angle=math.nextafter(turn, 0.0)), waypoints=pts).segments) == 3
    kpk = _blend_peaks(turn, 2.0 * 0.5 * math.cos(0.5 * turn) / _chord(turn))[0]
    make_path(P.replace(kappa_max=kpk), waypoints=pts)
    with pytest.raises(PathError, match="corner at waypoint 2"):
        make_path(P.replace(kappa_max=math.nextafter(kpk, 0.0)), waypoints=pts)


@pytest.mark.parametrize("pts, message", [
    ([[0, 0], [1]], "waypoint 2 = [1] is not a pair of numbers [x, y]"),
    ([[0, 1], [1, 1], [1, 1]], "waypoint 3 (1.0, 1.0) repeats waypoint 2: consecutive waypoints must differ "
                               "(to stop or turn on the spot, flag the waypoint)"),
    ([[1, 1], [1, -1]], None), ([[0, 0], [0, 1e-9]], None),     # (x, y) -> (x, -y) and 1e-9 m are moves
])
def test_a_bad_waypoint_is_refused_with_its_number_and_reason(pts, message):
    from controller.paths import waypoint_path
    if message is None:
        assert waypoint_path(pts, P).t_end > 0.0
        return
    with pytest.raises(PathError) as exc:
        waypoint_path(pts, P)
    assert str(exc.value) == message


@pytest.mark.parametrize("call, message", [
    (lambda: make_path(ReferenceParams(curve=1), waypoints=[[0, 0], [1, 0]]),
     "curve = 1 (circle) is a built-in curve: waypoints and a path file need curve = 0 (path)"),
    (lambda: make_path(ReferenceParams(curve=4), file="r.csv"),
     "curve = 4 (line) is a built-in curve: waypoints and a path file need curve = 0 (path)"),
    (lambda: make_path(P), "curve = 0 (path) needs either waypoints or a path file, not neither"),
    (lambda: make_path(P, waypoints=[[0, 0], [1, 0]], file="r.csv"),
     "curve = 0 (path) needs either waypoints or a path file, not both"),
    (lambda: make_path(P, waypoints=[[0, 0], 5]), "waypoint 2 = 5 is not [x, y] or [x, y, stop]"),
    (lambda: make_path(P, waypoints=[[0, 0], [1, 0, 0, 1]]), "waypoint 2 = [1, 0, 0, 1] is not [x, y] or [x, y, stop]"),
    (lambda: make_path(P, waypoints=[[0, 0], [1, 0, 2]]), "waypoint 2 = [1, 0, 2]: its stop flag must be 0 or 1"),
    (lambda: make_path(P, waypoints=[[0, 0, 0], [1, 0, 1]]), None),
])
def test_make_path_refuses_a_mismatched_request_whole(call, message):
    if message is None:
        assert call().kind == "waypoints"
        return
    with pytest.raises(PathError) as exc:
        call()
    assert str(exc.value) == message


def test_a_path_rests_before_its_start_and_after_its_end_exactly():
    from controller.paths.base import Segments
    with pytest.raises(PathError) as exc:
        Segments([], "waypoints")
    assert str(exc.value) == "a path needs at least one segment"
    # a start off the diagonal, heading 0.6435 rad (3-4-5)
    path = make_path(P, waypoints=[[1.0, 2.0], [4.0, 6.0], [8.0, 6.0]])
    th0 = math.atan2(4.0, 3.0)
    assert path.sample_full(path.t_start - 1.0) == pytest.approx((1.0, 2.0, 0, 0, 0, 0, 0, 0, th0, 0, 0), abs=1e-15)
    ts, pts = _spiral_samples(turns=0.4, T=10.0, n=21)
    timed = timed_path(ts, pts, LOOSE)
    for t in (10.0, 11.0):               # at t_end itself too: exact zeros, not the spline's last bits
        s = timed.sample_full(t)
        assert s[2:8] == (0.0,) * 6 and s[9:] == (0.0, 0.0)


def test_a_timed_path_that_stops_for_an_instant_has_the_tangential_acceleration_of_its_timing():
    # u(t) = (t - 0.15)^3 + 27 d^3 (d = 0.05 s) sampled exactly: the quartic fits reproduce the cubic, so
    # at the middle sample u' = u'' = 0 (the reference stands still for an instant) and u''' = 6 m/s3.
    # There |a_t| is |r_ddot| = |u''| = 0, not the jerk; elsewhere |a_t| peaks at 5.43 m/s2 (the
    # pieces from and to rest), so a limit of 5.7 m/s2 holds
    d = 0.05
    ts = [k * d for k in range(7)]
    pts = [[((k - 3) * d) ** 3 + 27 * d ** 3, 0.0] for k in range(7)]
    p = LOOSE.replace(j_max=5000.0, a_t_max=5.7)
    path = timed_path(ts, pts, p)
    s = path.sample_full(3 * d)
    assert s[2:6] == pytest.approx((0.0,) * 4, abs=1e-15) and s[6] == pytest.approx(6.0, rel=1e-12)
    with pytest.raises(PathError, match="exceeds the tangential acceleration limit"):
        timed_path(ts, pts, p.replace(a_t_max=5.0))

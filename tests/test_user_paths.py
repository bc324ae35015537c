"""The user's own path end to end: a scenario's [reference] table through run.py, the
ReferenceGenerator FMU between controller and plant, the metrics and the recording judged
against the generated route, the SSP with the route packed in it run by libcosim, and bad
routes refused with one message and nothing written."""
from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

from cosim import run as run_cli
from cosim import scenarios as scn
from cosim.engine.reference import builtin_only, needs_generator, route_csv
from cosim.engine.system import REFERENCE, closed_loop

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_interop import H, H_NS, run_libcosim, run_master  # noqa: E402
from test_recording import static_value  # noqa: E402

ROUTE = [[0.0, 0.0], [8.0, 0.0], [8.0, 6.0], [0.0, 6.0], [0.0, 0.0]]


def test_which_tables_need_the_generator():
    assert builtin_only({"curve": "circle"}) == 1 and not needs_generator({"curve": "circle"})
    assert builtin_only({"curve": 5}) == 5
    assert needs_generator({"curve": "circle", "radius": 3.0})       # a sized curve
    assert needs_generator({"waypoints": ROUTE}) and not needs_generator({})
    assert route_csv({"waypoints": [[0, 0], [1, 2, 1]]}) == "x,y,stop\n0.0,0.0,0\n1.0,2.0,1\n"


def test_a_user_path_puts_the_generator_between_controller_and_plant(fmu_dir):
    instances, conns = closed_loop("asmc", fmu_dir, {}, {}, reference={"waypoints": ROUTE})
    assert [i.name for i in instances] == ["controller", REFERENCE, "plant"]
    assert instances[0].parameters == {"trajectory": 0, "ref_heading": 1}
    assert instances[1].parameters["curve"] == 0 and Path(instances[1].parameters["path_file"]).is_file()
    fed = sorted(c.dst_var for c in conns if c.src == REFERENCE)
    assert fed == sorted(["x_ref", "y_ref", "x_ref_dot", "y_ref_dot", "x_ref_ddot", "y_ref_ddot", "x_ref_dddot",
                          "y_ref_dddot", "theta_ref", "theta_ref_dot", "theta_ref_ddot"])
    assert all(c.dst == "controller" for c in conns if c.src == REFERENCE)
    # a table naming a built-in curve only keeps the curve inside the controller FMU
    instances, _ = closed_loop("asmc", fmu_dir, {}, {}, reference={"curve": "figure-eight"})
    assert [i.name for i in instances] == ["controller", "plant"] and instances[0].parameters == {"trajectory": 5}


@pytest.mark.slow
def test_lab_route_runs_and_is_judged_against_the_smoothed_route(run_py, tmp_path):
    out = tmp_path / "out"
    proc = run_py("--scenario", "lab-route", "--stop-time", "25", "--out", out)
    assert proc.returncode == 0, proc.stderr
    assert "route of lab-route: waypoints path from 5 waypoints" in proc.stdout
    import json
    (asmc,) = [r for r in json.loads((out / "metrics.json").read_text()) if r["controller"] == "asmc"]
    # measured: 0.0084 m over 45 s under lab conditions at 200 Hz (DOSM 0.22 m)
    assert asmc["status"] == "ok" and asmc["max_error_after_10s_m"] < 0.02, asmc
    # the plane view draws the route the generator played: its corners are rounded, inside the polyline
    xy = np.asarray(static_value(out / "compare-lab-route.rrd", "/world/reference", "LineStrips2D:strips")[0])
    path = scn.load("lab-route").reference_path()
    expect = np.array([path.sample(t)[:2] for t in np.linspace(0.0, 25.0, len(xy))])
    np.testing.assert_allclose(xy, expect, rtol=0, atol=2e-6)   # LineStrips2D stores float32
    # the corner (8, 0) is cut: the route passes inside it, by more than a decimetre
    assert np.hypot(xy[:, 0] - 8.0, xy[:, 1]).min() > 0.1
    assert xy[:, 0].max() <= 8.0 + 1e-6 and xy[:, 1].min() >= -1e-6


@pytest.mark.slow
def test_libcosim_runs_the_route_ssp_like_our_master(built, tmp_path):
    from cosim.interop.ssp import write_scenario_ssp
    ssp = write_scenario_ssp(built.fmus, scn.load("lab-route"), path=tmp_path / "lab-route.ssp")
    n = 5000      # 5 s here; 20 s measured: within 5e-14 m (docs/your-robot.md)
    _, ours, params = run_master(ssp, n * H)
    assert params[REFERENCE]["path_file"] == "route.csv"      # packed into the FMU's resources
    lt, theirs, _ = run_libcosim(ssp, n)
    assert np.abs(ours[lt // H_NS] - theirs).max() <= 1e-9
    assert math.hypot(*(ours[-1, :2] - ours[0, :2])) > 1.0          # and the robot went somewhere


BAD_ROUTES = {
    "one waypoint": ("waypoints = [[0.0, 0.0]]", "at least 2"),
    "repeated points": ("waypoints = [[0.0, 0.0], [1.0, 0.0], [1.0, 0.0], [2.0, 1.0]]", "repeat"),
    "nan cell": ("waypoints = [[0.0, 0.0], [nan, 1.0]]", "nan"),
    "zero limit": ("waypoints = [[0.0, 0.0], [4.0, 0.0]]\na_t_max = 0.0", "a_t_max"),
    "negative limit": ("waypoints = [[0.0, 0.0], [4.0, 0.0]]\nv_max = -1.0", "v_max"),
    "missing file": ('file = "no-such-route.csv"', "no-such-route.csv"),
    "time not increasing": ('file = "timed.csv"', "increas"),
    "text cell": ('file = "text.csv"', "line 3"),
    "curvature beyond the limits": ("waypoints = [[0.0, 0.0], [4.0, 0.0], [4.0, 3.0]]\nkappa_max = 0.05",
                                    "curvature 3.47 1/m > kappa_max"),
}


@pytest.mark.parametrize("case", sorted(BAD_ROUTES))
def test_a_bad_route_is_refused_with_one_message_and_nothing_written(case, tmp_path, capsys):
    table, words = BAD_ROUTES[case]
    (tmp_path / "timed.csv").write_text("t,x,y\n0,0,0\n1,1,0\n1,2,0\n2,3,0\n")
    (tmp_path / "text.csv").write_text("x,y\n0,0\n1,abc\n2,2\n")
    sc = tmp_path / "route.toml"
    sc.write_text(f"stop_time = 5.0\n[reference]\n{table}\n")
    out = tmp_path / "out"
    assert run_cli.main(["--scenario", str(sc), "--out", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and str(sc) in err and words.lower() in err.lower(), err
    assert "Traceback" not in err and len(err.strip().splitlines()) <= 3
    assert not out.exists()


def test_a_study_over_a_user_path_is_refused_not_run_on_the_circle(tmp_path):
    from cosim.engine.checks import UsageError
    from cosim.sweeps.study import load_study
    spec = tmp_path / "s.toml"
    spec.write_text('scenario = "lab-route"\ncontrollers = ["asmc"]\n[grid]\n"plant.m_G" = {values = [1.0, 1.1]}\n')
    with pytest.raises(UsageError, match="tracks a user path"):
        load_study(spec)


def test_route_file_is_the_tables_file_or_its_waypoints_written_once_by_content(tmp_path, monkeypatch):
    from cosim.engine.reference import route_file
    import hashlib
    import tempfile
    monkeypatch.setattr(tempfile, "gettempdir", lambda: str(tmp_path))     # a fresh wmr_routes/
    assert route_file({"curve": "circle"}) is None
    f = tmp_path / "r.csv"
    assert route_file({"file": str(f)}) == f.resolve()
    table = {"waypoints": [[0, 0], [2.5, 0, 1], [2.5, 1]]}
    text = "x,y,stop\n0.0,0.0,0\n2.5,0.0,1\n2.5,1.0,0\n"
    out = route_file(table)
    name = hashlib.sha256(text.encode()).hexdigest()[:16] + ".csv"
    assert out == tmp_path / "wmr_routes" / name
    assert out.read_text() == text
    assert sorted(p.name for p in out.parent.iterdir()) == [name]          # no temporary left
    out.write_text("kept")                                                  # named by content: never rewritten
    assert route_file(dict(table)) == out and out.read_text() == "kept"


def test_generator_parameters_name_the_curve_by_id_and_the_route_file(tmp_path):
    from cosim.engine.reference import generator_parameters, route_file
    assert generator_parameters({"curve": "figure-eight", "eight_size": 2.0}) == {"curve": 5, "eight_size": 2.0}
    assert generator_parameters({"radius": 2.0}) == {"curve": 1, "radius": 2.0}      # circle by default
    wp = {"waypoints": [[0.0, 0.0], [3.0, 0.0]], "v_max": 0.4}
    assert generator_parameters(wp) == {"v_max": 0.4, "curve": 0, "path_file": str(route_file(wp))}
    assert generator_parameters(wp, "/x/given.csv") == {"v_max": 0.4, "curve": 0, "path_file": "/x/given.csv"}
    f = tmp_path / "route.csv"
    assert generator_parameters({"file": str(f), "curve": "path"}) == {"curve": 0, "path_file": str(f.resolve())}
    assert generator_parameters({"file": str(f)}) == {"curve": 0, "path_file": str(f.resolve())}   # path by default


def test_path_of_sampler_and_sample_xy_of_a_table(tmp_path, monkeypatch):
    from controller.reference import FROM_INPUTS, circle
    from cosim.engine.reference import path_of, sample_xy, sampler
    (tmp_path / "r.csv").write_text("x,y\n0,0\n2,0\n")
    p = path_of({"file": "r.csv"}, base_dir=tmp_path)
    assert p.kind == "waypoints" and p.sample(0.0)[:2] == (0.0, 0.0)
    monkeypatch.chdir(tmp_path)                                             # file relative to "." by default
    assert path_of({"file": "r.csv"}).t_end == p.t_end
    assert p.sample(p.t_end + 1.0)[:2] == pytest.approx((2.0, 0.0), abs=1e-12)   # at rest at the end
    assert sampler(1, p) == p.sample and sampler(FROM_INPUTS, None) is None and sampler(1, None) is circle
    line = path_of({"curve": "line", "line_speed": 0.25})
    xy = sample_xy(line.sample, 2.0, 6.0, n=5)
    # the line from the origin along +x at 0.25 m/s, at t = 2, 3, 4, 5, 6 s
    assert xy.shape == (5, 2)
    assert xy[:, 0].tolist() == pytest.approx([0.5, 0.75, 1.0, 1.25, 1.5], abs=1e-15)
    assert xy[:, 1].tolist() == [0.0] * 5
    assert sample_xy(line.sample, 0.0, 1.0).shape == (2000, 2)


def test_builtin_only_refuses_what_is_not_a_built_in_curve():
    assert builtin_only({"curve": "path"}) is None and builtin_only({"curve": 0}) is None
    assert builtin_only({"curve": 9}) is None and builtin_only({"curve": "spiral"}) is None
    assert builtin_only({"curve": "trifolium-printed"}) == 3

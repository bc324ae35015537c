"""The controller set for real robots (asmc_lab, AsmcLabController), the shipped user-path
scenarios and the generated tables of docs/your-robot.md."""
from __future__ import annotations

import json
import math
from dataclasses import fields

import pytest

from controller import registry
from controller.asmc import Asmc, AsmcParams
from controller.asmc_lab import ESTIMATOR_FIELDS, LAB_FIELDS, AsmcLabParams, lab_set
from controller.common import Measurement
from cosim import scenarios as scn
from cosim.report import your_robot as yr

ROUTES = ("lab-route", "lab-rest-to-rest", "lab-lane-change")


def _changed(p) -> dict:
    """The fields of p that differ from the paper's law (AsmcParams' defaults)."""
    paper = AsmcParams()
    return {f.name: getattr(p, f.name) for f in fields(p) if getattr(p, f.name) != getattr(paper, f.name)}


def test_lab_defaults_are_lab_route_asmc_table():
    table = scn.load("lab-route").per_controller["asmc"]
    assert lab_set() == table                                  # every value, and no more names
    assert set(table) == set(LAB_FIELDS)
    # and nothing else differs from the paper's law: the table says all the lab set is
    assert _changed(AsmcLabParams()) == {k: v for k, v in table.items() if v != getattr(AsmcParams(), k)}
    assert _changed(AsmcLabParams()) == {"switching": 1, "estimator": 2, "model_terms": 1,
                                         "anti_windup": 1, "tau_max": 20.0}


LAB_SCENARIOS = tuple(n for n in scn.available() if n.startswith("lab-"))
GRIP_FIELDS = ("grip_mu", "wheel_load", "catch_up_speed")
SPIN_FIELDS = ("spin_time", "spin_speed")


@pytest.mark.parametrize("name", LAB_SCENARIOS)
def test_each_lab_scenarios_asmc_table_is_derived_from_the_one_source(name):
    """The [asmc] tables of cosim/scenarios/lab-*.toml stay written out for a user to read and
    change, but their values are AsmcLabParams' defaults (controller/asmc_lab.py, the one source of
    the lab set), by one of its two lists of names: LAB_FIELDS or ESTIMATOR_FIELDS, in order."""
    sc = scn.load(name)
    table = dict(sc.per_controller["asmc"])
    if sc.plant.get("tyre_model"):
        # on tyres the lab set is told the floor too (controller/traction.py): the floor's mu as
        # the plant has it outside any patch, and the catch-up limit of its sliding surface
        grip = {k: table.pop(k) for k in GRIP_FIELDS}
        assert grip["grip_mu"] == sc.plant["mu_R"] == sc.plant["mu_L"] and grip["catch_up_speed"] > 0.0
        # and, where the floor has ice, how fast a spinning wheel is brought back (lab-ice.toml)
        spin = {k: table.pop(k) for k in SPIN_FIELDS if k in table}
        assert not spin or (sc.plant["patch_mu"] < sc.plant["mu_R"] and spin["spin_time"] >= sc.controller_period)
    names = tuple(table)
    assert names in (LAB_FIELDS, ESTIMATOR_FIELDS), names
    want = lab_set(names)
    toml = "\n".join(f"{k} = {v!r}" for k, v in want.items())
    assert table == want, f"{name}.toml's [asmc] should read:\n{toml}"
    assert [type(v) for v in table.values()] == [type(v) for v in want.values()]   # 1 is not 1.0


def test_the_lab_sets_one_source_holds_the_lab_values():
    """Guard on the source itself: the lab set of docs/estimator.md (a change here is a change
    of every lab scenario, and of this test)."""
    assert lab_set(ESTIMATOR_FIELDS) == {
        "switching": 1, "estimator": 2, "model_terms": 1, "anti_windup": 1, "tau_max": 20.0, "motor_lag": 0.0,
        "dist_model": 0, "q_dist": 0.03, "tau_rate_max": 0.0,
        "sigma_pose": 0.002, "sigma_theta": 0.002, "sigma_vel": 0.02, "sigma_omega": 0.01, "sigma_acc": 0.2}
    assert set(LAB_FIELDS) < set(ESTIMATOR_FIELDS)


@pytest.mark.parametrize("route", ROUTES[1:])
def test_the_new_routes_run_the_same_lab_set(route):
    sc = scn.load(route)
    assert sc.per_controller["asmc"] == scn.load("lab-route").per_controller["asmc"]
    assert sc.controller_period == 0.005 and sc.plant["sensor_period"] == 0.005   # 200 Hz
    assert sc.plant["tau_limit"] == 20.0 and sc.plant["eta_dot_slip"] == 0.0
    path = sc.reference_path()
    assert 30.0 < path.t_end < sc.stop_time - 5.0              # at rest well before the end
    start = path.sample_full(0.0)
    assert start[:2] == (sc.plant["x0"], sc.plant["y0"])
    assert start[8] == pytest.approx(sc.plant["theta0"], abs=1e-9)        # the plant starts on the route


def test_asmc_controller_stays_the_papers_law_and_the_lab_set_is_not_in_the_default_run():
    assert _changed(AsmcParams()) == {}
    spec = registry.get("asmc_lab")
    assert spec.law is Asmc and spec.model_id == "AsmcLabController" and not spec.in_default_run
    assert registry.default_names() == ("asmc", "dosm")
    assert [f.name for f in fields(AsmcLabParams)] == [f.name for f in fields(AsmcParams)]
    meta = {n: m for n, _, m in AsmcLabParams.describe()}
    paper_meta = {n: m for n, _, m in AsmcParams.describe()}
    assert meta["switching"] == paper_meta["switching"]        # unit, range, meaning kept
    assert "your motors' limit" in meta["tau_max"]["doc"] and meta["tau_max"]["unit"] == "N.m"


def test_lab_law_equals_asmc_with_the_lab_table():
    """AsmcLabController is AsmcController with lab-route's [asmc] table, to the last bit."""
    a = Asmc(AsmcParams(**lab_set(), trajectory=1))
    b = Asmc(AsmcLabParams(trajectory=1))
    from controller.reference import BUILTIN
    ref = BUILTIN[1]
    for k in range(200):
        t = 0.005 * k
        m = Measurement(5.0 + 0.01 * math.sin(t), -3.2 + 0.3 * t, math.pi / 2, 0.0, 0.3, 0.05,
                        0.1, 0.0, 0.0, 2.0, 1.9)
        assert a.step(t, 0.005, m, ref(t)) == b.step(t, 0.005, m, ref(t))
    assert a.diag == b.diag and a.tau != (0.0, 0.0)


def test_a_robots_scenario_sets_plant_and_nominal_model_and_scales_the_disturbance():
    small = yr.ROBOTS[1]
    assert small["tau_max"] == 3.0 and small["model"]["r"] == 0.05 and small["model"]["b"] == 0.15
    assert small["model"]["m_G"] + 2 * small["model"]["m_w"] == pytest.approx(4.0, abs=1e-12)
    for ctrl in ("asmc_lab", "dosm"):
        sc = yr.scenario_for("lab-route", small, ctrl)
        for k, v in small["model"].items():
            assert sc.plant[k] == v and sc.per_controller[ctrl][k] == v
        assert sc.plant["tau_limit"] == 3.0
        assert sc.plant["dist_bias_R"] == pytest.approx(2.0 * 3.0 / 20.0, rel=1e-15)
        assert sc.per_controller[ctrl].get("tau_max") == 3.0     # both told the motors' limit
        scn.check_params("x", "plant", sc.plant)
        scn.check_params("x", ctrl, sc.per_controller[ctrl])


def test_wheel_and_box_inertias_by_hand():
    assert yr.wheel_inertias(2.0, 0.1, 0.06) == pytest.approx((0.01, 0.005 + 0.0006), rel=1e-12)
    assert yr.box_inertia(12.0, 0.5, 0.4) == pytest.approx(0.41, rel=1e-12)
    acc, yaw = yr.authority(yr.ROBOTS[0])        # the paper's robot at 20 N.m
    # at rest, equal torques: (m11 + m12) phi_ddot = tau, m11 + m12 = m_G r^2/2 + 2 m_w r^2 + I_w
    assert acc == pytest.approx(0.15 * 20.0 / (10.0 * 0.15 ** 2 / 2 + 2 * 2.0 * 0.15 ** 2 + 0.1), rel=1e-12)
    # opposite torques: (m11 - m12) phi_ddot = tau, omega_dot = r phi_ddot / b
    m11_m12 = 2 * (10.0 * 0.2 ** 2 + 4.0 + 2 * 0.05) * 0.15 ** 2 / (4 * 0.3 ** 2) + 2 * 2.0 * 0.15 ** 2 + 0.1
    assert yaw == pytest.approx(0.15 * 20.0 / (0.3 * m11_m12), rel=1e-12)


def test_your_robot_doc_robots_table_is_current():
    # regenerate with: python cosim/your_robot.py --tables-only
    text = yr.DOC.read_text()
    assert yr.render_into(text, None) == text
    assert "<!-- your_robot:results -->" in text and "<!-- your_robot:robots -->" in text


def test_the_docs_own_path_example_loads(tmp_path):
    import re
    toml = re.search(r"```toml\n(.*?)```", yr.DOC.read_text(), re.S).group(1)
    (tmp_path / "my-route.toml").write_text(toml)
    sc = scn.load(str(tmp_path / "my-route.toml"))
    assert sc.per_controller["asmc_lab"] == {"m_G": 26.0, "r": 0.1, "tau_max": 40.0}
    path = sc.reference_path()
    assert 20.0 < path.t_end < sc.stop_time
    assert path.sample_full(0.0)[:2] == (sc.plant["x0"], sc.plant["y0"])


def test_render_fills_the_measured_tables_from_rows():
    rows = [{"robot": rb["label"], "path": p, "controller": c, "status": "ok",
             "max_error_after_10s_m": 0.01 * (i + 1), "torque_ripple_rms_after_4s_Nm": 0.5,
             "peak_torque_Nm": 6.0, "saturated_fraction": 0.0}
            for i, (rb, p, c) in enumerate((rb, p, c) for rb in yr.ROBOTS for p in yr.PATHS
                                           for _, c in yr.CONTROLLERS)]
    rows[-1] = dict(rows[-1], status="failed")
    text = "a\n<!-- your_robot:results -->\nold\n<!-- /your_robot -->\n<!-- your_robot:summary -->\n<!-- /your_robot -->\n"
    out = yr.render_into(text, rows)
    assert "old" not in out and "| 30 kg | lab-lane-change | 0.1700 | 0.500 | 6.0 | 0.000 | failed |" in out
    assert "- ASMC (lab set): worst err10 0.1700 m (30 kg, lab-lane-change) over 9 runs" in out
    assert "1 runs failed" in out
    with pytest.raises(ValueError, match="unknown generated block 'nope'"):
        yr.render_into("<!-- your_robot:nope -->\n<!-- /your_robot -->", rows)


ASMC_BOUND = 0.03    # m, max_error_after_10s_m on every shipped user route (issue 21)


@pytest.mark.slow
def test_shipped_routes_run_through_run_py_within_the_bound(run_py, tmp_path):
    args = [a for r in ROUTES for a in ("--scenario", r)]
    r = run_py(*args, "--controller", "asmc_lab", "--jobs", "2", "--out", tmp_path, timeout=1200)
    assert r.returncode == 0, r.stderr
    rows = {row["scenario"]: row for row in json.loads((tmp_path / "metrics.json").read_text())}
    assert set(rows) == set(ROUTES)
    for route, row in rows.items():
        assert row["status"] == "ok", row
        assert row["max_error_after_10s_m"] <= ASMC_BOUND, (route, row["max_error_after_10s_m"])
        assert row["saturated_fraction"] < 0.01, (route, row["saturated_fraction"])
        assert (tmp_path / f"{route}-asmc_lab.rrd").is_file()


def test_the_shipped_lane_change_file_is_what_its_generator_writes(tmp_path):
    import importlib.util
    spec = importlib.util.spec_from_file_location("lane_change", yr.ROOT / "tools" / "lane_change.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert mod.main([str(tmp_path / "lc.csv")]) == 0
    assert (tmp_path / "lc.csv").read_text() == mod.OUT.read_text()
    # the septic step and its integral (the speed-up's distance) by hand at u = 1/2 and 1
    assert mod.step7(0.5) == 0.5 and mod.step7(1.0) == 1.0 and mod.step7_integral(1.0) == 0.5


def test_one_run_job_tags_its_row(monkeypatch):
    from cosim.engine import runner

    class Res:
        def as_json(self):
            return {"status": "ok"}

    seen = []
    monkeypatch.setattr(runner, "run_one", lambda sc, c, **kw: seen.append((sc, c)) or Res())
    assert yr._job(("table", "lab-route", 2, "dosm", "x")) == {"status": "ok", "path": "lab-route", "robot": "30 kg"}
    assert seen[-1][0].plant["m_G"] == 26.0 and seen[-1][1] == "dosm"
    last = len(yr.VARIATIONS) - 1
    assert yr._job(("variation", last, "x"))["variation"] == yr.VARIATIONS[last][0]
    assert seen[-1][1] == "dosm" and seen[-1][0].per_controller["dosm"]["K_s"] == 1.5
    sc, _ = seen[-1]
    assert sc.controller_period == 0.005 and sc.plant["tau_limit"] == 3.0


def test_relabel_keeps_the_fields_unit_range_and_meaning_and_appends_the_note():
    from controller.asmc_lab import relabel
    base = dict(AsmcParams.__dataclass_fields__["tau_max"].metadata)
    f = relabel("tau_max", 7.5, "your motors")
    assert f.default == 7.5 and dict(f.metadata) == {**base, "doc": base["doc"] + "; your motors"}
    g = relabel("switching", 1)
    assert g.default == 1 and dict(g.metadata) == dict(AsmcParams.__dataclass_fields__["switching"].metadata)

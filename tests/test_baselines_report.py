"""docs/baselines.md's report renders its tables, summary and figures from a fake set of rows
(no run), and its jobs are the scenarios they claim to be."""
from __future__ import annotations

import math
from pathlib import Path

import pytest

from cosim.report import baselines, baselines_figures, baselines_runs as br, baselines_summary
from plant.wmr import PlantParams

ROOT = Path(__file__).resolve().parents[1]
# a made-up err10 (m) and ripple (N.m) per variant: the tuned ASMC lab set best on error, the tuned
# CT-PID on ripple
ERR = {"ASMC (paper)": 0.02, "ASMC (lab set)": 0.0134, "ASMC (lab set, tuned)": 0.0118,
       "ASMC (estimator set)": 0.0120, "ASMC (estimator set, tuned)": 0.0125, "DOSM (paper)": 0.18, "DOSM (tuned)": 0.14, "CT-PID": 0.0166,
       "CT-PID (tuned)": 0.019, "Kanayama-PI": 0.041, "Kanayama-PI (tuned)": 0.035}
RIPPLE = {"ASMC (paper)": 4.0, "ASMC (lab set)": 2.4, "ASMC (lab set, tuned)": 1.1, "ASMC (estimator set)": 0.5,
          "ASMC (estimator set, tuned)": 0.45, "DOSM (paper)": 12.9, "DOSM (tuned)": 9.0, "CT-PID": 2.1, "CT-PID (tuned)": 0.3, "Kanayama-PI": 4.9,
          "Kanayama-PI (tuned)": 3.8}


def fake_rows():
    rows = []
    for key, job in br.jobs().items():
        lv = job["tags"].get("level", 1.0)
        row = dict(job["tags"], job=key, kind=job["kind"], variant=job["variant"], status="ok", error="",
                   scenario=job["base"], stop_time_s=job["stop"] or 40.0, controller_period_s=0.005,
                   max_ex_after_2s_m=0.01, settle_time_5cm_s=3.0, peak_torque_Nm=20.0,
                   peak_torque_2_to_4s_Nm=15.0, saturated_fraction=0.01)
        row[br.ERR] = ERR[job["variant"]] * (1.0 + lv)
        row[br.RIPPLE] = RIPPLE[job["variant"]]
        rows.append(row)
    return rows


@pytest.fixture(scope="module")
def rows():
    return fake_rows()


def test_the_estimator_set_is_the_benchmarks_set_from_its_one_source():
    from benchmarks.estimator_targets import ESTIMATOR_SET
    from controller.asmc_lab import ESTIMATOR_FIELDS, AsmcLabParams
    assert br.ESTIMATOR_SET == ESTIMATOR_SET
    assert br.ESTIMATOR_SET == {k: getattr(AsmcLabParams(), k) for k in ESTIMATOR_FIELDS}
    assert (br.ESTIMATOR_SET["estimator"], br.ESTIMATOR_SET["q_dist"], br.ESTIMATOR_SET["tau_max"]) == (2, 0.03, 20.0)


def test_jobs_are_the_cases_they_name():
    jobs = br.jobs()
    kinds = {}
    for job in jobs.values():
        kinds[job["kind"]] = kinds.get(job["kind"], 0) + 1
    n, lab = len(br.LABELS), len(br.LAB_LABELS)
    assert kinds == {"case": 4 * n, "condition": len(br.CONDITIONS) * n, "tune_seed": 2 * lab, "noise": 4 * lab,
                     "slip": 4 * lab, "starts": 20 * lab, "mismatch": 5 * br.MISMATCH_SAMPLES * n}
    # the paper's cases have no torque limit, so no law has one
    sc, ctrl = br.scenario_of(jobs["case|paper-circle|ASMC (estimator set)"])
    assert ctrl == "asmc" and sc.per_controller["asmc"]["tau_max"] == 0.0 and sc.per_controller["asmc"]["estimator"] == 2
    sc, ctrl = br.scenario_of(jobs["case|lab-circle|ASMC (estimator set)"])
    assert sc.per_controller["asmc"] == br.ESTIMATOR_SET and sc.controller_period == 0.005
    sc, ctrl = br.scenario_of(jobs["case|lab-circle|DOSM (tuned)"])
    assert ctrl == "dosm" and sc.controller_params("dosm")["K_v"] == br.DOSM_TUNED["K_v"]
    sc, _ = br.scenario_of(jobs["case|lab-circle|ASMC (paper)"])
    assert "asmc" not in sc.per_controller
    sc, _ = br.scenario_of(jobs["noise|lab-circle|CT-PID|level=3.0"])
    assert sc.plant["sigma_pose"] == pytest.approx(0.006, rel=1e-12) and sc.plant["sigma_acc"] == pytest.approx(0.6)
    sc, _ = br.scenario_of(jobs["slip|lab-circle|CT-PID|level=2.0"])
    assert (sc.plant["slip_amp_R"], sc.plant["eta_dot_slip"]) == pytest.approx((0.6, 0.4), rel=1e-12)
    sc, _ = br.scenario_of(jobs["condition|lab-circle|Kanayama-PI|condition=torque limit 20 N.m only, Tc 1 ms"])
    assert sc.plant["tau_limit"] == 20.0 and sc.plant["sigma_pose"] == 0.0 and sc.controller_period == 0.001
    sc, _ = br.scenario_of(jobs["mismatch|paper-circle|CT-PID|level=2.0|sample=1"])
    m_G = PlantParams().m_G
    assert sc.plant["slip_amp_R"] == pytest.approx(0.6) and 0.7 * m_G <= sc.plant["m_G"] <= 1.3 * m_G
    assert sc.plant["m_G"] != m_G and "tau_limit" not in sc.plant


def test_tables_render_from_rows(rows, tmp_path):
    text = baselines.render(rows, runs=tmp_path)      # no tuning study there: "(not run)"
    assert text.count("## Summary for the README") == 1
    # lab-circle's table: CT-PID's err10 (0.0166 x 2, level 1) and J = 3.32 + 2.1
    lab = text[text.index("### lab-circle"):text.index("### lab-trifolium")]
    line = next(x for x in lab.splitlines() if x.startswith("| CT-PID |"))
    assert line.startswith("| CT-PID | 0.0332 |") and line.endswith("| 5.4 |")
    # the conditions grid: one line per condition, one err10 / ripple cell per variant
    assert "| ideal, Tc 1 ms | 0.0400 / 4.00 | 0.0268 / 2.40 | 0.0236 / 1.10 | 0.0240 / 0.50 | 0.0250 / 0.45 |" in text
    # the starts: all 20 settled at 3 s
    assert "| Kanayama-PI | 20 | 20 of 20 | 3.00 | 0.0820 |" in text
    # the mismatch grid: slip 2x, err10 x 3
    assert "| 2x | 0.0600 / 4.00 | 0.0402 / 2.40 | 0.0354 / 1.10 | 0.0360 / 0.50 |" in text
    # the slip grid's 1x row is the noise grid's 1x run
    slip = text[text.index("| slip | ASMC (lab set)"):]
    assert "| 1x | 0.0268 / 2.40 |" in slip
    assert "| ASMC (lab set) | fair-asmc-lab | (not run) | 0.0268 / 2.40 / 5.08 |" in text


def test_a_failed_run_shows_as_failed(rows, tmp_path):
    bad = [dict(r, status="failed", **{br.ERR: None}) if r["job"] == "case|lab-circle|CT-PID" else r for r in rows]
    text = baselines.render(bad, runs=tmp_path)
    assert "| CT-PID | failed | failed |" in text


def test_each_controller_is_judged_at_its_pick_on_the_tuning_seeds(rows):
    # J on the seeds 2 and 3: ASMC lab 5.08, lab tuned 3.46, estimator 2.9, estimator tuned 2.95;
    # CT-PID 5.42, tuned 4.1
    assert br.choice(rows, "asmc") == "ASMC (estimator set)"
    assert br.choice(rows, "ctpid") == "CT-PID (tuned)" and br.choice(rows, "dosm") == "DOSM (tuned)"
    # a failed tuning-seed run rules a variant out; the reported seed 1 never picks
    bad = [dict(r, status="failed") if r["job"] == "tune_seed|lab-circle|ASMC (estimator set)|seed=2" else r
           for r in rows]
    assert br.choice(bad, "asmc") == "ASMC (estimator set, tuned)"
    good = [dict(r, **{br.ERR: 1e-6}) if r["job"] == "case|lab-circle|CT-PID" else r for r in rows]
    assert br.choice(good, "ctpid") == "CT-PID (tuned)"


def test_summary_names_who_wins_where(rows):
    text = "\n".join(baselines_summary.summary_lines(rows))
    # lab-circle: the estimator set 0.0240 m against the tuned CT-PID's 0.0380 m
    assert "the ASMC (estimator set) stays within 0.0240 m after 10 s with 0.50 N.m" in text
    assert "CT-PID (tuned), within 0.0380 m with 0.30 N.m (1.6x the ASMC's error)" in text
    assert "less error than every baseline in 22 of 22 cases" in text
    # the starts are judged on settling: all 20 at 3 s
    assert "ASMC (estimator set) from 20 of 20 (the last by 3.0 s)" in text
    assert "No baseline has less error than the ASMC anywhere" in text
    # the tuned CT-PID's ripple (0.3) beats the estimator set's 0.5 everywhere: said
    assert "a baseline is smoother than the ASMC in 22 of 22 cases" in text
    assert "paper's own ASMC reaches 0.0400 m against the paper's DOSM's 0.360 m (9.0x)" in text
    assert "tuned fairly beats the paper's ASMC there" in text
    # make the tuned CT-PID better on error at 3x noise: the summary says so
    worse = [dict(r, **{br.ERR: 0.001}) if r["job"] == "noise|lab-circle|CT-PID (tuned)|level=3.0" else r
             for r in rows]
    text = "\n".join(baselines_summary.summary_lines(worse))
    assert "in 1 of 22 cases: lab-circle at 3x noise: CT-PID (tuned) 0.0010 m against 0.0480 m (48.0x)" in text
    # within half a millimetre is a tie, not a loss
    tie = [dict(r, **{br.ERR: 0.0478}) if r["job"] == "noise|lab-circle|CT-PID (tuned)|level=3.0" else r
           for r in rows]
    text = "\n".join(baselines_summary.summary_lines(tie))
    assert "(a tie) in lab-circle at 3x noise (0.0480 m, CT-PID (tuned) 0.0478 m)" in text
    assert "No baseline has less error than the ASMC anywhere" in text


def test_figures_draw_one_line_per_variant(rows, tmp_path):
    x, y = baselines_figures.level_series(rows, "CT-PID", "slip", br.SLIP_LEVELS, br.ERR)
    assert x == list(br.SLIP_LEVELS) and y == pytest.approx([0.0166 * (1 + lv) for lv in br.SLIP_LEVELS])
    paths = baselines_figures.draw_all(rows, tmp_path)
    assert [p.name for p in paths] == ["baselines-noise.png", "baselines-slip.png"]
    assert all(p.stat().st_size > 20_000 for p in paths)
    assert math.isfinite(br.score(0.01, 1.0)) and br.score(0.01, 1.0) == pytest.approx(2.0)
    assert br.score(None, 1.0) == math.inf

"""Every output of every FMU, read from a closed-loop run over cosim.engine.master and checked
against the physics (tests/hand_models.py), not against the models' own functions.

One Gauss-Seidel run per controller, 400 steps of 1 ms from the paper's case 1 with the
slips (28) moved forward to t = 0.1005 s (so that they act within the run, between two
communication points), and the ASMC's gains all distinct (k1 != k2 != lambda, a1 != a2,
b != 1) so that a gain read for another reaches a number.  Each test reads its FMU's
outputs through ``Rows``, which remembers what was read, and ends by asserting that no
output of the modelDescription was left unread: a new output needs a check.

The row at t_k holds the controller's outputs of its step at t_k (the torque it holds over
[t_k, t_k+1]) and the plant's outputs at t_k (cosim/engine/master.py).
"""
from __future__ import annotations

import math
from typing import Dict, Set

import numpy as np
import pytest

import hand_models as hm
from controller.common import Measurement
from cosim.engine import Master, check_fmu_file
from cosim.engine.system import CONTROLLER, PLANT, closed_loop
from fmu_helpers import finalize_pythonfmu_wrappers

H = 1e-3
N = 400
SLIP_T_ON = 0.1005
CASE1 = dict(x0=5.0, y0=-3.2, theta0=math.pi / 2)
ASMC_GAINS = dict(d=0.12, lam=8.0, k1=7.0, k2=13.0, k3=485.0, alpha=100.0, mu=10.0, eps=5.0,
                  a1=150.0, a2=3000.0, b_obs=0.7)
DOSM_GAINS = dict(k_x=1.3, k_y=4.1, k_th=2.7, K_v=17.0, K_s=6.0)
MEAS_FIELDS = Measurement._fields


@pytest.fixture(scope="module", autouse=True)
def _pythonfmu_exit_workaround():
    """See tests/fmu_helpers.finalize_pythonfmu_wrappers: defuse pythonfmu 0.7's exit crash."""
    yield
    finalize_pythonfmu_wrappers()


class Rows:
    """The recorded rows by signal name; remembers which outputs were read."""

    def __init__(self, times, rows, names, outputs: Dict[str, Set[str]]):
        self.t = times
        self._rows = rows
        self._col = {n: i for i, n in enumerate(names)}
        self.outputs = outputs
        self.read: Set[str] = set()

    def __call__(self, inst: str, name: str) -> np.ndarray:
        self.read.add(f"{inst}.{name}")
        return self._rows[:, self._col[f"{inst}.{name}"]]

    def unread(self, inst: str):
        return sorted(n for n in self.outputs[inst] if f"{inst}.{n}" not in self.read)

    def measurement(self, k: int) -> Measurement:
        return Measurement(*(self(PLANT, f)[k] for f in MEAS_FIELDS))


def _run(fmu_dir, controller, gains) -> Rows:
    insts, conns = closed_loop(controller, fmu_dir, plant_params={**CASE1, "slip_t_on": SLIP_T_ON},
                               controller_params={"trajectory": 1, **gains})
    outputs = {i.name: {v.name for v in check_fmu_file(i.path).modelVariables if v.causality == "output"}
               for i in insts}
    blocks = []
    with Master(insts, step=H, connections=conns) as m:
        m.initialize()
        assert m.run(N * H, on_block=lambda t, r: blocks.append((t.copy(), r.copy()))) == N
        names = list(m.signal_names)
    times = np.concatenate([b[0] for b in blocks])
    assert times == pytest.approx(np.arange(N + 1) * H, abs=1e-12)
    return Rows(times, np.concatenate([b[1] for b in blocks]), names, outputs)


@pytest.fixture(scope="module")
def asmc_rows(fmu_dir):
    return _run(fmu_dir, "asmc", ASMC_GAINS)


@pytest.fixture(scope="module")
def dosm_rows(fmu_dir):
    return _run(fmu_dir, "dosm", DOSM_GAINS)


def _slips(t):
    return hm.slips(t, t_on=SLIP_T_ON)


@pytest.mark.parametrize("which", ["asmc", "dosm"])
def test_every_plant_output_obeys_eqs_1_to_3_27_28(which, request):
    rows = request.getfixturevalue(f"{which}_rows")
    t = rows.t
    P = lambda name: rows(PLANT, name)  # noqa: E731
    tau_R, tau_L = rows(CONTROLLER, "tau_R"), rows(CONTROLLER, "tau_L")
    wR, wL = P("phi_dot_R"), P("phi_dot_L")
    th = P("theta")
    onset = int(SLIP_T_ON / H)   # the step [t_onset, t_onset+1] contains the slip onset
    assert 0 < onset < N
    max_err = {}

    def close(name, got, want, tol):
        err = float(np.max(np.abs(np.asarray(got) - np.asarray(want))))
        max_err[name] = err
        assert err <= tol, f"{name}: max error {err:.3g} > {tol:.3g}"

    rates = np.array([_slips(tk)[0] for tk in t])
    accs = np.array([_slips(tk)[1] for tk in t])
    td = np.array([hm.disturbance(tk) for tk in t])
    # (27), (28) at the output's time
    close("tau_d", np.column_stack((P("tau_d_R"), P("tau_d_L"))), td, 1e-14)
    close("slips", np.column_stack((P("gamma_dot_R"), P("gamma_dot_L"), P("eta_dot"))), rates, 1e-15)
    assert np.all(rates[t > SLIP_T_ON + H, 2] == 0.2) and np.all(rates[t < SLIP_T_ON, 2] == 0.0)
    # (1), (2)
    v, om = hm.body_rates(wR, wL, rates[:, 0], rates[:, 1])
    close("v", P("v"), v, 1e-13)
    close("omega", P("omega"), om, 1e-13)
    close("theta_dot", P("theta_dot"), om, 1e-13)
    eta = rates[:, 2]
    close("x_dot", P("x_dot"), v * np.cos(th) - eta * np.sin(th), 1e-13)
    close("y_dot", P("y_dot"), v * np.sin(th) + eta * np.cos(th), 1e-13)
    # accelerations at t_k: eq (3) with the torque held over the step that ended at t_k
    # (the plant starts with zero torque), the slips' rates and tau_d at t_k; rounding only
    held = np.column_stack((np.concatenate(([0.0], tau_R[:-1])), np.concatenate(([0.0], tau_L[:-1]))))
    acc = np.array([hm.wheel_accelerations(wR[k], wL[k], held[k], rates[k], accs[k], td[k])
                    for k in range(len(t))])
    v_dot = (hm.R * (acc[:, 0] + acc[:, 1]) + accs[:, 0] + accs[:, 1]) / 2
    om_dot = (hm.R * (acc[:, 0] - acc[:, 1]) + accs[:, 0] - accs[:, 1]) / (2 * hm.B_HALF)
    c, s = np.cos(th), np.sin(th)
    etad = accs[:, 2]
    close("theta_ddot", P("theta_ddot"), om_dot, 1e-12)
    close("x_ddot", P("x_ddot"), v_dot * c - v * s * om - etad * s - eta * c * om, 1e-12)
    close("y_ddot", P("y_ddot"), v_dot * s + v * c * om + etad * c - eta * s * om, 1e-12)
    # integration over each step, except the one holding the slip onset: the wheel speeds
    # follow eq (3) with the torque the controller output at t_k (trapezoid on the
    # accelerations at both ends with that torque), positions and angles their rates
    ks = np.array([k for k in range(N) if k != onset])
    a_end = np.array([hm.wheel_accelerations(wR[k + 1], wL[k + 1], (tau_R[k], tau_L[k]), rates[k + 1],
                                             accs[k + 1], td[k + 1]) for k in ks])
    a_start = np.array([hm.wheel_accelerations(wR[k], wL[k], (tau_R[k], tau_L[k]), rates[k], accs[k],
                                               td[k]) for k in ks])
    dw = np.column_stack((wR, wL))[ks + 1] - np.column_stack((wR, wL))[ks]
    # trapezoid error h^3/12 |f''| per step: measured 8e-8 rad/s and 5e-9 m (rad); a torque on
    # the wrong wheel or a step late moves the wheel speeds by h |M^-1 d tau| ~ 1e-2 rad/s
    close("phi_dot", dw, H / 2 * (a_start + a_end), 1e-6)
    for pos, rate in (("phi_R", wR), ("phi_L", wL), ("x", P("x_dot")), ("y", P("y_dot")), ("theta", om)):
        close(pos, np.diff(P(pos))[ks], H / 2 * (rate[ks] + rate[ks + 1]), 5e-8)
    # the initial pose of case 1, at rest
    assert (P("x")[0], P("y")[0], th[0]) == (5.0, -3.2, math.pi / 2)
    assert (P("phi_R")[0], P("phi_L")[0], wR[0], wL[0]) == (0.0, 0.0, 0.0, 0.0)
    # it drove (28-34 rad/s) and turned (0.022-0.028 rad measured)
    assert np.max(np.abs(wR)) > 1.0 and np.max(np.abs(th - th[0])) > 0.01
    # ideal sensors and motors: the truth outputs equal the measured ones, the applied
    # torque over [t_k, t_k+1] (reported at t_k+1) is the command of t_k, exactly
    for truth, meas in (("x_true", "x"), ("y_true", "y"), ("theta_true", "theta")):
        assert np.array_equal(P(truth), P(meas)), truth
    assert np.array_equal(P("tau_applied_R")[1:], tau_R[:-1])
    assert np.array_equal(P("tau_applied_L")[1:], tau_L[:-1])
    assert P("tau_applied_R")[0] == 0.0 and P("tau_applied_L")[0] == 0.0
    # no tyres (tyre_model = 0): the tyre outputs hold 0 throughout
    for name in ("slip_ratio_R", "slip_ratio_L", "grip_use_R", "grip_use_L"):
        assert np.array_equal(P(name), np.zeros_like(t)), name
    assert rows.unread(PLANT) == []


def _ref(t):
    z, zd, zdd, _ = hm.circle(t)
    return (z[0], z[1], zd[0], zd[1], zdd[0], zdd[1], 0.0, 0.0)


def test_every_asmc_output_is_its_law_on_the_row(asmc_rows):
    rows = asmc_rows
    C = lambda name: rows(CONTROLLER, name)  # noqa: E731
    g = ASMC_GAINS
    pair = lambda a, b: np.column_stack((C(a), C(b)))  # noqa: E731
    xi1, xi2, tau2 = pair("xi1_1", "xi1_2"), pair("xi2_1", "xi2_2"), pair("tau2_1", "tau2_2")
    tau, s, eP, D1 = pair("tau_R", "tau_L"), pair("s_1", "s_2"), pair("e_P_x", "e_P_y"), pair("D1_1", "D1_2")
    eM, Z = pair("e_x", "e_y"), pair("x_Z", "y_Z")
    x, y = rows(PLANT, "x"), rows(PLANT, "y")
    for k in range(N):  # the last row has no step of the controller
        tk = rows.t[k]
        z = hm.circle(tk)[0]
        assert Z[k] == pytest.approx(z, abs=1e-12), k  # eq (29): x_Z = 5 cos, y_Z = 5 sin
        assert eM[k] == pytest.approx(z - (x[k], y[k]), abs=1e-12), k
        e = hm.asmc(g, rows.measurement(k), tk, xi1[k], xi2[k], tau2[k], H)
        assert eP[k] == pytest.approx(e["x1"], abs=1e-12), k
        assert D1[k] == pytest.approx(-g["lam"] * e["x1"], abs=1e-11), k
        # the P the law used: the measured M plus d along the measured heading (notes item 9)
        th = rows(PLANT, "theta")[k]
        assert (C("x_P")[k], C("y_P")[k]) == pytest.approx(
            (x[k] + g["d"] * math.cos(th), y[k] + g["d"] * math.sin(th)), abs=1e-12), k
        assert s[k] == pytest.approx(e["s"], rel=1e-9, abs=1e-9), k
        assert tau[k] == pytest.approx(e["tau"], rel=1e-9, abs=1e-9), k
        if k == 0:
            # notes item 12: xi1(0) = x1(0), xi2(0) = -lambda x1(0); tau2 starts at rest
            assert xi1[0] == pytest.approx(e["x1"], abs=1e-12)
            assert xi2[0] == pytest.approx(-g["lam"] * e["x1"], abs=1e-12)
            assert tau2[0] == pytest.approx((0.0, 0.0), abs=0.0)
        if k + 1 < N:
            n1, n2 = hm.observer_step(g, xi1[k], xi2[k], e["x1"], e["x2"], H)
            assert xi1[k + 1] == pytest.approx(n1, abs=1e-12), k
            assert xi2[k + 1] == pytest.approx(n2, abs=1e-10), k
            assert tau2[k + 1] == pytest.approx(e["tau2_next"], abs=1e-12), k
    # not a trivial run: the relay switched and the error shrank
    assert np.any(np.diff(np.sign(s[:N, 0])) != 0)
    assert np.hypot(*eM[N - 1]) < 0.95 * np.hypot(*eM[0])  # 3.2 m -> 2.89 m in 0.4 s
    assert rows.unread(CONTROLLER) == []


def test_every_dosm_output_is_its_law_on_the_row(dosm_rows):
    rows = dosm_rows
    C = lambda name: rows(CONTROLLER, name)  # noqa: E731
    g = DOSM_GAINS
    pair = lambda a, b: np.column_stack((C(a), C(b)))  # noqa: E731
    tau, Z, eM = pair("tau_R", "tau_L"), pair("x_Z", "y_Z"), pair("e_x", "e_y")
    cmd, s_v = pair("phi_dot_R_cmd", "phi_dot_L_cmd"), pair("s_v_R", "s_v_L")
    e_rob = np.column_stack((C("e_x_robot"), C("e_y_robot"), C("e_th")))
    x, y, th = rows(PLANT, "x"), rows(PLANT, "y"), rows(PLANT, "theta")
    wR, wL = rows(PLANT, "phi_dot_R"), rows(PLANT, "phi_dot_L")
    for k in range(N):
        tk = rows.t[k]
        z = hm.circle(tk)[0]
        assert Z[k] == pytest.approx(z, abs=1e-12), k
        assert eM[k] == pytest.approx(z - (x[k], y[k]), abs=1e-12), k
        want, vd, errs = hm.dosm_torque(g, x[k], y[k], th[k], wR[k], wL[k], tk, _ref)
        assert cmd[k] == pytest.approx(vd, abs=1e-10), k
        assert s_v[k] == pytest.approx(vd - (wR[k], wL[k]), abs=1e-10), k
        assert e_rob[k] == pytest.approx(errs, abs=1e-12), k
        # v_d_dot by a central difference: |error| <= ~1e-8 rad/s2 times M
        assert tau[k] == pytest.approx(want, abs=1e-6), k
    assert np.any(np.diff(np.sign(s_v[:N, 0])) != 0)  # the sign function switched
    assert rows.unread(CONTROLLER) == []

"""What a recording holds and how the viewer shows it: the timeline, the signals, the
plots and the tabs (no rerun calls here).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Dict, Optional, Sequence, Set, Tuple

import numpy as np

APP_ID = "wmr_asmc_cosim"
TIMELINE = "sim_time"
SIGNALS_COMPONENT = "Signals:values"   # archetype "Signals", component "values"
STEADY_FROM_S = 10.0    # start of the steady-state plots: the metrics' "t >= 10 s"
TRAIL_SEGMENT = 20      # samples per trail segment; the robot and target move once a segment
CHUNK_ROWS = 1 << 16    # rows buffered before a write; the viewer loads few large chunks fastest


# --- signals and plots ------------------------------------------------------------------------
# Signals that two runs of one scenario share by construction (the reference point, the
# prescribed disturbance (27) and slips (28)): a comparison plots them once when they are equal.
SHARED = ("x_Z", "y_Z", "tau_d_R", "tau_d_L", "gamma_dot_R", "gamma_dot_L", "eta_dot")

def _d1_true(e_p, p_p, m_true, heading, *, lam, d, trig):
    """D1 = -lambda x1 (notes item 12) with x1 from the plant's true pose (m/s).

    The controller's x1 = z_P - p_P is its reference of P less the P it used (measured or
    estimated); z_P = x1 + p_P, and the truth's x1 is z_P less P of the true pose."""
    return -lam * (e_p + p_p - (m_true + d * trig(heading)))


# Derived signals: name -> (the signals it needs, recorded or derived; the design constants it
# needs, which the runner hands the recorder; how, called with the signals in order and the
# constants by name).
DERIVED = {
    "e_norm": (("e_x", "e_y"), (), np.hypot),
    # log10 |e| (floored at 1 nm): on one axis 1 cm and 20 cm are both readable, where a linear
    # axis scaled by the worse controller flattens the better one
    "e_log10": (("e_x", "e_y"), (), lambda ex, ey: np.log10(np.maximum(np.hypot(ex, ey), 1e-9))),
    # the observer judged against the truth: under the Kalman set xi2 is -lambda x1 of the
    # controller's own x1, so xi2 - D1 of the controller's D1 is 0 by construction
    "D1_true_1": (("e_P_x", "x_P", "x_true", "theta_true"), ("lam", "d"),
                  lambda e, p, m, th, lam, d: _d1_true(e, p, m, th, lam=lam, d=d, trig=np.cos)),
    "D1_true_2": (("e_P_y", "y_P", "y_true", "theta_true"), ("lam", "d"),
                  lambda e, p, m, th, lam, d: _d1_true(e, p, m, th, lam=lam, d=d, trig=np.sin)),
    "xi2_err_1": (("xi2_1", "D1_true_1"), (), np.subtract),
    "xi2_err_2": (("xi2_2", "D1_true_2"), (), np.subtract),
}

# Signal families, in order: what read_series() returns for ``<prefix>/signals/<group>``.
GROUPS: Dict[str, Tuple[str, ...]] = {
    "tracking_error": ("e_x", "e_y", "e_norm"),
    "torque": ("tau_R", "tau_L", "tau_applied_R", "tau_applied_L"),
    "wheel_speed": ("phi_dot_R", "phi_dot_L", "phi_dot_R_cmd", "phi_dot_L_cmd"),
    "slip": ("gamma_dot_R", "gamma_dot_L", "eta_dot"),
    "disturbance": ("tau_d_R", "tau_d_L"),
    "observer": ("xi2_1", "D1_1", "xi2_2", "D1_2"),
    "observer_truth": ("D1_true_1", "D1_true_2"),
    "observer_error": ("xi2_err_1", "xi2_err_2"),
    "tyre": ("slip_ratio_R", "slip_ratio_L", "grip_use_R", "grip_use_L"),
    "sliding": ("s_1", "s_2"),
    "wheel_sliding": ("s_v_R", "s_v_L"),
    "tau2": ("tau2_1", "tau2_2"),
    "position": ("x", "y", "x_true", "y_true"),
    "heading": ("theta", "theta_true"),
    "reference": ("x_Z", "y_Z"),
}


@dataclass(frozen=True)
class Plot:
    """One time-series view: one quantity, its unit, and (signal, legend label) pairs."""

    quantity: str
    unit: str
    series: Tuple[Tuple[str, str], ...]

    def title(self, steady_from: Optional[float] = None) -> str:
        when = f", t >= {steady_from:g} s" if steady_from is not None else ""
        return f"{self.quantity}{when} ({self.unit})"


PLOTS: Dict[str, Plot] = {
    "error": Plot("tracking error, reference - M", "m", (("e_x", "e_x"), ("e_y", "e_y"), ("e_norm", "|e|"))),
    "error_x": Plot("tracking error in x, e_x", "m", (("e_x", "e_x"),)),
    "error_y": Plot("tracking error in y, e_y", "m", (("e_y", "e_y"),)),
    "error_norm": Plot("tracking error |e|", "m", (("e_norm", "|e|"),)),
    "error_log": Plot("tracking error, log10 |e|", "log10 m: -2 is 1 cm", (("e_log10", "log10 |e|"),)),
    "torque": Plot("wheel torque", "N.m", (("tau_R", "right"), ("tau_L", "left"),
                                          ("tau_applied_R", "right, applied"),
                                          ("tau_applied_L", "left, applied"))),
    "torque_R": Plot("right wheel torque", "N.m", (("tau_R", "commanded"), ("tau_applied_R", "applied"))),
    "torque_L": Plot("left wheel torque", "N.m", (("tau_L", "commanded"), ("tau_applied_L", "applied"))),
    "disturbance": Plot("input torque disturbance tau_d", "N.m", (("tau_d_R", "right"), ("tau_d_L", "left"))),
    "wheel_speed": Plot("wheel speed", "rad/s", (("phi_dot_R", "right"), ("phi_dot_L", "left"),
                                               ("phi_dot_R_cmd", "right, commanded"),
                                               ("phi_dot_L_cmd", "left, commanded"))),
    "slip": Plot("slip velocity", "m/s", (("gamma_dot_R", "right, longitudinal"),
                                         ("gamma_dot_L", "left, longitudinal"), ("eta_dot", "lateral"))),
    "observer": Plot("observer: disturbance D1 = -lambda x1 and estimate xi2", "m/s",
                     (("D1_true_1", "D1 x, true"), ("D1_1", "D1 x, controller's x1"), ("xi2_1", "xi2 x"),
                      ("D1_true_2", "D1 y, true"), ("D1_2", "D1 y, controller's x1"), ("xi2_2", "xi2 y"))),
    "observer_error": Plot("observer estimation error xi2 - D1, D1 from the plant's true pose", "m/s",
                           (("xi2_err_1", "x"), ("xi2_err_2", "y"))),
    "slip_ratio": Plot("tyre longitudinal slip ratio", "1", (("slip_ratio_R", "right"), ("slip_ratio_L", "left"))),
    "grip_use": Plot("tyre grip use, |F| / (mu N)", "1", (("grip_use_R", "right"), ("grip_use_L", "left"))),
    "sliding": Plot("ASMC sliding variable s, eq (19)", "m/s2", (("s_1", "s x"), ("s_2", "s y"))),
    "tau2": Plot("ASMC adaptive term tau2, eq (22)", "m/s2", (("tau2_1", "tau2 x"), ("tau2_2", "tau2 y"))),
    "wheel_sliding": Plot("DOSM wheel-speed sliding variable s_v", "rad/s",
                          (("s_v_R", "right"), ("s_v_L", "left"))),
    "position_x": Plot("position x of M", "m", (("x", "measured"), ("x_true", "true"), ("x_Z", "reference"))),
    "position_y": Plot("position y of M", "m", (("y", "measured"), ("y_true", "true"), ("y_Z", "reference"))),
    "heading": Plot("heading theta, unwrapped", "rad", (("theta", "measured"), ("theta_true", "true"))),
}
STEADY = "@steady"   # suffix of a plot key: the same plot from STEADY_FROM_S on
EACH = "@each"       # suffix of a plot key in a comparison: one view per run, each on its own scale

# (tab name, plot keys); the first tab also holds the plane view. Plots without any recorded
# signal are left out, and so are tabs left empty.
SINGLE_TABS = (
    ("overview", ("error", "error" + STEADY, "torque", "observer", "observer_error", "wheel_speed")),
    ("tracking", ("error", "error" + STEADY, "position_x", "position_y", "heading")),
    ("torques and wheels", ("torque", "disturbance", "wheel_speed", "slip", "slip_ratio", "grip_use")),
    ("controller", ("observer", "observer_error", "sliding", "tau2", "wheel_sliding")),
)
COMPARE_TABS = (
    # every run's torque in a view of its own: on a shared axis a chattering controller's band
    # sets the scale and covers a smooth one
    ("overview", ("error_norm", "error_log" + STEADY, "torque" + EACH, "observer", "observer_error")),
    ("tracking", ("error_x", "error_y", "error_x" + STEADY, "error_y" + STEADY, "error_log", "position_x",
                  "position_y", "heading")),
    ("torques and wheels", ("torque_R", "torque_L", "disturbance", "wheel_speed", "slip", "slip_ratio", "grip_use")),
    ("controller", ("observer", "observer_error", "sliding", "tau2", "wheel_sliding")),
)
OVERVIEW_PLOTS = 6      # at most, beside the plane


def plot_signals() -> Tuple[str, ...]:
    """Every signal a plot shows, in a fixed order: the fields a recording may hold."""
    seen = dict.fromkeys(s for p in PLOTS.values() for s, _ in p.series)
    return tuple(dict.fromkeys([*seen, "x", "y", "theta", "x_true", "y_true", "theta_true", "x_Z", "y_Z"]))


def derivable(signal_names: Sequence[str], constants: Sequence[str] = ()) -> Set[str]:
    """The signals at hand: these, and every derived one whose signals and constants are."""
    have, consts = set(signal_names), set(constants)
    while True:   # a derived signal may need another (xi2_err_k needs D1_true_k)
        more = {d for d, (need, cn, _) in DERIVED.items()
                if d not in have and set(need) <= have and set(cn) <= consts}
        if not more:
            return have
        have |= more


def recorded_fields(signal_names: Sequence[str], constants: Sequence[str] = ()) -> Tuple[str, ...]:
    """The struct fields recorded for a run with these signals and design constants (the
    names of the ones given; derived fields included)."""
    have = derivable(signal_names, constants)
    return tuple(s for s in plot_signals() if s in have)


def root_of(prefix: str) -> str:
    p = prefix.strip("/")
    return f"/{p}" if p else ""


def ns(times_s: np.ndarray) -> np.ndarray:
    # Float seconds would be truncated to ns by rerun (t*1e9 -> int); round ourselves.
    return np.round(np.asarray(times_s, dtype=np.float64) * 1e9).astype(np.int64).astype("timedelta64[ns]")

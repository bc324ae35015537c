"""The models' plumbing, exactly: parameter declarations and their messages, the controller
registry, state save/restore and reset, and the small helpers of reference and common.

These are what every layer above the models builds on (FMU variables, CLI checks, docs,
FMU state, sweeps); the messages are asserted whole, since a user reads them.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields

import pytest

from controller import registry
from controller.asmc import DIAG_NAMES as ASMC_DIAG, Asmc, AsmcParams
from controller.common import Measurement, saturate, tracking_error
from controller.dosm import DIAG_NAMES as DOSM_DIAG, Dosm, DosmParams
from controller.reference import circle, heading, line
from plant.params import Params, allowed_range, check_value, param
from plant.robot import WmrParams
from plant.wmr import ONSET_IMPULSE, Plant, PlantParams, WmrModel


# --- param() and its metadata --------------------------------------------------------------

def test_param_records_every_declared_fact_and_defaults_to_an_unbounded_real():
    f = param(1.5, "m", "a length")
    assert f.default == 1.5
    assert dict(f.metadata) == {"unit": "m", "doc": "a length", "lo": None, "hi": None,
                                "lo_open": False, "hi_open": False, "choices": None,
                                "integer": False}
    g = param(0, "1", "a switch", choices={0: "off", 1: "on"})
    assert dict(g.metadata)["integer"] is True  # choices make an integer selector
    assert dict(g.metadata)["choices"] == {0: "off", 1: "on"}
    h = param(2, "1", "a count", lo=1, hi=9, lo_open=True, hi_open=True, integer=True)
    assert {k: dict(h.metadata)[k] for k in ("lo", "hi", "lo_open", "hi_open", "integer")} == \
        {"lo": 1, "hi": 9, "lo_open": True, "hi_open": True, "integer": True}


@dataclass(frozen=True)
class _Demo(Params):
    """A parameter set declared inside the tests, so that param() runs at test time."""

    closed: float = param(0.0, "m", "closed at 0 and 2", lo=0.0, hi=2.0)
    half_open: float = param(1.0, "m", "open at 2", lo=0.0, hi=2.0, hi_open=True)
    count: int = param(3, "1", "a count", lo=1, hi=5, integer=True)
    free: float = param(-7.0, "s", "anything finite")
    mode: int = param(1, "1", "a selector", choices={1: "one", 2: "two"})


def test_bounds_are_closed_unless_declared_open():
    assert _Demo(closed=0.0).closed == 0.0 and _Demo(closed=2.0).closed == 2.0
    assert _Demo(half_open=0.0).half_open == 0.0
    with pytest.raises(ValueError, match=r"^_Demo: half_open = 2\.0 is out of range: must be a "
                                         r"finite number in \[0\.0, 2\.0\)$"):
        _Demo(half_open=2.0)
    assert _Demo(count=5).count == 5
    with pytest.raises(ValueError, match=r"^_Demo: count = 6 is out of range: must be an integer in \[1, 5\]$"):
        _Demo(count=6)
    assert isinstance(_Demo(closed=1).closed, float)  # an int for a real is stored as a float
    assert isinstance(_Demo().count, int)


@pytest.mark.parametrize("meta, text", [
    ({}, "a finite number in (-inf, inf)"),
    ({"lo": 0.0}, "a finite number in [0.0, inf)"),
    ({"lo": 0.0, "lo_open": True}, "a finite number in (0.0, inf)"),
    ({"hi": 2.5}, "a finite number in (-inf, 2.5]"),
    ({"hi": 2.5, "hi_open": True}, "a finite number in (-inf, 2.5)"),
    ({"lo": 1, "hi": 9, "integer": True}, "an integer in [1, 9]"),
    ({"choices": {0: "off", 1: "on"}}, "one of 0 (off), 1 (on)"),
])
def test_allowed_range_text(meta, text):
    assert allowed_range(meta) == text


@pytest.mark.parametrize("value, meta, msg", [
    (True, {}, "x = True is not a number: must be a finite number in (-inf, inf)"),
    ("1", {"lo": 0.0}, "x = '1' is not a number: must be a finite number in [0.0, inf)"),
    (2.5, {"lo": 1, "hi": 9, "integer": True}, "x = 2.5 is not an integer: must be an integer in [1, 9]"),
    (math.nan, {}, "x = nan is out of range: must be a finite number in (-inf, inf)"),
    (-math.inf, {}, "x = -inf is out of range: must be a finite number in (-inf, inf)"),
    (3.0, {"hi": 3.0, "hi_open": True}, "x = 3.0 is out of range: must be a finite number in (-inf, 3.0)"),
    (3.5, {"hi": 3.0}, "x = 3.5 is out of range: must be a finite number in (-inf, 3.0]"),
    (0.0, {"lo": 0.0, "lo_open": True}, "x = 0.0 is out of range: must be a finite number in (0.0, inf)"),
    (-0.5, {"lo": 0.0}, "x = -0.5 is out of range: must be a finite number in [0.0, inf)"),
    # an int beyond the double range (float() overflows): out of range, with the range
    (10 ** 400, {"lo": 0.0}, f"x = {10 ** 400!r} is out of range: must be a finite number in [0.0, inf)"),
    (2, {"choices": {0: "off", 1: "on"}}, "x = 2 is not allowed: must be one of 0 (off), 1 (on)"),
    (1.0, {"choices": {0: "off", 1: "on"}}, "x = 1.0 is not allowed: must be one of 0 (off), 1 (on)"),
    (False, {"choices": {0: "off", 1: "on"}}, "x = False is not allowed: must be one of 0 (off), 1 (on)"),
])
def test_check_value_messages(value, meta, msg):
    assert check_value("x", value, meta) == msg


@pytest.mark.parametrize("value, meta", [
    (3.0, {"hi": 3.0}), (0.0, {"lo": 0.0}), (5, {"lo": 1, "hi": 5, "integer": True}),
    (1, {"choices": {0: "off", 1: "on"}}), (-1e300, {}), (7, {}),
])
def test_check_value_accepts(value, meta):
    assert check_value("x", value, meta) is None


def test_a_new_params_class_is_checked_from_its_first_instance_and_its_fields_listed_once():
    """A class the process has not seen: its first instance already validates every field
    (the field list is built on that first use), and the list is then kept per class."""
    from plant.params import _checked_fields

    @dataclass(frozen=True)
    class Box(Params):
        w: float = param(1.0, "m", "width", lo=0.0, lo_open=True)
        n: int = param(2, "1", "count", lo=1, integer=True)

    with pytest.raises(ValueError) as err:
        Box(w=-1.0)
    assert str(err.value) == "Box: w = -1.0 is out of range: must be a finite number in (0.0, inf)"
    b = Box(w=2)
    assert (b.w, type(b.w), b.n) == (2.0, float, 2)
    listed = _checked_fields(Box)
    assert [name for name, _ in listed] == ["w", "n"] and _checked_fields(Box) is listed


def test_invalid_value_message_names_the_class():
    with pytest.raises(ValueError) as err:
        PlantParams(r=0.0)
    assert str(err.value) == "PlantParams: r = 0.0 is out of range: must be a finite number in (0.0, inf)"
    with pytest.raises(ValueError) as err:
        AsmcParams(xi2_init=2)
    assert str(err.value) == "AsmcParams: xi2_init = 2 is not allowed: must be one of 0 (-lambda x1(0)), 1 (zero)"


def test_unknown_names_are_listed_with_at_most_three_close_ones():
    with pytest.raises(ValueError) as err:
        PlantParams.from_dict({"slip_amp": 1.0, "zzzz": 2.0})
    assert str(err.value) == ("PlantParams: unknown parameter 'slip_amp' (did you mean slip_amp_R, "
                              "slip_amp_L, slip_ramp_time?), 'zzzz'")


def test_describe_as_dict_and_replace():
    described = list(PlantParams.describe())
    assert [n for n, _, _ in described] == [f.name for f in fields(PlantParams)]
    name, default, meta = described[0]
    assert (name, default) == ("m_G", 10.0)
    assert meta["unit"] == "kg" and meta["lo"] == 0.0 and meta["lo_open"] is True
    p = PlantParams(m_G=12.0)
    d = p.as_dict()
    assert list(d) == [f.name for f in fields(PlantParams)]
    assert d["m_G"] == 12.0 and d["x0"] == 5.0 and d["n_substeps"] == 1
    q = p.replace(x0=1.0, y0=2.0)
    assert (q.x0, q.y0, q.m_G) == (1.0, 2.0, 12.0) and p.x0 == 5.0
    assert PlantParams.from_dict(d) == p


def test_non_positive_definite_message():
    with pytest.raises(ValueError) as err:
        WmrParams(a=1e160)
    text = str(err.value)
    assert text.startswith("WmrParams: mass matrix M = [[")
    assert text.endswith("]] is not positive definite (needs m11 > |m12|); check m_G, m_w, I_w, "
                         "I_D, I_G, a, b, r")


# --- the controller registry ---------------------------------------------------------------

def test_registry_lists_the_controllers():
    assert registry.names() == ("asmc", "dosm", "ctpid", "kanayama", "asmc_lab")
    assert registry.get("asmc").law is Asmc and registry.get("dosm").params is DosmParams
    assert registry.by_model_id("AsmcController").name == "asmc"
    assert registry.by_model_id("DosmController").name == "dosm"
    with pytest.raises(KeyError) as err:
        registry.by_model_id("WmrPlant")
    assert err.value.args == ("WmrPlant",)
    assert [s.name for s in registry.get("asmc").diagnostics] == list(ASMC_DIAG)
    assert [s.name for s in registry.get("dosm").diagnostics] == list(DOSM_DIAG)


def test_registry_get_names_the_close_controllers():
    with pytest.raises(ValueError) as err:
        registry.get("asmx")
    assert str(err.value) == "unknown controller 'asmx' (did you mean asmc?); use one of asmc, dosm, ctpid, kanayama, asmc_lab"
    with pytest.raises(ValueError) as err:
        registry.get("osmc")  # as close to both (ratio 0.75 each): both named
    assert str(err.value) == "unknown controller 'osmc' (did you mean dosm, asmc?); use one of asmc, dosm, ctpid, kanayama, asmc_lab"
    with pytest.raises(ValueError) as err:
        registry.get(7)
    assert str(err.value) == "unknown controller 7; use one of asmc, dosm, ctpid, kanayama, asmc_lab"


def test_registry_make_builds_the_law_from_overrides():
    law = registry.make("asmc", {"k1": 3.0})
    assert isinstance(law, Asmc) and law.p.k1 == 3.0 and law.p.k2 == 10.0
    assert registry.make("dosm").p == DosmParams()
    assert registry.make("dosm", None).p == DosmParams()


def test_signals_zip_the_three_tuples_and_refuse_unequal_lengths():
    sig = registry.signals(("a", "b"), ("m", "s"), ("first", "second"))
    assert sig == (registry.Signal("a", "m", "first"), registry.Signal("b", "s", "second"))
    assert sig[1].unit == "s" and sig[1].doc == "second"
    for args in ((("a",), ("m", "s"), ("x", "y")), (("a", "b"), ("m", "s"), ("x",)),
                 (("a", "b"), ("m",), ("x", "y"))):
        with pytest.raises(ValueError, match="^names, units and docs differ in length$"):
            registry.signals(*args)


# --- state save / restore and reset ---------------------------------------------------------

def test_plant_state_round_trip_and_reset():
    p = PlantParams(slip_onset=ONSET_IMPULSE)
    a = Plant(p)
    for k in range(3):
        a.step(k * 1e-3, 1e-3, 1.0, -0.5)
    st = a.get_state()
    assert set(st) == {"t", "state", "tau", "impulse_done", "t_sample", "y", "sensors"}
    assert st["y"] == list(a.outputs()) and st["t_sample"] == a.t
    assert st["t"] == a.t and st["state"] == list(a.state) and st["tau"] == [1.0, -0.5]
    assert st["impulse_done"] is False
    b = Plant(p)
    b.set_state(st)
    assert (b.t, b.state, b.tau, b.impulse_done) == (a.t, a.state, a.tau, a.impulse_done)
    assert b.outputs() == a.outputs()
    a.reset(0.25)
    assert (a.t, a.tau, a.impulse_done) == (0.25, (0.0, 0.0), False)
    assert a.state == (5.0, -3.2, math.pi / 2, 0.0, 0.0, 0.0, 0.0)


def test_plant_outputs_after_reset_see_no_torque():
    """At rest after reset, the accelerations come from tau_d alone: M phi_ddot = -tau_d(0)."""
    pl = Plant(PlantParams(slip_on=0, theta0=0.0))
    y = dict(zip(("x_ddot", "theta_ddot"), (pl.outputs()[10], pl.outputs()[12])))
    # M^-1 [-2, -2] = -2 / (m11 + m12) [1, 1] = -6.6116 rad/s2 on both wheels: straight ahead
    assert y["x_ddot"] == pytest.approx(0.15 * -2.0 / (0.5275 - 0.225), rel=1e-12)
    assert y["theta_ddot"] == pytest.approx(0.0, abs=1e-12)


def test_wmr_model_keeps_its_parameters():
    p = PlantParams(m_G=11.0)
    assert WmrModel(p).p is p


def test_impulse_at_a_start_on_the_onset_and_not_before_the_onset_step():
    """Started exactly at slip_t_on the jump is still due; a step that ends on slip_t_on does
    not apply it (it belongs to the next step, whose start is the onset)."""
    p = PlantParams(slip_onset=ONSET_IMPULSE, dist_on=0)
    pl = Plant(p)
    pl.reset(2.0)
    assert pl.impulse_done is False
    pl.step(2.0, 1e-3, 0.0, 0.0)
    assert max(abs(pl.state[5]), abs(pl.state[6])) > 0.4  # the 0.47-0.58 rad/s jump
    pl = Plant(p)
    pl.reset(1.75)
    pl.step(1.75, 0.25, 0.0, 0.0)   # ends exactly on the onset (binary-exact times)
    assert pl.impulse_done is False
    # only the RK4 stage at t = 2 s sees the slips: h/6 |Q gamma_ddot| / M, far below the jump
    assert max(abs(pl.state[5]), abs(pl.state[6])) < 0.2
    pl.step(2.0, 0.25, 0.0, 0.0)
    assert pl.impulse_done is True


@pytest.mark.parametrize("cls, names", [(Asmc, ASMC_DIAG), (Dosm, DOSM_DIAG)])
def test_law_reset_state(cls, names):
    law = cls()
    ref = circle(1.0)
    law.step(1.0, 1e-3, Measurement(4.0, 1.0, 2.0, 0.1, 0.2, 0.3, 0.0, 0.0, 0.0, 5.0, 4.0), ref)
    law.reset()
    assert law.tau == (0.0, 0.0)
    assert law.diag == dict.fromkeys(names, 0.0) and all(type(v) is float for v in law.diag.values())
    if cls is Asmc:
        assert (law.started, law.xi1, law.xi2, law.tau2) == (False, (0.0, 0.0), (0.0, 0.0), (0.0, 0.0))


def test_asmc_reset_zeroes_the_states_of_its_parts():
    """The derivative filter, the pose filter and the ESO: a reset law saves an all-zero state."""
    law = Asmc(AsmcParams(deriv_source=1, t_pose_filter=0.01, accel_source=1))
    law.step(1.0, 1e-3, Measurement(4.0, 1.0, 2.0, 0.1, 0.2, 0.3, 0.0, 0.0, 0.0, 5.0, 4.0), circle(1.0))
    st = law.get_state()
    assert st["filt"] != [0.0] * 6 and st["pose_f"] != [0.0] * 4 and st["eso"] != [0.0] * 4
    law.reset()
    st = law.get_state()
    assert (st["filt"], st["pose_f"], st["eso"]) == ([0.0] * 6, [0.0] * 4, [0.0] * 4)


def test_asmc_state_keys_and_values():
    law = Asmc()
    law.step(1.0, 1e-3, Measurement(4.0, 1.0, 2.0, 0.1, 0.2, 0.3, 0.0, 0.0, 0.0, 5.0, 4.0), circle(1.0))
    st = law.get_state()
    # the paper's law has no part with a state of its own (filter, ESO, estimator)
    assert set(st) == {"started", "xi1", "xi2", "tau2", "tau", "diag"}
    assert st["started"] is True and st["tau"] == list(law.tau) and st["diag"] == law.diag
    assert (st["xi1"], st["xi2"], st["tau2"]) == (list(law.xi1), list(law.xi2), list(law.tau2))
    other = Asmc()
    other.set_state(st)
    assert other.get_state() == st
    assert (other.xi1, other.xi2, other.tau2, other.tau) == (law.xi1, law.xi2, law.tau2, law.tau)


def test_dosm_state_round_trip():
    law = Dosm()
    law.step(1.0, 1e-3, Measurement(4.0, 1.0, 2.0, 0.1, 0.2, 0.3, 0.0, 0.0, 0.0, 5.0, 4.0), circle(1.0))
    st = law.get_state()
    assert set(st) == {"tau", "diag"} and st["tau"] == list(law.tau) and st["diag"] == law.diag
    other = Dosm()
    other.set_state(st)
    assert other.tau == law.tau and other.diag == law.diag and other.get_state() == st


# --- small helpers -----------------------------------------------------------------------

def test_saturate_clamps_both_signs_on_both_wheels():
    assert saturate((-30.0, 40.0), 25.0) == (-25.0, 25.0)
    assert saturate((30.0, -40.0), 0.5) == (0.5, -0.5)
    assert saturate((0.2, -0.3), 0.5) == (0.2, -0.3)


def test_tracking_error_uses_the_reference_position():
    m = Measurement(1.0, 2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert tracking_error(m, (4.0, -1.0, 9.0, 9.0, 9.0, 9.0, 9.0, 9.0)) == (3.0, -3.0)


def test_line_reference():
    assert line(4.0) == (2.0, 0.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0)


def test_heading_at_rest_follows_the_acceleration_or_is_zero():
    assert heading((0.0, 0.0, 0.0, 0.0, 0.0, 2.0, 0.0, 0.0)) == (math.pi / 2, 0.0, 0.0, 0.0)
    assert heading((0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0)) == (math.pi, 0.0, 0.0, 0.0)
    assert heading((1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)) == (0.0, 0.0, 0.0, 0.0)


def test_reference_inputs_are_the_position_eight_or_all_eleven_with_the_heading():
    from controller.common import ControllerParams, reference_inputs
    values = tuple(float(k) for k in range(12))
    assert reference_inputs(ControllerParams(ref_heading=0), values) == values[:8]
    assert reference_inputs(ControllerParams(ref_heading=1), values) == values[:11]
    assert type(reference_inputs(ControllerParams(), list(values))) is tuple


def test_plant_step_takes_the_lab_path_only_when_a_lab_effect_is_on_and_both_give_the_same_floats():
    """Plant.step runs its own short path when the lab is off (``ideal``) and _step_lab
    otherwise; with the lab off both give the same floats."""
    a, b = Plant(PlantParams()), Plant(PlantParams())
    assert a.ideal
    for k in range(5):
        a.step(k * 1e-3, 1e-3, 1.0, -0.5)
        b._step_lab(k * 1e-3, 1e-3, 1.0, -0.5)
    assert a.state == b.state and a.outputs() == b.outputs() and a.tau == b.tau
    lab = PlantParams(tau_limit=0.5)
    c, d = Plant(lab), Plant(lab)
    assert not c.ideal
    c.step(0.0, 1e-3, 1.0, -0.8)
    d._step_lab(0.0, 1e-3, 1.0, -0.8)
    assert c.state == d.state and c.tau == (0.5, -0.5)

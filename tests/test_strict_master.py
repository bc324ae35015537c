"""What a strict FMI master does with the FMUs (issue 33): a master written here on fmpy's raw
calls that follows each standard's initialisation to the letter, as PyFMI's Master does.

It instantiates with loggingOn = false (most hosts do), reads the outputs in Initialization
Mode and passes them on (the first doStep runs on them: no exchange before it), and makes the
calls of no value reference that a generic master makes for every type.  Then it steps in
the Jacobi order, exchanging after each step, with the time t_k = k h or, in the variant, as a
running sum t += h (ecos does so).  Checked against our Jacobi master (cosim/engine/master.py)
on the paper circle (case 1): within 1e-9 m over 20 s, and within 1e-12 m with the summed
clock.  And each of the issue's four defects on its own: outputs in Initialization Mode, empty
calls, a status that does not depend on logging, event times against a tolerance.
"""
from __future__ import annotations

import ctypes
import math
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description

from controller import paths as cpaths
from cosim.engine import Master, system
from plant.wmr import ONSET_DROP, ONSET_IMPULSE, ONSET_SMOOTH, Plant, PlantParams

OK, ERROR = 0, 3
H = system.STEP
POSE = ("x", "y", "theta")
MODELS = ("WmrPlant", "MujocoPlant", "AsmcController", "DosmController", "ReferenceGenerator")


class Unit:
    """One FMU instance over fmpy's raw functions, FMI 2.0 or 3.0; every call returns its status."""

    def __init__(self, path: Path, tmp: Path, name: str, logging_on: bool = False):
        self.md = read_model_description(str(path))
        self.fmi = 3 if self.md.fmiVersion.startswith("3") else 2
        self.vars = {v.name: v for v in self.md.modelVariables}
        d = extract(str(path), unzipdir=str(tmp / name))
        mid = self.md.coSimulation.modelIdentifier
        self.log = []
        if self.fmi == 2:
            from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, \
                fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE, calloc, free
            self.slave = FMU2Slave(guid=self.md.guid, unzipDirectory=d, modelIdentifier=mid, instanceName=name)
            cb = fmi2CallbackFunctions()
            self._cb = fmi2CallbackLoggerTYPE(
                lambda env, inst, st, cat, msg: self.log.append((int(st), (msg or b"").decode())))
            cb.logger, cb.allocateMemory = self._cb, fmi2CallbackAllocateMemoryTYPE(calloc)
            cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
            self._cbs = cb
            self.slave.instantiate(callbacks=cb, loggingOn=logging_on)
        else:
            from fmpy.fmi3 import FMU3Slave, fmi3LogMessageCallback
            self.slave = FMU3Slave(guid=self.md.guid, unzipDirectory=d, modelIdentifier=mid, instanceName=name)
            self._cb = fmi3LogMessageCallback(lambda env, st, cat, msg: self.log.append((int(st), (msg or b"").decode())))
            self.slave.instantiate(loggingOn=logging_on, logMessage=self._cb)
        self.fn, self.c = self.slave._functions, self.slave.component
        self.real = "Real" if self.fmi == 2 else "Float64"

    def errors(self):
        return [m for s, m in self.log if s >= ERROR]

    def _vrs(self, keys):
        vrs = [k if isinstance(k, int) else self.vars[k].valueReference for k in keys]
        return (ctypes.c_uint * max(len(vrs), 1))(*vrs), len(vrs)

    def set_reals(self, keys, values) -> int:
        vr, n = self._vrs(keys)
        vals = (ctypes.c_double * max(n, 1))(*values)
        return self.fn[f"fmi{self.fmi}Set{self.real}"](self.c, vr, n, vals, *((n,) if self.fmi == 3 else ()))

    def get_reals(self, keys):
        vr, n = self._vrs(keys)
        out = (ctypes.c_double * max(n, 1))()
        st = self.fn[f"fmi{self.fmi}Get{self.real}"](self.c, vr, n, out, *((n,) if self.fmi == 3 else ()))
        return st, list(out)[:n]

    def set_param(self, name, value) -> int:
        if self.vars[name].type in ("Real", "Float64"):
            return self.set_reals([name], [value])
        vr, n = self._vrs([name])
        fn = self.fn["fmi2SetInteger" if self.fmi == 2 else "fmi3SetInt32"]
        return fn(self.c, vr, 1, (ctypes.c_int * 1)(int(value)), *((1,) if self.fmi == 3 else ()))

    def enter(self, start: float = 0.0, stop: float = 0.0) -> list:
        if self.fmi == 2:
            return [self.fn["fmi2SetupExperiment"](self.c, 0, 0.0, start, int(stop > start), stop),
                    self.fn["fmi2EnterInitializationMode"](self.c)]
        return [self.fn["fmi3EnterInitializationMode"](self.c, False, 0.0, start, stop > start, stop)]

    def exit(self) -> int:
        return self.fn[f"fmi{self.fmi}ExitInitializationMode"](self.c)

    def do_step(self, t: float, h: float) -> int:
        if self.fmi == 2:
            return self.fn["fmi2DoStep"](self.c, t, h, 1)
        from fmpy.fmi3 import fmi3Boolean, fmi3Float64
        return self.fn["fmi3DoStep"](self.c, t, h, True, fmi3Boolean(), fmi3Boolean(), fmi3Boolean(),
                                     fmi3Float64())

    def empty_calls(self) -> dict:
        """Every get and set of the version's types with no value reference: {call: status}."""
        types = (("Real", "Integer", "Boolean", "String") if self.fmi == 2 else
                 ("Float32", "Float64", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64",
                  "UInt64", "Boolean", "String", "Binary", "Clock"))
        out = {}
        for t in types:
            for op in ("Get", "Set"):
                name = f"fmi{self.fmi}{op}{t}"
                f = self.fn[name]
                if self.fmi == 2:
                    out[name] = f(self.c, None, 0, None)
                elif t == "Clock":
                    out[name] = f(self.c, None, 0, None)
                elif t == "Binary":
                    out[name] = f(self.c, None, 0, None, None, 0)
                else:
                    out[name] = f(self.c, None, 0, None, 0)
        return out

    def free(self):
        self.fn[f"fmi{self.fmi}Terminate"](self.c)
        self.fn[f"fmi{self.fmi}FreeInstance"](self.c)
        self.slave.freeLibrary()


def _fmu_dir(built, fmi):
    return built.fmus if fmi == 2 else built.fmus3


def strict_run(built, tmp: Path, fmi: int, n: int, summed: bool = False):
    """Case 1 through the strict master: (plant pose rows at t_0..t_n, the empty calls' statuses)."""
    instances, connections = system.closed_loop("asmc", _fmu_dir(built, fmi))
    units = {i.name: Unit(i.path, tmp, i.name) for i in instances}
    try:
        empty = {}
        for inst in instances:
            u = units[inst.name]
            assert u.enter(0.0, n * H) == [OK] * (2 if fmi == 2 else 1), u.errors()
            for name, value in inst.parameters.items():
                assert u.set_param(name, value) == OK, (name, u.errors())
            empty.update({f"{inst.name}.{k}": v for k, v in u.empty_calls().items()})

        def exchange():
            for c in connections:
                st, (v,) = units[c.src].get_reals([c.src_var])
                assert st == OK, units[c.src].errors()
                assert units[c.dst].set_reals([c.dst_var], [v]) == OK

        plant = units[system.PLANT]
        exchange()               # in Initialization Mode: the first step runs on these values
        for inst in instances:
            assert units[inst.name].exit() == OK, units[inst.name].errors()
        rows = [plant.get_reals(POSE)[1]]
        t = 0.0
        for k in range(n):
            tk = t if summed else k * H
            for u in units.values():
                assert u.do_step(tk, H) == OK, u.errors()
            exchange()
            rows.append(plant.get_reals(POSE)[1])
            t += H
        assert not any(u.errors() for u in units.values())
        return np.array(rows), empty
    finally:
        for u in units.values():
            u.free()


def ours(built, fmi: int, n: int) -> np.ndarray:
    """Case 1 through our Jacobi master: plant pose rows at t_0..t_n."""
    instances, connections = system.closed_loop("asmc", _fmu_dir(built, fmi))
    with Master(instances, H, connections=connections, order="jacobi") as m:
        m.initialize()
        idx = [m.signal_names.index(f"{system.PLANT}.{v}") for v in POSE]
        rows = []
        m.run(n * H, on_block=lambda t, r: rows.append(r[:, idx].copy()))
    return np.concatenate(rows)


@pytest.fixture(scope="module")
def ours_20s(built):
    return ours(built, 2, 20_000)


@pytest.mark.slow
@pytest.mark.parametrize("summed", [False, True], ids=["exact-clock", "running-sum-clock"])
def test_strict_master_runs_the_paper_circle_like_our_jacobi_master(built, ours_20s, tmp_path, summed):
    """Case 1: 5 s within 1e-9 m (rad) of our master (equal, in fact); 20 s with the summed clock
    (2.0 s is 1.9999999999998905) within 1e-12 m: the slip onset at 2 s switches in the same
    step, and once the summed clock is off the grid t0 + k h by more than 8 ulp the FMUs step
    from the grid (fmu_src/status.py _clock; 4e-14 m apart).  Before the fixes: 145 m off
    (the controller's first step ran on the zeros read in Initialization Mode), and 1e-4 m
    from the late switch with the summed clock."""
    n = 20_000 if summed else 5_000      # a start from the zeros of before fails within 1 s
    mine, empty = strict_run(built, tmp_path, 2, n, summed)
    assert set(empty.values()) == {OK}, {k: v for k, v in empty.items() if v != OK}
    diff = np.abs(mine - ours_20s[:n + 1])
    assert diff.max() <= (1e-12 if summed else 1e-9), f"{diff.max():.3g} at row {diff.argmax() // 3}"
    assert np.ptp(ours_20s[:n + 1, 0]) > 3.0     # the robot moved: the comparison means something
    if summed:
        t = 0.0
        for _ in range(2000):
            t += H
        assert t != 2.0                        # the clock is off the grid where the slips start


@pytest.mark.slow
def test_strict_master_fmi3_agrees_with_our_master(built, tmp_path):
    n = 3000
    mine, empty = strict_run(built, tmp_path, 3, n)
    assert set(empty.values()) == {OK}, {k: v for k, v in empty.items() if v != OK}
    assert np.abs(mine - ours(built, 3, n)).max() <= 1e-9


# --- defect 1: outputs in Initialization Mode -------------------------------------------------

PLANT = dict(x0=1.5, y0=-0.7, theta0=0.3, sigma_pose=0.01, sigma_theta=0.01, noise_seed=7, encoder_cpr=1024)
GENERATOR = dict(curve=1, x_c=0.5, y_c=-1.0, radius=2.0, circle_period=12.0)


@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("model, params", [("WmrPlant", PLANT), ("MujocoPlant", PLANT),
                                           ("ReferenceGenerator", GENERATOR),
                                           ("AsmcController", {"trajectory": 0})])
def test_outputs_in_initialization_mode_are_those_after_it(built, tmp_path, fmi, model, params):
    """Read in Initialization Mode (parameters set, start time 1.25 s), the outputs equal those
    after exitInitializationMode bit for bit: the plant's initial pose (the measured one
    through the sensor model: noise of seed 7), the reference at the start time, and a
    controller's zeros before its first step.  Before the fix every output read 0 there."""
    u = Unit(_fmu_dir(built, fmi) / f"{model}.fmu", tmp_path, "u")
    try:
        assert u.enter(1.25) == [OK] * (2 if fmi == 2 else 1)
        for k, v in params.items():
            assert u.set_param(k, v) == OK
        outs = [v.name for v in u.md.modelVariables if v.causality == "output"]
        st, init = u.get_reals(outs)
        assert st == OK and not u.errors(), u.errors()
        assert u.exit() == OK
        assert u.get_reals(outs) == (OK, init)
    finally:
        u.free()
    y = dict(zip(outs, init))
    if model == "WmrPlant":
        assert (y["x_true"], y["y_true"], y["theta_true"]) == (1.5, -0.7, 0.3)
        assert 0.0 < abs(y["x"] - 1.5) < 0.05 and y["x"] != y["x_true"]      # measured: noisy
    elif model == "MujocoPlant":
        # the pose of M on contact physics: the tyres settle into the floor by a contact's depth
        assert (y["x_true"], y["y_true"], y["theta_true"]) == pytest.approx((1.5, -0.7, 0.3), abs=1e-6)
        assert 0.0 < abs(y["x"] - 1.5) < 0.05 and y["x"] != y["x_true"]      # measured: noisy
    elif model == "ReferenceGenerator":
        path = cpaths.make_path(cpaths.ReferenceParams(**GENERATOR))
        assert init == list(path.sample_full(1.25)) and abs(y["x_ref"] - 0.5) > 0.1
    else:
        assert init == [0.0] * len(outs)      # docs/architecture.md: what a controller outputs first


# --- defect 2: empty calls; defect 3: status and logging --------------------------------------

@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("model", MODELS)
def test_every_get_and_set_of_no_value_reference_is_ok(built, tmp_path, fmi, model):
    """In every mode, for every type of the version: OK (logging on, so that an error shows
    whatever the shim does with logging off).  Before the fix: Error for each type the FMU has
    no variable of (FMI 2.0 Boolean, and String but on the ReferenceGenerator; FMI 3.0 every
    type but Float64 and Int32, and String but on the ReferenceGenerator)."""
    u = Unit(_fmu_dir(built, fmi) / f"{model}.fmu", tmp_path, "u", logging_on=True)
    try:
        before = u.empty_calls()
        u.enter()
        during = u.empty_calls()
        assert u.exit() == OK
        after = u.empty_calls()
    finally:
        u.free()
    for when, sts in (("instantiated", before), ("initialization", during), ("running", after)):
        assert set(sts.values()) == {OK}, (when, {k: v for k, v in sts.items() if v != OK}, u.errors())


@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("logging", ["off", "on", "one-category"])
@pytest.mark.parametrize("model", ["WmrPlant", "MujocoPlant"])
def test_an_error_is_an_error_whatever_the_logging(built, tmp_path, fmi, logging, model):
    """A set of a value reference no variable has: Error with loggingOn false, true, or with
    only logStatusWarning asked for; the message reaches the logger each time.  Before the fix
    FMI 2.0 returned OK with logging off, and both versions with a category filter."""
    u = Unit(_fmu_dir(built, fmi) / f"{model}.fmu", tmp_path, "u", logging_on=logging != "off")
    try:
        if logging == "one-category":
            cats = (ctypes.c_char_p * 1)(b"logStatusWarning")
            assert u.fn[f"fmi{fmi}SetDebugLogging"](u.c, True, 1, cats) == OK
        assert u.set_reals([999_999], [1.0]) == ERROR
        assert any("999999" in m for m in u.errors()), u.log
        n = len(u.log)
        assert u.set_reals(["tau_R"], [1.0]) == OK and len(u.log) == n
    finally:
        u.free()


# --- defect 4: event times against a tolerance ---------------------------------------------------

@pytest.mark.parametrize("onset", [ONSET_DROP, ONSET_IMPULSE, ONSET_SMOOTH])
def test_a_running_sum_clock_switches_the_slips_and_disturbance_in_the_same_step(onset):
    """The plant alone, 5 s at 1 ms with the slips from 2 s and the disturbance from 3 s: a clock
    summed step by step (2.0 s is 1.9999999999998905) gives the exact clock's run within
    1e-12 m.  Before the tolerance the slips came one step late there: 5e-4 to 1.3e-3 m apart.
    (Open loop the robot speeds up and the summed clock's own drift, 1.5e-12 s at 20 s, moves it
    3e-12 m by 20 s: the closed loop's 20 s is the strict master's test above.)"""
    p = PlantParams(slip_onset=onset, dist_t_on=3.0)
    exact, summed = Plant(p), Plant(p)
    exact.reset(0.0)
    summed.reset(0.0)
    t, worst = 0.0, 0.0
    for k in range(5_000):
        tau = (1.0 + 0.5 * math.sin(k * H), 0.8)
        exact.step(k * H, H, *tau)
        summed.step(t, H, *tau)
        t += H
        worst = max(worst, abs(exact.state[0] - summed.state[0]), abs(exact.state[1] - summed.state[1]))
    assert t != 5.0 and worst <= 1e-12, worst
    assert exact.impulse_done and summed.impulse_done


def test_event_times_hold_within_the_tolerance_and_not_beyond():
    """1e-9 s per s, at least 1e-9 s: 2 s - 1e-13 s is the onset; 2 s - 1e-8 s is before it."""
    from plant.disturbances import event_tol
    from plant.wmr import WmrModel
    m = WmrModel(PlantParams())
    assert m.slips(2.0 - 1e-13)[2] == 0.2 and m.slips(2.0 - 1e-8)[2] == 0.0
    assert event_tol(2.0) == 2e-9 and event_tol(0.0) == 1e-9


def test_a_running_sum_clock_moves_a_path_with_stops_by_no_more_than_its_drift():
    """A waypoint path with a reversal, a sharp turn and a flagged stop (tests/test_paths.py's
    SPIN), sampled at the summed clock's times: each sample differs from the exact time's by at
    most the clock's drift times the speed limit (1 m/s, 1 rad/s) + 1e-14, segment boundaries
    and stops included (septic steps: no switch to tolerate).  The drift reaches 8.5e-12 s."""
    p = cpaths.ReferenceParams(curve=cpaths.PATH)
    path = cpaths.make_path(p, waypoints=[[0, 0], [3, 0], [0, 0.4], [2, 2, 1], [2, 4]])
    t, worst, drift = 0.0, 0.0, 0.0
    for k in range(int(path.t_end / H) + 1000):
        a, b = path.sample_full(k * H), path.sample_full(t)
        d = max(abs(a[0] - b[0]), abs(a[1] - b[1]), abs(a[8] - b[8]))
        worst = max(worst, d / (1.01 * max(p.v_max, p.omega_max) * abs(t - k * H) + 1e-14))
        drift = max(drift, abs(t - k * H))
        t += H
    assert path.t_end > 20.0 and len(path.segments) > 5 and drift > 5e-12
    assert worst <= 1.0, worst


def test_our_masters_times_are_within_two_ulp_of_each_units_grid():
    """cosim/engine/master.py steps a unit of period every * h at t = t0 + k h (k a multiple of
    every) with a step of every * h: within 2 ulp of the unit's grid t0 + n (every h), so the
    FMUs' clock (fmu_src/status.py, 8 ulp) uses those times as they come: runs stay bit for bit."""
    worst = 0.0
    for h in (1e-3, 2e-3, 5e-4, 1e-2):
        for every in (1, 3, 5, 20):
            for t0 in (0.0, 0.1, 1.5):
                step = every * h
                for n in range(1, int(20.0 / step)):
                    g = t0 + n * step
                    worst = max(worst, abs(t0 + (n * every) * h - g) / math.ulp(g))
    assert 0.0 < worst <= 2.0


class _Clocked:
    """A Status with a model that records the time each step gets, and the errors."""

    def __new__(cls, fast: bool):
        from fmu_src.status import RUNNING, Status

        class Model(Status):
            INPUTS = (("u", "1", "an input"),)
            instance_name = "clocked"
            if not fast:     # do_step's common case never taken: the checks and the clock every step
                _t_next = property(lambda self: math.nan, lambda self, v: None)

            def _step(self, t, h):
                self.seen.append(t)
                return ""

            def _error(self, msg):
                self.errors.append(msg)

            def _clock(self, t, h):
                self.clock_calls += 1
                return Status._clock(self, t, h)

        m = Model.__new__(Model)
        m._phase, m._t, m._u, m.seen, m.errors, m.clock_calls = RUNNING, 0.0, [0.0], [], [], 0
        m._start_clock()
        return m


def _host_calls():
    """(time, step, input) calls of hosts: on the grid (our masters), a running sum, a clock
    moved by 2e-10 s (within rounding of the grid for the clock, and of the last step's end
    for the checks), a step refused for a NaN input and retried, a time off by more than the
    tolerance, another step size."""
    calls = [(k * H, H, 0.0) for k in range(300)]
    t = 300 * H
    for _ in range(300):
        calls.append((t, H, 0.0))
        t += H
    t += 2e-10
    calls += [(t + k * H, H, 0.0) for k in range(50)]
    t += 50 * H
    calls += [(t, H, math.nan), (t, H, 0.0), (t + H, H, 0.0), (t + 2 * H + 1e-6, H, 0.0), (t + 2 * H, H, 0.0)]
    t += 3 * H
    calls += [(t + k * 2 * H, 2 * H, 0.0) for k in range(20)]
    return calls


def test_do_step_s_common_case_gives_what_the_checks_and_clock_give():
    """fmu_src/status.py: the step after one on the clock's grid skips the checks and the clock;
    every host sequence gets the same times, results and errors as with them every step."""
    # a 10 ms loop from t0 = 0.1 takes the clock once; of _host_calls, the first 300 (on the
    # grid) take the common case, the running sum and the moved clock do not
    # a 10 ms loop, once 5e-9 s off: beyond the checks' 1e-9 s, refused, and every later call
    # with it (the FMU waits for the refused time)
    loop = [(0.1 + k * 1e-2, 1e-2, 0.0) for k in range(40)]
    off = loop[:20] + [(loop[20][0] + 5e-9, 1e-2, 0.0)] + loop[21:]
    # (calls, most clock calls, refused calls: in _host_calls the NaN input and the time 1e-6 s off)
    for calls, most, refused in ((loop, 1, 0), (_host_calls(), 675 - 299, 2), (off, 1, 20)):
        got = {}
        for fast in (True, False):
            m = _Clocked(fast)
            m._t = calls[0][0]
            results = []
            for t, h, u in calls:
                m._u = [u]
                results.append(m.do_step(t, h))
            got[fast] = (results, m.seen, m.errors, m._grid_n)
            if fast:
                clock_calls = m.clock_calls
        assert got[True] == got[False]
        assert 0 < clock_calls <= most
        results, seen, errors, _ = got[True]
        assert results.count(False) == refused and len(errors) == refused


def test_the_fmu_clock_removes_rounding_only():
    """The model's clock (fmu_src/status.py): a host's time within rounding of t0 + n h steps the
    grid's time; a time off by more (a host that moved its clock) is taken as it comes and
    starts a new grid; a step of another size ends the grid."""
    from fmu_src.status import Status
    c = Status.__new__(Status)
    c._start_clock()
    assert c._clock(0.0, H) == 0.0
    t = 0.0
    for _ in range(2000):
        t += H
        g = c._clock(t, H)
    assert t == 1.9999999999998905 and g == 2.0 - 1e-3 + 1e-3 and g != t
    # moved by a tenth of a step: as it comes, and the grid restarts there
    assert c._clock(2.0001, H) == 2.0001
    assert c._clock(2.0011 + 1e-13, H) == 2.0001 + H   # 225 ulp off: rounding, the grid
    # another step size: the host's time from then on
    assert c._clock(2.5, 2 * H) == 2.5 and c._clock(2.5 + 1e-13, H) == 2.5 + 1e-13

"""Random FMI call sequences on one FMU through fmpy's low-level API (FMU2Slave, FMU3Slave and
their raw functions), run as a child process by tests/test_fuzz_fmi.py so that a crash kills
this process, not pytest.

    python tests/fmi_fuzz_child.py JOB.json            # JOB: {"fmu", "unzipdir", "fmi", "seed", "sequences"[, "start"]}
    python tests/fmi_fuzz_child.py JOB.json --only K   # sequence K alone, every call printed
    python tests/fmi_fuzz_child.py JOB.json --record OPS   # also write the calls as tests/c_host/host.c's
                                                           # op list OPS, and what they returned to OPS.json

Sequence k comes from random.Random(f"{seed}:{k}"): it replays alone.  Each instance is made
with loggingOn or without (half each, from an RNG of its own, so the calls are those of before
logging off was added: an error is an error whatever the logging).  Each sequence makes
1-40 calls drawn from: the lifecycle in any order (setup, enter, exit, terminate twice,
reset, free and instantiate again), set/get of every type with known, unknown and mixed value references, NaN, inf and 1e308 values, wrong array
lengths where the API takes them (FMI 3.0 nValues), doStep at right and wrong times with
zero, negative, denormal, huge and non-finite step sizes, FMU states (get, set, free,
serialize, deserialize a cut copy), String values (where the FMU has a String variable: the
ReferenceGenerator's path_file, good, missing, devices, not UTF-8, printf directives, 5000
characters); every instance still alive is freed at the end.  Sequences start..start+N-1
run; one in RELOAD_EVERY starts with the library unloaded and loaded again (the others share
one load, as a host that instantiates many times does).  Never a call into a freed instance
(undefined in C and in FMI) or a NULL state.

Checked on every call (violations are reported, with the sequence number):
  * the status is OK, Warning, Discard or Error: never Fatal, never anything else;
  * a status of Discard or Error comes with a log message of that call;
  * calls the standard forbids in the instance's state, value references of no variable,
    a parameter set after initialization, a time that is not the next communication point,
    a step size that is not positive and finite, FMI 3.0 nValues that differ from the
    number of (scalar) value references: Discard or Error, never OK;
  * get of known value references: OK;
  * no call leaves the instance dead (the wrapper's fatal), but those of types without variables.
At the end the same short closed run as at the start (instantiate, initialize, 20 steps)
must give the same outputs bit for bit: no call left state behind in the interpreter.

Output (stdout, JSON lines): {"seq": k} before each sequence, then {"done": true, "sequences": N,
"calls": ..., "statuses": {...}, "violations": [...], "seconds": ...}.
"""
from __future__ import annotations

import copy
import ctypes
import json
import math
import os
import random
import sys
import time

from fmpy import read_model_description

OK, WARNING, DISCARD, ERROR, FATAL = range(5)
WILD = [0.0, -0.0, 1.0, -1.0, 1e-3, 1e308, -1e308, 5e-324, math.nan, math.inf, -math.inf, 12.5, 1e6]
STEPS = [1e-3, 1e-3, 1e-3, 2e-3, 0.0, -0.0, -1e-3, 5e-324, 1e-300, 1e308, math.inf, math.nan, 0.5, 10.0]
INTS = [0, 1, 2, 3, 5, 6, -1, 9, 2 ** 31 - 1, -2 ** 31, 4096]
MAX_VIOLATIONS = 20
RELOAD_EVERY = 20      # sequence k with k % RELOAD_EVERY == 0 starts with the library unloaded and loaded again


def _string_pool(unzipdir):
    """Values for String variables (ReferenceGenerator's path_file): a good path file, and bad
    ones: missing, a folder, devices, not CSV, not UTF-8, printf directives, a name too long."""
    good = os.path.join(unzipdir, "fuzz-path.csv")
    with open(good, "w") as f:
        f.write("x,y\n0,0\n2,0\n2,2\n")
    return [b"", good.encode(), b"fuzz-path-missing.csv", b"/", b"/dev/zero", b"/dev/stdin",
            b"/proc/self/environ", b"/etc/hostname", b"../../../../../../etc/passwd", b"%s%n%x%s",
            b"\xff\xfe\xfa", "\u00fcber.csv".encode(), b"a" * 5000, b"x,y\n0,0\n1,1"]


class Host:
    """One FMU, FMI 2.0 or 3.0, with the calls of a sequence as methods returning a status."""

    def __init__(self, job):
        self.job = job
        self.fmi = int(job["fmi"])
        md = read_model_description(job["fmu"])
        self.md = md
        self.mid = md.coSimulation.modelIdentifier
        self.real_t = "Float64" if self.fmi == 3 else "Real"
        self.int_t = "Int32" if self.fmi == 3 else "Integer"
        v = md.modelVariables
        self.reals = [x.valueReference for x in v if x.type == self.real_t and x.causality != "independent"]
        self.ints = [x.valueReference for x in v if x.type == self.int_t]
        self.strings = [x.valueReference for x in v if x.type == "String"]
        self.params = {x.valueReference for x in v if x.causality == "parameter"}
        self.inputs = [x.valueReference for x in v if x.causality == "input"]
        self.outputs = [x.valueReference for x in v if x.causality == "output"]
        self.time_vr = next((x.valueReference for x in v if x.causality == "independent"), None)
        self.starts = {x.valueReference: float(x.start) for x in v if x.causality == "parameter" and x.start}
        top = max(x.valueReference for x in v)
        self.unknown = [top + 1, top + 7, 10 ** 6, 2 ** 32 - 1]
        self.messages = []
        self.n_inst = 0
        self.n_loads = 0
        self._lib = None
        self.strs = _string_pool(self.job["unzipdir"]) if self.strings else []
        names = {x.name: x.valueReference for x in v}
        # the ReferenceGenerator's path branch: curve = 0 and a path file that exists
        self.path_branch = (names["curve"], names["path_file"]) if {"curve", "path_file"} <= set(names) else None

    # --- instances ------------------------------------------------------------------------
    def reload(self):
        """Unload the FMU's library and load it again on the next instantiate (no instance alive)."""
        if self._lib is not None:
            self._lib.freeLibrary()
            self._lib = None

    def _slave(self, name):
        # fmpy's FMUxSlave loads the library and wraps every FMI function (inspect.signature of
        # each: 6 ms, more than the FMU's own instantiate) in its constructor; one load serves
        # every instance until reload(), which a sequence in RELOAD_EVERY does at its start
        if self._lib is None:
            from fmpy.fmi2 import FMU2Slave
            from fmpy.fmi3 import FMU3Slave
            cls = FMU2Slave if self.fmi == 2 else FMU3Slave
            self._lib = cls(guid=self.md.guid, unzipDirectory=self.job["unzipdir"], modelIdentifier=self.mid,
                            instanceName=name)
            self.n_loads += 1
        s = copy.copy(self._lib)
        s.instanceName = name
        return s

    def instantiate(self, logging_on: bool = True):
        self.n_inst += 1
        name = f"{self.mid}_{self.n_inst}"
        s = self._slave(name)
        if self.fmi == 2:
            from fmpy.fmi2 import fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, \
                fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE, calloc, free
            cb = fmi2CallbackFunctions()
            s._wmr_logger = fmi2CallbackLoggerTYPE(lambda env, inst, st, cat, msg: self.messages.append(
                (int(st), (msg or b"").decode("utf-8", "replace"))))
            cb.logger = s._wmr_logger
            cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
            cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
            s._wmr_cb = cb
            s.instantiate(callbacks=cb, loggingOn=logging_on)
        else:
            from fmpy.fmi3 import fmi3LogMessageCallback
            s._wmr_logger = fmi3LogMessageCallback(lambda env, st, cat, msg: self.messages.append(
                (int(st), (msg or b"").decode("utf-8", "replace"))))
            s.instantiate(loggingOn=logging_on, logMessage=s._wmr_logger)
        if not s.component:
            raise RuntimeError(f"instantiate returned NULL: {self.messages[-3:]}")
        return Inst(self, s)


class Inst:
    """An instance and what the standard says it may do now (its phase as the host sees it)."""

    def __init__(self, host: Host, slave):
        self.h, self.s, self.f, self.c = host, slave, slave._functions, slave.component
        self.phase = "instantiated"    # instantiated, init, running, failed?, terminated
        self.clock = 0.0
        self.states = []
        self.alive = True
        self.inputs_finite = True

    def free(self):
        self.f["fmi2FreeInstance" if self.h.fmi == 2 else "fmi3FreeInstance"](self.c)
        self.alive = False

    def _arr(self, ctype, values):
        return (ctype * len(values))(*values)


def _vr_list(host: Host, rng: random.Random, pool, allow_unknown=True):
    n = rng.choice([0, 1, 1, 2, 3, 5])
    out = []
    for _ in range(n):
        r = rng.random()
        # unknown ones drawn on their own: drawn with the known, they grew rarer with every
        # variable an FMU gained (the ASMC's traction parameters left a job without one)
        if allow_unknown and r < 0.075:
            out.append(rng.choice(host.unknown))
        elif allow_unknown and r < 0.15:
            out.append(rng.choice(host.ints + host.reals))   # of another type, or known
        else:
            out.append(rng.choice(pool))
    return out


def _known(vrs, pool) -> bool:
    return all(v in pool for v in vrs)


def _f(x: float) -> str:
    return repr(float(x))


def _vrs(vrs) -> str:
    return " ".join(str(v) for v in vrs)


class Runner:
    def __init__(self, host: Host, record: bool = False):
        self.h = host
        self.statuses = {}
        self.calls = 0
        self.violations = []
        self.trace = None            # a list when one sequence is replayed with --only
        # with record: every call as a line of tests/c_host/host.c's op list, with its statuses
        # (and the values of a get) here, for the C host to replay and be compared with
        self.rec = [] if record else None
        self._entry = None

    def _line(self, text: str):
        self._entry = {"line": text, "st": []}
        if self.rec is not None:
            self.rec.append(self._entry)
        return self._entry

    def check(self, seq, what, st, n_logged, must_fail=False, must_ok=False):
        self.calls += 1
        self.statuses[st] = self.statuses.get(st, 0) + 1
        logged = self.h.messages[n_logged:]
        if self._entry is not None:
            self._entry["st"].append([st, len(logged), bool(must_fail), bool(must_ok)])
        if self.trace is not None:
            self.trace.append([what, st, logged[-2:]])
        problem = None
        if st not in (OK, WARNING, DISCARD, ERROR):
            problem = f"status {st}"
        elif st >= DISCARD and not logged:
            problem = f"status {st} without a log message"
        elif must_fail and st < DISCARD:
            problem = f"status {st} for a call that must fail"
        elif must_ok and st != OK:
            problem = f"status {st} for a call that must succeed: {logged[-1:]}"
        if problem and len(self.violations) < MAX_VIOLATIONS:
            self.violations.append({"seq": seq, "call": what, "problem": problem, "log": logged[-3:]})

    # --- one sequence ---------------------------------------------------------------------------
    def new_inst(self, insts):
        # loggingOn from an RNG of its own, so that the calls of every sequence stay as they were
        on = self.log_rng.random() < 0.5
        inst = self.h.instantiate(logging_on=on)
        inst.slot = len(insts)
        insts.append(inst)
        self._line("inst" if on else "inst 0")
        return inst

    def free(self, inst):
        self._line(f"free {inst.slot}")
        inst.free()

    def sequence(self, seq: int, seed):
        h = self.h
        rng = random.Random(f"{seed}:{seq}")
        self.log_rng = random.Random(f"{seed}:{seq}:loggingOn")
        self.n_states = 0
        if self.rec is not None:
            self.rec.append({"seq": seq})
        if seq % RELOAD_EVERY == 0:
            h.reload()
            self._line("reload")
        insts = []
        self.new_inst(insts)
        n_calls = rng.randint(1, 40)
        legal_start = rng.random() < 0.5       # half the time a proper initialization first
        plan = ["setup", "enter", "param", "exit"] if legal_start else []
        if legal_start and h.path_branch and rng.random() < 0.3:
            plan.insert(2, "path")     # only then, so that the other FMUs keep their sequences
        for k in range(n_calls + len(plan)):
            live = [i for i in insts if i.alive]
            if not live:
                self.new_inst(insts)
                live = insts[-1:]
            inst = rng.choice(live)
            op = plan[k] if k < len(plan) else self.pick(rng, inst)
            self.op(seq, rng, inst, op, insts)
        for inst in insts:
            if inst.alive:
                self.free(inst)

    def pick(self, rng, inst):
        h = self.h
        running = inst.phase == "running"
        ops = ["setup", "enter", "exit", "term", "reset", "param", "setr", "getr", "seti", "geti", "other",
               "step", "step", "gets", "sets", "frees", "ser", "free", "inst2"]
        if h.strings:                 # only then, so that the other FMUs keep their sequences
            ops += ["sstr", "sstr", "gstr"]
        if running:
            ops += ["step"] * 6 + (["setin"] * 3 if h.inputs else ["step"] * 3) + ["getr"] * 2
        return rng.choice(ops)

    def op(self, seq, rng, inst, op, insts):
        n0 = len(self.h.messages)
        self._op(seq, rng, inst, op, insts)
        # the wrapper's fatal (the instance can only be freed) is accepted for the calls of
        # types without variables, which pythonfmu's wrapper does not implement; any other
        # call must leave a usable instance
        fatal = [m for _, m in self.h.messages[n0:] if "failed fatally; this instance" in m]
        if fatal and op != "other" and len(self.violations) < MAX_VIOLATIONS:
            self.violations.append({"seq": seq, "call": op, "problem": "the instance failed fatally",
                                    "log": self.h.messages[n0:][-3:]})

    def _op(self, seq, rng, inst, op, insts):
        h, f, c = self.h, inst.f, inst.c
        fmi3 = h.fmi == 3
        n0 = len(h.messages)
        ph = inst.phase
        S = inst.slot
        if ph in ("unknown", "dead"):
            # after a reset or a refused state the host cannot tell the phase: no expectation
            # beyond the status itself; a dead instance refuses everything
            ph = "?"
        if op == "setup":
            t0 = rng.choice([0.0, 0.0, 0.0, 1.5, math.nan, math.inf, -1e308])
            if fmi3:          # FMI 3.0 has no setupExperiment: the start time goes with enter
                return self._op(seq, rng, inst, "enter", insts)
            self._line(f"setup {S} {_f(t0)}")
            st = f["fmi2SetupExperiment"](c, 0, 0.0, t0, 0, 0.0)
            self.check(seq, f"setup({t0})", st, n0, must_fail=ph not in ("instantiated", "?") or not math.isfinite(t0))
            if st == OK:
                inst.clock = t0
        elif op == "enter":
            if fmi3:
                t0 = rng.choice([0.0, 0.0, 0.0, 1.5, math.nan, -1e308])
                self._line(f"enter {S} {_f(t0)}")
                st = f["fmi3EnterInitializationMode"](c, False, 0.0, t0, False, 0.0)
                bad_t = not math.isfinite(t0)
            else:
                t0, bad_t = inst.clock, False
                self._line(f"enter {S} 0")
                st = f["fmi2EnterInitializationMode"](c)
            self.check(seq, f"enter({t0})", st, n0, must_fail=ph not in ("instantiated", "?") or bad_t)
            if ph in ("instantiated", "?") and st in (OK, WARNING):
                inst.phase = "init"
                inst.clock = t0
            elif ph == "instantiated" and bad_t:
                inst.phase = "init?"       # the mode was entered, the time refused
                inst.clock = None          # the FMU keeps a start time the host did not choose
        elif op == "exit":
            self._line(f"exit {S}")
            st = f["fmi3ExitInitializationMode" if fmi3 else "fmi2ExitInitializationMode"](c)
            self.check(seq, "exit", st, n0, must_fail=ph not in ("init", "init?", "?"))
            if ph in ("init", "init?"):
                inst.phase = "running" if st in (OK, WARNING) else "failed"
            elif ph == "?":
                inst.phase = "running" if st in (OK, WARNING) else "unknown"
            else:
                inst.phase = "failed"      # the model marks itself failed after an exit out of order
        elif op == "term":
            self._line(f"term {S}")
            st = f["fmi3Terminate" if fmi3 else "fmi2Terminate"](c)
            self.check(seq, "terminate", st, n0, must_fail=ph == "terminated")
            inst.phase = "terminated"
        elif op == "reset":
            self._line(f"reset {S}")
            st = f["fmi3Reset" if fmi3 else "fmi2Reset"](c)
            self.check(seq, "reset", st, n0)
            inst.phase = "unknown"         # pythonfmu's reset: whatever the wrapper makes of it
            inst.clock = None
        elif op in ("param", "setr", "setin"):
            if op == "param":
                pool = sorted(h.params & set(h.reals))
            elif op == "setin":
                pool = h.inputs
            else:
                pool = h.reals
            vrs = _vr_list(h, rng, pool, allow_unknown=op == "setr")
            if op == "param" and not vrs:
                vrs = [rng.choice(pool)]
            vals = [rng.choice(WILD + [h.starts.get(v) or 0.0] * 4) for v in vrs]
            n_vals = len(vrs)
            if fmi3 and rng.random() < 0.15:
                n_vals = max(0, len(vrs) + rng.choice([-1, 1, 2]))
            vals = (vals + [0.0] * n_vals)[:n_vals]
            from ctypes import c_double, c_uint
            self._line(f"setr {S} {n_vals} {len(vrs)} {_vrs(vrs)} {' '.join(map(_f, vals))}")
            st = f["fmi3SetFloat64" if fmi3 else "fmi2SetReal"](
                c, inst._arr(c_uint, vrs), len(vrs), inst._arr(c_double, vals), *((n_vals,) if fmi3 else ()))
            settable = set(h.inputs) | h.params
            bad = not _known(vrs, settable)
            params_late = any(v in h.params for v in vrs) and ph not in ("instantiated", "init", "init?", "?")
            late = ph == "terminated" and bool(vrs)
            wrong_len = fmi3 and n_vals != len(vrs)
            self.check(seq, f"setReal({vrs}, {vals}, n={n_vals})", st, n0,
                       must_fail=bad or params_late or late or wrong_len)
            if any(v in h.inputs and not math.isfinite(x) for v, x in zip(vrs, vals)):
                inst.inputs_finite = False
        elif op in ("getr", "geti"):
            pool = h.reals + h.outputs * 2 if op == "getr" else h.ints
            vrs = _vr_list(h, rng, pool or h.reals)
            n_vals = len(vrs)
            if fmi3 and rng.random() < 0.15:
                n_vals = max(0, len(vrs) + rng.choice([-1, 1, 3]))
            from ctypes import c_int, c_double, c_uint
            ctype = c_double if op == "getr" else c_int
            out = (ctype * max(n_vals, 1))()
            name = ("fmi3GetFloat64" if op == "getr" else "fmi3GetInt32") if fmi3 else \
                ("fmi2GetReal" if op == "getr" else "fmi2GetInteger")
            entry = self._line(f"{op} {S} {n_vals} {len(vrs)} {_vrs(vrs)}")
            st = f[name](c, inst._arr(c_uint, vrs), len(vrs), out, *((n_vals,) if fmi3 else ()))
            if st == OK:
                entry["vals"] = [float(x) for x in out[:n_vals]]
            typed = set(h.reals if op == "getr" else h.ints) | ({h.time_vr} if op == "getr" and fmi3 else set())
            bad = not _known(vrs, typed) or (fmi3 and n_vals != len(vrs))
            # outputs read in initialization mode come from the parameters set so far: an error,
            # saying so, where those cannot make a model (a wild value set before; also in a
            # phase the host only guesses, "?" after a reset)
            unbuildable = (ph not in ("instantiated", "running", "terminated")
                           and any(v in h.outputs for v in vrs)
                           and any("of outputs in initialization mode" in m for _, m in h.messages[n0:]))
            self.check(seq, f"{name}({vrs}, n={n_vals})", st, n0, must_fail=bad,
                       must_ok=not bad and inst.phase != "dead" and not unbuildable)
        elif op == "seti":
            pool = h.ints or h.reals
            vrs = _vr_list(h, rng, pool)
            vals = [rng.choice(INTS) for _ in vrs]
            from ctypes import c_int, c_uint
            self._line(f"seti {S} {len(vals)} {len(vrs)} {_vrs(vrs)} {' '.join(map(str, vals))}")
            st = f["fmi3SetInt32" if fmi3 else "fmi2SetInteger"](
                c, inst._arr(c_uint, vrs), len(vrs), inst._arr(c_int, vals), *((len(vals),) if fmi3 else ()))
            bad = not _known(vrs, set(h.ints))
            late = ph not in ("instantiated", "init", "init?", "?") and bool(vrs)   # every Integer is a parameter
            self.check(seq, f"setInteger({vrs}, {vals})", st, n0, must_fail=bad or late)
        elif op == "path":                  # curve = 0 and the good path file, in initialization mode
            curve, path_file = h.path_branch
            from ctypes import c_char_p, c_int, c_uint
            n1 = (1,) if fmi3 else ()
            self._line(f"seti {S} 1 1 {curve} 0")
            st = f["fmi3SetInt32" if fmi3 else "fmi2SetInteger"](c, inst._arr(c_uint, [curve]), 1,
                                                                 inst._arr(c_int, [0]), *n1)
            self.check(seq, "setInteger(curve = 0)", st, n0, must_ok=ph in ("init", "init?"))
            n1_log = len(h.messages)
            good = h.strs[1]
            self._line(f"sstr {S} 1 1 {path_file} {good.hex()}")
            st = f["fmi3SetString" if fmi3 else "fmi2SetString"](c, inst._arr(c_uint, [path_file]), 1,
                                                                 (c_char_p * 1)(good), *n1)
            self.check(seq, f"setString(path_file = {good!r})", st, n1_log, must_ok=ph in ("init", "init?"))
        elif op in ("sstr", "gstr"):         # String variables: ReferenceGenerator's path_file
            vrs = _vr_list(h, rng, h.strings)
            n_vals = len(vrs)
            if fmi3 and rng.random() < 0.15:
                n_vals = max(0, len(vrs) + rng.choice([-1, 1, 2]))
            from ctypes import c_char_p, c_uint
            bad = not _known(vrs, set(h.strings)) or (fmi3 and n_vals != len(vrs))
            pre = "fmi3" if fmi3 else "fmi2"
            if op == "sstr":
                vals = [rng.choice(h.strs) for _ in range(n_vals)]
                self._line(f"sstr {S} {n_vals} {len(vrs)} {_vrs(vrs)} {' '.join(v.hex() or '-' for v in vals)}")
                st = f[pre + "SetString"](c, inst._arr(c_uint, vrs), len(vrs), (c_char_p * max(n_vals, 1))(*vals),
                                          *((n_vals,) if fmi3 else ()))
                late = ph not in ("instantiated", "init", "init?", "?") and bool(vrs)   # path_file is a parameter
                self.check(seq, f"setString({vrs}, {[v[:40] for v in vals]}, n={n_vals})", st, n0,
                           must_fail=bad or late)
            else:
                out = (c_char_p * max(n_vals, 1))()
                self._line(f"gstr {S} {n_vals} {len(vrs)} {_vrs(vrs)}")
                st = f[pre + "GetString"](c, inst._arr(c_uint, vrs), len(vrs), out, *((n_vals,) if fmi3 else ()))
                self.check(seq, f"getString({vrs}, n={n_vals})", st, n0, must_fail=bad,
                           must_ok=not bad and inst.phase != "dead")
        elif op == "other":                 # a type these FMUs have no variable of
            from ctypes import c_int, c_uint
            vrs = [rng.choice(h.reals + h.ints + h.unknown)]
            if fmi3:
                from fmpy.fmi3 import fmi3Boolean, fmi3Int64, fmi3UInt64, fmi3Float32, fmi3Int8, fmi3UInt32
                name, ctype = rng.choice([("Boolean", fmi3Boolean), ("Int64", fmi3Int64), ("UInt64", fmi3UInt64),
                                          ("Float32", fmi3Float32), ("Int8", fmi3Int8), ("UInt32", fmi3UInt32)])
                call = f"fmi3{rng.choice(['Get', 'Set'])}{name}"
                self._line(f"other {S} {call} {vrs[0]}")
                st = f[call](c, inst._arr(c_uint, vrs), 1, (ctype * 1)(), 1)
            else:
                call = rng.choice(["fmi2GetBoolean", "fmi2SetBoolean", "fmi2GetString", "fmi2SetString",
                                   "fmi2GetRealOutputDerivatives", "fmi2SetRealInputDerivatives"])
                self._line(f"other {S} {call} {vrs[0]}")
                if "String" in call:
                    st = f[call](c, inst._arr(c_uint, vrs), 1, (ctypes.c_char_p * 1)(b"x"))
                elif "Derivatives" in call:
                    st = f[call](c, inst._arr(c_uint, vrs), 1, (c_int * 1)(1), (ctypes.c_double * 1)(0.0))
                else:
                    st = f[call](c, inst._arr(c_uint, vrs), 1, (c_int * 1)(1))
            self.check(seq, f"{call}({vrs})", st, n0, must_fail=True)
            if st == ERROR and any("fatally" in m for _, m in h.messages[n0:]):
                inst.phase = "dead"
        elif op == "step":
            t = rng.choice([None, None, None, 0.0, math.nan, -1.0, 1e308, "next"])
            hs = rng.choice(STEPS)
            known_clock = inst.clock is not None
            clock = inst.clock if known_clock else 0.0
            tt = clock if t is None else (clock + 1e-3 if t == "next" else t)
            self._line(f"step {S} {_f(tt)} {_f(hs)}")
            if fmi3:
                from fmpy.fmi3 import fmi3Boolean, fmi3Float64
                ev, term, early, last = fmi3Boolean(True), fmi3Boolean(True), fmi3Boolean(True), fmi3Float64()
                st = f["fmi3DoStep"](c, tt, hs, False, ctypes.byref(ev), ctypes.byref(term), ctypes.byref(early),
                                     ctypes.byref(last))
            else:
                st = f["fmi2DoStep"](c, tt, hs, 1)
            on_time = not known_clock or (math.isfinite(tt) and abs(tt - clock) <= 1e-9 * max(1.0, abs(clock)))
            if not math.isfinite(tt):
                on_time = False
            good_h = math.isfinite(hs) and hs > 0
            self.check(seq, f"doStep({tt}, {hs}) in {ph}", st, n0,
                       must_fail=ph in ("instantiated", "init", "init?", "terminated", "failed")
                       or not good_h or not on_time)
            if st == OK:
                inst.clock = tt + hs
        elif op == "gets":
            sid = self.n_states
            self.n_states += 1
            self._line(f"gets {S} {sid}")
            if fmi3:
                from fmpy.fmi3 import fmi3FMUState
                s = fmi3FMUState()
                st = f["fmi3GetFMUState"](c, ctypes.byref(s))
            else:
                s = ctypes.c_void_p()
                st = f["fmi2GetFMUstate"](c, ctypes.byref(s))
            self.check(seq, "getFMUstate", st, n0)
            if st == OK and s.value:
                inst.states.append((s, inst.phase, inst.clock, sid))
        elif op == "sets" and inst.states:
            s, sph, sclock, sid = rng.choice(inst.states)
            self._line(f"sets {S} {sid}")
            st = f["fmi3SetFMUState" if fmi3 else "fmi2SetFMUstate"](c, s)
            self.check(seq, "setFMUstate", st, n0)
            # the state restores the FMU's own phase, which the host's guess at saving may miss
            inst.phase, inst.clock = "unknown", sclock
        elif op == "frees" and inst.states:
            s, _, _, sid = inst.states.pop(rng.randrange(len(inst.states)))
            self._line(f"frees {S} {sid}")
            st = f["fmi3FreeFMUState" if fmi3 else "fmi2FreeFMUstate"](c, ctypes.byref(s))
            self.check(seq, "freeFMUstate", st, n0)
        elif op == "ser" and inst.states:
            s, sph, sclock, sid = rng.choice(inst.states)
            nid = self.n_states
            self.n_states += 1
            # the C line's cut and changed byte are drawn from the size, after the first two calls
            entry = self._line(f"ser {S} {sid} {nid} - - 0")
            size = ctypes.c_size_t()
            pre = "fmi3" if fmi3 else "fmi2"
            st = f[f"{pre}SerializedFMUStateSize" if fmi3 else "fmi2SerializedFMUstateSize"](c, s, ctypes.byref(size))
            self.check(seq, "serializedSize", st, n0)
            if st != OK:
                return
            buf = (ctypes.c_uint8 * size.value)() if fmi3 else ctypes.create_string_buffer(size.value)
            n1 = len(h.messages)
            st = f[f"{pre}SerializeFMUState" if fmi3 else "fmi2SerializeFMUstate"](c, s, buf, size)
            self.check(seq, "serialize", st, n1)
            if st != OK:
                return
            data = bytes(buf)
            cut = rng.choice([None, None, 0, 1, len(data) // 2, len(data) - 1])
            pos, byte = "-", 0
            if cut is not None:
                data = data[:cut]
            elif rng.random() < 0.3 and data:                       # one byte changed
                pos, byte = rng.randrange(len(data)), rng.randrange(256)
                data = data[:pos] + bytes([byte]) + data[pos + 1:]
            entry["line"] = f"ser {S} {sid} {nid} {'-' if cut is None else max(cut, 0)} {pos} {byte}"
            entry["size"] = size.value
            new = ctypes.c_void_p()
            n2 = len(h.messages)
            arr = ((ctypes.c_uint8 * max(len(data), 1)).from_buffer_copy(data or b"\0") if fmi3
                   else ctypes.create_string_buffer(data, max(len(data), 1)))
            st = f[f"{pre}DeserializeFMUState" if fmi3 else "fmi2DeSerializeFMUstate"](
                c, arr, len(data), ctypes.byref(new))
            self.check(seq, f"deserialize({len(data)} bytes)", st, n2)
            if st == OK and new.value:
                # a state whose bytes were cut or changed may be refused when it is set
                inst.states.append((new, sph if cut is None else "unknown", sclock, nid))
        elif op == "free":
            self.free(inst)
        elif op == "inst2":
            self.new_inst(insts)


def closed_run(host: Host, runner: Runner = None):
    """Outputs of a fresh instance, initialized with its defaults, after 20 steps of fixed inputs
    (with runner: its calls recorded as the op list's closing sequence)."""
    from ctypes import c_double, c_uint
    line = runner._line if runner is not None and runner.rec is not None else (lambda text: {"st": []})
    if runner is not None and runner.rec is not None:
        runner.rec.append({"seq": -1})
    inst = host.instantiate()
    line("inst")
    f, c = inst.f, inst.c
    fmi3 = host.fmi == 3
    if fmi3:
        line("enter 0 0.0")["st"].append([f["fmi3EnterInitializationMode"](c, False, 0.0, 0.0, False, 0.0)])
        line("exit 0")["st"].append([f["fmi3ExitInitializationMode"](c)])
    else:
        line("setup 0 0.0")["st"].append([f["fmi2SetupExperiment"](c, 0, 0.0, 0.0, 0, 0.0)])
        line("enter 0 0")["st"].append([f["fmi2EnterInitializationMode"](c)])
        line("exit 0")["st"].append([f["fmi2ExitInitializationMode"](c)])
    u = [0.3 + 0.01 * i for i in range(len(host.inputs))]
    n_in, n_out = len(u), len(host.outputs)
    rows = []
    for k in range(20):
        e = line(f"setr 0 {n_in} {n_in} {_vrs(host.inputs)} {' '.join(map(_f, u))}")
        e["st"].append([f["fmi3SetFloat64" if fmi3 else "fmi2SetReal"](
            c, inst._arr(c_uint, host.inputs), n_in, inst._arr(c_double, u), *((n_in,) if fmi3 else ()))])
        e = line(f"step 0 {_f(k * 1e-3)} {_f(1e-3)}")
        if fmi3:
            from fmpy.fmi3 import fmi3Boolean, fmi3Float64
            b = [fmi3Boolean() for _ in range(3)]
            st = f["fmi3DoStep"](c, k * 1e-3, 1e-3, False, *(ctypes.byref(x) for x in b),
                                 ctypes.byref(fmi3Float64()))
        else:
            st = f["fmi2DoStep"](c, k * 1e-3, 1e-3, 1)
        e["st"].append([st])
        out = (c_double * n_out)()
        e = line(f"getr 0 {n_out} {n_out} {_vrs(host.outputs)}")
        e["st"].append([f["fmi3GetFloat64" if fmi3 else "fmi2GetReal"](
            c, inst._arr(c_uint, host.outputs), n_out, out, *((n_out,) if fmi3 else ()))])
        e["vals"] = list(out)
        rows.append([st] + list(out))
    line("free 0")
    inst.free()
    return rows


def op_list_header(host: Host) -> list:
    """The directives that name the FMU in tests/c_host/host.c's op list (its --ops mode)."""
    unzip = os.path.abspath(host.job["unzipdir"])
    from pathlib import Path
    platform = "linux64" if host.fmi == 2 else "x86_64-linux"
    res = Path(unzip, "resources")
    return [f"fmi {host.fmi}", f"lib {unzip}/binaries/{platform}/{host.mid}.so", f"guid {host.md.guid}",
            f"resources {res.as_uri() if host.fmi == 2 else str(res) + '/'}", f"name {host.mid}_c"]


def main(argv) -> int:
    job = json.loads(open(argv[0]).read())
    only = int(argv[argv.index("--only") + 1]) if "--only" in argv else None
    record = argv[argv.index("--record") + 1] if "--record" in argv else None
    host = Host(job)
    before = closed_run(host)
    runner = Runner(host, record=record is not None)
    t0 = time.perf_counter()
    first = int(job.get("start", 0))
    seqs = [only] if only is not None else range(first, first + int(job["sequences"]))
    for k in seqs:
        if only is None:
            print(json.dumps({"seq": k}), flush=True)
        else:
            runner.trace = []
        runner.sequence(k, job["seed"])
        if runner.trace is not None:
            for line in runner.trace:
                print(json.dumps(line, default=str), flush=True)
    seconds = time.perf_counter() - t0
    host.reload()                 # the closing run in a library loaded afresh, as the first one
    after = closed_run(host, runner)
    same = json.dumps(before) == json.dumps(after)
    if record:
        # the op list for the C host, and beside it what fmpy's calls returned
        with open(record, "w") as fh:
            fh.write("\n".join(op_list_header(host)) + "\n")
            for e in runner.rec:
                fh.write(f"seq {e['seq']}\n" if "seq" in e else e["line"] + "\n")
        with open(record + ".json", "w") as fh:
            json.dump([e for e in runner.rec], fh)
    print(json.dumps({"done": True, "sequences": len(seqs), "calls": runner.calls,
                      "statuses": {str(k): v for k, v in sorted(runner.statuses.items())},
                      "violations": runner.violations, "same_closed_run": same,
                      "closed_run_ok": all(r[0] == OK for r in before),
                      "instances": host.n_inst, "loads": host.n_loads, "seconds": seconds}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

"""A standard-library-only FMI 2.0 co-simulation host, run as a child process by tests/test_fmus.py.

Run as ``python -I -S tests/fmi_child.py`` with a JSON job on stdin.  It never imports
fmpy (which imports numpy), so whatever non-standard module shows up in sys.modules was
imported by the FMU itself; and with -S the child cannot import anything installed in
site-packages: the FMU must run on the standard library and what it bundles.

Job::

    {"fmus": {key: {"dir": unzip dir, "model_identifier": ..., "guid": ...}},
     "block": ["numpy", ...],          # top-level modules made unimportable first
     "programs": [[op, ...], ...]}     # each program runs on its own fresh instances

Ops (lists; ``i`` names an instance inside a program):

    ["inst", i, fmu_key]           fmi2Instantiate (loggingOn)
    ["setup", i, t0]               fmi2SetupExperiment(startTime=t0)
    ["enter", i] / ["exit", i] / ["term", i] / ["free", i]
    ["setr", i, [vr...], [v...]]   fmi2SetReal      ["getr", i, [vr...]]  fmi2GetReal
    ["seti", i, [vr...], [v...]]   fmi2SetInteger   ["geti", i, [vr...]]  fmi2GetInteger
    ["step", i, t, h]              fmi2DoStep; t = null means this host's own clock for i
                                   (the setup time plus every accepted step)
    ["gets", i]                    fmi2GetFMUstate, kept in i's list of states
    ["sets", i, k]                 fmi2SetFMUstate of state k (mod the list; skipped if empty)
    ["frees", i, k]                fmi2FreeFMUstate of state k, removed from the list
    ["setnull", i]                 fmi2SetFMUstate(NULL): not legal FMI, it makes the wrapper fatal
    ["ser", i, k, cut]             serialize state k, deserialize the bytes (the first
                                   ``cut`` of them if cut is not null) into a new state
    ["loop", c, p, n, h, c_in, p_out, p_in, c_out, watch]
                                   n Gauss-Seidel steps: c reads p's outputs p_out into its
                                   inputs c_in, steps, p reads c's c_out into p_in, steps;
                                   reports the statuses and p's outputs ``watch`` at the end

Output: one JSON line per op ``{"prog": j, "op": k, "status": s, "log": [[status, text]...]
(what the op made the instance log, if anything), ...}``, then
``{"done": true, "modules": [...], "blocked": [...]}``; instances still alive at the end
of a program are freed (without terminate).
"""
from __future__ import annotations

import ctypes
import importlib.abc
import json
import os
import sys

_fmi2Status = ctypes.c_int
_LOGGER = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p,
                           ctypes.c_char_p)
_ALLOC = ctypes.CFUNCTYPE(ctypes.c_void_p, ctypes.c_size_t, ctypes.c_size_t)
_FREE = ctypes.CFUNCTYPE(None, ctypes.c_void_p)
_STEP_FINISHED = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_int)


class _Callbacks(ctypes.Structure):
    _fields_ = [("logger", _LOGGER), ("allocateMemory", _ALLOC), ("freeMemory", _FREE),
                ("stepFinished", ctypes.c_void_p), ("componentEnvironment", ctypes.c_void_p)]


class _Blocker(importlib.abc.MetaPathFinder):
    """Makes the listed top-level modules unimportable and records every attempt."""

    def __init__(self, names):
        self.names = set(names)
        self.attempts = []

    def find_spec(self, fullname, path=None, target=None):
        if fullname.split(".")[0] in self.names:
            self.attempts.append(fullname)
            raise ImportError(f"{fullname} is blocked: the FMU must run on the standard library")
        return None


_VOIDP, _SIZE, _UINTP, _DBLP, _INTP = (ctypes.c_void_p, ctypes.c_size_t, ctypes.POINTER(ctypes.c_uint),
                                      ctypes.POINTER(ctypes.c_double), ctypes.POINTER(ctypes.c_int))
_SIGNATURES = {
    "fmi2Instantiate": (ctypes.c_void_p, [ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_char_p,
                                          ctypes.POINTER(_Callbacks), ctypes.c_int, ctypes.c_int]),
    "fmi2FreeInstance": (None, [_VOIDP]),
    "fmi2SetupExperiment": (_fmi2Status, [_VOIDP, ctypes.c_int, ctypes.c_double, ctypes.c_double,
                                          ctypes.c_int, ctypes.c_double]),
    "fmi2EnterInitializationMode": (_fmi2Status, [_VOIDP]),
    "fmi2ExitInitializationMode": (_fmi2Status, [_VOIDP]),
    "fmi2Terminate": (_fmi2Status, [_VOIDP]),
    "fmi2SetReal": (_fmi2Status, [_VOIDP, _UINTP, _SIZE, _DBLP]),
    "fmi2GetReal": (_fmi2Status, [_VOIDP, _UINTP, _SIZE, _DBLP]),
    "fmi2SetInteger": (_fmi2Status, [_VOIDP, _UINTP, _SIZE, _INTP]),
    "fmi2GetInteger": (_fmi2Status, [_VOIDP, _UINTP, _SIZE, _INTP]),
    "fmi2DoStep": (_fmi2Status, [_VOIDP, ctypes.c_double, ctypes.c_double, ctypes.c_int]),
    "fmi2GetFMUstate": (_fmi2Status, [_VOIDP, ctypes.POINTER(ctypes.c_void_p)]),
    "fmi2SetFMUstate": (_fmi2Status, [_VOIDP, ctypes.c_void_p]),
    "fmi2FreeFMUstate": (_fmi2Status, [_VOIDP, ctypes.POINTER(ctypes.c_void_p)]),
    "fmi2SerializedFMUstateSize": (_fmi2Status, [_VOIDP, ctypes.c_void_p, ctypes.POINTER(ctypes.c_size_t)]),
    "fmi2SerializeFMUstate": (_fmi2Status, [_VOIDP, ctypes.c_void_p, ctypes.c_char_p, ctypes.c_size_t]),
    "fmi2DeSerializeFMUstate": (_fmi2Status, [_VOIDP, ctypes.c_char_p, ctypes.c_size_t,
                                              ctypes.POINTER(ctypes.c_void_p)]),
}


class _Library:
    def __init__(self, spec):
        self.spec = spec
        lib = ctypes.CDLL(f"{spec['dir']}/binaries/linux64/{spec['model_identifier']}.so")
        self.f = {}
        for name, (res, args) in _SIGNATURES.items():
            fn = getattr(lib, name)
            fn.restype, fn.argtypes = res, args
            self.f[name] = fn
        self.lib = lib


_libc = ctypes.CDLL(None)
_libc.calloc.restype = ctypes.c_void_p
_libc.calloc.argtypes = [ctypes.c_size_t, ctypes.c_size_t]
_libc.free.argtypes = [ctypes.c_void_p]


class _Inst:
    def __init__(self, lib, name):
        self.lib, self.f = lib, lib.f
        self.messages = []
        self.cb = _Callbacks()
        self._logger = _LOGGER(lambda env, inst, status, cat, msg: self.messages.append(
            [int(status), (msg or b"").decode("utf-8", "replace")]))
        self._alloc = _ALLOC(lambda n, s: _libc.calloc(n, s))
        self._free = _FREE(lambda p: _libc.free(p))
        self.cb.logger, self.cb.allocateMemory, self.cb.freeMemory = self._logger, self._alloc, self._free
        uri = "file://" + lib.spec["dir"] + "/resources"
        self.c = self.f["fmi2Instantiate"](name.encode(), 1, lib.spec["guid"].encode(), uri.encode(),
                                           ctypes.byref(self.cb), 0, 1)
        self.states = []
        self.clock = 0.0
        self.alive = bool(self.c)


def _arr(ctype, values):
    return (ctype * len(values))(*values)


def _run_op(insts, libs, op):
    """Execute one op; return the dict reported for it."""
    kind = op[0]
    if kind == "inst":
        inst = _Inst(libs[op[2]], f"{op[2]}_{op[1]}")
        insts[op[1]] = inst
        out = {"status": 0 if inst.alive else 3}
        if inst.messages:
            out["log"] = list(inst.messages)
        return out
    inst = insts.get(op[1])
    if inst is None:
        return {"status": None, "skipped": True}
    f, c = inst.f, inst.c
    n_logged = len(inst.messages)
    out = {}
    if kind == "setup":
        st = f["fmi2SetupExperiment"](c, 0, 0.0, op[2], 0, 0.0)
        inst.clock = op[2]
    elif kind == "enter":
        st = f["fmi2EnterInitializationMode"](c)
    elif kind == "exit":
        st = f["fmi2ExitInitializationMode"](c)
    elif kind == "term":
        st = f["fmi2Terminate"](c)
    elif kind == "free":
        f["fmi2FreeInstance"](c)
        inst.alive = False
        del insts[op[1]]
        st = 0
    elif kind == "setr":
        st = f["fmi2SetReal"](c, _arr(ctypes.c_uint, op[2]), len(op[2]), _arr(ctypes.c_double, op[3]))
    elif kind == "seti":
        st = f["fmi2SetInteger"](c, _arr(ctypes.c_uint, op[2]), len(op[2]), _arr(ctypes.c_int, op[3]))
    elif kind == "getr":
        vals = (ctypes.c_double * len(op[2]))()
        st = f["fmi2GetReal"](c, _arr(ctypes.c_uint, op[2]), len(op[2]), vals)
        out["values"] = list(vals)
    elif kind == "geti":
        vals = (ctypes.c_int * len(op[2]))()
        st = f["fmi2GetInteger"](c, _arr(ctypes.c_uint, op[2]), len(op[2]), vals)
        out["values"] = list(vals)
    elif kind == "step":
        t = inst.clock if op[2] is None else op[2]
        st = f["fmi2DoStep"](c, t, op[3], 1)
        if st == 0:
            inst.clock = t + op[3]
    elif kind == "gets":
        s = ctypes.c_void_p()
        st = f["fmi2GetFMUstate"](c, ctypes.byref(s))
        if st == 0 and s.value:
            inst.states.append(s)
    elif kind == "sets":
        if not inst.states:
            return {"status": None, "skipped": True}
        st = f["fmi2SetFMUstate"](c, inst.states[op[2] % len(inst.states)])
    elif kind == "setnull":  # a host error: makes pythonfmu's wrapper fail fatally
        st = f["fmi2SetFMUstate"](c, None)
    elif kind == "frees":
        if not inst.states:
            return {"status": None, "skipped": True}
        s = inst.states.pop(op[2] % len(inst.states))
        st = f["fmi2FreeFMUstate"](c, ctypes.byref(s))
    elif kind == "ser":
        if not inst.states:
            return {"status": None, "skipped": True}
        s = inst.states[op[2] % len(inst.states)]
        size = ctypes.c_size_t()
        st = f["fmi2SerializedFMUstateSize"](c, s, ctypes.byref(size))
        sts = [st]
        if st == 0:
            buf = ctypes.create_string_buffer(size.value)
            st = f["fmi2SerializeFMUstate"](c, s, buf, size)
            sts.append(st)
            if st == 0:
                data = buf.raw if op[3] is None else buf.raw[:op[3]]
                new = ctypes.c_void_p()
                st = f["fmi2DeSerializeFMUstate"](c, data, len(data), ctypes.byref(new))
                sts.append(st)
                if st == 0 and new.value:
                    inst.states.append(new)
        out["statuses"] = sts
        st = max(sts)
    elif kind == "loop":
        _, ci, pi, n, h, c_in, p_out, p_in, c_out, watch = op
        cinst, pinst = insts[ci], insts[pi]
        cf, pf = cinst.f, pinst.f
        y_p = (ctypes.c_double * len(p_out))()
        y_c = (ctypes.c_double * len(c_out))()
        vr_p_out, vr_c_in = _arr(ctypes.c_uint, p_out), _arr(ctypes.c_uint, c_in)
        vr_c_out, vr_p_in = _arr(ctypes.c_uint, c_out), _arr(ctypes.c_uint, p_in)
        worst = 0
        for k in range(n):
            t = k * h
            sts = (pf["fmi2GetReal"](pinst.c, vr_p_out, len(p_out), y_p),
                   cf["fmi2SetReal"](cinst.c, vr_c_in, len(c_in), y_p),
                   cf["fmi2DoStep"](cinst.c, t, h, 1),
                   cf["fmi2GetReal"](cinst.c, vr_c_out, len(c_out), y_c),
                   pf["fmi2SetReal"](pinst.c, vr_p_in, len(p_in), y_c),
                   pf["fmi2DoStep"](pinst.c, t, h, 1))
            worst = max(worst, *sts)
            if worst > 1:
                out["failed_at"] = t
                break
        w = (ctypes.c_double * len(watch))()
        worst = max(worst, pf["fmi2GetReal"](pinst.c, _arr(ctypes.c_uint, watch), len(watch), w))
        out["values"] = list(w)
        out["loop_log"] = cinst.messages[-5:] + pinst.messages[-5:]
        st = worst
    else:
        raise ValueError(f"unknown op {kind!r}")
    if len(inst.messages) > n_logged:
        out["log"] = inst.messages[n_logged:]
    out["status"] = st
    return out


def _finalize_pythonfmu(libs) -> None:
    """Defuse pythonfmu 0.7's use after free at exit (see fmu_helpers.finalize_pythonfmu_wrappers)."""
    for lib in libs.values():
        mid = lib.spec["model_identifier"]
        for name in (f"{mid}_pythonfmu.so", f"{mid}.so"):  # behind the status shim, or bare
            try:
                fin = ctypes.CDLL(f"{lib.spec['dir']}/binaries/linux64/{name}",
                                  mode=os.RTLD_NOLOAD | os.RTLD_NOW).finalizePythonInterpreter
            except (OSError, AttributeError):
                continue
            fin.restype, fin.argtypes = None, []
            fin()
            break


def main() -> int:
    job = json.loads(sys.stdin.read())
    blocker = _Blocker(job.get("block", ()))
    sys.meta_path.insert(0, blocker)
    for name in list(sys.modules):
        if name.split(".")[0] in blocker.names:
            print(json.dumps({"error": f"{name} was imported before the FMU was loaded"}), flush=True)
            return 2
    libs = {key: _Library(spec) for key, spec in job["fmus"].items()}
    for j, program in enumerate(job["programs"]):
        insts = {}
        for k, op in enumerate(program):
            rec = _run_op(insts, libs, op)
            rec.update(prog=j, op=k)
            print(json.dumps(rec), flush=True)
        for inst in insts.values():
            if inst.alive:
                inst.f["fmi2FreeInstance"](inst.c)
    _finalize_pythonfmu(libs)
    mods = {}
    for name, mod in list(sys.modules.items()):
        mods[name] = getattr(mod, "__file__", None)
    print(json.dumps({"done": True, "modules": mods, "blocked": blocker.attempts}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

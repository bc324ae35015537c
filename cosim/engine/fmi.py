"""One FMU instance behind the FMI 2.0 calls the master makes, and what a failed call says.

``Fmi2Unit`` wraps fmpy's FMU2Slave; ``Fmi3Unit`` presents fmpy's FMU3Slave with the same
FMI 2.0 calls (fmi3SetFloat64 as fmi2SetReal, and so on), so the stepping code of
cosim/engine/master.py is the same for both.  ``check_fmu_file`` refuses a file that is not a
loadable co-simulation FMU before anything is extracted; ``unpacked`` extracts FMU files once
for the masters of many runs.
"""
from __future__ import annotations

import contextlib
import ctypes
import shutil
import tempfile
from pathlib import Path
from typing import Dict, Iterable, Iterator, List, Optional, Sequence

from fmpy import extract, read_model_description
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)

from cosim.engine.connections import FmuInstance

STATUS = ("ok", "warning", "discard", "error", "fatal", "pending")


class CosimError(RuntimeError):
    """A failed FMI call: names the FMU instance, the call, the time and what it logged."""

    def __init__(self, instance: str, call: str, time: Optional[float], status, log: Sequence[str],
                 detail: str = ""):
        self.instance, self.call, self.time, self.status, self.log = instance, call, time, status, list(log)
        when = f" at t = {time:.6g} s" if time is not None else ""
        st = STATUS[status] if isinstance(status, int) and 0 <= status < len(STATUS) else status
        text = f"FMU '{instance}': {call}{when} returned {st}"
        if detail:
            text += f": {detail}"
        if log:
            text += "\n  the FMU logged:\n" + "\n".join(f"    {m}" for m in log[-10:])
        super().__init__(text)


class _Logger:
    """Collects every message an instance logs (kept short: the last 200)."""

    def __init__(self):
        self.messages: List[str] = []

    def __call__(self, env, instance, status, category, message):
        text = message.decode("utf-8", "replace") if message else ""
        st = STATUS[status] if 0 <= status < len(STATUS) else str(status)
        self.messages.append(f"[{st}] {text}")
        del self.messages[:-200]


def _callbacks(logger: _Logger):
    cb = fmi2CallbackFunctions()
    cb.logger = fmi2CallbackLoggerTYPE(logger)
    libc = ctypes.CDLL(None)
    libc.calloc.restype = ctypes.c_void_p
    cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(lambda n, s: libc.calloc(n, s))
    cb.freeMemory = fmi2CallbackFreeMemoryTYPE(lambda p: libc.free(ctypes.c_void_p(p)))
    # no fmpy.logging.addLoggerProxy: it keeps one global target, so with several FMUs every
    # message went to the last instance's logger. Our FMUs' shim passes text, not a format.
    return cb


class Fmi2Unit:
    """Runtime data of one instance: the slave, its raw functions and value references."""

    def __init__(self, inst: FmuInstance, md, unzip_dir: str):
        self.inst, self.md, self.name = inst, md, inst.name
        self.logger = _Logger()
        self.callbacks = _callbacks(self.logger)
        self.slave = FMU2Slave(guid=md.guid, unzipDirectory=unzip_dir,
                               modelIdentifier=md.coSimulation.modelIdentifier, instanceName=inst.name)
        self.vars = {v.name: v for v in md.modelVariables}
        self.outputs = [v.name for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
        self.inputs: List[str] = []
        self.instantiated = False
        self.initialized = False

    def instantiate(self) -> None:
        self.slave.instantiate(callbacks=self.callbacks, loggingOn=True)


class Fmi3Unit(Fmi2Unit):
    """An FMI 3.0 instance behind the FMI 2.0 calls of the master.

    ``functions`` maps each fmi2 name the master calls to the fmi3 call with the master's
    FMI 2.0 arguments; ``vars`` types read Real and Integer for Float64 and Int32 (the
    only types our FMUs have); CALL_NAMES names the FMI 3.0 call in errors.
    """

    CALL_NAMES = {"fmi2SetReal": "fmi3SetFloat64",
                  "fmi2GetReal": "fmi3GetFloat64", "fmi2SetInteger": "fmi3SetInt32", "fmi2SetString": "fmi3SetString",
                  "fmi2Instantiate": "fmi3InstantiateCoSimulation"}
    _TYPES = {"Float64": "Real", "Int32": "Integer", "String": "String"}

    def __init__(self, inst: FmuInstance, md, unzip_dir: str):
        import copy
        from fmpy.fmi3 import FMU3Slave, fmi3Boolean, fmi3Float64, fmi3LogMessageCallback
        self.inst, self.md, self.name = inst, md, inst.name
        self.logger = _Logger()
        self.slave = FMU3Slave(guid=md.guid, unzipDirectory=unzip_dir,
                               modelIdentifier=md.coSimulation.modelIdentifier, instanceName=inst.name)
        self.vars = {}
        for v in md.modelVariables:
            v = copy.copy(v)
            v.type = self._TYPES.get(v.type, v.type)
            self.vars[v.name] = v
        self.outputs = [n for n, v in self.vars.items() if v.causality == "output" and v.type == "Real"]
        self.inputs = []
        self.instantiated = False
        self.initialized = False
        self._log_message = fmi3LogMessageCallback(
            lambda env, status, category, message: self.logger(env, b"", status, category, message))
        f = self.slave._functions
        event, terminate, early, last = fmi3Boolean(), fmi3Boolean(), fmi3Boolean(), fmi3Float64()
        self._start = 0.0

        def setup(c, tol_defined, tol, start, stop_defined, stop):
            self._start = start           # FMI 3.0 takes it at enterInitializationMode
            return 0
        self.functions = {
            "fmi2SetupExperiment": setup,
            "fmi2EnterInitializationMode": lambda c: f["fmi3EnterInitializationMode"](c, False, 0.0, self._start,
                                                                                      False, 0.0),
            "fmi2ExitInitializationMode": f["fmi3ExitInitializationMode"],
            "fmi2SetReal": lambda c, vr, n, v: f["fmi3SetFloat64"](c, vr, n, v, n),
            "fmi2GetReal": lambda c, vr, n, v: f["fmi3GetFloat64"](c, vr, n, v, n),
            "fmi2SetInteger": lambda c, vr, n, v: f["fmi3SetInt32"](c, vr, n, v, n),
            "fmi2SetString": lambda c, vr, n, v: f["fmi3SetString"](c, vr, n, v, n),
            "fmi2DoStep": lambda c, t, h, no_prior: f["fmi3DoStep"](c, t, h, no_prior, event, terminate,
                                                                    early, last),
            "fmi2Reset": f["fmi3Reset"], "fmi2Terminate": f["fmi3Terminate"],
            "fmi2FreeInstance": f["fmi3FreeInstance"],
        }

    def instantiate(self) -> None:
        self.slave.instantiate(loggingOn=True, logMessage=self._log_message)


def check_fmu_file(path: Path):
    """The modelDescription of a co-simulation FMU file, or a ValueError saying what is wrong:
    missing, not a zip, no modelDescription.xml, or no binary for this platform under the
    modelIdentifier it declares (a modelDescription that does not match its binaries)."""
    import platform
    import zipfile
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"FMU file {path} does not exist")
    key = _file_key(path)
    if key in _CHECKED:      # a run checks each FMU three times: run.py, closed_loop, its Master
        return _CHECKED[key]
    if not zipfile.is_zipfile(path):
        raise ValueError(f"FMU {path} is not a zip archive, so not an FMU")
    with zipfile.ZipFile(path) as zf:
        names = set(zf.namelist())
    if "modelDescription.xml" not in names:
        raise ValueError(f"FMU {path} has no modelDescription.xml, so it is not an FMU")
    try:
        md = read_model_description(str(path), validate=False)
    except Exception as exc:  # noqa: BLE001 - any parse error means "not an FMU"
        raise ValueError(f"FMU {path} is not a valid FMU: {exc}") from None
    if md.coSimulation is None:
        raise ValueError(f"FMU {path} is not a co-simulation FMU (no CoSimulation element)")
    mid = md.coSimulation.modelIdentifier
    ext = {"Linux": ".so", "Windows": ".dll", "Darwin": ".dylib"}.get(platform.system(), "")
    if md.fmiVersion.startswith("3"):
        from fmpy import platform_tuple as plat
    else:
        plat = {"Linux": "linux64", "Windows": "win64", "Darwin": "darwin64"}.get(platform.system(), "")
    lib = f"binaries/{plat}/{mid}{ext}"
    if lib not in names:
        have = sorted(n for n in names if n.startswith("binaries/") and not n.endswith("/"))
        raise ValueError(f"FMU {path} declares modelIdentifier '{mid}' but has no {lib}: its "
                         f"modelDescription does not match its binaries (it has: "
                         f"{', '.join(have) or 'no binaries'}); refusing to load it")
    _CHECKED[key] = md
    return md


# (file, size, mtime) of an FMU -> its modelDescription, once check_fmu_file passed it (a
# forked run inherits what run.py checked), and the folder ``unpacked`` extracted it to
_CHECKED: Dict[tuple, object] = {}
_UNPACKED: Dict[tuple, str] = {}


def _file_key(path: Path) -> tuple:
    st = path.stat()
    return str(path.resolve()), st.st_size, st.st_mtime_ns


def extracted(path: Path, into: Path) -> str:
    """The folder of FMU ``path`` extracted: the one ``unpacked`` made, else a new one ``into``."""
    shared = _UNPACKED.get(_file_key(path))
    return shared if shared is not None else extract(str(path), unzipdir=str(into))


@contextlib.contextmanager
def unpacked(paths: Iterable[Path]) -> Iterator[None]:
    """Extract each FMU file once for every Master made in the block, here and in the processes
    forked in it (run.py's runs: 30-40 ms an FMU, every run); the folders go at the end.  A file
    changed meanwhile is extracted anew by the Master that opens it."""
    tmp = Path(tempfile.mkdtemp(prefix="wmr_fmus_"))
    keys = []
    try:
        for i, path in enumerate(dict.fromkeys(Path(p) for p in paths)):
            try:
                key = _file_key(path)
                _UNPACKED[key] = extract(str(path), unzipdir=str(tmp / f"{i}-{path.stem}"))
            except Exception:  # noqa: BLE001 - left to the run's Master, which says what is wrong
                continue
            keys.append(key)
        yield
    finally:
        for key in keys:
            _UNPACKED.pop(key, None)
        shutil.rmtree(tmp, ignore_errors=True)

"""The process a sweep's cases run in, so that a hung or runaway FMU can be killed.

An FMU that never returns from doStep cannot be stopped from the thread that called it.
Each thread that runs cases (the in-process engine, or a dask worker) keeps one child
process, ``python -m cosim.sweeps.caseproc``, which holds the kept Masters and runs one
case per request.  The child writes the simulated time before every step into a small
shared file; past the study's ``case_timeout`` seconds of wall time the parent kills the
child (and the FMUs in it), records the case as ``timeout`` at the time it reached, and
the next case starts a fresh child.  A child that dies (a crash in an FMU) costs only its
case, recorded failed.  Requests and rows go as pickles over the child's stdin/stdout.
"""
from __future__ import annotations

import mmap
import os
import pickle
import select
import signal
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Callable, Optional

_LEN = struct.Struct("<Q")
_START_TIMEOUT_S = 300.0       # a fresh child's imports, on a loaded machine
_TIME = struct.Struct("<d")


def _send(f, obj) -> None:
    data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    f.write(_LEN.pack(len(data)) + data)
    f.flush()


def _read_exact(fd: int, n: int) -> Optional[bytes]:
    buf = b""
    while len(buf) < n:
        chunk = os.read(fd, n - len(buf))
        if not chunk:
            return None
        buf += chunk
    return buf


class CaseProcess:
    """Parent side: one child process, started on first use and after each kill."""

    def __init__(self):
        self.proc: Optional[subprocess.Popen] = None
        self._ready = False
        self._clock = None
        self._clock_path: Optional[Path] = None

    def spawn(self) -> None:
        """Start the child without waiting for it (its imports take ~1 s): run waits."""
        fd, name = tempfile.mkstemp(prefix="wmr_case_clock_")
        os.write(fd, b"\0" * mmap.PAGESIZE)
        self._clock = mmap.mmap(fd, mmap.PAGESIZE)
        os.close(fd)
        self._clock_path = Path(name)
        root = str(Path(__file__).resolve().parents[2])
        env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [root, os.environ.get("PYTHONPATH")]))}
        self.proc = subprocess.Popen([sys.executable, "-m", "cosim.sweeps.caseproc", name],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, env=env)
        self._ready = False

    def _reply(self, timeout: float):
        """The child's next message, or None if it died or said nothing within ``timeout`` s."""
        fd = self.proc.stdout.fileno()
        ready, _, _ = select.select([fd], [], [], timeout)
        if not ready:
            return None
        head = _read_exact(fd, _LEN.size)
        body = _read_exact(fd, _LEN.unpack(head)[0]) if head else None
        return None if body is None else pickle.loads(body)

    def time_reached(self) -> float:
        return _TIME.unpack_from(self._clock, 0)[0] if self._clock is not None else 0.0

    def run(self, request: dict, timeout: float, should_stop: Callable[[], bool]) -> dict:
        """{"row": row} of the case, or {"timeout": t_reached} / {"died": exit code, "t": t}."""
        if self.proc is None or self.proc.poll() is not None:
            self.stop()
            self.spawn()
        if not self._ready:
            # the imports of a fresh child are not its first case's time: wait for it to be ready
            if self._reply(_START_TIMEOUT_S) != "ready":
                self.stop()
                return {"died": None, "t": 0.0}
            self._ready = True
        _TIME.pack_into(self._clock, 0, 0.0)
        try:
            _send(self.proc.stdin, request)
        except (BrokenPipeError, OSError):
            return self._died()
        fd = self.proc.stdout.fileno()
        t0 = time.monotonic()
        stop_sent = False
        while True:
            ready, _, _ = select.select([fd], [], [], 0.05)
            if ready:
                head = _read_exact(fd, _LEN.size)
                body = _read_exact(fd, _LEN.unpack(head)[0]) if head else None
                if body is None:
                    return self._died()
                return {"row": pickle.loads(body)}
            if not stop_sent and should_stop():
                self.proc.send_signal(signal.SIGTERM)    # the case stops after its current step
                stop_sent = True
            if time.monotonic() - t0 > timeout:
                t = self.time_reached()
                self.stop()
                return {"timeout": t}

    def _died(self) -> dict:
        t = self.time_reached()
        code = self.proc.wait() if self.proc is not None else None
        self.stop()
        return {"died": code, "t": t}

    def stop(self) -> None:
        """Kill the child (if any) and forget it."""
        if self.proc is not None:
            if self.proc.poll() is None:
                self.proc.kill()
            self.proc.wait()
            for f in (self.proc.stdin, self.proc.stdout):
                try:
                    f.close()
                except OSError:
                    pass
            self.proc = None
            self._ready = False
        if self._clock is not None:
            self._clock.close()
            self._clock = None
        if self._clock_path is not None:
            self._clock_path.unlink(missing_ok=True)
            self._clock_path = None


def die_with_parent() -> None:
    """Have the kernel kill this process when its parent dies (Linux; elsewhere a no-op)."""
    try:
        import ctypes
        ctypes.CDLL(None).prctl(1, signal.SIGKILL)    # PR_SET_PDEATHSIG: Linux; elsewhere stdin EOF
    except Exception:  # noqa: BLE001
        pass


def _child(clock_path: str) -> int:
    die_with_parent()
    # the terminal's Ctrl-C goes to the whole group: the parent decides, and sends SIGTERM
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    from cosim import runner
    from cosim.sweeps import worker
    with open(clock_path, "r+b") as f:
        clock = mmap.mmap(f.fileno(), mmap.PAGESIZE)
    signal.signal(signal.SIGTERM, runner.request_stop)
    out = os.fdopen(os.dup(sys.stdout.fileno()), "wb")
    os.dup2(sys.stderr.fileno(), sys.stdout.fileno())    # stray prints must not corrupt the rows
    fd = sys.stdin.fileno()
    _send(out, "ready")
    while True:
        head = _read_exact(fd, _LEN.size)
        if head is None:
            return 0
        req = pickle.loads(_read_exact(fd, _LEN.unpack(head)[0]))
        runner._stop_requested["signal"] = None
        row = worker.run_case_here(req["job"], req["fmus"], req["case"],
                                   on_time=lambda t: _TIME.pack_into(clock, 0, t),
                                   should_stop=runner.stop_requested)
        _send(out, row)


if __name__ == "__main__":
    raise SystemExit(_child(sys.argv[1]))

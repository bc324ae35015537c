"""The status shim of the FMUs (fmu_src/status_shim.c, status_shim3.c): its compile and its
install as each FMU's binary, and what it records of the Python that builds the FMUs.

Called by fmu_src/build.py; not bundled into the FMUs (it runs at build time only).
"""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path
from typing import Optional

ROOT = Path(__file__).resolve().parent.parent
SHIMS = {2: "status_shim.c", 3: "status_shim3.c"}   # the C source of each FMI version's shim
HEADERS = ("python_loader.h", "fmi_strings.h")        # included by both


def libpython() -> Optional[Path]:
    """This interpreter's shared libpython (full path), or None when it was built without
    --enable-shared (then an FMU in a host without Python has to find one by searching)."""
    if not sysconfig.get_config_var("Py_ENABLE_SHARED"):
        return None
    libdir = sysconfig.get_config_var("LIBDIR")
    dirs = [libdir, sysconfig.get_config_var("LIBPL")]
    if libdir and sysconfig.get_config_var("MULTIARCH"):
        dirs.append(os.path.join(libdir, sysconfig.get_config_var("MULTIARCH")))
    names = [sysconfig.get_config_var("INSTSONAME"), sysconfig.get_config_var("LDLIBRARY")]
    for d in filter(None, dirs):
        for n in filter(None, names):
            if (Path(d) / n).is_file():
                return Path(d) / n
    return None


def python_facts() -> dict:
    """What the FMUs record of the Python that builds them: the minor version their code
    is built and tested with, its shared library and its home (sys.base_prefix)."""
    lib = libpython()
    return {"version": f"{sys.version_info[0]}.{sys.version_info[1]}",
            "full_version": sys.version.split()[0],
            "library": str(lib) if lib else "",
            "soname": lib.name if lib else f"libpython{sys.version_info[0]}.{sys.version_info[1]}.so.1.0",
            "home": sys.base_prefix}


def _c_string(text: str) -> str:
    """A C string literal of text (octal escapes for anything but plain printable ASCII)."""
    out = []
    for b in text.encode():
        c = chr(b)
        out.append(c if 32 <= b < 127 and c not in '"\\?' else f"\\{b:03o}")
    return '"' + "".join(out) + '"'


def compile_status_shim(dest: Path, python: Optional[dict] = None, fmi: int = 2) -> Optional[Path]:
    """Compile the status shim of an FMI version (fmu_src/status_shim.c, status_shim3.c) into
    dest (Linux); None, with a warning, without a compiler.

    The building Python's version, library and home (``python``: other values, as
    python_facts() gives them) go in as WMR_PYTHON_VERSION, WMR_LIBPYTHON and
    WMR_PYTHONHOME: what the shim loads in a host without Python.  The FMI 3.0 shim is
    compiled against the FMI 3.0 headers pythonfmu3 ships with its wrapper's sources."""
    if not sys.platform.startswith("linux"):
        return None
    cc = shutil.which(os.environ.get("CC", "cc")) or shutil.which("gcc")
    if cc is None:
        print("warning: no C compiler: the FMUs keep pythonfmu's wrapper, which cannot report "
              "fmi2Error (see fmu_src/status_shim.c) and needs libpython preloaded outside Python",
              file=sys.stderr)
        return None
    py = python_facts() if python is None else python
    if not py["library"]:
        print(f"warning: {sys.executable} has no shared libpython (built without --enable-shared): "
              f"in a host without Python the FMUs will search for {py['soname']}", file=sys.stderr)
    facts = Path(dest) / "wmr_python.h"
    facts.write_text("/* the Python that built the FMUs: written by fmu_src/build.py */\n"
                     f"#define WMR_PYTHON_VERSION {_c_string(py['version'])}\n"
                     f"#define WMR_LIBPYTHON {_c_string(py['library'])}\n"
                     f"#define WMR_PYTHONHOME {_c_string(py['home'])}\n")
    include = []
    if fmi == 3:
        import pythonfmu3   # the caller (fmu_src/build.py) checked it is installed
        headers = Path(pythonfmu3.__file__).parent / "pythonfmu-export" / "src" / "fmi"
        if not (headers / "fmi3Functions.h").is_file():
            print(f"warning: no FMI 3.0 headers in {headers}: the FMI 3.0 FMUs keep pythonfmu3's "
                  "wrapper, which cannot report fmi3Error", file=sys.stderr)
            return None
        include = ["-I", str(headers)]
    out = Path(dest) / f"status_shim{'' if fmi == 2 else fmi}.so"
    subprocess.run([cc, "-shared", "-fPIC", "-O2", "-Wall", "-fvisibility=hidden", "-include", str(facts),
                    *include, "-o", str(out), str(ROOT / "fmu_src" / SHIMS[fmi]), "-ldl",
                    "-lpthread"], check=True)
    return out


def install_shim(fmu: Path, model_id: str, shim: Path, platform: str) -> None:
    """Make the shim the FMU's Linux binary, with the wrapper renamed beside it."""
    lib = f"binaries/{platform}/{model_id}.so"
    tmp = fmu.with_suffix(".tmp")
    with zipfile.ZipFile(fmu) as zin, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == lib:
                zout.writestr(f"binaries/{platform}/{model_id}_pythonfmu.so", data)
            else:
                zout.writestr(item, data)
        zout.write(shim, lib)
    tmp.replace(fmu)

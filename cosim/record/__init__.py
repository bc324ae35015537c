"""Rerun recordings of a run: the robot on the plane and the signals over ``sim_time``.

What a recording holds (``<p>`` = "" for one run, the controller's name in a comparison):

- ``<p>/signals``: every recorded signal of a sample as one field of the struct component
  ``Signals:values`` (field = signal name, float64, SI units; ``e_norm`` = hypot(e_x, e_y),
  ``D1_true_k`` = -lambda x1_k of the plant's true pose and ``xi2_err_k`` = xi2_k - D1_true_k
  are derived here, the last two from the controller's lam and d that the runner hands over). The blueprint's plots pick fields with
  component mappings. One struct per sample shares one time and one row-id column among all
  signals, where an entity per signal group repeated both: the files are smaller, and they
  are written as a few large chunks, which the viewer loads many times faster than the
  hundreds of small ones it got before.
- ``<p>/world``: the drawing of the plane. A static y mirror; ``<p>/world/robot``, a Transform3D
  (the true pose when ``x_true``, ``y_true``, ``theta_true`` exist, else the measured one) with
  the chassis drawn once below it; ``<p>/world/trail``, the path as LineStrips2D segments of
  TRAIL_SEGMENT samples, every sample in them; ``<p>/world/target``, the reference point (once,
  at ``/world/target``, in a comparison); static ``world/reference`` and ``world/grid``. The
  robot and the target move at the end of each trail segment (every 20 ms at a 1 ms step):
  a Transform3D per sample made the viewer's loading several seconds slower for no visible
  difference, and the samples themselves are all in ``<p>/signals``.

The default blueprint opens on an overview (the plane and the plots that tell how a run
went), with the other signals on further tabs. Every series aggregates by min/max, so no peak
and no chattering is averaged away when a pixel covers many samples; every colour keeps a 3:1
contrast on the viewer's light and dark themes.

The package: layout.py (signals, plots, tabs), style.py (colours), blueprint.py, plane.py
(the plane's drawing), writer.py (RunRecorder, write_comparison), reader.py (read_signals,
read_series), rrd_io.py (our .rrd file sink: write errors seen, a cut file repaired) and
safe_io.py (atomic and checked writes of every output file).  Imports nothing of cosim/
but itself: everything else may import it.
"""
import importlib

# Loaded on first use (PEP 562), so that a run that only writes files through safe_io does
# not import rerun and pyarrow.
_WHERE = {
    **dict.fromkeys(("APP_ID", "CHUNK_ROWS", "DERIVED", "GROUPS", "PLOTS", "SHARED", "SIGNALS_COMPONENT",
                     "STEADY_FROM_S", "TIMELINE", "TRAIL_SEGMENT", "Plot", "derivable", "plot_signals",
                     "recorded_fields"),
                    "layout"),
    **dict.fromkeys(("read_series", "read_signals"), "reader"),
    **dict.fromkeys(("FAMILIES", "FAMILY_NAMES", "GREY", "NEUTRAL", "family_of", "robot_geometry"), "style"),
    **dict.fromkeys(("RunRecorder", "open_rrd", "write_comparison"), "writer"),
}
__all__ = sorted(_WHERE)


def __getattr__(name: str):
    if name not in _WHERE:
        raise AttributeError(f"module 'cosim.record' has no attribute {name!r}")
    return getattr(importlib.import_module(f"cosim.record.{_WHERE[name]}"), name)

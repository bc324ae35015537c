"""cosim/screenshot.py: the DevTools-protocol plumbing, and a recording seen in a real browser."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from cosim import record as R
from cosim.report import screenshot as S
from cosim.report import viewer_state as V

sys.path.insert(0, str(Path(__file__).parent))
from test_recording import write_cmp  # noqa: E402


def test_viewer_state_decodes_the_fields_that_tell_loading():
    msg = V._msg
    timeline = msg(1, msg(1, b"sim_time")) + msg(3, V._varint(1 << 3) + V._varint(5) + V._varint(2 << 3)
                                                 + V._varint(40_000_000_000))
    recording = msg(1, b"Recording:wmr_asmc_cosim:cmp") + msg(2, timeline)
    report = msg(1, b"error") + msg(2, b"no such component")
    view = msg(1, b"id") + msg(2, b"TimeSeries") + msg(3, b"torque (N.m)") + msg(6, report)
    loading = msg(1, b"cmp.rrd") + msg(2, "Loading cmp.rrd…".encode())
    state = V.decode_viewer_state(msg(1, b"http://x") + msg(3, recording) + msg(5, view) + msg(7, loading)
                                  + msg(6, b"0.41.0"))
    assert state["recordings"] == [{"store_id": "Recording:wmr_asmc_cosim:cmp",
                                    "timelines": {"sim_time": (5, 40_000_000_000)}, "has_time_range": True}]
    assert state["views"] == [{"class": "TimeSeries", "name": "torque (N.m)",
                               "reports": [{"severity": "error", "summary": "no such component"}]}]
    assert state["loading"] == [{"name": "cmp.rrd", "status": "Loading cmp.rrd…"}]
    assert state["version"] == "0.41.0"
    assert not V.loaded(state)                       # still loading
    state["loading"] = []
    assert V.loaded(state)
    state["recordings"][0]["has_time_range"] = False  # a recording whose data has not arrived
    assert not V.loaded(state)


def test_set_time_request_round_trips():
    f = V._proto_fields(V.set_time_request("sim_time", 40_000_000_000))
    (req,) = f[6]                                      # ViewerControlRequest.set_time_cursor
    r = V._proto_fields(req)
    assert V._proto_fields(r[2][0]) == {1: [b"sim_time"]}
    assert V._proto_fields(r[3][0]) == {1: [40_000_000_000]}
    assert r[4] == [0]                                 # paused
    assert V._proto_fields(V._varint(7 << 3) + V._varint(-3))[7] == [(1 << 64) - 3]   # two's complement
    assert V._signed((1 << 64) - 3) == -3


def test_bad_input_is_reported(tmp_path, capsys):
    assert S.main([str(tmp_path / "missing.rrd"), str(tmp_path / "out.png")]) == 1
    assert "is not a file" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        S.main([str(tmp_path / "x.rrd"), str(tmp_path / "o.png"), "--size", "12"])


@pytest.mark.slow
@pytest.mark.skipif(S.find_chromium() is None, reason="no Chromium (Debian: apt-get install chromium)")
def test_comparison_in_the_web_viewer(tmp_path):
    """What a user sees: the overview of a comparison, not the loading or the welcome screen."""
    from PIL import Image

    rrd, png = tmp_path / "cmp.rrd", tmp_path / "cmp.png"
    # 12 s, past the steady-state plots' 10 s, at 10 ms: the viewer loads and draws a tenth
    write_cmp(rrd, n=1200, h=1e-2)
    res = S.screenshot(rrd, png, size=(1280, 800), timeout=240)
    state = res["state"]
    names = {v["name"] for v in state["views"]}
    assert {"tracking error |e| (m)", "right wheel torque (N.m)"} <= names   # our blueprint, not a default
    assert not [r for v in state["views"] for r in v["reports"] if r["severity"] == "error"]
    img = np.asarray(Image.open(png).convert("RGB")).astype(int)
    assert img.shape == (800, 1280, 3)

    def pixels_near(color, tol=40):
        return int((np.abs(img - np.array(color)).sum(axis=2) < tol).sum())

    # the series are drawn, in both controllers' colours: the loading and welcome screens have
    # neither (a line's core pixels keep its colour; anti-aliased edges are left out by tol)
    assert pixels_near(R.FAMILIES[0][0]) > 1500 and pixels_near(R.FAMILIES[1][0]) > 1500
    assert res["load_s"] < 200

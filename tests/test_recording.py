"""Recording tests: synthetic runs written to .rrd, read back with rerun.chunk.RrdReader."""
from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import rerun as rr
from rerun.chunk import RrdReader

from controller import asmc, dosm
from cosim.recording import GROUPS, RunRecorder, read_series, write_comparison
from plant.wmr import OUTPUT_NAMES

ASMC_NAMES = list(dict.fromkeys([*OUTPUT_NAMES, "tau_R", "tau_L", *asmc.DIAG_NAMES, "x_Z", "y_Z"]))
DOSM_NAMES = list(dict.fromkeys([*OUTPUT_NAMES, "tau_R", "tau_L", *dosm.DIAG_NAMES, "x_Z", "y_Z"]))
RERUN = Path(sys.executable).with_name("rerun")


@pytest.fixture(autouse=True)
def strict_rerun():
    # Rerun only warns on API misuse by default; make misuse fail the test instead.
    old = rr.strict_mode()
    rr.set_strict_mode(True)
    yield
    rr.set_strict_mode(old)


def synthetic_run(names, n=1500, h=1e-3, seed=0):
    """Robot circling a 2 m circle with a decaying lag; other signals noise (SI units)."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * h
    v = rng.normal(size=(n, len(names)))
    col = {k: i for i, k in enumerate(names)}
    th_ref = 0.5 * t
    lag = 0.3 * np.exp(-t)
    v[:, col["x"]], v[:, col["y"]] = 2 * np.cos(th_ref - lag), 2 * np.sin(th_ref - lag)
    v[:, col["theta"]] = th_ref - lag + np.pi / 2
    v[:, col["x_Z"]], v[:, col["y_Z"]] = 2 * np.cos(th_ref), 2 * np.sin(th_ref)
    v[:, col["e_x"]] = v[:, col["x_Z"]] - v[:, col["x"]]
    v[:, col["e_y"]] = v[:, col["y_Z"]] - v[:, col["y"]]
    v[:, col["tau_R"]] = 1.234567890123 * np.sin(7 * t) + 1e-13 * np.arange(n)  # needs float64
    return t, v


def reference():
    s = np.linspace(0, 2 * np.pi, 400)
    return np.column_stack([2 * np.cos(s), 2 * np.sin(s)])


def write(path, names, blocks=(500, 500, 500), **kw):
    t, v = synthetic_run(names, n=sum(blocks))
    with RunRecorder(path, recording_id="test", signal_names=names, reference_xy=reference(),
                     **kw) as rec:
        start = 0
        for b in blocks:
            rec.log_block(t[start:start + b], v[start:start + b])
            start += b
    return t, v


def chunks(path, store=None):
    return RrdReader(str(path)).stream(store=store).to_chunks()


def entity_rows(path):
    """Temporal rows per entity path."""
    rows = {}
    for c in chunks(path):
        if not c.is_static:
            rows[c.entity_path] = rows.get(c.entity_path, 0) + c.num_rows
    return rows


def static_value(path, entity, component):
    for c in chunks(path):
        if c.is_static and c.entity_path == entity:
            batch = c.to_record_batch()
            if component in batch.schema.names:
                return batch.column(component).to_pylist()[0]
    raise KeyError((entity, component))


def blueprint_rows(path):
    """{blueprint entity path: {component: value}} of the file's (only) blueprint store."""
    reader = RrdReader(str(path))
    (bp,) = reader.blueprints()
    out = {}
    for c in reader.stream(store=bp).to_chunks():
        batch = c.to_record_batch()
        out.setdefault(c.entity_path, {}).update(
            {k: batch.column(k).to_pylist()[-1] for k in batch.schema.names if ":" in k})
    return out


def views(path):
    rows = blueprint_rows(path)
    return {p: {"class": r["ViewBlueprint:class_identifier"], "origin": r["ViewBlueprint:space_origin"],
                "query": rows[p + "/ViewContents"]["ViewContents:query"]}
            for p, r in rows.items() if "ViewBlueprint:class_identifier" in r}


def verify(path):
    if not RERUN.exists():
        pytest.skip("rerun CLI not next to the interpreter")
    env = {**os.environ, "CI": "1"}   # no telemetry banner, no writes under $HOME
    res = subprocess.run([str(RERUN), "rrd", "verify", str(path)], env=env, capture_output=True,
                         text=True, timeout=60)
    assert res.returncode == 0, res.stdout + res.stderr


def test_asmc_run_round_trip(tmp_path):
    path = tmp_path / "run.rrd"
    t, v = write(path, ASMC_NAMES, title="ASMC test")
    col = {k: i for i, k in enumerate(ASMC_NAMES)}
    groups = [f"/signals/{g}" for g in GROUPS]
    world = ["/world/robot", "/world/trail", "/world/target"]
    assert entity_rows(path) == {p: 1500 for p in groups + world}
    statics = {c.entity_path for c in chunks(path) if c.is_static}
    assert {"/world/reference", "/world/robot/body", "/world/robot/wheels",
            "/world/robot/heading"} <= statics

    times, tau = read_series(path, "signals/torque")
    np.testing.assert_array_equal(np.round(times * 1e9), np.round(t * 1e9))
    np.testing.assert_array_equal(tau, v[:, [col["tau_R"], col["tau_L"]]])   # bit-exact float64
    _, err = read_series(path, "signals/tracking_error")
    e = v[:, [col["e_x"], col["e_y"]]]
    np.testing.assert_allclose(err, np.column_stack([e, np.hypot(e[:, 0], e[:, 1])]), rtol=0, atol=1e-15)
    _, obs = read_series(path, "signals/observer")
    np.testing.assert_array_equal(obs, v[:, [col[n] for n in ("xi2_1", "D1_1", "xi2_2", "D1_2")]])
    assert static_value(path, "/signals/torque", "SeriesLines:names") == ["tau_R", "tau_L"]
    assert static_value(path, "/signals/wheel_speed", "SeriesLines:names") == ["phi_dot_R", "phi_dot_L"]
    assert static_value(path, "/signals/tracking_error", "SeriesLines:names") == ["e_x", "e_y", "|e|"]
    verify(path)
    RrdReader(str(path)).store()   # needs the footer's manifest


def test_time_is_rounded_to_ns(tmp_path):
    path = tmp_path / "t.rrd"
    names = ["tau_R", "tau_L"]
    t = np.arange(1000) * 0.001 + 0.1   # 0.1 + k*1e-3 is rarely a whole number of ns in float64
    with RunRecorder(path, recording_id="t", signal_names=names) as rec:
        rec.log_block(t, np.ones((1000, 2)))
    ns = np.concatenate([c.to_record_batch().column("sim_time").cast("int64").to_numpy()
                         for c in chunks(path) if c.entity_path == "/signals/torque" and not c.is_static])
    np.testing.assert_array_equal(ns, np.round(t * 1e9).astype(np.int64))


def test_robot_transform_moves_the_drawing(tmp_path):
    path = tmp_path / "robot.rrd"
    t, v = write(path, ASMC_NAMES)
    col = {k: i for i, k in enumerate(ASMC_NAMES)}
    batches = [c.to_record_batch() for c in chunks(path) if c.entity_path == "/world/robot"]
    # One transform per row, each a list of one element.
    tr = np.concatenate([np.array(b.column("Transform3D:translation").to_pylist()) for b in batches])[:, 0]
    q = np.concatenate([np.array(b.column("Transform3D:quaternion").to_pylist()) for b in batches])[:, 0]
    # Vec3D and Quaternion are float32 in rerun.
    np.testing.assert_allclose(tr[:, :2], v[:, [col["x"], col["y"]]], rtol=0, atol=1e-6)
    np.testing.assert_allclose(tr[:, 2], 0.0, atol=0)
    th = v[:, col["theta"]]
    np.testing.assert_allclose(q, np.column_stack([0 * th, 0 * th, np.sin(th / 2), np.cos(th / 2)]),
                               rtol=0, atol=1e-6)
    # The chassis is drawn once in the robot frame; the view's origin is an ancestor of the
    # transformed entity, so the viewer applies the transform to it.
    (plane,) = [w for w in views(path).values() if w["class"] == ["2D"]]
    origin = plane["origin"][0].rstrip("/") + "/"
    assert "/world/robot/".startswith(origin) and origin != "/world/robot/"
    # Spatial2DView draws y down; the world entity mirrors y back to y-up.
    assert static_value(path, "/world", "Transform3D:scale") == [[1.0, -1.0, 1.0]]
    wheels = np.array(static_value(path, "/world/robot/wheels", "Boxes2D:centers"))
    np.testing.assert_allclose(np.abs(wheels[:, 1]), 0.3, atol=1e-7)   # at y = +-b, robot frame


def test_blueprint_layout(tmp_path):
    path = tmp_path / "bp.rrd"
    write(path, ASMC_NAMES, prefix="asmc")
    rows = blueprint_rows(path)
    w = views(path)
    series = sorted(x["origin"][0] for x in w.values() if x["class"] == ["TimeSeries"])
    assert series == sorted(f"/asmc/signals/{g}" for g in GROUPS)
    (plane,) = [x for x in w.values() if x["class"] == ["2D"]]
    assert plane["origin"] == ["/asmc"]
    # Plane left, the stacked series right.
    root = next(r for r in rows.values() if r.get("ContainerBlueprint:container_kind") == [2])
    assert root["ContainerBlueprint:contents"][0].startswith("view/")
    trail = [p for p in rows if p.endswith("/overrides/asmc/world/trail/visualizers")]
    assert len(trail) == 1 and "VisibleTimeRanges:ranges" in rows[trail[0]]
    assert set(entity_rows(path)) == {f"/asmc/signals/{g}" for g in GROUPS} | {
        "/asmc/world/robot", "/asmc/world/trail", "/asmc/world/target"}


def test_dosm_signals_skip_observer_groups(tmp_path):
    path = tmp_path / "dosm.rrd"
    t, v = write(path, DOSM_NAMES)
    rows = entity_rows(path)
    assert "/signals/observer" not in rows and "/signals/tau2" not in rows
    assert rows["/signals/sliding"] == 1500
    assert static_value(path, "/signals/sliding", "SeriesLines:names") == ["s_v_R", "s_v_L"]
    assert static_value(path, "/signals/wheel_speed", "SeriesLines:names") == [
        "phi_dot_R", "phi_dot_L", "phi_dot_R_cmd", "phi_dot_L_cmd"]
    _, ws = read_series(path, "signals/wheel_speed")
    col = {k: i for i, k in enumerate(DOSM_NAMES)}
    np.testing.assert_array_equal(ws[:, 2], v[:, col["phi_dot_R_cmd"]])
    assert not any("/observer" in x["origin"][0] for x in views(path).values())
    verify(path)


def test_only_some_signals(tmp_path):
    path = tmp_path / "few.rrd"
    names = ["x", "y", "tau_L"]   # no theta: no transform, but a trail
    with RunRecorder(path, recording_id="few", signal_names=names, blueprint=False) as rec:
        rec.log_block(np.arange(10) * 0.01, np.arange(30.0).reshape(10, 3))
    assert entity_rows(path) == {"/signals/torque": 10, "/signals/pose": 10, "/world/trail": 10}
    assert RrdReader(str(path)).blueprints() == []
    verify(path)


def test_interrupted_run_leaves_a_valid_file(tmp_path):
    path = tmp_path / "crash.rrd"
    t, v = synthetic_run(ASMC_NAMES, n=1500)
    with pytest.raises(RuntimeError, match="solver blew up"):
        with RunRecorder(path, recording_id="crash", signal_names=ASMC_NAMES) as rec:
            rec.log_block(t[:500], v[:500])
            rec.log_block(t[500:1000], v[500:1000])
            raise RuntimeError("solver blew up")
    verify(path)
    RrdReader(str(path)).store()   # the footer was written
    times, tau = read_series(path, "signals/torque")
    assert len(times) == 1000
    np.testing.assert_array_equal(tau[:, 0], v[:1000, ASMC_NAMES.index("tau_R")])


def test_close_is_idempotent_and_checks_shapes(tmp_path):
    rec = RunRecorder(tmp_path / "c.rrd", recording_id="c", signal_names=["tau_R", "tau_L"])
    with pytest.raises(ValueError):
        rec.log_block(np.zeros(3), np.zeros((3, 3)))
    rec.log_block(np.zeros(0), np.zeros((0, 2)))
    rec.close()
    rec.close()
    with pytest.raises(RuntimeError):
        rec.log_block(np.zeros(1), np.zeros((1, 2)))
    verify(tmp_path / "c.rrd")


def test_callers_stream_is_only_flushed(tmp_path):
    path = tmp_path / "shared.rrd"
    stream = rr.RecordingStream("wmr_asmc_cosim", recording_id="shared")
    stream.save(path)
    with RunRecorder(None, recording_id="shared", signal_names=["tau_R", "tau_L"], rec=stream,
                     prefix="a", blueprint=False) as rec:
        rec.log_block(np.arange(5) * 0.1, np.ones((5, 2)))
    stream.log("after", rr.TextLog("still open"), static=True)   # the stream was not closed
    stream.disconnect()
    assert any(c.entity_path == "/after" for c in chunks(path))
    assert entity_rows(path) == {"/a/signals/torque": 5}


def test_comparison_file(tmp_path):
    path = tmp_path / "cmp.rrd"
    runs = {}
    for name, names in (("asmc", ASMC_NAMES), ("dosm", DOSM_NAMES)):
        t, v = synthetic_run(names, n=1200, seed=len(name) + len(names))
        runs[name] = {"time": t, **{k: v[:, i] for i, k in enumerate(names)}}
    write_comparison(path, recording_id="cmp", runs=runs, reference_xy=reference(), block=500)
    reader = RrdReader(str(path))
    assert len(reader.recordings()) == 1 and len(reader.blueprints()) == 1
    rows = entity_rows(path)
    for p in ("asmc", "dosm"):
        assert rows[f"/{p}/signals/torque"] == 1200 and rows[f"/{p}/world/robot"] == 1200
    assert "/dosm/signals/observer" not in rows and "/asmc/signals/observer" in rows
    _, tau = read_series(path, "dosm/signals/torque")
    np.testing.assert_array_equal(tau[:, 1], runs["dosm"]["tau_L"])
    w = views(path).values()
    (plane,) = [x for x in w if x["class"] == ["2D"]]
    assert plane["origin"] == ["/"]
    assert {"/asmc/world/**", "/dosm/world/**"} <= set(plane["query"])
    (torque,) = [x for x in w if x["class"] == ["TimeSeries"] and "/asmc/signals/torque" in x["query"]]
    assert "/dosm/signals/torque" in torque["query"]
    verify(path)


@pytest.mark.slow
@pytest.mark.skipif(os.environ.get("WMR_VIEWER_TEST") != "1",
                    reason="needs a graphics adapter (e.g. Mesa lavapipe); set WMR_VIEWER_TEST=1")
def test_viewer_moves_the_robot(tmp_path, monkeypatch):
    """A headless viewer resolves world/robot to the logged pose at the time cursor."""
    import socket

    from rerun.experimental import ViewerClient

    path = tmp_path / "viewer.rrd"
    t, v = write(path, ASMC_NAMES)
    col = {k: i for i, k in enumerate(ASMC_NAMES)}
    monkeypatch.setenv("CI", "1")
    monkeypatch.setenv("PATH", f"{RERUN.parent}{os.pathsep}{os.environ['PATH']}")
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    viewer = ViewerClient.spawn(headless=True, port=port, hide_welcome_screen=True)
    try:
        viewer.open(str(path))
        k = 1234
        viewer.set_time("sim_time", duration=np.timedelta64(int(round(t[k] * 1e9)), "ns"),
                        play_state="paused")
        edges = {}
        for _ in range(40):
            graph = viewer.get_transform_graph(include_transforms=True)
            edges = {e["child"]: e for e in graph["edges"] if e["source"].get("kind") == "transform"}
            if "tf#/world/robot" in edges:
                break
            time.sleep(0.25)
        m = np.array(edges["tf#/world/robot"]["source"]["parent_from_child"])
        th = v[k, col["theta"]]
        np.testing.assert_allclose(m[:2, 3], v[k, [col["x"], col["y"]]], atol=1e-6)
        np.testing.assert_allclose(m[:2, :2], [[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]],
                                   atol=1e-6)
        world = np.array(edges["tf#/world"]["source"]["parent_from_child"])
        np.testing.assert_allclose(np.diag(world)[:3], [1, -1, 1])
    finally:
        viewer.quit()

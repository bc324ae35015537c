"""Recording tests: synthetic runs written to .rrd, read back with rerun.chunk.RrdReader."""
from __future__ import annotations

import math
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import rerun as rr
from rerun.chunk import RrdReader

from controller import asmc, dosm
from cosim import record as R
from cosim.record import (FAMILIES, GREY, NEUTRAL, GROUPS, PLOTS, RunRecorder, read_series, read_signals,
                             write_comparison)
from plant.wmr import OUTPUT_NAMES

# the plant's truth outputs are what the lab tests add; the other tests record the rest
LAB = ["tau_applied_R", "tau_applied_L", "x_true", "y_true", "theta_true"]
IDEAL_OUTPUTS = [n for n in OUTPUT_NAMES if n not in LAB]
ASMC_NAMES = list(dict.fromkeys([*IDEAL_OUTPUTS, "tau_R", "tau_L", *asmc.DIAG_NAMES, "x_Z", "y_Z"]))
DOSM_NAMES = list(dict.fromkeys([*IDEAL_OUTPUTS, "tau_R", "tau_L", *dosm.DIAG_NAMES, "x_Z", "y_Z"]))
RERUN = Path(sys.executable).with_name("rerun")
UNITS = {"m", "N.m", "rad/s", "m/s", "m/s2", "rad", "1"}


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
    for true in ("x_true", "y_true", "theta_true"):
        if true in col:   # the truth off the measurement by a known amount
            v[:, col[true]] = v[:, col[true[:-5]]] + 0.05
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


def temporal(path, entity, component):
    """(times in ns, values) of a temporal component, in time order."""
    ns, vals = [], []
    for c in chunks(path):
        if not c.is_static and c.entity_path == entity:
            batch = c.to_record_batch()
            ns += batch.column(R.TIMELINE).cast("int64").to_pylist()
            vals += batch.column(component).to_pylist()
    order = np.argsort(ns, kind="stable")
    return np.array(ns)[order], [vals[i] for i in order]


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
    """{view path: class, name, origin, query, series: [(entity, field, name, colour, policy)]}."""
    rows = blueprint_rows(path)
    out = {}
    for p, r in rows.items():
        if "ViewBlueprint:class_identifier" not in r:
            continue
        series = []
        for q, v in rows.items():
            m = re.fullmatch(re.escape(p) + r"/ViewContents/overrides(/.*)/visualizers/[0-9a-f-]+", q)
            if m and "VisualizerInstruction:component_map" in v:
                (mapping,) = v["VisualizerInstruction:component_map"]
                series.append((m.group(1), mapping["selector"].lstrip("."), v["SeriesLines:names"][0],
                               v["SeriesLines:colors"][0], v["SeriesLines:aggregation_policy"][0]))
        out[p] = {"class": r["ViewBlueprint:class_identifier"][0], "name": r["ViewBlueprint:display_name"][0],
                  "origin": r["ViewBlueprint:space_origin"], "query": rows[p + "/ViewContents"]["ViewContents:query"],
                  "series": sorted(series)}
    return out


def rgba(packed):
    return tuple((packed >> s) & 0xFF for s in (24, 16, 8))


def verify(path):
    if not RERUN.exists():
        pytest.skip("rerun CLI not next to the interpreter")
    env = {**os.environ, "CI": "1"}   # no telemetry banner, no writes under $HOME
    res = subprocess.run([str(RERUN), "rrd", "verify", str(path)], env=env, capture_output=True,
                         text=True, timeout=60)
    assert res.returncode == 0, res.stdout + res.stderr


def rerun_cli(*args):
    if not RERUN.exists():
        pytest.skip("rerun CLI not next to the interpreter")
    return subprocess.run([str(RERUN), *args], env={**os.environ, "CI": "1"}, capture_output=True,
                          text=True, timeout=120)


def test_asmc_run_round_trip(tmp_path):
    path = tmp_path / "run.rrd"
    t, v = write(path, ASMC_NAMES, title="ASMC test")
    col = {k: i for i, k in enumerate(ASMC_NAMES)}
    # one struct entity for every signal, every sample; the drawing once a trail segment
    seg = 1500 // R.TRAIL_SEGMENT
    assert entity_rows(path) == {"/signals": 1500, "/world/robot": seg, "/world/target": seg,
                                 "/world/trail": seg}
    statics = {c.entity_path for c in chunks(path) if c.is_static}
    assert {"/world/reference", "/world/robot/body", "/world/robot/wheels", "/world/robot/heading",
            "/world/robot/label", "/world/grid/lines", "/world/grid/labels"} <= statics

    times, tau = read_series(path, "signals/torque")
    np.testing.assert_array_equal(np.round(times * 1e9), np.round(t * 1e9))
    np.testing.assert_array_equal(tau, v[:, [col["tau_R"], col["tau_L"]]])   # bit-exact float64
    _, err = read_series(path, "signals/tracking_error")
    e = v[:, [col["e_x"], col["e_y"]]]
    np.testing.assert_allclose(err, np.column_stack([e, np.hypot(e[:, 0], e[:, 1])]), rtol=0, atol=1e-15)
    _, obs = read_series(path, "signals/observer")
    np.testing.assert_array_equal(obs, v[:, [col[n] for n in ("xi2_1", "D1_1", "xi2_2", "D1_2")]])
    # no truth, no design constants: no observer error (it would compare xi2 with the
    # controller's own x1)
    assert not {"D1_true_1", "xi2_err_1"} & set(read_signals(path)[1])
    # every signal a plot shows is recorded, nothing else (no x_dot, phi_R...)
    _, cols = read_signals(path)
    assert set(cols) == {s for p in PLOTS.values() for s, _ in p.series
                         if s in R.derivable(ASMC_NAMES)}
    assert "x_dot" not in cols and "phi_R" not in cols
    verify(path)
    RrdReader(str(path)).store()   # needs the footer's manifest


def test_read_errors_name_the_problem(tmp_path):
    path = tmp_path / "run.rrd"
    write(path, ASMC_NAMES, blocks=(10,))
    with pytest.raises(KeyError, match="group"):
        read_series(path, "signals/nonsense")
    with pytest.raises(KeyError, match="s_v_R not recorded"):
        read_signals(path, ["tau_R", "s_v_R"])
    with pytest.raises(KeyError, match="no signals at /dosm/signals"):
        read_signals(path, prefix="dosm")


def test_time_is_rounded_to_ns(tmp_path):
    path = tmp_path / "t.rrd"
    names = ["tau_R", "tau_L"]
    t = np.arange(1000) * 0.001 + 0.1   # 0.1 + k*1e-3 is rarely a whole number of ns in float64
    with RunRecorder(path, recording_id="t", signal_names=names) as rec:
        rec.log_block(t, np.ones((1000, 2)))
    ns, _ = temporal(path, "/signals", R.SIGNALS_COMPONENT)
    np.testing.assert_array_equal(ns, np.round(t * 1e9).astype(np.int64))


def test_robot_transform_moves_the_drawing(tmp_path):
    path = tmp_path / "robot.rrd"
    t, v = write(path, ASMC_NAMES, title="paper-circle / asmc")
    col = {k: i for i, k in enumerate(ASMC_NAMES)}
    ns, tr = temporal(path, "/world/robot", "Transform3D:translation")
    _, q = temporal(path, "/world/robot", "Transform3D:quaternion")
    tr, q = np.array(tr)[:, 0], np.array(q)[:, 0]   # one transform per row, a list of one
    # at the end of each trail segment, so that the robot sits at the end of its trail
    ends = np.arange(R.TRAIL_SEGMENT - 1, len(t), R.TRAIL_SEGMENT)
    np.testing.assert_array_equal(ns, np.round(t[ends] * 1e9).astype(np.int64))
    v = v[ends]
    # Vec3D and Quaternion are float32 in rerun.
    np.testing.assert_allclose(tr[:, :2], v[:, [col["x"], col["y"]]], rtol=0, atol=1e-6)
    np.testing.assert_allclose(tr[:, 2], 0.0, atol=0)
    th = v[:, col["theta"]]
    np.testing.assert_allclose(q, np.column_stack([0 * th, 0 * th, np.sin(th / 2), np.cos(th / 2)]),
                               rtol=0, atol=1e-6)
    # The chassis is drawn once in the robot frame; the view's origin is an ancestor of the
    # transformed entity, so the viewer applies the transform to it.
    (plane,) = [w for w in views(path).values() if w["class"] == "2D"]
    origin = plane["origin"][0].rstrip("/") + "/"
    assert "/world/robot/".startswith(origin) and origin != "/world/robot/"
    # Spatial2DView draws y down; the world entity mirrors y back to y-up.
    assert static_value(path, "/world", "Transform3D:scale") == [[1.0, -1.0, 1.0]]
    wheels = np.array(static_value(path, "/world/robot/wheels", "Boxes2D:centers"))
    np.testing.assert_allclose(np.abs(wheels[:, 1]), 0.3, atol=1e-7)   # at y = +-b, robot frame
    assert static_value(path, "/world/robot/label", "Points2D:labels") == ["ASMC"]   # from the title


def test_trail_is_every_sample_in_segments(tmp_path):
    path = tmp_path / "trail.rrd"
    # blocks of odd sizes and writes every 300 rows: segments cross block and chunk boundaries
    t, v = write(path, ASMC_NAMES, blocks=(333, 7, 500, 660), chunk_rows=300)
    col = {k: i for i, k in enumerate(ASMC_NAMES)}
    ns, strips = temporal(path, "/world/trail", "LineStrips2D:strips")
    strips = [np.array(s[0]) for s in strips]   # one strip per row
    # each segment starts where the previous one ended, so the line is continuous...
    for a, b in zip(strips, strips[1:]):
        np.testing.assert_array_equal(a[-1], b[0])
    pts = np.vstack([strips[0]] + [s[1:] for s in strips[1:]])
    # ...and together they hold every sample, each segment logged at its last sample's time
    np.testing.assert_allclose(pts, v[:, [col["x"], col["y"]]], rtol=0, atol=1e-6)
    ends = np.cumsum([len(strips[0])] + [len(s) - 1 for s in strips[1:]]) - 1
    np.testing.assert_array_equal(ns, np.round(t[ends] * 1e9).astype(np.int64))
    assert max(len(s) for s in strips) <= R.TRAIL_SEGMENT + 1


def test_chunks_follow_chunk_rows(tmp_path):
    path = tmp_path / "c.rrd"
    # a file of its own: every block as it comes (a kill or a full disk loses one block at most)
    write(path, ASMC_NAMES, blocks=(500, 500, 500))
    sizes = [c.num_rows for c in chunks(path) if c.entity_path == "/signals" and not c.is_static]
    assert sizes == [500, 500, 500]
    path2 = tmp_path / "c2.rrd"
    write(path2, ASMC_NAMES, blocks=(500, 500, 500), chunk_rows=1 << 16)   # as a comparison: buffered
    sizes = [c.num_rows for c in chunks(path2) if c.entity_path == "/signals" and not c.is_static]
    assert sizes == [1500]
    np.testing.assert_array_equal(read_signals(path, ["tau_R"])[1]["tau_R"], read_signals(path2, ["tau_R"])[1]["tau_R"])


TRUTH = LAB   # with the ASMC diagnostics x_P, y_P: what D1_true needs
DESIGN = {"lam": 10.0, "d": 0.1}


def test_the_observer_is_judged_against_the_truth(tmp_path):
    """D1 = -lambda x1 of the true pose: equal to the controller's own D1 where the P it used is
    the true P, and off by lambda times the P it got wrong (eq (12), notes item 12)."""
    names = ASMC_NAMES + TRUTH
    t, v = synthetic_run(names, n=400)
    col = {k: i for i, k in enumerate(names)}
    lam, d = DESIGN["lam"], DESIGN["d"]
    th = v[:, col["theta_true"]]
    p_true = (v[:, col["x_true"]] + d * np.cos(th), v[:, col["y_true"]] + d * np.sin(th))
    wrong = (0.02, -0.03)   # the controller's P this far from the true P (m)
    for k, axis in ((0, "x"), (1, "y")):
        v[:, col[f"{axis}_P"]] = p_true[k] + wrong[k]
        v[:, col[f"D1_{k + 1}"]] = -lam * v[:, col[f"e_P_{axis}"]]
    path = tmp_path / "truth.rrd"
    with RunRecorder(path, recording_id="t", signal_names=names, constants=DESIGN) as rec:
        rec.log_block(t, v)
    _, got = read_signals(path, ["D1_true_1", "D1_true_2", "xi2_err_1", "xi2_err_2"])
    for k in (0, 1):
        # x1 true = x1 + p_P (used) - p_P (true) = x1 + wrong: D1 true = D1 - lambda wrong
        np.testing.assert_allclose(got[f"D1_true_{k + 1}"], v[:, col[f"D1_{k + 1}"]] - lam * wrong[k],
                                   rtol=0, atol=1e-12)
        np.testing.assert_allclose(got[f"xi2_err_{k + 1}"], v[:, col[f"xi2_{k + 1}"]] - got[f"D1_true_{k + 1}"],
                                   rtol=0, atol=1e-15)
    _, truth = read_series(path, "signals/observer_truth")
    assert truth.shape == (400, 2)


def test_blueprint_layout(tmp_path):
    path = tmp_path / "bp.rrd"
    write(path, ASMC_NAMES + TRUTH, prefix="asmc", title="paper-circle / asmc", constants=DESIGN)
    rows = blueprint_rows(path)
    w = views(path)
    recorded = set(read_signals(path, prefix="asmc")[1])
    # tabs, the overview first: the plane beside a grid of plots
    (tabs,) = [r for r in rows.values() if r.get("ContainerBlueprint:container_kind") == [1]]
    names = [rows["/" + c]["ContainerBlueprint:display_name"][0] for c in tabs["ContainerBlueprint:contents"]]
    assert names == ["overview", "tracking", "torques and wheels", "controller"]
    overview = rows["/" + tabs["ContainerBlueprint:contents"][0]]
    first, grid = ("/" + c for c in overview["ContainerBlueprint:contents"])
    assert w[first]["class"] == "2D" and w[first]["origin"] == ["/asmc"]
    plots = [w["/" + p]["name"] for p in rows[grid]["ContainerBlueprint:contents"]]
    assert plots == ["tracking error, reference - M (m)", "tracking error, reference - M, t >= 10 s (m)",
                     "wheel torque (N.m)", "observer: disturbance D1 = -lambda x1 and estimate xi2 (m/s)",
                     "observer estimation error xi2 - D1, D1 from the plant's true pose (m/s)",
                     "wheel speed (rad/s)"]
    for x in w.values():
        if x["class"] != "TimeSeries":
            continue
        # a name in words ending in a unit; one quantity, i.e. the series of one plot, per view
        unit = x["name"].rsplit("(", 1)[1].rstrip(")")
        assert unit in UNITS, x["name"]
        fields = {s[1] for s in x["series"]}
        assert any(fields <= {f for f, _ in p.series} for p in PLOTS.values()), x["name"]
        assert fields <= recorded and x["series"]
        # min/max aggregation on every series, so that no peak is averaged away
        assert {s[4] for s in x["series"]} == {5}
        assert len({s[2] for s in x["series"]}) == len(x["series"])   # distinct legend entries
    steady = [p for p, x in w.items() if "t >= 10 s" in x["name"]]
    assert steady
    for p in steady:   # the steady-state plots show t >= STEADY_FROM_S only
        (rng,) = rows[p + "/VisibleTimeRanges"]["VisibleTimeRanges:ranges"]
        assert rng["timeline"] == R.TIMELINE and rng["range"]["start"] == int(R.STEADY_FROM_S * 1e9)
    trail = [p for p in rows if p.endswith("/overrides/asmc/world/trail/visualizers")]
    assert len(trail) == 1 and "VisibleTimeRanges:ranges" in rows[trail[0]]


def test_colours_are_legible_on_light_and_dark(tmp_path):
    def lum(rgb):
        c = [(x / 255) / 12.92 if x / 255 <= 0.04045 else ((x / 255 + 0.055) / 1.055) ** 2.4 for x in rgb]
        return 0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2]

    def contrast(a, b):
        hi, lo = sorted((lum(a), lum(b)), reverse=True)
        return (hi + 0.05) / (lo + 0.05)

    backgrounds = ((255, 255, 255), (13, 16, 17))   # the viewer's light and dark themes
    for color in [c for fam in FAMILIES for c in fam] + [GREY, *NEUTRAL]:
        for bg in backgrounds:
            assert contrast(color, bg) >= 3.0, (color, bg)   # WCAG's minimum for graphics
    # no colour is in two families or both in a family and among the neutral ones
    # and no colour is near another family's or a neutral one: four controllers stay apart
    # (RGB distance; the nearest pair, ochre and olive, is 63 apart)
    groups = [*FAMILIES, NEUTRAL]
    for i, j in [(i, j) for i in range(len(groups)) for j in range(i + 1, len(groups))]:
        for a in groups[i]:
            for b in groups[j]:
                assert math.dist(a, b) >= 55.0, (a, b)
    # and the recordings use those colours only
    path = tmp_path / "cmp.rrd"
    write_cmp(path)
    used = {rgba(s[3]) for x in views(path).values() for s in x["series"]}
    assert used <= {c for fam in FAMILIES for c in fam} | {GREY, *NEUTRAL}


def write_cmp(path, n=1200, lab=False, h=1e-3, **kw):
    runs = {}
    for name, names in (("asmc", ASMC_NAMES), ("dosm", DOSM_NAMES)):
        names = names + LAB if lab else names
        t, v = synthetic_run(names, n=n, h=h, seed=len(name) + len(names))
        runs[name] = {"time": t, **{k: v[:, i] for i, k in enumerate(names)}}
    write_comparison(path, recording_id="cmp", runs=runs, reference_xy=reference(), **kw)
    return runs


def test_comparison_file(tmp_path):
    path = tmp_path / "cmp.rrd"
    runs = write_cmp(path, block=500)
    reader = RrdReader(str(path))
    assert len(reader.recordings()) == 1 and len(reader.blueprints()) == 1
    rows = entity_rows(path)
    for p in ("asmc", "dosm"):
        assert rows[f"/{p}/signals"] == 1200 and rows[f"/{p}/world/robot"] == 1200 // R.TRAIL_SEGMENT
        assert f"/{p}/world/target" not in rows
    assert rows["/world/target"] == 1200 // R.TRAIL_SEGMENT   # the reference point, the same for both: once
    _, tau = read_series(path, "dosm/signals/torque")
    np.testing.assert_array_equal(tau[:, 1], runs["dosm"]["tau_L"])
    _, dosm_cols = read_signals(path, prefix="dosm")
    assert "xi2_1" not in dosm_cols and "s_v_R" in dosm_cols
    w = views(path).values()
    (plane,) = [x for x in w if x["class"] == "2D"]
    assert plane["origin"] == ["/"]
    assert {"/asmc/world/**", "/dosm/world/**", "/world/**"} <= set(plane["query"])
    assert "ASMC blue" in plane["name"] and "DOSM orange" in plane["name"]
    assert static_value(path, "/dosm/world/robot/label", "Points2D:labels") == ["DOSM"]
    # every view of both: each run's series, labelled with the controller, in its colour family
    (torques,) = [x for x in w if x["name"] == "right wheel torque (N.m)"]   # on its tab
    assert [(e, f, n, rgba(c)) for e, f, n, c, _ in torques["series"]] == [
        ("/asmc/signals", "tau_R", "ASMC commanded", FAMILIES[0][0]),
        ("/dosm/signals", "tau_R", "DOSM commanded", FAMILIES[1][0])]
    # on the overview each controller's torque has a view of its own, on its own scale, so that
    # a chattering band never covers a smooth torque
    for name, prefix, fam in (("ASMC", "/asmc/signals", 0), ("DOSM", "/dosm/signals", 1)):
        (own,) = [x for x in w if x["name"] == f"{name}: wheel torque (N.m)"]
        assert {e for e, *_ in own["series"]} == {prefix}
        colours = {f: rgba(c) for _, f, _, c, _ in own["series"]}
        assert (colours["tau_R"], colours["tau_L"]) == (FAMILIES[fam][0], FAMILIES[fam][1])
    # the steady-state error of both on one log10 axis, readable at 1 cm and at 20 cm at once
    (steady,) = [x for x in w if x["name"].startswith("tracking error, log10 |e|, t >= 10 s")]
    assert {e for e, *_ in steady["series"]} == {"/asmc/signals", "/dosm/signals"}
    _, cols = read_signals(path, prefix="dosm")
    np.testing.assert_allclose(cols["e_log10"], np.log10(np.maximum(np.hypot(runs["dosm"]["e_x"],
                                                                              runs["dosm"]["e_y"]), 1e-9)),
                               rtol=0, atol=1e-12)
    # the reference point is the same in both runs: plotted once, grey; the slips differ here
    (px,) = [x for x in w if x["name"] == "position x of M (m)"]
    assert [(e, f, n, rgba(c)) for e, f, n, c, _ in px["series"] if f == "x_Z"] == [
        ("/asmc/signals", "x_Z", "reference", GREY)]
    (slip,) = [x for x in w if x["name"] == "slip velocity (m/s)"]
    assert {s[0] for s in slip["series"]} == {"/asmc/signals", "/dosm/signals"}
    (sliding,) = [x for x in w if x["name"].startswith("DOSM wheel-speed sliding")]
    assert {s[0] for s in sliding["series"]} == {"/dosm/signals"}   # not mixed with the ASMC's s
    verify(path)


def test_shared_disturbance_is_plotted_once(tmp_path):
    path = tmp_path / "cmp.rrd"
    runs = {}
    for name, names in (("asmc", ASMC_NAMES), ("dosm", DOSM_NAMES)):
        t, v = synthetic_run(names, n=600, seed=len(names))
        runs[name] = {"time": t, **{k: v[:, i] for i, k in enumerate(names)}}
    runs["dosm"]["tau_d_R"] = runs["asmc"]["tau_d_R"].copy()   # the prescribed disturbance (27)
    runs["dosm"]["tau_d_L"] = runs["asmc"]["tau_d_L"].copy()
    write_comparison(path, recording_id="cmp", runs=runs, reference_xy=reference())
    (dist,) = [x for x in views(path).values() if x["name"] == "input torque disturbance tau_d (N.m)"]
    assert [(e, n) for e, _, n, _, _ in dist["series"]] == [("/asmc/signals", "left (both)"),
                                                           ("/asmc/signals", "right (both)")]
    _, d = read_series(path, "dosm/signals/disturbance")   # the data of every run is still there
    np.testing.assert_array_equal(d[:, 0], runs["dosm"]["tau_d_R"])


def test_lab_signals_beside_their_counterparts(tmp_path):
    path = tmp_path / "lab.rrd"
    names = ASMC_NAMES + LAB
    t, v = write(path, names)
    col = {k: i for i, k in enumerate(names)}
    _, torque = read_series(path, "signals/torque")
    np.testing.assert_array_equal(torque[:, 2:], v[:, [col["tau_applied_R"], col["tau_applied_L"]]])
    w = {x["name"]: x for x in views(path).values()}
    assert {s[2] for s in w["wheel torque (N.m)"]["series"]} == {
        "left", "left, applied", "right", "right, applied"}
    assert {s[1] for s in w["position x of M (m)"]["series"]} == {"x", "x_true", "x_Z"}
    assert {s[1] for s in w["heading theta, unwrapped (rad)"]["series"]} == {"theta", "theta_true"}
    # the plane shows where the robot truly is
    _, tr = temporal(path, "/world/robot", "Transform3D:translation")
    ends = np.arange(R.TRAIL_SEGMENT - 1, len(t), R.TRAIL_SEGMENT)
    np.testing.assert_allclose(np.array(tr)[:, 0, :2], v[ends][:, [col["x_true"], col["y_true"]]], atol=1e-6)
    _, strips = temporal(path, "/world/trail", "LineStrips2D:strips")
    np.testing.assert_allclose(strips[0][0][0], v[0, [col["x_true"], col["y_true"]]], atol=1e-6)
    # without them, no such series
    path2 = tmp_path / "plain.rrd"
    write(path2, ASMC_NAMES)
    w2 = {x["name"]: x for x in views(path2).values()}
    assert {s[2] for s in w2["wheel torque (N.m)"]["series"]} == {"left", "right"}


def test_dosm_signals_skip_observer_plots(tmp_path):
    path = tmp_path / "dosm.rrd"
    t, v = write(path, DOSM_NAMES, title="paper-circle / dosm")
    _, cols = read_signals(path)
    assert not {"xi2_1", "D1_1", "tau2_1", "s_1", "xi2_err_1"} & set(cols)
    _, ws = read_series(path, "signals/wheel_speed")
    col = {k: i for i, k in enumerate(DOSM_NAMES)}
    np.testing.assert_array_equal(ws[:, 2], v[:, col["phi_dot_R_cmd"]])
    _, sv = read_series(path, "signals/wheel_sliding")
    np.testing.assert_array_equal(sv, v[:, [col["s_v_R"], col["s_v_L"]]])
    names = {x["name"] for x in views(path).values()}
    assert not any("observer" in n for n in names)
    assert "DOSM wheel-speed sliding variable s_v (rad/s)" in names
    # DOSM in its own colour family, as in the comparison
    (plane,) = [x for x in views(path).values() if x["class"] == "2D"]
    assert "DOSM orange" in plane["name"]
    verify(path)


def test_only_some_signals(tmp_path):
    path = tmp_path / "few.rrd"
    names = ["x", "y", "tau_L"]   # no theta: no transform, but a trail
    with RunRecorder(path, recording_id="few", signal_names=names, blueprint=False) as rec:
        rec.log_block(np.arange(10) * 0.01, np.arange(30.0).reshape(10, 3))
    assert entity_rows(path) == {"/signals": 10, "/world/trail": 1}   # one segment of 10 samples
    assert list(read_signals(path)[1]) == ["tau_L", "x", "y"]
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
    assert entity_rows(path) == {"/a/signals": 5}


_PAPER_SIZED = """
import sys
sys.path.insert(0, {tests!r})
from pathlib import Path
import numpy as np
from cosim.record import read_series
from test_recording import write_cmp
runs = write_cmp(Path({path!r}), n=40001, lab=True)
_, tau = read_series({path!r}, "asmc/signals/torque")
np.testing.assert_array_equal(tau[:, 3], runs["asmc"]["tau_applied_L"])   # every sample, bit for bit
"""


@pytest.mark.slow
def test_paper_sized_comparison_is_small_optimized_and_deterministic(tmp_path):
    """40 s at 1 ms of both controllers with the lab signals: within the 29 MB the old layout
    took without them, few chunks, no warning from `rerun rrd stats`, equal files for equal runs.
    Noise is the worst case for compression: the real runs come out smaller. (Written in child
    processes: the test process stays small for the memory test of tests/test_reliability.py.)"""
    a, b = tmp_path / "a.rrd", tmp_path / "b.rrd"
    for p in (a, b):
        code = _PAPER_SIZED.format(tests=str(Path(__file__).parent), path=str(p))
        proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
        assert proc.returncode == 0, proc.stderr
    assert a.stat().st_size <= 29_159_627
    stats = rerun_cli("rrd", "stats", str(a))
    assert stats.returncode == 0 and "unoptimized" not in stats.stdout + stats.stderr, stats.stdout[-600:]
    # signals, robot and trail of each run, and the target: one chunk each
    assert re.search(r"num_chunks = (\d+)", stats.stdout) and "sim_time: 7" in stats.stdout, stats.stdout[:1500]
    cmp = rerun_cli("rrd", "compare", str(a), str(b))
    assert cmp.returncode == 0, cmp.stdout[-600:] + cmp.stderr[-600:]


def test_grid_covers_the_reference_and_the_path(tmp_path):
    path = tmp_path / "g.rrd"
    write(path, ASMC_NAMES)
    lines = static_value(path, "/world/grid/lines", "LineStrips2D:strips")
    pts = np.array([p for s in lines for p in s])
    assert pts[:, 0].min() <= -2.5 and pts[:, 0].max() >= 2.5   # the 2 m circle, with a margin
    xs = sorted({round(s[0][0], 6) for s in lines if s[0][0] == s[1][0]})
    assert np.allclose(np.diff(xs), 1.0)   # lines 1 m apart, as the view's name says
    labels = static_value(path, "/world/grid/labels", "Points2D:labels")
    assert "x (m)" in labels and "y (m)" in labels and "0" in labels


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
        k = 1239   # the end of a trail segment, where the robot's pose is logged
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


def test_a_tyre_plant_s_slip_and_grip_use_are_plotted(tmp_path):
    tyre = ["slip_ratio_R", "slip_ratio_L", "grip_use_R", "grip_use_L"]
    path = tmp_path / "tyre.rrd"
    t, v = write(path, ASMC_NAMES + TRUTH + tyre, blocks=(300,), constants=DESIGN)
    _, got = read_series(path, "signals/tyre")
    np.testing.assert_array_equal(got, v[:, -4:])
    names = {x["name"] for x in views(path).values()}
    assert {"tyre longitudinal slip ratio (1)", "tyre grip use, |F| / (mu N) (1)"} <= names
    # a rolling plant has no tyre outputs: no empty tyre views
    path2 = tmp_path / "rolling.rrd"
    write(path2, ASMC_NAMES, blocks=(300,))
    assert "tyre longitudinal slip ratio (1)" not in {x["name"] for x in views(path2).values()}

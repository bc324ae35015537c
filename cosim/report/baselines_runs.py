"""The runs of docs/baselines.md: every controller variant on every case the document reports.

A job is one FMU run (``run_one``, as ``python cosim/run.py`` runs it) named by a key string;
its row is the run's metrics plus what the job was (kind, variant, level, sample). Rows are
cached in ``<out>/rows.json`` as they finish, so an interrupted report resumes.
"""
from __future__ import annotations

import json
import math
from concurrent.futures import ProcessPoolExecutor, as_completed
from copy import deepcopy
from pathlib import Path
from typing import Callable, Dict, List, Optional, Sequence, Tuple

from controller.asmc_lab import ESTIMATOR_FIELDS, lab_set
from cosim import scenarios as scn
from cosim.report import lab_report

ROOT = Path(__file__).resolve().parents[2]
STUDIES = ROOT / "cosim" / "studies"
STEP = 1e-3
ERR, RIPPLE = "max_error_after_10s_m", "torque_ripple_rms_after_4s_Nm"
SCENARIOS = ("paper-circle", "paper-trifolium", "lab-circle", "lab-trifolium")
SHORT_S = 20.0            # stop time of the conditions, the figures, the studies (err10 over 10-20 s)
TUNE_SEEDS = (2, 3)       # the tuning studies' noise seeds; seed 1 is the reported one
NOISE_LEVELS = (1.0, 1.5, 2.0, 3.0)          # x the lab's sensor noise (lab_report.NOISE)
SLIP_LEVELS = (0.0, 0.5, 1.0, 1.5, 2.0)      # x the paper's slips (28)
SLIP = ("slip_amp_R", "slip_amp_L", "eta_dot_slip")
MISMATCH_SAMPLES = 2      # of the mismatch-slip study's 6 mass/inertia draws (budget: its first 2)

# The ASMC's estimator set as docs/estimator.md recommends it, from its one source (AsmcLabParams'
# defaults, controller/asmc_lab.py; benchmarks/estimator_targets.py takes the same). It replaces the
# [asmc] table.
ESTIMATOR_SET = lab_set(ESTIMATOR_FIELDS)
# Each controller's best fair-tuning draw (cosim/studies/fair-<name>.toml, scored by
# benchmarks/tune_baselines.py), rounded to 2 digits, where it beat the current set; DOSM's goes
# in the tables whatever (issue 23: the tuned DOSM beside the paper's gains).
ASMC_LAB_TUNED = {"lam": 4.5, "k1": 2.6, "k2": 2.7, "a1": 60.0, "a2": 310.0}           # draw 21
ASMC_EST_TUNED = {"lam": 7.3, "k1": 18.0, "k2": 13.0, "q_dist": 0.0076}                  # draw 14
DOSM_TUNED = {"k_x": 1.2, "k_y": 6.6, "k_th": 3.1, "K_v": 40.0, "K_s": 2.5}            # draw 0 of 24
CTPID_TUNED = {"omega_n": 5.0, "zeta": 0.21, "omega_i": 1.6}                            # draw 3
KANAYAMA_TUNED = {"k_x": 8.1, "k_y": 39.0, "k_th": 6.0, "K_p": 10.0, "K_i": 22.0}        # draw 12

# (label, controller, its table, gains over it): table False = the defaults (for the ASMC the
# paper's law), True = the scenario's [<controller>] table, "lab" = lab-circle's [asmc] table read
# now, a dict = these values instead of the table; the gains (a dict or None) are set over it.
# tau_max goes to 0 where the plant has no torque limit.
VARIANTS: Tuple[Tuple[str, str, object, Optional[dict]], ...] = (
    ("ASMC (paper)", "asmc", False, None),
    ("ASMC (lab set)", "asmc", "lab", None),
    ("ASMC (lab set, tuned)", "asmc", "lab", ASMC_LAB_TUNED),
    ("ASMC (estimator set)", "asmc", ESTIMATOR_SET, None),
    ("ASMC (estimator set, tuned)", "asmc", ESTIMATOR_SET, ASMC_EST_TUNED),
    ("DOSM (paper)", "dosm", True, None),
    ("DOSM (tuned)", "dosm", True, DOSM_TUNED),
    ("CT-PID", "ctpid", True, None),
    ("CT-PID (tuned)", "ctpid", True, CTPID_TUNED),
    ("Kanayama-PI", "kanayama", True, None),
    ("Kanayama-PI (tuned)", "kanayama", True, KANAYAMA_TUNED),
)
LABELS = tuple(v[0] for v in VARIANTS)
# the paper's ASMC saturates its 20 N.m all the time under lab conditions (docs/lab-conditions.md):
# the lab figures and studies leave it out
LAB_LABELS = LABELS[1:]
# variant -> its fair-tuning study (cosim/studies/<name>.toml)
TUNING = {"ASMC (lab set)": "fair-asmc-lab", "ASMC (estimator set)": "fair-asmc-estimator",
          "DOSM (paper)": "fair-dosm", "CT-PID": "fair-ctpid", "Kanayama-PI": "fair-kanayama"}
TUNED = {"ASMC (lab set)": "ASMC (lab set, tuned)", "ASMC (estimator set)": "ASMC (estimator set, tuned)",
         "DOSM (paper)": "DOSM (tuned)", "CT-PID": "CT-PID (tuned)", "Kanayama-PI": "Kanayama-PI (tuned)"}
# each lab condition alone, and ideal at 1 ms for reference ("all" is the lab-circle table;
# the 2 and 10 ms loops are in docs/lab-conditions.md for the ASMC and DOSM)
CONDITIONS = tuple(c for c in lab_report.CONDITIONS if c[2] is not None and c[1] in (0.001, 0.005))


def variant(label: str) -> Tuple[str, str, object, Optional[dict]]:
    return VARIANTS[LABELS.index(label)]


def apply_variant(sc: scn.Scenario, label: str) -> Tuple[scn.Scenario, str]:
    """(a copy of ``sc`` with the variant's controller table, the controller's name)."""
    _, ctrl, table, gains = variant(label)
    sc = deepcopy(sc)
    if table is False:
        sc.per_controller.pop(ctrl, None)
    elif table == "lab":
        sc.per_controller[ctrl] = dict(scn.load("lab-circle").per_controller.get("asmc", {}))
    elif isinstance(table, dict):
        sc.per_controller[ctrl] = dict(table)
    if gains:
        sc.per_controller[ctrl] = {**sc.per_controller.get(ctrl, {}), **gains}
    if not sc.plant.get("tau_limit"):
        for values in sc.per_controller.values():    # no motor limit: none in the laws either
            if "tau_max" in values:
                values["tau_max"] = 0.0
    return sc, ctrl


def _study_plants(name: str, samples: Optional[int] = None) -> List[Tuple[int, int, dict]]:
    """(point, sample, plant parameters) of a study's cases, once per parameter point."""
    from cosim.sweeps.study import load_study
    study = load_study(STUDIES / f"{name}.toml")
    first = study.cases[0]["controller"]
    return [(c["point"], c["sample"], c["plant"]) for c in study.cases
            if c["controller"] == first and (samples is None or c["sample"] < samples)]


def jobs() -> Dict[str, dict]:
    """key -> job: the base scenario name, the plant changes, the stop time, the row's labels."""
    out: Dict[str, dict] = {}

    def add(kind, label, base, stop=None, plant=None, period=None, **tags):
        key = "|".join([kind, base, label] + [f"{k}={v}" for k, v in tags.items()])
        out[key] = dict(kind=kind, variant=label, base=base, stop=stop, plant=plant or {}, period=period,
                        tags=dict(tags, base=base))

    for label in LABELS:
        for name in SCENARIOS:
            add("case", label, name)
        for cond in CONDITIONS:
            add("condition", label, "lab-circle", SHORT_S, condition=cond[0])
    for label in LAB_LABELS:
        for seed in TUNE_SEEDS:
            add("tune_seed", label, "lab-circle", SHORT_S, {"noise_seed": seed}, seed=seed)
        lab = scn.load("lab-circle").plant
        for lv in NOISE_LEVELS:
            add("noise", label, "lab-circle", SHORT_S, {k: lv * lab[k] for k in lab_report.NOISE}, level=lv)
        nominal = scn.load("lab-circle").plant
        for lv in SLIP_LEVELS:
            if lv != 1.0:          # 1x is the noise figure's 1x run
                add("slip", label, "lab-circle", SHORT_S, {k: lv * nominal.get(k, _default(k)) for k in SLIP},
                    level=lv)
        for point, sample, plant in _study_plants("lab-starts"):
            add("starts", label, "lab-circle", SHORT_S, plant, sample=sample)
    for label in LABELS:
        for point, sample, plant in _study_plants("mismatch-slip", MISMATCH_SAMPLES):
            level = plant["slip_amp_R"] / _default("slip_amp_R")
            add("mismatch", label, "paper-circle", SHORT_S, plant, level=round(level, 6), sample=sample)
    return out


def _default(name: str) -> float:
    from plant.wmr import PlantParams
    return float(getattr(PlantParams(), name))


def scenario_of(job: dict) -> Tuple[scn.Scenario, str]:
    """The job's scenario (its plant changes and the variant's controller table) and controller."""
    if job["kind"] == "condition":
        cond = next(c for c in CONDITIONS if c[0] == job["tags"]["condition"])
        sc = lab_report.scenario_for(job["base"], cond, True, variant(job["variant"])[1])
    else:
        sc = deepcopy(scn.load(job["base"]))
    sc.plant.update(job["plant"])
    if job["period"] is not None:
        sc.controller_period = job["period"]
    return apply_variant(sc, job["variant"])


_MASTERS: Dict[tuple, object] = {}     # per process: the FMUs loaded once, reset between runs


def run_job(key: str, job: dict, fmu_dir: str) -> Dict:
    from cosim.engine.runner import run_one
    sc, ctrl = scenario_of(job)
    stop = job["stop"] or sc.stop_time
    res = run_one(sc, ctrl, step=STEP, stop_time=stop, fmu_dir=Path(fmu_dir), out_dir=None, masters=_MASTERS)
    row = res.as_json()
    row.update(job["tags"], job=key, kind=job["kind"], variant=job["variant"],
               controller_period_s=sc.controller_period or STEP)
    return row


def run_all(fmu_dir: Path, n_jobs: int, cache: Optional[Path] = None,
            only: Optional[Callable[[str], bool]] = None, say: Callable[[str], None] = print) -> List[Dict]:
    """Every job's row; those in ``cache`` (rows.json) are not run again, new ones are added to it."""
    from cosim.record.safe_io import write_atomic
    todo = jobs()
    done: Dict[str, Dict] = {}
    if cache is not None and cache.is_file():
        done = {r["job"]: r for r in json.loads(cache.read_text()) if r["job"] in todo}
    keys = [k for k in todo if k not in done and (only is None or only(k))]
    say(f"{len(done)} runs cached, {len(keys)} to run")

    def keep(row):
        done[row["job"]] = row
        if cache is not None and (len(done) % 10 == 0 or len(done) == len(todo)):
            write_atomic(cache, json.dumps(list(done.values()), indent=1) + "\n")

    if n_jobs > 1 and keys:
        import multiprocessing
        with ProcessPoolExecutor(n_jobs, mp_context=multiprocessing.get_context("fork")) as pool:
            futs = [pool.submit(run_job, k, todo[k], str(fmu_dir)) for k in keys]
            for i, f in enumerate(as_completed(futs)):
                keep(f.result())
                if i % 25 == 24:
                    say(f"{i + 1} of {len(keys)} runs done")
    else:
        for i, k in enumerate(keys):
            keep(run_job(k, todo[k], str(fmu_dir)))
            if i % 25 == 24:
                say(f"{i + 1} of {len(keys)} runs done")
    if cache is not None:
        write_atomic(cache, json.dumps(list(done.values()), indent=1) + "\n")
    return [done[k] for k in todo if k in done]


def score(err: Optional[float], ripple: Optional[float]) -> float:
    """J = err10 / 1 cm + ripple / 1 N.m, the tuning score (inf for a failed run)."""
    if err is None or ripple is None or not (math.isfinite(err) and math.isfinite(ripple)):
        return math.inf
    return err / 0.01 + ripple / 1.0


def select(rows: Sequence[Dict], **tags) -> List[Dict]:
    return [r for r in rows if all(r.get(k) == v for k, v in tags.items())]


def tune_score(rows: Sequence[Dict], label: str) -> Dict:
    """err10, ripple and J of a variant on the tuning seeds (means over them; J inf if a run failed)."""
    mine = select(rows, kind="tune_seed", variant=label)
    if len(mine) != len(TUNE_SEEDS) or any(r["status"] != "ok" or r.get(ERR) is None for r in mine):
        return dict(err=math.nan, ripple=math.nan, J=math.inf)
    errs, rips = [r[ERR] for r in mine], [r[RIPPLE] for r in mine]
    return dict(err=sum(errs) / len(mine), ripple=sum(rips) / len(mine),
                J=sum(score(e, q) for e, q in zip(errs, rips)) / len(mine))


def choice(rows: Sequence[Dict], controller: str) -> Optional[str]:
    """The controller's variant with the lowest J on the tuning seeds: its gains as the fair procedure
    picks them, never on the reported seed (the paper's ASMC is not a candidate: it is not tuned)."""
    cands = [(tune_score(rows, v)["J"], i, v) for i, (v, c, _, _) in enumerate(VARIANTS)
             if c == controller and v in LAB_LABELS]
    cands = [c for c in cands if math.isfinite(c[0])]
    return min(cands)[2] if cands else None

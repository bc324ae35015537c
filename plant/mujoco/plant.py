"""The MuJoCo plant: an MJCF robot on a floor with friction, sampled as plant/wmr.py's Plant.

Same inputs (tau_R, tau_L, N.m) and outputs (plant/wmr.py OUTPUT_NAMES, then the tyres'
slip ratios and grip use), same sensor model (plant/sensors.py), same methods (reset, step,
outputs, get_state, set_state), so the closed loops, the FMU and the recordings take either.
What differs is the physics: contact friction under each tyre instead of the rolling
constraint of eqs (1)-(3), so the wheels can spin and the body can slide (docs/mujoco.md).
"""
from __future__ import annotations

import math
from typing import List, Optional, Sequence, Tuple

from plant.mujoco import import_mujoco
from plant.mujoco.loader import load
from plant.mujoco.params import MjcfNames, MujocoParams
from plant.sensors import Sensors
from plant.outputs import TYRE_OUTPUT_NAMES, TYRE_OUTPUT_UNITS
from plant.wmr import OUTPUT_DOCS, OUTPUT_NAMES, OUTPUT_UNITS, WmrModel

# WmrPlant's outputs, then its tyre outputs (plant/outputs.py), as MuJoCo measures them
_TYRE_DOCS = ("longitudinal slip ratio of the right tyre, (r phi_dot_R - u_R) / max(|r phi_dot_R|, |u_R|, "
              "0.05 m/s), u_R its centre's forward speed",
              "longitudinal slip ratio of the left tyre (as slip_ratio_R)",
              "share of the grip the right tyre uses: |tangential contact force| / (mu N); 0 off the floor",
              "share of the grip the left tyre uses (as grip_use_R)")
MUJOCO_OUTPUT_NAMES = OUTPUT_NAMES + TYRE_OUTPUT_NAMES
MUJOCO_OUTPUT_UNITS = OUTPUT_UNITS + TYRE_OUTPUT_UNITS
MUJOCO_OUTPUT_DOCS = OUTPUT_DOCS + _TYRE_DOCS
SLIP_SPEED = 0.05      # m/s: the slip ratio's denominator never falls below it (at rest it reads 0)
# m/s: a tyre whose contact slides faster than this takes its pair's solreffriction (the MJCF's
# sliding reference), slower the pair's solref: stiff sticking, no lift-off when sliding (docs/mujoco.md);
# at least mu g tau / 2 (tau the sliding reference's time constant), where that reference's friction,
# which grows with the slip speed as 2 v / tau, reaches mu N also in the direction no motor drives
SLIDE_SPEED = 0.3
STATE_KIND = "mjSTATE_INTEGRATION"   # what get_state saves of MuJoCo: everything mj_step reads


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def _cross(a: Sequence[float], b: Sequence[float]) -> Tuple[float, float, float]:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _rot(xm: Sequence[float], v: Sequence[float]) -> Tuple[float, float, float]:
    """The row-major 3x3 matrix xm times v."""
    return (xm[0] * v[0] + xm[1] * v[1] + xm[2] * v[2], xm[3] * v[0] + xm[4] * v[1] + xm[5] * v[2],
            xm[6] * v[0] + xm[7] * v[1] + xm[8] * v[2])


class MujocoPlant:
    """An MJCF robot as a sampled system: step() over one communication step, outputs() after it."""

    OUTPUT_NAMES = MUJOCO_OUTPUT_NAMES

    def __init__(self, p: MujocoParams = MujocoParams(), names: MjcfNames = MjcfNames(),
                 resources: Optional[str] = None):
        self.p, self.names = p, names
        self.output_names = MUJOCO_OUTPUT_NAMES
        mj = self.mj = import_mujoco()
        lo = self.lo = load(names, resources)
        m = self.model = lo.model
        # a slope tilts gravity, not the floor: x, y stay the floor's coordinates, which the
        # path and the patch are given in
        g = math.sqrt(sum(float(v) * float(v) for v in m.opt.gravity))
        s = math.sin(p.slope)
        m.opt.gravity[:] = (g * s * math.cos(p.slope_dir), g * s * math.sin(p.slope_dir), -g * math.cos(p.slope))
        for w, mu in ((lo.R, p.mu_R), (lo.L, p.mu_L)):
            _grip_of(m, w, mu)
        self._mu = [p.mu_R, p.mu_L]     # each tyre's friction coefficient now (the patch changes it)
        self.data = mj.MjData(m)
        self._state_spec = getattr(mj.mjtState, STATE_KIND)
        self.sensors = Sensors(p)
        self.ideal = self.sensors.ideal and p.sensor_period <= 0.0
        self._limit = tuple(min(w.limit, p.tau_limit if p.tau_limit > 0.0 else math.inf) for w in (lo.R, lo.L))
        self._dist = WmrModel(p.disturbance_params()) if p.dist_on else None
        self._patch = p.has_patch
        # (wheel, pair, its sliding reference, the tyre's index, g tau / 2) of every tyre pair with its
        # own solreffriction; tau its time constant (0 for a reference given as stiffness and damping)
        g = math.sqrt(sum(float(v) * float(v) for v in m.opt.gravity))
        self._slide = tuple((w, i, (float(m.pair_solreffriction[i, 0]), float(m.pair_solreffriction[i, 1])), k,
                             0.5 * g * max(float(m.pair_solreffriction[i, 0]), 0.0))
                            for k, w in enumerate((lo.R, lo.L)) for i in w.pairs if any(m.pair_solreffriction[i]))
        self._sliding = [True] * len(self._slide)     # as the MJCF has them; the first step sets them
        self._tyre = {g: k for k, w in enumerate((lo.R, lo.L)) for g in w.geoms}
        self._n: dict = {}
        self._f6 = self.data.qfrc_applied[:0].copy()   # a float64 buffer without importing numpy
        self._f6.resize(6, refcheck=False)
        self.reset()

    # --- start ---------------------------------------------------------------------------
    def reset(self, t0: float = 0.0) -> None:
        """The robot at rest at (x0, y0, theta0), M on the floor as the MJCF places it."""
        mj, m, d, lo, p = self.mj, self.model, self.data, self.lo, self.p
        mj.mj_resetData(m, d)
        mj.mj_forward(m, d)
        xm = d.xmat[lo.base].tolist()
        turn = p.theta0 - math.atan2(xm[3], xm[0])
        q0 = d.qpos[lo.qadr + 3:lo.qadr + 7].copy()
        qz = q0.copy()
        qz[:] = (math.cos(0.5 * turn), 0.0, 0.0, math.sin(0.5 * turn))
        mj.mju_mulQuat(d.qpos[lo.qadr + 3:lo.qadr + 7], qz, q0)
        mj.mj_forward(m, d)
        xm = d.xmat[lo.base].tolist()
        off = _rot(xm, lo.m_offset)
        mz = float(d.xpos[lo.base][2]) + off[2]
        d.qpos[lo.qadr:lo.qadr + 3] = (p.x0 - off[0], p.y0 - off[1], mz - off[2])
        d.time = t0
        self.t = self.t_sample = t0
        self.tau = (0.0, 0.0)
        mj.mj_forward(m, d)               # the pose the floor's friction is looked up at
        self._set_inputs(t0, 0.0, 0.0)
        mj.mj_forward(m, d)
        self.theta = p.theta0
        truth = self._truth()
        self.y = self.sensors.start(truth)

    # --- one communication step -------------------------------------------------------------
    def _substeps(self, h: float) -> Tuple[int, float]:
        got = self._n.get(h)
        if got is None:
            n = self.p.n_substeps or max(1, math.ceil(h / self.p.physics_step * (1.0 - 1e-9)))
            got = self._n[h] = (n, h / n)
        return got

    def _set_inputs(self, t: float, u_R: float, u_L: float) -> None:
        """Motor controls, the disturbance (27) as joint torques, the tyres' friction at time t."""
        d, lo = self.data, self.lo
        d.ctrl[lo.R.actuator] = u_R / lo.R.gain
        d.ctrl[lo.L.actuator] = u_L / lo.L.gain
        if self._dist is not None:
            td_R, td_L = self._dist.disturbance(t)
            d.qfrc_applied[lo.R.dadr] = -td_R
            d.qfrc_applied[lo.L.dadr] = -td_L
        if self._patch:
            self._floor()
        if self._slide:
            self._friction_refs()

    def _friction_refs(self) -> None:
        """Each tyre pair's friction reference from its contact's slip speed now."""
        m, d, lo = self.model, self.data, self.lo
        j = lo.dadr
        xm = d.xmat[lo.base].tolist()
        qv = d.qvel.tolist()
        c, s = xm[0], xm[3]
        vx, vy, w = qv[j], qv[j + 1], qv[j + 5]
        fwd, lat = vx * c + vy * s, -vx * s + vy * c
        r = lo.radius
        modes, mu = self._sliding, self._mu
        for k, (wheel, i, sliding, tyre, half_g_tau) in enumerate(self._slide):
            ax, ay = wheel.anchor[0], wheel.anchor[1]
            # the slow reference's friction grows as 2 v / tau: it gives mu N only from v = mu g tau / 2
            on = math.hypot(fwd - w * ay - r * qv[wheel.dadr], lat + w * ax) > max(SLIDE_SPEED, mu[tyre] * half_g_tau)
            if on != modes[k]:
                m.pair_solreffriction[i] = sliding if on else (0.0, 0.0)
                modes[k] = on

    def _floor(self) -> None:
        """Each tyre's friction: patch_mu where its axle is over the patch, else its own mu."""
        p, m, d, lo = self.p, self.model, self.data, self.lo
        for k, (w, mu) in enumerate(((lo.R, p.mu_R), (lo.L, p.mu_L))):
            x, y, _ = d.xanchor[w.joint].tolist()
            on = p.patch_x_min <= x <= p.patch_x_max and p.patch_y_min <= y <= p.patch_y_max
            now = p.patch_mu if on else mu
            if now != self._mu[k]:
                _grip_of(m, w, now)
                self._mu[k] = now

    def step(self, t: float, h: float, tau_R: float, tau_L: float) -> None:
        """Advance from t to t + h (s) with the commanded torques (N.m) held: the motors apply
        them through tau_limit (and the MJCF's own limit) and motor_lag, MuJoCo integrates."""
        mj, m, d, p = self.mj, self.model, self.data, self.p
        n, dt = self._substeps(h)
        if m.opt.timestep != dt:
            m.opt.timestep = dt
        lim_R, lim_L = self._limit
        u_R = -lim_R if tau_R < -lim_R else (lim_R if tau_R > lim_R else tau_R)
        u_L = -lim_L if tau_L < -lim_L else (lim_L if tau_L > lim_L else tau_L)
        a_R, a_L = self.tau
        if p.motor_lag > 0.0:
            k = 1.0 - math.exp(-dt / p.motor_lag)   # the lag's exact response over a held step
        step = mj.mj_step
        for i in range(n):
            if p.motor_lag > 0.0:
                a_R += (u_R - a_R) * k
                a_L += (u_L - a_L) * k
            else:
                a_R, a_L = u_R, u_L
            self._set_inputs(t + i * dt, a_R, a_L)
            step(m, d)
        self.tau = (a_R, a_L)
        self.t = t + h
        d.time = self.t     # the sum of n steps of h/n is not always t + h to the last bit
        # the outputs at t + h: positions, velocities and accelerations of the same instant
        mj.mj_forward(m, d)
        truth = self._truth()
        if self.ideal:
            self.y = truth
            return
        self.y, self.t_sample = self.sensors.sample(truth, self.t, self.t_sample, self.y)

    # --- what the plant reports -------------------------------------------------------------
    def _truth(self) -> Tuple[float, ...]:
        """True values now, in MUJOCO_OUTPUT_NAMES order (after mj_forward)."""
        d, lo = self.data, self.lo
        xm = d.xmat[lo.base].tolist()
        o = d.xpos[lo.base].tolist()
        aR, aL = d.xanchor[lo.R.joint].tolist(), d.xanchor[lo.L.joint].tolist()
        qv, qa = d.qvel.tolist(), d.qacc.tolist()
        j = lo.dadr
        w = _rot(xm, qv[j + 3:j + 6])                  # angular velocity, world frame
        al = _rot(xm, qa[j + 3:j + 6])                 # angular acceleration, world frame
        M = [0.5 * (aR[k] + aL[k]) for k in range(3)]
        rM = [M[k] - o[k] for k in range(3)]
        wr = _cross(w, rM)
        vM = [qv[j + k] + wr[k] for k in range(3)]
        ar, wwr = _cross(al, rM), _cross(w, wr)
        aM = [qa[j + k] + ar[k] + wwr[k] for k in range(3)]
        raw = math.atan2(xm[3], xm[0])
        self.theta += _wrap(raw - self.theta)         # continuous, as the paper's theta
        c, s = math.cos(raw), math.sin(raw)
        v, eta = vM[0] * c + vM[1] * s, -vM[0] * s + vM[1] * c
        r = lo.radius
        pdR, pdL = qv[lo.R.dadr], qv[lo.L.dadr]
        uR = v + _fwd(w, aR, M, c, s)
        uL = v + _fwd(w, aL, M, c, s)
        td = self._dist.disturbance(self.t) if self._dist is not None else (0.0, 0.0)
        gR, gL = self._grip()
        return (M[0], M[1], self.theta, float(d.qpos[lo.R.qadr]), float(d.qpos[lo.L.qadr]), pdR, pdL,
                vM[0], vM[1], w[2], aM[0], aM[1], al[2], v, w[2],
                uR - r * pdR, uL - r * pdL, eta, td[0], td[1], self.tau[0], self.tau[1],
                M[0], M[1], self.theta, _ratio(r * pdR, uR), _ratio(r * pdL, uL), gR, gL)

    def _grip(self) -> Tuple[float, float]:
        """|tangential| / (mu normal) of each tyre's contacts with the floor (0 without one)."""
        mj, m, d = self.mj, self.model, self.data
        if not d.ncon:
            return 0.0, 0.0
        fn, ft = [0.0, 0.0], [0.0, 0.0]
        tyre = self._tyre
        con = d.contact
        for i, (g1, g2) in enumerate(con.geom.tolist()):
            k = tyre.get(g1, tyre.get(g2))
            if k is not None:
                mj.mj_contactForce(m, d, i, self._f6)
                f = self._f6.tolist()
                fn[k] += f[0]
                ft[k] += math.hypot(f[1], f[2])
        mu = self._mu
        return tuple(ft[k] / (mu[k] * fn[k]) if fn[k] > 0.0 and mu[k] > 0.0 else 0.0 for k in (0, 1))

    def normal_forces(self) -> Tuple[float, float, float]:
        """Normal force (N) now on the right tyre, the left tyre and all other contacts (the
        casters): what a scale under each would read, times g (not called per step)."""
        mj, m, d = self.mj, self.model, self.data
        fn = [0.0, 0.0, 0.0]
        for i, (g1, g2) in enumerate(d.contact.geom.tolist()[:d.ncon]):
            mj.mj_contactForce(m, d, i, self._f6)
            fn[self._tyre.get(g1, self._tyre.get(g2, 2))] += self._f6.tolist()[0]
        return fn[0], fn[1], fn[2]

    def outputs(self) -> Tuple[float, ...]:
        """Output values now, in MUJOCO_OUTPUT_NAMES order: the first N_MEASURED as the sensors
        report them, then the truth."""
        return self.y

    # --- state: bit for bit --------------------------------------------------------------
    def get_state(self):
        mj, m, d = self.mj, self.model, self.data
        buf = d.qpos[:0].copy()
        buf.resize(mj.mj_stateSize(m, self._state_spec), refcheck=False)
        mj.mj_getState(m, d, buf, self._state_spec)
        return {"t": self.t, "mujoco": buf.tolist(), "theta": self.theta, "tau": list(self.tau),
                "t_sample": self.t_sample, "y": list(self.y), "sensors": self.sensors.get_state()}

    def set_state(self, st) -> None:
        mj, m, d = self.mj, self.model, self.data
        values: List[float] = [float(v) for v in st["mujoco"]]
        size = mj.mj_stateSize(m, self._state_spec)
        if len(values) != size:
            raise ValueError(f"a MuJoCo state of {len(values)} values, not the {size} of this model")
        buf = d.qpos[:0].copy()
        buf.resize(size, refcheck=False)
        buf[:] = values
        mj.mj_setState(m, d, buf, self._state_spec)
        self.t = float(st["t"])
        self.theta = float(st["theta"])
        tau_R, tau_L = (float(v) for v in st["tau"])
        self.tau = (tau_R, tau_L)
        self.t_sample = float(st["t_sample"])
        self.sensors.set_state(st["sensors"])
        if self._patch:
            self._floor()
        if self._slide:
            self._friction_refs()
        # positions and velocities as saved: the derived quantities follow from them
        mj.mj_forward(m, d)
        self.y = tuple(float(v) for v in st["y"])


def _grip_of(m, w, mu: float) -> None:
    """Friction coefficient mu for a wheel's tyre: its geoms' and its explicit contact pairs'."""
    for gid in w.geoms:
        m.geom_friction[gid, 0] = mu
    for i in w.pairs:
        m.pair_friction[i, 0] = m.pair_friction[i, 1] = mu


def _fwd(w: Sequence[float], a: Sequence[float], M: Sequence[float], c: float, s: float) -> float:
    """Forward (heading) component of the velocity of point a relative to M: w x (a - M)."""
    vx = w[1] * (a[2] - M[2]) - w[2] * (a[1] - M[1])
    vy = w[2] * (a[0] - M[0]) - w[0] * (a[2] - M[2])
    return vx * c + vy * s


def _ratio(rw: float, u: float) -> float:
    """Slip ratio (r phi_dot - u) / max(|r phi_dot|, |u|, SLIP_SPEED)."""
    return (rw - u) / max(abs(rw), abs(u), SLIP_SPEED)


def make_plant(values, resources: Optional[str] = None) -> MujocoPlant:
    """A MujocoPlant from one table of values: MujocoParams' numbers and MjcfNames' texts."""
    texts = {n for n, _, _ in MjcfNames.describe()}
    names = MjcfNames.from_dict({k: v for k, v in values.items() if k in texts})
    return MujocoPlant(MujocoParams.from_dict({k: v for k, v in values.items() if k not in texts}), names,
                       resources)

"""Kalman filter of the control point P with the lumped disturbance as augmented states.

Not in the paper (docs/estimator.md).  Per world axis (x and y of P, decoupled):

    p_dot = v,   v_dot = u + D + w_a,   D_dot = w_D                 (dist_model = 0, random walk)
                                        D_dot = D' + w_D, D'_dot = w_R   (dist_model = 1, integrated)
    u = K(theta, omega, v_P) - h_w M^-1 tau_a                        (rigid body, notes item 9)

w_a, w_D, w_R white with intensities q_acc, q_dist, q_dist_rate.  Measurements, each weighted
by the variance its sensor parameters give (noise_variances):

    pose:          x + d cos theta, y + d sin theta                 -> p
    velocity/gyro: x_dot - d sin theta theta_dot, y_dot + ...       -> v
    accelerometer: x_ddot - d (cos theta theta_dot^2 + ...) - u     -> D

The applied torque tau_a is the controller's own model of its motors: the command clamped
to tau_max, then a first-order lag motor_lag, both what the user knows.  Exact
discretisation over the controller period with u held (Bar-Shalom, Li and Kirubarajan,
"Estimation with Applications to Tracking and Navigation", 2001, sec. 6.2).  The wheel
encoders are not a measurement here: under slip they measure the wheels, not P (the slip
velocity, 0.3 m/s in (28), is ten times the velocity sensor's noise).
Plain floats: this runs inside the controller FMU.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import List, Optional, Sequence, Tuple

from plant.params import Params, interpreted, param


@interpreted
@dataclass(frozen=True)
class EstimatorParams(Params):
    """What the user knows of the sensors and what the filter assumes of the disturbance."""

    sigma_pose: float = param(0.002, "m", "standard deviation of the pose sensor's x, y noise, as the "
                              "estimator assumes it", lo=0.0)
    sigma_theta: float = param(0.002, "rad", "standard deviation of the heading sensor's noise, as the "
                               "estimator assumes it", lo=0.0)
    sigma_vel: float = param(0.02, "m/s", "standard deviation of the velocity sensor's x_dot, y_dot noise, "
                             "as the estimator assumes it", lo=0.0)
    sigma_omega: float = param(0.01, "rad/s", "standard deviation of the gyro's theta_dot noise, as the "
                               "estimator assumes it", lo=0.0)
    sigma_acc: float = param(0.2, "m/s2", "standard deviation of the accelerometer's x_ddot, y_ddot "
                             "(m/s2) and theta_ddot (rad/s2) noise, as the estimator assumes it", lo=0.0)
    est_acc: int = param(1, "1", "estimator reads the accelerometer: 1 yes, 0 no (D from pose and velocity only)",
                         choices={0: "no", 1: "yes"})
    dist_model: int = param(0, "1", "disturbance model: 0 random walk (D_dot = white), 1 integrated "
                            "random walk (D_ddot = white as well: follows a ramp without lag)",
                            choices={0: "random walk", 1: "integrated random walk"})
    q_dist: float = param(0.03, "m2/s5", "intensity of the white noise on D_dot, D the disturbance "
                          "acceleration of P (docs/estimator.md)", lo=0.0, hi=1.0e9)
    q_dist_rate: float = param(1.0, "m2/s7", "intensity of the white noise on D_ddot (dist_model = 1)",
                               lo=0.0, hi=1.0e9)
    q_acc: float = param(0.0, "m2/s3", "intensity of the white acceleration noise on P (model error "
                         "beyond D)", lo=0.0, hi=1.0e9)
    sigma_dist0: float = param(5.0, "m/s2", "initial standard deviation of the disturbance estimate",
                               lo=0.0, hi=1.0e6)
    sigma_dist_rate0: float = param(5.0, "m/s3", "initial standard deviation of the disturbance rate "
                                    "estimate (dist_model = 1)", lo=0.0, hi=1.0e6)

    def check(self) -> None:
        super().check()
        if getattr(self, "estimator", 1):
            check_covariances(self)


def noise_variances(p, omega: float = 0.0) -> Tuple[float, float, float]:
    """(R_pos m2, R_vel m2/s2, R_acc m2/s4) of the per-axis measurements of P.

    P = M + d [cos, sin]: its measured position adds d times the heading noise, its
    velocity d times the gyro's, its acceleration d times theta_ddot's and 2 d omega times
    the gyro's (the centripetal d omega^2); each is bounded by its worst direction.
    """
    d = getattr(p, "d", 0.0)
    r_pos = p.sigma_pose ** 2 + (d * p.sigma_theta) ** 2
    r_vel = p.sigma_vel ** 2 + (d * p.sigma_omega) ** 2
    r_acc = p.sigma_acc ** 2 * (1.0 + d * d) + (2.0 * d * omega * p.sigma_omega) ** 2
    return r_pos, r_vel, r_acc


def chain_noise(n: int, q: float, h: float) -> List[float]:
    """Q over h (s) of a chain of n integrators driven at its top by white noise of intensity q:
    Q_ij = q h^(a+b+1) / (a! b! (a+b+1)), a = n-1-i, b = n-1-j (Bar-Shalom et al. 2001, sec. 6.2;
    n = 2 white-noise acceleration, n = 3 white-noise jerk). Row-major n x n."""
    out = [0.0] * (n * n)
    for i in range(n):
        a = n - 1 - i
        for j in range(n):
            b = n - 1 - j
            out[i * n + j] = q * h ** (a + b + 1) / (math.factorial(a) * math.factorial(b) * (a + b + 1))
    return out


def n_states(p) -> int:
    """3 (p, v, D) for the random-walk disturbance, 4 (p, v, D, D_dot) for the integrated one."""
    return 4 if getattr(p, "dist_model", 0) else 3


def process_noise(p, h: float) -> List[float]:
    """Q over h (s) of (p, v, D[, D_dot]): q_acc on v_dot, q_dist on D_dot, q_dist_rate on D_ddot."""
    n = n_states(p)
    Q = [0.0] * (n * n)
    for k, q in ((2, p.q_acc), (3, p.q_dist), (4, p.q_dist_rate if n == 4 else 0.0)):
        if q:
            c = chain_noise(k, q, h)
            for i in range(k):
                for j in range(k):
                    Q[i * n + j] += c[i * k + j]
    return Q


def disturbance_prior(p) -> List[float]:
    """P0's variances of D (N.m^2) and, in the integrated model, of D_dot (N.m^2/s^2)."""
    return [p.sigma_dist0 ** 2] + ([p.sigma_dist_rate0 ** 2] if n_states(p) == 4 else [])


def initial_covariance(p) -> List[float]:
    """P0 of (p, v, D[, D_dot]): the first measurement's variances and the disturbance's prior."""
    r_pos, r_vel, _ = noise_variances(p)
    diag = [r_pos, r_vel] + disturbance_prior(p)
    n = len(diag)
    out = [0.0] * (n * n)
    for i, v in enumerate(diag):
        out[i * n + i] = v
    return out


def is_positive_definite(a: Sequence[float]) -> bool:
    """Cholesky of a symmetric n x n (row-major): True when every pivot is positive."""
    n = int(round(math.sqrt(len(a))))
    L = [0.0] * (n * n)
    for j in range(n):
        d = a[j * n + j] - sum(L[j * n + k] ** 2 for k in range(j))
        if not d > 0.0:
            return False
        L[j * n + j] = math.sqrt(d)
        for i in range(j + 1, n):
            L[i * n + j] = (a[i * n + j] - sum(L[i * n + k] * L[j * n + k] for k in range(j))) / L[j * n + j]
    return True


def check_covariances(p) -> None:
    """ValueError naming the parameters when R, Q or P0 is not positive definite."""
    name = type(p).__name__
    r_pos, r_vel, r_acc = noise_variances(p)
    bad = []
    if not r_pos > 0.0:
        bad.append(f"the position variance sigma_pose^2 + d^2 sigma_theta^2 = {r_pos!r} m2 is not positive "
                   "(sigma_pose and sigma_theta cannot both be 0: a perfect pose leaves the filter nothing to weigh)")
    if not r_vel > 0.0:
        bad.append(f"the velocity variance sigma_vel^2 + d^2 sigma_omega^2 = {r_vel!r} m2/s2 is not positive "
                   "(sigma_vel and sigma_omega cannot both be 0)")
    if p.est_acc and not r_acc > 0.0:
        bad.append(f"the acceleration variance sigma_acc^2 (1 + d^2) = {r_acc!r} m2/s4 is not positive "
                   "(sigma_acc must be > 0, or est_acc = 0)")
    # Q(h) scales as h^1..h^7 but its definiteness does not depend on h > 0
    if not is_positive_definite(process_noise(p, 1.0)):
        what = "q_dist_rate" if n_states(p) == 4 else "q_dist"
        bad.append(f"the process covariance Q with q_dist = {p.q_dist!r}, q_dist_rate = {p.q_dist_rate!r}, "
                   f"q_acc = {p.q_acc!r} is not positive definite ({what} must be > 0: a disturbance state "
                   "without process noise is never re-estimated)")
    # P0 is diagonal and holds the first measurement's variances too, refused above in their own
    # words: here only the disturbance's prior, so that its parameters are blamed when they are the cause
    if not all(v > 0.0 for v in disturbance_prior(p)):
        bad.append(f"the initial covariance P0 with sigma_dist0 = {p.sigma_dist0!r}, sigma_dist_rate0 = "
                   f"{p.sigma_dist_rate0!r} is not positive definite (both must be > 0)")
    if bad:
        raise ValueError(f"{name}: covariance not positive definite: " + "; ".join(bad))


# --- the filter of one axis -------------------------------------------------------------------

def transition(n: int, h: float) -> List[float]:
    """F of the integrator chain over h: F_ij = h^(j-i) / (j-i)! for j >= i. Row-major."""
    return [h ** (j - i) / math.factorial(j - i) if j >= i else 0.0 for i in range(n) for j in range(n)]


def predict_axis(x: Sequence[float], P: Sequence[float], h: float, u: float, Q: Sequence[float],
                 F: Optional[Sequence[float]] = None):
    """x+ = F x + G u, P+ = F P F^T + Q, G = [h^2/2, h, 0, ..]: (p, v, D[, D_dot]) over h with
    the known acceleration u of P held (F = transition(n, h) unless given)."""
    n = len(x)
    if F is None:
        F = transition(n, h)
    xn = [sum(F[i * n + k] * x[k] for k in range(i, n)) for i in range(n)]
    xn[0] += 0.5 * h * h * u
    xn[1] += h * u
    A = [sum(F[i * n + k] * P[k * n + j] for k in range(i, n)) for i in range(n) for j in range(n)]
    Pn = [0.0] * (n * n)
    for i in range(n):
        for j in range(i, n):
            v = sum(A[i * n + k] * F[j * n + k] for k in range(j, n)) + Q[i * n + j]
            # written once for both halves: P stays exactly symmetric over long runs
            Pn[i * n + j] = Pn[j * n + i] = v
    return tuple(xn), Pn


def update_axis(x: Sequence[float], P: Sequence[float], j: int, z: float, r: float):
    """Scalar measurement z = x[j] + n, var(n) = r: the Kalman update. Sequential scalar
    updates are exact for the diagonal R used here."""
    n = len(x)
    pj = [P[a * n + j] for a in range(n)]
    s = pj[j] + r
    k = [v / s for v in pj]
    e = z - x[j]
    xn = tuple(x[a] + k[a] * e for a in range(n))
    Pn = [P[a * n + b] - k[a] * pj[b] for a in range(n) for b in range(n)]
    return xn, Pn


class PointEstimator:
    """The filter of P on both axes and the model of the applied torque, as sampled steps."""

    def __init__(self, p):
        self.p = p
        self.T = float(getattr(p, "motor_lag", 0.0))
        self.tau_max = float(getattr(p, "tau_max", 0.0))
        self._fq = (None, None, None)
        self.reset()

    def reset(self) -> None:
        self.started = False
        n = n_states(self.p)
        self.x = [(0.0,) * n, (0.0,) * n]
        self.P = [initial_covariance(self.p), initial_covariance(self.p)]
        self.tau_a = (0.0, 0.0)

    def get_state(self):
        return {"started": self.started, "x": [list(v) for v in self.x], "P": [list(v) for v in self.P],
                "tau_a": list(self.tau_a)}

    def set_state(self, st) -> None:
        self.started = bool(st["started"])
        self.x = [tuple(float(v) for v in ax) for ax in st["x"]]
        self.P = [[float(v) for v in ax] for ax in st["P"]]
        tau_R, tau_L = (float(v) for v in st["tau_a"])
        self.tau_a = (tau_R, tau_L)

    def start(self, pos, vel) -> None:
        """First sample: the state at the measurements, the disturbance unknown (0 +- sigma_dist0)."""
        self.started = True
        z = (0.0,) * (n_states(self.p) - 2)
        self.x = [(pos[0], vel[0]) + z, (pos[1], vel[1]) + z]
        self.P = [initial_covariance(self.p), initial_covariance(self.p)]

    def correct(self, pos, vel, dist: Optional[Sequence[float]], omega: float) -> None:
        """Measurement update with P's measured position (m), velocity (m/s) and the
        accelerometer's disturbance reading a_meas - u (m/s2; None = not read)."""
        r_pos, r_vel, r_acc = noise_variances(self.p, omega)
        for i in (0, 1):
            x, P = update_axis(self.x[i], self.P[i], 0, pos[i], r_pos)
            x, P = update_axis(x, P, 1, vel[i], r_vel)
            if dist is not None:
                x, P = update_axis(x, P, 2, dist[i], r_acc)
            self.x[i], self.P[i] = x, P

    def predict(self, h: float, u) -> None:
        """Time update over h (s) with the known acceleration u of P (m/s2, per axis) held."""
        if self._fq[0] != h:
            # F and Q depend on h only: computed once per period length, not per step
            self._fq = (h, transition(n_states(self.p), h), process_noise(self.p, h))
        _, F, Q = self._fq
        for i in (0, 1):
            self.x[i], self.P[i] = predict_axis(self.x[i], self.P[i], h, u[i], Q, F)

    @property
    def position(self) -> Tuple[float, float]:
        return self.x[0][0], self.x[1][0]

    @property
    def velocity(self) -> Tuple[float, float]:
        return self.x[0][1], self.x[1][1]

    @property
    def disturbance(self) -> Tuple[float, float]:
        return self.x[0][2], self.x[1][2]

    # --- the motors as the controller knows them ---------------------------------------------
    def lead(self, tau_des, h: float, lag_target: float):
        """Command that makes the lagged torque approach tau_des with time constant
        lag_target (s) instead of motor_lag: one period of the exact first-order response
        solved for the input (0 = reach tau_des at the period's end)."""
        T = self.T
        if T <= 0.0 or lag_target >= T:
            return tau_des
        g = 1.0 if lag_target <= 0.0 else -math.expm1(-h / lag_target)
        g /= -math.expm1(-h / T)
        ta = self.tau_a
        return (ta[0] + g * (tau_des[0] - ta[0]), ta[1] + g * (tau_des[1] - ta[1]))

    def applied_mean(self, tau_c, h: float):
        """Mean over h of the applied torque for the command tau_c held (N.m): the command
        clamped to tau_max, then the lag exp(-t/T) from tau_a."""
        u = _clamp(tau_c, self.tau_max)
        T = self.T
        if T <= 0.0:
            return u
        f = -math.expm1(-h / T) * T / h
        ta = self.tau_a
        return (u[0] + (ta[0] - u[0]) * f, u[1] + (ta[1] - u[1]) * f)

    def advance_torque(self, tau_c, h: float) -> None:
        """tau_a at the end of the period for the command tau_c held."""
        u = _clamp(tau_c, self.tau_max)
        T = self.T
        if T <= 0.0:
            self.tau_a = u
            return
        e = math.exp(-h / T)
        ta = self.tau_a
        self.tau_a = (u[0] + (ta[0] - u[0]) * e, u[1] + (ta[1] - u[1]) * e)


def _clamp(tau, lim: float):
    if lim <= 0.0:
        return (tau[0], tau[1])
    return (min(max(tau[0], -lim), lim), min(max(tau[1], -lim), lim))

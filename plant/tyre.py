"""The tyre law of the tyre plant: a friction-limited, combined-slip brush model.

Not in the paper, whose wheels roll and whose slip (28) is prescribed (docs/paper-notes.md,
"Tyres").  The law is the isotropic brush model with a parabolic pressure distribution
(H. B. Pacejka, *Tyre and Vehicle Dynamics*, 3rd ed., Butterworth-Heinemann 2012, section 3.2;
J. Svendenius, *Tire modeling and friction estimation*, PhD thesis, Lund 2007, ch. 4):

    sigma = -V_s / V_r                      theoretical slip (vector), V_s the slip velocity of
                                            the contact, V_r the rolling speed r phi_dot
    theta = C / (3 mu N),  z = theta |sigma|
    |F| = mu N (1 - (1 - z)^3)   for z < 1,  mu N beyond (full sliding)
    F along sigma, i.e. against the slip velocity

Why this law: it is derived from the contact patch, it needs one parameter beside mu (the
slip stiffness C, per newton of load ``tyre_c_slip``), longitudinal slip and slip angle
share one friction circle by construction (a spinning tyre loses its side grip), it
saturates at exactly mu N (a locked wheel slides at mu N), its force is always against the
slip velocity (it never adds energy), and it is closed form: no trig, exp or iteration.
With C proportional to N the force is N times a function of the slip alone, which lets
plant/tyre_body.py solve the load transfer exactly.

Near standstill: V_r -> 0 makes sigma singular.  The denominator is held at least
``tyre_v_reg`` (regularisation): below that rolling speed the tyre is a linear damper
F = -C V_s / v_reg, the regularised Coulomb friction of multibody codes, and the slip a
force needs there is F v_reg / C (5 mm/s for 12 N at the defaults).  The fastest mode of the
plant is then real, about -730 1/s at rest at the defaults and -1020 1/s when the motors'
reaction lifts the caster (all the weight on the tyres): RK4, stable on the real axis up to
2.78 / h, is stable at steps up to 2.7 ms (tests/test_tyre.py runs 1 ms through zero speed).
It scales with C / v_reg: more stiffness or a smaller v_reg needs n_substeps.
A relaxation-length model would make the tyre an undamped spring at standstill instead,
which needs an added low-speed damping and four more states.

Plain floats and ``math`` only: this code runs inside the plant FMU at every step.
"""
from __future__ import annotations

import math
from typing import Tuple

Pair = Tuple[float, float]


def brush_force(v_sx: float, v_sy: float, v_roll: float, mu: float, c_slip: float, v_reg: float) -> Pair:
    """Tyre force per newton of normal load (1), wheel frame (forward, left), of the brush law.

    v_sx, v_sy: slip velocity of the contact, the wheel centre's velocity less r phi_dot
    forward (m/s); v_roll: rolling speed r phi_dot (m/s); mu: friction coefficient; c_slip:
    slip stiffness per newton of load (1); v_reg: regularising speed (m/s).  Multiply by N.
    """
    den = abs(v_roll)
    if den < v_reg:
        den = v_reg
    sx = v_sx / den
    sy = v_sy / den
    s = math.sqrt(sx * sx + sy * sy)
    th = c_slip / (3.0 * mu)
    z = th * s
    if z < 1.0:
        # mu (1 - (1 - z)^3) / |sigma|, written without the division: smooth through sigma = 0
        k = c_slip * (1.0 - z + z * z / 3.0)
    else:
        k = mu / s
    return -k * sx, -k * sy


SLIP_SPEED = 0.05   # m/s: the slip ratio's denominator never falls below it (the MuJoCo plant's too)


def slip_ratio(v_x: float, v_roll: float) -> float:
    """Longitudinal slip ratio (r phi_dot - V_x) / max(|r phi_dot|, |V_x|, SLIP_SPEED) (1) of a
    wheel whose centre moves forward at V_x with rolling speed r phi_dot (m/s): 0 rolling,
    -1 locked, towards 1 spinning; 0 at rest."""
    den = abs(v_roll)
    if abs(v_x) > den:
        den = abs(v_x)
    if den < SLIP_SPEED:
        den = SLIP_SPEED
    return (v_roll - v_x) / den


def floor_mu(x: float, y: float, mu: float, patch: Tuple[float, float, float, float], patch_mu: float) -> float:
    """Friction coefficient at the world point (x, y) (m): the patch's inside
    patch = (x_min, x_max, y_min, y_max), the tyre's own elsewhere."""
    if patch[0] <= x <= patch[1] and patch[2] <= y <= patch[3]:
        return patch_mu
    return mu

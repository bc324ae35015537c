"""The differential-drive robot's physical parameters and its matrices of eq (3).

Shared by the plant (true robot) and by the controllers (their nominal model),
so the two may differ: that is the model-uncertainty case.
Paper corrections are those of docs/paper-notes.md, items 2-5.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Tuple

from plant.params import Params, interpreted, param

M11_WHEEL_PRINTED = 0
M11_WHEEL_DERIVED = 1
C_PRINTED = 0
C_DERIVED = 1


@interpreted
@dataclass(frozen=True)
class WmrParams(Params):
    """Rigid-body parameters of the WMR (paper section 4)."""

    m_G: float = param(10.0, "kg", "mass of the platform", lo=0.0, lo_open=True)
    m_w: float = param(2.0, "kg", "mass of each driving wheel", lo=0.0, lo_open=True)
    I_w: float = param(0.1, "kg.m2", "inertia of each wheel about its axle", lo=0.0, lo_open=True)
    I_D: float = param(0.05, "kg.m2", "inertia of each wheel about its diameter", lo=0.0, lo_open=True)
    I_G: float = param(4.0, "kg.m2", "inertia of the platform about the vertical axis through G",
                       lo=0.0, lo_open=True)
    b: float = param(0.3, "m", "half of the track (wheel to centre of the axle M)", lo=0.0, lo_open=True)
    r: float = param(0.15, "m", "wheel radius", lo=0.0, lo_open=True)
    a: float = param(0.2, "m", "distance from the axle centre M forward to the centre of mass G",
                     lo=0.0)
    m11_wheel_term: int = param(M11_WHEEL_PRINTED, "1",
                                "wheel-mass term of m11: 0 = 2 m_w r^2 as printed, 1 = m_w r^2 as derived",
                                choices={0: "printed 2 m_w r^2", 1: "derived m_w r^2"})
    c_term: int = param(C_PRINTED, "1",
                        "lateral-slip Coriolis term C: 0 = as printed, 1 = derived (sign, total mass)",
                        choices={0: "printed m_G r/2", 1: "derived -(m_G+2m_w) r/2"})

    def check(self) -> None:
        m11, m12 = mass_matrix(self)
        if not (m11 > abs(m12)):
            raise ValueError(
                f"{type(self).__name__}: mass matrix M = [[{m11:.6g}, {m12:.6g}], [{m12:.6g}, {m11:.6g}]] "
                "is not positive definite (needs m11 > |m12|); check m_G, m_w, I_w, I_D, I_G, a, b, r")


def mass_matrix(p: WmrParams) -> Tuple[float, float]:
    """(m11, m12) of the symmetric M in eq (3), kg.m2; a^2 in m11 per notes item 2."""
    r2 = p.r * p.r
    rb = r2 / (4.0 * p.b * p.b)
    wheel = (2.0 if p.m11_wheel_term == M11_WHEEL_PRINTED else 1.0) * p.m_w * r2
    m11 = p.m_G * (r2 / 4.0 + p.a * p.a * rb) + rb * (p.I_G + 2.0 * p.I_D) + wheel + p.I_w
    m12 = p.m_G * (r2 / 4.0 - p.a * p.a * rb) - rb * (p.I_G + 2.0 * p.I_D)
    return m11, m12


def coriolis_gain(p: WmrParams) -> float:
    """beta in B = beta * omega * [[0, 1], [-1, 0]] of eq (3), kg.m2; factor a per notes item 3."""
    return p.m_G * p.a * p.r * p.r / (2.0 * p.b)


def slip_gains(p: WmrParams) -> Tuple[float, float, float, float]:
    """(Q1, Q2, c, g) of eq (3): Q gamma_ddot, C = c*omega*[1, 1], G = g*[1, -1].

    Q uses r/(4 b^2) (notes item 4), so that Q2 = m12 / r; C per ``c_term`` (item 5).
    Units: Q in kg.m, c in kg.m, g in kg.m.
    """
    k = p.m_G * p.r / 4.0
    q = p.r / (4.0 * p.b * p.b) * (p.I_G + 2.0 * p.I_D)
    ab = p.a * p.a / (p.b * p.b)
    q1 = k * (1.0 + ab) + q
    q2 = k * (1.0 - ab) - q
    if p.c_term == C_PRINTED:
        c = p.m_G * p.r / 2.0
    else:
        c = -(p.m_G + 2.0 * p.m_w) * p.r / 2.0
    g = p.m_G * p.a * p.r / (2.0 * p.b)
    return q1, q2, c, g

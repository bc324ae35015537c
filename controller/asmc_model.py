"""The ASMC's nominal model of the control point P: h_w, M and the known terms of x2_dot.

P = M + d [cos theta, sin theta] (docs/paper-notes.md item 9): p_P_dot = -h_w phi_dot with
h_w = -A(theta) T, and the wheel dynamics M phi_ddot = B(omega) phi_dot + tau - (disturbance)
of eq (3) without slip.  So x2_dot = F + E tau + D2 with E = h_w M^-1 (item 16) and F the known
terms: the paper's P x2 (item 11) or the full rigid-body terms (``model_terms = 1``), one part
each.  Angles come in as (cos theta, sin theta), computed once per sample by the law.
Plain floats: this runs inside the controller FMU.
"""
from __future__ import annotations

from controller.asmc_params import AsmcParams, Pair, Quad
from plant.robot import coriolis_gain, mass_matrix


class PointModel:
    """h_w, its inverse and derivative, M^-1 and E = h_w M^-1 of the nominal robot."""

    def __init__(self, p: AsmcParams):
        self.m11, self.m12 = mass_matrix(p)
        self.beta = coriolis_gain(p)
        self.r, self.b, self.d = p.r, p.b, p.d
        self.r2, self.rb = 0.5 * p.r, p.r / (2.0 * p.b)
        self.det = self.m11 * self.m11 - self.m12 * self.m12

    def h(self, c: float, s: float) -> Quad:
        """h_w = -A(theta) T, eq (7) for the offset point (notes item 9), row-major 4-tuple."""
        r2, rb, d = self.r2, self.rb, self.d
        return (-(c * r2 - d * s * rb), -(c * r2 + d * s * rb),
                -(s * r2 + d * c * rb), -(s * r2 - d * c * rb))

    def h_inverse(self, c: float, s: float) -> Quad:
        """h_w^-1 = -T^-1 A^-1 in closed form; det h_w = -d r^2/(2b), never zero."""
        r, b, d = self.r, self.b, self.d
        return (-(c / r - b * s / (r * d)), -(s / r + b * c / (r * d)),
                -(c / r + b * s / (r * d)), -(s / r - b * c / (r * d)))

    def h_dtheta(self, c: float, s: float) -> Quad:
        """d h_w / d theta, row-major 4-tuple."""
        r2, rb, d = self.r2, self.rb, self.d
        return (s * r2 + d * c * rb, s * r2 - d * c * rb,
                -(c * r2 - d * s * rb), -(c * r2 + d * s * rb))

    def solve_m(self, f: Pair) -> Pair:
        """M^-1 f (M of eq (3), symmetric 2 x 2)."""
        det = self.det
        return ((self.m11 * f[0] - self.m12 * f[1]) / det, (self.m11 * f[1] - self.m12 * f[0]) / det)

    def e_tau(self, hm: Quad, tau: Pair) -> Pair:
        """E tau = h_w M^-1 tau (m/s2), notes item 16."""
        return mv(hm, self.solve_m(tau))

    def accel_free(self, c: float, s: float, omega: float, vP: Pair, tau_a: Pair, hm: Quad,
                   hinv: Quad) -> Pair:
        """a_P without the disturbance: -omega (dh/dtheta) phi_dot + h M^-1 (B phi_dot - tau_a)
        with phi_dot = -h^-1 v_P (rigid body, no slip; the derivative of notes item 9)."""
        phi = mv(hinv, vP)
        phi = (-phi[0], -phi[1])
        f = (self.beta * omega * phi[1] - tau_a[0], -self.beta * omega * phi[0] - tau_a[1])
        hb = mv(hm, self.solve_m(f))
        hdp = mv(self.h_dtheta(c, s), phi)
        return (hb[0] - omega * hdp[0], hb[1] - omega * hdp[1])


class KnownTerms:
    """F in x2_dot = F + E tau + D2: what tau1 (21) cancels."""

    def __init__(self, model: PointModel, lam: float):
        self.model = model
        self.lam = lam

    def known(self, c: float, s: float, omega: float, vP: Pair, x1d: Pair, zp_ddot: Pair, x2: Pair,
              hm: Quad, hinv: Quad) -> Pair:
        raise NotImplementedError


class PaperTerms(KnownTerms):
    """The paper's P x2 = -h M^-1 B h^-1 x2 (notes item 11); the rest is lumped into D2."""

    def known(self, c: float, s: float, omega: float, vP: Pair, x1d: Pair, zp_ddot: Pair, x2: Pair,
              hm: Quad, hinv: Quad) -> Pair:
        model = self.model
        u = mv(hinv, x2)
        bu = (model.beta * omega * u[1], -model.beta * omega * u[0])
        hx = mv(hm, model.solve_m(bu))
        return (-hx[0], -hx[1])


class RigidBodyTerms(KnownTerms):
    """The rigid body without slip: p_P_dot = -h phi_dot, so phi_dot = -h^-1 p_P_dot and
    x2_dot = zp_ddot + lambda x1_dot + h_dot phi_dot - h M^-1 B phi_dot + h M^-1 tau."""

    def known(self, c: float, s: float, omega: float, vP: Pair, x1d: Pair, zp_ddot: Pair, x2: Pair,
              hm: Quad, hinv: Quad) -> Pair:
        model = self.model
        phi = mv(hinv, vP)
        phi = (-phi[0], -phi[1])
        bphi = (model.beta * omega * phi[1], -model.beta * omega * phi[0])
        hb = mv(hm, model.solve_m(bphi))
        hdp = mv(model.h_dtheta(c, s), phi)
        lam = self.lam
        return (zp_ddot[0] + lam * x1d[0] + omega * hdp[0] - hb[0],
                zp_ddot[1] + lam * x1d[1] + omega * hdp[1] - hb[1])


def known_terms(p: AsmcParams, model: PointModel) -> KnownTerms:
    """The part of ``model_terms``."""
    return RigidBodyTerms(model, p.lam) if p.model_terms else PaperTerms(model, p.lam)


def mv(a: Quad, v: Pair) -> Pair:
    """A 2 x 2 matrix (row-major 4-tuple) times a 2-vector."""
    return (a[0] * v[0] + a[1] * v[1], a[2] * v[0] + a[3] * v[1])

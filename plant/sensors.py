"""The robot's sensors as a lab has them: noise, encoders, sample-and-hold.

Not in the paper, which assumes perfect velocity and acceleration sensors and unlimited
torque (docs/paper-notes.md, "Beyond the paper"). Every effect is off at its default, and
then the code paths are the ideal ones, so the paper's runs are unchanged bit for bit.
The actuators (torque limit, motor lag) are plant/actuators.py.

* Sensors: zero-mean Gaussian noise per channel from one seeded ``random.Random`` per
  instance, drawn once per sensor sample (each communication step) for every channel in a
  fixed order whenever any noise is on, so that switching one channel off leaves the
  others' draws unchanged.  Encoders count ``floor(phi / q)`` with ``q = 2 pi / cpr``;
  the measured angle is ``count * q`` and the measured speed the count difference over the
  sample period, ``(count_k - count_k-1) q / T``.  The sensors sample every sensor_period
  (0 = every communication step) and hold their values in between.
Standard library only: this runs inside the plant FMU at every step.
"""
from __future__ import annotations

import math
import random
from typing import Any, List, Optional, Sequence, Tuple

from plant.outputs import N_MEASURED
from plant.actuators import saturate  # noqa: F401  (its home before the split; tests import it here)

# Measured channels that take noise, their index in plant/wmr.py OUTPUT_NAMES, and the
# PlantParams field giving their standard deviation.  Draw order = this order.
NOISY = (
    ("x", 0, "sigma_pose"), ("y", 1, "sigma_pose"), ("theta", 2, "sigma_theta"),
    ("x_dot", 7, "sigma_vel"), ("y_dot", 8, "sigma_vel"), ("theta_dot", 9, "sigma_omega"),
    ("x_ddot", 10, "sigma_acc"), ("y_ddot", 11, "sigma_acc"), ("theta_ddot", 12, "sigma_acc"),
    ("v", 13, "sigma_vel"), ("omega", 14, "sigma_omega"),
)
PHI_R, PHI_L, PHI_DOT_R, PHI_DOT_L = 3, 4, 5, 6


class Sensors:
    """Turns the true outputs of the plant into what its sensors report."""

    def __init__(self, p: Any):   # a PlantParams (plant/wmr.py imports this module)
        self.p = p
        self.sigmas = tuple(float(getattr(p, f)) for _, _, f in NOISY)
        self.noisy = any(s > 0.0 for s in self.sigmas)
        self.cpr = int(p.encoder_cpr)
        self.q = 2.0 * math.pi / self.cpr if self.cpr else 0.0
        self.rng = random.Random(int(p.noise_seed))
        self.counts: Tuple[int, int] = (0, 0)

    @property
    def ideal(self) -> bool:
        return not self.noisy and not self.cpr

    def reset(self, truth: Sequence[float]) -> None:
        """Start of the run: the encoders' reference counts and a fresh noise sequence."""
        self.rng.seed(int(self.p.noise_seed))
        if self.cpr:
            self.counts = (math.floor(truth[PHI_R] / self.q), math.floor(truth[PHI_L] / self.q))

    def start(self, truth: Tuple[float, ...]) -> Tuple[float, ...]:
        """The outputs at the start of a run (or at a pose set without a sensor state): the
        sensors reset there and their first sample, the truth after it."""
        self.reset(truth)
        return tuple(self.measure(truth, None)[:N_MEASURED]) + truth[N_MEASURED:]

    def sample(self, truth: Tuple[float, ...], t: float, t_sample: float,
               held: Sequence[float]) -> Tuple[Tuple[float, ...], float]:
        """The outputs at t (s) and the time of their last sample (s): the measured block
        sampled every sensor_period (every step when 0) and held between samples (``held``,
        the outputs of the last step), the truth after it; every plant steps its sensors so."""
        period = self.p.sensor_period
        if period <= 0.0 or t - t_sample >= period * (1.0 - 1e-9):
            return tuple(self.measure(truth, t - t_sample)[:N_MEASURED]) + truth[N_MEASURED:], t
        return tuple(held[:N_MEASURED]) + truth[N_MEASURED:], t_sample

    def measure(self, truth: Sequence[float], h: Optional[float]) -> List[float]:
        """The measured outputs for the true ones, a sample h (s) after the last one.

        h is None at the first sample of a run (encoder speeds read 0 then).
        """
        if self.ideal:
            return list(truth)
        y = list(truth)
        if self.noisy:
            gauss = self.rng.gauss
            for (_, i, _), s in zip(NOISY, self.sigmas):
                n = gauss(0.0, 1.0)   # drawn even when s == 0: see the module docstring
                if s > 0.0:
                    y[i] += s * n
        if self.cpr:
            q = self.q
            cr, cl = math.floor(truth[PHI_R] / q), math.floor(truth[PHI_L] / q)
            y[PHI_R], y[PHI_L] = cr * q, cl * q
            if h is None:
                y[PHI_DOT_R] = y[PHI_DOT_L] = 0.0
            else:
                y[PHI_DOT_R] = (cr - self.counts[0]) * q / h
                y[PHI_DOT_L] = (cl - self.counts[1]) * q / h
            self.counts = (cr, cl)
        return y

    def get_state(self):
        v, key, g = self.rng.getstate()
        return {"rng": [v, list(key), g], "counts": list(self.counts)}

    def set_state(self, st) -> None:
        v, key, g = st["rng"]
        self.rng.setstate((int(v), tuple(int(k) for k in key), None if g is None else float(g)))
        self.counts = (int(st["counts"][0]), int(st["counts"][1]))

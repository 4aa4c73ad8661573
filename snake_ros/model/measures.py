"""
Locomotion measures of docs/model.md §6–7.

Speed of propulsion, slip factor (Eq. 21), CoM speed (Eqs. 29-30) and the point of
separation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .dynamics import default_dt, SnakeSimulation
from .gait import SerpenoidGait
from .params import FrictionZones, GaitParams, RobotParams
# The slip factor and the separation rule live where the controller can load them without
# the physics; they stay importable from here.
from .separation import find_separation, NO_PLATEAU_SLIP, SEPARATION_THRESHOLD_PP, slip_factor
from .validation import check_count, check_range


@dataclass(frozen=True)
class CycleResult:
    """Measures over the measured cycle for one (μ, ω)."""

    omega: float            # rad/s
    celerity: float         # c, m/s
    v1x: float              # |mean V_1x| over the cycle, m/s
    slip_percent: float     # Eq. 21, %
    com_speed: float        # D/T (Eqs. 29-30), m/s


def run_gait(robot: RobotParams, gait: GaitParams, omega: float, settle_cycles: int = 1,
             dt: float | None = None, zones: FrictionZones | None = None) -> CycleResult:
    """
    Simulate from rest for ``settle_cycles`` cycles, then measure one full cycle T = 2π/ω.

    At rest means η_1 = 0 with the joints on the gait from t = 0 (docs/model.md §6–7).
    """
    check_range('omega', omega, 0.0, low_open=True, units='rad/s')
    check_count('settle_cycles', settle_cycles, 0)
    serpenoid = SerpenoidGait(robot, gait)
    period = serpenoid.period(omega)
    dt = default_dt(omega) if dt is None else dt
    steps = max(int(round(period / dt)), 4)
    dt = period / steps          # a whole number of steps per cycle
    sim = SnakeSimulation(robot, zones, dt)
    q0, qd0, _ = serpenoid.joint_motion(0.0, omega)
    sim.reset(q0, qd0)
    settle_steps = settle_cycles * steps
    phase = omega * dt * np.arange(1, settle_steps + steps + 1)
    q, qd, qdd = serpenoid.joint_motion(phase, omega)
    if settle_steps:
        sim.advance(q[:settle_steps], qd[:settle_steps], qdd[:settle_steps])
    com_start = sim.com()
    v1x_start = sim.eta[0]
    record = sim.advance(q[settle_steps:], qd[settle_steps:], qdd[settle_steps:])
    com_end = sim.com()
    # Trapezoidal cycle mean of V_1x, including the sample at the start of the cycle.
    v1x_samples = np.concatenate(([v1x_start], record.eta[:, 0]))
    mean_v1x = float(np.sum(v1x_samples[1:] + v1x_samples[:-1]) / (2.0 * steps))
    v1x = abs(mean_v1x)
    celerity = serpenoid.celerity(omega)
    com_speed = float(np.hypot(*(com_end - com_start))) / period           # Eqs. 29-30
    return CycleResult(omega, celerity, v1x, slip_factor(celerity, v1x), com_speed)


__all__ = ['NO_PLATEAU_SLIP', 'SEPARATION_THRESHOLD_PP', 'CycleResult', 'find_separation',
           'run_gait', 'slip_factor']

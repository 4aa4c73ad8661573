"""
Locomotion measures of docs/model.md §6–7.

Speed of propulsion, slip factor (Eq. 21), CoM speed (Eqs. 29-30) and the point of
separation.
"""

from __future__ import annotations

from dataclasses import dataclass

from .params import FrictionZones, GaitParams, RobotParams
from .runner import GaitRunner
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
    The step is ``dt`` (default ``default_dt(ω)``) rounded to a whole number of steps per
    cycle; the stepping is ``runner.GaitRunner``'s.
    """
    check_range('omega', omega, 0.0, low_open=True, units='rad/s')
    check_count('settle_cycles', settle_cycles, 0)
    run = GaitRunner(robot, gait, zones)
    run.hold(omega, dt)
    for _ in range(settle_cycles):
        run.cycle()
    measure = run.cycle()
    return CycleResult(omega, measure.celerity, measure.v1x, measure.slip_percent,
                       measure.com_speed)


__all__ = ['NO_PLATEAU_SLIP', 'SEPARATION_THRESHOLD_PP', 'CycleResult', 'find_separation',
           'run_gait', 'slip_factor']

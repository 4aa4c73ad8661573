"""
Adaptation strategies of the paper's Section 3: the ω of the next undulation cycle.

A strategy gets one completed cycle at a time (``CycleMeasurement``: ω and c in use,
cycle-mean forward head speed) and answers with the ω for the next cycle and a state
name (``Decision``).  It judges the cycle by the slip factor ε of Eq. 21 only; it is
never told μ.  Pure Python (no rclpy): the adaptation node, ``snake-adapt`` and the
tests drive the same classes.

- ``RampAndHold``: the paper's strategy in its simplest form: raise ω step
  by step while ε stays on its low-frequency plateau, hold once it departs.
- ``GroundAdaptiveController``: learns the plateau, brackets the point of
  separation (geometric growth, then bisection helped by speed matching), holds it
  within a tolerance and re-finds it when the ground changes.
- ``FastestGait``: tunes the winding angle α_o as well as ω, for the fastest
  no-slip gait (``fastest_gait``).
- ``FixedOmega``: a constant ω, the baseline of the efficiency comparison.

Units: ω in rad/s, c and speeds in m/s, ε and its thresholds in percent (pp).
"""

from __future__ import annotations

import math
from typing import Optional

from .fastest_gait import FastestGait
from .ground_adaptive import GroundAdaptiveController
from .strategy_base import CycleMeasurement, Decision, LOGGER, Strategy
from ..model.separation import SEPARATION_THRESHOLD_PP
from ..model.validation import check_count, check_positive, choice_reason

__all__ = ['CycleMeasurement', 'Decision', 'FastestGait', 'FixedOmega',
           'GroundAdaptiveController', 'LOGGER',
           'RampAndHold', 'STRATEGIES', 'Strategy', 'make_strategy']


class FixedOmega(Strategy):
    """Always the same ω (the baseline of the efficiency comparison)."""

    name = 'fixed'

    def __init__(self, *, omega: Optional[float] = None, **kwargs):
        super().__init__(**kwargs)
        if omega is not None:
            self.reset(omega)

    def _decide(self, measurement, slip):
        return self._omega, 'fixed'


class RampAndHold(Strategy):
    """
    The paper's ramp (Sect. 3), simplest form.

    After ``settle_cycles`` ignored cycles at each ω, the first cycle gives the
    plateau; while ε stays within ``threshold_pp`` of it, ω rises by ``omega_step``;
    when it departs, ω goes back to the last ω on the plateau and stays there.
    """

    name = 'ramp_and_hold'
    handles_settling = True       # its own settle_cycles

    def __init__(self, *, omega_step: float = math.radians(20.0), settle_cycles: int = 1,
                 threshold_pp: float = SEPARATION_THRESHOLD_PP, **kwargs):
        self.omega_step = check_positive('omega_step', omega_step, 'rad/s')
        self.settle_cycles = check_count('settle_cycles', settle_cycles, 0, 100)
        self.threshold_pp = check_positive('threshold_pp', threshold_pp, 'percentage points')
        super().__init__(**kwargs)

    def _restart(self, omega):
        self.plateau = None
        self._to_settle = self.settle_cycles
        self._last_on_plateau = None

    def _set(self, omega, state):
        if omega != self._omega:
            self._to_settle = self.settle_cycles
        return omega, state

    def _decide(self, m, slip):
        if self._state == 'holding':
            return self._omega, 'holding'
        if self._to_settle > 0:
            self._to_settle -= 1
            return self._omega, 'ramping'
        if self.plateau is None:
            self.plateau = slip
        if slip > self.plateau + self.threshold_pp:
            return self._set(self._last_on_plateau or self._omega, 'holding')
        self._last_on_plateau = self._omega
        if self._omega >= self.omega_max:
            return self._omega, 'holding'
        return self._set(min(self._omega + self.omega_step, self.omega_max), 'ramping')


STRATEGIES = {
    RampAndHold.name: RampAndHold,
    GroundAdaptiveController.name: GroundAdaptiveController,
    FastestGait.name: FastestGait,
    FixedOmega.name: FixedOmega,
}


def make_strategy(name: str, **kwargs) -> Strategy:
    """Return the strategy called ``name`` (a key of ``STRATEGIES``)."""
    reason = choice_reason('strategy', name, STRATEGIES)
    if reason:
        raise ValueError(reason)
    cls = STRATEGIES[name]
    try:
        return cls(**kwargs)
    except TypeError as error:
        raise ValueError(f'strategy {name!r}: {error}') from None

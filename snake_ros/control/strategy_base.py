"""
What every adaptation strategy shares: the cycle it is given, its answer, the checks.

``CycleMeasurement`` is one completed undulation cycle, ``Decision`` the ω (and, for a
strategy that tunes it, the winding angle α_o) for the next one and a state name;
``Strategy`` checks both and keeps the commanded ω.  The
strategies themselves are in ``strategy`` (and ``ground_adaptive``).
Units: ω in rad/s, α_o in rad, c and speeds in m/s, ε in percent.
"""

from __future__ import annotations

from dataclasses import dataclass
import logging
import math
from typing import Callable, Optional

from ..model.params import OMEGA_MAX, OMEGA_START
from ..model.separation import slip_factor
from ..model.validation import check_positive, check_range, range_reason

LOGGER = logging.getLogger('snake_ros.strategy')  # the documented logger name


@dataclass(frozen=True)
class CycleMeasurement:
    """One complete undulation cycle."""

    time: float        # end of the cycle, s
    omega: float       # ω in use during the cycle, rad/s
    celerity: float    # c = ω/k, m/s (Eq. 13)
    v1x: float         # cycle-mean forward head speed, m/s (+ = head-first)
    com_speed: float = math.nan       # |CoM displacement| / T over the cycle, m/s
    winding_angle: float = math.nan   # α_o in use during the cycle, rad (nan: not known)


@dataclass(frozen=True)
class Decision:
    """What a strategy wants for the next cycle."""

    omega: float       # rad/s
    state: str         # e.g. 'ramping', 'bracketing', 'holding', 'recovering', 'no_grip'
    winding_angle: Optional[float] = None   # α_o wanted (rad); None: leave it as it is


def measurement_reason(m) -> Optional[str]:
    """Say why cycle ``m`` cannot be judged (a field not finite, ω or c not > 0), or None."""
    checks = [(field, None, units) for field, units in (
        ('time', 's'), ('omega', 'rad/s'), ('celerity', 'm/s'), ('v1x', 'm/s'))]
    checks += [('omega', 0.0, 'rad/s'), ('celerity', 0.0, 'm/s')]
    for field, low, units in checks:
        reason = range_reason(field, getattr(m, field, None), low, low_open=True, units=units)
        if reason:
            return reason
    return None


class Strategy:
    """
    Base class: checks the inputs and keeps the commanded ω.

    ``update`` ignores a cycle with a non-finite field, ω ≤ 0 or c ≤ 0, with a
    warning through ``logging`` (logger ``snake_ros.strategy``) and the optional
    ``on_warning(text)`` callback, and repeats the previous decision.
    """

    name = 'strategy'
    # True: the strategy judges the cycles right after a change of ω itself, so the
    # caller should hand it every cycle (adaptation node: settle_cycles 0).
    handles_settling = False

    def __init__(self, *, omega_start: float = OMEGA_START,
                 omega_min: float = OMEGA_START, omega_max: float = OMEGA_MAX,
                 on_warning: Optional[Callable[[str], None]] = None):
        self.omega_min = check_positive('omega_min', omega_min, 'rad/s')
        self.omega_max = check_range('omega_max', omega_max, self.omega_min, units='rad/s')
        self.omega_start = check_range('omega_start', omega_start, self.omega_min,
                                       self.omega_max, units='rad/s')
        if on_warning is not None and not callable(on_warning):
            raise ValueError(f'on_warning = {on_warning!r} is not allowed: must be callable')
        self._on_warning = on_warning
        self.ignored_cycles = 0
        self.reset(self.omega_start)

    # -- interface
    def reset(self, omega: Optional[float] = None) -> Decision:
        """Forget what was learned and start again from ``omega`` (default omega_start)."""
        omega = self.omega_start if omega is None else check_range(
            'omega', omega, self.omega_min, self.omega_max, units='rad/s')
        self._omega = omega
        self._state = 'starting'
        self._restart(omega)
        return self.decision

    def update(self, measurement: CycleMeasurement) -> Decision:
        """Take one completed cycle; return the ω for the next one."""
        reason = measurement_reason(measurement)
        if reason:
            self.ignored_cycles += 1
            self._warn(f'{self.name}: cycle ignored, {reason} ({self.ignored_cycles} ignored)')
            return self.decision
        slip = slip_factor(measurement.celerity, measurement.v1x)              # Eq. 21
        omega, state = self._decide(measurement, slip)
        self._omega = min(max(float(omega), self.omega_min), self.omega_max)
        self._state = state
        return self.decision

    @property
    def omega(self) -> float:
        """Return the ω (rad/s) the strategy wants now."""
        return self._omega

    @property
    def state(self) -> str:
        return self._state

    @property
    def winding_angle(self) -> Optional[float]:
        """Return the α_o (rad) the strategy wants now, None for a strategy of ω alone."""
        return None

    @property
    def decision(self) -> Decision:
        return Decision(self._omega, self._state, self.winding_angle)

    # -- for subclasses
    def _restart(self, omega: float) -> None:
        """Clear the learned state (called by reset)."""

    def _decide(self, measurement: CycleMeasurement, slip: float):
        """Return (omega, state) for a valid cycle with slip factor ``slip`` (%)."""
        raise NotImplementedError

    def _warn(self, text: str) -> None:
        LOGGER.warning(text)
        if self._on_warning is not None:
            self._on_warning(text)

"""Adaptation strategies of the paper's Section 3: the ω of the next undulation cycle.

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
- ``FixedOmega``: a constant ω, the baseline of the efficiency comparison.

Units: ω in rad/s, c and speeds in m/s, ε and its thresholds in percent (pp).
"""

from __future__ import annotations

import logging
import math
from collections import deque
from dataclasses import dataclass
from typing import Callable, Optional

from ..model.separation import NO_PLATEAU_SLIP
from ..model.separation import SEPARATION_THRESHOLD_PP
from ..model.separation import slip_factor

LOGGER = logging.getLogger('snake_ros.strategy')  # the documented logger name

OMEGA_START = math.radians(20.0)    # rad/s, where the paper's sweep (and adaptation) starts
OMEGA_MIN = math.radians(20.0)      # rad/s
OMEGA_MAX = math.radians(3000.0)    # rad/s, the top of the paper's sweep

ON, OFF, WAIT = 'on', 'off', 'wait'  # verdicts on the ω being tried


@dataclass(frozen=True)
class CycleMeasurement:
    """One complete undulation cycle."""

    time: float        # end of the cycle, s
    omega: float       # ω in use during the cycle, rad/s
    celerity: float    # c = ω/k, m/s (Eq. 13)
    v1x: float         # cycle-mean forward head speed, m/s (+ = head-first)


@dataclass(frozen=True)
class Decision:
    """What a strategy wants for the next cycle."""

    omega: float       # rad/s
    state: str         # e.g. 'ramping', 'bracketing', 'holding', 'recovering', 'no_grip'


def _positive(name: str, value, units: str) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(f'{name} = {value!r} is not a number ({units})') from None
    if not (math.isfinite(number) and number > 0.0):
        raise ValueError(f'{name} = {value!r} is not allowed: must be in (0, inf) ({units})')
    return number


def _in_range(name: str, value, low: float, high: float, units: str,
              low_open: bool = False) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(f'{name} = {value!r} is not a number ({units})') from None
    too_low = number <= low if low_open else number < low
    if not math.isfinite(number) or too_low or number > high:
        left = '(' if low_open else '['
        raise ValueError(f'{name} = {value!r} is not allowed: must be in '
                         f'{left}{low:g}, {high:g}] ({units})')
    return number


def _count(name: str, value, low: int, high: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise ValueError(f'{name} = {value!r} is not allowed: must be an integer in '
                         f'[{low}, {high}]')
    return value


class Strategy:
    """Base class: checks the inputs and keeps the commanded ω.

    ``update`` ignores a cycle with a non-finite field, ω ≤ 0 or c ≤ 0, with a
    warning through ``logging`` (logger ``snake_ros.strategy``) and the optional
    ``on_warning(text)`` callback, and repeats the previous decision.
    """

    name = 'strategy'
    # True: the strategy judges the cycles right after a change of ω itself, so the
    # caller should hand it every cycle (adaptation node: settle_cycles 0).
    handles_settling = False

    def __init__(self, *, omega_start: float = OMEGA_START, omega_min: float = OMEGA_MIN,
                 omega_max: float = OMEGA_MAX,
                 on_warning: Optional[Callable[[str], None]] = None):
        self.omega_min = _positive('omega_min', omega_min, 'rad/s')
        self.omega_max = _in_range('omega_max', omega_max, self.omega_min, math.inf, 'rad/s')
        self.omega_start = _in_range('omega_start', omega_start, self.omega_min,
                                     self.omega_max, 'rad/s')
        if on_warning is not None and not callable(on_warning):
            raise ValueError(f'on_warning = {on_warning!r} is not allowed: must be callable')
        self._on_warning = on_warning
        self.ignored_cycles = 0
        self.reset(self.omega_start)

    # -- interface
    def reset(self, omega: Optional[float] = None) -> Decision:
        """Forget what was learned and start again from ``omega`` (default omega_start)."""
        omega = self.omega_start if omega is None else _in_range(
            'omega', omega, self.omega_min, self.omega_max, 'rad/s')
        self._omega = omega
        self._state = 'starting'
        self._restart(omega)
        return self.decision

    def update(self, measurement: CycleMeasurement) -> Decision:
        """Take one completed cycle; return the ω for the next one."""
        reason = self._bad_input(measurement)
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
        """The ω (rad/s) the strategy wants now."""
        return self._omega

    @property
    def state(self) -> str:
        return self._state

    @property
    def decision(self) -> Decision:
        return Decision(self._omega, self._state)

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

    @staticmethod
    def _bad_input(m) -> Optional[str]:
        for field, units in (('time', 's'), ('omega', 'rad/s'), ('celerity', 'm/s'),
                             ('v1x', 'm/s')):
            value = getattr(m, field, None)
            try:
                number = float(value)
            except (TypeError, ValueError):
                return f'{field} = {value!r} is not a number ({units})'
            if not math.isfinite(number):
                return f'{field} = {value!r} is not a finite number ({units})'
        if m.omega <= 0.0:
            return f'omega = {m.omega!r} is not allowed: must be in (0, inf) (rad/s)'
        if m.celerity <= 0.0:
            return f'celerity = {m.celerity!r} is not allowed: must be in (0, inf) (m/s)'
        return None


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
    """The paper's ramp (Sect. 3), simplest form.

    After ``settle_cycles`` ignored cycles at each ω, the first cycle gives the
    plateau; while ε stays within ``threshold_pp`` of it, ω rises by ``omega_step``;
    when it departs, ω goes back to the last ω on the plateau and stays there.
    """

    name = 'ramp_and_hold'
    handles_settling = True       # its own settle_cycles

    def __init__(self, *, omega_step: float = math.radians(20.0), settle_cycles: int = 1,
                 threshold_pp: float = SEPARATION_THRESHOLD_PP, **kwargs):
        self.omega_step = _positive('omega_step', omega_step, 'rad/s')
        self.settle_cycles = _count('settle_cycles', settle_cycles, 0, 100)
        self.threshold_pp = _positive('threshold_pp', threshold_pp, 'percentage points')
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


class GroundAdaptiveController(Strategy):
    """Finds and holds the point of separation, and re-finds it when the ground changes.

    Slip thresholds are relative to the plateau P, learned online as the median of
    the cycles found on it (no value is assumed; ε above ``no_grip_slip`` is no
    plateau at all).  The excess e = ε − P at the ω being tried gives a verdict: on
    (e ≤ ``target_pp``), off, or wait for another cycle.  The first cycle after a
    change of ω (the settle cycle) is biased: high when the robot has to speed up,
    low when it has to slow down; it counts only when its bias cannot have caused
    what it shows (high-biased yet on, low-biased yet off).  Later cycles count, with
    a transient decaying by ``transient_ratio`` per cycle still to come; after
    ``max_settle_cycles`` the last one decides.

    - ramping: ω × ``growth`` per on-verdict until one is off; a trusted on-cycle
      whose slip already creeps ``edge_pp`` above P means separation is close, so the
      next steps are one ``tolerance``;
    - bracketing: between the highest on and the lowest off ω until they are within
      ``tolerance``: geometric bisection, one tolerance from the near end when the
      slip there is near the threshold, or, from a cycle that clearly slips, speed
      matching: the ω whose no-slip speed c (1 − P) is the speed the robot actually
      makes (Eq. 20);
    - holding: at the highest on ω.  Two cycles above P + ``band_pp`` in a row mean
      the ground got slipperier: recovering, by speed matching downward (at least
      one tolerance, at most one growth factor per step).  One such cycle alone is
      ignored.  Three cycles between target and band step down one tolerance;
    - probing: after ``probe_interval`` cycles on the plateau, or at once when the
      slip drops below the slip it held at (by ``probe_drop_pp``, or by half the
      excess it held at when that is less, at least 0.03 pp), one cycle at ω × (1 +
      ``probe_step``).  No higher slip than at the hold means grippier ground
      (ramping again, by ``probe_growth``); higher but still on moves the hold up
      there; off goes back to the hold and doubles the interval, up to
      ``probe_interval_max``;
    - no_grip: no plateau even at omega_min (μ = 0): stays at omega_min, reports it,
      and ramps again when the grip comes back.  It never runs to omega_max on a
      ground that does not propel it.
    """

    name = 'ground_adaptive'
    handles_settling = True

    def __init__(self, *, growth: float = 2.0, probe_growth: float = 1.4,
                 tolerance: float = 0.05, target_pp: float = 0.5,
                 band_pp: float = SEPARATION_THRESHOLD_PP, probe_step: float = 0.04,
                 probe_interval: int = 4, probe_interval_max: int = 8,
                 probe_drop_pp: float = 0.15, edge_pp: float = 0.15,
                 transient_ratio: float = 0.3, max_settle_cycles: int = 4,
                 omega_tolerance: float = 0.02, no_grip_slip: float = NO_PLATEAU_SLIP,
                 **kwargs):
        self.growth = _in_range('growth', growth, 1.0, 100.0, '1', low_open=True)
        self.probe_growth = _in_range('probe_growth', probe_growth, 1.0, 100.0, '1',
                                      low_open=True)
        self.tolerance = _in_range('tolerance', tolerance, 0.0, 1.0, '1', low_open=True)
        self.band_pp = _positive('band_pp', band_pp, 'percentage points')
        self.target_pp = _in_range('target_pp', target_pp, 0.0, self.band_pp,
                                   'percentage points, at most band_pp', low_open=True)
        self.probe_step = _in_range('probe_step', probe_step, 0.0, 10.0, '1', low_open=True)
        self.probe_interval = _count('probe_interval', probe_interval, 1, 10000)
        self.probe_interval_max = _count('probe_interval_max', probe_interval_max,
                                         self.probe_interval, 10000)
        self.probe_drop_pp = _positive('probe_drop_pp', probe_drop_pp, 'percentage points')
        self.edge_pp = _in_range('edge_pp', edge_pp, 0.0, self.target_pp,
                                 'percentage points, at most target_pp')
        self.transient_ratio = _in_range('transient_ratio', transient_ratio, 0.0, 0.95, '1')
        self.max_settle_cycles = _count('max_settle_cycles', max_settle_cycles, 2, 100)
        self.omega_tolerance = _in_range('omega_tolerance', omega_tolerance, 0.0, 0.5, '1',
                                         low_open=True)
        self.no_grip_slip = _in_range('no_grip_slip', no_grip_slip, 0.0, 100.0, '%',
                                      low_open=True)
        super().__init__(**kwargs)

    # ------------------------------------------------------------ state

    def _restart(self, omega):
        self._mode = 'starting'
        self._label = 'starting'
        self._samples = deque(maxlen=7)      # slip factors found on the plateau, %
        self.plateau = None                  # P, %
        self._plateau_omega = None           # ω of the first plateau cycle
        self._plateau_confirmed = False
        self.lo = None                       # highest ω found on (rad/s)
        self.hi = None                       # lowest ω found off (rad/s)
        self._readings = []                  # slip factors at the ω being tried
        self._speeds = []                    # |v1x| of those cycles
        self._bias = 1                       # +1 settle cycle biased high, -1 low, 0 neither
        self._changed = True                 # the ω being tried is a new one
        self._mismatches = 0
        self._last_speed = None
        self._speed_history = deque(maxlen=2)   # |v1x| of the last cycles, any ω
        self._wavenumber = None              # k = ω / c (1/m)
        self._ramp_growth = self.growth
        self._probe_wait = self.probe_interval
        self._hold_omega = None
        self._descend_from = None
        self._hold_ref = None
        self._hold_ref_cycles = 0
        self._hold_on = 0
        self._suspect = 0
        self._drift = 0
        self.cycles = 0                      # valid cycles seen
        self.changes = 0                     # changes of ω commanded

    @property
    def mode(self) -> str:
        return self._mode

    # ------------------------------------------------------------ helpers

    def _go(self, omega, mode, label=None):
        """Command ``omega`` (clamped) in ``mode``; a new ω starts a new trial."""
        omega = min(max(float(omega), self.omega_min), self.omega_max)
        self._mode = mode
        self._label = label or mode
        if abs(omega - self._omega) > 1e-9 * self._omega:
            self.changes += 1
            self._bias = self._settle_bias(omega)
            self._readings, self._speeds = [], []
            self._changed = True
        return omega, self._label

    def _stay(self):
        return self._omega, self._label

    def _settle_bias(self, omega_new):
        """Sign of the speed change the new ω asks of the robot (+1: speed up)."""
        if self._last_speed is None or self._wavenumber is None or self.plateau is None:
            return 1 if omega_new > self._omega else -1
        no_slip_speed = omega_new / self._wavenumber * (1.0 - self.plateau / 100.0)
        change = no_slip_speed - self._last_speed
        if abs(change) > 0.02 * no_slip_speed:
            return 1 if change > 0.0 else -1
        if len(self._speed_history) == 2:   # about matched: the robot's own trend goes on
            trend = self._speed_history[-1] - self._speed_history[-2]
            if abs(trend) > 0.002 * no_slip_speed:
                return 1 if trend > 0.0 else -1
        return 0

    def _speed_match(self, omega, slip):
        """ω whose no-slip speed c (1 − P) equals the speed made at ``omega`` (Eq. 20)."""
        return omega * (100.0 - slip) / (100.0 - self.plateau)

    def _verdict(self):
        """on / off / wait for the ω being tried, from its cycles so far."""
        excess = [s - self.plateau for s in self._readings]
        last = excess[-1]
        if len(excess) == 1:
            if not self._changed:
                return ON if last <= self.target_pp else OFF
            if self._bias > 0 and last <= self.target_pp:
                return ON        # biased high, and still on
            if self._bias < 0 and last > self.target_pp:
                return OFF       # biased low, and still off
            return WAIT
        if self._bias > 0 and last <= self.target_pp:
            return ON
        if self._bias < 0 and last > self.target_pp:
            return OFF
        # what the transient may still add, if it keeps decaying by transient_ratio a cycle
        rho = self.transient_ratio
        predicted = last + (last - excess[-2]) * rho / (1.0 - rho)
        if last <= self.target_pp and predicted <= self.target_pp:
            return ON
        if last > self.target_pp and predicted > self.target_pp:
            return OFF
        if len(excess) >= self.max_settle_cycles:
            return ON if last <= self.target_pp else OFF
        return WAIT

    def _bracketed(self, lo, hi):
        """The separation point is known within the tolerance."""
        return hi <= lo * (1.0 + self.tolerance) * (1.0 + 1e-9)

    def _near_edge(self, slip):
        """A trusted on-cycle whose slip already creeps above the plateau."""
        trusted = len(self._readings) >= 2 or not self._changed or self._bias <= 0
        return trusted and slip - self.plateau > self.edge_pp

    def _add_plateau_sample(self, slip):
        self._samples.append(slip)
        ordered = sorted(self._samples)
        n = len(ordered)
        self.plateau = ordered[n // 2] if n % 2 else 0.5 * (ordered[n // 2 - 1] + ordered[n // 2])

    def _hold(self, omega):
        if omega != self._hold_omega:
            self._hold_ref = None     # back from a probe, the slip held at still counts
            self._hold_ref_cycles = 0
        self._hold_omega = omega
        self._hold_on = 0
        self._suspect = 0
        self._drift = 0
        return self._go(omega, 'holding')

    def _bracket_next(self, verdict, slip):
        lo, hi = self.lo, self.hi
        if self._bracketed(lo, hi):
            return self._hold(lo)
        ratio = math.log(hi / lo)
        candidate = math.sqrt(lo * hi)
        if verdict == ON and self._near_edge(slip):
            # just below separation: one tolerance up settles the bracket either way
            candidate = min(candidate, lo * (1.0 + self.tolerance))
        if verdict == OFF and slip - self.plateau <= 2.0 * self.band_pp:
            # just above separation: one tolerance down settles the bracket either way
            candidate = max(candidate, hi / (1.0 + self.tolerance))
        if verdict == OFF and slip - self.plateau >= 3.0 * self.band_pp:
            # clearly slipping: the speed it makes points near separation (Eq. 20)
            matched = self._speed_match(self._omega, slip)
            if lo < matched < hi:
                # keep at least a fifth of the bracket on either side
                low, high = lo * math.exp(0.2 * ratio), lo * math.exp(0.8 * ratio)
                candidate = min(max(matched, low), high)
        return self._go(candidate, 'bracketing')

    def _recover(self, slip):
        """Off at the current ω with no known good ω below: speed-match downward."""
        self.hi = self._omega
        self.lo = None
        if self._omega <= self.omega_min * (1.0 + 1e-9):
            return self._go(self.omega_min, 'no_grip')
        matched = self._speed_match(self._omega, slip)
        # at least one tolerance down, at most one growth factor
        omega = min(max(matched, self._omega / self.growth), self._omega / (1.0 + self.tolerance))
        return self._go(omega, 'recovering')

    # ------------------------------------------------------------ decision

    def _decide(self, m, slip):
        if abs(m.omega - self._omega) > self.omega_tolerance * self._omega:
            # A cycle at another ω (the gait has not taken our ω yet): not ours to judge.
            self._mismatches += 1
            if self._mismatches < 3:
                return self._stay()
            self._warn(f'{self.name}: the gait stays at omega = {m.omega:.4g} rad/s, not '
                       f'{self._omega:.4g} rad/s; going on from there')
            self._omega = m.omega
            self._readings, self._speeds, self._changed = [], [], True
        self._mismatches = 0
        self.cycles += 1
        speed = abs(m.v1x)
        self._wavenumber = m.omega / m.celerity
        self._readings.append(slip)
        self._speeds.append(speed)
        self._last_speed = speed
        self._speed_history.append(speed)
        return getattr(self, '_on_' + self._mode)(slip)

    def _on_starting(self, slip):
        if len(self._readings) < 2:
            return self._stay()                  # the first cycle from rest settles
        if slip > self.no_grip_slip:
            if self._omega > self.omega_min * (1.0 + 1e-9):
                return self._go(self.omega_min, 'starting', 'recovering')
            return self._go(self.omega_min, 'no_grip')
        self._add_plateau_sample(slip)
        self._plateau_omega = self._omega
        self.lo = self._omega
        return self._go(self._omega * self._ramp_growth, 'ramping')

    def _on_no_grip(self, slip):
        if len(self._readings) < 2 and self._changed:
            return self._stay()
        if self.plateau is None:
            if slip > self.no_grip_slip:
                return self._stay()
            self._add_plateau_sample(slip)
            self._plateau_omega = self._omega
        elif slip - self.plateau > self.band_pp:
            return self._stay()
        self.lo, self.hi = self._omega, None
        self._ramp_growth = self.growth
        return self._go(self._omega * self._ramp_growth, 'ramping')

    def _on_ramping(self, slip):
        verdict = self._verdict()
        if verdict == WAIT:
            return self._stay()
        if verdict == ON:
            self.lo = self._omega
            if self.hi is None or self._omega <= 0.75 * self.hi:
                self._add_plateau_sample(slip)
            if self._plateau_omega is not None and self._omega >= 1.5 * self._plateau_omega:
                self._plateau_confirmed = True
            if self.hi is not None and self._bracketed(self.lo, self.hi):
                return self._hold(self.lo)
            if self._omega >= self.omega_max * (1.0 - 1e-9):
                return self._hold(self.omega_max)
            if self._near_edge(slip):
                # slip already creeps up: separation is close, go in tolerance steps
                target = self._omega * (1.0 + self.tolerance)
            else:
                target = self._omega * self._ramp_growth
            if self.hi is not None:
                target = min(target, math.sqrt(self.lo * self.hi))
            return self._go(target, 'ramping')
        self.hi = self._omega
        if not self._plateau_confirmed and self._plateau_omega is not None \
                and self._plateau_omega > self.omega_min * (1.0 + 1e-9):
            # Off one step above the only plateau cycle: that cycle may itself have been
            # past separation (started too fast).  Look below before trusting it.
            self._descend_from = self._plateau_omega
            return self._go(self._plateau_omega / self.growth, 'descending')
        if self.lo is None:
            return self._recover(slip)
        return self._bracket_next(OFF, slip)

    def _on_descending(self, slip):
        n = len(self._readings)
        settled = n >= 2 and abs(self._readings[-1] - self._readings[-2]) <= 0.5 * self.target_pp
        if not (settled or n >= self.max_settle_cycles):
            return self._stay()
        if slip < self.plateau - self.target_pp:
            # Lower slip down here: the 'plateau' above was past separation.
            self.hi = self._descend_from
            self._samples.clear()
            self._add_plateau_sample(slip)
            self._plateau_omega = self._omega
            self.lo = self._omega
            if self._omega <= self.omega_min * (1.0 + 1e-9):
                self._plateau_confirmed = True
                return self._bracket_next(ON, slip)
            self._descend_from = self._omega
            return self._go(self._omega / self.growth, 'descending')
        self._plateau_confirmed = True
        self._add_plateau_sample(slip)
        if self.lo is None or self.lo < self._omega:
            self.lo = self._omega
        return self._bracket_next(ON, slip)

    def _on_bracketing(self, slip):
        verdict = self._verdict()
        if verdict == WAIT:
            return self._stay()
        if verdict == ON:
            self.lo = self._omega
            if self._omega <= 0.75 * self.hi:
                self._add_plateau_sample(slip)
        else:
            self.hi = self._omega
        return self._bracket_next(verdict, slip)

    def _on_recovering(self, slip):
        verdict = self._verdict()
        if verdict == WAIT:
            return self._stay()
        if verdict == OFF:
            return self._recover(slip)
        self.lo = self._omega
        return self._bracket_next(ON, slip)

    def _on_probing(self, slip):
        # One cycle decides.  Slip no higher than at the hold (its bias is high, so this
        # is conclusive) means grippier ground; anything else goes back to the hold at
        # once, so a probe costs one cycle.
        reference = self._hold_ref if self._hold_ref is not None else 0.0
        excess = slip - self.plateau
        if self.target_pp >= excess > reference + self.probe_drop_pp:
            # Slip rose but stays on: the hold was deeper than it need be.  Hold here.
            return self._hold(self._omega)
        if excess <= min(self.target_pp, reference + self.probe_drop_pp):
            # The ground got grippier (or the old bracket was wrong): ramp again.
            self.lo, self.hi = self._omega, None
            self._ramp_growth = self.probe_growth
            self._probe_wait = self.probe_interval
            if self._omega >= self.omega_max * (1.0 - 1e-9):
                return self._hold(self.omega_max)
            return self._go(self._omega * self._ramp_growth, 'ramping')
        self.hi = self._omega
        self._probe_wait = min(2 * self._probe_wait, self.probe_interval_max)
        return self._hold(self._hold_omega)

    def _on_holding(self, slip):
        excess = slip - self.plateau
        if self._changed and len(self._readings) == 1:
            # Settle cycle of the move to the hold: only a conclusive 'off' counts.
            if not (self._bias < 0 and excess > self.band_pp):
                return self._stay()
        if excess > self.band_pp:
            self._suspect += 1
            self._drift = 0
            if self._suspect >= 2:
                self._probe_wait = self.probe_interval
                return self._recover(slip)
            return self._stay()           # one odd cycle is not a new ground
        self._suspect = 0
        if excess > self.target_pp:
            self._drift += 1
            if self._drift >= 3:          # crept off the plateau: one tolerance lower
                self.hi = self._omega
                self.lo = None
                return self._go(self._omega / (1.0 + self.tolerance), 'recovering')
            return self._stay()
        self._drift = 0
        self._hold_on += 1
        if self._hold_ref_cycles < 2:     # the excess it holds at, from its first cycles
            self._hold_ref = excess if self._hold_ref is None else max(self._hold_ref, excess)
            self._hold_ref_cycles += 1
        probe_omega = self._omega * (1.0 + self.probe_step)
        if probe_omega > self.omega_max * (1.0 + 1e-9):
            return self._stay()
        # slip fell below what it held at: the ground may be grippier.  The drop asked
        # for is probe_drop_pp, or half the excess held at when that is smaller (a
        # hold deep on the plateau has little to drop), but at least 0.03 pp.
        drop = max(0.03, min(self.probe_drop_pp, 0.5 * self._hold_ref))
        dropped = self._hold_ref_cycles >= 2 and excess < self._hold_ref - drop
        if dropped or self._hold_on >= self._probe_wait:
            if dropped:
                self._probe_wait = self.probe_interval
            self._hold_on = 0
            return self._go(probe_omega, 'probing')
        return self._stay()


STRATEGIES = {
    RampAndHold.name: RampAndHold,
    GroundAdaptiveController.name: GroundAdaptiveController,
    FixedOmega.name: FixedOmega,
}


def make_strategy(name: str, **kwargs) -> Strategy:
    """The strategy called ``name`` ('ramp_and_hold', 'ground_adaptive' or 'fixed')."""
    try:
        cls = STRATEGIES[name]
    except (KeyError, TypeError):
        raise ValueError(f'strategy = {name!r} is not allowed: must be one of '
                         f'{sorted(STRATEGIES)}') from None
    try:
        return cls(**kwargs)
    except TypeError as error:
        raise ValueError(f'strategy {name!r}: {error}') from None

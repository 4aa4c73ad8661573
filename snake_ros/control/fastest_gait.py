"""
The fastest gait: the winding angle α_o and the ω that make the robot fastest without slip.

It is told per cycle what the adaptation node measures: ω, c, the cycle-mean head speed
V1x (so the slip factor ε) and the CoM speed over the cycle; never μ.

- ω at a given α_o follows the ground-adaptive rule: the highest ω whose steady slip
  stays within ``target_pp`` of the plateau P.  It gets there by a slip-regulated ramp:
  each cycle ω goes to the ω whose no-slip speed, less ``ramp_pp`` of slip, is the speed
  the robot makes (speed matching, Eq. 20), so the robot accelerates as fast as
  ``ramp_pp`` of excess slip lets it; when its speed stops growing the ramp is at
  separation, and ω comes down to the last ω whose *settled* slip is within target.
- A cycle mean is settled when two cycles agree within ``settle_pp`` of slip and
  ``settle_rel`` of speed.  Small amplitudes build speed slowly (about 30 cycles at
  α_o = 10° from rest), so no verdict and no comparison of two gaits is made on a cycle
  that has not settled.
- α_o: bracketing from the start angle by factors of ``alpha_step`` (toward smaller
  angles first) within [``alpha_min``, ``alpha_max``], until the settled speed at the
  held ω falls, then golden-section steps (in log α_o) until the bracket is within
  ``alpha_tolerance``.  At a new α_o the ω search starts from ω_held (α_prev/α)^½ less a
  margin: the lateral load at separation grows like α_o ω², friction stays.
- holding: the fastest (α_o, ω) found.  A slip that falls ``drop_pp`` below the slip
  held at, or every ``probe_interval`` cycles (doubling up to ``probe_interval_max``
  while nothing is found), the ramp runs again: grippier ground.
- a change of ground: a cycle ``jump_pp`` above P while the speed falls (or while
  holding, returning or recovering), two ``band_pp`` above it while holding, or three
  cycles of slip creeping up past ``band_pp`` while the speed falls: ω drops at once to
  the ω whose no-slip speed is the speed made, scaled by the last cycle's fall of speed
  and no higher than the last ω within ``band_pp`` scaled by the speed since; it then
  tracks the slowing robot until the slip is within ``target_pp``.  Unless the spike
  came from a ramp past separation and the robot is less than ``ground_drop`` slower
  than before it, the ground is new: the α_o search starts again from the angle in use.
- a cycle of another ω (beyond ``omega_tolerance``) or winding angle than the one
  commanded is not judged, up to two in a row (the gait has not taken the command yet).

Units: ω in rad/s, α_o in rad, speeds in m/s, slip in percent (pp: percentage points).
"""

from __future__ import annotations

from collections import deque
import math
from typing import Optional

from .strategy_base import Strategy
from ..model.params import GaitParams
from ..model.separation import NO_PLATEAU_SLIP, SEPARATION_THRESHOLD_PP
from ..model.validation import check_count, check_range

GOLDEN = (3.0 - math.sqrt(5.0)) / 2.0     # 0.382: the golden-section step


class FastestGait(Strategy):
    """Search α_o and ω for the fastest no-slip gait, hold it, re-adapt ω on new ground."""

    name = 'fastest_gait'
    handles_settling = True

    def __init__(self, *, winding_angle_start: float = GaitParams.winding_angle,
                 alpha_min: float = math.radians(3.0), alpha_max: float = math.radians(45.0),
                 alpha_step: float = 0.7, alpha_tolerance: float = 0.25,
                 target_pp: float = 0.5, ramp_pp: float = 3.0,
                 band_pp: float = SEPARATION_THRESHOLD_PP, jump_pp: float = 5.0,
                 drop_pp: float = 0.15, settle_pp: float = 0.05, settle_rel: float = 0.002,
                 max_settle_cycles: int = 60, tolerance: float = 0.03,
                 start_growth: float = 2.0, max_step: float = 1.5, margin: float = 0.85,
                 probe_interval: int = 40, probe_interval_max: int = 160,
                 ground_drop: float = 0.1, omega_tolerance: float = 0.02,
                 no_grip_slip: float = NO_PLATEAU_SLIP, **kwargs):
        half_pi = 0.5 * math.pi
        self.alpha_max = check_range('alpha_max', alpha_max, 0.0, half_pi, low_open=True,
                                     high_open=True, units='rad, in (0, pi/2)')
        self.alpha_min = check_range('alpha_min', alpha_min, 0.0, self.alpha_max,
                                     low_open=True, units='rad, in (0, alpha_max]')
        self.winding_angle_start = check_range(
            'winding_angle_start', winding_angle_start, self.alpha_min, self.alpha_max,
            units='rad, from alpha_min to alpha_max')
        self.alpha_step = check_range('alpha_step', alpha_step, 0.1, 1.0, high_open=True,
                                      units='1')
        self.alpha_tolerance = check_range('alpha_tolerance', alpha_tolerance, 0.0, 10.0,
                                           low_open=True, units='1')
        pp = 'percentage points'
        self.band_pp = check_range('band_pp', band_pp, 0.0, 100.0, low_open=True, units=pp)
        self.target_pp = check_range('target_pp', target_pp, 0.0, self.band_pp,
                                     low_open=True, units=f'{pp}, at most band_pp')
        self.ramp_pp = check_range('ramp_pp', ramp_pp, self.target_pp, 50.0, low_open=True,
                                   units=f'{pp}, above target_pp')
        self.jump_pp = check_range('jump_pp', jump_pp, self.band_pp, 100.0,
                                   units=f'{pp}, at least band_pp')
        self.drop_pp = check_range('drop_pp', drop_pp, 0.0, 100.0, low_open=True, units=pp)
        self.settle_pp = check_range('settle_pp', settle_pp, 0.0, 100.0, low_open=True,
                                     units=pp)
        self.settle_rel = check_range('settle_rel', settle_rel, 0.0, 1.0, low_open=True,
                                      units='1')
        self.max_settle_cycles = check_count('max_settle_cycles', max_settle_cycles, 2, 10000)
        self.tolerance = check_range('tolerance', tolerance, 0.0, 1.0, low_open=True,
                                     units='1')
        self.start_growth = check_range('start_growth', start_growth, 1.0, 100.0,
                                        low_open=True, units='1')
        self.max_step = check_range('max_step', max_step, 1.0, 100.0, low_open=True,
                                    units='1')
        self.margin = check_range('margin', margin, 0.1, 1.0, units='1')
        self.probe_interval = check_count('probe_interval', probe_interval, 1, 100000)
        self.probe_interval_max = check_count('probe_interval_max', probe_interval_max,
                                              self.probe_interval, 100000)
        self.omega_tolerance = check_range('omega_tolerance', omega_tolerance, 0.0, 1.0,
                                           low_open=True, units='1')
        self.ground_drop = check_range('ground_drop', ground_drop, 0.0, 1.0, low_open=True,
                                       high_open=True, units='1')
        self.no_grip_slip = check_range('no_grip_slip', no_grip_slip, 0.0, 100.0,
                                        low_open=True, units='%')
        super().__init__(**kwargs)

    # ------------------------------------------------------------ state

    def _restart(self, omega):
        self._alpha = self.winding_angle_start
        self._mode = 'starting'
        self._label = 'starting'
        self._plateau = None            # P at the α_o in use, %
        self._slips = []                # slip factors at the (α_o, ω) in use, %
        self._speeds = []               # CoM speeds at the (α_o, ω) in use, m/s
        self._results = {}              # α_o -> (settled speed, ω held, P)
        self._search = 'bracket'        # α_o search: bracket, golden, done
        self._direction = -1            # bracketing toward smaller (-1) or larger (+1) α_o
        self._bracket = None            # (α_low, α_high) around the best, golden phase
        self._ramp_peak = 0.0           # best speed seen in the ramp, m/s
        self._stalls = 0
        self._high = 0                  # cycles in a row above P + band_pp (holding)
        self._hold_ref = None           # excess slip held at, pp
        self._hold_cycles = 0
        self._probe_wait = self.probe_interval
        self._good = None               # (ω, speed) of the last cycle within band_pp of P
        self._mismatches = 0            # cycles in a row of another gait than ours
        self._creep = 0                 # cycles in a row of slip creeping up, speed falling
        self._from_rest = True          # the first ramp, from rest
        self._recent = deque(maxlen=10)  # CoM speeds of the last cycles, m/s
        self._spike_ref = 0.0           # fastest of them before a spike, m/s
        self.cycles = 0

    @property
    def winding_angle(self) -> Optional[float]:
        return self._alpha

    @property
    def plateau(self) -> Optional[float]:
        """Return the slip plateau P (%) at the α_o in use, None until found."""
        return self._plateau

    @property
    def mode(self) -> str:
        return self._mode

    @property
    def results(self) -> dict:
        """Return {α_o: (settled CoM speed m/s, ω rad/s, P %)} of the α_o tried so far."""
        return dict(self._results)

    # ------------------------------------------------------------ helpers

    def _go(self, omega, mode, alpha=None, label=None):
        """Command ``omega`` (and ``alpha``) in ``mode``; a new gait starts a new trial."""
        omega = min(max(float(omega), self.omega_min), self.omega_max)
        new_alpha = alpha is not None and alpha != self._alpha
        if new_alpha or abs(omega - self._omega) > 1e-9 * self._omega:
            self._slips, self._speeds = [], []
        if new_alpha:
            self._alpha = alpha
        self._mode = mode
        self._label = label or mode
        return omega, self._label

    def _stay(self):
        return self._omega, self._label

    def _settled(self) -> bool:
        s, v = self._slips, self._speeds
        if len(s) >= self.max_settle_cycles:
            return True
        return (len(s) >= 2 and abs(s[-1] - s[-2]) <= self.settle_pp
                and abs(v[-1] - v[-2]) <= self.settle_rel * max(abs(v[-1]), 1e-9))

    def _matched(self, slip, excess_pp):
        """Return the ω whose no-slip speed less ``excess_pp`` over P is the speed made."""
        return self._omega * (100.0 - slip) / (100.0 - self._plateau - excess_pp)

    def _ramp(self, slip):
        """Start the slip-regulated ramp from here."""
        self._ramp_peak = 0.0
        self._stalls = 0
        return self._regulate(slip)

    def _regulate(self, slip):
        omega = self._matched(slip, self.ramp_pp)
        omega = min(max(omega, self._omega / self.max_step), self._omega * self.max_step)
        return self._go(omega, 'ramping')

    # ------------------------------------------------------------ decision

    def _decide(self, m, slip):
        alpha = m.winding_angle
        other_alpha = math.isfinite(alpha) and abs(alpha - self._alpha) > 1e-6 * self._alpha
        if other_alpha or abs(m.omega - self._omega) > self.omega_tolerance * self._omega:
            # A cycle of another gait (the gait has not taken ours yet): not ours to judge.
            self._mismatches += 1
            if self._mismatches < 3:
                return self._stay()
            self._warn(f'{self.name}: the gait stays at omega = {m.omega:.4g} rad/s, '
                       f'winding angle {alpha:.4g} rad, not {self._omega:.4g} rad/s, '
                       f'{self._alpha:.4g} rad; going on from there')
            self._omega = m.omega
            if math.isfinite(alpha):
                self._alpha = alpha
            self._slips, self._speeds = [], []
        self._mismatches = 0
        self.cycles += 1
        speed = m.com_speed if math.isfinite(m.com_speed) else abs(m.v1x)
        self._slips.append(slip)
        self._speeds.append(speed)
        reference = self._plateau if self._plateau is not None else self._previous_plateau
        if reference is not None and self._mode != 'starting':
            excess = slip - reference
            falling = len(self._recent) > 0 and speed < self._recent[-1]
            if self._mode != 'learning' and excess > self.jump_pp and (
                    falling or self._mode in ('recovering', 'returning', 'holding')):
                return self._spike(slip, speed)
            rising = bool(self._slips[-2:-1]) and slip > self._slips[-2]
            creeping = excess > self.band_pp and falling and rising
            self._creep = self._creep + 1 if creeping else 0
            if self._creep >= 3 and self._mode not in ('ramping', 'recovering'):
                return self._spike(slip, speed)     # slower ground, slowly: the slip creeps
            if excess <= self.band_pp:
                self._good = (self._omega, speed)
        self._recent.append(speed)
        return getattr(self, '_on_' + self._mode)(slip, speed)

    def _spike(self, slip, speed):
        """
        Slip ``jump_pp`` above P: slipperier ground (or a ramp past separation).

        ω drops at once to the ω whose no-slip speed is the speed made now, times the
        last cycle's fall of speed (the robot is still slowing down), and no higher than
        the last ω within ``band_pp`` scaled by the speed made now against the speed
        then (see ``_on_recovering`` for what follows).
        """
        if self._plateau is None:
            self._plateau = self._previous_plateau
        self._from_rest = False
        if self._mode != 'recovering':
            self._spike_ref = max(self._recent, default=speed)
            if self._mode != 'ramping':
                self._spike_ref = math.inf      # not a ramp past separation: new ground
        self._recent.append(speed)
        omega = self._matched(slip, 0.0)
        if len(self._recent) >= 2:
            omega *= min(1.0, self._recent[-1] / self._recent[-2])
        if self._good is not None:
            good_omega, good_speed = self._good
            omega = min(omega, good_omega * min(1.0, speed / max(good_speed, 1e-9)))
        return self._go(min(omega, self._omega), 'recovering')

    def _on_recovering(self, slip, speed):
        """After a spike: ω tracks the speed down until it stops falling, then ramps."""
        recent = self._recent
        falling = len(recent) >= 2 and recent[-1] < recent[-2] * (1.0 - self.settle_rel)
        excess = slip - self._plateau
        if excess > self.target_pp:
            omega = self._matched(slip, 0.5 * self.target_pp)
            if falling and excess > self.band_pp:
                # the speed still falls by about as much in the next cycle
                omega *= recent[-1] / recent[-2]
            omega = min(max(omega, self._omega / self.max_step), self._omega * self.max_step)
            return self._go(omega, 'recovering')
        if speed < (1.0 - self.ground_drop) * self._spike_ref:
            # much slower than before the spike: new ground, whose best α_o is unknown
            self._results = {}
            self._search = 'bracket'
            self._direction = -1
        self._probe_wait = self.probe_interval
        return self._ramp(slip)

    def _on_starting(self, slip, speed):
        # The first cycle from rest: it gives the plateau unless there is no grip.
        if slip > self.no_grip_slip:
            return self._go(self.omega_min, 'starting', label='no_grip')
        self._plateau = slip
        return self._go(self._omega * self.start_growth, 'ramping')

    def _on_ramping(self, slip, speed):
        if self._plateau is None:
            return self._go(self._omega, 'learning')
        gained = speed - self._ramp_peak
        self._ramp_peak = max(self._ramp_peak, speed)
        # The speed stops growing: the ramp has reached separation.
        self._stalls = self._stalls + 1 if gained <= self.settle_rel * speed else 0
        if self._stalls >= 2 or self._omega >= self.omega_max * (1.0 - 1e-9):
            self._from_rest = False
            return self._go(self._matched(slip, 0.5 * self.target_pp), 'settling')
        if slip - self._plateau > self.jump_pp:
            return self._go(self._matched(slip, self.target_pp), 'ramping')
        if self._from_rest and slip - self._plateau <= self.target_pp:
            # the first ramp from rest, still on the plateau: no slip to regulate yet
            return self._go(self._omega * self.start_growth, 'ramping')
        return self._regulate(slip)

    def _on_learning(self, slip, speed):
        """At a new α_o, below separation: the settled slip here is its plateau."""
        if not self._settled():
            return self._stay()
        if self._previous_plateau is not None and \
                slip > self._previous_plateau + self.band_pp and \
                len(self._slips) < self.max_settle_cycles:
            # past separation already: lower, and learn there
            return self._go(self._omega * self.margin, 'learning')
        self._plateau = slip
        return self._ramp(slip)

    def _on_settling(self, slip, speed):
        """Just below the ramp's end: step down until the settled slip is within target."""
        excess = slip - self._plateau
        if excess > self.jump_pp:
            return self._ramp(slip)
        if not self._settled():
            return self._stay()
        if excess > self.target_pp:
            return self._go(self._omega / (1.0 + self.tolerance), 'settling')
        if excess < 0.0 and len(self._slips) >= 2:
            self._plateau = max(0.0, 0.5 * (self._plateau + slip))
        return self._found(speed)

    def _found(self, speed):
        """Record the settled ω found at this α_o and choose what to try next."""
        self._results[self._alpha] = (speed, self._omega, self._plateau)
        if self._search == 'done':
            return self._hold()
        alpha = self._next_alpha()
        if alpha is None:
            self._search = 'done'
            best = self._best()
            if best == self._alpha:
                return self._hold()
            _, omega, plateau = self._results[best]
            self._previous_plateau = self._plateau
            self._plateau = plateau
            return self._go(omega, 'returning', alpha=best)
        self._previous_plateau = self._plateau
        self._plateau = None
        guess = self._omega * math.sqrt(self._alpha / alpha) * self.margin
        return self._go(guess, 'learning', alpha=alpha, label='searching')

    def _best(self):
        return max(self._results, key=lambda a: self._results[a][0])

    def _next_alpha(self) -> Optional[float]:
        """Return the next α_o to try, None when the search is over."""
        tried = sorted(self._results)
        best = self._best()
        low_end = self.alpha_min * (1.0 + 1e-9)
        high_end = self.alpha_max * (1.0 - 1e-9)
        if self._search == 'bracket':
            step = self.alpha_step if self._direction < 0 else 1.0 / self.alpha_step
            improving = best == self._alpha
            at_end = (self._alpha <= low_end) if self._direction < 0 else (self._alpha >= high_end)
            if len(tried) == 2 and not improving and self._direction < 0:
                self._direction = +1       # smaller was slower: try larger
                step = 1.0 / self.alpha_step
                start = max(tried)
                if start < high_end:
                    return min(start * step, self.alpha_max)
            if improving and not at_end:
                alpha = min(max(self._alpha * step, self.alpha_min), self.alpha_max)
                if abs(math.log(alpha / self._alpha)) >= 0.5 * math.log1p(self.alpha_tolerance):
                    return alpha
            self._search = 'golden'
        index = tried.index(best)
        low = tried[index - 1] if index > 0 else best
        high = tried[index + 1] if index + 1 < len(tried) else best
        if high <= low * (1.0 + self.alpha_tolerance):
            return None
        # the golden point in the larger side, in log α_o
        if math.log(high / best) >= math.log(best / low):
            alpha = best * (high / best) ** GOLDEN
        else:
            alpha = best * (low / best) ** GOLDEN
        if min(abs(math.log(alpha / a)) for a in tried) < 0.25 * math.log1p(self.alpha_tolerance):
            return None
        return alpha

    def _on_returning(self, slip, speed):
        """Back at the fastest α_o: wait until it has settled there, then hold."""
        if not self._settled():
            if slip - self._plateau > self.jump_pp and len(self._slips) > 3:
                return self._ramp(slip)
            return self._stay()
        return self._hold()

    def _hold(self):
        self._high = 0
        self._hold_ref = None
        self._hold_cycles = 0
        return self._go(self._omega, 'holding')

    def _on_holding(self, slip, speed):
        excess = slip - self._plateau
        self._hold_cycles += 1
        if excess > self.band_pp:
            self._high += 1
            if self._high >= 2:                   # slipperier ground
                return self._spike(slip, speed)
            return self._stay()
        self._high = 0
        if self._hold_ref is None or self._hold_cycles <= 2:
            self._hold_ref = excess if self._hold_ref is None else max(self._hold_ref, excess)
            return self._stay()
        dropped = excess < self._hold_ref - max(self.drop_pp, 0.0)
        if dropped or self._hold_cycles >= self._probe_wait:
            if dropped:
                self._probe_wait = self.probe_interval
            else:
                self._probe_wait = min(2 * self._probe_wait, self.probe_interval_max)
            self._search = 'done'
            return self._ramp(slip)
        return self._stay()

    _previous_plateau = None

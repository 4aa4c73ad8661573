"""
The ground-adaptive controller: finds and holds the point of separation.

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

from __future__ import annotations

from collections import deque
from dataclasses import fields
import math
from typing import Optional

from .adaptive_state import (GroundAdaptiveSettings, OFF, ON, Plateau, settle_bias,
                             speed_match, Trial, WAIT)
from .strategy_base import Strategy


class GroundAdaptiveController(Strategy):
    """
    Find and hold the point of separation, and re-find it when the ground changes.

    Keyword arguments: the fields of ``GroundAdaptiveSettings`` and those of
    ``Strategy`` (omega_start, omega_min, omega_max, on_warning).  How it decides:
    the module docstring.
    """

    name = 'ground_adaptive'
    handles_settling = True

    def __init__(self, **kwargs):
        tunables = {f.name for f in fields(GroundAdaptiveSettings)}
        self.settings = GroundAdaptiveSettings(
            **{name: kwargs.pop(name) for name in list(kwargs) if name in tunables})
        for name in tunables:
            setattr(self, name, getattr(self.settings, name))
        super().__init__(**kwargs)

    def _restart(self, omega):
        self._mode = self._label = 'starting'   # the phase, and the state it reports
        self._plateau = Plateau()
        self.lo = None                       # highest ω found on (rad/s)
        self.hi = None                       # lowest ω found off (rad/s)
        self._trial = Trial(bias=1)
        self._mismatches = 0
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
    def plateau(self) -> Optional[float]:
        """Return the slip plateau P (%), None until found."""
        return self._plateau.value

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
            self._trial = Trial(settle_bias(self._omega, omega, self._speed_history,
                                            self._wavenumber, self.plateau))
        return omega, self._label

    def _stay(self):
        return self._omega, self._label

    def _bracketed(self, lo, hi):
        """Tell whether the separation point is known within the tolerance."""
        return hi <= lo * (1.0 + self.tolerance) * (1.0 + 1e-9)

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
        if verdict == ON and self._trial.near_edge(slip, self.plateau, self.edge_pp):
            # just below separation: one tolerance up settles the bracket either way
            candidate = min(candidate, lo * (1.0 + self.tolerance))
        if verdict == OFF and slip - self.plateau <= 2.0 * self.band_pp:
            # just above separation: one tolerance down settles the bracket either way
            candidate = max(candidate, hi / (1.0 + self.tolerance))
        if verdict == OFF and slip - self.plateau >= 3.0 * self.band_pp:
            # clearly slipping: the speed it makes points near separation (Eq. 20)
            matched = speed_match(self._omega, slip, self.plateau)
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
        matched = speed_match(self._omega, slip, self.plateau)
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
            self._trial = Trial(self._trial.bias)
        self._mismatches = 0
        self.cycles += 1
        speed = abs(m.v1x)
        self._wavenumber = m.omega / m.celerity
        self._trial.readings.append(slip)
        self._speed_history.append(speed)
        return getattr(self, '_on_' + self._mode)(slip)

    def _on_starting(self, slip):
        if len(self._trial.readings) < 2:
            return self._stay()                  # the first cycle from rest settles
        if slip > self.no_grip_slip:
            if self._omega > self.omega_min * (1.0 + 1e-9):
                return self._go(self.omega_min, 'starting', 'recovering')
            return self._go(self.omega_min, 'no_grip')
        self._plateau.add(slip)
        self._plateau.omega = self._omega
        self.lo = self._omega
        return self._go(self._omega * self._ramp_growth, 'ramping')

    def _on_no_grip(self, slip):
        if len(self._trial.readings) < 2:
            return self._stay()
        if self.plateau is None:
            if slip > self.no_grip_slip:
                return self._stay()
            self._plateau.add(slip)
            self._plateau.omega = self._omega
        elif slip - self.plateau > self.band_pp:
            return self._stay()
        self.lo, self.hi = self._omega, None
        self._ramp_growth = self.growth
        return self._go(self._omega * self._ramp_growth, 'ramping')

    def _on_ramping(self, slip):
        verdict = self._trial.verdict(self.plateau, self.settings)
        if verdict == WAIT:
            return self._stay()
        if verdict == ON:
            self.lo = self._omega
            if self.hi is None or self._omega <= 0.75 * self.hi:
                self._plateau.add(slip)
            if self._plateau.omega is not None and self._omega >= 1.5 * self._plateau.omega:
                self._plateau.confirmed = True
            if self.hi is not None and self._bracketed(self.lo, self.hi):
                return self._hold(self.lo)
            if self._omega >= self.omega_max * (1.0 - 1e-9):
                return self._hold(self.omega_max)
            if self._trial.near_edge(slip, self.plateau, self.edge_pp):
                # slip already creeps up: separation is close, go in tolerance steps
                target = self._omega * (1.0 + self.tolerance)
            else:
                target = self._omega * self._ramp_growth
            if self.hi is not None:
                target = min(target, math.sqrt(self.lo * self.hi))
            return self._go(target, 'ramping')
        self.hi = self._omega
        if not self._plateau.confirmed and self._plateau.omega is not None \
                and self._plateau.omega > self.omega_min * (1.0 + 1e-9):
            # Off one step above the only plateau cycle: that cycle may itself have been
            # past separation (started too fast).  Look below before trusting it.
            self._descend_from = self._plateau.omega
            return self._go(self._plateau.omega / self.growth, 'descending')
        if self.lo is None:
            return self._recover(slip)
        return self._bracket_next(OFF, slip)

    def _on_descending(self, slip):
        readings = self._trial.readings
        n = len(readings)
        settled = n >= 2 and abs(readings[-1] - readings[-2]) <= 0.5 * self.target_pp
        if not (settled or n >= self.max_settle_cycles):
            return self._stay()
        if slip < self.plateau - self.target_pp:
            # Lower slip down here: the 'plateau' above was past separation.
            self.hi = self._descend_from
            self._plateau.clear()
            self._plateau.add(slip)
            self._plateau.omega = self._omega
            self.lo = self._omega
            if self._omega <= self.omega_min * (1.0 + 1e-9):
                self._plateau.confirmed = True
                return self._bracket_next(ON, slip)
            self._descend_from = self._omega
            return self._go(self._omega / self.growth, 'descending')
        self._plateau.confirmed = True
        self._plateau.add(slip)
        if self.lo is None or self.lo < self._omega:
            self.lo = self._omega
        return self._bracket_next(ON, slip)

    def _on_bracketing(self, slip):
        verdict = self._trial.verdict(self.plateau, self.settings)
        if verdict == WAIT:
            return self._stay()
        if verdict == ON:
            self.lo = self._omega
            if self._omega <= 0.75 * self.hi:
                self._plateau.add(slip)
        else:
            self.hi = self._omega
        return self._bracket_next(verdict, slip)

    def _on_recovering(self, slip):
        verdict = self._trial.verdict(self.plateau, self.settings)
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
        if len(self._trial.readings) == 1:
            # Settle cycle of the move to the hold: only a conclusive 'off' counts.
            if not (self._trial.bias < 0 and excess > self.band_pp):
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

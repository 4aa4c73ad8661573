"""
Cycle-mean forward speed, one value per complete undulation cycle (docs/model.md §6 and §8).

A cycle is a phase advance of 2π of the gait, φ = ∫ω dt, so it stays one cycle when
ω changes on the way.  Samples are (t, v_forward, ω): time (s), the head's forward
speed (m/s, head-first positive, odom twist.linear.x) and the ω in use (rad/s).  Both
integrals are trapezoidal (the mean is ``model.separation.cycle_mean``, the model
runner's), and a cycle ends at the exact instant (interpolated
inside the sample interval) at which φ reaches 2π; the remainder starts the next one.
No rclpy here: the adaptation node feeds it and the tests drive it directly.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

from ..model.separation import cycle_mean
from ..model.validation import check_finite, check_positive, check_range

TWO_PI = 2.0 * math.pi
MAX_GAP = 0.5    # s between two samples; a longer gap restarts the cycle (lost odometry)


@dataclass(frozen=True)
class CycleStats:
    """One complete undulation cycle: times (s), mean forward speed (m/s), mean ω (rad/s)."""

    t_start: float
    t_end: float
    mean_forward_speed: float

    @property
    def duration(self) -> float:
        """T (s)."""
        return self.t_end - self.t_start

    @property
    def mean_omega(self) -> float:
        """2π / T (rad/s), the time-mean ω over the cycle."""
        return TWO_PI / self.duration


class CycleMonitor:
    """
    Accumulates φ = ∫ω dt and ∫v dt from samples; emits CycleStats per 2π of phase.

    ``max_gap`` (s): a sample more than this after the previous one (lost odometry, a
    paused or restarted simulator) discards the cycle in progress and starts afresh.
    A sample earlier than the previous one (time went backwards, e.g. a simulator
    restart) does the same; a sample at the same time is ignored.
    """

    def __init__(self, max_gap: float = MAX_GAP):
        self.max_gap = check_positive('max_gap', max_gap, 's')
        self.restarts = 0
        self.reset()

    def reset(self) -> None:
        """Discard the cycle in progress; the next sample starts a new one."""
        self._last = None        # (t, v, omega) of the previous sample
        self._t_start = None     # start time of the cycle in progress
        self._phase = 0.0        # φ accumulated in the cycle in progress (rad)
        self._speeds = []        # v at the start of the cycle and at each sample since (m/s)
        self._intervals = []     # the durations between them (s)

    @property
    def phase(self) -> float:
        """Phase accumulated in the cycle in progress, in [0, 2π) (rad)."""
        return self._phase

    @property
    def cycle_start(self) -> float | None:
        """Start time of the cycle in progress (s), None before the first sample."""
        return self._t_start

    def add_sample(self, t: float, v_forward: float, omega: float) -> list[CycleStats]:
        """Add one sample; return the cycles it completed (usually none or one)."""
        t = check_finite('t', t, 's')
        v_forward = check_finite('v_forward', v_forward, 'm/s')
        omega = check_range('omega', omega, 0.0, units='rad/s')
        if self._last is None:
            self._start(t, v_forward, omega)
            return []
        t0, v0, omega0 = self._last
        dt = t - t0
        if dt == 0.0:
            return []
        if dt < 0.0 or dt > self.max_gap:
            self.restarts += 1
            self.reset()
            self._start(t, v_forward, omega)
            return []
        completed = []
        # Walk through the interval [t0, t]; ω and v are linear in it.
        s_done = 0.0                                 # fraction of the interval consumed
        while True:
            omega_a = omega0 + (omega - omega0) * s_done
            rest = 1.0 - s_done
            d_phase_full = 0.5 * (omega_a + omega) * rest * dt
            needed = TWO_PI - self._phase
            if d_phase_full < needed:
                self._phase += d_phase_full
                self._speeds.append(v_forward)
                self._intervals.append(rest * dt)
                break
            # φ(σ) = ω_a σ dt + (ω - ω0) σ² dt / 2 = needed, σ ∈ (0, rest].
            sigma = self._crossing(omega_a, omega - omega0, dt, needed, rest)
            v_c = v0 + (v_forward - v0) * (s_done + sigma)
            t_c = t0 + (s_done + sigma) * dt
            self._speeds.append(v_c)
            self._intervals.append(sigma * dt)
            completed.append(CycleStats(self._t_start, t_c,
                                        cycle_mean(self._speeds, self._intervals)))
            self._t_start = t_c
            self._phase = 0.0
            self._speeds, self._intervals = [v_c], []
            s_done += sigma
            if s_done >= 1.0:
                break
        self._last = (t, v_forward, omega)
        return completed

    def _start(self, t: float, v: float, omega: float) -> None:
        self._last = (t, v, omega)
        self._t_start = t
        self._phase = 0.0
        self._speeds, self._intervals = [v], []

    @staticmethod
    def _crossing(omega_a: float, d_omega: float, dt: float, needed: float, rest: float) -> float:
        """Fraction σ of the interval at which the phase has advanced by ``needed``."""
        a = 0.5 * d_omega * dt
        b = omega_a * dt
        if abs(a) <= 1e-12 * max(abs(b), 1e-300):
            sigma = needed / b
        else:
            # Root of a σ² + b σ - needed = 0 in a cancellation-free form.
            disc = max(b * b + 4.0 * a * needed, 0.0)
            sigma = 2.0 * needed / (b + math.sqrt(disc))
        return min(max(sigma, 0.0), rest)

"""
Serpenoid joint motion of Eqs. 14-18 with the two corrections to the paper (docs/model.md §4).

The phase φ = ∫ω dt is integrated (``OmegaSchedule``, in closed form), never
recomputed as ω t, so a change of ω keeps q continuous.  Angles in rad, ω in rad/s.
"""

from __future__ import annotations

import math

import numpy as np

from .params import GaitParams, RobotParams
from .validation import check_range


class SerpenoidGait:
    """Joint angles q_2..q_p of the serpenoid travelling wave for one robot."""

    def __init__(self, robot: RobotParams, gait: GaitParams):
        self.robot = robot
        self.gait = gait
        self.beta = 2.0 * math.pi * gait.wave_number / robot.num_modules            # Eq. 15
        self.spatial_wavenumber = 2.0 * math.pi * gait.wave_number / robot.total_length  # k
        # docs/model.md §4: the discrete serpenoid joint angle, not Eq. 15's curvature k α_o.
        self.amplitude = 2.0 * gait.winding_angle * math.sin(self.beta / 2.0)
        self.direction = gait.direction
        # (j - 1) β for j = 2..p, signed so that +1 sends the wave head to tail.
        self.joint_offsets = -self.direction * self.beta * np.arange(1, robot.num_modules)

    def celerity(self, omega: float) -> float:
        """Wave speed c = ω / k (m/s), Eq. 13."""
        return omega / self.spatial_wavenumber

    def period(self, omega: float) -> float:
        """T = 2π/ω (s)."""
        return 2.0 * math.pi / omega

    def amplitude_of(self, winding_angle):
        """Return the joint amplitude A (rad) of winding angle(s) α_o (rad)."""
        return 2.0 * np.asarray(winding_angle, dtype=float) * math.sin(self.beta / 2.0)

    def joint_motion(self, phase, omega, omega_dot=0.0, winding=None):
        """
        (q, q̇, q̈) at phase φ (Eqs. 16-18, including the ω̇ term of Eq. 18).

        A scalar phase gives arrays of shape (p-1,); an array of N phases (with ω and
        ω̇ scalars or N-arrays) gives arrays of shape (N, p-1).  ``winding``: (α_o, α̇_o,
        α̈_o) when the winding angle changes (``WindingSchedule.sample``); the amplitude
        then follows it and q̇, q̈ carry its derivatives.  None: the gait's own α_o.
        """
        phase = np.asarray(phase, dtype=float)

        def column(value):
            value = np.asarray(value, dtype=float)
            return value[..., None] if phase.ndim and value.ndim else value
        omega = column(omega)
        omega_dot = column(omega_dot)
        argument = phase[..., None] + self.joint_offsets
        sine, cosine = np.sin(argument), np.cos(argument)
        if winding is None:
            a = self.amplitude
            q = a * sine                                                    # Eq. 16
            qd = a * omega * cosine                                         # Eq. 17
            qdd = -a * omega ** 2 * sine + a * omega_dot * cosine           # Eq. 18
            return q, qd, qdd
        a, a_dot, a_ddot = (column(self.amplitude_of(value)) for value in winding)
        q = a * sine
        qd = a * omega * cosine + a_dot * sine
        qdd = ((a_ddot - a * omega ** 2) * sine
               + (a * omega_dot + 2.0 * a_dot * omega) * cosine)
        return q, qd, qdd


def _ramp_integral(tau, duration, omega_from, omega_to, rate=0.0):
    """
    Return ∫_0^τ ω dt, ω and ω̇ of a ramp ω_from → ω_to over ``duration``.

    The ramp starts with ω̇ = ``rate`` and ends with ω̇ = 0 (a cubic Hermite in ω;
    with rate 0 the smoothstep, ω̇ = 0 at both ends); constant before (τ < 0: ω_from)
    and after (τ > duration: ω_to); a duration of 0 is a step at τ = 0.  Every
    argument may be a scalar or an array (broadcast).
    """
    tau = np.asarray(tau, dtype=float)
    duration = np.asarray(duration, dtype=float)
    omega_from = np.asarray(omega_from, dtype=float)
    omega_to = np.asarray(omega_to, dtype=float)
    rate = np.asarray(rate, dtype=float)
    delta = omega_to - omega_from
    step = duration <= 0.0
    T = np.where(step, 1.0, duration)
    c2 = (3.0 * delta - 2.0 * rate * T) / T ** 2
    c3 = (-2.0 * delta + rate * T) / T ** 3
    x = np.clip(tau, 0.0, T)                                   # time inside the ramp
    omega = np.where(tau >= T, omega_to, omega_from + rate * x + c2 * x ** 2 + c3 * x ** 3)
    omega_dot = np.where((tau > 0.0) & (tau < T), rate + 2.0 * c2 * x + 3.0 * c3 * x ** 2, 0.0)
    omega_dot = np.where(tau == 0.0, rate, omega_dot)
    integral = (omega_from * np.minimum(tau, 0.0)                       # before the ramp
                + omega_from * x + 0.5 * rate * x ** 2 + c2 * x ** 3 / 3.0 + 0.25 * c3 * x ** 4
                + omega_to * np.maximum(tau - T, 0.0))                   # after the ramp
    # A step: ω_from before τ = 0, ω_to after.
    step_integral = omega_from * np.minimum(tau, 0.0) + omega_to * np.maximum(tau, 0.0)
    integral = np.where(step, step_integral, integral)
    omega = np.where(step, np.where(tau > 0.0, omega_to, omega_from), omega)
    omega_dot = np.where(step, 0.0, omega_dot)
    return integral, omega, omega_dot


def _ramp_stays_positive(duration, omega_from, omega_to, rate) -> bool:
    """Tell whether the ramp of _ramp_integral keeps ω above half the smaller end value."""
    if duration <= 0.0 or rate == 0.0:
        return True
    tau = np.linspace(0.0, duration, 65)
    _, omega, _ = _ramp_integral(tau, duration, omega_from, omega_to, rate)
    return bool(np.min(omega) > 0.5 * min(omega_from, omega_to))


class OmegaSchedule:
    """
    ω(t) and φ(t) = ∫ω dt on an absolute clock (s), for a gait publisher.

    ω changes are smoothstep ramps (ω̇ = 0 at both ends, so q, q̇ and q̈ stay
    continuous); one commanded while another is still running starts with that
    one's ω̇ instead (a cubic in ω), so q̈ stays continuous there too.  A ramp
    commanded at time t starts at t + ``lead``: everything a trajectory published
    before the command says about times up to t + lead stays true, so a consumer
    that switches to the new trajectory late sees no jump.
    Sampling is exact (closed form) and the same instant always gives the same φ.

    The schedule is a list of segments, each a ramp from its start to its target ω,
    which then holds until the next segment.  A command never changes the schedule
    before its own start: one that arrives while earlier ramps are still pending
    keeps them (they are in the trajectories already published) and starts after
    them, at ``now + lead``; only pending segments that would start later than that
    are replaced.
    """

    def __init__(self, omega: float, t0: float = 0.0, phase: float = 0.0):
        check_range('omega', omega, 0.0, low_open=True, units='rad/s')
        # Segment i from time starts[i] with phase phases[i]: a smoothstep ramp of
        # ramp_times[i] from froms[i] to tos[i] that begins at starts[i].
        self._starts = [float(t0)]
        self._phases = [float(phase)]
        self._ramp_times = [0.0]
        self._froms = [float(omega)]
        self._tos = [float(omega)]
        self._rates = [0.0]             # ω̇ at the segment start (rad/s^2)

    @property
    def target(self) -> float:
        """Return the ω the schedule ends at (rad/s)."""
        return self._tos[-1]

    @property
    def fastest(self) -> float:
        """Return the largest ω anywhere in the schedule kept (rad/s), pending ramps included."""
        return max(max(self._froms), max(self._tos))

    def boundaries(self, t0: float, t1: float, per_ramp: int = 8) -> np.ndarray:
        """
        Return the times (s) in (t0, t1) that a trajectory of this schedule needs as points.

        They are the start of each segment, and ``per_ramp`` steps through its ramp up
        to its end or the next segment's start (ω̇ and its derivatives are not smooth at
        those ends, and inside a ramp the phase bends faster than its ω says).  With
        them the quintic between the points follows the schedule to ~1e-8 rad
        however many ramps a command stream leaves pending.
        """
        times = []
        starts = self._starts
        steps = np.arange(per_ramp + 1) / per_ramp
        for i, start in enumerate(starts):
            end = starts[i + 1] if i + 1 < len(starts) else math.inf
            if end <= t0 or start >= t1:
                continue
            times.append(start)
            ramp = self._ramp_times[i]
            if ramp > 0.0:
                inside = start + ramp * steps[1:]
                times.extend(inside[inside < end].tolist())
        times = np.asarray(times)
        return times[(times > t0) & (times < t1)]

    def pending_ramps(self, t: float) -> int:
        """Return how many ramps are still running or to come at time ``t`` (s)."""
        return sum(1 for start, ramp, begin, end in zip(
            self._starts, self._ramp_times, self._froms, self._tos)
            if begin != end and start + ramp > t)

    @property
    def segments(self) -> int:
        """Segments kept (one per command not yet forgotten)."""
        return len(self._starts)

    def sample(self, times):
        """φ (rad), ω (rad/s), ω̇ (rad/s²) at absolute times (s) >= the schedule start."""
        times = np.asarray(times, dtype=float)
        if len(self._starts) == 1:
            index = np.zeros(times.shape, dtype=int)
        else:
            index = np.clip(np.searchsorted(np.asarray(self._starts), times, side='right') - 1,
                            0, len(self._starts) - 1)
        start = np.asarray(self._starts)[index]
        integral, omega, omega_dot = _ramp_integral(
            times - start, np.asarray(self._ramp_times)[index],
            np.asarray(self._froms)[index], np.asarray(self._tos)[index],
            np.asarray(self._rates)[index])
        return np.asarray(self._phases)[index] + integral, omega, omega_dot

    def command(self, now: float, omega: float, ramp_time: float, lead: float = 0.0) -> None:
        """Go to ``omega`` by a ramp of ``ramp_time`` s starting at ``now + lead``."""
        check_range('omega', omega, 0.0, low_open=True, units='rad/s')
        check_range('ramp_time', ramp_time, 0.0, units='s')
        check_range('lead', lead, 0.0, units='s')
        begin = max(float(now) + float(lead), self._starts[0])
        phase, omega_begin, rate = self.sample(begin)
        # The new ramp starts with the ω̇ in force at ``begin`` (a ramp still running
        # there), so q̈ stays continuous and a trajectory point there is exact.
        rate = float(rate)
        if not _ramp_stays_positive(float(ramp_time), float(omega_begin), float(omega), rate):
            rate = 0.0
        # Segments starting after ``begin`` are superseded; the rest stay as they are.
        keep = int(np.searchsorted(np.asarray(self._starts), begin, side='right'))
        if keep and self._starts[keep - 1] == begin:
            keep -= 1                      # replaced by the new segment at the same time
        keep = max(keep, 0)
        for values in (self._starts, self._phases, self._ramp_times, self._froms, self._tos,
                       self._rates):
            del values[keep:]
        self._rates.append(rate)
        self._starts.append(begin)
        self._phases.append(float(phase))
        self._ramp_times.append(float(ramp_time))
        self._froms.append(float(omega_begin))
        self._tos.append(float(omega))
        self.forget_before(now)

    def forget_before(self, t: float) -> None:
        """Drop segments that end before time ``t`` (s): nothing samples there again."""
        drop = int(np.searchsorted(np.asarray(self._starts), float(t), side='right')) - 1
        if drop > 0:
            for values in (self._starts, self._phases, self._ramp_times, self._froms,
                           self._tos, self._rates):
                del values[:drop]

    def rebase(self, last: float, now: float, ramp_time: float = 0.0) -> None:
        """
        Move the schedule from time ``last`` to clock time ``now``, keeping φ and ω of ``last``.

        For example after sim time went back on a simulator restart.  A ramp in
        progress restarts from there toward the same target.
        """
        phase, omega, _ = self.sample(last)
        target = self.target
        self.__init__(float(omega), now, float(phase))
        if target != float(omega):
            self.command(now, target, ramp_time)


def _quintic_ramp(tau, duration, value_from, value_to, rate, curvature):
    """
    Value, first and second derivative of a quintic ramp over ``duration``.

    It starts at ``value_from`` with slope ``rate`` and second derivative ``curvature``
    and ends at ``value_to`` with both derivatives 0 (with rate and curvature 0, the
    smootherstep); constant before and after it.  Arrays broadcast.
    """
    tau = np.asarray(tau, dtype=float)
    T = np.where(np.asarray(duration, dtype=float) <= 0.0, 1.0, duration)
    step = np.asarray(duration, dtype=float) <= 0.0
    a0 = np.asarray(value_from, dtype=float)
    r = np.where(step, 0.0, rate)
    c = np.where(step, 0.0, curvature)
    d = np.asarray(value_to, dtype=float) - a0 - r * T - 0.5 * c * T ** 2
    e = -r - c * T          # slope left to remove at the end
    f = -c                  # second derivative left to remove
    # p(x) = a0 + r x + c x²/2 + k3 x³ + k4 x⁴ + k5 x⁵ with p, p', p'' matching at T
    k3 = (10.0 * d - 4.0 * e * T + 0.5 * f * T ** 2) / T ** 3
    k4 = (-15.0 * d + 7.0 * e * T - f * T ** 2) / T ** 4
    k5 = (6.0 * d - 3.0 * e * T + 0.5 * f * T ** 2) / T ** 5
    x = np.clip(tau, 0.0, T)
    value = a0 + r * x + 0.5 * c * x ** 2 + k3 * x ** 3 + k4 * x ** 4 + k5 * x ** 5
    slope = r + c * x + 3 * k3 * x ** 2 + 4 * k4 * x ** 3 + 5 * k5 * x ** 4
    second = c + 6 * k3 * x + 12 * k4 * x ** 2 + 20 * k5 * x ** 3
    inside = (tau >= 0.0) & (tau < T) & ~step
    after = (tau >= T) | (step & (tau > 0.0))
    value = np.where(after, value_to, np.where(tau < 0.0, a0, value))
    return value, np.where(inside, slope, 0.0), np.where(inside, second, 0.0)


class WindingSchedule:
    """
    α_o(t) on an absolute clock (s): ramps of the winding angle for a gait publisher.

    A change is a quintic ramp of ``ramp_time`` that starts ``lead`` after the command,
    from the α_o, α̇_o and α̈_o in force there to the new angle with both derivatives 0,
    so α_o, α̇_o and α̈_o stay continuous, and with them q, q̇ and q̈.  ``sample`` gives
    (α_o, α̇_o, α̈_o), what ``SerpenoidGait.joint_motion`` takes as ``winding``.
    Pending ramps are kept and superseded as ``OmegaSchedule`` does.
    """

    def __init__(self, winding_angle: float, t0: float = 0.0):
        check_range('winding_angle', winding_angle, 0.0, math.pi / 2, low_open=True,
                    high_open=True, units='rad')
        # segment i: from starts[i], a ramp of ramp_times[i] from froms[i] (with rates[i],
        # curvatures[i]) to tos[i], then constant
        self._segments = [(float(t0), 0.0, float(winding_angle), float(winding_angle), 0.0,
                           0.0)]

    @property
    def target(self) -> float:
        """Return the α_o (rad) the schedule ends at."""
        return self._segments[-1][3]

    def _index(self, times):
        starts = np.asarray([seg[0] for seg in self._segments])
        return np.clip(np.searchsorted(starts, times, side='right') - 1, 0,
                       len(self._segments) - 1)

    def sample(self, times):
        """α_o (rad), α̇_o (rad/s), α̈_o (rad/s²) at absolute times (s)."""
        times = np.asarray(times, dtype=float)
        table = np.asarray(self._segments)[self._index(times)]
        return _quintic_ramp(times - table[..., 0], table[..., 1], table[..., 2],
                             table[..., 3], table[..., 4], table[..., 5])

    def boundaries(self, t0: float, t1: float, per_ramp: int = 8) -> np.ndarray:
        """Return the times (s) in (t0, t1) of each ramp's start and ``per_ramp`` steps in it."""
        times = []
        for i, (start, ramp, *_rest) in enumerate(self._segments):
            end = self._segments[i + 1][0] if i + 1 < len(self._segments) else math.inf
            if end <= t0 or start >= t1:
                continue
            times.append(start)
            if ramp > 0.0:
                inside = start + ramp * np.arange(1, per_ramp + 1) / per_ramp
                times.extend(inside[inside < end].tolist())
        times = np.asarray(times)
        return times[(times > t0) & (times < t1)]

    def command(self, now: float, winding_angle: float, ramp_time: float,
                lead: float = 0.0) -> None:
        """Go to ``winding_angle`` by a ramp of ``ramp_time`` s starting at ``now + lead``."""
        check_range('winding_angle', winding_angle, 0.0, math.pi / 2, low_open=True,
                    high_open=True, units='rad')
        check_range('ramp_time', ramp_time, 0.0, units='s')
        check_range('lead', lead, 0.0, units='s')
        begin = max(float(now) + float(lead), self._segments[0][0])
        alpha, rate, curvature = (float(x) for x in self.sample(begin))
        keep = [seg for seg in self._segments if seg[0] < begin] or self._segments[:1]
        if keep[-1][0] == begin and len(keep) > 1:
            keep.pop()
        self._segments = keep + [(begin, float(ramp_time), alpha, float(winding_angle),
                                  rate, curvature)]
        self.forget_before(now)

    def forget_before(self, t: float) -> None:
        """Drop segments that end before time ``t`` (s)."""
        index = int(self._index(float(t)))
        if index > 0:
            del self._segments[:index]

    def rebase(self, last: float, now: float, ramp_time: float = 0.0) -> None:
        """Move the schedule from time ``last`` to ``now``, keeping α_o of ``last``."""
        alpha = float(self.sample(last)[0])
        target = self.target
        self.__init__(alpha, now)
        if target != alpha:
            self.command(now, target, ramp_time)

"""
Joint trajectories as joint_trajectory_controller plays them (rclpy-free).

A trajectory is a list of points (time_from_start, positions, velocities,
accelerations) for the joints joint_2..joint_p, starting at an absolute start time
(header.stamp; 0 means "when received"). This module validates such a message and
samples it, vectorised, at any array of times, with JTC's rules:

- between two points the joint motion is a polynomial spline per joint: quintic
  when both points carry positions, velocities and accelerations, cubic with
  positions and velocities, linear with positions only;
- before the first point, the motion runs from the commanded state at the time the
  trajectory was received to the first point (JTC's ``state_before_traj_msg``);
- after the last point the joints hold its position with zero velocity and
  acceleration (docs/model.md §8); at the last point's time exactly they have its full state.

Times are seconds of the simulator's clock, angles rad.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Iterable, Optional, Sequence

import numpy as np

# Default bound of |position| in a trajectory (rad). A planar snake joint at ±90°
# already folds two modules at a right angle; real serpentine modules (ACM-R5,
# CMU's snakes) are limited to about this; the default gait uses 0.32 rad, and any
# serpenoid with α_o <= 45° stays within it (A = 2 α_o sin(β/2) <= 2 α_o). Beyond
# it the model, which has no self-collision, stops being physical.
DEFAULT_JOINT_LIMIT = math.pi / 2

# Default bounds of |velocity| (rad/s) and |acceleration| (rad/s^2) in a trajectory,
# like joint_trajectory_controller's per-joint velocity limits. The fastest gait the
# gait node accepts (omega_max = 3000 deg/s = 52.4 rad/s, default winding angle,
# A = 0.32 rad) needs |q̇| = A omega = 17 rad/s and |q̈| = A (omega^2 + ω̇) <= 1.2e3
# rad/s^2 during its default 0.1 s ramp; these limits leave a factor 3 to 4 above
# that (50 rad/s is 480 rpm, several times any snake robot's servo).
DEFAULT_VELOCITY_LIMIT = 50.0
DEFAULT_ACCELERATION_LIMIT = 5000.0
# The motion interpolated between two points may exceed the limits of the points by
# this factor (a quintic through points at the limits overshoots a little); beyond
# it the trajectory is refused: the spline, not only its points, reaches the model.
INTERPOLATION_MARGIN = 1.5
# Samples per segment of that check (interior points of each polynomial).
_CHECK_SAMPLES = 16

# Segments shorter than this (s) are not interpolated (the first point replaces the
# state at receipt): a polynomial over a vanishing interval has no meaning.
MIN_SEGMENT = 1e-9

_POWERS = np.arange(6.0)                   # k of τ^k
_SECOND = _POWERS * (_POWERS - 1.0)        # k (k - 1)


def _seconds(value) -> float:
    """Seconds from a float or from a builtin_interfaces Duration/Time-like object."""
    if hasattr(value, 'sec') and hasattr(value, 'nanosec'):
        return float(value.sec) + 1e-9 * float(value.nanosec)
    return float(value)


@dataclass(frozen=True)
class TrajectoryPoints:
    """
    A validated trajectory in the expected joint order.

    times: (K,) time_from_start, s, strictly increasing and >= 0.
    positions: (K, n) rad. velocities, accelerations: (K, n) or None when the
    message did not carry them.
    """

    times: np.ndarray
    positions: np.ndarray
    velocities: Optional[np.ndarray] = None
    accelerations: Optional[np.ndarray] = None

    @property
    def duration(self) -> float:
        """time_from_start of the last point, s."""
        return float(self.times[-1])

    @property
    def order(self) -> int:
        """Polynomial degree between points: 5 (quintic), 3 (cubic) or 1 (linear)."""
        if self.accelerations is not None:
            return 5
        if self.velocities is not None:
            return 3
        return 1


FIELDS = ('positions', 'velocities', 'accelerations', 'effort')   # of a trajectory point


def _size(point, index: int, name: str) -> int:
    values = getattr(point, name, None)
    if values is None:
        return 0
    try:
        return len(values)
    except TypeError:
        raise ValueError(f'points[{index}].{name} = {values!r} is not a list of numbers') \
            from None


def _stack(points, name: str, count: int) -> np.ndarray:
    """(K, count) float array of one field of every point; ValueError if not numbers."""
    try:
        return np.array([getattr(point, name) for point in points], dtype=float) \
            .reshape(len(points), count)
    except (TypeError, ValueError):
        for index, point in enumerate(points):
            try:
                np.asarray(getattr(point, name), dtype=float)
            except (TypeError, ValueError):
                raise ValueError(f'points[{index}].{name} = {getattr(point, name)!r} is not a '
                                 'list of numbers') from None
        raise


def validate_trajectory(
    joint_names: Sequence[str],
    points: Iterable,
    expected_names: Sequence[str],
    joint_limit: float = DEFAULT_JOINT_LIMIT,
    velocity_limit: float = math.inf,
    acceleration_limit: float = math.inf,
) -> TrajectoryPoints:
    """
    Check a JointTrajectory and return its points reordered to ``expected_names``.

    ``points`` are objects with ``positions``, ``velocities``, ``accelerations``,
    ``effort`` (sequences) and ``time_from_start`` (seconds, or a Duration message),
    e.g. trajectory_msgs/JointTrajectoryPoint. Raises ValueError naming the first
    broken rule: joint names not exactly a permutation of ``expected_names``; no
    points; positions missing; a field whose size is neither the joint count nor
    (velocities, accelerations, effort) zero; fields present in some points and not
    in others; accelerations without velocities; a non-finite value;
    time_from_start negative or not strictly increasing; |position| >
    ``joint_limit`` (rad); |velocity| > ``velocity_limit`` (rad/s); |acceleration| >
    ``acceleration_limit`` (rad/s^2).
    """
    names = list(joint_names)
    expected = list(expected_names)
    count = len(expected)
    if not names:
        raise ValueError('joint_names is empty: must name each of '
                         f'{", ".join(expected)} exactly once')
    if len(set(names)) != len(names):
        duplicates = sorted({name for name in names if names.count(name) > 1})
        raise ValueError(f'joint_names has duplicates {duplicates}: each joint must appear once')
    unknown = [name for name in names if name not in expected]
    if unknown:
        raise ValueError(f'joint_names has unknown joints {unknown}: allowed are '
                         f'{", ".join(expected)}')
    missing = [name for name in expected if name not in names]
    if missing:
        raise ValueError(f'joint_names misses joints {missing}: all of '
                         f'{expected[0]}..{expected[-1]} are required')
    order = np.array([names.index(name) for name in expected])

    points = list(points)
    if not points:
        raise ValueError('points is empty: a trajectory needs at least one point')
    if not (math.isfinite(joint_limit) and joint_limit > 0.0):
        raise ValueError(f'joint_limit = {joint_limit!r} is not allowed: must be finite and > 0')

    # Sizes and which fields are given, point by point (cheap: no conversion yet).
    present = {}
    for index, point in enumerate(points):
        for name in FIELDS:
            size = _size(point, index, name)
            optional = name != 'positions'
            if size not in ((0, count) if optional else (count,)):
                allowed = f'0 or {count}' if optional else f'{count}'
                raise ValueError(f'points[{index}].{name} has {size} values: must have '
                                 f'{allowed}, one per joint name')
            has = size > 0
            if name != 'effort' and present.setdefault(name, has) != has:
                raise ValueError(f'points[{index}].{name} is {"given" if has else "empty"} but '
                                 f'points[0].{name} is {"given" if present[name] else "empty"}: '
                                 'every point must carry the same fields')
    # Values, one (K, n) array per field given.
    columns = {}
    for name in ('positions', 'velocities', 'accelerations'):
        if not present[name]:
            continue
        values = _stack(points, name, count)
        finite = np.isfinite(values).all(axis=1)
        if not finite.all():
            row = int(np.argmin(finite))
            raise ValueError(f'points[{row}].{name} = {values[row].tolist()} is not allowed: '
                             'values must be finite')
        columns[name] = values[:, order]
    # Effort is checked and ignored: the joints are position-controlled.
    for index, point in enumerate(points):
        if _size(point, index, 'effort'):
            effort = _stack([point], 'effort', count)[0]
            if not np.isfinite(effort).all():
                raise ValueError(f'points[{index}].effort = {effort.tolist()} is not allowed: '
                                 'values must be finite')
    times = np.array([_seconds(point.time_from_start) for point in points])
    for index, seconds in enumerate(times.tolist()):
        if not math.isfinite(seconds) or seconds < 0.0:
            raise ValueError(f'points[{index}].time_from_start = {seconds!r} s is not allowed: '
                             'must be finite and >= 0')
        if index and seconds <= times[index - 1]:
            raise ValueError(f'points[{index}].time_from_start = {seconds!r} s is not allowed: '
                             f'must be strictly greater than points[{index - 1}] '
                             f'({float(times[index - 1])!r} s)')
    if present['accelerations'] and not present['velocities']:
        raise ValueError('points carry accelerations but no velocities: give both (quintic), '
                         'velocities only (cubic) or neither (linear)')
    positions = columns['positions']
    worst = float(np.max(np.abs(positions)))
    if worst > joint_limit:
        row, column = np.unravel_index(np.argmax(np.abs(positions)), positions.shape)
        raise ValueError(f'points[{row}].positions[{expected[column]}] = '
                         f'{float(positions[row, column])!r} rad is not allowed: |position| '
                         f'must be <= joint_limit = {joint_limit:g} rad')
    for name, what, limit, units in (('velocities', 'velocity', velocity_limit, 'rad/s'),
                                     ('accelerations', 'acceleration', acceleration_limit,
                                      'rad/s^2')):
        values = columns.get(name)
        if values is None:
            continue
        if not (limit > 0.0):
            raise ValueError(f'{name} limit = {limit!r} is not allowed: must be > 0')
        if float(np.max(np.abs(values))) > limit:
            row, column = np.unravel_index(np.argmax(np.abs(values)), values.shape)
            parameter = 'max_joint_velocity' if name == 'velocities' else \
                'max_joint_acceleration'
            raise ValueError(f'points[{row}].{name}[{expected[column]}] = '
                             f'{float(values[row, column])!r} {units} is not allowed: '
                             f'|{what}| must be <= {parameter} = {limit:g} {units}')
    return TrajectoryPoints(
        times=times,
        positions=positions,
        velocities=columns.get('velocities'),
        accelerations=columns.get('accelerations'),
    )


def resolve_start_time(stamp: float, received: float) -> float:
    """Absolute start time of a trajectory: header.stamp, or the receipt time if 0 (s)."""
    return received if stamp == 0.0 else stamp


# A trajectory that ends less than this before now (s) ends now, not in the past.
STALE_TOLERANCE_S = 1e-9


def check_not_stale(points: TrajectoryPoints, start_time: float, now: float) -> None:
    """
    Raise ValueError if a trajectory with a non-zero stamp ends before ``now``.

    JTC refuses such a message too: it could only command the hold of its last point,
    which would replace a trajectory that is still useful.
    """
    end = start_time + points.duration
    # Ending now is not in the past: the sums of the stamp, the times from start and
    # the sim time round apart by ~1e-15 s per second of sim time.
    if end < now - STALE_TOLERANCE_S:
        raise ValueError(f'trajectory ends at {end:.6f} s, before the current time {now:.6f} s '
                         '(header.stamp + last time_from_start is in the past)')


def _spline_coefficients(duration, q0, v0, a0, q1, v1, a1, order):
    """Coefficients c_0..c_5 (6, S, n) of q(τ) = Σ c_k τ^k on segments of ``duration`` (S,)."""
    T = duration[:, None]
    zeros = np.zeros_like(q0)
    if order == 5:
        dq = q1 - q0
        c3 = (20.0 * dq - (8.0 * v1 + 12.0 * v0) * T - (3.0 * a0 - a1) * T ** 2) / (2.0 * T ** 3)
        c4 = (-30.0 * dq + (14.0 * v1 + 16.0 * v0) * T + (3.0 * a0 - 2.0 * a1) * T ** 2) \
            / (2.0 * T ** 4)
        c5 = (12.0 * dq - 6.0 * (v1 + v0) * T - (a0 - a1) * T ** 2) / (2.0 * T ** 5)
        return np.stack([q0, v0, 0.5 * a0, c3, c4, c5])
    if order == 3:
        dq = q1 - q0
        c2 = (3.0 * dq - (2.0 * v0 + v1) * T) / T ** 2
        c3 = (-2.0 * dq + (v0 + v1) * T) / T ** 3
        return np.stack([q0, v0, c2, c3, zeros, zeros])
    return np.stack([q0, (q1 - q0) / T, zeros, zeros, zeros, zeros])


def _on_grid(times):
    """
    Round ``times`` (s) to whole nanoseconds, the resolution of ROS time.

    Two sums that mean the same instant (e.g. stamp 1.2 s + 0.3 s and 1.0 s + 0.5 s,
    or t_reset + n dt + k dt and t_reset + (n + k) dt) can differ in their last bit;
    on the grid they are the same float, so that the motion sampled at an instant
    does not depend on how its time was reached (bit-identical lockstep and free
    runs). Exact for |t| < 2^53 ns (104 days).
    """
    return np.round(np.asarray(times, dtype=float) * 1e9) / 1e9


class Trajectory:
    """
    A validated trajectory in force, sampled at absolute times (s).

    ``start_time`` is the absolute time of time_from_start = 0 (see
    :func:`resolve_start_time`). ``state_time`` and ``state`` = (q, q̇, q̈) are the
    commanded joint motion when the trajectory was received; the motion runs from
    it to the first point when that point lies later (JTC). With ``state`` None,
    or the first point not later, the first point's position holds (at rest) until
    its time. After the last point its position holds at rest.
    """

    def __init__(
        self,
        points: TrajectoryPoints,
        start_time: float,
        state_time: Optional[float] = None,
        state: Optional[Sequence[np.ndarray]] = None,
    ):
        self.points = points
        self.start_time = float(start_time)
        # On the nanosecond grid of ROS time: the same instant gives the same float
        # whichever stamp + time_from_start it comes from (see _on_grid).
        knot_times = _on_grid(self.start_time + points.times)
        order = points.order
        positions = points.positions
        count = positions.shape[1]
        velocities = points.velocities if points.velocities is not None \
            else np.zeros_like(positions)
        accelerations = points.accelerations if points.accelerations is not None \
            else np.zeros_like(positions)
        orders = np.full(len(knot_times) - 1, order)
        if state is not None and state_time is not None \
                and knot_times[0] - float(state_time) > MIN_SEGMENT:
            q, qd, qdd = (np.asarray(x, dtype=float).reshape(count) for x in state)
            knot_times = np.concatenate([[float(state_time)], knot_times])
            positions = np.vstack([q, positions])
            velocities = np.vstack([qd, velocities])
            accelerations = np.vstack([qdd, accelerations])
            orders = np.concatenate([[order], orders])
        self.knot_times = knot_times
        self._first = (positions[0], velocities[0], accelerations[0])
        self._last = positions[-1].copy()
        coefficients = np.zeros((6, len(knot_times) - 1, count))
        durations = np.diff(knot_times)
        for segment_order in np.unique(orders):
            mask = orders == segment_order
            segments = np.nonzero(mask)[0]
            coefficients[:, mask] = _spline_coefficients(
                durations[mask],
                positions[segments], velocities[segments], accelerations[segments],
                positions[segments + 1], velocities[segments + 1], accelerations[segments + 1],
                segment_order)
        self._by_segment = np.ascontiguousarray(np.moveaxis(coefficients, 0, 1))  # (S, 6, n)

    def check_interpolated(self, joint_limit: float, velocity_limit: float = math.inf,
                           acceleration_limit: float = math.inf,
                           margin: float = INTERPOLATION_MARGIN) -> None:
        """
        Raise ValueError if the motion between the points leaves ``margin`` times the limits.

        The limits are in rad, rad/s, rad/s^2. Caught are e.g. a quintic that swings far
        out between two points whose own values are inside them, or the segment from the
        state at receipt to a first point far in the future. Sampled at _CHECK_SAMPLES
        interior points of each segment.
        """
        segments = self._by_segment.shape[0]
        if segments == 0:
            return
        fractions = (np.arange(_CHECK_SAMPLES) + 0.5) / _CHECK_SAMPLES
        starts = self.knot_times[:-1]
        times = (starts[:, None] + np.diff(self.knot_times)[:, None] * fractions).ravel()
        with np.errstate(over='ignore', invalid='ignore'):
            samples = self.sample(times)
        for values, limit, what, units in zip(
                samples, (joint_limit, velocity_limit, acceleration_limit),
                ('position', 'velocity', 'acceleration'), ('rad', 'rad/s', 'rad/s^2')):
            bound = margin * limit
            peak = np.abs(values).max(axis=1)
            bad = ~(peak <= bound)
            if bad.any():
                index = int(np.argmax(bad))
                segment = index // _CHECK_SAMPLES
                raise ValueError(
                    f'the motion interpolated between t = {starts[segment]:.6g} s and '
                    f'{self.knot_times[segment + 1]:.6g} s reaches |{what}| = '
                    f'{float(peak[index]):.3g} {units}: must stay <= {margin:g} x its limit '
                    f'{limit:g} {units}')

    @property
    def end_time(self) -> float:
        """Absolute time of the last point, s; afterwards the joints hold."""
        return float(self.knot_times[-1])

    @property
    def num_joints(self) -> int:
        return self._last.shape[0]

    def sample(self, times) -> tuple:
        """(q, q̇, q̈) at the absolute ``times`` (N,) -> three arrays (N, n); scalar -> (n,)."""
        times = _on_grid(np.asarray(times, dtype=float))
        scalar = times.ndim == 0
        times = np.atleast_1d(times)
        knots = self.knot_times
        segments = self._by_segment.shape[0]
        if segments == 0:
            q = np.tile(self._first[0], (times.size, 1))
            qd = np.tile(self._first[1], (times.size, 1))
            qdd = np.tile(self._first[2], (times.size, 1))
        else:
            segment = np.searchsorted(knots, times, side='right') - 1
            np.clip(segment, 0, segments - 1, out=segment)
            tau = times - knots[segment]
            # Rows: d^r/dτ^r of τ^k for r = 0, 1, 2; one einsum gives q, q̇ and q̈.
            powers = tau[:, None] ** _POWERS                       # (N, 6)
            basis = np.zeros((times.size, 3, 6))
            basis[:, 0] = powers
            basis[:, 1, 1:] = _POWERS[1:] * powers[:, :5]
            basis[:, 2, 2:] = _SECOND[2:] * powers[:, :4]
            q, qd, qdd = np.einsum('nrk,nkj->rnj', basis, self._by_segment[segment])
        if times.min() < knots[0]:
            before = times < knots[0]
            q[before] = self._first[0]
            qd[before] = 0.0
            qdd[before] = 0.0
        if times.max() > knots[-1]:
            after = times > knots[-1]
            q[after] = self._last
            qd[after] = 0.0
            qdd[after] = 0.0
        if scalar:
            return q[0], qd[0], qdd[0]
        return q, qd, qdd


def hold(q, time: float = 0.0) -> Trajectory:
    """Return a trajectory that holds the joints at ``q`` (rad) from ``time`` on, at rest."""
    q = np.asarray(q, dtype=float).reshape(1, -1)
    return Trajectory(TrajectoryPoints(times=np.zeros(1), positions=q.copy()), start_time=time)


__all__ = [
    'DEFAULT_JOINT_LIMIT', 'DEFAULT_VELOCITY_LIMIT', 'DEFAULT_ACCELERATION_LIMIT',
    'INTERPOLATION_MARGIN', 'TrajectoryPoints', 'Trajectory', 'validate_trajectory',
    'resolve_start_time', 'check_not_stale', 'hold',
]

"""snake_ros.model.trajectory without ROS: JTC-style validation and spline sampling."""

from dataclasses import dataclass, field
import math
import re

import numpy as np
import pytest

from snake_ros.model.gait import SerpenoidGait
from snake_ros.model.params import GaitParams, RobotParams
from snake_ros.model.trajectory import check_not_stale
from snake_ros.model.trajectory import DEFAULT_JOINT_LIMIT
from snake_ros.model.trajectory import hold
from snake_ros.model.trajectory import resolve_start_time
from snake_ros.model.trajectory import Trajectory
from snake_ros.model.trajectory import TrajectoryPoints
from snake_ros.model.trajectory import validate_trajectory

NAMES = ['joint_2', 'joint_3', 'joint_4']


@dataclass
class Point:
    """Stand-in for trajectory_msgs/JointTrajectoryPoint."""

    positions: list
    velocities: list = field(default_factory=list)
    accelerations: list = field(default_factory=list)
    effort: list = field(default_factory=list)
    time_from_start: object = 0.0


@dataclass
class Duration:
    """Stand-in for builtin_interfaces/Duration."""

    sec: int
    nanosec: int


def quintic_points(times, coefficients):
    """Points sampled from q_i(t) = Σ_k c[k, i] t^k (degree <= 5)."""
    poly = [np.polynomial.Polynomial(coefficients[:, i]) for i in range(coefficients.shape[1])]
    points = []
    for t in times:
        points.append(Point(positions=[p(t) for p in poly],
                            velocities=[p.deriv(1)(t) for p in poly],
                            accelerations=[p.deriv(2)(t) for p in poly],
                            time_from_start=t))
    return points, poly


def evaluate(poly, times):
    return tuple(np.array([[p.deriv(d)(t) for p in poly] for t in times]) for d in range(3))


RNG = np.random.default_rng(3)
COEFFICIENTS = RNG.uniform(-0.2, 0.2, size=(6, 3))


# ---------------------------------------------------------------- interpolation


def test_quintic_hits_every_point_exactly():
    points, _ = quintic_points([0.0, 0.3, 0.7, 1.2], COEFFICIENTS)
    trajectory = Trajectory(validate_trajectory(NAMES, points, NAMES), start_time=5.0)
    for point in points:
        q, qd, qdd = trajectory.sample(5.0 + point.time_from_start)
        np.testing.assert_allclose(q, point.positions, rtol=0, atol=1e-12)
        np.testing.assert_allclose(qd, point.velocities, rtol=0, atol=1e-11)
        np.testing.assert_allclose(qdd, point.accelerations, rtol=0, atol=1e-10)


def test_quintic_reproduces_a_quintic_polynomial_between_points():
    times = [0.0, 0.25, 0.6, 1.0]
    points, poly = quintic_points(times, COEFFICIENTS)
    trajectory = Trajectory(validate_trajectory(NAMES, points, NAMES), start_time=0.0)
    samples = np.linspace(0.0, 1.0, 401)
    q, qd, qdd = trajectory.sample(samples)
    expected = evaluate(poly, samples)
    np.testing.assert_allclose(q, expected[0], atol=1e-11)
    np.testing.assert_allclose(qd, expected[1], atol=1e-10)
    np.testing.assert_allclose(qdd, expected[2], atol=1e-9)


def test_cubic_and_linear_reproduce_their_polynomials():
    cubic = COEFFICIENTS.copy()
    cubic[4:] = 0.0
    points, poly = quintic_points([0.0, 0.5, 1.0], cubic)
    for point in points:
        point.accelerations = []
    points_validated = validate_trajectory(NAMES, points, NAMES)
    assert points_validated.order == 3
    samples = np.linspace(0.0, 1.0, 101)
    q, qd, qdd = Trajectory(points_validated, 0.0).sample(samples)
    expected = evaluate(poly, samples)
    np.testing.assert_allclose(q, expected[0], atol=1e-12)
    np.testing.assert_allclose(qd, expected[1], atol=1e-11)
    np.testing.assert_allclose(qdd, expected[2], atol=1e-10)

    line = [Point(positions=[0.0, 0.2, -0.2], time_from_start=0.0),
            Point(positions=[0.4, 0.2, 0.2], time_from_start=2.0)]
    linear = validate_trajectory(NAMES, line, NAMES)
    assert linear.order == 1
    q, qd, qdd = Trajectory(linear, 0.0).sample([0.5, 1.5])
    np.testing.assert_allclose(q, [[0.1, 0.2, -0.1], [0.3, 0.2, 0.1]], atol=1e-15)
    np.testing.assert_allclose(qd, [[0.2, 0.0, 0.2]] * 2, atol=1e-15)
    np.testing.assert_allclose(qdd, 0.0, atol=0)


def test_spline_is_c2_continuous_across_points():
    # Arbitrary (not polynomial) data: continuity comes from the boundary conditions.
    points = [Point(positions=RNG.uniform(-1, 1, 3).tolist(),
                    velocities=RNG.uniform(-2, 2, 3).tolist(),
                    accelerations=RNG.uniform(-5, 5, 3).tolist(),
                    time_from_start=t) for t in (0.0, 0.2, 0.5, 0.9)]
    trajectory = Trajectory(validate_trajectory(NAMES, points, NAMES), 1.0)
    h = 1e-9
    for point in points[1:-1]:
        t = 1.0 + point.time_from_start
        left = trajectory.sample(t - h)
        right = trajectory.sample(t + h)
        for a, b, tol in zip(left, right, (1e-8, 1e-6, 1e-4)):
            np.testing.assert_allclose(a, b, atol=tol)


def test_holds_last_position_at_rest_after_the_end():
    points, _ = quintic_points([0.0, 0.5], COEFFICIENTS)
    trajectory = Trajectory(validate_trajectory(NAMES, points, NAMES), start_time=2.0)
    assert trajectory.end_time == pytest.approx(2.5)
    q, qd, qdd = trajectory.sample([2.5 + 1e-9, 3.0, 100.0])
    np.testing.assert_array_equal(q, np.tile(points[-1].positions, (3, 1)))
    np.testing.assert_array_equal(qd, 0.0)
    np.testing.assert_array_equal(qdd, 0.0)
    # At the last point's time exactly it still has the point's own velocity.
    _, qd_end, _ = trajectory.sample(2.5)
    np.testing.assert_allclose(qd_end, points[-1].velocities, atol=1e-11)


def test_runs_from_the_state_at_receipt_to_a_later_first_point():
    """JTC: before the first point, interpolate from the commanded state at receipt."""
    state = (np.array([0.1, -0.1, 0.0]), np.array([0.5, 0.0, -0.5]), np.array([1.0, 2.0, 0.0]))
    first = Point(positions=[0.3, 0.2, -0.2], velocities=[0.0, 0.1, 0.0],
                  accelerations=[0.0, 0.0, 1.0], time_from_start=0.4)
    second = Point(positions=[0.2, 0.1, -0.1], velocities=[0.0, 0.0, 0.0],
                   accelerations=[0.0, 0.0, 0.0], time_from_start=0.8)
    points = validate_trajectory(NAMES, [first, second], NAMES)
    trajectory = Trajectory(points, start_time=10.0, state_time=10.1, state=state)
    np.testing.assert_allclose(trajectory.knot_times, [10.1, 10.4, 10.8])
    for sample, expected in zip(trajectory.sample(10.1), state):
        np.testing.assert_allclose(sample, expected, atol=1e-12)
    q, qd, qdd = trajectory.sample(10.4)
    np.testing.assert_allclose(q, first.positions, atol=1e-12)
    np.testing.assert_allclose(qd, first.velocities, atol=1e-11)
    np.testing.assert_allclose(qdd, first.accelerations, atol=1e-10)
    # In between it is a smooth blend, not a jump to the first point.
    q_mid, _, _ = trajectory.sample(10.25)
    assert np.all(np.abs(q_mid - first.positions) > 1e-3)


def test_first_point_in_the_past_is_not_blended_from_the_state():
    points, poly = quintic_points([0.0, 0.5, 1.0], COEFFICIENTS)
    state = tuple(np.full(3, 9.0) for _ in range(3))
    trajectory = Trajectory(validate_trajectory(NAMES, points, NAMES), start_time=0.0,
                            state_time=0.3, state=state)
    np.testing.assert_allclose(trajectory.knot_times, [0.0, 0.5, 1.0])
    q, _, _ = trajectory.sample(0.3)
    np.testing.assert_allclose(q, [p(0.3) for p in poly], atol=1e-12)


def test_before_a_future_first_point_without_state_holds_it_at_rest():
    points, _ = quintic_points([0.2, 0.5], COEFFICIENTS)
    trajectory = Trajectory(validate_trajectory(NAMES, points, NAMES), start_time=1.0)
    q, qd, qdd = trajectory.sample([0.0, 1.1])
    np.testing.assert_array_equal(q, np.tile(points[0].positions, (2, 1)))
    np.testing.assert_array_equal(qd, 0.0)
    np.testing.assert_array_equal(qdd, 0.0)


def test_vector_and_scalar_sampling_agree_and_shapes():
    points, _ = quintic_points([0.0, 0.4, 0.8], COEFFICIENTS)
    trajectory = Trajectory(validate_trajectory(NAMES, points, NAMES), 0.0)
    times = np.array([-0.1, 0.0, 0.13, 0.4, 0.77, 0.8, 2.0])
    q, qd, qdd = trajectory.sample(times)
    assert q.shape == qd.shape == qdd.shape == (7, 3)
    for i, t in enumerate(times):
        for vector, scalar in zip((q, qd, qdd), trajectory.sample(t)):
            assert scalar.shape == (3,)
            np.testing.assert_array_equal(vector[i], scalar)


def test_serpenoid_points_interpolate_the_gait_closely():
    """The gait node's use: points every 0.1 s of Eqs. 16-18 -> sub-1e-5 rad error."""
    robot = RobotParams()
    serpenoid = SerpenoidGait(robot, GaitParams())
    omega = math.radians(100.0)
    times = np.arange(0.0, 1.0 + 1e-12, 0.1)
    q, qd, qdd = serpenoid.joint_motion(omega * times, omega)
    points = [Point(positions=q[i], velocities=qd[i], accelerations=qdd[i],
                    time_from_start=t) for i, t in enumerate(times)]
    trajectory = Trajectory(validate_trajectory(robot.joint_names, points, robot.joint_names),
                            start_time=0.0)
    samples = np.linspace(0.0, 1.0, 1001)
    got = trajectory.sample(samples)
    exact = serpenoid.joint_motion(omega * samples, omega)
    assert np.max(np.abs(got[0] - exact[0])) < 1e-6
    assert np.max(np.abs(got[1] - exact[1])) < 1e-4
    assert np.max(np.abs(got[2] - exact[2])) < 1e-2 * np.max(np.abs(exact[2]))


def test_hold_helper():
    trajectory = hold([0.1, 0.2, 0.3], time=4.0)
    q, qd, qdd = trajectory.sample([0.0, 4.0, 9.0])
    np.testing.assert_array_equal(q, [[0.1, 0.2, 0.3]] * 3)
    np.testing.assert_array_equal(qd, 0.0)
    np.testing.assert_array_equal(qdd, 0.0)


# ---------------------------------------------------------------- validation


def good_points():
    return [Point(positions=[0.0, 0.1, 0.2], velocities=[0.0, 0.0, 0.0],
                  accelerations=[0.0, 0.0, 0.0], time_from_start=0.0),
            Point(positions=[0.1, 0.2, 0.3], velocities=[0.1, 0.1, 0.1],
                  accelerations=[0.0, 0.0, 0.0], time_from_start=Duration(0, 500_000_000))]


def test_validation_reorders_joints_to_the_expected_order():
    points = good_points()
    shuffled = ['joint_4', 'joint_2', 'joint_3']
    for point in points:   # positions given in the shuffled order
        point.positions = [point.positions[2], point.positions[0], point.positions[1]]
    result = validate_trajectory(shuffled, points, NAMES)
    np.testing.assert_array_equal(result.positions, [[0.0, 0.1, 0.2], [0.1, 0.2, 0.3]])
    np.testing.assert_array_equal(result.times, [0.0, 0.5])   # Duration read as seconds
    assert result.order == 5 and result.duration == 0.5


def test_effort_is_accepted_and_ignored():
    points = good_points()
    points[0].effort = [1.0, 2.0, 3.0]
    points[1].effort = [1.0, 2.0, 3.0]
    validate_trajectory(NAMES, points, NAMES)


def mutate(change):
    names, points = list(NAMES), good_points()
    change(names, points)
    return names, points


@pytest.mark.parametrize('change, words', [
    (lambda n, p: n.__setitem__(0, 'joint_9'), 'unknown joints'),
    (lambda n, p: n.pop(), 'misses joints'),
    (lambda n, p: n.__setitem__(2, 'joint_2'), 'duplicates'),
    (lambda n, p: n.clear(), 'joint_names is empty'),
    (lambda n, p: p.clear(), 'points is empty'),
    (lambda n, p: p[1].positions.pop(), 'points[1].positions has 2 values'),
    (lambda n, p: setattr(p[0], 'positions', []), 'points[0].positions has 0 values'),
    (lambda n, p: p[0].velocities.append(0.0), 'points[0].velocities has 4 values'),
    (lambda n, p: setattr(p[0], 'effort', [1.0]), 'points[0].effort has 1 values'),
    (lambda n, p: setattr(p[1], 'accelerations', []), 'every point must carry the same'),
    (lambda n, p: [setattr(x, 'velocities', []) for x in p], 'accelerations but no velocities'),
    (lambda n, p: p[1].positions.__setitem__(1, math.nan), 'must be finite'),
    (lambda n, p: p[0].velocities.__setitem__(2, math.inf), 'must be finite'),
    (lambda n, p: p[1].accelerations.__setitem__(0, -math.inf), 'must be finite'),
    (lambda n, p: setattr(p[1], 'time_from_start', 0.0), 'strictly greater'),
    (lambda n, p: setattr(p[1], 'time_from_start', -0.5), '>= 0'),
    (lambda n, p: setattr(p[0], 'time_from_start', math.nan), 'must be finite and >= 0'),
    (lambda n, p: p[1].positions.__setitem__(0, 1.0e6), 'joint_limit'),
    (lambda n, p: setattr(p[0], 'positions', ['a', 'b', 'c']), 'not a list of numbers'),
])
def test_validation_rejects_with_a_reason(change, words):
    names, points = mutate(change)
    with pytest.raises(ValueError, match=re.escape(words)):
        validate_trajectory(names, points, NAMES)


def test_joint_limit_is_a_parameter():
    points = good_points()
    points[1].positions = [0.0, 2.0, 0.0]
    with pytest.raises(ValueError, match=r'points\[1\]\.positions\[joint_3\] = 2\.0'):
        validate_trajectory(NAMES, points, NAMES)       # default pi/2
    assert DEFAULT_JOINT_LIMIT == pytest.approx(math.pi / 2)
    validate_trajectory(NAMES, points, NAMES, joint_limit=math.pi)
    with pytest.raises(ValueError, match='joint_limit'):
        validate_trajectory(NAMES, points, NAMES, joint_limit=0.0)


def test_stamp_zero_means_now_and_stale_trajectories():
    assert resolve_start_time(0.0, 12.5) == 12.5
    assert resolve_start_time(3.0, 12.5) == 3.0
    points = validate_trajectory(NAMES, good_points(), NAMES)   # lasts 0.5 s
    check_not_stale(points, start_time=12.2, now=12.5)          # ends at 12.7: fine
    with pytest.raises(ValueError, match='in the past'):
        check_not_stale(points, start_time=11.0, now=12.5)
    # One that ends now is not in the past, whatever the rounding of the sums: 4.6 s +
    # 0.5 s against the sim time of 510 periods of 0.01 s (5.1000000000000005 s). Bringup
    # at real_time_factor 0 met it, waiting at the end of a trajectory, and logged
    # "ends at 5.100000 s, before the current time 5.100000 s".
    now = 510 * 0.01
    assert 4.6 + points.duration < now
    check_not_stale(points, start_time=4.6, now=now)
    with pytest.raises(ValueError, match='in the past'):
        check_not_stale(points, start_time=4.6 - 1e-6, now=now)


def test_trajectory_points_is_what_validation_returns():
    points = validate_trajectory(NAMES, good_points(), NAMES)
    assert isinstance(points, TrajectoryPoints)
    assert points.positions.shape == points.velocities.shape == points.accelerations.shape


def test_non_finite_effort_is_rejected():
    points = good_points()
    points[1].effort = [0.0, math.nan, 0.0]
    with pytest.raises(ValueError, match=re.escape('points[1].effort')):
        validate_trajectory(NAMES, points, NAMES)

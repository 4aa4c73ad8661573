"""
Hostile inputs never reach the integrator, and no step makes the state non-finite.

Finite but hostile inputs are refused before the integrator, and a step that would make
the state non-finite is refused (no ROS graph: in-process nodes, timers stopped).

Covers: trajectory velocity/acceleration limits and the interpolated-motion check;
the μ and ε ranges; the non-finite guard of SnakeSimulation.advance and the simulator
node's hold-and-recover; repeated single-point trajectories that used to stall the
physics; a lone mu_s and friction_zones set one at a time; visualization_rate in
effect; max_phase_step's lower bound; OmegaSchedule seams under a 1 kHz command stream.
"""

import math
import time

import numpy as np
import pytest
from rclpy.parameter import Parameter
from snake_ros.model.dynamics import NonFiniteStep
from snake_ros.model.dynamics import SnakeSimulation
from snake_ros.model.gait import OmegaSchedule
from snake_ros.model.params import FrictionZones, RobotParams, zones_from
from snake_ros.model.trajectory import Trajectory, TrajectoryPoints, validate_trajectory
from snake_ros.nodes.gait_node import GaitNode, horizon_times
from snake_ros.nodes.parameters import load_param_file
from snake_ros.nodes.ros_common import duration_msg
from trajectory_msgs.msg import JointTrajectory
from trajectory_msgs.msg import JointTrajectoryPoint

ROBOT = RobotParams()
NAMES = ROBOT.joint_names
N = len(NAMES)


class Point:
    def __init__(self, t, q, v=None, a=None):
        self.time_from_start = t
        self.positions = list(q)
        self.velocities = [] if v is None else list(v)
        self.accelerations = [] if a is None else list(a)
        self.effort = []


def message(points):
    msg = JointTrajectory(joint_names=list(NAMES))
    for t, q, v, a in points:
        msg.points.append(JointTrajectoryPoint(
            positions=[float(x) for x in q], velocities=[float(x) for x in v],
            accelerations=[float(x) for x in a], time_from_start=duration_msg(t)))
    return msg


def hostile(velocity):
    """Positions inside joint_limit, velocities of ``velocity`` rad/s (the fuzzer's)."""
    return message([(0.1 * k, [0.5 * (-1) ** k] * N, [velocity * (-1) ** k] * N, [0.0] * N)
                    for k in range(1, 11)])


def gait_like(t0=0.0, horizon=3.0, omega=1.7453):
    times = np.linspace(0.0, horizon, 31)
    phase = omega * (t0 + times)[:, None] - 0.6283 * np.arange(1, N + 1)
    a = 0.32
    return message([(t, a * np.sin(p), a * omega * np.cos(p), -a * omega ** 2 * np.sin(p))
                    for t, p in zip(times, phase)])


# ---------------------------------------------------------------- pure checks


@pytest.mark.parametrize('velocity', [100.0, 1e300])
def test_point_velocity_above_the_limit_is_refused(velocity):
    points = [Point(0.1 * k, [0.5] * N, [velocity] * N, [0.0] * N) for k in range(1, 4)]
    with pytest.raises(ValueError, match='max_joint_velocity = 50'):
        validate_trajectory(NAMES, points, NAMES, velocity_limit=50.0)


def test_point_acceleration_above_the_limit_is_refused():
    points = [Point(0.1 * k, [0.5] * N, [1.0] * N, [1e5] * N) for k in range(1, 4)]
    with pytest.raises(ValueError, match='max_joint_acceleration'):
        validate_trajectory(NAMES, points, NAMES, 1.5, 50.0, 5000.0)


def test_interpolated_swing_between_points_is_refused():
    # Points inside every limit, but 10 s apart with 40 rad/s: the quintic between
    # them swings to hundreds of rad.
    points = [Point(10.0 * k, [0.5 * (-1) ** k] * N, [40.0] * N, [0.0] * N)
              for k in range(1, 4)]
    tp = validate_trajectory(NAMES, points, NAMES, 1.5, 50.0, 5000.0)
    with pytest.raises(ValueError, match='interpolated'):
        Trajectory(tp, 0.0).check_interpolated(1.5, 50.0, 5000.0)


def test_the_gait_passes_the_interpolated_check_at_omega_max():
    omega = math.radians(3000.0)
    times = np.arange(0.0, 3.0, 0.5 / omega)
    phase = omega * times[:, None] - 0.6283 * np.arange(1, N + 1)
    a = 0.3245
    tp = TrajectoryPoints(times, a * np.sin(phase), a * omega * np.cos(phase),
                          -a * omega ** 2 * np.sin(phase))
    Trajectory(tp, 0.0).check_interpolated(math.pi / 2, 50.0, 5000.0)


@pytest.mark.parametrize('field, value', [('mu_s', 1e300), ('friction_velocity_eps', 1e-20),
                                          ('friction_velocity_eps', 1e-300)])
def test_mu_and_eps_outside_what_the_model_integrates_are_refused(field, value):
    with pytest.raises(ValueError, match=field):
        RobotParams().replace(**{field: value})
    with pytest.raises(ValueError, match='friction_zones.mu_s'):
        FrictionZones(x_bounds=(1.0,), mu_s=(0.6, 1e300), mu_k=(0.48, 0.48))


def test_extreme_allowed_friction_stays_finite():
    """At mu = 10 and eps = 1e-6 (the ends of the ranges) the default gait runs 2 s, finite."""
    robot = RobotParams(mu_s=10.0, mu_k=8.0, friction_velocity_eps=1e-6)
    sim = SnakeSimulation(robot, FrictionZones((0.05,), (10.0, 0.0), (10.0, 0.0)))
    t = np.arange(1, 2001) * 1e-3
    phase = 1.7453 * t[:, None] - 0.6283 * np.arange(1, N + 1)
    a = 0.32
    record = sim.advance(a * np.sin(phase), a * 1.7453 * np.cos(phase),
                         -a * 1.7453 ** 2 * np.sin(phase))
    assert np.isfinite(record.eta).all() and np.isfinite(record.pose).all()
    assert sim.refused_steps == 0


def test_non_finite_step_is_refused_and_the_state_kept():
    sim = SnakeSimulation(ROBOT)
    q = np.full((50, N), 0.1)
    sim.advance(q, np.zeros((50, N)), np.zeros((50, N)))
    before = (sim.t, sim.pose, sim.eta, sim.q.copy())
    sim._consts[6] = sim._consts[7] = 1e300       # mu far beyond any validated value
    with pytest.raises(NonFiniteStep, match='refused'):
        sim.advance(q + 0.2, np.full((50, N), 3.0), np.zeros((50, N)))
    assert sim.refused_steps == 50
    assert (sim.t, sim.pose.tolist(), sim.eta.tolist(), sim.q.tolist()) == \
        (before[0], before[1].tolist(), before[2].tolist(), before[3].tolist())
    sim._consts[6], sim._consts[7] = ROBOT.mu_s, ROBOT.mu_k
    record = sim.advance(q + 0.2, np.full((50, N), 3.0), np.zeros((50, N)))
    assert np.isfinite(record.eta).all() and sim.t > before[0]


def test_param_file_zones_are_checked_as_the_simulator_checks_them(tmp_path):
    for zones, words in (('{x_bounds: [1.0], mu_s: [0.6, 1.0e+300], mu_k: [0.4, 0.4]}',
                          'friction_zones.mu_s[1]'),
                         ('{x_bounds: "1.0", mu_s: [0.6, 0.6], mu_k: [0.4, 0.4]}',
                          'array of numbers'),
                         ('{x_bounds: [true], mu_s: [0.6, 0.6], mu_k: [0.4, 0.4]}',
                          'array of numbers')):
        path = tmp_path / 'p.yaml'
        path.write_text(f'snake_simulator:\n  ros__parameters:\n    friction_zones: {zones}\n')
        with pytest.raises(ValueError, match=words.replace('[', r'\[').replace(']', r'\]')):
            load_param_file(str(path))
    assert zones_from({'friction_zones.x_bounds': [1], 'friction_zones.mu_s': [1, 0.5],
                       'friction_zones.mu_k': [1, 0.5]}).lookup(2.0) == (0.5, 0.5)


# ---------------------------------------------------------------- schedule seams


def test_omega_schedule_seams_under_a_1khz_command_stream():
    """
    A command every 1 ms, half of them invalid: each new plan agrees with the previous one.

    The invalid ones are skipped as the gait node does. Each new plan agrees with the
    previous one from now until the end of its lead (what the trajectory in force covers
    before the new one is taken), to 1e-9 rad.
    """
    rng = np.random.default_rng(7)
    schedule = OmegaSchedule(1.7453, 0.0)
    lead, ramp = 0.2, 0.1
    worst = 0.0
    window = np.linspace(0.0, lead, 41)
    for k in range(1, 3001):
        now = k * 1e-3
        before = schedule.sample(now + window)[0]
        omega = float(rng.uniform(0.3, 6.0))
        if rng.random() < 0.5:
            continue                     # an invalid command: nothing changes
        schedule.command(now, omega, ramp, lead)
        after = schedule.sample(now + window)[0]
        worst = max(worst, float(np.max(np.abs(after - before))))
    assert worst < 1e-9, worst
    assert schedule.segments < 400      # pending segments only (lead / 1 ms + a few)


def test_command_during_a_pending_ramp_keeps_the_published_future():
    schedule = OmegaSchedule(1.0, 0.0)
    schedule.command(0.0, 5.0, 0.1, 0.2)        # ramp 0.2..0.3 s
    published = schedule.sample(np.linspace(0.1, 0.4, 31))[0]
    schedule.command(0.1, 2.0, 0.1, 0.2)        # during the lead of the first: from 0.3 s
    now = schedule.sample(np.linspace(0.1, 0.3, 21))[0]
    np.testing.assert_allclose(now, published[:21], atol=1e-12)


# ---------------------------------------------------------------- simulator node


@pytest.mark.ros
def test_node_refuses_hostile_trajectories_and_stays_finite(make_node):
    node = make_node()
    node.receive_trajectory(gait_like())
    assert node.accepted_trajectories == 1
    for velocity in (100.0, 1e300):
        node.receive_trajectory(hostile(velocity))
    assert node.rejected_trajectories == 2
    for _ in range(50):
        node.pacer.step_period()
    assert np.isfinite(node.simulation.pose).all() and np.isfinite(node.simulation.eta).all()
    assert node.refused_steps == 0


class LogSpy:
    """Stands in for a node's logger and records what it is asked to log."""

    def __init__(self, inner):
        self.inner, self.lines = inner, []

    def _record(self, level):
        def log(message, **kwargs):
            self.lines.append((level, message))
        return log

    def __getattr__(self, name):
        if name in ('debug', 'info', 'warning', 'error', 'fatal'):
            return self._record(name)
        return getattr(self.inner, name)


@pytest.mark.ros
def test_node_holds_on_a_non_finite_step_and_recovers(make_node):
    node = make_node()
    spy = node._logger = LogSpy(node.get_logger())
    node.receive_trajectory(gait_like())
    for _ in range(20):
        node.pacer.step_period()
    t, pose = node.simulation.t, node.simulation.pose
    good = node.simulation._consts.copy()
    node.simulation._consts[6] = node.simulation._consts[7] = 1e300
    for _ in range(5):
        node.pacer.step_period()
    assert node.refused_steps > 0
    assert node.simulation.t == t and node.simulation.pose.tolist() == pose.tolist()
    assert node.pacer.trajectory.end_time == pytest.approx(t)            # the joints hold
    errors = [m for level, m in spy.lines if level == 'error']
    assert len(errors) == 1 and 'refused' in errors[0], spy.lines     # logged once
    node.simulation._consts[:] = good                               # inputs fixed again
    node.receive_trajectory(gait_like(t0=t))
    for _ in range(50):
        node.pacer.step_period()
    assert node.simulation.t == pytest.approx(t + 0.5)
    assert np.isfinite(node.simulation.pose).all()
    assert np.linalg.norm(node.simulation.pose[:2] - pose[:2]) > 1e-4   # it moves on
    assert any(level == 'info' and 'stepping again' in m for level, m in spy.lines)


@pytest.mark.ros
def test_velocity_and_acceleration_limits_are_live_parameters(make_node):
    node = make_node()
    assert node.set_parameters([Parameter('max_joint_velocity', value=0.1)])[0].successful
    node.receive_trajectory(gait_like())                  # |q̇| up to 0.56 rad/s
    assert node.rejected_trajectories == 1
    assert node.set_parameters([Parameter('max_joint_velocity', value=50.0),
                                Parameter('max_joint_acceleration', value=0.5)])[1].successful
    node.receive_trajectory(gait_like())                  # |q̈| up to 0.97 rad/s^2
    assert node.rejected_trajectories == 2
    assert node.set_parameters([Parameter('max_joint_acceleration', value=5000.0)])[0] \
        .successful
    node.receive_trajectory(gait_like())
    assert node.accepted_trajectories == 1


@pytest.mark.ros
def test_repeated_single_point_at_time_zero_does_not_stall(make_node):
    node = make_node(real_time_factor=0.0, trajectory_wait=1.0)
    single = message([(0.0, [1.5] * N, [0.0] * N, [0.0] * N)])
    deadline = time.monotonic() + 3.0
    while time.monotonic() < deadline:
        node.receive_trajectory(single)
        node.pacer.tick()
    assert node.accepted_trajectories > 10
    # 3 s of wall time; stalled it made ~3 periods (one per trajectory_wait).
    assert node.simulation.t > 1.0, node.simulation.t
    np.testing.assert_allclose(node.simulation.q, 1.5)


@pytest.mark.ros
def test_lone_mu_s_below_mu_k_scales_mu_k(make_node):
    node = make_node()
    result = node.set_parameters([Parameter('mu_s', value=0.3)])[0]
    assert result.successful, result.reason
    assert node.get_parameter('mu_k').value == pytest.approx(0.24)
    assert (node.simulation.robot.mu_s, node.simulation.robot.mu_k) == \
        (0.3, pytest.approx(0.24))
    assert node.set_parameters([Parameter('mu_s', value=0.9)])[0].successful
    assert node.get_parameter('mu_k').value == pytest.approx(0.24)     # not needed: kept


@pytest.mark.ros
def test_friction_zones_one_at_a_time(make_node):
    node = make_node()
    set_one = lambda name, value: node.set_parameters([Parameter(name, value=value)])[0]  # noqa
    assert set_one('friction_zones.x_bounds', [1.0]).successful
    assert node.simulation.zones.mu_s == (0.6, 0.6)
    result = set_one('friction_zones.mu_s', [0.6, 0.2])
    assert result.successful, result.reason
    assert node.simulation.zones.lookup(2.0) == (0.2, pytest.approx(0.16))
    assert list(node.get_parameter('friction_zones.mu_k').value) == \
        [pytest.approx(0.48), pytest.approx(0.16)]
    assert set_one('friction_zones.x_bounds', [1.0, 2.0]).successful
    assert node.simulation.zones.mu_s == (0.6, 0.2, 0.2)
    assert not set_one('friction_zones.mu_s', [0.6, 0.2, 1e300]).successful
    assert set_one('friction_zones.x_bounds', []).successful
    assert node.simulation.zones.is_uniform


@pytest.mark.parametrize('asked, in_effect', [(150.0, 100.0), (30.0, 100.0 / 3.0),
                                              (20.0, 20.0)])
@pytest.mark.ros
def test_visualization_rate_reads_back_what_is_in_effect(make_node, asked, in_effect):
    node = make_node(visualization_rate=asked)
    assert node.get_parameter('visualization_rate').value == pytest.approx(in_effect)
    assert 1.0 / (node.outputs.visualization_every * node.pacer.period) == pytest.approx(in_effect)


@pytest.mark.ros
def test_max_phase_step_has_a_lower_bound(make_node, context):
    node = GaitNode(context=context)
    try:
        result = node.set_parameters([Parameter('max_phase_step', value=5e-324)])[0]
        assert not result.successful and 'max_phase_step' in result.reason
        # even if it got through (a spacing of 5e-324 s at 1 rad/s), no OverflowError
        assert len(horizon_times(OmegaSchedule(1.0, 0.0), 0.0, 3.0, 5e-324)) == 5000
    finally:
        node.destroy_node()


@pytest.mark.parametrize('tool', ['sweep', 'adapt'])
def test_cli_params_file_with_zones_the_simulator_refuses_fails_first(tool, tmp_path, capsys):
    from snake_ros.tools import adapt, sweep
    path = tmp_path / 'bad.yaml'
    path.write_text('snake_simulator:\n  ros__parameters:\n    friction_zones: '
                    '{x_bounds: [1.0], mu_s: [0.6, 1.0e+300], mu_k: [0.4, 0.4]}\n')
    out = tmp_path / 'out'
    argv = ['--params', str(path), '--out', str(out)]
    if tool == 'sweep':
        argv += ['--mu-s', '0.6', '--omega-deg', '100']
    else:
        argv += ['--scenario', 'constant']
    with pytest.raises(SystemExit) as stop:
        (sweep if tool == 'sweep' else adapt).main(argv)
    assert stop.value.code != 0
    assert 'friction_zones.mu_s[1] = 1e+300' in capsys.readouterr().err
    assert not out.exists()

"""
The gait's ``time_grid`` and the simulator's trajectory sampling are arrival-independent.

With ``time_grid`` true every joint_trajectory of the gait is a function of the clock
alone, so two gait nodes that start at different times and see different /clock ticks
publish trajectories that agree bit for bit where they overlap, and the simulator's
Trajectory samples the same joint motion from either of them, whatever time its
sampling block starts at. This is what makes lockstep stepping bit-identical to a free
run (test_ros_lockstep.py checks that end to end over DDS).
"""

import numpy as np
import pytest

from snake_ros.model.trajectory import Trajectory, validate_trajectory
from snake_ros.nodes.ros_common import to_seconds

from test_gait_node_params import GaitHarness

pytestmark = pytest.mark.ros

NAMES = [f'joint_{j}' for j in range(2, 11)]


def collect(context, first, step, until):
    """Trajectories of a time_grid gait whose clock starts at ``first`` and ticks by ``step``."""
    h = GaitHarness(context, time_grid=True)
    try:
        h.set_clock(first)
        h.step_clock(until, step=step)
        assert h.run_until(lambda: len(h.trajectories) >= 3, timeout=10.0)
        return list(h.trajectories)
    finally:
        h.close()


def knots(msg):
    """{absolute time in ns: (q, q̇, q̈) tuple} of a trajectory message."""
    stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
    out = {}
    for p in msg.points:
        t = stamp + p.time_from_start.sec * 1_000_000_000 + p.time_from_start.nanosec
        out[t] = (tuple(p.positions), tuple(p.velocities), tuple(p.accelerations))
    return out


def trajectory(msg):
    points = validate_trajectory(msg.joint_names, msg.points, NAMES, 3.0)
    return Trajectory(points, to_seconds(msg.header.stamp))


def test_time_grid_trajectories_agree_bit_for_bit_and_sample_alike(context):
    run_a = collect(context, first=0.01, step=0.01, until=1.2)
    run_b = collect(context, first=0.37, step=0.013, until=1.5)
    common = 0
    for a in run_a:
        for b in run_b:
            ka, kb = knots(a), knots(b)
            shared = set(ka) & set(kb)
            for t in shared:
                assert ka[t] == kb[t], f'knot at {t} ns differs between two gait runs'
            common += len(shared)
    assert common > 100, f'only {common} shared knots: the grid is not shared'
    # Stamps lie on the grid, at or before the gait's clock.
    spacing = np.diff(sorted(knots(run_a[0])))
    assert np.all(spacing == spacing[0])

    # The simulator samples the same motion from trajectories received at different
    # times, with its sampling blocks starting at different instants.
    late_a, late_b = trajectory(run_a[-1]), trajectory(run_b[-2])
    start = max(late_a.knot_times[0], late_b.knot_times[0])
    end = min(late_a.end_time, late_b.end_time)
    assert end - start > 1.0
    dt = 1e-3
    base = round(start, 3) + 0.01
    block_1 = base + dt * np.arange(1, 101)                     # one block from base
    block_2 = (base + 0.037) + dt * np.arange(1, 101)           # another from base + 37 dt
    steps_1 = np.arange(1, 101)
    overlap = steps_1[37:]                                     # instants in both blocks
    for first, second in ((late_a, late_a), (late_a, late_b)):
        q1, qd1, qdd1 = first.sample(block_1)
        q2, qd2, qdd2 = second.sample(block_2)
        assert np.array_equal(q1[overlap - 1], q2[overlap - 38])
        assert np.array_equal(qd1[overlap - 1], qd2[overlap - 38])
        assert np.array_equal(qdd1[overlap - 1], qdd2[overlap - 38])


def test_without_time_grid_the_stamp_is_now(context):
    h = GaitHarness(context)
    try:
        h.set_clock(0.37)
        h.step_clock(0.6, step=0.01)
        assert h.run_until(lambda: len(h.trajectories) >= 1, timeout=10.0)
        msg = h.trajectories[-1]
        assert to_seconds(msg.points[0].time_from_start) == 0.0
        assert to_seconds(msg.header.stamp) > 0.37
    finally:
        h.close()


@pytest.mark.parametrize('times', [[0.1 + 0.2, 0.3], [1.2 + 0.3, 1.0 + 0.5]])
def test_sample_times_that_mean_one_instant_give_one_sample(times):
    points = validate_trajectory(
        ['a'], [_point(0.0, [0.0]), _point(2.0, [1.0])], ['a'], 3.0)
    traj = Trajectory(points, 0.0)
    q = [traj.sample(t)[0][0] for t in times]
    assert q[0] == q[1]


def _point(seconds, positions):
    from trajectory_msgs.msg import JointTrajectoryPoint
    from snake_ros.nodes.ros_common import duration_msg
    return JointTrajectoryPoint(positions=positions, velocities=[0.5], accelerations=[0.0],
                                time_from_start=duration_msg(seconds))

"""
Lockstep determinism over DDS: StepSimulation(1) K times = a continuous run of K periods.

Each run (own domain, own simulator and gait processes, the gait on sim time with
``time_grid``) starts paused, steps N0 periods with StepSimulation until the gait's
trajectory is in force, resets the robot state (ResetSimulation SCOPE_STATE) at
T0 = N0 periods, and then either
- lockstep: calls StepSimulation(steps=1) K times, or
- continuous: plays (SetSimulationState PLAYING, real_time_factor 1) for K periods,
and records odom and joint_states. The K messages of each topic after T0 must be
byte-for-byte the same serialized messages in both runs.
"""

import time

from nav_msgs.msg import Odometry
import pytest
from rclpy.serialization import serialize_message
from ros_harness import assert_clean_exit, joint_state_is_finite, ros_session, stamp_seconds
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

pytestmark = pytest.mark.ros

srv = pytest.importorskip('simulation_interfaces.srv')
msg = pytest.importorskip('simulation_interfaces.msg')

K = 500                    # periods compared (5 s of sim time at 100 Hz)
N0 = 30                    # periods stepped before the reset at T0
PERIOD = 0.01              # s, one publish period (publish_rate 100 Hz)
TIMEOUT = 180.0            # s wall for any one wait
OK = msg.Result.RESULT_OK


def run(mode):
    """{'odom': [...], 'joint_states': [...]} serialized messages of the K periods after T0."""
    with ros_session() as ros:
        sim = ros.start('simulator', start_paused=True, real_time_factor=1.0)
        gait = ros.start('gait', use_sim_time=True, time_grid=True)
        odom = ros.subscribe('odom', Odometry)
        joints = ros.subscribe('joint_states', JointState)
        trajectories = ros.subscribe('joint_trajectory', JointTrajectory)
        step = ros.service('/snake_simulator/step_simulation', srv.StepSimulation)
        reset = ros.service('/snake_simulator/reset_simulation', srv.ResetSimulation)
        set_state = ros.service('/snake_simulator/set_simulation_state',
                                srv.SetSimulationState)

        for _ in range(N0):
            assert ros.call(step, srv.StepSimulation.Request(steps=1)).result.result == OK
        ros.spin_until(lambda: trajectories.count > 0, TIMEOUT, 'a joint_trajectory')
        ros.spin_for(0.5)             # the simulator's reader has it too
        reply = ros.call(reset, srv.ResetSimulation.Request(
            scope=srv.ResetSimulation.Request.SCOPE_STATE))
        assert reply.result.result == OK, reply.result.error_message
        t0 = N0 * PERIOD
        end = t0 + K * PERIOD

        started = time.monotonic()
        if mode == 'lockstep':
            for _ in range(K):
                reply = ros.call(step, srv.StepSimulation.Request(steps=1))
                assert reply.result.result == OK, reply.result.error_message
        else:
            play = srv.SetSimulationState.Request()
            play.state.state = msg.SimulationState.STATE_PLAYING
            assert ros.call(set_state, play).result.result == OK
            ros.spin_until(lambda: odom.count and stamp_seconds(odom.last.header.stamp)
                           >= end - 1e-6, TIMEOUT, f'odom at {end:.2f} s')
            pause = srv.SetSimulationState.Request()
            pause.state.state = msg.SimulationState.STATE_PAUSED
            assert ros.call(set_state, pause).result.result == OK
        wall = time.monotonic() - started

        def window(recorder):
            ros.spin_until(lambda: any(stamp_seconds(m.header.stamp) >= end - 1e-6
                                       for m in recorder.messages), TIMEOUT,
                           f'{recorder.topic} at {end:.2f} s')
            ros.spin_for(0.2)
            return [m for m in recorder.messages
                    if t0 + 1e-6 < stamp_seconds(m.header.stamp) <= end + 1e-6]

        out = {'odom': window(odom), 'joint_states': window(joints), 'wall': wall}
        assert_clean_exit(gait)
        assert_clean_exit(sim)
    return out


def test_lockstep_steps_are_bit_identical_to_a_continuous_run():
    lockstep = run('lockstep')
    continuous = run('continuous')
    for topic in ('odom', 'joint_states'):
        a, b = lockstep[topic], continuous[topic]
        assert len(a) == K, f'lockstep: {len(a)} {topic} messages after T0, not {K}'
        assert len(b) == K, f'continuous: {len(b)} {topic} messages after T0, not {K}'
        stamps = [stamp_seconds(m.header.stamp) for m in a]
        assert stamps == [stamp_seconds(m.header.stamp) for m in b]
        differ = [i for i, (x, y) in enumerate(zip(a, b))
                  if serialize_message(x) != serialize_message(y)]
        assert not differ, (f'{topic}: {len(differ)} of {K} messages differ, first at '
                            f'sim time {stamps[differ[0]]:.2f} s: {a[differ[0]]} != '
                            f'{b[differ[0]]}')
    # The gait drove the robot: the joints moved and the head travelled.
    joints = lockstep['joint_states']
    assert all(joint_state_is_finite(m) for m in joints)
    assert max(abs(p) for p in joints[-1].position) > 0.1
    first, last = lockstep['odom'][0].pose.pose.position, lockstep['odom'][-1].pose.pose.position
    travelled = ((last.x - first.x) ** 2 + (last.y - first.y) ** 2) ** 0.5
    assert travelled > 0.2, f'the head travelled only {travelled:.3f} m in {K} periods'
    print(f'lockstep: {K} StepSimulation(1) calls in {lockstep["wall"]:.2f} s wall '
          f'({K / lockstep["wall"]:.0f} steps/s); continuous run {continuous["wall"]:.2f} s; '
          f'{2 * K} odom and joint_states messages bit-identical; head travelled '
          f'{travelled:.3f} m')

"""
Faults (issue 3, process test 5).

- Kill the gait mid-run (SIGKILL, a crash): the simulator holds its joints (constant
  positions, zero velocity) and keeps publishing.
- Start the gait again: the joints move again.
- Restart the simulator (SIGINT, then a new process): the running gait and adaptation
  carry on without a restart of their own: the new simulator's joints move, gait/omega
  keeps coming and slip_factor is published again from the new simulator's odometry.
"""

import math
import signal
import time

import pytest
from ros_harness import (assert_clean_exit, joint_positions, joint_state_is_finite,
                         ros_session, stamp_seconds)
from sensor_msgs.msg import JointState
from snake_ros.model.measures import run_gait, SEPARATION_THRESHOLD_PP
from snake_ros.model.params import GaitParams, RobotParams
from std_msgs.msg import Float64

pytestmark = pytest.mark.ros

TIMEOUT = 120.0                 # s wall
OMEGA = math.radians(300.0)     # T = 1.2 s of sim time: quick cycles for slip_factor
REAL_TIME_FACTOR = 5.0
NAMES = RobotParams().joint_names
MOVING = 0.05                   # rad: joint travel that counts as motion
HOLD_SPAN = 0.5                 # s of sim time with constant joints that counts as held


def positions(msg):
    return joint_positions(msg, NAMES)


def travel(messages):
    """Largest range of any joint over ``messages`` (rad)."""
    if len(messages) < 2:
        return 0.0
    columns = list(zip(*[positions(m) for m in messages]))
    return max(max(c) - min(c) for c in columns)


def held_span(messages):
    """
    Return the sim time (s) over which the trailing ``messages`` hold still.

    Holding still: identical positions and zero velocities.
    """
    if not messages:
        return 0.0
    last = messages[-1]
    reference = positions(last)
    span_start = stamp_seconds(last.header.stamp)
    for m in reversed(messages):
        same = all(abs(a - b) < 1e-9 for a, b in zip(positions(m), reference))
        still = all(abs(v) < 1e-9 for v in m.velocity)
        if not (same and still):
            break
        span_start = stamp_seconds(m.header.stamp)
    return stamp_seconds(last.header.stamp) - span_start


def test_gait_crash_and_simulator_restart():
    model_slip = run_gait(RobotParams(), GaitParams(), OMEGA).slip_percent
    with ros_session() as ros:
        sim = ros.start('simulator', real_time_factor=REAL_TIME_FACTOR)
        gait = ros.start('gait', omega=OMEGA, use_sim_time=True)
        adaptation = ros.start('adaptation', enabled=False, use_sim_time=True)
        states = ros.subscribe('joint_states', JointState, keep=4000)
        slip = ros.subscribe('slip_factor', Float64)
        omega = ros.subscribe('gait/omega', Float64)

        ros.spin_until(lambda: travel(states.messages[-200:]) > MOVING and slip.count > 0,
                       TIMEOUT, 'joint motion and a slip_factor')

        # Crash of the gait: the simulator holds the joints and keeps publishing.
        assert gait.kill() == -signal.SIGKILL
        killed = time.monotonic()
        ros.spin_until(lambda: held_span(states.since(killed)) > HOLD_SPAN, TIMEOUT,
                       f'the joints to be held for {HOLD_SPAN} s of sim time')
        held = states.since(killed)
        hold_posture = positions(held[-1])
        hold_stamp = stamp_seconds(held[-1].header.stamp)
        ros.spin_until(lambda: stamp_seconds(states.last.header.stamp) > hold_stamp + 1.0,
                       TIMEOUT, 'joint_states to keep coming while held')
        for m in states.since(killed):
            assert joint_state_is_finite(m)
        for m in [m for m in states.messages if stamp_seconds(m.header.stamp) >= hold_stamp]:
            assert positions(m) == hold_posture, 'joints moved with no gait running'
        assert sim.alive() and adaptation.alive()
        print(f'faults: joints held at sim time {hold_stamp:.2f} s, '
              f'{len(states.since(killed))} joint_states since the kill')

        # The gait comes back: motion resumes.
        gait = ros.start('gait', label='gait_restarted', omega=OMEGA, use_sim_time=True)
        restarted = time.monotonic()
        ros.spin_until(lambda: travel(states.since(restarted)) > MOVING, TIMEOUT,
                       'motion after the gait restarted')

        # The simulator restarts; gait and adaptation keep their processes.
        assert_clean_exit(sim)
        gait_pid, adaptation_pid = gait.pid, adaptation.pid
        sim = ros.start('simulator', label='simulator_restarted',
                        real_time_factor=REAL_TIME_FACTOR)
        restarted = time.monotonic()
        slips_before = slip.count
        omegas_before = omega.count
        ros.spin_until(lambda: travel(states.since(restarted)) > MOVING, TIMEOUT,
                       'the restarted simulator to be driven by the running gait')
        # The first cycles after the restart may still hold the robot at rest (the new
        # simulator is discovered, then the trajectory arrives): wait for a cycle of
        # normal motion, on the model's slip for this ω.
        ros.spin_until(lambda: any(abs(m.data - model_slip) < SEPARATION_THRESHOLD_PP
                                   for m in slip.messages[slips_before:]), TIMEOUT,
                       f"a slip_factor near the model's {model_slip:.2f} % after the restart")
        ros.spin_until(lambda: omega.count >= omegas_before + 5, TIMEOUT,
                       'gait/omega after the restart')
        assert all(math.isfinite(m.data) for m in slip.messages)
        assert all(joint_state_is_finite(m) for m in states.since(restarted))
        assert gait.alive() and adaptation.alive()
        assert (gait.pid, adaptation.pid) == (gait_pid, adaptation_pid)
        print(f'faults: after the simulator restart {len(states.since(restarted))} joint_states, '
              f'travel {travel(states.since(restarted)):.3f} rad, slip_factor '
              f'{[round(m.data, 2) for m in slip.messages[slips_before:]]} %, '
              f'{omega.count - omegas_before} gait/omega')

        for proc in (adaptation, gait, sim):
            assert_clean_exit(proc)

#!/usr/bin/env python3
"""
Step rate through the standard interface against the free run, in one run.

Starts the installed ``simulator`` (real_time_factor 0, 100 Hz publish rate: one step =
one publish period = 0.01 s of sim time) and ``gait`` (use_sim_time, time_grid) on a ROS
domain of its own, with a probe node subscribed to odom and joint_states (as a lockstep
client would be), then measures for ``--duration`` wall seconds each:

1. free run: publish periods per wall second, from /clock (sim time / period);
2. ``StepSimulation(steps=1)`` called back to back by one rclpy client (the call
   returns when the step is done and published): steps per wall second;
3. ``StepSimulation(steps=10)`` and ``(steps=100)`` the same way;
4. the ``SimulateSteps`` action, one goal of many steps (one step per turn of the
   simulator's executor, feedback after each), steps per wall second until canceled.

The load average before and after is printed: other processes share the machine, so
compare the ratios of one run.

Usage:  .venv/bin/python benchmarks/bench_stepping.py [--duration 10]
"""

import argparse
import os
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                                'test'))

from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.action import ActionClient  # noqa: E402
from ros_harness import NodeProcess, reserved_domain, stamp_seconds, TestNode  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from simulation_interfaces.action import SimulateSteps  # noqa: E402
from simulation_interfaces.msg import Result, SimulationState  # noqa: E402
from simulation_interfaces.srv import SetSimulationState, StepSimulation  # noqa: E402

from snake_ros.nodes.qos import STATE_SUBSCRIBER_QOS  # noqa: E402

NS = '/snake_simulator/'
PERIOD = 0.01
STARTUP_TIMEOUT = 120.0


def call(probe, client, request):
    """One service call, spinning the probe's executor until the reply is in."""
    future = client.call_async(request)
    while not future.done():
        probe.executor.spin_once(timeout_sec=1.0)
    return future.result()


def step_rate(probe, client, steps, duration):
    request = StepSimulation.Request(steps=steps)
    calls = 0
    start = time.monotonic()
    while time.monotonic() - start < duration:
        reply = call(probe, client, request)
        assert reply.result.result == Result.RESULT_OK, reply.result.error_message
        calls += 1
    return calls * steps / (time.monotonic() - start)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--duration', type=float, default=10.0,
                        help='wall seconds per measurement (default 10)')
    args = parser.parse_args()
    duration = args.duration
    load_before = os.getloadavg()
    with reserved_domain() as domain:
        sim = NodeProcess('simulator', domain, {'real_time_factor': 0.0})
        gait = NodeProcess('gait', domain, {'use_sim_time': True, 'time_grid': True})
        probe = TestNode(domain, name='bench_stepping')
        try:
            clock = probe.subscribe('/clock', Clock, keep=4)
            probe.subscribe('odom', Odometry, qos=STATE_SUBSCRIBER_QOS, keep=10)
            probe.subscribe('joint_states', JointState, qos=STATE_SUBSCRIBER_QOS, keep=10)
            step = probe.service(NS + 'step_simulation', StepSimulation, STARTUP_TIMEOUT)
            set_state = probe.service(NS + 'set_simulation_state', SetSimulationState,
                                      STARTUP_TIMEOUT)
            probe.spin_until(lambda: clock.count > 0, STARTUP_TIMEOUT, 'first /clock',
                             [sim, gait])
            probe.spin_for(3.0)                       # warm-up: first trajectories, numba

            t0_wall, t0_sim = time.monotonic(), stamp_seconds(clock.last.clock)
            probe.spin_for(duration)
            free = (stamp_seconds(clock.last.clock) - t0_sim) / PERIOD / (
                time.monotonic() - t0_wall)

            pause = SetSimulationState.Request()
            pause.state.state = SimulationState.STATE_PAUSED
            assert call(probe, set_state, pause).result.result == Result.RESULT_OK
            single = step_rate(probe, step, 1, duration)
            ten = step_rate(probe, step, 10, duration)
            hundred = step_rate(probe, step, 100, duration)

            client = ActionClient(probe.node, SimulateSteps, NS + 'simulate_steps')
            probe.spin_until(client.server_is_ready, STARTUP_TIMEOUT, 'simulate_steps')
            progress = []
            goal_future = client.send_goal_async(
                SimulateSteps.Goal(steps=10 ** 9),
                feedback_callback=lambda f: progress.append(
                    (time.monotonic(), f.feedback.completed_steps)))
            goal = probe.wait_future(goal_future, STARTUP_TIMEOUT, 'goal accepted')
            probe.spin_until(lambda: len(progress) > 10, STARTUP_TIMEOUT, 'feedback')
            first = progress[-1]
            probe.spin_for(duration)
            last = progress[-1]
            probe.wait_future(goal.cancel_goal_async(), STARTUP_TIMEOUT, 'cancel')
            probe.wait_future(goal.get_result_async(), STARTUP_TIMEOUT, 'result')
            action_rate = (last[1] - first[1]) / (last[0] - first[0])
        finally:
            probe.close()
            codes = {p.label: p.stop() for p in (gait, sim)}
    load_after = os.getloadavg()
    print(f'one step = one publish period = {PERIOD:g} s of sim time; '
          f'{duration:g} s wall per figure; gait on sim time (time_grid)')
    print(f'free run, real_time_factor 0:      {free:8.0f} periods/s  (1.00)')
    print(f'StepSimulation(steps=1) loop:      {single:8.0f} steps/s    ({single / free:.2f})')
    print(f'StepSimulation(steps=10) loop:     {ten:8.0f} steps/s    ({ten / free:.2f})')
    print(f'StepSimulation(steps=100) loop:    {hundred:8.0f} steps/s    ({hundred / free:.2f})')
    print(f'SimulateSteps action (feedback):   {action_rate:8.0f} steps/s    '
          f'({action_rate / free:.2f})')
    print(f'load average before {load_before[0]:.2f}, after {load_after[0]:.2f}; '
          f'exit codes {codes}')
    return 0 if all(code == 0 for code in codes.values()) else 1


if __name__ == '__main__':
    sys.exit(main())

"""
Live parameters (issue 3, process tests 2 and 3) on the running nodes.

They are set and read with rclpy's parameter client through the rcl_interfaces
services, as ``ros2 param set/get`` do.

- Live μ: at ω = 600°/s, lowering μ_s and μ_k on the running simulator lifts the
  measured slip factor above the plateau; an invalid set is refused with a reason and
  the old value stays in force.
- Live ω: setting ``omega`` on the gait moves ``gait/omega`` and ``gait/celerity``,
  and ``joint_states`` positions never jump by more than one publish period's motion.
"""

import math

import pytest
from ros_harness import (assert_clean_exit, joint_positions, joint_state_is_finite,
                         ros_session, stamp_seconds)
from sensor_msgs.msg import JointState
from snake_ros.model.gait import SerpenoidGait
from snake_ros.model.measures import run_gait, SEPARATION_THRESHOLD_PP
from snake_ros.model.params import GaitParams, RobotParams
from std_msgs.msg import Float64

pytestmark = pytest.mark.ros

TIMEOUT = 120.0   # s wall

# ------------------------------------------------------------------ live μ
OMEGA_FAST = math.radians(600.0)
PLATEAU_OMEGA = math.radians(20.0)      # the sweep's lowest ω, where the plateau is read
MU_HIGH = (2.0, 1.6)                    # μ_s, μ_k: 600°/s is still on the plateau
MU_LOW = (0.3, 0.24)                    # 600°/s is past separation
CYCLES_BEFORE = 3                       # slip messages before the change
CYCLES_AFTER = 4                        # slip messages after it (the first spans it)
LIVE_MU_RTF = 5.0


def test_live_mu_lifts_slip_and_invalid_set_is_refused():
    gait_params = GaitParams(omega=OMEGA_FAST)
    high = RobotParams(mu_s=MU_HIGH[0], mu_k=MU_HIGH[1])
    low = RobotParams(mu_s=MU_LOW[0], mu_k=MU_LOW[1])
    plateau = run_gait(high, gait_params, PLATEAU_OMEGA).slip_percent
    # The model agrees that the change crosses the point of separation.
    assert run_gait(high, gait_params, OMEGA_FAST).slip_percent < plateau + 0.5
    assert run_gait(low, gait_params, OMEGA_FAST).slip_percent > plateau + 10.0

    with ros_session() as ros:
        sim = ros.start('simulator', mu_s=MU_HIGH[0], mu_k=MU_HIGH[1],
                        real_time_factor=LIVE_MU_RTF)
        gait = ros.start('gait', omega=OMEGA_FAST, use_sim_time=True)
        adaptation = ros.start('adaptation', enabled=False, use_sim_time=True)
        slip = ros.subscribe('slip_factor', Float64)
        ros.spin_until(lambda: slip.count >= CYCLES_BEFORE, TIMEOUT,
                       f'{CYCLES_BEFORE} slip_factor messages')
        slip_high = slip.last.data
        assert abs(slip_high - plateau) < SEPARATION_THRESHOLD_PP, (
            f'slip {slip_high:.2f} % at μ_s={MU_HIGH[0]} is not on the plateau '
            f'{plateau:.2f} %')

        params = ros.parameters('snake_simulator')
        assert params.get('mu_s', 'mu_k') == list(MU_HIGH)
        # One parameter per request, as `ros2 param set`; μ_k first so μ_k <= μ_s holds.
        for name, value in (('mu_k', MU_LOW[1]), ('mu_s', MU_LOW[0])):
            result = params.set(name, value)
            assert result.successful, f'set {name}={value} refused: {result.reason}'
        assert params.get('mu_s', 'mu_k') == list(MU_LOW)
        changed_at = slip.count
        ros.spin_until(lambda: slip.count >= changed_at + CYCLES_AFTER, TIMEOUT,
                       f'{CYCLES_AFTER} slip_factor messages after lowering μ')
        slip_low = slip.last.data
        assert math.isfinite(slip_low)
        print(f'live mu: plateau {plateau:.2f} %, slip at mu_s={MU_HIGH[0]}: {slip_high:.2f} %, '
              f'after lowering to mu_s={MU_LOW[0]}: {slip_low:.2f} % (model '
              f'{run_gait(low, gait_params, OMEGA_FAST).slip_percent:.2f} %)')
        assert slip_low > plateau + SEPARATION_THRESHOLD_PP, (
            f'slip {slip_low:.2f} % after lowering μ to {MU_LOW} is not above the plateau '
            f'{plateau:.2f} % (+{SEPARATION_THRESHOLD_PP} pp)')

        # Invalid sets: refused with a reason naming the parameter; the old value stays.
        for name, value in (('mu_s', -0.5), ('mu_k', MU_LOW[0] + 0.2), ('mu_s', math.nan),
                            ('friction_velocity_eps', 0.0)):
            before = params.get_one(name)
            result = params.set(name, value)
            assert not result.successful, f'set {name}={value} was accepted'
            assert name in result.reason, f'reason {result.reason!r} does not name {name}'
            assert params.get_one(name) == before, f'{name} changed by a refused set'
            print(f'refused {name}={value}: {result.reason}')
        assert params.get('mu_s', 'mu_k') == list(MU_LOW)
        assert all(p.alive() for p in (sim, gait, adaptation))

        for proc in (adaptation, gait, sim):
            assert_clean_exit(proc)


# ------------------------------------------------------------------ live ω
OMEGA_START = math.radians(100.0)
OMEGA_SET = math.radians(200.0)         # by parameter
OMEGA_CMD = math.radians(150.0)         # by gait/omega_cmd
PUBLISH_RATE = 100.0                    # Hz of sim time, joint_states
LIVE_OMEGA_RTF = 2.0                    # slow enough that no joint_states is missed
JUMP_MARGIN = 1.10                      # quintic interpolation may overshoot a little


def _follows(recorder, value):
    return recorder.count > 0 and abs(recorder.last.data - value) < 1e-9


def test_live_omega_follows_and_joints_do_not_jump():
    robot = RobotParams()
    serpenoid = SerpenoidGait(robot, GaitParams())
    names = robot.joint_names
    with ros_session() as ros:
        sim = ros.start('simulator', real_time_factor=LIVE_OMEGA_RTF,
                        publish_rate=PUBLISH_RATE)
        gait = ros.start('gait', omega=OMEGA_START, use_sim_time=True)
        omega = ros.subscribe('gait/omega', Float64)
        celerity = ros.subscribe('gait/celerity', Float64)
        states = ros.subscribe('joint_states', JointState)
        ros.spin_until(lambda: _follows(omega, OMEGA_START) and states.count > 20, TIMEOUT,
                       'gait/omega and joint_states')
        params = ros.parameters('snake_gait')
        assert params.get_one('omega') == OMEGA_START

        # The joints are on the gait once a trajectory is in force: until then (a gait
        # that starts late under load) the simulator holds its initial pose, q = 0.
        ros.spin_until(lambda: max(abs(v) for v in joint_positions(states.last, names))
                       > 0.1 * serpenoid.amplitude, TIMEOUT, 'joints on the gait')
        # Let the joints move for a while, then change ω by parameter.
        first_stamp = stamp_seconds(states.last.header.stamp)
        ros.spin_until(lambda: stamp_seconds(states.last.header.stamp) > first_stamp + 1.0,
                       TIMEOUT, 'one second of joint motion')
        result = params.set('omega', OMEGA_SET)
        assert result.successful, result.reason
        ros.spin_until(lambda: _follows(omega, OMEGA_SET), TIMEOUT, 'gait/omega to follow')
        ros.spin_until(lambda: _follows(celerity, serpenoid.celerity(OMEGA_SET)), TIMEOUT,
                       'gait/celerity to follow')
        assert params.get_one('omega') == OMEGA_SET

        # An invalid ω is refused and changes nothing.
        refused = params.set('omega', -1.0)
        assert not refused.successful and 'omega' in refused.reason, refused.reason
        assert params.get_one('omega') == OMEGA_SET

        # By command: the parameter read back is the ω in use.
        command = ros.publisher('gait/omega_cmd', Float64)
        set_stamp = stamp_seconds(states.last.header.stamp)
        ros.spin_until(lambda: stamp_seconds(states.last.header.stamp) > set_stamp + 1.0,
                       TIMEOUT, 'one second at the new ω')
        command.publish(Float64(data=OMEGA_CMD))
        ros.spin_until(lambda: _follows(omega, OMEGA_CMD), TIMEOUT, 'gait/omega to the command')
        assert params.get_one('omega') == OMEGA_CMD
        cmd_stamp = stamp_seconds(states.last.header.stamp)
        ros.spin_until(lambda: stamp_seconds(states.last.header.stamp) > cmd_stamp + 1.0,
                       TIMEOUT, 'one second after the command')

        # No jump: between consecutive joint_states, |Δq| <= A ω_max Δt (+ margin).
        # Only after the first second, when the joints are on the gait.
        samples = [(stamp_seconds(m.header.stamp), joint_positions(m, names))
                   for m in states.messages if stamp_seconds(m.header.stamp) >= first_stamp]
        assert all(joint_state_is_finite(m) for m in states.messages)
        assert len(samples) > 3 * PUBLISH_RATE
        omega_max = max(OMEGA_START, OMEGA_SET, OMEGA_CMD)
        worst = 0.0
        for (t0, q0), (t1, q1) in zip(samples, samples[1:]):
            assert t1 > t0, f'joint_states stamps not increasing at {t0} s'
            allowed = JUMP_MARGIN * serpenoid.amplitude * omega_max * (t1 - t0)
            jump = max(abs(b - a) for a, b in zip(q0, q1))
            worst = max(worst, jump / allowed)
            assert jump <= allowed, (
                f'joint_states jump {jump:.4f} rad between {t0:.3f} s and {t1:.3f} s; one '
                f'publish period moves at most {allowed / JUMP_MARGIN:.4f} rad')
        print(f'live omega: {len(samples)} joint_states, worst jump {worst:.3f} of one '
              'publish period of motion (x1.10 allowed)')
        # The joints really moved (the check above is not vacuous).
        travel = max(max(q) - min(q) for q in zip(*[q for _, q in samples]))
        assert travel > serpenoid.amplitude

        for proc in (gait, sim):
            assert_clean_exit(proc)

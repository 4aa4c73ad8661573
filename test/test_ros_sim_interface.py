"""
The standard simulation interface (simulation_interfaces) and /tf, over DDS.

One simulator process (and, for /tf, a gait) per test; every call goes through the
simulator's services under its namespace (/snake_simulator/...). Result codes are those
of the standard: Result.RESULT_*, SetSimulationState.Response.ALREADY_IN_TARGET_STATE /
INCORRECT_TRANSITION, SetEntityState.Response.INVALID_POSE.
"""

import math

from nav_msgs.msg import Odometry
import pytest
from rclpy.action import ActionClient
from ros_harness import assert_clean_exit, ros_session, stamp_seconds, yaw_of
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from snake_ros.nodes.qos import FEEDBACK_QOS

pytestmark = pytest.mark.ros

srv = pytest.importorskip('simulation_interfaces.srv')
msg = pytest.importorskip('simulation_interfaces.msg')
action = pytest.importorskip('simulation_interfaces.action')
tf2_msgs = pytest.importorskip('tf2_msgs.msg')

NS = '/snake_simulator/'
TIMEOUT = 120.0
PERIOD = 0.01
R = msg.Result
S = msg.SimulationState
F = msg.SimulatorFeatures


class Standard:
    """Clients of every simulation_interfaces service of the simulator."""

    def __init__(self, ros):
        self.ros = ros
        self.clients = {name: ros.service(NS + name, kind) for name, kind in (
            ('get_simulator_features', srv.GetSimulatorFeatures),
            ('get_simulation_state', srv.GetSimulationState),
            ('set_simulation_state', srv.SetSimulationState),
            ('step_simulation', srv.StepSimulation),
            ('reset_simulation', srv.ResetSimulation),
            ('get_entity_state', srv.GetEntityState),
            ('set_entity_state', srv.SetEntityState))}

    def call(self, name, request):
        return self.ros.call(self.clients[name], request, timeout=TIMEOUT,
                             repeatable=name.startswith('get_'))

    def state(self):
        reply = self.call('get_simulation_state', srv.GetSimulationState.Request())
        assert reply.result.result == R.RESULT_OK
        return reply.state.state

    def set_state(self, state):
        request = srv.SetSimulationState.Request()
        request.state.state = state
        return self.call('set_simulation_state', request).result

    def step(self, steps):
        return self.call('step_simulation', srv.StepSimulation.Request(steps=steps)).result

    def reset(self, scope):
        return self.call('reset_simulation', srv.ResetSimulation.Request(scope=scope)).result

    def entity(self, name='snake'):
        return self.call('get_entity_state', srv.GetEntityState.Request(entity=name))

    def set_entity(self, state, name='snake'):
        return self.call('set_entity_state',
                         srv.SetEntityState.Request(entity=name, state=state)).result


def entity_state(x=0.0, y=0.0, yaw=0.0, vx=0.0, vy=0.0, wz=0.0, frame='odom'):
    state = msg.EntityState()
    state.header.frame_id = frame
    state.pose.position.x, state.pose.position.y = x, y
    state.pose.orientation.z, state.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
    state.twist.linear.x, state.twist.linear.y, state.twist.angular.z = vx, vy, wz
    return state


def test_features_states_and_stepping():
    with ros_session() as ros:
        sim = ros.start('simulator', real_time_factor=1.0)
        std = Standard(ros)
        odom = ros.subscribe('odom', Odometry)
        joints = ros.subscribe('joint_states', JointState)
        clock = ros.subscribe('/clock', Clock)

        features = std.call('get_simulator_features', srv.GetSimulatorFeatures.Request())
        assert sorted(features.features.features) == sorted([
            F.ENTITY_STATE_GETTING, F.ENTITY_STATE_SETTING, F.SIMULATION_RESET,
            F.SIMULATION_RESET_TIME, F.SIMULATION_RESET_STATE, F.SIMULATION_STATE_GETTING,
            F.SIMULATION_STATE_SETTING, F.SIMULATION_STATE_PAUSE, F.STEP_SIMULATION_SINGLE,
            F.STEP_SIMULATION_MULTIPLE, F.STEP_SIMULATION_ACTION])
        assert 'one step = one publish period = 0.01 s' in features.features.custom_info

        # Playing: stepping is refused, PLAYING again is "already".
        assert std.state() == S.STATE_PLAYING
        refused = std.step(1)
        assert refused.result == R.RESULT_OPERATION_FAILED and 'pause' in refused.error_message
        assert std.set_state(S.STATE_PLAYING).result == \
            srv.SetSimulationState.Response.ALREADY_IN_TARGET_STATE
        unsupported = std.set_state(S.STATE_QUITTING)
        assert unsupported.result == R.RESULT_FEATURE_UNSUPPORTED
        assert 'QUITTING' in unsupported.error_message

        # Paused: N steps publish N states and /clock of the last, then return.
        assert std.set_state(S.STATE_PAUSED).result == R.RESULT_OK
        assert std.state() == S.STATE_PAUSED
        ros.spin_for(0.3)
        last = stamp_seconds(odom.last.header.stamp)
        odom.clear()
        joints.clear()
        assert std.step(25).result == R.RESULT_OK
        ros.spin_until(lambda: len(odom.messages) >= 25 and len(joints.messages) >= 25,
                       TIMEOUT, '25 stepped odom and joint_states')
        ros.spin_for(0.3)
        for recorder in (odom, joints):
            stamps = [stamp_seconds(m.header.stamp) for m in recorder.messages]
            assert len(stamps) == 25, f'{recorder.topic}: {len(stamps)} messages, not 25'
            assert stamps == pytest.approx([last + PERIOD * (i + 1) for i in range(25)],
                                           abs=1e-9)
        ros.spin_until(lambda: abs(stamp_seconds(clock.last.clock) - (last + 25 * PERIOD))
                       < 1e-9, TIMEOUT, '/clock at the last stepped period')
        entity = std.entity()
        assert entity.result.result == R.RESULT_OK
        assert stamp_seconds(entity.state.header.stamp) == pytest.approx(last + 25 * PERIOD)

        # The action: feedback after every step, then success; sim time advanced by N.
        client = ActionClient(ros.node.node, action.SimulateSteps, NS + 'simulate_steps',
                              feedback_sub_qos_profile=FEEDBACK_QOS)
        ros.spin_until(client.server_is_ready, TIMEOUT, 'the simulate_steps action')
        # The feedback topic itself: rclpy's ActionClient drops feedback that it takes
        # after the goal's result, and the two come on separate topics.
        published = ros.subscribe(NS + 'simulate_steps/_action/feedback',
                                  action.SimulateSteps.Impl.FeedbackMessage, qos=FEEDBACK_QOS)
        feedback = []
        goal = ros.node.wait_future(client.send_goal_async(
            action.SimulateSteps.Goal(steps=40),
            feedback_callback=lambda f: feedback.append(f.feedback)), TIMEOUT, 'goal')
        assert goal.accepted
        result = ros.node.wait_future(goal.get_result_async(), TIMEOUT, 'action result')
        assert result.result.result.result == R.RESULT_OK
        ros.spin_until(lambda: len(published.messages) >= 40, TIMEOUT, '40 feedback messages')
        steps = [m.feedback for m in published.messages]
        assert [f.completed_steps for f in steps] == list(range(1, 41))
        assert [f.remaining_steps for f in steps] == list(range(39, -1, -1))
        assert feedback and all(f.completed_steps <= 40 for f in feedback)
        after = std.entity().state.header.stamp
        assert stamp_seconds(after) == pytest.approx(last + 65 * PERIOD)

        # Cancel a long goal: it stops early, canceled, with the steps done so far.
        feedback.clear()
        goal = ros.node.wait_future(client.send_goal_async(
            action.SimulateSteps.Goal(steps=1_000_000),
            feedback_callback=lambda f: feedback.append(f.feedback)), TIMEOUT, 'goal')
        ros.spin_until(lambda: len(feedback) >= 5, TIMEOUT, 'feedback of the long goal')
        published.clear()
        ros.node.wait_future(goal.cancel_goal_async(), TIMEOUT, 'cancel')
        result = ros.node.wait_future(goal.get_result_async(), TIMEOUT, 'canceled result')
        assert result.status == 5        # action_msgs/GoalStatus.STATUS_CANCELED
        assert 'canceled after' in result.result.result.error_message
        done = stamp_seconds(std.entity().state.header.stamp) - stamp_seconds(after)
        assert 5 * PERIOD - 1e-9 <= done < 1_000_000 * PERIOD / 10

        # STOPPED = paused and reset (time 0, initial pose); it cannot be paused, only played.
        assert std.set_state(S.STATE_STOPPED).result == R.RESULT_OK
        assert std.state() == S.STATE_STOPPED
        assert stamp_seconds(std.entity().state.header.stamp) == 0.0
        assert std.set_state(S.STATE_PAUSED).result == \
            srv.SetSimulationState.Response.INCORRECT_TRANSITION
        assert std.set_state(S.STATE_STOPPED).result == \
            srv.SetSimulationState.Response.ALREADY_IN_TARGET_STATE
        assert std.step(3).result == R.RESULT_OK        # a step leaves STOPPED for PAUSED
        assert std.state() == S.STATE_PAUSED
        assert std.set_state(S.STATE_PLAYING).result == R.RESULT_OK
        ros.spin_until(lambda: stamp_seconds(odom.last.header.stamp) > 0.5, TIMEOUT,
                       'sim time runs again after play')
        assert_clean_exit(sim)


def test_reset_scopes_and_entity_state():
    with ros_session() as ros:
        sim = ros.start('simulator', start_paused=True, initial_x=0.5, initial_y=-0.25,
                        initial_yaw=math.pi)
        std = Standard(ros)
        assert std.state() == S.STATE_PAUSED            # start_paused
        assert std.step(50).result == R.RESULT_OK
        start = std.entity().state
        assert (start.pose.position.x, start.pose.position.y) == (0.5, -0.25)

        # Set a pose and twist in odom; read back the same (no step in between).
        moved = entity_state(x=1.0, y=2.0, yaw=0.5, vx=0.1, vy=-0.05, wz=0.2)
        assert std.set_entity(moved).result == R.RESULT_OK
        got = std.entity().state
        assert got.header.frame_id == 'odom'
        assert got.pose.position.x == pytest.approx(1.0, abs=1e-12)
        assert got.pose.position.y == pytest.approx(2.0, abs=1e-12)
        assert yaw_of(got.pose.orientation) == pytest.approx(0.5, abs=1e-12)
        assert got.twist.linear.x == pytest.approx(0.1, abs=1e-12)
        assert got.twist.linear.y == pytest.approx(-0.05, abs=1e-12)
        assert got.twist.angular.z == pytest.approx(0.2, abs=1e-12)
        assert stamp_seconds(got.header.stamp) == pytest.approx(0.5)
        # '' is the world frame too; one step moves the robot by about v * period.
        assert std.set_entity(entity_state(x=1.0, y=2.0, yaw=0.5, vx=0.1, frame='')).result \
            == R.RESULT_OK
        assert std.step(1).result == R.RESULT_OK
        stepped = std.entity().state
        assert stepped.pose.position.x - 1.0 == pytest.approx(0.1 * PERIOD, rel=0.3)

        # Bad requests: one-line reasons naming the field, the last good state stays.
        invalid = srv.SetEntityState.Response.INVALID_POSE
        tilted = entity_state()
        tilted.pose.orientation.x, tilted.pose.orientation.w = math.sin(0.1), math.cos(0.1)
        lifted = entity_state()
        lifted.pose.position.z = 0.3
        not_unit = entity_state()
        not_unit.pose.orientation.w = 0.5
        nan = entity_state(x=math.nan)
        climbing = entity_state(vx=0.1)
        climbing.twist.linear.z = 1.0
        rolling = entity_state()
        rolling.twist.angular.x = 0.5
        for name, state, code, field in (
                ('map frame', entity_state(frame='map'), R.RESULT_OPERATION_FAILED,
                 'header.frame_id'),
                ('tilt', tilted, invalid, 'orientation'),
                ('z', lifted, invalid, 'position.z'),
                ('norm', not_unit, invalid, 'orientation'),
                ('nan', nan, invalid, 'position.x'),
                ('far', entity_state(x=2e6), invalid, 'position.x'),
                ('linear.z', climbing, R.RESULT_OPERATION_FAILED, 'twist.linear.z'),
                ('angular.x', rolling, R.RESULT_OPERATION_FAILED, 'twist.angular.x')):
            result = std.set_entity(state)
            assert result.result == code, (name, result)
            assert field in result.error_message and '\n' not in result.error_message, name
        missing = std.set_entity(entity_state(), name='tree')
        assert missing.result == R.RESULT_NOT_FOUND and "'tree'" in missing.error_message
        assert std.entity('tree').result.result == R.RESULT_NOT_FOUND
        kept = std.entity().state
        assert kept.pose == stepped.pose and kept.twist == stepped.twist

        # SCOPE_STATE: initial pose at rest, time kept.
        t = stamp_seconds(kept.header.stamp)
        assert std.reset(srv.ResetSimulation.Request.SCOPE_STATE).result == R.RESULT_OK
        state = std.entity().state
        assert (state.pose.position.x, state.pose.position.y) == (0.5, -0.25)
        assert state.twist.linear.x == 0.0 and state.twist.angular.z == 0.0
        assert stamp_seconds(state.header.stamp) == pytest.approx(t)

        # SCOPE_TIME: time 0, pose and twist kept.
        assert std.set_entity(moved).result == R.RESULT_OK
        assert std.reset(srv.ResetSimulation.Request.SCOPE_TIME).result == R.RESULT_OK
        state = std.entity().state
        assert stamp_seconds(state.header.stamp) == 0.0
        assert state.pose.position.x == pytest.approx(1.0, abs=1e-12)
        assert state.twist.linear.x == pytest.approx(0.1, abs=1e-12)

        # SCOPE_ALL and SCOPE_DEFAULT: both.
        for scope in (srv.ResetSimulation.Request.SCOPE_ALL,
                      srv.ResetSimulation.Request.SCOPE_DEFAULT):
            assert std.step(10).result == R.RESULT_OK
            assert std.set_entity(moved).result == R.RESULT_OK
            assert std.reset(scope).result == R.RESULT_OK
            state = std.entity().state
            assert stamp_seconds(state.header.stamp) == 0.0
            assert (state.pose.position.x, state.pose.position.y) == (0.5, -0.25)
        unsupported = std.reset(srv.ResetSimulation.Request.SCOPE_SPAWNED)
        assert unsupported.result == R.RESULT_FEATURE_UNSUPPORTED
        assert 'scope = 4' in unsupported.error_message
        assert_clean_exit(sim)


def test_tf_matches_odom():
    with ros_session() as ros:
        sim = ros.start('simulator', real_time_factor=2.0)
        gait = ros.start('gait', use_sim_time=True)
        odom = ros.subscribe('odom', Odometry)
        tf = ros.subscribe('/tf', tf2_msgs.TFMessage)
        ros.spin_until(lambda: odom.count > 0 and abs(odom.last.pose.pose.position.x) > 0.05,
                       TIMEOUT, 'the robot to move')
        ros.spin_for(1.0)
        by_stamp = {(m.header.stamp.sec, m.header.stamp.nanosec): m for m in odom.messages}
        matched = 0
        for message in tf.messages:
            assert len(message.transforms) == 1
            t = message.transforms[0]
            assert t.header.frame_id == 'odom' and t.child_frame_id == 'head_link'
            o = by_stamp.get((t.header.stamp.sec, t.header.stamp.nanosec))
            if o is None:
                continue
            matched += 1
            p, q = o.pose.pose.position, o.pose.pose.orientation
            assert (t.transform.translation.x, t.transform.translation.y,
                    t.transform.translation.z) == (p.x, p.y, p.z)
            assert (t.transform.rotation.x, t.transform.rotation.y, t.transform.rotation.z,
                    t.transform.rotation.w) == (q.x, q.y, q.z, q.w)
        # One /tf per publish period, as odom (both reliable, deep queues).
        assert matched > 100 and matched >= 0.9 * min(len(tf.messages), len(odom.messages))
        stamps = sorted(stamp_seconds(m.transforms[0].header.stamp) for m in tf.messages)
        gaps = [b - a for a, b in zip(stamps, stamps[1:])]
        assert max(gaps) < 2.5 * PERIOD and min(gaps) > 0.5 * PERIOD
        # The type hash seen on the graph is the one of the released tf2_msgs/TFMessage.
        info = ros.node.publishers_of('/tf')
        assert info and info[0].topic_type == 'tf2_msgs/msg/TFMessage'
        assert str(info[0].topic_type_hash) == (
            'RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087')
        print(f'/tf: {len(tf.messages)} messages, {matched} matched to odom by stamp')
        assert_clean_exit(gait)
        assert_clean_exit(sim)


def test_reset_time_keeps_the_joint_motion_going_with_the_gait():
    with ros_session() as ros:
        sim = ros.start('simulator', real_time_factor=2.0)
        gait = ros.start('gait', use_sim_time=True)
        joints = ros.subscribe('joint_states', JointState)
        std = Standard(ros)
        ros.spin_until(lambda: joints.count > 0
                       and any(abs(v) > 1e-3 for v in joints.last.velocity), TIMEOUT,
                       'the gait to drive the joints')
        # Past the gait's start (the joints jump from straight onto the gait then).
        moving_since = stamp_seconds(joints.last.header.stamp)
        ros.spin_until(lambda: stamp_seconds(joints.last.header.stamp) > moving_since + 1.0,
                       TIMEOUT, '1 s of sim time of gait')
        assert std.reset(srv.ResetSimulation.Request.SCOPE_TIME).result == R.RESULT_OK
        ros.spin_until(lambda: stamp_seconds(joints.last.header.stamp) < 1.0
                       and joints.count > 0, TIMEOUT, 'joint_states after the time reset')
        ros.spin_until(lambda: stamp_seconds(joints.last.header.stamp) > 2.0, TIMEOUT,
                       '2 s of sim time after the reset')
        stamps = [stamp_seconds(m.header.stamp) for m in joints.messages]
        back = next(i for i in range(1, len(stamps)) if stamps[i] < stamps[i - 1])
        assert stamps[back] <= PERIOD + 1e-9, f'first stamp after the reset {stamps[back]}'
        after = stamps[back:]
        assert all(b > a for a, b in zip(after, after[1:]))
        # The joints go on along the gait across the reset: no jump, no hold.
        window = joints.messages[back - 20:]
        steps = [max(abs(a - b) for a, b in zip(m.position, n.position))
                 for m, n in zip(window, window[1:])]
        worst = max(range(len(steps)), key=steps.__getitem__)
        assert max(steps) < 0.02, (
            f'a joint jumped {max(steps):.3f} rad in one period, between sim times '
            f'{stamp_seconds(window[worst].header.stamp):.3f} and '
            f'{stamp_seconds(window[worst + 1].header.stamp):.3f} s (reset at message 20)')
        moving = [m for m in joints.messages[back:] if any(abs(v) > 1e-3 for v in m.velocity)]
        assert len(moving) >= 0.95 * len(joints.messages[back:])
        assert_clean_exit(gait)
        assert_clean_exit(sim)


def test_long_step_in_bringup_lets_the_gait_keep_up():
    """
    In bringup a StepSimulation longer than the gait's horizon still lets the gait run.

    bringup runs the gait in the simulator's executor: a StepSimulation longer than the
    gait's horizon (3 s = 300 steps) must let it run between blocks, so the joints never
    hold for want of a trajectory.
    """
    with ros_session() as ros:
        bringup = ros.start('bringup')
        joints = ros.subscribe('joint_states', JointState)
        std = Standard(ros)
        ros.spin_until(lambda: joints.count > 0 and stamp_seconds(joints.last.header.stamp) > 1.0
                       and any(abs(v) > 1e-3 for v in joints.last.velocity), TIMEOUT,
                       'the gait to drive the joints')
        assert std.set_state(S.STATE_PAUSED).result == R.RESULT_OK
        ros.spin_for(0.3)
        joints.clear()
        assert std.step(600).result == R.RESULT_OK
        ros.spin_until(lambda: len(joints.messages) >= 600, TIMEOUT, '600 stepped joint_states')
        held = [m for m in joints.messages if all(v == 0.0 for v in m.velocity)]
        assert not held, (f'{len(held)} of 600 periods held the joints, first at sim time '
                          f'{stamp_seconds(held[0].header.stamp):.2f} s')
        assert_clean_exit(bringup)

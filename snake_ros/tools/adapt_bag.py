"""
snake-adapt and bags: the model engine's topics into a bag, and a bag back into rows.

``ModelBagRecorder`` writes, straight from the model loop of ``closed_loop.run_model``, the
topics and types the nodes publish at their rates: ``joint_states``, ``odom``, ``com``
at the simulator's publish_rate (100 Hz of sim time), ``gait/omega`` and
``gait/celerity`` at the gait's publish_period (0.1 s), ``slip_factor`` once per cycle,
each stamped (and logged) at its sim time, so a model run opens in the same tools as a
ROS run. ``joint_states.effort`` is the joint torque (Nm) at the uniform μ of the robot
in force (with friction zones, as the model's μ there, not the zone's).

``rows_from_bag`` rebuilds the rows of adapt.csv from a bag of either engine: one row per
``slip_factor`` (one per judged cycle), ω from ``gait/omega``, c = ω/k, v1x = c (1 − ε/100)
(Eq. 21 inverted), the time and head position from the latest stamp and ``odom``, the
state from a twin of the strategy fed the same cycles (as the ros engine does live). The
scenario comes from the bag's custom_data (``snake_adapt.*`` keys).

No rclpy.
"""

from __future__ import annotations

import bisect
from dataclasses import replace
import math
import struct
import sys
from typing import Optional

import numpy as np

from .closed_loop import (com_speed_between, CycleRow, DEFAULT_DT, DEFAULT_GAIT_PERIOD,
                          DEFAULT_PUBLISH_RATE, noise_hook)
from ..model.dynamics import joint_torques, module_frames
from ..runtime.bag import BagWriter, OfferedQos, read_messages

# The nodes' QoS (snake_ros.nodes.qos), as the ROS engine's bag records them as offered.
_STATE = OfferedQos(depth=10)
_COMMAND = OfferedQos(depth=10)
KEY = 'snake_adapt.'                       # prefix of the custom_data keys


class _CdrTemplate:
    """
    A message serialized once (rosbags' CDR serializer), then refilled in place.

    Every field to refill is a run of float64 that the template holds as sentinel values;
    their byte offsets are found in the serialized bytes, so no offset is computed by
    hand. ``fill`` writes the header stamp (right after the 4-byte CDR encapsulation
    header, as for every std_msgs/Header-first message) and the fields, and returns bytes.
    """

    def __init__(self, store, message, msgtype: str, fields: dict, stamped: bool = True):
        self._buffer = bytearray(store.serialize_cdr(message, msgtype))
        self._stamped = stamped
        self._views = {}
        for name, sentinels in fields.items():
            raw = np.asarray(sentinels, dtype='<f8').tobytes()
            offset = bytes(self._buffer).find(raw)
            if offset < 0 or bytes(self._buffer).find(raw, offset + 1) >= 0:
                raise ValueError(f'{msgtype}.{name}: sentinels not found once in the CDR')
            self._views[name] = np.frombuffer(self._buffer, dtype='<f8',
                                              count=len(sentinels), offset=offset)

    def fill(self, t: float, **values) -> bytes:
        if self._stamped:
            sec, nanosec = _stamp(t)
            struct.pack_into('<iI', self._buffer, 4, sec, nanosec)
        for name, value in values.items():
            self._views[name][:] = value
        return bytes(self._buffer)


def _sentinels(start: float, count: int) -> list:
    """``count`` distinct float64 values that no real field holds."""
    return [start * (1.0 + i / 1024.0) for i in range(count)]


def _stamp(t: float):
    """(sec, nanosec) of sim time ``t`` on the microsecond grid (as the simulator)."""
    seconds, microseconds = divmod(round(float(t) * 1e6), 1_000_000)
    return int(seconds), int(microseconds) * 1000


def _ns(t: float) -> int:
    sec, nanosec = _stamp(t)
    return sec * 1_000_000_000 + nanosec


class ModelBagRecorder:
    """A bag of the model engine's run (see the module docstring)."""

    def __init__(self, path: str, robot, serpenoid, custom_data: dict,
                 publish_rate: float = DEFAULT_PUBLISH_RATE,
                 gait_period: float = DEFAULT_GAIT_PERIOD, dt: float = DEFAULT_DT):
        self._bag = BagWriter(path, {KEY + k: v for k, v in custom_data.items()}).open()
        self._serpenoid = serpenoid
        self._joint_names = list(robot.joint_names)
        self._substeps = max(1, int(round(1.0 / (publish_rate * dt))))
        self._period = self._substeps * dt
        self._gait_every = max(1, int(round(gait_period / self._period)))
        types = self._bag.message_types()
        self._T = types
        self._build_templates(robot)
        for topic, msgtype, qos in (
                ('/joint_states', 'sensor_msgs/msg/JointState', _STATE),
                ('/odom', 'nav_msgs/msg/Odometry', _STATE),
                ('/com', 'geometry_msgs/msg/PointStamped', _STATE),
                ('/gait/omega', 'std_msgs/msg/Float64', _COMMAND),
                ('/gait/celerity', 'std_msgs/msg/Float64', _COMMAND),
                ('/gait/winding_angle', 'std_msgs/msg/Float64', _COMMAND),
                ('/slip_factor', 'std_msgs/msg/Float64', _COMMAND)):
            self._bag.add_topic(topic, msgtype, [qos])

    @property
    def path(self) -> str:
        return self._bag.path

    def _build_templates(self, robot):
        T, store = self._T, self._bag._types
        n = robot.num_joints
        vec, pnt = T['geometry_msgs/msg/Vector3'], T['geometry_msgs/msg/Point']
        position, velocity, effort = (_sentinels(1e300 * k, n) for k in (1, 2, 3))
        self._joints = _CdrTemplate(store, T['sensor_msgs/msg/JointState'](
            header=self._header(0.0, ''), name=self._joint_names,
            position=np.array(position), velocity=np.array(velocity),
            effort=np.array(effort)), 'sensor_msgs/msg/JointState',
            {'position': position, 'velocity': velocity, 'effort': effort})
        pose, quat, twist = _sentinels(4e300, 2), _sentinels(5e300, 2), _sentinels(6e300, 3)
        self._odom = _CdrTemplate(store, T['nav_msgs/msg/Odometry'](
            header=self._header(0.0, 'odom'), child_frame_id='head_link',
            pose=T['geometry_msgs/msg/PoseWithCovariance'](
                pose=T['geometry_msgs/msg/Pose'](
                    position=pnt(x=pose[0], y=pose[1], z=0.0),
                    orientation=T['geometry_msgs/msg/Quaternion'](
                        x=0.0, y=0.0, z=quat[0], w=quat[1])),
                covariance=np.zeros(36)),
            twist=T['geometry_msgs/msg/TwistWithCovariance'](
                twist=T['geometry_msgs/msg/Twist'](
                    linear=vec(x=twist[0], y=twist[1], z=0.0),
                    angular=vec(x=0.0, y=0.0, z=twist[2])),
                covariance=np.zeros(36))), 'nav_msgs/msg/Odometry',
            {'position': pose, 'orientation': quat, 'linear': twist[:2], 'angular': twist[2:]})
        com = _sentinels(7e300, 2)
        self._com = _CdrTemplate(store, T['geometry_msgs/msg/PointStamped'](
            header=self._header(0.0, 'odom'), point=pnt(x=com[0], y=com[1], z=0.0)),
            'geometry_msgs/msg/PointStamped', {'point': com})
        value = _sentinels(8e300, 1)
        self._scalar = _CdrTemplate(store, T['std_msgs/msg/Float64'](data=value[0]),
                                    'std_msgs/msg/Float64', {'data': value}, stamped=False)

    def _header(self, t: float, frame_id: str):
        T = self._T
        sec, nanosec = _stamp(t)
        return T['std_msgs/msg/Header'](
            stamp=T['builtin_interfaces/msg/Time'](sec=sec, nanosec=nanosec), frame_id=frame_id)

    def _float(self, topic: str, t: float, value: float):
        self._bag.write(topic, _ns(t), self._scalar.fill(t, data=float(value)))

    def steps(self, record, q, qd, qdd, omega, robot, winding) -> None:
        """
        Publish the states of the steps of ``record`` that end a publish period.

        ``record`` is from SnakeSimulation.advance; ``q``, ``q̇``, ``q̈``, ``omega`` and
        ``winding`` are the steps' joint motion, ω and α_o.
        """
        times = np.asarray(record.t, dtype=float)
        periods = times / self._period
        index = np.nonzero(np.abs(periods - np.round(periods)) < 1e-6)[0]
        for i in index:
            t = float(times[i])
            n = int(round(periods[i]))
            pose, eta = record.pose[i], record.eta[i]
            x, y, theta = (float(v) for v in pose)
            stamp = _ns(t)
            torques = joint_torques(robot, eta, q[i], qd[i], qdd[i])
            self._bag.write('/joint_states', stamp, self._joints.fill(
                t, position=q[i], velocity=qd[i], effort=torques))
            # head_link = F_1 turned by π about z; twist in head_link.
            yaw = theta + math.pi
            self._bag.write('/odom', stamp, self._odom.fill(
                t, position=(x, y), orientation=(math.sin(0.5 * yaw), math.cos(0.5 * yaw)),
                linear=(-eta[0], -eta[1]), angular=(eta[2],)))
            centres = module_frames(pose, q[i], robot.module_length, robot.contact_offset)[2]
            self._bag.write('/com', stamp, self._com.fill(t, point=centres.mean(axis=0)))  # Eq. 28
            if n % self._gait_every == 0:
                self._float('/gait/omega', t, omega[i])
                self._float('/gait/celerity', t, self._serpenoid.celerity(float(omega[i])))
                self._float('/gait/winding_angle', t, winding[i])

    def cycle(self, t: float, slip_percent: float) -> None:
        """slip_factor of the cycle that ended at sim time ``t`` (s)."""
        self._float('/slip_factor', t, slip_percent)

    def close(self) -> None:
        self._bag.close()


def custom_data(args, engine: str) -> dict:
    """
    Return the snake-adapt options that rebuild a run's rows (custom_data, no prefix).

    The texts of the scenario file and of the ``--params`` file go in too, so that the
    bag rebuilds where those files are not (another machine, a file since changed).
    """
    from .scenario import scenario_path
    data = {'engine': engine, 'scenario': str(args.scenario),
            'mu_s': '' if args.mu_s is None else repr(float(args.mu_s)),
            'strategy': args.strategy or '', 'cycles': '' if args.cycles is None else
            str(args.cycles), 'noise_pp': repr(float(args.noise_pp)),
            'seed': str(int(args.seed)), 'params': args.params or ''}
    data['scenario_yaml'] = _text(scenario_path(str(args.scenario)))
    if args.params:
        data['params_yaml'] = _text(args.params)
    return data


def _text(path: str) -> str:
    with open(path, encoding='utf-8') as stream:
        return stream.read()


def _param_values(options: dict) -> dict:
    """Return the run's parameters: its --params file's copy, else the file, else the package's."""
    import yaml

    from ..nodes.parameters import default_config_path, load_param_file
    if options.get('params_yaml'):
        document = yaml.safe_load(options['params_yaml'])
        return load_param_file(document, 'params file (from the bag)') if document else {}
    return load_param_file(options.get('params') or default_config_path())


def scenario_from_custom(custom: dict):
    """(scenario, options dict) of a bag written by snake-adapt."""
    from .scenario import build_strategy, load_scenario
    options = {k[len(KEY):]: v for k, v in custom.items() if k.startswith(KEY)}
    if 'scenario' not in options:
        raise ValueError('the bag has no snake_adapt.scenario in its custom_data: it was not '
                         'recorded by snake-adapt --bag')
    scenario = load_scenario(options['scenario'],
                             float(options['mu_s']) if options.get('mu_s') else None,
                             text=options.get('scenario_yaml') or None)
    if options.get('strategy'):
        scenario = replace(scenario, strategy=options['strategy'])
        build_strategy(scenario)
    return scenario, options


def rows_from_bag(path: str, robot=None, gait=None, contact_offset: Optional[float] = None):
    """
    (scenario, options, rows) rebuilt from the bag at ``path`` (see the module docstring).

    ``robot`` and ``gait`` default to those of the bag's ``--params`` file (the package's
    config/snake.yaml when it had none).
    """
    from .scenario import build_strategy
    from ..model.gait import SerpenoidGait
    from ..model.params import gait_params_from, robot_params_from
    from ..control.strategy import CycleMeasurement

    topics = ('/slip_factor', '/gait/omega', '/gait/winding_angle', '/odom', '/com', '/clock',
              '/joint_states')
    custom, messages = read_messages(path, topics)
    scenario, options = scenario_from_custom(custom)
    if robot is None or gait is None:
        values = _param_values(options)
        robot = robot or robot_params_from(values)
        gait = gait or gait_params_from(values)
    serpenoid = SerpenoidGait(robot, gait)
    offset = robot.contact_offset if contact_offset is None else contact_offset
    hook = noise_hook(float(options.get('noise_pp') or 0.0), int(options.get('seed') or 0))
    twin = build_strategy(scenario)
    twin.reset(scenario.omega_start)
    total = int(options['cycles']) if options.get('cycles') else scenario.cycles
    schedule = list(scenario.schedule)
    mu_now = scenario.mu_s
    live = {'omega': None, 'seen': set(), 't': None, 'x': 0.0, 'winding': math.nan}
    com, com_times = [], []
    rows = []
    for item in messages:
        msg, t = item.message, item.log_time_ns * 1e-9
        if item.topic == '/gait/omega':
            live['omega'] = float(msg.data)
            live['seen'].add(float(msg.data))
        elif item.topic == '/gait/winding_angle':       # bags from before it: NaN
            live['winding'] = float(msg.data)
        elif item.topic == '/odom':
            pose = msg.pose.pose
            yaw = 2.0 * math.atan2(pose.orientation.z, pose.orientation.w)
            live['x'] = pose.position.x - offset * math.cos(yaw)     # head wheel G_1
            live['t'] = t
        elif item.topic == '/com':
            com.append((t, msg.point.x, msg.point.y))
            com_times.append(t)
        elif item.topic == '/slip_factor':
            if live['omega'] is None or len(rows) >= total:
                continue
            while schedule and t >= schedule[0][0] - 1e-9:
                mu_now = schedule.pop(0)[1]
            omega = twin.omega if twin.omega in live['seen'] else live['omega']
            celerity = serpenoid.celerity(omega)                          # Eq. 13
            slip = float(msg.data)
            v1x = celerity * (1.0 - slip / 100.0)                         # Eq. 21 inverted
            time_s = t if options.get('engine') == 'model' or live['t'] is None \
                else max(live['t'], t)
            state = twin.state
            period = 2.0 * math.pi / omega
            # The strategy's inputs as the live run had them: CoM speed over the cycle
            # (fastest_gait steers by it) and the winding angle in use.
            start = bisect.bisect_left(com_times, time_s - 2.0 * period)
            com_speed = com_speed_between(com[max(start - 1, 0):], time_s - period, time_s)
            alpha = live['winding'] if math.isfinite(live['winding']) else twin.winding_angle
            alpha = math.nan if alpha is None else alpha
            measurement = CycleMeasurement(time_s, omega, celerity, v1x, com_speed=com_speed,
                                           winding_angle=alpha)
            decision = twin.update(hook(measurement) if hook else measurement)
            if decision.omega != omega:
                live['seen'] = set()
            head_x = live['x']
            mu_head = (scenario.zones.lookup(head_x)[0] if not scenario.zones.is_uniform
                       else mu_now)
            rows.append(CycleRow(
                time_s=time_s, omega_rad_s=omega, celerity_m_s=celerity, v1x_m_s=v1x,
                slip_percent=slip,
                mu_s_head=mu_head, state=state, t_start=time_s - period,
                head_x=head_x, next_omega=decision.omega, next_state=decision.state,
                winding_angle_rad=alpha, com_speed=com_speed))
    return scenario, options, rows


def replay_main(parser, args) -> int:
    """snake-adapt --from-bag DIR --out OUT: adapt.csv and adapt.png from the bag."""
    import os

    from .adapt_report import plot, reference_separations, summary, write_csv
    from ..runtime.bag import BagError
    from .output import check_output_dir, OutputError

    if args.bag is not None:
        parser.error('--bag and --from-bag exclude each other')
    if not os.path.isfile(os.path.join(args.from_bag, 'metadata.yaml')):
        parser.error(f'--from-bag = {args.from_bag!r} is not allowed: no metadata.yaml there '
                     '(give a rosbag2 directory)')
    try:
        out = check_output_dir(args.out, '--out')
        scenario, options, rows = rows_from_bag(args.from_bag)
    except (BagError, OutputError, ValueError) as error:
        parser.error(str(error))
    if not rows:
        print(f'snake-adapt: the bag {args.from_bag} holds no complete cycle', file=sys.stderr)
        return 1
    write_csv(os.path.join(out, 'adapt.csv'), rows)
    seps = {} if args.no_reference else reference_separations(
        *_robot_gait(options), scenario.course_mu_s(), scenario.mu_k_ratio)
    engine = options.get('engine', '?')
    plot(rows, scenario, os.path.join(out, 'adapt.png'), seps,
         title=f'snake-adapt --scenario {scenario.name} --engine {engine} (from bag)'
               + (f' (mu_s = {scenario.mu_s:g})' if scenario.uniform else ''))
    for line in summary(scenario, rows, seps):
        print(line)
    print(f'rebuilt {len(rows)} cycles from {os.path.abspath(args.from_bag)} into {out}')
    return 0


def _robot_gait(options):
    from ..model.params import gait_params_from, robot_params_from
    values = _param_values(options)
    return robot_params_from(values), gait_params_from(values)


__all__ = ['ModelBagRecorder', 'custom_data', 'scenario_from_custom', 'rows_from_bag',
           'replay_main']

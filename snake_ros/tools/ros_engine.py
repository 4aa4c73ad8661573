"""
``snake-adapt --engine ros``: the closed loop through the installed nodes.

``RosEngine`` starts the installed ``simulator`` (paused until the others listen),
``gait`` and ``adaptation`` executables (and ``recorder`` for a bag) as child processes on
one ROS_DOMAIN_ID, records ``slip_factor``, ``gait/omega``, ``gait/omega_cmd``, ``odom``
and ``com`` with a node of its own, and changes μ at the scenario's times through the
simulator's parameters.  Its state is explicit (processes, domain, executor, deadline,
collected samples); the children get their environment through ``env=``, and this
process's ``os.environ`` is left as it was.  ``run_ros`` is the one-call form.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
import time
from typing import Optional

import yaml

from .closed_loop import CycleRow
from .node_process import loopback_environment, NodeProcess, package_prefix
from .reporting import progress_bar
from .ros_cycles import (CycleLog, distinct, recorder_parameters, ros_parameters,
                         ROS_REAL_TIME_FACTOR)
from .scenario import Scenario
from ..model.gait import SerpenoidGait
from ..model.params import gait_params_from, robot_params_from
from ..nodes.parameters import default_config_path, load_param_file
from ..runtime.stop import check_stop

SPIN_STEP = 0.05              # s wall of one executor.spin_once while waiting
# Wall time after which an unanswered request that can be repeated (std_srvs/Empty, a
# SetParameters of one value; RosEngine.answer) is sent again: Fast DDS drops a service's
# response when the client's response reader has not matched within 100 ms
# (ros2/rmw_fastrtps#390), which a loaded machine can make happen, and the request
# would wait for ever.
RESEND_S = 2.0


def installed_prefix() -> str:
    """Return the install prefix of snake_ros (RuntimeError saying how to install it)."""
    try:
        return package_prefix()
    except LookupError as error:
        raise RuntimeError(f'--engine ros needs the installed package (colcon build, then '
                           f'source install/local_setup.bash): {error}') from None


@contextlib.contextmanager
def _discovery_for_init(env: dict):
    """
    Put the discovery variables of ``env`` in os.environ for one ``rclpy.init``, then back.

    rcl reads ROS_AUTOMATIC_DISCOVERY_RANGE and ROS_STATIC_PEERS from the environment in
    ``rcl_init``, and rclpy's ``init`` has no option for them; the engine's own node must
    stay on loopback like the nodes it starts, so they are set for that call only.
    """
    names = ('ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_STATIC_PEERS', 'ROS_LOCALHOST_ONLY')
    saved = {name: os.environ.get(name) for name in names}
    try:
        for name in names:
            if name in env:
                os.environ[name] = env[name]
            else:
                os.environ.pop(name, None)
        yield
    finally:
        for name, value in saved.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value


class RosEngine:
    """
    The scenario in closed loop through the installed nodes, one run per engine.

    ``start()`` starts the nodes (the simulator paused until the gait and adaptation
    nodes listen), ``run()`` records cycles until ``cycles`` (default: the scenario's)
    are in or the scenario's course is run, ``stop()`` stops every node and releases
    the domain whatever happened; ``with RosEngine(...) as engine`` does start and stop.
    Each cycle is appended to ``rows`` (a new list by default) as it is recorded.
    ``info`` (a dict) gets the domain, the log directory, the μ changes made
    (``param_sets``), the node's commands and ``command_mismatches`` against the twin's,
    ``winding_mismatches`` (rows whose twin's winding angle was not the gait's),
    and the nodes' ``exit_codes``.  ``environ`` (default: a copy of os.environ) is the
    base of the children's environment; the nodes also get SIGTERM if this process dies
    (``runtime.stop.child_environment``).  ``bag``: a directory (must not exist) that
    the installed ``recorder`` fills with every topic, ``bag_custom_data`` in its metadata.
    ``log_dir``: where the nodes' logs and the scenario's parameter files go (made if
    missing, kept); by default a temporary directory that ``stop()`` removes when every
    node exited cleanly.
    """

    def __init__(self, scenario: Scenario, params_path: Optional[str] = None,
                 cycles: Optional[int] = None, domain: Optional[int] = None,
                 real_time_factor: float = ROS_REAL_TIME_FACTOR, progress: bool = False,
                 timeout: float = 900.0, info: Optional[dict] = None,
                 rows: Optional[list] = None, bag: Optional[str] = None,
                 bag_custom_data: Optional[dict] = None, environ: Optional[dict] = None,
                 log_dir: Optional[str] = None):
        if scenario.strategy_params:
            raise ValueError('--engine ros: the adaptation node takes only omega_start, '
                             "omega_min and omega_max; the scenario's strategy_params "
                             f'{scenario.strategy_params} cannot reach it')
        self.scenario = scenario
        self.params_path = params_path or default_config_path()
        values = load_param_file(self.params_path)
        self.robot, self.gait = robot_params_from(values), gait_params_from(values)
        self.total = cycles or scenario.cycles
        self.domain = domain
        self.real_time_factor = real_time_factor
        self.timeout = timeout
        self.info = {} if info is None else info
        self.rows = [] if rows is None else rows
        self.bag, self.bag_custom_data = bag, bag_custom_data
        self.environ = dict(os.environ if environ is None else environ)
        self.progress = progress
        self.env: Optional[dict] = None          # the children's environment
        self.processes: list[NodeProcess] = []
        self.log_dir: Optional[str] = log_dir
        self._temporary_log_dir = log_dir is None
        self.deadline: Optional[float] = None    # time.monotonic() the run must end by
        self.context = self.node = self.executor = None
        self.log: Optional[CycleLog] = None
        self._domain_holder = None
        self._bar = None

    def __enter__(self) -> 'RosEngine':
        try:
            self.start()
        except BaseException:
            self.stop()
            raise
        return self

    def __exit__(self, *exc) -> None:
        self.stop()

    # ------------------------------------------------------------------ start
    def start(self) -> None:
        """Reserve a domain, start the nodes and the physics; call ``stop()`` after."""
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        from rclpy.signals import SignalHandlerOptions

        from ..runtime.stop import child_environment

        if self.domain is None:
            self.domain = self._reserve_domain()
        self.info.update(domain=self.domain, command_mismatches=0, param_sets=[])
        if self._temporary_log_dir:
            self.log_dir = tempfile.mkdtemp(prefix='snake_adapt_ros_')
        else:
            os.makedirs(self.log_dir, exist_ok=True)
        self.info['log_dir'] = self.log_dir
        overrides = self._write_yaml('scenario.yaml', ros_parameters(
            self.scenario, self.robot, self.gait, self.real_time_factor))
        # the nodes get SIGTERM if this process dies, even by SIGKILL
        self.env = loopback_environment(child_environment(self.environ), self.domain)
        self.context = rclpy.Context()
        with _discovery_for_init(self.env):
            # SIGINT and SIGTERM stay with snake-adapt's stop flag (checked below).
            rclpy.init(context=self.context, domain_id=self.domain,
                       signal_handler_options=SignalHandlerOptions.NO)
        self._bar = progress_bar(self.total, f'adapt {self.scenario.name} (ros)', 'cycle',
                                 self.progress)
        self.node = rclpy.create_node('snake_adapt_recorder', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.log = CycleLog(self.scenario, self.robot, SerpenoidGait(self.robot, self.gait),
                            self.rows, self.total, self._bar)
        self._subscribe()
        # The simulator first, paused; then the gait and the adaptation.  Physics starts
        # once everyone listens, so no cycle and no reading goes unrecorded.
        self.deadline = time.monotonic() + self.timeout
        prefix = installed_prefix()
        recorders = 0
        if self.bag is not None:
            recorder_yaml = self._write_yaml('recorder.yaml', recorder_parameters(
                self.bag, self.bag_custom_data))
            self._start_node('recorder', [recorder_yaml], prefix)
            recorders = 1
        self._start_node('simulator', [self.params_path, overrides], prefix)
        self._call_empty('pause_physics')
        for name in ('gait', 'adaptation'):
            self._start_node(name, [self.params_path, overrides], prefix)
        node = self.node
        self.spin_until(lambda: node.count_subscribers('odom') >= 2 + recorders
                        and node.count_subscribers('gait/omega') >= 2 + recorders
                        and node.count_subscribers('joint_states') >= recorders
                        and node.count_publishers('gait/omega') >= 1
                        and node.count_subscribers('gait/omega_cmd') >= 2 + recorders
                        and node.count_subscribers('slip_factor') >= 1 + recorders
                        and node.count_publishers('slip_factor') >= 1,
                        'the gait and adaptation nodes')
        self._call_empty('unpause_physics')

    def _reserve_domain(self) -> int:
        """Hold a domain from domain_coordinator when it is there, else ROS_DOMAIN_ID or 42."""
        try:
            from domain_coordinator import domain_id
        except ImportError:
            return int(self.environ.get('ROS_DOMAIN_ID', '42'))
        holder = domain_id()
        domain = int(holder.__enter__())
        self._domain_holder = holder
        return domain

    def _write_yaml(self, name: str, document: dict) -> str:
        path = os.path.join(self.log_dir, name)
        with open(path, 'w', encoding='utf-8') as stream:
            yaml.safe_dump(document, stream)
        return path

    def _start_node(self, name: str, params_files: list, prefix: str) -> None:
        try:
            self.processes.append(NodeProcess(
                name, self.env, prefix=prefix, params_files=params_files,
                log_path=os.path.join(self.log_dir, f'{name}.log')))
        except FileNotFoundError as error:
            raise RuntimeError(str(error)) from None

    def _subscribe(self) -> None:
        from geometry_msgs.msg import PointStamped
        from nav_msgs.msg import Odometry
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from std_msgs.msg import Float64

        from ..nodes.qos import STATE_QOS
        from ..nodes.messages import to_seconds

        log, node = self.log, self.node
        # Every reading and command, none dropped while this process is busy.
        keep_all = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        # slip_factor first: the executor serves it before a gait/omega that came later
        node.create_subscription(Float64, 'slip_factor', log.on_slip, keep_all)
        node.create_subscription(Float64, 'gait/omega', log.on_omega, keep_all)
        node.create_subscription(Float64, 'gait/winding_angle', log.on_winding, keep_all)
        node.create_subscription(Float64, 'gait/omega_cmd',
                                 lambda m: log.commands.append(m.data), keep_all)
        node.create_subscription(Odometry, 'odom', lambda m: log.on_odom(m, to_seconds),
                                 STATE_QOS)
        node.create_subscription(
            PointStamped, 'com',
            lambda m: log.com.append((to_seconds(m.header.stamp), m.point.x, m.point.y)),
            keep_all)

    # ------------------------------------------------------------------- wait
    def check_alive(self) -> None:
        """Raise RuntimeError with its output if one of the nodes has exited."""
        for proc in self.processes:
            if not proc.alive():
                raise RuntimeError(f'--engine ros: {proc.label} exited with code '
                                   f'{proc.process.returncode}:\n{proc.output(3000)}')

    def spin_until(self, predicate, what: str) -> None:
        """Spin until ``predicate()``; RuntimeError at the deadline or if a node exits."""
        while not predicate():
            if time.monotonic() > self.deadline:
                raise RuntimeError(f'--engine ros: timed out waiting for {what}')
            self.check_alive()
            check_stop()
            self.executor.spin_once(timeout_sec=SPIN_STEP)

    def answer(self, send, what: str):
        """
        Return the result of the request that ``send()`` makes, sent again each RESEND_S.

        Only for requests that may be repeated. RuntimeError at the deadline or if a
        node exits.
        """
        future, sent = send(), time.monotonic()
        while not future.done():
            if time.monotonic() - sent > RESEND_S:
                future, sent = send(), time.monotonic()
            if time.monotonic() > self.deadline:
                raise RuntimeError(f'--engine ros: timed out waiting for {what}')
            self.check_alive()
            check_stop()
            self.executor.spin_once(timeout_sec=SPIN_STEP)
        return future.result()

    def _call_empty(self, service: str) -> None:
        """Call a std_srvs/Empty service of the simulator and wait for the answer."""
        from std_srvs.srv import Empty
        client = self.node.create_client(Empty, service)
        try:
            self.spin_until(client.service_is_ready, service)
            self.answer(lambda: client.call_async(Empty.Request()), f'{service} to answer')
        finally:
            self.node.destroy_client(client)

    # -------------------------------------------------------------------- run
    def run(self) -> list[CycleRow]:
        """
        Record cycles until enough are in; the μ changes at their sim times.

        ``step`` changes μ through SetParameters on ``snake_simulator`` (one parameter
        per call, as ``ros2 param set``, in the order that keeps μ_k ≤ μ_s).  Raises
        RuntimeError at the deadline, if a node exits or refuses a change.
        """
        from rclpy.parameter_client import AsyncParameterClient

        log, scenario = self.log, self.scenario
        schedule = list(scenario.schedule)
        parameters = AsyncParameterClient(self.node, 'snake_simulator')
        while not log.done():
            if time.monotonic() > self.deadline:
                raise RuntimeError(f'--engine ros: {len(self.rows)} of {self.total} cycles '
                                   f'after {self.timeout:.0f} s wall; logs in {self.log_dir}')
            self.check_alive()
            check_stop()
            self.executor.spin_once(timeout_sec=SPIN_STEP)
            if schedule and log.t is not None and log.t >= schedule[0][0]:
                _, mu = schedule.pop(0)
                mu_k = ('mu_k', scenario.mu_k(mu))
                for name, value in ([mu_k, ('mu_s', mu)] if mu < log.mu_s
                                    else [('mu_s', mu), mu_k]):
                    self._set(parameters, name, value)
                self.info['param_sets'].append((log.t, mu))
                log.mu_s = mu
        self._compare_commands()
        log.finish()
        self.info['winding_mismatches'] = log.winding_mismatches
        return self.rows

    def _set(self, parameters, name: str, value: float) -> None:
        """Set one simulator parameter and wait for its answer (spinning meanwhile)."""
        from rclpy.parameter import Parameter
        if not parameters.wait_for_services(timeout_sec=5.0):
            raise RuntimeError('snake_simulator offers no parameter services')
        result = self.answer(
            lambda: parameters.set_parameters([Parameter(name, value=float(value))]),
            f'snake_simulator to set {name}').results[0]
        if not result.successful:
            raise RuntimeError(f'snake_simulator refused {(name, value)}: {result.reason}')

    def _compare_commands(self) -> None:
        """
        Compare the node's gait/omega_cmd with its twin's decisions.

        Waits a little for late ones; ``info['command_mismatches']`` counts those that
        differ.
        """
        log = self.log
        spin_end = time.monotonic() + 2.0
        while time.monotonic() < spin_end and \
                len(distinct(log.commands)) < len(log.wanted_commands()):
            self.executor.spin_once(timeout_sec=SPIN_STEP)
        commands, wanted = distinct(log.commands), log.wanted_commands()
        self.info['command_mismatches'] = sum(1 for a, b in zip(commands, wanted)
                                              if abs(a - b) > 1e-9 * b)
        self.info['commands'] = commands

    # ------------------------------------------------------------------- stop
    def stop(self) -> dict:
        """
        Stop the nodes, the engine's node and its context, release the domain.

        The simulator goes first: with its odom stream gone the others stop while idle
        (the recorder last, so that it has everything the others sent).  Returns (and
        puts in ``info['exit_codes']``) each node's exit code.  Safe to call twice.
        """
        import rclpy
        if self._bar is not None:
            self._bar.close()
            self._bar = None
        codes = {proc.label: proc.stop() for proc in
                 sorted(self.processes, key=lambda proc: proc.label == 'recorder')}
        if codes or 'exit_codes' not in self.info:
            self.info['exit_codes'] = codes
        self.processes = []
        if self.node is not None:
            self.node.destroy_node()
            self.node = None
        if self.context is not None:
            rclpy.try_shutdown(context=self.context)
            self.context = None
        if self._domain_holder is not None:
            self._domain_holder.__exit__(None, None, None)
            self._domain_holder = None
        if (self._temporary_log_dir and self.log_dir is not None
                and all(code == 0 for code in self.info['exit_codes'].values())):
            shutil.rmtree(self.log_dir, ignore_errors=True)
            self.log_dir = None
        return codes


def run_ros(scenario: Scenario, params_path: Optional[str] = None, cycles: Optional[int] = None,
            domain: Optional[int] = None, real_time_factor: float = ROS_REAL_TIME_FACTOR,
            progress: bool = False, timeout: float = 900.0,
            info: Optional[dict] = None, rows: Optional[list] = None,
            bag: Optional[str] = None,
            bag_custom_data: Optional[dict] = None,
            log_dir: Optional[str] = None) -> list[CycleRow]:
    """
    Run the closed loop through the installed executables: start, run, stop a RosEngine.

    The nodes are stopped whatever happens (an exception, a stop signal raised as
    ``runtime.stop.Stopped``); see ``RosEngine`` for the arguments.
    """
    with RosEngine(scenario, params_path, cycles=cycles, domain=domain,
                   real_time_factor=real_time_factor, progress=progress, timeout=timeout,
                   info=info, rows=rows, bag=bag, bag_custom_data=bag_custom_data,
                   log_dir=log_dir) as engine:
        return engine.run()

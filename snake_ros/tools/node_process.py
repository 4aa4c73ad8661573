"""
One installed snake_ros executable as a child process, as ``ros2 run`` would start it.

Shared by ``snake-adapt --engine ros`` (``ros_engine.RosEngine``) and the process-level
tests (test/ros_harness.py): the executable is ``lib/snake_ros/<name>`` under the install
prefix that ``ament_index_python`` reports for snake_ros, its environment is passed to it
(``env``; this process's own ``os.environ`` is never changed), its output goes to a log file,
and it is stopped with SIGINT, then SIGTERM and SIGKILL on timeouts.  No rclpy.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import tempfile
from typing import Callable, Mapping, Optional, Sequence

PACKAGE = 'snake_ros'
STOP_TIMEOUT = 15.0          # s wall for a node to exit after SIGINT, before SIGTERM
ESCALATION_TIMEOUT = 5.0     # s wall after SIGTERM, and after SIGKILL


def package_prefix() -> str:
    """Install prefix of snake_ros from ament_index_python (LookupError if not installed)."""
    from ament_index_python.packages import get_package_prefix
    try:
        return get_package_prefix(PACKAGE)
    except (LookupError, OSError) as error:     # not found, or AMENT_PREFIX_PATH unset
        raise LookupError(f'{PACKAGE} is not installed where ament_index_python looks: '
                          f'{error}') from None


def executable_path(name: str, prefix: Optional[str] = None) -> str:
    """
    Path of ``lib/snake_ros/<name>`` under ``prefix`` (default: ``package_prefix()``).

    Raises FileNotFoundError when it is not an installed executable.
    """
    path = os.path.join(prefix or package_prefix(), 'lib', PACKAGE, name)
    if not os.access(path, os.X_OK):
        raise FileNotFoundError(f'{path} is not an installed executable of {PACKAGE}')
    return path


def loopback_environment(base: Mapping[str, str], domain: int) -> dict:
    """
    Copy ``base`` into the environment of a ROS process on ``domain`` kept on loopback.

    Sets ROS_DOMAIN_ID, ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and PYTHONUNBUFFERED, and
    drops ROS_STATIC_PEERS and ROS_LOCALHOST_ONLY.
    """
    env = dict(base)
    env['ROS_DOMAIN_ID'] = str(int(domain))
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env.pop('ROS_STATIC_PEERS', None)
    env.pop('ROS_LOCALHOST_ONLY', None)
    env['PYTHONUNBUFFERED'] = '1'
    return env


def format_parameter(value) -> str:
    """Write a Python value as the YAML text that ``--ros-args -p name:=value`` parses."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return '.nan'
        if math.isinf(value):
            return '.inf' if value > 0 else '-.inf'
        text = repr(value)
        return text if ('.' in text or 'e' in text or 'E' in text) else text + '.0'
    if isinstance(value, (list, tuple)):
        return '[' + ', '.join(format_parameter(v) for v in value) + ']'
    return str(value)


class NodeProcess:
    """
    One installed executable running as a child process in its own session.

    ``params_files`` are passed as ``--params-file``, ``parameters`` as ``-p name:=value``,
    then ``ros_args``.  Output (stdout and stderr) goes to ``log_path``, or to a new
    temporary file.  ``on_escalate(label, signal, wait)`` is called when the process
    ignored a stop signal for ``wait`` seconds.
    """

    def __init__(self, executable: str, env: Mapping[str, str], *,
                 prefix: Optional[str] = None, params_files: Sequence[str] = (),
                 parameters: Optional[Mapping] = None, ros_args: Sequence[str] = (),
                 log_path: Optional[str] = None, label: Optional[str] = None,
                 on_escalate: Optional[Callable] = None):
        self.executable = executable
        self.label = label or executable
        self.parameters = dict(parameters or {})
        self.path = executable_path(executable, prefix)
        self.command = [self.path, '--ros-args']
        for path in params_files:
            self.command += ['--params-file', path]
        for name, value in self.parameters.items():
            self.command += ['-p', f'{name}:={format_parameter(value)}']
        self.command += list(ros_args)
        if log_path is None:
            self._log = tempfile.NamedTemporaryFile(prefix=f'snake_{self.label}_',
                                                    suffix='.log', delete=False)
        else:
            self._log = open(log_path, 'wb')
        self.log_path = self._log.name
        self._on_escalate = on_escalate
        try:
            self.process = subprocess.Popen(
                self.command, env=dict(env), stdin=subprocess.DEVNULL, stdout=self._log,
                stderr=subprocess.STDOUT, start_new_session=True)
        except BaseException:
            self._log.close()
            raise
        self.pid = self.process.pid
        self.returncode = None
        self.killed = False     # ended by kill(), on purpose

    def alive(self) -> bool:
        """Whether the process is still running."""
        return self.process.poll() is None

    def output(self, tail: int = 4000) -> str:
        """Last ``tail`` characters of the process's stdout and stderr."""
        try:
            with open(self.log_path, 'r', errors='replace') as stream:
                return stream.read()[-tail:]
        except OSError:
            return ''

    def stop(self, timeout: float = STOP_TIMEOUT) -> int:
        """
        Stop with SIGINT, then SIGTERM, then SIGKILL, each after a timeout.

        Returns the exit code (the negative signal number if a signal ended it).
        """
        if self.process.poll() is None:
            for sig, wait in ((signal.SIGINT, timeout), (signal.SIGTERM, ESCALATION_TIMEOUT),
                              (signal.SIGKILL, ESCALATION_TIMEOUT)):
                try:
                    self.process.send_signal(sig)
                except ProcessLookupError:
                    pass
                try:
                    self.process.wait(timeout=wait)
                    break
                except subprocess.TimeoutExpired:
                    if self._on_escalate is not None:
                        self._on_escalate(self, sig, wait)
        return self._finish()

    def kill(self) -> int:
        """SIGKILL (a crash, as far as the other nodes can tell); returns the exit code."""
        if self.process.poll() is None:
            self.process.kill()
            self.killed = True
        return self._finish()

    def _finish(self) -> int:
        self.returncode = self.process.wait()
        self._log.close()
        return self.returncode

    def cpu_seconds(self) -> float:
        """Return the CPU time (utime + stime, s) of the process so far, from /proc/<pid>/stat."""
        with open(f'/proc/{self.pid}/stat') as stream:
            fields = stream.read().rsplit(')', 1)[1].split()
        ticks = os.sysconf(os.sysconf_names['SC_CLK_TCK'])
        return (int(fields[11]) + int(fields[12])) / ticks

"""
The executable snake-console: the console node and its page's HTTP server, together.

They run in a process of their own, or in bringup's (``bringup --console``).

    snake-console [--host 127.0.0.1] [--port 8080] [--allow-remote] [--ros-args -r __ns:=/a]

What the page shows and changes: snake_ros.nodes.console_node.
"""

import argparse
import sys
import threading
import time

import rclpy
from rclpy.clock import Clock as SteadyClock
from rclpy.clock import ClockType
from rclpy.executors import ExternalShutdownException
from rclpy.executors import SingleThreadedExecutor
from rclpy.utilities import remove_ros_args

from . import console_server
from .console_node import ConsoleNode
from .console_node import WAKE_PERIOD_S
from .console_tap import SimulatorTap


class Console:
    """
    The console node and the page's HTTP server.

    On its own (snake-console) the node spins on an executor thread of its own; in the
    robot's process (``nodes`` given to start, bringup --console) it has a timer instead
    and the caller adds it to the robot's executor, so that its work runs between the
    simulator's ticks on the same thread: a second thread taking Python's lock (GIL)
    ten times a second stalls the simulator far more than the work itself costs when
    the machine is busy (the thread can lose its core while it holds the lock).
    """

    def __init__(self, server):
        self.server = server
        self.node = None
        self._executor = None
        self._thread = None
        self._stop = threading.Event()

    def start(self, context=None, namespace=None, nodes=None):
        """
        Build the node in ``context`` and start its thread and the HTTP server's.

        ``nodes``: the robot's nodes in this process (``bringup --console``), which the
        console then reads in place (see SimulatorTap) rather than over the graph; the
        caller then spins ``self.node`` on the executor of the simulator.
        """
        kwargs = {'context': context}
        if nodes is not None:
            kwargs['tap'] = SimulatorTap(nodes)
        if namespace is not None:
            kwargs['namespace'] = namespace
        self.node = ConsoleNode(**kwargs)
        self.server.attach(self.node)
        if nodes is not None:       # the caller spins self.node with the robot's nodes
            self.node.create_timer(WAKE_PERIOD_S, self.node.tick,
                                   clock=SteadyClock(clock_type=ClockType.STEADY_TIME))
        else:
            self._executor = SingleThreadedExecutor(context=self.node.context)
            self._executor.add_node(self.node)
            self._thread = threading.Thread(target=self._spin, name='snake_console',
                                            daemon=True)
            self._thread.start()
        self.server.start()
        return self

    def _spin(self):
        node, executor = self.node, self._executor
        try:
            while not self._stop.is_set() and node.context.ok():
                node.tick()
                node.taken.clear()
                for _ in range(400):      # what is queued now, then sleep
                    before = node.progress
                    executor.spin_once(timeout_sec=0.0)
                    if node.progress == before and not node.pending:
                        break
                if node.pending:
                    executor.spin_once(timeout_sec=0.005)
                else:
                    node.wake.wait(WAKE_PERIOD_S)
                    node.wake.clear()
        except ExternalShutdownException:
            pass
        except Exception as error:    # noqa: B902 - the robot's process keeps running
            if node.context.ok():
                node.get_logger().error(f'console stopped: {type(error).__name__}: {error}')

    def stop(self):
        """Stop serving, end the thread, destroy the node."""
        self.server.stop()
        self._stop.set()
        if self.node is not None:
            self.node.wake.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        if self._executor is not None:
            self._executor.shutdown(timeout_sec=1.0)
        if self.node is not None:
            try:
                self.node.destroy_node()
            except Exception:      # noqa: B902 - context already shut down
                pass


def add_arguments(parser, port_only=False):
    """Add the console's flags to ``parser`` (bringup takes --port only)."""
    parser.add_argument('--port', type=int, default=console_server.DEFAULT_PORT,
                        help=f'TCP port of the page (default {console_server.DEFAULT_PORT}; '
                        '0 = any free port)')
    if not port_only:
        parser.add_argument('--host', default=console_server.DEFAULT_HOST,
                            help=f'address to serve on (default {console_server.DEFAULT_HOST})')
        parser.add_argument('--allow-remote', action='store_true',
                            help='allow a --host other than the loopback; every request '
                            'then needs the token printed in the URL')


def main(args=None):
    argv = list(sys.argv if args is None else args)
    prog = 'snake-console'
    parser = argparse.ArgumentParser(
        prog=prog, description='A live page in the browser for the robot of this '
        'ROS_DOMAIN_ID and namespace: watch it, and change mu_s, mu_k, omega, '
        'real_time_factor and the adaptation through their parameter services.')
    add_arguments(parser)
    options = parser.parse_args(remove_ros_args(argv)[1:])
    server = console_server.open_or_exit(options.host, options.port, options.allow_remote,
                                         prog)
    rclpy.init(args=argv)
    console = None
    try:
        console = Console(server).start()
        while rclpy.ok():
            time.sleep(0.2)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if console is not None:
            console.stop()
        else:
            server.stop()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()

"""
Shared fixtures for the snake_ros tests, and the one place that sets up their environment.

- ``install_prefix`` / ``share_dir`` / ``snake_executable``: the colcon install of this
  package, found through ``ament_index_python`` as ``ros2 run`` finds it.
- ``ros_env``: one ROS domain per test, reserved with ``domain_coordinator``, and
  loopback-only discovery, for in-process rclpy and for child processes.
- every test's temporary files (``tempfile``, ``TMPDIR`` of its child processes, the ROS
  logs) go to directories of its own under pytest's basetemp, next to its ``tmp_path``.

``scripts/test.sh`` sources ``install/local_setup.bash`` first. When pytest is started
from a bare shell instead, this file sources this checkout's ``install/local_setup.bash``
into the test process's environment (after ``scripts/build.sh``), so that plain
``.venv/bin/python -m pytest test`` works too.  ``ros_harness`` (also used by the
benchmarks, outside pytest) imports ``source_install_setup`` from here.
"""

import os
import pathlib
import subprocess
import sys
import tempfile

import pytest

PACKAGE = 'snake_ros'
REPO_ROOT = pathlib.Path(__file__).resolve().parents[1]
REPO_INSTALL = REPO_ROOT / 'install'

# Whatever a test forgets, DDS stays on loopback (read by rcl at rclpy.init).
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.pop('ROS_STATIC_PEERS', None)
os.environ.pop('ROS_LOCALHOST_ONLY', None)
os.environ.setdefault('MPLBACKEND', 'Agg')
os.environ.setdefault('NUMBA_CACHE_DIR', str(REPO_ROOT / '.cache' / 'numba'))
os.environ.setdefault('RCUTILS_COLORIZED_OUTPUT', '0')


def source_install_setup():
    """
    Take AMENT_PREFIX_PATH and PYTHONPATH from this checkout's ``install/local_setup.bash``.

    Sourcing the real colcon script (rather than guessing paths) keeps the
    symlink-install's ``build/snake_ros`` entry on PYTHONPATH, which the console
    scripts need. Does nothing when there is no install yet.
    """
    setup = REPO_INSTALL / 'local_setup.bash'
    if not setup.is_file():
        return
    out = subprocess.run(
        ['bash', '-c', f'. "{setup}" >/dev/null && '
         'printf "%s\\0%s" "${AMENT_PREFIX_PATH:-}" "${PYTHONPATH:-}"'],
        check=True, capture_output=True, text=True, timeout=60).stdout
    ament_prefix_path, python_path = out.split('\0')
    os.environ['AMENT_PREFIX_PATH'] = ament_prefix_path
    os.environ['PYTHONPATH'] = python_path
    for entry in reversed([p for p in python_path.split(os.pathsep) if p]):
        if entry not in sys.path:
            sys.path.insert(0, entry)


def _ament_index_has_package(env):
    for prefix in env.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        if prefix and os.path.isfile(os.path.join(
                prefix, 'share', 'ament_index', 'resource_index', 'packages', PACKAGE)):
            return True
    return False


def _source_repo_install():
    """
    Source this checkout's install/local_setup.bash into the environment if needed.

    Only when the environment does not already lead to snake_ros.
    """
    if not _ament_index_has_package(os.environ):
        source_install_setup()


_source_repo_install()


def _find_prefix():
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix
    try:
        return pathlib.Path(get_package_prefix(PACKAGE))
    except PackageNotFoundError:
        return None


def pytest_report_header(config):
    prefix = _find_prefix()
    return f'{PACKAGE} install prefix: {prefix if prefix else "NOT FOUND (run scripts/build.sh)"}'


@pytest.fixture(scope='session')
def install_prefix():
    """Install prefix of snake_ros (``.../install/snake_ros``) from ament_index_python."""
    prefix = _find_prefix()
    if prefix is None:
        pytest.fail(f'ament_index_python does not find {PACKAGE} on AMENT_PREFIX_PATH='
                    f'{os.environ.get("AMENT_PREFIX_PATH", "")!r}; run scripts/build.sh '
                    'or use scripts/test.sh', pytrace=False)
    return prefix


@pytest.fixture(scope='session')
def share_dir(install_prefix):
    """``share/snake_ros`` of the install, from ament_index_python."""
    from ament_index_python.packages import get_package_share_directory
    return pathlib.Path(get_package_share_directory(PACKAGE))


@pytest.fixture(scope='session')
def snake_executable(install_prefix):
    """
    Return a function: executable name -> path of the installed executable.

    The path is ``lib/snake_ros/<name>`` under the install prefix (what ros2 run starts).
    """
    def locate(name):
        path = install_prefix / 'lib' / PACKAGE / name
        assert os.access(path, os.X_OK), f'{path} is not an installed executable'
        return path
    return locate


@pytest.fixture(autouse=True)
def _temporary_files_of_the_test(tmp_path_factory, monkeypatch):
    """
    Send the test's temporary files to a directory of its own under pytest's basetemp.

    ``tempfile`` in the test process and ``TMPDIR`` for its child processes point to an
    empty directory, and ``ROS_LOG_DIR`` to another: nothing lands in the system's
    temporary directory, and the test's ``tmp_path`` holds only what the test makes.
    """
    scratch = tmp_path_factory.mktemp('tmp')
    monkeypatch.setenv('TMPDIR', str(scratch))
    monkeypatch.setenv('ROS_LOG_DIR', str(tmp_path_factory.mktemp('ros_log')))
    monkeypatch.setattr(tempfile, 'tempdir', str(scratch))


@pytest.fixture
def ros_env(monkeypatch):
    """
    Hold a ROS domain of this test's own (via domain_coordinator) until the test ends.

    Sets ROS_DOMAIN_ID and ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST in ``os.environ`` for
    the test, so an ``rclpy.init()`` inside the test joins that domain, and returns the
    environment as a dict for ``subprocess.Popen(..., env=ros_env)``; the domain id is
    ``int(ros_env['ROS_DOMAIN_ID'])``.
    """
    from domain_coordinator import domain_id
    from ros_harness import node_environment
    with domain_id() as domain:
        env = node_environment(domain)
        for key in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE', 'PYTHONUNBUFFERED'):
            monkeypatch.setenv(key, env[key])
        yield env


@pytest.fixture
def context(monkeypatch):
    """
    Yield an rclpy Context of its own, shut down after the test (for in-process node tests).

    Its domain comes from domain_coordinator, with localhost-only discovery.
    """
    import rclpy
    from domain_coordinator import domain_id
    from rclpy.context import Context

    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    with domain_id() as domain:
        monkeypatch.setenv('ROS_DOMAIN_ID', str(domain))
        ctx = Context()
        rclpy.init(context=ctx, domain_id=domain)
        try:
            yield ctx
        finally:
            rclpy.try_shutdown(context=ctx)


@pytest.fixture
def make_node(context):
    """
    Yield ``make``, a factory of nodes in ``context``, destroyed after the test.

    ``make(cls=SimulatorNode, stop_timer=True, **overrides)`` returns a node of ``cls`` in
    ``context`` with those parameter overrides (its timers cancelled unless ``stop_timer``
    is false).
    """
    from rclpy.parameter import Parameter

    from snake_ros.nodes.simulator_node import SimulatorNode
    nodes = []

    def make(cls=SimulatorNode, stop_timer=True, **overrides):
        params = [Parameter(name, value=value) for name, value in overrides.items()]
        node = cls(context=context, parameter_overrides=params)
        if stop_timer:
            for timer in node.timers:
                timer.cancel()
        nodes.append(node)
        return node

    yield make
    for node in nodes:
        node.destroy_node()

"""
Shared fixtures for the snake_ros tests.

- ``install_prefix`` / ``share_dir`` / ``snake_executable``: the colcon install of this
  package, found through ``ament_index_python`` as ``ros2 run`` finds it.
- ``ros_env``: one ROS domain per test, reserved with ``domain_coordinator``, and
  loopback-only discovery, for in-process rclpy and for child processes.

``scripts/test.sh`` sources ``install/local_setup.bash`` first. When pytest is started
from a bare shell instead, this file sources this checkout's ``install/local_setup.bash``
into the test process's environment (after ``scripts/build.sh``), so that plain
``.venv/bin/python -m pytest test`` works too.
"""

import os
import pathlib

from install_env import source_install_setup
import pytest

PACKAGE = 'snake_ros'
REPO_ROOT = pathlib.Path(__file__).resolve().parents[1]
REPO_INSTALL = REPO_ROOT / 'install'

# Every executable that setup.py routes to lib/snake_ros (setup.cfg).
EXECUTABLES = ('simulator', 'gait', 'adaptation', 'bringup',
               'sweep', 'snake-sweep', 'adapt', 'snake-adapt', 'recorder', 'snake-urdf',
               'study', 'snake-study', 'console', 'snake-console')

# Whatever a test forgets, DDS stays on loopback (read by rcl at rclpy.init).
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.pop('ROS_STATIC_PEERS', None)
os.environ.pop('ROS_LOCALHOST_ONLY', None)
os.environ.setdefault('MPLBACKEND', 'Agg')
os.environ.setdefault('NUMBA_CACHE_DIR', str(REPO_ROOT / '.cache' / 'numba'))
os.environ.setdefault('RCUTILS_COLORIZED_OUTPUT', '0')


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


def make_ros_env(domain, base=None):
    """Environment dict for a ROS process on ``domain``, discovery on loopback only."""
    env = dict(os.environ if base is None else base)
    env['ROS_DOMAIN_ID'] = str(int(domain))
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env.pop('ROS_STATIC_PEERS', None)
    env.pop('ROS_LOCALHOST_ONLY', None)
    env['PYTHONUNBUFFERED'] = '1'
    env.setdefault('MPLBACKEND', 'Agg')
    env.setdefault('RCUTILS_COLORIZED_OUTPUT', '0')
    return env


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
    with domain_id() as domain:
        env = make_ros_env(domain)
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

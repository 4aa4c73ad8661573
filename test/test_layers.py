"""
The control layer loads without the physics, and importing a tool installs nothing.

Each check runs in a fresh interpreter, so what another test imported does not count.
"""

import os
import subprocess
import sys

import pytest

IMPORT_TIMEOUT = 120.0  # s; generous: 2 shared cores, rclpy takes a while to import

# The controller, the cycle monitor and the adaptation node judge cycles from the slip
# factor; none of them simulates, so none may load the dynamics kernels or numba.
CONTROL_MODULES = ('snake_ros.model.separation', 'snake_ros.control.strategy',
                   'snake_ros.control.cycle_monitor', 'snake_ros.nodes.adaptation_node')


def _python(code):
    result = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                            timeout=IMPORT_TIMEOUT, env=dict(os.environ))
    assert result.returncode == 0, result.stderr
    return result.stdout.strip()


@pytest.mark.parametrize('module', CONTROL_MODULES)
def test_control_modules_do_not_load_the_physics(module):
    loaded = _python(f'import sys, {module}; '
                     "print(sorted(m for m in ('numba', 'snake_ros.model.dynamics', "
                     "'snake_ros.model.measures') if m in sys.modules))")
    assert loaded == '[]', f'importing {module} loaded {loaded}'


def test_measures_still_exports_the_slip_factor_and_separation_rule():
    from snake_ros.model import measures, separation

    for name in ('slip_factor', 'find_separation', 'SEPARATION_THRESHOLD_PP',
                 'NO_PLATEAU_SLIP'):
        assert getattr(measures, name) is getattr(separation, name), name


@pytest.mark.parametrize('argv0', ['sweep', 'snake-sweep', 'sweep.py'])
def test_importing_the_sweep_installs_no_signal_handler(argv0):
    # Whatever the process is called, the handlers are the entry point's job.
    handlers = _python(f'import signal, sys; sys.argv[0] = {argv0!r}; '
                       'import snake_ros.tools.sweep; '
                       'print(signal.getsignal(signal.SIGINT) is signal.default_int_handler, '
                       'signal.getsignal(signal.SIGTERM) is signal.SIG_DFL)')
    assert handlers == 'True True'

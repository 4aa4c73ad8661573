"""
The control layer loads without the physics, and importing a tool installs nothing.

Each check runs in a fresh interpreter, so what another test imported does not count.
"""

import os
import signal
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


def test_the_sweep_entry_point_holds_the_stop_signals_before_importing_the_sweep():
    # A stop signal that lands while the sweep is still importing is only noted.
    code = ('import os, signal, sys\n'
            'from snake_ros.nodes import stop_signals\n'
            'import importlib.abc\n'
            'class Hook(importlib.abc.MetaPathFinder):\n'
            '    def find_spec(self, name, path=None, target=None):\n'
            "        if name == 'snake_ros.tools.sweep':\n"
            '            os.kill(os.getpid(), signal.SIGTERM)\n'
            '        return None\n'
            'sys.meta_path.insert(0, Hook())\n'
            "sys.argv = ['sweep', '--help']\n"
            'from snake_ros.entry import sweep\n'
            'sys.exit(sweep())\n')
    result = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                            timeout=IMPORT_TIMEOUT, env=dict(os.environ))
    assert result.returncode == 128 + signal.SIGTERM, result.stderr
    assert 'Traceback' not in result.stderr, result.stderr
    assert result.stderr.strip() == ('sweep: stopped by SIGTERM while starting; nothing '
                                     'written'), result.stderr

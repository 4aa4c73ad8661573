"""The benchmark scripts still start: each one's --help exits 0 (they import test helpers)."""

import os
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
# bench_mujoco.py needs a venv of its own (mujoco); state_loss.py takes positional figures.
SCRIPTS = ('bench_bringup.py', 'bench_model.py', 'bench_stepping.py',
           'bench_study.py')
SCRIPTS += ('bench_console.py',)


@pytest.mark.parametrize('script', SCRIPTS)
def test_benchmark_script_starts(script):
    result = subprocess.run([sys.executable, os.path.join(ROOT, 'benchmarks', script), '--help'],
                            capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert result.returncode == 0, result.stderr[-2000:]
    assert 'usage' in result.stdout.lower(), result.stdout[-2000:]

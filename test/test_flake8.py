"""ament_flake8 over the package with ament's own configuration (ament_flake8.ini)."""

import subprocess
import sys

from lint_targets import build_outputs, ROOT
import pytest

# flake8 checks files in a multiprocessing pool, i.e. it forks the process it runs in.
# Forked from this pytest process, after rclpy's DDS threads, numba and scipy are loaded,
# a worker crashed with a segmentation fault (twice in one day), so ament_flake8 runs
# in an interpreter of its own, as the ament_flake8 command would.
RUN_AMENT_FLAKE8 = (
    'import sys\n'
    'from ament_flake8.main import main_with_errors\n'
    'rc, errors = main_with_errors(argv=sys.argv[1:])\n'
    'print(len(errors))\n'
    'print("\\n".join(errors))\n'
    'sys.exit(rc)\n'
)


@pytest.mark.flake8
@pytest.mark.linter
def test_flake8():
    result = subprocess.run(
        [sys.executable, '-c', RUN_AMENT_FLAKE8, '.', '--exclude', *build_outputs()],
        cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, \
        'ament_flake8 exited with %d:\n%s\n%s' % (result.returncode, result.stdout[-20000:],
                                                  result.stderr[-5000:])

"""
Put this checkout's colcon install on the environment (no rclpy import).

Shared by test/conftest.py (pytest runs) and test/ros_harness.py (also used by the
benchmarks outside pytest).
"""

import os
import subprocess
import sys

REPO_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def source_install_setup():
    """
    Take AMENT_PREFIX_PATH and PYTHONPATH from this checkout's ``install/local_setup.bash``.

    Sourcing the real colcon script (rather than guessing paths) keeps the
    symlink-install's ``build/snake_ros`` entry on PYTHONPATH, which the console
    scripts need. Does nothing when there is no install yet.
    """
    setup = os.path.join(REPO_ROOT, 'install', 'local_setup.bash')
    if not os.path.isfile(setup):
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

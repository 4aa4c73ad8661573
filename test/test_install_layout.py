"""The colcon install that ``ros2 run snake_ros <exe>`` and ``. scripts/ros_env.sh`` lead to."""

import pathlib
import subprocess

from conftest import PACKAGE, REPO_ROOT
import pytest

pytestmark = pytest.mark.ros

HELP_TIMEOUT = 120.0  # s; the first import may compile numba kernels on 2 shared cores

# what --help must name (the options of the SPEC's command lines)
HELP_OPTIONS = {
    'sweep': ('--mu-s', '--mu-k-ratio', '--omega-deg', '--settle-cycles', '--out', '--params',
              '--jobs'),
    'snake-adapt': ('--scenario', '--mu-s', '--engine', '--out'),
    'snake-study': ('--grid', '--protocol', '--scheduler', '--out'),
    'snake-console': ('--host', '--port', '--allow-remote'),
}


def test_ament_index_finds_this_checkouts_install(install_prefix, share_dir):
    from ament_index_python.packages import get_packages_with_prefixes, get_resource

    assert get_packages_with_prefixes()[PACKAGE] == str(install_prefix)
    assert share_dir == install_prefix / 'share' / PACKAGE
    assert share_dir.is_dir()
    content, resource_prefix = get_resource('packages', PACKAGE)
    assert pathlib.Path(resource_prefix) == install_prefix
    # The tests must exercise what this checkout built, not some other workspace's install.
    assert install_prefix.resolve() == (REPO_ROOT / 'install' / PACKAGE).resolve(), (
        f'AMENT_PREFIX_PATH leads to {install_prefix}, not to this checkout; '
        'source install/local_setup.bash of this checkout (scripts/test.sh does)')


@pytest.mark.parametrize('name', sorted(HELP_OPTIONS))
def test_help_runs_and_shows_the_options(snake_executable, ros_env, name):
    result = subprocess.run([str(snake_executable(name)), '--help'], env=ros_env,
                            stdin=subprocess.DEVNULL, capture_output=True, text=True,
                            timeout=HELP_TIMEOUT)
    assert result.returncode == 0, result.stdout + result.stderr
    for option in HELP_OPTIONS[name]:
        assert option in result.stdout, f'{name} --help does not mention {option}'


def test_ros_env_puts_the_package_executables_on_path(install_prefix):
    """After ``. scripts/ros_env.sh`` the README's command names run the installed ones."""
    names = ('bringup', 'simulator', 'sweep', 'snake-study', 'snake-adapt', 'recorder',
             'snake-console')
    script = f'. "{REPO_ROOT}/scripts/ros_env.sh" >/dev/null && command -v {" ".join(names)}'
    result = subprocess.run(['bash', '-c', script], stdin=subprocess.DEVNULL,
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stdout + result.stderr
    found = result.stdout.split()
    assert [pathlib.Path(path).resolve() for path in found] == [
        (install_prefix / 'lib' / PACKAGE / name).resolve() for name in names], found

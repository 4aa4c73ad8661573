"""The colcon install layout that ``ros2 run snake_ros <exe>`` and the launch file rely on."""

import importlib
import os
import pathlib
import subprocess
import xml.etree.ElementTree as ElementTree

from conftest import EXECUTABLES, PACKAGE, REPO_ROOT
import pytest
import yaml

# console script -> 'module:function' it must run (setup.py entry_points).
ENTRY_POINTS = {
    'simulator': 'snake_ros.entry:simulator',
    'gait': 'snake_ros.entry:gait',
    'adaptation': 'snake_ros.entry:adaptation',
    'bringup': 'snake_ros.entry:bringup',
    'sweep': 'snake_ros.entry:sweep',
    'snake-sweep': 'snake_ros.entry:sweep',
    'adapt': 'snake_ros.entry:adapt',
    'snake-adapt': 'snake_ros.entry:adapt',
    'recorder': 'snake_ros.entry:recorder',
    'snake-urdf': 'snake_ros.tools.urdf_cli:main',
    'study': 'snake_ros.tools.study:main',
    'snake-study': 'snake_ros.tools.study:main',
    'console': 'snake_ros.nodes.console_node:main',
    'snake-console': 'snake_ros.nodes.console_node:main',
}

# the sweep's CLI (README) options of the sweep, and the adaptive gait's of the adaptation run.
SWEEP_OPTIONS = ('--mu-s', '--mu-k-ratio', '--omega-deg', '--settle-cycles', '--out',
                 '--params', '--jobs')
ADAPT_OPTIONS = ('--scenario', '--mu-s', '--engine', '--out')

HELP_TIMEOUT = 120.0  # s; the first import may compile numba kernels on 2 shared cores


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


def test_console_scripts_go_to_lib_not_bin(install_prefix):
    for name in EXECUTABLES:
        assert not (install_prefix / 'bin' / name).exists(), (
            f'{name} was installed to bin/; setup.cfg must route scripts to lib/{PACKAGE}')


@pytest.mark.parametrize('name', EXECUTABLES)
def test_executable_is_installed_in_lib(install_prefix, name):
    path = install_prefix / 'lib' / PACKAGE / name
    assert path.is_file(), f'{path} missing'
    assert os.access(path, os.X_OK), f'{path} is not executable'
    # The generated wrapper starts the right entry point of this distribution.
    text = path.read_text(encoding='utf-8')
    assert f"'console_scripts', '{name}'" in text or ENTRY_POINTS[name].split(':')[0] in text


@pytest.mark.parametrize('name', EXECUTABLES)
def test_entry_point_target_exists(name):
    module_name, function_name = ENTRY_POINTS[name].split(':')
    module = importlib.import_module(module_name)
    assert callable(getattr(module, function_name, None)), (
        f'{ENTRY_POINTS[name]} (console script {name}) is not a function')


def test_entry_points_are_registered_as_listed():
    from importlib.metadata import distribution

    scripts = {ep.name: ep.value for ep in distribution('snake_ros').entry_points
               if ep.group == 'console_scripts'}
    assert scripts == ENTRY_POINTS


def test_package_xml_is_installed(share_dir):
    installed = share_dir / 'package.xml'
    assert installed.is_file()
    root = ElementTree.parse(installed).getroot()
    assert root.tag == 'package' and root.get('format') == '3'
    assert root.findtext('name') == PACKAGE
    assert root.findtext('export/build_type') == 'ament_python'
    assert installed.read_bytes() == (REPO_ROOT / 'package.xml').read_bytes()


def test_default_config_is_installed_as_ros_parameter_file(share_dir):
    installed = share_dir / 'config' / 'snake.yaml'
    assert installed.is_file(), f'{installed} missing'
    assert installed.read_bytes() == (REPO_ROOT / 'config' / 'snake.yaml').read_bytes()
    document = yaml.safe_load(installed.read_text(encoding='utf-8'))
    assert isinstance(document, dict) and document
    for node_name, section in document.items():
        assert isinstance(section, dict) and 'ros__parameters' in section, (
            f'section {node_name!r} of snake.yaml has no ros__parameters')


@pytest.mark.parametrize('pattern, destination', [
    ('config/*.yaml', 'config'),
    ('config/scenarios/*.yaml', 'config/scenarios'),
    ('launch/*.py', 'launch'),
])
def test_every_data_file_of_the_source_tree_is_installed(share_dir, pattern, destination):
    sources = sorted(REPO_ROOT.glob(pattern))
    installed = sorted(p.name for p in (share_dir / destination).glob('*')
                       if p.suffix == pathlib.Path(pattern).suffix)
    assert [p.name for p in sources] == installed, (
        f'{pattern} of the source tree and share/{PACKAGE}/{destination} differ; '
        'rebuild (scripts/build.sh) after adding a file')
    for source in sources:
        assert (share_dir / destination / source.name).read_bytes() == source.read_bytes()


def test_ament_index_marker_is_installed(install_prefix):
    marker = install_prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / PACKAGE
    assert marker.is_file()


def _run_help(executable, env):
    result = subprocess.run([str(executable), '--help'], env=env, stdin=subprocess.DEVNULL,
                            capture_output=True, text=True, timeout=HELP_TIMEOUT)
    assert result.returncode == 0, (
        f'{executable} --help exited {result.returncode}\nstdout:\n{result.stdout}\n'
        f'stderr:\n{result.stderr}')
    return result.stdout


@pytest.mark.parametrize('name', ['sweep', 'snake-sweep'])
def test_sweep_help_runs_and_shows_the_spec_options(snake_executable, ros_env, name):
    text = _run_help(snake_executable(name), ros_env)
    for option in SWEEP_OPTIONS:
        assert option in text, f'{name} --help does not mention {option}:\n{text}'


@pytest.mark.parametrize('name', ['adapt', 'snake-adapt'])
def test_adapt_help_runs_and_shows_its_options(snake_executable, ros_env, name):
    text = _run_help(snake_executable(name), ros_env)
    for option in ADAPT_OPTIONS:
        assert option in text, f'{name} --help does not mention {option}:\n{text}'

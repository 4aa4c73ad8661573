"""ament_python build of snake_ros (colcon build; scripts land in lib/snake_ros)."""

from glob import glob
import os

from setuptools import find_packages, setup

package_name = 'snake_ros'


def _version():
    """Read __version__ from snake_ros/__init__.py without importing the package."""
    path = os.path.join(os.path.dirname(os.path.abspath(__file__)), package_name, '__init__.py')
    with open(path, encoding='utf-8') as handle:
        for line in handle:
            if line.startswith('__version__'):
                return line.split('=', 1)[1].strip().strip('\'"')
    raise RuntimeError('__version__ not found in snake_ros/__init__.py')


# The executables in lib/snake_ros (ros2 run snake_ros NAME): NAME -> module:function.
EXECUTABLES = {
    'simulator': 'snake_ros.nodes.simulator_node:main',
    'gait': 'snake_ros.nodes.gait_node:main',
    'adaptation': 'snake_ros.nodes.adaptation_node:main',
    'bringup': 'snake_ros.nodes.bringup:main',
    'recorder': 'snake_ros.nodes.recorder_node:main',
    'sweep': 'snake_ros.tools.sweep:main',
    'snake-sweep': 'snake_ros.tools.sweep:main',
    'adapt': 'snake_ros.tools.adapt:main',
    'snake-adapt': 'snake_ros.tools.adapt:main',
    'study': 'snake_ros.tools.study:main',
    'snake-study': 'snake_ros.tools.study:main',
    'snake-urdf': 'snake_ros.tools.urdf_cli:main',
    'console': 'snake_ros.nodes.console:main',
    'snake-console': 'snake_ros.nodes.console:main',
}

# Not a console_scripts wrapper: that one looks the package up in the environment first
# and, run without it, ends in a PackageNotFoundError traceback. This one says what to
# source, in one line. (A shell script: setuptools copies it as it is.)
WRAPPER = """#!/bin/sh
# {name}: {target} (written by setup.py)
exec {python} -c 'import signal, sys
signal.signal(signal.SIGINT, signal.SIG_DFL)    # no traceback while still importing
try:
    from {module} import {function} as main
except ImportError as error:
    sys.exit(f"{name}: {{error}}; source the workspace first: . install/setup.bash (in a "
             "snake_ros checkout: . scripts/ros_env.sh)")
sys.argv[0] = "{name}"
code = main()
for stop in (signal.SIGINT, signal.SIGTERM):    # done: a signal now changes nothing
    signal.signal(stop, signal.SIG_IGN)
sys.exit(code)' "$@"
"""


def _executables():
    """Write one wrapper per executable under build/scripts; return their paths."""
    import shlex
    import sys
    folder = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'build', 'scripts')
    os.makedirs(folder, exist_ok=True)
    paths = []
    for name, target in EXECUTABLES.items():
        module, function = target.split(':')
        path = os.path.join(folder, name)
        with open(path, 'w', encoding='utf-8') as handle:
            handle.write(WRAPPER.format(name=name, target=target, module=module,
                                        function=function, python=shlex.quote(sys.executable)))
        os.chmod(path, 0o755)
        paths.append(os.path.relpath(path, os.path.dirname(os.path.abspath(__file__))))
    return paths


setup(
    name=package_name,
    version=_version(),
    packages=find_packages(exclude=['test', 'test.*']),
    package_data={package_name: ['nodes/console.html']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', sorted(glob('config/*.yaml'))),
        ('share/' + package_name + '/config/scenarios', sorted(glob('config/scenarios/*.yaml'))),
        ('share/' + package_name + '/config/studies', sorted(glob('config/studies/*.yaml'))),
        ('share/' + package_name + '/launch', sorted(glob('launch/*.py'))),
        ('share/' + package_name + '/rviz', sorted(glob('rviz/*.rviz'))),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='snake_ros maintainers',
    maintainer_email='snake_ros@example.com',
    description='Planar wheeled snake robot: multibody dynamics, serpenoid gait, '
                'ground-adaptive gait and the point-of-separation sweep.',
    license='Apache-2.0',
    extras_require={'test': ['pytest']},
    scripts=_executables(),
)

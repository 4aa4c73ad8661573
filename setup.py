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
    entry_points={
        'console_scripts': [
            'simulator = snake_ros.entry:simulator',
            'gait = snake_ros.entry:gait',
            'adaptation = snake_ros.entry:adaptation',
            'bringup = snake_ros.entry:bringup',
            'sweep = snake_ros.entry:sweep',
            'snake-sweep = snake_ros.entry:sweep',
            'adapt = snake_ros.entry:adapt',
            'snake-adapt = snake_ros.entry:adapt',
            'recorder = snake_ros.entry:recorder',
            'snake-urdf = snake_ros.tools.urdf_cli:main',
            'study = snake_ros.tools.study:main',
            'snake-study = snake_ros.tools.study:main',
            'console = snake_ros.nodes.console_node:main',
            'snake-console = snake_ros.nodes.console_node:main',
        ],
    },
)

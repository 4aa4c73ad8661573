"""
``snake-urdf``: print the URDF of the snake robot for a ROS 2 parameter file.

    snake-urdf [--params FILE.yaml] [--joint-limit RAD]

The URDF itself is ``snake_ros.model.urdf.robot_urdf``, as the simulator publishes it.
"""

import argparse
import sys

from ..model.params import robot_params_from
from ..model.trajectory import DEFAULT_JOINT_LIMIT
from ..model.urdf import robot_urdf
from ..nodes.parameters import default_config_path, load_param_file


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='snake-urdf', description='Print the URDF of the snake robot (root link '
        'head_link, revolute z joints joint_2..joint_p) for a ROS 2 parameter file.')
    parser.add_argument('--params', default=None,
                        help="ROS 2 parameter file (default: the package's config/snake.yaml)")
    parser.add_argument('--joint-limit', type=float, default=None,
                        help="joint limit, rad (default: the file's joint_limit, else pi/2)")
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        values = load_param_file(args.params or default_config_path())
        limit = args.joint_limit if args.joint_limit is not None else float(
            values.get('joint_limit', DEFAULT_JOINT_LIMIT))
        text = robot_urdf(robot_params_from(values), limit)
    except ValueError as error:
        parser.error(str(error))
    sys.stdout.write(text)
    return 0


if __name__ == '__main__':
    sys.exit(main())

"""
URDF of the snake robot, from the same RobotParams the simulator uses.

``snake-urdf`` (snake_ros.tools.urdf_cli) prints it for a parameter file.

One link per module: the root ``head_link`` is module 1's frame F_1 turned by π about z
(x forward out of the nose, z up), the frame of odom's child; ``module_j_link`` (j = 2..p)
is F_j turned the same way, at −L along x of the link before it, behind the revolute z
joint ``joint_j`` (limit ±joint_limit, rad).  Each module's body is a box from its joint
to the next one, with the module's mass and inertia (Eq. 25: I_z about the frame origin,
so m (L_c)² less about the CoM); each wheel is a visual cylinder on ``wheel_j_link``, a
fixed frame at the module centre G_j (−L_c along x), oriented as the module.  So the pose
of ``wheel_j_link`` in odom is the j-th pose of ``module_poses``.

No rclpy: the simulator publishes this text on ``robot_description``.
"""

from __future__ import annotations

import math
from xml.sax.saxutils import quoteattr

from .params import RobotParams

ROOT_LINK = 'head_link'
# URDF requires effort (Nm) and velocity (rad/s) limits on a revolute joint; the model has
# none, so these only say "not limited" to tools that read them.
EFFORT_LIMIT = 1000.0
VELOCITY_LIMIT = 100.0


def module_link(j: int) -> str:
    """Link name of module j (1 = head)."""
    return ROOT_LINK if j == 1 else f'module_{j}_link'


def wheel_link(j: int) -> str:
    """Name of the fixed frame at the centre G_j (wheel contact) of module j."""
    return f'wheel_{j}_link'


def _num(value: float) -> str:
    return repr(float(value))


def robot_urdf(robot: RobotParams | None = None, joint_limit: float = math.pi / 2,
               name: str = 'snake', frame_prefix: str = '') -> str:
    """
    URDF text (XML) of ``robot``; joint limits ±``joint_limit`` rad.

    ``frame_prefix`` is prepended to every link name (``a/head_link``), as the
    simulator's frame_prefix parameter prepends it to the frames it publishes; the
    joint names stay as joint_states gives them.
    """
    robot = robot or RobotParams()
    if not (math.isfinite(joint_limit) and 0.0 < joint_limit <= math.pi):
        raise ValueError(f'joint_limit = {joint_limit!r} is not allowed: must be in (0, pi] rad')
    length, offset, mass = robot.module_length, robot.contact_offset, robot.module_mass
    width, height = 0.4 * length, 0.2 * length
    wheel_radius, wheel_width = 0.15 * length, 0.05 * length
    izz = robot.module_inertia - mass * offset ** 2          # about the CoM (Eq. 25)
    # A box's x/y inertia about its centre; the planar model never uses them.
    ixx = mass * (width ** 2 + height ** 2) / 12.0
    iyy = mass * (length ** 2 + height ** 2) / 12.0
    lines = ['<?xml version="1.0"?>',
             f'<robot name={quoteattr(name)}>',
             '  <material name="body"><color rgba="0.1 0.6 0.2 1"/></material>',
             '  <material name="wheel"><color rgba="0.2 0.2 0.2 1"/></material>']
    for j in range(1, robot.num_modules + 1):
        link = frame_prefix + module_link(j)
        wheel = frame_prefix + wheel_link(j)
        lines += [
            f'  <link name="{link}">',
            '    <visual>',
            f'      <origin xyz="{_num(-0.5 * length)} 0 0" rpy="0 0 0"/>',
            f'      <geometry><box size="{_num(length)} {_num(width)} {_num(height)}"/>'
            '</geometry>',
            '      <material name="body"/>',
            '    </visual>',
            '    <inertial>',
            f'      <origin xyz="{_num(-offset)} 0 0" rpy="0 0 0"/>',
            f'      <mass value="{_num(mass)}"/>',
            f'      <inertia ixx="{_num(ixx)}" ixy="0" ixz="0" iyy="{_num(iyy)}" iyz="0" '
            f'izz="{_num(izz)}"/>',
            '    </inertial>',
            '  </link>',
            f'  <link name="{wheel}">',
            '    <visual>',
            f'      <origin xyz="0 0 0" rpy="{_num(math.pi / 2)} 0 0"/>',
            f'      <geometry><cylinder radius="{_num(wheel_radius)}" '
            f'length="{_num(wheel_width)}"/></geometry>',
            '      <material name="wheel"/>',
            '    </visual>',
            '  </link>',
            f'  <joint name="wheel_{j}_joint" type="fixed">',
            f'    <parent link="{link}"/>',
            f'    <child link="{wheel}"/>',
            f'    <origin xyz="{_num(-offset)} 0 0" rpy="0 0 0"/>',
            '  </joint>',
        ]
        if j >= 2:
            lines += [
                f'  <joint name="joint_{j}" type="revolute">',
                f'    <parent link="{frame_prefix + module_link(j - 1)}"/>',
                f'    <child link="{link}"/>',
                f'    <origin xyz="{_num(-length)} 0 0" rpy="0 0 0"/>',
                '    <axis xyz="0 0 1"/>',
                f'    <limit lower="{_num(-joint_limit)}" upper="{_num(joint_limit)}" '
                f'effort="{_num(EFFORT_LIMIT)}" velocity="{_num(VELOCITY_LIMIT)}"/>',
                '  </joint>',
            ]
    lines.append('</robot>')
    return '\n'.join(lines) + '\n'

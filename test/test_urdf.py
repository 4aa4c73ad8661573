"""
The URDF, checked with an independent URDF library (yourdfpy).

Checked against the frames of docs/model.md §1 as test/independent_model.py-style
formulas write them (no snake_ros FK).
"""

import io
import math
import subprocess

import numpy as np
import pytest
from snake_ros.model.params import RobotParams
from snake_ros.model.urdf import robot_urdf, wheel_link
import yourdfpy


def load(text):
    return yourdfpy.URDF.load(io.StringIO(text), build_scene_graph=True, load_meshes=False,
                              build_collision_scene_graph=False)


def frames(pose, q, length, offset):
    """
    Return the module centres G_j and headings θ_j (model.md §1).

    P_{j+1} = P_j + L (cos θ_j, sin θ_j).
    """
    x, y, theta = pose
    headings = theta + np.concatenate(([0.0], np.cumsum(q)))
    origins = [np.array([x, y])]
    for h in headings[:-1]:
        origins.append(origins[-1] + length * np.array([math.cos(h), math.sin(h)]))
    centres = [o + offset * np.array([math.cos(h), math.sin(h)])
               for o, h in zip(origins, headings)]
    return np.array(centres), headings


def head_link_in_odom(pose):
    """Return the transform odom -> head_link: F_1 turned by π about z."""
    x, y, theta = pose
    yaw = theta + math.pi
    transform = np.eye(4)
    transform[:2, :2] = [[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]]
    transform[:2, 3] = (x, y)
    return transform


def test_structure_names_and_limits():
    robot = RobotParams(num_modules=6)
    model = load(robot_urdf(robot, joint_limit=1.2))
    assert model.base_link == 'head_link'
    assert model.actuated_joint_names == [f'joint_{j}' for j in range(2, 7)]
    for name in model.actuated_joint_names:
        joint = model.joint_map[name]
        assert joint.type == 'revolute'
        assert np.allclose(joint.axis, [0, 0, 1])
        assert joint.limit.lower == -1.2 and joint.limit.upper == 1.2
    module_links = [name for name in model.link_map if not name.startswith('wheel_')]
    assert len(module_links) == 6
    wheels = [model.link_map[wheel_link(j)] for j in range(1, 7)]
    assert all(w.visuals and w.visuals[0].geometry.cylinder is not None for w in wheels)
    # mass and CoM inertia of Eq. 25 (I_z about the frame origin)
    head = model.link_map['head_link']
    assert head.inertial.mass == robot.module_mass
    assert head.inertial.inertia[2, 2] == pytest.approx(
        robot.module_inertia - robot.module_mass * robot.contact_offset ** 2)


@pytest.mark.parametrize('robot', [RobotParams(),
                                   RobotParams(num_modules=4, module_length=0.25,
                                               contact_offset=0.2, module_inertia=0.1)])
def test_forward_kinematics_gives_the_module_centres(robot):
    model = load(robot_urdf(robot))
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = rng.uniform(-1.5, 1.5, robot.num_modules - 1)
        pose = tuple(rng.uniform(-2, 2, 2)) + (rng.uniform(-math.pi, math.pi),)
        model.update_cfg(dict(zip(model.actuated_joint_names, q)))
        centres, headings = frames(pose, q, robot.module_length, robot.contact_offset)
        base = head_link_in_odom(pose)
        for j in range(1, robot.num_modules + 1):
            transform = base @ model.get_transform(wheel_link(j), 'head_link')
            assert np.abs(transform[:2, 3] - centres[j - 1]).max() < 1e-12
            assert abs(transform[2, 3]) < 1e-12
            yaw = math.atan2(transform[1, 0], transform[0, 0])
            error = (yaw - headings[j - 1] - math.pi + math.pi) % (2 * math.pi) - math.pi
            assert abs(error) < 1e-12


@pytest.mark.ros
def test_snake_urdf_prints_the_robot_of_a_parameter_file(tmp_path, snake_executable):
    params = tmp_path / 'p.yaml'
    params.write_text('/**:\n  ros__parameters:\n    num_modules: 5\n    joint_limit: 1.0\n')
    result = subprocess.run([snake_executable('snake-urdf'), '--params', str(params)],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    model = load(result.stdout)
    assert model.actuated_joint_names == ['joint_2', 'joint_3', 'joint_4', 'joint_5']
    assert model.joint_map['joint_5'].limit.upper == 1.0
    bad = subprocess.run([snake_executable('snake-urdf'), '--joint-limit', '4'],
                         capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2
    assert 'joint_limit = 4.0 is not allowed' in bad.stderr.strip().splitlines()[-1]


@pytest.mark.ros
def test_rviz_config_is_installed_with_the_displays(share_dir):
    import yaml
    config = yaml.safe_load((share_dir / 'rviz' / 'snake.rviz').read_text(encoding='utf-8'))
    manager = config['Visualization Manager']
    assert manager['Global Options']['Fixed Frame'] == 'odom'
    displays = {d['Class']: d for d in manager['Displays']}
    assert displays['rviz_default_plugins/MarkerArray']['Topic']['Value'] == '/markers'
    assert displays['rviz_default_plugins/Odometry']['Topic']['Value'] == '/odom'
    model = displays['rviz_default_plugins/RobotModel']
    assert model['Description Source'] == 'Topic'
    assert model['Description Topic']['Value'] == '/robot_description'
    assert model['Description Topic']['Durability Policy'] == 'Transient Local'

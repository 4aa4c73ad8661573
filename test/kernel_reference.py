"""
Scenarios of the kernel regression test and the script that stores their results.

``scenario_results(name)`` steps one scenario with the model imported from ``sys.path`` and
returns its arrays.  Run as a script with the root of a checkout to store the results of
that checkout's model in test/data/kernel_reference.npz:

    python test/kernel_reference.py /tmp/k358      # a worktree of the reference commit

test_kernel_reference.py steps the same scenarios with this checkout and compares.
"""

from __future__ import annotations

import math
import os
import sys

import numpy as np

REFERENCE = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'data',
                         'kernel_reference.npz')
STEPS = 300

# name: (robot changes, zones (x_bounds, mu_s, mu_k) or None, ω deg/s, dt s)
SCENARIOS = {
    'default': ({}, None, 100.0, 1.0e-3),
    'fast_low_mu': ({'mu_s': 0.3, 'mu_k': 0.25}, None, 1500.0, 4.0e-4),
    'zones': ({}, ((0.02, 0.5), (0.6, 0.2, 0.9), (0.48, 0.1, 0.7)), 600.0, 1.0e-3),
    'short_robot': ({'num_modules': 5, 'module_mass': 0.8, 'contact_offset': 0.03,
                     'friction_velocity_eps': 1.0e-4}, None, 900.0, 2.0e-3),
    'frictionless': ({'mu_s': 0.0, 'mu_k': 0.0}, None, 300.0, 1.0e-3),
}


def scenario_results(name: str) -> dict:
    """Step scenario ``name``: per-step η and pose, then a new dt and a new mass, and outputs."""
    from snake_ros.model.dynamics import SnakeSimulation
    from snake_ros.model.gait import SerpenoidGait
    from snake_ros.model.params import FrictionZones, GaitParams, RobotParams

    changes, zones, omega_deg, dt = SCENARIOS[name]
    robot = RobotParams().replace(**changes)
    if 'module_mass' in changes:
        robot = robot.replace(module_inertia=robot.module_mass * robot.module_length ** 2 / 3)
    zones = FrictionZones(*zones) if zones else None
    gait = SerpenoidGait(robot, GaitParams())
    omega = math.radians(omega_deg)
    sim = SnakeSimulation(robot, zones, dt)
    sim.reset(*gait.joint_motion(0.0, omega)[:2])
    first = STEPS // 2
    phase = omega * dt * np.arange(1, first + 1)
    record = sim.advance(*gait.joint_motion(phase, omega))
    eta, pose = [record.eta], [record.pose]
    # A new step restarts the BDF2 history; a new mass re-syncs the momenta.
    sim.set_dt(dt / 2)
    sim.set_robot(robot.replace(module_mass=robot.module_mass * 1.5,
                                module_inertia=robot.module_inertia * 1.5))
    phase = phase[-1] + omega * (dt / 2) * np.arange(1, STEPS - first + 1)
    record = sim.advance(*gait.joint_motion(phase, omega))
    eta.append(record.eta)
    pose.append(record.pose)
    return {'eta': np.concatenate(eta), 'pose': np.concatenate(pose),
            'head_acceleration': sim.head_acceleration(),
            'friction_forces': sim.friction_forces(), 'joint_torques': sim.joint_torques(),
            'com': sim.com(), 'unconverged': np.array([sim.unconverged_steps])}


def main() -> int:
    root = os.path.abspath(sys.argv[1] if len(sys.argv) > 1 else
                           os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    sys.path.insert(0, root)
    arrays = {f'{name}/{key}': value for name in SCENARIOS
              for key, value in scenario_results(name).items()}
    np.savez(REFERENCE, **arrays)
    print(f'{len(arrays)} arrays of {root} written to {REFERENCE}')
    return 0


if __name__ == '__main__':
    sys.exit(main())

#!/usr/bin/env python3
"""
Regenerate the README's figures in docs/figures/ from the model (no ROS).

The figures: the default sweep's Figs. 3-5 (the paper's ramp protocol), protocols.png
(slip against ω at μ_s 0.6 by each sweep protocol), the picture of the robot crawling
and the ground-adaptive runs of the step and patches scenarios.

    .venv/bin/python docs/make_figures.py            # all of them
    .venv/bin/python docs/make_figures.py --no-adapt # all but the (slower) adaptive runs
"""

import math
import os
import shutil
import sys
import tempfile

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from snake_ros.model.dynamics import module_frames, SnakeSimulation  # noqa: E402
from snake_ros.model.gait import SerpenoidGait  # noqa: E402
from snake_ros.model.params import GaitParams, RobotParams  # noqa: E402
from snake_ros.tools import adapt, sweep, sweep_report  # noqa: E402
from snake_ros.tools.render import render_snapshots  # noqa: E402

FIGURES = os.path.join(ROOT, 'docs', 'figures')


def crawl_picture(path: str, cycles: int = 3) -> None:
    robot, gait = RobotParams(), GaitParams()
    serpenoid = SerpenoidGait(robot, gait)
    omega, dt = gait.omega, 2e-3
    sim = SnakeSimulation(robot, dt=dt)
    q, qd, _ = serpenoid.joint_motion(0.0, omega)
    sim.reset(q, qd, pose=(0.0, 0.0, math.pi))      # nose toward +x
    half_cycle = int(round(serpenoid.period(omega) / 2 / dt))
    snapshots, times, com = [], [], []
    phase = 0.0
    for _ in range(2 * cycles + 1):
        _, headings, centres = module_frames(sim.pose, sim.q, robot.module_length,
                                             robot.contact_offset)
        snapshots.append((centres, headings))
        times.append(sim.t)
        phases = phase + omega * dt * np.arange(1, half_cycle + 1)
        phase = phases[-1]
        joints = serpenoid.joint_motion(phases, omega)
        record = sim.advance(*joints)
        for i in range(0, half_cycle, 20):
            com.append(module_frames(record.pose[i], joints[0][i], robot.module_length,
                                     robot.contact_offset)[2].mean(axis=0))
    render_snapshots(path, snapshots[:-1], robot.module_length, robot.contact_offset,
                     com_path=np.array(com), times=times[:-1],
                     title='snake_ros: 10 modules, $\\mu_s$ = 0.6, $\\omega$ = 100 deg/s, '
                     'head-first (every half cycle)')


def _sweep(argv) -> None:
    code = sweep.main(argv)
    if code != 0:
        raise SystemExit(f"make_figures: sweep {' '.join(argv)} failed (exit {code})")


def main() -> int:
    skip_adapt = '--no-adapt' in sys.argv[1:]
    os.makedirs(FIGURES, exist_ok=True)
    with tempfile.TemporaryDirectory() as out:
        _sweep(['--out', out, '--no-progress'])              # the default: ramp
        for name in sweep_report.FIGURES:
            shutil.copy(os.path.join(out, name), FIGURES)
        shutil.copy(os.path.join(out, 'separation.csv'),
                    os.path.join(FIGURES, 'separation_default.csv'))
    with tempfile.TemporaryDirectory() as out:
        _sweep(['--compare', '--mu-s', '0.6', '--out', out, '--no-progress'])
        shutil.copy(os.path.join(out, sweep_report.PROTOCOLS_FIGURE), FIGURES)
    crawl_picture(os.path.join(FIGURES, 'snake_crawl.png'))
    for scenario in () if skip_adapt else ('step', 'patches'):
        with tempfile.TemporaryDirectory() as out:
            adapt.main(['--scenario', scenario, '--engine', 'model', '--out', out])
            shutil.copy(os.path.join(out, 'adapt.png'),
                        os.path.join(FIGURES, f'adapt_{scenario}.png'))
    print(f'figures written to {FIGURES}')
    return 0


if __name__ == '__main__':
    sys.exit(main())

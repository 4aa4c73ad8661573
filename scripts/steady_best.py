"""
The efficiency map's rule for the fastest gait, with steady cells run until they settle.

    .venv/bin/python scripts/steady_best.py --mu-s 0.3,0.6,0.9 --alpha-deg 3,4,5,7,10 \
        [--max-cycles 800]

Per (mu_s, alpha_o): each cell runs from rest at one omega until two cycle means of V_1x
agree within STEADY_TOLERANCE (the map's steady protocol) or ``--max-cycles``; the plateau
is the slip at 20 deg/s; omega_sep is the last omega of the map's 20 deg/s grid (20 to
5000 deg/s) before slip exceeds plateau + 1 pp, found by bisection (slip assumed to grow
with omega); printed with the CoM speed there.  The map itself (config/studies/
efficiency_map.yaml) stops each cell after 40 cycles, which small angles need more than.
"""

import argparse
from dataclasses import replace
import math
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..'))

from snake_ros.model.params import GaitParams, RobotParams  # noqa: E402
from snake_ros.model.protocols import run_cell  # noqa: E402
from snake_ros.model.separation import SEPARATION_THRESHOLD_PP  # noqa: E402

GRID = [20.0 * k for k in range(1, 251)]      # deg/s, the map's grid


def steady_cell(robot, gait, omega_deg, max_cycles):
    """Return (slip %, CoM speed m/s, cycles, converged) of one steady cell from rest."""
    cell = run_cell(robot, gait, 'steady', omega_deg, max_cycles=max_cycles)
    return cell.slip_percent, cell.com_speed_m_s, cell.cycles, cell.converged


def separation(mu_s, alpha_deg, max_cycles, mu_k_ratio=0.8):
    """Return (omega_sep deg/s, its cell, plateau %) by bisection on the map's grid."""
    robot = replace(RobotParams(), mu_s=mu_s, mu_k=mu_k_ratio * mu_s)
    gait = replace(GaitParams(), winding_angle=math.radians(alpha_deg))
    cells = {}

    def cell(i):
        if i not in cells:
            cells[i] = steady_cell(robot, gait, GRID[i], max_cycles)
        return cells[i]

    plateau = cell(0)[0]
    low, high = 0, len(GRID) - 1
    if cell(high)[0] <= plateau + SEPARATION_THRESHOLD_PP:
        return None, cell(high), plateau
    while high - low > 1:
        mid = (low + high) // 2
        if cell(mid)[0] > plateau + SEPARATION_THRESHOLD_PP:
            high = mid
        else:
            low = mid
    return GRID[low], cell(low), plateau


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--mu-s', default='0.3,0.6,0.9')
    parser.add_argument('--alpha-deg', default='3,4,5,7,10')
    parser.add_argument('--max-cycles', type=int, default=800)
    args = parser.parse_args()
    for mu in [float(v) for v in args.mu_s.split(',')]:
        best = None
        for alpha in [float(v) for v in args.alpha_deg.split(',')]:
            omega, (slip, speed, cycles, converged), plateau = separation(
                mu, alpha, args.max_cycles)
            if omega is None:
                print(f'mu_s {mu}: alpha_o {alpha:g} deg: no separation up to 5000 deg/s')
                continue
            flag = '' if converged else f' NOT steady within {args.max_cycles} cycles'
            print(f'mu_s {mu}: alpha_o {alpha:g} deg: omega_sep {omega:.0f} deg/s, CoM speed '
                  f'{speed:.3f} m/s, slip {slip:.2f} % (plateau {plateau:.2f} %), steady '
                  f'after {cycles} cycles{flag}', flush=True)
            if best is None or speed > best[1]:
                best = (alpha, speed, omega)
        if best is not None:
            print(f'mu_s {mu}: best alpha_o {best[0]:g} deg at {best[2]:.0f} deg/s, '
                  f'{best[1]:.3f} m/s', flush=True)


if __name__ == '__main__':
    main()

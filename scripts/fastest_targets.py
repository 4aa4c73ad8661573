"""
The fastest_gait targets on the model engine, and docs/figures/adapt_fastest.png.

    .venv/bin/python scripts/fastest_targets.py [--figure docs/figures/adapt_fastest.png]

Constant mu_s 0.2, 0.6, 1.0 (400 cycles from rest at alpha_o 30 deg, 20 deg/s): the mean
CoM speed of the last 20 cycles against the efficiency map's best (docs/studies.md), the
slip at hold, the first cycle (and sim time) at 90 % of the best.  fastest_step and
fastest_patches (the step and patches grounds, held long enough to search again): per
change of ground, the cycles to 90 % of the new ground's best and the longest run of
cycles above plateau + 5 pp.  The new ground's best is the map's rule with converged
steady cells (scripts/steady_best.py, alpha_o 5 and 10 deg of the map's grid, the
faster).  The figure: alpha_o, omega, slip and CoM speed per cycle,
fastest_gait against ground_adaptive, constant mu_s 0.6.
"""

import argparse
from dataclasses import replace
import math
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..'))
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', 'test'))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from snake_ros.model.params import GaitParams, RobotParams  # noqa: E402
from snake_ros.model.protocols import run_cell  # noqa: E402
from snake_ros.tools.adapt_report import change_indices  # noqa: E402
from snake_ros.tools.closed_loop import run_model  # noqa: E402
from snake_ros.tools.reporting import saved_figure  # noqa: E402
from snake_ros.tools.scenario import load_scenario  # noqa: E402
from steady_best import separation  # noqa: E402
from test_fastest_gait import map_best  # noqa: E402


def tail_speed(rows, n=20):
    tail = rows[-n:]
    return sum(r.com_speed * (r.time_s - r.t_start) for r in tail) / \
        sum(r.time_s - r.t_start for r in tail)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--figure', default=None)
    args = parser.parse_args()
    runs = {}
    for mu in (0.2, 0.6, 1.0):
        scenario = replace(load_scenario('constant', mu), cycles=400, strategy='fastest_gait')
        rows = run_model(scenario)
        runs[mu] = rows
        best = map_best(mu)
        speed = tail_speed(rows)
        alpha = rows[-1].winding_angle_rad
        robot = replace(RobotParams(), mu_s=mu, mu_k=scenario.mu_k(mu))
        plateau = run_cell(robot, replace(GaitParams(), winding_angle=alpha), 'steady',
                           20.0).slip_percent      # the map's plateau: steady at 20 deg/s
        hold = [r.slip_percent for r in rows[-20:] if r.state == 'holding']
        first = next((i for i, r in enumerate(rows) if r.com_speed >= 0.9 * best), None)
        reach = ('never' if first is None else
                 f'cycle {first} (sim time {rows[first].time_s:.1f} s)')
        print(f'mu_s {mu}: alpha_o {math.degrees(alpha):.2f} deg, omega '
              f'{math.degrees(rows[-1].omega_rad_s):.0f} deg/s, CoM speed {speed:.3f} m/s = '
              f'{100 * speed / best:.0f} % of the map best {best}; slip at hold '
              f'{max(hold):.2f} % (plateau {plateau:.2f} %); 90 % reached at {reach}')
    bests = {}
    for name in ('fastest_step', 'fastest_patches'):
        scenario = load_scenario(name)
        rows = run_model(scenario)
        changes = change_indices(scenario, rows)
        bounds = changes + [len(rows)]
        plateau = rows[1].slip_percent     # the second cycle at the start, as adapt.png
        for start, stop in zip(changes, bounds[1:]):
            mu = rows[start].mu_s_head
            if mu not in bests:
                bests[mu] = max(separation(mu, a, 800)[1][1] for a in (5.0, 10.0))
            best = bests[mu]
            over, longest = 0, 0
            for r in rows[start:stop]:
                over = over + 1 if r.slip_percent > plateau + 5.0 else 0
                longest = max(longest, over)
            first = next((i for i, r in enumerate(rows[start:stop])
                          if r.com_speed >= 0.9 * best), None)
            print(f'{name}: to mu_s {mu} at cycle {start} (sim time {rows[start].time_s:.1f} s):'
                  f' {stop - start} cycles on it; longest run above plateau + 5 pp: {longest}'
                  f' cycles; 90 % of its converged best {best:.3f} m/s after {first} cycles;'
                  f' at its end alpha_o {math.degrees(rows[stop - 1].winding_angle_rad):.2f}'
                  f' deg, {rows[stop - 1].com_speed:.3f} m/s')
    if args.figure:
        base = run_model(replace(load_scenario('constant', 0.6), cycles=400))
        fast = runs[0.6]
        with saved_figure(args.figure, 4, 1, figsize=(9, 10), dpi=110, sharex=True) as (
                plt, fig, axes):
            for rows, label, color in ((fast, 'fastest_gait', 'tab:red'),
                                       (base, 'ground_adaptive (omega only)', 'tab:blue')):
                n = range(len(rows))
                axes[0].step(n, [math.degrees(r.winding_angle_rad) for r in rows], where='post',
                             color=color, label=label)
                axes[1].step(n, [math.degrees(r.omega_rad_s) for r in rows], where='post',
                             color=color)
                axes[2].plot(n, [r.slip_percent for r in rows], color=color, lw=1)
                axes[3].plot(n, [r.com_speed for r in rows], color=color, lw=1.2)
            axes[3].axhline(map_best(0.6), color='k', ls='--', lw=0.8,
                            label='efficiency map best (10 deg, 1020 deg/s)')
            axes[3].axhline(0.9 * map_best(0.6), color='gray', ls=':', lw=0.8, label='90 %')
            axes[0].set_ylabel('alpha_o (deg)')
            axes[1].set_ylabel('omega (deg/s)')
            axes[2].set_ylabel('slip (%)')
            axes[2].set_ylim(0, 12)
            axes[3].set_ylabel('CoM speed (m/s)')
            axes[3].set_xlabel('cycle')
            axes[0].legend(fontsize=8)
            axes[3].legend(fontsize=8, loc='lower right')
            for ax in axes:
                ax.grid(True, alpha=0.3)
            fig.suptitle('constant mu_s 0.6, from rest at 30 deg and 20 deg/s (model engine)',
                         fontsize=10)
        print(f'wrote {args.figure}')


if __name__ == '__main__':
    main()

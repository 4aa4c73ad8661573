#!/usr/bin/env python3
"""
Speed of the model: sweep wall time, real-time factor and cost per step.

The sweep wall time by protocol (ramp, steady, rest) on the 6 mu x 60 omega grid and on
the default grid (6 mu x 150 omega), the real-time factor of one simulation, and the cost
per step against the number of modules.

    python benchmarks/bench_model.py            # prints the figures
    python benchmarks/bench_model.py --baseline /tmp/k358 --only kernel,batch
        # steps/s of one run, and steady cells/s (model.batch here, the sweep's per-cell
        # path there), this checkout against another one (e.g. a `git worktree` of the
        # previous commit), each imported by path in a subprocess, interleaved

Timings are wall clock on this machine, best of several repeats; compare the ratios
printed in one run rather than absolute numbers across machines.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from snake_ros.model.dynamics import default_dt, SnakeSimulation  # noqa: E402
from snake_ros.model.gait import SerpenoidGait  # noqa: E402
from snake_ros.model.measures import run_gait  # noqa: E402
from snake_ros.model.params import GaitParams, RobotParams  # noqa: E402
from snake_ros.tools import sweep  # noqa: E402


def best_of(function, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return min(times)


GRID_60 = '20:3000:60'      # the speed targets' grid (the earlier default, steps of 50.5°/s)


def bench_sweep(jobs: int, protocol: str = 'rest', omega_deg: str = GRID_60) -> float:
    """
    Time run_sweep (wall, s) by ``protocol``.

    Over the default μ_s values (6) and the ω grid ``omega_deg`` (deg/s, start:stop:count).
    """
    grid = sweep.parse_omega_grid(omega_deg)
    mus = sweep.parse_list(sweep.DEFAULT_MU_S, '--mu-s')
    start = time.perf_counter()
    points = sweep.run_sweep(RobotParams(), GaitParams(), mus, 0.8, grid, jobs=jobs,
                             progress=False, protocol=protocol)
    elapsed = time.perf_counter() - start
    assert len(points) == len(mus) * len(grid)
    return elapsed


def bench_real_time_factor(repeats: int):
    robot, gait = RobotParams(), GaitParams()
    omega = math.radians(100.0)
    period = 2 * math.pi / omega
    run_gait(robot, gait, omega)                      # compile
    wall = best_of(lambda: run_gait(robot, gait, omega), repeats)
    simulated = 2 * period                            # 1 settle + 1 measured cycle
    coarse = run_gait(robot, gait, omega)
    fine = run_gait(robot, gait, omega, dt=default_dt(omega) / 2)
    return simulated / wall, default_dt(omega), abs(fine.v1x / coarse.v1x - 1)


def bench_per_step(num_modules: int, steps: int, repeats: int) -> float:
    robot = RobotParams(num_modules=num_modules,
                        module_length=1.0 / num_modules,
                        contact_offset=0.5 / num_modules,
                        module_inertia=0.5 * (1.0 / num_modules) ** 2 / 3)
    gait = SerpenoidGait(robot, GaitParams())
    omega = math.radians(100.0)
    dt = 1e-3
    phase = omega * dt * np.arange(1, steps + 1)
    q, qd, qdd = gait.joint_motion(phase, omega)

    def run():
        sim = SnakeSimulation(robot, dt=dt)
        sim.reset(*gait.joint_motion(0.0, omega)[:2])
        sim.advance(q, qd, qdd)

    run()
    return best_of(run, repeats) / steps


ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

# One run of the default robot at dt = 1 ms (4000 steps per advance call, the joint motion
# computed beforehand), timed in a process that imports snake_ros from the checkout given
# as argv[1]; prints the best time per step of argv[2] repeats, in s.  Only public API
# that every version of the model has.
ONE_RUN = """
import math, sys, time
sys.path.insert(0, sys.argv[1])
import numpy as np
from snake_ros.model.dynamics import SnakeSimulation
from snake_ros.model.gait import SerpenoidGait
from snake_ros.model.params import GaitParams, RobotParams
robot = RobotParams()
gait = SerpenoidGait(robot, GaitParams())
omega, dt, steps = math.radians(100.0), 1e-3, 4000
q, qd, qdd = gait.joint_motion(omega * dt * np.arange(1, steps + 1), omega)
def run():
    sim = SnakeSimulation(robot, dt=dt)
    sim.reset(*gait.joint_motion(0.0, omega)[:2])
    sim.advance(q, qd, qdd)
run()
best = math.inf
for _ in range(int(sys.argv[2])):
    start = time.perf_counter()
    run()
    best = min(best, time.perf_counter() - start)
print(best / steps)
"""


def one_run_per_step(root: str, repeats: int) -> float:
    """Best time per step (s) of one default run with the model of checkout ``root``."""
    output = subprocess.run([sys.executable, '-c', ONE_RUN, root, str(repeats)], check=True,
                            capture_output=True, text=True).stdout
    return float(output.split()[-1])


def bench_kernel_against(baseline: str, rounds: int, repeats: int) -> None:
    """Steps/s of one run here and in ``baseline``, alternating processes, best of all."""
    here = {ROOT: [], os.path.abspath(baseline): []}
    for _ in range(rounds):
        for root in here:
            here[root].append(one_run_per_step(root, repeats))
    (new, new_times), (old, old_times) = here.items()
    print(f'one run, default robot, dt 1e-3, 4000 steps per call (best of {rounds} x '
          f'{repeats}, processes alternating):')
    for label, root, times in (('before', old, old_times), ('after', new, new_times)):
        print(f'  {label:6s} {root}: {1.0 / min(times) / 1e6:.2f} M steps/s '
              f'({min(times) * 1e6:.3f} us/step, median {statistics.median(times) * 1e6:.3f})')
    print(f'  speed-up {min(old_times) / min(new_times):.2f}x (medians '
          f'{statistics.median(old_times) / statistics.median(new_times):.2f}x)')


BATCH_MU_S = (0.0, 0.2, 0.4, 0.6, 0.8, 1.0)     # the sweep's default mu_s, mu_k = 0.8 mu_s
BATCH_OMEGA = '100:3000:10'                     # deg/s, start:stop:count
# Steady cells of BATCH_MU_S x BATCH_OMEGA with argv[2] workers, timed in a process that
# imports snake_ros from the checkout argv[1]: model.batch.run_steady_cells where it
# exists, else the sweep's per-cell path (tools.sweep.run_sweep, worker processes).
# Prints the wall time (s) and the cells' v1x, slip and cycles.
STEADY_CELLS = """
import json, sys, time
sys.path.insert(0, sys.argv[1])
import numpy as np
from snake_ros.model.params import GaitParams, RobotParams
workers, mus = int(sys.argv[2]), json.loads(sys.argv[3])
start, stop, count = map(float, sys.argv[4].split(':'))
grid = np.linspace(start, stop, int(count))
robot, gait = RobotParams(), GaitParams()
try:
    from snake_ros.model.batch import run_steady_cells
except ImportError:
    from snake_ros.tools import sweep
    run = lambda: sweep.run_sweep(robot, gait, mus, 0.8, grid, jobs=workers, progress=False,
                                  protocol='steady')
    sweep.run_sweep(robot, gait, [0.6], 0.8, grid[-1:], jobs=1, progress=False,
                    protocol='steady')
else:
    cells = [(robot.replace(mu_s=mu, mu_k=mu * 0.8), gait, w) for mu in mus for w in grid]
    run = lambda: run_steady_cells(cells, workers=workers)
    run_steady_cells(cells[-1:])
start = time.perf_counter()
results = run()
elapsed = time.perf_counter() - start
print(json.dumps([elapsed, [[r.v1x_m_s, r.slip_percent, r.cycles] for r in results]]))
"""


def steady_cells(root: str, workers: int):
    """(wall s, [[v1x, slip, cycles], ...]) of the batch's cells with the model of ``root``."""
    output = subprocess.run([sys.executable, '-c', STEADY_CELLS, root, str(workers),
                             json.dumps(BATCH_MU_S), BATCH_OMEGA], check=True,
                            capture_output=True, text=True).stdout
    elapsed, cells = json.loads(output.splitlines()[-1])
    return elapsed, cells


def bench_batch_against(baseline: str, rounds: int) -> None:
    """Steady cells/s per core, 1 and 2 workers, here (model.batch) and in ``baseline``."""
    cells = len(BATCH_MU_S) * int(BATCH_OMEGA.split(':')[2])
    print(f'steady cells, {len(BATCH_MU_S)} mu_s x omega {BATCH_OMEGA} deg/s = {cells} cells '
          f'(best of {rounds}, processes alternating); cells/s per core = cells/s / workers:')
    roots = (os.path.abspath(baseline), ROOT)
    for workers in (1, 2):
        times = {root: [] for root in roots}
        values = {}
        for _ in range(rounds):
            for root in roots:
                elapsed, values[root] = steady_cells(root, workers)
                times[root].append(elapsed)
        rates = {root: cells / min(times[root]) for root in roots}
        for label, root in (('before', roots[0]), ('after', roots[1])):
            print(f'  {workers} worker(s) {label:6s} {root}: {rates[root]:.1f} cells/s, '
                  f'{rates[root] / workers:.1f} per core ({min(times[root]):.2f} s)')
        same = values[roots[0]] == values[roots[1]]
        print(f'  {workers} worker(s) speed-up {rates[roots[1]] / rates[roots[0]]:.2f}x; '
              f'v1x, slip and cycles of every cell identical: {same}')


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--repeats', type=int, default=5)
    parser.add_argument('--baseline', metavar='CHECKOUT',
                        help='root of another checkout (e.g. a git worktree of the previous '
                             'commit) to time one run against, in the same run')
    parser.add_argument('--only', metavar='PARTS',
                        help='comma-separated parts to print, of kernel (one run) and batch '
                             '(steady cells); both need --baseline')
    args = parser.parse_args()
    only = set(args.only.split(',')) if args.only else set()
    if only - {'kernel', 'batch'}:
        parser.error(f'--only = {args.only!r} is not allowed: must be kernel, batch or '
                     'kernel,batch')
    if only and not args.baseline:
        parser.error(f'--only {args.only} needs --baseline CHECKOUT')
    print(f'machine: {os.cpu_count()} cores, python {sys.version.split()[0]}, '
          f'numpy {np.__version__}')
    if args.baseline and (not only or 'kernel' in only):
        bench_kernel_against(args.baseline, rounds=max(args.repeats, 3), repeats=10)
    if args.baseline and (not only or 'batch' in only):
        bench_batch_against(args.baseline, rounds=3)
    if only:
        return 0

    factor, dt, change = bench_real_time_factor(args.repeats)
    print(f'one simulation (mu_s 0.6, omega 100 deg/s, p 10, dt {dt:g} s): '
          f'real-time factor {factor:,.0f}x; halving dt changes v1x by {change:.1e}')

    bench_sweep(2)                                    # warm the numba cache and the pool
    for omega_deg, title in ((GRID_60, f'6 mu x 60 omega ({GRID_60})'),
                             (sweep.DEFAULT_OMEGA_DEG,
                              f'default grid, 6 mu x 150 omega ({sweep.DEFAULT_OMEGA_DEG})')):
        print(f'sweep, {title}, run_sweep wall time (best of 3, median), '
              'ratio to rest in the same run:')
        for jobs in (1, 2):
            times = {protocol: [bench_sweep(jobs, protocol, omega_deg) for _ in range(3)]
                     for protocol in ('rest', 'ramp', 'steady')}
            rest = min(times['rest'])
            for protocol, label in (('rest', 'rest (1 settle + 1 measured cycle per cell)'),
                                    ('ramp', "ramp (the paper's: 1 cycle per omega, one run "
                                             'per mu)'),
                                    ('steady', 'steady (cycles until two agree, at most 40)')):
                best = min(times[protocol])
                print(f'  --jobs {jobs} {label}: {best:.2f} s '
                      f'(median {statistics.median(times[protocol]):.2f} s), '
                      f'{best / rest:.2f}x rest')
    base = None
    print('cost per step against the number of modules (dt 1e-3, same 1 m robot):')
    for p in (10, 20, 40, 80):
        per_step = bench_per_step(p, 4000, args.repeats)
        base = base or per_step
        print(f'  p = {p:3d}: {per_step * 1e6:7.2f} us/step  ({per_step / base:4.2f}x p=10, '
              f'real-time factor at dt 1e-3: {1e-3 / per_step:,.0f}x)')
    return 0


if __name__ == '__main__':
    sys.exit(main())

#!/usr/bin/env python3
"""
Throughput of ``snake-study``: the embedded process pool and a Dask cluster.

The cluster is a real ``dask scheduler`` and ``dask worker`` processes on 127.0.0.1,
with 1 and 2 workers.

    .venv/bin/python benchmarks/bench_study.py [--cells 400] [--repeats 2] [--batches 1,8,32]

Prints, each measured in this one run (best of ``--repeats``):
- cells/s and cells/s/core for the pool and for Dask, 1 and 2 workers, and the scaling
  efficiency at 2 workers against 1 (rate_2 / (2 rate_1));
- Dask's overhead per task: worker-seconds not spent simulating, per task, and the
  round trip of an empty task; the CPU the scheduler and the study process spend per task;
- the same on Dask with several cells per task (``--batch``), i.e. task sizes, to show
  where the per-task overhead stops mattering.
The study loop, journal and result writing are the tool's own (Study.run).  The machine
may be shared: compare ratios printed in one run, and rerun when the load average printed
at the start and the end is high.
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from snake_ros.model.params import gait_params_from, robot_params_from  # noqa: E402
from snake_ros.nodes.parameters import default_config_path, load_param_file  # noqa: E402
from snake_ros.tools.study import Study  # noqa: E402
from snake_ros.tools.study_exec import Runner  # noqa: E402
from snake_ros.tools.study_grid import Axis, StudyGrid  # noqa: E402

DASK = os.path.join(os.path.dirname(sys.executable), 'dask')


def _noop(x):
    return x


class Cluster:
    """``dask scheduler`` + N ``dask worker --nthreads 1`` on 127.0.0.1, free ports."""

    def __init__(self, workers: int, tmp: str):
        with socket.socket() as probe:
            probe.bind(('127.0.0.1', 0))
            port = probe.getsockname()[1]
        self.address = f'tcp://127.0.0.1:{port}'
        env = dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get('PYTHONPATH', ''))
        quiet = {'stdout': subprocess.DEVNULL, 'stderr': subprocess.DEVNULL, 'env': env,
                 'cwd': tmp}
        self.scheduler = subprocess.Popen(
            [DASK, 'scheduler', '--host', '127.0.0.1', '--port', str(port), '--no-dashboard',
             '--dashboard-address', '127.0.0.1:0', '--no-show'], **quiet)
        self.workers = [subprocess.Popen(
            [DASK, 'worker', self.address, '--host', '127.0.0.1', '--nthreads', '1',
             '--no-nanny', '--no-dashboard', '--dashboard-address', '127.0.0.1:0',
             '--memory-limit', '0', '--local-directory', os.path.join(tmp, f'w{i}')], **quiet)
            for i in range(workers)]
        from distributed import Client
        try:
            with Client(self.address, timeout='120s') as client:
                client.wait_for_workers(workers, timeout=120)
        except BaseException:
            self.stop()
            raise

    def scheduler_cpu(self) -> float:
        return cpu_of([self.scheduler.pid])

    def idle_rates(self, seconds: float = 3.0) -> tuple[float, float]:
        """
        Measure the CPU seconds per second of the scheduler and of all the workers.

        Measured with no tasks: heartbeats, monitors.
        """
        pids = [p.pid for p in self.workers]
        before = self.scheduler_cpu(), cpu_of(pids)
        time.sleep(seconds)
        return ((self.scheduler_cpu() - before[0]) / seconds,
                (cpu_of(pids) - before[1]) / seconds)

    def stop(self) -> None:
        for proc in self.workers + [self.scheduler]:
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


def cpu_of(pids) -> float:
    """User + system CPU seconds of the processes ``pids`` so far."""
    import psutil
    total = 0.0
    for pid in pids:
        times = psutil.Process(pid).cpu_times()
        total += times.user + times.system
    return total


def make_study(out: str, protocol: str, omega: tuple, groups: int, settle=None) -> Study:
    params = load_param_file(default_config_path())
    robot, gait = robot_params_from(params), gait_params_from(params)
    mu = tuple(round(0.2 + 0.8 * i / max(groups - 1, 1), 6) for i in range(groups))
    grid = StudyGrid([Axis('mu_s', mu), Axis('omega_deg', omega)], robot, gait)
    max_cycles = 40 if protocol == 'steady' else None
    if protocol == 'rest' and settle is None:
        settle = 1
    return Study(grid, protocol, settle, max_cycles, out)


def run_once(study: Study, runner: Runner, batch: int) -> dict:
    with study.open_journal(resume=False) as journal:
        start_cpu = time.process_time()
        stats = study.run(runner, journal, progress=False, batch=batch)
        stats['client_cpu_s'] = time.process_time() - start_cpu
    study.write_results()
    return stats


def measure(mode: str, workers: int, spec: dict, batches, repeats: int, tmp: str) -> dict:
    """{batch: best of ``repeats`` runs of the study ``spec``} on one fresh pool or cluster."""
    cluster = Cluster(workers, tmp) if mode == 'dask' else None
    runner = Runner('scheduler', scheduler=cluster.address) if cluster else \
        Runner('pool', jobs=workers)
    out = {}
    try:
        # One warm-up run, so that every worker has compiled before the timed runs.
        warm = run_once(make_study(tempfile.mkdtemp(dir=tmp), **dict(spec, groups=2)), runner, 1)
        pids = [p.pid for p in cluster.workers] if cluster else \
            sorted(pid for _, pid in warm['processes'])
        idle, idle_workers = cluster.idle_rates() if cluster else (0.0, 0.0)
        for batch in batches:
            best = None
            for _ in range(repeats):
                study = make_study(tempfile.mkdtemp(dir=tmp), **spec)
                sched0 = cluster.scheduler_cpu() if cluster else 0.0
                workers0 = cpu_of(pids)
                stats = run_once(study, runner, batch)
                stats['scheduler_cpu_s'] = (cluster.scheduler_cpu() - sched0 -
                                            idle * stats['wall_s']) if cluster else 0.0
                stats['worker_cpu_s'] = cpu_of(pids) - workers0 - \
                    idle_workers * stats['wall_s']
                stats['cells'] = study.grid.num_cells
                stats['workers'] = workers
                if best is None or stats['wall_s'] < best['wall_s']:
                    best = stats
            out[batch] = best
        if cluster:
            out['noop_ms'] = noop_round_trip(runner, 400)
        return out
    finally:
        runner.close()
        if cluster:
            cluster.stop()


def noop_round_trip(runner: Runner, count: int) -> float:
    """Mean wall time per empty task (ms) through the same windowed submit loop."""
    window = 4 * runner.workers() + 4
    start = time.perf_counter()
    pending, submitted = set(), 0
    while submitted < count or pending:
        while submitted < count and len(pending) < window:
            pending.add(runner.executor.submit(_noop, submitted))
            submitted += 1
        done, pending = cf.wait(pending, return_when=cf.FIRST_COMPLETED)
    return (time.perf_counter() - start) / count * 1e3


HEADER = (f"{'mode':6} {'workers':>7} {'batch':>5} {'wall s':>7} {'cells/s':>8} "
          f"{'cells/s/core':>12} {'busy %':>6} {'cell CPU ms':>11} {'worker ovh CPU ms/task':>22} "
          f"{'sched CPU ms/task':>17} {'client CPU ms/cell':>18}")


def line(mode: str, s: dict, batch: int) -> str:
    """
    One row.

    ``busy``: task wall time / (wall x workers).  CPU columns: a cell's own simulation (thread
    CPU); per task, the worker processes' CPU beyond that and the scheduler's, each beyond its idle
    rate; per cell, the study process's CPU.
    """
    workers = s['workers']
    rate = s['cells'] / s['wall_s']
    busy = s['compute_s'] / (s['wall_s'] * workers)
    cell_cpu = sum(s['compute_cpu_s'].values())
    worker_overhead = (s['worker_cpu_s'] - cell_cpu) / s['tasks'] * 1e3
    return (f"{mode:6} {workers:7d} {batch:5d} {s['wall_s']:7.2f} {rate:8.1f} "
            f"{rate / workers:12.1f} {100 * busy:6.0f} {cell_cpu / s['cells'] * 1e3:11.2f} "
            f"{worker_overhead:22.2f} {s['scheduler_cpu_s'] / s['tasks'] * 1e3:17.2f} "
            f"{s['client_cpu_s'] / s['cells'] * 1e3:18.3f}")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--cells', type=int, default=400, help='cells of the steady study')
    parser.add_argument('--repeats', type=int, default=2)
    parser.add_argument('--batches', default='1,8,32',
                        help='cells per task to try on Dask (comma list)')
    args = parser.parse_args(argv)
    batches = [int(b) for b in args.batches.split(',')]
    print(f'load average at start: {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f}, '
          f'{os.cpu_count()} cores')
    tmp = tempfile.mkdtemp(prefix='bench_study_')
    groups = max(1, args.cells // 50)
    steady = {'protocol': 'steady', 'omega': tuple(float(w) for w in range(40, 2001, 40)),
              'groups': groups}
    print(f'\nsteady protocol, {groups * 50} cells (mu_s 0.2-1.0 x omega 40-2000 deg/s):')
    print(HEADER)
    results = {}
    for mode in ('pool', 'dask'):
        for workers in (1, 2):
            runs = measure(mode, workers, steady, [1] if mode == 'pool' else batches,
                           args.repeats, tmp)
            for batch in ([1] if mode == 'pool' else batches):
                results[(mode, workers, batch)] = runs[batch]
                print(line(mode, runs[batch], batch), flush=True)
            if mode == 'dask':
                results[('noop', workers)] = runs['noop_ms']

    def rate(key):
        s = results[key]
        return s['cells'] / s['wall_s']

    def busy(key):
        s = results[key]
        return s['compute_s'] / (s['wall_s'] * s['workers'])

    print()
    print('scaling efficiency, 2 workers vs 1 (rate_2 / 2 rate_1), and the utilisation '
          'ratio busy_2 / busy_1 (less sensitive to other load on the machine):')
    print(f"  pool:          {100 * rate(('pool', 2, 1)) / (2 * rate(('pool', 1, 1))):4.0f} %  "
          f"{100 * busy(('pool', 2, 1)) / busy(('pool', 1, 1)):4.0f} %")
    for batch in batches:
        print(f'  dask batch {batch:2d}: '
              f"{100 * rate(('dask', 2, batch)) / (2 * rate(('dask', 1, batch))):4.0f} %  "
              f"{100 * busy(('dask', 2, batch)) / busy(('dask', 1, batch)):4.0f} %")
    for batch in batches:
        print(f"Dask 1 worker, batch {batch:2d}, against the pool's 1 worker: "
              f"{100 * rate(('dask', 1, batch)) / rate(('pool', 1, 1)):.0f} % of its rate")
    print(f"empty-task round trip through the Dask scheduler: {results[('noop', 1)]:.2f} ms "
          f"(1 worker), {results[('noop', 2)]:.2f} ms (2 workers)")
    print(f'\nload average at end: {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f}')
    return 0


if __name__ == '__main__':
    sys.exit(main())

#!/usr/bin/env python3
"""Throughput of ``snake-study``: the embedded process pool and a Dask cluster (a real
``dask scheduler`` and ``dask worker`` processes on 127.0.0.1) with 1 and 2 workers.

    .venv/bin/python benchmarks/bench_study.py [--cells 400] [--repeats 2]

Prints, each measured in this one run (best of ``--repeats``):
- cells/s and cells/s/core for the pool and for Dask, 1 and 2 workers, and the scaling
  efficiency at 2 workers against 1 (rate_2 / (2 rate_1));
- Dask's overhead per task: worker-seconds not spent simulating, per task, and the
  round trip of an empty task; the CPU the scheduler and the study process spend per task;
- the efficiency of one worker on Dask against the pool for tasks of several sizes, and
  the task size at which the overhead falls under 5 %.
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

from snake_ros.params import default_config_path, gait_params_from, load_param_file, \
    robot_params_from  # noqa: E402
from snake_ros.study import Study  # noqa: E402
from snake_ros.study_exec import Runner  # noqa: E402
from snake_ros.study_grid import Axis, StudyGrid  # noqa: E402

DASK = os.path.join(os.path.dirname(sys.executable), "dask")


def _noop(x):
    return x


class Cluster:
    """``dask scheduler`` + N ``dask worker --nthreads 1`` on 127.0.0.1, free ports."""

    def __init__(self, workers: int, tmp: str):
        with socket.socket() as probe:
            probe.bind(("127.0.0.1", 0))
            port = probe.getsockname()[1]
        self.address = f"tcp://127.0.0.1:{port}"
        env = dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""))
        quiet = dict(stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env, cwd=tmp)
        self.scheduler = subprocess.Popen(
            [DASK, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard",
             "--dashboard-address", "127.0.0.1:0", "--no-show"], **quiet)
        self.workers = [subprocess.Popen(
            [DASK, "worker", self.address, "--host", "127.0.0.1", "--nthreads", "1",
             "--no-nanny", "--no-dashboard", "--dashboard-address", "127.0.0.1:0",
             "--memory-limit", "0", "--local-directory", os.path.join(tmp, f"w{i}")], **quiet)
            for i in range(workers)]
        from distributed import Client
        with Client(self.address, timeout="120s") as client:
            client.wait_for_workers(workers, timeout=120)

    def scheduler_cpu(self) -> float:
        import psutil
        times = psutil.Process(self.scheduler.pid).cpu_times()
        return times.user + times.system

    def stop(self) -> None:
        for proc in self.workers + [self.scheduler]:
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


def make_study(out: str, protocol: str, omega: tuple, groups: int, settle=None) -> Study:
    params = load_param_file(default_config_path())
    robot, gait = robot_params_from(params), gait_params_from(params)
    mu = tuple(round(0.2 + 0.8 * i / max(groups - 1, 1), 6) for i in range(groups))
    grid = StudyGrid([Axis("mu_s", mu), Axis("omega_deg", omega)], robot, gait)
    max_cycles = 40 if protocol == "steady" else None
    if protocol == "rest" and settle is None:
        settle = 1
    return Study(grid, protocol, settle, max_cycles, out)


def run_once(study: Study, runner: Runner) -> dict:
    with study.open_journal(resume=False) as journal:
        start_cpu = time.process_time()
        stats = study.run(runner, journal, progress=False)
        stats["client_cpu_s"] = time.process_time() - start_cpu
    study.write_results()
    return stats


def measure(mode: str, workers: int, spec: dict, repeats: int, tmp: str) -> dict:
    """Best of ``repeats`` runs of the study ``spec`` on a fresh pool or cluster."""
    cluster = Cluster(workers, tmp) if mode == "dask" else None
    runner = Runner("scheduler", scheduler=cluster.address) if cluster else \
        Runner("pool", jobs=workers)
    try:
        best = None
        # One warm-up run, so that every worker has compiled before the timed runs.
        run_once(make_study(tempfile.mkdtemp(dir=tmp), **dict(spec, groups=1)), runner)
        for _ in range(repeats):
            study = make_study(tempfile.mkdtemp(dir=tmp), **spec)
            sched0 = cluster.scheduler_cpu() if cluster else 0.0
            stats = run_once(study, runner)
            stats["scheduler_cpu_s"] = (cluster.scheduler_cpu() - sched0) if cluster else 0.0
            stats["cells"] = study.grid.num_cells
            if best is None or stats["wall_s"] < best["wall_s"]:
                best = stats
        if cluster:
            best["noop_ms"] = noop_round_trip(runner, 400)
        return best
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


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cells", type=int, default=400, help="cells of the steady study")
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args(argv)
    print(f"load average at start: {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f}, "
          f"{os.cpu_count()} cores")
    tmp = tempfile.mkdtemp(prefix="bench_study_")
    groups = max(1, args.cells // 50)
    steady = {"protocol": "steady", "omega": tuple(float(w) for w in range(40, 2001, 40)),
              "groups": groups}
    rates = {}
    print(f"\nsteady protocol, {groups * 50} cells (mu_s 0.2-1.0 x omega 40-2000 deg/s), "
          "one cell per task:")
    print(f"{'mode':8} {'workers':>7} {'wall s':>7} {'cells/s':>8} {'cells/s/core':>12} "
          f"{'ms/cell':>8} {'overhead ms/task':>16} {'sched CPU ms/task':>17} "
          f"{'client CPU ms/task':>18}")
    stats_by = {}
    for mode in ("pool", "dask"):
        for workers in (1, 2):
            s = measure(mode, workers, steady, args.repeats, tmp)
            stats_by[(mode, workers)] = s
            rate = s["cells"] / s["wall_s"]
            rates[(mode, workers)] = rate
            overhead = (s["wall_s"] * workers - s["compute_s"]) / s["tasks"] * 1e3
            print(f"{mode:8} {workers:7d} {s['wall_s']:7.2f} {rate:8.1f} {rate / workers:12.1f} "
                  f"{s['compute_s'] / s['cells'] * 1e3:8.2f} {overhead:16.2f} "
                  f"{s['scheduler_cpu_s'] / s['tasks'] * 1e3:17.2f} "
                  f"{s['client_cpu_s'] / s['tasks'] * 1e3:18.2f}")
    for mode in ("pool", "dask"):
        eff = rates[(mode, 2)] / (2 * rates[(mode, 1)])
        print(f"scaling efficiency {mode}, 2 workers vs 1: {100 * eff:.0f} %")
    print(f"Dask 1 worker vs pool 1 worker: {100 * rates[('dask', 1)] / rates[('pool', 1)]:.0f} %")
    print(f"empty-task round trip through the Dask scheduler: "
          f"{stats_by[('dask', 1)]['noop_ms']:.2f} ms (1 worker), "
          f"{stats_by[('dask', 2)]['noop_ms']:.2f} ms (2 workers)")

    print("\ntask size against Dask overhead (1 worker; rest protocol, one cell per task):")
    print(f"{'task':28} {'ms/task':>8} {'pool cells/s':>12} {'dask cells/s':>12} "
          f"{'dask/pool':>9}")
    sizes = [("rest, omega 2000-3000 deg/s", {"protocol": "rest", "settle": 0,
                                              "omega": tuple(float(w) for w in
                                                             range(2000, 3000, 10))}),
             ("rest, omega 200-400 deg/s", {"protocol": "rest", "settle": 1,
                                            "omega": tuple(float(w) for w in
                                                           range(200, 400, 4))}),
             ("rest x5, omega 20-40 deg/s", {"protocol": "rest", "settle": 4,
                                             "omega": tuple(20.0 + 0.5 * i
                                                            for i in range(40))})]
    for label, spec in sizes:
        spec = dict(spec, groups=2)
        pool = measure("pool", 1, spec, args.repeats, tmp)
        dask = measure("dask", 1, spec, args.repeats, tmp)
        per_task = pool["compute_s"] / pool["tasks"] * 1e3
        ratio = (dask["cells"] / dask["wall_s"]) / (pool["cells"] / pool["wall_s"])
        print(f"{label:28} {per_task:8.2f} {pool['cells'] / pool['wall_s']:12.1f} "
              f"{dask['cells'] / dask['wall_s']:12.1f} {100 * ratio:8.0f}%")
    print(f"\nload average at end: {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

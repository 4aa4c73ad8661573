"""``study``: parameter studies over any grid of robot, gait and ground parameters.

    study --grid mu_s=0.2:1.0:5 --grid winding_angle_deg=10,20,30,40 \
          --grid omega_deg=20:3000:150 --protocol steady --out DIR
          [--study FILE.yaml] [--params FILE.yaml] [--resume] [--no-progress]
          [--jobs N | --local-cluster N | --scheduler tcp://HOST:PORT] [--batch K]

Writes, in DIR:
- ``study.csv``: one row per cell, the grid values, then the sweep's measures
  (mu_s, mu_k, omega_deg_s, omega_rad_s, celerity_m_s, v1x_m_s, slip_percent,
  com_speed_m_s, protocol, cycles, converged), in grid order;
- ``separation.csv``: one row per group of non-ω values: ω_sep and the speeds there;
- ``best.csv``: for each μ_s (and μ_k/μ_s), the group with the highest CoM speed at
  separation;
- ``journal.csv`` (cells in the order they finished, appended and flushed as each task
  ends) and ``study.json`` (what the study is), which ``--resume`` reads.

Cells run on a local process pool (default), a Dask LocalCluster (``--local-cluster N``)
or an existing Dask cluster (``--scheduler``), through one code path; a cell's measures
are the same bits in every mode.  No rclpy.
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import json
import os
import signal
import sys
import time
from dataclasses import asdict

import numpy as np

from . import study_results
from .output import OutputError, atomic_open, check_output_dir
from ..model.params import gait_params_from, load_param_file, robot_params_from
from ..model.protocols import DEFAULT_MAX_CYCLES, DEFAULT_SETTLE, PROTOCOLS
from .study_exec import Runner, Task, Unit, validate_protocol
from .reporting import progress_bar
from .sweep_grid import DEFAULT_PROTOCOL
from .sweep_report import SWEEP_COLUMNS
from .study_grid import (DEFAULT_OMEGA_DEG, OMEGA_AXIS, Axis, StudyGrid, format_value,
                         parse_spec)

JOURNAL = "journal.csv"
MANIFEST = "study.json"
STUDY_KEYS = ("grid", "protocol", "settle_cycles", "max_cycles", "params")
_FLOATS = 6            # omega_deg_s ... com_speed_m_s: the float measures of a cell


class StopRequest:
    """Set by the SIGINT/SIGTERM handlers of ``main``; the study loop polls it."""

    def __init__(self):
        self.signal = None

    @property
    def requested(self) -> bool:
        return self.signal is not None


class StudyStopped(Exception):
    """The study stopped on a signal; ``done`` of ``total`` cells are in the journal."""

    def __init__(self, signum: int, done: int, total: int):
        super().__init__(signum, done, total)
        self.signum, self.done, self.total = signum, done, total


class Study:
    """One study: its grid, protocol, output directory and the cells done so far."""

    def __init__(self, grid: StudyGrid, protocol: str, settle_cycles: int | None,
                 max_cycles: int | None, out_dir: str):
        validate_protocol(protocol, grid.omega_deg, settle_cycles, max_cycles)
        self.grid = grid
        self.protocol = protocol
        self.settle_cycles = settle_cycles
        self.max_cycles = max_cycles
        self.out_dir = out_dir
        self.columns = grid.names + [c for c in SWEEP_COLUMNS if c not in grid.names]
        n = grid.num_cells
        self.floats = np.full((n, _FLOATS), np.nan)
        self.cycles = np.zeros(n, dtype=np.int64)
        self.converged = np.zeros(n, dtype=bool)
        self.done = np.zeros(n, dtype=bool)
        self.lines: dict[int, str] = {}
        self.manifest = {
            "format": 1, "protocol": protocol, "settle_cycles": settle_cycles,
            "max_cycles": max_cycles, "axes": grid.describe(),
            "robot": asdict(grid.base_robot), "gait": asdict(grid.base_gait),
            "columns": self.columns}

    # ------------------------------------------------------------------ journal
    @property
    def journal_path(self) -> str:
        return os.path.join(self.out_dir, JOURNAL)

    def _header(self) -> str:
        return ",".join(["cell"] + self.columns) + "\n"

    def row(self, cell: int, measures: tuple) -> str:
        """The study.csv line of one cell: grid values (as written), then its measures
        (floats as ``repr``, which reads back as the same bits)."""
        group, omega_deg = self.grid.cell(cell)
        values = dict(group.values)
        values[OMEGA_AXIS] = omega_deg
        w_deg, w_rad, celerity, v1x, slip, com, cycles, converged = measures
        named = {"mu_s": group.robot.mu_s, "mu_k": group.robot.mu_k}
        fields = [format_value(values[name]) for name in self.grid.names]
        for column in self.columns[len(self.grid.names):]:
            if column in named:
                fields.append(format_value(named[column]))
            elif column == "protocol":
                fields.append(self.protocol)
            elif column == "cycles":
                fields.append(str(int(cycles)))
            elif column == "converged":
                fields.append("true" if converged else "false")
            else:
                value = {"omega_deg_s": w_deg, "omega_rad_s": w_rad, "celerity_m_s": celerity,
                         "v1x_m_s": v1x, "slip_percent": slip, "com_speed_m_s": com}[column]
                fields.append(repr(float(value)))
        return ",".join(fields) + "\n"

    def record(self, cell: int, measures: tuple, line: str | None = None) -> None:
        self.floats[cell] = measures[:_FLOATS]
        self.cycles[cell] = measures[6]
        self.converged[cell] = measures[7]
        self.done[cell] = True
        self.lines[cell] = line if line is not None else self.row(cell, measures)

    def open_journal(self, resume: bool):
        """Start (or, with ``resume``, reload and compact) the journal; return it open for
        appending.  Raises ValueError when ``resume`` is not given but DIR holds a study,
        or when ``resume`` finds a different study there."""
        manifest_path = os.path.join(self.out_dir, MANIFEST)
        existing = self._journal_lines()
        if existing and not resume:
            raise ValueError(f"--out {self.out_dir!r} already holds a study ({len(existing)} "
                             f"cells in {JOURNAL}): add --resume to finish it, or choose "
                             "another --out")
        if resume and os.path.exists(manifest_path):
            with open(manifest_path, encoding="utf-8") as stream:
                try:
                    old = json.load(stream)
                except json.JSONDecodeError:
                    old = None
            new = json.loads(json.dumps(self.manifest))
            if old != new:
                what = [k for k in new if not isinstance(old, dict) or old.get(k) != new[k]]
                raise ValueError(f"--resume: {manifest_path} describes a different study "
                                 f"({', '.join(what) or 'unreadable'} differ): use the same "
                                 "grid, protocol and parameters, or another --out")
            for line in existing:
                self._load_line(line)
        with atomic_open(manifest_path, "w", encoding="utf-8") as stream:
            json.dump(self.manifest, stream, indent=1)
        # Compact: only whole, valid rows, in one pass, so a torn last line is dropped.
        with atomic_open(self.journal_path, "w", encoding="utf-8") as stream:
            stream.write(self._header())
            for cell in sorted(self.lines):
                stream.write(f"{cell},{self.lines[cell]}")
        return open(self.journal_path, "a", encoding="utf-8")

    def _journal_lines(self) -> list[str]:
        if not os.path.exists(self.journal_path):
            return []
        with open(self.journal_path, encoding="utf-8") as stream:
            lines = stream.readlines()
        return lines[1:] if lines and lines[0] == self._header() else []

    def _load_line(self, line: str) -> None:
        if not line.endswith("\n"):
            return                               # torn by a kill mid-write: rerun it
        fields = line[:-1].split(",")
        if len(fields) != len(self.columns) + 1:
            return
        try:
            cell = int(fields[0])
            if not 0 <= cell < self.grid.num_cells or self.done[cell]:
                return
            by_name = dict(zip(self.columns, fields[1:]))
            measures = tuple(float(by_name[c]) for c in
                             ("omega_deg_s", "omega_rad_s", "celerity_m_s", "v1x_m_s",
                              "slip_percent", "com_speed_m_s")) + \
                (int(by_name["cycles"]), by_name["converged"] == "true")
        except (ValueError, KeyError):
            return
        text = line.split(",", 1)[1]
        if text != self.row(cell, measures):     # grid values must match this cell
            return
        self.record(cell, measures, text)

    # -------------------------------------------------------------------- tasks
    def pending(self, seed: int = 0) -> np.ndarray:
        """What is left to run, in a fixed shuffled order (so that the rate of finished
        cells, hence the ETA, is unbiased while long and short cells mix): cell indices,
        or group indices for the ramp protocol."""
        if self.protocol == "ramp":
            n = len(self.grid.omega_deg)
            units = np.flatnonzero(~self.done.reshape(-1, n).all(axis=1))
        else:
            units = np.flatnonzero(~self.done)
        return units[np.random.default_rng(seed).permutation(units.size)]

    def unit(self, index: int) -> Unit:
        """One cell, or one group (a whole μ-ramp) for the ramp protocol."""
        grid = self.grid
        if self.protocol == "ramp":
            group = grid.groups[int(index)]
            return Unit(tuple(grid.group_cells(group.index)), group.robot, group.gait,
                        tuple(grid.omega_deg))
        group, omega_deg = grid.cell(int(index))
        return Unit((int(index),), group.robot, group.gait, (omega_deg,))

    def task(self, indices) -> Task:
        """A task of the units ``indices`` (see ``pending``)."""
        return Task(tuple(self.unit(i) for i in indices), self.protocol, self.settle_cycles,
                    self.max_cycles if self.protocol == "steady" else None)

    def run(self, runner: Runner, journal, stop: StopRequest | None = None,
            progress: bool = True, batch: int = 1) -> dict:
        """Run every pending unit on ``runner``, ``batch`` units per task, appending each
        result to ``journal``.

        Returns statistics (wall time, warm-ups, worker processes).  Raises StudyStopped
        when ``stop`` is requested (finished results are kept), RuntimeError naming the
        cell when a task fails.
        """
        stop = stop or StopRequest()
        pending = self.pending()
        if isinstance(batch, bool) or not isinstance(batch, int) or batch < 1:
            raise ValueError(f"batch = {batch!r} is not allowed: must be an integer >= 1")
        num_tasks = -(-len(pending) // batch)
        total = self.grid.num_cells
        start = time.perf_counter()
        warm_ups = {}
        pids = {}
        compute = 0.0
        compute_cpu = {}
        in_flight: dict[cf.Future, Task] = {}
        runner.wait_for_workers()
        window = 4 * runner.workers() + 4
        next_task = 0
        bar = None
        last_window_check = time.monotonic()

        def collect(future, task):
            nonlocal compute
            try:
                result = future.result()
            except Exception as error:  # a task's own error, or Dask giving up on it
                values = self._describe_cell(task.cells[0])
                raise RuntimeError(f"cell {task.cells[0]} ({values}) failed: "
                                   f"{type(error).__name__}: {error}") from error
            for cell, measures in zip(result.cells, result.measures):
                self.record(cell, measures)
                journal.write(f"{cell},{self.lines[cell]}")
            journal.flush()
            key = (result.host, result.pid)
            pids[key] = pids.get(key, 0) + len(result.cells)
            if result.warm_up_s > 0:
                warm_ups[key] = result.warm_up_s
            compute += result.compute_s
            compute_cpu[key] = compute_cpu.get(key, 0.0) + result.compute_cpu_s
            if bar is not None:
                bar.update(len(result.cells))

        try:
            while next_task < num_tasks or in_flight:
                if stop.requested:
                    break
                while next_task < num_tasks and len(in_flight) < window:
                    task = self.task(pending[next_task * batch:(next_task + 1) * batch])
                    in_flight[runner.submit(task)] = task
                    next_task += 1
                if bar is None:
                    bar = progress_bar(total, "study", "cell", progress,
                                       initial=int(self.done.sum()), smoothing=0.05)
                finished, _ = cf.wait(list(in_flight), timeout=0.25,
                                      return_when=cf.FIRST_COMPLETED)
                for future in finished:
                    collect(future, in_flight.pop(future))
                if time.monotonic() - last_window_check > 2.0:   # workers may come and go
                    window = 4 * runner.workers() + 4
                    last_window_check = time.monotonic()
            if stop.requested:
                runner.close(cancel=True)
                for future, task in list(in_flight.items()):
                    if future.done() and not future.cancelled() and future.exception() is None:
                        collect(future, task)
                raise StudyStopped(stop.signal, int(self.done.sum()), total)
        finally:
            if bar is not None:
                bar.close()
        return {"wall_s": time.perf_counter() - start, "warm_ups": warm_ups,
                "processes": pids, "compute_s": compute, "compute_cpu_s": compute_cpu,
                "tasks": num_tasks}

    def write_results(self) -> dict:
        """study.csv, separation.csv and best.csv (each atomically); returns the tables."""
        return study_results.write_results(self)

    def _describe_cell(self, cell: int) -> str:
        group, omega_deg = self.grid.cell(cell)
        values = dict(group.values)
        values[OMEGA_AXIS] = omega_deg
        return ", ".join(f"{k} = {format_value(v)}" for k, v in values.items())

# ----------------------------------------------------------------------- the CLI


def load_study_file(path: str) -> dict:
    """The settings of a study file (YAML mapping with keys of STUDY_KEYS)."""
    from ..model.params import read_yaml
    document = read_yaml(path, "--study")
    if not isinstance(document, dict):
        raise ValueError(f"--study {path!r} must be a mapping with keys {', '.join(STUDY_KEYS)}")
    unknown = sorted(set(document) - set(STUDY_KEYS))
    if unknown:
        raise ValueError(f"--study {path!r}: key {unknown[0]!r} is not allowed: use "
                         f"{', '.join(STUDY_KEYS)}")
    grid = document.get("grid") or {}
    if not isinstance(grid, dict):
        raise ValueError(f"--study {path!r}: grid must map parameter names to "
                         "start:stop:count or lists")
    if document.get("params") is not None:
        document["params"] = os.path.join(os.path.dirname(os.path.abspath(path)),
                                          str(document["params"]))
    document["grid"] = grid
    return document


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="study", description="Parameter study of the snake model over any grid of "
        "robot, gait and ground parameters, on a local process pool or a Dask cluster.")
    parser.add_argument("--grid", action="append", default=[], metavar="NAME=SPEC",
                        help="a grid axis: NAME is mu_s, mu_k_ratio, omega_deg (deg/s), "
                        "winding_angle_deg, or a robot or gait parameter (SI units, e.g. "
                        "num_modules, module_mass, wave_number); SPEC is start:stop:count "
                        "(inclusive) or a comma list. Repeat for each axis. Default ω: "
                        f"{DEFAULT_OMEGA_DEG}")
    parser.add_argument("--study", default=None, metavar="FILE.yaml",
                        help=f"study file with keys {', '.join(STUDY_KEYS)}; command-line "
                        "options override it")
    parser.add_argument("--protocol", default=None,
                        help=f"measurement protocol: {', '.join(PROTOCOLS)} "
                        f"(default {DEFAULT_PROTOCOL})")
    parser.add_argument("--settle-cycles", type=int, default=None,
                        help="cycles before the measured one (default: the protocol's)")
    parser.add_argument("--max-cycles", type=int, default=None,
                        help="steady protocol: most cycles per cell before it is flagged "
                        "unconverged")
    parser.add_argument("--params", default=None, metavar="FILE.yaml",
                        help="ROS 2 parameter file for the base robot and gait (default: the "
                        "package's config/snake.yaml)")
    parser.add_argument("--out", default="study_out", help="output directory (default "
                        "study_out)")
    parser.add_argument("--resume", action="store_true",
                        help="finish the study in --out: run only the cells its journal lacks")
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--jobs", type=int, default=None,
                       help="local process pool size (default: all cores)")
    where.add_argument("--local-cluster", type=int, default=None, metavar="N",
                       help="run on a Dask LocalCluster of N single-threaded worker processes")
    where.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT",
                       help="run on the Dask cluster of this scheduler (started with "
                       "`dask scheduler`; workers with `dask worker ADDRESS --nthreads 1`)")
    parser.add_argument("--batch", type=int, default=1, metavar="K",
                        help="units of work per task: K cells (K mu-ramps for the ramp "
                        "protocol) per task, to spread Dask's per-task overhead on short "
                        "cells (default 1); results do not depend on it")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    return parser


def prepare(args) -> Study:
    """A validated Study from the parsed options (ValueError on any bad input)."""
    settings = load_study_file(args.study) if args.study else {"grid": {}}
    axes = {}
    for name, spec in settings["grid"].items():
        axes[str(name)] = spec
    for item in args.grid:
        if "=" not in item:
            raise ValueError(f"--grid {item!r} is not NAME=SPEC (e.g. mu_s=0.2:1.0:5)")
        name, spec = item.split("=", 1)
        axes.pop(name.strip(), None)
        axes[name.strip()] = spec.strip()
    protocol = args.protocol or settings.get("protocol") or DEFAULT_PROTOCOL
    settle = args.settle_cycles if args.settle_cycles is not None else \
        settings.get("settle_cycles")
    max_cycles = args.max_cycles if args.max_cycles is not None else settings.get("max_cycles")
    if protocol in PROTOCOLS:
        if settle is None:
            settle = DEFAULT_SETTLE.get(protocol)
        if max_cycles is None and protocol == "steady":
            max_cycles = DEFAULT_MAX_CYCLES
    from ..model.params import default_config_path
    params = load_param_file(args.params or settings.get("params") or default_config_path())
    robot, gait = robot_params_from(params), gait_params_from(params)
    from .study_grid import check_axis_name
    parsed = []
    for name, spec in axes.items():
        check_axis_name(name)
        parsed.append(Axis(name, parse_spec(name, spec)))
    grid = StudyGrid(parsed, robot, gait)
    validate_protocol(protocol, grid.omega_deg, settle, max_cycles)
    if args.batch < 1:
        raise ValueError(f"--batch = {args.batch} is not allowed: must be >= 1")
    if args.jobs is not None and args.jobs < 1:
        raise ValueError(f"--jobs = {args.jobs} is not allowed: must be >= 1")
    if args.local_cluster is not None and args.local_cluster < 1:
        raise ValueError(f"--local-cluster = {args.local_cluster} is not allowed: must be >= 1")
    if args.scheduler is not None and not args.scheduler.startswith(("tcp://", "tls://")):
        raise ValueError(f"--scheduler = {args.scheduler!r} is not allowed: give "
                         "tcp://HOST:PORT")
    out = check_output_dir(args.out)
    return Study(grid, protocol, settle, max_cycles, out)


def _runner(args) -> Runner:
    if args.scheduler:
        return Runner("scheduler", scheduler=args.scheduler)
    if args.local_cluster:
        return Runner("local-cluster", jobs=args.local_cluster)
    return Runner("pool", jobs=args.jobs or os.cpu_count() or 1)



def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        study = prepare(args)
    except (ValueError, OutputError) as error:
        parser.error(str(error))
    stop = StopRequest()

    def request_stop(signum, frame):
        if stop.requested:               # a second Ctrl-C: stop now, the journal is whole
            raise KeyboardInterrupt
        stop.signal = signum
    previous = {s: signal.signal(s, request_stop) for s in (signal.SIGINT, signal.SIGTERM)}
    runner = None
    try:
        try:
            journal = study.open_journal(args.resume)
        except ValueError as error:
            parser.error(str(error))
        with journal:
            done_before = int(study.done.sum())
            if done_before:
                print(f"study: resuming, {done_before} of {study.grid.num_cells} cells already "
                      "done", flush=True)
            try:
                runner = _runner(args)
                runner.wait_for_workers()
            except (OSError, TimeoutError) as error:
                where = args.scheduler or "the local cluster"
                print(f"study: {where}: cannot run tasks there: {type(error).__name__}: "
                      f"{str(error).splitlines()[0] if str(error) else ''}", file=sys.stderr)
                return 1
            try:
                stats = study.run(runner, journal, stop, progress=not args.no_progress,
                                  batch=args.batch)
            except StudyStopped as stopped:
                runner = None    # run() closed it
                name = signal.Signals(stopped.signum).name
                print(f"study: stopped by {name}: {stopped.done} of {stopped.total} cells done "
                      f"(kept in {study.journal_path}); run again with --resume to finish",
                      flush=True)
                return 128 + stopped.signum
            except RuntimeError as error:
                print(f"study: {error}", file=sys.stderr)
                return 1
            except KeyboardInterrupt:    # a second Ctrl-C: stop at once, the journal is whole
                print(f"study: stopped at once: {int(study.done.sum())} of "
                      f"{study.grid.num_cells} cells done (kept in {study.journal_path}); "
                      "run again with --resume to finish", flush=True)
                return 128 + signal.SIGINT
        tables = study.write_results()
        for line in study_results.run_summary(study, stats, runner) + \
                study_results.best_lines(study, tables):
            print(line)
        print(f"wrote {study.grid.num_cells} cells to {os.path.join(study.out_dir, 'study.csv')}, "
              "separation.csv, best.csv")
        return 0
    finally:
        if runner is not None:
            runner.close(cancel=True)
        for s, handler in previous.items():
            signal.signal(s, handler)


if __name__ == "__main__":
    sys.exit(main())

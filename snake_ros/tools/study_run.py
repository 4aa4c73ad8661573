"""
One study in memory and on disk: its cells, their journal, and the loop that runs them.

``Study`` holds the grid, the protocol and the measures of every cell done so far; its
journal (``journal.csv``, appended and flushed as each task ends, with ``study.json``
saying what the study is) lets ``--resume`` finish an interrupted study; ``run`` hands
the pending cells to a ``study_exec.Runner`` and collects the results.  ``StopRequest``
is how the CLI's signal handlers ask it to stop.  No rclpy.
"""

from __future__ import annotations

import concurrent.futures as cf
from dataclasses import asdict
import json
import os
import time

import numpy as np

from . import study_results, study_search
from .output import atomic_open
from .reporting import progress_bar
from .study_exec import Runner, Task, Unit, validate_protocol
from .study_grid import format_value, OMEGA_AXIS, StudyGrid
from .sweep_report import SWEEP_COLUMNS

JOURNAL = 'journal.csv'
MANIFEST = 'study.json'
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
                 max_cycles: int | None, out_dir: str | None, label: str = 'study',
                 find: str | None = None):
        validate_protocol(protocol, grid.omega_deg, settle_cycles, max_cycles)
        self.grid = grid
        self.protocol = protocol
        self.settle_cycles = settle_cycles
        self.max_cycles = max_cycles
        self.out_dir = out_dir
        self.label = label            # the progress bar's, e.g. 'sweep (ramp)'
        if find is not None and find not in study_search.FINDS:
            raise ValueError(f'--find = {find!r} is not allowed: use '
                             f"{', '.join(study_search.FINDS)}")
        self.find = find              # None: every cell; 'separation': the search
        self.columns = grid.names + [c for c in SWEEP_COLUMNS if c not in grid.names]
        n = grid.num_cells
        self.floats = np.full((n, _FLOATS), np.nan)
        self.cycles = np.zeros(n, dtype=np.int64)
        self.converged = np.zeros(n, dtype=bool)
        self.done = np.zeros(n, dtype=bool)
        self.lines: dict[int, str] = {}
        self._loaded = False          # load_journal has run
        self.manifest = {
            'format': 1, 'protocol': protocol, 'settle_cycles': settle_cycles,
            'max_cycles': max_cycles, 'axes': grid.describe(),
            'robot': asdict(grid.base_robot), 'gait': asdict(grid.base_gait),
            'columns': self.columns}
        if grid.mu_k_ratio is not None:
            self.manifest['mu_k_ratio'] = grid.mu_k_ratio
        if find is not None:
            self.manifest['find'] = find

    # ------------------------------------------------------------------ journal
    @property
    def journal_path(self) -> str:
        return os.path.join(self.out_dir, JOURNAL)

    def _header(self) -> str:
        return ','.join(['cell'] + self.columns) + '\n'

    def row(self, cell: int, measures: tuple) -> str:
        """
        Write the study.csv line of one cell.

        The grid values (as written), then its measures (floats as ``repr``, which reads
        back as the same bits).
        """
        group, omega_deg = self.grid.cell(cell)
        values = dict(group.values)
        values[OMEGA_AXIS] = omega_deg
        w_deg, w_rad, celerity, v1x, slip, com, cycles, converged = measures
        named = {'mu_s': group.robot.mu_s, 'mu_k': group.robot.mu_k}
        fields = [format_value(values[name]) for name in self.grid.names]
        for column in self.columns[len(self.grid.names):]:
            if column in named:
                fields.append(format_value(named[column]))
            elif column == 'protocol':
                fields.append(self.protocol)
            elif column == 'cycles':
                fields.append(str(int(cycles)))
            elif column == 'converged':
                fields.append('true' if converged else 'false')
            else:
                value = {'omega_deg_s': w_deg, 'omega_rad_s': w_rad, 'celerity_m_s': celerity,
                         'v1x_m_s': v1x, 'slip_percent': slip, 'com_speed_m_s': com}[column]
                fields.append(repr(float(value)))
        return ','.join(fields) + '\n'

    def record(self, cell: int, measures: tuple, line: str | None = None) -> None:
        self.floats[cell] = measures[:_FLOATS]
        self.cycles[cell] = measures[6]
        self.converged[cell] = measures[7]
        self.done[cell] = True
        self.lines[cell] = line if line is not None else self.row(cell, measures)

    def load_journal(self, resume: bool = True) -> None:
        """
        Check DIR and, with ``resume``, load the cells its journal holds (once).

        Raises ValueError when ``resume`` is not given but DIR holds a study, or when
        ``resume`` finds a different study there.
        """
        if self._loaded:
            return
        manifest_path = os.path.join(self.out_dir, MANIFEST)
        existing = self._journal_lines()
        if existing and not resume:
            raise ValueError(f'--out {self.out_dir!r} already holds a study ({len(existing)} '
                             f'cells in {JOURNAL}): add --resume to finish it, or choose '
                             'another --out')
        if resume and os.path.exists(manifest_path):
            with open(manifest_path, encoding='utf-8') as stream:
                try:
                    old = json.load(stream)
                except json.JSONDecodeError:
                    old = None
            new = json.loads(json.dumps(self.manifest))
            if old != new:
                what = [k for k in new if not isinstance(old, dict) or old.get(k) != new[k]]
                raise ValueError(f'--resume: {manifest_path} describes a different study '
                                 f"({', '.join(what) or 'unreadable'} differ): use the same "
                                 'grid, protocol and parameters, or another --out')
            for line in existing:
                self._load_line(line)
        self._loaded = True

    def open_journal(self, resume: bool):
        """
        Start (or, with ``resume``, reload and compact) the journal.

        Returns it open for appending.  Raises ValueError as ``load_journal``.
        """
        self.load_journal(resume)
        manifest_path = os.path.join(self.out_dir, MANIFEST)
        with atomic_open(manifest_path, 'w', encoding='utf-8') as stream:
            json.dump(self.manifest, stream, indent=1)
        # Compact: only whole, valid rows, in one pass, so a torn last line is dropped.
        with atomic_open(self.journal_path, 'w', encoding='utf-8') as stream:
            stream.write(self._header())
            for cell in sorted(self.lines):
                stream.write(f'{cell},{self.lines[cell]}')
        return open(self.journal_path, 'a', encoding='utf-8')

    def _journal_lines(self) -> list[str]:
        if not os.path.exists(self.journal_path):
            return []
        with open(self.journal_path, encoding='utf-8') as stream:
            lines = stream.readlines()
        return lines[1:] if lines and lines[0] == self._header() else []

    def _load_line(self, line: str) -> None:
        if not line.endswith('\n'):
            return                               # torn by a kill mid-write: rerun it
        fields = line[:-1].split(',')
        if len(fields) != len(self.columns) + 1:
            return
        try:
            cell = int(fields[0])
            if not 0 <= cell < self.grid.num_cells or self.done[cell]:
                return
            by_name = dict(zip(self.columns, fields[1:]))
            measures = tuple(float(by_name[c]) for c in
                             ('omega_deg_s', 'omega_rad_s', 'celerity_m_s', 'v1x_m_s',
                              'slip_percent', 'com_speed_m_s')) + \
                (int(by_name['cycles']), by_name['converged'] == 'true')
        except (ValueError, KeyError):
            return
        text = line.split(',', 1)[1]
        if text != self.row(cell, measures):     # grid values must match this cell
            return
        self.record(cell, measures, text)

    # -------------------------------------------------------------------- tasks
    def pending(self, seed: int = 0) -> np.ndarray:
        """
        List what is left to run: cell indices, or group indices for the ramp protocol.

        They come in a fixed shuffled order, so that the rate of finished cells, hence
        the ETA, is unbiased while long and short cells mix.
        """
        if self.protocol == 'ramp':
            n = len(self.grid.omega_deg)
            units = np.flatnonzero(~self.done.reshape(-1, n).all(axis=1))
        else:
            units = np.flatnonzero(~self.done)
        return units[np.random.default_rng(seed).permutation(units.size)]

    def unit(self, index: int) -> Unit:
        """One cell, or one group (a whole μ-ramp) for the ramp protocol."""
        grid = self.grid
        if self.protocol == 'ramp':
            group = grid.groups[int(index)]
            return Unit(tuple(grid.group_cells(group.index)), group.robot, group.gait,
                        tuple(grid.omega_deg))
        group, omega_deg = grid.cell(int(index))
        return Unit((int(index),), group.robot, group.gait, (omega_deg,))

    def task(self, indices) -> Task:
        """Make a task of the units ``indices`` (see ``pending``)."""
        return Task(tuple(self.unit(i) for i in indices), self.protocol, self.settle_cycles,
                    self.max_cycles if self.protocol == 'steady' else None, self.find)

    def remove_journal(self) -> None:
        """Remove journal.csv and study.json (the sweep's, once its results are written)."""
        for name in (JOURNAL, MANIFEST):
            path = os.path.join(self.out_dir, name)
            if os.path.exists(path):
                os.unlink(path)

    # ------------------------------------------------------------------ search
    def group_slips(self, group: int) -> dict:
        """{grid index of ω: slip (%)} of the cells of ``group`` done so far."""
        cells = self.grid.group_cells(group)
        done = np.flatnonzero(self.done[cells.start:cells.stop])
        return {int(i): float(self.floats[cells.start + i, 4]) for i in done}

    def search_units(self, group: int) -> list[int]:
        """Return the units (cells, or the group for ramp) a search of ``group`` needs next."""
        n = len(self.grid.omega_deg)
        slips = self.group_slips(group)
        if self.protocol == 'ramp':
            return [] if study_search.ramp_finished(slips, n) else [group]
        start = self.grid.group_cells(group).start
        return [start + i for i in study_search.next_indices(slips, n)]

    def searched_groups(self) -> list:
        """Return the groups whose search has finished (all of them once ``run`` returns)."""
        return [g for g in self.grid.groups if not self.search_units(g.index)]

    def non_monotone_groups(self) -> list:
        """Return the searched groups whose slip is back at the plateau above the crossing."""
        return [g for g in self.grid.groups
                if study_search.non_monotone(self.group_slips(g.index))]

    # --------------------------------------------------------------------- run
    def run(self, runner: Runner, journal, stop: StopRequest | None = None,
            progress: bool = True, batch: int = 1) -> dict:
        """
        Run every pending unit on ``runner``, ``batch`` units per task.

        Each result is appended to ``journal`` (None: kept in memory only).  With
        ``find`` the pending units are those the search of each group asks for, a round
        at a time per group (see ``study_search``).

        Returns statistics (wall time, warm-ups, worker processes).  Raises StudyStopped
        when ``stop`` is requested (finished results are kept), RuntimeError naming the
        cell when a task fails.
        """
        stop = stop or StopRequest()
        if isinstance(batch, bool) or not isinstance(batch, int) or batch < 1:
            raise ValueError(f'batch = {batch!r} is not allowed: must be an integer >= 1')
        if self.find is None:
            queue = [int(u) for u in self.pending()]
        else:
            queue = [u for g in self.grid.groups for u in self.search_units(g.index)]
        queued = set(queue)
        num_tasks = 0
        total = self.grid.num_cells if self.find is None else None
        start = time.perf_counter()
        warm_ups = {}
        pids = {}
        compute = 0.0
        compute_cpu = {}
        in_flight: dict[cf.Future, Task] = {}
        runner.wait_for_workers()
        window = runner.window()
        bar = progress_bar(total, self.label, 'cell', progress, initial=int(self.done.sum()),
                           smoothing=0.05)
        last_window_check = time.monotonic()
        n = len(self.grid.omega_deg)

        def collect(future, task):
            nonlocal compute
            try:
                result = future.result()
            except Exception as error:  # a task's own error, or Dask giving up on it
                values = self._describe_cell(task.cells[0])
                raise RuntimeError(f'cell {task.cells[0]} ({values}) failed: '
                                   f'{type(error).__name__}: {error}') from error
            for cell, measures in zip(result.cells, result.measures):
                self.record(cell, measures)
                if journal is not None:
                    journal.write(f'{cell},{self.lines[cell]}')
            if journal is not None:
                journal.flush()
            key = (result.host, result.pid)
            pids[key] = pids.get(key, 0) + len(result.cells)
            if result.warm_up_s > 0:
                warm_ups[key] = result.warm_up_s
            compute += result.compute_s
            compute_cpu[key] = compute_cpu.get(key, 0.0) + result.compute_cpu_s
            bar.update(len(result.cells))
            if self.find is not None:
                for unit in task.units:
                    queued.discard(unit.cells[0] if self.protocol != 'ramp'
                                   else unit.cells[0] // n)
                for group in sorted({c // n for c in task.cells}):
                    for u in self.search_units(group):
                        if u not in queued:
                            queued.add(u)
                            queue.append(u)

        try:
            while queue or in_flight:
                if stop.requested:
                    break
                while queue and len(in_flight) < window and not stop.requested:
                    task = self.task(queue[:batch])
                    del queue[:batch]
                    in_flight[runner.submit(task)] = task
                    num_tasks += 1
                finished, _ = cf.wait(list(in_flight), timeout=0.25,
                                      return_when=cf.FIRST_COMPLETED)
                for future in finished:
                    collect(future, in_flight.pop(future))
                if time.monotonic() - last_window_check > 2.0:   # workers may come and go
                    window = runner.window()
                    last_window_check = time.monotonic()
            if stop.requested:
                runner.close(cancel=True)
                for future, task in list(in_flight.items()):
                    if future.done() and not future.cancelled() and future.exception() is None:
                        collect(future, task)
                raise StudyStopped(stop.signal, int(self.done.sum()), self.grid.num_cells)
        finally:
            bar.close()
        return {'wall_s': time.perf_counter() - start, 'warm_ups': warm_ups,
                'processes': pids, 'compute_s': compute, 'compute_cpu_s': compute_cpu,
                'tasks': num_tasks}

    def write_results(self) -> dict:
        """study.csv, separation.csv and best.csv (each atomically); returns the tables."""
        return study_results.write_results(self)

    def _describe_cell(self, cell: int) -> str:
        group, omega_deg = self.grid.cell(cell)
        values = dict(group.values)
        values[OMEGA_AXIS] = omega_deg
        return ', '.join(f'{k} = {format_value(v)}' for k, v in values.items())

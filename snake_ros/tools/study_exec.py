"""
Where the cells of a study run: one task function and one executor interface.

The executor interface covers this process (one worker, tasks run as they are submitted),
a local process pool, a Dask LocalCluster and an existing Dask cluster.  Every mode hands
back ``concurrent.futures`` futures (Dask through ``Client.get_executor``), so the study's
loop is the same code in all four.  A task is
one cell, or one μ-ramp (every ω of a group in one continuous run) for the ramp
protocol; it is a pure function of its inputs, so a cell gives the same bits wherever
and in whichever order it runs.  Numba's kernels are compiled (or loaded from numba's
cache) once per worker process, by the first task that process runs, and that task
reports the cost.  No rclpy.
"""

from __future__ import annotations

import concurrent.futures as cf
from dataclasses import dataclass
import multiprocessing
import os
import time

from . import study_search
from ..model import protocols as _protocols
from ..model.batch import run_steady_cells
from ..model.params import GaitParams, RobotParams
from ..model.protocols import PROTOCOLS
from ..runtime.stop import worker_ignores_stop_signals


@dataclass(frozen=True)
class Unit:
    """The unit of work: one cell, or a whole group (one μ-ramp) for the ramp protocol."""

    cells: tuple            # cell indices, ascending ω
    robot: RobotParams
    gait: GaitParams
    omega_deg: tuple        # deg/s, one per cell


@dataclass(frozen=True)
class Task:
    """What one worker runs in one go: one or more units (``--batch``) of one protocol."""

    units: tuple
    protocol: str
    settle_cycles: int | None
    max_cycles: int | None
    find: str | None = None     # 'separation': a ramp stops past the separation threshold

    @property
    def cells(self) -> tuple:
        return tuple(c for unit in self.units for c in unit.cells)


@dataclass(frozen=True)
class TaskResult:
    """Measures of a task's cells, and where and how long it ran."""

    cells: tuple
    measures: tuple         # per cell: (omega_deg_s, omega_rad_s, celerity_m_s, v1x_m_s,
    #                                    slip_percent, com_speed_m_s, cycles, converged)
    pid: int
    host: str
    warm_up_s: float        # numba warm-up paid by this task (0 after a process's first)
    compute_s: float        # simulation time of the task itself, s (wall)
    compute_cpu_s: float    # CPU time of the thread that ran it, s


def validate_protocol(protocol: str, omega_deg, settle_cycles, max_cycles) -> None:
    """Raise ValueError naming the option when the protocol or its options are not allowed."""
    if protocol not in PROTOCOLS:
        raise ValueError(f'--protocol = {protocol!r} is not allowed: use one of '
                         f"{', '.join(PROTOCOLS)}")
    _protocols.validate_protocol_options(protocol, list(omega_deg), settle_cycles,
                                         max_cycles)


def simulate(robot: RobotParams, gait: GaitParams, protocol: str, omega_deg, settle_cycles,
             max_cycles, find: str | None = None) -> list[tuple]:
    """
    Measures of each ω (deg/s) under ``protocol``: a list of tuples as in TaskResult.

    With ``find`` a ramp ends at its first cell past the separation threshold, so the list
    may be shorter than ``omega_deg``.
    """
    if protocol == 'ramp':
        until = None if find is None else _past_separation
        cells = _protocols.run_ramp(robot, gait, list(omega_deg),
                                    settle_cycles=settle_cycles or 0, until=until)
    elif protocol == 'steady':
        # Each cell's whole protocol in one numba call: the same bits as run_cell.
        cells = run_steady_cells([(robot, gait, w) for w in omega_deg],
                                 max_cycles=max_cycles, workers=1)
    else:
        cells = [_protocols.run_cell(robot, gait, protocol, w, settle_cycles=settle_cycles,
                                     max_cycles=max_cycles) for w in omega_deg]
    return [(c.omega_deg_s, c.omega_rad_s, c.celerity_m_s, c.v1x_m_s, c.slip_percent,
             c.com_speed_m_s, int(c.cycles), bool(c.converged)) for c in cells]


def _past_separation(cells) -> bool:
    return study_search.ramp_should_stop([c.slip_percent for c in cells])


_WARM_PID = None        # pid of the process whose kernels are compiled (a fork inherits it)


def warm_up() -> float:
    """
    Compile (or load from numba's cache) the simulation kernels in this process, once.

    Returns the seconds it took, 0.0 when this process (or the parent it was forked from)
    has already done it.
    """
    global _WARM_PID
    if _WARM_PID is not None:
        return 0.0
    start = time.perf_counter()
    robot, gait = RobotParams(), GaitParams()
    simulate(robot, gait, 'rest', (2000.0,), 0, None)
    simulate(robot, gait, 'ramp', (1500.0, 2000.0), 0, None)
    simulate(robot, gait, 'steady', (2000.0,), None, 3)
    _WARM_PID = os.getpid()
    return time.perf_counter() - start


def run_task(task: Task) -> TaskResult:
    """Run one task (in a worker process): warm up if this process has not, then simulate."""
    warm = warm_up()
    start, start_cpu = time.perf_counter(), time.thread_time()
    measures, cells = [], []
    for unit in task.units:
        done = simulate(unit.robot, unit.gait, task.protocol, unit.omega_deg,
                        task.settle_cycles, task.max_cycles, task.find)
        measures += done
        cells += unit.cells[:len(done)]
    return TaskResult(tuple(cells), tuple(measures), os.getpid(), os.uname().nodename, warm,
                      time.perf_counter() - start, time.thread_time() - start_cpu)


class _Pool:
    """
    A forked multiprocessing pool behind ``concurrent.futures`` futures.

    Unlike ProcessPoolExecutor it can stop at once: ``shutdown(cancel_futures=True)``
    terminates the workers, running tasks included.  Workers ignore SIGINT (a terminal
    sends it to the whole group) and leave the stop signals to the main process.
    """

    def __init__(self, jobs: int):
        self._pool = multiprocessing.get_context('fork').Pool(
            jobs, initializer=worker_ignores_stop_signals)

    def submit(self, function, *args) -> cf.Future:
        future = cf.Future()
        future.set_running_or_notify_cancel()
        self._pool.apply_async(function, args, callback=future.set_result,
                               error_callback=future.set_exception)
        return future

    def shutdown(self, wait: bool = True, cancel_futures: bool = False) -> None:
        if cancel_futures:
            self._pool.terminate()
        else:
            self._pool.close()
        if wait or cancel_futures:
            self._pool.join()


class _Inline:
    """Run each task in this process as it is submitted (one worker, no fork)."""

    def submit(self, function, *args) -> cf.Future:
        future = cf.Future()
        future.set_running_or_notify_cancel()
        try:
            future.set_result(function(*args))
        except Exception as error:
            future.set_exception(error)
        return future

    def shutdown(self, wait: bool = True, cancel_futures: bool = False) -> None:
        pass


HANDSHAKE_TIMEOUT = 5.0    # s, for a scheduler to answer a comm's handshake
CONNECT_TIMEOUT = 10.0     # s, for the Client to connect and register


def check_scheduler(address: str, timeout: float) -> None:
    """
    Raise OSError or TimeoutError (one line) unless a Dask comm answers at ``address``.

    distributed's Client bounds the TCP connect by its timeout but then waits for the
    handshake without one, so a port that accepts and stays silent (an HTTP server, Dask's
    dashboard) would hang it; and one that answers garbage gives whatever its decoder
    raises.  This opens one comm (``distributed.comm.connect``) under a deadline.
    """
    import asyncio

    from distributed.comm import connect

    async def handshake():
        comm = await connect(address, timeout=timeout)
        await comm.close()

    try:
        # the outer deadline is a little later, so that connect's own message wins
        asyncio.run(asyncio.wait_for(handshake(), timeout + 1.0))
    except (asyncio.TimeoutError, TimeoutError):
        raise TimeoutError(f'no Dask handshake within {timeout:g} s (is this the address of '
                           'a scheduler, not of its dashboard or another server?)') from None
    except OSError:
        raise
    except Exception as error:      # noqa: B902 a decoder's error on what the peer sent
        first_line = str(error).splitlines()[0] if str(error) else ''
        raise OSError(f'the peer did not answer as a Dask scheduler '
                      f'({type(error).__name__}: {first_line})') from None


class Runner:
    """
    A concurrent.futures executor plus what the study needs to know about it.

    ``mode`` is 'inline' (this process), 'pool', 'local-cluster' or 'scheduler'.
    ``submit(task)`` returns a concurrent.futures.Future of a TaskResult; ``workers()``
    the number of worker processes (threads for Dask) that can run tasks now;
    ``close(cancel)`` stops it.
    """

    def __init__(self, mode: str, jobs: int = 1, scheduler: str | None = None):
        self.mode = mode
        self.parent_warm_up_s = 0.0
        self._cluster = None
        self._client = None
        if mode in ('inline', 'pool'):
            # Forked workers inherit the kernels compiled here: one compile for the pool.
            self.parent_warm_up_s = warm_up()
            self._jobs = jobs if mode == 'pool' else 1
            self.executor = _Pool(jobs) if mode == 'pool' else _Inline()
            self.address = f'local process pool of {jobs}' if mode == 'pool' else \
                'this process'
            return
        import logging

        from distributed import Client, LocalCluster
        if mode == 'local-cluster':
            # Loopback only, on ports the OS picks; the scheduler's HTTP routes (which
            # it always serves) too, instead of its default 8787.
            self._cluster = LocalCluster(
                n_workers=jobs, threads_per_worker=1, processes=True, host='127.0.0.1',
                dashboard_address=None, silence_logs=logging.ERROR,
                scheduler_kwargs={'dashboard': False, 'dashboard_address': '127.0.0.1:0'})
            self._client = Client(self._cluster)
            self.address = f'Dask LocalCluster of {jobs} at {self._cluster.scheduler_address}'
        elif mode == 'scheduler':
            check_scheduler(scheduler, HANDSHAKE_TIMEOUT)
            self._client = Client(scheduler, timeout=CONNECT_TIMEOUT)
            self.address = f'Dask scheduler {scheduler}'
        else:
            raise ValueError(f'mode = {mode!r} is not allowed: inline, pool, local-cluster or '
                             'scheduler')
        # pure=False: every submission is a new task, never deduplicated by argument hash.
        self.executor = self._client.get_executor(pure=False)

    def workers(self) -> int:
        if self._client is None:
            return self._jobs
        return max(1, sum(self._client.nthreads().values()))

    def window(self) -> int:
        """Return how many tasks to keep submitted: 1 in this process, else 4 per worker + 4."""
        return 1 if self.mode == 'inline' else 4 * self.workers() + 4

    def wait_for_workers(self, timeout: float = 60.0) -> None:
        """Block until a Dask cluster has at least one worker (pool: returns at once)."""
        if self._client is not None:
            self._client.wait_for_workers(1, timeout=timeout)

    def submit(self, task: Task) -> cf.Future:
        return self.executor.submit(run_task, task)

    def close(self, cancel: bool = False) -> None:
        """Stop: ``cancel`` drops the tasks not finished (a pool terminates its workers)."""
        try:
            if self._client is None:
                self.executor.shutdown(wait=True, cancel_futures=cancel)
            else:
                self.executor.shutdown(wait=not cancel)
                self._client.close()
        finally:
            if self._cluster is not None:
                self._cluster.close()

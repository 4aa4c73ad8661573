"""
``sweep``: the paper's friction x frequency sweep (Figs. 3-5).

    sweep --protocol ramp|steady|rest --mu-s 0,0.2,0.4,0.6,0.8,1.0 --mu-k-ratio 0.8 \
          --omega-deg 20:3000:150 --settle-cycles N --max-cycles N --out DIR \
          --params FILE.yaml --jobs N
    sweep --compare [same grid options] --out DIR

Writes DIR/sweep.csv, DIR/separation.csv and DIR/fig3_propulsion_speed.png,
DIR/fig4_slip_factor.png, DIR/fig5_com_speed.png.  ``--compare`` runs the three
protocols (DIR/ramp, DIR/steady, DIR/rest), draws DIR/protocols.png and prints the
ω_sep table.  The protocols are those of ``snake_ros.model.protocols``.  No rclpy.
"""

from __future__ import annotations

from ..nodes import stop_signals

# Run as ``python -m snake_ros.tools.sweep``: a Ctrl-C while the heavy modules below are still
# importing is noted, not a traceback.  (The ``sweep`` console script does this in
# snake_ros.entry before it imports this module; a plain import installs nothing.)
if __name__ == '__main__':
    stop_signals.hold_tool_signals()

# I100: stop_signals has to be imported before everything else (see above).
import argparse  # noqa: E402, I100
from dataclasses import asdict, dataclass  # noqa: E402
import math  # noqa: E402
import multiprocessing  # noqa: E402
import os  # noqa: E402
import queue as queue_module  # noqa: E402
import sys  # noqa: E402

from .output import check_output_dir, OutputError, write_csv_atomic  # noqa: E402
from .reporting import progress_bar  # noqa: E402
from .sweep_grid import (DEFAULT_MU_K_RATIO, DEFAULT_PROTOCOL, parse_list,  # noqa: E402
                         parse_omega_grid)
from .sweep_report import (plot_figures, plot_protocols, PROTOCOLS_FIGURE,  # noqa: E402
                           Separation, SEPARATION_COLUMNS, separation_lines, separation_table,
                           separations, SWEEP_COLUMNS, unconverged_summary)
from ..model import protocols  # noqa: E402
from ..model.params import (check_mu, gait_params_from, GaitParams,  # noqa: E402
                            robot_params_from, RobotParams)
from ..model.validation import check_range  # noqa: E402
from ..nodes.parameters import default_config_path, load_param_file  # noqa: E402

DEFAULT_MU_S = '0,0.2,0.4,0.6,0.8,1.0'
# 20, 40, ..., 3000 deg/s: the paper's range in steps of 20 deg/s.  The ramp adds a start-up
# slip of about (step)^2/mu_s after each step of omega; at 20 deg/s steps it stays well below
# the 1 percentage point separation rule down to mu_s 0.2.
DEFAULT_OMEGA_DEG = protocols.DEFAULT_OMEGA_DEG


@dataclass(frozen=True)
class SweepPoint(protocols.CellResult):
    """
    One cell of the sweep.

    Its measured cycle (``protocols.CellResult``: SI units, ω also in deg/s) on the ground
    ``mu_s``, ``mu_k``, measured by ``protocol``.
    """

    mu_s: float = math.nan
    mu_k: float = math.nan
    protocol: str = 'rest'


# --------------------------------------------------------------------- the sweep

_PROGRESS_QUEUE = None            # set in each worker process


def _worker_init(progress_queue) -> None:
    global _PROGRESS_QUEUE
    stop_signals.worker_ignores_stop_signals()
    _PROGRESS_QUEUE = progress_queue


def _report(units: int) -> None:
    if _PROGRESS_QUEUE is not None:
        _PROGRESS_QUEUE.put(units)


def _run_task(task):
    """One task in a worker or in-process: a whole ramp for one μ, or one cell."""
    kind, robot, gait, mu_s, mu_k, omegas, settle, max_cycles, report = task
    report = report or _report
    robot = robot.replace(mu_s=mu_s, mu_k=mu_k)
    if kind == 'ramp':
        cells = protocols.run_ramp(robot, gait, omegas, settle, progress=report)
    else:
        cells = [protocols.run_cell(robot, gait, kind, omegas[0], settle, max_cycles)]
        report(1)
    return [SweepPoint(**asdict(c), mu_s=mu_s, mu_k=mu_k, protocol=kind) for c in cells]


def _warm_up(robot: RobotParams, gait: GaitParams) -> None:
    """Compile the kernels once before workers fork, so each worker inherits them."""
    run = protocols.CycleRun(robot, gait)
    run.hold(math.radians(2000.0))
    run.cycle()


class SweepStopped(Exception):
    """The sweep was stopped; ``points`` holds the μ values that completed, whole."""

    def __init__(self, signal: 'stop_signals.Stopped', points: list[SweepPoint],
                 mu_done: list, mu_total: int):
        super().__init__(signal.name)
        self.signal = signal
        self.points = points
        self.mu_done = mu_done
        self.mu_total = mu_total


def check_friction(robot: RobotParams, mu_s_values, mu_k_ratio: float) -> None:
    """Refuse a μ_s list or μ_k ratio the robot cannot take (ValueError, one line)."""
    check_range('--mu-k-ratio', mu_k_ratio, 0.0, 1.0, units='mu_k = ratio * mu_s')
    for mu_s in mu_s_values:
        check_mu('--mu-s', mu_s)
        robot.replace(mu_s=mu_s, mu_k=mu_s * mu_k_ratio)      # the robot's own checks
    if len(set(mu_s_values)) != len(mu_s_values):
        raise ValueError(f"--mu-s = {','.join(f'{m:g}' for m in mu_s_values)} is not "
                         'allowed: values repeat')


def run_sweep(robot: RobotParams, gait: GaitParams, mu_s_values, mu_k_ratio: float,
              omega_deg, settle_cycles: int | None = None, jobs: int = 1,
              progress: bool = True, protocol: str = DEFAULT_PROTOCOL,
              max_cycles: int | None = None) -> list[SweepPoint]:
    """
    All (μ_s, ω) cells by ``protocol``, ordered by μ_s then ω; ``jobs`` worker processes.

    ``settle_cycles`` / ``max_cycles`` None take the protocol's defaults.  ``ramp`` runs
    one task per μ (ω in the given, ascending, order); ``steady`` and ``rest`` one per
    cell.  Raises ValueError for bad options (before any work), and SweepStopped when a
    stop signal arrives inside ``stop_signals.raising()``.
    """
    mu_s_values = [float(m) for m in mu_s_values]
    omega_deg = [float(w) for w in omega_deg]
    check_friction(robot, mu_s_values, mu_k_ratio)
    protocols.validate_protocol_options(protocol, omega_deg, settle_cycles, max_cycles)
    if protocol != 'ramp':
        omega_deg = sorted(omega_deg)
    settle = protocols.DEFAULT_SETTLE[protocol] if settle_cycles is None else settle_cycles
    if protocol == 'ramp':
        tasks = [('ramp', robot, gait, mu, mu * mu_k_ratio, omega_deg, settle, None, None)
                 for mu in mu_s_values]
        units, unit = [len(omega_deg) * (settle + 1)] * len(tasks), 'cycle'
        order = list(range(len(tasks)))
    else:
        tasks = [(protocol, robot, gait, mu, mu * mu_k_ratio, [w], settle, max_cycles, None)
                 for mu in mu_s_values for w in omega_deg]
        units, unit = [1] * len(tasks), 'cell'
        # Low ω cells simulate the longest: start them first so the workers finish together.
        order = sorted(range(len(tasks)), key=lambda i: tasks[i][5][0])
    total = sum(units)
    _warm_up(robot, gait)
    results: list[list[SweepPoint] | None] = [None] * len(tasks)
    bar = progress_bar(total, f'sweep ({protocol})', unit, progress)
    jobs = max(1, min(int(jobs), len(tasks)))
    try:
        try:
            if jobs == 1:
                for i in order:
                    task = tasks[i][:-1] + (bar.update,)
                    results[i] = _run_task(task)
            else:
                _run_parallel(tasks, order, jobs, results, bar)
        finally:
            bar.close()
    except stop_signals.Stopped as stop:
        done, points = [], []
        for mu in mu_s_values:
            rows = [r for t, r in zip(tasks, results) if t[3] == mu]
            if rows and all(r is not None for r in rows):
                done.append(mu)
                points.extend(p for r in rows for p in r)
        raise SweepStopped(stop, points, done, len(mu_s_values)) from None
    return [p for r in results for p in r]


def _run_parallel(tasks, order, jobs, results, bar) -> None:
    context = multiprocessing.get_context('fork')
    progress_queue = context.Queue()
    pool = None
    try:
        with stop_signals.blocked():      # workers start with the stop signals held back
            pool = context.Pool(jobs, initializer=_worker_init, initargs=(progress_queue,))
        # (a stop signal held back during the fork is raised here, and the pool is
        # terminated below like at any other moment)
        handles = {i: pool.apply_async(_run_task, (tasks[i],)) for i in order}
        while handles:
            for i in [i for i, h in handles.items() if h.ready()]:
                results[i] = handles.pop(i).get()
            if handles:
                try:
                    bar.update(progress_queue.get(timeout=0.02))
                except queue_module.Empty:
                    pass
        while True:
            try:
                bar.update(progress_queue.get_nowait())
            except queue_module.Empty:
                break
    finally:
        if pool is not None:
            pool.terminate()
            pool.join()


# ------------------------------------------------------------------------ output


def write_results(out_dir: str, points: list[SweepPoint], seps: list[Separation]) -> None:
    """sweep.csv and separation.csv, each written atomically."""
    write_csv_atomic(os.path.join(out_dir, 'sweep.csv'), SWEEP_COLUMNS, points)
    write_csv_atomic(os.path.join(out_dir, 'separation.csv'), SEPARATION_COLUMNS, seps)


# --------------------------------------------------------------------------- CLI


def build_parser() -> argparse.ArgumentParser:
    from ..nodes.startup import OneLineArgumentParser
    parser = OneLineArgumentParser(
        prog='sweep', description='Sweep friction and gait frequency on the snake model and '
        "reproduce the paper's Figs. 3-5.")
    parser.add_argument('--protocol', default=None, choices=protocols.PROTOCOLS,
                        help="how each cell is measured: ramp (the paper's: one run per mu, "
                        'omega raised after each cycle), steady (each cell from rest until '
                        'two cycles agree) or rest (each cell from rest, settle cycles, one '
                        f'measured cycle); default {DEFAULT_PROTOCOL}')
    parser.add_argument('--compare', action='store_true',
                        help='run all three protocols into DIR/<protocol>/, draw '
                        'DIR/protocols.png and print the omega_sep table')
    parser.add_argument('--mu-s', default=DEFAULT_MU_S,
                        help='comma list of static friction coefficients (default '
                        f'{DEFAULT_MU_S})')
    parser.add_argument('--mu-k-ratio', type=float, default=DEFAULT_MU_K_RATIO,
                        help=f'mu_k = ratio * mu_s, in [0, 1] (default {DEFAULT_MU_K_RATIO:g})')
    parser.add_argument('--omega-deg', default=DEFAULT_OMEGA_DEG,
                        help='gait frequencies in deg/s: start:stop:count (inclusive) or a '
                        f'comma list (default {DEFAULT_OMEGA_DEG}: 20, 40, ..., 3000); '
                        'each in '
                        f'[{protocols.OMEGA_DEG_MIN:g}, {protocols.OMEGA_DEG_MAX:g}]')
    parser.add_argument('--settle-cycles', type=int, default=None,
                        help='ramp and rest: cycles before the measured one at each omega '
                        '(default: ramp 0, rest 1)')
    parser.add_argument('--max-cycles', type=int, default=None,
                        help=f'steady: cycles at most per cell (default '
                        f'{protocols.DEFAULT_MAX_CYCLES})')
    parser.add_argument('--out', default='sweep_out', help='output directory (default sweep_out)')
    parser.add_argument('--params', default=None,
                        help='ROS 2 parameter file for the robot and gait (default: the '
                        "package's config/snake.yaml)")
    parser.add_argument('--jobs', type=int, default=os.cpu_count() or 1,
                        help='worker processes (default: all cores)')
    parser.add_argument('--no-progress', action='store_true', help='no progress bar')
    return parser


def _stopped_message(stopped: SweepStopped, out_dir: str, protocol: str) -> str:
    if not stopped.points:
        return (f'sweep: stopped by {stopped.signal.name} ({protocol}) before any mu_s '
                'value was complete; nothing written')
    done = ', '.join(f'{m:g}' for m in stopped.mu_done)
    return (f'sweep: stopped by {stopped.signal.name} ({protocol}); wrote the '
            f'{len(stopped.mu_done)} of {stopped.mu_total} mu_s values that completed '
            f"({done}) to {os.path.join(out_dir, 'sweep.csv')} and separation.csv, no figures")


def _run_protocol(args, robot, gait, mu_s_values, omega_deg, protocol, out_dir,
                  quiet=False):
    """
    Run one protocol into ``out_dir``: CSVs, figures, the printed summary.

    Returns (points, seps) or raises stop_signals.Stopped after writing what completed.
    """
    try:
        with stop_signals.raising():
            points = run_sweep(robot, gait, mu_s_values, args.mu_k_ratio, omega_deg,
                               args.settle_cycles, args.jobs, progress=not args.no_progress,
                               protocol=protocol, max_cycles=args.max_cycles)
    except SweepStopped as stopped:
        if stopped.points:
            write_results(out_dir, stopped.points, separations(stopped.points))
        print(_stopped_message(stopped, out_dir, protocol), file=sys.stderr)
        stopped.signal.reported = True
        raise stopped.signal from None
    seps = separations(points)
    write_results(out_dir, points, seps)          # signals only noted while writing
    if stop_signals.tool_signal_received() is None:
        with stop_signals.raising():
            try:
                plot_figures(points, seps, out_dir)
            except stop_signals.Stopped as stop:
                print(f'sweep: stopped by {stop.name} ({protocol}) while drawing; '
                      f"{os.path.join(out_dir, 'sweep.csv')} and separation.csv are "
                      'complete, some figures were not written', file=sys.stderr)
                stop.reported = True
                raise
    for line in unconverged_summary(points):
        print(line, file=sys.stderr)
    if not quiet:
        for line in separation_lines(protocol, seps):
            print(line)
    if stop_signals.tool_signal_received() is not None:
        signum = stop_signals.tool_signal_received()
        stop = stop_signals.Stopped(signum)
        print(f'sweep: stopped by {stop.name} ({protocol}) while writing; '
              f"{os.path.join(out_dir, 'sweep.csv')} and separation.csv are complete, "
              'no figures', file=sys.stderr)
        stop.reported = True
        raise stop
    return points, seps


def main(argv=None) -> int:
    """Run the sweep CLI; returns the exit code (2 for bad input, 128 + signal when stopped)."""
    # Handlers the entry point installed stay until the process exits: put back here, a stop
    # signal during the interpreter's shutdown would end the process by the default action.
    held_here = not stop_signals.tool_signals_held() and stop_signals.hold_tool_signals()
    try:
        return _main(argv)
    except stop_signals.Stopped as stop:
        if not getattr(stop, 'reported', False):
            print(f'sweep: stopped by {stop.name}', file=sys.stderr)
        return stop.exit_code
    finally:
        if held_here:
            stop_signals.release_tool_signals()


def _main(argv) -> int:
    if stop_signals.tool_signal_received() is not None:      # stopped while starting up
        stop = stop_signals.Stopped(stop_signals.tool_signal_received())
        print(f'sweep: stopped by {stop.name} while starting; nothing written', file=sys.stderr)
        return stop.exit_code
    parser = build_parser()
    with stop_signals.raising():
        args = parser.parse_args(argv)
    try:
        if args.compare and (args.protocol or args.settle_cycles is not None
                             or args.max_cycles is not None):
            raise ValueError('--compare runs each protocol with its defaults: drop '
                             '--protocol, --settle-cycles and --max-cycles')
        protocol = args.protocol or DEFAULT_PROTOCOL
        mu_s_values = parse_list(args.mu_s, '--mu-s')
        omega_deg = parse_omega_grid(args.omega_deg)
        if args.jobs < 1:
            raise ValueError(f'--jobs = {args.jobs} is not allowed: must be >= 1')
        for name in ((protocol,) if not args.compare else protocols.PROTOCOLS):
            protocols.validate_protocol_options(name, omega_deg, args.settle_cycles,
                                                args.max_cycles)
        params = load_param_file(args.params or default_config_path())
        robot = robot_params_from(params)
        gait = gait_params_from(params)
        check_friction(robot, mu_s_values, args.mu_k_ratio)
        out_dir = check_output_dir(args.out)
        out_dirs = {name: check_output_dir(os.path.join(args.out, name))
                    for name in protocols.PROTOCOLS} if args.compare else {}
    except (ValueError, OutputError) as error:
        parser.error(str(error))
    if not args.compare:
        points, _ = _run_protocol(args, robot, gait, mu_s_values, omega_deg, protocol, out_dir)
        print(f'wrote {len(points)} cells ({protocol} protocol) to {out_dir}')
        return 0
    points_by, seps_by = {}, {}
    for name in protocols.PROTOCOLS:
        points_by[name], seps_by[name] = _run_protocol(
            args, robot, gait, mu_s_values, omega_deg, name, out_dirs[name], quiet=True)
    mus = sorted(set(mu_s_values))
    figure_mu = 0.6 if 0.6 in mus else mus[len(mus) // 2]
    with stop_signals.raising():
        plot_protocols(points_by, seps_by, figure_mu, os.path.join(out_dir, PROTOCOLS_FIGURE))
    for line in separation_table(seps_by):
        print(line)
    print(f"wrote the three protocols to {out_dir}/{{{','.join(protocols.PROTOCOLS)}}} and "
          f'{os.path.join(out_dir, PROTOCOLS_FIGURE)} (mu_s = {figure_mu:g})')
    return 0


if __name__ == '__main__':
    sys.exit(main())

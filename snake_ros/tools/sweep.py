"""
``sweep``: the paper's friction x frequency sweep (Figs. 3-5).

    sweep --protocol ramp|steady|rest --mu-s 0,0.2,0.4,0.6,0.8,1.0 --mu-k-ratio 0.8 \
          --omega-deg 20:3000:150 --settle-cycles N --max-cycles N --out DIR \
          --params FILE.yaml --jobs N [--resume]
    sweep --compare [same grid options] --out DIR

Writes DIR/sweep.csv, DIR/separation.csv and DIR/fig3_propulsion_speed.png,
DIR/fig4_slip_factor.png, DIR/fig5_com_speed.png.  ``--compare`` runs the three
protocols (DIR/ramp, DIR/steady, DIR/rest), draws DIR/protocols.png and prints the
ω_sep table.  The protocols are those of ``snake_ros.model.protocols``.

The sweep is a preset of the study engine: a (μ_s, ω) ``study_run.Study`` run on a
``study_exec.Runner`` (this process for ``--jobs 1``, else a process pool), with the
study's journal in DIR while it runs (removed once the results are written), so a
stopped sweep keeps its finished cells and ``--resume`` finishes it.  No rclpy.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
import math
import os
import sys

from . import study_results, study_search
from .output import check_output_dir, OutputError, write_csv_atomic
from .study_exec import Runner
from .study_grid import Axis, OMEGA_AXIS, StudyGrid
from .study_run import Study, StudyStopped
from .sweep_grid import (DEFAULT_MU_K_RATIO, DEFAULT_PROTOCOL, parse_list,
                         parse_omega_grid)
from .sweep_report import (plot_figures, plot_protocols, PROTOCOLS_FIGURE,
                           Separation, SEPARATION_COLUMNS, separation_lines, separation_table,
                           SWEEP_COLUMNS, unconverged_summary)
from ..model import protocols
from ..model.params import (check_mu, gait_params_from, GaitParams,
                            robot_params_from, RobotParams)
from ..model.validation import check_range
from ..nodes.parameters import default_config_path, load_param_file
from ..runtime.stop import active_flag, check_stop, StopFlag, Stopped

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


class SweepStopped(Exception):
    """
    The sweep was stopped; ``points`` holds the μ values that completed, whole.

    ``done`` of ``total`` cells are in the study (and its journal, if it has one).
    """

    def __init__(self, signal: Stopped, points: list[SweepPoint],
                 mu_done: list, mu_total: int, done: int = 0, total: int = 0):
        super().__init__(signal.name)
        self.signal = signal
        self.points = points
        self.mu_done = mu_done
        self.mu_total = mu_total
        self.done = done
        self.total = total


def check_friction(robot: RobotParams, mu_s_values, mu_k_ratio: float) -> None:
    """Refuse a μ_s list or μ_k ratio the robot cannot take (ValueError, one line)."""
    check_range('--mu-k-ratio', mu_k_ratio, 0.0, 1.0, units='mu_k = ratio * mu_s')
    for mu_s in mu_s_values:
        check_mu('--mu-s', mu_s)
        robot.replace(mu_s=mu_s, mu_k=mu_s * mu_k_ratio)      # the robot's own checks
    if len(set(mu_s_values)) != len(mu_s_values):
        raise ValueError(f"--mu-s = {','.join(f'{m:g}' for m in mu_s_values)} is not "
                         'allowed: values repeat')


def sweep_study(robot: RobotParams, gait: GaitParams, mu_s_values, mu_k_ratio: float,
                omega_deg, settle_cycles: int | None = None, protocol: str = DEFAULT_PROTOCOL,
                max_cycles: int | None = None, out_dir: str | None = None,
                find: str | None = None, resolution: float | None = None) -> Study:
    """
    Make the sweep a study: the grid (μ_s as given, then ω) of the study engine.

    μ_k = μ_s·``mu_k_ratio`` as computed, and the ω values as given (ascending for
    ``ramp``; sorted for ``steady`` and ``rest``), so the cells are the sweep's to the
    bit.  ``settle_cycles`` / ``max_cycles`` None take the protocol's defaults.  ``find``
    'separation' searches ω_sep per μ_s instead (``study_search``), on the ω values or, with
    ``resolution`` (deg/s), over their range in steps of it.  Raises ValueError for bad
    options (one line).
    """
    mu_s_values = [float(m) for m in mu_s_values]
    omega_deg = [float(w) for w in omega_deg]
    check_friction(robot, mu_s_values, mu_k_ratio)
    protocols.validate_protocol_options(protocol, omega_deg, settle_cycles, max_cycles)
    if protocol != 'ramp':
        omega_deg = sorted(omega_deg)
    settle = protocols.DEFAULT_SETTLE[protocol] if settle_cycles is None else settle_cycles
    if resolution is not None:
        if find is None:
            raise ValueError(f'--resolution = {resolution:g} is not allowed without --find '
                             'separation')
        omega_deg = list(study_search.search_grid(omega_deg, resolution))
    grid = StudyGrid([Axis('mu_s', tuple(mu_s_values)), Axis(OMEGA_AXIS, tuple(omega_deg))],
                     robot, gait, mu_k_ratio=float(mu_k_ratio))
    return Study(grid, protocol, settle, max_cycles, out_dir, label=f'sweep ({protocol})',
                 find=find)


def points(study: Study, groups=None) -> list[SweepPoint]:
    """Return the done cells of ``groups`` (default all) as SweepPoints, in grid order."""
    result = []
    for group in (study.grid.groups if groups is None else groups):
        for cell in study.grid.group_cells(group.index):
            if not study.done[cell]:
                continue
            floats = study.floats[cell]
            result.append(SweepPoint(
                *(float(v) for v in floats), int(study.cycles[cell]),
                bool(study.converged[cell]), mu_s=group.robot.mu_s, mu_k=group.robot.mu_k,
                protocol=study.protocol))
    return result


def separations(study: Study, groups=None) -> list[Separation]:
    """ω_sep and the measures there, one row per μ_s in ascending order (the study's rule)."""
    rows = study_results.separations(study, groups)
    return [Separation(row['mu_s'], row['mu_k'], row['omega_sep_deg_s'],
                       row['celerity_sep_m_s'], row['v1x_sep_m_s'], row['com_speed_sep_m_s'])
            for row in sorted(rows, key=lambda r: r['mu_s'])]


def complete_groups(study: Study) -> list:
    """Return the groups (μ_s values) whose every cell is done."""
    return [g for g in study.grid.groups
            if study.done[study.grid.group_cells(g.index).start:
                          study.grid.group_cells(g.index).stop].all()]


def execute(study: Study, jobs: int = 1, progress: bool = True, journal=None) -> dict:
    """
    Run the pending cells of a sweep on the study engine: this process or ``jobs`` workers.

    Returns the study's run statistics.  Raises SweepStopped when a stop signal arrives
    (the StopFlag in force, ``runtime.stop``); what finished is in ``study`` and
    ``journal``.
    """
    units = len(study.pending())
    jobs = max(1, min(int(jobs), units or 1))
    runner = None
    try:
        runner = Runner('inline') if jobs == 1 else Runner('pool', jobs=jobs)
        return study.run(runner, journal, active_flag(), progress=progress)
    except (StudyStopped, Stopped) as stop:
        signum = stop.signum
        done = complete_groups(study)
        raise SweepStopped(Stopped(signum), points(study, done),
                           [g.robot.mu_s for g in done], len(study.grid.groups),
                           int(study.done.sum()), study.grid.num_cells) from None
    finally:
        if runner is not None:
            runner.close(cancel=True)


def run_sweep(robot: RobotParams, gait: GaitParams, mu_s_values, mu_k_ratio: float,
              omega_deg, settle_cycles: int | None = None, jobs: int = 1,
              progress: bool = True, protocol: str = DEFAULT_PROTOCOL,
              max_cycles: int | None = None) -> list[SweepPoint]:
    """
    All (μ_s, ω) cells by ``protocol``, ordered by μ_s (as given) then ω; ``jobs`` workers.

    The sweep preset of the study engine (``sweep_study`` and ``execute``), in memory.
    Raises ValueError for bad options (before any work), and SweepStopped on a stop signal.
    """
    study = sweep_study(robot, gait, mu_s_values, mu_k_ratio, omega_deg, settle_cycles,
                        protocol, max_cycles)
    execute(study, jobs, progress)
    return points(study)


# ------------------------------------------------------------------------ output


def write_results(out_dir: str, points: list[SweepPoint], seps: list[Separation]) -> None:
    """sweep.csv and separation.csv, each written atomically."""
    write_csv_atomic(os.path.join(out_dir, 'sweep.csv'), SWEEP_COLUMNS, points)
    write_csv_atomic(os.path.join(out_dir, 'separation.csv'), SEPARATION_COLUMNS, seps)


# --------------------------------------------------------------------------- CLI


def build_parser() -> argparse.ArgumentParser:
    from ..runtime.cli import OneLineArgumentParser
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
    study_search.add_arguments(parser, per='mu_s', axis='--omega-deg')
    parser.add_argument('--resume', action='store_true',
                        help='finish the stopped sweep in --out: run only the cells its '
                        'journal lacks')
    parser.add_argument('--no-progress', action='store_true', help='no progress bar')
    return parser


def _stopped_message(stopped: SweepStopped, study: Study) -> str:
    protocol, out_dir = study.protocol, study.out_dir
    kept = (f'{stopped.done} of {stopped.total} cells kept in {study.journal_path}: run '
            'again with --resume to finish')
    if not stopped.points:
        return (f'sweep: stopped by {stopped.signal.name} ({protocol}) before any mu_s '
                f'value was complete; {kept}')
    done = ', '.join(f'{m:g}' for m in stopped.mu_done)
    return (f'sweep: stopped by {stopped.signal.name} ({protocol}); wrote the '
            f'{len(stopped.mu_done)} of {stopped.mu_total} mu_s values that completed '
            f"({done}) to {os.path.join(out_dir, 'sweep.csv')} and separation.csv, no "
            f'figures; {kept}')


def _run_protocol(args, study: Study, journal, quiet=False):
    """
    Run one protocol's study into its directory: CSVs, figures, the printed summary.

    Returns (points, seps) or raises Stopped (reported) after writing what completed
    (whole μ curves; every finished cell stays in the journal for ``--resume``).
    """
    protocol, out_dir = study.protocol, study.out_dir
    try:
        with journal:
            execute(study, args.jobs, progress=not args.no_progress, journal=journal)
    except SweepStopped as stopped:
        if stopped.points:
            write_results(out_dir, stopped.points, separations(study, complete_groups(study)))
        print(_stopped_message(stopped, study), file=sys.stderr)
        stopped.signal.reported = True
        raise stopped.signal from None
    sweep_points, seps = points(study), separations(study)
    write_results(out_dir, sweep_points, seps)          # signals only noted while writing
    study.remove_journal()
    csvs = f"{os.path.join(out_dir, 'sweep.csv')} and separation.csv"
    _check_stop_while(protocol, 'writing', f'{csvs} are complete, no figures')
    plot_figures(sweep_points, seps, out_dir)
    _check_stop_while(protocol, 'drawing', f'{csvs} and the figures are complete')
    for line in unconverged_summary(sweep_points) + \
            study_results.search_warnings(study, 'sweep'):
        print(line, file=sys.stderr)
    if not quiet:
        for line in separation_lines(protocol, seps):
            print(line)
    return sweep_points, seps


def _check_stop_while(protocol: str, stage: str, what: str) -> None:
    """Raise Stopped (reported in one line) if a stop signal came while at ``stage``."""
    try:
        check_stop()
    except Stopped as stop:
        print(f'sweep: stopped by {stop.name} ({protocol}) while {stage}; {what}',
              file=sys.stderr)
        stop.reported = True
        raise


def main(argv=None) -> int:
    """Run the sweep CLI; returns the exit code (2 for bad input, 128 + signal when stopped)."""
    with StopFlag():
        try:
            return _main(argv)
        except Stopped as stop:
            if not getattr(stop, 'reported', False):
                print(f'sweep: stopped by {stop.name}', file=sys.stderr)
            return stop.exit_code
        except KeyboardInterrupt:        # a second stop signal: at once
            print('sweep: stopped at once', file=sys.stderr)
            return 130


def _main(argv) -> int:
    parser = build_parser()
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
                    for name in protocols.PROTOCOLS} if args.compare else {protocol: out_dir}
        studies = {name: sweep_study(robot, gait, mu_s_values, args.mu_k_ratio, omega_deg,
                                     args.settle_cycles, name, args.max_cycles, where,
                                     args.find, args.resolution)
                   for name, where in out_dirs.items()}
        journals = {name: study.open_journal(args.resume) for name, study in studies.items()}
    except (ValueError, OutputError) as error:
        parser.error(str(error))
    if not args.compare:
        points_done, _ = _run_protocol(args, studies[protocol], journals[protocol])
        print(f'wrote {len(points_done)} cells ({protocol} protocol) to {out_dir}')
        return 0
    points_by, seps_by = {}, {}
    for name in protocols.PROTOCOLS:
        points_by[name], seps_by[name] = _run_protocol(args, studies[name], journals[name],
                                                       quiet=True)
    mus = sorted(set(mu_s_values))
    figure_mu = 0.6 if 0.6 in mus else mus[len(mus) // 2]
    check_stop()
    plot_protocols(points_by, seps_by, figure_mu, os.path.join(out_dir, PROTOCOLS_FIGURE))
    for line in separation_table(seps_by):
        print(line)
    print(f"wrote the three protocols to {out_dir}/{{{','.join(protocols.PROTOCOLS)}}} and "
          f'{os.path.join(out_dir, PROTOCOLS_FIGURE)} (mu_s = {figure_mu:g})')
    return 0


if __name__ == '__main__':
    sys.exit(main())

"""
``study``: parameter studies over any grid of robot, gait and ground parameters.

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
import os
import signal
import sys

from . import study_results, study_search
from .output import check_output_dir, OutputError
from .study_exec import Runner, validate_protocol
from .study_grid import Axis, DEFAULT_OMEGA_DEG, OMEGA_AXIS, parse_spec, StudyGrid
from .study_run import Study, StudyStopped
from .sweep_grid import DEFAULT_PROTOCOL
from ..model.params import gait_params_from, robot_params_from
from ..model.protocols import DEFAULT_MAX_CYCLES, DEFAULT_SETTLE, PROTOCOLS
from ..nodes.parameters import default_config_path, load_param_file, read_yaml
from ..runtime.stop import StopFlag

STUDY_KEYS = ('grid', 'protocol', 'settle_cycles', 'max_cycles', 'params')
MAX_CELLS_UNASKED = 100000       # a study of more cells than this needs --yes


# ----------------------------------------------------------------------- the CLI


def load_study_file(path: str) -> dict:
    """Return the settings of a study file (YAML mapping with keys of STUDY_KEYS)."""
    document = read_yaml(path, '--study') or {}
    if not isinstance(document, dict):
        raise ValueError(f"--study {path!r} must be a mapping with keys {', '.join(STUDY_KEYS)}")
    unknown = sorted(set(document) - set(STUDY_KEYS))
    if unknown:
        raise ValueError(f'--study {path!r}: key {unknown[0]!r} is not allowed: use '
                         f"{', '.join(STUDY_KEYS)}")
    grid = document.get('grid') or {}
    if not isinstance(grid, dict):
        raise ValueError(f'--study {path!r}: grid must map parameter names to '
                         'start:stop:count or lists')
    if isinstance(document.get('params'), dict):
        pass                   # the parameters themselves, inline (load_param_file)
    elif document.get('params') is not None:
        document['params'] = os.path.join(os.path.dirname(os.path.abspath(path)),
                                          str(document['params']))
    document['grid'] = grid
    return document


def build_parser(prog: str | None = None) -> argparse.ArgumentParser:
    from ..runtime.cli import OneLineArgumentParser
    if prog is None:
        name = os.path.basename(sys.argv[0]) if sys.argv and sys.argv[0] else ''
        prog = name if name in ('study', 'snake-study') else 'snake-study'
    parser = OneLineArgumentParser(
        prog=prog, description='Parameter study of the snake model over any grid of '
        'robot, gait and ground parameters, on a local process pool or a Dask cluster.')
    parser.add_argument('--grid', action='append', default=[], metavar='NAME=SPEC',
                        help='a grid axis: NAME is mu_s, mu_k_ratio, omega_deg (deg/s), '
                        'winding_angle_deg, or a robot or gait parameter (SI units, e.g. '
                        'num_modules, module_mass, wave_number); SPEC is start:stop:count '
                        '(inclusive) or a comma list. Repeat for each axis. Default ω: '
                        f'{DEFAULT_OMEGA_DEG}')
    parser.add_argument('--study', default=None, metavar='FILE.yaml',
                        help=f"study file with keys {', '.join(STUDY_KEYS)}; command-line "
                        'options override it')
    parser.add_argument('--protocol', default=None,
                        help=f"measurement protocol: {', '.join(PROTOCOLS)} "
                        f'(default {DEFAULT_PROTOCOL})')
    parser.add_argument('--settle-cycles', type=int, default=None,
                        help="cycles before the measured one (default: the protocol's)")
    parser.add_argument('--max-cycles', type=int, default=None,
                        help='steady protocol: most cycles per cell before it is flagged '
                        'unconverged')
    parser.add_argument('--params', default=None, metavar='FILE.yaml',
                        help='ROS 2 parameter file for the base robot and gait (default: the '
                        "package's config/snake.yaml)")
    parser.add_argument('--out', default='study_out', help='output directory (default '
                        'study_out)')
    parser.add_argument('--resume', action='store_true',
                        help='finish the study in --out: run only the cells its journal lacks')
    where = parser.add_mutually_exclusive_group()
    where.add_argument('--jobs', type=int, default=None,
                       help='local process pool size (default: all cores)')
    where.add_argument('--local-cluster', type=int, default=None, metavar='N',
                       help='run on a Dask LocalCluster of N single-threaded worker processes')
    where.add_argument('--scheduler', default=None, metavar='tcp://HOST:PORT',
                       help='run on the Dask cluster of this scheduler (started with '
                       '`dask scheduler`; workers with `dask worker ADDRESS --nthreads 1`)')
    parser.add_argument('--batch', type=int, default=1, metavar='K',
                        help='units of work per task: K cells (K mu-ramps for the ramp '
                        "protocol) per task, to spread Dask's per-task overhead on short "
                        'cells (default 1); results do not depend on it')
    study_search.add_arguments(parser, per='group', axis='the omega_deg axis')
    parser.add_argument('--dry-run', action='store_true',
                        help='print what the study will cost (cells, time, journal size) '
                        'and stop')
    parser.add_argument('--yes', action='store_true',
                        help=f'run a study of more than {MAX_CELLS_UNASKED:,} cells')
    parser.add_argument('--no-progress', action='store_true', help='no progress bar')
    return parser


def prepare(args) -> Study:
    """Return a validated Study from the parsed options (ValueError on any bad input)."""
    settings = load_study_file(args.study) if args.study else {'grid': {}}
    axes = {}
    for name, spec in settings['grid'].items():
        axes[str(name)] = spec
    given = {}
    for item in args.grid:
        if '=' not in item:
            raise ValueError(f'--grid {item!r} is not NAME=SPEC (e.g. mu_s=0.2:1.0:5)')
        name, spec = item.split('=', 1)
        name, spec = name.strip(), spec.strip()
        if name in given:
            raise ValueError(f'--grid {name} is given twice ({given[name]!r} and {spec!r}): '
                             f'give it once, e.g. --grid {name}={given[name]},{spec}')
        given[name] = spec
        axes.pop(name, None)             # the command line overrides the study file
        axes[name] = spec
    protocol = args.protocol or settings.get('protocol') or DEFAULT_PROTOCOL
    settle = args.settle_cycles if args.settle_cycles is not None else \
        settings.get('settle_cycles')
    max_cycles = args.max_cycles if args.max_cycles is not None else settings.get('max_cycles')
    if protocol in PROTOCOLS:
        if settle is None:
            settle = DEFAULT_SETTLE.get(protocol)
        if max_cycles is None and protocol == 'steady':
            max_cycles = DEFAULT_MAX_CYCLES
    params = load_param_file(args.params or settings.get('params') or default_config_path())
    robot, gait = robot_params_from(params), gait_params_from(params)
    from .study_grid import check_axis_name
    if args.resolution is not None and args.find is None:
        raise ValueError(f'--resolution = {args.resolution:g} is not allowed without --find '
                         'separation')
    parsed = []
    for name, spec in axes.items():
        check_axis_name(name)
        parsed.append(Axis(name, parse_spec(name, spec)))
    if args.resolution is not None:
        omega = next((a for a in parsed if a.name == OMEGA_AXIS),
                     Axis(OMEGA_AXIS, parse_spec(OMEGA_AXIS, DEFAULT_OMEGA_DEG)))
        parsed = [a for a in parsed if a.name != OMEGA_AXIS] + \
            [Axis(OMEGA_AXIS, study_search.search_grid(omega.values, args.resolution))]
    grid = StudyGrid(parsed, robot, gait)
    validate_protocol(protocol, grid.omega_deg, settle, max_cycles)
    if args.batch < 1:
        raise ValueError(f'--batch = {args.batch} is not allowed: must be >= 1')
    if args.jobs is not None and args.jobs < 1:
        raise ValueError(f'--jobs = {args.jobs} is not allowed: must be >= 1')
    if args.local_cluster is not None and args.local_cluster < 1:
        raise ValueError(f'--local-cluster = {args.local_cluster} is not allowed: must be >= 1')
    if args.scheduler is not None and not args.scheduler.startswith(('tcp://', 'tls://')):
        raise ValueError(f'--scheduler = {args.scheduler!r} is not allowed: give '
                         'tcp://HOST:PORT')
    out = check_output_dir(args.out)
    return Study(grid, protocol, settle, max_cycles, out, find=args.find)


def _runner(args) -> Runner:
    if args.scheduler:
        return Runner('scheduler', scheduler=args.scheduler)
    if args.local_cluster:
        return Runner('local-cluster', jobs=args.local_cluster)
    return Runner('pool', jobs=args.jobs or os.cpu_count() or 1)


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    out_existed = os.path.isdir(args.out)
    try:
        study = prepare(args)
        study.load_journal(args.resume)
    except (ValueError, OutputError) as error:
        parser.error(str(error))
    workers = args.local_cluster or (None if args.scheduler else
                                     (args.jobs or os.cpu_count() or 1))
    cost = study_results.estimate(study)
    print(study_results.cost_line(study, cost, workers), flush=True)
    if args.dry_run:
        if not out_existed and not os.listdir(study.out_dir):
            os.rmdir(study.out_dir)          # made by the output check: leave nothing
        return 0
    if cost['cells'] > MAX_CELLS_UNASKED and not args.yes:
        parser.error(f"{cost['cells']:,.0f} cells to run is more than "
                     f'{MAX_CELLS_UNASKED:,}: add --yes to run them (or --dry-run to see '
                     'the estimate only)')
    # SIGINT or SIGTERM sets the flag (the study stops after the cells in flight, the journal
    # whole); a second one raises KeyboardInterrupt (stop at once, below), and so does the
    # first one while connecting to --scheduler.
    stop = StopFlag().install()
    runner = None
    try:
        try:
            journal = study.open_journal(args.resume)
        except ValueError as error:
            parser.error(str(error))
        with journal:
            done_before = int(study.done.sum())
            if done_before:
                print(f'{parser.prog}: resuming, {done_before} of {study.grid.num_cells} cells '
                      'already done', flush=True)
            where = args.scheduler or 'the local cluster'
            stop.interrupt = bool(args.scheduler)
            try:
                if stop.interrupt and stop.requested:     # a stop signal before this block
                    raise KeyboardInterrupt
                runner = _runner(args)
                runner.wait_for_workers()
            except (OSError, TimeoutError) as error:
                print(f'{parser.prog}: {where}: cannot run tasks there: {type(error).__name__}: '
                      f"{str(error).splitlines()[0] if str(error) else ''}", file=sys.stderr)
                return 1
            except ImportError as error:
                print(f"{parser.prog}: {where}: needs Dask's distributed package "
                      f'(requirements-test.txt installs it): {error}', file=sys.stderr)
                return 1
            except KeyboardInterrupt:
                signum = stop.signal or signal.SIGINT
                print(f'{parser.prog}: stopped by {signal.Signals(signum).name} while '
                      f'connecting to {where}; nothing was run', file=sys.stderr)
                return 128 + signum
            finally:
                stop.interrupt = False
            try:
                stats = study.run(runner, journal, stop, progress=not args.no_progress,
                                  batch=args.batch)
            except StudyStopped as stopped:
                runner = None    # run() closed it
                name = signal.Signals(stopped.signum).name
                print(f'{parser.prog}: stopped by {name}: {stopped.done} of {stopped.total} '
                      'cells done '
                      f'(kept in {study.journal_path}); run again with --resume to finish',
                      flush=True)
                return 128 + stopped.signum
            except RuntimeError as error:
                print(f'{parser.prog}: {error}', file=sys.stderr)
                return 1
            except KeyboardInterrupt:    # a second Ctrl-C: stop at once, the journal is whole
                print(f'{parser.prog}: stopped at once: {int(study.done.sum())} of '
                      f'{study.grid.num_cells} cells done (kept in {study.journal_path}); '
                      'run again with --resume to finish', flush=True)
                return 128 + signal.SIGINT
        tables = study.write_results()
        for line in study_results.warnings(study, tables):
            print(line, file=sys.stderr)
        for line in study_results.run_summary(study, stats, runner) + \
                study_results.best_lines(study, tables):
            print(line)
        print(f'wrote {int(study.done.sum())} cells to '
              f"{os.path.join(study.out_dir, 'study.csv')}, separation.csv, best.csv, "
              f'{study_results.SEPARATION_FIGURE}')
        return 0
    finally:
        if runner is not None:
            runner.close(cancel=True)
        stop.restore()


if __name__ == '__main__':
    sys.exit(main())

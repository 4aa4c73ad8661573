"""
``snake-adapt``: the ground-adaptive gait in closed loop on a named scenario.

    snake-adapt --scenario constant|step|patches [--mu-s X] --engine model|ros --out DIR
                [--params FILE.yaml] [--cycles N] [--noise-pp SIGMA --seed S]
                [--strategy NAME] [--domain-id ID]

Scenarios are YAML files ``config/scenarios/NAME.yaml`` (or a path to such a file):

- ``constant``: uniform ground, μ_s from ``--mu-s`` (the documented cases 0.2, 0.6, 1.0;
  default 0.6), ω from 20°/s;
- ``step``: μ_s 0.8 → 0.3 → 0.9 at set sim times, changed through the simulator's
  ``mu_s``/``mu_k`` (``SnakeSimulation.set_robot`` on the model, a SetParameters call on
  ``snake_simulator`` as ``ros2 param set`` would on ROS);
- ``patches``: zones of μ_s 0.8 | 0.3 | 0.9 along world x (``friction_zones.*``).

μ_k = ``mu_k_ratio`` μ_s throughout (0.8, as the paper).  The robot starts at rest
with its nose at the origin, rotated so that it crawls toward +x: head-first motion
runs along −x_1 of F_1 and, for K_n = 1, along the chord from the tail to the nose,
so the start pose turns that chord onto +x (see ``crawl_pose``).

``--engine model`` runs the loop on ``SnakeSimulation`` + ``SerpenoidGait`` + the
gait's phase integral (``OmegaSchedule``) one undulation cycle at a time, as the nodes
do: a new ω is reached by the gait's smoothstep ramp of ``omega_ramp_time`` starting
``omega_lead_time`` after the command, and a cycle (2π of phase at the new ω) starts
when the ramp ends; the strategy sees every cycle
and judges the settle cycles itself.  ``--engine ros`` starts the installed
``simulator`` (paused until the others listen), ``gait`` and ``adaptation``
executables, with ``real_time_factor`` 5 (``--real-time-factor``), and records
``slip_factor``, ``gait/omega``, ``gait/omega_cmd``, ``odom`` and ``com``.

The summary and the dashed lines of the figure give the sweep's ω_sep by the ``steady``
protocol (``REFERENCE_PROTOCOL``) on a 2 % grid: the closed loop runs the gait cycle after
cycle, so the slip it meets is the steady one.  The ``rest`` protocol still has the start
from rest in its measured cycle, and its ω_sep comes out about 28 % lower.

Writes DIR/adapt.csv (one row per cycle, header ``CSV_COLUMNS``) and DIR/adapt.png;
``--engine ros`` also DIR/logs/ (each node's output and the parameter files it was given).
Progress on stderr; a summary per ground segment on stdout.  No rclpy at import.

This module is the CLI; the scenario schema is ``scenario``, the model loop
``closed_loop``, the ROS engine ``ros_engine`` and the CSV, figure and summary
``adapt_report``.
"""

from __future__ import annotations

import argparse
from dataclasses import replace
import math
import os
import sys

from .adapt_report import (first_hold_index, mean_com_speed, plot, reference_separations, summary,
                           write_csv)
from .closed_loop import (DEFAULT_DT, DEFAULT_GAIT_PERIOD, DEFAULT_LEAD_TIME, DEFAULT_PUBLISH_RATE,
                          DEFAULT_RAMP_TIME, noise_hook, run_model)
from .ros_cycles import ROS_REAL_TIME_FACTOR
from .scenario import build_strategy, load_scenario, positive_int, SCENARIOS
from ..model.gait import SerpenoidGait
from ..model.params import gait_params_from, robot_params_from
from ..model.validation import check_range
from ..nodes.parameters import default_config_path, load_param_file


# ----------------------------------------------------------------------- CLI


def build_parser() -> argparse.ArgumentParser:
    from ..nodes.startup import OneLineArgumentParser
    parser = OneLineArgumentParser(
        prog='snake-adapt', description='Run the ground-adaptive gait in closed loop on a '
        'named scenario and write DIR/adapt.csv and DIR/adapt.png.')
    parser.add_argument('--scenario', default=None,
                        help=f"{', '.join(SCENARIOS)} (config/scenarios/NAME.yaml) or a path")
    parser.add_argument('--mu-s', type=float, default=None,
                        help="uniform static friction for 'constant' (documented: 0.2, 0.6, "
                        "1.0; default: the scenario's, 0.6)")
    parser.add_argument('--engine', choices=('model', 'ros'), default='model',
                        help='model: the dynamics directly (fast); ros: the three installed '
                        'nodes (default model)')
    parser.add_argument('--out', default='adapt_out', help='output directory (default adapt_out)')
    parser.add_argument('--params', default=None,
                        help="ROS 2 parameter file for robot and gait (default: the package's "
                        'config/snake.yaml)')
    parser.add_argument('--cycles', type=int, default=None,
                        help="most cycles to run (default: the scenario's)")
    parser.add_argument('--noise-pp', type=float, default=0.0,
                        help='model engine: Gaussian noise (percentage points of slip) added '
                        'to what the strategy sees, to try its robustness (default 0)')
    parser.add_argument('--seed', type=int, default=0,
                        help='seed of --noise-pp (default 0)')
    parser.add_argument('--real-time-factor', type=float, default=ROS_REAL_TIME_FACTOR,
                        help="ros engine: the simulator's real_time_factor (default "
                        f'{ROS_REAL_TIME_FACTOR:g}; 0 = as fast as it can, which on a loaded '
                        'machine outruns the gait and adaptation nodes)')
    parser.add_argument('--domain-id', type=int, default=None,
                        help='ros engine: ROS_DOMAIN_ID (default: a free one from '
                        'domain_coordinator)')
    parser.add_argument('--strategy', default=None,
                        help="strategy name (default: the scenario's, ground_adaptive)")
    parser.add_argument('--no-reference', action='store_true',
                        help='skip the steady sweep that gives omega_sep for the figure and '
                        'summary')
    parser.add_argument('--no-progress', action='store_true', help='no progress bar')
    parser.add_argument('--bag', metavar='DIR', default=None,
                        help='also record the run as a rosbag2 bag (MCAP) in DIR, which '
                        'must not exist')
    parser.add_argument('--from-bag', metavar='DIR', default=None,
                        help='no run: rebuild adapt.csv and adapt.png in --out from a bag '
                        'that snake-adapt --bag recorded (either engine)')
    return parser


def main(argv=None) -> int:
    """
    Run ``snake-adapt``; returns the exit code.

    Checks everything (``--out`` last of the checks), runs, writes DIR/adapt.csv and
    DIR/adapt.png atomically; or, with ``--from-bag``, rebuilds them from a recorded bag.

    Every refusal is one line, exit code 2. A stop signal (``stop_signals.Stopped``,
    raised by the entry point's handlers) or Ctrl-C ends the run with one line: the
    cycles that finished are written (CSV and figure, without the reference sweep),
    the ROS engine's nodes are stopped, a bag being recorded is closed, and the exit
    code is 128 + the signal number (130 for Ctrl-C).
    """
    from ..nodes.stop_signals import Stopped
    from .sweep import SweepStopped

    rows: list = []
    stage, scenario, out, title = 'starting', None, None, ''
    try:
        from .output import OutputError, check_output_dir
        parser = build_parser()
        args = parser.parse_args(argv)
        if args.from_bag is not None:
            from .adapt_bag import replay_main
            return replay_main(parser, args)
        if args.scenario is None:
            parser.error('--scenario is required (unless --from-bag)')
        try:
            scenario = load_scenario(args.scenario, args.mu_s)
            if args.strategy:
                scenario = replace(scenario, strategy=args.strategy)
                build_strategy(scenario)
            if args.cycles is not None:
                scenario = replace(scenario, cycles=positive_int('--cycles', args.cycles))
            params = load_param_file(args.params or default_config_path())
            robot = robot_params_from(params)
            gait = gait_params_from(params)
            check_range('--noise-pp', args.noise_pp, 0.0, units='percentage points')
            dt = float(params.get('dt', DEFAULT_DT))
            ramp_time = float(params.get('omega_ramp_time', DEFAULT_RAMP_TIME))
            lead_time = float(params.get('omega_lead_time', DEFAULT_LEAD_TIME))
            if args.bag is not None:
                from ..nodes.bag import BagError, check_new_bag_dir
                try:
                    args.bag = check_new_bag_dir(args.bag, '--bag')
                except BagError as error:
                    raise ValueError(str(error)) from None
            # Last of the checks, so that refused input leaves no output directory behind.
            out = check_output_dir(args.out)
        except (OutputError, ValueError) as error:
            parser.error(str(error))
        title = (f'snake-adapt --scenario {scenario.name} --engine {args.engine}'
                 + (f' (mu_s = {scenario.mu_s:g})' if scenario.uniform else ''))
        stage = 'running'
        if args.engine == 'model':
            bag = None
            if args.bag is not None:
                from .adapt_bag import custom_data, ModelBagRecorder
                publish_rate = float(params.get('publish_rate', DEFAULT_PUBLISH_RATE))
                gait_period = float(params.get('publish_period', DEFAULT_GAIT_PERIOD))
                bag = ModelBagRecorder(args.bag, robot, SerpenoidGait(robot, gait),
                                       custom_data(args, 'model'), publish_rate=publish_rate,
                                       gait_period=gait_period, dt=dt)
            try:
                run_model(scenario, robot, gait, dt=dt, ramp_time=ramp_time,
                          lead_time=lead_time, progress=not args.no_progress,
                          measurement_hook=noise_hook(args.noise_pp, args.seed), rows=rows,
                          bag=bag)
            finally:
                if bag is not None:
                    bag.close()
        else:
            try:
                custom = None
                if args.bag is not None:
                    from .adapt_bag import custom_data
                    custom = custom_data(args, 'ros')
                from .ros_engine import run_ros
                run_ros(scenario, args.params, cycles=scenario.cycles, domain=args.domain_id,
                        real_time_factor=args.real_time_factor,
                        progress=not args.no_progress, rows=rows, bag=args.bag,
                        bag_custom_data=custom, log_dir=os.path.join(out, 'logs'))
            except (RuntimeError, ValueError) as error:
                print(f'snake-adapt: {error}', file=sys.stderr)
                return 1
        if not rows:
            print('snake-adapt: no complete cycle was recorded', file=sys.stderr)
            return 1
        stage = 'writing'
        write_csv(os.path.join(out, 'adapt.csv'), rows)
        stage = 'computing the reference separations'
        seps = {} if args.no_reference else reference_separations(
            robot, gait, scenario.course_mu_s(), scenario.mu_k_ratio)
        stage = 'writing'
        plot(rows, scenario, os.path.join(out, 'adapt.png'), seps, title=title)
    except (Stopped, KeyboardInterrupt, SweepStopped) as stop:
        # the reference sweep hands its stop signal on inside SweepStopped
        stop = stop.signal if isinstance(stop, SweepStopped) else stop
        return _stopped(stop, stage, rows, scenario, out, title)
    for line in summary(scenario, rows, seps):
        print(line)
    if len(rows) and first_hold_index(rows) is not None:
        tail = rows[first_hold_index(rows):]
        print(f'mean CoM speed from the first hold: {mean_com_speed(tail):.3f} m/s '
              f'over {len(tail)} cycles' if all(math.isfinite(r.com_speed) for r in tail)
              else f'{len(tail)} cycles from the first hold')
    print(f'wrote {len(rows)} cycles to {out}')
    return 0


def _stopped(stop, stage: str, rows, scenario, out, title: str) -> int:
    """
    Write the cycles that finished after a stop signal or Ctrl-C.

    Says so in one line and returns 128 + the signal number.
    """
    import signal as _signal
    signum = getattr(stop, 'signum', int(_signal.SIGINT))
    name = _signal.Signals(signum).name
    written = ''
    if rows and out and scenario is not None and stage != 'starting':
        try:
            write_csv(os.path.join(out, 'adapt.csv'), rows)
            plot(rows, scenario, os.path.join(out, 'adapt.png'), {},
                 title=f'{title} (stopped by {name} after {len(rows)} cycles)')
            written = f'; wrote the {len(rows)} cycles that finished to {out}'
        except (OSError, ValueError) as error:
            written = f'; could not write the {len(rows)} finished cycles ({error})'
    elif stage != 'starting':
        written = '; no cycle had finished, nothing written'
    else:
        written = '; nothing was run or written'
    print(f'snake-adapt: stopped by {name} while {stage}{written}', file=sys.stderr)
    return 128 + signum


if __name__ == '__main__':
    sys.exit(main())

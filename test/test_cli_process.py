"""
Start-up, command line and process handling of the installed executables.

Every test runs the real executables (lib/snake_ros/<name>, found through the ament
index as ``ros2 run`` finds them) on a domain of its own with loopback discovery,
and checks what a user sees: one line, the exit code, and that no process is left.
"""

import os
import signal
import subprocess
import sys
import time

import pytest

from ros_harness import executable_path, node_environment, reserved_domain, ros_session

pytestmark = pytest.mark.ros

ONE_LINE_TIMEOUT = 120.0      # s wall for an executable to refuse its start-up


def run_once(name, args, domain, timeout=ONE_LINE_TIMEOUT, cwd=None):
    """Run an executable to its end; (exit code, output lines)."""
    result = subprocess.run([str(executable_path(name)), *args], env=node_environment(domain),
                            stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, timeout=timeout, cwd=cwd)
    return result.returncode, result.stdout.decode(errors='replace').strip().splitlines()


# ------------------------------------------------------------------ processes


def _start_time(pid):
    """Start time (clock ticks) of a live, non-zombie process, or None."""
    try:
        with open(f'/proc/{pid}/stat') as stream:
            fields = stream.read().rsplit(')', 1)[1].split()
    except OSError:
        return None
    return None if fields[0] in ('Z', 'X') else int(fields[19])


def children_of(pid):
    """{child pid: start time} of the live children of ``pid``."""
    found = {}
    for entry in os.listdir('/proc'):
        if not entry.isdigit():
            continue
        try:
            with open(f'/proc/{entry}/stat') as stream:
                fields = stream.read().rsplit(')', 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid and fields[0] not in ('Z', 'X'):
            found[int(entry)] = int(fields[19])
    return found


def alive(processes):
    """Return the (pid, start time) pairs that still run (the same process, not a reused pid)."""
    return {pid: start for pid, start in processes.items() if _start_time(pid) == start}


def wait_until(predicate, timeout, what):
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f'timed out after {timeout} s waiting for {what}')
        time.sleep(0.05)


def catches(pid, signum):
    """
    Return True once process ``pid`` has a handler for ``signum``.

    Read from SigCgt of /proc/PID/status; False when that file cannot be read.
    """
    try:
        with open(f'/proc/{pid}/status') as stream:
            for line in stream:
                if line.startswith('SigCgt:'):
                    return bool(int(line.split()[1], 16) & (1 << (signum - 1)))
    except OSError:
        return False
    return False


# ------------------------------------------------------------------ snake-adapt --engine ros


def signal_once_handled(command, signum, timeout, **popen_options):
    """
    Start ``command`` on a domain of its own, signal it once its handlers are in.

    ``signum`` is sent as soon as the process catches SIGTERM (its own handlers are in);
    return (exit code, combined output).
    """
    with reserved_domain() as domain:
        process = subprocess.Popen(command, env=node_environment(domain),
                                   stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                   stderr=subprocess.STDOUT, **popen_options)
        try:
            wait_until(lambda: catches(process.pid, signal.SIGTERM) or
                       process.poll() is not None, 60.0, 'the handlers')
            process.send_signal(signum)
            out, _ = process.communicate(timeout=timeout)
        finally:
            if process.poll() is None:
                process.kill()
                process.wait()
    return process.returncode, out.decode(errors='replace')


def _start_adapt_ros(tmp_path, domain):
    log = open(tmp_path / 'snake-adapt.log', 'wb')
    process = subprocess.Popen(
        [str(executable_path('snake-adapt')), '--scenario', 'constant', '--engine', 'ros',
         '--cycles', '500', '--no-reference', '--no-progress', '--domain-id', str(domain),
         '--out', str(tmp_path / 'out')],
        env=node_environment(domain), stdin=subprocess.DEVNULL, stdout=log,
        stderr=subprocess.STDOUT)
    return process, log


@pytest.mark.parametrize('signum', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
@pytest.mark.slow
def test_snake_adapt_ros_stops_its_nodes_on_a_stop_signal(tmp_path, signum):
    with reserved_domain() as domain:
        process, log = _start_adapt_ros(tmp_path, domain)
        try:
            wait_until(lambda: len(children_of(process.pid)) >= 3 or process.poll() is not None,
                       120.0, 'simulator, gait and adaptation to start')
            nodes = children_of(process.pid)
            assert len(nodes) == 3, (tmp_path / 'snake-adapt.log').read_text()
            process.send_signal(signum)
            code = process.wait(timeout=90.0)
        finally:
            if process.poll() is None:
                process.kill()
                process.wait()
            log.close()
        text = (tmp_path / 'snake-adapt.log').read_text()
        wait_until(lambda: not alive(nodes), 30.0, f'the nodes to end (left: {alive(nodes)})')
    assert code == 128 + signum, text
    assert 'Traceback' not in text, text
    lines = [line for line in text.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith(
        f'snake-adapt: stopped by {signal.Signals(signum).name}'), text


@pytest.mark.slow
def test_snake_adapt_ros_nodes_die_with_it_even_on_sigkill(tmp_path):
    with reserved_domain() as domain:
        process, log = _start_adapt_ros(tmp_path, domain)
        try:
            wait_until(lambda: len(children_of(process.pid)) >= 3 or process.poll() is not None,
                       120.0, 'simulator, gait and adaptation to start')
            nodes = children_of(process.pid)
            assert len(nodes) == 3, (tmp_path / 'snake-adapt.log').read_text()
            process.kill()
            assert process.wait(timeout=30.0) == -signal.SIGKILL
        finally:
            if process.poll() is None:
                process.kill()
                process.wait()
            log.close()
        # prctl(PR_SET_PDEATHSIG): each node gets SIGTERM and ends by itself
        wait_until(lambda: not alive(nodes), 60.0, f'the orphaned nodes to end '
                   f'(left: {alive(nodes)})')


# ------------------------------------------------------------------ snake-adapt output


@pytest.mark.parametrize('engine', ['model', 'ros'])
@pytest.mark.parametrize('out', ['/proc/x', 'FILE', 'UNWRITABLE'])
def test_snake_adapt_refuses_a_bad_out_before_any_work(tmp_path, engine, out):
    if out == 'FILE':
        out = str(tmp_path / 'a_file')
        open(out, 'w').close()
    elif out == 'UNWRITABLE':
        if os.geteuid() == 0:
            out = '/proc/self/x'       # root can write anywhere else
        else:
            os.chmod(tmp_path, 0o500)
            out = str(tmp_path / 'sub')
    with reserved_domain() as domain:
        code, lines = run_once('snake-adapt', ['--scenario', 'constant', '--engine', engine,
                                               '--out', out, '--no-progress'], domain)
    assert code == 2, lines
    assert len(lines) == 1 and lines[0].startswith('snake-adapt: error: --out = '), lines
    assert 'not allowed' in lines[0]


def test_snake_adapt_stop_signal_keeps_the_finished_cycles(tmp_path):
    out = tmp_path / 'out'
    log = open(tmp_path / 'log', 'wb')
    with reserved_domain() as domain:
        process = subprocess.Popen(
            [str(executable_path('snake-adapt')), '--scenario', 'constant', '--engine',
             'model', '--cycles', '100000', '--no-progress', '--out', str(out)],
            env=node_environment(domain), stdout=log, stderr=subprocess.STDOUT)
        try:
            # until the entry point's handlers are in place and the model runs (--out is
            # made by the last check before the run; the imports before it take seconds
            # on a loaded machine)
            wait_until(lambda: catches(process.pid, signal.SIGTERM), 60.0, 'handlers')
            wait_until(out.exists, 60.0, 'the output directory')
            time.sleep(3.0)        # a few hundred cycles of the model
            process.send_signal(signal.SIGTERM)
            code = process.wait(timeout=60.0)
        finally:
            if process.poll() is None:
                process.kill()
                process.wait()
            log.close()
    text = (tmp_path / 'log').read_text()
    assert code == 128 + signal.SIGTERM, text
    assert 'Traceback' not in text
    lines = text.strip().splitlines()
    assert len(lines) == 1 and 'stopped by SIGTERM while running' in lines[0], text
    rows = (out / 'adapt.csv').read_text().strip().splitlines()
    assert rows[0] == ('time_s,omega_rad_s,celerity_m_s,v1x_m_s,slip_percent,mu_s_head,state,'
                       'winding_angle_rad,com_speed_m_s')
    assert 1 < len(rows) < 100001
    assert f'the {len(rows) - 1} cycles that finished' in lines[0]
    assert (out / 'adapt.png').stat().st_size > 10000
    assert not [p for p in os.listdir(out) if p.endswith('.tmp')]


@pytest.mark.parametrize('signum', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_snake_adapt_stop_signal_during_the_reference_sweep(tmp_path, signum):
    """A stop while the closing reference sweep runs: one line, 128 + signum, CSV and figure."""
    out = tmp_path / 'out'
    log = open(tmp_path / 'log', 'wb')
    # The step scenario with fifteen μ on its schedule (none reached in 3 cycles): the
    # reference sweep runs fifteen μ of about 180 steady cells (about 20 s here, against
    # 4 s for step's three), so the signal 1.5 s into it lands inside on any machine.
    scenario = tmp_path / 'many_mu.yaml'
    rows = [f'  - {{time_s: {1000.0 + i}, mu_s: {0.3 + 0.05 * i:.2f}}}' for i in range(14)]
    schedule = '\n'.join(rows)
    scenario.write_text(f'name: many_mu\nmu_s: 0.8\nmu_k_ratio: 0.8\nschedule:\n{schedule}\n'
                        'omega_start_deg_s: 20.0\nduration_s: 2000.0\ncycles: 400\n'
                        'strategy: ground_adaptive\nstrategy_params: {}\n')
    with reserved_domain() as domain:
        process = subprocess.Popen(
            [str(executable_path('snake-adapt')), '--scenario', str(scenario), '--engine',
             'model', '--cycles', '3', '--no-progress', '--out', str(out)],
            env=node_environment(domain), stdout=log, stderr=subprocess.STDOUT)
        try:
            # adapt.csv is written just before the reference sweep
            wait_until(lambda: (out / 'adapt.csv').exists() or process.poll() is not None,
                       120.0, 'adapt.csv')
            assert process.poll() is None, (tmp_path / 'log').read_text()
            time.sleep(1.5)        # into the sweep (its warm-up or its cells)
            assert process.poll() is None, (tmp_path / 'log').read_text()
            process.send_signal(signum)
            code = process.wait(timeout=60.0)
        finally:
            if process.poll() is None:
                process.kill()
                process.wait()
            log.close()
    text = (tmp_path / 'log').read_text()
    assert code == 128 + signum, text
    assert 'Traceback' not in text, text
    lines = text.strip().splitlines()
    assert len(lines) == 1, text
    assert lines[0].startswith(f'snake-adapt: stopped by {signal.Signals(signum).name} while '
                               'computing the reference separations; wrote the 3 cycles'), text
    assert len((out / 'adapt.csv').read_text().strip().splitlines()) == 1 + 3
    assert (out / 'adapt.png').stat().st_size > 10000
    assert not [p for p in os.listdir(out) if p.endswith('.tmp')]


# ------------------------------------------------------------------ node start-up


BAD_START_UPS = [
    ('simulator', ['--ros-args', '-p', 'mu_s:=-3.0'], 1,
     'mu_s=-3.0 is out of range; allowed [0, 10]'),
    ('simulator', ['--ros-args', '-p', 'num_modules:=1'], 1,
     'num_modules=1 is out of range; allowed [2, 200]'),
    ('simulator', ['--ros-args', '-p', 'mu_s:=abc'], 1,
     "mu_s='abc' is not allowed: must be a number"),
    ('simulator', ['--ros-args', '--params-file', '/nonexistent.yaml'], 2,
     "ROS arguments refused: Failed to parse ROS arguments: Couldn't parse params file: "
     "'--params-file /nonexistent.yaml'"),
    ('simulator', ['--ros-args', '-p', 'friction_zones.x_bounds:=[1.0]',
                   '-p', 'friction_zones.mu_s:=[0.5]'], 1, 'friction_zones.mu_s has 1 entries'),
    ('simulator', ['--ros-args', '-p', 'mu_s:=0.3'], 1, 'mu_k = 0.48 is not allowed'),
    ('gait', ['--ros-args', '-p', 'omega:=0.0'], 1, 'omega=0.0 is out of range'),
    ('adaptation', ['--ros-args', '-p', 'strategy:=bogus'], 1,
     "strategy = 'bogus' is not allowed: must be one of"),
    ('bringup', ['--ros-args', '-p', 'mu_s:=-3.0'], 1, 'mu_s=-3.0 is out of range'),
    ('bringup', ['--ros-args', '--params-file', '/nonexistent.yaml'], 2,
     "Couldn't parse params file"),
    ('simulator', ['--foo'], 2, 'unrecognized arguments: --foo'),
    ('gait', ['-p', 'omega:=2.0'], 2, 'ROS arguments go after --ros-args'),
    ('bringup', ['-p', 'mu_s:=0.3'], 2, 'ROS arguments go after --ros-args'),
    ('bringup', ['--foo'], 2, 'unrecognized arguments: --foo'),
    ('bringup', ['--record', '/nonexistent/bag'], 2, '/nonexistent is not a directory'),
    ('adaptation', ['--ros-args', '-p', 'enabled'], 2,
     "Couldn't parse parameter override rule: '-p enabled'"),
]


@pytest.mark.parametrize('name, args, expected_code, expected', BAD_START_UPS,
                         ids=[f'{n} {" ".join(a)}' for n, a, _, _ in BAD_START_UPS])
def test_a_bad_start_up_ends_in_one_line(name, args, expected_code, expected):
    with reserved_domain() as domain:
        code, lines = run_once(name, args, domain)
    assert code == expected_code, lines
    assert len(lines) == 1, lines
    assert lines[0].startswith(f'{name}: ') and expected in lines[0], lines


@pytest.mark.parametrize('name', ['simulator', 'gait', 'adaptation', 'bringup'])
def test_help_prints_the_usage_and_starts_nothing(name):
    with reserved_domain() as domain:
        code, lines = run_once(name, ['--help'], domain)
    assert code == 0, lines
    assert lines[0].startswith(f'usage: {name}'), lines
    assert '--ros-args' in '\n'.join(lines)
    assert not any('[INFO]' in line for line in lines), lines


def _wait_for_output(proc, text, timeout=60.0):
    deadline = time.monotonic() + timeout
    while text not in proc.output(100000):
        assert proc.alive(), proc.output()
        assert time.monotonic() < deadline, f'no {text!r} in:\n{proc.output()}'
        time.sleep(0.05)
    return proc.output(100000)


def test_integers_are_taken_for_double_parameters(tmp_path):
    params = tmp_path / 'ints.yaml'
    params.write_text('snake_simulator:\n  ros__parameters:\n    mu_s: 1\n    mu_k: 1\n'
                      '    friction_zones:\n      x_bounds: [1]\n      mu_s: [1, 2]\n'
                      '      mu_k: [0, 1]\n')
    with ros_session() as ros:
        from_file = ros.start('simulator', label='ints_file',
                              ros_args=('--params-file', str(params)))
        from_cli = ros.start('gait', label='ints_cli', ros_args=('-p', 'omega:=2',
                                                                 '-p', 'horizon:=3'))
        sim = ros.parameters('snake_simulator')
        assert sim.get('mu_s', 'mu_k') == [1.0, 1.0]
        assert all(type(v) is float for v in sim.get('mu_s', 'mu_k'))
        gait = ros.parameters('snake_gait')
        assert gait.get('omega', 'horizon') == [2.0, 3.0]
        assert type(gait.get_one('omega')) is float
        # and live, as `ros2 param set /snake_gait omega 3` sends it
        assert gait.set('omega', 3).successful
        assert gait.get_one('omega') == 3.0 and type(gait.get_one('omega')) is float
        text = _wait_for_output(from_file, 'in force')
        assert 'mu_s=1.0' in text and 'mu_k=1.0' in text
        for proc in (from_file, from_cli):
            assert proc.stop() == 0, proc.output()


def test_ignored_settings_are_named_with_the_nearest_declared_name(tmp_path):
    params = tmp_path / 'typo.yaml'
    params.write_text('snake_simulatr:\n  ros__parameters:\n    mu_s: 0.2\n')
    with ros_session() as ros:
        proc = ros.start('simulator', label='typo', ros_args=(
            '--params-file', str(params), '-p', 'mu_ss:=0.3', '-p', 'real_time_factor:=2'))
        text = _wait_for_output(proc, 'in force')
        assert ("section 'snake_simulatr' applies to no snake_ros node and is ignored; "
                "did you mean 'snake_simulator'?") in text
        assert "parameter 'mu_ss' is not a parameter of snake_simulator " \
               "and is ignored; did you mean 'mu_s'?" in text
        # the settings in force, at start-up
        assert 'mu_s=0.6' in text and 'mu_k=0.48' in text and 'real_time_factor=2.0' in text
        assert proc.stop() == 0, proc.output()


def test_bringup_applies_a_global_parameter_and_names_an_unknown_one():
    with ros_session() as ros:
        proc = ros.start('bringup', label='bringup_global', ros_args=(
            '-p', 'mu_s:=0.9', '-p', 'mu_k:=0.5', '-p', 'omegaa:=1.0'))
        text = _wait_for_output(proc, 'snake_adaptation in force')
        sim = ros.parameters('snake_simulator')
        assert sim.get('mu_s', 'mu_k') == [0.9, 0.5]     # not config/snake.yaml's 0.6, 0.48
        assert text.count("parameter 'omegaa'") == 1, text
        assert "parameter 'omegaa' is not a parameter of any node of this process and is " \
               "ignored; did you mean 'omega'?" in text
        assert 'omega=1.74533 rad/s (100 deg/s)' in text
        assert proc.stop() == 0, proc.output()


@pytest.mark.parametrize('name', ['bringup', 'snake-sweep'])
def test_an_executable_run_without_the_environment_says_what_to_source(tmp_path, name):
    result = subprocess.run([str(executable_path(name)), '--help'], cwd=tmp_path,
                            env={'PATH': '/usr/bin:/bin', 'HOME': str(tmp_path)},
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 1, result
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f'{name}: '), lines
    assert 'source the workspace first: . install/setup.bash' in lines[0], lines
    assert result.stdout == ''


# ------------------------------------------------------------------ watch_it_move.py

WATCH = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), 'scripts',
                     'watch_it_move.py')
TRACKED_FIGURE = os.path.join(os.path.dirname(WATCH), '..', 'docs', 'figures',
                              'watch_it_move.png')


def run_watch(args, domain, timeout=180.0, cwd=None):
    result = subprocess.run([sys.executable, WATCH, *args], env=node_environment(domain),
                            stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, timeout=timeout, cwd=cwd)
    return result.returncode, result.stdout.decode(errors='replace').strip().splitlines()


@pytest.mark.parametrize('out', ['/proc/x/a.png', 'DIR', 'a.txt'])
def test_watch_it_move_refuses_a_bad_out_before_any_work(tmp_path, out):
    out = str(tmp_path) if out == 'DIR' else out
    with reserved_domain() as domain:
        code, lines = run_watch(['--out', out, '--start-bringup'], domain, cwd=tmp_path)
    assert code == 2, lines
    assert len(lines) == 1 and lines[0].startswith('watch_it_move: error: --out'), lines


def test_watch_it_move_without_a_bringup_says_so_in_one_line(tmp_path):
    with reserved_domain() as domain:
        code, lines = run_watch(['--wait', '2'], domain, cwd=tmp_path)
    assert code == 1, lines
    assert lines == [f'watch_it_move: no module_poses on ROS_DOMAIN_ID={domain} within 2 s: '
                     'start bringup first (install/snake_ros/lib/snake_ros/bringup) or pass '
                     '--start-bringup'], lines
    assert not os.listdir(tmp_path)


def test_watch_it_move_records_a_running_bringup_on_its_domain(tmp_path):
    tracked = os.stat(TRACKED_FIGURE).st_mtime_ns if os.path.exists(TRACKED_FIGURE) else None
    with ros_session() as ros:
        bringup = ros.start('bringup', label='watched', ros_args=(
            '-p', 'snake_simulator:real_time_factor:=4.0'))
        code, lines = run_watch(['--cycles', '1'], ros.domain, cwd=tmp_path)
        assert bringup.alive(), bringup.output()      # it does not stop someone else's bringup
        assert bringup.stop() == 0
    assert code == 0, lines
    assert lines[-1].startswith(f'wrote {tmp_path / "watch_it_move.png"} from '), lines
    assert (tmp_path / 'watch_it_move.png').stat().st_size > 10000
    if tracked is not None:
        assert os.stat(TRACKED_FIGURE).st_mtime_ns == tracked     # the tracked one untouched


@pytest.mark.parametrize('signum', [signal.SIGINT, signal.SIGTERM])
def test_watch_it_move_stop_signal_during_start_up_is_clean(tmp_path, signum):
    returncode, text = signal_once_handled([sys.executable, WATCH, '--start-bringup'], signum,
                                           90.0, cwd=tmp_path)
    assert returncode == 0, text
    assert 'Traceback' not in text, text
    lines = text.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(
        f'watch_it_move: stopped by {signal.Signals(signum).name}'), text


if __name__ == '__main__':
    sys.exit(pytest.main([__file__, '-v']))

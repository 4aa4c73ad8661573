"""
The installed ``sweep`` executable as a user meets it (subprocesses, no ROS).

- a bad ``--out`` (an existing file, a path under a file, /proc/x) is refused in one line
  before any work, as are a grid that would need terabytes (``--omega-deg 1e-6``) and an
  empty list entry;
- SIGINT or SIGTERM during start-up, during the run and while writing stops the sweep
  with one line, exit code 128 + signal, no traceback, no worker left behind; what is
  written is whole (complete μ curves, atomic files, no temporary files).
"""

import csv
import os
import re
import signal
import subprocess
import sys
import threading
import time

import pytest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from ros_harness import executable_path  # noqa: E402

pytestmark = pytest.mark.ros

DEADLINE = 120.0         # s, generous: the machine is shared


def _sweep():
    return executable_path('sweep')


def _run(argv, timeout=DEADLINE):
    return subprocess.run([_sweep(), *argv], capture_output=True, text=True, timeout=timeout)


def _lines(text):
    return [line for line in text.strip().splitlines() if line.strip()]


class Sweep:
    """A sweep process whose stderr is read as it comes (to see the progress bar)."""

    def __init__(self, argv, env=None, command=None):
        self.process = subprocess.Popen(command or [_sweep(), *argv], stdout=subprocess.PIPE,
                                        stderr=subprocess.PIPE, env=env)
        self.stderr = b''
        self.stdout = b''
        self._readers = [threading.Thread(target=self._read, args=(name,), daemon=True)
                         for name in ('stdout', 'stderr')]
        for reader in self._readers:
            reader.start()

    def _read(self, name):
        stream = getattr(self.process, name)
        while True:
            chunk = stream.read1(4096)
            if not chunk:
                return
            setattr(self, name, getattr(self, name) + chunk)

    def wait_for(self, predicate, what, timeout=DEADLINE):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if predicate(self):
                return
            if self.process.poll() is not None:
                pytest.fail(f'sweep ended before {what}: {self.stderr.decode()[-2000:]}')
            time.sleep(0.005)
        self.process.kill()
        pytest.fail(f'no {what} within {timeout} s')

    def children(self):
        try:
            with open(f'/proc/{self.process.pid}/task/{self.process.pid}/children') as stream:
                return [int(pid) for pid in stream.read().split()]
        except OSError:
            return []

    def handles_sigterm(self):
        """
        Return whether the sweep's own SIGTERM handler is installed.

        Python alone does not catch SIGTERM, so a caught SIGTERM is the sweep's handler.
        """
        try:
            with open(f'/proc/{self.process.pid}/status') as stream:
                caught = next(line for line in stream if line.startswith('SigCgt:'))
        except (OSError, StopIteration):
            return False
        return bool(int(caught.split()[1], 16) & (1 << (signal.SIGTERM - 1)))

    def finish(self, timeout=DEADLINE):
        """Wait for the exit; (exit code, stdout, stderr)."""
        try:
            self.process.wait(timeout)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()
            pytest.fail(f'sweep did not exit within {timeout} s')
        for reader in self._readers:
            reader.join(30.0)
        assert not any(r.is_alive() for r in self._readers), \
            "the sweep's output pipes stay open after it exited: a worker outlived it"
        self.process.stdout.close()
        self.process.stderr.close()
        return self.process.returncode, self.stdout.decode(), self.stderr.decode()


def _assert_gone(pids, timeout=30.0):
    deadline = time.monotonic() + timeout
    alive = list(pids)
    while alive and time.monotonic() < deadline:
        alive = [pid for pid in alive if os.path.exists(f'/proc/{pid}')
                 and not _is_zombie(pid)]
        time.sleep(0.05)
    assert not alive, f'worker processes left behind: {alive}'


def _is_zombie(pid):
    try:
        with open(f'/proc/{pid}/stat') as stream:
            return stream.read().split(')')[-1].split()[0] == 'Z'
    except OSError:
        return True


def _rows(path):
    with open(path, newline='') as stream:
        return list(csv.DictReader(stream))


def _assert_whole(out, grid_size):
    """Whatever is in ``out`` is complete: every μ with its whole curve, in both CSVs."""
    names = sorted(os.listdir(out))
    assert not [n for n in names if n.startswith('.')], f'temporary files left: {names}'
    if 'sweep.csv' not in names:
        assert 'separation.csv' not in names
        return []
    rows = _rows(os.path.join(out, 'sweep.csv'))
    mus = sorted({r['mu_s'] for r in rows})
    for mu in mus:
        assert sum(r['mu_s'] == mu for r in rows) == grid_size, f'partial curve for mu {mu}'
    assert sorted(r['mu_s'] for r in _rows(os.path.join(out, 'separation.csv'))) == mus
    return mus


# ----------------------------------------------------------------- bad --out and input


@pytest.mark.parametrize('kind', ['file', 'under_file', 'proc'])
def test_bad_out_is_refused_in_one_line_before_any_work(tmp_path, kind):
    existing = tmp_path / 'results.txt'
    existing.write_text('keep me\n')
    out = {'file': existing, 'under_file': existing / 'sub', 'proc': '/proc/x'}[kind]
    # a grid that would take hours (past the deadline of _run): the check must come first
    result = _run(['--protocol', 'steady', '--omega-deg', '1:3000:10000', '--out', str(out)])
    assert result.returncode == 2
    err = _lines(result.stderr)
    assert len(err) == 1 and '--out' in err[0] and str(out) in err[0], result.stderr
    assert 'Traceback' not in result.stderr and result.stdout == ''
    assert existing.read_text() == 'keep me\n'


@pytest.mark.parametrize('argv, words', [
    (['--omega-deg', '1e-6'], '[1, 36000] deg/s'),
    (['--mu-s', '0.2,,0.4'], 'empty entry'),
    (['--protocol', 'ramp', '--max-cycles', '3'], '--max-cycles'),
    (['--bogus'], 'unrecognized arguments: --bogus'),
    (['--jobs', 'two'], '--jobs'),
])
def test_bad_input_is_one_line_without_traceback(tmp_path, argv, words):
    result = _run(argv + ['--out', str(tmp_path / 'o')])
    assert result.returncode == 2
    err = _lines(result.stderr)
    assert len(err) == 1 and words in err[0] and err[0].startswith('sweep: error:'), \
        result.stderr
    assert not (tmp_path / 'o').exists()


def test_a_small_sweep_runs_and_prints_its_protocol(tmp_path):
    result = _run(['--mu-s', '0.6', '--omega-deg', '100,300,500', '--out', str(tmp_path),
                   '--no-progress'])
    assert result.returncode == 0, result.stderr
    assert result.stderr == ''
    assert 'omega_sep (ramp) =' in result.stdout and '(ramp protocol)' in result.stdout
    assert _assert_whole(str(tmp_path), 3) == ['0.6']


# --------------------------------------------------------------------------- signals


@pytest.mark.parametrize('signum', [signal.SIGINT, signal.SIGTERM])
def test_signal_as_soon_as_the_handler_is_in_is_one_line(tmp_path, signum):
    """Sent as soon as the sweep's stop flag is in place, before any cell is done."""
    run = Sweep(['--out', str(tmp_path / 'o'), '--no-progress'])
    run.wait_for(Sweep.handles_sigterm, 'stop-signal handler', timeout=DEADLINE)
    run.process.send_signal(signum)
    code, stdout, stderr = run.finish()
    assert code == 128 + signum, stderr
    lines = _lines(stderr)
    assert len(lines) == 1 and lines[0].startswith(
        f'sweep: stopped by {signal.Signals(signum).name}') and \
        'before any mu_s value was complete' in lines[0], lines
    assert stdout == ''
    assert not (tmp_path / 'o' / 'sweep.csv').exists()
    assert not (tmp_path / 'o' / 'separation.csv').exists()


def _ramp_argv(out, mus):
    # jobs 1, low ω: each μ takes a while, so a signal lands between two of them
    return ['--mu-s', ','.join(str(m) for m in mus), '--omega-deg', '2,3,4', '--jobs', '1',
            '--out', str(out)]


@pytest.mark.parametrize('signum', [signal.SIGINT, signal.SIGTERM])
def test_signal_during_the_run_keeps_the_completed_mu_values(tmp_path, signum):
    out = tmp_path / 'o'
    mus = [0.2, 0.4, 0.6, 0.8, 1.0]
    run = Sweep(_ramp_argv(out, mus))
    # the progress bar counts cycles: 3 per μ; wait until the first μ is done
    run.wait_for(lambda r: any(f' {n}/15 ' in r.stderr.decode() for n in range(4, 12)),
                 'the first mu to complete')
    run.process.send_signal(signum)
    code, stdout, stderr = run.finish()
    assert code == 128 + signum, stderr
    assert 'Traceback' not in stderr
    message = stderr.replace('\r', '\n').strip().splitlines()[-1]
    assert message.startswith(f'sweep: stopped by {signal.Signals(signum).name} (ramp); '
                              'wrote the ')
    done = _assert_whole(str(out), 3)
    assert 1 <= len(done) < len(mus)
    assert f'{len(done)} of {len(mus)} mu_s values' in message
    assert not [n for n in os.listdir(out) if n.endswith('.png')]


@pytest.mark.parametrize('moment', ['workers_starting', 'running'])
def test_parallel_sweep_stops_its_workers(tmp_path, moment):
    """
    SIGTERM early or mid-work: the sweep ends with one line and no worker outlives it.

    The signal comes as soon as the workers exist (the pool may still be starting), or
    while they work.
    """
    out = tmp_path / 'o'
    run = Sweep(['--protocol', 'steady', '--mu-s', '0.2,0.6', '--omega-deg', '1:3000:200',
                 '--jobs', '2', '--out', str(out)])
    if moment == 'workers_starting':
        run.wait_for(lambda r: len(r.children()) >= 1, 'a worker')
    else:
        def working(r):
            return len(r.children()) >= 2 and re.search(rb' [1-9][0-9]*/400 ', r.stderr)
        run.wait_for(working, 'two workers at work')
    workers = run.children()
    run.process.send_signal(signal.SIGTERM)
    deadline = time.monotonic() + DEADLINE
    while run.process.poll() is None and time.monotonic() < deadline:
        workers = sorted(set(workers) | set(run.children()))
        time.sleep(0.002)
    code, _, stderr = run.finish()
    assert code == 128 + signal.SIGTERM and 'Traceback' not in stderr, stderr
    _assert_gone(workers)
    assert stderr.replace('\r', '\n').strip().splitlines()[-1].startswith(
        'sweep: stopped by SIGTERM (steady)')
    _assert_whole(str(out), 200)


def test_signals_at_many_moments_never_leave_a_traceback_or_a_partial_file(tmp_path):
    """
    SIGINT/SIGTERM at spread-out times over whole runs: no traceback, no partial file.

    With --no-progress, stderr is the single stop line, or empty when the run finished
    first.
    """
    argv = ['--mu-s', '0.2,0.6,1.0', '--omega-deg', '2:600:31', '--no-progress']
    outcomes = set()
    for i, delay in enumerate((0.3, 0.9, 1.8, 3.5)):
        out = tmp_path / f'o{i}'
        signum = (signal.SIGINT, signal.SIGTERM)[i % 2]
        run = Sweep(argv + ['--jobs', str(1 + i % 2), '--out', str(out)])
        # Moments counted from the sweep's own handlers: before them (the interpreter and
        # the generated entry script, ~50 ms idle, longer under load) Python's default
        # applies, as the README says.
        run.wait_for(Sweep.handles_sigterm, 'the stop handlers')
        time.sleep(delay)
        run.process.send_signal(signum)
        code, stdout, stderr = run.finish()
        assert 'Traceback' not in stderr, stderr
        lines = _lines(stderr)
        if code == 0:
            assert lines == [] and 'wrote 93 cells' in stdout
            outcomes.add('finished')
        else:
            assert code == 128 + signum and len(lines) == 1, stderr
            assert lines[0].startswith(f'sweep: stopped by {signal.Signals(signum).name}')
            outcomes.add('stopped')
        if out.exists():
            _assert_whole(str(out), 31)
    assert 'stopped' in outcomes


WRITE_SLOWLY = """
import sys, time
import snake_ros.tools.sweep as sweep
original = sweep.write_csv_atomic
def slow(path, columns, rows):
    rows = list(rows)
    sys.stderr.write("WRITING\\n"); sys.stderr.flush()
    time.sleep(1.0)
    original(path, columns, rows)
sweep.write_csv_atomic = slow
sys.argv[0] = "sweep"
sys.exit(sweep.main(sys.argv[1:]))
"""


def test_signal_while_writing_finishes_the_csvs_and_says_so(tmp_path):
    out = tmp_path / 'o'
    run = Sweep([], command=[sys.executable, '-c', WRITE_SLOWLY, '--mu-s', '0.6',
                             '--omega-deg', '100,300', '--no-progress', '--out', str(out)])
    run.wait_for(lambda r: b'WRITING' in r.stderr, 'the CSV writing')
    run.process.send_signal(signal.SIGINT)
    code, stdout, stderr = run.finish()
    assert code == 130 and 'Traceback' not in stderr, stderr
    lines = [line for line in _lines(stderr) if line != 'WRITING']
    assert len(lines) == 1 and 'while writing' in lines[0] and 'are complete' in lines[0]
    assert _assert_whole(str(out), 2) == ['0.6']
    assert not [n for n in os.listdir(out) if n.endswith('.png')]


def test_a_stopped_steady_sweep_keeps_its_cells_and_resume_finishes(tmp_path):
    """Ctrl-C mid-run: the finished cells stay in the study journal; --resume ends the run."""
    out = tmp_path / 'o'
    argv = ['--protocol', 'steady', '--mu-s', '0.2,0.6', '--omega-deg', '20:1000:40',
            '--jobs', '2', '--no-progress']
    run = Sweep(argv + ['--out', str(out)])
    journal = out / 'journal.csv'

    def cells_kept(_):
        return journal.exists() and len(journal.read_text().splitlines()) >= 6
    run.wait_for(cells_kept, 'finished cells in the journal')
    run.process.send_signal(signal.SIGINT)
    code, _, stderr = run.finish()
    assert code == 130 and 'Traceback' not in stderr, stderr
    message = _lines(stderr)[-1]
    assert message.startswith('sweep: stopped by SIGINT (steady)') and '--resume' in message
    done, total = re.search(r'(\d+) of (\d+) cells kept in', message).groups()
    assert 5 <= int(done) < int(total) == 80
    assert len(journal.read_text().splitlines()) == int(done) + 1
    refused = _run(argv + ['--out', str(out)])
    assert refused.returncode == 2 and len(_lines(refused.stderr)) == 1
    assert '--resume' in refused.stderr
    resumed = _run(argv + ['--out', str(out), '--resume'])
    assert resumed.returncode == 0, resumed.stderr
    whole = _run(argv + ['--out', str(tmp_path / 'whole')])
    assert whole.returncode == 0, whole.stderr
    for name in ('sweep.csv', 'separation.csv'):
        assert (out / name).read_bytes() == (tmp_path / 'whole' / name).read_bytes(), name
    assert not journal.exists()

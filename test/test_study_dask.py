"""
The ``study`` tool on a real Dask cluster, started and stopped here.

The cluster is ``dask scheduler`` and two ``dask worker`` processes on 127.0.0.1 (free
ports picked at run time).

Shows: the same bits as the embedded pool (and a LocalCluster); SIGINT mid-study stops
cleanly with one line and ``--resume`` finishes it to the uninterrupted result; a worker
killed mid-study has its tasks rerun by Dask and the study completes.
"""

import contextlib
import http.server
import os
import signal
import socket
import socketserver
import subprocess
import sys
import threading
import time

import pytest

from snake_ros.tools import study

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DASK = os.path.join(os.path.dirname(sys.executable), 'dask')
START_TIMEOUT = 120.0    # s, for the cluster to come up on 2 shared cores
RUN_TIMEOUT = 120.0      # s, for one small study
TINY = ['--grid', 'mu_s=0.3,0.6', '--grid', 'wave_number=1,2',
        '--grid', 'omega_deg=100:1300:4', '--protocol', 'rest', '--no-progress']
# Cells of ~0.1 s each (7 cycles at 20-40 deg/s), so that a study lasts long enough to be
# interrupted or to lose a worker in the middle.
SLOW = ['--grid', 'mu_s=0.3,0.6', '--grid', 'omega_deg=20:40:12', '--protocol', 'rest',
        '--settle-cycles', '6', '--no-progress']


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.bind(('127.0.0.1', 0))
        return probe.getsockname()[1]


def _env() -> dict:
    env = dict(os.environ, PYTHONUNBUFFERED='1')
    env['PYTHONPATH'] = REPO + os.pathsep + env.get('PYTHONPATH', '')
    return env


class DaskCluster:
    """A scheduler and two workers (one thread each, no nanny) bound to 127.0.0.1."""

    def __init__(self, tmp):
        self.tmp = tmp
        self.port = _free_port()
        self.address = f'tcp://127.0.0.1:{self.port}'
        self.killed = set()
        self.logs = {}
        self.scheduler = None
        self.workers = []
        try:
            self._start_all()
        except BaseException:
            self.stop()
            raise

    def _start_all(self):
        self.scheduler = self._start('scheduler', [
            DASK, 'scheduler', '--host', '127.0.0.1', '--port', str(self.port),
            '--no-dashboard', '--dashboard-address', '127.0.0.1:0', '--no-show'])
        self.workers += [self._start(f'worker{i}', [
            DASK, 'worker', self.address, '--host', '127.0.0.1', '--nthreads', '1',
            '--no-nanny', '--no-dashboard', '--dashboard-address', '127.0.0.1:0',
            '--name', f'w{i}', '--memory-limit', '0',
            '--local-directory', str(self.tmp / f'w{i}'), '--death-timeout', '60'])
            for i in range(2)]
        self.wait_for_workers(2)
        # Compile (or load) the kernels on both workers now, so that a cold worker cannot
        # sit out the start of a study.
        from distributed import Client
        from snake_ros.tools.study_exec import warm_up
        with Client(self.address, timeout=f'{START_TIMEOUT:.0f}s') as client:
            client.run(warm_up)

    def _start(self, name, command):
        log = open(self.tmp / f'{name}.log', 'w+')
        self.logs[name] = log
        return subprocess.Popen(command, env=_env(), stdout=log, stderr=subprocess.STDOUT,
                                cwd=str(self.tmp))

    def wait_for_workers(self, count):
        from distributed import Client
        deadline = time.monotonic() + START_TIMEOUT
        with Client(self.address, timeout=f'{START_TIMEOUT:.0f}s') as client:
            while len(client.nthreads()) < count:
                for proc in [self.scheduler] + self.workers:
                    assert proc.poll() is None, self.log_text()
                assert time.monotonic() < deadline, 'workers did not join: ' + self.log_text()
                time.sleep(0.1)

    def kill_worker(self, index):
        self.workers[index].send_signal(signal.SIGKILL)
        self.workers[index].wait(timeout=30.0)
        self.killed.add(index)

    def log_text(self, name=None):
        texts = []
        for key, log in self.logs.items():
            if name in (None, key):
                log.flush()
                log.seek(0)
                texts.append(f'--- {key}\n{log.read()}')
        return '\n'.join(texts)

    def stop(self):
        """SIGTERM to every process; each must exit on its own, with status 0."""
        codes = {}
        procs = [(f'worker{i}', p) for i, p in enumerate(self.workers) if i not in self.killed]
        if self.scheduler is not None:
            procs.append(('scheduler', self.scheduler))
        for name, proc in procs:
            if proc.poll() is None:
                proc.send_signal(signal.SIGTERM)
            try:
                codes[name] = proc.wait(timeout=30.0)
            except subprocess.TimeoutExpired:
                proc.kill()
                codes[name] = proc.wait(timeout=10.0)
        for i in self.killed:
            codes[f'worker{i}'] = self.workers[i].returncode
        for log in self.logs.values():
            log.close()
        return codes


@pytest.fixture(scope='module')
def cluster(tmp_path_factory):
    tmp = tmp_path_factory.mktemp('dask')
    running = DaskCluster(tmp)
    yield running
    codes = running.stop()
    for name, code in codes.items():
        expected = -signal.SIGKILL if name.startswith('worker') and \
            int(name[-1]) in running.killed else 0
        assert code == expected, f'{name} exited with {code}'


@pytest.fixture(scope='module')
def references(tmp_path_factory):
    """Return the embedded pool's results for TINY and SLOW: what every mode must reproduce."""
    out = {}
    for name, args in (('tiny', TINY), ('slow', SLOW)):
        path = tmp_path_factory.mktemp(f'ref_{name}')
        assert study.main(args + ['--out', str(path), '--jobs', '2']) == 0
        out[name] = path
    return out


def _study_process(args, out):
    return subprocess.Popen([sys.executable, '-m', 'snake_ros.tools.study', *args, '--out',
                             str(out)],
                            env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)


def _wait_for_rows(process, out, rows):
    journal = out / 'journal.csv'
    deadline = time.monotonic() + RUN_TIMEOUT
    while time.monotonic() < deadline and process.poll() is None:
        if journal.exists() and len(journal.read_text().splitlines()) >= rows + 1:
            return
        time.sleep(0.02)
    raise AssertionError(f'study did not reach {rows} cells (exit {process.poll()})')


def _finish(process, timeout=RUN_TIMEOUT):
    try:
        return process.communicate(timeout=timeout)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait(timeout=10.0)


@pytest.mark.slow
def test_every_mode_gives_the_embedded_pool_bits(cluster, references, tmp_path, capsys):
    reference = references['tiny']
    for name, mode in (('scheduler', ['--scheduler', cluster.address]),
                       ('batched', ['--scheduler', cluster.address, '--batch', '3']),
                       ('local', ['--local-cluster', '2'])):
        out = tmp_path / name
        args = [a for a in TINY if a != '--no-progress'] + mode + ['--out', str(out)]
        assert study.main(args) == 0
        captured = capsys.readouterr()
        assert 'numba warm-up' in captured.out
        # The tqdm bar counts cells and shows the ETA in every mode.
        assert '16/16' in captured.err and 'cell/s' in captured.err and '<' in captured.err
        for csv_name in ('study.csv', 'separation.csv', 'best.csv'):
            assert (out / csv_name).read_bytes() == (reference / csv_name).read_bytes(), \
                (name, csv_name)


@pytest.mark.slow
def test_sigint_stops_a_dask_study_cleanly_and_resume_completes_it(cluster, references,
                                                                   tmp_path):
    out = tmp_path / 'interrupted'
    process = _study_process(SLOW + ['--scheduler', cluster.address], out)
    try:
        _wait_for_rows(process, out, 4)
        process.send_signal(signal.SIGINT)
    finally:
        stdout, stderr = _finish(process)
    assert process.returncode == 128 + signal.SIGINT, stderr
    lines = [line for line in stdout.splitlines() if 'stopped by' in line]
    assert len(lines) == 1 and 'stopped by SIGINT' in lines[0], stdout
    done = int(lines[0].split('stopped by SIGINT: ')[1].split(' of')[0])
    assert 4 <= done < 24 and 'of 24 cells done' in lines[0]
    assert len((out / 'journal.csv').read_text().splitlines()) == done + 1
    assert not (out / 'study.csv').exists()
    process = _study_process(SLOW + ['--scheduler', cluster.address, '--resume'], out)
    stdout, stderr = _finish(process)
    assert process.returncode == 0, stderr
    assert f'resuming, {done} of 24 cells already done' in stdout
    assert f'{24 - done} cells in {24 - done} tasks' in stdout
    for name in ('study.csv', 'separation.csv', 'best.csv'):
        assert (out / name).read_bytes() == (references['slow'] / name).read_bytes(), name


@pytest.mark.slow
def test_a_worker_killed_mid_study_has_its_tasks_rerun(cluster, references, tmp_path):
    out = tmp_path / 'killed'
    process = _study_process(SLOW + ['--scheduler', cluster.address], out)
    try:
        _wait_for_rows(process, out, 8)
        cluster.kill_worker(1)
        stdout, stderr = _finish(process)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == 0, stdout + stderr
    assert '24 cells in 24 tasks' in stdout, stdout
    # Both workers ran cells (so the killed one had work), and the scheduler saw it go.
    assert '2 worker processes ran them' in stdout, stdout
    assert 'Remove worker' in cluster.log_text('scheduler'), cluster.log_text('scheduler')
    for name in ('study.csv', 'separation.csv', 'best.csv'):
        assert (out / name).read_bytes() == (references['slow'] / name).read_bytes(), name


# ------------------------------------------------ --scheduler at an address that is no scheduler

NOT_A_SCHEDULER_DEADLINE = 30.0 + 30.0   # s: the tool's own limit, plus start-up under load


class _QuietHTTPHandler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args):
        pass


class _GarbageHandler(socketserver.BaseRequestHandler):
    """Write random bytes to whoever connects: 200 blocks of 4 KiB at most, then close."""

    def handle(self):
        with contextlib.suppress(OSError):
            for _ in range(200):
                self.request.sendall(os.urandom(4096))
                time.sleep(0.01)


@contextlib.contextmanager
def _serving(kind, directory):
    """tcp://127.0.0.1:PORT of an HTTP server (as Dask's dashboard) or of a garbage writer."""
    if kind == 'http':
        def handler(*args, **kwargs):
            return _QuietHTTPHandler(*args, directory=str(directory), **kwargs)
        server = http.server.ThreadingHTTPServer(('127.0.0.1', 0), handler)
    else:
        server = socketserver.ThreadingTCPServer(('127.0.0.1', 0), _GarbageHandler)
    server.daemon_threads = True
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f'tcp://127.0.0.1:{server.server_address[1]}'
    finally:
        server.shutdown()
        server.server_close()
        thread.join(timeout=10.0)


def _catches(pid, signum):
    """Return True once process ``pid`` has a handler for ``signum`` (SigCgt of /proc)."""
    with contextlib.suppress(OSError), open(f'/proc/{pid}/status') as stream:
        for line in stream:
            if line.startswith('SigCgt:'):
                return bool(int(line.split()[1], 16) & (1 << (signum - 1)))
    return False


@pytest.mark.parametrize('kind', ['http', 'garbage'])
def test_a_scheduler_address_that_is_no_scheduler_fails_in_one_line(kind, tmp_path):
    with _serving(kind, tmp_path) as address:
        process = _study_process(TINY + ['--scheduler', address], tmp_path / 'out')
        out, err = _finish(process, NOT_A_SCHEDULER_DEADLINE)
    assert process.returncode == 1, (out, err)
    assert 'Traceback' not in out + err, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f'snake-study: {address}: cannot run tasks there: '), err


@pytest.mark.parametrize('signum', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_a_stop_signal_while_connecting_stops_the_study(tmp_path, signum):
    """At an HTTP server, which never answers the handshake, the first stop signal ends it."""
    with _serving('http', tmp_path) as address:
        process = _study_process(TINY + ['--scheduler', address], tmp_path / 'out')
        try:
            deadline = time.monotonic() + NOT_A_SCHEDULER_DEADLINE
            while not _catches(process.pid, signal.SIGTERM) and process.poll() is None:
                assert time.monotonic() < deadline, 'the study did not install its handlers'
                time.sleep(0.02)
            process.send_signal(signum)
        finally:
            out, err = _finish(process, NOT_A_SCHEDULER_DEADLINE)
    assert process.returncode == 128 + signum, (out, err)
    assert 'Traceback' not in out + err, err
    assert err.strip().splitlines() == [
        f'snake-study: stopped by {signal.Signals(signum).name} while connecting to {address}; '
        'nothing was run'], err

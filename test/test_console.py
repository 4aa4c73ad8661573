"""
The live console (snake-console, bringup --console): HTTP API, security, page in a browser.

The browser tests use Debian's chromium and chromium-driver through selenium. Under
CI=true they must run; elsewhere a missing browser skips them with one line that says
how to install it.
"""

import json
import math
import os
import shutil
import signal
import socket
import subprocess
import tempfile
import threading
import time
import urllib.error
import urllib.request

import pytest
from ros_harness import executable_path
from ros_harness import node_environment
from ros_harness import TestNode

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CHROMIUM = shutil.which('chromium') or '/usr/bin/chromium'
CHROMEDRIVER = shutil.which('chromedriver') or '/usr/bin/chromedriver'
START_TIMEOUT = 90.0


class Child:
    """An installed executable with its own flags; its first stdout line is kept (the URL)."""

    def __init__(self, name, domain, args=(), ros_args=()):
        command = [executable_path(name), *args]
        if ros_args:
            command += ['--ros-args', *ros_args]
        self.name = name
        self.log = tempfile.TemporaryFile()
        self.proc = subprocess.Popen(command, env=node_environment(domain),
                                     stdout=subprocess.PIPE, stderr=self.log)
        self.lines = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self):
        for line in self.proc.stdout:
            self.lines.append(line.decode(errors='replace').rstrip('\n'))

    def first_line(self, timeout=START_TIMEOUT):
        deadline = time.monotonic() + timeout
        while not self.lines and time.monotonic() < deadline and self.proc.poll() is None:
            time.sleep(0.02)
        assert self.lines, f'{self.name} printed nothing; stderr:\n{self.stderr()}'
        return self.lines[0]

    def stderr(self):
        self.log.seek(0)
        return self.log.read().decode(errors='replace')[-4000:]

    def stop(self):
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=20.0)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self._reader.join(timeout=5.0)
        return self.proc.returncode


def _request(url, body=None, headers=None):
    """(status, JSON body) of a GET, or of a POST of ``body`` as JSON."""
    data = None if body is None else json.dumps(body).encode()
    request = urllib.request.Request(url, data=data, headers=dict(headers or {}))
    if body is not None:
        request.add_header('Content-Type', 'application/json')
    try:
        with urllib.request.urlopen(request, timeout=30.0) as response:
            return response.status, json.loads(response.read())
    except urllib.error.HTTPError as error:
        return error.code, json.loads(error.read() or b'null')


def _base(url):
    return url.split('?')[0].rstrip('/')


def _wait_state(url, predicate, what, timeout=START_TIMEOUT, headers=None):
    deadline = time.monotonic() + timeout
    state = None
    while time.monotonic() < deadline:
        status, state = _request(_base(url) + '/api/state' + _query(url), headers=headers)
        if status == 200 and predicate(state):
            return state
        time.sleep(0.1)
    raise AssertionError(f'timed out waiting for {what}; last state: {state}')


def _query(url):
    return '?' + url.split('?', 1)[1] if '?' in url else ''


def _busy_socket():
    sock = socket.socket()
    sock.bind(('127.0.0.1', 0))
    sock.listen(1)
    return sock


@pytest.fixture
def domain(ros_env):
    return int(ros_env['ROS_DOMAIN_ID'])


# ----------------------------------------------------------------- command line


@pytest.mark.parametrize('name,args', [('console', []), ('bringup', ['--console'])])
def test_busy_port_is_one_line_and_exit_2(domain, name, args):
    sock = _busy_socket()
    try:
        port = sock.getsockname()[1]
        child = Child(name, domain, [*args, '--port', str(port)])
        assert child.proc.wait(timeout=START_TIMEOUT) == 2
        child.stop()
    finally:
        sock.close()
    lines = child.stderr().strip().splitlines()
    assert len(lines) == 1, lines
    assert f'port {port}' in lines[0] and 'in use' in lines[0] and '--port' in lines[0]
    assert child.lines == []


def test_other_host_needs_allow_remote(domain):
    child = Child('snake-console', domain, ['--host', '127.0.0.2', '--port', '0'])
    assert child.proc.wait(timeout=START_TIMEOUT) == 2
    child.stop()
    lines = child.stderr().strip().splitlines()
    assert len(lines) == 1 and '--allow-remote' in lines[0] and '127.0.0.2' in lines[0]


# ----------------------------------------------------------------- over HTTP


def test_bringup_console_joins_and_sets_through_the_parameter_service(domain):
    bringup = Child('bringup', domain, ['--console', '--port', '0'])
    test = TestNode(domain)
    try:
        url = bringup.first_line()
        assert url.startswith('http://127.0.0.1:') and 'token' not in url
        state = _wait_state(url, lambda s: s['joined'] and s['params'].get('mu_s') is not None
                            and s['sim_time'] is not None, 'the robot joined')
        assert state['robot'] == '/snake_simulator'
        status, answer = _request(_base(url) + '/api/param', {'name': 'mu_s', 'value': 0.45})
        assert status == 200 and answer == {'ok': True, 'reason': '', 'value': 0.45}
        from ros_harness import ParameterClient
        sim = ParameterClient(test, '/snake_simulator')
        assert sim.get_one('mu_s') == 0.45
        mu_k = sim.get_one('mu_k')
        status, answer = _request(_base(url) + '/api/param', {'name': 'mu_k', 'value': 0.9})
        assert status == 200 and answer['ok'] is False and answer['value'] == mu_k
        assert sim.get_one('mu_k') == mu_k
        assert 'mu_k' in answer['reason'] and 'mu_s' in answer['reason']
        status, answer = _request(_base(url) + '/api/param', {'name': 'omega', 'value': 2})
        assert answer == {'ok': True, 'reason': '', 'value': 2.0}
        status, answer = _request(_base(url) + '/api/param', {'name': 'omega', 'value': 'x'})
        assert answer['ok'] is False and 'DOUBLE' in answer['reason']   # rclpy's own reason
        status, answer = _request(_base(url) + '/api/action', {'action': 'step', 'steps': 0})
        assert answer['ok'] is False and 'steps' in answer['reason']

        # Values set from outside show within a second (read in place in bringup's process).
        sim.set('mu_s', 0.55)
        ParameterClient(test, '/snake_gait').set('omega', 2.5)
        ParameterClient(test, '/snake_adaptation').set('enabled', False)
        latest = _wait_state(url, lambda s: s['params']['mu_s'] == 0.55 and
                             s['params']['omega'] == 2.5 and s['params']['enabled'] is False,
                             'values set from outside', timeout=1.5)
        assert latest['ranges']['mu_k'][1] > latest['ranges']['mu_k'][0]
        # The adaptation's state from its own /diagnostics status.
        adapting = _wait_state(url, lambda s: s['adaptation'].get('state'), 'its state')
        assert 'enabled' in adapting['adaptation'] and adapting['adaptation']['message']

        # The robot drawn in bringup's process (read in place, not from markers) is the
        # one odom reports: nose at odom's position, modules module_length apart.
        from nav_msgs.msg import Odometry
        odom = test.subscribe('odom', Odometry, keep=4)
        test.spin_until(lambda: odom.count > 0, START_TIMEOUT, 'odom')
        status, answer = _request(_base(url) + '/api/action', {'action': 'pause'})
        assert answer['ok'] is True, answer
        test.spin_for(1.0)
        pose = odom.last.pose.pose.position
        state = _wait_state(url, lambda s: s['state'] == 'paused', 'paused')
        at = state['sim_time']
        state = _wait_state(url, lambda s: s['sim_time'] == at and len(s['body']) == 11 and
                            len(s['wheels']) == 10, 'the robot drawn while paused')
        assert abs(at - (odom.last.header.stamp.sec + odom.last.header.stamp.nanosec * 1e-9)) \
            < 1e-6
        assert math.dist(state['body'][0], (pose.x, pose.y)) < 1e-4
        assert state['trail'][-1] == state['body'][0]
        length = sim.get_one('module_length')
        for a, b, wheel in zip(state['body'], state['body'][1:], state['wheels']):
            assert abs(math.dist(a, b) - length) < 2e-4
            # each module's wheel pair sits on it, between its two ends
            assert math.dist(a, wheel) + math.dist(wheel, b) - length < 3e-4
        status, answer = _request(_base(url) + '/api/action', {'action': 'play'})
        assert answer['ok'] is True, answer
        moving = _wait_state(url, lambda s: s['sim_time'] > at + 0.5 and
                             s['rtf'] is not None and s['rtf'] > 0.0, 'sim time going on')
        assert moving['body'][0] != state['body'][0]
    finally:
        test.close()
        assert bringup.stop() == 0, bringup.stderr()


def test_remote_host_needs_the_token_and_a_request_without_it_changes_nothing(domain):
    sim = Child('simulator', domain, ros_args=['-p', 'real_time_factor:=0.0'])
    console = Child('snake-console', domain,
                    ['--host', '127.0.0.2', '--allow-remote', '--port', '0'])
    test = TestNode(domain)
    try:
        url = console.first_line()
        assert url.startswith('http://127.0.0.2:') and '?token=' in url
        token = url.split('?token=', 1)[1]
        assert len(token) >= 20
        assert 'warning' in console.stderr() and token not in console.stderr()
        base = _base(url)
        assert _request(base + '/')[0] == 403
        assert _request(base + '/api/state')[0] == 403
        assert _request(base + '/api/state?token=wrong' + token[5:])[0] == 403
        _wait_state(url, lambda s: s['joined'] and s['params'].get('mu_s') == 0.6,
                    'the robot joined')
        for headers in ({}, {'X-Console-Token': 'x' * len(token)}):
            status, answer = _request(base + '/api/param', {'name': 'mu_s', 'value': 0.3},
                                      headers)
            assert status == 403 and answer['ok'] is False
            status, _ = _request(base + '/api/action', {'action': 'pause'}, headers)
            assert status == 403
        from ros_harness import ParameterClient
        params = ParameterClient(test, '/snake_simulator')
        assert params.get_one('mu_s') == 0.6
        state = _wait_state(url, lambda s: s['state'] is not None, 'the simulation state')
        assert state['state'] == 'playing'
        with urllib.request.urlopen(url, timeout=30.0) as page:
            assert b'snake_ros console' in page.read()
        status, answer = _request(base + '/api/param', {'name': 'mu_s', 'value': 0.3},
                                  {'X-Console-Token': token})
        assert status == 200 and answer['ok'] is True
        assert params.get_one('mu_s') == 0.3
    finally:
        test.close()
        assert console.stop() == 0, console.stderr()
        sim.stop()


# ----------------------------------------------------------------- in a browser


def _browser_or_skip():
    if os.access(CHROMIUM, os.X_OK) and os.access(CHROMEDRIVER, os.X_OK):
        try:
            import selenium  # noqa: F401
            return
        except ImportError:
            missing = 'selenium is not installed: pip install -r requirements.txt'
    else:
        missing = ('chromium and chromium-driver are not installed: '
                   'apt-get install -y chromium chromium-driver')
    if os.environ.get('CI') == 'true':
        pytest.fail(f'CI=true and {missing}')
    pytest.skip(missing)


def _chrome(user_data_dir):
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service
    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for flag in ('--headless', '--no-sandbox', '--disable-gpu', '--disable-quic',
                 '--no-first-run', '--disable-background-networking',
                 '--disable-component-update', '--disable-sync',
                 '--window-size=1400,760', f'--user-data-dir={user_data_dir}'):
        options.add_argument(flag)
    options.set_capability('goog:loggingPrefs', {'performance': 'ALL'})
    return webdriver.Chrome(service=Service(executable_path=CHROMEDRIVER), options=options)


def _requested_urls(driver):
    urls = []
    for entry in driver.get_log('performance'):
        message = json.loads(entry['message'])['message']
        if message.get('method') == 'Network.requestWillBeSent':
            urls.append(message['params']['request']['url'])
    return urls


def _by_name(driver, name):
    """Return the one control whose accessible name (as the browser computes it) is ``name``."""
    from selenium.webdriver.common.by import By
    found = [el for el in driver.find_elements(By.CSS_SELECTOR, 'input, button, select')
             if el.accessible_name == name]
    assert len(found) == 1, f'{len(found)} controls named {name!r}'
    return found[0]


def _until(predicate, what, timeout=30.0, spin=None):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if spin is not None:
            spin()
        value = predicate()
        if value:
            return value
        time.sleep(0.05)
    raise AssertionError(f'timed out after {timeout} s waiting for {what}')


def test_console_page_in_a_browser(domain, tmp_path):
    _browser_or_skip()
    from rosgraph_msgs.msg import Clock
    from ros_harness import ParameterClient
    from selenium.webdriver.common.keys import Keys

    console = Child('snake-console', domain, ['--port', '0'])
    bringup = driver = None
    test = TestNode(domain)
    try:
        url = console.first_line()
        driver = _chrome(tmp_path / 'chromium')
        driver.get(url)
        norobot = driver.find_element('id', 'norobot')
        _until(norobot.is_displayed, 'the page saying there is no robot')

        bringup = Child('bringup', domain, ros_args=[
            '-p', 'friction_zones.x_bounds:=[-0.4]', '-p', 'friction_zones.mu_s:=[0.3, 0.9]',
            '-p', 'friction_zones.mu_k:=[0.24, 0.72]'])
        _until(lambda: not norobot.is_displayed(), 'the page joining the robot',
               timeout=START_TIMEOUT)
        zones = _until(lambda: driver.execute_script(
            "return [...document.querySelectorAll('#zones rect')].map("
            "(r) => [Number(r.getAttribute('x')) + Number(r.getAttribute('width')), "
            "r.getAttribute('fill')])"), 'the friction zones drawn')
        assert len(zones) == 2 and abs(zones[0][0] + 0.4) < 1e-9 and zones[0][1] != zones[1][1]
        for name in ('mu_s', 'mu_k', 'omega', 'real_time_factor', 'enabled', 'strategy',
                     'pause', 'play', 'step', 'reset'):
            _by_name(driver, name)

        head = driver.find_element('id', 'head')
        first = (head.get_attribute('cx'), head.get_attribute('cy'))
        _until(lambda: first[0] is not None and
               (head.get_attribute('cx'), head.get_attribute('cy')) != first,
               'the drawn head to move')

        sim = ParameterClient(test, '/snake_simulator')
        mu_s = _by_name(driver, 'mu_s')
        _until(lambda: float(mu_s.get_attribute('value')) == 0.6, 'mu_s 0.6 on the page')
        mu_s.send_keys(Keys.ARROW_RIGHT * 5)
        wanted = float(mu_s.get_attribute('value'))
        assert wanted > 0.6
        _until(lambda: abs(sim.get_one('mu_s') - wanted) < 1e-9,
               f'/snake_simulator mu_s = {wanted}')

        in_force = sim.get_one('mu_k')
        mu_k = _by_name(driver, 'mu_k')
        mu_k.send_keys(Keys.END)
        message = driver.find_element('id', 'message')
        _until(lambda: 'mu_k' in message.text, 'the reason for the refused mu_k')
        too_big = float(mu_k.get_attribute('max'))
        reason = sim.set('mu_k', too_big).reason
        assert reason and message.text == f'mu_k: {reason}'
        _until(lambda: float(mu_k.get_attribute('value')) == in_force,
               'mu_k back to the value in force')
        assert sim.get_one('mu_k') == in_force

        clock = test.subscribe('/clock', Clock)
        rate = sim.get_one('publish_rate')

        def sim_time():
            stamp = clock.last.clock
            return stamp.sec + stamp.nanosec * 1e-9

        _by_name(driver, 'pause').click()
        state = driver.find_element('id', 'state')
        _until(lambda: state.text == 'paused', 'paused on the page')
        test.spin_for(0.5)
        paused_at = sim_time()
        test.spin_for(1.0)
        assert sim_time() == paused_at
        periods = driver.find_element('id', 'periods')
        periods.clear()
        periods.send_keys('25')
        _by_name(driver, 'step').click()
        _until(lambda: sim_time() > paused_at, 'the step', spin=lambda: test.spin_once())
        test.spin_for(1.0)
        assert round((sim_time() - paused_at) * rate) == 25
        assert abs(sim_time() - paused_at - 25 / rate) < 1e-6
        _by_name(driver, 'play').click()
        _until(lambda: state.text == 'playing', 'playing on the page')

        ParameterClient(test, '/snake_gait').set('omega', 2.5)
        omega = _by_name(driver, 'omega')
        shown = driver.find_element('id', 'omega_v')
        _until(lambda: abs(float(omega.get_attribute('value')) - 2.5) < 1e-9 and
               shown.text == '2.500', 'omega set from outside on the page', timeout=10.0)

        _until(lambda: driver.find_element('id', 'speeds').find_elements(
            'css selector', 'polyline'), 'a completed cycle plotted', timeout=START_TIMEOUT)
        driver.save_screenshot(str(tmp_path / 'console.png'))
        if os.environ.get('SNAKE_ROS_SCREENSHOT'):
            driver.save_screenshot(os.path.join(REPO, 'docs', 'figures', 'console.png'))

        urls = _requested_urls(driver)
        origin = _base(url)
        assert any(u.startswith(origin + '/api/state') for u in urls)
        # chrome:// and chrome-untrusted:// (the browser's own start page, served from its
        # binary), data:, blob: and about: never leave the machine; every other request
        # must go to the console.
        internal = ('chrome', 'chrome-untrusted', 'data', 'blob', 'about')
        outside = [u for u in urls if not u.startswith(origin + '/')
                   and u.split(':', 1)[0] not in internal]
        assert outside == []
    finally:
        if driver is not None:
            driver.quit()
        test.close()
        codes = [console.stop()] + ([bringup.stop()] if bringup is not None else [])
    assert codes == [0] * len(codes), console.stderr()


# ----------------------------------------------------------------- in process

def test_adaptation_status_is_taken_from_its_own_robot_only(context):
    """/diagnostics: the status named after this namespace's snake_adaptation, no other."""
    diagnostic_msgs = pytest.importorskip('diagnostic_msgs.msg')
    from snake_ros.nodes.console_node import ConsoleNode

    def array(name, state, plateau):
        return diagnostic_msgs.DiagnosticArray(status=[diagnostic_msgs.DiagnosticStatus(
            name=name, message=f'slip 5 % ({state})', values=[
                diagnostic_msgs.KeyValue(key='state', value=state),
                diagnostic_msgs.KeyValue(key='plateau', value=plateau)])])

    node = ConsoleNode(context=context, namespace='/a')
    try:
        node._on_diagnostics(array('snake_adaptation', 'bisect', '4.5'))
        node._on_diagnostics(array('b/snake_adaptation', 'bisect', '4.5'))
        assert node.snapshot()['adaptation'] == {}
        node._on_diagnostics(array('a/snake_adaptation', 'hold', '3.25'))
        state = node.snapshot()
        assert state['adaptation']['state'] == 'hold'
        assert state['adaptation']['message'] == 'slip 5 % (hold)'
        assert state['plateau'] == 3.25
        node._on_diagnostics(array('/a/snake_adaptation', 'no_grip', '-'))
        state = node.snapshot()
        assert state['adaptation']['state'] == 'no_grip' and state['plateau'] is None
    finally:
        node.destroy_node()

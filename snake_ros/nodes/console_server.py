"""
The console's HTTP server: the page, its state as JSON, and its requests (standard library only).

    GET  /                 the page (console.html, no outside asset)
    GET  /api/state        what the page draws (ConsoleNode.snapshot)
    POST /api/param        {"name": "mu_s", "value": 0.4}: set through the node's parameter service
    POST /api/action       {"action": "pause" | "play" | "reset" | "step", "steps": N}

It binds 127.0.0.1 unless told otherwise; another host needs ``allow_remote``, and then
every request must carry the token printed once in the URL (``?token=...`` or the
``X-Console-Token`` header): a request without it gets 403 and changes nothing.
Requests that change something must be ``application/json``, which a page of another
site cannot send here without the browser asking first.
"""

import errno
import hmac
import http.server
import json
import os
import secrets
import socket
import sys
import threading
from urllib.parse import parse_qs
from urllib.parse import urlsplit

DEFAULT_HOST = '127.0.0.1'
DEFAULT_PORT = 8080
LOOPBACK = ('127.0.0.1', 'localhost', '::1')
PAGE = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'console.html')
MAX_BODY = 4096


class _Server(http.server.ThreadingHTTPServer):
    daemon_threads = True
    allow_reuse_address = False


def _family(host):
    return socket.AF_INET6 if ':' in host else socket.AF_INET


class ConsoleServer:
    """A bound HTTP server; ``attach`` gives it the node, ``start`` serves."""

    def __init__(self, host=DEFAULT_HOST, port=DEFAULT_PORT, allow_remote=False):
        if host not in LOOPBACK and not allow_remote:
            raise ValueError(f'--host {host} is not allowed without --allow-remote: the page '
                             'can change the simulation; the default is 127.0.0.1')
        self.token = secrets.token_urlsafe(18) if host not in LOOPBACK else None
        with open(PAGE, 'rb') as handle:
            self.page = handle.read()
        self.node = None
        handler = type('Handler', (_Handler,), {'console': self})
        _Server.address_family = _family(host)
        self.httpd = _Server((host, port), handler)   # OSError when the port is busy
        self.host = host
        self.port = self.httpd.server_address[1]
        self._thread = None

    @property
    def url(self):
        host = f'[{self.host}]' if ':' in self.host else self.host
        query = f'?token={self.token}' if self.token else ''
        return f'http://{host}:{self.port}/{query}'

    def attach(self, node):
        self.node = node

    def start(self):
        self._thread = threading.Thread(target=self.httpd.serve_forever,
                                        kwargs={'poll_interval': 0.2},
                                        name='snake_console_http', daemon=True)
        self._thread.start()

    def stop(self):
        if self._thread is not None:
            self.httpd.shutdown()
            self._thread.join(timeout=5.0)
            self._thread = None
        self.httpd.server_close()


def open_or_exit(host, port, allow_remote, prog):
    """Bind the server and print its URL (the first line); one line and exit 2 if it cannot."""
    try:
        server = ConsoleServer(host, port, allow_remote)
    except ValueError as error:
        sys.stderr.write(f'{prog}: {error}\n')
        sys.exit(2)
    except OSError as error:
        what = 'is in use' if error.errno == errno.EADDRINUSE else f'cannot be bound ({error})'
        sys.stderr.write(f'{prog}: port {port} on {host} {what}: choose another with '
                         '--port\n')
        sys.exit(2)
    print(server.url, flush=True)
    if server.token:
        sys.stderr.write(f'{prog}: warning: serving on {host}, reachable from other '
                         'machines; anyone with the URL above (it carries the token) can '
                         'change the simulation\n')
    return server


class _Handler(http.server.BaseHTTPRequestHandler):
    console = None                 # the ConsoleServer (set on the subclass)
    server_version = 'snake_console'

    def log_message(self, *args):
        pass

    def _allowed(self):
        token = self.console.token
        if token is None:
            return True
        given = parse_qs(urlsplit(self.path).query).get('token', [''])[0] or \
            self.headers.get('X-Console-Token', '')
        return hmac.compare_digest(given.encode(), token.encode())

    def _send(self, code, body, kind='application/json'):
        if not isinstance(body, bytes):
            body = json.dumps(body, allow_nan=False).encode()
        self.send_response(code)
        self.send_header('Content-Type', kind)
        self.send_header('Content-Length', str(len(body)))
        self.send_header('Cache-Control', 'no-store')
        self.send_header('Content-Security-Policy', "default-src 'self'; style-src 'self' "
                         "'unsafe-inline'; script-src 'self' 'unsafe-inline'")
        self.end_headers()
        self.wfile.write(body)

    def do_GET(self):   # noqa: N802 - BaseHTTPRequestHandler's name
        if not self._allowed():
            return self._send(403, {'ok': False, 'reason': 'a valid token is needed'})
        path = urlsplit(self.path).path
        if path == '/':
            return self._send(200, self.console.page, 'text/html; charset=utf-8')
        if path == '/api/state':
            node = self.console.node
            state = node.snapshot() if node is not None else {'joined': False}
            return self._send(200, _finite(state))
        return self._send(404, {'ok': False, 'reason': f'{path} is not a page of the console'})

    def do_POST(self):   # noqa: N802 - BaseHTTPRequestHandler's name
        if not self._allowed():
            return self._send(403, {'ok': False, 'reason': 'a valid token is needed'})
        if self.headers.get('Content-Type', '').split(';')[0].strip() != 'application/json':
            return self._send(415, {'ok': False, 'reason': 'requests must be application/json'})
        try:
            length = int(self.headers.get('Content-Length', '0'))
            if not 0 < length <= MAX_BODY:
                raise ValueError(f'Content-Length = {length} is not allowed: must be 1 to '
                                 f'{MAX_BODY}')
            body = json.loads(self.rfile.read(length))
            if not isinstance(body, dict):
                raise ValueError('the body must be a JSON object')
        except ValueError as error:
            return self._send(400, {'ok': False, 'reason': str(error)})
        node = self.console.node
        if node is None:
            return self._send(503, {'ok': False, 'reason': 'the console is starting'})
        path = urlsplit(self.path).path
        if path == '/api/param':
            return self._send(200, _finite(node.set_parameter(body.get('name'),
                                                              body.get('value'))))
        if path == '/api/action':
            return self._send(200, _finite(node.act(body.get('action'), body.get('steps', 1))))
        return self._send(404, {'ok': False, 'reason': f'{path} is not a request of the console'})


def _finite(value):
    """``value`` with every non-finite float as None (JSON has no inf or nan)."""
    if isinstance(value, float):
        return value if value == value and abs(value) != float('inf') else None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    return value

"""
Command lines of the snake_ros executables: one-line errors, no rclpy.

Every mistake ends in one line naming what is wrong (exit code 2 for the command line,
1 for a value that cannot be used), never a usage block or a traceback.
"""

import argparse
import difflib
import sys

# Names of the snake_ros nodes (a parameter-file section for another name applies to none).
KNOWN_NODES = ('snake_simulator', 'snake_gait', 'snake_adaptation', 'snake_recorder')


def fail(prog: str, message, code: int = 1):
    """End the process with one line ``prog: message`` on stderr and exit ``code``."""
    text = '; '.join(part.strip() for part in str(message).splitlines() if part.strip())
    sys.stderr.write(f'{prog}: {text}\n')
    sys.stderr.flush()
    raise SystemExit(code)


class OneLineArgumentParser(argparse.ArgumentParser):
    """
    An argparse.ArgumentParser whose errors are one line, exit code 2.

    The line is ``prog: error: ... (see prog --help)``; a ROS argument written before
    ``--ros-args`` (``-p NAME:=VALUE``) gets a hint where it belongs.
    """

    def error(self, message):
        if ':=' in message or "'-p'" in message or ' -p' in message:
            message += ' (ROS arguments go after --ros-args, e.g. --ros-args -p NAME:=VALUE)'
        fail(self.prog, f'error: {message} (see {self.prog} --help)', 2)


def section_warnings(argv) -> list:
    """
    One line per section of a ``--params-file`` in ``argv`` that applies to no snake_ros node.

    rcl ignores such a section silently; the nearest node name is suggested.
    """
    import yaml
    lines = []
    for flag, path in zip(argv, argv[1:]):
        if flag != '--params-file':
            continue
        try:
            with open(path, encoding='utf-8') as stream:
                document = yaml.safe_load(stream)
        except (OSError, yaml.YAMLError):
            continue                    # rcl says why it cannot read the file
        for key in (document if isinstance(document, dict) else {}):
            name = str(key).strip('/').split('/')[-1]
            if '*' in str(key) or name in KNOWN_NODES:
                continue
            close = difflib.get_close_matches(name, KNOWN_NODES, n=1, cutoff=0.6)
            hint = f'; did you mean {close[0]!r}?' if close else ''
            lines.append(f'--params-file {path}: section {key!r} applies to no snake_ros '
                         f'node and is ignored{hint}')
    return lines


def effective_settings(node_name: str, values: dict) -> str:
    """One line of the settings a user most needs to see in force (μ, ω, time)."""
    parts = []
    for name in ('mu_s', 'mu_k', 'friction_velocity_eps', 'real_time_factor', 'omega',
                 'omega_min', 'omega_max', 'enabled', 'strategy', 'omega_start',
                 'use_sim_time'):
        if name not in values:
            continue
        value = values[name]
        text = _short(value)
        if name in ('omega', 'omega_start') and isinstance(value, float):
            text += f' rad/s ({value * 180.0 / 3.141592653589793:.4g} deg/s)'
        parts.append(f'{name}={text}')
    zones = values.get('friction_zones.x_bounds')
    if 'friction_zones.x_bounds' in values:
        parts.append('friction_zones=' + ('none (uniform)' if not zones else
                                          f'x_bounds {_short(zones)} mu_s '
                                          f'{_short(values.get("friction_zones.mu_s"))} mu_k '
                                          f'{_short(values.get("friction_zones.mu_k"))}'))
    return f'{node_name} in force: ' + ', '.join(parts)


def _short(value) -> str:
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        text = f'{value:.6g}'
        return text if any(c in text for c in '.en') else text + '.0'
    if isinstance(value, (list, tuple)) or hasattr(value, 'tolist'):
        return '[' + ', '.join(_short(v) for v in list(value)) + ']'
    return str(value)


__all__ = ['KNOWN_NODES', 'fail', 'OneLineArgumentParser', 'section_warnings',
           'effective_settings']

"""
The one range check of the package: a reason naming the field, the value and what is allowed.

Every layer uses it: the parameter dataclasses (``params``), the model functions, the
controller (``snake_ros.control``), the nodes' on-set callbacks and the tools.  The
``*_reason`` functions return the reason, or None when the value is allowed (a node
hands it back in a ``SetParametersResult``); the ``check_*`` functions raise
``ValueError`` with it and return the value.  Pure Python: no numpy, rclpy or numba.

Wording: ``omega = 0.005 is not allowed: must be in [0.01, 52.3599] (rad/s)``, and
``omega = nan is not allowed: must be a finite number in [0.01, 52.3599] (rad/s)``.
"""

from __future__ import annotations

import math
from typing import Optional


def interval_text(low: Optional[float] = None, high: Optional[float] = None,
                  low_open: bool = False, high_open: bool = False) -> str:
    """Write the interval ``low <(=) x <(=) high`` as ``[low, high]``, ``(0, inf)``, ..."""
    left = '(' if low is None or low_open else '['
    right = ')' if high is None or high_open else ']'
    low_text = '-inf' if low is None else f'{low:g}'
    high_text = 'inf' if high is None else f'{high:g}'
    return f'{left}{low_text}, {high_text}{right}'


def _units(units: str) -> str:
    return f' ({units})' if units else ''


def range_reason(name: str, value, low: Optional[float] = None, high: Optional[float] = None,
                 *, low_open: bool = False, high_open: bool = False,
                 units: str = '') -> Optional[str]:
    """
    Say why ``value`` of ``name`` is not a finite number in the interval, or return None.

    ``low``/``high`` None means no bound on that side; NaN and infinities are always
    refused.  ``units`` ends the reason in parentheses (it may also say more about
    the bound, e.g. ``'m, within the module'``).
    """
    bounded = low is not None or high is not None
    allowed = (f'in {interval_text(low, high, low_open, high_open)}' if bounded
               else 'a finite number')
    try:
        number = float(value)
    except (TypeError, ValueError):
        return f'{name} = {value!r} is not a number: must be {allowed}{_units(units)}'
    if not math.isfinite(number):
        finite = f'a finite number {allowed}' if bounded else allowed
        return f'{name} = {value!r} is not allowed: must be {finite}{_units(units)}'
    too_low = low is not None and (number <= low if low_open else number < low)
    too_high = high is not None and (number >= high if high_open else number > high)
    if too_low or too_high:
        return f'{name} = {value!r} is not allowed: must be {allowed}{_units(units)}'
    return None


def check_range(name: str, value, low: Optional[float] = None, high: Optional[float] = None,
                *, low_open: bool = False, high_open: bool = False, units: str = '') -> float:
    """Return ``value`` as a float, or raise ValueError with :func:`range_reason`."""
    reason = range_reason(name, value, low, high, low_open=low_open, high_open=high_open,
                          units=units)
    if reason:
        raise ValueError(reason)
    return float(value)


def check_finite(name: str, value, units: str = '') -> float:
    """Return ``value`` as a float, or raise ValueError if it is not a finite number."""
    return check_range(name, value, units=units)


def check_positive(name: str, value, units: str = '') -> float:
    """Return ``value`` as a float, or raise ValueError unless it is in (0, inf)."""
    return check_range(name, value, 0.0, low_open=True, units=units)


def count_reason(name: str, value, low: int, high: Optional[int] = None) -> Optional[str]:
    """Say why ``value`` of ``name`` is not an integer in [low, high], or return None."""
    if isinstance(value, bool) or not isinstance(value, int) or value < low or (
            high is not None and value > high):
        allowed = f'>= {low}' if high is None else f'in [{low}, {high}]'
        return f'{name} = {value!r} is not allowed: must be an integer {allowed}'
    return None


def check_count(name: str, value, low: int, high: Optional[int] = None) -> int:
    """Return ``value``, or raise ValueError with :func:`count_reason`."""
    reason = count_reason(name, value, low, high)
    if reason:
        raise ValueError(reason)
    return value


def choice_reason(name: str, value, allowed) -> Optional[str]:
    """Say why ``value`` of ``name`` is not one of ``allowed``, or return None."""
    try:
        if value in allowed:
            return None
    except TypeError:           # unhashable: not a key of a dict of choices
        pass
    return f'{name} = {value!r} is not allowed: must be one of {sorted(allowed)}'

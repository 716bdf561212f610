"""Argument checks and the text of their messages, shared by every layer.

An integer is never a bool here (``bool`` is a subclass of ``int`` in Python, and ``True`` as a
count or a seed is a slip, not a one); a number is an int or a float. With ``numpy=True``
NumPy's scalars count too (an integer: any ``numpy.integer``; a number: any real number). The
``check_*`` functions return the value in the form the caller keeps, or raise
:class:`~hrc_asp.errors.ConfigurationError` with a message that names it:
``"{name} must be {what}, got {value!r}"``.
"""

from __future__ import annotations

import math
import numbers
import sys
from collections.abc import Sequence
from typing import Any

import numpy as np

from hrc_asp.errors import ConfigurationError


def is_integer(value: object, *, numpy: bool = False) -> bool:
    """Whether ``value`` is an int (with ``numpy``: or a NumPy integer), and not a bool."""
    kinds = (int, np.integer) if numpy else int
    return isinstance(value, kinds) and not isinstance(value, bool)


def is_number(value: object, *, numpy: bool = False) -> bool:
    """Whether ``value`` is an int or a float (with ``numpy``: any real number), not a bool."""
    kinds = numbers.Real if numpy else (int, float)
    return isinstance(value, kinds) and not isinstance(value, bool)


def is_flag(value: object, *, numpy: bool = False) -> bool:
    """Whether ``value`` is a bool (with ``numpy``: or a NumPy bool)."""
    return isinstance(value, (bool, np.bool_) if numpy else bool)


def _integer_range(low: int | None, high: int | None) -> str:
    """What an integer in ``low..high`` is called in a message."""
    if low is not None and high is not None:
        return f"an integer from {low} to {high}"
    if low == 0:
        return "a non-negative integer"
    if low == 1:
        return "a positive integer"
    if low is not None:
        return f"an integer >= {low}"
    return "an integer" if high is None else f"an integer <= {high}"


def check_integer(value: object, name: str, low: int | None = None, high: int | None = None,
                  *, numpy: bool = False, what: str | None = None) -> int:
    """``value`` as an int, if it is an integer from ``low`` to ``high`` (either may be open).

    :param what: what the message says ``name`` must be (default from the bounds: ``"a positive
        integer"``, ``"an integer from 0 to 9"``).
    """
    if is_integer(value, numpy=numpy) and (low is None or value >= low) \
            and (high is None or value <= high):
        return int(value)
    raise ConfigurationError(f"{name} must be {what or _integer_range(low, high)}, got "
                             f"{value!r}")


def check_number(value: object, name: str, low: float | None = None,
                 high: float | None = None, *, numpy: bool = False,
                 what: str | None = None) -> float:
    """``value`` as a float, if it is a finite number from ``low`` to ``high`` (either open).

    :param what: what the message says ``name`` must be (default ``"a finite number"``, with
        ``" >= low"``, ``" <= high"`` or ``" from low to high"``).
    """
    try:
        ok = is_number(value, numpy=numpy) and math.isfinite(value) \
            and (low is None or value >= low) and (high is None or value <= high)
    except OverflowError:  # an int too large for a float: not a finite number either
        ok = False
    if ok:
        return float(value)
    if what is None:
        if low is not None and high is not None:
            what = f"a finite number from {low:g} to {high:g}"
        else:
            what = "a finite number" + ("" if low is None else f" >= {low:g}") + \
                ("" if high is None else f" <= {high:g}")
    raise ConfigurationError(f"{name} must be {what}, got {value!r}")


#: The longest time limit or timeout accepted, in seconds (about 116 days): a longer one is a slip.
MAX_SECONDS = 1e7


def seconds_text() -> str:
    """What a time limit must be, as messages say it."""
    return (f"a positive number of seconds below {MAX_SECONDS:,.0f} "
            f"(about {MAX_SECONDS / 86400:.0f} days)")


def check_seconds(value: object, name: str) -> float:
    """``value`` as a float, if it is a positive number of seconds below :data:`MAX_SECONDS`."""
    if is_number(value) and 0 < value < MAX_SECONDS:
        return float(value)
    raise ConfigurationError(f"{name} must be {seconds_text()}, got {value!r}")


def check_flag(value: object, name: str, *, numpy: bool = False) -> bool:
    """``value`` as a bool, if it is a bool (with ``numpy``: or a NumPy bool)."""
    if is_flag(value, numpy=numpy):
        return bool(value)
    raise ConfigurationError(f"{name} must be true or false, got {value!r}")


# ------------------------------------------------------------------ message text
def shorten(text: str, limit: int = 40) -> str:
    """``text``, cut to ``limit`` characters with ``...`` when longer."""
    return text if len(text) <= limit else text[:limit - 3] + "..."


def show_value(value: Any) -> str:
    """A short, safe rendering of a bad value for an error message: ``repr`` cut to 40
    characters, with the type's name (``'abc' (str)``); ints and floats as they are.

    Never raises: an integer too long for ``str()`` (Python's 4300-digit limit, reachable with
    a hexadecimal TOML literal) or a container too deeply nested for ``repr()`` is described
    rather than printed.
    """
    kind = type(value).__name__
    if is_integer(value):
        if -(10**20) < value < 10**20:
            return repr(value)
        try:
            digits = str(len(str(abs(value))))
        except ValueError:
            digits = f"more-than-{sys.get_int_max_str_digits()}"
        sign = "negative " if value < 0 else ""
        return f"a {sign}{digits}-digit number"
    if isinstance(value, float):
        return repr(value)  # at most 24 characters; cutting it would misquote the value
    try:
        text = repr(value)
    except (ValueError, RecursionError, MemoryError):
        return f"a {kind} too large to show"
    return f"{shorten(text)} ({kind})"


def one_line(exc: BaseException) -> str:
    """The first line of an exception's message (library messages may run over many)."""
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def choices_text(values: Sequence[object]) -> str:
    """The values as a message lists alternatives: ``'a', 'b' or 'c'``."""
    quoted = [repr(v) for v in values]
    return quoted[0] if len(quoted) == 1 else f"{', '.join(quoted[:-1])} or {quoted[-1]}"


__all__ = [
    "check_flag",
    "check_integer",
    "check_number",
    "choices_text",
    "is_flag",
    "is_integer",
    "is_number",
    "one_line",
    "shorten",
    "show_value",
]

"""Input checks shared by the Python layer, with messages that name the field.

Every check raises :class:`exoctl.ConfigError` (a :class:`ValueError` subclass defined by
the compiled extension). The extension is imported only when an error is raised, so the
pure-Python modules (:mod:`exoctl.reference`, :mod:`exoctl.metrics`) do not depend on it
at import time.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray


def config_error(message: str) -> ValueError:
    """Return (not raise) an :class:`exoctl.ConfigError` carrying `message`.

    Parameters
    ----------
    message : str
        The complete message; it should name the offending field.

    Returns
    -------
    ValueError
        An instance of ``exoctl._core.ConfigError``.
    """
    from exoctl._core import ConfigError

    return ConfigError(message)


def readonly(array: NDArray[np.float64]) -> NDArray[np.float64]:
    """Return a read-only view of `array`; the caller's array keeps its own flags.

    Parameters
    ----------
    array : ndarray

    Returns
    -------
    ndarray
        A view (no copy) with ``writeable`` False.
    """
    view: NDArray[np.float64] = array.view()
    view.setflags(write=False)
    return view


#: Longest quotation of a value in a message, in characters (a 5 MB value in a file must
#: not become a 5 MB message).
QUOTE_LIMIT = 80


def shown(value: Any, limit: int = QUOTE_LIMIT) -> str:
    """Return ``repr(value)`` for a message, cut to about `limit` characters.

    Every message that quotes a value from the user goes through this function.

    Parameters
    ----------
    value : Any
        The value to quote (a ``str`` is quoted with its quotes, like ``repr``).
    limit : int
        Longest quotation kept whole.

    Returns
    -------
    str
        ``repr(value)``, or its first `limit` characters followed by
        ``"... (N characters)"`` with N the length of the whole ``repr``.
    """
    text = repr(value)
    if len(text) <= limit:
        return text
    return f"{text[:limit]}... ({len(text)} characters)"


def _describe(value: Any) -> str:
    return f"{shown(value)} ({type(value).__name__})"


def real(
    name: str,
    value: Any,
    *,
    positive: bool = False,
    non_negative: bool = False,
    finite: bool = True,
) -> float:
    """Check that `value` is a finite real number (not a bool) and return it as float.

    Parameters
    ----------
    name : str
        Field name used in the error message.
    value : Any
        The value to check.
    positive, non_negative : bool
        Additionally require ``value > 0`` or ``value >= 0``.
    finite : bool
        Refuse infinities (NaN is always refused).

    Returns
    -------
    float

    Raises
    ------
    ConfigError
        If the value is not a finite real number or violates the sign requirement.
    """
    # Plain float and int first: the numbers.Real ABC check costs more than the rest of
    # this function, which runs dozens of times per scenario (every run of a study).
    if type(value) is not float and type(value) is not int:
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            raise config_error(f"{name} must be a number, got {_describe(value)}")
    try:
        x = float(value)
    except OverflowError:
        # An int beyond the float range (10**400): float() raises instead of giving inf.
        bound = "finite" if finite else "within the float range (about 1.8e308; inf is allowed)"
        raise config_error(f"{name} must be {bound}, got {shown(value)}") from None
    if math.isnan(x) or (finite and not math.isfinite(x)):
        raise config_error(f"{name} must be {'finite' if finite else 'a number'}, got {x!r}")
    if positive and not x > 0.0:
        raise config_error(f"{name} must be > 0, got {x!r}")
    if non_negative and not x >= 0.0:
        raise config_error(f"{name} must be >= 0, got {x!r}")
    return x


def integer(
    name: str, value: Any, *, minimum: int | None = None, maximum: int | None = None
) -> int:
    """Check that `value` is an integer (not a bool, not a float) and return it.

    Parameters
    ----------
    name : str
        Field name used in the error message.
    value : Any
        The value to check.
    minimum, maximum : int, optional
        Smallest and largest allowed value.

    Returns
    -------
    int

    Raises
    ------
    ConfigError
        If the value is not an integer or is outside ``[minimum, maximum]``.
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise config_error(f"{name} must be an integer, got {_describe(value)}")
    n = int(value)
    # shown(): a 400-digit count must not become a 400-digit message.
    if minimum is not None and n < minimum:
        raise config_error(f"{name} must be >= {minimum}, got {shown(n)}")
    if maximum is not None and n > maximum:
        raise config_error(f"{name} must be <= {maximum}, got {shown(n)}")
    return n


def choice(name: str, value: Any, choices: Iterable[str]) -> str:
    """Check that `value` is one of the strings in `choices`.

    Parameters
    ----------
    name : str
        Field name used in the error message.
    value : Any
        The value to check.
    choices : iterable of str
        Allowed values.

    Returns
    -------
    str

    Raises
    ------
    ConfigError
        If `value` is not one of `choices`.
    """
    allowed = tuple(choices)
    if not isinstance(value, str) or value not in allowed:
        listed = ", ".join(repr(c) for c in allowed)
        raise config_error(f"{name} must be one of {listed}, got {_describe(value)}")
    return value


def real_vector(name: str, value: Any, length: int, **kwargs: bool) -> tuple[float, ...]:
    """Check that `value` is a sequence of `length` finite numbers; return it as a tuple.

    Parameters
    ----------
    name : str
        Field name used in the error message.
    value : Any
        The value to check (list, tuple or 1-D array).
    length : int
        Required number of elements.
    **kwargs : bool
        ``positive`` / ``non_negative`` / ``finite`` as in :func:`real`, for every element.

    Returns
    -------
    tuple of float

    Raises
    ------
    ConfigError
        If `value` is not such a sequence.
    """
    if (
        type(value) is not tuple
        and type(value) is not list
        and (isinstance(value, (str, bytes)) or not isinstance(value, (Sequence, np.ndarray)))
    ):
        raise config_error(f"{name} must be a sequence of {length} numbers, got {_describe(value)}")
    items = list(value)
    if len(items) != length:
        raise config_error(f"{name} must have {length} elements, got {len(items)}")
    return tuple(real(f"{name}[{i}]", v, **kwargs) for i, v in enumerate(items))

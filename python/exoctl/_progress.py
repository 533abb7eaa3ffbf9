"""The progress bar on stderr that long runs and studies share (tqdm, if installed).

Shown only when stderr is a terminal and the caller is not quiet, so pipes, logs and CI
stay clean; without tqdm (``pip install "exoctl[study]"`` or ``[opensim]`` bring it)
there is no bar and nothing else changes.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import Any

from exoctl._validate import config_error, shown

#: ``progress(done, total)``, as :func:`exoctl.simulate` and :func:`exoctl.run_study` call it.
Progress = Callable[[int, int], None]


def checked(progress: Any) -> Progress | None:
    """`progress` itself if it is None or callable; else a ConfigError, before any work
    (it would otherwise fail as a bare TypeError at its first call)."""
    if progress is None or callable(progress):
        return progress  # type: ignore[no-any-return]
    raise config_error(
        f"progress must be a callable progress(done, total) or None, got {shown(progress)} "
        f"({type(progress).__name__})"
    )


def bar(
    total: int,
    *,
    unit: str,
    quiet: bool = False,
    initial: int = 0,
    desc: str | None = None,
    delay: float = 0.0,
) -> Any:
    """A tqdm bar on stderr, or None when quiet, stderr is no terminal or tqdm is missing.

    Parameters
    ----------
    total : int
        Units of work in all.
    unit : str
        What a unit is (``"run"``, ``"step"``).
    quiet : bool
        No bar.
    initial : int
        Units already done.
    desc : str, optional
        Label in front of the bar.
    delay : float
        Seconds before the bar first shows: a run that ends sooner draws nothing.
    """
    if quiet or sys.stderr is None or not sys.stderr.isatty():
        return None
    try:
        from tqdm import tqdm
    except ImportError:
        return None
    return tqdm(
        total=total,
        initial=initial,
        unit=unit,
        desc=desc,
        delay=delay,
        file=sys.stderr,
        dynamic_ncols=True,
        unit_scale=unit == "step",
    )


def to_bar(progress_bar: Any) -> Progress:
    """A ``progress(done, total)`` callback that moves `progress_bar` to ``done``."""

    def progress(done: int, total: int) -> None:
        progress_bar.update(done - progress_bar.n)

    return progress

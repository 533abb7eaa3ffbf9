"""The plants a scenario can name, by name: a registry, not string matching.

Two kinds of entry:

- **core** plants (``"continuous"``, ``"discrete"``; the names come from the compiled
  core): the Rust runner steps them itself, with the GIL released;
- **Python** plants (``"opensim-leg"``, ``"opensim-human"``): a factory builds, for a
  scenario, an object with ``reset(x0)`` and ``step(tau) -> x``, and the same Rust runner
  drives it (safety limits, divergence checks, partial results and Ctrl-C included).

Any object with those two methods can also be passed directly:
``exoctl.simulate(scenario, plant=obj)`` (see ``docs/plants.md``). :func:`register` adds a
named entry, so that scenario files can name a plant of your own.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
from numpy.typing import NDArray

from exoctl import _core, _validate
from exoctl._validate import config_error

if TYPE_CHECKING:
    from exoctl.scenario import Scenario

__all__ = ["PlantEntry", "PlantProtocol", "get", "names", "register"]


class PlantProtocol(Protocol):
    """What the runner needs of a plant object.

    ``reset(x0)`` is called once per run with ``x(0) = (q1, q2, q̇1, q̇2)`` (rad, rad/s) as
    a float64 array; ``step(tau)`` holds ``tau = (τ_hip, τ_knee)`` (N·m at the joints,
    control plus disturbance) over one sampling period and returns ``x(k+1)``, any
    sequence of 4 real numbers. An exception from either stops the run with
    :class:`exoctl.PlantError` (the exception is its ``__cause__``).
    """

    def reset(self, x0: NDArray[np.float64]) -> object: ...
    def step(self, tau: NDArray[np.float64]) -> Any: ...


@dataclass(frozen=True)
class PlantEntry:
    """One named plant.

    Attributes
    ----------
    name : str
        The name scenario files use.
    description : str
        One line for listings and docs.
    factory : str or None
        ``"module:function"`` returning a plant object for a scenario; ``None`` for the
        core's own plants. Imported only when a run needs it.
    model : bool
        Whether the plant simulates a model file of its own (OpenSim's subject): it
        takes :attr:`exoctl.Scenario.model`, and the segments of the scenario's plant
        leg are the model's (only its ``scale`` and ``exo`` act on the plant).
    """

    name: str
    description: str
    factory: str | None = None
    model: bool = False

    @property
    def in_core(self) -> bool:
        """True for the core's own plants."""
        return self.factory is None

    def build(self, scenario: Scenario) -> Any:
        """The plant object for `scenario` (core plants have none: ``None``)."""
        if self.factory is None:
            return None
        return _load(self.factory)(scenario)


def _load(target: str) -> Callable[..., Any]:
    module, _, name = target.partition(":")
    fn: Callable[..., Any] = getattr(importlib.import_module(module), name)
    return fn


_REGISTRY: dict[str, PlantEntry] = {}


def register(entry: PlantEntry) -> None:
    """Add a named plant (replacing one of the same name, except a core plant).

    Parameters
    ----------
    entry : PlantEntry

    Raises
    ------
    ConfigError
        If `entry` would replace one of the core's plants.
    """
    old = _REGISTRY.get(entry.name)
    if old is not None and old.in_core:
        raise config_error(f"plant {entry.name!r} is one of the core's plants")
    _REGISTRY[entry.name] = entry


def names() -> tuple[str, ...]:
    """Every registered plant name: the core's first."""
    return tuple(_REGISTRY)


def get(name: str) -> PlantEntry:
    """The entry called `name`.

    Raises
    ------
    ConfigError
        For an unknown name (the message lists the known ones).
    """
    try:
        return _REGISTRY[name]
    except (KeyError, TypeError):
        listed = ", ".join(repr(n) for n in _REGISTRY)
        if not isinstance(name, str):
            raise config_error(
                f"plant must be a plant's name, got {_validate.shown(name)}"
                f" ({type(name).__name__}): expected one of {listed}"
            ) from None
        raise config_error(f"unknown plant {name[:80]!r}: expected one of {listed}") from None


_CORE_DESCRIPTIONS = {
    "continuous": "RK4 integration of the Lagrangian dynamics, zero-order-hold torque",
    "discrete": "the paper's discrete Lagrangian model, eq. (7)",
}
for _name in _core.PLANTS:
    register(PlantEntry(_name, _CORE_DESCRIPTIONS.get(_name, "a core plant")))
register(
    PlantEntry(
        "opensim-leg",
        "the plant leg as an OpenSim model (co-simulation; needs exoctl[opensim])",
        factory="exoctl.plants.opensim:plant_for",
    )
)
register(
    PlantEntry(
        "opensim-human",
        "an OpenSim model (default subject01), passive muscles (co-simulation; needs "
        "exoctl[opensim])",
        factory="exoctl.plants.opensim:plant_for",
        model=True,
    )
)

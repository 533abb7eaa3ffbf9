"""Compiled core of exoctl (Rust, via pyo3): leg dynamics, controllers, closed-loop runner.

Hand-written stub; checked with ``python -m mypy.stubtest exoctl._core``.
"""

from collections.abc import Sequence
from typing import Any, final

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "DEFAULT_SUBSTEPS",
    "ConfigError",
    "Controller",
    "DivergenceError",
    "ExoError",
    "JointLimitError",
    "Leg",
    "NonFiniteInputError",
    "__version__",
    "batch_threads",
    "check_controller",
    "controller_defaults",
    "disturbance_series",
    "exoskeleton_limits",
    "integrate",
    "simulate",
    "simulate_batch",
    "step_latencies",
]

__version__: str
DEFAULT_SUBSTEPS: int

_Array = NDArray[np.float64]
_ParamValue = float | list[float] | int | str

class ExoError(Exception):
    """Base class of every exoctl error."""

class ConfigError(ExoError, ValueError):
    """An invalid parameter, name, shape or input value."""

class DivergenceError(ExoError):
    """The closed loop produced a non-finite state, torque or sliding variable."""

    step: int
    t: float
    partial: dict[str, _Array]

class NonFiniteInputError(ExoError, ValueError):
    """``Controller.step`` refused a sample with a NaN or infinite component; the
    controller is unchanged."""

    input: str
    component: int
    value: float

class JointLimitError(ExoError):
    """A joint left its allowed range: the run stopped safely."""

    step: int
    t: float
    joint: int
    q: float
    partial: dict[str, _Array]

@final
class Leg:
    """Two-link swing leg (thigh, shank + foot), SI units, inertias about each COM."""

    def __new__(
        cls,
        m1: float,
        m2: float,
        l1: float,
        l2: float,
        lc1: float,
        lc2: float,
        i1: float,
        i2: float,
        g: float = 9.81,
    ) -> Leg: ...
    @staticmethod
    def winter(body_mass: float = 72.6, height: float = 1.814) -> Leg: ...
    def with_exo(
        self,
        thigh_mass: float = 0.0,
        thigh_com: float = 0.0,
        thigh_inertia: float = 0.0,
        shank_mass: float = 0.0,
        shank_com: float = 0.0,
        shank_inertia: float = 0.0,
    ) -> Leg: ...
    def __reduce__(self) -> tuple[type[Leg], tuple[float, ...]]: ...
    @property
    def m1(self) -> float: ...
    @property
    def m2(self) -> float: ...
    @property
    def l1(self) -> float: ...
    @property
    def l2(self) -> float: ...
    @property
    def lc1(self) -> float: ...
    @property
    def lc2(self) -> float: ...
    @property
    def i1(self) -> float: ...
    @property
    def i2(self) -> float: ...
    @property
    def g(self) -> float: ...
    def to_dict(self) -> dict[str, float]: ...
    def mass_matrix(self, q: ArrayLike) -> _Array: ...
    def coriolis(self, q: ArrayLike, qd: ArrayLike) -> _Array: ...
    def gravity(self, q: ArrayLike) -> _Array: ...
    def potential(self, q: ArrayLike) -> float: ...
    def kinetic(self, q: ArrayLike, qd: ArrayLike) -> float: ...

@final
class Controller:
    """A discrete sliding-mode controller stepped one control period per call."""

    def __new__(
        cls,
        name: str,
        params: dict[str, _ParamValue] | None = None,
        leg: Leg | None = None,
        dt: float = 0.001,
    ) -> Controller: ...
    def step(
        self, x: Sequence[float], x_ref: Sequence[float], x_ref_next: Sequence[float]
    ) -> tuple[tuple[float, float], tuple[float, float]]:
        """One control update; a non-finite sample raises `NonFiniteInputError` and
        changes nothing."""
    def reset(self) -> None: ...
    def __copy__(self) -> Controller: ...
    def __deepcopy__(self, memo: Any, /) -> Controller: ...
    def __getstate__(self) -> tuple[int, list[int], bytes]:
        """The internal state: ``(version, counters, values as little-endian f64 bytes)``."""
    def __setstate__(self, state: tuple[int, list[int], bytes], /) -> None:
        """Restores a `__getstate__` state; one that does not fit raises `ConfigError`."""
    def __reduce__(
        self,
    ) -> tuple[
        type[Controller],
        tuple[str, dict[str, _ParamValue], Leg, float],
        tuple[int, list[int], bytes],
    ]: ...
    @property
    def name(self) -> str: ...
    @property
    def dt(self) -> float: ...
    @property
    def leg(self) -> Leg: ...
    @property
    def params(self) -> dict[str, _ParamValue]: ...

def controller_defaults(name: str) -> dict[str, _ParamValue]:
    """Every parameter of controller `name` ("csmc", "ftsmc", "afoftsmc") with its default.

    Per-joint parameters are ``[hip, knee]`` lists (a single number sets both). String
    choices: FTSMC ``law`` = "consistent" | "literal"; AFOFTSMC ``fractional_at`` =
    "next" | "current" and ``fractional_kernel`` = "exact" (default: the paper's
    finite-memory Grünwald-Letnikov sum, O(memory) per step) | "soe" (the newest 32
    samples exact, older weights compressed into a sum of exponentials: O(1) in memory
    per step, weights within about 1e-9 relative of the exact ones, needs
    -2 < lambda < 1; worth it for memories of about 1000 samples and more).
    """

def disturbance_series(
    *, kind: str, amplitude: float, frequency: float, steps: int, dt: float
) -> _Array: ...
def exoskeleton_limits() -> dict[str, list[float]]: ...
def integrate(
    *,
    leg: Leg,
    x0: Sequence[float],
    tau: _Array,
    dt: float,
    plant: str = "continuous",
    substeps: int = 2,
) -> dict[str, _Array]: ...
def check_controller(
    name: str, params: dict[str, _ParamValue] | None, dt: float = 0.001
) -> None: ...
def simulate(
    *,
    leg: Leg,
    true_leg: Leg,
    controller: str,
    params: dict[str, _ParamValue],
    plant: str,
    substeps: int,
    q_ref: _Array,
    qd_ref: _Array,
    x0: _Array,
    dt: float,
    disturbance: str,
    amplitude: float,
    frequency: float,
    max_torque: Sequence[float] | None = None,
    max_rate: Sequence[float] | None = None,
    joint_min: Sequence[float] | None = None,
    joint_max: Sequence[float] | None = None,
) -> dict[str, _Array]: ...
def simulate_batch(jobs: list[dict[str, Any]]) -> list[dict[str, _Array] | ExoError]:
    """Run every job (one dict of ``simulate``'s keyword arguments each) on every core.

    The GIL is released while the runs compute. Returns, in input order, each run's
    result dict or, for a failed run, the exception ``simulate`` would raise (not raised).
    """

def step_latencies(job: dict[str, Any], repeats: int = 1) -> _Array:
    """Wall time of each ``Controller::step`` of `job`'s closed loop, ns (Rust-side clock,
    its own cost subtracted), for `repeats` runs: shape ``(repeats * N,)``."""

def batch_threads() -> int:
    """Threads ``simulate_batch`` runs on (one per core unless ``RAYON_NUM_THREADS``)."""

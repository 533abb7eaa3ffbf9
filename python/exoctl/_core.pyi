"""Compiled core of exoctl (Rust, via pyo3): leg dynamics, controllers, closed-loop runner.

Hand-written stub; checked with ``python -m mypy.stubtest exoctl._core``.
"""

from collections.abc import Callable, Mapping, Sequence
from typing import Any, Literal, Protocol, final

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "CONTROLLERS",
    "DEFAULT_SUBSTEPS",
    "DISTURBANCES",
    "ENV_STOPS",
    "LEVANT_LAMBDA0",
    "LEVANT_LAMBDA1",
    "MAX_BATCH_STEPS",
    "MAX_DELAY",
    "MAX_MEMORY",
    "MAX_STEPS",
    "MAX_SUBSTEPS",
    "METRIC_COLUMNS",
    "OUTCOMES",
    "PLANTS",
    "VELOCITY_ESTIMATORS",
    "ConfigError",
    "Controller",
    "DivergenceError",
    "EnvBatch",
    "ExoError",
    "Job",
    "JointLimitError",
    "LegParams",
    "NonFiniteInputError",
    "PlantError",
    "Reference",
    "__version__",
    "batch_threads",
    "check_controller",
    "check_disturbance",
    "check_limits",
    "check_plant",
    "check_realism",
    "controller_defaults",
    "controller_params",
    "disturbance_series",
    "exoskeleton_limits",
    "integrate",
    "simulate",
    "simulate_batch",
    "step_latencies",
    "steps_for",
    "summarize",
    "summarize_batch",
]

__version__: str
#: RK4 substeps per period of the default continuous plant.
DEFAULT_SUBSTEPS: int
#: The largest substep count a plant accepts.
MAX_SUBSTEPS: int
#: The most control steps one run may have.
MAX_STEPS: int
#: The most steps, over all its runs, one ``simulate_batch`` call keeps.
MAX_BATCH_STEPS: int
#: The longest AFOFTSMC fractional memory, samples.
MAX_MEMORY: int
#: Controller names, in the order of the paper's Table 1.
CONTROLLERS: list[str]
#: The core's plant names.
PLANTS: list[str]
#: Disturbance kinds.
DISTURBANCES: list[str]
#: The columns of a metrics-mode row, ``(name, unit, description)``, in order.
METRIC_COLUMNS: list[tuple[str, str, str]]
#: How a metrics-mode run can end (besides ``"error"``: it could not start).
OUTCOMES: list[str]
#: The velocity estimators of a ``[sensing]`` section.
VELOCITY_ESTIMATORS: list[str]
#: The longest computation delay, samples.
MAX_DELAY: int
#: Levant's differentiator gains from the literature (Levant 1998, 2003).
LEVANT_LAMBDA0: float
LEVANT_LAMBDA1: float
#: ``EnvBatch`` stop codes' names, indexed by code: "", "joint_limit", "diverged".
ENV_STOPS: list[str]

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
    """``Controller.step`` refused a sample with a component that is NaN, infinite or
    beyond ±1e6 (``MAX_SAMPLE``); the controller is unchanged."""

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

class PlantError(ExoError):
    """A plant object raised: the run stopped at that step (the exception is the cause)."""

    step: int
    t: float
    partial: dict[str, _Array]

@final
class LegParams:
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
    ) -> LegParams: ...
    @staticmethod
    def winter(body_mass: float = 72.6, height: float = 1.814) -> LegParams: ...
    def with_exo(
        self,
        thigh_mass: float = 0.0,
        thigh_com: float = 0.0,
        thigh_inertia: float = 0.0,
        shank_mass: float = 0.0,
        shank_com: float = 0.0,
        shank_inertia: float = 0.0,
    ) -> LegParams: ...
    def scaled(self, mass: float = 1.0, length: float = 1.0, inertia: float = 1.0) -> LegParams: ...
    def __hash__(self) -> int: ...
    def __reduce__(self) -> tuple[type[LegParams], tuple[float, ...]]: ...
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

class _LegRecipe(Protocol):
    """What builds a leg (``exoctl.LegSpec``)."""

    def build(self) -> LegParams: ...

@final
class Controller:
    """A discrete sliding-mode controller stepped one control period per call."""

    def __new__(
        cls,
        name: str,
        params: dict[str, _ParamValue] | None = None,
        leg: LegParams | _LegRecipe | None = None,
        dt: float = 0.001,
    ) -> Controller: ...
    def step(
        self, x: Sequence[float], x_ref: Sequence[float], x_ref_next: Sequence[float]
    ) -> tuple[tuple[float, float], tuple[float, float]]:
        """One control update from 4 real numbers each (a sequence or a float64 array;
        anything else is a `ConfigError`); a sample with a component that is not finite or
        beyond ±1e6 raises `NonFiniteInputError` and changes nothing."""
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
        tuple[str, dict[str, _ParamValue], LegParams, float],
        tuple[int, list[int], bytes],
    ]: ...
    @property
    def name(self) -> str: ...
    @property
    def dt(self) -> float: ...
    @property
    def leg(self) -> LegParams: ...
    @property
    def params(self) -> dict[str, _ParamValue]: ...

def controller_defaults(name: str) -> dict[str, _ParamValue]:
    """Every parameter of controller `name` with its default.

    `name` is "csmc", "ftsmc" or "afoftsmc", in any case ("AFOFTSMC" and "Csmc" work).
    Per-joint parameters are ``[hip, knee]`` lists (a single number sets both). String
    choices: FTSMC ``law`` = "consistent" | "literal"; AFOFTSMC ``fractional_at`` =
    "next" | "current" and ``fractional_kernel`` = "exact" (default: the paper's
    finite-memory Grünwald-Letnikov sum, O(memory) per step) | "soe" (the newest 32
    samples exact, older weights compressed into a sum of exponentials: O(1) in memory
    per step, weights within about 1e-9 relative of the exact ones, needs
    -2 < lambda < 1; worth it for memories of about 1000 samples and more).

    Every parameter's unit, meaning and equation in the paper (the core's one table:
    :func:`controller_params` returns it with the defaults, ``exoctl params NAME`` prints
    it; tests/test_params.py checks that this list matches it):

    csmc
        ``c`` : 1/s, eq. (50)
            surface slopes c of s = c e + de/dt
        ``q_c`` : 1/s, eq. (49)
            reaching rates of (1 - q_c T) s; not in the paper, default AFOFTSMC's sigma
        ``eps`` : rad/s^2, eq. (49)
            switching gains of the eps T sgn(s) term
    ftsmc
        ``c1`` : 1/s, eq. (52)
            linear slopes of s = c1 e + de/dt + c2 |e|^alpha sgn(e)
        ``c2`` : rad^(1-alpha)/s, eq. (52)
            terminal gains of the surface's |e|^alpha sgn(e) term
        ``alpha`` : 1, eq. (52)
            terminal exponent in (0, 1); not in the paper, default AFOFTSMC's beta
        ``q_c`` : 1/s, eq. (51)
            reaching rates of (1 - q_c T) s; not in the paper, default as CSMC
        ``eps`` : rad/s^2, eq. (51)
            switching gains of the eps T sgn(s) term
        ``law`` : -, eq. (51)
            "consistent": law derived from (52); "literal": (51) as printed (anti-stable)
    afoftsmc
        ``c1`` : 1/s, eq. (15)
            linear slopes of s = c1 e + de/dt + c2 D^lambda[|e|^beta sgn(e)]
        ``c2`` : rad^(1-beta)·s^(lambda-1), eq. (15)
            gains of the surface's fractional term
        ``lambda`` : 1, eq. (11), (15)
            order of the Grünwald-Letnikov operator D^lambda (< 0: an integral)
        ``beta`` : 1, eq. (15)
            terminal exponent q/p, q and p odd, 0 < beta < 1 ("3/5" accepted)
        ``eps`` : rad/s, eq. (19)
            adaptation width of P = 1 - exp(-(s/eps)^(2m)); large eps: nearly dead-beat
        ``m`` : 1, eq. (19)
            adaptation exponent of P = 1 - exp(-(s/eps)^(2m))
        ``delta`` : (rad/s)^(-alpha)/s, eq. (19)
            gain of Phi = delta |s| in the reaching term T P Phi |s|^alpha sgn(s)
        ``sigma`` : 1/s, eq. (19)
            reaching rates of Q = 1 - sigma T (needs 0 < sigma T < 1)
        ``alpha`` : 1, eq. (19)
            reaching exponent in (0, 1) of the |s|^alpha sgn(s) term
        ``memory`` : samples, eq. (13)
            memory length L of D^lambda; not in the paper, default from scripts/sweep_memory.py
        ``fractional_at`` : -, eq. (18)
            step of D^lambda in u_eq: "next" (k+1, obeys (19) exactly) or "current" (k)
        ``fractional_kernel`` : -, eq. (13)
            "exact": the finite GL sum, O(L) per step; "soe": exponential sum, O(1) in L
    """

def controller_params(name: str) -> list[dict[str, Any]]:
    """Every parameter of controller `name` (any case), in order, as dicts with keys
    ``name``, ``default`` (as in :func:`controller_defaults`), ``unit`` (SI; "1" for
    dimensionless numbers, "-" for string choices), ``meaning`` (one line) and
    ``equation`` (the paper's equation numbers, e.g. "(19)").
    """

def disturbance_series(
    *, kind: str, amplitude: float, frequency: float, steps: int, dt: float
) -> _Array: ...
def exoskeleton_limits() -> dict[str, list[float]]: ...
def integrate(
    *,
    leg: LegParams,
    x0: Sequence[float],
    tau: _Array,
    dt: float,
    plant: str = "continuous",
    substeps: int = 2,
) -> dict[str, _Array]: ...
def check_controller(
    name: str, params: Mapping[str, _ParamValue] | None, dt: float = 0.001
) -> None:
    """Check `params` for controller `name` at period `dt` (ConfigError if invalid)."""

def check_plant(name: str, substeps: int = 2) -> None:
    """Check a core plant name and substep count (ConfigError if invalid)."""

def check_disturbance(kind: str, amplitude: float, frequency: float) -> None:
    """Check a disturbance (ConfigError if invalid)."""

def check_realism(
    sensing: Mapping[str, object] | None = None,
    actuation: Mapping[str, object] | None = None,
    joints: Mapping[str, object] | None = None,
) -> None:
    """Check the ``[sensing]``, ``[actuation]`` and ``[joints]`` sections as a job would."""

def check_limits(
    max_torque: Sequence[float] | None = None,
    max_rate: Sequence[float] | None = None,
    joint_min: Sequence[float] | None = None,
    joint_max: Sequence[float] | None = None,
) -> None:
    """Check safety limits (ConfigError if invalid; ``inf`` is no limit at that joint)."""

def steps_for(dt: float, duration: float) -> int:
    """Steps of a run: ``duration / dt``, a whole number in ``1 ..= MAX_STEPS``."""

@final
class Reference:
    """Reference samples ``x_d(k)`` at ``t_k = k dt``, ``k = 0..N``, shared by jobs."""

    def __new__(cls, q: ArrayLike, qd: ArrayLike, dt: float) -> Reference: ...
    @property
    def q(self) -> _Array: ...
    @property
    def qd(self) -> _Array: ...
    @property
    def dt(self) -> float: ...
    @property
    def steps(self) -> int: ...

@final
class Job:
    """One run's inputs, validated by the core when built; run with ``simulate``."""

    def __new__(
        cls,
        *,
        reference: Reference,
        leg: LegParams,
        controller: str,
        params: Mapping[str, _ParamValue] | None = None,
        true_leg: LegParams | None = None,
        plant: str | None = "continuous",
        substeps: int = 2,
        initial_error: Sequence[float] | None = None,
        disturbance: str = "none",
        amplitude: float = 0.0,
        frequency: float = 0.0,
        max_torque: Sequence[float] | None = None,
        max_rate: Sequence[float] | None = None,
        joint_min: Sequence[float] | None = None,
        joint_max: Sequence[float] | None = None,
        disturbance_samples: _Array | None = None,
        sensing: Mapping[str, object] | None = None,
        actuation: Mapping[str, object] | None = None,
        joints: Mapping[str, object] | None = None,
    ) -> Job: ...
    @property
    def reference(self) -> Reference: ...
    @property
    def controller(self) -> str: ...
    @property
    def params(self) -> dict[str, _ParamValue]: ...
    @property
    def plant(self) -> str | None: ...
    @property
    def steps(self) -> int: ...
    @property
    def dt(self) -> float: ...
    @property
    def x0(self) -> tuple[float, float, float, float]: ...
    @property
    def leg(self) -> LegParams: ...
    @property
    def true_leg(self) -> LegParams: ...

class _Plant(Protocol):
    def reset(self, x0: _Array, /) -> object: ...
    def step(self, tau: _Array, /) -> Any: ...

def simulate(
    job: Job,
    *,
    plant: _Plant | None = None,
    progress: Callable[[int, int], object] | None = None,
) -> dict[str, _Array]:
    """Run `job` on its built-in plant (GIL released) or on the plant object `plant`;
    ``progress(done, total)`` (steps) at the start, about every 20 ms and at the end."""

def simulate_batch(jobs: Sequence[Job]) -> list[dict[str, _Array] | ExoError]:
    """Run every job on every core; a failed run's exception in its slot (not raised)."""

def summarize(job: Job, *, plant: _Plant | None = None) -> dict[str, Any]:
    """Run `job` in metrics mode (no trace): ``metrics`` (``METRIC_COLUMNS`` order),
    ``outcome``, ``stop_step``, ``steps``, ``error``."""

def summarize_batch(jobs: Sequence[Job]) -> dict[str, Any]:
    """``summarize`` of every job on every core: ``metrics`` of shape
    ``(len(jobs), len(METRIC_COLUMNS))``, ``outcome`` and ``error`` lists, ``stop_step``
    and ``steps`` int64 arrays."""

def step_latencies(job: Job, repeats: int = 1) -> _Array:
    """Wall time of each ``Controller::step`` of `job`'s closed loop, ns (Rust-side clock,
    its own cost subtracted), for `repeats` runs: shape ``(repeats * N,)``."""

def batch_threads() -> int:
    """Threads ``simulate_batch`` runs on (one per core unless ``RAYON_NUM_THREADS``)."""

@final
class EnvBatch:
    """Reinforcement-learning environments over `jobs` (built-in plants), stepped one
    control step per call by the core's closed loop (``exoctl.envs`` wraps it)."""

    def __new__(
        cls,
        jobs: Sequence[Job],
        num_envs: int,
        *,
        action: Literal["torque", "residual"],
        observe_sliding: bool = False,
        position_weight: Sequence[float],
        velocity_weight: Sequence[float],
        rate_weight: Sequence[float],
        stop_penalty: float,
    ) -> EnvBatch: ...
    @property
    def num_envs(self) -> int: ...
    @property
    def num_jobs(self) -> int: ...
    @property
    def obs_dim(self) -> int: ...
    @property
    def steps(self) -> list[int]: ...
    def position(self, env: int) -> tuple[int, int]:
        """``(job, step)`` of environment `env`."""
    def reset(self, env: int, job: int) -> _Array:
        """Start environment `env` at step 0 of `job`; return its observation."""
    def step(
        self, env: int, action: ArrayLike
    ) -> tuple[_Array, float, bool, bool, int, ExoError | None]:
        """One step of `env`: ``(observation, reward, terminated, truncated, stop code,
        stop error)``."""
    def step_all(
        self,
        actions: _Array,
        reset_to: NDArray[np.int64],
        obs: _Array,
        reward: _Array,
        terminated: NDArray[np.bool_],
        truncated: NDArray[np.bool_],
        stop: NDArray[np.uint8],
    ) -> None:
        """Every environment one step; an entry ``reset_to[i] >= 0`` resets environment
        `i` to that job instead (next-step autoreset). Writes each output's rows."""

"""``exoctl/GaitTracking-v0``: the exoskeleton's gait-tracking loop as a Gymnasium environment.

Every step is one control step of the core's closed loop (``exoctl._core.EnvBatch``, the
runner's own step function): this module only draws episodes, holds the NumPy buffers
the core writes into and speaks Gymnasium's API.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from numpy.typing import NDArray

from exoctl import _core, plants
from exoctl import _validate as v
from exoctl.scenario import CONTROLLERS, DisturbanceSpec, LegScale, LegSpec, LimitsSpec, Scenario
from exoctl.simulation import job_for

__all__ = [
    "DEFAULT_DISTURBANCES",
    "DEFAULT_START_TIMES",
    "DEFAULT_SUBJECTS",
    "ENV_ID",
    "MAX_EPISODES",
    "Episode",
    "GaitTrackingEnv",
    "GaitTrackingVectorEnv",
    "default_scenarios",
]

Array = NDArray[np.float64]

#: The id :mod:`exoctl.envs` registers with Gymnasium.
ENV_ID = "exoctl/GaitTracking-v0"

#: Subjects of the default episodes: the plant's leg is the paper's subject scaled
#: (:class:`exoctl.LegScale`: masses, lengths), the controller keeps the paper subject's
#: model, so every subject but the first is a model mismatch.
DEFAULT_SUBJECTS: tuple[LegScale, ...] = (
    LegScale(),
    LegScale(mass=0.85, length=0.95),
    LegScale(mass=1.15, length=1.05),
)
#: Disturbances of the default episodes: the paper's eq. (53), none, and a 2 Hz,
#: 10 N·m joint torque.
DEFAULT_DISTURBANCES: tuple[DisturbanceSpec, ...] = (
    DisturbanceSpec(),
    DisturbanceSpec.none(),
    DisturbanceSpec(kind="sin_time", amplitude=10.0, frequency=2.0),
)
#: Where in the stride the default episodes start, s (the bundled stride lasts 1.1 s).
DEFAULT_START_TIMES: tuple[float, ...] = (0.0, 0.3, 0.6, 0.9)

#: Most episodes (scenarios x start times) of one environment. Each episode's job is
#: built up front (100,000 take about 1.5 s); the default set has 36 and a training set
#: a few hundred, while 10**7 start times ran for minutes before any check failed.
MAX_EPISODES = 100_000

#: Default action bound of the torque action, N·m per joint: the peak torque of the
#: exoskeleton profile (:meth:`exoctl.LimitsSpec.exoskeleton`).
TORQUE_BOUND = 100.0
#: Default action bound of the residual action, N·m per joint.
RESIDUAL_BOUND = 20.0

_Pair = float | Sequence[float]


def default_scenarios(controller: str = "afoftsmc", *, duration: float = 3.0) -> list[Scenario]:
    """The default episodes' scenarios: the paper's setup for each subject and disturbance.

    Each is :meth:`exoctl.Scenario.paper` with the exoskeleton's limits
    (:meth:`exoctl.LimitsSpec.exoskeleton`: 100 N·m, 10⁴ N·m/s, and the joint range
    whose violation ends an episode), one of :data:`DEFAULT_SUBJECTS` as the plant's leg
    and one of :data:`DEFAULT_DISTURBANCES`: 9 scenarios, subjects outermost.

    Parameters
    ----------
    controller : str
        The scenarios' controller (the one a residual action is added to).
    duration : float
        Episode length, s.

    Returns
    -------
    list of Scenario
    """
    base = Scenario.paper().replace(
        controller=controller, duration=duration, limits=LimitsSpec.exoskeleton()
    )
    return [
        base.replace(true_leg=None if scale == LegScale() else LegSpec(scale=scale), disturbance=d)
        for scale in DEFAULT_SUBJECTS
        for d in DEFAULT_DISTURBANCES
    ]


@dataclass(frozen=True)
class Episode:
    """One episode an environment can be reset to.

    Attributes
    ----------
    scenario : Scenario
        What runs (plant, legs, controller, disturbance, limits, duration).
    start : float
        Where in the reference the episode starts, s (:func:`exoctl.job_for`'s `start`).
    """

    scenario: Scenario
    start: float = 0.0


def _pair(name: str, value: _Pair) -> tuple[float, float]:
    """A per-joint pair from one number (both joints) or two."""
    if isinstance(value, numbers.Real) and not isinstance(value, bool):
        x = v.real(name, value)
        return (x, x)
    a, b = v.real_vector(name, value, 2)
    return (a, b)


class _Core:
    """What both environment classes build from their keyword arguments: the episodes,
    the core's batch and the spaces."""

    def __init__(
        self,
        num_envs: int,
        scenarios: Scenario | Sequence[Scenario] | None,
        start_times: Sequence[float] | None,
        residual_to: str | None,
        observe_sliding: bool,
        action_bound: _Pair | None,
        position_weight: _Pair,
        velocity_weight: _Pair,
        rate_weight: _Pair,
        stop_penalty: float,
    ) -> None:
        if residual_to is not None:
            if not isinstance(residual_to, str):
                raise v.config_error(
                    f"residual_to must be a controller name or None, got {v.shown(residual_to)}"
                )
            residual_to = v.choice("residual_to", residual_to.lower(), CONTROLLERS)
        if scenarios is None:
            scenarios = default_scenarios(residual_to or "afoftsmc")
            starts = DEFAULT_START_TIMES if start_times is None else start_times
        else:
            if isinstance(scenarios, Scenario):
                scenarios = [scenarios]
            if not isinstance(scenarios, Sequence):
                raise v.config_error(
                    f"scenarios must be a Scenario or a sequence of Scenarios, got "
                    f"{v.shown(scenarios)} ({type(scenarios).__name__})"
                )
            starts = (0.0,) if start_times is None else start_times
        if isinstance(starts, str | bytes) or not isinstance(starts, Sequence | np.ndarray):
            raise v.config_error(
                f"start_times must be a sequence of times in s, got {v.shown(starts)} "
                f"({type(starts).__name__})"
            )
        # Counted before any start time is checked or any job built: both cost per episode.
        count = len(scenarios) * len(starts)
        if count > MAX_EPISODES:
            raise v.config_error(
                f"an environment has at most {MAX_EPISODES} episodes (scenarios x start "
                f"times), got {len(scenarios)} x {len(starts)} = {count}"
            )
        scenarios = [_controlled(sc, residual_to) for sc in scenarios]
        starts = tuple(v.real(f"start_times[{i}]", t) for i, t in enumerate(starts))
        if not scenarios or not starts:
            raise v.config_error("an environment needs at least one scenario and one start time")
        self.episodes = tuple(Episode(sc, t) for sc in scenarios for t in starts)
        for ep in self.episodes:
            if not plants.get(ep.scenario.plant).in_core:
                raise v.config_error(
                    f"the environments step built-in plants only ({', '.join(_core.PLANTS)}); "
                    f"a scenario names plant {ep.scenario.plant!r}"
                )
        if not isinstance(observe_sliding, bool):
            raise v.config_error(
                f"observe_sliding must be True or False, got {v.shown(observe_sliding)}"
            )
        self.batch = _core.EnvBatch(
            [job_for(ep.scenario, start=ep.start) for ep in self.episodes],
            num_envs,
            action="torque" if residual_to is None else "residual",
            observe_sliding=observe_sliding,
            position_weight=_pair("position_weight", position_weight),
            velocity_weight=_pair("velocity_weight", velocity_weight),
            rate_weight=_pair("rate_weight", rate_weight),
            stop_penalty=v.real("stop_penalty", stop_penalty),
        )
        if action_bound is None:
            action_bound = TORQUE_BOUND if residual_to is None else RESIDUAL_BOUND
        bound = np.array(_pair("action_bound", action_bound))
        if not (bound > 0).all():
            raise v.config_error(f"action_bound must be > 0, got {tuple(bound)}")
        dim = self.batch.obs_dim
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(dim,), dtype=np.float64)
        self.action_space = spaces.Box(-bound, bound, dtype=np.float64)

    def draw(self, rng: np.random.Generator) -> int:
        """An episode index drawn uniformly with `rng`."""
        return int(rng.integers(len(self.episodes)))

    def episode_option(self, options: Any) -> int | None:
        """The episode index ``options["episode"]``, checked, or None."""
        episode = _checked_options(options).get("episode")
        if episode is None:
            return None
        last = len(self.episodes) - 1
        # Checked here: the core would name its own "job" index instead of the episode.
        index = v.integer("options['episode']", episode)
        if not 0 <= index <= last:
            raise v.config_error(
                f"options['episode'] = {v.shown(index)} is out of range: this environment "
                f"has episodes 0..{last}"
            )
        return index


def _seed(name: str, seed: Any) -> Any:
    """A reset seed: None, or an integer >= 0 as a Python int (Gymnasium's seeding
    refuses a NumPy integer, and its errors are not ConfigErrors)."""
    return None if seed is None else v.integer(name, seed, minimum=0)


#: The keys of ``reset(options=...)``.
RESET_OPTIONS = ("episode",)


def _checked_options(options: Any) -> Mapping[str, Any]:
    """`reset`'s options: None (no options) or a mapping of :data:`RESET_OPTIONS` keys."""
    if options is None:
        return {}
    if not isinstance(options, Mapping):
        raise v.config_error(
            f"options must be a dict such as {{'episode': 0}}, got {v.shown(options)} "
            f"({type(options).__name__})"
        )
    unknown = [k for k in options if k not in RESET_OPTIONS]
    if unknown:
        # A misspelt key ('epsiode') was ignored: the episode was drawn at random.
        raise v.config_error(
            f"reset() options: unknown key {v.shown(unknown[0])}; known keys: "
            + ", ".join(repr(k) for k in RESET_OPTIONS)
        )
    return options


def _which_env(exc: Any, actions: Array) -> Exception:
    """The core's refusal of an action (it names ``action[c]``, not the environment)
    with the index of the environment whose action it was, same type and fields."""
    column = actions[:, int(exc.component)]
    value = float(exc.value)
    hits = np.flatnonzero(np.isnan(column) if math.isnan(value) else column == value)
    if hits.size == 0:
        return exc  # type: ignore[no-any-return]
    error = type(exc)(f"environment {int(hits[0])}: {exc}")
    for name in ("input", "component", "value"):
        setattr(error, name, getattr(exc, name))
    return error  # type: ignore[no-any-return]


def _controlled(sc: Scenario, residual_to: str | None) -> Scenario:
    """`sc` with the controller a residual is added to."""
    if not isinstance(sc, Scenario):
        raise v.config_error(f"scenarios must hold Scenarios, got {type(sc).__name__}")
    if residual_to is None or sc.controller == residual_to:
        return sc
    if sc.params:
        raise v.config_error(
            f"residual_to={residual_to!r}, but a scenario sets parameters of {sc.controller!r} "
            f"({', '.join(sc.params)}): give scenarios of {residual_to!r}"
        )
    return sc.replace(controller=residual_to)


_DEFAULT_WEIGHTS: dict[str, Any] = {
    "position_weight": 1e4,
    "velocity_weight": 1.0,
    "rate_weight": 1e-3,
    "stop_penalty": 1e4,
}


class GaitTrackingEnv(gym.Env[Array, Array]):
    """The exoskeleton tracking a gait reference, one control step (1 ms) per step.

    Each episode is a :class:`~exoctl.Scenario` run by the core's closed loop from a start
    time in its reference, drawn at :meth:`reset` from a set of episodes (by default
    3 subjects, 3 disturbances and 4 start times; see :func:`default_scenarios`).

    **Observation** (float64): ``[x(k), x_d(k), x_d(k+1)]``, states in the order
    ``(q_hip, q_knee, qd_hip, qd_knee)`` in rad and rad/s, 12 numbers; with
    `observe_sliding`, also the controller's sliding variable of the last step,
    ``s(k-1)`` (zero after a reset), 14 numbers. At the last step ``x_d(N)`` stands in
    for ``x_d(N+1)``.

    **Action** (N·m at hip and knee): the joint torque demand, or with `residual_to` a
    residual added to that sliding-mode controller's torque. It is not clipped to the
    action space: the scenario's actuator limits (the motors) saturate what reaches the
    leg, as in :func:`exoctl.simulate`. A non-finite action raises
    :class:`exoctl.NonFiniteInputError` and changes nothing.

    **Reward** of the step to ``k + 1``, with ``e = x_d(k+1) - x(k+1)`` and ``u`` the
    torque the motors deliver (``u(-1) = 0``)::

        r = -sum_j [w_q,j e_q,j**2 + w_v,j e_v,j**2] - sum_j w_u,j (u_j(k) - u_j(k-1))**2

    minus `stop_penalty` at a joint-limit stop; a step that diverges gets
    ``-stop_penalty`` alone.

    **Termination**: a joint leaves the scenario's joint range (the core's
    ``JointRange``, as the runner applies it), or the state stops being finite; ``info``
    then has ``"stop"`` (``"joint_limit"`` or ``"diverged"``) and ``"error"`` (the
    :class:`exoctl.JointLimitError` or :class:`exoctl.DivergenceError` that
    :func:`exoctl.simulate` would raise, not raised). **Truncation**: after the
    scenario's ``duration / dt`` steps. Stepping an ended episode raises
    :class:`exoctl.ConfigError`.

    An episode whose actions are the controller's own torques (or, with `residual_to`,
    zero) is :func:`exoctl.simulate` of its scenario, bit for bit.

    Parameters
    ----------
    scenarios : Scenario or sequence of Scenario, optional
        The episodes' scenarios (built-in plants only); default
        :func:`default_scenarios` with the controller `residual_to` (or AFOFTSMC).
    start_times : sequence of float, optional
        Start times in the reference, s; every scenario is paired with each. Default
        :data:`DEFAULT_START_TIMES` with the default scenarios, ``(0.0,)`` with given
        ones.
    residual_to : {"afoftsmc", "csmc", "ftsmc"}, optional
        Add the action to this controller's torque; scenarios of another controller are
        switched to it (ConfigError if they set that controller's parameters). ``None``
        (default): the action is the torque.
    observe_sliding : bool
        Append the sliding variable to the observation (the scenario's controller is
        then stepped alongside a torque action).
    action_bound : float or (float, float), optional
        Half-width of the action space per joint, N·m; default 100 (torque) or 20
        (residual).
    position_weight : float or (float, float)
        ``w_q``, 1/rad²; default 1e4 (an error of 0.01 rad costs 1 per step).
    velocity_weight : float or (float, float)
        ``w_v``, s²/rad²; default 1.
    rate_weight : float or (float, float)
        ``w_u``, 1/(N·m)²; default 1e-3 (a step of 10 N·m costs 0.1).
    stop_penalty : float
        Subtracted at a stop; default 1e4. Every other term is a cost, so it must
        outweigh what the rest of an episode would cost, or ending early pays.
    render_mode : None
        No rendering.

    Attributes
    ----------
    episodes : tuple of Episode
        The episodes, in the order of ``reset(options={"episode": i})``.
    """

    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012 (Gymnasium's class attribute)

    def __init__(
        self,
        scenarios: Scenario | Sequence[Scenario] | None = None,
        *,
        start_times: Sequence[float] | None = None,
        residual_to: str | None = None,
        observe_sliding: bool = False,
        action_bound: _Pair | None = None,
        position_weight: _Pair = _DEFAULT_WEIGHTS["position_weight"],
        velocity_weight: _Pair = _DEFAULT_WEIGHTS["velocity_weight"],
        rate_weight: _Pair = _DEFAULT_WEIGHTS["rate_weight"],
        stop_penalty: float = _DEFAULT_WEIGHTS["stop_penalty"],
        render_mode: str | None = None,
    ) -> None:
        if render_mode is not None:
            raise v.config_error(
                f"GaitTrackingEnv renders nothing; render_mode={v.shown(render_mode)}"
            )
        self._core = _Core(
            1,
            scenarios,
            start_times,
            residual_to,
            observe_sliding,
            action_bound,
            position_weight,
            velocity_weight,
            rate_weight,
            stop_penalty,
        )
        self.episodes = self._core.episodes
        self.observation_space = self._core.observation_space
        self.action_space = self._core.action_space
        self.render_mode = None
        self._batch = self._core.batch

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Array, dict[str, Any]]:
        """Start an episode drawn from :attr:`episodes` with :attr:`np_random`.

        Parameters
        ----------
        seed : int, optional
            Reseeds :attr:`np_random` (Gymnasium's convention).
        options : dict, optional
            ``{"episode": i}`` starts episode ``i`` instead of a drawn one.

        Returns
        -------
        observation : ndarray
        info : dict
            ``{"episode": i}``.
        """
        super().reset(seed=_seed("seed", seed))
        episode = self._core.episode_option(options)
        if episode is None:
            episode = self._core.draw(self.np_random)
        return self._batch.reset(0, episode), {"episode": episode}

    def step(self, action: Array) -> tuple[Array, SupportsFloat, bool, bool, dict[str, Any]]:
        """One control step under `action` (see the class docs).

        Parameters
        ----------
        action : array_like, shape (2,)
            Torques at hip and knee, N·m.

        Returns
        -------
        observation, reward, terminated, truncated, info
        """
        obs, reward, terminated, truncated, code, error = self._batch.step(0, action)
        info: dict[str, Any] = {}
        if code:
            info = {"stop": _core.ENV_STOPS[code], "error": error}
        return obs, reward, terminated, truncated, info


class GaitTrackingVectorEnv(VectorEnv[Array, Array, NDArray[Any]]):
    """`num_envs` :class:`GaitTrackingEnv` stepped together in one call of the core.

    Gymnasium's vector API with next-step autoreset (``metadata["autoreset_mode"]``): the
    step after an episode ends resets that environment (its action is ignored, its
    reward is 0 and both flags are false) to an episode drawn with its own generator.
    ``reset(seed=s)`` seeds environment ``i`` with ``s + i``, so environment ``i`` draws
    the episodes a :class:`GaitTrackingEnv` reset with seed ``s + i`` draws, and the
    vector environment equals ``num_envs`` single ones stepped with the same actions.

    ``info`` holds ``"episode"`` (with mask ``"_episode"``) for the environments that
    were reset, and ``"stop"`` (``"joint_limit"``, ``"diverged"``; mask ``"_stop"``) for
    those that stopped.

    Parameters
    ----------
    num_envs : int
        Number of environments (>= 1).
    scenarios, start_times, residual_to, observe_sliding, action_bound, \
position_weight, velocity_weight, rate_weight, stop_penalty, render_mode
        As :class:`GaitTrackingEnv`.
    """

    metadata: dict[str, Any] = {  # noqa: RUF012 (Gymnasium's class attribute)
        "autoreset_mode": AutoresetMode.NEXT_STEP,
        "render_modes": [],
    }

    def __init__(
        self,
        num_envs: int = 1,
        scenarios: Scenario | Sequence[Scenario] | None = None,
        *,
        start_times: Sequence[float] | None = None,
        residual_to: str | None = None,
        observe_sliding: bool = False,
        action_bound: _Pair | None = None,
        position_weight: _Pair = _DEFAULT_WEIGHTS["position_weight"],
        velocity_weight: _Pair = _DEFAULT_WEIGHTS["velocity_weight"],
        rate_weight: _Pair = _DEFAULT_WEIGHTS["rate_weight"],
        stop_penalty: float = _DEFAULT_WEIGHTS["stop_penalty"],
        render_mode: str | None = None,
    ) -> None:
        if render_mode is not None:
            raise v.config_error(
                f"GaitTrackingVectorEnv renders nothing; render_mode={v.shown(render_mode)}"
            )
        n = v.integer("num_envs", num_envs, minimum=1)
        self._core = _Core(
            n,
            scenarios,
            start_times,
            residual_to,
            observe_sliding,
            action_bound,
            position_weight,
            velocity_weight,
            rate_weight,
            stop_penalty,
        )
        self.num_envs = n
        self.episodes = self._core.episodes
        self.single_observation_space = self._core.observation_space
        self.single_action_space = self._core.action_space
        self.observation_space = batch_space(self.single_observation_space, n)
        self.action_space = batch_space(self.single_action_space, n)
        self.render_mode = None
        self._batch = self._core.batch
        dim = self._batch.obs_dim
        self._obs = np.zeros((n, dim))
        self._reward = np.zeros(n)
        self._terminated = np.zeros(n, dtype=np.bool_)
        self._truncated = np.zeros(n, dtype=np.bool_)
        self._stop = np.zeros(n, dtype=np.uint8)
        self._reset_to = np.full(n, -1, dtype=np.int64)
        self._pending = False
        self._rngs = [seeding.np_random()[0] for _ in range(n)]

    def reset(
        self,
        *,
        seed: int | Sequence[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[Array, dict[str, Any]]:
        """Start an episode in every environment.

        Parameters
        ----------
        seed : int or sequence of int or None, optional
            ``s``: environment ``i`` is seeded with ``s + i``; a sequence gives each
            environment's seed; ``None`` keeps the generators (fresh ones at the first
            reset).
        options : dict, optional
            ``{"episode": i}`` (an int, or one per environment) starts those episodes
            instead of drawn ones.

        Returns
        -------
        observations : ndarray, shape (num_envs, obs_dim)
        info : dict
            ``"episode"``: the episode index of each environment.
        """
        n = self.num_envs
        if seed is not None:
            given: Any = seed
            one = isinstance(given, numbers.Integral) and not isinstance(given, bool)
            if one:
                first = _seed("seed", given)
                seeds: list[int | None] = [first + i for i in range(n)]
            elif isinstance(seed, Sequence | np.ndarray) and not isinstance(seed, str | bytes):
                seeds = [_seed(f"seed[{i}]", s) for i, s in enumerate(seed)]
            else:
                raise v.config_error(
                    f"reset() seed must be an int or one per environment, got {v.shown(seed)}"
                )
            if len(seeds) != n:
                raise v.config_error(f"reset() got {len(seeds)} seeds for {n} environments")
            self._rngs = [seeding.np_random(s)[0] for s in seeds]
            if one:
                super().reset(seed=first)
        chosen: Any = _checked_options(options).get("episode")
        if chosen is not None and (isinstance(chosen, numbers.Integral) or np.ndim(chosen) == 0):
            chosen = [chosen] * n
        elif chosen is not None and (isinstance(chosen, str | bytes) or len(chosen) != n):
            raise v.config_error(
                f"options['episode'] must be an episode index or {n}, one per environment, "
                f"got {v.shown(chosen)}"
            )
        episodes = np.empty(n, dtype=np.int64)
        for i in range(n):
            pick = None if chosen is None else self._core.episode_option({"episode": chosen[i]})
            episodes[i] = self._core.draw(self._rngs[i]) if pick is None else pick
            self._obs[i] = self._batch.reset(i, int(episodes[i]))
        self._reset_to.fill(-1)
        self._pending = False
        return self._obs.copy(), {"episode": episodes, "_episode": np.ones(n, dtype=np.bool_)}

    def step(
        self, actions: Array
    ) -> tuple[Array, NDArray[Any], NDArray[Any], NDArray[Any], dict[str, Any]]:
        """One control step of every environment (see the class docs).

        Parameters
        ----------
        actions : array_like, shape (num_envs, 2)
            Torques at hip and knee of each environment, N·m.

        Returns
        -------
        observations, rewards, terminations, truncations, info
        """
        try:
            given = np.asarray(actions)
        except (TypeError, ValueError):
            given = np.array(None)
        # A cast to float would drop an imaginary part, and turn None into NaN.
        if given.dtype.kind not in "iuf":
            raise v.config_error(
                f"actions must be real numbers, shape ({self.num_envs}, 2), got {v.shown(actions)}"
            )
        a = np.ascontiguousarray(given, dtype=np.float64)
        if a.shape != (self.num_envs, 2):
            raise v.config_error(f"actions must have shape ({self.num_envs}, 2), got {a.shape}")
        try:
            self._batch.step_all(
                a,
                self._reset_to,
                self._obs,
                self._reward,
                self._terminated,
                self._truncated,
                self._stop,
            )
        except _core.NonFiniteInputError as exc:
            raise _which_env(exc, a) from None
        info: dict[str, Any] = {}
        if self._pending:
            mask = self._reset_to >= 0
            info["episode"], info["_episode"] = self._reset_to.copy(), mask
            self._reset_to.fill(-1)
            self._pending = False
        ended = self._terminated | self._truncated
        if ended.any():
            for i in np.flatnonzero(ended):
                self._reset_to[i] = self._core.draw(self._rngs[i])
            self._pending = True
            if self._stop.any():
                stopped = self._stop > 0
                info["stop"] = np.array(_core.ENV_STOPS, dtype=object)[self._stop]
                info["_stop"] = stopped
        return (
            self._obs.copy(),
            self._reward.copy(),
            self._terminated.copy(),
            self._truncated.copy(),
            info,
        )

"""exoctl.envs: the Gymnasium environments on the core's closed loop."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

import exoctl
from exoctl import _core

gymnasium = pytest.importorskip("gymnasium")
envs = pytest.importorskip("exoctl.envs")
from gymnasium.utils.env_checker import check_env  # noqa: E402

PAPER = exoctl.Scenario.paper()
#: The paper's setup behind the exoskeleton's limits (torque, rate, joint range).
LIMITED = PAPER.replace(limits=exoctl.LimitsSpec.exoskeleton())


def _check_env(env: object) -> None:
    """Gymnasium's checker; its warnings are advice about the spaces we choose on purpose
    (torques in N·m, unbounded states), nothing else."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, skip_render_check=True)
    advice = ("symmetric and normalized", "infinity", "-infinity")
    unexpected = [str(w.message) for w in caught if not any(a in str(w.message) for a in advice)]
    assert not unexpected, unexpected


@pytest.mark.parametrize(
    "kwargs",
    [{}, {"residual_to": "afoftsmc", "observe_sliding": True}, {"observe_sliding": True}],
)
def test_check_env_passes(kwargs: dict[str, object]) -> None:
    _check_env(envs.GaitTrackingEnv(**kwargs))


def test_registered_and_made_by_id() -> None:
    env = gymnasium.make(envs.ENV_ID, residual_to="csmc")
    assert isinstance(env.unwrapped, envs.GaitTrackingEnv)
    _check_env(env.unwrapped)
    vec = gymnasium.make_vec(envs.ENV_ID, num_envs=3, vectorization_mode="vector_entry_point")
    assert isinstance(vec.unwrapped, envs.GaitTrackingVectorEnv) and vec.num_envs == 3
    obs, _ = vec.reset(seed=0)
    assert obs.shape == (3, 12)


def _episode_states(env: envs.GaitTrackingEnv, policy, episode: int = 0):
    """Run one episode of `env` under `policy(obs) -> action`; the observations before
    each step, the rewards and the last step's flags and info."""
    obs, _ = env.reset(options={"episode": episode})
    seen, rewards = [], []
    while True:
        seen.append(obs)
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        rewards.append(reward)
        if terminated or truncated:
            return np.array(seen), np.array(rewards), (terminated, truncated, info, obs)


@pytest.mark.parametrize("scenario", [PAPER, LIMITED], ids=["paper", "limited"])
@pytest.mark.parametrize("controller", ["afoftsmc", "csmc", "ftsmc"])
def test_smc_torque_as_action_is_simulate_bit_for_bit(scenario, controller) -> None:
    sc = scenario.replace(controller=controller)
    res = exoctl.simulate(sc)
    smc = exoctl.Controller(controller, leg=sc.leg.build(), dt=sc.dt)

    def own_torque(obs):
        tau, _ = smc.step(obs[:4], obs[4:8], obs[8:12])
        return np.array(tau)

    env = envs.GaitTrackingEnv(sc)
    seen, rewards, (terminated, truncated, _, _) = _episode_states(env, own_torque)
    assert truncated and not terminated and len(seen) == res.n_steps
    np.testing.assert_array_equal(seen[:, :2].T, res.q)
    np.testing.assert_array_equal(seen[:, 2:4].T, res.qd)
    np.testing.assert_array_equal(seen[:, 4:6].T, res.q_ref)
    np.testing.assert_array_equal(seen[:, 8:10].T[:, :-1], res.q_ref[:, 1:])
    # The reward, recomputed from the run (step k ends at x(k+1); u(-1) = 0).
    e = res.q_ref - res.q
    ev = res.qd_ref - res.qd
    du = np.diff(res.tau, axis=1, prepend=0.0)
    expected = -(1e4 * e[:, 1:] ** 2 + 1.0 * ev[:, 1:] ** 2 + 1e-3 * du[:, :-1] ** 2).sum(axis=0)
    np.testing.assert_allclose(rewards[:-1], expected, rtol=1e-12, atol=0)


@pytest.mark.parametrize("controller", ["afoftsmc", "csmc", "ftsmc"])
def test_zero_residual_is_simulate_bit_for_bit(controller) -> None:
    sc = LIMITED.replace(controller=controller, duration=1.0)
    res = exoctl.simulate(sc)
    env = envs.GaitTrackingEnv(sc, residual_to=controller, observe_sliding=True)
    for _ in range(2):  # the second episode runs on a reset controller
        seen, _, (terminated, truncated, _, _) = _episode_states(env, lambda obs: np.zeros(2))
        assert truncated and not terminated
        np.testing.assert_array_equal(seen[:, :4].T, np.vstack([res.q, res.qd]))
        np.testing.assert_array_equal(seen[1:, 12:14].T, res.s[:, :-1])
        np.testing.assert_array_equal(seen[0, 12:14], [0.0, 0.0])


def test_start_times_run_from_that_phase_of_the_reference() -> None:
    sc = PAPER.replace(duration=0.5)
    env = envs.GaitTrackingEnv(sc, start_times=[0.0, 0.3], residual_to="afoftsmc")
    assert [ep.start for ep in env.episodes] == [0.0, 0.3]
    run = _core.simulate(exoctl.job_for(sc, start=0.3))
    seen, _, _ = _episode_states(env, lambda obs: np.zeros(2), episode=1)
    np.testing.assert_array_equal(seen[:, :2].T, run["q"])
    np.testing.assert_array_equal(seen[:, 4:6].T, run["q_ref"])
    series = sc.reference.series()
    np.testing.assert_allclose(seen[0, 4:6], series.position(np.array([0.3]))[:, 0], rtol=1e-14)


def test_joint_limit_terminates_where_simulate_stops() -> None:
    # A knee range the reference itself leaves: simulate stops with JointLimitError.
    sc = PAPER.replace(limits=exoctl.LimitsSpec(joint_min=(-1.0, -0.9), joint_max=(1.0, 0.1)))
    with pytest.raises(exoctl.JointLimitError) as stopped:
        exoctl.simulate(sc)
    env = envs.GaitTrackingEnv(sc, residual_to="afoftsmc", stop_penalty=500.0)
    seen, rewards, (terminated, truncated, info, obs) = _episode_states(env, lambda o: np.zeros(2))
    assert terminated and not truncated
    assert info["stop"] == "joint_limit"
    err = info["error"]
    assert isinstance(err, exoctl.JointLimitError)
    assert (err.step, err.joint, err.q) == (stopped.value.step, stopped.value.joint, obs[err.joint])
    assert len(seen) == err.step
    assert rewards[-1] < -500.0 < rewards[-2]
    with pytest.raises(exoctl.ConfigError, match="reset"):
        env.step(np.zeros(2))


def test_truncation_at_the_scenario_duration() -> None:
    env = envs.GaitTrackingEnv(PAPER.replace(duration=0.05), residual_to="afoftsmc")
    env.reset(seed=0)
    flags = [env.step(np.zeros(2))[2:4] for _ in range(50)]
    assert flags[:-1] == [(False, False)] * 49 and flags[-1] == (False, True)
    with pytest.raises(exoctl.ConfigError):
        env.step(np.zeros(2))
    obs, _ = env.reset()
    assert obs.shape == (12,)


def test_seeded_resets_are_reproducible() -> None:
    def draws(seed: int) -> list[tuple[int, bytes]]:
        env = envs.GaitTrackingEnv()
        obs, info = env.reset(seed=seed)
        out = [(info["episode"], obs.tobytes())]
        for _ in range(5):
            obs, info = env.reset()
            out.append((info["episode"], obs.tobytes()))
        return out

    assert draws(7) == draws(7)
    assert [e for e, _ in draws(7)] != [e for e, _ in draws(8)]
    env = envs.GaitTrackingEnv()
    assert len(env.episodes) == 36
    assert len({ep.scenario for ep in env.episodes}) == 9
    assert {ep.start for ep in env.episodes} == set(envs.DEFAULT_START_TIMES)


def test_vector_env_equals_single_envs() -> None:
    # Short episodes that end both ways (a narrow hip range stops some), over several
    # autoresets, under random residuals.
    scenarios = [
        PAPER.replace(duration=0.04),
        PAPER.replace(
            duration=0.06,
            disturbance=exoctl.DisturbanceSpec.none(),
            limits=exoctl.LimitsSpec(joint_min=(-0.4, -2.0), joint_max=(0.265, 1.0)),
        ),
    ]
    kwargs = {"start_times": [0.0, 0.5], "residual_to": "afoftsmc", "action_bound": 50.0}
    n, seed = 4, 11
    vec = envs.GaitTrackingVectorEnv(n, scenarios, **kwargs)
    singles = [envs.GaitTrackingEnv(scenarios, **kwargs) for _ in range(n)]
    obs, info = vec.reset(seed=seed)
    for i, env in enumerate(singles):
        o, inf = env.reset(seed=seed + i)
        np.testing.assert_array_equal(obs[i], o)
        assert info["episode"][i] == inf["episode"]
    rng = np.random.default_rng(0)
    ended = [False] * n
    stops = 0
    for _ in range(300):
        actions = rng.uniform(-50, 50, size=(n, 2))
        obs, rewards, term, trunc, info = vec.step(actions)
        for i, env in enumerate(singles):
            if ended[i]:
                o, inf = env.reset()
                r, te, tr = 0.0, False, False
                assert info["_episode"][i] and info["episode"][i] == inf["episode"]
            else:
                o, r, te, tr, inf = env.step(actions[i])
                if te:
                    stops += 1
                    assert info["_stop"][i] and info["stop"][i] == inf["stop"]
            np.testing.assert_array_equal(obs[i], o)
            assert (rewards[i], term[i], trunc[i]) == (r, te, tr)
            ended[i] = te or tr
    assert stops > 0


def test_vector_env_checks_its_inputs() -> None:
    vec = envs.GaitTrackingVectorEnv(2, PAPER.replace(duration=0.01))
    vec.reset(seed=0, options={"episode": 0})
    with pytest.raises(exoctl.ConfigError, match="shape"):
        vec.step(np.zeros((3, 2)))
    with pytest.raises(exoctl.NonFiniteInputError):
        vec.step(np.array([[0.0, 0.0], [np.nan, 0.0]]))
    with pytest.raises(exoctl.ConfigError):
        vec.reset(seed=[1, 2, 3])


def test_vector_env_takes_numpy_seeds_and_refuses_junk_as_config_errors() -> None:
    vec = envs.GaitTrackingVectorEnv(2, PAPER.replace(duration=0.01), start_times=[0.0, 0.3])
    # A NumPy integer is an int to Gymnasium's users (it was a TypeError: not iterable).
    obs, info = vec.reset(seed=np.int64(7))
    again, info_again = vec.reset(seed=7)
    assert np.array_equal(obs, again) and np.array_equal(info["episode"], info_again["episode"])
    vec.reset(seed=np.array([7, 8]))
    with pytest.raises(exoctl.ConfigError, match=r"options\['episode'\] must be an episode"):
        vec.reset(options={"episode": [0]})  # was an IndexError
    with pytest.raises(exoctl.ConfigError, match="options must be a dict"):
        vec.reset(options=[0])  # was an AttributeError
    with pytest.raises(exoctl.ConfigError, match="seed must be an int"):
        vec.reset(seed="abc")
    # A cast to float dropped the imaginary part silently, and a string was a ValueError.
    for junk in (np.zeros((2, 2)) + 1j, "x", [[None, None]] * 2):
        with pytest.raises(exoctl.ConfigError, match="actions must be real numbers"):
            vec.step(junk)
    with pytest.raises(exoctl.ConfigError, match=r"seed\[1\] must be >= 0"):
        vec.reset(seed=[1, -2])
    env = envs.GaitTrackingEnv(PAPER.replace(duration=0.01))
    with pytest.raises(exoctl.ConfigError, match="options must be a dict"):
        env.reset(options=[0])
    assert np.array_equal(env.reset(seed=np.int64(3))[0], env.reset(seed=3)[0])
    for bad, message in ((-1, "seed must be >= 0"), (1.5, "seed must be an integer")):
        with pytest.raises(exoctl.ConfigError, match=message):
            env.reset(seed=bad)  # were gymnasium.error.Error
    with pytest.raises(exoctl.ConfigError, match="start_times must be a sequence"):
        envs.GaitTrackingEnv(PAPER, start_times=0.5)  # type: ignore[arg-type]
    # So far out that start + k*dt cannot resolve dt: the reference would freeze.
    for far in (1e300, -1e10):
        with pytest.raises(exoctl.ConfigError, match=r"too far from 0.*keep \|start\| <="):
            envs.GaitTrackingEnv(PAPER, start_times=[0.0, far])
    edge = exoctl.simulation.START_RESOLUTION * PAPER.dt / np.finfo(float).eps - PAPER.duration
    exoctl.job_for(PAPER, start=edge)  # the bound itself is allowed


def test_bad_configurations_are_refused() -> None:
    with pytest.raises(exoctl.ConfigError, match="parameters of 'csmc'"):
        envs.GaitTrackingEnv(
            PAPER.replace(controller="csmc", params={"q_c": 5.0}), residual_to="afoftsmc"
        )
    with pytest.raises(exoctl.ConfigError, match="residual_to"):
        envs.GaitTrackingEnv(residual_to="pid")
    with pytest.raises(exoctl.ConfigError, match="built-in plants"):
        envs.GaitTrackingEnv(PAPER.replace(plant="opensim-leg"))
    with pytest.raises(exoctl.ConfigError, match="render"):
        envs.GaitTrackingEnv(render_mode="human")
    with pytest.raises(exoctl.ConfigError, match="rate_weight"):
        envs.GaitTrackingEnv(rate_weight=-1.0)
    env = envs.GaitTrackingEnv(PAPER)
    env.reset(seed=0)
    with pytest.raises(exoctl.NonFiniteInputError):
        env.step(np.array([np.inf, 0.0]))
    with pytest.raises(exoctl.ConfigError, match="action"):
        env.step(np.zeros(3))
    # A residual to another controller switches scenarios that set no parameters.
    env = envs.GaitTrackingEnv(PAPER.replace(controller="csmc"), residual_to="FTSMC")
    assert env.episodes[0].scenario.controller == "ftsmc"


def test_sensors_and_delay_are_refused_friction_is_kept() -> None:
    # The agent sees the exact state and drives ideal motors: a realistic scenario's
    # encoders or delay would be silently ignored, so they are refused.
    from exoctl.scenario import REALISTIC_JOINTS, ActuationSpec, SensingSpec

    for part in (
        {"sensing": SensingSpec(counts=(4096, 4096))},
        {"actuation": ActuationSpec(delay=1)},
    ):
        with pytest.raises(exoctl.ConfigError, match="ideal sensing and actuation") as info:
            envs.GaitTrackingEnv(PAPER.replace(**part))
        assert "NaN" not in str(info.value)  # no value to show: the setting is refused
    with pytest.raises(exoctl.ConfigError, match="ideal sensing and actuation"):
        envs.GaitTrackingEnv(exoctl.Scenario.realistic())
    env = envs.GaitTrackingEnv(PAPER.replace(joints=REALISTIC_JOINTS))
    obs, _ = env.reset(seed=0)
    assert np.all(np.isfinite(obs))


def test_bench_script_runs() -> None:
    # The numbers of BENCHMARKS.md come from this script; here only that it runs and
    # prints every row (speed is never asserted in tests).
    import subprocess
    import sys

    from conftest import REPO

    out = subprocess.run(
        [sys.executable, str(REPO / "scripts" / "bench_env.py"), "--quick"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    rows = [line for line in out.splitlines() if line.startswith("| ") and "steps/s" not in line]
    assert len(rows) == 6 and "load average" in out


def test_messages_quote_at_most_about_80_characters() -> None:
    for kwargs in ({"render_mode": "h" * 10_000}, {"residual_to": [1] * 10_000}):
        with pytest.raises(exoctl.ConfigError) as info:
            envs.GaitTrackingEnv(**kwargs)
        assert len(str(info.value)) < 300


def test_episode_option_out_of_range_names_the_episode_range() -> None:
    env = envs.GaitTrackingEnv(PAPER.replace(duration=0.01), start_times=[0.0, 0.3])
    # The core's message spoke of a "job index" and the "number of jobs".
    for bad in (2, 5, -1, 10**400):
        with pytest.raises(
            exoctl.ConfigError,
            match=r"options\['episode'\] = .* is out of range: "
            r"this environment has episodes 0\.\.1",
        ) as info:
            env.reset(options={"episode": bad})
        assert "job" not in str(info.value) and len(str(info.value)) < 200
    assert env.reset(options={"episode": np.int64(1)})[1] == {"episode": 1}
    vec = envs.GaitTrackingVectorEnv(2, PAPER.replace(duration=0.01))
    with pytest.raises(exoctl.ConfigError, match=r"has episodes 0\.\.0"):
        vec.reset(options={"episode": [0, 3]})


def test_too_many_episodes_are_refused_before_any_is_built() -> None:
    import time

    n = envs.gait.MAX_EPISODES + 1
    began = time.perf_counter()
    with pytest.raises(exoctl.ConfigError, match=rf"at most 100000 episodes .* = {n}"):
        envs.GaitTrackingEnv(PAPER, start_times=np.zeros(n))
    with pytest.raises(exoctl.ConfigError, match=r"at most 100000 episodes .*2 x 50001"):
        envs.GaitTrackingVectorEnv(2, [PAPER, PAPER], start_times=[0.0] * 50_001)
    # 10**7 start times ran for more than 30 s; the count is checked first.
    with pytest.raises(exoctl.ConfigError, match="at most 100000 episodes"):
        envs.GaitTrackingEnv(PAPER, start_times=np.zeros(10**7))
    assert time.perf_counter() - began < 5.0
    with pytest.raises(exoctl.ConfigError, match="scenarios must be a Scenario or a sequence"):
        envs.GaitTrackingEnv(5)  # type: ignore[arg-type]


def test_reset_refuses_an_unknown_option_key() -> None:
    env = envs.GaitTrackingEnv(PAPER.replace(duration=0.01))
    with pytest.raises(exoctl.ConfigError, match="unknown key 'epsiode'; known keys: 'episode'"):
        env.reset(options={"epsiode": 0})
    vec = envs.GaitTrackingVectorEnv(2, PAPER.replace(duration=0.01))
    with pytest.raises(exoctl.ConfigError, match="unknown key 'epsiode'"):
        vec.reset(options={"epsiode": 0})


def test_vector_env_names_the_environment_of_a_refused_action() -> None:
    vec = envs.GaitTrackingVectorEnv(3, PAPER.replace(duration=0.01))
    vec.reset(seed=0, options={"episode": 0})
    actions = np.zeros((3, 2))
    actions[2, 1] = np.inf
    with pytest.raises(exoctl.NonFiniteInputError, match=r"^environment 2: .*action\[1\]") as info:
        vec.step(actions)
    assert info.value.component == 1 and info.value.value == math.inf

"""Gymnasium environments for reinforcement and residual learning on the gait-tracking loop.

Importing this module registers ``exoctl/GaitTracking-v0`` with Gymnasium (needs the
optional dependency: ``pip install "exoctl[gym]"``)::

    import gymnasium, exoctl.envs
    env = gymnasium.make("exoctl/GaitTracking-v0", residual_to="afoftsmc")
    envs = gymnasium.make_vec("exoctl/GaitTracking-v0", num_envs=256)

The closed loop is the one Rust runner of :func:`exoctl.simulate`, advanced one control
step per call: the same plants, disturbance, actuator limits and joint-range stop. See
:class:`GaitTrackingEnv` for the observation, action and reward, and ``docs/rl.md``.
"""

from __future__ import annotations

try:
    import gymnasium
except ImportError as exc:  # pragma: no cover - depends on the installed extras
    raise ImportError(
        f"exoctl.envs needs the optional dependency `gymnasium` ({exc}); install it with: "
        'pip install "exoctl[gym]"'
    ) from None

from exoctl.envs.gait import (
    DEFAULT_DISTURBANCES,
    DEFAULT_START_TIMES,
    DEFAULT_SUBJECTS,
    ENV_ID,
    Episode,
    GaitTrackingEnv,
    GaitTrackingVectorEnv,
    default_scenarios,
)

__all__ = [
    "DEFAULT_DISTURBANCES",
    "DEFAULT_START_TIMES",
    "DEFAULT_SUBJECTS",
    "ENV_ID",
    "Episode",
    "GaitTrackingEnv",
    "GaitTrackingVectorEnv",
    "default_scenarios",
]

if ENV_ID not in gymnasium.registry:
    gymnasium.register(
        id=ENV_ID,
        entry_point="exoctl.envs:GaitTrackingEnv",
        vector_entry_point="exoctl.envs:GaitTrackingVectorEnv",
    )

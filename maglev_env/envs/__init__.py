"""Gymnasium environments ``MaglevBridge-v1`` and ``MaglevGround-v1`` (and their first versions
``-v0``), registered on import."""

from __future__ import annotations

import gymnasium

from ..config import V0_REWARD
from .maglev_bridge import MaglevBridgeEnv, MaglevBridgeVectorEnv, MaglevGroundEnv

MAX_EPISODE_STEPS = 10_000
"""Control steps per episode allowed by gymnasium.make: 100 s at 100 Hz (crossings >= 31 km/h)."""

ENV_IDS = ("MaglevBridge-v1", "MaglevGround-v1", "MaglevBridge-v0", "MaglevGround-v0")
"""Registered ids, the current version first (see the env docstring's Version History)."""

ENV_DEFAULTS: dict[str, tuple[bool, dict[str, float]]] = {
    "MaglevBridge-v1": (True, {}),
    "MaglevGround-v1": (False, {}),
    "MaglevBridge-v0": (True, dict(V0_REWARD)),
    "MaglevGround-v0": (False, dict(V0_REWARD)),
}
"""Per id: (on the bridge, the arguments its registration passes on top of TaskConfig's)."""


def env_defaults(env_id: str) -> tuple[bool, dict[str, float]]:
    """(on_bridge, registered arguments) of a registered id; ValueError names the ids."""
    if env_id not in ENV_DEFAULTS:
        raise ValueError(f"env id must be one of {ENV_IDS}, got {env_id!r}")
    on_bridge, kwargs = ENV_DEFAULTS[env_id]
    return on_bridge, dict(kwargs)


def register_envs() -> None:
    """Register the environments with Gymnasium; calling it again changes nothing."""
    for env_id, (on_bridge, kwargs) in ENV_DEFAULTS.items():
        if env_id in gymnasium.registry:
            continue
        gymnasium.register(
            id=env_id,
            entry_point=(
                "maglev_env.envs:MaglevBridgeEnv"
                if on_bridge
                else "maglev_env.envs:MaglevGroundEnv"
            ),
            vector_entry_point=(
                "maglev_env.envs:MaglevBridgeVectorEnv"
                if on_bridge
                else "maglev_env.envs:make_ground_vector_env"
            ),
            max_episode_steps=MAX_EPISODE_STEPS,
            kwargs=dict(kwargs),
        )


def make_ground_vector_env(num_envs: int = 1, **kwargs: object) -> MaglevBridgeVectorEnv:
    """Vector entry point of ``MaglevGround-v0``."""
    return MaglevBridgeVectorEnv(num_envs=num_envs, on_bridge=False, **kwargs)  # type: ignore[arg-type]


__all__ = [
    "ENV_DEFAULTS",
    "ENV_IDS",
    "MAX_EPISODE_STEPS",
    "MaglevBridgeEnv",
    "MaglevBridgeVectorEnv",
    "MaglevGroundEnv",
    "env_defaults",
    "make_ground_vector_env",
    "register_envs",
]

"""A Stable-Baselines3 ``VecEnv`` over the batched control task.

SB3 does not take Gymnasium vector environments, and it expects the autoreset of its own API: a
member whose episode ends is reset in the same ``step_wait``, its last observation goes to
``info["terminal_observation"]`` and ``info["TimeLimit.truncated"]`` tells a truncation from a
termination. This adapter drives :class:`maglev_env.task.SuspensionTask` directly (one batched
physics step for all members), so it runs at the speed of the native vector environment.
Wrap it in ``VecMonitor`` for episode statistics and ``VecNormalize`` for normalisation.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from typing import Any, cast

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvStepReturn

from maglev_env.control.pipeline import ActionPipeline
from maglev_env.envs import MaglevBridgeEnv
from maglev_env.envs.maglev_bridge import REWARD_TERMS, check_action, task_config
from maglev_env.physics.bridge import ModalBridge
from maglev_env.task import SuspensionTask

_K0, _K1, _K2, _K3 = REWARD_TERMS  # the keys of step_wait's info dicts
_GAP, _TRUNCATED = "gap_deviation_max", "TimeLimit.truncated"
TWIN_REWARD = "reward_twin"
"""The info key of the twin's reward of the step (``twin=True``)."""
# The twin's terms that enter its reward: not the termination term, which the twin (run past
# band exits) would pay on every step outside the band.
_TWIN_TERMS = tuple(k for k in REWARD_TERMS if k != "reward_termination")


class MaglevSB3VecEnv(VecEnv):
    """``num_envs`` crossings as one SB3 vector environment.

    Args:
        num_envs: number of vehicles stepped together.
        on_bridge: ``MaglevBridge-v0`` (True) or ``MaglevGround-v0`` (False) task.
        max_episode_steps: optional truncation in control steps (besides the end of the route).
        bridge: modal data of another bridge.
        base: name of a base controller (:data:`maglev_env.control.BASES`) whose action the
            agent's action is added to (a residual policy), or None: the agent's action alone;
            the same sum as the ``base`` argument of :class:`~maglev_env.envs.MaglevBridgeEnv`,
            so a policy trained here runs on ``gymnasium.make(env_id, base=...)``.
        residual_scale: factor on the agent's action when it is added to the base's.
        shield: None, or the safety layer that hands the action over to a gap-holding
            controller near the band edge (:class:`maglev_env.control.shield.ShieldSpec`, a
            guard name or a mapping), as the ``shield`` argument of the environments.
        reseed: if given, every ``reset()`` seeds the members ``reseed + i`` again, so that
            repeated evaluations run the same crossings (the autoresets within go on from
            those generators).
        reseed_stream: with ``reseed``, every ``reset()`` draws the members' crossings in turn
            from one generator seeded ``reseed`` instead: member i starts the crossing that a
            single environment seeded ``reseed`` runs (i + 1)-th, one after the other, so that
            ``num_envs`` members run a sequential evaluation's crossings all at once (the
            same crossings as long as the steps draw nothing from the generator: without
            sensor noise). Later autoresets go on from that generator.
        twin: also run a twin of every member: the same crossing (its generator's state
            copied at each reset, so the same speed, wind, load, roughness and gusts) with the
            base alone (the agent's action zero: the passive suspension without a base), behind
            the same shield, run past band exits and reset with its member. ``info["reward_twin"]``
            is the twin's reward of the step (its comfort, gap and effort terms): what the
            reference controller earned on the same stretch of the same crossing, a baseline
            that depends on the exogenous inputs only (agents.training.paired).
        **kwargs: the environment arguments of :class:`maglev_env.envs.MaglevBridgeEnv`.
    """

    def __init__(
        self,
        num_envs: int = 1,
        on_bridge: bool = True,
        max_episode_steps: int | None = None,
        bridge: ModalBridge | None = None,
        base: str | None = None,
        residual_scale: float = 1.0,
        shield: Any = None,
        reseed: int | None = None,
        reseed_stream: bool = False,
        twin: bool = False,
        **kwargs: Any,
    ) -> None:
        if not (isinstance(num_envs, int) and num_envs >= 1):
            raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        self.task = SuspensionTask(task_config(kwargs, on_bridge), num_envs, bridge)
        self.pipeline = ActionPipeline(self.task.config, base, residual_scale, shield)
        self.residual_scale = self.pipeline.residual_scale
        self.reseed = reseed
        self.reseed_stream = bool(reseed_stream)
        low, high = self.task.observation_bounds()
        obs_space = spaces.Box(low.astype(np.float32), high.astype(np.float32), dtype=np.float32)
        act_space = spaces.Box(-1.0, 1.0, (self.task.n_actions,), dtype=np.float32)
        self.render_mode = None
        super().__init__(num_envs, obs_space, act_space)
        self.max_episode_steps = max_episode_steps
        self.env_kwargs: dict[str, Any] = dict(kwargs, on_bridge=on_bridge)
        self.base_name = base
        self.rngs: list[np.random.Generator | None] = [None] * num_envs
        self._steps = np.zeros(num_envs, dtype=np.int64)
        self._actions: np.ndarray | None = None
        self._obs: np.ndarray | None = None  # the last raw observations (the base's input)
        self.twin: SuspensionTask | None = None
        self._twin_pipeline: ActionPipeline | None = None
        self._twin_rngs: list[np.random.Generator] = []
        self._twin_obs: np.ndarray | None = None
        if twin:
            twin_kwargs = {**kwargs, "terminate_on_band_exit": False}
            self.twin = SuspensionTask(task_config(twin_kwargs, on_bridge), num_envs, bridge)
            self._twin_pipeline = ActionPipeline(self.twin.config, base, residual_scale, shield)
            self._twin_rngs = [np.random.default_rng(0) for _ in range(num_envs)]
            self._twin_obs = np.zeros((num_envs, obs_space.shape[0]), dtype=np.float32)

    @property
    def base(self) -> Any:
        """The base controller of a residual policy, or None."""
        return self.pipeline.base

    def seed_members(self, seeds: Sequence[int]) -> None:
        """Seed member i with ``seeds[i]`` at the next ``reset()`` (``seed()`` seeds them
        ``seed + i``): members given one seed ride the same crossing
        (agents.training.paired_ars)."""
        seeds = list(seeds)
        if len(seeds) != self.num_envs or not all(
            isinstance(s, (int, np.integer)) and not isinstance(s, bool) and s >= 0 for s in seeds
        ):
            raise ValueError(
                f"seeds must be {self.num_envs} integers >= 0, one per member, got {seeds!r}"
            )
        self._seeds = [int(s) for s in seeds]

    def _rng(self, i: int) -> np.random.Generator:
        seed = self._seeds[i]
        if seed is not None or self.rngs[i] is None:
            self.rngs[i] = np.random.default_rng(seed)
        rng = self.rngs[i]
        assert rng is not None
        return rng

    def _reset_member(self, i: int) -> np.ndarray:
        options = self._options[i] or None
        rng = self._rng(i)
        if self.twin is not None:
            # The generator as the member finds it, so that the twin draws the same crossing.
            self._twin_rngs[i] = copy.deepcopy(rng)
            twin_obs = self.twin.reset_member(i, self._twin_rngs[i], options)
            assert self._twin_obs is not None
            self._twin_obs[i] = twin_obs
        obs = self.task.reset_member(i, rng, options)
        e = self.task.engine
        self.reset_infos[i] = {
            "speed_kmh": float(e.speed_kmh[i]),
            "wind_speed": float(e.wind_speed[i]),
            "load": float(e.load[i]),
        }
        self._steps[i] = 0
        return obs

    def reset(self) -> np.ndarray:
        if self.reseed is not None and self.reseed_stream:
            stream = np.random.default_rng(self.reseed)
            self.rngs = [stream] * self.num_envs
            self._seeds = [None] * self.num_envs  # _rng keeps the shared generator
        elif self.reseed is not None:
            self.seed(self.reseed)
        obs = np.stack([self._reset_member(i) for i in range(self.num_envs)])
        self._reset_seeds()
        self._reset_options()
        self.pipeline.reset()
        if self._twin_pipeline is not None:
            self._twin_pipeline.reset()
        self._obs = obs.astype(np.float32)
        return self._obs.copy()

    def _twin_step(self) -> list[float]:
        """One step of every twin with the base's action alone: its rewards."""
        assert self.twin is not None and self._twin_pipeline is not None
        assert self._twin_obs is not None
        zero = np.zeros((self.num_envs, self.task.n_actions))
        # The twin's base reads float32 observations, as the member's does (the adapter's).
        obs = self._twin_obs
        actions = cast(
            np.ndarray, self._twin_pipeline(obs, zero) if self._twin_pipeline.reads_obs else zero
        )
        next_obs, terms, _, _ = self.twin.step(
            actions, self._twin_rngs, np.ones(self.num_envs, dtype=bool)
        )
        self._twin_obs = next_obs.astype(np.float32)
        return cast(np.ndarray, sum(terms[k] for k in _TWIN_TERMS)).tolist()

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = check_action(actions, (self.num_envs, self.task.n_actions))

    def step_wait(self) -> VecEnvStepReturn:
        if self._actions is None:
            raise RuntimeError("step_async() must come before step_wait()")
        rngs = cast(list[np.random.Generator], self.rngs)
        if any(r is None for r in self.rngs):
            rngs = [r if r is not None else self._rng(i) for i, r in enumerate(self.rngs)]
        actions = self._actions
        if self.pipeline.reads_obs:
            if self._obs is None:
                raise RuntimeError("reset() must come before the first step")
            actions = self.pipeline(self._obs, actions)
        obs, terms, terminated, truncated = self.task.step(
            actions, rngs, np.ones(self.num_envs, dtype=bool)
        )
        self._actions = None
        twin_rewards = self._twin_step() if self.twin is not None else None
        self._steps += 1
        if self.max_episode_steps is not None:
            truncated = truncated | ((self._steps >= self.max_episode_steps) & ~terminated)
        rewards = cast(np.ndarray, sum(terms[k] for k in REWARD_TERMS))  # (B,) per member
        dones = terminated | truncated
        # The info dicts from whole columns (tolist: the same Python floats and bools as
        # float() and bool() of each entry) and dict displays: 2.8 against 4.2 us at 8
        # members, 13 against 33 at 64, for one conversion per member and key.
        c0, c1, c2, c3 = (terms[k].tolist() for k in REWARD_TERMS)
        columns = zip(
            c0,
            c1,
            c2,
            c3,
            self.task.last_gap_max.tolist(),
            (truncated & ~terminated).tolist(),
            strict=True,
        )
        infos: list[dict[str, Any]] = [
            {_K0: r0, _K1: r1, _K2: r2, _K3: r3, _GAP: gap, _TRUNCATED: cut}
            for r0, r1, r2, r3, gap, cut in columns
        ]
        if twin_rewards is not None:
            for info, r in zip(infos, twin_rewards, strict=True):
                info[TWIN_REWARD] = r
        obs = obs.astype(np.float32)
        if dones.any():
            for i in np.flatnonzero(dones).tolist():
                infos[i]["terminal_observation"] = obs[i].copy()
                obs[i] = self._reset_member(i).astype(np.float32)
            self.pipeline.reset(dones)
            if self._twin_pipeline is not None:
                self._twin_pipeline.reset(dones)
        self._obs = obs.copy()
        return obs, rewards.astype(np.float32), dones, infos

    def close(self) -> None:
        return None

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [None] * self.num_envs

    # SB3 calls these on sub-environments; the batch has none, so they act on the adapter.
    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return [getattr(self, attr_name) for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        setattr(self, attr_name, value)

    def env_method(
        self,
        method_name: str,
        *method_args: Any,
        indices: VecEnvIndices = None,
        **method_kwargs: Any,
    ) -> list[Any]:
        method = getattr(self, method_name)
        return [method(*method_args, **method_kwargs) for _ in self._get_indices(indices)]

    def env_is_wrapped(
        self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None
    ) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    def make_single_env(self) -> MaglevBridgeEnv:
        """A single environment with the same arguments, base and shield (for evaluation or
        rendering): the same policy actions drive it as they drive a member here."""
        return MaglevBridgeEnv(**self.pipeline.kwargs(), **self.env_kwargs)

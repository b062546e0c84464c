"""Augmented Random Search with paired crossings (``algo: ars``).

ARS (Mania, Guy and Recht 2018, "Simple random search of static linear policies is competitive
for reinforcement learning", NeurIPS; sb3-contrib's :class:`~sb3_contrib.ARS`) perturbs the
policy's weights along ``n_delta`` random directions, rides the policy ``w + s d`` and ``w - s d``
of each direction, and steps along the directions by the difference of the two returns. A
crossing's return depends far more on its speed, wind, roughness and gusts than on a small change
of the policy, so sb3-contrib's candidates, each on whatever crossing comes next, compare
crossings more than policies. Here the two candidates of a direction ride the same crossing:
every candidate is one member of the training vector environment (``n_envs = 2 * n_delta``), and
direction k's pair is seeded alike, so that it shares its speed, wind, load, roughness and gust
field (common random numbers; Kleinman, Spall and Naiman 1999, "Simulation-based optimization with
stochastic approximation using common random numbers", Management Science 45). Each candidate's
return goes to ARS less its pair's mean, which leaves the difference that ARS steps by unchanged
and takes the crossing's spread out of the return scale that ARS divides its step by; ARS's
top-``n_top`` choice then keeps the directions whose pair differs most.

Everything else is sb3-contrib's ARS: the update, its schedules, the linear policy, saving and
loading. The crossings' seeds come from the model's seed and lie at and above
:data:`CROSSING_SEED_LOW`, away from the benchmark's (1,000,000 on) and the validation crossings'.
"""

from __future__ import annotations

from collections import deque
from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from sb3_contrib import ARS
from sb3_contrib.ars.policies import ARSLinearPolicy
from stable_baselines3.common.vec_env import VecNormalize

from .sb3_vec_env import MaglevSB3VecEnv

CROSSING_SEED_LOW = 10_000_000
CROSSING_SEED_HIGH = 2**31 - 1


class PairedARS(ARS):
    """sb3-contrib's ARS with each direction's two candidates on the same crossing (module
    docstring). Takes ARS's arguments; the policy must be ``"LinearPolicy"`` (every candidate's
    action for a batch of vehicles is one product), and the environment a vector environment of
    ``2 * n_delta`` members whose innermost one can seed its members for the next reset
    (``seed_members``, :class:`agents.training.sb3_vec_env.MaglevSB3VecEnv`)."""

    def _setup_model(self) -> None:
        super()._setup_model()
        if not isinstance(self.policy, ARSLinearPolicy):
            raise ValueError(
                f"policy must be 'LinearPolicy' for algo ars, got {type(self.policy).__name__}"
            )
        if self.n_envs != 2 * self.n_delta:
            raise ValueError(
                "algo ars rides each candidate on its own vehicle: n_envs must be 2 * n_delta "
                f"= {2 * self.n_delta}, got n_envs {self.n_envs}"
            )
        self._crossings = np.random.default_rng(self.seed)
        self._stopped_at: int | None = None

    def learn(self, *args: Any, **kwargs: Any) -> PairedARS:
        """ARS's ``learn``; a callback that ends training (train.py's on Ctrl-C) ends it after
        the rollout in progress, without an update from it."""
        self._stopped_at = None
        super().learn(*args, **kwargs)
        if self._stopped_at is not None:
            self.num_timesteps = self._stopped_at
        return self

    def _linear_maps(self, weights: np.ndarray, dim: int) -> tuple[np.ndarray, np.ndarray | None]:
        """Each candidate's weight matrix (candidates x actions x observations) and bias (or
        None), from its parameter vector as the linear policy lays it out: weights, then bias."""
        na = int(np.prod(self.action_space.shape or ()))
        n = weights.shape[0]
        bias = weights[:, na * dim :] if weights.shape[1] == na * dim + na else None
        return weights[:, : na * dim].reshape(n, na, dim), bias

    def _candidate_actions(
        self, w: np.ndarray, bias: np.ndarray | None, obs: np.ndarray
    ) -> np.ndarray:
        """Member i's action from candidate i's linear map, clipped to the action space as the
        policy's ``predict`` clips it."""
        space = self.action_space
        assert isinstance(space, spaces.Box)
        act = np.einsum("nad,nd->na", w, obs)
        if bias is not None:
            act += bias
        return np.clip(act, space.low, space.high)

    def evaluate_candidates(
        self, candidate_weights: th.Tensor, callback: Any, async_eval: Any
    ) -> th.Tensor:
        """Each candidate's return on its crossing, less its pair's mean (module docstring)."""
        if async_eval is not None:
            raise ValueError("algo ars evaluates its candidates as one batch, not asynchronously")
        env = self.env
        assert env is not None
        inner = env.unwrapped
        if not isinstance(inner, MaglevSB3VecEnv):
            raise ValueError(
                "algo ars seeds the members of the project's vector environment "
                f"(agents.training.sb3_vec_env.MaglevSB3VecEnv), got {type(inner).__name__}"
            )
        seeds = self._crossings.integers(CROSSING_SEED_LOW, CROSSING_SEED_HIGH, self.n_delta)
        # Candidates k and n_delta + k are direction k's + and - (ARS's order).
        inner.seed_members([int(s) for s in np.concatenate([seeds, seeds])])
        obs = np.asarray(env.reset())
        w, bias = self._linear_maps(
            candidate_weights.cpu().numpy().astype(np.float64), obs.shape[1]
        )
        n = self.pop_size
        returns, lengths = np.zeros(n), np.zeros(n, dtype=np.int64)
        live = np.ones(n, dtype=bool)
        self.ep_info_buffer = deque(maxlen=n)  # this rollout's crossings only, as ARS's
        callback.on_rollout_start()
        stopped = False
        while live.any():
            step = env.step(self._candidate_actions(w, bias, obs))
            obs, rewards, dones = np.asarray(step[0]), step[1], step[2]
            if isinstance(env, VecNormalize):
                rewards = env.get_original_reward()
            returns += np.where(live, rewards, 0.0)
            lengths += live
            live &= ~dones
            self.num_timesteps += n
            if not callback.on_step():
                stopped = True
                break
        callback.on_rollout_end()
        self._mimic_monitor_wrapper(returns, lengths)
        if stopped:
            # No update from an unfinished rollout (zero returns step by zero), and ARS's loop
            # ends at the total it set; learn() puts back the steps ridden.
            self._stopped_at = self.num_timesteps
            self.num_timesteps = max(self.num_timesteps, self._total_timesteps)
            returns[:] = 0.0
        pair_mean = 0.5 * (returns[: self.n_delta] + returns[self.n_delta :])
        centred = returns - np.concatenate([pair_mean, pair_mean])
        return th.as_tensor(centred, dtype=th.float32, device=self.device)

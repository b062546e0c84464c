"""A training reward relative to a reference controller on the same crossing.

The environment is driven by exogenous inputs, the guideway's roughness and the gusts, which
no action changes: two crossings' returns differ far more by their inputs than by what the
policy did on them. A residual policy on the scheduled LQG moves its return by a fraction of a
point of Wk, under a return spread of tens of per cent across crossings, and learns nothing
from it (docs/learning.md, "Seeds, selection and the bridge expert"). Mao et al. (2019),
"Variance reduction for reinforcement learning in input-driven environments" (ICLR), show that
a baseline may depend on the input sequence, future inputs included, and the policy gradient
stays unbiased; the variance falls by as much as the baseline explains.

:class:`VecPairedReward` takes that baseline from a twin of each member
(:class:`~agents.training.sb3_vec_env.MaglevSB3VecEnv` with ``twin=True``): the same crossing
ridden by the base controller alone (a residual's base; the passive suspension for a policy
from scratch), stepped in lock step. The training reward of a step is the member's reward less
the twin's on the same step. The twin's reward depends on the crossing's inputs only, not on
any action of the agent, so every policy's expected paired return is its expected return less
the same amount, the twin's; except that a crossing cut short by a band exit leaves out the
twin's remaining (negative) rewards, a small further cost of ending early beside the exit cost
itself. It sits above
VecMonitor (which records the environment's own rewards) and below VecNormalize, in training
only.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper
from stable_baselines3.common.vec_env.base_vec_env import VecEnvStepReturn

from .sb3_vec_env import TWIN_REWARD


def check_twin(value: Any, source: str) -> bool:
    """The ``twin_baseline`` run key: a bool."""
    if not isinstance(value, bool):
        raise ValueError(f"{source}: twin_baseline must be true or false, got {value!r}")
    return value


class VecPairedReward(VecEnvWrapper):
    """Each member's reward less its twin's reward on the same step.

    Args:
        venv: a vector environment over a ``MaglevSB3VecEnv`` made with ``twin=True`` (its
            info dicts carry ``reward_twin``).
        active: False passes the rewards through (an evaluation environment has the same
            wrappers as the training one, and no twin).
    """

    def __init__(self, venv: VecEnv, active: bool = True) -> None:
        super().__init__(venv)
        self.active = active

    def reset(self) -> Any:
        return self.venv.reset()

    def step_wait(self) -> VecEnvStepReturn:
        obs, rewards, dones, infos = self.venv.step_wait()
        if not self.active:
            return obs, rewards, dones, infos
        try:
            twin = np.array([info[TWIN_REWARD] for info in infos], dtype=rewards.dtype)
        except KeyError:
            raise RuntimeError(
                f"VecPairedReward needs a MaglevSB3VecEnv made with twin=True (no "
                f"{TWIN_REWARD!r} in its info dicts)"
            ) from None
        return obs, rewards - twin, dones, infos

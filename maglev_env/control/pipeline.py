"""What an environment does to the agent's action before the vehicle gets it.

With ``base`` the agent's action is a residual on a classical controller
(:func:`~maglev_env.control.residual.combine`); with ``shield`` the result is handed over to a
gap-holding controller near the band edge (:class:`~maglev_env.control.shield.Shield`); with
neither the action passes unchanged. The single environment, the vector environment and the
SB3 vector environment use this one object, so that a policy trained on one runs the same on
the others.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..config import TaskConfig
from .residual import Controller, check_residual, combine, make_base
from .shield import Shield, ShieldSpec


class ActionPipeline:
    """The base (residual) and the shield of an environment.

    Args:
        config: the environment's task configuration.
        base: None or the name of a base controller (:data:`~maglev_env.control.BASES`).
        residual_scale: factor on the agent's action added to the base's, in (0, 2].
        shield: None, a guard name or a :class:`ShieldSpec` (or its mapping).

    Raises ValueError naming the argument when one is invalid or cannot run on ``config``
    (both controllers read the sensor channels: not with ``observation="full"``).
    """

    def __init__(
        self,
        config: TaskConfig,
        base: str | None = None,
        residual_scale: float = 1.0,
        shield: Any = None,
    ) -> None:
        check_residual(base, residual_scale)
        self.base_name = base
        self.residual_scale = float(residual_scale)
        self.shield_spec = ShieldSpec.parse(shield)
        self.base: Controller | None = None
        self.shield: Shield | None = None
        if base is not None:
            try:
                self.base = make_base(base, config)
            except ValueError as exc:
                raise ValueError(f"base={base!r} cannot run on this configuration: {exc}") from None
        if self.shield_spec is not None:
            try:
                self.shield = Shield(config, self.shield_spec)
            except ValueError as exc:
                raise ValueError(
                    f"shield={self.shield_spec.guard!r} cannot run on this configuration: {exc}"
                ) from None

    @property
    def reads_obs(self) -> bool:
        """Whether the action depends on the last observation (a base or a shield)."""
        return self.base is not None or self.shield is not None

    @property
    def guard_share(self) -> np.ndarray | None:
        """The shield's guard share beta of the last step, per member (None: no shield)."""
        return None if self.shield is None else self.shield.beta

    def kwargs(self) -> dict[str, Any]:
        """The environment arguments that make the same pipeline."""
        shield = None if self.shield_spec is None else self.shield_spec.to_dict()
        return {"base": self.base_name, "residual_scale": self.residual_scale, "shield": shield}

    def reset(self, mask: np.ndarray | None = None) -> None:
        """Clear the controllers' states (of the members in ``mask``) at an episode start."""
        if self.base is not None:
            self.base.reset(mask)
        if self.shield is not None:
            self.shield.reset(mask)

    def __call__(self, obs: np.ndarray, action: np.ndarray) -> np.ndarray:
        """The applied action for the agent's ``action`` after the observation ``obs``."""
        a = action
        if self.base is not None:
            a = combine(self.base.act(obs), a, self.residual_scale)
        if self.shield is not None:
            a = self.shield.filter(obs, a)
        return a

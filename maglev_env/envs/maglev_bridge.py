"""Gymnasium environments for active EMS suspension control on the Kwon et al. (2008) bridge."""

from __future__ import annotations

import math
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ..arrays import FloatArray
from ..config import TaskConfig
from ..control.pipeline import ActionPipeline
from ..control.residual import Controller
from ..physics.bridge import ModalBridge
from ..rewards import REWARD_NAMES
from ..task import SuspensionTask
from .render import SideViewRenderer

REWARD_TERMS = REWARD_NAMES  # the reward terms reported in info (their sum is the reward)


def task_config(kwargs: dict[str, Any], on_bridge: bool) -> TaskConfig:
    """The TaskConfig of the environment arguments ``kwargs`` (ValueError naming an unknown
    argument); every environment class builds its task from it."""
    known = set(TaskConfig.__dataclass_fields__) - {"on_bridge"}
    unknown = set(kwargs) - known
    if unknown:
        raise ValueError(f"unknown argument(s) {sorted(unknown)}; allowed: {sorted(known)}")
    return TaskConfig(on_bridge=on_bridge, **kwargs)


# The ``active`` mask of a single environment's task step (read only, made once).
_ONE_ACTIVE = np.ones(1, dtype=bool)
_ONE_ACTIVE.setflags(write=False)


def check_action(action: Any, shape: tuple[int, ...]) -> FloatArray:
    """``action`` as float64 of ``shape``; ValueError for a wrong shape, dtype or a NaN or
    infinite entry (finite entries outside [-1, 1] are clipped later, by the task)."""
    a = np.asarray(action)
    # Integers and reals only: a complex action would lose its imaginary part in the cast,
    # strings would be parsed, booleans read as 0 and 1.
    if a.dtype.kind not in "iuf":
        raise ValueError(f"action must hold real numbers, got dtype {a.dtype}")
    a = a.astype(np.float64, copy=False)
    if a.shape != shape:
        raise ValueError(f"action must have shape {shape}, got {a.shape}")
    # For one action, a sum of Python floats is NaN or infinite if an entry is (or if huge
    # entries overflow it; np.isfinite then decides): faster than np.isfinite(a).all(), and
    # Python float arithmetic raises no numpy overflow warning. Finite actions of any size
    # are then clipped to [-1, 1] by the task.
    finite = a.ndim == 1 and math.isfinite(sum(a.tolist()))
    if not finite and not bool(np.isfinite(a).all()):
        raise ValueError("action must be finite (got NaN or infinity)")
    return a


def _info(
    task: SuspensionTask, terms: dict[str, FloatArray], gap_max: FloatArray
) -> dict[str, FloatArray]:
    e = task.engine
    return {
        **terms,
        "gap_deviation_max": gap_max,
        "band_exit": task.last_band_exit.copy(),
        "speed_kmh": e.speed_kmh.copy(),
        "wind_speed": e.wind_speed.copy(),
        "load": e.load.copy(),
        "x_vehicle": e.position(),
    }


class MaglevBridgeEnv(gym.Env[np.ndarray, np.ndarray]):
    """Active EMS suspension of the UTM-01 maglev vehicle crossing a suspension bridge in wind.

    ## Description

    The 11-DOF UTM-01 urban maglev vehicle (cabin sway, heave, roll, pitch, yaw and six bogie
    heaves) runs at constant speed over 100 m of rigid ground, the 128 + 404 + 128 m suspension
    bridge of Kwon, Lee, Moon and Kim (2008, Engineering Structures 30, 3445-3456) and 100 m of
    rigid ground, over a random guideway roughness and in a random spatially correlated gusty
    wind (the bridge responds by mode superposition, the vehicle through its EMS magnets). The
    agent modulates the magnet forces of the six bogies on top of the passive (linearised) EMS
    to keep the cabin quiet while the magnet gaps stay in their safe band. ``MaglevGround-v0``
    is the same task on a rigid guideway. ``MaglevBridge-v1`` and ``MaglevGround-v1`` are the
    current versions; ``-v0`` keeps the first version's reward weights.

    ## Action Space

    ``Box(-1, 1, (6,), float32)`` (``control="heave"``): normalised levitation force added to the
    passive EMS force of bogies 1-6 (front-left, front-right, middle-left, middle-right,
    rear-left, rear-right); +1 lifts the bogie with ``force_limit_fraction`` times the static
    bogie load (default 0.3 x 35.0 kN = 10.5 kN) and pushes the guideway down by the same force.
    With ``control="heave+guidance"`` the shape is ``(12,)``: six more for the lateral guidance
    forces (+1 pushes the vehicle towards +y, to its left). Finite actions outside [-1, 1] are
    clipped to it; a NaN or infinite action raises ``ValueError``. The action is held for the
    whole control step (``control_dt``). With ``suspension="ems"`` (the nonlinear magnets with
    their gap controllers, docs/ems.md) the heave actions modulate the magnets' current
    references instead: +1 adds force_limit_n / k_i (3.6 A by default; k_i the magnet's force
    per ampere at its static point), within the chopper's current and voltage limits. With the
    guidance magnet pairs as well (``simulation=SimulationConfig(ems=EMSSuspensionParams(
    guidance_magnets=True))``) the guidance actions modulate each pair's differential current
    instead: +1 adds force_limit_n / K_i to its left coil's reference and takes it from its
    right one's (K_i the pair's force per ampere at the centre).

    With ``base="skyhook"`` or ``base="lqg"`` the action is a residual on a classical controller
    built into the environment (:mod:`maglev_env.control`, its tuned defaults), and the magnets
    get ``clip(a_base(obs) + residual_scale * clip(action, -1, 1), -1, 1)`` with a_base the
    base's action on the observation the environment returned last (the raw one, before any
    normalisation wrapper). An action of zeros then drives the vehicle as the base controller
    does; a policy trained as a residual on a base runs with ``gymnasium.make(id, base=...)``
    in any library that runs the environment. The spaces are those without a base; the
    observation's previous-action channels hold the applied (summed) action.

    With ``shield="lqg"`` (or a :class:`~maglev_env.control.shield.ShieldSpec` / mapping with
    ``guard``, ``band``, ``tau_s``) a safety layer sits after the agent (and its base): the
    applied action is ``(1 - beta) a + beta a_lqg`` with beta rising from 0 to 1 while the
    largest measured gap deviation, held by a peak detector, goes from 60 % to 90 % of its band
    (:mod:`maglev_env.control.shield`). Far from the band edge the agent acts alone; near it the
    LQG controller takes over. ``info["shield_share"]`` is beta on the step. The previous-action
    channels then hold the shielded action.

    ## Observation Space

    ``Box(float32)``; with ``observation="sensors"`` (default), per frame:

    | Index | Observation | Scaling (unit) | Measuring range (unit) |
    |-------|-------------|----------------|------------------------|
    | 0-5 | vertical gap deviation at magnets 1-6, gap minus nominal | / 0.005 (m) | +-0.010 (m) |
    | 6-11 | vertical gap rate | / 0.05 (m/s) | +-0.5 (m/s) |
    | (12-23) | lateral gap deviation, rate; with guidance control | / 0.005, / 0.05 | +-0.02, 0.5 |
    | +0-5 | bogie vertical accelerations (accelerometers) | / 5 (m/s^2) | +-50 (m/s^2) |
    | +6-7 | cabin vertical, lateral acceleration, mean over the step | / 1 (m/s^2) | +-10 |
    | +8-10 | cabin roll, pitch, yaw rates (gyros) | / 0.05 (rad/s) | +-1 (rad/s) |
    | +11 | vehicle speed | / 200 (km/h) | [0, 200] |
    | +12 | on the bridge | flag | {0, 1} |
    | +13 | progress along the route | - | [0, 1] |
    | +14.. | previous action | - | [-1, 1] |
    | (then 6) | coil currents of magnets 1-6 (``suspension="ems"``) | / 10 (A) | [0, limit] (A) |
    | (last 12) | guidance coils, left 1-6 then right (guidance pairs) | / 10 (A) | [0, limit] (A) |

    The bounds of the space are the scaled measuring ranges (the coil currents: 0 to the
    chopper's current limit, 60 A by default, 45 A for the guidance coils); a channel
    saturates at its range
    as a real sensor does (the gap sensor reads 0 to twice the nominal gap).
    ``observation="full"``: the 11 vehicle displacements (/ 0.01 m or rad) and velocities
    (/ 0.1), the bridge modal coordinates and rates scaled to metres at the largest shape
    amplitude (/ 0.1 m, / 0.1 m/s), the gap deviations, then the same last four groups. Gaussian
    noise of ``sensor_noise_std`` (in scaled units) can be added to the measured channels.
    ``observation="estimate"``: the sensors frame, then what the vehicle can compute on board
    from it: the state estimate of a steady-state Kalman filter of the vehicle on its sensors
    (``est_q`` / 0.01 and ``est_v`` / 0.1, the 11 vehicle displacements and velocities;
    ``est_rail_rate`` / 0.05 m/s under each magnet; ``est_wind`` / 1e4, the cabin wind loads;
    :mod:`maglev_env.estimation`, designed at ``estimator_speed_kmh`` and
    ``estimator_wind_speed``), and the states of the reward's Wk and Wd weighting filters
    (``wk_state``, ``wd_state``, / 0.1 m/s^2), so that the observation carries what the reward
    depends on (history must be 1). With
    ``history=k`` the last k frames are concatenated, oldest first. The ``observation_layout``
    property maps each group's name to its (start, stop, scale) within a frame.

    ## Rewards

    The objective is a quiet cabin with the magnet gaps kept safe: a higher return is a lower
    ISO 2631-1 weighted cabin acceleration, and leaving the gap band is a failure whose cost is
    never worth taking. reward = reward_comfort + reward_gap + reward_effort +
    reward_termination (each in ``info``):

    - ``reward_comfort = -w_comfort (a_wz^2 + a_wy^2) / 0.315^2`` with a_wz, a_wy the ISO 2631-1
      Wk (vertical) and Wd (lateral) weighted cabin accelerations (online filters): the term
      that ranks controllers (its sum over a crossing is -N (Wk-RMS^2 + Wd-RMS^2) / 0.315^2);
    - ``reward_gap = -w_gap mean((gap deviation / its band half-width)^2)``: a small pull
      towards the nominal gap that helps learning (a tenth of the comfort term or less for a
      good active suspension);
    - ``reward_effort = -w_effort mean(action^2)``: keeps unused actuators at rest;
    - ``reward_termination = -termination_cost x (control steps left)`` when a gap leaves its
      band, so that ending a crossing early never pays (about 40 times the comfort cost per
      step of the roughest crossing); with ``terminate_on_band_exit=False``,
      ``-termination_cost`` on every step outside the band.

    Defaults: w_comfort 1, w_gap 0.01, w_effort 0.001, termination_cost 5 (``-v0``: w_gap 0.5,
    w_effort 0.05).

    ## Starting State

    The vehicle centre 100 m before the bridge, at static equilibrium under its weight, the mean
    wind and the gusts at t = 0; speed, mean wind speed and payload drawn from their ranges (or
    fixed by ``reset(options={"speed_kmh": ..., "wind_speed": ..., "load": ...})``); a new
    roughness profile and wind field from the environment's generator.

    ## Episode End

    - Termination: a magnet gap deviation leaves ``[-gap_limit_m, gap_limit_m]`` (default
      10 mm around the 10 mm nominal gap: magnet contact, or a doubled gap where levitation is
      lost); with guidance control also a lateral deviation beyond ``lateral_gap_limit_m``
      (20 mm).
    - Truncation: the vehicle reaches the end of the route (100 m past the bridge), or
      ``max_episode_steps`` (10000 control steps, 100 s) when made with ``gymnasium.make``.
    - With ``terminate_on_band_exit=False`` (for evaluation: every controller is measured on the
      same whole crossing) a band exit does not end the episode; ``info["band_exit"]`` marks
      the steps with a gap outside its band. With the linearised EMS (default) the motion
      computed past the band edge (magnet contact, loss of levitation) is that of the linear
      model; with ``suspension="ems"`` the magnet's, outside its range there.

    ## Arguments

    | Argument | Default | Meaning |
    |----------|---------|---------|
    | speed_kmh | 100.0 | vehicle speed (km/h), number or (low, high), within [1, 200] |
    | wind_speed | 20.0 | mean wind speed (m/s), number or (low, high) in [0, 30] |
    | load | 0.0 | payload fraction, 0 empty (Table 2) to 1 fully loaded (+9.0 t) |
    | control | "heave" | "heave" or "heave+guidance" |
    | force_limit_fraction | 0.3 | force at action 1 / static bogie load |
    | observation | "sensors" | "sensors", "full" or "estimate" (sensors + on-board estimate) |
    | estimator_speed_kmh, estimator_wind_speed | 100, 20 | design point of the "estimate" filter |
    | estimator_deck | False | the on-board filter models the deck's deflection (bridge) |
    | estimator_settle_s | 0.0 | the "estimate" filter starts settled this long on frame 1 (s) |
    | sensor_noise_std | 0.0 | noise on the measured channels (scaled units) |
    | history | 1 | frames stacked in the observation |
    | physics_dt | 0.002 | Newmark step (s), must divide control_dt |
    | control_dt | 0.01 | agent step (s), at most 0.02 |
    | gap_limit_m | 0.010 | safe band half-width of the gap deviation (m), <= nominal gap |
    | lateral_gap_limit_m | 0.020 | lateral band half-width with guidance control (m) |
    | w_comfort, w_gap, w_effort | 1, 0.01, 0.001 | reward weights (v0: 1, 0.5, 0.05) |
    | w_comfort_lateral | 1 | factor on the lateral (Wd) comfort part (0: vertical only) |
    | comfort_ref_m_s2, termination_cost | 0.315, 5 | reward scales |
    | terminate_on_band_exit | True | end the episode at a gap band exit (False: evaluation) |
    | base | None | "skyhook" or "lqg": the action is a residual on that controller |
    | residual_scale | 1.0 | factor on the action added to the base's, in (0, 2] |
    | shield | None | "lqg" or ShieldSpec(guard, band=(0.6, 0.9), tau_s=0.5): safety layer |
    | suspension | "linear" | "linear" (Table 2's spring-dashpot EMS) or "ems" (nonlinear magnets) |
    | simulation | SimulationConfig() | all simulator parameters |
    | bridge | None | ModalBridge of another bridge |
    | render_mode | None | "rgb_array" |

    ## Version History

    - v1: the reward ranks controllers by comfort: w_gap 0.01 and w_effort 0.001 (were 0.5 and
      0.05, under which the passive vehicle out-earned active suspensions that halve the cabin
      acceleration); the ``terminate_on_band_exit`` option and ``info["band_exit"]``;
      ``observation="estimate"``.
    - v0: initial release (still registered, with its reward weights).
    """

    # render_fps: the control rate, so that a recording of one frame per step (RecordVideo)
    # plays in real time; set per instance from control_dt.
    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 100}

    def __init__(
        self,
        render_mode: str | None = None,
        bridge: ModalBridge | None = None,
        on_bridge: bool = True,
        base: str | None = None,
        residual_scale: float = 1.0,
        shield: Any = None,
        **kwargs: Any,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be None or one of {self.metadata['render_modes']}, "
                f"got {render_mode!r}"
            )
        self.render_mode = render_mode
        self.task = SuspensionTask(task_config(kwargs, on_bridge), 1, bridge)
        # step() reads every output into fresh values (floats, a float32 copy of the
        # observation), so the task may write them into arrays kept between steps.
        self.task.reuse_outputs = True
        fps = 1.0 / self.task.config.control_dt
        self.metadata = {**self.metadata, "render_fps": round(fps) if fps.is_integer() else fps}
        self.pipeline = ActionPipeline(self.task.config, base, residual_scale, shield)
        self.base_name = base
        self.residual_scale = self.pipeline.residual_scale
        self._last_obs = np.zeros(0, dtype=np.float32)  # the pipeline's input, set by reset()
        low, high = self.task.observation_bounds()
        self.observation_space = spaces.Box(
            low.astype(np.float32), high.astype(np.float32), dtype=np.float32
        )
        n = self.task.n_actions
        self.action_space = spaces.Box(-1.0, 1.0, (n,), dtype=np.float32)
        self._action_shape = (n,)
        self._needs_reset = True
        self._renderer = None

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        obs = self.task.reset_member(0, self.np_random, options)
        self._needs_reset = False
        if self._renderer is not None:
            self._renderer.clear()
        e = self.task.engine
        # The episode's scenario, as the info of every step reports it.
        self._scenario = {
            "speed_kmh": float(e.speed_kmh[0]),
            "wind_speed": float(e.wind_speed[0]),
            "load": float(e.load[0]),
        }
        info = dict(self._scenario)
        obs = obs.astype(np.float32)
        self.pipeline.reset()
        if self.pipeline.reads_obs:
            self._last_obs = obs.copy()
        return obs, info

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._needs_reset:
            raise RuntimeError("call reset() before step() (and after an episode ends)")
        a = check_action(action, self._action_shape)
        reads_obs = self.pipeline.reads_obs
        if reads_obs:
            a = self.pipeline(self._last_obs, a)
        task = self.task
        obs, terms, terminated, truncated = task.step(a[None, :], [self.np_random], _ONE_ACTIVE)
        e = task.engine
        # One member: .item() reads each value as a Python float or bool (half the time of
        # float(x[0]), which goes through a numpy scalar).
        info = {k: terms[k].item() for k in REWARD_TERMS}
        reward = sum(info.values())
        info["gap_deviation_max"] = task.last_gap_max.item()
        info["band_exit"] = task.last_band_exit.item()
        info.update(self._scenario)
        info["x_vehicle"] = e.x_start + e.speed.item() * e.t.item()
        share = self.pipeline.guard_share
        if share is not None:
            info["shield_share"] = share.item()
        done_term, done_trunc = terminated.item(), truncated.item()
        self._needs_reset = done_term or done_trunc
        if self._renderer is not None:
            self._renderer.record(self.task)
        out = obs[0].astype(np.float32)
        if reads_obs:
            self._last_obs = out.copy()
        return out, reward, done_term, done_trunc, info

    @property
    def base(self) -> Controller | None:
        """The base controller of a residual policy, or None."""
        return self.pipeline.base

    @property
    def observation_layout(self) -> dict[str, tuple[int, int, float]]:
        """Channel groups of one observation frame: name -> (start, stop, scale), physical
        value = observation * scale (see :func:`maglev_env.config.observation_groups`); with
        ``history=k`` frame i (oldest first) starts at i * frame size."""
        return dict(self.task.observation_layout)

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array'")
            return None
        if self._renderer is None:
            self._renderer = SideViewRenderer()
            self._renderer.record(self.task)
        return self._renderer.frame(self.task)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


class MaglevGroundEnv(MaglevBridgeEnv):
    """The :class:`MaglevBridgeEnv` task on a rigid guideway (``MaglevGround-v1``)."""

    def __init__(self, render_mode: str | None = None, **kwargs: Any) -> None:
        super().__init__(render_mode=render_mode, on_bridge=False, **kwargs)


class MaglevBridgeVectorEnv(VectorEnv):
    """Native numpy-batched vector version of :class:`MaglevBridgeEnv`.

    ``num_envs`` vehicles, each with its own scenario, roughness, wind field and generator,
    stepped in one batch. Autoreset mode NEXT_STEP: the step after an episode ends resets that
    member (its action is ignored, reward 0, not done). Member i seeded with ``seed + i`` gives
    the same trajectory as a single environment seeded with ``seed + i`` (also with ``base``:
    each member's base controller state is cleared when it resets).
    """

    metadata: ClassVar[dict[str, Any]] = {
        "render_modes": [],
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(
        self,
        num_envs: int = 1,
        max_episode_steps: int | None = None,
        bridge: ModalBridge | None = None,
        on_bridge: bool = True,
        render_mode: str | None = None,
        base: str | None = None,
        residual_scale: float = 1.0,
        shield: Any = None,
        **kwargs: Any,
    ) -> None:
        if not (isinstance(num_envs, int) and num_envs >= 1):
            raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        if render_mode is not None:
            raise ValueError("the vector environment does not render; use MaglevBridgeEnv")
        if max_episode_steps is not None and not (
            isinstance(max_episode_steps, int) and max_episode_steps >= 1
        ):
            raise ValueError(
                f"max_episode_steps must be an integer >= 1, got {max_episode_steps!r}"
            )
        self.num_envs = num_envs
        self.max_episode_steps = max_episode_steps
        self.task = SuspensionTask(task_config(kwargs, on_bridge), num_envs, bridge)
        self.pipeline = ActionPipeline(self.task.config, base, residual_scale, shield)
        self.base_name = base
        self.residual_scale = self.pipeline.residual_scale
        self._last_obs = np.zeros((num_envs, 0), dtype=np.float32)  # the pipeline's input
        low, high = self.task.observation_bounds()
        self.single_observation_space = spaces.Box(
            low.astype(np.float32), high.astype(np.float32), dtype=np.float32
        )
        self.single_action_space = spaces.Box(-1.0, 1.0, (self.task.n_actions,), dtype=np.float32)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.rngs: list[np.random.Generator] = []
        self._obs = np.zeros((num_envs, self.task.observation_size * self.task.config.history))
        self._prev_done = np.zeros(num_envs, dtype=bool)
        self._steps = np.zeros(num_envs, dtype=np.int64)
        self._options: dict[str, Any] | None = None

    @property
    def base(self) -> Controller | None:
        """The base controller of a residual policy, or None."""
        return self.pipeline.base

    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        # Everything is checked before any member changes: a rejected seed or option leaves
        # the environment as it was, so later autoresets (which reuse the options) still work.
        def is_seed(value: Any) -> bool:
            return isinstance(value, (int, np.integer)) and not isinstance(value, bool)

        if seed is None:
            seeds: list[Any] = [None] * self.num_envs
        elif isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            seeds = [int(seed) + i for i in range(self.num_envs)]
        elif isinstance(seed, (list, tuple)):
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(
                    f"seed must be an int or a list of {self.num_envs} seeds, got {len(seeds)}"
                )
        else:
            raise ValueError(f"seed must be None, an int or a list of ints, got {seed!r}")
        if not all(s is None or (is_seed(s) and s >= 0) for s in seeds):
            raise ValueError(f"seeds must be None or integers >= 0, got {seed!r}")
        # A dry run of the scenario draw on a throwaway generator validates the options.
        self.task.sample_scenario(np.random.default_rng(0), options)
        super().reset(seed=seeds[0])
        self.rngs = [np.random.default_rng(s) for s in seeds]
        self._options = None if options is None else dict(options)  # the caller's may change
        for i in range(self.num_envs):
            self._obs[i] = self.task.reset_member(i, self.rngs[i], options)
        self._prev_done[:] = False
        self._steps[:] = 0
        obs = self._obs.astype(np.float32)
        self.pipeline.reset()
        if self.pipeline.reads_obs:
            self._last_obs = obs.copy()
        e = self.task.engine
        infos = {
            "speed_kmh": e.speed_kmh.copy(),
            "wind_speed": e.wind_speed.copy(),
            "load": e.load.copy(),
        }
        infos.update({f"_{k}": np.ones(self.num_envs, bool) for k in list(infos)})
        return obs, infos

    def step(
        self, actions: Any
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        if not self.rngs:
            raise RuntimeError("call reset() before step()")
        a = check_action(actions, (self.num_envs, self.task.n_actions))
        if self.pipeline.reads_obs:
            a = self.pipeline(self._last_obs, a)
        active = ~self._prev_done
        obs, terms, terminated, truncated = self.task.step(a, self.rngs, active)
        self._steps += 1
        if self.max_episode_steps is not None:
            truncated = truncated | ((self._steps >= self.max_episode_steps) & ~terminated)
        info = _info(self.task, terms, self.task.last_gap_max)
        reward = sum(info[k] for k in REWARD_TERMS)
        for i in np.flatnonzero(self._prev_done):
            obs[i] = self.task.reset_member(int(i), self.rngs[i], self._options)
            self._steps[i] = 0
            reward[i] = 0.0
            terminated[i] = truncated[i] = info["band_exit"][i] = False
            for k in REWARD_TERMS:
                info[k][i] = 0.0
        share = self.pipeline.guard_share
        if share is not None:
            info["shield_share"] = np.where(active, share, 0.0)
        info.update({f"_{k}": active.copy() for k in list(info)})
        if self.pipeline.reads_obs:
            if self._prev_done.any():
                self.pipeline.reset(self._prev_done)  # those members started a new episode
            self._last_obs = obs.astype(np.float32)
        self._prev_done = terminated | truncated
        return (
            obs.astype(np.float32),
            reward.astype(np.float64),
            terminated.copy(),
            truncated.copy(),
            info,
        )

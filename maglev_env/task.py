"""The active-suspension control task on a batch of crossings (pure numpy, no gymnasium).

The Gymnasium environments in :mod:`maglev_env.envs` are thin shells around
:class:`SuspensionTask`: one member for ``MaglevBridgeEnv``, N members for the native vector
env, so both run the same arithmetic and give the same trajectories for the same seeds.

Per control step the agent's normalised action (held constant over the control step) is scaled by
the force limit and added to the passive EMS forces of the primary elements (Eq. 10:
``G^T u``, reaction on the guideway); the engine then takes ``control_dt / physics_dt`` Newmark
steps.

Reward (all terms <= 0, each reported in ``info``, reward = their sum). The objective is the
mission of the environment: a quiet cabin with the magnet gaps kept safe. Comfort is the term that
ranks controllers; the gap band is a constraint; the gap and effort terms are small shaping terms:

- ``reward_comfort = -w_comfort (a_wz^2 + w_comfort_lateral a_wy^2) / a_ref^2``: ISO 2631-1
  Wk-weighted vertical and Wd-weighted lateral cabin acceleration (online filters of
  :mod:`maglev_env.physics.metrics` at the control rate, fed with the mean acceleration over the
  control step, Delta v / control_dt, which is exact and anti-aliases the physics-rate
  signal); with w_comfort_lateral = 1 (default), a_wz^2 + a_wy^2 is the square of the point
  vibration total value of ISO 2631-1 (8.2, comfort: k = 1 on every axis; the fore-and-aft
  axis is not modelled). a_ref = 0.315 m/s^2, the ISO 2631-1 "not uncomfortable" threshold,
  so the term is about -1 at that level. Its sum over a crossing is
  -w_comfort N (Wk-RMS^2 + Wd-RMS^2) / a_ref^2, so a higher return is a quieter cabin;
- ``reward_gap = -w_gap mean_j (d_j / d_limit)^2``: vertical (and lateral, with guidance) gap
  deviations relative to the safe band half-width. Default w_gap = 0.01: a gentle pull towards
  the nominal gap that helps learning (a policy starting at random meets the band edge less
  often) without outweighing comfort (the gap use of a good active suspension, about 6 mm in
  a 10 mm band, costs a tenth of the comfort term: skyhook on the ground at 100 km/h has
  mean (d_j / d_limit)^2 = 0.045, 0.00045 per step, against a comfort term of 0.006);
- ``reward_effort = -w_effort mean(action^2)``, default 0.001: keeps unused actuators at rest;
- ``reward_termination = -termination_cost * (control steps left in the crossing)`` on the step
  that ends an episode by a gap leaving its safe band, so ending early never pays: with the
  default 5 per step it is some 40 times the comfort cost of the roughest crossing. With
  ``terminate_on_band_exit=False`` (an evaluation option: every controller runs the whole
  crossing) the episode goes on and each step outside the band costs ``termination_cost``.

The first environment version (``*-v0``) weighted the gap by 0.5 and the effort by 0.05: the
passive vehicle then earned a better return than active controllers that halve the cabin
acceleration, so an agent learnt to hold the gap instead of quieting the cabin.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from .arrays import BoolArray, FloatArray, IndexArray

# The configuration and the observation's channel groups: defined in .config, so that the
# estimator and the controllers read them without importing the task; read here too.
from .config import (  # noqa: F401 - re-exported
    BOGIE_ACC,
    BRIDGE_DISP,
    BRIDGE_VEL,
    CABIN_ACC,
    CONTROL_MODES,
    DECK_DISP,
    DECK_RATE,
    ESTIMATE_GROUPS,
    GAP_RATE,
    GAP_SCALE_M,
    GYRO,
    LATERAL_GAP,
    MAX_ESTIMATOR_SETTLE_S,
    OBSERVATION_MODES,
    V0_REWARD,
    VEHICLE_DISP,
    VEHICLE_VEL,
    WEIGHTING_STATE,
    Range,
    TaskConfig,
    estimate_groups,
    force_limit_n,
    observation_groups,
)
from .deck import DeckObserver
from .estimation import StateEstimator
from .physics import _kernel
from .physics.bridge import ModalBridge
from .physics.engine import CrossingEngine, validate_member
from .physics.metrics import OnlineWeighting
from .physics.params import check_speed_kmh, is_number
from .physics.roughness import check_profile_size
from .physics.simulate import check_steps
from .physics.vehicle import BOGIE0, HEAVE, PITCH, ROLL, SWAY, YAW
from .physics.wind import CALM_WIND_M_S, check_field_size
from .rewards import REWARD_NAMES, REWARD_WEIGHTS


class SuspensionTask:
    """The control task on ``batch_size`` independent crossings.

    Args:
        config: task settings (validated).
        batch_size: number of members.
        bridge: modal data of another bridge (default: the paper's).

    Attributes:
        observation_layout: name -> (start, stop, scale) of each channel group in one frame
            (:func:`observation_groups`); physical value = observation * scale.
    """

    def __init__(
        self, config: TaskConfig, batch_size: int = 1, bridge: ModalBridge | None = None
    ) -> None:
        self.config = cfg = config
        sim = replace(cfg.simulation, dt_s=cfg.physics_dt, suspension=cfg.suspension)
        self.engine = CrossingEngine(sim, cfg.on_bridge, batch_size, bridge)
        self.batch = batch_size
        self.n_sub = cfg.substeps
        self.n_actions = cfg.n_actions
        self.nc = self.engine.n_contacts
        static_load = float(np.mean(self.engine.vehicle_model(0.0).static_load_n))
        self.force_limit_n = cfg.force_limit_fraction * static_load
        self.nominal_gap = sim.vehicle.nominal_gap_m
        fs = 1.0 / cfg.control_dt
        self.wk = OnlineWeighting("Wk", fs, (batch_size,))
        self.wd = OnlineWeighting("Wd", fs, (batch_size,))
        self.prev_action = np.zeros((batch_size, self.n_actions))
        self.last_gap_max = np.zeros(batch_size)
        self.last_band_exit = np.zeros(batch_size, dtype=bool)  # a gap outside its band
        n_gap = self.nc if cfg.control == "heave" else 2 * self.nc
        limits = np.full(n_gap, cfg.gap_limit_m)
        limits[self.nc :] = cfg.lateral_band_m  # a guidance magnet's contact with the pairs
        self._inv_limits = 1.0 / limits
        self.control_steps = np.zeros(batch_size, dtype=np.int64)
        self.max_control_steps = np.zeros(batch_size, dtype=np.int64)
        self._build_layout()
        self._kernel_static: tuple | None = None
        self._sizes_checked: set[float] = set()  # slowest speeds whose crossing sizes passed
        # The compiled post-physics step (rewards, observation) where the engine has numba;
        # False keeps the numpy path, its reference.
        self.use_kernel = True
        # True: the compiled step writes the arrays that step returns (observations, reward
        # terms, flags) into buffers kept between steps, which the next step overwrites; for a
        # caller that copies what it keeps (the single environment reads every value out).
        self.reuse_outputs = False
        self.history = np.zeros((batch_size, cfg.history, self.obs_size))
        n = self.engine.system.n_bridge
        if n:
            bridge_scale = np.abs(
                np.stack(
                    [
                        self.engine.bridge.vertical,
                        self.engine.bridge.lateral,
                        self.engine.bridge.torsional,
                    ]
                )
            ).max(axis=(0, 2))
            self._bridge_scale = np.where(bridge_scale > 0, bridge_scale, 1.0)
        else:
            self._bridge_scale = np.ones(0)

    # -- observation layout ---------------------------------------------------------------------

    def _layout(self) -> list[tuple[int, float, float, float, bool]]:
        """Channel groups of one frame as the physics step builds it (the sensor frame in
        "estimate" mode, whose estimate channels come after): (size, scale, low, high,
        measured) in physical units."""
        return [g[1:] for g in self._groups()[: self._n_frame_groups]]

    def _groups(self) -> list[tuple[str, int, float, float, float, bool]]:
        return observation_groups(self.config, self.engine.system.n_bridge, self.nominal_gap)

    def _source_plan(self) -> IndexArray:
        """Columns of the concatenated sources in _frames that make up one frame."""
        cfg = self.config
        nc2 = 2 * self.nc
        nv = self.engine.system.n_vehicle
        n = self.engine.system.n_bridge
        offsets = {}
        k = 0
        for name, width in (
            ("gap", nc2),
            ("rate", nc2),
            ("u", nv),
            ("v", nv),
            ("a", nv),
            ("acc", nv),
            ("qb", n),
            ("vb", n),
            ("common", 3),
            ("action", self.n_actions),
            ("current", self.engine.magnets.columns if self.engine.magnets is not None else 0),
        ):
            offsets[name] = k
            k += width
        nc = self.nc
        cols: list[int] = []

        def take(name: str, idx: list[int] | range) -> None:
            cols.extend(offsets[name] + i for i in idx)

        guidance = cfg.control == "heave+guidance"
        if cfg.observation in ("sensors", "estimate"):
            take("gap", range(nc))
            take("rate", range(nc))
            if guidance:
                take("gap", range(nc, 2 * nc))
                take("rate", range(nc, 2 * nc))
            take("a", range(BOGIE0, BOGIE0 + 6))
            take("acc", [HEAVE, SWAY])
            take("v", [ROLL, PITCH, YAW])
        else:
            take("u", range(nv))
            take("v", range(nv))
            take("qb", range(n))
            take("vb", range(n))
            take("gap", range(nc))
            if guidance:
                take("gap", range(nc, 2 * nc))
        take("common", range(3))
        take("action", range(self.n_actions))
        if cfg.suspension == "ems":
            take("current", range(nc))
        if cfg.guidance_magnets:  # the guidance coils: the table's columns after the vertical
            take("current", range(nc, 3 * nc))
        return np.asarray(cols, dtype=np.intp)

    def _build_layout(self) -> None:
        names = self._groups()
        n_extra = len(estimate_groups(self.config)) if self.config.observation == "estimate" else 0
        self._n_frame_groups = len(names) - n_extra
        groups = self._layout()
        layout: dict[str, tuple[int, int, float]] = {}
        start = 0
        for name, size, scale, *_ in names:
            layout[name] = (start, start + size, scale)
            start += size
        self.observation_layout = layout
        self.obs_size = sum(g[0] for g in groups)
        """Channels of one frame from the physics step (without the estimate channels)."""
        self.observation_size = start
        """Channels of one frame of the observation."""
        self._scale = np.concatenate([np.full(g[0], g[1]) for g in groups])
        self._low = np.concatenate([np.full(g[0], g[2]) for g in groups])
        self._high = np.concatenate([np.full(g[0], g[3]) for g in groups])
        self._noise_mask = np.concatenate([np.full(g[0], g[4]) for g in groups])
        self._plan = self._source_plan()
        assert self._plan.size == self.obs_size
        extra = names[self._n_frame_groups :]
        self._extra_low = np.concatenate([np.full(g[1], g[3] / g[2]) for g in extra] or [[]])
        self._extra_high = np.concatenate([np.full(g[1], g[4] / g[2]) for g in extra] or [[]])
        self.estimator = None
        self.deck: DeckObserver | None = None
        if n_extra:
            frame = {k: v for k, v in layout.items() if v[1] <= self.obs_size}
            self.estimator = StateEstimator(self.config, self.batch, frame)
            self._wk_scale = 1.0 / WEIGHTING_STATE[0]
            if self.config.deck_observer:
                self.deck = DeckObserver(self.engine.system, self.config.control_dt)
            assert (
                self.obs_size
                + self.estimator.size
                + self.wk.state[:, :, 0].size
                + (self.wd.state[:, :, 0].size)
                + (0 if self.deck is None else 2 * self.nc)
                == self.observation_size
            )

    def observation_bounds(self) -> tuple[FloatArray, FloatArray]:
        """(low, high) of one observation: the scaled measuring ranges, tiled over history."""
        reps = self.config.history
        low = np.concatenate([self._low / self._scale, self._extra_low])
        high = np.concatenate([self._high / self._scale, self._extra_high])
        return np.tile(low, reps), np.tile(high, reps)

    def _with_estimate(self, obs: FloatArray, members: IndexArray | None = None) -> FloatArray:
        """``obs`` (sensor frames of ``members``, default all) with the estimate channels."""
        if self.estimator is None:
            return obs
        rows = slice(None) if members is None else members
        est = self.estimator.update(obs, members)
        wk = self.wk.state[..., rows].reshape(-1, obs.shape[0]).T * self._wk_scale
        wd = self.wd.state[..., rows].reshape(-1, obs.shape[0]).T * self._wk_scale
        limit = WEIGHTING_STATE[1] * self._wk_scale
        # np.minimum / np.maximum and np.concatenate: the results of np.clip and np.hstack
        # with fewer calls.
        parts = [
            obs,
            est,
            np.minimum(np.maximum(wk, -limit), limit),
            np.minimum(np.maximum(wd, -limit), limit),
        ]
        if self.deck is not None:
            parts.extend(self._deck_channels(obs, members))
        return np.concatenate(parts, axis=1)

    def _deck_channels(self, obs: FloatArray, members: IndexArray | None) -> list[FloatArray]:
        """The deck observer's channels of ``members`` (default all: a control step, which
        advances it; given members are starting an episode, which restarts theirs)."""
        deck, engine, lay = self.deck, self.engine, self.observation_layout
        assert deck is not None
        nc = self.nc

        def channel(name: str) -> FloatArray:
            start, stop, scale = lay[name]
            return obs[:, start:stop] * scale

        control = channel("prev_action")[:, :nc] * self.force_limit_n
        force = deck.forces(channel("gap")[:, :nc], channel("gap_rate")[:, :nc], control, members)
        x_end = engine.position(members)  # the vehicle's odometry
        if members is None:
            deck.step(x_end, force)
        else:
            deck.reset(members, force, x_end)
        disp, rate = deck.under_magnets(x_end, members)
        d_scale, d_lim = DECK_DISP
        r_scale, r_lim = DECK_RATE
        return [
            np.clip(disp / d_scale, -d_lim / d_scale, d_lim / d_scale),
            np.clip(rate / r_scale, -r_lim / r_scale, r_lim / r_scale),
        ]

    # -- episodes -------------------------------------------------------------------------------

    def sample_scenario(
        self, rng: np.random.Generator, options: dict | None = None
    ) -> tuple[float, float, float]:
        """Speed (km/h), wind speed (m/s) and load for one episode: ranges drawn from ``rng``,
        then overridden by ``options`` entries ``speed_kmh``, ``wind_speed``, ``load``.

        The options, and the size of the slowest crossing they or the speed range allow
        (physics steps, wind field, roughness profile), are checked before anything is drawn:
        a ValueError leaves ``rng`` as it was, and options that pass once pass at every later
        reset. A wind speed below :data:`~maglev_env.physics.wind.CALM_WIND_M_S` (1e-6 m/s) is
        calm, 0: the aerodynamics divide by it.
        """
        cfg = self.config
        names = ("speed_kmh", "wind_speed", "load")
        ranges = {name: getattr(cfg, name) for name in names}  # (low, high) pairs
        if options is None:
            options = {}
        if not isinstance(options, dict):
            raise ValueError(f"options must be a dict or None, got {type(options).__name__}")
        unknown = set(options) - set(names)
        if unknown:
            raise ValueError(
                f"unknown reset option(s) {sorted(unknown, key=str)}; allowed: speed_kmh, "
                f"wind_speed, load"
            )
        fixed: dict[str, float] = {}
        if "speed_kmh" in options:
            fixed["speed_kmh"] = check_speed_kmh(options["speed_kmh"], "reset option speed_kmh")
        wmax = cfg.simulation.wind.max_mean_speed_m_s
        for name, high, unit in (("wind_speed", wmax, "m/s"), ("load", 1.0, "(fraction)")):
            if name in options:
                value = options[name]
                if not (is_number(value) and math.isfinite(value) and 0.0 <= value <= high):
                    raise ValueError(
                        f"reset option {name} must be a number in [0, {high:g}] {unit}, "
                        f"got {value!r}"
                    )
                fixed[name] = float(value)
        engine = self.engine
        slowest = fixed.get("speed_kmh", ranges["speed_kmh"][0])
        if slowest not in self._sizes_checked:  # they depend on the slowest speed alone
            steps = engine.crossing_steps(slowest)
            check_steps(steps, engine.config, slowest)
            check_field_size(cfg.simulation.wind, (steps + 1) * engine.dt, engine.wind_nodes.size)
            check_profile_size(cfg.simulation.roughness, engine.rough_start, engine.rough_end)
            self._sizes_checked.add(slowest)
        values = []
        for name in names:
            lo, hi = ranges[name]
            # Drawn even when an option replaces it, so options do not shift the stream.
            values.append(float(rng.uniform(lo, hi)) if hi > lo else lo)
        for k, name in enumerate(names):
            values[k] = fixed.get(name, values[k])
        speed, wind, load = values
        wind = wind if wind >= CALM_WIND_M_S else 0.0
        validate_member(speed, wind, load, wmax)
        return speed, wind, load

    def reset_member(
        self, i: int, rng: np.random.Generator, options: dict | None = None
    ) -> FloatArray:
        """Start a new episode for member ``i``; returns its first observation."""
        speed, wind, load = self.sample_scenario(rng, options)
        self.engine.reset_member(i, speed, wind, load, rng)
        self.prev_action[i] = 0.0
        self.control_steps[i] = 0
        self.max_control_steps[i] = math.ceil(self.engine.n_steps[i] / self.n_sub)
        self.wk.reset_member(i)
        self.wd.reset_member(i)
        members = np.array([i])
        inp = self.engine.last_reset_inputs  # at t = 0, from the engine's static solve
        assert inp is not None
        frame = self._frames(members, inp, np.zeros((1, self.engine.system.n_vehicle)), rng)
        self.history[i] = frame[0]
        if self.estimator is not None:
            self.estimator.reset(members)
            return self._with_estimate(self.history[i].reshape(1, -1), members)[0]
        return self.history[i].reshape(-1).copy()

    # -- stepping -------------------------------------------------------------------------------

    def control_forces(self, action: FloatArray) -> FloatArray:
        """Forces on the primary elements (B, 2nc) in N for clipped actions (B, n_actions);
        with the magnets (suspension="ems") the vertical rows are zero: the heave actions are
        current modulations (:meth:`current_modulation`)."""
        forces = np.zeros((action.shape[0], 2 * self.nc))
        forces[:, : self.n_actions] = action * self.force_limit_n
        if self.engine.magnets is not None:
            forces[:, : self.nc] = 0.0
        if self.engine.guidance:
            forces[:, self.nc :] = 0.0
        return forces

    def current_modulation(self, action: FloatArray) -> FloatArray | None:
        """The magnets' current-reference modulations (B, nc) in A for clipped actions, None
        without the magnets: the heave actions times force_limit_n / k_i, so that an action of 1
        asks for the force of the linear model's action at each magnet's static point. With
        the guidance pairs and guidance control (B, 2 nc): then the guidance actions times
        force_limit_n / K_i, each pair's differential current (CrossingEngine.step)."""
        magnets = self.engine.magnets
        if magnets is None:
            return None
        heave = action[:, : self.nc] * (self.force_limit_n * magnets.current_per_newton)
        if not (self.engine.guidance and self.n_actions > self.nc):
            return heave
        lateral = action[:, self.nc :] * (self.force_limit_n * magnets.guidance_current_per_newton)
        return np.concatenate([heave, lateral], axis=1)

    def step(
        self, action: FloatArray, rngs: list[np.random.Generator], active: BoolArray
    ) -> tuple[FloatArray, dict[str, FloatArray], BoolArray, BoolArray]:
        """One control step of every member; ``active`` marks members whose result is used.

        Returns (observations (B, obs), reward terms dict of (B,), terminated, truncated).
        Inactive members are stepped too (the batch moves together) but their results are
        discarded by the caller, which resets them.
        """
        engine = self.engine
        if self.use_kernel and engine.use_kernel and self.config.sensor_noise_std == 0.0:
            return self._band_rule(*self._step_kernel(action))
        n = engine.system.n_bridge
        action = np.clip(action, -1.0, 1.0)
        forces = self.control_forces(action)
        v_start = engine.state.v[:, n:].copy()
        inp = engine.step_many(
            forces, self.n_sub, current_modulation=self.current_modulation(action)
        )
        self.prev_action = action
        members = np.arange(self.batch)
        mean_acc = (engine.state.v[:, n:] - v_start) / self.config.control_dt
        self.control_steps += 1

        cfg = self.config
        a_wz, a_wy = self._weighted(mean_acc)
        gap_dev = self.gap_deviation(inp)
        # Deviations relative to their band: vertical gap_limit_m, lateral lateral_band_m.
        ratio = gap_dev * self._inv_limits
        self.last_gap_max = np.abs(gap_dev[:, : self.nc]).max(axis=1)
        terminated = np.abs(ratio).max(axis=1) > 1.0
        truncated = (self.control_steps >= self.max_control_steps) & ~terminated
        remaining = np.maximum(self.max_control_steps - self.control_steps, 0)
        terms = {
            "reward_comfort": -cfg.w_comfort
            * (a_wz**2 + cfg.w_comfort_lateral * a_wy**2)
            / cfg.comfort_ref_m_s2**2,
            "reward_gap": -(cfg.w_gap / ratio.shape[1]) * np.einsum("ij,ij->i", ratio, ratio),
            "reward_effort": -(cfg.w_effort / action.shape[1])
            * np.einsum("ij,ij->i", action, action),
            "reward_termination": -cfg.termination_cost * remaining * terminated,
        }
        frames = self._frames(members, inp, mean_acc, None, rngs, active)
        self.history = np.concatenate([self.history[:, 1:], frames[:, None, :]], axis=1)
        obs = self.history.reshape(self.batch, -1).copy()
        return self._band_rule(obs, terms, terminated, truncated)

    def _band_rule(
        self,
        obs: FloatArray,
        terms: dict[str, FloatArray],
        exited: BoolArray,
        truncated: BoolArray,
    ) -> tuple[FloatArray, dict[str, FloatArray], BoolArray, BoolArray]:
        """Apply ``terminate_on_band_exit`` to a step whose band exits ended the episode."""
        self.last_band_exit = exited.copy()
        obs = self._with_estimate(obs)
        if self.config.terminate_on_band_exit:
            return obs, terms, exited, truncated
        # Run on: the exit costs termination_cost for this step only, the end of the route
        # truncates as for any member.
        terms["reward_termination"] = -self.config.termination_cost * exited.astype(float)
        truncated = self.control_steps >= self.max_control_steps
        return obs, terms, np.zeros_like(exited), truncated

    def _packed_constants(self):
        """The TASK arguments of :func:`maglev_env.physics._kernel.task_step_packed`: the engine's
        constants and the task's, by name, with the task's state read at each call."""
        engine, cfg = self.engine, self.config
        values = {
            **engine.kernel_constants(),
            "axes": [HEAVE, SWAY],
            "plan": self._plan,
            "force_limit": self.force_limit_n,
            "control_dt": cfg.control_dt,
            "wk_sos": self.wk.sos,
            "wd_sos": self.wd.sos,
            "inv_limits": self._inv_limits,
            "weights": [getattr(cfg, name) for name in REWARD_WEIGHTS],
            "geometry": [engine.x_start, engine.x_end, engine.bridge_length, engine.on_bridge],
            "bridge_scale": self._bridge_scale,
            "low": self._low,
            "high": self._high,
            "scale": self._scale,
        }
        dims = {"na": self.n_actions, "n_flat": self.history.shape[1] * self.obs_size}
        return _kernel.TASK.pack(self, values, dims)

    def _step_kernel(
        self, action: FloatArray
    ) -> tuple[FloatArray, dict[str, FloatArray], FloatArray, FloatArray]:
        """:meth:`step` in one compiled call (the same arithmetic as the numpy path, no noise):
        actions to forces, the Newmark substeps, then rewards, terminations and observation."""
        engine = self.engine
        if engine.rough_values is None or engine.rough_slopes is None:
            raise RuntimeError("reset every member (reset_member) before the first step")
        if self._kernel_static is None:
            packed = self._packed_constants()
            self._kernel_static = (packed, np.empty(packed.scratch_size), packed.outputs())
        packed, scratch, kept = self._kernel_static
        out = kept if self.reuse_outputs else packed.outputs()
        if action.dtype != np.float64 or not action.flags.c_contiguous:
            action = np.ascontiguousarray(action, dtype=np.float64)
        chunks = _kernel.chunks_for(self.batch)  # each call: the thread count may change
        if chunks > 1:
            _kernel.task_step_threads(
                self.n_sub, chunks, action, *packed.arguments(self, scratch), *out.values()
            )
        else:  # a call graph without parallel code: numba's threads are never started
            _kernel.task_step_packed(
                self.n_sub, action, *packed.arguments(self, scratch), *out.values()
            )
        self.prev_action = out["action_out"]
        t = out["terms"]  # column slices: half the time of iterating over t.T
        terms = {name: t[:, k] for k, name in enumerate(REWARD_NAMES)}
        return out["obs"], terms, out["terminated"], out["truncated"]

    def _weighted(self, mean_acc: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Wk-weighted vertical and Wd-weighted lateral cabin acceleration (online filters)."""
        if not self.engine.use_kernel:
            return self.wk.step(mean_acc[:, HEAVE]), self.wd.step(mean_acc[:, SWAY])
        a_wz = np.empty(self.batch)
        a_wy = np.empty(self.batch)
        _kernel.sos_step(self.wk.sos, self.wk.state, np.ascontiguousarray(mean_acc[:, HEAVE]), a_wz)
        _kernel.sos_step(self.wd.sos, self.wd.state, np.ascontiguousarray(mean_acc[:, SWAY]), a_wy)
        return a_wz, a_wy

    def gap_deviation(self, inp: dict[str, FloatArray]) -> FloatArray:
        """Gap minus nominal gap per primary element in the safety check (B, 6 or 12) (m)."""
        dev = inp["gap"]
        return dev[:, : self.nc] if self.config.control == "heave" else dev

    def _frames(
        self,
        members: IndexArray,
        inp: dict[str, FloatArray],
        mean_acc: FloatArray,
        rng: np.random.Generator | None,
        rngs: list[np.random.Generator] | None = None,
        active: BoolArray | None = None,
    ) -> FloatArray:
        """One observation frame per member in ``members`` (no history)."""
        engine = self.engine
        cfg = self.config
        n = engine.system.n_bridge
        state_u = engine.state.u[members]
        state_v = engine.state.v[members]
        state_a = engine.state.a[members]
        if "gap" not in inp:
            inp["gap"], inp["gap_rate"] = engine.gap_signals(inp, members)
        x = engine.x_start + engine.speed[members] * engine.t[members]
        common = np.empty((members.size, 3))
        common[:, 0] = engine.speed_kmh[members]
        common[:, 1] = (x >= 0.0) & (x <= engine.bridge_length) & engine.on_bridge
        progress = (x - engine.x_start) / (engine.x_end - engine.x_start)
        common[:, 2] = np.minimum(np.maximum(progress, 0.0), 1.0)  # np.clip: twice the calls
        # One gather from the concatenated sources builds the frame (see _build_layout).
        src = np.concatenate(
            [
                inp["gap"],
                inp["gap_rate"],
                state_u[:, n:],
                state_v[:, n:],
                state_a[:, n:],
                mean_acc,
                state_u[:, :n] * self._bridge_scale,
                state_v[:, :n] * self._bridge_scale,
                common,
                self.prev_action[members],
                *(
                    ()
                    if engine.magnets is None
                    else (engine.magnets.current[members], engine.magnets.guidance_current[members])
                ),
            ],
            axis=1,
        )
        raw = src[:, self._plan]
        if cfg.sensor_noise_std > 0:
            for row, m in enumerate(members):
                gen = rng if rngs is None else rngs[m]
                if active is not None and not active[m]:
                    continue
                noise = gen.normal(0.0, cfg.sensor_noise_std, self.obs_size)
                raw[row] += noise * self._noise_mask * self._scale
        # Sensors saturate at their measuring range (documented in the env's table).
        return np.minimum(np.maximum(raw, self._low), self._high) / self._scale

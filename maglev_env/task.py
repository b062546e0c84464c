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
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from .arrays import BoolArray, FloatArray, IndexArray
from .deck import DeckObserver
from .physics.bridge import ModalBridge
from .physics.engine import CrossingEngine, validate_member
from .physics.metrics import OnlineWeighting
from .physics.params import check_speed_kmh, is_number
from .physics.roughness import check_profile_size
from .physics.simulate import SimulationConfig, check_steps
from .physics.vehicle import BOGIE0, HEAVE, PITCH, ROLL, SWAY, YAW
from .physics.wind import CALM_WIND_M_S, check_field_size
from .rewards import REWARD_NAMES, REWARD_WEIGHTS

Range = float | tuple[float, float]

CONTROL_MODES = ("heave", "heave+guidance")
# Reward weights of the first environment version (registered as MaglevBridge-v0 and
# MaglevGround-v0); the TaskConfig defaults are those of the current version.
V0_REWARD = {"w_gap": 0.5, "w_effort": 0.05}
OBSERVATION_MODES = ("sensors", "full", "estimate")

# Observation channels: (scale that brings the channel to order one, measuring range in the
# same physical unit). Sensors saturate at their range, as real ones do; the gap range is the
# gap sensor's 0 .. 2 x nominal gap (contact at the lower end).
GAP_SCALE_M = 0.005
GAP_RATE = (0.05, 0.5)  # m/s
DECK_DISP = (0.1, 1.0)  # m: the observer's deck deflection (some 0.25 m peak to peak)
DECK_RATE = (0.05, 1.0)  # m/s
LATERAL_GAP = (0.005, 0.02)  # m
BOGIE_ACC = (5.0, 50.0)  # m/s^2
CABIN_ACC = (1.0, 10.0)  # m/s^2
GYRO = (0.05, 1.0)  # rad/s
VEHICLE_DISP = (0.01, 0.2)  # m or rad
VEHICLE_VEL = (0.1, 2.0)  # m/s or rad/s
BRIDGE_DISP = (0.1, 3.0)  # m at the largest shape amplitude
BRIDGE_VEL = (0.1, 3.0)  # m/s


def _as_range(name: str, value: Range, low: float, high: float, unit: str) -> tuple[float, float]:
    from .physics.params import is_number

    # Numbers (numpy scalars included) and (low, high) pairs of numbers only: a string would
    # be iterated ("12" as the range (1, 2)) and True read as 1.
    if is_number(value):
        pair = (float(value), float(value))  # type: ignore[arg-type]
    elif (
        isinstance(value, (tuple, list, np.ndarray))
        and np.ndim(value) == 1
        and len(value) == 2
        and all(is_number(v) for v in value)
    ):
        pair = (float(value[0]), float(value[1]))
    else:
        raise ValueError(
            f"{name} must be a number or a (low, high) pair of numbers within "
            f"[{low:g}, {high:g}] {unit}, got {value!r}"
        )
    lo, hi = pair
    if not (math.isfinite(lo) and math.isfinite(hi) and low <= lo <= hi <= high):
        raise ValueError(
            f"{name} must be a number or a (low, high) range within [{low:g}, {high:g}] {unit} "
            f"with low <= high, got {value!r}"
        )
    return pair


@dataclass(frozen=True)
class TaskConfig:
    """Everything the control task adds to the simulator.

    Attributes:
        on_bridge: the flexible bridge (True, MaglevBridge-v1) or rigid ground (MaglevGround-v1).
        speed_kmh: vehicle speed, a number or a (low, high) range sampled uniformly at reset.
        wind_speed: mean wind speed (m/s), number or range, within [0, 30].
        load: payload fraction (0 empty .. 1 fully loaded), number or range.
        control: "heave" (six levitation forces) or "heave+guidance" (plus six guidance forces).
        force_limit_fraction: force per bogie at |action| = 1, as a fraction of the static bogie
            load (35.0 kN for the Table 2 vehicle). Default 0.3 (10.5 kN): docs/physics.md
            estimates that 20-40 % is where active control pays off.
        observation: "sensors" (what an EMS vehicle measures), "full" (whole state) or
            "estimate" (the sensors, then the state estimate of a steady-state Kalman filter
            run on them, :mod:`maglev_env.estimation`, and the states of the reward's ISO 2631
            weighting filters: what the vehicle can compute on board; history must be 1).
        estimator_speed_kmh, estimator_wind_speed: the speed (km/h) and mean wind speed (m/s)
            the "estimate" filter is designed for (its roughness-rate and wind-force models),
            fixed whatever the crossing so that every episode sees the same filter.
        estimator_deck: give the on-board Kalman filter (the "estimate" observation and the
            LQG controller, which designs its filter from this config) a state for the
            bridge deck's deflection under the vehicle, a common rail motion of the vertical
            magnets (:mod:`maglev_env.estimation`, module docstring). Default False: the
            filter's rail model is the roughness alone, which on the bridge takes the
            vehicle's descent with the sagging deck for suspension motion. Meant for the
            bridge; on the rigid guideway it is allowed but pointless (a state nothing
            excites, which costs LQG 10 % of Wk there).
        deck_observer: append to the "estimate" observation the on-board observer of the
            deck's motion (:mod:`maglev_env.deck`: the bridge's modal equations driven by the
            vehicle's own magnet forces, from the measured gaps, gap rates and applied
            action): ``est_deck``, the deck's vertical displacement under each vertical
            magnet (m, scale 0.1 m), and ``est_deck_rate``, its rate (m/s, scale 0.05 m/s);
            zero on the rigid guideway. Default False. Needs observation "estimate".
        sensor_noise_std: standard deviation of Gaussian noise on the scaled sensor channels.
        history: number of past observations stacked (1 = the current one only).
        physics_dt: Newmark step (s); must divide control_dt.
        control_dt: agent step (s), default 0.01 (100 Hz).
        gap_limit_m: half-width of the safe band of the gap deviation (m), at most the nominal
            gap. The default, the 10 mm nominal gap itself, ends the episode at magnet contact
            (gap 0) or when the gap has doubled, where the magnet force at nominal current is
            (1/2)^2 = 25 % of the weight it carries (loss of levitation). The passive vehicle
            reaches it in about half of the crossings at 20 m/s on the bridge.
        lateral_gap_limit_m: the same for the lateral deviation of the magnets from the rail
            (m), checked with guidance control; 20 mm, the lateral sensor range (the mean side
            force of a 20 m/s crosswind alone deflects the guidance springs by 10-13 mm).
        w_comfort, w_gap, w_effort: reward weights (module docstring: comfort ranks the
            controllers, the gap and effort terms are small); comfort_ref_m_s2 the
            acceleration scale.
        w_comfort_lateral: factor on the lateral (Wd) part of the comfort term, 1 (the ISO
            2631-1 vibration total value) by default. A training option: with heave-only
            control the lateral acceleration is nearly beyond the agent's reach, and in wind
            it is a large share of the comfort cost that only adds noise to the return.
        termination_cost: reward per remaining control step charged at a gap termination.
        terminate_on_band_exit: end the episode when a gap leaves its band (True, training).
            False lets every crossing run to its end, so that controllers are compared over
            the same stretch of track: a step outside the band is then recorded
            (``band_exit``) and costs termination_cost. The linearised EMS model has no magnet
            contact, so the motion past the band edge is that of the linear model.
        simulation: the simulator configuration (its dt_s is replaced by physics_dt).
    """

    on_bridge: bool = True
    speed_kmh: Range = 100.0
    wind_speed: Range = 20.0
    load: Range = 0.0
    control: str = "heave"
    force_limit_fraction: float = 0.3
    observation: str = "sensors"
    sensor_noise_std: float = 0.0
    history: int = 1
    physics_dt: float = 0.002
    control_dt: float = 0.01
    gap_limit_m: float = 0.010
    lateral_gap_limit_m: float = 0.020
    w_comfort: float = 1.0
    w_comfort_lateral: float = 1.0
    w_gap: float = 0.01
    w_effort: float = 0.001
    comfort_ref_m_s2: float = 0.315
    termination_cost: float = 5.0
    terminate_on_band_exit: bool = True
    estimator_speed_kmh: float = 100.0
    estimator_wind_speed: float = 20.0
    estimator_deck: bool = False
    deck_observer: bool = False
    simulation: SimulationConfig = field(default_factory=SimulationConfig)

    def __post_init__(self) -> None:
        from .physics.params import MAX_SPEED_KMH, MIN_SPEED_KMH, is_number

        for flag in ("on_bridge", "terminate_on_band_exit", "estimator_deck", "deck_observer"):
            if not isinstance(getattr(self, flag), bool):
                raise ValueError(f"{flag} must be True or False, got {getattr(self, flag)!r}")
        if not isinstance(self.simulation, SimulationConfig):
            raise ValueError(
                f"simulation must be a SimulationConfig, got {type(self.simulation).__name__}"
            )
        object.__setattr__(
            self,
            "speed_kmh",
            _as_range("speed_kmh", self.speed_kmh, MIN_SPEED_KMH, MAX_SPEED_KMH, "km/h"),
        )
        wmax = self.simulation.wind.max_mean_speed_m_s
        object.__setattr__(
            self, "wind_speed", _as_range("wind_speed", self.wind_speed, 0.0, wmax, "m/s")
        )
        object.__setattr__(self, "load", _as_range("load", self.load, 0.0, 1.0, "(fraction)"))
        if self.control not in CONTROL_MODES:
            raise ValueError(f"control must be one of {CONTROL_MODES}, got {self.control!r}")
        if self.observation not in OBSERVATION_MODES:
            raise ValueError(
                f"observation must be one of {OBSERVATION_MODES}, got {self.observation!r}"
            )
        checks = (
            ("force_limit_fraction", self.force_limit_fraction, 0.0, 1.0, True),
            ("sensor_noise_std", self.sensor_noise_std, 0.0, 10.0, False),
            ("gap_limit_m", self.gap_limit_m, 0.0, self.simulation.vehicle.nominal_gap_m, True),
            ("lateral_gap_limit_m", self.lateral_gap_limit_m, 0.0, 0.02, True),
            ("w_comfort", self.w_comfort, 0.0, 1e6, False),
            ("w_comfort_lateral", self.w_comfort_lateral, 0.0, 1.0, False),
            ("w_gap", self.w_gap, 0.0, 1e6, False),
            ("w_effort", self.w_effort, 0.0, 1e6, False),
            ("comfort_ref_m_s2", self.comfort_ref_m_s2, 0.0, 100.0, True),
            ("termination_cost", self.termination_cost, 0.0, 1e6, False),
        )
        for name, value, lo, hi, open_low in checks:
            ok = (
                is_number(value)
                and math.isfinite(value)
                and value <= hi
                and (value > lo if open_low else value >= lo)
            )
            if not ok:
                bracket = "(" if open_low else "["
                raise ValueError(
                    f"{name} must be a number in {bracket}{lo:g}, {hi:g}], got {value!r}"
                )
            object.__setattr__(self, name, float(value))
        history = self.history
        if not (
            isinstance(history, (int, np.integer))
            and not isinstance(history, bool)
            and 1 <= history <= 64
        ):
            raise ValueError(f"history must be an integer in [1, 64], got {history!r}")
        object.__setattr__(self, "history", int(history))
        if self.deck_observer and self.observation != "estimate":
            raise ValueError(
                f"deck_observer needs observation='estimate' (its channels follow the "
                f"estimate's), got observation={self.observation!r}"
            )
        if self.observation == "estimate" and self.history != 1:
            raise ValueError(
                f"history must be 1 with observation='estimate' (the filter state carries the "
                f"past), got {self.history!r}"
            )
        for name, value, lo, hi in (
            ("estimator_speed_kmh", self.estimator_speed_kmh, MIN_SPEED_KMH, MAX_SPEED_KMH),
            ("estimator_wind_speed", self.estimator_wind_speed, 0.0, wmax),
        ):
            if not (is_number(value) and math.isfinite(value) and lo <= value <= hi):
                raise ValueError(f"{name} must be a number in [{lo:g}, {hi:g}], got {value!r}")
            object.__setattr__(self, name, float(value))
        for name in ("physics_dt", "control_dt"):
            value = getattr(self, name)
            if not (is_number(value) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a finite number > 0 s, got {value!r}")
            object.__setattr__(self, name, float(value))
        ratio = self.control_dt / self.physics_dt
        if abs(ratio - round(ratio)) > 1e-9 * ratio or round(ratio) < 1:
            raise ValueError(
                f"control_dt ({self.control_dt:g} s) must be a whole multiple of physics_dt "
                f"({self.physics_dt:g} s)"
            )
        if 1.0 / self.control_dt < 50.0:
            raise ValueError(
                f"control_dt must be <= 0.02 s (control at >= 50 Hz, where the "
                f"ISO 2631 weighting filters are valid), got {self.control_dt!r}"
            )

    @property
    def substeps(self) -> int:
        return round(self.control_dt / self.physics_dt)

    @property
    def n_actions(self) -> int:
        return 6 if self.control == "heave" else 12


def force_limit_n(config: TaskConfig) -> float:
    """Force at |action| = 1 (N): force_limit_fraction x mean static bogie load of the empty
    vehicle (Table 2 masses; the payload does not raise the limit)."""
    from .physics.vehicle import utm01_model

    load = utm01_model(config.simulation.vehicle.with_load(0.0)).static_load_n
    return config.force_limit_fraction * float(np.mean(load))


def observation_groups(
    config: TaskConfig, n_bridge: int, nominal_gap_m: float
) -> list[tuple[str, int, float, float, float, bool]]:
    """The channel groups of one observation frame, in order.

    Each is (name, size, scale, low, high, measured): the observation is the physical value
    divided by ``scale``, clipped to the measuring range [low, high] (physical units); measured
    channels get the sensor noise. ``n_bridge``: the bridge modes in the "full" observation
    (0 on the ground). Names: sensors ``gap``, ``gap_rate`` (with guidance also ``lat_gap``,
    ``lat_gap_rate``), ``bogie_acc``, ``cabin_acc`` (heave, sway), ``gyro`` (roll, pitch, yaw
    rates); full ``q``, ``v`` (the 11 vehicle DOFs), ``bridge_q``, ``bridge_v`` (modal, scaled
    to the largest shape amplitude), ``gap`` (and ``lat_gap``); then always ``speed`` (km/h),
    ``on_bridge``, ``progress`` and ``prev_action``.
    """
    guidance = config.control == "heave+guidance"
    groups: list[tuple[str, int, float, float, float, bool]] = []

    def add(name: str, size: int, scale_range: tuple[float, float]) -> None:
        scale, limit = scale_range
        groups.append((name, size, scale, -limit, limit, True))

    gap = ("gap", 6, GAP_SCALE_M, -nominal_gap_m, nominal_gap_m, True)
    if config.observation in ("sensors", "estimate"):
        groups.append(gap)
        add("gap_rate", 6, GAP_RATE)
        if guidance:
            add("lat_gap", 6, LATERAL_GAP)
            add("lat_gap_rate", 6, GAP_RATE)
        add("bogie_acc", 6, BOGIE_ACC)
        add("cabin_acc", 2, CABIN_ACC)
        add("gyro", 3, GYRO)
    else:
        add("q", 11, VEHICLE_DISP)
        add("v", 11, VEHICLE_VEL)
        if n_bridge:
            add("bridge_q", n_bridge, BRIDGE_DISP)
            add("bridge_v", n_bridge, BRIDGE_VEL)
        groups.append(gap)
        if guidance:
            add("lat_gap", 6, LATERAL_GAP)
    groups.append(("speed", 1, 200.0, 0.0, 200.0, False))  # km/h
    groups.append(("on_bridge", 1, 1.0, 0.0, 1.0, False))
    groups.append(("progress", 1, 1.0, 0.0, 1.0, False))
    groups.append(("prev_action", config.n_actions, 1.0, -1.0, 1.0, False))
    if config.observation == "estimate":
        groups.extend(estimate_groups(config))
    return groups


WEIGHTING_STATE = (0.1, 10.0)  # m/s^2: the DF2T states are of the order of the acceleration


def estimate_groups(config: TaskConfig) -> list[tuple[str, int, float, float, float, bool]]:
    """The channel groups that ``observation="estimate"`` appends to the sensor frame:
    the Kalman filter's vehicle displacements ``est_q``, velocities ``est_v``, rail rates
    ``est_rail_rate`` and cabin wind loads ``est_wind`` (:mod:`maglev_env.estimation`), then the
    DF2T states of the reward's Wk and Wd weighting filters, ``wk_state`` and ``wd_state``
    (fed with the measured cabin accelerations)."""
    from .estimation import ESTIMATE_GROUPS
    from .physics.metrics import weighting_sos

    sizes = {"q": 11, "v": 11, "sigma": config.n_actions, "f_w": 4}
    out = [(name, sizes[b], sc, -lim, lim, False) for name, b, sc, lim in ESTIMATE_GROUPS]
    scale, limit = WEIGHTING_STATE
    for name, kind in (("wk_state", "Wk"), ("wd_state", "Wd")):
        size = 2 * weighting_sos(kind, 1.0 / config.control_dt).shape[0]
        out.append((name, size, scale, -limit, limit, False))
    if config.deck_observer:
        out.append(("est_deck", 6, DECK_DISP[0], -DECK_DISP[1], DECK_DISP[1], False))
        out.append(("est_deck_rate", 6, DECK_RATE[0], -DECK_RATE[1], DECK_RATE[1], False))
    return out


_KERNEL: list[Any] = []  # maglev_env.physics._kernel once imported (numba loads on first use)


def _compiled_kernel() -> Any:
    """The compiled kernels' module: an import statement in each step of some 20 us would
    cost some 4 %."""
    if not _KERNEL:
        from .physics import _kernel

        _KERNEL.append(_kernel)
    return _KERNEL[0]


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
        sim = replace(cfg.simulation, dt_s=cfg.physics_dt)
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
        limits[self.nc :] = cfg.lateral_gap_limit_m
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
            from .estimation import StateEstimator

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
        """Forces on the primary elements (B, 2nc) in N for clipped actions (B, n_actions)."""
        forces = np.zeros((action.shape[0], 2 * self.nc))
        forces[:, : self.n_actions] = action * self.force_limit_n
        return forces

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
        inp = engine.step_many(forces, self.n_sub)
        self.prev_action = action
        members = np.arange(self.batch)
        mean_acc = (engine.state.v[:, n:] - v_start) / self.config.control_dt
        self.control_steps += 1

        cfg = self.config
        a_wz, a_wy = self._weighted(mean_acc)
        gap_dev = self.gap_deviation(inp)
        # Deviations relative to their band: vertical gap_limit_m, lateral lateral_gap_limit_m.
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
        from .physics import _kernel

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
        kernel = _compiled_kernel()
        out = kept if self.reuse_outputs else packed.outputs()
        if action.dtype != np.float64 or not action.flags.c_contiguous:
            action = np.ascontiguousarray(action, dtype=np.float64)
        chunks = kernel.chunks_for(self.batch)  # each call: the thread count may change
        if chunks > 1:
            kernel.task_step_threads(
                self.n_sub, chunks, action, *packed.arguments(self, scratch), *out.values()
            )
        else:  # a call graph without parallel code: numba's threads are never started
            kernel.task_step_packed(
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
        from .physics import _kernel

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

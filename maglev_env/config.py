"""The control task's configuration (:class:`TaskConfig`) and the channel groups of its
observation (:func:`observation_groups`), apart from the task itself: the estimator
(:mod:`maglev_env.estimation`) and the controllers (:mod:`maglev_env.control`) read them, and
the task (:mod:`maglev_env.task`, which re-exports every name here) builds on the estimator.
Pure numpy, no gymnasium.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from .physics.levitation import check_suspension
from .physics.metrics import weighting_sos
from .physics.params import MAX_SPEED_KMH, MIN_SPEED_KMH, is_number
from .physics.simulate import SimulationConfig
from .physics.vehicle import utm01_model

Range = float | tuple[float, float]

CONTROL_MODES = ("heave", "heave+guidance")
# Reward weights of the first environment version (registered as MaglevBridge-v0 and
# MaglevGround-v0); the TaskConfig defaults are those of the current version.
V0_REWARD = {"w_gap": 0.5, "w_effort": 0.05}
OBSERVATION_MODES = ("sensors", "full", "estimate")
MAX_ESTIMATOR_SETTLE_S = 600.0  # TaskConfig.estimator_settle_s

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
COIL_CURRENT_SCALE_A = 10.0  # A: the coil current sensor, 0 .. the chopper's current limit


def _as_range(name: str, value: Range, low: float, high: float, unit: str) -> tuple[float, float]:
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
            load (35.0 kN for the Table 2 vehicle). Default 0.3 (10.5 kN): docs/model.md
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
        estimator_settle_s: how long (s) the "estimate" observation's Kalman filter has run
            on a crossing's first sensor frame when the crossing starts, in [0, 600]. 0
            (default): a zero prior, so the first update takes the first frame alone and the
            disturbance estimates (the wind loads among them) rise from zero over the first
            seconds (the wind schedule's estimate passes 5 m/s some 1.2 s into a 10 m/s
            crossing). T > 0: the first update is the filter's state after T / control_dt
            updates on that frame repeated, from zero
            (:meth:`maglev_env.estimation.KalmanFilter.settle_maps`). The crossing starts with
            the vehicle at rest in its static equilibrium under the loads at t = 0 (the
            engine's static solve), which is the frame a vehicle standing in those conditions
            would read; so this is the estimate of a vehicle that has ridden in the same wind
            before the crossing, from its own first frame only. The LQG controllers' own
            filters keep their zero start: settled, the LQR law applies at once the steady
            force of the estimated loads to a vehicle that starts at the passive equilibrium,
            a kick (ground:76:17, LQG: 14 % of the crossing's Wk energy more in its first
            second).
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
        suspension: the vertical primary suspension, ``"linear"`` (default: the paper's
            linearised EMS, a spring and dashpot per bogie) or ``"ems"`` (the nonlinear
            magnets, each with its coil, chopper and gap controller, whose gains are designed
            at the magnet's static load for the episode's payload:
            :mod:`maglev_env.physics.levitation`, docs/ems.md; both paths). With
            ``"ems"`` the heave part of the action modulates the magnets' current references
            on top of their gap controllers instead of adding a force (the reference is then
            clipped to [0, i_max] and the chopper's voltage limit applies), scaled so that an
            action of 1 asks for ``force_limit_n`` at the static point (A = force_limit_n /
            k_i, k_i = 2 F0 / i0 the magnet's force per ampere there); and every observation
            frame gains ``coil_current``, the six levitation coil currents (A, scale 10 A,
            range 0 to the current limit). With ``simulation.ems.guidance_magnets`` the
            lateral primary elements are the guidance magnet pairs
            (:mod:`maglev_env.physics.guidance`): the guidance actions then modulate each
            pair's differential current (+delta on its left coil, -delta on its right), an
            action of 1 asking for ``force_limit_n / K_i`` (K_i = 4 F_b / i_b, the pair's force
            per ampere at the centre, where the force is exactly linear in delta); every
            frame gains ``guidance_current``, the twelve guidance coil currents (left coils,
            then right, A, scale 10 A, range 0 to their current limit); and the lateral band
            (with guidance control) ends at the guidance magnets' contact, abs(d) = g0, where
            that is inside ``lateral_gap_limit_m``. Replaces ``simulation.suspension``.
        simulation: the simulator configuration (its dt_s is replaced by physics_dt, its
            suspension by suspension).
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
    estimator_settle_s: float = 0.0
    deck_observer: bool = False
    suspension: str = "linear"
    simulation: SimulationConfig = field(default_factory=SimulationConfig)

    def __post_init__(self) -> None:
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
        check_suspension(self.suspension)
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
            ("estimator_settle_s", self.estimator_settle_s, 0.0, MAX_ESTIMATOR_SETTLE_S),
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
    def guidance_magnets(self) -> bool:
        """Whether the lateral primary elements are the guidance magnet pairs
        (``suspension="ems"`` with ``simulation.ems.guidance_magnets``)."""
        return self.suspension == "ems" and self.simulation.ems.guidance_magnets

    @property
    def lateral_band_m(self) -> float:
        """Half-width of the lateral deviation's band with guidance control (m):
        ``lateral_gap_limit_m``, or with the guidance magnet pairs the guidance magnets'
        contact, abs(d) = g0 (where the other magnet of a pair is at the doubled gap: both ends
        of a magnet's band at once; docs/ems.md), where that is the smaller."""
        if self.guidance_magnets:
            g0 = self.simulation.ems.guidance.magnet.nominal_gap_m
            return min(self.lateral_gap_limit_m, g0)
        return self.lateral_gap_limit_m

    @property
    def estimator_settle_steps(self) -> int:
        """``estimator_settle_s`` in filter updates (at least 1: the first frame's own)."""
        return max(1, round(self.estimator_settle_s / self.control_dt))

    @property
    def substeps(self) -> int:
        return round(self.control_dt / self.physics_dt)

    @property
    def n_actions(self) -> int:
        return 6 if self.control == "heave" else 12


def force_limit_n(config: TaskConfig) -> float:
    """Force at |action| = 1 (N): force_limit_fraction x mean static bogie load of the empty
    vehicle (Table 2 masses; the payload does not raise the limit)."""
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
    ``on_bridge``, ``progress`` and ``prev_action``, and with ``suspension="ems"``
    ``coil_current`` (A), with the guidance magnet pairs also ``guidance_current`` (A).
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
    if config.suspension == "ems":
        i_max = config.simulation.ems.magnet.current_limit_a
        groups.append(("coil_current", 6, COIL_CURRENT_SCALE_A, 0.0, i_max, True))
    if config.guidance_magnets:
        i_max = config.simulation.ems.guidance.magnet.current_limit_a
        groups.append(("guidance_current", 12, COIL_CURRENT_SCALE_A, 0.0, i_max, True))
    if config.observation == "estimate":
        groups.extend(estimate_groups(config))
    return groups


# The estimate's channels (:mod:`maglev_env.estimation`), by state block of its filter.
ESTIMATE_GROUPS: tuple[tuple[str, str, float, float], ...] = (
    # (name, state block, scale, measuring range): physical value = observation * scale
    ("est_q", "q", 0.01, 0.2),  # the 11 vehicle displacements (m, rad), as "full"
    ("est_v", "v", 0.1, 2.0),  # their rates (m/s, rad/s), as "full"
    ("est_rail_rate", "sigma", 0.05, 0.5),  # rail rate under each controlled magnet (m/s)
    ("est_wind", "f_w", 1e4, 2e5),  # side force, lift (N), roll, yaw moment (N m) on the cabin
)

WEIGHTING_STATE = (0.1, 10.0)  # m/s^2: the DF2T states are of the order of the acceleration


def estimate_groups(config: TaskConfig) -> list[tuple[str, int, float, float, float, bool]]:
    """The channel groups that ``observation="estimate"`` appends to the sensor frame:
    the Kalman filter's vehicle displacements ``est_q``, velocities ``est_v``, rail rates
    ``est_rail_rate`` and cabin wind loads ``est_wind`` (:mod:`maglev_env.estimation`), then the
    DF2T states of the reward's Wk and Wd weighting filters, ``wk_state`` and ``wd_state``
    (fed with the measured cabin accelerations)."""
    sizes = {"q": 11, "v": 11, "sigma": config.n_actions, "f_w": 4}
    out = [(name, sizes[b], sc, -lim, lim, False) for name, b, sc, lim in ESTIMATE_GROUPS]
    scale, limit = WEIGHTING_STATE
    filters: tuple[tuple[str, Literal["Wk", "Wd"]], ...] = (("wk_state", "Wk"), ("wd_state", "Wd"))
    for name, kind in filters:
        size = 2 * weighting_sos(kind, 1.0 / config.control_dt).shape[0]
        out.append((name, size, scale, -limit, limit, False))
    if config.deck_observer:
        out.append(("est_deck", 6, DECK_DISP[0], -DECK_DISP[1], DECK_DISP[1], False))
        out.append(("est_deck_rate", 6, DECK_RATE[0], -DECK_RATE[1], DECK_RATE[1], False))
    return out

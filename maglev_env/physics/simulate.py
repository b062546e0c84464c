"""One passive crossing: the four cases of Kwon et al. (2008), section 4.

A crossing runs the vehicle at constant speed from ``approach_m`` before the bridge to ``exit_m``
beyond it (rigid ground on both sides), over one simulated roughness profile (Eq. 11) and, in the
wind cases, one simulated wind field (Eq. 12). Case names:

- ``ground``: rigid guideway everywhere, no wind;
- ``ground-wind``: rigid guideway, gusty wind on the vehicle;
- ``bridge``: the flexible bridge, no wind;
- ``bridge-wind``: the flexible bridge with wind on the bridge (Eq. 5-7) and the vehicle (Eq. 8-9).

The same seed gives the same roughness in every case; the wind field is drawn from a separate
stream of the same seed, so switching wind on does not change the roughness.

The run starts from static equilibrium under the loads at t = 0 (vehicle weight, mean wind and
the gusts at that instant), so no start-up transient is injected.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..arrays import FloatArray
from ..fileio import atomic_path
from .bridge import ModalBridge
from .coupled import CoupledState
from .engine import CrossingEngine, check_time_step, max_time_step
from .levitation import SUSPENSIONS, EMSSuspensionParams, check_suspension
from .metrics import ride_summary
from .params import (
    MAX_SPEED_KMH,
    MIN_SPEED_KMH,
    DeckParams,
    PaperBridgeParams,
    VehicleAeroParams,
    VehicleParams,
    check_speed_kmh,
    is_number,
)
from .roughness import RoughnessParams
from .vehicle import HEAVE, SWAY, VehicleModel
from .wind import CALM_WIND_M_S, WindParams

CASES = ("ground", "ground-wind", "bridge", "bridge-wind")

RIDE_KEYS = (
    "cabin_vertical_awk",
    "cabin_lateral_awd",
    "cabin_combined_av",
    "sperling_vertical",
    "sperling_lateral",
    "comfort_label",
    "cabin_vertical_vdv",
    "cabin_lateral_vdv",
)
"""ISO 2631-1 and Sperling figures of the cabin centre added to the summary
(maglev_env.physics.metrics)."""

__all__ = [
    "CASES",
    "MAX_SPEED_KMH",
    "MIN_SPEED_KMH",
    "SUSPENSIONS",
    "Crossing",
    "CrossingResult",
    "Scenario",
    "SimulationConfig",
    "check_time_step",
    "max_time_step",
    "save_result",
    "simulate",
]


@dataclass(frozen=True)
class SimulationConfig:
    """Everything about a crossing except the case, speed, wind speed and seed.

    Attributes:
        dt_s: physics time step (s). Must give at least ``min_steps_per_period`` steps per
            period of the highest mode kept (vehicle alone or bridge).
        approach_m: rigid-ground run-in before the bridge (m), vehicle centre start at -approach.
        exit_m: rigid-ground run-out after the bridge (m).
        include_irregularity_rate: EMS damping acts on the irregularity rate too (the paper's
            Eq. 4c does not: default False).
        include_convective_rate: EMS damping acts on the convective rail rate V dPhi/dx q too,
            the chain-rule part of the guideway velocity under a magnet moving at V (m/s)
            along mode shapes Phi (1/m per unit modal coordinate). Default False as the
            paper's Appendix B, whose C(t) and K(t) keep Phi q' only; True adds the
            non-symmetric stiffness term G^T diag(c_p) [-V dPhi/dx | 0] to K(t), solved
            implicitly (:mod:`maglev_env.physics.coupled`).
        suspension: the vertical primary suspension: ``"linear"`` (default), the paper's
            spring and dashpot per bogie (Table 2's k_v, c_v); or ``"ems"``, the magnets of
            ``ems``, each with its coil, chopper and gap controller (:mod:`maglev_env.physics.
            levitation`, on the numpy and the compiled path; docs/ems.md). The guidance
            (lateral) elements stay linear in both, unless ``ems.guidance_magnets`` makes
            them the guidance magnet pairs (both paths). With
            ``include_irregularity_rate`` False the gap controller's rate term, like the
            paper's dashpot, leaves out the roughness rate.
        ems: the magnets, their controller's design and integration (used with
            ``suspension="ems"``); the magnet's nominal gap must be the vehicle's.
        min_steps_per_period: accuracy guard for dt (Newmark period error (w dt)^2/12: 3.3 % at
            10 steps per period).
        max_steps: most physics steps of one crossing (route length / speed / dt_s), checked
            before anything is allocated: a passive crossing records some 150 numbers per step
            (about 2.4 GB at the default 2,000,000, which covers the default route at 1 km/h).
            Raise it for longer routes, slower crossings or smaller steps.
        vehicle, vehicle_aero, deck, bridge, wind, roughness: component parameters.
    """

    dt_s: float = 0.002
    approach_m: float = 100.0
    exit_m: float = 100.0
    include_irregularity_rate: bool = False
    include_convective_rate: bool = False
    min_steps_per_period: int = 10
    max_steps: int = 2_000_000
    suspension: str = "linear"
    ems: EMSSuspensionParams = field(default_factory=EMSSuspensionParams)
    vehicle: VehicleParams = field(default_factory=VehicleParams)
    vehicle_aero: VehicleAeroParams = field(default_factory=VehicleAeroParams)
    deck: DeckParams = field(default_factory=DeckParams)
    bridge: PaperBridgeParams = field(default_factory=PaperBridgeParams)
    wind: WindParams = field(default_factory=WindParams)
    roughness: RoughnessParams = field(default_factory=RoughnessParams)

    def __post_init__(self) -> None:
        if not (is_number(self.dt_s) and math.isfinite(self.dt_s) and self.dt_s > 0):
            raise ValueError(f"dt_s must be a finite number > 0 s, got {self.dt_s!r}")
        for name in ("approach_m", "exit_m"):
            value = getattr(self, name)
            if not (is_number(value) and math.isfinite(value) and 10.0 <= value <= 5000.0):
                raise ValueError(f"{name} must be in [10, 5000] m, got {value!r}")
        for name, low in (("min_steps_per_period", 2), ("max_steps", 1)):
            value = getattr(self, name)
            if not (is_number(value) and float(value).is_integer() and value >= low):
                raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")
        check_suspension(self.suspension)
        if not isinstance(self.ems, EMSSuspensionParams):
            raise ValueError(f"ems must be an EMSSuspensionParams, got {type(self.ems).__name__}")
        if self.suspension == "ems" and self.ems.magnet.nominal_gap_m != self.vehicle.nominal_gap_m:
            raise ValueError(
                f"ems.magnet.nominal_gap_m ({self.ems.magnet.nominal_gap_m:g} m) must be the "
                f"vehicle's nominal_gap_m ({self.vehicle.nominal_gap_m:g} m)"
            )


def check_steps(steps: int, config: SimulationConfig, speed_kmh: float) -> None:
    """ValueError unless a crossing of ``steps`` physics steps fits ``config.max_steps``."""
    if steps > config.max_steps:
        raise ValueError(
            f"a crossing at {speed_kmh:g} km/h with dt_s = {config.dt_s:g} s takes {steps:,} "
            f"physics steps, more than max_steps = {config.max_steps:,} "
            f"(SimulationConfig.max_steps; raise it, or use a larger speed or step)"
        )


@dataclass(frozen=True)
class Scenario:
    """One crossing: case, vehicle speed, mean wind speed and seed.

    Attributes:
        case: one of ``CASES``.
        speed_kmh: vehicle speed (km/h), in [MIN_SPEED_KMH, MAX_SPEED_KMH] = [1, 200].
        wind_speed: mean wind speed at deck height (m/s), in [0, wind.max_mean_speed_m_s];
            ignored (taken as 0) in the cases without wind. Speeds below
            :data:`~maglev_env.physics.wind.CALM_WIND_M_S` (1e-6 m/s) are calm: taken as 0.
        seed: seed of the roughness and wind samples (integer >= 0).
    """

    case: str = "bridge-wind"
    speed_kmh: float = 100.0
    wind_speed: float = 20.0
    seed: int = 0

    def __post_init__(self) -> None:
        if self.case not in CASES:
            raise ValueError(f"case must be one of {', '.join(CASES)}, got {self.case!r}")
        object.__setattr__(self, "speed_kmh", check_speed_kmh(self.speed_kmh))
        wind = self.wind_speed
        if not (is_number(wind) and math.isfinite(wind) and wind >= 0):
            raise ValueError(f"wind_speed must be a finite number >= 0 m/s, got {wind!r}")
        # A wind of a micrometre per second is calm; the aerodynamics divide by it.
        object.__setattr__(self, "wind_speed", float(wind) if wind >= CALM_WIND_M_S else 0.0)
        seed = self.seed
        if not (isinstance(seed, (int, np.integer)) and not isinstance(seed, bool) and seed >= 0):
            raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
        object.__setattr__(self, "seed", int(seed))

    @property
    def on_bridge(self) -> bool:
        return self.case.startswith("bridge")

    @property
    def windy(self) -> bool:
        return self.case.endswith("wind")

    @property
    def effective_wind_speed(self) -> float:
        return self.wind_speed if self.windy else 0.0

    @property
    def speed_m_s(self) -> float:
        return self.speed_kmh / 3.6


@dataclass
class CrossingResult:
    """Time histories of one crossing (SI units, z up; see the README for sign conventions).

    Arrays have one row per time sample (N = n_steps + 1). DOF order of Eq. 10.
    """

    t: FloatArray
    x_vehicle: FloatArray
    q_vehicle: FloatArray
    v_vehicle: FloatArray
    a_vehicle: FloatArray
    q_bridge: FloatArray
    z_guideway: FloatArray
    y_guideway: FloatArray
    r_vertical: FloatArray
    gap: FloatArray
    wind_u_vehicle: FloatArray
    bridge_midspan_disp: FloatArray
    bridge_quarter_disp: FloatArray
    static_midspan_disp_max: float
    static_quarter_disp_max: float
    on_bridge: FloatArray
    nominal_gap_m: float
    scenario: Scenario
    coil_current: FloatArray | None = None
    """The vertical magnets' coil currents (N, nc) in A with suspension="ems", else None."""

    def arrays(self) -> dict[str, FloatArray]:
        """The arrays written by ``simulate --save`` (``coil_current`` with the magnets)."""
        extra = {} if self.coil_current is None else {"coil_current": self.coil_current}
        return {
            "t": self.t,
            "x_vehicle": self.x_vehicle,
            "q_vehicle": self.q_vehicle,
            "v_vehicle": self.v_vehicle,
            "a_vehicle": self.a_vehicle,
            "q_bridge": self.q_bridge,
            "z_guideway": self.z_guideway,
            "y_guideway": self.y_guideway,
            "r_vertical": self.r_vertical,
            "gap": self.gap,
            "wind_u_vehicle": self.wind_u_vehicle,
            "bridge_midspan_disp": self.bridge_midspan_disp,
            "bridge_quarter_disp": self.bridge_quarter_disp,
            "on_bridge": self.on_bridge,
            **extra,
        }

    def summary(self) -> dict[str, float | str | int | None]:
        """Scalar results (the keys of ``simulate --json``)."""
        az = self.a_vehicle[:, HEAVE]
        ay = self.a_vehicle[:, SWAY]
        on = self.on_bridge.astype(bool)
        gap_dev = self.gap - self.nominal_gap_m
        out: dict[str, float | str | int | None] = {
            "case": self.scenario.case,
            "speed_kmh": self.scenario.speed_kmh,
            "wind_speed_m_s": self.scenario.effective_wind_speed,
            "seed": self.scenario.seed,
            "duration_s": float(self.t[-1]),
            "cabin_vertical_acc_rms": _rms(az),
            "cabin_vertical_acc_max": float(np.max(np.abs(az))),
            "cabin_lateral_acc_rms": _rms(ay),
            "cabin_lateral_acc_max": float(np.max(np.abs(ay))),
            "cabin_vertical_acc_rms_bridge_section": _rms(az[on]) if on.any() else None,
            "gap_deviation_max": float(np.max(np.abs(gap_dev))),
            "gap_min": float(np.min(self.gap)),
            "gap_max": float(np.max(self.gap)),
            "bridge_midspan_disp_max": None,
            "bridge_quarter_disp_max": None,
            "dmf_midspan": None,
            "dmf_quarter": None,
        }
        ride = ride_summary(self.t, az, ay)
        for key in RIDE_KEYS:
            out[key] = ride[key]
        if self.scenario.on_bridge:
            mid = float(np.max(np.abs(self.bridge_midspan_disp)))
            quarter = float(np.max(np.abs(self.bridge_quarter_disp)))
            out["bridge_midspan_disp_max"] = mid
            out["bridge_quarter_disp_max"] = quarter
            # Undefined (None) where the vehicle weight deflects the point by nothing: a
            # bridge without vertical or torsional modes, or a deck no magnet reaches.
            out["dmf_midspan"] = _ratio(mid, self.static_midspan_disp_max)
            out["dmf_quarter"] = _ratio(quarter, self.static_quarter_disp_max)
        return out


def _rms(x: FloatArray) -> float:
    return float(np.sqrt(np.mean(np.square(x))))


def _ratio(value: float, reference: float) -> float | None:
    return value / reference if math.isfinite(reference) and reference > 0.0 else None


class Crossing:
    """A prepared passive crossing: fields generated, system assembled, initial state solved.

    Args:
        scenario: case, speed, wind speed, seed.
        config: the remaining parameters.
        bridge: modal data of the bridge (default: the paper's bridge from ``config.bridge``);
            in the ground cases only its length is used (for the route).
        load: payload fraction, 0 (Table 2, empty) to 1 (fully loaded).
    """

    def __init__(
        self,
        scenario: Scenario,
        config: SimulationConfig | None = None,
        bridge: ModalBridge | None = None,
        load: float = 0.0,
    ) -> None:
        self.scenario = scenario
        self.config = cfg = config or SimulationConfig()
        self.engine = CrossingEngine(cfg, scenario.on_bridge, 1, bridge)
        # Before the fields and records are allocated for a crossing that could not fit.
        check_steps(self.engine.crossing_steps(scenario.speed_kmh), cfg, scenario.speed_kmh)
        self.engine.reset_member(
            0,
            scenario.speed_kmh,
            scenario.effective_wind_speed,
            load,
            np.random.default_rng(scenario.seed),
        )
        self.system = self.engine.system
        self.bridge = self.engine.bridge
        self.bridge_length = self.engine.bridge_length
        self.vehicle_model: VehicleModel = self.engine.vehicle_model(load)
        self.roughness = self.engine.last_profile
        self.wind = self.engine.last_wind_field
        self.n_steps = int(self.engine.n_steps[0])
        self.duration = self.n_steps * cfg.dt_s
        self.speed = scenario.speed_m_s
        self._initial = self.engine.state.copy()
        self._initial_magnets = copy.deepcopy(self.engine.magnets)
        self._member = np.zeros(1, dtype=np.intp)

    def position(self, t: FloatArray) -> FloatArray:
        return self.engine.x_start + self.speed * np.asarray(t, dtype=float)

    def inputs(self, t: FloatArray) -> dict[str, FloatArray]:
        """Exogenous inputs at times ``t`` (steps,): contact shapes and the load pieces."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        return self.engine.inputs(np.zeros(t.size, dtype=np.intp), t)

    def force(
        self, inputs: dict[str, FloatArray], k: int, control: FloatArray | None = None
    ) -> FloatArray:
        """F(t) of Eq. 10 for row k of ``inputs`` (a batch of one)."""
        row = {key: (None if value is None else value[k : k + 1]) for key, value in inputs.items()}
        return self.engine.force(row, self._member, control)

    def initial_state(self) -> CoupledState:
        """The static equilibrium at t = 0 the crossing starts from."""
        return self._initial.copy()

    def run(self) -> CrossingResult:
        """Integrate the whole crossing from the initial state and return the time histories."""
        engine = self.engine
        sysm = self.system
        n, nv, nc = sysm.n_bridge, sysm.n_vehicle, sysm.n_primary // 2
        steps = self.n_steps
        engine.state = self._initial.copy()
        magnets = engine.magnets = copy.deepcopy(self._initial_magnets)
        engine.t[:] = 0.0
        engine.steps[:] = 0
        t = self.config.dt_s * np.arange(steps + 1)
        q_v = np.empty((steps + 1, nv))
        v_v = np.empty_like(q_v)
        a_v = np.empty_like(q_v)
        q_b = np.empty((steps + 1, n))
        rel = np.empty((steps + 1, 2 * nc))
        guide = np.empty_like(rel)
        irr = np.empty((steps + 1, nc))
        wind_u = np.empty(steps + 1)
        current = None if magnets is None else np.empty((steps + 1, nc))

        def record(k: int, inp: dict[str, FloatArray]) -> None:
            state = engine.state
            q_v[k], v_v[k], a_v[k] = state.u[0, n:], state.v[0, n:], state.a[0, n:]
            q_b[k] = state.u[0, :n]
            rel[k] = sysm.primary_relative(state, inp["phi"])[0]
            guide[k] = sysm.guideway_motion(state, inp["phi"])[0]
            irr[k] = inp["irregularity"][0, :nc]
            wind_u[k] = inp["wind_u"][0]
            if current is not None:
                current[k] = engine.magnets.current[0]  # type: ignore[union-attr]

        record(0, self.inputs(t[:1]))
        if engine.use_kernel:
            # Compiled steps, recorded inside the kernel; outputs rebuilt from the records.
            rec = engine.run_recorded(steps)
            q_v[1:], v_v[1:], a_v[1:] = rec["u"][:, n:], rec["v"][:, n:], rec["a"][:, n:]
            q_b[1:] = rec["u"][:, :n]
            rel[1:] = rec["irregularity"] - rec["gap"]
            guide[1:] = rec["u"][:, n:] @ sysm.E.T - rel[1:]
            irr[1:] = rec["irregularity"][:, :nc]
            wind_u[1:] = rec["wind_u"]
            if current is not None:
                current[1:] = rec["current"]
        else:
            # The trajectory is known ahead: evaluate the inputs for a block of steps at once.
            block = 1000
            for start in range(1, steps + 1, block):
                stop = min(start + block, steps + 1)
                chunk = self.inputs(t[start:stop])
                for row, k in enumerate(range(start, stop)):
                    inp = {
                        key: (None if v is None else v[row : row + 1]) for key, v in chunk.items()
                    }
                    engine.step_with_inputs(inp)
                    record(k, inp)

        x = self.position(t)
        gap = self.config.vehicle.nominal_gap_m - (rel[:, :nc] - irr)
        mid, quarter, static_mid, static_quarter = self._bridge_points(q_b, x)
        on_bridge = ((x >= 0.0) & (x <= self.bridge_length)).astype(float)
        return CrossingResult(
            t=t,
            x_vehicle=x,
            q_vehicle=q_v,
            v_vehicle=v_v,
            a_vehicle=a_v,
            q_bridge=q_b,
            z_guideway=guide[:, :nc],
            y_guideway=guide[:, nc:],
            r_vertical=irr,
            gap=gap,
            wind_u_vehicle=wind_u,
            bridge_midspan_disp=mid,
            bridge_quarter_disp=quarter,
            static_midspan_disp_max=static_mid,
            static_quarter_disp_max=static_quarter,
            on_bridge=on_bridge,
            nominal_gap_m=self.config.vehicle.nominal_gap_m,
            scenario=self.scenario,
            coil_current=current,
        )

    def _bridge_points(
        self, q_b: FloatArray, x: FloatArray
    ) -> tuple[FloatArray, FloatArray, float, float]:
        """Vertical centre-line displacement at midspan and the quarter point (static wind
        deflection removed) and the largest static deflection there under the vehicle weight."""
        if self.bridge is None:
            zero = np.zeros(x.size)
            return zero, zero.copy(), math.nan, math.nan
        points = np.array([self.bridge.midspan_m, self.bridge.quarter_point_m])
        shapes = self.bridge.shapes_at(points)[:, 0, :]  # (2, n)
        disp = (q_b - self.engine.static_wind_q()[0]) @ shapes.T
        # Static deflection under the magnet loads, vehicle at each recorded position.
        phi = self.system.contact_shapes(x)  # (N, 2nc, n)
        load = self.system.static_load[0]
        q_static = -np.einsum("kpi,p->ki", phi, load) / self.bridge.omega**2
        static = q_static @ shapes.T
        return (
            disp[:, 0],
            disp[:, 1],
            float(np.max(np.abs(static[:, 0]))),
            float(np.max(np.abs(static[:, 1]))),
        )


def simulate(
    scenario: Scenario, config: SimulationConfig | None = None, bridge: ModalBridge | None = None
) -> CrossingResult:
    """Run one passive crossing."""
    return Crossing(scenario, config, bridge).run()


def save_result(result: CrossingResult, path: str | Path, overwrite: bool = False) -> Path:
    """Write the time histories to ``path`` (.npz); refuses to replace a file unless asked.

    Written to a temporary file beside ``path`` and renamed over it once complete: an
    interrupted save leaves the previous file as it was.
    """
    path = Path(path)
    if path.suffix != ".npz":
        path = path.with_name(path.name + ".npz")
    if path.exists() and not overwrite:
        raise FileExistsError(f"{path} exists; pass overwrite=True (--overwrite) to replace it")
    with atomic_path(path) as tmp:
        np.savez_compressed(tmp, **result.arrays())
    return path

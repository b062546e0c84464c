"""Physical parameters: frozen dataclasses in SI units, validated at construction.

Sources: Kwon, Lee, Moon and Kim (2008), Engineering Structures 30, 3445-3456 (Table 2 for the
UTM-01 vehicle, section 4.1 and Table 1 for the bridge). Values that the paper leaves open are
named fields here with the reason for the chosen default; the README lists them all.

Coordinates (used everywhere in the package): x along the guideway in the direction of travel,
y lateral (positive to the vehicle's left), z vertical (positive up); rotations positive by the
right-hand rule about x (roll), y (pitch) and z (yaw). The mean wind blows towards +y.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

GRAVITY_M_S2 = 9.81
"""Standard gravity (m/s^2)."""

LOADED_PAYLOAD_KG = 9000.0
"""Payload of the fully loaded UTM-01: 29.3 t loaded minus 20.3 t empty (paper, section 4.1)."""

UTM01_SWAY_FREQUENCY_HZ = 2.30
"""Transverse fundamental frequency of the vehicle alone stated in the paper (section 4.1)."""

MIN_SPEED_KMH = 1.0
"""Lower end of the supported vehicle speed range (km/h). Slower crossings of the default route
take over 1.5 million physics steps and hundreds of MB of wind field per crossing."""

MAX_SPEED_KMH = 200.0
"""Upper end of the supported vehicle speed range (km/h)."""


def is_number(value: object) -> bool:
    """A real number: Python int or float or a numpy integer or floating scalar, not a bool
    (True would read as 1) and not a string (which would be iterated or parsed)."""
    if isinstance(value, (bool, np.bool_)):
        return False
    return isinstance(value, (int, float, np.integer, np.floating))


def check_speed_kmh(value: object, name: str = "speed_kmh") -> float:
    """The vehicle speed as a float; ValueError unless a number in
    [MIN_SPEED_KMH, MAX_SPEED_KMH] km/h. The one check of every path (task, reset options,
    simulate, command line, engine)."""
    speed = float(value) if is_number(value) else math.nan  # type: ignore[arg-type]
    if not (math.isfinite(speed) and MIN_SPEED_KMH <= speed <= MAX_SPEED_KMH):
        raise ValueError(
            f"{name} must be a number in [{MIN_SPEED_KMH:g}, {MAX_SPEED_KMH:g}] km/h, got {value!r}"
        )
    return speed


def _require(condition: bool, name: str, allowed: str, value: object) -> None:
    if not condition:
        raise ValueError(f"{name} must be {allowed}, got {value!r}")


def _positive(name: str, value: float) -> None:
    _require(bool(np.isfinite(value)) and value > 0.0, name, "a finite number > 0", value)


def _non_negative(name: str, value: float) -> None:
    _require(bool(np.isfinite(value)) and value >= 0.0, name, "a finite number >= 0", value)


@dataclass(frozen=True)
class VehicleParams:
    """The 11-DOF UTM-01 urban maglev vehicle (paper Table 2, Fig. 2).

    One rigid cabin (sway, heave, roll, pitch, yaw) on six levitation bogies (heave only; they sway
    and yaw with the cabin, Eq. 3a). Each bogie carries one EMS magnet, linearised as a spring and
    dashpot in the vertical (levitation) and lateral (guidance) directions.

    Attributes:
        cabin_mass_kg: m_c, cabin mass without payload (kg). Table 2: 12.12 t.
        cabin_roll_inertia_kg_m2: I_cx (kg m^2). Table 2: 22.1 t m^2.
        cabin_pitch_inertia_kg_m2: I_cy (kg m^2). Table 2: 242.2 t m^2.
        cabin_yaw_inertia_kg_m2: I_cz (kg m^2). Table 2: 245.7 t m^2.
        bogie_mass_kg: m_j, mass of each bogie (kg). Table 2: 1.55 t.
        bogie_x_m: a_j, longitudinal bogie positions from the cabin centre (m), front positive.
        bogie_y_m: e_j, lateral bogie positions from the cabin centre (m), left positive.
        primary_vertical_stiffness_n_m: k_v, EMS levitation stiffness per bogie (N/m). 2000 kN/m.
        primary_vertical_damping_n_s_m: c_v, EMS levitation damping per bogie (N s/m). 61.22 kN s/m.
        secondary_vertical_stiffness_n_m: k_s, air spring per bogie (N/m). 75.3 kN/m.
        secondary_vertical_damping_n_s_m: c_s, secondary damper per bogie (N s/m). 9.38 kN s/m.
        primary_lateral_stiffness_n_m: k_h, EMS guidance stiffness per bogie (N/m). Not legible in
            the paper; None calibrates it so that the sway frequency of the vehicle alone (Table 2
            masses) is the paper's 2.30 Hz: k_h = (2 pi 2.30)^2 (m_c + sum m_j) / 6 = 7.45e5 N/m.
        primary_lateral_damping_n_s_m: c_h, EMS guidance damping per bogie (N s/m). Not legible in
            the paper; None applies the same stiffness-proportional ratio as the vertical EMS,
            c_h = k_h c_v / k_v (same time constant c/k), giving 2.28e4 N s/m.
        payload_kg: passenger payload added to the cabin (kg), 0 for the Table 2 vehicle,
            ``LOADED_PAYLOAD_KG`` (9.0 t) fully loaded. The cabin inertias scale with the cabin
            mass (payload assumed distributed like the cabin body).
        nominal_gap_m: nominal EMS air gap (m). Urban EMS vehicles levitate at 8-10 mm; 10 mm,
            which leaves room for the few millimetres of gap variation that strong wind on the
            bridge causes in the passive vehicle.
        gravity_m_s2: gravitational acceleration (m/s^2).

    Note:
        Table 2 masses sum to 21.42 t, slightly above the 20.3 t empty mass quoted in the text; the
        Table 2 values are used as given, since they reproduce the stated 0.97 Hz heave frequency.
    """

    cabin_mass_kg: float = 12120.0
    cabin_roll_inertia_kg_m2: float = 22100.0
    cabin_pitch_inertia_kg_m2: float = 242200.0
    cabin_yaw_inertia_kg_m2: float = 245700.0
    bogie_mass_kg: float = 1550.0
    bogie_x_m: tuple[float, ...] = (3.62, 3.62, 0.0, 0.0, -3.62, -3.62)
    bogie_y_m: tuple[float, ...] = (1.0, -1.0, 1.0, -1.0, 1.0, -1.0)
    primary_vertical_stiffness_n_m: float = 2.0e6
    primary_vertical_damping_n_s_m: float = 61220.0
    secondary_vertical_stiffness_n_m: float = 75300.0
    secondary_vertical_damping_n_s_m: float = 9380.0
    primary_lateral_stiffness_n_m: float | None = None
    primary_lateral_damping_n_s_m: float | None = None
    payload_kg: float = 0.0
    nominal_gap_m: float = 0.010
    gravity_m_s2: float = GRAVITY_M_S2

    def __post_init__(self) -> None:
        for name in (
            "cabin_mass_kg",
            "cabin_roll_inertia_kg_m2",
            "cabin_pitch_inertia_kg_m2",
            "cabin_yaw_inertia_kg_m2",
            "bogie_mass_kg",
            "primary_vertical_stiffness_n_m",
            "secondary_vertical_stiffness_n_m",
            "nominal_gap_m",
            "gravity_m_s2",
        ):
            _positive(name, getattr(self, name))
        for name in ("primary_vertical_damping_n_s_m", "secondary_vertical_damping_n_s_m"):
            _non_negative(name, getattr(self, name))
        _require(
            0.0 <= self.payload_kg <= 2.0 * LOADED_PAYLOAD_KG,
            "payload_kg",
            f"in [0, {2.0 * LOADED_PAYLOAD_KG:g}] kg",
            self.payload_kg,
        )
        _require(
            len(self.bogie_x_m) == 6 and len(self.bogie_y_m) == 6,
            "bogie_x_m/bogie_y_m",
            "tuples of 6 positions (m)",
            (self.bogie_x_m, self.bogie_y_m),
        )
        _require(
            all(np.isfinite(self.bogie_x_m)) and all(np.isfinite(self.bogie_y_m)),
            "bogie_x_m/bogie_y_m",
            "finite positions (m)",
            (self.bogie_x_m, self.bogie_y_m),
        )
        if self.primary_lateral_stiffness_n_m is None:
            omega = 2.0 * math.pi * UTM01_SWAY_FREQUENCY_HZ
            k_h = omega**2 * (self.cabin_mass_kg + 6.0 * self.bogie_mass_kg) / 6.0
            object.__setattr__(self, "primary_lateral_stiffness_n_m", k_h)
        _positive("primary_lateral_stiffness_n_m", float(self.primary_lateral_stiffness_n_m))
        if self.primary_lateral_damping_n_s_m is None:
            c_h = (
                float(self.primary_lateral_stiffness_n_m)
                * self.primary_vertical_damping_n_s_m
                / self.primary_vertical_stiffness_n_m
            )
            object.__setattr__(self, "primary_lateral_damping_n_s_m", c_h)
        _non_negative("primary_lateral_damping_n_s_m", float(self.primary_lateral_damping_n_s_m))

    @property
    def loaded_cabin_mass_kg(self) -> float:
        """Cabin mass including payload (kg)."""
        return self.cabin_mass_kg + self.payload_kg

    @property
    def inertia_scale(self) -> float:
        """Factor applied to the cabin inertias for the payload (-)."""
        return self.loaded_cabin_mass_kg / self.cabin_mass_kg

    @property
    def total_mass_kg(self) -> float:
        """Cabin, payload and six bogies (kg)."""
        return self.loaded_cabin_mass_kg + 6.0 * self.bogie_mass_kg

    @property
    def k_h(self) -> float:
        return float(self.primary_lateral_stiffness_n_m)

    @property
    def c_h(self) -> float:
        return float(self.primary_lateral_damping_n_s_m)

    def with_load(self, fraction: float) -> VehicleParams:
        """The same vehicle with ``fraction`` (0 empty .. 1 fully loaded) of the rated payload."""
        _require(0.0 <= fraction <= 1.0, "load", "in [0, 1] (0 empty, 1 fully loaded)", fraction)
        return replace(self, payload_kg=fraction * LOADED_PAYLOAD_KG)


UTM01 = VehicleParams()
"""The paper's vehicle (Table 2) without payload."""


def _default_coefficient_table() -> tuple[tuple[float, float, float, float, float], ...]:
    # Yaw angle (deg), C_S, C_L, C_RM, C_YM. The paper takes its curves from a similar
    # conventional vehicle (its ref. [15]), which the text does not reproduce. These are
    # representative of published curves for box-shaped rail vehicles: side force rising almost
    # linearly to ~40 deg then levelling off, lift and roll moment following it, yaw moment
    # peaking near 45 deg.
    return (
        (0.0, 0.00, 0.00, 0.00, 0.00),
        (10.0, 0.35, 0.10, 0.10, 0.05),
        (20.0, 0.70, 0.25, 0.22, 0.09),
        (30.0, 1.00, 0.40, 0.33, 0.12),
        (40.0, 1.20, 0.52, 0.42, 0.13),
        (50.0, 1.35, 0.60, 0.48, 0.13),
        (60.0, 1.45, 0.65, 0.52, 0.12),
        (70.0, 1.50, 0.67, 0.54, 0.10),
        (80.0, 1.52, 0.68, 0.55, 0.07),
        (90.0, 1.52, 0.68, 0.55, 0.05),
    )


@dataclass(frozen=True)
class VehicleAeroParams:
    """Quasi-steady aerodynamics of the cabin (paper Eq. 8-9).

    Forces = 1/2 rho V_R^2 A [C_S, C_L, H C_RM, H C_YM] with V_R^2 = (U + u)^2 + V^2 and the
    coefficients functions of the yaw angle beta = atan((U + u) / V) of the relative wind.

    Attributes:
        side_area_m2: A, side area of the cabin (m^2). Not given in the paper; 40 m^2 (about
            13.5 m long by 3.0 m high).
        height_m: H, reference height of the cabin for the moments (m). Not given; 3.0 m.
        coefficients: rows (yaw angle in degrees, C_S, C_L, C_RM, C_YM), yaw angles increasing
            from 0 to 90; linear interpolation between rows.

    Sign conventions: the side force acts towards +y (with the wind), lift upwards, the rolling
    moment overturns the cabin towards the lee side (negative roll about +x), the yawing moment
    turns the nose downwind (positive yaw about +z).
    """

    side_area_m2: float = 40.0
    height_m: float = 3.0
    coefficients: tuple[tuple[float, float, float, float, float], ...] = field(
        default_factory=_default_coefficient_table
    )

    def __post_init__(self) -> None:
        _positive("side_area_m2", self.side_area_m2)
        _positive("height_m", self.height_m)
        table = np.asarray(self.coefficients, dtype=float)
        _require(
            table.ndim == 2 and table.shape[1] == 5 and table.shape[0] >= 2,
            "coefficients",
            "rows of (yaw_deg, C_S, C_L, C_RM, C_YM), at least two",
            self.coefficients,
        )
        yaw = table[:, 0]
        _require(
            bool(np.all(np.isfinite(table))) and bool(np.all(np.diff(yaw) > 0)),
            "coefficients",
            "finite with strictly increasing yaw angles",
            self.coefficients,
        )
        _require(
            yaw[0] <= 0.0 and yaw[-1] >= 90.0,
            "coefficients",
            "a table covering yaw angles 0 to 90 deg",
            (yaw[0], yaw[-1]),
        )

    @property
    def table(self) -> np.ndarray:
        return np.asarray(self.coefficients, dtype=float)


@dataclass(frozen=True)
class DeckParams:
    """Cross-section and aerodynamics of the bridge deck (paper section 4.1, Eq. 5-7).

    Attributes:
        width_m: B, deck width (m). Paper: 13 m.
        track_eccentricity_m: lateral offset of the guideway centre from the girder centre line
            (m), positive to +y. Paper: 3.5 m. Vertical rail motion is z_g + (e + e_j) theta_g.
        drag_coefficient: C_D referred to B (-). Not given; 0.15 for a streamlined box.
        lift_coefficient: C_L at zero angle of attack (-). Not given; 0 (symmetric flat plate).
        moment_coefficient: C_M at zero angle (-). Not given; 0.
        lift_slope_per_rad: dC_L/dalpha (1/rad). Flat plate (Theodorsen, quasi-steady): 2 pi.
        moment_slope_per_rad: dC_M/dalpha (1/rad). Flat plate, lift at the quarter chord: pi/2.
        aerodynamic_damping: include the self-excited forces as added modal damping (Eq. 5).
    """

    width_m: float = 13.0
    track_eccentricity_m: float = 3.5
    drag_coefficient: float = 0.15
    lift_coefficient: float = 0.0
    moment_coefficient: float = 0.0
    lift_slope_per_rad: float = 2.0 * math.pi
    moment_slope_per_rad: float = math.pi / 2.0
    aerodynamic_damping: bool = True

    def __post_init__(self) -> None:
        _positive("width_m", self.width_m)
        _require(
            bool(np.isfinite(self.track_eccentricity_m))
            and abs(self.track_eccentricity_m) <= self.width_m,
            "track_eccentricity_m",
            f"finite with |e| <= width_m = {self.width_m:g} m",
            self.track_eccentricity_m,
        )
        _non_negative("drag_coefficient", self.drag_coefficient)
        for name in (
            "lift_coefficient",
            "moment_coefficient",
            "lift_slope_per_rad",
            "moment_slope_per_rad",
        ):
            _require(bool(np.isfinite(getattr(self, name))), name, "finite", getattr(self, name))


@dataclass(frozen=True)
class PaperBridgeParams:
    """The paper's three-span suspension bridge (section 4.1, Table 1, Fig. 6).

    The paper gives the spans, deck mass and width, 1 % damping and the first two frequencies of
    each family; the mode shapes are only drawn. Shapes used here (an assumption, documented):

    - mode k of a family has k half-waves sin(k pi s / L_main) on the main span (k = 1
      symmetric, k = 2 anti-symmetric, ...);
    - the first symmetric vertical and torsional modes pull cable from the side spans, which
      move the opposite way with a half-sine of relative amplitude ``side_span_participation``;
      all other modes are taken as confined to the main span;
    - frequencies are Table 1 for k = 1, 2 (vertical: 0.254 Hz symmetric, 0.205 Hz
      anti-symmetric; transverse 0.223, 0.560 Hz; torsional 1.008, 1.843 Hz); extra modes
      (k >= 3, only when ``modes_per_family`` > 2) scale like a taut string from the k = 2 mode,
      f_k = f_2 k / 2;
    - shapes are normalised to unit modal mass with mass_per_length_kg_m and
      torsional_inertia_kg_m2_per_m (Eq. 2).

    Attributes:
        side_span_m: length of each side span (m). Paper: 128 m.
        main_span_m: main span (m). Paper: 404 m.
        mass_per_length_kg_m: deck mass per metre (kg/m). Paper: 5.0 t/m.
        torsional_inertia_kg_m2_per_m: mass moment of inertia per metre about the deck axis
            (kg m^2/m). Not given; m B^2 / 12 for B = 13 m (uniformly distributed mass), 70.4 t m.
        damping_ratio: structural damping ratio of every mode (-). Paper: 1 %.
        side_span_participation: see above (-). Not given; 0.3.
        modes_per_family: modes kept per family (vertical, transverse, torsional); 2 gives the
            six modes of Table 1.
        vertical_hz, transverse_hz, torsional_hz: Table 1 frequencies as (k = 1, k = 2) (Hz).
    """

    side_span_m: float = 128.0
    main_span_m: float = 404.0
    mass_per_length_kg_m: float = 5000.0
    torsional_inertia_kg_m2_per_m: float = 5000.0 * 13.0**2 / 12.0
    damping_ratio: float = 0.01
    side_span_participation: float = 0.3
    modes_per_family: int = 2
    vertical_hz: tuple[float, float] = (0.254, 0.205)
    transverse_hz: tuple[float, float] = (0.223, 0.560)
    torsional_hz: tuple[float, float] = (1.008, 1.843)

    def __post_init__(self) -> None:
        for name in (
            "side_span_m",
            "main_span_m",
            "mass_per_length_kg_m",
            "torsional_inertia_kg_m2_per_m",
        ):
            _positive(name, getattr(self, name))
        _require(0.0 <= self.damping_ratio < 1.0, "damping_ratio", "in [0, 1)", self.damping_ratio)
        _require(
            0.0 <= self.side_span_participation <= 1.0,
            "side_span_participation",
            "in [0, 1]",
            self.side_span_participation,
        )
        _require(
            isinstance(self.modes_per_family, int) and 1 <= self.modes_per_family <= 32,
            "modes_per_family",
            "an integer in [1, 32]",
            self.modes_per_family,
        )
        for name in ("vertical_hz", "transverse_hz", "torsional_hz"):
            value = getattr(self, name)
            _require(
                len(value) == 2 and all(np.isfinite(value)) and min(value) > 0,
                name,
                "two positive frequencies (Hz)",
                value,
            )

    @property
    def length_m(self) -> float:
        return 2.0 * self.side_span_m + self.main_span_m

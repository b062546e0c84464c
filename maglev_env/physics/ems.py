"""The EMS levitation magnet, its coil and chopper, and the gap controller that makes it the
paper's primary suspension (numpy; coupled to the vehicle and the bridge by
:mod:`maglev_env.physics.levitation`).

Kwon et al. (2008) model each bogie's electromagnetic suspension (EMS) as a spring and dashpot
(Table 2: k_v = 2,000 kN/m, c_v = 61.22 kN s/m per bogie): the linearised closed loop of a magnet
and its gap controller. This module models the loop itself, per bogie (one lumped magnet per
model bogie, as the paper's primary element is one per bogie):

- Magnet (one U-core, two air gaps g in series, pole face area A, N turns; iron reluctance and
  leakage neglected): flux per pole Phi = mu0 N i A / (2 g), inductance
  L(g) = N Phi / i = mu0 N^2 A / (2 g), force from the co-energy
  F = (i^2 / 2) |dL/dg| = (mu0 N^2 A / 4) (i / g)^2 (Sinha, *Electromagnetic Suspension:
  Dynamics and Control*, IEE 1987, ch. 2; Han and Kim, *Magnetic Levitation*, Springer 2016,
  ch. 3). Iron saturation is not modelled: at the default current limit the air-gap flux
  density would reach 1.5 T at the nominal gap (0.75 T at the doubled gap, where the limit is
  sized to be needed), so large currents at small gaps overstate the force.
- Coil (Faraday's law on the flux linkage psi = L(g) i): u = R i + d(L(g) i)/dt
  = R i + L(g) di/dt + i (dL/dg) g', with dL/dg = -L/g, so di/dt = (u - R i) / L(g) + i g' / g.
  The last term is the motional e.m.f.: at constant flux linkage the current follows the gap.
- Chopper: a two-quadrant converter, u in [-u_max, u_max], coil current in [0, i_max]; at either
  current bound the converter gives the voltage that holds the current there (a current limit
  acts on the voltage, and a freewheeling diode blocks reverse current).
- Gap controller (Goodall, "Dynamics and control requirements for EMS maglev suspensions",
  Maglev 2004; MacLeod and Goodall, IEE Proc. Control Theory Appl. 143(1), 1996): feedback on
  the gap, the gap rate, the bogie's (absolute) vertical acceleration and the integral of the
  gap error, producing a current reference; an inner proportional current loop with feedforward
  turns it into the chopper's voltage. :func:`design_gap_controller` chooses the gains so that
  the loop linearised at the nominal gap is the paper's spring and dashpot (see the function).

Sign conventions follow the package: z up, gap g = g0 + z_rail - z_bogie (a rising bogie closes
the gap), magnet force positive upward on the bogie (downward on the rail).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from ..arrays import FloatArray
from .params import GRAVITY_M_S2, is_number

MU0_H_M = 4.0e-7 * math.pi
"""Permeability of free space (H/m); the 2019 SI value differs by 5e-10 relative."""

Port = Literal["bogie", "rail"]


def _check(condition: bool, name: str, allowed: str, value: object) -> None:
    if not condition:
        raise ValueError(f"{name} must be {allowed}, got {value!r}")


def _finite_positive(name: str, value: object) -> float:
    ok = is_number(value) and math.isfinite(float(value)) and float(value) > 0.0  # type: ignore[arg-type]
    _check(ok, name, "a finite number > 0", value)
    return float(value)  # type: ignore[arg-type]


def _finite_non_negative(name: str, value: object) -> float:
    ok = is_number(value) and math.isfinite(float(value)) and float(value) >= 0.0  # type: ignore[arg-type]
    _check(ok, name, "a finite number >= 0", value)
    return float(value)  # type: ignore[arg-type]


@dataclass(frozen=True)
class EMSParams:
    """One bogie's levitation magnet, coil and chopper supply.

    No public source found gives the UTM-01's magnet data (turns, pole area, resistance,
    supply); the defaults are sized here by the stated rules, each a named field.

    Attributes:
        turns: N, turns of the magnet's winding (-). 400: with the default pole area it puts
            the static current near 24 A, the order of published urban EMS magnets (tens of
            amperes); only N i and N^2 / R matter to the dynamics, so N mainly sets the supply
            voltage scale.
        pole_area_m2: A, face area of one pole (m^2). 0.12 m^2 (e.g. a 2.4 m long magnet with
            50 mm poles): the static load at the nominal gap then needs an air-gap flux density
            B0 = sqrt(mu0 F0 / A) = 0.61 T, well below the saturation of the iron (about
            1.5 T), as EMS magnets are designed.
        resistance_ohm: R, coil resistance (ohm). 4.0 ohm: the coil time constant
            L0 / R = 0.30 s and the static power R i0^2 = 2.3 kW per magnet (0.65 kW per
            supported tonne). Chosen, not sourced.
        voltage_limit_v: u_max, the chopper's voltage limit (V), two-quadrant (+-u_max).
            400 V: about four times the static voltage R i0 (96 V), which lets the force rise
            from F0 to 2 F0 in about 50 ms at the nominal gap. Chosen, not sourced.
        current_limit_a: i_max, the chopper's current limit (A). 60 A, by the sizing rule
            that the magnet carries the fully loaded vehicle's static load (Table 2 masses,
            payload 1: 49.7 kN per magnet) at the doubled gap 2 g0, the upper end of the
            task's safe band: i_max >= 2 g0 sqrt(F_loaded / k) = 57.4 A, rounded up to 60 A
            (5 % margin). That is 2.49 i0 and 6.2 F0 at the nominal gap (1.5 T there, where
            iron saturation, not modelled, would begin; 0.75 T at 2 g0). A smaller limit loses
            levitation where the linear model does not: 40 A (1.0 T at g0) left the loaded
            vehicle no margin on a calm bridge crossing (docs/ems.md). Chosen, not sourced.
        nominal_gap_m: g0, the nominal air gap (m). 10 mm, the vehicle's
            ``VehicleParams.nominal_gap_m`` (urban EMS vehicles levitate at 8-10 mm).
        mu0_h_m: permeability of free space (H/m).
    """

    turns: int = 400
    pole_area_m2: float = 0.12
    resistance_ohm: float = 4.0
    voltage_limit_v: float = 400.0
    current_limit_a: float = 60.0
    nominal_gap_m: float = 0.010
    mu0_h_m: float = MU0_H_M

    def __post_init__(self) -> None:
        _check(
            isinstance(self.turns, (int, np.integer))
            and not isinstance(self.turns, bool)
            and 1 <= int(self.turns) <= 100_000,
            "turns",
            "an integer in [1, 100000]",
            self.turns,
        )
        for name in (
            "pole_area_m2",
            "resistance_ohm",
            "voltage_limit_v",
            "current_limit_a",
            "mu0_h_m",
        ):
            _finite_positive(name, getattr(self, name))
        gap = _finite_positive("nominal_gap_m", self.nominal_gap_m)
        _check(gap <= 0.05, "nominal_gap_m", "in (0, 0.05] m", self.nominal_gap_m)

    @property
    def force_constant_n_m2_a2(self) -> float:
        """k = mu0 N^2 A / 4 in F = k (i / g)^2 (N m^2 / A^2)."""
        return self.mu0_h_m * float(self.turns) ** 2 * self.pole_area_m2 / 4.0

    @property
    def nominal_inductance_h(self) -> float:
        """L0 = L(g0) = mu0 N^2 A / (2 g0) (H)."""
        return float(inductance(self, self.nominal_gap_m))

    @property
    def time_constant_s(self) -> float:
        """The coil's time constant at the nominal gap and fixed gap, L0 / R (s)."""
        return self.nominal_inductance_h / self.resistance_ohm


UTM01_EMS = EMSParams()
"""The default magnet of a UTM-01 bogie (values chosen as documented in :class:`EMSParams`)."""


def inductance(params: EMSParams, gap_m: ArrayLike) -> FloatArray:
    """L(g) = mu0 N^2 A / (2 g) (H): two air gaps of length g in series, iron ideal."""
    return 2.0 * params.force_constant_n_m2_a2 / np.asarray(gap_m, dtype=float)


def magnet_force(params: EMSParams, current_a: ArrayLike, gap_m: ArrayLike) -> FloatArray:
    """F = (mu0 N^2 A / 4) (i / g)^2 (N, upward on the bogie), from the co-energy (i^2/2) dL/dg."""
    ratio = np.asarray(current_a, dtype=float) / np.asarray(gap_m, dtype=float)
    return params.force_constant_n_m2_a2 * ratio**2


def max_force(params: EMSParams, gap_m: ArrayLike) -> FloatArray:
    """The force at the current limit, F(i_max, g) (N): the most the magnet can give at gap g."""
    return magnet_force(params, params.current_limit_a, gap_m)


def static_current(params: EMSParams, load_n: float, gap_m: float | None = None) -> float:
    """The current whose force carries ``load_n`` at ``gap_m`` (default g0): g sqrt(F / k) (A)."""
    load = _finite_positive("load_n", load_n)
    gap = params.nominal_gap_m if gap_m is None else _finite_positive("gap_m", gap_m)
    return gap * math.sqrt(load / params.force_constant_n_m2_a2)


def coil_current_rate(
    params: EMSParams,
    voltage_v: ArrayLike,
    current_a: ArrayLike,
    gap_m: ArrayLike,
    gap_rate_m_s: ArrayLike,
) -> FloatArray:
    """di/dt (A/s) from u = R i + d(L(g) i)/dt with L = mu0 N^2 A / (2 g).

    Expanding, u = R i + L di/dt + i (dL/dg) g' and dL/dg = -L / g, so
    di/dt = (u - R i) / L(g) + i g' / g; the second term is the motional e.m.f.
    """
    u = np.asarray(voltage_v, dtype=float)
    i = np.asarray(current_a, dtype=float)
    g = np.asarray(gap_m, dtype=float)
    g_dot = np.asarray(gap_rate_m_s, dtype=float)
    return (u - params.resistance_ohm * i) / inductance(params, g) + i * g_dot / g


def chopper_voltage(
    params: EMSParams,
    command_v: ArrayLike,
    current_a: ArrayLike,
    gap_m: ArrayLike,
    gap_rate_m_s: ArrayLike,
) -> FloatArray:
    """The voltage the chopper applies for a command (V): clipped to +-u_max, and, with the
    current at a limit (i >= i_max or i <= 0), no further than the voltage that holds di/dt = 0
    there, u_hold = R i - L(g) i g' / g (the coil equation with di/dt = 0)."""
    u = np.clip(np.asarray(command_v, dtype=float), -params.voltage_limit_v, params.voltage_limit_v)
    i = np.asarray(current_a, dtype=float)
    g = np.asarray(gap_m, dtype=float)
    hold = params.resistance_ohm * i - inductance(params, g) * i * np.asarray(gap_rate_m_s) / g
    u = np.where(i >= params.current_limit_a, np.minimum(u, hold), u)
    return np.where(i <= 0.0, np.maximum(u, hold), u)


@dataclass(frozen=True)
class MagnetLinearisation:
    """The magnet and coil linearised at a static operating point (load F0, gap g, current i0).

    Small changes: dF = k_i di - k_g dg (force up on the bogie); L0 di/dt = du - R di + k_e dg'.

    Attributes:
        static_force_n: F0 (N).
        gap_m: the operating gap (m).
        static_current_a: i0 (A).
        current_gain_n_a: k_i = dF/di = 2 F0 / i0 (N/A).
        gap_stiffness_n_m: k_g = -dF/dg = 2 F0 / g (N/m): the magnet's negative stiffness.
        inductance_h: L0 = L(g) (H).
        resistance_ohm: R (ohm).
        emf_gain_v_s_m: k_e = i0 L0 / g (V s/m), the motional e.m.f. per unit gap rate; equal to
            k_i (the magnet is lossless apart from R, so the electrical and mechanical coupling
            coefficients agree).
    """

    static_force_n: float
    gap_m: float
    static_current_a: float
    current_gain_n_a: float
    gap_stiffness_n_m: float
    inductance_h: float
    resistance_ohm: float
    emf_gain_v_s_m: float


def linearise_magnet(
    params: EMSParams, load_n: float, gap_m: float | None = None
) -> MagnetLinearisation:
    """Partial derivatives of F = k (i/g)^2 and of the coil equation at the static point."""
    gap = params.nominal_gap_m if gap_m is None else _finite_positive("gap_m", gap_m)
    return linearisation_at(params, float(load_n), static_current(params, load_n, gap), gap)


def linearisation_at(
    params: EMSParams, force_n: float, current_a: float, gap_m: float
) -> MagnetLinearisation:
    """The form k (i/g)^2 linearised where it carries ``force_n`` at ``current_a`` and
    ``gap_m``: k_i = 2 F / i, k_g = 2 F / g, k_e = i L(g) / g (the coil's motional e.m.f.)."""
    l0 = float(inductance(params, gap_m))
    return MagnetLinearisation(
        static_force_n=force_n,
        gap_m=gap_m,
        static_current_a=current_a,
        current_gain_n_a=2.0 * force_n / current_a,
        gap_stiffness_n_m=2.0 * force_n / gap_m,
        inductance_h=l0,
        resistance_ohm=params.resistance_ohm,
        emf_gain_v_s_m=current_a * l0 / gap_m,
    )


@dataclass(frozen=True)
class GapController:
    """State-feedback gap controller with an inner current loop (current-loop form).

    Outer loop (current reference, A), with dg = g - g0 and a the bogie's upward acceleration:
    i_ref = i0 + P dg + D g' + I int(dg) dt - K_a a, clipped to [0, i_max].
    Inner loop (chopper command, V): u = R i_ref + K_c (i_ref - i), before the chopper's limits.

    Attributes:
        static_current_a: i0, feedforward current that carries the static load at g0 (A).
        gap_gain_a_m: P (A/m).
        rate_gain_a_s_m: D (A s/m).
        acceleration_gain_a_s2_m: K_a (A s^2/m), on the bogie's absolute upward acceleration.
        integral_gain_a_m_s: I (A/(m s)), on the integral of the gap error.
        current_loop_gain_v_a: K_c (V/A), the inner loop's proportional gain.
        nominal_gap_m: g0, the gap the loop holds (m).
    """

    static_current_a: float
    gap_gain_a_m: float
    rate_gain_a_s_m: float
    acceleration_gain_a_s2_m: float
    integral_gain_a_m_s: float
    current_loop_gain_v_a: float
    nominal_gap_m: float

    def __post_init__(self) -> None:
        for name in ("static_current_a", "current_loop_gain_v_a", "nominal_gap_m"):
            _finite_positive(name, getattr(self, name))
        for name in (
            "gap_gain_a_m",
            "rate_gain_a_s_m",
            "acceleration_gain_a_s2_m",
            "integral_gain_a_m_s",
        ):
            _finite_non_negative(name, getattr(self, name))

    def current_reference(
        self,
        gap_m: ArrayLike,
        gap_rate_m_s: ArrayLike,
        acceleration_m_s2: ArrayLike,
        gap_error_integral_m_s: ArrayLike,
    ) -> FloatArray:
        """i_ref before the clip (A): more current when the gap opens, less when the bogie
        accelerates upward."""
        dg = np.asarray(gap_m, dtype=float) - self.nominal_gap_m
        return (
            self.static_current_a
            + self.gap_gain_a_m * dg
            + self.rate_gain_a_s_m * np.asarray(gap_rate_m_s, dtype=float)
            + self.integral_gain_a_m_s * np.asarray(gap_error_integral_m_s, dtype=float)
            - self.acceleration_gain_a_s2_m * np.asarray(acceleration_m_s2, dtype=float)
        )

    def voltage_command(
        self, params: EMSParams, current_reference_a: ArrayLike, current_a: ArrayLike
    ) -> FloatArray:
        """u = R i_ref + K_c (i_ref - i) with i_ref clipped to [0, i_max] (V): the feedforward
        R i_ref makes the inner loop's static gain exactly one."""
        ref = np.clip(np.asarray(current_reference_a, dtype=float), 0.0, params.current_limit_a)
        return params.resistance_ohm * ref + self.current_loop_gain_v_a * (
            ref - np.asarray(current_a, dtype=float)
        )


DEFAULT_CURRENT_LOOP_BANDWIDTH_HZ = 400.0
"""Bandwidth of the inner current loop (Hz): it sets the one error the design cannot remove, in
the rail-input port (see :func:`design_gap_controller`); 400 Hz keeps it within the tolerance
up to 20 Hz and is within reach of a chopper switching at a few kHz."""

DEFAULT_INTEGRAL_TIME_S = 60.0
"""Integral time T_I = k_v / k_I of the gap controller (s): the integral term k_I / s departs
from the paper's finite static stiffness by 1 / (omega T_I), 1.5 deg of phase at 0.1 Hz."""


def design_gap_controller(
    params: EMSParams,
    load_n: float,
    stiffness_n_m: float = 2.0e6,
    damping_n_s_m: float = 61220.0,
    current_loop_bandwidth_hz: float = DEFAULT_CURRENT_LOOP_BANDWIDTH_HZ,
    integral_time_s: float = DEFAULT_INTEGRAL_TIME_S,
) -> GapController:
    """Gains that make the loop, linearised at g0, the spring and dashpot k_v + c_v s.

    With L0 s di = R' (di_ref - di) + k_e s dg (coil and inner loop, R' = R + K_c,
    tau' = L0 / R'), dF = k_i di - k_g dg and di_ref = (P + D s + I / s) dg - K_a s^2 z_b, the
    force on the bogie for bogie motion z_b over a fixed rail (dg = -z_b) is -K_b(s) z_b with

        K_b(s) = k_i (P + (D + k_e / R') s + K_a s^2 + I / s) / (1 + s tau') - k_g.

    Choosing k_i P = k_v + k_g, k_i (D + k_e / R') = (k_v + k_g) tau' + c_v and
    k_i K_a = c_v tau' makes the numerator (k_v + k_g + c_v s)(1 + s tau'), so
    K_b(s) = k_v + c_v s + k_I / (s (1 + s tau')) with k_I = k_i I = k_v / T_I: the paper's
    element exactly, apart from the integral term. The acceleration feedback is what cancels the
    coil's (inner loop's) lag. Rail motion under a bogie held still sees no acceleration term:
    K_r(s) = K_b(s) - c_v tau' s^2 / (1 + s tau'), short of the paper's element by a mass-like
    term of c_v tau' (24 kg at 400 Hz); hence a fast inner loop. Without it (voltage form,
    tau' = L0 / R = 0.3 s) the rail port would lose most of c_v above 1 Hz.

    Args:
        params: the magnet.
        load_n: static load the magnet carries at g0 (N), e.g. ``utm01_model(...).static_load_n``.
        stiffness_n_m, damping_n_s_m: the element to reproduce, k_v (N/m) and c_v (N s/m);
            Table 2 by default.
        current_loop_bandwidth_hz: 1 / (2 pi tau') of the inner loop (Hz); above the coil's own
            corner R / (2 pi L0).
        integral_time_s: T_I = k_v / k_I (s).
    """
    return design_for_linearisation(
        linearise_magnet(params, load_n),
        stiffness_n_m,
        damping_n_s_m,
        current_loop_bandwidth_hz,
        integral_time_s,
    )


def design_for_linearisation(
    lin: MagnetLinearisation,
    stiffness_n_m: float,
    damping_n_s_m: float,
    current_loop_bandwidth_hz: float = DEFAULT_CURRENT_LOOP_BANDWIDTH_HZ,
    integral_time_s: float = DEFAULT_INTEGRAL_TIME_S,
) -> GapController:
    """:func:`design_gap_controller`'s rules on a linearised magnet (k_i, k_g, k_e, L0, R at
    the operating gap): also the differential loop of a pair of guidance magnets
    (:mod:`maglev_env.physics.guidance`), whose linearisation has the same form."""
    k_v = _finite_positive("stiffness_n_m", stiffness_n_m)
    c_v = _finite_non_negative("damping_n_s_m", damping_n_s_m)
    bandwidth = _finite_positive("current_loop_bandwidth_hz", current_loop_bandwidth_hz)
    corner = lin.resistance_ohm / (2.0 * math.pi * lin.inductance_h)
    _check(
        corner < bandwidth <= 1.0e5,
        "current_loop_bandwidth_hz",
        f"in ({corner:.3g}, 1e5] Hz (above the coil's own corner R / (2 pi L0))",
        current_loop_bandwidth_hz,
    )
    t_i = _finite_positive("integral_time_s", integral_time_s)
    r_loop = 2.0 * math.pi * bandwidth * lin.inductance_h
    tau = lin.inductance_h / r_loop
    k_i = lin.current_gain_n_a
    k_total = k_v + lin.gap_stiffness_n_m
    rate_gain = (k_total * tau + c_v) / k_i - lin.emf_gain_v_s_m / r_loop
    _check(
        rate_gain >= 0.0,
        "damping_n_s_m",
        "large enough that the gap-rate gain is >= 0 (the motional e.m.f. alone damps more)",
        damping_n_s_m,
    )
    return GapController(
        static_current_a=lin.static_current_a,
        gap_gain_a_m=k_total / k_i,
        rate_gain_a_s_m=rate_gain,
        acceleration_gain_a_s2_m=c_v * tau / k_i,
        integral_gain_a_m_s=k_v / (t_i * k_i),
        current_loop_gain_v_a=r_loop - lin.resistance_ohm,
        nominal_gap_m=lin.gap_m,
    )


def spring_dashpot_stiffness(
    stiffness_n_m: float, damping_n_s_m: float, frequency_hz: ArrayLike
) -> FloatArray:
    """Dynamic stiffness of the paper's element, k_v + j omega c_v (N/m, complex)."""
    omega = 2.0 * math.pi * np.asarray(frequency_hz, dtype=float)
    return stiffness_n_m + 1j * omega * damping_n_s_m  # type: ignore[no-any-return]


def _linear_loop(
    params: EMSParams,
    controller: GapController,
    load_n: float,
    frequency_hz: ArrayLike,
    port: Port,
) -> tuple[MagnetLinearisation, FloatArray, FloatArray, FloatArray]:
    """(linearisation, di_ref / dg, di / dg, s) of the loop for a gap change dg = -z_b (bogie
    port, the accelerometer reads s^2 z_b) or dg = z_r (rail port, it reads nothing)."""
    lin = linearise_magnet(params, load_n, controller.nominal_gap_m)
    return (lin, *_loop(lin, controller, frequency_hz, port))


def _loop(
    lin: MagnetLinearisation, controller: GapController, frequency_hz: ArrayLike, port: Port
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """:func:`_linear_loop` on a linearisation: (di_ref / dg, di / dg, s)."""
    _check(port in ("bogie", "rail"), "port", "'bogie' or 'rail'", port)
    s = 2j * math.pi * np.asarray(frequency_hz, dtype=float)
    r_loop = lin.resistance_ohm + controller.current_loop_gain_v_a
    reference = (
        controller.gap_gain_a_m
        + controller.rate_gain_a_s_m * s
        + controller.integral_gain_a_m_s / s
        + (controller.acceleration_gain_a_s2_m * s**2 if port == "bogie" else 0.0)
    )
    # Coil and inner loop: L0 s di = R' (di_ref - di) + k_e s dg.
    current = (r_loop * reference + lin.emf_gain_v_s_m * s) / (lin.inductance_h * s + r_loop)
    return reference, current, s


def closed_loop_dynamic_stiffness(
    params: EMSParams,
    controller: GapController,
    load_n: float,
    frequency_hz: ArrayLike,
    port: Port = "bogie",
) -> FloatArray:
    """The linearised closed loop's dynamic stiffness (N/m, complex) at ``frequency_hz``.

    ``port="bogie"``: the force needed to move the bogie by z_b over a fixed rail, -dF / z_b
    (what the bogie's own motion sees; it includes the acceleration feedback).
    ``port="rail"``: the force on a bogie held still per unit rail rise, dF / z_r (what rail
    motion and roughness see). For the paper's spring and dashpot both are k_v + j omega c_v.
    The receptance is the reciprocal. Computed from the controller's gains and the magnet's
    linearisation (formula in :func:`design_gap_controller`), not from the design rules.
    """
    lin = linearise_magnet(params, load_n, controller.nominal_gap_m)
    return linearised_dynamic_stiffness(lin, controller, frequency_hz, port)


def linearised_dynamic_stiffness(
    lin: MagnetLinearisation,
    controller: GapController,
    frequency_hz: ArrayLike,
    port: Port = "bogie",
) -> FloatArray:
    """:func:`closed_loop_dynamic_stiffness` of a linearised magnet (N/m, complex): k_i di / dg
    - k_g, with di / dg from the controller's gains, the coil and the inner loop."""
    _, current, _ = _loop(lin, controller, frequency_hz, port)
    return lin.current_gain_n_a * current - lin.gap_stiffness_n_m  # type: ignore[no-any-return]


def closed_loop_voltage_per_gap(
    params: EMSParams,
    controller: GapController,
    load_n: float,
    frequency_hz: ArrayLike,
    port: Port = "bogie",
) -> FloatArray:
    """Chopper voltage per unit gap change in the linearised loop, du / dg (V/m, complex):
    du = R' di_ref - K_c di. Compare its size times the gap amplitude with u_max - R i0 to see
    where the supply limit makes the loop nonlinear."""
    _, reference, current, _ = _linear_loop(params, controller, load_n, frequency_hz, port)
    r_loop = params.resistance_ohm + controller.current_loop_gain_v_a
    return r_loop * reference - controller.current_loop_gain_v_a * current  # type: ignore[no-any-return]


@dataclass(frozen=True)
class ReceptanceMatch:
    """Worst departure of a closed loop's dynamic stiffness from the spring and dashpot's over a
    band: magnitude as |K / K_ref| - 1 and phase as arg(K / K_ref) (the receptance has the
    same figures with opposite signs).

    Attributes:
        frequency_hz: the frequencies compared (Hz).
        magnitude_error: |K / K_ref| - 1 at each frequency (-).
        phase_error_deg: arg(K / K_ref) at each frequency (deg).
    """

    frequency_hz: FloatArray
    magnitude_error: FloatArray
    phase_error_deg: FloatArray

    @property
    def worst_magnitude(self) -> float:
        """max |(|K / K_ref| - 1)| over the band (-)."""
        return float(np.max(np.abs(self.magnitude_error)))

    @property
    def worst_phase_deg(self) -> float:
        """max |arg(K / K_ref)| over the band (deg)."""
        return float(np.max(np.abs(self.phase_error_deg)))


def receptance_match(
    params: EMSParams,
    controller: GapController,
    load_n: float,
    stiffness_n_m: float = 2.0e6,
    damping_n_s_m: float = 61220.0,
    frequency_hz: ArrayLike | None = None,
    port: Port = "bogie",
) -> ReceptanceMatch:
    """Compare the linearised loop with k_v + j omega c_v; default band 0.1-20 Hz (400 points,
    logarithmic)."""
    lin = linearise_magnet(params, load_n, controller.nominal_gap_m)
    return linearised_receptance_match(
        lin, controller, stiffness_n_m, damping_n_s_m, frequency_hz, port
    )


def linearised_receptance_match(
    lin: MagnetLinearisation,
    controller: GapController,
    stiffness_n_m: float,
    damping_n_s_m: float,
    frequency_hz: ArrayLike | None = None,
    port: Port = "bogie",
) -> ReceptanceMatch:
    """:func:`receptance_match` of a linearised magnet (default band 0.1-20 Hz)."""
    f = np.geomspace(0.1, 20.0, 400) if frequency_hz is None else np.asarray(frequency_hz, float)
    ratio = linearised_dynamic_stiffness(lin, controller, f, port) / (
        spring_dashpot_stiffness(stiffness_n_m, damping_n_s_m, f)
    )
    return ReceptanceMatch(
        frequency_hz=f,
        magnitude_error=np.abs(ratio) - 1.0,
        phase_error_deg=np.degrees(np.angle(ratio)),
    )


# --- A single magnet carrying a rigid mass over a fixed rail (the closed-form checks) ---------

SINGLE_MAGNET_STATES: tuple[str, ...] = (
    "bogie rise z (m)",
    "bogie velocity z' (m/s)",
    "coil current i (A)",
    "gap error integral (m s)",
)
"""State order of :func:`single_magnet_rhs` and :func:`single_magnet_linear_system`."""


def single_magnet_rhs(
    state: ArrayLike,
    params: EMSParams,
    mass_kg: float,
    load_n: float,
    controller: GapController | None = None,
    voltage_v: float | None = None,
    force_n: float = 0.0,
    rail_m: float = 0.0,
    rail_rate_m_s: float = 0.0,
) -> FloatArray:
    """Time derivative of [z, z', i, int(g - g0) dt] for a mass on one magnet (nonlinear).

    The mass carries the constant weight ``load_n`` (N) plus ``force_n``; z is its rise from
    the nominal position, so g = g0 + rail_m - z. The drive: with ``controller`` the closed loop
    through the chopper's limits; else with ``voltage_v`` a fixed coil voltage (no limits);
    else the current is held (di/dt = 0, an ideal current source).
    """
    z, v, i, gap_integral = np.asarray(state, dtype=float)
    gap = params.nominal_gap_m + rail_m - z
    gap_rate = rail_rate_m_s - v
    accel = (float(magnet_force(params, i, gap)) - load_n + force_n) / mass_kg
    if controller is not None:
        ref = controller.current_reference(gap, gap_rate, accel, gap_integral)
        command = controller.voltage_command(params, ref, i)
        u = chopper_voltage(params, command, i, gap, gap_rate)
        di = float(coil_current_rate(params, u, i, gap, gap_rate))
    elif voltage_v is not None:
        di = float(coil_current_rate(params, voltage_v, i, gap, gap_rate))
    else:
        di = 0.0
    return np.array([v, accel, di, gap - params.nominal_gap_m])


def single_magnet_linear_system(
    params: EMSParams,
    mass_kg: float,
    load_n: float,
    controller: GapController | None = None,
    drive: Literal["current", "voltage"] = "current",
) -> tuple[FloatArray, FloatArray]:
    """(A, B) of the mass on one magnet linearised at g0: x' = A x + B f for the states of
    :data:`SINGLE_MAGNET_STATES` (deviations; the current as di) and an external force f (N).

    Without a controller, ``drive="current"`` holds the current (the poles are +-sqrt(k_g / m)
    = +-sqrt(2 F0 / (m g0)), and a zero one for the current) and ``drive="voltage"`` holds the
    voltage at R i0: then (m s^2 - k_g)(L0 s + R) + k_i k_e s = 0, and since k_i k_e = L0 k_g
    the mechanical poles are the roots of m s^2 (tau0 s + 1) = k_g, tau0 = L0 / R. The integral
    state is kept (open loop it only integrates the gap, a pole at zero).
    """
    lin = linearise_magnet(params, load_n)
    m = _finite_positive("mass_kg", mass_kg)
    k_i, k_g, l0 = lin.current_gain_n_a, lin.gap_stiffness_n_m, lin.inductance_h
    a = np.zeros((4, 4))
    b = np.zeros((4, 1))
    a[0, 1] = 1.0
    a[1, 0] = k_g / m  # dg = -z: the force grows as the bogie rises
    a[1, 2] = k_i / m
    b[1, 0] = 1.0 / m
    a[3, 0] = -1.0  # int(dg) with dg = -z
    # Coil: L0 di' = du - R di + k_e dg', dg' = -z'.
    if controller is not None:
        r_loop = params.resistance_ohm + controller.current_loop_gain_v_a
        # di_ref = P dg + D dg' + I q - K_a z'' with dg = -z, z'' = row 1 of A (and B).
        ref = np.zeros(4)
        ref[0] = -controller.gap_gain_a_m
        ref[1] = -controller.rate_gain_a_s_m
        ref[3] = controller.integral_gain_a_m_s
        ref = ref - controller.acceleration_gain_a_s2_m * a[1]
        ref_b = -controller.acceleration_gain_a_s2_m * b[1, 0]
        # du = R' di_ref - K_c di; so L0 di' = R' (di_ref - di) - k_e z'.
        a[2] = r_loop * ref / l0
        a[2, 2] -= r_loop / l0
        a[2, 1] -= lin.emf_gain_v_s_m / l0
        b[2, 0] = r_loop * ref_b / l0
    elif drive == "voltage":
        a[2, 2] = -params.resistance_ohm / l0
        a[2, 1] = -lin.emf_gain_v_s_m / l0
    else:
        _check(drive == "current", "drive", "'current' or 'voltage'", drive)
    return a, b


def single_magnet_receptance(
    params: EMSParams,
    mass_kg: float,
    load_n: float,
    controller: GapController,
    frequency_hz: ArrayLike,
) -> FloatArray:
    """z / f (m/N, complex) of the linearised closed loop with the mass, from the state-space
    model: to compare with the paper's 1 / (k_v - omega^2 m + j omega c_v)."""
    a, b = single_magnet_linear_system(params, mass_kg, load_n, controller)
    f = np.atleast_1d(np.asarray(frequency_hz, dtype=float))
    out = np.empty(f.shape, dtype=complex)
    for n, freq in enumerate(f):
        x = np.linalg.solve(2j * math.pi * freq * np.eye(4) - a, b[:, 0])
        out[n] = x[0]
    return out


def rigid_mass_for_load(load_n: float, gravity_m_s2: float = GRAVITY_M_S2) -> float:
    """The mass whose weight is ``load_n`` (kg): the single-magnet checks' rigid mass."""
    return _finite_positive("load_n", load_n) / gravity_m_s2

"""The EMS guidance (lateral) magnets and their gap controller, designed so that the loop,
linearised at the centred position, is the paper's lateral primary element k_h + c_h s above
a low frequency set by the integral time (numpy; the magnet model of
:mod:`maglev_env.physics.ems`, not yet coupled to the vehicle and the bridge: docs/ems.md,
"The guidance magnets").

Per bogie, a pair of guidance magnets faces the two sides of the guideway's guide rails, the
left one pulling the bogie to the left (+y), the right one to the right, each an
:class:`~maglev_env.physics.ems.EMSParams` magnet (force k (i / g)^2, coil, chopper) at the
nominal lateral gap g0 (the arrangement of the Transrapid's guidance magnets on the guideway's
side rails; Lee, Kim and Lee, "Review of maglev train technologies", IEEE Trans. Magn. 42(7),
2006). With the lateral
deviation d = y_rail - y_bogie (the package's lateral gap signal: guideway minus magnet), the
left gap is g0 + d and the right one g0 - d, and the net force on the bogie (+y) is

    F = k (i_L / (g0 + d))^2 - k (i_R / (g0 - d))^2.

Both coils carry a bias current i_b (premagnetisation), and the controller adds a differential
current delta: i_L = i_b + delta, i_R = i_b - delta (the differential driving mode of a pair
of opposed magnets, as in an active magnetic bearing; Schweitzer and Maslen, *Magnetic
Bearings*, Springer 2009). At the centred position the force is exactly linear in delta,
F = (4 k i_b / g0^2) delta, as long as neither coil reaches zero (abs(delta) <= i_b).

Linearised at d = 0, delta = 0 (F_b = k (i_b / g0)^2 each magnet's bias force):
dF = K_i delta - K_g d with K_i = 4 F_b / i_b and K_g = 4 F_b / g0 (the pair's negative
stiffness), and each coil's L0 d(di)/dt = du - R di + k_e dg' with k_e = i_b L0 / g0 gives, for
the differential current, L0 delta' = du_d - R delta + k_e d'. That is the levitation magnet's
linearisation (:class:`~maglev_env.physics.ems.MagnetLinearisation`) with the static load F0
replaced by the pair's 2 F_b at the current i_b, so the same controller and design rules apply
(:func:`~maglev_env.physics.ems.design_for_linearisation`):
delta_ref = P d + D d' + I int(d) dt - K_a a_y (a_y the bogie's lateral acceleration, +y), each
coil's inner current loop u = R i_ref + K_c (i_ref - i).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ..arrays import FloatArray
from .ems import (
    DEFAULT_CURRENT_LOOP_BANDWIDTH_HZ,
    EMSParams,
    GapController,
    MagnetLinearisation,
    Port,
    ReceptanceMatch,
    design_for_linearisation,
    linearisation_at,
    linearised_dynamic_stiffness,
    linearised_receptance_match,
)
from .params import is_number

GUIDANCE_MAGNET = EMSParams(
    turns=400,
    pole_area_m2=0.06,
    resistance_ohm=4.0,
    voltage_limit_v=400.0,
    current_limit_a=45.0,
    nominal_gap_m=0.010,
)
"""One guidance magnet of a UTM-01 bogie (chosen, no public source gives the vehicle's; the
rules in :class:`GuidanceParams`)."""


@dataclass(frozen=True)
class GuidanceParams:
    """One bogie's pair of guidance magnets and their bias current.

    No public source found gives the UTM-01's guidance magnets (an urban EMS vehicle may guide
    by the lateral reluctance force of its levitation magnets instead); the paper models an
    active lateral element, k_h and c_h (Table 2), and these values are sized by the stated
    rules, each a named field.

    Attributes:
        magnet: each magnet of the pair (:class:`~maglev_env.physics.ems.EMSParams`). Default
            :data:`GUIDANCE_MAGNET`: the levitation magnet's winding (400 turns, 4 ohm, 400 V)
            on half its pole area, 0.06 m^2 (one pole, e.g. 1.2 m x 50 mm), at the levitation
            magnets' 10 mm nominal gap; current limit 45 A = 2 i_b, the top of the
            differential range (1.13 T at g0, 0.75 T at 1.5 g0). Chosen, not sourced.
        bias_current_a: i_b, the bias current of both coils (A), in (0, i_max / 2] so that the
            differential range abs(delta) <= i_b fits under the current limit. 22.5 A, by the
            rule that the differential range covers the controller's differential current
            over the envelope's crossings (60-140 km/h, 0-25 m/s of wind), the mean side
            force the integral term holds included: past it the weaker coil is cut off, and
            the pulling magnet alone, at i = i_b + delta_0 + P d and gap g0 + d, has the
            static stiffness (2 k i / g^2) (P g0 - i_b - delta_0) / g, positive only while the
            held force K_i delta_0 is below k_h g0 (7.46 kN, the paper's element's force at a
            deviation of the whole gap), whatever the bias. The held force reaches 8.5 kN per
            element at 25 m/s, and a 15 A bias lost guidance there (ground, 140 km/h, 25 m/s,
            seed 0; docs/ems.md). Bias flux density B_b = mu0 N i_b / (2 g0) = 0.57 T, bias
            force F_b = 15.3 kN per magnet, the pair's linear range 4 F_b = 61.1 kN against
            the linear lateral element's largest force in the task's crossings, 18.0 kN
            (loaded, 140 km/h, 30 m/s of wind on the bridge); the negative stiffness
            K_g = 4 F_b / g0 = 6.1 MN/m is 8.2 k_h.
        integral_time_s: T_I = k_h / k_I, the integral time of the guidance controller (s), in
            (0, 10000]: its integral term makes the loop k_h + c_h s + k_I / s (the paper's
            element plus a static stiffness it does not have), so that the loop holds the mean
            side force of the wind at the centred position instead of deflecting the soft
            lateral element (the 2.30 Hz sway) by it, which the paper's model does (8-18 mm
            at 20-30 m/s, against a 10 mm guidance gap). 60 s, the levitation magnets' value:
            the loop matches Table 2's lateral element within 2 % and 3 degrees from
            1 / (2 pi T_I tan 3 deg) = 0.051 Hz up. Measured on the envelope's crossings
            with the loop started at its own equilibrium (docs/ems.md), 60 s keeps the largest
            lateral deviation at 6.9 mm at 25 m/s (8.6 mm at 30 m/s) against the linear
            model's 17.8 mm (22.7 mm); a faster integral buys little (6.2 mm at 5 s, 5.6 mm at
            2 s), since what is left is the element's own dynamic response, and departs from
            the paper's element up to 0.6 Hz and 1.5 Hz.
    """

    magnet: EMSParams = GUIDANCE_MAGNET
    bias_current_a: float = 22.5
    integral_time_s: float = 60.0

    def __post_init__(self) -> None:
        if not isinstance(self.magnet, EMSParams):
            raise ValueError(f"magnet must be an EMSParams, got {type(self.magnet).__name__}")
        limit = self.magnet.current_limit_a
        value = self.bias_current_a
        ok = is_number(value) and math.isfinite(float(value))
        if not (ok and 0.0 < float(value) <= 0.5 * limit):
            raise ValueError(
                f"bias_current_a must be a finite number in (0, {0.5 * limit:g}] A (half the "
                f"magnet's current_limit_a), got {value!r}"
            )
        t_i = self.integral_time_s
        ok = is_number(t_i) and math.isfinite(float(t_i))
        if not (ok and 0.0 < float(t_i) <= 1.0e4):
            raise ValueError(
                f"integral_time_s must be a finite number in (0, 10000] s, got {t_i!r}"
            )

    @property
    def bias_force_n(self) -> float:
        """F_b = k (i_b / g0)^2, each magnet's force at the bias and the nominal gap (N)."""
        g0 = self.magnet.nominal_gap_m
        return self.magnet.force_constant_n_m2_a2 * (self.bias_current_a / g0) ** 2

    @property
    def linear_range_n(self) -> float:
        """4 F_b, the pair's force at abs(delta) = i_b at the centred position (N): up to it
        the force is linear in delta there."""
        return 4.0 * self.bias_force_n


UTM01_GUIDANCE = GuidanceParams()
"""The default guidance pair of a UTM-01 bogie (values chosen as in :class:`GuidanceParams`)."""


def guidance_force(
    params: GuidanceParams,
    current_left_a: ArrayLike,
    current_right_a: ArrayLike,
    deviation_m: ArrayLike,
) -> FloatArray:
    """The pair's net force on the bogie, +y (N): k (i_L / (g0 + d))^2 - k (i_R / (g0 - d))^2,
    with d = y_rail - y_bogie (m); both gaps must stay positive (abs(d) < g0)."""
    d = np.asarray(deviation_m, dtype=float)
    g0 = params.magnet.nominal_gap_m
    if np.any(np.abs(d) >= g0):
        raise ValueError(f"deviation_m must be within (-{g0:g}, {g0:g}) m (both gaps open)")
    k = params.magnet.force_constant_n_m2_a2
    left = np.asarray(current_left_a, dtype=float) / (g0 + d)
    right = np.asarray(current_right_a, dtype=float) / (g0 - d)
    return k * left**2 - k * right**2  # type: ignore[no-any-return]


def linearise_guidance(params: GuidanceParams) -> MagnetLinearisation:
    """The pair linearised at the centred position and the bias, for the differential current
    (module docstring): the form of a levitation magnet's linearisation with the static force
    2 F_b at the current i_b, so K_i = 4 F_b / i_b, K_g = 4 F_b / g0, k_e = i_b L0 / g0."""
    magnet = params.magnet
    return linearisation_at(
        magnet, 2.0 * params.bias_force_n, params.bias_current_a, magnet.nominal_gap_m
    )


def design_guidance_controller(
    params: GuidanceParams,
    stiffness_n_m: float,
    damping_n_s_m: float,
    current_loop_bandwidth_hz: float = DEFAULT_CURRENT_LOOP_BANDWIDTH_HZ,
    integral_time_s: float | None = None,
) -> GapController:
    """The guidance pair's gap controller, whose linearised loop is k_h + c_h s (the rules of
    :func:`~maglev_env.physics.ems.design_gap_controller` on :func:`linearise_guidance`): P,
    D, K_a and I act on the lateral deviation d and give the differential current; its
    ``static_current_a`` is the bias i_b.

    Args:
        params: the pair.
        stiffness_n_m, damping_n_s_m: k_h (N/m) and c_h (N s/m), e.g. ``VehicleParams().k_h``
            and its damping (Table 2's lateral primary element).
        current_loop_bandwidth_hz: the inner current loop's bandwidth (Hz), 400 Hz as the
            levitation magnets'.
        integral_time_s: T_I = k_h / k_I (s); None: ``params.integral_time_s``.
    """
    return design_for_linearisation(
        linearise_guidance(params),
        stiffness_n_m,
        damping_n_s_m,
        current_loop_bandwidth_hz,
        params.integral_time_s if integral_time_s is None else integral_time_s,
    )


def single_magnet_stiffness(
    params: GuidanceParams, controller: GapController, held_force_n: float, deviation_m: float
) -> float:
    """The static stiffness of a pair whose weaker coil is cut off (N/m): the pulling magnet
    alone, its current the controller's static reference i = i_b + delta_0 + P d (delta_0 =
    F_held / K_i from the integral term) at the gap g = g0 + d, F = k (i / g)^2, so that
    dF/dd = (2 k i / g^2) (P - i / g) = (2 k i / g^2) (P g0 - i_b - delta_0) / g: of the sign
    of k_h g0 - F_held (P g0 - i_b = k_h g0 / K_i by the design rules), whatever d and the
    bias."""
    magnet = params.magnet
    k, g0 = magnet.force_constant_n_m2_a2, magnet.nominal_gap_m
    delta0 = held_force_n / linearise_guidance(params).current_gain_n_a
    current = params.bias_current_a + delta0 + controller.gap_gain_a_m * deviation_m
    gap = g0 + deviation_m
    return 2.0 * k * current / gap**2 * (controller.gap_gain_a_m - current / gap)


def integral_match_frequency_hz(integral_time_s: float, phase_tolerance_deg: float = 3.0) -> float:
    """The frequency above which the integral term's phase lag of the loop behind the paper's
    element stays within ``phase_tolerance_deg`` (Hz): K / K_ref = 1 + 1 / (j omega T_I) to
    first order in c_h / k_h and tau' (docs/ems.md), whose phase is
    atan(1 / (omega T_I)), so f = 1 / (2 pi T_I tan(tolerance)). Its magnitude,
    sqrt(1 + 1 / (omega T_I)^2), departs by less than 0.2 % there."""
    return 1.0 / (2.0 * math.pi * integral_time_s * math.tan(math.radians(phase_tolerance_deg)))


def guidance_dynamic_stiffness(
    params: GuidanceParams,
    controller: GapController,
    frequency_hz: ArrayLike,
    port: Port = "bogie",
) -> FloatArray:
    """The pair's linearised closed loop, lateral force per lateral deviation (N/m, complex):
    ``port="bogie"`` for the bogie's motion over a fixed rail (the accelerometer sees it),
    ``"rail"`` for the rail's under a bogie held still (only the gap sensor does)."""
    return linearised_dynamic_stiffness(linearise_guidance(params), controller, frequency_hz, port)


def guidance_receptance_match(
    params: GuidanceParams,
    controller: GapController,
    stiffness_n_m: float,
    damping_n_s_m: float,
    frequency_hz: ArrayLike | None = None,
    port: Port = "bogie",
) -> ReceptanceMatch:
    """The pair's linearised loop against k_h + j omega c_h (default band 0.1-20 Hz)."""
    lin = linearise_guidance(params)
    return linearised_receptance_match(
        lin, controller, stiffness_n_m, damping_n_s_m, frequency_hz, port
    )

"""The guidance (lateral) magnet pair of :mod:`maglev_env.physics.guidance` against closed
forms: the force and its linearisation, the differential pair's linearity at the centre, the
open-loop instability, and the designed loop against the paper's lateral element k_h + c_h s
over 0.1-20 Hz (the tolerance of the levitation magnets, docs/ems.md), and above the integral
term's corner for faster integral times."""

from __future__ import annotations

import math

import numpy as np
import pytest

from maglev_env.physics.ems import MU0_H_M, EMSParams, GapController
from maglev_env.physics.guidance import (
    UTM01_GUIDANCE,
    GuidanceParams,
    design_guidance_controller,
    guidance_dynamic_stiffness,
    guidance_force,
    guidance_receptance_match,
    integral_match_frequency_hz,
    linearise_guidance,
    single_magnet_stiffness,
)
from maglev_env.physics.params import VehicleParams

P = UTM01_GUIDANCE
VEHICLE = VehicleParams()
K_H, C_H = VEHICLE.k_h, float(VEHICLE.primary_lateral_damping_n_s_m)
BAND = np.geomspace(0.1, 20.0, 400)
MAGNITUDE_TOL, PHASE_TOL_DEG = 0.02, 3.0  # as the levitation magnets' (docs/ems.md)


def test_table2_lateral_element() -> None:
    # The element the design must reproduce (params.VehicleParams: the 2.30 Hz sway).
    k_h, c_h = VEHICLE.k_h, VEHICLE.primary_lateral_damping_n_s_m
    assert k_h == pytest.approx(7.45e5, rel=2e-3)
    assert c_h == pytest.approx(k_h * 61220.0 / 2.0e6)


def test_bias_force_and_force_closed_forms() -> None:
    g0, i_b = P.magnet.nominal_gap_m, P.bias_current_a
    k = MU0_H_M * 400**2 * 0.06 / 4.0
    assert P.bias_force_n == pytest.approx(k * (i_b / g0) ** 2, rel=1e-12)
    # Centred, equal currents: no force; one side alone: its magnet's k (i / g)^2.
    assert float(guidance_force(P, i_b, i_b, 0.0)) == 0.0
    assert float(guidance_force(P, 20.0, 0.0, 0.002)) == pytest.approx(k * (20.0 / 0.012) ** 2)
    assert float(guidance_force(P, 0.0, 20.0, 0.002)) == pytest.approx(-k * (20.0 / 0.008) ** 2)
    # Odd in (d, delta): the mirror image pushes the other way.
    d, delta = 0.0013, 2.7
    f = guidance_force(P, i_b + delta, i_b - delta, d)
    assert float(guidance_force(P, i_b - delta, i_b + delta, -d)) == pytest.approx(-float(f))
    with pytest.raises(ValueError, match="deviation_m"):
        guidance_force(P, i_b, i_b, g0)


def test_the_differential_pair_is_linear_in_the_current_at_the_centre() -> None:
    # F = k ((i_b + delta)^2 - (i_b - delta)^2) / g0^2 = (4 k i_b / g0^2) delta exactly, up to
    # abs(delta) = i_b, where one coil reaches zero.
    lin = linearise_guidance(P)
    delta = np.linspace(-P.bias_current_a, P.bias_current_a, 41)
    force = guidance_force(P, P.bias_current_a + delta, P.bias_current_a - delta, 0.0)
    np.testing.assert_allclose(force, lin.current_gain_n_a * delta, rtol=1e-12, atol=1e-9)
    assert lin.current_gain_n_a * P.bias_current_a == pytest.approx(P.linear_range_n)


def test_linearisation_equals_the_nonlinear_force_derivatives() -> None:
    lin = linearise_guidance(P)
    i_b, g0 = P.bias_current_a, P.magnet.nominal_gap_m
    h_i, h_d = 1e-4, 1e-8
    dfd_delta = (
        guidance_force(P, i_b + h_i, i_b - h_i, 0.0) - guidance_force(P, i_b - h_i, i_b + h_i, 0.0)
    ) / (2 * h_i)
    dfd_d = (guidance_force(P, i_b, i_b, h_d) - guidance_force(P, i_b, i_b, -h_d)) / (2 * h_d)
    assert float(dfd_delta) == pytest.approx(lin.current_gain_n_a, rel=1e-9)
    assert float(-dfd_d) == pytest.approx(lin.gap_stiffness_n_m, rel=1e-6)
    assert lin.gap_stiffness_n_m == pytest.approx(4.0 * P.bias_force_n / g0)
    # The motional e.m.f. gain equals the current gain (lossless apart from R), as a single
    # magnet's: k_e = i_b L0 / g0 = K_i / 2 per coil, and the differential current sees the
    # difference of the two coils' e.m.f.s over 2, i.e. k_e again.
    assert lin.emf_gain_v_s_m == pytest.approx(i_b * lin.inductance_h / g0)
    assert lin.current_gain_n_a * lin.emf_gain_v_s_m == pytest.approx(
        lin.inductance_h * lin.gap_stiffness_n_m
    )


def test_the_pair_alone_is_unstable_with_the_closed_form_pole() -> None:
    # A rigid mass between the two magnets at fixed currents: m y'' = -F(d = -y) linearised,
    # m y'' = K_g y, poles +-sqrt(K_g / m); the nonlinear force's growth agrees.
    lin = linearise_guidance(P)
    m = VEHICLE.bogie_mass_kg
    pole = math.sqrt(lin.gap_stiffness_n_m / m)
    y, v, dt = 1e-7, 0.0, 1e-5
    for _ in range(int(0.1 / dt)):  # 0.1 s, the excursion stays under 1 % of g0
        acc = float(guidance_force(P, P.bias_current_a, P.bias_current_a, -y)) / m
        v += acc * dt
        y += v * dt
    assert y == pytest.approx(1e-7 * math.cosh(pole * 0.1), rel=2e-3)
    assert pole == pytest.approx(62.8, abs=0.1)  # 1/s


@pytest.mark.parametrize("port", ["bogie", "rail"])
def test_designed_loop_reproduces_the_lateral_element(port: str) -> None:
    controller = design_guidance_controller(P, K_H, C_H)
    assert controller.static_current_a == P.bias_current_a
    match = guidance_receptance_match(P, controller, K_H, C_H, BAND, port=port)  # type: ignore[arg-type]
    assert match.worst_magnitude < MAGNITUDE_TOL
    assert match.worst_phase_deg < PHASE_TOL_DEG


def test_dynamic_stiffness_is_the_closed_form_of_the_gains() -> None:
    # K_b(s) = K_i (P + (D + k_e / R') s + K_a s^2 + I / s) / (1 + s tau') - K_g from the
    # controller's gains (not from the design rules).
    c = design_guidance_controller(P, K_H, C_H)
    lin = linearise_guidance(P)
    r_loop = P.magnet.resistance_ohm + c.current_loop_gain_v_a
    tau = lin.inductance_h / r_loop
    s = 2j * math.pi * BAND
    gains = (
        c.gap_gain_a_m
        + (c.rate_gain_a_s_m + lin.emf_gain_v_s_m / r_loop) * s
        + c.acceleration_gain_a_s2_m * s**2
        + c.integral_gain_a_m_s / s
    )
    expected = lin.current_gain_n_a * gains / (1.0 + s * tau) - lin.gap_stiffness_n_m
    np.testing.assert_allclose(guidance_dynamic_stiffness(P, c, BAND), expected, rtol=1e-10)


def test_the_match_fails_with_a_slow_inner_loop_and_no_acceleration_feedback() -> None:
    # The tolerance is not met by any loop, so the checks above can fail. With a slow inner
    # loop (20 Hz) the acceleration feedback still cancels its lag in the bogie port, but the
    # rail port, which the accelerometer does not see, loses the damping; without that
    # feedback the bogie port does too.
    slow = design_guidance_controller(P, K_H, C_H, current_loop_bandwidth_hz=20.0)
    bogie = guidance_receptance_match(P, slow, K_H, C_H, BAND, port="bogie")
    assert bogie.worst_magnitude < MAGNITUDE_TOL and bogie.worst_phase_deg < PHASE_TOL_DEG
    rail = guidance_receptance_match(P, slow, K_H, C_H, BAND, port="rail")
    assert rail.worst_magnitude > MAGNITUDE_TOL or rail.worst_phase_deg > PHASE_TOL_DEG
    no_acc = GapController(
        static_current_a=slow.static_current_a,
        gap_gain_a_m=slow.gap_gain_a_m,
        rate_gain_a_s_m=slow.rate_gain_a_s_m,
        acceleration_gain_a_s2_m=0.0,
        integral_gain_a_m_s=slow.integral_gain_a_m_s,
        current_loop_gain_v_a=slow.current_loop_gain_v_a,
        nominal_gap_m=slow.nominal_gap_m,
    )
    bogie = guidance_receptance_match(P, no_acc, K_H, C_H, BAND, port="bogie")
    assert bogie.worst_magnitude > MAGNITUDE_TOL or bogie.worst_phase_deg > PHASE_TOL_DEG


def test_closed_loop_with_a_bogie_is_stable() -> None:
    # m s^2 + K_b(s) = 0 times s (1 + s tau'), from the gains:
    # (m s^2 - K_g) s (1 + s tau') + K_i (P s + (D + k_e / R') s^2 + K_a s^3 + I) = 0.
    c = design_guidance_controller(P, K_H, C_H)
    lin = linearise_guidance(P)
    r_loop = P.magnet.resistance_ohm + c.current_loop_gain_v_a
    tau = lin.inductance_h / r_loop
    k_i, k_g = lin.current_gain_n_a, lin.gap_stiffness_n_m
    m = VEHICLE.bogie_mass_kg
    poly = np.polymul(np.polymul([m, 0.0, -k_g], [1.0, 0.0]), [tau, 1.0])
    control = k_i * np.array(
        [
            c.acceleration_gain_a_s2_m,
            c.rate_gain_a_s_m + lin.emf_gain_v_s_m / r_loop,
            c.gap_gain_a_m,
            c.integral_gain_a_m_s,
        ]
    )
    roots = np.roots(np.polyadd(poly, control))
    assert (roots.real < 0.0).all()
    # The element's own mode m s^2 + c_h s + k_h = 0 is among them.
    mode = np.roots([m, C_H, K_H])
    for r in mode:
        assert np.min(np.abs(roots - r)) < 1e-3 * abs(r)


def test_bias_current_is_checked() -> None:
    for bad in (0.0, -1.0, 22.5001, float("nan"), True, "15"):
        with pytest.raises(ValueError, match="bias_current_a"):
            GuidanceParams(bias_current_a=bad)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="magnet"):
        GuidanceParams(magnet=None)  # type: ignore[arg-type]
    assert GuidanceParams(EMSParams(current_limit_a=60.0), 30.0).bias_current_a == 30.0


def test_integral_time_is_checked_and_reaches_the_controller() -> None:
    assert P.integral_time_s == 60.0
    for bad in (0.0, -5.0, 1.0e4 + 1.0, float("inf"), float("nan"), True, "60"):
        with pytest.raises(ValueError, match="integral_time_s"):
            GuidanceParams(integral_time_s=bad)  # type: ignore[arg-type]
    # k_I = K_i I = k_h / T_I (the design rule), from the pair's own integral time unless the
    # call names another.
    lin = linearise_guidance(P)
    fast = GuidanceParams(integral_time_s=5.0)
    c = design_guidance_controller(fast, K_H, C_H)
    assert lin.current_gain_n_a * c.integral_gain_a_m_s == pytest.approx(K_H / 5.0, rel=1e-12)
    named = design_guidance_controller(fast, K_H, C_H, integral_time_s=60.0)
    default = design_guidance_controller(P, K_H, C_H)
    assert named.integral_gain_a_m_s == default.integral_gain_a_m_s
    # Only the integral gain depends on T_I.
    assert (c.gap_gain_a_m, c.rate_gain_a_s_m, c.acceleration_gain_a_s2_m) == (
        default.gap_gain_a_m,
        default.rate_gain_a_s_m,
        default.acceleration_gain_a_s2_m,
    )


def test_integral_match_frequency_closed_form() -> None:
    # atan(1 / (omega T_I)) = 3 degrees at omega T_I = 1 / tan(3 deg) = 19.08.
    f = integral_match_frequency_hz(60.0)
    assert 2.0 * math.pi * f * 60.0 == pytest.approx(1.0 / math.tan(math.radians(3.0)))
    assert f == pytest.approx(0.0506, abs=1e-4)
    assert integral_match_frequency_hz(5.0) == pytest.approx(12.0 * f)


@pytest.mark.parametrize("integral_time_s", [60.0, 10.0, 5.0])
@pytest.mark.parametrize("port", ["bogie", "rail"])
def test_the_match_holds_above_the_integral_corner_and_fails_below(
    integral_time_s: float, port: str
) -> None:
    # The integral term departs from the paper's element below 1 / (2 pi T_I tan 3 deg): the
    # tolerance holds from just above it to 20 Hz and fails a tenth below it, so the integral time
    # sets the lowest frequency of the match (docs/ems.md). 2 % above it for the terms of
    # first order in c_h / k_h and tau' the closed form leaves out.
    params = GuidanceParams(integral_time_s=integral_time_s)
    c = design_guidance_controller(params, K_H, C_H)
    f_i = integral_match_frequency_hz(integral_time_s)
    above = guidance_receptance_match(
        params,
        c,
        K_H,
        C_H,
        np.geomspace(1.02 * f_i, 20.0, 400),
        port=port,  # type: ignore[arg-type]
    )
    assert above.worst_magnitude < MAGNITUDE_TOL
    assert above.worst_phase_deg < PHASE_TOL_DEG
    below = guidance_receptance_match(
        params,
        c,
        K_H,
        C_H,
        np.array([0.9 * f_i]),
        port=port,  # type: ignore[arg-type]
    )
    assert below.worst_phase_deg > PHASE_TOL_DEG
    # The lag is the integral term's: the closed form 1 + 1 / (s T_I (1 + s c_h / k_h)) of
    # K / K_ref (the inner loop's tau' aside) at that frequency, within 0.05 degrees.
    s = 2j * math.pi * 0.9 * f_i
    ratio = 1.0 + 1.0 / (s * integral_time_s * (1.0 + s * C_H / K_H))
    assert below.phase_error_deg[0] == pytest.approx(math.degrees(np.angle(ratio)), abs=0.05)


@pytest.mark.parametrize("bias_current_a", [15.0, 22.5])
def test_the_pulling_magnet_alone_loses_its_stiffness_above_k_h_g0(bias_current_a: float) -> None:
    # With the weaker coil cut off, the pulling magnet alone at i = i_b + delta_0 + P d and gap
    # g0 + d: dF/dd from the nonlinear force (central difference) against the closed form,
    # positive below a held force of k_h g0 and negative above it, at any deviation and bias.
    params = GuidanceParams(bias_current_a=bias_current_a)
    c = design_guidance_controller(params, K_H, C_H)
    k_i = linearise_guidance(params).current_gain_n_a
    g0 = params.magnet.nominal_gap_m
    assert c.gap_gain_a_m * g0 - bias_current_a == pytest.approx(K_H * g0 / k_i, rel=1e-12)
    h = 1e-7
    for held in (0.9 * K_H * g0, 1.1 * K_H * g0):
        delta0 = held / k_i
        for d in (0.002, 0.005):

            def force(dev: float, delta0: float = delta0) -> float:
                current = bias_current_a + delta0 + c.gap_gain_a_m * dev
                return float(guidance_force(params, current, 0.0, dev))

            numeric = (force(d + h) - force(d - h)) / (2 * h)
            closed = single_magnet_stiffness(params, c, held, d)
            assert closed == pytest.approx(numeric, rel=1e-5)
            assert (closed > 0.0) == (held < K_H * g0)

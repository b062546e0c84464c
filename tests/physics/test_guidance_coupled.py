"""The guidance magnet pairs in the coupled simulation (``EMSSuspensionParams(guidance_magnets=
True)``, the numpy path).

References: the two coils' and the pair controller's own equations (:mod:`maglev_env.physics.
ems`, :mod:`maglev_env.physics.guidance`) under a prescribed lateral deviation, by scipy; the
static equilibrium of the vehicle's rigid lateral translation (the held forces balance the side
force); the paper's linear element, which the pair's loop matches above 0.051 Hz.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
import scipy.integrate

from maglev_env.physics.ems import chopper_voltage, coil_current_rate
from maglev_env.physics.engine import CrossingEngine, kernel_available
from maglev_env.physics.guidance import (
    UTM01_GUIDANCE,
    design_guidance_controller,
    guidance_force,
    linearise_guidance,
)
from maglev_env.physics.levitation import MAGNET_ROWS, EMSSuspensionParams, MagnetBank
from maglev_env.physics.params import UTM01
from maglev_env.physics.simulate import Crossing, Scenario, SimulationConfig
from tests.routes import SHORT

GUIDED = SimulationConfig(suspension="ems", ems=EMSSuspensionParams(guidance_magnets=True))
K_H, C_H = UTM01.k_h, float(UTM01.primary_lateral_damping_n_s_m)
MAGNET = UTM01_GUIDANCE.magnet
G0 = MAGNET.nominal_gap_m


def test_guidance_options_are_checked() -> None:
    with pytest.raises(ValueError, match="guidance_magnets"):
        EMSSuspensionParams(guidance_magnets=1)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="guidance must be a GuidanceParams"):
        EMSSuspensionParams(guidance=None)  # type: ignore[arg-type]
    assert EMSSuspensionParams().guidance_magnets is False  # the paper's lateral element


def _prescribed_deviation(t: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
    """A lateral deviation of 2 mm at 2 Hz plus 0.5 mm at 13 Hz (m) and its rate (m/s)."""
    w1, w2 = 2 * math.pi * 2.0, 2 * math.pi * 13.0
    t = np.asarray(t, dtype=float)
    return 2e-3 * np.sin(w1 * t) + 5e-4 * np.sin(w2 * t), 2e-3 * w1 * np.cos(w1 * t) + (
        5e-4 * w2 * np.cos(w2 * t)
    )


def test_pair_follows_its_coils_and_controller_ode() -> None:
    # One pair holding a side force of 5 kN under a prescribed lateral deviation (a bogie held
    # by the test): the bank's two columns against scipy on each coil's
    # di/dt = (u - R i) / L(g) + i g' / g at its own gap (g0 + d, g0 - d), the pair's
    # controller delta_ref = P d + D d' + I int(d) dt giving i_b + delta_ref and
    # i_b - delta_ref, each through its inner loop and chopper.
    controller = design_guidance_controller(UTM01_GUIDANCE, K_H, C_H)
    held = 5000.0
    dt, steps = 0.002, 250
    bank = MagnetBank(EMSSuspensionParams(), 1, 0, dt, n_guidance=1)
    zero = np.zeros(1)
    _, rate0 = _prescribed_deviation(0.0)
    bank.reset_guidance(
        0, np.array([K_H]), np.array([C_H]), np.array([held]), zero, rate0[None], zero
    )
    # At the centre the pair's force is linear in delta (4 k i_b / g0^2 = K_i): the currents
    # are i_b +- (held + c_h d') / K_i, the remainder the held force.
    k_i = linearise_guidance(UTM01_GUIDANCE).current_gain_n_a
    delta0 = (held + C_H * float(rate0)) / k_i
    i_b = UTM01_GUIDANCE.bias_current_a
    np.testing.assert_allclose(bank.guidance_current[0], [i_b + delta0, i_b - delta0], rtol=1e-12)
    assert bank.lateral_remainder[0, 0] == pytest.approx(held, rel=1e-9)
    q0 = bank.table[MAGNET_ROWS.index("integral"), 0, 0]
    reference = controller.current_reference(G0, rate0, 0.0, q0)
    assert float(reference) == pytest.approx(i_b + delta0, rel=1e-12)

    currents, forces = [], []
    for k in range(1, steps + 1):
        d, rate = _prescribed_deviation(k * dt)
        gap = np.array([[d, -d]])
        gap_rate = np.array([[rate, -rate]])
        bank.advance(gap, gap_rate, np.zeros((1, 2)), np.zeros((1, 2)))
        currents.append(bank.guidance_current[0].copy())
        forces.append(bank.lateral_remainder[0, 0] + K_H * d + C_H * rate)

    def rhs(t: float, x: np.ndarray) -> np.ndarray:
        d, rate = _prescribed_deviation(t)
        i_l, i_r, q = x
        delta_ref = float(controller.current_reference(G0 + d, rate, 0.0, q)) - i_b
        out = []
        for i, ref, gap, gap_rate in (
            (i_l, i_b + delta_ref, G0 + d, rate),
            (i_r, i_b - delta_ref, G0 - d, -rate),
        ):
            u = chopper_voltage(
                MAGNET, controller.voltage_command(MAGNET, ref, i), i, gap, gap_rate
            )
            out.append(float(coil_current_rate(MAGNET, u, i, gap, gap_rate)))
        return np.array([*out, float(d)])

    t = dt * np.arange(1, steps + 1)
    start = [i_b + delta0, i_b - delta0, q0]
    sol = scipy.integrate.solve_ivp(
        rhs, (0.0, t[-1]), start, t_eval=t, rtol=1e-10, atol=1e-12, method="Radau"
    )
    assert sol.success
    got = np.asarray(currents)
    swing = np.ptp(sol.y[0])
    assert swing > 5.0  # amperes: the test exercises the loop
    np.testing.assert_allclose(got, sol.y[:2].T, atol=5e-3 * swing)
    # The pair's force from the bank (the remainder beside the linear element) is the
    # nonlinear force of guidance.guidance_force at the reference's currents.
    d_t, _ = _prescribed_deviation(t)
    expected = guidance_force(UTM01_GUIDANCE, sol.y[0], sol.y[1], d_t)
    np.testing.assert_allclose(forces, expected, atol=1e-2 * np.ptp(expected))
    assert np.ptp(expected) > 2000.0  # N


def _rigid_lateral_translation(engine: CrossingEngine) -> np.ndarray:
    """The vehicle DOFs of a rigid translation by 1 m along +y: every lateral magnet row of E
    moves by 1, every vertical one by 0 (E is the map from the vehicle DOFs)."""
    e = engine.system.E
    nc = engine.n_contacts
    target = np.concatenate([np.zeros(nc), np.ones(nc)])
    r, *_ = np.linalg.lstsq(e, target, rcond=None)
    np.testing.assert_allclose(e @ r, target, atol=1e-12)  # a rigid translation exists
    return r


@pytest.mark.parametrize("on_bridge", [False, True])
def test_reset_holds_the_mean_side_force_at_the_centre(on_bridge: bool) -> None:
    # The pair's integral term gives the loop a static stiffness: the crossing starts with every
    # lateral deviation zero and the pairs' held forces balancing the side force on the
    # vehicle (the rigid lateral translation's equation of equilibrium: sum of the primary
    # lateral forces = minus the generalised wind force along it).
    engine = CrossingEngine(GUIDED, on_bridge=on_bridge)
    assert engine.guidance
    engine.reset_member(0, 100.0, 20.0, 0.0, np.random.default_rng(0))
    nc = engine.n_contacts
    inp = engine.last_reset_inputs
    assert inp is not None
    gap, _ = engine.gap_signals(inp)
    assert np.abs(gap[0, nc:]).max() < 1e-12
    magnets = engine.magnets
    assert magnets is not None
    held = magnets.lateral_remainder[0]
    side = float(inp["f_vehicle"][0] @ _rigid_lateral_translation(engine))
    assert abs(side) > 1.0e4  # N: 20 m/s of wind on the vehicle
    assert held.sum() == pytest.approx(-side, rel=1e-9)
    # Currents i_b +- h / K_i (the pair exactly linear at the centre).
    k_i = linearise_guidance(UTM01_GUIDANCE).current_gain_n_a
    i_b = UTM01_GUIDANCE.bias_current_a
    current = magnets.guidance_current[0]
    np.testing.assert_allclose(current[:nc], i_b + held / k_i, rtol=1e-9)
    np.testing.assert_allclose(current[nc:], i_b - held / k_i, rtol=1e-9)


def test_the_linear_suspension_and_the_levitation_magnets_alone_keep_the_lateral_element() -> None:
    # Without guidance_magnets the lateral rows carry no remainder and the table has only the
    # vertical magnets; the linear element deflects under the side force as the paper's.
    engine = CrossingEngine(SimulationConfig(suspension="ems"), on_bridge=False)
    engine.reset_member(0, 100.0, 20.0, 0.0, np.random.default_rng(0))
    assert engine.magnets is not None and engine.magnets.table.shape[2] == engine.n_contacts
    inp = engine.last_reset_inputs
    assert inp is not None
    gap, _ = engine.gap_signals(inp)
    assert np.abs(gap[0, engine.n_contacts :]).max() > 1e-3  # m: 5.9 mm on 20 m/s


def test_the_compiled_step_takes_the_guidance_magnets() -> None:
    # The compiled step carries the pairs (tests/physics/test_kernel_guidance.py compares it
    # with this numpy path, the task's compiled step too).
    engine = CrossingEngine(GUIDED, on_bridge=False)
    assert engine.use_kernel == kernel_available()


def _crossing(
    config: SimulationConfig, guided: bool, case: str = "ground-wind", speed: float = 100.0
) -> tuple[np.ndarray, dict]:
    """A crossing in 20 m/s of wind, seed 0, empty, with the paper's lateral element or the
    guidance pairs (numpy path): the lateral deviations (steps, nc) and the summary."""
    cfg = replace(config, suspension="ems", ems=replace(GUIDED.ems, guidance_magnets=guided))
    crossing = Crossing(Scenario(case, speed, 20.0, 0), cfg)
    crossing.engine.use_kernel = False
    result = crossing.run()
    nc = crossing.engine.n_contacts
    magnet_y = result.q_vehicle @ crossing.engine.system.E[nc:].T
    return result.y_guideway - magnet_y, result.summary()


def _check_held_mean_and_dynamics(
    linear: tuple[np.ndarray, dict], guided: tuple[np.ndarray, dict], rel_dyn: float, rel_wd: float
) -> None:
    (lat_lin, s_lin), (lat_gui, s_gui) = linear, guided
    mean_lin = np.abs(lat_lin.mean(axis=0)).max()
    assert mean_lin > 4e-3  # m: the paper's element under the mean side force
    assert np.abs(lat_gui.mean(axis=0)).max() < 0.25 * mean_lin
    assert np.abs(lat_gui).max() < 0.5 * np.abs(lat_lin).max()
    dyn_lin = np.abs(lat_lin - lat_lin.mean(axis=0)).max()
    dyn_gui = np.abs(lat_gui - lat_gui.mean(axis=0)).max()
    assert dyn_gui == pytest.approx(dyn_lin, rel=rel_dyn)
    assert s_gui["cabin_lateral_awd"] == pytest.approx(s_lin["cabin_lateral_awd"], rel=rel_wd)
    # The vertical magnets ride the same crossing: Wk within 1 %.
    assert s_gui["cabin_vertical_awk"] == pytest.approx(s_lin["cabin_vertical_awk"], rel=0.01)


def test_guidance_pairs_hold_the_mean_on_a_short_route() -> None:
    # 60 m of windy ground (2.2 s): the paper's element deflects by the mean side force from
    # the start, the pairs hold it at the centre; the dynamics above 0.051 Hz are the
    # element's (test_guidance.py), the lateral Wd within 5 %.
    _check_held_mean_and_dynamics(
        _crossing(SHORT, False), _crossing(SHORT, True), rel_dyn=0.3, rel_wd=0.05
    )


@pytest.mark.slow
def test_guidance_pairs_hold_the_mean_and_keep_the_elements_dynamics() -> None:
    # ground-wind:100:20 over the whole route (docs/ems.md: Wd -0.7 %, the largest deviation
    # 10.4 mm to 2.8 mm, the deviation about the mean 2.45 mm and 2.03 mm).
    _check_held_mean_and_dynamics(
        _crossing(SimulationConfig(), False), _crossing(SimulationConfig(), True), 0.25, 0.02
    )

"""The modal bridge (maglev_env.physics.bridge) and the physics built on it, against closed forms.

- moving constant force (Fryba, *Vibration of solids and structures under moving loads*, 1972):
  the package's Newmark integrator on a simply supported beam (``beam.py``) against the
  closed-form series;
- sprung mass on a beam (Biggs 1964; Yang and Yau 1997) through CoupledSystem, against an
  independent solve_ivp solution and the published figures;
- the paper's suspension bridge (Kwon et al. 2008, Table 1) and the nodal load projection.

The bridge files and their loader: ``test_bridge_files.py``; the aerodynamics: ``test_aero.py``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from maglev_env.physics import bridge as bridge_module
from maglev_env.physics.bridge import ModalBridge, paper_bridge
from maglev_env.physics.coupled import CoupledSystem
from maglev_env.physics.newmark import NewmarkCoefficients, NewmarkIntegrator
from maglev_env.physics.params import PaperBridgeParams
from maglev_env.physics.vehicle import sprung_mass_model
from tests.physics.beam import (
    EI_N_M2,
    GRAVITY_M_S2,
    MU_KG_M,
    SPAN_M,
    FloatArray,
    load_beam,
)

# --- 1. moving constant force (Fryba) --------------------------------------------------------

FRYBA_DAF = {0.05: 1.048, 0.10: 1.097, 0.15: 1.170, 0.30: 1.411, 0.50: 1.705}
"""Published midspan DAF of an undamped simply supported beam under a moving constant force."""

FRYBA_MODES = 10


def fryba_midspan(alpha: float, tau: FloatArray, n_terms: int) -> FloatArray:
    """Downward midspan deflection over the static P L^3 / (48 EI) at tau = c t / L in [0, 1].

    w = (2 P L^3 / (pi^4 EI)) sum_j [sin(j W t) - (alpha/j) sin(w_j t)] sin(j pi/2)
    / (j^2 (j^2 - alpha^2)) with W t = pi tau and w_j t = j^2 pi tau / alpha.
    """
    j = np.arange(1, n_terms + 1)[:, None]
    terms = (
        (np.sin(j * np.pi * tau) - (alpha / j) * np.sin(j**2 * np.pi * tau / alpha))
        * np.sin(j * np.pi / 2.0)
        / (j**2 * (j**2 - alpha**2))
    )
    return 96.0 / np.pi**4 * terms.sum(axis=0)


def fryba_exit_amplitudes(alpha: float, n_terms: int) -> FloatArray:
    """Free-vibration amplitude of each term at midspan after the force leaves (static units)."""
    j = np.arange(1, n_terms + 1)
    coef = 96.0 / np.pi**4 * np.abs(np.sin(j * np.pi / 2.0)) / (j**2 * (j**2 - alpha**2))
    w_tau = j**2 * np.pi / alpha  # w_j in units of c / L
    q = coef * (np.sin(j * np.pi) - (alpha / j) * np.sin(w_tau))
    dq = coef * (j * np.pi * np.cos(j * np.pi) - (alpha / j) * w_tau * np.cos(w_tau))
    return np.hypot(q, dq / w_tau)


@pytest.mark.parametrize("alpha", sorted(FRYBA_DAF))
def test_closed_form_reproduces_published_daf(alpha: float) -> None:
    # The series is the reference for the Newmark run below, so check it first. 401 terms and
    # 40001 instants: truncation < 1e-8 and peak sampling < 1e-5 of static.
    tau = np.linspace(0.0, 1.0, 40001)
    during = fryba_midspan(alpha, tau, 401).max()
    # After exit the deflection cannot exceed the sum of the free amplitudes; here that bound is
    # below the maximum during the crossing, so the DAF is the crossing maximum.
    assert fryba_exit_amplitudes(alpha, 401).sum() < during
    # Published to 3 decimals. The series gives 1.0482, 1.0965, 1.1703, 1.4105, 1.7054: 1.097
    # and 1.411 are 5.5e-4 and 5.1e-4 above it, just beyond rounding, hence 1e-3.
    assert during == pytest.approx(FRYBA_DAF[alpha], abs=1e-3)


@pytest.fixture(scope="module")
def fryba_beam(tmp_path_factory: pytest.TempPathFactory) -> ModalBridge:
    path = tmp_path_factory.mktemp("fryba")
    return load_beam(path, "json", FRYBA_MODES, normalised=True, n_samples=201)


@pytest.mark.parametrize("alpha", sorted(FRYBA_DAF))
def test_newmark_moving_force_matches_fryba(fryba_beam: ModalBridge, alpha: float) -> None:
    bridge = fryba_beam
    force_n = 1.0e5
    static = force_n * SPAN_M**3 / (48.0 * EI_N_M2)
    f1 = float(bridge.frequencies_hz[0])
    speed = 2.0 * f1 * SPAN_M * alpha
    # T1 / 1200 makes the crossing (1 / (2 alpha) periods) a whole number of steps.
    dt = 1.0 / (1200.0 * f1)
    n_cross = round(SPAN_M / (speed * dt))
    n_steps = n_cross + 1200  # then one period of free vibration of mode 1
    n = bridge.n_modes
    omega = bridge.omega
    integrator = NewmarkIntegrator(
        np.eye(n), np.zeros((n, n)), np.diag(omega**2), NewmarkCoefficients(dt)
    )

    def load(t: float) -> FloatArray:
        # z is up and P pushes down; shapes_at is zero once the force is off the deck.
        return -force_n * bridge.shapes_at(speed * t)[0]

    t, q, _, _ = integrator.run(np.zeros(n), np.zeros(n), load, n_steps)
    down = -(q @ bridge.shapes_at(0.5 * SPAN_M)[0]) / static

    # While the force is on the beam: the series with the same 10 terms is the exact solution of
    # the modal equations. Newmark period elongation (w_j dt)^2 / 12 shifts the phase of the free
    # terms (amplitude A_j at midspan) by w_j t (w_j dt)^2 / 12, at most 2 A_j; shape resampling
    # and interpolation add < 1e-5 of static.
    on = slice(0, n_cross + 1)
    series = fryba_midspan(alpha, t[on] * speed / SPAN_M, FRYBA_MODES)
    j = np.arange(1, n + 1)
    free = (
        96.0 / np.pi**4 * (alpha / j) / (j**2 * (j**2 - alpha**2)) * np.abs(np.sin(j * np.pi / 2.0))
    )
    phase = omega * t[n_cross] * (omega * dt) ** 2 / 12.0
    bound = float(np.sum(free * np.minimum(2.0, phase))) + 1e-5
    error = np.max(np.abs(down[on] - series))
    assert error <= bound, f"max error {error:.2e} of static exceeds the estimate {bound:.2e}"

    # DAF over the crossing and the free vibration after it. Against the full series (401 terms):
    # 10 modes drop sum_{odd j > 10} 96 / (pi^4 j^4) = 1.5e-4 of static, plus the bound above.
    daf = down.max()
    tau = np.linspace(0.0, 1.0, 40001)
    full = fryba_midspan(alpha, tau, 401).max()
    assert daf == pytest.approx(full, abs=2e-4 + bound)
    assert daf == pytest.approx(FRYBA_DAF[alpha], abs=1e-3)  # published, see the test above


# --- 2. sprung mass on a simply supported beam (Biggs; Yang and Yau) ---------------------------

SPRUNG_MASS_KG = 5750.0
SPRUNG_STIFFNESS_N_M = 1.595e6
SPRUNG_SPEED_M_S = 100.0 / 3.6
SPRUNG_MODES = 5  # the midspan acceleration converges slowly in modes: 3 at least, 5 here


def sprung_mass_reference(n_modes: int) -> tuple[float, float]:
    """Max downward midspan deflection (m) and peak |acceleration| of the mass (m/s^2).

    Written without the package: generalised coordinates Y_j of w(x, t) = sum Y_j sin(j pi x/L),
    (mu L / 2)(Y_j'' + w_j^2 Y_j) = -F sin(j pi c t / L), m z'' = -k (z - w(c t)), with the
    downward contact force F = m g + k (w(c t) - z) and z the mass displacement from its
    static position on rigid ground. The crossing ends when the mass reaches x = L.
    """
    m, k, c = SPRUNG_MASS_KG, SPRUNG_STIFFNESS_N_M, SPRUNG_SPEED_M_S
    j = np.arange(1, n_modes + 1)
    omega = (j * np.pi / SPAN_M) ** 2 * math.sqrt(EI_N_M2 / MU_KG_M)
    modal_mass = 0.5 * MU_KG_M * SPAN_M

    def rhs(t: float, s: FloatArray) -> FloatArray:
        y, yd, z, zd = s[:n_modes], s[n_modes : 2 * n_modes], s[-2], s[-1]
        shape = np.sin(j * np.pi * c * t / SPAN_M)
        w = shape @ y
        contact = m * GRAVITY_M_S2 + k * (w - z)
        ydd = -(omega**2) * y - shape * contact / modal_mass
        return np.concatenate([yd, ydd, [zd, -k / m * (z - w)]])

    t_end = SPAN_M / c
    sol = solve_ivp(
        rhs,
        (0.0, t_end),
        np.zeros(2 * n_modes + 2),
        method="DOP853",
        rtol=1e-11,
        atol=1e-14,
        dense_output=True,
    )
    assert sol.success
    t = np.linspace(0.0, t_end, 40001)
    s = sol.sol(t)
    mid = np.sin(j * np.pi / 2.0) @ s[:n_modes]
    under = np.einsum("jt,jt->t", np.sin(j[:, None] * np.pi * c * t / SPAN_M), s[:n_modes])
    accel = -k / m * (s[-2] - under)
    return float(-mid.min()), float(np.abs(accel).max())


@pytest.fixture(scope="module")
def sprung_beam(tmp_path_factory: pytest.TempPathFactory) -> ModalBridge:
    path = tmp_path_factory.mktemp("sprung")
    return load_beam(path, "csv", SPRUNG_MODES, normalised=True, n_samples=201)


def test_sprung_mass_crossing_matches_independent_solution(sprung_beam: ModalBridge) -> None:
    bridge = sprung_beam
    n = bridge.n_modes
    vehicle = sprung_mass_model(SPRUNG_MASS_KG, SPRUNG_STIFFNESS_N_M)
    weight = SPRUNG_MASS_KG * GRAVITY_M_S2
    assert vehicle.static_load_n == pytest.approx([weight], rel=1e-12)

    # Beam f_1 = 4.78 Hz and static midspan deflection 2.206 mm (quoted digits).
    assert bridge.frequencies_hz[0] == pytest.approx(4.78, rel=5e-3)
    static = weight * SPAN_M**3 / (48.0 * EI_N_M2)
    assert static == pytest.approx(2.206e-3, abs=5e-7)

    dt = 2.0e-4
    system = CoupledSystem(vehicle, bridge, dt, track_eccentricity_m=0.0)
    mid_shape = bridge.shapes_at(0.5 * SPAN_M)[0]

    # Static check with the mass parked at midspan: the modal sum of the static deflection is
    # static (96 / pi^4) sum_{j <= 5} sin^2(j pi / 2) / j^4 (7e-4 short of the full series).
    # Midspan is a sample of the file, where the spline is exact: round-off only, hence 1e-9.
    # The mass sinks with the beam, its spring force unchanged.
    phi_mid = system.contact_shapes(np.array([0.5 * SPAN_M]))
    parked = system.static_state(phi_mid, system.external_force(phi_mid, None, None, None))
    j = np.arange(1, n + 1)
    modal_static = static * 96.0 / np.pi**4 * np.sum(np.sin(j * np.pi / 2.0) ** 2 / j**4)
    assert -(parked.u[0, :n] @ mid_shape) == pytest.approx(modal_static, rel=1e-9)
    assert parked.u[0, n] == pytest.approx(parked.u[0, :n] @ mid_shape, rel=1e-9)

    # The mass enters at x = 0, where every shape is zero: the beam carries nothing and the
    # spring is pre-compressed by the weight, which is the zero state of these deviation
    # coordinates. static_state at x = 0 must say so (exactly: the load vector is zero).
    phi = system.contact_shapes(np.zeros(1))
    state = system.static_state(phi, system.external_force(phi, None, None, None))
    assert not (state.u.any() or state.v.any() or state.a.any())

    n_steps = round(SPAN_M / (SPRUNG_SPEED_M_S * dt))
    deflection = np.empty(n_steps)
    accel = np.empty(n_steps)
    for step in range(1, n_steps + 1):
        phi = system.contact_shapes(np.array([SPRUNG_SPEED_M_S * step * dt]))
        system.step(state, phi, system.external_force(phi, None, None, None))
        deflection[step - 1] = -(state.u[0, :n] @ mid_shape)
        accel[step - 1] = state.a[0, n]
    max_deflection = float(deflection.max())
    peak_accel = float(np.abs(accel).max())

    ref_deflection, ref_accel = sprung_mass_reference(SPRUNG_MODES)
    # Same model, different integrators: Newmark period error (w dt)^2 / 12 is 3e-5 for mode 1
    # and the mass (2.65 Hz), 2e-3 for mode 5 (a small share of the acceleration); peaks between
    # steps are missed by < (w dt)^2 / 8. 2e-3 is well inside the 1 % asked of the stepper.
    assert max_deflection == pytest.approx(ref_deflection, rel=2e-3)
    assert peak_accel == pytest.approx(ref_accel, rel=2e-3)

    # Published: about 2.41 mm (DAF about 1.09) and 0.15 m/s^2, read from the literature with
    # 3 and 2 significant digits; 1 % and 5 % allow for that.
    assert max_deflection == pytest.approx(2.41e-3, rel=0.01)
    assert max_deflection / static == pytest.approx(1.09, abs=0.01)
    assert peak_accel == pytest.approx(0.15, rel=0.05)


# --- 3. the paper's suspension bridge ------------------------------------------------------------


def test_paper_bridge_frequencies_are_table_1() -> None:
    bridge = paper_bridge()
    np.testing.assert_array_equal(bridge.frequencies_hz, [0.254, 0.205, 0.223, 0.560, 1.008, 1.843])
    assert [name.split()[0] for name in bridge.mode_names] == ["V1", "V2", "L1", "L2", "T1", "T2"]
    assert bridge.length_m == 660.0
    assert bridge.main_span_m == (128.0, 532.0)
    assert bridge.midspan_m == 330.0
    np.testing.assert_array_equal(bridge.damping_ratios, 0.01)


def test_paper_bridge_modes_are_mass_normalised() -> None:
    p = PaperBridgeParams()
    bridge = paper_bridge(p)

    def modal_mass(s: FloatArray, x: FloatArray) -> FloatArray:
        m, i_m = p.mass_per_length_kg_m, p.torsional_inertia_kg_m2_per_m
        return np.trapezoid(m * s[0] ** 2 + m * s[1] ** 2 + i_m * s[2] ** 2, x, axis=-1)

    grid = np.stack([bridge.vertical, bridge.lateral, bridge.torsional])
    np.testing.assert_allclose(modal_mass(grid, bridge.grid_m), 1.0, rtol=1e-12)
    # As the model sees them (linear between grid nodes), on a 100 times finer sampling: the
    # square of a linear interpolant differs by O((h k pi / 404)^2) = 3e-5 relative, hence 1e-4.
    x = np.linspace(0.0, 660.0, 200001)
    np.testing.assert_allclose(
        modal_mass(bridge.shapes_at(x).transpose(1, 2, 0), x), 1.0, rtol=1e-4
    )
    # Each mode moves in its own family only.
    for mode, component in enumerate((0, 0, 1, 1, 2, 2)):
        others = np.delete(grid[:, mode], component, axis=0)
        assert not others.any(), bridge.mode_names[mode]
    # V1 by hand: sin on the main span, -0.3 sin on each side span; int phi^2 = 202 + 2 0.09 64.
    amplitude = 1.0 / math.sqrt(p.mass_per_length_kg_m * (202.0 + 2 * 0.09 * 64.0))
    # 330 m is a grid node; the side-span crests are not, and linear interpolation there errs by
    # up to h^2 / 8 (pi / 128)^2 = 8e-6 relative (h = 0.33 m).
    assert bridge.shapes_at(330.0)[0, 0] == pytest.approx(amplitude, rel=1e-9)
    assert bridge.shapes_at(64.0)[0, 0] == pytest.approx(-0.3 * amplitude, rel=1e-5)
    assert bridge.shapes_at(596.0)[0, 0] == pytest.approx(-0.3 * amplitude, rel=1e-5)


def test_paper_bridge_shapes_vanish_at_supports_and_off_deck() -> None:
    bridge = paper_bridge()
    grid = np.stack([bridge.vertical, bridge.lateral, bridge.torsional])  # (3, n, grid)
    peak = np.abs(grid).max(axis=(0, 2))
    # x = 0 and 660 m are grid nodes: zero to round-off.
    for x in (0.0, 660.0):
        np.testing.assert_allclose(bridge.shapes_at(x), 0.0, atol=1e-15 * peak.max())
    # The towers fall between grid nodes (spacing 0.33 m); the interpolant of a shape that is zero
    # there is at most one node step away from zero: max |phi(x_k+1) - phi(x_k)|.
    step = np.abs(np.diff(grid, axis=2)).max(axis=(0, 2))
    for x in (128.0, 532.0):
        assert np.all(np.abs(bridge.shapes_at(x)).max(axis=0) <= step), x
        assert np.all(step < 0.01 * peak)  # so a tower 2 m off would show
    for x in (-1e3, -1e-6, 660.0 + 1e-6, 700.0):
        assert not bridge.shapes_at(x).any(), x


def test_paper_bridge_symmetry_about_midspan() -> None:
    bridge = paper_bridge()
    d = np.linspace(0.0, 330.0, 1201)
    right = bridge.shapes_at(330.0 + d)
    left = bridge.shapes_at(330.0 - d)
    scale = np.abs(right).max()
    # k = 1 symmetric, k = 2 anti-symmetric (V2 in particular); grid and sines mirror exactly up
    # to round-off.
    for i, name in enumerate(bridge.mode_names):
        sign = -1.0 if name.split()[0].endswith("2") else 1.0
        np.testing.assert_allclose(
            right[..., i], sign * left[..., i], rtol=0, atol=1e-12 * scale, err_msg=name
        )
    assert np.abs(right[:, 0, 1]).max() > 0.5 * np.abs(bridge.vertical[1]).max()


def test_paper_bridge_extra_modes_scale_like_a_string() -> None:
    p = PaperBridgeParams(modes_per_family=4)
    bridge = paper_bridge(p)
    assert bridge.n_modes == 12
    expected = []
    for table in (p.vertical_hz, p.transverse_hz, p.torsional_hz):
        expected += [table[0], table[1], 1.5 * table[1], 2.0 * table[1]]
    np.testing.assert_allclose(bridge.frequencies_hz, expected, rtol=1e-15)
    assert [n.split()[0] for n in bridge.mode_names] == [
        f"{tag}{k}" for tag in "VLT" for k in range(1, 5)
    ]
    # k half-waves on the main span: V4 crosses zero at 128 + 404 j / 4.
    for s in (101.0, 202.0, 303.0):
        assert abs(bridge.shapes_at(128.0 + s)[0, 3]) < 0.01 * np.abs(bridge.vertical[3]).max()


# --- 4. nodal projection ---------------------------------------------------------------------


def _fine_projection(
    bridge: ModalBridge, nodes: FloatArray, f_nodes: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """int phi_c_i f dx and int |phi_c_i f| dx by a 100 times finer trapezoid, (3, n_modes)."""
    x = np.linspace(0.0, bridge.length_m, 200001)
    product = bridge.shapes_at(x) * np.interp(x, nodes, f_nodes)[:, None, None]
    return np.trapezoid(product, x, axis=0), np.trapezoid(np.abs(product), x, axis=0)


@pytest.mark.parametrize("spacing", ["grid nodes", "paper 25 m"])
def test_nodal_projection_of_linear_load(spacing: str) -> None:
    bridge = paper_bridge()
    h = bridge.length_m / (bridge.grid_m.size - 1)
    # 33 m = 100 grid steps; 25 m (the paper's wind nodes) is not a multiple of 0.33 m.
    nodes = (
        np.linspace(0.0, 660.0, 21)
        if spacing == "grid nodes"
        else np.append(np.arange(0.0, 660.0, 25.0), 660.0)
    )
    f_nodes = np.random.default_rng(3).uniform(500.0, 1500.0, nodes.size)
    projection = bridge.nodal_projection(nodes)
    assert projection.shape == (3, bridge.n_modes, nodes.size)
    direct, scale = _fine_projection(bridge, nodes, f_nodes)
    # Trapezoid on the grid against the finer one: 1e-6 of int |phi f| for a smooth product. A
    # kink of the load between grid nodes costs at most h^2 / 8 |jump of f'| max|phi| more.
    slopes = np.diff(f_nodes) / np.diff(nodes)
    on_grid = np.isclose(np.round(nodes / h) * h, nodes, rtol=0, atol=1e-9)
    jumps = np.abs(np.diff(slopes))[~on_grid[1:-1]].sum()
    peak = np.abs(np.stack([bridge.vertical, bridge.lateral, bridge.torsional])).max(axis=-1)
    tolerance = 1e-6 * scale + h**2 / 8.0 * jumps * peak
    assert np.all(np.abs(projection @ f_nodes - direct) <= tolerance)


def test_nodal_projection_of_uniform_load_is_integral_of_shape() -> None:
    p = PaperBridgeParams()
    bridge = paper_bridge(p)
    projection = bridge.nodal_projection(np.arange(0.0, 661.0, 33.0))
    got = projection.sum(axis=-1)  # f = 1 N/m everywhere
    # By hand: int_main sin(k pi s / 404) = 2 404 / (k pi) for odd k, 0 for even; the side spans
    # of V1 and T1 add -0.3 2 (2 128 / pi); normalised by sqrt(inertia int phi^2).
    expected = np.zeros((3, 6))
    for family, (row, inertia) in enumerate(
        (
            (0, p.mass_per_length_kg_m),
            (1, p.mass_per_length_kg_m),
            (2, p.torsional_inertia_kg_m2_per_m),
        )
    ):
        sides = row != 1
        norm = math.sqrt(inertia * (202.0 + (2 * 0.09 * 64.0 if sides else 0.0)))
        expected[row, 2 * family] = 2 * 404.0 / np.pi - (0.3 * 4 * 128.0 / np.pi if sides else 0)
        expected[row, 2 * family] /= norm
    # The towers sit between grid nodes where V1 and T1 have a kink: the trapezoid misses at most
    # h^2 / 8 |slope jump| per tower, 2e-6 of the integral; 5e-6 of int |phi| for margin.
    scale = np.trapezoid(
        np.abs(np.stack([bridge.vertical, bridge.lateral, bridge.torsional])),
        bridge.grid_m,
        axis=-1,
    )
    assert np.all(np.abs(got - expected) <= 5e-6 * scale)


def _dense_projection(bridge: ModalBridge, nodes: FloatArray) -> FloatArray:
    """The projection with every hat function sampled on the whole grid."""
    x = bridge.grid_m
    eye = np.eye(nodes.size)
    hats = np.stack([np.interp(x, nodes, eye[k]) for k in range(nodes.size)], axis=0)
    shapes = np.stack([bridge.vertical, bridge.lateral, bridge.torsional], axis=0)
    return np.trapezoid(shapes[:, :, None, :] * hats[None, None, :, :], x, axis=-1)


@pytest.mark.parametrize(
    "nodes",
    [np.arange(-125.0, 800.0, 25.0), np.array([330.0]), np.array([10.0, 300.0, 500.5])],
    ids=["route nodes", "one node", "uneven nodes inside the deck"],
)
def test_nodal_projection_equals_the_dense_hat_integral(
    nodes: FloatArray, monkeypatch: pytest.MonkeyPatch
) -> None:
    bridge = paper_bridge()
    dense = _dense_projection(bridge, nodes)
    np.testing.assert_array_equal(bridge.nodal_projection(nodes), dense)  # the dense path
    # The sparse path of long decks, forced here: the same integral to round-off.
    monkeypatch.setattr(bridge_module, "_DENSE_PROJECTION_ELEMENTS", 0)
    np.testing.assert_allclose(
        bridge.nodal_projection(nodes), dense, rtol=0, atol=1e-14 * np.abs(dense).max()
    )


def test_nodal_projection_of_a_very_long_deck_stays_small() -> None:
    # 1e7 m at the 25 m node spacing: 400,000 nodes; grid x nodes would be 6 TB of hats.
    bridge = paper_bridge(PaperBridgeParams(side_span_m=1e6, main_span_m=8e6))
    nodes = np.arange(0.0, bridge.length_m + 25.0, 25.0)
    projection = bridge.nodal_projection(nodes)
    assert projection.shape == (3, 6, nodes.size)
    # A uniform load of 1 N/m projects on the integral of each shape.
    np.testing.assert_allclose(
        projection.sum(axis=-1)[0, 0], np.trapezoid(bridge.vertical[0], bridge.grid_m), rtol=1e-9
    )

"""The convective rail rate V dPhi/dx q in the EMS dampers (``include_convective_rate``).

The rail under a magnet at x_j(t) = x(t) + a_j moves as Phi_j(x_j(t)) q(t), so its velocity is
Phi q' + V Phi'(x_j) q (chain rule); Kwon et al. (2008), Appendix B, keep Phi q' only. The
reference here writes the dense Eq. 10 matrices of one member with the extra stiffness-like term
G^T diag(c_p) H, H = [-V Phi' | 0], its mode slopes built here from the bridge's sampled mode
shapes (rail motion phi_z + (e + e_j) phi_t and phi_y, central differences along the grid,
one-sided at its ends, linear between grid points: the documented convention, not the
simulator's slope table), and integrates them by a dense Newmark average-acceleration loop
written out here. The crossing's exogenous inputs (contact shapes, forces) come from the package.
"""

from __future__ import annotations

import numpy as np
import pytest
from numpy.typing import NDArray

from maglev_env.physics.engine import kernel_available
from maglev_env.physics.params import PaperBridgeParams
from maglev_env.physics.simulate import Crossing, Scenario, SimulationConfig

FloatArray = NDArray[np.float64]

DT = 0.002
HEAVE = 1  # cabin heave z_c among the vehicle DOFs
SPEED_KMH = 100.0
# 30 m main span between 10 m side spans; a 10.025 m approach keeps every magnet's arrival at
# and departure from the deck ends off the step times (the term jumps at the kinked rail ends).
SHORT = PaperBridgeParams(side_span_m=10.0, main_span_m=30.0)


def crossing(convective: bool, wind_speed: float = 0.0, kernel: bool = False) -> Crossing:
    cfg = SimulationConfig(
        dt_s=DT,
        approach_m=10.025,
        exit_m=10.0,
        include_convective_rate=convective,
        bridge=SHORT,
    )
    c = Crossing(Scenario(speed_kmh=SPEED_KMH, wind_speed=wind_speed, seed=3), cfg)
    c.engine.use_kernel = kernel
    return c


def mode_slopes(c: Crossing, x: FloatArray) -> FloatArray:
    """dPhi/dx under each primary element at vehicle positions x, (steps, 2nc, n)."""
    bridge, model = c.bridge, c.vehicle_model
    assert bridge is not None
    grid = bridge.grid_m
    offset = c.config.deck.track_eccentricity_m + model.contact_y_m
    nc, n = model.n_contacts, bridge.n_modes
    out = np.zeros((x.size, 2 * nc, n))
    for i in range(n):
        d_vert = np.gradient(bridge.vertical[i], grid)
        d_tors = np.gradient(bridge.torsional[i], grid)
        d_lat = np.gradient(bridge.lateral[i], grid)
        for j in range(nc):
            xj = x + model.contact_x_m[j]
            out[:, j, i] = np.interp(xj, grid, d_vert + offset[j] * d_tors, left=0.0, right=0.0)
            out[:, nc + j, i] = np.interp(xj, grid, d_lat, left=0.0, right=0.0)
    return out


def reference_heave(c: Crossing, sign: float = 1.0) -> FloatArray:
    """Cabin heave acceleration of the dense reference, (steps + 1,); ``sign`` scales the term."""
    sysm = c.system
    n = sysm.n_bridge
    speed = SPEED_KMH / 3.6
    t = DT * np.arange(c.n_steps + 1)
    x = c.position(t)
    inp = c.inputs(t)
    slopes = mode_slopes(c, x)
    start = c.initial_state()
    u, v, a = start.u[0].copy(), start.v[0].copy(), start.a[0].copy()
    # Newmark average acceleration (gamma = 1/2, beta = 1/4).
    b0, b1 = 4.0 / DT**2, 2.0 / DT
    out = np.empty(t.size)
    out[0] = a[n + HEAVE]
    for k in range(1, t.size):
        phi = inp["phi"][k]
        m, damp, stiff = sysm.matrices(phi)
        g = np.hstack([-phi, sysm.E])
        # G^T diag(c_p) H with H = [-V Phi'(x) | 0]: the damper on the full rail velocity.
        stiff[:, :n] -= sign * g.T @ (sysm.cp[0][:, None] * (speed * slopes[k]))
        f = c.force(inp, k)[0]
        rhs = f + m @ (b0 * u + 2.0 * b1 * v + a) + damp @ (b1 * u + v)
        u_new = np.linalg.solve(b0 * m + b1 * damp + stiff, rhs)
        a_new = b0 * (u_new - u) - 2.0 * b1 * v - a
        v = v + 0.5 * DT * (a + a_new)
        u, a = u_new, a_new
        out[k] = a[n + HEAVE]
    return out


def rel_rms(value: FloatArray, reference: FloatArray) -> float:
    return float(np.sqrt(np.mean((value - reference) ** 2) / np.mean(reference**2)))


def test_default_is_the_papers_appendix_b() -> None:
    assert SimulationConfig().include_convective_rate is False
    c = crossing(False)
    assert c.system.slope_table is None
    assert "phi_rate" not in c.inputs(np.zeros(1))


@pytest.fixture(scope="module")
def with_term() -> tuple[Crossing, FloatArray]:
    c = crossing(True)
    return c, reference_heave(c)


def test_numpy_path_matches_dense_reference(with_term: tuple[Crossing, FloatArray]) -> None:
    c, ref = with_term
    got = c.run().a_vehicle[:, HEAVE]
    assert np.max(np.abs(got - ref)) <= 1e-8 * np.max(np.abs(ref))


@pytest.mark.skipif(not kernel_available(), reason="needs the compiled kernel")
def test_compiled_path_matches_dense_reference(with_term: tuple[Crossing, FloatArray]) -> None:
    _, ref = with_term
    got = crossing(True, kernel=True).run().a_vehicle[:, HEAVE]
    assert np.max(np.abs(got - ref)) <= 1e-8 * np.max(np.abs(ref))


def test_gap_rate_is_the_time_derivative_of_the_gap() -> None:
    # With the term the gap rate includes V Phi' q: its magnet-minus-guideway part (the
    # irregularity removed) must be the time derivative of the magnet-minus-guideway
    # displacement (central differences, O(dt^2)). The difference left is a fraction of the
    # term (about 14 %, Newmark's stiff primary modes), a missing term leaves all of it.
    c = crossing(True)
    e = c.engine
    rel, rel_rate, x, term = [], [], [], []
    for _ in range(c.n_steps):
        inp = e.step(None)
        gap, rate = e.gap_signals(inp)
        rel.append((inp["irregularity"] - gap)[0])
        rel_rate.append((inp["irregularity_rate"] - rate)[0])
        x.append(inp["x"][0])
        term.append(inp["phi_rate"][0] @ e.state.u[0, : c.system.n_bridge])
    d, dv, xs = np.array(rel), np.array(rel_rate), np.array(x)[1:-1]
    fd = (d[2:] - d[:-2]) / (2.0 * DT)
    inside = (xs > 5.0) & (xs < 45.0)  # every magnet on the deck, away from its ends
    err = np.abs(fd - dv[1:-1])[inside]
    assert np.max(err) <= 0.25 * np.max(np.abs(np.array(term)[1:-1][inside]))


def test_term_changes_the_cabin_heave_on_a_30_m_span_at_100_kmh(
    with_term: tuple[Crossing, FloatArray],
) -> None:
    # Measured (no wind, seed 3): the term changes the cabin heave acceleration history by
    # 24.5 % r.m.s. of the history without it (22 % with a 20 m/s mean wind). The r.m.s.
    # change alone does not see the sign (the opposite sign changes it by 24.6 %): the
    # simulator must also stay far from the opposite-sign reference.
    c, ref = with_term
    got = c.run().a_vehicle[:, HEAVE]
    without = crossing(False).run().a_vehicle[:, HEAVE]
    change = rel_rms(got, without)
    assert 0.22 <= change <= 0.27
    flipped = reference_heave(crossing(True), sign=-1.0)
    assert rel_rms(got, flipped) > 0.3
    assert rel_rms(got, ref) < 1e-8

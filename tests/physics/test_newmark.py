"""Verification of the Newmark-beta integrator (maglev_env.physics.newmark)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
from numpy.typing import NDArray
from scipy.integrate import solve_ivp

from maglev_env.physics.newmark import MatrixOrFunction, NewmarkCoefficients, NewmarkIntegrator

FloatArray = NDArray[np.float64]


def _observed_orders(errors: list[float]) -> FloatArray:
    """Observed orders of convergence for errors at successively halved steps."""
    e = np.asarray(errors)
    return np.log2(e[:-1] / e[1:])


def _random_system(rng: np.random.Generator, n: int) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Well-conditioned SPD mass and stiffness and a PSD (rank-deficient) damping matrix."""
    a = rng.standard_normal((n, n))
    mass = a @ a.T + n * np.eye(n)
    b = rng.standard_normal((n, n))
    stiffness = 50.0 * (b @ b.T + n * np.eye(n))
    d = rng.standard_normal((n, n // 2))
    damping = 0.5 * d @ d.T
    return mass, damping, stiffness


# --- coefficients and parameter validation -------------------------------------------------


def test_average_acceleration_coefficients() -> None:
    # gamma = 1/2, beta = 1/4 in Bathe Table 9.3 gives these closed forms; dt = 0.5 keeps every
    # value exactly representable, so rel 1e-15 only absorbs the last-bit rounding of a division.
    dt = 0.5
    c = NewmarkCoefficients(dt)
    expected = {
        "a0": 4.0 / dt**2,
        "a1": 2.0 / dt,
        "a2": 4.0 / dt,
        "a3": 1.0,
        "a4": 1.0,
        "a5": 0.0,
        "a6": dt / 2.0,
        "a7": dt / 2.0,
    }
    for name, value in expected.items():
        assert getattr(c, name) == pytest.approx(value, rel=1e-15, abs=1e-15), name


@pytest.mark.parametrize("dt", [0.0, -1e-3, float("nan"), float("inf"), float("-inf")])
def test_rejects_bad_dt(dt: float) -> None:
    with pytest.raises(ValueError, match=r"^dt"):
        NewmarkCoefficients(dt)


@pytest.mark.parametrize("beta", [0.0, -0.25, 0.51, float("nan")])
def test_rejects_bad_beta(beta: float) -> None:
    with pytest.raises(ValueError, match=r"^beta"):
        NewmarkCoefficients(0.01, beta=beta)


@pytest.mark.parametrize("gamma", [0.0, -0.5, 1.01, float("nan")])
def test_rejects_bad_gamma(gamma: float) -> None:
    with pytest.raises(ValueError, match=r"^gamma"):
        NewmarkCoefficients(0.01, gamma=gamma)


def test_accepts_range_boundaries() -> None:
    NewmarkCoefficients(1e-6, gamma=1.0, beta=0.5)


@pytest.mark.parametrize(("gamma", "beta"), [(0.5, 0.25), (0.5, 1.0 / 6.0), (0.6, 0.3025)])
def test_step_satisfies_newmark_relations(gamma: float, beta: float) -> None:
    # Newmark's defining relations, independent of the a0..a7 bookkeeping:
    #   u1 = u0 + dt v0 + dt^2 ((1/2 - beta) a0 + beta a1),
    #   v1 = v0 + dt ((1 - gamma) a0 + gamma a1),
    #   M a1 + C(t1) v1 + K(t1) u1 = F1.
    rng = np.random.default_rng(2024)
    n = 4
    mass, damping, stiffness = _random_system(rng, n)
    dt, t1 = 0.03, 0.4
    u0, v0, a0, f1 = (rng.standard_normal(n) for _ in range(4))
    for damp, stiff in [(damping, stiffness), (lambda t: (1 + t) * damping, lambda t: stiffness)]:
        integrator = NewmarkIntegrator(mass, damp, stiff, NewmarkCoefficients(dt, gamma, beta))
        u1, v1, a1 = integrator.step(u0, v0, a0, f1, t1)
        c1 = damp(t1) if callable(damp) else damp
        # Round-off only: entries O(1e2) and well-conditioned solves give ~1e-13 relative.
        np.testing.assert_allclose(
            u1, u0 + dt * v0 + dt**2 * ((0.5 - beta) * a0 + beta * a1), rtol=1e-11, atol=1e-13
        )
        np.testing.assert_allclose(
            v1, v0 + dt * ((1.0 - gamma) * a0 + gamma * a1), rtol=1e-11, atol=1e-12
        )
        residual = mass @ a1 + c1 @ v1 + stiffness @ u1 - f1
        scale = np.max(np.abs(mass @ a1)) + np.max(np.abs(stiffness @ u1))
        assert np.max(np.abs(residual)) <= 1e-12 * scale


# --- Bathe's two-degree-of-freedom example -------------------------------------------------


def test_bathe_two_dof_example() -> None:
    # Bathe, Finite Element Procedures, Example 9.4 (trapezoidal rule, dt = 0.28).
    mass = np.diag([2.0, 1.0])
    stiffness = np.array([[6.0, -2.0], [-2.0, 4.0]])
    integrator = NewmarkIntegrator(mass, np.zeros((2, 2)), stiffness, NewmarkCoefficients(0.28))
    _, u, _, _ = integrator.run(np.zeros(2), np.zeros(2), lambda t: np.array([0.0, 10.0]), 10)
    published = {
        1: (0.00673, 0.364),
        5: (0.961, 4.95),
        10: (2.85, 2.90),
    }
    for step, values in published.items():
        for dof, value in enumerate(values):
            # Values are printed to 3 significant figures, so the exact result must lie within
            # half a unit of the last printed digit; 1e-12 allows for round-off at the boundary.
            half_unit = 0.5 * 10.0 ** (np.floor(np.log10(abs(value))) - 2)
            assert abs(u[step, dof] - value) <= half_unit + 1e-12, (step, dof, u[step, dof])


# --- discrete energy balance ---------------------------------------------------------------


def _energy(mass: FloatArray, stiffness: FloatArray, u: FloatArray, v: FloatArray) -> FloatArray:
    """E = 1/2 v^T M v + 1/2 u^T K u for every row of u, v."""
    kinetic = 0.5 * np.einsum("ki,ij,kj->k", v, mass, v)
    strain = 0.5 * np.einsum("ki,ij,kj->k", u, stiffness, u)
    return kinetic + strain


def test_energy_balance_damped_forced() -> None:
    rng = np.random.default_rng(12345)
    n = 6
    mass, damping, stiffness = _random_system(rng, n)
    amp = 20.0 * rng.standard_normal((3, n))
    freq = np.array([0.7, 2.3, 5.1])

    def force(t: float) -> FloatArray:
        return np.sin(freq * t + 0.3) @ amp

    dt, n_steps = 0.02, 500
    integrator = NewmarkIntegrator(mass, damping, stiffness, NewmarkCoefficients(dt))
    u0, v0 = rng.standard_normal(n), rng.standard_normal(n)
    t, u, v, _ = integrator.run(u0, v0, force, n_steps)

    f = np.array([force(tk) for tk in t])
    du = np.diff(u, axis=0)
    vbar = 0.5 * (v[1:] + v[:-1])
    work = np.einsum("ki,ki->k", du, 0.5 * (f[1:] + f[:-1]))
    dissipated = dt * np.einsum("ki,ij,kj->k", vbar, damping, vbar)
    energy = _energy(mass, stiffness, u, v)

    residual = (energy - energy[0]) - np.concatenate(([0.0], np.cumsum(work - dissipated)))
    scale = np.max(np.abs(energy)) + np.sum(np.abs(work)) + np.sum(dissipated)
    # The identity is exact for the trapezoidal rule; the only error is round-off accumulated
    # over 500 steps (~1e-13 relative), so 1e-10 is tight yet leaves a wide margin.
    assert np.max(np.abs(residual)) <= 1e-10 * scale
    # Guard against a vacuous test: both work and dissipation must be significant.
    assert np.sum(dissipated) > 0.05 * scale
    assert np.sum(np.abs(work)) > 0.05 * scale


def test_free_vibration_conserves_energy() -> None:
    rng = np.random.default_rng(7)
    n = 5
    mass, _, stiffness = _random_system(rng, n)
    integrator = NewmarkIntegrator(mass, np.zeros((n, n)), stiffness, NewmarkCoefficients(0.05))
    _, u, v, _ = integrator.run(
        rng.standard_normal(n), rng.standard_normal(n), lambda t: np.zeros(n), 1000
    )
    energy = _energy(mass, stiffness, u, v)
    # No numerical dissipation for gamma = 1/2, beta = 1/4: E is invariant up to round-off
    # (~1000 steps x 1e-16 per step), hence 1e-11 relative.
    assert np.max(np.abs(energy - energy[0])) <= 1e-11 * energy[0]


# --- accuracy: convergence order and period elongation -------------------------------------

MASS, ZETA, OMEGA = 1.0, 0.05, 2.0 * np.pi
F0, OMEGA_F = 3.0, 1.3 * np.pi


def _sdof_exact(t: float) -> tuple[float, float]:
    """Displacement and velocity of m u'' + 2 zeta w m u' + m w^2 u = F0 sin(W t) from rest."""
    detuning = OMEGA**2 - OMEGA_F**2
    coupling = 2.0 * ZETA * OMEGA * OMEGA_F
    denom = detuning**2 + coupling**2
    a = F0 / MASS * detuning / denom  # particular solution A sin(W t) + B cos(W t)
    b = -F0 / MASS * coupling / denom
    wd = OMEGA * np.sqrt(1.0 - ZETA**2)
    c1 = -b
    c2 = (ZETA * OMEGA * c1 - a * OMEGA_F) / wd
    decay = np.exp(-ZETA * OMEGA * t)
    cos_d, sin_d = np.cos(wd * t), np.sin(wd * t)
    u = a * np.sin(OMEGA_F * t) + b * np.cos(OMEGA_F * t) + decay * (c1 * cos_d + c2 * sin_d)
    v = (
        OMEGA_F * (a * np.cos(OMEGA_F * t) - b * np.sin(OMEGA_F * t))
        - ZETA * OMEGA * decay * (c1 * cos_d + c2 * sin_d)
        + wd * decay * (c2 * cos_d - c1 * sin_d)
    )
    return float(u), float(v)


def test_sdof_exact_solution_satisfies_ode() -> None:
    # Self-check of the reference: initial conditions exact, ODE residual by central differences
    # (h = 1e-4, truncation ~h^2 |u''''| ~ 1e-5), so 1e-4 against forces of order 1.
    assert _sdof_exact(0.0) == pytest.approx((0.0, 0.0), abs=1e-14)
    h = 1e-4
    for t in (0.3, 1.1, 2.7):
        u_m, _ = _sdof_exact(t - h)
        u_0, v_0 = _sdof_exact(t)
        u_p, _ = _sdof_exact(t + h)
        acc = (u_p - 2.0 * u_0 + u_m) / h**2
        residual = MASS * acc + 2 * ZETA * OMEGA * MASS * v_0 + MASS * OMEGA**2 * u_0
        assert residual == pytest.approx(F0 * np.sin(OMEGA_F * t), abs=1e-4)


def test_second_order_convergence_damped_forced() -> None:
    t_end = 2.0
    errors = []
    for n_steps in (100, 200, 400):
        dt = t_end / n_steps
        integrator = NewmarkIntegrator(
            np.array([[MASS]]),
            np.array([[2.0 * ZETA * OMEGA * MASS]]),
            np.array([[MASS * OMEGA**2]]),
            NewmarkCoefficients(dt),
        )
        _, u, v, _ = integrator.run(
            np.zeros(1), np.zeros(1), lambda t: np.array([F0 * np.sin(OMEGA_F * t)]), n_steps
        )
        u_ex, v_ex = _sdof_exact(t_end)
        # State error with velocity scaled by 1/w, so a phase error cannot hide in a zero crossing.
        errors.append(float(np.hypot(u[-1, 0] - u_ex, (v[-1, 0] - v_ex) / OMEGA)))
    # The trapezoidal rule is second order; at w dt <= 0.13 the asymptotic regime holds to well
    # within the +-0.1 band on the observed order.
    np.testing.assert_allclose(_observed_orders(errors), 2.0, atol=0.1)


def test_period_elongation() -> None:
    period = 2.0 * np.pi / OMEGA
    dt = period / 20.0
    n_steps = 20 * 50
    integrator = NewmarkIntegrator(
        np.array([[1.0]]), np.zeros((1, 1)), np.array([[OMEGA**2]]), NewmarkCoefficients(dt)
    )
    t, u, _, _ = integrator.run(np.ones(1), np.zeros(1), lambda t: np.zeros(1), n_steps)
    x = u[:, 0]
    idx = np.nonzero(np.sign(x[:-1]) != np.sign(x[1:]))[0]
    # Linear interpolation of the crossings; u'' = -w^2 u vanishes there, so it is very accurate.
    crossings = t[idx] - x[idx] * (t[idx + 1] - t[idx]) / (x[idx + 1] - x[idx])
    measured = 2.0 * (crossings[-1] - crossings[0]) / (crossings.size - 1)
    elongation = measured / period - 1.0
    # Leading-order estimate (w dt)^2 / 12 = 0.822 %; the exact discrete value,
    # (w dt / 2) / arctan(w dt / 2) - 1 = 0.820 %, differs from it by only 0.003 points.
    assert abs(elongation - (OMEGA * dt) ** 2 / 12.0) <= 1e-3  # 0.1 percentage point
    half = 0.5 * OMEGA * dt
    # Over ~50 periods the interpolation error is averaged out to far below 0.01 point.
    assert abs(elongation - (half / np.arctan(half) - 1.0)) <= 1e-4


# --- time-varying matrices -----------------------------------------------------------------


def test_callable_constant_matrices_match_constant_path() -> None:
    rng = np.random.default_rng(99)
    n = 4
    mass, damping, stiffness = _random_system(rng, n)
    amp = rng.standard_normal(n)

    def force(t: float) -> FloatArray:
        return amp * np.cos(3.0 * t)

    coeffs = NewmarkCoefficients(0.01)
    u0, v0 = rng.standard_normal(n), rng.standard_normal(n)
    reference = NewmarkIntegrator(mass, damping, stiffness, coeffs).run(u0, v0, force, 300)
    variants: list[tuple[MatrixOrFunction, MatrixOrFunction]] = [
        (damping, lambda t: stiffness),
        (lambda t: damping, stiffness),
        (lambda t: damping, lambda t: stiffness),
    ]
    for damp, stiff in variants:
        result = NewmarkIntegrator(mass, damp, stiff, coeffs).run(u0, v0, force, 300)
        for ref, got in zip(reference, result, strict=True):
            # Same arithmetic apart from inverse-vs-solve round-off on well-conditioned systems.
            np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-12 * np.max(np.abs(ref)))


def _k_of_t(t: float) -> float:
    return OMEGA**2 * (1.0 + 0.5 * np.sin(1.7 * t))


def _c_of_t(t: float) -> float:
    return 1.5 * (1.0 + 0.8 * np.cos(2.1 * t))


def _f_of_t(t: float) -> float:
    return np.cos(0.9 * t)


def test_time_varying_sdof_against_solve_ivp() -> None:
    t_end, u0, v0 = 2.0, 0.2, -0.5

    def rhs(t: float, y: FloatArray) -> list[float]:
        return [y[1], _f_of_t(t) - _c_of_t(t) * y[1] - _k_of_t(t) * y[0]]

    ref = solve_ivp(rhs, (0.0, t_end), [u0, v0], method="DOP853", rtol=1e-10, atol=1e-13)
    assert ref.success
    u_ref, v_ref = ref.y[:, -1]

    stiffness: Callable[[float], FloatArray] = lambda t: np.array([[_k_of_t(t)]])  # noqa: E731
    damping: Callable[[float], FloatArray] = lambda t: np.array([[_c_of_t(t)]])  # noqa: E731
    errors = []
    for n_steps in (100, 200, 400):
        integrator = NewmarkIntegrator(
            np.eye(1), damping, stiffness, NewmarkCoefficients(t_end / n_steps)
        )
        _, u, v, _ = integrator.run(
            np.array([u0]), np.array([v0]), lambda t: np.array([_f_of_t(t)]), n_steps
        )
        errors.append(float(np.hypot(u[-1, 0] - u_ref, (v[-1, 0] - v_ref) / OMEGA)))
    # Reference error (rtol 1e-10) is ~1e-11, far below the smallest Newmark error (~8e-5),
    # so the observed order reflects the scheme alone: second order to +-0.1.
    assert errors[-1] > 1e4 * 1e-10
    np.testing.assert_allclose(_observed_orders(errors), 2.0, atol=0.1)
    # Absolute accuracy at the finest step (w dt ~ 0.03): the error is ~8e-5, bounded by 2e-4.
    assert errors[-1] < 2e-4

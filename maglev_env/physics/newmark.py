"""Newmark-beta time integration (Newmark 1959; Bathe, *Finite Element Procedures*, section 9.2.4).

The coupled maglev / bridge equations (Kwon et al. 2008, Eq. 10) are integrated with the
average-acceleration member of the family (gamma = 1/2, beta = 1/4): unconditionally stable, no
numerical amplitude decay, period elongation (w dt)^2 / 12.

For a step t_n -> t_n+1 of M a + C v + K u = F (Bathe Table 9.3):

    A u_n+1 = F_n+1 + M (a0 u_n + a2 v_n + a3 a_n) + C (a1 u_n + a4 v_n + a5 a_n),
    A = K + a0 M + a1 C,
    a_n+1 = a0 (u_n+1 - u_n) - a2 v_n - a3 a_n,
    v_n+1 = v_n + a6 a_n + a7 a_n+1,

with a0 = 1/(beta dt^2), a1 = gamma/(beta dt), a2 = 1/(beta dt), a3 = 1/(2 beta) - 1,
a4 = gamma/beta - 1, a5 = dt/2 (gamma/beta - 2), a6 = dt (1 - gamma), a7 = gamma dt.

:class:`NewmarkCoefficients` holds these constants; the coupled stepper in
:mod:`maglev_env.physics.coupled` uses them with its own structured solve.
:class:`NewmarkIntegrator` is the plain dense version for constant or time-varying matrices,
used for the verification of the scheme and for small reference problems.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..arrays import FloatArray


@dataclass(frozen=True)
class NewmarkCoefficients:
    """Integration constants of the Newmark-beta scheme (Bathe Table 9.3).

    Attributes:
        dt: time step (s), > 0.
        gamma: Newmark gamma (-), 1/2 for the average-acceleration rule.
        beta: Newmark beta (-), 1/4 for the average-acceleration rule.
    """

    dt: float
    gamma: float = 0.5
    beta: float = 0.25

    def __post_init__(self) -> None:
        if not (np.isfinite(self.dt) and self.dt > 0.0):
            raise ValueError(f"dt must be a finite number > 0 s, got {self.dt!r}")
        if not 0.0 < self.beta <= 0.5:
            raise ValueError(f"beta must be in (0, 0.5], got {self.beta!r}")
        if not 0.0 < self.gamma <= 1.0:
            raise ValueError(f"gamma must be in (0, 1], got {self.gamma!r}")

    @property
    def a0(self) -> float:
        return 1.0 / (self.beta * self.dt**2)

    @property
    def a1(self) -> float:
        return self.gamma / (self.beta * self.dt)

    @property
    def a2(self) -> float:
        return 1.0 / (self.beta * self.dt)

    @property
    def a3(self) -> float:
        return 1.0 / (2.0 * self.beta) - 1.0

    @property
    def a4(self) -> float:
        return self.gamma / self.beta - 1.0

    @property
    def a5(self) -> float:
        return 0.5 * self.dt * (self.gamma / self.beta - 2.0)

    @property
    def a6(self) -> float:
        return self.dt * (1.0 - self.gamma)

    @property
    def a7(self) -> float:
        return self.gamma * self.dt


MatrixOrFunction = FloatArray | Callable[[float], FloatArray]


def _at(matrix: MatrixOrFunction, t: float) -> FloatArray:
    return np.asarray(matrix(t) if callable(matrix) else matrix, dtype=float)


class NewmarkIntegrator:
    """Dense Newmark-beta integrator for M a + C(t) v + K(t) u = F(t).

    Args:
        mass: constant mass matrix M (n x n).
        damping: damping matrix C, an array or a function of time returning one.
        stiffness: stiffness matrix K, an array or a function of time returning one.
        coefficients: the scheme's constants (time step, gamma, beta).
    """

    def __init__(
        self,
        mass: FloatArray,
        damping: MatrixOrFunction,
        stiffness: MatrixOrFunction,
        coefficients: NewmarkCoefficients,
    ) -> None:
        self.mass = np.asarray(mass, dtype=float)
        self.damping = damping
        self.stiffness = stiffness
        self.c = coefficients
        self._constant = not callable(damping) and not callable(stiffness)
        if self._constant:
            a = _at(stiffness, 0.0) + self.c.a0 * self.mass + self.c.a1 * _at(damping, 0.0)
            self._factor = np.linalg.inv(a)

    def initial_acceleration(
        self, u0: FloatArray, v0: FloatArray, f0: FloatArray, t0: float = 0.0
    ) -> FloatArray:
        """Acceleration that satisfies the equation of motion at t0."""
        rhs = f0 - _at(self.damping, t0) @ v0 - _at(self.stiffness, t0) @ u0
        return np.linalg.solve(self.mass, rhs)

    def step(
        self,
        u: FloatArray,
        v: FloatArray,
        a: FloatArray,
        f_next: FloatArray,
        t_next: float,
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Advance (u, v, a) from t_n to t_n+1 = t_next under the load F(t_n+1) = f_next."""
        c = self.c
        damping = _at(self.damping, t_next)
        rhs = (
            f_next
            + self.mass @ (c.a0 * u + c.a2 * v + c.a3 * a)
            + damping @ (c.a1 * u + c.a4 * v + c.a5 * a)
        )
        if self._constant:
            u_next = self._factor @ rhs
        else:
            eff = _at(self.stiffness, t_next) + c.a0 * self.mass + c.a1 * damping
            u_next = np.linalg.solve(eff, rhs)
        a_next = c.a0 * (u_next - u) - c.a2 * v - c.a3 * a
        v_next = v + c.a6 * a + c.a7 * a_next
        return u_next, v_next, a_next

    def run(
        self,
        u0: FloatArray,
        v0: FloatArray,
        force: Callable[[float], FloatArray],
        n_steps: int,
        t0: float = 0.0,
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Integrate n_steps from t0; returns (t, u, v, a) with n_steps + 1 rows each."""
        u = np.asarray(u0, dtype=float).copy()
        v = np.asarray(v0, dtype=float).copy()
        a = self.initial_acceleration(u, v, force(t0), t0)
        t = t0 + self.c.dt * np.arange(n_steps + 1)
        us, vs, accs = (np.empty((n_steps + 1, u.size)) for _ in range(3))
        us[0], vs[0], accs[0] = u, v, a
        for k in range(1, n_steps + 1):
            u, v, a = self.step(u, v, a, force(t[k]), t[k])
            us[k], vs[k], accs[k] = u, v, a
        return t, us, vs, accs

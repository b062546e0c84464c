"""On-board observer of the bridge deck's motion under the vehicle, from the vehicle's own forces.

A vehicle that carries the bridge's modal data (the file the simulator loads) and knows where it
is and what its magnets push can compute how the deck moves under it: the bridge's modal
equations (Kwon et al. 2008, Eq. 10, bridge rows; Appendix B) driven by the vehicle's primary
forces alone,

    q_i'' + 2 zeta_i w_i q_i' + w_i^2 q_i = sum_j phi_ij(x_j) f_j,

    f_j = -(W_j + k_p g_j + c_p g_j' + u_j)        (vertical magnets; the force on the deck),

with W the static magnet loads (the vehicle's weight and payload), g and g' the measured gap
deviations and gap rates, u the control forces of the applied action, k_p and c_p the EMS
stiffness and damping, phi_ij(x_j) the vertical rail motion per unit modal coordinate under
magnet j at its position x_j = x + a_j (:meth:`~maglev_env.physics.coupled.CoupledSystem.
contact_shapes`). Each mode is advanced over a control step exactly for a force held at the
mean of its values at the step's two ends (zero-order hold of the trapezoidal mean; the modes
are uncoupled, so the transition is one 2 x 2 matrix exponential per mode). The output is the
deck's vertical displacement and rate under each vertical magnet, Phi_z q and Phi_z q'.

What it leaves out, by construction: the wind's buffeting and static load on the deck (the
vehicle cannot measure them: in wind the observer gives the vehicle-induced part of the motion
only), the aerodynamic damping that wind adds to the modes (structural damping ratios only),
the guidance magnets' forces (not measured with heave-only control) and the part c_p r' of the
damper force that the irregularity rate r' makes, which the measured gap rate g' = r' + ...
cannot separate (a broadband force of zero mean; the bridge modes, below 1.5 Hz, filter it).
The vehicle starts on the approach, so the observer starts at rest.

Accuracy against the simulator: tests/estimation/test_deck.py.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from .arrays import FloatArray, IndexArray
from .physics.coupled import CoupledSystem


class DeckObserver:
    """The deck's modal motion under a batch of vehicles (module docstring).

    Args:
        system: the coupled system whose bridge modes and magnet geometry the vehicles carry
            (None or a system without bridge: the rigid guideway, whose outputs are zero).
        dt: the control step (s).
    """

    def __init__(self, system: CoupledSystem, dt: float) -> None:
        self.system = system
        self.dt = dt
        self.n = system.n_bridge
        self.nc = system.n_primary // 2
        b = system.batch
        self.q = np.zeros((b, self.n))
        self.v = np.zeros((b, self.n))
        # sum_j phi_ij(x_j) f_j at the end of the last step: the start of the next one's mean.
        self.last_modal = np.zeros((b, self.n))
        # Exact transition of each uncoupled mode over dt: x' = A x + B f, x = (q, q').
        self._ad = np.zeros((self.n, 2, 2))
        self._bd = np.zeros((self.n, 2))
        if self.n:
            bridge = system.bridge
            assert bridge is not None
            w, z = bridge.omega, bridge.damping_ratios
            for i in range(self.n):
                a = np.array([[0.0, 1.0], [-(w[i] ** 2), -2.0 * z[i] * w[i]]])
                # The augmented exponential gives A_d and B_d = int_0^dt e^(A s) ds B at once.
                aug = np.zeros((3, 3))
                aug[:2, :2], aug[1, 2] = a, 1.0
                e = scipy.linalg.expm(aug * dt)
                self._ad[i], self._bd[i] = e[:2, :2], e[:2, 2]

    def forces(
        self,
        gap: FloatArray,
        gap_rate: FloatArray,
        control: FloatArray,
        members: IndexArray | slice | None = None,
    ) -> FloatArray:
        """The vertical magnets' forces on the deck (B, nc) in N (module docstring) from the
        measured gap deviations (m) and rates (m/s) and the control forces (N), each (B, nc),
        of ``members`` (default all)."""
        s = self.system
        nc = self.nc
        rows = slice(None) if members is None else members
        return -(
            s.static_load[rows, :nc] + s.kp[rows, :nc] * gap + s.cp[rows, :nc] * gap_rate + control
        )

    def _modal(self, x: FloatArray, force: FloatArray) -> FloatArray:
        phi = self.system.contact_shapes(x)[:, : self.nc]
        return np.einsum("bjn,bj->bn", phi, force)

    def reset(self, members: IndexArray, force: FloatArray, x_vehicle: FloatArray) -> None:
        """Start ``members`` at rest with their current forces (B_m, nc) at their vehicle
        positions ``x_vehicle`` (B_m,), m."""
        self.q[members] = 0.0
        self.v[members] = 0.0
        if self.n:
            self.last_modal[members] = self._modal(x_vehicle, force)

    def step(self, x_end: FloatArray, force: FloatArray) -> None:
        """Advance every member over one control step that ends at vehicle positions ``x_end``
        (B,), m, with the forces ``force`` (B, nc) there; the step's start is where the last
        step (or the reset) ended."""
        if not self.n:
            return
        modal = self._modal(x_end, force)
        mean = 0.5 * (self.last_modal + modal)  # the trapezoidal mean held over the step
        ad, bd = self._ad, self._bd
        q = ad[:, 0, 0] * self.q + ad[:, 0, 1] * self.v + bd[:, 0] * mean
        v = ad[:, 1, 0] * self.q + ad[:, 1, 1] * self.v + bd[:, 1] * mean
        self.q, self.v = q, v
        self.last_modal = modal

    def under_magnets(
        self, x_vehicle: FloatArray, members: IndexArray | None = None
    ) -> tuple[FloatArray, FloatArray]:
        """(displacement (m), rate (m/s)) of the deck under each vertical magnet, (B, nc) each,
        of ``members`` (default all) at vehicle positions ``x_vehicle``."""
        rows = slice(None) if members is None else members
        q, v = self.q[rows], self.v[rows]
        if not self.n:
            zero = np.zeros((q.shape[0], self.nc))
            return zero, zero.copy()
        phi = self.system.contact_shapes(x_vehicle)[:, : self.nc]
        return np.einsum("bjn,bn->bj", phi, q), np.einsum("bjn,bn->bj", phi, v)

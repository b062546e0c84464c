"""Wind loads on the bridge deck and on the vehicle (Kwon et al. 2008, Eq. 5-9).

Bridge (strip theory, Eq. 6, referred to the deck width B, mean wind U towards +y, fluctuations
u along the mean wind and w upwards):

    f_D = 1/2 rho U^2 B [C_D + 2 C_D u/U]
    f_L = 1/2 rho U^2 B [C_L + 2 C_L u/U + (C_L' + C_D) w/U]
    f_M = 1/2 rho U^2 B^2 [C_M + 2 C_M u/U + C_M' w/U]

f_D acts towards +y, f_L upwards and f_M about +x. Eq. 6 as printed has no C_D' term in the drag
row; this follows it. The modal force is F_i = int (phi_y_i f_D + phi_z_i f_L + phi_t_i f_M) dx
(Eq. 7).

Self-excited forces enter as added modal damping (Eq. 5, equivalent damping approach). Keeping
the direct damping derivatives of Scanlan's self-excited forces with mass-normalised modes,
L_se = 1/2 rho U^2 B K H1* h'/U, M_se = 1/2 rho U^2 B^2 K A2* alpha'/U, D_se = 1/2 rho U^2 B
K P1* p'/U with K = B w_i / U, the generalised damping of mode i is
c_i = -1/2 rho B^2 w_i (H1* G_hh + B^2 A2* G_aa + P1* G_pp), i.e.

    zeta_aero_i = -(rho B^2 / 4) (H1*(K_i) G_hh,i + P1*(K_i) G_pp,i + B^2 A2*(K_i) G_aa,i)

with G_cc,i = int phi_c_i^2 dx over the deck. (The printed Eq. 5 is garbled; its rho B^4 / 4
prefactor is this expression with the torsional G written per B^2.) Flat-plate derivatives from
Theodorsen's function C(k) = F + iG, k = K / 2 (Scanlan convention): H1* = -2 pi F / K,
A2* = -(pi / (8 K)) (1 - F - 4 G / K), quasi-steady P1* = -2 C_D / K.

Vehicle (quasi-steady, Eq. 8-9): V_R^2 = (U + u)^2 + V^2, yaw angle beta = atan((U + u) / V),
``[side, lift, roll, yaw] = 1/2 rho V_R^2 A [C_S, C_L, -H C_RM, H C_YM](beta)``, signs as in
:class:`~maglev_env.physics.params.VehicleAeroParams`.
"""

from __future__ import annotations

import numpy as np
from scipy.special import hankel2

from ..arrays import FloatArray
from .bridge import ModalBridge
from .params import DeckParams, VehicleAeroParams


def theodorsen(k: float | FloatArray) -> tuple[FloatArray, FloatArray]:
    """Theodorsen's circulation function C(k) = F(k) + i G(k) at reduced frequency k = b w / U.

    C(k) = H1(2)(k) / (H1(2)(k) + i H0(2)(k)) (Theodorsen 1935), b the half chord. Returns (F, G).
    """
    k = np.asarray(k, dtype=float)
    if np.any(k <= 0) or not np.all(np.isfinite(k)):
        raise ValueError("reduced frequency k must be finite and > 0")
    h1 = hankel2(1, k)
    h0 = hankel2(0, k)
    c = h1 / (h1 + 1j * h0)
    return c.real, c.imag


def flat_plate_derivatives(
    reduced_frequency: float | FloatArray, drag_coefficient: float
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Flutter derivatives (H1*, A2*, P1*) of a flat plate at K = B w / U (Scanlan convention)."""
    big_k = np.asarray(reduced_frequency, dtype=float)
    f, g = theodorsen(big_k / 2.0)
    h1 = -2.0 * np.pi * f / big_k
    a2 = -(np.pi / (8.0 * big_k)) * (1.0 - f - 4.0 * g / big_k)
    p1 = -2.0 * drag_coefficient / big_k
    return h1, a2, p1


def aerodynamic_damping_ratios(
    bridge: ModalBridge, deck: DeckParams, mean_speed: float, air_density: float
) -> FloatArray:
    """Added damping ratio of each bridge mode at mean wind speed ``mean_speed`` (Eq. 5)."""
    if mean_speed <= 0.0 or not deck.aerodynamic_damping or bridge.n_modes == 0:
        return np.zeros(bridge.n_modes)
    b = deck.width_m
    big_k = b * bridge.omega / mean_speed
    h1, a2, p1 = flat_plate_derivatives(big_k, deck.drag_coefficient)
    g_hh, g_pp, g_aa = bridge.modal_integrals()
    return -(air_density * b**2 / 4.0) * (h1 * g_hh + p1 * g_pp + b**2 * a2 * g_aa)


def deck_loads_per_length(
    deck: DeckParams, mean_speed: float, u: FloatArray, w: FloatArray, air_density: float
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Static plus buffeting drag, lift and moment per metre (Eq. 6) for fluctuations u, w."""
    b = deck.width_m
    q = 0.5 * air_density * mean_speed**2 * b
    if mean_speed <= 0.0:
        zero = np.zeros(np.broadcast(u, w).shape)
        return zero, zero.copy(), zero.copy()
    ur = np.asarray(u) / mean_speed
    wr = np.asarray(w) / mean_speed
    f_d = q * (deck.drag_coefficient * (1.0 + 2.0 * ur))
    f_l = q * (
        deck.lift_coefficient * (1.0 + 2.0 * ur)
        + (deck.lift_slope_per_rad + deck.drag_coefficient) * wr
    )
    f_m = q * b * (deck.moment_coefficient * (1.0 + 2.0 * ur) + deck.moment_slope_per_rad * wr)
    return f_d, f_l, f_m


def bridge_modal_wind_forces(
    bridge: ModalBridge,
    deck: DeckParams,
    mean_speed: float,
    nodes_m: FloatArray,
    u: FloatArray,
    w: FloatArray,
    air_density: float,
    projection: FloatArray | None = None,
) -> FloatArray:
    """Modal wind forces F_i(t) (Eq. 7) from nodal fluctuations u, w of shape (n_t, n_nodes).

    Returns (n_t, n_modes); loads vary linearly between the nodes (the paper's interpolation).
    ``projection``: ``bridge.nodal_projection(nodes_m)`` if the caller keeps it (it depends on
    the bridge and the nodes only).
    """
    f_d, f_l, f_m = deck_loads_per_length(deck, mean_speed, u, w, air_density)
    p = bridge.nodal_projection(nodes_m) if projection is None else projection
    return f_l @ p[0].T + f_d @ p[1].T + f_m @ p[2].T


class VehicleAerodynamics:
    """Quasi-steady cabin forces (Eq. 8-9) with the coefficient curves pre-tabulated."""

    def __init__(self, params: VehicleAeroParams, air_density: float) -> None:
        table = params.table
        self.yaw_deg = table[:, 0]
        # Per-row factors so one interpolation gives [side, lift, roll, yaw] / (1/2 rho V_R^2).
        scale = np.array([1.0, 1.0, -params.height_m, params.height_m]) * params.side_area_m2
        self.coeff = table[:, 1:] * scale
        self.half_rho = 0.5 * air_density
        self._yaw_step = np.diff(self.yaw_deg)
        self._coeff_next = self.coeff[1:].copy()  # row i + 1 at index i: one gather fewer
        # A crosswind towards -y mirrors side force, roll and yaw moments; lift keeps its sign.
        self._signs = np.array([[1.0, 1.0, 1.0, 1.0], [-1.0, 1.0, -1.0, -1.0]])

    def forces(self, crosswind: FloatArray, speed: float | FloatArray) -> FloatArray:
        """[side, lift, roll, yaw] (N, N m) for crosswind U + u (m/s) and vehicle speed V (m/s).

        Shapes broadcast; the last axis of the result has length 4. A crosswind towards -y
        mirrors the side force, rolling and yawing moments.
        """
        cw = np.asarray(crosswind, dtype=float)
        v = np.asarray(speed, dtype=float)
        v_r2 = cw**2 + v**2
        yaw = np.degrees(np.arctan2(np.abs(cw), v))
        # Linear interpolation in the yaw table: one search, one gather of all four columns.
        i = np.searchsorted(self.yaw_deg, yaw, side="right") - 1
        i = np.minimum(np.maximum(i, 0), self.yaw_deg.size - 2)  # np.clip: twice the calls
        w = ((yaw - self.yaw_deg[i]) / self._yaw_step[i])[..., None]
        coeff = self.coeff[i] * (1.0 - w) + self._coeff_next[i] * w
        sign = self._signs[(cw < 0.0).astype(np.intp)]
        return self.half_rho * v_r2[..., None] * coeff * sign

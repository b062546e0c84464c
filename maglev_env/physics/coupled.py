"""The coupled vehicle / bridge equations of motion (Kwon et al. 2008, Eq. 10, Appendix B).

State X = [q_1..q_n, X_v] (bridge modal coordinates first, then the vehicle DOFs). The vehicle is
joined to the guideway by 2 n_c primary elements (vertical and lateral per magnet). Their relative
displacements are d = G(t) X - r with

    G(t) = [-Phi(t) | E],

E = [ez; ey] the constant vehicle-side map (:class:`~maglev_env.physics.vehicle.VehicleModel`) and
Phi(t) (2 n_c x n) the guideway motion per unit modal coordinate under each magnet: vertical rows
phi_z(x_j) + (e + e_j) phi_t(x_j) (track eccentricity e plus the magnet's lateral offset), lateral
rows phi_y(x_j), at x_j = x_vehicle + a_j. This is Appendix B in factored form:

    M = diag(I, M_v),
    C(t) = diag(2 zeta w, C_v) + G^T diag(c_p) G,    (Boxes II-IV)
    K(t) = diag(w^2, K_v) + G^T diag(k_p) G,         (Boxes VI-VIII)
    F(t) = [F_wind,bridge; F_wind,vehicle] + G^T (k_p r + c_r r' + u) - [Phi_v^T W; 0]  (Box I, B.1)

with W the static magnet loads (the vehicle weight as moving load), r the irregularity under each
magnet (lateral rows zero: the paper's r_h = 0), u the control forces added to the primary
elements (positive pushing magnet and guideway apart, i.e. lifting the bogie and pressing the
guideway down) and c_r = c_p when the irregularity rate drives the EMS damping (``False`` follows
Eq. 4c, which damps z_j' - z_gj' only).

Newmark-beta (average acceleration) needs A(t) = a0 M + a1 C(t) + K(t) = A0 + G^T D G with
D = diag(k_p + a1 c_p) each step. The vehicle block A_vv = A0_vv + E^T D E is constant, so
eliminating the vehicle (Schur complement) leaves the n x n bridge system
S = Lambda + Phi^T Wm Phi with Lambda diagonal and Wm = D - D E A_vv^-1 E^T D constant; S is
solved by the Woodbury identity with one 2 n_c x 2 n_c solve. Nothing is factorised per step,
the cost is linear in n, and every array carries a leading batch axis so many independent
vehicles step together.

Convective rail rate (``include_convective_rate``, off by default as in Appendix B). The rail
under magnet j moves as Phi_j(x_j(t)) q(t) with x_j' = V, so its velocity is
Phi q' + Phi_t q with Phi_t = V dPhi/dx (the chain rule; Appendix B keeps Phi q' only). With the
option the primary dampers act on the full relative velocity G X' + H X, H = [-Phi_t | 0], which
adds the non-symmetric stiffness-like term G^T diag(c_p) H to K(t). dPhi/dx comes from
:attr:`CoupledSystem.slope_table`: central differences of the sampled contact shapes along the
grid (one-sided at its ends), interpolated linearly like the shapes. The term is implicit in
the Newmark step: A = A0 + G^T D G + G^T diag(c_p) H keeps the vehicle block A_vv and turns
the bridge system into S = Lambda + Phi^T Wm Psi with Psi = Phi + diag(c_p / D) Phi_t (the Schur
complement of that A), still solved by Woodbury: (I + Psi Lambda^-1 Phi^T Wm) s = Psi y_l,
x_g = y_l - Lambda^-1 Phi^T Wm s, and the vehicle x_v = A_vv^-1 rhs_v + A_vv^-1 E^T D Psi x_g.
"""

from __future__ import annotations

import math
from collections.abc import Hashable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.linalg import lapack

from ..arrays import FloatArray, IndexArray
from .bridge import ModalBridge
from .newmark import NewmarkCoefficients
from .vehicle import VehicleModel


def _mv(a: FloatArray, x: FloatArray) -> FloatArray:
    """Batched matrix-vector product a[b] @ x[b]."""
    return (a @ x[..., None])[..., 0]


def _mtv(a: FloatArray, x: FloatArray) -> FloatArray:
    """Batched transposed product a[b]^T @ x[b]."""
    return (x[..., None, :] @ a)[..., 0, :]


@dataclass
class CoupledState:
    """Displacements, velocities and accelerations of a batch, each (batch, n_bridge + n_dof)."""

    u: FloatArray
    v: FloatArray
    a: FloatArray

    def copy(self) -> CoupledState:
        return CoupledState(self.u.copy(), self.v.copy(), self.a.copy())


# Per-member constants of CoupledSystem held in member_buffer, in this order.
MEMBER_FIELDS = (
    "kp",
    "cp",
    "cr",
    "static_load",
    "lam",
    "damp_g",
    "mass_v",
    "damp_v",
    "a_vv_inv",
    "p",
    "pt",
    "wm",
)

# The per-member matrices of the Newmark step whose zero entries the structure-of-arrays step
# skips (CoupledSystem.member_nonzero), in its order; mass and damping share one pattern
# because the step sums their products in pairs.
NONZERO_GROUPS = (("mass_v", "damp_v"), ("a_vv_inv",), ("p",), ("pt",), ("wm",))


def nonzero_lists(mask: np.ndarray, width: int) -> np.ndarray:
    """Row r of ``mask`` (rows, cols) as [count, columns where true ascending, zeros]:
    (rows, width + 1) int64, width >= cols."""
    out = np.zeros((mask.shape[0], width + 1), dtype=np.int64)
    for r, row in enumerate(mask):
        where = np.flatnonzero(row)
        out[r, 0] = where.size
        out[r, 1 : 1 + where.size] = where
    return out


class _MemberField:
    """A per-member array of CoupledSystem: a view into its ``member_buffer``, (B, ...).

    The buffer holds each field with the member axis last, (..., B) (see
    :attr:`CoupledSystem.soa`), so that the compiled step reads one quantity of consecutive
    members from consecutive addresses and vectorises across them; this view puts the member
    axis first. Made on each access, so that a copy or a pickle of the system (which copies
    the buffer) stays consistent; written in place (``system.kp[i] = ...``), never rebound.
    """

    def __set_name__(self, owner: type, name: str) -> None:
        self.name = name

    def __get__(self, obj: CoupledSystem | None, objtype: type | None = None) -> Any:
        if obj is None:
            return self
        view = obj._soa_view(self.name)
        return view.transpose((view.ndim - 1, *range(view.ndim - 1)))  # member axis first

    def __set__(self, obj: CoupledSystem, value: Any) -> None:
        raise AttributeError(
            f"{self.name} is a view into member_buffer: assign into it ({self.name}[i] = ...)"
        )


class _SoAViews:
    """``CoupledSystem.soa``: each per-member constant as a contiguous (..., B) view."""

    def __init__(self, system: CoupledSystem) -> None:
        self._system = system

    def __getattr__(self, name: str) -> FloatArray:
        if name not in MEMBER_FIELDS:
            raise AttributeError(name)
        return self._system._soa_view(name)


class CoupledSystem:
    """Eq. 10 for a batch of vehicles on one bridge (or on rigid ground with ``bridge=None``).

    Args:
        vehicles: one model, or one per batch member (same DOFs and magnet layout; masses and
            suspension values may differ, e.g. by payload).
        bridge: modal bridge, or None for a rigid guideway everywhere.
        dt: physics time step (s).
        track_eccentricity_m: lateral offset of the guideway from the girder centre line (m).
        added_damping_ratio: extra modal damping per mode, (n,) or (batch, n) (e.g. aerodynamic,
            Eq. 5), added to the structural damping ratios.
        include_irregularity_rate: damp the irregularity rate in the EMS (see module docstring).
        include_convective_rate: the EMS dampers see the convective rail rate Phi_t q too (see
            module docstring; builds :attr:`slope_table`).
        batch_size: number of members when a single vehicle model is given.
    """

    kp = _MemberField()  # primary stiffness per element (B, 2nc), N/m
    cp = _MemberField()  # primary damping (B, 2nc), N s/m
    cr = _MemberField()  # damping on the irregularity rate (B, 2nc), N s/m
    static_load = _MemberField()  # static magnet loads (B, 2nc), N
    lam = _MemberField()  # diagonal of the bridge block of the effective matrix (B, n)
    damp_g = _MemberField()  # modal damping 2 zeta omega (B, n), 1/s
    mass_v = _MemberField()  # vehicle mass matrices (B, nv, nv)
    damp_v = _MemberField()  # vehicle damping matrices (B, nv, nv)
    a_vv_inv = _MemberField()  # inverse of the vehicle block of the effective matrix
    p = _MemberField()  # D E A_vv^-1 (B, 2nc, nv)
    pt = _MemberField()  # its transpose (B, nv, 2nc)
    wm = _MemberField()  # D - D E A_vv^-1 E^T D (B, 2nc, 2nc)

    def __init__(
        self,
        vehicles: VehicleModel | Sequence[VehicleModel],
        bridge: ModalBridge | None,
        dt: float,
        track_eccentricity_m: float = 3.5,
        added_damping_ratio: FloatArray | None = None,
        include_irregularity_rate: bool = False,
        include_convective_rate: bool = False,
        batch_size: int = 1,
    ) -> None:
        models = [vehicles] * batch_size if isinstance(vehicles, VehicleModel) else list(vehicles)
        if not models:
            raise ValueError("vehicles must hold at least one vehicle model")
        ref = models[0]
        for m in models[1:]:
            if (
                m.n_dof != ref.n_dof
                or not np.array_equal(m.primary_map, ref.primary_map)
                or not np.array_equal(m.contact_x_m, ref.contact_x_m)
                or not np.array_equal(m.contact_y_m, ref.contact_y_m)
            ):
                raise ValueError("all vehicles of a batch need the same DOFs and magnet layout")
        self.vehicle = ref
        self.bridge = bridge
        self.batch = len(models)
        self.coef = NewmarkCoefficients(dt)
        self.include_irregularity_rate = include_irregularity_rate
        self.include_convective_rate = include_convective_rate
        self.n_bridge = 0 if bridge is None else bridge.n_modes
        self.n_vehicle = ref.n_dof
        self.n_dof = self.n_bridge + self.n_vehicle
        self.n_primary = 2 * ref.n_contacts
        self.contact_x = ref.contact_x_m.copy()
        self.rail_offset = track_eccentricity_m + ref.contact_y_m

        b, n, nv, npr = self.batch, self.n_bridge, self.n_vehicle, self.n_primary
        if bridge is not None:
            # Per magnet, on the bridge grid: vertical rail motion phi_z + (e + e_j) phi_t and
            # lateral phi_y, (n_grid, nc, 2, n), so one gather gives all rows of Phi.
            vert = bridge.vertical.T[:, None, :] + (
                self.rail_offset[None, :, None] * bridge.torsional.T[:, None, :]
            )
            lat = np.broadcast_to(bridge.lateral.T[:, None, :], vert.shape)
            self.contact_table = np.ascontiguousarray(np.stack([vert, lat], axis=2))
            self.grid_scale = (bridge.vertical.shape[1] - 1) / bridge.length_m
            self._contact_index = np.arange(ref.n_contacts)
        # dPhi/dx on the same grid (1/m per unit q): central differences of the sampled shapes,
        # one-sided at the ends (the chain rule term of the rail velocity, module docstring).
        self.slope_table: FloatArray | None = None
        if bridge is not None and include_convective_rate:
            self.slope_table = np.gradient(self.contact_table, axis=0) * self.grid_scale
        self.E = ref.primary_map  # (2nc, nv), shared by the batch
        self.eye_p = np.eye(npr)
        self.stiff_v = np.zeros((b, nv, nv))
        self.omega2 = np.zeros((b, n))
        # The per-member constants the compiled step reads live in one buffer (one argument
        # instead of twelve); kp, cp, ... are views into it (see _MemberField).
        shapes = {
            "kp": (b, npr),
            "cp": (b, npr),
            "cr": (b, npr),
            "static_load": (b, npr),
            "lam": (b, n),
            "damp_g": (b, n),
            "mass_v": (b, nv, nv),
            "damp_v": (b, nv, nv),
            "a_vv_inv": (b, nv, nv),
            "p": (b, npr, nv),
            "pt": (b, nv, npr),
            "wm": (b, npr, npr),
        }
        assert tuple(shapes) == MEMBER_FIELDS
        # Stored member axis last (_MemberField): (..., B), contiguous.
        self._member_slices: dict[str, tuple[int, int, tuple[int, ...]]] = {}
        start = 0
        for name, shape in shapes.items():
            size = math.prod(shape)
            self._member_slices[name] = (start, start + size, (*shape[1:], shape[0]))
            start += size
        self.member_buffer = np.zeros(start)
        # Where the matrices of NONZERO_GROUPS can be non-zero: the union over the members of
        # every value set_member has written (so only ever growing), as index lists
        # (nonzero_lists) per group, (len(NONZERO_GROUPS), width, width + 1). Most entries are
        # zero by the model's structure (a diagonal mass matrix, vertical and lateral
        # subsystems joined by few DOFs).
        width = max(nv, npr)
        self._nonzero_masks = [
            np.zeros(shapes[group[0]][1:], dtype=bool) for group in NONZERO_GROUPS
        ]
        self.member_nonzero = np.zeros((len(NONZERO_GROUPS), width, width + 1), dtype=np.int64)
        # How many times set_member gave each member new values: what a cache of matrices
        # built from a member's constants is keyed by.
        self.member_revision = np.zeros(self.batch, dtype=np.int64)
        # K's LU factors kept by static_displacement(reuse=...): member -> (key, lu, piv).
        self._factors: dict[int, tuple[tuple[int, Hashable], FloatArray, IndexArray]] = {}
        added = None if added_damping_ratio is None else np.asarray(added_damping_ratio, float)
        if added is not None and added.ndim == 1:
            added = np.broadcast_to(added, (b, n))
        for i, model in enumerate(models):
            self.set_member(i, model, None if added is None else added[i])

    def _soa_view(self, name: str) -> FloatArray:
        start, stop, shape = self._member_slices[name]
        return self.member_buffer[start:stop].reshape(shape)

    @property
    def soa(self) -> _SoAViews:
        """The per-member constants as stored, member axis last: ``system.soa.kp`` is the
        contiguous (2nc, B) array of which ``system.kp`` (B, 2nc) is the transposed view."""
        return _SoAViews(self)

    def set_member(
        self, i: int, vehicle: VehicleModel, added_damping_ratio: FloatArray | None = None
    ) -> None:
        """Give batch member ``i`` its own vehicle values and added modal damping.

        Recomputes only that member's constants (mass, suspension, the vehicle block of the
        effective matrix and the Schur/Woodbury factors).
        """
        if vehicle.n_dof != self.n_vehicle or not np.array_equal(vehicle.primary_map, self.E):
            raise ValueError("vehicle must have the batch's DOFs and magnet layout")
        c = self.coef
        n, nc = self.n_bridge, self.n_primary // 2
        self.mass_v[i] = vehicle.mass
        self.stiff_v[i] = vehicle.stiffness
        self.damp_v[i] = vehicle.damping
        self.kp[i] = vehicle.primary_stiffness
        self.cp[i] = vehicle.primary_damping
        self.cr[i] = self.cp[i] if self.include_irregularity_rate else 0.0
        self.static_load[i, :nc] = vehicle.static_load_n
        if self.bridge is not None:
            omega = self.bridge.omega
            zeta = self.bridge.damping_ratios.copy()
            if added_damping_ratio is not None:
                zeta = zeta + np.asarray(added_damping_ratio, dtype=float).reshape(n)
            if np.any(zeta < 0):
                raise ValueError(
                    "total modal damping ratio must be >= 0 (aerodynamic damping below minus "
                    "the structural damping means flutter, outside the model)"
                )
            self.omega2[i] = omega**2
            self.damp_g[i] = 2.0 * zeta * omega
        self.lam[i] = c.a0 + c.a1 * self.damp_g[i] + self.omega2[i]  # diagonal of A0 (bridge)
        d = self.kp[i] + c.a1 * self.cp[i]
        a_vv = c.a0 * vehicle.mass + c.a1 * vehicle.damping + vehicle.stiffness
        a_vv = a_vv + self.E.T @ (d[:, None] * self.E)
        a_vv_inv = np.linalg.inv(a_vv)
        de = d[:, None] * self.E  # D E
        p = de @ a_vv_inv  # D E A_vv^-1 (on contiguous operands; the stored views are strided)
        self.a_vv_inv[i] = a_vv_inv
        self.p[i] = p
        self.pt[i] = p.T
        self.wm[i] = np.diag(d) - p @ de.T
        self._grow_nonzero(i)
        self.member_revision[i] += 1

    def _grow_nonzero(self, i: int) -> None:
        """Add member ``i``'s non-zero entries to :attr:`member_nonzero`."""
        width = self.member_nonzero.shape[1]
        for g, (group, mask) in enumerate(zip(NONZERO_GROUPS, self._nonzero_masks, strict=True)):
            member = np.zeros_like(mask)
            for name in group:
                member |= getattr(self, name)[i] != 0.0
            if (member & ~mask).any():
                mask |= member
                lists = nonzero_lists(mask, width)
                self.member_nonzero[g, : mask.shape[0]] = lists

    # -- geometry -------------------------------------------------------------------------------

    def contact_shapes(self, x_vehicle: FloatArray) -> FloatArray:
        """Phi at vehicle positions ``x_vehicle`` (batch,) or (steps, batch): (..., 2nc, n)."""
        return self._gather(self.contact_table if self.bridge is not None else None, x_vehicle)

    def contact_slopes(self, x_vehicle: FloatArray) -> FloatArray:
        """dPhi/dx at vehicle positions ``x_vehicle`` (..., 2nc, n) in 1/m per unit q, from
        :attr:`slope_table` (needs ``include_convective_rate``); zero off the bridge."""
        if self.bridge is not None and self.slope_table is None:
            raise ValueError("contact_slopes needs include_convective_rate=True")
        return self._gather(self.slope_table, x_vehicle)

    def _gather(self, table: FloatArray | None, x_vehicle: FloatArray) -> FloatArray:
        """Rows of ``table`` (n_grid, nc, 2, n) at the magnets, linear between grid points."""
        x = np.asarray(x_vehicle, dtype=float)
        if table is None:
            return np.zeros((*x.shape, self.n_primary, 0))
        n_grid = table.shape[0]
        s = (x[..., None] + self.contact_x) * self.grid_scale
        on = (s >= 0.0) & (s <= n_grid - 1)
        s = np.minimum(np.maximum(s, 0.0), n_grid - 1)  # np.clip: twice the calls
        i0 = np.minimum(s.astype(np.intp), n_grid - 2)
        w = ((s - i0) * on)[..., None, None]
        rows = table[i0, self._contact_index] * ((1.0 - w) * on[..., None, None])
        rows += table[i0 + 1, self._contact_index] * w
        # (..., nc, 2, n) -> (..., 2nc, n): vertical rows first, then lateral.
        return rows.swapaxes(-3, -2).reshape(*x.shape, self.n_primary, self.n_bridge)

    # -- forces ---------------------------------------------------------------------------------

    def external_force(
        self,
        phi: FloatArray,
        f_bridge: FloatArray | None,
        f_vehicle: FloatArray | None,
        irregularity: FloatArray | None,
        irregularity_rate: FloatArray | None = None,
        control: FloatArray | None = None,
        members: np.ndarray | None = None,
    ) -> FloatArray:
        """F(t) of Eq. 10 for the batch, (batch, n_dof), or for the rows of the batch members
        ``members`` (their stiffness, damping and static loads); ``None`` inputs are zero. The
        one numpy form of F(t): the engine and the crossings call it, the compiled step is
        tested against it.

        Args:
            phi: contact shapes (batch, 2nc, n).
            f_bridge: modal wind forces (batch, n), N sqrt(kg)^-1 units of q.
            f_vehicle: generalised wind forces on the vehicle DOFs (batch, n_vehicle).
            irregularity: r under each primary element (batch, 2nc) (m), vertical rows first.
            irregularity_rate: dr/dt (batch, 2nc) (m/s), used when the EMS damps it.
            control: forces added to the primary elements (batch, 2nc) (N).
        """
        rows = slice(None) if members is None else members
        b = self.batch if members is None else len(members)
        s = np.zeros((b, self.n_primary))
        if irregularity is not None:
            s += self.kp[rows] * irregularity
        if irregularity_rate is not None and self.include_irregularity_rate:
            s += self.cr[rows] * irregularity_rate
        if control is not None:
            s += control
        f = np.zeros((b, self.n_dof))
        n = self.n_bridge
        if n:
            f[:, :n] = -_mtv(phi, s + self.static_load[rows])
            if f_bridge is not None:
                f[:, :n] += f_bridge
        f[:, n:] = s @ self.E
        if f_vehicle is not None:
            f[:, n:] += f_vehicle
        return f

    # -- dense matrices (static solution, verification) -----------------------------------------

    def matrices(
        self, phi: FloatArray, member: int = 0, phi_rate: FloatArray | None = None
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Dense (M, C, K) of Eq. 10 for one batch member with contact shapes phi (2nc, n);
        with ``phi_rate`` (Phi_t = V dPhi/dx, (2nc, n)) K gains G^T diag(c_p) H (module
        docstring)."""
        n, nv = self.n_bridge, self.n_vehicle
        g = np.hstack([-phi, self.E])
        mass = np.zeros((self.n_dof, self.n_dof))
        mass[:n, :n] = np.eye(n)
        mass[n:, n:] = self.mass_v[member]
        damp = g.T @ (self.cp[member][:, None] * g)
        stiff = g.T @ (self.kp[member][:, None] * g)
        damp[:n, :n] += np.diag(self.damp_g[member])
        stiff[:n, :n] += np.diag(self.omega2[member])
        damp[n:, n:] += self.damp_v[member]
        stiff[n:, n:] += self.stiff_v[member]
        if phi_rate is not None and n:
            # Convective rail rate: G^T diag(c_p) H, H = [-Phi_t | 0] (chain rule, docstring).
            stiff[:, :n] -= g.T @ (self.cp[member][:, None] * phi_rate)
        assert mass.shape == (n + nv, n + nv)
        return mass, damp, stiff

    def static_state(self, phi: FloatArray, force: FloatArray) -> CoupledState:
        """At rest in static equilibrium K X = F for every member (phi (batch, 2nc, n))."""
        u = np.empty((self.batch, self.n_dof))
        for i in range(self.batch):
            u[i] = self.static_displacement(phi[i], force[i], i)
        zero = np.zeros_like(u)
        state = CoupledState(u, zero, zero.copy())
        state.a = self.acceleration(state, phi, force)
        return state

    def static_displacement(
        self,
        phi: FloatArray,
        force: FloatArray,
        member: int,
        phi_rate: FloatArray | None = None,
        reuse: Hashable | None = None,
    ) -> FloatArray:
        """Solution of K X = F for one member (phi (2nc, n), force (n_dof,), K as
        :meth:`matrices` with ``phi_rate``), by LAPACK's getrf and getrs (gesv's two halves,
        as ``np.linalg.solve``, without its wrapper).

        ``reuse``: a key that stands for this ``phi`` and ``phi_rate`` (a caller that solves at
        the same place again, as a reset at the route's start). K's LU factors are then kept
        for the member under that key and its :attr:`member_revision`, so that new constants
        from :meth:`set_member` refactor K; ``None`` factors K afresh.
        """
        key = (int(self.member_revision[member]), reuse)
        kept = self._factors.get(member) if reuse is not None else None
        if kept is not None and kept[0] == key:
            lu, piv = kept[1], kept[2]
        else:
            lu, piv, info = lapack.dgetrf(self.stiffness(phi, member, phi_rate))
            if info != 0:
                raise np.linalg.LinAlgError(f"the stiffness of member {member} is singular")
            if reuse is not None:
                self._factors[member] = (key, lu, piv)
        x, _ = lapack.dgetrs(lu, piv, force)
        return np.asarray(x, dtype=np.float64)

    def stiffness(
        self, phi: FloatArray, member: int = 0, phi_rate: FloatArray | None = None
    ) -> FloatArray:
        """The K of :meth:`matrices` alone (the same operations, without M and C)."""
        n = self.n_bridge
        g = np.hstack([-phi, self.E])
        stiff = g.T @ (self.kp[member][:, None] * g)
        stiff[:n, :n] += np.diag(self.omega2[member])
        stiff[n:, n:] += self.stiff_v[member]
        if phi_rate is not None and n:
            stiff[:, :n] -= g.T @ (self.cp[member][:, None] * phi_rate)
        return stiff

    def acceleration(self, state: CoupledState, phi: FloatArray, force: FloatArray) -> FloatArray:
        """M^-1 (F - C v - K u): the acceleration that satisfies Eq. 10 for the given state."""
        a = np.empty_like(state.u)
        for i in range(self.batch):
            m, c, k = self.matrices(phi[i], i)
            a[i] = np.linalg.solve(m, force[i] - c @ state.v[i] - k @ state.u[i])
        return a

    # -- time step ------------------------------------------------------------------------------

    def step(
        self,
        state: CoupledState,
        phi_next: FloatArray,
        force_next: FloatArray,
        phi_rate: FloatArray | None = None,
    ) -> None:
        """Advance ``state`` in place by one Newmark step to t_n+1.

        Args:
            state: the batch state at t_n.
            phi_next: contact shapes at t_n+1 (batch, 2nc, n).
            force_next: F(t_n+1) from :meth:`external_force` (batch, n_dof).
            phi_rate: Phi_t = V dPhi/dx at t_n+1 (batch, 2nc, n) for the convective rail rate,
                implicit in the step (module docstring); None: Appendix B without it.
        """
        c = self.coef
        n = self.n_bridge
        u, v, a = state.u, state.v, state.a
        # The member constants as (B, ...) contiguous copies: the stored (..., B) order would
        # send the batched products down numpy's strided loops, whose rounding differs from a
        # single member's.
        mass_v, damp_v, a_vv_inv, p, pt, wm = (
            np.ascontiguousarray(x)
            for x in (self.mass_v, self.damp_v, self.a_vv_inv, self.p, self.pt, self.wm)
        )
        y = c.a1 * u + c.a4 * v
        z = c.a0 * u + c.a2 * v + c.a3 * a
        if c.a5:
            y += c.a5 * a
        yv = y[:, n:]
        # C(t_n+1) y = C0 y + G^T (c_p * G y), with G y = -Phi y_g + E y_v.
        gy = yv @ self.E.T
        if n:
            gy -= _mv(phi_next, y[:, :n])
        cgy = self.cp * gy
        rhs_v = force_next[:, n:] + _mv(mass_v, z[:, n:]) + _mv(damp_v, yv) + cgy @ self.E
        u_new = np.empty_like(u)
        if n:
            # Schur complement on the vehicle: rhs_g + Phi^T (P rhs_v) - Phi^T (c_p G y).
            rhs_g = force_next[:, :n] + z[:, :n] + self.damp_g * y[:, :n]
            rhs_g += _mtv(phi_next, _mv(p, rhs_v) - cgy)
            # Woodbury: (Lambda + Phi^T Wm Phi)^-1 without inverting Wm.
            yl = rhs_g / self.lam
            phi_l = phi_next / self.lam[:, None, :]
            psi, psi_l = phi_next, phi_l
            if phi_rate is not None:
                # S = Lambda + Phi^T Wm Psi, Psi = Phi + diag(c_p / D) Phi_t (module docstring).
                psi = phi_next + (self.cp / (self.kp + c.a1 * self.cp))[..., None] * phi_rate
                psi_l = psi / self.lam[:, None, :]
            cap = self.eye_p + (psi_l @ phi_next.transpose(0, 2, 1)) @ wm
            s = np.linalg.solve(cap, _mv(psi, yl)[..., None])[..., 0]
            xg = yl - _mtv(phi_l, _mv(wm, s))
            u_new[:, :n] = xg
            u_new[:, n:] = _mv(a_vv_inv, rhs_v) + _mv(pt, _mv(psi, xg))
        else:
            u_new[:, n:] = _mv(a_vv_inv, rhs_v)
        a_new = c.a0 * (u_new - u) - c.a2 * v - c.a3 * a
        v += c.a6 * a + c.a7 * a_new
        state.u = u_new
        state.a = a_new

    # -- outputs --------------------------------------------------------------------------------

    def primary_relative(self, state: CoupledState, phi: FloatArray) -> FloatArray:
        """G X: magnet minus guideway displacement per primary element (batch, 2nc) (m)."""
        return self.relative(state.u, phi)

    def relative(self, x: FloatArray, phi: FloatArray) -> FloatArray:
        """G x for rows x (k, n_dof) of displacements or velocities: magnet minus guideway."""
        n = self.n_bridge
        rel = x[:, n:] @ self.E.T
        if n:
            rel -= _mv(phi, x[:, :n])
        return rel

    def guideway_motion(self, state: CoupledState, phi: FloatArray) -> FloatArray:
        """Guideway displacement under each primary element, Phi q (batch, 2nc) (m)."""
        n = self.n_bridge
        if not n:
            return np.zeros((self.batch, self.n_primary))
        return _mv(phi, state.u[:, :n])

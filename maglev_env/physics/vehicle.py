"""Vehicle models: matrices from the energies of Kwon et al. (2008), Eq. 3-4, Boxes IV-VIII.

A :class:`VehicleModel` is the vehicle as the coupled stepper sees it: a mass matrix, the internal
(secondary suspension) stiffness and damping, and ``n_contacts`` magnets, each with a vertical and
a lateral primary element (spring and dashpot) between a vehicle point and the guideway. The
primary elements are described by two constant maps from the vehicle DOFs:

- ``ez`` (n_contacts x n_dof): vertical displacement of magnet j (the bogie heave z_j);
- ``ey`` (n_contacts x n_dof): lateral displacement of magnet j, y_cj = y_c + th_z a_j (Eq. 3a).

With guideway motion z_gj, y_gj and irregularity r_vj under magnet j, the primary element
relative displacements are d_vj = z_j - z_gj - r_vj and d_hj = y_cj - y_gj; their potential
1/2 k_v d_v^2 + 1/2 k_h d_h^2 is the primary part of Eq. 4b, the dissipation 1/2 c_v d_v'^2 +
1/2 c_h d_h'^2 that of Eq. 4c. Everything here is measured from static equilibrium on a rigid
guideway, so the weights cancel (Eq. 4b's static terms) and only reach the bridge as the
moving load ``static_load_n`` (Appendix B, Eq. B.1).

The 11-DOF UTM-01 (:func:`utm01_model`) has DOFs, in the order of Eq. 10,
X_v = [y_c, z_c, th_x, th_y, th_z, z_1 .. z_6].
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import scipy.linalg

from ..arrays import FloatArray
from .params import VehicleParams

UTM01_DOF_NAMES: tuple[str, ...] = (
    "cabin sway y_c",
    "cabin heave z_c",
    "cabin roll th_x",
    "cabin pitch th_y",
    "cabin yaw th_z",
    "bogie 1 heave z_1",
    "bogie 2 heave z_2",
    "bogie 3 heave z_3",
    "bogie 4 heave z_4",
    "bogie 5 heave z_5",
    "bogie 6 heave z_6",
)
"""DOF order of Eq. 10 (units m for translations, rad for rotations)."""

# Indices of the cabin DOFs in the UTM-01 state.
SWAY, HEAVE, ROLL, PITCH, YAW = 0, 1, 2, 3, 4
BOGIE0 = 5


@dataclass(frozen=True)
class VehicleModel:
    """A linear vehicle coupled to the guideway through primary elements at its magnets.

    Attributes:
        dof_names: name of each DOF.
        mass: M_v (n_dof x n_dof), kg / kg m^2.
        stiffness: internal stiffness K_v without the primary elements (n_dof x n_dof).
        damping: internal damping C_v without the primary elements (n_dof x n_dof).
        contact_x_m: a_j, longitudinal magnet positions from the vehicle centre (m).
        contact_y_m: e_j, lateral magnet positions from the vehicle centre (m).
        ez: vertical magnet displacement map (n_contacts x n_dof).
        ey: lateral magnet displacement map (n_contacts x n_dof).
        kv, cv: vertical primary stiffness (N/m) and damping (N s/m) per magnet.
        kh, ch: lateral primary stiffness (N/m) and damping (N s/m) per magnet.
        static_load_n: weight carried by each magnet in static equilibrium (N, downward on the
            guideway).
        aero_map: maps [side force, lift, roll moment, yaw moment] on the cabin to generalised
            forces (n_dof x 4); zero rows for a vehicle without aerodynamics.
    """

    dof_names: tuple[str, ...]
    mass: FloatArray
    stiffness: FloatArray
    damping: FloatArray
    contact_x_m: FloatArray
    contact_y_m: FloatArray
    ez: FloatArray
    ey: FloatArray
    kv: FloatArray
    cv: FloatArray
    kh: FloatArray
    ch: FloatArray
    static_load_n: FloatArray
    aero_map: FloatArray

    @property
    def n_dof(self) -> int:
        return self.mass.shape[0]

    @property
    def n_contacts(self) -> int:
        return self.ez.shape[0]

    @property
    def primary_map(self) -> FloatArray:
        """E = [ez; ey] (2 n_contacts x n_dof): vertical rows first, then lateral."""
        return np.vstack([self.ez, self.ey])

    @property
    def primary_stiffness(self) -> FloatArray:
        return np.concatenate([self.kv, self.kh])

    @property
    def primary_damping(self) -> FloatArray:
        return np.concatenate([self.cv, self.ch])

    def rigid_guideway_matrices(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(M, C, K) of the vehicle alone on a rigid guideway (paper section 4.1)."""
        e = self.primary_map
        k = self.stiffness + e.T @ (self.primary_stiffness[:, None] * e)
        c = self.damping + e.T @ (self.primary_damping[:, None] * e)
        return self.mass, c, k


def utm01_model(params: VehicleParams) -> VehicleModel:
    """Assemble the 11-DOF UTM-01 model (Eq. 3-4; Boxes IV, V and VIII).

    Secondary suspension j joins the cabin point above bogie j, z_cj = z_c - th_y a_j + th_x e_j
    (Eq. 3b), and the bogie heave z_j. Bogies sway and yaw with the cabin (Eq. 3a), so their mass
    enters the sway and yaw rows of the mass matrix (Box V).
    """
    a = np.asarray(params.bogie_x_m, dtype=float)
    e = np.asarray(params.bogie_y_m, dtype=float)
    n = 11
    m_c = params.loaded_cabin_mass_kg
    m_b = params.bogie_mass_kg
    s = params.inertia_scale

    # Box V: kinetic energy of Eq. 4a with y_j = y_c + th_z a_j.
    mass = np.zeros((n, n))
    mass[SWAY, SWAY] = m_c + 6.0 * m_b
    mass[SWAY, YAW] = mass[YAW, SWAY] = float(np.sum(a) * m_b)
    mass[HEAVE, HEAVE] = m_c
    mass[ROLL, ROLL] = params.cabin_roll_inertia_kg_m2 * s
    mass[PITCH, PITCH] = params.cabin_pitch_inertia_kg_m2 * s
    mass[YAW, YAW] = params.cabin_yaw_inertia_kg_m2 * s + float(np.sum(a**2) * m_b)
    for j in range(6):
        mass[BOGIE0 + j, BOGIE0 + j] = m_b

    # Secondary element j: relative displacement z_cj - z_j = b_j . X_v (Eq. 3b, 4b).
    b = np.zeros((6, n))
    b[:, HEAVE] = 1.0
    b[:, ROLL] = e
    b[:, PITCH] = -a
    b[np.arange(6), BOGIE0 + np.arange(6)] = -1.0
    ks = np.full(6, params.secondary_vertical_stiffness_n_m)
    cs = np.full(6, params.secondary_vertical_damping_n_s_m)
    stiffness = b.T @ (ks[:, None] * b)  # Box VIII (secondary part)
    damping = b.T @ (cs[:, None] * b)  # Box IV (secondary part)

    ez = np.zeros((6, n))
    ez[np.arange(6), BOGIE0 + np.arange(6)] = 1.0
    ey = np.zeros((6, n))
    ey[:, SWAY] = 1.0
    ey[:, YAW] = a

    aero_map = np.zeros((n, 4))
    aero_map[SWAY, 0] = aero_map[HEAVE, 1] = aero_map[ROLL, 2] = aero_map[YAW, 3] = 1.0

    model = VehicleModel(
        dof_names=UTM01_DOF_NAMES,
        mass=mass,
        stiffness=stiffness,
        damping=damping,
        contact_x_m=a,
        contact_y_m=e,
        ez=ez,
        ey=ey,
        kv=np.full(6, params.primary_vertical_stiffness_n_m),
        cv=np.full(6, params.primary_vertical_damping_n_s_m),
        kh=np.full(6, params.k_h),
        ch=np.full(6, params.c_h),
        static_load_n=np.zeros(6),
        aero_map=aero_map,
    )
    gravity = np.zeros(n)
    gravity[HEAVE] = -m_c * params.gravity_m_s2
    gravity[BOGIE0:] = -m_b * params.gravity_m_s2
    return with_static_loads(model, gravity)


def with_static_loads(model: VehicleModel, gravity_force: FloatArray) -> VehicleModel:
    """Return ``model`` with the magnet loads of static equilibrium under ``gravity_force``.

    Solves K X_s = F_gravity on a rigid guideway; the vertical primary forces -k_v (ez X_s) then
    carry the weight. They are the moving loads of Eq. B.1.
    """
    _, _, k = model.rigid_guideway_matrices()
    x_static = np.linalg.solve(k, gravity_force)
    load = -model.kv * (model.ez @ x_static)
    return replace(model, static_load_n=load)


def sprung_mass_model(
    mass_kg: float, stiffness_n_m: float, damping_n_s_m: float = 0.0, gravity_m_s2: float = 9.81
) -> VehicleModel:
    """A single sprung mass on one vertical spring (Biggs 1964; Yang and Yau 1997).

    Used to verify the coupled stepper against the classic sprung-mass-on-beam solutions.
    """
    one = np.ones((1, 1))
    model = VehicleModel(
        dof_names=("mass heave",),
        mass=mass_kg * one,
        stiffness=np.zeros((1, 1)),
        damping=np.zeros((1, 1)),
        contact_x_m=np.zeros(1),
        contact_y_m=np.zeros(1),
        ez=one.copy(),
        ey=np.zeros((1, 1)),
        kv=np.array([stiffness_n_m]),
        cv=np.array([damping_n_s_m]),
        kh=np.zeros(1),
        ch=np.zeros(1),
        static_load_n=np.zeros(1),
        aero_map=np.zeros((1, 4)),
    )
    return with_static_loads(model, np.array([-mass_kg * gravity_m_s2]))


@dataclass(frozen=True)
class VehicleMode:
    """One undamped natural mode of the vehicle alone on a rigid guideway."""

    name: str
    frequency_hz: float
    shape: FloatArray


_BOGIE_PATTERNS = ("bounce", "pitch", "roll", "pitch-roll (warp)", "bending", "bending-roll")


def _bogie_pattern_basis(a: FloatArray, e: FloatArray) -> FloatArray:
    bend = a**2 - np.mean(a**2)
    basis = np.stack([np.ones_like(a), a, e, a * e, bend, bend * e])
    return basis / np.linalg.norm(basis, axis=1, keepdims=True)


def utm01_modes(params: VehicleParams) -> list[VehicleMode]:
    """Natural frequencies and mode names of the UTM-01 alone on a rigid guideway.

    Names come from the DOF group that holds most of the mode's kinetic energy; bogie-dominated
    modes are named by the pattern of the six bogie heaves (bounce, pitch, roll, ...).
    """
    model = utm01_model(params)
    m, _, k = model.rigid_guideway_matrices()
    eigvals, vectors = scipy.linalg.eigh(k, m)
    basis = _bogie_pattern_basis(model.contact_x_m, model.contact_y_m)
    cabin_names = ("sway", "heave", "roll", "pitch", "yaw")
    modes = []
    for lam, vec in zip(eigvals, vectors.T, strict=True):
        energy = vec * (m @ vec)
        groups = np.array([*np.abs(energy[:5]), np.abs(energy[BOGIE0:]).sum()])
        dominant = int(np.argmax(groups))
        if dominant < 5:
            name = f"cabin {cabin_names[dominant]}"
        else:
            pattern = int(np.argmax(np.abs(basis @ vec[BOGIE0:])))
            name = f"bogie {_BOGIE_PATTERNS[pattern]}"
        freq = float(np.sqrt(max(lam, 0.0)) / (2.0 * np.pi))
        modes.append(VehicleMode(name=name, frequency_hz=freq, shape=vec))
    return modes

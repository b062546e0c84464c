"""Verification of the coupled vehicle / bridge stepper (maglev_env.physics.coupled).

The crossings are checked against an independent reference: the equations of motion written here
force by force from the energies of Kwon et al. (2008), Eq. 1-4 (secondary and primary springs
and dampers, modal bridge, moving magnet loads), integrated by ``scipy.integrate.solve_ivp``. The
reference takes only exogenous data from the package (roughness profile, wind tables, mode
shapes, parameters); it never touches the stepper's matrices.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
import pytest
from numpy.typing import NDArray
from scipy.integrate import solve_ivp

from maglev_env.physics.aero import VehicleAerodynamics, aerodynamic_damping_ratios
from maglev_env.physics.bridge import ModalBridge, paper_bridge
from maglev_env.physics.coupled import CoupledState, CoupledSystem
from maglev_env.physics.newmark import NewmarkCoefficients, NewmarkIntegrator
from maglev_env.physics.params import VehicleParams
from maglev_env.physics.roughness import RoughnessParams
from maglev_env.physics.simulate import Crossing, Scenario, SimulationConfig
from maglev_env.physics.vehicle import VehicleModel, utm01_model

FloatArray = NDArray[np.float64]

N_VEHICLE = 11
CABIN = ("sway y_c", "heave z_c", "roll th_x", "pitch th_y", "yaw th_z")
DT = 0.002  # the default physics step of SimulationConfig
SEED = 3
APPROACH_M = 20.0  # the front magnets reach the deck after 0.6 s at 100 km/h


# --- independent reference ------------------------------------------------------------------


def box_v_mass(p: VehicleParams) -> FloatArray:
    """Vehicle mass matrix of Box V: bogies sway and yaw with the cabin (Eq. 3a)."""
    a = np.asarray(p.bogie_x_m, dtype=float)
    m_b = p.bogie_mass_kg
    scale = p.inertia_scale
    m = np.zeros((N_VEHICLE, N_VEHICLE))
    m[0, 0] = p.loaded_cabin_mass_kg + 6.0 * m_b
    m[0, 4] = m[4, 0] = m_b * a.sum()
    m[1, 1] = p.loaded_cabin_mass_kg
    m[2, 2] = p.cabin_roll_inertia_kg_m2 * scale
    m[3, 3] = p.cabin_pitch_inertia_kg_m2 * scale
    m[4, 4] = p.cabin_yaw_inertia_kg_m2 * scale + m_b * np.sum(a**2)
    m[5:, 5:] = m_b * np.eye(6)
    return m


def magnet_loads(p: VehicleParams) -> FloatArray:
    """Static magnet loads W_j (N): cabin weight on equal secondary springs plus the bogie.

    Equal springs under a rigid cabin carry forces linear in the bogie position, F_j = c0 + c1 a_j
    + c2 e_j, fixed by the cabin's force and two moment balances about its centre of mass.
    """
    a = np.asarray(p.bogie_x_m, dtype=float)
    e = np.asarray(p.bogie_y_m, dtype=float)
    basis = np.stack([np.ones(6), a, e], axis=1)
    balance = np.array([p.loaded_cabin_mass_kg * p.gravity_m_s2, 0.0, 0.0])
    coeff = np.linalg.solve(basis.T @ basis, balance)
    return basis @ coeff + p.bogie_mass_kg * p.gravity_m_s2


class EnergyReference:
    """Eq. 10 for one crossing, assembled element by element (Eq. 1-4), for ``solve_ivp``.

    State y = [q, X_v, q', X_v'] with X_v = [y_c, z_c, th_x, th_y, th_z, z_1..z_6] measured from
    static equilibrium on rigid ground, so gravity reaches the bridge only as the magnet loads.
    """

    def __init__(self, crossing: Crossing) -> None:
        cfg = crossing.config
        p = cfg.vehicle
        self.a = np.asarray(p.bogie_x_m, dtype=float)
        self.e = np.asarray(p.bogie_y_m, dtype=float)
        self.mass_inv = np.linalg.inv(box_v_mass(p))
        self.loads = magnet_loads(p)
        self.ks, self.cs = p.secondary_vertical_stiffness_n_m, p.secondary_vertical_damping_n_s_m
        self.kv, self.cv = p.primary_vertical_stiffness_n_m, p.primary_vertical_damping_n_s_m
        self.kh, self.ch = p.k_h, p.c_h
        self.speed = crossing.scenario.speed_kmh / 3.6
        self.x0 = -cfg.approach_m
        self.rails = (self.e < 0).astype(np.intp)  # 0 left rail, 1 right rail
        self.profile = crossing.roughness
        self.bridge: ModalBridge | None = crossing.bridge
        self.n = 0 if self.bridge is None else self.bridge.n_modes
        # Vertical rail motion is z_g + (e + e_j) theta_g (track eccentricity plus magnet offset).
        self.rail_offset = cfg.deck.track_eccentricity_m + self.e
        air = cfg.wind.air_density_kg_m3
        self.mean_wind = crossing.scenario.effective_wind_speed
        self.aero = VehicleAerodynamics(cfg.vehicle_aero, air)
        # The crosswind at the vehicle and the modal wind forces are tabulated on the wind grid
        # and linear in time between its samples: tabulate them once, interpolate in rhs.
        self.t_wind = np.asarray(crossing.wind.t, dtype=float)
        self.dt_wind = float(self.t_wind[1] - self.t_wind[0])
        table = crossing.inputs(self.t_wind)
        self.u_wind = np.asarray(table["wind_u"], dtype=float)
        self.f_wind = None if table["f_bridge"] is None else np.asarray(table["f_bridge"])
        if self.bridge is not None:
            self.omega = self.bridge.omega
            zeta = self.bridge.damping_ratios + aerodynamic_damping_ratios(
                self.bridge, cfg.deck, self.mean_wind, air
            )
            self.modal_damping = 2.0 * zeta * self.omega

    def rhs(self, t: float, y: FloatArray) -> FloatArray:
        n, nv = self.n, N_VEHICLE
        a, e = self.a, self.e
        x = self.x0 + self.speed * t
        xj = x + a
        disp, vel = y[n : n + nv], y[2 * n + nv :]
        # Secondary spring/damper j between the cabin point above bogie j (Eq. 3b) and bogie j.
        z_cj = disp[1] - disp[3] * a + disp[2] * e
        dz_cj = vel[1] - vel[3] * a + vel[2] * e
        f_sec = self.ks * (z_cj - disp[5:]) + self.cs * (dz_cj - vel[5:])
        # Lateral magnet displacement y_c + a_j th_z (Eq. 3a).
        y_j = disp[0] + a * disp[4]
        dy_j = vel[0] + a * vel[4]
        r = self.profile.elevation_many(xj, self.rails)
        if n:
            q, dq = y[:n], y[n + nv : 2 * n + nv]
            shapes = self.bridge.shapes_at(xj)  # (6, 3, n): vertical, lateral, torsional
            phi_v = shapes[:, 0, :] + self.rail_offset[:, None] * shapes[:, 2, :]
            phi_h = shapes[:, 1, :]
            z_rail, dz_rail = phi_v @ q + r, phi_v @ dq
            y_rail, dy_rail = phi_h @ q, phi_h @ dq
        else:
            z_rail, dz_rail, y_rail, dy_rail = r, 0.0, 0.0, 0.0
        # Primary EMS elements (Eq. 4b-c): the damper sees the rail motion rate without the
        # irregularity rate (include_irregularity_rate=False, the default).
        f_vert = self.kv * (disp[5:] - z_rail) + self.cv * (vel[5:] - dz_rail)
        f_lat = self.kh * (y_j - y_rail) + self.ch * (dy_j - dy_rail)

        s = t / self.dt_wind
        i = min(int(s), self.t_wind.size - 2)
        w = s - i
        u = (1.0 - w) * self.u_wind[i] + w * self.u_wind[i + 1]
        side, lift, roll, yaw = self.aero.forces(self.mean_wind + u, self.speed)

        # Generalised forces: each element force times d(its elongation)/d(DOF), with sign.
        gen = np.empty(nv)
        gen[0] = side - f_lat.sum()
        gen[1] = lift - f_sec.sum()
        gen[2] = roll - f_sec @ e
        gen[3] = f_sec @ a
        gen[4] = yaw - f_lat @ a
        gen[5:] = f_sec - f_vert
        out = np.empty_like(y)
        out[: n + nv] = y[n + nv :]
        out[2 * n + nv :] = self.mass_inv @ gen
        if n:
            f_modal = (1.0 - w) * self.f_wind[i] + w * self.f_wind[i + 1]
            # The magnets pull the rail by their element forces and press it by their weight.
            load = (f_vert - self.loads) @ phi_v + f_lat @ phi_h + f_modal
            out[n + nv : 2 * n + nv] = load - self.modal_damping * dq - self.omega**2 * q
        return out

    def breakpoints(self, t_end: float) -> FloatArray:
        """Times in (0, t_end) where an input has a kink (linear interpolation nodes)."""
        times = [self.t_wind]
        prof = self.profile
        for a in np.unique(self.a):
            lo = self.x0 + a
            hi = lo + self.speed * t_end
            k = np.arange(math.ceil((lo - prof.x0) / prof.dx), math.floor((hi - prof.x0) / prof.dx))
            times.append((prof.x0 + prof.dx * k - lo) / self.speed)
            if self.bridge is not None:
                grid = self.bridge.grid_m
                times.append((grid[(grid > lo) & (grid < hi)] - lo) / self.speed)
        t = np.unique(np.concatenate(times))
        return t[(t > 0.0) & (t < t_end)]

    def integrate(self, y0: FloatArray, t_out: FloatArray) -> FloatArray:
        """States at t_out (increasing, from 0), integrating between the input kinks.

        Every input is smooth between consecutive kinks, so DOP853 runs one segment at a time;
        segments are shorter than the 0.9 ms a magnet takes to cross one roughness grid cell,
        far below the 18 ms period of the shortest (0.5 m) roughness wave at 100 km/h.
        """
        kinks = self.breakpoints(float(t_out[-1]))
        # Drop kinks within 1 ns of an output time: a sliver step there changes nothing.
        near = np.abs(kinks[:, None] - t_out[None, :]).min(axis=1) < 1e-9
        edges = np.unique(np.concatenate([t_out, kinks[~near]]))
        wanted = set(np.searchsorted(edges, t_out).tolist())
        out = np.empty((t_out.size, y0.size))
        out[0] = y0
        y = y0.copy()
        row = 1
        for k in range(1, edges.size):
            h = float(edges[k] - edges[k - 1])
            sol = solve_ivp(
                self.rhs,
                (edges[k - 1], edges[k]),
                y,
                method="DOP853",
                rtol=1e-9,
                atol=1e-12,
                first_step=h,
                max_step=h,
            )
            assert sol.success, sol.message
            y = sol.y[:, -1]
            if k in wanted:
                out[row] = y
                row += 1
        assert row == t_out.size
        return out

    def accelerations(self, t: FloatArray, states: FloatArray) -> FloatArray:
        half = self.n + N_VEHICLE
        return np.array([self.rhs(float(tk), yk)[half:] for tk, yk in zip(t, states, strict=True)])


def rel_rms(value: FloatArray, reference: FloatArray) -> float:
    """RMS of the error over RMS of the reference signal."""
    return float(np.sqrt(np.mean((value - reference) ** 2)) / np.sqrt(np.mean(reference**2)))


# --- crossings ------------------------------------------------------------------------------


@dataclass
class Comparison:
    """Stepper and reference histories over one window of a crossing."""

    n: int
    acc: FloatArray  # stepper, dt = DT: (N + 1, n_dof)
    disp: FloatArray
    acc_half: FloatArray  # stepper, dt = DT / 2: (2 N + 1, n_dof)
    acc_ref: FloatArray  # reference on the DT / 2 grid
    disp_ref: FloatArray


def half_step_history(crossing: Crossing, t: FloatArray) -> FloatArray:
    """Vehicle and bridge accelerations of the same crossing stepped at t[1] - t[0]."""
    cfg = crossing.config
    added = None
    if crossing.bridge is not None:
        added = aerodynamic_damping_ratios(
            crossing.bridge,
            cfg.deck,
            crossing.scenario.effective_wind_speed,
            cfg.wind.air_density_kg_m3,
        )
    system = CoupledSystem(
        crossing.vehicle_model,
        crossing.bridge,
        float(t[1] - t[0]),
        track_eccentricity_m=cfg.deck.track_eccentricity_m,
        added_damping_ratio=added,
    )
    inp = crossing.inputs(t)
    state = crossing.initial_state()
    acc = [state.a[0].copy()]
    for k in range(1, t.size):
        rows = slice(k, k + 1)
        f_bridge = None if inp["f_bridge"] is None else inp["f_bridge"][rows]
        force = system.external_force(
            inp["phi"][rows],
            f_bridge,
            inp["f_vehicle"][rows],
            inp["irregularity"][rows],
            inp["irregularity_rate"][rows],
        )
        system.step(state, inp["phi"][rows], force)
        acc.append(state.a[0].copy())
    return np.array(acc)


def compare_crossing(case: str, window_s: float) -> Comparison:
    crossing = Crossing(
        Scenario(case=case, speed_kmh=100.0, wind_speed=20.0, seed=SEED),
        SimulationConfig(dt_s=DT, approach_m=APPROACH_M),
    )
    n = crossing.system.n_bridge
    steps = round(window_s / DT)
    result = crossing.run()
    acc = np.hstack([np.zeros((steps + 1, n)), result.a_vehicle[: steps + 1]])
    disp = np.hstack([result.q_bridge[: steps + 1], result.q_vehicle[: steps + 1]])
    t_half = 0.5 * DT * np.arange(2 * steps + 1)
    acc_half = half_step_history(crossing, t_half)

    ref = EnergyReference(crossing)
    start = crossing.initial_state()
    y0 = np.concatenate([start.u[0], start.v[0]])
    states = ref.integrate(y0, t_half)
    return Comparison(
        n=n,
        acc=acc,
        disp=disp,
        acc_half=acc_half,
        acc_ref=ref.accelerations(t_half, states),
        disp_ref=states[:, : n + N_VEHICLE],
    )


def check_against_reference(c: Comparison) -> None:
    n = c.n
    coarse = slice(None, None, 2)  # the DT grid inside the DT / 2 grid
    errors = {}
    for i, name in enumerate(CABIN):
        j = n + i
        errors[name] = rel_rms(c.acc[:, j], c.acc_ref[coarse, j])
        errors[name + " (dt/2)"] = rel_rms(c.acc_half[:, j], c.acc_ref[:, j])
    for i in range(6):
        j = n + 5 + i
        errors[f"bogie {i + 1}"] = rel_rms(c.acc[:, j], c.acc_ref[coarse, j])
    for i in range(n):
        # The change from the common static start, so the start does not dilute the error.
        q0 = c.disp_ref[0, i]
        errors[f"q{i + 1}"] = rel_rms(c.disp[:, i] - q0, c.disp_ref[coarse, i] - q0)
    print({k: f"{100 * v:.4f} %" for k, v in errors.items()})

    # Sway and the other cabin DOFs must be excited, or the relative errors mean nothing.
    assert np.all(np.sqrt(np.mean(c.acc_ref[:, n : n + 5] ** 2, axis=0)) > 1e-4)
    # Accuracy target at the default step: the cabin feels roughness up to 55 Hz
    # (0.5 m waves at 27.8 m/s), where Newmark's (w dt)^2 / 12 is 4 % at dt = 2 ms, but most of
    # its acceleration lies below 6 Hz, where that error is below 0.05 %: 1 % holds with margin.
    for name in CABIN:
        assert errors[name] <= 0.01, (name, errors[name])
    for i in range(6):
        assert errors[f"bogie {i + 1}"] <= 0.01
    # Average acceleration is second order: halving dt divides the error by 4. A forcing or
    # shape sampled at the wrong instant gives a first-order error (ratio 2) under the 1 %.
    for name in ("sway y_c", "heave z_c"):
        ratio = errors[name] / errors[name + " (dt/2)"]
        assert 3.0 <= ratio <= 5.0, (name, ratio)
    # Bridge modes (<= 1.84 Hz): the period error (w dt)^2 / 12 accumulates to a phase error of
    # at most w^3 dt^2 T / 12 = 0.2 % for the 1.84 Hz mode over 4 s; 0.5 % allows for 8 s.
    for i in range(n):
        assert errors[f"q{i + 1}"] <= 0.005, (i, errors[f"q{i + 1}"])


def test_bridge_crossing_matches_energy_reference() -> None:
    # Ground for 0.6 s, then onto the side span, with roughness, 20 m/s gusts and wind on deck.
    check_against_reference(compare_crossing("bridge-wind", 4.0))


@pytest.mark.slow
def test_bridge_crossing_onto_main_span_matches_energy_reference() -> None:
    # 8 s: the vehicle reaches the main span at 5.2 s, where every family of modes is loaded.
    check_against_reference(compare_crossing("bridge-wind", 8.0))


def test_ground_crossing_matches_energy_reference() -> None:
    # Rigid guideway (no bridge DOFs): roughness and gusts on the vehicle only.
    c = compare_crossing("ground-wind", 4.0)
    assert c.n == 0
    check_against_reference(c)


# --- static equilibrium ---------------------------------------------------------------------


@pytest.mark.parametrize("load", [0.0, 1.0])
def test_static_magnet_loads_carry_the_vehicle_weight(load: float) -> None:
    p = VehicleParams().with_load(load)
    model = utm01_model(p)
    weight = (p.loaded_cabin_mass_kg + 6.0 * p.bogie_mass_kg) * p.gravity_m_s2
    # A linear solve of a well-conditioned 11 x 11 system: round-off ~1e-15.
    assert model.static_load_n.sum() == pytest.approx(weight, rel=1e-12)
    # The layout is symmetric, so the rigid-cabin statics give each magnet a sixth.
    np.testing.assert_allclose(model.static_load_n, magnet_loads(p), rtol=1e-12)


@pytest.fixture(scope="module")
def bridge() -> ModalBridge:
    return paper_bridge()


@pytest.mark.parametrize("where", ["midspan", "quarter"])
def test_standing_vehicle_stays_in_static_equilibrium(bridge: ModalBridge, where: str) -> None:
    p = VehicleParams()
    model = utm01_model(p)
    system = CoupledSystem(model, bridge, DT, track_eccentricity_m=3.5)
    x = bridge.midspan_m if where == "midspan" else bridge.quarter_point_m
    phi = system.contact_shapes(np.array([x]))
    force = system.external_force(phi, None, None, None)
    state = system.static_state(phi, force)
    u0 = state.u.copy()

    # Closed form: the weight as modal loads on the bridge alone, q_i = -sum_j W_j Phi_ji / w_i^2.
    e = np.asarray(p.bogie_y_m)
    shapes = bridge.shapes_at(x + np.asarray(p.bogie_x_m))
    phi_v = shapes[:, 0, :] + (3.5 + e)[:, None] * shapes[:, 2, :]
    q_closed = -(magnet_loads(p) @ phi_v) / bridge.omega**2
    centre = bridge.shapes_at(np.array([x]))[0, 0]  # vertical shapes at the observation point
    z_closed = centre @ q_closed
    z_static = centre @ u0[0, : bridge.n_modes]
    # The coupled solution differs only through the self-equilibrated magnet forces that the
    # deck curvature under the 7.2 m wheelbase induces: k_s (pi a / L)^2 z / 2 ~ 20 N per magnet
    # for the 202 m half-wave of V2, which projects back on the modes with another
    # (pi a / L)^2, so the relative difference is ~(20 N / 35 kN) (pi a / L)^2 ~ 2e-6.
    assert z_static == pytest.approx(z_closed, rel=1e-5)
    assert np.max(np.abs(u0[0, : bridge.n_modes] - q_closed)) <= 1e-5 * np.max(np.abs(q_closed))
    assert z_static < -0.05  # a deflection of centimetres, not a vacuous zero

    drift = 0.0
    for _ in range(1000):
        system.step(state, phi, force)
        drift = max(drift, float(np.max(np.abs(state.u - u0))))
    # Round-off only: the solve amplifies the 1e-16 rounding by the effective matrix's condition
    # (~1e3) each step, so 1000 steps stay far below 1e-9 of the largest displacement (q ~ 100);
    # velocities and accelerations of 1e-8 of that per s and s^2 are 1e-7 g, no physical motion.
    scale = float(np.max(np.abs(u0)))
    assert drift <= 1e-9 * scale
    assert np.max(np.abs(state.v)) <= 1e-8 * scale
    assert np.max(np.abs(state.a)) <= 1e-8 * scale


def test_vehicle_on_rigid_ground_without_inputs_does_not_move() -> None:
    system = CoupledSystem(utm01_model(VehicleParams()), None, DT)
    phi = system.contact_shapes(np.array([0.0]))
    force = system.external_force(phi, None, None, None)
    state = system.static_state(phi, force)
    # Zero loads on rigid ground: every product is with exact zeros, so nothing may move at all.
    assert not np.any(force)
    for _ in range(1000):
        system.step(state, phi, force)
    assert not np.any(state.u) and not np.any(state.v) and not np.any(state.a)


def test_crossing_without_roughness_and_wind_rests_until_the_bridge() -> None:
    # No roughness, no wind, and the magnets still on rigid ground (the front pair reaches the
    # deck at 0.59 s): every input is an exact zero, so the Crossing's path must give zeros too.
    crossing = Crossing(
        Scenario(case="bridge-wind", speed_kmh=100.0, wind_speed=0.0, seed=SEED),
        SimulationConfig(approach_m=APPROACH_M, roughness=RoughnessParams(amplitude_scale=0.0)),
    )
    t = DT * np.arange(251)
    inp = crossing.inputs(t)
    state = crossing.initial_state()
    assert not np.any(state.u) and not np.any(state.v) and not np.any(state.a)
    for k in range(1, t.size):
        crossing.system.step(state, inp["phi"][k : k + 1], crossing.force(inp, k))
    assert not np.any(state.u) and not np.any(state.v) and not np.any(state.a)


# --- batch ----------------------------------------------------------------------------------


def _random_inputs(
    system: CoupledSystem, rng: np.random.Generator, x: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Contact shapes at x (batch,) and a load of realistic size: magnet roughness of mm,
    vehicle forces of kN and modal wind forces of 1e3 N/sqrt(kg)."""
    b, nc = system.batch, system.n_primary // 2
    phi = system.contact_shapes(x)
    irr = np.zeros((b, system.n_primary))
    irr[:, :nc] = 1e-3 * rng.standard_normal((b, nc))
    f_vehicle = 1e3 * rng.standard_normal((b, system.n_vehicle))
    f_bridge = 1e3 * rng.standard_normal((b, system.n_bridge)) if system.n_bridge else None
    return phi, system.external_force(phi, f_bridge, f_vehicle, irr)


@pytest.mark.parametrize("same_members", [True, False])
def test_batch_steps_like_single_members(bridge: ModalBridge, same_members: bool) -> None:
    rng = np.random.default_rng(11)
    loads = [0.0, 0.0, 0.0] if same_members else [0.0, 0.5, 1.0]
    models = [utm01_model(VehicleParams().with_load(f)) for f in loads]
    added = (
        np.zeros((3, bridge.n_modes)) if same_members else 0.01 * rng.random((3, bridge.n_modes))
    )
    batch = CoupledSystem(models, bridge, DT, added_damping_ratio=added)
    singles = [
        CoupledSystem(m, bridge, DT, added_damping_ratio=added[i]) for i, m in enumerate(models)
    ]
    x0 = np.array([120.0, 300.0, 480.0])  # side span, main span, far main span
    speed = np.array([20.0, 30.0, 40.0])
    zeros = np.zeros((3, batch.n_dof))
    state = CoupledState(zeros.copy(), zeros.copy(), zeros.copy())
    alone = [CoupledState(*(np.zeros((1, batch.n_dof)) for _ in range(3))) for _ in range(3)]
    history = []
    for k in range(1, 301):
        phi, force = _random_inputs(batch, rng, x0 + speed * k * DT)
        batch.step(state, phi, force)
        for i, (system, member) in enumerate(zip(singles, alone, strict=True)):
            system.step(member, phi[i : i + 1], force[i : i + 1])
        history.append((state.copy(), [m.copy() for m in alone]))
    # Same arithmetic per member in batched kernels, so only rounding may differ: per DOF,
    # displacements to 1e-12 of their largest value (measured ~2e-13 after 300 steps). Newmark
    # forms a_n+1 = a0 (u_n+1 - u_n) - ... and v from a, which magnifies the displacement's
    # rounding by a0 and a2, so v and a are measured on the scales a2 max|u| and a0 max|u|.
    coef = NewmarkCoefficients(DT)
    together = {f: np.array([getattr(s, f) for s, _ in history]) for f in ("u", "v", "a")}
    apart = {
        f: np.array([[getattr(m, f)[0] for m in ms] for _, ms in history]) for f in ("u", "v", "a")
    }
    u_scale = np.max(np.abs(together["u"]), axis=0)  # (3, n_dof)
    assert np.all(u_scale > 0)
    for field, factor in (("u", 1.0), ("v", coef.a2), ("a", coef.a0)):
        diff = np.max(np.abs(together[field] - apart[field]), axis=0)
        assert np.all(diff <= 1e-12 * factor * u_scale), field


# --- dense Newmark --------------------------------------------------------------------------


@pytest.mark.parametrize("with_bridge", [True, False])
@pytest.mark.parametrize("phi_scale", [1e-3, 1e-2])
def test_step_equals_dense_newmark_step(
    bridge: ModalBridge, with_bridge: bool, phi_scale: float
) -> None:
    rng = np.random.default_rng(5 if with_bridge else 6)
    models = [utm01_model(VehicleParams().with_load(f)) for f in (0.0, 1.0)]
    added = 0.02 * rng.random((2, bridge.n_modes))
    system = CoupledSystem(
        models,
        bridge if with_bridge else None,
        DT,
        added_damping_ratio=added if with_bridge else None,
    )
    n, b = system.n_bridge, system.batch
    # Random shapes: mass-normalised deck modes are ~1e-3 m/sqrt(kg); 1e-2 stresses coupling.
    phi = phi_scale * rng.standard_normal((b, system.n_primary, n))
    scale = np.concatenate([np.full(n, 50.0), np.full(N_VEHICLE, 5e-3)])
    state = CoupledState(
        scale * rng.standard_normal((b, system.n_dof)),
        10.0 * scale * rng.standard_normal((b, system.n_dof)),
        100.0 * scale * rng.standard_normal((b, system.n_dof)),
    )
    force = 1e4 * rng.standard_normal((b, system.n_dof))
    before = state.copy()
    system.step(state, phi, force)
    for i in range(b):
        mass, damping, stiffness = system.matrices(phi[i], i)
        dense = NewmarkIntegrator(mass, damping, stiffness, NewmarkCoefficients(DT))
        expected = dense.step(before.u[i], before.v[i], before.a[i], force[i], DT)
        # Both solve a system of condition ~1e4 in double precision: 1e-10 leaves a 1e2 margin.
        for got, want in zip((state.u[i], state.v[i], state.a[i]), expected, strict=True):
            assert np.max(np.abs(got - want)) <= 1e-10 * np.max(np.abs(want))


def test_dense_matrices_are_the_vehicle_alone_on_rigid_ground() -> None:
    # With no bridge the dense matrices must reduce to the vehicle on a rigid guideway.
    model: VehicleModel = utm01_model(VehicleParams())
    system = CoupledSystem(model, None, DT)
    got = system.matrices(np.zeros((system.n_primary, 0)))
    # Same sums in another order: equal to round-off of the 2e6 N/m primary terms.
    for a, b in zip(got, model.rigid_guideway_matrices(), strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-14, atol=1e-14 * np.max(np.abs(b)))
    np.testing.assert_allclose(got[0], box_v_mass(VehicleParams()), rtol=1e-15)


def test_member_constants_are_views_into_one_buffer() -> None:
    import copy

    from maglev_env.physics.coupled import MEMBER_FIELDS

    system = CoupledSystem(utm01_model(VehicleParams()), paper_bridge(), DT, batch_size=2)
    for name in MEMBER_FIELDS:
        assert np.shares_memory(getattr(system, name), system.member_buffer), name
    with pytest.raises(AttributeError, match="view into member_buffer"):
        system.kp = np.zeros((2, 12))
    # A copy carries its own buffer, and its fields are views of that one.
    clone = copy.deepcopy(system)
    clone.kp[0] = 1.0
    assert clone.member_buffer[0] == 1.0 and system.kp[0, 0] != 1.0


def test_static_displacement_refactors_k_when_its_key_or_the_member_changes(
    bridge: ModalBridge,
) -> None:
    # Kept LU factors must serve only the place (reuse key) and constants they were made for.
    model = utm01_model(VehicleParams())
    system = CoupledSystem(model, bridge, DT, batch_size=2)
    rng = np.random.default_rng(SEED)
    force = rng.normal(0.0, 1e4, system.n_dof)

    def solved(phi: FloatArray, member: int) -> FloatArray:
        return np.linalg.solve(system.stiffness(phi, member), force)

    phi_a = system.contact_shapes(np.array([60.0]))[0]
    phi_b = system.contact_shapes(np.array([200.0]))[0]
    for reuse in (None, "a"):
        np.testing.assert_allclose(
            system.static_displacement(phi_a, force, 0, reuse=reuse), solved(phi_a, 0), rtol=1e-9
        )
    # Same key, same place: the kept factors give the same bits as a fresh factorisation.
    again = system.static_displacement(phi_a, force, 0, reuse="a")
    assert again.tobytes() == system.static_displacement(phi_a, force, 0).tobytes()
    # Another key, another place: K is factored again.
    np.testing.assert_allclose(
        system.static_displacement(phi_b, force, 0, reuse="b"), solved(phi_b, 0), rtol=1e-9
    )
    # New constants for the member under the same key: K is factored again; the other
    # member keeps its own factors.
    system.static_displacement(phi_a, force, 1, reuse="a")
    stiffer = dataclasses.replace(model, stiffness=2.0 * model.stiffness)
    system.set_member(0, stiffer)
    np.testing.assert_allclose(
        system.static_displacement(phi_b, force, 0, reuse="b"), solved(phi_b, 0), rtol=1e-9
    )
    assert not np.allclose(solved(phi_b, 0), solved(phi_b, 1))
    np.testing.assert_allclose(
        system.static_displacement(phi_a, force, 1, reuse="a"), solved(phi_a, 1), rtol=1e-9
    )


@pytest.mark.parametrize("convective", [False, True])
def test_every_reset_starts_in_its_own_static_equilibrium(convective: bool) -> None:
    # The engine keeps K of the route's start between resets, by member; each reset, after a
    # change of payload, mean wind or speed, of either member, must solve its own K X = F.
    from maglev_env.physics.bridge import paper_bridge
    from maglev_env.physics.engine import CrossingEngine
    from maglev_env.physics.params import PaperBridgeParams

    short = PaperBridgeParams(side_span_m=10.0, main_span_m=30.0)
    cfg = SimulationConfig(
        approach_m=10.0, exit_m=10.0, bridge=short, include_convective_rate=convective
    )
    engine = CrossingEngine(cfg, True, 2, paper_bridge(short))
    rng = np.random.default_rng(SEED)
    scenarios = [
        (0, 100.0, 10.0, 0.5),
        (1, 100.0, 10.0, 0.5),
        (1, 140.0, 10.0, 0.5),
        (0, 140.0, 20.0, 0.0),
        (1, 140.0, 20.0, 1.0),
        (0, 100.0, 10.0, 0.5),
    ]
    for i, speed, wind, load in scenarios:
        engine.reset_member(i, speed, wind, load, rng)
        inp = engine.last_reset_inputs
        assert inp is not None
        phi_rate = inp["phi_rate"][0] if convective else None
        force = engine.force(inp, np.array([i]))[0]
        k = engine.system.stiffness(inp["phi"][0], i, phi_rate)
        solved = np.linalg.solve(k, force)
        np.testing.assert_allclose(
            engine.state.u[i], solved, rtol=1e-12, atol=1e-14 * np.abs(solved).max()
        )
        assert np.abs(k @ engine.state.u[i] - force).max() <= 1e-9 * np.abs(force).max()
    # New constants given directly (not through a reset) must not leave the old K in use.
    vehicle = engine.vehicle_model(0.5)
    stiffer = dataclasses.replace(vehicle, stiffness=2.0 * vehicle.stiffness)
    engine.system.set_member(1, stiffer, engine._bridge_wind_maps(10.0)[0])
    engine._member_constants[1] = (0.5, 10.0)  # as if the reset had set them
    engine.reset_member(1, 100.0, 10.0, 0.5, rng)
    inp = engine.last_reset_inputs
    assert inp is not None
    phi_rate = inp["phi_rate"][0] if convective else None
    k = engine.system.stiffness(inp["phi"][0], 1, phi_rate)
    solved = np.linalg.solve(k, engine.force(inp, np.array([1]))[0])
    scale = np.abs(solved).max()
    np.testing.assert_allclose(engine.state.u[1], solved, rtol=1e-12, atol=1e-14 * scale)


@pytest.mark.parametrize(("on_bridge", "convective"), [(True, False), (True, True), (False, False)])
def test_start_inputs_equal_the_general_inputs_at_t_0(on_bridge: bool, convective: bool) -> None:
    # A reset reads the inputs at the route's start from kept positions; they must be what
    # CrossingEngine.inputs gives at t = 0, for each member and after the fields changed.
    from maglev_env.physics.bridge import paper_bridge
    from maglev_env.physics.engine import CrossingEngine
    from maglev_env.physics.params import PaperBridgeParams

    short = PaperBridgeParams(side_span_m=10.0, main_span_m=30.0)
    cfg = SimulationConfig(
        approach_m=10.0, exit_m=10.0, bridge=short, include_convective_rate=convective
    )
    engine = CrossingEngine(cfg, on_bridge, 3, paper_bridge(short))
    rng = np.random.default_rng(SEED)
    for i, speed, wind in [(2, 100.0, 15.0), (0, 150.0, 25.0), (2, 80.0, 5.0)]:
        engine.reset_member(i, speed, wind, 0.5, rng)
        for j in (0, 2) if i == 0 else (i,):
            kept = engine._start_inputs(j)
            general = engine.inputs(np.array([j]), np.zeros(1))
            assert kept.keys() == general.keys()
            for name, value in general.items():
                if value is None:
                    assert kept[name] is None
                else:
                    np.testing.assert_array_equal(kept[name], value, err_msg=name)
        assert np.abs(engine._start_inputs(i)["irregularity"]).max() > 0.0

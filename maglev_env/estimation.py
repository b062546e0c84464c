"""State estimation from the vehicle's own sensors: a steady-state Kalman filter (pure numpy).

Vehicle model (continuous, on a rigid guideway, about the static equilibrium of
:func:`maglev_env.physics.vehicle.utm01_model`):

    M q'' + C q' + K q = E_g^T diag(k_p) rho + A_w f_w + E_u^T F_lim a,

with M, C, K of ``rigid_guideway_matrices`` (Kwon et al. 2008, Eq. 4 / Boxes IV-VIII, primary
elements included), a the normalised action (force / F_lim) entering the primary elements it
drives (vertical magnets: E_u = ez, guidance: ey; :mod:`maglev_env.physics.coupled`, Eq. 10 with
G^T u), rho the rail position under each controlled primary element (guideway motion plus
irregularity; the gap deviation is g = rho - E_g q) and f_w the aerodynamic side force, lift,
roll and yaw moment on the cabin (Eq. 8-9, through ``aero_map``). The guideway damping term
c_p rho' (bridge only) is left out.

The filter model adds disturbance states: the rail position and rate, rho' = sigma - eps rho,
sigma' = -w_c sigma + noise (the FRA PSD of the roughness is flat in rail rate up to its
cutoff: w_c = cutoff x speed; eps = 2 pi 0.05 rad/s keeps rho stationary), and the wind forces,
f_w' = -w_w f_w + noise (w_w = 2 pi 0.2 rad/s, the median frequency of the gust forces at the
vehicle). It is discretised at the control step and run as the "current estimator" of Franklin,
Powell and Workman (Digital Control of Dynamic Systems, 3rd ed., ch. 9) on the "sensors"
channels of :func:`maglev_env.config.observation_groups`.

Deck deflection (option ``TaskConfig.estimator_deck``). On the flexible bridge the deck sags under
the moving vehicle: 185 mm peak to peak, 66 mm r.m.s. under the vertical magnets at 60 km/h (paper
bridge, ``python -m agents.tools.diagnose_bridge``), against millimetres of roughness. The rail
model above cannot hold it (its position leaks back at 0.05 Hz with the roughness's variance), so
the filter takes the vehicle's descent with the deck for suspension motion. The option adds a common
rail displacement d under every vertical magnet, rho_v -> rho_v + d, with a second-order shaping
filter

    d'' = -2 zeta_d w_d d' - w_d^2 d + noise,

zeta_d = 1 / sqrt(2), w_d = 2 pi V / L_main. Under a load crossing a span L at speed V the
deflection is one pulse of duration L / V, the half-wave sin(pi V t / L) of the span's
influence line (the quasi-static moving-load response of the first symmetric mode; Fryba,
Vibration of Solids and Structures under Moving Loads, 1972, ch. 1): the shaping filter's
corner is the reciprocal of that duration, V / L Hz (0.041 Hz at 60 km/h on the 404 m main
span; measured median of the deflection's PSD under the vehicle: 0.021 Hz at 60 km/h,
0.058 Hz at 140 km/h; corners of 1.7 to 3 times pi V / L gave the same, smallest, estimate
errors at 60 km/h, the half-wave rate pi V / L itself a 30 % larger displacement error). The
noise intensity 4 zeta_d w_d^3 sigma_d^2 gives the stationary variance sigma_d^2 (the
second-order Gauss-Markov process), sigma_d = DECK_DEFLECTION_STD_M. On the rigid guideway
the state is never excited: the option is allowed there but only costs the filter a free
low-frequency mode (LQG's Wk 10 % higher at 60 km/h). A second state for the deck's slope
under the vehicle (measured 0.6-0.8 mrad r.m.s., +-2 mm at the end bogies) changed none of
the figures below and is left out.

Measured (calm air, seed 1,000,000, ``python -m agents.tools.diagnose_bridge --estimator-deck``): on
the bridge at 60 km/h the cabin heave rate error falls from 49 % to 10 % of its r.m.s., the
heave displacement error from 70 to 45 mm (at 140 km/h: 33 % to 3 %, 84 to 31 mm), yet LQG's
Wk barely moves (0.0160 -> 0.0165 at 60 km/h, 0.0591 -> 0.0570 at 140 km/h; on the rigid
guideway 0.0105 -> 0.0116 and 0.0317 -> 0.0336): the full-state LQR, which knows the state,
loses as much on the bridge (0.0161 against 0.0116 at 60 km/h), so the estimate is not what
costs LQG its gain there (``agents.tools.diagnose_bridge --full-state``: the loss is the LQR's
absolute-velocity feedback working against the deck's modal motion at 0.2-0.25 Hz; the
filter's deck rate is too poor to subtract from it: errors of 13-18 mm/s against 22 mm/s
r.m.s. for every shaping filter tried, and the LQG made worse by it on both guideways).

Users: the LQG controller (``maglev_env.control.lqr``) and the ``observation="estimate"`` mode of
the control task, which appends this filter's state estimate to the sensor channels
(:class:`StateEstimator`): what a real vehicle can compute on board from its gap sensors,
accelerometers and gyros.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
import scipy.linalg

from .arrays import FloatArray, IndexArray
from .config import ESTIMATE_GROUPS, TaskConfig, force_limit_n, observation_groups
from .physics.aero import VehicleAerodynamics
from .physics.roughness import FRAGuidewayPSD
from .physics.vehicle import BOGIE0, HEAVE, PITCH, ROLL, SWAY, YAW, utm01_model

N_DOF = 11
RAIL_CORNER_HZ = 0.05  # eps / 2 pi: the rail position model's leak
WIND_CORNER_HZ = 0.2  # w_w / 2 pi: median frequency of the gust forces at the vehicle
# Deck-deflection model (module docstring, option TaskConfig.estimator_deck):
# sigma_d, the deflection under the vertical magnets, of the order of the measured 66 mm r.m.s.
# about its mean (-57 mm) at 60 km/h on the paper bridge, 81 mm at 140 km/h
# (agents.tools.diagnose_bridge, seed 1,000,000).
DECK_DEFLECTION_STD_M = 0.07
DECK_DAMPING_RATIO = 1.0 / np.sqrt(2.0)  # zeta_d: no resonance, a quasi-static response


def sim_gap(config: TaskConfig) -> float:
    return config.simulation.vehicle.nominal_gap_m


def sos_state_space(sos: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """(A, B, C, D) of a cascade of direct-form II transposed biquads (scipy ``sosfilt``):
    per section y = b0 x + z1, z1 <- b1 x - a1 y + z2, z2 <- b2 x - a2 y."""
    a_m = np.zeros((0, 0))
    b_m = np.zeros((0, 1))
    c_m = np.zeros((1, 0))
    d_m = np.ones((1, 1))
    for b0, b1, b2, _, a1, a2 in sos:
        a_s = np.array([[-a1, 1.0], [-a2, 0.0]])
        b_s = np.array([[b1 - a1 * b0], [b2 - a2 * b0]])
        c_s = np.array([[1.0, 0.0]])
        n = a_m.shape[0]
        a_new = np.zeros((n + 2, n + 2))
        a_new[:n, :n] = a_m
        a_new[n:, :n] = b_s @ c_m
        a_new[n:, n:] = a_s
        b_m, c_m = np.vstack([b_m, b_s @ d_m]), np.hstack([b0 * c_m, c_s])
        a_m, d_m = a_new, b0 * d_m
    return a_m, b_m, c_m, d_m


def _midpoint(value: tuple[float, float]) -> float:
    return 0.5 * (value[0] + value[1])


@dataclass(frozen=True)
class PhysicalModel:
    """Continuous x' = A x + B a + G w of x = [q, q', rho, sigma, f_w (, d, d')] (module
    docstring; d, d' the deck deflection and its rate with ``TaskConfig.estimator_deck``)."""

    a: FloatArray
    b: FloatArray
    g: FloatArray  # noise input: rail-rate, wind-force (and deck) white noise
    n_gap: int
    e_gap: FloatArray  # E_g (n_gap, 11)
    rail_static: FloatArray  # S = K^-1 E_g^T diag(k_p) (11, n_gap)
    # T (n_gap, n_deck): the deck states' share of the rail position under each element
    deck_map: FloatArray = field(default_factory=lambda: np.zeros((0, 0)))

    @property
    def n(self) -> int:
        return self.a.shape[0]

    @property
    def n_deck(self) -> int:
        return self.deck_map.shape[1]

    def index(self, name: str) -> slice:
        ng, nd = self.n_gap, self.n_deck
        off = 2 * N_DOF + 2 * ng + 4
        start, size = {
            "q": (0, N_DOF),
            "v": (N_DOF, N_DOF),
            "rho": (2 * N_DOF, ng),
            "sigma": (2 * N_DOF + ng, ng),
            "f_w": (2 * N_DOF + 2 * ng, 4),
            "deck": (off, nd),
            "deck_rate": (off + nd, nd),
        }[name]
        return slice(start, start + size)

    def rail(self, x: FloatArray) -> FloatArray:
        """The whole rail position under each element, rho + T d, of state rows ``x``
        (..., n or more): what the vehicle follows at low frequency."""
        rho = x[..., self.index("rho")]
        if not self.n_deck:
            return rho
        return rho + x[..., self.index("deck")] @ self.deck_map.T


def physical_model(config: TaskConfig) -> PhysicalModel:
    """The continuous model of ``config`` (payload: the middle of the config's load range)."""
    sim = config.simulation
    model = utm01_model(sim.vehicle.with_load(_midpoint(config.load)))  # type: ignore[arg-type]
    m, c, k = model.rigid_guideway_matrices()
    ng = config.n_actions  # controlled primary elements: 6 vertical (+ 6 lateral)
    e = model.primary_map
    e_gap = e[:ng]
    kp = model.primary_stiffness[:ng]
    minv = np.linalg.inv(m)
    flim = force_limit_n(config)
    nd = 1 if config.estimator_deck else 0
    n = 2 * N_DOF + 2 * ng + 4 + 2 * nd
    q, v = slice(0, N_DOF), slice(N_DOF, 2 * N_DOF)
    rho = slice(2 * N_DOF, 2 * N_DOF + ng)
    sig = slice(rho.stop, rho.stop + ng)
    fw = slice(sig.stop, sig.stop + 4)
    speed = _midpoint(config.speed_kmh) / 3.6  # type: ignore[arg-type]
    psd = sim.roughness.psd
    cutoff = psd.cutoff_rad_m if isinstance(psd, FRAGuidewayPSD) else FRAGuidewayPSD().cutoff_rad_m
    w_c = cutoff * speed
    eps = 2.0 * np.pi * RAIL_CORNER_HZ
    w_w = 2.0 * np.pi * WIND_CORNER_HZ
    a = np.zeros((n, n))
    a[q, v] = np.eye(N_DOF)
    a[v, q] = -minv @ k
    a[v, v] = -minv @ c
    a[v, rho] = minv @ e_gap.T * kp
    a[v, fw] = minv @ model.aero_map
    a[rho, rho] = -eps * np.eye(ng)
    a[rho, sig] = np.eye(ng)
    a[sig, sig] = -w_c * np.eye(ng)
    a[fw, fw] = -w_w * np.eye(4)
    b = np.zeros((n, config.n_actions))
    b[v] = minv @ e[: config.n_actions].T * flim
    # Rail rate variance var(r') = integral S(W) (W V)^2 dW over the roughness band (the
    # spectrum of Kwon et al. 2008, Eq. 11); sigma' = -w_c sigma + w has the stationary
    # variance q / (2 w_c) for white noise of intensity q (first-order Gauss-Markov process).
    rough = sim.roughness
    wgrid = np.geomspace(rough.omega_min, rough.omega_max, 4001)
    s_r = np.asarray(rough.psd(wgrid)) * rough.amplitude_scale**2
    var_rate = float(np.trapezoid(s_r * (wgrid * speed) ** 2, wgrid))
    std_rate = np.full(ng, np.sqrt(max(var_rate, 1e-8)))
    std_rate[6:] *= 0.05  # lateral rows: guideway motion only (no lateral irregularity)
    # Wind: stationary std = the mean aerodynamic force at the highest wind speed of the config
    # (Eq. 8-9) plus 10 % for the gusts, with a 1 kN (kN m) floor.
    aero = VehicleAerodynamics(sim.vehicle_aero, sim.wind.air_density_kg_m3)
    f_mean = np.abs(aero.forces(np.array(config.wind_speed[1]), speed))  # type: ignore[index]
    std_wind = 1.1 * f_mean + 1e3
    g = np.zeros((n, ng + 4 + nd))
    g[sig, :ng] = np.diag(np.sqrt(2.0 * w_c) * std_rate)
    g[fw, ng : ng + 4] = np.diag(np.sqrt(2.0 * w_w) * std_wind)
    rail_static = np.linalg.solve(k, e_gap.T * kp)
    deck_map = np.zeros((ng, nd))
    if nd:
        # d under the six vertical elements (rows 0-5), none under the lateral ones; the
        # vehicle feels it through the primary springs as it feels rho (Eq. 10).
        deck_map[:6, 0] = 1.0
        dk = slice(fw.stop, fw.stop + nd)
        dr = slice(dk.stop, dk.stop + nd)
        w_d = deck_corner_rad_s(config, speed)
        z_d = DECK_DAMPING_RATIO
        a[v, dk] = a[v, rho] @ deck_map
        a[dk, dr] = np.eye(nd)
        a[dr, dk] = -(w_d**2) * np.eye(nd)
        a[dr, dr] = -2.0 * z_d * w_d * np.eye(nd)
        # var(d) = q / (4 zeta w^3) for d'' + 2 zeta w d' + w^2 d = white noise of intensity q
        g[dr, ng + 4 :] = np.sqrt(4.0 * z_d * w_d**3) * DECK_DEFLECTION_STD_M * np.eye(nd)
    return PhysicalModel(a, b, g, ng, e_gap, rail_static, deck_map)


def deck_corner_rad_s(config: TaskConfig, speed_m_s: float) -> float:
    """w_d = 2 pi V / L_main (module docstring): the reciprocal of the time the vehicle takes to
    cross the main span of ``config``'s bridge (also on the rigid guideway, where it is unused)."""
    return float(2.0 * np.pi * speed_m_s / config.simulation.bridge.main_span_m)


@dataclass(frozen=True)
class KalmanFilter:
    """Steady-state filter x_k|k = x_k|k-1 + L (y_k - C x_k|k-1 - D a_k-1)."""

    a: FloatArray
    b: FloatArray
    c: FloatArray
    d: FloatArray
    gain: FloatArray
    eigenvalues: FloatArray  # of (I - L C) A, the estimation error dynamics
    model: PhysicalModel

    @property
    def spectral_radius(self) -> float:
        return float(np.max(np.abs(self.eigenvalues)))

    def settle_maps(self, steps: int) -> tuple[FloatArray, FloatArray]:
        """(G_y, G_p): the filter's state after ``steps`` updates from zero on one frame
        repeated, x_N = G_y y + G_p a (``TaskConfig.estimator_settle_s``).

        With Phi = (I - L C) A each update is x+ = Phi x + L y + ((I - L C) B - L D) a, so
        x_N = S_N (L y + ((I - L C) B - L D) a), S_N = I + Phi + ... + Phi^(N-1); N = 1 is
        the zero prior's first update. The sum, not its limit (I - Phi)^-1: the filter has
        nearly unobservable error modes that decay over hundreds of seconds (eigenvalues of
        Phi within 1.3e-5 of 1), along which the limit is ill-conditioned (condition number
        2.7e18) and far from anything a crossing reaches.
        """
        if not (isinstance(steps, int) and steps >= 1):
            raise ValueError(f"steps must be an integer >= 1, got {steps!r}")
        n = self.a.shape[0]
        i_lc = np.eye(n) - self.gain @ self.c
        phi = i_lc @ self.a
        total, power = np.zeros((n, n)), np.eye(n)
        # Binary powers: S_2m = S_m + Phi^m S_m, S_m+1 = I + Phi S_m.
        for bit in bin(steps)[2:]:
            total = total + power @ total
            power = power @ power
            if bit == "1":
                total = np.eye(n) + phi @ total
                power = phi @ power
        return total @ self.gain, total @ (i_lc @ self.b - self.gain @ self.d)


# Measurement noise floors (standard deviations, physical units) on top of the env's
# sensor_noise_std: they stand for what the linear model leaves out (bogie accelerations
# sampled at 100 Hz alias the roughness content above 50 Hz; the guideway damping; the
# nonlinear wind forces) and keep the filter from trusting any channel blindly.
NOISE_FLOOR: dict[str, float] = {
    "gap": 2e-5,  # m
    "gap_rate": 2e-3,  # m/s
    "lat_gap": 2e-5,
    "lat_gap_rate": 2e-3,
    "bogie_acc": 0.5,  # m/s^2
    "cabin_acc": 0.01,  # m/s^2
    "gyro": 1e-4,  # rad/s
}


# Noise floors of the deck observer's signal as a measurement of the filter's deck state
# (design_kalman's deck_signal): what the observer leaves out (maglev_env.deck, measured in calm
# air: 1-3 mm of deflection, 2-4 mm/s of rate) and the deck's slope along the vehicle, which
# the one common deck state of the filter does not hold.
DECK_SIGNAL_NOISE: dict[str, float] = {"deck_signal": 3e-3, "deck_signal_rate": 5e-3}


def design_kalman(
    config: TaskConfig, noise_scale: float = 1.0, deck_signal: bool = False
) -> KalmanFilter:
    """Steady-state Kalman filter on the "sensors" channels of ``config``.

    State [q, q', rho, sigma, f_w (, d, d'), p] with p the cabin heave and sway velocities of
    the previous sample, so that the cabin accelerometer channel, the mean acceleration over the
    step, is (e^T v_k - p_k) / dt. Measurements: gaps rho_v (+ d) - ez q, gap rates
    rho_v' (+ d') - ez q' (with guidance the lateral ones with ey), bogie accelerations ez q''
    (instantaneous, with the previous action as feedthrough), cabin mean accelerations, roll /
    pitch / yaw rates.
    With ``deck_signal`` (needs ``config.estimator_deck``) two more measurements follow: the deck
    observer's deflection and rate under the vehicle (:mod:`maglev_env.deck`, the mean over the
    vertical magnets), of the filter's deck states d and d', with the noise floors
    DECK_SIGNAL_NOISE.
    Process noise: the rail rate, wind force (and deck) white noise of :func:`physical_model`,
    discretised exactly (Van Loan 1978, IEEE TAC 23(3), 395-404); measurement noise: the env's
    sensor_noise_std (scaled units times the channel scale) plus ``noise_scale`` times
    NOISE_FLOOR.
    """
    if not (np.isfinite(noise_scale) and noise_scale > 0.0):
        raise ValueError(f"noise_scale must be a finite number > 0, got {noise_scale!r}")
    dt = config.control_dt
    model = physical_model(config)
    n_c, n_u = model.n, config.n_actions
    # Imported on use: scipy.signal takes half a second to import, and importing the task
    # (which imports this module) must not pay for it.
    from scipy.signal import cont2discrete

    ad, bd, *_ = cont2discrete(
        (model.a, model.b, np.zeros((1, n_c)), np.zeros((1, n_u))), dt, method="zoh"
    )
    # Van Loan: expm([[-A, G G^T], [0, A^T]] dt) = [[., F12], [0, F22]], Qd = F22^T F12.
    qc = model.g @ model.g.T
    vl = scipy.linalg.expm(np.block([[-model.a, qc], [np.zeros((n_c, n_c)), model.a.T]]) * dt)
    qd = vl[n_c:, n_c:].T @ vl[:n_c, n_c:]
    qd = 0.5 * (qd + qd.T)
    n = n_c + 2
    a = np.zeros((n, n))
    a[:n_c, :n_c] = ad
    v = model.index("v")
    sel = np.zeros((2, n_c))
    sel[0, v.start + HEAVE] = sel[1, v.start + SWAY] = 1.0
    a[n_c:, :n_c] = sel
    b = np.zeros((n, n_u))
    b[:n_c] = bd
    q_full = np.zeros((n, n))
    q_full[:n_c, :n_c] = qd

    ng = model.n_gap
    q_i, rho, sig = model.index("q"), model.index("rho"), model.index("sigma")
    eps = -model.a[rho, rho][0, 0]
    scales = {g[0]: g[2] for g in observation_groups(config, 0, sim_gap(config))}
    rows: list[tuple[str, FloatArray, FloatArray]] = []

    def block(e_rows: FloatArray, part: slice) -> tuple[FloatArray, FloatArray]:
        gap = np.zeros((e_rows.shape[0], n))
        rate = np.zeros((e_rows.shape[0], n))
        gap[:, q_i] = -e_rows
        gap[:, rho.start + part.start : rho.start + part.stop] = np.eye(e_rows.shape[0])
        rate[:, v] = -e_rows
        cols = slice(sig.start + part.start, sig.start + part.stop)
        rate[:, cols] = np.eye(e_rows.shape[0])
        rate[:, rho.start + part.start : rho.start + part.stop] = -eps * np.eye(e_rows.shape[0])
        return gap, rate

    g_v, r_v = block(model.e_gap[:6], slice(0, 6))
    if model.n_deck:  # the deck moves the rail under the vertical magnets: rho_v + T d
        g_v[:, model.index("deck")] = model.deck_map[:6]
        r_v[:, model.index("deck_rate")] = model.deck_map[:6]
    rows += [("gap", g_v, np.zeros((6, n_u))), ("gap_rate", r_v, np.zeros((6, n_u)))]
    if ng > 6:
        g_l, r_l = block(model.e_gap[6:], slice(6, 12))
        rows += [("lat_gap", g_l, np.zeros((6, n_u))), ("lat_gap_rate", r_l, np.zeros((6, n_u)))]
    acc = np.zeros((6, n))
    acc[:, :n_c] = model.a[v][BOGIE0 : BOGIE0 + 6]
    rows.append(("bogie_acc", acc, model.b[v][BOGIE0 : BOGIE0 + 6]))
    cab = np.zeros((2, n))
    cab[:, :n_c] = sel / dt
    cab[:, n_c:] = -np.eye(2) / dt
    rows.append(("cabin_acc", cab, np.zeros((2, n_u))))
    gyro = np.zeros((3, n))
    for r, dof in enumerate((ROLL, PITCH, YAW)):
        gyro[r, v.start + dof] = 1.0
    rows.append(("gyro", gyro, np.zeros((3, n_u))))
    if deck_signal:
        if not model.n_deck:
            raise ValueError("deck_signal needs estimator_deck=True (the filter's deck state)")
        for name, block_name in (("deck_signal", "deck"), ("deck_signal_rate", "deck_rate")):
            row = np.zeros((1, n))
            row[:, model.index(block_name)] = 1.0
            rows.append((name, row, np.zeros((1, n_u))))
    c = np.vstack([r[1] for r in rows])
    d = np.vstack([r[2] for r in rows])
    std = []
    for name, rows_c, _ in rows:
        if name in DECK_SIGNAL_NOISE:
            std.append(np.full(rows_c.shape[0], noise_scale * DECK_SIGNAL_NOISE[name]))
            continue
        scale = scales[name]
        sd = np.hypot(config.sensor_noise_std * scale, noise_scale * NOISE_FLOOR[name])
        std.append(np.full(rows_c.shape[0], sd))
    r_m = np.diag(np.concatenate(std) ** 2)
    # Steady-state prior covariance from the filter Riccati equation (the dual of the LQR one)
    # and the measurement-update gain L = P C^T (C P C^T + R)^-1 (Franklin, Powell and
    # Workman, Digital Control of Dynamic Systems, 3rd ed., ch. 9, the "current estimator").
    p = scipy.linalg.solve_discrete_are(a.T, c.T, q_full, r_m)
    gain = p @ c.T @ np.linalg.inv(c @ p @ c.T + r_m)
    eig = np.linalg.eigvals((np.eye(n) - gain @ c) @ a)
    return KalmanFilter(a, b, c, d, gain, eig, model)


class StateEstimator:
    """The Kalman filter of :func:`design_kalman` run on a batch of sensor frames.

    Args:
        config: the task configuration (its control mode, sensor noise and load range); the
            filter is designed at ``config.estimator_speed_kmh`` and
            ``config.estimator_wind_speed``, whatever the crossing, so that every episode
            sees the same filter.
        batch: number of members.
        frame_slices: name -> (start, stop, scale) of the sensor frame's channel groups.
    """

    def __init__(
        self, config: TaskConfig, batch: int, frame_slices: dict[str, tuple[int, int, float]]
    ) -> None:
        design = replace(
            config,
            observation="sensors",
            history=1,
            deck_observer=False,
            speed_kmh=config.estimator_speed_kmh,
            wind_speed=config.estimator_wind_speed,
        )
        self.kf = kf = design_kalman(design)
        names = ["gap", "gap_rate"]
        if config.control == "heave+guidance":
            names += ["lat_gap", "lat_gap_rate"]
        meas = [frame_slices[k] for k in (*names, "bogie_acc", "cabin_acc", "gyro")]
        self._y_cols = np.concatenate([np.arange(a, b) for a, b, _ in meas])
        self._y_scale = np.concatenate([np.full(b - a, sc) for a, b, sc in meas])
        a0, a1, s_prev = frame_slices["prev_action"]
        self._p_cols = np.arange(a0, a1)
        self._p_scale = s_prev
        # Column ranges as slices where they are contiguous (the sensor frame's order): a view
        # instead of a gather, the same products.
        self._y_take = _as_slice(self._y_cols)
        self._p_take = _as_slice(self._p_cols)
        self.state = np.zeros((batch, kf.a.shape[0]))
        # estimator_settle_s > 0: members whose next update is the filter settled on their
        # first frame (row-vector maps of KalmanFilter.settle_maps).
        self.settle = config.estimator_settle_steps > 1
        self._fresh = np.zeros(batch, dtype=bool)
        if self.settle:
            g_y, g_p = kf.settle_maps(config.estimator_settle_steps)
            self._g_y, self._g_p = g_y.T.copy(), g_p.T.copy()
        m = kf.model
        blocks = [m.index(block) for _, block, _, _ in ESTIMATE_GROUPS]
        self._cols = np.concatenate([np.arange(b.start, b.stop) for b in blocks])
        self.sizes = [b.stop - b.start for b in blocks]
        pairs = list(zip(self.sizes, ESTIMATE_GROUPS, strict=True))
        self._scale = np.concatenate([np.full(size, g[2]) for size, g in pairs])
        self.limit = np.concatenate([np.full(size, g[3] / g[2]) for size, g in pairs])
        self._low = -self.limit
        # Predict and correct in one: x+ = (I - L C)(A x + B p) + L (y - D p)
        #   = x M_x + p M_p + y L^T  (row vectors), with M_x = A^T (I - L C)^T and
        #   M_p = B^T (I - L C)^T - D^T L^T.
        i_lc = np.eye(kf.a.shape[0]) - kf.gain @ kf.c
        self._m_x = (i_lc @ kf.a).T.copy()
        self._m_p = (i_lc @ kf.b - kf.gain @ kf.d).T.copy()
        self._m_y = kf.gain.T.copy()

    @property
    def size(self) -> int:
        return int(self._cols.size)

    def reset(self, members: IndexArray) -> None:
        """Start the filter of ``members`` afresh: a zero prior, so that the first update (with
        the zero previous action of an episode start) takes the measurement alone; with
        ``estimator_settle_s`` the first update is the filter settled on the first frame."""
        self.state[members] = 0.0
        if self.settle:
            self._fresh[members] = True

    def update(self, frames: FloatArray, members: IndexArray | None = None) -> FloatArray:
        """Advance the filters of ``members`` (default all) with their new sensor frames
        (scaled, as the task returns them); returns the scaled estimate channels."""
        y = frames[:, self._y_take] * self._y_scale
        prev = frames[:, self._p_take] * self._p_scale
        if members is None:  # every member: the new state replaces the old one
            x = self.state @ self._m_x + prev @ self._m_p + y @ self._m_y
            self.state = x
        else:
            x = self.state[members] @ self._m_x + prev @ self._m_p + y @ self._m_y
            self.state[members] = x
        if self.settle and self._fresh.any():
            rows = np.arange(self.state.shape[0]) if members is None else np.asarray(members)
            fresh = self._fresh[rows]
            if fresh.any():
                x[fresh] = y[fresh] @ self._g_y + prev[fresh] @ self._g_p
                self.state[rows[fresh]] = x[fresh]
                self._fresh[rows[fresh]] = False
        # np.minimum / np.maximum: np.clip's result in about half its time.
        return np.minimum(np.maximum(x[:, self._cols] / self._scale, self._low), self.limit)


def _as_slice(cols: IndexArray) -> slice | IndexArray:
    """``cols`` as a slice when they are consecutive, else as they are."""
    if cols.size and np.array_equal(cols, np.arange(cols[0], cols[0] + cols.size)):
        return slice(int(cols[0]), int(cols[0]) + cols.size)
    return cols

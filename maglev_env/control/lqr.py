"""Discrete LQR on the linearised UTM-01 and its LQG version with a steady-state Kalman filter.

Vehicle model: the continuous rigid-guideway model of :mod:`maglev_env.estimation` (its module
docstring: M q'' + C q' + K q = E_g^T diag(k_p) rho + A_w f_w + E_u^T F_lim a, rho the rail
position under each controlled primary element, g = rho - E_g q the gap deviation).

Design. The LQR acts on the displacement relative to the static response to the rail,
q~ = q - S rho with S = K^-1 E_g^T diag(k_p): a still rail costs no force, the vehicle follows
the guideway at zero frequency (it must: docs/model.md) and the rail motion enters
M q~'' + C q~' + K q~ = E_u^T F_lim a + A_w f_w - M S rho'' - C S rho' as the disturbance to
reject. The gap is g = -E_g q~ + (I - E_g S) rho; the second term, a rail twist redistributed by
the secondary suspension (of order k_s / k_v = 4 %), is left out of the design. The discrete
design state at the control step (zero-order hold, ``scipy.signal.cont2discrete``) is

    X = [q~, q', iota, w_k (, w_d)]

with iota_k+1 = iota_k + dt g_k (integral of the gap deviations: the mean wind lift and roll
moment shift the gaps by millimetres, which EMS gap controllers take out by integral action)
and w_k the state of the env's own discrete ISO 2631-1 Wk filter (maglev_env.physics.metrics
.weighting_sos at 1 / dt) fed with the mean cabin heave acceleration over the step,
a_mean,k = e_h^T (v_k+1 - v_k) / dt = e_h^T ((A_d - I) x_k + B_d a_k) / dt, exactly what the
env's comfort reward filters (Wd on the sway with guidance control). The cost per step has the
form of the env's reward without its termination term (SuspensionTask, reward terms), with the
design's own reference weights (DESIGN_WEIGHTS: w_comfort 1, w_gap 0.5, w_effort 0.05,
a_ref 0.315 m/s^2, fixed, so that a controller does not change when an environment's reward
weights do; the recorded sweep's scales are relative to them) and scales:

    comfort_scale w_comfort (a_wz^2 + a_wy^2) / a_ref^2 + gap_scale w_gap mean((g / g_lim)^2)
    + int_scale w_gap mean((iota / (g_lim T_i))^2) + effort_scale w_effort mean(a^2),

T_i = 1 s. ``weighting="none"`` puts the vertical comfort cost on the mean acceleration itself; the
recorded sweep finds it gives the lower Wk-RMS in closed loop (agents/tuned/lqr.md). The comfort
output a_w = C_w X + D_w a has a direct term, so the cost has the cross term N = C_z^T D_z;
scipy.linalg.solve_discrete_are(A, B, Q, R, s=N) gives K = (R + B^T P B)^-1 (B^T P A + N^T) and
a = -K X (the discrete LQR with cross-weighting; Franklin, Powell and Workman, Digital Control
of Dynamic Systems, 3rd ed., ch. 9).

Two designs, blended. One gain cannot serve both the quiet ground, where a soft comfort design
(gap_scale 1) halves the Wk-RMS, and the 20 m/s bridge, where only a stiff one (gap_scale 100)
keeps the magnets in the band with the force limit mostly spent on the mean wind load. The
controllers therefore interpolate the gains of a ride design and of the main design with the
gap envelope of :class:`~maglev_env.control.skyhook.GapEnvelope` (see _LQRBase);
``ride_scales=None`` gives the plain single-design LQR.

Estimation (LQGController): the steady-state Kalman filter of :mod:`maglev_env.estimation`
(rail position and rate, and wind force disturbance states; the model above is its vehicle
part). The wind states only keep the vehicle estimates unbiased; the control does not feed them
forward (the gap feedback and integral resist them). With ``TaskConfig.estimator_deck`` the
filter also carries the bridge deck's deflection d under the vertical magnets: rail motion the
vehicle follows at low frequency like the roughness, so the control acts on q - S (rho + T d)
with the same gains (T the deck states' share of each rail position, ``PhysicalModel.rail``).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import scipy.linalg
from scipy.signal import cont2discrete

from ..arrays import ComplexArray, FloatArray
from ..config import TaskConfig
from ..estimation import (
    N_DOF,
    NOISE_FLOOR,
    RAIL_CORNER_HZ,
    WIND_CORNER_HZ,
    KalmanFilter,
    PhysicalModel,
    design_kalman,
    physical_model,
    sos_state_space,
)
from ..physics.metrics import weighting_sos
from ..physics.vehicle import HEAVE, SWAY
from .skyhook import (
    GapEnvelope,
    MemberStates,
    ObservationLayout,
    as_batch,
    check_observation,
)

Filter = tuple[FloatArray, FloatArray, FloatArray, FloatArray]  # (A, B, C, D)

_sos_state_space = sos_state_space  # the name the tests and older code use

__all__ = [
    "DESIGN_WEIGHTS",
    "NOISE_FLOOR",
    "RAIL_CORNER_HZ",
    "WIND_CORNER_HZ",
    "KalmanFilter",
    "LQGController",
    "LQRController",
    "LQRDesign",
    "PhysicalModel",
    "design_kalman",
    "design_lqr",
    "physical_model",
]
INTEGRAL_TIME_S = 1.0  # T_i of the integral cost
# Reference weights of the design cost (module docstring): the reward weights of the
# environments' first version, on which the recorded sweep (agents/tuned/lqr.md) was run.
DESIGN_WEIGHTS = {"w_comfort": 1.0, "w_gap": 0.5, "w_effort": 0.05, "comfort_ref_m_s2": 0.315}


@dataclass(frozen=True)
class LQRDesign:
    """The discrete design: augmented system, gain and closed loop (module docstring)."""

    a: FloatArray  # discrete A of X = [q~, q', iota, w_k, w_d]
    b: FloatArray
    k: FloatArray  # a = -k X
    p: FloatArray
    closed_loop_eigenvalues: ComplexArray  # of A - B K
    int_map: FloatArray  # P: iota' = P g (orthonormal rows)
    n_wk: int
    n_wd: int
    wk: Filter | None
    wd: Filter | None
    model: PhysicalModel
    plant_ad: FloatArray  # discrete [q~, q'] model
    plant_bd: FloatArray
    gap_x: FloatArray  # g = gap_x [q~, q']

    @property
    def n_int(self) -> int:
        return self.int_map.shape[0]

    @property
    def spectral_radius(self) -> float:
        """Largest closed-loop |z| (< 1: stable)."""
        return float(np.max(np.abs(self.closed_loop_eigenvalues)))


def design_lqr(
    config: TaskConfig,
    gap_scale: float = 1.0,
    effort_scale: float = 1.0,
    int_scale: float = 1.0,
    comfort_scale: float = 1.0,
    weighting: str = "iso",
) -> LQRDesign:
    """Discrete LQR of ``config`` with the reward weights times the given scales.

    ``weighting="iso"`` puts the vertical comfort cost on the Wk-weighted mean cabin heave
    acceleration, as the reward does; ``"none"`` on the mean acceleration itself. The lateral
    one (guidance control) is Wd-weighted either way. ``int_scale=0`` drops the gap integral.
    """
    for name, value in (
        ("gap_scale", gap_scale),
        ("effort_scale", effort_scale),
        ("comfort_scale", comfort_scale),
    ):
        if not (np.isfinite(value) and value > 0.0):
            raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    if not (np.isfinite(int_scale) and int_scale >= 0.0):
        raise ValueError(f"int_scale must be a finite number >= 0, got {int_scale!r}")
    if weighting not in ("iso", "none"):
        raise ValueError(f"weighting must be 'iso' or 'none', got {weighting!r}")
    dt = config.control_dt
    model = physical_model(config)
    n_p, n_u, ng = 2 * N_DOF, config.n_actions, model.n_gap
    ad, bd, *_ = cont2discrete(
        (model.a[:n_p, :n_p], model.b[:n_p], np.zeros((1, n_p)), np.zeros((1, n_u))),
        dt,
        method="zoh",
    )
    guidance = config.control == "heave+guidance"
    fs = 1.0 / dt
    wk = sos_state_space(weighting_sos("Wk", fs)) if weighting == "iso" else None
    # The lateral comfort cost is always Wd-weighted: the guidance magnets push on the cabin
    # directly, and a cost on the unweighted sway acceleration asks for gains that cancel it up
    # to the Nyquist frequency (measured: Wd-RMS 2.5x the passive one at 10 m/s on the bridge).
    wd = sos_state_space(weighting_sos("Wd", fs)) if guidance else None
    # Integrate only the gap combinations the vehicle DOFs can change (the six lateral gaps
    # move with sway and yaw alone): an integrator of the rest would be uncontrollable.
    u_g, sv, _ = np.linalg.svd(model.e_gap)
    int_map = u_g[:, : int(np.sum(sv > 1e-9 * sv[0]))].T if int_scale > 0.0 else np.zeros((0, ng))
    n_int = int_map.shape[0]
    n_wk = 0 if wk is None else wk[0].shape[0]
    n_wd = 0 if wd is None else wd[0].shape[0]
    gap_x = np.zeros((ng, n_p))  # g = -E_g q~
    gap_x[:, :N_DOF] = -model.e_gap
    a, b = _augment(ad, bd, dt, gap_x, int_map, wk, wd)
    n = a.shape[0]

    cost_rows: list[tuple[FloatArray, FloatArray]] = []  # (C_z rows over X, D_z rows)
    w_c = comfort_scale * DESIGN_WEIGHTS["w_comfort"] / DESIGN_WEIGHTS["comfort_ref_m_s2"] ** 2
    off = n_p + n_int
    comfort = [(wk, HEAVE, n_wk)] + ([(wd, SWAY, n_wd)] if guidance else [])
    for filt, dof, nf in comfort:
        cx, du = _mean_acc(ad, bd, dt, dof)
        cz = np.zeros((1, n))
        if filt is None:  # cost on the mean acceleration itself
            cz[0, :n_p] = cx
            cost_rows.append((np.sqrt(w_c) * cz, np.sqrt(w_c) * du[None, :]))
            continue
        _, _, fc, fd = filt
        cz[0, :n_p] = fd[0, 0] * cx
        cz[0, off : off + nf] = fc[0]
        cost_rows.append((np.sqrt(w_c) * cz, np.sqrt(w_c) * fd[0, 0] * du[None, :]))
        off += nf
    w_g = gap_scale * DESIGN_WEIGHTS["w_gap"] / ng / config.gap_limit_m**2
    cz = np.zeros((ng, n))
    cz[:, :n_p] = gap_x
    cost_rows.append((np.sqrt(w_g) * cz, np.zeros((ng, n_u))))
    if n_int:
        w_i = int_scale * DESIGN_WEIGHTS["w_gap"] / ng / (config.gap_limit_m * INTEGRAL_TIME_S) ** 2
        cz = np.zeros((n_int, n))
        cz[:, n_p : n_p + n_int] = np.eye(n_int)
        cost_rows.append((np.sqrt(w_i) * cz, np.zeros((n_int, n_u))))
    w_e = effort_scale * DESIGN_WEIGHTS["w_effort"] / n_u
    cost_rows.append((np.zeros((n_u, n)), np.sqrt(w_e) * np.eye(n_u)))
    c_z = np.vstack([r[0] for r in cost_rows])
    d_z = np.vstack([r[1] for r in cost_rows])
    q_m, n_m, r_m = c_z.T @ c_z, c_z.T @ d_z, d_z.T @ d_z
    p = scipy.linalg.solve_discrete_are(a, b, q_m, r_m, s=n_m)
    k = np.linalg.solve(r_m + b.T @ p @ b, b.T @ p @ a + n_m.T)
    eig = np.linalg.eigvals(a - b @ k)
    return LQRDesign(a, b, k, p, eig, int_map, n_wk, n_wd, wk, wd, model, ad, bd, gap_x)


def _mean_acc(ad: FloatArray, bd: FloatArray, dt: float, dof: int) -> tuple[FloatArray, ...]:
    """(C, D) of the mean acceleration of DOF ``dof`` over the step: (v_k+1 - v_k) / dt."""
    row = np.zeros(ad.shape[0])
    row[N_DOF + dof] = 1.0
    return row @ (ad - np.eye(ad.shape[0])) / dt, row @ bd / dt


def _augment(
    ad: FloatArray,
    bd: FloatArray,
    dt: float,
    gap_x: FloatArray,
    int_map: FloatArray,
    wk: Filter | None,
    wd: Filter | None,
) -> tuple[FloatArray, FloatArray]:
    """Discrete (A, B) of X = [q~, q', iota, w_k, w_d]: the plant, the gap integral and the
    comfort filters fed with the mean heave / sway accelerations."""
    n_p, n_u, n_int = ad.shape[0], bd.shape[1], int_map.shape[0]
    sizes = [0 if f is None else f[0].shape[0] for f in (wk, wd)]
    n = n_p + n_int + sum(sizes)
    a = np.zeros((n, n))
    b = np.zeros((n, n_u))
    a[:n_p, :n_p] = ad
    b[:n_p] = bd
    if n_int:
        a[n_p : n_p + n_int, :n_p] = dt * int_map @ gap_x
        a[n_p : n_p + n_int, n_p : n_p + n_int] = np.eye(n_int)
    off = n_p + n_int
    for filt, dof, nf in ((wk, HEAVE, sizes[0]), (wd, SWAY, sizes[1])):
        if filt is None:
            continue
        fa, fb, _, _ = filt
        cx, du = _mean_acc(ad, bd, dt, dof)
        a[off : off + nf, :n_p] = fb @ cx[None, :]
        a[off : off + nf, off : off + nf] = fa
        b[off : off + nf] = fb @ du[None, :]
        off += nf
    return a, b


DesignScales = dict[str, Any]


def _gain_blocks(design: LQRDesign) -> tuple[FloatArray, ...]:
    """K split over [q~, q', iota, w_k, w_d]."""
    k, o = design.k, 2 * N_DOF
    i, w = design.n_int, design.n_wk
    return k[:, :N_DOF], k[:, N_DOF:o], k[:, o : o + i], k[:, o + i : o + i + w], k[:, o + i + w :]


class _LQRBase:
    """Shared controller state and the control law of one design, or of a blend of two.

    With ``ride_scales`` two designs share the per-member states (gap integral, Wk / Wd filter
    states): the main one (its scales weight the gap heavily: it keeps the magnets in the band
    when wind or the bridge push the gaps out) and a ride design used while the gaps are
    small. The action is (1 - beta) a_ride + beta a_main with beta from a
    :class:`~maglev_env.control.skyhook.GapEnvelope`, i.e. the gains are interpolated. Every frozen
    interpolation is a stabilising gain (:meth:`blend_eigenvalues`, checked in the tests); that
    alone does not prove stability while beta moves (it rises at once with a large gap and
    falls with a 10 s time constant), but no instability showed in the recorded runs.
    """

    def __init__(
        self,
        config: TaskConfig,
        scales: DesignScales,
        ride_scales: DesignScales | None,
        blend_band: tuple[float, float],
        blend_tau_s: float,
        name: str,
    ) -> None:
        full = replace(config, observation="full")
        self.design = design_lqr(full, **scales)
        self.ride = None if ride_scales is None else design_lqr(full, **ride_scales)
        self.config = config
        self.name = name
        self.dt = config.control_dt
        self.n_actions = config.n_actions
        self.layout = ObservationLayout.from_config(config)
        designs = [self.design] if self.ride is None else [self.design, self.ride]
        self._blocks = [_gain_blocks(d) for d in designs]
        self.wk = next((d.wk for d in designs if d.wk is not None), None)
        self.wd = next((d.wd for d in designs if d.wd is not None), None)
        self.int_map = max((d.int_map for d in designs), key=lambda m: m.shape[0])
        self.rail_static_t = self.design.model.rail_static.T
        self.envelope = (
            None
            if self.ride is None
            else GapEnvelope(config.gap_limit_m, blend_band, blend_tau_s, self.dt)
        )
        # Anti-windup: the gap integral is clamped (a gap held at the band edge for 4 T_i).
        self.int_bound = config.gap_limit_m * INTEGRAL_TIME_S * 4.0
        self.states = MemberStates(
            {
                "iota": (self.int_map.shape[0],),
                "wk": (0 if self.wk is None else self.wk[0].shape[0],),
                "wd": (0 if self.wd is None else self.wd[0].shape[0],),
                "peak": (),
                "started": (),
            }
        )

    def blend_eigenvalues(self, beta: float) -> ComplexArray:
        """Closed-loop eigenvalues of the design model with the gain frozen at ``beta``: the
        plant with the controller's integral and filter states, each design's gain zero on
        the states it does not have."""
        if self.ride is None:
            return self.design.closed_loop_eigenvalues
        d = self.design
        a, b = _augment(d.plant_ad, d.plant_bd, self.dt, d.gap_x, self.int_map, self.wk, self.wd)
        n_int = self.int_map.shape[0]
        n_wk = 0 if self.wk is None else self.wk[0].shape[0]
        k = np.zeros((b.shape[1], a.shape[0]))
        for weight, blocks in ((beta, self._blocks[0]), (1.0 - beta, self._blocks[1])):
            k_q, k_v, k_int, k_wk, k_wd = blocks
            o = 2 * N_DOF
            k[:, :o] += weight * np.hstack([k_q, k_v])
            k[:, o : o + k_int.shape[1]] += weight * k_int
            k[:, o + n_int : o + n_int + k_wk.shape[1]] += weight * k_wk
            k[:, o + n_int + n_wk : o + n_int + n_wk + k_wd.shape[1]] += weight * k_wd
        return np.linalg.eigvals(a - b @ k)

    def reset(self, mask: np.ndarray | None = None) -> None:
        """Clear the controller state (of the members in ``mask``) at an episode start."""
        self.states.reset(mask)

    def _gaps(self, x: FloatArray) -> FloatArray:
        gap = self.layout.get(x, "gap")
        if self.layout.guidance:
            gap = np.hstack([gap, self.layout.get(x, "lat_gap")])
        return gap

    def _control(
        self,
        s: dict[str, FloatArray],
        q: FloatArray,
        v: FloatArray,
        rho: FloatArray,
        mean_acc: FloatArray,
        gap: FloatArray,
    ) -> FloatArray:
        """-K X for X = [q - S rho, v, iota, w_k, w_d], the filter states first advanced by the
        mean accelerations of the last step; then integrates the current gaps."""
        started = s["started"] > 0.0
        for key, filt, col in (("wk", self.wk, 0), ("wd", self.wd, 1)):
            if filt is None:
                continue
            fa, fb, _, _ = filt
            new = s[key] @ fa.T + mean_acc[:, col : col + 1] * fb[:, 0]
            s[key] = np.where(started[:, None], new, 0.0)
        q_rel = q - rho @ self.rail_static_t
        actions = []
        for k_q, k_v, k_int, k_wk, k_wd in self._blocks:
            a = -(q_rel @ k_q.T) - v @ k_v.T
            if k_int.shape[1]:
                a -= s["iota"] @ k_int.T
            if k_wk.shape[1]:
                a -= s["wk"] @ k_wk.T
            if k_wd.shape[1]:
                a -= s["wd"] @ k_wd.T
            actions.append(a)
        action = actions[0]
        if self.envelope is not None:
            s["peak"], beta = self.envelope.update(s["peak"], gap)
            action = beta[:, None] * actions[0] + (1.0 - beta[:, None]) * actions[1]
        if self.int_map.shape[0]:
            step = self.dt * gap @ self.int_map.T
            s["iota"] = np.clip(s["iota"] + step, -self.int_bound, self.int_bound)
        s["started"][:] = 1.0
        return action

    def _finish(self, action: FloatArray, single: bool) -> np.ndarray:
        out = np.clip(action, -1.0, 1.0).astype(np.float32)
        return out[0] if single else out


def _check_config(config: TaskConfig) -> None:
    if config.history != 1:
        raise ValueError(f"history must be 1 for the LQR controllers, got {config.history!r}")


# Recorded sweep optimum of the LQG (agents/tuned/lqr.md): the main (band-holding) design, the
# ride design and the blend band. The full-state LQR leaves the band on one of the five bridge
# tuning seeds at every grid point; its own fallback choice (fewest terminations, then score)
# is the same point, so both controllers share these defaults.
DEFAULT_SCALES: DesignScales = {
    "gap_scale": 100.0,
    "effort_scale": 0.3,
    "int_scale": 0.3,
    "weighting": "none",
}
DEFAULT_RIDE: DesignScales | None = {
    "gap_scale": 1.0,
    "effort_scale": 0.3,
    "int_scale": 0.3,
    "weighting": "none",
}
DEFAULT_BAND = (0.6, 0.85)


class LQRController(_LQRBase):
    """Full-state discrete LQR on ``observation="full"``.

    The vehicle displacements and velocities are read from the observation (unscaled by
    VEHICLE_DISP / VEHICLE_VEL), the rail position under each magnet from the gap deviation,
    rho = g + E_g q; the wind forces are not observed. The mean cabin accelerations that drive
    the Wk / Wd filter states are the velocity differences between observations over dt.
    Defaults: the recorded sweep's best (agents/tuned/lqr.md).

    Args:
        config: the environment's TaskConfig with ``observation="full"``, ``history=1``.
        gap_scale, effort_scale, int_scale, comfort_scale, weighting: the main design, see
            :func:`design_lqr`.
        ride_scales: keyword arguments of :func:`design_lqr` for the ride design blended in
            while the gaps are small (see _LQRBase); None: the main design alone.
        blend_band: (lo, hi) fractions of gap_limit_m over which the action goes from the ride
            design to the main one.
        blend_tau_s: release time constant of the gap envelope (s).
        name: label for benchmarks.
    """

    def __init__(
        self,
        config: TaskConfig,
        gap_scale: float = DEFAULT_SCALES["gap_scale"],
        effort_scale: float = DEFAULT_SCALES["effort_scale"],
        int_scale: float = DEFAULT_SCALES["int_scale"],
        comfort_scale: float = 1.0,
        weighting: str = DEFAULT_SCALES["weighting"],
        ride_scales: DesignScales | None = DEFAULT_RIDE,
        blend_band: tuple[float, float] = DEFAULT_BAND,
        blend_tau_s: float = 10.0,
        name: str = "lqr",
    ) -> None:
        _check_config(config)
        check_observation(config, "full", "LQRController")
        scales = {
            "gap_scale": gap_scale,
            "effort_scale": effort_scale,
            "int_scale": int_scale,
            "comfort_scale": comfort_scale,
            "weighting": weighting,
        }
        super().__init__(config, scales, ride_scales, blend_band, blend_tau_s, name)
        self.states.shapes["v_prev"] = (2,)

    def act(self, obs: np.ndarray) -> np.ndarray:
        """Normalised actions in [-1, 1] for one observation or a batch (B, obs_dim)."""
        x, single = as_batch(obs, self.layout)
        s = self.states.ensure(x.shape[0])
        q = self.layout.get(x, "q")
        v = self.layout.get(x, "v")
        gap = self._gaps(x)
        rho = gap + q @ self.design.model.e_gap.T
        vel = v[:, [HEAVE, SWAY]]
        mean_acc = (vel - s["v_prev"]) / self.dt
        s["v_prev"] = vel
        return self._finish(self._control(s, q, v, rho, mean_acc, gap), single)


class LQGController(_LQRBase):
    """The LQR gains on the state of a steady-state Kalman filter of the "sensors" channels.

    Each call: predict with the previous applied action (the observation's last channels),
    x_k|k-1 = A x_k-1|k-1 + B a_k-1, correct with the measured channels, then act with the LQR
    gains of :func:`design_lqr` on q - S rho and q' of the estimate (rho + T d with the deck
    state of ``config.estimator_deck``; the rail rate, wind force and previous-velocity states
    only serve the estimate). The comfort filters run on the
    measured mean cabin accelerations and the gap integral on the measured gaps. Defaults: the
    recorded sweep's best (agents/tuned/lqr.md).

    Args:
        config: the environment's TaskConfig with ``observation="sensors"``, ``history=1``.
        gap_scale, effort_scale, int_scale, comfort_scale, weighting: the main design, see
            :func:`design_lqr`.
        ride_scales: keyword arguments of :func:`design_lqr` for the ride design blended in
            while the gaps are small (see _LQRBase); None: the main design alone.
        blend_band: (lo, hi) fractions of gap_limit_m over which the action goes from the ride
            design to the main one.
        blend_tau_s: release time constant of the gap envelope (s).
        noise_scale: factor on the measurement noise floors of :func:`design_kalman`.
        name: label for benchmarks.
    """

    def __init__(
        self,
        config: TaskConfig,
        gap_scale: float = DEFAULT_SCALES["gap_scale"],
        effort_scale: float = DEFAULT_SCALES["effort_scale"],
        int_scale: float = DEFAULT_SCALES["int_scale"],
        comfort_scale: float = 1.0,
        weighting: str = DEFAULT_SCALES["weighting"],
        ride_scales: DesignScales | None = DEFAULT_RIDE,
        blend_band: tuple[float, float] = DEFAULT_BAND,
        blend_tau_s: float = 10.0,
        noise_scale: float = 1.0,
        name: str = "lqg",
    ) -> None:
        _check_config(config)
        check_observation(config, "sensors", "LQGController")
        scales = {
            "gap_scale": gap_scale,
            "effort_scale": effort_scale,
            "int_scale": int_scale,
            "comfort_scale": comfort_scale,
            "weighting": weighting,
        }
        super().__init__(config, scales, ride_scales, blend_band, blend_tau_s, name)
        self.kf = design_kalman(config, noise_scale)
        names = ["gap", "gap_rate"]
        if self.layout.guidance:
            names += ["lat_gap", "lat_gap_rate"]
        self._meas = [*names, "bogie_acc", "cabin_acc", "gyro"]
        self.states.shapes["x"] = (self.kf.a.shape[0],)

    @property
    def estimator_eigenvalues(self) -> FloatArray:
        return self.kf.eigenvalues

    def act(self, obs: np.ndarray) -> np.ndarray:
        """Normalised actions in [-1, 1] for one observation or a batch (B, obs_dim)."""
        x, single = as_batch(obs, self.layout)
        y = np.hstack([self.layout.get(x, k) for k in self._meas])
        return self._finish(self._estimate_and_control(x, y), single)

    def _estimate_and_control(self, x: FloatArray, y: FloatArray) -> FloatArray:
        """The filter's update with the measurements ``y`` of the sensor frames ``x`` (B, .),
        then the LQR law on the estimate: the actions before clipping."""
        s = self.states.ensure(x.shape[0])
        lay, kf = self.layout, self.kf
        prev = lay.get(x, "prev_action")
        started = s["started"][:, None] > 0.0
        prior = np.where(started, s["x"] @ kf.a.T + prev @ kf.b.T, 0.0)
        innovation = y - prior @ kf.c.T - prev @ kf.d.T
        s["x"] = prior + innovation @ kf.gain.T
        est = s["x"]
        m = kf.model
        return self._control(
            s,
            est[:, m.index("q")],
            est[:, m.index("v")],
            m.rail(est),
            lay.get(x, "cabin_acc"),
            self._gaps(x),
        )

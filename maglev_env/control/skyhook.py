"""Skyhook / groundhook controller from the EMS vehicle's sensors, and the observation layout.

The controller adds to the passive EMS force of bogie j (positive lifts the bogie and pushes the
guideway down, the convention of :class:`~maglev_env.envs.MaglevBridgeEnv`)

    u_j = (1 - beta) [ - c_sky v_cj                      skyhook on the cabin above bogie j
                       - c_ground v_j                    groundhook on the bogie heave velocity
                       - k_soft k_v HP(g_j)              primary softening
                       - c_soft c_v HP(g_j') ]
          + k_int integral(g_j dt)                       gap holding at low frequency

and, with guidance control, u_yj = -c_lateral v_ycj + k_int_lateral integral(g_yj dt) per
guidance magnet; g_j is the gap deviation (gap minus nominal, positive when the gap opens). The
passive EMS force on the bogie is k_v g_j - c_v (z_j' - z_gj') (:mod:`maglev_env.physics.vehicle`,
Eq. 4b-4c of Kwon et al. 2008), so ``-k_soft k_v g_j`` removes the fraction k_soft of the EMS
stiffness: a positive k_soft softens the primary (checked in simulation: k_soft = 0.5 doubles
the mean gap offset under a steady wind lift). The damping part acts on the measured gap rate,
which also holds the irregularity rate that the passive EMS does not damp
(``include_irregularity_rate=False``). HP is an optional first-order high-pass (corner
``soft_corner_hz``, off by default) that keeps the EMS stiffness below it.

Physics.md section 6: skyhook on the cabin alone reaches the cabin only through the secondary,
attenuated by about k_s / k_v (4 %), so it needs the softening to matter; the wind on the
vehicle, on the other hand, shifts the gaps by millimetres at low frequency, which the integral
term (the integral action of a real EMS gap controller) takes out, clamped (anti-windup) at
``int_limit`` times the force limit. Softening widens the gap excursions, so the comfort terms
fade out (beta of a :class:`GapEnvelope`, from 0 to 1 while the largest recent gap deviation
goes across ``fade_band`` of the safe band) when strong wind or the bridge push the gaps out.

Velocity estimates (none of them is measured directly):

- cabin heave: the cabin accelerometer channel is the mean acceleration over the control step,
  (v_k - v_k-1) / dt, so summing ``dt a_k`` integrates it exactly; a leak factor
  lambda = exp(-dt / tau) per step turns the sum into a first-order high-pass of the velocity
  (corner 1 / (2 pi tau), default 0.16 Hz, phase lead 9 deg at the 0.97 Hz cabin heave mode)
  so that accelerometer offsets and slow wind drifts do not wind it up;
- cabin above bogie j: v_cj = z_c' - a_j th_y' + e_j th_x' (Kwon et al. 2008, Eq. 3b) with the
  roll and pitch rates read from the gyros, lateral v_ycj = y_c' + a_j th_z' (Eq. 3a) with the
  sway velocity integrated like the heave and the yaw rate from the gyro;
- bogie heave: the bogie accelerometers sample the instantaneous acceleration, integrated by the
  trapezoidal rule with the same leak.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..arrays import FloatArray
from ..config import TaskConfig, force_limit_n, observation_groups
from ..physics.bridge import paper_bridge

N_BOGIES = 6


@dataclass(frozen=True)
class ObservationLayout:
    """Where each channel group sits in one observation frame, and its scale (physical/obs).

    Built from :func:`maglev_env.config.observation_groups` (the table in the MaglevBridgeEnv
    docstring) for ``history=1``. ``slices`` maps a group name to (start, stop, scale); groups
    absent in a configuration are missing from it.
    """

    observation: str
    guidance: bool
    n_bridge: int
    slices: dict[str, tuple[int, int, float]]
    size: int

    @classmethod
    def from_config(cls, config: TaskConfig, n_bridge: int | None = None) -> ObservationLayout:
        """Layout of ``config``; ``n_bridge`` modes in the "full" observation on the bridge
        (default: those of ``config.simulation.bridge``)."""
        if config.history != 1:
            raise ValueError(f"history must be 1 for these controllers, got {config.history!r}")
        guidance = config.control == "heave+guidance"
        if config.observation == "full" and config.on_bridge:
            n = paper_bridge(config.simulation.bridge).n_modes if n_bridge is None else n_bridge
        else:
            n = 0
        nominal_gap = config.simulation.vehicle.nominal_gap_m
        groups = [g[:3] for g in observation_groups(config, n, nominal_gap)]
        slices: dict[str, tuple[int, int, float]] = {}
        start = 0
        for name, size, scale in groups:
            slices[name] = (start, start + size, scale)
            start += size
        return cls(config.observation, guidance, n, slices, start)

    def get(self, obs: FloatArray, name: str) -> FloatArray:
        """Channel group ``name`` of a batch of observations (B, size), in physical units."""
        start, stop, scale = self.slices[name]
        return obs[:, start:stop] * scale


def as_batch(obs: np.ndarray, layout: ObservationLayout) -> tuple[FloatArray, bool]:
    """(obs as a float64 batch (B, size), whether the input was a single observation)."""
    x = np.asarray(obs, dtype=np.float64)
    single = x.ndim == 1
    x = x[None, :] if single else x
    if x.ndim != 2 or x.shape[1] != layout.size:
        raise ValueError(
            f"obs must have shape ({layout.size},) or (B, {layout.size}) for this configuration, "
            f"got {np.shape(obs)}"
        )
    return x, single


def check_observation(config: TaskConfig, allowed: str, who: str) -> None:
    if config.observation != allowed:
        raise ValueError(f"observation must be {allowed!r} for {who}, got {config.observation!r}")


class MemberStates:
    """Per-member arrays of a controller, allocated on the first batch and cleared by mask."""

    def __init__(self, shapes: dict[str, tuple[int, ...]]) -> None:
        self.shapes = shapes
        self.batch = 0
        self.arrays: dict[str, FloatArray] = {}

    def ensure(self, batch: int) -> dict[str, FloatArray]:
        if batch != self.batch:
            self.batch = batch
            self.arrays = {k: np.zeros((batch, *s)) for k, s in self.shapes.items()}
        return self.arrays

    def reset(self, mask: np.ndarray | None = None) -> None:
        if mask is None or self.batch == 0:
            self.batch = 0
            self.arrays = {}
            return
        m = np.asarray(mask, dtype=bool).reshape(-1)
        if m.size != self.batch:
            raise ValueError(f"mask must have {self.batch} entries, got {m.size}")
        for a in self.arrays.values():
            a[m] = 0.0


class GapEnvelope:
    """How close the gaps run to the band edge: a schedule variable beta in [0, 1].

    m_k = max(max_j |g_j|, lambda m_k-1), lambda = exp(-dt / tau): the largest gap deviation
    held and released with the time constant tau (a peak detector; it rises at once when a
    gust or the bridge pushes the gaps out and falls slowly, so the schedule does not flicker),
    then beta = clip((m - lo g_lim) / ((hi - lo) g_lim), 0, 1) with band = (lo, hi) as
    fractions of the safe band half-width g_lim.
    """

    def __init__(self, gap_limit_m: float, band: tuple[float, float], tau_s: float, dt: float):
        lo, hi = band
        if not (0.0 <= lo < hi <= 1.0):
            raise ValueError(f"band must be (lo, hi) with 0 <= lo < hi <= 1, got {band!r}")
        if not (np.isfinite(tau_s) and tau_s > 0.0):
            raise ValueError(f"tau_s must be a finite number > 0 s, got {tau_s!r}")
        self.lo, self.hi = lo * gap_limit_m, hi * gap_limit_m
        self.decay = float(np.exp(-dt / tau_s))

    def update(self, peak: FloatArray, gap: FloatArray) -> tuple[FloatArray, FloatArray]:
        """(new peak state (B,), beta (B,)) for the gap deviations ``gap`` (B, n)."""
        peak = np.maximum(np.abs(gap).max(axis=1), self.decay * peak)
        return peak, np.clip((peak - self.lo) / (self.hi - self.lo), 0.0, 1.0)


# Recorded sweep optimum (agents/tuned/skyhook.md: no gap termination on the tuning seeds,
# every gap within 90 % of the band, lowest mean Wk-RMS ratio to passive over the bridge and
# ground scenarios). k_soft = 0.7 is the 0.3 x passive primary of docs/model.md.
DEFAULT_GAINS: dict[str, float] = {
    "c_sky": 80.0e3,
    "c_ground": 0.0,
    "k_soft": 0.7,
    "c_soft": 0.0,
    "k_int": 0.25e6,
    "soft_corner_hz": 0.0,
    "int_limit": 1.0,
}
DEFAULT_FADE_BAND: tuple[float, float] | None = (0.5, 0.75)
DEFAULT_LATERAL = 50.0e3  # N s/m per guidance magnet


class SkyhookController:
    """Skyhook / groundhook with primary softening and gap holding, from the "sensors" layout.

    Args:
        config: the environment's TaskConfig (``env.unwrapped.task.config``); needs
            ``observation="sensors"``, ``history=1``; ``control`` "heave" or "heave+guidance".
        c_sky: skyhook damping per bogie on the cabin vertical velocity above it (N s/m).
        c_ground: groundhook damping per bogie on its heave velocity (N s/m); negative values
            cancel part of the EMS damping, which acts on the bogie velocity on rigid ground.
        k_soft: fraction of the EMS stiffness k_v removed (-), 0 passive, < 1 keeps it stable.
        c_soft: fraction of the EMS damping c_v removed, on the measured gap rate (-).
        k_int: integral gain on the gap deviation per bogie (N / (m s)); with k_v the corner of
            the gap holding is k_int / ((1 - k_soft) k_v) rad/s.
        c_lateral: lateral skyhook damping per guidance magnet on the cabin lateral velocity at
            it (N s/m); needs ``control="heave+guidance"``; None: DEFAULT_LATERAL with guidance
            control (it halves the Wd-RMS at 10 m/s wind on the bridge, agents/tuned/compare.md),
            0 without.
        k_int_lateral: integral gain on the lateral gap deviation (N / (m s)), guidance only.
        soft_corner_hz: corner of a first-order high-pass on the gap and gap rate that the
            softening acts on (Hz); 0 softens at all frequencies. Above the corner the primary
            is softened (the bogie stops copying short roughness waves), below it the EMS keeps
            its stiffness against the wind and bridge motion (0.2-1 Hz).
        int_limit: anti-windup: the integral term is clamped at int_limit x force limit (-);
            below 1 it leaves headroom for the dynamic terms when a steady wind load would
            otherwise take the whole force budget.
        fade_band: (lo, hi) fractions of gap_limit_m: the skyhook, groundhook and softening
            terms are scaled by 1 - beta of a :class:`GapEnvelope`, so they fade out while the
            gaps run between lo and hi of the band (strong wind, the bridge) and the EMS plus
            gap holding keep the magnets off the band edge; None: no fading.
        fade_tau_s: release time constant of the envelope (s).
        tau_s: leak time constant of the velocity integrators (s).
        name: label for benchmarks.

    The defaults are the best gains of the recorded sweep
    (``python -m agents.tools.tuning skyhook``, agents/tuned/skyhook.md).
    """

    def __init__(
        self,
        config: TaskConfig,
        c_sky: float = DEFAULT_GAINS["c_sky"],
        c_ground: float = DEFAULT_GAINS["c_ground"],
        k_soft: float = DEFAULT_GAINS["k_soft"],
        c_soft: float = DEFAULT_GAINS["c_soft"],
        k_int: float = DEFAULT_GAINS["k_int"],
        c_lateral: float | None = None,
        k_int_lateral: float = 0.0,
        soft_corner_hz: float = DEFAULT_GAINS["soft_corner_hz"],
        int_limit: float = DEFAULT_GAINS["int_limit"],
        fade_band: tuple[float, float] | None = DEFAULT_FADE_BAND,
        fade_tau_s: float = 10.0,
        tau_s: float = 1.0,
        name: str = "skyhook",
    ) -> None:
        check_observation(config, "sensors", "SkyhookController")
        self.layout = ObservationLayout.from_config(config)
        if c_lateral is None:
            c_lateral = DEFAULT_LATERAL if self.layout.guidance else 0.0
        for pname, value in (
            ("c_sky", c_sky),
            ("c_ground", c_ground),
            ("k_soft", k_soft),
            ("c_soft", c_soft),
            ("k_int", k_int),
            ("c_lateral", c_lateral),
            ("k_int_lateral", k_int_lateral),
            ("soft_corner_hz", soft_corner_hz),
            ("tau_s", tau_s),
        ):
            if not np.isfinite(value):
                raise ValueError(f"{pname} must be finite, got {value!r}")
        if not k_soft < 1.0:
            raise ValueError(
                f"k_soft must be < 1 (k_soft >= 1 removes all EMS stiffness), got {k_soft!r}"
            )
        if not c_soft < 1.0:
            raise ValueError(f"c_soft must be < 1, got {c_soft!r}")
        if k_int < 0.0 or k_int_lateral < 0.0:
            raise ValueError(
                f"k_int and k_int_lateral must be >= 0, got {k_int!r}, {k_int_lateral!r}"
            )
        if not 0.0 < int_limit <= 1.0:
            raise ValueError(f"int_limit must be in (0, 1], got {int_limit!r}")
        if soft_corner_hz < 0.0:
            raise ValueError(f"soft_corner_hz must be >= 0 Hz, got {soft_corner_hz!r}")
        if tau_s <= 0.0:
            raise ValueError(f"tau_s must be > 0 s, got {tau_s!r}")
        if not self.layout.guidance and (c_lateral != 0.0 or k_int_lateral != 0.0):
            raise ValueError(
                "c_lateral and k_int_lateral need control='heave+guidance', "
                f"got control={config.control!r}"
            )
        self.config = config
        self.name = name
        self.c_sky, self.c_ground = float(c_sky), float(c_ground)
        self.k_soft, self.c_soft, self.k_int = float(k_soft), float(c_soft), float(k_int)
        self.c_lateral, self.k_int_lateral = float(c_lateral), float(k_int_lateral)
        self.dt = config.control_dt
        self.leak = float(np.exp(-self.dt / tau_s))
        # First-order high-pass y_k = h (y_k-1 + x_k - x_k-1), h = tau / (tau + dt), the
        # backward-Euler discretisation of s tau / (1 + s tau) (tau = 1 / (2 pi f_c)).
        self.soft_corner_hz = float(soft_corner_hz)
        self.int_limit = float(int_limit)
        if soft_corner_hz > 0.0:
            tau_hp = 1.0 / (2.0 * np.pi * soft_corner_hz)
            self.hp = tau_hp / (tau_hp + self.dt)
        else:
            self.hp = 0.0
        self.force_limit = force_limit_n(config)
        self.fade = (
            None
            if fade_band is None
            else GapEnvelope(config.gap_limit_m, fade_band, fade_tau_s, self.dt)
        )
        params = config.simulation.vehicle
        self.kv = params.primary_vertical_stiffness_n_m
        self.cv = params.primary_vertical_damping_n_s_m
        self.a = np.asarray(params.bogie_x_m, dtype=float)
        self.e = np.asarray(params.bogie_y_m, dtype=float)
        self.n_actions = config.n_actions
        self.states = MemberStates(
            {
                "v_heave": (),
                "v_sway": (),
                "v_bogie": (N_BOGIES,),
                "acc_bogie": (N_BOGIES,),
                "gap_int": (N_BOGIES,),
                "gap_prev": (N_BOGIES,),
                "rate_prev": (N_BOGIES,),
                "gap_hp": (N_BOGIES,),
                "rate_hp": (N_BOGIES,),
                "started": (),
                "peak": (),
                "lat_gap_int": (N_BOGIES,),
            }
        )

    def reset(self, mask: np.ndarray | None = None) -> None:
        """Clear the integrators (of the members in ``mask``), e.g. at an episode start."""
        self.states.reset(mask)

    def forces(self, obs: np.ndarray) -> FloatArray:
        """Requested forces (B, n_actions) in N, before the force limit; updates the state."""
        x, _ = as_batch(obs, self.layout)
        lay = self.layout
        s = self.states.ensure(x.shape[0])
        dt, leak = self.dt, self.leak
        gap = lay.get(x, "gap")
        gap_rate = lay.get(x, "gap_rate")
        acc_b = lay.get(x, "bogie_acc")
        cabin_acc = lay.get(x, "cabin_acc")
        roll_rate, pitch_rate, yaw_rate = lay.get(x, "gyro").T

        s["v_heave"] = leak * s["v_heave"] + dt * cabin_acc[:, 0]
        s["v_sway"] = leak * s["v_sway"] + dt * cabin_acc[:, 1]
        s["v_bogie"] = leak * s["v_bogie"] + 0.5 * dt * (acc_b + s["acc_bogie"])
        s["acc_bogie"] = acc_b
        limit = self.int_limit * self.force_limit
        if self.k_int > 0.0:
            s["gap_int"] = np.clip(s["gap_int"] + dt * gap, -limit / self.k_int, limit / self.k_int)

        if self.hp > 0.0:
            # Started from the first gap (not from zero): no step at the episode start.
            first = s["started"] == 0.0
            s["gap_prev"][first], s["rate_prev"][first] = gap[first], gap_rate[first]
            s["gap_hp"] = self.hp * (s["gap_hp"] + gap - s["gap_prev"])
            s["rate_hp"] = self.hp * (s["rate_hp"] + gap_rate - s["rate_prev"])
            s["gap_prev"], s["rate_prev"] = gap, gap_rate
            soft_gap, soft_rate = s["gap_hp"], s["rate_hp"]
        else:
            soft_gap, soft_rate = gap, gap_rate
        s["started"][:] = 1.0
        v_cabin = s["v_heave"][:, None] - pitch_rate[:, None] * self.a + roll_rate[:, None] * self.e
        u = np.zeros((x.shape[0], self.n_actions))
        comfort = (
            -self.c_sky * v_cabin
            - self.c_ground * s["v_bogie"]
            - self.k_soft * self.kv * soft_gap
            - self.c_soft * self.cv * soft_rate
        )
        if self.fade is not None:
            s["peak"], beta = self.fade.update(s["peak"], gap)
            comfort *= 1.0 - beta[:, None]
        u[:, :N_BOGIES] = comfort + self.k_int * s["gap_int"]
        if lay.guidance:
            lat_gap = lay.get(x, "lat_gap")
            if self.k_int_lateral > 0.0:
                bound = limit / self.k_int_lateral
                s["lat_gap_int"] = np.clip(s["lat_gap_int"] + dt * lat_gap, -bound, bound)
            v_lat = s["v_sway"][:, None] + yaw_rate[:, None] * self.a
            u[:, N_BOGIES:] = -self.c_lateral * v_lat + self.k_int_lateral * s["lat_gap_int"]
        return u

    def act(self, obs: np.ndarray) -> np.ndarray:
        """Normalised actions in [-1, 1] for one observation (n_actions,) or a batch (B, n)."""
        single = np.asarray(obs).ndim == 1
        action = np.clip(self.forces(obs) / self.force_limit, -1.0, 1.0).astype(np.float32)
        return action[0] if single else action

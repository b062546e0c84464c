"""The EMS magnets of :mod:`maglev_env.physics.ems` as the vertical primary suspension of the
coupled vehicle / bridge system (``SimulationConfig.suspension = "ems"``), and with
``EMSSuspensionParams.guidance_magnets`` the guidance pairs of :mod:`maglev_env.physics.
guidance` as the lateral one: the numpy path, which the compiled step
(``_stages.magnet_coils``) follows in the same order of operations.

States per vertical magnet j: the coil current i_j and the gap controller's integral state
q_j = int(g_j - g0) dt. Force on bogie j (up; the reaction presses the guideway down):
F_j = k (i_j / g_j)^2 (:func:`~maglev_env.physics.ems.magnet_force`), in place of the paper's
W_j + k_v d_j + c_v d_j' (Table 2's element, W_j the static load; d_j the gap deviation).

How it meets the Newmark step (:meth:`MagnetBank.advance`, docs/ems.md):

- **Mechanics, implicit part**: the Newmark step (:meth:`CoupledSystem.step`) keeps the paper's
  spring and dashpot in its matrices: they are the loop's linearisation at the static point
  (the gains are designed so, at each magnet's static load), and implicit in them the stiff
  closed-loop bogie mode stays unconditionally stable.
- **Mechanics, explicit part**: the remainder R_j = F_j - W_j - (linear element's force), the
  magnet's departure from its linearisation, is added to the primary force (the ``control``
  input of :meth:`CoupledSystem.external_force`) from the end of the previous step: a
  one-step lag of a small term (second order in the gap excursion, plus the linearised
  loop's departure from the element, within 1.1 % over 0.1-20 Hz), moved to the load side as
  the pseudo-force method of nonlinear structural dynamics does; the step is then first
  order in that term, second order in the rest.
- **Coil and controller, exact within sub-steps**: the inner current loop's time constant,
  L0 / (R + K_c) = 0.4 ms, is shorter than the 2 ms physics step, so an explicit update would
  be unstable. Over each step the gap, gap rate and bogie acceleration are taken linear in
  time between the Newmark states at t_n and t_n+1; ``coil_substeps`` sub-steps solve the coil
  equation exactly for coefficients frozen at each sub-step's midpoint (it is linear in i:
  di/dt = alpha - beta i, an exponential update, stable for any step: the exponential Euler
  method, Hochbruck and Ostermann, "Exponential integrators", Acta Numerica 19, 2010), the
  chopper's voltage limit chosen from the command at the sub-step's start and the current
  clipped to [0, i_max] after it (the converter holds it there); the integral state by the
  midpoint rule (exact for a gap linear in time).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..arrays import FloatArray
from .ems import UTM01_EMS, EMSParams, design_gap_controller, linearise_magnet, static_current
from .guidance import UTM01_GUIDANCE, GuidanceParams, design_guidance_controller, linearise_guidance


@dataclass(frozen=True)
class EMSSuspensionParams:
    """The magnets, their gap controller's design and their integration in the coupled step.

    Attributes:
        magnet: one bogie's magnet, coil and chopper (:class:`~maglev_env.physics.ems.EMSParams`);
            its nominal gap must be the vehicle's.
        current_loop_bandwidth_hz: inner current loop bandwidth (Hz), as
            :func:`~maglev_env.physics.ems.design_gap_controller`: 400 Hz.
        integral_time_s: the gap controller's integral time T_I (s): 60 s.
        coil_substeps: sub-steps of the coil and controller per physics step (-). 8: 0.25 ms at
            the 2 ms step, under the inner loop's 0.4 ms time constant, so that the voltage
            limit and the clip at the current limits switch within a step; the exponential
            update is stable at any count (docs/ems.md gives the convergence).
        force_gap_floor_m: smallest gap the magnet force and inductance are evaluated at (m).
            Contact (gap <= 0) is outside the model: it ends the task's band, but a passive
            crossing or ``terminate_on_band_exit=False`` runs on, and F = k (i / g)^2 would
            diverge; 0.5 mm (5 % of g0) keeps the force finite (at most 400 x k (i/g0)^2).
            Not a physical value: a magnet at contact rests on its skids. The guidance
            magnets' gaps are floored at the same value.
        guidance: one bogie's pair of guidance magnets and its controller's integral time
            (:class:`~maglev_env.physics.guidance.GuidanceParams`), used with
            ``guidance_magnets``.
        guidance_magnets: the lateral primary element as the guidance magnet pairs of
            ``guidance`` (True), each pair with its two coils and its gap controller designed
            on Table 2's k_h, c_h, or the paper's spring and dashpot (False, default). On the
            numpy path and both compiled steps (docs/ems.md, "The guidance magnets in the
            coupled simulation").
    """

    magnet: EMSParams = UTM01_EMS
    current_loop_bandwidth_hz: float = 400.0
    integral_time_s: float = 60.0
    coil_substeps: int = 8
    force_gap_floor_m: float = 0.0005
    guidance: GuidanceParams = UTM01_GUIDANCE
    guidance_magnets: bool = False

    def __post_init__(self) -> None:
        if not isinstance(self.magnet, EMSParams):
            raise ValueError(f"magnet must be an EMSParams, got {type(self.magnet).__name__}")
        for name in ("current_loop_bandwidth_hz", "integral_time_s", "force_gap_floor_m"):
            value = getattr(self, name)
            ok = isinstance(value, (int, float)) and not isinstance(value, bool)
            if not (ok and math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
        if self.force_gap_floor_m >= self.magnet.nominal_gap_m:
            raise ValueError(
                f"force_gap_floor_m must be below the nominal gap "
                f"{self.magnet.nominal_gap_m:g} m, got {self.force_gap_floor_m!r}"
            )
        n = self.coil_substeps
        if not (isinstance(n, (int, np.integer)) and not isinstance(n, bool) and 1 <= n <= 1000):
            raise ValueError(f"coil_substeps must be an integer in [1, 1000], got {n!r}")
        if not isinstance(self.guidance, GuidanceParams):
            raise ValueError(
                f"guidance must be a GuidanceParams, got {type(self.guidance).__name__}"
            )
        if self.force_gap_floor_m >= self.guidance.magnet.nominal_gap_m:
            raise ValueError(
                f"force_gap_floor_m must be below the guidance magnets' nominal gap "
                f"{self.guidance.magnet.nominal_gap_m:g} m, got {self.force_gap_floor_m!r}"
            )
        if not isinstance(self.guidance_magnets, bool):
            raise ValueError(
                f"guidance_magnets must be True or False, got {self.guidance_magnets!r}"
            )


SUSPENSIONS = ("linear", "ems")
"""Values of ``SimulationConfig.suspension``: the paper's spring and dashpot, or the magnets."""


def check_suspension(value: object, name: str = "suspension") -> str:
    """``value`` if one of :data:`SUSPENSIONS`; ValueError naming itself and the allowed."""
    if not (isinstance(value, str) and value in SUSPENSIONS):
        raise ValueError(f"{name} must be one of {SUSPENSIONS}, got {value!r}")
    return value


def libm_expm1(x: FloatArray) -> FloatArray:
    """expm1 of each element by the C library (``math.expm1``), as the compiled step calls it.

    numpy's own vectorised expm1 (its AVX2 / AVX-512 loops) differs from the C library's by one
    ulp on some 8 % of the coil's arguments (docs/ems.md, "Bit for bit"), which would part the
    two paths by round-off from the first step. Element by element costs the numpy path a
    fifth at 64 members (5.3 ms per control step against 4.4), little for one (2.38 ms
    against 2.34)."""
    flat = np.ravel(x).tolist()
    return np.fromiter(map(math.expm1, flat), float, len(flat)).reshape(np.shape(x))


def phi1(x: FloatArray) -> FloatArray:
    """(exp(x) - 1) / x, 1 + x / 2 for abs(x) < 1e-8 (the exponential integrator's weight of a
    constant input), from the C library's expm1 as the compiled step evaluates it."""
    small = np.abs(x) < 1e-8
    safe = np.where(small, 1.0, x)
    return np.where(small, 1.0 + 0.5 * x, libm_expm1(safe) / safe)


MAGNET_GAINS: tuple[str, ...] = (
    "i0",
    "gap_gain",
    "rate_gain",
    "acc_gain",
    "int_gain",
    "load",
    "kv",
    "cv",
    "cr",
    "current_per_newton",
)
"""Per-magnet constants, the first rows of :attr:`MagnetBank.table`: the gap controller's
static current (A), gap, rate, acceleration and integral gains (A/m, A s/m, A s^2/m, A/(m s)),
the static load (N), the linear element it is designed to be (k_v N/m, c_v and the roughness
rate's c_r N s/m) and 1 / k_i at the static point (A/N)."""

MAGNET_STATES: tuple[str, ...] = (
    "current",
    "integral",
    "remainder",
    "signal_gap",
    "signal_rate",
    "signal_acc",
    "signal_gap_rate",
)
"""The states, the next rows of :attr:`MagnetBank.table`: coil current (A), gap integral
(m s), the explicit force remainder (N, up on the bogie), and at the last Newmark state the
gap deviation (m), the controller's rate (m/s), the bogie acceleration (m/s^2) and the gap's
own rate (m/s)."""

MAGNET_ROWS = MAGNET_GAINS + MAGNET_STATES
"""Rows of :attr:`MagnetBank.table`, in order (the compiled step reads them by place).

With the guidance magnets (``EMSSuspensionParams.guidance_magnets``) the table's columns are
the vertical magnets, then the left magnet of every guidance pair, then the right one
(:attr:`MagnetBank.columns`). Each guidance magnet is written in its own gap's coordinates,
where it has the levitation magnet's form (:mod:`maglev_env.physics.guidance`): the left
magnet's gap deviation is the lateral deviation d = y_rail - y_bogie, its "load" the bias force
F_b and its acceleration the bogie's a_y (toward the left rail), the right magnet's are -d,
F_b and -a_y; the pair's controller, delta_ref = P d + D d' + I int(d) dt - K_a a_y, is then
i_ref = i_b + P dg + D dg' + I int(dg) dt - K_a a for each of them, with the pair's gains. Each
carries half the lateral element (k_h / 2, c_h / 2), so that the left one's remainder less
the right one's is the pair's, F_L - F_R - (k_h d + c_h d')."""


@dataclass
class MagnetBank:
    """The magnets of a batch, (B, columns) each: states, per-member gains, and the explicit
    force remainder the next Newmark step adds (module docstring). All of them are rows of one
    array, :attr:`table` (:data:`MAGNET_ROWS`, B, columns), which the compiled step reads and
    updates in place.

    Args:
        params: the magnets and their integration.
        batch, n_magnets: members and vertical magnets per member (0: no magnets, the
            compiled step's placeholder for the linear suspension).
        dt: the physics step (s).
        include_irregularity_rate: the controller's rate term acts on the full gap rate
            (True) or, as the paper's dashpot (Eq. 4c, False), on the gap rate without the
            roughness rate (module docstring of :mod:`maglev_env.physics.coupled`). The coil's
            motional e.m.f. always sees the full gap rate (physics, not a choice).
        n_guidance: guidance pairs per member (0: the paper's lateral elements), two columns
            each after the vertical magnets (:data:`MAGNET_ROWS`).
    """

    params: EMSSuspensionParams
    batch: int
    n_magnets: int
    dt: float
    include_irregularity_rate: bool = False
    n_guidance: int = 0
    table: FloatArray = field(init=False)

    def __post_init__(self) -> None:
        self.table = np.zeros((len(MAGNET_ROWS), self.batch, self.columns))
        magnet, guide = self.params.magnet, self.params.guidance.magnet
        self._k = magnet.force_constant_n_m2_a2
        self._designs: dict[tuple[float, float, float], tuple[float, ...]] = {}
        self._guidance_designs: dict[tuple[float, float], tuple[float, ...]] = {}
        # The inner loop's gain is the same at every load: 2 pi f_c L0 - R.
        bandwidth = self.params.current_loop_bandwidth_hz
        self.loop_gain_v_a = 2.0 * math.pi * bandwidth * magnet.nominal_inductance_h - (
            magnet.resistance_ohm
        )
        self.guidance_loop_gain_v_a = 2.0 * math.pi * bandwidth * guide.nominal_inductance_h - (
            guide.resistance_ohm
        )
        nc, ng = self.n_magnets, self.n_guidance
        floor = self.params.force_gap_floor_m
        # Column blocks with the constants of their magnets: (columns, k, R, K_c, u_max,
        # i_max, g0, gap floor).
        self._blocks: list[tuple[slice, tuple[float, ...]]] = []
        for cols, m, kc in (
            (slice(0, nc), magnet, self.loop_gain_v_a),
            (slice(nc, nc + 2 * ng), guide, self.guidance_loop_gain_v_a),
        ):
            if cols.stop > cols.start:
                constants = (
                    m.force_constant_n_m2_a2,
                    m.resistance_ohm,
                    kc,
                    m.voltage_limit_v,
                    m.current_limit_a,
                    m.nominal_gap_m,
                    floor,
                )
                self._blocks.append((cols, constants))

    @property
    def columns(self) -> int:
        """Columns of :attr:`table`: the vertical magnets, then two per guidance pair."""
        return self.n_magnets + 2 * self.n_guidance

    @property
    def _gains(self) -> dict[str, FloatArray]:
        """The gain rows of :attr:`table` by name (views, every column)."""
        return {name: self.table[k] for k, name in enumerate(MAGNET_GAINS)}

    def _row(self, name: str) -> FloatArray:
        """Row ``name`` of :attr:`table`, every column (a view)."""
        return self.table[MAGNET_ROWS.index(name)]

    @property
    def current_per_newton(self) -> FloatArray:
        """1 / k_i at each vertical magnet's static point (A/N), (B, nc)."""
        return self._row("current_per_newton")[:, : self.n_magnets]

    @property
    def current(self) -> FloatArray:
        """The vertical magnets' coil currents (A), (B, nc)."""
        return self._row("current")[:, : self.n_magnets]

    @property
    def integral(self) -> FloatArray:
        """The vertical magnets' gap integrals int(g - g0) dt (m s), (B, nc)."""
        return self._row("integral")[:, : self.n_magnets]

    @property
    def remainder(self) -> FloatArray:
        """The vertical magnets' explicit force remainder the next Newmark step adds (N, up on
        the bogie), (B, nc)."""
        return self._row("remainder")[:, : self.n_magnets]

    @property
    def guidance_current(self) -> FloatArray:
        """The guidance coils' currents (A), (B, 2 n_guidance): the left magnets of the pairs,
        then the right ones."""
        return self._row("current")[:, self.n_magnets :]

    @property
    def guidance_current_per_newton(self) -> FloatArray:
        """1 / K_i of each guidance pair, K_i = 4 F_b / i_b its force per ampere of
        differential current at the centre (A/N), (B, n_guidance)."""
        nc = self.n_magnets
        return self._row("current_per_newton")[:, nc : nc + self.n_guidance]

    @property
    def lateral_remainder(self) -> FloatArray:
        """Each guidance pair's explicit force remainder, F_L - F_R - (k_h d + c_h d') (N, +y on
        the bogie), (B, n_guidance): the left magnet's column less the right one's."""
        nc, ng = self.n_magnets, self.n_guidance
        rem = self._row("remainder")
        return rem[:, nc : nc + ng] - rem[:, nc + ng :]  # type: ignore[no-any-return]

    @property
    def _signals(self) -> FloatArray:
        """At the last Newmark state: gap deviation, the controller's rate, bogie
        acceleration, the gap's rate, (4, B, columns), each magnet in its own gap's
        coordinates."""
        return self.table[len(MAGNET_GAINS) + 3 :]

    def _design(self, load_n: float, kv: float, cv: float) -> tuple[float, ...]:
        """(i0, P, D, K_a, I, 1 / k_i) of the gap controller at static load ``load_n`` (cached)."""
        key = (load_n, kv, cv)
        if key not in self._designs:
            magnet = self.params.magnet
            if static_current(magnet, load_n) > magnet.current_limit_a:
                raise ValueError(
                    f"the static load {load_n:.4g} N per magnet needs "
                    f"{static_current(magnet, load_n):.4g} A at the nominal gap, above "
                    f"current_limit_a = {magnet.current_limit_a:g} A"
                )
            c = design_gap_controller(
                magnet,
                load_n,
                kv,
                cv,
                current_loop_bandwidth_hz=self.params.current_loop_bandwidth_hz,
                integral_time_s=self.params.integral_time_s,
            )
            lin = linearise_magnet(magnet, load_n)
            self._designs[key] = (
                c.static_current_a,
                c.gap_gain_a_m,
                c.rate_gain_a_s_m,
                c.acceleration_gain_a_s2_m,
                c.integral_gain_a_m_s,
                1.0 / lin.current_gain_n_a,
            )
        return self._designs[key]

    def _guidance_design(self, kh: float, ch: float) -> tuple[float, ...]:
        """(i_b, P, D, K_a, I, 1 / K_i) of a guidance pair's controller for the lateral element
        k_h, c_h (cached): :func:`~maglev_env.physics.guidance.design_guidance_controller`
        with the pair's integral time and the vertical magnets' inner-loop bandwidth."""
        key = (kh, ch)
        if key not in self._guidance_designs:
            guidance = self.params.guidance
            c = design_guidance_controller(
                guidance,
                kh,
                ch,
                current_loop_bandwidth_hz=self.params.current_loop_bandwidth_hz,
            )
            self._guidance_designs[key] = (
                c.static_current_a,
                c.gap_gain_a_m,
                c.rate_gain_a_s_m,
                c.acceleration_gain_a_s2_m,
                c.integral_gain_a_m_s,
                1.0 / linearise_guidance(guidance).current_gain_n_a,
            )
        return self._guidance_designs[key]

    def linear_force(
        self,
        gap_dev: FloatArray,
        gap_rate: FloatArray,
        rough_rate: FloatArray,
        rows: slice | np.ndarray = slice(None),
        cols: slice = slice(None),
    ) -> FloatArray:
        """The force of the paper's element that the Newmark step holds implicitly (N, toward
        the rail on the bogie): k_v d + c_v (d' - r') + c_r r' (c_r = c_v with the irregularity
        rate; for a guidance magnet half the lateral element, k_h / 2 and c_h / 2, c_r = 0)."""
        g = self._gains
        return (
            g["kv"][rows, cols] * gap_dev
            + g["cv"][rows, cols] * (gap_rate - rough_rate)
            + (g["cr"][rows, cols] * rough_rate)
        )

    def _force(
        self, current: FloatArray, gap_dev: FloatArray, constants: tuple[float, ...]
    ) -> FloatArray:
        """k (i / g)^2 (N, toward the rail on the bogie) at the gap floored (force_gap_floor_m),
        for the constants of one column block."""
        k, _, _, _, _, g0, floor = constants
        gap = np.maximum(g0 + gap_dev, floor)
        return k * (current / gap) ** 2  # type: ignore[no-any-return]

    def force(self, rows: slice | np.ndarray, gap_dev: FloatArray) -> FloatArray:
        """The vertical magnets' force k (i / g)^2 (N, up on the bogie) at the gap floored
        (force_gap_floor_m)."""
        gap = np.maximum(self.params.magnet.nominal_gap_m + gap_dev, self.params.force_gap_floor_m)
        return self._k * (self.current[rows] / gap) ** 2

    def reset_member(
        self,
        i: int,
        static_load: FloatArray,
        kv: FloatArray,
        cv: FloatArray,
        cr: FloatArray,
        gap_dev: FloatArray,
        gap_rate: FloatArray,
        rough_rate: FloatArray,
        bogie_acc: FloatArray,
    ) -> None:
        """Gains of member ``i``'s vertical magnets at their static loads (N, (nc,)), and the
        states that put it in the static equilibrium the engine solved: the current whose force
        is the linear element's there (remainder zero, no start-up transient) and the integral
        state that makes the controller ask for that current."""
        g = self._gains
        nc = self.n_magnets
        lev = slice(0, nc)
        for j in range(nc):
            design = self._design(float(static_load[j]), float(kv[j]), float(cv[j]))
            for name, value in zip(
                ("i0", "gap_gain", "rate_gain", "acc_gain", "int_gain"), design[:5], strict=True
            ):
                g[name][i, j] = value
            g["current_per_newton"][i, j] = design[5]
        g["load"][i, lev], g["kv"][i, lev], g["cv"][i, lev] = static_load, kv, cv
        g["cr"][i, lev] = cr
        rows = np.array([i])
        target = static_load + self.linear_force(gap_dev, gap_rate, rough_rate, rows, lev)[0]
        gap = np.maximum(self.params.magnet.nominal_gap_m + gap_dev, self.params.force_gap_floor_m)
        current = gap * np.sqrt(np.maximum(target, 0.0) / self._k)
        self.current[i] = np.minimum(current, self.params.magnet.current_limit_a)
        ctrl_rate = gap_rate if self.include_irregularity_rate else gap_rate - rough_rate
        reference_without_integral = (
            g["i0"][i, lev]
            + g["gap_gain"][i, lev] * gap_dev
            + g["rate_gain"][i, lev] * ctrl_rate
            - g["acc_gain"][i, lev] * bogie_acc
        )
        self.integral[i] = (self.current[i] - reference_without_integral) / g["int_gain"][i, lev]
        self._signals[:, i, lev] = gap_dev, ctrl_rate, bogie_acc, gap_rate
        self.remainder[i] = self.force(rows, gap_dev[None])[0] - target

    def reset_guidance(
        self,
        i: int,
        kh: FloatArray,
        ch: FloatArray,
        held_force: FloatArray,
        deviation: FloatArray,
        deviation_rate: FloatArray,
        acceleration: FloatArray,
    ) -> None:
        """Gains of member ``i``'s guidance pairs for their lateral elements k_h, c_h (N/m,
        N s/m, (n_guidance,)) and the states of the static equilibrium the engine solved: at
        lateral deviation d (m), rate d' (m/s) and bogie acceleration a_y (m/s^2, +y), the
        currents i_b +- delta whose net force is the linear element's k_h d + c_h d' plus
        ``held_force`` (N, +y on the bogie: the part of the mean side force the pair's integral
        term holds), and the integral states that make each magnet's controller ask for its
        current. delta from the pair's force by Newton's method, from the linearisation
        delta = F / K_i (exact at d = 0)."""
        g = self._gains
        nc, ng = self.n_magnets, self.n_guidance
        if ng == 0:
            raise ValueError("reset_guidance needs a bank with guidance pairs (n_guidance > 0)")
        left, right = slice(nc, nc + ng), slice(nc + ng, nc + 2 * ng)
        for j in range(ng):
            design = self._guidance_design(float(kh[j]), float(ch[j]))
            for col in (nc + j, nc + ng + j):
                for name, value in zip(
                    ("i0", "gap_gain", "rate_gain", "acc_gain", "int_gain"),
                    design[:5],
                    strict=True,
                ):
                    g[name][i, col] = value
                g["current_per_newton"][i, col] = design[5]
        guidance = self.params.guidance
        magnet = guidance.magnet
        for cols in (left, right):
            g["load"][i, cols] = guidance.bias_force_n
            g["kv"][i, cols] = 0.5 * kh
            g["cv"][i, cols] = 0.5 * ch
            g["cr"][i, cols] = 0.0
        d, rate, acc = (
            np.asarray(x, dtype=float) for x in (deviation, deviation_rate, acceleration)
        )
        target = kh * d + ch * rate + held_force
        k, g0 = magnet.force_constant_n_m2_a2, magnet.nominal_gap_m
        floor = self.params.force_gap_floor_m
        g_left, g_right = np.maximum(g0 + d, floor), np.maximum(g0 - d, floor)
        i_b = g["i0"][i, left]
        delta = target * g["current_per_newton"][i, left]
        for _ in range(8):
            f = k * ((i_b + delta) / g_left) ** 2 - k * ((i_b - delta) / g_right) ** 2
            slope = 2.0 * k * ((i_b + delta) / g_left**2 + (i_b - delta) / g_right**2)
            delta = delta - (f - target) / slope
        i_max = magnet.current_limit_a
        zero = np.zeros(ng)
        for cols, sign in ((left, 1.0), (right, -1.0)):
            dg, ctrl, a = sign * d, sign * rate, sign * acc
            current = np.minimum(np.maximum(i_b + sign * delta, 0.0), i_max)
            self.table[MAGNET_ROWS.index("current"), i, cols] = current
            reference_without_integral = (
                g["i0"][i, cols]
                + g["gap_gain"][i, cols] * dg
                + g["rate_gain"][i, cols] * ctrl
                - g["acc_gain"][i, cols] * a
            )
            self.table[MAGNET_ROWS.index("integral"), i, cols] = (
                current - reference_without_integral
            ) / g["int_gain"][i, cols]
            self._signals[:, i, cols] = dg, ctrl, a, ctrl
            constants = self._blocks[-1][1]
            linear = self.linear_force(dg[None], ctrl[None], zero[None], np.array([i]), cols)[0]
            self.table[MAGNET_ROWS.index("remainder"), i, cols] = (
                self._force(current, dg, constants) - g["load"][i, cols] - linear
            )

    def advance(
        self,
        gap_dev: FloatArray,
        gap_rate: FloatArray,
        rough_rate: FloatArray,
        bogie_acc: FloatArray,
        modulation_a: FloatArray | None = None,
    ) -> None:
        """Advance the coils and controllers over one physics step to the Newmark state at
        t_n+1 (its gap deviation, gap rate, roughness rate and bogie acceleration, (B,
        columns), each magnet in its own gap's coordinates: :data:`MAGNET_ROWS`), then set the
        remainder for the next step (module docstring). ``modulation_a``: a current added to
        the controller's reference (A, (B, columns)), held over the step."""
        p = self.params
        g = self._gains
        ctrl_rate_all = gap_rate if self.include_irregularity_rate else gap_rate - rough_rate
        start_all = self._signals.copy()
        # Each linear in time between the two Newmark states (the gap's own rate drives the
        # motional e.m.f.).
        end_all = np.stack([gap_dev, ctrl_rate_all, bogie_acc, gap_rate])
        n_sub = p.coil_substeps
        h = self.dt / n_sub
        current_row = self._row("current")
        integral_row = self._row("integral")
        remainder_row = self._row("remainder")
        base_all = g["i0"] if modulation_a is None else g["i0"] + modulation_a
        for cols, constants in self._blocks:
            k_force, r, kc, u_max, i_max, g0, floor = constants
            r_loop = r + kc
            start, end = start_all[..., cols], end_all[..., cols]
            i = current_row[:, cols]
            q = integral_row[:, cols]
            base = base_all[:, cols]
            gap_gain, rate_gain = g["gap_gain"][:, cols], g["rate_gain"][:, cols]
            int_gain, acc_gain = g["int_gain"][:, cols], g["acc_gain"][:, cols]
            two_k = 2.0 * k_force
            for k in range(n_sub):
                theta = (k + 0.5) / n_sub
                dg, rate, acc, true_rate = start + theta * (end - start)
                q_mid = q + 0.5 * h * dg
                ref = base + gap_gain * dg + rate_gain * rate + int_gain * q_mid
                ref -= acc_gain * acc
                ref = np.minimum(np.maximum(ref, 0.0), i_max)
                gap = np.maximum(g0 + dg, floor)
                inductance = two_k / gap  # L(g) = mu0 N^2 A / (2 g)
                motional = true_rate / gap  # di/dt gains i g' / g
                command = r_loop * ref - kc * i  # u = R i_ref + K_c (i_ref - i)
                saturated = np.abs(command) > u_max
                # Unsaturated: L di/dt = R' (i_ref - i) + L i g'/g; at the limit: u_max - R i.
                alpha = np.where(saturated, np.sign(command) * u_max, r_loop * ref) / inductance
                beta = np.where(saturated, r, r_loop) / inductance - motional
                # i(t + h) = i + h (alpha - beta i) phi1(-beta h): the exact solution, written
                # with one transcendental (e^x = 1 + x phi1(x)); at the balance alpha = beta i
                # the increment is zero exactly.
                i = i + (h * (alpha - beta * i)) * phi1(-beta * h)
                i = np.minimum(np.maximum(i, 0.0), i_max)
                q = q + h * dg
            current_row[:, cols] = i
            integral_row[:, cols] = q
            remainder_row[:, cols] = (
                self._force(i, gap_dev[:, cols], constants)
                - g["load"][:, cols]
                - self.linear_force(
                    gap_dev[:, cols], gap_rate[:, cols], rough_rate[:, cols], slice(None), cols
                )
            )
        self._signals[...] = end_all

"""A batch of independent vehicles crossing the same route: the hot path of every experiment.

Each member has its own speed, mean wind speed, payload, roughness profile and wind field, and
its own clock, so members can be reset one at a time (vector environments autoreset members as
their episodes end). All members share the route (``approach_m`` of rigid ground, the bridge or a
rigid guideway of the same length, ``exit_m`` of rigid ground) and the physics step.

At reset, what depends only on time along the member's trajectory is tabulated once on the wind
time grid: the along-wind fluctuation at the vehicle, u(x(t_k), t_k), and the modal bridge wind
forces F_i(t_k) (Eq. 7). A physics step then needs only index arithmetic and gathers on these
tables, the roughness profile (Eq. 11) and the mode shapes, for the whole batch at once.
:class:`~maglev_env.physics.simulate.Crossing` is this engine with one member and zero control.
"""

from __future__ import annotations

import importlib.util
import math
import os

import numpy as np

from ..arrays import FloatArray, IndexArray
from . import _kernel
from ._layout import Packed
from .aero import VehicleAerodynamics, aerodynamic_damping_ratios, bridge_modal_wind_forces
from .bridge import ModalBridge, paper_bridge
from .coupled import CoupledState, CoupledSystem, nonzero_lists
from .levitation import MagnetBank
from .params import check_speed_kmh
from .roughness import RoughnessProfile, generate_profile_arrays
from .vehicle import VehicleModel, utm01_model, utm01_modes
from .wind import WindField, WindSpectrum, node_positions, spectrum_at_nodes

# Mean wind speeds whose bridge wind maps an engine keeps (a few hundred kB each at most).
_WIND_MAPS_KEPT = 8


def kernel_available() -> bool:
    """Whether the compiled kernel can be used (numba installed and not disabled)."""
    return importlib.util.find_spec("numba") is not None and not os.environ.get(
        "MAGLEV_ENV_NO_NUMBA"
    )


def max_time_step(
    vehicle_params, bridge: ModalBridge | None, min_steps_per_period: int
) -> tuple[float, str, float]:
    """Largest allowed dt (s), with the name and frequency (Hz) of the mode that sets it."""
    modes = [(m.name, m.frequency_hz) for m in utm01_modes(vehicle_params)]
    if bridge is not None:
        modes += list(zip(bridge.mode_names, bridge.frequencies_hz.tolist(), strict=True))
    name, f_max = max(modes, key=lambda item: item[1])
    return 1.0 / (min_steps_per_period * f_max), name, f_max


def check_time_step(
    dt: float, vehicle_params, bridge: ModalBridge | None, min_steps_per_period: int
) -> None:
    """ValueError unless dt gives ``min_steps_per_period`` steps per period of every mode."""
    limit, name, f_max = max_time_step(vehicle_params, bridge, min_steps_per_period)
    if not (math.isfinite(dt) and 0.0 < dt <= limit):
        raise ValueError(
            f"dt must be in (0, {limit:.4g}] s for the modes kept: at least "
            f"{min_steps_per_period} steps per period of the {f_max:.3g} Hz {name} mode, "
            f"got {dt!r}"
        )


def validate_member(
    speed_kmh: float, wind_speed: float, load: float, max_wind_speed: float
) -> None:
    """ValueError naming the first out-of-range scenario value."""
    check_speed_kmh(speed_kmh)
    if not (math.isfinite(wind_speed) and 0.0 <= wind_speed <= max_wind_speed):
        raise ValueError(f"wind_speed must be in [0, {max_wind_speed:g}] m/s, got {wind_speed!r}")
    if not (math.isfinite(load) and 0.0 <= load <= 1.0):
        raise ValueError(f"load must be in [0, 1] (0 empty, 1 fully loaded), got {load!r}")


def _index_lists(mask: np.ndarray) -> np.ndarray:
    """Row r: the column indices where ``mask[r]`` is true, ascending, padded with zeros."""
    out = np.zeros(mask.shape, dtype=np.int64)
    for r, row in enumerate(mask):
        where = np.flatnonzero(row)
        out[r, : where.size] = where
    return out


class CrossingEngine:
    """Batch of crossings on one route, stepped together.

    Args:
        config: a :class:`~maglev_env.physics.simulate.SimulationConfig` (time step, route,
            components).
        on_bridge: the flexible bridge (True) or a rigid guideway of the same length (False).
        batch_size: number of members.
        bridge: modal data (default: the paper's bridge from ``config.bridge``).
    """

    def __init__(
        self, config, on_bridge: bool, batch_size: int = 1, bridge: ModalBridge | None = None
    ) -> None:
        if not (isinstance(batch_size, int) and batch_size >= 1):
            raise ValueError(f"batch_size must be an integer >= 1, got {batch_size!r}")
        self.config = cfg = config
        self.on_bridge = on_bridge
        if on_bridge:
            self.bridge: ModalBridge | None = bridge or paper_bridge(cfg.bridge)
            self.bridge_length = self.bridge.length_m
        else:
            self.bridge = None
            self.bridge_length = bridge.length_m if bridge is not None else cfg.bridge.length_m
        check_time_step(cfg.dt_s, cfg.vehicle, self.bridge, cfg.min_steps_per_period)
        self.dt = cfg.dt_s
        self.batch = batch_size
        self.x_start = -cfg.approach_m
        self.x_end = self.bridge_length + cfg.exit_m
        self.base_vehicle = cfg.vehicle
        self._models: dict[float, VehicleModel] = {}
        model = self.vehicle_model(0.0)
        self.contact_x = model.contact_x_m
        self.n_contacts = model.n_contacts
        self.rails = (model.contact_y_m < 0).astype(np.intp)  # 0 left, 1 right
        self.aero_map = model.aero_map
        self.system = CoupledSystem(
            model,
            self.bridge,
            cfg.dt_s,
            track_eccentricity_m=cfg.deck.track_eccentricity_m,
            include_irregularity_rate=cfg.include_irregularity_rate,
            include_convective_rate=cfg.include_convective_rate,
            batch_size=batch_size,
        )
        self.air_density = cfg.wind.air_density_kg_m3
        self.aero = VehicleAerodynamics(cfg.vehicle_aero, self.air_density)
        margin = 1.0
        self.rough_start = self.x_start + self.contact_x.min() - margin
        self.rough_end = self.x_end + self.contact_x.max() + margin
        spacing = cfg.wind.node_spacing_m
        self.wind_nodes = node_positions(self.x_start - spacing, self.x_end + spacing, spacing)
        self.wind_dt = cfg.wind.time_step_s
        self.projection = (
            None if self.bridge is None else self.bridge.nodal_projection(self.wind_nodes)
        )
        self._wind_maps: dict[float, tuple[FloatArray, FloatArray, FloatArray, FloatArray]] = {}

        b, n = batch_size, self.system.n_bridge
        self.speed = np.zeros(b)  # m/s
        self.speed_kmh = np.zeros(b)
        self.wind_speed = np.zeros(b)
        self.load = np.zeros(b)
        self.t = np.zeros(b)  # time since the member's reset (s)
        self.steps = np.zeros(b, dtype=np.int64)
        self.n_steps = np.zeros(b, dtype=np.int64)  # physics steps of a full crossing
        self.rough_x0 = self.rough_start
        self.rough_dx = cfg.roughness.dx_m
        self.rough_values: FloatArray | None = None  # (B, rails, nx)
        self.rough_slopes: FloatArray | None = None
        self.wind_u = np.zeros((b, 2))  # u at the vehicle on the wind time grid, (B, nt)
        self.bridge_force = np.zeros((b, 2, n))  # modal wind forces, (B, nt, n)
        self.bridge_force_static = np.zeros((b, n))  # mean-wind modal forces
        self.state = CoupledState(*(np.zeros((b, self.system.n_dof)) for _ in range(3)))
        # The vertical magnets' coil and controller states with suspension="ems"
        # (maglev_env.physics.levitation), None for the paper's linear elements.
        self.magnets: MagnetBank | None = None
        # The guidance magnet pairs, one per lateral element, with suspension="ems" and
        # ems.guidance_magnets (the numpy path and both compiled steps).
        self.guidance = cfg.suspension == "ems" and cfg.ems.guidance_magnets
        if cfg.suspension == "ems":
            self.magnets = MagnetBank(
                cfg.ems,
                b,
                self.n_contacts,
                cfg.dt_s,
                cfg.include_irregularity_rate,
                n_guidance=self.n_contacts if self.guidance else 0,
            )
        # What the compiled step reads without the magnets: a bank of none.
        self._no_magnets = MagnetBank(cfg.ems, b, 0, cfg.dt_s)
        self._member_ready = np.zeros(b, dtype=bool)
        self._member_constants: list[tuple[float, float] | None] = [None] * b
        self._start: tuple | None = None  # see _start_inputs
        # The compiled substep loop when numba is installed (MAGLEV_ENV_NO_NUMBA=1 disables);
        # numba itself is imported on the first compiled step.
        self.use_kernel = kernel_available()
        self._packed: Packed | None = None  # the compiled step's constants (_kernel_packed)
        # Fields of the member reset last (for inspection), built when asked for.
        self._last_profile: tuple[FloatArray, FloatArray] | RoughnessProfile | None = None
        self._last_wind: WindSpectrum | WindField | None = None
        # The inputs at t = 0 of the member reset last (the task's first observation uses them).
        self.last_reset_inputs: dict[str, FloatArray] | None = None

    # -- members ----------------------------------------------------------------------------------

    @property
    def last_profile(self) -> RoughnessProfile | None:
        """The roughness profile of the member reset last."""
        data = self._last_profile
        if isinstance(data, tuple):
            data = RoughnessProfile(self.rough_start, self.config.roughness.dx_m, *data)
            self._last_profile = data
        return data

    @property
    def last_wind_field(self) -> WindField | None:
        """The wind field of the member reset last (its samples are computed when asked for)."""
        data = self._last_wind
        if isinstance(data, WindSpectrum):
            data = data.field()
            self._last_wind = data
        return data

    def vehicle_model(self, load: float) -> VehicleModel:
        """The UTM-01 model with payload fraction ``load`` (cached)."""
        if load not in self._models:
            self._models[load] = utm01_model(self.base_vehicle.with_load(load))
        return self._models[load]

    def duration(self, speed_kmh: float) -> float:
        """Simulated time of a full crossing at ``speed_kmh`` (s), a whole number of steps."""
        return self.crossing_steps(speed_kmh) * self.dt

    def crossing_steps(self, speed_kmh: float) -> int:
        return math.ceil((self.x_end - self.x_start) / (speed_kmh / 3.6) / self.dt)

    def reset_member(
        self, i: int, speed_kmh: float, wind_speed: float, load: float, rng: np.random.Generator
    ) -> None:
        """Start member ``i`` on a new crossing with fields drawn from ``rng``.

        The roughness comes from the first child stream of ``rng`` and the wind field from the
        second, so the same seed gives the same roughness with or without wind.
        """
        cfg = self.config
        validate_member(speed_kmh, wind_speed, load, cfg.wind.max_mean_speed_m_s)
        rough_rng, wind_rng = rng.spawn(2)
        steps = self.crossing_steps(speed_kmh)
        duration = steps * self.dt
        speed = speed_kmh / 3.6

        values, slopes = generate_profile_arrays(
            cfg.roughness, self.rough_start, self.rough_end, rough_rng
        )
        if self.rough_values is None or self.rough_values.shape[1:] != values.shape:
            shape = (self.batch, *values.shape)
            self.rough_values = np.zeros(shape)
            self.rough_slopes = np.zeros(shape)
        assert self.rough_slopes is not None
        self.rough_values[i] = values
        self.rough_slopes[i] = slopes
        self.rough_x0, self.rough_dx = self.rough_start, cfg.roughness.dx_m
        self._last_profile = (values, slopes)

        # The nodes were made (node_positions) and the wind speed checked (validate_member).
        spectrum = spectrum_at_nodes(
            cfg.wind, wind_speed, self.wind_nodes, duration + self.dt, wind_rng
        )
        self._last_wind = spectrum
        nt = spectrum.nt
        self._ensure_wind_rows(nt)
        added = None
        if self.bridge is not None:
            added, static, per_u, per_w = self._bridge_wind_maps(wind_speed)
            # w enters the modal forces only: combined before its FFT (6 instead of 39), in
            # the same batched FFT as u.
            u, w_forces = spectrum.samples_with(per_w)
        else:
            u = spectrum.samples(0)
        # u at the vehicle on the wind time grid (WindField.at at the samples, u only): linear
        # between the two nodes around it, on the uniform node grid; the vehicle stays within
        # the nodes, which reach one spacing beyond the route.
        nodes = self.wind_nodes
        s = (self.x_start + speed * spectrum.t - nodes[0]) * (1.0 / cfg.wind.node_spacing_m)
        np.minimum(np.maximum(s, 0.0, out=s), nodes.size - 1.0, out=s)
        k = np.minimum(s.astype(np.intp), nodes.size - 2)
        frac = s - k
        rows = np.arange(nt)
        u_vehicle = u[rows, k] * (1.0 - frac) + u[rows, k + 1] * frac
        self.wind_u[i, :nt] = u_vehicle
        self.wind_u[i, nt:] = u_vehicle[-1]
        if self.bridge is not None:
            forces = u @ per_u
            forces += w_forces
            forces += static
            self.bridge_force[i, :nt] = forces
            self.bridge_force[i, nt:] = forces[-1]
            self.bridge_force_static[i] = static
        # The member's constants depend on its payload and mean wind only (their factorisation
        # is some 10 % of a reset): kept while they stay the same.
        if self._member_constants[i] != (load, wind_speed):
            self.system.set_member(i, self.vehicle_model(load), added)
            self._member_constants[i] = (load, wind_speed)

        self.speed[i], self.speed_kmh[i] = speed, speed_kmh
        self.wind_speed[i], self.load[i] = wind_speed, load
        self.t[i] = 0.0
        self.steps[i] = 0
        self.n_steps[i] = steps
        self._member_ready[i] = True

        # Static equilibrium under the loads at t = 0 (no start-up transient).
        members = np.array([i])
        inp = self._start_inputs(i)
        force = self.force(inp, members)
        phi = inp["phi"][0]
        phi_rate = inp["phi_rate"][0] if "phi_rate" in inp else None
        # K's LU factors kept between resets: Phi at the start is fixed, so K changes only with
        # the member's constants and, through the convective rate, the speed.
        start = ("start", None if phi_rate is None else speed)
        u0 = self.system.static_displacement(phi, force[0], i, phi_rate, reuse=start)
        held = None
        if self.guidance:
            u0, held = self._centred_equilibrium(inp, u0, i, phi_rate, start)
        self.state.u[i] = u0
        self.state.v[i] = 0.0
        self.state.a[i] = 0.0
        self.last_reset_inputs = inp
        if self.magnets is not None:
            sysm, nc = self.system, self.n_contacts
            gap, rate = self.gap_signals(inp, members)
            if held is not None:
                zero = np.zeros(nc)
                self.magnets.reset_guidance(
                    i, sysm.kp[i, nc:], sysm.cp[i, nc:], held, gap[0, nc:], rate[0, nc:], zero
                )
            self.magnets.reset_member(
                i,
                sysm.static_load[i, :nc],
                sysm.kp[i, :nc],
                sysm.cp[i, :nc],
                sysm.cr[i, :nc],
                gap[0, :nc],
                rate[0, :nc],
                inp["irregularity_rate"][0, :nc],
                np.zeros(nc),  # at rest: the bogies' acceleration is zero
            )

    def _centred_equilibrium(
        self,
        inp: dict[str, FloatArray],
        u0: FloatArray,
        i: int,
        phi_rate: FloatArray | None,
        reuse: tuple,
    ) -> tuple[FloatArray, FloatArray]:
        """The static equilibrium of member ``i`` with the guidance pairs' loops: their integral
        terms give the loop a static stiffness the paper's lateral element lacks
        (:mod:`maglev_env.physics.guidance`), so it holds the mean side force at zero lateral
        deviation, the state a vehicle reaches that has run in the wind before the crossing
        (docs/ems.md). From the linear equilibrium ``u0`` (K u0 = F): the lateral forces h
        on the primary elements (the held force, +y on the bogies) that bring every lateral
        deviation to zero, from K x_j = G^T e_j, the deviations' response to a unit force on
        lateral element j (K's factors reused); the least-norm h where elements share a
        deviation (the two magnets of a bogie pair on the two rails). Returns (u, h)."""
        sysm, nc, n = self.system, self.n_contacts, self.system.n_bridge
        phi = inp["phi"][0]
        lateral = slice(nc, 2 * nc)

        def deviation(x: FloatArray) -> FloatArray:
            # Lateral rows of gap_signals: guideway minus magnet (no lateral roughness).
            return -sysm.relative(x[None], inp["phi"])[0, lateral]

        unit = np.empty((nc, sysm.n_dof))
        for j in range(nc):
            f = np.zeros(sysm.n_dof)
            f[:n] = -phi[nc + j]
            f[n:] = sysm.E[nc + j]
            unit[j] = sysm.static_displacement(phi, f, i, phi_rate, reuse=reuse)
        response = np.stack([deviation(x) for x in unit], axis=1)  # (nc, nc)
        held = np.asarray(np.linalg.lstsq(response, -deviation(u0), rcond=None)[0], dtype=float)
        return u0 + held @ unit, held

    def _bridge_wind_maps(
        self, wind_speed: float
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Added aerodynamic damping ratios (Eq. 5) and the modal wind forces (Eq. 6-7) as an
        affine map of the nodal fluctuations: F(t) = static + u(t) @ per_u + w(t) @ per_w,
        (n_modes,), (n_nodes, n_modes) twice; cached by mean wind speed (they do not depend on
        the seed).

        Eq. 6 is affine in u and w, so the map is read off :func:`bridge_modal_wind_forces`
        at zero fluctuation and at a unit fluctuation of each node in turn.
        """
        maps = self._wind_maps.get(wind_speed)
        if maps is None:
            assert self.bridge is not None
            cfg = self.config
            n = self.wind_nodes.size
            zero, eye = np.zeros((1, n)), np.eye(n)
            u = np.concatenate([zero, eye, np.zeros((n, n))])
            w = np.concatenate([zero, np.zeros((n, n)), eye])
            forces = bridge_modal_wind_forces(
                self.bridge,
                cfg.deck,
                wind_speed,
                self.wind_nodes,
                u,
                w,
                self.air_density,
                self.projection,
            )
            static = forces[0]
            added = aerodynamic_damping_ratios(self.bridge, cfg.deck, wind_speed, self.air_density)
            maps = (added, static, forces[1 : n + 1] - static, forces[n + 1 :] - static)
            for array in maps:
                array.setflags(write=False)
            if len(self._wind_maps) >= _WIND_MAPS_KEPT:
                self._wind_maps.pop(next(iter(self._wind_maps)))
            self._wind_maps[wind_speed] = maps
        return maps

    def _ensure_wind_rows(self, nt: int) -> None:
        if self.wind_u.shape[1] >= nt:
            return
        grow = nt - self.wind_u.shape[1]
        self.wind_u = np.concatenate(
            [self.wind_u, np.repeat(self.wind_u[:, -1:], grow, axis=1)], axis=1
        )
        self.bridge_force = np.concatenate(
            [self.bridge_force, np.repeat(self.bridge_force[:, -1:], grow, axis=1)], axis=1
        )

    # -- inputs -----------------------------------------------------------------------------------

    def position(
        self, members: IndexArray | None = None, t: FloatArray | None = None
    ) -> FloatArray:
        """Vehicle-centre position x (m) of ``members`` at their times ``t`` (default: now)."""
        if members is None:
            return self.x_start + self.speed * self.t
        return self.x_start + self.speed[members] * (self.t[members] if t is None else t)

    def inputs(self, members: IndexArray, t: FloatArray) -> dict[str, FloatArray]:
        """Exogenous inputs for members ``members`` at their own times ``t`` (same shape (k,)).

        Returns contact shapes ``phi`` (k, 2nc, n), ``irregularity`` and ``irregularity_rate``
        (k, 2nc), ``f_vehicle`` (k, n_vehicle), ``f_bridge`` (k, n) or None, ``wind_u`` (k,)
        and ``x`` (k,), and with ``include_convective_rate`` ``phi_rate`` (k, 2nc, n), the
        convective rate V dPhi/dx of the contact shapes. A member is free to appear several
        times (one row per time).
        """
        assert self.rough_values is not None and self.rough_slopes is not None
        sysm = self.system
        nc = self.n_contacts
        speed = self.speed[members]
        x = self.x_start + speed * t
        phi = sysm.contact_shapes(x)

        # Roughness (Eq. 11) under each magnet: gather on the member's uniform grid.
        xj = x[:, None] + self.contact_x
        nx = self.rough_values.shape[-1]
        # np.minimum / np.maximum: np.clip's Python layers cost twice as much on a few values.
        s = np.minimum(np.maximum((xj - self.rough_x0) / self.rough_dx, 0.0), nx - 1.0)
        k0 = np.minimum(s.astype(np.intp), nx - 2)
        w = s - k0
        rails = np.minimum(self.rails, self.rough_values.shape[1] - 1)
        m = members[:, None]
        vals, slopes = self.rough_values, self.rough_slopes
        irr = np.zeros((x.size, sysm.n_primary))
        irr[:, :nc] = vals[m, rails, k0] * (1.0 - w) + vals[m, rails, k0 + 1] * w
        rate = np.zeros_like(irr)
        rate[:, :nc] = speed[:, None] * (
            slopes[m, rails, k0] * (1.0 - w) + slopes[m, rails, k0 + 1] * w
        )

        # Wind tables on the wind time grid: linear in time.
        nt = self.wind_u.shape[1]
        st = np.minimum(np.maximum(t / self.wind_dt, 0.0), nt - 1.0)
        i0 = np.minimum(st.astype(np.intp), nt - 2)
        wt = st - i0
        u = self.wind_u[members, i0] * (1.0 - wt) + self.wind_u[members, i0 + 1] * wt
        aero = self.aero.forces(self.wind_speed[members] + u, speed)
        f_vehicle = aero @ self.aero_map.T
        f_bridge = None
        if self.bridge is not None:
            fb = self.bridge_force
            f_bridge = fb[members, i0] * (1.0 - wt)[:, None] + fb[members, i0 + 1] * wt[:, None]
        out = {
            "x": x,
            "phi": phi,
            "irregularity": irr,
            "irregularity_rate": rate,
            "f_vehicle": f_vehicle,
            "f_bridge": f_bridge,
            "wind_u": u,
        }
        if sysm.include_convective_rate:
            # d/dt Phi(x_j(t)) = V dPhi/dx (chain rule; coupled module docstring).
            out["phi_rate"] = speed[:, None, None] * sysm.contact_slopes(x)
        return out

    def _start_inputs(self, i: int) -> dict[str, FloatArray]:
        """:meth:`inputs` of member ``i`` at t = 0, the same values by the same operations
        (for the static solve of a reset): at the route's start the magnets stand at the same
        places at every reset, so Phi, its slopes and the roughness grid cells under them are
        kept (read-only), and t = 0 is the wind tables' first sample (weights 1 and 0)."""
        assert self.rough_values is not None and self.rough_slopes is not None
        sysm = self.system
        nc = self.n_contacts
        n_rails, nx = self.rough_values.shape[1:]
        key = (self.rough_x0, self.rough_dx, n_rails, nx)
        start = self._start
        if start is None or start[0] != key:
            x0 = np.full(1, self.x_start)
            s = np.minimum(
                np.maximum((x0[:, None] + self.contact_x - key[0]) / key[1], 0.0), nx - 1.0
            )
            k0 = np.minimum(s.astype(np.intp), nx - 2)
            w = s - k0
            rails = np.minimum(self.rails, n_rails - 1)
            cells = (rails * nx + k0)[0]  # in the member's flattened (n_rails, nx) table
            slopes = sysm.contact_slopes(x0) if sysm.include_convective_rate else x0
            parts = (sysm.contact_shapes(x0), slopes, cells, cells + 1, 1.0 - w[0], w[0], x0)
            for array in parts:
                array.setflags(write=False)
            start = self._start = (key, *parts)
        _, phi, phi_slopes, c0, c1, w0, w1, x = start
        speed = self.speed[i : i + 1]
        vals, slopes = self.rough_values[i].reshape(-1), self.rough_slopes[i].reshape(-1)
        irr = np.zeros((1, sysm.n_primary))
        irr[0, :nc] = vals[c0] * w0 + vals[c1] * w1
        rate = np.zeros_like(irr)
        rate[0, :nc] = speed * (slopes[c0] * w0 + slopes[c1] * w1)
        u = self.wind_u[i : i + 1, 0] * 1.0 + self.wind_u[i : i + 1, 1] * 0.0
        aero = self.aero.forces(self.wind_speed[i : i + 1] + u, speed)
        out = {
            "x": x,
            "phi": phi,
            "irregularity": irr,
            "irregularity_rate": rate,
            "f_vehicle": aero @ self.aero_map.T,
            "f_bridge": None,
            "wind_u": u,
        }
        if self.bridge is not None:
            fb = self.bridge_force
            out["f_bridge"] = fb[i : i + 1, 0] * 1.0 + fb[i : i + 1, 1] * 0.0
        if sysm.include_convective_rate:
            out["phi_rate"] = speed[:, None, None] * phi_slopes
        return out

    def force(
        self, inp: dict[str, FloatArray], members: IndexArray, control: FloatArray | None = None
    ) -> FloatArray:
        """F(t) of Eq. 10 for the rows of ``inp`` (members given for their constants):
        :meth:`CoupledSystem.external_force`."""
        return self.system.external_force(
            inp["phi"],
            inp["f_bridge"],
            inp["f_vehicle"],
            inp["irregularity"],
            inp["irregularity_rate"],
            control,
            members,
        )

    # -- stepping ---------------------------------------------------------------------------------

    def step(
        self, control: FloatArray | None = None, current_modulation: FloatArray | None = None
    ) -> dict[str, FloatArray]:
        """Advance every member one physics step; ``control`` (B, 2nc) in N (held);
        ``current_modulation`` (B, nc) in A, added to the magnets' current references (held;
        with the guidance pairs (B, 2 nc), the last nc each pair's differential current, added
        to its left coil's reference and taken from its right one's;
        suspension="ems" only).

        Returns the inputs at the new time (for outputs such as the gap).
        """
        members = np.arange(self.batch)
        inp = self.inputs(members, self.t + self.dt)
        self.step_with_inputs(inp, control, current_modulation)
        return inp

    def step_with_inputs(
        self,
        inp: dict[str, FloatArray],
        control: FloatArray | None = None,
        current_modulation: FloatArray | None = None,
    ) -> None:
        """Advance every member one step with inputs already evaluated at t + dt.

        Lets a caller that knows the trajectory ahead (a passive crossing) evaluate the inputs
        for many steps in one vectorised call. With the magnets, their force's departure from
        the linear element (explicit, from the end of the last step) joins ``control``, and
        their coils and controllers follow the step (:mod:`maglev_env.physics.levitation`).
        """
        members = np.arange(self.batch)
        magnets = self.magnets
        self._check_modulation(current_modulation)
        if magnets is not None:
            total = np.zeros((self.batch, self.system.n_primary))
            if control is not None:
                total += control
            total[:, : self.n_contacts] += magnets.remainder
            if self.guidance:
                total[:, self.n_contacts :] += magnets.lateral_remainder
            control = total
        elif current_modulation is not None:
            raise ValueError('current_modulation needs suspension="ems"')
        force = self.force(inp, members, control)
        self.system.step(self.state, inp["phi"], force, inp.get("phi_rate"))
        self.t = self.t + self.dt
        self.steps += 1
        if magnets is not None:
            nc, n = self.n_contacts, self.system.n_bridge
            gap, rate = self.gap_signals(inp)
            bogie_acc = self.state.a[:, n:] @ self.system.E[:nc].T
            rough_rate = inp["irregularity_rate"][:, :nc]
            if not self.guidance:
                magnets.advance(
                    gap[:, :nc], rate[:, :nc], rough_rate, bogie_acc, current_modulation
                )
                return
            # The guidance pairs' magnets in their own gaps' coordinates (levitation
            # MAGNET_ROWS): the left one at d, d', a_y, the right one at -d, -d', -a_y.
            d, d_rate = gap[:, nc:], rate[:, nc:]
            lateral_acc = self.state.a[:, n:] @ self.system.E[nc:].T
            zero = np.zeros_like(d)
            modulation = None
            if current_modulation is not None:
                # The heave part, then each pair's differential current (+ left, - right).
                delta = current_modulation[:, nc:] if current_modulation.shape[1] > nc else zero
                modulation = np.concatenate([current_modulation[:, :nc], delta, -delta], axis=1)
            magnets.advance(
                np.concatenate([gap[:, :nc], d, -d], axis=1),
                np.concatenate([rate[:, :nc], d_rate, -d_rate], axis=1),
                np.concatenate([rough_rate, zero, zero], axis=1),
                np.concatenate([bogie_acc, lateral_acc, -lateral_acc], axis=1),
                modulation,
            )

    def _check_modulation(self, current_modulation: FloatArray | None) -> None:
        """A current modulation needs the magnets, and its width is the vertical magnets'
        (nc) or, with the guidance pairs, nc more."""
        if current_modulation is None:
            return
        if self.magnets is None:
            raise ValueError('current_modulation needs suspension="ems"')
        nc = self.n_contacts
        widths = (nc, 2 * nc) if self.guidance else (nc,)
        if current_modulation.ndim != 2 or current_modulation.shape[1] not in widths:
            raise ValueError(
                f"current_modulation must be (batch, {' or '.join(map(str, widths))}), got "
                f"shape {current_modulation.shape}"
            )

    def step_many(
        self,
        control: FloatArray | None,
        n_sub: int,
        use_kernel: bool | None = None,
        current_modulation: FloatArray | None = None,
    ) -> dict[str, FloatArray]:
        """Advance every member ``n_sub`` physics steps under held ``control`` (B, 2nc) in N
        (and, with the magnets, a held ``current_modulation`` (B, nc) in A; (B, 2 nc) with the
        guidance pairs: :meth:`step`).

        Uses the compiled kernel (:mod:`maglev_env.physics._kernel`) when numba is installed (or as
        ``use_kernel`` says), else the numpy path; both give the same result to round-off.
        Returns the inputs at the final time: ``phi``, ``irregularity``, ``irregularity_rate``,
        ``wind_u``.
        """
        if use_kernel is None:
            use_kernel = self.use_kernel
        if not use_kernel:
            inp: dict[str, FloatArray] = {}
            for _ in range(n_sub):
                inp = self.step(control, current_modulation)
            inp["gap"], inp["gap_rate"] = self.gap_signals(inp)
            return inp
        if not _kernel.AVAILABLE:
            raise RuntimeError("the compiled kernel needs numba: pip install 'maglev_env[fast]'")
        self._check_modulation(current_modulation)
        packed = self._kernel_packed()
        scratch = np.empty(packed.scratch_size)
        packed.view(scratch, "control")[...] = 0.0 if control is None else control
        modulation = packed.view(scratch, "modulation")
        modulation[...] = 0.0
        if current_modulation is not None:
            nc = self.n_contacts
            modulation[:, :nc] = current_modulation[:, :nc]
            if current_modulation.shape[1] > nc:  # each pair's differential current
                modulation[:, nc : 2 * nc] = current_modulation[:, nc:]
                modulation[:, 2 * nc :] = -current_modulation[:, nc:]
        args = packed.arguments(self, scratch)
        chunks = _kernel.chunks_for(self.batch)
        if chunks > 1:
            _kernel.control_step_parallel(chunks, n_sub, *args)
        else:
            _kernel.control_step(n_sub, *args)
        names = {"phi": "out_phi", "irregularity": "out_irr", "irregularity_rate": "out_rate"}
        names.update(wind_u="out_wind", gap="out_gap", gap_rate="out_gap_rate")
        return {key: packed.view(scratch, name) for key, name in names.items()}

    @property
    def kernel_magnets(self) -> MagnetBank:
        """The magnets as the compiled step reads them: :attr:`magnets`, or a bank of none
        with the paper's linear elements."""
        return self._no_magnets if self.magnets is None else self.magnets

    def kernel_constants(self) -> dict[str, object]:
        """The engine's constants of the compiled step, by name (``_kernel.PHYSICS``)."""
        sysm = self.system
        n = sysm.n_bridge
        c = sysm.coef
        table = sysm.contact_table if n else np.zeros((2, self.n_contacts, 2, 0))
        # Phi's structural zeros (a vertical mode moves no lateral row, ...): the entries of the
        # contact and slope tables that are zero along the whole bridge, which the
        # structure-of-arrays step skips.
        moves = np.abs(table).max(axis=0, initial=0.0) > 0.0  # (nc, 2, n)
        if sysm.slope_table is not None:
            moves |= np.abs(sysm.slope_table).max(axis=0, initial=0.0) > 0.0
        moves = moves.transpose(1, 0, 2).reshape(2 * self.n_contacts, n)  # (npr, n): Phi's rows
        mode_rows, row_modes = _index_lists(moves.T), _index_lists(moves)
        return {
            "use_rate": int(sysm.include_irregularity_rate),
            "mode_rows": mode_rows,
            "mode_nrows": moves.sum(axis=0),
            "row_modes": row_modes,
            "row_nmodes": moves.sum(axis=1),
            "e_nz": nonzero_lists(sysm.E != 0.0, sysm.n_vehicle),
            "et_nz": nonzero_lists(sysm.E.T != 0.0, sysm.n_primary),
            "use_conv": int(sysm.slope_table is not None),
            "rails": self.rails,
            "coef": [c.a0, c.a1, c.a2, c.a3, c.a4, c.a5, c.a6, c.a7],
            "dt": self.dt,
            "x_start": self.x_start,
            "contact_x": self.contact_x,
            "table": table,
            "grid_scale": sysm.grid_scale if n else 0.0,
            # dPhi/dx, read only with use_conv (zeros of the table's shape otherwise).
            "slope_table": sysm.slope_table
            if sysm.slope_table is not None
            else np.zeros_like(table),
            "wind_dt": self.wind_dt,
            "yaw_deg": self.aero.yaw_deg,
            "yaw_coeff": self.aero.coeff,
            "half_rho": self.aero.half_rho,
            "aero_map": self.aero_map,
            "e_map": sysm.E,
            "ems_sub": self.config.ems.coil_substeps,
            "ems": self._ems_constants(),
            "ems_guidance": self._guidance_constants(),
        }

    def _ems_constants(self) -> list[float]:
        """The magnets' constants of the compiled step (``_stages.EMS_CONSTANTS``)."""
        bank, magnet = self.kernel_magnets, self.config.ems.magnet
        return [
            magnet.force_constant_n_m2_a2,
            magnet.resistance_ohm,
            bank.loop_gain_v_a,
            magnet.voltage_limit_v,
            magnet.current_limit_a,
            magnet.nominal_gap_m,
            self.config.ems.force_gap_floor_m,
        ]

    def _guidance_constants(self) -> list[float]:
        """The guidance magnets' constants of the compiled step (``_stages.EMS_CONSTANTS``),
        read only with their columns in the magnets' table."""
        bank, magnet = self.kernel_magnets, self.config.ems.guidance.magnet
        return [
            magnet.force_constant_n_m2_a2,
            magnet.resistance_ohm,
            bank.guidance_loop_gain_v_a,
            magnet.voltage_limit_v,
            magnet.current_limit_a,
            magnet.nominal_gap_m,
            self.config.ems.force_gap_floor_m,
        ]

    def _kernel_packed(self) -> Packed:
        """The PHYSICS arguments of this engine's compiled steps (packed on first use: the
        constants are fixed at construction)."""
        if self._packed is None:
            self._packed = _kernel.PHYSICS.pack(self, self.kernel_constants())
        return self._packed

    def run_recorded(self, n_steps: int) -> dict[str, FloatArray]:
        """Passive steps of a one-member engine with the compiled kernel, recording each step.

        Returns ``u``, ``v``, ``a`` (n_steps, n_dof), ``gap``, ``irregularity`` (n_steps, 2nc),
        ``wind_u`` (n_steps,) and ``current`` (n_steps, nc; nc = 0 without the magnets: the
        vertical magnets') after steps 1 .. n_steps.
        """
        if self.batch != 1:
            raise ValueError("run_recorded needs a one-member engine")
        packed = _kernel.RECORDED.pack(self, self.kernel_constants(), {"n_rec": n_steps})
        scratch = np.zeros(packed.scratch_size)  # zero control forces
        rec = packed.outputs()
        _kernel.run_recorded(n_steps, *packed.arguments(self, scratch), *rec.values())
        names = {"u": "rec_u", "v": "rec_v", "a": "rec_a", "gap": "rec_gap"}
        names.update(irregularity="rec_irr", wind_u="rec_wind", current="rec_current")
        out = {key: rec[name] for key, name in names.items()}
        out["current"] = out["current"][:, : self.kernel_magnets.n_magnets]
        return out

    def gap_signals(
        self, inp: dict[str, FloatArray], members: IndexArray | None = None
    ) -> tuple[FloatArray, FloatArray]:
        """Gap deviation and gap rate per primary element (rows of ``inp``; default all
        members): guideway motion + irregularity - magnet motion, (k, 2nc) in m and m/s.

        Vertical rows: gap minus nominal gap; lateral rows: guideway minus magnet lateral
        displacement (the lateral irregularity is zero). With ``phi_rate`` in ``inp`` the
        guideway velocity includes the convective rate Phi_t q (coupled module docstring).
        """
        st = self.state
        u = st.u if members is None else st.u[members]
        v = st.v if members is None else st.v[members]
        rel = self.system.relative(u, inp["phi"])
        rel_v = self.system.relative(v, inp["phi"])
        if "phi_rate" in inp:
            rel_v -= (inp["phi_rate"] @ u[:, : self.system.n_bridge, None])[..., 0]
        return inp["irregularity"] - rel, inp["irregularity_rate"] - rel_v

    def static_wind_q(self) -> FloatArray:
        """Bridge modal static deflection under the mean wind alone (B, n)."""
        if self.bridge is None:
            return np.zeros((self.batch, 0))
        return self.bridge_force_static / self.bridge.omega**2

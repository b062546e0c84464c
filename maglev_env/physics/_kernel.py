"""Compiled physics steps (numba) for :class:`~maglev_env.physics.engine.CrossingEngine` and
:class:`~maglev_env.task.SuspensionTask`.

The same arithmetic as the numpy path (``CrossingEngine.inputs``, ``CrossingEngine.force`` and
``CoupledSystem.step``: Eq. 10 by Newmark average acceleration with the Schur / Woodbury solve),
written as loops over members and substeps so that a whole control step of a batch is one call
without Python overhead per operation. numba is optional (the ``fast`` extra); without it the
engine uses the numpy path, which the tests compare this one against.

Two forms of the physics step: :func:`_advance_range`, a scalar loop per member, and
:func:`_advance_soa`, the same arithmetic in the same order with the members of a block as the
innermost loop of every operation (a structure of arrays the compiler vectorises across
members). Batches of SOA_MIN_MEMBERS or more take the second where it applies (fewer bridge
modes than primary elements); the results are the same to the bit, which the tests check.

Arguments: every entry point takes a few leading ones (counts, the task's actions), then
``*pk``, the packed arguments of one of the layouts declared below (PHYSICS, RECORDED, TASK;
the machinery in ``_layout``). The steps are written in stages named after their numpy
counterparts (``_stages``: the scalar step, ``_stages_soa``: the structure of arrays), which
both advances here call in the order of the numpy step, on the views :func:`physics_views`
hands out.
"""

from __future__ import annotations

import math
import os

import numpy as np

from ._jit import AVAILABLE, njit, numba, prange
from ._layout import (  # noqa: F401 - the layout's names, read through this module too
    ARG,
    B1,
    CONSTS,
    F8,
    I8,
    INTS,
    MEMBERS,
    OUT,
    SCRATCH,
    Field,
    Layout,
    Packed,
    unpack,
)
from .coupled import NONZERO_GROUPS

# -- threads --------------------------------------------------------------------------------------
#
# The compiled step runs on one thread unless asked for more (set_num_threads, or the
# MAGLEV_ENV_THREADS environment variable read at import). Until then no parallel function is
# called or loaded, so numba never starts its thread pool: with its OpenMP layer the pool's
# idle threads spin, and two trainings side by side on two cores ran 9 to 17 times slower
# (docs/performance.md, "Threads").

THREADS_VARIABLE = "MAGLEV_ENV_THREADS"


def _checked_threads(n: object, name: str) -> int:
    if isinstance(n, str):
        try:
            n = int(n.strip())
        except ValueError:
            raise ValueError(f"{name} must be an integer >= 1, got {n!r}") from None
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"{name} must be an integer >= 1, got {n!r}")
    return int(n)


_threads = _checked_threads(os.environ.get(THREADS_VARIABLE, "1"), THREADS_VARIABLE)


def set_num_threads(n: int) -> int:
    """Step batches of PARALLEL_MIN_BATCH members or more on ``n`` threads (1: serial, the
    default); returns the count in effect, which numba's pool size (``NUMBA_NUM_THREADS``, all
    cores by default) bounds, and which is 1 without numba. The results are the same to the
    bit whatever the count. Only a count above 1 starts numba's thread pool."""
    global _threads
    n = _checked_threads(n, "threads")
    if n > 1 and AVAILABLE:
        n = min(n, int(getattr(numba.config, "NUMBA_NUM_THREADS", 1)))  # the pool size
        numba.set_num_threads(n)  # numba's count is per calling thread: set where it runs
    _threads = n if AVAILABLE else 1
    return _threads


def get_num_threads() -> int:
    """Threads the compiled step uses for a large batch (see :func:`set_num_threads`)."""
    return _threads if AVAILABLE else 1


# Batches at least this large run on the threads asked for (control_step_parallel). Smaller ones
# stay serial: their parallel regions are short (8 members: ~60 us), and on a busy machine (two
# trainings on two cores) a region waits for a descheduled thread, which made such steps an
# order of magnitude slower.
PARALLEL_MIN_BATCH = 64


def chunks_for(batch: int) -> int:
    """How many chunks a batch is stepped in: 1 (serial) below PARALLEL_MIN_BATCH members or
    with one thread, else one per thread. numba hands each thread an equal share of the
    chunks (no balancing), and larger chunks run wider blocks of the structure-of-arrays step:
    at 256 members on two threads, 2 / 4 / 8 chunks took 2.21 / 2.41 / 2.65 us per member and
    control step, at 64 members 2.66 / 3.74 / 5.19 (one thread: 4.2 and 4.0)."""
    if batch < PARALLEL_MIN_BATCH or _threads < 2:
        return 1
    return min(batch, _threads)


PHYSICS = Layout(
    "physics",
    (
        # Constants of the engine (CrossingEngine.kernel_constants).
        Field("use_rate", INTS, (), I8),  # 1: the EMS damps the irregularity rate too
        Field("use_conv", INTS, (), I8),  # 1: and the convective rail rate (coupled module)
        Field("rails", INTS, ("nc",), I8),  # rail under each magnet: 0 left, 1 right
        # Where Phi is not zero by construction (engine.kernel_constants): the primary elements
        # each mode moves, ascending, and how many; the modes that move each element.
        Field("mode_rows", INTS, ("n", "npr"), I8),
        Field("mode_nrows", INTS, ("n",), I8),
        Field("row_modes", INTS, ("npr", "n"), I8),
        Field("row_nmodes", INTS, ("npr",), I8),
        # E's non-zero entries, by rows of E and of E^T (coupled.nonzero_lists: count, columns).
        Field("e_nz", INTS, ("npr", "nv1"), I8),
        Field("et_nz", INTS, ("nv", "npr1"), I8),
        Field("coef", CONSTS, (8,)),  # Newmark a0 .. a7
        Field("dt", CONSTS),
        Field("x_start", CONSTS),  # vehicle-centre position at t = 0 (m)
        Field("contact_x", CONSTS, ("nc",)),
        Field("table", CONSTS, ("n_grid", "nc", 2, "n")),  # contact shapes on the bridge grid
        Field("grid_scale", CONSTS),  # table rows per metre
        Field("slope_table", CONSTS, ("n_grid", "nc", 2, "n")),  # dPhi/dx (use_conv), 1/m
        Field("wind_dt", CONSTS),
        Field("yaw_deg", CONSTS, ("ny",)),
        Field("yaw_coeff", CONSTS, ("ny", 4)),
        Field("half_rho", CONSTS),
        Field("aero_map", CONSTS, ("nv", 4)),
        Field("e_map", CONSTS, ("npr", "nv")),  # E of Eq. 10
        # Per-member constants of the CoupledSystem (Schur / Woodbury factors).
        Field("kp", MEMBERS, ("npr", "b"), source="system.soa.kp"),
        Field("cp", MEMBERS, ("npr", "b"), source="system.soa.cp"),
        Field("cr", MEMBERS, ("npr", "b"), source="system.soa.cr"),
        Field("static_load", MEMBERS, ("npr", "b"), source="system.soa.static_load"),
        Field("lam", MEMBERS, ("n", "b"), source="system.soa.lam"),
        Field("damp_g", MEMBERS, ("n", "b"), source="system.soa.damp_g"),
        Field("mass_v", MEMBERS, ("nv", "nv", "b"), source="system.soa.mass_v"),
        Field("damp_v", MEMBERS, ("nv", "nv", "b"), source="system.soa.damp_v"),
        Field("a_vv_inv", MEMBERS, ("nv", "nv", "b"), source="system.soa.a_vv_inv"),
        Field("p", MEMBERS, ("npr", "nv", "b"), source="system.soa.p"),
        Field("pt", MEMBERS, ("nv", "npr", "b"), source="system.soa.pt"),
        Field("wm", MEMBERS, ("npr", "npr", "b"), source="system.soa.wm"),
        # Held control forces (N) in; the inputs at the final time and the gap signals out.
        Field("control", SCRATCH, ("b", "npr")),
        Field("out_phi", SCRATCH, ("b", "npr", "n")),
        Field("out_irr", SCRATCH, ("b", "npr")),
        Field("out_rate", SCRATCH, ("b", "npr")),
        Field("out_wind", SCRATCH, ("b",)),
        Field("out_gap", SCRATCH, ("b", "npr")),
        Field("out_gap_rate", SCRATCH, ("b", "npr")),
        # The engine's fields and state, read at each call.
        Field("rough_x0", ARG, source="rough_x0"),
        Field("rough_dx", ARG, source="rough_dx"),
        Field("rough_vals", ARG, ("b", "n_rails", "nx"), source="rough_values"),
        Field("rough_slopes", ARG, ("b", "n_rails", "nx"), source="rough_slopes"),
        Field("wind_u", ARG, ("b", "nt"), source="wind_u"),
        Field("bridge_force", ARG, ("b", "nt", "n"), source="bridge_force"),
        Field("t", ARG, ("b",), source="t"),
        Field("steps", ARG, ("b",), I8, source="steps"),
        Field("speed", ARG, ("b",), source="speed"),
        Field("wind_speed", ARG, ("b",), source="wind_speed"),
        Field("u", ARG, ("b", "nd"), source="state.u"),
        Field("v", ARG, ("b", "nd"), source="state.v"),
        Field("a", ARG, ("b", "nd"), source="state.a"),
        # Where the per-member matrices can be non-zero (CoupledSystem.member_nonzero; it grows
        # when a member gets new values, hence read at each call).
        Field("member_nz", ARG, ("n_nz", "nz_w", "nz_w1"), I8, source="system.member_nonzero"),
    ),
)
N_PHYSICS = PHYSICS.length  # pk[:N_PHYSICS] is the PHYSICS part of an extension's pk

# A passive crossing recorded step by step (CrossingEngine.run_recorded).
RECORDED = PHYSICS.extend(
    "recorded",
    (
        Field("rec_u", OUT, ("n_rec", "nd")),
        Field("rec_v", OUT, ("n_rec", "nd")),
        Field("rec_a", OUT, ("n_rec", "nd")),
        Field("rec_gap", OUT, ("n_rec", "npr")),
        Field("rec_irr", OUT, ("n_rec", "npr")),
        Field("rec_wind", OUT, ("n_rec",)),
    ),
)

# A whole SuspensionTask.step (SuspensionTask._packed_constants); sources on the task.
TASK = PHYSICS.extend(
    "task",
    (
        Field("axes", INTS, (2,), I8),  # cabin HEAVE and SWAY DOFs
        Field("plan", INTS, ("n_obs",), I8),  # observation channel -> source column
        Field("force_limit", CONSTS),  # N per unit action
        Field("control_dt", CONSTS),
        Field("wk_sos", CONSTS, ("ns_wk", 6)),
        Field("wd_sos", CONSTS, ("ns_wd", 6)),
        Field("inv_limits", CONSTS, ("n_gap",)),  # 1 / safe band of each gap checked
        # w_comfort, w_gap, w_effort, comfort_ref^2, termination cost, lateral comfort factor
        Field("weights", CONSTS, (6,)),
        Field("geometry", CONSTS, (4,)),  # x_start, x_end, bridge length, on_bridge
        Field("bridge_scale", CONSTS, ("n",)),
        Field("low", CONSTS, ("n_obs",)),
        Field("high", CONSTS, ("n_obs",)),
        Field("scale", CONSTS, ("n_obs",)),
        Field("v_start", SCRATCH, ("b", "nv")),  # vehicle velocities before the step
        Field("speed_kmh", ARG, ("b",), source="engine.speed_kmh"),
        Field("wk_state", ARG, ("ns_wk", 2, "b"), source="wk.state"),
        Field("wd_state", ARG, ("ns_wd", 2, "b"), source="wd.state"),
        Field("control_steps", ARG, ("b",), I8, source="control_steps"),
        Field("max_control_steps", ARG, ("b",), I8, source="max_control_steps"),
        Field("history", ARG, ("b", "n_hist", "n_obs"), source="history"),
        Field("gap_max", ARG, ("b",), source="last_gap_max"),
        Field("action_out", OUT, ("b", "na")),  # the clipped actions
        Field("obs", OUT, ("b", "n_flat")),  # the history, flattened
        Field("terms", OUT, ("b", 4)),  # reward terms, in REWARD_NAMES order
        Field("terminated", OUT, ("b",), B1),
        Field("truncated", OUT, ("b",), B1),
    ),
    owner="engine.",
)


# -- the physics step ---------------------------------------------------------------------------


@njit(cache=True)
def _solve_small(m: np.ndarray, x: np.ndarray) -> np.ndarray:  # pragma: no cover - compiled
    """Solve m y = x for a small dense matrix by Gaussian elimination with partial pivoting,
    in place: m is overwritten by its factor and x by the solution y (returned). In place, not
    on copies: two allocations per substep were a tenth of a control step's cost."""
    n = m.shape[0]
    for k in range(n):
        p = k
        big = abs(m[k, k])
        for i in range(k + 1, n):
            if abs(m[i, k]) > big:
                big = abs(m[i, k])
                p = i
        if p != k:
            for j in range(n):
                m[k, j], m[p, j] = m[p, j], m[k, j]
            x[k], x[p] = x[p], x[k]
        piv = m[k, k]
        for i in range(k + 1, n):
            f = m[i, k] / piv
            if f != 0.0:
                for j in range(k, n):
                    m[i, j] -= f * m[k, j]
                x[i] -= f * x[k]
    for k in range(n - 1, -1, -1):
        s = x[k]
        for j in range(k + 1, n):
            s -= m[k, j] * x[j]
        x[k] = s / m[k, k]
    return x


@njit(cache=True)
def _advance_range(b_lo, b_hi, n_sub, pk):  # pragma: no cover - compiled
    """Advance members ``b_lo .. b_hi - 1`` ``n_sub`` physics steps under the held ``control``.

    ``pk``: PHYSICS arguments. State ``u, v, a``, clocks ``t`` and counters ``steps`` are
    updated in place; ``out_*`` receive the inputs at the final time (contact shapes,
    irregularity, its rate, wind at the vehicle) and the gap deviation and gap rate per primary
    element (guideway + irregularity minus magnet, as ``CrossingEngine.gap_signals``).
    """
    a0, a1, a2, a3, a4, a5, a6, a7 = unpack(pk, "coef")
    dt, x_start, use_rate = unpack(pk, "dt"), unpack(pk, "x_start"), unpack(pk, "use_rate") != 0
    use_conv, slope = unpack(pk, "use_conv") != 0, unpack(pk, "slope_table")
    contact_x, rails = unpack(pk, "contact_x"), unpack(pk, "rails")
    table, grid_scale = unpack(pk, "table"), unpack(pk, "grid_scale")
    rough_vals, rough_slopes = unpack(pk, "rough_vals"), unpack(pk, "rough_slopes")
    rough_x0, rough_dx = unpack(pk, "rough_x0"), unpack(pk, "rough_dx")
    wind_u, wind_dt = unpack(pk, "wind_u"), unpack(pk, "wind_dt")
    bridge_force = unpack(pk, "bridge_force")
    yaw_deg, yaw_coeff = unpack(pk, "yaw_deg"), unpack(pk, "yaw_coeff")
    half_rho, aero_map, e_map = unpack(pk, "half_rho"), unpack(pk, "aero_map"), unpack(pk, "e_map")
    kp, cp, cr = unpack(pk, "kp"), unpack(pk, "cp"), unpack(pk, "cr")
    static_load, lam, damp_g = unpack(pk, "static_load"), unpack(pk, "lam"), unpack(pk, "damp_g")
    mass_v, damp_v, a_vv_inv = unpack(pk, "mass_v"), unpack(pk, "damp_v"), unpack(pk, "a_vv_inv")
    p, pt, wm = unpack(pk, "p"), unpack(pk, "pt"), unpack(pk, "wm")
    t, steps = unpack(pk, "t"), unpack(pk, "steps")
    speed, wind_speed = unpack(pk, "speed"), unpack(pk, "wind_speed")
    u, v, a, control = unpack(pk, "u"), unpack(pk, "v"), unpack(pk, "a"), unpack(pk, "control")
    out_phi, out_irr, out_rate = (
        unpack(pk, "out_phi"),
        unpack(pk, "out_irr"),
        unpack(pk, "out_rate"),
    )
    out_wind, out_gap = unpack(pk, "out_wind"), unpack(pk, "out_gap")
    out_gap_rate = unpack(pk, "out_gap_rate")
    e_nz, et_nz, member_nz = unpack(pk, "e_nz"), unpack(pk, "et_nz"), unpack(pk, "member_nz")
    md_nz, inv_nz = member_nz[NZ_MASS_DAMP], member_nz[NZ_A_VV_INV]
    p_nz, pt_nz = member_nz[NZ_P], member_nz[NZ_PT]
    n_dof = u.shape[1]
    npr = kp.shape[0]
    nc = npr // 2
    nv = mass_v.shape[1]
    n = n_dof - nv
    n_grid = table.shape[0] if n > 0 else 0
    n_rails = rough_vals.shape[1]
    nx = rough_vals.shape[2]
    nt = wind_u.shape[1]
    ny = yaw_deg.shape[0]
    phi = np.zeros((npr, n))
    irr, rate, sv, gy = np.zeros(npr), np.zeros(npr), np.zeros(npr), np.zeros(npr)
    f, y, z, u_new = np.zeros(n_dof), np.zeros(n_dof), np.zeros(n_dof), np.zeros(n_dof)
    fa, rhs_v, rhs_g, yl = np.zeros(4), np.zeros(nv), np.zeros(n), np.zeros(n)
    phi_l, wphi, s_mat = np.zeros((npr, n)), np.zeros((npr, n)), np.zeros((n, n))
    q, cap = np.zeros((npr, npr)), np.zeros((npr, npr))
    rhs_s, tmp, phix = np.zeros(npr), np.zeros(npr), np.zeros(npr)
    # Convective rail rate Phi_t = V dPhi/dx and Psi = Phi + diag(c_p / D) Phi_t of the Schur /
    # Woodbury solve (coupled module docstring); without it Psi is Phi itself.
    phr, psi_buf, psi_l_buf = np.zeros((npr, n)), np.zeros((npr, n)), np.zeros((npr, n))
    psi, psi_l = (psi_buf, psi_l_buf) if use_conv else (phi, phi_l)
    for b in range(b_lo, b_hi):
        for _ in range(n_sub):
            tn = t[b] + dt
            x = x_start + speed[b] * tn
            # Contact shapes Phi (vertical rows, then lateral) from the per-magnet table.
            for j in range(nc):
                if n > 0:
                    s = (x + contact_x[j]) * grid_scale
                    if s >= 0.0 and s <= n_grid - 1:
                        i0 = min(int(s), n_grid - 2)
                        w = s - i0
                        for r in range(2):
                            for i in range(n):
                                phi[r * nc + j, i] = (
                                    table[i0, j, r, i] * (1.0 - w) + table[i0 + 1, j, r, i] * w
                                )
                                if use_conv:
                                    phr[r * nc + j, i] = speed[b] * (
                                        slope[i0, j, r, i] * (1.0 - w) + slope[i0 + 1, j, r, i] * w
                                    )
                    else:
                        for r in range(2):
                            for i in range(n):
                                phi[r * nc + j, i] = phr[r * nc + j, i] = 0.0
                # Roughness (Eq. 11) under magnet j on the member's grid.
                s = (x + contact_x[j] - rough_x0) / rough_dx
                s = min(max(s, 0.0), nx - 1.0)
                k0 = min(int(s), nx - 2)
                w = s - k0
                rail = min(rails[j], n_rails - 1)
                irr[j] = rough_vals[b, rail, k0] * (1.0 - w) + rough_vals[b, rail, k0 + 1] * w
                rate[j] = speed[b] * (
                    rough_slopes[b, rail, k0] * (1.0 - w) + rough_slopes[b, rail, k0 + 1] * w
                )
            # Wind tables, linear in time; quasi-steady cabin loads (Eq. 8-9).
            st = min(max(tn / wind_dt, 0.0), nt - 1.0)
            i0 = min(int(st), nt - 2)
            wt = st - i0
            uw = wind_u[b, i0] * (1.0 - wt) + wind_u[b, i0 + 1] * wt
            cw = wind_speed[b] + uw
            vr2 = cw * cw + speed[b] * speed[b]
            yaw = math.degrees(math.atan2(abs(cw), speed[b]))
            iy = 0
            while iy < ny - 2 and yaw_deg[iy + 1] <= yaw:
                iy += 1
            wy = (yaw - yaw_deg[iy]) / (yaw_deg[iy + 1] - yaw_deg[iy])
            sign = -1.0 if cw < 0.0 else 1.0
            for c in range(4):
                cc = yaw_coeff[iy, c] * (1.0 - wy) + yaw_coeff[iy + 1, c] * wy
                fa[c] = half_rho * vr2 * cc * (1.0 if c == 1 else sign)
            # Loads on the primary elements and F(t) (Eq. 10, B.1). The sums over E and the
            # member matrices here and below skip their entries that are zero by construction
            # (e_nz, member_nz): those terms add nothing (the same sums to the bit, but for
            # the sign of an exact zero). Phi's zeros stay in: skipping them by index list
            # measured slower in this scalar loop.
            for k in range(npr):
                sv[k] = kp[k, b] * irr[k] + control[b, k]
                if use_rate:
                    sv[k] += cr[k, b] * rate[k]
            for i in range(n):
                acc = bridge_force[b, i0, i] * (1.0 - wt) + bridge_force[b, i0 + 1, i] * wt
                for k in range(npr):
                    acc -= phi[k, i] * (sv[k] + static_load[k, b])
                f[i] = acc
            for m in range(nv):
                acc = 0.0
                for ix in range(et_nz[m, 0]):
                    k = et_nz[m, 1 + ix]
                    acc += sv[k] * e_map[k, m]
                for c in range(4):
                    acc += aero_map[m, c] * fa[c]
                f[n + m] = acc
            # Newmark step (CoupledSystem.step).
            if use_conv:
                for k in range(npr):
                    ratio = cp[k, b] / (kp[k, b] + a1 * cp[k, b])
                    for i in range(n):
                        psi[k, i] = phi[k, i] + ratio * phr[k, i]
            for i in range(n_dof):
                y[i] = a1 * u[b, i] + a4 * v[b, i] + a5 * a[b, i]
                z[i] = a0 * u[b, i] + a2 * v[b, i] + a3 * a[b, i]
            for k in range(npr):
                acc = 0.0
                for ix in range(e_nz[k, 0]):
                    m = e_nz[k, 1 + ix]
                    acc += e_map[k, m] * y[n + m]
                for i in range(n):
                    acc -= phi[k, i] * y[i]
                gy[k] = cp[k, b] * acc
            for m in range(nv):
                acc = f[n + m]
                for ix in range(md_nz[m, 0]):
                    mm = md_nz[m, 1 + ix]
                    acc += mass_v[m, mm, b] * z[n + mm] + damp_v[m, mm, b] * y[n + mm]
                for ix in range(et_nz[m, 0]):
                    k = et_nz[m, 1 + ix]
                    acc += gy[k] * e_map[k, m]
                rhs_v[m] = acc
            if n > 0:
                for k in range(npr):
                    acc = 0.0
                    for ix in range(p_nz[k, 0]):
                        m = p_nz[k, 1 + ix]
                        acc += p[k, m, b] * rhs_v[m]
                    tmp[k] = acc - gy[k]
                for i in range(n):
                    acc = f[i] + z[i] + damp_g[i, b] * y[i]
                    for k in range(npr):
                        acc += phi[k, i] * tmp[k]
                    rhs_g[i] = acc
                    yl[i] = acc / lam[i, b]
            if n > 0 and n < npr:
                # Fewer modes than primary elements: the n x n matrix diag(lam) + Phi^T W Phi
                # that the Woodbury form inverts through npr x npr is cheaper to solve directly.
                for k in range(npr):
                    for j in range(n):
                        acc = 0.0
                        for kk in range(npr):
                            acc += wm[k, kk, b] * psi[kk, j]
                        wphi[k, j] = acc
                for i in range(n):
                    for j in range(n):
                        acc = lam[i, b] if i == j else 0.0
                        for k in range(npr):
                            acc += phi[k, i] * wphi[k, j]
                        s_mat[i, j] = acc
                sol_g = _solve_small(s_mat, rhs_g)
                for i in range(n):
                    u_new[i] = sol_g[i]
            elif n > 0:
                for k in range(npr):
                    for i in range(n):
                        phi_l[k, i] = phi[k, i] / lam[i, b]
                        if use_conv:  # else psi_l is phi_l
                            psi_l[k, i] = psi[k, i] / lam[i, b]
                for k in range(npr):
                    for kk in range(npr):
                        acc = 0.0
                        for i in range(n):
                            acc += psi_l[k, i] * phi[kk, i]
                        q[k, kk] = acc
                for k in range(npr):
                    acc = 0.0
                    for i in range(n):
                        acc += psi[k, i] * yl[i]
                    rhs_s[k] = acc
                    for kk in range(npr):
                        acc2 = 1.0 if k == kk else 0.0
                        for r in range(npr):
                            acc2 += q[k, r] * wm[r, kk, b]
                        cap[k, kk] = acc2
                sol = _solve_small(cap, rhs_s)
                for k in range(npr):
                    acc = 0.0
                    for kk in range(npr):
                        acc += wm[k, kk, b] * sol[kk]
                    tmp[k] = acc
                for i in range(n):
                    acc = yl[i]
                    for k in range(npr):
                        acc -= phi_l[k, i] * tmp[k]
                    u_new[i] = acc
            if n > 0:  # Phi x of the new bridge coordinates, for the vehicle block
                for k in range(npr):
                    acc = 0.0
                    for i in range(n):
                        acc += psi[k, i] * u_new[i]
                    phix[k] = acc
            for m in range(nv):
                acc = 0.0
                for ix in range(inv_nz[m, 0]):
                    mm = inv_nz[m, 1 + ix]
                    acc += a_vv_inv[m, mm, b] * rhs_v[mm]
                if n > 0:
                    for ix in range(pt_nz[m, 0]):
                        k = pt_nz[m, 1 + ix]
                        acc += pt[m, k, b] * phix[k]
                u_new[n + m] = acc
            for i in range(n_dof):
                a_new = a0 * (u_new[i] - u[b, i]) - a2 * v[b, i] - a3 * a[b, i]
                v[b, i] += a6 * a[b, i] + a7 * a_new
                a[b, i] = a_new
                u[b, i] = u_new[i]
            t[b] = tn
            steps[b] += 1
        for k in range(npr):
            for i in range(n):
                out_phi[b, k, i] = phi[k, i]
            out_irr[b, k] = irr[k]
            out_rate[b, k] = rate[k]
        out_wind[b] = uw
        for k in range(npr):
            rel = 0.0
            rel_v = 0.0
            for m in range(nv):
                rel += e_map[k, m] * u[b, n + m]
                rel_v += e_map[k, m] * v[b, n + m]
            for i in range(n):
                rel -= phi[k, i] * u[b, i]
                rel_v -= phi[k, i] * v[b, i] + phr[k, i] * u[b, i]
            out_gap[b, k] = irr[k] - rel
            out_gap_rate[b, k] = rate[k] - rel_v


# Rows of member_nz (coupled.NONZERO_GROUPS, checked at import): the index lists of the
# per-member matrices the structure-of-arrays step sums over.
NZ_MASS_DAMP, NZ_A_VV_INV, NZ_P, NZ_PT, NZ_WM = range(5)
assert NONZERO_GROUPS == (("mass_v", "damp_v"), ("a_vv_inv",), ("p",), ("pt",), ("wm",))

# Ranges of at least this many members take the structure-of-arrays step: each of its lane
# loops carries a fixed cost (numba marks no array as free of aliases, so LLVM checks their
# overlap at run time), which smaller blocks do not repay (measured: 0.3 x the scalar loop at 2
# members, 0.7 x at 8, even at 16, 1.5 x at 256).
SOA_MIN_MEMBERS = 16

# Members per block of the structure-of-arrays step: wide enough for the lane loops to repay
# their fixed cost, small enough for the block's scratch and member constants to stay in the
# L2 cache over the substeps (256 members, us per member and substep in one process: 0.96 at
# 32, 0.81 at 64, 0.89 at 128, 1.06 at 256).
SOA_BLOCK = 64


@njit(cache=True)
def _soa_applies(n, npr, n_sub):  # pragma: no cover - compiled
    """Whether :func:`_advance_soa` steps this system: fewer bridge modes than primary
    elements (the n x n solve; the Woodbury branch stays scalar) and at least one substep."""
    return n < npr and n_sub > 0


# Sums over rows of (rows, SOA_BLOCK) arrays into a (SOA_BLOCK,) accumulator, for all lanes at
# once. Four rows per pass (fewer loads and stores of the accumulator), added one after the
# other as the scalar loop adds them, so the result is the scalar loop's to the bit.


@njit(cache=True, error_model="numpy")
def _acc_dot_rows(acc, x, y, rows, n_rows, sign):  # pragma: no cover - compiled
    """acc += sign * sum_r x[r] * y[r] over the rows ``rows[:n_rows]`` only (ascending, row by
    row in order; sign is +1.0 or -1.0): the others hold structural zeros, whose terms add
    nothing (the sum is the full one's to the bit, but for the sign of an exact zero)."""
    q = 0
    if sign > 0.0:
        while q + 4 <= n_rows:
            r0, r1, r2, r3 = rows[q], rows[q + 1], rows[q + 2], rows[q + 3]
            for lane in range(acc.shape[0]):
                acc[lane] = (
                    ((acc[lane] + x[r0, lane] * y[r0, lane]) + x[r1, lane] * y[r1, lane])
                    + x[r2, lane] * y[r2, lane]
                ) + x[r3, lane] * y[r3, lane]
            q += 4
        while q < n_rows:
            r0 = rows[q]
            for lane in range(acc.shape[0]):
                acc[lane] += x[r0, lane] * y[r0, lane]
            q += 1
    else:
        while q + 4 <= n_rows:
            r0, r1, r2, r3 = rows[q], rows[q + 1], rows[q + 2], rows[q + 3]
            for lane in range(acc.shape[0]):
                acc[lane] = (
                    ((acc[lane] - x[r0, lane] * y[r0, lane]) - x[r1, lane] * y[r1, lane])
                    - x[r2, lane] * y[r2, lane]
                ) - x[r3, lane] * y[r3, lane]
            q += 4
        while q < n_rows:
            r0 = rows[q]
            for lane in range(acc.shape[0]):
                acc[lane] -= x[r0, lane] * y[r0, lane]
            q += 1


@njit(cache=True, error_model="numpy")
def _acc_scaled(acc, x, coef, first):  # pragma: no cover - compiled
    """acc += sum_r x[r] * coef[r] over rows ``first ..`` of x (coef: one number per row)."""
    n_rows = x.shape[0]
    r = first
    while r + 4 <= n_rows:
        c0, c1, c2, c3 = (
            coef[r - first],
            coef[r + 1 - first],
            coef[r + 2 - first],
            coef[r + 3 - first],
        )
        for lane in range(acc.shape[0]):
            acc[lane] = (
                ((acc[lane] + x[r, lane] * c0) + x[r + 1, lane] * c1) + x[r + 2, lane] * c2
            ) + x[r + 3, lane] * c3
        r += 4
    while r < n_rows:
        c0 = coef[r - first]
        for lane in range(acc.shape[0]):
            acc[lane] += x[r, lane] * c0
        r += 1


@njit(cache=True, error_model="numpy")
def _acc_dot2_rows(acc, x1, y1, x2, y2, nz):  # pragma: no cover - compiled
    """acc += sum_r (x1[r] y1[r] + x2[r] y2[r]) over the rows ``nz[1 : 1 + nz[0]]`` only (a
    nonzero_lists row, in order): the others hold zeros of both x1 and x2, whose terms add
    nothing (the sum is the full one's to the bit, but for the sign of an exact zero)."""
    n_rows = nz[0]
    q = 1
    while q + 2 <= n_rows + 1:
        r0, r1 = nz[q], nz[q + 1]
        for lane in range(acc.shape[0]):
            acc[lane] = (
                acc[lane] + (x1[r0, lane] * y1[r0, lane] + x2[r0, lane] * y2[r0, lane])
            ) + (x1[r1, lane] * y1[r1, lane] + x2[r1, lane] * y2[r1, lane])
        q += 2
    while q < n_rows + 1:
        r0 = nz[q]
        for lane in range(acc.shape[0]):
            acc[lane] += x1[r0, lane] * y1[r0, lane] + x2[r0, lane] * y2[r0, lane]
        q += 1


@njit(cache=True, error_model="numpy")
def _acc_scaled_rows(acc, x, coef, nz, first):  # pragma: no cover - compiled
    """:func:`_acc_scaled` over the entries ``nz[1 : 1 + nz[0]]`` of ``coef`` only (a
    nonzero_lists row; the others are zero): acc += sum x[first + r] * coef[r]."""
    n_rows = nz[0]
    q = 1
    while q + 4 <= n_rows + 1:
        r0, r1, r2, r3 = nz[q], nz[q + 1], nz[q + 2], nz[q + 3]
        c0, c1, c2, c3 = coef[r0], coef[r1], coef[r2], coef[r3]
        x0, x1, x2, x3 = x[first + r0], x[first + r1], x[first + r2], x[first + r3]
        for lane in range(acc.shape[0]):
            acc[lane] = (((acc[lane] + x0[lane] * c0) + x1[lane] * c1) + x2[lane] * c2) + x3[
                lane
            ] * c3
        q += 4
    while q < n_rows + 1:
        r0 = nz[q]
        c0 = coef[r0]
        x0 = x[first + r0]
        for lane in range(acc.shape[0]):
            acc[lane] += x0[lane] * c0
        q += 1


@njit(cache=True)
def _gather_entries(dst, src, b0, nl, nz, n_rows, n_cols):  # pragma: no cover - compiled
    """:func:`_gather_lanes` of the entries (r, nz[r, 1 + q]) of an (n_rows, n_cols) matrix
    per member only, on its flattened (n_rows * n_cols, ...) views (the others stay as they
    are: the step does not read them)."""
    for r in range(n_rows):
        for q in range(nz[r, 0]):
            e = r * n_cols + nz[r, 1 + q]
            _copy_lanes(dst[e], src[e, b0 : b0 + nl], nl)


@njit(cache=True)
def _gather_lanes(dst, src, b0, nl):  # pragma: no cover - compiled
    """dst[e, lane] = src[e, b0 + lane]: a block's columns of a (..., B) field, the lanes past
    ``nl`` repeating the last (a short block)."""
    for e in range(src.shape[0]):
        _copy_lanes(dst[e], src[e, b0 : b0 + nl], nl)


@njit(cache=True)
def _copy_lanes(out, row, nl):  # pragma: no cover - compiled
    """out[:nl] = row (a block's contiguous slice of one row, indexed from 0: a plain copy
    loop), the lanes past ``nl`` repeating the last (a short block)."""
    for lane in range(nl):
        out[lane] = row[lane]
    for lane in range(nl, out.shape[0]):
        out[lane] = row[nl - 1]


@njit(cache=True, error_model="numpy")
def _solve_small_soa(m, x, work):  # pragma: no cover - compiled
    """:func:`_solve_small` for SOA_BLOCK systems side by side: m (n, n, W), x (n, W), the
    last axis the members. Partial pivoting as there, lane by lane (rows are swapped in a lane
    only where its pivot is off the diagonal); the elimination runs across the lanes.
    ``work``: (W,)."""
    n = m.shape[0]
    for k in range(n):
        for lane in range(x.shape[1]):
            p = k
            big = abs(m[k, k, lane])
            for i in range(k + 1, n):
                if abs(m[i, k, lane]) > big:
                    big = abs(m[i, k, lane])
                    p = i
            if p != k:
                for j in range(n):
                    m[k, j, lane], m[p, j, lane] = m[p, j, lane], m[k, j, lane]
                x[k, lane], x[p, lane] = x[p, lane], x[k, lane]
        for i in range(k + 1, n):
            for lane in range(x.shape[1]):
                work[lane] = m[i, k, lane] / m[k, k, lane]
            for j in range(k, n):
                for lane in range(x.shape[1]):
                    m[i, j, lane] -= work[lane] * m[k, j, lane]
            for lane in range(x.shape[1]):
                x[i, lane] -= work[lane] * x[k, lane]
    for k in range(n - 1, -1, -1):
        for lane in range(x.shape[1]):
            work[lane] = x[k, lane]
        for j in range(k + 1, n):
            for lane in range(x.shape[1]):
                work[lane] -= m[k, j, lane] * x[j, lane]
        for lane in range(x.shape[1]):
            x[k, lane] = work[lane] / m[k, k, lane]


@njit(cache=True, error_model="numpy")
def _advance_soa(b_lo, b_hi, n_sub, pk):  # pragma: no cover - compiled
    """:func:`_advance_range` as a structure of arrays: the same arithmetic in the same order
    for each member (the same results to the bit), with the members of a block of SOA_BLOCK as
    the innermost loop of every operation, on (..., SOA_BLOCK) scratch and the block's member
    constants gathered from their (..., B) storage, so that the compiler vectorises across
    members. The per-member look-ups (contact shapes, roughness, wind, yaw coefficients) stay
    scalar, lane by lane. Not for the Woodbury branch (``_soa_applies``).

    ``pk``: PHYSICS arguments; the state (B, nd) is copied into the block's (nd, SOA_BLOCK)
    scratch before its substeps and back after them.
    """
    a0, a1, a2, a3, a4, a5, a6, a7 = unpack(pk, "coef")
    dt, x_start, use_rate = unpack(pk, "dt"), unpack(pk, "x_start"), unpack(pk, "use_rate") != 0
    use_conv, slope = unpack(pk, "use_conv") != 0, unpack(pk, "slope_table")
    contact_x, rails = unpack(pk, "contact_x"), unpack(pk, "rails")
    table, grid_scale = unpack(pk, "table"), unpack(pk, "grid_scale")
    rough_vals, rough_slopes = unpack(pk, "rough_vals"), unpack(pk, "rough_slopes")
    rough_x0, rough_dx = unpack(pk, "rough_x0"), unpack(pk, "rough_dx")
    wind_u, wind_dt = unpack(pk, "wind_u"), unpack(pk, "wind_dt")
    bridge_force = unpack(pk, "bridge_force")
    yaw_deg, yaw_coeff = unpack(pk, "yaw_deg"), unpack(pk, "yaw_coeff")
    half_rho, aero_map, e_map = unpack(pk, "half_rho"), unpack(pk, "aero_map"), unpack(pk, "e_map")
    kp, cp, cr = unpack(pk, "kp"), unpack(pk, "cp"), unpack(pk, "cr")
    static_load, lam, damp_g = unpack(pk, "static_load"), unpack(pk, "lam"), unpack(pk, "damp_g")
    mass_v, damp_v, a_vv_inv = unpack(pk, "mass_v"), unpack(pk, "damp_v"), unpack(pk, "a_vv_inv")
    p, pt, wm = unpack(pk, "p"), unpack(pk, "pt"), unpack(pk, "wm")
    t, steps = unpack(pk, "t"), unpack(pk, "steps")
    speed, wind_speed = unpack(pk, "speed"), unpack(pk, "wind_speed")
    u, v, a, control = unpack(pk, "u"), unpack(pk, "v"), unpack(pk, "a"), unpack(pk, "control")
    out_phi, out_irr, out_rate = (
        unpack(pk, "out_phi"),
        unpack(pk, "out_irr"),
        unpack(pk, "out_rate"),
    )
    out_wind, out_gap = unpack(pk, "out_wind"), unpack(pk, "out_gap")
    out_gap_rate = unpack(pk, "out_gap_rate")
    mode_rows, mode_nrows = unpack(pk, "mode_rows"), unpack(pk, "mode_nrows")
    row_modes, row_nmodes = unpack(pk, "row_modes"), unpack(pk, "row_nmodes")
    e_nz, et_nz, member_nz = unpack(pk, "e_nz"), unpack(pk, "et_nz"), unpack(pk, "member_nz")
    n_dof, n_b = u.shape[1], u.shape[0]
    npr = kp.shape[0]
    nc = npr // 2
    nv = mass_v.shape[0]
    n = n_dof - nv
    n_grid = table.shape[0] if n > 0 else 0
    n_rails = rough_vals.shape[1]
    nx = rough_vals.shape[2]
    nt = wind_u.shape[1]
    ny = yaw_deg.shape[0]
    if b_hi <= b_lo:
        return
    # Lanes per block: the members split evenly into blocks of at most SOA_BLOCK. A run-time
    # value on purpose: with a constant one LLVM unrolls the lane loops fully and leaves them
    # scalar (numba runs no SLP vectoriser); with a run-time one it vectorises them.
    n_blocks = (b_hi - b_lo + SOA_BLOCK - 1) // SOA_BLOCK
    W = (b_hi - b_lo + n_blocks - 1) // n_blocks
    # The block's state and member constants, (..., W): contiguous rows indexed by the lane.
    uu, vv, aa = np.zeros((n_dof, W)), np.zeros((n_dof, W)), np.zeros((n_dof, W))
    y, z, u_new = np.zeros((n_dof, W)), np.zeros((n_dof, W)), np.zeros((n_dof, W))
    f, rhs_v = np.zeros((n_dof, W)), np.zeros((nv, W))
    kp_b, cp_b, cr_b, sl_b = (
        np.zeros((npr, W)),
        np.zeros((npr, W)),
        np.zeros((npr, W)),
        np.zeros((npr, W)),
    )
    lam_b, damp_g_b = np.zeros((n, W)), np.zeros((n, W))
    mass_v_b, damp_v_b, a_vv_inv_b = (
        np.zeros((nv, nv, W)),
        np.zeros((nv, nv, W)),
        np.zeros((nv, nv, W)),
    )
    p_b, pt_b, wm_b = np.zeros((npr, nv, W)), np.zeros((nv, npr, W)), np.zeros((npr, npr, W))
    # Phi (and Psi) in both orders: rows of a primary element (npr, n, W) and rows of a mode
    # (n, npr, W), so that each sum below runs over contiguous (rows, W) slices.
    phi, phr = np.zeros((npr, n, W)), np.zeros((npr, n, W))
    phi_t = np.zeros((n, npr, W))
    psi_own, psi_t_own = np.zeros((npr, n, W)), np.zeros((n, npr, W))
    psi, psi_t = (psi_own, psi_t_own) if use_conv else (phi, phi_t)
    wphi_t, s_mat = np.zeros((n, npr, W)), np.zeros((n, n, W))
    irr, rate, sv, gy = (
        np.zeros((npr, W)),
        np.zeros((npr, W)),
        np.zeros((npr, W)),
        np.zeros((npr, W)),
    )
    svl = np.zeros((npr, W))
    ctl, tmp, phix = np.zeros((npr, W)), np.zeros((npr, W)), np.zeros((npr, W))
    fa, rhs_g = np.zeros((4, W)), np.zeros((n, W))
    tn, uw, wt, work = np.zeros(W), np.zeros(W), np.zeros(W), np.zeros(W)
    e_map_t = np.ascontiguousarray(e_map.T)  # (nv, npr): E's column m as a row
    src, cell = np.zeros(W, dtype=np.int64), np.zeros(W, dtype=np.int64)
    md_nz, inv_nz = member_nz[NZ_MASS_DAMP], member_nz[NZ_A_VV_INV]
    p_nz, pt_nz, wm_nz = member_nz[NZ_P], member_nz[NZ_PT], member_nz[NZ_WM]
    # The terms of Wm Psi and Phi^T (Wm Psi) that are not zero by construction: wm_psi_nz[k, j]
    # the rows of Psi's column j (mode j's rows) where row k of Wm is not zero; s_nz[i, j] the
    # rows of mode i where (Wm Psi)[:, j] is not (an empty list: the entry is zero).
    wm_psi_nz = np.zeros((npr, n, npr + 1), dtype=np.int64)
    s_nz = np.zeros((n, n, npr + 1), dtype=np.int64)
    in_row = np.zeros(npr, dtype=np.bool_)
    for k in range(npr):
        in_row[:] = False
        for q in range(wm_nz[k, 0]):
            in_row[wm_nz[k, 1 + q]] = True
        for j in range(n):
            c = 0
            for q in range(mode_nrows[j]):
                if in_row[mode_rows[j, q]]:
                    c += 1
                    wm_psi_nz[k, j, c] = mode_rows[j, q]
            wm_psi_nz[k, j, 0] = c
    for i in range(n):
        for j in range(n):
            c = 0
            for q in range(mode_nrows[i]):
                k = mode_rows[i, q]
                if wm_psi_nz[k, j, 0] > 0:
                    c += 1
                    s_nz[i, j, c] = k
            s_nz[i, j, 0] = c
    xl, sp, w0, w1 = np.zeros(W), np.zeros(W), np.zeros(W), np.zeros(W)
    for b0 in range(b_lo, b_hi, W):
        # Lanes past the last member of a short block repeat it (results not written back).
        nl = min(W, b_hi - b0)
        for lane in range(W):
            src[lane] = b0 + min(lane, nl - 1)
        for lane in range(W):
            b = src[lane]
            tn[lane] = t[b]
            sp[lane] = speed[b]
            for i in range(n_dof):
                uu[i, lane] = u[b, i]
                vv[i, lane] = v[b, i]
                aa[i, lane] = a[b, i]
            for k in range(npr):
                ctl[k, lane] = control[b, k]
        _gather_lanes(kp_b, kp, b0, nl)
        _gather_lanes(cp_b, cp, b0, nl)
        _gather_lanes(cr_b, cr, b0, nl)
        _gather_lanes(sl_b, static_load, b0, nl)
        _gather_lanes(lam_b, lam, b0, nl)
        _gather_lanes(damp_g_b, damp_g, b0, nl)
        # The matrices' entries that the sums below read (member_nz) only.
        for dst, full in ((mass_v_b, mass_v), (damp_v_b, damp_v)):
            _gather_entries(
                dst.reshape((nv * nv, W)), full.reshape((nv * nv, n_b)), b0, nl, md_nz, nv, nv
            )
        _gather_entries(
            a_vv_inv_b.reshape((nv * nv, W)),
            a_vv_inv.reshape((nv * nv, n_b)),
            b0,
            nl,
            inv_nz,
            nv,
            nv,
        )
        _gather_entries(
            p_b.reshape((npr * nv, W)), p.reshape((npr * nv, n_b)), b0, nl, p_nz, npr, nv
        )
        _gather_entries(
            pt_b.reshape((nv * npr, W)), pt.reshape((nv * npr, n_b)), b0, nl, pt_nz, nv, npr
        )
        _gather_entries(
            wm_b.reshape((npr * npr, W)), wm.reshape((npr * npr, n_b)), b0, nl, wm_nz, npr, npr
        )
        for _ in range(n_sub):
            # Contact shapes Phi at t_n+1 from the per-magnet table (as _advance_range): the
            # grid cell and weights lane by lane, then the rows for all lanes at once (a zero
            # weight pair off the bridge gives Phi = 0 there).
            for lane in range(W):
                tn[lane] = tn[lane] + dt
                xl[lane] = x_start + sp[lane] * tn[lane]
            if n > 0:
                for j in range(nc):
                    for lane in range(W):
                        s = (xl[lane] + contact_x[j]) * grid_scale
                        if s >= 0.0 and s <= n_grid - 1:
                            i0 = min(int(s), n_grid - 2)
                            w = s - i0
                            cell[lane] = i0
                            w0[lane] = 1.0 - w
                            w1[lane] = w
                        else:
                            cell[lane] = 0
                            w0[lane] = w1[lane] = 0.0
                    for r in range(2):
                        k = r * nc + j
                        for i in range(n):
                            for lane in range(W):
                                value = (
                                    table[cell[lane], j, r, i] * w0[lane]
                                    + table[cell[lane] + 1, j, r, i] * w1[lane]
                                )
                                phi[k, i, lane] = value
                                phi_t[i, k, lane] = value
                            if use_conv:
                                for lane in range(W):
                                    phr[k, i, lane] = sp[lane] * (
                                        slope[cell[lane], j, r, i] * w0[lane]
                                        + slope[cell[lane] + 1, j, r, i] * w1[lane]
                                    )
            # The other inputs, member by member (gathers from the member's tables).
            for lane in range(W):
                b = src[lane]
                x = xl[lane]
                for j in range(nc):
                    # Roughness (Eq. 11) under magnet j on the member's grid.
                    s = (x + contact_x[j] - rough_x0) / rough_dx
                    s = min(max(s, 0.0), nx - 1.0)
                    k0 = min(int(s), nx - 2)
                    w = s - k0
                    rail = min(rails[j], n_rails - 1)
                    irr[j, lane] = (
                        rough_vals[b, rail, k0] * (1.0 - w) + rough_vals[b, rail, k0 + 1] * w
                    )
                    rate[j, lane] = speed[b] * (
                        rough_slopes[b, rail, k0] * (1.0 - w) + rough_slopes[b, rail, k0 + 1] * w
                    )
                # Wind tables, linear in time; quasi-steady cabin loads (Eq. 8-9).
                st = min(max(tn[lane] / wind_dt, 0.0), nt - 1.0)
                i0 = min(int(st), nt - 2)
                wt[lane] = st - i0
                uw[lane] = wind_u[b, i0] * (1.0 - wt[lane]) + wind_u[b, i0 + 1] * wt[lane]
                cw = wind_speed[b] + uw[lane]
                vr2 = cw * cw + speed[b] * speed[b]
                yaw = math.degrees(math.atan2(abs(cw), speed[b]))
                iy = 0
                while iy < ny - 2 and yaw_deg[iy + 1] <= yaw:
                    iy += 1
                wy = (yaw - yaw_deg[iy]) / (yaw_deg[iy + 1] - yaw_deg[iy])
                sign = -1.0 if cw < 0.0 else 1.0
                for c in range(4):
                    cc = yaw_coeff[iy, c] * (1.0 - wy) + yaw_coeff[iy + 1, c] * wy
                    fa[c, lane] = half_rho * vr2 * cc * (1.0 if c == 1 else sign)
                for i in range(n):
                    f[i, lane] = (
                        bridge_force[b, i0, i] * (1.0 - wt[lane])
                        + bridge_force[b, i0 + 1, i] * wt[lane]
                    )
            # Loads on the primary elements and F(t) (Eq. 10, B.1).
            for k in range(npr):
                for lane in range(W):
                    sv[k, lane] = kp_b[k, lane] * irr[k, lane] + ctl[k, lane]
                if use_rate:
                    for lane in range(W):
                        sv[k, lane] += cr_b[k, lane] * rate[k, lane]
                for lane in range(W):
                    svl[k, lane] = sv[k, lane] + sl_b[k, lane]
            for i in range(n):
                _acc_dot_rows(f[i], phi_t[i], svl, mode_rows[i], mode_nrows[i], -1.0)
            for m in range(nv):
                fm = f[n + m]
                for lane in range(W):
                    fm[lane] = 0.0
                _acc_scaled_rows(fm, sv, e_map_t[m], et_nz[m], 0)
                _acc_scaled(fm, fa, aero_map[m], 0)
            # Newmark step (CoupledSystem.step).
            if use_conv:
                for k in range(npr):
                    for lane in range(W):
                        work[lane] = cp_b[k, lane] / (kp_b[k, lane] + a1 * cp_b[k, lane])
                    for i in range(n):
                        for lane in range(W):
                            value = phi[k, i, lane] + work[lane] * phr[k, i, lane]
                            psi[k, i, lane] = value
                            psi_t[i, k, lane] = value
            for i in range(n_dof):
                for lane in range(W):
                    y[i, lane] = a1 * uu[i, lane] + a4 * vv[i, lane] + a5 * aa[i, lane]
                    z[i, lane] = a0 * uu[i, lane] + a2 * vv[i, lane] + a3 * aa[i, lane]
            for k in range(npr):
                for lane in range(W):
                    work[lane] = 0.0
                _acc_scaled_rows(work, y, e_map[k], e_nz[k], n)
                _acc_dot_rows(work, phi[k], y, row_modes[k], row_nmodes[k], -1.0)
                for lane in range(W):
                    gy[k, lane] = cp_b[k, lane] * work[lane]
            for m in range(nv):
                for lane in range(W):
                    rhs_v[m, lane] = f[n + m, lane]
                _acc_dot2_rows(rhs_v[m], mass_v_b[m], z[n:], damp_v_b[m], y[n:], md_nz[m])
                _acc_scaled_rows(rhs_v[m], gy, e_map_t[m], et_nz[m], 0)
            if n > 0:
                for k in range(npr):
                    for lane in range(W):
                        work[lane] = 0.0
                    _acc_dot_rows(work, p_b[k], rhs_v, p_nz[k, 1:], p_nz[k, 0], 1.0)
                    for lane in range(W):
                        tmp[k, lane] = work[lane] - gy[k, lane]
                for i in range(n):
                    for lane in range(W):
                        rhs_g[i, lane] = f[i, lane] + z[i, lane] + damp_g_b[i, lane] * y[i, lane]
                    _acc_dot_rows(rhs_g[i], phi_t[i], tmp, mode_rows[i], mode_nrows[i], 1.0)
                # diag(lam) + Phi^T Wm Psi, solved directly (n < npr: _soa_applies).
                for k in range(npr):
                    for j in range(n):
                        for lane in range(W):
                            work[lane] = 0.0
                        nz = wm_psi_nz[k, j]
                        _acc_dot_rows(work, wm_b[k], psi_t[j], nz[1:], nz[0], 1.0)
                        for lane in range(W):
                            wphi_t[j, k, lane] = work[lane]
                for i in range(n):
                    for j in range(n):
                        sij = s_mat[i, j]
                        for lane in range(W):
                            sij[lane] = lam_b[i, lane] if i == j else 0.0
                        nz = s_nz[i, j]
                        _acc_dot_rows(sij, phi_t[i], wphi_t[j], nz[1:], nz[0], 1.0)
                _solve_small_soa(s_mat, rhs_g, work)
                for i in range(n):
                    for lane in range(W):
                        u_new[i, lane] = rhs_g[i, lane]
                # Phi x of the new bridge coordinates, for the vehicle block.
                for k in range(npr):
                    for lane in range(W):
                        phix[k, lane] = 0.0
                    _acc_dot_rows(phix[k], psi[k], u_new, row_modes[k], row_nmodes[k], 1.0)
            for m in range(nv):
                um = u_new[n + m]
                for lane in range(W):
                    um[lane] = 0.0
                _acc_dot_rows(um, a_vv_inv_b[m], rhs_v, inv_nz[m, 1:], inv_nz[m, 0], 1.0)
                if n > 0:
                    _acc_dot_rows(um, pt_b[m], phix, pt_nz[m, 1:], pt_nz[m, 0], 1.0)
            for i in range(n_dof):
                for lane in range(W):
                    a_new = (
                        a0 * (u_new[i, lane] - uu[i, lane]) - a2 * vv[i, lane] - a3 * aa[i, lane]
                    )
                    vv[i, lane] += a6 * aa[i, lane] + a7 * a_new
                    aa[i, lane] = a_new
                    uu[i, lane] = u_new[i, lane]
        for lane in range(nl):
            b = b0 + lane
            t[b] = tn[lane]
            steps[b] += n_sub
            for i in range(n_dof):
                u[b, i] = uu[i, lane]
                v[b, i] = vv[i, lane]
                a[b, i] = aa[i, lane]
            for k in range(npr):
                for i in range(n):
                    out_phi[b, k, i] = phi[k, i, lane]
                out_irr[b, k] = irr[k, lane]
                out_rate[b, k] = rate[k, lane]
            out_wind[b] = uw[lane]
            for k in range(npr):
                rel = 0.0
                rel_v = 0.0
                for m in range(nv):
                    rel += e_map[k, m] * uu[n + m, lane]
                    rel_v += e_map[k, m] * vv[n + m, lane]
                for i in range(n):
                    rel -= phi[k, i, lane] * uu[i, lane]
                    rel_v -= phi[k, i, lane] * vv[i, lane] + phr[k, i, lane] * uu[i, lane]
                out_gap[b, k] = irr[k, lane] - rel
                out_gap_rate[b, k] = rate[k, lane] - rel_v


@njit(cache=True)
def _advance(b_lo, b_hi, n_sub, pk):  # pragma: no cover - compiled
    """Members ``b_lo .. b_hi - 1``: :func:`_advance_soa` where it applies and the range has
    SOA_MIN_MEMBERS or more, else :func:`_advance_range` (the same results)."""
    n = unpack(pk, "u").shape[1] - unpack(pk, "mass_v").shape[0]
    if b_hi - b_lo >= SOA_MIN_MEMBERS and _soa_applies(n, unpack(pk, "kp").shape[0], n_sub):
        _advance_soa(b_lo, b_hi, n_sub, pk)
    else:
        _advance_range(b_lo, b_hi, n_sub, pk)


@njit(cache=True, parallel=True)
def _advance_parallel(n_chunks, n_sub, pk):  # pragma: no cover - compiled
    """:func:`_advance` of all members in ``n_chunks`` chunks on numba's threads.

    Members are independent, so each chunk is the serial step on its own scratch space; the
    result is the same to the bit.
    """
    n_b = unpack(pk, "u").shape[0]
    for c in prange(n_chunks):
        _advance(c * n_b // n_chunks, (c + 1) * n_b // n_chunks, n_sub, pk)


@njit(cache=True)
def control_step(n_sub, *pk):  # pragma: no cover - compiled
    """Advance every member ``n_sub`` physics steps under the held ``control`` (PHYSICS)."""
    _advance(0, unpack(pk, "u").shape[0], n_sub, pk)


@njit(cache=True)
def control_step_scalar(n_sub, *pk):  # pragma: no cover - compiled
    """:func:`control_step` by the scalar loop per member (:func:`_advance_range`) whatever
    the batch: the reference of the structure-of-arrays step (tests, bench)."""
    _advance_range(0, unpack(pk, "u").shape[0], n_sub, pk)


@njit(cache=True)
def control_step_parallel(n_chunks, n_sub, *pk):  # pragma: no cover - compiled
    """:func:`control_step` with the members in ``n_chunks`` chunks on numba's threads."""
    _advance_parallel(n_chunks, n_sub, pk)


@njit(cache=True)
def run_recorded(n_steps, *pk):  # pragma: no cover - compiled
    """``n_steps`` single physics steps of a one-member batch, recording each new state.

    ``pk``: RECORDED arguments. Rows 0 .. n_steps - 1 of ``rec_*`` receive the state, gap
    deviations, irregularity and wind at the vehicle after steps 1 .. n_steps (a passive
    crossing's time histories).
    """
    physics = pk[:N_PHYSICS]
    u, v, a = unpack(pk, "u"), unpack(pk, "v"), unpack(pk, "a")
    out_gap, out_irr = unpack(pk, "out_gap"), unpack(pk, "out_irr")
    out_wind = unpack(pk, "out_wind")
    rec_u, rec_v, rec_a = unpack(pk, "rec_u"), unpack(pk, "rec_v"), unpack(pk, "rec_a")
    rec_gap, rec_irr = unpack(pk, "rec_gap"), unpack(pk, "rec_irr")
    rec_wind = unpack(pk, "rec_wind")
    for k in range(n_steps):
        _advance_range(0, 1, 1, physics)
        rec_u[k] = u[0]
        rec_v[k] = v[0]
        rec_a[k] = a[0]
        rec_gap[k] = out_gap[0]
        rec_irr[k] = out_irr[0]
        rec_wind[k] = out_wind[0]


# -- the control task ---------------------------------------------------------------------------


@njit(cache=True)
def _sos_one(sos, state, b, x):  # pragma: no cover - compiled
    """Member ``b``'s next output of second-order sections (DF2T, as OnlineWeighting.step)."""
    w = x
    for s in range(sos.shape[0]):
        y = sos[s, 0] * w + state[s, 0, b]
        state[s, 0, b] = sos[s, 1] * w - sos[s, 4] * y + state[s, 1, b]
        state[s, 1, b] = sos[s, 2] * w - sos[s, 5] * y
        w = y
    return w


@njit(cache=True)
def sos_step(sos, state, x, out):  # pragma: no cover - compiled
    """One sample of a batch through second-order sections (state (n_sections, 2, batch))."""
    for b in range(x.shape[0]):
        out[b] = _sos_one(sos, state, b, x[b])


@njit(cache=True)
def _task_post(pk, b_lo, b_hi):  # pragma: no cover - compiled
    """Everything SuspensionTask.step does after the physics, for members ``b_lo .. b_hi - 1``
    of a batch (TASK arguments).

    The same arithmetic as the numpy path of SuspensionTask.step / _frames (without sensor
    noise): mean cabin accelerations over the control step, the Wk / Wd online filters, the
    reward terms and the termination flags, then the observation frame gathered through
    ``plan`` from the concatenated sources, clipped to the sensor ranges and scaled, pushed
    into the history. Updates ``control_steps``, the filter states and ``history``.
    """
    u, v, v_start, a = unpack(pk, "u"), unpack(pk, "v"), unpack(pk, "v_start"), unpack(pk, "a")
    control_dt, axes, nc = (
        unpack(pk, "control_dt"),
        unpack(pk, "axes"),
        unpack(pk, "rails").shape[0],
    )
    wk_sos, wk_state = unpack(pk, "wk_sos"), unpack(pk, "wk_state")
    wd_sos, wd_state = unpack(pk, "wd_sos"), unpack(pk, "wd_state")
    gap, gap_rate = unpack(pk, "out_gap"), unpack(pk, "out_gap_rate")
    inv_limits, action = unpack(pk, "inv_limits"), unpack(pk, "action_out")
    weights, geometry = unpack(pk, "weights"), unpack(pk, "geometry")
    control_steps, max_control_steps = unpack(pk, "control_steps"), unpack(pk, "max_control_steps")
    speed, speed_kmh, t = unpack(pk, "speed"), unpack(pk, "speed_kmh"), unpack(pk, "t")
    bridge_scale, plan = unpack(pk, "bridge_scale"), unpack(pk, "plan")
    low, high, scale = unpack(pk, "low"), unpack(pk, "high"), unpack(pk, "scale")
    history, obs, terms = unpack(pk, "history"), unpack(pk, "obs"), unpack(pk, "terms")
    terminated, truncated = unpack(pk, "terminated"), unpack(pk, "truncated")
    gap_max = unpack(pk, "gap_max")
    n = u.shape[1] - v_start.shape[1]
    heave, sway = axes[0], axes[1]
    w_comfort, w_gap, w_effort, ref2, term_cost, w_lat = weights
    x_start, x_end, length, on_bridge = geometry
    n_hist, n_obs = history.shape[1], history.shape[2]
    nv = v_start.shape[1]
    npr = gap.shape[1]
    n_gap = inv_limits.shape[0]
    na = action.shape[1]
    n_src = 2 * npr + 4 * nv + 2 * n + 3 + na
    src = np.empty(n_src)
    acc = np.empty(nv)
    for b in range(b_lo, b_hi):
        for k in range(nv):
            acc[k] = (v[b, n + k] - v_start[b, k]) / control_dt
        control_steps[b] += 1
        # ISO 2631-1 filters (sos_step on one member).
        a_wz = _sos_one(wk_sos, wk_state, b, acc[heave])
        a_wy = _sos_one(wd_sos, wd_state, b, acc[sway])
        big = 0.0
        ratio2 = 0.0
        gmax = 0.0
        for j in range(n_gap):
            r = gap[b, j] * inv_limits[j]
            ratio2 += r * r
            big = max(big, abs(r))
            if j < nc:
                gmax = max(gmax, abs(gap[b, j]))
        gap_max[b] = gmax
        term = big > 1.0
        terminated[b] = term
        truncated[b] = (control_steps[b] >= max_control_steps[b]) and not term
        effort = 0.0
        for j in range(na):
            effort += action[b, j] * action[b, j]
        remaining = max(max_control_steps[b] - control_steps[b], 0)
        terms[b, 0] = -w_comfort * (a_wz * a_wz + w_lat * a_wy * a_wy) / ref2
        terms[b, 1] = -(w_gap / n_gap) * ratio2
        terms[b, 2] = -(w_effort / na) * effort
        terms[b, 3] = -term_cost * remaining * (1.0 if term else 0.0)
        # Sources in the order of SuspensionTask._source_plan.
        k = 0
        for j in range(npr):
            src[k] = gap[b, j]
            k += 1
        for j in range(npr):
            src[k] = gap_rate[b, j]
            k += 1
        for j in range(nv):
            src[k] = u[b, n + j]
            k += 1
        for j in range(nv):
            src[k] = v[b, n + j]
            k += 1
        for j in range(nv):
            src[k] = a[b, n + j]
            k += 1
        for j in range(nv):
            src[k] = acc[j]
            k += 1
        for j in range(n):
            src[k] = u[b, j] * bridge_scale[j]
            k += 1
        for j in range(n):
            src[k] = v[b, j] * bridge_scale[j]
            k += 1
        x = x_start + speed[b] * t[b]
        src[k] = speed_kmh[b]
        src[k + 1] = 1.0 if (x >= 0.0 and x <= length and on_bridge > 0.5) else 0.0
        src[k + 2] = min(max((x - x_start) / (x_end - x_start), 0.0), 1.0)
        k += 3
        for j in range(na):
            src[k] = action[b, j]
            k += 1
        for h in range(n_hist - 1):
            for j in range(n_obs):
                history[b, h, j] = history[b, h + 1, j]
        for j in range(n_obs):
            value = min(max(src[plan[j]], low[j]), high[j])
            history[b, n_hist - 1, j] = value / scale[j]
        for h in range(n_hist):
            for j in range(n_obs):
                obs[b, h * n_obs + j] = history[b, h, j]


@njit(cache=True, parallel=True)
def _task_parallel(n_chunks, n_sub, pk):  # pragma: no cover - compiled
    """The substeps and :func:`_task_post` of all members in ``n_chunks`` chunks on numba's
    threads (members are independent: the same result to the bit as the serial call)."""
    physics = pk[:N_PHYSICS]
    n_b = unpack(pk, "u").shape[0]
    for c in prange(n_chunks):
        lo, hi = c * n_b // n_chunks, (c + 1) * n_b // n_chunks
        _advance(lo, hi, n_sub, physics)
        _task_post(pk, lo, hi)


@njit(cache=True)
def _task_actions(action_in, pk):  # pragma: no cover - compiled
    """The start of a task step: the clipped actions ``action_in`` into ``action_out``, as
    forces on the primary elements into ``control``; the vehicle velocities before the step."""
    control, action_out = unpack(pk, "control"), unpack(pk, "action_out")
    force_limit, v_start, v = unpack(pk, "force_limit"), unpack(pk, "v_start"), unpack(pk, "v")
    b, npr = control.shape
    nv = v_start.shape[1]
    n = v.shape[1] - nv
    # Clipped actions to forces on the primary elements; the velocities before the step.
    na = action_in.shape[1]
    for i in range(b):
        for j in range(npr):
            control[i, j] = 0.0
        for j in range(na):
            x = min(max(action_in[i, j], -1.0), 1.0)
            action_out[i, j] = x
            control[i, j] = x * force_limit
        for j in range(nv):
            v_start[i, j] = v[i, n + j]


@njit(cache=True)
def task_step_packed(n_sub, action_in, *pk):  # pragma: no cover - compiled
    """A whole SuspensionTask.step in one call (TASK arguments): clip the actions
    ``action_in``, scale them to forces on the primary elements, the substeps of
    :func:`control_step`, then :func:`_task_post`. ``action_out`` receives the clipped
    actions. Serial: nothing in its call graph starts numba's threads.
    """
    _task_actions(action_in, pk)
    _advance(0, unpack(pk, "u").shape[0], n_sub, pk[:N_PHYSICS])
    _task_post(pk, 0, unpack(pk, "u").shape[0])


@njit(cache=True)
def task_step_threads(n_sub, n_chunks, action_in, *pk):  # pragma: no cover - compiled
    """:func:`task_step_packed` with the members in ``n_chunks`` chunks on numba's threads
    (bit-identical; see set_num_threads and PARALLEL_MIN_BATCH)."""
    _task_actions(action_in, pk)
    _task_parallel(n_chunks, n_sub, pk)


# -- the wind field's synthesis -------------------------------------------------------------------


@njit(cache=True)
def span_recursion(lines, rho):  # pragma: no cover - compiled
    """X_j += rho_j X_{j-1} along the first axis, in place: ``lines`` (N_nodes, c, 2 N)
    float32, the real view of complex lines (re, im interleaved), ``rho`` (N_nodes - 1, c, N)
    float32. The same float32 products and sums as numpy's complex64 loop, one node at a time
    (a real rho times a complex line is rho re, rho im), without its 2 (N_nodes - 1) calls."""
    n_nodes, n_comp, n_lines = lines.shape[0], rho.shape[1], rho.shape[2]
    for j in range(1, n_nodes):
        for c in range(n_comp):
            for m in range(n_lines):
                r = rho[j - 1, c, m]
                lines[j, c, 2 * m] += r * lines[j - 1, c, 2 * m]
                lines[j, c, 2 * m + 1] += r * lines[j - 1, c, 2 * m + 1]

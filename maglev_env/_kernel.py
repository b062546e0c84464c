"""Compiled physics steps (numba) for :class:`~maglev_env.engine.CrossingEngine`.

The same arithmetic as the numpy path (``CrossingEngine.inputs``, ``CrossingEngine.force`` and
``CoupledSystem.step``: Eq. 10 by Newmark average acceleration with the Schur / Woodbury solve),
written as loops over members and substeps so that a whole control step of a batch is one call
without Python overhead per operation. numba is optional (the ``fast`` extra); without it the
engine uses the numpy path, which the tests compare this one against.
"""

from __future__ import annotations

import math
import os

import numpy as np

try:  # pragma: no cover - depends on the installation
    if os.environ.get("MAGLEV_ENV_NO_NUMBA"):
        raise ImportError("disabled by MAGLEV_ENV_NO_NUMBA")
    from numba import get_num_threads, njit, prange

    AVAILABLE = True
except ImportError:  # pragma: no cover
    AVAILABLE = False
    prange = range

    def njit(*args, **kwargs):  # type: ignore[no-redef]
        def wrap(f):
            return f

        return wrap

    def get_num_threads() -> int:  # type: ignore[misc]
        return 1


# Batches at least this large run on numba's threads (control_step_parallel, NUMBA_NUM_THREADS
# of them). Smaller ones stay serial: their parallel regions are short (8 members: ~60 us), and
# on a busy machine (two trainings on two cores) a region waits for a descheduled thread, which
# made such steps an order of magnitude slower.
PARALLEL_MIN_BATCH = 64


def chunks_for(batch: int) -> int:
    """How many chunks a batch is stepped in: 1 (serial) below PARALLEL_MIN_BATCH members or
    with one thread, else four per thread (for balance), at most one per member."""
    threads = get_num_threads()
    if batch < PARALLEL_MIN_BATCH or threads < 2:
        return 1
    return min(batch, 4 * threads)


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
def _advance_range(  # pragma: no cover - compiled
    b_lo,
    b_hi,
    n_sub,
    dt,
    coef,
    t,
    steps,
    speed,
    wind_speed,
    x_start,
    contact_x,
    table,
    grid_scale,
    rough_vals,
    rough_slopes,
    rough_x0,
    rough_dx,
    rails,
    wind_u,
    wind_dt,
    yaw_deg,
    yaw_coeff,
    half_rho,
    aero_map,
    bridge_force,
    kp,
    cp,
    cr,
    use_rate,
    static_load,
    e_map,
    mass_v,
    damp_v,
    lam,
    damp_g,
    p,
    pt,
    wm,
    a_vv_inv,
    control,
    u,
    v,
    a,
    out_phi,
    out_irr,
    out_rate,
    out_wind,
    out_gap,
    out_gap_rate,
):
    """Advance members ``b_lo .. b_hi - 1`` ``n_sub`` physics steps under held ``control``.

    Arrays are those of the engine and its CoupledSystem (same names, batch first). State
    ``u, v, a``, clocks ``t`` and counters ``steps`` are updated in place; ``out_*`` receive
    the inputs at the final time (contact shapes, irregularity, its rate, wind at the vehicle)
    and the gap deviation and gap rate per primary element (guideway + irregularity minus
    magnet, as ``CrossingEngine.gap_signals``).
    """
    a0, a1, a2, a3, a4, a5, a6, a7 = coef
    n_dof = u.shape[1]
    npr = kp.shape[1]
    nc = npr // 2
    nv = mass_v.shape[1]
    n = n_dof - nv
    n_grid = table.shape[0] if n > 0 else 0
    n_rails = rough_vals.shape[1]
    nx = rough_vals.shape[2]
    nt = wind_u.shape[1]
    ny = yaw_deg.shape[0]
    phi = np.zeros((npr, n))
    irr = np.zeros(npr)
    rate = np.zeros(npr)
    sv = np.zeros(npr)
    f = np.zeros(n_dof)
    fa = np.zeros(4)
    y = np.zeros(n_dof)
    z = np.zeros(n_dof)
    gy = np.zeros(npr)
    rhs_v = np.zeros(nv)
    u_new = np.zeros(n_dof)
    rhs_g = np.zeros(n)
    yl = np.zeros(n)
    phi_l = np.zeros((npr, n))
    wphi = np.zeros((npr, n))
    s_mat = np.zeros((n, n))
    q = np.zeros((npr, npr))
    cap = np.zeros((npr, npr))
    rhs_s = np.zeros(npr)
    tmp = np.zeros(npr)
    phix = np.zeros(npr)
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
                    else:
                        for r in range(2):
                            for i in range(n):
                                phi[r * nc + j, i] = 0.0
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
            # Loads on the primary elements and F(t) (Eq. 10, B.1).
            for k in range(npr):
                sv[k] = kp[b, k] * irr[k] + control[b, k]
                if use_rate:
                    sv[k] += cr[b, k] * rate[k]
            for i in range(n):
                acc = bridge_force[b, i0, i] * (1.0 - wt) + bridge_force[b, i0 + 1, i] * wt
                for k in range(npr):
                    acc -= phi[k, i] * (sv[k] + static_load[b, k])
                f[i] = acc
            for m in range(nv):
                acc = 0.0
                for k in range(npr):
                    acc += sv[k] * e_map[k, m]
                for c in range(4):
                    acc += aero_map[m, c] * fa[c]
                f[n + m] = acc
            # Newmark step (CoupledSystem.step).
            for i in range(n_dof):
                y[i] = a1 * u[b, i] + a4 * v[b, i] + a5 * a[b, i]
                z[i] = a0 * u[b, i] + a2 * v[b, i] + a3 * a[b, i]
            for k in range(npr):
                acc = 0.0
                for m in range(nv):
                    acc += e_map[k, m] * y[n + m]
                for i in range(n):
                    acc -= phi[k, i] * y[i]
                gy[k] = cp[b, k] * acc
            for m in range(nv):
                acc = f[n + m]
                for mm in range(nv):
                    acc += mass_v[b, m, mm] * z[n + mm] + damp_v[b, m, mm] * y[n + mm]
                for k in range(npr):
                    acc += gy[k] * e_map[k, m]
                rhs_v[m] = acc
            if n > 0:
                for k in range(npr):
                    acc = 0.0
                    for m in range(nv):
                        acc += p[b, k, m] * rhs_v[m]
                    tmp[k] = acc - gy[k]
                for i in range(n):
                    acc = f[i] + z[i] + damp_g[b, i] * y[i]
                    for k in range(npr):
                        acc += phi[k, i] * tmp[k]
                    rhs_g[i] = acc
                    yl[i] = acc / lam[b, i]
            if n > 0 and n < npr:
                # Fewer modes than primary elements: the n x n matrix diag(lam) + Phi^T W Phi
                # that the Woodbury form inverts through npr x npr is cheaper to solve directly.
                for k in range(npr):
                    for j in range(n):
                        acc = 0.0
                        for kk in range(npr):
                            acc += wm[b, k, kk] * phi[kk, j]
                        wphi[k, j] = acc
                for i in range(n):
                    for j in range(n):
                        acc = lam[b, i] if i == j else 0.0
                        for k in range(npr):
                            acc += phi[k, i] * wphi[k, j]
                        s_mat[i, j] = acc
                sol_g = _solve_small(s_mat, rhs_g)
                for i in range(n):
                    u_new[i] = sol_g[i]
                for k in range(npr):
                    acc = 0.0
                    for i in range(n):
                        acc += phi[k, i] * u_new[i]
                    phix[k] = acc
            elif n > 0:
                for k in range(npr):
                    for i in range(n):
                        phi_l[k, i] = phi[k, i] / lam[b, i]
                for k in range(npr):
                    for kk in range(npr):
                        acc = 0.0
                        for i in range(n):
                            acc += phi_l[k, i] * phi[kk, i]
                        q[k, kk] = acc
                for k in range(npr):
                    acc = 0.0
                    for i in range(n):
                        acc += phi[k, i] * yl[i]
                    rhs_s[k] = acc
                    for kk in range(npr):
                        acc2 = 1.0 if k == kk else 0.0
                        for r in range(npr):
                            acc2 += q[k, r] * wm[b, r, kk]
                        cap[k, kk] = acc2
                sol = _solve_small(cap, rhs_s)
                for k in range(npr):
                    acc = 0.0
                    for kk in range(npr):
                        acc += wm[b, k, kk] * sol[kk]
                    tmp[k] = acc
                for i in range(n):
                    acc = yl[i]
                    for k in range(npr):
                        acc -= phi_l[k, i] * tmp[k]
                    u_new[i] = acc
                for k in range(npr):
                    acc = 0.0
                    for i in range(n):
                        acc += phi[k, i] * u_new[i]
                    phix[k] = acc
            for m in range(nv):
                acc = 0.0
                for mm in range(nv):
                    acc += a_vv_inv[b, m, mm] * rhs_v[mm]
                if n > 0:
                    for k in range(npr):
                        acc += pt[b, m, k] * phix[k]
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
                rel_v -= phi[k, i] * v[b, i]
            out_gap[b, k] = irr[k] - rel
            out_gap_rate[b, k] = rate[k] - rel_v


@njit(cache=True)
def control_step(  # pragma: no cover - compiled
    n_sub,
    dt,
    coef,
    t,
    steps,
    speed,
    wind_speed,
    x_start,
    contact_x,
    table,
    grid_scale,
    rough_vals,
    rough_slopes,
    rough_x0,
    rough_dx,
    rails,
    wind_u,
    wind_dt,
    yaw_deg,
    yaw_coeff,
    half_rho,
    aero_map,
    bridge_force,
    kp,
    cp,
    cr,
    use_rate,
    static_load,
    e_map,
    mass_v,
    damp_v,
    lam,
    damp_g,
    p,
    pt,
    wm,
    a_vv_inv,
    control,
    u,
    v,
    a,
    out_phi,
    out_irr,
    out_rate,
    out_wind,
    out_gap,
    out_gap_rate,
):
    """Advance every member ``n_sub`` physics steps under the held ``control`` forces.

    Arrays are those of the engine and its CoupledSystem (same names, batch first). State
    ``u, v, a``, clocks ``t`` and counters ``steps`` are updated in place; ``out_*`` receive
    the inputs at the final time (contact shapes, irregularity, its rate, wind at the vehicle)
    and the gap deviation and gap rate per primary element (guideway + irregularity minus
    magnet, as ``CrossingEngine.gap_signals``).
    """
    _advance_range(
        0,
        u.shape[0],
        n_sub,
        dt,
        coef,
        t,
        steps,
        speed,
        wind_speed,
        x_start,
        contact_x,
        table,
        grid_scale,
        rough_vals,
        rough_slopes,
        rough_x0,
        rough_dx,
        rails,
        wind_u,
        wind_dt,
        yaw_deg,
        yaw_coeff,
        half_rho,
        aero_map,
        bridge_force,
        kp,
        cp,
        cr,
        use_rate,
        static_load,
        e_map,
        mass_v,
        damp_v,
        lam,
        damp_g,
        p,
        pt,
        wm,
        a_vv_inv,
        control,
        u,
        v,
        a,
        out_phi,
        out_irr,
        out_rate,
        out_wind,
        out_gap,
        out_gap_rate,
    )


@njit(cache=True, parallel=True)
def control_step_parallel(  # pragma: no cover - compiled
    n_chunks,
    n_sub,
    dt,
    coef,
    t,
    steps,
    speed,
    wind_speed,
    x_start,
    contact_x,
    table,
    grid_scale,
    rough_vals,
    rough_slopes,
    rough_x0,
    rough_dx,
    rails,
    wind_u,
    wind_dt,
    yaw_deg,
    yaw_coeff,
    half_rho,
    aero_map,
    bridge_force,
    kp,
    cp,
    cr,
    use_rate,
    static_load,
    e_map,
    mass_v,
    damp_v,
    lam,
    damp_g,
    p,
    pt,
    wm,
    a_vv_inv,
    control,
    u,
    v,
    a,
    out_phi,
    out_irr,
    out_rate,
    out_wind,
    out_gap,
    out_gap_rate,
):
    """:func:`control_step` with the members split into ``n_chunks`` run on numba's threads.

    Members are independent, so each chunk is the serial loop on its own scratch space; the
    result is the same to the bit.
    """
    n_b = u.shape[0]
    for c in prange(n_chunks):
        _advance_range(
            c * n_b // n_chunks,
            (c + 1) * n_b // n_chunks,
            n_sub,
            dt,
            coef,
            t,
            steps,
            speed,
            wind_speed,
            x_start,
            contact_x,
            table,
            grid_scale,
            rough_vals,
            rough_slopes,
            rough_x0,
            rough_dx,
            rails,
            wind_u,
            wind_dt,
            yaw_deg,
            yaw_coeff,
            half_rho,
            aero_map,
            bridge_force,
            kp,
            cp,
            cr,
            use_rate,
            static_load,
            e_map,
            mass_v,
            damp_v,
            lam,
            damp_g,
            p,
            pt,
            wm,
            a_vv_inv,
            control,
            u,
            v,
            a,
            out_phi,
            out_irr,
            out_rate,
            out_wind,
            out_gap,
            out_gap_rate,
        )


@njit(cache=True)
def sos_step(sos, state, x, out):  # pragma: no cover - compiled
    """One sample of a batch through second-order sections (DF2T, as OnlineWeighting.step)."""
    n_s = sos.shape[0]
    for b in range(x.shape[0]):
        w = x[b]
        for s in range(n_s):
            y = sos[s, 0] * w + state[s, 0, b]
            state[s, 0, b] = sos[s, 1] * w - sos[s, 4] * y + state[s, 1, b]
            state[s, 1, b] = sos[s, 2] * w - sos[s, 5] * y
            w = y
        out[b] = w


@njit(cache=True)
def task_post(  # pragma: no cover - compiled
    u,
    v,
    v_start,
    a,
    n,
    control_dt,
    axes,
    wk_sos,
    wk_state,
    wd_sos,
    wd_state,
    gap,
    gap_rate,
    inv_limits,
    action,
    weights,
    control_steps,
    max_control_steps,
    geometry,
    speed,
    speed_kmh,
    t,
    bridge_scale,
    plan,
    low,
    high,
    scale,
    history,
    obs,
    terms,
    terminated,
    truncated,
    gap_max,
):
    """Everything SuspensionTask.step does after the physics, for a batch, in one call.

    The same arithmetic as the numpy path of SuspensionTask.step / _frames (without sensor
    noise): mean cabin accelerations over the control step, the Wk / Wd online filters, the
    reward terms and the termination flags, then the observation frame gathered through
    ``plan`` from the concatenated sources, clipped to the sensor ranges and scaled, pushed
    into the history. ``axes`` = (HEAVE, SWAY, n_contacts); ``weights`` = (w_comfort, w_gap,
    w_effort, comfort_ref^2, termination_cost); ``geometry`` = (x_start, x_end,
    bridge_length, on_bridge). Updates ``control_steps``, the filter states and ``history``.
    """
    heave, sway, nc = axes[0], axes[1], axes[2]
    w_comfort, w_gap, w_effort, ref2, term_cost = weights
    x_start, x_end, length, on_bridge = geometry
    n_b, n_hist, n_obs = history.shape
    nv = v_start.shape[1]
    npr = gap.shape[1]
    n_gap = inv_limits.shape[0]
    na = action.shape[1]
    n_src = 2 * npr + 4 * nv + 2 * n + 3 + na
    src = np.empty(n_src)
    acc = np.empty(nv)
    out = np.empty(1)
    for b in range(n_b):
        for k in range(nv):
            acc[k] = (v[b, n + k] - v_start[b, k]) / control_dt
        control_steps[b] += 1
        # ISO 2631-1 filters (sos_step on one member).
        _sos_one(wk_sos, wk_state, b, acc[heave], out)
        a_wz = out[0]
        _sos_one(wd_sos, wd_state, b, acc[sway], out)
        a_wy = out[0]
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
        terms[b, 0] = -w_comfort * (a_wz * a_wz + a_wy * a_wy) / ref2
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


@njit(cache=True)
def task_step_packed(  # pragma: no cover - compiled
    n_sub,
    n_chunks,
    ints,
    consts,
    members,
    scratch,
    rough_vals,
    rough_slopes,
    rough_x0,
    rough_dx,
    wind_u,
    bridge_force,
    t,
    steps,
    speed,
    wind_speed,
    speed_kmh,
    u,
    v,
    a,
    wk_state,
    wd_state,
    control_steps,
    max_control_steps,
    history,
    action_in,
    action_out,
    obs,
    terms,
    terminated,
    truncated,
    gap_max,
):
    """A whole SuspensionTask.step in one call: clip the actions, scale them to forces on the
    primary elements, the substeps of :func:`control_step`, then :func:`task_post`.

    numba's dispatch costs some 50 ns per array argument (type check and unboxing), and the
    arrays of those two functions are some 75. So the constants of the task (``ints``,
    ``consts``: see ``SuspensionTask._packed_constants`` for the order), the per-member
    constants of the coupled system (``members``: ``CoupledSystem.member_buffer``, in
    MEMBER_FIELDS order) and the scratch arrays (``scratch``: the control forces, the vehicle
    velocities before the step and control_step's outputs) come as flat arrays and are viewed
    here in their shapes. ``action_out`` receives the clipped actions. ``n_chunks > 1`` runs
    the substeps as :func:`control_step_parallel` (bit-identical to the serial loop).
    """
    n, nc, ny, n_grid, n_obs = ints[0], ints[1], ints[2], ints[3], ints[4]
    ns_wk, ns_wd, n_gap = ints[5], ints[6], ints[7]
    axes = ints[8:11]
    use_rate = ints[11] != 0
    rails = ints[12 : 12 + nc]
    plan = ints[12 + nc : 12 + nc + n_obs]
    b = u.shape[0]
    nv = u.shape[1] - n
    npr = 2 * nc
    coef = (
        consts[0],
        consts[1],
        consts[2],
        consts[3],
        consts[4],
        consts[5],
        consts[6],
        consts[7],
    )
    dt, x_start, grid_scale, wind_dt = consts[8], consts[9], consts[10], consts[11]
    half_rho, force_limit, control_dt = consts[12], consts[13], consts[14]
    o = 15
    contact_x = consts[o : o + nc]
    o += nc
    size = n_grid * nc * 2 * n
    table = consts[o : o + size].reshape((n_grid, nc, 2, n))
    o += size
    yaw_deg = consts[o : o + ny]
    o += ny
    yaw_coeff = consts[o : o + 4 * ny].reshape((ny, 4))
    o += 4 * ny
    aero_map = consts[o : o + 4 * nv].reshape((nv, 4))
    o += 4 * nv
    e_map = consts[o : o + npr * nv].reshape((npr, nv))
    o += npr * nv
    wk_sos = consts[o : o + 6 * ns_wk].reshape((ns_wk, 6))
    o += 6 * ns_wk
    wd_sos = consts[o : o + 6 * ns_wd].reshape((ns_wd, 6))
    o += 6 * ns_wd
    inv_limits = consts[o : o + n_gap]
    o += n_gap
    weights = consts[o : o + 5]
    o += 5
    geometry = consts[o : o + 4]
    o += 4
    bridge_scale = consts[o : o + n]
    o += n
    low = consts[o : o + n_obs]
    o += n_obs
    high = consts[o : o + n_obs]
    o += n_obs
    scale = consts[o : o + n_obs]
    m = 0
    kp = members[m : m + b * npr].reshape((b, npr))
    m += b * npr
    cp = members[m : m + b * npr].reshape((b, npr))
    m += b * npr
    cr = members[m : m + b * npr].reshape((b, npr))
    m += b * npr
    static_load = members[m : m + b * npr].reshape((b, npr))
    m += b * npr
    lam = members[m : m + b * n].reshape((b, n))
    m += b * n
    damp_g = members[m : m + b * n].reshape((b, n))
    m += b * n
    mass_v = members[m : m + b * nv * nv].reshape((b, nv, nv))
    m += b * nv * nv
    damp_v = members[m : m + b * nv * nv].reshape((b, nv, nv))
    m += b * nv * nv
    a_vv_inv = members[m : m + b * nv * nv].reshape((b, nv, nv))
    m += b * nv * nv
    p = members[m : m + b * npr * nv].reshape((b, npr, nv))
    m += b * npr * nv
    pt = members[m : m + b * nv * npr].reshape((b, nv, npr))
    m += b * nv * npr
    wm = members[m : m + b * npr * npr].reshape((b, npr, npr))
    k = 0
    control = scratch[k : k + b * npr].reshape((b, npr))
    k += b * npr
    v_start = scratch[k : k + b * nv].reshape((b, nv))
    k += b * nv
    out_phi = scratch[k : k + b * npr * n].reshape((b, npr, n))
    k += b * npr * n
    out_irr = scratch[k : k + b * npr].reshape((b, npr))
    k += b * npr
    out_rate = scratch[k : k + b * npr].reshape((b, npr))
    k += b * npr
    out_wind = scratch[k : k + b]
    k += b
    out_gap = scratch[k : k + b * npr].reshape((b, npr))
    k += b * npr
    out_gap_rate = scratch[k : k + b * npr].reshape((b, npr))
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
    if n_chunks > 1:  # members in chunks on numba's threads (see PARALLEL_MIN_BATCH)
        control_step_parallel(
            n_chunks,
            n_sub,
            dt,
            coef,
            t,
            steps,
            speed,
            wind_speed,
            x_start,
            contact_x,
            table,
            grid_scale,
            rough_vals,
            rough_slopes,
            rough_x0,
            rough_dx,
            rails,
            wind_u,
            wind_dt,
            yaw_deg,
            yaw_coeff,
            half_rho,
            aero_map,
            bridge_force,
            kp,
            cp,
            cr,
            use_rate,
            static_load,
            e_map,
            mass_v,
            damp_v,
            lam,
            damp_g,
            p,
            pt,
            wm,
            a_vv_inv,
            control,
            u,
            v,
            a,
            out_phi,
            out_irr,
            out_rate,
            out_wind,
            out_gap,
            out_gap_rate,
        )
    else:
        _advance_range(
            0,
            b,
            n_sub,
            dt,
            coef,
            t,
            steps,
            speed,
            wind_speed,
            x_start,
            contact_x,
            table,
            grid_scale,
            rough_vals,
            rough_slopes,
            rough_x0,
            rough_dx,
            rails,
            wind_u,
            wind_dt,
            yaw_deg,
            yaw_coeff,
            half_rho,
            aero_map,
            bridge_force,
            kp,
            cp,
            cr,
            use_rate,
            static_load,
            e_map,
            mass_v,
            damp_v,
            lam,
            damp_g,
            p,
            pt,
            wm,
            a_vv_inv,
            control,
            u,
            v,
            a,
            out_phi,
            out_irr,
            out_rate,
            out_wind,
            out_gap,
            out_gap_rate,
        )
    task_post(
        u,
        v,
        v_start,
        a,
        n,
        control_dt,
        axes,
        wk_sos,
        wk_state,
        wd_sos,
        wd_state,
        out_gap,
        out_gap_rate,
        inv_limits,
        action_out,
        weights,
        control_steps,
        max_control_steps,
        geometry,
        speed,
        speed_kmh,
        t,
        bridge_scale,
        plan,
        low,
        high,
        scale,
        history,
        obs,
        terms,
        terminated,
        truncated,
        gap_max,
    )


def scratch_size(b: int, n_primary: int, n_vehicle: int, n_bridge: int) -> int:
    """Length of the ``scratch`` array of :func:`task_step_packed`."""
    return b * (5 * n_primary + n_vehicle + n_primary * n_bridge + 1)


@njit(cache=True)
def _sos_one(sos, state, b, x, out):  # pragma: no cover - compiled
    """Member ``b`` of sos_step."""
    w = x
    for s in range(sos.shape[0]):
        y = sos[s, 0] * w + state[s, 0, b]
        state[s, 0, b] = sos[s, 1] * w - sos[s, 4] * y + state[s, 1, b]
        state[s, 1, b] = sos[s, 2] * w - sos[s, 5] * y
        w = y
    out[0] = w


@njit(cache=True)
def run_recorded(  # pragma: no cover - compiled
    n_steps,
    dt,
    coef,
    t,
    steps,
    speed,
    wind_speed,
    x_start,
    contact_x,
    table,
    grid_scale,
    rough_vals,
    rough_slopes,
    rough_x0,
    rough_dx,
    rails,
    wind_u,
    wind_dt,
    yaw_deg,
    yaw_coeff,
    half_rho,
    aero_map,
    bridge_force,
    kp,
    cp,
    cr,
    use_rate,
    static_load,
    e_map,
    mass_v,
    damp_v,
    lam,
    damp_g,
    p,
    pt,
    wm,
    a_vv_inv,
    control,
    u,
    v,
    a,
    rec_u,
    rec_v,
    rec_a,
    rec_gap,
    rec_irr,
    rec_wind,
):
    """``n_steps`` single physics steps of a one-member batch, recording each new state.

    Rows 0 .. n_steps - 1 of ``rec_*`` receive the state, gap deviations, irregularity and
    wind at the vehicle after steps 1 .. n_steps (a passive crossing's time histories).
    """
    npr = kp.shape[1]
    n = u.shape[1] - mass_v.shape[1]
    out_phi = np.zeros((1, npr, n))
    out_irr = np.zeros((1, npr))
    out_rate = np.zeros((1, npr))
    out_wind = np.zeros(1)
    out_gap = np.zeros((1, npr))
    out_gap_rate = np.zeros((1, npr))
    for k in range(n_steps):
        control_step(
            1,
            dt,
            coef,
            t,
            steps,
            speed,
            wind_speed,
            x_start,
            contact_x,
            table,
            grid_scale,
            rough_vals,
            rough_slopes,
            rough_x0,
            rough_dx,
            rails,
            wind_u,
            wind_dt,
            yaw_deg,
            yaw_coeff,
            half_rho,
            aero_map,
            bridge_force,
            kp,
            cp,
            cr,
            use_rate,
            static_load,
            e_map,
            mass_v,
            damp_v,
            lam,
            damp_g,
            p,
            pt,
            wm,
            a_vv_inv,
            control,
            u,
            v,
            a,
            out_phi,
            out_irr,
            out_rate,
            out_wind,
            out_gap,
            out_gap_rate,
        )
        rec_u[k] = u[0]
        rec_v[k] = v[0]
        rec_a[k] = a[0]
        rec_gap[k] = out_gap[0]
        rec_irr[k] = out_irr[0]
        rec_wind[k] = out_wind[0]

"""The scalar physics step (:func:`advance_range`: one member at a time, for batches below
SOA_MIN_MEMBERS and for the Woodbury branch) and what it shares with the structure-of-arrays
step (``_stages_soa``): the rows of ``member_nz`` and the small dense solve.

The scalar step is one loop whose sections are the stages of the structure-of-arrays step, in
the same order and with the same arithmetic (contact shapes, roughness, wind loads, external
force, Newmark step, gap signals; each named after its numpy counterpart), so that the two agree
to the bit. It is not cut into functions: every array that crosses a function boundary inside
numba's compiled code costs a reference count increment and decrement, which per substep of
one member made the step 1.5 times slower (docs/performance.md, "The kernel in stages").
"""

from __future__ import annotations

import math

import numpy as np

from ._jit import njit
from .coupled import NONZERO_GROUPS
from .levitation import MAGNET_ROWS

# Rows of member_nz (coupled.NONZERO_GROUPS, checked at import): the index lists of the
# per-member matrices the sums skip the structural zeros of.
NZ_MASS_DAMP, NZ_A_VV_INV, NZ_P, NZ_PT, NZ_WM = range(5)
assert NONZERO_GROUPS == (("mass_v", "damp_v"), ("a_vv_inv",), ("p",), ("pt",), ("wm",))

# Rows of the magnets' table (levitation.MAGNET_ROWS), constants of the compiled code, and the
# entries of the ``ems`` constants (CrossingEngine.kernel_constants).
MAG_I0 = MAGNET_ROWS.index("i0")
MAG_GAP_GAIN = MAGNET_ROWS.index("gap_gain")
MAG_RATE_GAIN = MAGNET_ROWS.index("rate_gain")
MAG_ACC_GAIN = MAGNET_ROWS.index("acc_gain")
MAG_INT_GAIN = MAGNET_ROWS.index("int_gain")
MAG_LOAD = MAGNET_ROWS.index("load")
MAG_KV = MAGNET_ROWS.index("kv")
MAG_CV = MAGNET_ROWS.index("cv")
MAG_CR = MAGNET_ROWS.index("cr")
MAG_PER_NEWTON = MAGNET_ROWS.index("current_per_newton")
MAG_CURRENT = MAGNET_ROWS.index("current")
MAG_INTEGRAL = MAGNET_ROWS.index("integral")
MAG_REMAINDER = MAGNET_ROWS.index("remainder")
MAG_SIG_GAP = MAGNET_ROWS.index("signal_gap")
MAG_SIG_RATE = MAGNET_ROWS.index("signal_rate")
MAG_SIG_ACC = MAGNET_ROWS.index("signal_acc")
MAG_SIG_GAP_RATE = MAGNET_ROWS.index("signal_gap_rate")
EMS_CONSTANTS = (
    "force_constant",
    "resistance",
    "loop_gain",
    "voltage_limit",
    "current_limit",
    "nominal_gap",
    "gap_floor",
)


@njit(cache=True, inline="always")
def advance_range(b_lo, b_hi, n_sub, vw):  # pragma: no cover - compiled
    """Advance members ``b_lo .. b_hi - 1`` ``n_sub`` physics steps under the held ``control``,
    one member at a time; ``vw``: the PHYSICS views (``_kernel._advance_range`` says what
    is updated and written).
    """
    a0, a1, a2, a3, a4, a5, a6, a7 = vw.coef
    dt, x_start, use_rate = vw.dt, vw.x_start, vw.use_rate != 0
    use_conv, slope = vw.use_conv != 0, vw.slope_table
    contact_x, rails = vw.contact_x, vw.rails
    table, grid_scale = vw.table, vw.grid_scale
    rough_vals, rough_slopes = vw.rough_vals, vw.rough_slopes
    rough_x0, rough_dx = vw.rough_x0, vw.rough_dx
    wind_u, wind_dt = vw.wind_u, vw.wind_dt
    bridge_force = vw.bridge_force
    yaw_deg, yaw_coeff = vw.yaw_deg, vw.yaw_coeff
    half_rho, aero_map, e_map = vw.half_rho, vw.aero_map, vw.e_map
    kp, cp, cr = vw.kp, vw.cp, vw.cr
    static_load, lam, damp_g = vw.static_load, vw.lam, vw.damp_g
    mass_v, damp_v, a_vv_inv = vw.mass_v, vw.damp_v, vw.a_vv_inv
    p, pt, wm = vw.p, vw.pt, vw.wm
    t, steps = vw.t, vw.steps
    speed, wind_speed = vw.speed, vw.wind_speed
    u, v, a, control = vw.u, vw.v, vw.a, vw.control
    out_phi, out_irr, out_rate = (
        vw.out_phi,
        vw.out_irr,
        vw.out_rate,
    )
    out_wind, out_gap = vw.out_wind, vw.out_gap
    out_gap_rate = vw.out_gap_rate
    e_nz, et_nz, member_nz = vw.e_nz, vw.et_nz, vw.member_nz
    magnets = vw.magnets
    nm = magnets.shape[2]
    md_nz, inv_nz = member_nz[NZ_MASS_DAMP], member_nz[NZ_A_VV_INV]
    p_nz, pt_nz = member_nz[NZ_P], member_nz[NZ_PT]
    n_dof = u.shape[1]
    npr = kp.shape[0]
    nc = npr // 2
    # The vertical magnets' columns of the table, then two per guidance pair (levitation.
    # MAGNET_ROWS): the left magnet of lateral element nc + p at column nc + p, the right one
    # ng further.
    ng = (nm - nc) // 2 if nm > nc else 0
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
                if k < nm and k < nc:  # the magnet's remainder (explicit, from the last step)
                    sv[k] = kp[k, b] * irr[k] + (control[b, k] + magnets[MAG_REMAINDER, b, k])
                elif ng > 0 and k >= nc:  # the guidance pair's: its left magnet's less its right
                    pair = magnets[MAG_REMAINDER, b, k] - magnets[MAG_REMAINDER, b, k + ng]
                    sv[k] = kp[k, b] * irr[k] + (control[b, k] + pair)
                else:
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
            if nm > 0:
                magnet_coils(b, n, phi, phr, irr, rate, vw)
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


@njit(cache=True, inline="always")
def magnet_coils(b, n, phi, phr, irr, rate, vw):  # pragma: no cover - compiled
    """The magnets of member ``b`` over one physics step, after its Newmark step
    (``MagnetBank.advance``): the gap deviation, gap rate and bogie acceleration of each
    vertical magnet at the new state (``CrossingEngine.gap_signals``), the coil and controller
    over ``ems_sub`` exact sub-steps from the signals of the last state
    (:func:`coil_substeps`), then the remainder of the magnet force that the next step adds
    (:func:`magnet_remainder`); with guidance pairs (the table's columns past the vertical
    magnets) the same for their two magnets, each in its own gap's coordinates (the left one
    at the lateral deviation d, its rate and the bogie's lateral acceleration, the right one
    at their negatives) with the guidance magnets' constants. ``phi``, ``phr``, ``irr`` and
    ``rate``: the step's contact shapes, convective rates, irregularity and its rate. The
    structure-of-arrays stage of the same name reads and writes its block's table the same
    way (the vertical magnets)."""
    u, v, a, e_map, e_nz = vw.u, vw.v, vw.a, vw.e_map, vw.e_nz
    tab, modulation = vw.magnets, vw.modulation
    n_coil, use_rate = vw.ems_sub, vw.use_rate != 0
    h = vw.dt / n_coil
    nc = e_map.shape[0] // 2
    nm = tab.shape[2]
    ng = (nm - nc) // 2 if nm > nc else 0
    # Vertical magnets j < nm - 2 ng on rows j; guidance pair p on lateral row nc + p, its
    # magnets at columns nc + p and nc + ng + p.
    for row in range(nm - ng):
        k_f, r, kc, u_max, i_max, g0, floor = vw.ems if row < nc else vw.ems_guidance
        rel = 0.0
        rel_v = 0.0
        acc = 0.0
        for ix in range(e_nz[row, 0]):
            m = e_nz[row, 1 + ix]
            rel += e_map[row, m] * u[b, n + m]
            rel_v += e_map[row, m] * v[b, n + m]
            acc += e_map[row, m] * a[b, n + m]
        for i in range(n):
            rel -= phi[row, i] * u[b, i]
            rel_v -= phi[row, i] * v[b, i] + phr[row, i] * u[b, i]
        dg1 = irr[row] - rel
        gr1 = rate[row] - rel_v
        cr1 = gr1 if use_rate else gr1 - rate[row]
        rough = rate[row]
        sides = 1 if row < nc else 2
        for side in range(sides):
            j = row if side == 0 else row + ng
            if side == 1:  # the right guidance magnet: its gap closes as the left one opens
                dg1, cr1, acc, gr1 = -dg1, -cr1, -acc, -gr1
            # The table is read and written here and the coil stepped on numbers: handing
            # arrays (or the views' tuple) to a function per magnet cost the step twice its
            # time.
            cur, q = coil_substeps(
                tab[MAG_CURRENT, b, j],
                tab[MAG_INTEGRAL, b, j],
                tab[MAG_SIG_GAP, b, j],
                dg1,
                tab[MAG_SIG_RATE, b, j],
                cr1,
                tab[MAG_SIG_ACC, b, j],
                acc,
                tab[MAG_SIG_GAP_RATE, b, j],
                gr1,
                tab[MAG_I0, b, j] + modulation[b, j],
                tab[MAG_GAP_GAIN, b, j],
                tab[MAG_RATE_GAIN, b, j],
                tab[MAG_INT_GAIN, b, j],
                tab[MAG_ACC_GAIN, b, j],
                h,
                n_coil,
                k_f,
                r,
                kc,
                u_max,
                i_max,
                g0,
                floor,
            )
            tab[MAG_CURRENT, b, j] = cur
            tab[MAG_INTEGRAL, b, j] = q
            tab[MAG_SIG_GAP, b, j] = dg1
            tab[MAG_SIG_RATE, b, j] = cr1
            tab[MAG_SIG_ACC, b, j] = acc
            tab[MAG_SIG_GAP_RATE, b, j] = gr1
            tab[MAG_REMAINDER, b, j] = magnet_remainder(
                cur,
                dg1,
                gr1,
                rough,
                tab[MAG_KV, b, j],
                tab[MAG_CV, b, j],
                tab[MAG_CR, b, j],
                tab[MAG_LOAD, b, j],
                k_f,
                g0,
                floor,
            )


# Not inlined: on numbers only, it compiles as a plain function whatever the step around it.
@njit(cache=True)
def coil_substeps(  # pragma: no cover - compiled
    cur,
    q,
    dg0,
    dg1,
    cr0,
    cr1,
    ac0,
    ac1,
    gr0,
    gr1,
    base,
    gap_gain,
    rate_gain,
    int_gain,
    acc_gain,
    h,
    n_coil,
    k_f,
    r,
    kc,
    u_max,
    i_max,
    g0,
    floor,
):
    """(current, gap integral) after ``n_coil`` exact sub-steps of ``h`` of one coil and its
    controller, the gap deviation, controller rate, bogie acceleration and gap rate linear in
    time from (dg0, cr0, ac0, gr0) to (dg1, cr1, ac1, gr1); ``base``: i0 plus the modulation.
    ``MagnetBank.advance``'s formulas in its order, operation for operation, so that the two
    agree to the bit (libm's expm1 on both)."""
    r_loop = r + kc
    two_k = 2.0 * k_f
    for ks in range(n_coil):
        theta = (ks + 0.5) / n_coil
        dg = dg0 + theta * (dg1 - dg0)
        ctrl = cr0 + theta * (cr1 - cr0)
        ab = ac0 + theta * (ac1 - ac0)
        true_rate = gr0 + theta * (gr1 - gr0)
        q_mid = q + 0.5 * h * dg
        ref = base + gap_gain * dg + rate_gain * ctrl + int_gain * q_mid
        ref -= acc_gain * ab
        ref = min(max(ref, 0.0), i_max)
        gap = max(g0 + dg, floor)
        inductance = two_k / gap
        motional = true_rate / gap
        command = r_loop * ref - kc * cur
        if abs(command) > u_max:
            alpha = (u_max if command > 0.0 else -u_max) / inductance
            beta = r / inductance - motional
        else:
            alpha = (r_loop * ref) / inductance
            beta = r_loop / inductance - motional
        x = -beta * h
        weight = 1.0 + 0.5 * x if abs(x) < 1e-8 else math.expm1(x) / x
        cur = cur + (h * (alpha - beta * cur)) * weight
        cur = min(max(cur, 0.0), i_max)
        q = q + h * dg
    return cur, q


@njit(cache=True, inline="always")
def magnet_remainder(
    cur, dg1, gr1, rough_rate, kv, cv, cr, load, k_f, g0, floor
):  # pragma: no cover - compiled
    """The magnet force k (i / g)^2 less its static load and the linear element's force at
    the new state (N, up on the bogie): what the next Newmark step adds explicitly."""
    ratio = cur / max(g0 + dg1, floor)
    linear = (kv * dg1 + cv * (gr1 - rough_rate)) + cr * rough_rate
    return (k_f * (ratio * ratio) - load) - linear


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

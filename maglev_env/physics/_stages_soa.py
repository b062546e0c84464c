"""The stages of the structure-of-arrays physics step
(:func:`~maglev_env.physics._kernel._advance_soa`): the arithmetic of the scalar stages
(``_stages``) in the same order for each member (the same results to the bit), with the members
of a block of SOA_BLOCK as the innermost loop of every operation, on (..., W) working arrays and
the block's member constants gathered from their (..., B) storage, so that the compiler
vectorises across members. The per-member look-ups (contact cells, roughness, wind, yaw
coefficients) stay scalar, lane by lane. Each stage is named after its numpy counterpart, as
the scalar one, and inlined into the step.

Stages read the PHYSICS views ``vw`` and the block's working arrays ``sw`` (:func:`soa_work`).
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np

from ._jit import njit
from ._stages import (
    MAG_ACC_GAIN,
    MAG_CR,
    MAG_CURRENT,
    MAG_CV,
    MAG_GAP_GAIN,
    MAG_I0,
    MAG_INT_GAIN,
    MAG_INTEGRAL,
    MAG_KV,
    MAG_LOAD,
    MAG_RATE_GAIN,
    MAG_REMAINDER,
    MAG_SIG_ACC,
    MAG_SIG_GAP,
    MAG_SIG_GAP_RATE,
    MAG_SIG_RATE,
    NZ_A_VV_INV,
    NZ_MASS_DAMP,
    NZ_P,
    NZ_PT,
    NZ_WM,
    coil_substeps,
    magnet_remainder,
)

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


# A block's working arrays: its state, member constants and the step's scratch, (..., W).
SoaWork = namedtuple(
    "SoaWork",
    "uu vv aa y z u_new f rhs_v kp cp cr static_load lam damp_g mass_v damp_v a_vv_inv p pt wm "
    "phi phr phi_t psi psi_t wphi_t s_mat irr rate sv gy svl ctl tmp phix fa rhs_g "
    "tn uw wt work xl sp w0 w1 src cell e_map_t wm_psi_nz s_nz mag",
)


# Inlined into the step on purpose, so that the working arrays are allocated where the lane
# loops use them, as before the stages: returned from a call, they made the step 7 % slower at
# 16 members and 2 % at 64 (likely LLVM's run-time overlap checks, which an allocation in
# sight rules out).
@njit(cache=True, error_model="numpy", inline="always")
def soa_work(vw, W):  # pragma: no cover - compiled
    """The working arrays of a block of ``W`` lanes, and the index lists of the terms of
    Wm Psi and Phi^T (Wm Psi) that are not zero by construction: wm_psi_nz[k, j] the rows of
    Psi's column j (mode j's rows) where row k of Wm is not zero; s_nz[i, j] the rows of mode i
    where (Wm Psi)[:, j] is not (an empty list: the entry is zero). Phi (and Psi) in both
    orders, rows of a primary element (npr, n, W) and rows of a mode (n, npr, W), so that each
    sum runs over contiguous (rows, W) slices; without the convective rate Psi is Phi. The
    magnets' table of the block, (rows, W, nm) (:data:`~maglev_env.physics.levitation.MAGNET_ROWS`;
    nm = 0 without them), a lane's column as a member's in the engine's table."""
    npr, nv = vw.kp.shape[0], vw.mass_v.shape[0]
    n_dof = vw.u.shape[1]
    n = n_dof - nv
    mode_rows, mode_nrows = vw.mode_rows, vw.mode_nrows
    wm_nz = vw.member_nz[NZ_WM]
    phi, phi_t = np.zeros((npr, n, W)), np.zeros((n, npr, W))
    psi_own, psi_t_own = np.zeros((npr, n, W)), np.zeros((n, npr, W))
    psi, psi_t = (psi_own, psi_t_own) if vw.use_conv != 0 else (phi, phi_t)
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
    return SoaWork(
        np.zeros((n_dof, W)),
        np.zeros((n_dof, W)),
        np.zeros((n_dof, W)),
        np.zeros((n_dof, W)),
        np.zeros((n_dof, W)),
        np.zeros((n_dof, W)),
        np.zeros((n_dof, W)),
        np.zeros((nv, W)),
        np.zeros((npr, W)),
        np.zeros((npr, W)),
        np.zeros((npr, W)),
        np.zeros((npr, W)),
        np.zeros((n, W)),
        np.zeros((n, W)),
        np.zeros((nv, nv, W)),
        np.zeros((nv, nv, W)),
        np.zeros((nv, nv, W)),
        np.zeros((npr, nv, W)),
        np.zeros((nv, npr, W)),
        np.zeros((npr, npr, W)),
        phi,
        np.zeros((npr, n, W)),
        phi_t,
        psi,
        psi_t,
        np.zeros((n, npr, W)),
        np.zeros((n, n, W)),
        np.zeros((npr, W)),
        np.zeros((npr, W)),
        np.zeros((npr, W)),
        np.zeros((npr, W)),
        np.zeros((npr, W)),
        np.zeros((npr, W)),
        np.zeros((npr, W)),
        np.zeros((npr, W)),
        np.zeros((4, W)),
        np.zeros((n, W)),
        np.zeros(W),
        np.zeros(W),
        np.zeros(W),
        np.zeros(W),
        np.zeros(W),
        np.zeros(W),
        np.zeros(W),
        np.zeros(W),
        np.zeros(W, dtype=np.int64),
        np.zeros(W, dtype=np.int64),
        np.ascontiguousarray(vw.e_map.T),  # (nv, npr): E's column m as a row
        wm_psi_nz,
        s_nz,
        np.zeros((vw.magnets.shape[0], W, vw.magnets.shape[2])),
    )


@njit(cache=True, error_model="numpy", inline="always")
def gather_block(vw, sw, b0, nl):  # pragma: no cover - compiled
    """The block of members ``b0 .. b0 + nl - 1`` into ``sw``: their clocks, speeds, state,
    held control, magnets and member constants (of the matrices, the entries the sums read
    only). Lanes past the last member of a short block repeat it (results not written back)."""
    t, speed, u, v, a, control = vw.t, vw.speed, vw.u, vw.v, vw.a, vw.control
    src, tn, sp, uu, vv, aa, ctl = sw.src, sw.tn, sw.sp, sw.uu, sw.vv, sw.aa, sw.ctl
    member_nz = vw.member_nz
    n_dof, n_b = u.shape[1], u.shape[0]
    npr, nv = vw.kp.shape[0], vw.mass_v.shape[0]
    W = src.shape[0]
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
        for r in range(vw.magnets.shape[0]):
            for j in range(vw.magnets.shape[2]):
                sw.mag[r, lane, j] = vw.magnets[r, b, j]
    _gather_lanes(sw.kp, vw.kp, b0, nl)
    _gather_lanes(sw.cp, vw.cp, b0, nl)
    _gather_lanes(sw.cr, vw.cr, b0, nl)
    _gather_lanes(sw.static_load, vw.static_load, b0, nl)
    _gather_lanes(sw.lam, vw.lam, b0, nl)
    _gather_lanes(sw.damp_g, vw.damp_g, b0, nl)
    md_nz = member_nz[NZ_MASS_DAMP]
    for dst, full in ((sw.mass_v, vw.mass_v), (sw.damp_v, vw.damp_v)):
        _gather_entries(
            dst.reshape((nv * nv, W)), full.reshape((nv * nv, n_b)), b0, nl, md_nz, nv, nv
        )
    _gather_entries(
        sw.a_vv_inv.reshape((nv * nv, W)),
        vw.a_vv_inv.reshape((nv * nv, n_b)),
        b0,
        nl,
        member_nz[NZ_A_VV_INV],
        nv,
        nv,
    )
    _gather_entries(
        sw.p.reshape((npr * nv, W)), vw.p.reshape((npr * nv, n_b)), b0, nl, member_nz[NZ_P], npr, nv
    )
    _gather_entries(
        sw.pt.reshape((nv * npr, W)),
        vw.pt.reshape((nv * npr, n_b)),
        b0,
        nl,
        member_nz[NZ_PT],
        nv,
        npr,
    )
    _gather_entries(
        sw.wm.reshape((npr * npr, W)),
        vw.wm.reshape((npr * npr, n_b)),
        b0,
        nl,
        member_nz[NZ_WM],
        npr,
        npr,
    )


@njit(cache=True, error_model="numpy", inline="always")
def contact_shapes(vw, sw):  # pragma: no cover - compiled
    """Phi (and Phi_t with the convective rate) at the lanes' positions ``sw.xl``, as the scalar
    stage: the grid cell and weights lane by lane, then the rows for all lanes at once (a zero
    weight pair off the bridge gives Phi = 0 there)."""
    table, slope, contact_x, grid_scale = vw.table, vw.slope_table, vw.contact_x, vw.grid_scale
    phi, phi_t, phr, cell, w0, w1, xl, sp = (
        sw.phi,
        sw.phi_t,
        sw.phr,
        sw.cell,
        sw.w0,
        sw.w1,
        sw.xl,
        sw.sp,
    )
    use_conv = vw.use_conv != 0
    npr, n, W = phi.shape
    nc = npr // 2
    if n == 0:
        return
    n_grid = table.shape[0]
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


@njit(cache=True, error_model="numpy", inline="always")
def roughness(vw, sw):  # pragma: no cover - compiled
    """The scalar stage's irregularity and rate (Eq. 11), lane by lane."""
    rough_vals, rough_slopes, rails, speed = vw.rough_vals, vw.rough_slopes, vw.rails, vw.speed
    contact_x, rough_x0, rough_dx = vw.contact_x, vw.rough_x0, vw.rough_dx
    irr, rate, src, xl = sw.irr, sw.rate, sw.src, sw.xl
    n_rails, nx = rough_vals.shape[1], rough_vals.shape[2]
    for lane in range(src.shape[0]):
        b = src[lane]
        x = xl[lane]
        for j in range(contact_x.shape[0]):
            s = (x + contact_x[j] - rough_x0) / rough_dx
            s = min(max(s, 0.0), nx - 1.0)
            k0 = min(int(s), nx - 2)
            w = s - k0
            rail = min(rails[j], n_rails - 1)
            irr[j, lane] = rough_vals[b, rail, k0] * (1.0 - w) + rough_vals[b, rail, k0 + 1] * w
            rate[j, lane] = speed[b] * (
                rough_slopes[b, rail, k0] * (1.0 - w) + rough_slopes[b, rail, k0 + 1] * w
            )


@njit(cache=True, error_model="numpy", inline="always")
def wind_loads(vw, sw):  # pragma: no cover - compiled
    """The scalar stage's wind at the vehicle and cabin loads (Eq. 8-9), lane by lane, and the
    bridge's modal wind forces into the bridge rows of F(t)."""
    wind_u, yaw_deg, yaw_coeff, bridge_force = vw.wind_u, vw.yaw_deg, vw.yaw_coeff, vw.bridge_force
    speed, wind_speed, wind_dt, half_rho = vw.speed, vw.wind_speed, vw.wind_dt, vw.half_rho
    src, tn, wt, uw, fa, f = sw.src, sw.tn, sw.wt, sw.uw, sw.fa, sw.f
    nt, ny = wind_u.shape[1], yaw_deg.shape[0]
    n = sw.phi.shape[1]
    for lane in range(src.shape[0]):
        b = src[lane]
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
                bridge_force[b, i0, i] * (1.0 - wt[lane]) + bridge_force[b, i0 + 1, i] * wt[lane]
            )


@njit(cache=True, error_model="numpy", inline="always")
def external_force(vw, sw):  # pragma: no cover - compiled
    """The scalar stage's loads on the primary elements and F(t) (Eq. 10, B.1), the sums over
    Phi and E on their non-zero rows only; the magnets' remainders (from the last step) join
    the held control of their vertical elements, as there."""
    mode_rows, mode_nrows, et_nz, aero_map = vw.mode_rows, vw.mode_nrows, vw.et_nz, vw.aero_map
    kp_b, cr_b, sl_b, irr, rate, ctl = sw.kp, sw.cr, sw.static_load, sw.irr, sw.rate, sw.ctl
    sv, svl, f, fa, phi_t, e_map_t = sw.sv, sw.svl, sw.f, sw.fa, sw.phi_t, sw.e_map_t
    npr, n, W = sw.phi.shape
    nv = aero_map.shape[0]
    use_rate = vw.use_rate != 0
    mag = sw.mag
    nm = mag.shape[2]
    nc = npr // 2
    ng = (nm - nc) // 2 if nm > nc else 0  # guidance pairs (the scalar stage's columns)
    for k in range(npr):
        if k < nm and k < nc:
            for lane in range(W):
                sv[k, lane] = kp_b[k, lane] * irr[k, lane] + (
                    ctl[k, lane] + mag[MAG_REMAINDER, lane, k]
                )
        elif ng > 0 and k >= nc:  # the guidance pair's: its left magnet's less its right
            for lane in range(W):
                pair = mag[MAG_REMAINDER, lane, k] - mag[MAG_REMAINDER, lane, k + ng]
                sv[k, lane] = kp_b[k, lane] * irr[k, lane] + (ctl[k, lane] + pair)
        else:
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


@njit(cache=True, error_model="numpy", inline="always")
def newmark_step(vw, sw):  # pragma: no cover - compiled
    """The scalar stage's Newmark step (CoupledSystem.step) for the block's lanes, the bridge
    block by the direct n x n solve (n < npr: ``_soa_applies``)."""
    a0, a1, a2, a3, a4, a5, a6, a7 = vw.coef
    e_map, e_nz, et_nz, member_nz = vw.e_map, vw.e_nz, vw.et_nz, vw.member_nz
    mode_rows, mode_nrows = vw.mode_rows, vw.mode_nrows
    row_modes, row_nmodes = vw.row_modes, vw.row_nmodes
    md_nz, inv_nz = member_nz[NZ_MASS_DAMP], member_nz[NZ_A_VV_INV]
    p_nz, pt_nz = member_nz[NZ_P], member_nz[NZ_PT]
    uu, vv, aa, y, z, u_new, f, rhs_v = sw.uu, sw.vv, sw.aa, sw.y, sw.z, sw.u_new, sw.f, sw.rhs_v
    kp_b, cp_b, lam_b, damp_g_b = sw.kp, sw.cp, sw.lam, sw.damp_g
    mass_v_b, damp_v_b, a_vv_inv_b, p_b, pt_b, wm_b = (
        sw.mass_v,
        sw.damp_v,
        sw.a_vv_inv,
        sw.p,
        sw.pt,
        sw.wm,
    )
    phi, phr, phi_t, psi, psi_t = sw.phi, sw.phr, sw.phi_t, sw.psi, sw.psi_t
    wphi_t, s_mat, gy, tmp, phix, rhs_g, work = (
        sw.wphi_t,
        sw.s_mat,
        sw.gy,
        sw.tmp,
        sw.phix,
        sw.rhs_g,
        sw.work,
    )
    e_map_t, wm_psi_nz, s_nz = sw.e_map_t, sw.wm_psi_nz, sw.s_nz
    npr, n, W = phi.shape
    n_dof = uu.shape[0]
    nv = n_dof - n
    if vw.use_conv != 0:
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
            a_new = a0 * (u_new[i, lane] - uu[i, lane]) - a2 * vv[i, lane] - a3 * aa[i, lane]
            vv[i, lane] += a6 * aa[i, lane] + a7 * a_new
            aa[i, lane] = a_new
            uu[i, lane] = u_new[i, lane]


@njit(cache=True, error_model="numpy", inline="always")
def magnet_coils(vw, sw):  # pragma: no cover - compiled
    """The scalar stage's magnets after the Newmark step, lane by lane: each vertical magnet's
    gap deviation, gap rate and bogie acceleration at the new state (the same sums in the same
    order), ``_stages.coil_substeps`` and ``_stages.magnet_remainder`` on the block's table,
    then each guidance pair's two magnets in their own gaps' coordinates on the guidance
    constants, as there. Scalar on purpose: the coil's sub-steps are a recurrence per magnet,
    and a vectorised expm1 (numba's with Intel's SVML) need not be the C library's that the
    scalar step and the numpy path call. The vertical magnets' loop is kept apart from the
    pairs' (one loop over both measured 5 % slower at 64 members without the pairs)."""
    e_map, e_nz, modulation = vw.e_map, vw.e_nz, vw.modulation
    uu, vv, aa, phi, phr = sw.uu, sw.vv, sw.aa, sw.phi, sw.phr
    irr, rate, src, tab = sw.irr, sw.rate, sw.src, sw.mag
    nm = tab.shape[2]
    if nm == 0:
        return
    n_coil, use_rate = vw.ems_sub, vw.use_rate != 0
    h = vw.dt / n_coil
    n = phi.shape[1]
    nc = e_map.shape[0] // 2
    ng = (nm - nc) // 2 if nm > nc else 0
    k_f, r, kc, u_max, i_max, g0, floor = vw.ems
    for lane in range(src.shape[0]):
        b = src[lane]
        for j in range(nm - 2 * ng):
            rel = 0.0
            rel_v = 0.0
            acc = 0.0
            for ix in range(e_nz[j, 0]):
                m = e_nz[j, 1 + ix]
                rel += e_map[j, m] * uu[n + m, lane]
                rel_v += e_map[j, m] * vv[n + m, lane]
                acc += e_map[j, m] * aa[n + m, lane]
            for i in range(n):
                rel -= phi[j, i, lane] * uu[i, lane]
                rel_v -= phi[j, i, lane] * vv[i, lane] + phr[j, i, lane] * uu[i, lane]
            dg1 = irr[j, lane] - rel
            gr1 = rate[j, lane] - rel_v
            cr1 = gr1 if use_rate else gr1 - rate[j, lane]
            cur, q = coil_substeps(
                tab[MAG_CURRENT, lane, j],
                tab[MAG_INTEGRAL, lane, j],
                tab[MAG_SIG_GAP, lane, j],
                dg1,
                tab[MAG_SIG_RATE, lane, j],
                cr1,
                tab[MAG_SIG_ACC, lane, j],
                acc,
                tab[MAG_SIG_GAP_RATE, lane, j],
                gr1,
                tab[MAG_I0, lane, j] + modulation[b, j],
                tab[MAG_GAP_GAIN, lane, j],
                tab[MAG_RATE_GAIN, lane, j],
                tab[MAG_INT_GAIN, lane, j],
                tab[MAG_ACC_GAIN, lane, j],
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
            tab[MAG_CURRENT, lane, j] = cur
            tab[MAG_INTEGRAL, lane, j] = q
            tab[MAG_SIG_GAP, lane, j] = dg1
            tab[MAG_SIG_RATE, lane, j] = cr1
            tab[MAG_SIG_ACC, lane, j] = acc
            tab[MAG_SIG_GAP_RATE, lane, j] = gr1
            tab[MAG_REMAINDER, lane, j] = magnet_remainder(
                cur,
                dg1,
                gr1,
                rate[j, lane],
                tab[MAG_KV, lane, j],
                tab[MAG_CV, lane, j],
                tab[MAG_CR, lane, j],
                tab[MAG_LOAD, lane, j],
                k_f,
                g0,
                floor,
            )
    if ng == 0:
        return
    gk_f, gr, gkc, gu_max, gi_max, gg0, gfloor = vw.ems_guidance
    for lane in range(src.shape[0]):
        b = src[lane]
        for row in range(nc, nc + ng):
            rel = 0.0
            rel_v = 0.0
            acc = 0.0
            for ix in range(e_nz[row, 0]):
                m = e_nz[row, 1 + ix]
                rel += e_map[row, m] * uu[n + m, lane]
                rel_v += e_map[row, m] * vv[n + m, lane]
                acc += e_map[row, m] * aa[n + m, lane]
            for i in range(n):
                rel -= phi[row, i, lane] * uu[i, lane]
                rel_v -= phi[row, i, lane] * vv[i, lane] + phr[row, i, lane] * uu[i, lane]
            dg1 = irr[row, lane] - rel
            gr1 = rate[row, lane] - rel_v
            cr1 = gr1 if use_rate else gr1 - rate[row, lane]
            rough = rate[row, lane]
            for side in range(2):
                j = row if side == 0 else row + ng
                if side == 1:  # the right guidance magnet (the scalar stage's)
                    dg1, cr1, acc, gr1 = -dg1, -cr1, -acc, -gr1
                cur, q = coil_substeps(
                    tab[MAG_CURRENT, lane, j],
                    tab[MAG_INTEGRAL, lane, j],
                    tab[MAG_SIG_GAP, lane, j],
                    dg1,
                    tab[MAG_SIG_RATE, lane, j],
                    cr1,
                    tab[MAG_SIG_ACC, lane, j],
                    acc,
                    tab[MAG_SIG_GAP_RATE, lane, j],
                    gr1,
                    tab[MAG_I0, lane, j] + modulation[b, j],
                    tab[MAG_GAP_GAIN, lane, j],
                    tab[MAG_RATE_GAIN, lane, j],
                    tab[MAG_INT_GAIN, lane, j],
                    tab[MAG_ACC_GAIN, lane, j],
                    h,
                    n_coil,
                    gk_f,
                    gr,
                    gkc,
                    gu_max,
                    gi_max,
                    gg0,
                    gfloor,
                )
                tab[MAG_CURRENT, lane, j] = cur
                tab[MAG_INTEGRAL, lane, j] = q
                tab[MAG_SIG_GAP, lane, j] = dg1
                tab[MAG_SIG_RATE, lane, j] = cr1
                tab[MAG_SIG_ACC, lane, j] = acc
                tab[MAG_SIG_GAP_RATE, lane, j] = gr1
                tab[MAG_REMAINDER, lane, j] = magnet_remainder(
                    cur,
                    dg1,
                    gr1,
                    rough,
                    tab[MAG_KV, lane, j],
                    tab[MAG_CV, lane, j],
                    tab[MAG_CR, lane, j],
                    tab[MAG_LOAD, lane, j],
                    gk_f,
                    gg0,
                    gfloor,
                )


@njit(cache=True, error_model="numpy", inline="always")
def gap_signals(vw, sw, b0, nl, n_sub):  # pragma: no cover - compiled
    """The block's first ``nl`` lanes back: clocks, step counts (``n_sub`` more), state and
    magnets, the inputs at the final time and the gap signals, as the scalar stage."""
    t, steps, u, v, a, e_map = vw.t, vw.steps, vw.u, vw.v, vw.a, vw.e_map
    out_phi, out_irr, out_rate = vw.out_phi, vw.out_irr, vw.out_rate
    out_wind, out_gap, out_gap_rate = vw.out_wind, vw.out_gap, vw.out_gap_rate
    uu, vv, aa, phi, phr, irr, rate = sw.uu, sw.vv, sw.aa, sw.phi, sw.phr, sw.irr, sw.rate
    npr, n = phi.shape[0], phi.shape[1]
    n_dof = uu.shape[0]
    nv = n_dof - n
    for lane in range(nl):
        b = b0 + lane
        t[b] = sw.tn[lane]
        steps[b] += n_sub
        for i in range(n_dof):
            u[b, i] = uu[i, lane]
            v[b, i] = vv[i, lane]
            a[b, i] = aa[i, lane]
        for r in range(vw.magnets.shape[0]):
            for j in range(vw.magnets.shape[2]):
                vw.magnets[r, b, j] = sw.mag[r, lane, j]
        for k in range(npr):
            for i in range(n):
                out_phi[b, k, i] = phi[k, i, lane]
            out_irr[b, k] = irr[k, lane]
            out_rate[b, k] = rate[k, lane]
        out_wind[b] = sw.uw[lane]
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

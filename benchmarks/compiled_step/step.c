/* The structure-of-arrays substeps of maglev_env.physics._kernel._advance_soa, written in C.

   A measurement, not part of the package: benchmarks/compiled_step/compare.py builds it with the
   system's C compiler, checks that it gives numba's results to the bit on a vector env's state and
   times the two. The arithmetic is _advance_soa's, operation for operation and in the same order
   (no contraction into fused multiply-adds: -ffp-contract=off), with the lanes of a block a
   compile-time constant (LANES) and the operands of the sums declared restrict (free of
   aliases), which numba cannot express; the member constants are read in place, a block's lanes
   being contiguous in their (..., B) storage, where numba gathers them into the block.
   Limits of the prototype: the direct n x n branch only (n < npr); at least one substep; at most
   MX degrees of freedom, primary elements and modes; a batch that is a multiple of LANES; finite
   states (fmin and fmax drop a NaN where numba's min and max keep it); one thread (the scratch
   is static). With -DPROFILE the time-stamp counter is summed per part of the step into T[]
   (x86-64 only). */
#include <math.h>
#include <stdint.h>
#include <string.h>
#ifndef LANES
#define LANES 64
#endif
#define L LANES
#define MX 32
#ifdef PROFILE
#include <x86intrin.h>
unsigned long long T[16];
#define TICK(i) { unsigned long long _n = __rdtsc(); T[i] += _n - _t; _t = _n; }
#define TSTART unsigned long long _t = __rdtsc();
#else
#define TICK(i)
#define TSTART
#endif
typedef int64_t I;
typedef struct {
  I n_sub, B, n, nv, npr, nc, n_grid, n_rails, nx, nt, ny, use_rate, use_conv, nz_w, nz_w1;
  double coef[8];
  double dt, x_start, grid_scale, rough_x0, rough_dx, wind_dt, half_rho;
  const double *contact_x, *table, *slope, *rough_vals, *rough_slopes, *wind_u, *bridge_force,
      *yaw_deg, *yaw_coeff, *aero_map, *e_map, *kp, *cp, *cr, *static_load, *lam, *damp_g,
      *mass_v, *damp_v, *a_vv_inv, *p, *pt, *wm, *speed, *wind_speed, *control;
  double *t, *u, *v, *a, *out_phi, *out_irr, *out_rate, *out_wind, *out_gap, *out_gap_rate;
  I *steps;
  const I *rails, *mode_rows, *mode_nrows, *row_modes, *row_nmodes, *e_nz, *et_nz, *member_nz;
} Args;

/* acc += sign * sum_r x[r] y[r] over rows[:nr], 4 rows a pass (as _acc_dot_rows) */
static inline void dot_rows(double *restrict acc, const double *restrict x, I xs,
                            const double *restrict y, I ys, const I *rows, I nr, double sign) {
  I q = 0;
  if (sign > 0) {
    for (; q + 4 <= nr; q += 4) {
      const double *x0 = x + rows[q] * xs, *x1 = x + rows[q + 1] * xs, *x2 = x + rows[q + 2] * xs,
                   *x3 = x + rows[q + 3] * xs;
      const double *y0 = y + rows[q] * ys, *y1 = y + rows[q + 1] * ys, *y2 = y + rows[q + 2] * ys,
                   *y3 = y + rows[q + 3] * ys;
      for (int l = 0; l < L; l++)
        acc[l] = (((acc[l] + x0[l] * y0[l]) + x1[l] * y1[l]) + x2[l] * y2[l]) + x3[l] * y3[l];
    }
    for (; q < nr; q++) {
      const double *x0 = x + rows[q] * xs, *y0 = y + rows[q] * ys;
      for (int l = 0; l < L; l++) acc[l] += x0[l] * y0[l];
    }
  } else {
    for (; q + 4 <= nr; q += 4) {
      const double *x0 = x + rows[q] * xs, *x1 = x + rows[q + 1] * xs, *x2 = x + rows[q + 2] * xs,
                   *x3 = x + rows[q + 3] * xs;
      const double *y0 = y + rows[q] * ys, *y1 = y + rows[q + 1] * ys, *y2 = y + rows[q + 2] * ys,
                   *y3 = y + rows[q + 3] * ys;
      for (int l = 0; l < L; l++)
        acc[l] = (((acc[l] - x0[l] * y0[l]) - x1[l] * y1[l]) - x2[l] * y2[l]) - x3[l] * y3[l];
    }
    for (; q < nr; q++) {
      const double *x0 = x + rows[q] * xs, *y0 = y + rows[q] * ys;
      for (int l = 0; l < L; l++) acc[l] -= x0[l] * y0[l];
    }
  }
}
/* acc += sum_r x[first + r] coef[r] over nz's entries (as _acc_scaled_rows) */
static inline void scaled_rows(double *restrict acc, const double (*restrict x)[L],
                               const double *coef, I cs, const I *nz, I first) {
  I nr = nz[0], q = 1;
  for (; q + 4 <= nr + 1; q += 4) {
    I r0 = nz[q], r1 = nz[q + 1], r2 = nz[q + 2], r3 = nz[q + 3];
    double c0 = coef[r0 * cs], c1 = coef[r1 * cs], c2 = coef[r2 * cs], c3 = coef[r3 * cs];
    const double *x0 = x[first + r0], *x1 = x[first + r1], *x2 = x[first + r2], *x3 = x[first + r3];
    for (int l = 0; l < L; l++)
      acc[l] = (((acc[l] + x0[l] * c0) + x1[l] * c1) + x2[l] * c2) + x3[l] * c3;
  }
  for (; q < nr + 1; q++) {
    I r0 = nz[q];
    double c0 = coef[r0 * cs];
    const double *x0 = x[first + r0];
    for (int l = 0; l < L; l++) acc[l] += x0[l] * c0;
  }
}

/* n_sub substeps of every member (the PHYSICS arguments, as _advance_soa). */
void advance(const Args *A) {
  const double *c = A->coef;
  double a0 = c[0], a1 = c[1], a2 = c[2], a3 = c[3], a4 = c[4], a5 = c[5], a6 = c[6], a7 = c[7];
  I B = A->B, n = A->n, nv = A->nv, npr = A->npr, nc = A->nc, nd = n + nv;
  I ng = A->n_grid, nx = A->nx, nt = A->nt, ny = A->ny, nr_ = A->n_rails;
  I W1 = A->nz_w1, GS = A->nz_w * A->nz_w1;
  const I *md_nz = A->member_nz, *inv_nz = A->member_nz + GS, *p_nz = A->member_nz + 2 * GS,
          *pt_nz = A->member_nz + 3 * GS, *wm_nz = A->member_nz + 4 * GS;
  static double uu[MX][L], vv[MX][L], aa[MX][L], y[MX][L], z[MX][L], un[MX][L], f[MX][L],
      rhs_v[MX][L], phi[MX][MX][L], phi_t[MX][MX][L], phr[MX][MX][L], psib[MX][MX][L],
      psitb[MX][MX][L], wphi_t[MX][MX][L], s[MX][MX][L], irr[MX][L], rate[MX][L], sv[MX][L],
      svl[MX][L], gy[MX][L], ctl[MX][L], tmp[MX][L], phix[MX][L], fa[4][L], rhs_g[MX][L];
  static I wm_psi_nz[MX][MX][MX + 1], s_nz[MX][MX][MX + 1];
  if (!A->use_conv) /* the gap rate reads Phi_t, zero without the convective rate */
    for (I k = 0; k < npr; k++) for (I i = 0; i < n; i++) memset(phr[k][i], 0, sizeof phr[k][i]);
  double(*psi)[MX][L] = A->use_conv ? psib : phi;
  double(*psi_t)[MX][L] = A->use_conv ? psitb : phi_t;
  /* index lists of Wm Psi and Phi^T Wm Psi, as in _advance_soa */
  for (I k = 0; k < npr; k++) {
    char in_row[MX] = {0};
    for (I q = 0; q < wm_nz[k * W1]; q++) in_row[wm_nz[k * W1 + 1 + q]] = 1;
    for (I j = 0; j < n; j++) {
      I cnt = 0;
      for (I q = 0; q < A->mode_nrows[j]; q++)
        if (in_row[A->mode_rows[j * npr + q]]) wm_psi_nz[k][j][++cnt] = A->mode_rows[j * npr + q];
      wm_psi_nz[k][j][0] = cnt;
    }
  }
  for (I i = 0; i < n; i++)
    for (I j = 0; j < n; j++) {
      I cnt = 0;
      for (I q = 0; q < A->mode_nrows[i]; q++) {
        I k = A->mode_rows[i * npr + q];
        if (wm_psi_nz[k][j][0] > 0) s_nz[i][j][++cnt] = k;
      }
      s_nz[i][j][0] = cnt;
    }
  for (I b0 = 0; b0 < B; b0 += L) {
    double tn[L], sp[L], xl[L], w0[L], w1[L], uw[L], wt[L], work[L];
    I cell[L];
    for (int l = 0; l < L; l++) {
      I b = b0 + l;
      tn[l] = A->t[b]; sp[l] = A->speed[b];
      for (I i = 0; i < nd; i++) { uu[i][l] = A->u[b * nd + i]; vv[i][l] = A->v[b * nd + i]; aa[i][l] = A->a[b * nd + i]; }
      for (I k = 0; k < npr; k++) ctl[k][l] = A->control[b * npr + k];
    }
#define MB(arr, e) (A->arr + (e) * B + b0) /* a member constant's row e, the block's lanes */
    for (I sub = 0; sub < A->n_sub; sub++) {
      for (int l = 0; l < L; l++) { tn[l] = tn[l] + A->dt; xl[l] = A->x_start + sp[l] * tn[l]; }
      TSTART
      if (n > 0) {
        for (I j = 0; j < nc; j++) {
          for (int l = 0; l < L; l++) {
            double ss = (xl[l] + A->contact_x[j]) * A->grid_scale;
            if (ss >= 0.0 && ss <= ng - 1) {
              I i0 = (I)ss; if (i0 > ng - 2) i0 = ng - 2;
              double w = ss - i0; cell[l] = i0; w0[l] = 1.0 - w; w1[l] = w;
            } else { cell[l] = 0; w0[l] = w1[l] = 0.0; }
          }
          for (I r = 0; r < 2; r++) {
            I k = r * nc + j;
            for (I i = 0; i < n; i++) {
              for (int l = 0; l < L; l++) {
                I o = ((cell[l] * nc + j) * 2 + r) * n + i, o1 = o + nc * 2 * n;
                double val = A->table[o] * w0[l] + A->table[o1] * w1[l];
                phi[k][i][l] = val; phi_t[i][k][l] = val;
              }
              if (A->use_conv)
                for (int l = 0; l < L; l++) {
                  I o = ((cell[l] * nc + j) * 2 + r) * n + i, o1 = o + nc * 2 * n;
                  phr[k][i][l] = sp[l] * (A->slope[o] * w0[l] + A->slope[o1] * w1[l]);
                }
            }
          }
        }
      }
      TICK(0)
      for (int l = 0; l < L; l++) {
        I b = b0 + l;
        double x = xl[l];
        for (I j = 0; j < nc; j++) {
          double ss = (x + A->contact_x[j] - A->rough_x0) / A->rough_dx;
          ss = fmin(fmax(ss, 0.0), nx - 1.0);
          I k0 = (I)ss; if (k0 > nx - 2) k0 = nx - 2;
          double w = ss - k0;
          I rail = A->rails[j] < nr_ - 1 ? A->rails[j] : nr_ - 1;
          const double *rv = A->rough_vals + (b * nr_ + rail) * nx, *rs = A->rough_slopes + (b * nr_ + rail) * nx;
          irr[j][l] = rv[k0] * (1.0 - w) + rv[k0 + 1] * w;
          rate[j][l] = A->speed[b] * (rs[k0] * (1.0 - w) + rs[k0 + 1] * w);
        }
        double st = fmin(fmax(tn[l] / A->wind_dt, 0.0), nt - 1.0);
        I i0 = (I)st; if (i0 > nt - 2) i0 = nt - 2;
        wt[l] = st - i0;
        uw[l] = A->wind_u[b * nt + i0] * (1.0 - wt[l]) + A->wind_u[b * nt + i0 + 1] * wt[l];
        double cw = A->wind_speed[b] + uw[l];
        double vr2 = cw * cw + A->speed[b] * A->speed[b];
        double yaw = atan2(fabs(cw), A->speed[b]) * (180.0 / M_PI);
        I iy = 0;
        while (iy < ny - 2 && A->yaw_deg[iy + 1] <= yaw) iy++;
        double wy = (yaw - A->yaw_deg[iy]) / (A->yaw_deg[iy + 1] - A->yaw_deg[iy]);
        double sign = cw < 0.0 ? -1.0 : 1.0;
        for (int cc = 0; cc < 4; cc++) {
          double cf = A->yaw_coeff[iy * 4 + cc] * (1.0 - wy) + A->yaw_coeff[(iy + 1) * 4 + cc] * wy;
          fa[cc][l] = A->half_rho * vr2 * cf * (cc == 1 ? 1.0 : sign);
        }
        for (I i = 0; i < n; i++)
          f[i][l] = A->bridge_force[(b * nt + i0) * n + i] * (1.0 - wt[l]) + A->bridge_force[(b * nt + i0 + 1) * n + i] * wt[l];
      }
      TICK(1)
      for (I k = 0; k < npr; k++) {
        const double *kp = MB(kp, k), *cr = MB(cr, k), *sl = MB(static_load, k);
        for (int l = 0; l < L; l++) sv[k][l] = kp[l] * irr[k][l] + ctl[k][l];
        if (A->use_rate) for (int l = 0; l < L; l++) sv[k][l] += cr[l] * rate[k][l];
        for (int l = 0; l < L; l++) svl[k][l] = sv[k][l] + sl[l];
      }
      for (I i = 0; i < n; i++) dot_rows(f[i], phi_t[i][0], L, svl[0], L, A->mode_rows + i * npr, A->mode_nrows[i], -1.0);
      for (I m = 0; m < nv; m++) {
        double *fm = f[n + m];
        for (int l = 0; l < L; l++) fm[l] = 0.0;
        scaled_rows(fm, sv, A->e_map + m, nv, A->et_nz + m * (npr + 1), 0);
        for (int cc = 0; cc < 4; cc++) { double c0 = A->aero_map[m * 4 + cc]; for (int l = 0; l < L; l++) fm[l] += fa[cc][l] * c0; }
      }
      TICK(2)
      if (A->use_conv)
        for (I k = 0; k < npr; k++) {
          const double *cp = MB(cp, k), *kp = MB(kp, k);
          for (int l = 0; l < L; l++) work[l] = cp[l] / (kp[l] + a1 * cp[l]);
          for (I i = 0; i < n; i++) for (int l = 0; l < L; l++) { double val = phi[k][i][l] + work[l] * phr[k][i][l]; psi[k][i][l] = val; psi_t[i][k][l] = val; }
        }
      for (I i = 0; i < nd; i++) for (int l = 0; l < L; l++) {
        y[i][l] = a1 * uu[i][l] + a4 * vv[i][l] + a5 * aa[i][l];
        z[i][l] = a0 * uu[i][l] + a2 * vv[i][l] + a3 * aa[i][l];
      }
      for (I k = 0; k < npr; k++) {
        for (int l = 0; l < L; l++) work[l] = 0.0;
        scaled_rows(work, y, A->e_map + k * nv, 1, A->e_nz + k * (nv + 1), n);
        dot_rows(work, phi[k][0], L, y[0], L, A->row_modes + k * n, A->row_nmodes[k], -1.0);
        const double *cp = MB(cp, k);
        for (int l = 0; l < L; l++) gy[k][l] = cp[l] * work[l];
      }
      for (I m = 0; m < nv; m++) {
        for (int l = 0; l < L; l++) rhs_v[m][l] = f[n + m][l];
        const I *nz = md_nz + m * W1; I nr = nz[0], q = 1;
        for (; q + 2 <= nr + 1; q += 2) {
          I r0 = nz[q], r1 = nz[q + 1];
          const double *m0 = MB(mass_v, m * nv + r0), *m1 = MB(mass_v, m * nv + r1), *d0 = MB(damp_v, m * nv + r0), *d1 = MB(damp_v, m * nv + r1);
          for (int l = 0; l < L; l++)
            rhs_v[m][l] = (rhs_v[m][l] + (m0[l] * z[n + r0][l] + d0[l] * y[n + r0][l])) + (m1[l] * z[n + r1][l] + d1[l] * y[n + r1][l]);
        }
        for (; q < nr + 1; q++) {
          I r0 = nz[q];
          const double *m0 = MB(mass_v, m * nv + r0), *d0 = MB(damp_v, m * nv + r0);
          for (int l = 0; l < L; l++) rhs_v[m][l] += m0[l] * z[n + r0][l] + d0[l] * y[n + r0][l];
        }
        scaled_rows(rhs_v[m], gy, A->e_map + m, nv, A->et_nz + m * (npr + 1), 0);
      }
      TICK(3)
      if (n > 0) {
        for (I k = 0; k < npr; k++) {
          for (int l = 0; l < L; l++) work[l] = 0.0;
          dot_rows(work, MB(p, k * nv), B, rhs_v[0], L, p_nz + k * W1 + 1, p_nz[k * W1], 1.0);
          for (int l = 0; l < L; l++) tmp[k][l] = work[l] - gy[k][l];
        }
        for (I i = 0; i < n; i++) {
          const double *dg = MB(damp_g, i);
          for (int l = 0; l < L; l++) rhs_g[i][l] = f[i][l] + z[i][l] + dg[l] * y[i][l];
          dot_rows(rhs_g[i], phi_t[i][0], L, tmp[0], L, A->mode_rows + i * npr, A->mode_nrows[i], 1.0);
        }
        TICK(4)
        for (I k = 0; k < npr; k++)
          for (I j = 0; j < n; j++) {
            for (int l = 0; l < L; l++) work[l] = 0.0;
            const I *nz = wm_psi_nz[k][j];
            dot_rows(work, MB(wm, k * npr), B, psi_t[j][0], L, nz + 1, nz[0], 1.0);
            for (int l = 0; l < L; l++) wphi_t[j][k][l] = work[l];
          }
        for (I i = 0; i < n; i++)
          for (I j = 0; j < n; j++) {
            const double *lam = MB(lam, i);
            for (int l = 0; l < L; l++) s[i][j][l] = i == j ? lam[l] : 0.0;
            const I *nz = s_nz[i][j];
            dot_rows(s[i][j], phi_t[i][0], L, wphi_t[j][0], L, nz + 1, nz[0], 1.0);
          }
        TICK(5)
        /* _solve_small_soa */
        for (I k = 0; k < n; k++) {
          for (int l = 0; l < L; l++) {
            I pv = k; double big = fabs(s[k][k][l]);
            for (I i = k + 1; i < n; i++) if (fabs(s[i][k][l]) > big) { big = fabs(s[i][k][l]); pv = i; }
            if (pv != k) {
              for (I j = 0; j < n; j++) { double tt = s[k][j][l]; s[k][j][l] = s[pv][j][l]; s[pv][j][l] = tt; }
              double tt = rhs_g[k][l]; rhs_g[k][l] = rhs_g[pv][l]; rhs_g[pv][l] = tt;
            }
          }
          for (I i = k + 1; i < n; i++) {
            for (int l = 0; l < L; l++) work[l] = s[i][k][l] / s[k][k][l];
            for (I j = k; j < n; j++) for (int l = 0; l < L; l++) s[i][j][l] -= work[l] * s[k][j][l];
            for (int l = 0; l < L; l++) rhs_g[i][l] -= work[l] * rhs_g[k][l];
          }
        }
        for (I k = n - 1; k >= 0; k--) {
          for (int l = 0; l < L; l++) work[l] = rhs_g[k][l];
          for (I j = k + 1; j < n; j++) for (int l = 0; l < L; l++) work[l] -= s[k][j][l] * rhs_g[j][l];
          for (int l = 0; l < L; l++) rhs_g[k][l] = work[l] / s[k][k][l];
        }
        TICK(6)
        for (I i = 0; i < n; i++) for (int l = 0; l < L; l++) un[i][l] = rhs_g[i][l];
        for (I k = 0; k < npr; k++) {
          for (int l = 0; l < L; l++) phix[k][l] = 0.0;
          dot_rows(phix[k], psi[k][0], L, un[0], L, A->row_modes + k * n, A->row_nmodes[k], 1.0);
        }
      }
      for (I m = 0; m < nv; m++) {
        double *um = un[n + m];
        for (int l = 0; l < L; l++) um[l] = 0.0;
        dot_rows(um, MB(a_vv_inv, m * nv), B, rhs_v[0], L, inv_nz + m * W1 + 1, inv_nz[m * W1], 1.0);
        if (n > 0) dot_rows(um, MB(pt, m * npr), B, phix[0], L, pt_nz + m * W1 + 1, pt_nz[m * W1], 1.0);
      }
      TICK(7)
      for (I i = 0; i < nd; i++) for (int l = 0; l < L; l++) {
        double an = a0 * (un[i][l] - uu[i][l]) - a2 * vv[i][l] - a3 * aa[i][l];
        vv[i][l] += a6 * aa[i][l] + a7 * an;
        aa[i][l] = an; uu[i][l] = un[i][l];
      }
      TICK(8)
    }
    for (int l = 0; l < L; l++) {
      I b = b0 + l;
      A->t[b] = tn[l]; A->steps[b] += A->n_sub;
      for (I i = 0; i < nd; i++) { A->u[b * nd + i] = uu[i][l]; A->v[b * nd + i] = vv[i][l]; A->a[b * nd + i] = aa[i][l]; }
      for (I k = 0; k < npr; k++) {
        for (I i = 0; i < n; i++) A->out_phi[(b * npr + k) * n + i] = phi[k][i][l];
        A->out_irr[b * npr + k] = irr[k][l]; A->out_rate[b * npr + k] = rate[k][l];
      }
      A->out_wind[b] = uw[l];
      for (I k = 0; k < npr; k++) {
        double rel = 0.0, rel_v = 0.0;
        for (I m = 0; m < nv; m++) { rel += A->e_map[k * nv + m] * uu[n + m][l]; rel_v += A->e_map[k * nv + m] * vv[n + m][l]; }
        for (I i = 0; i < n; i++) { rel -= phi[k][i][l] * uu[i][l]; rel_v -= phi[k][i][l] * vv[i][l] + phr[k][i][l] * uu[i][l]; }
        A->out_gap[b * npr + k] = irr[k][l] - rel; A->out_gap_rate[b * npr + k] = rate[k][l] - rel_v;
      }
    }
  }
}

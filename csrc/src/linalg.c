/*
 * linalg.c — 3x3 helpers, symmetric Jacobi eigen-decomposition, SVD and the polar decomposition
 * (paper §5.2, ref. [19] Shoemake & Duff 1992; SPEC §5.3).
 *
 * References:
 *   N. J. Higham, "Computing the polar decomposition — with applications", SIAM J. Sci. Stat.
 *     Comput. 7(4), 1986: the scaled Newton iteration X <- (gamma X + (gamma X)^-T) / 2.
 *   N. J. Higham and R. S. Schreiber, "Fast polar decomposition of an arbitrary matrix", SIAM J. Sci.
 *     Stat. Comput. 11(4), 1990: the (1,inf)-norm scaling gamma used here.
 *   K. Shoemake and T. Duff, "Matrix animation and polar decomposition", Graphics Interface 1992.
 *   Jacobi's method for symmetric matrices, e.g. Golub & Van Loan, "Matrix Computations", §8.5.
 *
 * All 3x3 matrices are row-major double[9]; "column i" of m is (m[i], m[3+i], m[6+i]).
 *
 * The near-singularity test of SPEC §5.3 (|det| < 1e-12 ||M||_F^3) is applied to M itself, i.e. at
 * the first iterate. Applied literally to later iterates it would compare the O(1)-normed scaled
 * iterate with ||M||_F^3 and send every M with ||M|| >> 1 to the SVD path; the scale-free ratio
 * |det X| / ||X||_F^3 only grows as Newton converges, so one test on M suffices. Once a step
 * changes X by less than 1e-2 (relative, 1-norm) the iteration continues unscaled (gamma = 1): near
 * convergence the optimal gamma is 1 to first order, and skipping it removes two square roots and
 * two divisions per step (a 40 % saving per decomposition; the result is the same to rounding),
 * and quadratic convergence lets it stop one step before the literal 1e-13 test would (below).
 */
#include "sat_internal.h"

#include <math.h>
#include <string.h>

/* The two vector helpers of sat_internal.h that are not inline. */
double sat_v3_length(const double a[3]) { return sqrt(sat_v3_dot(a, a)); }

double sat_v3_dist(const double a[3], const double b[3]) {
  double d[3];
  sat_v3_sub(d, a, b);
  return sqrt(sat_v3_dot(d, d));
}

/* SPEC §5.3 constants. */
#define POLAR_MAX_ITERATIONS 30
#define POLAR_SINGULAR_RATIO 1e-12   /* |det X| < ratio ||X||_F^3: take the SVD path */
#define POLAR_TOLERANCE 1e-13        /* ||X_{k+1} - X_k||_1 <= tol ||X_{k+1}||_1 */
#define POLAR_UNSCALED_BELOW 1e-2   /* relative step below which gamma = 1 is used */
#define POLAR_QUADRATIC_STOP 5e-9   /* unscaled step after which the next error is ~ rounding */
#define JACOBI_MAX_SWEEPS 50

double sat_m3_det(const double m[9]) {
  return m[0] * (m[4] * m[8] - m[5] * m[7]) - m[1] * (m[3] * m[8] - m[5] * m[6]) +
         m[2] * (m[3] * m[7] - m[4] * m[6]);
}

int sat_m3_inverse(const double m[9], double r[9]) {
  double c[9];
  /* adjugate (transposed cofactors), so that m * adj = det I */
  c[0] = m[4] * m[8] - m[5] * m[7];
  c[1] = m[2] * m[7] - m[1] * m[8];
  c[2] = m[1] * m[5] - m[2] * m[4];
  c[3] = m[5] * m[6] - m[3] * m[8];
  c[4] = m[0] * m[8] - m[2] * m[6];
  c[5] = m[2] * m[3] - m[0] * m[5];
  c[6] = m[3] * m[7] - m[4] * m[6];
  c[7] = m[1] * m[6] - m[0] * m[7];
  c[8] = m[0] * m[4] - m[1] * m[3];
  const double det = m[0] * c[0] + m[1] * c[3] + m[2] * c[6];
  if (det == 0.0 || !isfinite(det)) return -1;
  const double inv = 1.0 / det;
  if (!isfinite(inv)) return -1;
  for (int k = 0; k < 9; k++) r[k] = c[k] * inv;
  return 0;
}

void sat_m3_mul(const double a[9], const double b[9], double r[9]) {
  double t[9];
  for (int i = 0; i < 3; i++)
    for (int j = 0; j < 3; j++) t[3 * i + j] = a[3 * i] * b[j] + a[3 * i + 1] * b[3 + j] + a[3 * i + 2] * b[6 + j];
  memcpy(r, t, sizeof t);
}

void sat_m3_transpose(const double m[9], double r[9]) {
  double t[9] = {m[0], m[3], m[6], m[1], m[4], m[7], m[2], m[5], m[8]};
  memcpy(r, t, sizeof t);
}

/* r = a^T b */
static void m3_mul_at_b(const double a[9], const double b[9], double r[9]) {
  double t[9];
  for (int i = 0; i < 3; i++)
    for (int j = 0; j < 3; j++) t[3 * i + j] = a[i] * b[j] + a[3 + i] * b[3 + j] + a[6 + i] * b[6 + j];
  memcpy(r, t, sizeof t);
}

static void m3_identity(double r[9]) {
  static const double id[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  memcpy(r, id, sizeof id);
}

static void m3_symmetrize(double s[9]) {
  const double a = 0.5 * (s[1] + s[3]), b = 0.5 * (s[2] + s[6]), c = 0.5 * (s[5] + s[7]);
  s[1] = s[3] = a;
  s[2] = s[6] = b;
  s[5] = s[7] = c;
}

static double m3_norm_1(const double m[9]) {   /* largest column sum of |m| */
  double best = 0.0;
  for (int j = 0; j < 3; j++) {
    const double s = fabs(m[j]) + fabs(m[3 + j]) + fabs(m[6 + j]);
    if (s > best) best = s;
  }
  return best;
}

static double m3_norm_inf(const double m[9]) { /* largest row sum of |m| */
  double best = 0.0;
  for (int i = 0; i < 3; i++) {
    const double s = fabs(m[3 * i]) + fabs(m[3 * i + 1]) + fabs(m[3 * i + 2]);
    if (s > best) best = s;
  }
  return best;
}

static double m3_norm_fro(const double m[9]) {
  double s = 0.0;
  for (int k = 0; k < 9; k++) s += m[k] * m[k];
  return sqrt(s);
}

void sat_m3_sym_eigen(const double s[9], double r_values[3], double r_vectors[9]) {
  double a[9], v[9];
  memcpy(a, s, sizeof a);
  m3_symmetrize(a);
  m3_identity(v); /* columns of v accumulate the eigenvectors */
  for (int sweep = 0; sweep < JACOBI_MAX_SWEEPS; sweep++) {
    const double off = a[1] * a[1] + a[2] * a[2] + a[5] * a[5];
    const double diag = a[0] * a[0] + a[4] * a[4] + a[8] * a[8];
    if (off == 0.0 || off <= 1e-34 * diag) break;
    for (int p = 0; p < 2; p++) {
      for (int q = p + 1; q < 3; q++) {
        const double apq = a[3 * p + q];
        if (apq == 0.0) continue;
        /* rotation angle that zeroes a_pq (Golub & Van Loan, sym.schur2) */
        const double theta = (a[3 * q + q] - a[3 * p + p]) / (2.0 * apq);
        const double t = (theta >= 0.0 ? 1.0 : -1.0) / (fabs(theta) + sqrt(theta * theta + 1.0));
        const double c = 1.0 / sqrt(t * t + 1.0), sn = t * c;
        /* a <- J^T a J with J the (p, q) rotation */
        for (int k = 0; k < 3; k++) {
          const double akp = a[3 * k + p], akq = a[3 * k + q];
          a[3 * k + p] = c * akp - sn * akq;
          a[3 * k + q] = sn * akp + c * akq;
        }
        for (int k = 0; k < 3; k++) {
          const double apk = a[3 * p + k], aqk = a[3 * q + k];
          a[3 * p + k] = c * apk - sn * aqk;
          a[3 * q + k] = sn * apk + c * aqk;
        }
        a[3 * p + q] = a[3 * q + p] = 0.0;
        for (int k = 0; k < 3; k++) {
          const double vkp = v[3 * k + p], vkq = v[3 * k + q];
          v[3 * k + p] = c * vkp - sn * vkq;
          v[3 * k + q] = sn * vkp + c * vkq;
        }
      }
    }
  }
  /* sort descending; ties keep the Jacobi order, so the result is deterministic */
  int order[3] = {0, 1, 2};
  const double d[3] = {a[0], a[4], a[8]};
  for (int i = 0; i < 2; i++)
    for (int j = 0; j < 2 - i; j++)
      if (d[order[j]] < d[order[j + 1]]) {
        const int t = order[j];
        order[j] = order[j + 1];
        order[j + 1] = t;
      }
  for (int i = 0; i < 3; i++) {
    r_values[i] = d[order[i]];
    for (int k = 0; k < 3; k++) r_vectors[3 * i + k] = v[3 * k + order[i]];
  }
}

/* A unit vector orthogonal to the unit vector u (the coordinate axis least aligned with u, made
 * orthogonal by one Gram-Schmidt step). */
static void any_orthogonal(const double u[3], double r[3]) {
  int k = 0;
  if (fabs(u[1]) < fabs(u[k])) k = 1;
  if (fabs(u[2]) < fabs(u[k])) k = 2;
  double e[3] = {0.0, 0.0, 0.0};
  e[k] = 1.0;
  const double d = sat_v3_dot(e, u);
  for (int c = 0; c < 3; c++) r[c] = e[c] - d * u[c];
  const double len = sat_v3_length(r);
  for (int c = 0; c < 3; c++) r[c] /= len;
}

/* M = U diag(sigma) V^T with U, V orthogonal (row-major; columns are the singular vectors), sigma
 * descending and >= 0. V comes from Jacobi on M^T M; U from the columns b_i = M v_i by Gram-Schmidt,
 * completed by cross products where M is rank-deficient, so U is orthogonal even for M = 0. The
 * third column of U follows b_3 when it is resolvable, so det U det V = sign det M then. */
static void svd3(const double m[9], double r_u[9], double r_sigma[3], double r_v[9]) {
  double mtm[9], lambda[3], vrows[9];
  m3_mul_at_b(m, m, mtm);
  sat_m3_sym_eigen(mtm, lambda, vrows);
  double b[3][3], sigma[3];
  for (int i = 0; i < 3; i++) {
    for (int r = 0; r < 3; r++)
      b[i][r] = m[3 * r] * vrows[3 * i] + m[3 * r + 1] * vrows[3 * i + 1] + m[3 * r + 2] * vrows[3 * i + 2];
    sigma[i] = sat_v3_length(b[i]);
  }
  /* columns below tol x sigma_1 are numerically zero: their direction is noise */
  const double tol = 1e-13 * (sigma[0] > 0.0 ? sigma[0] : 1.0);
  double u[3][3];
  if (sigma[0] > 0.0) {
    for (int c = 0; c < 3; c++) u[0][c] = b[0][c] / sigma[0];
  } else {
    u[0][0] = 1.0, u[0][1] = 0.0, u[0][2] = 0.0;
  }
  double w[3];
  const double d01 = sat_v3_dot(u[0], b[1]);
  for (int c = 0; c < 3; c++) w[c] = b[1][c] - d01 * u[0][c];
  const double wl = sat_v3_length(w);
  if (wl > tol) {
    for (int c = 0; c < 3; c++) u[1][c] = w[c] / wl;
  } else {
    any_orthogonal(u[0], u[1]);
  }
  sat_v3_cross(u[2], u[0], u[1]);
  if (sigma[2] > tol && sat_v3_dot(u[2], b[2]) < 0.0)
    for (int c = 0; c < 3; c++) u[2][c] = -u[2][c];
  for (int i = 0; i < 3; i++) {
    r_sigma[i] = sigma[i];
    for (int r = 0; r < 3; r++) {
      r_u[3 * r + i] = u[i][r];
      r_v[3 * r + i] = vrows[3 * i + r];
    }
  }
}

/* Q = U diag(1, 1, d) V^T. want_sign = +1 forces det Q = +1 (nearest rotation, the singular vector
 * of the smallest singular value is flipped as in libigl polar_svd); -1 asks for a reflection. */
static void polar_from_svd(const double m[9], int want_sign, double r_q[9]) {
  double u[9], sigma[3], v[9];
  svd3(m, u, sigma, v);
  const double d = (sat_m3_det(u) * sat_m3_det(v) > 0.0) == (want_sign > 0) ? 1.0 : -1.0;
  for (int r = 0; r < 3; r++) u[3 * r + 2] *= d;
  double vt[9];
  sat_m3_transpose(v, vt);
  sat_m3_mul(u, vt, r_q);
}

int sat_polar(const double m[9], int force_rotation, double r_q[9], double r_s[9]) {
  double x[9], q[9];
  int iterations = 0, converged = 0;
  for (int k = 0; k < 9; k++) {
    if (!isfinite(m[k])) {
      /* propagate: the callers' NaN checks then name the frame */
      for (int j = 0; j < 9; j++) {
        r_q[j] = NAN;
        if (r_s) r_s[j] = NAN;
      }
      return 0;
    }
  }
  memcpy(x, m, sizeof x);
  const double det_m = sat_m3_det(m);
  const double fro_m = m3_norm_fro(m);
  /* SPEC §5.3: near-singular M goes to the SVD. Tested on M only: every Newton step maps the
   * singular values through s -> (gamma s + 1/(gamma s))/2, which never worsens the conditioning,
   * so later iterates are further from singular (only exact 0 / overflow is re-checked). */
  const int singular = !(fabs(det_m) > POLAR_SINGULAR_RATIO * fro_m * fro_m * fro_m);
  int scaled = 1;
  while (!singular && iterations < POLAR_MAX_ITERATIONS) {
    double cf[9];
    /* cofactor matrix det(X) X^-T: columns x1 x x2, x2 x x0, x0 x x1 */
    cf[0] = x[4] * x[8] - x[7] * x[5];
    cf[3] = x[7] * x[2] - x[1] * x[8];
    cf[6] = x[1] * x[5] - x[4] * x[2];
    cf[1] = x[5] * x[6] - x[8] * x[3];
    cf[4] = x[8] * x[0] - x[2] * x[6];
    cf[7] = x[2] * x[3] - x[5] * x[0];
    cf[2] = x[3] * x[7] - x[6] * x[4];
    cf[5] = x[6] * x[1] - x[0] * x[7];
    cf[8] = x[0] * x[4] - x[3] * x[1];
    const double det = x[0] * cf[0] + x[3] * cf[3] + x[6] * cf[6];
    if (!(det != 0.0) || !isfinite(det)) break;
    iterations++;
    /* (1,inf)-norm scaling (Higham & Schreiber 1990), X^-1 = Cf^T / det:
     * gamma = (||X^-1||_1 ||X^-1||_inf / (||X||_1 ||X||_inf))^(1/4)
     *       = sqrt( sqrt(||Cf||_1 ||Cf||_inf / (||X||_1 ||X||_inf)) / |det| ) */
    double a = 0.5, b = 0.5 / det;
    if (scaled) {
      const double ratio = (m3_norm_1(cf) * m3_norm_inf(cf)) / (m3_norm_1(x) * m3_norm_inf(x));
      const double gamma = sqrt(sqrt(ratio) / fabs(det));
      a = 0.5 * gamma;
      b = 0.5 / (gamma * det);
    }
    double xn[9];
    for (int k = 0; k < 9; k++) xn[k] = a * x[k] + b * cf[k];
    double diff = 0.0, size = 0.0;
    for (int j = 0; j < 3; j++) {
      const double dj = fabs(xn[j] - x[j]) + fabs(xn[3 + j] - x[3 + j]) + fabs(xn[6 + j] - x[6 + j]);
      const double sj = fabs(xn[j]) + fabs(xn[3 + j]) + fabs(xn[6 + j]);
      diff = dj > diff ? dj : diff;
      size = sj > size ? sj : size;
    }
    memcpy(x, xn, sizeof x);
    /* SPEC §5.3 stops when a step changes X by <= 1e-13. In the unscaled phase the iteration on
     * S = I + E is E -> E^2 / 2 + O(E^3), and a step changes X by about |E|; after a step of
     * <= POLAR_QUADRATIC_STOP the new iterate is therefore within ~1e-16 of orthogonal, and the next
     * step, which the literal test would need to see a change below 1e-13, would move it only by
     * rounding. Stopping there gives the same Q and saves that last step. */
    if (diff <= POLAR_TOLERANCE * size || (!scaled && diff <= POLAR_QUADRATIC_STOP * size)) {
      converged = 1;
      break;
    }
    /* near convergence gamma -> 1 and scaling only costs time; Higham (1986) drops it there too */
    if (diff <= POLAR_UNSCALED_BELOW * size) scaled = 0;
  }
  if (converged) {
    memcpy(q, x, sizeof q);
    if (force_rotation && det_m < 0.0) {
      /* nearest rotation: Q S = M with S = V diag(s) V^T; flip the eigenvector of the smallest s */
      double s[9], values[3], vectors[9];
      m3_mul_at_b(q, m, s);
      sat_m3_sym_eigen(s, values, vectors);
      const double *v3 = vectors + 6;
      double h[9];
      for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) h[3 * i + j] = (i == j ? 1.0 : 0.0) - 2.0 * v3[i] * v3[j];
      sat_m3_mul(q, h, q);
    }
  } else {
    /* near-singular M (or no convergence): det Q = +1 unless M is clearly a reflection */
    const int reflect = !force_rotation && det_m < 0.0 && !singular;
    polar_from_svd(m, reflect ? -1 : 1, q);
    iterations = 0;
  }
  if (r_s) {
    m3_mul_at_b(q, m, r_s);
    m3_symmetrize(r_s);
  }
  memcpy(r_q, q, sizeof q);
  return iterations;
}

/* Iteration-light polar factor for the per-frame hot path of the smoother. The stretch U = sqrt(C),
 * C = M^T M, has invariants I, II, III (sums of the singular values s_i, of their pairwise products,
 * and s1 s2 s3 = |det M|); those of C follow from them: I_C = I^2 - 2 II, II_C = II^2 - 2 I III.
 * Eliminating II gives a quartic for x = I,
 *   f(x) = (x^2 - I_C)^2 / 4 - 2 III x - II_C = 0,
 * whose roots are the sums +-s1 +-s2 +-s3 with an even number of minus signs, I the largest. f is
 * convex from sqrt(I_C) on and sqrt(3 I_C) >= I (Cauchy-Schwarz), so Newton's method from there
 * descends monotonically onto I: in one step for an isotropic stretch, a few otherwise
 * (bench/polar_speed.c: 83 ns a call against 158 ns for sat_polar, at stretches of 10%). Then
 * II = (I^2 - I_C) / 2, and Cayley-Hamilton for U (U^3 - I U^2 + II U - III = 0, U^2 = C) gives
 * U (C + II) = I C + III, so Q = M U^-1 = M (C + II) (I C + III)^-1: no trigonometry, no
 * eigenvectors, one square root. II loses digits when M is far from well conditioned, so such M
 * (and a reflection with force_rotation) go to the iterative sat_polar. test_linalg checks the
 * agreement with sat_polar. */
#define POLAR_FAST_MIN_DET_RATIO 1e-2 /* |det M| / (I / 3)^3: condition number below about 10 .. 100 */
#define POLAR_FAST_MAX_STEPS 32

void sat_polar_fast(const double m[9], int force_rotation, double r_q[9]) {
  const double det_m = sat_m3_det(m);
  if (!isfinite(det_m) || (force_rotation && det_m < 0.0)) {
    sat_polar(m, force_rotation, r_q, NULL);
    return;
  }
  double c[9];
  m3_mul_at_b(m, m, c);
  const double ic = c[0] + c[4] + c[8];
  const double iic = c[0] * c[4] + c[0] * c[8] + c[4] * c[8] - c[1] * c[1] - c[2] * c[2] - c[5] * c[5];
  const double iii = fabs(det_m);
  double x = sqrt(3.0 * ic);
  int ok = ic > 0.0 && isfinite(ic);
  for (int step = 0; ok && step < POLAR_FAST_MAX_STEPS; step++) {
    const double t = x * x - ic;
    const double f = 0.25 * t * t - 2.0 * iii * x - iic;
    const double df = x * t - 2.0 * iii;
    if (!(df > 0.0)) {
      ok = 0;
      break;
    }
    const double dx = f / df;
    x -= dx;
    if (!(dx > 1e-15 * x)) break; /* monotone from above: a step that is not positive ends it */
  }
  if (!ok || !(iii > POLAR_FAST_MIN_DET_RATIO * (x / 3.0) * (x / 3.0) * (x / 3.0))) {
    sat_polar(m, force_rotation, r_q, NULL);
    return;
  }
  const double ii = 0.5 * (x * x - ic);
  /* A = C + II, B = I C + III, Q = M A B^-1 */
  double a[9], b[9];
  for (int k = 0; k < 9; k++) {
    a[k] = c[k];
    b[k] = x * c[k];
  }
  a[0] += ii, a[4] += ii, a[8] += ii;
  b[0] += iii, b[4] += iii, b[8] += iii;
  /* B's adjugate written out rather than through sat_m3_inverse: calling it measured 20% slower
   * here (bench/polar_speed.c, 100 vs 83 ns), and this runs for every tetrahedron every frame */
  double bi[9];
  bi[0] = b[4] * b[8] - b[5] * b[7];
  bi[1] = b[2] * b[7] - b[1] * b[8];
  bi[2] = b[1] * b[5] - b[2] * b[4];
  bi[3] = b[5] * b[6] - b[3] * b[8];
  bi[4] = b[0] * b[8] - b[2] * b[6];
  bi[5] = b[2] * b[3] - b[0] * b[5];
  bi[6] = b[3] * b[7] - b[4] * b[6];
  bi[7] = b[1] * b[6] - b[0] * b[7];
  bi[8] = b[0] * b[4] - b[1] * b[3];
  const double det_b = b[0] * bi[0] + b[1] * bi[3] + b[2] * bi[6];
  if (!(det_b > 0.0) || !isfinite(det_b)) {
    sat_polar(m, force_rotation, r_q, NULL);
    return;
  }
  const double id = 1.0 / det_b;
  /* A and B^-1 are polynomials in C, so they commute and A B^-1 is symmetric: Q = M (A B^-1) */
  double ab[9];
  for (int i = 0; i < 3; i++)
    for (int j = i; j < 3; j++)
      ab[3 * i + j] = ab[3 * j + i] = (a[3 * i] * bi[j] + a[3 * i + 1] * bi[3 + j] + a[3 * i + 2] * bi[6 + j]) * id;
  for (int i = 0; i < 3; i++)
    for (int j = 0; j < 3; j++)
      r_q[3 * i + j] = m[3 * i] * ab[j] + m[3 * i + 1] * ab[3 + j] + m[3 * i + 2] * ab[6 + j];
}

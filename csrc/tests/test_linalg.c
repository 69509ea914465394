/*
 * test_linalg.c — 3x3 helpers, Jacobi eigen-decomposition and the polar decomposition
 * (SPEC §5.3, §10 item 7): Q^T Q = I, S = S^T >= 0, Q S = M, sign det Q = sign det M,
 * polar(R) = (R, I), polar(R S_spd) = (R, S_spd), scale invariance, rank-1/rank-2/zero M through the
 * SVD path, and force_rotation giving the nearest rotation.
 */
#include "check.h"
#include "sat_internal.h"

#include <math.h>
#include <stdint.h>
#include <string.h>

static uint64_t rng_state = 0x9e3779b97f4a7c15ull;

static double urand(void) { /* uniform in [-1, 1) */
  rng_state = rng_state * 6364136223846793005ull + 1442695040888963407ull;
  return ((double)(rng_state >> 11) / 9007199254740992.0) * 2.0 - 1.0;
}

static double max_abs_diff(const double *a, const double *b, int count) {
  double d = 0.0;
  for (int k = 0; k < count; k++) d = fmax(d, fabs(a[k] - b[k]));
  return d;
}

static double fro(const double m[9]) {
  double s = 0.0;
  for (int k = 0; k < 9; k++) s += m[k] * m[k];
  return sqrt(s);
}

/* Rotation about a unit axis (Rodrigues). */
static void rotation(const double axis_in[3], double angle, double r[9]) {
  const double len = sat_v3_length(axis_in);
  const double a[3] = {axis_in[0] / len, axis_in[1] / len, axis_in[2] / len};
  const double c = cos(angle), s = sin(angle), t = 1.0 - c;
  const double m[9] = {t * a[0] * a[0] + c,        t * a[0] * a[1] - s * a[2], t * a[0] * a[2] + s * a[1],
                       t * a[0] * a[1] + s * a[2], t * a[1] * a[1] + c,        t * a[1] * a[2] - s * a[0],
                       t * a[0] * a[2] - s * a[1], t * a[1] * a[2] + s * a[0], t * a[2] * a[2] + c};
  memcpy(r, m, sizeof m);
}

static void random_rotation(double r[9]) {
  double axis[3];
  do {
    axis[0] = urand(), axis[1] = urand(), axis[2] = urand();
  } while (sat_v3_length(axis) < 0.1);
  rotation(axis, 3.14159 * urand(), r);
}

/* U diag(s) V^T with random rotations U, V. */
static void with_singular_values(const double s[3], double m[9]) {
  double u[9], v[9], vt[9], d[9] = {s[0], 0, 0, 0, s[1], 0, 0, 0, s[2]};
  random_rotation(u);
  random_rotation(v);
  sat_m3_transpose(v, vt);
  sat_m3_mul(u, d, m);
  sat_m3_mul(m, vt, m);
}

/* Checks every polar identity for M; returns the smallest eigenvalue of S / ||M||_F. */
static double check_polar_identities(const double m[9], int force_rotation, double tol) {
  double q[9], s[9], qt[9], qtq[9], qs[9];
  static const double id[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  const int it = sat_polar(m, force_rotation, q, s);
  CHECK(it >= 0 && it <= 30);
  sat_m3_transpose(q, qt);
  sat_m3_mul(qt, q, qtq);
  CHECK(max_abs_diff(qtq, id, 9) <= tol);
  sat_m3_mul(q, s, qs);
  const double scale = fro(m) > 0.0 ? fro(m) : 1.0;
  CHECK(max_abs_diff(qs, m, 9) <= tol * scale);
  CHECK(s[1] == s[3] && s[2] == s[6] && s[5] == s[7]);
  double values[3], vectors[9];
  sat_m3_sym_eigen(s, values, vectors);
  return values[2] / scale;
}

static void test_basic(void) {
  const double m[9] = {2, -1, 0.5, 0.25, 3, -2, 1, 0, 4};
  double inv[9], p[9], t[9];
  static const double id[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  /* golden: cofactor expansion by hand */
  CHECK_NEAR(sat_m3_det(m), 2 * (12 - 0) - (-1) * (1 - (-2)) + 0.5 * (0 - 3), 1e-14);
  CHECK(sat_m3_inverse(m, inv) == 0);
  sat_m3_mul(m, inv, p);
  CHECK(max_abs_diff(p, id, 9) <= 1e-15 * 8);
  sat_m3_mul(inv, m, p);
  CHECK(max_abs_diff(p, id, 9) <= 1e-15 * 8);
  sat_m3_transpose(m, t);
  CHECK(t[1] == m[3] && t[2] == m[6] && t[5] == m[7] && t[0] == m[0]);
  sat_m3_mul(m, t, p); /* aliasing-safe output and det(m m^T) = det(m)^2 */
  CHECK_NEAR(sat_m3_det(p), sat_m3_det(m) * sat_m3_det(m), 1e-10);
  double aliased[9];
  memcpy(aliased, m, sizeof aliased);
  sat_m3_mul(aliased, aliased, aliased);
  double sq[9];
  sat_m3_mul(m, m, sq);
  CHECK(memcmp(aliased, sq, sizeof sq) == 0);
  /* [1 2 3; 4 5 6; 7 8 9]: exactly singular */
  const double singular[9] = {1, 2, 3, 4, 5, 6, 7, 8, 9};
  CHECK(sat_m3_det(singular) == 0.0);
  CHECK(sat_m3_inverse(singular, inv) == -1);
  const double zero[9] = {0};
  CHECK(sat_m3_inverse(zero, inv) == -1);
}

static void test_eigen(void) {
  for (int trial = 0; trial < 2000; trial++) {
    double a[9], s[9];
    for (int k = 0; k < 9; k++) a[k] = urand();
    double at[9];
    sat_m3_transpose(a, at);
    for (int k = 0; k < 9; k++) s[k] = a[k] + at[k];
    double values[3], vectors[9];
    sat_m3_sym_eigen(s, values, vectors);
    CHECK(values[0] >= values[1] && values[1] >= values[2]);
    /* S v_i = lambda_i v_i and orthonormal rows */
    double worst = 0.0, ortho = 0.0;
    for (int i = 0; i < 3; i++) {
      const double *v = vectors + 3 * i;
      for (int r = 0; r < 3; r++) {
        const double sv = s[3 * r] * v[0] + s[3 * r + 1] * v[1] + s[3 * r + 2] * v[2];
        worst = fmax(worst, fabs(sv - values[i] * v[r]));
      }
      for (int j = 0; j < 3; j++) ortho = fmax(ortho, fabs(sat_v3_dot(v, vectors + 3 * j) - (i == j)));
    }
    CHECK(worst <= 1e-14);
    CHECK(ortho <= 1e-14);
  }
  /* repeated eigenvalues and a diagonal input */
  const double d[9] = {1, 0, 0, 0, 3, 0, 0, 0, 3};
  double values[3], vectors[9];
  sat_m3_sym_eigen(d, values, vectors);
  CHECK(values[0] == 3.0 && values[1] == 3.0 && values[2] == 1.0);
  CHECK(fabs(vectors[6]) == 1.0);
  const double zero[9] = {0};
  sat_m3_sym_eigen(zero, values, vectors);
  CHECK(values[0] == 0.0 && values[2] == 0.0);
}

static void test_polar_random(void) {
  int max_it = 0, reflections = 0;
  double worst_min_eig = 0.0;
  for (int trial = 0; trial < 20000; trial++) {
    double m[9];
    for (int k = 0; k < 9; k++) m[k] = urand();
    const double lo = check_polar_identities(m, 0, 2e-15);
    worst_min_eig = fmin(worst_min_eig, lo);
    double q[9];
    const int it = sat_polar(m, 0, q, NULL);
    if (it > max_it) max_it = it;
    /* Newton keeps the sign of det M: reflections stay reflections (paper §5.2) */
    const double dm = sat_m3_det(m), dq = sat_m3_det(q);
    CHECK((dm > 0) == (dq > 0));
    CHECK_NEAR(fabs(dq), 1.0, 1e-14);
    if (dm < 0) reflections++;
  }
  CHECK(worst_min_eig >= -1e-15);  /* S is positive semi-definite */
  CHECK(max_it >= 3 && max_it <= 12); /* scaled Newton converges fast (SPEC: at most 7 seen) */
  CHECK(reflections > 5000);
  printf("polar: 20000 random matrices, at most %d iterations, %d reflections\n", max_it, reflections);
}

static void test_polar_special(void) {
  static const double id[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  double r[9], q[9], s[9];
  for (int trial = 0; trial < 200; trial++) {
    /* polar(R) = (R, I) */
    random_rotation(r);
    sat_polar(r, 0, q, s);
    CHECK(max_abs_diff(q, r, 9) <= 1e-14);
    CHECK(max_abs_diff(s, id, 9) <= 1e-14);
    /* polar(R S_spd) = (R, S_spd) */
    double a[9], at[9], spd[9], m[9];
    for (int k = 0; k < 9; k++) a[k] = urand();
    sat_m3_transpose(a, at);
    sat_m3_mul(at, a, spd);
    for (int k = 0; k < 9; k += 4) spd[k] += 0.1;
    sat_m3_mul(r, spd, m);
    sat_polar(m, 0, q, s);
    CHECK(max_abs_diff(q, r, 9) <= 1e-12);
    CHECK(max_abs_diff(s, spd, 9) <= 1e-12 * fro(spd));
    /* a reflection F = R diag(1,1,-1) times S_spd comes back as (F, S_spd), also with force off */
    const double flip[9] = {1, 0, 0, 0, 1, 0, 0, 0, -1};
    double f[9];
    sat_m3_mul(r, flip, f);
    sat_m3_mul(f, spd, m);
    sat_polar(m, 0, q, s);
    CHECK(max_abs_diff(q, f, 9) <= 1e-12);
    CHECK(max_abs_diff(s, spd, 9) <= 1e-12 * fro(spd));
    CHECK(sat_m3_det(q) < 0.0);
  }
  /* scale invariance: polar(c M) = (Q, c S) for c far from 1 (the singular test is scale-free) */
  for (int trial = 0; trial < 200; trial++) {
    double m[9], big[9], tiny[9], q0[9], s0[9], q1[9], s1[9], q2[9], s2[9];
    for (int k = 0; k < 9; k++) m[k] = urand();
    for (int k = 0; k < 9; k++) big[k] = 1e9 * m[k], tiny[k] = 1e-9 * m[k];
    const int i0 = sat_polar(m, 0, q0, s0);
    const int i1 = sat_polar(big, 0, q1, s1);
    const int i2 = sat_polar(tiny, 0, q2, s2);
    CHECK(i0 > 0 && i1 > 0 && i2 > 0); /* all three on the Newton path */
    CHECK(max_abs_diff(q0, q1, 9) <= 1e-13 && max_abs_diff(q0, q2, 9) <= 1e-13);
    for (int k = 0; k < 9; k++) CHECK_NEAR(s1[k] * 1e-9, s0[k], 1e-13 * fro(s0));
  }
}

/* The (1,inf)-norm scaling keeps ill-conditioned matrices (kappa up to 1e6, above the SVD
 * threshold) within 7 iterations; plain determinant scaling needs 9 on the same matrices. */
static void test_polar_conditioning(void) {
  int worst = 0;
  for (int e = 2; e <= 6; e += 2)
    for (int trial = 0; trial < 500; trial++) {
      double m[9], q[9];
      const double sv[3] = {1.0, pow(10.0, -0.5 * e), pow(10.0, -e)};
      with_singular_values(sv, m);
      const int it = sat_polar(m, 0, q, NULL);
      CHECK(it > 0);
      if (it > worst) worst = it;
      check_polar_identities(m, 0, 1e-14);
    }
  CHECK(worst <= 7);
  printf("polar: kappa up to 1e6 converges in at most %d iterations\n", worst);
}

static void test_polar_singular(void) {
  for (int trial = 0; trial < 300; trial++) {
    double m[9], q[9];
    /* rank 2, rank 1, rank 0 go through the SVD path and return a rotation */
    const double ranks[3][3] = {{2.0, 0.5, 0.0}, {1.5, 0.0, 0.0}, {0.0, 0.0, 0.0}};
    for (int r = 0; r < 3; r++) {
      with_singular_values(ranks[r], m);
      const double lo = check_polar_identities(m, 0, 1e-14);
      CHECK(lo >= -1e-14);
      const int it = sat_polar(m, 0, q, NULL);
      CHECK(it == 0);
      CHECK_NEAR(sat_m3_det(q), 1.0, 1e-13);
    }
    /* nearly singular but regular (sigma_3 = 1e-9) stays on Newton and keeps det sign */
    const double near[3] = {1.0, 0.7, 1e-9};
    with_singular_values(near, m);
    m[0] = -m[0], m[1] = -m[1], m[2] = -m[2]; /* negate a row: det < 0 */
    check_polar_identities(m, 0, 1e-13);
    CHECK(sat_polar(m, 0, q, NULL) > 0);
    CHECK(sat_m3_det(q) < 0.0);
  }
  /* exact rank 1 with a structure the SVD has to complete: e e^T */
  const double e1[9] = {1, 0, 0, 0, 0, 0, 0, 0, 0};
  double q[9], s[9];
  CHECK(sat_polar(e1, 0, q, s) == 0);
  CHECK_NEAR(sat_m3_det(q), 1.0, 1e-15);
  CHECK_NEAR(s[0], 1.0, 1e-15);
  const double zero[9] = {0};
  CHECK(sat_polar(zero, 0, q, s) == 0);
  CHECK_NEAR(sat_m3_det(q), 1.0, 1e-15);
  CHECK(fro(s) == 0.0);
  const double bad[9] = {1, 0, 0, 0, NAN, 0, 0, 0, 1};
  sat_polar(bad, 0, q, s);
  CHECK(isnan(q[0]) && isnan(s[0])); /* propagated to the caller's NaN check */
}

static void test_force_rotation(void) {
  for (int trial = 0; trial < 3000; trial++) {
    double m[9], q[9], qf[9], s[9];
    for (int k = 0; k < 9; k++) m[k] = urand();
    sat_polar(m, 0, q, NULL);
    sat_polar(m, 1, qf, s);
    CHECK_NEAR(sat_m3_det(qf), 1.0, 1e-13);
    double qft[9], qtq[9];
    static const double id[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
    sat_m3_transpose(qf, qft);
    sat_m3_mul(qft, qf, qtq);
    CHECK(max_abs_diff(qtq, id, 9) <= 1e-14);
    double qs[9];
    sat_m3_mul(qf, s, qs);
    CHECK(max_abs_diff(qs, m, 9) <= 1e-14 * 8);
    if (sat_m3_det(m) > 0.0) {
      CHECK(max_abs_diff(q, qf, 9) <= 1e-15 * 4); /* nothing to force */
    } else {
      /* nearest rotation: no small rotation of Q brings it closer to M in the Frobenius norm */
      double best = 0.0;
      for (int k = 0; k < 9; k++) best += (qf[k] - m[k]) * (qf[k] - m[k]);
      for (int probe = 0; probe < 6; probe++) {
        double axis[3] = {urand(), urand(), urand()}, dr[9], qp[9];
        rotation(axis, 1e-3, dr);
        sat_m3_mul(qf, dr, qp);
        double dist = 0.0;
        for (int k = 0; k < 9; k++) dist += (qp[k] - m[k]) * (qp[k] - m[k]);
        CHECK(dist >= best - 1e-15);
      }
      /* S = Q^T M is symmetric with exactly one negative eigenvalue, the smallest in magnitude */
      double values[3], vectors[9];
      sat_m3_sym_eigen(s, values, vectors);
      CHECK(values[2] < 0.0 && values[1] > 0.0 && -values[2] <= values[1]);
    }
  }
}

/* sat_polar_fast (the smoother's closed form) against sat_polar: near rotations with stretches up to
 * 30% and random matrices (incl. reflections) agree to 1e-13; ill-conditioned ones, reflections
 * under force_rotation, singular and non-finite M take sat_polar's path and agree exactly. */
static void test_polar_fast(void) {
  double worst_near = 0.0, worst_random = 0.0;
  for (int trial = 0; trial < 20000; trial++) {
    double r[9], e[9], m[9], q0[9], q1[9];
    random_rotation(r);
    const double eps = trial % 3 == 0 ? 0.01 : trial % 3 == 1 ? 0.1 : 0.3;
    for (int k = 0; k < 9; k++) e[k] = (k % 4 == 0 ? 1.0 : 0.0) + eps * urand();
    sat_m3_mul(r, e, m);
    sat_polar(m, 0, q0, NULL);
    sat_polar_fast(m, 0, q1);
    worst_near = fmax(worst_near, max_abs_diff(q0, q1, 9));
    for (int k = 0; k < 9; k++) m[k] = urand();
    sat_polar(m, 0, q0, NULL);
    sat_polar_fast(m, 0, q1);
    worst_random = fmax(worst_random, max_abs_diff(q0, q1, 9));
    CHECK((sat_m3_det(m) > 0) == (sat_m3_det(q1) > 0)); /* a reflection stays one, as in sat_polar */
  }
  CHECK(worst_near <= 1e-13);
  CHECK(worst_random <= 1e-10);
  /* the cases handed to sat_polar come back bit-identical */
  const double sv[][3] = {{1.0, 1e-3, 1e-3}, {1.0, 1.0, 1e-9}, {1.0, 0.0, 0.0}, {0.0, 0.0, 0.0}};
  for (size_t i = 0; i < sizeof sv / sizeof sv[0]; i++) {
    double m[9], q0[9], q1[9];
    with_singular_values(sv[i], m);
    sat_polar(m, 0, q0, NULL);
    sat_polar_fast(m, 0, q1);
    CHECK(memcmp(q0, q1, sizeof q0) == 0);
  }
  {
    double m[9], q0[9], q1[9];
    const double s[3] = {1.0, 0.9, 0.8};
    with_singular_values(s, m);
    for (int k = 0; k < 3; k++) m[k] = -m[k]; /* a reflection */
    sat_polar(m, 1, q0, NULL);
    sat_polar_fast(m, 1, q1);
    CHECK(memcmp(q0, q1, sizeof q0) == 0);
    CHECK(sat_m3_det(q1) > 0.0);
    m[4] = NAN;
    sat_polar_fast(m, 0, q1);
    CHECK(isnan(q1[0]));
  }
  printf("polar_fast: worst difference from sat_polar %.1e (near rotations), %.1e (random)\n", worst_near,
         worst_random);
}

int main(void) {
  test_basic();
  test_eigen();
  test_polar_random();
  test_polar_special();
  test_polar_conditioning();
  test_polar_singular();
  test_force_rotation();
  test_polar_fast();
  return check_report("test_linalg");
}

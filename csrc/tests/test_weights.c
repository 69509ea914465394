/*
 * test_weights.c — windowed MVC weight matrices (SPEC §3.2–3.4): partition of unity, affine
 * reproduction of closed and keep-centroid cages, the paper rule's rows against coordinates computed
 * here on an explicitly built window cage (which checks the window selection, the boundary loops and
 * the fan caps), the safeguard, the window growth, the extrapolation guard, bit-identical results for
 * any thread count, far-field compression (affine motions exact, convergence in theta, fit
 * positions, thread independence), progress and cancellation, input validation, allocation failures, real data
 * (rows of points on the horse reproduce the horse's animation exactly), and the build time on a
 * realistic size (printed, not asserted).
 */
#define _POSIX_C_SOURCE 200809L
#include "check.h"
#include "test_data.h"
#include "sat_internal.h"

#include <math.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#define PI 3.14159265358979323846

/* ------------------------------------------------------------------------------------------------
 * Cages built in code
 * --------------------------------------------------------------------------------------------- */

typedef struct cage {
  double *p;
  size_t nv;
  int32_t *t;
  size_t nt;
  double *l;       /* arc length per vertex */
  int n, segments; /* tube: ring size, segment count (rings = segments + 1) */
  double length;
} cage;

static void cage_free(cage *c) {
  free(c->p);
  free(c->t);
  free(c->l);
  memset(c, 0, sizeof *c);
}

/* Open tube of radius 1 along z in [0, length]: `segments` bands of 2n triangles, outward,
 * l = ring / segments. Vertex (ring k, i) has index k n + i. */
static cage make_tube(int n, int segments, double length) {
  cage c;
  memset(&c, 0, sizeof c);
  c.n = n;
  c.segments = segments;
  c.length = length;
  c.nv = (size_t)n * (size_t)(segments + 1);
  c.nt = 2 * (size_t)n * (size_t)segments;
  c.p = malloc(3 * c.nv * sizeof(double));
  c.l = malloc(c.nv * sizeof(double));
  c.t = malloc(3 * c.nt * sizeof(int32_t));
  for (int k = 0; k <= segments; k++) {
    for (int i = 0; i < n; i++) {
      const size_t v = (size_t)k * (size_t)n + (size_t)i;
      c.p[3 * v + 0] = cos(2 * PI * i / n);
      c.p[3 * v + 1] = sin(2 * PI * i / n);
      c.p[3 * v + 2] = length * k / segments;
      c.l[v] = (double)k / (double)segments;
    }
  }
  size_t f = 0;
  for (int k = 0; k < segments; k++) {
    for (int i = 0; i < n; i++) {
      const int32_t a = k * n + i, b = k * n + (i + 1) % n, cc = (k + 1) * n + (i + 1) % n, d = (k + 1) * n + i;
      const int32_t t[6] = {a, b, cc, a, cc, d};
      memcpy(c.t + 3 * f, t, sizeof t);
      f += 2;
    }
  }
  return c;
}

static size_t midpoint(double *p, size_t *nv, int32_t *mid, size_t stride, int32_t a, int32_t b) {
  const int32_t lo = a < b ? a : b, hi = a < b ? b : a;
  int32_t *slot = mid + (size_t)lo * stride + (size_t)hi;
  if (*slot >= 0) return (size_t)*slot;
  double *q = p + 3 * *nv;
  for (int k = 0; k < 3; k++) q[k] = 0.5 * (p[3 * a + k] + p[3 * b + k]);
  const double len = sat_v3_length(q);
  for (int k = 0; k < 3; k++) q[k] /= len;
  *slot = (int32_t)*nv;
  return (*nv)++;
}

/* Closed unit icosphere (2 subdivisions, 162 vertices, 320 triangles), outward, l = (z + 1) / 2. */
static cage make_icosphere(void) {
  const double g = (1.0 + sqrt(5.0)) / 2.0;
  const double base[12][3] = {{-1, g, 0}, {1, g, 0}, {-1, -g, 0}, {1, -g, 0}, {0, -1, g}, {0, 1, g},
                              {0, -1, -g}, {0, 1, -g}, {g, 0, -1}, {g, 0, 1}, {-g, 0, -1}, {-g, 0, 1}};
  const int32_t faces[20][3] = {{0, 11, 5}, {0, 5, 1}, {0, 1, 7}, {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4},
                                {11, 10, 2}, {10, 7, 6}, {7, 1, 8}, {3, 9, 4}, {3, 4, 2}, {3, 2, 6}, {3, 6, 8},
                                {3, 8, 9}, {4, 9, 5}, {2, 4, 11}, {6, 2, 10}, {8, 6, 7}, {9, 8, 1}};
  const size_t cap = 200;
  cage c;
  memset(&c, 0, sizeof c);
  c.p = malloc(3 * cap * sizeof(double));
  c.t = malloc(3 * 320 * sizeof(int32_t));
  c.nv = 12;
  c.nt = 20;
  for (int i = 0; i < 12; i++) {
    const double len = sat_v3_length(base[i]);
    for (int k = 0; k < 3; k++) c.p[3 * i + k] = base[i][k] / len;
  }
  memcpy(c.t, faces, sizeof faces);
  int32_t *mid = malloc(cap * cap * sizeof(int32_t));
  for (int level = 0; level < 2; level++) {
    for (size_t i = 0; i < cap * cap; i++) mid[i] = -1;
    int32_t *t2 = malloc(3 * 4 * c.nt * sizeof(int32_t));
    for (size_t f = 0; f < c.nt; f++) {
      const int32_t a = c.t[3 * f], b = c.t[3 * f + 1], d = c.t[3 * f + 2];
      const int32_t ab = (int32_t)midpoint(c.p, &c.nv, mid, cap, a, b);
      const int32_t bd = (int32_t)midpoint(c.p, &c.nv, mid, cap, b, d);
      const int32_t da = (int32_t)midpoint(c.p, &c.nv, mid, cap, d, a);
      const int32_t q[12] = {a, ab, da, b, bd, ab, d, da, bd, ab, bd, da};
      memcpy(t2 + 12 * f, q, sizeof q);
    }
    free(c.t);
    c.t = t2;
    c.nt *= 4;
  }
  free(mid);
  for (size_t f = 0; f < c.nt; f++) { /* outward: normal . centroid > 0 */
    int32_t *t = c.t + 3 * f;
    double e1[3], e2[3], nrm[3], gc[3];
    sat_v3_sub(e1, c.p + 3 * t[1], c.p + 3 * t[0]);
    sat_v3_sub(e2, c.p + 3 * t[2], c.p + 3 * t[0]);
    sat_v3_cross(nrm, e1, e2);
    for (int k = 0; k < 3; k++) gc[k] = c.p[3 * t[0] + k] + c.p[3 * t[1] + k] + c.p[3 * t[2] + k];
    if (sat_v3_dot(nrm, gc) < 0) {
      const int32_t s = t[1];
      t[1] = t[2];
      t[2] = s;
    }
  }
  c.l = malloc(c.nv * sizeof(double));
  for (size_t v = 0; v < c.nv; v++) c.l[v] = 0.5 * (c.p[3 * v + 2] + 1.0);
  return c;
}

/* ------------------------------------------------------------------------------------------------
 * Helpers
 * --------------------------------------------------------------------------------------------- */

static uint64_t rng = 0x2545F4914F6CDD1Dull;
static double rnd(void) {
  rng ^= rng << 13;
  rng ^= rng >> 7;
  rng ^= rng << 17;
  return (double)(rng >> 11) / 9007199254740992.0;
}
static double rnd_range(double a, double b) { return a + (b - a) * rnd(); }

static sat_weights_input base_input(const cage *c, const double *q, const double *ql, size_t nq) {
  sat_weights_input in;
  memset(&in, 0, sizeof in);
  in.cage_positions = c->p;
  in.cage_count = c->nv;
  in.roi_triangles = c->t;
  in.roi_triangle_count = c->nt;
  in.cage_l = c->l;
  in.query_positions = q;
  in.query_l = ql;
  in.query_count = nq;
  in.window = 0.18;
  in.hole = SAT_HOLE_PAPER;
  in.rho_min = 0.1;
  in.extrapolation_limit = 5.0;
  in.threads = 1;
  return in;
}

/* Random queries inside the tube (radius < 0.9), l = z / length. */
static void tube_queries(const cage *c, size_t nq, double *q, double *ql) {
  for (size_t i = 0; i < nq; i++) {
    const double r = 0.9 * sqrt(rnd()), a = rnd_range(0, 2 * PI), l = rnd();
    q[3 * i + 0] = r * cos(a);
    q[3 * i + 1] = r * sin(a);
    q[3 * i + 2] = l * c->length;
    ql[i] = l;
  }
}

/* Structural checks of a CSR weight matrix: sorted unique columns in range, rows summing to 1. */
static void check_csr(const sat_csr *W, size_t rows, size_t cols, double *r_worst_sum) {
  int ok = W->rows == rows && W->cols == cols && W->ptr && W->ptr[0] == 0;
  double worst = 0.0;
  for (size_t i = 0; ok && i < rows; i++) {
    double s = 0.0;
    if (W->ptr[i + 1] <= W->ptr[i]) ok = 0;
    for (size_t e = W->ptr[i]; e < W->ptr[i + 1]; e++) {
      if (W->col[e] < 0 || (size_t)W->col[e] >= cols) ok = 0;
      if (e > W->ptr[i] && W->col[e] <= W->col[e - 1]) ok = 0;
      if (!isfinite(W->val[e]) || W->val[e] == 0.0) ok = 0;
      s += W->val[e];
    }
    worst = fmax(worst, fabs(s - 1.0));
  }
  CHECK(ok);
  if (r_worst_sum) *r_worst_sum = worst;
}

/* max over rows (optionally only rows with flags & mask == 0) of |W (A P + b) - (A x + b)|. */
static double affine_error(const sat_csr *W, const double *P, size_t nv, const double *q, const uint8_t *flags,
                           uint8_t skip_mask, size_t *r_rows) {
  double A[9], b[3];
  for (int k = 0; k < 9; k++) A[k] = (k % 4 == 0 ? 1.0 : 0.0) + rnd_range(-0.5, 0.5);
  for (int k = 0; k < 3; k++) b[k] = rnd_range(-3, 3);
  double *moved = malloc(3 * nv * sizeof(double));
  for (size_t j = 0; j < nv; j++) {
    for (int k = 0; k < 3; k++) {
      moved[3 * j + k] = A[3 * k] * P[3 * j] + A[3 * k + 1] * P[3 * j + 1] + A[3 * k + 2] * P[3 * j + 2] + b[k];
    }
  }
  double worst = 0.0;
  size_t rows = 0;
  for (size_t i = 0; i < W->rows; i++) {
    if (flags && (flags[i] & skip_mask)) continue;
    rows++;
    double y[3] = {0, 0, 0}, ax[3];
    for (size_t e = W->ptr[i]; e < W->ptr[i + 1]; e++) {
      for (int k = 0; k < 3; k++) y[k] += W->val[e] * moved[3 * (size_t)W->col[e] + k];
    }
    const double *x = q + 3 * i;
    for (int k = 0; k < 3; k++) ax[k] = A[3 * k] * x[0] + A[3 * k + 1] * x[1] + A[3 * k + 2] * x[2] + b[k];
    worst = fmax(worst, sat_v3_dist(y, ax));
  }
  free(moved);
  if (r_rows) *r_rows = rows;
  return worst;
}

static void row_dense(const sat_csr *W, size_t i, double *dense, size_t cols) {
  memset(dense, 0, cols * sizeof(double));
  for (size_t e = W->ptr[i]; e < W->ptr[i + 1]; e++) dense[W->col[e]] = W->val[e];
}

/* ------------------------------------------------------------------------------------------------
 * Closed cage, whole ROI: rows reproduce affine motions; both hole rules agree bit for bit
 * --------------------------------------------------------------------------------------------- */

static void test_closed_whole(void) {
  cage c = make_icosphere();
  const size_t nq = 400;
  double *q = malloc(3 * nq * sizeof(double)), *ql = malloc(nq * sizeof(double));
  for (size_t i = 0; i < nq; i++) {
    double x[3];
    do {
      for (int k = 0; k < 3; k++) x[k] = rnd_range(-1.4, 1.4);
    } while (fabs(sat_v3_length(x) - 1.0) < 0.02);
    memcpy(q + 3 * i, x, sizeof x);
    ql[i] = 0.5 * (x[2] + 1.0);
  }
  sat_weights_input in = base_input(&c, q, ql, nq);
  in.window = 0.0;
  in.extrapolation_limit = 0.0; /* guard off: outside rows extrapolate on purpose */
  sat_csr W1, W2;
  uint8_t *f1 = malloc(nq), *f2 = malloc(nq);
  sat_weights_stats st;
  sat_error err;
  CHECK(sat_weights_build(&in, &W1, f1, &st, &err) == SAT_OK);
  in.hole = SAT_HOLE_KEEP_CENTROID;
  CHECK(sat_weights_build(&in, &W2, f2, NULL, &err) == SAT_OK);
  double worst_sum = 0.0;
  check_csr(&W1, nq, c.nv, &worst_sum);
  CHECK(worst_sum < 1e-12);
  int normal = 1;
  for (size_t i = 0; i < nq; i++) normal &= f1[i] == SAT_ROW_NORMAL && f2[i] == SAT_ROW_NORMAL;
  CHECK(normal);
  CHECK(st.keep_centroid_rows == 0 && st.shepard_rows == 0 && st.rejected_rows == 0 && st.grown_windows == 0);
  /* no holes: the two rules are the same computation */
  CHECK(W1.ptr[nq] == W2.ptr[nq] && memcmp(W1.col, W2.col, W1.ptr[nq] * sizeof(int32_t)) == 0 &&
        memcmp(W1.val, W2.val, W1.ptr[nq] * sizeof(double)) == 0);
  /* rows of points near the plane of some triangle carry the formula's ~1e-16 / |det| rounding
   * (see mvc.c and test_mvc): 1e-12 where every |det| >= 1e-3, 1e-8 everywhere */
  uint8_t *near_plane = malloc(nq);
  size_t well = 0;
  for (size_t i = 0; i < nq; i++) {
    double md = HUGE_VAL;
    for (size_t f = 0; f < c.nt; f++) {
      double u[3][3], bc[3];
      for (int k = 0; k < 3; k++) {
        sat_v3_sub(u[k], c.p + 3 * c.t[3 * f + k], q + 3 * i);
        const double len = sat_v3_length(u[k]);
        for (int m = 0; m < 3; m++) u[k][m] /= len;
      }
      sat_v3_cross(bc, u[1], u[2]);
      md = fmin(md, fabs(sat_v3_dot(u[0], bc)));
    }
    near_plane[i] = md < 1e-3;
    well += !near_plane[i];
  }
  size_t rows = 0;
  const double aerr_all = affine_error(&W1, c.p, c.nv, q, NULL, 0, NULL);
  const double aerr = affine_error(&W1, c.p, c.nv, q, near_plane, 1, &rows);
  printf("  closed icosphere, whole ROI: |row sum - 1| %.2e, affine reproduction %.2e over %zu rows with\n"
         "    min |det| >= 1e-3, %.2e over all %zu rows\n", worst_sum, aerr, rows, aerr_all, nq);
  CHECK(rows == well && rows > 100);
  CHECK(aerr < 1e-12);
  CHECK(aerr_all < 1e-8);
  free(near_plane);
  sat_csr_free(&W1);
  sat_csr_free(&W2);
  CHECK(W1.ptr == NULL && W1.rows == 0);
  free(f1);
  free(f2);
  free(q);
  free(ql);
  cage_free(&c);
}

/* ------------------------------------------------------------------------------------------------
 * Expected rows computed here on an explicitly built tube-section cage (rings k0..k1 + two caps)
 * --------------------------------------------------------------------------------------------- */

/* Paper-rule (keep = 0) or keep-centroid (keep = 1) row over the tube section k0..k1, written into
 * `dense` (cage vertex count). Returns rho = sum_real / sum_all. */
static double expected_section_row(const cage *c, int k0, int k1, const double x[3], int keep, double *dense) {
  const int n = c->n;
  const size_t real = (size_t)(k1 - k0 + 1) * (size_t)n, nv = real + 2;
  const size_t bands = (size_t)(k1 - k0), nt = 2 * (size_t)n * bands + 2 * (size_t)n;
  double *p = malloc(3 * nv * sizeof(double));
  int32_t *t = malloc(3 * nt * sizeof(int32_t));
  uint8_t *mu = malloc(nv);
  double *w = malloc(nv * sizeof(double)), *scratch = malloc(4 * nv * sizeof(double));
  memcpy(p, c->p + 3 * (size_t)k0 * (size_t)n, 3 * real * sizeof(double));
  memset(mu, 1, nv);
  mu[real] = mu[real + 1] = 0;
  double c0[3] = {0, 0, 0}, c1[3] = {0, 0, 0};
  for (int i = 0; i < n; i++) {
    sat_v3_add(c0, c0, p + 3 * i);
    sat_v3_add(c1, c1, p + 3 * ((size_t)(k1 - k0) * (size_t)n + (size_t)i));
  }
  for (int k = 0; k < 3; k++) {
    p[3 * real + k] = c0[k] / n;
    p[3 * (real + 1) + k] = c1[k] / n;
  }
  size_t f = 0;
  for (int k = 0; k < k1 - k0; k++) {
    for (int i = 0; i < n; i++) {
      const int32_t a = k * n + i, b = k * n + (i + 1) % n, cc = (k + 1) * n + (i + 1) % n, d = (k + 1) * n + i;
      const int32_t tt[6] = {a, b, cc, a, cc, d};
      memcpy(t + 3 * f, tt, sizeof tt);
      f += 2;
    }
  }
  const int32_t top = (k1 - k0) * n;
  for (int i = 0; i < n; i++) {
    /* bottom boundary half-edge i -> i+1, top boundary half-edge (i+1) -> i: caps (v, u, C) */
    const int32_t bottom_cap[3] = {(i + 1) % n, i, (int32_t)real};
    const int32_t top_cap[3] = {top + i, top + (i + 1) % n, (int32_t)real + 1};
    memcpy(t + 3 * f++, bottom_cap, sizeof bottom_cap);
    memcpy(t + 3 * f++, top_cap, sizeof top_cap);
  }
  double sum_all = 0.0;
  sat_mvc_weights(x, p, nv, mu, t, nt, w, scratch, &sum_all);
  double sum_real = 0.0;
  for (size_t j = 0; j < real; j++) sum_real += w[j];
  const double rho = sum_real / sum_all;
  memset(dense, 0, c->nv * sizeof(double));
  const size_t first = (size_t)k0 * (size_t)n;
  if (!keep) {
    for (size_t j = 0; j < real; j++) dense[first + j] = w[j] / sum_real;
  } else {
    sat_mvc_weights(x, p, nv, NULL, t, nt, w, scratch, NULL);
    double s = 0.0;
    for (size_t j = 0; j < nv; j++) s += w[j];
    for (size_t j = 0; j < real; j++) dense[first + j] = w[j] / s;
    for (int i = 0; i < n; i++) {
      dense[first + (size_t)i] += w[real] / s / n;
      dense[first + (size_t)top + (size_t)i] += w[real + 1] / s / n;
    }
  }
  free(p);
  free(t);
  free(mu);
  free(w);
  free(scratch);
  return rho;
}

/* The whole open tube: paper rows against the explicit cage; keep-centroid rows reproduce affine
 * motions; the safeguard at and beyond a hole. */
static void test_open_tube_whole(void) {
  cage c = make_tube(12, 8, 4.0);
  const size_t nq = 300;
  double *q = malloc(3 * (nq + 3) * sizeof(double)), *ql = malloc((nq + 3) * sizeof(double));
  tube_queries(&c, nq, q, ql);
  /* three special queries: the bottom hole's centroid, 0.3 beyond the bottom cap, outside the side */
  const double special[3][3] = {{0, 0, 0}, {0, 0, -0.3}, {1.3, 0.2, 2.0}};
  for (int s = 0; s < 3; s++) {
    memcpy(q + 3 * (nq + (size_t)s), special[s], sizeof special[s]);
    ql[nq + (size_t)s] = fmin(1.0, fmax(0.0, special[s][2] / c.length));
  }
  const size_t total = nq + 3;
  sat_weights_input in = base_input(&c, q, ql, total);
  in.window = -1.0;
  in.extrapolation_limit = 0.0;
  sat_csr W;
  uint8_t *flags = malloc(total);
  sat_weights_stats st;
  sat_error err;
  CHECK(sat_weights_build(&in, &W, flags, &st, &err) == SAT_OK);
  double worst_sum = 0.0;
  check_csr(&W, total, c.nv, &worst_sum);
  CHECK(worst_sum < 1e-12);
  double *dense = malloc(c.nv * sizeof(double)), *expect = malloc(c.nv * sizeof(double));
  double worst = 0.0;
  int flags_ok = 1;
  size_t compared = 0;
  for (size_t i = 0; i < nq; i++) {
    const double rho = expected_section_row(&c, 0, c.segments, q + 3 * i, 0, expect);
    const int keep = rho < 0.1;
    if (keep) expected_section_row(&c, 0, c.segments, q + 3 * i, 1, expect);
    if (flags[i] != (keep ? SAT_ROW_KEEP_CENTROID : SAT_ROW_NORMAL)) flags_ok = 0;
    row_dense(&W, i, dense, c.nv);
    double scale = 0.0, diff = 0.0;
    for (size_t j = 0; j < c.nv; j++) {
      scale = fmax(scale, fabs(expect[j]));
      diff = fmax(diff, fabs(dense[j] - expect[j]));
    }
    worst = fmax(worst, diff / scale);
    compared++;
  }
  printf("  open tube, whole ROI, paper rule: %zu rows match the explicit fan-filled cage to %.2e\n", compared, worst);
  CHECK(flags_ok);
  CHECK(worst < 1e-12);
  /* at the hole's centroid the direction to C is undefined: keep-centroid, i.e. 1/n on the ring */
  row_dense(&W, nq, dense, c.nv);
  CHECK(flags[nq] == SAT_ROW_KEEP_CENTROID);
  int ring_ok = 1;
  for (size_t j = 0; j < c.nv; j++) ring_ok &= fabs(dense[j] - (j < (size_t)c.n ? 1.0 / c.n : 0.0)) < 1e-15;
  CHECK(ring_ok);
  /* beyond the cap rho falls below rho_min */
  CHECK(flags[nq + 1] == SAT_ROW_KEEP_CENTROID);
  CHECK(flags[nq + 2] == SAT_ROW_NORMAL);
  CHECK(st.keep_centroid_rows >= 2);
  sat_csr_free(&W);

  /* keep-centroid: exact affine reproduction for every row, inside or out */
  in.hole = SAT_HOLE_KEEP_CENTROID;
  CHECK(sat_weights_build(&in, &W, flags, &st, &err) == SAT_OK);
  size_t rows = 0;
  const double aerr = affine_error(&W, c.p, c.nv, q, flags, SAT_ROW_SHEPARD, &rows);
  printf("  open tube, whole ROI, keep-centroid: affine reproduction %.2e over %zu rows\n", aerr, rows);
  CHECK(rows == total);
  CHECK(aerr < 1e-11);
  /* the paper rule does not reproduce affine motions (SPEC §3.2) */
  in.hole = SAT_HOLE_PAPER;
  sat_csr Wp;
  CHECK(sat_weights_build(&in, &Wp, flags, NULL, &err) == SAT_OK);
  const double perr = affine_error(&Wp, c.p, c.nv, q, flags, SAT_ROW_KEEP_CENTROID, NULL);
  printf("  open tube, whole ROI, paper rule: affine error %.2e (expected to be large)\n", perr);
  CHECK(perr > 1e-3);
  sat_csr_free(&Wp);
  sat_csr_free(&W);
  free(dense);
  free(expect);
  free(flags);
  free(q);
  free(ql);
  cage_free(&c);
}

/* ------------------------------------------------------------------------------------------------
 * Window (SPEC §3.3): columns in the window, rows equal to the explicit section cage, growth
 * --------------------------------------------------------------------------------------------- */

static void window_rings(const cage *c, double l, double r, int *k0, int *k1) {
  const double lo = fmax(0.0, l - 0.5 * r), hi = fmin(1.0, l + 0.5 * r);
  *k0 = -1;
  *k1 = -1;
  for (int k = 0; k < c->segments; k++) {
    if (c->l[(size_t)k * (size_t)c->n] >= lo && c->l[(size_t)(k + 1) * (size_t)c->n] <= hi) {
      if (*k0 < 0) *k0 = k;
      *k1 = k + 1;
    }
  }
}

static void test_window(void) {
  cage c = make_tube(16, 50, 10.0);
  const size_t nq = 400;
  double *q = malloc(3 * nq * sizeof(double)), *ql = malloc(nq * sizeof(double));
  tube_queries(&c, nq, q, ql);
  sat_weights_input in = base_input(&c, q, ql, nq);
  sat_csr W;
  uint8_t *flags = malloc(nq);
  sat_weights_stats st;
  sat_error err;
  CHECK(sat_weights_build(&in, &W, flags, &st, &err) == SAT_OK);
  double worst_sum = 0.0;
  check_csr(&W, nq, c.nv, &worst_sum);
  CHECK(worst_sum < 1e-12);
  double *dense = malloc(c.nv * sizeof(double)), *expect = malloc(c.nv * sizeof(double));
  int in_window = 1, flags_ok = 1;
  double worst = 0.0;
  for (size_t i = 0; i < nq; i++) {
    const double lo = fmax(0.0, ql[i] - 0.09), hi = fmin(1.0, ql[i] + 0.09);
    for (size_t e = W.ptr[i]; e < W.ptr[i + 1]; e++) {
      const double l = c.l[W.col[e]];
      if (l < lo || l > hi) in_window = 0;
    }
    int k0, k1;
    window_rings(&c, ql[i], 0.18, &k0, &k1);
    const double rho = expected_section_row(&c, k0, k1, q + 3 * i, 0, expect);
    if (rho < 0.1) expected_section_row(&c, k0, k1, q + 3 * i, 1, expect);
    if (flags[i] != (rho < 0.1 ? SAT_ROW_KEEP_CENTROID : SAT_ROW_NORMAL)) flags_ok = 0;
    row_dense(&W, i, dense, c.nv);
    double scale = 0.0, diff = 0.0;
    for (size_t j = 0; j < c.nv; j++) {
      scale = fmax(scale, fabs(expect[j]));
      diff = fmax(diff, fabs(dense[j] - expect[j]));
    }
    worst = fmax(worst, diff / scale);
  }
  printf("  tube window r = 0.18: rows match the explicit section cages to %.2e (%zu keep-centroid rows)\n", worst,
         st.keep_centroid_rows);
  CHECK(in_window);
  CHECK(flags_ok);
  CHECK(worst < 1e-12);
  CHECK(st.grown_windows == 0);
  sat_csr_free(&W);

  /* keep-centroid makes every window cage affine-exact, in the exact and in the binned mode */
  in.hole = SAT_HOLE_KEEP_CENTROID;
  for (size_t bins = 0; bins <= 16; bins += 16) {
    in.window_bins = bins;
    CHECK(sat_weights_build(&in, &W, flags, &st, &err) == SAT_OK);
    size_t rows = 0;
    const double aerr = affine_error(&W, c.p, c.nv, q, flags, SAT_ROW_SHEPARD, &rows);
    printf("  tube window r = 0.18, keep-centroid, %s: affine reproduction %.2e over %zu rows\n",
           bins ? "16 bins per window" : "exact windows", aerr, rows);
    CHECK(rows == nq);
    CHECK(aerr < 1e-11);
    if (bins) {
      /* the binned windows are centred at the bin centres */
      int binned_ok = 1;
      const double width = 0.18 / 16;
      for (size_t i = 0; i < nq; i++) {
        const double centre = (floor(ql[i] / width) + 0.5) * width;
        const double lo = fmax(0.0, centre - 0.09), hi = fmin(1.0, centre + 0.09);
        for (size_t e = W.ptr[i]; e < W.ptr[i + 1]; e++) binned_ok &= c.l[W.col[e]] >= lo && c.l[W.col[e]] <= hi;
      }
      CHECK(binned_ok);
    }
    sat_csr_free(&W);
  }

  /* a window narrower than a band holds no triangle: grown by x1.5 until it holds 4 */
  in.hole = SAT_HOLE_PAPER;
  in.window_bins = 0;
  in.window = 0.001;
  CHECK(sat_weights_build(&in, &W, flags, &st, &err) == SAT_OK);
  check_csr(&W, nq, c.nv, &worst_sum);
  int grown = 1, narrow = 1;
  for (size_t i = 0; i < nq; i++) {
    grown &= (flags[i] & SAT_ROW_GROWN) != 0;
    double lmin = 1.0, lmax = 0.0;
    for (size_t e = W.ptr[i]; e < W.ptr[i + 1]; e++) {
      lmin = fmin(lmin, c.l[W.col[e]]);
      lmax = fmax(lmax, c.l[W.col[e]]);
    }
    /* the smallest grown window 0.001 x 1.5^k that covers a band of width 0.02 is below 0.06 */
    narrow &= lmax - lmin > 0.0 && lmax - lmin <= 0.06 + 1e-12;
  }
  CHECK(grown);
  CHECK(narrow);
  CHECK(st.grown_windows == nq);
  sat_csr_free(&W);
  free(dense);
  free(expect);
  free(flags);
  free(q);
  free(ql);
  cage_free(&c);
}

/* ------------------------------------------------------------------------------------------------
 * Non-manifold boundary vertices: two open tubes touching along one line of vertices
 * --------------------------------------------------------------------------------------------- */

/* Tube A around (-1, 0) and tube B around (+1, 0), radius 1, n per ring, rings along z: B's vertex
 * at angle pi is A's vertex at angle 0, so the first and last rings have one vertex where two
 * boundary loops meet. Arriving there along A's ring, A's next edge turns by 2 pi / n and B's
 * outgoing edge turns back by almost pi: the smallest turn keeps the four loops apart. */
static void test_nonmanifold(void) {
  const int n = 12, segments = 6;
  const double length = 3.0;
  const size_t per_tube = (size_t)n * (size_t)(segments + 1);
  cage c;
  memset(&c, 0, sizeof c);
  c.nv = 2 * per_tube - (size_t)(segments + 1);
  c.nt = 4 * (size_t)n * (size_t)segments;
  c.p = malloc(3 * c.nv * sizeof(double));
  c.l = malloc(c.nv * sizeof(double));
  c.t = malloc(3 * c.nt * sizeof(int32_t));
  int32_t *id = malloc(2 * per_tube * sizeof(int32_t)); /* (tube, ring, i) -> vertex */
  size_t nv = 0;
  for (int tube = 0; tube < 2; tube++) {
    for (int k = 0; k <= segments; k++) {
      for (int i = 0; i < n; i++) {
        const size_t slot = (size_t)tube * per_tube + (size_t)k * (size_t)n + (size_t)i;
        if (tube == 1 && i == n / 2) {
          id[slot] = id[(size_t)k * (size_t)n + (size_t)(3 * n / 4)];
          continue;
        }
        /* A's vertex 3n/4 (not its first, where a loop would start and close without a choice) is
         * at angle 0, the touching point (0, 0) */
        const double a = tube ? 2 * PI * i / n : 2 * PI * (i - 3 * n / 4) / n, cx = tube ? 1.0 : -1.0;
        c.p[3 * nv + 0] = cx + cos(a);
        c.p[3 * nv + 1] = sin(a);
        c.p[3 * nv + 2] = length * k / segments;
        c.l[nv] = (double)k / segments;
        id[slot] = (int32_t)nv++;
      }
    }
  }
  CHECK(nv == c.nv);
  size_t f = 0;
  for (int tube = 0; tube < 2; tube++) {
    const int32_t *m = id + (size_t)tube * per_tube;
    for (int k = 0; k < segments; k++) {
      for (int i = 0; i < n; i++) {
        const int32_t a = m[k * n + i], b = m[k * n + (i + 1) % n], cc = m[(k + 1) * n + (i + 1) % n],
                      d = m[(k + 1) * n + i];
        const int32_t t[6] = {a, b, cc, a, cc, d};
        memcpy(c.t + 3 * f, t, sizeof t);
        f += 2;
      }
    }
  }
  /* the explicit cage: four loops (bottom and top of each tube), fanned to their ring centroids */
  const size_t real = c.nv, nvc = real + 4, ntc = c.nt + 4 * (size_t)n;
  double *p = malloc(3 * nvc * sizeof(double));
  int32_t *t = malloc(3 * ntc * sizeof(int32_t));
  uint8_t *mu = malloc(nvc);
  memcpy(p, c.p, 3 * real * sizeof(double));
  memcpy(t, c.t, 3 * c.nt * sizeof(int32_t));
  memset(mu, 1, nvc);
  f = c.nt;
  for (int tube = 0; tube < 2; tube++) {
    for (int end = 0; end < 2; end++) {
      const int32_t *ring = id + (size_t)tube * per_tube + (size_t)(end ? segments : 0) * (size_t)n;
      const size_t cidx = real + (size_t)(2 * tube + end);
      double cen[3] = {0, 0, 0};
      for (int i = 0; i < n; i++) sat_v3_add(cen, cen, c.p + 3 * ring[i]);
      for (int k = 0; k < 3; k++) p[3 * cidx + k] = cen[k] / n;
      mu[cidx] = 0;
      for (int i = 0; i < n; i++) {
        /* bottom: half-edge i -> i+1, cap (i+1, i, C); top: half-edge i+1 -> i, cap (i, i+1, C) */
        const int32_t u = ring[i], v = ring[(i + 1) % n];
        const int32_t cap[3] = {end ? u : v, end ? v : u, (int32_t)cidx};
        memcpy(t + 3 * f++, cap, sizeof cap);
      }
    }
  }
  const size_t nq = 200;
  double *q = malloc(3 * nq * sizeof(double)), *ql = malloc(nq * sizeof(double));
  for (size_t i = 0; i < nq; i++) {
    const double r = 0.9 * sqrt(rnd()), a = rnd_range(0, 2 * PI), l = rnd(), cx = (i & 1) ? 1.0 : -1.0;
    q[3 * i + 0] = cx + r * cos(a);
    q[3 * i + 1] = r * sin(a);
    q[3 * i + 2] = l * length;
    ql[i] = l;
  }
  sat_weights_input in = base_input(&c, q, ql, nq);
  in.window = 0.0;
  sat_csr W;
  uint8_t *flags = malloc(nq);
  sat_weights_stats st;
  sat_error err;
  CHECK(sat_weights_build(&in, &W, flags, &st, &err) == SAT_OK);
  check_csr(&W, nq, c.nv, NULL);
  double *w = malloc(nvc * sizeof(double)), *scratch = malloc(4 * nvc * sizeof(double));
  double *dense = malloc(c.nv * sizeof(double));
  double worst = 0.0;
  int flags_ok = 1;
  for (size_t i = 0; i < nq; i++) {
    double sum_all = 0.0, sum_real = 0.0, scale = 0.0, diff = 0.0;
    sat_mvc_weights(q + 3 * i, p, nvc, mu, t, ntc, w, scratch, &sum_all);
    for (size_t j = 0; j < real; j++) sum_real += w[j];
    if (sum_real / sum_all < 0.1) {
      flags_ok &= flags[i] == SAT_ROW_KEEP_CENTROID;
      continue;
    }
    flags_ok &= flags[i] == SAT_ROW_NORMAL;
    row_dense(&W, i, dense, c.nv);
    for (size_t j = 0; j < real; j++) {
      scale = fmax(scale, fabs(w[j] / sum_real));
      diff = fmax(diff, fabs(dense[j] - w[j] / sum_real));
    }
    worst = fmax(worst, diff / scale);
  }
  printf("  two tubes touching at non-manifold boundary vertices: rows match four separate loops to %.2e\n"
         "    (%zu rows through a non-manifold vertex)\n",
         worst, st.nonmanifold_rows);
  CHECK(flags_ok);
  CHECK(worst < 1e-12);
  CHECK(st.nonmanifold_rows == nq);
  /* the chained loops close the surface: keep-centroid reproduces affine motions */
  sat_csr_free(&W);
  in.hole = SAT_HOLE_KEEP_CENTROID;
  in.extrapolation_limit = 0.0;
  CHECK(sat_weights_build(&in, &W, flags, &st, &err) == SAT_OK);
  const double aerr = affine_error(&W, c.p, c.nv, q, NULL, 0, NULL);
  CHECK(aerr < 1e-11);
  sat_csr_free(&W);
  free(w);
  free(scratch);
  free(dense);
  free(flags);
  free(q);
  free(ql);
  free(p);
  free(t);
  free(mu);
  free(id);
  cage_free(&c);
}

/* ------------------------------------------------------------------------------------------------
 * Extrapolation guard (SPEC §3.2)
 * --------------------------------------------------------------------------------------------- */

static void test_guard(void) {
  cage c = make_tube(16, 20, 6.0);
  const double q[9] = {0.2, 0.1, 3.0, 12.0, 0.0, 3.0, 0.0, 0.5, 2.9};
  const double ql[3] = {0.5, 0.5, 2.9 / 6.0};
  for (int rule = 0; rule < 2; rule++) {
    sat_weights_input in = base_input(&c, q, ql, 3);
    in.hole = rule ? SAT_HOLE_KEEP_CENTROID : SAT_HOLE_PAPER;
    sat_csr W;
    uint8_t flags[3];
    sat_weights_stats st;
    sat_error err;
    CHECK(sat_weights_build(&in, &W, flags, &st, &err) == SAT_OK);
    check_csr(&W, 3, c.nv, NULL);
    CHECK(flags[0] == SAT_ROW_NORMAL);
    CHECK(flags[2] == SAT_ROW_NORMAL);
    /* 12 radii beyond the side of the cage: sum |lambda| >= |x| / radius > 5, so the row is rejected
     * and holds Shepard weights (positive, summing to 1) */
    CHECK(flags[1] == (SAT_ROW_REJECTED | SAT_ROW_SHEPARD));
    int positive = 1;
    double s = 0.0;
    for (size_t e = W.ptr[1]; e < W.ptr[2]; e++) {
      positive &= W.val[e] > 0.0;
      s += W.val[e];
    }
    CHECK(positive);
    CHECK_NEAR(s, 1.0, 1e-12);
    /* Shepard: 1 / d^2 over the window's vertices, normalized */
    double total = 0.0, worst_shepard = 0.0;
    for (size_t e = W.ptr[1]; e < W.ptr[2]; e++) total += 1.0 / pow(sat_v3_dist(c.p + 3 * (size_t)W.col[e], q + 3), 2);
    for (size_t e = W.ptr[1]; e < W.ptr[2]; e++) {
      const double want = 1.0 / pow(sat_v3_dist(c.p + 3 * (size_t)W.col[e], q + 3), 2) / total;
      worst_shepard = fmax(worst_shepard, fabs(W.val[e] - want));
    }
    CHECK(worst_shepard < 1e-15);
    /* the window's vertices: rings with l in [0.41, 0.59], i.e. rings 9 .. 11 of 20 */
    CHECK(W.ptr[2] - W.ptr[1] == 3 * (size_t)c.n);
    CHECK(st.rejected_rows == 1 && st.shepard_rows == 1);
    /* with the guard off the same row is the extrapolating MVC row */
    sat_csr W0;
    in.extrapolation_limit = 0.0;
    CHECK(sat_weights_build(&in, &W0, flags, &st, &err) == SAT_OK);
    double abs_sum = 0.0;
    for (size_t e = W0.ptr[1]; e < W0.ptr[2]; e++) abs_sum += fabs(W0.val[e]);
    CHECK(abs_sum > 5.0);
    CHECK(st.rejected_rows == 0 && (flags[1] & SAT_ROW_REJECTED) == 0);
    sat_csr_free(&W0);
    sat_csr_free(&W);
  }
  cage_free(&c);
}

/* ------------------------------------------------------------------------------------------------
 * Threads, progress, cancellation, validation, allocation failures
 * --------------------------------------------------------------------------------------------- */

static int same_csr(const sat_csr *a, const sat_csr *b) {
  return a->rows == b->rows && a->cols == b->cols && memcmp(a->ptr, b->ptr, (a->rows + 1) * sizeof(size_t)) == 0 &&
         memcmp(a->col, b->col, a->ptr[a->rows] * sizeof(int32_t)) == 0 &&
         memcmp(a->val, b->val, a->ptr[a->rows] * sizeof(double)) == 0;
}

static void test_threads(void) {
  cage c = make_tube(20, 25, 10.0);
  const size_t nq = 2000;
  double *q = malloc(3 * nq * sizeof(double)), *ql = malloc(nq * sizeof(double));
  tube_queries(&c, nq, q, ql);
  for (size_t i = 0; i < nq; i += 10) q[3 * i] += 1.5; /* some outside the cage */
  for (size_t bins = 0; bins <= 16; bins += 16) {
    for (int rule = 0; rule < 2; rule++) {
      sat_weights_input in = base_input(&c, q, ql, nq);
      in.window_bins = bins;
      in.hole = rule ? SAT_HOLE_KEEP_CENTROID : SAT_HOLE_PAPER;
      sat_csr W1, W2, W3;
      uint8_t *f1 = malloc(nq), *f2 = malloc(nq), *f3 = malloc(nq);
      sat_error err;
      CHECK(sat_weights_build(&in, &W1, f1, NULL, &err) == SAT_OK);
      in.threads = 2;
      CHECK(sat_weights_build(&in, &W2, f2, NULL, &err) == SAT_OK);
      in.threads = 3;
      CHECK(sat_weights_build(&in, &W3, f3, NULL, &err) == SAT_OK);
      CHECK(same_csr(&W1, &W2) && memcmp(f1, f2, nq) == 0);
      CHECK(same_csr(&W1, &W3) && memcmp(f1, f3, nq) == 0);
      sat_csr_free(&W1);
      sat_csr_free(&W2);
      sat_csr_free(&W3);
      free(f1);
      free(f2);
      free(f3);
    }
  }
  free(q);
  free(ql);
  cage_free(&c);
}

/* ------------------------------------------------------------------------------------------------
 * Far-field compression (farfield.c)
 * --------------------------------------------------------------------------------------------- */

/* y = W dP, far entries included (the deform stage's own two steps) */
static void product(const sat_csr *W, const double *dP, double *y) {
  if (W->tree) sat_ftree_moments(W->tree, dP);
  for (size_t r = 0; r < W->rows; r++) {
    double d[3] = {0.0, 0.0, 0.0};
    for (size_t e = W->ptr[r]; e < W->ptr[r + 1]; e++)
      for (int c = 0; c < 3; c++) d[c] += W->val[e] * dP[3 * (size_t)W->col[e] + (size_t)c];
    if (W->tree) {
      const size_t b = W->far_ptr[r];
      sat_ftree_apply(W->tree, W->far_node + b, W->far_coef + 4 * b, W->far_ptr[r + 1] - b, d);
    }
    memcpy(y + 3 * r, d, sizeof d);
  }
}

static double max_diff(const double *a, const double *b, size_t n) {
  double m = 0.0;
  for (size_t i = 0; i < n; i++) m = fmax(m, fabs(a[i] - b[i]));
  return m;
}

static int same_far(const sat_csr *a, const sat_csr *b) {
  if (!same_csr(a, b) || !a->far_ptr || !b->far_ptr) return 0;
  const size_t nf = a->far_ptr[a->rows];
  return memcmp(a->far_ptr, b->far_ptr, (a->rows + 1) * sizeof(size_t)) == 0 &&
         memcmp(a->far_node, b->far_node, nf * sizeof(int32_t)) == 0 &&
         memcmp(a->far_coef, b->far_coef, 4 * nf * sizeof(double)) == 0;
}

/* Affine motions are reproduced to rounding, whatever theta; a bending motion converges as theta
 * falls; rows, flags and the result do not depend on the thread count; the far entries fit the
 * motion in fit_positions when given. */
static void test_far_field(void) {
  cage c = make_tube(16, 60, 10.0);
  const size_t nq = 800;
  double *q = malloc(3 * nq * sizeof(double)), *ql = malloc(nq * sizeof(double));
  tube_queries(&c, nq, q, ql);
  for (size_t i = 0; i < nq; i += 10) q[3 * i] += 1.5; /* some outside the cage */
  double *dP = malloc(3 * c.nv * sizeof(double)), *y0 = malloc(3 * nq * sizeof(double)),
         *y1 = malloc(3 * nq * sizeof(double));
  uint8_t *f0 = malloc(nq), *f1 = malloc(nq);
  sat_error err;
  sat_weights_input in = base_input(&c, q, ql, nq);
  sat_csr W0;
  CHECK(sat_weights_build(&in, &W0, f0, NULL, &err) == SAT_OK);
  CHECK(W0.tree == NULL && W0.far_ptr == NULL);

  /* an affine motion: exact for every theta */
  double A[9], t[3] = {0.3, -0.2, 0.5};
  for (int k = 0; k < 9; k++) A[k] = (k % 4 == 0 ? 1.0 : 0.0) + rnd_range(-0.5, 0.5);
  for (size_t v = 0; v < c.nv; v++)
    for (int r = 0; r < 3; r++)
      dP[3 * v + r] = A[3 * r] * c.p[3 * v] + A[3 * r + 1] * c.p[3 * v + 1] + A[3 * r + 2] * c.p[3 * v + 2] + t[r];
  product(&W0, dP, y0);
  const double thetas[3] = {0.5, 0.25, 0.1};
  double err_bend[3];
  for (int i = 0; i < 3; i++) {
    in.far_theta = thetas[i];
    sat_csr W1;
    CHECK(sat_weights_build(&in, &W1, f1, NULL, &err) == SAT_OK);
    CHECK(W1.tree != NULL && W1.rows == nq && memcmp(f0, f1, nq) == 0);
    CHECK(W1.far_ptr[nq] > 0);                   /* far entries exist */
    CHECK(W1.ptr[nq] < W0.ptr[nq]);             /* and replace near ones */
    product(&W1, dP, y1);
    CHECK(max_diff(y0, y1, 3 * nq) <= 1e-12);
    if (i == 0) printf("  far field theta 0.5: %zu near + %zu far entries for %zu exact\n", W1.ptr[nq],
                       W1.far_ptr[nq], W0.ptr[nq]);
    sat_csr_free(&W1);
  }
  /* a bend (rotation growing along the tube): the error falls with theta */
  for (size_t v = 0; v < c.nv; v++) {
    const double z = c.p[3 * v + 2], a = 0.02 * z * z;
    dP[3 * v + 0] = 0.0;
    dP[3 * v + 1] = c.p[3 * v + 1] * (cos(a) - 1.0) - z * sin(a);
    dP[3 * v + 2] = c.p[3 * v + 1] * sin(a) + z * (cos(a) - 1.0);
  }
  double scale = 0.0;
  for (size_t i = 0; i < 3 * c.nv; i++) scale = fmax(scale, fabs(dP[i]));
  product(&W0, dP, y0);
  for (int i = 0; i < 3; i++) {
    in.far_theta = thetas[i];
    sat_csr W1;
    CHECK(sat_weights_build(&in, &W1, f1, NULL, &err) == SAT_OK);
    product(&W1, dP, y1);
    err_bend[i] = max_diff(y0, y1, 3 * nq) / scale;
    sat_csr_free(&W1);
  }
  printf("  far field, bend: worst error / largest displacement %.1e, %.1e, %.1e at theta 0.5, 0.25, 0.1\n",
         err_bend[0], err_bend[1], err_bend[2]);
  CHECK(err_bend[0] > err_bend[1] && err_bend[1] > err_bend[2]);
  CHECK(err_bend[0] < 0.05 && err_bend[2] < 1e-3);

  /* threads: bit-identical compressed matrices */
  in.far_theta = 0.5;
  {
    sat_csr W1, W2;
    in.threads = 1;
    CHECK(sat_weights_build(&in, &W1, f0, NULL, &err) == SAT_OK);
    in.threads = 2;
    CHECK(sat_weights_build(&in, &W2, f1, NULL, &err) == SAT_OK);
    CHECK(same_far(&W1, &W2) && memcmp(f0, f1, nq) == 0);
    sat_csr_free(&W1);
    sat_csr_free(&W2);
    in.threads = 1;
  }
  /* fit positions: a motion affine in them (not in the cage) is reproduced exactly */
  {
    double *fit = malloc(3 * c.nv * sizeof(double));
    for (size_t v = 0; v < c.nv; v++) {
      const double *p = c.p + 3 * v, a = 0.1 * p[2]; /* a twist: not affine in the cage positions */
      fit[3 * v + 0] = cos(a) * p[0] - sin(a) * p[1];
      fit[3 * v + 1] = sin(a) * p[0] + cos(a) * p[1];
      fit[3 * v + 2] = 2.0 * p[2];
    }
    for (size_t v = 0; v < c.nv; v++)
      for (int r = 0; r < 3; r++)
        dP[3 * v + r] = A[3 * r] * fit[3 * v] + A[3 * r + 1] * fit[3 * v + 1] + A[3 * r + 2] * fit[3 * v + 2] + t[r];
    product(&W0, dP, y0);
    sat_csr W1;
    in.fit_positions = fit;
    CHECK(sat_weights_build(&in, &W1, f1, NULL, &err) == SAT_OK);
    product(&W1, dP, y1);
    CHECK(max_diff(y0, y1, 3 * nq) <= 1e-9);
    sat_csr_free(&W1);
    /* without them the same motion is only approximated: the option matters */
    in.fit_positions = NULL;
    CHECK(sat_weights_build(&in, &W1, f1, NULL, &err) == SAT_OK);
    product(&W1, dP, y1);
    CHECK(max_diff(y0, y1, 3 * nq) > 1e-6);
    sat_csr_free(&W1);
    free(fit);
  }
  sat_csr_free(&W0);
  free(dP);
  free(y0);
  free(y1);
  free(f0);
  free(f1);
  free(q);
  free(ql);
  cage_free(&c);
}

typedef struct progress_log {
  pthread_t caller;
  int calls, wrong_thread, not_increasing, cancel_at;
  double last;
} progress_log;

static int on_progress(void *user, const char *stage, double fraction) {
  progress_log *log = user;
  log->calls++;
  if (!pthread_equal(pthread_self(), log->caller)) log->wrong_thread++;
  if (!(fraction > log->last) || fraction > 1.0 || strcmp(stage, "weights") != 0) log->not_increasing++;
  log->last = fraction;
  return log->cancel_at > 0 && log->calls >= log->cancel_at;
}

static void test_progress(void) {
  cage c = make_tube(12, 30, 6.0);
  const size_t nq = 6000;
  double *q = malloc(3 * nq * sizeof(double)), *ql = malloc(nq * sizeof(double));
  tube_queries(&c, nq, q, ql);
  sat_weights_input in = base_input(&c, q, ql, nq);
  in.threads = 2;
  in.progress = on_progress;
  progress_log log;
  memset(&log, 0, sizeof log);
  log.caller = pthread_self();
  in.progress_user = &log;
  sat_csr W;
  sat_error err;
  CHECK(sat_weights_build(&in, &W, NULL, NULL, &err) == SAT_OK);
  CHECK(log.calls >= 2);
  CHECK(log.wrong_thread == 0);
  CHECK(log.not_increasing == 0);
  CHECK(log.last == 1.0);
  sat_csr_free(&W);
  /* cancelling at the first report: SAT_ERROR_CANCELLED, nothing left in the output */
  memset(&log, 0, sizeof log);
  log.caller = pthread_self();
  log.cancel_at = 1;
  uint8_t *flags = malloc(nq);
  memset(flags, 0xAB, nq);
  W.rows = 77;
  CHECK(sat_weights_build(&in, &W, flags, NULL, &err) == SAT_ERROR_CANCELLED);
  CHECK(err.status == SAT_ERROR_CANCELLED && strcmp(err.stage, "weights") == 0);
  CHECK(W.rows == 0 && W.ptr == NULL && W.col == NULL && W.val == NULL);
  CHECK(flags[0] == 0xAB && flags[nq - 1] == 0xAB);
  CHECK(log.calls == 1);
  free(flags);
  free(q);
  free(ql);
  cage_free(&c);
}

static void test_validation(void) {
  cage c = make_tube(8, 4, 2.0);
  double q[6] = {0.1, 0.1, 1.0, 0.0, 0.2, 0.5}, ql[2] = {0.5, 0.25};
  sat_csr W;
  sat_error err;
  sat_weights_input in = base_input(&c, q, ql, 2);
  CHECK(sat_weights_build(NULL, &W, NULL, NULL, &err) == SAT_ERROR_ARGUMENT);
  CHECK(sat_weights_build(&in, NULL, NULL, NULL, &err) == SAT_ERROR_ARGUMENT);
  q[4] = NAN;
  CHECK(sat_weights_build(&in, &W, NULL, NULL, &err) == SAT_ERROR_ARGUMENT);
  CHECK(err.index == 1 && strcmp(err.stage, "weights") == 0);
  printf("  message: %s\n", err.message);
  q[4] = 0.2;
  ql[1] = INFINITY;
  CHECK(sat_weights_build(&in, &W, NULL, NULL, &err) == SAT_ERROR_ARGUMENT);
  ql[1] = 0.25;
  const int32_t saved = c.t[7];
  c.t[7] = (int32_t)c.nv;
  CHECK(sat_weights_build(&in, &W, NULL, NULL, &err) == SAT_ERROR_ARGUMENT);
  CHECK(err.index == 2);
  printf("  message: %s\n", err.message);
  c.t[7] = c.t[6];
  CHECK(sat_weights_build(&in, &W, NULL, NULL, &err) == SAT_ERROR_ARGUMENT);
  c.t[7] = saved;
  in.roi_triangle_count = 0;
  CHECK(sat_weights_build(&in, &W, NULL, NULL, &err) == SAT_ERROR_GEOMETRY);
  printf("  message: %s\n", err.message);
  in.roi_triangle_count = c.nt;
  in.hole = (sat_hole_rule)7;
  CHECK(sat_weights_build(&in, &W, NULL, NULL, &err) == SAT_ERROR_ARGUMENT);
  in.hole = SAT_HOLE_PAPER;
  in.window = NAN;
  CHECK(sat_weights_build(&in, &W, NULL, NULL, &err) == SAT_ERROR_ARGUMENT);
  in.window = 0.18;
  c.p[5] = INFINITY;
  CHECK(sat_weights_build(&in, &W, NULL, NULL, &err) == SAT_ERROR_ARGUMENT);
  c.p[5] = 0.0;
  /* no queries: an empty matrix */
  in.query_count = 0;
  CHECK(sat_weights_build(&in, &W, NULL, NULL, &err) == SAT_OK);
  CHECK(W.rows == 0 && W.cols == c.nv && W.ptr && W.ptr[0] == 0);
  sat_csr_free(&W);
  sat_csr_free(NULL);
  cage_free(&c);
}

/* the worker threads grow their output arenas, so the hook is called concurrently */
static long fail_after = -1;
static atomic_long alloc_count;
static void *failing_malloc(void *user, size_t size) {
  (void)user;
  if (fail_after >= 0 && atomic_fetch_add(&alloc_count, 1) >= fail_after) return NULL;
  return malloc(size);
}
static void *failing_realloc(void *user, void *ptr, size_t size) {
  (void)user;
  if (fail_after >= 0 && atomic_fetch_add(&alloc_count, 1) >= fail_after) return NULL;
  return realloc(ptr, size);
}
static void plain_free(void *user, void *ptr) {
  (void)user;
  free(ptr);
}

static void test_out_of_memory(void) {
  cage c = make_tube(12, 20, 4.0);
  const size_t nq = 600; /* enough rows to make the output arenas grow */
  double *q = malloc(3 * nq * sizeof(double)), *ql = malloc(nq * sizeof(double));
  tube_queries(&c, nq, q, ql);
  for (int far = 0; far < 2; far++) {
  sat_weights_input in = base_input(&c, q, ql, nq);
  in.threads = 2;
  in.far_theta = far ? 0.5 : 0.0;
  const sat_allocator hook = {failing_malloc, failing_realloc, plain_free, NULL};
  sat_set_allocator(&hook);
  int failures = 0, clean = 1;
  sat_status st = SAT_ERROR_OUT_OF_MEMORY;
  for (fail_after = 0; fail_after < 400 && st != SAT_OK; fail_after++) {
    atomic_store(&alloc_count, 0);
    sat_csr W;
    sat_error err;
    st = sat_weights_build(&in, &W, NULL, NULL, &err);
    if (st == SAT_ERROR_OUT_OF_MEMORY) {
      failures++;
      clean &= W.ptr == NULL && W.rows == 0;
    } else {
      CHECK(st == SAT_OK);
      sat_csr_free(&W);
    }
  }
  fail_after = -1;
  sat_set_allocator(NULL);
  printf("  allocation failures injected%s: %d, all reported as out of memory\n", far ? " (far field)" : "",
         failures);
  CHECK(failures > 10);
  CHECK(clean);
  CHECK(st == SAT_OK);
  }
  free(q);
  free(ql);
  cage_free(&c);
}

/* ------------------------------------------------------------------------------------------------
 * Real data: horse gallop (SPEC §10.10 flavour: points on the cage reproduce its motion exactly)
 * --------------------------------------------------------------------------------------------- */

static int load_obj(const char *path, double **r_p, size_t *r_nv, int32_t **r_t, size_t *r_nt) {
  test_obj o;
  if (test_obj_read(path, &o) != 0) return -1;
  *r_p = o.v;
  *r_nv = o.nv;
  *r_t = o.f;
  *r_nt = o.nf;
  return 0;
}

static void test_real_horse(void) {
  char path0[512], path1[512];
  double *P0 = NULL, *P1 = NULL;
  int32_t *T = NULL, *T1 = NULL;
  size_t nv = 0, nt = 0, nv1 = 0, nt1 = 0;
  snprintf(path0, sizeof path0, "%s/horse-gallop/0001.obj", test_data_dir());
  snprintf(path1, sizeof path1, "%s/horse-gallop/0012.obj", test_data_dir());
  if (load_obj(path0, &P0, &nv, &T, &nt) == 0 && (load_obj(path1, &P1, &nv1, &T1, &nt1) != 0 || nv1 != nv)) {
    free(P0);
    free(T);
    free(P1);
    free(T1);
    P0 = P1 = NULL;
    T = T1 = NULL;
  }
  if (!P0) {
    TEST_DATA_SKIP("test_weights", path0);
    return;
  }
  /* a straight "sketch" along the body (z): l = normalized z */
  double zmin = HUGE_VAL, zmax = -HUGE_VAL, lo[3] = {HUGE_VAL, HUGE_VAL, HUGE_VAL}, hi[3] = {-HUGE_VAL, -HUGE_VAL, -HUGE_VAL};
  for (size_t v = 0; v < nv; v++) {
    for (int k = 0; k < 3; k++) {
      lo[k] = fmin(lo[k], P0[3 * v + k]);
      hi[k] = fmax(hi[k], P0[3 * v + k]);
    }
  }
  zmin = lo[2];
  zmax = hi[2];
  const double diag = sqrt((hi[0] - lo[0]) * (hi[0] - lo[0]) + (hi[1] - lo[1]) * (hi[1] - lo[1]) + (hi[2] - lo[2]) * (hi[2] - lo[2]));
  double *l = malloc(nv * sizeof(double));
  for (size_t v = 0; v < nv; v++) l[v] = (P0[3 * v + 2] - zmin) / (zmax - zmin);
  /* queries: centroids of every 16th face, then every 8th vertex */
  const size_t fs = 16, vs = 8;
  const size_t nf = (nt + fs - 1) / fs, nvq = (nv + vs - 1) / vs, nq = nf + nvq;
  double *q = malloc(3 * nq * sizeof(double)), *ql = malloc(nq * sizeof(double));
  for (size_t i = 0; i < nf; i++) {
    const int32_t *t = T + 3 * (fs * i);
    for (int k = 0; k < 3; k++) q[3 * i + k] = (P0[3 * t[0] + k] + P0[3 * t[1] + k] + P0[3 * t[2] + k]) / 3.0;
    ql[i] = (l[t[0]] + l[t[1]] + l[t[2]]) / 3.0;
  }
  for (size_t i = 0; i < nvq; i++) {
    memcpy(q + 3 * (nf + i), P0 + 3 * (vs * i), 3 * sizeof(double));
    ql[nf + i] = l[vs * i];
  }
  sat_weights_input in;
  memset(&in, 0, sizeof in);
  in.cage_positions = P0;
  in.cage_count = nv;
  in.roi_triangles = T;
  in.roi_triangle_count = nt;
  in.cage_l = l;
  in.query_positions = q;
  in.query_l = ql;
  in.query_count = nq;
  in.window = 0.18;
  in.hole = SAT_HOLE_PAPER;
  in.rho_min = 0.1;
  in.extrapolation_limit = 5.0;
  in.threads = 2;
  sat_csr W;
  uint8_t *flags = malloc(nq);
  sat_weights_stats st;
  sat_error err;
  const double t0 = sat_now();
  const sat_status status = sat_weights_build(&in, &W, flags, &st, &err);
  const double seconds = sat_now() - t0;
  CHECK(status == SAT_OK);
  if (status == SAT_OK) {
    double worst_sum = 0.0;
    check_csr(&W, nq, nv, &worst_sum);
    CHECK(worst_sum < 1e-12);
    /* every query lies on the surface, so its row interpolates: the frame-12 motion of the face
     * centroid or of the vertex is reproduced exactly */
    double worst = 0.0;
    size_t exact_vertex_rows = 0, normal = 0;
    for (size_t i = 0; i < nq; i++) {
      double y[3] = {0, 0, 0}, want[3];
      for (size_t e = W.ptr[i]; e < W.ptr[i + 1]; e++) {
        for (int k = 0; k < 3; k++) y[k] += W.val[e] * P1[3 * (size_t)W.col[e] + k];
      }
      if (i < nf) {
        const int32_t *t = T + 3 * (fs * i);
        for (int k = 0; k < 3; k++) want[k] = (P1[3 * t[0] + k] + P1[3 * t[1] + k] + P1[3 * t[2] + k]) / 3.0;
      } else {
        const size_t v = vs * (i - nf);
        memcpy(want, P1 + 3 * v, sizeof want);
        if (W.ptr[i + 1] - W.ptr[i] == 1 && (size_t)W.col[W.ptr[i]] == v && W.val[W.ptr[i]] == 1.0) exact_vertex_rows++;
      }
      worst = fmax(worst, sat_v3_dist(y, want));
      normal += (flags[i] & ~SAT_ROW_GROWN) == SAT_ROW_NORMAL;
    }
    printf("  horse (%zu vertices, %zu triangles, window 0.18): %zu rows in %.3f s, nnz %zu; frame-12 reproduction\n"
           "    %.2e x diagonal; %zu/%zu vertex rows are e_v; flags: %zu normal, %zu keep-centroid, %zu grown,\n"
           "    %zu through a non-manifold boundary vertex\n",
           nv, nt, nq, seconds, W.ptr[nq], worst / diag, exact_vertex_rows, nvq, normal, st.keep_centroid_rows,
           st.grown_windows, st.nonmanifold_rows);
    CHECK(worst / diag < 1e-12);
    CHECK(exact_vertex_rows + 10 >= nvq); /* duplicate vertices may answer for each other */
    CHECK(normal == nq);
    sat_csr_free(&W);
  }
  free(flags);
  free(q);
  free(ql);
  free(l);
  free(P0);
  free(P1);
  free(T);
  free(T1);
}

/* ------------------------------------------------------------------------------------------------
 * Build time on a realistic size (printed, not asserted)
 * --------------------------------------------------------------------------------------------- */

#ifndef TEST_WEIGHTS_NO_TIMING /* for quick runs of the "break it" checks */
static void measure_build_time(void) {
  cage c = make_tube(20, 50, 10.0); /* 2,000 triangles */
  const size_t nq = 20000;
  double *q = malloc(3 * nq * sizeof(double)), *ql = malloc(nq * sizeof(double));
  tube_queries(&c, nq, q, ql);
  /* two threads by default; SAT_BENCH=1 adds the single-thread runs */
  const int first = getenv("SAT_BENCH") ? 1 : 2;
  printf("  build time, tube of %zu triangles as the cage, %zu queries, window 0.18, paper rule:\n", c.nt, nq);
  for (size_t bins = 0; bins <= 16; bins += 16) {
    for (int threads = first; threads <= 2; threads++) {
      sat_weights_input in = base_input(&c, q, ql, nq);
      in.window_bins = bins;
      in.threads = threads;
      sat_csr W;
      sat_error err;
      const double t0 = sat_now();
      const clock_t c0 = clock();
      const sat_status st = sat_weights_build(&in, &W, NULL, NULL, &err);
      const double dt = sat_now() - t0, cpu = (double)(clock() - c0) / CLOCKS_PER_SEC;
      CHECK(st == SAT_OK);
      printf("    %-26s threads %d: %.3f s wall, %.3f s CPU (nnz %zu)\n",
             bins ? "cage cache per l-bin r/16," : "exact per-vertex windows,", threads, dt, cpu,
             st == SAT_OK ? W.ptr[nq] : 0);
      if (st == SAT_OK) sat_csr_free(&W);
    }
  }
  free(q);
  free(ql);
  cage_free(&c);
}
#endif

int main(void) {
  test_closed_whole();
  test_open_tube_whole();
  test_window();
  test_nonmanifold();
  test_guard();
  test_threads();
  test_far_field();
  test_progress();
  test_validation();
  test_out_of_memory();
  test_real_horse();
#ifndef TEST_WEIGHTS_NO_TIMING
  measure_build_time();
#endif
  return check_report("test_weights");
}

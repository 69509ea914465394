/* test_sketch.c — sketch.c (SPEC §2.1–2.3, §10 item 12): resampled points lie on the dense
 * B-spline at arc length exactly k L/(N-1), endpoints are preserved, a collinear stroke stays
 * collinear with l linear in position; N follows clamp(round(L/h)+1, 8, max); nearest points
 * against brute force, feet inside segments, ties to the smallest arc length; projection onto and
 * into an icosphere (surface: first hit; inside: near the centre), with eye positions, and onto a
 * point cloud. */
#include "check.h"
#include "test_alloc.h"
#include "sat_internal.h"

#include <stdint.h>
#include <string.h>

static uint64_t rng_state = 0x2545f4914f6cdd1dull;
static double urand(void) {
  rng_state ^= rng_state << 13;
  rng_state ^= rng_state >> 7;
  rng_state ^= rng_state << 17;
  return (double)(rng_state >> 11) * (1.0 / 9007199254740992.0);
}

/* ---- icosphere (unit radius, outward faces) ---- */
typedef struct tri_mesh {
  double *v;
  size_t nv;
  int32_t *f;
  size_t nf;
} tri_mesh;

static tri_mesh icosphere(int levels) {
  const double g = (1.0 + sqrt(5.0)) / 2.0;
  const double base[12][3] = {{-1, g, 0}, {1, g, 0}, {-1, -g, 0}, {1, -g, 0}, {0, -1, g}, {0, 1, g},
                              {0, -1, -g}, {0, 1, -g}, {g, 0, -1}, {g, 0, 1}, {-g, 0, -1}, {-g, 0, 1}};
  const int32_t faces[20][3] = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11},
                                {1, 5, 9},  {5, 11, 4}, {11, 10, 2}, {10, 7, 6}, {7, 1, 8},
                                {3, 9, 4},  {3, 4, 2},  {3, 2, 6},   {3, 6, 8},  {3, 8, 9},
                                {4, 9, 5},  {2, 4, 11}, {6, 2, 10},  {8, 6, 7},  {9, 8, 1}};
  size_t nf = 20;
  for (int l = 0; l < levels; l++) nf *= 4;
  tri_mesh m;
  m.v = malloc((nf / 2 + 2) * 3 * sizeof(double));
  m.f = malloc(nf * 3 * sizeof(int32_t));
  m.nv = 12;
  m.nf = 20;
  for (int i = 0; i < 12; i++) {
    double l = sqrt(base[i][0] * base[i][0] + base[i][1] * base[i][1] + base[i][2] * base[i][2]);
    for (int c = 0; c < 3; c++) m.v[3 * i + c] = base[i][c] / l;
  }
  memcpy(m.f, faces, sizeof faces);
  for (int l = 0; l < levels; l++) {
    /* midpoints by a linear search over this level's new vertices per edge: small meshes only */
    int32_t *nfc = malloc(4 * m.nf * 3 * sizeof(int32_t));
    int32_t *ea = malloc(3 * m.nf * sizeof(int32_t)), *eb = malloc(3 * m.nf * sizeof(int32_t)),
            *ev = malloc(3 * m.nf * sizeof(int32_t));
    size_t ne = 0;
    for (size_t f = 0; f < m.nf; f++) {
      int32_t c3[3] = {m.f[3 * f], m.f[3 * f + 1], m.f[3 * f + 2]}, mid[3];
      for (int e = 0; e < 3; e++) {
        int32_t a = c3[e], b = c3[(e + 1) % 3], lo = a < b ? a : b, hi = a < b ? b : a;
        size_t k = 0;
        while (k < ne && !(ea[k] == lo && eb[k] == hi)) k++;
        if (k == ne) {
          double p[3];
          for (int c = 0; c < 3; c++) p[c] = 0.5 * (m.v[3 * a + c] + m.v[3 * b + c]);
          double len = sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2]);
          for (int c = 0; c < 3; c++) m.v[3 * m.nv + c] = p[c] / len;
          ea[ne] = lo;
          eb[ne] = hi;
          ev[ne++] = (int32_t)m.nv++;
        }
        mid[e] = ev[k];
      }
      int32_t q[4][3] = {{c3[0], mid[0], mid[2]}, {c3[1], mid[1], mid[0]}, {c3[2], mid[2], mid[1]}, {mid[0], mid[1], mid[2]}};
      memcpy(nfc + 12 * f, q, sizeof q);
    }
    free(m.f);
    free(ea);
    free(eb);
    free(ev);
    m.f = nfc;
    m.nf *= 4;
  }
  return m;
}

/* ---- an independent dense curve: the B-spline of SPEC §2.2 evaluated here ---- */
static size_t reference_dense(const double *q, size_t n, double *r) {
  size_t m = 0;
  for (size_t i = 0; i + 1 < n; i++) {
    double P[4][3];
    for (int c = 0; c < 3; c++) {
      P[0][c] = i == 0 ? 2 * q[c] - q[3 + c] : q[3 * (i - 1) + c];
      P[1][c] = q[3 * i + c];
      P[2][c] = q[3 * (i + 1) + c];
      P[3][c] = i + 2 < n ? q[3 * (i + 2) + c] : 2 * q[3 * (n - 1) + c] - q[3 * (n - 2) + c];
    }
    for (int s = 0; s < 16; s++) {
      double u = s / 16.0;
      double b0 = (1 - u) * (1 - u) * (1 - u) / 6, b1 = (3 * u * u * u - 6 * u * u + 4) / 6,
             b2 = (-3 * u * u * u + 3 * u * u + 3 * u + 1) / 6, b3 = u * u * u / 6;
      for (int c = 0; c < 3; c++) r[3 * m + c] = b0 * P[0][c] + b1 * P[1][c] + b2 * P[2][c] + b3 * P[3][c];
      m++;
    }
  }
  memcpy(r + 3 * m, q + 3 * (n - 1), 3 * sizeof(double));
  return m + 1;
}

/* Arc length of x along the dense polyline (x is expected to lie on it): position on the closest
 * segment. r_off: the distance of x from the polyline. */
static double arc_position(const double *d, size_t m, const double x[3], double *r_off) {
  double best = INFINITY, s_best = 0.0, s = 0.0;
  for (size_t i = 0; i + 1 < m; i++) {
    double e[3], w[3];
    sat_v3_sub(e, d + 3 * (i + 1), d + 3 * i);
    sat_v3_sub(w, x, d + 3 * i);
    double ee = sat_v3_dot(e, e), t = ee > 0 ? sat_v3_dot(w, e) / ee : 0;
    t = t < 0 ? 0 : t > 1 ? 1 : t;
    double q[3] = {d[3 * i] + t * e[0], d[3 * i + 1] + t * e[1], d[3 * i + 2] + t * e[2]};
    double dist = sat_v3_dist(q, x);
    if (dist < best) {
      best = dist;
      s_best = s + t * sqrt(ee);
    }
    s += sqrt(ee);
  }
  *r_off = best;
  return s_best;
}

static void test_resample_on_curve(void) {
  const size_t n = 40;
  double raw[40 * 3];
  for (size_t i = 0; i < n; i++) {
    double a = 0.25 * (double)i;
    raw[3 * i] = cos(a) + 0.02 * (urand() - 0.5);
    raw[3 * i + 1] = sin(a) + 0.02 * (urand() - 0.5);
    raw[3 * i + 2] = 0.1 * (double)i;
  }
  double *dense = malloc((16 * n + 1) * 3 * sizeof(double));
  size_t m = reference_dense(raw, n, dense);
  double L = 0;
  for (size_t i = 0; i + 1 < m; i++) L += sat_v3_dist(dense + 3 * i, dense + 3 * (i + 1));
  const double h = 0.05;
  double out[SAT_SKETCH_MAX_POINTS * 3];
  size_t N = 0;
  sat_error err;
  CHECK(sat_sketch_resample(raw, n, h, 0, out, SAT_SKETCH_MAX_POINTS, &N, &err) == SAT_OK);
  CHECK(N == (size_t)floor(L / h + 0.5) + 1);
  /* endpoints exactly */
  CHECK(memcmp(out, raw, 3 * sizeof(double)) == 0);
  CHECK(memcmp(out + 3 * (N - 1), raw + 3 * (n - 1), 3 * sizeof(double)) == 0);
  double worst_s = 0.0, worst_off = 0.0;
  for (size_t k = 0; k < N; k++) {
    double off, s = arc_position(dense, m, out + 3 * k, &off);
    worst_s = fmax(worst_s, fabs(s - (double)k * L / (double)(N - 1)));
    worst_off = fmax(worst_off, off);
  }
  CHECK(worst_s < 1e-9 * L);
  CHECK(worst_off < 1e-12 * L);
  /* the curve stays close to the raw stroke (low-pass, not a different curve) */
  double far = 0.0;
  for (size_t i = 0; i < n; i++) {
    double off;
    arc_position(out, N, raw + 3 * i, &off);
    far = fmax(far, off);
  }
  CHECK(far < 0.05);
  /* duplicates and near-duplicates in the stroke are cleaned away: the same result */
  double dup[80 * 3], out2[SAT_SKETCH_MAX_POINTS * 3];
  size_t nd = 0, N2 = 0;
  for (size_t i = 0; i < n; i++) {
    memcpy(dup + 3 * nd++, raw + 3 * i, 3 * sizeof(double));
    if (i % 3 == 1) memcpy(dup + 3 * nd++, raw + 3 * i, 3 * sizeof(double));
  }
  CHECK(sat_sketch_resample(dup, nd, h, 0, out2, SAT_SKETCH_MAX_POINTS, &N2, &err) == SAT_OK);
  CHECK(N2 == N && memcmp(out, out2, 3 * N * sizeof(double)) == 0);
  /* a last sample almost on top of the previous one replaces it: the stroke keeps its exact end */
  memcpy(dup, raw, 3 * n * sizeof(double));
  for (int c = 0; c < 3; c++) dup[3 * n + c] = raw[3 * (n - 1) + c] + (c == 0 ? 1e-7 : 0.0);
  CHECK(sat_sketch_resample(dup, n + 1, h, 0, out2, SAT_SKETCH_MAX_POINTS, &N2, &err) == SAT_OK);
  CHECK(memcmp(out2 + 3 * (N2 - 1), dup + 3 * n, 3 * sizeof(double)) == 0);
  /* presmoothing keeps the ends and shortens a noisy curve */
  CHECK(sat_sketch_resample(raw, n, h, 5, out2, SAT_SKETCH_MAX_POINTS, &N2, &err) == SAT_OK);
  CHECK(memcmp(out2, raw, 3 * sizeof(double)) == 0);
  CHECK(memcmp(out2 + 3 * (N2 - 1), raw + 3 * (n - 1), 3 * sizeof(double)) == 0);
  CHECK(N2 <= N);
  free(dense);
}

static void test_resample_collinear(void) {
  /* irregularly spaced points on a line */
  const double o[3] = {0.3, -1.0, 2.0}, dir[3] = {2.0 / 7.0, 3.0 / 7.0, 6.0 / 7.0};
  double raw[12 * 3], pos[12] = {0, 0.1, 0.15, 0.9, 1.0, 1.7, 2.0, 2.05, 2.6, 3.3, 3.4, 4.0};
  for (int i = 0; i < 12; i++)
    for (int c = 0; c < 3; c++) raw[3 * i + c] = o[c] + pos[i] * dir[c];
  double out[SAT_SKETCH_MAX_POINTS * 3], cum[SAT_SKETCH_MAX_POINTS];
  size_t N = 0;
  sat_error err;
  CHECK(sat_sketch_resample(raw, 12, 0.1, 0, out, SAT_SKETCH_MAX_POINTS, &N, &err) == SAT_OK);
  CHECK(N == 41);
  double L = sat_polyline_cumulative(out, N, cum);
  CHECK_NEAR(L, 4.0, 1e-12);
  double worst_line = 0.0, worst_l = 0.0;
  for (size_t k = 0; k < N; k++) {
    double w[3], x[3];
    sat_v3_sub(w, out + 3 * k, o);
    double along = sat_v3_dot(w, dir);
    sat_v3_cross(x, w, dir);
    worst_line = fmax(worst_line, sat_v3_length(x));
    /* l = k/(N-1) both by position and by the resampled polyline's own arc length */
    worst_l = fmax(worst_l, fabs(along / 4.0 - (double)k / (double)(N - 1)));
    worst_l = fmax(worst_l, fabs(cum[k] / L - (double)k / (double)(N - 1)));
  }
  CHECK(worst_line < 1e-13);
  CHECK(worst_l < 1e-13);
}

static void test_resample_counts_and_errors(void) {
  double raw[2 * 3] = {0, 0, 0, 1, 0, 0}, out[SAT_SKETCH_MAX_POINTS * 3];
  size_t N = 0;
  sat_error err;
  CHECK(sat_sketch_resample(raw, 2, 10.0, 0, out, SAT_SKETCH_MAX_POINTS, &N, &err) == SAT_OK && N == 8);
  CHECK(sat_sketch_resample(raw, 2, 1e-6, 0, out, SAT_SKETCH_MAX_POINTS, &N, &err) == SAT_OK &&
        N == SAT_SKETCH_MAX_POINTS);
  CHECK(sat_sketch_resample(raw, 2, 1e-6, 0, out, 100, &N, &err) == SAT_OK && N == 100);
  CHECK(sat_sketch_resample(raw, 2, 0.1, 0, out, 100, &N, &err) == SAT_OK && N == 11);
  for (size_t k = 0; k < N; k++) CHECK_NEAR(out[3 * k], 0.1 * (double)k, 1e-15);
  CHECK(sat_sketch_resample(raw, 1, 0.1, 0, out, 100, &N, &err) == SAT_ERROR_GEOMETRY);
  double same[3 * 3] = {1, 2, 3, 1, 2, 3, 1, 2, 3};
  CHECK(sat_sketch_resample(same, 3, 0.1, 0, out, 100, &N, &err) == SAT_ERROR_GEOMETRY);
  CHECK(sat_sketch_resample(raw, 2, 0.0, 0, out, 100, &N, &err) == SAT_ERROR_ARGUMENT);
  CHECK(sat_sketch_resample(raw, 2, 0.1, 0, out, 7, &N, &err) == SAT_ERROR_ARGUMENT);
  raw[4] = NAN;
  CHECK(sat_sketch_resample(raw, 2, 0.1, 0, out, 100, &N, &err) == SAT_ERROR_ARGUMENT && err.index == 1);
}

/* SPEC §2.3 literally: the reference for sat_polyline_nearest. */
static void brute_nearest(const double *P, const double *cum, size_t n, const double x[3], double *r_dist, double *r_l) {
  double best = INFINITY, l = 0;
  for (size_t i = 0; i + 1 < n; i++) {
    double e[3], w[3];
    sat_v3_sub(e, P + 3 * (i + 1), P + 3 * i);
    sat_v3_sub(w, x, P + 3 * i);
    double ee = sat_v3_dot(e, e), t = ee > 0 ? sat_v3_dot(w, e) / ee : 0;
    t = t < 0 ? 0 : t > 1 ? 1 : t;
    double q[3] = {P[3 * i] + t * e[0], P[3 * i + 1] + t * e[1], P[3 * i + 2] + t * e[2]};
    double d2 = (x[0] - q[0]) * (x[0] - q[0]) + (x[1] - q[1]) * (x[1] - q[1]) + (x[2] - q[2]) * (x[2] - q[2]);
    if (d2 < best) {
      best = d2;
      l = (cum[i] + t * sqrt(ee)) / cum[n - 1];
    }
  }
  *r_dist = sqrt(best);
  *r_l = l;
}

static void test_nearest(void) {
  enum { N = 60 };
  double P[N * 3], cum[N];
  for (int i = 0; i < N; i++) {
    P[3 * i] = 0.1 * i;
    P[3 * i + 1] = (i % 2) ? 0.3 : -0.3; /* zigzag */
    P[3 * i + 2] = 0.2 * sin(0.3 * i);
  }
  double L = sat_polyline_cumulative(P, N, cum);
  sat_polyline line = {P, cum, N, L};
  int dist_ok = 1, l_ok = 1, inside = 0;
  for (int k = 0; k < 3000; k++) {
    double x[3] = {7.0 * urand() - 0.5, 2.0 * urand() - 1.0, 2.0 * urand() - 1.0}, d, l;
    sat_foot f;
    sat_polyline_nearest(&line, x, &f);
    brute_nearest(P, cum, N, x, &d, &l);
    if (fabs(f.distance - d) > 1e-12) dist_ok = 0;
    if (fabs(f.l - l) > 1e-9) l_ok = 0;
    if (f.t > 0.0 && f.t < 1.0) inside++;
    /* the foot is on its segment and consistent with l */
    double q[3];
    for (int c = 0; c < 3; c++) q[c] = P[3 * f.segment + c] + f.t * (P[3 * (f.segment + 1) + c] - P[3 * f.segment + c]);
    if (sat_v3_dist(q, f.foot) > 1e-14) dist_ok = 0;
    if (fabs(sat_v3_dist(x, f.foot) - f.distance) > 1e-15) dist_ok = 0;
  }
  CHECK(dist_ok);
  CHECK(l_ok);
  printf("test_sketch: %d of 3000 random feet lie inside segments\n", inside);
  CHECK(inside > 300); /* feet inside segments, not only at vertices */

  /* constructed: a point offset perpendicular from inside segment 17 */
  double a[3], b[3], e[3], nrm[3], up[3] = {0, 0, 1}, x[3];
  memcpy(a, P + 3 * 17, sizeof a);
  memcpy(b, P + 3 * 18, sizeof b);
  sat_v3_sub(e, b, a);
  sat_v3_cross(nrm, e, up);
  double nl = sat_v3_length(nrm);
  for (int c = 0; c < 3; c++) x[c] = a[c] + 0.4 * e[c] + 0.01 * nrm[c] / nl;
  sat_foot f;
  sat_polyline_nearest(&line, x, &f);
  CHECK(f.segment == 17);
  CHECK_NEAR(f.t, 0.4, 1e-12);
  CHECK_NEAR(f.distance, 0.01, 1e-12);
  CHECK_NEAR(f.l, (cum[17] + 0.4 * (cum[18] - cum[17])) / L, 1e-14);

  /* ties resolve to the smallest arc length */
  const double U[4 * 3] = {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0};
  double ucum[4];
  double UL = sat_polyline_cumulative(U, 4, ucum);
  sat_polyline u = {U, ucum, 4, UL};
  double c1[3] = {0.5, 0.5, 0}, c2[3] = {0.0, 0.5, 0.0}, c3[3] = {2.0, 0.5, 0.0};
  sat_polyline_nearest(&u, c1, &f);
  CHECK(f.segment == 0 && f.t == 0.5 && f.distance == 0.5);
  CHECK_NEAR(f.l, 0.5 / 3.0, 1e-15);
  sat_polyline_nearest(&u, c2, &f);
  CHECK(f.segment == 0 && f.t == 0.0 && f.l == 0.0);
  sat_polyline_nearest(&u, c3, &f);
  CHECK(f.segment == 1 && f.t == 0.5 && f.distance == 1.0);
  CHECK_NEAR(f.l, 1.5 / 3.0, 1e-15);
  /* a tie between the end of segment 0 and the start of segment 1 (the same vertex) keeps segment 0 */
  double corner[3] = {1.5, -0.5, 0.0};
  sat_polyline_nearest(&u, corner, &f);
  CHECK(f.segment == 0 && f.t == 1.0 && f.foot[0] == 1.0 && f.foot[1] == 0.0);
  CHECK_NEAR(f.l, 1.0 / 3.0, 1e-15);
  /* past the end: l = 1 */
  double beyond[3] = {-1.0, 1.5, 0.0};
  sat_polyline_nearest(&u, beyond, &f);
  CHECK(f.l == 1.0 && f.segment == 2 && f.t == 1.0);

  /* point at l and back */
  double p[3];
  size_t seg;
  sat_polyline_at(&line, 0.0, p, &seg);
  CHECK(memcmp(p, P, sizeof p) == 0 && seg == 0);
  sat_polyline_at(&line, 1.0, p, &seg);
  CHECK(memcmp(p, P + 3 * (N - 1), sizeof p) == 0 && seg == N - 2);
  sat_polyline_at(&line, 1.5, p, &seg);
  CHECK(memcmp(p, P + 3 * (N - 1), sizeof p) == 0);
  sat_polyline_at(&u, 0.5, p, &seg);
  CHECK(seg == 1 && fabs(p[0] - 1.0) < 1e-15 && fabs(p[1] - 0.5) < 1e-15);
  int round_trip = 1;
  for (int k = 0; k <= 100; k++) {
    double l = k / 100.0;
    sat_polyline_at(&u, l, p, &seg);
    sat_polyline_nearest(&u, p, &f);
    if (fabs(f.l - l) > 1e-14 || f.distance > 1e-15) round_trip = 0;
  }
  CHECK(round_trip);
}

static void test_project(void) {
  tri_mesh s = icosphere(3);
  sat_mesh m = {s.v, s.nv, s.f, s.nf};
  sat_picker *pk = NULL;
  sat_error err;
  CHECK(sat_picker_create(&m, &pk, &err) == SAT_OK);
  enum { K = 21 };
  double pts[K * 3], out[K * 3];
  for (int i = 0; i < K; i++) { /* a stroke above the sphere, from x = -1.2 to 1.2 */
    pts[3 * i] = -1.2 + 2.4 * i / (K - 1);
    pts[3 * i + 1] = 0.1;
    pts[3 * i + 2] = 3.0;
  }
  sat_sketch sk = {pts, K, SAT_SKETCH_SURFACE, {0, 0, -1}, NULL};
  size_t n = 0;
  CHECK(sat_sketch_project(pk, &sk, out, &n, &err) == SAT_OK);
  /* |x| > ~0.995 misses: 2 of 21 samples on each side are dropped */
  CHECK(n == K - 4);
  int on_top = 1;
  for (size_t i = 0; i < n; i++) {
    double r = sat_v3_length(out + 3 * i);
    if (r < 0.98 || r > 1.0 + 1e-12 || out[3 * i + 2] <= 0.0 || fabs(out[3 * i + 1] - 0.1) > 1e-12) on_top = 0;
  }
  CHECK(on_top);
  /* the same with view (0, 0, 1): the bottom is "first" seen from below */
  sk.view[2] = 1.0;
  CHECK(sat_sketch_project(pk, &sk, out, &n, &err) == SAT_OK);
  CHECK(n == K - 4 && out[2] < 0.0);
  /* inside: midpoints of the two hits; through the centre, the centre */
  sk.mode = SAT_SKETCH_INSIDE;
  CHECK(sat_sketch_project(pk, &sk, out, &n, &err) == SAT_OK);
  int mid_ok = 1;
  for (size_t i = 0; i < n; i++)
    if (fabs(out[3 * i + 2]) > 0.01 || fabs(out[3 * i + 1] - 0.1) > 1e-12) mid_ok = 0;
  CHECK(mid_ok);
  double centre[3] = {0, 0, 3}, cout[3];
  sat_sketch one = {centre, 1, SAT_SKETCH_INSIDE, {0, 0, -1}, NULL};
  CHECK(sat_sketch_project(pk, &one, cout, &n, &err) == SAT_ERROR_GEOMETRY); /* a single point is not a sketch */
  double two[6] = {0, 0, 3, 0.01, 0, 3};
  one.points = two;
  one.point_count = 2;
  double tout[6];
  CHECK(sat_sketch_project(pk, &one, tout, &n, &err) == SAT_OK && n == 2);
  CHECK(sat_v3_length(tout) < 1e-3);
  /* eye positions: rays from (0, 0.1, 5) through the stroke; hits behind the eye do not count */
  double eyes[K * 3];
  for (int i = 0; i < K; i++) {
    eyes[3 * i] = 0.0;
    eyes[3 * i + 1] = 0.1;
    eyes[3 * i + 2] = 5.0;
  }
  sat_sketch persp = {pts, K, SAT_SKETCH_SURFACE, {0, 0, 0}, eyes};
  CHECK(sat_sketch_project(pk, &persp, out, &n, &err) == SAT_OK);
  CHECK(n > 4 && n < K);
  int facing = 1;
  for (size_t i = 0; i < n; i++) {
    double r = sat_v3_length(out + 3 * i);
    if (r < 0.98 || r > 1.0 + 1e-12 || out[3 * i + 2] <= 0.0) facing = 0;
  }
  CHECK(facing);
  /* an eye inside the sphere sees only the far wall in front of it */
  for (int i = 0; i < K; i++) eyes[3 * i + 2] = 0.0;
  CHECK(sat_sketch_project(pk, &persp, out, &n, &err) == SAT_OK && n == K);
  CHECK(out[2] > 0.9);
  /* errors */
  double miss[6] = {5, 5, 5, 6, 5, 5};
  sat_sketch bad = {miss, 2, SAT_SKETCH_SURFACE, {0, 0, -1}, NULL};
  CHECK(sat_sketch_project(pk, &bad, out, &n, &err) == SAT_ERROR_GEOMETRY);
  CHECK(strstr(err.message, "0 of the 2") != NULL);
  bad.view[2] = 0.0;
  CHECK(sat_sketch_project(pk, &bad, out, &n, &err) == SAT_ERROR_ARGUMENT);
  bad.view[2] = -1.0;
  CHECK(sat_sketch_project(NULL, &bad, out, &n, &err) == SAT_ERROR_ARGUMENT);
  bad.mode = SAT_SKETCH_AS_IS;
  CHECK(sat_sketch_project(NULL, &bad, out, &n, &err) == SAT_OK && n == 2 && out[0] == 5.0);
  bad.mode = (sat_sketch_mode)7;
  CHECK(sat_sketch_project(pk, &bad, out, &n, &err) == SAT_ERROR_ARGUMENT);
  sat_picker_free(pk);

  /* a point cloud sphere: surface picks land near the sphere, inside picks near the axis */
  const size_t nc = 20000;
  double *c = malloc(3 * nc * sizeof(double));
  const double ga = 3.14159265358979323846 * (3.0 - sqrt(5.0));
  for (size_t i = 0; i < nc; i++) {
    double z = 1.0 - (2.0 * (double)i + 1.0) / (double)nc, r = sqrt(1.0 - z * z);
    c[3 * i] = r * cos(ga * (double)i);
    c[3 * i + 1] = r * sin(ga * (double)i);
    c[3 * i + 2] = z;
  }
  sat_mesh cloud = {c, nc, NULL, 0};
  CHECK(sat_picker_create(&cloud, &pk, &err) == SAT_OK);
  sk.mode = SAT_SKETCH_SURFACE;
  sk.view[2] = -1.0;
  for (int i = 0; i < K; i++) pts[3 * i] = -0.8 + 1.6 * i / (K - 1);
  CHECK(sat_sketch_project(pk, &sk, out, &n, &err) == SAT_OK && n == K);
  int near = 1;
  for (size_t i = 0; i < n; i++)
    if (fabs(sat_v3_length(out + 3 * i) - 1.0) > 0.03 || out[3 * i + 2] < 0.0) near = 0;
  CHECK(near);
  sk.mode = SAT_SKETCH_INSIDE;
  CHECK(sat_sketch_project(pk, &sk, out, &n, &err) == SAT_OK && n == K);
  for (size_t i = 0; i < n; i++)
    if (fabs(out[3 * i + 2]) > 0.03) near = 0;
  CHECK(near);
  sat_picker_free(pk);
  free(c);
  free(s.v);
  free(s.f);
}

/* ---- fault injection: the n-th allocation fails ---- */
/* fail_countdown, alloc_calls, fi_malloc, fi_realloc, fi_free: test_alloc.h */

static void test_out_of_memory(void) {
  tri_mesh s = icosphere(1);
  sat_mesh m = {s.v, s.nv, s.f, s.nf};
  sat_picker *pk = NULL;
  sat_error err;
  CHECK(sat_picker_create(&m, &pk, &err) == SAT_OK);
  double pts[5 * 3] = {-0.5, 0, 3, -0.2, 0.1, 3, 0, 0.2, 3, 0.3, 0.1, 3, 0.5, 0, 3}, out[5 * 3];
  sat_sketch sk = {pts, 5, SAT_SKETCH_INSIDE, {0, 0, -1}, NULL};
  double res[SAT_SKETCH_MAX_POINTS * 3];
  sat_allocator a = {fi_malloc, fi_realloc, fi_free, NULL};
  sat_set_allocator(&a);
  int ok = 1;
  for (int which = 0; which < 2; which++) {
    alloc_calls = 0;
    size_t n = 0;
    if (which == 0) CHECK(sat_sketch_project(pk, &sk, out, &n, &err) == SAT_OK);
    if (which == 1) CHECK(sat_sketch_resample(pts, 5, 0.05, 2, res, SAT_SKETCH_MAX_POINTS, &n, &err) == SAT_OK);
    const long total = alloc_calls;
    CHECK(total >= 1);
    for (long k = 0; k < total; k++) {
      fail_countdown = k;
      n = 777;
      out[0] = res[0] = -9.0;
      sat_status st = which == 0 ? sat_sketch_project(pk, &sk, out, &n, &err)
                                 : sat_sketch_resample(pts, 5, 0.05, 2, res, SAT_SKETCH_MAX_POINTS, &n, &err);
      if (st != SAT_ERROR_OUT_OF_MEMORY || n != 777 || out[0] != -9.0 || res[0] != -9.0) ok = 0;
    }
  }
  fail_countdown = -1;
  sat_set_allocator(NULL);
  CHECK(ok);
  sat_picker_free(pk);
  free(s.v);
  free(s.f);
}

int main(void) {
  test_resample_on_curve();
  test_resample_collinear();
  test_resample_counts_and_errors();
  test_nearest();
  test_project();
  test_out_of_memory();
  return check_report("test_sketch");
}

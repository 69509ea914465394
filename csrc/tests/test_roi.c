/* test_roi.c — roi.c (SPEC §2.4, §2.6): membership against brute force with the strict '<' and
 * feet exactly those of sat_polyline_nearest; separating planes (a vertex is kept only on the side
 * of its own foot); connected components through edges inside the ROI; non-members untouched; keys
 * interpolation; speed on a 22k-vertex ROI with a 400-point sketch; the horse. */
#include "check.h"
#include "test_alloc.h"
#include "test_data.h"
#include "sat_internal.h"

#include <stdint.h>
#include <string.h>

/* Timing limits are generous, in process CPU seconds (the code timed is single-threaded, and the
 * machine is a shared 2-core one), and skipped under sanitizers. */
#if defined(__SANITIZE_ADDRESS__)
#define TIME_LIMIT(seconds) 1e30
#else
#define TIME_LIMIT(seconds) (seconds)
#endif

static uint64_t rng_state = 0x853c49e6748fea9bull;
static double urand(void) {
  rng_state ^= rng_state << 13;
  rng_state ^= rng_state >> 7;
  rng_state ^= rng_state << 17;
  return (double)(rng_state >> 11) * (1.0 / 9007199254740992.0);
}

typedef test_obj obj_mesh; /* test_data.h */



/* SPEC §2.3 literally */
static double brute_distance(const sat_polyline *line, const double x[3]) {
  double best = INFINITY;
  for (size_t i = 0; i + 1 < line->count; i++) {
    const double *a = line->points + 3 * i;
    double e[3], w[3];
    sat_v3_sub(e, a + 3, a);
    sat_v3_sub(w, x, a);
    double ee = sat_v3_dot(e, e), t = ee > 0 ? sat_v3_dot(w, e) / ee : 0;
    t = t < 0 ? 0 : t > 1 ? 1 : t;
    double q[3] = {a[0] + t * e[0], a[1] + t * e[1], a[2] + t * e[2]};
    double d = sat_v3_dist(q, x);
    if (d < best) best = d;
  }
  return best;
}

/* Checks a ROI result against brute force; returns the number of disagreements (boundary cases
 * within 1e-12 of the radius are not counted). */
static int compare_roi(const double *pos, size_t n, const sat_polyline *line, double radius, const uint8_t *mask,
                       const double *l, const double *foot) {
  int bad = 0;
  for (size_t v = 0; v < n; v++) {
    double d = brute_distance(line, pos + 3 * v);
    if (fabs(d - radius) < 1e-12) continue;
    if ((d < radius) != (mask[v] == 1)) bad++;
    if (mask[v]) {
      sat_foot f;
      sat_polyline_nearest(line, pos + 3 * v, &f);
      if (f.l != l[v] || memcmp(f.foot, foot + 3 * v, 3 * sizeof(double)) != 0) bad++;
    }
  }
  return bad;
}

static void test_membership(void) {
  enum { NS = 400, NV = 20000 };
  double *P = malloc(NS * 3 * sizeof(double)), cum[NS];
  for (int i = 0; i < NS; i++) { /* a wobbly helix */
    double a = 0.03 * i;
    P[3 * i] = cos(a) + 0.01 * sin(7.0 * a);
    P[3 * i + 1] = sin(a);
    P[3 * i + 2] = 0.1 * a;
  }
  double L = sat_polyline_cumulative(P, NS, cum);
  sat_polyline line = {P, cum, NS, L};
  double *pos = malloc(NV * 3 * sizeof(double)), *l = malloc(NV * sizeof(double)), *foot = malloc(3 * NV * sizeof(double));
  uint8_t *mask = malloc(NV);
  for (size_t i = 0; i < 3 * (size_t)NV; i++) pos[i] = 3.0 * urand() - 1.5;
  for (size_t i = 0; i < NV; i++) pos[3 * i + 2] = 1.6 * urand() - 0.2;
  for (size_t i = 0; i < NV; i++) l[i] = -7.0;
  size_t count = 0;
  sat_error err;
  const double radius = 0.3;
  CHECK(sat_roi_compute(pos, NV, &line, radius, NULL, 0, 0, NULL, mask, l, foot, &count, &err) == SAT_OK);
  CHECK(compare_roi(pos, NV, &line, radius, mask, l, foot) == 0);
  size_t members = 0, untouched = 1;
  for (size_t v = 0; v < NV; v++) {
    members += mask[v];
    if (!mask[v] && l[v] != -7.0) untouched = 0;
    if (mask[v] && (l[v] < 0.0 || l[v] > 1.0)) untouched = 0;
  }
  CHECK(members == count);
  CHECK(count > 1000 && count < NV - 1000);
  CHECK(untouched);
  /* r_l and r_foot may be NULL */
  size_t count2 = 0;
  CHECK(sat_roi_compute(pos, NV, &line, radius, NULL, 0, 0, NULL, mask, NULL, NULL, &count2, &err) == SAT_OK);
  CHECK(count2 == count);

  /* strict '<' at an exactly representable distance */
  const double seg[6] = {0, 0, 0, 1, 0, 0}, segcum[2] = {0, 1};
  sat_polyline s1 = {seg, segcum, 2, 1.0};
  const double x[9] = {0.5, 0.25, 0.0, 0.5, 0.2499999, 0.0, 1.25, 0.0, 0.0};
  uint8_t m3[3];
  double l3[3];
  CHECK(sat_roi_compute(x, 3, &s1, 0.25, NULL, 0, 0, NULL, m3, l3, NULL, &count, &err) == SAT_OK);
  CHECK(m3[0] == 0 && m3[1] == 1 && m3[2] == 0 && count == 1);
  CHECK(l3[1] == 0.5);

  /* errors */
  CHECK(sat_roi_compute(pos, NV, &line, 0.0, NULL, 0, 0, NULL, mask, l, foot, &count, &err) == SAT_ERROR_ARGUMENT);
  CHECK(sat_roi_compute(pos, NV, &line, NAN, NULL, 0, 0, NULL, mask, l, foot, &count, &err) == SAT_ERROR_ARGUMENT);
  sat_plane zero = {{0, 0, 0}, {0, 0, 0}};
  CHECK(sat_roi_compute(pos, NV, &line, 0.3, &zero, 1, 0, NULL, mask, l, foot, &count, &err) == SAT_ERROR_ARGUMENT);
  CHECK(sat_roi_compute(pos, NV, &line, 0.3, NULL, 2, 0, NULL, mask, l, foot, &count, &err) == SAT_ERROR_ARGUMENT);
  pos[3 * 11 + 1] = NAN;
  CHECK(sat_roi_compute(pos, NV, &line, 0.3, NULL, 0, 0, NULL, mask, l, foot, &count, &err) == SAT_ERROR_ARGUMENT);
  CHECK(err.index == 11);
  free(P);
  free(pos);
  free(l);
  free(foot);
  free(mask);
}

static void test_planes(void) {
  /* a "leg" sketch along z from 0 to 1, the hip plane at z = 1.05 */
  const double P[6] = {0, 0, 0, 0, 0, 1}, cum[2] = {0, 1};
  sat_polyline leg = {P, cum, 2, 1.0};
  const double v[5 * 3] = {0.1, 0, 1.1,   /* above the plane, its foot (the sketch end) below: out */
                           0.1, 0, 1.0,   /* below: in */
                           0.1, 0, 1.04,  /* below: in */
                           0.1, 0, -0.1,  /* beyond the start, foot at the start: in */
                           0.0, 0.2, 1.06}; /* above: out */
  sat_plane hip = {{0, 0, 1.05}, {0, 0, 1}};
  uint8_t mask[5];
  double l[5];
  size_t count;
  sat_error err;
  CHECK(sat_roi_compute(v, 5, &leg, 0.5, &hip, 1, 0, NULL, mask, l, NULL, &count, &err) == SAT_OK);
  CHECK(mask[0] == 0 && mask[1] == 1 && mask[2] == 1 && mask[3] == 1 && mask[4] == 0 && count == 3);
  CHECK(l[3] == 0.0);
  /* the orientation of the normal does not matter */
  hip.normal[2] = -3.0;
  uint8_t mask2[5];
  CHECK(sat_roi_compute(v, 5, &leg, 0.5, &hip, 1, 0, NULL, mask2, l, NULL, &count, &err) == SAT_OK);
  CHECK(memcmp(mask, mask2, 5) == 0);
  /* without the plane everything is within 0.5 */
  CHECK(sat_roi_compute(v, 5, &leg, 0.5, NULL, 0, 0, NULL, mask2, l, NULL, &count, &err) == SAT_OK && count == 5);
  /* a plane crossing the sketch in the middle keeps both halves: each vertex is on its foot's side */
  sat_plane mid[2] = {{{0, 0, 0.5}, {0, 0, 1}}, {{0, 0, 0.5}, {0.0, 0.0, -1.0}}};
  const double w[4 * 3] = {0.1, 0, 0.3, 0.1, 0, 0.7, -0.2, 0.1, 0.45, 0.2, 0.2, 0.55};
  uint8_t mw[4];
  CHECK(sat_roi_compute(w, 4, &leg, 0.5, mid, 2, 0, NULL, mw, NULL, NULL, &count, &err) == SAT_OK && count == 4);
  /* a tilted plane through the middle: vertices whose foot is on the other side go */
  sat_plane tilt = {{0, 0, 0.5}, {1, 0, 1}};
  CHECK(sat_roi_compute(w, 4, &leg, 0.5, &tilt, 1, 0, NULL, mw, NULL, NULL, &count, &err) == SAT_OK);
  /* w2 = (-0.2, 0.1, 0.45): n.(v-q) = -0.25 < 0, foot (0,0,0.45): -0.05 < 0: in.
   * w3 = (0.2, 0.2, 0.55): 0.25 > 0, foot 0.05 > 0: in. w0: (0.1,0,0.3): -0.1, foot -0.2: in.
   * w1: (0.1,0,0.7): 0.3, foot 0.2: in. Now a vertex straddling: */
  CHECK(count == 4);
  const double s[3] = {0.3, 0.0, 0.4}; /* n.(v-q) = 0.2 > 0, foot (0,0,0.4): -0.1 < 0: out */
  uint8_t ms;
  CHECK(sat_roi_compute(s, 1, &leg, 0.5, &tilt, 1, 0, NULL, &ms, NULL, NULL, &count, &err) == SAT_OK);
  CHECK(ms == 0 && count == 0);
}

/* Two parallel grid strips, 0.3 apart, each (nx x ny) vertices with spacing h. */
static void strips(int nx, int ny, double h, double gap, double **r_v, size_t *r_nv, int32_t **r_f, size_t *r_nf) {
  size_t per = (size_t)nx * ny, nv = 2 * per, nf = 2 * 2 * (size_t)(nx - 1) * (ny - 1);
  double *v = malloc(3 * nv * sizeof(double));
  int32_t *f = malloc(3 * nf * sizeof(int32_t));
  size_t k = 0;
  for (int s = 0; s < 2; s++) {
    for (int j = 0; j < ny; j++)
      for (int i = 0; i < nx; i++) {
        size_t id = s * per + (size_t)j * nx + i;
        v[3 * id] = i * h;
        v[3 * id + 1] = j * h + s * (gap + (ny - 1) * h);
        v[3 * id + 2] = 0.0;
      }
    for (int j = 0; j + 1 < ny; j++)
      for (int i = 0; i + 1 < nx; i++) {
        int32_t a = (int32_t)(s * per + (size_t)j * nx + i), b = a + 1, c = a + nx, d = c + 1;
        int32_t t[6] = {a, b, d, a, d, c};
        memcpy(f + 3 * k, t, sizeof t);
        k += 2;
      }
  }
  *r_v = v;
  *r_nv = nv;
  *r_f = f;
  *r_nf = nf;
}

static void test_connected(void) {
  double *v;
  int32_t *f;
  size_t nv, nf;
  strips(30, 5, 0.1, 0.3, &v, &nv, &f, &nf);
  sat_mesh m = {v, nv, f, nf};
  sat_adjacency adj;
  sat_error err;
  CHECK(sat_adjacency_build(&m, &adj, &err) == SAT_OK);
  /* the sketch runs along the first strip; a radius of 1 reaches the second strip too */
  const double P[3 * 3] = {0.2, 0.2, 0.05, 1.5, 0.2, 0.05, 2.7, 0.2, 0.05};
  double cum[3];
  double L = sat_polyline_cumulative(P, 3, cum);
  sat_polyline line = {P, cum, 3, L};
  uint8_t *mask = malloc(nv), *mask2 = malloc(nv);
  double *l = malloc(nv * sizeof(double)), *l2 = malloc(nv * sizeof(double));
  size_t count = 0, count2 = 0;
  CHECK(sat_roi_compute(v, nv, &line, 1.0, NULL, 0, 0, &adj, mask, l, NULL, &count, &err) == SAT_OK);
  for (size_t i = 0; i < nv; i++) l2[i] = -5.0;
  CHECK(sat_roi_compute(v, nv, &line, 1.0, NULL, 0, 1, &adj, mask2, l2, NULL, &count2, &err) == SAT_OK);
  size_t in_a = 0, in_b = 0, in_b2 = 0, same = 1;
  for (size_t i = 0; i < nv; i++) {
    if (i < nv / 2) in_a += mask[i];
    else in_b += mask[i], in_b2 += mask2[i];
    if (i < nv / 2 && mask[i] != mask2[i]) same = 0;
    if (mask2[i] && l2[i] != l[i]) same = 0;
    if (!mask2[i] && l2[i] != -5.0) same = 0; /* removed members keep the caller's value */
  }
  CHECK(in_a == nv / 2); /* the whole first strip */
  CHECK(in_b > 0);       /* plain ROI leaks into the second strip */
  CHECK(in_b2 == 0);     /* the connected ROI does not */
  CHECK(same);
  CHECK(count2 == in_a);
  /* connected without an adjacency (point cloud): no filtering */
  CHECK(sat_roi_compute(v, nv, &line, 1.0, NULL, 0, 1, NULL, mask2, NULL, NULL, &count2, &err) == SAT_OK &&
        count2 == count);
  /* a sketch spanning both strips seeds both */
  const double Q[2 * 3] = {1.0, 0.2, 0.0, 1.0, 1.0, 0.0};
  double qcum[2];
  double QL = sat_polyline_cumulative(Q, 2, qcum);
  sat_polyline across = {Q, qcum, 2, QL};
  CHECK(sat_roi_compute(v, nv, &across, 0.35, NULL, 0, 1, &adj, mask2, NULL, NULL, &count2, &err) == SAT_OK);
  CHECK(sat_roi_compute(v, nv, &across, 0.35, NULL, 0, 0, &adj, mask, NULL, NULL, &count, &err) == SAT_OK);
  CHECK(count2 == count && memcmp(mask, mask2, nv) == 0);
  /* mismatched adjacency */
  adj.vertex_count--;
  CHECK(sat_roi_compute(v, nv, &line, 1.0, NULL, 0, 1, &adj, mask2, NULL, NULL, &count2, &err) == SAT_ERROR_ARGUMENT);
  adj.vertex_count++;
  sat_adjacency_free(&adj);
  free(mask);
  free(mask2);
  free(l);
  free(l2);
  free(v);
  free(f);
}

static void test_speed(void) {
  /* 150 x 150 = 22.5k vertices, a 400-point sketch across the whole patch, every vertex inside */
  const int g = 150;
  const size_t n = (size_t)g * g;
  double *v = malloc(3 * n * sizeof(double));
  for (int j = 0; j < g; j++)
    for (int i = 0; i < g; i++) {
      size_t id = (size_t)j * g + i;
      v[3 * id] = i / (double)(g - 1);
      v[3 * id + 1] = j / (double)(g - 1);
      v[3 * id + 2] = 0.05 * sin(6.0 * i / g);
    }
  enum { NS = 400 };
  double P[NS * 3], cum[NS];
  for (int k = 0; k < NS; k++) {
    double t = k / (double)(NS - 1);
    P[3 * k] = t;
    P[3 * k + 1] = 0.5 + 0.3 * sin(6.28 * t);
    P[3 * k + 2] = 0.1;
  }
  double L = sat_polyline_cumulative(P, NS, cum);
  sat_polyline line = {P, cum, NS, L};
  uint8_t *mask = malloc(n);
  double *l = malloc(n * sizeof(double)), *foot = malloc(3 * n * sizeof(double));
  size_t count;
  sat_error err;
  double t0 = check_cpu_seconds();
  CHECK(sat_roi_compute(v, n, &line, 2.0, NULL, 0, 0, NULL, mask, l, foot, &count, &err) == SAT_OK);
  double t1 = check_cpu_seconds();
  CHECK(count == n);
  double t2 = check_cpu_seconds();
  CHECK(sat_roi_compute(v, n, &line, 0.2, NULL, 0, 0, NULL, mask, l, foot, &count, &err) == SAT_OK);
  double t3 = check_cpu_seconds();
  printf("test_roi: 22.5k vertices vs a 400-point sketch: %.1f ms (all inside), %.1f ms (%zu inside)\n",
         1e3 * (t1 - t0), 1e3 * (t3 - t2), count);
  CHECK(t1 - t0 < TIME_LIMIT(0.5));
  /* spot-check against brute force */
  int bad = 0;
  for (size_t i = 0; i < n; i += 97) {
    double d = brute_distance(&line, v + 3 * i);
    if ((d < 0.2) != (mask[i] == 1) && fabs(d - 0.2) > 1e-12) bad++;
  }
  CHECK(bad == 0);
  free(v);
  free(mask);
  free(l);
  free(foot);
}

static void test_keys(void) {
  CHECK(sat_keys_eval(NULL, 0, 0.3, 0) == 1.0);
  CHECK(sat_keys_eval(NULL, 0, 0.3, 1) == 1.0);
  const sat_key one = {0.4, 2.0, 0.5};
  CHECK(sat_keys_eval(&one, 1, 0.0, 0) == 2.0 && sat_keys_eval(&one, 1, 1.0, 0) == 2.0);
  CHECK(sat_keys_eval(&one, 1, 0.7, 1) == 0.5);
  const sat_key k3[3] = {{0.2, 2.0, 1.0}, {0.5, 4.0, 3.0}, {0.9, 1.0, 2.0}};
  CHECK(sat_keys_eval(k3, 3, 0.0, 0) == 2.0);
  CHECK(sat_keys_eval(k3, 3, 0.2, 0) == 2.0);
  CHECK_NEAR(sat_keys_eval(k3, 3, 0.35, 0), 3.0, 1e-15);
  CHECK(sat_keys_eval(k3, 3, 0.5, 0) == 4.0);
  CHECK_NEAR(sat_keys_eval(k3, 3, 0.7, 0), 2.5, 1e-15);
  CHECK(sat_keys_eval(k3, 3, 0.95, 0) == 1.0);
  CHECK(sat_keys_eval(k3, 3, 1.0, 0) == 1.0);
  CHECK_NEAR(sat_keys_eval(k3, 3, 0.35, 1), 2.0, 1e-15);
  CHECK_NEAR(sat_keys_eval(k3, 3, 0.8, 1), 2.25, 1e-15);
  CHECK(sat_keys_eval(k3, 3, 0.1, 1) == 1.0);
  /* piecewise linear: the midpoint of any sub-interval is the mean of its ends */
  int lin = 1;
  for (int i = 0; i < 100; i++) {
    double a = 0.2 + 0.3 * urand(), b = 0.2 + 0.3 * urand();
    double m = sat_keys_eval(k3, 3, 0.5 * (a + b), 0), e = 0.5 * (sat_keys_eval(k3, 3, a, 0) + sat_keys_eval(k3, 3, b, 0));
    if (fabs(m - e) > 1e-14) lin = 0;
  }
  CHECK(lin);
  /* coincident keys: a step, finite everywhere */
  const sat_key step[2] = {{0.5, 1.0, 1.0}, {0.5, 3.0, 3.0}};
  CHECK(sat_keys_eval(step, 2, 0.49, 0) == 1.0 && sat_keys_eval(step, 2, 0.5, 0) == 3.0);
}

static void test_horse(void) {
  char path[1024];
  snprintf(path, sizeof path, "%s/horse-gallop/0001.obj", test_data_dir());
  obj_mesh h;
  if (test_obj_read(path, &h) != 0) {
    TEST_DATA_SKIP("test_roi", path);
    return;
  }
  double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
  for (size_t i = 0; i < h.nv; i++)
    for (int c = 0; c < 3; c++) {
      lo[c] = fmin(lo[c], h.v[3 * i + c]);
      hi[c] = fmax(hi[c], h.v[3 * i + c]);
    }
  /* a body-axis sketch (y up, body along z) at 70% height */
  double P[2 * 3] = {0.5 * (lo[0] + hi[0]), lo[1] + 0.7 * (hi[1] - lo[1]), lo[2] + 0.3 * (hi[2] - lo[2]),
                     0.5 * (lo[0] + hi[0]), lo[1] + 0.7 * (hi[1] - lo[1]), lo[2] + 0.7 * (hi[2] - lo[2])};
  double raw_cum[2];
  (void)raw_cum;
  double pts[SAT_SKETCH_MAX_POINTS * 3], cum[SAT_SKETCH_MAX_POINTS];
  size_t np;
  sat_error err;
  sat_mesh m = {h.v, h.nv, h.f, h.nf};
  CHECK(sat_sketch_resample(P, 2, sat_mean_spacing(&m), 0, pts, SAT_SKETCH_MAX_POINTS, &np, &err) == SAT_OK);
  double L = sat_polyline_cumulative(pts, np, cum);
  sat_polyline line = {pts, cum, np, L};
  sat_adjacency adj;
  CHECK(sat_adjacency_build(&m, &adj, &err) == SAT_OK);
  uint8_t *mask = malloc(h.nv), *mask2 = malloc(h.nv);
  double *l = malloc(h.nv * sizeof(double)), *foot = malloc(3 * h.nv * sizeof(double));
  size_t count, count2;
  const double radius = 0.5 * L;
  CHECK(sat_roi_compute(h.v, h.nv, &line, radius, NULL, 0, 0, &adj, mask, l, foot, &count, &err) == SAT_OK);
  CHECK(compare_roi(h.v, h.nv, &line, radius, mask, l, foot) == 0);
  CHECK(sat_roi_compute(h.v, h.nv, &line, radius, NULL, 0, 1, &adj, mask2, NULL, NULL, &count2, &err) == SAT_OK);
  /* the torso ROI is one piece; the connected filter may only remove detached bits (leg ends) */
  CHECK(count > 1000 && count2 <= count && count2 > count / 2);
  int subset = 1;
  for (size_t i = 0; i < h.nv; i++)
    if (mask2[i] && !mask[i]) subset = 0;
  CHECK(subset);
  printf("test_roi: horse torso ROI %zu vertices, %zu connected\n", count, count2);
  sat_adjacency_free(&adj);
  free(mask);
  free(mask2);
  free(l);
  free(foot);
  free(h.v);
  free(h.f);
}

/* ---- fault injection: the n-th allocation fails ---- */
/* fail_countdown, alloc_calls, fi_malloc, fi_realloc, fi_free: test_alloc.h */

/* every allocation failure is reported as such and leaves the outputs untouched */
static void test_out_of_memory(void) {
  double *v;
  int32_t *f;
  size_t nv, nf;
  strips(12, 4, 0.1, 0.3, &v, &nv, &f, &nf);
  sat_mesh m = {v, nv, f, nf};
  sat_adjacency adj;
  sat_error err;
  CHECK(sat_adjacency_build(&m, &adj, &err) == SAT_OK);
  const double P[2 * 3] = {0.2, 0.2, 0.05, 1.0, 0.2, 0.05};
  double cum[2];
  double L = sat_polyline_cumulative(P, 2, cum);
  sat_polyline line = {P, cum, 2, L};
  uint8_t *mask = malloc(nv);
  double *l = malloc(nv * sizeof(double));
  size_t count = 12345;
  sat_allocator a = {fi_malloc, fi_realloc, fi_free, NULL};
  sat_set_allocator(&a);
  alloc_calls = 0;
  CHECK(sat_roi_compute(v, nv, &line, 0.8, NULL, 0, 1, &adj, mask, l, NULL, &count, &err) == SAT_OK);
  const long total = alloc_calls;
  CHECK(total >= 5);
  int ok = 1;
  for (long k = 0; k < total; k++) {
    memset(mask, 7, nv);
    for (size_t i = 0; i < nv; i++) l[i] = -3.0;
    count = 12345;
    fail_countdown = k;
    if (sat_roi_compute(v, nv, &line, 0.8, NULL, 0, 1, &adj, mask, l, NULL, &count, &err) != SAT_ERROR_OUT_OF_MEMORY)
      ok = 0;
    for (size_t i = 0; i < nv; i++)
      if (mask[i] != 7 || l[i] != -3.0) ok = 0;
    if (count != 12345) ok = 0;
  }
  fail_countdown = -1;
  sat_set_allocator(NULL);
  CHECK(ok);
  sat_adjacency_free(&adj);
  free(mask);
  free(l);
  free(v);
  free(f);
}

int main(void) {
  test_membership();
  test_planes();
  test_connected();
  test_speed();
  test_keys();
  test_out_of_memory();
  test_horse();
  return check_report("test_roi");
}

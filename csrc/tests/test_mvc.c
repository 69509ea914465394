/*
 * test_mvc.c — mean value coordinates for closed triangle cages (SPEC §3.1) and the open-mesh
 * identities of the virtual vertex (SPEC §3.2), checked as the properties of SPEC §10 items 1–5:
 * linear precision inside and outside closed meshes, interpolation at vertices and faces, the
 * coplanar skip, the sign of the weight sum, similarity invariance, the paper rule as closed
 * coordinates with the centroid share removed, as a far virtual vertex, and keep-centroid affine
 * reproduction. Inside/outside is decided independently by the generalized winding number.
 */
#include "check.h"
#include "sat_internal.h"

#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#define PI 3.14159265358979323846

/* ------------------------------------------------------------------------------------------------
 * Meshes built in code
 * --------------------------------------------------------------------------------------------- */

typedef struct mesh {
  double *p;
  size_t nv;
  int32_t *t;
  size_t nt;
} mesh;

static void mesh_free(mesh *m) {
  free(m->p);
  free(m->t);
  memset(m, 0, sizeof *m);
}

static double signed_volume(const mesh *m) {
  double v = 0.0;
  for (size_t f = 0; f < m->nt; f++) {
    const double *a = m->p + 3 * m->t[3 * f], *b = m->p + 3 * m->t[3 * f + 1], *c = m->p + 3 * m->t[3 * f + 2];
    double bc[3];
    sat_v3_cross(bc, b, c);
    v += sat_v3_dot(a, bc) / 6.0;
  }
  return v;
}

static void mesh_flip(mesh *m) {
  for (size_t f = 0; f < m->nt; f++) {
    int32_t s = m->t[3 * f + 1];
    m->t[3 * f + 1] = m->t[3 * f + 2];
    m->t[3 * f + 2] = s;
  }
}

/* Orients each face of a mesh that is star-shaped about the origin outward (normal . centroid > 0). */
static void orient_outward(mesh *m) {
  for (size_t f = 0; f < m->nt; f++) {
    int32_t *t = m->t + 3 * f;
    const double *a = m->p + 3 * t[0], *b = m->p + 3 * t[1], *c = m->p + 3 * t[2];
    double e1[3], e2[3], n[3], g[3];
    sat_v3_sub(e1, b, a);
    sat_v3_sub(e2, c, a);
    sat_v3_cross(n, e1, e2);
    for (int k = 0; k < 3; k++) g[k] = (a[k] + b[k] + c[k]) / 3.0;
    if (sat_v3_dot(n, g) < 0.0) {
      int32_t s = t[1];
      t[1] = t[2];
      t[2] = s;
    }
  }
}

static size_t midpoint(mesh *m, int32_t *edge_mid, size_t stride, int32_t a, int32_t b) {
  const int32_t lo = a < b ? a : b, hi = a < b ? b : a;
  int32_t *slot = edge_mid + (size_t)lo * stride + (size_t)hi;
  if (*slot >= 0) return (size_t)*slot;
  double *q = m->p + 3 * m->nv;
  for (int k = 0; k < 3; k++) q[k] = 0.5 * (m->p[3 * a + k] + m->p[3 * b + k]);
  const double len = sat_v3_length(q);
  for (int k = 0; k < 3; k++) q[k] /= len;
  *slot = (int32_t)m->nv;
  return m->nv++;
}

/* Unit icosphere: icosahedron subdivided `levels` times, outward. */
static mesh make_icosphere(int levels) {
  const double g = (1.0 + sqrt(5.0)) / 2.0;
  const double base[12][3] = {{-1, g, 0}, {1, g, 0}, {-1, -g, 0}, {1, -g, 0}, {0, -1, g}, {0, 1, g},
                              {0, -1, -g}, {0, 1, -g}, {g, 0, -1}, {g, 0, 1}, {-g, 0, -1}, {-g, 0, 1}};
  const int32_t faces[20][3] = {{0, 11, 5}, {0, 5, 1}, {0, 1, 7}, {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4},
                                {11, 10, 2}, {10, 7, 6}, {7, 1, 8}, {3, 9, 4}, {3, 4, 2}, {3, 2, 6}, {3, 6, 8},
                                {3, 8, 9}, {4, 9, 5}, {2, 4, 11}, {6, 2, 10}, {8, 6, 7}, {9, 8, 1}};
  size_t nt = 20;
  for (int l = 0; l < levels; l++) nt *= 4;
  const size_t nv_max = 10 * nt / 20 * 1 + 12 + 2 * nt;
  mesh m;
  m.p = malloc(3 * nv_max * sizeof(double));
  m.t = malloc(3 * nt * sizeof(int32_t));
  m.nv = 12;
  m.nt = 20;
  for (int i = 0; i < 12; i++) {
    const double len = sat_v3_length(base[i]);
    for (int k = 0; k < 3; k++) m.p[3 * i + k] = base[i][k] / len;
  }
  memcpy(m.t, faces, sizeof faces);
  for (int l = 0; l < levels; l++) {
    const size_t stride = nv_max;
    int32_t *edge_mid = malloc(nv_max * nv_max * sizeof(int32_t));
    for (size_t i = 0; i < nv_max * nv_max; i++) edge_mid[i] = -1;
    int32_t *nt_new = malloc(3 * 4 * m.nt * sizeof(int32_t));
    for (size_t f = 0; f < m.nt; f++) {
      const int32_t a = m.t[3 * f], b = m.t[3 * f + 1], c = m.t[3 * f + 2];
      const int32_t ab = (int32_t)midpoint(&m, edge_mid, stride, a, b);
      const int32_t bc = (int32_t)midpoint(&m, edge_mid, stride, b, c);
      const int32_t ca = (int32_t)midpoint(&m, edge_mid, stride, c, a);
      const int32_t q[4][3] = {{a, ab, ca}, {b, bc, ab}, {c, ca, bc}, {ab, bc, ca}};
      memcpy(nt_new + 12 * f, q, sizeof q);
    }
    free(m.t);
    free(edge_mid);
    m.t = nt_new;
    m.nt *= 4;
  }
  orient_outward(&m);
  return m;
}

/* Cube [-1, 1]^3, two triangles per face, outward. */
static mesh make_cube(void) {
  mesh m;
  m.nv = 8;
  m.nt = 12;
  m.p = malloc(3 * 8 * sizeof(double));
  m.t = malloc(3 * 12 * sizeof(int32_t));
  for (int i = 0; i < 8; i++) {
    m.p[3 * i + 0] = (i & 1) ? 1.0 : -1.0;
    m.p[3 * i + 1] = (i & 2) ? 1.0 : -1.0;
    m.p[3 * i + 2] = (i & 4) ? 1.0 : -1.0;
  }
  const int32_t q[6][4] = {{0, 1, 3, 2}, {4, 5, 7, 6}, {0, 1, 5, 4}, {2, 3, 7, 6}, {0, 2, 6, 4}, {1, 3, 7, 5}};
  for (int f = 0; f < 6; f++) {
    const int32_t t[6] = {q[f][0], q[f][1], q[f][2], q[f][0], q[f][2], q[f][3]};
    memcpy(m.t + 6 * f, t, sizeof t);
  }
  orient_outward(&m);
  return m;
}

/* Non-convex, star-shaped: the icosphere with radius 1 + 0.45 sin(3 phi) sin(2 theta) (bumps and dents). */
static mesh make_bumpy(void) {
  mesh m = make_icosphere(2);
  for (size_t i = 0; i < m.nv; i++) {
    double *p = m.p + 3 * i;
    const double th = acos(p[2] < -1 ? -1 : (p[2] > 1 ? 1 : p[2])), ph = atan2(p[1], p[0]);
    const double r = 1.0 + 0.45 * sin(3.0 * ph) * sin(2.0 * th);
    for (int k = 0; k < 3; k++) p[k] *= r;
  }
  return m; /* radial scaling keeps the outward orientation of a star-shaped mesh */
}

/* Torus (genus 1, not star-shaped): R = 1, r = 0.4, nu x nv quads, outward. */
static mesh make_torus(int nu, int nv) {
  mesh m;
  m.nv = (size_t)nu * (size_t)nv;
  m.nt = 2 * m.nv;
  m.p = malloc(3 * m.nv * sizeof(double));
  m.t = malloc(3 * m.nt * sizeof(int32_t));
  for (int i = 0; i < nu; i++) {
    for (int j = 0; j < nv; j++) {
      const double u = 2 * PI * i / nu, v = 2 * PI * j / nv;
      double *p = m.p + 3 * (i * nv + j);
      p[0] = (1.0 + 0.4 * cos(v)) * cos(u);
      p[1] = (1.0 + 0.4 * cos(v)) * sin(u);
      p[2] = 0.4 * sin(v);
    }
  }
  size_t f = 0;
  for (int i = 0; i < nu; i++) {
    for (int j = 0; j < nv; j++) {
      const int32_t a = i * nv + j, b = ((i + 1) % nu) * nv + j, c = ((i + 1) % nu) * nv + (j + 1) % nv,
                    d = i * nv + (j + 1) % nv;
      const int32_t t[6] = {a, b, c, a, c, d};
      memcpy(m.t + 3 * f, t, sizeof t);
      f += 2;
    }
  }
  if (signed_volume(&m) < 0.0) mesh_flip(&m);
  return m;
}

/* ------------------------------------------------------------------------------------------------
 * Helpers
 * --------------------------------------------------------------------------------------------- */

static uint64_t rng = 0x9E3779B97F4A7C15ull;
static double rnd(void) {
  rng ^= rng << 13;
  rng ^= rng >> 7;
  rng ^= rng << 17;
  return (double)(rng >> 11) / 9007199254740992.0;
}
static double rnd_range(double a, double b) { return a + (b - a) * rnd(); }

/* Generalized winding number (Van Oosterom–Strackee solid angles): 1 inside, 0 outside. */
static double winding(const mesh *m, const double x[3]) {
  double total = 0.0;
  for (size_t f = 0; f < m->nt; f++) {
    double a[3], b[3], c[3], bc[3];
    sat_v3_sub(a, m->p + 3 * m->t[3 * f], x);
    sat_v3_sub(b, m->p + 3 * m->t[3 * f + 1], x);
    sat_v3_sub(c, m->p + 3 * m->t[3 * f + 2], x);
    const double la = sat_v3_length(a), lb = sat_v3_length(b), lc = sat_v3_length(c);
    sat_v3_cross(bc, b, c);
    const double num = sat_v3_dot(a, bc);
    const double den = la * lb * lc + sat_v3_dot(a, b) * lc + sat_v3_dot(a, c) * lb + sat_v3_dot(b, c) * la;
    total += 2.0 * atan2(num, den);
  }
  return total / (4.0 * PI);
}

/* Conditioning of x for Ju's formula: the smallest |det[u0, u1, u2]| over the triangles. The per-
 * triangle terms are 0/0 limits as x approaches a triangle's plane, with rounding error about
 * 1e-16 / |det|, and the SPEC skips triangles with |det| < 1e-8 (error about |det|): near some
 * triangle's plane linear precision is therefore only about sqrt(machine epsilon). */
static double min_abs_det(const mesh *m, const double x[3]) {
  double md = HUGE_VAL;
  for (size_t f = 0; f < m->nt; f++) {
    double u[3][3], bc[3];
    for (int k = 0; k < 3; k++) {
      sat_v3_sub(u[k], m->p + 3 * m->t[3 * f + k], x);
      const double l = sat_v3_length(u[k]);
      for (int c = 0; c < 3; c++) u[k][c] /= l;
    }
    sat_v3_cross(bc, u[1], u[2]);
    md = fmin(md, fabs(sat_v3_dot(u[0], bc)));
  }
  return md;
}

/* Normalized MVC; returns the kind, writes lambda (nv) and the unnormalized sum. */
static sat_mvc_kind mvc_lambda(const mesh *m, const uint8_t *mu, const double x[3], double *lambda, double *r_sum,
                               double *r_sum_all) {
  double *scratch = malloc(4 * m->nv * sizeof(double));
  double sum_all = 0.0;
  const sat_mvc_kind kind = sat_mvc_weights(x, m->p, m->nv, mu, m->t, m->nt, lambda, scratch, &sum_all);
  free(scratch);
  double sum = 0.0;
  for (size_t j = 0; j < m->nv; j++) sum += lambda[j];
  if (r_sum) *r_sum = sum;
  if (r_sum_all) *r_sum_all = sum_all;
  for (size_t j = 0; j < m->nv; j++) lambda[j] /= sum;
  return kind;
}

static double reproduction_error(const mesh *m, const double *lambda, const double x[3]) {
  double y[3] = {0, 0, 0};
  for (size_t j = 0; j < m->nv; j++) {
    for (int k = 0; k < 3; k++) y[k] += lambda[j] * m->p[3 * j + k];
  }
  return sat_v3_dist(y, x);
}

/* ------------------------------------------------------------------------------------------------
 * SPEC §10.1 and §10.3: linear precision, sign of the sum, orientation flip
 * --------------------------------------------------------------------------------------------- */

static void test_closed(const char *name, mesh *m, double box, int samples) {
  double *lam = malloc(m->nv * sizeof(double));
  double *lam_flip = malloc(m->nv * sizeof(double));
  double worst = 0.0, worst_unit = 0.0, worst_flip = 0.0, worst_all = 0.0, worst_flip_all = 0.0;
  int inside = 0, outside = 0, inside_pos = 0, outside_neg = 0, flipped = 0, finite = 1, near_plane = 0;
  for (int s = 0; s < samples; s++) {
    const double x[3] = {rnd_range(-box, box), rnd_range(-box, box), rnd_range(-box, box)};
    const double wn = winding(m, x);
    if (fabs(wn - round(wn)) > 1e-6) continue; /* on the surface to rounding */
    double sum = 0.0;
    const sat_mvc_kind kind = mvc_lambda(m, NULL, x, lam, &sum, NULL);
    if (kind != SAT_MVC_GENERAL) continue;
    double unit = -1.0;
    for (size_t j = 0; j < m->nv; j++) {
      unit += lam[j];
      if (!isfinite(lam[j])) finite = 0;
    }
    const double err = reproduction_error(m, lam, x) / (1.0 + sat_v3_length(x));
    const int well = min_abs_det(m, x) >= 1e-6;
    near_plane += !well;
    if (well && err > worst) worst = err;
    if (err > worst_all) worst_all = err;
    if (fabs(unit) > worst_unit) worst_unit = fabs(unit);
    if (wn > 0.5) {
      inside++;
      if (sum > 0.0) inside_pos++;
    } else {
      outside++;
      if (sum < 0.0) outside_neg++;
    }
    /* reversing every triangle flips the sign of the sum but not the coordinates */
    mesh_flip(m);
    double sum_flip = 0.0;
    mvc_lambda(m, NULL, x, lam_flip, &sum_flip, NULL);
    mesh_flip(m);
    if (sum_flip * sum < 0.0) flipped++;
    for (size_t j = 0; j < m->nv; j++) {
      const double d = fabs(lam[j] - lam_flip[j]);
      if (well && d > worst_flip) worst_flip = d;
      if (d > worst_flip_all) worst_flip_all = d;
    }
  }
  printf("  %-9s inside %d outside %d (%d within 1e-6 of a face plane): linear precision %.2e (all %.2e),\n"
         "            |sum-1| %.2e, flip %.2e (all %.2e)\n",
         name, inside, outside, near_plane, worst, worst_all, worst_unit, worst_flip, worst_flip_all);
  CHECK(finite);
  CHECK(inside >= 20);
  CHECK(outside >= 20);
  CHECK(worst < 1e-9);
  CHECK(worst_all < 3e-8);
  CHECK(worst_flip_all < 3e-8);
  CHECK(worst_unit < 1e-12);
  /* Ju's convention: outward (positive volume) triangles give a positive sum inside, negative outside */
  CHECK(inside_pos == inside);
  CHECK(outside_neg == outside);
  CHECK(flipped == inside + outside);
  CHECK(worst_flip < 1e-9);
  free(lam);
  free(lam_flip);
}

/* ------------------------------------------------------------------------------------------------
 * SPEC §10.2: vertices, faces, coplanar faces
 * --------------------------------------------------------------------------------------------- */

static void test_interpolation(void) {
  mesh m = make_bumpy();
  double *lam = malloc(m.nv * sizeof(double));
  int vertex_ok = 1, face_ok = 1, edge_ok = 1;
  for (size_t k = 0; k < m.nv; k += 7) {
    sat_mvc_kind kind = mvc_lambda(&m, NULL, m.p + 3 * k, lam, NULL, NULL);
    if (kind != SAT_MVC_ON_VERTEX) vertex_ok = 0;
    for (size_t j = 0; j < m.nv; j++) {
      if (lam[j] != (j == k ? 1.0 : 0.0)) vertex_ok = 0;
    }
    /* within the distance tolerance (1e-12 of the diagonal) it is still the vertex */
    const double x[3] = {m.p[3 * k] + 1e-14, m.p[3 * k + 1] - 1e-14, m.p[3 * k + 2]};
    kind = mvc_lambda(&m, NULL, x, lam, NULL, NULL);
    if (kind != SAT_MVC_ON_VERTEX || lam[k] != 1.0) vertex_ok = 0;
  }
  CHECK(vertex_ok);
  /* continuity: just off a vertex the coordinate tends to 1 */
  {
    const double x[3] = {m.p[0] * (1 - 1e-7), m.p[1] * (1 - 1e-7), m.p[2] * (1 - 1e-7)};
    const sat_mvc_kind kind = mvc_lambda(&m, NULL, x, lam, NULL, NULL);
    CHECK(kind == SAT_MVC_GENERAL);
    CHECK(fabs(lam[0] - 1.0) < 1e-5);
  }
  double worst = 0.0;
  for (size_t f = 0; f < m.nt; f += 5) {
    double a = rnd_range(0.05, 0.9), b = rnd_range(0.05, 0.9);
    if (a + b > 0.95) {
      const double g = 0.95 / (a + b);
      a *= g;
      b *= g;
    }
    const double c = 1.0 - a - b;
    const int32_t *t = m.t + 3 * f;
    double x[3];
    for (int k = 0; k < 3; k++) x[k] = a * m.p[3 * t[0] + k] + b * m.p[3 * t[1] + k] + c * m.p[3 * t[2] + k];
    const sat_mvc_kind kind = mvc_lambda(&m, NULL, x, lam, NULL, NULL);
    if (kind != SAT_MVC_ON_FACE) face_ok = 0;
    const double expect[3] = {a, b, c};
    for (size_t j = 0; j < m.nv; j++) {
      double e = 0.0;
      for (int k = 0; k < 3; k++) {
        if ((size_t)t[k] == j) e = expect[k];
      }
      if (e == 0.0 && lam[j] != 0.0) face_ok = 0; /* exactly zero off the face */
      if (fabs(lam[j] - e) > worst) worst = fabs(lam[j] - e);
    }
  }
  printf("  in-face barycentrics: max error %.2e\n", worst);
  CHECK(face_ok);
  CHECK(worst < 1e-12);
  /* on an edge: linear interpolation of its two end points */
  for (size_t f = 0; f < m.nt; f += 11) {
    const int32_t *t = m.t + 3 * f;
    double x[3];
    for (int k = 0; k < 3; k++) x[k] = 0.3 * m.p[3 * t[0] + k] + 0.7 * m.p[3 * t[1] + k];
    const sat_mvc_kind kind = mvc_lambda(&m, NULL, x, lam, NULL, NULL);
    if (kind != SAT_MVC_ON_FACE || fabs(lam[t[0]] - 0.3) > 1e-12 || fabs(lam[t[1]] - 0.7) > 1e-12) edge_ok = 0;
  }
  CHECK(edge_ok);
  free(lam);
  mesh_free(&m);

  /* coplanar with a face but outside it: the face is skipped, linear precision still holds, and the
   * coordinates are the limit of the neighbouring off-plane points */
  mesh cube = make_cube();
  double *lc = malloc(cube.nv * sizeof(double)), *ln = malloc(cube.nv * sizeof(double));
  const double probes[4][3] = {{3.0, 0.2, 1.0}, {0.3, -2.5, 1.0}, {1.0, 1.7, -0.4}, {-4.0, -1.0, 0.5}};
  for (int i = 0; i < 4; i++) {
    const sat_mvc_kind kind = mvc_lambda(&cube, NULL, probes[i], lc, NULL, NULL);
    CHECK(kind == SAT_MVC_GENERAL);
    const double err = reproduction_error(&cube, lc, probes[i]);
    CHECK(err < 1e-12);
    double near[3] = {probes[i][0], probes[i][1], probes[i][2]};
    const int axis = fabs(near[2]) == 1.0 ? 2 : (fabs(near[0]) == 1.0 ? 0 : 1);
    near[axis] += 1e-8;
    mvc_lambda(&cube, NULL, near, ln, NULL, NULL);
    double diff = 0.0;
    for (size_t j = 0; j < cube.nv; j++) diff = fmax(diff, fabs(lc[j] - ln[j]));
    CHECK(diff < 1e-6);
  }
  free(lc);
  free(ln);
  mesh_free(&cube);
}

/* Regular tetrahedron: by symmetry the centroid has coordinates 1/4 (a small golden case). */
static void test_tetrahedron(void) {
  mesh m;
  m.nv = 4;
  m.nt = 4;
  double p[12] = {1, 1, 1, 1, -1, -1, -1, 1, -1, -1, -1, 1};
  int32_t t[12] = {0, 1, 2, 0, 3, 1, 0, 2, 3, 1, 3, 2};
  m.p = p;
  m.t = t;
  orient_outward(&m);
  double lam[4];
  const double x[3] = {0, 0, 0};
  const sat_mvc_kind kind = mvc_lambda(&m, NULL, x, lam, NULL, NULL);
  CHECK(kind == SAT_MVC_GENERAL);
  for (int j = 0; j < 4; j++) CHECK_NEAR(lam[j], 0.25, 1e-15);
  /* mu = NULL and mu = all ones are the same computation */
  const uint8_t ones[4] = {1, 1, 1, 1};
  double w1[4], w2[4], scratch[16], s1, s2;
  const double y[3] = {0.3, -0.2, 0.1};
  sat_mvc_weights(y, p, 4, NULL, t, 4, w1, scratch, &s1);
  sat_mvc_weights(y, p, 4, ones, t, 4, w2, scratch, &s2);
  CHECK(memcmp(w1, w2, sizeof w1) == 0 && s1 == s2);
}

/* ------------------------------------------------------------------------------------------------
 * SPEC §10.4: similarity invariance
 * --------------------------------------------------------------------------------------------- */

static void test_similarity(void) {
  mesh m = make_bumpy();
  mesh moved = m;
  moved.p = malloc(3 * m.nv * sizeof(double));
  double q[4];
  double n = 0.0;
  for (int k = 0; k < 4; k++) {
    q[k] = rnd_range(-1, 1);
    n += q[k] * q[k];
  }
  n = sqrt(n);
  for (int k = 0; k < 4; k++) q[k] /= n;
  const double w = q[0], a = q[1], b = q[2], c = q[3];
  const double R[9] = {1 - 2 * (b * b + c * c), 2 * (a * b - c * w), 2 * (a * c + b * w),
                       2 * (a * b + c * w), 1 - 2 * (a * a + c * c), 2 * (b * c - a * w),
                       2 * (a * c - b * w), 2 * (b * c + a * w), 1 - 2 * (a * a + b * b)};
  const double scales[2] = {1e-3, 1e4};
  double *l0 = malloc(m.nv * sizeof(double)), *l1 = malloc(m.nv * sizeof(double));
  double worst = 0.0;
  for (int si = 0; si < 2; si++) {
    const double s = scales[si], tr[3] = {rnd_range(-50, 50), rnd_range(-50, 50), rnd_range(-50, 50)};
    for (size_t j = 0; j < m.nv; j++) {
      const double *p = m.p + 3 * j;
      for (int k = 0; k < 3; k++) moved.p[3 * j + k] = s * (R[3 * k] * p[0] + R[3 * k + 1] * p[1] + R[3 * k + 2] * p[2]) + tr[k];
    }
    for (int i = 0; i < 60; i++) {
      const double x[3] = {rnd_range(-2, 2), rnd_range(-2, 2), rnd_range(-2, 2)};
      double y[3];
      for (int k = 0; k < 3; k++) y[k] = s * (R[3 * k] * x[0] + R[3 * k + 1] * x[1] + R[3 * k + 2] * x[2]) + tr[k];
      mvc_lambda(&m, NULL, x, l0, NULL, NULL);
      mvc_lambda(&moved, NULL, y, l1, NULL, NULL);
      for (size_t j = 0; j < m.nv; j++) worst = fmax(worst, fabs(l0[j] - l1[j]));
    }
  }
  printf("  similarity invariance: max |dlambda| %.2e\n", worst);
  CHECK(worst < 1e-9);
  free(l0);
  free(l1);
  free(moved.p);
  mesh_free(&m);
}

/* ------------------------------------------------------------------------------------------------
 * SPEC §10.5: open meshes (icosphere with its top cap cut off, fan-filled to the loop centroid C)
 * --------------------------------------------------------------------------------------------- */

typedef struct open_cage {
  mesh m;              /* real vertices 0..real-1, C = vertex `real`, caps (v, u, C) last */
  size_t real;
  int32_t *loop;       /* loop vertices */
  size_t loop_count;
} open_cage;

static open_cage make_open_icosphere(double zcut) {
  mesh s = make_icosphere(2);
  open_cage oc;
  memset(&oc, 0, sizeof oc);
  int32_t *keep = malloc(s.nt * sizeof(int32_t));
  size_t kept = 0;
  for (size_t f = 0; f < s.nt; f++) {
    double z = 0.0;
    for (int k = 0; k < 3; k++) z += s.p[3 * s.t[3 * f + k] + 2] / 3.0;
    if (z < zcut) keep[kept++] = (int32_t)f;
  }
  /* compact the used vertices */
  int32_t *map = malloc(s.nv * sizeof(int32_t));
  for (size_t j = 0; j < s.nv; j++) map[j] = -1;
  size_t real = 0;
  for (size_t i = 0; i < kept; i++) {
    for (int k = 0; k < 3; k++) {
      const int32_t v = s.t[3 * keep[i] + k];
      if (map[v] < 0) map[v] = (int32_t)real++;
    }
  }
  /* boundary half-edges: u->v with v->u absent */
  size_t nb = 0;
  int32_t *bu = malloc(3 * kept * sizeof(int32_t)), *bv = malloc(3 * kept * sizeof(int32_t));
  for (size_t i = 0; i < kept; i++) {
    for (int k = 0; k < 3; k++) {
      const int32_t u = map[s.t[3 * keep[i] + k]], v = map[s.t[3 * keep[i] + (k + 1) % 3]];
      int found = 0;
      for (size_t i2 = 0; i2 < kept && !found; i2++) {
        for (int k2 = 0; k2 < 3; k2++) {
          if (map[s.t[3 * keep[i2] + k2]] == v && map[s.t[3 * keep[i2] + (k2 + 1) % 3]] == u) found = 1;
        }
      }
      if (!found) {
        bu[nb] = u;
        bv[nb] = v;
        nb++;
      }
    }
  }
  oc.real = real;
  oc.m.nv = real + 1;
  oc.m.nt = kept + nb;
  oc.m.p = malloc(3 * oc.m.nv * sizeof(double));
  oc.m.t = malloc(3 * oc.m.nt * sizeof(int32_t));
  for (size_t j = 0; j < s.nv; j++) {
    if (map[j] >= 0) memcpy(oc.m.p + 3 * map[j], s.p + 3 * j, 3 * sizeof(double));
  }
  for (size_t i = 0; i < kept; i++) {
    for (int k = 0; k < 3; k++) oc.m.t[3 * i + k] = map[s.t[3 * keep[i] + k]];
  }
  /* one loop here: its vertices are the origins of the boundary half-edges */
  oc.loop = malloc(nb * sizeof(int32_t));
  oc.loop_count = nb;
  double c[3] = {0, 0, 0};
  for (size_t i = 0; i < nb; i++) {
    oc.loop[i] = bu[i];
    sat_v3_add(c, c, oc.m.p + 3 * bu[i]);
    const int32_t t[3] = {bv[i], bu[i], (int32_t)real};
    memcpy(oc.m.t + 3 * (kept + i), t, sizeof t);
  }
  for (int k = 0; k < 3; k++) oc.m.p[3 * real + k] = c[k] / (double)nb;
  free(keep);
  free(map);
  free(bu);
  free(bv);
  mesh_free(&s);
  return oc;
}

static void test_open_identities(void) {
  open_cage oc = make_open_icosphere(0.6);
  mesh *m = &oc.m;
  const size_t nv = m->nv, real = oc.real;
  const double *C = m->p + 3 * real;
  uint8_t *mu = malloc(nv);
  memset(mu, 1, nv);
  mu[real] = 0;
  printf("  open icosphere: %zu real vertices, %zu loop vertices, %zu triangles, C z = %.3f\n", real,
         oc.loop_count, m->nt, C[2]);
  CHECK(oc.loop_count >= 5);
  /* the fan-filled mesh is closed and outward */
  CHECK(signed_volume(m) > 0.0);

  double *lp = malloc(nv * sizeof(double)), *lc = malloc(nv * sizeof(double));
  double *wp = malloc(nv * sizeof(double)), *wc = malloc(nv * sizeof(double)), *scratch = malloc(4 * (nv + 1) * sizeof(double));
  double worst_ratio = 0.0, worst_sumall = 0.0, worst_dir = 0.0, worst_affine = 0.0, worst_affine_all = 0.0;
  double paper_affine = 0.0, far_err[3] = {0.0, 0.0, 0.0};
  const double far_D[3] = {1e5, 1e7, 1e9};
  int same_real = 1, virtual_zero = 1, samples = 0, well_samples = 0;
  /* a random affine map; C moves with the mean of its loop, i.e. A C + b */
  double A[9], bvec[3];
  for (int k = 0; k < 9; k++) A[k] = (k % 4 == 0 ? 1.0 : 0.0) + rnd_range(-0.4, 0.4);
  for (int k = 0; k < 3; k++) bvec[k] = rnd_range(-2, 2);
  double *moved = malloc(3 * nv * sizeof(double));
  for (size_t j = 0; j < real; j++) {
    const double *p = m->p + 3 * j;
    for (int k = 0; k < 3; k++) moved[3 * j + k] = A[3 * k] * p[0] + A[3 * k + 1] * p[1] + A[3 * k + 2] * p[2] + bvec[k];
  }
  double Cm[3] = {0, 0, 0};
  for (size_t i = 0; i < oc.loop_count; i++) sat_v3_add(Cm, Cm, moved + 3 * oc.loop[i]);
  for (int k = 0; k < 3; k++) moved[3 * real + k] = Cm[k] / (double)oc.loop_count;

  /* the cage with a finite virtual vertex F at distance D along x -> C */
  mesh far = *m;
  far.p = malloc(3 * nv * sizeof(double));
  memcpy(far.p, m->p, 3 * nv * sizeof(double));
  double *lf = malloc(nv * sizeof(double));

  for (int s = 0; s < 300; s++) {
    const double x[3] = {rnd_range(-1.6, 1.6), rnd_range(-1.6, 1.6), rnd_range(-1.6, 1.2)};
    if (sat_v3_dist(x, C) < 0.05) continue;
    double sum_all = 0.0, sum_closed = 0.0;
    const sat_mvc_kind kp = sat_mvc_weights(x, m->p, nv, mu, m->t, m->nt, wp, scratch, &sum_all);
    const sat_mvc_kind kc = sat_mvc_weights(x, m->p, nv, NULL, m->t, m->nt, wc, scratch, NULL);
    if (kp != SAT_MVC_GENERAL || kc != SAT_MVC_GENERAL) continue;
    samples++;
    if (wp[real] != 0.0) virtual_zero = 0;
    double sum_real = 0.0;
    for (size_t j = 0; j < real; j++) {
      if (wp[j] != wc[j]) same_real = 0;
      sum_real += wp[j];
    }
    for (size_t j = 0; j < nv; j++) sum_closed += wc[j];
    worst_sumall = fmax(worst_sumall, fabs(sum_all - sum_closed) / fabs(sum_closed));
    for (size_t j = 0; j < real; j++) lp[j] = wp[j] / sum_real;
    for (size_t j = 0; j < nv; j++) lc[j] = wc[j] / sum_closed;
    /* identity 1: lambda^paper = lambda^closed / (1 - lambda_C^closed) */
    double scale = 0.0;
    for (size_t j = 0; j < real; j++) scale = fmax(scale, fabs(lp[j]));
    for (size_t j = 0; j < real; j++) worst_ratio = fmax(worst_ratio, fabs(lp[j] - lc[j] / (1.0 - lc[real])) / scale);

    /* identity 2: a real vertex F at distance D along x -> C. F's direction is C's, so without F's
     * own weight the coordinates are the paper's to rounding; with it they converge like 1/D */
    double dir[3];
    sat_v3_sub(dir, C, x);
    const double dl = sat_v3_length(dir);
    for (int di = 0; di < 3; di++) {
      for (int k = 0; k < 3; k++) far.p[3 * real + k] = x[k] + far_D[di] * dir[k] / dl;
      mvc_lambda(&far, NULL, x, lf, NULL, NULL);
      for (size_t j = 0; j < real; j++) far_err[di] = fmax(far_err[di], fabs(lf[j] - lp[j]) / scale);
      if (di == 1) {
        for (size_t j = 0; j < real; j++) worst_dir = fmax(worst_dir, fabs(lf[j] / (1.0 - lf[real]) - lp[j]) / scale);
      }
    }

    /* identity 3: keep-centroid (C real, folded into its loop) reproduces the affine motion */
    double y[3] = {0, 0, 0}, yp[3] = {0, 0, 0}, ax[3];
    double *fold = lc; /* fold lambda_C into the loop vertices */
    const double share = lc[real] / (double)oc.loop_count;
    for (size_t i = 0; i < oc.loop_count; i++) fold[oc.loop[i]] += share;
    for (size_t j = 0; j < real; j++) {
      for (int k = 0; k < 3; k++) {
        y[k] += fold[j] * moved[3 * j + k];
        yp[k] += lp[j] * moved[3 * j + k];
      }
    }
    for (int k = 0; k < 3; k++) ax[k] = A[3 * k] * x[0] + A[3 * k + 1] * x[1] + A[3 * k + 2] * x[2] + bvec[k];
    const double aerr = sat_v3_dist(y, ax);
    if (min_abs_det(m, x) >= 1e-3) {
      well_samples++;
      worst_affine = fmax(worst_affine, aerr);
    }
    worst_affine_all = fmax(worst_affine_all, aerr);
    paper_affine = fmax(paper_affine, sat_v3_dist(yp, ax));
  }
  printf("  open identities over %d points: paper vs closed/(1-lC) %.2e, sum_all %.2e,\n"
         "    far vertex without its own share (D=1e7) %.2e, with it: D=1e5 %.2e, 1e7 %.2e, 1e9 %.2e,\n"
         "    keep-centroid affine %.2e (%d points with min|det| >= 1e-3; all: %.2e), paper rule affine %.2e\n",
         samples, worst_ratio, worst_sumall, worst_dir, far_err[0], far_err[1], far_err[2], worst_affine, well_samples,
         worst_affine_all, paper_affine);
  CHECK(samples > 200);
  CHECK(well_samples > 50);
  CHECK(virtual_zero);
  CHECK(same_real);
  CHECK(worst_sumall < 1e-12);
  CHECK(worst_ratio < 1e-12);
  CHECK(worst_dir < 1e-10);
  /* the finite vertex's own share is O(1/D): error x D stays bounded and shrinks 100x per 100x D */
  CHECK(far_err[1] < 1e-9 * 1e3);
  CHECK(far_err[2] < 1e-9 * 10);
  CHECK(far_err[0] > 30.0 * far_err[1] && far_err[0] < 300.0 * far_err[1]);
  CHECK(worst_affine < 1e-12);
  CHECK(worst_affine_all < 1e-9);
  CHECK(paper_affine > 1e-3); /* the paper rule loses linear precision (SPEC §3.2) */

  /* x inside a cap triangle (v, u, C): the limit rule gives the two loop vertices the ratio of the
   * closed barycentrics, and sum(w) / sum_all is their real share */
  {
    const int32_t *t = m->t + 3 * (m->nt - 1);
    double x[3];
    const double bary[3] = {0.5, 0.3, 0.2};
    for (int k = 0; k < 3; k++) x[k] = bary[0] * m->p[3 * t[0] + k] + bary[1] * m->p[3 * t[1] + k] + bary[2] * m->p[3 * t[2] + k];
    double sum_all = 0.0;
    const sat_mvc_kind kind = sat_mvc_weights(x, m->p, nv, mu, m->t, m->nt, wp, scratch, &sum_all);
    CHECK(kind == SAT_MVC_ON_FACE);
    CHECK_NEAR(wp[t[0]], 0.5 / 0.8, 1e-12);
    CHECK_NEAR(wp[t[1]], 0.3 / 0.8, 1e-12);
    CHECK(wp[real] == 0.0);
    CHECK_NEAR(1.0 / sum_all, 0.8, 1e-12);
  }
  /* x on the virtual vertex: its direction is undefined */
  {
    double sum_all = 1.0;
    const sat_mvc_kind kind = sat_mvc_weights(C, m->p, nv, mu, m->t, m->nt, wp, scratch, &sum_all);
    CHECK(kind == SAT_MVC_DEGENERATE);
    double s = 0.0;
    for (size_t j = 0; j < nv; j++) s += fabs(wp[j]);
    CHECK(s == 0.0 && sum_all == 0.0);
  }
  /* along the axis through C the real share rho = sum_real / sum_all = 1 - lambda_C^closed falls
   * to 0 at the hole (SPEC §3.2), and sum_all changes sign across the cap (inside / outside) */
  {
    const double offsets[8] = {-0.6, -0.3, -0.1, -0.03, -0.01, 0.01, 0.03, 0.3};
    double rho[8], sums[8];
    for (int i = 0; i < 8; i++) {
      const double x[3] = {C[0], C[1], C[2] + offsets[i]};
      sat_mvc_weights(x, m->p, nv, mu, m->t, m->nt, wp, scratch, &sums[i]);
      double sr = 0.0;
      for (size_t j = 0; j < real; j++) sr += wp[j];
      rho[i] = sr / sums[i];
    }
    printf("  rho along the axis at C%+.2f .. C%+.2f:", offsets[0], offsets[7]);
    for (int i = 0; i < 8; i++) printf(" %.3f", rho[i]);
    printf("\n");
    int decreasing = 1;
    for (int i = 1; i < 5; i++) decreasing &= rho[i] < rho[i - 1];
    CHECK(decreasing);
    CHECK(rho[4] < 0.05 && rho[5] < 0.05 && rho[7] < 0.1);
    CHECK(sums[4] > 0.0 && sums[5] < 0.0);
  }
  free(lf);
  free(far.p);
  free(moved);
  free(mu);
  free(lp);
  free(lc);
  free(wp);
  free(wc);
  free(scratch);
  free(oc.loop);
  mesh_free(&oc.m);
}

int main(void) {
  test_tetrahedron();
  mesh ico = make_icosphere(1), cube = make_cube(), bumpy = make_bumpy(), torus = make_torus(24, 12);
  CHECK(signed_volume(&ico) > 0 && signed_volume(&cube) > 0 && signed_volume(&bumpy) > 0 && signed_volume(&torus) > 0);
  test_closed("icosphere", &ico, 1.6, 400);
  test_closed("cube", &cube, 2.0, 400);
  test_closed("bumpy", &bumpy, 1.8, 400);
  test_closed("torus", &torus, 1.6, 500);
  mesh_free(&ico);
  mesh_free(&cube);
  mesh_free(&bumpy);
  mesh_free(&torus);
  test_interpolation();
  test_similarity();
  test_open_identities();
  return check_report("test_mvc");
}

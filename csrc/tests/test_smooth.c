/*
 * test_smooth.c — least-squares smoothing (SPEC §5, §10 items 8, 9, 10 and 11):
 *  - neighbourhoods a_j and the validity test, against a brute-force reference (radius + 1-ring,
 *    ascending distance, ties by index; point clouds: radius, or the 6 nearest);
 *  - the assembled system is the minimizer of the four energies written out independently here:
 *    zero gradient and E(Y + d) - E(Y) = d^T N d;
 *  - static (V^new = X gives X), translation covariance, only E_d gives V^new exactly;
 *  - N bit-identical for two frames, fresh vs reused factorization to 1e-12, residual <= 1e-10;
 *  - CHOLMOD and UMFPACK agree; all w_d = 0 is a clear SAT_ERROR_SOLVER;
 *  - a rigid rotation is reproduced with w_l = 0, not with w_l > 0, and again with el_rotated;
 *  - the normalized weighting is scale covariant; 1 and 2 threads give identical bits;
 *  - the real horse-gallop mesh (static and a real frame), with timings for both solvers.
 * Set SAT_BENCH=1 to also time the 21,887-vertex camel (the speed target of the task).
 */
#define _POSIX_C_SOURCE 200809L
#include "check.h"
#include "test_data.h"
#include "sat_internal.h"

#include <math.h>
#include <stdatomic.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

/* ------------------------------------------------------------------------------------------------
 * Meshes built in code, and a small OBJ reader
 * --------------------------------------------------------------------------------------------- */

typedef struct test_mesh {
  double *p;
  size_t n;
  int32_t *t;
  size_t nt;
} test_mesh;

static void mesh_free(test_mesh *m) {
  free(m->p);
  free(m->t);
  memset(m, 0, sizeof *m);
}

static sat_mesh as_sat(const test_mesh *m, int cloud) {
  sat_mesh s = {m->p, m->n, cloud ? NULL : m->t, cloud ? 0 : m->nt};
  return s;
}

static uint64_t rng_state = 7;

static double urand(void) {
  rng_state = rng_state * 6364136223846793005ull + 1442695040888963407ull;
  return ((double)(rng_state >> 11) / 9007199254740992.0) * 2.0 - 1.0;
}

/* Midpoint of edge (a, b), created once (linear search over a small edge list). */
static int32_t midpoint(test_mesh *m, int32_t *edge_a, int32_t *edge_b, int32_t *edge_v, size_t *edges, int32_t a,
                        int32_t b) {
  const int32_t lo = a < b ? a : b, hi = a < b ? b : a;
  for (size_t e = 0; e < *edges; e++)
    if (edge_a[e] == lo && edge_b[e] == hi) return edge_v[e];
  const int32_t v = (int32_t)m->n++;
  double *q = m->p + 3 * (size_t)v;
  for (int c = 0; c < 3; c++) q[c] = 0.5 * (m->p[3 * (size_t)a + c] + m->p[3 * (size_t)b + c]);
  const double len = sat_v3_length(q);
  for (int c = 0; c < 3; c++) q[c] /= len;
  edge_a[*edges] = lo, edge_b[*edges] = hi, edge_v[*edges] = v;
  (*edges)++;
  return v;
}

/* Unit icosphere with `levels` subdivisions; jitter > 0 perturbs every vertex (no distance ties). */
static test_mesh icosphere(int levels, double jitter) {
  const double g = (1.0 + sqrt(5.0)) / 2.0;
  const double base[12][3] = {{-1, g, 0}, {1, g, 0}, {-1, -g, 0}, {1, -g, 0}, {0, -1, g}, {0, 1, g},
                              {0, -1, -g}, {0, 1, -g}, {g, 0, -1}, {g, 0, 1}, {-g, 0, -1}, {-g, 0, 1}};
  const int32_t faces[20][3] = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4},
                                {11, 10, 2}, {10, 7, 6}, {7, 1, 8},  {3, 9, 4},  {3, 4, 2},   {3, 2, 6}, {3, 6, 8},
                                {3, 8, 9},   {4, 9, 5},  {2, 4, 11}, {6, 2, 10}, {8, 6, 7},   {9, 8, 1}};
  size_t nv = 12, nf = 20;
  for (int l = 0; l < levels; l++) nv = nv + (nf * 3) / 2, nf *= 4;
  test_mesh m = {calloc(3 * nv, sizeof(double)), 12, calloc(3 * nf, sizeof(int32_t)), 20};
  for (int v = 0; v < 12; v++) {
    const double len = sqrt(base[v][0] * base[v][0] + base[v][1] * base[v][1] + base[v][2] * base[v][2]);
    for (int c = 0; c < 3; c++) m.p[3 * v + c] = base[v][c] / len;
  }
  memcpy(m.t, faces, sizeof faces);
  int32_t *ea = calloc(3 * nf, sizeof *ea), *eb = calloc(3 * nf, sizeof *eb), *ev = calloc(3 * nf, sizeof *ev);
  int32_t *next = calloc(3 * nf, sizeof *next);
  for (int l = 0; l < levels; l++) {
    size_t edges = 0, out = 0;
    for (size_t f = 0; f < m.nt; f++) {
      const int32_t a = m.t[3 * f], b = m.t[3 * f + 1], c = m.t[3 * f + 2];
      const int32_t ab = midpoint(&m, ea, eb, ev, &edges, a, b), bc = midpoint(&m, ea, eb, ev, &edges, b, c),
                    ca = midpoint(&m, ea, eb, ev, &edges, c, a);
      const int32_t tris[4][3] = {{a, ab, ca}, {b, bc, ab}, {c, ca, bc}, {ab, bc, ca}};
      memcpy(next + 3 * out, tris, sizeof tris);
      out += 4;
    }
    memcpy(m.t, next, out * 3 * sizeof *next);
    m.nt = out;
  }
  for (size_t v = 0; v < m.n; v++)
    for (int c = 0; c < 3; c++) m.p[3 * v + c] += jitter * urand();
  free(ea);
  free(eb);
  free(ev);
  free(next);
  return m;
}

/* (nx+1) x (ny+1) grid over [0,1]^2 with height z = amp * sin(3x) cos(2y) (amp 0: flat). */
static test_mesh grid(size_t nx, size_t ny, double amp, double jitter) {
  test_mesh m = {calloc(3 * (nx + 1) * (ny + 1), sizeof(double)), (nx + 1) * (ny + 1),
                 calloc(6 * nx * ny, sizeof(int32_t)), 2 * nx * ny};
  for (size_t j = 0; j <= ny; j++)
    for (size_t i = 0; i <= nx; i++) {
      double *q = m.p + 3 * (j * (nx + 1) + i);
      q[0] = (double)i / (double)nx + jitter * urand();
      q[1] = (double)j / (double)ny + jitter * urand();
      q[2] = amp * sin(3.0 * q[0]) * cos(2.0 * q[1]);
    }
  size_t f = 0;
  for (size_t j = 0; j < ny; j++)
    for (size_t i = 0; i < nx; i++) {
      const int32_t a = (int32_t)(j * (nx + 1) + i), b = a + 1, c = a + (int32_t)nx + 1, d = c + 1;
      const int32_t tris[2][3] = {{a, b, d}, {a, d, c}};
      memcpy(m.t + 3 * f, tris, sizeof tris);
      f += 2;
    }
  return m;
}

/* test_data.h's reader, into this file's mesh struct. */
static int read_obj(const char *path, test_mesh *m) {
  test_obj o;
  if (test_obj_read(path, &o) != 0) return -1;
  memset(m, 0, sizeof *m);
  m->p = o.v;
  m->n = o.nv;
  m->t = o.f;
  m->nt = o.nf;
  return 0;
}


static double mean_edge(const test_mesh *m) {
  double s = 0.0;
  for (size_t f = 0; f < m->nt; f++)
    for (int c = 0; c < 3; c++) s += sat_v3_dist(m->p + 3 * (size_t)m->t[3 * f + c], m->p + 3 * (size_t)m->t[3 * f + (c + 1) % 3]);
  return m->nt ? s / (3.0 * (double)m->nt) : 0.0;
}

static double diag_of(const double *p, size_t n) { return sat_bbox_diagonal(p, n); }

static double max_diff(const double *a, const double *b, size_t count) {
  double d = 0.0;
  for (size_t k = 0; k < count; k++) d = fmax(d, fabs(a[k] - b[k]));
  return d;
}

/* ------------------------------------------------------------------------------------------------
 * Smoother set-up helpers
 * --------------------------------------------------------------------------------------------- */

typedef struct weights {
  double *s, *r, *l, *d;
} weights;

static weights weights_make(size_t n, double ws, double wr, double wl, double wd) {
  weights w = {malloc(n * sizeof(double)), malloc(n * sizeof(double)), malloc(n * sizeof(double)),
               malloc(n * sizeof(double))};
  for (size_t v = 0; v < n; v++) w.s[v] = ws, w.r[v] = wr, w.l[v] = wl, w.d[v] = wd;
  return w;
}

static void weights_free(weights *w) {
  free(w->s);
  free(w->r);
  free(w->l);
  free(w->d);
}

static sat_smooth_input input_make(const sat_mesh *mesh, const weights *w, double radius, sat_solver solver) {
  sat_smooth_input in;
  memset(&in, 0, sizeof in);
  in.rest = mesh;
  in.w_smooth = w->s;
  in.w_rigid = w->r;
  in.w_length = w->l;
  in.w_data = w->d;
  in.radius = radius;
  in.weighting = SAT_WEIGHTING_LITERAL;
  in.solver = solver;
  in.threads = 1;
  return in;
}

/* Y for V^new with a fresh smoother; returns the status. */
static sat_status smooth_once(const sat_smooth_input *in, const double *vnew, double *y, sat_error *err) {
  sat_smoother *sm = NULL;
  sat_status st = sat_smoother_create(in, &sm, err);
  if (st == SAT_OK) st = sat_smoother_solve(sm, vnew, y, err);
  sat_smoother_free(sm);
  return st;
}

static void rotation(const double axis_in[3], double angle, double r[9]) {
  const double len = sat_v3_length(axis_in);
  const double a[3] = {axis_in[0] / len, axis_in[1] / len, axis_in[2] / len};
  const double c = cos(angle), s = sin(angle), t = 1.0 - c;
  const double m[9] = {t * a[0] * a[0] + c,        t * a[0] * a[1] - s * a[2], t * a[0] * a[2] + s * a[1],
                       t * a[0] * a[1] + s * a[2], t * a[1] * a[1] + c,        t * a[1] * a[2] - s * a[0],
                       t * a[0] * a[2] - s * a[1], t * a[1] * a[2] + s * a[0], t * a[2] * a[2] + c};
  memcpy(r, m, sizeof m);
}

static void apply_affine(const double *p, size_t n, const double r[9], const double t[3], double *out) {
  for (size_t v = 0; v < n; v++) {
    const double *x = p + 3 * v;
    double q[3];
    for (int c = 0; c < 3; c++) q[c] = r[3 * c] * x[0] + r[3 * c + 1] * x[1] + r[3 * c + 2] * x[2] + t[c];
    memcpy(out + 3 * v, q, sizeof q);
  }
}

/* ------------------------------------------------------------------------------------------------
 * Reference: neighbourhoods, tetrahedra and the four energies written out from SPEC §5.1–5.2
 * --------------------------------------------------------------------------------------------- */

typedef struct ref_nbr {
  size_t *ptr;
  int32_t *a;
} ref_nbr;

static const double *g_sort_p;
static const double *g_sort_q;
static int cmp_by_distance(const void *pa, const void *pb) {
  const int32_t a = *(const int32_t *)pa, b = *(const int32_t *)pb;
  const double *p = g_sort_p, *q = g_sort_q;
  double da = 0.0, db = 0.0;
  {
    const double dx = p[3 * a] - q[0], dy = p[3 * a + 1] - q[1], dz = p[3 * a + 2] - q[2];
    da = dx * dx + dy * dy + dz * dz;
  }
  {
    const double dx = p[3 * b] - q[0], dy = p[3 * b + 1] - q[1], dz = p[3 * b + 2] - q[2];
    db = dx * dx + dy * dy + dz * dz;
  }
  if (da != db) return da < db ? -1 : 1;
  return (a > b) - (a < b);
}

static double dist2(const double *p, size_t a, size_t b) {
  const double dx = p[3 * a] - p[3 * b], dy = p[3 * a + 1] - p[3 * b + 1], dz = p[3 * a + 2] - p[3 * b + 2];
  return dx * dx + dy * dy + dz * dz;
}

static ref_nbr ref_neighbourhoods(const test_mesh *m, int cloud, double radius) {
  const size_t n = m->n;
  ref_nbr r = {calloc(n + 1, sizeof(size_t)), malloc(n * 64 * sizeof(int32_t))};
  int32_t *all = malloc(n * sizeof *all), *ring = malloc(64 * sizeof *ring);
  size_t out = 0;
  for (size_t j = 0; j < n; j++) {
    r.ptr[j] = out;
    size_t cnt = 0;
    for (size_t v = 0; v < n; v++)
      if (v != j && dist2(m->p, v, j) < radius * radius) all[cnt++] = (int32_t)v;
    g_sort_p = m->p;
    g_sort_q = m->p + 3 * j;
    qsort(all, cnt, sizeof *all, cmp_by_distance);
    size_t nr = 0;
    if (!cloud) {
      for (size_t f = 0; f < m->nt; f++)
        for (int c = 0; c < 3; c++)
          if ((size_t)m->t[3 * f + c] == j)
            for (int o = 1; o <= 2; o++) {
              const int32_t v = m->t[3 * f + (c + o) % 3];
              int dup = 0;
              for (size_t i = 0; i < nr; i++) dup |= ring[i] == v;
              if (!dup) ring[nr++] = v;
            }
      for (size_t i = 1; i < nr; i++) /* ascending index */
        for (size_t k = i; k > 0 && ring[k - 1] > ring[k]; k--) {
          const int32_t t = ring[k];
          ring[k] = ring[k - 1];
          ring[k - 1] = t;
        }
    }
    for (size_t i = 0; i < cnt; i++) r.a[out++] = all[i];
    for (size_t i = 0; i < nr; i++) {
      int present = 0;
      for (size_t k = 0; k < cnt; k++) present |= all[k] == ring[i];
      if (!present) r.a[out++] = ring[i];
    }
    if (out - r.ptr[j] < 3) {
      out = r.ptr[j];
      size_t c2 = 0;
      for (size_t v = 0; v < n; v++)
        if (v != j) all[c2++] = (int32_t)v;
      qsort(all, c2, sizeof *all, cmp_by_distance);
      for (size_t i = 0; i < c2 && i < 6; i++) r.a[out++] = all[i];
    }
  }
  r.ptr[n] = out;
  free(all);
  free(ring);
  return r;
}

static void ref_free(ref_nbr *r) {
  free(r->ptr);
  free(r->a);
}

/* E and whether the tetrahedron (j,k) is valid; C = E^-1 on success. */
static int ref_tetra(const double *x, const ref_nbr *nb, size_t j, size_t k, double c[9]) {
  const size_t m = nb->ptr[j + 1] - nb->ptr[j];
  const int32_t *a = nb->a + nb->ptr[j];
  const size_t idx[3] = {(size_t)a[(k + m - 1) % m], (size_t)a[k], (size_t)a[(k + 1) % m]};
  double e[9], len = 1.0;
  for (int col = 0; col < 3; col++) {
    double d[3];
    sat_v3_sub(d, x + 3 * idx[col], x + 3 * j);
    len *= sat_v3_length(d);
    for (int row = 0; row < 3; row++) e[3 * row + col] = d[row];
  }
  const double nu = fabs(sat_m3_det(e)) / len;
  return nu >= 1e-2 && sat_m3_inverse(e, c) == 0;
}

static void ref_map(const double *y, const ref_nbr *nb, size_t j, size_t k, const double c[9], double out[9]) {
  const size_t m = nb->ptr[j + 1] - nb->ptr[j];
  const int32_t *a = nb->a + nb->ptr[j];
  const size_t idx[3] = {(size_t)a[(k + m - 1) % m], (size_t)a[k], (size_t)a[(k + 1) % m]};
  double d[9];
  for (int col = 0; col < 3; col++)
    for (int row = 0; row < 3; row++) d[3 * row + col] = y[3 * idx[col] + row] - y[3 * j + row];
  sat_m3_mul(d, c, out);
}

/* E_s + E_r + E_l + E_d (literal weights, E_l unrotated) by their definitions. */
/* Qbar_j of el_rotated: polar factor of the sum of the valid M_jk(V^new); without a valid
 * tetrahedron, of the least-squares affine fit over a_j, or of the cross covariance when a_j is
 * (nearly) flat (det(cov) <= 1e-4 (trace/3)^3). r_kind: 0 sum, 1 affine fit, 2 cross covariance. */
static void ref_qbar(const double *x, const ref_nbr *nb, size_t j, const double *vnew, int force, double q[9],
                     int *r_kind) {
  const size_t m = nb->ptr[j + 1] - nb->ptr[j];
  const int32_t *a = nb->a + nb->ptr[j];
  double sum[9] = {0};
  int any = 0;
  for (size_t k = 0; m >= 3 && k < m; k++) {
    double c[9], mk[9];
    if (!ref_tetra(x, nb, j, k, c)) continue;
    ref_map(vnew, nb, j, k, c, mk);
    for (int i = 0; i < 9; i++) sum[i] += mk[i];
    any = 1;
  }
  *r_kind = 0;
  if (!any) {
    double cross[9] = {0}, cov[9] = {0}, inv[9];
    for (size_t k = 0; k < m; k++)
      for (int r = 0; r < 3; r++)
        for (int c = 0; c < 3; c++) {
          const double er = x[3 * (size_t)a[k] + r] - x[3 * j + r], ec = x[3 * (size_t)a[k] + c] - x[3 * j + c];
          const double fr = vnew[3 * (size_t)a[k] + r] - vnew[3 * j + r];
          cross[3 * r + c] += fr * ec;
          cov[3 * r + c] += er * ec;
        }
    const double tr = (cov[0] + cov[4] + cov[8]) / 3.0;
    if (sat_m3_det(cov) > 1e-4 * tr * tr * tr && sat_m3_inverse(cov, inv) == 0) {
      sat_m3_mul(cross, inv, sum);
      *r_kind = 1;
    } else {
      memcpy(sum, cross, sizeof sum);
      *r_kind = 2;
    }
  }
  sat_polar(sum, force, q, NULL);
}

static int g_ref_kinds[3];

static double ref_energy_n(const double *x, size_t nv, const ref_nbr *nb, const weights *w, const double *vnew,
                           const double *y, int el_rotated, int force) {
  double e = 0.0;
  for (size_t j = 0; j < nv; j++) {
    const size_t m = nb->ptr[j + 1] - nb->ptr[j];
    const int32_t *a = nb->a + nb->ptr[j];
    double qbar[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
    int kind = 0;
    if (el_rotated) ref_qbar(x, nb, j, vnew, force, qbar, &kind);
    g_ref_kinds[kind]++;
    for (int c = 0; c < 3; c++) e += w->d[j] * w->d[j] * (y[3 * j + c] - vnew[3 * j + c]) * (y[3 * j + c] - vnew[3 * j + c]);
    for (size_t k = 0; k < m; k++) {
      double rest[3];
      sat_v3_sub(rest, x + 3 * j, x + 3 * (size_t)a[k]);
      for (int c = 0; c < 3; c++) {
        const double rotated = qbar[3 * c] * rest[0] + qbar[3 * c + 1] * rest[1] + qbar[3 * c + 2] * rest[2];
        const double d = (y[3 * j + c] - y[3 * (size_t)a[k] + c]) - rotated;
        e += w->l[j] * w->l[j] * d * d;
      }
    }
    if (m < 3) continue;
    for (size_t k = 0; k < m; k++) {
      double ck[9], ck1[9], mk[9], mk1[9], mv[9], q[9];
      const int vk = ref_tetra(x, nb, j, k, ck), vk1 = ref_tetra(x, nb, j, (k + 1) % m, ck1);
      if (!vk) continue;
      ref_map(y, nb, j, k, ck, mk);
      ref_map(vnew, nb, j, k, ck, mv);
      sat_polar(mv, force, q, NULL);
      for (int i = 0; i < 9; i++) e += w->r[j] * w->r[j] * (mk[i] - q[i]) * (mk[i] - q[i]);
      if (!vk1) continue;
      ref_map(y, nb, j, (k + 1) % m, ck1, mk1);
      for (int i = 0; i < 9; i++) e += w->s[j] * w->s[j] * (mk[i] - mk1[i]) * (mk[i] - mk1[i]);
    }
  }
  return e;
}

/* y = N x, x and y column-major n x 3 */
static void csc_mul3(const sat_csc *N, const double *x, double *y) {
  const size_t n = N->n;
  memset(y, 0, 3 * n * sizeof *y);
  for (size_t c = 0; c < 3; c++)
    for (size_t j = 0; j < n; j++)
      for (int32_t k = N->colptr[j]; k < N->colptr[j + 1]; k++) y[c * n + (size_t)N->row[k]] += N->val[k] * x[c * n + j];
}

static int csc_has(const sat_csc *N, size_t i, size_t j) {
  for (int32_t k = N->colptr[j]; k < N->colptr[j + 1]; k++)
    if ((size_t)N->row[k] == i) return 1;
  return 0;
}

/* ------------------------------------------------------------------------------------------------
 * Tests
 * --------------------------------------------------------------------------------------------- */

/* The neighbourhood sets through N's pattern (only E_l and E_d on: N_jv != 0 iff v in a_j or j in
 * a_v) and their order through the number of invalid tetrahedra. */
static void check_neighbourhoods(const test_mesh *m, int cloud, double radius, const char *what) {
  const size_t n = m->n;
  sat_mesh sm_mesh = as_sat(m, cloud);
  ref_nbr nb = ref_neighbourhoods(m, cloud, radius);
  weights w = weights_make(n, 0.0, 0.0, 1.0, 1.0);
  sat_smooth_input in = input_make(&sm_mesh, &w, radius, SAT_SOLVER_CHOLMOD);
  sat_smoother *sm = NULL;
  sat_error err;
  CHECK(sat_smoother_create(&in, &sm, &err) == SAT_OK);
  if (!sm) {
    printf("%s: %s\n", what, err.message);
    goto done;
  }
  sat_csc N;
  double *rhs = malloc(3 * n * sizeof *rhs);
  CHECK(sat_smoother_assemble(sm, m->p, &N, rhs, &err) == SAT_OK);
  uint8_t *expect = calloc(n * n, 1);
  for (size_t j = 0; j < n; j++) {
    expect[j * n + j] = 1;
    for (size_t e = nb.ptr[j]; e < nb.ptr[j + 1]; e++) {
      const size_t v = (size_t)nb.a[e];
      expect[j * n + v] = expect[v * n + j] = 1;
    }
  }
  size_t mismatches = 0, expected_nnz = 0;
  for (size_t i = 0; i < n; i++)
    for (size_t j = 0; j < n; j++) {
      expected_nnz += expect[i * n + j];
      mismatches += (size_t)(csc_has(&N, i, j) != expect[i * n + j]);
    }
  CHECK(mismatches == 0);
  CHECK((size_t)N.colptr[n] == expected_nnz);
  CHECK(sat_smoother_matrix_nonzeros(sm) == expected_nnz);
  /* order: the invalid count depends on which neighbours are consecutive */
  size_t invalid = 0, total = 0;
  for (size_t j = 0; j < n; j++) {
    const size_t mj = nb.ptr[j + 1] - nb.ptr[j];
    if (mj < 3) continue;
    for (size_t k = 0; k < mj; k++) {
      double c[9];
      total++;
      invalid += (size_t)!ref_tetra(m->p, &nb, j, k, c);
    }
  }
  CHECK(sat_smoother_invalid_tetrahedra(sm) == invalid);
  printf("%s: %zu vertices, %zu neighbours, %zu tetrahedra, %zu invalid, nnz(N) = %zu\n", what, n, nb.ptr[n], total,
         invalid, expected_nnz);
  free(expect);
  free(rhs);
  sat_csc_free(&N);
done:
  sat_smoother_free(sm);
  weights_free(&w);
  ref_free(&nb);
}

static void test_neighbourhoods(void) {
  test_mesh s = icosphere(2, 2e-3);
  const double h = mean_edge(&s);
  check_neighbourhoods(&s, 0, 1.7 * h, "icosphere mesh, l = 1.7h");
  check_neighbourhoods(&s, 0, 0.5 * h, "icosphere mesh, l = 0.5h (1-rings only)");
  check_neighbourhoods(&s, 1, 2.1 * h, "icosphere cloud, l = 2.1h");
  check_neighbourhoods(&s, 1, 0.5 * h, "icosphere cloud, l = 0.5h (6 nearest)");
  /* plus a lone triangle far away: its corners have 2 ring neighbours and nothing within l, so
   * they take the 6 nearest (the other two corners and 4 sphere vertices) */
  test_mesh t = {malloc(3 * (s.n + 3) * sizeof(double)), s.n + 3, malloc(3 * (s.nt + 1) * sizeof(int32_t)), s.nt + 1};
  memcpy(t.p, s.p, 3 * s.n * sizeof(double));
  const double tri[9] = {3.0, 0.1, 0.0, 3.2, 0.0, 0.05, 3.05, 0.25, 0.1};
  memcpy(t.p + 3 * s.n, tri, sizeof tri);
  memcpy(t.t, s.t, 3 * s.nt * sizeof(int32_t));
  for (int c = 0; c < 3; c++) t.t[3 * s.nt + c] = (int32_t)s.n + c;
  check_neighbourhoods(&t, 0, 1.7 * h, "icosphere + lone triangle, l = 1.7h");
  mesh_free(&t);
  mesh_free(&s);
  test_mesh g = grid(9, 7, 0.3, 0.01);
  check_neighbourhoods(&g, 0, 2.0 * mean_edge(&g), "bumpy grid mesh, l = 2h");
  mesh_free(&g);
}

/* The assembled N and rhs are those of the energies: zero gradient at the solution Y and
 * E(Y + d) - E(Y) = sum_c d_c^T N d_c. */
static void check_energy_minimum(const test_mesh *mesh_in, int cloud, double radius, int el_rotated, int force,
                                 const char *what) {
  const test_mesh s = *mesh_in;
  const size_t n = s.n;
  sat_mesh mesh = as_sat(&s, cloud);
  ref_nbr nb = ref_neighbourhoods(&s, cloud, radius);
  memset(g_ref_kinds, 0, sizeof g_ref_kinds);
  weights w = weights_make(n, 0.0, 0.0, 0.0, 0.0);
  for (size_t v = 0; v < n; v++) {
    w.s[v] = 0.05 + 0.05 * fabs(urand());
    w.r[v] = 0.1 + 0.1 * fabs(urand());
    w.l[v] = 0.5 + 0.5 * fabs(urand());
    w.d[v] = 0.2 + 0.2 * fabs(urand());
  }
  double *vnew = malloc(3 * n * sizeof *vnew), *y = malloc(3 * n * sizeof *y), *yp = malloc(3 * n * sizeof *yp);
  double *d = malloc(3 * n * sizeof *d), *dc = malloc(3 * n * sizeof *dc), *nd = malloc(3 * n * sizeof *nd);
  for (size_t v = 0; v < n; v++) /* a bent, noisy deformation */
    for (int c = 0; c < 3; c++) vnew[3 * v + c] = s.p[3 * v + c] * (1.0 + 0.3 * s.p[3 * v]) + 0.02 * urand();
  if (force) /* fold a few neighbourhoods inside out so that some M(V^new) are reflections */
    for (size_t v = 0; v < n; v += 7) vnew[3 * v] = -0.5 * vnew[3 * v];
  sat_smooth_input in = input_make(&mesh, &w, radius, SAT_SOLVER_CHOLMOD);
  in.el_rotated = el_rotated;
  in.force_rotation = force;
  sat_error err;
  CHECK(smooth_once(&in, vnew, y, &err) == SAT_OK);
  sat_smoother *sm = NULL;
  CHECK(sat_smoother_create(&in, &sm, &err) == SAT_OK);
  sat_csc N;
  double *rhs = malloc(3 * n * sizeof *rhs);
  CHECK(sat_smoother_assemble(sm, vnew, &N, rhs, &err) == SAT_OK);
  const double e0 = ref_energy_n(s.p, n, &nb, &w, vnew, y, el_rotated, force);
  double worst = 0.0;
  for (int trial = 0; trial < 5; trial++) {
    for (size_t k = 0; k < 3 * n; k++) d[k] = 1e-3 * urand();
    for (size_t k = 0; k < 3 * n; k++) yp[k] = y[k] + d[k];
    for (size_t v = 0; v < n; v++)
      for (int c = 0; c < 3; c++) dc[c * n + v] = d[3 * v + c];
    csc_mul3(&N, dc, nd);
    double quad = 0.0;
    for (size_t k = 0; k < 3 * n; k++) quad += dc[k] * nd[k];
    const double e1 = ref_energy_n(s.p, n, &nb, &w, vnew, yp, el_rotated, force);
    CHECK(e1 > e0);
    worst = fmax(worst, fabs((e1 - e0) - quad) / quad);
  }
  CHECK(worst <= 1e-6);
  printf("energy, %s (el_rotated %d, force_rotation %d): E(Y) = %.6g, |dE - d^T N d| / d^T N d <= %.2g\n", what,
         el_rotated, force, e0, worst);
  free(rhs);
  sat_csc_free(&N);
  sat_smoother_free(sm);
  free(vnew);
  free(y);
  free(yp);
  free(d);
  free(dc);
  free(nd);
  weights_free(&w);
  ref_free(&nb);
}

static void test_energy_minimum(void) {
  test_mesh s = icosphere(1, 2e-3);
  const double h = mean_edge(&s);
  check_energy_minimum(&s, 0, 1.6 * h, 0, 0, "icosphere");
  check_energy_minimum(&s, 0, 1.6 * h, 1, 0, "icosphere");
  check_energy_minimum(&s, 0, 1.6 * h, 1, 1, "icosphere");
  mesh_free(&s);
  /* a star: every tetrahedron of the centre is degenerate (its neighbours lie on the three axes,
   * consecutive ones on one axis), but its neighbourhood is not flat: Qbar from the affine fit */
  const double star[7][3] = {{0, 0, 0},    {1.0, 0, 0},  {-1.01, 0, 0}, {0, 1.02, 0},
                             {0, -1.03, 0}, {0, 0, 1.04}, {0, 0, -1.05}};
  test_mesh st = {malloc(sizeof star), 7, NULL, 0};
  memcpy(st.p, star, sizeof star);
  check_energy_minimum(&st, 1, 3.0, 1, 0, "star cloud");
  CHECK(g_ref_kinds[1] > 0);
  test_mesh flat = grid(6, 6, 0.0, 0.0); /* everything flat: the cross-covariance fallback */
  check_energy_minimum(&flat, 0, 2.0 * mean_edge(&flat), 1, 0, "flat grid");
  CHECK(g_ref_kinds[2] > 0);
  mesh_free(&flat);
  mesh_free(&st);
}

/* SPEC §10 items 8, 9, 11 on one mesh with one solver and weighting. */
static void check_invariants(const test_mesh *m, int cloud, double radius, sat_solver solver, sat_weighting weighting,
                             int el_rotated, int force_rotation, const char *what) {
  const size_t n = m->n;
  sat_mesh mesh = as_sat(m, cloud);
  const double diag = diag_of(m->p, n);
  weights w = weights_make(n, 0.0, 0.0, 0.0, 0.0);
  for (size_t v = 0; v < n; v++) { /* all energies on, comparable magnitudes, varying per vertex */
    w.s[v] = 0.02 * (1.0 + 0.5 * urand());
    w.r[v] = 0.05 * (1.0 + 0.5 * urand());
    w.l[v] = 0.5 * (1.0 + 0.5 * urand());
    w.d[v] = 0.3 * (1.0 + 0.5 * urand());
  }
  sat_smooth_input in = input_make(&mesh, &w, radius, solver);
  in.weighting = weighting;
  in.el_rotated = el_rotated;
  in.force_rotation = force_rotation;
  in.threads = 2;
  double *v1 = malloc(3 * n * sizeof *v1), *v2 = malloc(3 * n * sizeof *v2), *y = malloc(3 * n * sizeof *y);
  double *y2 = malloc(3 * n * sizeof *y2), *rhs = malloc(3 * n * sizeof *rhs), *yc = malloc(3 * n * sizeof *yc);
  double *nyc = malloc(3 * n * sizeof *nyc), *fresh = malloc(3 * n * sizeof *fresh);
  sat_error err;
  sat_smoother *sm = NULL;
  CHECK(sat_smoother_create(&in, &sm, &err) == SAT_OK);
  if (!sm) {
    printf("%s: create failed: %s\n", what, err.message);
    goto done;
  }
  /* static: V^new = X gives X */
  CHECK(sat_smoother_solve(sm, m->p, y, &err) == SAT_OK);
  CHECK(max_diff(y, m->p, 3 * n) <= 1e-10 * diag);
  /* translation covariance: V^new = X + t gives X + t */
  const double t[3] = {0.3 * diag, -0.7 * diag, 0.11 * diag};
  static const double id[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  apply_affine(m->p, n, id, t, v1);
  CHECK(sat_smoother_solve(sm, v1, y, &err) == SAT_OK);
  CHECK(max_diff(y, v1, 3 * n) <= 1e-10 * diag);
  /* two frames: N bit-identical, fresh factorization agrees, residual small */
  for (size_t k = 0; k < 3 * n; k++) v1[k] = m->p[k] * (1.0 + 0.2 * m->p[k - k % 3]) + 0.01 * diag * urand();
  for (size_t k = 0; k < 3 * n; k++) v2[k] = m->p[k] + 0.05 * diag * urand();
  sat_csc n1, n2;
  CHECK(sat_smoother_assemble(sm, v1, &n1, rhs, &err) == SAT_OK);
  CHECK(sat_smoother_assemble(sm, v2, &n2, rhs, &err) == SAT_OK);
  CHECK(n1.n == n2.n && n1.colptr[n] == n2.colptr[n]);
  CHECK(memcmp(n1.colptr, n2.colptr, (n + 1) * sizeof *n1.colptr) == 0);
  CHECK(memcmp(n1.row, n2.row, (size_t)n1.colptr[n] * sizeof *n1.row) == 0);
  CHECK(memcmp(n1.val, n2.val, (size_t)n1.colptr[n] * sizeof *n1.val) == 0);
  CHECK(sat_smoother_matrix_nonzeros(sm) == (size_t)n1.colptr[n]);
  CHECK(sat_smoother_solve(sm, v1, y, &err) == SAT_OK);  /* reused factor, frame 1 */
  CHECK(sat_smoother_solve(sm, v2, y2, &err) == SAT_OK); /* reused factor, frame 2 */
  for (sat_solver other = SAT_SOLVER_UMFPACK; other <= SAT_SOLVER_CHOLMOD; other++) {
    sat_factor *f = NULL;
    CHECK(sat_factor_create(&n2, other, &f, &err) == SAT_OK);
    CHECK(f && sat_factor_solve(f, rhs, fresh, 3, &err) == SAT_OK);
    double worst = 0.0, scale = 0.0;
    for (size_t v = 0; v < n; v++)
      for (int c = 0; c < 3; c++) {
        worst = fmax(worst, fabs(fresh[c * n + v] - y2[3 * v + c]));
        scale = fmax(scale, fabs(y2[3 * v + c]));
      }
    /* same solver: SPEC §10 item 11 (1e-12); the other solver: agreement to 1e-10 */
    const double tol = other == solver ? 1e-12 : 1e-10;
    CHECK(worst <= tol * scale);
    if (!(worst <= tol * scale)) printf("%s: fresh %d vs reused: %.3g (scale %.3g)\n", what, (int)other, worst, scale);
    sat_factor_free(f);
  }
  /* normal-equation residual of the reused-factor solution, per coordinate */
  for (size_t v = 0; v < n; v++)
    for (int c = 0; c < 3; c++) yc[c * n + v] = y2[3 * v + c];
  csc_mul3(&n2, yc, nyc);
  for (int c = 0; c < 3; c++) {
    double r2 = 0.0, b2 = 0.0;
    for (size_t v = 0; v < n; v++) {
      r2 += (nyc[c * n + v] - rhs[c * n + v]) * (nyc[c * n + v] - rhs[c * n + v]);
      b2 += rhs[c * n + v] * rhs[c * n + v];
    }
    CHECK(sqrt(r2) <= 1e-10 * sqrt(b2));
  }
  /* the smoothing does something here (all energies on) */
  CHECK(max_diff(y2, v2, 3 * n) > 1e-4 * diag);
  for (size_t k = 0; k < 3 * n; k++) CHECK(isfinite(y[k]) && isfinite(y2[k]));
  sat_csc_free(&n1);
  sat_csc_free(&n2);
  /* NaN in V^new: refused, output untouched */
  memcpy(y2, y, 3 * n * sizeof *y);
  v1[3 * (n / 2) + 1] = NAN;
  CHECK(sat_smoother_solve(sm, v1, y2, &err) == SAT_ERROR_NUMERIC);
  CHECK(err.index == (long)(n / 2));
  CHECK(memcmp(y2, y, 3 * n * sizeof *y) == 0);
  printf("%s: invariants checked (%zu vertices, nnz %zu, %zu invalid tetrahedra)\n", what, n,
         sat_smoother_matrix_nonzeros(sm), sat_smoother_invalid_tetrahedra(sm));
done:
  sat_smoother_free(sm);
  free(v1);
  free(v2);
  free(y);
  free(y2);
  free(rhs);
  free(yc);
  free(nyc);
  free(fresh);
  weights_free(&w);
}

static void test_invariants(void) {
  test_mesh s = icosphere(3, 0.0);
  const double h = mean_edge(&s);
  const sat_weighting lit = SAT_WEIGHTING_LITERAL, nrm = SAT_WEIGHTING_NORMALIZED;
  check_invariants(&s, 0, 2.0 * h, SAT_SOLVER_CHOLMOD, lit, 0, 0, "icosphere/CHOLMOD/literal");
  check_invariants(&s, 0, 2.0 * h, SAT_SOLVER_UMFPACK, lit, 0, 0, "icosphere/UMFPACK/literal");
  check_invariants(&s, 0, 2.0 * h, SAT_SOLVER_CHOLMOD, nrm, 0, 0, "icosphere/CHOLMOD/normalized");
  check_invariants(&s, 0, 2.0 * h, SAT_SOLVER_CHOLMOD, nrm, 1, 0, "icosphere/CHOLMOD/normalized/el_rotated");
  check_invariants(&s, 0, 2.0 * h, SAT_SOLVER_UMFPACK, lit, 1, 1, "icosphere/UMFPACK/el_rotated/force_rotation");
  check_invariants(&s, 1, 2.0 * h, SAT_SOLVER_CHOLMOD, lit, 0, 0, "icosphere point cloud/CHOLMOD");
  check_invariants(&s, 1, 0.3 * h, SAT_SOLVER_UMFPACK, lit, 1, 0, "sparse point cloud (6-NN)/UMFPACK/el_rotated");
  mesh_free(&s);
  test_mesh g = grid(20, 16, 0.25, 0.0);
  check_invariants(&g, 0, 2.0 * mean_edge(&g), SAT_SOLVER_CHOLMOD, lit, 1, 0, "bumpy grid/CHOLMOD/el_rotated");
  mesh_free(&g);
  test_mesh flat = grid(12, 12, 0.0, 0.0); /* every tetrahedron invalid: E_l and E_d only */
  check_invariants(&flat, 0, 2.0 * mean_edge(&flat), SAT_SOLVER_CHOLMOD, lit, 0, 0, "flat grid/CHOLMOD");
  /* el_rotated on a flat grid: Qbar from the coplanar (Kabsch) fallback */
  check_invariants(&flat, 0, 2.0 * mean_edge(&flat), SAT_SOLVER_CHOLMOD, lit, 1, 0, "flat grid/CHOLMOD/el_rotated");
  mesh_free(&flat);
}

static void test_data_only(void) {
  test_mesh s = icosphere(2, 0.0);
  const size_t n = s.n;
  sat_mesh mesh = as_sat(&s, 0);
  weights w = weights_make(n, 0.0, 0.0, 0.0, 0.0);
  for (size_t v = 0; v < n; v++) w.d[v] = 0.5 + fabs(urand());
  double *vnew = malloc(3 * n * sizeof *vnew), *y = malloc(3 * n * sizeof *y);
  for (size_t k = 0; k < 3 * n; k++) vnew[k] = 10.0 * urand();
  sat_error err;
  for (sat_solver solver = SAT_SOLVER_UMFPACK; solver <= SAT_SOLVER_CHOLMOD; solver++) {
    sat_smooth_input in = input_make(&mesh, &w, 2.0 * mean_edge(&s), solver);
    CHECK(smooth_once(&in, vnew, y, &err) == SAT_OK);
    CHECK(max_diff(y, vnew, 3 * n) <= 1e-14 * 10.0);
    sat_smoother *sm = NULL;
    CHECK(sat_smoother_create(&in, &sm, &err) == SAT_OK);
    CHECK(sat_smoother_matrix_nonzeros(sm) == n); /* diagonal only */
    sat_smoother_free(sm);
  }
  free(vnew);
  free(y);
  weights_free(&w);
  mesh_free(&s);
}

/* Tiny inputs: 1 to 6 points (fewer than 3 neighbours exist, no tetrahedra at first), and a single
 * triangle; the static case still returns X exactly, and a translation is reproduced. */
static void test_tiny(void) {
  double p[6 * 3], v[6 * 3], y[6 * 3];
  for (int k = 0; k < 18; k++) p[k] = urand();
  for (size_t n = 1; n <= 6; n++) {
    weights w = weights_make(n, 0.3, 0.3, 0.5, 0.2);
    test_mesh m = {p, n, NULL, 0};
    sat_mesh mesh = as_sat(&m, 1);
    sat_smooth_input in = input_make(&mesh, &w, 0.1, SAT_SOLVER_CHOLMOD);
    in.el_rotated = 1;
    in.threads = 4;
    sat_error err;
    CHECK(smooth_once(&in, p, y, &err) == SAT_OK);
    CHECK(max_diff(y, p, 3 * n) <= 1e-12);
    for (size_t k = 0; k < 3 * n; k++) v[k] = p[k] + (k % 3 == 1 ? 0.5 : 0.0);
    CHECK(smooth_once(&in, v, y, &err) == SAT_OK);
    CHECK(max_diff(y, v, 3 * n) <= 1e-12);
    weights_free(&w);
  }
  const int32_t tri[3] = {0, 1, 2};
  test_mesh t = {p, 3, (int32_t *)tri, 1};
  sat_mesh mesh = as_sat(&t, 0);
  weights w = weights_make(3, 0.3, 0.3, 0.5, 0.2);
  sat_smooth_input in = input_make(&mesh, &w, 10.0, SAT_SOLVER_UMFPACK);
  sat_error err;
  CHECK(smooth_once(&in, p, y, &err) == SAT_OK);
  CHECK(max_diff(y, p, 9) <= 1e-12);
  weights_free(&w);
}

/* Fault injection: fail the k-th allocation (the core's and SuiteSparse's, which go through the
 * same hook) for every k of a create + solve; each run must fail cleanly with an error status and
 * leave nothing allocated (checked by counting live blocks, and by the sanitizer build). */
static atomic_long g_alloc_count, g_live;
static long g_fail_at = -1;

static void *fi_malloc(void *user, size_t size) {
  (void)user;
  if (atomic_fetch_add(&g_alloc_count, 1) == g_fail_at) return NULL;
  size_t *p = malloc(size + 16);
  if (!p) return NULL;
  atomic_fetch_add(&g_live, 1);
  *p = size;
  return (char *)p + 16;
}

static void *fi_realloc(void *user, void *ptr, size_t size) {
  (void)user;
  if (!ptr) return fi_malloc(user, size);
  if (atomic_fetch_add(&g_alloc_count, 1) == g_fail_at) return NULL;
  char *p = realloc((char *)ptr - 16, size + 16);
  if (!p) return NULL;
  *(size_t *)p = size;
  return p + 16;
}

static void fi_free(void *user, void *ptr) {
  (void)user;
  if (!ptr) return;
  atomic_fetch_sub(&g_live, 1);
  free((char *)ptr - 16);
}

static void test_fault_injection(void) {
  test_mesh s = icosphere(1, 0.0);
  const size_t n = s.n;
  sat_mesh mesh = as_sat(&s, 0);
  weights w = weights_make(n, 0.05, 0.05, 0.5, 0.3);
  double *y = malloc(3 * n * sizeof *y);
  const sat_allocator fi = {fi_malloc, fi_realloc, fi_free, NULL};
  sat_error err;
  for (int solver = SAT_SOLVER_UMFPACK; solver <= SAT_SOLVER_CHOLMOD; solver++) {
    sat_smooth_input in = input_make(&mesh, &w, 2.0 * mean_edge(&s), (sat_solver)solver);
    in.el_rotated = 1;
    in.threads = 2;
    long total = -1, failures = 0, leaks = 0;
    for (long k = 0; total < 0 || k <= total; k++) {
      sat_set_allocator(&fi);
      atomic_store(&g_alloc_count, 0);
      atomic_store(&g_live, 0);
      g_fail_at = total < 0 ? -1 : k;
      sat_smoother *sm = NULL;
      sat_status st = sat_smoother_create(&in, &sm, &err);
      if (st == SAT_OK) st = sat_smoother_solve(sm, s.p, y, &err);
      if (st == SAT_OK) st = sat_smoother_solve(sm, s.p, y, &err);
      const long used = atomic_load(&g_alloc_count);
      sat_smoother_free(sm);
      leaks += atomic_load(&g_live) != 0;
      sat_set_allocator(NULL);
      if (total < 0) { /* the counting run */
        CHECK(st == SAT_OK);
        total = used;
        k = -1;
        continue;
      }
      if (st != SAT_OK) {
        failures++;
        CHECK(st == SAT_ERROR_OUT_OF_MEMORY || st == SAT_ERROR_SOLVER);
      }
    }
    CHECK(leaks == 0);
    CHECK(failures > total / 2); /* almost every allocation is needed */
    printf("fault injection (%s): %ld allocations, %ld failing runs, %ld leaks\n",
           solver == SAT_SOLVER_CHOLMOD ? "CHOLMOD" : "UMFPACK", total, failures, leaks);
  }
  free(y);
  weights_free(&w);
  mesh_free(&s);
}

static void test_singular(void) {
  test_mesh s = icosphere(2, 0.0);
  const size_t n = s.n;
  sat_mesh mesh = as_sat(&s, 0);
  weights w = weights_make(n, 0.0005, 0.0005, 0.001, 0.0);
  sat_error err;
  for (sat_solver solver = SAT_SOLVER_UMFPACK; solver <= SAT_SOLVER_CHOLMOD; solver++) {
    sat_smooth_input in = input_make(&mesh, &w, 2.0 * mean_edge(&s), solver);
    sat_smoother *sm = (sat_smoother *)&err; /* must be reset to NULL */
    sat_error_clear(&err);
    CHECK(sat_smoother_create(&in, &sm, &err) == SAT_ERROR_SOLVER);
    CHECK(sm == NULL);
    CHECK(err.status == SAT_ERROR_SOLVER && strcmp(err.stage, "smooth") == 0);
    CHECK(strstr(err.message, "w^d") != NULL && strstr(err.message, "vertex 0") != NULL);
    if (solver == SAT_SOLVER_CHOLMOD) printf("all w_d = 0: %s\n", err.message);
  }
  /* two disjoint spheres, only the first anchored: the message names the second's first vertex */
  test_mesh two = {malloc(6 * n * sizeof(double)), 2 * n, malloc(6 * s.nt * sizeof(int32_t)), 2 * s.nt};
  memcpy(two.p, s.p, 3 * n * sizeof(double));
  for (size_t k = 0; k < 3 * n; k++) two.p[3 * n + k] = s.p[k] + (k % 3 == 0 ? 5.0 : 0.0);
  memcpy(two.t, s.t, 3 * s.nt * sizeof(int32_t));
  for (size_t k = 0; k < 3 * s.nt; k++) two.t[3 * s.nt + k] = s.t[k] + (int32_t)n;
  weights w2 = weights_make(2 * n, 0.0005, 0.0005, 0.001, 500.0);
  for (size_t v = n; v < 2 * n; v++) w2.d[v] = 0.0;
  sat_mesh mesh2 = as_sat(&two, 0);
  sat_smooth_input in2 = input_make(&mesh2, &w2, 2.0 * mean_edge(&s), SAT_SOLVER_CHOLMOD);
  sat_smoother *sm = NULL;
  CHECK(sat_smoother_create(&in2, &sm, &err) == SAT_ERROR_SOLVER);
  CHECK(err.index == (long)n);
  char expect[64];
  snprintf(expect, sizeof expect, "vertex %zu", n);
  CHECK(strstr(err.message, expect) != NULL && strstr(err.message, "1 of the 2") != NULL);
  /* one anchor on the second sphere is enough (E_l and E_r couple it) and CHOLMOD accepts it */
  w2.d[n + 17] = 1.0;
  CHECK(sat_smoother_create(&in2, &sm, &err) == SAT_OK);
  sat_smoother_free(sm);
  /* a flat grid has no valid tetrahedron: only E_l couples it, and one anchor is enough */
  {
    test_mesh flat = grid(10, 10, 0.0, 0.0);
    weights wf = weights_make(flat.n, 0.5, 0.5, 1.0, 0.0);
    wf.d[flat.n - 1] = 1.0;
    sat_mesh mf = as_sat(&flat, 0);
    sat_smooth_input inf = input_make(&mf, &wf, 2.0 * mean_edge(&flat), SAT_SOLVER_CHOLMOD);
    CHECK(sat_smoother_create(&inf, &sm, &err) == SAT_OK);
    double *y = malloc(3 * flat.n * sizeof *y);
    CHECK(sm && sat_smoother_solve(sm, flat.p, y, &err) == SAT_OK);
    CHECK(max_diff(y, flat.p, 3 * flat.n) <= 1e-9);
    free(y);
    sat_smoother_free(sm);
    sm = NULL;
    wf.l[0] = wf.l[1] = 0.0; /* still connected through the neighbours' own E_l rows */
    CHECK(sat_smoother_create(&inf, &sm, &err) == SAT_OK);
    sat_smoother_free(sm);
    sm = NULL;
    for (size_t v = 0; v < flat.n; v++) wf.l[v] = 0.0; /* nothing couples: n - 1 parts unanchored */
    char parts[64];
    snprintf(parts, sizeof parts, "%zu of the %zu coupled parts", flat.n - 1, flat.n);
    CHECK(sat_smoother_create(&inf, &sm, &err) == SAT_ERROR_SOLVER && strstr(err.message, parts) != NULL);
    weights_free(&wf);
    mesh_free(&flat);
  }
  /* argument errors */
  sat_smooth_input bad = input_make(&mesh, &w, 2.0 * mean_edge(&s), SAT_SOLVER_CHOLMOD);
  w.d[3] = NAN;
  CHECK(sat_smoother_create(&bad, &sm, &err) == SAT_ERROR_ARGUMENT && err.index == 3);
  w.d[3] = -1.0;
  CHECK(sat_smoother_create(&bad, &sm, &err) == SAT_ERROR_ARGUMENT);
  w.d[3] = 1.0;
  bad.radius = 0.0;
  CHECK(sat_smoother_create(&bad, &sm, &err) == SAT_ERROR_ARGUMENT);
  bad.radius = 0.1;
  bad.solver = SAT_SOLVER_NONE;
  CHECK(sat_smoother_create(&bad, &sm, &err) == SAT_ERROR_ARGUMENT);
  bad.solver = SAT_SOLVER_CHOLMOD;
  bad.w_rigid = NULL;
  CHECK(sat_smoother_create(&bad, &sm, &err) == SAT_ERROR_ARGUMENT);
  CHECK(sat_smoother_create(NULL, &sm, &err) == SAT_ERROR_ARGUMENT);
  CHECK(sm == NULL);
  sat_smoother_free(NULL);
  weights_free(&w);
  weights_free(&w2);
  mesh_free(&two);
  mesh_free(&s);
}

/* SPEC §10 item 10: a rigid rotation is reproduced with w_l = 0, not with w_l > 0 (E_l is not
 * rotation invariant), and again with el_rotated. */
static void test_rotation(const test_mesh *m, const char *what, double tol, double radius_factor,
                          sat_solver only) {
  const size_t n = m->n;
  sat_mesh mesh = as_sat(m, 0);
  const double diag = diag_of(m->p, n), radius = radius_factor * mean_edge(m);
  double r[9], *v = malloc(3 * n * sizeof *v), *y = malloc(3 * n * sizeof *y);
  const double axis[3] = {0.3, 1.0, -0.2}, t[3] = {0.1, 0.2, -0.3};
  rotation(axis, 0.9, r);
  apply_affine(m->p, n, r, t, v);
  sat_error err;
  for (sat_solver solver = SAT_SOLVER_UMFPACK; solver <= SAT_SOLVER_CHOLMOD; solver++) {
    if (only != SAT_SOLVER_NONE && solver != only) continue;
    weights w0 = weights_make(n, 0.05, 0.05, 0.0, 0.1);
    sat_smooth_input in = input_make(&mesh, &w0, radius, solver);
    CHECK(smooth_once(&in, v, y, &err) == SAT_OK);
    const double e_off = max_diff(y, v, 3 * n);
    CHECK(e_off <= tol * diag);
    weights w1 = weights_make(n, 0.05, 0.05, 0.5, 0.1);
    in = input_make(&mesh, &w1, radius, solver);
    CHECK(smooth_once(&in, v, y, &err) == SAT_OK);
    const double e_on = max_diff(y, v, 3 * n);
    CHECK(e_on > 1e-3 * diag && e_on > 1e4 * e_off);
    in.el_rotated = 1;
    CHECK(smooth_once(&in, v, y, &err) == SAT_OK);
    const double e_rot = max_diff(y, v, 3 * n);
    CHECK(e_rot <= tol * diag && e_on > 1e4 * e_rot);
    in.force_rotation = 1; /* a rotation has nothing to force */
    CHECK(smooth_once(&in, v, y, &err) == SAT_OK);
    CHECK(max_diff(y, v, 3 * n) <= tol * diag);
    if (solver == SAT_SOLVER_CHOLMOD)
      printf("%s rotation: |Y - RX| / diag = %.2g (w_l = 0), %.2g (w_l > 0), %.2g (el_rotated)\n", what, e_off / diag,
             e_on / diag, e_rot / diag);
    weights_free(&w0);
    weights_free(&w1);
  }
  free(v);
  free(y);
}

/* Normalized weighting: Y(sX; sV) = s Y(X; V). 1 vs 2 threads: identical bits. */
static void test_scale_and_threads(void) {
  test_mesh s = icosphere(3, 1e-3);
  const size_t n = s.n;
  const double radius = 2.0 * mean_edge(&s);
  weights w = weights_make(n, 0.0005, 0.0005, 0.001, 500.0);
  double *v = malloc(3 * n * sizeof *v), *y1 = malloc(3 * n * sizeof *y1), *y2 = malloc(3 * n * sizeof *y2);
  double *big = malloc(3 * n * sizeof *big), *vbig = malloc(3 * n * sizeof *vbig);
  for (size_t k = 0; k < 3 * n; k++) v[k] = s.p[k] * (1.0 + 0.25 * s.p[k - k % 3 + 1]) + 0.02 * urand();
  const double scale = 1000.0;
  for (size_t k = 0; k < 3 * n; k++) big[k] = scale * s.p[k], vbig[k] = scale * v[k];
  test_mesh sb = {big, n, s.t, s.nt};
  sat_mesh mesh = as_sat(&s, 0), mesh_big = as_sat(&sb, 0);
  sat_error err;
  weights wlit = weights_make(n, 0.05, 0.05, 0.5, 0.3); /* literal weights under which every energy acts */
  for (int weighting = 0; weighting < 2; weighting++) {
    const weights *wk = weighting == SAT_WEIGHTING_NORMALIZED ? &w : &wlit;
    sat_smooth_input in = input_make(&mesh, wk, radius, SAT_SOLVER_CHOLMOD);
    in.weighting = (sat_weighting)weighting;
    CHECK(smooth_once(&in, v, y1, &err) == SAT_OK);
    sat_smooth_input inb = input_make(&mesh_big, wk, scale * radius, SAT_SOLVER_CHOLMOD);
    inb.weighting = (sat_weighting)weighting;
    CHECK(smooth_once(&inb, vbig, y2, &err) == SAT_OK);
    double worst = 0.0, moved = 0.0;
    for (size_t k = 0; k < 3 * n; k++) {
      worst = fmax(worst, fabs(y2[k] / scale - y1[k]));
      moved = fmax(moved, fabs(y1[k] - v[k]));
    }
    if (weighting == SAT_WEIGHTING_NORMALIZED) {
      CHECK(worst <= 1e-10);
      CHECK(moved > 1e-3); /* with the paper's default weights the smoothing acts */
      printf("normalized weighting: scale x1000 changes Y/s by %.2g, smoothing moves vertices up to %.3g\n", worst,
             moved);
    } else {
      CHECK(worst > 1e-3); /* literal weights are not scale covariant (SPEC §5.2 caveat) */
      printf("literal weighting: scale x1000 changes Y/s by %.2g, smoothing moves vertices up to %.2g\n", worst, moved);
    }
  }
  /* threads: identical results, also with el_rotated (Qbar computed in parallel) */
  for (int rotated = 0; rotated < 2; rotated++) {
    sat_smooth_input in = input_make(&mesh, &w, radius, SAT_SOLVER_CHOLMOD);
    in.weighting = SAT_WEIGHTING_NORMALIZED;
    in.el_rotated = rotated;
    in.threads = 1;
    CHECK(smooth_once(&in, v, y1, &err) == SAT_OK);
    in.threads = 2;
    CHECK(smooth_once(&in, v, y2, &err) == SAT_OK);
    CHECK(memcmp(y1, y2, 3 * n * sizeof *y1) == 0);
    in.threads = 3;
    CHECK(smooth_once(&in, v, y2, &err) == SAT_OK);
    CHECK(memcmp(y1, y2, 3 * n * sizeof *y1) == 0);
  }
  free(v);
  free(y1);
  free(y2);
  free(big);
  free(vbig);
  weights_free(&w);
  weights_free(&wlit);
  mesh_free(&s);
}

/* Real data: horse-gallop frame 1 (rest) and frame 7 with the SPEC defaults (l = 2 h, paper
 * weights, normalized weighting, CHOLMOD); UMFPACK against CHOLMOD and the rotation property at
 * l = h to keep the test fast. */
static void test_horse(void) {
  char path[1024];
  test_mesh rest, frame;
  snprintf(path, sizeof path, "%s/horse-gallop/0001.obj", test_data_dir());
  if (read_obj(path, &rest) != 0) {
    TEST_DATA_SKIP("test_smooth", path);
    return;
  }
  snprintf(path, sizeof path, "%s/horse-gallop/0007.obj", test_data_dir());
  if (read_obj(path, &frame) != 0 || frame.n != rest.n) {
    TEST_DATA_SKIP("test_smooth", path);
    mesh_free(&rest);
    return;
  }
  const size_t n = rest.n;
  const double diag = diag_of(rest.p, n), h = mean_edge(&rest);
  sat_mesh mesh = as_sat(&rest, 0);
  weights w = weights_make(n, 0.0005, 0.0005, 0.001, 500.0);
  double *y[2] = {malloc(3 * n * sizeof(double)), malloc(3 * n * sizeof(double))};
  sat_error err;
  {
    sat_smooth_input in = input_make(&mesh, &w, 2.0 * h, SAT_SOLVER_CHOLMOD);
    in.weighting = SAT_WEIGHTING_NORMALIZED;
    in.threads = 2;
    sat_smoother *sm = NULL;
    const double t0 = sat_now();
    CHECK(sat_smoother_create(&in, &sm, &err) == SAT_OK);
    const double t1 = sat_now();
    if (sm) {
      CHECK(sat_smoother_solve(sm, rest.p, y[0], &err) == SAT_OK);
      CHECK(max_diff(y[0], rest.p, 3 * n) <= 1e-9 * diag);
      double best = 1e30;
      for (int rep = 0; rep < 3; rep++) {
        const double a = sat_now();
        CHECK(sat_smoother_solve(sm, frame.p, y[0], &err) == SAT_OK);
        best = fmin(best, sat_now() - a);
      }
      /* the real frame is smooth already: smoothing moves it a little, not a lot */
      const double moved = max_diff(y[0], frame.p, 3 * n);
      CHECK(moved > 1e-6 * diag && moved < 0.05 * diag);
      printf("horse (%zu vertices, l = 2h, nnz %zu, %zu invalid tetrahedra), CHOLMOD, 2 threads: create %.0f ms, "
             "frame %.1f ms, max move %.2g diag\n",
             n, sat_smoother_matrix_nonzeros(sm), sat_smoother_invalid_tetrahedra(sm), 1e3 * (t1 - t0), 1e3 * best,
             moved / diag);
    } else {
      printf("horse: %s\n", err.message);
    }
    sat_smoother_free(sm);
  }
  for (int s = 0; s < 2; s++) {
    sat_smooth_input in = input_make(&mesh, &w, h, s ? SAT_SOLVER_CHOLMOD : SAT_SOLVER_UMFPACK);
    in.weighting = SAT_WEIGHTING_NORMALIZED;
    CHECK(smooth_once(&in, frame.p, y[s], &err) == SAT_OK);
  }
  CHECK(max_diff(y[0], y[1], 3 * n) <= 1e-10 * diag);
  test_rotation(&rest, "horse (l = h)", 1e-7, 1.0, SAT_SOLVER_CHOLMOD); /* tiny tetrahedra: N less well conditioned */
  free(y[0]);
  free(y[1]);
  weights_free(&w);
  mesh_free(&rest);
  mesh_free(&frame);
}

static double cpu_seconds(void) {
  struct timespec t;
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

/* SAT_BENCH=1: the camel (21,887 vertices) bent by a smooth deformation, at the SPEC default
 * l = 2 h and at l = 0.8 h; wall and process CPU time for both solvers, 1 and 2 threads. */
static void bench_camel(void) {
  const char *env = getenv("SAT_BENCH");
  if (!env || !*env || *env == '0') return;
  char path[1024];
  test_mesh rest;
  snprintf(path, sizeof path, "%s/static/camel-reference.obj", test_data_dir());
  if (read_obj(path, &rest) != 0) {
    printf("camel: %s not found\n", path);
    return;
  }
  const size_t n = rest.n;
  const double h = mean_edge(&rest), diag = diag_of(rest.p, n);
  sat_mesh mesh = as_sat(&rest, 0);
  weights w = weights_make(n, 0.0005, 0.0005, 0.001, 500.0);
  double *v = malloc(3 * n * sizeof *v), *y = malloc(3 * n * sizeof *y);
  for (size_t i = 0; i < n; i++) { /* bend about z along x, stretch z a little */
    const double *x = rest.p + 3 * i, a = 0.8 * x[0] / diag;
    v[3 * i] = x[0] * cos(a) - x[1] * sin(a);
    v[3 * i + 1] = x[0] * sin(a) + x[1] * cos(a);
    v[3 * i + 2] = x[2] * (1.0 + 0.1 * x[0] / diag);
  }
  const double factors[2] = {2.0, 0.8};
  sat_error err;
  for (int f = 0; f < 2; f++)
    for (int s = 1; s >= 0; s--)
      for (int threads = 1; threads <= 2; threads++) {
        sat_smooth_input in = input_make(&mesh, &w, factors[f] * h, s ? SAT_SOLVER_CHOLMOD : SAT_SOLVER_UMFPACK);
        in.weighting = SAT_WEIGHTING_NORMALIZED;
        in.threads = threads;
        sat_smoother *sm = NULL;
        const double t0 = sat_now(), c0 = cpu_seconds();
        if (sat_smoother_create(&in, &sm, &err) != SAT_OK) {
          printf("camel: %s\n", err.message);
          continue;
        }
        const double t1 = sat_now(), c1 = cpu_seconds();
        double best = 1e30, cpu = 1e30;
        for (int rep = 0; rep < 3; rep++) {
          const double a = sat_now(), ca = cpu_seconds();
          CHECK(sat_smoother_solve(sm, v, y, &err) == SAT_OK);
          best = fmin(best, sat_now() - a);
          cpu = fmin(cpu, cpu_seconds() - ca);
        }
        printf("camel l = %.1fh (nnz %zu, %zu invalid tetrahedra) %s, %d thread(s): create %.0f ms (cpu %.0f), "
               "frame %.1f ms (cpu %.1f)\n",
               factors[f], sat_smoother_matrix_nonzeros(sm), sat_smoother_invalid_tetrahedra(sm),
               s ? "CHOLMOD" : "UMFPACK", threads, 1e3 * (t1 - t0), 1e3 * (c1 - c0), 1e3 * best, 1e3 * cpu);
        sat_smoother_free(sm);
      }
  free(v);
  free(y);
  weights_free(&w);
  mesh_free(&rest);
}

int main(void) {
  test_neighbourhoods();
  test_energy_minimum();
  test_invariants();
  test_data_only();
  test_tiny();
  test_fault_injection();
  test_singular();
  {
    test_mesh s = icosphere(3, 0.0);
    test_rotation(&s, "icosphere", 1e-10, 2.0, SAT_SOLVER_NONE);
    mesh_free(&s);
    test_mesh g = grid(16, 16, 0.3, 0.0);
    test_rotation(&g, "bumpy grid", 1e-9, 2.0, SAT_SOLVER_NONE);
    mesh_free(&g);
    test_mesh flat = grid(12, 12, 0.0, 0.0); /* no valid tetrahedron: Qbar from the Kabsch fallback */
    test_rotation(&flat, "flat grid", 1e-10, 2.0, SAT_SOLVER_CHOLMOD);
    mesh_free(&flat);
  }
  test_scale_and_threads();
  test_horse();
  bench_camel();
  return check_report("test_smooth");
}

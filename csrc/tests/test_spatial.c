/* test_spatial.c — spatial.c: the kd-tree against brute force (random and duplicate-heavy points,
 * knn and radius, exact order by distance then index, 400k points), the BVH picker against brute
 * force Möller–Trumbore on an icosphere and on the horse (hit counts and depths; a line through the
 * centre of a closed sphere hits exactly twice, also through a vertex or an edge), and splat picking
 * on a point-cloud sphere (SPEC §2.1, §8). */
#include "check.h"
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

/* ---- deterministic random numbers ---- */
static uint64_t rng_state = 0x9e3779b97f4a7c15ull;
static double urand(void) {
  rng_state ^= rng_state << 13;
  rng_state ^= rng_state >> 7;
  rng_state ^= rng_state << 17;
  return (double)(rng_state >> 11) * (1.0 / 9007199254740992.0);
}

/* ---- icosphere (unit radius, outward counter-clockwise faces) ---- */
typedef test_obj tri_mesh; /* test_data.h: v, nv, f, nf */

static int32_t midpoint(tri_mesh *m, int64_t *keys, int32_t *vals, size_t cap, int32_t a, int32_t b) {
  int64_t key = a < b ? ((int64_t)a << 32) | b : ((int64_t)b << 32) | a;
  size_t h = (size_t)((uint64_t)key * 0x9e3779b97f4a7c15ull >> 20) % cap;
  while (keys[h] != -1) {
    if (keys[h] == key) return vals[h];
    h = (h + 1) % cap;
  }
  double p[3];
  for (int c = 0; c < 3; c++) p[c] = 0.5 * (m->v[3 * a + c] + m->v[3 * b + c]);
  double l = sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2]);
  int32_t id = (int32_t)m->nv++;
  for (int c = 0; c < 3; c++) m->v[3 * id + c] = p[c] / l;
  keys[h] = key;
  vals[h] = id;
  return id;
}

static tri_mesh icosphere(int levels) {
  const double t = (1.0 + sqrt(5.0)) / 2.0;
  const double base[12][3] = {{-1, t, 0}, {1, t, 0}, {-1, -t, 0}, {1, -t, 0}, {0, -1, t}, {0, 1, t},
                              {0, -1, -t}, {0, 1, -t}, {t, 0, -1}, {t, 0, 1}, {-t, 0, -1}, {-t, 0, 1}};
  const int32_t faces[20][3] = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11},
                                {1, 5, 9},  {5, 11, 4}, {11, 10, 2}, {10, 7, 6}, {7, 1, 8},
                                {3, 9, 4},  {3, 4, 2},  {3, 2, 6},   {3, 6, 8},  {3, 8, 9},
                                {4, 9, 5},  {2, 4, 11}, {6, 2, 10},  {8, 6, 7},  {9, 8, 1}};
  size_t nf = 20;
  for (int l = 0; l < levels; l++) nf *= 4;
  size_t nv = nf / 2 + 2;
  tri_mesh m;
  m.v = malloc(nv * 3 * sizeof(double));
  m.f = malloc(nf * 3 * sizeof(int32_t));
  m.nv = 12;
  m.nf = 20;
  for (int i = 0; i < 12; i++) {
    double l = sqrt(base[i][0] * base[i][0] + base[i][1] * base[i][1] + base[i][2] * base[i][2]);
    for (int c = 0; c < 3; c++) m.v[3 * i + c] = base[i][c] / l;
  }
  memcpy(m.f, faces, sizeof faces);
  for (int l = 0; l < levels; l++) {
    size_t cap = 8 * m.nf + 1;
    int64_t *keys = malloc(cap * sizeof(int64_t));
    int32_t *vals = malloc(cap * sizeof(int32_t));
    for (size_t i = 0; i < cap; i++) keys[i] = -1;
    int32_t *nfc = malloc(4 * m.nf * 3 * sizeof(int32_t));
    for (size_t f = 0; f < m.nf; f++) {
      int32_t a = m.f[3 * f], b = m.f[3 * f + 1], c = m.f[3 * f + 2];
      int32_t ab = midpoint(&m, keys, vals, cap, a, b), bc = midpoint(&m, keys, vals, cap, b, c),
              ca = midpoint(&m, keys, vals, cap, c, a);
      int32_t q[4][3] = {{a, ab, ca}, {b, bc, ab}, {c, ca, bc}, {ab, bc, ca}};
      memcpy(nfc + 12 * f, q, sizeof q);
    }
    free(m.f);
    m.f = nfc;
    m.nf *= 4;
    free(keys);
    free(vals);
  }
  return m;
}



/* ---- brute force references ---- */
typedef struct cand {
  double d2;
  int32_t i;
} cand;

static int cand_cmp(const void *pa, const void *pb) {
  const cand *a = pa, *b = pb;
  if (a->d2 != b->d2) return a->d2 < b->d2 ? -1 : 1;
  return (a->i > b->i) - (a->i < b->i);
}

static double d2_of(const double *p, const double *q) {
  double dx = p[0] - q[0], dy = p[1] - q[1], dz = p[2] - q[2];
  return dx * dx + dy * dy + dz * dz;
}

static size_t brute_sorted(const double *pts, size_t n, const double q[3], cand *out) {
  for (size_t i = 0; i < n; i++) {
    out[i].d2 = d2_of(pts + 3 * i, q);
    out[i].i = (int32_t)i;
  }
  qsort(out, n, sizeof *out, cand_cmp);
  return n;
}

/* Compares knn and radius queries with brute force at `nq` query points; returns mismatches. */
static int kd_compare(const double *pts, size_t n, const double *queries, size_t nq) {
  sat_kdtree *tree = NULL;
  sat_error err;
  if (sat_kdtree_create(pts, n, &tree, &err) != SAT_OK) return 1000000;
  cand *ref = malloc(n * sizeof *ref);
  int32_t *idx = malloc((n + 5) * sizeof(int32_t));
  double *d2 = malloc((n + 5) * sizeof(double));
  int bad = 0;
  const size_t ks[] = {1, 2, 6, 8, 17, 24, 32, 33, 64}; /* 32: the last of the sorted-array path */
  for (size_t qi = 0; qi < nq; qi++) {
    const double *q = queries + 3 * qi;
    brute_sorted(pts, n, q, ref);
    for (size_t kk = 0; kk < sizeof ks / sizeof ks[0]; kk++) {
      size_t k = ks[kk];
      size_t got = sat_kdtree_knn(tree, q, k, idx, d2);
      size_t want = k < n ? k : n;
      if (got != want) {
        bad++;
        continue;
      }
      for (size_t j = 0; j < got; j++)
        if (idx[j] != ref[j].i || d2[j] != ref[j].d2) {
          bad++;
          break;
        }
      /* without distances: same indices */
      size_t got2 = sat_kdtree_knn(tree, q, k, idx, NULL);
      for (size_t j = 0; j < got2; j++)
        if (idx[j] != ref[j].i) {
          bad++;
          break;
        }
    }
    /* radius: exact count with strict '<', and the nearest max_results of them */
    double radius = sqrt(ref[n / 10].d2);
    if (radius == 0.0) radius = 1e-3;
    size_t count = 0;
    while (count < n && sqrt(ref[count].d2) < radius) count++;
    /* brute force uses d2 < r^2 like the tree; recount that way */
    count = 0;
    for (size_t j = 0; j < n; j++) count += ref[j].d2 < radius * radius;
    size_t got = sat_kdtree_radius(tree, q, radius, idx, d2, n + 5);
    if (got != count) bad++;
    for (size_t j = 0; j < got && j < count; j++)
      if (idx[j] != ref[j].i || d2[j] != ref[j].d2) {
        bad++;
        break;
      }
    size_t cap = count / 3;
    got = sat_kdtree_radius(tree, q, radius, idx, NULL, cap);
    if (got != count) bad++;
    for (size_t j = 0; j < cap; j++)
      if (idx[j] != ref[j].i) {
        bad++;
        break;
      }
    if (sat_kdtree_radius(tree, q, radius, NULL, NULL, 0) != count) bad++;
    /* the small caps of the sorted-array path (a node that cannot improve the list only counted), and
     * the k nearest within the radius: the first min(k, count) of the list, with their distances */
    const size_t caps[] = {1, 16, 32, 33};
    for (size_t cc = 0; cc < sizeof caps / sizeof caps[0]; cc++) {
      const size_t c = caps[cc], want = c < count ? c : count;
      got = sat_kdtree_radius(tree, q, radius, idx, d2, c);
      if (got != count) bad++;
      for (size_t j = 0; j < want; j++)
        if (idx[j] != ref[j].i || d2[j] != ref[j].d2) {
          bad++;
          break;
        }
      got = sat_kdtree_knn_within(tree, q, c, radius, idx, d2);
      if (got != want) bad++;
      for (size_t j = 0; j < want && j < got; j++)
        if (idx[j] != ref[j].i || d2[j] != ref[j].d2) {
          bad++;
          break;
        }
    }
  }
  sat_kdtree_free(tree);
  free(ref);
  free(idx);
  free(d2);
  return bad;
}

static void test_kdtree_random(void) {
  const size_t n = 3000, nq = 150;
  double *p = malloc(3 * n * sizeof(double)), *q = malloc(3 * nq * sizeof(double));
  for (size_t i = 0; i < 3 * n; i++) p[i] = urand();
  for (size_t i = 0; i < nq; i++)
    for (int c = 0; c < 3; c++) q[3 * i + c] = (i % 3 == 0) ? p[3 * i + c] : 1.4 * urand() - 0.2;
  CHECK(kd_compare(p, n, q, nq) == 0);
  /* tiny trees: fewer points than k, single point */
  CHECK(kd_compare(p, 5, q, 20) == 0);
  CHECK(kd_compare(p, 1, q, 5) == 0);
  free(p);
  free(q);
}

static void test_kdtree_duplicates(void) {
  /* 4000 points on 25 distinct sites, plus points on a coarse lattice sharing coordinates */
  const size_t n = 4000, nq = 120;
  double sites[25][3];
  for (int s = 0; s < 25; s++)
    for (int c = 0; c < 3; c++) sites[s][c] = urand();
  double *p = malloc(3 * n * sizeof(double)), *q = malloc(3 * nq * sizeof(double));
  for (size_t i = 0; i < n; i++) {
    if (i % 2 == 0) {
      memcpy(p + 3 * i, sites[(i * 7) % 25], 3 * sizeof(double));
    } else {
      for (int c = 0; c < 3; c++) p[3 * i + c] = floor(urand() * 4.0) / 4.0;
    }
  }
  for (size_t i = 0; i < nq; i++)
    for (int c = 0; c < 3; c++) q[3 * i + c] = (i % 2 == 0) ? p[3 * (i * 31 % n) + c] : urand();
  CHECK(kd_compare(p, n, q, nq) == 0);
  /* every point identical */
  for (size_t i = 0; i < n; i++) memcpy(p + 3 * i, sites[0], 3 * sizeof(double));
  CHECK(kd_compare(p, n, q, 10) == 0);
  free(p);
  free(q);
}

static void test_kdtree_large(void) {
  const size_t n = 400000;
  double *p = malloc(3 * n * sizeof(double));
  for (size_t i = 0; i < 3 * n; i++) p[i] = urand();
  sat_kdtree *tree = NULL;
  sat_error err;
  double t0 = check_cpu_seconds();
  CHECK(sat_kdtree_create(p, n, &tree, &err) == SAT_OK);
  double t1 = check_cpu_seconds();
  int32_t idx[8];
  double d2[8], sum = 0.0;
  const size_t nq = 50000;
  for (size_t i = 0; i < nq; i++) {
    size_t got = sat_kdtree_knn(tree, p + 3 * (i * 7919 % n), 8, idx, d2);
    sum += sqrt(d2[got - 1]);
  }
  double t2 = check_cpu_seconds();
  printf("test_spatial: 400k points: build %.3f s, 50k 8-NN queries %.3f s (mean d8 %.4f)\n", t1 - t0, t2 - t1,
         sum / (double)nq);
  CHECK(t1 - t0 < TIME_LIMIT(2.0));
  CHECK(t2 - t1 < TIME_LIMIT(4.0));
  /* spot-check against brute force */
  cand *ref = malloc(n * sizeof *ref);
  int bad = 0;
  for (int k = 0; k < 3; k++) {
    double q[3] = {urand(), urand(), urand()};
    brute_sorted(p, n, q, ref);
    sat_kdtree_knn(tree, q, 8, idx, d2);
    for (int j = 0; j < 8; j++) bad += idx[j] != ref[j].i;
  }
  CHECK(bad == 0);
  sat_kdtree_free(tree);
  /* 400k coincident points must not be quadratic */
  for (size_t i = 0; i < n; i++) p[3 * i] = p[3 * i + 1] = p[3 * i + 2] = 0.5;
  t0 = check_cpu_seconds();
  CHECK(sat_kdtree_create(p, n, &tree, &err) == SAT_OK);
  for (size_t i = 0; i < 20000; i++) {
    size_t got = sat_kdtree_knn(tree, p + 3 * i, 8, idx, d2);
    if (got != 8 || idx[0] != 0 || idx[7] != 7) bad++;
  }
  t1 = check_cpu_seconds();
  CHECK(bad == 0);
  CHECK(t1 - t0 < TIME_LIMIT(2.0));
  printf("test_spatial: 400k coincident points: build + 20k queries %.3f s\n", t1 - t0);
  sat_kdtree_free(tree);
  free(ref);
  free(p);

  CHECK(sat_kdtree_create(NULL, 3, &tree, &err) == SAT_ERROR_ARGUMENT);
  double nanp[3] = {0, NAN, 0};
  CHECK(sat_kdtree_create(nanp, 1, &tree, &err) == SAT_ERROR_ARGUMENT && tree == NULL);
  CHECK(sat_kdtree_knn(NULL, nanp, 3, idx, d2) == 0);
  sat_kdtree_free(NULL);
}

/* ---- ray hits ---- */

/* Brute force over all triangles (its own Möller–Trumbore with the same inclusive slack), sorted
 * and merged within eps. Returns the count. */
static int cmp_d(const void *a, const void *b) {
  double x = *(const double *)a, y = *(const double *)b;
  return (x > y) - (x < y);
}

static size_t brute_hits(const tri_mesh *m, const double o[3], const double d[3], double eps, double *r_t, size_t cap) {
  double *raw = malloc((m->nf + 1) * sizeof(double));
  size_t nr = 0;
  for (size_t f = 0; f < m->nf; f++) {
    const double *a = m->v + 3 * (size_t)m->f[3 * f], *b = m->v + 3 * (size_t)m->f[3 * f + 1],
                 *c = m->v + 3 * (size_t)m->f[3 * f + 2];
    /* solve o + t d = a + u (b - a) + v (c - a) by Cramer's rule */
    double e1[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]}, e2[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
    double s[3] = {o[0] - a[0], o[1] - a[1], o[2] - a[2]}, nd[3] = {-d[0], -d[1], -d[2]};
    double n[3];
    sat_v3_cross(n, e1, e2);
    double det = sat_v3_dot(nd, n);
    if (det == 0.0) continue;
    double x[3];
    sat_v3_cross(x, s, e2);
    double u = sat_v3_dot(nd, x) / det;
    sat_v3_cross(x, e1, s);
    double v = sat_v3_dot(nd, x) / det;
    double t = sat_v3_dot(s, n) / det;
    if (u < -1e-9 || v < -1e-9 || u + v > 1 + 1e-9) continue;
    raw[nr++] = t;
  }
  qsort(raw, nr, sizeof *raw, cmp_d);
  size_t w = 0;
  double last = -INFINITY;
  for (size_t i = 0; i < nr; i++) {
    if (w > 0 && raw[i] - last < eps) {
      last = raw[i];
      continue;
    }
    last = raw[i];
    if (w < cap) r_t[w] = raw[i];
    w++;
  }
  free(raw);
  return w;
}

static void random_unit(double r[3]) {
  for (;;) {
    double x = 2 * urand() - 1, y = 2 * urand() - 1, z = 2 * urand() - 1, l = x * x + y * y + z * z;
    if (l > 1e-4 && l <= 1) {
      l = sqrt(l);
      r[0] = x / l;
      r[1] = y / l;
      r[2] = z / l;
      return;
    }
  }
}

static void test_icosphere_rays(void) {
  tri_mesh s = icosphere(3);
  sat_mesh m = {s.v, s.nv, s.f, s.nf};
  sat_picker *pk = NULL;
  sat_error err;
  CHECK(sat_picker_create(&m, &pk, &err) == SAT_OK);
  /* the icosphere is outward oriented: positive signed volume */
  double vol = 0.0;
  for (size_t f = 0; f < s.nf; f++) {
    double x[3];
    sat_v3_cross(x, s.v + 3 * (size_t)s.f[3 * f + 1], s.v + 3 * (size_t)s.f[3 * f + 2]);
    vol += sat_v3_dot(s.v + 3 * (size_t)s.f[3 * f], x) / 6.0;
  }
  CHECK(vol > 4.0 && vol < 4.2);
  double t[16], hits[48];
  int twice = 1, depth_ok = 1, vertex_twice = 1, edge_twice = 1;
  for (int k = 0; k < 300; k++) {
    double d[3], o[3] = {0, 0, 0};
    random_unit(d);
    double scale = 0.5 + 3.0 * urand(); /* |d| need not be 1 */
    for (int c = 0; c < 3; c++) d[c] *= scale;
    /* the origin anywhere on the line through the centre */
    double shift = 4.0 * urand() - 2.0;
    for (int c = 0; c < 3; c++) o[c] = shift * d[c];
    size_t n = sat_picker_hits(pk, o, d, t, hits, 16);
    if (n != 2) {
      twice = 0;
      continue;
    }
    for (int h = 0; h < 2; h++) {
      double r = sat_v3_length(hits + 3 * h);
      if (r < 0.98 || r > 1.0 + 1e-12) depth_ok = 0;
      for (int c = 0; c < 3; c++)
        if (fabs(hits[3 * h + c] - (o[c] + t[h] * d[c])) > 1e-12) depth_ok = 0;
    }
    if (!(t[0] < t[1])) depth_ok = 0;
  }
  CHECK(twice);
  CHECK(depth_ok);
  /* through vertices (5 or 6 triangles meet) and edge midpoints (2 triangles): still two hits */
  for (size_t v = 0; v < s.nv; v += 7) {
    double o[3] = {0, 0, 0};
    if (sat_picker_hits(pk, o, s.v + 3 * v, t, NULL, 16) != 2) vertex_twice = 0;
    if (fabs(t[1] - 1.0) > 1e-12 || fabs(t[0] + 1.0) > 0.05) vertex_twice = 0;
  }
  for (size_t f = 0; f < s.nf; f += 5) {
    const double *a = s.v + 3 * (size_t)s.f[3 * f], *b = s.v + 3 * (size_t)s.f[3 * f + 1];
    double mid[3] = {0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1]), 0.5 * (a[2] + b[2])}, o[3] = {0, 0, 0};
    if (sat_picker_hits(pk, o, mid, t, NULL, 16) != 2) edge_twice = 0;
  }
  CHECK(vertex_twice);
  CHECK(edge_twice);

  /* arbitrary lines against brute force: count and depths */
  const double eps = 1e-7 * sat_bbox_diagonal(s.v, s.nv);
  int count_ok = 1, t_ok = 1, misses = 0;
  for (int k = 0; k < 400; k++) {
    double o[3], d[3], tb[16];
    for (int c = 0; c < 3; c++) o[c] = 3.0 * urand() - 1.5;
    random_unit(d);
    size_t n = sat_picker_hits(pk, o, d, t, NULL, 16);
    size_t nb = brute_hits(&s, o, d, eps, tb, 16);
    if (n == 0) misses++;
    if (n != nb) {
      count_ok = 0;
      continue;
    }
    if (n % 2 != 0) count_ok = 0;
    for (size_t h = 0; h < n; h++)
      if (fabs(t[h] - tb[h]) > 1e-9) t_ok = 0;
  }
  CHECK(count_ok);
  CHECK(t_ok);
  CHECK(misses > 20 && misses < 380);
  /* max_hits truncates to the smallest depths */
  double o[3] = {-5, 0.01, 0.02}, d[3] = {1, 0, 0};
  CHECK(sat_picker_hits(pk, o, d, t, NULL, 1) == 1 && t[0] > 3.9 && t[0] < 4.1);
  double zero[3] = {0, 0, 0};
  CHECK(sat_picker_hits(pk, o, zero, t, NULL, 4) == 0);
  sat_picker_free(pk);
  sat_picker_free(NULL);
  free(s.v);
  free(s.f);
}

static void test_bvh_build_time(void) {
  tri_mesh s = icosphere(6); /* 81920 triangles */
  /* add a displaced copy to pass 100k triangles */
  size_t nv = s.nv, nf = s.nf;
  s.v = realloc(s.v, 2 * nv * 3 * sizeof(double));
  s.f = realloc(s.f, 2 * nf * 3 * sizeof(int32_t));
  for (size_t i = 0; i < 3 * nv; i++) s.v[3 * nv + i] = s.v[i] * 0.5 + (i % 3 == 0 ? 3.0 : 0.0);
  for (size_t i = 0; i < 3 * nf; i++) s.f[3 * nf + i] = s.f[i] + (int32_t)nv;
  s.nv *= 2;
  s.nf *= 2;
  sat_mesh m = {s.v, s.nv, s.f, s.nf};
  sat_picker *pk = NULL;
  sat_error err;
  double t0 = check_cpu_seconds();
  CHECK(sat_picker_create(&m, &pk, &err) == SAT_OK);
  double t1 = check_cpu_seconds();
  double t[8];
  int ok = 1;
  for (int k = 0; k < 10000; k++) {
    double o[3] = {0, 0, 0}, d[3];
    random_unit(d);
    if (sat_picker_hits(pk, o, d, t, NULL, 8) < 2) ok = 0;
  }
  double t2 = check_cpu_seconds();
  CHECK(ok);
  printf("test_spatial: BVH of %zu triangles built in %.1f ms; 10k whole-line queries %.1f ms\n", s.nf,
         1e3 * (t1 - t0), 1e3 * (t2 - t1));
  CHECK(t1 - t0 < TIME_LIMIT(0.5)); /* Release is well below 0.1 s on an idle machine */
  sat_picker_free(pk);
  free(s.v);
  free(s.f);
}

static void test_cloud_picking(void) {
  /* 20k points on the unit sphere (Fibonacci lattice) */
  const size_t n = 20000;
  double *p = malloc(3 * n * sizeof(double));
  const double ga = 3.14159265358979323846 * (3.0 - sqrt(5.0));
  for (size_t i = 0; i < n; i++) {
    double z = 1.0 - (2.0 * (double)i + 1.0) / (double)n, r = sqrt(1.0 - z * z), a = ga * (double)i;
    p[3 * i] = r * cos(a);
    p[3 * i + 1] = r * sin(a);
    p[3 * i + 2] = z;
  }
  sat_mesh m = {p, n, NULL, 0};
  sat_picker *pk = NULL;
  sat_error err;
  CHECK(sat_picker_create(&m, &pk, &err) == SAT_OK);
  const double spacing = sat_mean_spacing(&m);
  double t[8], hits[24];
  int two = 1, near = 1;
  for (int k = 0; k < 200; k++) {
    double d[3], o[3];
    random_unit(d);
    for (int c = 0; c < 3; c++) o[c] = -3.0 * d[c];
    size_t got = sat_picker_hits(pk, o, d, t, hits, 8);
    if (got != 2) {
      two = 0;
      continue;
    }
    /* sheet means are near the two surface points -d and +d */
    for (int c = 0; c < 3; c++) {
      if (fabs(hits[c] + d[c]) > 3 * spacing) near = 0;
      if (fabs(hits[3 + c] - d[c]) > 3 * spacing) near = 0;
    }
    if (fabs(t[0] - 2.0) > 3 * spacing || fabs(t[1] - 4.0) > 3 * spacing) near = 0;
  }
  CHECK(two);
  CHECK(near);
  double o[3] = {5, 5, 5}, d[3] = {1, 0, 0};
  CHECK(sat_picker_hits(pk, o, d, t, hits, 8) == 0);
  sat_picker_free(pk);
  /* a cloud of coincident points cannot be picked */
  for (size_t i = 0; i < 3 * 100; i++) p[i] = 1.0;
  sat_mesh same = {p, 100, NULL, 0};
  CHECK(sat_picker_create(&same, &pk, &err) == SAT_ERROR_GEOMETRY && pk == NULL);
  free(p);
}

static void test_horse_rays(void) {
  char path[1024];
  snprintf(path, sizeof path, "%s/horse-gallop/0001.obj", test_data_dir());
  tri_mesh h;
  if (test_obj_read(path, &h) != 0) {
    TEST_DATA_SKIP("test_spatial", path);
    return;
  }
  sat_mesh m = {h.v, h.nv, h.f, h.nf};
  sat_picker *pk = NULL;
  sat_error err;
  CHECK(sat_picker_create(&m, &pk, &err) == SAT_OK);
  double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
  for (size_t i = 0; i < h.nv; i++)
    for (int c = 0; c < 3; c++) {
      if (h.v[3 * i + c] < lo[c]) lo[c] = h.v[3 * i + c];
      if (h.v[3 * i + c] > hi[c]) hi[c] = h.v[3 * i + c];
    }
  const double eps = 1e-7 * sat_bbox_diagonal(h.v, h.nv);
  /* rays across the torso (y up, body along z): sideways through the body at mid height */
  double t[64], tb[64];
  int agree = 1, even = 1, body = 0;
  for (int k = 0; k < 100; k++) {
    double o[3] = {0.0, lo[1] + (0.55 + 0.2 * urand()) * (hi[1] - lo[1]), lo[2] + (0.3 + 0.4 * urand()) * (hi[2] - lo[2])};
    double d[3] = {1.0, 0.1 * (urand() - 0.5), 0.1 * (urand() - 0.5)};
    size_t n = sat_picker_hits(pk, o, d, t, NULL, 64);
    size_t nb = brute_hits(&h, o, d, eps, tb, 64);
    if (n != nb) agree = 0;
    for (size_t j = 0; j < n && j < nb; j++)
      if (fabs(t[j] - tb[j]) > 1e-9) agree = 0;
    if (n % 2) even = 0;
    if (n >= 2) body++;
  }
  CHECK(agree);
  CHECK(even);
  CHECK(body > 80);
  /* random lines through the bounding box */
  for (int k = 0; k < 100; k++) {
    double o[3], d[3];
    for (int c = 0; c < 3; c++) o[c] = lo[c] + urand() * (hi[c] - lo[c]);
    random_unit(d);
    size_t n = sat_picker_hits(pk, o, d, t, NULL, 64);
    size_t nb = brute_hits(&h, o, d, eps, tb, 64);
    if (n != nb) agree = 0;
    for (size_t j = 0; j < n && j < nb; j++)
      if (fabs(t[j] - tb[j]) > 1e-9) agree = 0;
  }
  CHECK(agree);
  sat_picker_free(pk);
  free(h.v);
  free(h.f);
}

int main(void) {
  test_kdtree_random();
  test_kdtree_duplicates();
  test_kdtree_large();
  test_icosphere_rays();
  test_bvh_build_time();
  test_cloud_picking();
  test_horse_rays();
  return check_report("test_spatial");
}

/* test_mesh.c — mesh.c: validation, bbox diagonal, mean spacing (edges; 6-NN for clouds), 1-ring
 * adjacency, vertex areas (barycentric; pi d_8^2 / 8 for clouds), checked against brute force and
 * against the horse of ../shared/data. */
#include "check.h"
#include "test_alloc.h"
#include "test_data.h"
#include "sat_internal.h"

#include <stdint.h>
#include <string.h>

static const double cube_v[8 * 3] = {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0, 0, 0, 1, 1, 0, 1, 1, 1, 1, 0, 1, 1};
static const int32_t cube_f[12 * 3] = {0, 2, 1, 0, 3, 2, 4, 5, 6, 4, 6, 7, 0, 1, 5, 0, 5, 4,
                                       1, 2, 6, 1, 6, 5, 2, 3, 7, 2, 7, 6, 3, 0, 4, 3, 4, 7};

/* ---- tiny OBJ reader (v and f lines; polygons fanned) ---- */
typedef test_obj obj_mesh; /* test_data.h */



static double dist3(const double *a, const double *b) {
  double dx = a[0] - b[0], dy = a[1] - b[1], dz = a[2] - b[2];
  return sqrt(dx * dx + dy * dy + dz * dz);
}

static int cmp_double(const void *a, const void *b) {
  double x = *(const double *)a, y = *(const double *)b;
  return (x > y) - (x < y);
}

/* Brute force: sorted distances from point i to every other point. */
static void sorted_distances(const double *p, size_t n, size_t i, double *r) {
  size_t m = 0;
  for (size_t j = 0; j < n; j++)
    if (j != i) r[m++] = dist3(p + 3 * i, p + 3 * j);
  qsort(r, m, sizeof *r, cmp_double);
}

static void test_validate(void) {
  sat_mesh m = {cube_v, 8, cube_f, 12};
  sat_error err;
  CHECK(sat_mesh_validate(&m, "target", &err) == SAT_OK);
  CHECK(sat_mesh_validate(NULL, "target", &err) == SAT_ERROR_ARGUMENT);
  double bad_v[24];
  memcpy(bad_v, cube_v, sizeof bad_v);
  bad_v[3 * 5 + 1] = NAN;
  sat_mesh b = {bad_v, 8, cube_f, 12};
  CHECK(sat_mesh_validate(&b, "target", &err) == SAT_ERROR_ARGUMENT);
  CHECK(err.index == 5);
  CHECK(strstr(err.message, "target vertex 5") != NULL);
  bad_v[3 * 5 + 1] = INFINITY;
  CHECK(sat_mesh_validate(&b, "target", &err) == SAT_ERROR_ARGUMENT);
  int32_t bad_f[36];
  memcpy(bad_f, cube_f, sizeof bad_f);
  bad_f[3 * 7 + 2] = 8;
  sat_mesh c = {cube_v, 8, bad_f, 12};
  CHECK(sat_mesh_validate(&c, "source 2", &err) == SAT_ERROR_ARGUMENT);
  CHECK(err.index == 7);
  CHECK(strstr(err.message, "source 2 triangle 7") != NULL && strstr(err.message, "vertex 8") != NULL);
  bad_f[3 * 7 + 2] = -1;
  CHECK(sat_mesh_validate(&c, "source", &err) == SAT_ERROR_ARGUMENT);
  memcpy(bad_f, cube_f, sizeof bad_f);
  bad_f[3 * 3 + 1] = bad_f[3 * 3];
  CHECK(sat_mesh_validate(&c, "target", &err) == SAT_ERROR_ARGUMENT);
  CHECK(err.index == 3);
  sat_mesh empty = {cube_v, 0, NULL, 0};
  CHECK(sat_mesh_validate(&empty, "target", &err) == SAT_ERROR_ARGUMENT);
  sat_mesh missing = {cube_v, 8, NULL, 3};
  CHECK(sat_mesh_validate(&missing, "target", &err) == SAT_ERROR_ARGUMENT);
  sat_mesh cloud = {cube_v, 8, NULL, 0};
  CHECK(sat_mesh_validate(&cloud, "target", &err) == SAT_OK);
}

static void test_cube(void) {
  sat_mesh m = {cube_v, 8, cube_f, 12};
  CHECK_NEAR(sat_bbox_diagonal(cube_v, 8), sqrt(3.0), 1e-15);
  CHECK(sat_bbox_diagonal(cube_v, 1) == 0.0);
  /* 18 distinct edges: 12 sides of length 1 and 6 face diagonals */
  CHECK_NEAR(sat_mean_spacing(&m), (12.0 + 6.0 * sqrt(2.0)) / 18.0, 1e-14);

  sat_adjacency adj;
  sat_error err;
  CHECK(sat_adjacency_build(&m, &adj, &err) == SAT_OK);
  CHECK(adj.vertex_count == 8);
  CHECK(adj.ptr[8] == 36);
  /* brute-force edge set */
  int edge[8][8] = {{0}};
  for (int f = 0; f < 12; f++)
    for (int c = 0; c < 3; c++) {
      int a = cube_f[3 * f + c], b = cube_f[3 * f + (c + 1) % 3];
      edge[a][b] = edge[b][a] = 1;
    }
  int ok = 1;
  for (int v = 0; v < 8; v++) {
    int expect = 0;
    for (int u = 0; u < 8; u++) expect += edge[v][u];
    if ((int)(adj.ptr[v + 1] - adj.ptr[v]) != expect) ok = 0;
    for (size_t e = adj.ptr[v]; e < adj.ptr[v + 1]; e++) {
      if (!edge[v][adj.col[e]]) ok = 0;
      if (e > adj.ptr[v] && adj.col[e] <= adj.col[e - 1]) ok = 0; /* sorted, no duplicates */
    }
  }
  CHECK(ok);
  sat_adjacency_free(&adj);
  CHECK(adj.ptr == NULL && adj.col == NULL);
  sat_adjacency_free(NULL);

  double area[8];
  CHECK(sat_vertex_areas(&m, area) == SAT_OK);
  double total = 0.0;
  for (int v = 0; v < 8; v++) total += area[v];
  CHECK_NEAR(total, 6.0, 1e-14);
  /* vertex 0 touches 6 half-unit triangles (two per adjacent face, by this triangulation) */
  int touching[8] = {0};
  for (int f = 0; f < 12; f++)
    for (int c = 0; c < 3; c++) touching[cube_f[3 * f + c]]++;
  for (int v = 0; v < 8; v++) CHECK_NEAR(area[v], touching[v] * 0.5 / 3.0, 1e-15);

  int32_t bad[3] = {0, 1, 9};
  sat_mesh b = {cube_v, 8, bad, 1};
  CHECK(sat_adjacency_build(&b, &adj, &err) == SAT_ERROR_ARGUMENT);
  CHECK(adj.ptr == NULL);
}

/* An open strip: boundary edges are counted once, interior ones once too. */
static void test_open_strip(void) {
  const double v[4 * 3] = {0, 0, 0, 1, 0, 0, 0, 2, 0, 1, 2, 0};
  const int32_t f[2 * 3] = {0, 1, 3, 0, 3, 2};
  sat_mesh m = {v, 4, f, 2};
  /* edges: 01 (1), 13 (2), 30 (sqrt 5), 32 (1), 20 (2) */
  CHECK_NEAR(sat_mean_spacing(&m), (1 + 2 + sqrt(5.0) + 1 + 2) / 5.0, 1e-14);
}

static void test_cloud(void) {
  /* a jittered 12 x 12 x 3 grid plus exact duplicates */
  enum { N = 12 * 12 * 3 + 20 };
  double *p = malloc(N * 3 * sizeof(double));
  size_t n = 0;
  srand(7);
  for (int z = 0; z < 3; z++)
    for (int y = 0; y < 12; y++)
      for (int x = 0; x < 12; x++) {
        p[3 * n] = x + 0.2 * rand() / (double)RAND_MAX;
        p[3 * n + 1] = y + 0.2 * rand() / (double)RAND_MAX;
        p[3 * n + 2] = 0.7 * z;
        n++;
      }
  for (int k = 0; k < 20; k++, n++) memcpy(p + 3 * n, p + 3 * (size_t)(k * 17), 3 * sizeof(double));
  sat_mesh m = {p, n, NULL, 0};
  double *d = malloc(n * sizeof(double));
  double sum = 0.0, *area = malloc(n * sizeof(double));
  for (size_t i = 0; i < n; i++) {
    sorted_distances(p, n, i, d);
    for (int k = 0; k < 6; k++) sum += d[k];
  }
  CHECK_NEAR(sat_mean_spacing(&m), sum / (6.0 * (double)n), 1e-12);
  CHECK(sat_vertex_areas(&m, area) == SAT_OK);
  int ok = 1;
  for (size_t i = 0; i < n; i++) {
    sorted_distances(p, n, i, d);
    if (fabs(area[i] - 3.14159265358979323846 * d[7] * d[7] / 8.0) > 1e-12) ok = 0;
  }
  CHECK(ok);
  free(p);
  free(d);
  free(area);
}

static void test_horse(void) {
  char path[1024];
  snprintf(path, sizeof path, "%s/horse-gallop/0001.obj", test_data_dir());
  obj_mesh h;
  if (test_obj_read(path, &h) != 0) {
    TEST_DATA_SKIP("test_mesh", path);
    return;
  }
  sat_mesh m = {h.v, h.nv, h.f, h.nf};
  sat_error err;
  CHECK(h.nv == 8431 && h.nf == 16843);
  CHECK(sat_mesh_validate(&m, "horse", &err) == SAT_OK);
  const double diag = sat_bbox_diagonal(h.v, h.nv);
  const double sp = sat_mean_spacing(&m);
  /* brute force over triangle edges (an interior edge counted twice, boundary once): almost the
   * same mean on a nearly closed mesh */
  double sum = 0.0;
  for (size_t f = 0; f < h.nf; f++)
    for (int c = 0; c < 3; c++) sum += dist3(h.v + 3 * (size_t)h.f[3 * f + c], h.v + 3 * (size_t)h.f[3 * f + (c + 1) % 3]);
  const double brute = sum / (3.0 * (double)h.nf);
  CHECK(fabs(sp - brute) < 0.01 * brute);
  CHECK(sp > 1e-3 * diag && sp < 5e-2 * diag);
  printf("test_mesh: horse diag %.4f, mean edge %.5f (%.5f per triangle edge)\n", diag, sp, brute);

  sat_adjacency adj;
  CHECK(sat_adjacency_build(&m, &adj, &err) == SAT_OK);
  /* symmetric, sorted, and V - E + F = 2 - 2g - b: here the Euler characteristic is small */
  int ok = 1;
  size_t edges = 0;
  for (size_t v = 0; v < adj.vertex_count; v++)
    for (size_t e = adj.ptr[v]; e < adj.ptr[v + 1]; e++) {
      int32_t u = adj.col[e];
      if ((size_t)u > v) edges++;
      int found = 0;
      for (size_t g = adj.ptr[u]; g < adj.ptr[u + 1]; g++) found |= (size_t)adj.col[g] == v;
      if (!found) ok = 0;
    }
  CHECK(ok);
  long chi = (long)h.nv - (long)edges + (long)h.nf;
  CHECK(labs(chi) <= 10);
  sat_adjacency_free(&adj);

  double *area = malloc(h.nv * sizeof(double));
  CHECK(sat_vertex_areas(&m, area) == SAT_OK);
  double total = 0.0, direct = 0.0;
  for (size_t i = 0; i < h.nv; i++) total += area[i];
  for (size_t f = 0; f < h.nf; f++) {
    const double *a = h.v + 3 * (size_t)h.f[3 * f], *b = h.v + 3 * (size_t)h.f[3 * f + 1], *c = h.v + 3 * (size_t)h.f[3 * f + 2];
    double e1[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]}, e2[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]}, x[3];
    sat_v3_cross(x, e1, e2);
    direct += 0.5 * sat_v3_length(x);
  }
  CHECK_NEAR(total, direct, 1e-9 * direct);
  free(area);

  /* the same horse as a point cloud: 6-NN spacing is of the order of the edge length */
  sat_mesh cloud = {h.v, h.nv, NULL, 0};
  double hc = sat_mean_spacing(&cloud);
  CHECK(hc > 0.3 * sp && hc < 2.0 * sp);
  free(h.v);
  free(h.f);
}

/* ---- fault injection: the n-th allocation fails ---- */
/* fail_countdown, alloc_calls, fi_malloc, fi_realloc, fi_free: test_alloc.h */

static void test_out_of_memory(void) {
  sat_allocator a = {fi_malloc, fi_realloc, fi_free, NULL};
  sat_set_allocator(&a);
  sat_mesh m = {cube_v, 8, cube_f, 12};
  sat_mesh cloud = {cube_v, 8, NULL, 0};
  sat_error err;
  double h;
  int ok = 1;
  for (int which = 0; which < 4; which++) {
    fail_countdown = -1;
    alloc_calls = 0;
    /* count the allocations of a successful call, then fail each one in turn */
    sat_adjacency adj;
    sat_kdtree *tree = NULL;
    sat_picker *pk = NULL;
    if (which == 0) CHECK(sat_mesh_spacing(&m, &h, &err) == SAT_OK);
    if (which == 1) CHECK(sat_mesh_spacing(&cloud, &h, &err) == SAT_OK);
    if (which == 2) {
      CHECK(sat_adjacency_build(&m, &adj, &err) == SAT_OK);
      sat_adjacency_free(&adj);
    }
    if (which == 3) {
      CHECK(sat_picker_create(&m, &pk, &err) == SAT_OK);
      sat_picker_free(pk);
      CHECK(sat_kdtree_create(cube_v, 8, &tree, &err) == SAT_OK);
      sat_kdtree_free(tree);
    }
    const long total = alloc_calls;
    CHECK(total > 0);
    for (long k = 0; k < total; k++) {
      fail_countdown = k;
      sat_status st = SAT_OK;
      if (which == 0) st = sat_mesh_spacing(&m, &h, &err);
      if (which == 1) st = sat_mesh_spacing(&cloud, &h, &err);
      if (which == 2) {
        st = sat_adjacency_build(&m, &adj, &err);
        if (st != SAT_OK && (adj.ptr || adj.col)) ok = 0;
        sat_adjacency_free(&adj);
      }
      if (which == 3) {
        pk = NULL;
        st = sat_picker_create(&m, &pk, &err);
        if (st == SAT_OK) {
          sat_picker_free(pk);
          tree = NULL;
          st = sat_kdtree_create(cube_v, 8, &tree, &err);
          if (st != SAT_OK && tree) ok = 0;
          sat_kdtree_free(tree);
        } else if (pk) {
          ok = 0;
        }
      }
      if (st != SAT_ERROR_OUT_OF_MEMORY) ok = 0;
    }
  }
  CHECK(ok);
  fail_countdown = 0;
  CHECK(sat_mean_spacing(&m) == 0.0); /* the convenience form cannot tell, so it says 0 */
  fail_countdown = -1;
  sat_set_allocator(NULL);
  CHECK(sat_mean_spacing(&m) > 0.0);
}

int main(void) {
  test_validate();
  test_cube();
  test_open_strip();
  test_cloud();
  test_out_of_memory();
  test_horse();
  return check_report("test_mesh");
}

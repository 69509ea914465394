/*
 * mesh.c — mesh validation and the per-mesh quantities the stages share: bounding-box diagonal,
 * mean spacing h (SPEC §2.2 step 4, §8: mean edge length, or mean 6-NN distance for point clouds),
 * 1-ring adjacency in CSR (SPEC §2.4 --roi-connected, §5.1 a_v) and vertex areas for the ROI order
 * (SPEC §4: barycentric areas; §8: A_i = pi d_8(i)^2 / 8 for point clouds).
 */
#include "sat_internal.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#define PI 3.14159265358979323846

double sat_bbox_diagonal(const double *positions, size_t count) {
  if (!positions || count < 2) return 0.0;
  double lo[3] = {positions[0], positions[1], positions[2]};
  double hi[3] = {lo[0], lo[1], lo[2]};
  for (size_t i = 1; i < count; i++) {
    const double *p = positions + 3 * i;
    for (int a = 0; a < 3; a++) {
      if (p[a] < lo[a]) lo[a] = p[a];
      if (p[a] > hi[a]) hi[a] = p[a];
    }
  }
  double d[3];
  sat_v3_sub(d, hi, lo);
  return sat_v3_length(d);
}

sat_status sat_mesh_validate(const sat_mesh *mesh, const char *what, sat_error *err) {
  const char *name = what ? what : "mesh";
  if (!mesh) return sat_fail(err, SAT_ERROR_ARGUMENT, "transfer", -1, "the %s mesh is missing (NULL)", name);
  if (mesh->vertex_count == 0 || !mesh->positions)
    return sat_fail(err, SAT_ERROR_ARGUMENT, "transfer", -1, "the %s mesh has no vertices (vertex_count %zu)", name,
                    mesh->vertex_count);
  if (mesh->vertex_count > (size_t)INT32_MAX)
    return sat_fail(err, SAT_ERROR_ARGUMENT, "transfer", -1,
                    "the %s mesh has %zu vertices, more than the 2147483647 that 32-bit indices can address", name,
                    mesh->vertex_count);
  if (mesh->triangle_count > 0 && !mesh->triangles)
    return sat_fail(err, SAT_ERROR_ARGUMENT, "transfer", -1,
                    "the %s mesh claims %zu triangles but its triangle array is missing", name, mesh->triangle_count);
  for (size_t v = 0; v < mesh->vertex_count; v++) {
    const double *p = mesh->positions + 3 * v;
    if (!isfinite(p[0]) || !isfinite(p[1]) || !isfinite(p[2]))
      return sat_fail(err, SAT_ERROR_ARGUMENT, "transfer", (long)v, "%s vertex %zu has a NaN or infinite coordinate",
                      name, v);
  }
  const int32_t n = (int32_t)mesh->vertex_count;
  for (size_t f = 0; f < mesh->triangle_count; f++) {
    const int32_t *t = mesh->triangles + 3 * f;
    for (int c = 0; c < 3; c++) {
      if (t[c] < 0 || t[c] >= n)
        return sat_fail(err, SAT_ERROR_ARGUMENT, "transfer", (long)f,
                        "%s triangle %zu refers to vertex %ld but the mesh has %zu vertices", name, f, (long)t[c],
                        mesh->vertex_count);
    }
    if (t[0] == t[1] || t[1] == t[2] || t[2] == t[0])
      return sat_fail(err, SAT_ERROR_ARGUMENT, "transfer", (long)f,
                      "%s triangle %zu repeats a vertex (%ld, %ld, %ld); remove degenerate faces", name, f, (long)t[0],
                      (long)t[1], (long)t[2]);
  }
  return SAT_OK;
}

/* ------------------------------------------------------------------------------------------------
 * Adjacency
 * --------------------------------------------------------------------------------------------- */

static void sort_small(int32_t *a, size_t n) {
  for (size_t i = 1; i < n; i++) {
    int32_t x = a[i];
    size_t j = i;
    while (j > 0 && a[j - 1] > x) {
      a[j] = a[j - 1];
      j--;
    }
    a[j] = x;
  }
}

static int cmp_int32(const void *pa, const void *pb) {
  int32_t a = *(const int32_t *)pa, b = *(const int32_t *)pb;
  return (a > b) - (a < b);
}

sat_status sat_adjacency_build(const sat_mesh *mesh, sat_adjacency *r_adj, sat_error *err) {
  if (!r_adj) return sat_fail(err, SAT_ERROR_ARGUMENT, "transfer", -1, "adjacency: the output is missing (NULL)");
  memset(r_adj, 0, sizeof *r_adj);
  if (!mesh || (mesh->vertex_count > 0 && !mesh->positions) || (mesh->triangle_count > 0 && !mesh->triangles))
    return sat_fail(err, SAT_ERROR_ARGUMENT, "transfer", -1, "adjacency: the mesh or one of its arrays is missing");
  if (mesh->vertex_count > (size_t)INT32_MAX)
    return sat_fail(err, SAT_ERROR_ARGUMENT, "transfer", -1, "adjacency: %zu vertices exceed 32-bit indices",
                    mesh->vertex_count);
  const size_t n = mesh->vertex_count, nf = mesh->triangle_count;
  sat_status st = SAT_OK;
  size_t *ptr = NULL, *fill = NULL;
  int32_t *raw = NULL, *col = NULL;

  for (size_t f = 0; f < nf; f++)
    for (int c = 0; c < 3; c++)
      if (mesh->triangles[3 * f + c] < 0 || (size_t)mesh->triangles[3 * f + c] >= n)
        return sat_fail(err, SAT_ERROR_ARGUMENT, "transfer", (long)f,
                        "triangle %zu refers to vertex %ld but the mesh has %zu vertices", f,
                        (long)mesh->triangles[3 * f + c], n);

  ptr = sat_calloc(n + 1, sizeof *ptr);
  fill = sat_calloc(n + 1, sizeof *fill);
  size_t raw_bytes;
  if (nf > SIZE_MAX / 6 || sat_mul_size(6 * nf, sizeof *raw, &raw_bytes) != 0) {
    st = sat_fail_oom(err, "transfer");
    goto cleanup;
  }
  raw = sat_malloc(raw_bytes);
  if (!ptr || !fill || !raw) {
    st = sat_fail_oom(err, "transfer");
    goto cleanup;
  }
  /* Each triangle corner sees its two neighbours in that triangle; duplicates (an interior edge is
   * seen from both of its triangles) are removed per row below. */
  for (size_t f = 0; f < nf; f++) {
    const int32_t *t = mesh->triangles + 3 * f;
    for (int c = 0; c < 3; c++) {
      int32_t a = t[c], b = t[(c + 1) % 3];
      if (a == b) continue;
      fill[a + 1]++;
      fill[b + 1]++;
    }
  }
  for (size_t v = 0; v < n; v++) fill[v + 1] += fill[v];
  for (size_t f = 0; f < nf; f++) {
    const int32_t *t = mesh->triangles + 3 * f;
    for (int c = 0; c < 3; c++) {
      int32_t a = t[c], b = t[(c + 1) % 3];
      if (a == b) continue;
      raw[fill[a]++] = b;
      raw[fill[b]++] = a;
    }
  }
  /* fill[v] is now the end of row v; its start is fill[v - 1] (0 for v = 0). */
  size_t total = 0, begin = 0;
  for (size_t v = 0; v < n; v++) {
    size_t end = fill[v], m = end - begin;
    int32_t *row = raw + begin;
    if (m <= 32)
      sort_small(row, m);
    else
      qsort(row, m, sizeof *row, cmp_int32);
    size_t u = 0;
    for (size_t i = 0; i < m; i++)
      if (u == 0 || row[i] != row[u - 1]) row[u++] = row[i];
    /* compact in place: rows only move towards the front */
    memmove(raw + total, row, u * sizeof *row);
    ptr[v] = total;
    total += u;
    begin = end;
  }
  ptr[n] = total;
  col = sat_malloc(total * sizeof *col);
  if (!col) {
    st = sat_fail_oom(err, "transfer");
    goto cleanup;
  }
  memcpy(col, raw, total * sizeof *col);
  r_adj->vertex_count = n;
  r_adj->ptr = ptr;
  r_adj->col = col;
  ptr = NULL;
  col = NULL;
cleanup:
  sat_free(ptr);
  sat_free(fill);
  sat_free(raw);
  sat_free(col);
  return st;
}

void sat_adjacency_free(sat_adjacency *adj) {
  if (!adj) return;
  sat_free(adj->ptr);
  sat_free(adj->col);
  memset(adj, 0, sizeof *adj);
}

/* ------------------------------------------------------------------------------------------------
 * Spacing and areas
 * --------------------------------------------------------------------------------------------- */

sat_status sat_mesh_spacing(const sat_mesh *mesh, double *r_spacing, sat_error *err) {
  if (!r_spacing) return sat_fail(err, SAT_ERROR_ARGUMENT, "transfer", -1, "mesh spacing: the output is missing");
  *r_spacing = 0.0;
  if (!mesh || (mesh->vertex_count > 0 && !mesh->positions))
    return sat_fail(err, SAT_ERROR_ARGUMENT, "transfer", -1, "mesh spacing: the mesh or its positions are missing");
  const size_t n = mesh->vertex_count;
  double sum = 0.0;
  size_t terms = 0;
  if (mesh->triangle_count == 0 || !mesh->triangles) {
    /* SPEC §8: mean distance to the 6 nearest other points */
    if (n < 2) return SAT_OK;
    const size_t k = n - 1 < 6 ? n - 1 : 6;
    sat_kdtree *tree = NULL;
    sat_status st = sat_kdtree_create(mesh->positions, n, &tree, err);
    if (st != SAT_OK) return st;
    int32_t idx[7];
    double d2[7];
    for (size_t i = 0; i < n; i++) {
      size_t got = sat_kdtree_knn(tree, mesh->positions + 3 * i, k + 1, idx, d2);
      size_t used = 0;
      for (size_t j = 0; j < got && used < k; j++) {
        if ((size_t)idx[j] == i) continue; /* the query point itself */
        sum += sqrt(d2[j]);
        used++;
      }
      terms += used;
    }
    sat_kdtree_free(tree);
  } else {
    sat_adjacency adj;
    sat_status st = sat_adjacency_build(mesh, &adj, err);
    if (st != SAT_OK) return st;
    for (size_t v = 0; v < adj.vertex_count; v++)
      for (size_t e = adj.ptr[v]; e < adj.ptr[v + 1]; e++)
        if ((size_t)adj.col[e] > v) { /* each undirected edge once */
          sum += sat_v3_dist(mesh->positions + 3 * v, mesh->positions + 3 * (size_t)adj.col[e]);
          terms++;
        }
    sat_adjacency_free(&adj);
  }
  *r_spacing = terms ? sum / (double)terms : 0.0;
  return SAT_OK;
}

double sat_mean_spacing(const sat_mesh *mesh) {
  double h = 0.0;
  return sat_mesh_spacing(mesh, &h, NULL) == SAT_OK ? h : 0.0;
}

sat_status sat_vertex_areas(const sat_mesh *mesh, double *r_area) {
  if (!mesh || !r_area || (mesh->vertex_count > 0 && !mesh->positions)) return SAT_ERROR_ARGUMENT;
  const size_t n = mesh->vertex_count;
  if (mesh->triangle_count == 0 || !mesh->triangles) {
    /* SPEC §8: a disk holding about 8 points, A_i = pi d_8(i)^2 / 8. */
    if (n < 2) {
      for (size_t i = 0; i < n; i++) r_area[i] = 0.0;
      return SAT_OK;
    }
    sat_kdtree *tree = NULL;
    if (sat_kdtree_create(mesh->positions, n, &tree, NULL) != SAT_OK) return SAT_ERROR_OUT_OF_MEMORY;
    const size_t k = n - 1 < 8 ? n - 1 : 8;
    int32_t idx[9];
    double d2[9];
    for (size_t i = 0; i < n; i++) {
      size_t got = sat_kdtree_knn(tree, mesh->positions + 3 * i, k + 1, idx, d2);
      double dk2 = 0.0;
      size_t used = 0;
      for (size_t j = 0; j < got && used < k; j++) {
        if ((size_t)idx[j] == i) continue;
        dk2 = d2[j];
        used++;
      }
      r_area[i] = PI * dk2 / 8.0;
    }
    sat_kdtree_free(tree);
    return SAT_OK;
  }
  for (size_t i = 0; i < n; i++) r_area[i] = 0.0;
  for (size_t f = 0; f < mesh->triangle_count; f++) {
    const int32_t *t = mesh->triangles + 3 * f;
    if (t[0] < 0 || t[1] < 0 || t[2] < 0 || (size_t)t[0] >= n || (size_t)t[1] >= n || (size_t)t[2] >= n) continue;
    double e1[3], e2[3], c[3];
    sat_v3_sub(e1, mesh->positions + 3 * (size_t)t[1], mesh->positions + 3 * (size_t)t[0]);
    sat_v3_sub(e2, mesh->positions + 3 * (size_t)t[2], mesh->positions + 3 * (size_t)t[0]);
    sat_v3_cross(c, e1, e2);
    const double third = sat_v3_length(c) / 6.0; /* (1/2 |e1 x e2|) / 3 */
    r_area[t[0]] += third;
    r_area[t[1]] += third;
    r_area[t[2]] += third;
  }
  return SAT_OK;
}

/*
 * regions.c — regions that follow the surface (issue #14; not in the paper, which uses a Euclidean
 * radius and hand-placed planes, SPEC §2.4):
 *  - a graph over a mesh (its edges) or a point cloud (the symmetrized 8-nearest-neighbour graph,
 *    SPEC §8), with edge lengths and connected components;
 *  - surface distances from each stroke by Dijkstra over that graph. A stroke starts from its feet on
 *    the surface: each processed stroke point p_j finds its nearest vertex (distance r_j, 0 for a
 *    stroke drawn on the surface, the part's local thickness for one drawn inside), and every vertex
 *    reached from that vertex inside the ball |x - p_j| <= 1.1 r_j + h/2 starts at max(0, |x - p_j| -
 *    r_j). On the surface this is the exact Euclidean distance to the stroke point; inside a limb it
 *    seeds the whole cross-section ring. The ball is walked through the graph from the nearest vertex,
 *    so a second limb inside the ball but not joined to it there never becomes a seed;
 *  - a geodesic Voronoi split between the strokes: every vertex goes to the stroke with the smallest
 *    distance d_min (ties to the lower stroke index); stroke k's region also holds the vertices with
 *    d_k - d_min < b (b = min(b_k, b_label), the blend band), where its blend weight
 *    phi = (1 - u^2)^2, u = (d_k - d_min) / b, falls from 1 at the Voronoi border to 0 at the band's
 *    edge; a source region reaches a margin further (its MVC cage covers its target region's border);
 *    the per-stroke Dijkstra stops at d_k >= d_min + extent, which is exact: on a shortest path to v,
 *    d_k - d_min only grows (triangle inequality);
 *  - filling: target vertices no region covers follow their covered neighbours by a harmonic
 *    extension of the displacements (graph Laplacian with 1/length weights, Dirichlet data on the
 *    covered vertices; factored once, three back-substitutions per frame), and a component without
 *    any covered vertex follows the nearest covered component rigidly (Kabsch fit of its 32 nearest
 *    covered vertices, polar decomposition, SPEC §5.3).
 */
#include "sat_internal.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#define CLOUD_K 8
#define RIGID_ANCHORS 32

/* ------------------------------------------------------------------------------------------------
 * Graph
 * --------------------------------------------------------------------------------------------- */

void sat_graph_free(sat_graph *g) {
  if (!g) return;
  sat_free(g->ptr);
  sat_free(g->col);
  sat_free(g->len);
  sat_free(g->component);
  sat_free(g->component_size);
  memset(g, 0, sizeof *g);
}

static int cmp_i32(const void *a, const void *b) {
  const int32_t x = *(const int32_t *)a, y = *(const int32_t *)b;
  return (x > y) - (x < y);
}

/* Symmetric CSR from the k-NN lists of a cloud: each directed pair stored both ways, rows sorted,
 * duplicates removed. */
static sat_status cloud_graph(const double *X, size_t n, const sat_kdtree *tree, sat_graph *g, sat_error *err) {
  const size_t k = n - 1 < CLOUD_K ? n - 1 : CLOUD_K;
  sat_status st = SAT_OK;
  int32_t *nn = sat_malloc((k + 1) * sizeof *nn), *raw = NULL;
  size_t *count = sat_calloc(n + 1, sizeof *count), *fill = NULL;
  if (!nn || !count) goto oom;
  raw = sat_malloc((2 * n * k + 1) * sizeof *raw);
  if (!raw) goto oom;
  /* pass 1: neighbours of v (excluding v) into raw[v*k ..] */
  for (size_t v = 0; v < n; v++) {
    size_t got = sat_kdtree_knn(tree, X + 3 * v, k + 1, nn, NULL), m = 0;
    for (size_t i = 0; i < got && m < k; i++)
      if ((size_t)nn[i] != v) raw[v * k + m++] = nn[i];
    for (; m < k; m++) raw[v * k + m] = -1;
    for (size_t i = 0; i < k; i++)
      if (raw[v * k + i] >= 0) {
        count[v + 1]++;
        count[(size_t)raw[v * k + i] + 1]++;
      }
  }
  for (size_t v = 0; v < n; v++) count[v + 1] += count[v];
  fill = sat_malloc((n + 1) * sizeof *fill);
  g->col = sat_malloc((count[n] + 1) * sizeof *g->col);
  if (!fill || !g->col) goto oom;
  memcpy(fill, count, (n + 1) * sizeof *fill);
  for (size_t v = 0; v < n; v++)
    for (size_t i = 0; i < k; i++) {
      const int32_t u = raw[v * k + i];
      if (u < 0) continue;
      g->col[fill[v]++] = u;
      g->col[fill[u]++] = (int32_t)v;
    }
  g->ptr = sat_malloc((n + 1) * sizeof *g->ptr);
  if (!g->ptr) goto oom;
  size_t w = 0;
  g->ptr[0] = 0;
  for (size_t v = 0; v < n; v++) {
    int32_t *row = g->col + count[v];
    const size_t len = count[v + 1] - count[v];
    qsort(row, len, sizeof *row, cmp_i32);
    for (size_t i = 0; i < len; i++)
      if (i == 0 || row[i] != row[i - 1]) g->col[w++] = row[i];
    g->ptr[v + 1] = w;
  }
  goto done;
oom:
  st = sat_fail_oom(err, "regions");
done:
  sat_free(nn);
  sat_free(raw);
  sat_free(count);
  sat_free(fill);
  return st;
}

sat_status sat_graph_build(const sat_mesh *mesh, const sat_kdtree *tree, sat_graph *r, sat_error *err) {
  memset(r, 0, sizeof *r);
  const size_t n = mesh->vertex_count;
  sat_status st = SAT_OK;
  r->n = n;
  if (mesh->triangles && mesh->triangle_count) {
    sat_adjacency adj;
    st = sat_adjacency_build(mesh, &adj, err);
    if (st != SAT_OK) return st;
    r->ptr = adj.ptr;
    r->col = adj.col;
  } else {
    if (!tree || n < 2) return sat_fail(err, SAT_ERROR_ARGUMENT, "regions", -1, "regions: a point cloud needs a kd-tree");
    st = cloud_graph(mesh->positions, n, tree, r, err);
    if (st != SAT_OK) {
      sat_graph_free(r);
      return st;
    }
  }
  const size_t m = r->ptr[n];
  r->len = sat_malloc((m + 1) * sizeof *r->len);
  r->component = sat_malloc((n + 1) * sizeof *r->component);
  int32_t *queue = sat_malloc((n + 1) * sizeof *queue);
  if (!r->len || !r->component || !queue) {
    sat_free(queue);
    sat_graph_free(r);
    return sat_fail_oom(err, "regions");
  }
  double sum = 0.0;
  for (size_t v = 0; v < n; v++)
    for (size_t e = r->ptr[v]; e < r->ptr[v + 1]; e++) {
      r->len[e] = sat_v3_dist(mesh->positions + 3 * v, mesh->positions + 3 * (size_t)r->col[e]);
      sum += r->len[e];
    }
  r->spacing = m ? sum / (double)m : 0.0;
  /* components by breadth-first search, numbered in the order of their lowest vertex */
  for (size_t v = 0; v < n; v++) r->component[v] = -1;
  size_t c = 0;
  for (size_t s = 0; s < n; s++) {
    if (r->component[s] >= 0) continue;
    size_t head = 0, tail = 0;
    queue[tail++] = (int32_t)s;
    r->component[s] = (int32_t)c;
    while (head < tail) {
      const int32_t v = queue[head++];
      for (size_t e = r->ptr[v]; e < r->ptr[v + 1]; e++) {
        const int32_t u = r->col[e];
        if (r->component[u] < 0) {
          r->component[u] = (int32_t)c;
          queue[tail++] = u;
        }
      }
    }
    c++;
  }
  r->component_count = c;
  r->component_size = sat_calloc(c ? c : 1, sizeof *r->component_size);
  sat_free(queue);
  if (!r->component_size) {
    sat_graph_free(r);
    return sat_fail_oom(err, "regions");
  }
  for (size_t v = 0; v < n; v++) r->component_size[r->component[v]]++;
  return SAT_OK;
}

/* ------------------------------------------------------------------------------------------------
 * Dijkstra with a binary heap (lazy deletion: stale entries are skipped when popped)
 * --------------------------------------------------------------------------------------------- */

typedef struct heap {
  double *key;
  int32_t *vertex;
  size_t size, capacity;
} heap;

static int heap_push(heap *h, double key, int32_t v) {
  if (h->size == h->capacity) {
    const size_t cap = h->capacity ? 2 * h->capacity : 1024;
    double *k = sat_realloc(h->key, cap * sizeof *k);
    if (!k) return -1;
    h->key = k;
    int32_t *x = sat_realloc(h->vertex, cap * sizeof *x);
    if (!x) return -1;
    h->vertex = x;
    h->capacity = cap;
  }
  size_t i = h->size++;
  while (i > 0) {
    const size_t p = (i - 1) / 2;
    if (!(key < h->key[p])) break;
    h->key[i] = h->key[p];
    h->vertex[i] = h->vertex[p];
    i = p;
  }
  h->key[i] = key;
  h->vertex[i] = v;
  return 0;
}

static void heap_pop(heap *h, double *r_key, int32_t *r_v) {
  *r_key = h->key[0];
  *r_v = h->vertex[0];
  const double key = h->key[--h->size];
  const int32_t v = h->vertex[h->size];
  size_t i = 0;
  for (;;) {
    size_t c = 2 * i + 1;
    if (c >= h->size) break;
    if (c + 1 < h->size && h->key[c + 1] < h->key[c]) c++;
    if (!(h->key[c] < key)) break;
    h->key[i] = h->key[c];
    h->vertex[i] = h->vertex[c];
    i = c;
  }
  if (h->size > 0) {
    h->key[i] = key;
    h->vertex[i] = v;
  }
}

/* ------------------------------------------------------------------------------------------------
 * Seeds: a stroke's feet on the surface
 * --------------------------------------------------------------------------------------------- */

typedef struct seed_list {
  int32_t *vertex;
  double *d0;
  size_t count, capacity;
} seed_list;

static int seed_add(seed_list *s, int32_t v, double d) {
  if (s->count == s->capacity) {
    const size_t cap = s->capacity ? 2 * s->capacity : 256;
    int32_t *a = sat_realloc(s->vertex, cap * sizeof *a);
    if (!a) return -1;
    s->vertex = a;
    double *b = sat_realloc(s->d0, cap * sizeof *b);
    if (!b) return -1;
    s->d0 = b;
    s->capacity = cap;
  }
  s->vertex[s->count] = v;
  s->d0[s->count] = d;
  s->count++;
  return 0;
}

/* The seeds of one stroke (see the file comment). stamp/queue: n entries of scratch; stamp values
 * are unique per stroke point (*stamp_next). r_component: the component of the nearest vertex of
 * the stroke's middle point. */
static int stroke_seeds(const sat_graph *g, const double *X, const sat_kdtree *tree, const sat_polyline *line,
                        int32_t *stamp, int32_t *stamp_next, int32_t *queue, seed_list *out, int32_t *r_component) {
  const double h = g->spacing;
  out->count = 0;
  for (size_t j = 0; j < line->count; j++) {
    const double *p = line->points + 3 * j;
    int32_t v0;
    double d2;
    if (sat_kdtree_knn(tree, p, 1, &v0, &d2) != 1) continue;
    if (j == line->count / 2) *r_component = g->component[v0];
    const double rj = sqrt(d2), ball = 1.1 * rj + 0.5 * h;
    const int32_t mark = (*stamp_next)++;
    size_t head = 0, tail = 0;
    queue[tail++] = v0;
    stamp[v0] = mark;
    while (head < tail) {
      const int32_t v = queue[head++];
      const double dv = sat_v3_dist(X + 3 * (size_t)v, p);
      if (seed_add(out, v, fmax(0.0, dv - rj)) < 0) return -1;
      for (size_t e = g->ptr[v]; e < g->ptr[v + 1]; e++) {
        const int32_t u = g->col[e];
        if (stamp[u] == mark) continue;
        stamp[u] = mark;
        if (sat_v3_dist(X + 3 * (size_t)u, p) <= ball) queue[tail++] = u;
      }
    }
  }
  return 0;
}

/* ------------------------------------------------------------------------------------------------
 * The split
 * --------------------------------------------------------------------------------------------- */

void sat_split_free(sat_split *s) {
  if (!s) return;
  sat_free(s->ptr);
  sat_free(s->vertex);
  sat_free(s->blend);
  sat_free(s->label);
  sat_free(s->dmin);
  sat_free(s->stroke_component);
  memset(s, 0, sizeof *s);
}

/* Multi-source Dijkstra from every stroke's seeds at once: r->dmin, the surface distance to the
 * nearest stroke, and r->label, which stroke that is (the geodesic Voronoi cells). -1: out of memory. */
static int voronoi_labels(const sat_graph *g, const seed_list *seeds, size_t count, sat_split *r, heap *h) {
  for (size_t k = 0; k < count; k++)
    for (size_t i = 0; i < seeds[k].count; i++) {
      const int32_t v = seeds[k].vertex[i];
      const double d = seeds[k].d0[i];
      if (d < r->dmin[v]) {
        r->dmin[v] = d;
        r->label[v] = (int32_t)k;
        if (heap_push(h, d, v) < 0) return -1;
      }
    }
  while (h->size) {
    double d;
    int32_t v;
    heap_pop(h, &d, &v);
    if (d > r->dmin[v]) continue;
    for (size_t e = g->ptr[v]; e < g->ptr[v + 1]; e++) {
      const int32_t u = g->col[e];
      const double nd = d + g->len[e];
      if (nd < r->dmin[u]) {
        r->dmin[u] = nd;
        r->label[u] = r->label[v];
        if (heap_push(h, nd, u) < 0) return -1;
      }
    }
  }
  return 0;
}

/* Stroke k's own distances d_k from its seeds, pruned where d_k >= d_min + extent outside its
 * Voronoi cell; the vertices reached go to touched (*r_nt of them), their d_k to dk. -1: out of memory. */
static int stroke_distances(const sat_graph *g, const seed_list *seed, int32_t k, double extent, const sat_split *r,
                            double *dk, int32_t *touched, size_t *r_nt, heap *h) {
  h->size = 0;
  for (size_t i = 0; i < seed->count; i++) {
    const int32_t v = seed->vertex[i];
    const double d = seed->d0[i];
    if (!(d < r->dmin[v] + extent) && r->label[v] != k) continue;
    if (d < dk[v]) {
      if (dk[v] == INFINITY) touched[(*r_nt)++] = v;
      dk[v] = d;
      if (heap_push(h, d, v) < 0) return -1;
    }
  }
  while (h->size) {
    double d;
    int32_t v;
    heap_pop(h, &d, &v);
    if (d > dk[v]) continue;
    for (size_t e = g->ptr[v]; e < g->ptr[v + 1]; e++) {
      const int32_t u = g->col[e];
      const double nd = d + g->len[e];
      if (nd < dk[u] && (nd < r->dmin[u] + extent || r->label[u] == k)) {
        if (dk[u] == INFINITY) touched[(*r_nt)++] = u;
        dk[u] = nd;
        if (heap_push(h, nd, u) < 0) return -1;
      }
    }
  }
  return 0;
}

sat_status sat_split_compute(const sat_graph *g, const double *X, const sat_kdtree *tree,
                             const sat_split_stroke *strokes, size_t count, sat_split *r, sat_error *err) {
  memset(r, 0, sizeof *r);
  const size_t n = g->n;
  sat_status st = SAT_OK;
  seed_list *seeds = sat_calloc(count ? count : 1, sizeof *seeds);
  int32_t *stamp = sat_malloc((n + 1) * sizeof *stamp), *queue = sat_malloc((n + 1) * sizeof *queue);
  double *dk = sat_malloc((n + 1) * sizeof *dk);
  int32_t *touched = sat_malloc((n + 1) * sizeof *touched);
  heap h = {0};
  r->stroke_count = count;
  r->n = n;
  r->label = sat_malloc((n + 1) * sizeof *r->label);
  r->dmin = sat_malloc((n + 1) * sizeof *r->dmin);
  r->ptr = sat_calloc(count + 1, sizeof *r->ptr);
  r->stroke_component = sat_malloc((count + 1) * sizeof *r->stroke_component);
  size_t cap = 0;
  if (!seeds || !stamp || !queue || !dk || !touched || !r->label || !r->dmin || !r->ptr ||
      !r->stroke_component)
    goto oom;
  for (size_t v = 0; v < n; v++) {
    stamp[v] = -1;
    r->label[v] = -1;
    r->dmin[v] = INFINITY;
    dk[v] = INFINITY;
  }
  int32_t stamp_next = 0;
  for (size_t k = 0; k < count; k++) {
    r->stroke_component[k] = -1;
    if (stroke_seeds(g, X, tree, &strokes[k].line, stamp, &stamp_next, queue, &seeds[k], &r->stroke_component[k]) < 0)
      goto oom;
  }

  /* all strokes at once: d_min and the Voronoi label */
  if (voronoi_labels(g, seeds, count, r, &h) < 0) goto oom;

  /* per stroke, pruned at d_k >= d_min + extent: membership and blend weights */
  for (size_t k = 0; k < count; k++) {
    const double extent = strokes[k].extent, band = strokes[k].band;
    const int source_side = extent > band;
    size_t nt = 0;
    if (stroke_distances(g, &seeds[k], (int32_t)k, extent, r, dk, touched, &nt, &h) < 0) goto oom;
    qsort(touched, nt, sizeof *touched, cmp_i32);
    if (r->ptr[k] + nt > cap) {
      size_t want = 2 * cap > r->ptr[k] + nt ? 2 * cap : r->ptr[k] + nt;
      int32_t *a = sat_realloc(r->vertex, want * sizeof *a);
      if (!a) goto oom;
      r->vertex = a;
      double *bl = sat_realloc(r->blend, want * sizeof *bl);
      if (!bl) goto oom;
      r->blend = bl;
      cap = want;
    }
    size_t m = r->ptr[k];
    for (size_t i = 0; i < nt; i++) {
      const int32_t v = touched[i];
      double phi = 1.0; /* the Voronoi cell itself, whatever rounding did to d_k there */
      if (r->label[v] != (int32_t)k) {
        const double b = fmin(band, strokes[r->label[v]].band);
        const double u = b > 0.0 ? (dk[v] - r->dmin[v]) / b : INFINITY;
        phi = u < 1.0 ? (1.0 - u * u) * (1.0 - u * u) : 0.0;
      }
      dk[v] = INFINITY;
      /* a target region ends where its weight does; a source region reaches its margin */
      if (phi == 0.0 && !source_side) continue;
      r->vertex[m] = v;
      r->blend[m] = phi;
      m++;
    }
    r->ptr[k + 1] = m;
  }
  goto done;
oom:
  st = sat_fail_oom(err, "regions");
  sat_split_free(r);
done:
  if (seeds)
    for (size_t k = 0; k < count; k++) {
      sat_free(seeds[k].vertex);
      sat_free(seeds[k].d0);
    }
  sat_free(seeds);
  sat_free(stamp);
  sat_free(queue);
  sat_free(dk);
  sat_free(touched);
  sat_free(h.key);
  sat_free(h.vertex);
  return st;
}

/* ------------------------------------------------------------------------------------------------
 * Feet of the members, with the optional radius and plane overrides (today's meaning, SPEC §2.4)
 * --------------------------------------------------------------------------------------------- */

static int sign_of(double x) { return (x > 0.0) - (x < 0.0); }

size_t sat_region_restrict(const double *X, size_t n, const sat_polyline *line, double radius, const sat_plane *planes,
                           size_t plane_count, uint8_t *mask, double *r_l, double *r_foot, double *r_max_distance) {
  size_t count = 0;
  double dmax = 0.0;
  for (size_t v = 0; v < n; v++) {
    if (!mask[v]) continue;
    const double *x = X + 3 * v;
    sat_foot f;
    sat_polyline_nearest(line, x, &f);
    int keep = !(radius > 0.0) || f.distance < radius;
    for (size_t p = 0; p < plane_count && keep; p++) {
      double dv[3], df[3];
      sat_v3_sub(dv, x, planes[p].point);
      sat_v3_sub(df, f.foot, planes[p].point);
      keep = sign_of(sat_v3_dot(planes[p].normal, dv)) == sign_of(sat_v3_dot(planes[p].normal, df));
    }
    if (!keep) {
      mask[v] = 0;
      continue;
    }
    r_l[v] = f.l;
    if (r_foot) memcpy(r_foot + 3 * v, f.foot, 3 * sizeof(double));
    if (f.distance > dmax) dmax = f.distance;
    count++;
  }
  if (r_max_distance) *r_max_distance = dmax;
  return count;
}

/* ------------------------------------------------------------------------------------------------
 * Filling the uncovered vertices
 * --------------------------------------------------------------------------------------------- */

typedef struct rigid_group {
  int32_t component;      /* the unreached component */
  int32_t follows;        /* the component of its anchors */
  size_t anchor_count;
  int32_t anchors[RIGID_ANCHORS];
} rigid_group;

struct sat_fill {
  size_t n;
  const sat_graph *graph; /* borrowed: lives as long as the transfer */
  /* harmonic part */
  size_t unknown_count;
  int32_t *unknown;       /* vertex of each unknown */
  int32_t *index;         /* n: unknown index of a vertex, -1 otherwise */
  uint8_t *covered;       /* n */
  sat_factor *factor;
  double *rhs, *sol;      /* 3 x unknown_count */
  /* rigid part */
  size_t group_count;
  rigid_group *groups;
  int32_t *rigid_vertex_group; /* n: group of an unreached vertex, -1 otherwise */
  sat_fill_stats stats;
};

void sat_fill_free(sat_fill *f) {
  if (!f) return;
  sat_free(f->unknown);
  sat_free(f->index);
  sat_free(f->covered);
  sat_factor_free(f->factor);
  sat_free(f->rhs);
  sat_free(f->sol);
  sat_free(f->groups);
  sat_free(f->rigid_vertex_group);
  sat_free(f);
}

const sat_fill_stats *sat_fill_get_stats(const sat_fill *f) { return &f->stats; }

/* The harmonic part of the fill: the Laplacian over the uncovered vertices (edge weights 1 / len),
 * factored once; its right-hand side and solution buffers. */
static sat_status fill_harmonic(sat_fill *f, const sat_graph *g, sat_error *err) {
  sat_status st = SAT_OK;
  int32_t *ti = NULL, *tj = NULL;
  double *tx = NULL;
  sat_csc L = {0};
  size_t nz = 0;
  for (size_t i = 0; i < f->unknown_count; i++) {
    const int32_t v = f->unknown[i];
    nz += 1 + (g->ptr[v + 1] - g->ptr[v]);
  }
  ti = sat_malloc(nz * sizeof *ti);
  tj = sat_malloc(nz * sizeof *tj);
  tx = sat_malloc(nz * sizeof *tx);
  f->rhs = sat_malloc(3 * f->unknown_count * sizeof *f->rhs);
  f->sol = sat_malloc(3 * f->unknown_count * sizeof *f->sol);
  if (!ti || !tj || !tx || !f->rhs || !f->sol) {
    st = sat_fail_oom(err, "regions");
    goto cleanup;
  }
  size_t z = 0;
  for (size_t i = 0; i < f->unknown_count; i++) {
    const int32_t v = f->unknown[i];
    double diag = 0.0;
    for (size_t e = g->ptr[v]; e < g->ptr[v + 1]; e++) {
      const int32_t u = g->col[e];
      const double w = g->len[e] > 0.0 ? 1.0 / g->len[e] : 0.0;
      diag += w;
      if (f->index[u] >= 0) {
        ti[z] = (int32_t)i;
        tj[z] = f->index[u];
        tx[z] = -w;
        z++;
      }
    }
    ti[z] = tj[z] = (int32_t)i;
    tx[z] = diag > 0.0 ? diag : 1.0;
    z++;
  }
  st = sat_csc_from_triplets(f->unknown_count, ti, tj, tx, z, &L, err);
  if (st != SAT_OK) goto cleanup;
  st = sat_factor_create(&L, SAT_SOLVER_CHOLMOD, &f->factor, err);
  if (st != SAT_OK) goto cleanup;
cleanup:
  sat_free(ti);
  sat_free(tj);
  sat_free(tx);
  sat_csc_free(&L);
  return st;
}

/* The rigid part of the fill: for each group (a component no region reaches), the nearest covered
 * vertex over all its vertices, the component that one lies in, and up to RIGID_ANCHORS covered
 * anchors of that component near it. 0, or -1 when out of memory. */
static int rigid_anchors(sat_fill *f, const sat_graph *g, const double *X, const sat_kdtree *cov_tree,
                         const int32_t *cov_index, const int32_t *comp_group) {
  const size_t n = g->n;
  /* nearest covered vertex of each group over all its vertices */
  double *best = sat_malloc(f->group_count * sizeof *best);
  int32_t *best_v = sat_malloc(f->group_count * sizeof *best_v);
  if (!best || !best_v) {
    sat_free(best);
    sat_free(best_v);
    return -1;
  }
  for (size_t i = 0; i < f->group_count; i++) {
    best[i] = INFINITY;
    best_v[i] = -1;
  }
  for (size_t v = 0; v < n; v++) {
    const int32_t grp = comp_group[g->component[v]];
    if (grp < 0) continue;
    f->rigid_vertex_group[v] = grp;
    int32_t q;
    double d2;
    if (sat_kdtree_knn(cov_tree, X + 3 * v, 1, &q, &d2) == 1 && d2 < best[grp]) {
      best[grp] = d2;
      best_v[grp] = cov_index[q];
    }
    f->stats.rigid_vertices++;
  }
  int32_t nn[2 * RIGID_ANCHORS];
  for (size_t i = 0; i < f->group_count; i++) {
    rigid_group *gr = &f->groups[i];
    const int32_t a = best_v[i];
    gr->follows = g->component[a];
    const size_t got = sat_kdtree_knn(cov_tree, X + 3 * (size_t)a, 2 * RIGID_ANCHORS, nn, NULL);
    for (size_t j = 0; j < got && gr->anchor_count < RIGID_ANCHORS; j++)
      if (g->component[cov_index[nn[j]]] == gr->follows) gr->anchors[gr->anchor_count++] = cov_index[nn[j]];
  }
  sat_free(best);
  sat_free(best_v);
  return 0;
}

sat_status sat_fill_create(const sat_graph *g, const double *X, const uint8_t *covered, sat_fill **r_fill,
                           sat_error *err) {
  *r_fill = NULL;
  const size_t n = g->n, nc = g->component_count;
  sat_status st = SAT_OK;
  sat_fill *f = sat_calloc(1, sizeof *f);
  size_t *comp_covered = sat_calloc(nc + 1, sizeof *comp_covered);
  int32_t *cov_index = NULL, *comp_group = NULL;
  double *cov_pos = NULL;
  sat_kdtree *cov_tree = NULL;
  if (!f || !comp_covered) goto oom;
  f->n = n;
  f->graph = g;
  f->index = sat_malloc((n + 1) * sizeof *f->index);
  f->covered = sat_malloc(n + 1);
  f->rigid_vertex_group = sat_malloc((n + 1) * sizeof *f->rigid_vertex_group);
  f->unknown = sat_malloc((n + 1) * sizeof *f->unknown);
  comp_group = sat_malloc((nc + 1) * sizeof *comp_group);
  if (!f->index || !f->covered || !f->rigid_vertex_group || !f->unknown || !comp_group) goto oom;
  memcpy(f->covered, covered, n);
  size_t covered_count = 0;
  for (size_t v = 0; v < n; v++)
    if (covered[v]) {
      comp_covered[g->component[v]]++;
      covered_count++;
    }
  f->stats.component_count = nc;
  for (size_t v = 0; v < n; v++) {
    f->index[v] = -1;
    f->rigid_vertex_group[v] = -1;
    if (!covered[v] && comp_covered[g->component[v]]) {
      f->index[v] = (int32_t)f->unknown_count;
      f->unknown[f->unknown_count++] = (int32_t)v;
    }
  }
  f->stats.harmonic_vertices = f->unknown_count;

  /* harmonic: L_UU d_U = -L_UC d_C with L = sum over edges of (d_u - d_w) / len */
  if (f->unknown_count && (st = fill_harmonic(f, g, err)) != SAT_OK) goto fail;

  /* rigid: components with no covered vertex follow the nearest covered component */
  for (size_t c = 0; c < nc; c++) comp_group[c] = -1;
  for (size_t c = 0; c < nc; c++)
    if (!comp_covered[c]) f->group_count++;
  if (f->group_count && covered_count) {
    f->groups = sat_calloc(f->group_count, sizeof *f->groups);
    cov_pos = sat_malloc(3 * covered_count * sizeof *cov_pos);
    cov_index = sat_malloc(covered_count * sizeof *cov_index);
    if (!f->groups || !cov_pos || !cov_index) goto oom;
    size_t m = 0;
    for (size_t v = 0; v < n; v++)
      if (covered[v]) {
        memcpy(cov_pos + 3 * m, X + 3 * v, 3 * sizeof(double));
        cov_index[m++] = (int32_t)v;
      }
    st = sat_kdtree_create(cov_pos, covered_count, &cov_tree, err);
    if (st != SAT_OK) goto fail;
    size_t gi = 0;
    for (size_t c = 0; c < nc; c++)
      if (!comp_covered[c]) {
        f->groups[gi].component = (int32_t)c;
        comp_group[c] = (int32_t)gi++;
      }
    if (rigid_anchors(f, g, X, cov_tree, cov_index, comp_group) != 0) goto oom;
    f->stats.rigid_components = f->group_count;
  } else {
    f->group_count = 0;
  }
  *r_fill = f;
  f = NULL;
  goto done;
oom:
  st = sat_fail_oom(err, "regions");
fail:
  sat_fill_free(f);
  f = NULL;
done:
  sat_free(comp_covered);
  sat_free(comp_group);
  sat_free(cov_pos);
  sat_free(cov_index);
  sat_kdtree_free(cov_tree);
  return st;
}

int32_t sat_fill_follows(const sat_fill *f, size_t component) {
  for (size_t i = 0; i < f->group_count; i++)
    if ((size_t)f->groups[i].component == component) return f->groups[i].follows;
  return -1;
}

sat_status sat_fill_apply(sat_fill *f, const double *base, double *vnew, sat_error *err) {
  const sat_graph *g = f->graph;
  const size_t m = f->unknown_count;
  if (m) {
    /* right-hand side: sum over covered neighbours w of d_w / len */
    for (size_t i = 0; i < m; i++) {
      const int32_t v = f->unknown[i];
      double s[3] = {0.0, 0.0, 0.0};
      for (size_t e = g->ptr[v]; e < g->ptr[v + 1]; e++) {
        const size_t u = (size_t)g->col[e];
        if (!f->covered[u] || !(g->len[e] > 0.0)) continue;
        const double w = 1.0 / g->len[e];
        for (int c = 0; c < 3; c++) s[c] += w * (vnew[3 * u + c] - base[3 * u + c]);
      }
      for (int c = 0; c < 3; c++) f->rhs[(size_t)c * m + i] = s[c];
    }
    sat_status st = sat_factor_solve(f->factor, f->rhs, f->sol, 3, err);
    if (st != SAT_OK) return st;
    for (size_t i = 0; i < m; i++) {
      const size_t v = (size_t)f->unknown[i];
      for (int c = 0; c < 3; c++) vnew[3 * v + c] = base[3 * v + c] + f->sol[(size_t)c * m + i];
    }
  }
  sat_fill_apply_rigid(f, base, vnew);
  return SAT_OK;
}

/* The rigid part alone: each unreached component takes the motion its anchors make from base to
 * vnew. The gradient transfer calls it on its solved positions (its own placement of the anchors),
 * so a loose piece no stroke reaches follows the nearest covered one as under MVC (#14). */
void sat_fill_apply_rigid(const sat_fill *f, const double *base, double *vnew) {
  for (size_t i = 0; i < f->group_count; i++) {
    const rigid_group *gr = &f->groups[i];
    if (!gr->anchor_count) continue;
    /* Kabsch: the rotation and translation that best take the anchors from base to vnew */
    double cb[3] = {0, 0, 0}, cn[3] = {0, 0, 0}, M[9] = {0}, R[9];
    for (size_t j = 0; j < gr->anchor_count; j++) {
      const size_t a = (size_t)gr->anchors[j];
      for (int c = 0; c < 3; c++) {
        cb[c] += base[3 * a + c];
        cn[c] += vnew[3 * a + c];
      }
    }
    for (int c = 0; c < 3; c++) {
      cb[c] /= (double)gr->anchor_count;
      cn[c] /= (double)gr->anchor_count;
    }
    for (size_t j = 0; j < gr->anchor_count; j++) {
      const size_t a = (size_t)gr->anchors[j];
      for (int r = 0; r < 3; r++)
        for (int c = 0; c < 3; c++) M[3 * r + c] += (vnew[3 * a + r] - cn[r]) * (base[3 * a + c] - cb[c]);
    }
    double fro = 0.0;
    for (int z = 0; z < 9; z++) fro += M[z] * M[z];
    if (fro > 0.0)
      sat_polar(M, 1, R, NULL);
    else
      for (int z = 0; z < 9; z++) R[z] = (z % 4) == 0 ? 1.0 : 0.0;
    for (size_t v = 0; v < f->n; v++) {
      if (f->rigid_vertex_group[v] != (int32_t)i) continue;
      double d[3];
      for (int c = 0; c < 3; c++) d[c] = base[3 * v + c] - cb[c];
      for (int r = 0; r < 3; r++) vnew[3 * v + r] = cn[r] + R[3 * r] * d[0] + R[3 * r + 1] * d[1] + R[3 * r + 2] * d[2];
    }
  }
}

/*
 * spatial.c — spatial search structures (SPEC §2.1, §5.1, §8, §9):
 *  - a kd-tree over points with exact k-nearest and radius queries (results sorted by distance, ties
 *    by index), used for point-cloud spacing, splat radii and the smoothing neighbourhoods a_v;
 *  - an AABB bounding volume hierarchy over triangles (median split) with the Möller–Trumbore
 *    ray/triangle test (Möller & Trumbore, "Fast, minimum storage ray-triangle intersection", 1997),
 *    returning every hit along the whole line, merged within 1e-7 x bbox diagonal (SPEC §2.1);
 *  - splat picking for point clouds (SPEC §8): points within rho = 1.5 x median 8-NN spacing of
 *    the line, sorted by depth and grouped into sheets split at gaps > 2 rho.
 *
 * Exactness of the kd-tree: each node keeps the bounding box of its points and the smallest original
 * index below it. The box lower bound is summed in the same order as the point distance and every
 * term is monotone in floating point, so it never exceeds the distance of a point inside; a node is
 * skipped only when it cannot hold a point that is closer, or equally close with a smaller index.
 * Splits order points by (coordinate, index), so duplicate-heavy inputs stay balanced and the index
 * bound prunes runs of equal points.
 */
#include "sat_internal.h"

#include <math.h>
#include <string.h>

/* points per leaf: measured on the gradient transfer's correspondence searches (24 nearest, and 16
 * nearest within a radius; 429k queries of horse -> camel with 30 pairs replayed): 12 -> 24 took
 * 0.89x the time; 32 no better */
#define KD_LEAF 24
#define BVH_LEAF 4
#define STACK_DEPTH 128
/* Raw hits (triangles) and splat points kept per query: the smallest depths are kept when a line
 * crosses more, which only matters for pathological inputs (many coincident sheets). */
#define RAW_HITS 256
#define SPLAT_HITS 2048

/* ------------------------------------------------------------------------------------------------
 * kd-tree
 * --------------------------------------------------------------------------------------------- */

typedef struct kd_node {
  double lo[3], hi[3];
  uint32_t begin, end;  /* range in the permuted arrays */
  int32_t left, right;  /* children, -1 for a leaf */
  int32_t min_index;    /* smallest original index in the subtree */
} kd_node;

struct sat_kdtree {
  size_t count;
  double *pts;          /* count x 3, permuted (leaf order) */
  int32_t *idx;         /* original index of each permuted point */
  kd_node *nodes;
  size_t node_count;
};

/* Build items: the coordinates (points, or triangle centroids) travel with their index, so
 * partitioning touches contiguous memory. */
typedef struct kd_item {
  double c[3];
  int32_t id;
} kd_item;

/* Quickselect (median-of-three pivot, Hoare partition) under the strict total order
 * (c[axis], id): afterwards a[nth] has rank nth, smaller items before it, larger after it. */
#define DEFINE_SELECT(NAME, TYPE)                                                                  \
  static inline int NAME##_less(const TYPE *x, const TYPE *y, int axis) {                          \
    return x->c[axis] < y->c[axis] || (x->c[axis] == y->c[axis] && x->id < y->id);                 \
  }                                                                                                \
  static void NAME(TYPE *a, size_t begin, size_t end, size_t nth, int axis) {                      \
    while (end - begin > 3) {                                                                      \
      size_t mid = begin + (end - begin) / 2;                                                      \
      const TYPE *x = &a[begin], *y = &a[mid], *z = &a[end - 1], *m;                               \
      if (NAME##_less(x, y, axis))                                                                 \
        m = NAME##_less(y, z, axis) ? y : (NAME##_less(x, z, axis) ? z : x);                       \
      else                                                                                         \
        m = NAME##_less(x, z, axis) ? x : (NAME##_less(y, z, axis) ? z : y);                       \
      const TYPE pivot = *m;                                                                       \
      size_t i = begin, j = end - 1;                                                               \
      for (;;) {                                                                                   \
        while (NAME##_less(&a[i], &pivot, axis)) i++;                                              \
        while (NAME##_less(&pivot, &a[j], axis)) j--;                                              \
        if (i >= j) break;                                                                         \
        TYPE tmp = a[i];                                                                           \
        a[i] = a[j];                                                                               \
        a[j] = tmp;                                                                                \
        i++;                                                                                       \
        j--;                                                                                       \
      }                                                                                            \
      /* [begin, j] <= pivot <= [j + 1, end), both sides non-empty */                              \
      if (nth <= j)                                                                                \
        end = j + 1;                                                                               \
      else                                                                                         \
        begin = j + 1;                                                                             \
    }                                                                                              \
    for (size_t i = begin + 1; i < end; i++) {                                                     \
      TYPE x = a[i];                                                                               \
      size_t k = i;                                                                                \
      while (k > begin && NAME##_less(&x, &a[k - 1], axis)) {                                      \
        a[k] = a[k - 1];                                                                           \
        k--;                                                                                       \
      }                                                                                            \
      a[k] = x;                                                                                    \
    }                                                                                              \
  }

DEFINE_SELECT(kd_select, kd_item)

typedef struct kd_build {
  kd_item *items;
  kd_node *nodes;
  size_t node_count;
} kd_build;

static int32_t kd_build_node(kd_build *b, size_t begin, size_t end) {
  const int32_t id = (int32_t)b->node_count++;
  kd_node *nd = &b->nodes[id];
  const kd_item *it = b->items;
  for (int a = 0; a < 3; a++) nd->lo[a] = nd->hi[a] = it[begin].c[a];
  int32_t mi = it[begin].id;
  for (size_t i = begin + 1; i < end; i++) {
    for (int a = 0; a < 3; a++) {
      if (it[i].c[a] < nd->lo[a]) nd->lo[a] = it[i].c[a];
      if (it[i].c[a] > nd->hi[a]) nd->hi[a] = it[i].c[a];
    }
    if (it[i].id < mi) mi = it[i].id;
  }
  nd->begin = (uint32_t)begin;
  nd->end = (uint32_t)end;
  nd->min_index = mi;
  nd->left = nd->right = -1;
  if (end - begin <= KD_LEAF) return id;
  int axis = 0;
  double ext = nd->hi[0] - nd->lo[0];
  for (int a = 1; a < 3; a++)
    if (nd->hi[a] - nd->lo[a] > ext) {
      ext = nd->hi[a] - nd->lo[a];
      axis = a;
    }
  const size_t mid = begin + (end - begin) / 2;
  kd_select(b->items, begin, end, mid, axis);
  int32_t left = kd_build_node(b, begin, mid);
  int32_t right = kd_build_node(b, mid, end);
  b->nodes[id].left = left;
  b->nodes[id].right = right;
  return id;
}

sat_status sat_kdtree_create(const double *points, size_t count, sat_kdtree **r_tree, sat_error *err) {
  if (!r_tree) return sat_fail(err, SAT_ERROR_ARGUMENT, "transfer", -1, "kd-tree: the output handle is missing");
  *r_tree = NULL;
  if (count > 0 && !points)
    return sat_fail(err, SAT_ERROR_ARGUMENT, "transfer", -1, "kd-tree: the %zu points are missing (NULL)", count);
  if (count > (size_t)INT32_MAX)
    return sat_fail(err, SAT_ERROR_ARGUMENT, "transfer", -1, "kd-tree: %zu points exceed 32-bit indices", count);
  for (size_t i = 0; i < count; i++)
    if (!isfinite(points[3 * i]) || !isfinite(points[3 * i + 1]) || !isfinite(points[3 * i + 2]))
      return sat_fail(err, SAT_ERROR_ARGUMENT, "transfer", (long)i, "kd-tree: point %zu has a NaN or infinite coordinate",
                      i);
  sat_status st = SAT_OK;
  sat_kdtree *t = sat_calloc(1, sizeof *t);
  if (!t) return sat_fail_oom(err, "transfer");
  t->count = count;
  /* a median-split tree with leaves of at most KD_LEAF points has fewer than 2 count / (KD_LEAF / 2) nodes */
  const size_t max_nodes = count == 0 ? 1 : 2 * (count / (KD_LEAF / 2) + 1);
  t->pts = sat_calloc(count ? 3 * count : 1, sizeof(double));
  t->idx = sat_calloc(count ? count : 1, sizeof(int32_t));
  t->nodes = sat_calloc(max_nodes, sizeof(kd_node));
  if (!t->pts || !t->idx || !t->nodes) {
    st = sat_fail_oom(err, "transfer");
    goto cleanup;
  }
  if (count > 0) {
    kd_item *items = sat_malloc(count * sizeof *items);
    if (!items) {
      st = sat_fail_oom(err, "transfer");
      goto cleanup;
    }
    for (size_t i = 0; i < count; i++) {
      memcpy(items[i].c, points + 3 * i, 3 * sizeof(double));
      items[i].id = (int32_t)i;
    }
    kd_build b = {items, t->nodes, 0};
    kd_build_node(&b, 0, count);
    t->node_count = b.node_count;
    for (size_t i = 0; i < count; i++) {
      memcpy(t->pts + 3 * i, items[i].c, 3 * sizeof(double));
      t->idx[i] = items[i].id;
    }
    sat_free(items);
  }
  *r_tree = t;
  t = NULL;
cleanup:
  sat_kdtree_free(t);
  return st;
}

void sat_kdtree_free(sat_kdtree *tree) {
  if (!tree) return;
  sat_free(tree->pts);
  sat_free(tree->idx);
  sat_free(tree->nodes);
  sat_free(tree);
}

static inline double point_dist2(const double *p, const double q[3]) {
  double dx = p[0] - q[0], dy = p[1] - q[1], dz = p[2] - q[2];
  return dx * dx + dy * dy + dz * dz;
}

static inline double box_dist2(const kd_node *nd, const double q[3]) {
  double s = 0.0;
  for (int a = 0; a < 3; a++) {
    double d = 0.0;
    if (q[a] < nd->lo[a])
      d = nd->lo[a] - q[a];
    else if (q[a] > nd->hi[a])
      d = q[a] - nd->hi[a];
    s += d * d;
  }
  return s;
}

/* A bounded max-heap of permuted positions ordered by (distance, original index). Distances are
 * recomputed from the tree's points (deterministic, so always equal to the value first computed),
 * which lets the heap live in the caller's index array without scratch memory. */
typedef struct kd_query {
  const sat_kdtree *tree;
  const double *q;
  int32_t *heap;   /* permuted positions */
  size_t cap, size;
  double worst_d2; /* of heap[0] when size == cap */
  int32_t worst_index;
  double radius2;  /* radius queries: strict bound; knn: +inf */
  size_t found;
} kd_query;

static inline int entry_greater(const kd_query *s, double da, int32_t ia, double db, int32_t ib) {
  return da > db || (da == db && ia > ib);
}

static inline double heap_d2(const kd_query *s, int32_t pos) { return point_dist2(s->tree->pts + 3 * (size_t)pos, s->q); }

static void heap_sift_down(kd_query *s, size_t i, size_t size) {
  const int32_t *ix = s->tree->idx;
  int32_t x = s->heap[i];
  double dx = heap_d2(s, x);
  for (;;) {
    size_t c = 2 * i + 1;
    if (c >= size) break;
    double dc = heap_d2(s, s->heap[c]);
    if (c + 1 < size) {
      double dr = heap_d2(s, s->heap[c + 1]);
      if (entry_greater(s, dr, ix[s->heap[c + 1]], dc, ix[s->heap[c]])) {
        c++;
        dc = dr;
      }
    }
    if (!entry_greater(s, dc, ix[s->heap[c]], dx, ix[x])) break;
    s->heap[i] = s->heap[c];
    i = c;
  }
  s->heap[i] = x;
}

static void heap_push(kd_query *s, int32_t pos, double d2) {
  const int32_t *ix = s->tree->idx;
  if (s->size < s->cap) {
    size_t i = s->size++;
    while (i > 0) {
      size_t parent = (i - 1) / 2;
      int32_t pp = s->heap[parent];
      if (!entry_greater(s, d2, ix[pos], heap_d2(s, pp), ix[pp])) break;
      s->heap[i] = pp;
      i = parent;
    }
    s->heap[i] = pos;
  } else {
    s->heap[0] = pos;
    heap_sift_down(s, 0, s->size);
  }
  if (s->size == s->cap) {
    s->worst_d2 = heap_d2(s, s->heap[0]);
    s->worst_index = ix[s->heap[0]];
  }
}

static void kd_visit(kd_query *s, int32_t node) {
  const sat_kdtree *t = s->tree;
  const kd_node *nd = &t->nodes[node];
  if (nd->left < 0) {
    for (uint32_t i = nd->begin; i < nd->end; i++) {
      double d2 = point_dist2(t->pts + 3 * (size_t)i, s->q);
      if (!(d2 < s->radius2)) continue;
      s->found++;
      if (s->cap == 0) continue;
      if (s->size == s->cap && !entry_greater(s, s->worst_d2, s->worst_index, d2, t->idx[i])) continue;
      heap_push(s, (int32_t)i, d2);
    }
    return;
  }
  int32_t c[2] = {nd->left, nd->right};
  double lb[2] = {box_dist2(&t->nodes[c[0]], s->q), box_dist2(&t->nodes[c[1]], s->q)};
  if (lb[1] < lb[0]) {
    int32_t tc = c[0];
    c[0] = c[1];
    c[1] = tc;
    double tl = lb[0];
    lb[0] = lb[1];
    lb[1] = tl;
  }
  for (int k = 0; k < 2; k++) {
    if (!(lb[k] < s->radius2)) continue;
    /* A full heap (knn) can only be improved by a closer point, or an equally close smaller index;
     * radius queries must visit everything inside the radius to count it. */
    if (s->radius2 == INFINITY && s->size == s->cap &&
        !entry_greater(s, s->worst_d2, s->worst_index, lb[k], t->nodes[c[k]].min_index))
      continue;
    kd_visit(s, c[k]);
  }
}

/* Heap sort of the first `size` heap entries into ascending order, then positions -> indices. */
static void kd_finish(kd_query *s, int32_t *r_index, double *r_dist2) {
  for (size_t end = s->size; end > 1; end--) {
    int32_t top = s->heap[0];
    s->heap[0] = s->heap[end - 1];
    s->heap[end - 1] = top;
    heap_sift_down(s, 0, end - 1);
  }
  for (size_t i = 0; i < s->size; i++) {
    int32_t pos = s->heap[i];
    if (r_dist2) r_dist2[i] = heap_d2(s, pos);
    r_index[i] = s->tree->idx[pos];
  }
}

/* The largest squared distance from q to a point of the node's box, summed as point_dist2 sums a
 * point's: every term is monotone in floating point (a difference in its first operand, a square in
 * its magnitude, a sum in each addend), so no point inside the box has a larger computed distance.
 * A node whose bound is below a radius lies wholly inside it: its points count without a visit. */
static inline double box_far2(const kd_node *nd, const double q[3]) {
  double m[3];
  for (int a = 0; a < 3; a++) m[a] = fmax(fabs(nd->lo[a] - q[a]), fabs(nd->hi[a] - q[a]));
  return m[0] * m[0] + m[1] * m[1] + m[2] * m[2];
}

/* A small k (the common case: 1 to 24 here) keeps its best entries in a sorted array with their
 * distances and indices instead of the heap, which recomputes the distances on every comparison
 * (measured: the correspondence searches of the gradient transfer, 24 candidates a query, spent 40 %
 * of their time in heap_sift_down). The visit and its pruning are those of kd_visit with the same
 * worst entry, so the result (the k smallest under (distance, index)) and its order are the same.
 * A radius query with a small cap (the gradient transfer's correspondence patches: 16 of a mean 170
 * points found) goes the same way: a node that cannot improve a full array is only counted, and one
 * wholly inside the radius is counted without its points (box_far2). */
#define KD_SORTED_MAX 32

typedef struct kd_sorted {
  const sat_kdtree *tree;
  const double *q;
  size_t cap, size;
  double radius2;               /* strict bound; knn: +inf */
  size_t found;                 /* radius queries: points inside, whether kept or not */
  int count;                    /* whether found must count them all (sat_kdtree_radius) */
  uint64_t key[KD_SORTED_MAX];  /* the distances' bits (see dist_key) */
  int32_t index[KD_SORTED_MAX]; /* original indices, ascending by (distance, index) */
} kd_sorted;

/* A squared distance as an integer of the same order: the bits of a double >= +0 (a sum of squares
 * is never -0) order as unsigned integers, so comparisons need no unordered case */
static inline uint64_t dist_key(double d2) {
  uint64_t k;
  memcpy(&k, &d2, sizeof k);
  return k;
}

static inline double key_dist(uint64_t k) {
  double d2;
  memcpy(&d2, &k, sizeof d2);
  return d2;
}

/* Whether a node of lower bound lb and smallest index mi may hold a point better than the worst
 * entry of a full array (always, while the array is not full). */
static inline int sorted_may_improve(const kd_sorted *s, double lb, int32_t mi) {
  if (s->size < s->cap) return 1;
  if (s->cap == 0) return 0;
  const double wd = key_dist(s->key[s->cap - 1]);
  return wd > lb || (wd == lb && s->index[s->cap - 1] > mi);
}

/* Counts the points of a node inside the radius (none of them can enter the array). */
static void kd_count(kd_sorted *s, int32_t node) {
  const sat_kdtree *t = s->tree;
  const kd_node *nd = &t->nodes[node];
  if (box_far2(nd, s->q) < s->radius2) {
    s->found += nd->end - nd->begin;
    return;
  }
  if (nd->left < 0) {
    for (uint32_t i = nd->begin; i < nd->end; i++)
      if (point_dist2(t->pts + 3 * (size_t)i, s->q) < s->radius2) s->found++;
    return;
  }
  if (box_dist2(&t->nodes[nd->left], s->q) < s->radius2) kd_count(s, nd->left);
  if (box_dist2(&t->nodes[nd->right], s->q) < s->radius2) kd_count(s, nd->right);
}

static void kd_visit_sorted(kd_sorted *s, int32_t node) {
  const sat_kdtree *t = s->tree;
  const kd_node *nd = &t->nodes[node];
  if (nd->left < 0) {
    for (uint32_t i = nd->begin; i < nd->end; i++) {
      const double d2 = point_dist2(t->pts + 3 * (size_t)i, s->q);
      if (!(d2 < s->radius2)) continue; /* as kd_visit: a non-finite distance is never a neighbour */
      s->found++;
      const int32_t id = t->idx[i];
      const uint64_t key = dist_key(d2);
      size_t at = s->size;
      if (at == s->cap) {
        if (at == 0 || !(key < s->key[at - 1] || (key == s->key[at - 1] && id < s->index[at - 1]))) continue;
        at--; /* the worst entry drops out */
      } else {
        s->size++;
      }
      while (at > 0 && (key < s->key[at - 1] || (key == s->key[at - 1] && id < s->index[at - 1]))) {
        s->key[at] = s->key[at - 1];
        s->index[at] = s->index[at - 1];
        at--;
      }
      s->key[at] = key;
      s->index[at] = id;
    }
    return;
  }
  int32_t c[2] = {nd->left, nd->right};
  double lb[2] = {box_dist2(&t->nodes[c[0]], s->q), box_dist2(&t->nodes[c[1]], s->q)};
  if (lb[1] < lb[0]) {
    int32_t tc = c[0];
    c[0] = c[1];
    c[1] = tc;
    double tl = lb[0];
    lb[0] = lb[1];
    lb[1] = tl;
  }
  for (int k = 0; k < 2; k++) {
    if (!(lb[k] < s->radius2)) continue;
    if (sorted_may_improve(s, lb[k], t->nodes[c[k]].min_index))
      kd_visit_sorted(s, c[k]);
    else if (s->count)
      kd_count(s, c[k]); /* a radius query counts what it does not keep */
  }
}

/* The sorted query: the cap best under (distance, index) with distance^2 < radius2 into r_index /
 * r_dist2; returns their number, or with count the number of all points inside the radius. */
static size_t kd_sorted_query(const sat_kdtree *tree, const double q[3], size_t cap, double radius2, int count,
                              int32_t *r_index, double *r_dist2) {
  kd_sorted s;
  s.tree = tree;
  s.q = q;
  s.cap = cap < tree->count ? cap : tree->count;
  s.size = 0;
  s.radius2 = radius2;
  s.found = 0;
  s.count = count;
  kd_visit_sorted(&s, 0);
  if (s.size) {
    memcpy(r_index, s.index, s.size * sizeof *r_index);
    if (r_dist2)
      for (size_t i = 0; i < s.size; i++) r_dist2[i] = key_dist(s.key[i]);
  }
  return count ? s.found : s.size;
}

size_t sat_kdtree_knn(const sat_kdtree *tree, const double q[3], size_t k, int32_t *r_index, double *r_dist2) {
  if (!tree || !q || !r_index || k == 0 || tree->count == 0) return 0;
  if (k <= KD_SORTED_MAX) return kd_sorted_query(tree, q, k, INFINITY, 0, r_index, r_dist2);
  kd_query s = {tree, q, r_index, k < tree->count ? k : tree->count, 0, 0.0, 0, INFINITY, 0};
  kd_visit(&s, 0);
  kd_finish(&s, r_index, r_dist2);
  return s.size;
}

size_t sat_kdtree_knn_within(const sat_kdtree *tree, const double q[3], size_t k, double radius, int32_t *r_index,
                             double *r_dist2) {
  if (!tree || !q || !r_index || k == 0 || tree->count == 0 || !(radius > 0.0)) return 0;
  const double r2 = radius * radius;
  if (!(box_dist2(&tree->nodes[0], q) < r2)) return 0;
  if (k <= KD_SORTED_MAX) return kd_sorted_query(tree, q, k, r2, 0, r_index, r_dist2);
  /* a large k: the radius query's list, cut */
  kd_query s = {tree, q, r_index, k < tree->count ? k : tree->count, 0, 0.0, 0, r2, 0};
  kd_visit(&s, 0);
  kd_finish(&s, r_index, r_dist2);
  return s.size;
}

size_t sat_kdtree_radius(const sat_kdtree *tree, const double q[3], double radius, int32_t *r_index,
                         double *r_dist2, size_t max_results) {
  if (!tree || !q || tree->count == 0 || !(radius > 0.0)) return 0;
  if (!r_index) max_results = 0;
  const double r2 = radius * radius;
  if (!(box_dist2(&tree->nodes[0], q) < r2)) return 0;
  if (max_results <= KD_SORTED_MAX) return kd_sorted_query(tree, q, max_results, r2, 1, r_index, r_dist2);
  kd_query s = {tree, q, r_index, max_results, 0, 0.0, 0, r2, 0};
  kd_visit(&s, 0);
  kd_finish(&s, r_index, r_dist2);
  return s.found;
}

/* ------------------------------------------------------------------------------------------------
 * Picker: BVH over triangles, or splats over a kd-tree of points
 * --------------------------------------------------------------------------------------------- */

typedef struct bvh_node {
  double lo[3], hi[3];
  int32_t first_or_right; /* leaf: first triangle; inner: right child (left child is the next node) */
  int32_t count;          /* triangles in a leaf, 0 for an inner node */
} bvh_node;

struct sat_picker {
  int is_cloud;
  double diagonal;
  /* mesh */
  bvh_node *nodes;
  size_t node_count;
  double *positions;      /* copy of the mesh's vertex_count x 3 positions */
  int32_t *tri;           /* triangle_count x 3 vertex indices, in leaf order */
  size_t triangle_count;
  /* cloud */
  sat_kdtree *cloud;
  double rho;
};

typedef struct bvh_build {
  kd_item *items;
  const double *positions;
  const int32_t *triangles;
  bvh_node *nodes;
  size_t node_count;
  double pad;
} bvh_build;

/* Median split along the longest axis of the region known to hold the centroids: the root's true
 * centroid bounds, cut at each parent's split plane, so no level rescans its triangles; boxes are
 * then formed bottom-up. */
static void bvh_build_node(bvh_build *b, size_t begin, size_t end, const double clo[3], const double chi[3]) {
  const size_t id = b->node_count++;
  bvh_node *nd = &b->nodes[id];
  if (end - begin <= BVH_LEAF) {
    for (int a = 0; a < 3; a++) {
      nd->lo[a] = INFINITY;
      nd->hi[a] = -INFINITY;
    }
    for (size_t i = begin; i < end; i++)
      for (int c = 0; c < 3; c++) {
        const double *p = b->positions + 3 * (size_t)b->triangles[3 * (size_t)b->items[i].id + c];
        for (int a = 0; a < 3; a++) {
          if (p[a] < nd->lo[a]) nd->lo[a] = p[a];
          if (p[a] > nd->hi[a]) nd->hi[a] = p[a];
        }
      }
    /* pad so that a hit on a box face is not lost to rounding in the slab test */
    for (int a = 0; a < 3; a++) {
      nd->lo[a] -= b->pad;
      nd->hi[a] += b->pad;
    }
    nd->first_or_right = (int32_t)begin;
    nd->count = (int32_t)(end - begin);
    return;
  }
  int axis = 0;
  for (int a = 1; a < 3; a++)
    if (chi[a] - clo[a] > chi[axis] - clo[axis]) axis = a;
  const size_t mid = begin + (end - begin) / 2;
  kd_select(b->items, begin, end, mid, axis);
  double llo[3], lhi[3], rlo[3], rhi[3];
  memcpy(llo, clo, sizeof llo);
  memcpy(lhi, chi, sizeof lhi);
  memcpy(rlo, clo, sizeof rlo);
  memcpy(rhi, chi, sizeof rhi);
  lhi[axis] = rlo[axis] = b->items[mid].c[axis];
  nd->count = 0;
  bvh_build_node(b, begin, mid, llo, lhi);
  const size_t right = b->node_count;
  bvh_build_node(b, mid, end, rlo, rhi);
  nd = &b->nodes[id];
  nd->first_or_right = (int32_t)right;
  const bvh_node *l = &b->nodes[id + 1], *r = &b->nodes[right];
  for (int a = 0; a < 3; a++) {
    nd->lo[a] = fmin(l->lo[a], r->lo[a]);
    nd->hi[a] = fmax(l->hi[a], r->hi[a]);
  }
}

/* 8-NN mean spacing per point, median over points, times 1.5 (SPEC §8). */
static double splat_radius(const sat_kdtree *tree, const double *points, size_t n, double *scratch) {
  const size_t k = n - 1 < 8 ? n - 1 : 8;
  int32_t idx[9];
  double d2[9];
  for (size_t i = 0; i < n; i++) {
    size_t got = sat_kdtree_knn(tree, points + 3 * i, k + 1, idx, d2);
    double sum = 0.0;
    size_t used = 0;
    for (size_t j = 0; j < got && used < k; j++) {
      if ((size_t)idx[j] == i) continue;
      sum += sqrt(d2[j]);
      used++;
    }
    scratch[i] = used ? sum / (double)used : 0.0;
  }
  /* median by selection on doubles */
  size_t lo = 0, hi = n, nth = n / 2;
  while (hi - lo > 1) {
    double pivot = scratch[lo + (hi - lo) / 2];
    size_t lt = lo, gt = hi, i = lo;
    while (i < gt) { /* three-way partition: [lo,lt) < pivot, [lt,gt) == pivot, [gt,hi) > pivot */
      if (scratch[i] < pivot) {
        double t = scratch[i]; scratch[i] = scratch[lt]; scratch[lt] = t;
        lt++; i++;
      } else if (scratch[i] > pivot) {
        gt--;
        double t = scratch[i]; scratch[i] = scratch[gt]; scratch[gt] = t;
      } else {
        i++;
      }
    }
    if (nth < lt) hi = lt;
    else if (nth >= gt) lo = gt;
    else { lo = nth; break; }
  }
  return 1.5 * scratch[nth]; /* lo <= nth < hi held throughout, so scratch[nth] is the median */
}

sat_status sat_picker_create(const sat_mesh *mesh, sat_picker **r_picker, sat_error *err) {
  if (!r_picker) return sat_fail(err, SAT_ERROR_ARGUMENT, "sketch", -1, "picker: the output handle is missing");
  *r_picker = NULL;
  sat_status st = sat_mesh_validate(mesh, "picking mesh", err);
  if (st != SAT_OK) return st;
  sat_picker *pk = sat_calloc(1, sizeof *pk);
  double *scratch = NULL;
  kd_item *items = NULL;
  if (!pk) return sat_fail_oom(err, "sketch");
  const size_t n = mesh->vertex_count, nf = mesh->triangle_count;
  pk->diagonal = sat_bbox_diagonal(mesh->positions, n);
  if (nf == 0) {
    pk->is_cloud = 1;
    if (n < 2) {
      st = sat_fail(err, SAT_ERROR_GEOMETRY, "sketch", -1,
                    "a point cloud needs at least 2 points for picking, this one has %zu", n);
      goto cleanup;
    }
    st = sat_kdtree_create(mesh->positions, n, &pk->cloud, err);
    if (st != SAT_OK) goto cleanup;
    scratch = sat_malloc(n * sizeof *scratch);
    if (!scratch) {
      st = sat_fail_oom(err, "sketch");
      goto cleanup;
    }
    pk->rho = splat_radius(pk->cloud, mesh->positions, n, scratch);
    if (!(pk->rho > 0.0)) {
      st = sat_fail(err, SAT_ERROR_GEOMETRY, "sketch", -1,
                    "the point cloud's splat radius is %g: most of its %zu points coincide", pk->rho, n);
      goto cleanup;
    }
  } else {
    if (nf > (size_t)INT32_MAX / 2) {
      st = sat_fail(err, SAT_ERROR_ARGUMENT, "sketch", -1, "picker: %zu triangles exceed 32-bit node indices", nf);
      goto cleanup;
    }
    items = sat_malloc(nf * sizeof *items);
    pk->nodes = sat_malloc(2 * nf * sizeof *pk->nodes);
    pk->tri = sat_malloc(3 * nf * sizeof *pk->tri);
    pk->positions = sat_malloc(3 * n * sizeof *pk->positions);
    if (!items || !pk->nodes || !pk->tri || !pk->positions) {
      st = sat_fail_oom(err, "sketch");
      goto cleanup;
    }
    memcpy(pk->positions, mesh->positions, 3 * n * sizeof *pk->positions);
    double clo[3] = {INFINITY, INFINITY, INFINITY}, chi[3] = {-INFINITY, -INFINITY, -INFINITY};
    for (size_t f = 0; f < nf; f++) {
      const int32_t *t = mesh->triangles + 3 * f;
      const double *p0 = mesh->positions + 3 * (size_t)t[0], *p1 = mesh->positions + 3 * (size_t)t[1],
                   *p2 = mesh->positions + 3 * (size_t)t[2];
      for (int a = 0; a < 3; a++) {
        const double c = (p0[a] + p1[a] + p2[a]) / 3.0;
        items[f].c[a] = c;
        if (c < clo[a]) clo[a] = c;
        if (c > chi[a]) chi[a] = c;
      }
      items[f].id = (int32_t)f;
    }
    bvh_build b = {items, mesh->positions, mesh->triangles, pk->nodes, 0, 1e-9 * pk->diagonal};
    bvh_build_node(&b, 0, nf, clo, chi);
    pk->node_count = b.node_count;
    pk->triangle_count = nf;
    for (size_t i = 0; i < nf; i++) memcpy(pk->tri + 3 * i, mesh->triangles + 3 * (size_t)items[i].id, 3 * sizeof(int32_t));
  }
  *r_picker = pk;
  pk = NULL;
cleanup:
  sat_free(items);
  sat_free(scratch);
  sat_picker_free(pk);
  return st;
}

void sat_picker_free(sat_picker *picker) {
  if (!picker) return;
  sat_free(picker->nodes);
  sat_free(picker->tri);
  sat_free(picker->positions);
  sat_kdtree_free(picker->cloud);
  sat_free(picker);
}

/* Does the whole line o + t d (t in R) meet the box grown by `grow`? */
static inline int line_box(const double lo[3], const double hi[3], double grow, const double o[3], const double d[3],
                           const double inv[3]) {
  double tmin = -INFINITY, tmax = INFINITY;
  for (int a = 0; a < 3; a++) {
    const double l = lo[a] - grow, h = hi[a] + grow;
    if (d[a] == 0.0) {
      if (o[a] < l || o[a] > h) return 0;
      continue;
    }
    double t1 = (l - o[a]) * inv[a], t2 = (h - o[a]) * inv[a];
    if (t1 > t2) {
      double tt = t1;
      t1 = t2;
      t2 = tt;
    }
    if (t1 > tmin) tmin = t1;
    if (t2 < tmax) tmax = t2;
    if (tmin > tmax) return 0;
  }
  return 1;
}

/* Max-heap on depth keeping the `cap` smallest depths seen (with an attached payload index). */
typedef struct depth_heap {
  double *t;
  int32_t *id;
  size_t size, cap;
} depth_heap;

static void depth_push(depth_heap *h, double t, int32_t id) {
  size_t i;
  if (h->size < h->cap) {
    i = h->size++;
    while (i > 0) {
      size_t p = (i - 1) / 2;
      if (!(h->t[p] < t)) break;
      h->t[i] = h->t[p];
      h->id[i] = h->id[p];
      i = p;
    }
    h->t[i] = t;
    h->id[i] = id;
    return;
  }
  if (!(t < h->t[0])) return;
  i = 0;
  for (;;) {
    size_t c = 2 * i + 1;
    if (c >= h->size) break;
    if (c + 1 < h->size && h->t[c + 1] > h->t[c]) c++;
    if (!(h->t[c] > t)) break;
    h->t[i] = h->t[c];
    h->id[i] = h->id[c];
    i = c;
  }
  h->t[i] = t;
  h->id[i] = id;
}

/* In-place ascending sort of the heap contents (heap sort). */
static void depth_sort(depth_heap *h) {
  for (size_t end = h->size; end > 1; end--) {
    double tt = h->t[0];
    int32_t ti = h->id[0];
    h->t[0] = h->t[end - 1];
    h->id[0] = h->id[end - 1];
    h->t[end - 1] = tt;
    h->id[end - 1] = ti;
    const double x = h->t[0];
    const int32_t xi = h->id[0];
    size_t i = 0, m = end - 1;
    for (;;) {
      size_t c = 2 * i + 1;
      if (c >= m) break;
      if (c + 1 < m && h->t[c + 1] > h->t[c]) c++;
      if (!(h->t[c] > x)) break;
      h->t[i] = h->t[c];
      h->id[i] = h->id[c];
      i = c;
    }
    h->t[i] = x;
    h->id[i] = xi;
  }
}

static size_t mesh_hits(const sat_picker *pk, const double o[3], const double d[3], double *r_t, double *r_hits,
                        size_t max_hits) {
  double tbuf[RAW_HITS];
  int32_t ibuf[RAW_HITS];
  depth_heap h = {tbuf, ibuf, 0, RAW_HITS};
  const double inv[3] = {d[0] != 0.0 ? 1.0 / d[0] : 0.0, d[1] != 0.0 ? 1.0 / d[1] : 0.0, d[2] != 0.0 ? 1.0 / d[2] : 0.0};
  /* barycentric slack: a line through a shared edge or vertex must hit at least one of its triangles */
  const double tol = 1e-10;
  int32_t stack[STACK_DEPTH];
  int sp = 0;
  stack[sp++] = 0;
  while (sp > 0) {
    const bvh_node *nd = &pk->nodes[stack[--sp]];
    if (!line_box(nd->lo, nd->hi, 0.0, o, d, inv)) continue;
    if (nd->count == 0) {
      if (sp + 2 > STACK_DEPTH) continue; /* cannot happen: the median split keeps depth ~ log2 F */
      stack[sp++] = nd->first_or_right;
      stack[sp++] = (int32_t)(nd - pk->nodes) + 1;
      continue;
    }
    for (int32_t k = 0; k < nd->count; k++) {
      const int32_t f = nd->first_or_right + k;
      const int32_t *tv = pk->tri + 3 * (size_t)f;
      const double *v0 = pk->positions + 3 * (size_t)tv[0], *v1 = pk->positions + 3 * (size_t)tv[1],
                   *v2 = pk->positions + 3 * (size_t)tv[2];
      double e1[3], e2[3], p[3], s[3], q[3];
      sat_v3_sub(e1, v1, v0);
      sat_v3_sub(e2, v2, v0);
      sat_v3_cross(p, d, e2);
      const double det = sat_v3_dot(e1, p);
      if (det == 0.0) continue; /* line parallel to the triangle's plane */
      const double invdet = 1.0 / det;
      sat_v3_sub(s, o, v0);
      const double u = sat_v3_dot(s, p) * invdet;
      if (u < -tol || u > 1.0 + tol) continue;
      sat_v3_cross(q, s, e1);
      const double v = sat_v3_dot(d, q) * invdet;
      if (v < -tol || u + v > 1.0 + tol) continue;
      depth_push(&h, sat_v3_dot(e2, q) * invdet, f);
    }
  }
  depth_sort(&h);
  /* SPEC §2.1: merge hits closer than 1e-7 bbox diagonals (measured along the line, so in t units
   * divided by |d|); they come from a line through a shared edge or vertex. */
  const double eps = 1e-7 * pk->diagonal / sat_v3_length(d);
  size_t written = 0;
  double last = -INFINITY;
  for (size_t i = 0; i < h.size && written < max_hits; i++) {
    if (written > 0 && h.t[i] - last < eps) {
      last = h.t[i];
      continue;
    }
    last = h.t[i];
    r_t[written] = h.t[i];
    if (r_hits)
      for (int a = 0; a < 3; a++) r_hits[3 * written + a] = o[a] + h.t[i] * d[a];
    written++;
  }
  return written;
}

static size_t cloud_hits(const sat_picker *pk, const double o[3], const double d[3], double *r_t, double *r_hits,
                         size_t max_hits) {
  double tbuf[SPLAT_HITS];
  int32_t ibuf[SPLAT_HITS];
  depth_heap h = {tbuf, ibuf, 0, SPLAT_HITS};
  const sat_kdtree *tree = pk->cloud;
  const double inv[3] = {d[0] != 0.0 ? 1.0 / d[0] : 0.0, d[1] != 0.0 ? 1.0 / d[1] : 0.0, d[2] != 0.0 ? 1.0 / d[2] : 0.0};
  const double dd = sat_v3_dot(d, d), rho = pk->rho, rho2dd = rho * rho * dd;
  int32_t stack[STACK_DEPTH];
  int sp = 0;
  stack[sp++] = 0;
  while (sp > 0) {
    const kd_node *nd = &tree->nodes[stack[--sp]];
    /* a point within rho of the line lies in a box of half-size rho around the line's point */
    if (!line_box(nd->lo, nd->hi, rho, o, d, inv)) continue;
    if (nd->left >= 0) {
      if (sp + 2 > STACK_DEPTH) continue;
      stack[sp++] = nd->right;
      stack[sp++] = nd->left;
      continue;
    }
    for (uint32_t i = nd->begin; i < nd->end; i++) {
      double w[3], c[3];
      sat_v3_sub(w, tree->pts + 3 * (size_t)i, o);
      sat_v3_cross(c, w, d);
      /* |w x d|^2 / |d|^2 is the squared distance to the line (no cancellation) */
      if (!(sat_v3_dot(c, c) < rho2dd)) continue;
      depth_push(&h, sat_v3_dot(w, d) / dd, (int32_t)i);
    }
  }
  depth_sort(&h);
  const double gap = 2.0 * rho / sqrt(dd);
  size_t written = 0, i = 0;
  while (i < h.size && written < max_hits) {
    size_t j = i + 1;
    while (j < h.size && h.t[j] - h.t[j - 1] <= gap) j++;
    double tsum = 0.0, psum[3] = {0.0, 0.0, 0.0};
    for (size_t k = i; k < j; k++) {
      tsum += h.t[k];
      sat_v3_add(psum, psum, tree->pts + 3 * (size_t)h.id[k]);
    }
    const double inv_n = 1.0 / (double)(j - i);
    r_t[written] = tsum * inv_n;
    if (r_hits)
      for (int a = 0; a < 3; a++) r_hits[3 * written + a] = psum[a] * inv_n;
    written++;
    i = j;
  }
  return written;
}

size_t sat_picker_hits(const sat_picker *picker, const double o[3], const double d[3], double *r_t, double *r_hits,
                       size_t max_hits) {
  if (!picker || !o || !d || !r_t || max_hits == 0) return 0;
  if (!(sat_v3_dot(d, d) > 0.0) || !isfinite(sat_v3_dot(d, d)) || !isfinite(o[0] + o[1] + o[2])) return 0;
  return picker->is_cloud ? cloud_hits(picker, o, d, r_t, r_hits, max_hits)
                          : mesh_hits(picker, o, d, r_t, r_hits, max_hits);
}

/*
 * sat_internal.h — what the stage files share with each other and with the C tests.
 * Not installed, not part of the public contract (see csrc/include/sat.h for that).
 *
 * One file per pipeline stage:
 *   alloc.c     allocator hook (sat_malloc, ...), overflow-checked sizes
 *   errors.c    status strings, stage names, sat_fail and friends
 *   clock.c     the monotonic clock of the stage timings
 *   threads.c   worker-thread count and sat_parallel_for
 *   options.c   the option schema, sat_options_defaults, sat_options_check
 *   mesh.c      validation, edges, 1-rings, vertex areas, mean edge length, boundary loops
 *   spatial.c   BVH over triangles, kd-tree over points, the picker (rays against meshes and clouds)
 *   sketch.c    sketch projection, cleaning, cubic B-spline, uniform resampling, nearest point (SPEC §2.1–2.3)
 *   roi.c       ROIs (SPEC §2.4) and keyed W/s along the target sketch (SPEC §2.6)
 *   regions.c   surface-following regions: geodesic split between strokes, blend band, filling of
 *               uncovered vertices (issue #14; docs/algorithm.md "Regions")
 *   mapping.c   PCA boxes, default scale, rotation-minimizing frames, source -> target map (SPEC §2.5)
 *   mvc.c       mean value coordinates for closed triangle cages (SPEC §3.1)
 *   weights.c   open ROIs: windowed cages, hole filling, safeguard, CSR weights (SPEC §3.2–3.4)
 *   deform.c    per-frame dV, (5.1), (5.2), the in-between blend of eq. (12) (SPEC §3.5–3.6, §6)
 *   align.c     alignment order, boundaries, translations, multi-ROI average (SPEC §3.7, §4)
 *   linalg.c    3x3 helpers, Jacobi eigen/SVD, polar decomposition (SPEC §5.3)
 *   smooth.c    neighbourhoods, local affine maps, energies, normal matrix (SPEC §5.1–5.2, §5.4)
 *   solver.c    UMFPACK and CHOLMOD behind one factor-once handle (SPEC §5.6)
 *   gradient.c  gradient-domain transfer: deformation gradients through the sketch map, integrated
 *               by a factor-once Poisson system with a data term (SPEC §11.1, beyond the paper)
 *   contour.c   2D contours, marching squares, bipyramids (SPEC §7)
 *   rebind.c    digests of the bind's inputs, by which sat_transfer_rebind reuses unchanged stages
 *   transfer.c  the bind and per-frame orchestration behind sat_transfer_*
 */
#ifndef SAT_INTERNAL_H
#define SAT_INTERNAL_H

#include "sat.h"

#include <stdarg.h>
#include <stdbool.h>

/* ------------------------------------------------------------------------------------------------
 * alloc.c (memory), errors.c (errors), clock.c (time), threads.c (worker threads)
 * --------------------------------------------------------------------------------------------- */

void *sat_malloc(size_t size);                       /* NULL on failure or size 0 overflow */
void *sat_calloc(size_t count, size_t size);         /* zeroed; NULL on failure or overflow */
void *sat_realloc(void *ptr, size_t size);
void sat_free(void *ptr);                            /* accepts NULL */
/* count * size * extra with overflow check; returns 0 and sets *r on success, -1 on overflow. */
int sat_mul_size(size_t count, size_t size, size_t *r);

/* Fills err (if not NULL) and returns status. The message is printf-formatted. */
sat_status sat_fail(sat_error *err, sat_status status, const char *stage, long index, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 5, 6)))
#endif
    ;
sat_status sat_fail_oom(sat_error *err, const char *stage);
void sat_error_clear(sat_error *err);                /* status OK, empty message */

double sat_now(void);                                /* monotonic seconds */

/* Number of worker threads to use for `requested` (0 = one per online core, at least 1, at most 64). */
int sat_thread_count(int requested);
/* Runs fn(user, begin, end, thread) over [0, count) split into `threads` contiguous chunks, the first
 * chunk on the calling thread. Returns non-zero if a thread could not be started (then the chunks
 * that were not started run on the calling thread, so the work is still done). */
typedef void (*sat_parallel_fn)(void *user, size_t begin, size_t end, int thread);
int sat_parallel_for(size_t count, int threads, sat_parallel_fn fn, void *user);
/* The same over [0, count) cut into blocks of `block` items dealt out in turn (thread t runs blocks
 * t, t + threads, ...; fn is called once per block): for loops whose cost per item is uneven along
 * the index, where contiguous halves leave one thread idle. Items must be independent of each other. */
int sat_parallel_for_interleaved(size_t count, size_t block, int threads, sat_parallel_fn fn, void *user);

/* ------------------------------------------------------------------------------------------------
 * Small vector helpers (inline)
 * --------------------------------------------------------------------------------------------- */

static inline void sat_v3_sub(double r[3], const double a[3], const double b[3]) {
  r[0] = a[0] - b[0]; r[1] = a[1] - b[1]; r[2] = a[2] - b[2];
}
static inline void sat_v3_add(double r[3], const double a[3], const double b[3]) {
  r[0] = a[0] + b[0]; r[1] = a[1] + b[1]; r[2] = a[2] + b[2];
}
static inline double sat_v3_dot(const double a[3], const double b[3]) {
  return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}
static inline void sat_v3_cross(double r[3], const double a[3], const double b[3]) {
  double x = a[1] * b[2] - a[2] * b[1], y = a[2] * b[0] - a[0] * b[2], z = a[0] * b[1] - a[1] * b[0];
  r[0] = x; r[1] = y; r[2] = z;
}
double sat_v3_length(const double a[3]);              /* linalg.c */
double sat_v3_dist(const double a[3], const double b[3]);

/* ------------------------------------------------------------------------------------------------
 * mesh.c
 * --------------------------------------------------------------------------------------------- */

/* Axis-aligned bounding box diagonal of positions (0 for fewer than 2 points). */
double sat_bbox_diagonal(const double *positions, size_t count);
/* Mean edge length over the triangles' edges (each undirected edge once); for a point cloud
 * (no triangles) the mean distance to the 6 nearest neighbours. *r_spacing = 0 when undefined (no
 * edges, a single point). Allocates (adjacency or kd-tree), so it can fail with
 * SAT_ERROR_OUT_OF_MEMORY; also SAT_ERROR_ARGUMENT for a NULL mesh or bad triangle indices. */
sat_status sat_mesh_spacing(const sat_mesh *mesh, double *r_spacing, sat_error *err);
/* The same value, or 0 when undefined OR when sat_mesh_spacing fails (e.g. out of memory): prefer
 * sat_mesh_spacing where an allocation failure must be reported as such. */
double sat_mean_spacing(const sat_mesh *mesh);

/* Vertex adjacency (1-rings) in CSR: neighbours of v are col[ptr[v] .. ptr[v+1]), sorted ascending,
 * each undirected edge stored in both directions. */
typedef struct sat_adjacency {
  size_t vertex_count;
  size_t *ptr;    /* vertex_count + 1 */
  int32_t *col;   /* ptr[vertex_count] */
} sat_adjacency;
sat_status sat_adjacency_build(const sat_mesh *mesh, sat_adjacency *r_adj, sat_error *err);
void sat_adjacency_free(sat_adjacency *adj);

/* Barycentric vertex areas A_i = 1/3 sum of incident triangle areas (SPEC §4); for a point cloud
 * (no triangles) A_i = pi d_8(i)^2 / 8, d_8 the distance to the 8th nearest other point (SPEC §8).
 * r_area: vertex_count. Returns SAT_ERROR_OUT_OF_MEMORY only for point clouds (kd-tree), and
 * SAT_ERROR_ARGUMENT for NULL inputs; r_area is then not fully written. */
sat_status sat_vertex_areas(const sat_mesh *mesh, double *r_area);

/* ------------------------------------------------------------------------------------------------
 * spatial.c: BVH, kd-tree, picker
 * --------------------------------------------------------------------------------------------- */

typedef struct sat_kdtree sat_kdtree;
sat_status sat_kdtree_create(const double *points, size_t count, sat_kdtree **r_tree, sat_error *err);
void sat_kdtree_free(sat_kdtree *tree);
/* k nearest points to q (excluding none), sorted by ascending distance, ties by index. Writes
 * min(k, count) entries; r_dist2 may be NULL. Returns the number written. */
size_t sat_kdtree_knn(const sat_kdtree *tree, const double q[3], size_t k, int32_t *r_index, double *r_dist2);
/* The k nearest points to q with |p - q| < radius (the first k of sat_kdtree_radius's list, without
 * counting the rest: cheaper for a large radius). Returns the number written. */
size_t sat_kdtree_knn_within(const sat_kdtree *tree, const double q[3], size_t k, double radius, int32_t *r_index,
                             double *r_dist2);
/* Points with |p - q| < radius, sorted by ascending distance, ties by index. Writes at most
 * max_results; returns the total number found (which may exceed max_results). */
size_t sat_kdtree_radius(const sat_kdtree *tree, const double q[3], double radius, int32_t *r_index,
                         double *r_dist2, size_t max_results);

/* Ray queries against a triangle mesh (BVH) or a point cloud (splats of radius rho, SPEC §8). */
typedef struct sat_picker sat_picker;
sat_status sat_picker_create(const sat_mesh *mesh, sat_picker **r_picker, sat_error *err);
void sat_picker_free(sat_picker *picker);
/* Distinct hit depths t (any sign; the ray is the whole line o + t d, |d| = 1 is not required but d
 * must be non-zero) sorted ascending; hits closer than 1e-7 x bbox diagonal are merged. For a point
 * cloud a "hit" is a sheet (group of splats hit, split at depth gaps > 2 rho), and r_hits receives
 * the mean point of the sheet. r_t: room for max_hits; r_hits (may be NULL): max_hits x 3. Returns
 * the number of hits written. */
size_t sat_picker_hits(const sat_picker *picker, const double o[3], const double d[3], double *r_t,
                       double *r_hits, size_t max_hits);

/* ------------------------------------------------------------------------------------------------
 * sketch.c (SPEC §2.1–2.3)
 * --------------------------------------------------------------------------------------------- */

/* Projects a raw sketch onto / into the mesh of `picker` (SPEC §2.1). Points whose ray misses
 * (or, for INSIDE, has fewer than two hits) are dropped. For AS_IS the points are copied.
 * r_points: sketch->point_count x 3. r_count: points kept. */
sat_status sat_sketch_project(const sat_picker *picker, const sat_sketch *sketch, double *r_points,
                              size_t *r_count, sat_error *err);

/* Clean, cubic B-spline, uniform arc-length resampling (SPEC §2.2). raw: raw_count x 3.
 * spacing: h (> 0), the mean spacing of the mesh the sketch lies on; N = clamp(round(L/h)+1, 8, max).
 * r_points: room for max_points x 3 (max_points >= 8). r_count: N. Fails with SAT_ERROR_GEOMETRY
 * when fewer than 2 distinct points remain or the length is 0. */
sat_status sat_sketch_resample(const double *raw, size_t raw_count, double spacing, size_t presmooth,
                               double *r_points, size_t max_points, size_t *r_count, sat_error *err);

/* A processed polyline with its cumulative arc length. */
typedef struct sat_polyline {
  const double *points; /* count x 3 */
  const double *cum;    /* count: cum[0] = 0, cum[count-1] = length */
  size_t count;         /* >= 2 */
  double length;
} sat_polyline;

/* Cumulative chord lengths of points (count >= 1) into r_cum (count). Returns the total length. */
double sat_polyline_cumulative(const double *points, size_t count, double *r_cum);

typedef struct sat_foot {
  double distance;      /* |x - foot| */
  double l;             /* normalized arc length of the foot, in [0, 1] */
  double foot[3];
  size_t segment;       /* segment index i (foot between points i and i+1) */
  double t;             /* parameter inside the segment, [0, 1] */
} sat_foot;

/* One segment of the nearest-point search (SPEC §2.3), shared by sketch.c and roi.c so both give
 * bit-identical feet: if segment i = (a, b) is strictly nearer to x than *best (squared), updates
 * *best, *seg and *where (0: a, 1: b, 2: inside). The perpendicular distance is |w x e|^2 / |e|^2,
 * compared without dividing and free of the cancellation of |w|^2 - (w.e)^2/|e|^2. */
static inline void sat_segment_nearest(const double x[3], const double *a, const double *b, size_t i, double *best,
                                       size_t *seg, int *where) {
  const double e0 = b[0] - a[0], e1 = b[1] - a[1], e2 = b[2] - a[2];
  const double w0 = x[0] - a[0], w1 = x[1] - a[1], w2 = x[2] - a[2];
  const double ee = e0 * e0 + e1 * e1 + e2 * e2, we = w0 * e0 + w1 * e1 + w2 * e2;
  if (ee == 0.0 || we <= 0.0) {
    const double d2 = w0 * w0 + w1 * w1 + w2 * w2;
    if (d2 < *best) {
      *best = d2;
      *seg = i;
      *where = 0;
    }
  } else if (we >= ee) {
    const double v0 = x[0] - b[0], v1 = x[1] - b[1], v2 = x[2] - b[2];
    const double d2 = v0 * v0 + v1 * v1 + v2 * v2;
    if (d2 < *best) {
      *best = d2;
      *seg = i;
      *where = 1;
    }
  } else {
    const double c0 = w1 * e2 - w2 * e1, c1 = w2 * e0 - w0 * e2, c2 = w0 * e1 - w1 * e0;
    const double cc = c0 * c0 + c1 * c1 + c2 * c2;
    if (cc < *best * ee) {
      *best = cc / ee;
      *seg = i;
      *where = 2;
    }
  }
}

/* Nearest point of the polyline to x (SPEC §2.3; strict '<', ties to the smallest arc length). */
void sat_polyline_nearest(const sat_polyline *line, const double x[3], sat_foot *r_foot);

/* Point of the polyline at normalized arc length l (clamped to [0, 1]) and, if r_segment is not
 * NULL, its segment index. */
void sat_polyline_at(const sat_polyline *line, double l, double r_point[3], size_t *r_segment);

/* ------------------------------------------------------------------------------------------------
 * roi.c (SPEC §2.4, §2.6)
 * --------------------------------------------------------------------------------------------- */

/* ROI of a sketch over positions: v is in when dist(v, line) < radius and v lies on the same side as
 * its own foot of every plane. For members, r_l[v] gets the foot's normalized arc length and r_foot
 * (may be NULL) the foot point; for non-members both are left untouched. If `connected` is non-zero
 * and adjacency is given, only the components (through mesh edges inside the ROI) containing the
 * vertex nearest to each sketch point are kept. r_mask: vertex_count bytes (1 = member).
 * r_count: members. An empty ROI is not an error here (the caller names the pair). */
sat_status sat_roi_compute(const double *positions, size_t vertex_count, const sat_polyline *line,
                           double radius, const sat_plane *planes, size_t plane_count, int connected,
                           const sat_adjacency *adjacency, uint8_t *r_mask, double *r_l, double *r_foot,
                           size_t *r_count, sat_error *err);

/* Value of the keys at normalized arc length l: piecewise linear, constant outside (SPEC §2.6).
 * which = 0: weight, 1: scale. With no keys: 1.0. Keys must be sorted by `at`. */
double sat_keys_eval(const sat_key *keys, size_t key_count, double l, int which);

/* ------------------------------------------------------------------------------------------------
 * regions.c: surface-following regions (issue #14)
 * --------------------------------------------------------------------------------------------- */

/* The graph distances run over: mesh edges, or the symmetrized 8-NN graph of a point cloud. */
typedef struct sat_graph {
  size_t n;
  size_t *ptr;              /* n + 1 */
  int32_t *col;             /* ptr[n], rows sorted */
  double *len;              /* ptr[n]: edge lengths */
  double spacing;           /* mean edge length */
  int32_t *component;       /* n: connected component, numbered in the order of their lowest vertex */
  size_t *component_size;   /* component_count */
  size_t component_count;
} sat_graph;
/* tree: a kd-tree over the positions (needed for a point cloud only). */
sat_status sat_graph_build(const sat_mesh *mesh, const sat_kdtree *tree, sat_graph *r_graph, sat_error *err);
void sat_graph_free(sat_graph *graph);

typedef struct sat_split_stroke {
  sat_polyline line;        /* processed stroke */
  double band;              /* blend width b_k (absolute, >= 0) */
  double extent;            /* region reach beyond the Voronoi border (>= band; > band: a source region,
                               band + margin, whose members past the band get blend weight 0) */
} sat_split_stroke;

/* Geodesic Voronoi split with blend bands. Stroke k's region: vertices ptr[k] .. ptr[k+1] (ascending)
 * with blend weights in [0, 1] (1 in its own cell). label: nearest stroke per vertex (-1: no stroke
 * reaches its component); dmin: that surface distance. stroke_component: the component of each
 * stroke's middle point's nearest vertex. */
typedef struct sat_split {
  size_t stroke_count, n;
  size_t *ptr;
  int32_t *vertex;
  double *blend;
  int32_t *label;
  double *dmin;
  int32_t *stroke_component;
} sat_split;
sat_status sat_split_compute(const sat_graph *graph, const double *positions, const sat_kdtree *tree,
                             const sat_split_stroke *strokes, size_t count, sat_split *r_split, sat_error *err);
void sat_split_free(sat_split *split);

/* Feet of a region's members (mask over n): members farther than radius (> 0) from the line, or on
 * the other side of a plane than their foot, leave the mask (SPEC §2.4's overrides); r_l[v] and
 * r_foot[3 v] (may be NULL) are written for the members kept. Returns their count;
 * *r_max_distance: the largest foot distance among them. */
size_t sat_region_restrict(const double *positions, size_t n, const sat_polyline *line, double radius,
                           const sat_plane *planes, size_t plane_count, uint8_t *mask, double *r_l, double *r_foot,
                           double *r_max_distance);

/* Uncovered target vertices follow the covered ones: harmonic extension of the displacements inside
 * a component that has covered vertices, a rigid fit of the nearest covered vertices for a component
 * that has none. The graph is borrowed and must outlive the fill. */
typedef struct sat_fill sat_fill;
typedef struct sat_fill_stats {
  size_t component_count;
  size_t harmonic_vertices;  /* uncovered vertices in components with covered vertices */
  size_t rigid_components;   /* components without any covered vertex */
  size_t rigid_vertices;
} sat_fill_stats;
sat_status sat_fill_create(const sat_graph *graph, const double *positions, const uint8_t *covered,
                           sat_fill **r_fill, sat_error *err);
void sat_fill_free(sat_fill *fill);
const sat_fill_stats *sat_fill_get_stats(const sat_fill *fill);
/* The component an unreached component follows, or -1 when it is reached (or nothing is covered). */
int32_t sat_fill_follows(const sat_fill *fill, size_t component);
/* vnew of the uncovered vertices from the displacements vnew - base of the covered ones. */
sat_status sat_fill_apply(sat_fill *fill, const double *base, double *vnew, sat_error *err);
/* Only the rigid part: the unreached components' vertices of vnew from their anchors' motion base -> vnew. */
void sat_fill_apply_rigid(const sat_fill *fill, const double *base, double *vnew);

/* ------------------------------------------------------------------------------------------------
 * mapping.c (SPEC §2.5)
 * --------------------------------------------------------------------------------------------- */

/* PCA box of the points positions[indices[i]] (or the first `count` points when indices is NULL):
 * r_axes row-major 3x3 (rows = unit axes, major first, right-handed), r_extents (max - min per axis,
 * guarded by 1e-6 x the largest), r_center (mean). */
void sat_pca_box(const double *positions, const int32_t *indices, size_t count, double r_axes[9],
                 double r_extents[3], double r_center[3]);

/* Default scale s0 from the two PCA boxes by `rule` (SPEC §2.5, T4). Returns 0 when an extent is
 * not positive and finite (an empty or single-point box), so the caller can name the pair. */
double sat_scale_from_boxes(const double source_extents[3], const double target_extents[3], sat_scale_rule rule);

/* Rotation-minimizing frames along a polyline by double reflection (Wang et al. 2008). The first
 * frame has its first column along the first tangent; r_frames: count x 9, row-major 3x3, columns
 * (tangent, normal, binormal). */
void sat_rmf_frames(const sat_polyline *line, double *r_frames);

/* Maps source ROI vertices into target space (SPEC §2.5):
 *   P^_j = A^t(l_j) + s0 R_j (P_j - foot_j),
 * with R_j = R (paper) or R_j = F_t(l_j) F_s(l_j)^T R (rmf). For each j in `indices` (count):
 * source_l[j] and source_foot[3 j .. 3 j + 2] are the source sketch feet, both indexed by source
 * VERTEX as sat_roi_compute writes them (r_l[v], r_foot[3 v]). rotation may be NULL (= I).
 * r_mapped: count x 3 (in the order of `indices`); r_rotations (may be NULL): count x 9, the
 * per-vertex R_j applied to displacements. The target's first RMF frame is the source's first frame
 * turned by the smallest rotation taking the first source tangent onto the first target tangent. */
sat_status sat_map_vertices(const double *source_positions, const int32_t *indices, size_t count,
                            const double *source_l, const double *source_foot,
                            const sat_polyline *source_line, const sat_polyline *target_line,
                            double s0, const double rotation[9], sat_map_rule rule,
                            double *r_mapped, double *r_rotations, sat_error *err);

/* ------------------------------------------------------------------------------------------------
 * mvc.c (SPEC §3.1)
 * --------------------------------------------------------------------------------------------- */

typedef enum sat_mvc_kind {
  SAT_MVC_GENERAL = 0,
  SAT_MVC_ON_VERTEX = 1,
  SAT_MVC_ON_FACE = 2,
  SAT_MVC_DEGENERATE = 3   /* no triangle contributed (x at infinity of every triangle), or x lies on
                              a virtual vertex (its direction is undefined); all weights are 0 */
} sat_mvc_kind;

/* Unnormalized robust MVC of x with respect to a closed, consistently oriented triangle cage
 * (Ju, Schaefer, Warren 2005). mu (may be NULL = all 1) marks virtual vertices with 0: they give
 * directions only, and their own weight is 0 (the paper's vertex at infinity). For ON_VERTEX and
 * ON_FACE the weights are the exact normalized coordinates. r_weights: cage_count (zeroed first).
 * scratch: room for 4 x cage_count doubles. The return value says which case applied; r_sum_all
 * (may be NULL) receives the sum of weights as if every mu were 1 (for the safeguard), on the same
 * scale as r_weights (ON_VERTEX: 1; ON_FACE: 1 / (real share of the face's barycentrics)). */
sat_mvc_kind sat_mvc_weights(const double x[3], const double *cage, size_t cage_count, const uint8_t *mu,
                             const int32_t *triangles, size_t triangle_count, double *r_weights,
                             double *scratch, double *r_sum_all);
/* The same with an edge table, bit-identical: tri_edges (3 per triangle) names the edge opposite
 * each corner, edges (2 per edge) its two cage vertices; the arc of each edge is computed once per
 * call into edge_scratch (6 x edge_count doubles) instead of once per triangle side. tri_edges NULL:
 * sat_mvc_weights. */
sat_mvc_kind sat_mvc_weights_edges(const double x[3], const double *cage, size_t cage_count, const uint8_t *mu,
                                   const int32_t *triangles, size_t triangle_count, const int32_t *tri_edges,
                                   const int32_t *edges, size_t edge_count, double *r_weights, double *scratch,
                                   double *edge_scratch, double *r_sum_all);

/* ------------------------------------------------------------------------------------------------
 * weights.c (SPEC §3.2–3.4): CSR weight matrices
 * --------------------------------------------------------------------------------------------- */

/* farfield.c: a cluster tree over one pair's source ROI, for far-field compressed weight rows. */
typedef struct sat_ftree {
  size_t node_count, member_count;
  int32_t *member;          /* member_count: ROI rank of each member, in tree order */
  int32_t *member_src;      /* member_count: source vertex index, tree order */
  double *member_q;         /* 3 x member_count: fit position minus origin, tree order */
  int32_t *node_range;      /* 2 x node: members [begin, end) */
  int32_t *node_child;      /* 2 x node: children (-1 for a leaf); a child's index exceeds its parent's */
  double *node_center;      /* 3 x node: member centroid (cage positions: the far test) */
  double *node_radius;      /* node: largest member distance from that centroid */
  double *node_fit_center;  /* 3 x node: member centroid in fit positions */
  double *node_inv_radius;  /* node: 1 / fit radius (0 for a point cluster) */
  double *node_lrange;      /* 2 x node: smallest and largest member l (window test) */
  double *node_cinv;        /* 12 x node: pseudo-inverse of C = sum q q^T, q = (fit - fit centroid) / fit
                               radius, as eigenvectors (3 rows) and inverse eigenvalues (3, 0 if dropped) */
  double *raw;              /* 12 x node: per-frame scratch */
  double *moment;           /* 12 x node: this frame's M1 (3 x 3, row-major) and S0 (3) */
  double origin[3];         /* fit-position centroid of the whole ROI */
} sat_ftree;

/* Builds the tree over n ROI vertices given by rank: cage positions pos (3n; the tree and the far
 * test live there), fit positions fit (3n; where a cluster's motion is fitted affinely: the source
 * rest positions, whose displacements dP are), source indices src, arc lengths l. The tree is
 * deterministic. On failure everything is freed (out of memory). */
sat_status sat_ftree_build(sat_ftree *tree, const double *pos, const double *fit, const int32_t *src, const double *l,
                           size_t n, sat_error *err);
void sat_ftree_free(sat_ftree *tree);
size_t sat_ftree_stack_size(const sat_ftree *tree);

/* One compressed row: near entries (source column, weight) and far entries (node, 4 coefficients).
 * The caller provides near room for every member and far room for every node. */
typedef struct sat_frow {
  int32_t *near_col;
  double *near_val;
  size_t near_count;
  int32_t *far_node;
  double *far_coef;
  size_t far_count;
} sat_frow;
/* Compresses the row lam (dense, by ROI rank; members whose l is outside [lo, hi] must have weight
 * 0) at x with opening ratio theta (a cluster is far when radius <= theta * distance). stack:
 * sat_ftree_stack_size entries. */
void sat_ftree_compress_row(const sat_ftree *tree, const double x[3], double theta, const double *lam, double lo,
                            double hi, int32_t *stack, sat_frow *out);
/* This frame's cluster moments from dP (3 per source vertex), into tree->moment. */
void sat_ftree_moments(const sat_ftree *tree, const double *dP);
/* d += the far entries' contributions (node[e], coef[4 e ..]) with the current moments. */
void sat_ftree_apply(const sat_ftree *tree, const int32_t *node, const double *coef, size_t count, double d[3]);

/* A weight matrix: exact CSR, plus (when far-field compression is on) far entries per row. */
typedef struct sat_csr {
  size_t rows;
  size_t cols;
  size_t *ptr;    /* rows + 1 */
  int32_t *col;   /* ptr[rows] */
  double *val;    /* ptr[rows] */
  /* far-field compression (NULL when off): row r's far entries are far_ptr[r] .. far_ptr[r + 1] */
  size_t *far_ptr;
  int32_t *far_node;
  double *far_coef; /* 4 per far entry */
  sat_ftree *tree;
} sat_csr;
void sat_csr_free(sat_csr *m);    /* frees the arrays and zeroes the struct */

/* Row flags of a weight matrix. */
enum {
  SAT_ROW_NORMAL = 0,
  SAT_ROW_KEEP_CENTROID = 1,   /* safeguard: keep-centroid weights (paper rule failed rho_min, its sum
                                  cancelled, x sat on a hole centroid, or its row failed the
                                  extrapolation guard while the keep-centroid row passed) */
  SAT_ROW_SHEPARD = 2,         /* last resort: Shepard weights over the window vertices */
  SAT_ROW_REJECTED = 4,        /* extrapolation guard: sum |lambda| > limit; the row holds the best
                                  fallback, to be used only if no other ROI covers the vertex
                                  (always with SAT_ROW_SHEPARD) */
  SAT_ROW_GROWN = 8            /* the window was grown to reach 4 triangles */
};

typedef struct sat_weights_input {
  const double *cage_positions;    /* mapped source positions P^, indexed by source vertex (cage_count x 3);
                                      only ROI vertices are read */
  size_t cage_count;               /* source vertex count (columns of W) */
  const int32_t *roi_triangles;    /* source ROI triangles (source vertex indices), roi_triangle_count x 3 */
  size_t roi_triangle_count;
  const double *cage_l;            /* normalized arc length on the source sketch, per source vertex */
  const double *query_positions;   /* target ROI vertex rest positions, query_count x 3 */
  const double *query_l;           /* normalized arc length on the target sketch, per query */
  size_t query_count;
  double window;                   /* r (<= 0: whole ROI) */
  sat_hole_rule hole;
  double rho_min;
  double extrapolation_limit;
  int threads;
  sat_progress_fn progress;        /* may be NULL; called from the calling thread only */
  void *progress_user;
  size_t window_bins;              /* 0: exact per-vertex windows (DEFAULT); b > 0: OPTION "cage cache
                                      per l-bin" (SPEC §3.3), every window centred at the centre of its
                                      l-bin of width window / b (16 = the SPEC's r/16) */
  const double *fit_positions;     /* far-field compression: source rest positions by source vertex
                                      (NULL: the cage positions) */
  double far_theta;                /* > 0: far-field compression with this opening ratio (farfield.c);
                                      0: the exact matrix */
  double *abs_sum_out;             /* optional, query_count: sum |lambda| of each row as built (before
                                      far-field compression), written during the build */
} sat_weights_input;

typedef struct sat_weights_stats {
  size_t keep_centroid_rows;
  size_t shepard_rows;
  size_t rejected_rows;
  size_t grown_windows;
  size_t nonmanifold_rows;         /* rows whose cage chained a loop through a non-manifold boundary
                                      vertex (smallest turn taken, SPEC §3.2 step 1) */
} sat_weights_stats;

/* Builds W (query_count x cage_count, rows normalized to sum 1, keep-centroid weights folded into
 * the loop vertices, columns ascending within a row, exact zeros left out; with far_theta > 0 the near entries come in cluster-tree
 * order instead, and W also holds the far entries and owns the tree) and r_flags (query_count
 * bytes, SAT_ROW_*; may be NULL). r_stats may be NULL. r_W is overwritten; free it with
 * sat_csr_free. On failure r_W is zeroed and r_flags, r_stats are not written. The extrapolation
 * guard is off when extrapolation_limit <= 0. Returns SAT_ERROR_CANCELLED when the progress
 * callback (called between chunks of queries, stage "weights") returns non-zero. */
sat_status sat_weights_build(const sat_weights_input *in, sat_csr *r_W, uint8_t *r_flags,
                             sat_weights_stats *r_stats, sat_error *err);

/* ------------------------------------------------------------------------------------------------
 * linalg.c (SPEC §5.3)
 * --------------------------------------------------------------------------------------------- */

/* 3x3 matrices are row-major double[9]. */
double sat_m3_det(const double m[9]);
int sat_m3_inverse(const double m[9], double r[9]);          /* 0 on success, -1 if singular */
void sat_m3_mul(const double a[9], const double b[9], double r[9]);
void sat_m3_transpose(const double m[9], double r[9]);
/* Symmetric eigen-decomposition by Jacobi: r_values descending, r_vectors rows = eigenvectors. */
void sat_m3_sym_eigen(const double s[9], double r_values[3], double r_vectors[9]);
/* Polar decomposition M = Q S (Higham scaled Newton, SVD fallback). Q orthogonal with
 * sign det Q = sign det M (a reflection when det M < 0) unless force_rotation, which always returns
 * the nearest rotation; S symmetric positive semi-definite (may be NULL). Returns the iterations
 * used (0 when the SVD path was taken). */
int sat_polar(const double m[9], int force_rotation, double r_q[9], double r_s[9]);
/* The same Q in closed form (no iteration) where M is well conditioned, else sat_polar's: the
 * smoother's per-frame path. Agrees with sat_polar to about 1e-13 (test_linalg). */
void sat_polar_fast(const double m[9], int force_rotation, double r_q[9]);

/* ------------------------------------------------------------------------------------------------
 * solver.c (SPEC §5.6): a symmetric sparse system factored once, solved many times
 * --------------------------------------------------------------------------------------------- */

/* A square sparse matrix in compressed sparse column form, both triangles stored, rows sorted
 * within each column, no duplicates. */
typedef struct sat_csc {
  size_t n;
  int32_t *colptr;  /* n + 1 */
  int32_t *row;     /* colptr[n] */
  double *val;      /* colptr[n] */
} sat_csc;
void sat_csc_free(sat_csc *m);

/* Sums duplicate triplets (i, j, x) into CSC with sorted rows. */
sat_status sat_csc_from_triplets(size_t n, const int32_t *ti, const int32_t *tj, const double *tx,
                                 size_t nz, sat_csc *r_m, sat_error *err);

typedef struct sat_factor sat_factor;
/* Factors m (copied) with `solver` (UMFPACK or CHOLMOD). UMFPACK warnings (singular matrix) are
 * errors; CHOLMOD failing SPD is an error. */
sat_status sat_factor_create(const sat_csc *m, sat_solver solver, sat_factor **r_factor, sat_error *err);
void sat_factor_free(sat_factor *factor);
/* Solves m y = b for `nrhs` right-hand sides stored column after column (b[c*n + i]).
 * Checks the result for NaN/Inf (SAT_ERROR_NUMERIC). */
sat_status sat_factor_solve(sat_factor *factor, const double *b, double *r_y, size_t nrhs, sat_error *err);

/* ------------------------------------------------------------------------------------------------
 * smooth.c (SPEC §5.1–5.5)
 * --------------------------------------------------------------------------------------------- */

typedef struct sat_smooth_input {
  const sat_mesh *rest;          /* target rest pose (mesh or point cloud) */
  const double *w_smooth;        /* per-vertex w^s (already W-multiplied, SPEC T8), vertex_count */
  const double *w_rigid;         /* per-vertex w^r */
  const double *w_length;        /* per-vertex w^l */
  const double *w_data;          /* per-vertex w^d */
  double radius;                 /* l */
  sat_weighting weighting;
  int el_rotated;
  int force_rotation;
  sat_solver solver;
  int threads;
} sat_smooth_input;

typedef struct sat_smoother sat_smoother;
/* Neighbourhoods, tetrahedra, validity flags, the normal matrix N and its factorization (once). */
sat_status sat_smoother_create(const sat_smooth_input *in, sat_smoother **r_smoother, sat_error *err);
void sat_smoother_free(sat_smoother *smoother);
/* Y minimizing E_s + E_r + E_l + E_d for a given V^new (vertex_count x 3). r_y: vertex_count x 3. */
sat_status sat_smoother_solve(sat_smoother *smoother, const double *vnew, double *r_y, sat_error *err);
/* Assembles N and the right-hand side for V^new from scratch (for tests: N must not depend on V^new).
 * r_N is overwritten (free with sat_csc_free); r_rhs: vertex_count x 3, column-major (c*n + i). */
sat_status sat_smoother_assemble(const sat_smoother *smoother, const double *vnew, sat_csc *r_N,
                                 double *r_rhs, sat_error *err);
size_t sat_smoother_matrix_nonzeros(const sat_smoother *smoother);
size_t sat_smoother_invalid_tetrahedra(const sat_smoother *smoother);

/* ------------------------------------------------------------------------------------------------
 * deform.c, align.c: the per-frame stages over the target ROIs (SPEC §3.5–3.7, §4, §6)
 * --------------------------------------------------------------------------------------------- */

/* One pair's target side, as the per-frame stages see it. Rows are the ROI's vertices in order. */
typedef struct sat_part {
  size_t count;               /* |T_k| */
  const int32_t *vertex;      /* count: target vertex index of each row */
  double *V;                  /* count x 3: this frame's V^(k) (scratch owned by the transfer) */
  double shift[3];            /* alignment translation t_k of this frame */
  const int32_t *boundary;    /* boundary_count rows of the ROI on its boundary dT_k */
  size_t boundary_count;
  double area;                /* rest area (alignment order) */
  double rest_center[3];      /* (5.2): rest centroid C of T_k */
  double rest_radius;         /* (5.2): mean rest distance to C */
} sat_part;

/* For every target vertex, the ROIs covering it: entries ptr[v] .. ptr[v+1] of (part, row, omega),
 * omega = w_sketch * W_i > 0 (SPEC §3.7). Rows rejected by the extrapolation guard are left out when
 * another ROI covers the vertex. */
typedef struct sat_cover {
  size_t vertex_count;
  size_t *ptr;                /* vertex_count + 1 */
  int32_t *part;
  int32_t *row;
  double *omega;
} sat_cover;
void sat_cover_free(sat_cover *cover);

/* deform.c: V^(k) = X + kappa * (W dP~) (DEFAULT, SPEC T5) or the literal (5.1); dP~ is indexed by
 * source vertex (3 per vertex). X: target rest positions. kappa: per row. literal_factor: L_s / L_t
 * (literal rule only). Writes part->V, and W's cluster moments when it is compressed (so one W is
 * not used by two frames at once). */
void sat_deform_part(sat_part *part, const sat_csr *W, const double *dP, const double *X,
                     const double *kappa, sat_eq51_rule rule, double literal_factor);
/* The same in two steps, so that the rows of all pairs can share one parallel loop: this frame's
 * cluster moments of W (a no-op for an exact W), then rows [begin, end) (independent of each other
 * and of how they are split). */
void sat_deform_moments(const sat_csr *W, const double *dP);
void sat_deform_rows(sat_part *part, const sat_csr *W, const double *dP, const double *X, const double *kappa,
                     sat_eq51_rule rule, double literal_factor, size_t begin, size_t end);
/* (5.2) "prevent shrinking" over the rows of part->V (SPEC §3.6). */
void sat_eq52_apply(sat_part *part, sat_eq52_rule rule);
/* Rest centroid and mean radius of the part's vertices, for (5.2). */
void sat_part_rest_stats(sat_part *part, const double *X);

/* align.c: the processing order (largest rest area first, ties by index) into r_order (part_count). */
void sat_align_order(const sat_part *parts, size_t part_count, size_t *r_order);
/* Alignment translations t_k of one frame (SPEC §4), written to parts[k].shift. r_scratch: room for
 * part_count bytes. */
void sat_align_shifts(sat_part *parts, size_t part_count, const size_t *order, const sat_cover *cover,
                      sat_align_rule rule, uint8_t *r_scratch);
/* Multi-ROI weighted average (SPEC §3.7): covered vertices get the omega-weighted mean of
 * V^(k) + t_k, uncovered ones their rest position X. r_vnew: vertex_count x 3. */
void sat_average(const sat_part *parts, const sat_cover *cover, const double *X, double *r_vnew);

/* deform.c: corrected eq. (12), SPEC §6: r = (1 - t) a + t b over count x 3 doubles. */
void sat_interp_linear(const double *a, const double *b, size_t count, double t, double *r);

/* ------------------------------------------------------------------------------------------------
 * gradient.c: gradient-domain transfer (SPEC §11.1, Sumner & Popović 2004)
 * --------------------------------------------------------------------------------------------- */

/* One pair as the gradient stage sees it. Pointers are borrowed for the handle's lifetime. */
typedef struct sat_gradient_pair {
  size_t source;               /* which of the frame's source position arrays this pair reads */
  const double *source_rest;   /* the source's rest positions, 3 per source vertex */
  const double *mapped;        /* mapped source positions P^ (SPEC §2.5), 3 per source vertex (ROI read) */
  const int32_t *triangles;    /* the source ROI triangles, triangle_count x 3 source vertex indices */
  size_t triangle_count;
  const double *rotation;      /* 9: the pair's R (paper map); NULL: I, or rot_vertex */
  const double *rot_vertex;    /* rmf: 9 per source vertex (F_t F_s^T R), or NULL */
  double scale;                /* s0 of the map: the mapped source's rest is scaled by s0 */
  double length_ratio;         /* L_t / L_s: the displacement factor of (5.1) (SPEC T5) */
  const int32_t *source_label; /* regions "split": the nearest stroke (slot) of every source vertex
                                  (regions.c), or NULL: the correspondence takes any ROI triangle */
  int32_t slot;                /* this pair's stroke among its source's (source_label's values) */
} sat_gradient_pair;

typedef struct sat_gradient_input {
  const sat_mesh *rest;           /* target rest (a triangle mesh); its triangles are borrowed */
  const sat_gradient_pair *pairs;
  size_t pair_count;
  const double *pair_weight;      /* pair_count x vertex_count: the cover's omega of pair k at vertex v
                                     (0: the pair does not cover v) */
  const double *pair_motion;      /* pair_count x vertex_count: key scale s (SPEC §2.6) at v; NULL: 1 */
  double spacing;                 /* h: the target's mean edge length */
  double data_weight;             /* lambda: weight of a vertex on a pair's mapped source surface toward
                                     its surface-carried position, relative to the gradient term
                                     (lambda exp(-(d / (sigma h))^2) a_v / h^2, d its distance) */
  const double *row_reliability;  /* the MVC anchor: pair_count x vertex_count in [0, 1], how far pair
                                     k's MVC row of v is to be trusted (0: rejected or fallback); NULL:
                                     the surface anchor (no MVC positions) */
  double data_floor;              /* placement weight of every vertex, floor a_v / h^2: toward its MVC
                                     position (times the rows' reliability, at least 0.01), with the
                                     surface anchor toward its surface-carried position, with the fit
                                     anchor toward its fitted position (gradient.c, build_fit) */
  sat_gradient_anchor anchor;     /* what the floor pulls toward (SAT_ANCHOR_MVC needs row_reliability) */
  double sigma;                   /* the distance scale above, in mean edge lengths h; a triangle
                                     whose corners all lie within sigma h of a pair's mapped surface
                                     takes the gradient of their carried positions; <= 0: off */
  double normal_cos;              /* correspondence: smallest cosine between target and source normal */
  int uncovered_rest;             /* fill "rest": a vertex no pair covers is held at its rest position
                                     by a stiff data term, and a triangle none of whose corners a pair
                                     covers takes I (the caller puts those vertices back exactly at
                                     rest after the solve) */
  sat_solver solver;              /* CHOLMOD (default) or UMFPACK */
  int threads;
  const struct sat_gradient *previous; /* a rebind: the previous handle, whose pairs' searches are taken
                                          where their inputs are the same (read only; may be NULL) */
} sat_gradient_input;

typedef struct sat_gradient sat_gradient;
/* Correspondences, gradient operator, data weights, the normal matrix and its factorization. */
sat_status sat_gradient_create(const sat_gradient_input *in, sat_gradient **r_gradient, sat_error *err);
void sat_gradient_free(sat_gradient *gradient);
/* Positions x (vertex_count x 3) best matching this frame's carried gradients and the data term
 * toward the surface-carried positions and, with the MVC anchor, toward data_positions (vertex_count
 * x 3, the MVC positions; NULL with the surface anchor). source_positions[s]: source s's frame. */
sat_status sat_gradient_solve(sat_gradient *gradient, const double *const *source_positions,
                              const double *data_positions, double *r_x, sat_error *err);
/* The gradient transfer's automatic scale s0 of one pair: the mapped source region is base + s dir (3
 * per source vertex, read at the triangles' corners); returns in *r_scale (in: the starting scale)
 * and r_shift the s and the shift t (|t| <= spacing) whose mapped surface base + s dir + t lies
 * nearest the target ROI's vertices query (robust least squares, a vertex beyond 3 spacing from the
 * surface left out), so that a target lying on the source gets s0 = 1 whatever its regions' PCA
 * boxes say. */
sat_status sat_gradient_fit_scale(const double *base, const double *dir, const int32_t *triangles,
                                  size_t triangle_count, const double *query, size_t query_count, double spacing,
                                  double *r_scale, double r_shift[3], sat_error *err);
/* The local correction of a pair's map where its target lies on the mapped source (after
 * sat_gradient_fit_scale kept its fit): an offset field o(l) along the stroke (piecewise linear in
 * the source's normalized arc length source_l, knots every 2 spacings of line_length) and the scale,
 * refitted jointly so that the target ROI's vertices lie on base + s dir + shift + o(l) (point to
 * plane, |o| <= spacing). Writes the offsets, 3 per source vertex at the triangles' corners, into
 * r_offset (left as it is when the fit is not kept) and the scale into *r_scale. */
sat_status sat_gradient_fit_offsets(const double *base, const double *dir, const double *source_l,
                                    const int32_t *triangles, size_t triangle_count, const double *query,
                                    size_t query_count, double spacing, double line_length, double *r_scale,
                                    const double shift[3], double *r_offset, sat_error *err);
size_t sat_gradient_matrix_nonzeros(const sat_gradient *gradient);
size_t sat_gradient_incompatible(const sat_gradient *gradient); /* correspondences without a compatible normal */
size_t sat_gradient_uncovered(const sat_gradient *gradient);    /* target triangles with gradient I */
size_t sat_gradient_carried(const sat_gradient *gradient);     /* target triangles carried on a mapped surface */
size_t sat_gradient_reused(const sat_gradient *gradient);      /* pairs whose searches came from in->previous */
/* 1 when the factorization is in->previous's (the same matrix), borrowed until sat_gradient_adopt. */
int sat_gradient_factor_reused(const sat_gradient *gradient);
/* The rebind succeeded: a factorization borrowed from previous now belongs to gradient (previous
 * forgets it, and may then be freed). */
void sat_gradient_adopt(sat_gradient *gradient, sat_gradient *previous);
/* This frame's blended target gradients (9 per target triangle, row-major) and the data weights per
 * vertex (which = 0: toward the surface-carried position, 1: toward the MVC position, NULL with the
 * surface anchor), for tests. */
const double *sat_gradient_target_gradients(const sat_gradient *gradient);
const double *sat_gradient_data_weights(const sat_gradient *gradient, int which);

/* ------------------------------------------------------------------------------------------------
 * rebind.c: 128-bit digests of bind inputs (a stage is reused only when its digest is the same)
 * --------------------------------------------------------------------------------------------- */
typedef struct sat_digest {
  uint64_t a, b;
} sat_digest;
void sat_digest_init(sat_digest *d, uint64_t tag);  /* tag: which stage the digest is for */
void sat_digest_bytes(sat_digest *d, const void *data, size_t size); /* data may be NULL when size is 0 */
void sat_digest_double(sat_digest *d, double v);
void sat_digest_size(sat_digest *d, size_t v);
void sat_digest_digest(sat_digest *d, const sat_digest *other);
int sat_digest_equal(const sat_digest *x, const sat_digest *y);
void sat_digest_options(sat_digest *d, const sat_options *o);  /* every schema field, not the padding */
void sat_digest_mesh(sat_digest *d, const double *positions, size_t vertex_count, const int32_t *triangles,
                     size_t triangle_count);
void sat_digest_sketch(sat_digest *d, const sat_sketch *s); /* the caller's raw sketch */

/* ------------------------------------------------------------------------------------------------
 * contour.c: see the public header (sat_contour_*)
 * --------------------------------------------------------------------------------------------- */

#endif /* SAT_INTERNAL_H */

/*
 * roi.c — regions of interest and keyed values along the target sketch (paper §3.1, §3.3;
 * SPEC §2.4, §2.6, §8):
 *  - S = { v : dist(v, sketch) < d } (strict, distance to the segments), then for every separating
 *    plane (q, n) keep v only if sign(n.(v - q)) == sign(n.(foot(v) - q)): the vertex must lie on
 *    the same side as its own foot point;
 *  - OPTION --roi-connected: keep the components, through mesh edges inside the ROI, that contain the
 *    ROI vertex nearest to each sketch point;
 *  - W and s keyed along the sketch: piecewise linear in normalized arc length, constant outside.
 *
 * Speed: the nearest-point search of SPEC §2.3 runs over blocks of segments with bounding boxes; a
 * block is skipped when its box is farther than the best distance so far (starting at the radius),
 * so vertices far from the sketch cost a few box tests. The per-segment arithmetic and the strict
 * '<' order are those of sat_polyline_nearest, so members get exactly its foot and parameter.
 */
#include "sat_internal.h"

#include <math.h>
#include <string.h>

#define BLOCK 8

typedef struct seg_block {
  double lo[3], hi[3];
} seg_block;

static void build_blocks(const sat_polyline *line, seg_block *blocks, size_t block_count) {
  const size_t segs = line->count - 1;
  for (size_t b = 0; b < block_count; b++) {
    seg_block *bk = &blocks[b];
    const size_t first = b * BLOCK, last = first + BLOCK < segs ? first + BLOCK : segs; /* points first..last */
    for (int a = 0; a < 3; a++) bk->lo[a] = bk->hi[a] = line->points[3 * first + a];
    for (size_t i = first + 1; i <= last; i++)
      for (int a = 0; a < 3; a++) {
        const double v = line->points[3 * i + a];
        if (v < bk->lo[a]) bk->lo[a] = v;
        if (v > bk->hi[a]) bk->hi[a] = v;
      }
  }
}

/* Squared distance from x to the segments of block bi (a bound, not a winner). */
static double block_min_dist2(const sat_polyline *line, size_t bi, const double x[3]) {
  const size_t segs = line->count - 1, end = (bi + 1) * BLOCK < segs ? (bi + 1) * BLOCK : segs;
  double best = INFINITY;
  for (size_t i = bi * BLOCK; i < end; i++) {
    const double *a = line->points + 3 * i;
    double e[3], w[3], c[3];
    sat_v3_sub(e, a + 3, a);
    sat_v3_sub(w, x, a);
    const double ee = sat_v3_dot(e, e), we = sat_v3_dot(w, e);
    double d2;
    if (ee == 0.0 || we <= 0.0) {
      d2 = sat_v3_dot(w, w);
    } else if (we >= ee) {
      sat_v3_sub(w, x, a + 3);
      d2 = sat_v3_dot(w, w);
    } else {
      sat_v3_cross(c, w, e);
      d2 = sat_v3_dot(c, c) / ee;
    }
    if (d2 < best) best = d2;
  }
  return best;
}

/* SPEC §2.3 restricted to feet closer than sqrt(cutoff2). Returns 0 when there is none; otherwise
 * fills r_foot exactly as sat_polyline_nearest would. *hint is a block near x (the previous
 * vertex's): its distance only tightens the pruning bound, the scan itself stays in arc-length
 * order with strict '<', so ties still go to the smallest arc length. */
static int nearest_within(const sat_polyline *line, const seg_block *blocks, size_t block_count, const double x[3],
                          double cutoff2, size_t *hint, sat_foot *r_foot) {
  const double *P = line->points;
  const size_t segs = line->count - 1;
  double best = cutoff2;
  if (*hint < block_count) {
    const double hb = block_min_dist2(line, *hint, x) * (1.0 + 1e-9);
    if (hb < best) best = hb;
  }
  size_t seg = 0;
  int where = -1; /* -1: none, 0: start vertex, 1: end vertex, 2: inside */
  for (size_t bi = 0; bi < block_count; bi++) {
    const seg_block *bk = &blocks[bi];
    double lb = 0.0;
    for (int a = 0; a < 3; a++) {
      const double g = x[a] < bk->lo[a] ? bk->lo[a] - x[a] : (x[a] > bk->hi[a] ? x[a] - bk->hi[a] : 0.0);
      lb += g * g;
    }
    /* the slack keeps near-ties (where rounding could reorder) inside the exact comparison */
    if (lb > best * (1.0 + 1e-9)) continue;
    const size_t end = (bi + 1) * BLOCK < segs ? (bi + 1) * BLOCK : segs;
    for (size_t i = bi * BLOCK; i < end; i++) sat_segment_nearest(x, P + 3 * i, P + 3 * i + 3, i, &best, &seg, &where);
  }
  if (where < 0) return 0;
  *hint = seg / BLOCK;
  const double *a = P + 3 * seg, *b = a + 3;
  double t = 0.0;
  if (where == 1) {
    t = 1.0;
    memcpy(r_foot->foot, b, 3 * sizeof(double));
  } else if (where == 2) {
    double e[3], w[3];
    sat_v3_sub(e, b, a);
    sat_v3_sub(w, x, a);
    t = sat_v3_dot(w, e) / sat_v3_dot(e, e);
    for (int k = 0; k < 3; k++) r_foot->foot[k] = a[k] + t * e[k];
  } else {
    memcpy(r_foot->foot, a, 3 * sizeof(double));
  }
  r_foot->distance = sat_v3_dist(x, r_foot->foot);
  r_foot->segment = seg;
  r_foot->t = t;
  const double L = line->length;
  const double s = line->cum[seg] + t * (line->cum[seg + 1] - line->cum[seg]);
  r_foot->l = L > 0.0 ? fmin(1.0, fmax(0.0, s / L)) : 0.0;
  return 1;
}

static int sign_of(double x) { return (x > 0.0) - (x < 0.0); }

/* The arguments of sat_roi_compute, before anything is allocated. */
static sat_status check_roi_args(const double *positions, size_t vertex_count, const sat_polyline *line, double radius,
                                 const sat_plane *planes, size_t plane_count, int connected,
                                 const sat_adjacency *adjacency, const uint8_t *r_mask, const size_t *r_count,
                                 sat_error *err) {
  if ((vertex_count > 0 && !positions) || !r_mask || !r_count)
    return sat_fail(err, SAT_ERROR_ARGUMENT, "roi", -1, "ROI: the positions or an output array is missing");
  if (!line || !line->points || !line->cum || line->count < 2)
    return sat_fail(err, SAT_ERROR_ARGUMENT, "roi", -1, "ROI: the sketch needs at least 2 points, it has %zu",
                    line ? line->count : (size_t)0);
  if (!(radius > 0.0) || !isfinite(radius))
    return sat_fail(err, SAT_ERROR_ARGUMENT, "roi", -1, "ROI: the distance threshold must be positive and finite, not %g",
                    radius);
  if (plane_count > 0 && !planes)
    return sat_fail(err, SAT_ERROR_ARGUMENT, "roi", -1, "ROI: %zu separating planes were announced but none given",
                    plane_count);
  for (size_t p = 0; p < plane_count; p++) {
    const double *q = planes[p].point, *nn = planes[p].normal;
    if (!isfinite(q[0] + q[1] + q[2] + nn[0] + nn[1] + nn[2]) || sat_v3_dot(nn, nn) == 0.0)
      return sat_fail(err, SAT_ERROR_ARGUMENT, "roi", (long)p,
                      "separating plane %zu needs a finite point and a non-zero normal (normal %g, %g, %g)", p, nn[0],
                      nn[1], nn[2]);
  }
  if (connected && adjacency && adjacency->vertex_count != vertex_count)
    return sat_fail(err, SAT_ERROR_ARGUMENT, "roi", -1, "ROI: the adjacency has %zu vertices but the mesh has %zu",
                    adjacency->vertex_count, vertex_count);
  for (size_t v = 0; v < vertex_count; v++) {
    const double *x = positions + 3 * v;
    if (!isfinite(x[0]) || !isfinite(x[1]) || !isfinite(x[2]))
      return sat_fail(err, SAT_ERROR_ARGUMENT, "roi", (long)v, "vertex %zu has a NaN or infinite coordinate", v);
  }

  return SAT_OK;
}

/* roi_connected: keeps the members (mask 1) that the sketch reaches: seeds are the member nearest to
 * each sketch point, then a breadth-first walk over edges whose two ends are members. Leaves mask
 * 0/1 and returns the new count in *r_count. */
static sat_status keep_connected(const double *positions, size_t vertex_count, const sat_polyline *line,
                                 const sat_adjacency *adjacency, uint8_t *mask, size_t *r_count, sat_error *err) {
  const size_t count = *r_count;
  sat_status st = SAT_OK;
  int32_t *members = sat_malloc(count * sizeof *members), *queue = sat_malloc(count * sizeof *queue);
  double *member_pos = sat_malloc(3 * count * sizeof *member_pos);
  sat_kdtree *tree = NULL;
  if (!members || !member_pos || !queue) {
    st = sat_fail_oom(err, "roi");
    goto cleanup;
  }
  size_t m = 0;
  for (size_t v = 0; v < vertex_count; v++)
    if (mask[v]) {
      members[m] = (int32_t)v;
      memcpy(member_pos + 3 * m, positions + 3 * v, 3 * sizeof(double));
      m++;
    }
  st = sat_kdtree_create(member_pos, count, &tree, err);
  if (st != SAT_OK) goto cleanup;
  /* mask: 1 = member not reached yet, 2 = reached */
  size_t head = 0, tail = 0;
  for (size_t k = 0; k < line->count; k++) {
    int32_t nearest_member;
    if (sat_kdtree_knn(tree, line->points + 3 * k, 1, &nearest_member, NULL) != 1) continue;
    const int32_t v = members[nearest_member];
    if (mask[v] == 1) {
      mask[v] = 2;
      queue[tail++] = v;
    }
  }
  while (head < tail) {
    const int32_t v = queue[head++];
    for (size_t e = adjacency->ptr[v]; e < adjacency->ptr[v + 1]; e++) {
      const int32_t u = adjacency->col[e];
      if (mask[u] == 1) {
        mask[u] = 2;
        queue[tail++] = u;
      }
    }
  }
  *r_count = tail;
  for (size_t v = 0; v < vertex_count; v++) mask[v] = mask[v] == 2;
cleanup:
  sat_free(members);
  sat_free(member_pos);
  sat_free(queue);
  sat_kdtree_free(tree);
  return st;
}

sat_status sat_roi_compute(const double *positions, size_t vertex_count, const sat_polyline *line, double radius,
                           const sat_plane *planes, size_t plane_count, int connected, const sat_adjacency *adjacency,
                           uint8_t *r_mask, double *r_l, double *r_foot, size_t *r_count, sat_error *err) {
  sat_status st = check_roi_args(positions, vertex_count, line, radius, planes, plane_count, connected, adjacency,
                                 r_mask, r_count, err);
  if (st != SAT_OK) return st;
  const int use_components = connected && adjacency != NULL;
  const size_t block_count = (line->count - 2) / BLOCK + 1;
  seg_block *blocks = sat_malloc(block_count * sizeof *blocks);
  uint8_t *mask = sat_malloc(vertex_count ? vertex_count : 1);
  double *l = sat_malloc((vertex_count ? vertex_count : 1) * sizeof *l);
  double *foot = sat_malloc((vertex_count ? 3 * vertex_count : 1) * sizeof *foot);
  if (!blocks || !mask || !l || !foot) {
    st = sat_fail_oom(err, "roi");
    goto cleanup;
  }
  build_blocks(line, blocks, block_count);

  const double r2 = radius * radius;
  size_t count = 0, hint = 0;
  for (size_t v = 0; v < vertex_count; v++) {
    const double *x = positions + 3 * v;
    sat_foot f;
    mask[v] = 0;
    /* the squared cutoff is a hair above r^2 so that the final, literal test decides */
    if (!nearest_within(line, blocks, block_count, x, r2 * (1.0 + 1e-12), &hint, &f) || !(f.distance < radius)) continue;
    int keep = 1;
    for (size_t p = 0; p < plane_count && keep; p++) {
      double dv[3], df[3];
      sat_v3_sub(dv, x, planes[p].point);
      sat_v3_sub(df, f.foot, planes[p].point);
      keep = sign_of(sat_v3_dot(planes[p].normal, dv)) == sign_of(sat_v3_dot(planes[p].normal, df));
    }
    if (!keep) continue;
    mask[v] = 1;
    l[v] = f.l;
    memcpy(foot + 3 * v, f.foot, 3 * sizeof(double));
    count++;
  }

  if (use_components && count > 0) {
    st = keep_connected(positions, vertex_count, line, adjacency, mask, &count, err);
    if (st != SAT_OK) goto cleanup;
  }

  /* outputs, only now that nothing can fail */
  for (size_t v = 0; v < vertex_count; v++) {
    r_mask[v] = mask[v];
    if (!mask[v]) continue;
    if (r_l) r_l[v] = l[v];
    if (r_foot) memcpy(r_foot + 3 * v, foot + 3 * v, 3 * sizeof(double));
  }
  *r_count = count;
cleanup:
  sat_free(blocks);
  sat_free(mask);
  sat_free(l);
  sat_free(foot);
  return st;
}

double sat_keys_eval(const sat_key *keys, size_t key_count, double l, int which) {
  if (!keys || key_count == 0) return 1.0;
#define KEY_VALUE(k) (which ? keys[k].scale : keys[k].weight)
  if (l >= keys[key_count - 1].at) return KEY_VALUE(key_count - 1);
  if (!(l > keys[0].at)) return KEY_VALUE(0); /* also NaN: the first key */
  /* last key with at <= l; then keys[i].at <= l < keys[i + 1].at, so the interval is not empty */
  size_t lo = 0, hi = key_count - 1;
  while (hi - lo > 1) {
    size_t mid = lo + (hi - lo) / 2;
    if (keys[mid].at <= l)
      lo = mid;
    else
      hi = mid;
  }
  const double a = keys[lo].at, b = keys[lo + 1].at;
  const double f = (l - a) / (b - a);
  const double v = KEY_VALUE(lo) + f * (KEY_VALUE(lo + 1) - KEY_VALUE(lo));
#undef KEY_VALUE
  return v;
}

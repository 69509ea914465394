/*
 * sketch.c — sketch processing (paper §3.1; SPEC §2.1–2.3, §8):
 *  - projection of raw stroke samples onto the surface (first hit) or inside the mesh (midpoint of
 *    the first two hits), by rays along the view direction or from per-point eye positions;
 *  - cleaning, a uniform cubic B-spline with the raw points as control points and phantom end
 *    points Q_{-1} = 2Q_0 - Q_1, Q_n = 2Q_{n-1} - Q_{n-2} (so the curve interpolates both ends; this
 *    one operator is the paper's "interpolate, then smooth"), 16 samples per span, and uniform
 *    arc-length resampling to N = clamp(round(L/h) + 1, 8, max) points;
 *  - cumulative arc length, nearest point with feet inside segments (ties to the smallest arc
 *    length, SPEC §2.3) and the point at a normalized arc length.
 */
#include "sat_internal.h"

#include <math.h>
#include <string.h>

#define SAMPLES_PER_SPAN 16
#define PICK_HITS 64

static int finite3(const double *p) { return isfinite(p[0]) && isfinite(p[1]) && isfinite(p[2]); }

sat_status sat_sketch_project(const sat_picker *picker, const sat_sketch *sketch, double *r_points, size_t *r_count,
                              sat_error *err) {
  if (!sketch || !r_points || !r_count)
    return sat_fail(err, SAT_ERROR_ARGUMENT, "sketch", -1, "sketch projection: the sketch or an output is missing");
  const size_t n = sketch->point_count;
  if (n == 0 || !sketch->points)
    return sat_fail(err, SAT_ERROR_ARGUMENT, "sketch", -1, "the sketch has no points (point_count %zu)", n);
  for (size_t i = 0; i < n; i++)
    if (!finite3(sketch->points + 3 * i))
      return sat_fail(err, SAT_ERROR_ARGUMENT, "sketch", (long)i, "sketch point %zu has a NaN or infinite coordinate", i);
  if (sketch->mode == SAT_SKETCH_AS_IS) {
    memcpy(r_points, sketch->points, 3 * n * sizeof(double));
    *r_count = n;
    return SAT_OK;
  }
  if (sketch->mode != SAT_SKETCH_SURFACE && sketch->mode != SAT_SKETCH_INSIDE)
    return sat_fail(err, SAT_ERROR_ARGUMENT, "sketch", -1, "unknown sketch mode %d (use 0 as-is, 1 surface, 2 inside)",
                    (int)sketch->mode);
  if (!picker)
    return sat_fail(err, SAT_ERROR_ARGUMENT, "sketch", -1, "sketch projection needs the mesh to cast rays against");
  if (sketch->origins) {
    for (size_t i = 0; i < n; i++) {
      if (!finite3(sketch->origins + 3 * i))
        return sat_fail(err, SAT_ERROR_ARGUMENT, "sketch", (long)i, "sketch origin %zu has a NaN or infinite coordinate",
                        i);
      if (sat_v3_dist(sketch->origins + 3 * i, sketch->points + 3 * i) == 0.0)
        return sat_fail(err, SAT_ERROR_ARGUMENT, "sketch", (long)i,
                        "sketch point %zu coincides with its eye position, so it defines no ray", i);
    }
  } else if (!finite3(sketch->view) || sat_v3_dot(sketch->view, sketch->view) == 0.0) {
    return sat_fail(err, SAT_ERROR_ARGUMENT, "sketch", -1,
                    "the sketch's view direction (%g, %g, %g) must be finite and non-zero", sketch->view[0],
                    sketch->view[1], sketch->view[2]);
  }
  double *kept = sat_malloc(3 * n * sizeof *kept);
  if (!kept) return sat_fail_oom(err, "sketch");
  const size_t need = sketch->mode == SAT_SKETCH_INSIDE ? 2 : 1;
  size_t m = 0;
  for (size_t i = 0; i < n; i++) {
    const double *p = sketch->points + 3 * i;
    double o[3], d[3], t[PICK_HITS], hits[3 * PICK_HITS];
    if (sketch->origins) {
      memcpy(o, sketch->origins + 3 * i, sizeof o);
      sat_v3_sub(d, p, o);
    } else {
      memcpy(o, p, sizeof o);
      memcpy(d, sketch->view, sizeof d);
    }
    size_t nh = sat_picker_hits(picker, o, d, t, hits, PICK_HITS);
    /* From an eye, only what lies in front of it counts (SPEC §2.1: t > 0); a bare view direction
     * means the whole line, seen from infinitely far back. */
    size_t first = 0;
    if (sketch->origins)
      while (first < nh && !(t[first] > 0.0)) first++;
    if (nh - first < need) continue;
    const double *h0 = hits + 3 * first;
    if (need == 1) {
      memcpy(kept + 3 * m, h0, 3 * sizeof(double));
    } else {
      for (int a = 0; a < 3; a++) kept[3 * m + a] = 0.5 * (h0[a] + h0[3 + a]);
    }
    m++;
  }
  sat_status st = SAT_OK;
  if (m < 2) {
    st = sat_fail(err, SAT_ERROR_GEOMETRY, "sketch", -1,
                  sketch->mode == SAT_SKETCH_INSIDE
                      ? "only %zu of the %zu sketch points have a ray that passes through the mesh (two hits); "
                        "draw the stroke across the part"
                      : "only %zu of the %zu sketch points have a ray that hits the mesh; draw the stroke over the mesh",
                  m, n);
  } else {
    memcpy(r_points, kept, 3 * m * sizeof(double));
    *r_count = m;
  }
  sat_free(kept);
  return st;
}

/* Uniform cubic B-spline segment, SPEC §2.2: control points a = Q_{i-1}, b = Q_i, c = Q_{i+1},
 * d = Q_{i+2}, u in [0, 1]. */
static void bspline_point(const double *a, const double *b, const double *c, const double *d, double u, double r[3]) {
  const double u2 = u * u, u3 = u2 * u, v = 1.0 - u;
  const double w0 = v * v * v, w1 = 3.0 * u3 - 6.0 * u2 + 4.0, w2 = -3.0 * u3 + 3.0 * u2 + 3.0 * u + 1.0, w3 = u3;
  for (int k = 0; k < 3; k++) r[k] = (w0 * a[k] + w1 * b[k] + w2 * c[k] + w3 * d[k]) / 6.0;
}

/* Step 1 of sat_sketch_resample, the cleaning: drops points closer than 1e-3 mean raw segment
 * lengths to the last kept one; the last raw point replaces a too-close predecessor so that the
 * stroke keeps its end. Writes the kept points to q (room for raw_count) and returns their count. */
static size_t clean_points(const double *raw, size_t raw_count, double raw_length, double *q) {
  const double min_gap = 1e-3 * raw_length / (double)(raw_count - 1);
  size_t n = 1;
  memcpy(q, raw, 3 * sizeof(double));
  for (size_t i = 1; i < raw_count; i++) {
    const double *p = raw + 3 * i;
    if (sat_v3_dist(p, q + 3 * (n - 1)) >= min_gap) {
      memcpy(q + 3 * n, p, 3 * sizeof(double));
      n++;
    } else if (i == raw_count - 1 && n > 1) {
      memcpy(q + 3 * (n - 1), p, 3 * sizeof(double));
    }
  }
  return n;
}

/* OPTION --sketch-presmooth m: half-step Laplacian passes on the control polygon, ends fixed. */
static void presmooth_polygon(double *q, size_t n, size_t passes) {
  for (size_t pass = 0; pass < passes && n > 2; pass++) {
    double prev[3];
    memcpy(prev, q, sizeof prev);
    for (size_t i = 1; i + 1 < n; i++) {
      double cur[3];
      memcpy(cur, q + 3 * i, sizeof cur);
      for (int a = 0; a < 3; a++) q[3 * i + a] = cur[a] + 0.5 * (0.5 * (prev[a] + q[3 * (i + 1) + a]) - cur[a]);
      memcpy(prev, cur, sizeof prev);
    }
  }
}

/* Step 4: count points at uniform arc length k L / (count - 1) on the dense curve (cum: its
 * cumulative chord lengths), both ends exact. */
static void resample_uniform(const double *dense, const double *cum, size_t dense_count, double length, size_t count,
                             double *r_points) {
  memcpy(r_points, dense, 3 * sizeof(double));
  size_t j = 0;
  for (size_t k = 1; k + 1 < count; k++) {
    const double s = (double)k * length / (double)(count - 1);
    /* largest j with cum[j] <= s < cum[j + 1]; s increases with k, so search forward from the last j */
    size_t lo = j, hi = dense_count - 1;
    while (hi - lo > 1) {
      size_t mid = lo + (hi - lo) / 2;
      if (cum[mid] <= s)
        lo = mid;
      else
        hi = mid;
    }
    j = lo;
    const double seg = cum[j + 1] - cum[j];
    const double f = seg > 0.0 ? (s - cum[j]) / seg : 0.0;
    for (int a = 0; a < 3; a++) r_points[3 * k + a] = dense[3 * j + a] + f * (dense[3 * (j + 1) + a] - dense[3 * j + a]);
  }
  memcpy(r_points + 3 * (count - 1), dense + 3 * (dense_count - 1), 3 * sizeof(double));
}

sat_status sat_sketch_resample(const double *raw, size_t raw_count, double spacing, size_t presmooth,
                               double *r_points, size_t max_points, size_t *r_count, sat_error *err) {
  if (!raw || !r_points || !r_count)
    return sat_fail(err, SAT_ERROR_ARGUMENT, "sketch", -1, "sketch resampling: an input or output is missing");
  if (max_points < 8)
    return sat_fail(err, SAT_ERROR_ARGUMENT, "sketch", -1, "a processed sketch needs room for at least 8 points, not %zu",
                    max_points);
  if (!(spacing > 0.0) || !isfinite(spacing))
    return sat_fail(err, SAT_ERROR_ARGUMENT, "sketch", -1,
                    "the sketch sampling step (mean mesh spacing) must be positive and finite, not %g", spacing);
  if (raw_count < 2)
    return sat_fail(err, SAT_ERROR_GEOMETRY, "sketch", -1, "a sketch needs at least 2 points, this one has %zu",
                    raw_count);
  for (size_t i = 0; i < raw_count; i++)
    if (!finite3(raw + 3 * i))
      return sat_fail(err, SAT_ERROR_ARGUMENT, "sketch", (long)i, "sketch point %zu has a NaN or infinite coordinate", i);

  sat_status st = SAT_OK;
  double *q = NULL, *dense = NULL, *cum = NULL;
  double raw_length = 0.0;
  for (size_t i = 1; i < raw_count; i++) raw_length += sat_v3_dist(raw + 3 * i, raw + 3 * (i - 1));
  if (!(raw_length > 0.0)) {
    st = sat_fail(err, SAT_ERROR_GEOMETRY, "sketch", -1, "all %zu sketch points coincide: the sketch has no length",
                  raw_count);
    goto cleanup;
  }

  /* 1. Clean: drop points closer than 1e-3 mean raw segment lengths to the last kept one; the last
   *    raw point replaces a too-close predecessor so that the stroke keeps its end. */
  q = sat_malloc(3 * raw_count * sizeof *q);
  if (!q) {
    st = sat_fail_oom(err, "sketch");
    goto cleanup;
  }
  size_t n = clean_points(raw, raw_count, raw_length, q);
  if (n < 2) {
    st = sat_fail(err, SAT_ERROR_GEOMETRY, "sketch", -1,
                  "after removing coincident samples, fewer than 2 of the %zu sketch points remain", raw_count);
    goto cleanup;
  }

  presmooth_polygon(q, n, presmooth);

  /* 2–3. B-spline with phantom ends, 16 samples per span, cumulative chord lengths. */
  const size_t spans = n - 1, dense_count = SAMPLES_PER_SPAN * spans + 1;
  dense = sat_malloc(3 * dense_count * sizeof *dense);
  cum = sat_malloc(dense_count * sizeof *cum);
  if (!dense || !cum) {
    st = sat_fail_oom(err, "sketch");
    goto cleanup;
  }
  double first_phantom[3], last_phantom[3];
  for (int a = 0; a < 3; a++) {
    first_phantom[a] = 2.0 * q[a] - q[3 + a];
    last_phantom[a] = 2.0 * q[3 * (n - 1) + a] - q[3 * (n - 2) + a];
  }
  for (size_t i = 0; i < spans; i++) {
    const double *a = i == 0 ? first_phantom : q + 3 * (i - 1);
    const double *b = q + 3 * i, *c = q + 3 * (i + 1);
    const double *d = i + 2 < n ? q + 3 * (i + 2) : last_phantom;
    for (size_t s = 0; s < SAMPLES_PER_SPAN; s++)
      bspline_point(a, b, c, d, (double)s / SAMPLES_PER_SPAN, dense + 3 * (SAMPLES_PER_SPAN * i + s));
  }
  /* the phantom points make the curve interpolate both ends exactly; write them exactly */
  memcpy(dense, q, 3 * sizeof(double));
  memcpy(dense + 3 * (dense_count - 1), q + 3 * (n - 1), 3 * sizeof(double));
  const double length = sat_polyline_cumulative(dense, dense_count, cum);
  if (!(length > 0.0) || !isfinite(length)) {
    st = sat_fail(err, SAT_ERROR_GEOMETRY, "sketch", -1, "the smoothed sketch has length %g", length);
    goto cleanup;
  }

  /* 4. N = clamp(round(L/h) + 1, 8, max); point k at arc length k L / (N - 1) on the dense curve. */
  const double want = floor(length / spacing + 0.5) + 1.0;
  size_t count = want >= (double)max_points ? max_points : (size_t)want;
  if (count < 8) count = 8;
  resample_uniform(dense, cum, dense_count, length, count, r_points);
  *r_count = count;
cleanup:
  sat_free(q);
  sat_free(dense);
  sat_free(cum);
  return st;
}

double sat_polyline_cumulative(const double *points, size_t count, double *r_cum) {
  if (!points || !r_cum || count == 0) return 0.0;
  double s = 0.0;
  r_cum[0] = 0.0;
  for (size_t i = 1; i < count; i++) {
    s += sat_v3_dist(points + 3 * i, points + 3 * (i - 1));
    r_cum[i] = s;
  }
  return s;
}

void sat_polyline_nearest(const sat_polyline *line, const double x[3], sat_foot *r_foot) {
  const double *P = line->points;
  const size_t n = line->count;
  if (n < 2) {
    memcpy(r_foot->foot, P, 3 * sizeof(double));
    r_foot->distance = sat_v3_dist(x, P);
    r_foot->l = 0.0;
    r_foot->segment = 0;
    r_foot->t = 0.0;
    return;
  }
  double best = INFINITY;
  size_t seg = 0;
  int where = 0; /* 0: start vertex, 1: end vertex, 2: inside */
  for (size_t i = 0; i + 1 < n; i++) sat_segment_nearest(x, P + 3 * i, P + 3 * i + 3, i, &best, &seg, &where);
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
}

void sat_polyline_at(const sat_polyline *line, double l, double r_point[3], size_t *r_segment) {
  const size_t n = line->count;
  if (n < 2 || !(l > 0.0)) { /* also NaN: the start */
    memcpy(r_point, line->points, 3 * sizeof(double));
    if (r_segment) *r_segment = 0;
    return;
  }
  if (l >= 1.0) {
    memcpy(r_point, line->points + 3 * (n - 1), 3 * sizeof(double));
    if (r_segment) *r_segment = n - 2;
    return;
  }
  const double s = l * line->length;
  size_t lo = 0, hi = n - 1; /* cum[lo] <= s < cum[hi] */
  while (hi - lo > 1) {
    size_t mid = lo + (hi - lo) / 2;
    if (line->cum[mid] <= s)
      lo = mid;
    else
      hi = mid;
  }
  const double *a = line->points + 3 * lo, *b = a + 3;
  const double seg = line->cum[lo + 1] - line->cum[lo];
  const double f = seg > 0.0 ? (s - line->cum[lo]) / seg : 0.0;
  for (int k = 0; k < 3; k++) r_point[k] = a[k] + f * (b[k] - a[k]);
  if (r_segment) *r_segment = lo;
}

/*
 * contour.c — 2D sources: marching-squares contour tracing, contour correspondence and the
 * bipyramid control mesh (paper §7; SPEC §7.1–7.3).
 *
 * References:
 *  - Lorensen & Cline 1987, "Marching cubes", in its 2D form (marching squares): the iso-line of a
 *    sampled field is placed on each grid edge whose end values straddle the level, by linear
 *    interpolation of the two samples.
 *  - Rosenfeld 1970, "Connectivity in digital pictures": 4-connected foreground pairs with
 *    8-connected background; the saddle case of marching squares is resolved accordingly.
 *
 * Conventions used throughout (and documented in docs/2d-sources.md):
 *  - The sampling grid is the pixel grid: pixel (column i, row j) is the sample at (x, y) = (i, j),
 *    with the byte as its value. Images are padded conceptually with one ring of background.
 *  - Orientation is taken in the mathematical sense of the (x, y) coordinates exactly as given:
 *    "counter-clockwise" means a positive shoelace area  A = 1/2 sum (x_i y_{i+1} - x_{i+1} y_i).
 *    Because image rows grow downwards, such a contour looks clockwise on screen. The tracer emits
 *    contours with A > 0, and the bipyramid of a contour with A > 0 faces outward for +z = x × y.
 */
#include "sat_internal.h"

#include <math.h>
#include <string.h>

/* ------------------------------------------------------------------------------------------------
 * Tracing
 * --------------------------------------------------------------------------------------------- */

typedef struct trace_image {
  const uint8_t *pixels;
  const int32_t *label;  /* 4-connected component id per pixel (from 1), 0 = background */
  int32_t keep;          /* the component traced */
  long width;
  long height;
  double level;          /* iso level: threshold - 1/2 lies strictly between the two classes */
  double pad;            /* value of the conceptual background ring around the image */
} trace_image;

static int is_inside(const trace_image *im, long x, long y) {
  if (x < 0 || y < 0 || x >= im->width || y >= im->height) return 0;
  return im->label[(size_t)y * (size_t)im->width + (size_t)x] == im->keep;
}

/* Sample value on the outside end of a crack. That pixel is 4-adjacent to the region, so it is
 * below the threshold (a foreground pixel there would belong to the region): no other region's
 * pixel is ever interpolated against. */
static double outside_value(const trace_image *im, long x, long y) {
  if (x < 0 || y < 0 || x >= im->width || y >= im->height) return im->pad;
  return (double)im->pixels[(size_t)y * (size_t)im->width + (size_t)x];
}

/* Walks the boundary cracks of the region with the inside on the left of the walking direction
 * (in the (x, y) coordinates as given), starting at the top crack of its first pixel in raster
 * order. That crack is on the outer boundary because no region pixel lies in an earlier row, so
 * holes are never entered. Each crack between an inside pixel p and the outside pixel q = p + d is
 * dual to the marching-squares grid edge p-q and yields one vertex on it. Writes at most
 * max_points vertices to r_points (may be NULL) and returns the number of cracks on the loop. */
static size_t walk_boundary(const trace_image *im, long sx, long sy, double *r_points, size_t max_points) {
  long px = sx, py = sy, dx = 0, dy = -1;
  size_t count = 0;
  do {
    if (r_points && count < max_points) {
      double vp = (double)im->pixels[(size_t)py * (size_t)im->width + (size_t)px];
      double vq = outside_value(im, px + dx, py + dy);
      double t = (vp - im->level) / (vp - vq);  /* in (0, 1): vp > level > vq */
      r_points[2 * count] = (double)px + t * (double)dx;
      r_points[2 * count + 1] = (double)py + t * (double)dy;
    }
    count++;
    /* Walking direction: d turned by +90 degrees, which keeps p on the left. */
    long tx = -dy, ty = dx;
    if (is_inside(im, px + tx, py + ty)) {
      if (is_inside(im, px + dx + tx, py + dy + ty)) {
        /* The boundary turns around q: next crack between the diagonal pixel and q. */
        px += dx + tx;
        py += dy + ty;
        dx = -tx;
        dy = -ty;
      } else {
        /* Straight on. */
        px += tx;
        py += ty;
      }
    } else {
      /* Turn around p. This also covers the saddle (diagonal pixel inside, a and q outside): with
       * 4-connectivity the two diagonal pixels do not touch, so the cell separates them. */
      dx = tx;
      dy = ty;
    }
  } while (!(px == sx && py == sy && dx == 0 && dy == -1));
  return count;
}

/* Beyond the header's contract: when max_points is too small, *r_count receives the count needed,
 * so a caller may query with (NULL, 0) and call again with exactly that much room. */
sat_status sat_contour_trace(const uint8_t *pixels, size_t width, size_t height, uint8_t threshold,
                             double *r_points, size_t max_points, size_t *r_count, sat_error *err) {
  sat_status status = SAT_OK;
  int32_t *label = NULL;
  uint32_t *stack = NULL; /* pixel indices < INT32_MAX (checked below): 4 bytes per pixel, not 8 */
  size_t pixel_count = 0;

  sat_error_clear(err);
  if (r_count) *r_count = 0;
  if (!pixels || !r_count || (!r_points && max_points > 0)) {
    return sat_fail(err, SAT_ERROR_ARGUMENT, "contour", -1,
                    "The contour tracer needs pixels, r_count and (when max_points > 0) r_points; one of them is NULL.");
  }
  if (width == 0 || height == 0) {
    return sat_fail(err, SAT_ERROR_ARGUMENT, "contour", -1,
                    "The image is %zu x %zu pixels; both sides must be at least 1.", width, height);
  }
  /* Labels are int32 and coordinates are long; the padded crack count 2WH + W + H must fit size_t. */
  if (sat_mul_size(width, height, &pixel_count) != 0 || pixel_count > (size_t)INT32_MAX - 1 ||
      width > (size_t)INT32_MAX || height > (size_t)INT32_MAX) {
    return sat_fail(err, SAT_ERROR_ARGUMENT, "contour", -1,
                    "The image is %zu x %zu pixels, more than the tracer's limit of %ld pixels.", width, height,
                    (long)INT32_MAX - 1);
  }

  label = sat_calloc(pixel_count, sizeof *label);
  stack = sat_malloc(pixel_count * sizeof *stack);
  if (!label || !stack) {
    status = sat_fail_oom(err, "contour");
    goto cleanup;
  }

  /* 4-connected components of {value >= threshold} by depth-first flood fill; keep the largest
   * (ties: the one met first in raster order, so the result is deterministic). */
  int32_t components = 0, best = 0;
  size_t best_size = 0, best_first = 0;
  for (size_t seed = 0; seed < pixel_count; seed++) {
    if (pixels[seed] < threshold || label[seed] != 0) continue;
    int32_t id = ++components;
    size_t top = 0, size = 0;
    label[seed] = id;
    stack[top++] = (uint32_t)seed;
    while (top > 0) {
      size_t k = stack[--top];
      size_t x = k % width, y = k / width;
      size++;
      size_t nb[4];
      int nn = 0;
      if (x > 0) nb[nn++] = k - 1;
      if (x + 1 < width) nb[nn++] = k + 1;
      if (y > 0) nb[nn++] = k - width;
      if (y + 1 < height) nb[nn++] = k + width;
      for (int i = 0; i < nn; i++) {
        if (pixels[nb[i]] >= threshold && label[nb[i]] == 0) {
          label[nb[i]] = id;
          stack[top++] = (uint32_t)nb[i];
        }
      }
    }
    if (size > best_size) {
      best_size = size;
      best = id;
      best_first = seed;
    }
  }
  if (best == 0) {
    status = sat_fail(err, SAT_ERROR_GEOMETRY, "contour", -1,
                      "The %zu x %zu image has no pixel at or above the threshold %u, so there is no contour to trace.",
                      width, height, (unsigned)threshold);
    goto cleanup;
  }

  trace_image im;
  im.pixels = pixels;
  im.label = label;
  im.keep = best;
  im.width = (long)width;
  im.height = (long)height;
  im.level = (double)threshold - 0.5;
  im.pad = threshold > 0 ? 0.0 : -1.0;  /* threshold 0 makes every byte foreground */

  long sx = (long)(best_first % width), sy = (long)(best_first / width);
  size_t needed = walk_boundary(&im, sx, sy, NULL, 0);
  if (needed > max_points) {
    *r_count = needed;  /* tells the caller how much room to give on the next call */
    status = sat_fail(err, SAT_ERROR_ARGUMENT, "contour", -1,
                      "The traced contour has %zu points but the output has room for only %zu; pass max_points >= %zu.",
                      needed, max_points, needed);
    goto cleanup;
  }
  walk_boundary(&im, sx, sy, r_points, max_points);
  *r_count = needed;

cleanup:
  sat_free(label);
  sat_free(stack);
  return status;
}

/* ------------------------------------------------------------------------------------------------
 * Correspondence (SPEC §7.1–7.2)
 * --------------------------------------------------------------------------------------------- */

/* Twice the shoelace area and the closed length of contour c (n points). */
static void contour_measure(const double *c, size_t n, double *r_area2, double *r_length) {
  double a = 0.0, l = 0.0;
  for (size_t i = 0; i < n; i++) {
    size_t j = (i + 1) % n;
    a += c[2 * i] * c[2 * j + 1] - c[2 * j] * c[2 * i + 1];
    l += hypot(c[2 * j] - c[2 * i], c[2 * j + 1] - c[2 * i + 1]);
  }
  *r_area2 = a;
  *r_length = l;
}

/* Index into the original contour of normalized vertex k: the marker first, then forward, or, when
 * reversed, (0, n-1, ..., 1) after the marker rotation (SPEC §7.1). */
static size_t normalized_index(size_t k, size_t n, size_t marker, int reversed) {
  size_t step = reversed ? (n - k) % n : k;
  return (marker + step) % n;
}

/* Every frame checked before the output is touched, so a failure leaves r_points as it was:
 * counts, markers, finite points, a length and an orientation. *r_max_count: the largest count;
 * *r_area0: frame 0's doubled signed area. */
static sat_status check_frames(const double *contours, const size_t *counts, const size_t *markers, size_t frame_count,
                               size_t *r_max_count, double *r_area0, sat_error *err) {
  size_t offset = 0;
  *r_max_count = 0;
  *r_area0 = 0.0;
  for (size_t f = 0; f < frame_count; f++) {
    size_t n = counts[f];
    if (n < 3) {
      return sat_fail(err, SAT_ERROR_ARGUMENT, "contour", (long)f,
                      "Frame %zu has %zu contour points; a closed contour needs at least 3.", f, n);
    }
    if (markers[f] >= n) {
      return sat_fail(err, SAT_ERROR_ARGUMENT, "contour", (long)f,
                      "The start marker of frame %zu is point %zu, but the frame has only %zu points.", f,
                      markers[f], n);
    }
    if (n > SIZE_MAX / 2 - offset) {
      return sat_fail(err, SAT_ERROR_ARGUMENT, "contour", (long)f,
                      "Frame %zu has %zu points, which overflows the total contour size.", f, n);
    }
    const double *c = contours + 2 * offset;
    for (size_t i = 0; i < 2 * n; i++) {
      if (!isfinite(c[i])) {
        return sat_fail(err, SAT_ERROR_ARGUMENT, "contour", (long)f,
                        "Point %zu of frame %zu has a NaN or infinite coordinate.", i / 2, f);
      }
    }
    double a2, len;
    contour_measure(c, n, &a2, &len);
    if (!(len > 0.0) || !isfinite(len)) {
      return sat_fail(err, SAT_ERROR_GEOMETRY, "contour", (long)f,
                      "Frame %zu has a contour of length %g (all its %zu points coincide).", f, len, n);
    }
    if (a2 == 0.0 || !isfinite(a2)) {
      return sat_fail(err, SAT_ERROR_GEOMETRY, "contour", (long)f,
                      "Frame %zu has a contour of signed area %g, so its orientation is undefined.", f, 0.5 * a2);
    }
    if (f == 0) *r_area0 = a2;
    if (n > *r_max_count) *r_max_count = n;
    offset += n;
  }
  return SAT_OK;
}

/* Frame f (n points at c, normalized by its marker and orientation) resampled at frame 0's
 * parameters: q_i^f = c^f(t_i), the segment k with cum[k] <= s < cum[k+1] found by binary search. */
static void resample_frame(const double *c, size_t n, size_t marker, int reversed, const double *cum,
                           const double *param, size_t n0, double *out) {
  const double total = cum[n];
  for (size_t i = 0; i < n0; i++) {
    double s = param[i] * total;
    size_t lo = 0, hi = n;  /* invariant: cum[lo] <= s, and s < cum[hi] unless hi == n */
    while (hi - lo > 1) {
      size_t mid = lo + (hi - lo) / 2;
      if (cum[mid] <= s) lo = mid; else hi = mid;
    }
    double seg = cum[lo + 1] - cum[lo];
    double u = seg > 0.0 ? (s - cum[lo]) / seg : 0.0;
    if (u > 1.0) u = 1.0;
    const double *a = c + 2 * normalized_index(lo, n, marker, reversed);
    const double *b = c + 2 * normalized_index((lo + 1) % n, n, marker, reversed);
    out[2 * i] = a[0] + u * (b[0] - a[0]);
    out[2 * i + 1] = a[1] + u * (b[1] - a[1]);
  }
}

sat_status sat_contour_correspond(const double *contours, const size_t *counts, const size_t *markers,
                                  size_t frame_count, double *r_points, sat_error *err) {
  sat_status status = SAT_OK;
  double *cum = NULL;     /* closed cumulative length of one normalized frame, n_f + 1 */
  double *param = NULL;   /* frame 0's normalized arc-length parameters t_i, n_0 */
  signed char *reversed = NULL;

  sat_error_clear(err);
  if (!contours || !counts || !markers || !r_points) {
    return sat_fail(err, SAT_ERROR_ARGUMENT, "contour", -1,
                    "Contour correspondence needs contours, counts, markers and r_points; one of them is NULL.");
  }
  if (frame_count == 0) {
    return sat_fail(err, SAT_ERROR_ARGUMENT, "contour", -1,
                    "Contour correspondence was given 0 frames; it needs at least 1.");
  }

  size_t max_count, offset;
  double area0;
  status = check_frames(contours, counts, markers, frame_count, &max_count, &area0, err);
  if (status != SAT_OK) return status;
  size_t n0 = counts[0];
  size_t out_doubles;
  if (sat_mul_size(frame_count, n0, &out_doubles) != 0 || out_doubles > SIZE_MAX / 2) {
    return sat_fail(err, SAT_ERROR_ARGUMENT, "contour", -1,
                    "%zu frames of %zu points overflow the output size.", frame_count, n0);
  }

  cum = sat_malloc((max_count + 1) * sizeof *cum);
  param = sat_malloc(n0 * sizeof *param);
  reversed = sat_malloc(frame_count);
  if (!cum || !param || !reversed) {
    status = sat_fail_oom(err, "contour");
    goto cleanup;
  }

  /* Orientation: each frame is first made to agree with frame 0 (SPEC §7.1); if frame 0 itself is
   * clockwise, the whole sequence is then reversed once more, so every frame ends up with A > 0. */
  offset = 0;
  for (size_t f = 0; f < frame_count; f++) {
    double a2, len;
    contour_measure(contours + 2 * offset, counts[f], &a2, &len);
    int flip = (a2 > 0.0) != (area0 > 0.0);
    if (area0 < 0.0) flip = !flip;
    reversed[f] = (signed char)flip;
    offset += counts[f];
  }

  offset = 0;
  for (size_t f = 0; f < frame_count; f++) {
    size_t n = counts[f];
    const double *c = contours + 2 * offset;
    /* Closed cumulative arc length of the normalized frame: cum[n] = L includes the closing edge. */
    cum[0] = 0.0;
    for (size_t k = 0; k < n; k++) {
      const double *a = c + 2 * normalized_index(k, n, markers[f], reversed[f]);
      const double *b = c + 2 * normalized_index((k + 1) % n, n, markers[f], reversed[f]);
      cum[k + 1] = cum[k] + hypot(b[0] - a[0], b[1] - a[1]);
    }
    double total = cum[n];
    double *out = r_points + 2 * f * n0;
    if (f == 0) {
      /* Frame 0 keeps its own vertices and defines the parameters t_i = s_i / L. */
      for (size_t k = 0; k < n; k++) {
        const double *a = c + 2 * normalized_index(k, n, markers[f], reversed[f]);
        out[2 * k] = a[0];
        out[2 * k + 1] = a[1];
        param[k] = cum[k] / total;
      }
    } else {
      resample_frame(c, n, markers[f], reversed[f], cum, param, n0, out);
    }
    offset += n;
  }

cleanup:
  sat_free(cum);
  sat_free(param);
  sat_free(reversed);
  return status;
}

/* ------------------------------------------------------------------------------------------------
 * Bipyramid (SPEC §7.3)
 * --------------------------------------------------------------------------------------------- */

sat_status sat_contour_bipyramid(const double *points, size_t n, double h, double *r_positions,
                                 int32_t *r_triangles, sat_error *err) {
  sat_error_clear(err);
  if (!points || !r_positions || !r_triangles) {
    return sat_fail(err, SAT_ERROR_ARGUMENT, "contour", -1,
                    "The bipyramid needs points, r_positions and r_triangles; one of them is NULL.");
  }
  if (n < 3) {
    return sat_fail(err, SAT_ERROR_ARGUMENT, "contour", -1,
                    "The bipyramid contour has %zu points; it needs at least 3.", n);
  }
  if (n > (size_t)INT32_MAX - 2) {
    return sat_fail(err, SAT_ERROR_ARGUMENT, "contour", -1,
                    "The bipyramid contour has %zu points, more than the %ld that int32 indices allow.", n,
                    (long)INT32_MAX - 2);
  }
  if (!(h > 0.0) || !isfinite(h)) {
    return sat_fail(err, SAT_ERROR_ARGUMENT, "contour", -1,
                    "The apex height is %g; it must be a finite number greater than 0.", h);
  }
  double gx = 0.0, gy = 0.0;
  for (size_t i = 0; i < n; i++) {
    if (!isfinite(points[2 * i]) || !isfinite(points[2 * i + 1])) {
      return sat_fail(err, SAT_ERROR_ARGUMENT, "contour", (long)i,
                      "Point %zu of the bipyramid contour has a NaN or infinite coordinate.", i);
    }
    gx += points[2 * i];
    gy += points[2 * i + 1];
  }
  /* g = mean of the contour vertices (SPEC §7.3), not the area centroid: its displacement is then
   * the mean vertex displacement, which keeps in-plane affine motions exact. */
  gx /= (double)n;
  gy /= (double)n;
  if (!isfinite(gx) || !isfinite(gy))
    /* finite but huge coordinates whose sum overflows (found by fuzz/fuzz_contour.c) */
    return sat_fail(err, SAT_ERROR_ARGUMENT, "contour", -1,
                    "the contour's centroid overflows: its coordinates (up to %g) are too large", fmax(fabs(gx), fabs(gy)));

  for (size_t i = 0; i < n; i++) {
    r_positions[3 * i] = points[2 * i];
    r_positions[3 * i + 1] = points[2 * i + 1];
    r_positions[3 * i + 2] = 0.0;
  }
  double *top = r_positions + 3 * n, *bottom = r_positions + 3 * (n + 1);
  top[0] = bottom[0] = gx;
  top[1] = bottom[1] = gy;
  top[2] = h;
  bottom[2] = -h;

  int32_t it = (int32_t)n, ib = (int32_t)(n + 1);
  for (size_t i = 0; i < n; i++) {
    int32_t a = (int32_t)i, b = (int32_t)((i + 1) % n);
    /* (q_i, q_{i+1}, T) and (q_{i+1}, q_i, B): outward when the contour has A > 0. */
    int32_t *t0 = r_triangles + 6 * i, *t1 = t0 + 3;
    t0[0] = a; t0[1] = b; t0[2] = it;
    t1[0] = b; t1[1] = a; t1[2] = ib;
  }
  return SAT_OK;
}

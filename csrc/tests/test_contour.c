/*
 * test_contour.c — SPEC §7: marching-squares tracing, contour correspondence and the bipyramid.
 *
 * Synthetic images only (no PNG decoder in C); the real DAVIS masks are checked from Python
 * (addon/sketch_transfer/tests/test_sources2d.py) through the compiled module.
 */
#include "sat_internal.h"
#include "check.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#define PI 3.14159265358979323846

static double polygon_area(const double *p, size_t n) {
  double a = 0.0;
  for (size_t i = 0; i < n; i++) {
    size_t j = (i + 1) % n;
    a += p[2 * i] * p[2 * j + 1] - p[2 * j] * p[2 * i + 1];
  }
  return 0.5 * a;
}

/* Anti-aliased disc: each pixel (centre (i, j), extent +-1/2) gets 255 x its covered fraction,
 * estimated with 16 x 16 subsamples. */
static void draw_disc(uint8_t *img, size_t w, size_t h, double cx, double cy, double r, int antialias) {
  for (size_t j = 0; j < h; j++) {
    for (size_t i = 0; i < w; i++) {
      double cover;
      if (antialias) {
        int in = 0;
        for (int sy = 0; sy < 16; sy++) {
          for (int sx = 0; sx < 16; sx++) {
            double x = (double)i - 0.5 + (sx + 0.5) / 16.0, y = (double)j - 0.5 + (sy + 0.5) / 16.0;
            if ((x - cx) * (x - cx) + (y - cy) * (y - cy) <= r * r) in++;
          }
        }
        cover = in / 256.0;
      } else {
        cover = ((double)i - cx) * ((double)i - cx) + ((double)j - cy) * ((double)j - cy) <= r * r ? 1.0 : 0.0;
      }
      double v = 255.0 * cover + 0.5;
      if (cover > 0.0 || img[j * w + i] == 0) img[j * w + i] = (uint8_t)(v > 255.0 ? 255.0 : v);
    }
  }
}

static void fill_rect(uint8_t *img, size_t w, size_t x0, size_t y0, size_t x1, size_t y1, uint8_t v) {
  for (size_t y = y0; y <= y1; y++)
    for (size_t x = x0; x <= x1; x++) img[y * w + x] = v;
}

static void test_antialiased_disc(void) {
  enum { W = 64, H = 60 };
  static uint8_t img[W * H];
  static double pts[2 * 4096];
  memset(img, 0, sizeof img);
  const double cx = 31.3, cy = 28.7, r = 20.0;
  draw_disc(img, W, H, cx, cy, r, 1);
  size_t n = 0;
  sat_error err;
  CHECK(sat_contour_trace(img, W, H, 128, pts, 4096, &n, &err) == SAT_OK);
  CHECK(n > 100);
  double max_dev = 0.0;
  for (size_t i = 0; i < n; i++) {
    double d = fabs(hypot(pts[2 * i] - cx, pts[2 * i + 1] - cy) - r);
    if (d > max_dev) max_dev = d;
  }
  CHECK(max_dev < 0.1);
  double a = polygon_area(pts, n);
  CHECK(a > 0.0); /* counter-clockwise in the (x, y) sense as given */
  CHECK_NEAR(a / (PI * r * r), 1.0, 0.005);
}

static void test_binary_disc_area(void) {
  enum { W = 80, H = 80 };
  static uint8_t img[W * H];
  static double pts[2 * 4096];
  memset(img, 0, sizeof img);
  const double cx = 40.2, cy = 39.6, r = 30.0;
  draw_disc(img, W, H, cx, cy, r, 0);
  size_t n = 0;
  CHECK(sat_contour_trace(img, W, H, 128, pts, 4096, &n, NULL) == SAT_OK);
  CHECK_NEAR(polygon_area(pts, n) / (PI * r * r), 1.0, 0.01);
  /* Binary edges sit half-way between pixel centres: every vertex within a pixel of the circle. */
  double max_dev = 0.0;
  for (size_t i = 0; i < n; i++) {
    double d = fabs(hypot(pts[2 * i] - cx, pts[2 * i + 1] - cy) - r);
    if (d > max_dev) max_dev = d;
  }
  CHECK(max_dev < 0.75);
}

static void test_two_blobs_and_hole(void) {
  enum { W = 70, H = 50 };
  static uint8_t img[W * H];
  static double pts[2 * 4096];
  memset(img, 0, sizeof img);
  /* Small disc first in raster order, the larger ring (a disc with a hole) later. */
  draw_disc(img, W, H, 8.0, 6.0, 4.0, 0);
  draw_disc(img, W, H, 45.0, 28.0, 15.0, 1);
  for (size_t j = 0; j < H; j++)
    for (size_t i = 0; i < W; i++)
      if (hypot((double)i - 45.0, (double)j - 28.0) < 6.0) img[j * W + i] = 0;
  size_t n = 0;
  CHECK(sat_contour_trace(img, W, H, 128, pts, 4096, &n, NULL) == SAT_OK);
  int all_outer = 1;
  for (size_t i = 0; i < n; i++) {
    double d = hypot(pts[2 * i] - 45.0, pts[2 * i + 1] - 28.0);
    if (fabs(d - 15.0) > 0.1) all_outer = 0;
  }
  CHECK(all_outer); /* the larger blob, and its outer loop only: the hole is ignored */
  CHECK_NEAR(polygon_area(pts, n) / (PI * 15.0 * 15.0), 1.0, 0.005);
}

static void test_border_rectangle(void) {
  enum { W = 20, H = 16 };
  static uint8_t img[W * H];
  double pts[2 * 256];
  memset(img, 0, sizeof img);
  fill_rect(img, W, 0, 0, 9, 5, 255); /* touches the top and left borders */
  size_t n = 0;
  CHECK(sat_contour_trace(img, W, H, 128, pts, 256, &n, NULL) == SAT_OK);
  CHECK(n == 2 * 10 + 2 * 6); /* one vertex per boundary crack */
  double xmin = 1e9, xmax = -1e9, ymin = 1e9, ymax = -1e9;
  for (size_t i = 0; i < n; i++) {
    xmin = fmin(xmin, pts[2 * i]); xmax = fmax(xmax, pts[2 * i]);
    ymin = fmin(ymin, pts[2 * i + 1]); ymax = fmax(ymax, pts[2 * i + 1]);
  }
  CHECK_NEAR(xmin, -0.5, 1e-12);
  CHECK_NEAR(ymin, -0.5, 1e-12);
  CHECK_NEAR(xmax, 9.5, 1e-12);
  CHECK_NEAR(ymax, 5.5, 1e-12);
  /* 10 x 6 pixels minus four corner triangles of area 1/8 each. */
  CHECK_NEAR(polygon_area(pts, n), 60.0 - 0.5, 1e-12);
  /* The first vertex is on the top crack of the first pixel in raster order. */
  CHECK_NEAR(pts[0], 0.0, 1e-12);
  CHECK_NEAR(pts[1], -0.5, 1e-12);

  /* A fully foreground image: the contour runs half a pixel outside the border. */
  memset(img, 255, sizeof img);
  CHECK(sat_contour_trace(img, W, H, 128, pts, 256, &n, NULL) == SAT_OK);
  CHECK(n == 2 * W + 2 * H);
  CHECK_NEAR(polygon_area(pts, n), (double)(W * H) - 0.5, 1e-12);
  /* Threshold 0 makes every byte foreground, zeros included. */
  memset(img, 0, sizeof img);
  CHECK(sat_contour_trace(img, W, H, 0, pts, 256, &n, NULL) == SAT_OK);
  CHECK(n == 2 * W + 2 * H);
}

static void test_connectivity(void) {
  enum { W = 8, H = 8 };
  uint8_t img[W * H];
  double pts[2 * 64];
  size_t n = 0;
  /* A diagonal run of pixels: 4-connectivity makes each its own region, so a single pixel (4 cracks)
   * is traced, a diamond of area 1/2. */
  memset(img, 0, sizeof img);
  for (size_t i = 1; i < 6; i++) img[i * W + i] = 200;
  CHECK(sat_contour_trace(img, W, H, 100, pts, 64, &n, NULL) == SAT_OK);
  CHECK(n == 4);
  /* Values 200 / 0 at level 99.5: the crossing lies t = (200 - 99.5) / 200 from the pixel centre,
   * so the diamond has area 2 t^2. */
  const double t = 100.5 / 200.0;
  CHECK_NEAR(polygon_area(pts, n), 2.0 * t * t, 1e-12);
  CHECK_NEAR(pts[0], 1.0, 1e-12);
  CHECK_NEAR(pts[1], 1.0 - t, 1e-12);

  /* An L of three pixels plus one diagonal neighbour: the L (3 pixels) wins, 8 cracks. */
  memset(img, 0, sizeof img);
  img[2 * W + 2] = img[3 * W + 2] = img[3 * W + 3] = 255;
  img[4 * W + 4] = 255;
  CHECK(sat_contour_trace(img, W, H, 128, pts, 64, &n, NULL) == SAT_OK);
  CHECK(n == 8);
  int has_far = 0;
  for (size_t i = 0; i < n; i++)
    if (pts[2 * i] > 3.6 || pts[2 * i + 1] > 3.6) has_far = 1;
  CHECK(!has_far);
  CHECK_NEAR(polygon_area(pts, n), 3.0 - 5 * 0.125 + 0.125, 1e-12);

  /* A 3 x 3 ring with one corner removed: the remaining ends touch only diagonally, so with
   * 4-connected foreground the centre pixel is not a hole; the outer loop takes all 16 cracks and
   * runs through the saddle cell into the centre. (Joining the diagonal would give 12.) */
  memset(img, 0, sizeof img);
  for (size_t y = 2; y <= 4; y++)
    for (size_t x = 2; x <= 4; x++) img[y * W + x] = 255;
  img[3 * W + 3] = 0;
  img[2 * W + 4] = 0;
  CHECK(sat_contour_trace(img, W, H, 128, pts, 64, &n, NULL) == SAT_OK);
  CHECK(n == 16);
  CHECK_NEAR(polygon_area(pts, n), 7.0 - 0.125 * 7 + 0.125 * 3, 1e-12);
}

static void test_trace_errors(void) {
  enum { W = 12, H = 9 };
  uint8_t img[W * H];
  double pts[2 * 16];
  size_t n = 99;
  sat_error err;
  memset(img, 0, sizeof img);
  CHECK(sat_contour_trace(img, W, H, 1, pts, 16, &n, &err) == SAT_ERROR_GEOMETRY);
  CHECK(err.status == SAT_ERROR_GEOMETRY);
  CHECK(strcmp(err.stage, "contour") == 0);
  CHECK(n == 0);
  CHECK(strstr(err.message, "12 x 9") != NULL);

  /* Too small an output: the message and r_count give the count needed; r_points is untouched. */
  fill_rect(img, W, 2, 2, 7, 5, 255);
  for (size_t i = 0; i < 32; i++) pts[i] = -123.0;
  CHECK(sat_contour_trace(img, W, H, 128, pts, 16, &n, &err) == SAT_ERROR_ARGUMENT);
  CHECK(n == 20);
  CHECK(strstr(err.message, "20") != NULL);
  int untouched = 1;
  for (size_t i = 0; i < 32; i++)
    if (pts[i] != -123.0) untouched = 0;
  CHECK(untouched);
  /* Query with no buffer, then trace with exactly the room needed. */
  CHECK(sat_contour_trace(img, W, H, 128, NULL, 0, &n, &err) == SAT_ERROR_ARGUMENT && n == 20);
  double exact[2 * 20];
  CHECK(sat_contour_trace(img, W, H, 128, exact, 20, &n, &err) == SAT_OK && n == 20);
  CHECK(err.status == SAT_OK);

  CHECK(sat_contour_trace(NULL, W, H, 128, pts, 16, &n, &err) == SAT_ERROR_ARGUMENT);
  CHECK(sat_contour_trace(img, 0, H, 128, pts, 16, &n, &err) == SAT_ERROR_ARGUMENT);
  CHECK(sat_contour_trace(img, W, H, 128, pts, 16, NULL, &err) == SAT_ERROR_ARGUMENT);
}

/* ------------------------------------------------------------------------------------------------ */

/* An irregular, non-convex counter-clockwise polygon (A > 0 in (x, y)). */
static const double g_poly[] = {0.0, 0.0, 4.0, -1.0, 7.0, 1.0, 6.0, 3.0, 8.0, 6.0,
                                5.0, 5.5, 3.0, 8.0, 2.0, 4.0, -1.0, 5.0, 1.0, 2.0};
#define POLY_N 10

static double max_diff(const double *a, const double *b, size_t count) {
  double m = 0.0;
  for (size_t i = 0; i < count; i++) m = fmax(m, fabs(a[i] - b[i]));
  return m;
}

static void test_correspond(void) {
  enum { F = 5, MAXP = 64 };
  double in[2 * 200];
  size_t counts[F], markers[F];
  size_t off = 0;
  const size_t m0 = 3;
  CHECK(polygon_area(g_poly, POLY_N) > 0.0);

  /* Frame 0: the polygon as is, marker at vertex 3. */
  memcpy(in, g_poly, sizeof g_poly);
  counts[0] = POLY_N; markers[0] = m0; off = POLY_N;

  /* Frame 1: reversed (clockwise) and started at vertex 7; the marker points at the same vertex. */
  for (size_t k = 0; k < POLY_N; k++) {
    size_t src = (7 + POLY_N - k) % POLY_N; /* 7, 6, 5, ... */
    in[2 * (off + k)] = g_poly[2 * src];
    in[2 * (off + k) + 1] = g_poly[2 * src + 1];
    if (src == m0) markers[1] = k;
  }
  counts[1] = POLY_N; off += POLY_N;

  /* Frame 2: rotated by 0.7 rad, scaled by 1.5, translated, started at vertex 5. */
  const double c = cos(0.7), s = sin(0.7), sc = 1.5, tx = 10.0, ty = -3.0;
  for (size_t k = 0; k < POLY_N; k++) {
    size_t src = (5 + k) % POLY_N;
    double x = g_poly[2 * src], y = g_poly[2 * src + 1];
    in[2 * (off + k)] = sc * (c * x - s * y) + tx;
    in[2 * (off + k) + 1] = sc * (s * x + c * y) + ty;
    if (src == m0) markers[2] = k;
  }
  counts[2] = POLY_N; off += POLY_N;

  /* Frame 3: the same polygon with every edge split at its midpoint (same curve, 2n points). */
  for (size_t k = 0; k < POLY_N; k++) {
    size_t a = k, b = (k + 1) % POLY_N;
    in[2 * (off + 2 * k)] = g_poly[2 * a];
    in[2 * (off + 2 * k) + 1] = g_poly[2 * a + 1];
    in[2 * (off + 2 * k + 1)] = 0.5 * (g_poly[2 * a] + g_poly[2 * b]);
    in[2 * (off + 2 * k + 1) + 1] = 0.5 * (g_poly[2 * a + 1] + g_poly[2 * b + 1]);
  }
  counts[3] = 2 * POLY_N; markers[3] = 2 * m0; off += 2 * POLY_N;

  /* Frame 4: a square of 4 points: resampled at frame 0's parameters, every output lies on it. */
  const double sq[] = {0.0, 0.0, 2.0, 0.0, 2.0, 2.0, 0.0, 2.0};
  memcpy(in + 2 * off, sq, sizeof sq);
  counts[4] = 4; markers[4] = 1; off += 4;

  double out[F * POLY_N * 2];
  sat_error err;
  CHECK(sat_contour_correspond(in, counts, markers, F, out, &err) == SAT_OK);
  const double *o0 = out, *o1 = out + 2 * POLY_N, *o2 = out + 4 * POLY_N, *o3 = out + 6 * POLY_N,
               *o4 = out + 8 * POLY_N;

  /* Frame 0 keeps its own vertices, rotated to start at the marker. */
  double expect0[2 * POLY_N];
  for (size_t k = 0; k < POLY_N; k++) {
    expect0[2 * k] = g_poly[2 * ((m0 + k) % POLY_N)];
    expect0[2 * k + 1] = g_poly[2 * ((m0 + k) % POLY_N) + 1];
  }
  CHECK(max_diff(o0, expect0, 2 * POLY_N) == 0.0);
  CHECK(max_diff(o1, o0, 2 * POLY_N) < 1e-12);
  CHECK(max_diff(o3, o0, 2 * POLY_N) < 1e-12);
  double expect2[2 * POLY_N];
  for (size_t k = 0; k < POLY_N; k++) {
    double x = o0[2 * k], y = o0[2 * k + 1];
    expect2[2 * k] = sc * (c * x - s * y) + tx;
    expect2[2 * k + 1] = sc * (s * x + c * y) + ty;
  }
  CHECK(max_diff(o2, expect2, 2 * POLY_N) < 1e-12);
  /* The square: starts at its marker (2, 0), positive area, points on the boundary in order of
   * increasing arc length equal to t_i x 8. */
  CHECK_NEAR(o4[0], 2.0, 1e-12);
  CHECK_NEAR(o4[1], 0.0, 1e-12);
  CHECK(polygon_area(o4, POLY_N) > 0.0);
  for (size_t k = 0; k < POLY_N; k++) {
    double x = o4[2 * k], y = o4[2 * k + 1];
    double on = fmin(fmin(fabs(x), fabs(x - 2.0)), fmin(fabs(y), fabs(y - 2.0)));
    CHECK(on < 1e-12 && x > -1e-12 && x < 2.0 + 1e-12 && y > -1e-12 && y < 2.0 + 1e-12);
  }

  /* A clockwise frame 0: the whole sequence comes out counter-clockwise, same points. */
  size_t counts2[2] = {POLY_N, POLY_N}, markers2[2] = {markers[1], m0};
  double in2[4 * POLY_N], out2[4 * POLY_N];
  memcpy(in2, in + 2 * POLY_N, 2 * POLY_N * sizeof(double));
  memcpy(in2 + 2 * POLY_N, g_poly, sizeof g_poly);
  CHECK(sat_contour_correspond(in2, counts2, markers2, 2, out2, &err) == SAT_OK);
  CHECK(max_diff(out2, o0, 2 * POLY_N) < 1e-12);
  CHECK(max_diff(out2 + 2 * POLY_N, o0, 2 * POLY_N) < 1e-12);
  for (size_t f = 0; f < F; f++) CHECK(polygon_area(out + 2 * f * POLY_N, POLY_N) > 0.0);
}

static void test_correspond_errors(void) {
  double in[2 * 12];
  for (size_t i = 0; i < 12; i++) {
    in[2 * i] = cos(2.0 * PI * (double)i / 6.0);
    in[2 * i + 1] = sin(2.0 * PI * (double)i / 6.0);
  }
  double out[2 * 12];
  for (size_t i = 0; i < 24; i++) out[i] = 42.0;
  sat_error err;
  size_t counts[2] = {6, 2}, markers[2] = {0, 0};
  CHECK(sat_contour_correspond(in, counts, markers, 2, out, &err) == SAT_ERROR_ARGUMENT);
  CHECK(err.index == 1);
  CHECK(strstr(err.message, "Frame 1") != NULL && strstr(err.message, "has 2 ") != NULL);
  counts[1] = 6; markers[1] = 6;
  CHECK(sat_contour_correspond(in, counts, markers, 2, out, &err) == SAT_ERROR_ARGUMENT);
  CHECK(strstr(err.message, "frame 1") != NULL && strstr(err.message, "6") != NULL);
  markers[1] = 0;
  in[2 * 8 + 1] = NAN;
  CHECK(sat_contour_correspond(in, counts, markers, 2, out, &err) == SAT_ERROR_ARGUMENT);
  CHECK(strstr(err.message, "Point 2 of frame 1") != NULL);
  /* A collinear frame has no orientation. */
  for (size_t i = 6; i < 12; i++) { in[2 * i] = (double)i; in[2 * i + 1] = 2.0 * (double)i; }
  CHECK(sat_contour_correspond(in, counts, markers, 2, out, &err) == SAT_ERROR_GEOMETRY);
  CHECK(err.index == 1);
  int untouched = 1;
  for (size_t i = 0; i < 24; i++)
    if (out[i] != 42.0) untouched = 0;
  CHECK(untouched);
  CHECK(sat_contour_correspond(in, counts, markers, 0, out, &err) == SAT_ERROR_ARGUMENT);
  CHECK(sat_contour_correspond(NULL, counts, markers, 1, out, &err) == SAT_ERROR_ARGUMENT);
}

/* ------------------------------------------------------------------------------------------------ */

/* Checks that a triangle set is closed and consistently oriented: every directed edge occurs once
 * and its reverse once. Returns the number of undirected edges, or 0 on failure. */
static size_t closed_edges(const int32_t *tri, size_t tcount, size_t vcount) {
  size_t edges = 0;
  for (size_t t = 0; t < tcount; t++) {
    for (int e = 0; e < 3; e++) {
      int32_t a = tri[3 * t + e], b = tri[3 * t + (e + 1) % 3];
      if (a < 0 || b < 0 || (size_t)a >= vcount || (size_t)b >= vcount || a == b) return 0;
      size_t same = 0, opposite = 0;
      for (size_t u = 0; u < tcount; u++) {
        for (int k = 0; k < 3; k++) {
          int32_t c = tri[3 * u + k], d = tri[3 * u + (k + 1) % 3];
          if (c == a && d == b) same++;
          if (c == b && d == a) opposite++;
        }
      }
      if (same != 1 || opposite != 1) return 0;
      if (a < b) edges++;
    }
  }
  return edges;
}

static double signed_volume(const double *p, const int32_t *tri, size_t tcount) {
  double v = 0.0;
  for (size_t t = 0; t < tcount; t++) {
    const double *a = p + 3 * tri[3 * t], *b = p + 3 * tri[3 * t + 1], *c = p + 3 * tri[3 * t + 2];
    double bc[3];
    sat_v3_cross(bc, b, c);
    v += sat_v3_dot(a, bc) / 6.0;
  }
  return v;
}

static void test_bipyramid(void) {
  enum { N = 10 };
  double pos[3 * (N + 2)];
  int32_t tri[3 * 2 * N];
  sat_error err;
  const double h = 0.7;
  CHECK(sat_contour_bipyramid(g_poly, N, h, pos, tri, &err) == SAT_OK);
  size_t e = closed_edges(tri, 2 * N, N + 2);
  CHECK(e == 3 * N);
  CHECK((long)(N + 2) - (long)e + (long)(2 * N) == 2);
  double gx = 0.0, gy = 0.0;
  for (size_t i = 0; i < N; i++) {
    gx += g_poly[2 * i] / N;
    gy += g_poly[2 * i + 1] / N;
    CHECK(pos[3 * i] == g_poly[2 * i] && pos[3 * i + 1] == g_poly[2 * i + 1] && pos[3 * i + 2] == 0.0);
  }
  CHECK_NEAR(pos[3 * N], gx, 1e-12);
  CHECK_NEAR(pos[3 * N + 1], gy, 1e-12);
  CHECK_NEAR(pos[3 * N + 2], h, 0.0);
  CHECK_NEAR(pos[3 * (N + 1) + 2], -h, 0.0);
  /* Outward: positive signed volume; it equals 2 (A h / 3) since the apexes sit over one point. */
  double vol = signed_volume(pos, tri, 2 * N);
  CHECK(vol > 0.0);
  CHECK_NEAR(vol, 2.0 * polygon_area(g_poly, N) * h / 3.0, 1e-12);

  /* A clockwise contour gives an inward-facing (negative volume) bipyramid, as documented. */
  double rev[2 * N];
  for (size_t i = 0; i < N; i++) {
    rev[2 * i] = g_poly[2 * (N - 1 - i)];
    rev[2 * i + 1] = g_poly[2 * (N - 1 - i) + 1];
  }
  CHECK(sat_contour_bipyramid(rev, N, h, pos, tri, &err) == SAT_OK);
  CHECK(signed_volume(pos, tri, 2 * N) < 0.0);

  CHECK(sat_contour_bipyramid(g_poly, N, 0.0, pos, tri, &err) == SAT_ERROR_ARGUMENT);
  CHECK(strstr(err.message, "0") != NULL);
  CHECK(sat_contour_bipyramid(g_poly, N, NAN, pos, tri, &err) == SAT_ERROR_ARGUMENT);
  CHECK(sat_contour_bipyramid(g_poly, 2, h, pos, tri, &err) == SAT_ERROR_ARGUMENT);
  CHECK(strstr(err.message, "2 points") != NULL);
}

/* Trace -> correspond -> bipyramid on a translating disc: apex motion equals the translation and
 * the frames share one triangle list. */
static void test_pipeline(void) {
  enum { W = 60, H = 50, F = 3, MAXP = 2048 };
  static uint8_t img[W * H];
  static double traced[F * 2 * MAXP];
  size_t counts[F], markers[F] = {0, 0, 0}, off = 0;
  for (size_t f = 0; f < F; f++) {
    memset(img, 0, sizeof img);
    draw_disc(img, W, H, 20.0 + 5.0 * (double)f, 22.0 + 2.0 * (double)f, 12.0, 1);
    CHECK(sat_contour_trace(img, W, H, 128, traced + 2 * off, MAXP, &counts[f], NULL) == SAT_OK);
    off += counts[f];
  }
  size_t n = counts[0];
  static double out[F * 2 * MAXP];
  CHECK(sat_contour_correspond(traced, counts, markers, F, out, NULL) == SAT_OK);
  static double pos[F][3 * (MAXP + 2)];
  static int32_t tri[F][6 * MAXP];
  for (size_t f = 0; f < F; f++)
    CHECK(sat_contour_bipyramid(out + 2 * f * n, n, 6.0, pos[f], tri[f], NULL) == SAT_OK);
  CHECK(memcmp(tri[0], tri[1], 6 * n * sizeof(int32_t)) == 0);
  CHECK(memcmp(tri[0], tri[2], 6 * n * sizeof(int32_t)) == 0);
  for (size_t f = 1; f < F; f++) {
    CHECK_NEAR(pos[f][3 * n] - pos[0][3 * n], 5.0 * (double)f, 0.05);
    CHECK_NEAR(pos[f][3 * n + 1] - pos[0][3 * n + 1], 2.0 * (double)f, 0.05);
  }
}

/* Fault injection: the n-th allocation (0-based) fails; every failure must be clean (ASan checks
 * for leaks) and leave the output untouched. */
static int g_alloc_countdown = -1;
static void *failing_malloc(void *user, size_t size) {
  (void)user;
  if (g_alloc_countdown == 0) return NULL;
  if (g_alloc_countdown > 0) g_alloc_countdown--;
  return malloc(size);
}
static void *failing_realloc(void *user, void *ptr, size_t size) {
  (void)user;
  if (g_alloc_countdown == 0) return NULL;
  if (g_alloc_countdown > 0) g_alloc_countdown--;
  return realloc(ptr, size);
}
static void plain_free(void *user, void *ptr) { (void)user; free(ptr); }

static void test_out_of_memory(void) {
  sat_allocator a = {failing_malloc, failing_realloc, plain_free, NULL};
  sat_set_allocator(&a);
  enum { W = 16, H = 16 };
  uint8_t img[W * H];
  memset(img, 0, sizeof img);
  fill_rect(img, W, 3, 3, 9, 8, 255);
  double pts[2 * 64];
  size_t n = 0;
  sat_error err;
  for (int k = 0; k < 2; k++) {
    g_alloc_countdown = k;
    pts[0] = -7.0;
    CHECK(sat_contour_trace(img, W, H, 128, pts, 64, &n, &err) == SAT_ERROR_OUT_OF_MEMORY);
    CHECK(n == 0 && pts[0] == -7.0);
  }
  const size_t counts[2] = {POLY_N, POLY_N}, markers[2] = {0, 0};
  double in[4 * POLY_N], out[4 * POLY_N];
  memcpy(in, g_poly, sizeof g_poly);
  memcpy(in + 2 * POLY_N, g_poly, sizeof g_poly);
  for (int k = 0; k < 3; k++) {
    g_alloc_countdown = k;
    out[0] = -7.0;
    CHECK(sat_contour_correspond(in, counts, markers, 2, out, &err) == SAT_ERROR_OUT_OF_MEMORY);
    CHECK(out[0] == -7.0);
  }
  g_alloc_countdown = -1;
  CHECK(sat_contour_trace(img, W, H, 128, pts, 64, &n, &err) == SAT_OK);
  CHECK(sat_contour_correspond(in, counts, markers, 2, out, &err) == SAT_OK);
  sat_set_allocator(NULL);
}

int main(void) {
  test_antialiased_disc();
  test_binary_disc_area();
  test_two_blobs_and_hole();
  test_border_rectangle();
  test_connectivity();
  test_trace_errors();
  test_correspond();
  test_correspond_errors();
  test_bipyramid();
  test_pipeline();
  test_out_of_memory();
  return check_report("test_contour");
}

/* fuzz_contour.c — libFuzzer harness for the 2D-source stages (SPEC §7): sat_contour_trace on a
 * fuzzed binary image (size, threshold, output room), then sat_contour_correspond on the traced
 * contour plus fuzzed frames (counts, markers, coordinates incl. NaN/Inf/huge), then
 * sat_contour_bipyramid with a fuzzed apex height. Only statuses may come back; a failure must
 * fill err with the same status and a message. */
#include "fuzz_common.h"
#include "sat.h"

#include <stdlib.h>

#define MAX_W 48
#define MAX_PTS 4096
#define MAX_F 3

static void check_err(sat_status st, const sat_error *err) {
  if (st != SAT_OK && (err->status != st || err->message[0] == '\0' || err->stage == NULL)) abort();
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
  reader r = {data, size, 0};
  static uint8_t pixels[MAX_W * MAX_W];
  static double traced[2 * MAX_PTS], contours[2 * MAX_PTS * MAX_F], out[2 * MAX_PTS * MAX_F];
  static double pos[3 * (MAX_PTS + 2)];
  static int32_t tri[3 * 2 * MAX_PTS];
  sat_error err;

  size_t w = rd_u8(&r) % (MAX_W + 1), h = rd_u8(&r) % (MAX_W + 1);
  uint8_t threshold = rd_u8(&r);
  uint8_t room = rd_u8(&r);
  size_t max_points = room == 0 ? MAX_PTS : room;
  uint8_t fill = rd_u8(&r); /* 0: raw bytes, else a run-length picture (bigger shapes) */
  size_t i = 0;
  while (i < w * h) {
    if (fill & 1) {
      uint8_t v = rd_u8(&r), run = rd_u8(&r);
      for (size_t k = 0; k <= run && i < w * h; k++) pixels[i++] = v;
      if (!rd_left(&r)) while (i < w * h) pixels[i++] = 0;
    } else {
      pixels[i++] = rd_u8(&r);
    }
  }
  size_t n = 0;
  sat_status st = sat_contour_trace(w * h ? pixels : NULL, w, h, threshold, traced, max_points, &n, &err);
  check_err(st, &err);
  if (st == SAT_OK && (n == 0 || n > max_points)) abort();
  for (size_t k = 0; k < 2 * n && st == SAT_OK; k++)
    if (!isfinite(traced[k])) abort(); /* SAT_OK promises finite points */
  if (st != SAT_OK || (rd_u8(&r) & 3) == 0) {
    n = rd_u8(&r) % 40; /* a contour from the bytes instead */
    for (size_t k = 0; k < 2 * n; k++) traced[k] = rd_double(&r);
  }

  size_t frames = 1 + rd_u8(&r) % MAX_F;
  size_t counts[MAX_F], markers[MAX_F], total = 0;
  for (size_t f = 0; f < frames; f++) {
    uint8_t c = rd_u8(&r);
    counts[f] = f == 0 ? n : (c & 1 ? n : c % 50);
    if (total + counts[f] > MAX_PTS * MAX_F) counts[f] = 0;
    uint8_t m = rd_u8(&r);
    markers[f] = m == 0xff ? (size_t)-1 : m % (counts[f] + 2);
    for (size_t k = 0; k < counts[f]; k++) {
      double *q = contours + 2 * (total + k);
      if (f == 0 || (c & 1)) {
        q[0] = traced[2 * (k % (n ? n : 1))] * (1.0 + 0.01 * (double)f);
        q[1] = traced[2 * (k % (n ? n : 1)) + 1];
        if (rd_u8(&r) % 16 == 0) q[rd_u8(&r) & 1] = rd_double(&r);
      } else {
        q[0] = rd_double(&r);
        q[1] = rd_double(&r);
      }
    }
    total += counts[f];
  }
  st = sat_contour_correspond(contours, counts, markers, frames, out, &err);
  check_err(st, &err);
  if (st != SAT_OK) {
    for (size_t k = 0; k < 2 * counts[0]; k++) out[k] = contours[k];
  }
  double apex = rd_double(&r);
  st = sat_contour_bipyramid(out, counts[0], apex, pos, tri, &err);
  check_err(st, &err);
  if (st == SAT_OK) {
    for (size_t k = 0; k < 3 * (counts[0] + 2); k++)
      if (!isfinite(pos[k])) abort();
    for (size_t k = 0; k < 6 * counts[0]; k++)
      if (tri[k] < 0 || (size_t)tri[k] >= counts[0] + 2) abort();
  }
  return 0;
}

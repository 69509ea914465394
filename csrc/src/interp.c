/*
 * interp.c — key-frame interpolation (paper §6, eq. 12; SPEC §6).
 *
 * With the blend weights of eq. (12) corrected (SPEC T7), V(t) = (1-t) V1(t) + t V2(t) where
 * V1 = Q_a + t D and V2 = Q_b - (1-t) D: the D terms cancel exactly and V(t) is the linear blend of
 * the two smoothed key frames. The caller then applies (5.2), alignment, averaging and smoothing,
 * exactly as for a key frame.
 */
#include "sat_internal.h"

void sat_interp_linear(const double *a, const double *b, size_t count, double t, double *r) {
  const double s = 1.0 - t;
  for (size_t i = 0; i < 3 * count; i++) r[i] = s * a[i] + t * b[i];
}

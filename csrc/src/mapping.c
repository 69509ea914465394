/*
 * mapping.c — mapping a source ROI into target space (paper §3.2, §3.3; SPEC §2.5, T4):
 *  - PCA boxes: covariance of the ROI vertices, eigenvectors by cyclic 3x3 Jacobi rotations, box
 *    extents along the axes (max - min), flat boxes guarded by 1e-6 x the largest extent;
 *  - the default scale s0 = (Vol_t / Vol_s)^(1/3), the literal volume ratio, or the minor-axes
 *    (cross-section) ratio;
 *  - rotation-minimizing frames along a polyline by the double reflection method (W. Wang,
 *    B. Jüttler, D. Zheng, Y. Liu, "Computation of rotation minimizing frames", ACM TOG 27(1), 2008);
 *  - P^_j = A^t(l_j) + s0 R_j (P_j - foot_j) with R_j = R (paper) or R_j = F_t(l_j) F_s(l_j)^T R (rmf).
 *    With s0 = 1 and R = I the paper rule is the paper's V^ = V + (V_t - V_s).
 *
 * Frames between polyline points are the normalized linear blend of the neighbouring frames
 * (re-orthonormalized), so R_j varies continuously with l. The target's first frame is the source's
 * first frame turned by the smallest rotation that carries the source's first tangent onto the
 * target's, so two sketches that are translates of each other give R_j = R exactly up to rounding.
 */
#include "sat_internal.h"

#include <math.h>
#include <string.h>

/* ------------------------------------------------------------------------------------------------
 * PCA box
 * --------------------------------------------------------------------------------------------- */

/* Symmetric 3x3 eigen-decomposition by cyclic Jacobi rotations: values descending, rows of
 * r_vectors the unit eigenvectors. (linalg.c has a public one; this file keeps its own so that the
 * mapping stage stands alone.) */
static void jacobi3(const double s[9], double r_values[3], double r_vectors[9]) {
  double a[3][3], v[3][3] = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  for (int i = 0; i < 3; i++)
    for (int j = 0; j < 3; j++) a[i][j] = 0.5 * (s[3 * i + j] + s[3 * j + i]);
  for (int sweep = 0; sweep < 64; sweep++) {
    const double off = a[0][1] * a[0][1] + a[0][2] * a[0][2] + a[1][2] * a[1][2];
    const double diag = a[0][0] * a[0][0] + a[1][1] * a[1][1] + a[2][2] * a[2][2];
    if (off <= 1e-32 * diag || off == 0.0) break;
    for (int p = 0; p < 2; p++)
      for (int q = p + 1; q < 3; q++) {
        if (a[p][q] == 0.0) continue;
        /* the rotation angle that zeroes a[p][q]: tan(2 phi) = 2 a_pq / (a_qq - a_pp), smaller root */
        const double theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
        const double t = (theta >= 0.0 ? 1.0 : -1.0) / (fabs(theta) + sqrt(theta * theta + 1.0));
        const double c = 1.0 / sqrt(t * t + 1.0), sn = t * c;
        for (int k = 0; k < 3; k++) { /* A <- A J (columns p, q) */
          const double akp = a[k][p], akq = a[k][q];
          a[k][p] = c * akp - sn * akq;
          a[k][q] = sn * akp + c * akq;
        }
        for (int k = 0; k < 3; k++) { /* A <- J^T A (rows p, q) */
          const double apk = a[p][k], aqk = a[q][k];
          a[p][k] = c * apk - sn * aqk;
          a[q][k] = sn * apk + c * aqk;
        }
        for (int k = 0; k < 3; k++) { /* V <- V J: columns of V are eigenvectors */
          const double vkp = v[k][p], vkq = v[k][q];
          v[k][p] = c * vkp - sn * vkq;
          v[k][q] = sn * vkp + c * vkq;
        }
      }
  }
  int order[3] = {0, 1, 2};
  for (int i = 0; i < 3; i++)
    for (int j = i + 1; j < 3; j++)
      if (a[order[j]][order[j]] > a[order[i]][order[i]]) {
        int t = order[i];
        order[i] = order[j];
        order[j] = t;
      }
  for (int i = 0; i < 3; i++) {
    r_values[i] = a[order[i]][order[i]];
    for (int k = 0; k < 3; k++) r_vectors[3 * i + k] = v[k][order[i]];
  }
}

static void normalize3(double v[3]) {
  const double l = sat_v3_length(v);
  if (l > 0.0) {
    v[0] /= l;
    v[1] /= l;
    v[2] /= l;
  }
}

void sat_pca_box(const double *positions, const int32_t *indices, size_t count, double r_axes[9], double r_extents[3],
                 double r_center[3]) {
  static const double identity[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  memcpy(r_axes, identity, sizeof identity);
  r_extents[0] = r_extents[1] = r_extents[2] = 0.0;
  r_center[0] = r_center[1] = r_center[2] = 0.0;
  if (!positions || count == 0) return;
#define PCA_POINT(i) (positions + 3 * (size_t)(indices ? indices[i] : (int32_t)(i)))
  double c[3] = {0.0, 0.0, 0.0};
  for (size_t i = 0; i < count; i++) sat_v3_add(c, c, PCA_POINT(i));
  for (int a = 0; a < 3; a++) c[a] /= (double)count;
  double cov[9] = {0};
  for (size_t i = 0; i < count; i++) {
    double d[3];
    sat_v3_sub(d, PCA_POINT(i), c);
    for (int r = 0; r < 3; r++)
      for (int k = r; k < 3; k++) cov[3 * r + k] += d[r] * d[k];
  }
  cov[3] = cov[1];
  cov[6] = cov[2];
  cov[7] = cov[5];
  double values[3], axes[9];
  jacobi3(cov, values, axes);
  /* deterministic signs: the largest component of axes 1 and 2 is positive; axis 3 = 1 x 2 */
  for (int r = 0; r < 2; r++) {
    int big = 0;
    for (int k = 1; k < 3; k++)
      if (fabs(axes[3 * r + k]) > fabs(axes[3 * r + big])) big = k;
    if (axes[3 * r + big] < 0.0)
      for (int k = 0; k < 3; k++) axes[3 * r + k] = -axes[3 * r + k];
    normalize3(axes + 3 * r);
  }
  sat_v3_cross(axes + 6, axes, axes + 3);
  normalize3(axes + 6);
  double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
  for (size_t i = 0; i < count; i++) {
    double d[3];
    sat_v3_sub(d, PCA_POINT(i), c);
    for (int r = 0; r < 3; r++) {
      const double p = sat_v3_dot(d, axes + 3 * r);
      if (p < lo[r]) lo[r] = p;
      if (p > hi[r]) hi[r] = p;
    }
  }
#undef PCA_POINT
  double emax = 0.0, e[3];
  for (int r = 0; r < 3; r++) {
    e[r] = hi[r] - lo[r];
    if (e[r] > emax) emax = e[r];
  }
  /* SPEC §2.5: a flat ROI would give a zero volume */
  for (int r = 0; r < 3; r++) r_extents[r] = fmax(e[r], 1e-6 * emax);
  memcpy(r_axes, axes, sizeof axes);
  memcpy(r_center, c, sizeof c);
}

double sat_scale_from_boxes(const double source_extents[3], const double target_extents[3], sat_scale_rule rule) {
  for (int r = 0; r < 3; r++)
    if (!(source_extents[r] > 0.0) || !(target_extents[r] > 0.0) || !isfinite(source_extents[r]) ||
        !isfinite(target_extents[r]))
      return 0.0;
  /* ratios per axis first, so that tiny or huge boxes do not overflow the volumes */
  const double r0 = target_extents[0] / source_extents[0], r1 = target_extents[1] / source_extents[1],
               r2 = target_extents[2] / source_extents[2];
  switch (rule) {
    case SAT_SCALE_LITERAL: return r0 * r1 * r2;
    case SAT_SCALE_CROSS: return sqrt(r1 * r2);
    case SAT_SCALE_CUBE_ROOT:
    default: return cbrt(r0 * r1 * r2);
  }
}

/* ------------------------------------------------------------------------------------------------
 * Rotation-minimizing frames
 * --------------------------------------------------------------------------------------------- */

/* Unit tangent at point i: central difference inside, one-sided at the ends; a zero difference
 * falls back to the neighbouring segment, then to `fallback`. */
static void tangent_at(const sat_polyline *line, size_t i, const double fallback[3], double r_t[3]) {
  const double *P = line->points;
  const size_t n = line->count;
  const size_t a = i > 0 ? i - 1 : 0, b = i + 1 < n ? i + 1 : n - 1;
  sat_v3_sub(r_t, P + 3 * b, P + 3 * a);
  if (sat_v3_dot(r_t, r_t) == 0.0 && b > i) sat_v3_sub(r_t, P + 3 * b, P + 3 * i);
  if (sat_v3_dot(r_t, r_t) == 0.0 && i > a) sat_v3_sub(r_t, P + 3 * i, P + 3 * a);
  if (sat_v3_dot(r_t, r_t) == 0.0) memcpy(r_t, fallback, 3 * sizeof(double));
  normalize3(r_t);
}

static void set_frame(double *F, const double t[3], const double r[3]) {
  double s[3];
  sat_v3_cross(s, t, r);
  for (int k = 0; k < 3; k++) {
    F[3 * k + 0] = t[k];
    F[3 * k + 1] = r[k];
    F[3 * k + 2] = s[k];
  }
}

/* A unit vector perpendicular to unit t: the coordinate axis least aligned with t, made orthogonal. */
static void some_normal(const double t[3], double r_r[3]) {
  int k = 0;
  for (int a = 1; a < 3; a++)
    if (fabs(t[a]) < fabs(t[k])) k = a;
  double e[3] = {0.0, 0.0, 0.0};
  e[k] = 1.0;
  const double d = sat_v3_dot(e, t);
  for (int a = 0; a < 3; a++) r_r[a] = e[a] - d * t[a];
  normalize3(r_r);
}

/* Double reflection: reflect (r_i, t_i) in the bisector plane of x_i x_{i+1}, then in the plane that
 * sends the reflected tangent onto t_{i+1}. */
static void rmf_propagate(const sat_polyline *line, const double r0[3], double *r_frames) {
  const size_t n = line->count;
  const double *P = line->points;
  double t[3], r[3];
  const double up[3] = {1.0, 0.0, 0.0};
  tangent_at(line, 0, up, t);
  memcpy(r, r0, sizeof r);
  set_frame(r_frames, t, r);
  for (size_t i = 0; i + 1 < n; i++) {
    double v1[3], tn[3], rl[3], tl[3], v2[3];
    sat_v3_sub(v1, P + 3 * (i + 1), P + 3 * i);
    tangent_at(line, i + 1, t, tn);
    const double c1 = sat_v3_dot(v1, v1);
    if (c1 > 0.0) {
      const double fr = 2.0 / c1 * sat_v3_dot(v1, r), ft = 2.0 / c1 * sat_v3_dot(v1, t);
      for (int k = 0; k < 3; k++) {
        rl[k] = r[k] - fr * v1[k];
        tl[k] = t[k] - ft * v1[k];
      }
    } else {
      memcpy(rl, r, sizeof rl);
      memcpy(tl, t, sizeof tl);
    }
    sat_v3_sub(v2, tn, tl);
    const double c2 = sat_v3_dot(v2, v2);
    if (c2 > 0.0) {
      const double f2 = 2.0 / c2 * sat_v3_dot(v2, rl);
      for (int k = 0; k < 3; k++) r[k] = rl[k] - f2 * v2[k];
    } else {
      memcpy(r, rl, sizeof r);
    }
    /* reflections are orthogonal; this only removes rounding drift */
    const double d = sat_v3_dot(r, tn);
    for (int k = 0; k < 3; k++) r[k] -= d * tn[k];
    normalize3(r);
    memcpy(t, tn, sizeof t);
    set_frame(r_frames + 9 * (i + 1), t, r);
  }
}

/* The first normal points where the sketch first bends (the principal normal there), so a planar
 * sketch gets its plane's normal as binormal; a straight sketch gets some_normal. Any choice gives
 * the same F_t F_s^T in sat_map_vertices: turning the first frame about its tangent turns every
 * frame of both sketches the same way. */
void sat_rmf_frames(const sat_polyline *line, double *r_frames) {
  if (!line || !r_frames || line->count == 0) return;
  double t[3], r[3] = {0.0, 0.0, 0.0};
  const double up[3] = {1.0, 0.0, 0.0};
  tangent_at(line, 0, up, t);
  int found = 0;
  for (size_t i = 1; i < line->count && !found; i++) {
    double ti[3], c[3];
    tangent_at(line, i, t, ti);
    sat_v3_cross(c, t, ti);
    if (sat_v3_length(c) > 1e-9) {
      const double d = sat_v3_dot(ti, t);
      for (int k = 0; k < 3; k++) r[k] = ti[k] - d * t[k];
      normalize3(r);
      found = 1;
    }
  }
  if (!found) some_normal(t, r);
  rmf_propagate(line, r, r_frames);
}

/* Frame at normalized arc length l: normalized blend of the two neighbouring frames. */
static void frame_at(const sat_polyline *line, const double *frames, double l, double r_F[9]) {
  const size_t n = line->count;
  if (!(l > 0.0) || n < 2) {
    memcpy(r_F, frames, 9 * sizeof(double));
    return;
  }
  if (l >= 1.0) {
    memcpy(r_F, frames + 9 * (n - 1), 9 * sizeof(double));
    return;
  }
  const double s = l * line->length;
  size_t lo = 0, hi = n - 1;
  while (hi - lo > 1) {
    size_t mid = lo + (hi - lo) / 2;
    if (line->cum[mid] <= s)
      lo = mid;
    else
      hi = mid;
  }
  const double seg = line->cum[lo + 1] - line->cum[lo];
  const double f = seg > 0.0 ? fmin(1.0, fmax(0.0, (s - line->cum[lo]) / seg)) : 0.0;
  const double *A = frames + 9 * lo, *B = A + 9;
  double t[3], r[3];
  for (int k = 0; k < 3; k++) {
    t[k] = (1.0 - f) * A[3 * k] + f * B[3 * k];
    r[k] = (1.0 - f) * A[3 * k + 1] + f * B[3 * k + 1];
  }
  const double tl = sat_v3_length(t);
  if (!(tl > 1e-12)) {
    memcpy(r_F, f < 0.5 ? A : B, 9 * sizeof(double));
    return;
  }
  for (int k = 0; k < 3; k++) t[k] /= tl;
  const double d = sat_v3_dot(r, t);
  for (int k = 0; k < 3; k++) r[k] -= d * t[k];
  if (!(sat_v3_length(r) > 1e-12)) {
    memcpy(r_F, f < 0.5 ? A : B, 9 * sizeof(double));
    return;
  }
  normalize3(r);
  set_frame(r_F, t, r);
}

/* Rotates v by the smallest rotation taking unit a onto unit b (Rodrigues); for opposite a and b,
 * the half turn about v's own direction when v is perpendicular to a (as it is here). */
static void minimal_rotate(const double a[3], const double b[3], const double v[3], double r_v[3]) {
  double k[3];
  sat_v3_cross(k, a, b);
  const double sn = sat_v3_length(k), cs = sat_v3_dot(a, b);
  if (!(sn > 1e-15)) {
    memcpy(r_v, v, 3 * sizeof(double));
    return;
  }
  for (int i = 0; i < 3; i++) k[i] /= sn;
  double kv[3];
  sat_v3_cross(kv, k, v);
  const double kd = sat_v3_dot(k, v);
  for (int i = 0; i < 3; i++) r_v[i] = v[i] * cs + kv[i] * sn + k[i] * kd * (1.0 - cs);
}

/* ------------------------------------------------------------------------------------------------
 * The map
 * --------------------------------------------------------------------------------------------- */

static int line_ok(const sat_polyline *line) {
  return line && line->points && line->cum && line->count >= 2 && line->length > 0.0 && isfinite(line->length);
}

sat_status sat_map_vertices(const double *source_positions, const int32_t *indices, size_t count,
                            const double *source_l, const double *source_foot, const sat_polyline *source_line,
                            const sat_polyline *target_line, double s0, const double rotation[9], sat_map_rule rule,
                            double *r_mapped, double *r_rotations, sat_error *err) {
  if (!source_positions || (count > 0 && !indices) || !source_l || !source_foot || !r_mapped)
    return sat_fail(err, SAT_ERROR_ARGUMENT, "mapping", -1, "mapping: an input or output array is missing (NULL)");
  if (!line_ok(source_line) || !line_ok(target_line))
    return sat_fail(err, SAT_ERROR_ARGUMENT, "mapping", -1,
                    "mapping: both sketches need at least 2 points and a positive length (source %zu, target %zu points)",
                    source_line ? source_line->count : (size_t)0, target_line ? target_line->count : (size_t)0);
  if (!(s0 > 0.0) || !isfinite(s0))
    return sat_fail(err, SAT_ERROR_ARGUMENT, "mapping", -1, "mapping: the scale s0 must be positive and finite, not %g",
                    s0);
  if (rule != SAT_MAP_PAPER && rule != SAT_MAP_RMF)
    return sat_fail(err, SAT_ERROR_ARGUMENT, "mapping", -1, "mapping: unknown map rule %d (0 paper, 1 rmf)", (int)rule);
  static const double identity[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  const double *R = rotation ? rotation : identity;
  for (int k = 0; k < 9; k++)
    if (!isfinite(R[k]))
      return sat_fail(err, SAT_ERROR_ARGUMENT, "mapping", -1, "mapping: rotation entry %d is NaN or infinite", k);
  for (size_t r = 0; r < count; r++) {
    const int32_t j = indices[r];
    if (j < 0)
      return sat_fail(err, SAT_ERROR_ARGUMENT, "mapping", (long)r, "mapping: ROI entry %zu has a negative index %ld", r,
                      (long)j);
    const double *f = source_foot + 3 * (size_t)j;
    if (!isfinite(source_l[j]) || !isfinite(f[0] + f[1] + f[2]))
      return sat_fail(err, SAT_ERROR_ARGUMENT, "mapping", (long)j, "mapping: source vertex %ld has no valid sketch foot",
                      (long)j);
  }

  double *fs = NULL, *ft = NULL;
  if (rule == SAT_MAP_RMF) {
    fs = sat_malloc(9 * source_line->count * sizeof *fs);
    ft = sat_malloc(9 * target_line->count * sizeof *ft);
    if (!fs || !ft) {
      sat_free(fs);
      sat_free(ft);
      return sat_fail_oom(err, "mapping");
    }
    sat_rmf_frames(source_line, fs);
    double ts[3] = {fs[0], fs[3], fs[6]}, rs[3] = {fs[1], fs[4], fs[7]}, tt[3], rt[3];
    const double up[3] = {1.0, 0.0, 0.0};
    tangent_at(target_line, 0, up, tt);
    minimal_rotate(ts, tt, rs, rt);
    const double d = sat_v3_dot(rt, tt);
    for (int k = 0; k < 3; k++) rt[k] -= d * tt[k];
    if (!(sat_v3_length(rt) > 1e-12)) some_normal(tt, rt);
    normalize3(rt);
    rmf_propagate(target_line, rt, ft);
  }

  for (size_t r = 0; r < count; r++) {
    const size_t j = (size_t)indices[r];
    const double l = source_l[j];
    double at[3], off[3], Rj[9];
    sat_polyline_at(target_line, l, at, NULL);
    sat_v3_sub(off, source_positions + 3 * j, source_foot + 3 * j);
    if (rule == SAT_MAP_RMF) {
      double Fs[9], Ft[9], FsT[9], M[9];
      frame_at(source_line, fs, l, Fs);
      frame_at(target_line, ft, l, Ft);
      for (int a = 0; a < 3; a++)
        for (int b = 0; b < 3; b++) FsT[3 * a + b] = Fs[3 * b + a];
      for (int a = 0; a < 3; a++)
        for (int b = 0; b < 3; b++) M[3 * a + b] = Ft[3 * a] * FsT[b] + Ft[3 * a + 1] * FsT[3 + b] + Ft[3 * a + 2] * FsT[6 + b];
      for (int a = 0; a < 3; a++)
        for (int b = 0; b < 3; b++) Rj[3 * a + b] = M[3 * a] * R[b] + M[3 * a + 1] * R[3 + b] + M[3 * a + 2] * R[6 + b];
    } else {
      memcpy(Rj, R, sizeof Rj);
    }
    for (int a = 0; a < 3; a++)
      r_mapped[3 * r + a] = at[a] + s0 * (Rj[3 * a] * off[0] + Rj[3 * a + 1] * off[1] + Rj[3 * a + 2] * off[2]);
    if (r_rotations) memcpy(r_rotations + 9 * r, Rj, sizeof Rj);
  }
  sat_free(fs);
  sat_free(ft);
  return SAT_OK;
}

/*
 * deform.c — per-frame deformation of one target ROI (paper §3.2 eq. 4, §5.1 eqs 5.1–5.2;
 * SPEC §3.5–3.6).
 *
 * Differential MVC: dV_i = sum_j lambda_ij dP~_j with the CSR weights W_k built at bind time, so a
 * frame costs one sparse product per pair. (5.1) is read as a displacement scaling by
 * kappa_i = (L_t / L_s) s_i (SPEC T5/T13: the literal form is exactly cancelled by (5.2)); the
 * literal form is kept as an option. (5.2) rescales the ROI to its rest mean radius. The
 * in-between blend of eq. (12) (SPEC §6) is here too: it is the per-frame input of the same steps.
 */
#include "sat_internal.h"

#include <math.h>

void sat_deform_moments(const sat_csr *W, const double *dP) {
  if (W->tree) sat_ftree_moments(W->tree, dP);
}

void sat_deform_rows(sat_part *part, const sat_csr *W, const double *dP, const double *X, const double *kappa,
                     sat_eq51_rule rule, double literal_factor, size_t begin, size_t end) {
  for (size_t r = begin; r < end; r++) {
    double d[3] = {0.0, 0.0, 0.0};
    for (size_t e = W->ptr[r]; e < W->ptr[r + 1]; e++) {
      const double *p = dP + 3 * (size_t)W->col[e];
      const double w = W->val[e];
      d[0] += w * p[0];
      d[1] += w * p[1];
      d[2] += w * p[2];
    }
    if (W->tree) {
      /* far-field entries: the clusters' affine fits of this frame's dP (farfield.c) */
      const size_t b = W->far_ptr[r];
      sat_ftree_apply(W->tree, W->far_node + b, W->far_coef + 4 * b, W->far_ptr[r + 1] - b, d);
    }
    const double *x = X + 3 * (size_t)part->vertex[r];
    double *v = part->V + 3 * r;
    if (rule == SAT_EQ51_LITERAL) {
      /* V <- C + (L_s/L_t) s (X + dV - C), SPEC §3.6 OPTION */
      const double k = literal_factor * kappa[r];
      for (int c = 0; c < 3; c++) v[c] = part->rest_center[c] + k * (x[c] + d[c] - part->rest_center[c]);
    } else {
      /* eq. (5.1), displacement reading: V = X + kappa dV */
      for (int c = 0; c < 3; c++) v[c] = x[c] + kappa[r] * d[c];
    }
  }
}

void sat_deform_part(sat_part *part, const sat_csr *W, const double *dP, const double *X,
                     const double *kappa, sat_eq51_rule rule, double literal_factor) {
  sat_deform_moments(W, dP);
  sat_deform_rows(part, W, dP, X, kappa, rule, literal_factor, 0, part->count);
}

void sat_part_rest_stats(sat_part *part, const double *X) {
  double c[3] = {0.0, 0.0, 0.0};
  for (size_t r = 0; r < part->count; r++) sat_v3_add(c, c, X + 3 * (size_t)part->vertex[r]);
  const double inv = part->count ? 1.0 / (double)part->count : 0.0;
  for (int k = 0; k < 3; k++) c[k] *= inv;
  double radius = 0.0;
  for (size_t r = 0; r < part->count; r++) radius += sat_v3_dist(X + 3 * (size_t)part->vertex[r], c);
  for (int k = 0; k < 3; k++) part->rest_center[k] = c[k];
  part->rest_radius = radius * inv;
}

void sat_eq52_apply(sat_part *part, sat_eq52_rule rule) {
  if (rule == SAT_EQ52_OFF || part->count == 0) return;
  double g[3] = {0.0, 0.0, 0.0};
  for (size_t r = 0; r < part->count; r++) sat_v3_add(g, g, part->V + 3 * r);
  const double inv = 1.0 / (double)part->count;
  for (int k = 0; k < 3; k++) g[k] *= inv;
  double d0 = 0.0;
  for (size_t r = 0; r < part->count; r++) d0 += sat_v3_dist(part->V + 3 * r, g);
  d0 *= inv;
  const double d1 = part->rest_radius;
  /* eq. (5.2): d0 is measured about the deformed centroid (SPEC T6); a collapsed ROI is left alone */
  if (!(d0 > 1e-12 * d1)) return;
  const double k = d1 / d0;
  if (k == 1.0) return; /* rigid (or rest) frame: leave the positions bit-exact */
  const double *center = rule == SAT_EQ52_DEFORMED_CENTER ? g : part->rest_center;
  for (size_t r = 0; r < part->count; r++) {
    double *v = part->V + 3 * r;
    for (int c = 0; c < 3; c++) v[c] = center[c] + k * (v[c] - center[c]);
  }
}

/* In-betweens (paper §6, eq. 12; SPEC §6): with the blend weights of eq. (12) corrected (SPEC T7),
 * V(t) = (1-t) V1(t) + t V2(t) where V1 = Q_a + t D and V2 = Q_b - (1-t) D: the D terms cancel
 * exactly and V(t) is the linear blend of the two smoothed key frames. The caller then applies (5.2),
 * alignment, averaging and smoothing, exactly as for a key frame. */
void sat_interp_linear(const double *a, const double *b, size_t count, double t, double *r) {
  const double s = 1.0 - t;
  for (size_t i = 0; i < 3 * count; i++) r[i] = s * a[i] + t * b[i];
}

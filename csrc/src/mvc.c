/*
 * mvc.c — mean value coordinates of a point with respect to a closed triangle cage (SPEC §3.1).
 *
 * Paper: Lu, Zhang, Ye 2008, §3.1, eqs (2)-(3) (typo T2 fixed: w_j = n_j.m / (n_j.(P_j - x))).
 * Evaluated in the robust sin/theta form of
 *   T. Ju, S. Schaefer, J. Warren, "Mean Value Coordinates for Closed Triangular Meshes",
 *   SIGGRAPH 2005, §3.3 (pseudo-code), which is the same quantity as the paper's mean-vector form
 *   but has explicit branches for the degenerate configurations: x on a vertex (interpolation),
 *   x inside a face (2D barycentrics) and x coplanar with a face outside it (the face is skipped).
 *
 * Virtual vertices (SPEC §3.2, the paper's vertex at infinity) carry mu = 0: they contribute their
 * direction to the spherical triangles of their faces, but their own weight, which decays like
 * 1/distance, is the limit 0. The same loop also accumulates the weight sum as if every mu were 1,
 * which the hole safeguard of weights.c needs (rho = sum_real / sum_all, SPEC §3.2).
 *
 * Numerics. The branches, tolerances and formulas are those of SPEC §3.1; a few quantities are
 * evaluated by exact identities that keep more digits or save time:
 *  - theta_k from the smaller of the half-chords |u_a - u_b|/2 = sin(theta/2) and
 *    |u_a + u_b|/2 = cos(theta/2), so that theta near pi (x on an edge) is as accurate as near 0;
 *  - sin h and cos h from the half-chords by the addition formulas, sin(h - theta_k) by the
 *    subtraction formula (no trigonometric call besides the three asin);
 *  - s_k = sign(det) sqrt(1 - c_k^2) as det / (sin theta_{k+1} sin theta_{k-1}) (spherical law of
 *    sines), which stays accurate where c_k is near +-1, and therefore
 *    w_k = (theta_k - c_{k+1} theta_{k-1} - c_{k-1} theta_{k+1}) sin theta_k / (d_k det).
 * What remains is intrinsic to the formula: a triangle seen nearly edge-on has terms that are 0/0
 * limits, with rounding error of about 1e-16 / |det|, and the SPEC skips triangles with
 * |det| < 1e-8 (an error of about |det|); linear precision is therefore about 1e-12 in general but
 * only about 1e-8 for points within ~1e-8 (relative) of some triangle's plane (test_mvc measures it).
 */
#include "sat_internal.h"

#include <math.h>
#include <string.h>

/* Angular tolerance of SPEC §3.1 (zero solid angle, x inside a face, x coplanar with a face). */
#define MVC_EPS 1e-8
/* Distance tolerance relative to the cage's bounding-box diagonal (x on a vertex). */
#define MVC_EPS_DIST 1e-12
#define MVC_PI 3.14159265358979323846

static double det3(const double *a, const double *b, const double *c) {
  double bc[3];
  sat_v3_cross(bc, b, c);
  return sat_v3_dot(a, bc);
}

/* The arc between two unit directions, everything a triangle needs of one of its edges:
 * half-chords sm = |a - b|/2 = sin(theta/2) and cp = |a + b|/2 = cos(theta/2); theta = 2 asin of the
 * smaller one is accurate to rounding both near 0 and near pi (where acos of a.b, or asin of
 * |a - b|/2 alone, loses half the digits and misses x on an edge). Symmetric in a and b, bit for
 * bit, so an edge shared by two triangles gives both the same values. */
enum { ARC_SM, ARC_CP, ARC_THETA, ARC_SIN, ARC_COS, ARC_INV_SIN, ARC_SIZE };

static void edge_arc(const double *a, const double *b, double *arc) {
  const double dm[3] = {a[0] - b[0], a[1] - b[1], a[2] - b[2]};
  const double dp[3] = {a[0] + b[0], a[1] + b[1], a[2] + b[2]};
  const double sm = 0.5 * sqrt(sat_v3_dot(dm, dm)), cp = 0.5 * sqrt(sat_v3_dot(dp, dp));
  arc[ARC_SM] = sm;
  arc[ARC_CP] = cp;
  arc[ARC_THETA] = sm <= cp ? 2.0 * asin(sm) : MVC_PI - 2.0 * asin(cp < 1.0 ? cp : 1.0);
  arc[ARC_SIN] = 2.0 * sm * cp;
  arc[ARC_COS] = (cp - sm) * (cp + sm);
  arc[ARC_INV_SIN] = 1.0 / arc[ARC_SIN];
}

sat_mvc_kind sat_mvc_weights(const double x[3], const double *cage, size_t cage_count, const uint8_t *mu,
                             const int32_t *triangles, size_t triangle_count, double *r_weights,
                             double *scratch, double *r_sum_all) {
  return sat_mvc_weights_edges(x, cage, cage_count, mu, triangles, triangle_count, NULL, NULL, 0, r_weights, scratch,
                               NULL, r_sum_all);
}

/* Unit directions u_j = (p_j - x) / |p_j - x| and 1 / |p_j - x| of every cage vertex. Returns 0, with
 * the vertex in *r_on_vertex, when x lies on a cage vertex (within MVC_EPS_DIST of the cage size). */
static int unit_directions(const double x[3], const double *cage, size_t cage_count, double *inv_dist, double *dir,
                           size_t *r_on_vertex) {
  const double eps_d = MVC_EPS_DIST * sat_bbox_diagonal(cage, cage_count);
  for (size_t j = 0; j < cage_count; j++) {
    double e[3];
    sat_v3_sub(e, cage + 3 * j, x);
    const double d = sqrt(sat_v3_dot(e, e));
    if (d <= eps_d) {
      *r_on_vertex = j;
      return 0;
    }
    const double inv = 1.0 / d;
    inv_dist[j] = inv;
    dir[3 * j + 0] = e[0] * inv;
    dir[3 * j + 1] = e[1] * inv;
    dir[3 * j + 2] = e[2] * inv;
  }
  return 1;
}

/* x inside triangle tri: the weights are its barycentrics alone (see below). */
static sat_mvc_kind on_face(const int32_t *tri, const double sin_theta[3], const double *inv_dist, const uint8_t *mu,
                            size_t cage_count, double *r_weights, double *r_sum_all) {
  /* x lies inside this triangle: 2D barycentrics b_k = sin(theta_k) d_{k-1} d_{k+1}. A virtual
   * vertex is at infinity, so its own share vanishes and its distance drops out of the other
   * two (D = 1), which is the exact limit of a far vertex (SPEC §3.1). */
  double b[3], bc[3], sum_b = 0.0, sum_bc = 0.0;
  for (int k = 0; k < 3; k++) {
    const int32_t km = tri[(k + 2) % 3], kp = tri[(k + 1) % 3];
    const double dist_m = 1.0 / inv_dist[km], dist_p = 1.0 / inv_dist[kp];
    const double dm = (!mu || mu[km]) ? dist_m : 1.0;
    const double dp = (!mu || mu[kp]) ? dist_p : 1.0;
    b[k] = (!mu || mu[tri[k]]) ? sin_theta[k] * dm * dp : 0.0;
    bc[k] = sin_theta[k] * dist_m * dist_p;
    sum_b += b[k];
    sum_bc += bc[k];
  }
  /* earlier triangles may have accumulated general weights: the face decides alone */
  memset(r_weights, 0, cage_count * sizeof(double));
  if (!(sum_b > 0.0)) return SAT_MVC_DEGENERATE;
  double sum_bc_real = 0.0;
  for (int k = 0; k < 3; k++) {
    r_weights[tri[k]] += b[k] / sum_b;
    if (!mu || mu[tri[k]]) sum_bc_real += bc[k];
  }
  /* Scaled like the returned weights, the all-real barycentrics sum to sum_bc / sum_bc_real,
   * so sum(weights) / sum_all is the real share 1 - lambda_C of the closed coordinates. */
  if (r_sum_all) *r_sum_all = sum_bc_real > 0.0 ? sum_bc / sum_bc_real : HUGE_VAL;
  return SAT_MVC_ON_FACE;
}

sat_mvc_kind sat_mvc_weights_edges(const double x[3], const double *cage, size_t cage_count, const uint8_t *mu,
                                   const int32_t *triangles, size_t triangle_count, const int32_t *tri_edges,
                                   const int32_t *edges, size_t edge_count, double *r_weights, double *scratch,
                                   double *edge_scratch, double *r_sum_all) {
  double *inv_dist = scratch;
  double *dir = scratch + cage_count;
  double sum_all = 0.0;
  int contributed = 0;

  memset(r_weights, 0, cage_count * sizeof(double));
  if (r_sum_all) *r_sum_all = 0.0;

  size_t on_vertex;
  if (!unit_directions(x, cage, cage_count, inv_dist, dir, &on_vertex)) {
    if (!mu || mu[on_vertex]) {
      /* interpolation property: lambda = e_j */
      r_weights[on_vertex] = 1.0;
      if (r_sum_all) *r_sum_all = 1.0;
      return SAT_MVC_ON_VERTEX;
    }
    /* x sits on a virtual vertex: its direction, the only thing it contributes, is undefined */
    return SAT_MVC_DEGENERATE;
  }

  /* with an edge table, each edge's arc once (an interior edge serves two triangles) */
  if (tri_edges)
    for (size_t e = 0; e < edge_count; e++)
      edge_arc(dir + 3 * (size_t)edges[2 * e], dir + 3 * (size_t)edges[2 * e + 1], edge_scratch + ARC_SIZE * e);

  for (size_t t = 0; t < triangle_count; t++) {
    const int32_t *tri = triangles + 3 * t;
    const double *u[3] = {dir + 3 * (size_t)tri[0], dir + 3 * (size_t)tri[1], dir + 3 * (size_t)tri[2]};
    double theta[3], sin_theta[3], cos_theta[3], sin_half[3], cos_half[3], inv_sin[3];
    int flat = 0;
    for (int k = 0; k < 3; k++) {
      /* the arc opposite vertex k */
      double own[ARC_SIZE];
      const double *arc = own;
      if (tri_edges) arc = edge_scratch + ARC_SIZE * (size_t)tri_edges[3 * t + (size_t)k];
      else edge_arc(u[(k + 1) % 3], u[(k + 2) % 3], own);
      theta[k] = arc[ARC_THETA];
      sin_half[k] = arc[ARC_SM];
      cos_half[k] = arc[ARC_CP];
      sin_theta[k] = arc[ARC_SIN];
      cos_theta[k] = arc[ARC_COS];
      inv_sin[k] = arc[ARC_INV_SIN];
      if (theta[k] < MVC_EPS) flat = 1;
    }
    if (flat) continue; /* two directions coincide: zero solid angle */

    const double h = 0.5 * (theta[0] + theta[1] + theta[2]);
    if (MVC_PI - h < MVC_EPS) {
      return on_face(tri, sin_theta, inv_dist, mu, cage_count, r_weights, r_sum_all);
    }

    /* h = sum of the half arcs: sin h, cos h by the addition formulas from the half-chords, and
     * sin(h - theta_k) by the subtraction formula, so no trigonometric call beyond the three asin */
    const double s0 = sin_half[0], s1 = sin_half[1], s2 = sin_half[2];
    const double c0 = cos_half[0], c1 = cos_half[1], c2 = cos_half[2];
    const double sin_h = s0 * c1 * c2 + c0 * s1 * c2 + c0 * c1 * s2 - s0 * s1 * s2;
    const double cos_h = c0 * c1 * c2 - s0 * s1 * c2 - s0 * c1 * s2 - c0 * s1 * s2;
    double c[3];
    for (int k = 0; k < 3; k++) {
      const double sin_h_k = sin_h * cos_theta[k] - cos_h * sin_theta[k];
      double ck = 2.0 * sin_h * sin_h_k * inv_sin[(k + 1) % 3] * inv_sin[(k + 2) % 3] - 1.0;
      if (ck > 1.0) ck = 1.0;
      if (ck < -1.0) ck = -1.0;
      c[k] = ck;
    }
    const double det = det3(u[0], u[1], u[2]);
    if (fabs(det) < MVC_EPS) continue; /* x coplanar with the triangle but outside it */
    /* s_k = sign(det) sqrt(1 - c_k^2) is the sine of the spherical angle at vertex k; by the
     * spherical law of sines it equals det / (sin theta_{k+1} sin theta_{k-1}), which keeps its
     * digits where c_k is close to +-1 (x near the plane of the triangle) */
    int skip = 0;
    for (int k = 0; k < 3; k++) {
      if (fabs(det * inv_sin[(k + 1) % 3] * inv_sin[(k + 2) % 3]) <= MVC_EPS) skip = 1;
    }
    if (skip) continue;

    const double inv_det = 1.0 / det;
    for (int k = 0; k < 3; k++) {
      const int kp = (k + 1) % 3, km = (k + 2) % 3;
      const int32_t j = tri[k];
      /* Ju et al. 2005: w_k = (theta_k - c_{k+1} theta_{k-1} - c_{k-1} theta_{k+1})
       *                       / (d_k sin(theta_{k+1}) s_{k-1}),
       * and sin(theta_{k+1}) s_{k-1} = det / sin(theta_k) by the identity above */
      const double wk = (theta[k] - c[kp] * theta[km] - c[km] * theta[kp]) * sin_theta[k] * inv_det * inv_dist[j];
      sum_all += wk;
      if (!mu || mu[j]) r_weights[j] += wk;
    }
    contributed = 1;
  }

  if (r_sum_all) *r_sum_all = sum_all;
  return contributed ? SAT_MVC_GENERAL : SAT_MVC_DEGENERATE;
}

/*
 * gradient.c — gradient-domain transfer (beyond the paper, SPEC §11.1).
 *
 * Deformation transfer in the manner of Sumner & Popović, "Deformation Transfer for Triangle
 * Meshes", SIGGRAPH 2004, with the correspondence taken from the sketches instead of markers:
 *
 *  - Source gradient of a triangle (v1, v2, v3), rest -> frame: with e1 = v2 - v1, e2 = v3 - v1 and
 *    the fourth vertex's edge e4 = (e1 x e2) / sqrt(|e1 x e2|), V = [e1 e2 e4] at rest and V~ in the
 *    frame, S = V~ V^-1 (SPEC §11.1; Sumner & Popović eq. 3-4).
 *  - Carried through the pair's sketch map (SPEC §2.5): the mapped rest is the source rest turned by
 *    R (paper map) or by F_t F_s^T R per vertex (rmf), so the target sees R S R^T. A key scale
 *    s != 1 (SPEC §2.6) scales the motion: the rotation's angle and the stretch's deviation from I
 *    are multiplied by s (exact, S itself, when s = 1).
 *  - Correspondence (bind): each target triangle takes, per pair covering it, the mapped source ROI
 *    triangle nearest to its centroid whose normal is compatible (n_t . n_s >= NORMAL_COS); where the
 *    pair's target only resembles its mapped source, among the triangles of the pair's own source
 *    cell (regions "split") that are not slivers (shape quality >= SHAPE_QUALITY_MIN), and a triangle
 *    whose centroid lies d off that surface averages the candidates within 3 d of its closest point
 *    (a correspondence patch, patch_of), so that neighbouring triangles far off the surface do not
 *    take unrelated guesses. Normals are compared times the pair's facing (build_carried).
 *  - Blend across pairs with the cover's omega (mean over the triangle's corners): polar-decompose
 *    each M = Q P, average the rotations (polar factor of sum omega Q) and the stretches separately,
 *    so that blending two rotations does not shrink the triangle (SPEC §11.1).
 *  - Integrate: min_x sum_j a_j |grad_j x - T_j|^2 + sum_v w_v |x_v - y_v|^2, grad_j the in-plane
 *    gradient of the piecewise-linear coordinate functions on the rest triangle j (area a_j): the 4th
 *    vertex eliminated, this is the cotangent-Laplacian form (G^T M G + D) x = G^T M t + D y of SPEC
 *    §11.1, its matrix a function of the rest only: factored once, three back-substitutions a frame.
 *  - Data term, no MVC rows: y_v is the vertex carried along with its closest points on the pairs'
 *    mapped source surfaces, X_v + sum_e w_e kappa_e R_e (sum_i b_i dP_i) (the barycentric carry
 *    of the closest point, the offset X_v - q_e kept). Its weight is (lambda nu_v + floor) a_v / h^2:
 *    lambda = gradient_data where the vertex lies on the mapped surface of a pair whose target
 *    coincides with its mapped source (nu_v its nearness, so that a copy of the source is carried
 *    exactly), and the small floor = gradient_floor everywhere, which fixes the global placement of
 *    every component from the nearest surfaces. A vertex no pair covers gets an entry of every pair
 *    (the nearest surface wins), so the band that explicit radii cut out of a split is carried too.
 *
 * Every target triangle gets a bounded gradient (a source triangle's, or I where no pair covers
 * it), so nothing extrapolates.
 */
#include "sat_internal.h"

#include <math.h>
#include <string.h>

#define STAGE "gradient"
/* candidate mapped source triangles per target triangle (nearest by centroid) */
#define CANDIDATES 24
/* the lowest shape quality (shape_quality) of a source triangle a target triangle may take its
 * gradient from, where the target only resembles its mapped source: V^-1 of a sliver amplifies any
 * motion (on the cat a triangle of quality 0.03 reported a stretch of 52 and made the lion's hind-leg
 * spike), and the measured distortion fell as the bar rose to 0.5 (docs/quality.md) */
#define SHAPE_QUALITY_MIN 0.5
/* most source triangles in a correspondence patch (the nearest by centroid), and its radius in
 * distances d of the target triangle from the mapped surface (measured 0.5, 1, 2, 3: the mean
 * distortion fell on all four unlike cases up to 3; docs/quality.md) */
#define PATCH_MAX 16
#define PATCH_REACH 3.0
/* passes of the low-pass over the target's gradient field where its pairs only resemble their mapped
 * sources (smooth_gradients): each replaces a triangle's gradient by the area-weighted mean of its own
 * and its edge neighbours'. Measured 0 / 2 / 4 passes, mean distortion and edges over 3x (cat-lion,
 * horse-camel, two-source): 11.5 (4) / 11.2 (0) / 11.1 (0); 6.2 (9) / 6.0 (0) / 6.0 (0); 11.0 (5) /
 * 10.9 (0) / 10.8 (0) (docs/quality.md) */
#define SMOOTH_PASSES 2
/* weight of a pair whose mapped surface is far from a target triangle, against 1 for one through it */
#define NEAR_FLOOR 1e-3
/* MVC anchor: data weight (times a / h^2) toward the MVC position of a vertex that no pair covers
 * (its MVC position is the harmonic follow's, regions.c; the surface entries place it) */
#define UNCOVERED_DATA 1e-10
/* under fill "rest" (sat_gradient_input.uncovered_rest) such a vertex is to stay at rest: data weight
 * (times a / h^2) toward its rest position, stiff, so that the covered vertices beside it are solved
 * against it instead of being torn from it when the caller puts it back (the demo's cart shafts: the
 * cut edges 8.1x their rest without it, the longest edge 2.84x with it) */
#define REST_DATA 1e4
/* distances equal to this relative precision count as a tie (nearest_triangle) */
#define TIE_RELATIVE 1e-9
/* normal agreement of a closest point: 0 below this cosine, 1 above the next */
#define NORMAL_AGREE_LO 0.3
#define NORMAL_AGREE_HI 0.6
/* a pair's target coincides with its mapped source when the mean nearness exceeds COINCIDE_HI */
#define COINCIDE_LO 0.5
#define COINCIDE_HI 0.8

typedef struct pair_memo pair_memo;

struct sat_gradient {
  size_t n;                 /* target vertices */
  size_t tri_count;         /* target triangles */
  const int32_t *tris;      /* borrowed from the caller of create for the handle's lifetime */
  const double *X;          /* rest positions, borrowed likewise */
  double *grad;             /* 9 per target triangle: the hat-function gradients g1 g2 g3 (rows) */
  double *area;             /* per target triangle (0: degenerate, skipped) */
  double *data_surface;     /* per vertex: weight of the surface-carried position */
  double *data_mvc;         /* per vertex: weight of the placement position, the MVC one or (fit anchor)
                               the fitted one (NULL: the surface anchor) */
  sat_gradient_anchor anchor;
  /* the fit anchor (build_fit): per pair its clusters [fit_cptr[k], fit_cptr[k + 1]), the first the
   * whole region, each with members (source vertex, normalized weight), its rest centroid, covariance
   * and regularized inverse; per surface entry its clusters' weights; this frame's 3 x 4 fits */
  size_t *fit_cptr;         /* pair_count + 1 */
  size_t *fit_mptr;         /* clusters + 1 */
  int32_t *fit_mv;
  double *fit_mw;
  double *fit_rest;         /* 3 per cluster */
  double *fit_cov;          /* 9 per cluster */
  double *fit_inv;          /* 9 per cluster: (C + mu I)^-1 */
  double *fit_mu;           /* per cluster: the ridge mu (0: a plain least-squares fit) */
  double *fit_t;            /* 12 per cluster: this frame's A (9) and t (3) */
  size_t *fit_eptr;         /* surface entries + 1 */
  int32_t *fit_ec;          /* global cluster index */
  double *fit_eb;           /* normalized weight */
  double *fit_wp;           /* per surface entry: its share of the vertex's placement (sums to 1) */
  double *fit_y;            /* 3 n: this frame's fitted positions */
  double *fit_rel;          /* n: the fitted position's reliability (bind only) */
  double *fit_ye;           /* 3 per surface entry: this frame's fitted position by the entry's pair */
  double *fit_aw;           /* per surface entry: a_v times its placement share where v is covered, else 0 */
  double *fit_linv;         /* K x K: the inverse of the alignment's normal matrix */
  double *fit_shift;        /* 6 K: this frame's alignment shifts t, then its right-hand side b */
  double *fit_co;           /* K: the pair's coincidence (build_surface): a copy is placed by its surface carry */
  uint8_t *fit_anchor;      /* K: the pair is its overlap group's anchor (its shift is 0) */
  uint8_t *rest_pin;        /* per vertex (NULL: none): fill "rest", data_surface pulls it to its rest */
  size_t pair_count;
  sat_gradient_pair *pairs; /* copies of the descriptions (pointers borrowed) */
  /* per pair: the source ROI triangles used, their rest inverse V^-1 and rotation, this frame's M */
  size_t *used_ptr;         /* pair_count + 1: ranges into the arrays below */
  int32_t *used_tri;        /* index into the pair's ROI triangles */
  double *used_vinv;        /* 9 per used triangle */
  double *used_rot;         /* 9 per used triangle */
  double *used_m;           /* 9 per used triangle: this frame's carried gradient */
  /* the polar factors of used_m, computed once per frame per used triangle instead of once per
   * blended entry (made at the first frame, see frame_cache): 18 per used triangle, Q then Q^T M */
  double *used_qp;
  uint8_t *used_need;       /* per used triangle: a blend of several entries reads its used_qp */
  /* surface entries: per target vertex, per pair covering it, its closest point on the mapped source
   * surface: source corners, barycentrics, weight, motion factor s0 s, rotation, the point q */
  size_t *sent_ptr;         /* n + 1 */
  int32_t *sent_pair;
  int32_t *sent_src;        /* 3 per entry */
  double *sent_b;           /* 3 per entry */
  double *sent_w;           /* normalized over the vertex's entries */
  double *sent_kappa;       /* displacement factor of the data term: (L_t / L_s) s, as in (5.1) */
  double *sent_gscale;      /* displacement factor of a carried triangle: s0 s, the scale of the mapped rest */
  double *sent_rot;         /* 9 per entry */
  double *sent_q;           /* 3 per entry */
  double *sent_u;           /* 3 per entry: this frame's R (sum b_i dP_i), unscaled */
  double *sent_c;           /* 3 per entry: the offset R^T (X - q) in the source triangle's rest frame */
  double *sent_o;           /* 3 per entry: this frame's offset, R F~ c (F~ the triangle's frame now) */
  /* carried triangles: a target triangle whose corners all lie on a pair's mapped surface takes the
   * gradient of its corners' carried positions */
  size_t carried_count;
  int32_t *car_sent;        /* 3 per carried triangle: the corners' surface entries */
  double *car_qinv;         /* 9 per carried triangle: [q2 - q1, q3 - q1, n_q]^-1 */
  /* per target triangle: entries (reference, omega, motion); reference >= 0: a used source
   * triangle, < 0: carried triangle -(reference + 1) */
  size_t *ent_ptr;          /* tri_count + 1 */
  int32_t *ent_ref;
  double *ent_w;
  double *ent_motion;
  size_t *epat_ptr;         /* E + 1 (NULL: no patches): an entry's correspondence patch, whose members'
                               gradients it averages (linearly: they are neighbours of one pair) */
  int32_t *epat_ref;        /* used triangle */
  double *epat_w;           /* normalized weight */
  double *target_grad;      /* 9 per target triangle: this frame's blended T_j */
  /* the low-pass of the gradient field (smooth_gradients): the triangles it applies to, each with
   * itself and its edge neighbours among them and their normalized area weights */
  size_t smooth_count;
  int32_t *smo_tri;         /* smooth_count */
  size_t *smo_ptr;          /* smooth_count + 1 */
  int32_t *smo_nb;          /* target triangles */
  double *smo_w;
  double *smo_tmp;          /* 9 per target triangle (read and written at the smoothed ones only): a
                               pass's result, the next pass reading it back into target_grad */
  const double *smo_from;   /* this pass: read from, write to (target_grad or smo_tmp) */
  double *smo_to;
  double *rhs;              /* 3 n */
  double *x;                /* 3 n */
  sat_factor *factor;
  size_t matrix_nonzeros;
  size_t incompatible;      /* correspondences that fell back to the nearest triangle of any normal */
  size_t uncovered;         /* target triangles no pair covers (given the nearest pair's gradient) */
  const double *const *frame;
  int threads;
  /* rebind (see "Rebind" below): per pair its search answers; per surface entry its pass-1 triangle,
   * its distance and nearness after pass 2 of build_surface */
  pair_memo *memo;
  int32_t *memo_f1;
  double *memo_dist;
  double *memo_w2;
  size_t reused;            /* pairs whose answers came from the previous handle */
  sat_digest matrix_key;    /* the normal matrix's triplets and the solver */
  int factor_borrowed;      /* factor is the previous handle's until sat_gradient_adopt */
};

/* ------------------------------------------------------------------------------------------------ */

/* V = [e1 e2 e4] (columns) of a triangle; returns 0 when its area is 0. */
static int edge_frame(const double *a, const double *b, const double *c, double r_v[9]) {
  double e1[3], e2[3], nn[3];
  sat_v3_sub(e1, b, a);
  sat_v3_sub(e2, c, a);
  sat_v3_cross(nn, e1, e2);
  const double len = sat_v3_length(nn);
  if (!(len > 0.0)) return 0;
  const double inv = 1.0 / sqrt(len);
  for (int i = 0; i < 3; i++) {
    r_v[3 * i + 0] = e1[i];
    r_v[3 * i + 1] = e2[i];
    r_v[3 * i + 2] = nn[i] * inv;
  }
  return 1;
}

/* Squared distance from p to triangle (a, b, c) and the barycentric coordinates of the closest
 * point (closest-point regions as in Ericson, Real-Time Collision Detection, 2005, §5.1.5). */
static double closest_on_triangle(const double p[3], const double a[3], const double b[3], const double c[3],
                                  double r_b[3]) {
  double ab[3], ac[3], ap[3], bp[3], cp[3];
  sat_v3_sub(ab, b, a);
  sat_v3_sub(ac, c, a);
  sat_v3_sub(ap, p, a);
  double u = 0.0, v = 0.0, w = 0.0; /* weights of a, b, c */
  const double d1 = sat_v3_dot(ab, ap), d2 = sat_v3_dot(ac, ap);
  sat_v3_sub(bp, p, b);
  const double d3 = sat_v3_dot(ab, bp), d4 = sat_v3_dot(ac, bp);
  sat_v3_sub(cp, p, c);
  const double d5 = sat_v3_dot(ab, cp), d6 = sat_v3_dot(ac, cp);
  const double vc = d1 * d4 - d3 * d2, vb = d5 * d2 - d1 * d6, va = d3 * d6 - d5 * d4;
  if (d1 <= 0.0 && d2 <= 0.0) {
    u = 1.0;
  } else if (d3 >= 0.0 && d4 <= d3) {
    v = 1.0;
  } else if (d6 >= 0.0 && d5 <= d6) {
    w = 1.0;
  } else if (vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0) {
    v = d1 / (d1 - d3);
    u = 1.0 - v;
  } else if (vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0) {
    w = d2 / (d2 - d6);
    u = 1.0 - w;
  } else if (va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0) {
    w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
    v = 1.0 - w;
  } else {
    const double den = va + vb + vc;
    if (den > 0.0) {
      v = vb / den;
      w = vc / den;
      u = 1.0 - v - w;
    } else {
      u = 1.0; /* a degenerate triangle: its first corner */
    }
  }
  r_b[0] = u;
  r_b[1] = v;
  r_b[2] = w;
  double d[3];
  for (int i = 0; i < 3; i++) d[i] = p[i] - (u * a[i] + v * b[i] + w * c[i]);
  return sat_v3_dot(d, d);
}

/* Orthonormal frame of a triangle, F = [t b n] (columns): t along the first edge, n the normal,
 * b = n x t; returns 0 (and F = I) when the triangle has no area. */
static int local_frame(const double *a, const double *b, const double *c, double r_f[9]) {
  double t[3], e2[3], n[3], bb[3];
  sat_v3_sub(t, b, a);
  sat_v3_sub(e2, c, a);
  sat_v3_cross(n, t, e2);
  const double lt = sat_v3_length(t), ln = sat_v3_length(n);
  if (!(lt > 0.0) || !(ln > 0.0)) {
    for (int i = 0; i < 9; i++) r_f[i] = (i % 4) == 0 ? 1.0 : 0.0;
    return 0;
  }
  for (int i = 0; i < 3; i++) {
    t[i] /= lt;
    n[i] /= ln;
  }
  sat_v3_cross(bb, n, t);
  for (int i = 0; i < 3; i++) {
    r_f[3 * i] = t[i];
    r_f[3 * i + 1] = bb[i];
    r_f[3 * i + 2] = n[i];
  }
  return 1;
}

static void unit_normal(const double *a, const double *b, const double *c, double r_n[3]) {
  double e1[3], e2[3];
  sat_v3_sub(e1, b, a);
  sat_v3_sub(e2, c, a);
  sat_v3_cross(r_n, e1, e2);
  const double len = sat_v3_length(r_n);
  if (len > 0.0)
    for (int i = 0; i < 3; i++) r_n[i] /= len;
}

/* R = exp(s log Q) for a rotation Q (axis-angle with the angle scaled). */
static void rotation_power(const double q[9], double s, double r[9]) {
  const double c = fmax(-1.0, fmin(1.0, 0.5 * (q[0] + q[4] + q[8] - 1.0)));
  const double angle = acos(c);
  double axis[3] = {q[7] - q[5], q[2] - q[6], q[3] - q[1]};
  double len = sat_v3_length(axis);
  if (!(angle > 1e-12) || !(len > 1e-12)) {
    if (angle > 3.0) {
      /* near pi: the axis is the column of Q + I of largest norm */
      double best = -1.0;
      for (int j = 0; j < 3; j++) {
        double col[3] = {q[j] + (j == 0), q[3 + j] + (j == 1), q[6 + j] + (j == 2)};
        const double l = sat_v3_length(col);
        if (l > best) {
          best = l;
          for (int i = 0; i < 3; i++) axis[i] = col[i];
        }
      }
      len = best;
    } else {
      for (int i = 0; i < 9; i++) r[i] = (i % 4) == 0 ? 1.0 : 0.0;
      return;
    }
  }
  for (int i = 0; i < 3; i++) axis[i] /= len;
  const double a = s * angle, ca = cos(a), sa = sin(a), t = 1.0 - ca;
  const double x = axis[0], y = axis[1], z = axis[2];
  r[0] = ca + x * x * t;     r[1] = x * y * t - z * sa; r[2] = x * z * t + y * sa;
  r[3] = y * x * t + z * sa; r[4] = ca + y * y * t;     r[5] = y * z * t - x * sa;
  r[6] = z * x * t - y * sa; r[7] = z * y * t + x * sa; r[8] = ca + z * z * t;
}

/* m <- Q^s (I + s (P - I)) with m = Q P its polar decomposition (a key scale s on the motion). */
static void scale_motion(double m[9], double s) {
  double q[9], qt[9], p[9], qs[9];
  sat_polar_fast(m, 0, q);
  sat_m3_transpose(q, qt);
  sat_m3_mul(qt, m, p);
  if (sat_m3_det(q) < 0.0) {
    /* a reflected triangle has no fractional power; scale the matrix linearly about I instead */
    for (int i = 0; i < 9; i++) m[i] = ((i % 4) == 0 ? 1.0 : 0.0) + s * (m[i] - ((i % 4) == 0 ? 1.0 : 0.0));
    return;
  }
  rotation_power(q, s, qs);
  for (int i = 0; i < 9; i++) p[i] = ((i % 4) == 0 ? 1.0 : 0.0) + s * (p[i] - ((i % 4) == 0 ? 1.0 : 0.0));
  sat_m3_mul(qs, p, m);
}

/* One pair's triangle searches (see "Rebind" below): the target triangles it searched, ascending,
 * each with its question (MODE_*) and answer (nearest mapped ROI triangle, distance, whether its
 * normal was compatible, the correspondence patch in ROI triangles), and its key and facings. */
struct pair_memo {
  sat_digest key;
  double surface_facing;    /* build_surface's facing of the pair, under which its entries were refined */
  double facing;            /* build_carried's facing, under which its triangles were searched */
  size_t count;
  int32_t *tri;
  uint8_t *mode;
  int32_t *corr;
  double *cdist;
  uint8_t *compat;
  size_t *pat_ptr;          /* count + 1 */
  int32_t *pat_tri;
  double *pat_w;
};

static void memo_free(pair_memo *memo, size_t count) {
  if (!memo) return;
  for (size_t k = 0; k < count; k++) {
    void *arrays[] = {memo[k].tri, memo[k].mode, memo[k].corr, memo[k].cdist, memo[k].compat, memo[k].pat_ptr,
                      memo[k].pat_tri, memo[k].pat_w};
    for (size_t i = 0; i < sizeof arrays / sizeof arrays[0]; i++) sat_free(arrays[i]);
  }
  sat_free(memo);
}

void sat_gradient_free(sat_gradient *g) {
  if (!g) return;
  void *arrays[] = {g->grad, g->area, g->data_surface, g->data_mvc, g->rest_pin, g->pairs, g->used_ptr, g->used_tri,
                    g->used_vinv, g->used_rot, g->used_m, g->used_qp, g->used_need, g->sent_ptr, g->sent_pair,
                    g->sent_src, g->sent_b, g->sent_w, g->sent_kappa, g->sent_gscale, g->sent_rot, g->sent_q, g->sent_u, g->sent_c, g->sent_o,
                    g->car_sent, g->car_qinv,
                    g->ent_ptr, g->ent_ref, g->ent_w, g->ent_motion, g->epat_ptr, g->epat_ref, g->epat_w,
                    g->target_grad, g->smo_tri, g->smo_ptr, g->smo_nb, g->smo_w, g->smo_tmp, g->rhs, g->x,
                    g->memo_f1, g->memo_dist, g->memo_w2,
                    g->fit_cptr, g->fit_mptr, g->fit_mv, g->fit_mw, g->fit_rest,
                    g->fit_cov, g->fit_inv, g->fit_mu, g->fit_t, g->fit_eptr, g->fit_ec, g->fit_eb, g->fit_wp, g->fit_y, g->fit_rel,
                    g->fit_ye, g->fit_aw, g->fit_linv, g->fit_shift, g->fit_anchor, g->fit_co};
  for (size_t i = 0; i < sizeof arrays / sizeof arrays[0]; i++) sat_free(arrays[i]);
  if (!g->factor_borrowed) sat_factor_free(g->factor);
  memo_free(g->memo, g->pair_count);
  sat_free(g);
}

/* Bind-time search structures of one pair: a kd-tree over its mapped ROI triangles' centroids. */
typedef struct pair_search {
  sat_kdtree *tree;
  double *normal;           /* 3 per ROI triangle: unit normal of the mapped triangle */
  sat_kdtree *own;          /* over the correspondence candidates: the ROI triangles of the pair's own
                               source cell of shape quality >= SHAPE_QUALITY_MIN (NULL: all of them) */
  int32_t *own_tri;         /* own tree's point -> ROI triangle */
  double facing;            /* +1, or -1 when the ROI's winding is the opposite of the target's */
  double *area;             /* per ROI triangle: area of the mapped triangle */
} pair_search;


/* 4 sqrt(3) a / (l1^2 + l2^2 + l3^2): 1 for an equilateral triangle, 0 for a degenerate one. */
static double shape_quality(const double *P, const int32_t *tr) {
  const double *a = P + 3 * (size_t)tr[0], *b = P + 3 * (size_t)tr[1], *c = P + 3 * (size_t)tr[2];
  double e1[3], e2[3], e3[3], nn[3];
  sat_v3_sub(e1, b, a);
  sat_v3_sub(e2, c, a);
  sat_v3_sub(e3, c, b);
  sat_v3_cross(nn, e1, e2);
  const double s = sat_v3_dot(e1, e1) + sat_v3_dot(e2, e2) + sat_v3_dot(e3, e3);
  return s > 0.0 ? 2.0 * sqrt(3.0) * sat_v3_length(nn) / s : 0.0;
}

static void search_free(pair_search *ps) {
  sat_kdtree_free(ps->tree);
  sat_kdtree_free(ps->own);
  sat_free(ps->normal);
  sat_free(ps->own_tri);
  sat_free(ps->area);
}

static sat_status search_build(const sat_gradient_pair *p, pair_search *ps, sat_error *err) {
  const size_t T = p->triangle_count;
  double *cent = sat_malloc(3 * (T ? T : 1) * sizeof(double));
  ps->normal = sat_malloc(3 * (T ? T : 1) * sizeof(double));
  ps->area = sat_malloc((T ? T : 1) * sizeof(double));
  if (!cent || !ps->normal || !ps->area) {
    sat_free(cent);
    return sat_fail_oom(err, STAGE);
  }
  for (size_t f = 0; f < T; f++) {
    const int32_t *tr = p->triangles + 3 * f;
    const double *a = p->mapped + 3 * (size_t)tr[0], *b = p->mapped + 3 * (size_t)tr[1], *c = p->mapped + 3 * (size_t)tr[2];
    for (int i = 0; i < 3; i++) cent[3 * f + i] = (a[i] + b[i] + c[i]) / 3.0;
    unit_normal(a, b, c, ps->normal + 3 * f);
    double e1[3], e2[3], nn[3];
    sat_v3_sub(e1, b, a);
    sat_v3_sub(e2, c, a);
    sat_v3_cross(nn, e1, e2);
    ps->area[f] = 0.5 * sat_v3_length(nn);
  }
  sat_status st = sat_kdtree_create(cent, T, &ps->tree, err);
  /* the correspondence candidates: the triangles of the pair's own source cell (two corners or three
   * nearest to its stroke; a leg's grown ROI also holds belly triangles, which a leg triangle of an
   * unlike target must not take) that are not slivers */
  size_t own = 0;
  if (st == SAT_OK) {
    ps->own_tri = sat_malloc((T ? T : 1) * sizeof(int32_t));
    if (!ps->own_tri) st = sat_fail_oom(err, STAGE);
    for (size_t f = 0; f < T && st == SAT_OK; f++) {
      const int32_t *tr = p->triangles + 3 * f;
      const int mine = !p->source_label || (p->source_label[tr[0]] == p->slot) + (p->source_label[tr[1]] == p->slot) +
                       (p->source_label[tr[2]] == p->slot) >= 2;
      if (!mine || shape_quality(p->source_rest, tr) < SHAPE_QUALITY_MIN) continue;
      memmove(cent + 3 * own, cent + 3 * f, 3 * sizeof(double));
      ps->own_tri[own++] = (int32_t)f;
    }
  }
  if (st == SAT_OK && own > 0 && own < T) st = sat_kdtree_create(cent, own, &ps->own, err);
  sat_free(cent);
  return st;
}

/* The mapped ROI triangle nearest to q among the candidates; only triangles whose normal makes a
 * cosine >= min_cos with nt count, unless none does (*r_compatible = 0 then; min_cos < -1: no
 * filter). Ties (a closest point on an edge or corner shared by several triangles, the common case
 * off the surface) go to the triangle whose normal is closest to nt, so that the choice does not
 * depend on rounding, and a similar copy of the input chooses alike. r_b (may be NULL): barycentrics
 * of the closest point. own: among the correspondence candidates only (pair_search.own), when there
 * are any. Returns the triangle and *r_dist its distance. */
static int32_t nearest_triangle(const sat_gradient_pair *p, const pair_search *ps, int own, const double q[3],
                                const double nt[3], double min_cos, double *r_dist, double *r_b, int *r_compatible) {
  int32_t idx[CANDIDATES];
  double d2[CANDIDATES], dd[CANDIDATES], bc[3 * CANDIDATES];
  const int in_own = own && ps->own;
  const size_t got = sat_kdtree_knn(in_own ? ps->own : ps->tree, q, CANDIDATES, idx, d2);
  if (in_own)
    for (size_t e = 0; e < got; e++) idx[e] = ps->own_tri[idx[e]];
  double best = INFINITY, best_any = INFINITY;
  for (size_t e = 0; e < got; e++) {
    const int32_t *sr = p->triangles + 3 * (size_t)idx[e];
    dd[e] = closest_on_triangle(q, p->mapped + 3 * (size_t)sr[0], p->mapped + 3 * (size_t)sr[1],
                                p->mapped + 3 * (size_t)sr[2], bc + 3 * e);
    if (dd[e] < best_any) best_any = dd[e];
    if ((min_cos < -1.0 || sat_v3_dot(nt, ps->normal + 3 * (size_t)idx[e]) >= min_cos) && dd[e] < best) best = dd[e];
  }
  const int compatible = best < INFINITY;
  if (!compatible) best = best_any;
  /* among the (near-)ties, the best-aligned normal */
  const double tie = best * (1.0 + TIE_RELATIVE) + TIE_RELATIVE * TIE_RELATIVE * d2[got ? got - 1 : 0];
  int32_t pick = -1;
  size_t at = 0;
  double align = -INFINITY;
  for (size_t e = 0; e < got; e++) {
    if (!(dd[e] <= tie)) continue;
    const double c = sat_v3_dot(nt, ps->normal + 3 * (size_t)idx[e]);
    if (compatible && min_cos >= -1.0 && c < min_cos) continue;
    if (c > align || (c == align && idx[e] < pick)) {
      align = c;
      pick = idx[e];
      at = e;
    }
  }
  if (r_compatible) *r_compatible = compatible;
  *r_dist = sqrt(dd[at]);
  if (r_b) memcpy(r_b, bc + 3 * at, 3 * sizeof(double));
  return pick;
}

/* The rotation that carries pair k's source triangle f: the pair's R, or (rmf) the nearest rotation
 * to the mean of its corners' frames. */
static void triangle_rotation(const sat_gradient_pair *p, const int32_t *sr, double r_rot[9]) {
  if (p->rot_vertex) {
    double sum[9] = {0};
    for (int c = 0; c < 3; c++)
      for (int i = 0; i < 9; i++) sum[i] += p->rot_vertex[9 * (size_t)sr[c] + i];
    sat_polar_fast(sum, 1, r_rot);
  } else if (p->rotation) {
    memcpy(r_rot, p->rotation, 9 * sizeof(double));
  } else {
    for (int i = 0; i < 9; i++) r_rot[i] = (i % 4) == 0 ? 1.0 : 0.0;
  }
}

static double omega_of(const sat_gradient_input *in, size_t k, size_t n, size_t v) { return in->pair_weight[k * n + v]; }
static double motion_of(const sat_gradient_input *in, size_t k, size_t n, size_t v) {
  return in->pair_motion ? in->pair_motion[k * n + v] : 1.0;
}

/* ((d_min + eps h) / (d + eps h))^4: 1 for the nearest of several surfaces, small for one much farther
 * than it when the nearest passes (almost) through the point, gentle among surfaces all far away. */
#define RELATIVE_EPS 0.05
static double relative_nearness(double d, double dmin, double h) {
  const double r = (dmin + RELATIVE_EPS * h) / (d + RELATIVE_EPS * h);
  return r * r * r * r;
}

static int any_pair_covers(const sat_gradient_input *in, size_t n, const int32_t *tr) {
  for (size_t k = 0; k < in->pair_count; k++)
    for (int i = 0; i < 3; i++)
      if (omega_of(in, k, n, (size_t)tr[i]) > 0.0) return 1;
  return 0;
}

static int covered_by_any(const sat_gradient_input *in, size_t n, size_t v) {
  for (size_t k = 0; k < in->pair_count; k++)
    if (omega_of(in, k, n, v) > 0.0) return 1;
  return 0;
}

/* The nearest compatible mapped triangle of every target triangle's centroid, for every pair. */
typedef struct triangle_job {
  const sat_gradient_input *in;
  const pair_search *search;
  const int32_t *tris;
  const double *X;
  size_t F;
  int32_t *corr;
  double *cdist;
  uint8_t *compat;
  const double *coincide;
  const int32_t *taken;    /* K F: answered by the previous bind (memo_take_triangles), or NULL */
} triangle_job;

static void triangle_range(void *user, size_t begin, size_t end, int thread) {
  (void)thread;
  const triangle_job *jb = user;
  for (size_t j = begin; j < end; j++) {
    const int32_t *tr = jb->tris + 3 * j;
    const double *a = jb->X + 3 * (size_t)tr[0], *b = jb->X + 3 * (size_t)tr[1], *c = jb->X + 3 * (size_t)tr[2];
    double q[3], nt[3];
    for (int i = 0; i < 3; i++) q[i] = (a[i] + b[i] + c[i]) / 3.0;
    unit_normal(a, b, c, nt);
    const size_t K = jb->in->pair_count, n = jb->in->rest->vertex_count;
    int any = 0;
    for (size_t k = 0; k < K && !any; k++)
      for (int i = 0; i < 3; i++)
        if (omega_of(jb->in, k, n, (size_t)tr[i]) > 0.0) any = 1;
    for (size_t k = 0; k < K; k++) {
      int compatible = 1;
      const size_t at = k * jb->F + j;
      /* a pair that does not cover the triangle is searched only when no pair does (the fallback) */
      if (any && !(omega_of(jb->in, k, n, (size_t)tr[0]) > 0.0 || omega_of(jb->in, k, n, (size_t)tr[1]) > 0.0 ||
                   omega_of(jb->in, k, n, (size_t)tr[2]) > 0.0)) {
        jb->corr[at] = 0;
        jb->cdist[at] = INFINITY;
        jb->compat[at] = 1;
        continue;
      }
      if (jb->taken && jb->taken[at] >= 0) continue;
      /* a pair whose target lies on its mapped source (a copy) has the answer in its nearest triangle,
       * whatever its shape or cell; so has the fallback of a triangle no pair covers */
      const int own = any && !(jb->coincide[2 * k] >= 0.5);
      const double s = jb->search[k].facing, ntk[3] = {s * nt[0], s * nt[1], s * nt[2]};
      jb->corr[at] = nearest_triangle(&jb->in->pairs[k], &jb->search[k], own, q, ntk, jb->in->normal_cos,
                                      &jb->cdist[at], NULL, &compatible);
      jb->compat[at] = (uint8_t)compatible;
    }
  }
}

/* What the steps of sat_gradient_create share: the input, the handle being built and the scratch
 * buffers of the bind, all freed by build_free (the handle itself by the caller on failure). */
typedef struct build {
  const sat_gradient_input *in;
  sat_gradient *g;
  size_t n, F, K;
  const double *X;
  double h, h2;
  int32_t *corr;        /* K F: per pair and target triangle, its correspondence (encoded, see below) */
  double *cdist;        /* K F: distance to that nearest mapped triangle */
  uint8_t *compat;      /* K F: whether its normal was compatible */
  int32_t *vent;        /* K n: a (vertex, pair)'s surface entry, -1 for none */
  int32_t *car_of;      /* K F: a (pair, triangle)'s carried index, -1 for none */
  int32_t *map;         /* ROI triangle -> used index, for one pair at a time */
  size_t *pat_ptr;      /* K F + 1: a (pair, triangle)'s correspondence patch, ranges into the two below */
  int32_t *pat_tri;     /* ROI triangle (global used index after build_used) */
  double *pat_w;        /* normalized weights */
  double *vertex_area;  /* n */
  double *sw;           /* n: the surface weight s_v */
  double *vnormal;      /* 3 n: area-weighted unit vertex normals */
  double *coincide;     /* 2 K */
  double *sdist;        /* per surface entry: the distance to its closest point */
  int32_t *sent_f;      /* per surface entry: its mapped triangle (index into the pair's triangles) */
  pair_search *search;  /* K */
  int32_t *ti, *tj;     /* triplets of the normal matrix */
  double *tx;
  sat_csc N;
  /* rebind (see "Rebind" below) */
  sat_digest rest_key;  /* the target's rest and the searches' constants */
  const sat_gradient *prev;
  int32_t *prev_pair;   /* K: the previous handle's pair of the same key, -1 for none */
  uint8_t *mode;        /* K F: the question of each (pair, triangle) search, MODE_* */
  int32_t *taken;       /* K F: the row of the previous pair's memo that answers it, -1 for none */
  int32_t *sent_prev;   /* per surface entry: the previous handle's entry it was taken from, -1 */
} build;

static void build_free(build *b) {
  if (b->search)
    for (size_t k = 0; k < b->K; k++) search_free(&b->search[k]);
  sat_free(b->search);
  sat_csc_free(&b->N);
  void *arrays[] = {b->corr, b->cdist, b->vent, b->car_of, b->vertex_area, b->sw, b->ti,
                    b->tj,   b->tx,    b->map,  b->vnormal, b->coincide,   b->compat, b->pat_ptr, b->pat_tri, b->pat_w,
                    b->sdist, b->sent_f, b->prev_pair, b->mode, b->taken, b->sent_prev};
  for (size_t i = 0; i < sizeof arrays / sizeof arrays[0]; i++) sat_free(arrays[i]);
}

/* The handle's fixed-size arrays and the bind's scratch; returns 0, or -1 when out of memory. */
static int build_alloc(build *b) {
  sat_gradient *g = b->g;
  const sat_gradient_input *in = b->in;
  const sat_mesh *m = in->rest;
  const size_t n = b->n, F = b->F, K = b->K;
  g->n = n;
  g->tri_count = F;
  g->tris = m->triangles;
  g->X = m->positions;
  g->pair_count = K;
  g->threads = in->threads > 0 ? in->threads : 1;
  g->grad = sat_malloc(9 * F * sizeof(double));
  g->area = sat_malloc(F * sizeof(double));
  g->data_surface = sat_calloc(n, sizeof(double));
  g->anchor = in->row_reliability ? SAT_ANCHOR_MVC : in->anchor == SAT_ANCHOR_FIT ? SAT_ANCHOR_FIT : SAT_ANCHOR_SURFACE;
  if (g->anchor != SAT_ANCHOR_SURFACE) g->data_mvc = sat_calloc(n, sizeof(double));
  g->pairs = sat_malloc((K ? K : 1) * sizeof(sat_gradient_pair));
  g->used_ptr = sat_calloc(K + 1, sizeof(size_t));
  g->sent_ptr = sat_calloc(n + 1, sizeof(size_t));
  g->ent_ptr = sat_calloc(F + 1, sizeof(size_t));
  g->target_grad = sat_malloc(9 * F * sizeof(double));
  g->rhs = sat_malloc(3 * n * sizeof(double));
  g->x = sat_malloc(3 * n * sizeof(double));
  b->corr = sat_malloc((K ? K : 1) * F * sizeof(int32_t));
  b->cdist = sat_malloc((K ? K : 1) * F * sizeof(double));
  b->vent = sat_malloc((K ? K : 1) * n * sizeof(int32_t));
  b->car_of = sat_malloc((K ? K : 1) * F * sizeof(int32_t));
  b->vertex_area = sat_calloc(n, sizeof(double));
  b->sw = sat_calloc(n, sizeof(double));
  b->search = sat_calloc(K ? K : 1, sizeof(pair_search));
  b->vnormal = sat_calloc(3 * n, sizeof(double));
  b->compat = sat_malloc((K ? K : 1) * F);
  b->coincide = sat_calloc(2 * (K ? K : 1), sizeof(double));
  if (!g->grad || !g->area || !g->data_surface || (g->anchor != SAT_ANCHOR_SURFACE && !g->data_mvc) || !g->pairs || !g->used_ptr || !g->sent_ptr ||
      !g->ent_ptr || !g->target_grad || !g->rhs || !g->x || !b->corr || !b->cdist || !b->vent || !b->car_of ||
      !b->vertex_area || !b->sw || !b->search || !b->vnormal || !b->coincide || !b->compat)
    return -1;
  if (K) memcpy(g->pairs, in->pairs, K * sizeof(sat_gradient_pair));
  return 0;
}

/* Rest hat-function gradients and areas, vertex areas and normals, and each pair's search tree. */
static sat_status build_rest(build *b, sat_error *err) {
  sat_gradient *g = b->g;
  const sat_gradient_input *in = b->in;
  const sat_mesh *m = in->rest;
  const size_t n = b->n, F = b->F, K = b->K;
  const double *X = b->X;
  /* rest hat-function gradients and areas: g_i = n x (opposite edge) / (2 a) */
  double total_area = 0.0;
  for (size_t j = 0; j < F; j++) {
    const int32_t *tr = m->triangles + 3 * j;
    const double *p[3] = {X + 3 * (size_t)tr[0], X + 3 * (size_t)tr[1], X + 3 * (size_t)tr[2]};
    double e1[3], e2[3], nn[3];
    sat_v3_sub(e1, p[1], p[0]);
    sat_v3_sub(e2, p[2], p[0]);
    sat_v3_cross(nn, e1, e2);
    const double twice = sat_v3_length(nn);
    double *gj = g->grad + 9 * j;
    memset(gj, 0, 9 * sizeof(double));
    g->area[j] = 0.0;
    if (!(twice > 0.0) || !isfinite(twice)) continue;
    g->area[j] = 0.5 * twice;
    total_area += g->area[j];
    for (int i = 0; i < 3; i++) nn[i] /= twice;
    for (int c = 0; c < 3; c++) {
      double e[3], r[3];
      sat_v3_sub(e, p[(c + 2) % 3], p[(c + 1) % 3]);
      sat_v3_cross(r, nn, e);
      for (int i = 0; i < 3; i++) gj[3 * c + i] = r[i] / twice;
      b->vertex_area[tr[c]] += g->area[j] / 3.0;
      for (int i = 0; i < 3; i++) b->vnormal[3 * (size_t)tr[c] + i] += nn[i] * g->area[j];
    }
  }
  if (!(total_area > 0.0))
    return sat_fail(err, SAT_ERROR_GEOMETRY, STAGE, -1, "every one of the target's %zu triangles has zero area", F);
  for (size_t v = 0; v < n; v++) {
    const double l = sat_v3_length(b->vnormal + 3 * v);
    if (l > 0.0)
      for (int i = 0; i < 3; i++) b->vnormal[3 * v + i] /= l;
  }
  for (size_t k = 0; k < K; k++) {
    const sat_status st = search_build(&in->pairs[k], &b->search[k], err);
    if (st != SAT_OK) return st;
  }
  return SAT_OK;
}

/* Surface entry e of vertex v and pair k: the closest point on the pair's mapped surface among the
 * triangles whose normal makes a cosine >= min_cos with nt (any, when none does or min_cos < -1):
 * its triangle, barycentrics, point q, displacement factors, rotation and offset in the source
 * triangle's rest frame; its distance in b->sdist[e], its triangle in b->sent_f[e]. */
static void surface_entry(build *b, size_t v, size_t k, size_t e, double min_cos, const double nt[3], int uncovered) {
  sat_gradient *g = b->g;
  const sat_gradient_input *in = b->in;
  const size_t n = b->n;
  const double *X = b->X;
  const sat_gradient_pair *p = &in->pairs[k];
  double d, bc[3];
  const int32_t f = nearest_triangle(p, &b->search[k], 0, X + 3 * v, nt, min_cos, &d, bc, NULL);
  const int32_t *sr = p->triangles + 3 * (size_t)f;
  g->sent_pair[e] = (int32_t)k;
  memcpy(g->sent_src + 3 * e, sr, 3 * sizeof(int32_t));
  memcpy(g->sent_b + 3 * e, bc, sizeof bc);
  for (int i = 0; i < 3; i++)
    g->sent_q[3 * e + i] = bc[0] * p->mapped[3 * (size_t)sr[0] + i] + bc[1] * p->mapped[3 * (size_t)sr[1] + i] +
                           bc[2] * p->mapped[3 * (size_t)sr[2] + i];
  const double ms = uncovered ? 1.0 : motion_of(in, k, n, v); /* no key scale off the pair's region */
  g->sent_kappa[e] = p->length_ratio * ms;
  g->sent_gscale[e] = p->scale * ms;
  triangle_rotation(p, sr, g->sent_rot + 9 * e);
  /* the offset in the source triangle's rest frame: c = F^T R^T (X - q) */
  const double *R = g->sent_rot + 9 * e;
  double o[3], ro[3], fr[9];
  sat_v3_sub(o, X + 3 * v, g->sent_q + 3 * e);
  for (int i = 0; i < 3; i++) ro[i] = R[i] * o[0] + R[3 + i] * o[1] + R[6 + i] * o[2];
  local_frame(p->source_rest + 3 * (size_t)sr[0], p->source_rest + 3 * (size_t)sr[1], p->source_rest + 3 * (size_t)sr[2],
              fr);
  for (int i = 0; i < 3; i++) g->sent_c[3 * e + i] = fr[i] * ro[0] + fr[3 + i] * ro[1] + fr[6 + i] * ro[2];
  b->sdist[e] = d;
  b->sent_f[e] = f;
}

/* The best cosine between the mapped triangle f of pair k (its normal turned by the pair's facing)
 * and vertex v's normal or one of its triangles' normals. */
static double normal_agreement(const build *b, const size_t *fptr, const int32_t *fidx, size_t v, size_t k, int32_t f,
                               double facing) {
  const double *ns = b->search[k].normal + 3 * (size_t)f, *X = b->X;
  const int32_t *tris = b->in->rest->triangles;
  double c = facing * sat_v3_dot(b->vnormal + 3 * v, ns);
  for (size_t q = fptr[v]; q < fptr[v + 1]; q++) {
    const int32_t *tr = tris + 3 * (size_t)fidx[q];
    double nt[3];
    unit_normal(X + 3 * (size_t)tr[0], X + 3 * (size_t)tr[1], X + 3 * (size_t)tr[2], nt);
    c = fmax(c, facing * sat_v3_dot(nt, ns));
  }
  return c;
}

/* ------------------------------------------------------------------------------------------------
 * Rebind (sat_gradient_input.previous): each pair's search answers, kept for the next bind
 *
 * Most of this stage is searching: per (vertex, pair) the closest point on the pair's mapped surface
 * (build_surface), per (pair, target triangle) the nearest compatible mapped triangle and its
 * correspondence patch (build_carried). Each answer is a function of the target's rest, the pair's
 * mapped ROI triangles with their source rest, rotations and cell labels, and normal_cos, sigma and
 * h, all digested into the pair's key (pair_key), and of the question: for a surface entry the
 * pair's facing under which pass 2 refined it, for a triangle its search mode (MODE_*: whether the
 * pair covers it, own cell or any triangle) and the pair's facing. Which questions a bind asks
 * depends on every pair's cover and omega; the answers do not. So a handle keeps its pairs' answers
 * with their questions (pair_memo; memo_f1 / memo_dist / memo_w2 beside the surface entries), and a
 * bind given the previous handle takes an answer where key and question are the same: what it takes
 * is bit for bit what searching again gives (csrc/tests/test_rebind.c compares whole frames). The
 * rest of the stage (weights, entries, the matrix) is computed again from the answers.
 * Whoever makes these searches read something new must add it to pair_key.
 * --------------------------------------------------------------------------------------------- */

enum {
  MODE_NONE = 0,     /* not searched: another pair covers the triangle, this one does not */
  MODE_FALLBACK = 1, /* no pair covers the triangle: the nearest of any triangle, no patch */
  MODE_COINCIDE = 2, /* covered by a pair whose target coincides with its mapped source: any triangle */
  MODE_OWN = 3       /* covered: among the pair's own cell's candidates, with a patch */
};
enum { KEY_GRADIENT_REST = 16, KEY_GRADIENT_PAIR = 17, KEY_GRADIENT_MATRIX = 18 };

/* Everything the searches of pair k read of it: its mapped ROI triangles' corners with their source
 * rest, rotation and whether they lie in the pair's own cell. */
static void pair_key(const build *b, size_t k, sat_digest *r) {
  const sat_gradient_pair *p = &b->in->pairs[k];
  sat_digest_init(r, KEY_GRADIENT_PAIR);
  sat_digest_digest(r, &b->rest_key);
  sat_digest_size(r, p->triangle_count);
  sat_digest_bytes(r, p->triangles, 3 * p->triangle_count * sizeof(int32_t));
  sat_digest_size(r, (p->rot_vertex ? 1u : 0u) + (p->rotation ? 2u : 0u) + (p->source_label ? 4u : 0u));
  if (!p->rot_vertex && p->rotation) sat_digest_bytes(r, p->rotation, 9 * sizeof(double));
  for (size_t f = 0; f < p->triangle_count; f++)
    for (int c = 0; c < 3; c++) {
      const size_t v = (size_t)p->triangles[3 * f + c];
      sat_digest_bytes(r, p->mapped + 3 * v, 3 * sizeof(double));
      sat_digest_bytes(r, p->source_rest + 3 * v, 3 * sizeof(double));
      if (p->rot_vertex) sat_digest_bytes(r, p->rot_vertex + 9 * v, 9 * sizeof(double));
      if (p->source_label) sat_digest_size(r, p->source_label[v] == p->slot);
    }
}

/* The keys of this bind's pairs and, given a previous handle on the same target, which of its pairs
 * has each one's key. */
static sat_status memo_begin(build *b, sat_error *err) {
  sat_gradient *g = b->g;
  const sat_gradient_input *in = b->in;
  const size_t K = b->K;
  sat_digest_init(&b->rest_key, KEY_GRADIENT_REST);
  sat_digest_mesh(&b->rest_key, b->X, b->n, in->rest->triangles, b->F);
  sat_digest_double(&b->rest_key, b->h);
  sat_digest_double(&b->rest_key, in->sigma);
  sat_digest_double(&b->rest_key, in->normal_cos);
  g->memo = sat_calloc(K ? K : 1, sizeof *g->memo);
  b->prev_pair = sat_malloc((K ? K : 1) * sizeof *b->prev_pair);
  if (!g->memo || !b->prev_pair) return sat_fail_oom(err, STAGE);
  const sat_gradient *q = in->previous;
  b->prev = q && q->memo && q->memo_f1 && q->n == b->n && q->tri_count == b->F ? q : NULL;
  for (size_t k = 0; k < K; k++) {
    pair_key(b, k, &g->memo[k].key);
    b->prev_pair[k] = -1;
    for (size_t j = 0; b->prev && j < b->prev->pair_count && b->prev_pair[k] < 0; j++)
      if (sat_digest_equal(&b->prev->memo[j].key, &g->memo[k].key)) b->prev_pair[k] = (int32_t)j;
    if (b->prev_pair[k] >= 0) g->reused++;
  }
  return SAT_OK;
}

/* The surface entries' memo arrays (S entries), and which previous entry each one took; returns 0,
 * or -1 when out of memory. */
static int memo_surface_alloc(build *b, size_t S) {
  sat_gradient *g = b->g;
  g->memo_f1 = sat_malloc(S * sizeof(int32_t));
  g->memo_dist = sat_malloc(S * sizeof(double));
  g->memo_w2 = sat_malloc(S * sizeof(double));
  b->sent_prev = sat_malloc(S * sizeof(int32_t));
  if (!g->memo_f1 || !g->memo_dist || !g->memo_w2 || !b->sent_prev) return -1;
  for (size_t e = 0; e < S; e++) b->sent_prev[e] = -1;
  return 0;
}

/* Surface entry e of vertex v and pair k from the previous handle's entry of the pair with the same
 * key, when it has one: its final closest point (after pass 2 of build_surface) and, in b->sent_f,
 * its pass-1 triangle (for the facing); the displacement factors are this bind's. Returns 1 when
 * taken. */
static int memo_take_entry(build *b, size_t v, size_t k, size_t e, int off) {
  const sat_gradient *q = b->prev;
  if (!q || b->prev_pair[k] < 0) return 0;
  for (size_t f = q->sent_ptr[v]; f < q->sent_ptr[v + 1]; f++) {
    if (q->sent_pair[f] != b->prev_pair[k]) continue;
    sat_gradient *g = b->g;
    const sat_gradient_pair *p = &b->in->pairs[k];
    g->sent_pair[e] = (int32_t)k;
    memcpy(g->sent_src + 3 * e, q->sent_src + 3 * f, 3 * sizeof(int32_t));
    memcpy(g->sent_b + 3 * e, q->sent_b + 3 * f, 3 * sizeof(double));
    memcpy(g->sent_q + 3 * e, q->sent_q + 3 * f, 3 * sizeof(double));
    memcpy(g->sent_rot + 9 * e, q->sent_rot + 9 * f, 9 * sizeof(double));
    memcpy(g->sent_c + 3 * e, q->sent_c + 3 * f, 3 * sizeof(double));
    const double ms = off ? 1.0 : motion_of(b->in, k, b->n, v); /* as surface_entry has it */
    g->sent_kappa[e] = p->length_ratio * ms;
    g->sent_gscale[e] = p->scale * ms;
    b->sent_f[e] = q->memo_f1[f];
    b->sdist[e] = q->memo_dist[f];
    b->sent_prev[e] = (int32_t)f;
    return 1;
  }
  return 0;
}

/* After pass 1 and the facings: a pair whose facing differs from the previous one's refines its
 * entries again (pass 2 from their pass-1 closest points); every entry's pass-1 triangle is kept. */
static void memo_surface_facing(build *b, const double *facing) {
  sat_gradient *g = b->g;
  const size_t n = b->n, K = b->K;
  for (size_t k = 0; k < K; k++) {
    g->memo[k].surface_facing = facing[k];
    const int32_t j = b->prev ? b->prev_pair[k] : -1;
    if (j < 0 || b->prev->memo[j].surface_facing == facing[k]) continue;
    for (size_t v = 0; v < n; v++)
      for (size_t e = g->sent_ptr[v]; e < g->sent_ptr[v + 1]; e++)
        if ((size_t)g->sent_pair[e] == k && b->sent_prev[e] >= 0) {
          surface_entry(b, v, k, e, -2.0, b->vnormal + 3 * v, !(omega_of(b->in, k, n, v) > 0.0));
          b->sent_prev[e] = -1;
        }
  }
  memcpy(g->memo_f1, b->sent_f, g->sent_ptr[n] * sizeof(int32_t));
}

/* After pass 2: every entry's distance and nearness, for the next bind. */
static void memo_surface_record(build *b) {
  sat_gradient *g = b->g;
  memcpy(g->memo_dist, b->sdist, g->sent_ptr[b->n] * sizeof(double));
  memcpy(g->memo_w2, g->sent_w, g->sent_ptr[b->n] * sizeof(double));
}

/* Before the triangle searches: each (pair, triangle)'s question, as triangle_range and patch_of ask
 * it, and where the previous pair of the same key and facing answered the same question, its answer
 * (corr, cdist, compat; the patch is taken in patch_range). */
static sat_status memo_take_triangles(build *b, sat_error *err) {
  const sat_gradient_input *in = b->in;
  const size_t n = b->n, F = b->F, K = b->K;
  const int32_t *tris = in->rest->triangles;
  b->mode = sat_malloc((K ? K : 1) * F);
  if (b->prev) b->taken = sat_malloc((K ? K : 1) * F * sizeof(int32_t));
  if (!b->mode || (b->prev && !b->taken)) return sat_fail_oom(err, STAGE);
  for (size_t j = 0; j < F; j++) {
    const int any = any_pair_covers(in, n, tris + 3 * j);
    for (size_t k = 0; k < K; k++) {
      const int32_t *tr = tris + 3 * j;
      const int covers = omega_of(in, k, n, (size_t)tr[0]) > 0.0 || omega_of(in, k, n, (size_t)tr[1]) > 0.0 ||
                         omega_of(in, k, n, (size_t)tr[2]) > 0.0;
      b->mode[k * F + j] = !any ? MODE_FALLBACK : !covers ? MODE_NONE
                           : b->coincide[2 * k] >= 0.5 ? MODE_COINCIDE : MODE_OWN;
    }
  }
  if (!b->prev) return SAT_OK;
  for (size_t k = 0; k < K; k++) {
    int32_t *taken = b->taken + k * F;
    for (size_t j = 0; j < F; j++) taken[j] = -1;
    const int32_t pk = b->prev_pair[k];
    if (pk < 0 || b->prev->memo[pk].facing != b->search[k].facing) continue;
    const pair_memo *m = &b->prev->memo[pk];
    size_t i = 0;
    for (size_t j = 0; j < F; j++) {
      const size_t at = k * F + j;
      while (i < m->count && (size_t)m->tri[i] < j) i++;
      if (i == m->count) break;
      if ((size_t)m->tri[i] != j || b->mode[at] == MODE_NONE || m->mode[i] != b->mode[at]) continue;
      b->corr[at] = m->corr[i];
      b->cdist[at] = m->cdist[i];
      b->compat[at] = m->compat[i];
      taken[j] = (int32_t)i;
    }
  }
  return SAT_OK;
}

/* The patch of (pair k, triangle j) when the previous bind answered it: its members into r_tri / r_w,
 * their count returned; (size_t)-1 when it must be made. */
static size_t memo_patch(const build *b, size_t k, size_t j, int32_t *r_tri, double *r_w) {
  if (!b || !b->taken || b->taken[k * b->F + j] < 0) return (size_t)-1;
  const pair_memo *m = &b->prev->memo[b->prev_pair[k]];
  const size_t i = (size_t)b->taken[k * b->F + j], p0 = m->pat_ptr[i], c = m->pat_ptr[i + 1] - p0;
  memcpy(r_tri, m->pat_tri + p0, c * sizeof(int32_t));
  memcpy(r_w, m->pat_w + p0, c * sizeof(double));
  return c;
}

/* After the triangle searches and patches (before build_used renumbers them): each pair's questions
 * and answers, for the next bind. */
static sat_status memo_record_triangles(build *b, sat_error *err) {
  const size_t F = b->F, K = b->K;
  for (size_t k = 0; k < K; k++) {
    pair_memo *m = &b->g->memo[k];
    m->facing = b->search[k].facing;
    size_t count = 0, members = 0;
    for (size_t j = 0; j < F; j++)
      if (b->mode[k * F + j] != MODE_NONE) {
        count++;
        members += b->pat_ptr[k * F + j + 1] - b->pat_ptr[k * F + j];
      }
    m->tri = sat_malloc((count ? count : 1) * sizeof(int32_t));
    m->mode = sat_malloc(count ? count : 1);
    m->corr = sat_malloc((count ? count : 1) * sizeof(int32_t));
    m->cdist = sat_malloc((count ? count : 1) * sizeof(double));
    m->compat = sat_malloc(count ? count : 1);
    m->pat_ptr = sat_malloc((count + 1) * sizeof(size_t));
    m->pat_tri = sat_malloc((members ? members : 1) * sizeof(int32_t));
    m->pat_w = sat_malloc((members ? members : 1) * sizeof(double));
    if (!m->tri || !m->mode || !m->corr || !m->cdist || !m->compat || !m->pat_ptr || !m->pat_tri || !m->pat_w)
      return sat_fail_oom(err, STAGE);
    size_t i = 0, o = 0;
    m->pat_ptr[0] = 0;
    for (size_t j = 0; j < F; j++) {
      const size_t at = k * F + j;
      if (b->mode[at] == MODE_NONE) continue;
      m->tri[i] = (int32_t)j;
      m->mode[i] = b->mode[at];
      m->corr[i] = b->corr[at];
      m->cdist[i] = b->cdist[at];
      m->compat[i] = b->compat[at];
      for (size_t q = b->pat_ptr[at]; q < b->pat_ptr[at + 1]; q++, o++) {
        m->pat_tri[o] = b->pat_tri[q];
        m->pat_w[o] = b->pat_w[q];
      }
      m->pat_ptr[++i] = o;
    }
    m->count = count;
  }
  return SAT_OK;
}

typedef struct surface_job {
  build *b;
  const uint8_t *reach;
} surface_job;

/* build_surface's pass 1 for the vertices [begin, end). */
static void surface_pass_range(void *user, size_t begin, size_t end, int thread) {
  (void)thread;
  const surface_job *jb = user;
  build *b = jb->b;
  const sat_gradient_input *in = b->in;
  const size_t n = b->n, K = b->K;
  for (size_t v = begin; v < end; v++) {
    size_t e = b->g->sent_ptr[v];
    const int uncovered = b->g->sent_ptr[v + 1] - e == K && !covered_by_any(in, n, v);
    for (size_t k = 0; k < K; k++) {
      b->vent[k * n + v] = -1;
      if (!jb->reach[k * n + v] && !uncovered) continue;
      const int off = !(omega_of(in, k, n, v) > 0.0);
      if (!memo_take_entry(b, v, k, e, off)) surface_entry(b, v, k, e, -2.0, b->vnormal + 3 * v, off);
      b->vent[k * n + v] = (int32_t)e;
      e++;
    }
  }
}

/* The normal matrix (its z triplets in b, their order fixed by the target) is the previous handle's
 * when its digest is: then the previous factorization is taken (borrowed until the rebind commits,
 * sat_gradient_adopt), the assembly and factoring skipped. Under the surface anchor a change to a
 * pair that leaves the data weights alone keeps it (measured on horse -> camel: the same matrix after
 * a scale and a stroke change); the MVC anchor's weights follow the pair's rows. Returns 1 when taken. */
static int memo_take_factor(build *b, size_t z) {
  sat_gradient *g = b->g;
  sat_digest_init(&g->matrix_key, KEY_GRADIENT_MATRIX);
  sat_digest_size(&g->matrix_key, b->n);
  sat_digest_size(&g->matrix_key, (size_t)(b->in->solver == SAT_SOLVER_UMFPACK));
  sat_digest_bytes(&g->matrix_key, b->ti, z * sizeof(int32_t));
  sat_digest_bytes(&g->matrix_key, b->tj, z * sizeof(int32_t));
  sat_digest_bytes(&g->matrix_key, b->tx, z * sizeof(double));
  const sat_gradient *q = b->prev;
  if (!q || !q->factor || !sat_digest_equal(&q->matrix_key, &g->matrix_key)) return 0;
  g->factor = q->factor;
  g->factor_borrowed = 1;
  g->matrix_nonzeros = q->matrix_nonzeros;
  return 1;
}

/* Surface entries: every covered (vertex, pair) gets its closest point on the pair's mapped surface,
 * its nearness, the pair's coincidence and the normalized weights of the carried positions. */
static sat_status build_surface(build *b, sat_error *err) {
  sat_gradient *g = b->g;
  const sat_gradient_input *in = b->in;
  const size_t n = b->n, K = b->K;
  const double h = b->h;
  double *coincide = b->coincide;
  /* which pairs reach a vertex: those covering it, and those covering a corner of one of its
   * triangles (the ring beyond a pair's cover), whose entries weigh nothing in the vertex's own
   * carried position but let every triangle the pair covers be carried on its surface (build_carried:
   * a border triangle of two regions took the nearest source triangle's constant gradient instead,
   * wrong where the source stretches eight-fold, measured 0.35 % of the diagonal on the remeshed
   * horse's chest) */
  uint8_t *reach = sat_calloc((K ? K : 1) * (n ? n : 1), 1);
  if (!reach) return sat_fail_oom(err, STAGE);
  for (size_t j = 0; j < b->F; j++) {
    const int32_t *tr = in->rest->triangles + 3 * j;
    for (size_t k = 0; k < K; k++)
      if (omega_of(in, k, n, (size_t)tr[0]) > 0.0 || omega_of(in, k, n, (size_t)tr[1]) > 0.0 ||
          omega_of(in, k, n, (size_t)tr[2]) > 0.0)
        for (int i = 0; i < 3; i++) reach[k * n + (size_t)tr[i]] = 1;
  }
  /* a vertex no pair covers gets an entry of every pair (the nearest surface wins in pass 3) */
  for (size_t v = 0; v < n; v++) {
    size_t c = 0, r = 0;
    for (size_t k = 0; k < K; k++) {
      if (omega_of(in, k, n, v) > 0.0) c++;
      if (reach[k * n + v]) r++;
    }
    g->sent_ptr[v + 1] = g->sent_ptr[v] + (c ? r : K);
  }
  const size_t S = g->sent_ptr[n] ? g->sent_ptr[n] : 1;
  g->sent_pair = sat_malloc(S * sizeof(int32_t));
  g->sent_src = sat_malloc(3 * S * sizeof(int32_t));
  g->sent_b = sat_malloc(3 * S * sizeof(double));
  g->sent_w = sat_malloc(S * sizeof(double));
  g->sent_kappa = sat_malloc(S * sizeof(double));
  g->sent_gscale = sat_malloc(S * sizeof(double));
  g->sent_rot = sat_malloc(9 * S * sizeof(double));
  g->sent_q = sat_malloc(3 * S * sizeof(double));
  g->sent_u = sat_calloc(3 * S, sizeof(double));
  g->sent_c = sat_malloc(3 * S * sizeof(double));
  g->sent_o = sat_calloc(3 * S, sizeof(double));
  b->sdist = sat_malloc(S * sizeof(double));
  b->sent_f = sat_malloc(S * sizeof(int32_t));
  if (!b->sdist || !b->sent_f || !g->sent_pair || !g->sent_src || !g->sent_b || !g->sent_w || !g->sent_kappa || !g->sent_gscale || !g->sent_rot ||
      !g->sent_q || !g->sent_u || !g->sent_c || !g->sent_o || memo_surface_alloc(b, S) != 0) {
    sat_free(reach);
    return sat_fail_oom(err, STAGE);
  }
  /* per vertex its triangles (CSR), for the normal agreement below */
  const sat_mesh *m = in->rest;
  const size_t F = b->F;
  size_t *fptr = sat_calloc(n + 1, sizeof(size_t));
  int32_t *fidx = sat_malloc(3 * (F ? F : 1) * sizeof(int32_t));
  if (!fptr || !fidx) {
    sat_free(fptr);
    sat_free(fidx);
    sat_free(reach);
    return sat_fail_oom(err, STAGE);
  }
  for (size_t j = 0; j < 3 * F; j++) fptr[m->triangles[j] + 1]++;
  for (size_t v = 0; v < n; v++) fptr[v + 1] += fptr[v];
  {
    size_t *fill = sat_malloc((n ? n : 1) * sizeof(size_t));
    if (!fill) {
      sat_free(fptr);
      sat_free(fidx);
      sat_free(reach);
      return sat_fail_oom(err, STAGE);
    }
    memcpy(fill, fptr, n * sizeof(size_t));
    for (size_t j = 0; j < F; j++)
      for (int c = 0; c < 3; c++) fidx[fill[m->triangles[3 * j + c]]++] = (int32_t)j;
    sat_free(fill);
  }
  /* pass 1: every entry's closest point on the pair's mapped surface, of any normal (on all threads:
   * a vertex writes its own entries only) */
  {
    surface_job sj = {b, reach};
    sat_parallel_for(n, g->threads, surface_pass_range, &sj);
  }
  /* each pair's facing, from these entries (as build_carried has it), so that the normals below
   * compare the right way round on a target wound the other way */
  double *facing = sat_calloc(K ? K : 1, sizeof(double));
  if (!facing) {
    sat_free(fptr);
    sat_free(fidx);
    sat_free(reach);
    return sat_fail_oom(err, STAGE);
  }
  for (size_t v = 0; v < n; v++)
    for (size_t e = g->sent_ptr[v]; e < g->sent_ptr[v + 1]; e++) {
      const size_t k = (size_t)g->sent_pair[e];
      facing[k] += b->vertex_area[v] * omega_of(in, k, n, v) *
                   sat_v3_dot(b->search[k].normal + 3 * (size_t)b->sent_f[e], b->vnormal + 3 * v);
    }
  for (size_t k = 0; k < K; k++) facing[k] = facing[k] < 0.0 ? -1.0 : 1.0;
  memo_surface_facing(b, facing);
  /* pass 2: nearness nu = exp(-(d / (sigma h))^2) times how well the target's normal there agrees
   * with the mapped triangle's (a surface that only crosses the target's is not near it: along the
   * crossing the normals differ). The best agreeing of the vertex's own triangles counts, not the
   * vertex normal alone: at a crease (an armpit of the remeshed horse) the vertex normal is the mean
   * of two sides and agrees with neither. An entry that does not agree at all looks again among the
   * triangles that do (at a crease of the source the nearest one may be the side facing away;
   * measured 0.5 % of the diagonal off there) */
  for (size_t v = 0; v < n; v++) {
    for (size_t e = g->sent_ptr[v]; e < g->sent_ptr[v + 1]; e++) {
      const size_t k = (size_t)g->sent_pair[e];
      const double om = omega_of(in, k, n, v);
      if (b->sent_prev[e] >= 0) {
        g->sent_w[e] = b->prev->memo_w2[b->sent_prev[e]]; /* taken after its pass 2 (memo_take_entry) */
      } else {
        double c = normal_agreement(b, fptr, fidx, v, k, b->sent_f[e], facing[k]);
        if (c < NORMAL_AGREE_LO) {
          const double fn[3] = {facing[k] * b->vnormal[3 * v], facing[k] * b->vnormal[3 * v + 1],
                                facing[k] * b->vnormal[3 * v + 2]};
          surface_entry(b, v, k, e, NORMAL_AGREE_LO, fn, !(om > 0.0));
          c = normal_agreement(b, fptr, fidx, v, k, b->sent_f[e], facing[k]);
        }
        const double u = in->sigma > 0.0 ? b->sdist[e] / (in->sigma * h) : INFINITY;
        const double agree = fmin(1.0, fmax(0.0, (c - NORMAL_AGREE_LO) / (NORMAL_AGREE_HI - NORMAL_AGREE_LO)));
        g->sent_w[e] = exp(-u * u) * agree;
      }
      coincide[2 * k] += b->vertex_area[v] * om * g->sent_w[e];
      coincide[2 * k + 1] += b->vertex_area[v] * om;
    }
  }
  sat_free(facing);
  sat_free(fptr);
  sat_free(fidx);
  sat_free(reach);
  memo_surface_record(b);
  /* per pair: does its target coincide with its mapped source (a copy, the answer known)? The
   * omega- and area-weighted mean nearness over its target ROI, ramped from COINCIDE_LO to
   * COINCIDE_HI; a target that merely resembles the source in places keeps to the gradients */
  for (size_t k = 0; k < K; k++) {
    const double frac = coincide[2 * k + 1] > 0.0 ? coincide[2 * k] / coincide[2 * k + 1] : 0.0;
    coincide[2 * k] = fmin(1.0, fmax(0.0, (frac - COINCIDE_LO) / (COINCIDE_HI - COINCIDE_LO)));
  }
  /* pass 3: weights of the carried positions. Two means over the vertex's entries: the near one, by
   * omega (1 off every region) times nearness nu, for the pull lambda nu_v, and the placement one, by
   * omega alone, for the floor; each times the relative kernel, so that a surface that passes
   * through the vertex outweighs one whose grown region ends a little short of it (that one's
   * closest point lies on its border: a wrong correspondence, measured 0.45 h off on the remeshed
   * horse). One weight per entry holds both: w_e = (lambda nu_v w_near + floor w_place) / D_v. */
  for (size_t v = 0; v < n; v++) {
    double nsum = 0.0, psum = 0.0, near = 0.0, dmin = INFINITY;
    const size_t e0 = g->sent_ptr[v], e1 = g->sent_ptr[v + 1];
    const int uncovered = !covered_by_any(in, n, v);
    /* an entry of a pair reaching the vertex but not covering it counts for nothing here */
    for (size_t q = e0; q < e1; q++)
      if (uncovered || omega_of(in, (size_t)g->sent_pair[q], n, v) > 0.0) dmin = fmin(dmin, b->sdist[q]);
    for (size_t q = e0; q < e1; q++) {
      const size_t k = (size_t)g->sent_pair[q];
      if (!uncovered && !(omega_of(in, k, n, v) > 0.0)) {
        b->sdist[q] = g->sent_w[q] = 0.0;
        continue;
      }
      const double nu = g->sent_w[q] * coincide[2 * k];
      const double place = (uncovered ? 1.0 : omega_of(in, k, n, v)) * relative_nearness(b->sdist[q], dmin, h);
      b->sdist[q] = place;           /* sdist now holds the placement weight, sent_w the near one */
      g->sent_w[q] = place * nu;
      nsum += g->sent_w[q];
      psum += place;
      if (nu > near) near = nu;
    }
    /* the surface weight: as near as the nearest pair's surface */
    /* the floor is this mean's only with the surface anchor (the MVC and fit anchors' is build_entries') */
    double dp = g->anchor == SAT_ANCHOR_SURFACE ? in->data_floor : 0.0;
    const double dn = in->data_weight * near, D = dn + dp;
    b->sw[v] = D;
    for (size_t q = e0; q < e1; q++) {
      const double wn = nsum > 0.0 ? g->sent_w[q] / nsum : 0.0, wp = psum > 0.0 ? b->sdist[q] / psum : 0.0;
      g->sent_w[q] = D > 0.0 ? (dn * wn + dp * wp) / D : 0.0;
    }
  }
  return SAT_OK;
}

/* Correspondence patches: where a pair's target only resembles its mapped source, a target triangle
 * whose centroid lies d off the mapped surface takes the gradients of the candidates (own cell, no
 * slivers, compatible normal) whose centroids lie within R = PATCH_REACH d of its closest point,
 * weighted by mapped area times (1 - (r / R)^2)^2 (its nearest triangle by its area alone), instead
 * of the nearest one's:
 * off the surface the nearest triangle is a guess that jumps between neighbouring target triangles. */
typedef struct patch_job {
  const sat_gradient_input *in;
  const pair_search *search;
  const int32_t *tris;
  const double *X;
  size_t F;
  const int32_t *corr;
  const double *cdist;
  const double *coincide;
  size_t *count;        /* per (pair, triangle) the members (0: no patch) */
  struct patch_share *share; /* per thread: the members it found, in (pair, triangle) order */
  const build *b;       /* the answers of the previous bind (memo_patch) */
} patch_job;

/* One thread's patches: the members of its triangles [begin, end), pair by pair (seg[k] .. seg[k + 1]
 * in tri / w), kept until they are copied into place, so that each patch is searched once. */
typedef struct patch_share {
  size_t begin;
  size_t *seg;          /* K + 1 */
  int32_t *tri;
  double *w;
  size_t size, cap;
  int ran, failed;
} patch_share;

/* The patch of (pair k, target triangle j): members into r_tri / r_w (normalized); returns their
 * count, 0 where the triangle keeps its one correspondence. */
static size_t patch_of(const patch_job *jb, size_t k, size_t j, int32_t r_tri[PATCH_MAX], double r_w[PATCH_MAX]) {
  const sat_gradient_input *in = jb->in;
  const size_t n = in->rest->vertex_count, at = k * jb->F + j;
  const int32_t *tr = jb->tris + 3 * j;
  const pair_search *ps = &jb->search[k];
  const int32_t f = jb->corr[at];
  if (!ps->own || f < 0 || jb->coincide[2 * k] >= 0.5 || !(jb->cdist[at] > 0.0) || !isfinite(jb->cdist[at])) return 0;
  if (!(omega_of(in, k, n, (size_t)tr[0]) > 0.0 || omega_of(in, k, n, (size_t)tr[1]) > 0.0 ||
        omega_of(in, k, n, (size_t)tr[2]) > 0.0))
    return 0;
  const sat_gradient_pair *p = &in->pairs[k];
  const double *a = jb->X + 3 * (size_t)tr[0], *b = jb->X + 3 * (size_t)tr[1], *c = jb->X + 3 * (size_t)tr[2];
  double q[3], nt[3], bc[3], cp[3];
  for (int i = 0; i < 3; i++) q[i] = (a[i] + b[i] + c[i]) / 3.0;
  unit_normal(a, b, c, nt);
  for (int i = 0; i < 3; i++) nt[i] *= ps->facing;
  const int32_t *sr = p->triangles + 3 * (size_t)f;
  closest_on_triangle(q, p->mapped + 3 * (size_t)sr[0], p->mapped + 3 * (size_t)sr[1], p->mapped + 3 * (size_t)sr[2],
                      bc);
  for (int i = 0; i < 3; i++)
    cp[i] = bc[0] * p->mapped[3 * (size_t)sr[0] + i] + bc[1] * p->mapped[3 * (size_t)sr[1] + i] +
            bc[2] * p->mapped[3 * (size_t)sr[2] + i];
  const double r = PATCH_REACH * jb->cdist[at];
  int32_t idx[PATCH_MAX];
  double d2[PATCH_MAX];
  const size_t got = sat_kdtree_knn_within(ps->own, cp, PATCH_MAX, r, idx, d2);
  size_t m = 0;
  double wsum = 0.0;
  r_tri[m] = f;
  r_w[m] = ps->area[f];
  wsum += r_w[m++];
  for (size_t e = 0; e < got && m < PATCH_MAX; e++) {
    const int32_t t = ps->own_tri[idx[e]];
    if (t == f || sat_v3_dot(nt, ps->normal + 3 * (size_t)t) < in->normal_cos) continue;
    const double u = 1.0 - d2[e] / (r * r);
    r_tri[m] = t;
    r_w[m] = ps->area[t] * u * u;
    wsum += r_w[m++];
  }
  if (m < 2 || !(wsum > 0.0)) return 0;
  for (size_t e = 0; e < m; e++) r_w[e] /= wsum;
  return m;
}

static void patch_range(void *user, size_t begin, size_t end, int thread) {
  const patch_job *jb = user;
  const size_t K = jb->in->pair_count;
  patch_share *sh = &jb->share[thread];
  sh->begin = begin;
  sh->ran = 1;
  int32_t tri[PATCH_MAX];
  double w[PATCH_MAX];
  for (size_t k = 0; k < K; k++) {
    sh->seg[k] = sh->size;
    for (size_t j = begin; j < end; j++) {
      size_t m = memo_patch(jb->b, k, j, tri, w);
      if (m == (size_t)-1) m = patch_of(jb, k, j, tri, w);
      jb->count[k * jb->F + j] = m;
      if (m == 0 || sh->failed) continue;
      if (sh->size + m > sh->cap) {
        const size_t cap = 2 * sh->cap + 4 * PATCH_MAX;
        int32_t *nt = sat_realloc(sh->tri, cap * sizeof(int32_t));
        if (nt) sh->tri = nt;
        double *nw = nt ? sat_realloc(sh->w, cap * sizeof(double)) : NULL;
        if (nw) sh->w = nw;
        if (!nt || !nw) {
          sh->failed = 1;
          continue;
        }
        sh->cap = cap;
      }
      memcpy(sh->tri + sh->size, tri, m * sizeof(int32_t));
      memcpy(sh->w + sh->size, w, m * sizeof(double));
      sh->size += m;
    }
  }
  sh->seg[K] = sh->size;
}

/* Every (pair, triangle)'s patch, searched once on all threads (each thread keeps what it found),
 * then laid out pair by pair, triangle by triangle (pat_ptr, pat_tri, pat_w). */
static sat_status build_patches(build *b, sat_error *err) {
  const size_t KF = b->K * b->F, K = b->K;
  const int threads = b->g->threads > 0 ? b->g->threads : 1;
  b->pat_ptr = sat_calloc(KF + 1, sizeof(size_t));
  patch_share *share = sat_calloc((size_t)threads, sizeof(patch_share));
  size_t *seg = sat_calloc((size_t)threads * (K + 1), sizeof(size_t));
  sat_status st = b->pat_ptr && share && seg ? SAT_OK : sat_fail_oom(err, STAGE);
  if (st == SAT_OK) {
    for (int t = 0; t < threads; t++) share[t].seg = seg + (size_t)t * (K + 1);
    patch_job jb = {b->in, b->search, b->in->rest->triangles, b->X, b->F, b->corr, b->cdist, b->coincide,
                    b->pat_ptr + 1, share, b};
    sat_parallel_for(b->F, threads, patch_range, &jb);
    for (int t = 0; t < threads && st == SAT_OK; t++)
      if (share[t].failed) st = sat_fail_oom(err, STAGE);
  }
  if (st == SAT_OK) {
    for (size_t i = 0; i < KF; i++) b->pat_ptr[i + 1] += b->pat_ptr[i];
    const size_t P = b->pat_ptr[KF];
    b->pat_tri = sat_malloc((P ? P : 1) * sizeof(int32_t));
    b->pat_w = sat_malloc((P ? P : 1) * sizeof(double));
    if (!b->pat_tri || !b->pat_w) st = sat_fail_oom(err, STAGE);
  }
  /* a thread's triangles are contiguous, so its members of one pair go to one contiguous place */
  for (int t = 0; t < threads && st == SAT_OK; t++) {
    const patch_share *sh = &share[t];
    if (!sh->ran) continue;
    for (size_t k = 0; k < K; k++) {
      const size_t m = sh->seg[k + 1] - sh->seg[k], at = b->pat_ptr[k * b->F + sh->begin];
      if (m == 0) continue;
      memcpy(b->pat_tri + at, sh->tri + sh->seg[k], m * sizeof(int32_t));
      memcpy(b->pat_w + at, sh->w + sh->seg[k], m * sizeof(double));
    }
  }
  if (share)
    for (int t = 0; t < threads; t++) {
      sat_free(share[t].tri);
      sat_free(share[t].w);
    }
  sat_free(share);
  sat_free(seg);
  return st;
}

/* Each entry of a target triangle whose (pair, triangle) has a patch takes the patch's members. */
static sat_status attach_patches(build *b, sat_error *err) {
  sat_gradient *g = b->g;
  const size_t F = b->F, K = b->K;
  if (b->pat_ptr[K * F] == 0) return SAT_OK;
  const size_t E = g->ent_ptr[F];
  g->epat_ptr = sat_calloc(E + 1, sizeof(size_t));
  g->epat_ref = sat_malloc(b->pat_ptr[K * F] * sizeof(int32_t));
  g->epat_w = sat_malloc(b->pat_ptr[K * F] * sizeof(double));
  if (!g->epat_ptr || !g->epat_ref || !g->epat_w) return sat_fail_oom(err, STAGE);
  size_t o = 0;
  for (size_t j = 0; j < F; j++) {
    size_t e = g->ent_ptr[j];
    for (size_t k = 0; k < K; k++) {
      if (b->corr[k * F + j] == INT32_MIN) continue;
      const size_t p0 = b->pat_ptr[k * F + j], p1 = b->pat_ptr[k * F + j + 1];
      if (g->ent_ref[e] >= 0)
        for (size_t q = p0; q < p1; q++, o++) {
          g->epat_ref[o] = b->pat_tri[q];
          g->epat_w[o] = b->pat_w[q];
        }
      g->epat_ptr[++e] = o;
    }
  }
  return SAT_OK;
}

/* Per pair and target triangle: the nearest compatible mapped source triangle (every triangle, so
 * that a triangle no pair covers can take its nearest pair's; the searches on all threads), the
 * carried triangles and the fallback of the uncovered ones. */
static sat_status build_carried(build *b, sat_error *err) {
  sat_gradient *g = b->g;
  const sat_gradient_input *in = b->in;
  const sat_mesh *m = in->rest;
  const size_t n = b->n, F = b->F, K = b->K;
  const double *X = b->X;
  const double h = b->h;
  int32_t *corr = b->corr, *car_of = b->car_of;
  /* each pair's facing: the sign of the area- and omega-weighted mean cosine between the covered
   * target vertices' normals and the mapped triangles of their closest points (the surface entries).
   * A target wound the other way round is then compared with its normals turned (measured: the
   * Cyberware scan's normals face inwards, and 79,040 of its 96,966 triangles found no compatible
   * normal, taking the far side of a leg for theirs) */
  for (size_t k = 0; k < K; k++) b->search[k].facing = 0.0;
  for (size_t v = 0; v < n; v++)
    for (size_t e = g->sent_ptr[v]; e < g->sent_ptr[v + 1]; e++) {
      const size_t k = (size_t)g->sent_pair[e];
      const sat_gradient_pair *p = &in->pairs[k];
      const int32_t *sr = g->sent_src + 3 * e;
      double ns[3];
      unit_normal(p->mapped + 3 * (size_t)sr[0], p->mapped + 3 * (size_t)sr[1], p->mapped + 3 * (size_t)sr[2], ns);
      b->search[k].facing += b->vertex_area[v] * omega_of(in, k, n, v) * sat_v3_dot(ns, b->vnormal + 3 * v);
    }
  for (size_t k = 0; k < K; k++) b->search[k].facing = b->search[k].facing < 0.0 ? -1.0 : 1.0;
  {
    const sat_status mst = memo_take_triangles(b, err);
    if (mst != SAT_OK) return mst;
    triangle_job tj_ = {in, b->search, m->triangles, X, F, corr, b->cdist, b->compat, b->coincide, b->taken};
    sat_parallel_for(F, g->threads, triangle_range, &tj_);
  }
  sat_status pst = build_patches(b, err);
  if (pst == SAT_OK) pst = memo_record_triangles(b, err);
  if (pst != SAT_OK) return pst;
  size_t carried = 0;
  for (size_t k = 0; k < K; k++) {
    for (size_t j = 0; j < F; j++) {
      const int32_t *tr = m->triangles + 3 * j;
      const int covered = omega_of(in, k, n, (size_t)tr[0]) > 0.0 || omega_of(in, k, n, (size_t)tr[1]) > 0.0 ||
                          omega_of(in, k, n, (size_t)tr[2]) > 0.0;
      car_of[k * F + j] = -1;
      double nt[3];
      unit_normal(X + 3 * (size_t)tr[0], X + 3 * (size_t)tr[1], X + 3 * (size_t)tr[2], nt);
      const int compatible = b->compat[k * F + j];
      if (!covered) {
        corr[k * F + j] = -1 - corr[k * F + j]; /* kept for an uncovered triangle's fallback */
        /* a triangle no pair covers is still carried by a pair whose surface passes through it (the
         * surface entries of its corners exist for every pair, gradient.c build_surface) */
        if (any_pair_covers(in, n, tr)) continue;
      } else if (!compatible) {
        g->incompatible++;
      }
      /* carried: all three corners within sigma h of this pair's surface, the projected triangle not
       * collapsed (a quarter of the area at least) and facing the same way */
      const int32_t *vent = b->vent;
      const int32_t e0 = vent[k * n + (size_t)tr[0]], e1 = vent[k * n + (size_t)tr[1]], e2 = vent[k * n + (size_t)tr[2]];
      if (e0 < 0 || e1 < 0 || e2 < 0 || !(g->area[j] > 0.0) || !(b->coincide[2 * k] >= 0.5)) continue;
      int near = 1;
      const int32_t es[3] = {e0, e1, e2};
      for (int i = 0; i < 3 && near; i++) {
        double d[3];
        sat_v3_sub(d, X + 3 * (size_t)tr[i], g->sent_q + 3 * (size_t)es[i]);
        if (!(in->sigma > 0.0) || sat_v3_length(d) > in->sigma * h) near = 0;
      }
      if (!near) continue;
      double e1v[3], e2v[3], nq[3];
      sat_v3_sub(e1v, g->sent_q + 3 * (size_t)e1, g->sent_q + 3 * (size_t)e0);
      sat_v3_sub(e2v, g->sent_q + 3 * (size_t)e2, g->sent_q + 3 * (size_t)e0);
      sat_v3_cross(nq, e1v, e2v);
      const double aq = 0.5 * sat_v3_length(nq);
      if (!(aq >= 0.25 * g->area[j]) || sat_v3_dot(nq, nt) < 0.5 * 2.0 * aq) continue;
      car_of[k * F + j] = (int32_t)carried++;
    }
  }
  g->carried_count = carried;
  g->car_sent = sat_malloc(3 * (carried ? carried : 1) * sizeof(int32_t));
  g->car_qinv = sat_malloc(9 * (carried ? carried : 1) * sizeof(double));
  if (!g->car_sent || !g->car_qinv) return sat_fail_oom(err, STAGE);
  for (size_t k = 0; k < K; k++)
    for (size_t j = 0; j < F; j++) {
      const int32_t c = car_of[k * F + j];
      if (c < 0) continue;
      const int32_t *tr = m->triangles + 3 * j;
      int32_t *cs = g->car_sent + 3 * (size_t)c;
      for (int i = 0; i < 3; i++) cs[i] = b->vent[k * n + (size_t)tr[i]];
      double V[9];
      if (!edge_frame(g->sent_q + 3 * (size_t)cs[0], g->sent_q + 3 * (size_t)cs[1], g->sent_q + 3 * (size_t)cs[2], V) ||
          sat_m3_inverse(V, g->car_qinv + 9 * (size_t)c) != 0)
        car_of[k * F + j] = -1; /* cannot happen past the area test; kept safe */
    }

  /* a target triangle no pair covers takes the gradient of the pair whose mapped surface is nearest;
   * under fill "rest" it stays at rest: I (no entries) */
  for (size_t j = 0; j < F; j++) {
    if (in->uncovered_rest && K > 0 && !any_pair_covers(in, n, m->triangles + 3 * j)) {
      for (size_t k = 0; k < K; k++) {
        corr[k * F + j] = INT32_MIN;
        car_of[k * F + j] = -1;
      }
      g->uncovered++;
      continue;
    }
    int any = 0;
    for (size_t k = 0; k < K && !any; k++)
      if (corr[k * F + j] >= 0) any = 1;
    if (any || K == 0) {
      for (size_t k = 0; k < K; k++)
        if (corr[k * F + j] < 0) corr[k * F + j] = INT32_MIN;
      continue;
    }
    /* every pair's nearest triangle, blended by nearness below, so that the gradient passes smoothly
     * across a gap between regions */
    for (size_t k = 0; k < K; k++) corr[k * F + j] = -1 - corr[k * F + j];
    g->uncovered++;
  }
  return SAT_OK;
}

/* The used source triangles per pair (a map from ROI triangle to used index), their rest inverse
 * and rotation; corr becomes a global used index or a carried reference. */
static sat_status build_used(build *b, sat_error *err) {
  sat_gradient *g = b->g;
  const sat_gradient_input *in = b->in;
  const size_t F = b->F, K = b->K;
  int32_t *corr = b->corr;
  const int32_t *car_of = b->car_of;
  size_t used_total = 0, max_t = 1;
  for (size_t k = 0; k < K; k++)
    if (in->pairs[k].triangle_count > max_t) max_t = in->pairs[k].triangle_count;
  b->map = sat_malloc(max_t * sizeof(int32_t));
  if (!b->map) return sat_fail_oom(err, STAGE);
  int32_t *map = b->map;
  for (size_t k = 0; k < K; k++) {
    const size_t T = in->pairs[k].triangle_count;
    for (size_t f = 0; f < T; f++) map[f] = -1;
    size_t used = 0;
    for (size_t j = 0; j < F; j++) {
      const int32_t f = corr[k * F + j];
      if (f >= 0 && car_of[k * F + j] < 0 && map[f] < 0) map[f] = (int32_t)used++;
      for (size_t q = b->pat_ptr[k * F + j]; q < b->pat_ptr[k * F + j + 1]; q++)
        if (map[b->pat_tri[q]] < 0) map[b->pat_tri[q]] = (int32_t)used++;
    }
    g->used_ptr[k + 1] = g->used_ptr[k] + used;
    used_total += used;
  }
  g->used_tri = sat_malloc((used_total ? used_total : 1) * sizeof(int32_t));
  g->used_vinv = sat_malloc(9 * (used_total ? used_total : 1) * sizeof(double));
  g->used_rot = sat_malloc(9 * (used_total ? used_total : 1) * sizeof(double));
  g->used_m = sat_malloc(9 * (used_total ? used_total : 1) * sizeof(double));
  if (!g->used_tri || !g->used_vinv || !g->used_rot || !g->used_m) return sat_fail_oom(err, STAGE);
  for (size_t k = 0; k < K; k++) {
    const sat_gradient_pair *p = &in->pairs[k];
    const size_t T = p->triangle_count;
    for (size_t f = 0; f < T; f++) map[f] = -1;
    size_t used = g->used_ptr[k];
    for (size_t j = 0; j < F; j++) {
      const int32_t f = corr[k * F + j];
      if (f < 0) continue;
      if (car_of[k * F + j] >= 0) {
        corr[k * F + j] = -1 - car_of[k * F + j]; /* now a carried reference */
        continue;
      }
      const size_t q0 = b->pat_ptr[k * F + j], q1 = b->pat_ptr[k * F + j + 1];
      for (size_t q = q0; q <= q1; q++) {
        const int32_t t = q < q1 ? b->pat_tri[q] : f; /* the patch's members, then the nearest */
        if (map[t] < 0) {
          map[t] = (int32_t)(used - g->used_ptr[k]);
          g->used_tri[used] = t;
          const int32_t *sr = p->triangles + 3 * (size_t)t;
          double V[9];
          double *vinv = g->used_vinv + 9 * used;
          if (!edge_frame(p->source_rest + 3 * (size_t)sr[0], p->source_rest + 3 * (size_t)sr[1],
                          p->source_rest + 3 * (size_t)sr[2], V) ||
              sat_m3_inverse(V, vinv) != 0)
            memset(vinv, 0, 9 * sizeof(double)); /* a zero-area source triangle reports I every frame */
          triangle_rotation(p, sr, g->used_rot + 9 * used);
          used++;
        }
        if (q < q1) b->pat_tri[q] = (int32_t)g->used_ptr[k] + map[t];
      }
      corr[k * F + j] = (int32_t)g->used_ptr[k] + map[f]; /* now a global used index */
    }
  }
  return SAT_OK;
}

/* Per target triangle entries: omega = the mean of the pair's omega over the corners (1 for the
 * nearest pair of an uncovered triangle), then the per-vertex data weights. */
static sat_status build_entries(build *b, sat_error *err) {
  sat_gradient *g = b->g;
  const sat_gradient_input *in = b->in;
  const sat_mesh *m = in->rest;
  const size_t n = b->n, F = b->F, K = b->K;
  const double h = b->h, h2 = b->h2;
  const int32_t *corr = b->corr;
  const double *cdist = b->cdist, *coincide = b->coincide;
  for (size_t j = 0; j < F; j++) {
    size_t c = 0;
    for (size_t k = 0; k < K; k++)
      if (corr[k * F + j] != INT32_MIN) c++;
    g->ent_ptr[j + 1] = g->ent_ptr[j] + c;
  }
  const size_t E = g->ent_ptr[F];
  g->ent_ref = sat_malloc((E ? E : 1) * sizeof(int32_t));
  g->ent_w = sat_malloc((E ? E : 1) * sizeof(double));
  g->ent_motion = sat_malloc((E ? E : 1) * sizeof(double));
  if (!g->ent_ref || !g->ent_w || !g->ent_motion) return sat_fail_oom(err, STAGE);
  for (size_t j = 0; j < F; j++) {
    size_t e = g->ent_ptr[j];
    const int32_t *tr = m->triangles + 3 * j;
    double dmin = INFINITY;
    for (size_t k = 0; k < K; k++)
      if (corr[k * F + j] != INT32_MIN) dmin = fmin(dmin, cdist[k * F + j]);
    for (size_t k = 0; k < K; k++) {
      if (corr[k * F + j] == INT32_MIN) continue;
      g->ent_ref[e] = corr[k * F + j];
      const double w = (omega_of(in, k, n, (size_t)tr[0]) + omega_of(in, k, n, (size_t)tr[1]) +
                        omega_of(in, k, n, (size_t)tr[2])) / 3.0;
      /* a pair whose mapped surface passes through the triangle outweighs one whose does not (the
       * nearest triangle of a far surface is a guess); among far ones omega decides */
      const double u = in->sigma > 0.0 ? cdist[k * F + j] / (in->sigma * h) : INFINITY;
      if (w > 0.0) {
        g->ent_w[e] = w * (exp(-u * u) * coincide[2 * k] + NEAR_FLOOR);
      } else {
        /* a triangle no pair covers: each pair by the nearness of its mapped surface relative to the
         * nearest one's */
        g->ent_w[e] = relative_nearness(cdist[k * F + j], dmin, h);
      }
      /* the key scale, averaged over the corners the pair covers (1 where it covers none) */
      double ms = 0.0;
      int mc = 0;
      for (int c = 0; c < 3; c++)
        if (omega_of(in, k, n, (size_t)tr[c]) > 0.0) {
          ms += motion_of(in, k, n, (size_t)tr[c]);
          mc++;
        }
      g->ent_motion[e] = mc ? ms / mc : 1.0;
      e++;
    }
  }

  /* data weights, per vertex of area a: (lambda nu_v + floor) a / h^2 toward the surface-carried
   * position (build_surface); an isolated vertex has no area and no gradient term: the data term
   * alone places it */
  if (in->uncovered_rest) {
    g->rest_pin = sat_calloc(n ? n : 1, 1);
    if (!g->rest_pin) return sat_fail_oom(err, STAGE);
  }
  for (size_t v = 0; v < n; v++) {
    const double a = b->vertex_area[v] > 0.0 ? b->vertex_area[v] : h2;
    g->data_surface[v] = b->sw[v] * a / h2;
    if (g->rest_pin && !covered_by_any(in, n, v)) {
      /* fill "rest": held at rest (the solve's y is X there), whatever the anchor */
      g->rest_pin[v] = 1;
      g->data_surface[v] = REST_DATA * a / h2;
    }
    if (!g->data_mvc) continue;
    if (g->anchor == SAT_ANCHOR_FIT) {
      g->data_mvc[v] = in->data_floor * g->fit_rel[v] * a / h2; /* toward the fitted position (build_fit) */
      continue;
    }
    /* the MVC anchor: (floor max(r_v, 0.01)) a / h^2 toward the MVC position, r_v the vertex's rows'
     * omega-weighted reliability; a vertex no pair covers has no MVC row (the fill's position stands
     * in): the surface entries place it, this only keeping the system definite */
    double r = 0.0, osum = 0.0;
    for (size_t k = 0; k < K; k++) {
      const double om = omega_of(in, k, n, v);
      if (!(om > 0.0)) continue;
      r += om * in->row_reliability[k * n + v];
      osum += om;
    }
    r = osum > 0.0 ? r / osum : 0.0;
    g->data_mvc[v] = (osum > 0.0 ? in->data_floor * (r > 0.01 ? r : 0.01) : UNCOVERED_DATA) * a / h2;
  }
  return SAT_OK;
}

/* The low-pass of the gradient field (smooth_gradients): which target triangles it applies to and
 * their neighbourhoods. It applies where every entry of a triangle is a source triangle (or a patch)
 * of a pair that only resembles its mapped source: there neighbouring target triangles take their
 * gradients at closest points that may lie apart on the source, whose field can change abruptly (the
 * cat's belly in pose 4: adjacent triangles turned by 30 and by 100 degrees, stretched 1x and 5x),
 * and the mismatch integrates into creases. A triangle carried on a coinciding pair's surface, or
 * taking a coinciding pair's triangle, keeps its gradient exactly (the remesh's answer is known).
 * Neighbours are the edge-adjacent triangles that are themselves smoothed. */
static sat_status build_smoothing(build *b, sat_error *err) {
  sat_gradient *g = b->g;
  const size_t n = b->n, F = b->F, K = b->K;
  const int32_t *tris = b->in->rest->triangles;
  uint8_t *flag = sat_calloc(F ? F : 1, 1);
  size_t *vptr = sat_calloc(n + 1, sizeof(size_t));
  int32_t *vtri = sat_malloc(3 * (F ? F : 1) * sizeof(int32_t));
  size_t *fill = sat_malloc((n ? n : 1) * sizeof(size_t));
  sat_status st = SAT_OK;
  if (!flag || !vptr || !vtri || !fill) st = sat_fail_oom(err, STAGE);
  size_t count = 0;
  for (size_t j = 0; j < F && st == SAT_OK; j++) {
    int ok = g->ent_ptr[j + 1] > g->ent_ptr[j] && g->area[j] > 0.0;
    for (size_t k = 0; k < K && ok; k++) {
      const int32_t c = b->corr[k * F + j];
      if (c == INT32_MIN) continue;
      if (c < 0 || b->coincide[2 * k] >= 0.5) ok = 0;
    }
    flag[j] = (uint8_t)ok;
    count += (size_t)ok;
  }
  if (st == SAT_OK && count > 0) {
    /* per vertex its triangles (CSR), for the edge neighbours */
    for (size_t q = 0; q < 3 * F; q++) vptr[tris[q] + 1]++;
    for (size_t v = 0; v < n; v++) vptr[v + 1] += vptr[v];
    memcpy(fill, vptr, n * sizeof(size_t));
    for (size_t j = 0; j < F; j++)
      for (int c = 0; c < 3; c++) vtri[fill[tris[3 * j + c]]++] = (int32_t)j;
    g->smo_tri = sat_malloc(count * sizeof(int32_t));
    g->smo_ptr = sat_calloc(count + 1, sizeof(size_t));
    g->smo_tmp = sat_malloc(9 * F * sizeof(double));
    if (!g->smo_tri || !g->smo_ptr || !g->smo_tmp) st = sat_fail_oom(err, STAGE);
    /* self first, then each smoothed triangle sharing an edge with it (three on a manifold; counted
     * in the first pass, so that a non-manifold edge's several neighbours all fit) */
    for (int pass = 0; pass < 2 && st == SAT_OK; pass++) {
      size_t i = 0;
      for (size_t j = 0; j < F; j++) {
        if (!flag[j]) continue;
        const int32_t *tr = tris + 3 * j;
        const size_t o = pass ? g->smo_ptr[i] : 0;
        size_t m = 1;
        double wsum = g->area[j];
        if (pass) {
          g->smo_nb[o] = (int32_t)j;
          g->smo_w[o] = g->area[j];
        }
        /* the triangles t != j through corner tr[c] that also hold the edge's other end */
        for (int c = 0; c < 3; c++) {
          const int32_t a = tr[c], e = tr[(c + 1) % 3];
          for (size_t q = vptr[a]; q < vptr[a + 1]; q++) {
            const size_t t = (size_t)vtri[q];
            const int32_t *u = tris + 3 * t;
            if (t == j || !flag[t] || (u[0] != e && u[1] != e && u[2] != e)) continue;
            if (pass) {
              g->smo_nb[o + m] = (int32_t)t;
              g->smo_w[o + m] = g->area[t];
              wsum += g->area[t];
            }
            m++;
          }
        }
        if (pass) {
          for (size_t q = o; q < o + m; q++) g->smo_w[q] /= wsum;
        } else {
          g->smo_tri[i] = (int32_t)j;
          g->smo_ptr[i + 1] = g->smo_ptr[i] + m;
        }
        i++;
      }
      if (!pass) {
        g->smo_nb = sat_malloc(g->smo_ptr[count] * sizeof(int32_t));
        g->smo_w = sat_malloc(g->smo_ptr[count] * sizeof(double));
        if (!g->smo_nb || !g->smo_w) st = sat_fail_oom(err, STAGE);
      }
    }
    if (st == SAT_OK) g->smooth_count = count;
  }
  sat_free(flag);
  sat_free(vptr);
  sat_free(vtri);
  sat_free(fill);
  return st;
}

/* The normal matrix sum_j a_j G_j^T G_j + D (both triangles stored), factored once. */
static sat_status build_factor(build *b, sat_error *err) {
  sat_gradient *g = b->g;
  const sat_gradient_input *in = b->in;
  const sat_mesh *m = in->rest;
  const size_t n = b->n, F = b->F;
  const size_t nz = 9 * F + n;
  b->ti = sat_malloc(nz * sizeof(int32_t));
  b->tj = sat_malloc(nz * sizeof(int32_t));
  b->tx = sat_malloc(nz * sizeof(double));
  if (!b->ti || !b->tj || !b->tx) return sat_fail_oom(err, STAGE);
  int32_t *ti = b->ti, *tj = b->tj;
  double *tx = b->tx;
  size_t z = 0;
  for (size_t j = 0; j < F; j++) {
    if (!(g->area[j] > 0.0)) continue;
    const int32_t *tr = m->triangles + 3 * j;
    const double *gj = g->grad + 9 * j;
    for (int a = 0; a < 3; a++)
      for (int c = 0; c < 3; c++) {
        ti[z] = tr[a];
        tj[z] = tr[c];
        tx[z] = g->area[j] * sat_v3_dot(gj + 3 * a, gj + 3 * c);
        z++;
      }
  }
  for (size_t v = 0; v < n; v++) {
    ti[z] = (int32_t)v;
    tj[z] = (int32_t)v;
    tx[z] = g->data_surface[v] + (g->data_mvc ? g->data_mvc[v] : 0.0);
    z++;
  }
  if (memo_take_factor(b, z)) return SAT_OK;
  sat_status st = sat_csc_from_triplets(n, ti, tj, tx, z, &b->N, err);
  if (st != SAT_OK) return st;
  g->matrix_nonzeros = (size_t)b->N.colptr[n];
  return sat_factor_create(&b->N, in->solver == SAT_SOLVER_UMFPACK ? SAT_SOLVER_UMFPACK : SAT_SOLVER_CHOLMOD,
                           &g->factor, err);
}

/* ------------------------------------------------------------------------------------------------
 * Placement without MVC rows: the fit anchor
 *
 * The placement term fixes what the gradients leave free: each component's position and the lowest
 * frequencies of the shape (with the floor f, a mode of wavelength L is the data term's where
 * (h / L)^2 < f: about 30 h and longer at the default 0.001). The MVC positions were a smooth guess of
 * those; the surface-carried ones follow the nearest mapped source triangle, whose motion and
 * frame jump where the closest point does on a differently shaped surface. The fit anchor is a
 * skinning-like guess instead: per pair, the mapped source region's motion in target space,
 * M_i = P^_i + (L_t / L_s) R_i (P_i - P0_i) (the displacement of (5.1)), is fitted by weighted least
 * squares with affine maps T(x) = A x + t: one over the whole region (weights: vertex areas) and one
 * per cluster of it (centres by farthest-point sampling at spacing r = FIT_SPACING sqrt(area), weights
 * area times (1 - (d / rho)^2)^2 normalized over the clusters, rho = FIT_REACH r: a partition of
 * unity). A cluster's fit is ridged toward the whole-region one, A_c = A_k + (X_c - A_k C_c)
 * (C_c + mu I)^-1, so that a thin or flat cluster keeps the region's motion across itself, and an
 * affine motion of the region is every cluster's, exactly. A target vertex takes, per surface entry
 * (pair, closest point on the mapped region), the clusters' fits blended by the closest point's
 * cluster weights, T = sum_c beta_c T_c, and y_v = X_v + s (T(X_v) - X_v) (s the key scale), mixed over
 * its entries by the placement weights (omega times the relative nearness, build_surface); a pair whose
 * target coincides with its mapped source (a copy: the answer is its surface carry) takes that carry
 * instead, by its coincidence ramp. The pairs' guesses are then aligned by translations per frame, as
 * the MVC path aligns its parts (fit_frame), and the weight is floor max(exp(-(d / h)^2), 0.01). The
 * closest point only chooses beta, which varies smoothly over the source: where it jumps, the
 * neighbouring clusters' maps agree. A frame costs a few 3 x 4 fits per pair and one blend per entry.
 * --------------------------------------------------------------------------------------------- */

/* cluster spacing, in square roots of the mapped region's area */
#define FIT_SPACING 0.25
/* reach of a cluster's weights, in spacings (a region vertex lies within reach of a few centres) */
#define FIT_REACH 2.0
/* most clusters per pair (besides its whole-region fit) */
#define FIT_MAX_CLUSTERS 64
/* a cluster's ridge toward its region's fit, times the trace of its covariance */
#define FIT_RIDGE 0.05
/* the region's fit is plain least squares when its covariance's smallest eigenvalue is at least this
 * share of the largest; a flatter region is ridged toward the nearest rotation of its motion */
#define FIT_FLAT 1e-6
/* the placement weight of a vertex d off its pairs' mapped surfaces: floor max(exp(-(d / (FIT_NEAR h))^2),
 * FIT_REL_MIN), as the MVC anchor weights a row by its reliability (measured, docs/quality.md: FIT_NEAR
 * 0.5, 1, 2 and none; 1 the best on the three unlike cases together) */
#define FIT_NEAR 1.0
#define FIT_REL_MIN 0.01

/* One cluster's rest statistics from its members (weights normalized here): centroid, covariance,
 * and mu and the inverse of C + mu I (mu = -1: the members are one point, the fit a translation). */
static void fit_cluster_rest(sat_gradient *g, const sat_gradient_pair *p, size_t c, int region) {
  double *w = g->fit_mw + g->fit_mptr[c], wsum = 0.0;
  const int32_t *mv = g->fit_mv + g->fit_mptr[c];
  const size_t m = g->fit_mptr[c + 1] - g->fit_mptr[c];
  for (size_t i = 0; i < m; i++) wsum += w[i];
  double *rc = g->fit_rest + 3 * c, *C = g->fit_cov + 9 * c, *inv = g->fit_inv + 9 * c;
  memset(rc, 0, 3 * sizeof(double));
  memset(C, 0, 9 * sizeof(double));
  memset(inv, 0, 9 * sizeof(double));
  g->fit_mu[c] = -1.0;
  if (!(wsum > 0.0)) return;
  for (size_t i = 0; i < m; i++) {
    w[i] /= wsum;
    for (int a = 0; a < 3; a++) rc[a] += w[i] * p->mapped[3 * (size_t)mv[i] + a];
  }
  for (size_t i = 0; i < m; i++) {
    double d[3];
    sat_v3_sub(d, p->mapped + 3 * (size_t)mv[i], rc);
    for (int a = 0; a < 3; a++)
      for (int b = 0; b < 3; b++) C[3 * a + b] += w[i] * d[a] * d[b];
  }
  const double tr = C[0] + C[4] + C[8];
  if (!(tr > 0.0)) return;
  double lam[3], vec[9], Cm[9];
  double mu = FIT_RIDGE * tr;
  if (region) {
    sat_m3_sym_eigen(C, lam, vec);
    mu = lam[2] >= FIT_FLAT * lam[0] ? 0.0 : FIT_FLAT * lam[0];
  }
  memcpy(Cm, C, sizeof Cm);
  for (int a = 0; a < 3; a++) Cm[4 * a] += mu;
  if (sat_m3_inverse(Cm, inv) != 0) return;
  g->fit_mu[c] = mu;
}

/* The clusters of every pair, their members and rest statistics, and each surface entry's cluster
 * weights and placement share (build_surface left each entry's placement weight in b->sdist). */
static sat_status build_fit(build *b, sat_error *err) {
  sat_gradient *g = b->g;
  const sat_gradient_input *in = b->in;
  const size_t n = b->n, K = b->K, S = g->sent_ptr[n];
  sat_status st = SAT_OK;
  size_t maxv = 1;
  for (size_t k = 0; k < K; k++)
    for (size_t j = 0; j < 3 * in->pairs[k].triangle_count; j++)
      if ((size_t)in->pairs[k].triangles[j] + 1 > maxv) maxv = (size_t)in->pairs[k].triangles[j] + 1;
  const size_t CK = K * (FIT_MAX_CLUSTERS + 1) + 1;
  int32_t *local = sat_malloc(K * maxv * sizeof(int32_t) + 1);
  size_t *vptr = sat_calloc(K * maxv + 1, sizeof(size_t)); /* per (pair, source vertex): its clusters */
  int32_t *vmem_c = NULL, *region = sat_malloc(maxv * sizeof(int32_t));
  double *vmem_w = NULL, *area = sat_calloc(maxv, sizeof(double)), *dist = sat_malloc(maxv * sizeof(double));
  int32_t *centre = sat_malloc(FIT_MAX_CLUSTERS * sizeof(int32_t));
  g->fit_cptr = sat_calloc(K + 1, sizeof(size_t));
  g->fit_mptr = sat_calloc(CK + 1, sizeof(size_t));
  g->fit_rest = sat_malloc(3 * CK * sizeof(double));
  g->fit_cov = sat_malloc(9 * CK * sizeof(double));
  g->fit_inv = sat_malloc(9 * CK * sizeof(double));
  g->fit_mu = sat_malloc(CK * sizeof(double));
  g->fit_t = sat_calloc(12 * CK, sizeof(double));
  g->fit_y = sat_malloc(3 * (n ? n : 1) * sizeof(double));
  g->fit_wp = sat_malloc((S ? S : 1) * sizeof(double));
  g->fit_eptr = sat_calloc(S + 1, sizeof(size_t));
  g->fit_rel = sat_calloc(n ? n : 1, sizeof(double));
  g->fit_ye = sat_calloc(3 * (S ? S : 1), sizeof(double));
  g->fit_aw = sat_calloc(S ? S : 1, sizeof(double));
  g->fit_linv = sat_calloc(K * K + 1, sizeof(double));
  g->fit_shift = sat_calloc(6 * K + 1, sizeof(double)); /* the shifts, and the right-hand side */
  g->fit_anchor = sat_calloc(K + 1, 1);
  g->fit_co = sat_calloc(K + 1, sizeof(double));
  size_t mcap = 0, mlen = 0, vcap = 0, vlen = 0;
  if (!local || !vptr || !region || !area || !dist || !centre || !g->fit_cptr || !g->fit_mptr || !g->fit_rest ||
      !g->fit_cov || !g->fit_inv || !g->fit_mu || !g->fit_t || !g->fit_y || !g->fit_wp || !g->fit_eptr || !g->fit_rel ||
      !g->fit_ye || !g->fit_aw || !g->fit_linv || !g->fit_shift || !g->fit_anchor || !g->fit_co)
    goto oom;
  for (size_t i = 0; i < K * maxv; i++) local[i] = -1;
  for (size_t k = 0; k < K; k++) g->fit_co[k] = b->coincide[2 * k];
  size_t clusters = 0;
  for (size_t k = 0; k < K; k++) {
    const sat_gradient_pair *p = &in->pairs[k];
    const double *Y = p->mapped;
    int32_t *loc = local + k * maxv;
    /* the region's vertices (ascending, so that the sampling below is the same for a similar copy)
     * and their areas on the mapped region */
    size_t m = 0;
    double total = 0.0;
    for (size_t v = 0; v < maxv; v++) area[v] = 0.0;
    for (size_t f = 0; f < p->triangle_count; f++) {
      const int32_t *tr = p->triangles + 3 * f;
      double e1[3], e2[3], nn[3];
      sat_v3_sub(e1, Y + 3 * (size_t)tr[1], Y + 3 * (size_t)tr[0]);
      sat_v3_sub(e2, Y + 3 * (size_t)tr[2], Y + 3 * (size_t)tr[0]);
      sat_v3_cross(nn, e1, e2);
      const double a = 0.5 * sat_v3_length(nn);
      for (int c = 0; c < 3; c++) {
        area[tr[c]] += a / 3.0;
        loc[tr[c]] = 0;
      }
      total += a;
    }
    for (size_t v = 0; v < maxv; v++)
      if (loc[v] == 0) {
        loc[v] = (int32_t)m;
        region[m++] = (int32_t)v;
      }
    /* centres: farthest-point sampling from the region's first vertex until every vertex lies within
     * r of one */
    const double r = FIT_SPACING * sqrt(total), rho = FIT_REACH * r;
    size_t nc = 0;
    if (m > 0 && r > 0.0) {
      for (size_t i = 0; i < m; i++) dist[i] = INFINITY;
      size_t next = 0;
      while (nc < FIT_MAX_CLUSTERS) {
        centre[nc++] = region[next];
        const double *x0 = Y + 3 * (size_t)region[next];
        double far = -1.0;
        for (size_t i = 0; i < m; i++) {
          const double d = sat_v3_dist(Y + 3 * (size_t)region[i], x0);
          if (d < dist[i]) dist[i] = d;
          if (dist[i] > far) {
            far = dist[i];
            next = i;
          }
        }
        if (!(far > r)) break;
      }
    }
    /* per region vertex its clusters' weights, normalized (a partition of unity) */
    const size_t c0 = clusters; /* the region's own fit; its clusters follow */
    g->fit_cptr[k] = c0;
    g->fit_cptr[k + 1] = c0 + 1 + nc;
    if (vcap < vlen + m * (nc ? nc : 1)) {
      vcap = 2 * (vlen + m * (nc ? nc : 1));
      int32_t *nc_ = sat_realloc(vmem_c, vcap * sizeof(int32_t));
      if (!nc_) goto oom;
      vmem_c = nc_;
      double *nw_ = sat_realloc(vmem_w, vcap * sizeof(double));
      if (!nw_) goto oom;
      vmem_w = nw_;
    }
    size_t *counts = sat_calloc(nc + 1, sizeof(size_t));
    if (!counts) goto oom;
    for (size_t i = 0; i < m; i++) {
      const size_t v = (size_t)region[i], at = vlen;
      double ws = 0.0;
      for (size_t c = 0; c < nc; c++) {
        const double u = sat_v3_dist(Y + 3 * v, Y + 3 * (size_t)centre[c]) / rho;
        if (!(u < 1.0)) continue;
        const double q = (1.0 - u * u) * (1.0 - u * u);
        vmem_c[vlen] = (int32_t)(c0 + 1 + c);
        vmem_w[vlen++] = q;
        ws += q;
        counts[c]++;
      }
      for (size_t e = at; e < vlen; e++) vmem_w[e] /= ws;
      vptr[k * maxv + v + 1] = vlen - at;
    }
    /* members: the region's fit takes every vertex by its area, a cluster its vertices by area times
     * their weight */
    size_t need = m;
    for (size_t c = 0; c < nc; c++) need += counts[c];
    if (mcap < mlen + need) {
      mcap = 2 * (mlen + need);
      int32_t *a_ = sat_realloc(g->fit_mv, mcap * sizeof(int32_t));
      if (!a_) {
        sat_free(counts);
        goto oom;
      }
      g->fit_mv = a_;
      double *b_ = sat_realloc(g->fit_mw, mcap * sizeof(double));
      if (!b_) {
        sat_free(counts);
        goto oom;
      }
      g->fit_mw = b_;
    }
    g->fit_mptr[c0] = mlen;
    g->fit_mptr[c0 + 1] = mlen + m;
    for (size_t c = 0; c < nc; c++) g->fit_mptr[c0 + 2 + c] = g->fit_mptr[c0 + 1 + c] + counts[c];
    for (size_t i = 0; i < m; i++) {
      g->fit_mv[mlen + i] = region[i];
      g->fit_mw[mlen + i] = area[region[i]];
    }
    for (size_t c = 0; c < nc; c++) counts[c] = 0;
    size_t e = vlen;
    for (size_t i = m; i-- > 0;) e -= vptr[k * maxv + (size_t)region[i] + 1];
    for (size_t i = 0; i < m; i++) {
      const size_t v = (size_t)region[i];
      for (size_t q = 0; q < vptr[k * maxv + v + 1]; q++, e++) {
        const size_t c = (size_t)vmem_c[e] - c0 - 1, at = g->fit_mptr[c0 + 1 + c] + counts[c]++;
        g->fit_mv[at] = (int32_t)v;
        g->fit_mw[at] = area[v] * vmem_w[e];
      }
    }
    sat_free(counts);
    mlen += need;
    for (size_t c = c0; c < c0 + 1 + nc; c++) fit_cluster_rest(g, p, c, c == c0);
    clusters = c0 + 1 + nc;
  }
  /* vptr: counts per (pair, vertex) in pair-major order, as the memberships were written */
  for (size_t i = 0; i < K * maxv; i++) vptr[i + 1] += vptr[i];
  /* each surface entry: its closest point's cluster weights (the corners' by the barycentrics) and
   * its placement share */
  {
    size_t cap = 0, len = 0;
    int32_t *ec = NULL;
    double *eb = NULL;
    int32_t cb[3 * (FIT_MAX_CLUSTERS + 1)];
    double wb[3 * (FIT_MAX_CLUSTERS + 1)];
    for (size_t v = 0; v < n; v++) {
      double psum = 0.0, rel = 0.0;
      for (size_t q = g->sent_ptr[v]; q < g->sent_ptr[v + 1]; q++) psum += b->sdist[q];
      for (size_t q = g->sent_ptr[v]; q < g->sent_ptr[v + 1]; q++) {
        g->fit_wp[q] = psum > 0.0 ? b->sdist[q] / psum : 0.0;
        const size_t k = (size_t)g->sent_pair[q];
        {
          /* reliability: the fit is a guess of the source's motion, surest on the mapped surface */
          const double u = sat_v3_dist(b->X + 3 * v, g->sent_q + 3 * q) / (FIT_NEAR * b->h);
          rel += g->fit_wp[q] * exp(-u * u);
        }
        size_t got = 0;
        double bs = 0.0;
        for (int i = 0; i < 3; i++) {
          const size_t sv = (size_t)g->sent_src[3 * q + i], at = k * maxv + sv;
          const double bi = g->sent_b[3 * q + i];
          if (!(bi > 0.0)) continue;
          for (size_t z = vptr[at]; z < vptr[at + 1]; z++) {
            size_t u = 0;
            while (u < got && cb[u] != vmem_c[z]) u++;
            if (u == got) {
              cb[got] = vmem_c[z];
              wb[got++] = 0.0;
            }
            wb[u] += bi * vmem_w[z];
            bs += bi * vmem_w[z];
          }
        }
        if (!(bs > 0.0)) { /* a region without clusters: its own fit */
          cb[0] = (int32_t)g->fit_cptr[k];
          wb[0] = 1.0;
          got = 1;
          bs = 1.0;
        }
        if (cap < len + got) {
          cap = 2 * (len + got) + 16;
          /* both arrays grow together; on a failure each still holds a valid block to free */
          int32_t *a_ = sat_realloc(ec, cap * sizeof(int32_t));
          if (a_) ec = a_;
          double *b_ = a_ ? sat_realloc(eb, cap * sizeof(double)) : NULL;
          if (b_) eb = b_;
          if (!b_) {
            sat_free(ec);
            sat_free(eb);
            goto oom;
          }
        }
        for (size_t u = 0; u < got; u++) {
          ec[len] = cb[u];
          eb[len++] = wb[u] / bs;
        }
        g->fit_eptr[q + 1] = len;
      }
      g->fit_rel[v] = rel > FIT_REL_MIN ? rel : FIT_REL_MIN;
      if (covered_by_any(in, n, v))
        for (size_t q = g->sent_ptr[v]; q < g->sent_ptr[v + 1]; q++) g->fit_aw[q] = b->vertex_area[v] * g->fit_wp[q];
    }
    g->fit_ec = ec;
    g->fit_eb = eb;
    if (!g->fit_ec) {
      g->fit_ec = sat_malloc(sizeof(int32_t));
      g->fit_eb = sat_malloc(sizeof(double));
      if (!g->fit_ec || !g->fit_eb) goto oom;
    }
  }
  /* the alignment's normal matrix: L_kk = sum_v a_v w_k (1 - w_k) + eps A_k, L_kl = -sum_v a_v w_k w_l
   * over the covered vertices (w their placement shares), inverted once (K is small) */
  if (K) {
    double *L = sat_calloc(2 * K * K, sizeof(double));
    if (!L) goto oom;
    double *Ak = L + K * K; /* first row of the scratch: the pairs' weights */
    for (size_t v = 0; v < n; v++)
      for (size_t q = g->sent_ptr[v]; q < g->sent_ptr[v + 1]; q++) {
        if (!(g->fit_aw[q] > 0.0)) continue;
        const size_t k = (size_t)g->sent_pair[q];
        Ak[k] += g->fit_aw[q];
        for (size_t r = g->sent_ptr[v]; r < g->sent_ptr[v + 1]; r++) {
          const size_t l = (size_t)g->sent_pair[r];
          L[k * K + l] += (k == l ? 1.0 : 0.0) * g->fit_aw[q] - g->fit_aw[q] * g->fit_wp[r];
        }
      }
    /* the gauge, as the MVC path's alignment (anchor-first, align.c): in each group of overlapping
     * pairs the one that places the most area keeps its own motion (t = 0), the others meet it */
    {
      int32_t *comp = sat_malloc(K * sizeof(int32_t));
      if (!comp) {
        sat_free(L);
        goto oom;
      }
      for (size_t k = 0; k < K; k++) comp[k] = (int32_t)k;
      for (int changed = 1; changed;) { /* label propagation: K is small */
        changed = 0;
        for (size_t k = 0; k < K; k++)
          for (size_t l = 0; l < K; l++)
            if (L[k * K + l] != 0.0 && comp[l] < comp[k]) {
              comp[k] = comp[l];
              changed = 1;
            }
      }
      for (size_t k = 0; k < K; k++) {
        size_t best = k;
        for (size_t l = 0; l < K; l++)
          if (comp[l] == comp[k] && (Ak[l] > Ak[best] || (Ak[l] == Ak[best] && l < best))) best = l;
        g->fit_anchor[k] = best == k;
      }
      sat_free(comp);
      for (size_t k = 0; k < K; k++)
        if (g->fit_anchor[k])
          for (size_t l = 0; l < K; l++) L[k * K + l] = k == l ? 1.0 : 0.0;
    }
    /* Gauss-Jordan with partial pivoting into fit_linv */
    double *M = L, *Inv = g->fit_linv;
    for (size_t i = 0; i < K; i++)
      for (size_t j = 0; j < K; j++) Inv[i * K + j] = i == j ? 1.0 : 0.0;
    for (size_t c = 0; c < K; c++) {
      size_t piv = c;
      for (size_t r = c + 1; r < K; r++)
        if (fabs(M[r * K + c]) > fabs(M[piv * K + c])) piv = r;
      if (piv != c)
        for (size_t j = 0; j < K; j++) {
          double t0 = M[c * K + j];
          M[c * K + j] = M[piv * K + j];
          M[piv * K + j] = t0;
          t0 = Inv[c * K + j];
          Inv[c * K + j] = Inv[piv * K + j];
          Inv[piv * K + j] = t0;
        }
      const double d = M[c * K + c];
      for (size_t j = 0; j < K; j++) {
        M[c * K + j] /= d;
        Inv[c * K + j] /= d;
      }
      for (size_t r = 0; r < K; r++) {
        if (r == c || M[r * K + c] == 0.0) continue;
        const double f = M[r * K + c];
        for (size_t j = 0; j < K; j++) {
          M[r * K + j] -= f * M[c * K + j];
          Inv[r * K + j] -= f * Inv[c * K + j];
        }
      }
    }
    sat_free(L);
  }
  goto done;
oom:
  st = sat_fail_oom(err, STAGE);
done:
  sat_free(local);
  sat_free(vptr);
  sat_free(vmem_c);
  sat_free(vmem_w);
  sat_free(region);
  sat_free(area);
  sat_free(dist);
  sat_free(centre);
  return st;
}

/* This frame's fits of every cluster (A then t, 12 doubles) and the fitted positions fit_y. */
static void fit_frame(sat_gradient *g) {
  static const double I3[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  for (size_t k = 0; k < g->pair_count; k++) {
    const sat_gradient_pair *p = &g->pairs[k];
    const double *P = g->frame[p->source], *P0 = p->source_rest, kap = p->length_ratio;
    const double *Ak = g->fit_t + 12 * g->fit_cptr[k];
    for (size_t c = g->fit_cptr[k]; c < g->fit_cptr[k + 1]; c++) {
      double mbar[3] = {0, 0, 0}, X[9] = {0}, A[9];
      const double *rc = g->fit_rest + 3 * c;
      for (size_t q = g->fit_mptr[c]; q < g->fit_mptr[c + 1]; q++) {
        const size_t v = (size_t)g->fit_mv[q];
        const double w = g->fit_mw[q], *R = p->rot_vertex ? p->rot_vertex + 9 * v : p->rotation ? p->rotation : I3;
        double d[3], M[3], o[3];
        sat_v3_sub(d, P + 3 * v, P0 + 3 * v);
        for (int a = 0; a < 3; a++)
          M[a] = p->mapped[3 * v + a] + kap * (R[3 * a] * d[0] + R[3 * a + 1] * d[1] + R[3 * a + 2] * d[2]);
        sat_v3_sub(o, p->mapped + 3 * v, rc);
        for (int a = 0; a < 3; a++) {
          mbar[a] += w * M[a];
          for (int bb = 0; bb < 3; bb++) X[3 * a + bb] += w * M[a] * o[bb];
        }
      }
      const double mu = g->fit_mu[c], *C = g->fit_cov + 9 * c, *inv = g->fit_inv + 9 * c;
      if (mu < 0.0) {
        memcpy(A, c == g->fit_cptr[k] ? I3 : Ak, sizeof A); /* one point: a translation */
      } else {
        /* A = B + (X - B C) (C + mu I)^-1: B the prior (the region's fit, for the region itself the
         * nearest rotation of X; with mu = 0 the prior drops out, A = X C^-1) */
        double B[9], BC[9], D[9];
        if (c == g->fit_cptr[k]) {
          if (mu > 0.0) sat_polar_fast(X, 1, B);
          else memset(B, 0, sizeof B);
        } else {
          memcpy(B, Ak, sizeof B);
        }
        sat_m3_mul(B, C, BC);
        for (int i = 0; i < 9; i++) D[i] = X[i] - BC[i];
        sat_m3_mul(D, inv, A);
        for (int i = 0; i < 9; i++) A[i] += B[i];
      }
      double *T = g->fit_t + 12 * c;
      memcpy(T, A, sizeof A);
      for (int a = 0; a < 3; a++) T[9 + a] = mbar[a] - (A[3 * a] * rc[0] + A[3 * a + 1] * rc[1] + A[3 * a + 2] * rc[2]);
    }
  }
  for (size_t v = 0; v < g->n; v++) {
    const double *x = g->X + 3 * v;
    double y[3] = {0, 0, 0}, ws = 0.0;
    for (size_t e = g->sent_ptr[v]; e < g->sent_ptr[v + 1]; e++) {
      const double wp = g->fit_wp[e];
      if (!(wp > 0.0)) continue;
      /* T(x) = sum_c beta_c (A_c x + t_c) */
      double tx[3] = {0, 0, 0};
      for (size_t z = g->fit_eptr[e]; z < g->fit_eptr[e + 1]; z++) {
        const double *T = g->fit_t + 12 * (size_t)g->fit_ec[z], bz = g->fit_eb[z];
        for (int a = 0; a < 3; a++) tx[a] += bz * (T[3 * a] * x[0] + T[3 * a + 1] * x[1] + T[3 * a + 2] * x[2] + T[9 + a]);
      }
      /* the key scale s scales the displacement, as in (5.1) */
      const double s = g->sent_kappa[e] / g->pairs[g->sent_pair[e]].length_ratio;
      /* a pair whose target coincides with its mapped source (a copy) knows the answer on its surface:
       * there the surface carry q + kappa u + o (surface_range) places it, as the other anchors do */
      const double co = g->fit_co[g->sent_pair[e]];
      for (int a = 0; a < 3; a++) {
        g->fit_ye[3 * e + a] = (1.0 - co) * (x[a] + s * (tx[a] - x[a]));
        if (co > 0.0)
          g->fit_ye[3 * e + a] +=
              co * (g->sent_q[3 * e + a] + g->sent_kappa[e] * g->sent_u[3 * e + a] + g->sent_o[3 * e + a]);
        y[a] += wp * g->fit_ye[3 * e + a];
      }
      ws += wp;
    }
    for (int a = 0; a < 3; a++) g->fit_y[3 * v + a] = ws > 0.0 ? y[a] / ws : x[a];
  }
  /* alignment: the shifts t minimizing sum_v a_v sum_{k,l} w_k w_l |y_k + t_k - y_l - t_l|^2 over the
   * covered vertices, L t = -b with b_k = sum_v a_v w_k (y_k - ybar_v) */
  const size_t K = g->pair_count;
  if (K < 2) return;
  double *bv = g->fit_shift + 3 * K; /* b, then t in fit_shift */
  memset(bv, 0, 3 * K * sizeof(double));
  for (size_t v = 0; v < g->n; v++)
    for (size_t e = g->sent_ptr[v]; e < g->sent_ptr[v + 1]; e++) {
      const double aw = g->fit_aw[e];
      if (!(aw > 0.0)) continue;
      const size_t k = (size_t)g->sent_pair[e];
      for (int a = 0; a < 3; a++) bv[3 * k + a] += aw * (g->fit_ye[3 * e + a] - g->fit_y[3 * v + a]);
    }
  for (size_t k = 0; k < K; k++)
    if (g->fit_anchor[k]) bv[3 * k] = bv[3 * k + 1] = bv[3 * k + 2] = 0.0;
  for (size_t k = 0; k < K; k++)
    for (int a = 0; a < 3; a++) {
      double t = 0.0;
      for (size_t l = 0; l < K; l++) t -= g->fit_linv[k * K + l] * bv[3 * l + a];
      g->fit_shift[3 * k + a] = t;
    }
  for (size_t v = 0; v < g->n; v++) {
    double y[3] = {0, 0, 0}, ws = 0.0;
    for (size_t e = g->sent_ptr[v]; e < g->sent_ptr[v + 1]; e++) {
      const double wp = g->fit_wp[e];
      if (!(wp > 0.0)) continue;
      const size_t k = (size_t)g->sent_pair[e];
      for (int a = 0; a < 3; a++) y[a] += wp * (g->fit_ye[3 * e + a] + g->fit_shift[3 * k + a]);
      ws += wp;
    }
    if (ws > 0.0)
      for (int a = 0; a < 3; a++) g->fit_y[3 * v + a] = y[a] / ws;
  }
}

sat_status sat_gradient_create(const sat_gradient_input *in, sat_gradient **r_gradient, sat_error *err) {
  *r_gradient = NULL;
  const sat_mesh *m = in->rest;
  if (!m || !m->triangles || m->triangle_count == 0)
    return sat_fail(err, SAT_ERROR_ARGUMENT, STAGE, -1, "the gradient-domain transfer needs a triangle-mesh target");
  if (!(in->spacing > 0.0))
    return sat_fail(err, SAT_ERROR_ARGUMENT, STAGE, -1, "the target's mean edge length is %g", in->spacing);
  build b;
  memset(&b, 0, sizeof b);
  b.in = in;
  b.n = m->vertex_count;
  b.F = m->triangle_count;
  b.K = in->pair_count;
  b.X = m->positions;
  b.h = in->spacing;
  b.h2 = b.h * b.h;
  b.g = sat_calloc(1, sizeof *b.g);
  if (!b.g) return sat_fail_oom(err, STAGE);
  sat_status st = build_alloc(&b) == 0 ? SAT_OK : sat_fail_oom(err, STAGE);
  if (st == SAT_OK) st = build_rest(&b, err);
  if (st == SAT_OK) st = memo_begin(&b, err);
  if (st == SAT_OK) st = build_surface(&b, err);
  if (st == SAT_OK) st = build_carried(&b, err);
  if (st == SAT_OK && b.g->anchor == SAT_ANCHOR_FIT) st = build_fit(&b, err);
  if (st == SAT_OK) st = build_used(&b, err);
  if (st == SAT_OK) st = build_entries(&b, err);
  if (st == SAT_OK) st = attach_patches(&b, err);
  if (st == SAT_OK) st = build_smoothing(&b, err);
  if (st == SAT_OK) st = build_factor(&b, err);
  /* the one cleanup path: the scratch always, the handle unless it is returned */
  if (st == SAT_OK)
    *r_gradient = b.g;
  else
    sat_gradient_free(b.g);
  build_free(&b);
  return st;
}

/* ------------------------------------------------------------------------------------------------
 * The automatic scale of the gradient transfer
 * --------------------------------------------------------------------------------------------- */

/* Iterations of the scale fit: each is one closest-point pass; the scale of a tube about its stroke
 * is found in one, the measured cases settle (|ds| < 1e-12 s) within 10. */
#define FIT_ITERATIONS 25
/* Tukey's biweight cut-off of the fit, in target mean edge lengths: a target vertex farther than this
 * from the mapped source surface (a region the source does not have, a part shaped otherwise) does
 * not pull the scale */
#define FIT_CUTOFF 3.0
/* the largest shift of the fit, in target mean edge lengths */
#define FIT_SHIFT 1.0
/* the fit is kept only where the target lies on the fitted surface: the mean biweight over the
 * target ROI at least this (measured: every pair of the remeshed horse 1.00; unlike shapes 0.15 to
 * 0.90, and cat -> lion's fitted scales, e.g. 0.39 -> 0.85, raised its edge distortion from 15.7 % to
 * 17.3 %: there the PCA scale stays) */
#define FIT_MIN_SHARE 0.95
/* ... and it is only pursued where the first closest-point pass, at the PCA scale, already finds the
 * target on the mapped surface for at least this share: a target that lies on its source (a remesh, a
 * retopology) starts there (measured: the remeshed horse's pairs 0.93 to 1.00 at the first pass),
 * while on unlike shapes the first pass gave 0.07 to 0.86 and all 25 passes ended below
 * FIT_MIN_SHARE anyway, the fit discarded after costing 1.6 s of horse -> camel's 3.3 s bind */
#define FIT_START_SHARE 0.9

sat_status sat_gradient_fit_scale(const double *base, const double *dir, const int32_t *triangles,
                                  size_t triangle_count, const double *query, size_t query_count, double spacing,
                                  double *r_scale, double r_shift[3], sat_error *err) {
  const size_t T = triangle_count;
  if (T == 0 || query_count == 0 || !(*r_scale > 0.0) || !(spacing > 0.0)) return SAT_OK;
  /* the mapped positions are affine in the scale, base + s dir, and so is a closest point of fixed
   * barycentrics: each iteration takes the closest points at the current s and solves the
   * weighted least squares sum w |x - c(s)|^2 for s in closed form (point to point, so that the
   * answer is a continuous function of the geometry and a similar copy gets the similar scale) */
  double *mapped = sat_malloc(9 * T * sizeof(double)); /* the three corners of every ROI triangle */
  double *cent = sat_malloc(3 * T * sizeof(double));
  if (!mapped || !cent) {
    sat_free(mapped);
    sat_free(cent);
    return sat_fail_oom(err, STAGE);
  }
  double s = *r_scale, sh[3] = {0.0, 0.0, 0.0}, share = 0.0;
  const double cut = FIT_CUTOFF * spacing, max_shift = FIT_SHIFT * spacing;
  sat_status st = SAT_OK;
  for (int it = 0; it < FIT_ITERATIONS; it++) {
    for (size_t f = 0; f < T; f++)
      for (int c = 0; c < 3; c++) {
        const size_t v = (size_t)triangles[3 * f + c];
        for (int i = 0; i < 3; i++) mapped[9 * f + 3 * c + i] = base[3 * v + i] + s * dir[3 * v + i] + sh[i];
      }
    for (size_t f = 0; f < T; f++)
      for (int i = 0; i < 3; i++)
        cent[3 * f + i] = (mapped[9 * f + i] + mapped[9 * f + 3 + i] + mapped[9 * f + 6 + i]) / 3.0;
    sat_kdtree *tree = NULL;
    st = sat_kdtree_create(cent, T, &tree, err);
    if (st != SAT_OK) break;
    /* weighted sums for min sum w |x - c0 - s cd - t|^2 over (s, t): t = rbar - s cdbar and s from
     * the centred sums */
    double sw = 0.0, scd[3] = {0, 0, 0}, sr[3] = {0, 0, 0}, scc = 0.0, scr = 0.0;
    for (size_t q = 0; q < query_count; q++) {
      const double *x = query + 3 * q;
      int32_t idx[CANDIDATES];
      double d2[CANDIDATES];
      const size_t got = sat_kdtree_knn(tree, x, CANDIDATES, idx, d2);
      double best = INFINITY, bb[3] = {0, 0, 0};
      int32_t bf = -1;
      for (size_t e = 0; e < got; e++) {
        double bc[3];
        const double *m = mapped + 9 * (size_t)idx[e];
        const double dd = closest_on_triangle(x, m, m + 3, m + 6, bc);
        if (dd < best || (dd == best && idx[e] < bf)) {
          best = dd;
          bf = idx[e];
          memcpy(bb, bc, sizeof bb);
        }
      }
      if (bf < 0) continue;
      const double u = sqrt(best) / cut;
      if (!(u < 1.0)) continue;
      const double w = (1.0 - u * u) * (1.0 - u * u);
      double c0[3] = {0, 0, 0}, cd[3] = {0, 0, 0};
      for (int c = 0; c < 3; c++) {
        const size_t v = (size_t)triangles[3 * (size_t)bf + c];
        for (int i = 0; i < 3; i++) {
          c0[i] += bb[c] * base[3 * v + i];
          cd[i] += bb[c] * dir[3 * v + i];
        }
      }
      sw += w;
      for (int i = 0; i < 3; i++) {
        const double r = x[i] - c0[i];
        scd[i] += w * cd[i];
        sr[i] += w * r;
        scc += w * cd[i] * cd[i];
        scr += w * cd[i] * r;
      }
    }
    sat_kdtree_free(tree);
    share = sw / (double)query_count;
    if (!(sw > 0.0)) break;
    if (it == 0 && share < FIT_START_SHARE) break;
    const double den = scc - sat_v3_dot(scd, scd) / sw, num = scr - sat_v3_dot(scd, sr) / sw;
    if (!(den > 0.0)) break;
    const double next = num / den;
    /* a fit that would turn the map inside out or blow it up keeps the scale it has */
    if (!(next > 0.25 * s) || !(next < 4.0 * s) || !isfinite(next)) break;
    double t[3];
    for (int i = 0; i < 3; i++) t[i] = (sr[i] - next * scd[i]) / sw;
    /* the shift only takes up the two meshes' small differences: along a tube it is free, and it must
     * not slide a part along its stroke */
    const double tl = sat_v3_length(t);
    if (tl > max_shift)
      for (int i = 0; i < 3; i++) t[i] *= max_shift / tl;
    double dt[3];
    sat_v3_sub(dt, t, sh);
    const double ds = fabs(next - s);
    s = next;
    memcpy(sh, t, sizeof sh);
    if (ds <= 1e-12 * s && sat_v3_length(dt) <= 1e-12 * spacing) break;
  }
  sat_free(mapped);
  sat_free(cent);
  /* share is that of the last closest-point pass (at the scale and shift before its update) */
  if (st == SAT_OK && share >= FIT_MIN_SHARE) {
    *r_scale = s;
    memcpy(r_shift, sh, sizeof sh);
  }
  return st;
}

/* ------------------------------------------------------------------------------------------------
 * The local correction of the map where the target lies on its mapped source
 * --------------------------------------------------------------------------------------------- */

/* Knots of the offset field: one every OFFSET_STEP target mean edge lengths along the stroke (at
 * least 2, at most OFFSET_KNOTS_MAX) */
#define OFFSET_STEP 2.0
#define OFFSET_KNOTS_MAX 256
/* closest-point distances within this many spacings of the nearest count as a tie */
#define OFFSET_TIE 1e-8
/* Gauss-Newton passes (each one closest-point pass, and one more for the share at the end; a fixed
 * count, so that a similar copy takes the same passes: the remeshed horse's pairs settle in 3) */
#define OFFSET_ITERATIONS 8
/* a target vertex farther than this (in spacings) from the mapped surface does not pull the field */
#define OFFSET_CUTOFF 0.5
/* smoothness (second differences of neighbouring knots) and the pull toward the stroke-given map
 * (0), both relative to the mean data weight of a knot */
#define OFFSET_SMOOTH 1.0
#define OFFSET_TIKHONOV 1e-3
/* weight of the tangential residual against the normal one (point-to-plane plus a little
 * point-to-point: same fixed points, and a definite step where the surface is flat) */
#define OFFSET_TANGENTIAL 0.01

/* Solve A x = b for the offset fit's symmetric positive definite A (N x N, row-major, overwritten by
 * its Cholesky factor L), whose nonzeros lie within bw of the diagonal but for the last row and column
 * (the scale): an arrow, so that L keeps that pattern and the solve costs O(N bw^2), not O(N^3).
 * Returns 0, or -1 when A is not positive definite. */
static int arrow_cholesky_solve(double *A, size_t N, size_t bw, double *b) {
  const size_t last = N - 1;
  for (size_t j = 0; j < N; j++) {
    const size_t j0 = j == last || j < bw ? 0 : j - bw; /* L[j][k] = 0 for k < j0 */
    double d = A[j * N + j];
    for (size_t k = j0; k < j; k++) d -= A[j * N + k] * A[j * N + k];
    if (!(d > 0.0)) return -1;
    d = sqrt(d);
    A[j * N + j] = d;
    const size_t i1 = j + bw < last ? j + bw : last - 1; /* the band below j, then the last row */
    for (size_t i = j + 1; i <= last; i = i < i1 ? i + 1 : (i == last ? last + 1 : last)) {
      const size_t i0 = i == last ? j0 : (i < bw ? 0 : i - bw);
      double s = A[i * N + j];
      for (size_t k = i0 > j0 ? i0 : j0; k < j; k++) s -= A[i * N + k] * A[j * N + k];
      A[i * N + j] = s / d;
    }
  }
  for (size_t i = 0; i < N; i++) { /* L y = b */
    const size_t i0 = i == last || i < bw ? 0 : i - bw;
    double s = b[i];
    for (size_t k = i0; k < i; k++) s -= A[i * N + k] * b[k];
    b[i] = s / A[i * N + i];
  }
  for (size_t i = N; i-- > 0;) { /* L^T x = y: column i of L below the diagonal, band and last row */
    double s = b[i];
    const size_t k1 = i + bw < last ? i + bw : last - 1;
    for (size_t k = i + 1; k <= k1 && k < last; k++) s -= A[k * N + i] * b[k];
    if (i < last) s -= A[last * N + i] * b[last];
    b[i] = s / A[i * N + i];
  }
  return 0;
}

/* the two knots of a normalized arc length and the second's weight */
static void knot_of(double l, size_t M, size_t *r_i, double *r_f) {
  const double x = fmin(1.0, fmax(0.0, isfinite(l) ? l : 0.0)) * (double)(M - 1);
  size_t i = (size_t)floor(x);
  if (i > M - 2) i = M - 2;
  *r_i = i;
  *r_f = x - (double)i;
}

sat_status sat_gradient_fit_offsets(const double *base, const double *dir, const double *source_l,
                                    const int32_t *triangles, size_t triangle_count, const double *query,
                                    size_t query_count, double spacing, double line_length, double *r_scale,
                                    const double shift[3], double *r_offset, sat_error *err) {
  const size_t T = triangle_count;
  if (T == 0 || query_count == 0 || !(*r_scale > 0.0) || !(spacing > 0.0) || !(line_length > 0.0)) return SAT_OK;
  double mknots = floor(line_length / (OFFSET_STEP * spacing) + 0.5) + 1.0;
  const size_t M = mknots < 2.0 ? 2 : mknots > OFFSET_KNOTS_MAX ? OFFSET_KNOTS_MAX : (size_t)mknots;
  const size_t N = 3 * M + 1; /* the knots' offsets, then the scale */
  double *mapped = sat_malloc(9 * T * sizeof(double));
  double *cent = sat_malloc(3 * T * sizeof(double));
  double *o = sat_calloc(3 * M, sizeof(double));
  double *A = sat_malloc(N * N * sizeof(double));
  double *rhs = sat_malloc(N * sizeof(double));
  if (!mapped || !cent || !o || !A || !rhs) {
    sat_free(mapped);
    sat_free(cent);
    sat_free(o);
    sat_free(A);
    sat_free(rhs);
    return sat_fail_oom(err, STAGE);
  }
  double s = *r_scale, share = 0.0;
  const double cut = OFFSET_CUTOFF * spacing, max_offset = FIT_SHIFT * spacing;
  sat_status st = SAT_OK;
  int solved = 0;
  for (int it = 0; it <= OFFSET_ITERATIONS; it++) {
    for (size_t f = 0; f < T; f++)
      for (int c = 0; c < 3; c++) {
        const size_t v = (size_t)triangles[3 * f + c];
        size_t ki;
        double kf;
        knot_of(source_l[v], M, &ki, &kf);
        for (int i = 0; i < 3; i++)
          mapped[9 * f + 3 * c + i] = base[3 * v + i] + s * dir[3 * v + i] + shift[i] + (1.0 - kf) * o[3 * ki + i] +
                                      kf * o[3 * (ki + 1) + i];
      }
    for (size_t f = 0; f < T; f++)
      for (int i = 0; i < 3; i++)
        cent[3 * f + i] = (mapped[9 * f + i] + mapped[9 * f + 3 + i] + mapped[9 * f + 6 + i]) / 3.0;
    sat_kdtree *tree = NULL;
    st = sat_kdtree_create(cent, T, &tree, err);
    if (st != SAT_OK) break;
    memset(A, 0, N * N * sizeof(double));
    memset(rhs, 0, N * sizeof(double));
    double sw = 0.0, sk = 0.0;
    for (size_t q = 0; q < query_count; q++) {
      const double *x = query + 3 * q;
      int32_t idx[CANDIDATES];
      double d2[CANDIDATES];
      const size_t got = sat_kdtree_knn(tree, x, CANDIDATES, idx, d2);
      double best = INFINITY, bb[3] = {0, 0, 0}, dd[CANDIDATES], bc[3 * CANDIDATES];
      int32_t bf = -1;
      for (size_t e = 0; e < got; e++) {
        const double *m = mapped + 9 * (size_t)idx[e];
        dd[e] = closest_on_triangle(x, m, m + 3, m + 6, bc + 3 * e);
        best = fmin(best, dd[e]);
      }
      /* the lowest index among the (near-)ties: two triangles meeting at the closest point give it
       * at distances equal up to rounding, and their normals differ, so that the step would depend
       * on the rounding (a similar copy took the other triangle: 2e-7 apart on the remeshed horse) */
      const double tie = best * (1.0 + TIE_RELATIVE) + (OFFSET_TIE * spacing) * (OFFSET_TIE * spacing);
      for (size_t e = 0; e < got; e++)
        if (dd[e] <= tie && (bf < 0 || idx[e] < bf)) {
          bf = idx[e];
          memcpy(bb, bc + 3 * e, sizeof bb);
        }
      if (bf < 0) continue;
      best = dd[0];
      for (size_t e = 0; e < got; e++)
        if (idx[e] == bf) best = dd[e];
      /* the share as sat_gradient_fit_scale counts it, the pull by the tighter cut-off */
      const double uk = sqrt(best) / (FIT_CUTOFF * spacing);
      if (uk < 1.0) sk += (1.0 - uk * uk) * (1.0 - uk * uk);
      const double u = sqrt(best) / cut;
      if (!(u < 1.0)) continue;
      const double w = (1.0 - u * u) * (1.0 - u * u);
      const double *m = mapped + 9 * (size_t)bf;
      /* the triangle's own normal: at a crease (an armpit) the blend of vertex normals is that of two
       * sides and measured the misfit worse (the remeshed horse's worst vertex 0.097 % against
       * 0.083 %) */
      double nrm[3], r[3], cd[3] = {0, 0, 0}, lq = 0.0;
      unit_normal(m, m + 3, m + 6, nrm);
      for (int i = 0; i < 3; i++) r[i] = x[i] - (bb[0] * m[i] + bb[1] * m[3 + i] + bb[2] * m[6 + i]);
      for (int c = 0; c < 3; c++) {
        const size_t v = (size_t)triangles[3 * (size_t)bf + c];
        lq += bb[c] * source_l[v];
        for (int i = 0; i < 3; i++) cd[i] += bb[c] * dir[3 * v + i];
      }
      size_t ki;
      double kf;
      knot_of(lq, M, &ki, &kf);
      /* P = n n^T + tau I; the residual's Jacobian: d/d o_ki = (1 - kf) I, d/d o_ki+1 = kf I, d/ds = cd */
      double P[9];
      for (int a = 0; a < 3; a++)
        for (int c = 0; c < 3; c++) P[3 * a + c] = w * (nrm[a] * nrm[c] + (a == c ? OFFSET_TANGENTIAL : 0.0));
      const size_t col[2] = {3 * ki, 3 * (ki + 1)};
      const double cw[2] = {1.0 - kf, kf};
      double Pr[3], Pcd[3];
      for (int a = 0; a < 3; a++) {
        Pr[a] = P[3 * a] * r[0] + P[3 * a + 1] * r[1] + P[3 * a + 2] * r[2];
        Pcd[a] = P[3 * a] * cd[0] + P[3 * a + 1] * cd[1] + P[3 * a + 2] * cd[2];
      }
      for (int p1 = 0; p1 < 2; p1++) {
        for (int a = 0; a < 3; a++) {
          rhs[col[p1] + a] += cw[p1] * Pr[a];
          for (int p2 = 0; p2 < 2; p2++)
            for (int c = 0; c < 3; c++) A[(col[p1] + a) * N + col[p2] + c] += cw[p1] * cw[p2] * P[3 * a + c];
          A[(col[p1] + a) * N + N - 1] += cw[p1] * Pcd[a];
          A[(N - 1) * N + col[p1] + a] += cw[p1] * Pcd[a];
        }
      }
      A[(N - 1) * N + N - 1] += sat_v3_dot(cd, Pcd);
      rhs[N - 1] += sat_v3_dot(cd, Pr);
      sw += w;
    }
    sat_kdtree_free(tree);
    share = sk / (double)query_count;
    if (it == OFFSET_ITERATIONS || !(sw > 0.0) || share < FIT_MIN_SHARE) break;
    /* the regularization, on the field o + delta: smooth second differences, a weak pull to 0 */
    const double knot_mass = sw / (double)M;
    for (size_t k = 0; k < M; k++)
      for (int a = 0; a < 3; a++) {
        A[(3 * k + a) * N + 3 * k + a] += OFFSET_TIKHONOV * knot_mass;
        rhs[3 * k + a] -= OFFSET_TIKHONOV * knot_mass * o[3 * k + a];
      }
    for (size_t k = 1; k + 1 < M; k++) {
      const size_t js[3] = {k - 1, k, k + 1};
      const double cs[3] = {1.0, -2.0, 1.0};
      for (int a = 0; a < 3; a++) {
        double dd = 0.0;
        for (int p1 = 0; p1 < 3; p1++) dd += cs[p1] * o[3 * js[p1] + a];
        for (int p1 = 0; p1 < 3; p1++) {
          rhs[3 * js[p1] + a] -= OFFSET_SMOOTH * knot_mass * cs[p1] * dd;
          for (int p2 = 0; p2 < 3; p2++)
            A[(3 * js[p1] + a) * N + 3 * js[p2] + a] += OFFSET_SMOOTH * knot_mass * cs[p1] * cs[p2];
        }
      }
    }
    A[(N - 1) * N + N - 1] *= 1.0 + 1e-12;
    if (arrow_cholesky_solve(A, N, 3 * 2 + 2, rhs) != 0) break; /* knots k .. k + 2 couple */
    /* a fit that would blow the map up or shrink it keeps the state it has */
    const double ns = s + rhs[N - 1];
    if (!(ns > 0.5 * *r_scale) || !(ns < 2.0 * *r_scale)) break;
    s = ns;
    for (size_t k = 0; k < M; k++) {
      for (int a = 0; a < 3; a++) o[3 * k + a] += rhs[3 * k + a];
      const double ol = sat_v3_length(o + 3 * k);
      if (ol > max_offset)
        for (int a = 0; a < 3; a++) o[3 * k + a] *= max_offset / ol;
    }
    solved = 1;
  }
  if (st == SAT_OK && solved && share >= FIT_MIN_SHARE) {
    *r_scale = s;
    for (size_t f = 0; f < T; f++)
      for (int c = 0; c < 3; c++) {
        const size_t v = (size_t)triangles[3 * f + c];
        size_t ki;
        double kf;
        knot_of(source_l[v], M, &ki, &kf);
        for (int i = 0; i < 3; i++) r_offset[3 * v + i] = (1.0 - kf) * o[3 * ki + i] + kf * o[3 * (ki + 1) + i];
      }
  }
  sat_free(mapped);
  sat_free(cent);
  sat_free(o);
  sat_free(A);
  sat_free(rhs);
  return st;
}

/* ------------------------------------------------------------------------------------------------
 * Per frame
 * --------------------------------------------------------------------------------------------- */

/* M = R (V~ V^-1) R^T of source triangle sr in frame P (I for a zero-area rest triangle, vinv = 0). */
static void carried_source_gradient(const double *P, const int32_t *sr, const double *vinv, const double *R,
                                    double M[9]) {
  double V[9], S[9], RS[9], Rt[9];
  if (vinv[0] == 0.0 && vinv[4] == 0.0 && vinv[8] == 0.0 && vinv[1] == 0.0 && vinv[2] == 0.0) {
    for (int i = 0; i < 9; i++) M[i] = (i % 4) == 0 ? 1.0 : 0.0;
    return;
  }
  if (!edge_frame(P + 3 * (size_t)sr[0], P + 3 * (size_t)sr[1], P + 3 * (size_t)sr[2], V)) {
    /* collapsed in this frame: its in-plane part only (the normal column left 0) */
    double e1[3], e2[3];
    sat_v3_sub(e1, P + 3 * (size_t)sr[1], P + 3 * (size_t)sr[0]);
    sat_v3_sub(e2, P + 3 * (size_t)sr[2], P + 3 * (size_t)sr[0]);
    for (int i = 0; i < 3; i++) {
      V[3 * i] = e1[i];
      V[3 * i + 1] = e2[i];
      V[3 * i + 2] = 0.0;
    }
  }
  sat_m3_mul(V, vinv, S);
  sat_m3_mul(R, S, RS);
  sat_m3_transpose(R, Rt);
  sat_m3_mul(RS, Rt, M);
}

/* M = Q P, the polar decomposition that blend_range needs, written as Q then P = Q^T M. */
static void polar_split(const double M[9], double r_q[9], double r_p[9]) {
  double qt[9];
  sat_polar_fast(M, 0, r_q);
  sat_m3_transpose(r_q, qt);
  sat_m3_mul(qt, M, r_p);
}

/* M = R (V~ V^-1) R^T for the used triangles [begin, end) of all pairs (one index over the pairs'
 * used ranges), and the polar factors of those that a blend needs (bit-identical to factoring M in
 * blend_range, where each used triangle was factored once per entry that read it: 93k factorings
 * a frame for 18.7k used triangles, horse -> camel with 30 pairs). */
static void source_range(void *user, size_t begin, size_t end, int thread) {
  (void)thread;
  sat_gradient *g = user;
  size_t k = 0;
  while (k + 1 < g->pair_count && g->used_ptr[k + 1] <= begin) k++;
  for (size_t u = begin; u < end; u++) {
    while (g->used_ptr[k + 1] <= u) k++;
    const sat_gradient_pair *p = &g->pairs[k];
    carried_source_gradient(g->frame[p->source], p->triangles + 3 * (size_t)g->used_tri[u], g->used_vinv + 9 * u,
                            g->used_rot + 9 * u, g->used_m + 9 * u);
    if (g->used_need[u]) polar_split(g->used_m + 9 * u, g->used_qp + 18 * u, g->used_qp + 18 * u + 9);
  }
}

/* Carried displacements u = R (sum b_i dP_i) of the surface entries [begin, end) (unscaled). The
 * vertex's offset X - q from the surface is carried unrotated: where a pair's target coincides with
 * its mapped source the offset is the map's error, not geometry (measured: carrying it with the
 * triangle's gradient raised the remeshed self-transfer's mean error from 0.009 % to 0.015 %). */
static void surface_range(void *user, size_t begin, size_t end, int thread) {
  (void)thread;
  sat_gradient *g = user;
  for (size_t e = begin; e < end; e++) {
    const sat_gradient_pair *p = &g->pairs[g->sent_pair[e]];
    const double *P = g->frame[p->source], *P0 = p->source_rest;
    const int32_t *sr = g->sent_src + 3 * e;
    const double *b = g->sent_b + 3 * e, *R = g->sent_rot + 9 * e;
    double d[3] = {0, 0, 0};
    for (int c = 0; c < 3; c++)
      for (int i = 0; i < 3; i++) d[i] += b[c] * (P[3 * (size_t)sr[c] + i] - P0[3 * (size_t)sr[c] + i]);
    double *u = g->sent_u + 3 * e;
    for (int i = 0; i < 3; i++) u[i] = R[3 * i] * d[0] + R[3 * i + 1] * d[1] + R[3 * i + 2] * d[2];
    /* the offset turned with the source triangle's frame, o = R F~ c (F~ = F at rest: o = X - q) */
    double F[9], w[3];
    const double *c = g->sent_c + 3 * e;
    if (!local_frame(P + 3 * (size_t)sr[0], P + 3 * (size_t)sr[1], P + 3 * (size_t)sr[2], F))
      local_frame(P0 + 3 * (size_t)sr[0], P0 + 3 * (size_t)sr[1], P0 + 3 * (size_t)sr[2], F);
    for (int i = 0; i < 3; i++) w[i] = F[3 * i] * c[0] + F[3 * i + 1] * c[1] + F[3 * i + 2] * c[2];
    double *o = g->sent_o + 3 * e;
    for (int i = 0; i < 3; i++) o[i] = R[3 * i] * w[0] + R[3 * i + 1] * w[1] + R[3 * i + 2] * w[2];
  }
}

/* The gradient of a carried triangle: its corners q_i moved by s0 s times their carried displacements
 * (the mapped rest is the source's scaled by s0, so its motion scales alike and the gradient is
 * R S R^T whatever s0 is). */
static void carried_gradient(const sat_gradient *g, size_t c, double r_m[9]) {
  const int32_t *cs = g->car_sent + 3 * c;
  double p[3][3], V[9];
  for (int i = 0; i < 3; i++)
    for (int a = 0; a < 3; a++)
      p[i][a] = g->sent_q[3 * (size_t)cs[i] + a] + g->sent_gscale[cs[i]] * g->sent_u[3 * (size_t)cs[i] + a];
  if (!edge_frame(p[0], p[1], p[2], V)) {
    for (int a = 0; a < 3; a++) {
      V[3 * a] = p[1][a] - p[0][a];
      V[3 * a + 1] = p[2][a] - p[0][a];
      V[3 * a + 2] = 0.0;
    }
  }
  sat_m3_mul(V, g->car_qinv + 9 * c, r_m);
}

static void entry_gradient(const sat_gradient *g, size_t e, double r_m[9]) {
  const int32_t ref = g->ent_ref[e];
  if (ref >= 0) {
    if (g->epat_ptr && g->epat_ptr[e + 1] > g->epat_ptr[e]) {
      memset(r_m, 0, 9 * sizeof(double));
      for (size_t q = g->epat_ptr[e]; q < g->epat_ptr[e + 1]; q++) {
        const double w = g->epat_w[q], *M = g->used_m + 9 * (size_t)g->epat_ref[q];
        for (int i = 0; i < 9; i++) r_m[i] += w * M[i];
      }
    } else {
      memcpy(r_m, g->used_m + 9 * (size_t)ref, 9 * sizeof(double));
    }
    if (g->ent_motion[e] != 1.0) scale_motion(r_m, g->ent_motion[e]);
  } else {
    carried_gradient(g, (size_t)(-1 - ref), r_m); /* the key scale is in the carried displacements */
  }
}

/* Blended T_j for target triangles [begin, end). */
static void blend_range(void *user, size_t begin, size_t end, int thread) {
  (void)thread;
  sat_gradient *g = user;
  for (size_t j = begin; j < end; j++) {
    double *T = g->target_grad + 9 * j;
    const size_t e0 = g->ent_ptr[j], e1 = g->ent_ptr[j + 1];
    if (e0 == e1) {
      for (int i = 0; i < 9; i++) T[i] = (i % 4) == 0 ? 1.0 : 0.0;
      continue;
    }
    if (e1 - e0 == 1) {
      entry_gradient(g, e0, T);
      continue;
    }
    /* rotations and stretches blended apart: Q = polar(sum w Q_k), P = sum w P_k / sum w */
    double qs[9] = {0}, ps[9] = {0}, wsum = 0.0;
    for (size_t e = e0; e < e1; e++) {
      double qp[18];
      const double *q = qp, *p = qp + 9;
      if (g->ent_ref[e] >= 0 && g->ent_motion[e] == 1.0 && !(g->epat_ptr && g->epat_ptr[e + 1] > g->epat_ptr[e])) {
        q = g->used_qp + 18 * (size_t)g->ent_ref[e]; /* factored once this frame (source_range) */
        p = q + 9;
      } else {
        double M[9];
        entry_gradient(g, e, M);
        polar_split(M, qp, qp + 9);
      }
      const double w = g->ent_w[e];
      for (int i = 0; i < 9; i++) {
        qs[i] += w * q[i];
        ps[i] += w * p[i];
      }
      wsum += w;
    }
    double q[9];
    sat_polar_fast(qs, 0, q);
    for (int i = 0; i < 9; i++) ps[i] /= wsum;
    sat_m3_mul(q, ps, T);
  }
}

/* Entries below which a second thread costs more than it saves. */
#define GRADIENT_MIN_WORK 20000
/* Used source triangles below which a second thread costs more than it saves (each is a 3 x 3
 * gradient and, for most, a polar decomposition: about 0.3 us, against about 50 us to start a thread) */
#define SOURCE_MIN_WORK 2000
/* Items per block of the interleaved loops: small enough to even out, large enough to stream */
#define FRAME_BLOCK 512

/* One pass of the low-pass over the smoothed triangles [begin, end): each one's gradient the weighted
 * mean of its own and its neighbours', from smo_from into smo_to. Linear, so
 * that a field that is one rotation throughout stays that rotation, and a similar copy of the input
 * (R T R^T everywhere, areas scaled alike) gets the similar field. */
static void smooth_range(void *user, size_t begin, size_t end, int thread) {
  (void)thread;
  sat_gradient *g = user;
  for (size_t i = begin; i < end; i++) {
    double o[9] = {0};
    for (size_t q = g->smo_ptr[i]; q < g->smo_ptr[i + 1]; q++) {
      const double w = g->smo_w[q], *T = g->smo_from + 9 * (size_t)g->smo_nb[q];
      for (int c = 0; c < 9; c++) o[c] += w * T[c];
    }
    memcpy(g->smo_to + 9 * (size_t)g->smo_tri[i], o, sizeof o);
  }
}

/* SMOOTH_PASSES passes of the low-pass (build_smoothing) over this frame's blended gradients. */
static void smooth_gradients(sat_gradient *g) {
  const size_t S = g->smooth_count;
  if (S == 0) return;
  /* the passes alternate between the two buffers; an odd count copies the last result back */
  for (int pass = 0; pass < SMOOTH_PASSES; pass++) {
    g->smo_from = pass % 2 ? g->smo_tmp : g->target_grad;
    g->smo_to = pass % 2 ? g->target_grad : g->smo_tmp;
    sat_parallel_for(S, S >= GRADIENT_MIN_WORK ? g->threads : 1, smooth_range, g);
  }
  if (SMOOTH_PASSES % 2)
    for (size_t i = 0; i < S; i++)
      memcpy(g->target_grad + 9 * (size_t)g->smo_tri[i], g->smo_tmp + 9 * (size_t)g->smo_tri[i], 9 * sizeof(double));
}


/* The first frame's one-time set-up: which used triangles a blend of several entries reads with
 * the motion unscaled (those are factored once in source_range), and room for their factors.
 * Returns 0, or -1 when out of memory. */
static int frame_cache(sat_gradient *g) {
  const size_t U = g->used_ptr[g->pair_count];
  g->used_need = sat_calloc(U ? U : 1, 1);
  g->used_qp = sat_malloc(18 * (U ? U : 1) * sizeof(double));
  if (!g->used_need || !g->used_qp) {
    sat_free(g->used_need);
    sat_free(g->used_qp);
    g->used_need = NULL;
    g->used_qp = NULL;
    return -1;
  }
  for (size_t j = 0; j < g->tri_count; j++) {
    if (g->ent_ptr[j + 1] - g->ent_ptr[j] < 2) continue;
    for (size_t e = g->ent_ptr[j]; e < g->ent_ptr[j + 1]; e++)
      if (g->ent_ref[e] >= 0 && g->ent_motion[e] == 1.0 && !(g->epat_ptr && g->epat_ptr[e + 1] > g->epat_ptr[e]))
        g->used_need[g->ent_ref[e]] = 1;
  }
  return 0;
}

sat_status sat_gradient_solve(sat_gradient *g, const double *const *source_positions, const double *data_positions,
                              double *r_x, sat_error *err) {
  if (!g->used_need && frame_cache(g) != 0) return sat_fail_oom(err, STAGE);
  g->frame = source_positions;
  /* dealt out in blocks: the used triangles that need their polar factors, and the target triangles
   * blended from several pairs, cluster along the index (counted, horse -> camel, 8 pairs: the two
   * contiguous halves held 5638 / 1995 of the blend's polar decompositions and 186 / 810 of the
   * source's, blocks of 512 dealt in turn 4350 / 3283 and 499 / 497; 30 pairs: 69283 / 62875 and
   * 67120 / 65038) */
  const size_t U = g->used_ptr[g->pair_count];
  sat_parallel_for_interleaved(U, FRAME_BLOCK, U >= SOURCE_MIN_WORK ? g->threads : 1, source_range, g);
  const size_t n = g->n, S = g->sent_ptr[n];
  sat_parallel_for(S, S >= GRADIENT_MIN_WORK ? g->threads : 1, surface_range, g);
  sat_parallel_for_interleaved(g->tri_count, FRAME_BLOCK, g->tri_count >= GRADIENT_MIN_WORK ? g->threads : 1,
                               blend_range, g);
  smooth_gradients(g);
  /* the placement positions: the caller's MVC ones, or this frame's fitted ones */
  const double *place = data_positions;
  if (g->anchor == SAT_ANCHOR_FIT) {
    fit_frame(g);
    place = g->fit_y;
  }
  /* right-hand side sum_j a_j G_j^T t_j + D y, coordinate c in rhs[c n ..] */
  for (size_t v = 0; v < n; v++) {
    /* y = sum_e w_e (q_e + kappa_e u_e + o_e): the vertex carried along with its closest points, its
     * offset from each turned with the source triangle there (sum_e w_e = 1 where D > 0) */
    double ys[3] = {0.0, 0.0, 0.0};
    for (size_t e = g->sent_ptr[v]; e < g->sent_ptr[v + 1]; e++)
      for (int c = 0; c < 3; c++)
        ys[c] += g->sent_w[e] * (g->sent_q[3 * e + c] + g->sent_kappa[e] * g->sent_u[3 * e + c] + g->sent_o[3 * e + c]);
    if (g->rest_pin && g->rest_pin[v]) memcpy(ys, g->X + 3 * v, sizeof ys); /* fill "rest" */
    for (int c = 0; c < 3; c++) g->rhs[c * n + v] = g->data_surface[v] * ys[c];
    if (g->data_mvc)
      for (int c = 0; c < 3; c++) g->rhs[c * n + v] += g->data_mvc[v] * place[3 * v + c];
  }
  for (size_t j = 0; j < g->tri_count; j++) {
    const double a = g->area[j];
    if (!(a > 0.0)) continue;
    const int32_t *tr = g->tris + 3 * j;
    const double *gj = g->grad + 9 * j, *T = g->target_grad + 9 * j;
    for (int q = 0; q < 3; q++) {
      const double *gq = gj + 3 * q;
      for (int c = 0; c < 3; c++) g->rhs[c * n + (size_t)tr[q]] += a * sat_v3_dot(gq, T + 3 * c);
    }
  }
  sat_status st = sat_factor_solve(g->factor, g->rhs, g->x, 3, err);
  if (st != SAT_OK) return st;
  for (size_t v = 0; v < n; v++)
    for (int c = 0; c < 3; c++) r_x[3 * v + c] = g->x[c * n + v];
  return SAT_OK;
}

size_t sat_gradient_matrix_nonzeros(const sat_gradient *g) { return g ? g->matrix_nonzeros : 0; }
size_t sat_gradient_incompatible(const sat_gradient *g) { return g ? g->incompatible : 0; }
size_t sat_gradient_uncovered(const sat_gradient *g) { return g ? g->uncovered : 0; }
size_t sat_gradient_carried(const sat_gradient *g) { return g ? g->carried_count : 0; }
size_t sat_gradient_reused(const sat_gradient *g) { return g ? g->reused : 0; }
int sat_gradient_factor_reused(const sat_gradient *g) { return g ? g->factor_borrowed : 0; }
void sat_gradient_adopt(sat_gradient *g, sat_gradient *previous) {
  if (!g || !g->factor_borrowed || !previous || previous->factor != g->factor) return;
  previous->factor = NULL;
  g->factor_borrowed = 0;
}
const double *sat_gradient_target_gradients(const sat_gradient *g) { return g ? g->target_grad : NULL; }
const double *sat_gradient_data_weights(const sat_gradient *g, int which) {
  return g ? (which ? g->data_mvc : g->data_surface) : NULL;
}

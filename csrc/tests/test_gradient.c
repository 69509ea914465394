/* test_gradient.c — the gradient-domain transfer (gradient.c, SPEC §11.1) on closed tubes built in code:
 *  - a static source gives the rest; a rigid and an affine source motion are reproduced exactly on
 *    the same mesh, and a rigid one on a different tessellation of the same surface;
 *  - every target triangle's gradient is bounded by the source's largest (blending two pairs does
 *    not grow it), on a target of another shape;
 *  - the factorization is made once: frames evaluated in any order give identical bits;
 *  - similarity invariance: target and target sketch under a similarity (pair rotation given) give
 *    the similar output to 1e-9 relative;
 *  - a point-cloud target keeps the MVC path and says so; bad gradient options are refused. */
#include "check.h"
#include "sat_internal.h"

#include <math.h>
#include <string.h>

#define PI 3.14159265358979323846

/* A closed tube along y: `rings` rings of `around` vertices from y = 0 to y = height, radius r,
 * plus a centre vertex on each cap; outward triangles. With `every` > 1 the ring vertices are those
 * of a tube with around * every, so the surface points coincide with that finer tube's vertices. */
typedef struct tube {
  double *pos;
  int32_t *tri;
  size_t nv, nt;
} tube;

static tube make_tube(size_t rings, size_t around, double r, double height) {
  tube t;
  t.nv = rings * around + 2;
  t.nt = 2 * (rings - 1) * around + 2 * around;
  t.pos = malloc(3 * t.nv * sizeof(double));
  t.tri = malloc(3 * t.nt * sizeof(int32_t));
  for (size_t i = 0; i < rings; i++)
    for (size_t j = 0; j < around; j++) {
      const double a = 2.0 * PI * (double)j / (double)around;
      double *p = t.pos + 3 * (i * around + j);
      p[0] = r * cos(a);
      p[1] = height * (double)i / (double)(rings - 1);
      p[2] = -r * sin(a);
    }
  const size_t bottom = rings * around, top = bottom + 1;
  memset(t.pos + 3 * bottom, 0, 3 * sizeof(double));
  t.pos[3 * top] = 0.0;
  t.pos[3 * top + 1] = height;
  t.pos[3 * top + 2] = 0.0;
  size_t f = 0;
  for (size_t i = 0; i + 1 < rings; i++)
    for (size_t j = 0; j < around; j++) {
      const int32_t a = (int32_t)(i * around + j), b = (int32_t)(i * around + (j + 1) % around);
      const int32_t c = (int32_t)((i + 1) * around + j), d = (int32_t)((i + 1) * around + (j + 1) % around);
      int32_t *q = t.tri + 3 * f++;
      q[0] = a, q[1] = b, q[2] = d;
      q = t.tri + 3 * f++;
      q[0] = a, q[1] = d, q[2] = c;
    }
  for (size_t j = 0; j < around; j++) {
    const int32_t a = (int32_t)j, b = (int32_t)((j + 1) % around);
    const int32_t c = (int32_t)((rings - 1) * around + j), d = (int32_t)((rings - 1) * around + (j + 1) % around);
    int32_t *q = t.tri + 3 * f++;
    q[0] = (int32_t)bottom, q[1] = b, q[2] = a;
    q = t.tri + 3 * f++;
    q[0] = (int32_t)top, q[1] = c, q[2] = d;
  }
  return t;
}

/* Moves every vertex by up to `amount` per coordinate (a fixed pseudo-random sequence): the tubes'
 * symmetry makes many closest points and nearest triangles exact ties, which rounding would break
 * differently in a similar copy. */
static void jitter(tube *t, double amount) {
  uint64_t state = 12345;
  for (size_t i = 0; i < 3 * t->nv; i++) {
    state = state * 6364136223846793005ull + 1442695040888963407ull;
    t->pos[i] += amount * (((double)(state >> 11) / 9007199254740992.0) * 2.0 - 1.0);
  }
}

static void free_tube(tube *t) {
  free(t->pos);
  free(t->tri);
}

/* A smooth non-rigid frame: bend about z in proportion to height, with a little stretch. */
static void bend(const double *pos, size_t nv, double amount, double *out) {
  for (size_t v = 0; v < nv; v++) {
    const double *p = pos + 3 * v;
    const double a = amount * p[1];
    out[3 * v] = p[0] * cos(a) - p[1] * sin(a) + 0.05 * amount * p[1] * p[1];
    out[3 * v + 1] = p[0] * sin(a) + p[1] * cos(a);
    out[3 * v + 2] = p[2] * (1.0 + 0.1 * amount * p[1]);
  }
}

/* out = M p + t for a 3x3 row-major M. */
static void affine(const double *pos, size_t nv, const double M[9], const double t[3], double *out) {
  for (size_t v = 0; v < nv; v++) {
    const double *p = pos + 3 * v;
    for (int i = 0; i < 3; i++) out[3 * v + i] = M[3 * i] * p[0] + M[3 * i + 1] * p[1] + M[3 * i + 2] * p[2] + t[i];
  }
}

static void rotation_about(const double axis[3], double degrees, double R[9]) {
  const double l = sqrt(axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]);
  const double x = axis[0] / l, y = axis[1] / l, z = axis[2] / l, a = degrees * PI / 180.0;
  const double c = cos(a), s = sin(a), t = 1.0 - c;
  const double r[9] = {c + x * x * t,     x * y * t - z * s, x * z * t + y * s, y * x * t + z * s, c + y * y * t,
                       y * z * t - x * s, z * x * t - y * s, z * y * t + x * s, c + z * z * t};
  memcpy(R, r, sizeof r);
}

static double max_diff(const double *a, const double *b, size_t n) {
  double m = 0.0;
  for (size_t i = 0; i < 3 * n; i++) m = fmax(m, fabs(a[i] - b[i]));
  return m;
}

static const double axis_points[] = {0.0, -0.1, 0.0, 0.0, 0.5, 0.0, 0.0, 1.1, 0.0};

static sat_pair axis_pair(void) {
  sat_pair p;
  sat_pair_defaults(&p);
  p.source_sketch.points = axis_points;
  p.source_sketch.point_count = 3;
  p.target_sketch.points = axis_points;
  p.target_sketch.point_count = 3;
  p.source_radius = 10.0;
  p.target_radius = 10.0;
  return p;
}

static sat_options gradient_options(void) {
  sat_options o;
  sat_options_defaults(&o);
  o.transfer = SAT_TRANSFER_GRADIENT;
  return o;
}

/* Binds target to source through one axis pair and evaluates `frame`; returns the error against
 * `expect` (or -1 on failure). */
static double transfer_error(const tube *target, const tube *source, const sat_options *opt, const double *frame,
                             const double *expect, sat_transfer_info *r_info) {
  sat_mesh tm = {target->pos, target->nv, target->tri, target->nt};
  sat_source src = {source->pos, source->nv, source->tri, source->nt};
  sat_pair pair = axis_pair();
  pair.scale = 1.0;
  sat_transfer *tr = NULL;
  sat_error err;
  if (sat_transfer_create(&tm, &src, 1, &pair, 1, opt, &tr, &err) != SAT_OK) {
    fprintf(stderr, "create: %s\n", err.message);
    return -1.0;
  }
  double *out = malloc(3 * target->nv * sizeof(double));
  const double *srcs[1] = {frame};
  double e = -1.0;
  if (sat_transfer_frame(tr, srcs, out, &err) == SAT_OK) e = max_diff(out, expect, target->nv);
  else fprintf(stderr, "frame: %s\n", err.message);
  if (r_info) sat_transfer_get_info(tr, r_info);
  free(out);
  sat_transfer_free(tr);
  return e;
}

static void test_static_rigid_affine_self(void) {
  tube t = make_tube(12, 16, 0.2, 1.0);
  sat_options opt = gradient_options();
  double *frame = malloc(3 * t.nv * sizeof(double));
  sat_transfer_info info;
  /* static: the rest */
  double e = transfer_error(&t, &t, &opt, t.pos, t.pos, &info);
  CHECK(e >= 0.0 && e <= 1e-12);
  CHECK(info.transfer == SAT_TRANSFER_GRADIENT);
  CHECK(info.gradient_uncovered == 0);
  /* rigid: rotation and translation */
  double R[9];
  const double ax[3] = {0.3, 1.0, -0.2}, shift[3] = {0.4, -0.25, 0.9};
  rotation_about(ax, 37.0, R);
  affine(t.pos, t.nv, R, shift, frame);
  e = transfer_error(&t, &t, &opt, frame, frame, NULL);
  CHECK(e >= 0.0 && e <= 1e-9);
  /* affine: shear and uneven scale ((5.2) off: it would rescale a non-rigid motion by design) */
  const double A[9] = {1.2, 0.3, 0.0, -0.1, 0.9, 0.2, 0.05, 0.0, 1.1};
  affine(t.pos, t.nv, A, shift, frame);
  opt.eq52 = SAT_EQ52_OFF;
  e = transfer_error(&t, &t, &opt, frame, frame, NULL);
  CHECK(e >= 0.0 && e <= 1e-9);
  if (!(e >= 0.0 && e <= 1e-9)) fprintf(stderr, "affine self-transfer error %g\n", e);
  free(frame);
  free_tube(&t);
}

/* A coarser tube whose vertices are vertices of the source tube (every other one around): a rigid
 * motion of the source is reproduced exactly though the triangles differ. */
static void test_rigid_other_tessellation(void) {
  tube fine = make_tube(12, 16, 0.2, 1.0), coarse = make_tube(12, 8, 0.2, 1.0);
  double R[9];
  const double ax[3] = {1.0, 0.2, 0.4}, shift[3] = {-0.3, 0.1, 0.2};
  rotation_about(ax, -52.0, R);
  double *frame = malloc(3 * fine.nv * sizeof(double)), *expect = malloc(3 * coarse.nv * sizeof(double));
  affine(fine.pos, fine.nv, R, shift, frame);
  affine(coarse.pos, coarse.nv, R, shift, expect);
  sat_options opt = gradient_options();
  opt.window = 0.0; /* the whole closed tube as one cage: its MVC rows (the placement term) are exact too */
  const double e = transfer_error(&coarse, &fine, &opt, frame, expect, NULL);
  CHECK(e >= 0.0 && e <= 1e-9);
  if (!(e >= 0.0 && e <= 1e-9)) fprintf(stderr, "rigid, other tessellation: error %g\n", e);
  free(frame);
  free(expect);
  free_tube(&fine);
  free_tube(&coarse);
}

/* A copy whose stroke is drawn a little differently: the target is a coarser tessellation of the
 * source tube (its vertices are source vertices) and its stroke wavers off the source's straight one
 * by up to 0.005 (a tenth of an edge), so that the map is off by an offset that varies along the
 * stroke, which no one scale and shift takes up. The map's offset fit (sat_gradient_fit_offsets)
 * makes the copy lie on its mapped source again, and a bend of the source is carried to 4e-4 of the
 * diagonal (measured 3.2e-4; without the offset fit 1.7e-3; what is left is the fit's smoothness,
 * which the remeshed horse needs) */
static void test_copy_with_another_stroke(void) {
  tube fine = make_tube(47, 32, 0.2, 1.0), coarse = make_tube(24, 16, 0.2, 1.0);
  double *frame = malloc(3 * fine.nv * sizeof(double)), *expect = malloc(3 * coarse.nv * sizeof(double));
  double *out = malloc(3 * coarse.nv * sizeof(double));
  bend(fine.pos, fine.nv, 0.8, frame);
  bend(coarse.pos, coarse.nv, 0.8, expect);
  const double wobbly[] = {0.0, -0.1, 0.0, 0.003, 0.2, -0.002, 0.005, 0.5, 0.001, 0.002, 0.8, -0.003, 0.0, 1.1, 0.0};
  sat_pair pair = axis_pair();
  pair.target_sketch.points = wobbly;
  pair.target_sketch.point_count = 5;
  pair.source_radius = pair.target_radius = 0.0;
  sat_options opt = gradient_options();
  sat_mesh tm = {coarse.pos, coarse.nv, coarse.tri, coarse.nt};
  sat_source src = {fine.pos, fine.nv, fine.tri, fine.nt};
  sat_transfer *tr = NULL;
  sat_error err;
  CHECK(sat_transfer_create(&tm, &src, 1, &pair, 1, &opt, &tr, &err) == SAT_OK);
  if (tr) {
    const double *srcs[1] = {frame};
    CHECK(sat_transfer_frame(tr, srcs, out, &err) == SAT_OK);
    const double e = max_diff(out, expect, coarse.nv) / sat_bbox_diagonal(coarse.pos, coarse.nv);
    CHECK(e <= 4e-4);
    if (!(e <= 4e-4)) fprintf(stderr, "copy with another stroke: error %g of the diagonal\n", e);
    sat_transfer_free(tr);
  }
  free(frame);
  free(expect);
  free(out);
  free_tube(&fine);
  free_tube(&coarse);
}

/* Frobenius norm of a source triangle's deformation gradient S = V~ V^-1 (4th vertex of Sumner &
 * Popović), written out here independently of gradient.c. */
static double source_gradient_norm(const double *rest, const double *frame, const int32_t *tr) {
  double V[2][9];
  const double *P[2] = {rest, frame};
  for (int w = 0; w < 2; w++) {
    const double *a = P[w] + 3 * tr[0], *b = P[w] + 3 * tr[1], *c = P[w] + 3 * tr[2];
    double e1[3], e2[3], n[3];
    for (int i = 0; i < 3; i++) e1[i] = b[i] - a[i], e2[i] = c[i] - a[i];
    n[0] = e1[1] * e2[2] - e1[2] * e2[1];
    n[1] = e1[2] * e2[0] - e1[0] * e2[2];
    n[2] = e1[0] * e2[1] - e1[1] * e2[0];
    const double s = sqrt(sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]));
    for (int i = 0; i < 3; i++) V[w][3 * i] = e1[i], V[w][3 * i + 1] = e2[i], V[w][3 * i + 2] = n[i] / s;
  }
  double inv[9], S[9];
  if (sat_m3_inverse(V[0], inv) != 0) return 0.0;
  sat_m3_mul(V[1], inv, S);
  double f = 0.0;
  for (int i = 0; i < 9; i++) f += S[i] * S[i];
  return sqrt(f);
}

static void source_gradient(const double *rest, const double *frame, const int32_t *tr, double S[9]) {
  double V[2][9];
  const double *P[2] = {rest, frame};
  for (int w = 0; w < 2; w++) {
    const double *a = P[w] + 3 * tr[0], *b = P[w] + 3 * tr[1], *c = P[w] + 3 * tr[2];
    double e1[3], e2[3], n[3];
    for (int i = 0; i < 3; i++) e1[i] = b[i] - a[i], e2[i] = c[i] - a[i];
    n[0] = e1[1] * e2[2] - e1[2] * e2[1];
    n[1] = e1[2] * e2[0] - e1[0] * e2[2];
    n[2] = e1[0] * e2[1] - e1[1] * e2[0];
    const double sc = sqrt(sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]));
    for (int i = 0; i < 3; i++) V[w][3 * i] = e1[i], V[w][3 * i + 1] = e2[i], V[w][3 * i + 2] = n[i] / sc;
  }
  double inv[9];
  if (sat_m3_inverse(V[0], inv) != 0) {
    for (int i = 0; i < 9; i++) S[i] = (i % 4) == 0 ? 1.0 : 0.0;
    return;
  }
  sat_m3_mul(V[1], inv, S);
}

/* Singular values of a 3x3 matrix, descending (square roots of the eigenvalues of M^T M). */
static void singular_values(const double M[9], double r_s[3]) {
  double mt[9], mtm[9], vec[9];
  sat_m3_transpose(M, mt);
  sat_m3_mul(mt, M, mtm);
  sat_m3_sym_eigen(mtm, r_s, vec);
  for (int i = 0; i < 3; i++) r_s[i] = sqrt(fmax(r_s[i], 0.0));
}

/* The source triangle's deformation gradient S = V~ V^-1 itself (as source_gradient_norm). */
static void source_gradient(const double *rest, const double *frame, const int32_t *tr, double S[9]);

/* On a target of another shape (a fatter, shorter tube: no carried triangles), with two overlapping
 * pairs, every blended target gradient is bounded by the largest source gradient; the answer does not
 * depend on the order in which frames are evaluated (one factorization, no state). */
static void test_bounded_and_stateless(void) {
  tube src = make_tube(14, 16, 0.2, 1.0), tgt = make_tube(9, 12, 0.3, 0.8);
  const size_t n = tgt.nv;
  double *omega = malloc(2 * n * sizeof(double));
  for (size_t v = 0; v < n; v++) {
    const double y = tgt.pos[3 * v + 1];
    omega[v] = y < 0.5 ? 1.0 : 0.0;          /* pair 0: the lower part */
    omega[n + v] = y > 0.3 ? 0.3 + y : 0.0;   /* pair 1: the upper part, overlapping in [0.3, 0.5) */
  }
  sat_gradient_pair pairs[2];
  memset(pairs, 0, sizeof pairs);
  for (int k = 0; k < 2; k++) {
    pairs[k].source = 0;
    pairs[k].source_rest = src.pos;
    pairs[k].mapped = src.pos;
    pairs[k].triangles = src.tri;
    pairs[k].triangle_count = src.nt;
    pairs[k].scale = 1.0;
    pairs[k].length_ratio = 1.0;
  }
  sat_mesh tm = {tgt.pos, n, tgt.tri, tgt.nt};
  sat_gradient_input in;
  memset(&in, 0, sizeof in);
  in.rest = &tm;
  in.pairs = pairs;
  in.pair_count = 2;
  in.pair_weight = omega;
  in.spacing = sat_mean_spacing(&tm);
  in.data_weight = 10.0;
  in.data_floor = 0.001;
  in.sigma = 0.5;
  in.normal_cos = 0.0;
  in.solver = SAT_SOLVER_CHOLMOD;
  in.threads = 1;
  sat_gradient *g = NULL;
  sat_error err;
  CHECK(sat_gradient_create(&in, &g, &err) == SAT_OK);
  if (!g) {
    fprintf(stderr, "gradient create: %s\n", err.message);
    goto done;
  }
  CHECK(sat_gradient_carried(g) == 0);
  CHECK(sat_gradient_uncovered(g) == 0);
  double *fa = malloc(3 * src.nv * sizeof(double)), *fb = malloc(3 * src.nv * sizeof(double));
  double *data = malloc(3 * n * sizeof(double));
  double *xa = malloc(3 * n * sizeof(double)), *xb = malloc(3 * n * sizeof(double)), *xa2 = malloc(3 * n * sizeof(double));
  bend(src.pos, src.nv, 0.9, fa);
  bend(src.pos, src.nv, -0.4, fb);
  memcpy(data, tgt.pos, 3 * n * sizeof(double));
  double largest = 0.0;
  for (size_t f = 0; f < src.nt; f++) largest = fmax(largest, source_gradient_norm(src.pos, fa, src.tri + 3 * f));
  const double *frame_a[1] = {fa}, *frame_b[1] = {fb};
  CHECK(sat_gradient_solve(g, frame_a, NULL, xa, &err) == SAT_OK);
  const double *T = sat_gradient_target_gradients(g);
  double worst = 0.0;
  for (size_t j = 0; j < tgt.nt; j++) {
    double f = 0.0;
    for (int i = 0; i < 9; i++) f += T[9 * j + i] * T[9 * j + i];
    worst = fmax(worst, sqrt(f));
  }
  CHECK(largest > 1.8); /* the bend does stretch */
  CHECK(worst <= largest * (1.0 + 1e-12));
  /* bounded gradients: every blended target gradient's singular values lie within the range of the
   * source gradients' (a blend of rotations times a mean of stretches cannot stretch more, or less,
   * than its parts) */
  double smin = INFINITY, smax = 0.0;
  for (size_t f = 0; f < src.nt; f++) {
    double S[9], sv[3];
    source_gradient(src.pos, fa, src.tri + 3 * f, S);
    singular_values(S, sv);
    smax = fmax(smax, sv[0]);
    smin = fmin(smin, sv[2]);
  }
  size_t outside = 0;
  for (size_t j = 0; j < tgt.nt; j++) {
    double sv[3];
    singular_values(T + 9 * j, sv);
    if (sv[0] > smax * (1.0 + 1e-9) || sv[2] < smin * (1.0 - 1e-9)) outside++;
  }
  CHECK(smax > 1.3 && smin < 0.95); /* the bend stretches and compresses */
  CHECK(outside == 0);
  if (outside) fprintf(stderr, "%zu target gradients outside the source's singular values [%g, %g]\n", outside, smin, smax);
  CHECK(sat_gradient_solve(g, frame_b, NULL, xb, &err) == SAT_OK);
  CHECK(sat_gradient_solve(g, frame_a, NULL, xa2, &err) == SAT_OK);
  CHECK(max_diff(xa, xa2, n) == 0.0);
  CHECK(max_diff(xa, xb, n) > 1e-3);
  free(fa);
  free(fb);
  free(data);
  free(xa);
  free(xb);
  free(xa2);
done:
  sat_gradient_free(g);
  free(omega);
  free_tube(&src);
  free_tube(&tgt);
}

/* SPEC §10-style similarity invariance: target and target sketch under X -> s Q X + t with the
 * pair's rotation Q give Y -> s Q Y + t, to 1e-9 of the target's size. */
static void test_similarity(void) {
  tube src = make_tube(12, 16, 0.2, 1.0), tgt = make_tube(10, 12, 0.25, 0.9);
  jitter(&src, 0.01);
  jitter(&tgt, 0.01);
  const double s = 1.7, shift[3] = {0.3, -1.2, 2.5}, ax[3] = {0.0, 1.0, 0.0};
  double Q[9], sQ[9];
  rotation_about(ax, 30.0, Q);
  for (int i = 0; i < 9; i++) sQ[i] = s * Q[i];
  tube sim = make_tube(10, 12, 0.25, 0.9);
  affine(tgt.pos, tgt.nv, sQ, shift, sim.pos);
  double sketch[9];
  affine(axis_points, 3, sQ, shift, sketch);
  double *frame = malloc(3 * src.nv * sizeof(double));
  bend(src.pos, src.nv, 0.8, frame);
  const double *srcs[1] = {frame};
  sat_options opt = gradient_options();
  sat_source source = {src.pos, src.nv, src.tri, src.nt};
  double *y = malloc(3 * tgt.nv * sizeof(double)), *ys = malloc(3 * tgt.nv * sizeof(double));
  double *image = malloc(3 * tgt.nv * sizeof(double));
  sat_error err;
  for (int w = 0; w < 2; w++) {
    sat_pair pair = axis_pair();
    pair.source_radius = pair.target_radius = 0.0; /* automatic: they scale with the sketch */
    if (w) {
      pair.target_sketch.points = sketch;
      memcpy(pair.rotation, Q, sizeof Q);
    }
    sat_mesh tm = {w ? sim.pos : tgt.pos, tgt.nv, tgt.tri, tgt.nt};
    sat_transfer *tr = NULL;
    CHECK(sat_transfer_create(&tm, &source, 1, &pair, 1, &opt, &tr, &err) == SAT_OK);
    if (!tr) {
      fprintf(stderr, "similarity create: %s\n", err.message);
      continue;
    }
    CHECK(sat_transfer_frame(tr, srcs, w ? ys : y, &err) == SAT_OK);
    sat_transfer_free(tr);
  }
  affine(y, tgt.nv, sQ, shift, image);
  const double e = max_diff(ys, image, tgt.nv) / (s * sat_bbox_diagonal(tgt.pos, tgt.nv));
  CHECK(e <= 1e-9);
  if (!(e <= 1e-9)) fprintf(stderr, "similarity: relative error %g\n", e);
  free(frame);
  free(y);
  free(ys);
  free(image);
  free_tube(&src);
  free_tube(&tgt);
  free_tube(&sim);
}

static void test_point_cloud_and_options(void) {
  tube t = make_tube(8, 10, 0.2, 1.0);
  sat_mesh cloud = {t.pos, t.nv, NULL, 0};
  sat_source src = {t.pos, t.nv, t.tri, t.nt};
  sat_pair pair = axis_pair();
  sat_options opt = gradient_options();
  sat_transfer *tr = NULL;
  sat_error err;
  CHECK(sat_transfer_create(&cloud, &src, 1, &pair, 1, &opt, &tr, &err) == SAT_OK);
  sat_transfer_info info;
  memset(&info, 0xff, sizeof info);
  if (tr) {
    CHECK(sat_transfer_get_info(tr, &info) == SAT_OK);
    CHECK(info.transfer == SAT_TRANSFER_MVC);
  }
  sat_transfer_free(tr);
  sat_mesh tm = {t.pos, t.nv, t.tri, t.nt};
  opt.gradient_floor = 0.0;
  CHECK(sat_transfer_create(&tm, &src, 1, &pair, 1, &opt, &tr, &err) == SAT_ERROR_ARGUMENT);
  CHECK(strstr(err.message, "gradient_floor") != NULL);
  opt = gradient_options();
  opt.transfer = (sat_transfer_rule)7;
  CHECK(sat_transfer_create(&tm, &src, 1, &pair, 1, &opt, &tr, &err) == SAT_ERROR_ARGUMENT);
  free_tube(&t);
}

/* The surface anchor (options.gradient_anchor "surface"): no MVC row is computed (the counts are 0
 * because no row exists), and a static, a rigid and an affine motion of the source are still
 * reproduced on the source itself and a rigid one on another tessellation of it. */
static void test_surface_anchor(void) {
  tube t = make_tube(12, 16, 0.2, 1.0), coarse = make_tube(12, 8, 0.2, 1.0);
  sat_options opt = gradient_options();
  opt.gradient_anchor = SAT_ANCHOR_SURFACE;
  double *frame = malloc(3 * t.nv * sizeof(double)), *expect = malloc(3 * coarse.nv * sizeof(double));
  sat_transfer_info info;
  double e = transfer_error(&t, &t, &opt, t.pos, t.pos, &info);
  CHECK(e >= 0.0 && e <= 1e-12);
  CHECK(info.transfer == SAT_TRANSFER_GRADIENT);
  CHECK(info.weight_nonzeros == 0 && info.rejected_rows == 0 && info.fallback_rows == 0);
  double R[9];
  const double ax[3] = {0.3, 1.0, -0.2}, shift[3] = {0.4, -0.25, 0.9};
  rotation_about(ax, 37.0, R);
  affine(t.pos, t.nv, R, shift, frame);
  e = transfer_error(&t, &t, &opt, frame, frame, NULL);
  CHECK(e >= 0.0 && e <= 1e-9);
  const double A[9] = {1.2, 0.3, 0.0, -0.1, 0.9, 0.2, 0.05, 0.0, 1.1};
  affine(t.pos, t.nv, A, shift, frame);
  e = transfer_error(&t, &t, &opt, frame, frame, NULL);
  CHECK(e >= 0.0 && e <= 1e-9);
  if (!(e >= 0.0 && e <= 1e-9)) fprintf(stderr, "surface anchor, affine self-transfer error %g\n", e);
  affine(t.pos, t.nv, R, shift, frame);
  affine(coarse.pos, coarse.nv, R, shift, expect);
  e = transfer_error(&coarse, &t, &opt, frame, expect, &info);
  CHECK(e >= 0.0 && e <= 1e-9);
  if (!(e >= 0.0 && e <= 1e-9)) fprintf(stderr, "surface anchor, rigid, other tessellation: error %g\n", e);
  CHECK(info.weight_nonzeros == 0);
  free(frame);
  free(expect);
  free_tube(&t);
  free_tube(&coarse);
}

/* The fit anchor (options.gradient_anchor "fit"): no MVC row is computed, and with the surface term
 * off (gradient_data 0, so that only the gradients and the fitted placement decide) a static, a rigid
 * and an affine motion of the source are reproduced exactly on the source itself, and a rigid one on
 * another tessellation of it: the fits (whole region and clusters) reproduce an affine motion. */
static void test_fit_anchor(void) {
  tube t = make_tube(12, 16, 0.2, 1.0), coarse = make_tube(12, 8, 0.2, 1.0);
  sat_options opt = gradient_options();
  opt.gradient_anchor = SAT_ANCHOR_FIT;
  opt.gradient_data = 0.0;
  opt.eq52 = SAT_EQ52_OFF;
  double *frame = malloc(3 * t.nv * sizeof(double)), *expect = malloc(3 * coarse.nv * sizeof(double));
  sat_transfer_info info;
  double e = transfer_error(&t, &t, &opt, t.pos, t.pos, &info);
  CHECK(e >= 0.0 && e <= 1e-12);
  CHECK(info.transfer == SAT_TRANSFER_GRADIENT);
  CHECK(info.weight_nonzeros == 0 && info.rejected_rows == 0 && info.fallback_rows == 0);
  double R[9];
  const double ax[3] = {0.3, 1.0, -0.2}, shift[3] = {0.4, -0.25, 0.9};
  rotation_about(ax, 37.0, R);
  affine(t.pos, t.nv, R, shift, frame);
  e = transfer_error(&t, &t, &opt, frame, frame, NULL);
  CHECK(e >= 0.0 && e <= 1e-9);
  if (!(e >= 0.0 && e <= 1e-9)) fprintf(stderr, "fit anchor, rigid self-transfer error %g\n", e);
  const double A[9] = {1.2, 0.3, 0.0, -0.1, 0.9, 0.2, 0.05, 0.0, 1.1};
  affine(t.pos, t.nv, A, shift, frame);
  e = transfer_error(&t, &t, &opt, frame, frame, NULL);
  CHECK(e >= 0.0 && e <= 1e-9);
  if (!(e >= 0.0 && e <= 1e-9)) fprintf(stderr, "fit anchor, affine self-transfer error %g\n", e);
  affine(t.pos, t.nv, R, shift, frame);
  affine(coarse.pos, coarse.nv, R, shift, expect);
  e = transfer_error(&coarse, &t, &opt, frame, expect, &info);
  CHECK(e >= 0.0 && e <= 1e-9);
  if (!(e >= 0.0 && e <= 1e-9)) fprintf(stderr, "fit anchor, rigid, other tessellation: error %g\n", e);
  CHECK(info.weight_nonzeros == 0 && info.rejected_rows == 0 && info.fallback_rows == 0);
  free(frame);
  free(expect);
  free_tube(&t);
  free_tube(&coarse);
}

int main(void) {
  test_static_rigid_affine_self();
  test_surface_anchor();
  test_fit_anchor();
  test_rigid_other_tessellation();
  test_copy_with_another_stroke();
  test_bounded_and_stateless();
  test_similarity();
  test_point_cloud_and_options();
  return check_report("test_gradient");
}

/* test_mapping.c — mapping.c (SPEC §2.5, §10 item 12): PCA of a known rotated box; the flat-box
 * guard; scale rules (a box scaled by 2 gives 2, 8, 2); RMF frames orthonormal, constant binormal on
 * a planar circle arc, and rotation-minimizing on a helix (the normal turns against the Frenet frame
 * at the torsion rate); the map of a translated copy gives P^ = P + tau with both rules and rmf
 * rotations equal to I; a vertical sketch onto a horizontal one turns offsets by the minimal rotation
 * under rmf and keeps them under the paper rule; the horse. */
#include "check.h"
#include "test_alloc.h"
#include "test_data.h"
#include "sat_internal.h"

#include <stdint.h>
#include <string.h>

static uint64_t rng_state = 0xda3e39cb94b95bdbull;
static double urand(void) {
  rng_state ^= rng_state << 13;
  rng_state ^= rng_state >> 7;
  rng_state ^= rng_state << 17;
  return (double)(rng_state >> 11) * (1.0 / 9007199254740992.0);
}

/* the vertices of an OBJ file (test_data.h) */
static int obj_read_vertices(const char *path, double **r_v, size_t *r_nv) {
  test_obj o;
  if (test_obj_read(path, &o) != 0) return -1;
  free(o.f);
  *r_v = o.v;
  *r_nv = o.nv;
  return 0;
}


/* rotation matrix from axis-angle (row-major) */
static void axis_angle(const double axis[3], double angle, double R[9]) {
  double k[3] = {axis[0], axis[1], axis[2]}, l = sat_v3_length(k);
  for (int i = 0; i < 3; i++) k[i] /= l;
  double c = cos(angle), s = sin(angle), C = 1 - c;
  double M[9] = {c + k[0] * k[0] * C,        k[0] * k[1] * C - k[2] * s, k[0] * k[2] * C + k[1] * s,
                 k[1] * k[0] * C + k[2] * s, c + k[1] * k[1] * C,        k[1] * k[2] * C - k[0] * s,
                 k[2] * k[0] * C - k[1] * s, k[2] * k[1] * C + k[0] * s, c + k[2] * k[2] * C};
  memcpy(R, M, sizeof M);
}

static void mat_vec(const double M[9], const double v[3], double r[3]) {
  for (int a = 0; a < 3; a++) r[a] = M[3 * a] * v[0] + M[3 * a + 1] * v[1] + M[3 * a + 2] * v[2];
}

static double det3(const double m[9]) {
  return m[0] * (m[4] * m[8] - m[5] * m[7]) - m[1] * (m[3] * m[8] - m[5] * m[6]) + m[2] * (m[3] * m[7] - m[4] * m[6]);
}

/* max |M^T M - I| */
static double orthonormality_error(const double M[9]) {
  double worst = 0.0;
  for (int a = 0; a < 3; a++)
    for (int b = 0; b < 3; b++) {
      double s = 0.0;
      for (int k = 0; k < 3; k++) s += M[3 * k + a] * M[3 * k + b];
      worst = fmax(worst, fabs(s - (a == b ? 1.0 : 0.0)));
    }
  return worst;
}

/* Samples a box with half-extents h (grid, volume), rotated by R and moved to c. */
static size_t box_points(const double h[3], const double R[9], const double c[3], double *out) {
  size_t n = 0;
  for (int i = 0; i <= 8; i++)
    for (int j = 0; j <= 6; j++)
      for (int k = 0; k <= 4; k++) {
        double p[3] = {h[0] * (2.0 * i / 8 - 1), h[1] * (2.0 * j / 6 - 1), h[2] * (2.0 * k / 4 - 1)}, q[3];
        mat_vec(R, p, q);
        for (int a = 0; a < 3; a++) out[3 * n + a] = q[a] + c[a];
        n++;
      }
  return n;
}

static void test_pca(void) {
  double R[9], axis[3] = {0.3, -0.5, 0.8};
  axis_angle(axis, 0.7, R);
  const double h[3] = {2.0, 1.0, 0.5}, c[3] = {1.0, -2.0, 3.5};
  double *pts = malloc(9 * 7 * 5 * 3 * sizeof(double));
  size_t n = box_points(h, R, c, pts);
  double axes[9], ext[3], centre[3];
  sat_pca_box(pts, NULL, n, axes, ext, centre);
  for (int a = 0; a < 3; a++) CHECK_NEAR(centre[a], c[a], 1e-13);
  for (int a = 0; a < 3; a++) CHECK_NEAR(ext[a], 2.0 * h[a], 1e-12);
  /* axis a is column a of R, up to sign */
  for (int a = 0; a < 3; a++) {
    double col[3] = {R[a], R[3 + a], R[6 + a]};
    CHECK_NEAR(fabs(sat_v3_dot(axes + 3 * a, col)), 1.0, 1e-12);
  }
  CHECK(orthonormality_error(axes) < 1e-14);
  CHECK_NEAR(det3(axes), 1.0, 1e-14);
  /* through an index list: only the chosen points count (the first half along x of the box) */
  int32_t *idx = malloc(n * sizeof(int32_t));
  size_t m = 0;
  for (size_t i = 0; i < n; i++) idx[m++] = (int32_t)i;
  double axes2[9], ext2[3], centre2[3];
  sat_pca_box(pts, idx, m, axes2, ext2, centre2);
  CHECK(memcmp(ext, ext2, sizeof ext) == 0);
  /* a box scaled by 2 about any centre: cube-root scale 2, literal 8, cross 2 */
  double *big = malloc(9 * 7 * 5 * 3 * sizeof(double)), h2[3] = {4.0, 2.0, 1.0}, c2[3] = {-3, 0, 1};
  size_t n2 = box_points(h2, R, c2, big);
  double bext[3];
  sat_pca_box(big, NULL, n2, axes2, bext, centre2);
  CHECK_NEAR(sat_scale_from_boxes(ext, bext, SAT_SCALE_CUBE_ROOT), 2.0, 1e-12);
  CHECK_NEAR(sat_scale_from_boxes(ext, bext, SAT_SCALE_LITERAL), 8.0, 1e-11);
  CHECK_NEAR(sat_scale_from_boxes(ext, bext, SAT_SCALE_CROSS), 2.0, 1e-12);
  CHECK_NEAR(sat_scale_from_boxes(bext, ext, SAT_SCALE_CUBE_ROOT), 0.5, 1e-13);
  /* only the cross-section changes: cube root sees 4^(1/3), cross sees 2 */
  const double e1[3] = {4, 1, 1}, e2[3] = {4, 2, 2};
  CHECK_NEAR(sat_scale_from_boxes(e1, e2, SAT_SCALE_CUBE_ROOT), cbrt(4.0), 1e-14);
  CHECK_NEAR(sat_scale_from_boxes(e1, e2, SAT_SCALE_CROSS), 2.0, 1e-14);
  const double zero[3] = {0, 0, 0};
  CHECK(sat_scale_from_boxes(zero, e1, SAT_SCALE_CUBE_ROOT) == 0.0);
  /* a flat ROI: the guard keeps the volume positive */
  for (size_t i = 0; i < n; i++) pts[3 * i + 2] = 0.25;
  sat_pca_box(pts, NULL, n, axes, ext, centre);
  CHECK(ext[2] > 0.0);
  CHECK_NEAR(ext[2], 1e-6 * ext[0], 1e-18);
  CHECK_NEAR(fabs(axes[8]), 1.0, 1e-12); /* the normal of the plane is the minor axis */
  /* a single point or nothing: zero extents, identity axes */
  sat_pca_box(pts, NULL, 1, axes, ext, centre);
  CHECK(ext[0] == 0.0 && ext[1] == 0.0 && ext[2] == 0.0 && axes[0] == 1.0 && axes[4] == 1.0);
  sat_pca_box(pts, NULL, 0, axes, ext, centre);
  CHECK(centre[0] == 0.0);
  free(pts);
  free(big);
  free(idx);
}

static void test_rmf_circle(void) {
  enum { N = 50 };
  double P[N * 3], cum[N], F[N * 9];
  /* a planar circle arc in the plane with normal nrm, through 3/4 of a turn */
  double R[9], axis[3] = {1.0, 2.0, -0.5};
  axis_angle(axis, 0.9, R);
  for (int i = 0; i < N; i++) {
    double a = 1.5 * 3.14159265358979323846 * i / (N - 1), p[3] = {2.0 * cos(a), 2.0 * sin(a), 0.0}, q[3];
    mat_vec(R, p, q);
    memcpy(P + 3 * i, q, sizeof q);
  }
  const double nrm[3] = {R[2], R[5], R[8]};
  double L = sat_polyline_cumulative(P, N, cum);
  sat_polyline line = {P, cum, N, L};
  sat_rmf_frames(&line, F);
  double worst_orth = 0.0, worst_b = 0.0, worst_t = 0.0, worst_det = 0.0, worst_axis = 0.0;
  for (int i = 0; i < N; i++) {
    const double *M = F + 9 * i;
    worst_orth = fmax(worst_orth, orthonormality_error(M));
    worst_det = fmax(worst_det, fabs(det3(M) - 1.0));
    double b[3] = {M[2], M[5], M[8]}, t[3] = {M[0], M[3], M[6]};
    /* the binormal stays the plane normal: the frames rotate only about it */
    worst_b = fmax(worst_b, 1.0 - fabs(sat_v3_dot(b, nrm)));
    /* and each step F_{i+1} F_i^T is a rotation about the plane normal */
    if (i + 1 < N) {
      const double *Q = F + 9 * (i + 1);
      double step[9], sn[3];
      for (int r = 0; r < 3; r++)
        for (int k = 0; k < 3; k++) step[3 * r + k] = Q[3 * r] * M[3 * k] + Q[3 * r + 1] * M[3 * k + 1] + Q[3 * r + 2] * M[3 * k + 2];
      mat_vec(step, nrm, sn);
      worst_axis = fmax(worst_axis, sat_v3_dist(sn, nrm));
    }
    if (i > 0 && i < N - 1) { /* interior tangents are the exact circle tangents */
      double d[3];
      sat_v3_sub(d, P + 3 * (i + 1), P + 3 * (i - 1));
      double dl = sat_v3_length(d);
      worst_t = fmax(worst_t, 1.0 - sat_v3_dot(t, d) / dl);
    }
  }
  CHECK(worst_orth < 1e-13);
  CHECK(worst_det < 1e-13);
  CHECK(worst_b < 1e-13);
  CHECK(worst_axis < 1e-13);
  CHECK(worst_t < 1e-13);
  /* the first tangent is along the first segment */
  double d0[3];
  sat_v3_sub(d0, P + 3, P);
  CHECK_NEAR(F[0] * d0[0] + F[3] * d0[1] + F[6] * d0[2], sat_v3_length(d0), 1e-14);
}

/* Largest deviation of the RMF normal's angle in the Frenet (N, B) plane from phi(0) - tau s on a
 * helix sampled at N points (the exact RMF satisfies phi' = -tau). */
static double helix_twist_error(int N, double *r_twist, double *r_orth) {
  const double a = 1.0, c = 0.4, turns = 2.0, w = sqrt(a * a + c * c), tau = c / (w * w);
  const double pi = 3.14159265358979323846;
  double *P = malloc(N * 3 * sizeof(double)), *cum = malloc(N * sizeof(double)), *F = malloc(N * 9 * sizeof(double));
  for (int i = 0; i < N; i++) {
    double th = turns * 2.0 * pi * i / (N - 1);
    P[3 * i] = a * cos(th);
    P[3 * i + 1] = a * sin(th);
    P[3 * i + 2] = c * th;
  }
  double L = sat_polyline_cumulative(P, N, cum);
  sat_polyline line = {P, cum, N, L};
  sat_rmf_frames(&line, F);
  /* the ends use one-sided tangents, so compare from sample 1 to N-2 */
  double phi0 = 0.0, prev = 0.0, unwrap = 0.0, worst = 0.0, worst_orth = 0.0;
  for (int i = 1; i < N - 1; i++) {
    double th = turns * 2.0 * pi * i / (N - 1);
    double Nf[3] = {-cos(th), -sin(th), 0.0}, Bf[3] = {c * sin(th) / w, -c * cos(th) / w, a / w};
    const double *M = F + 9 * i;
    double r[3] = {M[1], M[4], M[7]};
    double phi = atan2(sat_v3_dot(r, Bf), sat_v3_dot(r, Nf));
    if (i == 1) phi0 = prev = phi;
    while (phi - prev > pi) phi -= 2.0 * pi;
    while (phi - prev < -pi) phi += 2.0 * pi;
    prev = phi;
    unwrap = phi - phi0;
    const double s = w * (th - turns * 2.0 * pi / (N - 1)); /* arc length from sample 1 */
    worst = fmax(worst, fabs(unwrap + tau * s));
    worst_orth = fmax(worst_orth, orthonormality_error(M));
  }
  *r_twist = unwrap;
  *r_orth = worst_orth;
  free(P);
  free(cum);
  free(F);
  return worst;
}

static void test_rmf_helix(void) {
  double twist, orth, twist2, orth2;
  const double e100 = helix_twist_error(100, &twist, &orth), e200 = helix_twist_error(200, &twist2, &orth2);
  printf("test_mapping: helix RMF twist error %.2e rad (100 points), %.2e rad (200 points), total twist %.2f rad\n",
         e100, e200, twist2);
  CHECK(e200 < 1e-6);
  /* double reflection is fourth order: halving the step divides the error by about 16 */
  CHECK(e100 / e200 > 12.0);
  CHECK(fabs(twist2) > 1.0); /* the frame really turns against the Frenet frame */
  CHECK(orth < 1e-13 && orth2 < 1e-13);
}

/* ROI-like points around a polyline with their feet, indexed by vertex. */
static void feet_of(const sat_polyline *line, const double *pos, size_t n, double *l, double *foot) {
  for (size_t i = 0; i < n; i++) {
    sat_foot f;
    sat_polyline_nearest(line, pos + 3 * i, &f);
    l[i] = f.l;
    memcpy(foot + 3 * i, f.foot, 3 * sizeof(double));
  }
}

static void test_map_translate(void) {
  enum { NS = 60, NV = 2000 };
  double S[NS * 3], T[NS * 3], scum[NS], tcum[NS];
  const double tau[3] = {3.25, -1.5, 0.75};
  for (int i = 0; i < NS; i++) {
    double a = 0.05 * i;
    S[3 * i] = cos(a);
    S[3 * i + 1] = 0.5 * sin(2 * a);
    S[3 * i + 2] = 0.3 * a;
    for (int k = 0; k < 3; k++) T[3 * i + k] = S[3 * i + k] + tau[k];
  }
  double Ls = sat_polyline_cumulative(S, NS, scum), Lt = sat_polyline_cumulative(T, NS, tcum);
  sat_polyline sl = {S, scum, NS, Ls}, tl = {T, tcum, NS, Lt};
  double *pos = malloc(3 * NV * sizeof(double)), *l = malloc(NV * sizeof(double)), *foot = malloc(3 * NV * sizeof(double));
  double *mapped = malloc(3 * NV * sizeof(double)), *rot = malloc(9 * NV * sizeof(double));
  int32_t *idx = malloc(NV * sizeof(int32_t));
  for (size_t i = 0; i < NV; i++) {
    const double *base = S + 3 * (i % NS);
    for (int k = 0; k < 3; k++) pos[3 * i + k] = base[k] + 0.4 * (urand() - 0.5);
    idx[i] = (int32_t)(NV - 1 - i); /* any order */
  }
  feet_of(&sl, pos, NV, l, foot);
  sat_error err;
  const double I[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  for (int rule = 0; rule < 2; rule++) {
    CHECK(sat_map_vertices(pos, idx, NV, l, foot, &sl, &tl, 1.0, I, (sat_map_rule)rule, mapped, rot, &err) == SAT_OK);
    double worst = 0.0, worst_rot = 0.0;
    for (size_t r = 0; r < NV; r++) {
      const size_t j = (size_t)idx[r];
      for (int k = 0; k < 3; k++) worst = fmax(worst, fabs(mapped[3 * r + k] - (pos[3 * j + k] + tau[k])));
      for (int k = 0; k < 9; k++) worst_rot = fmax(worst_rot, fabs(rot[9 * r + k] - I[k]));
    }
    CHECK(worst < 1e-12);
    CHECK(worst_rot < 1e-12);
  }
  /* s0 and R apply to the offsets: P^ - A^t(l) = s0 R (P - foot) with the paper rule */
  double R[9], ax[3] = {0.0, 0.0, 1.0};
  axis_angle(ax, 0.3, R);
  CHECK(sat_map_vertices(pos, idx, NV, l, foot, &sl, &tl, 1.7, R, SAT_MAP_PAPER, mapped, NULL, &err) == SAT_OK);
  double worst = 0.0;
  for (size_t r = 0; r < NV; r++) {
    const size_t j = (size_t)idx[r];
    double at[3], off[3], ro[3];
    sat_polyline_at(&tl, l[j], at, NULL);
    sat_v3_sub(off, pos + 3 * j, foot + 3 * j);
    mat_vec(R, off, ro);
    for (int k = 0; k < 3; k++) worst = fmax(worst, fabs(mapped[3 * r + k] - (at[k] + 1.7 * ro[k])));
  }
  CHECK(worst < 1e-13);
  /* errors */
  CHECK(sat_map_vertices(pos, idx, NV, l, foot, &sl, &tl, 0.0, I, SAT_MAP_PAPER, mapped, NULL, &err) == SAT_ERROR_ARGUMENT);
  CHECK(sat_map_vertices(pos, idx, NV, l, foot, &sl, &tl, 1.0, I, (sat_map_rule)5, mapped, NULL, &err) == SAT_ERROR_ARGUMENT);
  CHECK(sat_map_vertices(NULL, idx, NV, l, foot, &sl, &tl, 1.0, I, SAT_MAP_PAPER, mapped, NULL, &err) == SAT_ERROR_ARGUMENT);
  double Rnan[9] = {1, 0, 0, 0, NAN, 0, 0, 0, 1};
  CHECK(sat_map_vertices(pos, idx, NV, l, foot, &sl, &tl, 1.0, Rnan, SAT_MAP_PAPER, mapped, NULL, &err) ==
        SAT_ERROR_ARGUMENT);
  sat_polyline bad = {S, scum, 1, Ls};
  CHECK(sat_map_vertices(pos, idx, NV, l, foot, &bad, &tl, 1.0, I, SAT_MAP_PAPER, mapped, NULL, &err) == SAT_ERROR_ARGUMENT);
  free(pos);
  free(l);
  free(foot);
  free(mapped);
  free(rot);
  free(idx);
}

static void test_map_leg_to_tail(void) {
  /* source: a vertical leg along +z; target: a horizontal tail along +x, twice as long */
  enum { N = 21, NV = 200 };
  double S[N * 3], T[N * 3], scum[N], tcum[N];
  for (int i = 0; i < N; i++) {
    double u = i / (double)(N - 1);
    S[3 * i] = 0.0, S[3 * i + 1] = 0.0, S[3 * i + 2] = u;
    T[3 * i] = 5.0 + 2.0 * u, T[3 * i + 1] = 1.0, T[3 * i + 2] = 0.0;
  }
  double Ls = sat_polyline_cumulative(S, N, scum), Lt = sat_polyline_cumulative(T, N, tcum);
  sat_polyline sl = {S, scum, N, Ls}, tl = {T, tcum, N, Lt};
  double pos[NV * 3], l[NV], foot[NV * 3], mapped[NV * 3], rot[NV * 9];
  int32_t idx[NV];
  for (int i = 0; i < NV; i++) { /* a tube of radius 0.1 around the leg */
    double a = 2.0 * 3.14159265358979323846 * urand(), z = 0.05 + 0.9 * urand();
    pos[3 * i] = 0.1 * cos(a), pos[3 * i + 1] = 0.1 * sin(a), pos[3 * i + 2] = z;
    idx[i] = i;
  }
  feet_of(&sl, pos, NV, l, foot);
  sat_error err;
  CHECK(sat_map_vertices(pos, idx, NV, l, foot, &sl, &tl, 1.0, NULL, SAT_MAP_RMF, mapped, rot, &err) == SAT_OK);
  /* the minimal rotation taking z to x is a quarter turn about y: x -> -z, y -> y */
  double worst_rot = 0.0, worst_perp = 0.0, worst_len = 0.0;
  const double expect[9] = {0, 0, 1, 0, 1, 0, -1, 0, 0};
  for (int r = 0; r < NV; r++) {
    for (int k = 0; k < 9; k++) worst_rot = fmax(worst_rot, fabs(rot[9 * r + k] - expect[k]));
    double at[3], off[3];
    sat_polyline_at(&tl, l[r], at, NULL);
    sat_v3_sub(off, mapped + 3 * r, at);
    worst_perp = fmax(worst_perp, fabs(off[0])); /* cross-sections arrive across the tail */
    worst_len = fmax(worst_len, fabs(sat_v3_length(off) - 0.1));
  }
  CHECK(worst_rot < 1e-12);
  CHECK(worst_perp < 1e-12);
  CHECK(worst_len < 1e-12);
  /* the paper rule keeps the offsets as they were: cross-sections stay horizontal on the tail, so
   * they lie along it rather than across it */
  CHECK(sat_map_vertices(pos, idx, NV, l, foot, &sl, &tl, 1.0, NULL, SAT_MAP_PAPER, mapped, rot, &err) == SAT_OK);
  double along = 0.0;
  for (int r = 0; r < NV; r++) {
    double at[3];
    sat_polyline_at(&tl, l[r], at, NULL);
    along = fmax(along, fabs(mapped[3 * r] - at[0]));
    CHECK_NEAR(mapped[3 * r + 2] - at[2], 0.0, 1e-15);
  }
  CHECK(along > 0.09);

  /* rmf on a bent target: rotations stay orthonormal with det +1 and vary continuously */
  for (int i = 0; i < N; i++) {
    double a = 1.2 * i / (N - 1);
    T[3 * i] = cos(a), T[3 * i + 1] = sin(a), T[3 * i + 2] = 0.3 * a * a;
  }
  Lt = sat_polyline_cumulative(T, N, tcum);
  tl.length = Lt;
  CHECK(sat_map_vertices(pos, idx, NV, l, foot, &sl, &tl, 1.0, NULL, SAT_MAP_RMF, mapped, rot, &err) == SAT_OK);
  double worst_orth = 0.0, worst_det = 0.0;
  for (int r = 0; r < NV; r++) {
    worst_orth = fmax(worst_orth, orthonormality_error(rot + 9 * r));
    worst_det = fmax(worst_det, fabs(det3(rot + 9 * r) - 1.0));
  }
  CHECK(worst_orth < 1e-12);
  CHECK(worst_det < 1e-12);
  /* continuity in l: two vertices at nearly the same l get nearly the same rotation */
  double pa[3] = {0.1, 0.0, 0.500}, pb[3] = {0.1, 0.0, 0.501}, pp[6], ll[2], ff[6], mm[6], rr[18];
  memcpy(pp, pa, sizeof pa);
  memcpy(pp + 3, pb, sizeof pb);
  feet_of(&sl, pp, 2, ll, ff);
  int32_t two[2] = {0, 1};
  CHECK(sat_map_vertices(pp, two, 2, ll, ff, &sl, &tl, 1.0, NULL, SAT_MAP_RMF, mm, rr, &err) == SAT_OK);
  double jump = 0.0;
  for (int k = 0; k < 9; k++) jump = fmax(jump, fabs(rr[k] - rr[9 + k]));
  CHECK(jump < 0.01);
}

static void test_horse(void) {
  char path[1024];
  snprintf(path, sizeof path, "%s/horse-gallop/0001.obj", test_data_dir());
  double *v;
  size_t n;
  if (obj_read_vertices(path, &v, &n) != 0) {
    TEST_DATA_SKIP("test_mapping", path);
    return;
  }
  /* the horse's PCA box: the body axis (z in the data) is the major axis */
  double axes[9], ext[3], c[3];
  sat_pca_box(v, NULL, n, axes, ext, c);
  CHECK(fabs(axes[2]) > 0.9);
  double zlo = INFINITY, zhi = -INFINITY;
  for (size_t i = 0; i < n; i++) {
    zlo = fmin(zlo, v[3 * i + 2]);
    zhi = fmax(zhi, v[3 * i + 2]);
  }
  CHECK(fabs(ext[0] - (zhi - zlo)) < 0.1 * (zhi - zlo));
  CHECK_NEAR(det3(axes), 1.0, 1e-12);
  /* a scaled, rotated, translated horse has the cube-root scale 2.5 */
  double R[9], ax[3] = {0.2, 1.0, 0.3};
  axis_angle(ax, 1.1, R);
  double *w = malloc(3 * n * sizeof(double));
  for (size_t i = 0; i < n; i++) {
    double q[3];
    mat_vec(R, v + 3 * i, q);
    for (int k = 0; k < 3; k++) w[3 * i + k] = 2.5 * q[k] + (k == 0 ? 10.0 : -4.0);
  }
  double axes2[9], ext2[3], c2[3];
  sat_pca_box(w, NULL, n, axes2, ext2, c2);
  CHECK_NEAR(sat_scale_from_boxes(ext, ext2, SAT_SCALE_CUBE_ROOT), 2.5, 1e-9);
  CHECK_NEAR(sat_scale_from_boxes(ext, ext2, SAT_SCALE_CROSS), 2.5, 1e-9);
  free(v);
  free(w);
}

/* ---- fault injection: the n-th allocation fails ---- */
/* fail_countdown, alloc_calls, fi_malloc, fi_realloc, fi_free: test_alloc.h */

static void test_out_of_memory(void) {
  const double S[3 * 3] = {0, 0, 0, 0, 0, 1, 0, 0.2, 2}, T[3 * 3] = {1, 0, 0, 2, 0, 0, 3, 0.5, 0};
  double scum[3], tcum[3];
  double Ls = sat_polyline_cumulative(S, 3, scum), Lt = sat_polyline_cumulative(T, 3, tcum);
  sat_polyline sl = {S, scum, 3, Ls}, tl = {T, tcum, 3, Lt};
  double pos[2 * 3] = {0.1, 0, 0.5, 0, 0.1, 1.5}, l[2], foot[6], mapped[6], rot[18];
  int32_t idx[2] = {0, 1};
  feet_of(&sl, pos, 2, l, foot);
  sat_error err;
  sat_allocator a = {fi_malloc, fi_realloc, fi_free, NULL};
  sat_set_allocator(&a);
  alloc_calls = 0;
  CHECK(sat_map_vertices(pos, idx, 2, l, foot, &sl, &tl, 1.0, NULL, SAT_MAP_RMF, mapped, rot, &err) == SAT_OK);
  const long total = alloc_calls;
  CHECK(total >= 1);
  int ok = 1;
  for (long k = 0; k < total; k++) {
    fail_countdown = k;
    mapped[0] = -9.0;
    if (sat_map_vertices(pos, idx, 2, l, foot, &sl, &tl, 1.0, NULL, SAT_MAP_RMF, mapped, rot, &err) !=
            SAT_ERROR_OUT_OF_MEMORY ||
        mapped[0] != -9.0)
      ok = 0;
  }
  fail_countdown = -1;
  sat_set_allocator(NULL);
  CHECK(ok);
}

int main(void) {
  test_pca();
  test_rmf_circle();
  test_rmf_helix();
  test_map_translate();
  test_map_leg_to_tail();
  test_out_of_memory();
  test_horse();
  return check_report("test_mapping");
}

/* test_regions.c — regions.c: the geodesic split keeps apart two arms that are near in space but
 * far along the surface, covers every vertex, stays on the component a stroke lies on; the fill
 * moves uncovered vertices by exactly a translation of the covered ones (harmonic and rigid);
 * through the whole transfer, regions "split" covers everything and translates exactly
 * (SPEC §10.9). */
#include "check.h"
#include "sat_internal.h"

#include <math.h>
#include <string.h>

#define RING 16

/* A tube of radius r around a U: the left arm x = -g from y = L down to 0, a half circle of radius
 * g below, the right arm x = +g back up to L; closed by a fan at each end. Vertices are appended
 * after `base` existing ones (offset shifts the whole tube in z). Returns the vertex count added. */
typedef struct tube {
  double *X;
  int32_t *T;
  size_t n, nt;
} tube;

static void u_point(double s, double g, double L, double p[3], double tng[3]) {
  const double arc = 3.14159265358979323846 * g;
  if (s < L) {
    p[0] = -g, p[1] = L - s, p[2] = 0.0;
    tng[0] = 0, tng[1] = -1, tng[2] = 0;
  } else if (s < L + arc) {
    const double a = 3.14159265358979323846 * (s - L) / arc; /* 0 .. pi */
    p[0] = -g * cos(a), p[1] = -g * sin(a), p[2] = 0.0;
    tng[0] = sin(a), tng[1] = -cos(a), tng[2] = 0;
  } else {
    p[0] = g, p[1] = s - L - arc, p[2] = 0.0;
    tng[0] = 0, tng[1] = 1, tng[2] = 0;
  }
}

static void add_u_tube(tube *t, double g, double L, double r, double h, double zoff) {
  const double total = 2 * L + 3.14159265358979323846 * g;
  const size_t rings = (size_t)(total / h) + 1, base = t->n;
  for (size_t i = 0; i < rings; i++) {
    double p[3], tg[3];
    u_point(total * (double)i / (double)(rings - 1), g, L, p, tg);
    /* normal in the plane: tangent x z */
    const double nrm[3] = {tg[1], -tg[0], 0.0};
    for (int j = 0; j < RING; j++) {
      const double a = 2 * 3.14159265358979323846 * j / RING;
      double *x = t->X + 3 * t->n++;
      x[0] = p[0] + r * cos(a) * nrm[0];
      x[1] = p[1] + r * cos(a) * nrm[1];
      x[2] = p[2] + r * sin(a) + zoff;
    }
  }
  for (size_t i = 0; i + 1 < rings; i++)
    for (int j = 0; j < RING; j++) {
      const int32_t a = (int32_t)(base + i * RING + j), b = (int32_t)(base + i * RING + (j + 1) % RING);
      const int32_t c = a + RING, d = b + RING;
      int32_t *f = t->T + 3 * t->nt;
      f[0] = a, f[1] = b, f[2] = d, f[3] = a, f[4] = d, f[5] = c;
      t->nt += 2;
    }
  for (int end = 0; end < 2; end++) {
    double p[3], tg[3];
    u_point(end ? total : 0.0, g, L, p, tg);
    const int32_t centre = (int32_t)t->n;
    double *x = t->X + 3 * t->n++;
    x[0] = p[0], x[1] = p[1], x[2] = p[2] + zoff;
    const size_t ring0 = base + (end ? (rings - 1) * RING : 0);
    for (int j = 0; j < RING; j++) {
      int32_t *f = t->T + 3 * t->nt++;
      const int32_t a = (int32_t)(ring0 + j), b = (int32_t)(ring0 + (j + 1) % RING);
      f[0] = centre, f[1] = end ? a : b, f[2] = end ? b : a;
    }
  }
}

static tube make_tubes(int count) {
  tube t;
  t.X = malloc(3 * 40000 * sizeof(double));
  t.T = malloc(3 * 80000 * sizeof(int32_t));
  t.n = t.nt = 0;
  for (int i = 0; i < count; i++) add_u_tube(&t, 0.5, 3.0, 0.3, 0.08, 5.0 * i);
  return t;
}

/* The centre line of an arm (inside the tube), from y0 to y1 at x. */
static void arm_line(double x, double y0, double y1, double z, double *pts, double *cum, size_t count,
                     sat_polyline *line) {
  for (size_t i = 0; i < count; i++) {
    pts[3 * i] = x;
    pts[3 * i + 1] = y0 + (y1 - y0) * (double)i / (double)(count - 1);
    pts[3 * i + 2] = z;
  }
  line->points = pts;
  line->cum = cum;
  line->count = count;
  line->length = sat_polyline_cumulative(pts, count, cum);
}

static void test_arms_apart(void) {
  tube t = make_tubes(1);
  const sat_mesh m = {t.X, t.n, t.T, t.nt};
  sat_kdtree *tree = NULL;
  sat_graph g;
  CHECK(sat_kdtree_create(t.X, t.n, &tree, NULL) == SAT_OK);
  CHECK(sat_graph_build(&m, tree, &g, NULL) == SAT_OK);
  CHECK(g.component_count == 1);
  double pa[3 * 40], pb[3 * 40], ca[40], cb[40];
  sat_split_stroke s[2];
  arm_line(-0.5, 2.8, 0.2, 0.0, pa, ca, 40, &s[0].line);
  arm_line(0.5, 2.8, 0.2, 0.0, pb, cb, 40, &s[1].line);
  /* a band wider than the gap between the arms (0.4 in space, about 2 along the surface) */
  s[0].band = s[0].extent = s[1].band = s[1].extent = 1.0;
  sat_split sp;
  CHECK(sat_split_compute(&g, t.X, tree, s, 2, &sp, NULL) == SAT_OK);
  size_t wrong = 0, covered = 0;
  uint8_t *seen = calloc(t.n, 1);
  for (int k = 0; k < 2; k++)
    for (size_t e = sp.ptr[k]; e < sp.ptr[k + 1]; e++) {
      const double *x = t.X + 3 * (size_t)sp.vertex[e];
      /* the other arm above the bend (y > 0) */
      /* the other arm, half an arm's width above the bend */
      if ((k == 0 && x[0] > 0.0 && x[1] > 0.5) || (k == 1 && x[0] < 0.0 && x[1] > 0.5)) wrong++;
      CHECK(sp.blend[e] >= 0.0 && sp.blend[e] <= 1.0);
      seen[sp.vertex[e]] = 1;
    }
  for (size_t v = 0; v < t.n; v++) covered += seen[v];
  CHECK(wrong == 0);
  CHECK(covered == t.n);
  /* both strokes share the bottom: the band puts vertices of the bend in both regions */
  CHECK(sp.ptr[1] - sp.ptr[0] + sp.ptr[2] - sp.ptr[1] > t.n);
  /* a Euclidean radius of the same arm would take the other arm: the test is not vacuous */
  {
    uint8_t *mask = calloc(t.n, 1);
    size_t count = 0;
    CHECK(sat_roi_compute(t.X, t.n, &s[0].line, 0.9, NULL, 0, 0, NULL, mask, NULL, NULL, &count, NULL) == SAT_OK);
    size_t other = 0;
    for (size_t v = 0; v < t.n; v++) other += mask[v] && t.X[3 * v] > 0.0 && t.X[3 * v + 1] > 0.5;
    CHECK(other > 0);
    free(mask);
  }
  free(seen);
  sat_split_free(&sp);
  sat_graph_free(&g);
  sat_kdtree_free(tree);
  free(t.X);
  free(t.T);
}

static void test_components_and_fill(void) {
  tube t = make_tubes(2); /* two disjoint U tubes, the second 5 above in z */
  const sat_mesh m = {t.X, t.n, t.T, t.nt};
  sat_kdtree *tree = NULL;
  sat_graph g;
  CHECK(sat_kdtree_create(t.X, t.n, &tree, NULL) == SAT_OK);
  CHECK(sat_graph_build(&m, tree, &g, NULL) == SAT_OK);
  CHECK(g.component_count == 2);
  double pa[3 * 40], ca[40];
  sat_split_stroke s;
  arm_line(-0.5, 2.8, 0.2, 0.0, pa, ca, 40, &s.line); /* only on the first tube */
  s.band = s.extent = 0.3;
  sat_split sp;
  CHECK(sat_split_compute(&g, t.X, tree, &s, 1, &sp, NULL) == SAT_OK);
  CHECK(sp.stroke_component[0] == 0);
  size_t on_second = 0, unlabelled = 0;
  for (size_t e = sp.ptr[0]; e < sp.ptr[1]; e++) on_second += g.component[sp.vertex[e]] == 1;
  for (size_t v = 0; v < t.n; v++) unlabelled += sp.label[v] < 0;
  CHECK(on_second == 0);
  CHECK(sp.ptr[1] == g.component_size[0]); /* the only stroke of its component covers it all */
  CHECK(unlabelled == g.component_size[1]);

  /* fill: cover only the left arm of the first tube (x < 0, y > 1); translate it */
  uint8_t *covered = calloc(t.n, 1);
  for (size_t v = 0; v < t.n; v++) covered[v] = g.component[v] == 0 && t.X[3 * v] < 0.0 && t.X[3 * v + 1] > 1.0;
  sat_fill *fill = NULL;
  CHECK(sat_fill_create(&g, t.X, covered, &fill, NULL) == SAT_OK);
  const sat_fill_stats *st = sat_fill_get_stats(fill);
  size_t nc = 0;
  for (size_t v = 0; v < t.n; v++) nc += covered[v];
  CHECK(st->harmonic_vertices == g.component_size[0] - nc);
  CHECK(st->rigid_components == 1 && st->rigid_vertices == g.component_size[1]);
  CHECK(sat_fill_follows(fill, 1) == 0 && sat_fill_follows(fill, 0) == -1);
  double *vnew = malloc(3 * t.n * sizeof(double));
  const double tr[3] = {0.25, -1.5, 0.75};
  for (size_t v = 0; v < t.n; v++)
    for (int c = 0; c < 3; c++) vnew[3 * v + c] = covered[v] ? t.X[3 * v + c] + tr[c] : t.X[3 * v + c];
  CHECK(sat_fill_apply(fill, t.X, vnew, NULL) == SAT_OK);
  double worst = 0.0;
  for (size_t v = 0; v < t.n; v++)
    for (int c = 0; c < 3; c++) worst = fmax(worst, fabs(vnew[3 * v + c] - t.X[3 * v + c] - tr[c]));
  CHECK(worst < 1e-9);
  /* a rotation of the covered arm about its own axis turns the loose tube rigidly: edge lengths
   * of the second tube are kept */
  const double ang = 0.3, cs = cos(ang), sn = sin(ang);
  for (size_t v = 0; v < t.n; v++) {
    const double *x = t.X + 3 * v;
    if (covered[v]) {
      vnew[3 * v] = cs * x[0] - sn * x[2];
      vnew[3 * v + 1] = x[1];
      vnew[3 * v + 2] = sn * x[0] + cs * x[2];
    } else {
      memcpy(vnew + 3 * v, x, 3 * sizeof(double));
    }
  }
  CHECK(sat_fill_apply(fill, t.X, vnew, NULL) == SAT_OK);
  double edge_dev = 0.0, moved = 0.0;
  for (size_t v = 0; v < t.n; v++) {
    if (g.component[v] != 1) continue;
    moved = fmax(moved, sat_v3_dist(vnew + 3 * v, t.X + 3 * v));
    for (size_t e = g.ptr[v]; e < g.ptr[v + 1]; e++) {
      const size_t u = (size_t)g.col[e];
      edge_dev = fmax(edge_dev, fabs(sat_v3_dist(vnew + 3 * v, vnew + 3 * u) - g.len[e]));
    }
  }
  CHECK(edge_dev < 1e-9);
  CHECK(moved > 0.5);
  sat_fill_free(fill);
  free(vnew);
  free(covered);
  sat_split_free(&sp);
  sat_graph_free(&g);
  sat_kdtree_free(tree);
  free(t.X);
  free(t.T);
}

/* The whole transfer on the U tube driven by itself: regions "split" covers every vertex; a
 * translated source moves every vertex by exactly the translation, also when an explicit radius
 * leaves vertices uncovered (they follow) and with smoothing, on both transfers. */
static void test_transfer(void) {
  tube t = make_tubes(1);
  const sat_mesh target = {t.X, t.n, t.T, t.nt};
  const sat_source src = {t.X, t.n, t.T, t.nt};
  double pa[3 * 40], pb[3 * 40], ca[40], cb[40];
  sat_polyline la, lb;
  arm_line(-0.5, 2.8, 0.2, 0.0, pa, ca, 40, &la);
  arm_line(0.5, 2.8, 0.2, 0.0, pb, cb, 40, &lb);
  sat_pair pairs[2];
  for (int k = 0; k < 2; k++) {
    sat_pair_defaults(&pairs[k]);
    sat_sketch sk = {k ? pb : pa, 40, SAT_SKETCH_AS_IS, {0, 0, 0}, NULL};
    pairs[k].source_sketch = sk;
    pairs[k].target_sketch = sk;
  }
  double *P = malloc(3 * t.n * sizeof(double)), *Y = malloc(3 * t.n * sizeof(double));
  const double tr[3] = {0.1, 0.2, -0.3};
  for (size_t i = 0; i < 3 * t.n; i++) P[i] = t.X[i] + tr[i % 3];
  /* variants 0-2 on the MVC path (smoothing off / on), 3-5 the same regions under the gradient
   * transfer (the default) */
  for (int variant = 0; variant < 6; variant++) {
    sat_options o;
    sat_options_defaults(&o);
    o.transfer = variant < 3 ? SAT_TRANSFER_MVC : SAT_TRANSFER_GRADIENT;
    o.regions = SAT_REGIONS_SPLIT;
    o.eq52 = SAT_EQ52_OFF;
    o.solver = variant % 3 == 2 ? SAT_SOLVER_CHOLMOD : SAT_SOLVER_NONE;
    pairs[0].target_radius = pairs[1].target_radius = variant % 3 >= 1 ? 0.5 : 0.0;
    sat_transfer *x = NULL;
    sat_error err;
    CHECK(sat_transfer_create(&target, &src, 1, pairs, 2, &o, &x, &err) == SAT_OK);
    if (!x) {
      fprintf(stderr, "bind: %s\n", err.message);
      continue;
    }
    sat_transfer_info info;
    sat_transfer_get_info(x, &info);
    CHECK(info.transfer == o.transfer);
    if (variant % 3 == 0) {
      CHECK(info.covered_vertex_count == t.n);
      CHECK(info.followed_vertex_count == 0);
    } else {
      CHECK(info.covered_vertex_count < t.n);
      CHECK(info.followed_vertex_count == t.n - info.covered_vertex_count);
    }
    CHECK(info.component_count == 1);
    const double *frames[1] = {P};
    CHECK(sat_transfer_frame(x, frames, Y, &err) == SAT_OK);
    double worst = 0.0;
    for (size_t i = 0; i < 3 * t.n; i++) worst = fmax(worst, fabs(Y[i] - P[i]));
    CHECK(worst < 1e-8);
    /* the other arm of a pair's region is not in it */
    uint8_t *mask = malloc(t.n);
    CHECK(sat_transfer_get_roi(x, 0, 1, mask) == SAT_OK);
    size_t other = 0;
    for (size_t v = 0; v < t.n; v++) other += mask[v] && t.X[3 * v] > 0.0 && t.X[3 * v + 1] > 0.0;
    CHECK(other == 0);
    free(mask);
    sat_transfer_free(x);
  }
  free(P);
  free(Y);
  free(t.X);
  free(t.T);
}

/* The same two-tube target under the gradient transfer (both anchors, #14): the report names the
 * unreached component; under a bend of the source (not rigid, so the nearest pair's gradients differ
 * along the tube) the unreached tube keeps its edge lengths to 1e-9 relative, and its positions are
 * the fill's rigid follow (regions.c, the MVC path's rule: anchors' motion rest -> result) of the
 * gradient result, as the MVC path's are of its own (smoothing off there, so its result is the fill's
 * output); a translation moves everything by exactly t. On main before the fix the gradient transfer
 * turned the loose tube with the nearest pair (edges off by far more than 1e-9, no follow named under
 * the surface anchor). */
static void test_gradient_follows(const tube *t, const tube *one, const sat_pair *pair) {
  const sat_mesh target = {t->X, t->n, t->T, t->nt};
  const sat_source src = {one->X, one->n, one->T, one->nt};
  double *P = malloc(3 * one->n * sizeof(double)), *Y = malloc(3 * t->n * sizeof(double));
  double *F = malloc(3 * t->n * sizeof(double));
  uint8_t *mask = malloc(t->n);
  sat_kdtree *tree = NULL;
  sat_graph g;
  memset(&g, 0, sizeof g);
  CHECK(sat_kdtree_create(t->X, t->n, &tree, NULL) == SAT_OK);
  CHECK(sat_graph_build(&target, tree, &g, NULL) == SAT_OK);
  for (int variant = 0; variant < 3; variant++) {
    sat_options o;
    sat_options_defaults(&o);
    o.eq52 = SAT_EQ52_OFF;
    if (variant == 0) {
      o.transfer = SAT_TRANSFER_MVC;
      o.solver = SAT_SOLVER_NONE; /* its result is then the fill's output */
    }
    else o.transfer = SAT_TRANSFER_GRADIENT;
    if (variant == 2) o.gradient_anchor = SAT_ANCHOR_SURFACE;
    sat_transfer *x = NULL;
    sat_error err;
    CHECK(sat_transfer_create(&target, &src, 1, pair, 1, &o, &x, &err) == SAT_OK);
    if (!x) {
      fprintf(stderr, "bind (variant %d): %s\n", variant, err.message);
      continue;
    }
    sat_transfer_info info;
    sat_component_info ci;
    sat_transfer_get_info(x, &info);
    CHECK(info.component_count == 2 && info.rigid_component_count == 1 && info.rigid_vertex_count == one->n);
    CHECK(sat_transfer_get_component(x, 1, &ci) == SAT_OK && ci.follows == 0 && ci.covered_count == 0);
    /* the fill as the transfer builds it, over the transfer's cover (its one pair's target region) */
    CHECK(sat_transfer_get_roi(x, 0, 1, mask) == SAT_OK);
    size_t covered = 0;
    for (size_t v = 0; v < t->n; v++) covered += mask[v] != 0;
    CHECK(covered == info.covered_vertex_count);
    sat_fill *fill = NULL;
    CHECK(sat_fill_create(&g, t->X, mask, &fill, NULL) == SAT_OK);
    /* a bend: the arms' tips move sideways by 0.15 y^2 / 3 */
    for (size_t i = 0; i < one->n; i++) {
      const double *q = one->X + 3 * i;
      P[3 * i] = q[0] + 0.05 * q[1] * q[1];
      P[3 * i + 1] = q[1];
      P[3 * i + 2] = q[2] + 0.02 * q[1];
    }
    const double *frames[1] = {P};
    CHECK(sat_transfer_frame(x, frames, Y, &err) == SAT_OK);
    memcpy(F, Y, 3 * t->n * sizeof(double));
    if (fill) sat_fill_apply_rigid(fill, t->X, F);
    double worst_follow = 0.0, worst_edge = 0.0, moved = 0.0;
    for (size_t v = one->n; v < t->n; v++) {
      for (int c = 0; c < 3; c++) {
        worst_follow = fmax(worst_follow, fabs(F[3 * v + c] - Y[3 * v + c]));
        moved = fmax(moved, fabs(Y[3 * v + c] - t->X[3 * v + c]));
      }
    }
    for (size_t j = 0; j < t->nt; j++) {
      const int32_t *f = t->T + 3 * j;
      if ((size_t)f[0] < one->n) continue;
      for (int e = 0; e < 3; e++) {
        const size_t a = (size_t)f[e], b = (size_t)f[(e + 1) % 3];
        double l0 = 0.0, l1 = 0.0;
        for (int c = 0; c < 3; c++) {
          l0 += (t->X[3 * a + c] - t->X[3 * b + c]) * (t->X[3 * a + c] - t->X[3 * b + c]);
          l1 += (Y[3 * a + c] - Y[3 * b + c]) * (Y[3 * a + c] - Y[3 * b + c]);
        }
        worst_edge = fmax(worst_edge, fabs(sqrt(l1) / sqrt(l0) - 1.0));
      }
    }
    if (!(worst_follow < 1e-9 && worst_edge < 1e-9))
      fprintf(stderr, "variant %d: follow %.3g, edge %.3g, moved %.3g\n", variant, worst_follow, worst_edge, moved);
    CHECK(worst_follow < 1e-9);
    CHECK(worst_edge < 1e-9);
    CHECK(moved > 1e-3); /* the bend moves the anchors, so the follow is not the rest pose */
    /* a translation: everything by exactly t */
    const double tr[3] = {-0.2, 0.4, 0.1};
    for (size_t i = 0; i < 3 * one->n; i++) P[i] = one->X[i] + tr[i % 3];
    CHECK(sat_transfer_frame(x, frames, Y, &err) == SAT_OK);
    double worst = 0.0;
    for (size_t i = 0; i < 3 * t->n; i++) worst = fmax(worst, fabs(Y[i] - t->X[i] - tr[i % 3]));
    CHECK(worst < 1e-8);
    sat_fill_free(fill);
    sat_transfer_free(x);
  }
  sat_graph_free(&g);
  sat_kdtree_free(tree);
  free(P);
  free(Y);
  free(F);
  free(mask);
}

/* fill "rest" under the gradient transfer: a component no region reaches stays exactly at rest, as
 * on the MVC path (before, it took the nearest pair's gradients and moved with the bend). */
static void test_gradient_rest(const tube *t, const tube *one, const sat_pair *pair) {
  const sat_mesh target = {t->X, t->n, t->T, t->nt};
  const sat_source src = {one->X, one->n, one->T, one->nt};
  double *P = malloc(3 * one->n * sizeof(double)), *Y = malloc(3 * t->n * sizeof(double));
  for (size_t i = 0; i < one->n; i++) {
    const double *q = one->X + 3 * i;
    P[3 * i] = q[0] + 0.05 * q[1] * q[1];
    P[3 * i + 1] = q[1];
    P[3 * i + 2] = q[2] + 0.02 * q[1];
  }
  for (int anchor = 0; anchor < 2; anchor++) {
    sat_options o;
    sat_options_defaults(&o);
    o.transfer = SAT_TRANSFER_GRADIENT;
    o.fill = SAT_FILL_REST;
    o.gradient_anchor = anchor ? SAT_ANCHOR_SURFACE : SAT_ANCHOR_MVC;
    sat_transfer *x = NULL;
    sat_error err;
    CHECK(sat_transfer_create(&target, &src, 1, pair, 1, &o, &x, &err) == SAT_OK);
    if (!x) continue;
    const double *frames[1] = {P};
    CHECK(sat_transfer_frame(x, frames, Y, &err) == SAT_OK);
    double worst = 0.0, moved = 0.0;
    for (size_t i = 3 * one->n; i < 3 * t->n; i++) worst = fmax(worst, fabs(Y[i] - t->X[i]));
    for (size_t i = 0; i < 3 * one->n; i++) moved = fmax(moved, fabs(Y[i] - t->X[i]));
    if (worst != 0.0) fprintf(stderr, "rest (anchor %d): loose tube moved %.3g\n", anchor, worst);
    CHECK(worst == 0.0);
    CHECK(moved > 1e-2);
    sat_transfer_free(x);
  }
  free(P);
  free(Y);
}

/* fill "rest" under the gradient transfer, one component partly covered (an explicit target radius
 * cuts the region short of the tube's far end): every uncovered vertex stays exactly at rest, as on
 * the MVC path, while the covered ones move (before, the uncovered part was carried by the pair's
 * gradients and swung with it: the demo's cart shafts, 1.00 m). */
static void test_gradient_rest_partly_covered(const tube *one, const sat_pair *pair) {
  const sat_mesh target = {one->X, one->n, one->T, one->nt};
  const sat_source src = {one->X, one->n, one->T, one->nt};
  double *P = malloc(3 * one->n * sizeof(double)), *Y = malloc(3 * one->n * sizeof(double));
  uint8_t *mask = malloc(one->n);
  for (size_t i = 0; i < one->n; i++) {
    const double *q = one->X + 3 * i;
    P[3 * i] = q[0] + 0.05 * q[1] * q[1];
    P[3 * i + 1] = q[1];
    P[3 * i + 2] = q[2] + 0.02 * q[1];
  }
  sat_pair cut = *pair;
  cut.target_radius = 0.5;
  for (int variant = 0; variant < 3; variant++) {
    sat_options o;
    sat_options_defaults(&o);
    o.transfer = variant ? SAT_TRANSFER_GRADIENT : SAT_TRANSFER_MVC;
    o.fill = SAT_FILL_REST;
    o.regions = SAT_REGIONS_RADIUS;
    o.gradient_anchor = variant == 2 ? SAT_ANCHOR_SURFACE : SAT_ANCHOR_MVC;
    if (!variant) o.solver = SAT_SOLVER_NONE; /* the MVC path's smoothing would move the rest vertices */
    sat_transfer *x = NULL;
    sat_error err;
    CHECK(sat_transfer_create(&target, &src, 1, &cut, 1, &o, &x, &err) == SAT_OK);
    if (!x) {
      fprintf(stderr, "bind (variant %d): %s\n", variant, err.message);
      continue;
    }
    CHECK(sat_transfer_get_roi(x, 0, 1, mask) == SAT_OK);
    size_t covered = 0;
    for (size_t v = 0; v < one->n; v++) covered += mask[v] != 0;
    CHECK(covered > 0 && covered < one->n);
    const double *frames[1] = {P};
    CHECK(sat_transfer_frame(x, frames, Y, &err) == SAT_OK);
    double still = 0.0, moved = 0.0;
    for (size_t v = 0; v < one->n; v++)
      for (int c = 0; c < 3; c++) {
        const double dv = fabs(Y[3 * v + c] - one->X[3 * v + c]);
        if (mask[v]) moved = fmax(moved, dv);
        else still = fmax(still, dv);
      }
    if (still != 0.0) fprintf(stderr, "rest (variant %d): an uncovered vertex moved %.3g\n", variant, still);
    CHECK(still == 0.0);
    CHECK(moved > 1e-2);
    sat_transfer_free(x);
  }
  free(P);
  free(Y);
  free(mask);
}

/* A target of two loose tubes, one stroke on the first: the bind succeeds, the pair's region stays on
 * its component (pair info names it), the other component is reached by no stroke and follows the
 * first rigidly (sat_transfer_get_component names it); a translation moves both by exactly t. */
static void test_transfer_components(void) {
  tube t = make_tubes(2);
  tube one = make_tubes(1);
  const sat_mesh target = {t.X, t.n, t.T, t.nt};
  const sat_source src = {one.X, one.n, one.T, one.nt};
  double pa[3 * 40], ca[40];
  sat_polyline la;
  arm_line(-0.5, 2.8, 0.2, 0.0, pa, ca, 40, &la);
  sat_pair pair;
  sat_pair_defaults(&pair);
  sat_sketch sk = {pa, 40, SAT_SKETCH_AS_IS, {0, 0, 0}, NULL};
  pair.source_sketch = sk;
  pair.target_sketch = sk;
  sat_options o;
  sat_options_defaults(&o);
  CHECK(o.regions == SAT_REGIONS_SPLIT); /* the default */
  /* fill "follow" moves the unreached component rigidly: the MVC path's fill (the gradient transfer
   * below, test_gradient_follows) */
  o.transfer = SAT_TRANSFER_MVC;
  o.eq52 = SAT_EQ52_OFF;
  sat_transfer *x = NULL;
  sat_error err;
  CHECK(sat_transfer_create(&target, &src, 1, &pair, 1, &o, &x, &err) == SAT_OK);
  if (x) {
    sat_transfer_info info;
    sat_pair_info pi;
    sat_component_info ci;
    sat_transfer_get_info(x, &info);
    sat_transfer_get_pair_info(x, 0, &pi);
    CHECK(info.component_count == 2);
    CHECK(info.rigid_component_count == 1 && info.rigid_vertex_count == one.n);
    CHECK(info.covered_vertex_count == one.n);
    CHECK(pi.target_component == 0 && pi.target_component_size == one.n);
    CHECK(sat_transfer_get_component(x, 1, &ci) == SAT_OK);
    CHECK(ci.follows == 0 && ci.vertex_count == one.n && ci.first_vertex == one.n && ci.covered_count == 0);
    CHECK(sat_transfer_get_component(x, 0, &ci) == SAT_OK && ci.follows == -1 && ci.covered_count == one.n);
    CHECK(sat_transfer_get_component(x, 2, &ci) == SAT_ERROR_ARGUMENT);
    double *P = malloc(3 * one.n * sizeof(double)), *Y = malloc(3 * t.n * sizeof(double));
    const double tr[3] = {-0.2, 0.4, 0.1};
    for (size_t i = 0; i < 3 * one.n; i++) P[i] = one.X[i] + tr[i % 3];
    const double *frames[1] = {P};
    CHECK(sat_transfer_frame(x, frames, Y, &err) == SAT_OK);
    double worst = 0.0;
    for (size_t i = 0; i < 3 * t.n; i++) worst = fmax(worst, fabs(Y[i] - t.X[i] - tr[i % 3]));
    CHECK(worst < 1e-8);
    free(P);
    free(Y);
    sat_transfer_free(x);
  }
  test_gradient_follows(&t, &one, &pair);
  test_gradient_rest(&t, &one, &pair);
  test_gradient_rest_partly_covered(&one, &pair);
  free(t.X);
  free(t.T);
  free(one.X);
  free(one.T);
}

/* Out of memory at each allocation of the split and the fill in turn: a clean failure every time
 * (leaks are the sanitizer and valgrind runs' business), and success once nothing fails. */
#include "test_alloc.h"

static int split_and_fill(const tube *t, const sat_split_stroke *s) {
  const sat_mesh m = {t->X, t->n, t->T, t->nt};
  sat_kdtree *tree = NULL;
  sat_graph g;
  sat_split sp;
  sat_fill *fill = NULL;
  int ok = 0;
  if (sat_kdtree_create(t->X, t->n, &tree, NULL) == SAT_OK) {
    if (sat_graph_build(&m, tree, &g, NULL) == SAT_OK) {
      if (sat_split_compute(&g, t->X, tree, s, 1, &sp, NULL) == SAT_OK) {
        uint8_t *covered = calloc(t->n, 1);
        for (size_t e = sp.ptr[0]; e < sp.ptr[1]; e++) covered[sp.vertex[e]] = t->X[3 * (size_t)sp.vertex[e]] < 0.0;
        if (sat_fill_create(&g, t->X, covered, &fill, NULL) == SAT_OK) ok = 1;
        free(covered);
        sat_fill_free(fill);
        sat_split_free(&sp);
      }
      sat_graph_free(&g);
    }
    sat_kdtree_free(tree);
  }
  return ok;
}

static void test_out_of_memory(void) {
  tube t = make_tubes(2);
  double pa[3 * 40], ca[40];
  sat_split_stroke s;
  arm_line(-0.5, 2.8, 0.2, 0.0, pa, ca, 40, &s.line);
  s.band = s.extent = 0.3;
  const sat_allocator fi = {fi_malloc, fi_realloc, fi_free, NULL};
  sat_set_allocator(&fi);
  fail_countdown = -1;
  alloc_calls = 0;
  CHECK(split_and_fill(&t, &s));
  const long total = alloc_calls;
  CHECK(total > 10);
  int clean = 1;
  for (long i = 0; i < total; i++) {
    fail_countdown = i;
    if (split_and_fill(&t, &s)) clean = 0;
  }
  fail_countdown = -1;
  sat_set_allocator(NULL);
  CHECK(clean);
  free(t.X);
  free(t.T);
}

int main(void) {
  test_arms_apart();
  test_components_and_fill();
  test_transfer();
  test_transfer_components();
  test_out_of_memory();
  return check_report("test_regions");
}

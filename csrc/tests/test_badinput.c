/* test_badinput.c — the bad-input catalogue of issue 9 at the C API level (sat.h conventions;
 * SPEC §2–§5 validation, §10). Each case checks the status, that err carries the same status, a
 * stage and a one-line message naming the number involved, and that the caller's output buffer is
 * untouched on failure. Inputs the core must accept (duplicate vertices, holes, non-manifold edges,
 * isolated vertices, zero-area triangles) must give a finite result. A source whose vertex count
 * changes between frames cannot be seen through this API (frames are bare arrays); it is checked in
 * Python (engine.py). Scale invariance: the same transfer at scale 1e-8 and 1e8 gives the unit-scale
 * result scaled, to a relative tolerance. */
#include "check.h"
#include "sat.h"

#include <stdint.h>
#include <string.h>

typedef struct mesh {
  double *pos;
  int32_t *tri;
  size_t nv, nt;
} mesh;

/* Closed tube along y from 0 to 1, radius 0.2, `rings` x `around` side vertices plus two cap
 * centres; outward triangles. Room for `extra_v` more vertices and `extra_t` more triangles. */
static mesh tube(size_t rings, size_t around, size_t extra_v, size_t extra_t) {
  mesh m;
  m.nv = rings * around + 2;
  m.nt = 2 * (rings - 1) * around + 2 * around;
  m.pos = calloc(3 * (m.nv + extra_v), sizeof(double));
  m.tri = calloc(3 * (m.nt + extra_t), sizeof(int32_t));
  for (size_t i = 0; i < rings; i++)
    for (size_t j = 0; j < around; j++) {
      double a = 6.283185307179586 * (double)j / (double)around;
      double *p = m.pos + 3 * (i * around + j);
      p[0] = 0.2 * cos(a);
      p[1] = (double)i / (double)(rings - 1);
      p[2] = -0.2 * sin(a);
    }
  const int32_t bottom = (int32_t)(rings * around), top = bottom + 1;
  m.pos[3 * top + 1] = 1.0;
  size_t f = 0;
  for (size_t i = 0; i + 1 < rings; i++)
    for (size_t j = 0; j < around; j++) {
      int32_t a = (int32_t)(i * around + j), b = (int32_t)(i * around + (j + 1) % around);
      int32_t c = a + (int32_t)around, d = b + (int32_t)around;
      int32_t q[6] = {a, b, d, a, d, c};
      memcpy(m.tri + 3 * f, q, sizeof q);
      f += 2;
    }
  for (size_t j = 0; j < around; j++) {
    int32_t a = (int32_t)j, b = (int32_t)((j + 1) % around);
    int32_t c = (int32_t)((rings - 1) * around) + a, d = (int32_t)((rings - 1) * around) + b;
    int32_t q[6] = {bottom, b, a, top, c, d};
    memcpy(m.tri + 3 * f, q, sizeof q);
    f += 2;
  }
  return m;
}

static void free_mesh(mesh *m) {
  free(m->pos);
  free(m->tri);
}

static const double axis[] = {0.0, -0.1, 0.0, 0.0, 0.5, 0.0, 0.0, 1.1, 0.0};

static sat_pair axis_pair(const double *src_pts, size_t ns, const double *tgt_pts, size_t nt) {
  sat_pair p;
  sat_pair_defaults(&p);
  p.source_sketch.points = src_pts;
  p.source_sketch.point_count = ns;
  p.target_sketch.points = tgt_pts;
  p.target_sketch.point_count = nt;
  p.source_radius = 10.0;
  p.target_radius = 10.0;
  return p;
}

/* A bend of the rest frame: a smooth non-rigid source motion. */
static void bend(const double *pos, size_t nv, double amount, double *out) {
  for (size_t v = 0; v < nv; v++) {
    const double *p = pos + 3 * v;
    double a = amount * p[1];
    out[3 * v] = p[0] * cos(a) - p[1] * sin(a);
    out[3 * v + 1] = p[0] * sin(a) + p[1] * cos(a);
    out[3 * v + 2] = p[2];
  }
}

/* The error contract: same status, a stage, a non-empty single-line message containing `number`
 * (as text; NULL skips that part). */
static int names(const sat_error *err, sat_status st, const char *number) {
  if (err->status != st || err->stage == NULL || err->message[0] == '\0') return 0;
  if (strchr(err->message, '\n') != NULL) return 0;
  if (number != NULL && strstr(err->message, number) == NULL) {
    fprintf(stderr, "message does not name %s: \"%s\"\n", number, err->message);
    return 0;
  }
  return 1;
}

/* Runs create + one bent frame. Returns the first failing status (create or frame); on success
 * r_out (target nv x 3) holds the result; on failure it must still hold the sentinel. */
static sat_status run(const sat_mesh *target, const sat_source *src, const sat_pair *pairs, size_t np,
                      const sat_options *opt, double *r_out, sat_error *err) {
  sat_transfer *tr = NULL;
  sat_status st = sat_transfer_create(target, src, 1, pairs, np, opt, &tr, err);
  if (st != SAT_OK) {
    CHECK(tr == NULL);
    return st;
  }
  double *frame = malloc(3 * src->vertex_count * sizeof(double));
  bend(src->rest_positions, src->vertex_count, 0.6, frame);
  const double *frames[1] = {frame};
  st = sat_transfer_frame(tr, frames, r_out, err);
  free(frame);
  sat_transfer_free(tr);
  return st;
}

static const double SENTINEL = -12345.5;

static void fill_sentinel(double *out, size_t nv) {
  for (size_t i = 0; i < 3 * nv; i++) out[i] = SENTINEL;
}

static int untouched(const double *out, size_t nv) {
  for (size_t i = 0; i < 3 * nv; i++)
    if (out[i] != SENTINEL) return 0;
  return 1;
}

static int all_finite(const double *out, size_t nv) {
  for (size_t i = 0; i < 3 * nv; i++)
    if (!isfinite(out[i])) return 0;
  return 1;
}

/* Expects failure with status `want` and a message naming `number`. */
static void expect_fail(const char *what, const sat_mesh *target, const sat_source *src, const sat_pair *pairs,
                        size_t np, const sat_options *opt, sat_status want, const char *number) {
  double *out = malloc(3 * (target->vertex_count + 1) * sizeof(double));
  fill_sentinel(out, target->vertex_count);
  sat_error err;
  memset(&err, 0, sizeof err);
  sat_status st = run(target, src, pairs, np, opt, out, &err);
  if (st != want) fprintf(stderr, "%s: status %d (%s), expected %d: %s\n", what, st, sat_status_string(st), want,
                          st ? err.message : "");
  CHECK(st == want);
  if (st != SAT_OK) {
    CHECK(names(&err, st, number));
    CHECK(untouched(out, target->vertex_count));
  }
  free(out);
}

/* Expects success (or, where `allow` is a non-zero status, that status with a message) and a finite
 * result: for inputs that are odd but legal. */
static void expect_ok(const char *what, const sat_mesh *target, const sat_source *src, const sat_pair *pairs,
                      size_t np, const sat_options *opt, sat_status allow) {
  double *out = malloc(3 * (target->vertex_count + 1) * sizeof(double));
  fill_sentinel(out, target->vertex_count);
  sat_error err;
  sat_status st = run(target, src, pairs, np, opt, out, &err);
  if (st != SAT_OK) fprintf(stderr, "%s: status %d: %s\n", what, st, err.message);
  CHECK(st == SAT_OK || (allow != SAT_OK && st == allow));
  if (st == SAT_OK) CHECK(all_finite(out, target->vertex_count));
  else CHECK(names(&err, st, NULL) && untouched(out, target->vertex_count));
  free(out);
}

static void test_strokes(void) {
  mesh t = tube(6, 8, 0, 0);
  sat_mesh target = {t.pos, t.nv, t.tri, t.nt};
  sat_source src = {t.pos, t.nv, t.tri, t.nt};
  sat_pair p;

  p = axis_pair(axis, 0, axis, 3);
  expect_fail("empty source stroke", &target, &src, &p, 1, NULL, SAT_ERROR_GEOMETRY, "0");
  p = axis_pair(axis, 3, axis, 0);
  expect_fail("empty target stroke", &target, &src, &p, 1, NULL, SAT_ERROR_GEOMETRY, "0");
  p = axis_pair(axis, 3, axis, 1);
  expect_fail("one-point stroke", &target, &src, &p, 1, NULL, SAT_ERROR_GEOMETRY, "1");

  double bad[9];
  memcpy(bad, axis, sizeof bad);
  bad[7] = NAN; /* point 2 */
  p = axis_pair(axis, 3, bad, 3);
  expect_fail("NaN stroke", &target, &src, &p, 1, NULL, SAT_ERROR_ARGUMENT, "2");
  bad[7] = INFINITY;
  p = axis_pair(bad, 3, axis, 3);
  expect_fail("Inf stroke", &target, &src, &p, 1, NULL, SAT_ERROR_ARGUMENT, "2");

  /* All points the same: no length. */
  static const double still[] = {0, 0.5, 0, 0, 0.5, 0, 0, 0.5, 0};
  p = axis_pair(axis, 3, still, 3);
  expect_fail("zero-length stroke", &target, &src, &p, 1, NULL, SAT_ERROR_GEOMETRY, "3");

  /* Self-overlapping: up, back down and up again along the axis; legal but folded. */
  static const double fold[] = {0, 0.0, 0, 0, 1.0, 0, 0, 0.2, 0, 0, 0.9, 0};
  p = axis_pair(axis, 3, fold, 4);
  expect_ok("self-overlapping stroke", &target, &src, &p, 1, NULL, SAT_ERROR_GEOMETRY);

  /* Far from the mesh: a radius of 0.1 around a stroke 100 units away selects nothing. */
  static const double far[] = {100, 0, 0, 100, 1, 0};
  p = axis_pair(axis, 3, far, 2);
  p.target_radius = 0.1;
  expect_fail("stroke far from the mesh (empty ROI)", &target, &src, &p, 1, NULL, SAT_ERROR_GEOMETRY, NULL);
  free_mesh(&t);
}

static void test_meshes(void) {
  sat_pair p = axis_pair(axis, 3, axis, 3);
  sat_options opt;
  sat_options_defaults(&opt);

  { /* Degenerate triangle: a repeated vertex index, triangle 5. */
    mesh t = tube(6, 8, 0, 0);
    mesh s = tube(6, 8, 0, 0);
    t.tri[3 * 5 + 1] = t.tri[3 * 5];
    sat_mesh target = {t.pos, t.nv, t.tri, t.nt};
    sat_source src = {s.pos, s.nv, s.tri, s.nt};
    expect_fail("repeated vertex in a triangle", &target, &src, &p, 1, NULL, SAT_ERROR_ARGUMENT, "5");
    free_mesh(&t);
    free_mesh(&s);
  }
  { /* Index out of range in the source, triangle 7. */
    mesh t = tube(6, 8, 0, 0);
    mesh s = tube(6, 8, 0, 0);
    s.tri[3 * 7 + 2] = (int32_t)s.nv;
    sat_mesh target = {t.pos, t.nv, t.tri, t.nt};
    sat_source src = {s.pos, s.nv, s.tri, s.nt};
    expect_fail("index out of range", &target, &src, &p, 1, NULL, SAT_ERROR_ARGUMENT, "7");
    s.tri[3 * 7 + 2] = -1;
    expect_fail("negative index", &target, &src, &p, 1, NULL, SAT_ERROR_ARGUMENT, "7");
    free_mesh(&t);
    free_mesh(&s);
  }
  { /* NaN and Inf vertex 11 of the target. */
    mesh t = tube(6, 8, 0, 0);
    mesh s = tube(6, 8, 0, 0);
    t.pos[3 * 11 + 1] = NAN;
    sat_mesh target = {t.pos, t.nv, t.tri, t.nt};
    sat_source src = {s.pos, s.nv, s.tri, s.nt};
    expect_fail("NaN vertex", &target, &src, &p, 1, NULL, SAT_ERROR_ARGUMENT, "11");
    t.pos[3 * 11 + 1] = -INFINITY;
    expect_fail("Inf vertex", &target, &src, &p, 1, NULL, SAT_ERROR_ARGUMENT, "11");
    free_mesh(&t);
    free_mesh(&s);
  }
  { /* Zero-area triangle: vertex 9 moved onto the segment between two neighbours of a triangle
     * (distinct indices, collinear points). Legal input; the result must stay finite. */
    mesh t = tube(6, 8, 0, 0);
    mesh s = tube(6, 8, 0, 0);
    const int32_t *q = t.tri + 3 * 20;
    for (int c = 0; c < 3; c++) t.pos[3 * q[2] + c] = 0.5 * (t.pos[3 * q[0] + c] + t.pos[3 * q[1] + c]);
    sat_mesh target = {t.pos, t.nv, t.tri, t.nt};
    sat_source src = {s.pos, s.nv, s.tri, s.nt};
    expect_ok("zero-area target triangle", &target, &src, &p, 1, NULL, SAT_OK);
    sat_source src2 = {t.pos, t.nv, t.tri, t.nt};
    expect_ok("zero-area source triangle", &target, &src2, &p, 1, NULL, SAT_ERROR_GEOMETRY);
    free_mesh(&t);
    free_mesh(&s);
  }
  { /* Duplicate vertices: an extra vertex at vertex 3's position, used by a copy of a triangle
     * (split seam), and an isolated vertex used by nothing. */
    mesh t = tube(6, 8, 2, 1);
    mesh s = tube(6, 8, 0, 0);
    memcpy(t.pos + 3 * t.nv, t.pos + 9, 3 * sizeof(double));
    t.pos[3 * (t.nv + 1)] = 0.05; /* isolated, inside the tube */
    t.pos[3 * (t.nv + 1) + 1] = 0.5;
    memcpy(t.tri + 3 * t.nt, t.tri, 3 * sizeof(int32_t));
    for (int c = 0; c < 3; c++)
      if (t.tri[3 * t.nt + c] == 3) t.tri[3 * t.nt + c] = (int32_t)t.nv;
    t.nv += 2;
    t.nt += 1; /* also a non-manifold edge: triangle 0's other edge now has three faces */
    sat_mesh target = {t.pos, t.nv, t.tri, t.nt};
    sat_source src = {s.pos, s.nv, s.tri, s.nt};
    expect_ok("duplicate and isolated vertices, non-manifold edge (target)", &target, &src, &p, 1, NULL, SAT_OK);
    sat_source src2 = {t.pos, t.nv, t.tri, t.nt};
    sat_mesh target2 = {s.pos, s.nv, s.tri, s.nt};
    expect_ok("duplicate and isolated vertices, non-manifold edge (source)", &target2, &src2, &p, 1, NULL,
              SAT_ERROR_GEOMETRY);
    free_mesh(&t);
    free_mesh(&s);
  }
  { /* Holes: the top cap removed from the target and, separately, from the source. */
    mesh t = tube(6, 8, 0, 0);
    mesh s = tube(6, 8, 0, 0);
    size_t capless = 0;
    for (size_t f = 0; f < t.nt; f++)
      if (t.tri[3 * f] != (int32_t)(t.nv - 1)) memcpy(t.tri + 3 * capless++, t.tri + 3 * f, 3 * sizeof(int32_t));
    sat_mesh target = {t.pos, t.nv, t.tri, capless};
    sat_source src = {s.pos, s.nv, s.tri, s.nt};
    expect_ok("holed target", &target, &src, &p, 1, NULL, SAT_OK);
    sat_mesh target2 = {s.pos, s.nv, s.tri, s.nt};
    sat_source src2 = {t.pos, t.nv, t.tri, capless};
    expect_ok("holed source, paper hole rule", &target2, &src2, &p, 1, NULL, SAT_OK);
    opt.hole = SAT_HOLE_KEEP_CENTROID;
    expect_ok("holed source, keep-centroid rule", &target2, &src2, &p, 1, &opt, SAT_OK);
    sat_options_defaults(&opt);
    free_mesh(&t);
    free_mesh(&s);
  }
  { /* A source without triangles is no cage; a cloud target of 3 points is too small. */
    mesh t = tube(6, 8, 0, 0);
    sat_mesh target = {t.pos, t.nv, t.tri, t.nt};
    sat_source src = {t.pos, t.nv, NULL, 0};
    expect_fail("source without triangles", &target, &src, &p, 1, NULL, SAT_ERROR_GEOMETRY, "0");
    sat_source src2 = {t.pos, t.nv, t.tri, t.nt};
    sat_mesh cloud3 = {t.pos + 3 * 8, 3, NULL, 0};
    expect_fail("3-point cloud", &cloud3, &src2, &p, 1, NULL, SAT_ERROR_GEOMETRY, "3");
    sat_mesh cloud0 = {t.pos, 0, NULL, 0};
    expect_fail("empty target", &cloud0, &src2, &p, 1, NULL, SAT_ERROR_ARGUMENT, "no vertices");
    free_mesh(&t);
  }
}

/* Everything scaled by k (meshes, sketches, radii) gives the unit result scaled by k (the method
 * has no absolute length: SPEC §2.2 samples by the sketch length, §5.1 l by edge lengths, the
 * normalized weighting scales the target to unit diagonal). */
static void test_scale(double k) {
  mesh t = tube(8, 10, 0, 0);
  mesh s = tube(8, 10, 0, 0);
  for (size_t i = 0; i < 3 * s.nv; i++) s.pos[i] *= 1.3; /* a different-sized source */
  double *frame = malloc(3 * s.nv * sizeof(double));
  double *out1 = malloc(3 * t.nv * sizeof(double)), *outk = malloc(3 * t.nv * sizeof(double));
  double sa[9], ta[9];
  for (int i = 0; i < 9; i++) {
    sa[i] = 1.3 * axis[i];
    ta[i] = axis[i];
  }
  for (int pass = 0; pass < 2; pass++) {
    double f = pass == 0 ? 1.0 : k;
    if (pass == 1) {
      for (size_t i = 0; i < 3 * t.nv; i++) t.pos[i] *= k;
      for (size_t i = 0; i < 3 * s.nv; i++) s.pos[i] *= k;
      for (int i = 0; i < 9; i++) {
        sa[i] *= k;
        ta[i] *= k;
      }
    }
    sat_mesh target = {t.pos, t.nv, t.tri, t.nt};
    sat_source src = {s.pos, s.nv, s.tri, s.nt};
    sat_pair p = axis_pair(sa, 3, ta, 3);
    p.source_radius = 10.0 * f;
    p.target_radius = 10.0 * f;
    sat_transfer *tr = NULL;
    sat_error err;
    sat_status st = sat_transfer_create(&target, &src, 1, &p, 1, NULL, &tr, &err);
    CHECK(st == SAT_OK);
    if (st != SAT_OK) {
      fprintf(stderr, "scale %g: %s\n", f, err.message);
      break;
    }
    bend(s.pos, s.nv, 0.6 / f, frame); /* the same bend in scaled units */
    const double *frames[1] = {frame};
    st = sat_transfer_frame(tr, frames, pass == 0 ? out1 : outk, &err);
    CHECK(st == SAT_OK);
    if (st != SAT_OK) fprintf(stderr, "scale %g frame: %s\n", f, err.message);
    sat_transfer_free(tr);
  }
  double worst = 0.0;
  for (size_t i = 0; i < 3 * t.nv; i++) worst = fmax(worst, fabs(outk[i] / k - out1[i]));
  if (worst > 1e-6) fprintf(stderr, "scale %g: worst |out_k / k - out_1| = %g\n", k, worst);
  CHECK(worst <= 1e-6); /* the tube is 1 long: relative 1e-6 */
  free(frame);
  free(out1);
  free(outk);
  free_mesh(&t);
  free_mesh(&s);
}

/* W^d = 0 everywhere leaves the smoothing system without anything pinning translation: singular. */
static void test_zero_data_weight(sat_solver solver) {
  mesh t = tube(6, 8, 0, 0);
  sat_mesh target = {t.pos, t.nv, t.tri, t.nt};
  sat_source src = {t.pos, t.nv, t.tri, t.nt};
  sat_pair p = axis_pair(axis, 3, axis, 3);
  sat_options opt;
  sat_options_defaults(&opt);
  opt.transfer = SAT_TRANSFER_MVC; /* the smoothing's data weights: the paper's path */
  opt.solver = solver;
  opt.smoothing.data = 0.0;
  expect_fail("all data weights zero (global)", &target, &src, &p, 1, &opt, SAT_ERROR_SOLVER, NULL);
  sat_options_defaults(&opt);
  opt.transfer = SAT_TRANSFER_MVC;
  opt.solver = solver;
  p.smoothing.data = 0.0;
  /* A pair-level w^d = 0 is accepted: the pair's value reaches its 48 ROI vertices, but the two cap
   * centres are outside the ROI and keep the global w^d, which anchors the system (docs/reliability.md). */
  expect_ok("all data weights zero (pair)", &target, &src, &p, 1, &opt, SAT_ERROR_SOLVER);
  free_mesh(&t);
}

/* far_field outside [0, 1] or not a number: refused, naming the value; 0 and 1 are legal. */
static void test_far_field_option(void) {
  mesh t = tube(6, 8, 0, 0);
  sat_mesh target = {t.pos, t.nv, t.tri, t.nt};
  sat_source src = {t.pos, t.nv, t.tri, t.nt};
  sat_pair p = axis_pair(axis, 3, axis, 3);
  sat_options opt;
  sat_options_defaults(&opt);
  opt.far_field = -0.1;
  expect_fail("far_field -0.1", &target, &src, &p, 1, &opt, SAT_ERROR_ARGUMENT, "-0.1");
  opt.far_field = 2.0;
  expect_fail("far_field 2", &target, &src, &p, 1, &opt, SAT_ERROR_ARGUMENT, "2");
  opt.far_field = NAN;
  expect_fail("far_field NaN", &target, &src, &p, 1, &opt, SAT_ERROR_ARGUMENT, "nan");
  opt.far_field = 0.0;
  expect_ok("far_field 0 (exact)", &target, &src, &p, 1, &opt, SAT_OK);
  opt.far_field = 1.0;
  expect_ok("far_field 1", &target, &src, &p, 1, &opt, SAT_OK);
  free_mesh(&t);
}

/* A failing frame (NaN in the source positions, vertex 13) leaves the output as it was. */
static void test_frame_failure_keeps_output(void) {
  mesh t = tube(6, 8, 0, 0);
  sat_mesh target = {t.pos, t.nv, t.tri, t.nt};
  sat_source src = {t.pos, t.nv, t.tri, t.nt};
  sat_pair p = axis_pair(axis, 3, axis, 3);
  sat_transfer *tr = NULL;
  sat_error err;
  CHECK(sat_transfer_create(&target, &src, 1, &p, 1, NULL, &tr, &err) == SAT_OK);
  if (tr == NULL) {
    free_mesh(&t);
    return;
  }
  double *frame = malloc(3 * t.nv * sizeof(double)), *out = malloc(3 * t.nv * sizeof(double));
  bend(t.pos, t.nv, 0.5, frame);
  frame[3 * 13 + 2] = NAN;
  fill_sentinel(out, t.nv);
  const double *frames[1] = {frame};
  sat_status st = sat_transfer_frame(tr, frames, out, &err);
  CHECK(st == SAT_ERROR_ARGUMENT);
  CHECK(names(&err, st, "13"));
  CHECK(untouched(out, t.nv));
  /* NULL arguments. */
  CHECK(sat_transfer_frame(tr, NULL, out, &err) == SAT_ERROR_ARGUMENT && names(&err, SAT_ERROR_ARGUMENT, NULL));
  CHECK(sat_transfer_frame(tr, frames, NULL, &err) == SAT_ERROR_ARGUMENT);
  CHECK(sat_transfer_frame(NULL, frames, out, &err) == SAT_ERROR_ARGUMENT);
  CHECK(sat_transfer_inbetween(tr, t.pos, t.pos, NAN, out, &err) == SAT_ERROR_ARGUMENT);
  CHECK(untouched(out, t.nv));
  sat_transfer_free(tr);
  free(frame);
  free(out);
  free_mesh(&t);
}

static void test_null_arguments(void) {
  mesh t = tube(6, 8, 0, 0);
  sat_mesh target = {t.pos, t.nv, t.tri, t.nt};
  sat_source src = {t.pos, t.nv, t.tri, t.nt};
  sat_pair p = axis_pair(axis, 3, axis, 3);
  sat_transfer *tr = (sat_transfer *)&t; /* must be reset to NULL on failure */
  sat_error err;
  CHECK(sat_transfer_create(NULL, &src, 1, &p, 1, NULL, &tr, &err) == SAT_ERROR_ARGUMENT);
  CHECK(tr == NULL);
  CHECK(sat_transfer_create(&target, NULL, 1, &p, 1, NULL, &tr, &err) == SAT_ERROR_ARGUMENT);
  CHECK(sat_transfer_create(&target, &src, 1, NULL, 1, NULL, &tr, &err) == SAT_ERROR_ARGUMENT);
  CHECK(sat_transfer_create(&target, &src, 1, &p, 0, NULL, &tr, &err) == SAT_ERROR_ARGUMENT);
  CHECK(names(&err, SAT_ERROR_ARGUMENT, "0"));
  CHECK(sat_transfer_create(&target, &src, 1, &p, 1, NULL, NULL, &err) == SAT_ERROR_ARGUMENT);
  p.source = 4; /* no source 4 of 1 */
  CHECK(sat_transfer_create(&target, &src, 1, &p, 1, NULL, &tr, &err) == SAT_ERROR_ARGUMENT);
  CHECK(names(&err, SAT_ERROR_ARGUMENT, "4"));
  /* err may be NULL. */
  CHECK(sat_transfer_create(&target, &src, 1, &p, 1, NULL, &tr, NULL) == SAT_ERROR_ARGUMENT);
  free_mesh(&t);
}

int main(void) {
  test_strokes();
  test_meshes();
  test_scale(1e-8);
  test_scale(1e8);
  test_zero_data_weight(SAT_SOLVER_CHOLMOD);
  test_zero_data_weight(SAT_SOLVER_UMFPACK);
  test_frame_failure_keeps_output();
  test_far_field_option();
  test_null_arguments();
  return check_report("test_badinput");
}

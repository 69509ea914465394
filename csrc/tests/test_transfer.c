/* test_transfer.c — whole-pipeline invariants of sat_transfer_* (SPEC §10 items 8, 9, 10, 12) on
 * closed tubes built in code, plus bad input, cancellation and allocation-failure injection. */
#include "check.h"
#include "sat_internal.h"

#include <string.h>

/* A closed tube along y: `rings` rings of `around` vertices from y = 0 to y = height, radius r,
 * plus a centre vertex on each cap. Outward-oriented triangles. */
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
      double a = 2.0 * 3.14159265358979323846 * (double)j / (double)around;
      double *p = t.pos + 3 * (i * around + j);
      p[0] = r * cos(a);
      p[1] = height * (double)i / (double)(rings - 1);
      p[2] = -r * sin(a);
    }
  const size_t bottom = rings * around, top = bottom + 1;
  t.pos[3 * bottom] = 0; t.pos[3 * bottom + 1] = 0; t.pos[3 * bottom + 2] = 0;
  t.pos[3 * top] = 0; t.pos[3 * top + 1] = height; t.pos[3 * top + 2] = 0;
  size_t f = 0;
  for (size_t i = 0; i + 1 < rings; i++)
    for (size_t j = 0; j < around; j++) {
      int32_t a = (int32_t)(i * around + j), b = (int32_t)(i * around + (j + 1) % around);
      int32_t c = (int32_t)((i + 1) * around + j), d = (int32_t)((i + 1) * around + (j + 1) % around);
      int32_t *q = t.tri + 3 * f;
      q[0] = a; q[1] = b; q[2] = d; f++;
      q = t.tri + 3 * f;
      q[0] = a; q[1] = d; q[2] = c; f++;
    }
  for (size_t j = 0; j < around; j++) {
    int32_t a = (int32_t)j, b = (int32_t)((j + 1) % around);
    int32_t c = (int32_t)((rings - 1) * around + j), d = (int32_t)((rings - 1) * around + (j + 1) % around);
    int32_t *q = t.tri + 3 * f;
    q[0] = (int32_t)bottom; q[1] = b; q[2] = a; f++;
    q = t.tri + 3 * f;
    q[0] = (int32_t)top; q[1] = c; q[2] = d; f++;
  }
  return t;
}

static void free_tube(tube *t) {
  free(t->pos);
  free(t->tri);
}

/* A smooth non-rigid frame: bend the tube about z with angle proportional to height, and twist. */
static void bend(const tube *t, double amount, double *out) {
  for (size_t v = 0; v < t->nv; v++) {
    const double *p = t->pos + 3 * v;
    double a = amount * p[1];
    out[3 * v] = p[0] * cos(a) - p[1] * sin(a) + 0.05 * amount * p[1] * p[1];
    out[3 * v + 1] = p[0] * sin(a) + p[1] * cos(a);
    out[3 * v + 2] = p[2] * (1.0 + 0.1 * amount * p[1]);
  }
}

static const double axis[] = {0.0, -0.1, 0.0, 0.0, 0.5, 0.0, 0.0, 1.1, 0.0};

static sat_pair axis_pair(void) {
  sat_pair p;
  sat_pair_defaults(&p);
  p.source_sketch.points = axis;
  p.source_sketch.point_count = 3;
  p.target_sketch.points = axis;
  p.target_sketch.point_count = 3;
  p.source_radius = 10.0;
  p.target_radius = 10.0;
  return p;
}

/* Exact equality of values (memcmp would tell -0.0 from +0.0, which x + 0.0 turns into). */
static int same_values(const double *a, const double *b, size_t n) {
  for (size_t i = 0; i < 3 * n; i++)
    if (a[i] != b[i]) return 0;
  return 1;
}

static double max_diff(const double *a, const double *b, size_t n) {
  double m = 0.0;
  for (size_t i = 0; i < 3 * n; i++) m = fmax(m, fabs(a[i] - b[i]));
  return m;
}

/* SPEC §10.10: target = source, identical sketches, one ROI covering the mesh, whole-ROI window,
 * (5.2) off, no smoothing: every target vertex is a cage vertex (ON_VERTEX), so V = P(f). */
static void test_self_transfer(void) {
  tube t = make_tube(12, 16, 0.2, 1.0);
  sat_mesh target = {t.pos, t.nv, t.tri, t.nt};
  sat_source src = {t.pos, t.nv, t.tri, t.nt};
  sat_pair pair = axis_pair();
  pair.scale = 1.0;
  sat_options opt;
  sat_options_defaults(&opt);
  opt.transfer = SAT_TRANSFER_MVC; /* the paper's path (test_gradient.c: the gradient transfer) */
  opt.window = 0.0;
  opt.eq52 = SAT_EQ52_OFF;
  opt.solver = SAT_SOLVER_NONE;
  sat_transfer *tr = NULL;
  sat_error err;
  sat_status st = sat_transfer_create(&target, &src, 1, &pair, 1, &opt, &tr, &err);
  CHECK(st == SAT_OK);
  if (st != SAT_OK) {
    fprintf(stderr, "create: %s\n", err.message);
    free_tube(&t);
    return;
  }
  double *frame = malloc(3 * t.nv * sizeof(double)), *out = malloc(3 * t.nv * sizeof(double));
  bend(&t, 0.7, frame);
  const double *srcs[1] = {frame};
  CHECK(sat_transfer_frame(tr, srcs, out, &err) == SAT_OK);
  CHECK_NEAR(max_diff(out, frame, t.nv), 0.0, 1e-10);
  sat_transfer_info info;
  CHECK(sat_transfer_get_info(tr, &info) == SAT_OK);
  CHECK(info.covered_vertex_count == t.nv);
  CHECK(info.frames_evaluated == 1);
  sat_pair_info pi;
  CHECK(sat_transfer_get_pair_info(tr, 0, &pi) == SAT_OK);
  CHECK(pi.source_roi_count == t.nv && pi.target_roi_count == t.nv);
  CHECK_NEAR(pi.scale, 1.0, 0.0);
  sat_transfer_free(tr);
  free(frame);
  free(out);
  free_tube(&t);
}

/* The per-frame work is split over threads for large matrices: 1 and 2 threads give identical frames
 * (with the far-field compression on, its default, and off). The source is a finer tube than the
 * target, so rows are genuine MVC rows with far terms. */
static void test_threads_identical(void) {
  tube s = make_tube(32, 120, 0.2, 1.0), t = make_tube(24, 90, 0.25, 1.0);
  sat_mesh target = {t.pos, t.nv, t.tri, t.nt};
  sat_source src = {s.pos, s.nv, s.tri, s.nt};
  sat_pair pair = axis_pair();
  double *frame = malloc(3 * s.nv * sizeof(double));
  bend(&s, 0.7, frame);
  const double *srcs[1] = {frame};
  double *out[2] = {malloc(3 * t.nv * sizeof(double)), malloc(3 * t.nv * sizeof(double))};
  for (int far = 0; far < 2; far++) {
    size_t far_entries = 0;
    for (int threads = 1; threads <= 2; threads++) {
      sat_options opt;
      sat_options_defaults(&opt);
      opt.transfer = SAT_TRANSFER_MVC;
  opt.transfer = SAT_TRANSFER_MVC; /* the paper's path (test_gradient.c: the gradient transfer) */
      opt.threads = threads;
      if (!far) opt.far_field = 0.0;
      sat_transfer *tr = NULL;
      sat_error err;
      CHECK(sat_transfer_create(&target, &src, 1, &pair, 1, &opt, &tr, &err) == SAT_OK);
      if (!tr) continue;
      CHECK(sat_transfer_frame(tr, srcs, out[threads - 1], &err) == SAT_OK);
      sat_transfer_info info;
      CHECK(sat_transfer_get_info(tr, &info) == SAT_OK);
      far_entries = info.weight_far_entries;
      /* the matrix is large enough to be split (deform's DEFORM_MIN_WORK is 200000 entries) */
      CHECK(info.weight_nonzeros + 4 * info.weight_far_entries >= 200000);
      sat_transfer_free(tr);
    }
    CHECK(same_values(out[0], out[1], t.nv));
    CHECK(far ? far_entries > 0 : far_entries == 0);
  }
  free(out[0]);
  free(out[1]);
  free(frame);
  free_tube(&s);
  free_tube(&t);
}

/* SPEC §10.8: a static source gives back the rest pose, exactly without smoothing and to solver
 * precision with it; frame 0 always reproduces the rest pose. Different tessellations. */
static void test_static_source(sat_solver solver) {
  tube s = make_tube(10, 12, 0.2, 1.0), t = make_tube(17, 23, 0.25, 1.0);
  sat_mesh target = {t.pos, t.nv, t.tri, t.nt};
  sat_source src = {s.pos, s.nv, s.tri, s.nt};
  sat_pair pairs[2] = {axis_pair(), axis_pair()};
  /* two overlapping parts: lower and upper half */
  static const double lower[] = {0, 0.0, 0, 0, 0.6, 0}, upper[] = {0, 0.4, 0, 0, 1.0, 0};
  pairs[0].source_sketch.points = pairs[0].target_sketch.points = lower;
  pairs[1].source_sketch.points = pairs[1].target_sketch.points = upper;
  pairs[0].source_sketch.point_count = pairs[0].target_sketch.point_count = 2;
  pairs[1].source_sketch.point_count = pairs[1].target_sketch.point_count = 2;
  pairs[0].source_radius = pairs[0].target_radius = 0.45;
  pairs[1].source_radius = pairs[1].target_radius = 0.45;
  sat_options opt;
  sat_options_defaults(&opt);
  opt.transfer = SAT_TRANSFER_MVC; /* the paper's path (test_gradient.c: the gradient transfer) */
  opt.solver = solver;
  sat_transfer *tr = NULL;
  sat_error err;
  sat_status st = sat_transfer_create(&target, &src, 1, pairs, 2, &opt, &tr, &err);
  CHECK(st == SAT_OK);
  if (st != SAT_OK) {
    fprintf(stderr, "create: %s\n", err.message);
  } else {
    double *out = malloc(3 * t.nv * sizeof(double));
    const double *srcs[1] = {s.pos};
    CHECK(sat_transfer_frame(tr, srcs, out, &err) == SAT_OK);
    if (solver == SAT_SOLVER_NONE) CHECK(same_values(out, t.pos, t.nv));
    else CHECK_NEAR(max_diff(out, t.pos, t.nv), 0.0, 1e-8); /* solver precision on a unit-size model */
    sat_transfer_free(tr);
    free(out);
  }
  free_tube(&s);
  free_tube(&t);
}

/* SPEC §10.9: translate the source by tau with R_len s = 1 and one ROI covering the target: every
 * covered vertex moves by exactly tau, (5.2) is the identity, alignment shifts 0, and smoothing
 * returns X + tau. */
static void test_translation(sat_solver solver) {
  tube s = make_tube(10, 12, 0.2, 1.0), t = make_tube(15, 19, 0.19, 1.0);
  sat_mesh target = {t.pos, t.nv, t.tri, t.nt};
  sat_source src = {s.pos, s.nv, s.tri, s.nt};
  sat_pair pair = axis_pair();
  pair.scale = 1.0;
  sat_options opt;
  sat_options_defaults(&opt);
  opt.transfer = SAT_TRANSFER_MVC; /* the paper's path (test_gradient.c: the gradient transfer) */
  opt.solver = solver;
  sat_transfer *tr = NULL;
  sat_error err;
  sat_status st = sat_transfer_create(&target, &src, 1, &pair, 1, &opt, &tr, &err);
  CHECK(st == SAT_OK);
  if (st == SAT_OK) {
    const double tau[3] = {0.3, -0.2, 0.7};
    double *moved = malloc(3 * s.nv * sizeof(double)), *out = malloc(3 * t.nv * sizeof(double));
    for (size_t v = 0; v < s.nv; v++)
      for (int c = 0; c < 3; c++) moved[3 * v + c] = s.pos[3 * v + c] + tau[c];
    const double *srcs[1] = {moved};
    CHECK(sat_transfer_frame(tr, srcs, out, &err) == SAT_OK);
    double dev = 0.0;
    for (size_t v = 0; v < t.nv; v++)
      for (int c = 0; c < 3; c++) dev = fmax(dev, fabs(out[3 * v + c] - t.pos[3 * v + c] - tau[c]));
    CHECK_NEAR(dev, 0.0, solver == SAT_SOLVER_NONE ? 1e-12 : 1e-8);
    sat_transfer_free(tr);
    free(moved);
    free(out);
  } else {
    fprintf(stderr, "create: %s\n", err.message);
  }
  free_tube(&s);
  free_tube(&t);
}

/* SPEC §10.12: the corrected eq. (12) hits the key frames exactly and is the linear blend. */
static void test_inbetween(void) {
  tube t = make_tube(8, 10, 0.2, 1.0);
  sat_mesh target = {t.pos, t.nv, t.tri, t.nt};
  sat_source src = {t.pos, t.nv, t.tri, t.nt};
  sat_pair pair = axis_pair();
  pair.target_radius = 0.3; /* leaves the cap centres and the far rings partly uncovered */
  sat_options opt;
  sat_options_defaults(&opt);
  opt.transfer = SAT_TRANSFER_MVC; /* the paper's path (test_gradient.c: the gradient transfer) */
  opt.eq52 = SAT_EQ52_OFF;
  opt.align = SAT_ALIGN_OFF;
  opt.solver = SAT_SOLVER_NONE;
  sat_transfer *tr = NULL;
  sat_error err;
  CHECK(sat_transfer_create(&target, &src, 1, &pair, 1, &opt, &tr, &err) == SAT_OK);
  if (!tr) {
    fprintf(stderr, "create: %s\n", err.message);
    free_tube(&t);
    return;
  }
  double *a = malloc(3 * t.nv * sizeof(double)), *b = malloc(3 * t.nv * sizeof(double));
  double *out = malloc(3 * t.nv * sizeof(double));
  bend(&t, 0.3, a);
  bend(&t, -0.5, b);
  CHECK(sat_transfer_inbetween(tr, a, b, 0.0, out, &err) == SAT_OK);
  CHECK(same_values(out, a, t.nv));
  CHECK(sat_transfer_inbetween(tr, a, b, 1.0, out, &err) == SAT_OK);
  CHECK(same_values(out, b, t.nv));
  CHECK(sat_transfer_inbetween(tr, a, b, 0.25, out, &err) == SAT_OK);
  double dev = 0.0;
  for (size_t i = 0; i < 3 * t.nv; i++) dev = fmax(dev, fabs(out[i] - (0.75 * a[i] + 0.25 * b[i])));
  CHECK_NEAR(dev, 0.0, 1e-15);
  CHECK(sat_transfer_inbetween(tr, a, b, 1.5, out, &err) == SAT_ERROR_ARGUMENT);
  sat_transfer_free(tr);
  free(a);
  free(b);
  free(out);
  free_tube(&t);
}

static void test_bad_input(void) {
  tube t = make_tube(8, 10, 0.2, 1.0);
  sat_mesh target = {t.pos, t.nv, t.tri, t.nt};
  sat_source src = {t.pos, t.nv, t.tri, t.nt};
  sat_transfer *tr = (sat_transfer *)&t; /* must be reset to NULL on failure */
  sat_error err;
  sat_pair pair = axis_pair();

  /* sketch far from the mesh: empty ROI, the message names the pair and the distance */
  static const double far_line[] = {5, 5, 5, 5, 6, 5};
  pair.target_sketch.points = far_line;
  pair.target_sketch.point_count = 2;
  pair.target_radius = 0.1;
  CHECK(sat_transfer_create(&target, &src, 1, &pair, 1, NULL, &tr, &err) == SAT_ERROR_GEOMETRY);
  CHECK(tr == NULL);
  CHECK(strstr(err.message, "pair 0") != NULL && strstr(err.message, "empty") != NULL);
  CHECK(err.index == 0);

  pair = axis_pair();
  pair.source = 3;
  CHECK(sat_transfer_create(&target, &src, 1, &pair, 1, NULL, &tr, &err) == SAT_ERROR_ARGUMENT);
  CHECK(strstr(err.message, "source 3") != NULL);

  double nan_line[6] = {0, 0, 0, 0, NAN, 0};
  pair = axis_pair();
  pair.source_sketch.points = nan_line;
  pair.source_sketch.point_count = 2;
  CHECK(sat_transfer_create(&target, &src, 1, &pair, 1, NULL, &tr, &err) == SAT_ERROR_ARGUMENT);

  pair = axis_pair();
  pair.source_sketch.point_count = 1;
  CHECK(sat_transfer_create(&target, &src, 1, &pair, 1, NULL, &tr, &err) == SAT_ERROR_GEOMETRY);
  CHECK(strstr(err.message, "1 point") != NULL);

  pair = axis_pair();
  pair.weight = 0.0;
  CHECK(sat_transfer_create(&target, &src, 1, &pair, 1, NULL, &tr, &err) == SAT_ERROR_ARGUMENT);
  pair = axis_pair();
  pair.rotation[0] = 2.0;
  CHECK(sat_transfer_create(&target, &src, 1, &pair, 1, NULL, &tr, &err) == SAT_ERROR_ARGUMENT);
  CHECK(sat_transfer_create(&target, &src, 1, &pair, 0, NULL, &tr, &err) == SAT_ERROR_ARGUMENT);

  /* a projected sketch whose rays all miss */
  pair = axis_pair();
  static const double beside[] = {3, 0.2, 0, 3, 0.8, 0};
  pair.target_sketch.points = beside;
  pair.target_sketch.point_count = 2;
  pair.target_sketch.mode = SAT_SKETCH_SURFACE;
  pair.target_sketch.view[2] = 1.0;
  CHECK(sat_transfer_create(&target, &src, 1, &pair, 1, NULL, &tr, &err) == SAT_ERROR_GEOMETRY);
  CHECK(strstr(err.message, "hit") != NULL);

  /* a frame with a NaN coordinate is refused and the output buffer is untouched */
  pair = axis_pair();
  CHECK(sat_transfer_create(&target, &src, 1, &pair, 1, NULL, &tr, &err) == SAT_OK);
  if (tr) {
    double *frame = malloc(3 * t.nv * sizeof(double)), *out = malloc(3 * t.nv * sizeof(double));
    memcpy(frame, t.pos, 3 * t.nv * sizeof(double));
    frame[3 * 5 + 1] = NAN;
    for (size_t i = 0; i < 3 * t.nv; i++) out[i] = 42.0;
    const double *srcs[1] = {frame};
    CHECK(sat_transfer_frame(tr, srcs, out, &err) == SAT_ERROR_ARGUMENT);
    CHECK(strstr(err.message, "vertex 5") != NULL);
    int untouched = 1;
    for (size_t i = 0; i < 3 * t.nv; i++) untouched &= out[i] == 42.0;
    CHECK(untouched);
    sat_transfer_free(tr);
    free(frame);
    free(out);
  }
  sat_transfer_free(NULL);
  free_tube(&t);
}

static int cancel_at_weights(void *user, const char *stage, double f) {
  (void)f;
  int *calls = user;
  (*calls)++;
  return strcmp(stage, "weights") == 0;
}

static void test_cancel(void) {
  tube t = make_tube(8, 10, 0.2, 1.0);
  sat_mesh target = {t.pos, t.nv, t.tri, t.nt};
  sat_source src = {t.pos, t.nv, t.tri, t.nt};
  sat_pair pair = axis_pair();
  sat_options opt;
  sat_options_defaults(&opt);
  opt.transfer = SAT_TRANSFER_MVC; /* the paper's path (test_gradient.c: the gradient transfer) */
  int calls = 0;
  opt.progress = cancel_at_weights;
  opt.progress_user = &calls;
  sat_transfer *tr = NULL;
  sat_error err;
  CHECK(sat_transfer_create(&target, &src, 1, &pair, 1, &opt, &tr, &err) == SAT_ERROR_CANCELLED);
  CHECK(tr == NULL);
  CHECK(calls > 0);
  free_tube(&t);
}

/* Fault injection: fail the n-th allocation for every n a bind makes; each must fail cleanly with
 * out-of-memory (ASan/valgrind see the leaks if a path forgets to free). */
static long alloc_countdown = -1;
static long alloc_count = 0;
static void *fail_malloc(void *u, size_t s) {
  (void)u;
  alloc_count++;
  if (alloc_countdown >= 0 && alloc_countdown-- == 0) return NULL;
  return malloc(s);
}
static void *fail_realloc(void *u, void *p, size_t s) {
  (void)u;
  alloc_count++;
  if (alloc_countdown >= 0 && alloc_countdown-- == 0) return NULL;
  return realloc(p, s);
}
static void plain_free(void *u, void *p) {
  (void)u;
  free(p);
}

static void test_allocation_failures(void) {
  tube t = make_tube(6, 8, 0.2, 1.0);
  sat_mesh target = {t.pos, t.nv, t.tri, t.nt};
  sat_source src = {t.pos, t.nv, t.tri, t.nt};
  sat_pair pair = axis_pair();
  sat_options opt;
  sat_options_defaults(&opt);
  opt.transfer = SAT_TRANSFER_MVC; /* the paper's path (test_gradient.c: the gradient transfer) */
  opt.solver = SAT_SOLVER_NONE; /* SuiteSparse allocates through its own malloc */
  opt.threads = 1;
  sat_allocator a = {fail_malloc, fail_realloc, plain_free, NULL};
  sat_set_allocator(&a);
  alloc_countdown = -1;
  alloc_count = 0;
  sat_transfer *tr = NULL;
  sat_error err;
  CHECK(sat_transfer_create(&target, &src, 1, &pair, 1, &opt, &tr, &err) == SAT_OK);
  sat_transfer_free(tr);
  const long total = alloc_count;
  CHECK(total > 10);
  int all_oom = 1;
  for (long n = 0; n < total; n++) {
    alloc_countdown = n;
    tr = NULL;
    sat_status st = sat_transfer_create(&target, &src, 1, &pair, 1, &opt, &tr, &err);
    if (st != SAT_ERROR_OUT_OF_MEMORY || tr != NULL) {
      all_oom = 0;
      fprintf(stderr, "allocation %ld of %ld: status %d (%s)\n", n, total, (int)st, err.message);
      sat_transfer_free(tr);
    }
  }
  CHECK(all_oom);
  alloc_countdown = -1;
  sat_set_allocator(NULL);
  free_tube(&t);
}

int main(void) {
  test_self_transfer();
  test_static_source(SAT_SOLVER_NONE);
  test_static_source(SAT_SOLVER_UMFPACK);
  test_static_source(SAT_SOLVER_CHOLMOD);
  test_translation(SAT_SOLVER_NONE);
  test_translation(SAT_SOLVER_CHOLMOD);
  test_inbetween();
  test_threads_identical();
  test_bad_input();
  test_cancel();
  test_allocation_failures();
  return check_report("test_transfer");
}

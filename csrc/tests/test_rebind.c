/* test_rebind.c — sat_transfer_rebind: a rebind after a change to one pair reuses the other pairs'
 * stages (and the regions and the smoothing factor when their inputs are unchanged), and every
 * frame it gives is bit for bit a fresh bind's, in both transfers and both region rules; a rebind
 * that fails or is cancelled half-way leaves the previous transfer exactly as it was. */
#include "check.h"
#include "sat_internal.h"

#include <math.h>
#include <string.h>

#define RING 12
#define ARMS 3
#define ARM_POINTS 24

/* A comb: a horizontal tube (the back, along x) with ARMS vertical tubes hanging from it, welded
 * into one closed mesh is more than a test needs: the arms are separate closed tubes that touch the
 * back, which the bind treats as one target with ARMS + 1 components. */
typedef struct mesh {
  double *X;
  int32_t *T;
  size_t n, nt;
} mesh;

static void add_tube(mesh *m, const double a[3], const double b[3], double r, size_t rings) {
  const size_t base = m->n;
  double axis[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]};
  const double len = sqrt(axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]);
  for (int c = 0; c < 3; c++) axis[c] /= len;
  /* two normals of the axis */
  double u[3] = {0, 0, 1};
  if (fabs(axis[2]) > 0.9) u[0] = 1, u[2] = 0;
  double v[3] = {axis[1] * u[2] - axis[2] * u[1], axis[2] * u[0] - axis[0] * u[2], axis[0] * u[1] - axis[1] * u[0]};
  const double vl = sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
  for (int c = 0; c < 3; c++) v[c] /= vl;
  double w[3] = {axis[1] * v[2] - axis[2] * v[1], axis[2] * v[0] - axis[0] * v[2], axis[0] * v[1] - axis[1] * v[0]};
  for (size_t i = 0; i < rings; i++) {
    const double s = (double)i / (double)(rings - 1);
    for (int j = 0; j < RING; j++) {
      const double t = 2 * 3.14159265358979323846 * j / RING;
      double *x = m->X + 3 * m->n++;
      for (int c = 0; c < 3; c++) x[c] = a[c] + s * (b[c] - a[c]) + r * (cos(t) * v[c] + sin(t) * w[c]);
    }
  }
  for (size_t i = 0; i + 1 < rings; i++)
    for (int j = 0; j < RING; j++) {
      const int32_t p = (int32_t)(base + i * RING + j), q = (int32_t)(base + i * RING + (j + 1) % RING);
      int32_t *f = m->T + 3 * m->nt;
      f[0] = p, f[1] = q, f[2] = q + RING, f[3] = p, f[4] = q + RING, f[5] = p + RING;
      m->nt += 2;
    }
  for (int end = 0; end < 2; end++) {
    const int32_t centre = (int32_t)m->n;
    double *x = m->X + 3 * m->n++;
    for (int c = 0; c < 3; c++) x[c] = end ? b[c] : a[c];
    const size_t ring0 = base + (end ? (rings - 1) * RING : 0);
    for (int j = 0; j < RING; j++) {
      int32_t *f = m->T + 3 * m->nt++;
      const int32_t p = (int32_t)(ring0 + j), q = (int32_t)(ring0 + (j + 1) % RING);
      f[0] = centre, f[1] = end ? p : q, f[2] = end ? q : p;
    }
  }
}

/* The comb, scaled by `size` (source 1, target 1.3: different meshes, same layout). */
static mesh make_comb(double size) {
  mesh m;
  m.X = malloc(3 * 4000 * sizeof(double));
  m.T = malloc(3 * 8000 * sizeof(int32_t));
  m.n = m.nt = 0;
  for (int k = 0; k < ARMS; k++) {
    const double a[3] = {size * (1.0 * k), 0.0, 0.0}, b[3] = {size * (1.0 * k + 0.15), size * -2.0, 0.0};
    add_tube(&m, a, b, size * 0.2, 20);
  }
  return m;
}

/* Arm k's centre line, from the back down (inside the tube). */
static void arm_line(double size, int k, double shift, double *pts) {
  for (int i = 0; i < ARM_POINTS; i++) {
    const double s = 0.05 + 0.9 * i / (double)(ARM_POINTS - 1);
    pts[3 * i] = size * (1.0 * k + 0.15 * s) + shift;
    pts[3 * i + 1] = size * -2.0 * s;
    pts[3 * i + 2] = 0.0;
  }
}

typedef struct job {
  mesh src, tgt;
  double spts[ARMS][3 * ARM_POINTS], tpts[ARMS][3 * ARM_POINTS];
  sat_pair pairs[ARMS];
  sat_options o;
  double *frame;   /* a bent source frame */
} job;

static void job_init(job *j, sat_transfer_rule transfer, sat_region_rule regions) {
  j->src = make_comb(1.0);
  j->tgt = make_comb(1.3);
  for (int k = 0; k < ARMS; k++) {
    arm_line(1.0, k, 0.0, j->spts[k]);
    arm_line(1.3, k, 0.0, j->tpts[k]);
    sat_pair_defaults(&j->pairs[k]);
    const sat_sketch s = {j->spts[k], ARM_POINTS, SAT_SKETCH_AS_IS, {0, 0, 0}, NULL};
    const sat_sketch t = {j->tpts[k], ARM_POINTS, SAT_SKETCH_AS_IS, {0, 0, 0}, NULL};
    j->pairs[k].source_sketch = s;
    j->pairs[k].target_sketch = t;
    if (regions == SAT_REGIONS_RADIUS) j->pairs[k].source_radius = 0.45, j->pairs[k].target_radius = 0.6;
  }
  sat_options_defaults(&j->o);
  j->o.transfer = transfer;
  j->o.regions = regions;
  j->o.solver = SAT_SOLVER_CHOLMOD;
  /* each arm swings about the back by its own angle: a motion no single rigid map makes */
  j->frame = malloc(3 * j->src.n * sizeof(double));
  for (size_t v = 0; v < j->src.n; v++) {
    const double *x = j->src.X + 3 * v;
    const double a = 0.3 * (1.0 + floor(x[0] + 0.5)) * (x[1] < -0.2 ? 1.0 : 0.0);
    j->frame[3 * v] = x[0] + sin(a) * -x[1];
    j->frame[3 * v + 1] = x[1] * cos(a);
    j->frame[3 * v + 2] = x[2] + 0.05 * x[1] * x[1];
  }
}

static void job_free(job *j) {
  free(j->src.X), free(j->src.T), free(j->tgt.X), free(j->tgt.T), free(j->frame);
}

static sat_status bind(job *j, sat_transfer *previous, sat_transfer **r) {
  const sat_mesh target = {j->tgt.X, j->tgt.n, j->tgt.T, j->tgt.nt};
  const sat_source src = {j->src.X, j->src.n, j->src.T, j->src.nt};
  sat_error err;
  sat_status st = sat_transfer_rebind(previous, &target, &src, 1, j->pairs, ARMS, &j->o, r, &err);
  if (st != SAT_OK && st != SAT_ERROR_CANCELLED && st != SAT_ERROR_GEOMETRY && st != SAT_ERROR_OUT_OF_MEMORY)
    fprintf(stderr, "bind: %s\n", err.message);
  return st;
}

/* The frame of transfer x (3 n doubles, malloc'd). */
static double *frame_of(job *j, sat_transfer *x) {
  double *out = malloc(3 * j->tgt.n * sizeof(double));
  const double *frames[1] = {j->frame};
  sat_error err;
  CHECK(sat_transfer_frame(x, frames, out, &err) == SAT_OK);
  return out;
}

/* Rebinds *x (consumed) after the job changed, binds the same job afresh, and checks that both give
 * the same frame to the bit; *x becomes the rebind. Returns what the rebind reused. */
static sat_reuse_info rebind_matches_fresh(job *j, sat_transfer **x) {
  sat_reuse_info r;
  memset(&r, 0, sizeof r);
  sat_transfer *fresh = NULL, *again = NULL;
  CHECK(bind(j, NULL, &fresh) == SAT_OK);
  CHECK(bind(j, *x, &again) == SAT_OK);
  if (!fresh || !again) {
    sat_transfer_free(fresh);
    return r;
  }
  *x = again;
  double *a = frame_of(j, again), *b = frame_of(j, fresh);
  CHECK(memcmp(a, b, 3 * j->tgt.n * sizeof(double)) == 0);
  sat_transfer_info ia, ib;
  sat_transfer_get_info(again, &ia);
  sat_transfer_get_info(fresh, &ib);
  CHECK(ia.covered_vertex_count == ib.covered_vertex_count && ia.weight_nonzeros == ib.weight_nonzeros);
  CHECK(sat_transfer_get_reuse(again, &r) == SAT_OK);
  sat_reuse_info none;
  CHECK(sat_transfer_get_reuse(fresh, &none) == SAT_OK && none.pairs_reused == 0 && none.sketches_reused == 0);
  free(a), free(b);
  sat_transfer_free(fresh);
  return r;
}

static void test_rebind(sat_transfer_rule transfer, sat_region_rule regions) {
  job j;
  job_init(&j, transfer, regions);
  sat_transfer *x = NULL;
  CHECK(bind(&j, NULL, &x) == SAT_OK);
  if (!x) {
    job_free(&j);
    return;
  }
  const int mvc = transfer == SAT_TRANSFER_MVC;
  /* nothing changed: everything is taken (under gradient its factored system too) */
  sat_reuse_info r = rebind_matches_fresh(&j, &x);
  CHECK(r.pairs_reused == ARMS && r.sketches_reused == 2 * ARMS);
  CHECK(r.factor_reused == 1);
  CHECK(r.regions_reused == (regions == SAT_REGIONS_SPLIT));
  /* one pair's scale: the other pairs, the sketches, the regions and the smoothing factor stay */
  j.pairs[1].scale = 1.45;
  r = rebind_matches_fresh(&j, &x);
  CHECK(r.pairs_reused == ARMS - 1 && r.sketches_reused == 2 * ARMS);
  CHECK(r.factor_reused == mvc);
  CHECK(r.regions_reused == (regions == SAT_REGIONS_SPLIT));
  /* one pair's target stroke: with split regions the split is made again (a neighbour's region may
   * change with it); the changed pair is bound again */
  arm_line(1.3, 2, 0.04, j.tpts[2]);
  r = rebind_matches_fresh(&j, &x);
  CHECK(r.sketches_reused == 2 * ARMS - 1);
  CHECK(r.pairs_reused <= ARMS - 1);
  CHECK(r.regions_reused == 0);
  /* one pair's weight: its regions, map and weights stay */
  j.pairs[0].weight = 2.0;
  r = rebind_matches_fresh(&j, &x);
  CHECK(r.pairs_reused == ARMS);
  CHECK(r.gradient_reused == (mvc ? 0 : ARMS));
  /* a key scale on one pair's motion: its weights are made again; under gradient its searches are
   * the same (its map is), their displacement factors not */
  const sat_key keys[2] = {{0.0, 1.0, 1.5}, {1.0, 1.0, 0.5}};
  j.pairs[0].keys = keys;
  j.pairs[0].key_count = 2;
  r = rebind_matches_fresh(&j, &x);
  CHECK(r.pairs_reused == ARMS - 1);
  CHECK(r.gradient_reused == (mvc ? 0 : ARMS));
  sat_transfer_free(x);
  job_free(&j);
}

/* The gradient transfer's searches (gradient.c, "Rebind"): a pair whose map is unchanged keeps its
 * key while its cover changes (a pair of given scale whose target radius grows, then shrinks back):
 * target triangles that no pair covered, searched among any mapped triangle, are then covered and
 * searched among the pair's own cell's, and back. A rebind must take only the answers to the same
 * question. */
static void test_gradient_questions(void) {
  job j;
  job_init(&j, SAT_TRANSFER_GRADIENT, SAT_REGIONS_RADIUS);
  for (int k = 0; k < ARMS; k++) j.pairs[k].scale = 0.8; /* not a copy: the own cells' searches */
  /* slivers on the source's arm 0 (rings 4, 8, 12 moved next to the following ring): the own cell's
   * candidates leave them out, so that a search among them differs from one among all triangles */
  for (size_t ring = 4; ring <= 12; ring += 4)
    for (size_t v = ring * RING; v < (ring + 1) * RING; v++)
      for (int c = 0; c < 3; c++) j.src.X[3 * v + c] += 0.9 * (j.src.X[3 * (v + RING) + c] - j.src.X[3 * v + c]);
  /* pair 0's strokes run down the upper half of arm 0 only; its radius 0.3 leaves the lower half out */
  j.pairs[0].source_sketch.point_count = j.pairs[0].target_sketch.point_count = ARM_POINTS / 2;
  j.pairs[0].target_radius = 0.3;
  sat_transfer *x = NULL;
  CHECK(bind(&j, NULL, &x) == SAT_OK);
  if (!x) {
    job_free(&j);
    return;
  }
  sat_transfer_info info;
  sat_transfer_get_info(x, &info);
  CHECK(info.covered_vertex_count < j.tgt.n - 30); /* the lower half of arm 0 is uncovered */
  sat_reuse_info r = rebind_matches_fresh(&j, &x);
  CHECK(r.gradient_reused == ARMS && r.pairs_reused == ARMS);
  /* pair 0 covers all of its arm: its regions and weights are made again, its map is the same */
  j.pairs[0].target_radius = 2.0;
  r = rebind_matches_fresh(&j, &x);
  sat_transfer_get_info(x, &info);
  CHECK(info.covered_vertex_count == j.tgt.n);
  CHECK(r.pairs_reused == ARMS - 1 && r.gradient_reused == ARMS);
  /* and half again */
  j.pairs[0].target_radius = 0.3;
  r = rebind_matches_fresh(&j, &x);
  CHECK(r.pairs_reused == ARMS - 1 && r.gradient_reused == ARMS);
  /* a key scale on its motion: its searches are the same, their displacement factors not */
  const sat_key keys[2] = {{0.0, 1.0, 1.5}, {1.0, 1.0, 0.5}};
  j.pairs[0].keys = keys;
  j.pairs[0].key_count = 2;
  r = rebind_matches_fresh(&j, &x);
  CHECK(r.pairs_reused == ARMS - 1 && r.gradient_reused == ARMS);
  /* its map changes: its searches are made again */
  j.pairs[0].scale = 0.9;
  r = rebind_matches_fresh(&j, &x);
  CHECK(r.gradient_reused == ARMS - 1);
  sat_transfer_free(x);
  job_free(&j);
}

static int cancel_after_factorize(void *user, const char *stage, double f) {
  (void)user;
  return strcmp(stage, "factorize") == 0 && f >= 1.0;
}

/* The gradient system's factorization is kept when the matrix is the same: under the surface anchor
 * a pair whose target does not coincide with its mapped source has no data weight of its own, so a
 * change to its scale changes its searches but not the matrix; under the MVC anchor the data weights
 * follow its rows, and the matrix is factored again. */
static void test_gradient_factor(sat_gradient_anchor anchor) {
  job j;
  job_init(&j, SAT_TRANSFER_GRADIENT, SAT_REGIONS_RADIUS);
  j.o.gradient_anchor = anchor;
  for (int k = 0; k < ARMS; k++) j.pairs[k].scale = 0.8;
  sat_transfer *x = NULL;
  CHECK(bind(&j, NULL, &x) == SAT_OK);
  if (!x) {
    job_free(&j);
    return;
  }
  j.pairs[1].scale = 0.85;
  sat_reuse_info r = rebind_matches_fresh(&j, &x);
  CHECK(r.gradient_reused == ARMS - 1);
  CHECK(r.factor_reused == (anchor == SAT_ANCHOR_SURFACE));
  /* and again from the rebind, whose factorization it now owns */
  j.pairs[2].scale = 0.85;
  r = rebind_matches_fresh(&j, &x);
  CHECK(r.factor_reused == (anchor == SAT_ANCHOR_SURFACE));
  /* a rebind cancelled after it took the factorization leaves it to the previous transfer */
  double *before = frame_of(&j, x);
  j.pairs[0].scale = 0.85;
  j.o.progress = cancel_after_factorize;
  sat_transfer *y = (sat_transfer *)&j;
  CHECK(bind(&j, x, &y) == SAT_ERROR_CANCELLED);
  CHECK(y == NULL);
  j.o.progress = NULL;
  double *after = frame_of(&j, x);
  CHECK(memcmp(before, after, 3 * j.tgt.n * sizeof(double)) == 0);
  free(before), free(after);
  sat_transfer_free(x);
  job_free(&j);
}

static int cancel_at_weights(void *user, const char *stage, double f) {
  (void)f;
  int *calls = user;
  return strcmp(stage, "weights") == 0 && ++*calls >= 1;
}

/* A rebind that fails after it borrowed from the previous transfer (a region is empty; a cancel)
 * leaves the previous one as it was: the same frame to the bit, and it still frees cleanly. */
static void test_failed_rebind_keeps_previous(void) {
  job j;
  job_init(&j, SAT_TRANSFER_MVC, SAT_REGIONS_RADIUS);
  sat_transfer *x = NULL;
  CHECK(bind(&j, NULL, &x) == SAT_OK);
  if (!x) {
    job_free(&j);
    return;
  }
  double *before = frame_of(&j, x);
  /* pair 2's target stroke moved away from the mesh: pairs 0 and 1 are borrowed, then pair 2 fails */
  arm_line(1.3, 2, 50.0, j.tpts[2]);
  sat_transfer *y = (sat_transfer *)&j; /* must become NULL */
  CHECK(bind(&j, x, &y) == SAT_ERROR_GEOMETRY);
  CHECK(y == NULL);
  double *after = frame_of(&j, x);
  CHECK(memcmp(before, after, 3 * j.tgt.n * sizeof(double)) == 0);
  free(after);
  /* cancelled at the weights */
  arm_line(1.3, 2, 0.0, j.tpts[2]);
  j.pairs[2].scale = 1.2;
  int calls = 0;
  j.o.progress = cancel_at_weights;
  j.o.progress_user = &calls;
  CHECK(bind(&j, x, &y) == SAT_ERROR_CANCELLED);
  CHECK(y == NULL);
  after = frame_of(&j, x);
  CHECK(memcmp(before, after, 3 * j.tgt.n * sizeof(double)) == 0);
  free(after);
  free(before);
  sat_transfer_free(x);
  job_free(&j);
}

/* Out of memory at allocations spread over a whole rebind (the first 40, then about 80 more evenly
 * spaced): each fails cleanly and leaves the previous transfer's frame bit-identical, or, when the
 * failed allocation had a fallback, succeeds with a fresh bind's frame. Leaks are the sanitizer
 * run's business (make sanitize runs this file under ASan with leak detection). */
#include "test_alloc.h"

static void test_out_of_memory(void) {
  job j;
  job_init(&j, SAT_TRANSFER_MVC, SAT_REGIONS_SPLIT);
  j.o.threads = 1; /* the injector is single-threaded */
  sat_transfer *x = NULL, *y = NULL;
  CHECK(bind(&j, NULL, &x) == SAT_OK);
  if (!x) {
    job_free(&j);
    return;
  }
  double *before = frame_of(&j, x);
  j.pairs[1].scale = 1.45;
  sat_transfer *fresh = NULL;
  CHECK(bind(&j, NULL, &fresh) == SAT_OK);
  double *want = fresh ? frame_of(&j, fresh) : NULL;
  sat_transfer_free(fresh);
  const sat_allocator fi = {fi_malloc, fi_realloc, fi_free, NULL};
  sat_set_allocator(&fi);
  fail_countdown = -1;
  alloc_calls = 0;
  CHECK(bind(&j, x, &y) == SAT_OK); /* counts a rebind's allocations (x consumed) */
  const long total = alloc_calls;
  sat_transfer_free(y);
  CHECK(total > 50);
  int kept = 1, right = 1, failures = 0;
  for (long i = 0; i < total && want; i += i < 40 ? 1 : total / 80 + 1) {
    j.pairs[1].scale = 0.0;
    fail_countdown = -1;
    x = NULL;
    bind(&j, NULL, &x); /* a new previous (its own allocations do not fail) */
    j.pairs[1].scale = 1.45;
    fail_countdown = i;
    y = NULL;
    const sat_status st = bind(&j, x, &y);
    fail_countdown = -1;
    if (st == SAT_OK) {
      double *got = frame_of(&j, y);
      right &= memcmp(got, want, 3 * j.tgt.n * sizeof(double)) == 0;
      free(got);
      sat_transfer_free(y);
    } else {
      failures++;
      double *got = frame_of(&j, x);
      kept &= memcmp(got, before, 3 * j.tgt.n * sizeof(double)) == 0 && y == NULL;
      free(got);
      sat_transfer_free(x);
    }
  }
  sat_set_allocator(NULL);
  CHECK(kept);
  CHECK(right);
  CHECK(failures > 20);
  free(before);
  free(want);
  job_free(&j);
}

int main(void) {
  test_rebind(SAT_TRANSFER_MVC, SAT_REGIONS_SPLIT);
  test_rebind(SAT_TRANSFER_MVC, SAT_REGIONS_RADIUS);
  test_rebind(SAT_TRANSFER_GRADIENT, SAT_REGIONS_SPLIT);
  test_rebind(SAT_TRANSFER_GRADIENT, SAT_REGIONS_RADIUS);
  test_gradient_questions();
  test_gradient_factor(SAT_ANCHOR_SURFACE);
  test_gradient_factor(SAT_ANCHOR_MVC);
  test_failed_rebind_keeps_previous();
  test_out_of_memory();
  return check_report("rebind");
}

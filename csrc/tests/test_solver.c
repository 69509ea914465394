/*
 * test_solver.c — triplets to CSC and the factor-once sparse solvers (SPEC §5.6, §10 item 11):
 * duplicates summed and rows sorted; a random SPD system solved by UMFPACK and CHOLMOD agrees to
 * 1e-10 with a small residual; reusing a factorization matches a fresh one; a singular matrix is an
 * error for both (UMFPACK's warning is an error), an indefinite one for CHOLMOD names the column;
 * int32 overflow and NaN inputs are argument errors; every solution is finite. Also the interleaved
 * parallel loop of threads.c (every item once, blocks dealt out in turn).
 */
#include "check.h"
#include "sat_internal.h"

#include <math.h>
#include <stdint.h>
#include <string.h>

static uint64_t rng_state = 12345;

static double urand(void) {
  rng_state = rng_state * 6364136223846793005ull + 1442695040888963407ull;
  return ((double)(rng_state >> 11) / 9007199254740992.0) * 2.0 - 1.0;
}

static size_t urand_index(size_t n) {
  rng_state = rng_state * 6364136223846793005ull + 1442695040888963407ull;
  return (size_t)((rng_state >> 33) % n);
}

/* y = m x for a CSC matrix */
static void csc_mul(const sat_csc *m, const double *x, double *y) {
  memset(y, 0, m->n * sizeof *y);
  for (size_t j = 0; j < m->n; j++)
    for (int32_t k = m->colptr[j]; k < m->colptr[j + 1]; k++) y[m->row[k]] += m->val[k] * x[j];
}

static double norm2(const double *x, size_t n) {
  double s = 0.0;
  for (size_t i = 0; i < n; i++) s += x[i] * x[i];
  return sqrt(s);
}

static double csc_get(const sat_csc *m, size_t i, size_t j) {
  for (int32_t k = m->colptr[j]; k < m->colptr[j + 1]; k++)
    if ((size_t)m->row[k] == i) return m->val[k];
  return 0.0;
}

static void test_triplets(void) {
  /* 3x3 with duplicates and unsorted input: golden result */
  const int32_t ti[] = {2, 0, 1, 0, 2, 2, 1};
  const int32_t tj[] = {0, 0, 1, 0, 0, 2, 1};
  const double tx[] = {1.0, 2.0, 3.0, 0.5, 4.0, 6.0, -1.0};
  sat_csc m;
  sat_error err;
  CHECK(sat_csc_from_triplets(3, ti, tj, tx, 7, &m, &err) == SAT_OK);
  CHECK(m.n == 3);
  CHECK(m.colptr[0] == 0 && m.colptr[1] == 2 && m.colptr[2] == 3 && m.colptr[3] == 4);
  CHECK(m.row[0] == 0 && m.row[1] == 2 && m.row[2] == 1 && m.row[3] == 2);
  CHECK(m.val[0] == 2.5 && m.val[1] == 5.0 && m.val[2] == 2.0 && m.val[3] == 6.0);
  sat_csc_free(&m);
  CHECK(m.colptr == NULL && m.n == 0);
  sat_csc_free(NULL);

  /* random: matches a dense accumulation, rows strictly increasing */
  enum { N = 60, NZ = 5000 };
  static int32_t ri[NZ], rj[NZ];
  static double rx[NZ], dense[N][N];
  memset(dense, 0, sizeof dense);
  for (size_t k = 0; k < NZ; k++) {
    ri[k] = (int32_t)urand_index(N);
    rj[k] = (int32_t)urand_index(N);
    rx[k] = urand();
    dense[ri[k]][rj[k]] += rx[k];
  }
  CHECK(sat_csc_from_triplets(N, ri, rj, rx, NZ, &m, &err) == SAT_OK);
  int sorted = 1;
  double worst = 0.0;
  for (size_t j = 0; j < N; j++)
    for (int32_t k = m.colptr[j]; k < m.colptr[j + 1]; k++) {
      if (k > m.colptr[j] && m.row[k] <= m.row[k - 1]) sorted = 0;
    }
  for (size_t i = 0; i < N; i++)
    for (size_t j = 0; j < N; j++) worst = fmax(worst, fabs(csc_get(&m, i, j) - dense[i][j]));
  CHECK(sorted);
  CHECK(worst <= 1e-13);
  sat_csc_free(&m);

  /* errors */
  const int32_t bad_i[] = {3};
  const int32_t zero_j[] = {0};
  const double one[] = {1.0}, nan_x[] = {NAN};
  CHECK(sat_csc_from_triplets(3, bad_i, zero_j, one, 1, &m, &err) == SAT_ERROR_ARGUMENT);
  CHECK(strstr(err.message, "3") != NULL);
  CHECK(sat_csc_from_triplets(3, zero_j, zero_j, nan_x, 1, &m, &err) == SAT_ERROR_ARGUMENT);
  CHECK(sat_csc_from_triplets((size_t)INT32_MAX + 1, zero_j, zero_j, one, 1, &m, &err) == SAT_ERROR_ARGUMENT);
  CHECK(strstr(err.message, "32-bit") != NULL);
  CHECK(sat_csc_from_triplets(3, NULL, zero_j, one, 1, &m, &err) == SAT_ERROR_ARGUMENT);
}

/* A random sparse SPD matrix B^T B + diag, n x n, about `per_row` entries per row of B. */
static sat_status random_spd(size_t n, size_t per_row, sat_csc *r_m) {
  const size_t rows = 2 * n;
  const size_t nz = rows * per_row * per_row + n;
  int32_t *ti = sat_malloc(nz * sizeof *ti), *tj = sat_malloc(nz * sizeof *tj);
  double *tx = sat_malloc(nz * sizeof *tx);
  size_t t = 0;
  sat_status st = SAT_ERROR_OUT_OF_MEMORY;
  if (ti && tj && tx) {
    for (size_t r = 0; r < rows; r++) {
      int32_t idx[8];
      double val[8];
      for (size_t a = 0; a < per_row; a++) {
        /* banded-ish plus random long-range couplings */
        idx[a] = (int32_t)(a == 0 ? r % n : (a == 1 ? (r + 1) % n : urand_index(n)));
        val[a] = urand();
      }
      for (size_t a = 0; a < per_row; a++)
        for (size_t b = 0; b < per_row; b++) {
          ti[t] = idx[a], tj[t] = idx[b], tx[t] = val[a] * val[b];
          t++;
        }
    }
    for (size_t i = 0; i < n; i++) ti[t] = tj[t] = (int32_t)i, tx[t++] = 0.05;
    st = sat_csc_from_triplets(n, ti, tj, tx, t, r_m, NULL);
  }
  sat_free(ti);
  sat_free(tj);
  sat_free(tx);
  return st;
}

static void test_spd_both(void) {
  const size_t n = 1500, nrhs = 3;
  sat_csc m;
  sat_error err;
  CHECK(random_spd(n, 3, &m) == SAT_OK);
  double *b = sat_malloc(n * nrhs * sizeof *b), *yu = sat_malloc(n * nrhs * sizeof *yu);
  double *yc = sat_malloc(n * nrhs * sizeof *yc), *y2 = sat_malloc(n * nrhs * sizeof *y2);
  double *r = sat_malloc(n * sizeof *r);
  for (size_t k = 0; k < n * nrhs; k++) b[k] = urand();
  sat_factor *fu = NULL, *fc = NULL;
  double t0 = sat_now();
  CHECK(sat_factor_create(&m, SAT_SOLVER_UMFPACK, &fu, &err) == SAT_OK);
  double t1 = sat_now();
  CHECK(sat_factor_create(&m, SAT_SOLVER_CHOLMOD, &fc, &err) == SAT_OK);
  double t2 = sat_now();
  CHECK(fu && fc);
  CHECK(sat_factor_solve(fu, b, yu, nrhs, &err) == SAT_OK);
  double t3 = sat_now();
  CHECK(sat_factor_solve(fc, b, yc, nrhs, &err) == SAT_OK);
  double t4 = sat_now();
  printf("random SPD n=%zu nnz=%d: factor UMFPACK %.1f ms, CHOLMOD %.1f ms; 3 solves UMFPACK %.2f ms, CHOLMOD %.2f ms\n",
         n, m.colptr[n], 1e3 * (t1 - t0), 1e3 * (t2 - t1), 1e3 * (t3 - t2), 1e3 * (t4 - t3));
  double worst = 0.0, scale = 0.0;
  for (size_t k = 0; k < n * nrhs; k++) {
    worst = fmax(worst, fabs(yu[k] - yc[k]));
    scale = fmax(scale, fabs(yc[k]));
  }
  CHECK(worst <= 1e-10 * scale);
  /* residual of each column, both back-ends */
  for (size_t c = 0; c < nrhs; c++) {
    for (int s = 0; s < 2; s++) {
      csc_mul(&m, (s ? yc : yu) + c * n, r);
      for (size_t i = 0; i < n; i++) r[i] -= b[c * n + i];
      CHECK(norm2(r, n) <= 1e-10 * norm2(b + c * n, n));
    }
  }
  /* reuse: a second solve with the same factor is identical; a fresh factor agrees */
  CHECK(sat_factor_solve(fc, b, y2, nrhs, &err) == SAT_OK);
  CHECK(memcmp(y2, yc, n * nrhs * sizeof *y2) == 0);
  sat_factor *fresh = NULL;
  CHECK(sat_factor_create(&m, SAT_SOLVER_CHOLMOD, &fresh, &err) == SAT_OK);
  CHECK(sat_factor_solve(fresh, b, y2, nrhs, &err) == SAT_OK);
  worst = 0.0;
  for (size_t k = 0; k < n * nrhs; k++) worst = fmax(worst, fabs(y2[k] - yc[k]));
  CHECK(worst <= 1e-12 * scale);
  /* fewer right-hand sides after more: the workspace is re-shaped (BLAS may round differently) */
  CHECK(sat_factor_solve(fc, b, y2, 1, &err) == SAT_OK);
  worst = 0.0;
  for (size_t k = 0; k < n; k++) worst = fmax(worst, fabs(y2[k] - yc[k]));
  CHECK(worst <= 1e-13 * scale);
  /* NaN right-hand side: argument error, output untouched */
  memcpy(y2, yc, n * sizeof *y2);
  b[7] = NAN;
  CHECK(sat_factor_solve(fc, b, y2, 1, &err) == SAT_ERROR_ARGUMENT);
  CHECK(sat_factor_solve(fu, b, y2, 1, &err) == SAT_ERROR_ARGUMENT);
  CHECK(err.index == 7);
  CHECK(memcmp(y2, yc, n * sizeof *y2) == 0);
  for (size_t k = 0; k < n * nrhs; k++) CHECK(isfinite(yu[k]) && isfinite(yc[k]));
  sat_factor_free(fresh);
  sat_factor_free(fu);
  sat_factor_free(fc);
  sat_factor_free(NULL);
  sat_csc_free(&m);
  sat_free(b);
  sat_free(yu);
  sat_free(yc);
  sat_free(y2);
  sat_free(r);
}

/* Graph Laplacian of a path (PSD, constant null vector) plus optional extra diagonal. */
static sat_status path_laplacian(size_t n, double shift_last, sat_csc *r_m) {
  int32_t ti[4 * 64], tj[4 * 64];
  double tx[4 * 64];
  size_t t = 0;
  for (size_t i = 0; i + 1 < n; i++) {
    const int32_t a = (int32_t)i, b = (int32_t)i + 1;
    ti[t] = a, tj[t] = a, tx[t++] = 1.0;
    ti[t] = b, tj[t] = b, tx[t++] = 1.0;
    ti[t] = a, tj[t] = b, tx[t++] = -1.0;
    ti[t] = b, tj[t] = a, tx[t++] = -1.0;
  }
  ti[t] = tj[t] = (int32_t)(n - 1), tx[t++] = shift_last;
  return sat_csc_from_triplets(n, ti, tj, tx, t, r_m, NULL);
}

static void test_failures(void) {
  sat_csc m;
  sat_error err;
  sat_factor *f = NULL;
  /* exact zero column (structurally present zeros): UMFPACK's "singular" warning is an error */
  {
    const int32_t ti[] = {0, 1, 2, 2, 1}, tj[] = {0, 1, 2, 1, 2};
    const double tx[] = {2.0, 0.0, 1.0, 0.0, 0.0};
    CHECK(sat_csc_from_triplets(3, ti, tj, tx, 5, &m, &err) == SAT_OK);
    sat_error_clear(&err);
    CHECK(sat_factor_create(&m, SAT_SOLVER_UMFPACK, &f, &err) == SAT_ERROR_SOLVER);
    CHECK(f == NULL);
    CHECK(strcmp(err.stage, "solver") == 0);
    /* the warning itself (status 1) is the error, not only the rcond safety net */
    CHECK(strstr(err.message, "singular") != NULL && strstr(err.message, "status 1") != NULL &&
          strstr(err.message, "reciprocal condition") != NULL);
    printf("UMFPACK singular: %s\n", err.message);
    CHECK(sat_factor_create(&m, SAT_SOLVER_CHOLMOD, &f, &err) == SAT_ERROR_SOLVER);
    CHECK(f == NULL);
    CHECK(err.index == 1);
    CHECK(strstr(err.message, "column 1") != NULL);
    printf("CHOLMOD not SPD: %s\n", err.message);
    sat_csc_free(&m);
  }
  /* PSD but singular Laplacian (rounding may hide the zero pivot): still refused by both */
  {
    CHECK(path_laplacian(40, 0.0, &m) == SAT_OK);
    CHECK(sat_factor_create(&m, SAT_SOLVER_UMFPACK, &f, &err) == SAT_ERROR_SOLVER);
    CHECK(f == NULL);
    CHECK(sat_factor_create(&m, SAT_SOLVER_CHOLMOD, &f, &err) == SAT_ERROR_SOLVER);
    CHECK(f == NULL);
    sat_csc_free(&m);
    /* anchored (one positive diagonal shift) it is SPD: both succeed and agree */
    CHECK(path_laplacian(40, 1.0, &m) == SAT_OK);
    sat_factor *fu = NULL, *fc = NULL;
    CHECK(sat_factor_create(&m, SAT_SOLVER_UMFPACK, &fu, &err) == SAT_OK);
    CHECK(sat_factor_create(&m, SAT_SOLVER_CHOLMOD, &fc, &err) == SAT_OK);
    double b[40], yu[40], yc[40];
    for (int i = 0; i < 40; i++) b[i] = (i == 0) ? 1.0 : 0.0;
    CHECK(sat_factor_solve(fu, b, yu, 1, &err) == SAT_OK);
    CHECK(sat_factor_solve(fc, b, yc, 1, &err) == SAT_OK);
    /* golden: a unit load at the free end of a chain of unit springs anchored at node 39 stretches
     * every spring by 1, so node i moves by 40 - i */
    for (int i = 0; i < 40; i++) {
      CHECK_NEAR(yu[i], 40.0 - i, 1e-11);
      CHECK_NEAR(yc[i], 40.0 - i, 1e-11);
    }
    sat_factor_free(fu);
    sat_factor_free(fc);
    sat_csc_free(&m);
  }
  /* SPD but numerically singular, without a zero pivot or a warning: refused through the reciprocal
   * condition estimate. CHOLMOD: diag(1, 1e-18). UMFPACK (which row-scales, so a diagonal matrix
   * is harmless to it): the 30 x 30 Hilbert matrix, whose pivots UMFPACK finds 7e-17 apart. */
  {
    const int32_t ti[] = {0, 1}, tj[] = {0, 1};
    const double tx[] = {1.0, 1e-18};
    CHECK(sat_csc_from_triplets(2, ti, tj, tx, 2, &m, &err) == SAT_OK);
    CHECK(sat_factor_create(&m, SAT_SOLVER_CHOLMOD, &f, &err) == SAT_ERROR_SOLVER);
    CHECK(f == NULL && strstr(err.message, "numerically singular") != NULL);
    printf("rcond guard: %s\n", err.message);
    sat_csc_free(&m);
    enum { H = 30 };
    int32_t hi[H * H], hj[H * H];
    double hx[H * H];
    for (int i = 0; i < H; i++)
      for (int j = 0; j < H; j++) hi[i * H + j] = i, hj[i * H + j] = j, hx[i * H + j] = 1.0 / (i + j + 1);
    CHECK(sat_csc_from_triplets(H, hi, hj, hx, H * H, &m, &err) == SAT_OK);
    CHECK(sat_factor_create(&m, SAT_SOLVER_UMFPACK, &f, &err) == SAT_ERROR_SOLVER);
    CHECK(f == NULL && strstr(err.message, "numerically singular") != NULL);
    printf("rcond guard: %s\n", err.message);
    sat_csc_free(&m);
  }
  /* symmetric indefinite diag(1, -1): LU solves it, Cholesky refuses it at column 1 */
  {
    const int32_t ti[] = {0, 1}, tj[] = {0, 1};
    const double tx[] = {1.0, -1.0};
    CHECK(sat_csc_from_triplets(2, ti, tj, tx, 2, &m, &err) == SAT_OK);
    CHECK(sat_factor_create(&m, SAT_SOLVER_UMFPACK, &f, &err) == SAT_OK);
    const double b[2] = {3.0, 4.0};
    double y[2];
    CHECK(sat_factor_solve(f, b, y, 1, &err) == SAT_OK);
    CHECK(y[0] == 3.0 && y[1] == -4.0);
    sat_factor_free(f);
    f = NULL;
    CHECK(sat_factor_create(&m, SAT_SOLVER_CHOLMOD, &f, &err) == SAT_ERROR_SOLVER);
    CHECK(err.index == 1 && strstr(err.message, "column 1") != NULL);
    CHECK(sat_factor_create(&m, SAT_SOLVER_NONE, &f, &err) == SAT_ERROR_ARGUMENT);
    sat_csc_free(&m);
  }
  /* malformed CSC: unsorted rows, NaN value */
  {
    int32_t colptr[3] = {0, 2, 3}, row[3] = {1, 0, 1};
    double val[3] = {1.0, 1.0, 1.0};
    sat_csc bad = {2, colptr, row, val};
    CHECK(sat_factor_create(&bad, SAT_SOLVER_CHOLMOD, &f, &err) == SAT_ERROR_ARGUMENT);
    row[0] = 0, row[1] = 1, val[2] = NAN;
    CHECK(sat_factor_create(&bad, SAT_SOLVER_UMFPACK, &f, &err) == SAT_ERROR_ARGUMENT);
    CHECK(f == NULL);
    CHECK(sat_factor_create(NULL, SAT_SOLVER_UMFPACK, &f, &err) == SAT_ERROR_ARGUMENT);
  }
}

/* sat_parallel_for_interleaved: every item once, blocks of the given size dealt out in turn, thread
 * indices below the thread count, and the whole range on the caller for one thread. */
typedef struct visit_log {
  int *hits;
  int *thread_of;
  size_t block;
  int bad_block;
} visit_log;

static void visit_range(void *user, size_t begin, size_t end, int thread) {
  visit_log *v = user;
  if (v->block > 0 && (begin % v->block != 0 || end - begin > v->block)) v->bad_block = 1;
  for (size_t i = begin; i < end; i++) {
    v->hits[i]++; /* each item has one writer: the blocks are disjoint */
    v->thread_of[i] = thread;
  }
}

static void test_interleaved(void) {
  const size_t counts[] = {0, 1, 7, 512, 513, 4096, 10001};
  const size_t blocks[] = {1, 3, 512, 20000};
  const int threads[] = {1, 2, 3, 64};
  for (size_t a = 0; a < sizeof counts / sizeof counts[0]; a++)
    for (size_t b = 0; b < sizeof blocks / sizeof blocks[0]; b++)
      for (size_t c = 0; c < sizeof threads / sizeof threads[0]; c++) {
        const size_t n = counts[a], block = blocks[b];
        const int t = threads[c];
        visit_log v = {calloc(n + 1, sizeof(int)), calloc(n + 1, sizeof(int)), t > 1 ? block : 0, 0};
        CHECK(sat_parallel_for_interleaved(n, block, t, visit_range, &v) == 0);
        int once = 1, dealt = 1;
        const size_t used = n / block + (n % block != 0) < (size_t)t ? n / block + (n % block != 0) : (size_t)t;
        for (size_t i = 0; i < n; i++) {
          if (v.hits[i] != 1) once = 0;
          if (used > 1 && (size_t)v.thread_of[i] != (i / block) % used) dealt = 0;
        }
        CHECK(once);
        CHECK(dealt);
        CHECK(!v.bad_block);
        free(v.hits);
        free(v.thread_of);
      }
}

int main(void) {
  test_interleaved();
  test_triplets();
  test_spd_both();
  test_failures();
  return check_report("test_solver");
}

/*
 * solver.c — a symmetric sparse system factored once and solved for many right-hand sides
 * (paper §5.2, ref. [22] UMFPACK; SPEC §5.5–5.6).
 *
 * References:
 *   T. A. Davis, "Algorithm 832: UMFPACK V4.3 — an unsymmetric-pattern multifrontal method",
 *     ACM TOMS 30(2), 2004 (the paper's solver: LU, used here with the symmetric strategy).
 *   Y. Chen, T. A. Davis, W. W. Hager, S. Rajamanickam, "Algorithm 887: CHOLMOD, supernodal sparse
 *     Cholesky factorization and update/downdate", ACM TOMS 35(3), 2008 (the recommended solver:
 *     the smoothing matrix is SPD whenever every data weight is positive, SPEC §5.6).
 *
 * Both back-ends use the 32-bit integer interfaces (umfpack_di_*, cholmod_* with CHOLMOD_INT), so a
 * matrix whose order or number of entries exceeds INT32_MAX is refused as SAT_ERROR_ARGUMENT. The
 * call sequences are those of SuiteSparse 5.12 and are unchanged in SuiteSparse 7.x.
 *   UMFPACK: the full symmetric pattern, UMFPACK_STRATEGY_SYMMETRIC, one umfpack_di_solve
 *            (UMFPACK_A, with its default iterative refinement) per right-hand side.
 *   CHOLMOD: the lower triangle (stype -1), analysed and factored once as a simplicial LL^T with
 *            AMD (measured, see factor_cholmod); all right-hand sides in one cholmod_solve2 call,
 *            whose workspace is kept from frame to frame.
 * SuiteSparse's own allocations are routed through the core allocator (sat.h) on every factor
 * creation, through SuiteSparse_config (5.x) or its setters (7.x); CHOLMOD's printing is off.
 *
 * Failure policy (house style): UMFPACK reports a singular matrix only as a *warning*; here every
 * UMFPACK warning is an error carrying the reciprocal condition estimate. CHOLMOD failing to find a
 * positive pivot is an error naming the column (L->minor). A factorization whose reciprocal
 * condition estimate is below DBL_EPSILON is refused as numerically singular, because solving with
 * it would return noise without any warning. Every solution is checked for NaN/Inf.
 */
#include "sat_internal.h"

#include <cholmod.h>
#include <float.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <umfpack.h>

_Static_assert(sizeof(int) == sizeof(int32_t), "the SuiteSparse int interfaces need a 32-bit int");

#define SOLVER_STAGE "solver"

struct sat_factor {
  sat_solver solver;
  size_t n;
  double *work;              /* UMFPACK: n x nrhs_capacity, solutions are written here first (no partial output) */
  size_t work_columns;
  /* UMFPACK: the matrix is kept because the solve does iterative refinement with it */
  int32_t *ap, *ai;
  double *ax;
  void *numeric;
  double control[UMFPACK_CONTROL];
  /* CHOLMOD */
  int cholmod_started;
  cholmod_common common;
  cholmod_factor *L;
  cholmod_dense *B, *X, *Y, *E;
};

void sat_csc_free(sat_csc *m) {
  if (!m) return;
  sat_free(m->colptr);
  sat_free(m->row);
  sat_free(m->val);
  memset(m, 0, sizeof *m);
}

/* count x size bytes from the core allocator, NULL on overflow or failure. */
static void *alloc_array(size_t count, size_t size) {
  size_t total;
  if (sat_mul_size(count, size, &total) != 0) return NULL;
  return sat_malloc(total);
}

typedef struct csc_entry {
  int32_t row;
  double val;
} csc_entry;

static int compare_entry(const void *a, const void *b) {
  const int32_t ra = ((const csc_entry *)a)->row, rb = ((const csc_entry *)b)->row;
  return (ra > rb) - (ra < rb);
}

static void sort_entries(csc_entry *e, size_t count) {
  if (count > 32) {
    qsort(e, count, sizeof *e, compare_entry); /* rows are unique here, so the order is total */
    return;
  }
  for (size_t i = 1; i < count; i++) {
    const csc_entry t = e[i];
    size_t k = i;
    while (k > 0 && e[k - 1].row > t.row) {
      e[k] = e[k - 1];
      k--;
    }
    e[k] = t;
  }
}

sat_status sat_csc_from_triplets(size_t n, const int32_t *ti, const int32_t *tj, const double *tx,
                                 size_t nz, sat_csc *r_m, sat_error *err) {
  sat_status status = SAT_OK;
  size_t *ptr = NULL;
  csc_entry *bucket = NULL;
  int32_t *where = NULL;
  sat_csc m = {0, NULL, NULL, NULL};
  if (!r_m || (nz > 0 && (!ti || !tj || !tx)))
    return sat_fail(err, SAT_ERROR_ARGUMENT, SOLVER_STAGE, -1, "A triplet array or the output matrix is NULL.");
  if (n == 0 || n > (size_t)INT32_MAX)
    return sat_fail(err, SAT_ERROR_ARGUMENT, SOLVER_STAGE, -1,
                    "The matrix order %zu is outside 1..%d supported by the 32-bit solver interfaces.", n,
                    INT32_MAX);
  for (size_t k = 0; k < nz; k++) {
    if (ti[k] < 0 || (size_t)ti[k] >= n || tj[k] < 0 || (size_t)tj[k] >= n)
      return sat_fail(err, SAT_ERROR_ARGUMENT, SOLVER_STAGE, (long)k,
                      "Triplet %zu has index (%d, %d) outside a %zu x %zu matrix.", k, (int)ti[k], (int)tj[k], n, n);
    if (!isfinite(tx[k]))
      return sat_fail(err, SAT_ERROR_ARGUMENT, SOLVER_STAGE, (long)k, "Triplet %zu has the non-finite value %g.", k,
                      tx[k]);
  }
  ptr = sat_calloc(n + 1, sizeof *ptr);
  bucket = alloc_array(nz, sizeof *bucket);
  where = alloc_array(n, sizeof *where);
  if (!ptr || !bucket || !where) {
    status = sat_fail_oom(err, SOLVER_STAGE);
    goto cleanup;
  }
  /* bucket by column, keeping triplet order so that duplicates are summed in input order */
  for (size_t k = 0; k < nz; k++) ptr[(size_t)tj[k] + 1]++;
  for (size_t c = 0; c < n; c++) ptr[c + 1] += ptr[c];
  {
    size_t *next = alloc_array(n, sizeof *next);
    if (!next) {
      status = sat_fail_oom(err, SOLVER_STAGE);
      goto cleanup;
    }
    memcpy(next, ptr, n * sizeof *next);
    for (size_t k = 0; k < nz; k++) {
      csc_entry *e = &bucket[next[tj[k]]++];
      e->row = ti[k];
      e->val = tx[k];
    }
    sat_free(next);
  }
  /* per column: sum duplicates (marker array), then sort the unique rows */
  for (size_t r = 0; r < n; r++) where[r] = -1;
  size_t out = 0;
  for (size_t c = 0; c < n; c++) {
    const size_t begin = ptr[c], end = ptr[c + 1], first = out;
    for (size_t k = begin; k < end; k++) {
      const int32_t r = bucket[k].row;
      if (where[r] >= 0 && (size_t)where[r] >= first) {
        bucket[where[r]].val += bucket[k].val;
      } else {
        if (out > (size_t)INT32_MAX - 1) {
          status = sat_fail(err, SAT_ERROR_ARGUMENT, SOLVER_STAGE, (long)c,
                            "The matrix has more than %d nonzeros, beyond the 32-bit solver interfaces.", INT32_MAX);
          goto cleanup;
        }
        where[r] = (int32_t)out;
        bucket[out++] = bucket[k];
      }
    }
    sort_entries(bucket + first, out - first);
    ptr[c] = first; /* start of column c in the compacted order */
  }
  ptr[n] = out;
  m.n = n;
  m.colptr = alloc_array(n + 1, sizeof *m.colptr);
  m.row = alloc_array(out, sizeof *m.row);
  m.val = alloc_array(out, sizeof *m.val);
  if (!m.colptr || !m.row || !m.val) {
    status = sat_fail_oom(err, SOLVER_STAGE);
    goto cleanup;
  }
  for (size_t c = 0; c <= n; c++) m.colptr[c] = (int32_t)ptr[c];
  for (size_t k = 0; k < out; k++) {
    m.row[k] = bucket[k].row;
    m.val[k] = bucket[k].val;
  }
  *r_m = m;
  m.colptr = NULL;
  m.row = NULL;
  m.val = NULL;
cleanup:
  sat_csc_free(&m);
  sat_free(ptr);
  sat_free(bucket);
  sat_free(where);
  return status;
}

/* Checks the internal CSC contract: sizes, sorted unique rows in range, finite values. */
static sat_status check_csc(const sat_csc *m, sat_error *err) {
  if (!m || !m->colptr || (m->n > 0 && (!m->row || !m->val)))
    return sat_fail(err, SAT_ERROR_ARGUMENT, SOLVER_STAGE, -1, "The matrix to factor is NULL or has no arrays.");
  if (m->n == 0 || m->n > (size_t)INT32_MAX)
    return sat_fail(err, SAT_ERROR_ARGUMENT, SOLVER_STAGE, -1,
                    "The matrix order %zu is outside 1..%d supported by the 32-bit solver interfaces.", m->n,
                    INT32_MAX);
  if (m->colptr[0] != 0)
    return sat_fail(err, SAT_ERROR_ARGUMENT, SOLVER_STAGE, 0, "The matrix column pointers do not start at 0.");
  for (size_t c = 0; c < m->n; c++) {
    const int32_t b = m->colptr[c], e = m->colptr[c + 1];
    if (e < b)
      return sat_fail(err, SAT_ERROR_ARGUMENT, SOLVER_STAGE, (long)c, "Column %zu of the matrix has a negative length.", c);
    for (int32_t k = b; k < e; k++) {
      if (m->row[k] < 0 || (size_t)m->row[k] >= m->n || (k > b && m->row[k] <= m->row[k - 1]))
        return sat_fail(err, SAT_ERROR_ARGUMENT, SOLVER_STAGE, (long)c,
                        "Column %zu of the matrix has unsorted, repeated or out-of-range row indices.", c);
      if (!isfinite(m->val[k]))
        return sat_fail(err, SAT_ERROR_ARGUMENT, SOLVER_STAGE, (long)c,
                        "Column %zu of the matrix holds the non-finite value %g.", c, m->val[k]);
    }
  }
  return SAT_OK;
}

/* Routes SuiteSparse's own allocations through the core's allocator hook (sat.h). */
static void route_suitesparse_memory(void) {
#if defined(SUITESPARSE_MAIN_VERSION) && SUITESPARSE_MAIN_VERSION >= 7
  SuiteSparse_config_malloc_func_set(sat_malloc);
  SuiteSparse_config_calloc_func_set(sat_calloc);
  SuiteSparse_config_realloc_func_set(sat_realloc);
  SuiteSparse_config_free_func_set(sat_free);
#else
  SuiteSparse_config.malloc_func = sat_malloc;
  SuiteSparse_config.calloc_func = sat_calloc;
  SuiteSparse_config.realloc_func = sat_realloc;
  SuiteSparse_config.free_func = sat_free;
#endif
}

static const char *umfpack_status_text(int st) {
  switch (st) {
    case UMFPACK_WARNING_singular_matrix: return "the matrix is singular";
    case UMFPACK_WARNING_determinant_underflow: return "the determinant underflows";
    case UMFPACK_WARNING_determinant_overflow: return "the determinant overflows";
    case UMFPACK_ERROR_out_of_memory: return "it ran out of memory";
    case UMFPACK_ERROR_invalid_Numeric_object: return "the numeric object is invalid";
    case UMFPACK_ERROR_invalid_Symbolic_object: return "the symbolic object is invalid";
    case UMFPACK_ERROR_argument_missing: return "an argument is missing";
    case UMFPACK_ERROR_n_nonpositive: return "the order is not positive";
    case UMFPACK_ERROR_invalid_matrix: return "the matrix structure is invalid";
    case UMFPACK_ERROR_invalid_system: return "the system is invalid";
    default: return "it failed";
  }
}

static sat_status factor_umfpack(sat_factor *f, const sat_csc *m, sat_error *err) {
  const size_t n = m->n, nz = (size_t)m->colptr[n];
  double info[UMFPACK_INFO];
  void *symbolic = NULL;
  f->ap = alloc_array(n + 1, sizeof *f->ap);
  f->ai = alloc_array(nz, sizeof *f->ai);
  f->ax = alloc_array(nz, sizeof *f->ax);
  if (!f->ap || !f->ai || !f->ax) return sat_fail_oom(err, SOLVER_STAGE);
  memcpy(f->ap, m->colptr, (n + 1) * sizeof *f->ap);
  memcpy(f->ai, m->row, nz * sizeof *f->ai);
  memcpy(f->ax, m->val, nz * sizeof *f->ax);
  umfpack_di_defaults(f->control);
  /* SPEC §5.6: AMD on A + A^T with diagonal pivoting preferred, as N is symmetric */
  f->control[UMFPACK_STRATEGY] = UMFPACK_STRATEGY_SYMMETRIC;
  int st = umfpack_di_symbolic((int)n, (int)n, f->ap, f->ai, f->ax, &symbolic, f->control, info);
  if (st != UMFPACK_OK) {
    if (symbolic) umfpack_di_free_symbolic(&symbolic);
    if (st == UMFPACK_ERROR_out_of_memory) return sat_fail_oom(err, SOLVER_STAGE);
    return sat_fail(err, SAT_ERROR_SOLVER, SOLVER_STAGE, -1,
                    "UMFPACK could not analyse the %zu x %zu matrix: %s (status %d).", n, n, umfpack_status_text(st), st);
  }
  st = umfpack_di_numeric(f->ap, f->ai, f->ax, symbolic, &f->numeric, f->control, info);
  umfpack_di_free_symbolic(&symbolic);
  const double rcond = info[UMFPACK_RCOND];
  if (st == UMFPACK_ERROR_out_of_memory) return sat_fail_oom(err, SOLVER_STAGE);
  if (st != UMFPACK_OK)
    return sat_fail(err, SAT_ERROR_SOLVER, SOLVER_STAGE, -1,
                    "UMFPACK could not factor the %zu x %zu matrix: %s (status %d, reciprocal condition %.3g).", n, n,
                    umfpack_status_text(st), st, rcond);
  if (!(rcond >= DBL_EPSILON))
    return sat_fail(err, SAT_ERROR_SOLVER, SOLVER_STAGE, -1,
                    "UMFPACK found the %zu x %zu matrix numerically singular (reciprocal condition %.3g < %.3g).", n, n,
                    rcond, DBL_EPSILON);
  return SAT_OK;
}

static sat_status factor_cholmod(sat_factor *f, const sat_csc *m, sat_error *err) {
  const size_t n = m->n;
  cholmod_common *c = &f->common;
  cholmod_sparse *A = NULL;
  sat_status status = SAT_OK;
  cholmod_start(c);
  f->cholmod_started = 1;
  c->print = 0;            /* the core never prints; errors are reported through c->status */
  c->error_handler = NULL;
  c->itype = CHOLMOD_INT;
  c->final_ll = 1;         /* LL^T, not LDL^T: a non-positive pivot must stop the factorization */
  /* Simplicial with AMD, measured on the smoothing matrices here (camel, 21,887 vertices): with the
   * reference BLAS of this platform the supernodal solve of 3 right-hand sides took 17-32 ms against
   * 9-16 ms simplicial, and the factorization was no faster; METIS/NESDIS orderings only added
   * analysis time. The per-frame solve is what matters (SPEC §5.5). */
  c->supernodal = CHOLMOD_SIMPLICIAL;
  c->nmethods = 1;
  c->method[0].ordering = CHOLMOD_AMD;
  c->postorder = 1;
  /* lower triangle only (stype -1), in the 32-bit index form */
  size_t lower = 0;
  for (size_t j = 0; j < n; j++)
    for (int32_t k = m->colptr[j]; k < m->colptr[j + 1]; k++)
      if ((size_t)m->row[k] >= j) lower++;
  A = cholmod_allocate_sparse(n, n, lower ? lower : 1, 1, 1, -1, CHOLMOD_REAL, c);
  if (!A) {
    status = c->status == CHOLMOD_OUT_OF_MEMORY ? sat_fail_oom(err, SOLVER_STAGE)
                                                : sat_fail(err, SAT_ERROR_SOLVER, SOLVER_STAGE, -1,
                                                           "CHOLMOD could not allocate the %zu x %zu matrix (status %d).",
                                                           n, n, c->status);
    goto cleanup;
  }
  {
    int *ap = A->p, *ai = A->i;
    double *ax = A->x;
    size_t p = 0;
    for (size_t j = 0; j < n; j++) {
      ap[j] = (int)p;
      for (int32_t k = m->colptr[j]; k < m->colptr[j + 1]; k++) {
        if ((size_t)m->row[k] < j) continue;
        ai[p] = m->row[k];
        ax[p] = m->val[k];
        p++;
      }
    }
    ap[n] = (int)p;
  }
  f->L = cholmod_analyze(A, c);
  if (!f->L) {
    status = c->status == CHOLMOD_OUT_OF_MEMORY
                 ? sat_fail_oom(err, SOLVER_STAGE)
                 : sat_fail(err, SAT_ERROR_SOLVER, SOLVER_STAGE, -1,
                            "CHOLMOD could not order the %zu x %zu matrix (status %d).", n, n, c->status);
    goto cleanup;
  }
  const int ok = cholmod_factorize(A, f->L, c);
  if (c->status == CHOLMOD_NOT_POSDEF || (ok && f->L->minor < n)) {
    status = sat_fail(err, SAT_ERROR_SOLVER, SOLVER_STAGE, (long)f->L->minor,
                      "CHOLMOD found the %zu x %zu matrix not positive definite at column %zu, so Cholesky "
                      "cannot factor it; use UMFPACK for a symmetric indefinite system.",
                      n, n, (size_t)f->L->minor);
    goto cleanup;
  }
  if (!ok || c->status < CHOLMOD_OK) {
    status = c->status == CHOLMOD_OUT_OF_MEMORY
                 ? sat_fail_oom(err, SOLVER_STAGE)
                 : sat_fail(err, SAT_ERROR_SOLVER, SOLVER_STAGE, -1,
                            "CHOLMOD could not factor the %zu x %zu matrix (status %d).", n, n, c->status);
    goto cleanup;
  }
  {
    const double rcond = cholmod_rcond(f->L, c);
    if (!(rcond >= DBL_EPSILON)) {
      status = sat_fail(err, SAT_ERROR_SOLVER, SOLVER_STAGE, -1,
                        "CHOLMOD found the %zu x %zu matrix numerically singular (reciprocal condition %.3g < %.3g).",
                        n, n, rcond, DBL_EPSILON);
      goto cleanup;
    }
  }
cleanup:
  if (A) cholmod_free_sparse(&A, c);
  return status;
}

void sat_factor_free(sat_factor *f) {
  if (!f) return;
  if (f->numeric) umfpack_di_free_numeric(&f->numeric);
  if (f->cholmod_started) {
    cholmod_common *c = &f->common;
    if (f->L) cholmod_free_factor(&f->L, c);
    if (f->B) cholmod_free_dense(&f->B, c);
    if (f->X) cholmod_free_dense(&f->X, c);
    if (f->Y) cholmod_free_dense(&f->Y, c);
    if (f->E) cholmod_free_dense(&f->E, c);
    cholmod_finish(c);
  }
  sat_free(f->ap);
  sat_free(f->ai);
  sat_free(f->ax);
  sat_free(f->work);
  sat_free(f);
}

sat_status sat_factor_create(const sat_csc *m, sat_solver solver, sat_factor **r_factor, sat_error *err) {
  if (!r_factor) return sat_fail(err, SAT_ERROR_ARGUMENT, SOLVER_STAGE, -1, "The factor output pointer is NULL.");
  *r_factor = NULL;
  sat_status status = check_csc(m, err);
  if (status != SAT_OK) return status;
  if (solver != SAT_SOLVER_UMFPACK && solver != SAT_SOLVER_CHOLMOD)
    return sat_fail(err, SAT_ERROR_ARGUMENT, SOLVER_STAGE, -1,
                    "Solver %d is not a sparse factorization (use UMFPACK = 1 or CHOLMOD = 2).", (int)solver);
  sat_factor *f = sat_calloc(1, sizeof *f);
  if (!f) return sat_fail_oom(err, SOLVER_STAGE);
  f->solver = solver;
  f->n = m->n;
  route_suitesparse_memory();
  status = solver == SAT_SOLVER_UMFPACK ? factor_umfpack(f, m, err) : factor_cholmod(f, m, err);
  if (status != SAT_OK) {
    sat_factor_free(f);
    return status;
  }
  *r_factor = f;
  return SAT_OK;
}

sat_status sat_factor_solve(sat_factor *f, const double *b, double *r_y, size_t nrhs, sat_error *err) {
  if (!f || !b || !r_y) return sat_fail(err, SAT_ERROR_ARGUMENT, SOLVER_STAGE, -1, "A solve argument is NULL.");
  if (nrhs == 0) return SAT_OK;
  const size_t n = f->n;
  size_t total;
  if (sat_mul_size(n, nrhs, &total) != 0 || total > SIZE_MAX / sizeof(double))
    return sat_fail(err, SAT_ERROR_ARGUMENT, SOLVER_STAGE, -1, "%zu right-hand sides of size %zu overflow memory.",
                    nrhs, n);
  for (size_t k = 0; k < total; k++)
    if (!isfinite(b[k]))
      return sat_fail(err, SAT_ERROR_ARGUMENT, SOLVER_STAGE, (long)(k % n),
                      "Right-hand side %zu has the non-finite value %g at row %zu.", k / n, b[k], k % n);
  if (f->solver == SAT_SOLVER_UMFPACK && f->work_columns < nrhs) {
    double *w = alloc_array(total, sizeof *w);
    if (!w) return sat_fail_oom(err, SOLVER_STAGE);
    sat_free(f->work);
    f->work = w;
    f->work_columns = nrhs;
  }
  if (f->solver == SAT_SOLVER_UMFPACK) {
    double info[UMFPACK_INFO];
    for (size_t c = 0; c < nrhs; c++) {
      const int st = umfpack_di_solve(UMFPACK_A, f->ap, f->ai, f->ax, f->work + c * n, b + c * n, f->numeric,
                                      f->control, info);
      if (st == UMFPACK_ERROR_out_of_memory) return sat_fail_oom(err, SOLVER_STAGE);
      if (st != UMFPACK_OK)
        return sat_fail(err, SAT_ERROR_SOLVER, SOLVER_STAGE, (long)c,
                        "UMFPACK could not solve for right-hand side %zu: %s (status %d, reciprocal condition %.3g).",
                        c, umfpack_status_text(st), st, info[UMFPACK_RCOND]);
    }
  } else {
    cholmod_common *cc = &f->common;
    if (!f->B || f->B->ncol != nrhs) {
      if (f->B) cholmod_free_dense(&f->B, cc);
      f->B = cholmod_allocate_dense(n, nrhs, n, CHOLMOD_REAL, cc);
      if (!f->B) return sat_fail_oom(err, SOLVER_STAGE);
    }
    memcpy(f->B->x, b, total * sizeof *b);
    /* all right-hand sides in one call; X, Y, E are reused from frame to frame */
    if (!cholmod_solve2(CHOLMOD_A, f->L, f->B, NULL, &f->X, NULL, &f->Y, &f->E, cc) || !f->X) {
      if (cc->status == CHOLMOD_OUT_OF_MEMORY) return sat_fail_oom(err, SOLVER_STAGE);
      return sat_fail(err, SAT_ERROR_SOLVER, SOLVER_STAGE, -1, "CHOLMOD could not solve %zu right-hand sides (status %d).",
                      nrhs, cc->status);
    }
  }
  /* CHOLMOD's solution is checked where it lies (no partial output: r_y is written only when all of
   * it is finite), which saves a copy of the 3 n doubles a frame */
  const double *y = f->solver == SAT_SOLVER_UMFPACK ? f->work : f->X->x;
  for (size_t k = 0; k < total; k++)
    if (!isfinite(y[k]))
      return sat_fail(err, SAT_ERROR_NUMERIC, SOLVER_STAGE, (long)(k % n),
                      "The solution for right-hand side %zu is not finite at row %zu (%g).", k / n, k % n, y[k]);
  memcpy(r_y, y, total * sizeof *r_y);
  return SAT_OK;
}

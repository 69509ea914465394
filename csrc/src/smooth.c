/*
 * smooth.c — least-squares smoothing of the transferred target (paper §5.2 eqs 7–10 and appendix
 * (A1)–(A3), typos T1, T10–T12 fixed; SPEC §5.1–5.5, §8).
 *
 * Neighbourhoods (SPEC §5.1, rest pose only). a_j = the vertices with |X_v - X_j| < l (kd-tree),
 * ascending distance, ties by index, then the 1-ring vertices not yet present in ascending index
 * order (meshes). Point clouds use the radius only. Whenever fewer than 3 remain (a point-cloud
 * point, or an isolated mesh vertex / lone triangle corner) the 6 nearest other vertices are used.
 * Tetrahedron (j,k) = (j, a[k-1], a[k], a[k+1]), cyclic; E = [X_a[k-1]-X_j, X_a[k]-X_j, X_a[k+1]-X_j]
 * (columns), C = E^-1. It is valid iff nu = |det E| / (|e1||e2||e3|) >= 1e-2; an invalid one loses
 * its E_r term and both E_s pair terms that contain it. Nothing about this ever depends on V^new.
 *
 * Energies, for M_jk(Y) = [Y_a[k-1]-Y_j, Y_a[k]-Y_j, Y_a[k+1]-Y_j] C_jk and Q_jk = polar(M_jk(V^new)),
 * with omega the row scales of vertex j (see "Weighting"; omega = w for the paper's literal form):
 *   E_s = sum_j sum_k [k, k+1 valid] || omega_s (M_jk - M_j,k+1) ||_F^2
 *   E_r = sum_j sum_k [k valid]      || omega_r (M_jk - Q_jk) ||_F^2
 *   E_l = sum_j sum_k                || omega_l ((Y_j - Y_a[k]) - Qbar_j (X_j - X_a[k])) ||^2
 *   E_d = sum_j                      || omega_d (Y_j - V^new_j) ||^2
 * with Qbar_j = I (paper) or, with el_rotated (SPEC §5.2 OPTION), the polar factor of
 * sum_{valid k} M_jk(V^new); for a vertex without valid tetrahedra, of its least-squares affine fit
 * over a_j, or — when its neighbourhood is (nearly) coplanar and that fit is undefined or
 * ill-conditioned — of the cross covariance sum_k (V_a[k]-V_j)(X_a[k]-X_j)^T (the Kabsch rotation;
 * I if a_j is empty).
 * force_rotation makes every Q and Qbar a rotation (SPEC §5.3 OPTION).
 *
 * Weighting, i.e. the row scale omega of each least-squares row (the per-vertex weight of the
 * vertex j that owns the row):
 *   SAT_WEIGHTING_LITERAL    omega = w (weights inside the norms, as the paper writes them; they
 *                            enter N squared).
 *   SAT_WEIGHTING_NORMALIZED omega_s = sqrt(w_s), omega_r = sqrt(w_r), omega_l = sqrt(w_l) / D,
 *                            omega_d = sqrt(w_d) / D, D = bounding-box diagonal of the rest pose:
 *                            the weights multiply the squared norms, and the two length energies
 *                            are measured in units of D. This is exactly solving for the target
 *                            scaled to unit diagonal and scaling back (E_s, E_r are scale-free), so
 *                            the result is covariant with the model's scale.
 *
 * Normal equations (SPEC §5.4): x, y and z decouple, so N = A^T A is one n x n matrix. It is
 * accumulated per vertex as a small block over {j} + a_j (every row of vertex j lives there; it is
 * banded in the cyclic order of a_j), emitted as lower-triangle triplets, converted to CSC once,
 * mirrored and factored once (solver.c). What changes per frame lives in the right-hand side only:
 *   rhs_c = rhs_static_c + A_R^T b_R,c + omega_d^2 V^new_c  (+ the rotated E_l part).
 * A_R^T b_R is evaluated through the three E_r rows of tetrahedron (j,k): their contribution to the
 * corner eta_r (a[k-1], a[k], a[k+1]) is column r of G = omega_r^2 Q C^T, and to j minus the sum of
 * the columns. So A_R^T is kept as a CSR pattern over vertices whose entries point at columns of G;
 * each frame computes G per tetrahedron (with its polar decomposition) and then gathers, vertex by
 * vertex, in a fixed order. Both passes split by vertex without races, so the result does not
 * depend on the number of threads (the creation passes are split the same way).
 *
 * Failure policy: N is singular when some coupled part of the target (vertices joined by rows
 * with a positive weight) has no positive data weight, since E_s, E_r and E_l are translation
 * invariant; creation then fails with SAT_ERROR_SOLVER naming the part, before any factorization.
 * A NaN or Inf in V^new is SAT_ERROR_NUMERIC (it is an upstream result, not user input).
 */
#include "sat_internal.h"

#include <math.h>
#include <string.h>

#define SMOOTH_STAGE "smooth"
#define NU_MIN 1e-2          /* SPEC §5.1 validity threshold, rest pose only */
#define FALLBACK_NEIGHBOURS 6

struct sat_smoother {
  size_t n;
  int el_rotated, force_rotation, threads;
  double *rest;             /* n x 3, X */
  size_t *nbr_ptr;          /* n + 1: a_j = nbr[nbr_ptr[j] .. nbr_ptr[j+1]); tetrahedron slot nbr_ptr[j] + k */
  int32_t *nbr;
  uint8_t *valid;           /* per slot; 0 when m_j < 3 */
  double *inv;              /* per slot: C = E^-1, row-major */
  double *omega;            /* n x 4 row scales: s, r, l, d */
  size_t invalid_count;
  size_t nnz;
  sat_factor *factor;
  /* per-frame right-hand side */
  size_t *rigid_ptr;        /* n + 1: A_R^T gather over the tetrahedra a vertex is a corner a[.] of */
  uint32_t *rigid_ref;      /* per entry: 3 slot + r, the column r of G_slot that goes to the vertex */
  size_t *length_ptr;       /* n + 1: E_l gather (el_rotated only) */
  int32_t *length_src;
  double *length_vec;       /* 3 per entry */
  double *rhs_static;       /* 3n, column-major */
  double *wd2;              /* n: omega_d^2 */
  double *g;                /* per slot, G = omega_r^2 Q C^T of the current frame (column r: corner r) */
  double *g_own;            /* n x 3: -sum of the columns of G over j's own tetrahedra (corner j) */
  double *qbar;             /* n x 9 (el_rotated) */
  double *rhs;              /* 3n work */
  double *y;                /* 3n work */
  const double *vnew;       /* the frame being solved (only during sat_smoother_solve) */
};

enum { OMEGA_S = 0, OMEGA_R = 1, OMEGA_L = 2, OMEGA_D = 3 };

static void *alloc_array(size_t count, size_t size) {
  size_t total;
  if (sat_mul_size(count, size, &total) != 0) return NULL;
  return sat_malloc(total);
}

static void *calloc_array(size_t count, size_t size) { return sat_calloc(count ? count : 1, size); }

/* ------------------------------------------------------------------------------------------------
 * Rows of the least-squares system, in local indices: 0 = j, 1 + k = a[k]
 * --------------------------------------------------------------------------------------------- */

typedef struct local_row {
  int count;
  int idx[5];
  double coef[5];
} local_row;

static void row_add(local_row *r, int idx, double c) {
  for (int i = 0; i < r->count; i++)
    if (r->idx[i] == idx) {
      r->coef[i] += c; /* m_j = 3: a[k+2] = a[k-1], SPEC §5.4 note */
      return;
    }
  r->idx[r->count] = idx;
  r->coef[r->count] = c;
  r->count++;
}

static void row_scale(local_row *r, double omega) {
  for (int i = 0; i < r->count; i++) r->coef[i] *= omega;
}

/* Column i of M_jk - M_j,k+1 (SPEC §5.4 table, E_s row) */
static void row_smooth(local_row *r, size_t m, size_t k, const double ck[9], const double ck1[9], int i) {
  const size_t km = (k + m - 1) % m, kp = (k + 1) % m, kpp = (k + 2) % m;
  r->count = 0;
  const double c0 = ck[i], c1 = ck[3 + i] - ck1[i], c2 = ck[6 + i] - ck1[3 + i], c3 = -ck1[6 + i];
  row_add(r, 1 + (int)km, c0);
  row_add(r, 1 + (int)k, c1);
  row_add(r, 1 + (int)kp, c2);
  row_add(r, 1 + (int)kpp, c3);
  row_add(r, 0, -(c0 + c1 + c2 + c3));
}

/* Column i of M_jk (E_r row) */
static void row_rigid(local_row *r, size_t m, size_t k, const double ck[9], int i) {
  const size_t km = (k + m - 1) % m, kp = (k + 1) % m;
  r->count = 0;
  row_add(r, 1 + (int)km, ck[i]);
  row_add(r, 1 + (int)k, ck[3 + i]);
  row_add(r, 1 + (int)kp, ck[6 + i]);
  row_add(r, 0, -(ck[i] + ck[3 + i] + ck[6 + i]));
}

/* M_jk(P) for positions P (SPEC §5.1 "the map") */
static void local_map(const double *p, size_t j, const int32_t *a, size_t m, size_t k, const double c[9],
                      double r_m[9]) {
  const size_t km = (k + m - 1) % m, kp = (k + 1) % m;
  const double *pj = p + 3 * j;
  double d[3][3];
  sat_v3_sub(d[0], p + 3 * (size_t)a[km], pj);
  sat_v3_sub(d[1], p + 3 * (size_t)a[k], pj);
  sat_v3_sub(d[2], p + 3 * (size_t)a[kp], pj);
  for (int row = 0; row < 3; row++)
    for (int i = 0; i < 3; i++) r_m[3 * row + i] = d[0][row] * c[i] + d[1][row] * c[3 + i] + d[2][row] * c[6 + i];
}

/* Qbar_j for el_rotated (file header). */
static void rotated_frame(const sat_smoother *sm, const double *vnew, size_t j, double r_q[9]) {
  const int32_t *a = sm->nbr + sm->nbr_ptr[j];
  const size_t m = sm->nbr_ptr[j + 1] - sm->nbr_ptr[j];
  double sum[9] = {0};
  int any = 0;
  if (m >= 3) {
    for (size_t k = 0; k < m; k++) {
      const size_t t = sm->nbr_ptr[j] + k;
      if (!sm->valid[t]) continue;
      double mk[9];
      local_map(vnew, j, a, m, k, sm->inv + 9 * t, mk);
      for (int e = 0; e < 9; e++) sum[e] += mk[e];
      any = 1;
    }
  }
  if (!any) {
    /* least-squares affine fit over a_j: (sum e' e^T)(sum e e^T)^-1 */
    double cross[9] = {0}, cov[9] = {0};
    const double *xj = sm->rest + 3 * j, *vj = vnew + 3 * j;
    for (size_t k = 0; k < m; k++) {
      double e[3], f[3];
      sat_v3_sub(e, sm->rest + 3 * (size_t)a[k], xj);
      sat_v3_sub(f, vnew + 3 * (size_t)a[k], vj);
      for (int r = 0; r < 3; r++)
        for (int c = 0; c < 3; c++) {
          cross[3 * r + c] += f[r] * e[c];
          cov[3 * r + c] += e[r] * e[c];
        }
    }
    /* the fit is trusted only for a neighbourhood that is not nearly flat: det / (trace / 3)^3,
     * which is 1 for an isotropic one and ~ thickness^2 for a flat one, at least NU_MIN^2 */
    double inv[9];
    const double mean = (cov[0] + cov[4] + cov[8]) / 3.0, det = sat_m3_det(cov);
    if (m > 0 && det > NU_MIN * NU_MIN * mean * mean * mean && sat_m3_inverse(cov, inv) == 0) {
      sat_m3_mul(cross, inv, sum);
    } else if (m > 0) {
      memcpy(sum, cross, sizeof sum); /* coplanar neighbourhood: Kabsch */
    } else {
      static const double id[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
      memcpy(r_q, id, sizeof id);
      return;
    }
  }
  sat_polar(sum, sm->force_rotation, r_q, NULL);
}

/* ------------------------------------------------------------------------------------------------
 * Input validation and neighbourhoods
 * --------------------------------------------------------------------------------------------- */

static sat_status check_weights(const double *w, size_t n, const char *name, sat_error *err) {
  if (!w) return sat_fail(err, SAT_ERROR_ARGUMENT, SMOOTH_STAGE, -1, "The %s weights are missing (NULL).", name);
  for (size_t v = 0; v < n; v++)
    if (!isfinite(w[v]) || w[v] < 0.0)
      return sat_fail(err, SAT_ERROR_ARGUMENT, SMOOTH_STAGE, (long)v,
                      "The %s weight of vertex %zu is %g; smoothing weights must be finite and >= 0.", name, v, w[v]);
  return SAT_OK;
}

static sat_status check_input(const sat_smooth_input *in, sat_error *err) {
  if (!in || !in->rest)
    return sat_fail(err, SAT_ERROR_ARGUMENT, SMOOTH_STAGE, -1, "The smoothing input or its rest mesh is missing (NULL).");
  sat_status st = sat_mesh_validate(in->rest, "target", err);
  if (st != SAT_OK) return st;
  const size_t n = in->rest->vertex_count;
  if ((st = check_weights(in->w_smooth, n, "smoothness (w^s)", err)) != SAT_OK) return st;
  if ((st = check_weights(in->w_rigid, n, "rigidity (w^r)", err)) != SAT_OK) return st;
  if ((st = check_weights(in->w_length, n, "length (w^l)", err)) != SAT_OK) return st;
  if ((st = check_weights(in->w_data, n, "data (w^d)", err)) != SAT_OK) return st;
  if (!isfinite(in->radius) || !(in->radius > 0.0))
    return sat_fail(err, SAT_ERROR_ARGUMENT, SMOOTH_STAGE, -1,
                    "The neighbourhood radius l is %g; it must be a positive length.", in->radius);
  if (in->weighting != SAT_WEIGHTING_LITERAL && in->weighting != SAT_WEIGHTING_NORMALIZED)
    return sat_fail(err, SAT_ERROR_ARGUMENT, SMOOTH_STAGE, -1, "The weighting rule %d is unknown.", (int)in->weighting);
  if (in->solver != SAT_SOLVER_UMFPACK && in->solver != SAT_SOLVER_CHOLMOD)
    return sat_fail(err, SAT_ERROR_ARGUMENT, SMOOTH_STAGE, -1,
                    "Smoothing needs a sparse solver (UMFPACK = 1 or CHOLMOD = 2), not %d.", (int)in->solver);
  return SAT_OK;
}

/* Appends v to a growing neighbour list. */
static int list_push(int32_t **list, size_t *count, size_t *cap, int32_t v) {
  if (*count == *cap) {
    const size_t nc = *cap ? 2 * *cap : 1024;
    int32_t *p = nc <= SIZE_MAX / sizeof *p ? sat_realloc(*list, nc * sizeof *p) : NULL;
    if (!p) return -1;
    *list = p;
    *cap = nc;
  }
  (*list)[(*count)++] = v;
  return 0;
}

/* One worker's share of the neighbourhood search: vertices [begin, end) into its own list, which
 * are concatenated in vertex order afterwards (so the result does not depend on the split). */
typedef struct nbr_chunk {
  int32_t *list;
  size_t count, cap;
  int32_t *found;       /* radius query results */
  size_t found_cap;
  int32_t *stamp;       /* stamp[v] == j: v is already in a_j */
  int failed;
} nbr_chunk;

typedef struct nbr_job {
  const sat_kdtree *tree;
  const sat_adjacency *adj;   /* NULL for a point cloud */
  const double *rest;
  size_t n;
  double radius;
  size_t *counts;             /* per vertex, m_j */
  nbr_chunk *chunks;
} nbr_job;

static int nbr_vertex(const nbr_job *job, nbr_chunk *ch, size_t j) {
  const double *xj = job->rest + 3 * j;
  const size_t begin = ch->count;
  size_t total = sat_kdtree_radius(job->tree, xj, job->radius, ch->found, NULL, ch->found_cap);
  if (total > ch->found_cap) {
    sat_free(ch->found);
    ch->found_cap = total;
    ch->found = alloc_array(ch->found_cap, sizeof *ch->found);
    if (!ch->found) return -1;
    total = sat_kdtree_radius(job->tree, xj, job->radius, ch->found, NULL, ch->found_cap);
  }
  for (size_t i = 0; i < total; i++) {
    if ((size_t)ch->found[i] == j) continue;
    if (list_push(&ch->list, &ch->count, &ch->cap, ch->found[i]) != 0) return -1;
    ch->stamp[ch->found[i]] = (int32_t)j;
  }
  if (job->adj) {
    for (size_t e = job->adj->ptr[j]; e < job->adj->ptr[j + 1]; e++) {
      const int32_t v = job->adj->col[e];
      if (ch->stamp[v] == (int32_t)j || (size_t)v == j) continue;
      if (list_push(&ch->list, &ch->count, &ch->cap, v) != 0) return -1;
      ch->stamp[v] = (int32_t)j;
    }
  }
  if (ch->count - begin < 3) {
    /* SPEC §8: too few within l -> the 6 nearest (j itself is skipped by index) */
    int32_t knn[FALLBACK_NEIGHBOURS + 1];
    const size_t got = sat_kdtree_knn(job->tree, xj, FALLBACK_NEIGHBOURS + 1, knn, NULL);
    ch->count = begin;
    for (size_t i = 0; i < got && ch->count - begin < FALLBACK_NEIGHBOURS; i++) {
      if ((size_t)knn[i] == j) continue;
      if (list_push(&ch->list, &ch->count, &ch->cap, knn[i]) != 0) return -1;
    }
  }
  job->counts[j] = ch->count - begin;
  return 0;
}

static void nbr_worker(void *user, size_t begin, size_t end, int thread) {
  const nbr_job *job = user;
  nbr_chunk *ch = &job->chunks[thread];
  ch->found_cap = 64;
  ch->found = alloc_array(ch->found_cap, sizeof *ch->found);
  ch->stamp = alloc_array(job->n, sizeof *ch->stamp);
  if (!ch->found || !ch->stamp) {
    ch->failed = 1;
    return;
  }
  for (size_t v = 0; v < job->n; v++) ch->stamp[v] = -1;
  for (size_t j = begin; j < end; j++)
    if (nbr_vertex(job, ch, j) != 0) {
      ch->failed = 1;
      return;
    }
}

static sat_status build_neighbourhoods(sat_smoother *sm, const sat_mesh *mesh, double radius, sat_error *err) {
  const size_t n = sm->n;
  const int threads = (size_t)sm->threads > n ? (int)n : sm->threads;
  sat_status st = SAT_OK;
  sat_kdtree *tree = NULL;
  sat_adjacency adj = {0, NULL, NULL};
  nbr_chunk *chunks = sat_calloc((size_t)threads, sizeof *chunks);
  size_t *counts = alloc_array(n, sizeof *counts);
  if (!chunks || !counts) goto oom;
  st = sat_kdtree_create(sm->rest, n, &tree, err);
  if (st != SAT_OK) goto cleanup;
  if (mesh->triangle_count > 0) {
    st = sat_adjacency_build(mesh, &adj, err);
    if (st != SAT_OK) goto cleanup;
  }
  nbr_job job = {tree, adj.ptr ? &adj : NULL, sm->rest, n, radius, counts, chunks};
  sat_parallel_for(n, threads, nbr_worker, &job);
  size_t total = 0;
  for (int t = 0; t < threads; t++) {
    if (chunks[t].failed) goto oom;
    total += chunks[t].count;
  }
  sm->nbr_ptr = alloc_array(n + 1, sizeof *sm->nbr_ptr);
  sm->nbr = alloc_array(total ? total : 1, sizeof *sm->nbr);
  if (!sm->nbr_ptr || !sm->nbr) goto oom;
  sm->nbr_ptr[0] = 0;
  for (size_t j = 0; j < n; j++) sm->nbr_ptr[j + 1] = sm->nbr_ptr[j] + counts[j];
  {
    size_t at = 0; /* the chunks hold consecutive vertex ranges, in order */
    for (int t = 0; t < threads; t++) {
      if (chunks[t].count) memcpy(sm->nbr + at, chunks[t].list, chunks[t].count * sizeof *sm->nbr);
      at += chunks[t].count;
    }
  }
  goto cleanup;
oom:
  st = sat_fail_oom(err, SMOOTH_STAGE);
cleanup:
  sat_kdtree_free(tree);
  sat_adjacency_free(&adj);
  if (chunks) {
    for (int t = 0; t < threads; t++) {
      sat_free(chunks[t].list);
      sat_free(chunks[t].found);
      sat_free(chunks[t].stamp);
    }
  }
  sat_free(chunks);
  sat_free(counts);
  return st;
}

/* E, C = E^-1 and the validity flag of the tetrahedron slots of vertices [begin, end). */
static void tetra_worker(void *user, size_t begin, size_t end, int thread) {
  (void)thread;
  sat_smoother *sm = user;
  for (size_t j = begin; j < end; j++) {
    const int32_t *a = sm->nbr + sm->nbr_ptr[j];
    const size_t m = sm->nbr_ptr[j + 1] - sm->nbr_ptr[j];
    if (m < 3) continue;
    const double *xj = sm->rest + 3 * j;
    for (size_t k = 0; k < m; k++) {
      const size_t t = sm->nbr_ptr[j] + k, km = (k + m - 1) % m, kp = (k + 1) % m;
      double e[3][3], emat[9];
      sat_v3_sub(e[0], sm->rest + 3 * (size_t)a[km], xj);
      sat_v3_sub(e[1], sm->rest + 3 * (size_t)a[k], xj);
      sat_v3_sub(e[2], sm->rest + 3 * (size_t)a[kp], xj);
      for (int r = 0; r < 3; r++)
        for (int c = 0; c < 3; c++) emat[3 * r + c] = e[c][r];
      const double lengths = sat_v3_length(e[0]) * sat_v3_length(e[1]) * sat_v3_length(e[2]);
      const double nu = lengths > 0.0 ? fabs(sat_m3_det(emat)) / lengths : 0.0;
      sm->valid[t] = nu >= NU_MIN && sat_m3_inverse(emat, sm->inv + 9 * t) == 0;
    }
  }
}

/* Every tetrahedron slot (rest pose only, SPEC §5.1). */
static sat_status build_tetrahedra(sat_smoother *sm, sat_error *err) {
  const size_t slots = sm->nbr_ptr[sm->n];
  sm->valid = calloc_array(slots, sizeof *sm->valid);
  sm->inv = alloc_array(slots ? slots : 1, 9 * sizeof *sm->inv); /* read only where valid */
  if (!sm->valid || !sm->inv) return sat_fail_oom(err, SMOOTH_STAGE);
  sat_parallel_for(sm->n, sm->threads, tetra_worker, sm);
  sm->invalid_count = 0;
  for (size_t j = 0; j < sm->n; j++)
    if (sm->nbr_ptr[j + 1] - sm->nbr_ptr[j] >= 3)
      for (size_t t = sm->nbr_ptr[j]; t < sm->nbr_ptr[j + 1]; t++) sm->invalid_count += !sm->valid[t];
  return SAT_OK;
}

/* ------------------------------------------------------------------------------------------------
 * Union-find: every coupled part of the system needs a data anchor, or N is singular
 * --------------------------------------------------------------------------------------------- */

static size_t uf_find(size_t *parent, size_t v) {
  while (parent[v] != v) {
    parent[v] = parent[parent[v]];
    v = parent[v];
  }
  return v;
}

static void uf_union(size_t *parent, size_t a, size_t b) {
  a = uf_find(parent, a);
  b = uf_find(parent, b);
  if (a == b) return;
  if (a < b) parent[b] = a; else parent[a] = b; /* the root is the smallest index of the part */
}

static sat_status check_anchors(const sat_smoother *sm, sat_error *err) {
  const size_t n = sm->n;
  size_t *parent = alloc_array(n, sizeof *parent);
  uint8_t *anchored = calloc_array(n, 1);
  sat_status st = SAT_OK;
  if (!parent || !anchored) {
    st = sat_fail_oom(err, SMOOTH_STAGE);
    goto cleanup;
  }
  for (size_t v = 0; v < n; v++) parent[v] = v;
  for (size_t j = 0; j < n; j++) {
    const int32_t *a = sm->nbr + sm->nbr_ptr[j];
    const size_t m = sm->nbr_ptr[j + 1] - sm->nbr_ptr[j];
    const double *om = sm->omega + 4 * j;
    /* every row with a positive weight couples j with the neighbours it touches (a superset is
     * harmless here: only a part with no coupling to any anchor is reported) */
    for (size_t k = 0; k < m; k++) {
      if (om[OMEGA_L] > 0.0) uf_union(parent, j, (size_t)a[k]);
      if (m >= 3 && sm->valid[sm->nbr_ptr[j] + k] && (om[OMEGA_R] > 0.0 || om[OMEGA_S] > 0.0)) {
        uf_union(parent, j, (size_t)a[(k + m - 1) % m]);
        uf_union(parent, j, (size_t)a[k]);
        uf_union(parent, j, (size_t)a[(k + 1) % m]);
      }
    }
  }
  for (size_t v = 0; v < n; v++)
    if (sm->omega[4 * v + OMEGA_D] > 0.0) anchored[uf_find(parent, v)] = 1;
  size_t parts = 0, bad = 0, first_bad = 0;
  for (size_t v = 0; v < n; v++) {
    if (uf_find(parent, v) != v) continue;
    parts++;
    if (!anchored[v]) {
      if (bad == 0) first_bad = v;
      bad++;
    }
  }
  if (bad > 0)
    st = sat_fail(err, SAT_ERROR_SOLVER, SMOOTH_STAGE, (long)first_bad,
                  "%zu of the %zu coupled parts of the target (the first contains vertex %zu) have no vertex with a "
                  "positive data weight w^d, so the smoothing system is singular; give w^d > 0 to at least one "
                  "vertex of every part.",
                  bad, parts, first_bad);
cleanup:
  sat_free(parent);
  sat_free(anchored);
  return st;
}

/* ------------------------------------------------------------------------------------------------
 * Assembly of N (static) and of the per-frame right-hand side structures
 * --------------------------------------------------------------------------------------------- */

/* The block of vertex j over {j} + a_j is sparse: a row of tetrahedron k touches j and the
 * cyclically consecutive a[k-1] .. a[k+2], so a[p] and a[q] are coupled only when their cyclic
 * distance is at most 3. For m >= 7 the block is stored as (j,j), row j, column j and a cyclic band
 * of half-width 3 (1 + 9m entries); smaller blocks, where band offsets alias, are stored densely. */
#define BAND 3

static size_t block_entries(size_t m) { return m < 2 * BAND + 1 ? (m + 1) * (m + 1) : 1 + (2 + 2 * BAND + 1) * m; }

/* Storage position of local entry (p, q); local 0 = j, 1 + k = a[k]. */
static size_t block_at(size_t m, int p, int q) {
  if (m < 2 * BAND + 1) return (size_t)p * (m + 1) + (size_t)q;
  if (p == 0) return q == 0 ? 0 : (size_t)q;              /* row j: 1 .. m */
  if (q == 0) return m + (size_t)p;                        /* column j: m + 1 .. 2m */
  const long k = p - 1, m_l = (long)m;
  long d = (long)(q - 1) - k;                              /* cyclic offset in -BAND .. BAND */
  if (d > BAND) d -= m_l;
  if (d < -BAND) d += m_l;
  return 1 + 2 * m + (size_t)((2 * BAND + 1) * k + d + BAND);
}

/* Inverse of block_at for the band layout (dense layout: p = at / (m+1), q = at % (m+1)). */
static void block_pq(size_t m, size_t at, size_t *r_p, size_t *r_q) {
  if (m < 2 * BAND + 1) {
    *r_p = at / (m + 1), *r_q = at % (m + 1);
  } else if (at == 0) {
    *r_p = 0, *r_q = 0;
  } else if (at <= m) {
    *r_p = 0, *r_q = at;
  } else if (at <= 2 * m) {
    *r_p = at - m, *r_q = 0;
  } else {
    const size_t e = at - 1 - 2 * m, k = e / (2 * BAND + 1), d = e % (2 * BAND + 1);
    *r_p = 1 + k;
    *r_q = 1 + (k + m + d - BAND) % m;
  }
}

/* Adds alpha alpha^T of a (row-scaled) row into the block. */
static void block_add(double *block, uint8_t *touched, size_t m, const local_row *r) {
  for (int p = 0; p < r->count; p++)
    for (int q = 0; q < r->count; q++) {
      const size_t at = block_at(m, r->idx[p], r->idx[q]);
      block[at] += r->coef[p] * r->coef[q];
      touched[at] = 1;
    }
}

/* The rows of vertex j accumulated into its block. */
static void vertex_block(const sat_smoother *sm, size_t j, double *block, uint8_t *touched) {
  const size_t m = sm->nbr_ptr[j + 1] - sm->nbr_ptr[j], base = sm->nbr_ptr[j], size = block_entries(m);
  const double *om = sm->omega + 4 * j;
  local_row r = {0, {0}, {0}};
  memset(block, 0, size * sizeof *block);
  memset(touched, 0, size);
  if (om[OMEGA_D] > 0.0) {
    r.count = 1, r.idx[0] = 0, r.coef[0] = om[OMEGA_D];
    block_add(block, touched, m, &r);
  }
  if (om[OMEGA_L] > 0.0) {
    for (size_t k = 0; k < m; k++) {
      r.count = 2, r.idx[0] = 0, r.coef[0] = om[OMEGA_L], r.idx[1] = 1 + (int)k, r.coef[1] = -om[OMEGA_L];
      block_add(block, touched, m, &r);
    }
  }
  if (m < 3) return;
  for (size_t k = 0; k < m; k++) {
    const size_t t = base + k, t1 = base + (k + 1) % m;
    if (!sm->valid[t]) continue;
    if (om[OMEGA_R] > 0.0) {
      for (int i = 0; i < 3; i++) {
        row_rigid(&r, m, k, sm->inv + 9 * t, i);
        row_scale(&r, om[OMEGA_R]);
        block_add(block, touched, m, &r);
      }
    }
    if (om[OMEGA_S] > 0.0 && sm->valid[t1]) {
      for (int i = 0; i < 3; i++) {
        row_smooth(&r, m, k, sm->inv + 9 * t, sm->inv + 9 * t1, i);
        row_scale(&r, om[OMEGA_S]);
        block_add(block, touched, m, &r);
      }
    }
  }
}

/* Both triangles from the lower one: column j = the rows i < j of row j (in increasing i), then
 * column j of the lower triangle. The upper entries are copies, so N is exactly symmetric. */
static sat_status mirror_lower(const sat_csc *lower, sat_csc *r_full, sat_error *err) {
  const size_t n = lower->n;
  sat_csc full = {n, NULL, NULL, NULL};
  size_t *next = alloc_array(n, sizeof *next);
  size_t total = 0;
  for (size_t j = 0; j < n; j++)
    for (int32_t k = lower->colptr[j]; k < lower->colptr[j + 1]; k++) total += (size_t)lower->row[k] == j ? 1 : 2;
  if (total > (size_t)INT32_MAX) {
    sat_free(next);
    return sat_fail(err, SAT_ERROR_ARGUMENT, SMOOTH_STAGE, -1,
                    "The smoothing matrix has %zu nonzeros, beyond the 32-bit solver interfaces.", total);
  }
  full.colptr = alloc_array(n + 1, sizeof *full.colptr);
  full.row = alloc_array(total, sizeof *full.row);
  full.val = alloc_array(total, sizeof *full.val);
  if (!next || !full.colptr || !full.row || !full.val) {
    sat_free(next);
    sat_csc_free(&full);
    return sat_fail_oom(err, SMOOTH_STAGE);
  }
  for (size_t j = 0; j <= n; j++) full.colptr[j] = 0;
  for (size_t j = 0; j < n; j++)
    for (int32_t k = lower->colptr[j]; k < lower->colptr[j + 1]; k++) {
      full.colptr[j + 1]++;
      if ((size_t)lower->row[k] != j) full.colptr[lower->row[k] + 1]++;
    }
  for (size_t j = 0; j < n; j++) full.colptr[j + 1] += full.colptr[j];
  for (size_t j = 0; j < n; j++) next[j] = (size_t)full.colptr[j];
  for (size_t j = 0; j < n; j++)
    for (int32_t k = lower->colptr[j]; k < lower->colptr[j + 1]; k++) {
      const size_t i = (size_t)lower->row[k];
      if (i == j) continue;
      full.row[next[i]] = (int32_t)j; /* upper entry (j, i) of column i; j increases */
      full.val[next[i]++] = lower->val[k];
    }
  for (size_t j = 0; j < n; j++)
    for (int32_t k = lower->colptr[j]; k < lower->colptr[j + 1]; k++) {
      full.row[next[j]] = lower->row[k];
      full.val[next[j]++] = lower->val[k];
    }
  sat_free(next);
  *r_full = full;
  return SAT_OK;
}

/* Blocks of vertices [begin, end) written as lower-triangle triplets into each vertex's own range
 * [offset[j], offset[j+1]); unused positions get row -1 and are squeezed out afterwards. */
typedef struct block_job {
  const sat_smoother *sm;
  const size_t *offset;
  int32_t *ti, *tj;
  double *tx;
  double *block;        /* threads x max_size */
  uint8_t *touched;     /* threads x max_size */
  size_t max_size;
} block_job;

static void block_worker(void *user, size_t begin, size_t end, int thread) {
  const block_job *job = user;
  const sat_smoother *sm = job->sm;
  double *block = job->block + (size_t)thread * job->max_size;
  uint8_t *touched = job->touched + (size_t)thread * job->max_size;
  for (size_t j = begin; j < end; j++) {
    const size_t m = sm->nbr_ptr[j + 1] - sm->nbr_ptr[j], size = block_entries(m), base = job->offset[j];
    const int32_t *a = sm->nbr + sm->nbr_ptr[j];
    vertex_block(sm, j, block, touched);
    for (size_t at = 0; at < size; at++) {
      size_t p, q;
      block_pq(m, at, &p, &q);
      const int32_t gi = p == 0 ? (int32_t)j : a[p - 1], gj = q == 0 ? (int32_t)j : a[q - 1];
      /* lower triangle only; mirrored below (the block is symmetric) */
      job->ti[base + at] = touched[at] && gi >= gj ? gi : -1;
      job->tj[base + at] = gj;
      job->tx[base + at] = block[at];
    }
  }
}

/* N = A^T A from the rest data only (the same code for creation and sat_smoother_assemble, so two
 * assemblies are bit-identical, whatever the number of threads). */
static sat_status assemble_matrix(const sat_smoother *sm, sat_csc *r_N, sat_error *err) {
  const size_t n = sm->n;
  size_t max_size = 0;
  sat_status st = SAT_OK;
  sat_csc lower = {0, NULL, NULL, NULL};
  size_t *offset = alloc_array(n + 1, sizeof *offset);
  if (!offset) return sat_fail_oom(err, SMOOTH_STAGE);
  offset[0] = 0;
  for (size_t j = 0; j < n; j++) {
    const size_t size = block_entries(sm->nbr_ptr[j + 1] - sm->nbr_ptr[j]);
    if (size > max_size) max_size = size;
    if (offset[j] > SIZE_MAX / 2 - size) {
      sat_free(offset);
      return sat_fail(err, SAT_ERROR_ARGUMENT, SMOOTH_STAGE, (long)j, "The smoothing matrix of %zu vertices is too large.", n);
    }
    offset[j + 1] = offset[j] + size;
  }
  const size_t total = offset[n];
  const int threads = (size_t)sm->threads > n ? (int)n : sm->threads;
  block_job job = {sm, offset, alloc_array(total, sizeof(int32_t)), alloc_array(total, sizeof(int32_t)),
                   alloc_array(total, sizeof(double)), alloc_array((size_t)threads, max_size * sizeof(double)),
                   alloc_array((size_t)threads, max_size), max_size};
  if (!job.ti || !job.tj || !job.tx || !job.block || !job.touched) {
    st = sat_fail_oom(err, SMOOTH_STAGE);
    goto cleanup;
  }
  sat_parallel_for(n, threads, block_worker, &job);
  size_t nz = 0;
  for (size_t e = 0; e < total; e++) {
    if (job.ti[e] < 0) continue;
    job.ti[nz] = job.ti[e];
    job.tj[nz] = job.tj[e];
    job.tx[nz] = job.tx[e];
    nz++;
  }
  st = sat_csc_from_triplets(n, job.ti, job.tj, job.tx, nz, &lower, err);
  if (st == SAT_OK) st = mirror_lower(&lower, r_N, err);
cleanup:
  sat_csc_free(&lower);
  sat_free(offset);
  sat_free(job.ti);
  sat_free(job.tj);
  sat_free(job.tx);
  sat_free(job.block);
  sat_free(job.touched);
  return st;
}

/* The CSR pattern of A_R^T restricted to the corners a[k-1], a[k], a[k+1] (corner j is summed
 * per vertex, g_own): for every vertex v, one reference 3 t + r per valid tetrahedron t with E_r
 * whose corner r is v. */
static sat_status build_rigid_gather(sat_smoother *sm, sat_error *err) {
  const size_t n = sm->n, slots = sm->nbr_ptr[n];
  if (slots > (size_t)(UINT32_MAX / 3))
    return sat_fail(err, SAT_ERROR_ARGUMENT, SMOOTH_STAGE, -1,
                    "The %zu smoothing tetrahedra exceed the 32-bit references of the right-hand side.", slots);
  sm->rigid_ptr = sat_calloc(n + 1, sizeof *sm->rigid_ptr);
  if (!sm->rigid_ptr) return sat_fail_oom(err, SMOOTH_STAGE);
  size_t *fill = NULL;
  for (int pass = 0; pass < 2; pass++) {
    if (pass == 1) {
      for (size_t v = 0; v < n; v++) sm->rigid_ptr[v + 1] += sm->rigid_ptr[v];
      sm->rigid_ref = calloc_array(sm->rigid_ptr[n], sizeof *sm->rigid_ref);
      fill = alloc_array(n, sizeof *fill);
      if (!sm->rigid_ref || !fill) {
        sat_free(fill);
        return sat_fail_oom(err, SMOOTH_STAGE);
      }
      memcpy(fill, sm->rigid_ptr, n * sizeof *fill);
    }
    for (size_t j = 0; j < n; j++) {
      const size_t m = sm->nbr_ptr[j + 1] - sm->nbr_ptr[j], base = sm->nbr_ptr[j];
      if (m < 3 || !(sm->omega[4 * j + OMEGA_R] > 0.0)) continue;
      const int32_t *a = sm->nbr + base;
      for (size_t k = 0; k < m; k++) {
        const size_t t = base + k;
        if (!sm->valid[t]) continue;
        const size_t corner[3] = {(size_t)a[(k + m - 1) % m], (size_t)a[k], (size_t)a[(k + 1) % m]};
        for (size_t r = 0; r < 3; r++) {
          if (pass == 0)
            sm->rigid_ptr[corner[r] + 1]++;
          else
            sm->rigid_ref[fill[corner[r]]++] = (uint32_t)(3 * t + r);
        }
      }
    }
  }
  sat_free(fill);
  return SAT_OK;
}

/* E_l: with rest edges its right-hand side is static (summed into rhs_static); with el_rotated it
 * is kept as a gather of (source vertex, omega_l^2 edge) whose Qbar changes per frame. */
static sat_status build_length_part(sat_smoother *sm, sat_error *err) {
  const size_t n = sm->n;
  sm->length_ptr = sat_calloc(n + 1, sizeof *sm->length_ptr);
  if (!sm->length_ptr) return sat_fail_oom(err, SMOOTH_STAGE);
  for (size_t j = 0; j < n; j++) {
    const size_t m = sm->nbr_ptr[j + 1] - sm->nbr_ptr[j];
    if (!(sm->omega[4 * j + OMEGA_L] > 0.0) || m == 0) continue;
    sm->length_ptr[j + 1]++;
    for (size_t k = 0; k < m; k++) sm->length_ptr[(size_t)sm->nbr[sm->nbr_ptr[j] + k] + 1]++;
  }
  for (size_t v = 0; v < n; v++) sm->length_ptr[v + 1] += sm->length_ptr[v];
  const size_t entries = sm->length_ptr[n];
  size_t *fill = alloc_array(n, sizeof *fill);
  sm->length_src = calloc_array(entries, sizeof *sm->length_src);
  sm->length_vec = calloc_array(entries, 3 * sizeof *sm->length_vec);
  if (!fill || !sm->length_src || !sm->length_vec) {
    sat_free(fill);
    return sat_fail_oom(err, SMOOTH_STAGE);
  }
  memcpy(fill, sm->length_ptr, n * sizeof *fill);
  for (size_t j = 0; j < n; j++) {
    const size_t m = sm->nbr_ptr[j + 1] - sm->nbr_ptr[j];
    const double w = sm->omega[4 * j + OMEGA_L];
    if (!(w > 0.0) || m == 0) continue;
    const int32_t *a = sm->nbr + sm->nbr_ptr[j];
    const double *xj = sm->rest + 3 * j;
    /* row (j,k): omega (Y_j - Y_a) = omega Qbar_j (X_j - X_a) */
    const size_t own = fill[j]++;
    sm->length_src[own] = (int32_t)j;
    double *sum = sm->length_vec + 3 * own;
    for (size_t k = 0; k < m; k++) {
      double d[3];
      sat_v3_sub(d, xj, sm->rest + 3 * (size_t)a[k]);
      const size_t e = fill[a[k]]++;
      sm->length_src[e] = (int32_t)j;
      for (int c = 0; c < 3; c++) {
        sum[c] += w * w * d[c];
        sm->length_vec[3 * e + c] = -w * w * d[c];
      }
    }
  }
  sat_free(fill);
  if (!sm->el_rotated) {
    for (size_t v = 0; v < n; v++)
      for (size_t e = sm->length_ptr[v]; e < sm->length_ptr[v + 1]; e++)
        for (int c = 0; c < 3; c++) sm->rhs_static[c * n + v] += sm->length_vec[3 * e + c];
    sat_free(sm->length_ptr);
    sat_free(sm->length_src);
    sat_free(sm->length_vec);
    sm->length_ptr = NULL;
    sm->length_src = NULL;
    sm->length_vec = NULL;
  }
  return SAT_OK;
}

/* ------------------------------------------------------------------------------------------------
 * Public
 * --------------------------------------------------------------------------------------------- */

void sat_smoother_free(sat_smoother *sm) {
  if (!sm) return;
  sat_factor_free(sm->factor);
  sat_free(sm->rest);
  sat_free(sm->nbr_ptr);
  sat_free(sm->nbr);
  sat_free(sm->valid);
  sat_free(sm->inv);
  sat_free(sm->omega);
  sat_free(sm->rigid_ptr);
  sat_free(sm->rigid_ref);
  sat_free(sm->length_ptr);
  sat_free(sm->length_src);
  sat_free(sm->length_vec);
  sat_free(sm->rhs_static);
  sat_free(sm->wd2);
  sat_free(sm->g);
  sat_free(sm->g_own);
  sat_free(sm->qbar);
  sat_free(sm->rhs);
  sat_free(sm->y);
  sat_free(sm);
}

sat_status sat_smoother_create(const sat_smooth_input *in, sat_smoother **r_smoother, sat_error *err) {
  if (!r_smoother) return sat_fail(err, SAT_ERROR_ARGUMENT, SMOOTH_STAGE, -1, "The smoother output pointer is NULL.");
  *r_smoother = NULL;
  sat_status st = check_input(in, err);
  if (st != SAT_OK) return st;
  const size_t n = in->rest->vertex_count;
  sat_csc N = {0, NULL, NULL, NULL};
  sat_smoother *sm = sat_calloc(1, sizeof *sm);
  if (!sm) return sat_fail_oom(err, SMOOTH_STAGE);
  sm->n = n;
  sm->el_rotated = in->el_rotated != 0;
  sm->force_rotation = in->force_rotation != 0;
  sm->threads = sat_thread_count(in->threads);
  sm->rest = alloc_array(n, 3 * sizeof *sm->rest);
  sm->omega = alloc_array(n, 4 * sizeof *sm->omega);
  sm->wd2 = alloc_array(n, sizeof *sm->wd2);
  sm->rhs_static = calloc_array(n, 3 * sizeof *sm->rhs_static);
  sm->rhs = alloc_array(n, 3 * sizeof *sm->rhs);
  sm->y = alloc_array(n, 3 * sizeof *sm->y);
  if (!sm->rest || !sm->omega || !sm->wd2 || !sm->rhs_static || !sm->rhs || !sm->y) {
    st = sat_fail_oom(err, SMOOTH_STAGE);
    goto cleanup;
  }
  memcpy(sm->rest, in->rest->positions, n * 3 * sizeof *sm->rest);
  {
    /* row scales (file header, "Weighting") */
    double d = sat_bbox_diagonal(sm->rest, n);
    if (!(d > 0.0)) d = 1.0;
    for (size_t v = 0; v < n; v++) {
      double *om = sm->omega + 4 * v;
      if (in->weighting == SAT_WEIGHTING_NORMALIZED) {
        om[OMEGA_S] = sqrt(in->w_smooth[v]);
        om[OMEGA_R] = sqrt(in->w_rigid[v]);
        om[OMEGA_L] = sqrt(in->w_length[v]) / d;
        om[OMEGA_D] = sqrt(in->w_data[v]) / d;
      } else {
        om[OMEGA_S] = in->w_smooth[v];
        om[OMEGA_R] = in->w_rigid[v];
        om[OMEGA_L] = in->w_length[v];
        om[OMEGA_D] = in->w_data[v];
      }
      sm->wd2[v] = om[OMEGA_D] * om[OMEGA_D];
    }
  }
  if ((st = build_neighbourhoods(sm, in->rest, in->radius, err)) != SAT_OK) goto cleanup;
  if ((st = build_tetrahedra(sm, err)) != SAT_OK) goto cleanup;
  if ((st = check_anchors(sm, err)) != SAT_OK) goto cleanup;
  if ((st = assemble_matrix(sm, &N, err)) != SAT_OK) goto cleanup;
  sm->nnz = (size_t)N.colptr[n];
  if ((st = build_rigid_gather(sm, err)) != SAT_OK) goto cleanup;
  if ((st = build_length_part(sm, err)) != SAT_OK) goto cleanup;
  sm->g = alloc_array(sm->nbr_ptr[n] ? sm->nbr_ptr[n] : 1, 9 * sizeof *sm->g); /* written before read */
  sm->g_own = calloc_array(n, 3 * sizeof *sm->g_own);
  if (!sm->g || !sm->g_own || (sm->el_rotated && !(sm->qbar = calloc_array(n, 9 * sizeof *sm->qbar)))) {
    st = sat_fail_oom(err, SMOOTH_STAGE);
    goto cleanup;
  }
  st = sat_factor_create(&N, in->solver, &sm->factor, err);
cleanup:
  sat_csc_free(&N);
  if (st != SAT_OK) {
    sat_smoother_free(sm);
    return st;
  }
  *r_smoother = sm;
  return SAT_OK;
}

/* Per-frame step 1 over vertices [begin, end): for every valid tetrahedron of j, M(V^new), its
 * polar factor Q and G = omega_r^2 Q C^T; Qbar_j (el_rotated). Each vertex writes only its own
 * slots. */
static void frame_rotations(void *user, size_t begin, size_t end, int thread) {
  (void)thread;
  sat_smoother *sm = user;
  const double *vnew = sm->vnew;
  for (size_t j = begin; j < end; j++) {
    const size_t m = sm->nbr_ptr[j + 1] - sm->nbr_ptr[j], base = sm->nbr_ptr[j];
    const int32_t *a = sm->nbr + base;
    const double w = sm->omega[4 * j + OMEGA_R], w2 = w * w;
    const int rigid = w > 0.0, frame = sm->el_rotated && sm->omega[4 * j + OMEGA_L] > 0.0;
    double own[3] = {0.0, 0.0, 0.0}, sum[9] = {0};
    int any = 0;
    if (m >= 3 && (rigid || frame)) {
      for (size_t k = 0; k < m; k++) {
        const size_t t = base + k;
        if (!sm->valid[t]) continue;
        const double *c = sm->inv + 9 * t;
        double mk[9], q[9];
        local_map(vnew, j, a, m, k, c, mk);
        if (frame) {
          for (int e = 0; e < 9; e++) sum[e] += mk[e];
          any = 1;
        }
        if (!rigid) continue;
        sat_polar_fast(mk, sm->force_rotation, q);
        double *g = sm->g + 9 * t;
        for (int r = 0; r < 3; r++)
          for (int cc = 0; cc < 3; cc++) {
            const double v = w2 * (q[3 * cc] * c[3 * r] + q[3 * cc + 1] * c[3 * r + 1] + q[3 * cc + 2] * c[3 * r + 2]);
            g[3 * r + cc] = v;
            own[cc] -= v;
          }
      }
    }
    memcpy(sm->g_own + 3 * j, own, sizeof own);
    if (frame) {
      if (any)
        sat_polar(sum, sm->force_rotation, sm->qbar + 9 * j, NULL);
      else
        rotated_frame(sm, vnew, j, sm->qbar + 9 * j);
    }
  }
}

/* Per-frame step 2 over vertices [begin, end): rhs_c = static + A_R^T b_R + omega_d^2 V^new
 * (+ rotated E_l), a gather in a fixed order. */
static void frame_rhs(void *user, size_t begin, size_t end, int thread) {
  (void)thread;
  sat_smoother *sm = user;
  const size_t n = sm->n;
  const double *vnew = sm->vnew;
  for (size_t v = begin; v < end; v++) {
    double acc[3];
    for (int c = 0; c < 3; c++)
      acc[c] = sm->rhs_static[c * n + v] + sm->wd2[v] * vnew[3 * v + c] + sm->g_own[3 * v + c];
    for (size_t e = sm->rigid_ptr[v]; e < sm->rigid_ptr[v + 1]; e++) {
      const double *g = sm->g + 3 * (size_t)sm->rigid_ref[e];
      acc[0] += g[0];
      acc[1] += g[1];
      acc[2] += g[2];
    }
    if (sm->length_ptr) {
      for (size_t e = sm->length_ptr[v]; e < sm->length_ptr[v + 1]; e++) {
        const double *q = sm->qbar + 9 * (size_t)sm->length_src[e], *d = sm->length_vec + 3 * e;
        for (int c = 0; c < 3; c++) acc[c] += q[3 * c] * d[0] + q[3 * c + 1] * d[1] + q[3 * c + 2] * d[2];
      }
    }
    for (int c = 0; c < 3; c++) sm->rhs[c * n + v] = acc[c];
  }
}

static sat_status check_vnew(const sat_smoother *sm, const double *vnew, sat_error *err) {
  if (!vnew) return sat_fail(err, SAT_ERROR_ARGUMENT, SMOOTH_STAGE, -1, "The positions to smooth are missing (NULL).");
  for (size_t v = 0; v < sm->n; v++)
    if (!isfinite(vnew[3 * v]) || !isfinite(vnew[3 * v + 1]) || !isfinite(vnew[3 * v + 2]))
      return sat_fail(err, SAT_ERROR_NUMERIC, SMOOTH_STAGE, (long)v,
                      "Vertex %zu reaches the smoothing with a NaN or infinite position.", v);
  return SAT_OK;
}

sat_status sat_smoother_solve(sat_smoother *sm, const double *vnew, double *r_y, sat_error *err) {
  if (!sm || !r_y) return sat_fail(err, SAT_ERROR_ARGUMENT, SMOOTH_STAGE, -1, "The smoother or the output is NULL.");
  sat_status st = check_vnew(sm, vnew, err);
  if (st != SAT_OK) return st;
  const size_t n = sm->n;
  sm->vnew = vnew;
  sat_parallel_for(n, sm->threads, frame_rotations, sm);
  sat_parallel_for(n, sm->threads, frame_rhs, sm);
  sm->vnew = NULL;
  st = sat_factor_solve(sm->factor, sm->rhs, sm->y, 3, err);
  if (st != SAT_OK) return st;
  for (size_t v = 0; v < n; v++)
    for (int c = 0; c < 3; c++) r_y[3 * v + c] = sm->y[c * n + v];
  return SAT_OK;
}

sat_status sat_smoother_assemble(const sat_smoother *sm, const double *vnew, sat_csc *r_N, double *r_rhs,
                                 sat_error *err) {
  if (!sm || !r_N || !r_rhs)
    return sat_fail(err, SAT_ERROR_ARGUMENT, SMOOTH_STAGE, -1, "The smoother or an output of the assembly is NULL.");
  sat_status st = check_vnew(sm, vnew, err);
  if (st != SAT_OK) return st;
  const size_t n = sm->n;
  double *rhs = calloc_array(n, 3 * sizeof *rhs);
  if (!rhs) return sat_fail_oom(err, SMOOTH_STAGE);
  /* the right-hand side row by row, straight from the definitions (no precomputed gathers) */
  for (size_t j = 0; j < n; j++) {
    const size_t m = sm->nbr_ptr[j + 1] - sm->nbr_ptr[j], base = sm->nbr_ptr[j];
    const int32_t *a = sm->nbr + base;
    const double *om = sm->omega + 4 * j;
    /* E_d: omega (Y_j) = omega V^new_j */
    for (int c = 0; c < 3; c++) rhs[c * n + j] += om[OMEGA_D] * om[OMEGA_D] * vnew[3 * j + c];
    if (om[OMEGA_L] > 0.0 && m > 0) {
      double qbar[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
      if (sm->el_rotated) rotated_frame(sm, vnew, j, qbar);
      for (size_t k = 0; k < m; k++) {
        double d[3], b[3];
        sat_v3_sub(d, sm->rest + 3 * j, sm->rest + 3 * (size_t)a[k]);
        for (int c = 0; c < 3; c++) b[c] = om[OMEGA_L] * (qbar[3 * c] * d[0] + qbar[3 * c + 1] * d[1] + qbar[3 * c + 2] * d[2]);
        for (int c = 0; c < 3; c++) {
          rhs[c * n + j] += om[OMEGA_L] * b[c];
          rhs[c * n + (size_t)a[k]] -= om[OMEGA_L] * b[c];
        }
      }
    }
    if (m < 3 || !(om[OMEGA_R] > 0.0)) continue;
    for (size_t k = 0; k < m; k++) {
      const size_t t = base + k;
      if (!sm->valid[t]) continue;
      double mk[9], q[9];
      local_map(vnew, j, a, m, k, sm->inv + 9 * t, mk);
      sat_polar(mk, sm->force_rotation, q, NULL);
      for (int i = 0; i < 3; i++) {
        local_row r = {0, {0}, {0}};
        row_rigid(&r, m, k, sm->inv + 9 * t, i);
        row_scale(&r, om[OMEGA_R]);
        for (int p = 0; p < r.count; p++) {
          const size_t v = r.idx[p] == 0 ? j : (size_t)a[r.idx[p] - 1];
          for (int c = 0; c < 3; c++) rhs[c * n + v] += r.coef[p] * om[OMEGA_R] * q[3 * c + i];
        }
      }
    }
  }
  sat_csc N = {0, NULL, NULL, NULL};
  st = assemble_matrix(sm, &N, err);
  if (st == SAT_OK) {
    *r_N = N;
    memcpy(r_rhs, rhs, n * 3 * sizeof *rhs);
  }
  sat_free(rhs);
  return st;
}

size_t sat_smoother_matrix_nonzeros(const sat_smoother *sm) { return sm ? sm->nnz : 0; }

size_t sat_smoother_invalid_tetrahedra(const sat_smoother *sm) { return sm ? sm->invalid_count : 0; }

/*
 * weights.c — windowed mean value coordinates of the target ROI vertices in the mapped source ROI,
 * stored as one CSR matrix per sketch pair (SPEC §3.2–3.4).
 *
 * Paper: Lu, Zhang, Ye 2008, §3.1 (local window r = 0.18 of the target sketch length) and §4.2
 * (open ROIs closed by a virtual vertex at infinity per hole). SPEC §3.2 makes the hole rule precise
 * (fan caps to each boundary loop's centroid C_h, C_h virtual: mu = 0) and adds the safeguard
 * (rho = sum_real / sum_all < rho_min, or a cancelling sum, switches the row to keep-centroid, then
 * to Shepard weights), the keep-centroid OPTION (C_h real, its weight folded into its loop) and the
 * extrapolation guard (sum |lambda| > limit). SPEC §3.3 defines the window as an arc-length interval
 * [l_i - r/2, l_i + r/2] clipped to [0, 1], grown by x1.5 until it holds 4 triangles.
 * The coordinates themselves are Ju, Schaefer, Warren 2005 (mvc.c).
 *
 * Rows. Paper rule: one MVC evaluation with mu(C_h) = 0, which also yields sum_all (C_h real) for
 * rho; only when the safeguard or the guard fires is the keep-centroid row evaluated (C_h real,
 * lambda_C / |loop| folded into the loop), and only when that cancels too (|sum| < 1e-3 sum |w|)
 * or also exceeds the guard's limit, Shepard weights. Row flags: KEEP_CENTROID / SHEPARD name the
 * fallback a paper row took; REJECTED (with SHEPARD) means that neither MVC row passed the
 * extrapolation guard; GROWN that the window was widened.
 *
 * Speed (SPEC §3.3, §9). Triangles are sorted by l_min, so a window is a range scan. The triangle
 * set of a window [lo, hi] is exactly {t : l_min(t) >= lo} ∩ {t : l_max(t) <= hi}, so it is named
 * by the pair (rank of lo among the sorted l_min, rank of hi among the sorted l_max). Queries are
 * processed in order of l, and each thread keeps the cage (triangles, boundary loops, caps) of the
 * last pair it saw: consecutive queries mostly share it, so per-vertex windows are EXACT (DEFAULT)
 * while a cage is built only when the window's triangle set changes. The reverse half-edges of the
 * whole ROI are found once, so a window's boundary costs O(1) per half-edge ("is a reverse in the
 * window?"), and cage vertices are numbered by their rank in the ROI, which keeps every row's
 * columns sorted without sorting. The SPEC's "cage cache per l-bin" OPTION (window_bins > 0)
 * centres every window at the centre of its l-bin of width r / window_bins instead; it can only save
 * cage builds, which the exact mode already shares. Measured by test_weights (20,000 queries in a
 * 2,000-triangle tube, window 0.18; 2-core machine shared with other jobs, so CPU time is quoted):
 * one thread spends about 0.56 s on the rows and 0.2 s on the gather (first touch of the 3.5 M-entry
 * output); with two threads each spends about 0.31 s and 0.09 s, and the serial setup is 0.01 s, so
 * about 0.45 s of wall time on two free cores. The binned option is not faster (within noise), so
 * exact windows are the DEFAULT.
 *
 * Every row is a deterministic function of its query: the cage of a window does not depend on which
 * thread built it or in which order, so any thread count gives a bit-identical matrix. Worker
 * threads grow their output buffers through the allocator hook, which must therefore be
 * thread-safe (as sat.h already requires for handles used from several threads).
 */
#include "sat_internal.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#define STAGE "weights"
#define MIN_WINDOW_TRIANGLES 4     /* SPEC §3.3: grow the window until it holds 4 triangles */
#define WINDOW_GROWTH 1.5
#define CANCEL_RATIO 1e-3          /* SPEC §3.2: |sum| < 1e-3 sum |w| means the sum cancelled */
#define EPS_DIST 1e-12             /* relative to the cage's bounding-box diagonal, as in mvc.c */
#define CHUNK_PER_THREAD 1024      /* queries per thread between two progress reports */
#define ROW_NONMANIFOLD 0x80       /* internal: the row's cage chose at a non-manifold boundary vertex */

/* ------------------------------------------------------------------------------------------------ */

void sat_csr_free(sat_csr *m) {
  if (!m) return;
  sat_free(m->ptr);
  sat_free(m->col);
  sat_free(m->val);
  sat_free(m->far_ptr);
  sat_free(m->far_node);
  sat_free(m->far_coef);
  if (m->tree) {
    sat_ftree_free(m->tree);
    sat_free(m->tree);
  }
  memset(m, 0, sizeof *m);
}

/* ------------------------------------------------------------------------------------------------ */

typedef struct tri_key {
  double lmin, lmax;
  int32_t index;
} tri_key;

static int tri_key_compare(const void *pa, const void *pb) {
  const tri_key *a = pa, *b = pb;
  if (a->lmin < b->lmin) return -1;
  if (a->lmin > b->lmin) return 1;
  return (a->index > b->index) - (a->index < b->index);
}

static int double_compare(const void *pa, const void *pb) {
  const double a = *(const double *)pa, b = *(const double *)pb;
  return (a > b) - (a < b);
}

typedef struct edge_key {
  uint64_t key; /* (from << 32) | to, ROI ranks */
  int32_t half_edge;
} edge_key;

static int edge_key_compare(const void *pa, const void *pb) {
  const edge_key *a = pa, *b = pb;
  if (a->key != b->key) return a->key < b->key ? -1 : 1;
  return (a->half_edge > b->half_edge) - (a->half_edge < b->half_edge);
}

/* first index of sorted edges with key >= k */
static size_t edge_lower_bound(const edge_key *e, size_t n, uint64_t k) {
  size_t lo = 0, hi = n;
  while (lo < hi) {
    const size_t mid = lo + (hi - lo) / 2;
    if (e[mid].key < k) lo = mid + 1; else hi = mid;
  }
  return lo;
}

typedef struct query_key {
  double l;
  int32_t index;
} query_key;

static int query_key_compare(const void *pa, const void *pb) {
  const query_key *a = pa, *b = pb;
  if (a->l < b->l) return -1;
  if (a->l > b->l) return 1;
  return (a->index > b->index) - (a->index < b->index);
}

/* first index with v[i] >= x */
static size_t lower_bound(const double *v, size_t n, double x) {
  size_t lo = 0, hi = n;
  while (lo < hi) {
    const size_t mid = lo + (hi - lo) / 2;
    if (v[mid] < x) lo = mid + 1; else hi = mid;
  }
  return lo;
}

/* first index with v[i] > x */
static size_t upper_bound(const double *v, size_t n, double x) {
  size_t lo = 0, hi = n;
  while (lo < hi) {
    const size_t mid = lo + (hi - lo) / 2;
    if (v[mid] <= x) lo = mid + 1; else hi = mid;
  }
  return lo;
}

/* ------------------------------------------------------------------------------------------------
 * Per-thread state: the cached cage and every scratch buffer, sized once for the whole ROI.
 * --------------------------------------------------------------------------------------------- */

typedef struct worker {
  /* the cage of the window last used (SPEC §3.3): window triangles, then the fan caps */
  int cage_valid;
  size_t key_a, key_b;
  size_t real_count;      /* real cage vertices, ascending source index (local ids 0..real_count) */
  size_t vert_count;      /* real_count + one centroid per boundary loop */
  size_t tri_count;       /* window triangles + caps */
  size_t loop_count;
  int nonmanifold;
  double eps_d;
  int32_t *src;           /* real_count: source vertex of each local real vertex */
  double *pos;            /* vert_count x 3 */
  uint8_t *mu;            /* vert_count: 1 real, 0 centroid (paper rule) */
  int32_t *tris;          /* tri_count x 3, local ids */
  size_t *loop_ptr;       /* loop_count + 1 */
  int32_t *loop_vert;     /* loop vertices (local ids), loop after loop */
  /* the cage's edge table (sat_mvc_weights_edges): window edges, then the caps' spokes */
  size_t edge_count;
  int32_t *tri_edge;      /* tri_count x 3: the edge opposite each corner */
  int32_t *edge_vert;     /* edge_count x 2, local ids */
  int32_t *edge_local;    /* per ROI edge: its cage edge id, valid where edge_stamp matches */
  uint32_t *edge_stamp;   /* per ROI edge */
  double *edge_scratch;   /* 6 per cage edge */

  /* cage building */
  int32_t *win;           /* window triangles (positions in the sorted triangle order) */
  int32_t *local;         /* ROI vertex rank -> local id; -1 outside the cage being built */
  int32_t *rank;          /* real cap: ROI rank of each local real vertex */
  uint32_t *in_window;    /* T: == stamp for the triangles of the cage being built */
  uint32_t stamp;
  size_t *out_ptr;        /* real cap + 1: boundary half-edges by origin */
  size_t *cursor;         /* real cap */
  int32_t *he_from, *he_to;
  int32_t *he_edge;       /* cage edge id of each boundary half-edge */
  uint8_t *he_state;      /* 1 boundary unused, 2 boundary chained */

  /* coordinates */
  double *w;              /* vert cap */
  double *scratch;        /* 4 x vert cap (mvc.c) */
  double *lambda;         /* real cap */

  /* output arena: rows written by this thread */
  int32_t *out_col;
  double *out_val;
  size_t out_len, out_cap;
  /* far-field compression (jb->tree): the row by ROI rank, the traversal stack, one compressed row,
   * and the arena of far entries */
  double *lam_rank;       /* roi_count, all zero between rows */
  int32_t *stack;
  sat_frow frow;
  int32_t *far_node;
  double *far_coef;
  size_t far_len, far_cap;
  double win_lo, win_hi;  /* l-range of the cage's real vertices */
  int failed;
} worker;

typedef struct job {
  const sat_weights_input *in;
  size_t T;
  const double *lmin;         /* T, sorted triangle order */
  const double *lmax;         /* T, sorted triangle order */
  const double *lmax_sorted;  /* T, ascending */
  const int32_t *tv;          /* 3T ROI vertex ranks, sorted triangle order */
  const int32_t *he_sorted;   /* 3T half-edges h = 3t + k (u = tv[h] -> v = tv[3t + (k+1)%3]) by (u, v) */
  const int32_t *rev_lo;      /* 3T: the reverses v -> u of h are he_sorted[rev_lo[h] .. rev_hi[h]) */
  const int32_t *rev_hi;
  const int32_t *edge_of_he;  /* 3T: undirected ROI edge id of half-edge h (sorted triangle order) */
  size_t edge_total;          /* ROI edges */
  const int32_t *roi_vertex;  /* roi_count: source index of each ROI rank, ascending */
  const double *roi_pos;      /* roi_count x 3: cage positions by rank */
  size_t roi_count;
  const int32_t *order;       /* queries in processing order */
  size_t chunk_begin;
  size_t *row_off;            /* query_count: offset in its worker's arena */
  size_t *row_len;            /* query_count */
  size_t *far_off;            /* query_count (compression only) */
  size_t *far_len;            /* query_count (compression only) */
  uint8_t *row_worker;        /* query_count */
  uint8_t *row_info;          /* query_count: SAT_ROW_* | ROW_NONMANIFOLD */
  worker *workers;
  size_t real_cap, vert_cap, tri_cap;
  sat_csr *gather;            /* the output, once the row lengths are known */
  const sat_ftree *tree;      /* far-field compression: the cluster tree (NULL: exact rows) */
  double theta;
} job;

static void worker_free(worker *wk) {
  sat_free(wk->src);
  sat_free(wk->pos);
  sat_free(wk->mu);
  sat_free(wk->tris);
  sat_free(wk->loop_ptr);
  sat_free(wk->loop_vert);
  sat_free(wk->win);
  sat_free(wk->in_window);
  sat_free(wk->local);
  sat_free(wk->rank);
  sat_free(wk->out_ptr);
  sat_free(wk->cursor);
  sat_free(wk->he_from);
  sat_free(wk->he_to);
  sat_free(wk->he_edge);
  sat_free(wk->tri_edge);
  sat_free(wk->edge_vert);
  sat_free(wk->edge_local);
  sat_free(wk->edge_stamp);
  sat_free(wk->edge_scratch);
  sat_free(wk->he_state);
  sat_free(wk->w);
  sat_free(wk->scratch);
  sat_free(wk->lambda);
  sat_free(wk->out_col);
  sat_free(wk->out_val);
  sat_free(wk->lam_rank);
  sat_free(wk->stack);
  sat_free(wk->frow.near_col);
  sat_free(wk->frow.near_val);
  sat_free(wk->frow.far_node);
  sat_free(wk->frow.far_coef);
  sat_free(wk->far_node);
  sat_free(wk->far_coef);
  memset(wk, 0, sizeof *wk);
}

/* Capacities: a window holds at most T triangles, 3T half-edges, 3T boundary half-edges (hence at
 * most 3T loops and 3T caps) and all roi_count <= 3T real vertices. */
static int worker_init(worker *wk, const job *jb) {
  const size_t T = jb->T, he = 3 * T;
  memset(wk, 0, sizeof *wk);
  wk->src = sat_malloc(jb->real_cap * sizeof(int32_t));
  wk->pos = sat_malloc(3 * jb->vert_cap * sizeof(double));
  wk->mu = sat_malloc(jb->vert_cap);
  wk->tris = sat_malloc(3 * jb->tri_cap * sizeof(int32_t));
  wk->loop_ptr = sat_malloc((he + 1) * sizeof(size_t));
  wk->loop_vert = sat_malloc(he * sizeof(int32_t));
  wk->win = sat_malloc(T * sizeof(int32_t));
  wk->in_window = sat_calloc(T, sizeof(uint32_t));
  wk->local = sat_malloc(jb->roi_count * sizeof(int32_t));
  wk->rank = sat_malloc(jb->real_cap * sizeof(int32_t));
  wk->out_ptr = sat_malloc((jb->real_cap + 1) * sizeof(size_t));
  wk->cursor = sat_malloc(jb->real_cap * sizeof(size_t));
  wk->he_from = sat_malloc(he * sizeof(int32_t));
  wk->he_to = sat_malloc(he * sizeof(int32_t));
  wk->he_edge = sat_malloc(he * sizeof(int32_t));
  /* cage edges: at most 3T window edges plus one spoke per boundary half-edge and per loop */
  const size_t edge_cap = 9 * T + 1;
  wk->tri_edge = sat_malloc(3 * jb->tri_cap * sizeof(int32_t));
  wk->edge_vert = sat_malloc(2 * edge_cap * sizeof(int32_t));
  wk->edge_local = sat_malloc((jb->edge_total ? jb->edge_total : 1) * sizeof(int32_t));
  wk->edge_stamp = sat_calloc(jb->edge_total ? jb->edge_total : 1, sizeof(uint32_t));
  wk->edge_scratch = sat_malloc(6 * edge_cap * sizeof(double));
  wk->he_state = sat_malloc(he);
  wk->w = sat_malloc(jb->vert_cap * sizeof(double));
  wk->scratch = sat_malloc(4 * jb->vert_cap * sizeof(double));
  wk->lambda = sat_malloc(jb->real_cap * sizeof(double));
  wk->out_cap = 4096;
  wk->out_col = sat_malloc(wk->out_cap * sizeof(int32_t));
  wk->out_val = sat_malloc(wk->out_cap * sizeof(double));
  if (!wk->src || !wk->pos || !wk->mu || !wk->tris || !wk->loop_ptr || !wk->loop_vert || !wk->win ||
      !wk->in_window || !wk->local || !wk->rank || !wk->out_ptr || !wk->cursor || !wk->he_from || !wk->he_to ||
      !wk->he_state || !wk->w || !wk->scratch || !wk->lambda || !wk->out_col || !wk->out_val || !wk->he_edge ||
      !wk->tri_edge || !wk->edge_vert || !wk->edge_local || !wk->edge_stamp || !wk->edge_scratch) {
    worker_free(wk);
    return -1;
  }
  for (size_t r = 0; r < jb->roi_count; r++) wk->local[r] = -1;
  if (jb->tree) {
    const size_t nodes = sat_ftree_stack_size(jb->tree);
    wk->lam_rank = sat_calloc(jb->roi_count ? jb->roi_count : 1, sizeof(double));
    wk->stack = sat_malloc(nodes * sizeof(int32_t));
    wk->frow.near_col = sat_malloc((jb->roi_count ? jb->roi_count : 1) * sizeof(int32_t));
    wk->frow.near_val = sat_malloc((jb->roi_count ? jb->roi_count : 1) * sizeof(double));
    wk->frow.far_node = sat_malloc(nodes * sizeof(int32_t));
    wk->frow.far_coef = sat_malloc(4 * nodes * sizeof(double));
    wk->far_cap = 1024;
    wk->far_node = sat_malloc(wk->far_cap * sizeof(int32_t));
    wk->far_coef = sat_malloc(4 * wk->far_cap * sizeof(double));
    if (!wk->lam_rank || !wk->stack || !wk->frow.near_col || !wk->frow.near_val || !wk->frow.far_node ||
        !wk->frow.far_coef || !wk->far_node || !wk->far_coef) {
      worker_free(wk);
      return -1;
    }
  }
  return 0;
}

/* ------------------------------------------------------------------------------------------------
 * Cage of a window: sub-mesh, boundary loops, fan caps (SPEC §3.2 steps 1–2)
 * --------------------------------------------------------------------------------------------- */

/* The counts of the cage being built, step by step. */
typedef struct cage_counts {
  size_t real;      /* real cage vertices */
  size_t edges;     /* cage edges so far */
  size_t boundary;  /* boundary half-edges of the window */
  size_t loops;     /* boundary loops (one centroid and one fan each) */
  size_t loop_verts;
  size_t tris;      /* window triangles, then caps */
  int nonmanifold;
} cage_counts;

/* Local ids of the window's vertices in ascending rank, i.e. ascending source index, so that every
 * row's columns come out sorted without a per-row sort; the window triangles in local ids. */
static size_t cage_real_vertices(worker *wk, const job *jb, size_t n) {
  const int32_t *tv = jb->tv;
  size_t lo = jb->roi_count, hi = 0;
  for (size_t i = 0; i < 3 * n; i++) {
    const int32_t r = tv[3 * (size_t)wk->win[i / 3] + i % 3];
    wk->local[r] = 0;
    if ((size_t)r < lo) lo = (size_t)r;
    if ((size_t)r >= hi) hi = (size_t)r + 1;
  }
  size_t real = 0;
  for (size_t r = lo; r < hi; r++) {
    if (wk->local[r] < 0) continue;
    wk->local[r] = (int32_t)real;
    wk->rank[real] = (int32_t)r;
    wk->src[real] = jb->roi_vertex[r];
    memcpy(wk->pos + 3 * real, jb->roi_pos + 3 * r, 3 * sizeof(double));
    wk->mu[real] = 1;
    real++;
  }
  for (size_t i = 0; i < n; i++) {
    for (int k = 0; k < 3; k++) wk->tris[3 * i + (size_t)k] = wk->local[tv[3 * (size_t)wk->win[i] + (size_t)k]];
  }
  for (size_t j = 0; j < real; j++) wk->local[wk->rank[j]] = -1;
  return real;
}

/* Marks the window's triangles, and numbers the window's edges, each once: the edge opposite
 * corner k of a triangle is its half-edge from corner k + 1 to corner k + 2. Returns the count. */
static size_t cage_window_edges(worker *wk, const job *jb, size_t n) {
  if (++wk->stamp == 0) {
    memset(wk->in_window, 0, jb->T * sizeof(uint32_t));
    memset(wk->edge_stamp, 0, (jb->edge_total ? jb->edge_total : 1) * sizeof(uint32_t));
    wk->stamp = 1;
  }
  for (size_t i = 0; i < n; i++) wk->in_window[wk->win[i]] = wk->stamp;
  size_t ne = 0;
  for (size_t i = 0; i < n; i++) {
    for (int k = 0; k < 3; k++) {
      const int k1 = (k + 1) % 3, k2 = (k + 2) % 3;
      const int32_t e = jb->edge_of_he[3 * (size_t)wk->win[i] + (size_t)k1];
      if (wk->edge_stamp[e] != wk->stamp) {
        wk->edge_stamp[e] = wk->stamp;
        wk->edge_local[e] = (int32_t)ne;
        wk->edge_vert[2 * ne] = wk->tris[3 * i + (size_t)k1];
        wk->edge_vert[2 * ne + 1] = wk->tris[3 * i + (size_t)k2];
        ne++;
      }
      wk->tri_edge[3 * i + (size_t)k] = wk->edge_local[e];
    }
  }
  return ne;
}

/* The boundary half-edges, grouped by origin (in triangle order within an origin). A half-edge u->v
 * is on the boundary when no reverse v->u belongs to a window triangle; the reverses were found once
 * for the whole ROI, so this is O(1) per half-edge. Returns their count. */
static size_t cage_boundary(worker *wk, const job *jb, size_t n, size_t real) {
  memset(wk->out_ptr, 0, (real + 1) * sizeof(size_t));
  size_t nb = 0;
  for (size_t i = 0; i < n; i++) {
    for (int k = 0; k < 3; k++) {
      const size_t h = 3 * (size_t)wk->win[i] + (size_t)k;
      int boundary = 1;
      for (int32_t r = jb->rev_lo[h]; r < jb->rev_hi[h] && boundary; r++) {
        if (wk->in_window[jb->he_sorted[r] / 3] == wk->stamp) boundary = 0;
      }
      /* he_state doubles as the per-half-edge boundary mark until the grouping below */
      wk->he_state[3 * i + (size_t)k] = (uint8_t)boundary;
      if (boundary) {
        wk->out_ptr[wk->tris[3 * i + (size_t)k] + 1]++;
        nb++;
      }
    }
  }
  for (size_t j = 0; j < real; j++) {
    wk->out_ptr[j + 1] += wk->out_ptr[j];
    wk->cursor[j] = wk->out_ptr[j];
  }
  for (size_t i = 0; i < 3 * n; i++) {
    if (!wk->he_state[i]) continue;
    const int32_t a = wk->tris[i], b = wk->tris[3 * (i / 3) + (i + 1) % 3];
    const size_t e = wk->cursor[a]++;
    wk->he_from[e] = a;
    wk->he_to[e] = b;
    wk->he_edge[e] = wk->tri_edge[3 * (i / 3) + (i + 2) % 3]; /* a -> b is opposite the third corner */
  }
  for (size_t e = 0; e < nb; e++) wk->he_state[e] = 1;
  return nb;
}

/* The unused boundary half-edge leaving v after u -> v: several leave v only at a non-manifold
 * vertex, and then the one that turns least from the incoming direction is taken (SPEC §3.2 step 1).
 * (size_t)-1 when none is left (an open chain of inconsistent input: its caps still close it). */
static size_t cage_next_half_edge(worker *wk, int32_t u, int32_t v, int *nonmanifold) {
  double din[3];
  sat_v3_sub(din, wk->pos + 3 * (size_t)v, wk->pos + 3 * (size_t)u);
  const double lin = sqrt(sat_v3_dot(din, din));
  size_t best = (size_t)-1, candidates = 0;
  double best_cos = 0.0;
  for (size_t f = wk->out_ptr[v]; f < wk->out_ptr[v + 1]; f++) {
    if (wk->he_state[f] != 1) continue;
    double dout[3];
    sat_v3_sub(dout, wk->pos + 3 * (size_t)wk->he_to[f], wk->pos + 3 * (size_t)v);
    const double lout = sqrt(sat_v3_dot(dout, dout));
    const double cosine = (lin > 0.0 && lout > 0.0) ? sat_v3_dot(din, dout) / (lin * lout) : -2.0;
    candidates++;
    if (best == (size_t)-1 || cosine > best_cos) {
      best = f;
      best_cos = cosine;
    }
  }
  if (candidates > 1) *nonmanifold = 1;
  return best;
}

/* Chains the boundary loop that starts at half-edge e0 and fans it to its centroid C_h with
 * (v, u, C_h), which runs opposite to u->v and so closes the surface with a consistent
 * orientation; C_h = the mean of the loop's vertices, "the centroid of the hole boundary". */
static void cage_close_loop(worker *wk, size_t e0, cage_counts *c) {
  const int32_t start = wk->he_from[e0];
  const int32_t centroid = (int32_t)(c->real + c->loops);
  wk->loop_ptr[c->loops] = c->loop_verts;
  size_t e = e0;
  /* spokes u -> C_h: one edge per loop vertex, shared by the two caps on either side of it */
  const int32_t first_spoke = (int32_t)c->edges;
  wk->edge_vert[2 * c->edges] = start;
  wk->edge_vert[2 * c->edges + 1] = centroid;
  c->edges++;
  int32_t spoke_u = first_spoke;
  for (;;) {
    const int32_t u = wk->he_from[e], v = wk->he_to[e];
    const size_t tri = c->tris;
    wk->he_state[e] = 2;
    wk->loop_vert[c->loop_verts++] = u;
    wk->tris[3 * tri + 0] = v;
    wk->tris[3 * tri + 1] = u;
    wk->tris[3 * tri + 2] = centroid;
    int32_t spoke_v = first_spoke;
    if (v != start) {
      spoke_v = (int32_t)c->edges;
      wk->edge_vert[2 * c->edges] = v;
      wk->edge_vert[2 * c->edges + 1] = centroid;
      c->edges++;
    }
    wk->tri_edge[3 * tri + 0] = spoke_u;        /* opposite v: u - C_h */
    wk->tri_edge[3 * tri + 1] = spoke_v;        /* opposite u: C_h - v */
    wk->tri_edge[3 * tri + 2] = wk->he_edge[e]; /* opposite C_h: the boundary edge */
    spoke_u = spoke_v;
    c->tris++;
    if (v == start) break;
    const size_t next = cage_next_half_edge(wk, u, v, &c->nonmanifold);
    if (next == (size_t)-1) break;
    e = next;
  }
  double sum[3] = {0.0, 0.0, 0.0};
  for (size_t i = wk->loop_ptr[c->loops]; i < c->loop_verts; i++)
    sat_v3_add(sum, sum, wk->pos + 3 * (size_t)wk->loop_vert[i]);
  const double inv = 1.0 / (double)(c->loop_verts - wk->loop_ptr[c->loops]);
  double *pc = wk->pos + 3 * (size_t)centroid;
  pc[0] = sum[0] * inv;
  pc[1] = sum[1] * inv;
  pc[2] = sum[2] * inv;
  wk->mu[centroid] = 0;
  c->loops++;
}

/* The closed cage of the window of n triangles (SPEC §3.2 step 1, §3.3) in the worker. */
static void cage_build(worker *wk, const job *jb, size_t n, size_t key_a, size_t key_b) {
  cage_counts c;
  memset(&c, 0, sizeof c);
  c.real = cage_real_vertices(wk, jb, n);
  c.edges = cage_window_edges(wk, jb, n);
  c.boundary = cage_boundary(wk, jb, n, c.real);
  c.tris = n;
  for (size_t e0 = 0; e0 < c.boundary; e0++)
    if (wk->he_state[e0] == 1) cage_close_loop(wk, e0, &c);
  wk->loop_ptr[c.loops] = c.loop_verts;

  wk->win_lo = HUGE_VAL;
  wk->win_hi = -HUGE_VAL;
  for (size_t j = 0; j < c.real; j++) {
    const double l = jb->in->cage_l[wk->src[j]];
    if (l < wk->win_lo) wk->win_lo = l;
    if (l > wk->win_hi) wk->win_hi = l;
  }
  wk->edge_count = c.edges;
  wk->real_count = c.real;
  wk->vert_count = c.real + c.loops;
  wk->tri_count = c.tris;
  wk->loop_count = c.loops;
  wk->nonmanifold = c.nonmanifold;
  wk->eps_d = EPS_DIST * sat_bbox_diagonal(wk->pos, wk->vert_count);
  wk->key_a = key_a;
  wk->key_b = key_b;
  wk->cage_valid = 1;
}

/* ------------------------------------------------------------------------------------------------
 * Rows (SPEC §3.2): paper rule with safeguard, keep-centroid, Shepard; lambda over real vertices
 * --------------------------------------------------------------------------------------------- */

/* Paper rule: C_h virtual. Returns 0 when the safeguard asks for keep-centroid. */
static int row_paper(worker *wk, const double x[3], double rho_min) {
  const size_t real = wk->real_count;
  for (size_t h = 0; h < wk->loop_count; h++) {
    /* the direction to C_h is undefined (SPEC §3.2 step 4) */
    if (sat_v3_dist(x, wk->pos + 3 * (real + h)) <= wk->eps_d) return 0;
  }
  double sum_all = 0.0;
  const sat_mvc_kind kind =
      sat_mvc_weights_edges(x, wk->pos, wk->vert_count, wk->mu, wk->tris, wk->tri_count, wk->tri_edge, wk->edge_vert,
                            wk->edge_count, wk->w, wk->scratch, wk->edge_scratch, &sum_all);
  if (kind == SAT_MVC_DEGENERATE) return 0;
  double sum_real = 0.0, sum_abs = 0.0;
  for (size_t j = 0; j < real; j++) {
    sum_real += wk->w[j];
    sum_abs += fabs(wk->w[j]);
  }
  if (!isfinite(sum_abs) || !isfinite(sum_all) || sum_real == 0.0) return 0;
  /* rho = sum_real / sum_all = 1 - lambda_C of the closed coordinates: it falls to 0 near a hole
   * and stays small or turns negative beyond its cap; a sum_all that cancels (against the real
   * weights' sum |w|, the only magnitudes this evaluation has) makes rho meaningless */
  if (!(fabs(sum_all) >= CANCEL_RATIO * sum_abs)) return 0;
  if (!(sum_real / sum_all >= rho_min)) return 0;
  const double inv = 1.0 / sum_real;
  for (size_t j = 0; j < real; j++) wk->lambda[j] = wk->w[j] * inv;
  return 1;
}

/* Keep-centroid: C_h real, moving with the mean of its loop, so lambda_C / |loop| folds into each
 * loop vertex and affine motions are reproduced exactly. Returns 0 when the sum cancels. */
static int row_keep_centroid(worker *wk, const double x[3]) {
  const size_t real = wk->real_count;
  const sat_mvc_kind kind =
      sat_mvc_weights_edges(x, wk->pos, wk->vert_count, NULL, wk->tris, wk->tri_count, wk->tri_edge, wk->edge_vert,
                            wk->edge_count, wk->w, wk->scratch, wk->edge_scratch, NULL);
  if (kind == SAT_MVC_DEGENERATE) return 0;
  double sum = 0.0, sum_abs = 0.0;
  for (size_t j = 0; j < wk->vert_count; j++) {
    sum += wk->w[j];
    sum_abs += fabs(wk->w[j]);
  }
  if (!isfinite(sum_abs) || sum == 0.0 || !(fabs(sum) >= CANCEL_RATIO * sum_abs)) return 0;
  const double inv = 1.0 / sum;
  for (size_t j = 0; j < real; j++) wk->lambda[j] = wk->w[j] * inv;
  for (size_t h = 0; h < wk->loop_count; h++) {
    const size_t b = wk->loop_ptr[h], e = wk->loop_ptr[h + 1];
    const double share = wk->w[real + h] * inv / (double)(e - b);
    for (size_t i = b; i < e; i++) wk->lambda[wk->loop_vert[i]] += share;
  }
  return 1;
}

/* Last resort: Shepard weights 1/d^2 over the window's vertices (positive, reproduce constants). */
static void row_shepard(worker *wk, const double x[3]) {
  const size_t real = wk->real_count;
  const double eps2 = wk->eps_d * wk->eps_d;
  double sum = 0.0;
  for (size_t j = 0; j < real; j++) {
    double e[3];
    sat_v3_sub(e, wk->pos + 3 * j, x);
    const double d2 = sat_v3_dot(e, e);
    if (d2 <= eps2) {
      memset(wk->lambda, 0, real * sizeof(double));
      wk->lambda[j] = 1.0;
      return;
    }
    wk->lambda[j] = 1.0 / d2;
    sum += wk->lambda[j];
  }
  const double inv = 1.0 / sum;
  for (size_t j = 0; j < real; j++) wk->lambda[j] *= inv;
}

static double lambda_abs_sum(const worker *wk) {
  double s = 0.0;
  for (size_t j = 0; j < wk->real_count; j++) s += fabs(wk->lambda[j]);
  return s;
}

/* Row of one query, flags into *r_info. */
static void row_compute(worker *wk, const sat_weights_input *in, const double x[3], uint8_t *r_info) {
  uint8_t flags = *r_info;
  enum { PAPER, KEEP, SHEPARD } kind;
  if (in->hole == SAT_HOLE_PAPER && row_paper(wk, x, in->rho_min)) {
    kind = PAPER;
  } else if (row_keep_centroid(wk, x)) {
    kind = KEEP;
    if (in->hole == SAT_HOLE_PAPER) flags |= SAT_ROW_KEEP_CENTROID;
  } else {
    kind = SHEPARD;
    row_shepard(wk, x);
    flags |= SAT_ROW_SHEPARD;
  }
  /* extrapolation guard (SPEC §3.2): a row with sum |lambda| > limit amplifies the part's motion */
  const double limit = in->extrapolation_limit;
  if (limit > 0.0 && kind != SHEPARD && !(lambda_abs_sum(wk) <= limit)) {
    if (kind == PAPER && row_keep_centroid(wk, x) && lambda_abs_sum(wk) <= limit) {
      flags |= SAT_ROW_KEEP_CENTROID;
    } else {
      row_shepard(wk, x);
      flags = (uint8_t)((flags & ~SAT_ROW_KEEP_CENTROID) | SAT_ROW_SHEPARD | SAT_ROW_REJECTED);
    }
  }
  *r_info = flags;
}

static int arena_reserve(worker *wk, size_t extra);

static int far_reserve(worker *wk, size_t extra) {
  if (wk->far_len + extra <= wk->far_cap) return 0;
  size_t cap = wk->far_cap;
  while (cap < wk->far_len + extra) cap *= 2;
  int32_t *node = sat_realloc(wk->far_node, cap * sizeof(int32_t));
  if (!node) return -1;
  wk->far_node = node;
  double *coef = sat_realloc(wk->far_coef, 4 * cap * sizeof(double));
  if (!coef) return -1;
  wk->far_coef = coef;
  wk->far_cap = cap;
  return 0;
}

/* Far-field compression of the row in wk->lambda (farfield.c) into the worker's arenas. */
static int emit_compressed(worker *wk, const job *jb, const double x[3]) {
  for (size_t j = 0; j < wk->real_count; j++) wk->lam_rank[wk->rank[j]] = wk->lambda[j];
  sat_ftree_compress_row(jb->tree, x, jb->theta, wk->lam_rank, wk->win_lo, wk->win_hi, wk->stack, &wk->frow);
  for (size_t j = 0; j < wk->real_count; j++) wk->lam_rank[wk->rank[j]] = 0.0;
  const sat_frow *fr = &wk->frow;
  if (arena_reserve(wk, fr->near_count) != 0 || far_reserve(wk, fr->far_count) != 0) return -1;
  memcpy(wk->out_col + wk->out_len, fr->near_col, fr->near_count * sizeof(int32_t));
  memcpy(wk->out_val + wk->out_len, fr->near_val, fr->near_count * sizeof(double));
  wk->out_len += fr->near_count;
  memcpy(wk->far_node + wk->far_len, fr->far_node, fr->far_count * sizeof(int32_t));
  memcpy(wk->far_coef + 4 * wk->far_len, fr->far_coef, 4 * fr->far_count * sizeof(double));
  wk->far_len += fr->far_count;
  return 0;
}

static int arena_reserve(worker *wk, size_t extra) {
  if (wk->out_len + extra <= wk->out_cap) return 0;
  size_t cap = wk->out_cap;
  while (cap < wk->out_len + extra) cap *= 2;
  int32_t *col = sat_realloc(wk->out_col, cap * sizeof(int32_t));
  if (!col) return -1;
  wk->out_col = col;
  double *val = sat_realloc(wk->out_val, cap * sizeof(double));
  if (!val) return -1;
  wk->out_val = val;
  wk->out_cap = cap;
  return 0;
}

/* ------------------------------------------------------------------------------------------------
 * The parallel loop over queries
 * --------------------------------------------------------------------------------------------- */

/* Window of a query (SPEC §3.3) and its cage, built unless the worker already holds it. */
static int window_select(worker *wk, const job *jb, double lc) {
  const sat_weights_input *in = jb->in;
  const size_t T = jb->T;
  double r = in->window;
  int whole = !(r > 0.0);
  int grown = 0;
  for (;;) {
    size_t a = 0, b = T;
    double hi = 1.0;
    if (!whole) {
      const double lo = lc - 0.5 * r > 0.0 ? lc - 0.5 * r : 0.0;
      hi = lc + 0.5 * r < 1.0 ? lc + 0.5 * r : 1.0;
      if (lo <= 0.0 && hi >= 1.0) {
        whole = 1;
      } else {
        a = lower_bound(jb->lmin, T, lo);
        b = upper_bound(jb->lmax_sorted, T, hi);
      }
    }
    if (wk->cage_valid && wk->key_a == a && wk->key_b == b) break;
    size_t n = 0;
    if (whole) {
      for (size_t t = 0; t < T; t++) wk->win[n++] = (int32_t)t;
    } else {
      for (size_t t = a; t < T && jb->lmin[t] <= hi; t++) {
        if (jb->lmax[t] <= hi) wk->win[n++] = (int32_t)t;
      }
    }
    if (whole || n >= MIN_WINDOW_TRIANGLES) {
      cage_build(wk, jb, n, a, b);
      break;
    }
    r *= WINDOW_GROWTH;
    grown = 1;
  }
  return grown;
}

static void run_range(void *user, size_t begin, size_t end, int thread) {
  job *jb = user;
  worker *wk = &jb->workers[thread];
  const sat_weights_input *in = jb->in;
  const size_t bins = in->window_bins;
  const double bin_width = (in->window > 0.0 && bins > 0) ? in->window / (double)bins : 0.0;
  for (size_t i = begin; i < end && !wk->failed; i++) {
    const size_t q = (size_t)jb->order[jb->chunk_begin + i];
    double lc = in->query_l[q];
    if (bin_width > 0.0) {
      /* OPTION "cage cache per l-bin": the window of the bin's centre serves the whole bin */
      const double nb = ceil(1.0 / bin_width);
      double bin = floor(lc / bin_width);
      if (bin < 0.0) bin = 0.0;
      if (bin > nb - 1.0) bin = nb - 1.0;
      lc = (bin + 0.5) * bin_width;
    }
    uint8_t info = window_select(wk, jb, lc) ? SAT_ROW_GROWN : SAT_ROW_NORMAL;
    if (wk->nonmanifold) info |= ROW_NONMANIFOLD;
    row_compute(wk, in, in->query_positions + 3 * q, &info);
    if (in->abs_sum_out) in->abs_sum_out[q] = lambda_abs_sum(wk);
    const size_t off = wk->out_len, far_off = wk->far_len;
    if (jb->tree) {
      if (emit_compressed(wk, jb, in->query_positions + 3 * q) != 0) {
        wk->failed = 1;
        return;
      }
      jb->far_off[q] = far_off;
      jb->far_len[q] = wk->far_len - far_off;
    } else {
      if (arena_reserve(wk, wk->real_count) != 0) {
        wk->failed = 1;
        return;
      }
      for (size_t j = 0; j < wk->real_count; j++) {
        if (wk->lambda[j] != 0.0) {
          wk->out_col[wk->out_len] = wk->src[j];
          wk->out_val[wk->out_len] = wk->lambda[j];
          wk->out_len++;
        }
      }
    }
    jb->row_off[q] = off;
    jb->row_len[q] = wk->out_len - off;
    jb->row_worker[q] = (uint8_t)thread;
    jb->row_info[q] = info;
  }
}

static void gather_range(void *user, size_t begin, size_t end, int thread) {
  (void)thread;
  const job *jb = user;
  sat_csr *W = jb->gather;
  for (size_t q = begin; q < end; q++) {
    const worker *wk = &jb->workers[jb->row_worker[q]];
    const size_t at = W->ptr[q], n = jb->row_len[q];
    memcpy(W->col + at, wk->out_col + jb->row_off[q], n * sizeof(int32_t));
    memcpy(W->val + at, wk->out_val + jb->row_off[q], n * sizeof(double));
    if (jb->tree) {
      const size_t fat = W->far_ptr[q], fn = jb->far_len[q];
      memcpy(W->far_node + fat, wk->far_node + jb->far_off[q], fn * sizeof(int32_t));
      memcpy(W->far_coef + 4 * fat, wk->far_coef + 4 * jb->far_off[q], 4 * fn * sizeof(double));
    }
  }
}

/* ------------------------------------------------------------------------------------------------ */

static sat_status validate(const sat_weights_input *in, const sat_csr *r_W, sat_error *err) {
  if (!in || !r_W) return sat_fail(err, SAT_ERROR_ARGUMENT, STAGE, -1, "weights: the input or the output matrix is NULL");
  if (in->hole != SAT_HOLE_PAPER && in->hole != SAT_HOLE_KEEP_CENTROID) {
    return sat_fail(err, SAT_ERROR_ARGUMENT, STAGE, -1, "weights: hole rule %d is not one of the known rules (0 or 1)",
                    (int)in->hole);
  }
  if (in->cage_count == 0 || in->cage_count > (size_t)INT32_MAX) {
    return sat_fail(err, SAT_ERROR_ARGUMENT, STAGE, -1,
                    "weights: the source vertex count %zu is outside 1 .. 2147483647", in->cage_count);
  }
  if (in->roi_triangle_count == 0) {
    return sat_fail(err, SAT_ERROR_GEOMETRY, STAGE, -1,
                    "weights: the source ROI has 0 triangles, so there is no cage for mean value coordinates");
  }
  if (!in->cage_positions || !in->roi_triangles || !in->cage_l) {
    return sat_fail(err, SAT_ERROR_ARGUMENT, STAGE, -1, "weights: the cage positions, triangles or arc lengths are NULL");
  }
  if (in->query_count > 0 && (!in->query_positions || !in->query_l)) {
    return sat_fail(err, SAT_ERROR_ARGUMENT, STAGE, -1, "weights: %zu queries but their positions or arc lengths are NULL",
                    in->query_count);
  }
  if (in->query_count > (size_t)INT32_MAX || in->roi_triangle_count > (size_t)INT32_MAX / 4) {
    return sat_fail(err, SAT_ERROR_ARGUMENT, STAGE, -1, "weights: %zu queries or %zu ROI triangles are too many",
                    in->query_count, in->roi_triangle_count);
  }
  if (isnan(in->window) || isnan(in->rho_min) || isnan(in->extrapolation_limit)) {
    return sat_fail(err, SAT_ERROR_ARGUMENT, STAGE, -1,
                    "weights: the window (%g), rho_min (%g) or extrapolation limit (%g) is not a number", in->window,
                    in->rho_min, in->extrapolation_limit);
  }
  if (in->window_bins > 4096) {
    return sat_fail(err, SAT_ERROR_ARGUMENT, STAGE, -1, "weights: %zu bins per window is more than 4096",
                    in->window_bins);
  }
  for (size_t t = 0; t < in->roi_triangle_count; t++) {
    const int32_t *tri = in->roi_triangles + 3 * t;
    for (int k = 0; k < 3; k++) {
      if (tri[k] < 0 || (size_t)tri[k] >= in->cage_count) {
        return sat_fail(err, SAT_ERROR_ARGUMENT, STAGE, (long)t,
                        "weights: source ROI triangle %zu refers to vertex %ld, outside 0 .. %zu", t, (long)tri[k],
                        in->cage_count - 1);
      }
      const double *p = in->cage_positions + 3 * (size_t)tri[k];
      if (!isfinite(p[0]) || !isfinite(p[1]) || !isfinite(p[2]) || !isfinite(in->cage_l[tri[k]])) {
        return sat_fail(err, SAT_ERROR_ARGUMENT, STAGE, (long)tri[k],
                        "weights: mapped source vertex %ld has a non-finite position or arc length", (long)tri[k]);
      }
    }
    if (tri[0] == tri[1] || tri[1] == tri[2] || tri[2] == tri[0]) {
      return sat_fail(err, SAT_ERROR_ARGUMENT, STAGE, (long)t, "weights: source ROI triangle %zu repeats vertex %ld", t,
                      (long)(tri[0] == tri[1] ? tri[0] : tri[2]));
    }
  }
  for (size_t q = 0; q < in->query_count; q++) {
    const double *x = in->query_positions + 3 * q;
    if (!isfinite(x[0]) || !isfinite(x[1]) || !isfinite(x[2]) || !isfinite(in->query_l[q])) {
      return sat_fail(err, SAT_ERROR_ARGUMENT, STAGE, (long)q,
                      "weights: target ROI vertex %zu has a non-finite position or arc length", q);
    }
  }
  return SAT_OK;
}

/* Everything one sat_weights_build call allocates, so that its steps can be separate functions and
 * one build_free releases whatever a failed step left. */
typedef struct build {
  const sat_weights_input *in;
  size_t T, Q, R;             /* ROI triangles, queries, ROI vertices */
  tri_key *keys;
  query_key *qkeys;
  double *lmin, *lmax, *lmax_sorted;
  int32_t *tv, *order, *rank_of, *roi_vertex;
  edge_key *edges;
  int32_t *he_sorted, *rev_lo, *rev_hi, *edge_of_he;
  size_t edge_total;
  double *roi_pos;
  size_t *row_off, *row_len;
  uint8_t *row_worker, *row_info;
  sat_ftree *tree;            /* owned until the matrix takes it */
  double *roi_l, *fit;
  size_t *far_off, *far_len;
  worker *workers;
  int worker_count, threads;
  job jb;
  sat_csr W;
} build;

static void build_free(build *b) {
  sat_csr_free(&b->W);
  for (int t = 0; t < b->worker_count; t++) worker_free(&b->workers[t]);
  sat_free(b->workers);
  sat_free(b->keys);
  sat_free(b->qkeys);
  sat_free(b->lmin);
  sat_free(b->lmax);
  sat_free(b->lmax_sorted);
  sat_free(b->tv);
  sat_free(b->edges);
  sat_free(b->he_sorted);
  sat_free(b->rev_lo);
  sat_free(b->rev_hi);
  sat_free(b->edge_of_he);
  sat_free(b->rank_of);
  sat_free(b->roi_vertex);
  sat_free(b->roi_pos);
  sat_free(b->order);
  sat_free(b->row_off);
  sat_free(b->row_len);
  sat_free(b->row_worker);
  sat_free(b->row_info);
  sat_free(b->far_off);
  sat_free(b->far_len);
  sat_free(b->roi_l);
  sat_free(b->fit);
  if (b->tree) {
    sat_ftree_free(b->tree);
    sat_free(b->tree);
  }
}

/* The per-triangle and per-query arrays. 0, or -1 when out of memory. */
static int build_alloc(build *b) {
  const size_t T = b->T, Q1 = b->Q ? b->Q : 1;
  b->keys = sat_malloc(T * sizeof(tri_key));
  b->lmin = sat_malloc(T * sizeof(double));
  b->lmax = sat_malloc(T * sizeof(double));
  b->lmax_sorted = sat_malloc(T * sizeof(double));
  b->tv = sat_malloc(3 * T * sizeof(int32_t));
  b->qkeys = sat_malloc(Q1 * sizeof(query_key));
  b->order = sat_malloc(Q1 * sizeof(int32_t));
  b->row_off = sat_malloc(Q1 * sizeof(size_t));
  b->row_len = sat_malloc(Q1 * sizeof(size_t));
  b->row_worker = sat_malloc(Q1);
  b->row_info = sat_malloc(Q1);
  b->rank_of = sat_malloc(b->in->cage_count * sizeof(int32_t));
  return (b->keys && b->lmin && b->lmax && b->lmax_sorted && b->tv && b->qkeys && b->order && b->row_off &&
          b->row_len && b->row_worker && b->row_info && b->rank_of)
             ? 0
             : -1;
}

/* The ROI's vertices, ranked by source index: cages are built over ranks (compact, ascending). */
static int build_ranks(build *b) {
  const sat_weights_input *in = b->in;
  for (size_t v = 0; v < in->cage_count; v++) b->rank_of[v] = -1;
  for (size_t i = 0; i < 3 * b->T; i++) b->rank_of[in->roi_triangles[i]] = 0;
  size_t R = 0;
  for (size_t v = 0; v < in->cage_count; v++) {
    if (b->rank_of[v] == 0) b->rank_of[v] = (int32_t)++R;
  }
  b->R = R;
  b->roi_vertex = sat_malloc(R * sizeof(int32_t));
  b->roi_pos = sat_malloc(3 * R * sizeof(double));
  if (!b->roi_vertex || !b->roi_pos) return -1;
  for (size_t v = 0; v < in->cage_count; v++) {
    if (b->rank_of[v] > 0) {
      const size_t r = (size_t)--b->rank_of[v];
      b->roi_vertex[r] = (int32_t)v;
      memcpy(b->roi_pos + 3 * r, in->cage_positions + 3 * v, 3 * sizeof(double));
    }
  }
  return 0;
}

/* Triangles sorted by l_min (ties by index): a window is a range scan. */
static void build_sorted_triangles(build *b) {
  const sat_weights_input *in = b->in;
  const size_t T = b->T;
  for (size_t t = 0; t < T; t++) {
    const int32_t *tri = in->roi_triangles + 3 * t;
    double lo = in->cage_l[tri[0]], hi = lo;
    for (int k = 1; k < 3; k++) {
      const double l = in->cage_l[tri[k]];
      if (l < lo) lo = l;
      if (l > hi) hi = l;
    }
    b->keys[t].lmin = lo;
    b->keys[t].lmax = hi;
    b->keys[t].index = (int32_t)t;
  }
  qsort(b->keys, T, sizeof(tri_key), tri_key_compare);
  for (size_t t = 0; t < T; t++) {
    b->lmin[t] = b->keys[t].lmin;
    b->lmax[t] = b->keys[t].lmax;
    b->lmax_sorted[t] = b->keys[t].lmax;
    for (int k = 0; k < 3; k++)
      b->tv[3 * t + (size_t)k] = b->rank_of[in->roi_triangles[3 * (size_t)b->keys[t].index + (size_t)k]];
  }
  qsort(b->lmax_sorted, T, sizeof(double), double_compare);
}

/* Reverse half-edges over the whole ROI, once (several at a non-manifold edge); then the undirected
 * edge ids of the half-edges (u, v) and (v, u), through which the cages number their edges. */
static int build_half_edges(build *b) {
  const size_t H = 3 * b->T;
  const int32_t *tv = b->tv;
  b->edges = sat_malloc(H * sizeof(edge_key));
  b->he_sorted = sat_malloc(H * sizeof(int32_t));
  b->rev_lo = sat_malloc(H * sizeof(int32_t));
  b->rev_hi = sat_malloc(H * sizeof(int32_t));
  if (!b->edges || !b->he_sorted || !b->rev_lo || !b->rev_hi) return -1;
  edge_key *edges = b->edges;
  for (size_t h = 0; h < H; h++) {
    const uint64_t u = (uint32_t)tv[h], v = (uint32_t)tv[3 * (h / 3) + (h + 1) % 3];
    edges[h].key = u << 32 | v;
    edges[h].half_edge = (int32_t)h;
  }
  qsort(edges, H, sizeof(edge_key), edge_key_compare);
  for (size_t i = 0; i < H; i++) b->he_sorted[i] = edges[i].half_edge;
  for (size_t h = 0; h < H; h++) {
    const uint64_t u = (uint32_t)tv[h], v = (uint32_t)tv[3 * (h / 3) + (h + 1) % 3];
    const size_t lo = edge_lower_bound(edges, H, v << 32 | u);
    size_t hi = lo;
    while (hi < H && edges[hi].key == (v << 32 | u)) hi++;
    b->rev_lo[h] = (int32_t)lo;
    b->rev_hi[h] = (int32_t)hi;
  }

  b->edge_of_he = sat_malloc(H * sizeof(int32_t));
  if (!b->edge_of_he) return -1;
  for (size_t h = 0; h < H; h++) {
    const uint64_t u = (uint32_t)tv[h], v = (uint32_t)tv[3 * (h / 3) + (h + 1) % 3];
    edges[h].key = u < v ? (u << 32 | v) : (v << 32 | u);
    edges[h].half_edge = (int32_t)h;
  }
  qsort(edges, H, sizeof(edge_key), edge_key_compare);
  size_t edge_total = 0;
  for (size_t i = 0; i < H; i++) {
    if (i > 0 && edges[i].key != edges[i - 1].key) edge_total++;
    b->edge_of_he[edges[i].half_edge] = (int32_t)edge_total;
  }
  if (b->T > 0) edge_total++;
  b->edge_total = edge_total;
  return 0;
}

/* Queries in order of l, so that neighbouring queries share their window's cage. */
static void build_query_order(build *b) {
  for (size_t q = 0; q < b->Q; q++) {
    b->qkeys[q].l = b->in->query_l[q];
    b->qkeys[q].index = (int32_t)q;
  }
  qsort(b->qkeys, b->Q, sizeof(query_key), query_key_compare);
  for (size_t q = 0; q < b->Q; q++) b->order[q] = b->qkeys[q].index;
}

/* What the workers read, from the arrays above. */
static void build_job(build *b) {
  job *jb = &b->jb;
  memset(jb, 0, sizeof *jb);
  jb->in = b->in;
  jb->T = b->T;
  jb->lmin = b->lmin;
  jb->lmax = b->lmax;
  jb->lmax_sorted = b->lmax_sorted;
  jb->tv = b->tv;
  jb->he_sorted = b->he_sorted;
  jb->rev_lo = b->rev_lo;
  jb->rev_hi = b->rev_hi;
  jb->edge_of_he = b->edge_of_he;
  jb->edge_total = b->edge_total;
  jb->roi_vertex = b->roi_vertex;
  jb->roi_pos = b->roi_pos;
  jb->roi_count = b->R;
  jb->order = b->order;
  jb->row_off = b->row_off;
  jb->row_len = b->row_len;
  jb->row_worker = b->row_worker;
  jb->row_info = b->row_info;
  jb->real_cap = b->R;
  jb->vert_cap = jb->real_cap + 3 * b->T;
  jb->tri_cap = 4 * b->T;
}

/* Far-field compression: one cluster tree over the ROI, owned by the matrix in the end. */
static sat_status build_far_tree(build *b, sat_error *err) {
  const sat_weights_input *in = b->in;
  const size_t R = b->R, Q1 = b->Q ? b->Q : 1;
  if (!(in->far_theta > 0.0 && R > 0)) return SAT_OK;
  b->tree = sat_calloc(1, sizeof *b->tree);
  b->roi_l = sat_malloc(R * sizeof(double));
  b->far_off = sat_malloc(Q1 * sizeof(size_t));
  b->far_len = sat_malloc(Q1 * sizeof(size_t));
  if (!b->tree || !b->roi_l || !b->far_off || !b->far_len) return sat_fail_oom(err, STAGE);
  b->fit = sat_malloc(3 * R * sizeof(double));
  if (!b->fit) return sat_fail_oom(err, STAGE);
  const double *fp = in->fit_positions ? in->fit_positions : in->cage_positions;
  for (size_t r = 0; r < R; r++) {
    b->roi_l[r] = in->cage_l[b->roi_vertex[r]];
    memcpy(b->fit + 3 * r, fp + 3 * (size_t)b->roi_vertex[r], 3 * sizeof(double));
  }
  sat_status st = sat_ftree_build(b->tree, b->roi_pos, b->fit, b->roi_vertex, b->roi_l, R, err);
  if (st != SAT_OK) return st;
  b->jb.tree = b->tree;
  b->jb.theta = in->far_theta;
  b->jb.far_off = b->far_off;
  b->jb.far_len = b->far_len;
  return SAT_OK;
}

/* The rows, in chunks between progress reports (all reports from the calling thread). */
static sat_status build_rows(build *b, sat_error *err) {
  const sat_weights_input *in = b->in;
  const size_t Q = b->Q;
  int threads = sat_thread_count(in->threads);
  if ((size_t)threads > Q) threads = Q > 0 ? (int)Q : 1;
  b->threads = threads;
  b->workers = sat_calloc((size_t)threads, sizeof(worker));
  if (!b->workers) return sat_fail_oom(err, STAGE);
  for (; b->worker_count < threads; b->worker_count++) {
    if (worker_init(&b->workers[b->worker_count], &b->jb) != 0) return sat_fail_oom(err, STAGE);
  }
  b->jb.workers = b->workers;
  const size_t chunk = CHUNK_PER_THREAD * (size_t)threads;
  for (size_t begin = 0; begin < Q; begin += chunk) {
    const size_t count = Q - begin < chunk ? Q - begin : chunk;
    b->jb.chunk_begin = begin;
    sat_parallel_for(count, threads, run_range, &b->jb);
    for (int t = 0; t < threads; t++) {
      if (b->workers[t].failed) return sat_fail_oom(err, STAGE);
    }
    if (in->progress && in->progress(in->progress_user, STAGE, (double)(begin + count) / (double)Q))
      return sat_fail(err, SAT_ERROR_CANCELLED, STAGE, (long)(begin + count),
                      "weights: cancelled after %zu of %zu target ROI vertices", begin + count, Q);
  }
  return SAT_OK;
}

/* The rows gathered into the matrix in query order; the copy runs on all threads because
 * first-touching tens of megabytes of fresh pages costs as much as a good part of the coordinates
 * themselves. The matrix takes the cluster tree. */
static int build_gather(build *b) {
  const size_t Q = b->Q;
  sat_csr *W = &b->W;
  W->rows = Q;
  W->cols = b->in->cage_count;
  W->ptr = sat_malloc((Q + 1) * sizeof(size_t));
  if (!W->ptr) return -1;
  W->ptr[0] = 0;
  for (size_t q = 0; q < Q; q++) W->ptr[q + 1] = W->ptr[q] + b->row_len[q];
  const size_t nnz = W->ptr[Q];
  W->col = sat_malloc((nnz ? nnz : 1) * sizeof(int32_t));
  W->val = sat_malloc((nnz ? nnz : 1) * sizeof(double));
  if (!W->col || !W->val) return -1;
  if (b->tree) {
    W->far_ptr = sat_malloc((Q + 1) * sizeof(size_t));
    if (!W->far_ptr) return -1;
    W->far_ptr[0] = 0;
    for (size_t q = 0; q < Q; q++) W->far_ptr[q + 1] = W->far_ptr[q] + b->far_len[q];
    const size_t nf = W->far_ptr[Q];
    W->far_node = sat_malloc((nf ? nf : 1) * sizeof(int32_t));
    W->far_coef = sat_malloc(4 * (nf ? nf : 1) * sizeof(double));
    if (!W->far_node || !W->far_coef) return -1;
  }
  b->jb.gather = W;
  sat_parallel_for(Q, b->threads, gather_range, &b->jb);
  W->tree = b->tree;
  b->tree = NULL;
  return 0;
}

/* Counts the rows by kind and strips the internal non-manifold bit from their flags. */
static sat_weights_stats build_stats(build *b) {
  sat_weights_stats stats;
  memset(&stats, 0, sizeof stats);
  for (size_t q = 0; q < b->Q; q++) {
    const uint8_t f = b->row_info[q];
    if (f & SAT_ROW_KEEP_CENTROID) stats.keep_centroid_rows++;
    if (f & SAT_ROW_SHEPARD) stats.shepard_rows++;
    if (f & SAT_ROW_REJECTED) stats.rejected_rows++;
    if (f & SAT_ROW_GROWN) stats.grown_windows++;
    if (f & ROW_NONMANIFOLD) stats.nonmanifold_rows++;
    b->row_info[q] = (uint8_t)(f & ~ROW_NONMANIFOLD);
  }
  return stats;
}

sat_status sat_weights_build(const sat_weights_input *in, sat_csr *r_W, uint8_t *r_flags,
                             sat_weights_stats *r_stats, sat_error *err) {
  sat_status st = validate(in, r_W, err);
  if (st != SAT_OK) {
    if (r_W) memset(r_W, 0, sizeof *r_W);
    return st;
  }
  build b;
  memset(&b, 0, sizeof b);
  b.in = in;
  b.T = in->roi_triangle_count;
  b.Q = in->query_count;
  if (build_alloc(&b) != 0 || build_ranks(&b) != 0) goto oom;
  build_sorted_triangles(&b);
  if (build_half_edges(&b) != 0) goto oom;
  build_query_order(&b);
  build_job(&b);
  if ((st = build_far_tree(&b, err)) != SAT_OK) goto cleanup;
  if ((st = build_rows(&b, err)) != SAT_OK) goto cleanup;
  if (build_gather(&b) != 0) goto oom;
  sat_weights_stats stats = build_stats(&b);
  if (r_flags && b.Q) memcpy(r_flags, b.row_info, b.Q);
  if (r_stats) *r_stats = stats;
  *r_W = b.W;
  memset(&b.W, 0, sizeof b.W);
  st = SAT_OK;
  goto cleanup;

oom:
  st = sat_fail_oom(err, STAGE);
cleanup:
  if (st != SAT_OK) memset(r_W, 0, sizeof *r_W);
  build_free(&b);
  return st;
}

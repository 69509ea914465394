/*
 * farfield.c — far-field compression of the weight rows (a treecode over the source ROI).
 *
 * Not in the paper. A row of the windowed MVC matrix has a weight for every vertex of its window
 * (about 1,200 per target vertex on horse -> camel), and the weights of distant vertices decay only
 * like the solid angle they subtend, so no threshold can drop them without a visible error. What
 * does go to zero with distance is how much a distant group of vertices can tell apart: if a group
 * moves by an affine map, its whole contribution to the row is that map applied to one 4-vector.
 *
 * So the source ROI is cut into a binary tree of clusters (median splits along the longest axis,
 * LEAF_SIZE vertices at the leaves). For a row at x, a cluster n with centroid c_n and radius R_n
 * is far when R_n <= theta |x - c_n|; far clusters are taken whole, near leaves vertex by vertex:
 *
 *   sum_{j in n} lambda_j dP_j  ~=  sum_{j in n} lambda_j (B_n q_j + a_n)  =  B_n m_n + a_n s_n,
 *
 * where q_j = (P_j - c_n) / R_n, (B_n, a_n) is the least-squares affine fit of this frame's dP over
 * the cluster, s_n = sum lambda_j and m_n = sum lambda_j q_j. Writing the fit out
 * (a_n = S0 / N, B_n = M1 C^-1 with S0 = sum dP_j, M1 = sum dP_j q_j^T, C = sum q_j q_j^T; q is
 * centred, so the constant and linear parts decouple), a far entry stores the four numbers
 * (C^-1 m_n, s_n / N) at bind time, and a frame computes the 12 moments (M1, S0) of every cluster
 * bottom-up in O(ROI) and then costs 12 multiply-adds per far entry.
 *
 * What is exact: a source region that moves affinely (rigid, similarity, any linear map plus a
 * translation) gives the uncompressed result to rounding. C is inverted as a pseudo-inverse that
 * drops the directions a cluster does not span (eigenvalues below 1e-8 of the largest: a flat or a
 * collinear cluster), where m_n has no component either. Constant motions are exact to rounding. A vertex that sits on a source vertex (self
 * transfer) has one weight, on a near leaf, and no far entry. Otherwise the error is the cluster's
 * deviation from its affine fit, weighted by lambda: second order in R_n / (size of the motion's
 * features), and it falls with theta (test_weights.c test_far_field measures it; docs/benchmarks.md on real data).
 */
#include "sat_internal.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#define LEAF_SIZE 8
#define FAR_MIN_MEMBERS 6  /* a smaller cluster costs less vertex by vertex than as a far entry */
#define PINV_RATIO 1e-8  /* eigenvalues of C below this fraction of the largest are taken as 0 */

void sat_ftree_free(sat_ftree *tree) {
  if (!tree) return;
  sat_free(tree->member);
  sat_free(tree->member_src);
  sat_free(tree->member_q);
  sat_free(tree->node_range);
  sat_free(tree->node_child);
  sat_free(tree->node_center);
  sat_free(tree->node_fit_center);
  sat_free(tree->node_radius);
  sat_free(tree->node_inv_radius);
  sat_free(tree->node_lrange);
  sat_free(tree->node_cinv);
  sat_free(tree->raw);
  sat_free(tree->moment);
  memset(tree, 0, sizeof *tree);
}

typedef struct split_key {
  double key;
  int32_t member;
} split_key;

static int split_key_compare(const void *pa, const void *pb) {
  const split_key *a = pa, *b = pb;
  if (a->key < b->key) return -1;
  if (a->key > b->key) return 1;
  return (a->member > b->member) - (a->member < b->member);
}

/* sorts member[b..e) by coordinate axis (ties by rank, so the tree is deterministic) */
static void sort_range(int32_t *m, size_t b, size_t e, const double *pos, int axis, split_key *keys) {
  for (size_t i = b; i < e; i++) {
    keys[i - b].key = pos[3 * (size_t)m[i] + (size_t)axis];
    keys[i - b].member = m[i];
  }
  qsort(keys, e - b, sizeof *keys, split_key_compare);
  for (size_t i = b; i < e; i++) m[i] = keys[i - b].member;
}

/* Pseudo-inverse of the symmetric 3x3 C as eigenvectors (rows of r_vec) and inverse eigenvalues,
 * directions with an eigenvalue below PINV_RATIO of the largest dropped (inverse 0). Kept as the
 * decomposition because an explicit inverse of a nearly flat cluster's C, applied to m, would lose
 * every digit to cancellation (its entries are ~1 / eigenvalue, the result is not). */
static void pseudo_inverse(const double C[9], double r_vec[9], double r_inv[3]) {
  double values[3];
  sat_m3_sym_eigen(C, values, r_vec);
  for (int k = 0; k < 3; k++) r_inv[k] = (values[0] > 0.0 && values[k] > PINV_RATIO * values[0]) ? 1.0 / values[k] : 0.0;
}

/* node statistics over member[b..e): centroid and radius where the rows are (pos, for the far
 * test), l-range, and centroid, scale and (C + ridge)^-1 where the motion is fitted (fit) */
static void centroid_radius(const sat_ftree *t, size_t b, size_t e, const double *p, double c[3], double *r_radius) {
  c[0] = c[1] = c[2] = 0.0;
  for (size_t i = b; i < e; i++) sat_v3_add(c, c, p + 3 * (size_t)t->member[i]);
  const double inv_n = 1.0 / (double)(e - b);
  for (int k = 0; k < 3; k++) c[k] *= inv_n;
  double radius = 0.0;
  for (size_t i = b; i < e; i++) {
    const double d = sat_v3_dist(p + 3 * (size_t)t->member[i], c);
    if (d > radius) radius = d;
  }
  *r_radius = radius;
}

static void node_stats(sat_ftree *t, size_t node, const double *pos, const double *fit, const double *l) {
  const size_t b = (size_t)t->node_range[2 * node], e = (size_t)t->node_range[2 * node + 1];
  double lo = HUGE_VAL, hi = -HUGE_VAL;
  for (size_t i = b; i < e; i++) {
    const size_t r = (size_t)t->member[i];
    if (l[r] < lo) lo = l[r];
    if (l[r] > hi) hi = l[r];
  }
  double c[3], radius, fc[3], fradius;
  centroid_radius(t, b, e, pos, c, &radius);
  centroid_radius(t, b, e, fit, fc, &fradius);
  const double inv_r = fradius > 0.0 ? 1.0 / fradius : 0.0;
  double C[9] = {0};
  for (size_t i = b; i < e; i++) {
    double q[3];
    sat_v3_sub(q, fit + 3 * (size_t)t->member[i], fc);
    for (int k = 0; k < 3; k++) q[k] *= inv_r;
    for (int a = 0; a < 3; a++)
      for (int k = 0; k < 3; k++) C[3 * a + k] += q[a] * q[k];
  }
  memcpy(t->node_center + 3 * node, c, sizeof c);
  t->node_radius[node] = radius;
  memcpy(t->node_fit_center + 3 * node, fc, sizeof fc);
  t->node_inv_radius[node] = inv_r;
  t->node_lrange[2 * node] = lo;
  t->node_lrange[2 * node + 1] = hi;
  pseudo_inverse(C, t->node_cinv + 12 * node, t->node_cinv + 12 * node + 9);
}

sat_status sat_ftree_build(sat_ftree *t, const double *pos, const double *fit, const int32_t *src, const double *l,
                           size_t n, sat_error *err) {
  memset(t, 0, sizeof *t);
  if (n == 0) return SAT_OK;
  /* median splits stop at LEAF_SIZE, so a leaf holds at least LEAF_SIZE / 2 members and there are
   * fewer than 2 n / (LEAF_SIZE / 2) nodes; cap is a safe bound that is also checked */
  const size_t cap = 4 * (n / (LEAF_SIZE / 2) + 1);
  t->member = sat_malloc(n * sizeof(int32_t));
  t->member_src = sat_malloc(n * sizeof(int32_t));
  t->member_q = sat_malloc(3 * n * sizeof(double));
  t->node_range = sat_malloc(2 * cap * sizeof(int32_t));
  t->node_child = sat_malloc(2 * cap * sizeof(int32_t));
  t->node_center = sat_malloc(3 * cap * sizeof(double));
  t->node_fit_center = sat_malloc(3 * cap * sizeof(double));
  t->node_radius = sat_malloc(cap * sizeof(double));
  t->node_inv_radius = sat_malloc(cap * sizeof(double));
  t->node_lrange = sat_malloc(2 * cap * sizeof(double));
  t->node_cinv = sat_malloc(12 * cap * sizeof(double));
  t->raw = sat_malloc(12 * cap * sizeof(double));
  t->moment = sat_malloc(12 * cap * sizeof(double));
  size_t *stack = sat_malloc(cap * sizeof(size_t));
  split_key *keys = sat_malloc(n * sizeof(split_key));
  if (!keys || !t->member || !t->member_src || !t->member_q || !t->node_range || !t->node_child || !t->node_center || !t->node_fit_center ||
      !t->node_radius || !t->node_inv_radius || !t->node_lrange || !t->node_cinv || !t->raw || !t->moment ||
      !stack) {
    sat_free(keys);
    sat_free(stack);
    sat_ftree_free(t);
    return sat_fail_oom(err, "weights");
  }
  for (size_t i = 0; i < n; i++) t->member[i] = (int32_t)i;
  /* children are numbered when their parent is split, after every node numbered so far, so a
   * child's index is always larger than its parent's: a reverse sweep visits children first */
  size_t nodes = 1, top = 0;
  t->node_range[0] = 0;
  t->node_range[1] = (int32_t)n;
  stack[top++] = 0;
  while (top > 0) {
    const size_t node = stack[--top];
    node_stats(t, node, pos, fit, l);
    const size_t b = (size_t)t->node_range[2 * node], e = (size_t)t->node_range[2 * node + 1];
    t->node_child[2 * node] = t->node_child[2 * node + 1] = -1;
    if (e - b <= LEAF_SIZE || nodes + 2 > cap) continue;
    double lo[3] = {HUGE_VAL, HUGE_VAL, HUGE_VAL}, hi[3] = {-HUGE_VAL, -HUGE_VAL, -HUGE_VAL};
    for (size_t i = b; i < e; i++) {
      const double *p = pos + 3 * (size_t)t->member[i];
      for (int k = 0; k < 3; k++) {
        if (p[k] < lo[k]) lo[k] = p[k];
        if (p[k] > hi[k]) hi[k] = p[k];
      }
    }
    int axis = 0;
    for (int k = 1; k < 3; k++)
      if (hi[k] - lo[k] > hi[axis] - lo[axis]) axis = k;
    if (!(hi[axis] > lo[axis])) continue; /* all members at one point: keep it a leaf */
    const size_t mid = b + (e - b) / 2;
    sort_range(t->member, b, e, pos, axis, keys);
    const size_t left = nodes, right = nodes + 1;
    nodes += 2;
    t->node_child[2 * node] = (int32_t)left;
    t->node_child[2 * node + 1] = (int32_t)right;
    t->node_range[2 * left] = (int32_t)b;
    t->node_range[2 * left + 1] = (int32_t)mid;
    t->node_range[2 * right] = (int32_t)mid;
    t->node_range[2 * right + 1] = (int32_t)e;
    stack[top++] = right;
    stack[top++] = left;
  }
  sat_free(stack);
  sat_free(keys);
  t->node_count = nodes;
  t->member_count = n;
  double o[3] = {0.0, 0.0, 0.0};
  for (size_t i = 0; i < n; i++) sat_v3_add(o, o, fit + 3 * i);
  for (int k = 0; k < 3; k++) t->origin[k] = o[k] / (double)n;
  for (size_t i = 0; i < n; i++) {
    const size_t r = (size_t)t->member[i];
    t->member_src[i] = src[r];
    sat_v3_sub(t->member_q + 3 * i, fit + 3 * r, t->origin);
  }
  return SAT_OK;
}

size_t sat_ftree_stack_size(const sat_ftree *t) { return t->node_count ? t->node_count : 1; }

void sat_ftree_compress_row(const sat_ftree *t, const double x[3], double theta, const double *lam, double lo,
                            double hi, int32_t *stack, sat_frow *out) {
  out->near_count = 0;
  out->far_count = 0;
  if (t->node_count == 0) return;
  const double theta2 = theta * theta;
  size_t top = 0;
  stack[top++] = 0;
  while (top > 0) {
    const size_t node = (size_t)stack[--top];
    const double *lr = t->node_lrange + 2 * node;
    if (lr[1] < lo || lr[0] > hi) continue; /* no member in the row's window */
    const size_t b = (size_t)t->node_range[2 * node], e = (size_t)t->node_range[2 * node + 1];
    const double *c = t->node_center + 3 * node;
    const double R = t->node_radius[node];
    const double d2 = (x[0] - c[0]) * (x[0] - c[0]) + (x[1] - c[1]) * (x[1] - c[1]) + (x[2] - c[2]) * (x[2] - c[2]);
    const int32_t left = t->node_child[2 * node];
    if (e - b >= FAR_MIN_MEMBERS && R * R <= theta2 * d2) {
      /* far: s = sum lambda, m = sum lambda q with q = (P - c) / R */
      double s = 0.0, m[3] = {0.0, 0.0, 0.0};
      int any = 0;
      const double *fc = t->node_fit_center + 3 * node;
      const double cr[3] = {fc[0] - t->origin[0], fc[1] - t->origin[1], fc[2] - t->origin[2]};
      const double inv_r = t->node_inv_radius[node];
      for (size_t i = b; i < e; i++) {
        const double w = lam[t->member[i]];
        if (w == 0.0) continue;
        any = 1;
        s += w;
        const double *q = t->member_q + 3 * i; /* relative to the tree origin, like cr */
        m[0] += w * (q[0] - cr[0]);
        m[1] += w * (q[1] - cr[1]);
        m[2] += w * (q[2] - cr[2]);
      }
      if (!any) continue;
      for (int k = 0; k < 3; k++) m[k] *= inv_r;
      /* (f0, f1, f2) = C^+ m through the eigenvectors v_k: sum_k (v_k . m) / e_k v_k */
      const double *vec = t->node_cinv + 12 * node, *inv = vec + 9;
      double *f = out->far_coef + 4 * out->far_count;
      f[0] = f[1] = f[2] = 0.0;
      for (int k = 0; k < 3; k++) {
        const double *v = vec + 3 * k;
        const double a = inv[k] * (v[0] * m[0] + v[1] * m[1] + v[2] * m[2]);
        f[0] += a * v[0];
        f[1] += a * v[1];
        f[2] += a * v[2];
      }
      f[3] = s / (double)(e - b);
      out->far_node[out->far_count++] = (int32_t)node;
      continue;
    }
    if (left < 0) {
      for (size_t i = b; i < e; i++) {
        const double w = lam[t->member[i]];
        if (w == 0.0) continue;
        out->near_col[out->near_count] = t->member_src[i];
        out->near_val[out->near_count] = w;
        out->near_count++;
      }
      continue;
    }
    stack[top++] = t->node_child[2 * node + 1];
    stack[top++] = left;
  }
}

void sat_ftree_moments(const sat_ftree *t, const double *dP) {
  /* one reverse sweep (children before parents) sums the raw moments S1 = sum dP (P - origin)^T
   * and S0 = sum dP bottom-up, and converts each node's to M1 = sum dP q^T = (S1 - S0 (c -
   * origin)^T) / R, kept with S0 in moment[12 node ..]: M1 row-major (3 x 3), then S0 */
  for (size_t node = t->node_count; node-- > 0;) {
    double *raw = t->raw + 12 * node;
    const int32_t left = t->node_child[2 * node];
    if (left < 0) {
      memset(raw, 0, 12 * sizeof(double));
      const size_t b = (size_t)t->node_range[2 * node], e = (size_t)t->node_range[2 * node + 1];
      for (size_t i = b; i < e; i++) {
        const double *d = dP + 3 * (size_t)t->member_src[i];
        const double *q = t->member_q + 3 * i;
        for (int a = 0; a < 3; a++) {
          raw[3 * a + 0] += d[a] * q[0];
          raw[3 * a + 1] += d[a] * q[1];
          raw[3 * a + 2] += d[a] * q[2];
          raw[9 + a] += d[a];
        }
      }
    } else {
      const double *l = t->raw + 12 * (size_t)left, *r = t->raw + 12 * (size_t)t->node_child[2 * node + 1];
      for (int k = 0; k < 12; k++) raw[k] = l[k] + r[k];
    }
    double *m = t->moment + 12 * node;
    const double *c = t->node_fit_center + 3 * node;
    const double cr[3] = {c[0] - t->origin[0], c[1] - t->origin[1], c[2] - t->origin[2]};
    const double inv_r = t->node_inv_radius[node];
    for (int a = 0; a < 3; a++) {
      for (int k = 0; k < 3; k++) m[3 * a + k] = (raw[3 * a + k] - raw[9 + a] * cr[k]) * inv_r;
      m[9 + a] = raw[9 + a];
    }
  }
}

/* d += sum over the row's far entries of M1 f[0..2] + S0 f[3] */
void sat_ftree_apply(const sat_ftree *t, const int32_t *node, const double *coef, size_t count, double d[3]) {
  for (size_t e = 0; e < count; e++) {
    const double *m = t->moment + 12 * (size_t)node[e];
    const double *f = coef + 4 * e;
    d[0] += m[0] * f[0] + m[1] * f[1] + m[2] * f[2] + m[9] * f[3];
    d[1] += m[3] * f[0] + m[4] * f[1] + m[5] * f[2] + m[10] * f[3];
    d[2] += m[6] * f[0] + m[7] * f[1] + m[8] * f[2] + m[11] * f[3];
  }
}

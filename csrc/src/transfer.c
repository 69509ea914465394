/*
 * transfer.c — the bind and per-frame orchestration behind sat_transfer_* (SPEC §1).
 *
 * Bind (once, from rest poses): A1 sketches, A2 ROIs, A3 mapping, A4 per-vertex l/W/s, A5 windowed
 * MVC weights in CSR, A6 alignment order and boundaries, A7 smoothing matrix factored once.
 * Per key frame: B1 source displacements, B2 dV = W R dP with (5.1) and (5.2), B3 alignment,
 * B4 weighted average, B5 smoothing by back-substitution. In-betweens: corrected eq. (12), then
 * B2's (5.2), B3, B4 and B5 with the same factorization (SPEC §6).
 *
 * Everything a frame needs is allocated at bind time, so evaluating a frame allocates nothing
 * except inside the sparse solver's own solve.
 */
#include "sat_internal.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

/* A default that the paper leaves open (SPEC §2.4); the options' defaults are in options.c. */
#define DEFAULT_RADIUS_FACTOR 0.25
/* Gradient transfer (gradient.c): the smallest cosine between corresponding normals. */
#define GRADIENT_NORMAL_COS 0.0

typedef struct pair_state {
  size_t source;
  double weight;      /* w_sketch */
  double blend;       /* blend width fraction (< 0: options.region_blend) */
  /* processed sketches and their cumulative lengths */
  double *sketch[2];
  double *cum[2];
  size_t sketch_count[2];
  double length[2];
  double radius[2];
  /* source ROI: source vertex indices, membership mask over the source */
  int32_t *sroi;
  size_t sroi_count;
  uint8_t *smask;
  /* target ROI */
  int32_t *troi;
  size_t troi_count;
  uint8_t *tmask;
  double *kappa;      /* per target ROI row: (L_t / L_s) s_i */
  double *wvertex;    /* per target ROI row: W_i */
  double *fade;       /* per target ROI row: the falloff factor of omega (1 without falloff) */
  double s0;
  double rotation[9];
  double *rot_vertex; /* rmf: per source vertex 3x3 (only ROI vertices set); NULL for the paper map */
  sat_csr W;
  uint8_t *flags;
  size_t fallback_rows, rejected_rows;
  double area;
  size_t order;
  int32_t *boundary;
  double *dP;         /* rmf scratch: rotated displacements per source vertex */
  /* gradient transfer only (NULL otherwise): kept from the bind for the gradient stage */
  double *mapped;     /* mapped source positions, 3 per source vertex */
  int32_t *roi_tris;  /* source ROI triangles */
  size_t roi_tri_count;
  double *abs_sum;    /* gradient transfer, MVC anchor: per target ROI row, sum |lambda| */
  const double *frame_dP; /* this frame's displacements the pair reads (source's, or dP above) */
  /* rebind (rebind.c): digests of what its two sketches and its bind_pair stages read */
  sat_digest sketch_key[2];
  sat_digest bind_key;
  size_t borrowed;    /* j + 1: the bind_pair products point into previous->pairs[j] (during a rebind
                         only, until it commits); 0: its own */
} pair_state;

struct sat_transfer {
  sat_options options;
  size_t n;               /* target vertices */
  double *X;              /* target rest positions */
  int32_t *tris;
  size_t tri_count;
  size_t source_count;
  size_t *source_vertex_count;
  double **source_rest;   /* per source: rest positions */
  double **source_dP;     /* per source: displacement scratch */
  size_t pair_count;
  pair_state *pairs;
  sat_part *parts;
  size_t *order;
  uint8_t *align_scratch;
  sat_cover cover;
  sat_smoother *smoother;
  sat_gradient *gradient; /* the gradient transfer's stage (NULL on the MVC path) */
  int surface_anchor;     /* the gradient transfer without MVC rows (options.gradient_anchor "surface" or "fit") */
  const double *const *frame_sources; /* this key frame's source positions (gradient stage, MVC anchor) */
  double *vnew;           /* scratch: V^new */
  double *result;         /* scratch: output before it is copied out */
  size_t covered;
  size_t weight_nnz;
  size_t weight_far;
  int threads;            /* resolved worker count for the per-frame stages */
  sat_transfer_info info;
  /* regions "split" and fill (regions.c) */
  sat_graph graph;        /* target graph (n = 0 when not built) */
  sat_split tsplit;       /* between all target sketches */
  sat_split *ssplit;      /* per source, between its pairs' sketches */
  size_t *slot;           /* per pair: its stroke index in its source's split */
  double *blend;          /* scratch: n, a target region's blend weights by vertex */
  sat_fill *fill;
  int32_t *still;         /* gradient transfer, fill "rest": the uncovered vertices (kept at rest) */
  size_t still_count;
  /* rebind (sat_transfer_rebind, rebind.c) */
  sat_transfer *previous; /* during a rebind only: the transfer whose stages are borrowed */
  uint8_t *taken;         /* during a rebind only: per previous pair, borrowed already */
  sat_digest options_key, target_key;
  sat_digest *source_key; /* per source */
  sat_digest splits_key, smoother_key;
  int splits_borrowed, smoother_borrowed;
  sat_reuse_info reuse;
};

/* ------------------------------------------------------------------------------------------------ */

void sat_pair_defaults(sat_pair *p) {
  memset(p, 0, sizeof *p);
  p->source_radius = 0.0;
  p->target_radius = 0.0;
  p->weight = 1.0;
  p->scale = 0.0;
  p->rotation[0] = p->rotation[4] = p->rotation[8] = 1.0;
  p->smoothing.smooth = p->smoothing.rigid = p->smoothing.length = p->smoothing.data = -1.0;
  p->blend = -1.0;
}

static void pair_state_free(pair_state *p) {
  for (int w = 0; w < 2; w++) {
    sat_free(p->sketch[w]);
    sat_free(p->cum[w]);
  }
  sat_free(p->boundary);
  sat_free(p->dP);
  if (p->borrowed) return; /* the rest belongs to the previous transfer of a failed rebind */
  sat_free(p->sroi);
  sat_free(p->smask);
  sat_free(p->troi);
  sat_free(p->tmask);
  sat_free(p->kappa);
  sat_free(p->wvertex);
  sat_free(p->fade);
  sat_free(p->rot_vertex);
  sat_csr_free(&p->W);
  sat_free(p->flags);
  sat_free(p->mapped);
  sat_free(p->roi_tris);
  sat_free(p->abs_sum);
}

void sat_transfer_free(sat_transfer *t) {
  if (!t) return;
  if (t->pairs)
    for (size_t k = 0; k < t->pair_count; k++) pair_state_free(&t->pairs[k]);
  sat_free(t->pairs);
  if (t->parts)
    for (size_t k = 0; k < t->pair_count; k++) sat_free(t->parts[k].V);
  sat_free(t->parts);
  sat_free(t->order);
  sat_free(t->align_scratch);
  sat_cover_free(&t->cover);
  if (!t->smoother_borrowed) sat_smoother_free(t->smoother);
  sat_gradient_free(t->gradient);
  if (t->source_rest)
    for (size_t s = 0; s < t->source_count; s++) sat_free(t->source_rest[s]);
  if (t->source_dP)
    for (size_t s = 0; s < t->source_count; s++) sat_free(t->source_dP[s]);
  sat_free(t->source_rest);
  sat_free(t->source_dP);
  sat_free(t->source_vertex_count);
  sat_free(t->X);
  sat_free(t->tris);
  sat_free(t->vnew);
  sat_free(t->result);
  sat_fill_free(t->fill);
  sat_free(t->still);
  if (!t->splits_borrowed) {
    sat_graph_free(&t->graph);
    sat_split_free(&t->tsplit);
    if (t->ssplit)
      for (size_t s = 0; s < t->source_count; s++) sat_split_free(&t->ssplit[s]);
  }
  sat_free(t->ssplit);
  sat_free(t->source_key);
  sat_free(t->taken);
  sat_free(t->slot);
  sat_free(t->blend);
  sat_free(t);
}

/* ------------------------------------------------------------------------------------------------
 * Validation of the caller's description
 * --------------------------------------------------------------------------------------------- */

static int finite3(const double v[3]) { return isfinite(v[0]) && isfinite(v[1]) && isfinite(v[2]); }

static sat_status check_sketch(const sat_sketch *s, size_t k, const char *side, sat_error *err) {
  if (!s->points || s->point_count < 2)
    return sat_fail(err, SAT_ERROR_GEOMETRY, "sketch", (long)k,
                    "pair %zu: the %s sketch has %zu point(s); a sketch needs at least 2", k, side,
                    s->points ? s->point_count : (size_t)0);
  for (size_t i = 0; i < s->point_count; i++)
    if (!finite3(s->points + 3 * i))
      return sat_fail(err, SAT_ERROR_ARGUMENT, "sketch", (long)k,
                      "pair %zu: point %zu of the %s sketch is not a finite number", k, i, side);
  if (s->mode != SAT_SKETCH_AS_IS && s->mode != SAT_SKETCH_SURFACE && s->mode != SAT_SKETCH_INSIDE)
    return sat_fail(err, SAT_ERROR_ARGUMENT, "sketch", (long)k, "pair %zu: the %s sketch has an unknown mode %d",
                    k, side, (int)s->mode);
  if (s->mode != SAT_SKETCH_AS_IS && !s->origins) {
    if (!finite3(s->view) || sat_v3_length(s->view) == 0.0)
      return sat_fail(err, SAT_ERROR_ARGUMENT, "sketch", (long)k,
                      "pair %zu: the %s sketch is projected but its view direction (%g, %g, %g) is zero or not finite",
                      k, side, s->view[0], s->view[1], s->view[2]);
  }
  if (s->origins)
    for (size_t i = 0; i < s->point_count; i++)
      if (!finite3(s->origins + 3 * i))
        return sat_fail(err, SAT_ERROR_ARGUMENT, "sketch", (long)k,
                        "pair %zu: ray origin %zu of the %s sketch is not a finite number", k, i, side);
  return SAT_OK;
}

static sat_status check_pair(const sat_pair *p, size_t k, size_t source_count, sat_error *err) {
  if (p->source >= source_count)
    return sat_fail(err, SAT_ERROR_ARGUMENT, "transfer", (long)k, "pair %zu names source %zu, but there are %zu source(s)",
                    k, p->source, source_count);
  sat_status st = check_sketch(&p->source_sketch, k, "source", err);
  if (st == SAT_OK) st = check_sketch(&p->target_sketch, k, "target", err);
  if (st != SAT_OK) return st;
  if (!isfinite(p->source_radius) || !isfinite(p->target_radius))
    return sat_fail(err, SAT_ERROR_ARGUMENT, "roi", (long)k, "pair %zu: an ROI radius is not a finite number", k);
  if (!(p->weight > 0.0) || !isfinite(p->weight))
    return sat_fail(err, SAT_ERROR_ARGUMENT, "transfer", (long)k, "pair %zu: the weight must be positive, got %g", k,
                    p->weight);
  if (!isfinite(p->scale))
    return sat_fail(err, SAT_ERROR_ARGUMENT, "mapping", (long)k, "pair %zu: the scale is not a finite number", k);
  for (int i = 0; i < 9; i++)
    if (!isfinite(p->rotation[i]))
      return sat_fail(err, SAT_ERROR_ARGUMENT, "mapping", (long)k, "pair %zu: the rotation is not finite", k);
  {
    /* R must be a rotation: R R^T = I within 1e-6 and det R = +1 */
    double rt[9], rr[9];
    sat_m3_transpose(p->rotation, rt);
    sat_m3_mul(p->rotation, rt, rr);
    double dev = 0.0;
    for (int i = 0; i < 9; i++) dev = fmax(dev, fabs(rr[i] - ((i % 4) == 0 ? 1.0 : 0.0)));
    if (dev > 1e-6 || sat_m3_det(p->rotation) < 0.0)
      return sat_fail(err, SAT_ERROR_ARGUMENT, "mapping", (long)k,
                      "pair %zu: the rotation matrix is not a rotation (|R R^T - I| = %.3g, det = %.3g)", k, dev,
                      sat_m3_det(p->rotation));
  }
  const sat_plane *planes[2] = {p->source_planes, p->target_planes};
  size_t counts[2] = {p->source_plane_count, p->target_plane_count};
  for (int w = 0; w < 2; w++) {
    if (counts[w] && !planes[w])
      return sat_fail(err, SAT_ERROR_ARGUMENT, "roi", (long)k, "pair %zu: %zu planes announced but none given", k,
                      counts[w]);
    for (size_t i = 0; i < counts[w]; i++)
      if (!finite3(planes[w][i].point) || !finite3(planes[w][i].normal) || sat_v3_length(planes[w][i].normal) == 0.0)
        return sat_fail(err, SAT_ERROR_ARGUMENT, "roi", (long)k,
                        "pair %zu: %s plane %zu has a zero or non-finite normal or point", k, w ? "target" : "source", i);
  }
  if (p->key_count && !p->keys)
    return sat_fail(err, SAT_ERROR_ARGUMENT, "roi", (long)k, "pair %zu: %zu keys announced but none given", k, p->key_count);
  for (size_t i = 0; i < p->key_count; i++) {
    const sat_key *key = &p->keys[i];
    if (!(key->at >= 0.0 && key->at <= 1.0))
      return sat_fail(err, SAT_ERROR_ARGUMENT, "roi", (long)k, "pair %zu: key %zu is at %g, outside [0, 1]", k, i, key->at);
    if (i > 0 && key->at < p->keys[i - 1].at)
      return sat_fail(err, SAT_ERROR_ARGUMENT, "roi", (long)k, "pair %zu: key %zu (at %g) comes before key %zu (at %g)",
                      k, i, key->at, i - 1, p->keys[i - 1].at);
    if (!(key->weight > 0.0) || !isfinite(key->weight) || !(key->scale > 0.0) || !isfinite(key->scale))
      return sat_fail(err, SAT_ERROR_ARGUMENT, "roi", (long)k,
                      "pair %zu: key %zu needs a positive weight and scale, got %g and %g", k, i, key->weight, key->scale);
  }
  const double *sw = &p->smoothing.smooth;
  for (int i = 0; i < 4; i++)
    if (!isfinite(sw[i]))
      return sat_fail(err, SAT_ERROR_ARGUMENT, "smooth", (long)k, "pair %zu: a smoothing weight is not finite", k);
  if (!isfinite(p->blend) || p->blend > 10.0)
    return sat_fail(err, SAT_ERROR_ARGUMENT, "regions", (long)k,
                    "pair %zu: the blend width must be finite and at most 10 sketch lengths, got %g", k, p->blend);
  return SAT_OK;
}

static int progress(const sat_options *o, const char *stage, double f) {
  return o->progress ? o->progress(o->progress_user, stage, f) : 0;
}

/* ------------------------------------------------------------------------------------------------
 * Rebind: a stage whose inputs' digest equals the previous transfer's takes its result (rebind.c).
 * Taken results are borrowed (pointers into the previous transfer) until the rebind succeeds and
 * rebind_commit moves them over; a failed rebind frees only what it owns.
 * --------------------------------------------------------------------------------------------- */

enum { KEY_SKETCH = 1, KEY_SPLITS = 3, KEY_PAIR = 4, KEY_SMOOTHER = 5 };

/* The digests every stage key starts from: the options, the target, each source. */
static sat_status rebind_digests(sat_transfer *t, const sat_source *sources, sat_error *err) {
  t->source_key = sat_calloc(t->source_count, sizeof *t->source_key);
  if (!t->source_key) return sat_fail_oom(err, "transfer");
  sat_digest_init(&t->options_key, 0);
  sat_digest_options(&t->options_key, &t->options);
  sat_digest_init(&t->target_key, 0);
  sat_digest_mesh(&t->target_key, t->X, t->n, t->tri_count ? t->tris : NULL, t->tri_count);
  for (size_t s = 0; s < t->source_count; s++) {
    sat_digest_init(&t->source_key[s], 0);
    sat_digest_mesh(&t->source_key[s], sources[s].rest_positions, sources[s].vertex_count, sources[s].triangles,
                    sources[s].triangle_count);
  }
  return SAT_OK;
}

/* A processed sketch of the previous transfer made from the same raw sketch on the same mesh with
 * the same options: copied. Returns 1 when taken, 0 when not, -1 when out of memory. */
static int take_sketch(sat_transfer *t, pair_state *p, int which) {
  const sat_transfer *prev = t->previous;
  if (!prev) return 0;
  for (size_t j = 0; j < prev->pair_count; j++) {
    const pair_state *q = &prev->pairs[j];
    if (!q->sketch[which] || !sat_digest_equal(&q->sketch_key[which], &p->sketch_key[which])) continue;
    const size_t m = q->sketch_count[which];
    p->sketch[which] = sat_malloc(3 * m * sizeof(double));
    p->cum[which] = sat_malloc(m * sizeof(double));
    if (!p->sketch[which] || !p->cum[which]) return -1;
    memcpy(p->sketch[which], q->sketch[which], 3 * m * sizeof(double));
    memcpy(p->cum[which], q->cum[which], m * sizeof(double));
    p->sketch_count[which] = m;
    p->length[which] = q->length[which];
    t->reuse.sketches_reused++;
    return 1;
  }
  return 0;
}

static void digest_line(sat_digest *d, const pair_state *p, int which) {
  sat_digest_bytes(d, p->sketch[which], 3 * p->sketch_count[which] * sizeof(double));
}

/* The splits read the meshes, every processed sketch, each pair's source and blend, and the options. */
static void splits_digest(sat_transfer *t) {
  sat_digest *d = &t->splits_key;
  sat_digest_init(d, KEY_SPLITS);
  sat_digest_digest(d, &t->options_key);
  sat_digest_digest(d, &t->target_key);
  for (size_t s = 0; s < t->source_count; s++) sat_digest_digest(d, &t->source_key[s]);
  sat_digest_size(d, t->pair_count);
  for (size_t k = 0; k < t->pair_count; k++) {
    const pair_state *p = &t->pairs[k];
    sat_digest_size(d, p->source);
    sat_digest_double(d, p->blend);
    digest_line(d, p, 0);
    digest_line(d, p, 1);
  }
}

/* The previous transfer's splits when their digest matches (t->slot, t->blend are allocated). */
static int take_splits(sat_transfer *t) {
  const sat_transfer *prev = t->previous;
  if (!prev || !prev->tsplit.ptr || !sat_digest_equal(&prev->splits_key, &t->splits_key)) return 0;
  t->graph = prev->graph;
  t->tsplit = prev->tsplit;
  for (size_t s = 0; s < t->source_count; s++) t->ssplit[s] = prev->ssplit[s];
  memcpy(t->slot, prev->slot, t->pair_count * sizeof *t->slot);
  t->splits_borrowed = 1;
  t->reuse.regions_reused = 1;
  return 1;
}

static void digest_share(sat_digest *d, const sat_split *split, size_t slot) {
  if (!split || !split->ptr) {
    sat_digest_size(d, 0);
    return;
  }
  const size_t a = split->ptr[slot], e = split->ptr[slot + 1];
  sat_digest_bytes(d, split->vertex + a, (e - a) * sizeof(int32_t));
  sat_digest_bytes(d, split->blend + a, (e - a) * sizeof(double));
}

/* Everything bind_pair reads for pair k: the options, both meshes, both processed sketches, the
 * pair's share of the split on each side, its radii, planes, scale, rotation and keys. Not its
 * weight, smoothing weights or blend (later stages read those; the blend acts through the shares). */
static void pair_digest(sat_transfer *t, size_t k, const sat_pair *desc) {
  pair_state *p = &t->pairs[k];
  sat_digest *d = &p->bind_key;
  sat_digest_init(d, KEY_PAIR);
  sat_digest_digest(d, &t->options_key);
  sat_digest_digest(d, &t->target_key);
  sat_digest_digest(d, &t->source_key[p->source]);
  digest_line(d, p, 0);
  digest_line(d, p, 1);
  if (t->options.regions == SAT_REGIONS_SPLIT) {
    digest_share(d, &t->ssplit[p->source], t->slot[k]);
    digest_share(d, &t->tsplit, k);
  }
  sat_digest_double(d, desc->source_radius);
  sat_digest_double(d, desc->target_radius);
  sat_digest_bytes(d, desc->source_planes, desc->source_plane_count * sizeof(sat_plane));
  sat_digest_bytes(d, desc->target_planes, desc->target_plane_count * sizeof(sat_plane));
  sat_digest_double(d, desc->scale);
  sat_digest_bytes(d, desc->rotation, sizeof desc->rotation);
  sat_digest_bytes(d, desc->keys, desc->key_count * sizeof(sat_key));
}

/* Pair k borrows the regions, map and weights of a previous pair with the same digest. Returns 1
 * when taken, 0 when not, -1 when out of memory. */
static int take_pair(sat_transfer *t, size_t k, size_t source_vertex_count) {
  const sat_transfer *prev = t->previous;
  pair_state *p = &t->pairs[k];
  if (!prev) return 0;
  for (size_t j = 0; j < prev->pair_count; j++) {
    const pair_state *q = &prev->pairs[j];
    if (t->taken[j] || !q->flags || !sat_digest_equal(&q->bind_key, &p->bind_key)) continue;
    if (q->dP) { /* per-frame scratch: its own */
      p->dP = sat_calloc(3 * source_vertex_count, sizeof(double));
      if (!p->dP) return -1;
    }
    memcpy(p->radius, q->radius, sizeof p->radius);
    p->sroi = q->sroi, p->sroi_count = q->sroi_count, p->smask = q->smask;
    p->troi = q->troi, p->troi_count = q->troi_count, p->tmask = q->tmask;
    p->kappa = q->kappa, p->wvertex = q->wvertex, p->fade = q->fade;
    p->s0 = q->s0;
    memcpy(p->rotation, q->rotation, sizeof p->rotation);
    p->rot_vertex = q->rot_vertex;
    p->W = q->W;
    p->flags = q->flags, p->fallback_rows = q->fallback_rows, p->rejected_rows = q->rejected_rows;
    p->mapped = q->mapped, p->roi_tris = q->roi_tris, p->roi_tri_count = q->roi_tri_count;
    p->abs_sum = q->abs_sum;
    p->borrowed = j + 1;
    t->taken[j] = 1;
    t->reuse.pairs_reused++;
    return 1;
  }
  return 0;
}

/* The rebind succeeded: what was borrowed now belongs to t (the previous transfer forgets it). */
static void rebind_commit(sat_transfer *t) {
  sat_transfer *prev = t->previous;
  for (size_t k = 0; k < t->pair_count; k++) {
    pair_state *p = &t->pairs[k];
    if (!p->borrowed) continue;
    pair_state *q = &prev->pairs[p->borrowed - 1];
    q->sroi = NULL, q->smask = NULL, q->troi = NULL, q->tmask = NULL;
    q->kappa = NULL, q->wvertex = NULL, q->fade = NULL, q->rot_vertex = NULL;
    memset(&q->W, 0, sizeof q->W);
    q->flags = NULL, q->mapped = NULL, q->roi_tris = NULL, q->abs_sum = NULL;
    p->borrowed = 0;
  }
  if (t->splits_borrowed) {
    memset(&prev->graph, 0, sizeof prev->graph);
    memset(&prev->tsplit, 0, sizeof prev->tsplit);
    for (size_t s = 0; s < prev->source_count; s++) memset(&prev->ssplit[s], 0, sizeof prev->ssplit[s]);
    t->splits_borrowed = 0;
  }
  if (t->smoother_borrowed) {
    prev->smoother = NULL;
    t->smoother_borrowed = 0;
  }
  sat_gradient_adopt(t->gradient, prev->gradient);
  t->previous = NULL;
  sat_free(t->taken);
  t->taken = NULL;
}

/* ------------------------------------------------------------------------------------------------
 * Bind steps
 * --------------------------------------------------------------------------------------------- */

/* A1: project, smooth and resample one sketch of pair k (which 0 = source, 1 = target). */
static sat_status process_sketch(pair_state *p, size_t k, int which, const sat_sketch *sk, const sat_picker *picker,
                                 double spacing, sat_error *err) {
  const char *side = which ? "target" : "source";
  sat_status st = SAT_OK;
  double *raw = NULL;
  size_t raw_count = 0;
  raw = sat_malloc(3 * sk->point_count * sizeof(double));
  p->sketch[which] = sat_malloc(3 * SAT_SKETCH_MAX_POINTS * sizeof(double));
  p->cum[which] = sat_malloc(SAT_SKETCH_MAX_POINTS * sizeof(double));
  if (!raw || !p->sketch[which] || !p->cum[which]) {
    st = sat_fail_oom(err, "sketch");
    goto cleanup;
  }
  if (sk->mode == SAT_SKETCH_AS_IS) {
    memcpy(raw, sk->points, 3 * sk->point_count * sizeof(double));
    raw_count = sk->point_count;
  } else {
    st = sat_sketch_project(picker, sk, raw, &raw_count, err);
    if (st != SAT_OK) {
      if (err) {
        char inner[256];
        memcpy(inner, err->message, sizeof inner);
        sat_fail(err, st, "sketch", (long)k, "pair %zu, %s sketch: %.200s", k, side, inner);
      }
      goto cleanup;
    }
    if (raw_count < 2) {
      st = sat_fail(err, SAT_ERROR_GEOMETRY, "sketch", (long)k,
                    "pair %zu: only %zu of the %zu points of the %s sketch hit the mesh when projected %s; "
                    "draw the stroke over the mesh or use mode 'as-is'",
                    k, raw_count, sk->point_count, side, sk->mode == SAT_SKETCH_INSIDE ? "inside" : "onto the surface");
      goto cleanup;
    }
  }
  st = sat_sketch_resample(raw, raw_count, spacing, 0, p->sketch[which], SAT_SKETCH_MAX_POINTS, &p->sketch_count[which],
                           err);
  if (st != SAT_OK) {
    if (err) {
      char inner[256];
      memcpy(inner, err->message, sizeof inner);
      sat_fail(err, st, "sketch", (long)k, "pair %zu, %s sketch: %.200s", k, side, inner);
    }
    goto cleanup;
  }
  p->length[which] = sat_polyline_cumulative(p->sketch[which], p->sketch_count[which], p->cum[which]);
  if (!(p->length[which] > 0.0)) {
    st = sat_fail(err, SAT_ERROR_GEOMETRY, "sketch", (long)k, "pair %zu: the %s sketch has zero length", k, side);
    goto cleanup;
  }
cleanup:
  sat_free(raw);
  return st;
}

static sat_polyline pair_line(const pair_state *p, int which) {
  sat_polyline line;
  line.points = p->sketch[which];
  line.cum = p->cum[which];
  line.count = p->sketch_count[which];
  line.length = p->length[which];
  return line;
}

/* Distance from the nearest vertex to the sketch, for the empty-ROI message. */
static double nearest_distance(const double *positions, size_t count, const sat_polyline *line) {
  double best = INFINITY;
  for (size_t v = 0; v < count; v++) {
    sat_foot f;
    sat_polyline_nearest(line, positions + 3 * v, &f);
    if (f.distance < best) best = f.distance;
  }
  return best;
}

/* A2/A4: ROI of one side. */
static sat_status build_roi(pair_state *p, size_t k, int which, const double *positions, size_t count,
                            const sat_plane *planes, size_t plane_count, double radius, int connected,
                            const sat_adjacency *adj, const sat_split *split, size_t slot, double *blend,
                            double *l_all, double *foot_all, sat_error *err) {
  const char *side = which ? "target" : "source";
  sat_polyline line = pair_line(p, which);
  uint8_t *mask = sat_calloc(count, 1);
  if (!mask) return sat_fail_oom(err, "roi");
  size_t members = 0;
  if (split) {
    /* regions "split": the stroke's share of the geodesic split, cut by an explicit radius and the
     * planes (regions.c); the target side keeps the blend weights for omega */
    for (size_t e = split->ptr[slot]; e < split->ptr[slot + 1]; e++) {
      mask[split->vertex[e]] = 1;
      if (blend) blend[split->vertex[e]] = split->blend[e];
    }
    members = sat_region_restrict(positions, count, &line, radius, planes, plane_count, mask, l_all, foot_all,
                                  &p->radius[which]);
    if (radius > 0.0) p->radius[which] = radius;
    if (members == 0) {
      sat_free(mask);
      return sat_fail(err, SAT_ERROR_GEOMETRY, "roi", (long)k,
                      "pair %zu: the %s region is empty: its share of the split lies beyond %s_radius %g or across "
                      "its planes",
                      k, side, side, radius);
    }
  } else {
  p->radius[which] = radius > 0.0 ? radius : DEFAULT_RADIUS_FACTOR * line.length;
  sat_status st = sat_roi_compute(positions, count, &line, p->radius[which], planes, plane_count, connected, adj, mask,
                                  l_all, foot_all, &members, err);
  if (st != SAT_OK) {
    sat_free(mask);
    return st;
  }
  }
  if (members == 0) {
    double d = nearest_distance(positions, count, &line);
    sat_free(mask);
    return sat_fail(err, SAT_ERROR_GEOMETRY, "roi", (long)k,
                    "pair %zu: the %s ROI is empty: no vertex lies within %g of the %s sketch (the nearest is %g away); "
                    "increase %s_radius or move the sketch",
                    k, side, p->radius[which], side, d, side);
  }
  int32_t *idx = sat_malloc(members * sizeof(int32_t));
  if (!idx) {
    sat_free(mask);
    return sat_fail_oom(err, "roi");
  }
  size_t m = 0;
  for (size_t v = 0; v < count; v++)
    if (mask[v]) idx[m++] = (int32_t)v;
  if (which) {
    p->tmask = mask;
    p->troi = idx;
    p->troi_count = members;
  } else {
    p->smask = mask;
    p->sroi = idx;
    p->sroi_count = members;
  }
  return SAT_OK;
}

/* The weights builder reports its own fraction; the bind reports one monotonic "weights" fraction
 * over all pairs, pair k covering [k/K, (k+1)/K). */
typedef struct pair_progress {
  const sat_options *options;
  size_t pair, pair_count;
} pair_progress;

static int pair_progress_fn(void *user, const char *stage, double f) {
  const pair_progress *pp = user;
  (void)stage;
  if (f < 0.0) f = 0.0;
  if (f > 1.0) f = 1.0;
  return progress(pp->options, "weights", ((double)pp->pair + f) / (double)pp->pair_count);
}

/* Rings of source triangles added around the source ROI for the gradient transfer. */
#define GRADIENT_GROWTH_RINGS 2

/* A2–A5 for one pair. l_all / foot_all: scratch of max(vertex counts) (x3 for foot). */
/* One bind_pair call: its inputs and the scratch its steps share (freed by pair_bind_free). */
typedef struct pair_bind {
  sat_transfer *t;
  size_t k;
  const sat_pair *desc;
  const sat_source *src;
  double *l_all, *foot_all;   /* per mesh vertex, shared by all pairs' ROI steps */
  double *source_l;           /* per source vertex: l and foot of the source ROI (kept apart from l_all) */
  double *source_foot;
  double *query, *query_l;    /* per target ROI row: rest position and l */
  int32_t *roi_tris;          /* source triangles whose three vertices are in S_k */
  size_t tri_count;
  double *mapped;             /* per source vertex: the mapped position P^ (ROI vertices set) */
  int keep_for_gradient;
  int mvc_anchor;             /* the gradient transfer's placement on the MVC positions: rows computed */
  double spacing;             /* the target's mean edge length h */
} pair_bind;

static void pair_bind_free(pair_bind *b) {
  sat_free(b->source_l);
  sat_free(b->source_foot);
  sat_free(b->query);
  sat_free(b->query_l);
  sat_free(b->roi_tris);
  sat_free(b->mapped);
}

/* A2: the source ROI on the rest frame. */
static sat_status pair_source_roi(pair_bind *b, const sat_adjacency *sadj, sat_error *err) {
  sat_transfer *t = b->t;
  pair_state *p = &t->pairs[b->k];
  const size_t sn = b->src->vertex_count;
  const int split = t->options.regions == SAT_REGIONS_SPLIT;
  sat_status st = build_roi(p, b->k, 0, b->src->rest_positions, sn, b->desc->source_planes,
                            b->desc->source_plane_count, b->desc->source_radius, t->options.roi_connected, sadj,
                            split && t->ssplit[p->source].ptr ? &t->ssplit[p->source] : NULL, split ? t->slot[b->k] : 0,
                            NULL, b->l_all, b->foot_all, err);
  if (st != SAT_OK) return st;
  b->source_l = sat_calloc(sn, sizeof(double));
  b->source_foot = sat_calloc(3 * sn, sizeof(double));
  if (!b->source_l || !b->source_foot) return sat_fail_oom(err, "transfer");
  for (size_t r = 0; r < p->sroi_count; r++) {
    const size_t v = (size_t)p->sroi[r];
    b->source_l[v] = b->l_all[v];
    memcpy(b->source_foot + 3 * v, b->foot_all + 3 * v, 3 * sizeof(double));
  }
  return SAT_OK;
}

/* A2 + A4: the target ROI, and per row its l, W, s (SPEC §2.6) and the falloff of omega. */
static sat_status pair_target_roi(pair_bind *b, const sat_adjacency *tadj, sat_error *err) {
  sat_transfer *t = b->t;
  pair_state *p = &t->pairs[b->k];
  const sat_pair *desc = b->desc;
  const int split = t->options.regions == SAT_REGIONS_SPLIT;
  sat_status st = build_roi(p, b->k, 1, t->X, t->n, desc->target_planes, desc->target_plane_count,
                            desc->target_radius, t->options.roi_connected, tadj, split ? &t->tsplit : NULL, b->k,
                            t->blend, b->l_all, b->foot_all, err);
  if (st != SAT_OK) return st;
  p->kappa = sat_malloc(p->troi_count * sizeof(double));
  p->wvertex = sat_malloc(p->troi_count * sizeof(double));
  p->fade = sat_malloc(p->troi_count * sizeof(double));
  b->query = sat_malloc(3 * p->troi_count * sizeof(double));
  b->query_l = sat_malloc(p->troi_count * sizeof(double));
  if (!p->kappa || !p->wvertex || !p->fade || !b->query || !b->query_l) return sat_fail_oom(err, "transfer");
  const double length_ratio = p->length[1] / p->length[0]; /* R_len = L_t / L_s (SPEC T13) */
  for (size_t r = 0; r < p->troi_count; r++) {
    const size_t v = (size_t)p->troi[r];
    b->query_l[r] = b->l_all[v];
    memcpy(b->query + 3 * r, t->X + 3 * v, 3 * sizeof(double));
    p->wvertex[r] = sat_keys_eval(desc->keys, desc->key_count, b->query_l[r], 0);
    p->kappa[r] = length_ratio * sat_keys_eval(desc->keys, desc->key_count, b->query_l[r], 1);
    p->fade[r] = 1.0;
    if (split) {
      p->fade[r] = t->blend[v]; /* the blend band replaces the Euclidean falloff (regions.c) */
    } else if (t->options.falloff) {
      /* smooth fade to (almost) 0 at the ROI border; a floor keeps a vertex that only this ROI
       * covers fully driven by it */
      const double u = sat_v3_dist(t->X + 3 * v, b->foot_all + 3 * v) / p->radius[1];
      const double a = u < 1.0 ? 1.0 - u * u : 0.0;
      p->fade[r] = fmax(a * a, 1e-6);
    }
  }
  return SAT_OK;
}

/* The ROI triangles: the source triangles whose three vertices are in S_k. */
static sat_status pair_roi_triangles(pair_bind *b, sat_error *err) {
  const pair_state *p = &b->t->pairs[b->k];
  const sat_source *src = b->src;
  size_t count = 0;
  for (size_t f = 0; f < src->triangle_count; f++) {
    const int32_t *tr = src->triangles + 3 * f;
    if (p->smask[tr[0]] && p->smask[tr[1]] && p->smask[tr[2]]) count++;
  }
  if (count == 0)
    return sat_fail(err, SAT_ERROR_GEOMETRY, "roi", (long)b->k,
                    "pair %zu: the source ROI has %zu vertices but no whole triangle; increase source_radius (now %g)",
                    b->k, p->sroi_count, p->radius[0]);
  b->roi_tris = sat_malloc(3 * count * sizeof(int32_t));
  if (!b->roi_tris) return sat_fail_oom(err, "transfer");
  b->tri_count = 0;
  for (size_t f = 0; f < src->triangle_count; f++) {
    const int32_t *tr = src->triangles + 3 * f;
    if (p->smask[tr[0]] && p->smask[tr[1]] && p->smask[tr[2]]) {
      memcpy(b->roi_tris + 3 * b->tri_count, tr, 3 * sizeof(int32_t));
      b->tri_count++;
    }
  }
  return SAT_OK;
}

/* A3: the default scale from the PCA boxes (SPEC §2.5, T4) and the map P^ = A^t(l) + s0 R (P - foot). */
static sat_status pair_map(pair_bind *b, sat_error *err) {
  sat_transfer *t = b->t;
  pair_state *p = &t->pairs[b->k];
  const sat_source *src = b->src;
  const size_t sn = src->vertex_count;
  {
    double sa[9], se[3], sc[3], ta[9], te[3], tc[3];
    sat_pca_box(src->rest_positions, p->sroi, p->sroi_count, sa, se, sc);
    sat_pca_box(t->X, p->troi, p->troi_count, ta, te, tc);
    p->s0 = b->desc->scale > 0.0 ? b->desc->scale : sat_scale_from_boxes(se, te, t->options.scale_rule);
    if (!(p->s0 > 0.0) || !isfinite(p->s0))
      return sat_fail(err, SAT_ERROR_GEOMETRY, "mapping", (long)b->k,
                      "pair %zu: the automatic scale is %g; give the pair an explicit scale", b->k, p->s0);
  }
  memcpy(p->rotation, b->desc->rotation, sizeof p->rotation);
  sat_status st = SAT_OK;
  double *mapped_roi = sat_malloc(3 * p->sroi_count * sizeof(double)), *rot_roi = NULL;
  b->mapped = sat_calloc(3 * sn, sizeof(double));
  if (!mapped_roi || !b->mapped) goto oom;
  if (t->options.map == SAT_MAP_RMF) {
    rot_roi = sat_malloc(9 * p->sroi_count * sizeof(double));
    p->rot_vertex = sat_calloc(9 * sn, sizeof(double));
    p->dP = sat_calloc(3 * sn, sizeof(double));
    if (!rot_roi || !p->rot_vertex || !p->dP) goto oom;
  }
  {
    sat_polyline sl = pair_line(p, 0), tl = pair_line(p, 1);
    st = sat_map_vertices(src->rest_positions, p->sroi, p->sroi_count, b->source_l, b->source_foot, &sl, &tl, p->s0,
                          p->rotation, t->options.map, mapped_roi, rot_roi, err);
    if (st != SAT_OK) goto cleanup;
  }
  for (size_t r = 0; r < p->sroi_count; r++) {
    const size_t v = (size_t)p->sroi[r];
    memcpy(b->mapped + 3 * v, mapped_roi + 3 * r, 3 * sizeof(double));
    if (rot_roi) memcpy(p->rot_vertex + 9 * v, rot_roi + 9 * r, 9 * sizeof(double));
  }
  goto cleanup;
oom:
  st = sat_fail_oom(err, "transfer");
cleanup:
  sat_free(mapped_roi);
  sat_free(rot_roi);
  return st;
}

/* The source region the gradient transfer reads, its map, and its automatic scale (gradient.c).
 *
 * Region: the gradient transfer carries target vertices on the mapped source surface, and a target
 * ROI's border seldom matches its source ROI's: the region is the ROI grown by GRADIENT_GROWTH_RINGS
 * rings of triangles and, with regions "split", the whole of the stroke's share of the source split,
 * uncut by an explicit radius or the planes, so that a target vertex those cut off still finds its
 * closest point on the mapped surface of the pair nearest to it.
 *
 * Scale: the PCA boxes' s0 (SPEC T4) compares regions whose borders lie where two meshes' geodesic
 * splits happen to fall, and their vertex-weighted axes follow the meshing (measured on the remeshed
 * horse: 0.88 to 1.03 where the answer is 1). Unless the pair gives its scale, the gradient transfer
 * starts from it and takes the scale, and a shift of at most one target edge length (the two
 * meshes' processed strokes differ by up to a third of one on the remeshed horse), whose mapped
 * region lies nearest the target ROI (sat_gradient_fit_scale). The map is affine in s0 for both
 * rules (P^ = A^t(l) + s0 F (P - foot)), so two maps give it at every scale. Where that fit is kept,
 * an offset field o(l) along the stroke is fitted with the scale (P^ + o(l)), so that the remaining
 * local misfit of the two processed strokes is taken up too.
 *
 * Writes p->roi_tris / roi_tri_count, p->s0, and mapped (and p->rot_vertex for rmf) for the region. */
static sat_status gradient_region(pair_bind *b, sat_error *err) {
  const sat_transfer *t = b->t;
  pair_state *p = &b->t->pairs[b->k];
  const sat_source *src = b->src;
  const size_t sn = src->vertex_count, k = b->k;
  sat_status st = SAT_OK;
  uint8_t *mask = sat_malloc(sn), *next = sat_malloc(sn);
  int32_t *all = NULL;
  double *m1 = NULL, *m2 = NULL, *rot = NULL, *base = NULL, *dir = NULL, *offset = NULL;
  if (!mask || !next) {
    st = sat_fail_oom(err, "transfer");
    goto cleanup;
  }
  memcpy(mask, p->smask, sn);
  const sat_split *ss = t->options.regions == SAT_REGIONS_SPLIT && t->ssplit[p->source].ptr ? &t->ssplit[p->source] : NULL;
  if (ss)
    for (size_t e = ss->ptr[t->slot[k]]; e < ss->ptr[t->slot[k] + 1]; e++) mask[ss->vertex[e]] = 1;
  for (int ring = 0; ring < GRADIENT_GROWTH_RINGS; ring++) {
    memcpy(next, mask, sn);
    for (size_t f = 0; f < src->triangle_count; f++) {
      const int32_t *tr = src->triangles + 3 * f;
      if (mask[tr[0]] || mask[tr[1]] || mask[tr[2]]) next[tr[0]] = next[tr[1]] = next[tr[2]] = 1;
    }
    memcpy(mask, next, sn);
  }
  size_t count = 0, tris = 0;
  for (size_t v = 0; v < sn; v++)
    if (mask[v]) count++;
  for (size_t f = 0; f < src->triangle_count; f++) {
    const int32_t *tr = src->triangles + 3 * f;
    if (mask[tr[0]] && mask[tr[1]] && mask[tr[2]]) tris++;
  }
  all = sat_malloc(count * sizeof(int32_t));
  m1 = sat_malloc(3 * count * sizeof(double));
  m2 = sat_malloc(3 * count * sizeof(double));
  rot = p->rot_vertex ? sat_malloc(9 * count * sizeof(double)) : NULL;
  base = sat_calloc(3 * sn, sizeof(double));
  dir = sat_calloc(3 * sn, sizeof(double));
  p->roi_tris = sat_malloc(3 * (tris ? tris : 1) * sizeof(int32_t));
  if (!all || !m1 || !m2 || (p->rot_vertex && !rot) || !base || !dir || !p->roi_tris) {
    st = sat_fail_oom(err, "transfer");
    goto cleanup;
  }
  count = 0;
  const sat_polyline sl = pair_line(p, 0), tl = pair_line(p, 1);
  for (size_t v = 0; v < sn; v++) {
    if (!mask[v]) continue;
    if (!p->smask[v]) {
      sat_foot foot;
      sat_polyline_nearest(&sl, src->rest_positions + 3 * v, &foot);
      b->source_l[v] = foot.l;
      memcpy(b->source_foot + 3 * v, foot.foot, 3 * sizeof(double));
    }
    all[count++] = (int32_t)v;
  }
  tris = 0;
  for (size_t f = 0; f < src->triangle_count; f++) {
    const int32_t *tr = src->triangles + 3 * f;
    if (mask[tr[0]] && mask[tr[1]] && mask[tr[2]]) {
      memcpy(p->roi_tris + 3 * tris, tr, 3 * sizeof(int32_t));
      tris++;
    }
  }
  p->roi_tri_count = tris;
  const sat_map_rule rule = p->rot_vertex ? SAT_MAP_RMF : SAT_MAP_PAPER;
  double shift[3] = {0.0, 0.0, 0.0};
  if (!(b->desc->scale > 0.0)) {
    st = sat_map_vertices(src->rest_positions, all, count, b->source_l, b->source_foot, &sl, &tl, 1.0, p->rotation,
                          rule, m1, NULL, err);
    if (st == SAT_OK)
      st = sat_map_vertices(src->rest_positions, all, count, b->source_l, b->source_foot, &sl, &tl, 2.0, p->rotation,
                            rule, m2, NULL, err);
    if (st != SAT_OK) goto cleanup;
    for (size_t r = 0; r < count; r++) {
      const size_t v = (size_t)all[r];
      for (int i = 0; i < 3; i++) {
        dir[3 * v + i] = m2[3 * r + i] - m1[3 * r + i];
        base[3 * v + i] = m1[3 * r + i] - dir[3 * v + i];
      }
    }
    const double pca_scale = p->s0;
    st = sat_gradient_fit_scale(base, dir, p->roi_tris, p->roi_tri_count, b->query, p->troi_count, b->spacing,
                                &p->s0, shift, err);
    if (st != SAT_OK) goto cleanup;
    /* where the fit was kept (the target lies on the fitted surface), the map's local correction: an
     * offset field along the stroke and the scale, refitted (sat_gradient_fit_offsets). The two
     * meshes' processed strokes differ by up to 1.9 mm on the remeshed horse (rays hit the remesh's
     * chords, not the horse's triangles), which no one scale and shift takes up */
    offset = sat_calloc(3 * sn, sizeof(double));
    if (!offset) {
      st = sat_fail_oom(err, "transfer");
      goto cleanup;
    }
    if (p->s0 != pca_scale || shift[0] != 0.0 || shift[1] != 0.0 || shift[2] != 0.0) {
      st = sat_gradient_fit_offsets(base, dir, b->source_l, p->roi_tris, p->roi_tri_count, b->query, p->troi_count,
                                    b->spacing, tl.length, &p->s0, shift, offset, err);
      if (st != SAT_OK) goto cleanup;
    }
  }
  st = sat_map_vertices(src->rest_positions, all, count, b->source_l, b->source_foot, &sl, &tl, p->s0, p->rotation,
                        rule, m1, rot, err);
  if (st != SAT_OK) goto cleanup;
  for (size_t r = 0; r < count; r++) {
    const size_t v = (size_t)all[r];
    for (int i = 0; i < 3; i++) b->mapped[3 * v + i] = m1[3 * r + i] + shift[i] + (offset ? offset[3 * v + i] : 0.0);
    if (rot) memcpy(p->rot_vertex + 9 * v, rot + 9 * r, 9 * sizeof(double));
  }
cleanup:
  sat_free(mask);
  sat_free(next);
  sat_free(all);
  sat_free(m1);
  sat_free(m2);
  sat_free(rot);
  sat_free(base);
  sat_free(dir);
  sat_free(offset);
  return st;
}

/* The gradient transfer computes no MVC rows (gradient.c anchors on the mapped source surface): the
 * pair gets an empty weight matrix and no row flags set, so that the cover keeps every row and the
 * counts of rejected and fallback rows are 0 because no row exists. */
static sat_status no_weights(pair_bind *b, sat_error *err) {
  pair_state *p = &b->t->pairs[b->k];
  p->flags = sat_calloc(p->troi_count ? p->troi_count : 1, 1);
  p->W.ptr = sat_calloc(p->troi_count + 1, sizeof(size_t));
  if (!p->flags || !p->W.ptr) return sat_fail_oom(err, "transfer");
  p->W.rows = p->troi_count;
  p->W.cols = b->src->vertex_count;
  p->fallback_rows = p->rejected_rows = 0;
  return SAT_OK;
}

/* A5: windowed MVC weights of the target ROI vertices in the mapped source ROI (SPEC §3). */
static sat_status pair_weights(pair_bind *b, sat_error *err) {
  sat_transfer *t = b->t;
  pair_state *p = &t->pairs[b->k];
  sat_weights_input in;
  memset(&in, 0, sizeof in);
  in.cage_positions = b->mapped;
  in.cage_count = b->src->vertex_count;
  in.roi_triangles = b->roi_tris;
  in.roi_triangle_count = b->tri_count;
  in.cage_l = b->source_l;
  in.query_positions = b->query;
  in.query_l = b->query_l;
  in.query_count = p->troi_count;
  in.window = t->options.window;
  in.hole = t->options.hole;
  in.rho_min = t->options.rho_min;
  in.extrapolation_limit = t->options.extrapolation_limit;
  in.threads = sat_thread_count(t->options.threads);
  /* the gradient transfer promises similarity invariance to rounding; the far-field cluster tree
   * splits along coordinate axes, so its approximation is not rotation covariant (a similar copy
   * measured 1e-4 apart on the remeshed horse): the gradient transfer takes the exact rows */
  in.far_theta = b->keep_for_gradient ? 0.0 : t->options.far_field;
  in.fit_positions = b->src->rest_positions;
  pair_progress pp = {&t->options, b->k, t->pair_count};
  in.progress = t->options.progress ? pair_progress_fn : NULL;
  in.progress_user = &pp;
  p->flags = sat_malloc(p->troi_count);
  if (!p->flags) return sat_fail_oom(err, "transfer");
  if (b->keep_for_gradient) {
    p->abs_sum = sat_malloc(p->troi_count * sizeof(double));
    if (!p->abs_sum) return sat_fail_oom(err, "transfer");
    in.abs_sum_out = p->abs_sum;
  }
  sat_weights_stats stats;
  memset(&stats, 0, sizeof stats);
  sat_status st = sat_weights_build(&in, &p->W, p->flags, &stats, err);
  if (st != SAT_OK) return st;
  p->fallback_rows = stats.keep_centroid_rows + stats.shepard_rows;
  p->rejected_rows = stats.rejected_rows;
  return SAT_OK;
}

/* A2-A5 for pair k: ROIs, map and weights, each step timed into its stage. */
static sat_status bind_pair(sat_transfer *t, size_t k, const sat_pair *desc, const sat_source *src,
                            const sat_adjacency *sadj, const sat_adjacency *tadj, double *l_all, double *foot_all,
                            double spacing, sat_error *err) {
  pair_bind b;
  memset(&b, 0, sizeof b);
  b.t = t;
  b.k = k;
  b.desc = desc;
  b.src = src;
  b.l_all = l_all;
  b.foot_all = foot_all;
  b.spacing = spacing;
  b.keep_for_gradient = t->options.transfer == SAT_TRANSFER_GRADIENT && t->tri_count > 0;
  b.mvc_anchor = b.keep_for_gradient && t->options.gradient_anchor == SAT_ANCHOR_MVC;
  double t0 = sat_now();
  sat_status st = pair_source_roi(&b, sadj, err);
  if (st == SAT_OK) st = pair_target_roi(&b, tadj, err);
  if (st == SAT_OK) st = pair_roi_triangles(&b, err);
  if (st != SAT_OK) goto cleanup;
  t->info.seconds[SAT_STAGE_ROI] += sat_now() - t0;
  t0 = sat_now();
  if ((st = pair_map(&b, err)) != SAT_OK) goto cleanup;
  t->info.seconds[SAT_STAGE_MAPPING] += sat_now() - t0;
  if (!b.keep_for_gradient || b.mvc_anchor) {
    t0 = sat_now();
    if ((st = pair_weights(&b, err)) != SAT_OK) goto cleanup;
    t->info.seconds[SAT_STAGE_WEIGHTS] += sat_now() - t0;
  }
  if (b.keep_for_gradient) {
    /* the gradient transfer: its source region, map and scale (timed as the mapping); with the
     * surface anchor no MVC rows */
    t0 = sat_now();
    if ((st = gradient_region(&b, err)) != SAT_OK || (!b.mvc_anchor && (st = no_weights(&b, err)) != SAT_OK))
      goto cleanup;
    t->info.seconds[SAT_STAGE_MAPPING] += sat_now() - t0;
    t->pairs[k].mapped = b.mapped;
    b.mapped = NULL;
  }
cleanup:
  pair_bind_free(&b);
  return st;
}

/* A6: per-vertex cover lists (SPEC §3.7), with the extrapolation guard's rejected rows dropped
 * wherever another ROI covers the vertex normally. */
static sat_status build_cover(sat_transfer *t, sat_error *err) {
  sat_cover *c = &t->cover;
  const size_t n = t->n;
  c->vertex_count = n;
  c->ptr = sat_calloc(n + 1, sizeof(size_t));
  size_t *good = sat_calloc(n, sizeof(size_t));
  if (!c->ptr || !good) {
    sat_free(good);
    return sat_fail_oom(err, "align");
  }
  for (size_t k = 0; k < t->pair_count; k++) {
    const pair_state *p = &t->pairs[k];
    for (size_t r = 0; r < p->troi_count; r++)
      if (!(p->flags[r] & SAT_ROW_REJECTED)) good[p->troi[r]]++;
  }
  /* count the entries that are kept */
  for (size_t k = 0; k < t->pair_count; k++) {
    const pair_state *p = &t->pairs[k];
    for (size_t r = 0; r < p->troi_count; r++) {
      const int32_t v = p->troi[r];
      if (!(p->flags[r] & SAT_ROW_REJECTED) || good[v] == 0) c->ptr[v + 1]++;
    }
  }
  for (size_t v = 0; v < n; v++) c->ptr[v + 1] += c->ptr[v];
  const size_t total = c->ptr[n];
  c->part = sat_malloc((total ? total : 1) * sizeof(int32_t));
  c->row = sat_malloc((total ? total : 1) * sizeof(int32_t));
  c->omega = sat_malloc((total ? total : 1) * sizeof(double));
  size_t *fill = sat_malloc((n ? n : 1) * sizeof(size_t));
  if (!c->part || !c->row || !c->omega || !fill) {
    sat_free(good);
    sat_free(fill);
    return sat_fail_oom(err, "align");
  }
  memcpy(fill, c->ptr, n * sizeof(size_t));
  for (size_t k = 0; k < t->pair_count; k++) {
    const pair_state *p = &t->pairs[k];
    for (size_t r = 0; r < p->troi_count; r++) {
      const int32_t v = p->troi[r];
      if ((p->flags[r] & SAT_ROW_REJECTED) && good[v] != 0) continue;
      const size_t e = fill[v]++;
      c->part[e] = (int32_t)k;
      c->row[e] = (int32_t)r;
      c->omega[e] = p->weight * p->wvertex[r] * p->fade[r]; /* omega_ik = w_sketch,k W_i (SPEC §3.7) */
    }
  }
  t->covered = 0;
  for (size_t v = 0; v < n; v++)
    if (c->ptr[v + 1] > c->ptr[v]) t->covered++;
  sat_free(good);
  sat_free(fill);
  return SAT_OK;
}

/* A6: rest areas (alignment order) and boundary rows of every part (SPEC §4, §8). */
static sat_status build_parts(sat_transfer *t, const sat_adjacency *tadj, const sat_kdtree *tree, double spacing,
                              sat_error *err) {
  const size_t n = t->n;
  sat_status st = SAT_OK;
  double *area = sat_malloc(n * sizeof(double));
  int32_t *nn = sat_malloc(9 * sizeof(int32_t));
  double *nd = sat_malloc(9 * sizeof(double));
  if (!area || !nn || !nd) {
    st = sat_fail_oom(err, "align");
    goto cleanup;
  }
  if (t->tri_count) {
    sat_mesh m = {t->X, n, t->tris, t->tri_count};
    sat_vertex_areas(&m, area);
  } else {
    /* point cloud: a disk holding about 8 points, A_i = pi d_8(i)^2 / 8 (SPEC §8) */
    for (size_t v = 0; v < n; v++) {
      size_t got = sat_kdtree_knn(tree, t->X + 3 * v, 9, nn, nd);
      const double d8 = got ? sqrt(nd[got - 1]) : 0.0;
      area[v] = 3.14159265358979323846 * d8 * d8 / 8.0;
    }
  }
  for (size_t k = 0; k < t->pair_count; k++) {
    pair_state *p = &t->pairs[k];
    sat_part *part = &t->parts[k];
    part->count = p->troi_count;
    part->vertex = p->troi;
    part->V = sat_malloc(3 * p->troi_count * sizeof(double));
    p->boundary = sat_malloc(p->troi_count * sizeof(int32_t));
    if (!part->V || !p->boundary) {
      st = sat_fail_oom(err, "align");
      goto cleanup;
    }
    double a = 0.0;
    size_t nb = 0;
    for (size_t r = 0; r < p->troi_count; r++) {
      const int32_t v = p->troi[r];
      a += area[v];
      int on_boundary = 0;
      if (tadj) {
        for (size_t e = tadj->ptr[v]; e < tadj->ptr[v + 1] && !on_boundary; e++)
          if (!p->tmask[tadj->col[e]]) on_boundary = 1;
      } else {
        /* point cloud: one of the 8 nearest neighbours, or a point within 2h, lies outside T_k */
        size_t got = sat_kdtree_knn(tree, t->X + 3 * (size_t)v, 9, nn, nd);
        for (size_t i = 0; i < got && !on_boundary; i++)
          if (!p->tmask[nn[i]] || (nd[i] < 4.0 * spacing * spacing && !p->tmask[nn[i]])) on_boundary = 1;
      }
      if (on_boundary) p->boundary[nb++] = (int32_t)r;
    }
    p->area = a;
    part->area = a;
    part->boundary = p->boundary;
    part->boundary_count = nb;
    sat_part_rest_stats(part, t->X);
  }
  sat_align_order(t->parts, t->pair_count, t->order);
  for (size_t q = 0; q < t->pair_count; q++) t->pairs[t->order[q]].order = q;
cleanup:
  sat_free(area);
  sat_free(nn);
  sat_free(nd);
  return st;
}

/* A pair's energy weight, or the global one where the pair's is negative (sat_options_check has
 * made the global ones non-negative). */
static double pick(double pair_value, double global_value) { return pair_value >= 0.0 ? pair_value : global_value; }

/* A7: per-vertex energy weights (SPEC §5.2, T8) and the smoother (assembly + factorization once). */
static sat_status build_smoother(sat_transfer *t, const sat_pair *pairs, const sat_mesh *target, double spacing,
                                 sat_error *err) {
  const size_t n = t->n;
  sat_status st = SAT_OK;
  double *w = sat_calloc(4 * n, sizeof(double));
  double *sum = sat_calloc(n, sizeof(double));
  double *wv = sat_calloc(n, sizeof(double));
  if (!w || !sum || !wv) {
    st = sat_fail_oom(err, "smooth");
    goto cleanup;
  }
  const sat_smoothing *g = &t->options.smoothing;
  const double gdef[4] = {g->smooth, g->rigid, g->length, g->data};
  for (size_t k = 0; k < t->pair_count; k++) {
    const pair_state *p = &t->pairs[k];
    const sat_smoothing *ps = &pairs[k].smoothing;
    const double pw[4] = {pick(ps->smooth, g->smooth), pick(ps->rigid, g->rigid), pick(ps->length, g->length),
                          pick(ps->data, g->data)};
    for (size_t r = 0; r < p->troi_count; r++) {
      const size_t v = (size_t)p->troi[r];
      for (int z = 0; z < 4; z++) w[4 * v + z] += p->weight * pw[z];
      wv[v] += p->weight * p->wvertex[r];
      sum[v] += p->weight;
    }
  }
  double *ws = sat_malloc(4 * n * sizeof(double));
  if (!ws) {
    st = sat_fail_oom(err, "smooth");
    goto cleanup;
  }
  for (size_t v = 0; v < n; v++) {
    double bar[4], W = 1.0;
    if (sum[v] > 0.0) {
      for (int z = 0; z < 4; z++) bar[z] = w[4 * v + z] / sum[v];
      W = wv[v] / sum[v];
    } else {
      for (int z = 0; z < 4; z++) bar[z] = gdef[z];
    }
    /* T8: W multiplies w^s and w^r only */
    ws[v] = bar[0] * W;
    ws[n + v] = bar[1] * W;
    ws[2 * n + v] = bar[2];
    ws[3 * n + v] = bar[3];
  }
  sat_smooth_input in;
  memset(&in, 0, sizeof in);
  in.rest = target;
  in.w_smooth = ws;
  in.w_rigid = ws + n;
  in.w_length = ws + 2 * n;
  in.w_data = ws + 3 * n;
  /* l = 0.5 h plus the 1-ring: as good a seam as 2 h on real meshes, whose uneven edges give 2 h
   * neighbourhoods of 50-400 vertices, at a third of the cost (docs/smoothing.md) */
  in.radius = t->options.neighbourhood_radius > 0.0 ? t->options.neighbourhood_radius : 0.5 * spacing;
  in.weighting = t->options.weighting;
  in.el_rotated = t->options.el_rotated;
  in.force_rotation = t->options.force_rotation;
  in.solver = t->options.solver;
  in.threads = sat_thread_count(t->options.threads);
  /* the smoother reads the target, these weights and the options: the previous one when all match */
  sat_digest *key = &t->smoother_key;
  sat_digest_init(key, KEY_SMOOTHER);
  sat_digest_digest(key, &t->options_key);
  sat_digest_digest(key, &t->target_key);
  sat_digest_bytes(key, ws, 4 * n * sizeof(double));
  sat_digest_double(key, in.radius);
  sat_digest_size(key, (size_t)in.threads);
  if (t->previous && t->previous->smoother && sat_digest_equal(&t->previous->smoother_key, key)) {
    t->smoother = t->previous->smoother;
    t->smoother_borrowed = 1;
    t->reuse.factor_reused = 1;
  } else {
    st = sat_smoother_create(&in, &t->smoother, err);
  }
  sat_free(ws);
cleanup:
  sat_free(w);
  sat_free(sum);
  sat_free(wv);
  return st;
}

/* Regions "split": the target graph and the geodesic split between all target sketches; per source
 * its graph and the split between the sketches of the pairs that use it (regions.c). */
static sat_status build_splits(sat_transfer *t, const sat_source *sources, const sat_kdtree *tree, sat_error *err) {
  const sat_options *o = &t->options;
  sat_status st = SAT_OK;
  sat_split_stroke *strokes = sat_malloc(t->pair_count * sizeof *strokes);
  t->blend = sat_calloc(t->n, sizeof *t->blend);
  t->ssplit = sat_calloc(t->source_count, sizeof *t->ssplit);
  t->slot = sat_calloc(t->pair_count, sizeof *t->slot);
  if (!strokes || !t->blend || !t->ssplit || !t->slot) {
    sat_free(strokes);
    return sat_fail_oom(err, "regions");
  }
  splits_digest(t);
  if (take_splits(t)) {
    sat_free(strokes);
    return SAT_OK;
  }
  const sat_mesh tm = {t->X, t->n, t->tri_count ? t->tris : NULL, t->tri_count};
  st = sat_graph_build(&tm, tree, &t->graph, err);
  for (size_t k = 0; k < t->pair_count && st == SAT_OK; k++) {
    const pair_state *p = &t->pairs[k];
    const double b = (p->blend >= 0.0 ? p->blend : o->region_blend) * p->length[1];
    strokes[k].line = pair_line(p, 1);
    strokes[k].band = b;
    strokes[k].extent = b;
  }
  if (st == SAT_OK) st = sat_split_compute(&t->graph, t->X, tree, strokes, t->pair_count, &t->tsplit, err);
  for (size_t s = 0; s < t->source_count && st == SAT_OK; s++) {
    size_t m = 0;
    for (size_t k = 0; k < t->pair_count; k++) {
      const pair_state *p = &t->pairs[k];
      if (p->source != s) continue;
      const double f = p->blend >= 0.0 ? p->blend : o->region_blend;
      t->slot[k] = m;
      strokes[m].line = pair_line(p, 0);
      strokes[m].band = f * p->length[0];
      /* a hair above the band even with no margin, so that the source keeps its margin-zone members */
      strokes[m].extent = (f + o->region_margin) * p->length[0] * (1.0 + 1e-12) + 1e-300;
      m++;
    }
    if (m == 0) continue;
    const sat_mesh sm = {sources[s].rest_positions, sources[s].vertex_count, sources[s].triangles,
                         sources[s].triangle_count};
    sat_graph g;
    sat_kdtree *stree = NULL;
    st = sat_kdtree_create(sm.positions, sm.vertex_count, &stree, err);
    if (st == SAT_OK) st = sat_graph_build(&sm, stree, &g, err);
    if (st == SAT_OK) {
      /* a 2D source's bipyramid (SPEC §7.3) has no surface to split along: every contour vertex is two
       * edges from every other through an apex, and a share of the contour makes an open strip of a
       * cage that is closed as a whole; such a source keeps the paper's ROI (measured on
       * examples/horse-2d: the split source raised the worst error from 47 % to 58 %) */
      size_t widest = 0;
      for (size_t v = 0; v < g.n; v++)
        if (g.ptr[v + 1] - g.ptr[v] > widest) widest = g.ptr[v + 1] - g.ptr[v];
      /* (an apex joins a third of the vertices; 16 keeps small closed meshes such as an octahedron split) */
      if (widest < 16 || 3 * widest <= g.n)
        st = sat_split_compute(&g, sm.positions, stree, strokes, m, &t->ssplit[s], err);
      sat_graph_free(&g);
    }
    sat_kdtree_free(stree);
  }
  sat_free(strokes);
  return st;
}

/* Fill: uncovered target vertices follow their covered neighbours (regions.c), when options.fill
 * resolves to FOLLOW and some vertex is uncovered. */
static sat_status build_fill(sat_transfer *t, const sat_kdtree *tree, sat_error *err) {
  const sat_fill_rule rule = t->options.fill != SAT_FILL_AUTO ? t->options.fill
                             : t->options.regions == SAT_REGIONS_SPLIT ? SAT_FILL_FOLLOW : SAT_FILL_REST;
  const int gradient_rest = rule == SAT_FILL_REST && t->options.transfer == SAT_TRANSFER_GRADIENT && t->tri_count;
  if (rule != SAT_FILL_FOLLOW && !gradient_rest) return SAT_OK;
  sat_status st = SAT_OK;
  if (t->graph.n == 0) {
    const sat_mesh tm = {t->X, t->n, t->tri_count ? t->tris : NULL, t->tri_count};
    st = sat_graph_build(&tm, tree, &t->graph, err);
    if (st != SAT_OK) return st;
  }
  if (gradient_rest) {
    /* fill "rest" keeps every uncovered vertex at rest (SPEC §3.7), as the MVC path does; the
     * gradient solve places every vertex, so the uncovered ones are put back at rest after it. Not
     * only a component no region reaches (the demo's cart box, which took its nearest pair's
     * gradients and turned with it) but also the uncovered part of one a region reaches: the demo's
     * shafts, whose far ends lie in a leg's region, swung with the leg as a whole (8 vertices beside
     * the box moved 1.00 m) where the MVC path keeps all but those ends still (#14) */
    for (size_t v = 0; v < t->n; v++) t->still_count += t->cover.ptr[v + 1] == t->cover.ptr[v];
    if (t->still_count) {
      t->still = sat_malloc(t->still_count * sizeof *t->still);
      if (!t->still) return sat_fail_oom(err, "regions");
      size_t m = 0;
      for (size_t v = 0; v < t->n; v++)
        if (t->cover.ptr[v + 1] == t->cover.ptr[v]) t->still[m++] = (int32_t)v;
    }
    return SAT_OK;
  }
  t->info.component_count = t->graph.component_count;
  if (t->covered == t->n) return SAT_OK;
  uint8_t *covered = sat_malloc(t->n);
  if (!covered) return sat_fail_oom(err, "regions");
  for (size_t v = 0; v < t->n; v++) covered[v] = t->cover.ptr[v + 1] > t->cover.ptr[v];
  st = sat_fill_create(&t->graph, t->X, covered, &t->fill, err);
  sat_free(covered);
  if (st != SAT_OK) return st;
  const sat_fill_stats *fs = sat_fill_get_stats(t->fill);
  t->info.followed_vertex_count = fs->harmonic_vertices;
  t->info.rigid_component_count = fs->rigid_components;
  t->info.rigid_vertex_count = fs->rigid_vertices;
  return SAT_OK;
}

/* Reliability of one MVC row for the gradient transfer's MVC anchor: 0 for a fallback or rejected
 * row, 1 for a convex one (sum |lambda| = 1), falling as 1 / (sum |lambda|)^2 beyond. */
static double row_reliability(uint8_t flags, double abs_sum) {
  if (flags & (SAT_ROW_KEEP_CENTROID | SAT_ROW_SHEPARD | SAT_ROW_REJECTED)) return 0.0;
  if (!(abs_sum > 1.0)) return 1.0;
  return 1.0 / (abs_sum * abs_sum);
}

/* A7 of the gradient transfer: per pair and target vertex the cover's omega, the key scale and (MVC
 * anchor) the row's reliability, then the gradient stage (correspondences, operator, factorization
 * once). */
static sat_status build_gradient(sat_transfer *t, const sat_mesh *target, double spacing, sat_error *err) {
  const size_t n = t->n, K = t->pair_count;
  sat_status st = SAT_OK;
  double *omega = sat_calloc(K * n, sizeof(double));
  double *motion = sat_calloc(K * n, sizeof(double));
  double *rel = t->surface_anchor ? NULL : sat_calloc(K * n, sizeof(double));
  sat_gradient_pair *gp = sat_calloc(K, sizeof(sat_gradient_pair));
  if (!omega || !motion || (!t->surface_anchor && !rel) || !gp) {
    st = sat_fail_oom(err, "gradient");
    goto cleanup;
  }
  for (size_t v = 0; v < n; v++)
    for (size_t e = t->cover.ptr[v]; e < t->cover.ptr[v + 1]; e++) {
      const size_t k = (size_t)t->cover.part[e], r = (size_t)t->cover.row[e];
      const pair_state *p = &t->pairs[k];
      omega[k * n + v] = t->cover.omega[e];
      motion[k * n + v] = p->kappa[r] / (p->length[1] / p->length[0]); /* the key scale s (SPEC §2.6) */
      if (rel) rel[k * n + v] = row_reliability(p->flags[r], p->abs_sum[r]);
    }
  for (size_t k = 0; k < K; k++) {
    const pair_state *p = &t->pairs[k];
    gp[k].source = p->source;
    gp[k].source_rest = t->source_rest[p->source];
    gp[k].mapped = p->mapped;
    gp[k].triangles = p->roi_tris;
    gp[k].triangle_count = p->roi_tri_count;
    gp[k].rotation = p->rot_vertex ? NULL : p->rotation;
    gp[k].rot_vertex = p->rot_vertex;
    gp[k].scale = p->s0;
    gp[k].length_ratio = p->length[1] / p->length[0];
    if (t->ssplit && t->ssplit[p->source].label) {
      gp[k].source_label = t->ssplit[p->source].label;
      gp[k].slot = (int32_t)t->slot[k];
    }
  }
  sat_gradient_input in;
  memset(&in, 0, sizeof in);
  in.rest = target;
  in.pairs = gp;
  in.pair_count = K;
  in.pair_weight = omega;
  in.pair_motion = motion;
  in.row_reliability = rel;
  in.spacing = spacing;
  in.data_weight = t->options.gradient_data;
  in.data_floor = t->options.gradient_floor;
  in.anchor = t->options.gradient_anchor;
  in.sigma = t->options.gradient_sigma;
  in.normal_cos = GRADIENT_NORMAL_COS;
  in.uncovered_rest = t->still_count > 0; /* fill "rest" (build_fill) */
  in.solver = t->options.solver;
  in.threads = t->threads;
  in.previous = t->previous ? t->previous->gradient : NULL; /* its pairs' searches (read only) */
  st = sat_gradient_create(&in, &t->gradient, err);
  if (st == SAT_OK) t->reuse.gradient_reused = sat_gradient_reused(t->gradient);
  if (st == SAT_OK && sat_gradient_factor_reused(t->gradient)) t->reuse.factor_reused = 1;
cleanup:
  sat_free(omega);
  sat_free(motion);
  sat_free(rel);
  sat_free(gp);
  return st;
}

/* Everything sat_transfer_create checks before it allocates anything; fills *r_options. */
static sat_status check_inputs(const sat_mesh *target, const sat_source *sources, size_t source_count,
                               const sat_pair *pairs, size_t pair_count, const sat_options *options,
                               sat_options *r_options, sat_error *err) {
  if (source_count == 0)
    return sat_fail(err, SAT_ERROR_ARGUMENT, "transfer", -1, "a transfer needs at least one source, got 0");
  if (pair_count == 0)
    return sat_fail(err, SAT_ERROR_ARGUMENT, "transfer", -1, "a transfer needs at least one sketch pair, got 0");
  if (target->vertex_count == 0)
    return sat_fail(err, SAT_ERROR_ARGUMENT, "transfer", -1, "the target has no vertices");
  if (target->vertex_count > (size_t)INT32_MAX / 4)
    return sat_fail(err, SAT_ERROR_ARGUMENT, "transfer", -1, "the target has %zu vertices, more than the %d supported",
                    target->vertex_count, INT32_MAX / 4);
  if (!target->triangles && target->vertex_count < 4)
    return sat_fail(err, SAT_ERROR_GEOMETRY, "transfer", -1, "a point-cloud target needs at least 4 points, got %zu",
                    target->vertex_count);
  if (options) *r_options = *options;
  else sat_options_defaults(r_options);
  sat_status st = sat_options_check(r_options, err);
  if (st != SAT_OK) return st;
  st = sat_mesh_validate(target, "target", err);
  if (st != SAT_OK) return st;
  for (size_t s = 0; s < source_count; s++) {
    char name[32];
    snprintf(name, sizeof name, "source %zu", s);
    sat_mesh m = {sources[s].rest_positions, sources[s].vertex_count, sources[s].triangles, sources[s].triangle_count};
    if (!m.positions || m.vertex_count == 0)
      return sat_fail(err, SAT_ERROR_ARGUMENT, "transfer", (long)s, "source %zu has no vertices", s);
    if (!m.triangles || m.triangle_count == 0)
      return sat_fail(err, SAT_ERROR_GEOMETRY, "transfer", (long)s,
                      "source %zu has no triangles: a source must be a triangle mesh (its MVC cage)", s);
    if (m.vertex_count > (size_t)INT32_MAX / 4)
      return sat_fail(err, SAT_ERROR_ARGUMENT, "transfer", (long)s, "source %zu has %zu vertices, too many", s,
                      m.vertex_count);
    st = sat_mesh_validate(&m, name, err);
    if (st != SAT_OK) return st;
  }
  for (size_t k = 0; k < pair_count; k++) {
    st = check_pair(&pairs[k], k, source_count, err);
    if (st != SAT_OK) return st;
  }
  return SAT_OK;
}

/* What the bind uses and drops: pickers, adjacencies, the kd-tree, per-vertex scratch, spacings. */
typedef struct bind_scratch {
  const sat_source *sources;
  const sat_pair *pairs;
  sat_mesh tmesh;             /* the target as copied into the transfer */
  double tspacing;            /* the target's mean edge length h */
  double *sspacing;           /* per source */
  sat_picker *tpicker;
  sat_picker **spickers;      /* per source, only for projected sketches */
  sat_adjacency tadj;
  int have_tadj;
  sat_adjacency *sadj;        /* per source (roi_connected) */
  sat_kdtree *tree;           /* target points: point clouds and regions "split" */
  double *l_all, *foot_all;   /* per vertex of the largest mesh */
} bind_scratch;

static void bind_scratch_free(bind_scratch *b, size_t source_count) {
  sat_picker_free(b->tpicker);
  if (b->spickers)
    for (size_t s = 0; s < source_count; s++) sat_picker_free(b->spickers[s]);
  sat_free(b->spickers);
  if (b->sadj)
    for (size_t s = 0; s < source_count; s++) sat_adjacency_free(&b->sadj[s]);
  sat_free(b->sadj);
  if (b->have_tadj) sat_adjacency_free(&b->tadj);
  sat_kdtree_free(b->tree);
  sat_free(b->l_all);
  sat_free(b->foot_all);
  sat_free(b->sspacing);
}

static sat_status bind_cancelled(sat_error *err) {
  return sat_fail(err, SAT_ERROR_CANCELLED, "transfer", -1, "the bind was cancelled");
}

/* The transfer's own copies of the target and the sources' rest frames, and its per-frame buffers. */
static sat_status transfer_alloc(sat_transfer *t, const sat_mesh *target, bind_scratch *b, sat_error *err) {
  const size_t source_count = t->source_count, pair_count = t->pair_count;
  t->X = sat_malloc(3 * t->n * sizeof(double));
  t->tris = sat_malloc((3 * t->tri_count + 1) * sizeof(int32_t));
  t->source_vertex_count = sat_calloc(source_count, sizeof(size_t));
  t->source_rest = sat_calloc(source_count, sizeof(double *));
  t->source_dP = sat_calloc(source_count, sizeof(double *));
  t->pairs = sat_calloc(pair_count, sizeof(pair_state));
  t->parts = sat_calloc(pair_count, sizeof(sat_part));
  t->order = sat_calloc(pair_count, sizeof(size_t));
  t->align_scratch = sat_calloc(pair_count, 1);
  t->vnew = sat_malloc(3 * t->n * sizeof(double));
  t->result = sat_malloc(3 * t->n * sizeof(double));
  b->spickers = sat_calloc(source_count, sizeof(sat_picker *));
  b->sadj = sat_calloc(source_count, sizeof(sat_adjacency));
  b->sspacing = sat_calloc(source_count, sizeof(double));
  if (!t->X || !t->tris || !t->source_vertex_count || !t->source_rest || !t->source_dP || !t->pairs || !t->parts ||
      !t->order || !t->align_scratch || !t->vnew || !t->result || !b->spickers || !b->sadj || !b->sspacing)
    return sat_fail_oom(err, "transfer");
  memcpy(t->X, target->positions, 3 * t->n * sizeof(double));
  if (t->tri_count) memcpy(t->tris, target->triangles, 3 * t->tri_count * sizeof(int32_t));
  size_t max_vertices = t->n;
  for (size_t s = 0; s < source_count; s++) {
    const size_t sn = b->sources[s].vertex_count;
    t->source_vertex_count[s] = sn;
    t->source_rest[s] = sat_malloc(3 * sn * sizeof(double));
    t->source_dP[s] = sat_malloc(3 * sn * sizeof(double));
    if (!t->source_rest[s] || !t->source_dP[s]) return sat_fail_oom(err, "transfer");
    memcpy(t->source_rest[s], b->sources[s].rest_positions, 3 * sn * sizeof(double));
    if (sn > max_vertices) max_vertices = sn;
  }
  b->l_all = sat_malloc(max_vertices * sizeof(double));
  b->foot_all = sat_malloc(3 * max_vertices * sizeof(double));
  if (!b->l_all || !b->foot_all) return sat_fail_oom(err, "transfer");
  b->tmesh = (sat_mesh){t->X, t->n, t->tri_count ? t->tris : NULL, t->tri_count};
  return rebind_digests(t, b->sources, err);
}

/* A1: the sketches of every pair. Pickers (BVH / splats) only for the meshes whose sketches are
 * projected; the sketches are resampled at each mesh's mean edge length. */
static sat_status bind_sketches(sat_transfer *t, bind_scratch *b, sat_error *err) {
  const sat_source *sources = b->sources;
  sat_status st = sat_mesh_spacing(&b->tmesh, &b->tspacing, err);
  if (st != SAT_OK) return st;
  if (!(b->tspacing > 0.0))
    return sat_fail(err, SAT_ERROR_GEOMETRY, "transfer", -1, "the target's mean edge length is %g; is it degenerate?",
                    b->tspacing);
  for (size_t s = 0; s < t->source_count; s++) {
    const sat_mesh m = {sources[s].rest_positions, sources[s].vertex_count, sources[s].triangles,
                        sources[s].triangle_count};
    st = sat_mesh_spacing(&m, &b->sspacing[s], err);
    if (st != SAT_OK) return st;
    if (!(b->sspacing[s] > 0.0))
      return sat_fail(err, SAT_ERROR_GEOMETRY, "transfer", (long)s,
                      "source %zu has mean edge length %g; is it degenerate?", s, b->sspacing[s]);
  }
  for (size_t k = 0; k < t->pair_count; k++) {
    const sat_pair *d = &b->pairs[k];
    pair_state *p = &t->pairs[k];
    p->source = d->source;
    p->weight = d->weight;
    p->blend = d->blend;
    for (int w = 0; w < 2; w++) { /* the raw sketch on its mesh, with the options (rebind.c) */
      sat_digest_init(&p->sketch_key[w], KEY_SKETCH + (uint64_t)w);
      sat_digest_digest(&p->sketch_key[w], &t->options_key);
      sat_digest_digest(&p->sketch_key[w], w ? &t->target_key : &t->source_key[d->source]);
      sat_digest_sketch(&p->sketch_key[w], w ? &d->target_sketch : &d->source_sketch);
    }
    const int taken_s = take_sketch(t, p, 0), taken_t = take_sketch(t, p, 1);
    if (taken_s < 0 || taken_t < 0) return sat_fail_oom(err, "sketch");
    if (!taken_s && d->source_sketch.mode != SAT_SKETCH_AS_IS && !b->spickers[d->source]) {
      const sat_mesh m = {sources[d->source].rest_positions, sources[d->source].vertex_count,
                          sources[d->source].triangles, sources[d->source].triangle_count};
      st = sat_picker_create(&m, &b->spickers[d->source], err);
      if (st != SAT_OK) return st;
    }
    if (!taken_t && d->target_sketch.mode != SAT_SKETCH_AS_IS && !b->tpicker) {
      st = sat_picker_create(&b->tmesh, &b->tpicker, err);
      if (st != SAT_OK) return st;
    }
    if (!taken_s) {
      st = process_sketch(p, k, 0, &d->source_sketch, b->spickers[d->source], b->sspacing[d->source], err);
      if (st != SAT_OK) return st;
    }
    if (!taken_t) {
      st = process_sketch(p, k, 1, &d->target_sketch, b->tpicker, b->tspacing, err);
      if (st != SAT_OK) return st;
    }
  }
  return SAT_OK;
}

/* Adjacency for connected ROIs and boundaries; a kd-tree for point clouds and for seeding the
 * strokes of regions "split"; then the split itself. */
static sat_status bind_neighbourhoods(sat_transfer *t, bind_scratch *b, sat_error *err) {
  const sat_options *opt = &t->options;
  double ta = sat_now();
  sat_status st = SAT_OK;
  if (t->tri_count) {
    st = sat_adjacency_build(&b->tmesh, &b->tadj, err);
    if (st != SAT_OK) return st;
    b->have_tadj = 1;
    if (opt->regions == SAT_REGIONS_SPLIT) st = sat_kdtree_create(t->X, t->n, &b->tree, err);
    if (st != SAT_OK) return st;
  } else {
    st = sat_kdtree_create(t->X, t->n, &b->tree, err);
    if (st != SAT_OK) return st;
  }
  if (opt->roi_connected) {
    for (size_t s = 0; s < t->source_count; s++) {
      const sat_source *src = &b->sources[s];
      const sat_mesh m = {src->rest_positions, src->vertex_count, src->triangles, src->triangle_count};
      st = sat_adjacency_build(&m, &b->sadj[s], err);
      if (st != SAT_OK) return st;
    }
  }
  t->info.seconds[SAT_STAGE_ROI] += sat_now() - ta;
  if (opt->regions == SAT_REGIONS_SPLIT) {
    ta = sat_now();
    st = build_splits(t, b->sources, b->tree, err);
    if (st != SAT_OK) return st;
    t->info.seconds[SAT_STAGE_REGIONS] += sat_now() - ta;
  }
  return SAT_OK;
}

/* A2–A5 per pair, with the weight counts summed. */
static sat_status bind_pairs(sat_transfer *t, bind_scratch *b, sat_error *err) {
  for (size_t k = 0; k < t->pair_count; k++) {
    const size_t s = b->pairs[k].source;
    pair_digest(t, k, &b->pairs[k]);
    const int taken = take_pair(t, k, b->sources[s].vertex_count);
    if (taken < 0) return sat_fail_oom(err, "transfer");
    sat_status st = taken ? SAT_OK
                          : bind_pair(t, k, &b->pairs[k], &b->sources[s], t->options.roi_connected ? &b->sadj[s] : NULL,
                                      b->have_tadj ? &b->tadj : NULL, b->l_all, b->foot_all, b->tspacing, err);
    if (st != SAT_OK) return st;
    t->weight_nnz += t->pairs[k].W.ptr[t->pairs[k].W.rows];
    if (t->pairs[k].W.far_ptr) t->weight_far += t->pairs[k].W.far_ptr[t->pairs[k].W.rows];
    t->info.fallback_rows += t->pairs[k].fallback_rows;
    t->info.rejected_rows += t->pairs[k].rejected_rows;
    if (progress(&t->options, "weights", (double)(k + 1) / (double)t->pair_count)) return bind_cancelled(err);
  }
  return SAT_OK;
}

/* A6: parts, alignment boundaries and the cover; the fill of uncovered vertices. */
static sat_status bind_setup(sat_transfer *t, bind_scratch *b, sat_error *err) {
  double ta = sat_now();
  sat_status st = build_parts(t, b->have_tadj ? &b->tadj : NULL, b->tree, b->tspacing, err);
  if (st == SAT_OK) st = build_cover(t, err);
  if (st != SAT_OK) return st;
  t->info.seconds[SAT_STAGE_SETUP] = sat_now() - ta;
  ta = sat_now();
  /* the gradient transfer carries a vertex no region covers on the nearest pairs' surfaces itself;
   * of the fill it uses the MVC anchor's positions and the rigid follow of a component no region
   * reaches (applied to its solved positions, finish_frame / gradient_frame) */
  st = build_fill(t, b->tree, err);
  if (st != SAT_OK) return st;
  t->info.seconds[SAT_STAGE_REGIONS] += sat_now() - ta;
  return SAT_OK;
}

/* A7: the gradient system or the smoothing matrix, factored once. */
static sat_status bind_factorize(sat_transfer *t, bind_scratch *b, sat_error *err) {
  const sat_options *opt = &t->options;
  const int gradient = opt->transfer == SAT_TRANSFER_GRADIENT && t->tri_count;
  if (!gradient && opt->solver == SAT_SOLVER_NONE) return SAT_OK;
  const double ta = sat_now();
  if (progress(opt, "factorize", 0.0)) return bind_cancelled(err);
  sat_status st;
  if (gradient) {
    /* the gradient stage borrows the target's triangles from t->tris, which lives as long */
    const sat_mesh own = {t->X, t->n, t->tris, t->tri_count};
    st = build_gradient(t, &own, b->tspacing, err);
    if (st != SAT_OK) return st;
    t->info.seconds[SAT_STAGE_FACTORIZE] = sat_now() - ta;
    t->info.matrix_nonzeros = sat_gradient_matrix_nonzeros(t->gradient);
    t->info.gradient_incompatible = sat_gradient_incompatible(t->gradient);
    t->info.gradient_uncovered = sat_gradient_uncovered(t->gradient);
    t->info.transfer = SAT_TRANSFER_GRADIENT;
  } else {
    st = build_smoother(t, b->pairs, &b->tmesh, b->tspacing, err);
    if (st != SAT_OK) return st;
    t->info.seconds[SAT_STAGE_FACTORIZE] = sat_now() - ta;
    t->info.matrix_nonzeros = sat_smoother_matrix_nonzeros(t->smoother);
    t->info.invalid_tetrahedra = sat_smoother_invalid_tetrahedra(t->smoother);
  }
  if (progress(opt, "factorize", 1.0)) return bind_cancelled(err);
  return SAT_OK;
}

static sat_status transfer_bind(sat_transfer *previous, const sat_mesh *target, const sat_source *sources,
                                size_t source_count, const sat_pair *pairs, size_t pair_count,
                                const sat_options *options, sat_transfer **r_transfer, sat_error *err) {
  sat_options opt;
  sat_status st = check_inputs(target, sources, source_count, pairs, pair_count, options, &opt, err);
  if (st != SAT_OK) return st;

  sat_transfer *t = sat_calloc(1, sizeof *t);
  if (!t) return sat_fail_oom(err, "transfer");
  bind_scratch b;
  memset(&b, 0, sizeof b);
  b.sources = sources;
  b.pairs = pairs;
  const double t0 = sat_now();
  t->options = opt;
  t->threads = sat_thread_count(opt.threads);
  t->surface_anchor = opt.transfer == SAT_TRANSFER_GRADIENT && opt.gradient_anchor != SAT_ANCHOR_MVC &&
                      target->triangles && target->triangle_count > 0;
  t->n = target->vertex_count;
  t->tri_count = target->triangles ? target->triangle_count : 0;
  t->source_count = source_count;
  t->pair_count = pair_count;
  if (previous) {
    t->previous = previous;
    t->taken = sat_calloc(previous->pair_count ? previous->pair_count : 1, 1);
    if (!t->taken) {
      st = sat_fail_oom(err, "transfer");
      goto fail;
    }
  }
  if ((st = transfer_alloc(t, target, &b, err)) != SAT_OK) goto fail;
  if ((st = bind_sketches(t, &b, err)) != SAT_OK) goto fail;
  t->info.seconds[SAT_STAGE_SKETCH] = sat_now() - t0;
  if (progress(&opt, "sketch", 1.0)) {
    st = bind_cancelled(err);
    goto fail;
  }
  if ((st = bind_neighbourhoods(t, &b, err)) != SAT_OK) goto fail;
  if ((st = bind_pairs(t, &b, err)) != SAT_OK) goto fail;
  if ((st = bind_setup(t, &b, err)) != SAT_OK) goto fail;
  if ((st = bind_factorize(t, &b, err)) != SAT_OK) goto fail;
  t->info.target_vertex_count = t->n;
  t->info.pair_count = pair_count;
  t->info.covered_vertex_count = t->covered;
  t->info.weight_nonzeros = t->weight_nnz;
  t->info.weight_far_entries = t->weight_far;
  if (previous) {
    rebind_commit(t);
    sat_transfer_free(previous);
  }
  goto done;

fail:
  sat_transfer_free(t); /* frees only what t owns: previous stays as it was */
  t = NULL;
done:
  bind_scratch_free(&b, source_count);
  *r_transfer = t;
  return st;
}

sat_status sat_transfer_create(const sat_mesh *target, const sat_source *sources, size_t source_count,
                               const sat_pair *pairs, size_t pair_count, const sat_options *options,
                               sat_transfer **r_transfer, sat_error *err) {
  sat_error_clear(err);
  if (r_transfer) *r_transfer = NULL;
  if (!target || !r_transfer || (!sources && source_count) || (!pairs && pair_count))
    return sat_fail(err, SAT_ERROR_ARGUMENT, "transfer", -1, "sat_transfer_create: a required pointer is NULL");
  return transfer_bind(NULL, target, sources, source_count, pairs, pair_count, options, r_transfer, err);
}

sat_status sat_transfer_rebind(sat_transfer *previous, const sat_mesh *target, const sat_source *sources,
                               size_t source_count, const sat_pair *pairs, size_t pair_count,
                               const sat_options *options, sat_transfer **r_transfer, sat_error *err) {
  sat_error_clear(err);
  if (r_transfer) *r_transfer = NULL;
  if (!target || !r_transfer || (!sources && source_count) || (!pairs && pair_count))
    return sat_fail(err, SAT_ERROR_ARGUMENT, "transfer", -1, "sat_transfer_rebind: a required pointer is NULL");
  return transfer_bind(previous, target, sources, source_count, pairs, pair_count, options, r_transfer, err);
}

sat_status sat_transfer_get_reuse(const sat_transfer *t, sat_reuse_info *r_info) {
  if (!t || !r_info) return SAT_ERROR_ARGUMENT;
  *r_info = t->reuse;
  return SAT_OK;
}

/* ------------------------------------------------------------------------------------------------
 * Per frame
 * --------------------------------------------------------------------------------------------- */

/* B3–B5 from the parts' V^(k): alignment, average, smoothing into t->result. Uncovered vertices
 * take their position from `base` (the rest pose for key frames, the blend for in-betweens). */
static sat_status finish_frame(sat_transfer *t, const double *base, sat_error *err) {
  double t0 = sat_now();
  sat_align_shifts(t->parts, t->pair_count, t->order, &t->cover, t->options.align, t->align_scratch);
  sat_average(t->parts, &t->cover, base, t->vnew);
  if (t->fill) {
    sat_status st = sat_fill_apply(t->fill, base, t->vnew, err);
    if (st != SAT_OK) return st;
  }
  t->info.seconds[SAT_STAGE_ALIGN] += sat_now() - t0;
  t0 = sat_now();
  if (t->gradient) {
    sat_status st = sat_gradient_solve(t->gradient, t->frame_sources, t->vnew, t->result, err);
    if (st != SAT_OK) return st;
    /* a component no region reaches: its triangles took the nearest pair's gradients, which turn it
     * with that pair; it follows its anchors' solved motion rigidly instead, as under MVC (#14) */
    if (t->fill) sat_fill_apply_rigid(t->fill, t->X, t->result);
    for (size_t i = 0; i < t->still_count; i++)
      memcpy(t->result + 3 * (size_t)t->still[i], t->X + 3 * (size_t)t->still[i], 3 * sizeof(double));
  } else if (t->smoother) {
    sat_status st = sat_smoother_solve(t->smoother, t->vnew, t->result, err);
    if (st != SAT_OK) return st;
  } else {
    memcpy(t->result, t->vnew, 3 * t->n * sizeof(double));
  }
  t->info.seconds[SAT_STAGE_SMOOTH] += sat_now() - t0;
  for (size_t i = 0; i < 3 * t->n; i++)
    if (!isfinite(t->result[i]))
      return sat_fail(err, SAT_ERROR_NUMERIC, "transfer", (long)(i / 3), "target vertex %zu came out as NaN or Inf",
                      i / 3);
  t->info.frames_evaluated++;
  return SAT_OK;
}

/* A key frame of the gradient transfer: the sources' positions are all it reads (no MVC rows, no
 * parts, no alignment: gradient.c carries the gradients and the surface positions itself). */
static sat_status gradient_frame(sat_transfer *t, const double *const *source_positions, double *r_positions,
                                 sat_error *err) {
  const double t0 = sat_now();
  sat_status st = sat_gradient_solve(t->gradient, source_positions, NULL, t->result, err);
  t->info.seconds[SAT_STAGE_SMOOTH] += sat_now() - t0;
  if (st != SAT_OK) return st;
  if (t->fill) sat_fill_apply_rigid(t->fill, t->X, t->result); /* as in finish_frame */
  for (size_t i = 0; i < t->still_count; i++)
    memcpy(t->result + 3 * (size_t)t->still[i], t->X + 3 * (size_t)t->still[i], 3 * sizeof(double));
  for (size_t i = 0; i < 3 * t->n; i++)
    if (!isfinite(t->result[i]))
      return sat_fail(err, SAT_ERROR_NUMERIC, "transfer", (long)(i / 3), "target vertex %zu came out as NaN or Inf",
                      i / 3);
  t->info.frames_evaluated++;
  memcpy(r_positions, t->result, 3 * t->n * sizeof(double));
  return SAT_OK;
}

/* Entries (weights, or 4 per far term) below which a second thread costs more than it saves. */
#define DEFORM_MIN_WORK 200000

/* Rows [begin, end) of the concatenation of all pairs' target ROIs. */
static void deform_range(void *user, size_t begin, size_t end, int thread) {
  (void)thread;
  sat_transfer *t = user;
  size_t base = 0;
  for (size_t k = 0; k < t->pair_count && base < end; k++) {
    const size_t count = t->parts[k].count;
    const size_t lo = begin > base ? begin - base : 0, hi = end - base < count ? end - base : count;
    if (lo < hi) {
      const pair_state *p = &t->pairs[k];
      sat_deform_rows(&t->parts[k], &p->W, p->frame_dP, t->X, p->kappa, t->options.eq51,
                      p->length[0] / p->length[1], lo, hi);
    }
    base += count;
  }
}

sat_status sat_transfer_frame(sat_transfer *t, const double *const *source_positions, double *r_positions,
                              sat_error *err) {
  sat_error_clear(err);
  if (!t || !source_positions || !r_positions)
    return sat_fail(err, SAT_ERROR_ARGUMENT, "transfer", -1, "sat_transfer_frame: a required pointer is NULL");
  double t0 = sat_now();
  /* B1: dP = P^f - P^0 */
  for (size_t s = 0; s < t->source_count; s++) {
    const double *P = source_positions[s];
    if (!P) return sat_fail(err, SAT_ERROR_ARGUMENT, "transfer", (long)s, "the positions of source %zu are missing", s);
    const double *P0 = t->source_rest[s];
    double *d = t->source_dP[s];
    const size_t m = 3 * t->source_vertex_count[s];
    for (size_t i = 0; i < m; i++) {
      if (!isfinite(P[i]))
        return sat_fail(err, SAT_ERROR_ARGUMENT, "transfer", (long)(i / 3),
                        "source %zu: vertex %zu of this frame is not a finite number", s, i / 3);
      d[i] = P[i] - P0[i];
    }
  }
  if (t->gradient && t->surface_anchor) {
    t->info.seconds[SAT_STAGE_DEFORM] += sat_now() - t0;
    return gradient_frame(t, source_positions, r_positions, err);
  }
  /* B2: per pair dV = W (R dP), (5.1), (5.2): the displacements each pair reads and its cluster
   * moments, then the rows of all pairs in one parallel loop, then the rotation R and (5.2) */
  size_t total_rows = 0;
  for (size_t k = 0; k < t->pair_count; k++) {
    pair_state *p = &t->pairs[k];
    const double *dP = t->source_dP[p->source];
    if (p->rot_vertex) {
      /* rmf: per-vertex rotation F_t F_s^T R of the displacement (SPEC §2.5) */
      for (size_t r = 0; r < p->sroi_count; r++) {
        const size_t v = (size_t)p->sroi[r];
        const double *Rv = p->rot_vertex + 9 * v, *x = dP + 3 * v;
        double *y = p->dP + 3 * v;
        for (int i = 0; i < 3; i++) y[i] = Rv[3 * i] * x[0] + Rv[3 * i + 1] * x[1] + Rv[3 * i + 2] * x[2];
      }
      dP = p->dP;
    }
    p->frame_dP = dP;
    sat_deform_moments(&p->W, dP);
    total_rows += t->parts[k].count;
  }
  {
    size_t work = 0;
    for (size_t k = 0; k < t->pair_count; k++)
      work += t->pairs[k].W.ptr[t->pairs[k].W.rows] + (t->pairs[k].W.far_ptr ? 4 * t->pairs[k].W.far_ptr[t->pairs[k].W.rows] : 0);
    sat_parallel_for(total_rows, work >= DEFORM_MIN_WORK ? t->threads : 1, deform_range, t);
  }
  for (size_t k = 0; k < t->pair_count; k++) {
    pair_state *p = &t->pairs[k];
    const double *R = p->rot_vertex ? NULL : p->rotation;
    if (R && !(R[0] == 1.0 && R[4] == 1.0 && R[8] == 1.0 && R[1] == 0.0 && R[2] == 0.0 && R[3] == 0.0 && R[5] == 0.0 &&
               R[6] == 0.0 && R[7] == 0.0)) {
      /* W (R dP) = R (W dP): rotate the displacement part of each row (V - X for the displacement
       * reading; for the literal reading the whole offset from C scales, so rotate dV the same way) */
      sat_part *part = &t->parts[k];
      for (size_t r = 0; r < part->count; r++) {
        const double *x = t->X + 3 * (size_t)part->vertex[r];
        double *v = part->V + 3 * r;
        double base[3], d[3];
        if (t->options.eq51 == SAT_EQ51_LITERAL) {
          const double kk = (p->length[0] / p->length[1]) * p->kappa[r];
          for (int c = 0; c < 3; c++) {
            base[c] = part->rest_center[c] + kk * (x[c] - part->rest_center[c]);
            d[c] = v[c] - base[c];
          }
        } else {
          for (int c = 0; c < 3; c++) {
            base[c] = x[c];
            d[c] = v[c] - x[c];
          }
        }
        for (int i = 0; i < 3; i++) v[i] = base[i] + R[3 * i] * d[0] + R[3 * i + 1] * d[1] + R[3 * i + 2] * d[2];
      }
    }
    /* (5.2) keeps an MVC part from shrinking; the gradient transfer does not shrink, and (5.2)'s
     * rescaling about the rest centroid would pull its placement term off a rigid motion */
    if (!t->gradient) sat_eq52_apply(&t->parts[k], t->options.eq52);
  }
  t->info.seconds[SAT_STAGE_DEFORM] += sat_now() - t0;
  t->frame_sources = source_positions;
  sat_status st = finish_frame(t, t->X, err);
  t->frame_sources = NULL;
  if (st != SAT_OK) return st;
  memcpy(r_positions, t->result, 3 * t->n * sizeof(double));
  return SAT_OK;
}

sat_status sat_transfer_inbetween(sat_transfer *t, const double *key_a, const double *key_b, double s,
                                  double *r_positions, sat_error *err) {
  sat_error_clear(err);
  if (!t || !key_a || !key_b || !r_positions)
    return sat_fail(err, SAT_ERROR_ARGUMENT, "interp", -1, "sat_transfer_inbetween: a required pointer is NULL");
  if (!(s >= 0.0 && s <= 1.0))
    return sat_fail(err, SAT_ERROR_ARGUMENT, "interp", -1, "the in-between parameter must lie in [0, 1], got %g", s);
  double t0 = sat_now();
  /* corrected eq. (12): a linear blend of the smoothed keys (SPEC §6) */
  double *blend = t->result; /* free until the smoother writes the result */
  sat_interp_linear(key_a, key_b, t->n, s, blend);
  for (size_t i = 0; i < 3 * t->n; i++)
    if (!isfinite(blend[i]))
      return sat_fail(err, SAT_ERROR_ARGUMENT, "interp", (long)(i / 3), "key frame vertex %zu is not a finite number",
                      i / 3);
  if (t->gradient) {
    /* gradient transfer: the keys are already integrated; an in-between has no source gradients of
     * its own, so it is the corrected eq. (12) blend itself */
    t->info.seconds[SAT_STAGE_INTERP] += sat_now() - t0;
    t->info.frames_evaluated++;
    memcpy(r_positions, blend, 3 * t->n * sizeof(double));
    return SAT_OK;
  }
  for (size_t k = 0; k < t->pair_count; k++) {
    sat_part *part = &t->parts[k];
    for (size_t r = 0; r < part->count; r++) memcpy(part->V + 3 * r, blend + 3 * (size_t)part->vertex[r], 3 * sizeof(double));
    sat_eq52_apply(part, t->options.eq52);
  }
  t->info.seconds[SAT_STAGE_INTERP] += sat_now() - t0;
  sat_status st = finish_frame(t, blend, err);
  if (st != SAT_OK) return st;
  memcpy(r_positions, t->result, 3 * t->n * sizeof(double));
  return SAT_OK;
}

/* ------------------------------------------------------------------------------------------------
 * Queries
 * --------------------------------------------------------------------------------------------- */

sat_status sat_transfer_get_info(const sat_transfer *t, sat_transfer_info *r_info) {
  if (!t || !r_info) return SAT_ERROR_ARGUMENT;
  *r_info = t->info;
  return SAT_OK;
}

sat_status sat_transfer_get_pair_info(const sat_transfer *t, size_t k, sat_pair_info *r) {
  if (!t || !r || k >= t->pair_count) return SAT_ERROR_ARGUMENT;
  const pair_state *p = &t->pairs[k];
  memset(r, 0, sizeof *r);
  r->source_roi_count = p->sroi_count;
  r->target_roi_count = p->troi_count;
  r->source_sketch_count = p->sketch_count[0];
  r->target_sketch_count = p->sketch_count[1];
  r->source_length = p->length[0];
  r->target_length = p->length[1];
  r->scale = p->s0;
  r->source_radius = p->radius[0];
  r->target_radius = p->radius[1];
  r->area = p->area;
  r->order = p->order;
  r->fallback_rows = p->fallback_rows;
  r->rejected_rows = p->rejected_rows;
  r->target_component = -1;
  if (t->tsplit.stroke_component && t->tsplit.stroke_component[k] >= 0) {
    r->target_component = t->tsplit.stroke_component[k];
    r->target_component_size = t->graph.component_size[t->tsplit.stroke_component[k]];
  }
  return SAT_OK;
}

sat_status sat_transfer_get_sketch(const sat_transfer *t, size_t k, int which, double *r_points, size_t max_points,
                                   size_t *r_count) {
  if (!t || !r_points || !r_count || k >= t->pair_count || (which != 0 && which != 1)) return SAT_ERROR_ARGUMENT;
  const pair_state *p = &t->pairs[k];
  if (max_points < p->sketch_count[which]) return SAT_ERROR_ARGUMENT;
  memcpy(r_points, p->sketch[which], 3 * p->sketch_count[which] * sizeof(double));
  *r_count = p->sketch_count[which];
  return SAT_OK;
}

sat_status sat_transfer_get_roi(const sat_transfer *t, size_t k, int which, uint8_t *r_mask) {
  if (!t || !r_mask || k >= t->pair_count || (which != 0 && which != 1)) return SAT_ERROR_ARGUMENT;
  const pair_state *p = &t->pairs[k];
  if (which) memcpy(r_mask, p->tmask, t->n);
  else memcpy(r_mask, p->smask, t->source_vertex_count[p->source]);
  return SAT_OK;
}

sat_status sat_transfer_get_mapped_source(const sat_transfer *t, size_t k, double *r_positions) {
  if (!t || !r_positions || k >= t->pair_count) return SAT_ERROR_ARGUMENT;
  const pair_state *p = &t->pairs[k];
  const size_t sn = t->source_vertex_count[p->source];
  const double *rest = t->source_rest[p->source];
  /* the feet as the bind had them: ROI members get exactly sat_polyline_nearest's foot (roi.c, regions.c) */
  double *l = sat_calloc(sn ? sn : 1, sizeof(double)), *foot = sat_calloc(3 * (sn ? sn : 1), sizeof(double));
  if (!l || !foot) {
    sat_free(l);
    sat_free(foot);
    return SAT_ERROR_OUT_OF_MEMORY;
  }
  sat_polyline sl = pair_line(p, 0), tl = pair_line(p, 1);
  for (size_t r = 0; r < p->sroi_count; r++) {
    const size_t v = (size_t)p->sroi[r];
    sat_foot f;
    sat_polyline_nearest(&sl, rest + 3 * v, &f);
    l[v] = f.l;
    memcpy(foot + 3 * v, f.foot, 3 * sizeof(double));
  }
  sat_error err;
  memset(&err, 0, sizeof err);
  sat_status st = sat_map_vertices(rest, p->sroi, p->sroi_count, l, foot, &sl, &tl, p->s0, p->rotation, t->options.map,
                                   r_positions, NULL, &err);
  sat_free(l);
  sat_free(foot);
  return st;
}

sat_status sat_transfer_get_component(const sat_transfer *t, size_t c, sat_component_info *r) {
  if (!t || !r || t->graph.n == 0 || c >= t->graph.component_count) return SAT_ERROR_ARGUMENT;
  memset(r, 0, sizeof *r);
  r->vertex_count = t->graph.component_size[c];
  r->first_vertex = t->n;
  for (size_t v = 0; v < t->n; v++) {
    if ((size_t)t->graph.component[v] != c) continue;
    if (r->first_vertex == t->n) r->first_vertex = v;
    if (t->cover.ptr[v + 1] > t->cover.ptr[v]) r->covered_count++;
  }
  r->follows = t->fill ? sat_fill_follows(t->fill, c) : -1;
  return SAT_OK;
}

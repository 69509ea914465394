/*
 * sat.h — Sketch Transfer core: the only public header.
 *
 * Implements "Sketch Based Multi-source 3D Animation Transfer" (Lu, Zhang, Ye, Journal of Image and
 * Graphics 13(5), 2008) as specified, typos fixed, in ../shared/SPEC.md (cited below as "SPEC §n").
 *
 * Conventions
 *  - Plain C11. Positions are double, xyz interleaved: `positions` of `vertex_count` vertices holds
 *    3 * vertex_count doubles. Vertex indices are int32_t, counts are size_t.
 *  - The caller allocates every output buffer; each function documents the size it needs.
 *  - Every fallible function returns a sat_status (0 = OK, negative = error) and, when `err` is not
 *    NULL, fills it with the stage, a sentence naming the problem and the number involved, and the
 *    offending index (or -1). The core never prints, never aborts and never leaves a partial result
 *    in a caller's buffer on failure (outputs are written only once the whole result is known).
 *  - Opaque handles are created by `sat_<noun>_create` and released by `sat_<noun>_free`, which
 *    accepts NULL.
 *  - No global state except the allocator hook (sat_set_allocator). Handles are not thread-safe;
 *    distinct handles may be used from distinct threads. The core uses worker threads internally
 *    (options.threads) and joins them before returning.
 */
#ifndef SAT_H
#define SAT_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define SAT_VERSION_MAJOR 0
#define SAT_VERSION_MINOR 1
#define SAT_VERSION_PATCH 0

/* ------------------------------------------------------------------------------------------------
 * Status and errors
 * --------------------------------------------------------------------------------------------- */

typedef enum sat_status {
  SAT_OK = 0,
  SAT_ERROR_ARGUMENT = -1,      /* a NULL pointer, a NaN/Inf coordinate, an index or count out of range */
  SAT_ERROR_OUT_OF_MEMORY = -2, /* an allocation failed; everything taken so far was released */
  SAT_ERROR_GEOMETRY = -3,      /* degenerate input: sketch too short, empty ROI, no triangles, ... */
  SAT_ERROR_SOLVER = -4,        /* the sparse factorization or solve failed (singular, not SPD) */
  SAT_ERROR_NUMERIC = -5,       /* a NaN or Inf appeared in a result */
  SAT_ERROR_CANCELLED = -6      /* the progress callback asked to stop */
} sat_status;

typedef struct sat_error {
  sat_status status;  /* same as the return value */
  const char *stage;  /* static string: "sketch", "roi", "mapping", "mvc", "weights", "deform", "align",
                         "smooth", "solver", "interp", "contour", "transfer", "alloc" */
  long index;         /* offending index (vertex, triangle, pair, point, ...), or -1 */
  char message[256];  /* one sentence, no trailing newline */
} sat_error;

/* Static, human-readable name of a status ("ok", "invalid argument", ...). */
const char *sat_status_string(sat_status status);

/* ------------------------------------------------------------------------------------------------
 * Allocator hook (for fault injection and host allocators)
 * --------------------------------------------------------------------------------------------- */

typedef struct sat_allocator {
  void *(*malloc_fn)(void *user, size_t size);              /* like malloc; may return NULL */
  void *(*realloc_fn)(void *user, void *ptr, size_t size);  /* like realloc; may return NULL */
  void (*free_fn)(void *user, void *ptr);                   /* like free; accepts NULL */
  void *user;
} sat_allocator;

/* Every allocation the core makes goes through this hook (SuiteSparse's own allocations included,
 * where the linked SuiteSparse allows it). NULL restores malloc/realloc/free. Not thread-safe: set it
 * before creating any handle and keep it until every handle is freed. */
void sat_set_allocator(const sat_allocator *allocator);

/* ------------------------------------------------------------------------------------------------
 * Meshes
 * --------------------------------------------------------------------------------------------- */

typedef struct sat_mesh {
  const double *positions;   /* vertex_count x 3 */
  size_t vertex_count;
  const int32_t *triangles;  /* triangle_count x 3 vertex indices, consistently oriented (counter-
                                clockwise seen from outside); NULL with triangle_count 0 = point cloud */
  size_t triangle_count;
} sat_mesh;

/* Checks a mesh: finite coordinates, indices in range, no triangle repeating a vertex.
 * Returns SAT_ERROR_ARGUMENT naming the first offending vertex or triangle. `what` names the mesh in
 * the message ("target", "source 2"). */
sat_status sat_mesh_validate(const sat_mesh *mesh, const char *what, sat_error *err);

/* ------------------------------------------------------------------------------------------------
 * Sketches (SPEC §2.1–2.3)
 * --------------------------------------------------------------------------------------------- */

typedef enum sat_sketch_mode {
  SAT_SKETCH_AS_IS = 0,   /* points are already on or inside the mesh */
  SAT_SKETCH_SURFACE = 1, /* each point moves to the first hit of a ray along `view` through it */
  SAT_SKETCH_INSIDE = 2   /* each point moves to the midpoint of the first two hits */
} sat_sketch_mode;

typedef struct sat_sketch {
  const double *points;   /* point_count x 3, raw stroke samples in the mesh's coordinates */
  size_t point_count;
  sat_sketch_mode mode;
  double view[3];         /* projection direction (from the eye into the scene) for SURFACE/INSIDE;
                             the ray through point p is p + t*view, t in (-inf, inf) */
  const double *origins;  /* optional point_count x 3 per-point eye positions (perspective picking);
                             when set, the ray of point p starts at origins[p] toward p; else NULL */
} sat_sketch;

/* Largest number of points a processed sketch may have (SPEC §2.2: N = clamp(L/h + 1, 8, 2048)). */
#define SAT_SKETCH_MAX_POINTS 2048

/* ------------------------------------------------------------------------------------------------
 * The transfer: bind once (sketches, ROIs, mapping, weights, factorization), then evaluate frames.
 * --------------------------------------------------------------------------------------------- */

typedef struct sat_plane {
  double point[3];
  double normal[3];       /* need not be unit; must be non-zero */
} sat_plane;

/* A value keyed along the raw target sketch (SPEC §2.6): piecewise linear in normalized arc length
 * between keys, constant beyond the first and last. */
typedef struct sat_key {
  double at;              /* normalized arc length along the raw target sketch, in [0, 1] */
  double weight;          /* W (> 0) */
  double scale;           /* s (> 0) */
} sat_key;

/* Smoothing energy weights (SPEC §5.2): W^S, W^R, W^L, W^d. In a pair, a negative component means
 * "use the global value" (options.smoothing, whose defaults are in the option schema). */
typedef struct sat_smoothing {
  double smooth;
  double rigid;
  double length;
  double data;
} sat_smoothing;

typedef struct sat_source {
  const double *rest_positions; /* vertex_count x 3: the first key frame (f = 0) */
  size_t vertex_count;
  const int32_t *triangles;     /* triangle_count x 3; a source must be a triangle mesh (MVC cage) */
  size_t triangle_count;
} sat_source;

typedef struct sat_pair {
  size_t source;                 /* index into the sources array */
  sat_sketch source_sketch;      /* on the source's rest frame */
  sat_sketch target_sketch;      /* on the target */
  double source_radius;          /* ROI distance threshold d_k; <= 0: 0.25 x processed sketch length
                                    (regions "split": <= 0 means no radius, > 0 cuts the region) */
  double target_radius;
  const sat_plane *source_planes; /* separating planes (SPEC §2.4); may be NULL with count 0 */
  size_t source_plane_count;
  const sat_plane *target_planes;
  size_t target_plane_count;
  double weight;                 /* w_sketch (> 0), default 1 */
  double scale;                  /* s0; <= 0: automatic from PCA boxes (options.scale_rule) */
  double rotation[9];            /* R, row-major, applied to source offsets and displacements; default I */
  const sat_key *keys;           /* W and s along the target sketch; NULL/0: W = s = 1 */
  size_t key_count;
  sat_smoothing smoothing;       /* per-pair energy weights; negative components: global */
  double blend;                  /* regions "split": blend band width as a fraction of each sketch's
                                    length; negative (sat_pair_defaults): options.region_blend */
} sat_pair;

typedef enum sat_hole_rule {
  SAT_HOLE_PAPER = 0,          /* virtual vertex at infinity (mu = 0) + safeguard, SPEC §3.2 (DEFAULT) */
  SAT_HOLE_KEEP_CENTROID = 1   /* hole centroid as a real vertex moving with its loop (OPTION) */
} sat_hole_rule;

typedef enum sat_map_rule {
  SAT_MAP_PAPER = 0,           /* translation along the sketches, global R (DEFAULT) */
  SAT_MAP_RMF = 1              /* rotation-minimizing frames along both sketches (OPTION) */
} sat_map_rule;

typedef enum sat_scale_rule {
  SAT_SCALE_CUBE_ROOT = 0,     /* (Vol_t / Vol_s)^(1/3) (DEFAULT, SPEC T4) */
  SAT_SCALE_LITERAL = 1,       /* Vol_t / Vol_s */
  SAT_SCALE_CROSS = 2          /* sqrt of the minor-axes area ratio */
} sat_scale_rule;

typedef enum sat_eq51_rule {
  SAT_EQ51_DISPLACEMENT = 0,   /* V = X + (L_t/L_s) s dV (DEFAULT, SPEC T5) */
  SAT_EQ51_LITERAL = 1         /* V = C + (L_s/L_t) s (X + dV - C) */
} sat_eq51_rule;

typedef enum sat_eq52_rule {
  SAT_EQ52_OFF = 0,
  SAT_EQ52_REST_CENTER = 1,    /* scale about the rest centroid C (DEFAULT, literal) */
  SAT_EQ52_DEFORMED_CENTER = 2 /* scale about the deformed centroid */
} sat_eq52_rule;

typedef enum sat_align_rule {
  SAT_ALIGN_OFF = 0,
  SAT_ALIGN_PAPER = 1,         /* smallest ROI first, translations (the paper's, SPEC §4) */
  SAT_ALIGN_COVERED_ONLY = 2,  /* average the offset over covered boundary vertices only */
  SAT_ALIGN_ANCHOR_FIRST = 3   /* breadth-first from the largest ROI over the overlap graph (default) */
} sat_align_rule;

typedef enum sat_solver {
  SAT_SOLVER_NONE = 0,         /* no smoothing: output is V^new */
  SAT_SOLVER_UMFPACK = 1,      /* LU, the paper's solver */
  SAT_SOLVER_CHOLMOD = 2       /* Cholesky (SPD when every data weight is positive) */
} sat_solver;

typedef enum sat_weighting {
  SAT_WEIGHTING_LITERAL = 0,   /* weights inside the norms, as the paper writes them */
  SAT_WEIGHTING_NORMALIZED = 1 /* weights on the squared norms, target scaled to unit diagonal */
} sat_weighting;

typedef enum sat_region_rule {
  SAT_REGIONS_RADIUS = 0,      /* distance threshold + planes, the paper's ROIs (SPEC §2.4) */
  SAT_REGIONS_SPLIT = 1        /* geodesic Voronoi split between the strokes of each mesh, with a blend
                                  band; radius and planes cut it further when given (issue #14) */
} sat_region_rule;

typedef enum sat_fill_rule {
  SAT_FILL_AUTO = 0,           /* FOLLOW with regions "split", REST with "radius" */
  SAT_FILL_REST = 1,           /* uncovered target vertices keep their rest position (SPEC §3.7) */
  SAT_FILL_FOLLOW = 2          /* they follow their covered neighbours: harmonic extension of the
                                  displacements; a component with no covered vertex moves rigidly
                                  with the nearest covered one */
} sat_fill_rule;
typedef enum sat_transfer_rule {
  SAT_TRANSFER_MVC = 0,        /* the paper: MVC displacements, (5.1)/(5.2), alignment, average, smoothing */
  SAT_TRANSFER_GRADIENT = 1    /* beyond the paper (SPEC §11.1): source deformation gradients carried through the
                                  sketch map and integrated by a factor-once Poisson system, with a data term on
                                  the MVC positions weighted by their reliability; triangle-mesh targets only
                                  (a point cloud keeps the MVC path: sat_transfer_info.transfer says which ran) */
} sat_transfer_rule;
typedef enum sat_gradient_anchor {
  SAT_ANCHOR_MVC = 0,          /* the gradient transfer's placement term on the MVC positions (each row's
                                  reliability): the MVC weight rows are computed as on the paper's path */
  SAT_ANCHOR_SURFACE = 1,      /* on the surface-carried positions only: no MVC row is computed */
  SAT_ANCHOR_FIT = 2           /* on a skinning-like guess: per pair, least-squares affine fits of the mapped
                                  source region's motion (the whole region and overlapping patches of it),
                                  blended at each target vertex's closest point; no MVC row is computed */
} sat_gradient_anchor;

/* Progress: called from the calling thread with a stage name and a fraction in [0, 1]. Return
 * non-zero to cancel; the operation then fails with SAT_ERROR_CANCELLED and frees what it took. */
typedef int (*sat_progress_fn)(void *user, const char *stage, double fraction);

/* The ranges, defaults and documentation of these fields are the option schema's (options.c). */
typedef struct sat_options {
  double window;               /* local window r as a fraction of the target sketch length (0.18);
                                  0: the whole ROI */
  sat_hole_rule hole;
  sat_map_rule map;
  sat_scale_rule scale_rule;
  sat_eq51_rule eq51;
  sat_eq52_rule eq52;
  sat_align_rule align;
  double rho_min;              /* safeguard of the paper's hole rule (0.1), SPEC §3.2 */
  double extrapolation_limit;  /* reject a weight row when sum |lambda| exceeds this (5), SPEC §3.2 */
  int roi_connected;           /* keep only the ROI components touching the sketch (0) */
  int falloff;                 /* 0: the paper's constant multi-ROI weight omega = w_sketch W;
                                  1 (default, measured better): omega also fades as (1 - (d/r)^2)^2
                                  with the distance d to the target sketch, r the target radius, so
                                  overlapping parts blend smoothly instead of switching at ROI borders */
  double far_field;            /* far-field compression of the weights (not in the paper): a cluster of
                                  source vertices whose radius is at most far_field times its distance
                                  from a target vertex enters that vertex's row as one affine term
                                  instead of a weight per vertex (exact for affine motion of the
                                  cluster). 0: the exact matrix. Default 0.25 (docs/benchmarks.md) */
  sat_solver solver;
  sat_weighting weighting;
  sat_smoothing smoothing;     /* global energy weights (>= 0) */
  double neighbourhood_radius; /* l of SPEC §5.1; 0: 0.5 x mean edge length (mesh) or 6-NN distance
                                  (cloud), plus the 1-ring on meshes (SPEC's 2 h: measured slower, no
                                  better on real meshes; docs/smoothing.md) */
  int el_rotated;              /* E_l against rotated rest edges (OPTION, SPEC §5.2) */
  int force_rotation;          /* polar factor always a rotation (OPTION, SPEC §5.3) */
  int threads;                 /* worker threads; 0: one per core */
  sat_region_rule regions;     /* how a pair's regions are found (default SAT_REGIONS_SPLIT, measured
                                  better: docs/quality.md; SAT_REGIONS_RADIUS is the paper's) */
  double region_blend;         /* split: blend band width, fraction of each sketch's length (0.1) */
  double region_margin;        /* split: a source region reaches this fraction of its sketch's length
                                  beyond its blend band, so its MVC cage covers the border of its
                                  target region (0: the band already does, measured) */
  sat_fill_rule fill;          /* uncovered target vertices (SAT_FILL_AUTO) */
  sat_transfer_rule transfer;  /* which transfer runs (SAT_TRANSFER_GRADIENT; a point cloud runs MVC) */
  /* SAT_TRANSFER_GRADIENT only (docs/algorithm.md): with a the vertex area and h the mean edge
   * length, a target vertex within about gradient_sigma h of a pair's mapped source surface, where that
   * pair's target coincides with its source, is pulled toward its surface-carried position with weight
   * gradient_data exp(-(d / (gradient_sigma h))^2) a / h^2, and every vertex toward its MVC position
   * with weight gradient_floor r a / h^2 (r: its rows' reliability, 0 for rejected or fallback rows),
   * or with gradient_anchor SAT_ANCHOR_SURFACE toward its surface-carried position with weight
   * gradient_floor a / h^2, and then no MVC row is computed (sat_transfer_info.weight_nonzeros 0).
   * The solver is CHOLMOD unless options.solver is UMFPACK; the smoothing weights, eq52 and far_field
   * are not used. */
  double gradient_data;
  double gradient_floor;
  double gradient_sigma;
  sat_gradient_anchor gradient_anchor; /* what gradient_floor pulls toward (SAT_ANCHOR_MVC) */
  sat_progress_fn progress;    /* may be NULL */
  void *progress_user;
} sat_options;

/* Fills the defaults from the option schema (sat_option_schema): the paper's method (the DEFAULT
 * column of SPEC), except where measurement on real data chose better (docs/smoothing.md): CHOLMOD,
 * normalized smoothing weights, l = 0.5 h, falloff blending and anchor-first alignment. */
void sat_options_defaults(sat_options *options);

/* ------------------------------------------------------------------------------------------------
 * The option schema: one row per option, the single place that defines its name, type, default,
 * range or choices, unit and documentation. sat_options_defaults and sat_options_check read it; the
 * Python module exports it (_sat.options_schema()), and the job-file reader, the add-on's properties
 * and UI and the tables in docs/ are derived from that export. docs/architecture.md says how to add
 * an option.
 * --------------------------------------------------------------------------------------------- */

typedef enum sat_option_type {
  SAT_OPTION_NUMBER = 0,   /* double field; finite */
  SAT_OPTION_INTEGER = 1,  /* int field */
  SAT_OPTION_BOOLEAN = 2,  /* int field, 0 or 1 */
  SAT_OPTION_CHOICE = 3    /* int-sized enum field, one of `choices` */
} sat_option_type;

enum {
  SAT_OPTION_MIN_OPEN = 1u << 0, /* the range excludes `min` */
  SAT_OPTION_MAX_OPEN = 1u << 1, /* the range excludes `max` */
  SAT_OPTION_AUTO = 1u << 2      /* a job may write null or "auto" for `auto_value` (a number option) */
};

typedef struct sat_option_choice {
  const char *name;        /* the job-file string */
  int value;               /* the enum value stored in sat_options */
  const char *label;       /* short title for user interfaces */
  const char *doc;         /* one line */
} sat_option_choice;

typedef struct sat_option_spec {
  const char *name;        /* job-file key; "group.member" for a member of an object option ("smoothing.data") */
  sat_option_type type;
  size_t offset;           /* offsetof(sat_options, the field) */
  double default_value;    /* number, integer, boolean (0/1) or the choice's enum value */
  double min, max;         /* number and integer range; -HUGE_VAL / HUGE_VAL: unbounded */
  unsigned flags;          /* SAT_OPTION_MIN_OPEN | SAT_OPTION_MAX_OPEN | SAT_OPTION_AUTO */
  double auto_value;       /* with SAT_OPTION_AUTO: the stored value that means "automatic" */
  const sat_option_choice *choices; /* SAT_OPTION_CHOICE: terminated by a NULL name */
  const char *true_choice; /* a choice option that also takes true / false: the choices they mean */
  const char *false_choice;
  const char *unit;        /* "" when the value has none */
  const char *label;       /* short title for user interfaces */
  const char *doc;         /* one line: what it does */
  const char *section;     /* "general", "smoothing" or "advanced" (user interfaces group by it) */
  const char *since;       /* job format version that introduced it: "1", or "1 (YYYY-MM-DD)" for an
                              optional field added to format 1 later (docs/job-format.md) */
} sat_option_spec;

/* The schema rows, in documentation order; *r_count receives their number. Static data. */
const sat_option_spec *sat_option_schema(size_t *r_count);

/* Checks every option against its schema row (type, range, choice) and the rules across options.
 * The message starts with the option's name as a job file writes it: "options.rho_min: expected a
 * number in [0, 1), got 1". sat_transfer_create calls it. */
sat_status sat_options_check(const sat_options *options, sat_error *err);

/* Fills a pair with defaults: source 0, no sketches, radii auto, no planes, weight 1, scale auto,
 * rotation I, no keys, smoothing from the options. The caller then sets the sketches. */
void sat_pair_defaults(sat_pair *pair);

typedef struct sat_transfer sat_transfer;

/* Binds a target to its sources through sketch pairs: processes the sketches, builds the ROIs, maps
 * each source ROI onto its target sketch, computes the windowed MVC weights, the alignment order and
 * boundaries, and (unless options->solver is SAT_SOLVER_NONE) assembles and factors the smoothing
 * matrix once. All inputs are copied; the caller may free them afterwards.
 * target: mesh or point cloud. sources: source_count meshes (rest frames). pairs: pair_count >= 1.
 * options: NULL for defaults. r_transfer: receives the handle, or NULL on failure. */
sat_status sat_transfer_create(const sat_mesh *target, const sat_source *sources, size_t source_count,
                               const sat_pair *pairs, size_t pair_count, const sat_options *options,
                               sat_transfer **r_transfer, sat_error *err);

/* Binds like sat_transfer_create, reusing what `previous` (a transfer of the same or an earlier
 * description) computed wherever a stage's inputs are unchanged: a pair's processed sketches; the
 * regions "split" of every mesh (when no stroke, blend or mesh changed); a pair's regions, map and
 * weights (when its sketches, its share of the split, its radii, planes, scale, rotation and keys,
 * both meshes and the options are the same: a change of another pair, or of this pair's weight or
 * smoothing weights, keeps them); and the factored smoothing matrix (when every energy weight is the
 * same). A stage is reused only when a digest of everything it reads matches (rebind.c), so the
 * result is bit for bit the transfer sat_transfer_create makes from the same inputs.
 * On success previous has been freed (what was reused moved into *r_transfer): do not use it again.
 * On failure (including a cancel) previous is unchanged and still valid. previous may be NULL
 * (then this is sat_transfer_create). Do not call anything on previous while this runs. */
sat_status sat_transfer_rebind(sat_transfer *previous, const sat_mesh *target, const sat_source *sources,
                               size_t source_count, const sat_pair *pairs, size_t pair_count,
                               const sat_options *options, sat_transfer **r_transfer, sat_error *err);

/* What a bind took from its previous transfer (all 0 for sat_transfer_create). */
typedef struct sat_reuse_info {
  size_t sketches_reused;      /* processed sketches taken (two per pair) */
  size_t pairs_reused;         /* pairs whose regions, map and weights were taken */
  int regions_reused;          /* the regions "split" of every mesh were taken */
  int factor_reused;           /* the factored smoothing matrix (or the gradient system's) was taken */
  size_t gradient_reused;      /* gradient transfer: pairs whose correspondence searches were taken (those
                                  of their target triangles and vertices whose question is the same) */
} sat_reuse_info;

sat_status sat_transfer_get_reuse(const sat_transfer *transfer, sat_reuse_info *r_info);

void sat_transfer_free(sat_transfer *transfer);

/* Evaluates one key frame (SPEC §1 B1–B5). source_positions[s] holds source s's vertex_count x 3
 * positions at this frame (same vertex order as its rest frame). r_positions: target vertex_count x 3. */
sat_status sat_transfer_frame(sat_transfer *transfer, const double *const *source_positions,
                              double *r_positions, sat_error *err);

/* Evaluates an in-between at parameter t in [0, 1] between two smoothed key frames key_a and key_b
 * (target vertex_count x 3 each), by the corrected eq. (12) followed by (5.2), alignment, averaging
 * and smoothing with the same factorization (SPEC §6). r_positions: target vertex_count x 3. */
sat_status sat_transfer_inbetween(sat_transfer *transfer, const double *key_a, const double *key_b,
                                  double t, double *r_positions, sat_error *err);

/* Pipeline stages, for timings. */
typedef enum sat_stage {
  SAT_STAGE_SKETCH = 0,  /* bind: projection, smoothing, resampling */
  SAT_STAGE_ROI,         /* bind: ROIs, per-vertex l, W, s */
  SAT_STAGE_MAPPING,     /* bind: PCA scale, mapped source positions */
  SAT_STAGE_WEIGHTS,     /* bind: windowed MVC weights (CSR) */
  SAT_STAGE_SETUP,       /* bind: alignment order, boundaries, smoothing neighbourhoods, assembly */
  SAT_STAGE_FACTORIZE,   /* bind: sparse factorization */
  SAT_STAGE_DEFORM,      /* per frame: dV = W R dP, (5.1), (5.2) */
  SAT_STAGE_ALIGN,       /* per frame: alignment and multi-ROI average */
  SAT_STAGE_SMOOTH,      /* per frame: polar decompositions, right-hand side, back-solves */
  SAT_STAGE_INTERP,      /* per in-between: eq. (12) */
  SAT_STAGE_REGIONS,     /* bind: surface distances, split, fill factorization (regions "split") */
  SAT_STAGE_COUNT
} sat_stage;

/* Static name of a stage ("sketch", "roi", ...). */
const char *sat_stage_name(sat_stage stage);

typedef struct sat_transfer_info {
  size_t target_vertex_count;
  size_t pair_count;
  size_t covered_vertex_count;   /* target vertices in at least one ROI */
  size_t weight_nonzeros;        /* total nnz of all W_k (near entries, one weight each) */
  size_t weight_far_entries;     /* far-field entries of all W_k (four numbers each; 0 when off) */
  size_t fallback_rows;          /* rows that used keep-centroid or Shepard weights (safeguard) */
  size_t rejected_rows;          /* rows rejected by the extrapolation guard */
  size_t matrix_nonzeros;        /* nnz of the smoothing normal matrix (0 without smoothing) */
  size_t invalid_tetrahedra;     /* tetrahedra dropped by the degeneracy test */
  size_t frames_evaluated;       /* key frames + in-betweens since creation */
  size_t component_count;        /* connected components of the target (0 when not computed: regions
                                    "radius" without fill) */
  size_t followed_vertex_count;  /* uncovered vertices that follow their neighbours (fill FOLLOW) */
  size_t rigid_component_count;  /* components no region reaches, moved rigidly (fill FOLLOW) */
  size_t rigid_vertex_count;     /* their vertices */
  sat_transfer_rule transfer;    /* the transfer that runs (a point cloud runs SAT_TRANSFER_MVC) */
  size_t gradient_incompatible;  /* gradient: target triangles whose correspondence has no compatible normal */
  size_t gradient_uncovered;     /* gradient: target triangles no pair covers (the nearest pair's gradient) */
  double seconds[SAT_STAGE_COUNT]; /* wall-clock seconds spent per stage (per-frame stages summed) */
} sat_transfer_info;

sat_status sat_transfer_get_info(const sat_transfer *transfer, sat_transfer_info *r_info);

typedef struct sat_pair_info {
  size_t source_roi_count;       /* |S_k| */
  size_t target_roi_count;       /* |T_k| */
  size_t source_sketch_count;    /* processed sketch points */
  size_t target_sketch_count;
  double source_length;          /* L^s_k */
  double target_length;          /* L^t_k */
  double scale;                  /* s0 used */
  double source_radius;          /* d_k used */
  double target_radius;
  double area;                   /* rest area of T_k (alignment order) */
  size_t order;                  /* position in the alignment order, 0 = largest (anchor) */
  size_t fallback_rows;
  size_t rejected_rows;
  long target_component;         /* regions "split": the target component the stroke lies on (-1 otherwise) */
  size_t target_component_size;  /* its vertex count (0 otherwise) */
} sat_pair_info;

sat_status sat_transfer_get_pair_info(const sat_transfer *transfer, size_t pair, sat_pair_info *r_info);

/* One connected component of the target (components are numbered in the order of their lowest
 * vertex; their count is sat_transfer_info.component_count). */
typedef struct sat_component_info {
  size_t vertex_count;
  size_t first_vertex;           /* its lowest vertex index */
  size_t covered_count;          /* vertices some region covers */
  long follows;                  /* a component no region reaches: the component it follows rigidly;
                                    -1 otherwise */
} sat_component_info;

sat_status sat_transfer_get_component(const sat_transfer *transfer, size_t component, sat_component_info *r_info);

/* Copies pair `pair`'s processed sketch (which = 0: source, 1: target) into r_points (room for
 * max_points x 3 doubles; SAT_SKETCH_MAX_POINTS always suffices) and its count into r_count. */
sat_status sat_transfer_get_sketch(const sat_transfer *transfer, size_t pair, int which,
                                   double *r_points, size_t max_points, size_t *r_count);

/* Writes pair `pair`'s ROI membership (which = 0: source ROI over the source's vertices, 1: target
 * ROI over the target's vertices) as 0/1 bytes; r_mask has room for that mesh's vertex_count. */
sat_status sat_transfer_get_roi(const sat_transfer *transfer, size_t pair, int which, uint8_t *r_mask);

/* Writes pair `pair`'s source ROI at rest mapped into target space, P^ = A^t(l) + s0 R (P - foot)
 * (SPEC §2.5), the positions the target's weights were computed against: 3 doubles per source ROI
 * vertex, in increasing source vertex order (r_positions has room for 3 x source_roi_count). It is
 * recomputed from what the bind kept (sketches, scale, rotation, map rule), not stored. */
sat_status sat_transfer_get_mapped_source(const sat_transfer *transfer, size_t pair, double *r_positions);

/* ------------------------------------------------------------------------------------------------
 * 2D sources (SPEC §7)
 * --------------------------------------------------------------------------------------------- */

/* Traces the outer contour of the largest 4-connected foreground region of a binary image by
 * marching squares with sub-pixel placement (foreground = value >= threshold). pixels: width x height
 * bytes, row-major, y down. r_points: room for max_points x 2 doubles (x, y in pixels); r_count
 * receives the number of contour points; the contour is closed implicitly (last joins first).
 * Returns SAT_ERROR_GEOMETRY when the image has no foreground, SAT_ERROR_ARGUMENT when max_points
 * is too small (the message gives the count needed). */
sat_status sat_contour_trace(const uint8_t *pixels, size_t width, size_t height, uint8_t threshold,
                             double *r_points, size_t max_points, size_t *r_count, sat_error *err);

/* Brings frame_count closed 2D contours into correspondence (SPEC §7.1–7.2): rotates each so that
 * its marker vertex is first, makes every frame's orientation match frame 0's (counter-clockwise is
 * then enforced for the whole sequence), and resamples frame f at frame 0's normalized arc-length
 * parameters. contours: the concatenated contours, x y pairs; counts[f]: points of frame f (>= 3);
 * markers[f]: marker index in frame f. r_points: frame_count x counts[0] x 2 doubles. */
sat_status sat_contour_correspond(const double *contours, const size_t *counts, const size_t *markers,
                                  size_t frame_count, double *r_points, sat_error *err);

/* Builds the closed bipyramid control mesh of one corresponded contour frame (SPEC §7.3): vertices
 * q_0..q_{n-1} lifted to z = 0, then the top apex T = g + h n and the bottom apex B = g - h n, g the
 * contour centroid. r_positions: (n + 2) x 3; r_triangles: 2n x 3 (outward for a counter-clockwise
 * contour). h > 0 is the apex height (see SPEC §7.4 for the default). */
sat_status sat_contour_bipyramid(const double *points, size_t n, double h, double *r_positions,
                                 int32_t *r_triangles, sat_error *err);

#ifdef __cplusplus
}
#endif

#endif /* SAT_H */

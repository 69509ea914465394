/*
 * options.c — the option schema: every option of sat_options defined once (name, type, default,
 * range or choices, unit, one-line doc, since which job format), and the two functions that read
 * it in C: sat_options_defaults and sat_options_check.
 *
 * Everything else derives from these rows: the Python module parses and exports them
 * (_sat.options_schema), the engine and the job-file reader validate through the module, the add-on
 * builds its properties and Options panel from the export, and scripts/option_tables.py writes the
 * option tables of docs/. Adding an option = its sat_options field (sat.h), its row here, and its use.
 */
#include "sat_internal.h"

#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <string.h>

/* Choice fields are C enums written through an int (options.c reads and writes them generically). */
_Static_assert(sizeof(sat_hole_rule) == sizeof(int), "enum options are int-sized");
_Static_assert(sizeof(sat_map_rule) == sizeof(int), "enum options are int-sized");
_Static_assert(sizeof(sat_scale_rule) == sizeof(int), "enum options are int-sized");
_Static_assert(sizeof(sat_eq51_rule) == sizeof(int), "enum options are int-sized");
_Static_assert(sizeof(sat_eq52_rule) == sizeof(int), "enum options are int-sized");
_Static_assert(sizeof(sat_align_rule) == sizeof(int), "enum options are int-sized");
_Static_assert(sizeof(sat_solver) == sizeof(int), "enum options are int-sized");
_Static_assert(sizeof(sat_weighting) == sizeof(int), "enum options are int-sized");
_Static_assert(sizeof(sat_region_rule) == sizeof(int), "enum options are int-sized");
_Static_assert(sizeof(sat_fill_rule) == sizeof(int), "enum options are int-sized");
_Static_assert(sizeof(sat_transfer_rule) == sizeof(int), "enum options are int-sized");
_Static_assert(sizeof(sat_gradient_anchor) == sizeof(int), "enum options are int-sized");

static const sat_option_choice HOLE_CHOICES[] = {
    {"paper", SAT_HOLE_PAPER, "Paper", "Virtual vertex at infinity with a safeguard (SPEC §3.2)"},
    {"keep-centroid", SAT_HOLE_KEEP_CENTROID, "Keep Centroid",
     "Hole centroid as a real vertex moving with its loop (exact for rigid motion)"},
    {NULL, 0, NULL, NULL}};

static const sat_option_choice MAP_CHOICES[] = {
    {"paper", SAT_MAP_PAPER, "Paper", "Translate offsets along the sketches, with the pair's rotation"},
    {"rmf", SAT_MAP_RMF, "Rotation-Minimizing Frames", "Turn offsets with frames that follow both sketches"},
    {NULL, 0, NULL, NULL}};

static const sat_option_choice SCALE_CHOICES[] = {
    {"cube-root", SAT_SCALE_CUBE_ROOT, "Cube Root", "(Vol_t / Vol_s)^(1/3) of the PCA boxes (SPEC T4)"},
    {"literal", SAT_SCALE_LITERAL, "Volume Ratio", "Vol_t / Vol_s itself"},
    {"cross", SAT_SCALE_CROSS, "Cross Section", "Square root of the minor-axes area ratio"},
    {NULL, 0, NULL, NULL}};

static const sat_option_choice EQ51_CHOICES[] = {
    {"displacement", SAT_EQ51_DISPLACEMENT, "Displacement", "Scale the displacement by (L_t / L_s) s (SPEC T5)"},
    {"literal", SAT_EQ51_LITERAL, "Literal", "The paper's formula as printed"},
    {NULL, 0, NULL, NULL}};

static const sat_option_choice EQ52_CHOICES[] = {
    {"rest", SAT_EQ52_REST_CENTER, "Rest Centre", "Restore the mean radius about the rest centroid (paper)"},
    {"deformed", SAT_EQ52_DEFORMED_CENTER, "Deformed Centre", "Restore the mean radius about the deformed centroid"},
    {"off", SAT_EQ52_OFF, "Off", "Do not restore the part's mean radius"},
    {NULL, 0, NULL, NULL}};

static const sat_option_choice ALIGN_CHOICES[] = {
    {"paper", SAT_ALIGN_PAPER, "Paper", "Smallest part first, by translations (SPEC §4)"},
    {"covered-only", SAT_ALIGN_COVERED_ONLY, "Covered Only", "Average only over boundary vertices other parts cover"},
    {"anchor-first", SAT_ALIGN_ANCHOR_FIRST, "Anchor First", "Breadth-first outward from the largest part"},
    {"off", SAT_ALIGN_OFF, "Off", "Do not move parts to meet"},
    {NULL, 0, NULL, NULL}};

static const sat_option_choice SOLVER_CHOICES[] = {
    {"none", SAT_SOLVER_NONE, "None", "No smoothing: the averaged deformation is the result"},
    {"umfpack", SAT_SOLVER_UMFPACK, "UMFPACK", "Sparse LU (the paper's solver)"},
    {"cholmod", SAT_SOLVER_CHOLMOD, "CHOLMOD", "Sparse Cholesky, factored once (faster, same result)"},
    {NULL, 0, NULL, NULL}};

static const sat_option_choice WEIGHTING_CHOICES[] = {
    {"literal", SAT_WEIGHTING_LITERAL, "Literal", "Weights inside the norms, as the paper writes them"},
    {"normalized", SAT_WEIGHTING_NORMALIZED, "Normalized", "Weights on the squared norms, target scaled to unit diagonal"},
    {NULL, 0, NULL, NULL}};

static const sat_option_choice REGIONS_CHOICES[] = {
    {"radius", SAT_REGIONS_RADIUS, "Radius", "Distance threshold and planes: the paper's ROIs (SPEC §2.4)"},
    {"split", SAT_REGIONS_SPLIT, "Surface Split",
     "Geodesic Voronoi split of each mesh between its sketches, with a blend band; radii and planes cut it further"},
    {NULL, 0, NULL, NULL}};

static const sat_option_choice FILL_CHOICES[] = {
    {"auto", SAT_FILL_AUTO, "Automatic", "\"follow\" with regions \"split\", \"rest\" with \"radius\""},
    {"rest", SAT_FILL_REST, "Rest", "Uncovered target vertices keep their rest position (SPEC §3.7)"},
    {"follow", SAT_FILL_FOLLOW, "Follow",
     "They follow their covered neighbours (harmonic extension of the displacements); a component no region "
     "reaches moves rigidly with the nearest covered one"},
    {NULL, 0, NULL, NULL}};

static const sat_option_choice TRANSFER_CHOICES[] = {
    {"mvc", SAT_TRANSFER_MVC, "MVC (Paper)",
     "Mean value coordinates, alignment, average and smoothing, as in the paper (the default of job format 1; "
     "better for 2D sources)"},
    {"gradient", SAT_TRANSFER_GRADIENT, "Gradient",
     "Each target triangle takes the deformation of its source triangle through the sketches, and the target "
     "is solved to match them: it keeps its own shape where the shapes differ (a point cloud keeps MVC)"},
    {NULL, 0, NULL, NULL}};

static const sat_option_choice ANCHOR_CHOICES[] = {
    {"mvc", SAT_ANCHOR_MVC, "MVC Positions",
     "The placement pulls toward the MVC positions, by each row's reliability (the MVC rows are computed)"},
    {"surface", SAT_ANCHOR_SURFACE, "Surface",
     "The placement pulls toward the positions carried on the mapped source surfaces; no MVC row is computed"},
    {"fit", SAT_ANCHOR_FIT, "Fitted Motion",
     "The placement pulls toward each pair's source motion fitted by smooth affine maps (skinning-like); no MVC "
     "row is computed"},
    {NULL, 0, NULL, NULL}};

#define OFF(field) offsetof(sat_options, field)
#define INF HUGE_VAL
#define NUMBER(name, field, def, lo, hi, flags, autov, unit, label, doc, section, since)                          \
  {name, SAT_OPTION_NUMBER, OFF(field), def, lo, hi, flags, autov, NULL, NULL, NULL, unit, label, doc, section, since}
#define CHOICE(name, field, def, choices, t, f, label, doc, section, since)                                       \
  {name, SAT_OPTION_CHOICE, OFF(field), def, 0, 0, 0, 0, choices, t, f, "", label, doc, section, since}
#define BOOLEAN(name, field, def, label, doc, section, since)                                                    \
  {name, SAT_OPTION_BOOLEAN, OFF(field), def, 0, 1, 0, 0, NULL, NULL, NULL, "", label, doc, section, since}
#define INTEGER(name, field, def, lo, hi, unit, label, doc, section, since)                                      \
  {name, SAT_OPTION_INTEGER, OFF(field), def, lo, hi, 0, 0, NULL, NULL, NULL, unit, label, doc, section, since}

/* The defaults are the paper's method (the DEFAULT column of SPEC) except where measurement on real
 * data chose better, as each row says. */
static const sat_option_spec SCHEMA[] = {
    NUMBER("window", window, 0.18, 0.0, INF, SAT_OPTION_AUTO, 0.0, "fraction of the target sketch length", "Window",
           "Width r of the local window along the target sketch (SPEC §3.3); 0 or null: the whole ROI", "general",
           "1"),
    CHOICE("hole", hole, SAT_HOLE_PAPER, HOLE_CHOICES, NULL, NULL, "Hole Rule",
           "How the holes of an open ROI cage are closed (SPEC §3.2)", "general", "1"),
    CHOICE("map", map, SAT_MAP_PAPER, MAP_CHOICES, NULL, NULL, "Mapping",
           "Source-to-target map of the ROI (SPEC §2.5)", "general", "1"),
    CHOICE("scale", scale_rule, SAT_SCALE_CUBE_ROOT, SCALE_CHOICES, NULL, NULL, "Automatic Scale",
           "Rule for a pair's \"scale\": \"auto\" (SPEC §2.5)", "general", "1"),
    CHOICE("eq51", eq51, SAT_EQ51_DISPLACEMENT, EQ51_CHOICES, NULL, NULL, "Length Scaling",
           "Reading of eq. (5.1), the motion scaled by the sketch length ratio (SPEC §3.6)", "general", "1"),
    CHOICE("eq52", eq52, SAT_EQ52_REST_CENTER, EQ52_CHOICES, "rest", "off", "Keep Size",
           "Eq. (5.2), \"prevent shrinking\": true means \"rest\", false \"off\"", "general", "1"),
    /* Measured (docs/smoothing.md): with smoothing, anchor-first alignment and falloff blending stitch
     * better than the paper's smallest-first order and constant weights (worst seam 1.40 vs 1.94). */
    CHOICE("align", align, SAT_ALIGN_ANCHOR_FIRST, ALIGN_CHOICES, NULL, NULL, "Alignment",
           "Alignment of the deformed parts (SPEC §4)", "general", "1"),
    NUMBER("rho_min", rho_min, 0.1, 0.0, 1.0, SAT_OPTION_MAX_OPEN, 0.0, "", "Safeguard rho_min",
           "Safeguard of the paper's hole rule (SPEC §3.2)", "advanced", "1"),
    NUMBER("extrapolation_limit", extrapolation_limit, 5.0, 1.0, INF, 0, 0.0, "", "Extrapolation Limit",
           "A weight row whose sum of |lambda| exceeds this is rejected (SPEC §3.2)", "advanced", "1"),
    BOOLEAN("roi_connected", roi_connected, 0, "Connected ROI",
            "Keep only the ROI components that touch the sketch (SPEC §2.4)", "advanced", "1"),
    BOOLEAN("falloff", falloff, 1, "Falloff",
            "Fade each pair's weight as (1 - (d/r)^2)^2 with the distance d to its target sketch, so overlapping "
            "parts blend; false: the paper's constant weight",
            "general", "1"),
    NUMBER("far_field", far_field, 0.25, 0.0, 1.0, 0, 0.0, "cluster radius / distance", "Far Field",
           "Far-field compression of the weights (not in the paper): a cluster of source vertices no larger than "
           "this times its distance enters a row as one affine term; 0: the exact weights (docs/benchmarks.md)",
           "general", "1 (2026-12-15)"),
    /* Measured on horse gallop -> camel, 8 pairs (docs/smoothing.md): with the paper's literal weights
     * smoothing moves nothing (worst seam edge stretched 12x before and after); normalized weights close
     * the seams (1.8x); CHOLMOD is faster than UMFPACK at the same result. */
    CHOICE("solver", solver, SAT_SOLVER_CHOLMOD, SOLVER_CHOICES, NULL, NULL, "Solver",
           "Least-squares smoothing (SPEC §5) and its sparse solver", "smoothing", "1"),
    CHOICE("weighting", weighting, SAT_WEIGHTING_NORMALIZED, WEIGHTING_CHOICES, NULL, NULL, "Weighting",
           "Where the energy weights act (SPEC §5.2)", "smoothing", "1"),
    /* SPEC §5.2 leaves the energy weights open; these are the values docs/smoothing.md measured. */
    NUMBER("smoothing.smooth", smoothing.smooth, 0.0005, 0.0, INF, 0, 0.0, "", "Smoothness",
           "Weight W^S of the smoothness energy E_s", "smoothing", "1"),
    NUMBER("smoothing.rigid", smoothing.rigid, 0.0005, 0.0, INF, 0, 0.0, "", "Rigidity",
           "Weight W^R of the rigidity energy E_r", "smoothing", "1"),
    NUMBER("smoothing.length", smoothing.length, 0.001, 0.0, INF, 0, 0.0, "", "Edge Length",
           "Weight W^L of the edge-length energy E_l", "smoothing", "1"),
    NUMBER("smoothing.data", smoothing.data, 500.0, 0.0, INF, 0, 0.0, "", "Data",
           "Weight W^d of the data energy E_d (keep it above 0)", "smoothing", "1"),
    NUMBER("neighbourhood_radius", neighbourhood_radius, 0.0, 0.0, INF, SAT_OPTION_AUTO, 0.0, "target units",
           "Neighbourhood Radius",
           "Radius l of the smoothing neighbourhoods (SPEC §5.1); 0, null or \"auto\": 0.5 x the mean edge length "
           "plus the 1-ring (mesh), or from the 6 nearest neighbours (point cloud)",
           "advanced", "1"),
    BOOLEAN("el_rotated", el_rotated, 0, "Rotated Edges", "E_l against rotated rest edges (SPEC §5.2)", "advanced",
            "1"),
    BOOLEAN("force_rotation", force_rotation, 0, "Force Rotation",
            "Polar factors always rotations, never reflections (SPEC §5.3)", "advanced", "1"),
    INTEGER("threads", threads, 0, 0, 1024, "threads", "Threads", "Worker threads; 0: one per core", "general", "1"),
    /* Regions that follow the surface (issue #14, docs/algorithm.md). Measured (bench/quality.py,
     * docs/algorithm.md): the split binds cat -> lion with strokes alone (automatic radii: an empty
     * neck ROI), covers every vertex (Cyberware scan 48,485 of 48,485 against 19,161), and beats the
     * radius on the remeshed horse (mean error 0.53 % vs 0.62 % of the diagonal) and on horse ->
     * camel without planes (edge distortion 10.6 % vs 13.3 %). A source margin beyond the blend band
     * measured worse (0.1: 11.4 %), so it is 0: the band already extends each source region. */
    CHOICE("regions", regions, SAT_REGIONS_SPLIT, REGIONS_CHOICES, NULL, NULL, "Regions",
           "How each pair's regions are found (docs/algorithm.md, regions that follow the surface)", "general",
           "1 (2026-12-18)"),
    NUMBER("region_blend", region_blend, 0.1, 0.0, 10.0, 0, 0.0, "fraction of each sketch's length", "Region Blend",
           "Regions \"split\": width of the blend band where two regions meet (per pair: blend); its weights "
           "replace the falloff",
           "general", "1 (2026-12-18)"),
    NUMBER("region_margin", region_margin, 0.0, 0.0, 10.0, 0, 0.0, "fraction of each sketch's length",
           "Region Margin",
           "Regions \"split\": how far a source region reaches beyond its blend band, so that its MVC cage covers "
           "the border of its target region",
           "advanced", "1 (2026-12-18)"),
    CHOICE("fill", fill, SAT_FILL_AUTO, FILL_CHOICES, NULL, NULL, "Fill", "Target vertices that no region covers",
           "general", "1 (2026-12-18)"),
    /* Gradient-domain transfer (issue #13, docs/algorithm.md). The default since job format 2
     * (a format-1 job without the key runs "mvc": addon/sketch_transfer/jobfile.py). Measured
     * (docs/quality.md, main at e80ecb2): better than the MVC path on every unlike-shape measure
     * (horse -> camel edge distortion 6.2 % vs 10.8 %, cat -> lion 11.5 % vs 27.6 %) and on the
     * remeshed self-transfer (mean error 0.0051 % vs 0.53 % of the diagonal). */
    CHOICE("transfer", transfer, SAT_TRANSFER_GRADIENT, TRANSFER_CHOICES, NULL, NULL, "Transfer",
           "Which transfer runs (docs/algorithm.md, gradient-domain transfer); \"gradient\" does not use the "
           "smoothing options, eq52 or far_field; the report's transfer says which ran",
           "general", "1 (2026-12-18)"),
    NUMBER("gradient_data", gradient_data, 10.0, 0.0, INF, 0, 0.0, "", "Surface Weight",
           "Transfer \"gradient\": pull of a vertex toward its surface-carried position where its pair's target "
           "coincides with the mapped source (a copy), against the gradients",
           "advanced", "1 (2026-12-18)"),
    NUMBER("gradient_floor", gradient_floor, 0.001, 0.0, INF, SAT_OPTION_MIN_OPEN, 0.0, "", "Placement Weight",
           "Transfer \"gradient\": pull of every vertex toward its MVC position (times its rows' reliability), "
           "with gradient_anchor \"surface\" toward its surface-carried position, with \"fit\" toward its fitted "
           "position (times its nearness to the mapped source), which fixes the global placement",
           "advanced", "1 (2026-12-18)"),
    NUMBER("gradient_sigma", gradient_sigma, 0.5, 0.0, INF, 0, 0.0, "mean edge lengths", "Surface Distance",
           "Transfer \"gradient\": how near a target vertex must lie to a pair's mapped source surface to ride on "
           "it; 0: never (pure gradients)",
           "advanced", "1 (2026-12-18)"),
    CHOICE("gradient_anchor", gradient_anchor, SAT_ANCHOR_MVC, ANCHOR_CHOICES, NULL, NULL, "Placement",
           "Transfer \"gradient\": what the placement weight (gradient_floor) pulls toward; \"surface\" and \"fit\" "
           "need no MVC rows (faster bind and frame, the report's rows none)",
           "advanced", "1 (2026-12-18)"),
};

const sat_option_spec *sat_option_schema(size_t *r_count) {
  if (r_count) *r_count = sizeof SCHEMA / sizeof SCHEMA[0];
  return SCHEMA;
}

void sat_options_defaults(sat_options *o) {
  memset(o, 0, sizeof *o);
  for (size_t i = 0; i < sizeof SCHEMA / sizeof SCHEMA[0]; i++) {
    const sat_option_spec *s = &SCHEMA[i];
    char *field = (char *)o + s->offset;
    if (s->type == SAT_OPTION_NUMBER) {
      memcpy(field, &s->default_value, sizeof(double));
    } else {
      int v = (int)s->default_value;
      memcpy(field, &v, sizeof v);
    }
  }
}

/* "in [0, 1)", ">= 1", "" (unbounded) for the range of a row. */
static void range_text(const sat_option_spec *s, char *buf, size_t size) {
  const int has_lo = isfinite(s->min), has_hi = isfinite(s->max);
  const int lo_open = (s->flags & SAT_OPTION_MIN_OPEN) != 0, hi_open = (s->flags & SAT_OPTION_MAX_OPEN) != 0;
  if (has_lo && has_hi)
    snprintf(buf, size, " in %c%g, %g%c", lo_open ? '(' : '[', s->min, s->max, hi_open ? ')' : ']');
  else if (has_lo)
    snprintf(buf, size, " %s %g", lo_open ? ">" : ">=", s->min);
  else if (has_hi)
    snprintf(buf, size, " %s %g", hi_open ? "<" : "<=", s->max);
  else
    buf[0] = '\0';
}

static int in_range(const sat_option_spec *s, double v) {
  if (s->flags & SAT_OPTION_MIN_OPEN ? !(v > s->min) : !(v >= s->min)) return 0;
  if (s->flags & SAT_OPTION_MAX_OPEN ? !(v < s->max) : !(v <= s->max)) return 0;
  return 1;
}

static sat_status check_row(const sat_option_spec *s, const sat_options *o, sat_error *err) {
  const char *field = (const char *)o + s->offset;
  char range[64];
  range_text(s, range, sizeof range);
  if (s->type == SAT_OPTION_NUMBER) {
    double v;
    memcpy(&v, field, sizeof v);
    if (!isfinite(v))
      return sat_fail(err, SAT_ERROR_ARGUMENT, "transfer", -1, "options.%s: expected a finite number, got %g", s->name,
                      v);
    if (!in_range(s, v))
      return sat_fail(err, SAT_ERROR_ARGUMENT, "transfer", -1, "options.%s: expected a number%s, got %g", s->name, range,
                      v);
    return SAT_OK;
  }
  int v;
  memcpy(&v, field, sizeof v);
  if (s->type == SAT_OPTION_INTEGER) {
    if (!in_range(s, (double)v))
      return sat_fail(err, SAT_ERROR_ARGUMENT, "transfer", -1, "options.%s: expected an integer%s, got %d", s->name,
                      range, v);
  } else if (s->type == SAT_OPTION_BOOLEAN) {
    if (v != 0 && v != 1)
      return sat_fail(err, SAT_ERROR_ARGUMENT, "transfer", -1, "options.%s: expected true or false (1 or 0), got %d",
                      s->name, v);
  } else {
    for (const sat_option_choice *c = s->choices; c->name; c++)
      if (c->value == v) return SAT_OK;
    return sat_fail(err, SAT_ERROR_ARGUMENT, "transfer", -1,
                    "options.%s: the value %d is none of the option's choices (first: '%s')", s->name, v,
                    s->choices[0].name);
  }
  return SAT_OK;
}

sat_status sat_options_check(const sat_options *o, sat_error *err) {
  if (!o) return sat_fail(err, SAT_ERROR_ARGUMENT, "transfer", -1, "options: NULL");
  for (size_t i = 0; i < sizeof SCHEMA / sizeof SCHEMA[0]; i++) {
    sat_status st = check_row(&SCHEMA[i], o, err);
    if (st != SAT_OK) return st;
  }
  /* Rules across options go here (none yet). */
  return SAT_OK;
}

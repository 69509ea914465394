/* fuzz_transfer.c — libFuzzer harness for sat_transfer_create / sat_transfer_frame /
 * sat_transfer_inbetween (SPEC §1 B1–B5, §6). The fuzz bytes either mutate a valid closed tube and
 * its axis sketch (so the fuzzer reaches ROI, mapping, weights, alignment and smoothing), or
 * describe the whole mesh, sketches, radii, planes, keys and option enums from scratch. The core
 * must only ever return a status: ASan/UBSan/LSan and libFuzzer's timeout catch the rest.
 * The status and message are also checked: a failure fills err with the same status and a
 * non-empty message, and success leaves a finite output. */
#include "fuzz_common.h"
#include "sat.h"

#include <stdlib.h>

#define MAX_V 64
#define MAX_T 160
#define MAX_P 24

static size_t tube(double *pos, int32_t *tri, size_t rings, size_t around) {
  size_t f = 0;
  for (size_t i = 0; i < rings; i++)
    for (size_t j = 0; j < around; j++) {
      double a = 6.283185307179586 * (double)j / (double)around;
      double *p = pos + 3 * (i * around + j);
      p[0] = 0.2 * cos(a);
      p[1] = (double)i / (double)(rings - 1);
      p[2] = -0.2 * sin(a);
    }
  const int32_t bottom = (int32_t)(rings * around), top = bottom + 1;
  memset(pos + 3 * bottom, 0, 3 * sizeof(double));
  pos[3 * top] = 0; pos[3 * top + 1] = 1; pos[3 * top + 2] = 0;
  for (size_t i = 0; i + 1 < rings; i++)
    for (size_t j = 0; j < around; j++) {
      int32_t a = (int32_t)(i * around + j), b = (int32_t)(i * around + (j + 1) % around);
      int32_t c = a + (int32_t)around, d = b + (int32_t)around;
      int32_t q[6] = {a, b, d, a, d, c};
      memcpy(tri + 3 * f, q, sizeof q);
      f += 2;
    }
  for (size_t j = 0; j < around; j++) {
    int32_t a = (int32_t)j, b = (int32_t)((j + 1) % around);
    int32_t c = (int32_t)((rings - 1) * around) + a, d = (int32_t)((rings - 1) * around) + b;
    int32_t q[6] = {bottom, b, a, top, c, d};
    memcpy(tri + 3 * f, q, sizeof q);
    f += 2;
  }
  return f;
}

typedef struct geo {
  double pos[3 * MAX_V];
  int32_t tri[3 * MAX_T];
  size_t nv, nt;
} geo;

static void make_geo(reader *r, geo *g, int from_scratch) {
  if (!from_scratch) {
    size_t rings = 3 + rd_u8(r) % 4, around = 3 + rd_u8(r) % 6;
    g->nv = rings * around + 2;
    g->nt = tube(g->pos, g->tri, rings, around);
    size_t edits = rd_u8(r) % 4;
    for (size_t e = 0; e < edits; e++) {
      uint8_t what = rd_u8(r);
      if (what & 1) g->pos[rd_u8(r) % (3 * g->nv)] = rd_double(r);
      else g->tri[rd_u8(r) % (3 * g->nt)] = (int32_t)(int8_t)rd_u8(r);
    }
    if (rd_u8(r) % 8 == 0) g->nt = rd_u8(r) % (g->nt + 1); /* cut triangles: holes, isolated */
    return;
  }
  g->nv = rd_u8(r) % (MAX_V + 1);
  g->nt = rd_u8(r) % (MAX_T + 1);
  for (size_t i = 0; i < 3 * g->nv; i++) g->pos[i] = rd_double(r);
  for (size_t i = 0; i < 3 * g->nt; i++) {
    uint8_t b = rd_u8(r);
    g->tri[i] = b == 0xff ? INT32_MAX : b == 0xfe ? -1 : (int32_t)(b % (g->nv + 2));
  }
}

static size_t make_points(reader *r, double *pts, int base_axis) {
  if (base_axis) {
    static const double axis[] = {0.0, -0.1, 0.0, 0.0, 0.5, 0.0, 0.0, 1.1, 0.0};
    memcpy(pts, axis, sizeof axis);
    size_t n = 3;
    if (rd_u8(r) % 4 == 0) pts[rd_u8(r) % 9] = rd_double(r);
    if (rd_u8(r) % 8 == 0) n = rd_u8(r) % 4;
    return n;
  }
  size_t n = rd_u8(r) % (MAX_P + 1);
  for (size_t i = 0; i < 3 * n; i++) pts[i] = rd_double(r);
  return n;
}

static void make_sketch(reader *r, sat_sketch *s, double *pts, double *origins, int base) {
  s->points = pts;
  s->point_count = make_points(r, pts, base);
  uint8_t m = rd_u8(r);
  s->mode = (sat_sketch_mode)(m % 4 == 3 ? (int)(m >> 2) - 20 : m % 4 == 0 ? 0 : m % 3);
  for (int i = 0; i < 3; i++) s->view[i] = base ? (i == 2 ? 1.0 : 0.0) : rd_double(r);
  if (rd_u8(r) % 8 == 0) {
    for (size_t i = 0; i < 3 * s->point_count; i++) origins[i] = rd_double(r);
    s->origins = origins;
  }
}

static int enum_value(reader *r, int count) {
  uint8_t b = rd_u8(r);
  return b >= 250 ? (int)b - 300 : (int)(b % (unsigned)count); /* sometimes out of range */
}

static int cancel_after(void *user, const char *stage, double fraction) {
  (void)stage;
  (void)fraction;
  int *left = user;
  return --*left < 0;
}

static void check_err(sat_status st, const sat_error *err) {
  if (st != SAT_OK && (err->status != st || err->message[0] == '\0' || err->stage == NULL)) abort();
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
  reader r = {data, size, 0};
  static geo target, source;
  static double spts[2][3 * MAX_P], tpts[2][3 * MAX_P], sorg[2][3 * MAX_P], torg[2][3 * MAX_P];
  uint8_t flags = rd_u8(&r);
  int scratch = flags & 1, base_sketch = !(flags & 2);
  make_geo(&r, &target, scratch);
  if (flags & 4) source = target;
  else make_geo(&r, &source, scratch);

  sat_mesh tm = {target.pos, target.nv, target.tri, target.nt};
  if (flags & 8) { tm.triangles = NULL; tm.triangle_count = 0; } /* point cloud */
  sat_source src = {source.pos, source.nv, source.tri, source.nt};

  sat_options opt;
  sat_options_defaults(&opt);
  int cancel_budget = 1000;
  if (flags & 16) {
    opt.window = rd_double(&r);
    opt.hole = (sat_hole_rule)enum_value(&r, 2);
    opt.map = (sat_map_rule)enum_value(&r, 2);
    opt.scale_rule = (sat_scale_rule)enum_value(&r, 3);
    opt.eq51 = (sat_eq51_rule)enum_value(&r, 2);
    opt.eq52 = (sat_eq52_rule)enum_value(&r, 3);
    opt.align = (sat_align_rule)enum_value(&r, 4);
    opt.solver = (sat_solver)enum_value(&r, 3);
    opt.weighting = (sat_weighting)enum_value(&r, 2);
    opt.roi_connected = rd_u8(&r) & 1;
    {
      /* one byte: falloff in bit 0, far_field from the next three bits (incl. invalid values) */
      const uint8_t b = rd_u8(&r);
      static const double far[8] = {0.0, 0.1, 0.25, 0.5, 1.0, -0.1, 2.0, NAN};
      opt.falloff = b & 1;
      opt.far_field = far[(b >> 1) & 7];
    }
    opt.el_rotated = rd_u8(&r) & 1;
    opt.force_rotation = rd_u8(&r) & 1;
    if (rd_u8(&r) & 1) {
      opt.rho_min = rd_double(&r);
      opt.extrapolation_limit = rd_double(&r);
      opt.neighbourhood_radius = rd_double(&r);
      opt.smoothing.smooth = rd_double(&r);
      opt.smoothing.rigid = rd_double(&r);
      opt.smoothing.length = rd_double(&r);
      opt.smoothing.data = rd_double(&r);
    }
    if (rd_u8(&r) % 8 == 0) {
      cancel_budget = rd_u8(&r) % 16;
      opt.progress = cancel_after;
      opt.progress_user = &cancel_budget;
    }
  }
  opt.threads = 1 + (rd_u8(&r) & 1);

  size_t pair_count = 1 + (rd_u8(&r) & 1);
  sat_pair pairs[2];
  sat_plane planes[2];
  sat_key keys[3];
  for (size_t k = 0; k < pair_count; k++) {
    sat_pair *p = &pairs[k];
    sat_pair_defaults(p);
    make_sketch(&r, &p->source_sketch, spts[k], sorg[k], base_sketch);
    make_sketch(&r, &p->target_sketch, tpts[k], torg[k], base_sketch);
    p->source_radius = base_sketch && !(flags & 32) ? 10.0 : rd_double(&r);
    p->target_radius = base_sketch && !(flags & 32) ? 10.0 : rd_double(&r);
    if (rd_u8(&r) % 4 == 0) p->source = rd_u8(&r) % 3; /* 1, 2: out of range */
    if (flags & 32) {
      p->weight = rd_double(&r);
      p->scale = rd_double(&r);
      for (int i = 0; i < 9; i++)
        if (rd_u8(&r) % 8 == 0) p->rotation[i] = rd_double(&r);
      if (rd_u8(&r) & 1) {
        for (int i = 0; i < 3; i++) planes[k].point[i] = rd_double(&r);
        for (int i = 0; i < 3; i++) planes[k].normal[i] = rd_double(&r);
        if (rd_u8(&r) & 1) { p->source_planes = &planes[k]; p->source_plane_count = 1; }
        else { p->target_planes = &planes[k]; p->target_plane_count = 1; }
      }
      size_t nk = rd_u8(&r) % 4;
      for (size_t i = 0; i < nk; i++) {
        keys[i].at = rd_double(&r);
        keys[i].weight = rd_double(&r);
        keys[i].scale = rd_double(&r);
      }
      p->keys = nk ? keys : NULL;
      p->key_count = nk;
      p->smoothing.smooth = rd_u8(&r) & 1 ? rd_double(&r) : -1.0;
      p->smoothing.data = rd_u8(&r) & 1 ? rd_double(&r) : -1.0;
    }
  }

  sat_transfer *t = NULL;
  sat_error err;
  sat_status st = sat_transfer_create(&tm, &src, 1, pairs, pair_count, &opt, &t, &err);
  check_err(st, &err);
  if (st != SAT_OK) {
    if (t != NULL) abort(); /* no handle on failure */
    return 0;
  }
  double *frame = malloc(3 * source.nv * sizeof(double) + 1);
  double *out = malloc(3 * target.nv * sizeof(double) + 1);
  double *out2 = malloc(3 * target.nv * sizeof(double) + 1);
  for (size_t i = 0; i < 3 * source.nv; i++) frame[i] = source.pos[i] + 0.1 * source.pos[(i + 1) % (3 * source.nv)];
  size_t edits = rd_u8(&r) % 4;
  for (size_t e = 0; e < edits && source.nv; e++) frame[rd_u8(&r) % (3 * source.nv)] = rd_double(&r);
  const double *const frames[1] = {frame};
  st = sat_transfer_frame(t, frames, out, &err);
  check_err(st, &err);
  if (st == SAT_OK) {
    for (size_t i = 0; i < 3 * target.nv; i++)
      if (!isfinite(out[i])) abort(); /* SAT_OK promises a finite result */
    double u = rd_double(&r);
    st = sat_transfer_inbetween(t, target.pos, out, u, out2, &err);
    check_err(st, &err);
  }
  sat_transfer_info info;
  sat_pair_info pinfo;
  (void)sat_transfer_get_info(t, &info);
  (void)sat_transfer_get_pair_info(t, rd_u8(&r) % 3, &pinfo);
  double sk[3 * SAT_SKETCH_MAX_POINTS];
  size_t n;
  (void)sat_transfer_get_sketch(t, rd_u8(&r) % 3, rd_u8(&r) % 3, sk, SAT_SKETCH_MAX_POINTS, &n);
  free(frame);
  free(out);
  free(out2);
  sat_transfer_free(t);
  return 0;
}

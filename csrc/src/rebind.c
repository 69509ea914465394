/*
 * rebind.c — digests of the bind's inputs, for sat_transfer_rebind (transfer.c).
 *
 * A rebind reuses a stage of the previous transfer when everything that stage read is the same:
 * each reusable stage keeps a 128-bit digest of its inputs (the options, the meshes, a pair's
 * sketches, its region of the split, its numbers), and a stage whose digest equals the previous
 * one's takes the previous result instead of computing it again. The digest covers the inputs'
 * bytes: two inputs that differ in any bit (even 0.0 against -0.0) differ, so a reused stage holds
 * exactly what computing it would give. Two 64-bit lanes with different multipliers and the
 * finalizer of MurmurHash3 (a public-domain mixing function, re-implemented here) make an
 * accidental match of two different inputs a 2^-128 event.
 */
#include "sat_internal.h"

#include <string.h>

#define LANE_A 0x9E3779B97F4A7C15ull
#define LANE_B 0xC2B2AE3D27D4EB4Full

static uint64_t fmix64(uint64_t k) {
  k ^= k >> 33;
  k *= 0xFF51AFD7ED558CCDull;
  k ^= k >> 33;
  k *= 0xC4CEB9FE1A85EC53ull;
  k ^= k >> 33;
  return k;
}

static void mix_word(sat_digest *d, uint64_t w) {
  d->a = fmix64(d->a ^ (w * LANE_A)) + LANE_B;
  d->b = fmix64(d->b + (w ^ LANE_B)) * LANE_A;
}

void sat_digest_init(sat_digest *d, uint64_t tag) {
  d->a = 0x243F6A8885A308D3ull ^ tag;
  d->b = 0x13198A2E03707344ull + tag;
}

void sat_digest_bytes(sat_digest *d, const void *data, size_t size) {
  const unsigned char *p = data;
  mix_word(d, (uint64_t)size); /* the length first: "ab" + "c" differs from "a" + "bc" */
  size_t i = 0;
  for (; i + 8 <= size; i += 8) {
    uint64_t w;
    memcpy(&w, p + i, 8);
    mix_word(d, w);
  }
  if (i < size) {
    uint64_t w = 0;
    memcpy(&w, p + i, size - i);
    mix_word(d, w);
  }
}

void sat_digest_double(sat_digest *d, double v) { sat_digest_bytes(d, &v, sizeof v); }

void sat_digest_size(sat_digest *d, size_t v) { mix_word(d, (uint64_t)v); }

void sat_digest_digest(sat_digest *d, const sat_digest *other) {
  mix_word(d, other->a);
  mix_word(d, other->b);
}

int sat_digest_equal(const sat_digest *x, const sat_digest *y) { return x->a == y->a && x->b == y->b; }

void sat_digest_options(sat_digest *d, const sat_options *o) {
  /* field by field through the schema: the struct's padding bytes are not part of the value */
  size_t count = 0;
  const sat_option_spec *rows = sat_option_schema(&count);
  const char *base = (const char *)o;
  sat_digest_size(d, count);
  for (size_t i = 0; i < count; i++) {
    if (rows[i].type == SAT_OPTION_NUMBER) {
      double v;
      memcpy(&v, base + rows[i].offset, sizeof v);
      sat_digest_double(d, v);
    } else {
      int v;
      memcpy(&v, base + rows[i].offset, sizeof v);
      sat_digest_size(d, (size_t)(unsigned)v);
    }
  }
}

void sat_digest_mesh(sat_digest *d, const double *positions, size_t vertex_count, const int32_t *triangles,
                     size_t triangle_count) {
  sat_digest_bytes(d, positions, 3 * vertex_count * sizeof(double));
  sat_digest_bytes(d, triangles, triangles ? 3 * triangle_count * sizeof(int32_t) : 0);
}

void sat_digest_sketch(sat_digest *d, const sat_sketch *s) {
  sat_digest_bytes(d, s->points, 3 * s->point_count * sizeof(double));
  sat_digest_size(d, (size_t)s->mode);
  for (int c = 0; c < 3; c++) sat_digest_double(d, s->view[c]);
  sat_digest_bytes(d, s->origins, s->origins ? 3 * s->point_count * sizeof(double) : 0);
  sat_digest_size(d, s->origins != NULL);
}

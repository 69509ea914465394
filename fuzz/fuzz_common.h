/* fuzz_common.h — decoding helpers shared by the libFuzzer harnesses: a byte reader that never
 * fails (exhausted input reads as zeros) and a double picker that favours the values that break
 * geometry code (NaN, infinities, huge, tiny, denormal, signed zero) over plain small numbers. */
#ifndef SAT_FUZZ_COMMON_H
#define SAT_FUZZ_COMMON_H

#include <float.h>
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

typedef struct reader {
  const uint8_t *data;
  size_t size, at;
} reader;

static inline uint8_t rd_u8(reader *r) { return r->at < r->size ? r->data[r->at++] : 0; }

static inline uint16_t rd_u16(reader *r) {
  uint16_t lo = rd_u8(r);
  return (uint16_t)(lo | (uint16_t)rd_u8(r) << 8);
}

static inline int rd_left(const reader *r) { return r->at < r->size; }

/* One byte selects the kind; most kinds are ordinary values on a 1/16 grid so that meshes stay
 * mostly sensible and the fuzzer reaches the stages behind the validation. */
static inline double rd_double(reader *r) {
  uint8_t k = rd_u8(r);
  switch (k) {
    case 0xff: return NAN;
    case 0xfe: return INFINITY;
    case 0xfd: return -INFINITY;
    case 0xfc: return 1e300;
    case 0xfb: return -1e300;
    case 0xfa: return 1e-300;
    case 0xf9: return 5e-324;
    case 0xf8: return -0.0;
    case 0xf7: return 1e8;
    case 0xf6: return 1e-8;
    case 0xf5: return DBL_MAX;
    case 0xf4: {  /* raw 8 bytes: any bit pattern */
      uint64_t u = 0;
      for (int i = 0; i < 8; i++) u |= (uint64_t)rd_u8(r) << (8 * i);
      double d;
      memcpy(&d, &u, sizeof d);
      return d;
    }
    default: {
      int16_t v = (int16_t)rd_u16(r);
      return (double)v / 16.0 / (double)(1 + (k >> 4));
    }
  }
}

#endif

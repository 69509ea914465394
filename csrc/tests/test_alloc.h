/* test_alloc.h — the allocator hook the C tests use to inject faults (sat_set_allocator): with
 * fail_countdown = n >= 0 the n-th allocation from now fails once, and alloc_calls counts every
 * call, so a test can first count a run's allocations and then fail each of them in turn.
 * Single-threaded (the tests that use it run the core with one thread); test_smooth and
 * test_weights have their own thread-safe, block-counting variants. */
#ifndef SAT_TEST_ALLOC_H
#define SAT_TEST_ALLOC_H

#include <stdlib.h>

static long fail_countdown = -1, alloc_calls = 0;

static inline void *fi_malloc(void *u, size_t n) {
  (void)u;
  alloc_calls++;
  if (fail_countdown == 0) {
    fail_countdown = -1;
    return NULL;
  }
  if (fail_countdown > 0) fail_countdown--;
  return malloc(n);
}

static inline void *fi_realloc(void *u, void *p, size_t n) {
  (void)u;
  alloc_calls++;
  if (fail_countdown == 0) {
    fail_countdown = -1;
    return NULL;
  }
  if (fail_countdown > 0) fail_countdown--;
  return realloc(p, n);
}

static inline void fi_free(void *u, void *p) {
  (void)u;
  free(p);
}

#endif

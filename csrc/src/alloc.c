/*
 * alloc.c — the allocator hook: every allocation of the core goes through sat_malloc / sat_calloc /
 * sat_realloc / sat_free, so that a host (or a fault-injection test) can replace the allocator with
 * sat_set_allocator; and the overflow-checked size product the allocations use.
 */
#define _DEFAULT_SOURCE /* madvise */
#include "sat_internal.h"

#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#if defined(__linux__)
#include <sys/mman.h>
#endif

/* Large blocks (the weights, their arenas, the factors, the gradient stage's per (pair, triangle)
 * arrays: megabytes at 22k vertices, tens to hundreds at 350k) are first touched page by page, and
 * on a virtual machine each 4 KiB page fault is dear. Where Linux's transparent huge pages are on
 * request only ("madvise"), the whole 2 MiB pages inside such a block are asked for as huge pages:
 * one fault per 2 MiB. Only a hint; a kernel without them ignores it. From 2 MiB on (was 8 MiB:
 * the gradient stage's 5 MB arrays of 30 pairs were left out; measured in docs/benchmarks.md). */
#define HUGE_PAGE ((size_t)2 << 20)
#define HUGE_HINT_MIN ((size_t)2 << 20)

static void *huge_hint(void *p, size_t size) {
#if defined(__linux__) && defined(MADV_HUGEPAGE)
  if (p && size >= HUGE_HINT_MIN) {
    const uintptr_t a = ((uintptr_t)p + HUGE_PAGE - 1) & ~(uintptr_t)(HUGE_PAGE - 1);
    const uintptr_t e = ((uintptr_t)p + size) & ~(uintptr_t)(HUGE_PAGE - 1);
    if (e > a) (void)madvise((void *)a, (size_t)(e - a), MADV_HUGEPAGE);
  }
#else
  (void)size;
#endif
  return p;
}

static void *default_malloc(void *user, size_t size) { (void)user; return huge_hint(malloc(size), size); }
static void *default_realloc(void *user, void *ptr, size_t size) { (void)user; return huge_hint(realloc(ptr, size), size); }
static void default_free(void *user, void *ptr) { (void)user; free(ptr); }

static sat_allocator g_allocator = {default_malloc, default_realloc, default_free, NULL};

void sat_set_allocator(const sat_allocator *allocator) {
  if (allocator && allocator->malloc_fn && allocator->realloc_fn && allocator->free_fn) {
    g_allocator = *allocator;
  } else {
    g_allocator.malloc_fn = default_malloc;
    g_allocator.realloc_fn = default_realloc;
    g_allocator.free_fn = default_free;
    g_allocator.user = NULL;
  }
}

void *sat_malloc(size_t size) {
  if (size == 0) size = 1;
  return g_allocator.malloc_fn(g_allocator.user, size);
}

void *sat_calloc(size_t count, size_t size) {
  size_t total;
  if (sat_mul_size(count, size, &total) != 0) return NULL;
  if (total == 0) total = 1;
  /* the C library's calloc knows when fresh pages are zero already: no pass over them */
  if (g_allocator.malloc_fn == default_malloc) return huge_hint(calloc(1, total), total);
  void *p = sat_malloc(total);
  if (p) memset(p, 0, total);
  return p;
}

void *sat_realloc(void *ptr, size_t size) {
  if (size == 0) size = 1;
  return g_allocator.realloc_fn(g_allocator.user, ptr, size);
}

void sat_free(void *ptr) {
  if (ptr) g_allocator.free_fn(g_allocator.user, ptr);
}

int sat_mul_size(size_t count, size_t size, size_t *r) {
  if (size != 0 && count > SIZE_MAX / size) return -1;
  *r = count * size;
  return 0;
}

/*
 * alloc.c — the allocator hook: every allocation of the core goes through sat_malloc / sat_calloc /
 * sat_realloc / sat_free, so that a host (or a fault-injection test) can replace the allocator with
 * sat_set_allocator; and the overflow-checked size product the allocations use.
 */
#include "sat_internal.h"

#include <stdlib.h>
#include <string.h>

static void *default_malloc(void *user, size_t size) { (void)user; return malloc(size); }
static void *default_realloc(void *user, void *ptr, size_t size) { (void)user; return realloc(ptr, size); }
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

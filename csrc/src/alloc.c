/*
 * alloc.c — the allocator hook, error helpers, time and the small thread pool the stages share.
 *
 * Every allocation of the core goes through sat_malloc/sat_calloc/sat_realloc/sat_free so that a
 * host (or a fault-injection test) can replace the allocator with sat_set_allocator.
 */
#define _POSIX_C_SOURCE 200809L
#include "sat_internal.h"

#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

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

const char *sat_status_string(sat_status status) {
  switch (status) {
    case SAT_OK: return "ok";
    case SAT_ERROR_ARGUMENT: return "invalid argument";
    case SAT_ERROR_OUT_OF_MEMORY: return "out of memory";
    case SAT_ERROR_GEOMETRY: return "degenerate geometry";
    case SAT_ERROR_SOLVER: return "solver failure";
    case SAT_ERROR_NUMERIC: return "numerical failure";
    case SAT_ERROR_CANCELLED: return "cancelled";
  }
  return "unknown status";
}

const char *sat_stage_name(sat_stage stage) {
  static const char *const names[SAT_STAGE_COUNT] = {
      "sketch", "roi", "mapping", "weights", "setup", "factorize", "deform", "align", "smooth", "interp", "regions"};
  return (stage >= 0 && stage < SAT_STAGE_COUNT) ? names[stage] : "unknown";
}

sat_status sat_fail(sat_error *err, sat_status status, const char *stage, long index, const char *fmt, ...) {
  if (err) {
    err->status = status;
    err->stage = stage ? stage : "transfer";
    err->index = index;
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(err->message, sizeof err->message, fmt, ap);
    va_end(ap);
  }
  return status;
}

sat_status sat_fail_oom(sat_error *err, const char *stage) {
  return sat_fail(err, SAT_ERROR_OUT_OF_MEMORY, stage, -1, "%s: out of memory", stage ? stage : "core");
}

void sat_error_clear(sat_error *err) {
  if (err) {
    err->status = SAT_OK;
    err->stage = "";
    err->index = -1;
    err->message[0] = '\0';
  }
}

double sat_now(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

double sat_v3_length(const double a[3]) { return sqrt(sat_v3_dot(a, a)); }

double sat_v3_dist(const double a[3], const double b[3]) {
  double d[3];
  sat_v3_sub(d, a, b);
  return sqrt(sat_v3_dot(d, d));
}

int sat_thread_count(int requested) {
  long n = requested;
  if (n <= 0) {
    n = sysconf(_SC_NPROCESSORS_ONLN);
    if (n <= 0) n = 1;
  }
  if (n > 64) n = 64;
  return (int)n;
}

typedef struct parallel_job {
  sat_parallel_fn fn;
  void *user;
  size_t begin, end;
  int thread;
} parallel_job;

static void *parallel_entry(void *arg) {
  parallel_job *job = arg;
  job->fn(job->user, job->begin, job->end, job->thread);
  return NULL;
}

int sat_parallel_for(size_t count, int threads, sat_parallel_fn fn, void *user) {
  if (threads < 1) threads = 1;
  if ((size_t)threads > count) threads = count > 0 ? (int)count : 1;
  if (threads == 1) {
    fn(user, 0, count, 0);
    return 0;
  }
  parallel_job jobs[64];
  pthread_t tid[64];
  int started[64] = {0};
  int failed = 0;
  for (int t = 0; t < threads; t++) {
    jobs[t].fn = fn;
    jobs[t].user = user;
    jobs[t].begin = count * (size_t)t / (size_t)threads;
    jobs[t].end = count * (size_t)(t + 1) / (size_t)threads;
    jobs[t].thread = t;
  }
  for (int t = 1; t < threads; t++) {
    if (pthread_create(&tid[t], NULL, parallel_entry, &jobs[t]) == 0) {
      started[t] = 1;
    } else {
      failed = 1;
    }
  }
  fn(user, jobs[0].begin, jobs[0].end, 0);
  for (int t = 1; t < threads; t++) {
    if (started[t]) {
      pthread_join(tid[t], NULL);
    } else {
      fn(user, jobs[t].begin, jobs[t].end, t);
    }
  }
  return failed;
}

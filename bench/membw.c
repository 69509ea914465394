/*
 * membw.c — read bandwidth of this machine, to judge whether the per-frame deform stage
 * (dV = W R dP over the CSR weights, SPEC §4; docs/benchmarks.md) is bound by memory traffic.
 *
 *   gcc -std=c11 -O2 -pthread bench/membw.c -o /tmp/membw && /tmp/membw [MB] [threads]
 *
 * Streams once through a buffer of MB megabytes (default 800, about the 30-pair weights at
 * 21,887 vertices: 68 M x 12 bytes) split between the threads, summing doubles, five times;
 * prints the best GB/s. Not part of the engine or of its tests.
 */
#define _POSIX_C_SOURCE 200809L
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

typedef struct {
  const double *p;
  size_t n;
  double sum;
} slice;

static void *sum_slice(void *arg) {
  slice *s = arg;
  double a = 0, b = 0, c = 0, d = 0; /* four chains: the adds must not be the limit */
  size_t i = 0;
  for (; i + 4 <= s->n; i += 4) {
    a += s->p[i];
    b += s->p[i + 1];
    c += s->p[i + 2];
    d += s->p[i + 3];
  }
  for (; i < s->n; i++) a += s->p[i];
  s->sum = a + b + c + d;
  return NULL;
}

static double now(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

int main(int argc, char **argv) {
  const size_t mb = argc > 1 ? (size_t)atol(argv[1]) : 800;
  const int threads = argc > 2 ? atoi(argv[2]) : 1;
  if (mb == 0 || threads < 1 || threads > 64) {
    fprintf(stderr, "usage: membw [MB > 0] [threads 1..64]\n");
    return 2;
  }
  const size_t n = mb * 1000000 / sizeof(double);
  double *buf = malloc(n * sizeof(double));
  if (!buf) {
    fprintf(stderr, "membw: cannot allocate %zu MB\n", mb);
    return 1;
  }
  for (size_t i = 0; i < n; i++) buf[i] = (double)(i & 1023);
  double best = 0, check = 0;
  for (int rep = 0; rep < 5; rep++) {
    pthread_t tid[64];
    slice s[64];
    const double t0 = now();
    for (int k = 0; k < threads; k++) {
      s[k].p = buf + n / (size_t)threads * (size_t)k;
      s[k].n = k == threads - 1 ? n - n / (size_t)threads * (size_t)k : n / (size_t)threads;
      pthread_create(&tid[k], NULL, sum_slice, &s[k]);
    }
    for (int k = 0; k < threads; k++) {
      pthread_join(tid[k], NULL);
      check += s[k].sum;
    }
    const double gbs = (double)(n * sizeof(double)) / (now() - t0) / 1e9;
    if (gbs > best) best = gbs;
  }
  printf("%zu MB, %d thread%s: best of 5 %.1f GB/s (checksum %.0f)\n", mb, threads, threads == 1 ? "" : "s", best,
         check);
  free(buf);
  return 0;
}

/*
 * polar_speed.c — nanoseconds per 3x3 polar factor: sat_polar (scaled Newton) against sat_polar_fast
 * (closed form), on 200,000 matrices R (I + eps E) with random rotations R and E uniform in [-1, 1].
 * Prints the largest difference between the two Q as well. Not part of the suite:
 *
 *   make build && gcc -O2 -std=c11 -Icsrc/include -Icsrc/src bench/polar_speed.c build/libsat_core.a \
 *       -lm -lpthread -o /tmp/polar_speed && for e in 0.01 0.1 0.3 1; do /tmp/polar_speed $e; done
 */
#define _POSIX_C_SOURCE 200809L
#include "sat_internal.h"

#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

enum { N = 200000 };
static double M[N][9], Q1[N][9], Q2[N][9];
static uint64_t state = 88172645463325252ull;

static double uniform(void) { /* [-1, 1) */
  state = state * 6364136223846793005ull + 1442695040888963407ull;
  return ((double)(state >> 11) / 9007199254740992.0) * 2.0 - 1.0;
}

static double seconds(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

int main(int argc, char **argv) {
  const double eps = argc > 1 ? atof(argv[1]) : 0.1;
  for (int i = 0; i < N; i++) {
    double a[3] = {uniform(), uniform(), uniform()};
    const double len = sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]), angle = 3.0 * uniform();
    for (int k = 0; k < 3; k++) a[k] /= len;
    const double c = cos(angle), s = sin(angle), t = 1.0 - c;
    const double r[9] = {t * a[0] * a[0] + c,        t * a[0] * a[1] - s * a[2], t * a[0] * a[2] + s * a[1],
                         t * a[0] * a[1] + s * a[2], t * a[1] * a[1] + c,        t * a[1] * a[2] - s * a[0],
                         t * a[0] * a[2] - s * a[1], t * a[1] * a[2] + s * a[0], t * a[2] * a[2] + c};
    double e[9];
    for (int k = 0; k < 9; k++) e[k] = (k % 4 == 0 ? 1.0 : 0.0) + eps * uniform();
    sat_m3_mul(r, e, M[i]);
    for (int k = 0; k < 9; k++) Q1[i][k] = Q2[i][k] = 0.0; /* first touch outside the timing */
  }
  const double t0 = seconds();
  for (int i = 0; i < N; i++) sat_polar(M[i], 0, Q1[i], NULL);
  const double t1 = seconds();
  for (int i = 0; i < N; i++) sat_polar_fast(M[i], 0, Q2[i]);
  const double t2 = seconds();
  double worst = 0.0;
  for (int i = 0; i < N; i++)
    for (int k = 0; k < 9; k++) worst = fmax(worst, fabs(Q1[i][k] - Q2[i][k]));
  printf("eps %g: sat_polar %.1f ns, sat_polar_fast %.1f ns, largest difference %.2e\n", eps, 1e9 * (t1 - t0) / N,
         1e9 * (t2 - t1) / N, worst);
  return 0;
}

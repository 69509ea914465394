/*
 * clock.c — the monotonic clock behind the per-stage timings (sat_transfer_info.seconds).
 */
#define _POSIX_C_SOURCE 200809L
#include "sat_internal.h"

#include <time.h>

double sat_now(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

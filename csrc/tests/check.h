/* check.h — a dependency-free test helper: CHECK(cond) and CHECK_NEAR(a, b, tol) record failures with
 * file and line; a test file's main() ends with `return check_report("name");`, which prints the
 * plain closing line "N passed, N failed". */
#ifndef SAT_CHECK_H
#define SAT_CHECK_H

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

static int check_passed_count = 0;
static int check_failed_count = 0;

#define CHECK(cond)                                                                  \
  do {                                                                               \
    if (cond) {                                                                      \
      check_passed_count++;                                                          \
    } else {                                                                         \
      check_failed_count++;                                                          \
      fprintf(stderr, "%s:%d: CHECK failed: %s\n", __FILE__, __LINE__, #cond);       \
    }                                                                                \
  } while (0)

#define CHECK_NEAR(a, b, tol)                                                        \
  do {                                                                               \
    double check_a_ = (a), check_b_ = (b), check_t_ = (tol);                         \
    if (fabs(check_a_ - check_b_) <= check_t_) {                                     \
      check_passed_count++;                                                          \
    } else {                                                                         \
      check_failed_count++;                                                          \
      fprintf(stderr, "%s:%d: CHECK_NEAR failed: %s = %.17g, %s = %.17g, |diff| = %.3g > %.3g\n", \
              __FILE__, __LINE__, #a, check_a_, #b, check_b_, fabs(check_a_ - check_b_), check_t_); \
    }                                                                                \
  } while (0)

/* Process CPU seconds. The timing limits of single-threaded code use this rather than wall time, so
 * that a loaded machine (two cores shared by many jobs) does not fail them by waiting for a core. */
static inline double check_cpu_seconds(void) { return (double)clock() / CLOCKS_PER_SEC; }

static inline int check_report(const char *name) {
  printf("%s: %d passed, %d failed\n", name, check_passed_count, check_failed_count);
  return check_failed_count == 0 && check_passed_count > 0 ? 0 : 1;
}

#endif

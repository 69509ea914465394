/* test_data.h — what the C tests that read the real data share: where ../shared/data is, and a small
 * OBJ reader (v and f lines; polygons fanned; "i/j/k" and negative indices accepted). Header-only,
 * like check.h; every function is static, so a test that does not call one gets a warning-free
 * unused copy removed by the compiler. */
#ifndef SAT_TEST_DATA_H
#define SAT_TEST_DATA_H

#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* The shared data folder: $SKETCH_TRANSFER_DATA, else $SAT_SHARED_DATA (the older name), else
 * ../shared/data beside the source tree (SAT_TEST_DEFAULT_DATA, set by CMakeLists.txt). The same
 * order as the Python tests (addon/sketch_transfer/tests/prerequisites.py). */
#ifndef SAT_TEST_DEFAULT_DATA
#define SAT_TEST_DEFAULT_DATA "../shared/data"
#endif
static inline const char *test_data_dir(void) {
  const char *env = getenv("SKETCH_TRANSFER_DATA");
  if (env && *env) return env;
  env = getenv("SAT_SHARED_DATA");
  if (env && *env) return env;
  return SAT_TEST_DEFAULT_DATA;
}

/* CI=true (also 1 / yes), as .ci/run runs: a real-data check without its data fails there. */
static inline int test_data_ci(void) {
  const char *ci = getenv("CI");
  return ci && (!strcmp(ci, "true") || !strcmp(ci, "1") || !strcmp(ci, "yes") || !strcmp(ci, "TRUE"));
}

/* One line for a real-data check whose file `path` is absent: the folder looked in and how to point
 * at another. Under CI=true it counts as a failed check (a test file needs check.h for that). */
#define TEST_DATA_SKIP(test, path) test_data_skip_((test), (path), &check_failed_count)
static inline void test_data_skip_(const char *test, const char *path, int *failed) {
  printf("%s: %s not found (shared data folder %s; set SKETCH_TRANSFER_DATA=/path/to/shared/data to use "
         "another): %s\n",
         test, path, test_data_dir(), test_data_ci() ? "FAILED under CI=true" : "real-data check skipped");
  if (test_data_ci()) {
    fprintf(stderr, "%s: CI=true, so missing shared data is a failure, not a skip\n", test);
    (*failed)++;
  }
}

typedef struct test_obj {
  double *v;   /* nv x 3 */
  size_t nv;
  int32_t *f;  /* nf x 3 */
  size_t nf;
} test_obj;

static inline void test_obj_free(test_obj *m) {
  free(m->v);
  free(m->f);
  memset(m, 0, sizeof *m);
}

/* 0 on success (at least one vertex), -1 if the file cannot be read or holds no vertex. */
static inline int test_obj_read(const char *path, test_obj *m) {
  memset(m, 0, sizeof *m);
  FILE *fp = fopen(path, "r");
  if (!fp) return -1;
  size_t cap_v = 1024, cap_f = 1024;
  m->v = malloc(3 * cap_v * sizeof(double));
  m->f = malloc(3 * cap_f * sizeof(int32_t));
  char line[1024];
  while (fgets(line, sizeof line, fp)) {
    if (line[0] == 'v' && line[1] == ' ') {
      if (m->nv == cap_v) m->v = realloc(m->v, 3 * (cap_v *= 2) * sizeof(double));
      double *q = m->v + 3 * m->nv;
      if (sscanf(line + 2, "%lf %lf %lf", &q[0], &q[1], &q[2]) == 3) m->nv++;
    } else if (line[0] == 'f' && line[1] == ' ') {
      long idx[64];
      int count = 0;
      char *s = line + 2;
      while (*s && count < 64) {
        while (*s == ' ' || *s == '\t') s++;
        char *end;
        const long v = strtol(s, &end, 10);
        if (end == s) break;
        idx[count++] = v < 0 ? (long)m->nv + v : v - 1;
        s = end;
        while (*s && *s != ' ' && *s != '\t' && *s != '\n') s++;
      }
      for (int k = 1; k + 1 < count; k++) {
        if (m->nf == cap_f) m->f = realloc(m->f, 3 * (cap_f *= 2) * sizeof(int32_t));
        m->f[3 * m->nf] = (int32_t)idx[0];
        m->f[3 * m->nf + 1] = (int32_t)idx[k];
        m->f[3 * m->nf + 2] = (int32_t)idx[k + 1];
        m->nf++;
      }
    }
  }
  fclose(fp);
  if (m->nv == 0) {
    test_obj_free(m);
    return -1;
  }
  return 0;
}

#endif

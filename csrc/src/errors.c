/*
 * errors.c — status strings, stage names and the helpers that fill a sat_error: every failure of
 * the core is reported through sat_fail, with the stage, the index and one sentence.
 */
#include "sat_internal.h"

#include <stdio.h>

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

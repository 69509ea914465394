/*
 * align.c — alignment of the deformed parts and the multi-ROI average (paper §4.2 and §5.1;
 * SPEC §3.7 and §4).
 *
 * Parts are processed from the smallest rest area to the largest; each is translated so that the
 * mean of its boundary vertices meets the mean of the same vertices as deformed by the larger ROIs
 * that cover them and are not aligned yet. The largest ROI is the anchor (shift 0). The average is
 * formed after alignment, because alignment needs per-ROI positions (SPEC §1).
 * Options: covered-only (average the offset over boundary vertices that a partner covers) and
 * anchor-first (breadth-first from the anchor, each part aligned to parts already aligned, shifts
 * included) — SPEC §4 "Weaknesses and options".
 */
#include "sat_internal.h"

#include <string.h>

void sat_cover_free(sat_cover *cover) {
  if (!cover) return;
  sat_free(cover->ptr);
  sat_free(cover->part);
  sat_free(cover->row);
  sat_free(cover->omega);
  memset(cover, 0, sizeof *cover);
}

void sat_align_order(const sat_part *parts, size_t part_count, size_t *r_order) {
  for (size_t k = 0; k < part_count; k++) r_order[k] = k;
  /* insertion sort: K is small; largest area first, ties to the lower index (stable) */
  for (size_t a = 1; a < part_count; a++) {
    size_t v = r_order[a], b = a;
    while (b > 0 && parts[r_order[b - 1]].area < parts[v].area) {
      r_order[b] = r_order[b - 1];
      b--;
    }
    r_order[b] = v;
  }
}

/* Weighted mean over the partners of vertex v that `eligible` marks, each partner's position taken
 * with its shift when `with_shift`. Returns the partners' total weight (0: none). */
static double partner_mean(const sat_part *parts, const sat_cover *cover, int32_t v, size_t self,
                           const uint8_t *eligible, int with_shift, double r_p[3]) {
  double sum = 0.0;
  r_p[0] = r_p[1] = r_p[2] = 0.0;
  for (size_t e = cover->ptr[v]; e < cover->ptr[v + 1]; e++) {
    const size_t m = (size_t)cover->part[e];
    if (m == self || !eligible[m]) continue;
    const double w = cover->omega[e];
    const double *q = parts[m].V + 3 * (size_t)cover->row[e];
    for (int c = 0; c < 3; c++) r_p[c] += w * (q[c] + (with_shift ? parts[m].shift[c] : 0.0));
    sum += w;
  }
  if (sum > 0.0)
    for (int c = 0; c < 3; c++) r_p[c] /= sum;
  return sum;
}

/* Shift of part k that moves its boundary onto the eligible partners (SPEC §4). */
static void part_shift(sat_part *parts, size_t k, const sat_cover *cover, const uint8_t *eligible,
                       int with_shift, int covered_only) {
  sat_part *pk = &parts[k];
  double acc[3] = {0.0, 0.0, 0.0};
  size_t used = 0;
  for (size_t b = 0; b < pk->boundary_count; b++) {
    const int32_t row = pk->boundary[b];
    const double *v = pk->V + 3 * (size_t)row;
    double p[3];
    const double w = partner_mean(parts, cover, pk->vertex[row], k, eligible, with_shift, p);
    if (w > 0.0) {
      for (int c = 0; c < 3; c++) acc[c] += p[c] - v[c];
      used++;
    } else if (!covered_only) {
      used++; /* P_i = V_i: contributes a zero offset (the paper's rule) */
    }
  }
  for (int c = 0; c < 3; c++) pk->shift[c] = used ? acc[c] / (double)used : 0.0;
}

void sat_align_shifts(sat_part *parts, size_t part_count, const size_t *order, const sat_cover *cover,
                      sat_align_rule rule, uint8_t *r_scratch) {
  for (size_t k = 0; k < part_count; k++) parts[k].shift[0] = parts[k].shift[1] = parts[k].shift[2] = 0.0;
  if (rule == SAT_ALIGN_OFF || part_count < 2) return;
  uint8_t *eligible = r_scratch;
  if (rule == SAT_ALIGN_ANCHOR_FIRST) {
    /* Greedy breadth-first growth from the anchor: at each step align the not-yet-aligned part
     * (in area order) that has a boundary vertex covered by an aligned part. */
    memset(eligible, 0, part_count);
    eligible[order[0]] = 1;
    for (size_t step = 1; step < part_count; step++) {
      size_t pick = part_count;
      for (size_t q = 1; q < part_count && pick == part_count; q++) {
        const size_t k = order[q];
        if (eligible[k]) continue;
        for (size_t b = 0; b < parts[k].boundary_count && pick == part_count; b++) {
          const int32_t v = parts[k].vertex[parts[k].boundary[b]];
          for (size_t e = cover->ptr[v]; e < cover->ptr[v + 1]; e++)
            if ((size_t)cover->part[e] != k && eligible[cover->part[e]]) {
              pick = k;
              break;
            }
        }
      }
      if (pick == part_count) break; /* the rest does not touch the aligned set: shift 0 */
      part_shift(parts, pick, cover, eligible, 1, 1);
      eligible[pick] = 1;
    }
    return;
  }
  /* The paper's order: from the smallest to the largest, each aligned to the larger parts that are
   * not aligned yet (their shifts are still 0). */
  for (size_t q = part_count; q-- > 1;) {
    memset(eligible, 0, part_count);
    for (size_t p = 0; p < q; p++) eligible[order[p]] = 1;
    part_shift(parts, order[q], cover, eligible, 0, rule == SAT_ALIGN_COVERED_ONLY);
  }
}

void sat_average(const sat_part *parts, const sat_cover *cover, const double *X, double *r_vnew) {
  for (size_t v = 0; v < cover->vertex_count; v++) {
    double *out = r_vnew + 3 * v;
    const double *x = X + 3 * v;
    double sum = 0.0, acc[3] = {0.0, 0.0, 0.0};
    /* averaged as offsets from the base, so that parts that did not move leave it bit-exact */
    for (size_t e = cover->ptr[v]; e < cover->ptr[v + 1]; e++) {
      const sat_part *p = &parts[cover->part[e]];
      const double w = cover->omega[e];
      const double *q = p->V + 3 * (size_t)cover->row[e];
      for (int c = 0; c < 3; c++) acc[c] += w * ((q[c] - x[c]) + p->shift[c]);
      sum += w;
    }
    /* uncovered vertices (sum 0) are unchanged (SPEC §3.7) */
    for (int c = 0; c < 3; c++) out[c] = sum > 0.0 ? x[c] + acc[c] / sum : x[c];
  }
}

# SPDX-License-Identifier: GPL-3.0-or-later
"""What a bind found, per pair, in the panel's words: region sizes, weight rows that were rejected
or used a fallback, stroke points dropped by the projection, and warnings a user can act on.

Computed once, when the bind is made (stored on the Bound), never on a redraw.
"""

from mathutils import Vector

# An Inside stroke whose end reaches another part's silhouette jumps into that part: a step of
# the processed stroke this many times its median step is reported.
JUMP_FACTOR = 5.0


def dropped_points(points, view, need, surface):
    """How many of ``points`` have a ray along ``view`` (the whole line, as the core casts it) that
    crosses ``surface`` fewer than ``need`` times (1: On Surface, 2: Inside): those points are dropped
    by the core's projection (csrc/src/sketch.c)."""
    d = Vector(view).normalized()
    far = 4.0 * surface.scale
    eps = 1e-6 * surface.scale
    dropped = 0
    for p in points:
        origin = Vector(p) - d * far
        hits = 0
        for _ in range(need):
            loc = surface.bvh.ray_cast(origin, d, 2.0 * far)[0]
            if loc is None:
                break
            hits += 1
            origin = loc + d * eps
        if hits < need:
            dropped += 1
    return dropped


def largest_jump(flat):
    """(largest step / median step, fraction along the stroke where it is) of a processed stroke."""
    pts = [Vector(flat[i:i + 3]) for i in range(0, len(flat), 3)]
    steps = [(pts[i + 1] - pts[i]).length for i in range(len(pts) - 1)]
    if len(steps) < 3:
        return 0.0, 0.0
    median = sorted(steps)[len(steps) // 2]
    if median <= 0.0:
        return 0.0, 0.0
    i = max(range(len(steps)), key=steps.__getitem__)
    return steps[i] / median, (i + 0.5) / len(steps)


def _where(t):
    return "near its start" if t < 0.25 else "near its end" if t > 0.75 else "in its middle"


def pair_diagnostics(binding, k, name, stroke_notes):
    """The record of pair ``k``: counts and warnings (sentences), with an ``ok`` flag for the icon.

    ``stroke_notes``: {'source'/'target': {"points", "dropped", "placement", "mesh"}} from the bind.
    """
    info = binding.pair_info(k)
    rec = {"name": name, "source_region": info["source_roi_count"], "target_region": info["target_roi_count"],
           "rejected_rows": info["rejected_rows"], "fallback_rows": info["fallback_rows"],
           "dropped": {}, "warnings": []}
    for which in ("source", "target"):
        note = stroke_notes.get(which, {})
        dropped = note.get("dropped", 0)
        rec["dropped"][which] = dropped
        if dropped:
            rec["warnings"].append("%d of the %d points of the %s stroke miss '%s' along the stored view and "
                                   "are dropped: draw the whole stroke over the part."
                                   % (dropped, note["points"], which, note["mesh"]))
        if note.get("placement") == "INSIDE":
            ratio, t = largest_jump(binding.sketch(k, which))
            if ratio > JUMP_FACTOR:
                rec["warnings"].append("The %s stroke jumps %s (a step %.0f times its usual one): an Inside "
                                       "stroke whose end reaches another part's outline moves into that "
                                       "part; stop the stroke short of it." % (which, _where(t), ratio))
    if info["rejected_rows"]:
        if binding.info().get("transfer") == "gradient":
            # the gradient transfer only uses a row to pull its vertex toward the MVC position
            rec["warnings"].append("%d weight rows rejected (target vertices far outside the source region's "
                                   "cage): the Gradient transfer places them by the carried gradients alone; a "
                                   "smaller Target Radius or a Target Plane gives them a position to keep to."
                                   % info["rejected_rows"])
        else:
            rec["warnings"].append("%d weight rows rejected (target vertices far outside the source region's "
                                   "cage): reduce Target Radius or add a Target Plane." % info["rejected_rows"])
    if info.get("target_component", -1) >= 0 and info["target_component_size"] < binding.target_vertex_count:
        rec["warnings"].append("The target stroke lies on a separate part of the target (%d of %d vertices): "
                               "the region grows only there." % (info["target_component_size"],
                                                                 binding.target_vertex_count))
    rec["ok"] = not rec["warnings"]
    return rec


def bind_warnings(info):
    """Sentences about the whole bind (uncovered vertices, fallback rows)."""
    out = []
    uncovered = info.get("target_vertex_count", 0) - info.get("covered_vertex_count", 0)
    following = info.get("followed_vertex_count", 0) + info.get("rigid_vertex_count", 0)
    if uncovered:
        out.append("%d of %d target vertices are in no pair's region%s." % (
            uncovered, info["target_vertex_count"], "; they follow their neighbours" if following else ""))
    if info.get("fallback_rows"):
        out.append("%d weight rows used the keep-centroid or Shepard fallback." % info["fallback_rows"])
    return out

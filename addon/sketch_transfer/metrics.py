# SPDX-License-Identifier: GPL-3.0-or-later
"""Quality measures of a transfer result (bpy-free): how badly the parts tear where they meet.

The seam measure is the edge-length distortion along the ROI boundaries: for every mesh edge (i, j)
with an endpoint on the boundary of some target ROI, ``| |Y_i - Y_j| / |X_i - X_j| - 1 |``, the
relative change of its length against the rest mesh. A clean stitch keeps it near the distortion of
the source motion itself; a tear or a spike shows as a large value. Reported per frame as the maximum,
the 99th percentile and the mean.
"""

from array import array


def edges_of(triangles):
    """Undirected edges of a flat triangle index array, each once, as a flat array('i') of pairs."""
    seen = set()
    out = array("i")
    for f in range(0, len(triangles), 3):
        a, b, c = triangles[f], triangles[f + 1], triangles[f + 2]
        for u, v in ((a, b), (b, c), (c, a)):
            key = (u, v) if u < v else (v, u)
            if key not in seen:
                seen.add(key)
                out.extend(key)
    return out


def boundary_edges(edges, roi_masks):
    """Edges with an endpoint on the boundary of some ROI: an edge that crosses a ROI border or
    touches a vertex that has such an edge."""
    crossing = set()
    for mask in roi_masks:
        for e in range(0, len(edges), 2):
            u, v = edges[e], edges[e + 1]
            if mask[u] != mask[v]:
                crossing.add(u)
                crossing.add(v)
    out = array("i")
    for e in range(0, len(edges), 2):
        u, v = edges[e], edges[e + 1]
        if u in crossing or v in crossing:
            out.extend((u, v))
    return out


def edge_distortion(rest, positions, edges):
    """Sorted list of |len/len0 - 1| over the edges (flat pairs), skipping zero-length rest edges."""
    out = []
    for e in range(0, len(edges), 2):
        u, v = 3 * edges[e], 3 * edges[e + 1]
        d0 = ((rest[u] - rest[v]) ** 2 + (rest[u + 1] - rest[v + 1]) ** 2 + (rest[u + 2] - rest[v + 2]) ** 2) ** 0.5
        if d0 <= 0.0:
            continue
        d = ((positions[u] - positions[v]) ** 2 + (positions[u + 1] - positions[v + 1]) ** 2
             + (positions[u + 2] - positions[v + 2]) ** 2) ** 0.5
        out.append(abs(d / d0 - 1.0))
    out.sort()
    return out


def summary(values):
    """max, 99th percentile and mean of a sorted list (zeros when empty)."""
    if not values:
        return {"max": 0.0, "p99": 0.0, "mean": 0.0}
    return {
        "max": values[-1],
        "p99": values[min(len(values) - 1, int(0.99 * len(values)))],
        "mean": sum(values) / len(values),
    }


def seam_measure(rest, frames, triangles, roi_masks):
    """Seam measure over several frames: the per-frame summaries and the worst over all frames.

    rest: flat rest positions; frames: list of flat positions; triangles: flat indices;
    roi_masks: one bytes-like 0/1 mask over the target vertices per ROI."""
    edges = boundary_edges(edges_of(triangles), roi_masks)
    per_frame = [summary(edge_distortion(rest, f, edges)) for f in frames]
    worst = {k: max((s[k] for s in per_frame), default=0.0) for k in ("max", "p99", "mean")}
    return {"edges": len(edges) // 2, "frames": per_frame, "worst": worst}

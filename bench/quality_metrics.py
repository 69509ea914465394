# SPDX-License-Identifier: GPL-3.0-or-later
"""The measures of bench/quality.py (issues #13 and #14), as plain functions of flat position arrays.

Pure Python (array, math, zlib-free): no numpy, so that the harness and its test run wherever the engine does.
Positions are flat xyz sequences (array('d') or lists); a "frame" is one such sequence per key frame. Every
length is returned as it is; the caller divides by the target's bounding-box diagonal to report percentages.

    ground_truth_error   max / mean |Y - G| over vertices and frames, and the vertices off by more than a threshold
    edge_distortion      per frame, the mean over edges of | |e_f| / |e_rest| - 1 |   (frame against rest)
    sticking_out         vertices whose displacement is off its 1-ring's mean displacement by more than a threshold
    tip_amplitude        how far a stroke's tip moves about its root over the frames
"""

import math
from array import array


def diagonal(positions):
    """Length of the bounding-box diagonal of flat xyz positions."""
    if not len(positions):
        return 0.0
    lo = [min(positions[c::3]) for c in range(3)]
    hi = [max(positions[c::3]) for c in range(3)]
    return math.dist(lo, hi)


def edges_of(triangles):
    """The undirected edges of flat triangles as two array('i') (u < v), each edge once."""
    seen = set()
    for f in range(0, len(triangles), 3):
        a, b, c = triangles[f], triangles[f + 1], triangles[f + 2]
        for u, v in ((a, b), (b, c), (c, a)):
            if u != v:
                seen.add((u, v) if u < v else (v, u))
    ordered = sorted(seen)
    return array("i", (e[0] for e in ordered)), array("i", (e[1] for e in ordered))


def knn_edges(positions, k=6):
    """Edges of the k-nearest-neighbour graph of a point cloud (symmetrized), as edges_of returns them.
    A uniform grid with cells of about the mean spacing keeps it near-linear."""
    n = len(positions) // 3
    xs, ys, zs = positions[0::3], positions[1::3], positions[2::3]
    d = diagonal(positions)
    cell = d / max(1.0, n ** (1.0 / 3.0)) * 0.7 if n else 1.0
    grid = {}
    keys = []
    for i in range(n):
        key = (int(math.floor(xs[i] / cell)), int(math.floor(ys[i] / cell)), int(math.floor(zs[i] / cell)))
        keys.append(key)
        grid.setdefault(key, []).append(i)
    seen = set()
    for i in range(n):
        cx, cy, cz = keys[i]
        found = []
        ring = 1
        while True:
            found = []
            for gx in range(cx - ring, cx + ring + 1):
                for gy in range(cy - ring, cy + ring + 1):
                    for gz in range(cz - ring, cz + ring + 1):
                        found.extend(grid.get((gx, gy, gz), ()))
            if len(found) > k or ring > 8:
                break
            ring += 1
        x, y, z = xs[i], ys[i], zs[i]
        near = sorted(((xs[j] - x) ** 2 + (ys[j] - y) ** 2 + (zs[j] - z) ** 2, j) for j in found if j != i)[:k]
        for _d2, j in near:
            seen.add((i, j) if i < j else (j, i))
    ordered = sorted(seen)
    return array("i", (e[0] for e in ordered)), array("i", (e[1] for e in ordered))


def _lengths(positions, eu, ev):
    xs, ys, zs = positions[0::3], positions[1::3], positions[2::3]
    return [math.sqrt((xs[u] - xs[v]) ** 2 + (ys[u] - ys[v]) ** 2 + (zs[u] - zs[v]) ** 2) for u, v in zip(eu, ev)]


def edge_distortion(rest, frames, edges):
    """Per frame, the mean over edges of | |e_f| / |e_rest| - 1 | (zero-length rest edges are skipped).
    Returns the list of per-frame means."""
    eu, ev = edges
    l0 = _lengths(rest, eu, ev)
    keep = [i for i, length in enumerate(l0) if length > 0.0]
    if len(keep) != len(l0):
        eu = array("i", (eu[i] for i in keep))
        ev = array("i", (ev[i] for i in keep))
        l0 = [l0[i] for i in keep]
    inv = [1.0 / length for length in l0]
    out = []
    for frame in frames:
        lf = _lengths(frame, eu, ev)
        out.append(sum(abs(a * b - 1.0) for a, b in zip(lf, inv)) / len(inv) if inv else 0.0)
    return out


def ground_truth_error(frames, truths, threshold):
    """Distances |Y_i - G_i| over every vertex of every frame: their max and mean, the vertex and frame of the
    max, and the count of vertices off by more than `threshold` in some frame."""
    worst, worst_at, total, count = 0.0, (-1, -1), 0.0, 0
    n = len(frames[0]) // 3 if frames else 0
    off = bytearray(n)
    for f, (y, g) in enumerate(zip(frames, truths)):
        dist = [math.sqrt((a - b) ** 2 + (c - d) ** 2 + (e - h) ** 2)
                for a, b, c, d, e, h in zip(y[0::3], g[0::3], y[1::3], g[1::3], y[2::3], g[2::3])]
        m = max(dist)
        if m > worst:
            worst, worst_at = m, (dist.index(m), f)
        total += sum(dist)
        count += len(dist)
        for i, x in enumerate(dist):
            if x > threshold:
                off[i] = 1
    return {"max": worst, "mean": total / count if count else 0.0, "worst_vertex": worst_at[0],
            "worst_frame": worst_at[1], "vertices_over": sum(off)}


def sticking_out(rest, frames, edges, threshold):
    """Vertices that stick out of their neighbourhood: in some frame, the displacement D_i = Y_i - X_i is off the
    mean displacement of its graph neighbours (1-ring) by more than `threshold`. Returns (count, per-frame counts,
    the flagged vertex indices)."""
    eu, ev = edges
    n = len(rest) // 3
    degree = [0] * n
    for u, v in zip(eu, ev):
        degree[u] += 1
        degree[v] += 1
    inv_degree = [1.0 / d if d else 0.0 for d in degree]
    flagged = bytearray(n)
    t2 = threshold * threshold
    per_frame = []
    for frame in frames:
        comps = [[a - b for a, b in zip(frame[c::3], rest[c::3])] for c in range(3)]
        means = []
        for d in comps:
            s = [0.0] * n
            for u, v in zip(eu, ev):
                s[u] += d[v]
                s[v] += d[u]
            means.append([a * w for a, w in zip(s, inv_degree)])
        dx, dy, dz = comps
        mx, my, mz = means
        off = [i for i in range(n) if degree[i] and
               (dx[i] - mx[i]) ** 2 + (dy[i] - my[i]) ** 2 + (dz[i] - mz[i]) ** 2 > t2]
        per_frame.append(len(off))
        for i in off:
            flagged[i] = 1
    return sum(flagged), per_frame, [i for i in range(n) if flagged[i]]


def lagging(rest, frames, edges, floor):
    """Vertices that lag (#14's "no vertex moving less than half its neighbours' mean"): in some frame, |D_i| is
    below half the mean of |D_j| over its graph neighbours while that mean exceeds `floor` (so that parts that
    hardly move do not count). Returns (count, the flagged vertex indices)."""
    eu, ev = edges
    n = len(rest) // 3
    degree = [0] * n
    for u, v in zip(eu, ev):
        degree[u] += 1
        degree[v] += 1
    flagged = bytearray(n)
    for frame in frames:
        mag = [math.sqrt((a - b) ** 2 + (c - d) ** 2 + (e - f) ** 2) for a, b, c, d, e, f in
               zip(frame[0::3], rest[0::3], frame[1::3], rest[1::3], frame[2::3], rest[2::3])]
        s = [0.0] * n
        for u, v in zip(eu, ev):
            s[u] += mag[v]
            s[v] += mag[u]
        for i in range(n):
            if degree[i]:
                m = s[i] / degree[i]
                if m > floor and mag[i] < 0.5 * m:
                    flagged[i] = 1
    return sum(flagged), [i for i in range(n) if flagged[i]]


def edge_stretch(rest, frames, edges, limit=3.0):
    """The largest |e_f| / |e_rest| over edges and frames, and the count of edges longer than `limit` times their
    rest length in some frame (#14: no edge longer than 3x its rest length)."""
    eu, ev = edges
    l0 = _lengths(rest, eu, ev)
    worst = 0.0
    over = bytearray(len(l0))
    for frame in frames:
        for k, (a, b) in enumerate(zip(_lengths(frame, eu, ev), l0)):
            if b > 0.0:
                r = a / b
                if r > worst:
                    worst = r
                if r > limit:
                    over[k] = 1
    return worst, sum(over)


def nearest_vertex(positions, point):
    """Index of the vertex nearest to point."""
    px, py, pz = point
    best, best_i = float("inf"), -1
    for i, (x, y, z) in enumerate(zip(positions[0::3], positions[1::3], positions[2::3])):
        d = (x - px) ** 2 + (y - py) ** 2 + (z - pz) ** 2
        if d < best:
            best, best_i = d, i
    return best_i


def tip_amplitude(frames, tip, root):
    """How far the tip moves about its root over the frames: with r_f = Y_tip - Y_root in frame f and r the mean
    of r_f over the frames, max_f |r_f - r|. Independent of where the whole body goes."""
    rs = [(f[3 * tip] - f[3 * root], f[3 * tip + 1] - f[3 * root + 1], f[3 * tip + 2] - f[3 * root + 2])
          for f in frames]
    if not rs:
        return 0.0
    mean = [sum(r[c] for r in rs) / len(rs) for c in range(3)]
    return max(math.dist(r, mean) for r in rs)


def similar(positions, scale, rotation, shift):
    """s R p + t for flat positions; rotation row-major 3x3."""
    r = rotation
    out = array("d", bytes(8 * len(positions)))
    for i in range(0, len(positions), 3):
        x, y, z = positions[i], positions[i + 1], positions[i + 2]
        out[i] = scale * (r[0] * x + r[1] * y + r[2] * z) + shift[0]
        out[i + 1] = scale * (r[3] * x + r[4] * y + r[5] * z) + shift[1]
        out[i + 2] = scale * (r[6] * x + r[7] * y + r[8] * z) + shift[2]
    return out


def barycentric_carry(frame, triangles, source_triangle, barycentric):
    """Positions of points given by (triangle, barycentric coordinates) on a mesh, in one frame of that mesh:
    the ground truth of the remeshed self-transfer (every remeshed vertex rides on its rest triangle)."""
    out = array("d", bytes(8 * 3 * len(source_triangle)))
    for i, t in enumerate(source_triangle):
        a, b, c = 3 * triangles[3 * t], 3 * triangles[3 * t + 1], 3 * triangles[3 * t + 2]
        wa, wb, wc = barycentric[3 * i], barycentric[3 * i + 1], barycentric[3 * i + 2]
        for k in range(3):
            out[3 * i + k] = wa * frame[a + k] + wb * frame[b + k] + wc * frame[c + k]
    return out


def _polar_rotation(m):
    """The rotation of the polar decomposition of a 3x3 matrix (row lists), by Higham's iteration X <- (X + X^-T)
    / 2 from X = m (m with a negative determinant: the rotation nearest to -m's reflection, i.e. of m with its
    determinant's sign taken out, so that a ring turned inside out still reports a rotation)."""
    def det(a):
        return (a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1]) - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
                + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0]))
    x = [row[:] for row in m]
    if det(x) < 0.0:
        x = [[-v for v in row] for row in x]
    for _ in range(60):
        d = det(x)
        if not abs(d) > 1e-300:
            return [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
        # inverse transpose = cofactor matrix / det
        cof = [[(x[(i + 1) % 3][(j + 1) % 3] * x[(i + 2) % 3][(j + 2) % 3] -
                 x[(i + 1) % 3][(j + 2) % 3] * x[(i + 2) % 3][(j + 1) % 3]) / d for j in range(3)] for i in range(3)]
        nxt = [[0.5 * (x[i][j] + cof[i][j]) for j in range(3)] for i in range(3)]
        delta = max(abs(nxt[i][j] - x[i][j]) for i in range(3) for j in range(3))
        x = nxt
        if delta < 1e-13:
            break
    return x


def ring_rigid_residual(rest, frame, neighbours, i):
    """How far vertex i is from where its 1-ring's rigid motion takes it: |Y_i - (c_Y + R (X_i - c_X))|, c the
    ring's centroids and R the rotation that best carries the ring's rest offsets onto its frame offsets (Kabsch,
    via the polar decomposition). 0 for a vertex that turns and moves with its ring, however far; this is what
    sticking_out's and lagging's flags leave out: a sharp rest feature (a large 1-ring offset L = X_i - c_X) turned
    by theta is off its ring's mean displacement by 2 sin(theta / 2) |L| without any change of shape, and a vertex
    near the axis of its ring's turn moves less than its ring."""
    ring = neighbours[i]
    if not ring:
        return 0.0
    cx = [sum(rest[3 * j + c] for j in ring) / len(ring) for c in range(3)]
    cy = [sum(frame[3 * j + c] for j in ring) / len(ring) for c in range(3)]
    h = [[0.0] * 3 for _ in range(3)]
    for j in ring:
        a = [rest[3 * j + c] - cx[c] for c in range(3)]
        b = [frame[3 * j + c] - cy[c] for c in range(3)]
        for r in range(3):
            for c in range(3):
                h[r][c] += b[r] * a[c]
    rot = _polar_rotation(h)
    off = [rest[3 * i + c] - cx[c] for c in range(3)]
    pred = [cy[r] + sum(rot[r][c] * off[c] for c in range(3)) for r in range(3)]
    return math.dist(pred, frame[3 * i:3 * i + 3])


def neighbours_of(n, edges):
    """Each vertex's graph neighbours (lists), from edges as edges_of returns them."""
    out = [[] for _ in range(n)]
    for u, v in zip(*edges):
        out[u].append(v)
        out[v].append(u)
    return out


def rigid_flags(rest, frames, edges, vertices, flagged_in, tolerance):
    """Of the flagged vertices, those that in every frame where they are flagged (flagged_in(frame, i)) stay within
    tolerance of their 1-ring's rigid motion (ring_rigid_residual): a flag the shape does not explain."""
    nb = neighbours_of(len(rest) // 3, edges)
    rigid = []
    for i in vertices:
        worst = max((ring_rigid_residual(rest, f, nb, i) for f in frames if flagged_in(f, i, nb)), default=0.0)
        if worst <= tolerance:
            rigid.append(i)
    return rigid

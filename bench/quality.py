#!/usr/bin/env python3
# SPDX-License-Identifier: GPL-3.0-or-later
"""Transfer quality: the measuring stick of issues #13 and #14 (docs/quality.md).

  PYTHONPATH=addon python3 bench/quality.py [--cases NAME ...] [--sets NAME ...] [--options JSON]
                                            [--json OUT] [--save DIR] [--cache DIR]
  make quality                               (every case, the named option sets of docs/quality.md)

Runs each case (bench/quality_cases.py) through the real engine (jobfile -> engine.bind -> Binding.frame, what the
CLI runs) once per option set and prints one table per option set. The columns (all percentages of the target's
bounding-box diagonal unless said otherwise):

  max% mean%     error against the ground truth over every vertex of every key frame (cases with one)
  >1%            share of the target's vertices off by more than 1 % of the diagonal in some frame
  sim            (similarity case) max |Y' - S(Y)| / diagonal of the similar target, Y the remesh case's output
  dist% src%     mean over frames of the mean edge-length distortion | |e_f|/|e_rest| - 1 |, target frame against
                 the target's rest, next to the same for the source's own frames against the source's rest (the
                 key frames where every source shows its rest frame are left out of both means); a point cloud's
                 edges are those of its 6-nearest-neighbour graph
  worst%@f       the worst frame's mean distortion and that key frame
  stick          vertices whose displacement is off its 1-ring's mean displacement by > 3 % in some frame
  lag            vertices moving less than half their 1-ring's mean displacement (where that mean is > 1 %)
                 (for both, the goals' lines and the JSON also count the flagged vertices that stay within 1 % of
                 their 1-ring's rigid motion in every frame they are flagged: a sharp rest feature turned by more
                 than about 90 degrees, a vertex near the axis of its ring's turn; the shape did not change there)
  >3x            edges longer than 3 times their rest length in some frame
  rej fb         weight rows rejected by the extrapolation guard / on the keep-centroid-Shepard fallback
  covered        target vertices in some target ROI
  tail neck      tip motion amplitude ratio: the tip's motion about the stroke's root over the frames on the
                 target, over the same on the source, divided by the strokes' length ratio L_t / L_s (1 = the
                 source's motion, scaled; the goal of #13 is >= 0.5)

--options takes a JSON object: either one option dict (run as set "custom") or {"name": {options}, ...}.
--sets picks named sets (OPTION_SETS below; default: default). --json writes every number (per frame, per pair).
"""

import argparse
import json
from array import array
import math
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import quality_cases  # noqa: E402  (puts addon/ on sys.path)
import quality_metrics as qm  # noqa: E402
from sketch_transfer import engine, jobfile, objio  # noqa: E402

# Named option sets: each is applied over the job's own options.
OPTION_SETS = {
    "default": {},
    # the MVC path's own options (the default transfer, "gradient", does not use them)
    "mvc": {"transfer": "mvc"},
    "no-smoothing": {"transfer": "mvc", "solver": "none"},
    # the issue's combination that gets the remesh nearly exact on the MVC path
    "exact": {"transfer": "mvc", "hole": "keep-centroid", "align": "off", "window": 0, "solver": "none"},
    # eq. (5.2) off: the issue's remesh figures are reached only with it off (docs/quality.md)
    "eq52-off": {"transfer": "mvc", "eq52": "off"},
    "exact-eq52-off": {"transfer": "mvc", "hole": "keep-centroid", "align": "off", "window": 0, "solver": "none",
                       "eq52": "off"},
    # #14: regions split between the strokes along the surface, uncovered vertices following (fill: auto)
    "split": {"regions": "split"},
    "radius": {"regions": "radius"},
    # #13: the gradient-domain transfer
    "gradient": {"transfer": "gradient"},
    # the paths of the defaults before #13 and #14 (options this build does not know are left out: see main())
    "old-default": {"regions": "radius", "transfer": "mvc"},
}

ERROR_THRESHOLD = 0.01     # of the diagonal: a vertex is "off" when its error exceeds this in some frame
STICK_THRESHOLD = 0.03     # of the diagonal: "sticking out" of the 1-ring's mean displacement
LAG_FLOOR = 0.01           # of the diagonal: a vertex lags only where its ring moves more than this on average
RIGID_TOLERANCE = 0.01     # of the diagonal: a flagged vertex this close to its 1-ring's rigid motion is "rigid"


class LoadedCase:
    """A case's job, parsed and loaded once, with what every option set reuses: the target's edges, the source's
    own distortion, the ground truth."""

    def __init__(self, case, cache=None, every=1):
        self.case = case
        start = time.perf_counter()
        data = case.job
        if every > 1:  # --every: a quick look at every n-th key frame (the numbers are not those of the full run)
            data = dict(data, keyframes=jobfile.parse_job(data, quality_cases.REPO).keyframes[::every])
        self.job = jobfile.parse_job(data, quality_cases.REPO)
        self.loaded = jobfile.load_meshes(self.job)
        t = self.loaded.target
        self.target = engine.Mesh(t.positions, t.triangles)
        self.sources = [engine.Mesh(self.loaded.rest(s).positions, self.loaded.rest(s).triangles)
                        for s in range(len(self.job.sources))]
        self.diagonal = case.diagonal or qm.diagonal(t.positions)
        if t.triangles is not None and len(t.triangles):
            self.edges = qm.edges_of(t.triangles)
            self.graph = "mesh edges"
        else:
            self.edges = _cached_knn(t.positions, cache)
            self.graph = "6-NN graph"
        self.source_frames = [[self.loaded.source_frames[s][f].positions for f in self.job.keyframes]
                              for s in range(len(self.job.sources))]
        # the key frames at which some source is not at its rest (frame 0): distortion means are taken over these
        # (the horse gallop's frame 0001 is its rest and part of the cycle; counting it would add a zero)
        self.moving = [i for i, t in enumerate(self.job.keyframes)
                       if any(src.frame_at(t) != 0 for src in self.job.sources)] or list(range(len(self.job.keyframes)))
        self.source_distortion = []
        for s, src in enumerate(self.job.sources):
            rest = self.loaded.rest(s)
            per_frame = qm.edge_distortion(rest.positions, self.source_frames[s], qm.edges_of(rest.triangles))
            moving = [per_frame[i] for i in self.moving]
            d = qm.diagonal(rest.positions)
            stick = qm.sticking_out(rest.positions, self.source_frames[s], qm.edges_of(rest.triangles),
                                    STICK_THRESHOLD * d)[0]
            self.source_distortion.append({"name": src.name, "mean": _mean(moving), "worst": max(moving),
                                           "per_frame": per_frame, "sticking_out": stick})
        self.truth = case.truth(self.job.keyframes) if case.truth else None
        self.seconds = time.perf_counter() - start


def _option_keys():
    """The option keys this build of the engine knows (option_keys() since the option schema, OPTION_KEYS before)."""
    if hasattr(engine, "option_keys"):
        return engine.option_keys()
    return engine.OPTION_KEYS


def _cached_knn(positions, cache, k=6):
    """The k-NN graph of a point cloud, kept in the cache folder by a hash of the positions (it takes longer to
    build in Python than the transfer takes)."""
    import hashlib
    key = hashlib.sha256(positions.tobytes() if hasattr(positions, "tobytes") else bytes(str(list(positions)),
                                                                                         "ascii")).hexdigest()[:16]
    path = os.path.join(cache, f"knn{k}-{key}.json") if cache else None
    if path and os.path.exists(path):
        with open(path, encoding="utf-8") as f:
            u, v = json.load(f)
        return array("i", u), array("i", v)
    edges = qm.knn_edges(positions, k)
    if path:
        os.makedirs(cache, exist_ok=True)
        with open(path + ".partial", "w", encoding="utf-8") as f:
            json.dump([list(edges[0]), list(edges[1])], f)
        os.replace(path + ".partial", path)
    return edges


def _mean(values):
    return sum(values) / len(values) if values else 0.0


def _tip_ratio(lc, binding, k, frames):
    """Tip motion amplitude ratio of pair k (see the module docstring), with the tip / root the vertices nearest
    to the processed strokes' last / first points."""
    info = binding.pair_info(k)
    s = info["source"]
    ss, ts = binding.sketch(k, "source"), binding.sketch(k, "target")
    src_rest = lc.loaded.rest(s).positions
    s_tip, s_root = qm.nearest_vertex(src_rest, ss[-3:]), qm.nearest_vertex(src_rest, ss[:3])
    t_tip, t_root = (qm.nearest_vertex(lc.target.positions, ts[-3:]),
                     qm.nearest_vertex(lc.target.positions, ts[:3]))
    a_s = qm.tip_amplitude(lc.source_frames[s], s_tip, s_root)
    a_t = qm.tip_amplitude(frames, t_tip, t_root)
    lengths = info["target_length"] / info["source_length"]
    ratio = (a_t / a_s) / lengths if a_s > 0 and lengths > 0 else None
    return {"ratio": ratio, "target_amplitude": a_t, "source_amplitude": a_s, "length_ratio": lengths,
            "target_tip": t_tip, "source_tip": s_tip}


def run_case(lc, options, reference_frames=None):
    """Binds and evaluates one loaded case under options (over the job's own); returns (result dict, frames)."""
    job = lc.job
    merged = dict(job.options)
    for key, value in options.items():
        if key == "smoothing" and isinstance(value, dict):
            merged["smoothing"] = {**merged.get("smoothing", {}), **value}
        else:
            merged[key] = value
    start = time.perf_counter()
    binding = engine.bind(lc.target, lc.sources, job.pairs, merged, names=job.pair_names)
    try:
        bind_seconds = time.perf_counter() - start
        frames = [binding.frame([lc.source_frames[s][i] for s in range(len(lc.sources))])
                  for i in range(len(job.keyframes))]
        frame_seconds = _mean(binding.frame_seconds)
        info = binding.info()
        covered = bytearray(lc.target.vertex_count)
        for k in range(binding.pair_count):
            mask = binding.roi(k, "target")
            covered = bytearray(a | b for a, b in zip(covered, mask))
        pairs = []
        tips = {}
        for k in range(binding.pair_count):
            p = binding.pair_info(k)
            pairs.append({"name": job.pair_names[k], "rejected_rows": p["rejected_rows"],
                          "fallback_rows": p["fallback_rows"], "target_roi": p["target_roi_count"],
                          "source_roi": p["source_roi_count"], "target_radius": p["target_radius"],
                          "source_radius": p["source_radius"]})
            for part in ("tail", "neck"):
                if part in job.pair_names[k] and part not in tips:
                    tips[part] = _tip_ratio(lc, binding, k, frames)
    finally:
        binding.close()
    d = lc.diagonal
    rest = lc.target.positions
    per_frame = qm.edge_distortion(rest, frames, lc.edges)
    moving = [per_frame[i] for i in lc.moving]
    worst_frame = max(lc.moving, key=per_frame.__getitem__)
    stick, stick_per_frame, stick_vertices = qm.sticking_out(rest, frames, lc.edges, STICK_THRESHOLD * d)
    lag, lag_vertices = qm.lagging(rest, frames, lc.edges, LAG_FLOOR * d)
    stretch, long_edges = qm.edge_stretch(rest, frames, lc.edges, 3.0)
    # of the flagged vertices, those that turn and move with their 1-ring (qm.ring_rigid_residual): the flag is
    # then the measure's, not the shape's (a sharp rest feature turned by more than about 90 degrees; a vertex
    # near the axis of its ring's turn)

    def _disp(f, i):
        return [f[3 * i + c] - rest[3 * i + c] for c in range(3)]

    def _stuck(f, i, nb):
        if not nb[i]:
            return False
        m = [sum(_disp(f, j)[c] for j in nb[i]) / len(nb[i]) for c in range(3)]
        return math.dist(_disp(f, i), m) > STICK_THRESHOLD * d

    def _lags(f, i, nb):
        if not nb[i]:
            return False
        m = sum(math.hypot(*_disp(f, j)) for j in nb[i]) / len(nb[i])
        return m > LAG_FLOOR * d and math.hypot(*_disp(f, i)) < 0.5 * m
    stick_rigid = qm.rigid_flags(rest, frames, lc.edges, stick_vertices, _stuck, RIGID_TOLERANCE * d)
    lag_rigid = qm.rigid_flags(rest, frames, lc.edges, lag_vertices, _lags, RIGID_TOLERANCE * d)
    result = {
        "options": merged,
        "bind_seconds": bind_seconds,
        "frame_ms": 1e3 * frame_seconds,
        "target_vertices": lc.target.vertex_count,
        "diagonal": d,
        "covered": info["covered_vertex_count"],
        "transfer": info["transfer"],  # the transfer that ran (a point cloud runs "mvc")
        "weight_nonzeros": info["weight_nonzeros"],  # 0: no MVC row was computed (gradient_anchor "surface")
        "gradient_uncovered": info["gradient_uncovered"],
        "rejected_rows": info["rejected_rows"],
        "fallback_rows": info["fallback_rows"],
        "pairs": pairs,
        "distortion": {"mean": _mean(moving), "worst": per_frame[worst_frame],
                       "worst_frame": job.keyframes[worst_frame], "per_frame": per_frame,
                       "frames_averaged": len(moving), "graph": lc.graph},
        "source_distortion": [{k: v for k, v in s.items()} for s in lc.source_distortion],
        "sticking_out": {"count": stick, "per_frame": stick_per_frame, "vertices": stick_vertices[:200],
                         "rigid": len(stick_rigid), "rigid_vertices": stick_rigid[:200]},
        "lagging": {"count": lag, "vertices": lag_vertices[:200], "rigid": len(lag_rigid),
                    "rigid_vertices": lag_rigid[:200]},
        "stretch": {"max": stretch, "edges_over_3x": long_edges},
        "tips": tips,
    }
    if lc.truth is not None:
        e = qm.ground_truth_error(frames, lc.truth, ERROR_THRESHOLD * d)
        result["truth"] = {"max": e["max"] / d, "mean": e["mean"] / d,
                           "over_1pct": e["vertices_over"] / lc.target.vertex_count,
                           "worst_vertex": e["worst_vertex"], "worst_frame": job.keyframes[e["worst_frame"]],
                           "worst_vertex_covered": bool(covered[e["worst_vertex"]])}
        if not all(covered):
            # the same over the covered vertices only: what the uncovered ones (at rest) add
            keep = [i for i in range(lc.target.vertex_count) if covered[i]]
            pick = lambda f: [f[3 * i + c] for i in keep for c in range(3)]  # noqa: E731
            ec = qm.ground_truth_error([pick(y) for y in frames], [pick(g) for g in lc.truth], ERROR_THRESHOLD * d)
            result["truth"]["covered_only"] = {"max": ec["max"] / d, "mean": ec["mean"] / d,
                                               "over_1pct": ec["vertices_over"] / len(keep)}
    if lc.case.reference is not None and reference_frames is not None:
        _name, s, r, t = lc.case.reference
        images = [qm.similar(y, s, r, t) for y in reference_frames]
        e = qm.ground_truth_error(frames, images, ERROR_THRESHOLD * d)
        result["similarity"] = {"max": e["max"] / d, "mean": e["mean"] / d}
    return result, frames


# ------------------------------------------------------------------------------------------------
# Printing
# ------------------------------------------------------------------------------------------------

def _pct(x, digits=2):
    return "-" if x is None else f"{100.0 * x:.{digits}f}"


HEADER = (f"{'case':17s} {'max%':>6s} {'mean%':>7s} {'>1%':>5s} {'sim':>7s} {'dist%':>6s} {'src%':>6s} "
          f"{'worst%@f':>9s} {'stick':>5s} {'lag':>5s} {'>3x':>5s} {'rej':>6s} {'fb':>6s} {'covered':>13s} {'tail':>5s} {'neck':>5s} "
          f"{'transfer':>8s} {'bind s':>6s} {'ms/fr':>6s}")


def format_row(name, r):
    tr = r.get("truth")
    sim = r.get("similarity")
    dist = r["distortion"]
    src = ",".join(_pct(s["mean"], 1) for s in r["source_distortion"])
    tips = r["tips"]

    def tip(part):
        t = tips.get(part)
        return "-" if t is None or t["ratio"] is None else f"{t['ratio']:.2f}"
    cols = [
        _pct(tr["max"]) if tr else "-",
        _pct(tr["mean"], 4) if tr else "-",
        _pct(tr["over_1pct"], 1) if tr else "-",
        f"{sim['max']:.1e}" if sim else "-",
        _pct(dist["mean"], 1),
        src,
        f"{_pct(dist['worst'], 1)}@{dist['worst_frame']}",
        str(r["sticking_out"]["count"]),
        str(r["lagging"]["count"]),
        str(r["stretch"]["edges_over_3x"]),
        str(r["rejected_rows"]),
        str(r["fallback_rows"]),
        f"{r['covered']}/{r['target_vertices']}",
        tip("tail"),
        tip("neck"),
        r.get("transfer", "-"),
        f"{r['bind_seconds']:.2f}",
        f"{r['frame_ms']:.1f}",
    ]
    widths = (6, 7, 5, 7, 6, 6, 9, 5, 5, 5, 6, 6, 13, 5, 5, 8, 6, 6)
    return f"{name:17s} " + " ".join(f"{c:>{w}s}" for c, w in zip(cols, widths))


def markdown(results):
    """The tables as Markdown (for docs/quality.md): one per option set."""
    lines = []
    cols = ("case", "max %", "mean %", "> 1 %", "sim", "dist %", "source %", "worst % @ frame", "stick", "lag",
            "> 3x", "rejected", "fallback", "covered", "tail", "neck", "transfer")
    for set_name, block in results.items():
        lines.append(f"**{set_name}** `{json.dumps(block['options'])}`")
        lines.append("")
        lines.append("| " + " | ".join(cols) + " |")
        lines.append("|" + "---|" * len(cols))
        for n, r in block["cases"].items():
            if "error" in r:
                lines.append(f"| {n} | bind fails: {r['error']} |" + " |" * (len(cols) - 2))
                continue
            row = format_row(n, r).split()
            # format_row's columns, with covered kept as one token; drop the two timing columns
            lines.append("| " + " | ".join(row[:len(cols)]) + " |")
        lines.append("")
        if block.get("goals"):
            lines.append("Goals measured here:")
            lines.append("")
            mark = {True: "met", False: "**not met**", None: "-"}
            for g in block["goals"]:
                lines.append(f"- {g['issue']} {mark[g['met']]}: {g['goal']}: {g['value']}")
            lines.append("")
    return "\n".join(lines)


def goals(cases):
    """The goals of #13 and #14 that these cases measure, for one option set: (issue, goal, value, met) rows;
    met is None where a case is missing or failed."""
    rows = []

    def get(name):
        r = cases.get(name)
        return r if r and "error" not in r else None

    def add(issue, goal, value, met):
        rows.append((issue, goal, value, met))
    for name in ("remesh", "remesh-auto"):
        r = get(name)
        if r:
            t = r["truth"]
            add("#13.1", f"{name}: worst <= 0.1 %, mean <= 0.01 % of the diagonal",
                f"{100 * t['max']:.3g} %, {100 * t['mean']:.3g} %", t["max"] <= 0.001 and t["mean"] <= 0.0001)
    r = get("similar")
    if r and "similarity" in r:
        add("#13.2", "similarity: output = similar image to 1e-9", f"{r['similarity']['max']:.2g}",
            r["similarity"]["max"] <= 1e-9)
    for name in ("horse-camel", "horse-camel-auto", "cat-lion"):
        if name not in cases:
            continue
        r = get(name)
        if not r:
            add("#13.3", f"{name}: binds", cases[name]["error"], False)
            continue
        src = r["source_distortion"][0]["mean"]
        dist = r["distortion"]
        add("#13.3", f"{name}: mean distortion <= source's own", f"{100 * dist['mean']:.1f} % vs {100 * src:.1f} %",
            dist["mean"] <= src)
        add("#13.3", f"{name}: no frame above 1.5 x source's own", f"{100 * dist['worst']:.1f} % vs "
            f"{150 * src:.1f} %", dist["worst"] <= 1.5 * src)
        so = r["sticking_out"]
        add("#13.3", f"{name}: no vertex sticking out", f"{so['count']}" +
            (f" ({so['rigid']} of them with their 1-ring's rigid motion)" if so.get("rigid") else ""),
            so["count"] == 0)
        add("#13.3", f"{name}: no rejected or fallback row", f"{r['rejected_rows']} / {r['fallback_rows']}",
            r["rejected_rows"] == 0 and r["fallback_rows"] == 0)
        for part in ("tail", "neck"):
            tip = r["tips"].get(part)
            if tip and tip["ratio"] is not None:
                add("#13.3", f"{name}: the {part} moves (ratio >= 0.5)", f"{tip['ratio']:.2f}", tip["ratio"] >= 0.5)
    for name in ("cat-lion", "horse-cyberware", "horse-camel-auto"):
        r = get(name)
        if r:
            add("#14", f"{name}: every vertex in a region", f"{r['covered']}/{r['target_vertices']}",
                r["covered"] == r["target_vertices"])
    r = get("cat-lion")
    if r:
        lg = r["lagging"]
        add("#14", "cat-lion: no vertex lags, no edge > 3x its rest", f"{lg['count']} lag" +
            (f" ({lg['rigid']} of them with their 1-ring's rigid motion)" if lg.get("rigid") else "") +
            f", {r['stretch']['edges_over_3x']} long (max {r['stretch']['max']:.1f}x)",
            r["lagging"]["count"] == 0 and r["stretch"]["edges_over_3x"] == 0)
    a, b = get("horse-camel-auto"), get("horse-camel")
    if a and b:
        add("#14", "horse-camel without planes at least as good as with", f"{100 * a['distortion']['mean']:.1f} % vs "
            f"{100 * b['distortion']['mean']:.1f} %, {a['rejected_rows'] + a['fallback_rows']} vs "
            f"{b['rejected_rows'] + b['fallback_rows']} rows", a["distortion"]["mean"] <= b["distortion"]["mean"]
            and a["rejected_rows"] + a["fallback_rows"] <= b["rejected_rows"] + b["fallback_rows"])
    return rows


def format_goals(rows):
    mark = {True: "met", False: "NOT met", None: "-"}
    return "\n".join(f"  {issue:6s} {mark[met]:8s} {goal}: {value}" for issue, goal, value, met in rows)


def format_pairs(name, r):
    parts = [f"{p['name']} {p['rejected_rows']}/{p['fallback_rows']}" for p in r["pairs"]
             if p["rejected_rows"] or p["fallback_rows"]]
    return f"  {name}: rejected/fallback per pair: " + (", ".join(parts) if parts else "none")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cases", nargs="+", metavar="NAME", help=f"cases to run (of {', '.join(quality_cases.CASES)})")
    ap.add_argument("--sets", nargs="+", metavar="NAME", help=f"named option sets (of {', '.join(OPTION_SETS)})")
    ap.add_argument("--options", metavar="JSON", help="an options object, or {name: options, ...}")
    ap.add_argument("--json", metavar="OUT", help="write every number to OUT")
    ap.add_argument("--markdown", metavar="OUT", help="write the tables as Markdown to OUT")
    ap.add_argument("--save", metavar="DIR", help="write the output frames as DIR/CASE/SET/frame_NNNN.obj")
    ap.add_argument("--every", type=int, default=1, metavar="N",
                    help="only every N-th key frame (a quick look; not comparable with full runs)")
    ap.add_argument("--cache", metavar="DIR", help="cache of derived meshes (default $SAT_QUALITY_CACHE or "
                                                   "build/quality)")
    args = ap.parse_args(argv)
    t_start = time.perf_counter()
    load_start = os.getloadavg()
    if quality_cases.shared_data() is None:
        print("quality: shared data not found (../shared/data, or set $SKETCH_TRANSFER_DATA); nothing to measure",
              file=sys.stderr)
        return 2
    cache = os.path.abspath(args.cache) if args.cache else quality_cases.default_cache()
    names = args.cases or list(quality_cases.CASES)
    for n in names:
        if n not in quality_cases.CASES:
            ap.error(f"unknown case {n!r} (known: {', '.join(quality_cases.CASES)})")
    sets = {}
    for s in args.sets or ([] if args.options else ["default"]):
        if s not in OPTION_SETS:
            ap.error(f"unknown option set {s!r} (known: {', '.join(OPTION_SETS)})")
        sets[s] = OPTION_SETS[s]
        if s == "old-default":  # before #13 / #14 landed, their options are unknown and their paths the only ones
            sets[s] = {k: v for k, v in sets[s].items() if k in _option_keys()}
    if args.options:
        given = json.loads(args.options)
        if not isinstance(given, dict):
            ap.error("--options: expected a JSON object")
        if given and all(isinstance(v, dict) for v in given.values()) and not set(given) & set(engine.option_keys()):
            sets.update(given)
        else:
            sets["custom"] = given
    if "similar" in names and "remesh" not in names:
        names.insert(names.index("similar"), "remesh")  # its reference

    cases = {}
    for n in names:
        built = quality_cases.CASES[n](cache) if n != "similar" else \
            quality_cases.similar_horse(cache, cases["remesh"].case if "remesh" in cases else None)
        if built is None:
            print(f"quality: case {n}: its example job is missing; skipped", file=sys.stderr)
            continue
        lc = LoadedCase(built, cache, args.every)
        cases[n] = lc
        print(f"quality: {n}: {built.description}; {lc.target.vertex_count} target vertices, "
              f"{len(lc.job.keyframes)} key frames, loaded in {lc.seconds:.1f} s", file=sys.stderr, flush=True)

    results = {}
    for set_name, options in sets.items():
        print(f"\noption set {set_name}: {json.dumps(options)}")
        print(HEADER)
        outputs = {}
        results[set_name] = {"options": options, "cases": {}}
        for n, lc in cases.items():
            ref = outputs.get(lc.case.reference[0]) if lc.case.reference else None
            try:
                r, frames = run_case(lc, options, ref)
            except engine.EngineError as e:
                print(f"{n:17s} FAILED: {e}", flush=True)
                results[set_name]["cases"][n] = {"error": str(e)}
                continue
            outputs[n] = frames
            results[set_name]["cases"][n] = r
            print(format_row(n, r), flush=True)
            if args.save:
                folder = os.path.join(args.save, n, set_name)
                os.makedirs(folder, exist_ok=True)
                for i, y in enumerate(frames):
                    objio.write_obj(os.path.join(folder, f"frame_{lc.job.keyframes[i]:04d}.obj"), y,
                                    lc.loaded.target)
        for n in cases:
            r = results[set_name]["cases"].get(n)
            if r and "pairs" in r:
                print(format_pairs(n, r))
        rows = goals(results[set_name]["cases"])
        results[set_name]["goals"] = [{"issue": i, "goal": g, "value": v, "met": m} for i, g, v, m in rows]
        if rows:
            print(f"  goals of #13 / #14 under {set_name}:")
            print(format_goals(rows))
    seconds = time.perf_counter() - t_start
    load_end = os.getloadavg()
    if args.every > 1:
        print(f"\nquality: every {args.every}th key frame only: not comparable with a full run")
    print(f"\nquality: {len(cases)} cases x {len(sets)} option sets in {seconds:.0f} s; load average "
          f"{load_start[0]:.1f} at the start, {load_end[0]:.1f} at the end ({os.cpu_count()} cores)")
    for path in (args.markdown, args.json):
        if path and os.path.dirname(path):
            os.makedirs(os.path.dirname(path), exist_ok=True)
    if args.markdown:
        with open(args.markdown, "w", encoding="utf-8") as f:
            f.write(markdown(results) + "\n")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump({"format": "sketch-transfer-quality/1", "seconds": seconds,
                       "load_average": [load_start[0], load_end[0]], "cpu_count": os.cpu_count(),
                       "thresholds": {"error": ERROR_THRESHOLD, "sticking_out": STICK_THRESHOLD},
                       "sets": results}, f, indent=1)
            f.write("\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())

# SPDX-License-Identifier: GPL-3.0-or-later
"""Sketch Transfer benchmark suite (issues 7 and 19): stage timings, solvers, scaling, memory, Surface Deform.

    PYTHONPATH=addon /usr/bin/python3 bench/run.py [--quick] [--out bench/results/DATE.json]

Cases (each in its own child process, so that its peak memory, ru_maxrss from wait4, is its own):
  - horse gallop (8,431 vertices) -> camel (21,887) with the 8 pairs of examples/horse-camel/job.json
    and with 30 pairs (meshgen.pairs_30), in four modes: the MVC transfer with the solvers 'umfpack',
    'cholmod' and 'none' (no smoothing), and the gradient-domain transfer ('gradient', CHOLMOD);
  - the 8-pair job on the camel midpoint-subdivided once (87,585 vertices) and twice (350,381; skipped
    by --quick), the same four modes;
The goals are judged on the default mode (the core's default transfer; recorded as "default_mode").
  - Blender's Surface Deform (bench/surface_deform.py, headless) on each of those targets.
Each engine case binds `binds` times (the first, cold, bind is reported; the median of the others is
kept as "bind_warm") and evaluates a warm-up key frame and then `frames`
key frames (median); per frame = the core's frame call = deform + align + smooth, no file I/O.

Writes the results as JSON (--out), a log-log plot of seconds against vertex count (--png, default
the JSON's name with .png) and prints the tables (also stored in the JSON as "tables").
The add-on package is copied to a private folder first, so a rebuild of _sat.abi3.so by someone
else during the run cannot mix two builds in one result; its SHA-256 is recorded.
"""

import argparse
import datetime
import hashlib
import json
import math
import os
import platform
import re
import resource
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
sys.path.insert(0, HERE)
sys.path.append(os.path.join(REPO, "addon"))  # after PYTHONPATH: a snapshot given there wins

import meshgen  # noqa: E402
import plot  # noqa: E402

PYTHON = sys.executable or "/usr/bin/python3"
# The modes a case runs in: the MVC transfer (the paper's) with each smoothing solver, and the
# gradient-domain transfer ("gradient": transfer "gradient" with the core's default anchor, its own
# system factored by CHOLMOD; "gradient-surface" and "gradient-fit": the same with gradient_anchor
# "surface" or "fit", placements without MVC rows, not run unless asked for with --solvers).
# The name stays "solver" in the results so that older result files still read.
SOLVERS = ("umfpack", "cholmod", "none", "gradient", "gradient-surface", "gradient-fit")
DEFAULT_SOLVERS = ("umfpack", "cholmod", "none", "gradient")
MODE_OPTIONS = {"umfpack": {"transfer": "mvc"}, "cholmod": {"transfer": "mvc"}, "none": {"transfer": "mvc"},
                "gradient": {"transfer": "gradient"},
                "gradient-surface": {"transfer": "gradient", "gradient_anchor": "surface"},
                "gradient-fit": {"transfer": "gradient", "gradient_anchor": "fit"}}
# The goals are judged on the mode a user gets by default: the core's default transfer (CHOLMOD being
# the default solver, chosen by measurement in docs/smoothing.md); main() sets it from the snapshot's
# option defaults, --report from the result file (files before 2026-12-18 15:00: "cholmod").
DEFAULT_SOLVER = "cholmod"


def mode_solver(mode):
    """The core's solver option of a mode."""
    return "cholmod" if mode.startswith("gradient") else mode


def default_mode(env):
    """'gradient' when the snapshot's default transfer is the gradient-domain one, else 'cholmod'."""
    out = subprocess.run([PYTHON, "-c", "from sketch_transfer import engine; import json; "
                          "print(json.dumps(engine._core().options_defaults().get('transfer')))"],
                         env=env, capture_output=True, text=True)
    try:
        return "gradient" if json.loads(out.stdout) == "gradient" else "cholmod"
    except ValueError:
        return "cholmod"


def weight_bytes(counts):
    """Bytes the deform stage reads per frame: a double and an int32 per weight, four doubles and an
    int32 per far-field term (counts from results before far-field compression have no such key)."""
    return 12 * counts["weight_nonzeros"] + 36 * counts.get("weight_far_entries", 0)


def growth_reason(small, large, factor):
    """Which bind stages grew faster than the vertex count, with their factors."""
    grown = sorted(((large[s] / small[s], s) for s in small if small[s] > 0.05 * sum(small.values())), reverse=True)
    parts = [f"{s} x{g:.1f} ({small[s]:.2f} -> {large[s]:.1f} s)" for g, s in grown if g > 1.15 * factor]
    return ("grew faster than the vertices (x%.0f): " % factor + ", ".join(parts)) if parts else \
        "no single stage: the sum of the stages' overheads"


def weight_text(counts):
    far = counts.get("weight_far_entries", 0)
    return (f"{counts['weight_nonzeros'] / 1e6:.1f} M weights" + (f" + {far / 1e6:.1f} M far terms" if far else ""))

# The paper's Table 2 (per key frame, 2.4 GHz CPU, 2008): sketch, mapping, deformation, smoothing.
PAPER = [
    {"figure": "Fig. 11", "pairs": 2, "vertices": None, "sketch": 2.07, "mapping": 0.01, "mapping_lt": True,
     "deformation": 0.56, "smoothing": 0.51},
    {"figure": "Fig. 12", "pairs": 1, "vertices": None, "sketch": 1.73, "mapping": 0.28, "deformation": 7.24,
     "smoothing": 3.53},
    {"figure": "Fig. 13 (cart)", "pairs": 30, "vertices": 24034, "sketch": 22.99, "mapping": 18.95,
     "deformation": 90.64, "smoothing": 20.41},
    {"figure": "Fig. 15", "pairs": 1, "vertices": None, "sketch": 2.77, "mapping": 0.36, "deformation": 63.01,
     "smoothing": 49.00},
]

GOALS = {  # issue 19
    "frame_24k_30": 0.016,  # s per key frame, ~24k vertices, 30 pairs
    "frame_24k_8": 0.010,   # s per key frame, ~24k vertices, 8 pairs
    "bind_24k_30": 1.5,     # s
    "bind_400k": 30.0,      # s
    "memory_400k": 4.0,     # GB
    "vs_surface_deform": 2.5,  # our 30-pair frame against Surface Deform's frame (the modifier's own work)
}


# ------------------------------------------------------------------------------------------------
# Plan
# ------------------------------------------------------------------------------------------------

def frame_list(count, total=24):
    """`count` distinct key frames spread over the gallop (frame 0, the rest pose, is the warm-up)."""
    if count >= total - 1:
        return list(range(1, total))
    return sorted({1 + round(i * (total - 2) / max(count - 1, 1)) for i in range(count)})


def plan(args):
    """The cases to run, in order: per level the engine cases (pair sets x solvers), then Surface
    Deform, which animates its target with frames one of those cases wrote."""
    levels = args.levels if args.levels is not None else ([0, 1] if args.quick else [0, 1, 2])
    reps = {  # level: (binds, frames)
        0: (2, 5) if args.quick else (3, 9),
        1: (1, 3) if args.quick else (2, 5),
        2: (1, 3),
    }
    cases = []
    for level in levels:
        binds, frames = reps.get(level, (1, 3))
        if args.binds:
            binds = args.binds
        if args.frames:
            frames = args.frames
        pair_sets = [8, 30] if level == 0 else [8]
        pair_sets = [p for p in pair_sets if p in args.pairs]
        for npairs in pair_sets:
            for solver in args.solvers:
                cases.append({"kind": "engine", "name": f"L{level}-p{npairs}-{solver}", "level": level,
                              "pairs": npairs, "solver": solver, "binds": binds, "frames": frame_list(frames),
                              "warmup": 0})
        if not args.skip_blender:
            cases.append({"kind": "surface_deform", "name": f"L{level}-surface-deform", "level": level,
                          "repeat": max(binds, 2), "count": 24 if level < 2 else 12})
    if args.only:
        cases = [c for c in cases if re.search(args.only, c["name"])]
    return cases


# ------------------------------------------------------------------------------------------------
# Environment
# ------------------------------------------------------------------------------------------------

def sha256(path):
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def snapshot_package(dest):
    """Copies addon/sketch_transfer (without tests) to dest and checks that the copy imports; retries
    for a while, since another engineer may be relinking the module at this moment."""
    src = os.path.join(REPO, "addon", "sketch_transfer")
    last = ""
    for _ in range(30):
        target = os.path.join(dest, "sketch_transfer")
        shutil.rmtree(target, ignore_errors=True)
        shutil.copytree(src, target, ignore=shutil.ignore_patterns("tests", "__pycache__", "*.tmp"))
        check = subprocess.run([PYTHON, "-c", "import sketch_transfer._sat, sketch_transfer.engine"],
                               env=dict(os.environ, PYTHONPATH=dest), capture_output=True, text=True)
        if check.returncode == 0:
            return os.path.join(target, "_sat.abi3.so")
        last = check.stderr.strip().splitlines()[-1] if check.stderr.strip() else "unknown error"
        time.sleep(10)
    raise SystemExit(f"the compiled module does not import (tried 30 times over 5 minutes): {last}")


def blas_in_use(env, module):
    """Which BLAS the engine cases run: linked into the module (a static build has dgemm_ in its own
    symbol table), or the shared library the process maps."""
    try:
        with open(module, "rb") as f:
            if b"dgemm_\x00" in f.read() and b"libblas.so" not in open(module, "rb").read():
                return "static, linked into _sat.abi3.so (Debian libblas.a, the reference BLAS)"
    except OSError:
        pass
    probe = ("import sketch_transfer._sat\n"
             "for line in open('/proc/self/maps'):\n"
             "    if 'blas' in line.split('/')[-1]:\n"
             "        print(line.split()[-1]); break\n")
    out = subprocess.run([PYTHON, "-c", probe], env=env, capture_output=True, text=True).stdout.strip()
    return os.path.realpath(out) if out else "unknown"


def git(*args):
    try:
        return subprocess.run(["git", "-C", REPO, *args], capture_output=True, text=True, timeout=30).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return ""


def machine():
    info = {"platform": platform.platform(), "python": platform.python_version(), "cpus": os.cpu_count()}
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True).stdout
        for line in out.splitlines():
            key, _, value = line.partition(":")
            if key.strip() in ("Model name", "CPU(s)", "Thread(s) per core", "Core(s) per socket", "CPU max MHz",
                               "L2 cache", "L3 cache", "BogoMIPS"):
                info[key.strip()] = value.strip()
    except OSError:
        pass
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemTotal:"):
                    info["memory_gb"] = round(int(line.split()[1]) / 2 ** 20, 1)
    except OSError:
        pass
    try:
        with open("/proc/cpuinfo") as f:
            mhz = [float(line.split(":")[1]) for line in f if line.startswith("cpu MHz")]
        if mhz:
            info["cpu_mhz"] = round(statistics.median(mhz))
    except (OSError, ValueError):
        pass
    return info


# ------------------------------------------------------------------------------------------------
# Children
# ------------------------------------------------------------------------------------------------

def run_child(argv, env, timeout, mem_limit_bytes, log_path):
    """Runs argv with its output in log_path; returns {outcome: exit status or what stopped it,
    seconds, maxrss_kb (wait4's ru_maxrss), cpu (user + sys seconds), load_before, load_after}. The
    address-space limit (if any) applies to the child only."""

    def limit():
        if mem_limit_bytes:
            resource.setrlimit(resource.RLIMIT_AS, (mem_limit_bytes, mem_limit_bytes))
        os.setsid()  # its own process group: a timeout kills the child and whatever it started

    load0 = os.getloadavg()
    t0 = time.perf_counter()
    with open(log_path, "w") as log:
        proc = subprocess.Popen(argv, env=env, stdout=log, stderr=subprocess.STDOUT, preexec_fn=limit)
        status, usage, killed = None, None, None
        while True:
            pid, st, usage = os.wait4(proc.pid, os.WNOHANG)
            if pid:
                status = st
                break
            if time.perf_counter() - t0 > timeout:
                killed = f"timeout after {timeout:.0f} s"
                os.killpg(proc.pid, signal.SIGKILL)
                _, status, usage = os.wait4(proc.pid, 0)
                break
            time.sleep(0.1)
        proc.returncode = 0  # reaped above; keeps Popen from waiting again
    seconds = time.perf_counter() - t0
    if killed:
        outcome = killed
    elif os.WIFSIGNALED(status):
        outcome = f"killed by signal {os.WTERMSIG(status)}"
    else:
        outcome = os.WEXITSTATUS(status)
    return {"outcome": outcome, "seconds": seconds, "maxrss_kb": usage.ru_maxrss,
            "cpu": usage.ru_utime + usage.ru_stime, "load_before": load0, "load_after": os.getloadavg()}


def tail(path, lines=6):
    try:
        with open(path, errors="replace") as f:
            return [line.rstrip() for line in f.readlines()[-lines:]]
    except OSError:
        return []


def remove_stale(*paths):
    for p in paths:
        if os.path.exists(p):
            os.remove(p)


def run_engine(case, env, args, work, dumps):
    out = os.path.join(work, case["name"] + ".json")
    remove_stale(out)
    spec = {k: case[k] for k in ("level", "pairs", "binds", "frames", "warmup")}
    spec["solver"] = mode_solver(case["solver"])
    spec["options"] = dict(MODE_OPTIONS.get(case["solver"], {}))
    if args.threads is not None:
        spec["threads"] = args.threads
    dump = os.path.join(work, f"frames-L{case['level']}.f64")
    if case["pairs"] == 8 and case["level"] not in dumps:
        remove_stale(dump)
        spec["dump"] = dump
        spec["dump_count"] = 8
    timeout = args.timeout_large if case["level"] >= 2 else args.timeout
    child = run_child([PYTHON, os.path.join(HERE, "engine_case.py"), json.dumps(spec), "--out", out], env,
                      timeout, int(args.mem_limit_gb * 2 ** 30), out + ".log")
    result = {"name": case["name"], "kind": "engine", "level": case["level"], "pairs": case["pairs"],
              "solver": case["solver"], "child": child}
    if child["outcome"] == 0 and os.path.exists(out):
        with open(out) as f:
            result["raw"] = json.load(f)
        result["summary"] = summarize_engine(result["raw"], child)
        if "dump" in spec and os.path.exists(dump):
            dumps[case["level"]] = {"path": dump, "solver": case["solver"]}
    else:
        result["error"] = tail(out + ".log")
    return result


def run_surface_deform(case, args, work, dumps):
    paths = meshgen.prepare_target(case["level"])
    out = os.path.join(work, case["name"] + ".json")
    remove_stale(out)
    argv = [args.blender, "-b", "--factory-startup", "--python-exit-code", "1", "--python",
            os.path.join(HERE, "surface_deform.py"), "--", "--pos", paths["pos"], "--tri", paths["tri"],
            "--repeat", str(case["repeat"]), "--count", str(case["count"]), "--out", out]
    if case["level"] in dumps:
        argv += ["--frames", dumps[case["level"]]["path"]]
    child = run_child(argv, dict(os.environ), args.timeout, 0, out + ".log")
    result = {"name": case["name"], "kind": "surface_deform", "level": case["level"], "child": child}
    if child["outcome"] == 0 and os.path.exists(out):
        with open(out) as f:
            raw = json.load(f)
        result["raw"] = raw
        result["summary"] = {"vertices": raw["vertices"], "bind": raw["bind_seconds"][0],
                             "bind_warm": raw["bind_median"], "frame": raw["frame_median"],
                             "modifier": raw["modifier_median"], "frame_without_sd": raw["frame_without_sd_median"],
                             "readout": raw["readout_median"], "peak_mb": child["maxrss_kb"] / 1024,
                             "animation": raw["animation"] + (f" ({dumps[case['level']]['solver']})"
                                                              if case["level"] in dumps else "")}
    else:
        result["error"] = tail(out + ".log", 10)
    return result


def median(values):
    return statistics.median(values) if values else float("nan")


def summarize_engine(raw, child):
    binds, frames = raw["binds"], raw["frames"]
    # The first bind of the process is the one a user waits for (cold caches, fresh allocations, the
    # page faults of first touch): it is the reported "bind". The median of the others is kept as
    # "bind_warm" for comparing with older results, which reported the median of all binds.
    stages_b = dict(binds[0]["stages"])
    stages_f = {s: median([f["stages"][s] for f in frames]) for s in frames[0]["stages"]} if frames else {}
    return {
        "vertices": raw["vertices"],
        "bind": binds[0]["wall"],
        "bind_cpu": binds[0]["cpu"],
        "bind_warm": median([b["wall"] for b in binds[1:]]) if len(binds) > 1 else None,
        "bind_runs": len(binds),
        "bind_stages": stages_b,
        "frame": median([f["wall"] for f in frames]),
        "frame_cpu": median([f["cpu"] for f in frames]),
        "frame_runs": len(frames),
        "frame_stages": stages_f,
        "warmup_frame": raw["warmup_frame"]["wall"] if raw.get("warmup_frame") else None,
        "peak_mb": child["maxrss_kb"] / 1024,
        "counts": raw["counts"],
    }


# ------------------------------------------------------------------------------------------------
# Tables and goals
# ------------------------------------------------------------------------------------------------

def fmt(v, digits=3):
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    if v == 0:
        return "0"
    if abs(v) >= 100:
        return f"{v:.0f}"
    if abs(v) >= 1:
        return f"{v:.2f}"
    if abs(v) >= 0.001:
        return f"{v:.{digits}f}"
    return f"{v:.1e}"


def table(headers, rows):
    cells = [[str(h) for h in headers]] + [[str(c) for c in r] for r in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(headers))]
    line = lambda r: "| " + " | ".join(c.ljust(w) for c, w in zip(r, widths)) + " |"  # noqa: E731
    return "\n".join([line(cells[0]), "|" + "|".join("-" * (w + 2) for w in widths) + "|"]
                     + [line(r) for r in cells[1:]])


def engine_ok(results):
    return [r for r in results if r["kind"] == "engine" and "summary" in r]


def find(results, level, pairs, solver):
    for r in engine_ok(results):
        if r["level"] == level and r["pairs"] == pairs and r["solver"] == solver:
            return r["summary"]
    return None


def find_sd(results, level):
    for r in results:
        if r["kind"] == "surface_deform" and r["level"] == level and "summary" in r:
            return r["summary"]
    return None


def stage_table(results):
    headers = ["case", "vertices", "pairs", "mode", "sketch", "roi", "regions", "mapping", "weights", "setup", "factorize",
               "bind (cold)", "bind cpu", "bind warm", "deform", "align", "smooth", "frame", "frame cpu", "peak MB", "runs b/f"]
    rows = []
    for r in results:
        if r["kind"] != "engine":
            continue
        if "summary" not in r:
            err = " ".join(r.get("error", [])[-1:])
            why = "out of memory" if "memory" in err.lower() else str(r["child"]["outcome"])
            row = [r["name"], meshgen_vertices(r["level"]) or "", r["pairs"], r["solver"], f"FAILED ({why})"]
            row += [""] * (len(headers) - len(row) - 2)
            row += [f">{r['child']['maxrss_kb'] / 1024:.0f}", f"after {r['child']['seconds']:.0f} s"]
            rows.append(row)
            continue
        s = r["summary"]
        b, f = s["bind_stages"], s["frame_stages"]
        rows.append([r["name"], s["vertices"], r["pairs"], r["solver"], fmt(b["sketch"]), fmt(b["roi"]),
                     fmt(b.get("regions")), fmt(b["mapping"]), fmt(b["weights"]), fmt(b["setup"]), fmt(b["factorize"]), fmt(s["bind"]),
                     fmt(s["bind_cpu"]), fmt(s.get("bind_warm")), fmt(f.get("deform")), fmt(f.get("align")), fmt(f.get("smooth")),
                     fmt(s["frame"]), fmt(s["frame_cpu"]), f"{s['peak_mb']:.0f}",
                     f"{s['bind_runs']}/{s['frame_runs']}"])
    return table(headers, rows)


def paper_table(results):
    """Ours beside Table 2. Our stages split into what the bind does once and what each key frame
    does: sketch = sketch + roi (once); mapping = mapping (once); deformation = weights (once) +
    deform (per frame); smoothing = setup + factorize (once) + align + smooth (per frame)."""
    headers = ["", "vertices", "pairs", "sketch", "mapping", "deformation", "smoothing", "total"]
    rows = []
    for p in PAPER:
        total = p["sketch"] + p["mapping"] + p["deformation"] + p["smoothing"]
        rows.append([f"paper {p['figure']}", p["vertices"] or "n/a", p["pairs"], fmt(p["sketch"]),
                     "<0.01" if p.get("mapping_lt") else fmt(p["mapping"]), fmt(p["deformation"]),
                     fmt(p["smoothing"]), fmt(total)])
    for r in engine_ok(results):
        if r["level"] != 0:
            continue
        s = r["summary"]
        b, f = s["bind_stages"], s["frame_stages"]
        sk = b["sketch"] + b["roi"]
        mp = b["mapping"]
        de_once, de_frame = b["weights"], f["deform"]
        sm_once, sm_frame = b["setup"] + b["factorize"], f["align"] + f["smooth"]
        rows.append([f"ours, {r['solver']}", s["vertices"], r["pairs"], fmt(sk), fmt(mp),
                     f"{fmt(de_once)} + {fmt(de_frame)}/frame", f"{fmt(sm_once)} + {fmt(sm_frame)}/frame",
                     f"{fmt(s['bind'])} + {fmt(s['frame'])}/frame"])
    return table(headers, rows)


def surface_deform_table(results):
    headers = (["vertices"] + [f"ours bind {s}" for s in SOLVERS] + ["SD bind"] + [f"ours frame {s}" for s in SOLVERS]
               + ["SD frame", "SD modifier only", f"ratio {DEFAULT_SOLVER}/SD modifier", "SD peak MB"])
    rows = []
    levels = sorted({r["level"] for r in results})
    for lv in levels:
        sd = find_sd(results, lv)
        ours = {s: find(results, lv, 8, s) for s in SOLVERS}
        verts = next((o["vertices"] for o in ours.values() if o), sd["vertices"] if sd else "?")
        d = ours[DEFAULT_SOLVER]
        ratio = (d["frame"] / sd["modifier"]) if d and sd and sd["modifier"] > 0 else None
        rows.append([verts] + [fmt(ours[s]["bind"]) if ours[s] else "-" for s in SOLVERS]
                    + [fmt(sd["bind"]) if sd else "-"]
                    + [fmt(ours[s]["frame"]) if ours[s] else "-" for s in SOLVERS]
                    + [fmt(sd["frame"]) if sd else "-", fmt(sd["modifier"]) if sd else "-",
                       f"{ratio:.1f}x" if ratio else "-", f"{sd['peak_mb']:.0f}" if sd else "-"])
    return table(headers, rows)


def exponent(points):
    """Least-squares slope of log t against log n over (n, t) points (None with fewer than 2)."""
    pts = [(math.log(n), math.log(t)) for n, t in points if n and t and t > 0]
    if len(pts) < 2:
        return None
    mx = sum(p[0] for p in pts) / len(pts)
    my = sum(p[1] for p in pts) / len(pts)
    sxx = sum((p[0] - mx) ** 2 for p in pts)
    return sum((p[0] - mx) * (p[1] - my) for p in pts) / sxx if sxx else None


def _ms(v):
    return f"{v * 1e3:.0f} ms" if v < 10 else f"{v:.1f} s"


def _top_stage(stages):
    k = max(stages, key=stages.get)
    return k, stages[k]


def goals(results):
    """MET / MISSED per goal of issue 19 (issue 7's growth goals kept), judged on the default solver's
    first (cold) bind and its per-frame wall-clock medians; the
    other solvers and the CPU seconds are listed beside it (the machine may be shared)."""
    out = []

    def goal(name, status, measured, reason=""):
        out.append({"goal": name, "status": status, "measured": measured, "reason": reason})

    s30 = find(results, 0, 30, DEFAULT_SOLVER)
    others = {s: find(results, 0, 30, s) for s in SOLVERS if s != DEFAULT_SOLVER and find(results, 0, 30, s)}
    if s30:
        f, fs = s30["frame"], s30["frame_stages"]
        top, top_v = _top_stage(fs)
        alt = "; ".join(f"{s} {_ms(o['frame'])}" for s, o in others.items())
        goal(f"per key frame <= 16 ms ({s30['vertices']} vertices, 30 pairs)",
             "MET" if f <= GOALS["frame_24k_30"] else "MISSED",
             f"{_ms(f)} wall, {_ms(s30['frame_cpu'])} CPU ({DEFAULT_SOLVER}: deform {_ms(fs['deform'])}, "
             f"smooth {_ms(fs['smooth'])}){'; ' + alt if alt else ''}",
             "" if f <= GOALS["frame_24k_30"] else
             f"{top} is {top_v / f:.0%} of the frame ({_ms(top_v)}); deform reads "
             f"{weight_text(s30['counts'])} ({weight_bytes(s30['counts']) / 2 ** 20:.0f} MB) every frame"
             + (f"; even without smoothing the deform stage alone is {_ms(others['none']['frame_stages']['deform'])}"
                if "none" in others and others["none"]["frame"] > GOALS["frame_24k_30"] else ""))
        b, st = s30["bind"], s30["bind_stages"]
        top, top_v = _top_stage(st)
        second = sorted(st.items(), key=lambda kv: -kv[1])[1]
        alt = "; ".join(f"{s} {o['bind']:.1f} s" for s, o in others.items())
        goal(f"bind <= 1.5 s ({s30['vertices']} vertices, 30 pairs)", "MET" if b <= GOALS["bind_24k_30"] else "MISSED",
             f"{b:.1f} s wall, {s30['bind_cpu']:.1f} s CPU ({DEFAULT_SOLVER}){'; ' + alt if alt else ''}",
             "" if b <= GOALS["bind_24k_30"] else
             f"{top} {top_v:.1f} s ({top_v / sum(st.values()):.0%}) and {second[0]} {second[1]:.1f} s "
             f"({second[1] / sum(st.values()):.0%}) of the bind's stage seconds")
    else:
        goal("per key frame <= 16 ms (~24k vertices, 30 pairs)", "NOT MEASURED", "-", "case missing or failed")
        goal("bind <= 1.5 s (~24k vertices, 30 pairs)", "NOT MEASURED", "-", "case missing or failed")

    def series_of(solver):
        return sorted((r["summary"]["vertices"], r["summary"]) for r in engine_ok(results)
                      if r["pairs"] == 8 and r["solver"] == solver)

    series = series_of(DEFAULT_SOLVER)
    if len(series) >= 2:
        n1, n2 = series[0][0], series[-1][0]
        ef = exponent([(n, s["frame"]) for n, s in series])
        ef_cpu = exponent([(n, s["frame_cpu"]) for n, s in series])
        alt = "; ".join(f"{s} {exponent([(n, x['frame']) for n, x in series_of(s)]):.2f}" for s in SOLVERS
                        if s != DEFAULT_SOLVER and len(series_of(s)) >= 2)
        goal("per-frame time grows linearly with vertices", "MET" if ef <= 1.15 else "MISSED",
             f"exponent {ef:.2f} wall, {ef_cpu:.2f} CPU ({DEFAULT_SOLVER}, {n1} -> {n2} vertices, "
             f"x{series[-1][1]['frame'] / series[0][1]['frame']:.1f} time for x{n2 / n1:.1f} vertices)"
             + (f"; {alt}" if alt else ""),
             "" if ef <= 1.15 else "the back-solves with the sparse factor grow with its fill, faster than n")
        nlogn = (n2 * math.log(n2)) / (n1 * math.log(n1))
        ratio = series[-1][1]["bind"] / series[0][1]["bind"]
        eb = exponent([(n, s["bind"]) for n, s in series])
        alt = "; ".join(f"{s} x{series_of(s)[-1][1]['bind'] / series_of(s)[0][1]['bind']:.1f}" for s in SOLVERS
                        if s != DEFAULT_SOLVER and len(series_of(s)) >= 2 and series_of(s)[-1][0] == n2)
        ok = ratio <= 1.15 * nlogn
        cpu_ratio = series[-1][1]["bind_cpu"] / series[0][1]["bind_cpu"]
        goal("bind grows at most like n log n", "MET" if ok else "MISSED",
             f"x{ratio:.1f} wall, x{cpu_ratio:.1f} CPU for x{n2 / n1:.1f} vertices ({DEFAULT_SOLVER}; n log n "
             f"predicts x{nlogn:.1f}; exponent {eb:.2f})" + (f"; {alt}" if alt else ""),
             "" if ok else growth_reason(series[0][1]["bind_stages"], series[-1][1]["bind_stages"], n2 / n1))
    else:
        goal("per-frame time grows linearly with vertices", "NOT MEASURED", "-", "fewer than 2 levels")
        goal("bind grows at most like n log n", "NOT MEASURED", "-", "fewer than 2 levels")

    big = {r["solver"]: r for r in results if r["kind"] == "engine" and r["level"] == 2 and r["pairs"] == 8}
    if big:
        parts_t, parts_m, ok_t, ok_m = [], [], False, False
        for solver in SOLVERS:
            r = big.get(solver)
            if not r:
                continue
            if "summary" in r:
                s = r["summary"]
                gb = s["peak_mb"] / 1024
                parts_t.append(f"{solver} {s['bind']:.0f} s ({s['vertices']} vertices)")
                parts_m.append(f"{solver} {gb:.1f} GB")
                if solver == DEFAULT_SOLVER:
                    ok_t, ok_m = s["bind"] < GOALS["bind_400k"], gb < GOALS["memory_400k"]
            else:
                gb = r["child"]["maxrss_kb"] / 2 ** 20
                why = r["child"]["outcome"]
                err = " ".join(r.get("error", [])[-1:])
                if "memory" in err.lower() or "MemoryError" in err:
                    why = "out of memory under the address-space limit"
                parts_t.append(f"{solver} FAILED ({why}, after {r['child']['seconds']:.0f} s)")
                parts_m.append(f"{solver} > {gb:.1f} GB (failed)")
        d = big.get(DEFAULT_SOLVER)
        reason_t = reason_m = ""
        if d and "summary" in d:
            st = d["summary"]["bind_stages"]
            top, top_v = _top_stage(st)
            reason_t = "" if ok_t else f"{top} {top_v:.0f} s of the bind's {sum(st.values()):.0f} stage seconds"
            counts = d["summary"]["counts"]
            none = big.get("none", {}).get("summary")
            reason_m = "" if ok_m else (
                f"the weights alone: {weight_text(counts)} = {weight_bytes(counts) / 2 ** 30:.1f} GB"
                + (f"; without smoothing (none) the peak is {none['peak_mb'] / 1024:.1f} GB" if none else ""))
        elif d:
            reason_t = reason_m = "the default solver's bind did not finish (see its log)"
        goal("~400k vertices: bind <= 30 s", "MET" if ok_t else "MISSED", "; ".join(parts_t), reason_t)
        goal("~400k vertices: peak memory <= 4 GB", "MET" if ok_m else "MISSED", "; ".join(parts_m), reason_m)
    else:
        goal("~400k vertices: bind <= 30 s", "NOT MEASURED", "-", "level 2 not run (--quick)")
        goal("~400k vertices: peak memory <= 4 GB", "NOT MEASURED", "-", "level 2 not run (--quick)")

    s8 = find(results, 0, 8, DEFAULT_SOLVER)
    if s8:
        f, fs = s8["frame"], s8["frame_stages"]
        goal(f"per key frame <= 10 ms ({s8['vertices']} vertices, 8 pairs)",
             "MET" if f <= GOALS["frame_24k_8"] else "MISSED",
             f"{_ms(f)} wall, {_ms(s8['frame_cpu'])} CPU ({DEFAULT_SOLVER}: deform {_ms(fs['deform'])}, "
             f"smooth {_ms(fs['smooth'])})",
             "" if f <= GOALS["frame_24k_8"] else f"{_top_stage(fs)[0]} is {_top_stage(fs)[1] / f:.0%} of the frame")
    else:
        goal("per key frame <= 10 ms (~24k vertices, 8 pairs)", "NOT MEASURED", "-", "case missing or failed")

    # Issue 19: the 30-pair frame within 2.5x of Surface Deform's frame (frame_set with the modifier, the
    # figure the issue quotes) in the same run; the ratio to the modifier's own work is given beside it.
    sd = find_sd(results, 0)
    if s30 and sd and sd["frame"] > 0:
        r_frame, r_mod = s30["frame"] / sd["frame"], s30["frame"] / sd["modifier"] if sd["modifier"] > 0 else None
        text = (f"30 pairs {_ms(s30['frame'])} = {r_frame:.1f}x SD frame_set ({_ms(sd['frame'])})"
                + (f", {r_mod:.1f}x the SD modifier alone ({_ms(sd['modifier'])})" if r_mod else ""))
        if s8:
            text += f"; 8 pairs {s8['frame'] / sd['frame']:.1f}x"
        goal("30-pair frame within 2.5x of Surface Deform's frame", "MET" if r_frame <= GOALS["vs_surface_deform"]
             else "MISSED", text, "" if r_frame <= GOALS["vs_surface_deform"] else
             "Surface Deform applies precomputed weights of a few target faces per vertex; our deform stage "
             f"reads {weight_bytes(s30['counts']) / s30['vertices']:.0f} bytes of weights per target vertex, and "
             "the smoothing adds the polar decompositions and the back-solves")
    else:
        goal("30-pair frame within 2.5x of Surface Deform's frame", "NOT MEASURED", "-",
             "no Surface Deform result or no 30-pair case")
    return out


def goals_table(gs):
    return table(["goal", "status", "measured", "reason"], [[g["goal"], g["status"], g["measured"], g["reason"]]
                                                           for g in gs])


# ------------------------------------------------------------------------------------------------
# Plot
# ------------------------------------------------------------------------------------------------

def meshgen_vertices(level):
    """Vertex count of a cached camel level (None if it was never generated)."""
    try:
        with open(os.path.join(meshgen.DEFAULT_CACHE, f"camel-L{level}.json")) as f:
            return json.load(f)["vertices"]
    except (OSError, ValueError, KeyError):
        return None


def make_plot(results, path, title):
    colours = {"umfpack": (31, 119, 180), "cholmod": (214, 39, 40), "none": (44, 160, 44),
               "gradient": (148, 103, 189), "gradient-surface": (227, 119, 194),
               "gradient-fit": (23, 190, 207), "Surface Deform": (120, 120, 120)}
    markers = {"umfpack": "square", "cholmod": "diamond", "none": "triangle", "gradient": "square",
               "gradient-surface": "triangle", "gradient-fit": "diamond", "Surface Deform": "circle"}
    panels = []
    for key, label, goal_lines in (("bind", "bind (s)", [(1.5, "goal 1.5 s")]),
                                   ("frame", "per key frame (s)", [(0.016, "goal 16 ms")])):
        series = []
        for solver in SOLVERS:
            pts = sorted((r["summary"]["vertices"], r["summary"][key]) for r in engine_ok(results)
                         if r["pairs"] == 8 and r["solver"] == solver)
            if pts:
                series.append({"label": f"ours, {solver}", "points": pts, "colour": colours[solver],
                               "marker": markers[solver]})
        for solver in SOLVERS:
            pts = sorted((r["summary"]["vertices"], r["summary"][key]) for r in engine_ok(results)
                         if r["pairs"] == 30 and r["solver"] == solver)
            if pts:
                series.append({"label": f"ours, {solver}, 30 pairs", "points": pts, "colour": colours[solver],
                               "marker": markers[solver], "hollow": True, "line": False})
        sd_key = "bind" if key == "bind" else "modifier"
        pts = sorted((r["summary"]["vertices"], r["summary"][sd_key]) for r in results
                     if r["kind"] == "surface_deform" and "summary" in r and r["summary"][sd_key] > 0)
        if pts:
            series.append({"label": "Surface Deform" + (" (modifier)" if key == "frame" else ""), "points": pts,
                           "colour": colours["Surface Deform"], "marker": "circle"})
        failed = [(meshgen_vertices(r["level"]), colours[r["solver"]]) for r in results
                  if r["kind"] == "engine" and "summary" not in r and r["pairs"] == 8]
        panels.append({"ylabel": label, "xlabel": "target vertices", "series": series, "hlines": goal_lines,
                       "failed": [f for f in failed if f[0]],
                       "failed_label": "bind failed (memory)"})
    plot.write_png(path, panels, title)


# ------------------------------------------------------------------------------------------------
# Main
# ------------------------------------------------------------------------------------------------

def main(argv=None):
    today = datetime.date.today().isoformat()
    ap = argparse.ArgumentParser(description="Sketch Transfer benchmark suite (see docs/benchmarks.md)")
    ap.add_argument("--quick", action="store_true", help="skip the 350k-vertex level, fewer repeats")
    ap.add_argument("--out", default=os.path.join(HERE, "results", f"{today}.json"))
    ap.add_argument("--png", help="plot file (default: --out with .png)")
    ap.add_argument("--levels", type=int, nargs="*", help="subdivision levels (0 = camel, 1 = 87k, 2 = 350k)")
    ap.add_argument("--pairs", type=int, nargs="*", default=[8, 30], choices=(8, 30))
    ap.add_argument("--solvers", nargs="*", default=list(DEFAULT_SOLVERS), choices=SOLVERS,
                    help="modes: the MVC transfer with a smoothing solver (umfpack, cholmod, none) or the "
                         "gradient-domain transfer (gradient; gradient-surface, gradient-fit: with that gradient_anchor)")
    ap.add_argument("--binds", type=int, help="binds per case (default 3 / 2 / 1 by level)")
    ap.add_argument("--frames", type=int, help="counted key frames per case (default 9 / 5 / 3 by level)")
    ap.add_argument("--threads", type=int, help="options.threads (default: the core's, one per core)")
    ap.add_argument("--default-mode", choices=("auto",) + SOLVERS, default="auto",
                    help="the mode the goals are judged on (auto: the core's default transfer; with --report: "
                         "judge a saved result on another mode, e.g. gradient-surface)")
    ap.add_argument("--only", help="run only the cases whose name matches this regular expression")
    ap.add_argument("--skip-blender", action="store_true")
    ap.add_argument("--blender", default=os.environ.get("BLENDER", "blender"))
    ap.add_argument("--timeout", type=float, default=1800, help="seconds per engine case, levels 0 and 1")
    ap.add_argument("--timeout-large", type=float, default=2400, help="seconds per engine case at level 2")
    ap.add_argument("--mem-limit-gb", type=float, default=10,
                    help="address-space limit per engine case (the goal is < 4 GB; others share the machine)")
    ap.add_argument("--work", help="keep the per-case files here (default: a temporary folder)")
    ap.add_argument("--child-env", action="append", default=[], metavar="NAME=VALUE",
                    help="extra environment for the engine cases, e.g. LD_LIBRARY_PATH=DIR to try another BLAS")
    ap.add_argument("--report", metavar="RESULTS.json",
                    help="run nothing: print the tables (and redraw the plot, with --png) of a saved result")
    ap.add_argument("--rewrite", action="store_true", help="with --report: store the recomputed tables and goals "
                                                           "in that file")
    args = ap.parse_args(argv)
    global DEFAULT_SOLVER
    if args.report:
        with open(args.report) as f:
            doc = json.load(f)
        DEFAULT_SOLVER = doc.get("default_mode", "cholmod") if args.default_mode == "auto" else args.default_mode
        print_tables(doc["results"], doc.get("date", "?"))
        if args.rewrite:
            gs = goals(doc["results"])
            doc.update({"tables": {"stages": stage_table(doc["results"]), "paper": paper_table(doc["results"]),
                                   "surface_deform": surface_deform_table(doc["results"]), "goals": goals_table(gs)},
                        "goals": gs})
            tmp = args.report + ".tmp"
            with open(tmp, "w") as f:
                json.dump(doc, f, indent=1)
                f.write("\n")
            os.replace(tmp, args.report)
        if args.png:
            make_plot(doc["results"], args.png, f"Sketch Transfer, horse gallop -> camel, {doc.get('date', '?')[:10]}")
        return
    png = args.png or os.path.splitext(args.out)[0] + ".png"

    cases = plan(args)
    if not cases:
        raise SystemExit("no case selected")
    work = args.work or tempfile.mkdtemp(prefix="sketch-transfer-bench-")
    os.makedirs(work, exist_ok=True)
    print(f"preparing inputs (cache {meshgen.DEFAULT_CACHE}) ...", flush=True)
    for lv in sorted({c["level"] for c in cases}):
        meshgen.prepare_target(lv)
    meshgen.prepare_source()
    so = snapshot_package(work)
    env = dict(os.environ, PYTHONPATH=work, SKETCH_TRANSFER_BENCH_MODULE=sha256(so))
    for item in args.child_env:
        name, sep, value = item.partition("=")
        if not sep or not name:
            raise SystemExit(f"--child-env: expected NAME=VALUE, got {item!r}")
        env[name] = value
    meta = {
        "format": "sketch-transfer-bench/1",
        "date": datetime.datetime.now().astimezone().isoformat(timespec="seconds"),
        "command": " ".join([PYTHON] + sys.argv),
        "machine": machine(),
        "git_head": git("rev-parse", "HEAD"),
        "git_dirty": git("status", "--porcelain", "--", "csrc", "addon").splitlines(),
        "module_sha256": sha256(so),
        "work": work,
        "child_env": args.child_env,
        "blas": blas_in_use(env, so),
        "default_mode": args.default_mode if args.default_mode != "auto" else default_mode(env),
    }
    DEFAULT_SOLVER = meta["default_mode"]
    # the 30-pair set needs the core's radii for the 8 whole strokes: compute them with the snapshot
    if any(c.get("pairs") == 30 for c in cases):
        subprocess.run([PYTHON, "-c", "import sys; sys.path.insert(0, sys.argv[1]); import meshgen; "
                        "meshgen.pairs_for(30)", HERE], env=env, check=True)
        meta["pairs30_radii_from"] = os.path.join(meshgen.DEFAULT_CACHE, "radii8.json")
    print(f"{len(cases)} cases; module {meta['module_sha256'][:12]}; default mode {DEFAULT_SOLVER} (goals judged "
          f"on it); load average {os.getloadavg()[0]:.1f}", flush=True)

    results, dumps = [], {}
    for i, case in enumerate(cases):
        print(f"[{i + 1}/{len(cases)}] {case['name']} ...", end=" ", flush=True)
        if case["kind"] == "engine":
            r = run_engine(case, env, args, work, dumps)
        else:
            r = run_surface_deform(case, args, work, dumps)
        results.append(r)
        if "summary" in r:
            s = r["summary"]
            if r["kind"] == "engine":
                print(f"bind {fmt(s['bind'])} s, frame {fmt(s['frame'])} s, peak {s['peak_mb']:.0f} MB "
                      f"(load {r['child']['load_after'][0]:.1f})", flush=True)
            else:
                print(f"bind {fmt(s['bind'])} s, frame {fmt(s['frame'])} s (modifier {fmt(s['modifier'])} s), "
                      f"peak {s['peak_mb']:.0f} MB", flush=True)
        else:
            print(f"FAILED ({r['child']['outcome']}): {' / '.join(r.get('error', [])[-2:])}", flush=True)
        save(meta, results, args.out, None)  # partial results survive an interrupted run

    gs = goals(results)
    tables = {"stages": stage_table(results), "paper": paper_table(results),
              "surface_deform": surface_deform_table(results), "goals": goals_table(gs)}
    save(meta, results, args.out, {"tables": tables, "goals": gs})
    try:
        make_plot(results, png, f"Sketch Transfer, horse gallop -> camel, {meta['date'][:10]}")
        print(f"plot: {png}")
    except Exception as e:  # the numbers matter more than the picture
        print(f"plot failed: {e}")
    print_tables(results, meta["date"])
    print(f"\nresults: {args.out}")


def print_tables(results, date):
    gs = goals(results)
    tables = {"stages": stage_table(results), "paper": paper_table(results),
              "surface_deform": surface_deform_table(results), "goals": goals_table(gs)}
    print(f"\nMeasured {date}")
    print("Stages (seconds; bind = the first, cold, bind of the process, bind warm = median of the others, frame = one key frame; cpu = process CPU seconds)")
    print(tables["stages"])
    print()
    print("Against the paper's Table 2 (per key frame, 2.4 GHz, 2008) - ours: once at bind + per key frame")
    print(tables["paper"])
    print()
    print("Against Blender's Surface Deform (8-pair job; seconds)")
    print(tables["surface_deform"])
    print()
    print("Goals (issue 19; the growth goals from issue 7)")
    print(tables["goals"])


def save(meta, results, path, extra):
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    doc = dict(meta)
    doc["results"] = [{k: v for k, v in r.items() if k != "raw"} | {"raw": r.get("raw")} for r in results]
    if extra:
        doc.update(extra)
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        json.dump(doc, f, indent=1)
        f.write("\n")
    os.replace(tmp, path)


if __name__ == "__main__":
    main()

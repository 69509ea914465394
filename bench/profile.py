# SPDX-License-Identifier: GPL-3.0-or-later
"""Where the time goes: perf profiles of the bind and of the per-frame work, one phase per profile.

    PYTHONPATH=addon /usr/bin/python3 bench/profile.py [--out bench/results/profile-DATE] [--only NAME]
        [--package WORK]   (WORK: a bench/run.py --work folder, to profile the build that run measured)

For each profile, runs bench/engine_case.py under

    perf record -e cpu-clock -F FREQ --call-graph dwarf -D -1 --control fifo:CTL,ACK -- ...

with sampling switched on (through perf's control fifo) only around the binds or only around the
counted key frames, then writes `perf report` text: self time per function (--no-children) and
inclusive time (--children), plus a short summary (summary.md) of the top functions. The machine
has no hardware counters (a VM), so the event is the cpu-clock timer. perf.data files stay in the
work folder (--work, default /tmp/sketch-transfer-profile): they are large.
"""

import argparse
import datetime
import json
import os
import re
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
PYTHON = sys.executable or "/usr/bin/python3"

GRADIENT = {"transfer": "gradient"}
SURFACE = {"transfer": "gradient", "gradient_anchor": "surface"}
MVC = {"transfer": "mvc"}
PROFILES = [
    # name, region, case: the default transfer (gradient) first, with the default anchor and with the
    # surface anchor (no MVC rows); then the MVC transfer with its default solver, CHOLMOD
    ("bind-L0-p30-gradient", "bind", {"level": 0, "pairs": 30, "solver": "cholmod", "binds": 1, "frames": [],
                                      "options": GRADIENT}),
    ("frames-L0-p30-gradient", "frames", {"level": 0, "pairs": 30, "solver": "cholmod", "binds": 1,
                                          "frames": list(range(1, 13)), "warmup": 0, "options": GRADIENT}),
    ("bind-L0-p30-gradient-surface", "bind", {"level": 0, "pairs": 30, "solver": "cholmod", "binds": 1,
                                              "frames": [], "options": SURFACE}),
    ("frames-L0-p30-gradient-surface", "frames", {"level": 0, "pairs": 30, "solver": "cholmod", "binds": 1,
                                                  "frames": list(range(1, 13)), "warmup": 0, "options": SURFACE}),
    ("frames-L0-p8-gradient-surface", "frames", {"level": 0, "pairs": 8, "solver": "cholmod", "binds": 1,
                                                 "frames": list(range(1, 13)), "warmup": 0, "options": SURFACE}),
    ("bind-L0-p8-cholmod", "bind", {"level": 0, "pairs": 8, "solver": "cholmod", "binds": 1, "frames": [],
                                    "options": MVC}),
    ("frames-L0-p8-cholmod", "frames", {"level": 0, "pairs": 8, "solver": "cholmod", "binds": 1,
                                        "frames": list(range(1, 13)), "warmup": 0, "options": MVC}),
    ("bind-L0-p30-cholmod", "bind", {"level": 0, "pairs": 30, "solver": "cholmod", "binds": 1, "frames": [],
                                     "options": MVC}),
    ("frames-L0-p30-cholmod", "frames", {"level": 0, "pairs": 30, "solver": "cholmod", "binds": 1,
                                         "frames": list(range(1, 13)), "warmup": 0, "options": MVC}),
    ("frames-L0-p8-umfpack", "frames", {"level": 0, "pairs": 8, "solver": "umfpack", "binds": 1,
                                        "frames": list(range(1, 13)), "warmup": 0, "options": MVC}),
]


def perf_report(data, children, limit):
    argv = ["perf", "report", "-i", data, "--stdio", "--sort", "dso,symbol", "--percent-limit", str(limit),
            "-g", "none", "--children" if children else "--no-children"]
    return subprocess.run(argv, capture_output=True, text=True).stdout


def resolve_module(report, so):
    """The self-time report with the module's bare addresses named from its symbol table (`nm`): this
    machine's perf (6.1) cannot read the module's ELF header ("symsrc__init: cannot get elf header")
    and reports addresses only. Rows of one function are summed; the result is in perf's row format,
    sorted by percentage (other libraries' rows as perf named them)."""
    import bisect
    syms = []
    for line in subprocess.run(["nm", so], capture_output=True, text=True).stdout.splitlines():
        p = line.split()
        if len(p) == 3 and p[1] in "tTwW":
            syms.append((int(p[0], 16), p[2]))
    syms.sort()
    starts = [a for a, _ in syms]
    name = os.path.basename(so)
    total = {}
    for line in report.splitlines():
        m = re.match(r"\s*([\d.]+)%\s+(\S+)\s+\[([.k])\]\s+(\S+)", line)
        if not m:
            continue
        pct, dso, kind, sym = float(m.group(1)), m.group(2), m.group(3), m.group(4)
        if os.path.basename(dso) == name and sym.startswith("0x") and syms:
            i = bisect.bisect_right(starts, int(sym, 16)) - 1
            sym = syms[i][1] if i >= 0 else sym
        total[(dso, kind, sym)] = total.get((dso, kind, sym), 0.0) + pct
    rows = sorted(total.items(), key=lambda kv: -kv[1])
    return "\n".join(f"{pct:8.2f}%  {os.path.basename(dso)}  [{kind}] {sym}" for (dso, kind, sym), pct in rows) + "\n"


def top_lines(report, count, skip_dso=()):
    """(percent, dso, symbol) rows of a perf report, in order; rows of skip_dso and unnamed (hex)
    symbols are left out."""
    rows = []
    for line in report.splitlines():
        if line.startswith("#") or not line.strip():
            continue
        m = re.match(r"\s*([\d.]+)%\s+(?:([\d.]+)%\s+)?(\S+)\s+\[[.k]\]\s+(.+?)(\s+-\s+-)?\s*$", line)
        if not m or m.group(3) in skip_dso or m.group(4).startswith("0x"):
            continue
        rows.append((float(m.group(1)), m.group(3), m.group(4).strip()))
        if len(rows) >= count:
            break
    return rows


def main(argv=None):
    today = datetime.date.today().isoformat()
    ap = argparse.ArgumentParser(description="perf profiles of the bind and the per-frame work")
    ap.add_argument("--out", default=os.path.join(HERE, "results", f"profile-{today}"))
    ap.add_argument("--work", default="/tmp/sketch-transfer-profile")
    ap.add_argument("--only", help="profiles whose name matches this regular expression")
    ap.add_argument("--freq", type=int, default=250, help="samples per second (dwarf call graphs are large)")
    ap.add_argument("--package", metavar="DIR", help="profile the sketch_transfer package in DIR (e.g. the --work "
                                                    "folder of a bench/run.py run, to profile the build it measured) "
                                                    "instead of a fresh copy of addon/")
    ap.add_argument("--report-only", action="store_true", help="rewrite the reports from the perf.data files kept "
                                                                "in --work, without recording again")
    args = ap.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    os.makedirs(args.work, exist_ok=True)
    sys.path.insert(0, HERE)
    from run import sha256, snapshot_package  # a private copy of the package: a rebuild mid-run cannot mix builds
    if args.package:
        package = os.path.abspath(args.package)
        so = os.path.join(package, "sketch_transfer", "_sat.abi3.so")
    else:
        package = args.work
        so = os.path.join(package, "sketch_transfer", "_sat.abi3.so") if args.report_only else \
            snapshot_package(package)
    env = dict(os.environ, PYTHONPATH=package)
    summary = [f"# perf profiles, {today}", "",
               f"Machine load average at start: {os.getloadavg()[0]:.1f} (2 cores; other work was running).",
               f"Module: _sat.abi3.so SHA-256 {sha256(so)[:16]}.", ""]
    for name, region, case in PROFILES:
        if args.only and not re.search(args.only, name):
            continue
        ctl, ack = os.path.join(args.work, name + ".ctl"), os.path.join(args.work, name + ".ack")
        for p in (ctl, ack):
            if args.report_only:
                break
            if os.path.exists(p):
                os.remove(p)
            os.mkfifo(p)
        data = os.path.join(args.work, name + ".data")
        result = os.path.join(args.work, name + ".json")
        cmd = ["perf", "record", "-e", "cpu-clock", "-F", str(args.freq), "--call-graph", "dwarf,16384", "-D", "-1",
               "--control", f"fifo:{ctl},{ack}", "-o", data, "--",
               PYTHON, os.path.join(HERE, "engine_case.py"), json.dumps(case), "--out", result,
               "--perf-ctl", f"{ctl},{ack}", "--perf-region", region]
        if not args.report_only:
            print(f"{name}: {' '.join(cmd[:12])} ...", flush=True)
            subprocess.run(cmd, env=env, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        self_rep = resolve_module(perf_report(data, False, 0.0), so)
        incl_rep = perf_report(data, True, 2.0)
        with open(os.path.join(args.out, name + ".self.txt"), "w") as f:
            f.write(self_rep)
        with open(os.path.join(args.out, name + ".children.txt"), "w") as f:
            f.write(incl_rep)
        with open(result) as f:
            r = json.load(f)
        if region == "bind":
            b = r["binds"][-1]
            timing = f"bind {b['wall']:.2f} s wall, {b['cpu']:.2f} s CPU; stages " + ", ".join(
                f"{k} {v:.2f}" for k, v in b["stages"].items())
        else:
            fr = r["frames"]
            timing = (f"{len(fr)} frames, {sum(x['wall'] for x in fr) / len(fr) * 1e3:.0f} ms wall each "
                      f"({sum(x['cpu'] for x in fr) / len(fr) * 1e3:.0f} ms CPU); stages per frame " + ", ".join(
                          f"{k} {sum(x['stages'][k] for x in fr) / len(fr) * 1e3:.1f} ms" for k in fr[0]["stages"]))
        summary += [f"## {name} ({region})", "", timing, "", "| self % | library | function |", "|---|---|---|"]
        summary += [f"| {p:.1f} | {d} | `{s}` |" for p, d, s in top_lines(self_rep, 12)]
        summary += ["", "| inclusive % | library | function |", "|---|---|---|"]
        summary += [f"| {p:.1f} | {d} | `{s}` |"
                    for p, d, s in top_lines(incl_rep, 16, ("python3.11", "libc.so.6", "[kernel.kallsyms]"))]
        summary.append("")
    if not args.only or re.search(args.only, "stat"):
        # perf stat over a whole case (bind + 12 frames): CPU use, context switches, page faults
        case = {"level": 0, "pairs": 8, "solver": "umfpack", "binds": 1, "frames": list(range(1, 13)), "warmup": 0}
        stat_txt = os.path.join(args.out, "stat-L0-p8-umfpack.txt")
        if not args.report_only:
            cmd = ["perf", "stat", "-e", "task-clock,context-switches,cpu-migrations,page-faults", "-o", stat_txt,
                   "--", PYTHON, os.path.join(HERE, "engine_case.py"), json.dumps(case),
                   "--out", os.path.join(args.work, "stat.json")]
            print("stat: " + " ".join(cmd[:6]) + " ...", flush=True)
            subprocess.run(cmd, env=env, check=True, stdout=subprocess.DEVNULL)
        if os.path.exists(stat_txt):
            with open(stat_txt) as f:
                lines = [line.rstrip() for line in f if line.strip() and not line.startswith("#")]
            summary += ["## perf stat, L0-p8-umfpack (1 bind + 13 frames, whole process)", "", "```"] + lines + \
                       ["```", ""]
    with open(os.path.join(args.out, "summary.md"), "w") as f:
        f.write("\n".join(summary) + "\n")
    print(f"wrote {args.out}/summary.md")


if __name__ == "__main__":
    main()

# SPDX-License-Identifier: GPL-3.0-or-later
"""A/B comparison of builds of the module on a shared machine: the same engine case, alternating.

    PYTHONPATH=addon /usr/bin/python3 bench/ab.py DIR_A DIR_B [DIR_C ...] [--case JSON] [--rounds N]

Each DIR holds a `sketch_transfer` package (a copy of addon/sketch_transfer with one build of
_sat.abi3.so). The case (bench/engine_case.py's JSON, default: L0, 8 pairs, CHOLMOD, 1 bind, 12 key
frames) runs once per build per round, the builds in turn, so that a change of the machine's load
affects all of them alike. Printed per build: the median over rounds of the case's first bind, its
per-frame wall, CPU (process CPU seconds, all threads) and stage medians, the first bind's weights and
factorize stages, and each figure's ratio to the first build; the load average of every round is
printed too. Wall times on a loaded machine are only comparable as these ratios.
"""

import argparse
import json
import os
import statistics
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
DEFAULT_CASE = {"level": 0, "pairs": 8, "solver": "cholmod", "binds": 1, "frames": list(range(1, 13)),
                "warmup": 0}


def run(pkg_dir, case):
    env = dict(os.environ, PYTHONPATH=pkg_dir)
    out = subprocess.run([sys.executable, os.path.join(HERE, "engine_case.py"), json.dumps(case)], env=env,
                         check=True, capture_output=True, text=True).stdout
    raw = json.loads(out)
    med = statistics.median
    frames = raw["frames"]
    row = {"bind": raw["binds"][0]["wall"], "bind cpu": raw["binds"][0]["cpu"]}
    if frames:
        row.update({"frame": med(f["wall"] for f in frames), "frame cpu": med(f["cpu"] for f in frames)})
    for stage in frames[0]["stages"] if frames else ():
        row[stage] = med(f["stages"][stage] for f in frames)
    for stage in ("weights", "factorize"):  # the bind's two big stages (factorize: the gradient stage too)
        row["bind " + stage] = raw["binds"][0]["stages"][stage]
    return row


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dirs", nargs="+")
    ap.add_argument("--case", type=json.loads, default=DEFAULT_CASE)
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args(argv)
    rows = {d: [] for d in args.dirs}
    for r in range(args.rounds):
        for d in args.dirs:
            rows[d].append(run(d, args.case))
        print(f"round {r + 1}: load {os.getloadavg()[0]:.1f}", file=sys.stderr, flush=True)
    keys = list(rows[args.dirs[0]][0])
    base = {k: statistics.median(x[k] for x in rows[args.dirs[0]]) for k in keys}
    print("build | " + " | ".join(f"{k} ms (ratio)" for k in keys))
    for d in args.dirs:
        m = {k: statistics.median(x[k] for x in rows[d]) for k in keys}
        print(f"{d} | " + " | ".join(f"{1000 * m[k]:.1f} ({m[k] / base[k]:.2f})" if base[k] else f"{1000 * m[k]:.1f}"
                                     for k in keys))


if __name__ == "__main__":
    main()

# SPDX-License-Identifier: GPL-3.0-or-later
"""One benchmark case of the engine, run in its own process so that its peak memory is its own.

    PYTHONPATH=addon /usr/bin/python3 bench/engine_case.py '{"level": 0, "pairs": 8, "solver": "umfpack",
        "binds": 3, "frames": [1, 3, 5], "warmup": 1}' [--out result.json]
        [--perf-ctl CTL,ACK --perf-region bind|frames]

Binds the camel (subdivided `level` times) to the horse gallop rest pose `binds` times, keeps the
last binding, evaluates one warm-up key frame (frame `warmup`, not counted) and then the key
frames listed. Every measurement comes from the core's own per-stage wall clock (Binding.info()
'seconds', differenced around each call) and from perf_counter around the call ("wall"; "core" is
the engine's own timing of the compiled call alone, "cpu" the process CPU seconds meanwhile, all
threads); nothing here reads or writes mesh files (the inputs come from meshgen's binary cache).
Prints one JSON object.

--perf-ctl: perf record's --control fifos (ctl,ack); sampling is enabled only around the binds
(--perf-region bind) or the counted frames (--perf-region frames), so one profile holds one phase.
"""

import json
import os
import resource
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

import meshgen  # noqa: E402
from sketch_transfer import engine  # noqa: E402

BIND_STAGES = ("sketch", "roi", "regions", "mapping", "weights", "setup", "factorize")
FRAME_STAGES = ("deform", "align", "smooth")


class PerfControl:
    """Writes 'enable' / 'disable' to perf's control fifo and waits for its 'ack'."""

    def __init__(self, spec):
        self.ctl = self.ack = None
        if spec:
            ctl, ack = spec.split(",")
            self.ctl = open(ctl, "w")
            self.ack = open(ack, "r")

    def _send(self, word):
        if self.ctl:
            self.ctl.write(word + "\n")
            self.ctl.flush()
            self.ack.readline()

    def enable(self):
        self._send("enable")

    def disable(self):
        self._send("disable")


def stage_delta(before, after, names):
    return {s: after[s] - before[s] for s in names}


def run(case, perf=None, region=None):
    perf = perf or PerfControl(None)
    level, npairs, solver = case["level"], case["pairs"], case["solver"]
    t_load = time.perf_counter()
    tpos, ttri = meshgen.load_target(meshgen.prepare_target(level))
    rest, frames, stri = meshgen.load_source(meshgen.prepare_source())
    pairs, options = meshgen.pairs_for(npairs)
    options = dict(options, solver=solver)
    options.update(case.get("options", {}))  # e.g. {"transfer": "gradient"} (bench/ab.py --case)
    if "threads" in case:
        options["threads"] = case["threads"]
    target = engine.Mesh(tpos, ttri)
    source = engine.Mesh(rest, stri)
    load_seconds = time.perf_counter() - t_load

    binds = []
    binding = None
    if region == "bind":
        perf.enable()
    for r in range(case.get("binds", 1)):
        if binding is not None:
            binding.close()
        cpu0 = time.process_time()
        t0 = time.perf_counter()
        binding = engine.bind(target, [source], pairs, options)
        wall = time.perf_counter() - t0
        cpu = time.process_time() - cpu0
        info = binding.info()
        binds.append({"wall": wall, "core": binding.bind_seconds, "cpu": cpu,
                      "stages": {s: info["seconds"][s] for s in BIND_STAGES}})
    if region == "bind":
        perf.disable()
    info = binding.info()
    counts = {k: info[k] for k in ("target_vertex_count", "pair_count", "covered_vertex_count", "weight_nonzeros",
                                   "weight_far_entries",
                                   "fallback_rows", "rejected_rows", "matrix_nonzeros", "invalid_tetrahedra")}

    def one_frame(f):
        before = binding.info()["seconds"]
        cpu0 = time.process_time()
        t0 = time.perf_counter()
        out = binding.frame([frames[f]])
        wall = time.perf_counter() - t0
        cpu = time.process_time() - cpu0
        after = binding.info()["seconds"]
        return out, {"frame": f, "wall": wall, "core": binding.frame_seconds[-1], "cpu": cpu,
                     "stages": stage_delta(before, after, FRAME_STAGES)}

    warm = None
    if case.get("warmup") is not None:
        _, warm = one_frame(case["warmup"])
    results = []
    dump = case.get("dump")
    dumped = []
    if region == "frames":
        perf.enable()
    for f in case.get("frames", []):
        out, rec = one_frame(f)
        results.append(rec)
        if dump and len(dumped) < case.get("dump_count", 8):
            dumped.append(out)
    if region == "frames":
        perf.disable()
    binding.close()
    if dump:
        tmp = dump + ".tmp"
        with open(tmp, "wb") as fh:
            for out in dumped:
                out.tofile(fh)
        os.replace(tmp, dump)
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return {
        "case": case,
        "options": options,
        "vertices": len(tpos) // 3,
        "triangles": len(ttri) // 3,
        "source_vertices": len(rest) // 3,
        "load_seconds": load_seconds,
        "counts": counts,
        "binds": binds,
        "warmup_frame": warm,
        "frames": results,
        "self_maxrss_kb": usage.ru_maxrss,
        "engine_file": engine.__file__,
        "self_cpu": usage.ru_utime + usage.ru_stime,
    }


def main(argv):
    import argparse
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("case", help="the case as a JSON object")
    ap.add_argument("--out", help="write the result here instead of stdout")
    ap.add_argument("--perf-ctl", help="perf record --control fifos: CTL,ACK")
    ap.add_argument("--perf-region", choices=("bind", "frames"))
    args = ap.parse_args(argv)
    result = run(json.loads(args.case), PerfControl(args.perf_ctl), args.perf_region)
    text = json.dumps(result)
    if args.out:
        with open(args.out, "w") as f:
            f.write(text)
    else:
        print(text)


if __name__ == "__main__":
    main(sys.argv[1:])
